#include "cosim/dem/triangulation.hpp"

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <utility>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"

namespace cosim::dem {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;
using DataStructure = CGAL::Triangulation_data_structure_2<VertexBase>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, DataStructure>;
using Point = Kernel::Point_2;

Delaunay triangulate(const std::vector<Vec2>& points) {
  std::vector<std::pair<Point, int>> input;
  input.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) input.emplace_back(Point(points[i].x, points[i].z), static_cast<int>(i));
  Delaunay triangulation(input.begin(), input.end());
  if (triangulation.number_of_vertices() != points.size()) {
    // Coincident points were merged: find one pair to name it.
    std::vector<int> order(points.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      const Vec2 pa = points[static_cast<std::size_t>(a)];
      const Vec2 pb = points[static_cast<std::size_t>(b)];
      return pa.x < pb.x || (pa.x == pb.x && (pa.z < pb.z || (pa.z == pb.z && a < b)));
    });
    for (std::size_t k = 1; k < order.size(); ++k) {
      const Vec2 pa = points[static_cast<std::size_t>(order[k - 1])];
      const Vec2 pb = points[static_cast<std::size_t>(order[k])];
      if (pa.x == pb.x && pa.z == pb.z) {
        std::ostringstream message;
        message << "overlapping particles: particles " << order[k - 1] << " and " << order[k]
                << " coincide at (x, z) = (" << format_number(pa.x) << ", " << format_number(pa.z)
                << ") m; every particle needs its own position";
        throw Error(message.str());
      }
    }
    throw Error("overlapping particles: the triangulation merged coincident points");
  }
  return triangulation;
}

}  // namespace

std::vector<std::array<int, 2>> delaunay_edges(const std::vector<Vec2>& points) {
  const Delaunay triangulation = triangulate(points);
  std::vector<std::array<int, 2>> edges;
  edges.reserve(3 * points.size());
  for (auto edge = triangulation.finite_edges_begin(); edge != triangulation.finite_edges_end(); ++edge) {
    const auto face = edge->first;
    const int k = edge->second;
    int i = face->vertex(Delaunay::cw(k))->info();
    int j = face->vertex(Delaunay::ccw(k))->info();
    if (i > j) std::swap(i, j);
    edges.push_back({i, j});
  }
  std::sort(edges.begin(), edges.end());
  return edges;
}

struct TriangleLocator::Impl {
  Delaunay triangulation;
};

TriangleLocator::TriangleLocator(const std::vector<Vec2>& points)
    : impl_(std::make_unique<Impl>(Impl{triangulate(points)})) {}
TriangleLocator::~TriangleLocator() = default;
TriangleLocator::TriangleLocator(TriangleLocator&&) noexcept = default;
TriangleLocator& TriangleLocator::operator=(TriangleLocator&&) noexcept = default;

std::array<Vec2, 3> barycentric_gradients(const std::array<Vec2, 3>& corners) {
  const double twice_area = (corners[1].x - corners[0].x) * (corners[2].z - corners[0].z) -
                            (corners[2].x - corners[0].x) * (corners[1].z - corners[0].z);
  if (!(std::abs(twice_area) > 0.0)) {
    std::ostringstream message;
    message << "degenerate triangle (zero area) with corners (" << format_number(corners[0].x) << ", "
            << format_number(corners[0].z) << "), (" << format_number(corners[1].x) << ", "
            << format_number(corners[1].z) << "), (" << format_number(corners[2].x) << ", "
            << format_number(corners[2].z) << ") m: its shape functions have no gradient";
    throw Error(message.str());
  }
  std::array<Vec2, 3> gradients;
  for (std::size_t k = 0; k < 3; ++k) {
    const Vec2& next = corners[(k + 1) % 3];
    const Vec2& after = corners[(k + 2) % 3];
    gradients[k] = {(next.z - after.z) / twice_area, (after.x - next.x) / twice_area};
  }
  return gradients;
}

namespace {
// Barycentric weights this close to 0 or 1 are round-off (the same rule as locate()'s).
constexpr double kSnapWeight = 1e-12;
}  // namespace

