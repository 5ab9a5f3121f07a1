// Lamb's problem coupled (configs/lamb_coupled.toml, _small.toml, _small_fine.toml, _small_seed.toml): `coupler
// run` with sem_solver and dem_solver as separate processes, against the monolithic SEM of the same mesh
// (configs/lamb_sem*.toml) and the exact solution. Asserted: the interface drift at round-off and the global
// energy balance; the targets at x1000 (2 % against monolithic, 3 % against Lamb) on the reference
// problem and in the CI box with the 5 m and the 2.5 m lattice; the seed's scheme (constant α = ½, multipliers on
// Γ only) in the CI box, a regression bound.
// The running and scoring is tests/support/coupled_lamb.hpp.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "../support/coupled_lamb.hpp"

namespace {

using cosim::testing::at_most;
using cosim::testing::below;
using cosim::testing::report_target;

// The table's name of a configuration: "lamb_coupled_small_seed.toml" -> "small_seed".
std::string case_key(const std::string& config_name) {
  const std::string stem = config_name.substr(0, config_name.size() - std::string(".toml").size());
  const std::string prefix = "lamb_coupled_";
  return stem.rfind(prefix, 0) == 0 ? stem.substr(prefix.size()) : stem;
}

// Runs `coupler run` on configs/<config_name> (the CI box) and checks the coupled SEM's misfits at x1000 against
// `mono_bound` (vs the monolithic SEM) and `exact_bound` (vs Lamb): the 2 % and 3 %, or a regression bound.
void check_coupled_lamb(const std::string& config_name, double mono_bound = 0.02, double exact_bound = 0.03) {
  const auto score = cosim::testing::run_coupled_lamb(config_name, "lamb_sem_small.toml",
                                                      {{"sem", "x250"}, {"sem", "x1000"}});
  const std::string key = "coupled_lamb." + case_key(config_name);
  cosim::testing::record_drift(key, config_name, score, below(1e-15));
  cosim::testing::record_balance(key, config_name, score, below(2e-3));
  CHECK(score.max_drift_m < 1e-15);     // displacements ~2e-6 m: measured 1.2e-18 (round-off)
  CHECK(score.balance_ratio < 2e-3);    // O(dt²) of the trapezoidal work sums: measured 1.4e-4
  // x250, before the patch: what differs from the monolithic run is the wave reflected by the coupling zone.
  const auto& m = score.at("x1000");
  std::printf("x1000, coupled against monolithic SEM and against Lamb:\n");
  report_target("vs monolithic uz", m.vs_mono_uz, 0.02);
  report_target("vs monolithic ux", m.vs_mono_ux, 0.02);
  report_target("vs Lamb uz", m.vs_exact_uz, 0.03);
  report_target("vs Lamb ux", m.vs_exact_ux, 0.03);
  cosim::testing::record_misfits_vs_monolithic(key, config_name, m, mono_bound);
  cosim::testing::record_misfits_vs_lamb(key, config_name, m, exact_bound);
  CHECK(m.vs_mono_uz <= mono_bound);
  CHECK(m.vs_mono_ux <= mono_bound);
  CHECK(m.vs_exact_uz <= exact_bound);
  CHECK(m.vs_exact_ux <= exact_bound);
}

}  // namespace

TEST_CASE("coupled DEM-SEM Lamb, 5 m lattice: the issue's accuracy targets at x1000", "[integration][coupler][lamb]") {
  check_coupled_lamb("lamb_coupled_small.toml");
  // The ramp, multipliers over the band: measured 0.26 / 0.30 % against the monolithic SEM and 0.61 / 0.60 %
  // against Lamb (with the seed's scheme, the test below: 2.93 / 2.86 and 2.97 / 2.88 %).
}

