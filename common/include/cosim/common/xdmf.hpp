#pragma once
// XDMF (version 3 XML) companion files for HDF5 data, so that ParaView (XDMF reader) and meshio open the
// results: a temporal collection of uniform grids whose topology, geometry and attributes are references to
// HDF5 datasets ("file.h5:/group/dataset"). Text only: the caller writes the HDF5 datasets.
//
//   xdmf::Collection particles{"particles", {}};
//   xdmf::Grid grid;  grid.name = "step_000100";  grid.time = 0.1;
//   grid.topology = xdmf::Topology::polyvertex;  grid.n_elements = n;  grid.nodes_per_element = 1;
//   grid.connectivity = {"snapshots.h5:/mesh/vertices", {n}, xdmf::NumberType::int32};
//   grid.geometry = {"snapshots.h5:/step_000100/position", {n, 2}};     // XY (2 columns) or XYZ (3)
//   grid.attributes.push_back({"displacement", xdmf::Center::node, {"snapshots.h5:/step_000100/displacement", {n, 3}}});
//   particles.grids.push_back(grid);
//   xdmf::write("out/snapshots.xdmf", {particles});
//
// Attribute type follows the second dimension: none or 1 → Scalar, 3 → Vector, 9 → Tensor, else Matrix.

#include <cstddef>
#include <string>
#include <vector>

namespace cosim::xdmf {

enum class Topology { polyvertex, polyline, triangle, quadrilateral };
enum class Center { node, cell };
enum class NumberType { float64, float32, int32, int64, uint8 };

struct DataItem {
  std::string path;                ///< "file.h5:/group/dataset", relative to the XDMF file's directory
  std::vector<std::size_t> dims;   ///< dataset shape
  NumberType type = NumberType::float64;
};

struct Attribute {
  std::string name;
  Center center = Center::node;
  DataItem data;
};

struct Grid {
  std::string name;
  double time = 0.0;                ///< s
  Topology topology = Topology::polyvertex;
  std::size_t n_elements = 0;
  int nodes_per_element = 1;        ///< polyvertex 1, polyline 2 (segments), triangle 3, quadrilateral 4
  DataItem connectivity;            ///< n_elements × nodes_per_element indices into the geometry
  DataItem geometry;                ///< n_points × 2 (XY) or × 3 (XYZ)
  std::vector<Attribute> attributes;
};

struct Collection {
  std::string name;
  std::vector<Grid> grids;  ///< one per time, in increasing time
};

/// Writes the XDMF file (one temporal collection per entry); throws cosim::Error if it cannot be written.
void write(const std::string& file, const std::vector<Collection>& collections);

}  // namespace cosim::xdmf
