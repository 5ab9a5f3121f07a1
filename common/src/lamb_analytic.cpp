// Lamb's problem, 2-D plane strain, vertical line force on the surface, surface receivers.
// Conventions: see lamb_analytic.hpp (x horizontal, z up, medium z < 0, σ_zz(x,0,t) = −F(t) δ(x), σ_xz = 0).
//
// ─── Method 1: Cagniard–de Hoop ──────────────────────────────────────────────────────────────────────────
// Reference followed: A. T. de Hoop, "A modification of Cagniard's method for solving seismic pulse problems",
// Appl. Sci. Res. B 8, 349–356 (1960): one-sided Laplace transform in t (real s > 0), spatial Fourier
// transform with wavenumber k = sκ, and deformation of the κ-path so that the kernel becomes a Laplace
// transform whose original is read off. The problem is Lamb's line-load problem: H. Lamb, "On the propagation
// of tremors over the surface of an elastic solid", Phil. Trans. R. Soc. Lond. A 203, 1–42 (1904); see also
// J. Miklowitz, "The Theory of Elastic Waves and Waveguides" (North-Holland, 1978) for the plane-strain
// Lamb problem. The structure found below (for a step load: a logarithmic singularity of uz and a jump of ux
// at the Rayleigh arrival) is the classical one. The algebra was carried out for this file — no printed
// formula was transcribed — and it is cross-checked to ~1e-11 against the independent method 2
// (tests/common/test_lamb_analytic.cpp).
//
// Potentials u = ∇φ + ∇×(ψ e_y):  ux = ∂xφ − ∂zψ,  uz = ∂zφ + ∂xψ.  With the Laplace transform in t and
// u(x) = (1/2π)∫ û(k) e^{ikx} dk, k = sκ, the solution bounded for z → −∞ is φ ∝ e^{s ηp z}, ψ ∝ e^{s ηs z},
//   ηp = sqrt(κ² + 1/vp²),  ηs = sqrt(κ² + 1/vs²)   (Re η > 0, branch cuts on κ = ±i p, p > 1/v).
// The traction conditions give, at z = 0 (μ = ρ vs²),
//   ûz = −F̃ ηp / (s μ vs² Ř(κ)),   ûx = −i κ F̃ (2κ² + 1/vs² − 2ηpηs) / (s μ Ř(κ)),
//   Ř(κ) = (2κ² + 1/vs²)² − 4κ² ηp ηs          (Rayleigh function; zeros at κ = ±i/cR).
// Then u(x, s) = (s/2π) ∫ û e^{i s κ x} dκ. For x > 0 the path is closed in Im κ > 0 and wraps the cut
// κ = i p, p ∈ (1/vp, ∞): with κ = i p ± 0, e^{isκx} = e^{−s p x}, and the substitution t = p x turns the
// integral into a Laplace transform, so the impulse response is read off directly. On the cut (q = 1/vs² − 2p²,
// ap = sqrt(p² − 1/vp²), bs = sqrt(1/vs² − p²), as = sqrt(p² − 1/vs²)), on the side Re κ > 0:
//   ηp = i ap;  ηs = bs (p < 1/vs) or i as (p > 1/vs);  Ř = q² + 4p² ηpηs;
// the other side carries the complex-conjugate values. The Rayleigh zero p = pR = 1/cR lies on the cut, where
// Ř = D(p) = q² − 4p² ap as is the same real function on both sides; the path is indented around it on both
// sides (half residues). Result, with p = t/x, t > tP = x/vp, prefactor K = 1/(π μ vs² x):
//   Gz(t) = K ap q² / (q⁴ + 16 p⁴ ap² bs²)                       for tP < t < tS,
//   Gz(t) = K ap / D(p)                                            for t > tS   (Cauchy PV at tR),
//   Gx(t) = K 2 p ap bs q / (q⁴ + 16 p⁴ ap² bs²)                  for tP < t < tS,  0 for t > tS,
//   plus, in Gx only, the Dirac term  Bx δ(t − tR),  Bx = −pR N(pR) / (μ D'(pR)),  N = q + 2 ap as.
// (The half residues of the two sides add for ux — the kernel is even across the cut there — and cancel for
// uz, whose kernel is odd; the cut discontinuity of uz instead contains the pole, giving the PV term
//   Gz ≈ Cz / (t − tR),  Cz = ap(pR) / (π μ vs² D'(pR)).)
// For x < 0, ux is odd and uz even in x.
// Checks: at late times Gz → −1/(2π μ vs² t (1/vs² − 1/vp²)) < 0 (downward, the 2-D static solution grows
// like −log t); π|Cz/Bx| = 2 pR ap(pR)/(2pR² − 1/vs²) = 1.4678 for ν = 1/4, the known Rayleigh ellipticity.
//
// Convolution with F: u(t) = ∫ G(τ) F(t − τ) dτ. F is negligible outside |t − t0| < 6.5/(π fc), so only a
// finite τ-window contributes. The τ-axis is covered by a fixed set of Gauss–Legendre nodes per receiver:
//   [tP, tS]       mapped τ = tP + (tS − tP)(1 − cos θ)/2, which makes the √ end behaviour analytic in θ;
//   [tS, 2tR − tS]  symmetric about tR: nodes tR ± r with equal weights, r = d v(2 − v), d = tR − tS. The
//                  pair sum Gz(tR + r)F(t−tR−r) + Gz(tR − r)F(t−tR+r) is bounded as r → 0 (the 1/r parts
//                  cancel exactly), so this evaluates the principal value accurately; the map also removes
//                  the √ behaviour at r = d (τ = tS);
//   [2tR − tS, ∞)   ordinary panels (Gz is smooth there).
// The Dirac term of ux is applied exactly: ux += Bx F(t − tR).
//
// ─── Method 2: frequency–wavenumber integration (independent) ───────────────────────────────────────────
// Transforms F̂(ω) = ∫F e^{−iωt} dt and û(k) = ∫u e^{ikx} dx; plane waves e^{i(ωt − kx)} in z < 0 with vertical
// decay e^{γ z}, γ = sqrt(k² − ω²/c²) (principal root). Solving σ_xz = 0, σ_zz = −F̂ at z = 0:
//   ûz = F̂ γp ω² / (μ vs² R(k)),   ûx = i k F̂ (2k² − ω²/vs² − 2γpγs) / (μ R(k)),
//   R(k) = (2k² − ω²/vs²)² − 4 k² γp γs.
// ω is taken complex, ω = ωr − iε (the transforms of causal signals are analytic for Im ω < 0), so the
// Rayleigh pole and the branch points sit at a distance ≥ ε/vp off the real k-axis. Then
//   uz(x, ω) = (1/π) ∫_0^∞ ûz cos(kx) dk,   ux(x, ω) = (1/π) ∫_0^∞ (−i ûx) sin(kx) dk,
// evaluated by the trapezoidal rule (exponentially accurate for integrands analytic in a strip, and the
// integrands are even in k) after subtracting the 1/k large-k asymptotes cz/sqrt(k² + k0²) and cx k/(k² + k0²),
// whose transforms are added back exactly (cz K0(k0 x) and cx (π/2) e^{−k0 x}); the O(k⁻³) remainder is rolled
// off smoothly (erfc taper) far out in the asymptotic range. Finally
//   u(t) = e^{εt} (1/2π) ∫ û(ωr − iε) e^{iωr t} dωr
// by a direct sum over ωr = nΔω (period 2π/Δω long enough that the damped wrap-around is negligible).

