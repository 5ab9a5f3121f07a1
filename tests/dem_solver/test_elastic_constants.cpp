// Effective elastic constants of the packings by the quasi-static tests of calibration.hpp: the triangular
// lattice is exact (λ = μ, ν = 1/4), the calibrated Voronoi packing matches E and ν within 3 % on a sample
// independent of the one it was calibrated on.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

#include "cosim/dem/calibration.hpp"
#include "cosim/dem/packing.hpp"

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
  CHECK(std::abs(relative(m.uniaxial_young_modulus, kMaterial.young_modulus)) < 0.005);
  CHECK(std::abs(relative(m.uniaxial_poisson_ratio, 0.25)) < 0.005);
  CHECK(std::abs(relative(m.young_modulus, kMaterial.young_modulus)) < 0.005);
  CHECK(std::abs(relative(m.poisson_ratio, 0.25)) < 0.005);
  CHECK(std::abs(relative(m.shear_modulus, kMaterial.mu)) < 0.005);
}

TEST_CASE("Voronoi packing: calibrated E and nu within 3 % on an independent sample", "[integration][dem][elastic]") {
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.perturbation = 0.25;
  seeds.seed = 2026;
  const auto calibration = cosim::dem::calibrate_voronoi(seeds, 40.0, kMaterial, 0.03);
  std::printf("calibration: %s\n", calibration.message.c_str());
  REQUIRE(calibration.success);
  for (const std::uint64_t seed : {2027ULL, 4242ULL}) {
    seeds.seed = seed;
    const auto sample = cosim::dem::make_calibration_sample(seeds, 50.0, kMaterial, calibration.links);
    const auto m = cosim::dem::measure_elastic_constants(sample);
    std::printf("Voronoi sample seed %llu (%zu particles, 50 x 50 spacings): E = %.6e Pa (error %+.2f %%), nu = %.5f "
                "(error %+.2f %%), mu = %.6e Pa (error %+.2f %%); uniaxial-stress test E %+.2f %%, nu %+.2f %%\n",
                static_cast<unsigned long long>(seed), sample.n_particles(), m.young_modulus,
                100.0 * relative(m.young_modulus, kMaterial.young_modulus), m.poisson_ratio,
                100.0 * relative(m.poisson_ratio, 0.25), m.shear_modulus, 100.0 * relative(m.shear_modulus, kMaterial.mu),
                100.0 * relative(m.uniaxial_young_modulus, kMaterial.young_modulus),
                100.0 * relative(m.uniaxial_poisson_ratio, 0.25));
    // The target for the Voronoi packing (sample-to-sample scatter of the measure is ~1 %).
    CHECK(std::abs(relative(m.young_modulus, kMaterial.young_modulus)) < 0.03);
    CHECK(std::abs(relative(m.poisson_ratio, 0.25)) < 0.03);
  }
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
