// Each model at its own time step, closed and source-free (issue 15): a free 600 m × 600 m SEM box (no absorbing
// edge) with a buried DEM patch, an initial pulse in the SEM, the SEM at 2 levels per step of its own, 2·10⁴ of
// its steps in CI (10⁵ by hand, below). Nothing enters or leaves: the two models' kinetic + strain energy must stay constant (no secular
// change: the scheme is symplectic), and the interface drifts in displacement and velocity at round-off.
// The coupler, the SEM and the DEM run in threads of the test over the in-process transport.
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/dem/dem_participant.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"
#include "../support/in_process_coupling.hpp"
#include "../support/initial_wave_sem.hpp"
#include "../support/results_record.hpp"

namespace {

const char* const kMaterial = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
)";

// A displacement bump of 1 mm, A (1 − r²/R²)⁴ within R = 80 m of (100, −300) m, at rest: zero on the patch and its
// band, so that both models start tied (a Gaussian's tail there would be an initial mismatch, not a drift). The
// largest |u| and |v| of the SEM over the run are the drifts' scales.
class PulseSem final : public cosim::testing::InitialWaveSem {
 public:
  using InitialWaveSem::InitialWaveSem;
  double max_displacement = 0.0, max_velocity = 0.0;

 private:
  void start(cosim::sem::SemModel& model, double /*time_step*/) override {
    const auto& x = model.mesh().x();
    const auto& z = model.mesh().z();
    std::vector<double> u(2 * x.size(), 0.0), v(2 * x.size(), 0.0);
    for (std::size_t g = 0; g < x.size(); ++g) {
      const double s = ((x[g] - 100.0) * (x[g] - 100.0) + (z[g] + 300.0) * (z[g] + 300.0)) / (80.0 * 80.0);
      u[2 * g] = s < 1.0 ? 1e-3 * std::pow(1.0 - s, 4) : 0.0;
    }
    model.set_state(u, v);
  }
  void sample(const cosim::sem::SemModel& model) override {
    if (!model.at_coarse_level()) return;
    for (const double value : model.integrator().displacement()) max_displacement = std::max(max_displacement, std::abs(value));
    for (const double value : model.integrator().velocity()) max_velocity = std::max(max_velocity, std::abs(value));
  }
};

}  // namespace

