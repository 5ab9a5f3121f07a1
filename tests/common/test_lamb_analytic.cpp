// Lamb's problem (2-D plane strain, vertical line force on the surface): Rayleigh speed, Ricker spectrum,
// Cagniard–de Hoop impulse-response structure, and the Cagniard–de Hoop vs frequency–wavenumber comparison.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <vector>

#include "cosim/common/error.hpp"
#include "cosim/common/lamb_analytic.hpp"
#include "cosim/common/ricker.hpp"
#include "../support/results_record.hpp"

namespace {

using cosim::analytic::ElasticHalfSpace;

// Reference material: ρ = 2200 kg/m³, λ = μ = 7.52 GPa.
const ElasticHalfSpace kReference{2200.0, 3202.3, 1848.9};

std::vector<double> time_axis(double t_end, double dt) {
  std::vector<double> t;
  const int n = static_cast<int>(std::lround(t_end / dt));
  for (int i = 0; i <= n; ++i) t.push_back(i * dt);
  return t;
}

double relative_l2(const std::vector<double>& reference, const std::vector<double>& other) {
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < reference.size(); ++i) {
    num += (other[i] - reference[i]) * (other[i] - reference[i]);
    den += reference[i] * reference[i];
  }
  return std::sqrt(num / den);
}

double max_abs(const std::vector<double>& v) {
  double m = 0.0;
  for (const double value : v) m = std::max(m, std::abs(value));
  return m;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// Time of the extremum of v closest to guess (within ±window), refined by a parabola through 3 samples.
double extremum_time(const std::vector<double>& t, const std::vector<double>& v, double guess, double window,
                     bool minimum) {
  std::size_t best = 0;
  double best_value = minimum ? 1e300 : -1e300;
  for (std::size_t i = 1; i + 1 < t.size(); ++i) {
    if (std::abs(t[i] - guess) > window) continue;
    if (minimum ? v[i] < best_value : v[i] > best_value) {
      best_value = v[i];
      best = i;
    }
  }
  REQUIRE(best > 0);
  const double a = v[best - 1], b = v[best], c = v[best + 1];
  const double dt = t[best + 1] - t[best];
  return t[best] + 0.5 * dt * (a - c) / (a - 2.0 * b + c);
}

/// Linearly interpolated zero crossing of v between t_from and t_to (the first sign change).
double zero_crossing(const std::vector<double>& t, const std::vector<double>& v, double t_from, double t_to) {
  for (std::size_t i = 0; i + 1 < t.size(); ++i) {
    if (t[i] < t_from || t[i + 1] > t_to) continue;
    if ((v[i] <= 0.0) != (v[i + 1] <= 0.0)) return t[i] - v[i] * (t[i + 1] - t[i]) / (v[i + 1] - v[i]);
  }
  FAIL("no zero crossing found");
  return 0.0;
}

}  // namespace

