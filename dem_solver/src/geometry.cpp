#include "cosim/dem/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"

namespace cosim::dem {

LabelledPolygon clip_half_plane(const LabelledPolygon& polygon, Vec2 normal, double offset, int label) {
  LabelledPolygon out;
  const std::size_t n = polygon.vertices.size();
  out.vertices.reserve(n + 1);
  out.labels.reserve(n + 1);
  auto side = [&](Vec2 p) { return normal.x * p.x + normal.z * p.z - offset; };
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 p = polygon.vertices[k];
    const Vec2 q = polygon.vertices[(k + 1) % n];
    const double dp = side(p);
    const double dq = side(q);
    const bool p_in = dp <= 0.0;
    const bool q_in = dq <= 0.0;
    if (p_in) {
      out.vertices.push_back(p);
      out.labels.push_back(polygon.labels[k]);
    }
    if (p_in != q_in) {
      const double t = dp / (dp - dq);
      const Vec2 crossing{p.x + t * (q.x - p.x), p.z + t * (q.z - p.z)};
      out.vertices.push_back(crossing);
      // Leaving the half-plane: the next edge runs along the clipping line. Entering: it is part of edge k.
      out.labels.push_back(p_in ? label : polygon.labels[k]);
    }
  }
  // Drop vertices that coincide with their successor (degenerate edges from clipping through a vertex).
  LabelledPolygon cleaned;
  const std::size_t m = out.vertices.size();
  for (std::size_t k = 0; k < m; ++k) {
    const Vec2 p = out.vertices[k];
    const Vec2 q = out.vertices[(k + 1) % m];
    if (std::hypot(q.x - p.x, q.z - p.z) <= 1e-14 * (std::abs(p.x) + std::abs(p.z) + 1.0) && m > 1) {
      continue;
    }
    cleaned.vertices.push_back(p);
    cleaned.labels.push_back(out.labels[k]);
  }
  return cleaned;
}

double polygon_area(const std::vector<Vec2>& vertices) {
  double twice = 0.0;
  const std::size_t n = vertices.size();
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 a = vertices[k];
    const Vec2 b = vertices[(k + 1) % n];
    twice += a.x * b.z - b.x * a.z;
  }
  return 0.5 * twice;
}

double polygon_polar_moment(const std::vector<Vec2>& vertices, Vec2 centre) {
  double sum = 0.0;
  const std::size_t n = vertices.size();
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 a{vertices[k].x - centre.x, vertices[k].z - centre.z};
    const Vec2 b{vertices[(k + 1) % n].x - centre.x, vertices[(k + 1) % n].z - centre.z};
    const double cross = a.x * b.z - b.x * a.z;
    sum += cross * (a.x * a.x + a.z * a.z + a.x * b.x + a.z * b.z + b.x * b.x + b.z * b.z);
  }
  return sum / 12.0;
}

ConvexRegion::ConvexRegion(std::vector<Vec2> vertices) : vertices_(std::move(vertices)) {
  require(vertices_.size() >= 3, "region: a polygon needs at least 3 vertices, got " +
                                     std::to_string(vertices_.size()));
  double polygon_area_m2 = polygon_area(vertices_);
  if (polygon_area_m2 < 0.0) {
    std::reverse(vertices_.begin(), vertices_.end());
    polygon_area_m2 = -polygon_area_m2;
  }
  require(polygon_area_m2 > 0.0, "region: the polygon has zero area");
  const std::size_t n = vertices_.size();
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 a = vertices_[k];
    const Vec2 b = vertices_[(k + 1) % n];
    const Vec2 c = vertices_[(k + 2) % n];
    const double cross = (b.x - a.x) * (c.z - b.z) - (b.z - a.z) * (c.x - b.x);
    if (cross < -1e-12 * polygon_area_m2) {
      std::ostringstream message;
      message << "region: the polygon is not convex at vertex " << (k + 1) % n << " (" << format_number(b.x) << ", "
              << format_number(b.z) << ") m; only convex regions are supported (split a non-convex fault zone "
              << "into convex parts or use its convex hull)";
      throw Error(message.str());
    }
  }
}

ConvexRegion ConvexRegion::rectangle(double xmin, double xmax, double zmin, double zmax) {
  require(xmax > xmin && zmax > zmin, "region: expected xmax > xmin and zmax > zmin");
  return ConvexRegion({{xmin, zmin}, {xmax, zmin}, {xmax, zmax}, {xmin, zmax}});
}

double ConvexRegion::signed_distance(Vec2 p) const {
  double distance = std::numeric_limits<double>::infinity();
  const std::size_t n = vertices_.size();
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 a = vertices_[k];
    const Vec2 b = vertices_[(k + 1) % n];
    const double length = std::hypot(b.x - a.x, b.z - a.z);
    // Inward normal of a counter-clockwise polygon: (−(b−a)_z, (b−a)_x) / |b−a|.
    const double d = (-(b.z - a.z) * (p.x - a.x) + (b.x - a.x) * (p.z - a.z)) / length;
    distance = std::min(distance, d);
  }
  return distance;
}

bool ConvexRegion::contains(Vec2 p, double tolerance) const { return signed_distance(p) >= -tolerance; }

std::array<double, 4> ConvexRegion::bounding_box() const {
  std::array<double, 4> box{vertices_[0].x, vertices_[0].x, vertices_[0].z, vertices_[0].z};
  for (const Vec2& v : vertices_) {
    box[0] = std::min(box[0], v.x);
    box[1] = std::max(box[1], v.x);
    box[2] = std::min(box[2], v.z);
    box[3] = std::max(box[3], v.z);
  }
  return box;
}

LabelledPolygon ConvexRegion::as_polygon() const {
  return LabelledPolygon{vertices_, std::vector<int>(vertices_.size(), kBoundaryLabel)};
}

std::string ConvexRegion::describe() const {
  std::ostringstream out;
  out << "polygon";
  for (const Vec2& v : vertices_) out << " (" << format_number(v.x) << ", " << format_number(v.z) << ")";
  return out.str();
}

LabelledPolygon clipped_voronoi_cell(const ConvexRegion& region, const std::vector<Vec2>& seeds, int i,
                                     const std::vector<int>& neighbours) {
  LabelledPolygon cell = region.as_polygon();
  const Vec2 p = seeds[static_cast<std::size_t>(i)];
  for (const int j : neighbours) {
    const Vec2 q = seeds[static_cast<std::size_t>(j)];
    const Vec2 normal{q.x - p.x, q.z - p.z};
    const double offset = normal.x * 0.5 * (p.x + q.x) + normal.z * 0.5 * (p.z + q.z);
    cell = clip_half_plane(cell, normal, offset, j);
    if (cell.vertices.size() < 3) break;
  }
  return cell;
}

}  // namespace cosim::dem
