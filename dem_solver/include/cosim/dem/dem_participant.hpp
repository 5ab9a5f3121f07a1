#pragma once
// The DEM as the time loop drives it (coupled_participant.hpp: run_time_loop), standalone (the first
// constructor) or as a participant of a coupled run, with what a run records (receivers, energies, snapshots,
// progress), the same in both kinds of run. In a coupled run (DESIGN §2-3) it is the point owner. Its region is the patch of
// [coupling.overlap] (a [dem.packing.region], if given, must be that patch). Its particles near Γ = Γ1 ∪ Γ2, or
// all those where both models are present (`multipliers = "band"`), carry the multipliers; C2 = −selection, so
// H2 = C2 M2⁻¹ C2ᵀ is diagonal (1/m per dof, with the α2-weighted masses). Particle masses are weighted by
// α2(x_particle) and link stiffnesses by α2(link midpoint) (apply_energy_weights); in the DEM-only region Q,
// α2 = 1 where the SEM has its hole and 1 − α1(Γ1) where an SEM element straddling Γ1 still covers the point,
// which the coverage query asks the SEM at set-up (coverage_query, set_coverage; docs/PROTOCOL.md).

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/output.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/dem_run.hpp"
#include "cosim/dem/snapshot.hpp"

namespace cosim::dem {

class DemParticipant final : public runtime::CoupledModel {
 public:
  /// Standalone: the packing of [packing], unweighted, no interface. With `ranks` of more than one rank (an MPI
  /// run), this rank's part of the model (DemModel::part_for_rank; docs/DEM.md, "MPI"): every rank builds the whole
  /// packing, then keeps its part; [contact] is refused then (cosim::Error naming the file and key).
  explicit DemParticipant(const DemConfig& config, const Communicator* ranks = nullptr);
  /// A participant of a coupled run whose patch is `overlap`. With `ranks` of more than one rank (an MPI
  /// participant), every rank builds and weights the whole packing; set_coverage() then keeps this rank's part.
  /// The interface rows are computed by the particles' owners and gathered to rank 0; Λ is applied to every copy
  /// of a particle (owner and ghosts) with the same arithmetic, so the run is the serial one bit for bit.
  DemParticipant(const DemConfig& config, const PartitionOfUnity& overlap, const Communicator* ranks = nullptr);

  [[nodiscard]] protocol::Role role() const override { return protocol::Role::point_owner; }
  /// The particles and link midpoints deeper than the band (in Q), in that order, then the source if any.
  [[nodiscard]] protocol::CoverageQuery coverage_query() const override;
  /// Which of them the SEM covers: re-weights those (1 − α1(Γ1)) and, with `multipliers = "band"`, ties the
  /// covered particles. Until it is called, none is covered (the hole is all of Q).
  void set_coverage(const std::vector<std::uint8_t>& covered) override;
  [[nodiscard]] protocol::InterfacePoints interface_points() const override;
  /// The configuration's material at every interface particle ([dem.material]: what the link law is calibrated to).
  [[nodiscard]] runtime::InterfaceMaterial interface_material() const override;
  [[nodiscard]] InterfaceOperatorParts interface_operator() const override;
  [[nodiscard]] double stable_time_step() const override;
  void set_time_step(double time_step) override;
  void predict() override;
  void compute_free_acceleration() override { model_->compute_free_acceleration(); }
  void interface_acceleration(double* out) const override;
  void apply_interface_multipliers(const double* multipliers) override;
  void correct() override { model_->correct(); }
  /// A standalone step (DemModel::step).
  void step() override { model_->step(); }
  /// Receivers every output.seismogram_every levels; energies (and check_state) every output.energy_every and at
  /// the last level; snapshots every snapshots.every and at the last level; progress lines.
  void record(std::int64_t level, std::int64_t n_steps) override;
  void interface_displacement(double* out) const override;
  bool interface_velocity(double* out) const override;
  [[nodiscard]] std::map<std::string, double> energies() const override;
  void check_state() const override;
  void save_state(StateArchive& archive) const override;
  void load_state(const StateArchive& archive) override;

  /// Writes a particle snapshot every `every` steps (and at t = 0) to `directory`/snapshots.h5 + .xdmf, if
  /// `write` (a decomposed model: rank 0 writes, every rank takes part). The writer is made by set_time_step(),
  /// of the packing the run steps (snapshot_packing()): a coupled participant's is only final after its set-up.
  void set_snapshots(const std::string& directory, const Attributes& attributes, int every, bool write) {
    snapshot_directory_ = directory;
    snapshot_attributes_ = attributes;
    snapshot_every_ = every;
    writes_snapshots_ = write;
  }
  /// The snapshots written so far (0 without a writer).
  [[nodiscard]] std::size_t n_snapshots() const { return snapshots_ ? snapshots_->n_snapshots() : 0; }
  /// Progress lines every output.progress_interval s of wall time (off by default: tests).
  void report_progress(bool on) { progress_on_ = on; }
  /// The name its log lines carry ("dem" by default; a participant's name in a coupled run).
  void set_log_name(const std::string& name) { logger_ = Logger(name); }
  /// How the links fail (config's [breaking], or the links' strengths calibrated to the macroscopic ones).
  [[nodiscard]] const BreakingThresholds& breaking() const { return config_.breaking; }
  /// What build_packing reported (type, particles, links, spacing; the Voronoi calibration).
  [[nodiscard]] const PackingReport& packing_report() const { return packing_report_; }

