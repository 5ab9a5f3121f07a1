#pragma once
// Point location in a quadrilateral mesh: which element holds (x, z), and where in its reference square.
//
// A uniform grid of buckets over the mesh's bounding box (about one element per bucket) lists, per bucket and
// in increasing element index, the elements whose bounding box meets it; a query tests those candidates in that
// order by Newton inversion of the element map, so the answer is the lowest-index element holding the point (as
// a scan of every element would give), at a cost independent of the mesh size. Geometry only: no I/O.

#include <array>
#include <optional>
#include <vector>

#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

/// Bounding box {xmin, xmax, zmin, zmax} of `element`, m: of its vertices for a bilinear element, of the
/// Bézier control net of its biquadratic map (which contains the element) for a curved one.
[[nodiscard]] std::array<double, 4> element_bounding_box(const QuadMesh& mesh, int element);

/// Newton inversion of the map of `element` at (x, z): the reference (ξ, η), and true when they lie in the
/// reference square within 1e-10. `size` (m) scales the convergence test (the element's diameter).
bool invert_element_map(const QuadMesh& mesh, int element, double size, double x, double z, double& xi,
                        double& eta);

class ElementLocator {
 public:
  struct Location {
    int element = -1;
    double xi = 0.0;  ///< clamped to [−1, 1]
    double eta = 0.0;
  };

  /// Indexes `mesh` (which is not kept: pass the same mesh to locate()).
  explicit ElementLocator(const QuadMesh& mesh);

  /// The lowest-index element holding (x, z) within 1e-10 of its reference square (points on shared edges
  /// resolve to the lowest index), or nullopt outside the mesh (or in a hole, or non-finite).
  [[nodiscard]] std::optional<Location> locate(const QuadMesh& mesh, double x, double z) const;

  /// {xmin, xmax, zmin, zmax} of the whole mesh, m.
  [[nodiscard]] const std::array<double, 4>& bounding_box() const { return box_; }
  /// Bounding box of one element (element_bounding_box), m.
  [[nodiscard]] const std::array<double, 4>& element_box(int element) const {
    return element_boxes_[static_cast<std::size_t>(element)];
  }
  [[nodiscard]] std::size_t memory_bytes() const;

 private:
  std::array<double, 4> box_{};
  std::vector<std::array<double, 4>> element_boxes_;
  int nx_ = 1, nz_ = 1;           ///< buckets along x and z
  double cell_x_ = 1.0, cell_z_ = 1.0;  ///< bucket size, m
  std::vector<int> bucket_start_;  ///< CSR: elements of bucket b are bucket_elements_[start[b] .. start[b+1])
  std::vector<int> bucket_elements_;
};

}  // namespace cosim::sem
