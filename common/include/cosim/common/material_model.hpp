#pragma once
// A medium that varies in space: a background material and regions with their own materials, each region a
// horizontal layer, a convex polygon or (SEM on a Gmsh mesh only) a Gmsh physical surface. Later regions override
// earlier ones where they overlap, so a basin can sit inside a layer:
//
//   [material]                  # the background: wherever no region applies
//   density = 2200.0            # kg/m^3
//   young_modulus = 18.8e9      # Pa   (or p_wave_speed and s_wave_speed, m/s)
//   poisson_ratio = 0.25
//
//   [[material.regions]]        # a layer: zmin <= z <= zmax (either bound may be left out: unbounded)
//   name = "sediments"
//   zmin = -300.0               # m
//   zmax = 0.0
//   density = 2000.0
//   p_wave_speed = 2400.0       # m/s
//   s_wave_speed = 1385.6406
//
//   [[material.regions]]        # a convex polygon (either orientation), its boundary included
//   name = "basin"
//   density = 1800.0
//   young_modulus = 2.0e9
//   poisson_ratio = 0.3
//   [[material.regions.vertices]]
//   x = -500.0
//   z = 0.0
//   ...
//
//   [[material.regions]]        # the elements of a 2-D physical group of the [mesh] Gmsh file
//   name = "basin"
//   physical_surface = "basin"  # its name, or its tag as a string ("3")
//   density = 1800.0
//   ...
//
// The background may instead be a gridded model (material_grid.hpp; docs/SEM.md, "Gridded media"):
//
//   [material]                  # no material keys of its own: the grid is the background
//   [material.grid]
//   file = "model.h5"           # HDF5, relative to the configuration file's directory
//
// with regions over it as above. The grid must cover the whole SEM mesh (checked by the SEM, which evaluates it at
// every GLL point; a region still overrides it element by element).
//
// Each material is (density, young_modulus, poisson_ratio) or (density, p_wave_speed, s_wave_speed), checked to
// be physical (ρ > 0, E > 0, −1 < ν < 0.5; vs > 0 and vp > 2 vs/√3) with the file, line and key in the message.
// The SEM gives each element the material at its centre (sem_model.cpp), as SPECFEM assigns materials per
// element: a region boundary that cuts elements becomes a staircase of element edges, and the SEM's log says
// how many elements it cuts. A physical surface is a set of elements: it needs the mesh, so only the SEM on a
// Gmsh mesh resolves it (sem_config.cpp checks the name against the file); at(), origin_at() and region_at(),
// which answer from (x, z) alone, refuse a model that has one. The DEM refuses physical surfaces and grids.

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cosim/common/material.hpp"
#include "cosim/common/material_grid.hpp"

namespace cosim {

class ConfigTable;

struct MaterialRegion {
  std::string name;    ///< the user's name, or "regions[k]"
  std::string origin;  ///< "file:line:column [material.regions] 'name'", for messages
  /// A layer (polygon empty): the bounds in z, m; nullopt is unbounded.
  std::optional<double> zmin, zmax;
  /// Or a convex polygon (at least 3 vertices, counter-clockwise once parsed), m.
  std::vector<std::array<double, 2>> polygon;
  /// Or a Gmsh physical surface (a 2-D physical group of the [mesh] file), by its name or its tag as text;
  /// empty for a layer or a polygon.
  std::string physical_surface;
  /// "file:line:column: key 'material.regions[k].physical_surface' = \"name\"", for the SEM's messages.
  std::string physical_surface_origin;
  Material material;

  [[nodiscard]] bool is_physical_surface() const { return !physical_surface.empty(); }
  /// Whether (x, z) lies in the region, its boundary included to `tolerance` (m). A layer or a polygon only
  /// (a physical surface is a set of elements: an Error).
  [[nodiscard]] bool contains(double x, double z, double tolerance = 0.0) const;
  /// "the layer -300 <= z <= 0 m", "the polygon (x, z) = (..), .. m" or "the Gmsh physical surface 'basin'".
  [[nodiscard]] std::string describe() const;
};

/// [material.grid]: the gridded background and where it is configured.
struct MaterialGridSource {
  std::string file;    ///< as written in the configuration
  std::string origin;  ///< "file:line:column: key 'material.grid.file' = \"model.h5\"", for messages
  std::shared_ptr<const MaterialGrid> grid;  ///< read and checked while parsing (its source() is the resolved path)
};

class MaterialModel {
 public:
  MaterialModel() = default;
  MaterialModel(Material background, std::string background_origin);
  /// A gridded background: the grid wherever no region applies.
  MaterialModel(MaterialGridSource grid, std::string background_origin);

  /// Appends a region (it overrides the background and the regions before it); validates its geometry (an
  /// Error saying what is wrong: the parser adds the file, line and key).
  void add_region(MaterialRegion region);

  /// The index of the region that decides the material at (x, z) (the last one containing it), −1 for the
  /// background. An Error for a model with a physical-surface region (which needs the mesh).
  [[nodiscard]] int region_at(double x, double z) const;
  /// The material at (x, z): the region's, or the background (the grid's bilinear value there, which must lie
  /// in the grid). The same precondition as region_at().
  [[nodiscard]] Material at(double x, double z) const;
  /// Where the material at (x, z) is configured ("file:line:column [material]", the grid's key or the region's
  /// origin). The same precondition as region_at().
  [[nodiscard]] const std::string& origin_at(double x, double z) const;

  /// One material everywhere: no region and no grid.
  [[nodiscard]] bool is_homogeneous() const { return regions_.empty() && !grid_.grid; }
  /// The background's constant material; an Error with a gridded background (ask has_grid() first).
  [[nodiscard]] const Material& background() const;
  [[nodiscard]] const std::string& background_origin() const { return background_origin_; }
  [[nodiscard]] bool has_grid() const { return static_cast<bool>(grid_.grid); }
  /// The gridded background (has_grid()); an Error otherwise.
  [[nodiscard]] const MaterialGrid& grid() const;
  [[nodiscard]] const MaterialGridSource& grid_source() const { return grid_; }
  [[nodiscard]] const std::vector<MaterialRegion>& regions() const { return regions_; }
  [[nodiscard]] bool has_physical_surfaces() const;
  /// The largest vp of the background (the grid's largest node value) and every region, m/s.
  [[nodiscard]] double max_p_wave_speed() const;

 private:
  void require_geometric(const char* what) const;

  Material background_;
  MaterialGridSource grid_;  ///< grid_.grid set: the background is the grid and background_ is unused
  std::string background_origin_;
  std::vector<MaterialRegion> regions_;
};

/// One material from a table holding density and either (young_modulus, poisson_ratio) or (p_wave_speed,
/// s_wave_speed); other keys of the table are left to the caller (no finish()). Errors name file, line and key.
Material parse_material_keys(ConfigTable& table);

/// [material] with its optional [material.grid] and [[material.regions]]: the whole table is read and finished
/// (the grid file read and checked, its errors at the key 'material.grid.file'). `origin` is where [material]
/// sits, for messages ("file:line:column [sem.material]").
MaterialModel parse_material_model(ConfigTable table, const std::string& origin);

/// The model as TOML ([material], its [material.grid] with the file's absolute path, and its
/// [[material.regions]]), for resolved configurations.
std::string to_toml(const MaterialModel& model);

}  // namespace cosim