#include "cosim/common/lamb_analytic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "cosim/common/error.hpp"

namespace cosim::analytic {
namespace {

constexpr double kPi = 3.14159265358979323846;

void validate(const ElasticHalfSpace& hs) {
  cosim::require(std::isfinite(hs.density) && hs.density > 0.0,
                 "Lamb analytic solution: density must be positive and finite, got " + std::to_string(hs.density));
  cosim::require(std::isfinite(hs.s_wave_speed) && hs.s_wave_speed > 0.0,
                 "Lamb analytic solution: s_wave_speed must be positive and finite, got " +
                     std::to_string(hs.s_wave_speed));
  cosim::require(std::isfinite(hs.p_wave_speed) && hs.p_wave_speed > hs.s_wave_speed,
                 "Lamb analytic solution: p_wave_speed (" + std::to_string(hs.p_wave_speed) +
                     ") must exceed s_wave_speed (" + std::to_string(hs.s_wave_speed) + ")");
}

void validate(const cosim::Ricker& ricker) {
  cosim::require(std::isfinite(ricker.central_frequency) && ricker.central_frequency > 0.0,
                 "Lamb analytic solution: Ricker central_frequency must be positive, got " +
                     std::to_string(ricker.central_frequency));
  cosim::require(std::isfinite(ricker.amplitude) && std::isfinite(ricker.delay),
                 "Lamb analytic solution: Ricker amplitude and delay must be finite");
}

void validate_times(const std::vector<double>& times) {
  for (const double t : times)
    cosim::require(std::isfinite(t), "Lamb analytic solution: the requested times must be finite");
}

void validate_offset(double x) {
  cosim::require(std::isfinite(x) && x != 0.0,
                 "Lamb analytic solution: the receiver offset x must be finite and non-zero (the surface "
                 "displacement is singular under the load), got " + std::to_string(x));
}

/// Gauss–Legendre rule on [0, 1] (nodes ascending), by Newton iteration on P_n.
struct Quadrature {
  std::vector<double> node, weight;
};

Quadrature gauss_legendre_unit(int n) {
  Quadrature q;
  q.node.resize(n);
  q.weight.resize(n);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(kPi * (i + 0.75) / (n + 0.5));
    double derivative = 1.0;
    for (int iteration = 0; iteration < 100; ++iteration) {
      double p0 = 1.0, p1 = z;
      for (int j = 2; j <= n; ++j) {
        const double p2 = ((2.0 * j - 1.0) * z * p1 - (j - 1.0) * p0) / j;
        p0 = p1;
        p1 = p2;
      }
      derivative = n * (z * p1 - p0) / (z * z - 1.0);
      const double step = p1 / derivative;
      z -= step;
      if (std::abs(step) < 1e-16) break;
    }
    // z descends with i; map to [0, 1] ascending.
    q.node[n - 1 - i] = 0.5 * (1.0 + z);
    q.weight[n - 1 - i] = 1.0 / ((1.0 - z * z) * derivative * derivative);  // = (2/((1−z²)P'²)) / 2
  }
  return q;
}

/// sqrt(p² − s²) for p ≥ s ≥ 0 without cancellation.
double root_diff(double p, double s) { return std::sqrt(std::max(0.0, (p - s) * (p + s))); }

// ---------------------------------------------------------------------------------------------------------
// Cagniard–de Hoop impulse response (x > 0).
struct CdhKernel {
  double mu, sp, ss, x;  // shear modulus, slownesses 1/vp and 1/vs, offset > 0
  double prefactor;      // 1/(π μ vs² x)