TEST_CASE("each model at its own time step: a closed box with a buried patch, energy without drift over the SEM's steps",
          "[integration][coupler][multirate]") {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(200.0, 350.0, -350.0, -200.0, {});
  pu.overlap_width = 50.0;  // one SEM element; the DEM-only region [250, 300] x [-300, -250] is the hole
  pu.profile = cosim::WeightProfile::linear_ramp;
  pu.multipliers = cosim::MultiplierPlacement::band;
  pu.minimum = 0.05;
  const std::string sem_text = std::string(kMaterial) +
                               "[mesh]\nxmin = 0.0\nxmax = 600.0\nzmin = -600.0\nzmax = 0.0\nelement_size = 50.0\n"
                               "degree = 4\nabsorbing = []\n[time]\nduration = 1.0\ndt = \"auto\"\n";
  const std::string dem_text = std::string(kMaterial) +
                               "[packing]\ntype = \"triangular_lattice\"\nspacing = 2.5\norigin = [200.0, -200.0]\n"
                               "[packing.region]\ntype = \"rectangle\"\nxmin = 200.0\nxmax = 350.0\nzmin = -350.0\n"
                               "zmax = -200.0\n[time]\nduration = 1.0\ndt = \"auto\"\n";
  const auto sem_config = cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(sem_text, "box_sem.toml"));
  const auto dem_config = cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(dem_text, "box_dem.toml"));

  const std::string hash = cosim::protocol::configuration_hash("test_multirate_box");
  cosim::coupler::CouplerSettings settings;
  settings.point_owner = "dem";
  settings.point_receiver = "sem";
  settings.config_hash = hash;
  settings.safety_factor = 0.9;
  // COSIM_TEST_BOX_RATIO=1 runs the same box at one step (by hand, for comparison; the level step is then the
  // single-rate one).
  const char* ratio = std::getenv("COSIM_TEST_BOX_RATIO");
  settings.time_step_ratio = ratio != nullptr ? std::atoi(ratio) : 2;
  settings.energy_every = 100;
  settings.setup_timeout = std::chrono::milliseconds(120000);
  settings.step_timeout = std::chrono::milliseconds(60000);
  settings.progress_interval = 1e9;
  // The SEM's step is 2 levels. The level step is known after set-up: a first short run gives it.
  PulseSem probe_sem(sem_config, pu, true);
  cosim::dem::DemParticipant probe_dem(dem_config, pu);
  settings.duration = 1e-6;
  static std::atomic<int> counter{0};
  const auto run = [&](cosim::testing::InitialWaveSem& sem, cosim::dem::DemParticipant& dem) {
    const std::chrono::milliseconds setup_timeout(120000), step_timeout(60000);
    return cosim::testing::run_in_process(
        "inproc-hub://multirate-box-" + std::to_string(counter++), settings,
        {{sem, cosim::testing::participant_options("sem", hash, setup_timeout, step_timeout)},
         {dem, cosim::testing::participant_options("dem", hash, setup_timeout, step_timeout)}});
  };
  const double level_step = run(probe_sem, probe_dem).time_step;
  // 2·10⁴ SEM steps in CI (~50 s: 1.3 ms a level, most of it the band's 7400 rows: the solve and the SEM's
  // interpolation); COSIM_TEST_BOX_STEPS=100000 runs the issue's 10⁵ (~4 min; its numbers are in docs/COUPLING.md).
  const char* steps = std::getenv("COSIM_TEST_BOX_STEPS");
  const long n_coarse = steps != nullptr ? std::atol(steps) : 20000;
  settings.duration = static_cast<double>(2 * n_coarse) * level_step * (1.0 - 1e-12);
  PulseSem sem(sem_config, pu, true);
  cosim::dem::DemParticipant dem(dem_config, pu);
  const auto start = std::chrono::steady_clock::now();
  const cosim::coupler::CouplerResult result = run(sem, dem);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  REQUIRE(result.time_step_ratio == settings.time_step_ratio);
  REQUIRE(result.n_steps == 2 * n_coarse);

  const auto& table = result.energy;
  const auto column = [&](const std::string& name) {
    const auto it = std::find(table.columns.begin(), table.columns.end(), name);
    REQUIRE(it != table.columns.end());
    return static_cast<std::size_t>(it - table.columns.begin());
  };
  const std::vector<double>& mechanical = table.values[column("total_mechanical")];
  const double initial = mechanical.front();
  const std::size_t n_rows = mechanical.size(), quarter = n_rows / 4;
  double first = 0.0, last = 0.0, largest_change = 0.0;
  for (std::size_t k = 0; k < n_rows; ++k) {
    const double e = mechanical[k];
    largest_change = std::max(largest_change, std::abs(e - initial));
    if (k < quarter) first += e;
    if (k >= n_rows - quarter) last += e;
  }
  const double drift_of_mean = std::abs(last - first) / static_cast<double>(quarter) / initial;
  const double u_drift = result.max_drift / sem.max_displacement;
  const double v_drift = result.max_velocity_drift / sem.max_velocity;
  std::printf("closed box, SEM at %d level(s) per step, %ld levels of %.4e s (%.1f s simulated) in %.0f s wall: "
              "energy %.4e J/m, largest change %.3e of it, drift of the mean %.3e; interface drift %.3e max|u|, "
              "velocity drift %.3e max|v|\n",
              settings.time_step_ratio, static_cast<long>(result.n_steps), level_step,
              static_cast<double>(result.n_steps) * level_step, seconds, initial, largest_change / initial,
              drift_of_mean, u_drift, v_drift);
  using namespace cosim::testing;
  const std::string key = "coupled_box.multirate_ratio2.steps" + std::to_string(n_coarse);
  const std::string what = "closed box with a buried patch, SEM at 2 levels per step, " + std::to_string(n_coarse) +
                           " SEM steps";
  record_result(key + ".energy_drift", drift_of_mean, below(1e-4), Unit::ratio,
                what + ": drift of the mean total energy (last quarter against the first)");
  record_result(key + ".energy_change", largest_change / initial, below(1e-2), Unit::ratio,
                what + ": largest change of the total energy (the O(dt²) oscillation of central differences)");
  record_result(key + ".displacement_drift", u_drift, below(1e-10), Unit::ratio,
                what + ": max |C1 U1 + C2 U2| / max |u|", Shown::round_off);
  record_result(key + ".velocity_drift", v_drift, below(1e-10), Unit::ratio,
                what + ": max |C1 V1 + C2 V2| / max |v|", Shown::round_off);
  CHECK(drift_of_mean < 1e-4);
  CHECK(largest_change / initial < 1e-2);
  CHECK(u_drift < 1e-10);
  CHECK(v_drift < 1e-10);
}
