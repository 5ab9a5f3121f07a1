#include "cosim/sem/overlap_hole.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <utility>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/sem/element_locator.hpp"

namespace cosim::sem {

namespace {

using Point = std::array<double, 2>;

// The three nodes of local edge k of element e (its ends and its middle node), s = −1, 0, +1 along it.
std::array<Point, 3> edge_nodes(const QuadMesh& mesh, int element, int k) {
  const auto& v = mesh.elements[static_cast<std::size_t>(element)];
  const Point a = mesh.vertices[static_cast<std::size_t>(v[k])];
  const Point b = mesh.vertices[static_cast<std::size_t>(v[(k + 1) % 4])];
  const Point middle = mesh.is_curved() ? mesh.curved_nodes[static_cast<std::size_t>(element)][k]
                                        : Point{0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])};
  return {a, middle, b};
}

// Position on the quadratic edge through `nodes` at s ∈ [−1, 1].
Point edge_point(const std::array<Point, 3>& nodes, double s) {
  const double l0 = 0.5 * s * (s - 1.0), l1 = (1.0 - s) * (1.0 + s), l2 = 0.5 * s * (s + 1.0);
  return {l0 * nodes[0][0] + l1 * nodes[1][0] + l2 * nodes[2][0], l0 * nodes[0][1] + l1 * nodes[1][1] + l2 * nodes[2][1]};
}

// min over s ∈ [−1, 1] of a quadratic through (−1, a0), (0, a1), (1, a2).
double quadratic_minimum(double a0, double a1, double a2) {
  double lowest = std::min(a0, a2);
  const double curvature = 0.5 * (a0 + a2) - a1;  // h(s) = a1 + s (a2 − a0)/2 + s² curvature
  if (curvature > 0.0) {
    const double s = -0.25 * (a2 - a0) / curvature;
    if (s > -1.0 && s < 1.0) lowest = std::min(lowest, a1 + 0.5 * s * (a2 - a0) + s * s * curvature);
  }
  return lowest;
}

double segment_distance(const Point& p, const Point& a, const Point& b) {
  const double dx = b[0] - a[0], dz = b[1] - a[1];
  const double length2 = dx * dx + dz * dz;
  const double t = length2 > 0.0 ? std::clamp(((p[0] - a[0]) * dx + (p[1] - a[1]) * dz) / length2, 0.0, 1.0) : 0.0;
  return std::hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dz);
}

// Distance from p to a boundary edge: exact for a straight edge, to a 16-segment polyline for a curved one.
double edge_distance(const Point& p, const std::array<Point, 3>& nodes, bool curved) {
  if (!curved) return segment_distance(p, nodes[0], nodes[2]);
  constexpr int kSegments = 16;
  double best = std::numeric_limits<double>::infinity();
  Point previous = nodes[0];
  for (int i = 1; i <= kSegments; ++i) {
    const Point next = edge_point(nodes, -1.0 + 2.0 * i / kSegments);
    best = std::min(best, segment_distance(p, previous, next));
    previous = next;
  }
  return best;
}

std::string point_text(const Point& p) { return "(" + format_number(p[0]) + ", " + format_number(p[1]) + ") m"; }

}  // namespace

std::vector<bool> hole_elements(const QuadMesh& mesh, const PartitionOfUnity& overlap, double relative_tolerance) {
  const std::size_t n_sides = overlap.n_sides();
  std::vector<bool> removed(static_cast<std::size_t>(mesh.n_elements()), false);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto box = element_bounding_box(mesh, e);
    const double tolerance = relative_tolerance * std::max(box[1] - box[0], box[3] - box[2]);
    bool inside = true;
    for (int k = 0; k < 4 && inside; ++k) {
      const auto nodes = edge_nodes(mesh, e, k);
      for (std::size_t side = 0; side < n_sides && inside; ++side) {
        double h[3];
        for (int i = 0; i < 3; ++i) h[i] = overlap.distance_to_side_line(side, nodes[i][0], nodes[i][1]);
        const double lowest = quadratic_minimum(h[0], h[1], h[2]);
        // Deeper than w from every interface side, and not beyond a free side's line.
        inside = lowest >= (overlap.free_surface[side] ? 0.0 : overlap.overlap_width) - tolerance;
      }
    }
    removed[static_cast<std::size_t>(e)] = inside;
  }
  return removed;
}

