// Effective elastic constants of the packings by the quasi-static tests of calibration.hpp: the triangular
// lattice is exact (λ = μ, ν = 1/4), bounded or periodic; the calibrated Voronoi packing (periodic sample)
// matches E and ν within 3 % on periodic samples independent of the one it was calibrated on; the bounded
// sample's kinematic tests read μ low (its boundary layer); the balanced rotational inertia does not lower
// the stable time step.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

#include "cosim/dem/calibration.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

namespace {

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);

double relative(double value, double target) { return value / target - 1.0; }

}  // namespace

TEST_CASE("triangular lattice: effective E and nu are exact", "[integration][dem][elastic]") {
  const double a = 5.0;
  const double h = 0.5 * std::sqrt(3.0) * a;
  // 40 a × 45 h, the region's edges through the outer particles (free surfaces as in the Lamb runs).
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 40.0 * a, -45.0 * h, 0.0);
  const auto packing = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial);
  const auto m = cosim::dem::measure_elastic_constants(packing);
  std::printf("lattice (%zu particles): uniaxial stress E = %.6e Pa (error %+.2e), nu = %.6f (error %+.2e); "
              "kinematic E = %.6e Pa (error %+.2e), nu = %.6f (error %+.2e), mu = %.6e Pa (error %+.2e)\n",
              packing.n_particles(), m.uniaxial_young_modulus, relative(m.uniaxial_young_modulus, kMaterial.young_modulus),
              m.uniaxial_poisson_ratio, relative(m.uniaxial_poisson_ratio, 0.25), m.young_modulus,
              relative(m.young_modulus, kMaterial.young_modulus), m.poisson_ratio, relative(m.poisson_ratio, 0.25),
              m.shear_modulus, relative(m.shear_modulus, kMaterial.mu));
  // The homogeneous state is an exact equilibrium of the lattice with these boundaries: only the conjugate
  // gradient tolerance (1e-11) remains. The issue asks for 0.5 %.
  {
    using namespace cosim::testing;
    // At the solver's tolerance, not a discretisation error: shown as meeting the bound.
    const auto record_error = [](const std::string& name, const std::string& what, double error) {
      record_result("dem.elastic.lattice." + name + "_error", std::abs(error), below(0.005), Unit::fraction,
                    "triangular lattice (40 a x 45 h): |" + what + " / target - 1|", Shown::round_off);
    };
    record_error("uniaxial_young_modulus", "E under uniaxial stress", relative(m.uniaxial_young_modulus, kMaterial.young_modulus));
    record_error("uniaxial_poisson_ratio", "nu under uniaxial stress", relative(m.uniaxial_poisson_ratio, 0.25));
    record_error("young_modulus", "kinematic E", relative(m.young_modulus, kMaterial.young_modulus));
    record_error("poisson_ratio", "kinematic nu", relative(m.poisson_ratio, 0.25));
    record_error("shear_modulus", "mu", relative(m.shear_modulus, kMaterial.mu));
  }
  CHECK(std::abs(relative(m.uniaxial_young_modulus, kMaterial.young_modulus)) < 0.005);
  CHECK(std::abs(relative(m.uniaxial_poisson_ratio, 0.25)) < 0.005);
  CHECK(std::abs(relative(m.young_modulus, kMaterial.young_modulus)) < 0.005);
  CHECK(std::abs(relative(m.poisson_ratio, 0.25)) < 0.005);
  CHECK(std::abs(relative(m.shear_modulus, kMaterial.mu)) < 0.005);
}

