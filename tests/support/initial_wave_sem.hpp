#pragma once
// The SEM side of a coupled test run that starts from a prescribed wave field instead of rest: SemModel behind
// the CoupledModel interface as SemParticipant puts it, without the source, receivers and outputs of a run. A
// test derives from it to set the initial state (start) and to record what it measures after every level
// (sample, also called once on the initial state).

#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "cosim/common/partition_of_unity.hpp"
#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/sem/sem_model.hpp"
#include "cosim/sem/sem_participant.hpp"

namespace cosim::testing {

class InitialWaveSem : public runtime::CoupledModel {
 public:
  /// `local_time_stepping`: the SEM may take steps of its own (SemCouplingOptions::local_time_stepping), as
  /// SemParticipant does.
  InitialWaveSem(const sem::SemConfig& config, const PartitionOfUnity& pu, bool local_time_stepping = false)
      : model_(config, sem::SemCouplingOptions{pu, protocol::Role::point_receiver, local_time_stepping}),
        local_time_stepping_(local_time_stepping) {}

  [[nodiscard]] protocol::Role role() const final { return protocol::Role::point_receiver; }
  void set_interface_points(const protocol::InterfacePoints& points) final {
    model_.set_interface_points(points.x_m, points.z_m);
  }
  [[nodiscard]] std::vector<std::uint8_t> coverage(const protocol::CoverageQuery& query) const final {
    return model_.covers(query.x_m, query.z_m);
  }
  [[nodiscard]] InterfaceOperatorParts interface_operator() const final {
    return model_.interface_operator_factors();
  }
  /// The margin SemParticipant takes.
  [[nodiscard]] double stable_time_step() const final { return 0.98 * model_.time_step_limits().stability; }
  /// As SemParticipant: the coarse part's limit around coupled_fine_elements(), with the same margin.
  [[nodiscard]] double coarse_stable_time_step() final {
    return local_time_stepping_ ? 0.98 * model_.coupled_coarse_stability_limit() : 0.0;
  }
  void set_time_step_ratio(std::int64_t ratio) final {
    if (ratio != 1) model_.set_local_time_stepping(model_.coupled_fine_elements(), static_cast<int>(ratio));
  }
  void set_time_step(double time_step) final {
    model_.set_time_step(time_step);
    start(model_, time_step);
    initial_energy_ = model_.energy().total_mechanical();
    sample(model_);
  }
  void predict() final { model_.predict(); }
  void compute_free_acceleration() final { model_.compute_free_acceleration(); }
  void interface_acceleration(double* out) const final { model_.interface_acceleration(out); }
  void apply_interface_multipliers(const double* multipliers) final { model_.apply_interface_multipliers(multipliers); }
  void correct() final {
    model_.correct();
    sample(model_);
  }
  void interface_displacement(double* out) const final { model_.interface_displacement(out); }
  bool interface_velocity(double* out) const final {
    model_.interface_velocity(out);
    return true;
  }
  [[nodiscard]] std::map<std::string, double> energies() const final {
    return sem::energy_terms(model_.energy(), model_.multiplier_work());
  }
  void check_state() const final {
    // Nothing but the initial wave and the interface forces puts energy into the SEM.
    model_.check_state(10.0 * (initial_energy_ + std::abs(model_.multiplier_work())));
  }

 protected:
  /// Sets the initial state of `model` (its time step is set: `time_step`, s).
  virtual void start(sem::SemModel& model, double time_step) = 0;
  /// Records what the test measures, on the initial state and after every corrected level.
  virtual void sample(const sem::SemModel& model) = 0;

 private:
  sem::SemModel model_;
  bool local_time_stepping_ = false;
  double initial_energy_ = 0.0;
};

}  // namespace cosim::testing
