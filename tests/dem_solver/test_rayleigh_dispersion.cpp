// The Rayleigh-wave dispersion of the triangular lattice's free surface, computed exactly from the packing the
// solver builds, and the free-surface row's mass correction (cosim::dem::kLatticeSurfaceMassExcess) checked
// against it.
//
// Method (semi-discrete, no time stepping): a wave u(x, row r) = U_r e^{i k x} along a horizontal free surface
// turns the lattice's equations of motion into a Hermitian eigenproblem per wavenumber k, K(k) U = ω² M U,
// with one 2-vector U_r per row (the lattice is invariant under x → x + a). K(k) is assembled from the links of
// one particle per row in the middle of a real packing (make_triangular_lattice + apply_surface_mass_correction),
// each link (i, j) of stiffness k_l and direction n adding k_l n nᵀ to the (r_i, r_i) block and
// −k_l n nᵀ e^{i k (x_j − x_i)} to the (r_i, r_j) block. The bottom row is held fixed, ≥ 2.5 wavelengths down,
// where the surface wave has decayed to < 1e-5. The lowest eigenvalue is the Rayleigh mode: c = ω / k, against
// the continuum c_R (common/lamb_analytic.hpp).
#include <catch2/catch.hpp>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <vector>

#include "cosim/common/lamb_analytic.hpp"
#include "cosim/dem/geometry.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

namespace {

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
constexpr double kSpacing = 5.0;  // m; the result is scale-free (a function of particles per wavelength only)

/// The rows of a lattice half-space strip: for each row, the middle particle.
struct Strip {
  cosim::dem::ConvexRegion region;
  cosim::dem::Packing packing;
  std::vector<std::size_t> middle;  ///< particle index per row, top row first
};

Strip make_strip(double depth) {
  const double width = 40.0 * kSpacing;
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, width, -depth, 0.0);
  Strip strip{region, cosim::dem::make_triangular_lattice(region, kSpacing, {0.0, 0.0}, kMaterial), {}};
  const double row_height = 0.5 * std::sqrt(3.0) * kSpacing;
  const auto n_rows = static_cast<std::size_t>(std::floor(depth / row_height + 1e-9)) + 1;
  strip.middle.assign(n_rows, 0);
  std::vector<double> best(n_rows, 1e300);
  for (std::size_t i = 0; i < strip.packing.n_particles(); ++i) {
    const auto r = static_cast<std::size_t>(std::lround(-strip.packing.z[i] / row_height));
    const double distance = std::abs(strip.packing.x[i] - 0.5 * width);
    if (r < n_rows && distance < best[r]) {
      best[r] = distance;
      strip.middle[r] = i;
    }
  }
  return strip;
}

/// Rayleigh phase velocity (m/s) of `packing` (rows as in `strip`) at wavenumber k (rad/m).
double rayleigh_phase_velocity(const cosim::dem::Packing& packing, const std::vector<std::size_t>& middle, double k) {
  const double row_height = 0.5 * std::sqrt(3.0) * kSpacing;
  const std::size_t n_rows = middle.size() - 1;  // the bottom row is held fixed
  const auto n = static_cast<Eigen::Index>(2 * n_rows);
  Eigen::MatrixXcd stiffness = Eigen::MatrixXcd::Zero(n, n);
  Eigen::VectorXd mass(n);
  std::vector<long> row_of(packing.n_particles(), -1);
  for (std::size_t r = 0; r < n_rows; ++r) row_of[middle[r]] = static_cast<long>(r);
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    for (int end = 0; end < 2; ++end) {
      const std::size_t i = end == 0 ? packing.first[l] : packing.second[l];
      const std::size_t j = end == 0 ? packing.second[l] : packing.first[l];
      const long r = row_of[i];
      if (r < 0) continue;
      const auto s = static_cast<long>(std::lround(-packing.z[j] / row_height));
      const Eigen::Vector2d normal(packing.nx[l], packing.nz[l]);
      const Eigen::Matrix2d block = normal * normal.transpose();
      const std::complex<double> phase = std::exp(std::complex<double>(0.0, k * (packing.x[j] - packing.x[i])));
      for (int p = 0; p < 2; ++p) {
        for (int q = 0; q < 2; ++q) {
          const double value = packing.normal_stiffness[l] * block(p, q);
          stiffness(2 * r + p, 2 * r + q) += value;
          if (s < static_cast<long>(n_rows)) stiffness(2 * r + p, 2 * s + q) -= value * phase;
        }
      }
    }
  }
  for (std::size_t r = 0; r < n_rows; ++r) {
    mass(static_cast<Eigen::Index>(2 * r)) = mass(static_cast<Eigen::Index>(2 * r + 1)) = packing.mass[middle[r]];
  }
  const Eigen::VectorXd scale = mass.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXcd dynamical = scale.asDiagonal() * stiffness * scale.asDiagonal();
  REQUIRE((dynamical - dynamical.adjoint()).norm() <= 1e-12 * dynamical.norm());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXcd> solver(dynamical, Eigen::EigenvaluesOnly);
  return std::sqrt(solver.eigenvalues()(0)) / k;
}

