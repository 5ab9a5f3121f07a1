#include "cosim/common/partition_of_unity.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/problem_config.hpp"

namespace cosim {

namespace {

// Inward unit normal and offset of side k: n·x − c ≥ 0 inside a counter-clockwise polygon.
struct SideLine {
  double nx = 0.0, nz = 0.0, c = 0.0;
};

SideLine side_line(const std::vector<std::array<double, 2>>& vertices, std::size_t k) {
  const auto& p = vertices[k];
  const auto& q = vertices[(k + 1) % vertices.size()];
  const double dx = q[0] - p[0], dz = q[1] - p[1];
  const double length = std::hypot(dx, dz);
  SideLine line;
  line.nx = -dz / length;  // the left normal of p → q: inwards for a counter-clockwise polygon
  line.nz = dx / length;
  line.c = line.nx * p[0] + line.nz * p[1];
  return line;
}

std::string point_text(const std::array<double, 2>& p) {
  return "(" + format_number(p[0]) + ", " + format_number(p[1]) + ")";
}

}  // namespace

PartitionOfUnity PartitionOfUnity::rectangle(double xmin, double xmax, double zmin, double zmax,
                                             const std::vector<std::string>& free_surface_sides) {
  PartitionOfUnity pu;
  pu.vertices = {{xmin, zmin}, {xmax, zmin}, {xmax, zmax}, {xmin, zmax}};
  pu.side_names = {"bottom", "right", "top", "left"};
  pu.free_surface.assign(4, false);
  for (const std::string& name : free_surface_sides) {
    const auto it = std::find(pu.side_names.begin(), pu.side_names.end(), name);
    require(it != pu.side_names.end(),
            "partition of unity: '" + name + "' is not a side of a rectangle (bottom, right, top, left)");
    pu.free_surface[static_cast<std::size_t>(it - pu.side_names.begin())] = true;
  }
  return pu;
}

PartitionOfUnity PartitionOfUnity::polygon(std::vector<std::array<double, 2>> vertices,
                                           const std::vector<int>& free_surface_sides) {
  PartitionOfUnity pu;
  pu.vertices = std::move(vertices);
  pu.free_surface.assign(pu.vertices.size(), false);
  for (std::size_t k = 0; k < pu.vertices.size(); ++k) pu.side_names.push_back(std::to_string(k));
  for (const int side : free_surface_sides) {
    require(side >= 0 && static_cast<std::size_t>(side) < pu.vertices.size(),
            "partition of unity: side " + std::to_string(side) + " does not exist (the polygon has sides 0 to " +
                std::to_string(static_cast<long>(pu.vertices.size()) - 1) + ")");
    pu.free_surface[static_cast<std::size_t>(side)] = true;
  }
  return pu;
}

double PartitionOfUnity::distance_to_side_line(std::size_t side, double x, double z) const {
  const SideLine line = side_line(vertices, side);
  return line.nx * x + line.nz * z - line.c;
}

double PartitionOfUnity::depth_in_patch(double x, double z) const {
  double depth = std::numeric_limits<double>::infinity();
  double outside = std::numeric_limits<double>::infinity();  // beyond a free side's line is outside P too
  for (std::size_t k = 0; k < vertices.size(); ++k) {
    const double distance = distance_to_side_line(k, x, z);
    if (free_surface[k]) {
      if (distance < 0.0) outside = std::min(outside, distance);
    } else {
      depth = std::min(depth, distance);
    }
  }
  return std::min(depth, outside);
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

double PartitionOfUnity::inner_continuum_weight() const {
  return profile == WeightProfile::constant ? constant_value : minimum;
}

double PartitionOfUnity::outer_continuum_weight() const {
  return profile == WeightProfile::constant ? constant_value : 1.0 - minimum;
}

double PartitionOfUnity::outer_discrete_weight() const {
  return profile == WeightProfile::constant ? 1.0 - constant_value : minimum;
}

double PartitionOfUnity::inner_discrete_weight() const {
  return profile == WeightProfile::constant ? 1.0 - constant_value : 1.0 - minimum;
}

double PartitionOfUnity::max_depth() const {
  // max t subject to n_k·x − c_k ≥ t (interface sides), n_j·x − c_j ≥ 0 (free sides): a linear programme in
  // (x, z, t) whose optimum lies where three constraints are active; P is bounded, so one such vertex is it.
  const std::size_t n = vertices.size();
  std::vector<SideLine> lines;
  for (std::size_t k = 0; k < n; ++k) lines.push_back(side_line(vertices, k));
  const auto [bx0, bx1, bz0, bz1] = bounding_box();
  const double scale = std::max({bx1 - bx0, bz1 - bz0, 1e-300});
  double best = -std::numeric_limits<double>::infinity();
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = a + 1; b < n; ++b) {
      for (std::size_t c = b + 1; c < n; ++c) {
        // Rows: nx x + nz z − s t = c with s = 1 for an interface side, 0 for a free side.
        double m[3][4];
        const std::size_t ids[3] = {a, b, c};
        for (int r = 0; r < 3; ++r) {
          const SideLine& line = lines[ids[r]];
          m[r][0] = line.nx;
          m[r][1] = line.nz;
          m[r][2] = free_surface[ids[r]] ? 0.0 : -1.0;
          m[r][3] = line.c;
        }
        const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        if (std::abs(det) < 1e-12) continue;
        auto replaced = [&](int column) {
          double t[3][3];
          for (int r = 0; r < 3; ++r) {
            for (int s = 0; s < 3; ++s) t[r][s] = s == column ? m[r][3] : m[r][s];
          }
          return t[0][0] * (t[1][1] * t[2][2] - t[1][2] * t[2][1]) - t[0][1] * (t[1][0] * t[2][2] - t[1][2] * t[2][0]) +
                 t[0][2] * (t[1][0] * t[2][1] - t[1][1] * t[2][0]);
        };
        const double x = replaced(0) / det, z = replaced(1) / det, t = replaced(2) / det;
        bool feasible = true;
        for (std::size_t k = 0; k < n && feasible; ++k) {
          const double distance = lines[k].nx * x + lines[k].nz * z - lines[k].c;
          feasible = distance >= (free_surface[k] ? 0.0 : t) - 1e-9 * scale;
        }
        if (feasible) best = std::max(best, t);
      }
    }
  }
  return best;
}

