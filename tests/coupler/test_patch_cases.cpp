// A DEM patch anywhere (issue 11, verification): Lamb's half-space with the patch buried, tilted, holding the
// source, or reaching the free surface at an angle (configs/patches/*.toml, written by
// scripts/make_patch_configs.py), each against the monolithic SEM of the same mesh without the hole, run at the
// coupled time step; uz and ux separately, relative L2 over the whole record.
//
// Targets: receivers outside the patch (surface and buried) ≤ 1 % (Voronoi ≤ 2 %), inside the DEM ≤ 3 %;
// drift ≤ 1e-10 max|u|; energy balance ≤ 1e-3 of the source work. The same coupling defaults in every case
// (60 m band, linear ramp, tied wherever both models are). The CI cases use a 2.5 m lattice: at 5 m (~10
// particles per shortest S wavelength of the 14.5 Hz source) the lattice's own dispersion on the body waves
// that cross the patch is 1-3 % at the buried receivers behind it (present for the surface patch of the Lamb
// configurations too), halving the spacing divides it by ~3 (docs/COUPLING.md, "Patches of any shape").
//
//   build/bin/test_coupler "[patches]" -s           (CI, ~3 min)
//   build/bin/test_coupler "[patches][slow]" -s     (the fault at 1.25 m)
#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "../support/coupled_lamb.hpp"

namespace {

using cosim::testing::report_target;
using cosim::testing::ScoredReceiver;
using cosim::testing::at_most;

struct Expected {
  std::string name;
  double bound;        ///< asserted
  double target;       ///< the issue's
};

void check_case(const std::string& config, const std::vector<ScoredReceiver>& receivers,
                const std::vector<Expected>& expected, const std::string& source_participant = "sem",
                const std::string& config_file = "") {
  const std::string mono = config.substr(0, config.size() - 5) + "_sem.toml";
  const auto score = cosim::testing::run_coupled_lamb(config, mono, receivers, "test_patch_cases", source_participant,
                                                      config_file);
  std::printf("%s: drift %.3e m = %.2e max|u|; balance %.3e of the source work\n", config.c_str(), score.max_drift_m,
              score.max_drift_m / score.max_receiver_displacement_m, score.balance_ratio);
  // Recorded for docs/RESULTS.md under patches.<the configuration file's stem>.
  const std::string what = config_file.empty() ? config : std::filesystem::path(config_file).filename().string();
  const std::string key = "patches." + std::filesystem::path(what).stem().string();
  cosim::testing::record_drift(key, what, score, at_most(1e-10 * score.max_receiver_displacement_m));
  cosim::testing::record_balance(key, what, score, at_most(1e-3));
  CHECK(score.max_drift_m <= 1e-10 * score.max_receiver_displacement_m);
  CHECK(score.balance_ratio <= 1e-3);
  for (const Expected& e : expected) {
    const auto& m = score.at(e.name);
    std::printf("%s against the monolithic SEM:\n", e.name.c_str());
    report_target("uz", m.vs_mono_uz, e.target);
    report_target("ux", m.vs_mono_ux, e.target);
    char target_note[96] = "";
    if (e.bound != e.target) {
      std::snprintf(target_note, sizeof target_note, " (a regression bound: the issue's target is %g %%)",
                    100.0 * e.target);
    }
    cosim::testing::record_misfits_vs_monolithic(key, what + target_note, m, e.bound);
    CHECK(m.vs_mono_uz <= e.bound);
    CHECK(m.vs_mono_ux <= e.bound);
  }
}

}  // namespace

TEST_CASE("patch cases: a buried rectangle, lattice", "[integration][coupler][patches]") {
  // Measured (2.5 m, 0.268 ms): x250 0.02 / 0.03, x450 0.01 / 0.04, x1000 0.04 / 0.04, b1000_250 0.45 / 0.44,
  // b200_400 0.07 / 0.09 %; inside 0.38 / 0.55 %.
  check_case("patches/buried.toml",
             {{"sem", "x250"}, {"sem", "x450"}, {"sem", "x1000"}, {"sem", "b1000_250"}, {"sem", "b200_400"},
              {"dem", "centre"}},
             {{"x250", 0.01, 0.01}, {"x450", 0.01, 0.01}, {"x1000", 0.01, 0.01}, {"b1000_250", 0.01, 0.01},
              {"b200_400", 0.01, 0.01}, {"centre", 0.03, 0.03}});
}