const std::vector<double> kParticlesPerWavelength = {10, 11, 12.5, 15, 17.5, 20, 25, 30, 35, 40, 50, 70, 100};

/// c/c_R − 1 at each of kParticlesPerWavelength, with the top row's mass excess `excess`.
std::vector<double> rayleigh_errors(const Strip& strip, double excess) {
  const double c_r = cosim::analytic::rayleigh_wave_speed(kMaterial.p_wave_speed, kMaterial.s_wave_speed);
  std::vector<double> errors;
  for (const double ppw : kParticlesPerWavelength) {
    const double wavelength = ppw * kSpacing;
    // Rows ≥ 2.5 wavelengths deep (the strip is built for the longest wave; shorter ones use its top rows).
    const double row_height = 0.5 * std::sqrt(3.0) * kSpacing;
    const auto rows = std::min(strip.middle.size(), static_cast<std::size_t>(2.5 * wavelength / row_height) + 30);
    std::vector<std::size_t> middle(strip.middle.begin(), strip.middle.begin() + static_cast<long>(rows));
    cosim::dem::Packing packing = strip.packing;
    cosim::dem::apply_surface_mass_correction(packing, strip.region, excess);
    errors.push_back(rayleigh_phase_velocity(packing, middle, 2.0 * M_PI / wavelength) / c_r - 1.0);
  }
  return errors;
}

double max_abs(const std::vector<double>& values) {
  double m = 0.0;
  for (const double v : values) m = std::max(m, std::abs(v));
  return m;
}

}  // namespace

