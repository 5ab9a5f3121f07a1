#pragma once
// The DEM as a participant of a coupled run (DESIGN §2-3): the point owner. Its particles within half a
// spacing of Γ = Γ1 ∪ Γ2 (on the SEM's side of Γ1, where the SEM can interpolate) carry the multipliers;
// C2 = −selection, so H2 = C2 M2⁻¹ C2ᵀ is diagonal (1/m per dof, with the α2-weighted masses). Particle
// masses are weighted by α2(x_particle) and link stiffnesses by α2(link midpoint) (apply_energy_weight).

#include <map>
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
  [[nodiscard]] protocol::InterfacePoints interface_points() const override;
  [[nodiscard]] SparseTriplets interface_operator() const override;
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

  DemConfig config_;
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
