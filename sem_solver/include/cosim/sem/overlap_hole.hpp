#pragma once
// The SEM around a DEM patch (the point receiver, DESIGN §2-3): the patch checked against the mesh, and the hole
// cut by the patch's geometry from any quadrilateral mesh (the structured mesher's or a Gmsh mesh, straight or
// curved elements).
//
// The hole is every element lying wholly in the DEM-only region Q = {d > w} of the partition of unity
// (partition_of_unity.hpp). Q is convex, so an element lies in Q when its boundary does; along each edge the
// signed distance to a side's line is a quadratic in the edge's parameter (linear for a straight edge), whose
// minimum is exact. Elements that straddle Γ1 stay: their part of Q keeps α1 at its Γ1 value, and the point
// owner learns which of its deep points the SEM still covers (SemModel::covers, docs/PROTOCOL.md CoverageQuery).
// Geometry only: no I/O.

#include <string>
#include <vector>

#include "cosim/common/partition_of_unity.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

/// removed[e] is true when element e lies wholly in Q, within `relative_tolerance` × the element's size.
[[nodiscard]] std::vector<bool> hole_elements(const QuadMesh& mesh, const PartitionOfUnity& overlap,
                                              double relative_tolerance = 1e-9);

/// `mesh` without the elements flagged in `removed` (mesh.n_elements() entries): the kept elements in their
/// order, the vertices in order of first use, the boundary edges of the kept elements in element order and
/// local-edge order, those exposed by a removed neighbour tagged interior_hole. Throws cosim::Error if every
/// element is removed.
[[nodiscard]] QuadMesh remove_elements(const QuadMesh& mesh, const std::vector<bool>& removed);

/// Checks the patch of `overlap` against the whole `mesh` (before the hole is cut), sampling each side of the
/// patch at about four points per element: every sample lies in the mesh; each side listed as on the free
/// surface lies on a traction-free boundary edge (not one whose tag is in `absorbing`); no other side touches
/// the mesh's boundary (a buried side inside the medium; an interface side on the free surface would put a
/// band along a boundary the DEM cannot see). Throws cosim::Error starting with `origin` (e.g. "file.toml:
/// [coupling.overlap]") that names the side, the point and the fix.
void check_patch_against_mesh(const QuadMesh& mesh, const std::vector<BoundaryTag>& absorbing,
                              const PartitionOfUnity& overlap, const std::string& origin);

}  // namespace cosim::sem
