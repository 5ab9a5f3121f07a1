#pragma once
// A second participant behind the coupling protocol, for tests of the coupler (DESIGN §6, item 7: the same
// coupler with another participant): point masses with no stiffness at the interface points, one of them
// pushed by a Ricker force. Point owner, C2 = −I, M2 = diag(m). Glued to the SEM by the multipliers, they are
// extra masses carried by the continuum.

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/common/ricker.hpp"

namespace cosim::testing {

class PointMasses final : public cosim::runtime::CoupledModel {
 public:
  PointMasses(std::vector<double> x, std::vector<double> z, double mass) : x_(std::move(x)), z_(std::move(z)), mass_(mass) {}
  cosim::protocol::Role role() const override { return cosim::protocol::Role::point_owner; }
  cosim::protocol::InterfacePoints interface_points() const override {
    cosim::protocol::InterfacePoints points;
    points.x_m = x_;
    points.z_m = z_;
    return points;
  }
  cosim::InterfaceOperatorParts interface_operator() const override {
    cosim::InterfaceOperatorParts h;
    h.matrix.n_rows = static_cast<std::int64_t>(2 * x_.size());
    for (std::int64_t r = 0; r < h.matrix.n_rows; ++r) h.matrix.add(r, r, 1.0 / mass_);  // C2 M2⁻¹ C2ᵀ = M2⁻¹
    return h;
  }
  double stable_time_step() const override { return 1.0; }  // no stiffness: no limit of its own
  void set_time_step(double time_step) override {
    dt_ = time_step;
    const std::size_t n = 2 * x_.size();
    u_.assign(n, 0.0);
    v_.assign(n, 0.0);
    a_.assign(n, 0.0);
    du_.assign(n, 0.0);
    lambda_previous_.assign(n, 0.0);
    time_ = 0.0;
    level_ = 0;
    force_previous_ = force(0.0);
    a_[1] = force_previous_ / mass_;
  }
  void predict() override {
    for (std::size_t i = 0; i < u_.size(); ++i) {
      du_[i] = dt_ * v_[i] + 0.5 * dt_ * dt_ * a_[i];
      u_[i] += du_[i];
      v_[i] += 0.5 * dt_ * a_[i];
    }
  }
  void compute_free_acceleration() override {
    std::fill(a_.begin(), a_.end(), 0.0);
    const double f = force(time_ + dt_);
    a_[1] = f / mass_;  // vertical force on the first particle
    source_work_ += 0.5 * (force_previous_ + f) * du_[1];
    force_previous_ = f;
  }
  void interface_acceleration(double* out) const override {
    for (std::size_t i = 0; i < a_.size(); ++i) out[i] = -a_[i];  // C2 ã2 = −ã2
  }
  void apply_interface_multipliers(const double* lambda) override {
    for (std::size_t i = 0; i < a_.size(); ++i) {
      a_[i] += lambda[i] / mass_;  // ã − M2⁻¹ C2ᵀ Λ with C2 = −I
      multiplier_work_ += 0.5 * (lambda_previous_[i] + lambda[i]) * du_[i];  // force +Λ on the particles
      lambda_previous_[i] = lambda[i];
    }
  }
  void correct() override {
    for (std::size_t i = 0; i < v_.size(); ++i) v_[i] += 0.5 * dt_ * a_[i];
    time_ += dt_;
    ++level_;
    if (level_ == crash_at_level) std::abort();         // fault injection for the coupler's tests
    if (level_ == freeze_at_level) std::raise(SIGSTOP);
  }
  long crash_at_level = -1;   ///< abort() after this time level (tests of crash handling)
  long freeze_at_level = -1;  ///< SIGSTOP itself after this time level (tests of a peer that stops answering)
  void interface_displacement(double* out) const override {
    for (std::size_t i = 0; i < u_.size(); ++i) out[i] = -u_[i];
  }
  bool interface_velocity(double* out) const override {
    for (std::size_t i = 0; i < v_.size(); ++i) out[i] = -v_[i];
    return true;
  }
  std::map<std::string, double> energies() const override {
    double kinetic = 0.0;
    for (double v : v_) kinetic += 0.5 * mass_ * v * v;
    return {{"kinetic", kinetic}, {"source_work", source_work_}, {"multiplier_work", multiplier_work_}};
  }

 private:
  double force(double t) const { return -ricker_(t); }  // downward for F > 0
  std::vector<double> x_, z_;
  double mass_;
  long level_ = 0;
  double dt_ = 0.0, time_ = 0.0, force_previous_ = 0.0, source_work_ = 0.0, multiplier_work_ = 0.0;
  std::vector<double> u_, v_, a_, du_, lambda_previous_;
  cosim::Ricker ricker_{1.0e5, 14.5, 0.08};
};

}  // namespace cosim::testing
