#pragma once
// An explosive line source in a homogeneous elastic full space, plane strain: the exact displacement, for
// verifying the solvers' moment-tensor sources (problem_config.hpp, mechanism = "explosive").
//
// The source is the isotropic moment tensor M(t) = M0(t) I (N·m/m) at the origin, i.e. the body force
// f = −∇·(M0 δ(x) I) = −M0(t) ∇δ(x) (outwards for M0 > 0). Its field is a pure P wave: with u = ∇φ the
// equation of motion ρ ü = (λ + 2μ) ∇(∇·u) − μ ∇×∇×u + f becomes ∇[ρ φ̈ − (λ + 2μ) ∇²φ + M0 δ] = 0, so
//     φ̈ − vp² ∇²φ = −M0(t) δ(x) / ρ,
// and, with the 2-D Green's function of the wave equation G(r, t) = H(vp t − r) / (2π vp sqrt(vp² t² − r²)),
//     φ(r, t) = −1/(2π ρ vp²) ∫_{r/vp}^∞ M0(t − s) / sqrt(s² − r²/vp²) ds.
// The substitution s = (r/vp) cosh η removes the inverse-square-root singularity at s = r/vp:
//     φ(r, t) = −1/(2π ρ vp²) ∫_0^∞ M0(t − (r/vp) cosh η) dη,
//     u_r = ∂φ/∂r = 1/(2π ρ vp³) ∫_0^∞ Ṁ0(t − (r/vp) cosh η) cosh η dη,          u_θ = 0 (no S wave).
// Checks (tests/common/test_line_source_analytic.cpp): u_r against the centred r-derivative of φ evaluated
// independently (s = r/vp + w², another quadrature), and, for a step-like M0, the static limit
// u_r → M0(∞) / (2π (λ + 2μ) r) (positive: outwards).
//
// Units: SI (m, s, kg/m³, N·m/m); displacements in m.

#include <functional>
#include <vector>

#include "cosim/common/ricker.hpp"

namespace cosim::analytic {

struct ElasticFullSpace {
  double density = 0.0;       ///< ρ, kg/m³
  double p_wave_speed = 0.0;  ///< vp, m/s
};

/// A moment history for the quadratures: M0(τ) (N·m/m) and Ṁ0(τ) (N·m/m/s). Ṁ0 must vanish (to round-off)
/// outside [begin, end] (s) and M0 be constant before `begin`; `time_scale` (s) is the shortest time over
/// which they vary, and sets the quadrature panels.
struct MomentHistory {
  std::function<double(double)> moment;
  std::function<double(double)> rate;
  double begin = 0.0;
  double end = 0.0;
  double time_scale = 0.0;
};

/// The Ricker of the configuration as a moment history: M0 = ricker (amplitude = `moment`, N·m/m), support
/// t0 ± 7/(π fc) (outside it |Ṁ0| < 1e-18 of its peak), time scale 1/(π fc).
MomentHistory ricker_moment_history(const Ricker& ricker);

/// u_r (m) at distance r > 0 (m) from the source and time t (s), by composite 8-point Gauss–Legendre in η
/// with `panels_per_time_scale` panels per time_scale of τ = t − (r/vp) cosh η (the default is converged to
/// ~1e-13 relative, tested against twice as many).
double explosive_line_source_radial_displacement(const ElasticFullSpace& medium, const MomentHistory& history,
                                                 double r, double t, int panels_per_time_scale = 8);

/// u_r at each of `times` for the Ricker moment M0 = ricker.
std::vector<double> explosive_line_source_radial_displacement(const ElasticFullSpace& medium, const Ricker& ricker,
                                                              double r, const std::vector<double>& times);

/// φ (m²) at distance r and time t from the singular form above, with s = r/vp + w² (ds = 2w dw, the kernel
/// becomes 2 / sqrt(2 r/vp + w²): regular) and composite Gauss–Legendre in w, M0 being constant (M0(begin))
/// for τ < begin. For verification of the η form (an independent substitution and quadrature).
double explosive_line_source_potential(const ElasticFullSpace& medium, const MomentHistory& history, double r,
                                       double t);

}  // namespace cosim::analytic