std::array<double, 4> PartitionOfUnity::bounding_box() const {
  std::array<double, 4> box{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                            std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const auto& p : vertices) {
    box[0] = std::min(box[0], p[0]);
    box[1] = std::max(box[1], p[0]);
    box[2] = std::min(box[2], p[1]);
    box[3] = std::max(box[3], p[1]);
  }
  return box;
}

bool PartitionOfUnity::is_rectangle() const {
  if (vertices.size() != 4 || side_names.size() != 4 || side_names[0] != "bottom") return false;
  const auto& v = vertices;
  return v[0][1] == v[1][1] && v[1][0] == v[2][0] && v[2][1] == v[3][1] && v[3][0] == v[0][0];
}

std::string PartitionOfUnity::describe_side(std::size_t side) const {
  return "side '" + side_names[side] + "' from " + point_text(vertices[side]) + " to " +
         point_text(vertices[(side + 1) % vertices.size()]) + " m";
}

std::string PartitionOfUnity::describe() const {
  std::ostringstream out;
  if (is_rectangle()) {
    const auto box = bounding_box();
    out << "the rectangle [" << format_number(box[0]) << ", " << format_number(box[1]) << "] x ["
        << format_number(box[2]) << ", " << format_number(box[3]) << "] m";
  } else {
    out << "the polygon";
    for (const auto& p : vertices) out << " " << point_text(p);
    out << " m";
  }
  std::string free;
  for (std::size_t k = 0; k < vertices.size(); ++k) {
    if (free_surface[k]) free += (free.empty() ? "" : ", ") + side_names[k];
  }
  out << " (free-surface sides: " << (free.empty() ? "none" : free) << ")";
  return out.str();
}

