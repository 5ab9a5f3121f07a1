#pragma once
// The SEM as the time loop drives it (coupled_participant.hpp: run_time_loop), standalone or as a participant
// of a coupled run: SemModel behind the CoupledModel interface, with what a run records (receivers, energies,
// snapshots, progress), the same in both kinds of run. Without an overlap (SemCouplingOptions{}) it is the
// whole mesh, as a standalone run or a point receiver of point masses models it. In a coupled run, either role
// (SemCouplingOptions::role):
//   point receiver (default): the SEM around the patch, with a hole; it interpolates at the owner's points (C1);
//   point owner: the SEM is the patch (patch_coupling.hpp), in place of the DEM; its GLL points on Γ1 ∪ Γ2
//   carry the multipliers, C2 = −selection, H2 = diag(1/m) with the α2-weighted lumped masses.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/output.hpp"
#include "cosim/sem/sem_model.hpp"
#include "cosim/sem/snapshot.hpp"

namespace cosim::sem {

/// The SEM's terms of the coupled energy record, by the names the coupler sums (docs/PROTOCOL.md, EnergyReport):
/// kinetic, strain, absorbed, source_work and the work of the interface forces, multiplier_work.
std::map<std::string, double> energy_terms(const SemEnergy& energy, double multiplier_work);

class SemParticipant final : public runtime::CoupledModel {
 public:
  /// `ranks`: this rank's part of an MPI run (SemModel's constructor); null, serial.
  SemParticipant(const SemConfig& config, const SemCouplingOptions& coupling, const Communicator* ranks = nullptr);

  [[nodiscard]] protocol::Role role() const override { return role_; }
  /// Point owner only: the coordinates of interface_nodes(), m.
  [[nodiscard]] protocol::InterfacePoints interface_points() const override;
  /// Point receiver only: builds C1 at the owner's points.
  void set_interface_points(const protocol::InterfacePoints& points) override;
  /// Point receiver: 1 where the (holed) mesh contains the point (SemModel::covers).
  [[nodiscard]] std::vector<std::uint8_t> coverage(const protocol::CoverageQuery& query) const override;
  /// The material the SEM models at every interface point (its element's, sem_model.hpp material_at).
  [[nodiscard]] runtime::InterfaceMaterial interface_material() const override;
  /// Point receiver: H1 as its factors C1 and 1/M (SemModel::interface_operator_factors); point owner: the
  /// explicit H2 = diag(1/m).
  [[nodiscard]] InterfaceOperatorParts interface_operator() const override;
  /// 0.98 × 2/sqrt(λ_max(M⁻¹K)) (the same margin as a standalone run).
  [[nodiscard]] double stable_time_step() const override;
  /// With SemCouplingOptions::local_time_stepping (a point receiver): the stable step of its elements away from
  /// the interface (SemModel::coupled_fine_elements() at the fine step, the rest as the coarse part), × 0.98 as
  /// stable_time_step(); else 0.
  [[nodiscard]] double coarse_stable_time_step() override;
  void set_time_step_ratio(std::int64_t ratio) override;
  void set_time_step(double time_step) override;
  void predict() override { model_.predict(); }
  void compute_free_acceleration() override { model_.compute_free_acceleration(); }
  void interface_acceleration(double* out) const override { model_.interface_acceleration(out); }
  void apply_interface_multipliers(const double* multipliers) override {
    model_.apply_interface_multipliers(multipliers);
  }
  void correct() override { model_.correct(); }
  /// A standalone step (SemModel::step).
  void step() override { model_.step(); }
  /// Receivers every output.seismogram_every levels; energies (and check_state) every output.energy_every and at
  /// the last level; snapshots every snapshots.every and at the last level; progress lines.
  void record(std::int64_t level, std::int64_t n_steps) override;
  void interface_displacement(double* out) const override { model_.interface_displacement(out); }
  bool interface_velocity(double* out) const override {
    model_.interface_velocity(out);
    return true;
  }
  [[nodiscard]] std::map<std::string, double> energies() const override;
  void check_state() const override;
  void save_state(StateArchive& archive) const override;
  void load_state(const StateArchive& archive) override;

  /// Writes a field snapshot every `every` steps (and at t = 0) to `writer` (owned by the driver; null: none).
  void set_snapshots(SnapshotWriter* writer, int every) {
    snapshots_ = writer;
    snapshot_every_ = every;
  }
  /// Progress lines every output.progress_interval s of wall time (off by default: tests).
  void report_progress(bool on) { progress_on_ = on; }
  /// The name its log lines carry ("sem" by default; a participant's name in a coupled run).
  void set_log_name(const std::string& name) { logger_ = Logger(name); }

  [[nodiscard]] const SemModel& model() const { return model_; }
  /// Point owner: the GLL points (global indices) that carry the multipliers; empty for a point receiver.
  [[nodiscard]] const std::vector<int>& interface_nodes() const { return interface_nodes_; }
  [[nodiscard]] const std::vector<Seismogram>& seismograms() const { return seismograms_; }
  /// MPI: every receiver's seismogram from the rank that records it, on rank 0 (elsewhere: empty). A collective.
  /// Serial: seismograms().
  [[nodiscard]] std::vector<Seismogram> gathered_seismograms(const Communicator& ranks) const;
  /// t, kinetic, strain, absorbed, source_work, multiplier_work, balance (J/m) at the recorded levels.
  [[nodiscard]] const TimeSeriesTable& energy_series() const { return energy_series_; }

 private:
  void record_receivers();
  /// The model's energies at the current level, computed once per level.
  const SemEnergy& current_energy() const;
  void update_work_bound(const SemEnergy& e) const;

  SemConfig config_;
  protocol::Role role_;
  SemModel model_;
  std::vector<int> interface_nodes_;
  bool local_time_stepping_ = false;  ///< the coupled run may ask for a step of its own (SemCouplingOptions)
  std::vector<double> interface_x_, interface_z_;  ///< point owner: the interface points, m
  std::vector<Seismogram> seismograms_;
  TimeSeriesTable energy_series_{{"t", "kinetic", "strain", "absorbed", "source_work", "multiplier_work", "balance"}};
  mutable SemEnergy energy_;                 ///< of level energy_level_
  mutable std::int64_t energy_level_ = -1;
  mutable double max_work_ = 0.0;            ///< max of the initial energy and |work| of the source and multipliers
  SnapshotWriter* snapshots_ = nullptr;
  int snapshot_every_ = 0;
  bool progress_on_ = false;
  Logger logger_{"sem"};
  std::unique_ptr<ProgressReporter> progress_;
};

}  // namespace cosim::sem