  CdhKernel(const ElasticHalfSpace& hs, double offset)
      : mu(hs.density * hs.s_wave_speed * hs.s_wave_speed),
        sp(1.0 / hs.p_wave_speed),
        ss(1.0 / hs.s_wave_speed),
        x(offset),
        prefactor(1.0 / (kPi * mu * hs.s_wave_speed * hs.s_wave_speed * offset)) {}

  /// {Gx, Gz} ordinary parts at time τ.
  [[nodiscard]] std::pair<double, double> operator()(double tau) const {
    const double p = tau / x;
    if (!(p > sp)) return {0.0, 0.0};
    const double ap = root_diff(p, sp);
    const double q = ss * ss - 2.0 * p * p;
    if (p < ss) {
      const double bs = root_diff(ss, p);
      const double q2 = q * q;
      const double m = p * p * ap * bs;
      const double den = q2 * q2 + 16.0 * m * m;
      return {prefactor * 2.0 * p * ap * bs * q / den, prefactor * ap * q2 / den};
    }
    const double as = root_diff(p, ss);
    const double d = q * q - 4.0 * p * p * ap * as;
    return {0.0, prefactor * ap / d};
  }

  /// D(p) = q² − 4p² ap as and its derivative, for p > 1/vs.
  [[nodiscard]] double rayleigh_d_prime(double p) const {
    const double ap = root_diff(p, sp);
    const double as = root_diff(p, ss);
    const double q = ss * ss - 2.0 * p * p;
    return -8.0 * p * q - 8.0 * p * ap * as - 4.0 * p * p * p * (as / ap + ap / as);
  }
};

struct RayleighSingularities {
  double dirac_x;  // Bx (x > 0)
  double pole_z;   // Cz
};

RayleighSingularities rayleigh_singularities(const CdhKernel& kernel, double cr) {
  const double pr = 1.0 / cr;
  const double ap = root_diff(pr, kernel.sp);
  const double as = root_diff(pr, kernel.ss);
  const double q = kernel.ss * kernel.ss - 2.0 * pr * pr;
  const double n = q + 2.0 * ap * as;
  const double dprime = kernel.rayleigh_d_prime(pr);
  return {-pr * n / (kernel.mu * dprime), ap / (kPi * kernel.mu * dprime) * kernel.ss * kernel.ss};
}

struct WeightedNode {
  double tau, wx, wz;
};

}  // namespace

