#include "cosim/dem/fracture.hpp"

#include <cmath>
#include <sstream>

#include "cosim/common/error.hpp"

namespace cosim::dem {

BreakingThresholds lattice_linear_softening(double tensile_strength, double fracture_energy, double spacing,
                                            const Material& material) {
  require(tensile_strength > 0.0 && std::isfinite(tensile_strength), "linear softening: the tensile strength must be > 0");
  require(fracture_energy > 0.0 && std::isfinite(fracture_energy), "linear softening: the fracture energy must be > 0");
  require(spacing > 0.0 && material.mu > 0.0, "linear softening: the spacing and the shear modulus must be > 0");
  const double sqrt3 = std::sqrt(3.0);
  // The links along the region's edges have half the interior stiffness (their Voronoi faces are halved), so
  // twice the onset opening: they set the limit, 2√3 μ Gc / σt² (half the interior links' 4√3 μ Gc / σt²).
  const double largest_spacing = 2.0 * sqrt3 * material.mu * fracture_energy / (tensile_strength * tensile_strength);
  if (spacing >= largest_spacing) {
    std::ostringstream message;
    message << "linear softening: the lattice spacing " << spacing << " m is too coarse for tensile_strength = "
            << tensile_strength << " Pa and fracture_energy = " << fracture_energy
            << " J/m^2: its links would reach their peak force beyond the opening at which they must have "
               "dissipated Gc (snap-back; the links along the edges, of half the stiffness, first); use a spacing below "
               "2 sqrt(3) mu Gc / sigma_t^2 = "
            << largest_spacing << " m (a few times finer resolves the cohesive zone), or a larger fracture energy";
    throw Error(message.str());
  }
  BreakingThresholds thresholds;
  thresholds.peak_force = tensile_strength * spacing / sqrt3;
  thresholds.final_opening = sqrt3 * fracture_energy / tensile_strength;
  return thresholds;
}

}  // namespace cosim::dem
