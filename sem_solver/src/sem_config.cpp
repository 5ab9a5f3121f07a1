#include "cosim/sem/sem_config.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <utility>

#include "cosim/runtime/coupling_config.hpp"

namespace cosim::sem {

namespace {

int divide_exactly(ConfigTable& table, double length, double element_size, const std::string& what) {
  const double ratio = length / element_size;
  const double rounded = std::round(ratio);
  if (rounded < 1.0 || std::abs(ratio - rounded) > 1e-9 * std::max(1.0, ratio)) {
    throw table.error("element_size", "expected a divisor of the " + what + " extent " +
                                          format_number(length) + " m (gives " + format_number(ratio) +
                                          " elements)");
  }
  if (rounded > 1e6) throw table.error("element_size", "gives more than 1e6 elements along " + what);
  return static_cast<int>(rounded);
}

RectangleMeshConfig parse_mesh(ConfigTable table, std::optional<GmshMeshConfig>& gmsh) {
  RectangleMeshConfig mesh;
  if (table.choice_or("type", "structured", {"structured", "gmsh"}) == "gmsh") {
    gmsh = parse_gmsh_mesh_config(table);
    mesh.degree = gmsh->degree;
    return mesh;
  }
  mesh.xmin = table.number("xmin", Range::any(), "m");
  mesh.xmax = table.number("xmax", Range::any(), "m");
  mesh.zmin = table.number("zmin", Range::any(), "m");
  mesh.zmax = table.number("zmax", Range::any(), "m");
  if (!(mesh.xmax > mesh.xmin)) throw table.error("xmax", "expected xmax > xmin = " + format_number(mesh.xmin));
  if (!(mesh.zmax > mesh.zmin)) throw table.error("zmax", "expected zmax > zmin = " + format_number(mesh.zmin));
  const double element_size = table.number("element_size", Range::positive(), "m");
  mesh.n_elements_x = divide_exactly(table, mesh.xmax - mesh.xmin, element_size, "x");
  mesh.n_elements_z = divide_exactly(table, mesh.zmax - mesh.zmin, element_size, "z");
  mesh.degree = static_cast<int>(table.integer_or("degree", 4, 1, 10));
  mesh.absorbing = table.string_array_or("absorbing", {"left", "right", "bottom"}, {"left", "right", "bottom", "top"});
  table.finish();
  return mesh;
}

// Every [[material.regions]] physical_surface names a 2-D physical group of the Gmsh mesh (SemModel then gives its
// elements the region's material).
void check_physical_surfaces(const SemConfig& config) {
  for (const MaterialRegion& region : config.material.regions()) {
    if (!region.is_physical_surface()) continue;
    if (!config.gmsh_mesh) {
      throw ConfigError(region.physical_surface_origin + ": a region given by a Gmsh physical surface needs a Gmsh "
                        "mesh ([mesh] type = \"gmsh\"); the built-in structured mesh has no physical groups: give the "
                        "region as a layer (zmin, zmax) or a polygon ([[material.regions.vertices]])");
    }
    const GmshMesh& mesh = *config.gmsh_mesh->mesh;
    if (find_physical_surface(mesh, region.physical_surface) < 0) {
      throw ConfigError(region.physical_surface_origin + ": not a physical surface (2-D physical group) of " +
                        config.gmsh_mesh->path + "; " + describe_physical_groups(mesh));
    }
  }
}

}  // namespace

namespace {

SemConfig parse_tables(ConfigTable& root, const ConfigDocument& document, bool standalone) {
  // standalone: a whole sem_solver file; otherwise the SEM's section of a coupled file.
  SemConfig config;
  config.source_file = document.file();
  config.text = document.text();
  const std::string material_origin =
      root.table("material").location_of() + " [" + (root.path().empty() ? "" : root.path() + ".") + "material]";
  config.material = parse_material_model(root.table("material"), material_origin);
  config.mesh = parse_mesh(root.table("mesh"), config.gmsh_mesh);
  check_physical_surfaces(config);
  if (auto source_table = root.optional_table("source")) config.source = parse_source(std::move(*source_table));
  config.receivers = parse_receivers(root.table_array("receivers", false));
  if (standalone) config.time = parse_time(root.table("time"));
  config.output = parse_output(root.optional_table("output"));
  config.snapshots = parse_snapshots(root.optional_table("snapshots"));
  if (!standalone) {
    if (auto coupling = root.optional_table("coupling")) {
      const std::string role = coupling->choice_or("role", "point_receiver", {"point_receiver", "point_owner"});
      config.coupling_role = role == "point_owner" ? protocol::Role::point_owner : protocol::Role::point_receiver;
      coupling->finish();
    }
  }
  root.finish();
  return config;
}

// The role against [coupling.participants] and, for the patch (point owner), the mesh against P.
void check_coupling_role(ConfigTable& section, const SemConfig& config, const CouplingConfig& coupling,
                         const std::string& name) {
  const bool named_owner = coupling.point_owner == name;
  const bool is_owner = config.coupling_role == protocol::Role::point_owner;
  if (is_owner && !named_owner) {
    throw section.table("coupling").error("role", "[coupling.participants] point_owner = \"" + coupling.point_owner +
                                                      "\", not '" + name + "': the two must agree");
  }
  if (named_owner && !is_owner) {
    throw section.error("", "[coupling.participants] point_owner = \"" + name +
                                "\" names this SEM: make it the patch with [" + name +
                                ".coupling] role = \"point_owner\"");
  }
  if (!is_owner) return;
  ConfigTable mesh = section.table("mesh");
  if (config.gmsh_mesh) {
    throw mesh.error("type", "a point-owner SEM is the patch P of [coupling.overlap] on the structured mesher's box; "
                             "use type = \"structured\" (a Gmsh mesh can be the SEM around the patch)");
  }
  const RectangleMeshConfig& m = config.mesh;
  const PartitionOfUnity& patch = coupling.overlap;
  if (!patch.is_rectangle()) {
    throw section.error("", "a point-owner SEM is the patch P of [coupling.overlap], which must then be a rectangle "
                            "(the structured mesher's box); " + patch.describe() + " is not");
  }
  const auto box = patch.bounding_box();
  const double tolerance = 1e-9 * std::max(m.xmax - m.xmin, m.zmax - m.zmin);
  const std::pair<const char*, std::pair<double, double>> bounds[] = {
      {"xmin", {m.xmin, box[0]}}, {"xmax", {m.xmax, box[1]}}, {"zmin", {m.zmin, box[2]}}, {"zmax", {m.zmax, box[3]}}};
  for (const auto& [key, values] : bounds) {
    if (std::abs(values.first - values.second) > tolerance) {
      throw mesh.error(key, std::string("a point-owner SEM is the patch P of [coupling.overlap]: expected ") + key +
                                " = " + format_number(values.second) + " m");
    }
  }
  if (!m.absorbing.empty()) {
    throw mesh.error("absorbing", "a point-owner SEM has no absorbing edge (the patch's edges are coupled to the "
                                  "other model, or free): set absorbing = []");
  }
}

}  // namespace

SemConfig parse_sem_config(const ConfigDocument& document) {
  ConfigTable root = document.root();
  return parse_tables(root, document, true);
}

SemConfig parse_sem_section(const ConfigDocument& document, const std::string& section) {
  ConfigTable root = document.root();
  const CouplingConfig coupling = parse_coupling(root.table("coupling"), document);
  ConfigTable table = root.table(section);
  SemConfig config = parse_tables(table, document, false);
  check_coupling_role(table, config, coupling, section);
  // The coupler owns the clock: the duration is the coupling's (dt comes with RunSettings).
  config.time.duration = coupling.duration;
  return config;
}

SemConfig load_sem_config(const std::string& file) { return parse_sem_config(*ConfigDocument::parse_file(file)); }

std::string to_toml(const SemConfig& config, double time_step) {
  std::ostringstream out;
  const RectangleMeshConfig& m = config.mesh;
  out << "# resolved configuration of " << config.source_file << "\n" << to_toml(config.material) << "\n[mesh]\n";
  if (config.gmsh_mesh) {
    const GmshMeshConfig& g = *config.gmsh_mesh;
    auto list = [&](const std::vector<std::string>& names) {
      std::string text;
      for (std::size_t i = 0; i < names.size(); ++i) text += (i > 0 ? ", \"" : "\"") + names[i] + '"';
      return "[" + text + "]";
    };
    out << "type = \"gmsh\"\nfile = \"" << std::filesystem::absolute(g.path).string() << "\"  # as written: " << g.file
        << "; " << g.mesh->mesh.n_elements() << " quadrangles of order " << g.mesh->order << ", "
        << (g.mesh->binary ? "binary" : "ASCII") << "\ndegree = " << g.degree << "\nabsorbing = "
        << list(g.groups.absorbing) << "\nfree_surface = " << list(g.groups.free_surface) << "\n\n";
  } else {
    out << "xmin = " << format_number(m.xmin) << "\nxmax = " << format_number(m.xmax) << "\nzmin = "
        << format_number(m.zmin) << "\nzmax = " << format_number(m.zmax) << "\n"
        << "element_size = " << format_number((m.xmax - m.xmin) / m.n_elements_x) << "  # m: " << m.n_elements_x
        << " x " << m.n_elements_z << " elements\n"
        << "degree = " << m.degree << "\nabsorbing = [";
    for (std::size_t i = 0; i < m.absorbing.size(); ++i) out << (i > 0 ? ", " : "") << '"' << m.absorbing[i] << '"';
    out << "]\n\n";
  }
  if (config.source) out << to_toml(*config.source) << "\n";
  out << to_toml(config.time, time_step) << "\n" << to_toml(config.output) << "\n";
  if (config.snapshots.every > 0) out << "[snapshots]\nevery = " << config.snapshots.every << "\n\n";
  out << to_toml(config.receivers);
  return out.str();
}

}  // namespace cosim::sem
