#pragma once
// Reader of Gmsh MSH 4.1 quadrilateral meshes (ASCII and binary) for the SEM, and the [mesh] type = "gmsh"
// configuration keys.
//
// Supported: 2-D meshes in the plane z = 0 (Gmsh's x, y are the SEM's x, z; z up) made of 4-node quadrangles
// (Gmsh type 3, bilinear) or 9-node quadrangles (type 10, biquadratic: curved edges), not both; 2-node or
// 3-node lines (types 1, 8) of the same order on the boundary, grouped into physical curves; points (type 15)
// are ignored. Sections other than $MeshFormat, $PhysicalNames, $Entities, $Nodes and $Elements are skipped.
//
// Checks (each a cosim::Error naming the file, and the element by its Gmsh tag or the group by its name):
//   format version 4.1, data size 8, little-endian binary; well-formed sections (truncation, bad numbers);
//   element types (triangles, 8-node "serendipity" quads, higher orders, 3-D elements are refused);
//   nodes in the plane z = 0; each element's corner nodes present;
//   a positive Jacobian at every GLL point of the configured degree (inverted = clockwise, or degenerate);
//   conformity: an edge shared by at most two elements, with the same middle node on both sides;
//   boundary groups: every name of `absorbing` / `free_surface` is a physical curve of the file (a physical
//   group without a name is named by its tag, e.g. "3"), no name in both lists, every physical curve of the
//   file is named in one of them, every line of those curves is a boundary edge of the quadrangles, and every
//   boundary edge belongs to exactly one of the two lists (no edge is left unclassified).
//
// Physical surfaces (2-D physical groups) are recorded, not required: each quadrangle knows the physical surfaces
// its surface entity belongs to (GmshMesh::surfaces_of; usually one, none when the file defines none), which
// [[material.regions]] physical_surface = "name" uses (material_model.hpp; resolved by find_physical_surface).
//
// Example (the keys of [mesh] for a Gmsh mesh; `file` is relative to the configuration file):
//   [mesh]
//   type = "gmsh"
//   file = "topography.msh"
//   degree = 4
//   absorbing = ["absorbing"]          # physical curves with Stacey edges
//   free_surface = ["free_surface"]    # physical curves left traction-free

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

/// Which physical curves are absorbing and which are free.
struct GmshBoundaryGroups {
  std::vector<std::string> absorbing;
  std::vector<std::string> free_surface;
};

/// A 1-D physical group of the file and what the mesh made of it.
struct GmshPhysicalCurve {
  int tag = 0;
  std::string name;  ///< the $PhysicalNames name, or the tag as text when it has none
  int n_edges = 0;   ///< boundary edges it covers
  BoundaryTag role = BoundaryTag::free_surface;
};

/// A 2-D physical group of the file and the quadrangles in it.
struct GmshPhysicalSurface {
  int tag = 0;
  std::string name;     ///< the $PhysicalNames name, or the tag as text when it has none
  int n_elements = 0;   ///< quadrangles in it
};

/// A Gmsh mesh as the SEM uses it.
struct GmshMesh {
  QuadMesh mesh;                          ///< boundary edges tagged BoundaryTag::absorbing / free_surface
  std::vector<std::int64_t> element_tags;  ///< Gmsh tag of each element of `mesh` (for messages)
  int order = 1;                          ///< 1: 4-node quadrangles, 2: 9-node quadrangles
  bool binary = false;
  std::vector<GmshPhysicalCurve> curves;
  /// Every 2-D physical group of the file, in increasing tag order (also those holding no quadrangle).
  std::vector<GmshPhysicalSurface> surfaces;
  /// Per element, the physical surfaces holding it, as indices into `surfaces` in increasing order:
  /// element e's are surface_members[surface_offsets[e] .. surface_offsets[e + 1]).
  std::vector<int> surface_offsets;
  std::vector<int> surface_members;

  /// The indices into `surfaces` of the physical surfaces holding element e (its surface entity's groups).
  [[nodiscard]] std::vector<int> surfaces_of(int element) const;
  /// Whether element e lies in physical surface `surface` (an index into `surfaces`).
  [[nodiscard]] bool in_surface(int element, int surface) const;
};

/// The index into mesh.surfaces of the physical surface named `name` (its $PhysicalNames name, or its tag as a
/// decimal string), or −1. A name is matched before a tag.
[[nodiscard]] int find_physical_surface(const GmshMesh& mesh, const std::string& name);
/// "its physical surfaces are 'rock' (tag 1, 400 quadrangles), 'sediments' (tag 2, 400 quadrangles)", or that it
/// has none, and its physical curves: what a message about a bad physical_surface name lists.
[[nodiscard]] std::string describe_physical_groups(const GmshMesh& mesh);

/// A bad physical-group name: `key` is "absorbing" or "free_surface", the configuration key to blame.
class GmshGroupError : public Error {
 public:
  GmshGroupError(std::string key, const std::string& message) : Error(message), key_(std::move(key)) {}
  [[nodiscard]] const std::string& key() const { return key_; }

 private:
  std::string key_;
};

/// Parses the bytes of an MSH 4.1 file; `source` names it in messages; `degree` is the GLL degree at whose
/// points the Jacobian is checked. Throws cosim::Error (GmshGroupError for group names) as listed above.
GmshMesh parse_gmsh_mesh(const std::string& bytes, const std::string& source, const GmshBoundaryGroups& groups,
                         int degree);
/// Reads `file` and parses it (an unreadable file is a cosim::Error naming it).
GmshMesh read_gmsh_mesh(const std::string& file, const GmshBoundaryGroups& groups, int degree);

/// [mesh] type = "gmsh".
struct GmshMeshConfig {
  std::string file;  ///< as written in the configuration
  std::string path;  ///< resolved against the configuration file's directory
  int degree = 4;
  GmshBoundaryGroups groups;
  std::shared_ptr<const GmshMesh> mesh;  ///< read and checked while parsing the configuration
};

/// Reads the keys file, degree, absorbing, free_surface of `table` (type has been read by the caller), then
/// reads and checks the mesh, so that a bad mesh is reported at the key's file:line:column.
GmshMeshConfig parse_gmsh_mesh_config(ConfigTable& table);

}  // namespace cosim::sem
