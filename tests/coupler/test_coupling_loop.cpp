// The coupling loop end to end: the coupler, the SEM participant and a second participant behind the same
// protocol (lumped point masses glued to the SEM at the interface points), in threads over the in-process
// transport and over ZeroMQ ipc. Checks the drift, the energy balance and that both transports give the
// same numbers bit for bit.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <exception>
#include <thread>

#include "cosim/common/config.hpp"
#include "cosim/common/coupled_participant.hpp"
#include "cosim/common/session.hpp"
#include "cosim/coupler/coupling_loop.hpp"
#include "cosim/sem/sem_participant.hpp"

namespace {

// A point owner with no stiffness: particles of mass m_i at the interface points (C2 = −I, M2 = diag(m)),
// one of them pushed by a Ricker force. Glued to the SEM by the multipliers, they are extra masses carried
// by the continuum.
class PointMasses final : public cosim::coupling::CoupledModel {
 public:
  PointMasses(std::vector<double> x, std::vector<double> z, double mass) : x_(std::move(x)), z_(std::move(z)), mass_(mass) {}
  cosim::protocol::Role role() const override { return cosim::protocol::Role::point_owner; }
  cosim::protocol::InterfacePoints interface_points() const override {
    cosim::protocol::InterfacePoints points;
    points.x_m = x_;
    points.z_m = z_;
    return points;
  }
  cosim::SparseTriplets interface_operator() const override {
    cosim::SparseTriplets h;
    h.n_rows = static_cast<std::int64_t>(2 * x_.size());
    for (std::int64_t r = 0; r < h.n_rows; ++r) h.add(r, r, 1.0 / mass_);  // C2 M2⁻¹ C2ᵀ = M2⁻¹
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
  }
  void interface_displacement(double* out) const override {
    for (std::size_t i = 0; i < u_.size(); ++i) out[i] = -u_[i];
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
  double dt_ = 0.0, time_ = 0.0, force_previous_ = 0.0, source_work_ = 0.0, multiplier_work_ = 0.0;
  std::vector<double> u_, v_, a_, du_, lambda_previous_;
  cosim::Ricker ricker_{1.0e5, 14.5, 0.08};
};

cosim::sem::SemConfig sem_config() {
  return cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[mesh]
xmin = -300.0
xmax = 300.0
zmin = -300.0
zmax = 0.0
element_size = 25.0
degree = 4
absorbing = ["left", "right", "bottom"]
[time]
duration = 0.3
dt = "auto"
[[receivers]]
name = "r150"
x = 150.0
z = 0.0
)",
                                                                            "loop.toml"));
}

struct LoopRun {
  cosim::coupler::CouplerResult coupler;
  std::vector<cosim::Seismogram> seismograms;
};

LoopRun run_loop(const std::string& url) {
  const std::string hash = cosim::protocol::configuration_hash("test_coupling_loop");
  cosim::coupler::CouplerSettings settings;
  settings.point_owner = "masses";
  settings.point_receiver = "sem";
  settings.config_hash = hash;
  settings.duration = 0.3;
  settings.energy_every = 5;
  settings.setup_timeout = std::chrono::milliseconds(60000);
  settings.step_timeout = std::chrono::milliseconds(30000);
  // Interface points at a spacing unrelated to the GLL points, on the surface and at depth.
  std::vector<double> x, z;
  for (double s = -52.0; s <= 60.0; s += 9.7) {
    x.push_back(s);
    z.push_back(0.0);
    x.push_back(s + 3.1);
    z.push_back(-41.3);
  }
  auto coupler_endpoint = cosim::transport::make_bound_endpoint(url);
  const auto sem_config_value = sem_config();
  cosim::sem::SemParticipant sem(sem_config_value, {});
  PointMasses masses(x, z, 5.0e4);  // 50 t per metre of thickness each, ~ one SEM element's mass
  std::exception_ptr sem_error, masses_error;
  cosim::coupling::ParticipantOptions sem_options{"sem", hash};
  cosim::coupling::ParticipantOptions masses_options{"masses", hash};
  std::thread sem_thread([&] {
    try {
      auto endpoint = cosim::transport::make_connected_endpoint(url, "sem");
      cosim::coupling::run_coupled_participant(*endpoint, sem, sem_options);
    } catch (...) {
      sem_error = std::current_exception();
    }
  });
  std::thread masses_thread([&] {
    try {
      auto endpoint = cosim::transport::make_connected_endpoint(url, "masses");
      cosim::coupling::run_coupled_participant(*endpoint, masses, masses_options);
    } catch (...) {
      masses_error = std::current_exception();
    }
  });
  LoopRun run;
  std::exception_ptr coupler_error;
  try {
    run.coupler = cosim::coupler::run_coupling(*coupler_endpoint, settings);
  } catch (...) {
    coupler_error = std::current_exception();
  }
  sem_thread.join();
  masses_thread.join();
  coupler_endpoint->close();
  if (coupler_error) std::rethrow_exception(coupler_error);
  if (sem_error) std::rethrow_exception(sem_error);
  if (masses_error) std::rethrow_exception(masses_error);
  run.seismograms = sem.seismograms();
  return run;
}

}  // namespace

TEST_CASE("coupling loop: drift at round-off, energy balanced, transports agree bit for bit",
          "[integration][coupler]") {
  const LoopRun inproc = run_loop("inproc-hub://loop-test");
  const LoopRun ipc = run_loop("ipc:///tmp/cosim-test-loop-" + std::to_string(::getpid()) + ".ipc");
  const auto& result = inproc.coupler;
  const auto& balance = result.energy.column("balance");
  const auto& source = result.energy.column("masses.source_work");
  const auto& sem_work = result.energy.column("sem.multiplier_work");
  const auto& mass_work = result.energy.column("masses.multiplier_work");
  double max_source = 0.0, worst_balance = 0.0, worst_interface_work = 0.0;
  for (std::size_t k = 0; k < balance.size(); ++k) {
    max_source = std::max(max_source, std::abs(source[k]));
    worst_balance = std::max(worst_balance, std::abs(balance[k]));
    worst_interface_work = std::max(worst_interface_work, std::abs(sem_work[k] + mass_work[k]));
  }
  double max_u = 0.0;
  for (double u : inproc.seismograms[0].uz) max_u = std::max(max_u, std::abs(u));
  std::printf("coupled loop: %lld steps of %.4g s, %lld multipliers; max drift %.3e m (max |uz| at r150 %.3e m); "
              "max |balance| / W_src %.3e; max |W_sem + W_masses| / W_src %.3e; H residual %.3e\n",
              static_cast<long long>(result.n_steps), result.time_step, static_cast<long long>(result.n_interface_rows),
              result.max_drift, max_u, worst_balance / max_source, worst_interface_work / max_source,
              result.max_relative_residual);
  // Accelerations agree exactly at every step, so displacements agree to round-off (DESIGN §3, item 5).
  CHECK(result.max_drift < 1e-11 * max_u);  // measured 5e-13 relative
  // The multipliers do no net work when the interface moves as one (exact up to the drift).
  CHECK(worst_interface_work / max_source < 1e-10);
  // Global balance of the two models (kinetic + strain + absorbed − source − interface work): O(dt²).
  CHECK(worst_balance / max_source < 5e-3);
  CHECK(result.max_relative_residual < 1e-12);
  // The same run over ZeroMQ: the same numbers, bit for bit.
  CHECK(ipc.coupler.last_multipliers == inproc.coupler.last_multipliers);
  CHECK(ipc.seismograms[0].uz == inproc.seismograms[0].uz);
  CHECK(ipc.coupler.energy.column("balance") == balance);
}