TEST_CASE("Rayleigh wave speed: exact values for nu = 1/4 and nu = 0, and the reference material",
          "[unit][lamb]") {
  using cosim::analytic::rayleigh_wave_speed;
  // ν = 1/4 (vp = √3 vs): the Rayleigh cubic factorises, cR = vs sqrt(2 − 2/√3). Bisection is run to a few
  // ulp of y = (cR/vs)², so the relative error must be at the 1e-15 level; 1e-13 leaves room for round-off.
  const double vs = 1848.9;
  const double exact_quarter = vs * std::sqrt(2.0 - 2.0 / std::sqrt(3.0));
  const double quarter = rayleigh_wave_speed(std::sqrt(3.0) * vs, vs);
  std::printf("[lamb] cR(nu=1/4)/vs = %.15f, exact %.15f, rel. error %.2e\n", quarter / vs, exact_quarter / vs,
              std::abs(quarter / exact_quarter - 1.0));
  CHECK(std::abs(quarter / exact_quarter - 1.0) < 1e-13);
  // ν = 0 (vp = √2 vs): (y − 2)(y² − 6y + 4) = 0, cR = vs sqrt(3 − √5).
  const double exact_zero = vs * std::sqrt(3.0 - std::sqrt(5.0));
  const double zero = rayleigh_wave_speed(std::sqrt(2.0) * vs, vs);
  std::printf("[lamb] cR(nu=0)/vs = %.15f, exact %.15f, rel. error %.2e\n", zero / vs, exact_zero / vs,
              std::abs(zero / exact_zero - 1.0));
  CHECK(std::abs(zero / exact_zero - 1.0) < 1e-13);
  // Reference material (λ = μ, so ν ≈ 1/4 up to the 5-digit rounding of vp, vs): the quoted 0.9194 vs has 4
  // digits, so agreement to 5e-5 is what can be asserted.
  const double reference = rayleigh_wave_speed(kReference.p_wave_speed, kReference.s_wave_speed);
  std::printf("[lamb] reference material: cR = %.4f m/s, cR/vs = %.6f (expected 0.9194)\n", reference,
              reference / kReference.s_wave_speed);
  CHECK(std::abs(reference / kReference.s_wave_speed - 0.9194) < 5e-5);
  // Viktorov's approximation cR/vs ≈ (0.87 + 1.12ν)/(1 + ν) is accurate to about 0.5 % for 0 ≤ ν < 1/2.
  for (const double nu : {0.05, 0.15, 0.3, 0.4, 0.45, 0.49}) {
    const double vp_over_vs = std::sqrt((2.0 - 2.0 * nu) / (1.0 - 2.0 * nu));
    const double ratio = rayleigh_wave_speed(vp_over_vs * vs, vs) / vs;
    const double approx = (0.87 + 1.12 * nu) / (1.0 + nu);
    std::printf("[lamb] nu = %.2f: cR/vs = %.6f, Viktorov approx %.6f, rel. diff %.2e\n", nu, ratio, approx,
                std::abs(ratio / approx - 1.0));
    CHECK(std::abs(ratio / approx - 1.0) < 5e-3);
  }
  CHECK_THROWS_AS(rayleigh_wave_speed(1000.0, 1000.0), cosim::Error);
  CHECK_THROWS_AS(rayleigh_wave_speed(1000.0, -1.0), cosim::Error);
}

TEST_CASE("Ricker spectrum: analytic continuation matches the project's magnitude and direct quadrature",
          "[unit][lamb]") {
  const cosim::Ricker ricker;
  double worst_magnitude = 0.0;
  for (const double w : {1.0, 30.0, 91.1, 200.0, 400.0}) {
    const double a = std::abs(cosim::analytic::ricker_spectrum(ricker, w));
    worst_magnitude = std::max(worst_magnitude, std::abs(a / ricker.spectrum_magnitude(w) - 1.0));
  }
  std::printf("[lamb] |ricker_spectrum| vs Ricker::spectrum_magnitude: max rel. diff %.2e\n", worst_magnitude);
  CHECK(worst_magnitude < 1e-13);  // same closed form, evaluated in complex vs real arithmetic
  // Complex frequency ω = ωr − iε: compare with ∫ F(t) e^{−iωt} dt by the trapezoidal rule on [t0 − 1, t0 + 1]
  // (the integrand is a Gaussian times polynomial: the trapezoidal rule with dt = 0.2 ms is accurate to
  // round-off, and the truncated tails are below e^{−(π fc)²} ≈ 1e-900).
  double worst = 0.0;
  for (const double wr : {0.0, 50.0, 91.1, 300.0}) {
    const std::complex<double> w(wr, -2.0);
    std::complex<double> sum = 0.0;
    const double dt = 2e-4;
    for (int i = -5000; i <= 5000; ++i) {
      const double t = ricker.delay + i * dt;
      sum += ricker(t) * std::exp(std::complex<double>(0.0, -1.0) * w * t) * dt;
    }
    const std::complex<double> closed = cosim::analytic::ricker_spectrum(ricker, w);
    worst = std::max(worst, std::abs(sum - closed) / std::abs(closed));
  }
  std::printf("[lamb] ricker_spectrum at complex frequency vs direct quadrature: max rel. diff %.2e\n", worst);
  CHECK(worst < 1e-10);
}