TEST_CASE("patch cases: a buried rectangle, Voronoi packing", "[integration][coupler][patches]") {
  // Measured (2.5 m seeds moved by <= 0.10 a): outside 0.11-1.17 %, inside 0.97 / 0.61 %.
  check_case("patches/buried_voronoi.toml",
             {{"sem", "x250"}, {"sem", "x450"}, {"sem", "x1000"}, {"sem", "b1000_250"}, {"sem", "b200_400"},
              {"dem", "centre"}},
             {{"x250", 0.02, 0.02}, {"x450", 0.02, 0.02}, {"x1000", 0.02, 0.02}, {"b1000_250", 0.02, 0.02},
              {"b200_400", 0.02, 0.02}, {"centre", 0.03, 0.03}});
}

TEST_CASE("patch cases: a buried band dipping 30 degrees (a convex polygon)", "[integration][coupler][patches]") {
  check_case("patches/tilted.toml",
             {{"sem", "x250"}, {"sem", "x450"}, {"sem", "x1000"}, {"sem", "b1000_250"}, {"sem", "b200_400"},
              {"dem", "centre"}},
             {{"x250", 0.01, 0.01}, {"x450", 0.01, 0.01}, {"x1000", 0.01, 0.01}, {"b1000_250", 0.01, 0.01},
              {"b200_400", 0.01, 0.01}, {"centre", 0.03, 0.03}});
}

TEST_CASE("patch cases: a surface patch holding the source (the DEM's point force)", "[integration][coupler][patches]") {
  check_case("patches/source.toml",
             {{"sem", "x500"}, {"sem", "x1000"}, {"sem", "b500_250"}, {"sem", "bm300_300"}, {"dem", "x100"},
              {"dem", "b50_100"}},
             {{"x500", 0.01, 0.01}, {"x1000", 0.01, 0.01}, {"b500_250", 0.01, 0.01}, {"bm300_300", 0.01, 0.01},
              {"x100", 0.03, 0.03}, {"b50_100", 0.03, 0.03}},
             "dem");
}

TEST_CASE("patch cases: an explosive source inside a buried patch", "[integration][coupler][patches]") {
  // The DEM's explosive (isotropic moment) source on a lattice particle at the centre of its DEM-only region; the
  // monolithic SEM has the same source. Measured (2.5 m): outside 0.23-0.46 %, inside
  // 0.29 / 0.26 %; balance 3.9e-6.
  check_case("patches/explosive.toml",
             {{"sem", "x250"}, {"sem", "x600"}, {"sem", "x1000"}, {"sem", "b1000_250"}, {"sem", "b200_400"},
              {"dem", "inside"}},
             {{"x250", 0.01, 0.01}, {"x600", 0.01, 0.01}, {"x1000", 0.01, 0.01}, {"b1000_250", 0.01, 0.01},
              {"b200_400", 0.01, 0.01}, {"inside", 0.03, 0.03}},
             "dem");
}

TEST_CASE("patch cases: a band dipping 60 degrees that reaches the free surface", "[integration][coupler][patches]") {
  // b1000_250, behind the fault at 250 m depth: the waves reaching it cross ~300 m of DEM. Measured at 2.5 m
  // 0.84 / 1.04 % (at 5 m 3.00 / 2.71 %, at 1.25 m 0.47 / 0.57 %: the lattice's dispersion, see the top of this
  // file): ux misses the 1 % target by 0.04 at 2.5 m, a regression bound here; the [slow] case below meets it.
  check_case("patches/fault.toml",
             {{"sem", "x250"}, {"sem", "x1000"}, {"sem", "b1000_250"}, {"sem", "b500_400"}, {"dem", "inside"}},
             {{"x250", 0.01, 0.01}, {"x1000", 0.01, 0.01}, {"b1000_250", 0.012, 0.01}, {"b500_400", 0.01, 0.01},
              {"inside", 0.03, 0.03}});
}

