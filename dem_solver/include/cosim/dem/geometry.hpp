#pragma once
// Plane geometry for packings: points, convex regions, and Voronoi cells clipped to a region.
//
// A Voronoi cell of seed p_i restricted to a convex region R is R ∩ ⋂_j {x : |x − p_i| ≤ |x − p_j|}, the
// intersection over the Delaunay neighbours j of i. It is computed by successive half-plane clipping of R
// (Sutherland–Hodgman on a convex polygon), keeping for each edge of the result the label of what produced it:
// the neighbour index j (the edge is the Voronoi edge shared with j, the link's section) or kBoundaryLabel
// (the edge lies on the region's boundary). Units: metres.

#include <array>
#include <string>
#include <vector>

namespace cosim::dem {

struct Vec2 {
  double x = 0.0;
  double z = 0.0;
};

/// A convex polygon, counter-clockwise, with one label per edge (edge k goes from vertex k to vertex k+1).
struct LabelledPolygon {
  std::vector<Vec2> vertices;
  std::vector<int> labels;
};

inline constexpr int kBoundaryLabel = -1;

/// Clips `polygon` to the half-plane {x : n·x ≤ c}; the new edge on the line n·x = c gets `label`.
LabelledPolygon clip_half_plane(const LabelledPolygon& polygon, Vec2 normal, double offset, int label);

/// Area (m²) of a counter-clockwise polygon (positive).
double polygon_area(const std::vector<Vec2>& vertices);
/// Polar second moment of area ∫ |x − centre|² dA (m⁴) of a polygon about `centre`.
double polygon_polar_moment(const std::vector<Vec2>& vertices, Vec2 centre);

/// A convex region of the plane (the packing's domain), given by its counter-clockwise vertices.
class ConvexRegion {
 public:
  /// Throws cosim::Error when the polygon has fewer than 3 vertices, zero area, or is not convex.
  explicit ConvexRegion(std::vector<Vec2> vertices);
  static ConvexRegion rectangle(double xmin, double xmax, double zmin, double zmax);

  [[nodiscard]] const std::vector<Vec2>& vertices() const { return vertices_; }
  /// True when p is inside or within `tolerance` (m) of the boundary.
  [[nodiscard]] bool contains(Vec2 p, double tolerance) const;
  /// Distance from p to the boundary (m); positive inside.
  [[nodiscard]] double signed_distance(Vec2 p) const;
  [[nodiscard]] std::array<double, 4> bounding_box() const;  ///< xmin, xmax, zmin, zmax
  [[nodiscard]] double area() const { return polygon_area(vertices_); }
  /// The region as a labelled polygon (all edges kBoundaryLabel), the start of every cell computation.
  [[nodiscard]] LabelledPolygon as_polygon() const;
  [[nodiscard]] std::string describe() const;

 private:
  std::vector<Vec2> vertices_;
};

/// The Voronoi cell of seeds[i] restricted to `region`, clipped by the bisectors with `neighbours`.
LabelledPolygon clipped_voronoi_cell(const ConvexRegion& region, const std::vector<Vec2>& seeds, int i,
                                     const std::vector<int>& neighbours);

}  // namespace cosim::dem