TEST_CASE("periodic Voronoi sample: exact for the unperturbed lattice, cells tile the torus", "[unit][dem][elastic]") {
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.perturbation = 0.0;
  seeds.seed = 7;
  // Central springs c_n = 4μ on the regular triangular lattice: λ = μ exactly, as for the lattice packing.
  const auto torus = cosim::dem::make_periodic_voronoi_packing(seeds, 20.0, kMaterial, {4.0 * kMaterial.mu, 0.0});
  CHECK(torus.packing.n_particles() == 20 * 24);
  CHECK(torus.packing.n_links() == 3 * torus.packing.n_particles());
  CHECK(std::abs(torus.packing.total_area() / (torus.width * torus.height) - 1.0) < 1e-12);
  const auto m = cosim::dem::measure_periodic_elastic_constants(torus);
  std::printf("periodic lattice: C11 %+.2e, C22 %+.2e, C12 %+.2e, C66 %+.2e (relative to 3 mu, 3 mu, mu, mu)\n",
              relative(m.c11, 3.0 * kMaterial.mu), relative(m.c22, 3.0 * kMaterial.mu), relative(m.c12, kMaterial.mu),
              relative(m.c66, kMaterial.mu));
  CHECK(std::abs(relative(m.c11, 3.0 * kMaterial.mu)) < 1e-9);
  CHECK(std::abs(relative(m.c22, 3.0 * kMaterial.mu)) < 1e-9);
  CHECK(std::abs(relative(m.c12, kMaterial.mu)) < 1e-9);
  CHECK(std::abs(relative(m.c66, kMaterial.mu)) < 1e-9);
  CHECK_FALSE(m.has_uniaxial);
  // A random periodic packing (both seeding processes): the cells tile the torus exactly.
  seeds.perturbation = 0.25;
  const auto random = cosim::dem::make_periodic_voronoi_packing(seeds, 20.0, kMaterial, {4.0 * kMaterial.mu, 0.1});
  CHECK(std::abs(random.packing.total_area() / (random.width * random.height) - 1.0) < 1e-12);
  seeds.process = cosim::dem::SeedProcess::poisson_disk;
  const auto disk = cosim::dem::make_periodic_voronoi_packing(seeds, 20.0, kMaterial, {4.0 * kMaterial.mu, 0.1});
  CHECK(std::abs(disk.packing.total_area() / (disk.width * disk.height) - 1.0) < 1e-12);
  CHECK(disk.packing.n_particles() > 300);  // 337: the disk process at 0.85 a is sparser than the lattice (480)
  CHECK_THROWS_WITH(cosim::dem::make_periodic_voronoi_packing(seeds, 4.0, kMaterial, {4.0 * kMaterial.mu, 0.1}),
                    Catch::Contains("at least 6 spacings"));
}

TEST_CASE("Voronoi packing: calibrated E and nu within 3 % on an independent sample", "[integration][dem][elastic]") {
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.perturbation = 0.25;
  seeds.seed = 2026;
  const auto calibration = cosim::dem::calibrate_voronoi(seeds, 40.0, kMaterial, 0.03);
  std::printf("calibration: %s\n", calibration.message.c_str());
  REQUIRE(calibration.success);
  CHECK(calibration.sample == cosim::dem::CalibrationSample::periodic);
  for (const std::uint64_t seed : {2027ULL, 4242ULL}) {
    seeds.seed = seed;
    const auto m = cosim::dem::measure_calibration_sample(seeds, 50.0, kMaterial, calibration.links,
                                                          cosim::dem::CalibrationSample::periodic);
    const auto b = cosim::dem::measure_calibration_sample(seeds, 50.0, kMaterial, calibration.links,
                                                          cosim::dem::CalibrationSample::bounded);
    std::printf("Voronoi sample seed %llu (50 x 50 spacings): periodic E %+.2f %%, nu %+.2f %%, mu %+.2f %%; bounded "
                "kinematic E %+.2f %%, nu %+.2f %%, mu %+.2f %%; uniaxial-stress E %+.2f %%, nu %+.2f %%\n",
                static_cast<unsigned long long>(seed), 100.0 * relative(m.young_modulus, kMaterial.young_modulus),
                100.0 * relative(m.poisson_ratio, 0.25), 100.0 * relative(m.shear_modulus, kMaterial.mu),
                100.0 * relative(b.young_modulus, kMaterial.young_modulus), 100.0 * relative(b.poisson_ratio, 0.25),
                100.0 * relative(b.shear_modulus, kMaterial.mu),
                100.0 * relative(b.uniaxial_young_modulus, kMaterial.young_modulus),
                100.0 * relative(b.uniaxial_poisson_ratio, 0.25));
    // The target for the Voronoi packing (sample-to-sample scatter of the periodic measure: ~0.3 %).
    const std::string key = "dem.elastic.voronoi_seed" + std::to_string(seed);
    const std::string what = "calibrated Voronoi links, independent periodic sample (seed " + std::to_string(seed) + ")";
    cosim::testing::record_result(key + ".young_modulus_error", std::abs(relative(m.young_modulus, kMaterial.young_modulus)),
                                  cosim::testing::below(0.03), cosim::testing::Unit::fraction, what + ": |E / target - 1|");
    cosim::testing::record_result(key + ".poisson_ratio_error", std::abs(relative(m.poisson_ratio, 0.25)),
                                  cosim::testing::below(0.03), cosim::testing::Unit::fraction, what + ": |nu / target - 1|");
    CHECK(std::abs(relative(m.young_modulus, kMaterial.young_modulus)) < 0.03);
    CHECK(std::abs(relative(m.poisson_ratio, 0.25)) < 0.03);
    // The bounded sample's boundary layer (the irregular strips along its edges) takes more than its share of
    // the prescribed strain: its window reads μ low (here by 0.5-0.6 %; 1.7 % at 100 a; docs/DEM.md).
    CHECK(b.shear_modulus < m.shear_modulus);
  }
}

