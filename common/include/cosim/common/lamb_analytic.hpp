#pragma once
// Lamb's problem in 2-D plane strain: exact surface displacement of a homogeneous elastic half-space under a
// vertical line force on its free surface, convolved with the project's Ricker source time function.
//
// Conventions (fixed for the whole project): SI units; x horizontal, z vertical pointing UP; free surface
// z = 0, medium z < 0. The line force (force per unit thickness, N/m) acts at the surface point x = 0:
//     f(x, t) = -F(t) δ(x) e_z,           i.e. DOWNWARD for F > 0,
// so the boundary conditions at z = 0 are σ_zz(x, 0, t) = -F(t) δ(x) and σ_xz(x, 0, t) = 0.
// The returned displacement (ux, uz) is in metres, uz > 0 meaning upward motion; ux is odd in x, uz even.
//
// Two independent evaluations are provided (see common/src/lamb_analytic.cpp for the derivations):
//   * lamb_surface_displacement     — Cagniard–de Hoop closed form of the impulse response, convolved with F
//                                     by quadrature (the Rayleigh-pole singularities are treated exactly);
//   * lamb_surface_displacement_fk  — frequency–wavenumber integration at complex frequency ω − iε.
//
// Properties of the 2-D surface impulse response (F = δ(t)), for x > 0 (derived in the .cpp):
//   * zero before the P arrival tP = x/vp;
//   * ux: a regular part on tP < t < tS = x/vs only, plus a Dirac pulse  B_x δ(t − tR)  at tR = x/cR;
//   * uz: a regular part for t > tP, plus a Cauchy principal-value pole  C_z PV 1/(t − tR).
//   Hence, after convolution with F, the Rayleigh pulse of ux has the shape of F itself (B_x < 0: the surface
//   moves towards the source while the downward load peaks), while that of uz is π C_z times the Hilbert
//   transform of F (a 90° phase-shifted pulse that crosses zero at t0 + tR); |π C_z / B_x| is the Rayleigh
//   ellipticity (≈ 1.468 for ν = 1/4).

#include <complex>
#include <utility>
#include <vector>

#include "cosim/common/ricker.hpp"

namespace cosim::analytic {

struct ElasticHalfSpace {
  double density;       ///< ρ, kg/m^3
  double p_wave_speed;  ///< vp, m/s
  double s_wave_speed;  ///< vs, m/s
};

/// Rayleigh wave speed cR (m/s): the root in (0, vs) of the Rayleigh equation
///   (2 − c²/vs²)² = 4 sqrt(1 − c²/vp²) sqrt(1 − c²/vs²).
/// Requires 0 < vs < vp. For ν = 1/4 (vp = √3 vs) the exact value is vs·sqrt(2 − 2/√3) ≈ 0.9194 vs.
double rayleigh_wave_speed(double p_wave_speed, double s_wave_speed);

struct SurfaceDisplacement {
  std::vector<double> ux, uz;  ///< metres, z up; one value per requested time
};

/// Cagniard–de Hoop: displacement at the surface point x (m, x != 0, z = 0) at the given times (s), for the
/// line force f = -F(t) e_z at the origin with F = ricker.
SurfaceDisplacement lamb_surface_displacement(const ElasticHalfSpace& half_space, const cosim::Ricker& ricker,
                                              double x, const std::vector<double>& times);

/// Independent frequency–wavenumber evaluation of the same quantity (slower; for verification).
SurfaceDisplacement lamb_surface_displacement_fk(const ElasticHalfSpace& half_space,
                                                 const cosim::Ricker& ricker, double x,
                                                 const std::vector<double>& times);

/// Arrival times (s) at horizontal offset |x|: P (|x|/vp), S (|x|/vs) and Rayleigh (|x|/cR).
struct LambArrivalTimes {
  double p_wave;
  double s_wave;
  double rayleigh;
};
LambArrivalTimes lamb_arrival_times(const ElasticHalfSpace& half_space, double x);

/// The impulse response (F(t) = δ(t); units m²/(N·s), i.e. m per N/m per s) at the surface point x != 0 (Cagniard–de Hoop):
///   G_x(t) = g_x(t) + rayleigh_dirac_x · δ(t − tR),
///   G_z(t) = g_z(t),  with  g_z(t) ≈ rayleigh_pole_z / (t − tR)  near tR (taken as a Cauchy principal value).
/// `regular(t)` returns the ordinary-function values {g_x(t), g_z(t)} (g_z diverges at t = tR).
struct LambImpulseResponse {
  LambArrivalTimes arrivals;
  double rayleigh_dirac_x;  ///< B_x, m²/N; odd in x
  double rayleigh_pole_z;   ///< C_z, m²/N; even in x
  [[nodiscard]] std::pair<double, double> regular(double t) const;

  double x;  ///< receiver offset (m)
  ElasticHalfSpace half_space;
};
LambImpulseResponse lamb_impulse_response(const ElasticHalfSpace& half_space, double x);

/// Fourier transform of the Ricker in the project's convention F̂(ω) = ∫ F(t) e^{-iωt} dt, continued
/// analytically to complex ω (it is an entire function):
///   F̂(ω) = A √π ω² / (4 (π fc)³) · exp(−ω²/(4 (π fc)²)) · exp(−iω t0).
/// For real ω, |F̂(ω)| equals cosim::Ricker::spectrum_magnitude(ω).
std::complex<double> ricker_spectrum(const cosim::Ricker& ricker, std::complex<double> angular_frequency);

}  // namespace cosim::analytic
