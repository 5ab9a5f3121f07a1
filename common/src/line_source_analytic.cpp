#include "cosim/common/line_source_analytic.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "cosim/common/error.hpp"

namespace cosim::analytic {

namespace {

// 8-point Gauss–Legendre rule on [−1, 1] (nodes ±x_k, weights w_k; the standard tabulated values).
constexpr std::array<double, 4> kGaussNodes{0.1834346424956498, 0.5255324099163290, 0.7966664774136267,
                                            0.9602898564975363};
constexpr std::array<double, 4> kGaussWeights{0.3626837833783620, 0.3137066458778873, 0.2223810344533745,
                                              0.1012285362903763};

// ∫_lo^hi f by the 8-point rule.
template <class Integrand>
double gauss_legendre_8(const Integrand& f, double lo, double hi) {
  const double centre = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo);
  double sum = 0.0;
  for (std::size_t k = 0; k < kGaussNodes.size(); ++k) {
    sum += kGaussWeights[k] * (f(centre - half * kGaussNodes[k]) + f(centre + half * kGaussNodes[k]));
  }
  return half * sum;
}

// Extent of the Ricker's support in units of its time scale 1/(π fc): |Ṁ0| < 1e-18 of its peak beyond.
constexpr double kRickerSupportScales = 7.0;

void check_medium(const ElasticFullSpace& medium, double r) {
  require(medium.density > 0.0 && medium.p_wave_speed > 0.0, "explosive line source: need density > 0 and vp > 0");
  require(r > 0.0, "explosive line source: the distance r must be > 0 (the field is singular at the source)");
}

}  // namespace

MomentHistory ricker_moment_history(const Ricker& ricker) {
  MomentHistory history;
  history.moment = [ricker](double t) { return ricker(t); };
  history.rate = [ricker](double t) { return ricker.derivative(t); };
  history.time_scale = 1.0 / (M_PI * ricker.central_frequency);
  history.begin = ricker.delay - kRickerSupportScales * history.time_scale;
  history.end = ricker.delay + kRickerSupportScales * history.time_scale;
  return history;
}

double explosive_line_source_radial_displacement(const ElasticFullSpace& medium, const MomentHistory& history,
                                                 double r, double t, int panels_per_time_scale) {
  check_medium(medium, r);
  require(panels_per_time_scale > 0 && history.time_scale > 0.0 && history.end > history.begin,
          "explosive line source: need a moment history with end > begin and a positive time scale");
  const double vp = medium.p_wave_speed;
  const double travel = r / vp;  // a = r/vp: τ = t − a cosh η
  // Ṁ0(τ) ≠ 0 only for τ in [begin, end], and τ ≤ t − a (η ≥ 0).
  const double tau_top = std::min(history.end, t - travel);
  if (!(tau_top > history.begin)) return 0.0;
  // Panels uniform in τ (each spans ≤ time_scale / panels_per_time_scale), mapped to η = acosh((t − τ)/a);
  // the integrand is smooth in η on each (analytic in η near η = 0, where τ ≈ t − a − a η²/2).
  const double span = tau_top - history.begin;
  const auto n_panels = static_cast<int>(std::ceil(span / history.time_scale * panels_per_time_scale));
  auto eta_of = [&](double tau) { return std::acosh(std::max(1.0, (t - tau) / travel)); };
  auto integrand = [&](double eta) { return history.rate(t - travel * std::cosh(eta)) * std::cosh(eta); };
  double sum = 0.0;
  double eta_low = eta_of(tau_top);
  for (int k = 1; k <= n_panels; ++k) {
    const double tau = tau_top - span * static_cast<double>(k) / n_panels;
    const double eta_high = eta_of(tau);
    sum += gauss_legendre_8(integrand, eta_low, eta_high);
    eta_low = eta_high;
  }
  return sum / (2.0 * M_PI * medium.density * vp * vp * vp);
}

std::vector<double> explosive_line_source_radial_displacement(const ElasticFullSpace& medium, const Ricker& ricker,
                                                              double r, const std::vector<double>& times) {
  const MomentHistory history = ricker_moment_history(ricker);
  std::vector<double> values(times.size());
  for (std::size_t i = 0; i < times.size(); ++i) {
    values[i] = explosive_line_source_radial_displacement(medium, history, r, times[i]);
  }
  return values;
}

double explosive_line_source_potential(const ElasticFullSpace& medium, const MomentHistory& history, double r,
                                       double t) {
  check_medium(medium, r);
  const double vp = medium.p_wave_speed;
  const double travel = r / vp;
  // φ = −1/(2πρvp²) ∫_a^{t − begin} M0(t − s) / sqrt(s² − a²) ds (M0 = 0 before `begin`), s = a + w²:
  // ds / sqrt(s² − a²) = 2 dw / sqrt(2a + w²).
  const double s_top = t - history.begin;
  if (!(s_top > travel)) return 0.0;
  const double w_top = std::sqrt(s_top - travel);
  // Panels uniform in τ = t − a − w² (each ≤ time_scale / 16), mapped to w.
  constexpr int kPanelsPerTimeScale = 16;
  const auto n_panels = static_cast<int>(std::ceil((s_top - travel) / history.time_scale * kPanelsPerTimeScale));
  auto integrand = [&](double w) { return history.moment(t - travel - w * w) * 2.0 / std::sqrt(2.0 * travel + w * w); };
  double sum = 0.0;
  double w_low = 0.0;
  for (int k = 1; k <= n_panels; ++k) {
    const double w_high = w_top * std::sqrt(static_cast<double>(k) / n_panels);
    sum += gauss_legendre_8(integrand, w_low, w_high);
    w_low = w_high;
  }
  return -sum / (2.0 * M_PI * medium.density * vp * vp);
}

}  // namespace cosim::analytic
