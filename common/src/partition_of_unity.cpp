#include "cosim/common/partition_of_unity.hpp"

#include <algorithm>
#include <sstream>

#include "cosim/common/error.hpp"

namespace cosim {

double PartitionOfUnity::depth_in_patch(double x, double z) const {
  double depth = std::min({x - xmin, xmax - x, z - zmin});
  if (!top_on_free_surface) depth = std::min(depth, zmax - z);
  if (z > zmax) depth = std::min(depth, zmax - z);  // above the patch is outside it in any case
  return depth;
}

double PartitionOfUnity::continuum_weight(double x, double z) const {
  const double depth = depth_in_patch(x, z);
  if (depth < 0.0) return 1.0;
  if (depth > overlap_width) return 0.0;
  if (profile == WeightProfile::constant) return constant_value;
  return (1.0 - minimum) - (1.0 - 2.0 * minimum) * depth / overlap_width;
}

double PartitionOfUnity::discrete_weight(double x, double z) const {
  if (depth_in_patch(x, z) < 0.0) return 0.0;
  return 1.0 - continuum_weight(x, z);
}

bool PartitionOfUnity::in_discrete_only_region(double x, double z) const {
  return depth_in_patch(x, z) > overlap_width;
}

void PartitionOfUnity::validate() const {
  std::ostringstream problem;
  const double half_width = 0.5 * (xmax - xmin);
  const double height = top_on_free_surface ? (zmax - zmin) : 0.5 * (zmax - zmin);
  if (!(xmax > xmin && zmax > zmin)) problem << "the DEM patch is empty";
  else if (!(overlap_width > 0.0)) problem << "the overlap width " << overlap_width << " m must be > 0";
  else if (overlap_width >= std::min(half_width, height))
    problem << "the overlap width " << overlap_width << " m leaves no DEM-only region in a patch of "
            << xmax - xmin << " m x " << zmax - zmin << " m";
  else if (profile == WeightProfile::constant && !(constant_value > 0.0 && constant_value < 1.0))
    problem << "the constant weight " << constant_value << " must be in (0, 1)";
  else if (profile == WeightProfile::linear_ramp && !(minimum > 0.0 && minimum < 0.5))
    problem << "the ramp's minimum weight " << minimum << " must be in (0, 0.5)";
  const std::string message = problem.str();
  require(message.empty(), "partition of unity: " + message);
}

}  // namespace cosim