std::vector<TriangleLocator::Holder> TriangleLocator::locate_all(Vec2 p) const {
  const Delaunay& t = impl_->triangulation;
  std::vector<Holder> holders;
  if (t.dimension() < 2) return holders;
  Delaunay::Locate_type type{};
  int index = 0;
  const Point query(p.x, p.z);
  // On the hull CGAL may return an infinite face for an edge or a vertex: the branches below skip those.
  const Delaunay::Face_handle face = t.locate(query, type, index);
  if (type == Delaunay::OUTSIDE_CONVEX_HULL || type == Delaunay::OUTSIDE_AFFINE_HULL) return holders;
  auto holder_of = [&](const Delaunay::Face_handle& f, double angle) {
    Holder holder;
    std::array<Vec2, 3> corner;
    for (int k = 0; k < 3; ++k) {
      holder.weights.particle[static_cast<std::size_t>(k)] = f->vertex(k)->info();
      corner[static_cast<std::size_t>(k)] = {f->vertex(k)->point().x(), f->vertex(k)->point().y()};
    }
    const double det = (corner[1].x - corner[0].x) * (corner[2].z - corner[0].z) -
                       (corner[2].x - corner[0].x) * (corner[1].z - corner[0].z);
    const double w1 = ((p.x - corner[0].x) * (corner[2].z - corner[0].z) - (corner[2].x - corner[0].x) * (p.z - corner[0].z)) / det;
    const double w2 = ((corner[1].x - corner[0].x) * (p.z - corner[0].z) - (p.x - corner[0].x) * (corner[1].z - corner[0].z)) / det;
    holder.weights.weight = {1.0 - w1 - w2, w1, w2};
    holder.subtended_angle = angle;
    return holder;
  };
  if (type == Delaunay::FACE) {
    // A point within round-off of an edge or a particle (a barycentric weight within kSnapWeight of 0 or 1, as
    // locate() snaps them) is treated as on it, so that a position typed to 17 digits finds the particle.
    const Holder inside = holder_of(face, 2.0 * M_PI);
    const auto& w = inside.weights.weight;
    const auto largest = static_cast<int>(std::max_element(w.begin(), w.end()) - w.begin());
    const auto smallest = static_cast<int>(std::min_element(w.begin(), w.end()) - w.begin());
    if (w[static_cast<std::size_t>(largest)] >= 1.0 - kSnapWeight) {
      type = Delaunay::VERTEX;
      index = largest;
    } else if (w[static_cast<std::size_t>(smallest)] <= kSnapWeight) {
      type = Delaunay::EDGE;
      index = smallest;  // the edge opposite that vertex
    } else {
      holders.push_back(inside);
      return holders;
    }
  }
  if (type == Delaunay::EDGE) {
    for (const Delaunay::Face_handle& f : {face, face->neighbor(index)}) {
      if (!t.is_infinite(f)) holders.push_back(holder_of(f, M_PI));
    }
  } else {  // VERTEX: every finite triangle around the particle, with its interior angle there
    const auto vertex = face->vertex(index);
    auto circulator = t.incident_faces(vertex);
    const auto first = circulator;
    do {
      if (!t.is_infinite(circulator)) {
        const Delaunay::Face_handle f = circulator;
        const int k = f->index(vertex);
        const Point& centre = vertex->point();
        const Point& a = f->vertex(Delaunay::ccw(k))->point();
        const Point& b = f->vertex(Delaunay::cw(k))->point();
        const double ax = a.x() - centre.x(), az = a.y() - centre.y();
        const double bx = b.x() - centre.x(), bz = b.y() - centre.y();
        holders.push_back(holder_of(f, std::atan2(std::abs(ax * bz - az * bx), ax * bx + az * bz)));
      }
    } while (++circulator != first);
  }
  return holders;
}

std::optional<TriangleWeights> TriangleLocator::locate(Vec2 p) const {
  const Delaunay& t = impl_->triangulation;
  if (t.dimension() < 2) return std::nullopt;
  Delaunay::Locate_type type{};
  int index = 0;
  const Point query(p.x, p.z);
  Delaunay::Face_handle face = t.locate(query, type, index);
  if (type == Delaunay::OUTSIDE_CONVEX_HULL || type == Delaunay::OUTSIDE_AFFINE_HULL) return std::nullopt;
  if (t.is_infinite(face)) {
    if (type == Delaunay::EDGE) {
      face = face->neighbor(index);
    } else if (type == Delaunay::VERTEX) {
      const auto vertex = face->vertex(index);
      auto circulator = t.incident_faces(vertex);
      while (t.is_infinite(circulator)) ++circulator;
      face = circulator;
    }
    if (t.is_infinite(face)) return std::nullopt;
  }
  TriangleWeights result;
  std::array<Point, 3> corner;
  for (int k = 0; k < 3; ++k) {
    result.particle[static_cast<std::size_t>(k)] = face->vertex(k)->info();
    corner[static_cast<std::size_t>(k)] = face->vertex(k)->point();
  }
  const double x0 = corner[0].x(), z0 = corner[0].y();
  const double x1 = corner[1].x(), z1 = corner[1].y();
  const double x2 = corner[2].x(), z2 = corner[2].y();
  const double det = (x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0);
  const double w1 = ((p.x - x0) * (z2 - z0) - (x2 - x0) * (p.z - z0)) / det;
  const double w2 = ((x1 - x0) * (p.z - z0) - (p.x - x0) * (z1 - z0)) / det;
  result.weight = {1.0 - w1 - w2, w1, w2};
  // Snap round-off: a point on an edge or a vertex gets exact zeros.
  for (double& w : result.weight) {
    if (std::abs(w) < kSnapWeight) w = 0.0;
  }
  const double sum = result.weight[0] + result.weight[1] + result.weight[2];
  for (double& w : result.weight) w /= sum;
  return result;
}

}  // namespace cosim::dem
