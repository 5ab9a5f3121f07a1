#pragma once
// The Ricker source time function of the reference problem (seed eq. 16, DESIGN §4):
//   F(t) = -A [ (pi fc (t - t0))^2 - 1/2 ] exp(-(pi fc (t - t0))^2)
// A is the amplitude (N/m for a line force in 2-D plane strain), fc the central frequency (Hz) and t0 the
// delay (s). F(t0) = A/2 > 0. The line force applied on the free surface is f = -F(t) e_z, i.e. downward for
// F > 0 (z points up).

#include <cmath>

namespace cosim {

struct Ricker {
  double amplitude = 2.0e5;           ///< A, N/m (line force per unit thickness)
  double central_frequency = 14.5;    ///< fc, Hz
  double delay = 0.1;                 ///< t0, s

  /// F(t), in the units of `amplitude`.
  [[nodiscard]] double operator()(double time) const {
    const double arg = M_PI * central_frequency * (time - delay);
    const double arg2 = arg * arg;
    return -amplitude * (arg2 - 0.5) * std::exp(-arg2);
  }

  /// dF/dt, in the units of `amplitude` per second: −A π fc x (3 − 2x²) exp(−x²), x = π fc (t − t0).
  [[nodiscard]] double derivative(double time) const {
    const double wp = M_PI * central_frequency;
    const double arg = wp * (time - delay);
    const double arg2 = arg * arg;
    return -amplitude * wp * arg * (3.0 - 2.0 * arg2) * std::exp(-arg2);
  }

  /// Fourier transform convention: F̂(ω) = ∫ F(t) e^{-iωt} dt. For this Ricker,
///   F̂(ω) = A √π ω² / (4 (π fc)³) · exp(-ω²/(4 (π fc)²)) · exp(-iω t0).
  /// Returned here: the real, non-negative magnitude without the delay phase exp(-iω t0).
  [[nodiscard]] double spectrum_magnitude(double angular_frequency) const {
    const double wp = M_PI * central_frequency;
    const double w = angular_frequency;
    return amplitude * std::sqrt(M_PI) * w * w / (4.0 * wp * wp * wp) * std::exp(-w * w / (4.0 * wp * wp));
  }
};

}  // namespace cosim
