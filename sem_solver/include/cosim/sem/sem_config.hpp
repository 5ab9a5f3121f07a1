#pragma once
// Configuration of a standalone SEM run, parsed once from TOML into an immutable struct.
//
//   [mesh]                        # built-in structured mesher for a rectangle
//   xmin = -2000.0                # m
//   xmax = 2000.0
//   zmin = -2000.0
//   zmax = 0.0                    # free surface at z = 0 (z up)
//   element_size = 20.0           # m; (xmax-xmin) and (zmax-zmin) must be multiples of it
//   degree = 4                    # GLL polynomial degree, 1..10
//   absorbing = ["left", "right", "bottom"]   # Stacey edges; the others are free
//
// or a Gmsh mesh (gmsh_mesh.hpp: the keys, what is supported and checked):
//   [mesh]
//   type = "gmsh"                 # default "structured" (the keys above)
//   file = "topography.msh"       # MSH 4.1, ASCII or binary, relative to this file
//   degree = 4
//   absorbing = ["absorbing"]     # physical curves with Stacey edges
//   free_surface = ["free_surface"]
//
// plus [material] with its optional layers, polygons and Gmsh physical surfaces, or a gridded background
// [material.grid] (common/include/cosim/common/material_model.hpp, material_grid.hpp), and the shared [source]
// (optional), [time], [[receivers]], [output] tables (common/include/cosim/common/problem_config.hpp). A region by
// physical_surface needs [mesh] type = "gmsh" and must name a 2-D physical group of its file (checked here).

#include <optional>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/material_model.hpp"
#include "cosim/common/problem_config.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/sem/gmsh_mesh.hpp"

namespace cosim::sem {

struct RectangleMeshConfig {
  double xmin = 0.0, xmax = 0.0, zmin = 0.0, zmax = 0.0;  ///< m
  int n_elements_x = 0;
  int n_elements_z = 0;
  int degree = 4;
  std::vector<std::string> absorbing;  ///< subset of {"left", "right", "bottom", "top"}
};

struct SemConfig {
  std::string source_file;         ///< where it was read from (for messages and provenance)
  std::string text;                ///< the configuration text as read
  /// [material]: the background (one material or [material.grid]) and its [[material.regions]]
  /// (material_model.hpp); each element in a region takes the region's material, the others the background's
  /// (a grid's at every GLL point: sem_model.hpp).
  MaterialModel material;
  RectangleMeshConfig mesh;  ///< the structured mesh; with gmsh_mesh set, only its degree is meaningful
  std::optional<GmshMeshConfig> gmsh_mesh;  ///< [mesh] type = "gmsh"
  std::optional<PointSource> source;
  std::vector<Receiver> receivers;
  TimeConfig time;
  OutputConfig output;
  SnapshotConfig snapshots;  ///< [snapshots] every = K: displacement and velocity fields (HDF5 + XDMF)
  /// Coupled runs only ([NAME.coupling] role): point_receiver (default: the SEM around the patch P of
  /// [coupling.overlap], with a hole, interpolating at the owner's points) or point_owner (the SEM is the patch
  /// itself: α2-weighted, its GLL points on Γ1 ∪ Γ2 carry the multipliers; docs/COUPLING.md).
  protocol::Role coupling_role = protocol::Role::point_receiver;
};

/// Parses and validates a whole SEM configuration; unknown tables or keys are errors.
SemConfig parse_sem_config(const ConfigDocument& document);
SemConfig load_sem_config(const std::string& file);
/// The SEM's section `[section]` of a coupled configuration (common/coupling_config.hpp): the same tables as a
/// standalone file except [time], which belongs to the coupler, plus an optional
///   [section.coupling]
///   role = "point_receiver"      # or "point_owner": this SEM is the patch P of [coupling.overlap]
/// A point owner must be the one named by [coupling.participants] point_owner (and the point owner must say
/// role = "point_owner"), its mesh must be exactly P and have no absorbing edge (P's edges are coupled or free).
SemConfig parse_sem_section(const ConfigDocument& document, const std::string& section);

/// The resolved configuration as TOML (defaults filled in, the time step actually used, derived values as
/// comments); parse_sem_config() of it gives the same run.
std::string to_toml(const SemConfig& config, double time_step);

}  // namespace cosim::sem