QuadMesh remove_elements(const QuadMesh& mesh, const std::vector<bool>& removed) {
  require(removed.size() == static_cast<std::size_t>(mesh.n_elements()),
          "remove_elements: the element mask has " + std::to_string(removed.size()) + " entries for " +
              std::to_string(mesh.n_elements()) + " elements");
  // Who is across each edge: the elements sharing its two vertices.
  std::map<std::pair<int, int>, std::vector<int>> edge_elements;
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto& v = mesh.elements[static_cast<std::size_t>(e)];
    for (int k = 0; k < 4; ++k) {
      edge_elements[std::minmax(v[k], v[(k + 1) % 4])].push_back(e);
    }
  }
  std::map<std::pair<int, int>, BoundaryTag> boundary;  // (element, local edge) → tag
  for (const BoundaryEdge& edge : mesh.boundary_edges) boundary[{edge.element, edge.local_edge}] = edge.tag;
  QuadMesh out;
  std::vector<int> new_vertex(static_cast<std::size_t>(mesh.n_vertices()), -1);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    if (removed[static_cast<std::size_t>(e)]) continue;
    const auto& v = mesh.elements[static_cast<std::size_t>(e)];
    std::array<int, 4> renumbered{};
    for (int a = 0; a < 4; ++a) {
      int& id = new_vertex[static_cast<std::size_t>(v[a])];
      if (id < 0) {
        id = out.n_vertices();
        out.vertices.push_back(mesh.vertices[static_cast<std::size_t>(v[a])]);
      }
      renumbered[static_cast<std::size_t>(a)] = id;
    }
    const int kept = out.n_elements();
    out.elements.push_back(renumbered);
    if (mesh.is_curved()) out.curved_nodes.push_back(mesh.curved_nodes[static_cast<std::size_t>(e)]);
    for (int k = 0; k < 4; ++k) {
      const auto tag = boundary.find({e, k});
      if (tag != boundary.end()) {
        out.boundary_edges.push_back({kept, k, tag->second});
        continue;
      }
      for (const int neighbour : edge_elements.at(std::minmax(v[k], v[(k + 1) % 4]))) {
        if (neighbour != e && removed[static_cast<std::size_t>(neighbour)]) {
          out.boundary_edges.push_back({kept, k, BoundaryTag::interior_hole});
        }
      }
    }
  }
  require(out.n_elements() > 0, "remove_elements: the element mask removes every element");
  return out;
}

void check_patch_against_mesh(const QuadMesh& mesh, const std::vector<BoundaryTag>& absorbing,
                              const PartitionOfUnity& overlap, const std::string& origin) {
  const ElementLocator locator(mesh);
  double smallest_element = std::numeric_limits<double>::infinity();
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto& box = locator.element_box(e);
    smallest_element = std::min(smallest_element, std::min(box[1] - box[0], box[3] - box[2]));
  }
  const auto& box = locator.bounding_box();
  const double tolerance = 1e-7 * smallest_element;
  struct Edge {
    std::array<Point, 3> nodes;
    bool absorbing;
  };
  std::vector<Edge> edges;
  for (const BoundaryEdge& edge : mesh.boundary_edges) {
    const bool is_absorbing = std::find(absorbing.begin(), absorbing.end(), edge.tag) != absorbing.end();
    edges.push_back({edge_nodes(mesh, edge.element, edge.local_edge), is_absorbing});
  }
  // The boundary edge nearest p within the tolerance: nullptr when p is inside the medium.
  auto boundary_at = [&](const Point& p) -> const Edge* {
    const Edge* nearest = nullptr;
    double best = tolerance;
    for (const Edge& edge : edges) {
      const double distance = edge_distance(p, edge.nodes, mesh.is_curved());
      if (distance <= best) {
        best = distance;
        nearest = &edge;
      }
    }
    return nearest;
  };
  const std::size_t n_sides = overlap.n_sides();
  auto samples = [&](std::size_t side) {
    const Point a = overlap.vertices[side];
    const Point b = overlap.vertices[(side + 1) % n_sides];
    const double length = std::hypot(b[0] - a[0], b[1] - a[1]);
    const int n_samples = std::clamp(static_cast<int>(std::ceil(4.0 * length / smallest_element)), 8, 1 << 20);
    std::vector<Point> points;
    for (int i = 0; i <= n_samples; ++i) {
      const double t = static_cast<double>(i) / n_samples;
      points.push_back({a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])});
    }
    return points;
  };
  // First the whole patch in the mesh, then each side against the boundary.
  for (std::size_t side = 0; side < n_sides; ++side) {
    for (const Point& p : samples(side)) {
      if (!locator.locate(mesh, p[0], p[1])) {
        throw Error(origin + ": the patch " + overlap.describe() + " is not inside the SEM mesh (x in [" +
                    format_number(box[0]) + ", " + format_number(box[1]) + "], z in [" + format_number(box[2]) +
                    ", " + format_number(box[3]) + "] m): the point " + point_text(p) + " of its " +
                    overlap.describe_side(side) + " lies in no element; move the patch into the mesh");
      }
    }
  }
  for (std::size_t side = 0; side < n_sides; ++side) {
    const bool free = overlap.free_surface[side];
    const std::vector<Point> points = samples(side);
    for (std::size_t i = 1; i + 1 < points.size(); ++i) {  // a corner may meet the boundary where a free side ends
      const Point& p = points[i];
      const Edge* edge = boundary_at(p);
      if (free && edge == nullptr) {
        throw Error(origin + ": free_surface lists the patch's " + overlap.describe_side(side) +
                    ", but the SEM mesh has no boundary at " + point_text(p) +
                    ": that side lies inside the medium and needs its band; remove it from free_surface");
      }
      if (free && edge->absorbing) {
        throw Error(origin + ": free_surface lists the patch's " + overlap.describe_side(side) + ", but at " +
                    point_text(p) + " it lies on a Stacey absorbing edge of the SEM mesh, not on its free surface; "
                    "keep the patch away from the absorbing edges");
      }
      if (!free && edge != nullptr) {
        throw Error(origin + ": the patch's " + overlap.describe_side(side) + " touches the boundary of the SEM mesh at " +
                    point_text(p) +
                    (edge->absorbing ? ", a Stacey absorbing edge: keep the patch away from the absorbing edges"
                                     : ", its free surface: a side on the free surface is no interface; list it in "
                                       "[coupling.overlap] free_surface = [" +
                                           (overlap.is_rectangle() ? "\"" + overlap.side_names[side] + "\""
                                                                   : overlap.side_names[side]) +
                                           "]"));
      }
    }
  }
}

}  // namespace cosim::sem
