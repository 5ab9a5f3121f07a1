#include "cosim/common/material_model.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <utility>

#include "cosim/common/config.hpp"
#include "cosim/common/problem_config.hpp"

namespace cosim {

namespace {

// (q − p) × (r − p): positive when r lies to the left of p → q.
double cross(const std::array<double, 2>& p, const std::array<double, 2>& q, const std::array<double, 2>& r) {
  return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
}

std::string point_text(const std::array<double, 2>& p) {
  return "(" + format_number(p[0]) + ", " + format_number(p[1]) + ")";
}

// Counter-clockwise, convex, no repeated or collinear consecutive vertices; else an Error naming the fault.
std::vector<std::array<double, 2>> convex_counter_clockwise(std::vector<std::array<double, 2>> polygon) {
  const std::size_t n = polygon.size();
  require(n >= 3, "a polygon region needs at least 3 vertices, not " + std::to_string(n));
  double twice_area = 0.0, extent = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const auto& p = polygon[k];
    const auto& q = polygon[(k + 1) % n];
    require(std::isfinite(p[0]) && std::isfinite(p[1]), "vertex " + std::to_string(k) + " is not finite");
    twice_area += p[0] * q[1] - q[0] * p[1];
    extent = std::max({extent, std::abs(p[0] - q[0]), std::abs(p[1] - q[1])});
  }
  require(std::abs(twice_area) > 1e-12 * extent * extent, "the polygon has no area (its vertices are collinear)");
  if (twice_area < 0.0) std::reverse(polygon.begin(), polygon.end());
  for (std::size_t k = 0; k < n; ++k) {
    const double turn = cross(polygon[k], polygon[(k + 1) % n], polygon[(k + 2) % n]);
    if (!(turn > 1e-12 * extent * extent)) {
      throw Error("the polygon is not convex at the vertex " + point_text(polygon[(k + 1) % n]) +
                  " m (or repeats a vertex, or has three collinear ones in a row): split the region into convex "
                  "polygons, later ones overriding earlier ones");
    }
  }
  return polygon;
}

}  // namespace

bool MaterialRegion::contains(double x, double z, double tolerance) const {
  require(!is_physical_surface(), origin + ": the Gmsh physical surface '" + physical_surface +
                                      "' is a set of elements, not a shape: only the SEM's mesh can say what it holds");
  if (polygon.empty()) {
    return (!zmin || z >= *zmin - tolerance) && (!zmax || z <= *zmax + tolerance);
  }
  const std::array<double, 2> point{x, z};
  const std::size_t n = polygon.size();
  for (std::size_t k = 0; k < n; ++k) {
    const auto& p = polygon[k];
    const auto& q = polygon[(k + 1) % n];
    const double length = std::hypot(q[0] - p[0], q[1] - p[1]);
    if (cross(p, q, point) < -tolerance * length) return false;
  }
  return true;
}

std::string MaterialRegion::describe() const {
  if (is_physical_surface()) return "the Gmsh physical surface '" + physical_surface + "'";
  if (polygon.empty()) {
    if (zmin && zmax) return "the layer " + format_number(*zmin) + " <= z <= " + format_number(*zmax) + " m";
    return zmin ? "the layer z >= " + format_number(*zmin) + " m" : "the layer z <= " + format_number(*zmax) + " m";
  }
  std::string text = "the polygon (x, z) =";
  for (std::size_t k = 0; k < polygon.size(); ++k) text += (k == 0 ? " " : ", ") + point_text(polygon[k]);
  return text + " m";
}

MaterialModel::MaterialModel(Material background, std::string background_origin)
    : background_(background), background_origin_(std::move(background_origin)) {}

MaterialModel::MaterialModel(MaterialGridSource grid, std::string background_origin)
    : grid_(std::move(grid)), background_origin_(std::move(background_origin)) {
  require(static_cast<bool>(grid_.grid), "MaterialModel: a gridded background needs its grid");
}

const Material& MaterialModel::background() const {
  require(!grid_.grid, grid_.origin + ": the background is the grid, not one material (MaterialModel::background() "
                                      "of a gridded model)");
  return background_;
}

const MaterialGrid& MaterialModel::grid() const {
  require(static_cast<bool>(grid_.grid), background_origin_ + ": no [material.grid]");
  return *grid_.grid;
}

bool MaterialModel::has_physical_surfaces() const {
  return std::any_of(regions_.begin(), regions_.end(), [](const MaterialRegion& r) { return r.is_physical_surface(); });
}