TEST_CASE("balanced rotational inertia: I = m k_rr / k_uu, the stable time step is kept", "[unit][dem][elastic]") {
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.seed = 11;
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 150.0, -100.0, 0.0);
  const auto cell = cosim::dem::make_voronoi_packing(region, cosim::dem::make_seeds(region, seeds), 5.0, kMaterial,
                                                     {4.0 * kMaterial.mu, 0.09});
  auto balanced = cell;
  cosim::dem::set_rotational_inertia(balanced, cosim::dem::RotationalInertia::balanced);
  // Particle 0 by hand.
  double k_rr = 0.0, k_uu = 0.0;
  for (std::size_t l = 0; l < cell.n_links(); ++l) {
    if (cell.first[l] != 0 && cell.second[l] != 0) continue;
    k_rr += cell.shear_stiffness[l] * 0.25 * cell.length[l] * cell.length[l];
    k_uu += 0.5 * (cell.normal_stiffness[l] + cell.shear_stiffness[l]);
  }
  CHECK(std::abs(balanced.inertia[0] / (cell.mass[0] * k_rr / k_uu) - 1.0) < 1e-12);
  double ratio = 0.0;
  for (std::size_t i = 0; i < cell.n_particles(); ++i) ratio += balanced.inertia[i] / cell.inertia[i];
  ratio /= static_cast<double>(cell.n_particles());
  const auto limits = [](const cosim::dem::Packing& packing) {
    return cosim::dem::DemModel(packing, kMaterial, {}, std::nullopt, {}).time_step_limits().stability;
  };
  const double dt_cell = limits(cell), dt_balanced = limits(balanced);
  std::printf("balanced inertia: mean I / I_cell = %.3f; stable dt %.6g s (cell inertia %.6g s)\n", ratio, dt_balanced,
              dt_cell);
  CHECK(ratio < 0.5);
  CHECK(dt_balanced > 0.97 * dt_cell);
}

TEST_CASE("Voronoi calibration fails clearly for an unreachable Poisson ratio", "[unit][dem][elastic]") {
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.seed = 3;
  const cosim::Material soft = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.4);
  const auto calibration = cosim::dem::calibrate_voronoi(seeds, 20.0, soft, 0.03);
  std::printf("nu = 0.4: %s\n", calibration.message.c_str());
  CHECK_FALSE(calibration.success);
  CHECK(calibration.message.find("outside the range this link law reaches") != std::string::npos);
}
