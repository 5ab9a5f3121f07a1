#include "cosim/common/material.hpp"

#include <sstream>

namespace cosim {

double rayleigh_wave_speed(double p_wave_speed, double s_wave_speed) {
  require(p_wave_speed > s_wave_speed && s_wave_speed > 0.0,
          "rayleigh_wave_speed: need vp > vs > 0");
  // R(c) = (2 − c²/vs²)² − 4 sqrt(1 − c²/vp²) sqrt(1 − c²/vs²): R(0+) < 0 ... sign change in (0, vs).
  auto rayleigh_function = [&](double c) {
    const double s2 = c * c / (s_wave_speed * s_wave_speed);
    const double p2 = c * c / (p_wave_speed * p_wave_speed);
    return (2.0 - s2) * (2.0 - s2) - 4.0 * std::sqrt(1.0 - p2) * std::sqrt(1.0 - s2);
  };
  // R(c)/c² → positive constant as c → 0 only after dividing; R itself is 0 at c = 0, so start the bracket at
  // a small fraction of vs where R < 0 and end at vs where R = 1 > 0.
  double low = 0.5 * s_wave_speed;
  double high = s_wave_speed;
  require(rayleigh_function(low) < 0.0, "rayleigh_wave_speed: no bracket (unexpected material)");
  for (int iteration = 0; iteration < 200 && high - low > 1e-15 * s_wave_speed; ++iteration) {
    const double middle = 0.5 * (low + high);
    (rayleigh_function(middle) < 0.0 ? low : high) = middle;
  }
  return 0.5 * (low + high);
}

Material Material::from_young_poisson(double density, double young_modulus, double poisson_ratio) {
  auto fail = [](const std::string& what, double value, const std::string& expected) {
    std::ostringstream message;
    message << "material: " << what << " = " << value << " is out of range; expected " << expected;
    throw Error(message.str());
  };
  if (!(density > 0.0) || !std::isfinite(density)) fail("density", density, "a finite value > 0 kg/m^3");
  if (!(young_modulus > 0.0) || !std::isfinite(young_modulus))
    fail("young_modulus", young_modulus, "a finite value > 0 Pa");
  if (!(poisson_ratio > -1.0 && poisson_ratio < 0.5))
    fail("poisson_ratio", poisson_ratio, "a value in (-1, 0.5) (0.5 is incompressible: not supported)");
  Material m;
  m.density = density;
  m.young_modulus = young_modulus;
  m.poisson_ratio = poisson_ratio;
  m.lambda = young_modulus * poisson_ratio / ((1.0 + poisson_ratio) * (1.0 - 2.0 * poisson_ratio));
  m.mu = young_modulus / (2.0 * (1.0 + poisson_ratio));
  m.p_wave_speed = std::sqrt((m.lambda + 2.0 * m.mu) / density);
  m.s_wave_speed = std::sqrt(m.mu / density);
  m.rayleigh_wave_speed = cosim::rayleigh_wave_speed(m.p_wave_speed, m.s_wave_speed);
  return m;
}

Material Material::from_wave_speeds(double density, double p_wave_speed, double s_wave_speed) {
  auto fail = [](const std::string& what) { throw Error("material: " + what); };
  std::ostringstream values;
  values.precision(17);
  values << "density = " << density << " kg/m^3, p_wave_speed = " << p_wave_speed << " m/s, s_wave_speed = "
         << s_wave_speed << " m/s";
  if (!(std::isfinite(density) && std::isfinite(p_wave_speed) && std::isfinite(s_wave_speed))) {
    fail(values.str() + ": expected finite values");
  }
  if (!(density > 0.0)) fail(values.str() + ": expected density > 0");
  if (!(s_wave_speed > 0.0)) fail(values.str() + ": expected s_wave_speed > 0 (a fluid is not supported)");
  // ν = (vp² − 2 vs²) / (2 (vp² − vs²)) > −1  ⇔  vp > 2 vs / √3; ν < 1/2 then holds (vp > vs, vs > 0).
  if (!(p_wave_speed > 2.0 * s_wave_speed / std::sqrt(3.0))) {
    fail(values.str() + ": expected p_wave_speed > 2 s_wave_speed / sqrt(3) (Poisson's ratio in (-1, 0.5))");
  }
  const double mu = density * s_wave_speed * s_wave_speed;
  const double lambda = density * (p_wave_speed * p_wave_speed - 2.0 * s_wave_speed * s_wave_speed);
  const double poisson_ratio = lambda / (2.0 * (lambda + mu));
  return from_young_poisson(density, 2.0 * mu * (1.0 + poisson_ratio), poisson_ratio);
}

}  // namespace cosim