void MaterialModel::require_geometric(const char* what) const {
  for (const MaterialRegion& region : regions_) {
    if (region.is_physical_surface()) {
      throw Error(region.physical_surface_origin + ": MaterialModel::" + what + " answers from (x, z) alone, but the "
                  "region '" + region.name + "' is a Gmsh physical surface (a set of elements of the SEM's mesh)");
    }
  }
}

void MaterialModel::add_region(MaterialRegion region) {
  if (region.is_physical_surface()) {
    require(!region.zmin && !region.zmax && region.polygon.empty(),
            "a region is a layer (zmin, zmax), a polygon (vertices) or a Gmsh physical surface (physical_surface), "
            "not two of them");
    regions_.push_back(std::move(region));
    return;
  }
  if (region.polygon.empty()) {
    require(region.zmin || region.zmax, "a layer needs zmin, zmax or both (a region with neither "
                                                        "is the whole plane: change [material] instead)");
    if (region.zmin && region.zmax && !(*region.zmax > *region.zmin)) {
      throw Error("expected zmax > zmin, got zmin = " + format_number(*region.zmin) + " m, zmax = " +
                  format_number(*region.zmax) + " m");
    }
  } else {
    require(!region.zmin && !region.zmax, "a region is a layer (zmin, zmax) or a polygon "
                                                          "(vertices), not both");
    region.polygon = convex_counter_clockwise(std::move(region.polygon));
  }
  regions_.push_back(std::move(region));
}

int MaterialModel::region_at(double x, double z) const {
  require_geometric("region_at");
  for (std::size_t k = regions_.size(); k-- > 0;) {
    if (regions_[k].contains(x, z)) return static_cast<int>(k);
  }
  return -1;
}

Material MaterialModel::at(double x, double z) const {
  const int k = region_at(x, z);
  if (k >= 0) return regions_[static_cast<std::size_t>(k)].material;
  return grid_.grid ? grid_.grid->material(x, z) : background_;
}

const std::string& MaterialModel::origin_at(double x, double z) const {
  const int k = region_at(x, z);
  if (k >= 0) return regions_[static_cast<std::size_t>(k)].origin;
  return grid_.grid ? grid_.origin : background_origin_;
}

double MaterialModel::max_p_wave_speed() const {
  double vp = grid_.grid ? grid_.grid->p_wave_speed_range()[1] : background_.p_wave_speed;
  for (const MaterialRegion& region : regions_) vp = std::max(vp, region.material.p_wave_speed);
  return vp;
}

Material parse_material_keys(ConfigTable& table) {
  const double density = table.number("density", Range::positive(), "kg/m^3");
  const bool moduli = table.has("young_modulus") || table.has("poisson_ratio");
  const bool speeds = table.has("p_wave_speed") || table.has("s_wave_speed");
  if (moduli && speeds) {
    throw table.error(table.has("p_wave_speed") ? "p_wave_speed" : "s_wave_speed",
                      "give the material either as young_modulus and poisson_ratio or as p_wave_speed and "
                      "s_wave_speed, not both");
  }
  if (!speeds) {
    const double young_modulus = table.number("young_modulus", Range::positive(), "Pa");
    const double poisson_ratio = table.number("poisson_ratio", Range::open(-1.0, 0.5), "dimensionless");
    return Material::from_young_poisson(density, young_modulus, poisson_ratio);
  }
  const double vs = table.number("s_wave_speed", Range::positive(), "m/s");
  // ν = (vp² − 2 vs²) / (2 (vp² − vs²)) > −1  ⇔  vp > 2 vs / √3; ν < 1/2 holds for every finite vp > vs.
  const double vp_min = 2.0 * vs / std::sqrt(3.0);
  const double vp = table.number("p_wave_speed", Range::positive(), "m/s");
  if (!(vp > vp_min)) {
    throw table.error("p_wave_speed", "expected p_wave_speed > 2 s_wave_speed / sqrt(3) = " + format_number(vp_min) +
                                          " m/s (Poisson's ratio > -1), got " + format_number(vp) + " m/s");
  }
  return Material::from_wave_speeds(density, vp, vs);
}

namespace {

// [material.grid]: file (relative to the configuration file's directory), read and checked here so that a bad
// grid is reported at the key.
MaterialGridSource parse_grid(ConfigTable table) {
  MaterialGridSource source;
  source.file = table.string("file");
  if (source.file.empty()) throw table.error("file", "expected the path of an HDF5 material grid (docs/SEM.md)");
  const std::filesystem::path file(source.file);
  const std::string path = file.is_absolute()
                               ? file.string()
                               : (std::filesystem::path(table.file()).parent_path() / file).lexically_normal().string();
  source.origin = table.location_of("file") + ": key '" + table.path() + ".file' = \"" + source.file + "\"";
  table.finish();
  try {
    source.grid = std::make_shared<const MaterialGrid>(read_material_grid(path));
  } catch (const Error& error) {
    throw table.error("file", error.what());
  }
  return source;
}

// The keys of one material (parse_material_keys), for refusing them where the grid is the background.
const char* const kMaterialKeys[] = {"density", "young_modulus", "poisson_ratio", "p_wave_speed", "s_wave_speed"};

}  // namespace

