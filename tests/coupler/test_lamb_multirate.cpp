// Each model at its own time step (issue 15; docs/THEORY.md, "Each model at its own time step"): coupled Lamb in the
// CI box with the SEM taking one step of its own every 2 levels (configs/lamb_coupled_multirate_small.toml),
// against the monolithic SEM at the SEM's own step and Lamb's solution; [coupling] time_step_ratio = "auto" where
// no participant gains (the 5 m lattice) is the single-rate run bit for bit; what cannot take steps of its own is
// refused at set-up, naming the key. The running and scoring is tests/support/coupled_lamb.hpp.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "../support/coupled_lamb.hpp"
#include "../support/mpi_runs.hpp"

namespace {

namespace fs = std::filesystem;
using cosim::testing::at_most;

const fs::path kDir = fs::path(COSIM_BINARY_DIR) / "test_lamb_multirate";

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// configs/<name> with `from` replaced by `to` (once), written to kDir/<file>.
fs::path variant(const std::string& name, const std::string& from, const std::string& to, const std::string& file) {
  fs::create_directories(kDir);
  std::string text = read_text(fs::path(COSIM_SOURCE_DIR) / "configs" / name);
  const std::size_t at = text.find(from);
  REQUIRE(at != std::string::npos);
  text.replace(at, from.size(), to);
  const fs::path path = kDir / file;
  std::ofstream(path) << text;
  return path;
}

// `coupler run CONFIG --output DIR --quiet`; its exit code, and what it printed in `log`.
int run_coupler(const fs::path& config, const fs::path& output, std::string& log) {
  const fs::path log_file = output.string() + ".log";
  const std::string command = "rm -rf '" + output.string() + "' && timeout 600 " + std::string(COSIM_BINARY_DIR) +
                              "/bin/coupler run '" + config.string() + "' --output '" + output.string() +
                              "' --quiet > '" + log_file.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  log = read_text(log_file);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("each model at its own time step: coupled Lamb, 2.5 m lattice, the SEM at 2 levels per step (CI box)",
          "[integration][coupler][lamb][multirate]") {
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled_multirate_small.toml", "lamb_sem_small.toml",
                                                      {{"sem", "x250"}, {"sem", "x1000"}}, "test_lamb_multirate");
  // The monolithic SEM runs at the coupled SEM's sampling step, its own step here (0.44 of the coarse part's
  // stable step, as the standalone runs take it), twice the DEM's level step.
  const std::string key = "coupled_lamb.multirate_small", what = "lamb_coupled_multirate_small.toml (ratio 2)";
  const double drift_bound = 1e-10 * score.max_receiver_displacement_m;
  cosim::testing::record_drift(key, what, score, at_most(drift_bound));
  cosim::testing::record_balance(key, what, score, at_most(2e-3));
  CHECK(score.max_drift_m <= drift_bound);  // the ties hold at every level as in the single-rate run: round-off
  CHECK(score.balance_ratio <= 2e-3);       // O(dt²) of the trapezoidal work sums (single rate: 1.4e-4)
  const auto& x1000 = score.at("x1000");
  const auto& x250 = score.at("x250");
  std::printf("x1000 against the monolithic SEM at the SEM's step and against Lamb (targets 1 %% and 1.5 %%):\n");
  cosim::testing::report_target("vs monolithic uz", x1000.vs_mono_uz, 0.01);
  cosim::testing::report_target("vs monolithic ux", x1000.vs_mono_ux, 0.01);
  cosim::testing::report_target("vs Lamb uz", x1000.vs_exact_uz, 0.015);
  cosim::testing::report_target("vs Lamb ux", x1000.vs_exact_ux, 0.015);
  cosim::testing::record_misfits_vs_monolithic(key, what, x1000, 0.01);
  cosim::testing::record_misfits_vs_lamb(key, what, x1000, 0.015);
  cosim::testing::record_misfits_vs_monolithic(key, what, x250, 0.005);
  CHECK(x1000.vs_mono_uz <= 0.01);
  CHECK(x1000.vs_mono_ux <= 0.01);
  CHECK(x1000.vs_exact_uz <= 0.015);
  CHECK(x1000.vs_exact_ux <= 0.015);
  CHECK(x250.vs_mono_uz <= 0.005);  // before the patch: what the band reflects
  CHECK(x250.vs_mono_ux <= 0.005);
}

TEST_CASE("each model at its own time step: \"auto\" where no model gains is the single-rate run bit for bit",
          "[integration][coupler][multirate]") {
  // The 5 m lattice's stable step is above the SEM's: no ratio above 1 fits, and the SEM, which computed its
  // coarse part's stable step for the handshake, steps as in the single-rate run.
  const fs::path plain = kDir / "small_plain.toml", automatic = kDir / "small_auto.toml";
  variant("lamb_coupled_small.toml", "energy_every = 10", "energy_every = 10", "small_plain.toml");
  variant("lamb_coupled_small.toml", "energy_every = 10", "energy_every = 10\ntime_step_ratio = \"auto\"",
          "small_auto.toml");
  std::string plain_log, auto_log;
  REQUIRE(run_coupler(plain, kDir / "small_plain", plain_log) == 0);
  REQUIRE(run_coupler(automatic, kDir / "small_auto", auto_log) == 0);
  const double seismograms = cosim::testing::seismogram_difference((kDir / "small_plain" / "sem").string(),
                                                                   (kDir / "small_auto" / "sem").string());
  const double dem = cosim::testing::seismogram_difference((kDir / "small_plain" / "dem").string(),
                                                           (kDir / "small_auto" / "dem").string());
  std::printf("time_step_ratio = \"auto\" on the 5 m lattice: SEM seismograms differ by %.3g, DEM's by %.3g\n",
              seismograms, dem);
  cosim::testing::record_result("coupled_lamb.multirate_auto_ratio1.seismograms", std::max(seismograms, dem),
                                cosim::testing::equal_to(0.0), cosim::testing::Unit::ratio,
                                "lamb_coupled_small.toml with time_step_ratio = \"auto\" (ratio 1): max relative "
                                "difference from the run without the key");
  CHECK(seismograms == 0.0);
  CHECK(dem == 0.0);
}

TEST_CASE("each model at its own time step: what cannot take steps of its own is refused at set-up",
          "[integration][coupler][multirate][bad_input]") {
  std::string log;
  // The SEM as the point owner (an SEM patch in an SEM) steps at every level.
  const fs::path owner = variant("lamb_coupled_sem_sem_small.toml", "energy_every = 10",
                                 "energy_every = 10\ntime_step_ratio = 2", "sem_owner.toml");
  CHECK(run_coupler(owner, kDir / "sem_owner", log) != 0);
  std::printf("SEM as the point owner, time_step_ratio = 2:\n%s\n", log.c_str());
  CHECK(log.find("takes steps of its own only as the point receiver") != std::string::npos);
  CHECK(log.find("time_step_ratio") != std::string::npos);
  // A ratio whose SEM step would exceed its coarse stable step, at a configured dt.
  const fs::path too_long = variant("lamb_coupled_small.toml", "dt = \"auto\"", "dt = 2.9e-4\ntime_step_ratio = 5",
                                    "too_long.toml");
  CHECK(run_coupler(too_long, kDir / "too_long", log) != 0);
  std::printf("time_step_ratio = 5 at dt = 2.9e-4 s:\n%s\n", log.c_str());
  CHECK(log.find("time_step_ratio = 5 with dt = 0.00029 s gives 'sem' steps of 0.00145 s, above its coarse stable "
                 "step") != std::string::npos);
}
