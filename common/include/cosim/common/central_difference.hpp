#pragma once
// Explicit central-difference time stepping (Newmark β = 0, γ = ½), DESIGN §3, shared by every solver:
//   predict():  u⁺ = u + dt·v + dt²/2·a ;   v* = v + dt/2·a
//   (the solver then sets a⁺ = M⁻¹(F − K u⁺ − C_abs v*) − M⁻¹Cᵀ Λ into acceleration())
//   correct():  v⁺ = v* + dt/2·a⁺
// Between predict() and correct(), velocity() holds the half-step-corrected v*.
// The integrator knows nothing about the physics; it owns the three state vectors.

#include <cstddef>
#include <vector>

namespace cosim {

class CentralDifference {
 public:
  CentralDifference(std::size_t n_dofs, double time_step);

  void predict();
  void correct();

  [[nodiscard]] double time_step() const { return time_step_; }
  [[nodiscard]] std::size_t n_dofs() const { return displacement_.size(); }
  std::vector<double>& displacement() { return displacement_; }
  std::vector<double>& velocity() { return velocity_; }
  std::vector<double>& acceleration() { return acceleration_; }
  [[nodiscard]] const std::vector<double>& displacement() const { return displacement_; }
  [[nodiscard]] const std::vector<double>& velocity() const { return velocity_; }
  [[nodiscard]] const std::vector<double>& acceleration() const { return acceleration_; }

 private:
  double time_step_;
  std::vector<double> displacement_;
  std::vector<double> velocity_;
  std::vector<double> acceleration_;
};

}  // namespace cosim
