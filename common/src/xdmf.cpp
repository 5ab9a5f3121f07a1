#include "cosim/common/xdmf.hpp"

#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include "cosim/common/error.hpp"

namespace cosim::xdmf {

namespace {

std::string dims_string(const std::vector<std::size_t>& dims) {
  std::ostringstream out;
  for (std::size_t k = 0; k < dims.size(); ++k) out << (k ? " " : "") << dims[k];
  return out.str();
}

std::string number_type(NumberType type) {
  switch (type) {
    case NumberType::float64: return R"(NumberType="Float" Precision="8")";
    case NumberType::float32: return R"(NumberType="Float" Precision="4")";
    case NumberType::int32: return R"(NumberType="Int" Precision="4")";
    case NumberType::int64: return R"(NumberType="Int" Precision="8")";
    case NumberType::uint8: return R"(NumberType="UChar" Precision="1")";
  }
  return R"(NumberType="Float" Precision="8")";
}

void write_item(std::ostream& out, const DataItem& item, const std::string& indent) {
  out << indent << "<DataItem Dimensions=\"" << dims_string(item.dims) << "\" " << number_type(item.type)
      << " Format=\"HDF\">" << item.path << "</DataItem>\n";
}

std::string topology_name(Topology topology) {
  switch (topology) {
    case Topology::polyvertex: return "Polyvertex";
    case Topology::polyline: return "Polyline";
    case Topology::triangle: return "Triangle";
    case Topology::quadrilateral: return "Quadrilateral";
  }
  return "Polyvertex";
}

std::string attribute_type(const DataItem& item) {
  if (item.dims.size() < 2 || item.dims[1] == 1) return "Scalar";
  if (item.dims[1] == 3) return "Vector";
  if (item.dims[1] == 9) return "Tensor";
  return "Matrix";
}

}  // namespace

void write(const std::string& file, const std::vector<Collection>& collections) {
  std::ostringstream out;
  out << std::setprecision(std::numeric_limits<double>::max_digits10);
  out << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
      << "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n  <Domain>\n";
  for (const Collection& collection : collections) {
    out << "    <Grid Name=\"" << collection.name << "\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (const Grid& grid : collection.grids) {
      out << "      <Grid Name=\"" << grid.name << "\" GridType=\"Uniform\">\n"
          << "        <Time Value=\"" << grid.time << "\"/>\n"
          << "        <Topology TopologyType=\"" << topology_name(grid.topology) << "\" NumberOfElements=\""
          << grid.n_elements << "\" NodesPerElement=\"" << grid.nodes_per_element << "\">\n";
      write_item(out, grid.connectivity, "          ");
      out << "        </Topology>\n"
          << "        <Geometry GeometryType=\"" << (grid.geometry.dims.size() > 1 && grid.geometry.dims[1] == 3 ? "XYZ" : "XY")
          << "\">\n";
      write_item(out, grid.geometry, "          ");
      out << "        </Geometry>\n";
      for (const Attribute& attribute : grid.attributes) {
        out << "        <Attribute Name=\"" << attribute.name << "\" AttributeType=\"" << attribute_type(attribute.data)
            << "\" Center=\"" << (attribute.center == Center::node ? "Node" : "Cell") << "\">\n";
        write_item(out, attribute.data, "          ");
        out << "        </Attribute>\n";
      }
      out << "      </Grid>\n";
    }
    out << "    </Grid>\n";
  }
  out << "  </Domain>\n</Xdmf>\n";
  std::ofstream stream(file);
  require(static_cast<bool>(stream), "cannot write '" + file + "'");
  stream << out.str();
  require(static_cast<bool>(stream), "error while writing '" + file + "'");
}

}  // namespace cosim::xdmf
