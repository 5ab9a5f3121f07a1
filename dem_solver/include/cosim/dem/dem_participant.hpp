#pragma once
// The DEM as a participant of a coupled run (DESIGN §2-3): the point owner. Its region is the patch of
// [coupling.overlap] (a [dem.packing.region], if given, must be that patch). Its particles near Γ = Γ1 ∪ Γ2, or
// all those where both models are present (`multipliers = "band"`), carry the multipliers; C2 = −selection, so
// H2 = C2 M2⁻¹ C2ᵀ is diagonal (1/m per dof, with the α2-weighted masses). Particle masses are weighted by
// α2(x_particle) and link stiffnesses by α2(link midpoint) (apply_energy_weights); in the DEM-only region Q,
// α2 = 1 where the SEM has its hole and 1 − α1(Γ1) where an SEM element straddling Γ1 still covers the point,
// which the coverage query asks the SEM at set-up (coverage_query, set_coverage; docs/PROTOCOL.md).

#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "cosim/common/coupled_participant.hpp"
#include "cosim/common/output.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/snapshot.hpp"

namespace cosim::dem {

class DemParticipant final : public coupling::CoupledModel {
 public:
  DemParticipant(const DemConfig& config, const PartitionOfUnity& overlap);

  [[nodiscard]] protocol::Role role() const override { return protocol::Role::point_owner; }
  /// The particles and link midpoints deeper than the band (in Q), in that order, then the source if any.
  [[nodiscard]] protocol::CoverageQuery coverage_query() const override;
  /// Which of them the SEM covers: re-weights those (1 − α1(Γ1)) and, with `multipliers = "band"`, ties the
  /// covered particles. Until it is called, none is covered (the hole is all of Q).
  void set_coverage(const std::vector<std::uint8_t>& covered) override;
  [[nodiscard]] protocol::InterfacePoints interface_points() const override;
  /// The configuration's material at every interface particle ([dem.material]: what the link law is calibrated to).
  [[nodiscard]] coupling::InterfaceMaterial interface_material() const override;
  [[nodiscard]] InterfaceOperatorParts interface_operator() const override;
  [[nodiscard]] double stable_time_step() const override;
  void set_time_step(double time_step) override;
  void predict() override;
  void compute_free_acceleration() override { model_->compute_free_acceleration(); }
  void interface_acceleration(double* out) const override;
  void apply_interface_multipliers(const double* multipliers) override;
  void correct() override;
  void interface_displacement(double* out) const override;
  [[nodiscard]] std::map<std::string, double> energies() const override;
  void check_state() const override;
  void save_state(StateArchive& archive) const override;
  void load_state(const StateArchive& archive) override;

  /// Writes a particle snapshot every `every` steps (and at t = 0) to `writer` (owned by the driver; null: none).
  void set_snapshots(SnapshotWriter* writer, int every) {
    snapshots_ = writer;
    snapshot_every_ = every;
  }

  [[nodiscard]] const DemModel& model() const { return *model_; }
  [[nodiscard]] const std::vector<std::size_t>& interface_particles() const { return interface_particles_; }
  [[nodiscard]] const std::vector<Seismogram>& seismograms() const { return seismograms_; }

 private:
  void record_receivers();
  /// Weights the set-up packing, chooses the interface particles and builds the model.
  void finish_setup(const std::vector<std::uint8_t>& covered);
  [[nodiscard]] std::size_t n_queried() const;

  DemConfig config_;
  PartitionOfUnity overlap_;
  std::unique_ptr<Packing> unweighted_;   ///< the packing before the energy weights, until set_coverage()
  std::vector<double> particle_depth_;    ///< depth in the patch of each particle, m
  std::vector<double> link_depth_;        ///< of each link's midpoint, m
  std::vector<std::size_t> deep_particles_, deep_links_;  ///< those deeper than the band (in Q)
  std::unique_ptr<DemModel> model_;
  std::vector<std::size_t> interface_particles_;
  std::vector<double> increment_;          ///< u⁺ − u at the interface dofs
  std::vector<double> multipliers_previous_;
  double multiplier_work_ = 0.0;
  std::vector<Seismogram> seismograms_;
  mutable double max_work_ = 0.0;
  SnapshotWriter* snapshots_ = nullptr;
  int snapshot_every_ = 0;
  bool initial_snapshot_due_ = false;
};

}  // namespace cosim::dem