// ---------------------------------------------------------------------------------------------------------
double rayleigh_wave_speed(double p_wave_speed, double s_wave_speed) {
  cosim::require(std::isfinite(s_wave_speed) && s_wave_speed > 0.0 && std::isfinite(p_wave_speed) &&
                     p_wave_speed > s_wave_speed,
                 "rayleigh_wave_speed: need 0 < s_wave_speed < p_wave_speed, got vp = " +
                     std::to_string(p_wave_speed) + ", vs = " + std::to_string(s_wave_speed));
  // With y = (c/vs)² and r = (vs/vp)², the Rayleigh equation rationalises to
  //   (2 − y)⁴ − 16 (1 − r y)(1 − y) = y · P(y),   P(y) = y³ − 8y² + (24 − 16 r) y − 16 (1 − r),
  // and the factor (2 − y)² + 4 sqrt(1 − r y) sqrt(1 − y) is positive on (0, 1), so the Rayleigh root in
  // (0, 1) is the root of P there: P(0) = −16(1 − r) < 0 < P(1) = 1. Bisection to full precision.
  const double r = (s_wave_speed / p_wave_speed) * (s_wave_speed / p_wave_speed);
  const auto cubic = [r](double y) { return ((y - 8.0) * y + (24.0 - 16.0 * r)) * y - 16.0 * (1.0 - r); };
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 200 && hi - lo > 4.0 * std::numeric_limits<double>::epsilon(); ++i) {
    const double mid = 0.5 * (lo + hi);
    (cubic(mid) < 0.0 ? lo : hi) = mid;
  }
  return s_wave_speed * std::sqrt(0.5 * (lo + hi));
}

LambArrivalTimes lamb_arrival_times(const ElasticHalfSpace& half_space, double x) {
  validate(half_space);
  const double distance = std::abs(x);
  return {distance / half_space.p_wave_speed, distance / half_space.s_wave_speed,
          distance / rayleigh_wave_speed(half_space.p_wave_speed, half_space.s_wave_speed)};
}

std::pair<double, double> LambImpulseResponse::regular(double t) const {
  const CdhKernel kernel(half_space, std::abs(x));
  const auto [gx, gz] = kernel(t);
  return {x < 0.0 ? -gx : gx, gz};
}

