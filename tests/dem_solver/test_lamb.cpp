// Lamb's problem in DEM against the project's exact solution (common/lamb_analytic.hpp).
//   * lattice, configs/lamb_dem.toml at its default resolution (5 m): CI-sized as it is (1.8e5 particles);
//   * Voronoi, configs/lamb_dem_voronoi.toml (5 m, seed perturbation 0.10) in CTest; with the perturbation
//     0.25 (more disorder: the 10 % target is missed there) in the CI-sized box of lamb_dem_voronoi_small.toml
//     (x500 only) in CTest and in the full box as [slow];
//   * lattice at 2.5 m as [slow], to show that the lattice error converges.
// The targets (5 % lattice, 10 % Voronoi, at x500 and x1000) are asserted where they are met; where
// they are missed (the Voronoi packing with perturbation 0.25 at 5 m) the test prints the target as MISSED and
// asserts a regression bound at the present accuracy; the numbers are in docs/DEM.md.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/lamb_analytic.hpp"
#include "cosim/dem/dem_run.hpp"
#include "../support/results_record.hpp"

namespace {

struct Misfits {
  double uz = 0.0, ux = 0.0;
};

// Relative L2 misfits of uz and ux at each receiver, against the exact solution sampled every ~2 ms (18 samples
// per period at the highest useful frequency, 36 Hz; the exact solution costs ~5 ms per sample).
std::map<std::string, Misfits> lamb_misfits(const cosim::dem::DemConfig& config, const std::string& label) {
  cosim::dem::RunOptions options;
  options.write_files = false;
  const cosim::dem::RunResult result = cosim::dem::run_dem(config, options);
  const cosim::analytic::ElasticHalfSpace half_space{config.material.density, config.material.p_wave_speed,
                                                     config.material.s_wave_speed};
  std::map<std::string, Misfits> misfits;
  for (const auto& seismogram : result.seismograms) {
    const auto stride = static_cast<std::size_t>(std::max(1L, std::lround(2e-3 / result.time_step)));
    std::vector<double> t, ux, uz;
    for (std::size_t k = 0; k < seismogram.time.size(); k += stride) {
      t.push_back(seismogram.time[k]);
      ux.push_back(seismogram.ux[k]);
      uz.push_back(seismogram.uz[k]);
    }
    const auto exact = cosim::analytic::lamb_surface_displacement(half_space, config.source->time_function,
                                                                  seismogram.x - config.source->x, t);
    auto relative_l2 = [](const std::vector<double>& values, const std::vector<double>& reference) {
      double difference = 0.0, norm = 0.0;
      for (std::size_t i = 0; i < values.size(); ++i) {
        difference += (values[i] - reference[i]) * (values[i] - reference[i]);
        norm += reference[i] * reference[i];
      }
      return std::sqrt(difference / norm);
    };
    const Misfits m{relative_l2(uz, exact.uz), relative_l2(ux, exact.ux)};
    std::printf("Lamb DEM %s %s (%zu particles, dt = %.4g s, %zu samples to t = %.3f s): relative L2 misfit "
                "uz %.2f %%, ux %.2f %%\n",
                label.c_str(), seismogram.name.c_str(), result.n_particles, result.time_step, t.size(), t.back(),
                100.0 * m.uz, 100.0 * m.ux);
    misfits[seismogram.name] = m;
  }
  return misfits;
}

// Prints whether a target the default resolution is known to miss is met; the assertion next to it is the
// regression bound.
void report_target(double misfit, double target, const char* component) {
  std::printf("  target %s <= %.0f %%: %s (%.2f %%)\n", component, 100.0 * target,
              misfit <= target ? "met" : "MISSED", 100.0 * misfit);
}

// Records a receiver's misfits for docs/RESULTS.md (dem.lamb.<case>.<receiver>.vs_lamb.uz / ux), with the bounds
// the test asserts.
void record_misfits(const std::string& case_key, const std::string& what, const std::string& receiver,
                    const Misfits& m, const cosim::testing::Target& uz_target,
                    const cosim::testing::Target& ux_target) {
  using cosim::testing::record_result;
  const std::string key = "dem.lamb." + case_key + "." + receiver + ".vs_lamb";
  record_result(key + ".uz", m.uz, uz_target, cosim::testing::Unit::fraction,
                what + ": " + receiver + " uz against Lamb's solution, relative L2");
  record_result(key + ".ux", m.ux, ux_target, cosim::testing::Unit::fraction,
                what + ": " + receiver + " ux against Lamb's solution, relative L2");
}

cosim::dem::DemConfig load(const std::string& name) {
  return cosim::dem::load_dem_config(std::string(COSIM_SOURCE_DIR) + "/configs/" + name);
}

}  // namespace

TEST_CASE("DEM lattice against Lamb's analytic solution at x500 and x1000", "[integration][dem][lamb]") {
  auto misfits = lamb_misfits(load("lamb_dem.toml"), "lattice 5 m");
  // The 5 % target at both receivers. Measured 1.19 / 2.39 % (x500) and 1.35 / 2.41 % (x1000), uz / ux,
  // with the free-surface row's mass correction (without it, surface_mass_correction = 0: 3.12 / 3.88 and
  // 5.56 / 5.93 %, a Rayleigh wave 0.5 ms early at x1000; docs/DEM.md).
  for (const char* name : {"x500", "x1000"}) {
    record_misfits("lattice", "lamb_dem.toml (lattice 5 m)", name, misfits[name], cosim::testing::at_most(0.05),
                   cosim::testing::at_most(0.05));
    CHECK(misfits[name].uz <= 0.05);
    CHECK(misfits[name].ux <= 0.05);
  }
}

