// Swapping a solver (issue 4, verification item 6; DESIGN §2): the same coupler, unchanged, runs Lamb's problem
// with (a) the SEM and a random Voronoi DEM patch (configs/lamb_coupled_voronoi*.toml) and (b) the SEM and a
// second SEM instance on a non-matching 8 m mesh as the patch, owning the multipliers at its GLL points on
// Γ1 ∪ Γ2 (configs/lamb_coupled_sem_sem*.toml). Each run is scored like the lattice runs
// (tests/support/coupled_lamb.hpp): drift, energy balance, misfits against the monolithic SEM of the same mesh
// and against Lamb. The issue's targets: drift ≤ 1e-10 max|u|, balance ≤ 1e-3, at x1000 ≤ 2 % against the
// monolithic SEM and ≤ 3 % against Lamb, asserted for both swaps (docs/COUPLING.md gives the numbers).
#include <catch2/catch.hpp>

#include "../support/coupled_lamb.hpp"

namespace {

using cosim::testing::report_target;

// The issue's targets for a swapped run: drift and energy balance, and at x1000 2 % against the monolithic SEM
// and 3 % against Lamb (printed, then asserted); at the reference size also 2 % against the monolithic SEM at
// x1500, where the monolithic run's own Stacey edges cost it a few per cent against Lamb.
// Records what it asserts under `key` (docs/RESULTS.md), `what` naming the configuration.
void check_issue_targets(const cosim::testing::CoupledLambScore& score, bool with_x1500, const std::string& key,
                         const std::string& what) {
  cosim::testing::record_drift(key, what, score,
                               cosim::testing::at_most(1e-10 * score.max_receiver_displacement_m));
  cosim::testing::record_balance(key, what, score, cosim::testing::at_most(1e-3));
  CHECK(score.max_drift_m <= 1e-10 * score.max_receiver_displacement_m);
  CHECK(score.balance_ratio <= 1e-3);
  const auto& m = score.at("x1000");
  std::printf("x1000, coupled against monolithic SEM and against Lamb:\n");
  report_target("vs monolithic uz", m.vs_mono_uz, 0.02);
  report_target("vs monolithic ux", m.vs_mono_ux, 0.02);
  report_target("vs Lamb uz", m.vs_exact_uz, 0.03);
  report_target("vs Lamb ux", m.vs_exact_ux, 0.03);
  cosim::testing::record_misfits_vs_monolithic(key, what, m, 0.02);
  cosim::testing::record_misfits_vs_lamb(key, what, m, 0.03);
  CHECK(m.vs_mono_uz <= 0.02);
  CHECK(m.vs_mono_ux <= 0.02);
  CHECK(m.vs_exact_uz <= 0.03);
  CHECK(m.vs_exact_ux <= 0.03);
  if (with_x1500) {
    const auto& x1500 = score.at("x1500");
    cosim::testing::record_misfits_vs_monolithic(key, what, x1500, 0.02);
    CHECK(x1500.vs_mono_uz <= 0.02);
    CHECK(x1500.vs_mono_ux <= 0.02);
  }
}

}  // namespace

TEST_CASE("swapping SEM + SEM (non-matching patch mesh owns the multipliers): Lamb CI-sized",
          "[integration][coupler][lamb][swap]") {
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled_sem_sem_small.toml", "lamb_sem_small.toml",
                                                      {{"sem", "x250"}, {"patch", "x500"}, {"sem", "x1000"}},
                                                      "test_lamb_swapping");
  // Measured 1.85 / 1.84 % against the monolithic SEM and 1.50 / 1.48 % against Lamb (x250: 4.57 / 4.99 %),
  // with each SEM element integrating its own side's α on the band's edges: the issue's targets are met and
  // asserted. (With the per-GLL-point weight: 3.37 / 3.30 % and 3.01 / 2.95 %, regression bounds 4.0 / 3.6 %;
  // the difference is a +150 µs lag of the transmitted wave that the per-point weight adds.)
  check_issue_targets(score, false, "swapping.sem_sem_small", "lamb_coupled_sem_sem_small.toml");
}

TEST_CASE("swapping SEM + Voronoi DEM: Lamb CI-sized", "[integration][coupler][lamb][swap]") {
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled_voronoi_small.toml", "lamb_sem_small.toml",
                                                      {{"sem", "x250"}, {"dem", "x500"}, {"sem", "x1000"}},
                                                      "test_lamb_swapping");
  // Seeds moved by up to 0.10 a (as configs/lamb_dem_voronoi.toml); the ramp, multipliers over the band, where
  // the DEM's links take the affine link law (affine_link_parameters). Measured 0.63 / 0.63 % against the
  // monolithic SEM and 0.75 / 0.72 % against Lamb: the targets are met. (Other realisations, seeds 1 and 7:
  // 1.36 and 1.69 %. With the calibrated, relaxed law in the tied band: 2.66 / 2.69 %, an early arrival of
  // 0.25 ms; with the seed's scheme, constant ½ and multipliers on Γ: 8.84 / 8.68 %, a delay of 0.8 ms.)
  check_issue_targets(score, false, "swapping.voronoi_small", "lamb_coupled_voronoi_small.toml");
}

TEST_CASE("swapping SEM + SEM: Lamb reference size", "[integration][coupler][lamb][swap][slow]") {
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled_sem_sem.toml", "lamb_sem.toml",
                                                      {{"sem", "x250"}, {"patch", "x500"}, {"sem", "x1000"},
                                                       {"sem", "x1500"}},
                                                      "test_lamb_swapping");
  // Measured with the element-wise partition of unity (80.6 s for `coupler run`): x1000 1.74 / 1.78 % against the
  // monolithic SEM and 1.42 / 1.44 % against Lamb, x1500 1.73 / 1.77 % against the monolithic SEM: the targets are
  // met (with the former per-point weights: 3.18 / 3.22 % and 2.82 / 2.86 % at x1000).
  check_issue_targets(score, true, "swapping.sem_sem", "lamb_coupled_sem_sem.toml");
}

TEST_CASE("swapping SEM + Voronoi DEM: Lamb reference size", "[integration][coupler][lamb][swap][slow]") {
  const auto score = cosim::testing::run_coupled_lamb("lamb_coupled_voronoi.toml", "lamb_sem.toml",
                                                      {{"sem", "x250"}, {"dem", "x500"}, {"sem", "x1000"},
                                                       {"sem", "x1500"}},
                                                      "test_lamb_swapping");
  // Seeds moved by up to 0.10 a; the ramp, multipliers over the band, the affine link law there. Measured (38 s
  // for `coupler run`): x1000 0.48 / 0.50 % against the monolithic SEM and 0.59 / 0.64 % against Lamb, x1500
  // 0.43 / 0.48 % against the monolithic SEM: the targets are met. (The relaxed law in the band: 2.66 / 2.88 %;
  // the seed's scheme: 10.51 / 10.39 %.)
  check_issue_targets(score, true, "swapping.voronoi", "lamb_coupled_voronoi.toml");
}
