// Plane waves in the periodic triangular lattice: P and S phase speeds against vp and vs at 20 particles per
// wavelength, and the measured dispersion curve ω(q) against the lattice's analytic dispersion relation.
//
// For a wave vector q along x, the mirror symmetry z → −z decouples the x (P) and z (S) polarisations, and the
// dynamical matrix of the lattice (mass m, springs k along the directions 0°, 60°, 120°) gives
//   ω_P² = (2k/m) [ (1 − cos qa) + ½ (1 − cos(qa/2)) ],   ω_S² = (2k/m) (3/2) (1 − cos(qa/2)),
// whose long-wave limits are vp q and vs q (k/m = 8 vs² / (3a²), vp² = 3 vs²). Central differences turn ω
// into ω_dt = (2/dt) asin(ω dt / 2). A standing wave u = A sin(q x) e is an exact mode: its projection
// oscillates as cos(ω_dt t), and ω is measured from the zero crossings of that projection.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

namespace {

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);

struct Measured {
  double omega = 0.0;          ///< rad/s, from zero crossings
  double omega_lattice = 0.0;  ///< analytic, continuous time
  double omega_discrete = 0.0; ///< analytic, with the central-difference correction
  double q = 0.0;
};

// Runs a standing wave of `n_wavelengths` wavelengths across the periodic box, polarisation 0 (x, P) or 1 (z, S).
Measured standing_wave(int n_columns, int n_wavelengths, int polarisation, double courant) {
  const double a = 5.0;
  cosim::dem::Packing packing = cosim::dem::make_periodic_triangular_lattice(n_columns, 4, a, kMaterial);
  cosim::dem::DemModel model(packing, kMaterial, cosim::dem::BreakingThresholds{}, std::nullopt, {});
  const double dt = courant * a / kMaterial.p_wave_speed;
  model.set_time_step(dt);
  const double q = 2.0 * M_PI * n_wavelengths / (n_columns * a);
  const std::size_t n = packing.n_particles();
  std::vector<double> u(2 * n, 0.0), v(2 * n, 0.0), shape(n);
  for (std::size_t i = 0; i < n; ++i) {
    shape[i] = std::sin(q * packing.x[i] + 0.3);
    u[2 * i + static_cast<std::size_t>(polarisation)] = 1e-6 * shape[i];
  }
  model.set_state(u, v);
  const double k = packing.normal_stiffness[0];
  const double m = packing.mass[0];
  const double qa = q * a;
  const double omega2 = polarisation == 0 ? 2.0 * k / m * ((1.0 - std::cos(qa)) + 0.5 * (1.0 - std::cos(0.5 * qa)))
                                          : 2.0 * k / m * 1.5 * (1.0 - std::cos(0.5 * qa));
  Measured result;
  result.q = q;
  result.omega_lattice = std::sqrt(omega2);
  result.omega_discrete = 2.0 / dt * std::asin(0.5 * result.omega_lattice * dt);
  // Record the projection over ~6 periods and time its zero crossings (linear interpolation).
  const double period = 2.0 * M_PI / result.omega_discrete;
  const long n_steps = static_cast<long>(6.0 * period / dt) + 2;
  auto projection = [&]() {
    double p = 0.0;
    const auto& d = model.integrator().displacement();
    for (std::size_t i = 0; i < n; ++i) p += d[2 * i + static_cast<std::size_t>(polarisation)] * shape[i];
    return p;
  };
  std::vector<double> crossings;
  double previous = projection();
  for (long step = 1; step <= n_steps; ++step) {
    model.step();
    const double current = projection();
    if ((previous > 0.0) != (current > 0.0)) {
      crossings.push_back(model.time() - dt * current / (current - previous));
    }
    previous = current;
  }
  REQUIRE(crossings.size() >= 3);
  const double half_period = (crossings.back() - crossings.front()) / static_cast<double>(crossings.size() - 1);
  result.omega = M_PI / half_period;
  return result;
}

}  // namespace

TEST_CASE("lattice P and S plane-wave speeds at 20 particles per wavelength", "[integration][dem][waves]") {
  // 40 columns and two wavelengths: 20 particles per wavelength along x.
  const double courant = 0.3;
  const Measured p = standing_wave(40, 2, 0, courant);
  const Measured s = standing_wave(40, 2, 1, courant);
  const double cp = p.omega / p.q;
  const double cs = s.omega / s.q;
  std::printf("lattice plane waves, 20 particles per wavelength, Courant %.2f: P speed %.2f m/s (vp %.2f, error %+.3f %%), "
              "S speed %.2f m/s (vs %.2f, error %+.3f %%)\n",
              courant, cp, kMaterial.p_wave_speed, 100.0 * (cp / kMaterial.p_wave_speed - 1.0), cs, kMaterial.s_wave_speed,
              100.0 * (cs / kMaterial.s_wave_speed - 1.0));
  // The target. The analytic lattice dispersion predicts −0.37 % (P) and −0.10 % (S) at qa = 2π/20.
  cosim::testing::record_result("dem.lattice_waves.p_speed_error", std::abs(cp / kMaterial.p_wave_speed - 1.0),
                                cosim::testing::below(0.01), cosim::testing::Unit::fraction,
                                "lattice plane P wave at 20 particles per wavelength: |speed / vp - 1|");
  cosim::testing::record_result("dem.lattice_waves.s_speed_error", std::abs(cs / kMaterial.s_wave_speed - 1.0),
                                cosim::testing::below(0.01), cosim::testing::Unit::fraction,
                                "lattice plane S wave at 20 particles per wavelength: |speed / vs - 1|");
  CHECK(std::abs(cp / kMaterial.p_wave_speed - 1.0) < 0.01);
  CHECK(std::abs(cs / kMaterial.s_wave_speed - 1.0) < 0.01);
}

TEST_CASE("lattice dispersion curve against the analytic dispersion relation", "[integration][dem][waves]") {
  const double courant = 0.3;
  double worst = 0.0;
  std::printf("  q a     P: omega measured   analytic (dt)   rel.err  |  S: omega measured   analytic (dt)   rel.err\n");
  for (int m = 1; m <= 10; ++m) {  // qa = 2π m / 20, up to the zone boundary qa = π
    const Measured p = standing_wave(20, m, 0, courant);
    const Measured s = standing_wave(20, m, 1, courant);
    const double ep = p.omega / p.omega_discrete - 1.0;
    const double es = s.omega / s.omega_discrete - 1.0;
    std::printf("  %.4f  %14.6f %14.6f %+10.2e  |  %14.6f %14.6f %+10.2e\n", p.q * 5.0, p.omega, p.omega_discrete, ep,
                s.omega, s.omega_discrete, es);
    worst = std::max({worst, std::abs(ep), std::abs(es)});
  }
  std::printf("largest relative difference between measured and analytic lattice frequencies: %.2e\n", worst);
  // The zero-crossing estimate over ~6 periods is exact for a pure mode up to the linear interpolation of the
  // crossings (error ~ (ω dt)² / 12 per crossing, partly cancelling): 1e-3 bounds it with a wide margin.
  cosim::testing::record_result("dem.lattice_waves.dispersion_error", worst, cosim::testing::below(1e-3),
                                cosim::testing::Unit::fraction,
                                "lattice P and S modes, qa up to pi: worst |measured / analytic lattice frequency - 1|");
  CHECK(worst < 1e-3);
}
