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
#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/runtime/session.hpp"
#include "cosim/coupler/coupling_loop.hpp"
#include "cosim/sem/sem_participant.hpp"
#include "../support/in_process_coupling.hpp"
#include "../support/results_record.hpp"
#include "point_masses.hpp"

namespace {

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
  const auto sem_config_value = sem_config();
  cosim::sem::SemParticipant sem(sem_config_value, {});
  cosim::testing::PointMasses masses(x, z, 5.0e4);  // 50 t per metre of thickness each, ~ one SEM element's mass
  cosim::runtime::ParticipantOptions sem_options;
  sem_options.name = "sem";
  sem_options.config_hash = hash;
  cosim::runtime::ParticipantOptions masses_options;
  masses_options.name = "masses";
  masses_options.config_hash = hash;
  LoopRun run;
  run.coupler = cosim::testing::run_in_process(url, settings, {{sem, sem_options}, {masses, masses_options}});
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
  {
    using namespace cosim::testing;
    const std::string what = "SEM + point masses (in-process)";
    record_result("coupling_loop.drift", result.max_drift, below(1e-11 * max_u), Unit::metre,
                  what + ": max interface drift |C1 U1 + C2 U2|", Shown::round_off);
    record_result("coupling_loop.interface_work", worst_interface_work / max_source, below(1e-10), Unit::ratio,
                  what + ": max |W_sem + W_masses| / max |source work| (the multipliers' net work)", Shown::round_off);
    record_result("coupling_loop.balance", worst_balance / max_source, below(5e-3), Unit::ratio,
                  what + ": max |energy balance| / max |source work|");
    record_result("coupling_loop.condensed_residual", result.max_relative_residual, below(1e-12), Unit::ratio,
                  what + ": max relative residual of the condensed system H Lambda = g", Shown::round_off);
  }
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
