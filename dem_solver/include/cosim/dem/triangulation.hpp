#pragma once
// Delaunay triangulation of particle centres (CGAL, exact predicates), behind a small interface so that no
// other file includes CGAL: neighbour links and point location with barycentric weights.

#include <array>
#include <memory>
#include <optional>
#include <vector>

#include "cosim/dem/geometry.hpp"

namespace cosim::dem {

/// Edges {i, j} (i < j, sorted) of the Delaunay triangulation of `points`. Throws cosim::Error naming the two
/// indices when two points coincide.
std::vector<std::array<int, 2>> delaunay_edges(const std::vector<Vec2>& points);

/// Linear interpolation over the triangle of particles containing a point: value = Σ weight[k]·f(particle[k]).
/// Weights are barycentric coordinates (≥ 0 up to round-off, sum 1). The same weights spread a point force:
/// particle[k] receives weight[k]·f (the transpose of interpolation, so force and receiver are consistent).
struct TriangleWeights {
  std::array<int, 3> particle{};
  std::array<double, 3> weight{};
};

/// Gradients (1/m) of the three linear (barycentric) shape functions N_k of the triangle with these corners,
/// constant over the triangle: ∇N_k = (z_{k+1} − z_{k+2}, x_{k+2} − x_{k+1}) / (2·signed area), indices mod 3.
/// Σ_k ∇N_k = 0 and Σ_k x_k ⊗ ∇N_k = I. Throws cosim::Error for a degenerate (zero-area) triangle.
std::array<Vec2, 3> barycentric_gradients(const std::array<Vec2, 3>& corners);

class TriangleLocator {
 public:
  explicit TriangleLocator(const std::vector<Vec2>& points);
  ~TriangleLocator();
  TriangleLocator(const TriangleLocator&) = delete;
  TriangleLocator& operator=(const TriangleLocator&) = delete;
  TriangleLocator(TriangleLocator&&) noexcept;
  TriangleLocator& operator=(TriangleLocator&&) noexcept;

  /// The triangle containing p (on an edge or vertex: a finite triangle touching it); nullopt when p is
  /// outside the convex hull of the particles.
  [[nodiscard]] std::optional<TriangleWeights> locate(Vec2 p) const;

  /// A triangle holding a point, and the angle (rad) it subtends there.
  struct Holder {
    TriangleWeights weights;
    double subtended_angle = 0.0;  ///< 2π inside the triangle, π on an edge, its interior angle at a vertex
  };
  /// Every finite triangle whose closure holds p (exact predicates): one inside a triangle, two on an interior
  /// edge (one on the hull), all those around a particle when p is on it; empty outside the convex hull. A point
  /// within 1e-12 in barycentric weight of an edge or a particle (round-off, locate()'s snapping rule) counts as
  /// on it.
  [[nodiscard]] std::vector<Holder> locate_all(Vec2 p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cosim::dem