LambImpulseResponse lamb_impulse_response(const ElasticHalfSpace& half_space, double x) {
  validate(half_space);
  validate_offset(x);
  const CdhKernel kernel(half_space, std::abs(x));
  const double cr = rayleigh_wave_speed(half_space.p_wave_speed, half_space.s_wave_speed);
  const RayleighSingularities singular = rayleigh_singularities(kernel, cr);
  LambImpulseResponse response{};
  response.arrivals = lamb_arrival_times(half_space, x);
  response.rayleigh_dirac_x = x < 0.0 ? -singular.dirac_x : singular.dirac_x;
  response.rayleigh_pole_z = singular.pole_z;
  response.x = x;
  response.half_space = half_space;
  return response;
}

std::complex<double> ricker_spectrum(const cosim::Ricker& ricker, std::complex<double> angular_frequency) {
  const double wp = kPi * ricker.central_frequency;
  const std::complex<double> w = angular_frequency;
  const std::complex<double> i(0.0, 1.0);
  return ricker.amplitude * std::sqrt(kPi) * w * w / (4.0 * wp * wp * wp) * std::exp(-w * w / (4.0 * wp * wp)) *
         std::exp(-i * w * ricker.delay);
}

// ---------------------------------------------------------------------------------------------------------
SurfaceDisplacement lamb_surface_displacement(const ElasticHalfSpace& half_space, const cosim::Ricker& ricker,
                                              double x, const std::vector<double>& times) {
  validate(half_space);
  validate(ricker);
  validate_offset(x);
  validate_times(times);
  SurfaceDisplacement out;
  out.ux.assign(times.size(), 0.0);
  out.uz.assign(times.size(), 0.0);
  if (times.empty()) return out;

  const double offset = std::abs(x);
  const double sign = x < 0.0 ? -1.0 : 1.0;
  const CdhKernel kernel(half_space, offset);
  const double cr = rayleigh_wave_speed(half_space.p_wave_speed, half_space.s_wave_speed);
  const RayleighSingularities singular = rayleigh_singularities(kernel, cr);
  const double tp = offset / half_space.p_wave_speed;
  const double ts = offset / half_space.s_wave_speed;
  const double tr = offset / cr;

  const double wp = kPi * ricker.central_frequency;
  const double half_window = 6.5 / wp;  // |F(t)| < 1e-16 A outside t0 ± half_window
  const double panel = 1.0 / wp;        // panel length in τ (the Ricker varies on the scale 1/(π fc))
  const double t_last = *std::max_element(times.begin(), times.end());
  const double tau_end = t_last - ricker.delay + half_window;

  static const Quadrature gl = gauss_legendre_unit(10);
  std::vector<WeightedNode> nodes;
  const auto add = [&](double tau, double weight) {
    const auto [gx, gz] = kernel(tau);
    nodes.push_back({tau, weight * gx, weight * gz});
  };
  if (tau_end > tp) {
    // [tP, tS]: τ = tP + Δ (1 − cos θ)/2, θ ∈ [0, π].
    const double delta = ts - tp;
    const int n_theta = std::max(4, static_cast<int>(std::ceil(0.5 * kPi * delta / panel)));
    for (int i = 0; i < n_theta; ++i) {
      const double a = kPi * i / n_theta, b = kPi * (i + 1) / n_theta;
      for (std::size_t j = 0; j < gl.node.size(); ++j) {
        const double theta = a + (b - a) * gl.node[j];
        add(tp + 0.5 * delta * (1.0 - std::cos(theta)), gl.weight[j] * (b - a) * 0.5 * delta * std::sin(theta));
      }
    }
    // [tS, 2tR − tS]: symmetric pairs tR ± r, r = d v (2 − v), v ∈ [0, 1].
    const double d = tr - ts;
    const int n_v = std::max(2, static_cast<int>(std::ceil(2.0 * d / panel)));
    for (int i = 0; i < n_v; ++i) {
      const double a = static_cast<double>(i) / n_v, b = static_cast<double>(i + 1) / n_v;
      for (std::size_t j = 0; j < gl.node.size(); ++j) {
        const double v = a + (b - a) * gl.node[j];
        const double r = d * v * (2.0 - v);
        const double weight = gl.weight[j] * (b - a) * 2.0 * d * (1.0 - v);
        add(tr + r, weight);
        add(tr - r, weight);
      }
    }
    // [2tR − tS, τ_end]: ordinary panels.
    const double start = tr + d;
    if (tau_end > start) {
      const int n_tail = static_cast<int>(std::ceil((tau_end - start) / panel));
      const double length = (tau_end - start) / n_tail;
      for (int i = 0; i < n_tail; ++i) {
        const double a = start + i * length;
        for (std::size_t j = 0; j < gl.node.size(); ++j) add(a + length * gl.node[j], gl.weight[j] * length);
      }
    }
    std::sort(nodes.begin(), nodes.end(),
              [](const WeightedNode& l, const WeightedNode& r) { return l.tau < r.tau; });
  }

  for (std::size_t n = 0; n < times.size(); ++n) {
    const double t = times[n];
    const double lo = t - ricker.delay - half_window;
    const double hi = t - ricker.delay + half_window;
    auto it = std::lower_bound(nodes.begin(), nodes.end(), lo,
                               [](const WeightedNode& node, double value) { return node.tau < value; });
    double sx = 0.0, sz = 0.0;
    for (; it != nodes.end() && it->tau <= hi; ++it) {
      const double f = ricker(t - it->tau);
      sx += it->wx * f;
      sz += it->wz * f;
    }
    sx += singular.dirac_x * ricker(t - tr);
    out.ux[n] = sign * sx;
    out.uz[n] = sz;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------
SurfaceDisplacement lamb_surface_displacement_fk(const ElasticHalfSpace& half_space,
                                                 const cosim::Ricker& ricker, double x,
                                                 const std::vector<double>& times) {
  validate(half_space);
  validate(ricker);
  validate_offset(x);
  validate_times(times);
  SurfaceDisplacement out;
  out.ux.assign(times.size(), 0.0);
  out.uz.assign(times.size(), 0.0);
  if (times.empty()) return out;

  using cplx = std::complex<double>;
  const double offset = std::abs(x);
  const double sign = x < 0.0 ? -1.0 : 1.0;
  const double vp = half_space.p_wave_speed, vs = half_space.s_wave_speed;
  const double mu = half_space.density * vs * vs;
  const double wp = kPi * ricker.central_frequency;

  // Time axis: the damped, periodised signal e^{−εt} u(t) with period T. ε t_hi = 3 bounds the
  // amplification of round-off; ε T ≥ 6 + ... damps the wrap-around of the (rapidly decaying) late signal.
  const double t_hi = std::max(*std::max_element(times.begin(), times.end()), 0.2);
  const double period = 2.0 * (t_hi + std::abs(ricker.delay)) + 2.0 + 13.0 / wp;
  const double eps = 3.0 / t_hi;
  const double d_omega = 2.0 * kPi / period;
  const double omega_max = 12.0 * wp;  // |F̂| < 1e-13 max|F̂| beyond
  const int n_omega = static_cast<int>(std::ceil(omega_max / d_omega));

  // Large-k asymptotes: ûz ~ cz F̂/(μ k), −i ûx ~ cx F̂/(μ k).
  const double cz = -vp * vp / (2.0 * (vp * vp - vs * vs));
  const double cx = -vs * vs / (2.0 * (vp * vp - vs * vs));
  // Wavenumber step: the nearest singularity (branch point ω/vp) is ε/vp off the real axis; the trapezoidal
  // error is then ~ exp(−2π (ε/vp)/h) = exp(−8π).
  const double h = eps / vp / 4.0;
  // The residual integrand (after subtracting the asymptotes) is O(k⁻³) for k ≫ |ω|/vs. It is rolled off with
  // the smooth taper w(k) = erfc((k − Kc)/σ)/2 rather than cut abruptly: an abrupt cut at k_max ∝ ω would
  // leave an end-point term e^{i k_max x} that is coherent in ω, i.e. a spurious arrival. With the taper the
  // neglected part is of order |r(Kc)| exp(−σ²x²/4)/x plus super-algebraically small terms in (Kc x)⁻¹.
  const double beta = 10.0;  // Kc = β k0
  const double taper_width_x = 12.0;  // σ x ≥ 12: exp(−36)

  std::vector<cplx> uz_w(n_omega + 1), ux_w(n_omega + 1);
  for (int n = 0; n <= n_omega; ++n) {
    const double wr = n * d_omega;
    const cplx w(wr, -eps);
    const cplx w2 = w * w;
    const cplx kp2 = w2 / (vp * vp), ks2 = w2 / (vs * vs);
    const double k0 = (wr + 10.0 * eps) / vs;
    const double k_c = std::max(beta * k0, 3.0 * k0 + 6.0 * std::max(taper_width_x / offset, k0));
    const double sigma = std::max(taper_width_x / offset, k0);
    const double k_taper = k_c - 6.0 * sigma;  // w(k) = 1 to double precision below
    const double k_max = k_c + 6.5 * sigma;    // w(k) < 1e-19 above
    const long n_k = static_cast<long>(std::ceil(k_max / h));
    const double dk = k_max / static_cast<double>(n_k);
    cplx sz = 0.0, sx = 0.0;
    // cos(kx), sin(kx) by rotation, re-synchronised periodically.
    const cplx rotation(std::cos(dk * offset), std::sin(dk * offset));
    cplx phase(1.0, 0.0);
    for (long j = 0; j <= n_k; ++j) {
      const double k = static_cast<double>(j) * dk;
      if (j % 512 == 0) phase = cplx(std::cos(k * offset), std::sin(k * offset));
      const double k2 = k * k;
      const cplx gp = std::sqrt(k2 - kp2);
      const cplx gs = std::sqrt(k2 - ks2);
      const cplx s = 2.0 * k2 - ks2;
      const cplx r = s * s - 4.0 * k2 * gp * gs;
      const cplx wz = gp * ks2 / r - cz / std::sqrt(k2 + k0 * k0);
      const cplx wx = k * (s - 2.0 * gp * gs) / r - cx * k / (k2 + k0 * k0);
      double weight = (j == 0) ? 0.5 * dk : dk;
      if (k > k_taper) weight *= 0.5 * std::erfc((k - k_c) / sigma);
      sz += weight * wz * phase.real();
      sx += weight * wx * phase.imag();
      phase *= rotation;
    }
    sz += cz * std::cyl_bessel_k(0.0, k0 * offset);
    sx += cx * 0.5 * kPi * std::exp(-k0 * offset);
    const cplx f = ricker_spectrum(ricker, w) / (mu * kPi);
    uz_w[n] = f * sz;
    ux_w[n] = f * sx;
  }

  // u(t) = e^{εt} (Δω/2π) [ û_0 + 2 Re Σ_{n≥1} û_n e^{iωn t} ]  (û(−ωr − iε) = conj û(ωr − iε)).
  for (std::size_t m = 0; m < times.size(); ++m) {
    const double t = times[m];
    const cplx rotation(std::cos(d_omega * t), std::sin(d_omega * t));
    cplx phase(1.0, 0.0);
    double sum_z = 0.5 * uz_w[0].real(), sum_x = 0.5 * ux_w[0].real();
    for (int n = 1; n <= n_omega; ++n) {
      phase *= rotation;
      if (n % 256 == 0) phase = cplx(std::cos(n * d_omega * t), std::sin(n * d_omega * t));
      sum_z += (uz_w[n] * phase).real();
      sum_x += (ux_w[n] * phase).real();
    }
    const double scale = std::exp(eps * t) * d_omega / kPi;
    out.uz[m] = scale * sum_z;
    out.ux[m] = sign * scale * sum_x;
  }
  return out;
}

}  // namespace cosim::analytic