TEST_CASE("coupled DEM-SEM Lamb, 5 m lattice, the seed's scheme (constant 1/2, multipliers on Gamma)",
          "[integration][coupler][lamb]") {
  check_coupled_lamb("lamb_coupled_small_seed.toml", 0.034, 0.034);
  // Measured 2.93 / 2.86 % against the monolithic SEM and 2.97 / 2.88 % against Lamb at x1000: the 2 % target
  // is missed. This patch is shallow (200 m, its DEM-only part 140 m: about one Rayleigh wavelength at fc), so
  // the wave runs along Γ1's horizontal edge, whose multipliers sit 2.9 m inside the band, and the band's halves,
  // tied on Γ only, ring. Regression bounds ~15 % above the measured values (before the one-spacing multiplier
  // window the bottom of Γ1 had no multiplier at all: 11.9 / 12.7 %).
}

TEST_CASE("coupled DEM-SEM Lamb, 2.5 m lattice: the issue's accuracy targets at x1000", "[integration][coupler][lamb]") {
  check_coupled_lamb("lamb_coupled_small_fine.toml");
  // Measured 0.44 / 0.44 % against the monolithic SEM and 0.27 / 0.21 % against Lamb (the seed's scheme:
  // 0.28 / 0.37 and 0.52 / 0.58 %; both with the lattice's free-surface mass correction).
}

TEST_CASE("coupled DEM-SEM Lamb: the reference problem of the README main job (verifications 1 3 4)",
          "[integration][coupler][lamb]") {
  // configs/lamb_coupled.toml at its default resolution (SEM 20 m / N = 4 in the 4 km box, 5 m lattice patch
  // [300, 900] x [-400, 0], band 60 m, the ramp, multipliers over the band) against configs/lamb_sem.toml and
  // Lamb: ~35 s + 16 s here.
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled.toml", "lamb_sem.toml",
                                                      {{"sem", "x250"}, {"dem", "x500"}, {"sem", "x1000"},
                                                       {"sem", "x1500"}});
  std::printf("reference problem: drift %.3e m of max |u| %.3e m; balance %.3e of the source work\n",
              score.max_drift_m, score.max_receiver_displacement_m, score.balance_ratio);
  const std::string key = "coupled_lamb.reference", what = "lamb_coupled.toml";
  cosim::testing::record_drift(key, what, score, at_most(1e-10 * score.max_receiver_displacement_m));
  cosim::testing::record_balance(key, what, score, at_most(1e-3));
  CHECK(score.max_drift_m <= 1e-10 * score.max_receiver_displacement_m);  // measured ~1e-18 m of ~1e-5 m
  CHECK(score.balance_ratio <= 1e-3);                                     // measured 1.4e-4
  for (const char* name : {"x1000", "x1500"}) {
    const auto& m = score.at(name);
    std::printf("%s, coupled against monolithic SEM and against Lamb:\n", name);
    report_target("vs monolithic uz", m.vs_mono_uz, 0.02);
    report_target("vs monolithic ux", m.vs_mono_ux, 0.02);
    if (std::string(name) == "x1000") {
      report_target("vs Lamb uz", m.vs_exact_uz, 0.03);
      report_target("vs Lamb ux", m.vs_exact_ux, 0.03);
    }
  }
  const auto& x1000 = score.at("x1000");
  const auto& x1500 = score.at("x1500");
  // The targets, met: measured 0.32 / 0.38 % against the monolithic SEM at x1000, 0.29 / 0.33 % at
  // x1500, 0.69 / 0.71 % against Lamb at x1000. (The seed's scheme, constant ½ and multipliers on Γ: 0.73 / 0.94,
  // 0.57 / 0.60 and 1.15 / 1.24 %; before the lattice's free-surface mass correction, docs/DEM.md, 3.37 / 3.33,
  // 3.36 / 3.34 and 3.81 / 3.76 %.)
  cosim::testing::record_misfits_vs_monolithic(key, what, x1000, 0.02);
  cosim::testing::record_misfits_vs_monolithic(key, what, x1500, 0.02);
  cosim::testing::record_misfits_vs_lamb(key, what, x1000, 0.03);
  CHECK(x1000.vs_mono_uz <= 0.02);
  CHECK(x1000.vs_mono_ux <= 0.02);
  CHECK(x1500.vs_mono_uz <= 0.02);
  CHECK(x1500.vs_mono_ux <= 0.02);
  CHECK(x1000.vs_exact_uz <= 0.03);
  CHECK(x1000.vs_exact_ux <= 0.03);
  const auto& x250 = score.at("x250");
  // The coupling zone's reflection, before the patch: 0.24 / 0.23 % (the seed's scheme 1.76 / 1.76 %).
  cosim::testing::record_misfits_vs_monolithic(key, what, x250, 0.005);
  CHECK(x250.vs_mono_uz <= 0.005);
  CHECK(x250.vs_mono_ux <= 0.005);
}