TEST_CASE("Lamb impulse response: arrivals, Rayleigh pole and Dirac term, ellipticity", "[unit][lamb]") {
  // Poisson solid, so that the Rayleigh ellipticity can be compared with the plane-wave eigenvector.
  const double vs = 1848.9;
  const ElasticHalfSpace poisson{2200.0, std::sqrt(3.0) * vs, vs};
  const double x = 700.0;
  const auto g = cosim::analytic::lamb_impulse_response(poisson, x);
  const double tp = g.arrivals.p_wave, ts = g.arrivals.s_wave, tr = g.arrivals.rayleigh;
  std::printf("[lamb] x = %.0f m: tP = %.6f s, tS = %.6f s, tR = %.6f s\n", x, tp, ts, tr);
  CHECK(tp == Approx(x / poisson.p_wave_speed).epsilon(1e-14));
  CHECK(ts == Approx(x / vs).epsilon(1e-14));

  // Nothing before the P arrival; both components non-zero right after it.
  CHECK(g.regular(0.999 * tp).first == 0.0);
  CHECK(g.regular(0.999 * tp).second == 0.0);
  CHECK(std::abs(g.regular(1.01 * tp).first) > 0.0);
  CHECK(std::abs(g.regular(1.01 * tp).second) > 0.0);
  // The P onset is a square-root one: G(tP + δ)/sqrt(δ) tends to a constant.
  const double onset_ratio = (g.regular(tp + 1e-8).second / std::sqrt(1e-8)) /
                             (g.regular(tp + 4e-8).second / std::sqrt(4e-8));
  std::printf("[lamb] P onset sqrt ratio (expect 1): %.6f\n", onset_ratio);
  CHECK(std::abs(onset_ratio - 1.0) < 1e-3);
  // At the S arrival the horizontal component's ordinary part ends (square-root decay to zero), and the
  // vertical one is continuous.
  const double s_ratio = (g.regular(ts - 1e-8).first / std::sqrt(1e-8)) /
                         (g.regular(ts - 4e-8).first / std::sqrt(4e-8));
  std::printf("[lamb] S end of G_x: sqrt ratio (expect 1) %.6f; G_x(tS+) = %.3e\n", s_ratio,
              g.regular(ts + 1e-9).first);
  CHECK(std::abs(s_ratio - 1.0) < 1e-3);
  CHECK(g.regular(ts + 1e-9).first == 0.0);
  const double gz_minus = g.regular(ts - 1e-12).second, gz_plus = g.regular(ts + 1e-12).second;
  std::printf("[lamb] G_z across tS: %.8e / %.8e\n", gz_minus, gz_plus);
  CHECK(gz_plus == Approx(gz_minus).epsilon(1e-4));

  // The Rayleigh pole of G_z sits at tR = x/cR (cR from the rationalised cubic, the kernel uses the
  // irrational Rayleigh function) with the coefficient C_z on both sides: (t − tR) G_z(t) → C_z.
  for (const double delta : {1e-6, -1e-6}) {
    const double t = tr * (1.0 + delta);
    const double ratio = (t - tr) * g.regular(t).second / g.rayleigh_pole_z;
    std::printf("[lamb] (t - tR) G_z(t) / C_z at t = tR(1%+.0e) = %.8f\n", delta, ratio);
    CHECK(std::abs(ratio - 1.0) < 1e-4);  // O(δ) correction from the regular part
  }
  // Ellipticity of the Rayleigh wave: |uz/ux| = π|C_z/B_x| must equal the plane-wave eigenvector ratio
  // α ξ² / |2 − ξ² − 2αβ|, ξ = cR/vs, α = sqrt(1 − ξ² vs²/vp²), β = sqrt(1 − ξ²)  (≈ 1.4679 for ν = 1/4).
  const double xi2 = 2.0 - 2.0 / std::sqrt(3.0);
  const double alpha = std::sqrt(1.0 - xi2 / 3.0), beta = std::sqrt(1.0 - xi2);
  const double eigen_ratio = alpha * xi2 / std::abs(2.0 - xi2 - 2.0 * alpha * beta);
  const double cdh_ratio = M_PI * std::abs(g.rayleigh_pole_z / g.rayleigh_dirac_x);
  std::printf("[lamb] Rayleigh |uz/ux|: CdH %.10f, plane-wave eigenvector %.10f\n", cdh_ratio, eigen_ratio);
  CHECK(cdh_ratio == Approx(eigen_ratio).epsilon(1e-10));
  // Signs (x > 0): retrograde ellipse, the ux pulse has the sign of −F (towards the source under the
  // downward load), and the late-time G_z is negative (the surface sinks, as in the static solution).
  CHECK(g.rayleigh_dirac_x < 0.0);
  CHECK(g.rayleigh_pole_z < 0.0);
  CHECK(g.regular(20.0 * tr).second < 0.0);
  const auto mirrored = cosim::analytic::lamb_impulse_response(poisson, -x);
  CHECK(mirrored.rayleigh_dirac_x == -g.rayleigh_dirac_x);
  CHECK(mirrored.rayleigh_pole_z == g.rayleigh_pole_z);

  CHECK_THROWS_AS(cosim::analytic::lamb_impulse_response(poisson, 0.0), cosim::Error);
}