MaterialModel parse_material_model(ConfigTable table, const std::string& origin) {
  MaterialModel model;
  if (table.has("grid")) {
    for (const char* key : kMaterialKeys) {
      if (table.has(key)) {
        throw table.error(key, "with [" + (table.path().empty() ? std::string() : table.path() + ".") +
                                   "grid] the grid is the background: remove the background's own material keys (the "
                                   "regions keep theirs)");
      }
    }
    model = MaterialModel(parse_grid(table.table("grid")), origin);
  } else {
    model = MaterialModel(parse_material_keys(table), origin);
  }
  std::vector<ConfigTable> regions = table.table_array("regions", false);
  for (std::size_t k = 0; k < regions.size(); ++k) {
    ConfigTable& entry = regions[k];
    MaterialRegion region;
    region.name = entry.string_or("name", "regions[" + std::to_string(k) + "]");
    region.origin = entry.location_of() + " [" + (table.path().empty() ? "" : table.path() + ".") + "regions] '" +
                    region.name + "'";
    if (entry.has("zmin")) region.zmin = entry.number("zmin", Range::any(), "m");
    if (entry.has("zmax")) region.zmax = entry.number("zmax", Range::any(), "m");
    if (entry.has("vertices")) region.polygon = parse_vertices(entry);
    if (entry.has("physical_surface")) {
      region.physical_surface = entry.string("physical_surface");
      if (region.physical_surface.empty()) {
        throw entry.error("physical_surface", "expected the name (or the tag) of a 2-D physical group of the [mesh] "
                                              "Gmsh file");
      }
      region.physical_surface_origin = entry.location_of("physical_surface") + ": key '" + entry.path() +
                                       ".physical_surface' = \"" + region.physical_surface + "\"";
      for (const char* geometry : {"zmin", "zmax", "vertices"}) {
        if (entry.has(geometry)) {
          throw entry.error("physical_surface", std::string("a region is a Gmsh physical surface or a shape, not both: "
                                                            "remove '") + geometry + "' or 'physical_surface'");
        }
      }
    }
    region.material = parse_material_keys(entry);
    entry.finish();
    const std::string key = region.is_physical_surface() ? "physical_surface"
                            : !region.polygon.empty()     ? "vertices"
                                                          : (region.zmax ? "zmax" : "zmin");
    try {
      model.add_region(std::move(region));
    } catch (const Error& error) {
      throw entry.error(key, error.what());
    }
  }
  table.finish();
  return model;
}

std::string to_toml(const MaterialModel& model) {
  std::ostringstream out;
  if (model.has_grid()) {
    const MaterialGrid& grid = model.grid();
    const auto box = grid.bounding_box();
    out << "[material]\n\n[material.grid]\nfile = \"" << std::filesystem::absolute(grid.source()).string()
        << "\"  # as written: " << model.grid_source().file << "; " << grid.n_x() << " x " << grid.n_z()
        << " nodes, x in [" << format_number(box[0]) << ", " << format_number(box[1]) << "], z in ["
        << format_number(box[2]) << ", " << format_number(box[3]) << "] m\n";
  } else {
    out << to_toml(model.background());
  }
  for (const MaterialRegion& region : model.regions()) {
    const Material& m = region.material;
    out << "\n[[material.regions]]\n"
        << "name = \"" << region.name << "\"\n";
    if (region.is_physical_surface()) out << "physical_surface = \"" << region.physical_surface << "\"\n";
    if (region.zmin) out << "zmin = " << format_number(*region.zmin) << "  # m\n";
    if (region.zmax) out << "zmax = " << format_number(*region.zmax) << "  # m\n";
    out << "density = " << format_number(m.density) << "  # kg/m^3\n"
        << "young_modulus = " << format_number(m.young_modulus) << "  # Pa\n"
        << "poisson_ratio = " << format_number(m.poisson_ratio) << "\n"
        << "# derived: vp = " << format_number(m.p_wave_speed) << " m/s, vs = " << format_number(m.s_wave_speed)
        << " m/s\n";
    for (const auto& v : region.polygon) {
      out << "[[material.regions.vertices]]\nx = " << format_number(v[0]) << "\nz = " << format_number(v[1]) << "\n";
    }
  }
  return out.str();
}

}  // namespace cosim