  [[nodiscard]] const DemModel& model() const { return *model_; }
  /// The packing snapshots show: the model's, or with a decomposed model the whole packing (on rank 0, with
  /// [snapshots]; the other ranks write none).
  [[nodiscard]] const Packing& snapshot_packing() const { return whole_packing_ ? *whole_packing_ : model_->packing(); }
  [[nodiscard]] const std::vector<std::size_t>& interface_particles() const { return interface_particles_; }
  /// The receivers' records (a decomposed model: those of the receivers this rank interpolates, the others empty).
  [[nodiscard]] const std::vector<Seismogram>& seismograms() const { return seismograms_; }
  /// Every receiver's record on rank 0 (empty on the other ranks), as a serial run's seismograms(). Collective.
  [[nodiscard]] std::vector<Seismogram> gathered_seismograms() const;
  /// t, kinetic, strain, contact, released, friction, source_work, multiplier_work, balance (J/m), n_broken at the recorded levels.
  [[nodiscard]] const TimeSeriesTable& energy_series() const { return energy_series_; }

 private:
  void record_receivers();
  /// Warns when links of the band kept elastic first pass their strength, and at the last level how many did.
  void report_band_damage(bool last);
  /// The model's energies at the current level, computed once per level.
  const DemEnergy& current_energy() const;
  /// Weights the set-up packing, chooses the interface particles and builds the model.
  void finish_setup(const std::vector<std::uint8_t>& covered);
  [[nodiscard]] std::size_t n_queried() const;
  /// An MPI participant, after set-up: keeps what the coupler is sent whole, then this rank's part of the model.
  void decompose();
  /// `per_row` values of every interface row, given by `values(k, out)` where row k's particle is owned (an MPI
  /// participant: gathered to rank 0, in row order; empty on the other ranks).
  [[nodiscard]] std::vector<double> gather_interface_rows(
      std::size_t per_row, const std::function<void(std::size_t, double*)>& values) const;
  /// C2 f of a two-component particle field f: −f at each row's particle (rank 0 of an MPI participant).
  void interface_rows_of(const std::vector<double>& field, double* out) const;
  /// The multipliers' work, the same on every rank (rank 0 sums it: a collective on an MPI participant).
  [[nodiscard]] double shared_multiplier_work() const;

  DemConfig config_;
  const Communicator* ranks_ = nullptr;      ///< a decomposed model's ranks; null on one rank
  std::optional<PartitionOfUnity> overlap_;  ///< none standalone
  PackingReport packing_report_;
  std::unique_ptr<Packing> unweighted_;   ///< the packing before the energy weights, until set_coverage()
  std::vector<double> particle_depth_;    ///< depth in the patch of each particle, m
  std::vector<double> link_depth_;        ///< of each link's midpoint, m
  std::vector<std::size_t> deep_particles_, deep_links_;  ///< those deeper than the band (in Q)
  std::unique_ptr<DemModel> model_;
  std::unique_ptr<Packing> whole_packing_;  ///< rank 0 of a decomposed model with snapshots: the whole packing
  std::vector<std::size_t> interface_particles_;
  std::vector<double> increment_;          ///< u⁺ − u at the interface dofs
  std::vector<double> multipliers_previous_;
  double multiplier_work_ = 0.0;             ///< an MPI participant: rank 0's sum over every row
  mutable double energy_multiplier_work_ = 0.0;  ///< shared_multiplier_work() at energy_level_
  // An MPI participant: the interface as it was sent (kept before the decomposition), each interface particle's
  // local index (−1: not held here) and whether this rank owns it; rank 0's copy of every row's u⁺ − u.
  std::optional<protocol::InterfacePoints> whole_points_;
  std::optional<InterfaceOperatorParts> whole_operator_;
  std::optional<runtime::InterfaceMaterial> whole_material_;
  std::vector<std::int32_t> interface_local_;
  std::vector<std::uint8_t> interface_owned_;
  mutable std::vector<double> root_increment_;
  std::vector<Seismogram> seismograms_;
  TimeSeriesTable energy_series_{
      {"t", "kinetic", "strain", "contact", "released", "friction", "source_work", "multiplier_work", "balance",
       "n_broken"}};
  mutable DemEnergy energy_;                 ///< of level energy_level_
  mutable std::int64_t energy_level_ = -1;
  mutable double max_work_ = 0.0;            ///< max of the initial energy and |work| of the source and multipliers
  std::unique_ptr<SnapshotWriter> snapshots_;
  std::string snapshot_directory_;
  Attributes snapshot_attributes_;
  int snapshot_every_ = 0;
  bool writes_snapshots_ = false;
  bool progress_on_ = false;
  std::size_t n_elastic_ = 0;                ///< links of the bridging band kept elastic (breaking on only)
  std::size_t most_elastic_past_strength_ = 0;  ///< the largest number of them past their strength at a record
  Logger logger_{"dem"};
  std::unique_ptr<ProgressReporter> progress_;
};

}  // namespace cosim::dem
