#include "cosim/dem/dem_config.hpp"

#include <cmath>
#include <limits>

#include "cosim/common/error.hpp"
#include "cosim/dem/fracture.hpp"

namespace cosim::dem {

namespace {

std::vector<Vec2> parse_region(ConfigTable table) {
  const std::string type = table.choice("type", {"rectangle", "polygon"});
  std::vector<Vec2> vertices;
  if (type == "rectangle") {
    const auto [xmin, xmax, zmin, zmax] = parse_box(table);
    vertices = {{xmin, zmin}, {xmax, zmin}, {xmax, zmax}, {xmin, zmax}};
  } else {
    for (const auto& [x, z] : parse_vertices(table)) vertices.push_back({x, z});
    try {
      const ConvexRegion check(vertices);
      vertices = check.vertices();
    } catch (const Error& error) {
      throw table.error("vertices", error.what());
    }
  }
  table.finish();
  return vertices;
}

CalibrationConfig parse_calibration(std::optional<ConfigTable> table) {
  CalibrationConfig calibration;
  if (!table) return calibration;
  const std::string mode = table->choice_or("mode", "auto", {"auto", "given"});
  calibration.mode = mode == "auto" ? CalibrationMode::automatic : CalibrationMode::given;
  if (calibration.mode == CalibrationMode::given) {
    calibration.normal_modulus_factor = table->number("normal_modulus_factor", Range::positive());
    calibration.shear_ratio = table->number("shear_ratio", Range::closed(0.0, 1.0));
  }
  calibration.tolerance = table->number_or("tolerance", 0.03, Range{0.0, 0.5, false, true});
  calibration.sample_size = table->number_or("sample_size", 60.0, Range::closed(8.0, 400.0), "spacings");
  const std::string sample = table->choice_or("sample", "periodic", {"periodic", "bounded"});
  calibration.sample = sample == "periodic" ? CalibrationSample::periodic : CalibrationSample::bounded;
  table->finish();
  return calibration;
}

// `standalone`: [packing.region] is required; in a coupled run it may be left out (the DEM is then the patch of
// [coupling.overlap]; when given, the participant checks that it is that patch).
PackingConfig parse_packing(ConfigTable table, bool standalone) {
  PackingConfig packing;
  const std::string type = table.choice("type", {"triangular_lattice", "voronoi"});
  packing.type = type == "voronoi" ? PackingType::voronoi : PackingType::triangular_lattice;
  packing.spacing = table.number("spacing", Range::positive(), "m");
  if (standalone || table.has("region")) {
    ConfigTable region = table.table("region");
    packing.region_origin = region.location_of();
    packing.region = parse_region(std::move(region));
  } else {
    (void)table.optional_table("region");
  }
  if (packing.type == PackingType::triangular_lattice) {
    if (table.has("origin")) {
      const std::vector<double> origin = table.number_array("origin", 2, Range::any());
      packing.origin = Vec2{origin[0], origin[1]};
    }
    packing.surface_mass_correction =
        table.number_or("surface_mass_correction", kLatticeSurfaceMassExcess, Range{0.0, 1.0, true, false});
  } else {
    if (table.has("surface_mass_correction")) {
      throw table.error("surface_mass_correction",
                        "applies to type = \"triangular_lattice\" only (its value is derived from the lattice's "
                        "Rayleigh dispersion, docs/DEM.md); remove it for a Voronoi packing");
    }
    const std::string seeding =
        table.choice_or("seeding", "perturbed_lattice", {"perturbed_lattice", "poisson_disk", "given"});
    packing.seeds.process = seeding == "poisson_disk" ? SeedProcess::poisson_disk : SeedProcess::perturbed_lattice;
    packing.seeds.spacing = packing.spacing;
    if (seeding == "given") {
      // Explicit particle centres; the link law is verified on a perturbed-lattice sample of the same spacing.
      for (ConfigTable& particle : table.table_array("particles", true)) {
        packing.given_seeds.push_back({particle.number("x", Range::any(), "m"), particle.number("z", Range::any(), "m")});
        particle.finish();
      }
    } else if (packing.seeds.process == SeedProcess::perturbed_lattice) {
      packing.seeds.perturbation = table.number_or("perturbation", 0.25, Range{0.0, 0.5, true, false});
    } else {
      packing.seeds.min_distance = table.number_or("min_distance", 0.85, Range{0.0, 1.0, false, true});
    }
    packing.seeds.seed = static_cast<std::uint64_t>(table.integer_or("seed", 1, 0, std::numeric_limits<std::int64_t>::max()));
    const std::string inertia = table.choice_or("rotational_inertia", "balanced", {"balanced", "cell"});
    packing.rotational_inertia = inertia == "balanced" ? RotationalInertia::balanced : RotationalInertia::cell;
    packing.calibration = parse_calibration(table.optional_table("calibration"));
  }
  table.finish();
  return packing;
}

BreakingThresholds parse_breaking(std::optional<ConfigTable> table, const PackingConfig& packing,
                                  const Material& material, std::optional<MacroscopicStrength>& macroscopic) {
  BreakingThresholds breaking;
  if (!table) return breaking;
  const std::string law = table->choice_or("law", "brittle", {"brittle", "linear_softening", "mohr_coulomb"});
  if (law == "brittle") {
    breaking.normal_strain = table->number("normal_strain", Range::positive());
    if (packing.type == PackingType::voronoi) {
      breaking.shear_strain = table->number_or("shear_strain", std::numeric_limits<double>::infinity(), Range::positive());
    }
  } else if (law == "mohr_coulomb") {
    if (packing.type != PackingType::voronoi) {
      throw table->error("law", "the Mohr-Coulomb envelope acts on the shear force of normal and shear links, the "
                                "Voronoi packing's; the triangular lattice's central links fail by law = "
                                "\"brittle\" (normal_strain) or \"linear_softening\"");
    }
    const std::string strength = table->choice_or("strength", "links", {"links", "macroscopic"});
    breaking.cohesion = table->number("cohesion", Range::positive(), "Pa");
    const double angle = table->number("friction_angle", Range{0.0, 90.0, true, false}, "degrees");
    breaking.friction_tangent = std::tan(angle * M_PI / 180.0);
    if (strength == "links") {
      breaking.tensile_stress = table->number("tensile_strength", Range::positive(), "Pa");
    } else {
      if (table->has("tensile_strength")) {
        throw table->error("tensile_strength", "with strength = \"macroscopic\" the links' tensile strength is not "
                                               "given: it sits at their envelope's apex c / tan(phi) (remove the key, "
                                               "or give the links' strengths with strength = \"links\")");
      }
      MacroscopicStrength target;
      target.cohesion = breaking.cohesion;
      target.friction_angle = angle;
      target.sample_size = table->number_or("sample_size", 20.0, Range::closed(10.0, 60.0), "spacings");
      target.tolerance = table->number_or("tolerance", 0.05, Range{0.0, 0.5, false, true});
      target.origin = table->location_of("cohesion") + " [" + table->path() + "]";
      macroscopic = target;
      // Until the calibration replaces them: the macroscopic values as the links' (enabled, never used to run).
      breaking.tensile_stress = angle > 0.0 ? breaking.cohesion / breaking.friction_tangent : 1e3 * breaking.cohesion;
    }
  } else {
    const double strength = table->number("tensile_strength", Range::positive(), "Pa");
    const double energy = table->number("fracture_energy", Range::positive(), "J/m^2");
    try {
      breaking = packing.type == PackingType::triangular_lattice
                     ? lattice_linear_softening(strength, energy, packing.spacing, material)
                     : voronoi_linear_softening(strength, energy);
    } catch (const Error& error) {
      throw table->error("fracture_energy", error.what());
    }
  }
  table->finish();
  return breaking;
}

std::optional<ContactConfig> parse_contact(std::optional<ConfigTable> table) {
  if (!table) return std::nullopt;
  ContactConfig contact;
  contact.friction = table->number("friction", Range::non_negative());
  contact.normal_stiffness = table->number_or("normal_stiffness", 0.0, Range::positive(), "Pa");
  contact.tangential_ratio = table->number_or("tangential_ratio", 0.0, Range::positive());
  contact.skin = table->number_or("skin", 0.0, Range::positive(), "m");
  table->finish();
  return contact;
}

}  // namespace

namespace {

// The lattice's central springs k = 4μ s/l give λ = μ, ν = 1/4 exactly (docs/DEM.md): any other ν would be
// silently replaced. Regions: the lattice only, elastic for now (the Voronoi calibration, the link strengths and
// the contact law are per material and not yet per region).
void check_materials(const DemConfig& config) {
  auto check_lattice_ratio = [&](const Material& material, const std::string& origin) {
    if (config.packing.type != PackingType::triangular_lattice) return;
    if (std::abs(material.poisson_ratio - 0.25) > 1e-6) {
      throw Error(origin + ": Poisson's ratio " + format_number(material.poisson_ratio) +
                  ": a triangular lattice's central springs give nu = 1/4 exactly (lambda = mu); use "
                  "[" + config.table_prefix + "packing] type = \"voronoi\", calibrated to the material, for another nu");
    }
  };
  check_lattice_ratio(config.material, config.material_origin);
  for (const MaterialRegion& region : config.material_regions) check_lattice_ratio(region.material, region.origin);
  if (config.material_regions.empty()) return;
  const std::string first = config.material_regions.front().origin;
  if (config.packing.type != PackingType::triangular_lattice) {
    throw Error(first + ": material regions need [" + config.table_prefix + "packing] type = \"triangular_lattice\" "
                "(a Voronoi packing's link law is calibrated to one material)");
  }
  if (config.breaking.enabled()) {
    throw Error(first + ": material regions with [" + config.table_prefix + "breaking]: not supported yet (the link "
                "strengths are per material); remove [" + config.table_prefix + "breaking] or the regions");
  }
  if (config.contact) {
    throw Error(first + ": material regions with [" + config.table_prefix + "contact]: not supported yet (the contact "
                "law is per material); remove [" + config.table_prefix + "contact] or the regions");
  }
}

DemConfig parse_tables(ConfigTable& root, const ConfigDocument& document, bool standalone) {
  DemConfig config;
  config.source_file = document.file();
  config.text = document.text();
  config.table_prefix = root.path().empty() ? "" : root.path() + ".";
  config.material_origin = root.table("material").location_of() + " [" + config.table_prefix + "material]";
  const MaterialModel materials = parse_material_model(root.table("material"), config.material_origin);
  // What the DEM cannot model yet, refused before anything reads the background: a gridded medium (the lattice's
  // particles could sample it, but the link laws, the lattice's Poisson-ratio check and the time step are per
  // material) and Gmsh physical surfaces (the DEM has no Gmsh mesh).
  if (materials.has_grid()) {
    throw Error(materials.grid_source().origin + ": [" + config.table_prefix + "material.grid] is not supported by "
                "the DEM (a gridded medium is the SEM's only): give the DEM its [" + config.table_prefix + "material] "
                "and [[" + config.table_prefix + "material.regions]] (layers, polygons)");
  }
  for (const MaterialRegion& region : materials.regions()) {
    if (region.is_physical_surface()) {
      throw Error(region.physical_surface_origin + ": the DEM has no Gmsh mesh, so a region cannot be a physical "
                  "surface there: give the DEM's region as a layer (zmin, zmax) or a polygon "
                  "([[material.regions.vertices]])");
    }
  }
  config.material = materials.background();
  config.material_regions = materials.regions();
  config.packing = parse_packing(root.table("packing"), standalone);
  config.breaking = parse_breaking(root.optional_table("breaking"), config.packing, config.material,
                                   config.macroscopic_strength);
  config.contact = parse_contact(root.optional_table("contact"));
  check_materials(config);
  if (auto source_table = root.optional_table("source")) config.source = parse_source(std::move(*source_table));
  config.receivers = parse_receivers(root.table_array("receivers", false));
  if (standalone) config.time = parse_time(root.table("time"));
  config.output = parse_output(root.optional_table("output"));
  config.snapshots = parse_snapshots(root.optional_table("snapshots"));
  root.finish();
  return config;
}

}  // namespace

DemConfig parse_dem_config(const ConfigDocument& document) {
  ConfigTable root = document.root();
  return parse_tables(root, document, true);
}

DemConfig parse_dem_section(const ConfigDocument& document, const std::string& section) {
  ConfigTable root = document.root();
  ConfigTable table = root.table(section);
  DemConfig config = parse_tables(table, document, false);
  ConfigTable coupling = root.table("coupling");  // the coupler owns the clock
  config.time.duration = coupling.number("duration", Range::positive(), "s");
  return config;
}

DemConfig load_dem_config(const std::string& file) { return parse_dem_config(*ConfigDocument::parse_file(file)); }

MaterialModel material_model(const DemConfig& config) {
  MaterialModel model(config.material, config.material_origin);
  for (const MaterialRegion& region : config.material_regions) model.add_region(region);
  return model;
}

Material fastest_material(const DemConfig& config) {
  Material fastest = config.material;
  for (const MaterialRegion& region : config.material_regions) {
    if (region.material.p_wave_speed > fastest.p_wave_speed) fastest = region.material;
  }
  return fastest;
}

}  // namespace cosim::dem
