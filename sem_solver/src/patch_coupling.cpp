#include "cosim/sem/patch_coupling.hpp"

#include <cmath>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"

namespace cosim::sem {

double patch_weight(const PartitionOfUnity& overlap, double x, double z, double tolerance) {
  const double depth = overlap.depth_in_patch(x, z);
  const double w = overlap.overlap_width;
  if (depth > w + tolerance) return 1.0;  // the DEM-only region: the patch alone
  if (depth <= tolerance) return overlap.outer_discrete_weight();     // Γ2
  if (depth >= w - tolerance) return overlap.inner_discrete_weight();  // Γ1
  return overlap.discrete_weight(x, z);
}

PatchInterface select_patch_interface(const SpectralMesh& mesh, const PartitionOfUnity& overlap, double tolerance,
                                      const std::string& source_file) {
  require(overlap.multipliers == MultiplierPlacement::edges,
          source_file + ": [coupling.overlap] multipliers = \"band\" is not available with a SEM as the point owner, "
                        "which ties its GLL points on Γ1 and Γ2 only; use multipliers = \"edges\" (docs/COUPLING.md)");
  PatchInterface interface;
  const double w = overlap.overlap_width;
  // Γ1's sides: the lines at depth w from the rectangle's interface sides (x = xmin + w, x = xmax − w, z = zmin + w,
  // z = zmax − w for those that are interfaces).
  require(overlap.is_rectangle(), source_file + ": a SEM point owner needs a rectangular patch, not " + overlap.describe());
  const auto box = overlap.bounding_box();
  struct Side {
    std::string name;
    bool vertical;
    double position;
    std::size_t n_points = 0;
  };
  std::vector<Side> sides;
  const Side candidates[4] = {{"bottom (z = zmin + w)", false, box[2] + w},
                              {"right (x = xmax - w)", true, box[1] - w},
                              {"top (z = zmax - w)", false, box[3] - w},
                              {"left (x = xmin + w)", true, box[0] + w}};
  for (std::size_t k = 0; k < 4; ++k) {
    if (!overlap.free_surface[k]) sides.push_back(candidates[k]);
  }
  for (int g = 0; g < mesh.n_points(); ++g) {
    const double x = mesh.x()[static_cast<std::size_t>(g)];
    const double z = mesh.z()[static_cast<std::size_t>(g)];
    const double depth = overlap.depth_in_patch(x, z);
    const bool on_gamma2 = std::abs(depth) <= tolerance;
    const bool on_gamma1 = std::abs(depth - w) <= tolerance;
    if (!on_gamma2 && !on_gamma1) continue;
    interface.points.push_back(g);
    if (on_gamma2) ++interface.n_on_gamma2;
    if (on_gamma1) {
      ++interface.n_on_gamma1;
      for (Side& side : sides) {
        if (std::abs((side.vertical ? x : z) - side.position) <= tolerance) ++side.n_points;
      }
    }
  }
  for (const Side& side : sides) {
    require(side.n_points > 0,
            source_file + ": the " + side.name + " side of Γ1, at " + format_number(side.position) +
                " m, passes through no GLL point of the point-owner SEM's mesh; choose its element_size and degree so "
                "that the overlap width w = " + format_number(w) +
                " m falls on a GLL point (an element edge, or the midpoint of an element of even degree)");
  }
  require(interface.n_on_gamma2 > 0, source_file + ": no GLL point of the point-owner SEM lies on Γ2 (the patch's "
                                                   "edges): its mesh must be the patch of [coupling.overlap]");
  return interface;
}

}  // namespace cosim::sem