TEST_CASE("patch cases: the fault at 1.25 m", "[integration][coupler][patches][slow]") {
  // ~4 min: the 1.25 m lattice halves the coupled time step and quadruples the particles.
  const std::string file = std::string(COSIM_BINARY_DIR) + "/test_patch_cases/fault_fine.toml";
  std::system(("mkdir -p " + std::string(COSIM_BINARY_DIR) + "/test_patch_cases && /usr/bin/python3 " +
               std::string(COSIM_SOURCE_DIR) + "/scripts/make_patch_configs.py --spacing 1.25 --output " +
               std::string(COSIM_BINARY_DIR) + "/test_patch_cases fault && mv " + std::string(COSIM_BINARY_DIR) +
               "/test_patch_cases/fault.toml " + file)
                  .c_str());
  check_case("patches/fault.toml",
             {{"sem", "x250"}, {"sem", "x1000"}, {"sem", "b1000_250"}, {"sem", "b500_400"}, {"dem", "inside"}},
             {{"x250", 0.01, 0.01}, {"x1000", 0.01, 0.01}, {"b1000_250", 0.01, 0.01}, {"b500_400", 0.01, 0.01},
              {"inside", 0.03, 0.03}},
             "sem", file);
}

TEST_CASE("patch cases: a buried patch beneath the sinusoidal topography of a Gmsh mesh",
          "[integration][coupler][patches]") {
  // configs/patches/topography.toml and its monolithic reference, with the mesh made from
  // configs/gmsh_topography.geo by the `gmsh` command into the build tree, next to copies of both files.
  // Measured: outside 0.05-0.47 %, inside 0.31 / 0.37 % (a 6 Hz source: ~25 particles per S wavelength).
  const std::string directory = std::string(COSIM_BINARY_DIR) + "/test_patch_cases/topography";
  const std::string configs = std::string(COSIM_SOURCE_DIR) + "/configs";
  const std::string command = "mkdir -p " + directory + " && cp " + configs + "/patches/topography.toml " + configs +
                              "/patches/topography_sem.toml " + directory + " && gmsh -2 -format msh41 -o " +
                              directory + "/gmsh_topography.msh " + configs + "/gmsh_topography.geo > " + directory +
                              "/gmsh.log 2>&1";
  REQUIRE(std::system(command.c_str()) == 0);  // needs gmsh (scripts/install_deps.sh)
  const std::vector<ScoredReceiver> receivers = {{"sem", "crest"}, {"sem", "trough"}, {"sem", "above"},
                                                 {"sem", "below"}, {"sem", "right"}, {"dem", "inside"}};
  const auto score = cosim::testing::run_coupled_lamb("topography.toml", "", receivers, "test_patch_cases", "sem",
                                                      directory + "/topography.toml", directory + "/topography_sem.toml");
  std::printf("topography: drift %.3e m = %.2e max|u|; balance %.3e\n", score.max_drift_m,
              score.max_drift_m / score.max_receiver_displacement_m, score.balance_ratio);
  const std::string key = "patches.topography", what = "patches/topography.toml";
  cosim::testing::record_drift(key, what, score, at_most(1e-10 * score.max_receiver_displacement_m));
  cosim::testing::record_balance(key, what, score, at_most(1e-3));
  CHECK(score.max_drift_m <= 1e-10 * score.max_receiver_displacement_m);
  CHECK(score.balance_ratio <= 1e-3);
  for (const auto& r : receivers) {
    const auto& m = score.at(r.name);
    const double target = r.participant == "dem" ? 0.03 : 0.01;
    std::printf("%s against the monolithic SEM:\n", r.name.c_str());
    report_target("uz", m.vs_mono_uz, target);
    report_target("ux", m.vs_mono_ux, target);
    cosim::testing::record_misfits_vs_monolithic(key, what, m, target);
    CHECK(m.vs_mono_uz <= target);
    CHECK(m.vs_mono_ux <= target);
  }
}