TEST_CASE("DEM lattice without the free-surface mass correction: the early Rayleigh wave it removes", "[integration][dem][lamb]") {
  auto config = load("lamb_dem.toml");
  config.packing.surface_mass_correction = 0.0;
  auto misfits = lamb_misfits(config, "lattice 5 m, no surface correction");
  // The half-cell surface row alone: 5.56 / 5.93 % at x1000 (the lattice's +0.05 % Rayleigh phase error at the
  // source's 117 m wavelength, test_rayleigh_dispersion.cpp). Asserted to stay above 4 %: this is the error
  // the correction exists for, and what the test above would measure without it.
  record_misfits("lattice_no_surface_correction", "lamb_dem.toml without the surface mass correction", "x1000",
                 misfits["x1000"], cosim::testing::at_least(0.04), cosim::testing::at_least(0.04));
  CHECK(misfits["x1000"].uz >= 0.04);
  CHECK(misfits["x1000"].ux >= 0.04);
}

TEST_CASE("DEM lattice at 2.5 m against Lamb's analytic solution", "[integration][dem][lamb][slow]") {
  auto text_config = load("lamb_dem.toml");
  text_config.packing.spacing = 2.5;
  auto misfits = lamb_misfits(text_config, "lattice 2.5 m");
  for (const char* name : {"x500", "x1000"}) {
    record_misfits("lattice_2_5m", "lamb_dem.toml at 2.5 m", name, misfits[name], cosim::testing::at_most(0.05),
                   cosim::testing::at_most(0.05));
  }
  CHECK(misfits["x500"].uz <= 0.05);
  CHECK(misfits["x500"].ux <= 0.05);
  CHECK(misfits["x1000"].uz <= 0.05);
  CHECK(misfits["x1000"].ux <= 0.05);
}

TEST_CASE("DEM Voronoi packing with perturbation 0.25 against Lamb's analytic solution at x500 (CI-sized box)",
          "[integration][dem][lamb]") {
  // More disorder, more scattering: 10.6 / 17.3 % (was 14.2 / 21.6 % with the former calibration and inertia),
  // half of it a coda of waves scattered by the disorder, the rest a realisation-dependent Rayleigh travel
  // time (1.2 ms early for ux in this box). The 10 % target is MISSED at 5 m with this disorder (the 2.5 m
  // packing meets it, docs/DEM.md): reported, with a regression bound at the measured value + ~15 %.
  auto config = load("lamb_dem_voronoi_small.toml");
  config.packing.seeds.perturbation = 0.25;
  auto misfits = lamb_misfits(config, "Voronoi 5 m, perturbation 0.25 (small box)");
  report_target(misfits["x500"].uz, 0.10, "uz");
  report_target(misfits["x500"].ux, 0.10, "ux");
  record_misfits("voronoi_small_perturbation_0_25",
                 "lamb_dem_voronoi_small.toml, perturbation 0.25 (regression bounds: the target is 10 %)", "x500",
                 misfits["x500"], cosim::testing::at_most(0.125), cosim::testing::at_most(0.20));
  CHECK(misfits["x500"].uz <= 0.125);
  CHECK(misfits["x500"].ux <= 0.20);
}

TEST_CASE("DEM Voronoi packing against Lamb's analytic solution at x500 and x1000", "[integration][dem][lamb]") {
  // configs/lamb_dem_voronoi.toml: seeds moved by up to 0.10 a, periodic calibration, balanced rotational
  // inertia (docs/DEM.md); 1.9e5 particles, ~25 s. Measured 2.79 / 3.92 % at x500 and 2.95 / 4.80 % at x1000
  // (uz / ux): the 10 % target is met. (With the former bounded-sample calibration and cell inertia
  // this packing missed Lamb by 24-56 %: a bulk 1 % too stiff in shear and a rotational branch at ~60 Hz.)
  auto misfits = lamb_misfits(load("lamb_dem_voronoi.toml"), "Voronoi 5 m, perturbation 0.10");
  for (const char* name : {"x500", "x1000"}) {
    record_misfits("voronoi", "lamb_dem_voronoi.toml (perturbation 0.10)", name, misfits[name],
                   cosim::testing::at_most(0.10), cosim::testing::at_most(0.10));
    CHECK(misfits[name].uz <= 0.10);
    CHECK(misfits[name].ux <= 0.10);
  }
}

TEST_CASE("DEM Voronoi packing with perturbation 0.25 against Lamb's analytic solution at x500 and x1000",
          "[integration][dem][lamb][slow]") {
  // Measured 12.69 / 12.72 % at x500 and 11.28 / 12.82 % at x1000 (before the periodic calibration and the
  // balanced rotational inertia: 11.5 / 14.5 % and 17.3 / 14.1 %): the 10 % target is MISSED (docs/DEM.md).
  auto config = load("lamb_dem_voronoi.toml");
  config.packing.seeds.perturbation = 0.25;
  auto misfits = lamb_misfits(config, "Voronoi 5 m, perturbation 0.25");
  for (const char* name : {"x500", "x1000"}) {
    report_target(misfits[name].uz, 0.10, "uz");
    report_target(misfits[name].ux, 0.10, "ux");
    record_misfits("voronoi_perturbation_0_25",
                   "lamb_dem_voronoi.toml, perturbation 0.25 (regression bounds: the target is 10 %)", name,
                   misfits[name], cosim::testing::at_most(0.15), cosim::testing::at_most(0.15));
    CHECK(misfits[name].uz <= 0.15);
    CHECK(misfits[name].ux <= 0.15);
  }
}
