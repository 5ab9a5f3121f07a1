#pragma once
// Isotropic linear elastic material, 2-D plane strain (DESIGN §3).
// Built from density ρ (kg/m³), Young's modulus E (Pa) and Poisson's ratio ν:
//   λ = Eν/((1+ν)(1−2ν)),  μ = E/(2(1+ν)),  vp = sqrt((λ+2μ)/ρ),  vs = sqrt(μ/ρ),
// and the Rayleigh speed cR, the root in (0, vs) of the Rayleigh equation
//   (2 − c²/vs²)² = 4 sqrt(1 − c²/vp²) sqrt(1 − c²/vs²).

#include <cmath>
#include <string>

#include "cosim/common/error.hpp"

namespace cosim {

struct Material {
  double density = 0.0;          ///< ρ, kg/m³
  double young_modulus = 0.0;    ///< E, Pa
  double poisson_ratio = 0.0;    ///< ν, dimensionless, in (−1, 0.5)
  double lambda = 0.0;           ///< first Lamé parameter, Pa
  double mu = 0.0;               ///< shear modulus, Pa
  double p_wave_speed = 0.0;     ///< vp, m/s
  double s_wave_speed = 0.0;     ///< vs, m/s
  double rayleigh_wave_speed = 0.0;  ///< cR, m/s

  /// Validates the physical range (ρ > 0, E > 0, −1 < ν < 0.5) and derives the rest. Throws cosim::Error
  /// naming the bad value.
  static Material from_young_poisson(double density, double young_modulus, double poisson_ratio);
  /// From density ρ (kg/m³) and the wave speeds vp, vs (m/s): μ = ρ vs², λ = ρ (vp² − 2 vs²), then ν and E and
  /// from_young_poisson (the one derivation of every material given by its speeds, so that a [[material.regions]]
  /// entry and a grid node of the same ρ, vp, vs give the same bits). Throws cosim::Error unless ρ > 0, vs > 0 and
  /// vp > 2 vs/√3 (ν > −1; vp < vs would be ν > 1/2), all finite.
  static Material from_wave_speeds(double density, double p_wave_speed, double s_wave_speed);
};

/// Root in (0, vs) of the Rayleigh equation for the given body-wave speeds (m/s), by bisection to round-off.
double rayleigh_wave_speed(double p_wave_speed, double s_wave_speed);

}  // namespace cosim