TEST_CASE("Lamb: Cagniard-de Hoop and frequency-wavenumber solutions agree, arrival times",
          "[integration][lamb]") {
  const cosim::Ricker ricker;  // A = 2e5 N/m, fc = 14.5 Hz, t0 = 0.1 s
  const double wp = M_PI * ricker.central_frequency;
  const std::vector<double> t = time_axis(1.5, 2.5e-4);
  const double cr = cosim::analytic::rayleigh_wave_speed(kReference.p_wave_speed, kReference.s_wave_speed);

  for (const double x : {500.0, 1000.0}) {
    auto start = std::chrono::steady_clock::now();
    const auto cdh = cosim::analytic::lamb_surface_displacement(kReference, ricker, x, t);
    const double cdh_seconds = seconds_since(start);
    start = std::chrono::steady_clock::now();
    const auto fk = cosim::analytic::lamb_surface_displacement_fk(kReference, ricker, x, t);
    const double fk_seconds = seconds_since(start);

    const double ex = relative_l2(cdh.ux, fk.ux), ez = relative_l2(cdh.uz, fk.uz);
    std::printf("[lamb] x = %4.0f m: relative L2 difference CdH vs f-k over [0, 1.5] s: ux %.3e, uz %.3e "
                "(max|ux| = %.4e m, max|uz| = %.4e m; CdH %.3f s, f-k %.3f s)\n",
                x, ex, ez, max_abs(cdh.ux), max_abs(cdh.uz), cdh_seconds, fk_seconds);
    // The requirement is 1e-3. Both evaluations are converged far beyond that (quadrature/trapezoidal errors
    // are exponentially small; measured ~1e-11), so 1e-3 leaves a wide margin and still catches any error
    // in a sign, a factor, a branch or a Rayleigh-pole treatment (those give O(1) differences).
    const std::string where = "x = " + std::to_string(static_cast<int>(x)) + " m";
    cosim::testing::record_result("analytic.lamb.x" + std::to_string(static_cast<int>(x)) + ".cdh_vs_fk.ux", ex,
                                  cosim::testing::below(1e-3), cosim::testing::Unit::fraction,
                                  "Lamb's solution at " + where + ": ux, Cagniard-de Hoop against frequency-wavenumber, "
                                  "relative L2", cosim::testing::Shown::round_off);
    cosim::testing::record_result("analytic.lamb.x" + std::to_string(static_cast<int>(x)) + ".cdh_vs_fk.uz", ez,
                                  cosim::testing::below(1e-3), cosim::testing::Unit::fraction,
                                  "Lamb's solution at " + where + ": uz, Cagniard-de Hoop against frequency-wavenumber, "
                                  "relative L2", cosim::testing::Shown::round_off);
    CHECK(ex < 1e-3);
    CHECK(ez < 1e-3);

    // Arrivals, checked on the f-k traces (independent of the Cagniard–de Hoop formulas).
    const double tp = x / kReference.p_wave_speed, tr = x / cr;
    const double scale = std::max(max_abs(fk.ux), max_abs(fk.uz));
    // (1) Quiet before the P wave: for t < t0 + tP − 4/(π fc) the Ricker is below 3.5e-6 of its peak, and
    //     the P wave is a few % of the Rayleigh wave, so |u| must be < 1e-6 max|u| there.
    double before = 0.0, around_p = 0.0;
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double u = std::max(std::abs(fk.ux[i]), std::abs(fk.uz[i]));
      if (t[i] < ricker.delay + tp - 4.0 / wp) before = std::max(before, u);
      if (std::abs(t[i] - (ricker.delay + tp)) < 1.0 / wp) around_p = std::max(around_p, u);
    }
    std::printf("[lamb] x = %4.0f m: max|u| before t0 + tP - 4/(pi fc): %.2e of max; around t0 + tP: %.2e\n", x,
                before / scale, around_p / scale);
    CHECK(before / scale < 1e-6);
    CHECK(around_p / scale > 1e-3);  // the P wave is there (it is ~1e-2 of the Rayleigh wave)
    // (2) Rayleigh pulse: ux ≈ B_x F(t − tR) (B_x < 0) has its minimum, and uz ≈ π C_z H[F](t − tR) its zero
    //     crossing, at t0 + tR. The body waves that still overlap the pulse (pulse half-width ~2/(π fc) = 44 ms
    //     against tR − tS = 24 ms at 500 m, 47 ms at 1000 m) shift them slightly: measured 0.1 ms at 500 m
    //     and < 0.03 ms at 1000 m. The 1 ms tolerance (1.5 % of the Ricker period, 3 % of x/cR − x/vs at
    //     500 m) is 10 times the measured shift and still rejects a wrong cR (cR off by 0.5 % moves t0 + tR
    //     by 1.5 ms at 500 m) or a wrong pulse phase (uz would peak, not cross zero, at t0 + tR).
    const double t_ux = extremum_time(t, fk.ux, ricker.delay + tr, 1.0 / wp, true);
    const double t_uz = zero_crossing(t, fk.uz, ricker.delay + tr - 0.5 / wp, ricker.delay + tr + 0.5 / wp);
    std::printf("[lamb] x = %4.0f m: t0 + x/cR = %.5f s; ux minimum at %.5f s (%+.2e s), uz zero crossing at "
                "%.5f s (%+.2e s)\n",
                x, ricker.delay + tr, t_ux, t_ux - ricker.delay - tr, t_uz, t_uz - ricker.delay - tr);
    CHECK(std::abs(t_ux - ricker.delay - tr) < 1e-3);
    CHECK(std::abs(t_uz - ricker.delay - tr) < 1e-3);
#ifdef NDEBUG
    CHECK(fk_seconds < 10.0);  // "under ~20 s for two receivers" (optimised builds only)
#endif
  }
}