TEST_CASE("Triangular lattice: Rayleigh dispersion of the free surface and its mass correction", "[unit][dem][lattice][rayleigh]") {
  const double longest = kParticlesPerWavelength.back() * kSpacing;
  const Strip strip = make_strip(2.5 * longest + 40.0 * kSpacing);

  const std::vector<double> plain = rayleigh_errors(strip, 0.0);
  const std::vector<double> corrected = rayleigh_errors(strip, cosim::dem::kLatticeSurfaceMassExcess);
  std::printf("Rayleigh phase velocity of the 5 m triangular lattice, c/c_R - 1 (%%):\n  particles/wavelength");
  for (const double ppw : kParticlesPerWavelength) std::printf(" %7.1f", ppw);
  std::printf("\n  half-cell surface row");
  for (const double e : plain) std::printf(" %+7.4f", 100.0 * e);
  std::printf("\n  corrected (x %.3f)   ", 1.0 + cosim::dem::kLatticeSurfaceMassExcess);
  for (const double e : corrected) std::printf(" %+7.4f", 100.0 * e);
  std::printf("\n");

  {
    using namespace cosim::testing;
    const std::string what = "5 m lattice, Rayleigh phase velocity";
    const auto ppw = [](std::size_t i) {
      char text[32];
      std::snprintf(text, sizeof text, "%g", kParticlesPerWavelength[i]);
      return std::string(text);
    };
    const std::size_t longest_index = kParticlesPerWavelength.size() - 1;
    record_result("dem.rayleigh.plain.n" + ppw(longest_index), std::abs(plain.back()), at_most(1e-4),
                  Unit::fraction, what + ", half-cell surface row, " + ppw(longest_index) +
                                      " particles/λ: |c / c_R - 1| (the long-wave limit)");
    record_result("dem.rayleigh.plain.n" + ppw(0), plain.front(), within(1.72e-3, 0.05e-3), Unit::fraction,
                  what + ", half-cell surface row, " + ppw(0) + " particles/λ: c / c_R - 1");
    record_result("dem.rayleigh.plain.n" + ppw(5), plain[5], within(0.66e-3, 0.03e-3), Unit::fraction,
                  what + ", half-cell surface row, " + ppw(5) + " particles/λ: c / c_R - 1");
    record_result("dem.rayleigh.corrected.worst", max_abs(corrected), at_most(0.23e-3), Unit::fraction,
                  what + ", surface mass correction: worst |c / c_R - 1| over >= " + ppw(0) + " particles/λ");
  }
  // The long-wave limit is the continuum's c_R (consistency of the lattice and of this analysis) ...
  CHECK(std::abs(plain.back()) <= 1e-4);
  // ... and the half-cell surface row is fast by a second-order amount: +0.17 % at 10 particles per wavelength,
  // +0.066 % at 20 (error ×2.6 for twice the wavenumber; 0.5 ms early at 1 km in Lamb's problem at 5 m).
  CHECK(plain.front() == Approx(1.72e-3).margin(0.05e-3));
  CHECK(plain[5] == Approx(0.66e-3).margin(0.03e-3));
  // The corrected row: |c/c_R − 1| ≤ 0.022 % over ≥ 10 particles per wavelength (8× smaller).
  const double worst = max_abs(corrected);
  std::printf("  worst |c/c_R - 1| over >= 10 particles per wavelength: %.4f %% plain, %.4f %% corrected\n",
              100.0 * max_abs(plain), 100.0 * worst);
  CHECK(worst <= 0.23e-3);
  // The constant is the minimax: moving it by ±0.002 makes the worst error larger.
  for (const double step : {-0.002, 0.002}) {
    const double neighbour = max_abs(rayleigh_errors(strip, cosim::dem::kLatticeSurfaceMassExcess + step));
    std::printf("  excess %.3f: worst %.4f %%\n", cosim::dem::kLatticeSurfaceMassExcess + step, 100.0 * neighbour);
    CHECK(neighbour > worst);
  }
}

TEST_CASE("Surface mass correction: only the particles on a horizontal top edge", "[unit][dem][lattice]") {
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 100.0, -50.0, 0.0);
  cosim::dem::Packing packing = cosim::dem::make_triangular_lattice(region, kSpacing, {0.0, 0.0}, kMaterial);
  const cosim::dem::Packing plain = packing;
  const std::size_t changed = cosim::dem::apply_surface_mass_correction(packing, region, 0.026);
  CHECK(changed == 21);  // x = 0, 5, ..., 100 on z = 0
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    CHECK(packing.mass[i] == Approx(plain.mass[i] * (packing.z[i] > -1e-9 ? 1.026 : 1.0)).epsilon(1e-15));
  }
  CHECK(packing.normal_stiffness == plain.normal_stiffness);
  // A region whose top is a vertex has no free-surface row to correct.
  const cosim::dem::ConvexRegion triangle({{0.0, -50.0}, {100.0, -50.0}, {50.0, 0.0}});
  cosim::dem::Packing peaked = cosim::dem::make_triangular_lattice(triangle, kSpacing, {50.0, 0.0}, kMaterial);
  CHECK(cosim::dem::apply_surface_mass_correction(peaked, triangle, 0.026) == 0);
  CHECK_THROWS(cosim::dem::apply_surface_mass_correction(packing, region, -0.1));
}
