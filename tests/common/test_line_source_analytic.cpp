// The explosive line source in a full space (line_source_analytic.hpp): the η-form of u_r against the
// r-derivative of the independently evaluated potential, quadrature convergence, the near-impulsive and the
// static limits (which fix the sign: outwards for a growing moment), and the Ricker's derivative.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "cosim/common/line_source_analytic.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/ricker.hpp"

namespace {

// The reference material (DESIGN §3): λ = μ = 7.52 GPa.
const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
const cosim::analytic::ElasticFullSpace kMedium{kMaterial.density, kMaterial.p_wave_speed};

}  // namespace

TEST_CASE("Ricker derivative against a centred difference", "[unit][analytic]") {
  const cosim::Ricker ricker{1.0e6, 14.5, 0.1};
  double worst = 0.0;
  const double h = 1e-6;  // s: truncation error ~ h² |F'''| / 6 ~ 1e-12 relative here
  for (double t = 0.0; t <= 0.2; t += 0.003) {
    const double difference = (ricker(t + h) - ricker(t - h)) / (2.0 * h);
    worst = std::max(worst, std::abs(difference - ricker.derivative(t)));
  }
  const double peak = 1.0e6 * M_PI * 14.5 * 2.0;  // |F'| is below ~2 A π fc
  std::printf("Ricker derivative: max |centred difference − F'| = %.3e of A π fc\n", worst / (peak / 2.0));
  CHECK(worst / peak < 1e-8);
}

TEST_CASE("explosive line source: u_r = ∂φ/∂r, converged quadrature", "[unit][analytic]") {
  const cosim::Ricker ricker{1.0e6, 14.5, 0.1};
  const cosim::analytic::MomentHistory history = cosim::analytic::ricker_moment_history(ricker);
  const double vp = kMedium.p_wave_speed;
  double worst_derivative = 0.0, worst_convergence = 0.0, peak = 0.0;
  for (const double r : {50.0, 200.0, 600.0}) {
    for (double t = r / vp; t < r / vp + 0.3; t += 0.0025) {
      const double u = cosim::analytic::explosive_line_source_radial_displacement(kMedium, history, r, t);
      const double u_fine = cosim::analytic::explosive_line_source_radial_displacement(kMedium, history, r, t, 32);
      // Centred difference of the potential in r: the pulse spans vp/(π fc) ≈ 70 m, so a 0.1 m step truncates
      // at ~(0.1/70)²/6 ≈ 3e-7 and loses ~1e-16 × 70/0.1 to cancellation.
      const double dr = 0.1;
      const double phi_plus = cosim::analytic::explosive_line_source_potential(kMedium, history, r + dr, t);
      const double phi_minus = cosim::analytic::explosive_line_source_potential(kMedium, history, r - dr, t);
      const double derivative = (phi_plus - phi_minus) / (2.0 * dr);
      peak = std::max(peak, std::abs(u));
      worst_derivative = std::max(worst_derivative, std::abs(derivative - u));
      worst_convergence = std::max(worst_convergence, std::abs(u_fine - u));
    }
  }
  std::printf("u_r: peak %.4e m; max |dφ/dr − u_r| %.3e of the peak; 8 vs 32 panels per time scale: %.3e\n", peak,
              worst_derivative / peak, worst_convergence / peak);
  CHECK(worst_derivative / peak < 1e-5);
  CHECK(worst_convergence / peak < 1e-12);
}

TEST_CASE("explosive line source: impulsive and static limits (outwards for a growing moment)", "[unit][analytic]") {
  // M0(τ) = M∞ (1 + erf((τ − τc)/w)) / 2, a smoothed step of width w much shorter than the travel time.
  const double m_final = 1.0e6, centre = 0.05, width = 2e-4;
  cosim::analytic::MomentHistory step;
  step.moment = [=](double t) { return 0.5 * m_final * (1.0 + std::erf((t - centre) / width)); };
  step.rate = [=](double t) {
    const double s = (t - centre) / width;
    return m_final / (width * std::sqrt(M_PI)) * std::exp(-s * s);
  };
  step.begin = centre - 9.0 * width;  // exp(−81): zero to round-off
  step.end = centre + 9.0 * width;
  step.time_scale = width;
  const double r = 300.0, vp = kMedium.p_wave_speed, travel = r / vp;
  const double static_value = m_final / (2.0 * M_PI * (kMaterial.lambda + 2.0 * kMaterial.mu) * r);
  double worst = 0.0;
  for (const double lag : {2.0, 5.0, 20.0, 200.0}) {  // t − τc in units of r/vp
    const double t = centre + lag * travel;
    const double u = cosim::analytic::explosive_line_source_radial_displacement(kMedium, step, r, t);
    // For an impulsive rate: u_r = M∞ (t − τc) / (2π ρ vp² r sqrt((t − τc)² − (r/vp)²)), → static as t → ∞.
    const double impulsive = static_value * lag / std::sqrt(lag * lag - 1.0);
    std::printf("t − τc = %5.0f r/vp: u_r = %.9e m, impulsive-rate formula %.9e m, static %.9e m\n", lag, u, impulsive,
                static_value);
    worst = std::max(worst, std::abs(u - impulsive) / static_value);
    CHECK(u > 0.0);  // outwards
  }
  // The step's width w adds O((w / (t − τc − r/vp))²) ≤ 4e-6 (smallest lag).
  CHECK(worst < 1e-5);
  // Before the P arrival nothing moves.
  CHECK(cosim::analytic::explosive_line_source_radial_displacement(kMedium, step, r, step.begin + 0.99 * travel) == 0.0);
}