void PartitionOfUnity::validate() const {
  std::ostringstream problem;
  const std::size_t n = vertices.size();
  bool finite = true;
  for (const auto& p : vertices) finite = finite && std::isfinite(p[0]) && std::isfinite(p[1]);
  if (n < 3) {
    problem << "the DEM patch needs at least 3 vertices, got " << n;
  } else if (!finite) {
    problem << "a vertex of the DEM patch is not finite";
  } else if (free_surface.size() != n || side_names.size() != n) {
    problem << "the DEM patch has " << n << " sides but " << free_surface.size() << " free-surface flags";
  }
  if (problem.str().empty()) {
    const auto box = bounding_box();
    const double scale = std::max(box[1] - box[0], box[3] - box[2]);
    for (std::size_t k = 0; k < n && problem.str().empty(); ++k) {
      const auto& p = vertices[k];
      const auto& q = vertices[(k + 1) % n];
      const auto& r = vertices[(k + 2) % n];
      const double length = std::hypot(q[0] - p[0], q[1] - p[1]);
      const double cross = (q[0] - p[0]) * (r[1] - q[1]) - (q[1] - p[1]) * (r[0] - q[0]);
      if (!(length > 1e-12 * scale)) {
        problem << "vertices " << k << " and " << (k + 1) % n << " of the DEM patch coincide at " << point_text(p)
                << " m";
      } else if (cross < -1e-12 * scale * scale) {
        problem << "the DEM patch " << describe() << " is not convex and counter-clockwise (x right, z up): it turns "
                << "clockwise at vertex " << (k + 1) % n << " " << point_text(q)
                << " m; list the vertices of a convex polygon counter-clockwise";
      } else if (std::abs(cross) <= 1e-12 * scale * scale) {
        problem << "vertices " << k << ", " << (k + 1) % n << " and " << (k + 2) % n << " of the DEM patch are "
                << "collinear at " << point_text(q) << " m; drop the middle one";
      }
    }
  }
  if (problem.str().empty() && std::find(free_surface.begin(), free_surface.end(), false) == free_surface.end()) {
    problem << "every side of the DEM patch is on the free surface: at least one must face the SEM";
  }
  if (problem.str().empty()) {
    const double deepest = max_depth();
    if (!(overlap_width > 0.0)) {
      problem << "the overlap width " << overlap_width << " m must be > 0";
    } else if (overlap_width >= deepest) {
      problem << "the overlap width " << format_number(overlap_width) << " m leaves no DEM-only region in "
              << describe() << ", whose deepest point lies " << format_number(deepest)
              << " m from its interface sides: the band must be narrower than that (or the patch larger)";
    } else if (profile == WeightProfile::constant && !(constant_value > 0.0 && constant_value < 1.0)) {
      problem << "the constant weight " << constant_value << " must be in (0, 1)";
    } else if (profile == WeightProfile::linear_ramp && !(minimum > 0.0 && minimum < 0.5)) {
      problem << "the ramp's minimum weight " << minimum << " must be in (0, 0.5)";
    }
  }
  const std::string message = problem.str();
  require(message.empty(), "partition of unity: " + message);
}

PartitionOfUnity parse_overlap(ConfigTable table) {
  if (table.has("top_on_free_surface")) {
    throw table.error("top_on_free_surface", "replaced by free_surface = [\"top\"] (the list of the patch's sides "
                                             "that lie on the free surface; none when absent)");
  }
  const std::string type = table.choice_or("type", "rectangle", {"rectangle", "polygon"});
  PartitionOfUnity pu;
  if (type == "rectangle") {
    const auto [xmin, xmax, zmin, zmax] = parse_box(table);
    pu = PartitionOfUnity::rectangle(
        xmin, xmax, zmin, zmax, table.string_array_or("free_surface", {}, {"bottom", "right", "top", "left"}));
  } else {
    const std::vector<std::array<double, 2>> vertices = parse_vertices(table);
    const auto sides = table.integer_array_or("free_surface", {}, 0, static_cast<std::int64_t>(vertices.size()) - 1);
    pu = PartitionOfUnity::polygon(vertices, std::vector<int>(sides.begin(), sides.end()));
  }
  pu.overlap_width = table.number("width", Range::positive(), "m");
  pu.origin = table.location_of() + " [coupling.overlap]";
  const std::string profile = table.choice_or("profile", "linear_ramp", {"linear_ramp", "constant"});
  pu.profile = profile == "constant" ? WeightProfile::constant : WeightProfile::linear_ramp;
  if (pu.profile == WeightProfile::constant) {
    pu.constant_value = table.number_or("value", 0.5, Range::open(0.0, 1.0));
  } else {
    pu.minimum = table.number_or("minimum", 0.05, Range::open(0.0, 0.5));
  }
  // "band" by default: with the default ramp, multipliers on Γ only reflect 10-60 % of the energy (the ramp grades
  // each model's impedance across an untied band), tied over the band 20-200x less (docs/COUPLING.md). A point
  // owner that cannot be tied over the band (a SEM, or a Voronoi DEM with ν > 1/4) refuses it with the fix.
  const std::string multipliers = table.choice_or("multipliers", "band", {"edges", "band"});
  pu.multipliers = multipliers == "band" ? MultiplierPlacement::band : MultiplierPlacement::edges;
  try {
    pu.validate();
  } catch (const Error& error) {
    const bool about_width = std::string(error.what()).find("overlap width") != std::string::npos;
    throw table.error(about_width ? "width" : (type == "polygon" ? "vertices" : ""), error.what());
  }
  table.finish();
  return pu;
}

}  // namespace cosim