TEST_CASE("Lamb Cagniard-de Hoop: speed for 4 receivers x 10000 samples, symmetry, far-field Rayleigh pulse",
          "[unit][lamb]") {
  const cosim::Ricker ricker;
  const std::vector<double> t = time_axis(2.0, 2e-4);  // 10 001 samples
  const auto start = std::chrono::steady_clock::now();
  std::vector<cosim::analytic::SurfaceDisplacement> traces;
  for (const double x : {250.0, 500.0, 750.0, 1000.0})
    traces.push_back(cosim::analytic::lamb_surface_displacement(kReference, ricker, x, t));
  const double seconds = seconds_since(start);
  std::printf("[lamb] CdH: 4 receivers x %zu samples in %.3f s\n", t.size(), seconds);
#ifdef NDEBUG
  CHECK(seconds < 2.0);
#endif
  // Mirror receiver: ux odd, uz even in x.
  const auto mirrored = cosim::analytic::lamb_surface_displacement(kReference, ricker, -500.0, t);
  double asym = 0.0;
  for (std::size_t i = 0; i < t.size(); ++i)
    asym = std::max({asym, std::abs(mirrored.ux[i] + traces[1].ux[i]), std::abs(mirrored.uz[i] - traces[1].uz[i])});
  CHECK(asym == 0.0);

  // Far from the source (x = 4000 m, tR − tS = 0.19 s ≫ pulse width) the body waves have separated from the
  // Rayleigh pulse, whose ux must then be B_x F(t − tR) with B_x from the impulse response: the remaining
  // difference is the body-wave tail (∝ 1/x), asserted below 1 % of the pulse.
  const double x = 4000.0;
  const auto g = cosim::analytic::lamb_impulse_response(kReference, x);
  const std::vector<double> tf = time_axis(3.5, 2.5e-4);
  const auto far = cosim::analytic::lamb_surface_displacement(kReference, ricker, x, tf);
  double diff = 0.0, peak = 0.0;
  for (std::size_t i = 0; i < tf.size(); ++i) {
    if (std::abs(tf[i] - ricker.delay - g.arrivals.rayleigh) > 0.1) continue;
    const double rayleigh = g.rayleigh_dirac_x * ricker(tf[i] - g.arrivals.rayleigh);
    diff = std::max(diff, std::abs(far.ux[i] - rayleigh));
    peak = std::max(peak, std::abs(rayleigh));
  }
  std::printf("[lamb] x = 4000 m: max |ux - B_x F(t - tR)| near the Rayleigh pulse = %.2e of the pulse\n",
              diff / peak);
  CHECK(diff / peak < 1e-2);
}