TEST_CASE("coupled DEM-SEM Lamb: stable at 0.95 of the participants' smallest stable step (band scheme)",
          "[integration][coupler][lamb]") {
  // Tied over the band (C Ü = 0 at every level, from a state with C U = C U̇ = 0), the coupled problem is the
  // two models' problem restricted to the subspace C U = 0. Its largest ω² is the maximum of the Rayleigh quotient
  // Uᵀ K U / Uᵀ M U over that subspace, which cannot exceed the maximum over all U, i.e. the larger of the
  // participants' own (each measures its α-weighted operator's): the coupled stable step is at least the smaller
  // participant's. The Lamb configurations use 0.44 of it; this runs configs/lamb_coupled_small.toml at 0.95 for
  // its whole 0.85 s (~1320 levels). An unstable mode would grow from round-off to the wave's amplitude within
  // these levels unless it grew by < 3 % a level: the solvers stop on a non-finite state, or the balance and the
  // displacements explode. (A configured dt above the participants' limits is refused, so this is the margin.)
  const std::string source = COSIM_SOURCE_DIR;
  std::ifstream in(source + "/configs/lamb_coupled_small.toml");
  REQUIRE(in.good());
  std::stringstream text;
  text << in.rdbuf();
  std::string config = text.str();
  const std::string key = "safety_factor = 0.44";
  const auto at = config.find(key);
  REQUIRE(at != std::string::npos);
  config.replace(at, key.size(), "safety_factor = 0.95");
  const std::string directory = std::string(COSIM_BINARY_DIR) + "/test_lamb_coupled_configs";  // not the output
  std::filesystem::create_directories(directory);
  const std::string file = directory + "/lamb_coupled_small_dt095.toml";
  std::ofstream(file) << config;
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled_small_dt095.toml", "lamb_sem_small.toml",
                                                      {{"sem", "x250"}, {"sem", "x1000"}}, "test_lamb_coupled",
                                                      "sem", file);
  std::printf("safety factor 0.95: max |u| %.3e m, balance %.3e, drift %.3e m\n", score.max_receiver_displacement_m,
              score.balance_ratio, score.max_drift_m);
  const std::string record_key = "coupled_lamb.small_dt095", what = "lamb_coupled_small.toml at safety factor 0.95";
  cosim::testing::record_drift(record_key, what, score, below(1e-15));
  cosim::testing::record_balance(record_key, what, score, below(2e-3));
  cosim::testing::record_result(record_key + ".max_displacement", score.max_receiver_displacement_m, below(2.5e-6),
                                cosim::testing::Unit::metre, what + ": max |u| at x250 and x1000 (no growing mode)");
  cosim::testing::record_result(record_key + ".x1000.vs_monolithic.uz", score.at("x1000").vs_mono_uz, below(0.02),
                                cosim::testing::Unit::fraction,
                                what + ": x1000 (sem) uz against the monolithic SEM, relative L2");
  CHECK(score.max_drift_m < 1e-15);
  CHECK(score.balance_ratio < 2e-3);                       // measured 5.8e-4, O(dt²) (at 0.44: 1.25e-4)
  CHECK(score.max_receiver_displacement_m < 2.5e-6);       // the wave's own peak, 2.04e-6 m at 0.44
  CHECK(score.at("x1000").vs_mono_uz < 0.02);  // measured 1.43 % (0.44: 0.25 %): the larger step's dispersion
}
