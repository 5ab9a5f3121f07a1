// Gmsh MSH 4.1 reader (ASCII and binary) for quadrilateral SEM meshes; see gmsh_mesh.hpp for what is
// supported and checked. Written from the format description of the Gmsh reference manual (section "MSH file
// format"): sections $MeshFormat, $PhysicalNames, $Entities, $Nodes, $Elements; in a binary file the data of
// the last three are binary (int = 4 bytes, size_t = 8 bytes, double = 8 bytes, little-endian) between ASCII
// section markers.
#include "cosim/sem/gmsh_mesh.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>
#include <utility>

#include "cosim/sem/gll.hpp"

namespace cosim::sem {

namespace {

std::string fmt(double value) {
  std::ostringstream s;
  s.precision(10);
  s << value;
  return s.str();
}

// ---- element types ------------------------------------------------------------------------------------------
constexpr int kLine2 = 1;
constexpr int kQuad4 = 3;
constexpr int kLine3 = 8;
constexpr int kQuad9 = 10;
constexpr int kPoint = 15;

std::string type_name(int type) {
  switch (type) {
    case 1: return "2-node line";
    case 2: return "3-node triangle";
    case 3: return "4-node quadrangle";
    case 4: return "4-node tetrahedron";
    case 5: return "8-node hexahedron";
    case 6: return "6-node prism";
    case 7: return "5-node pyramid";
    case 8: return "3-node line";
    case 9: return "6-node triangle";
    case 10: return "9-node quadrangle";
    case 11: return "10-node tetrahedron";
    case 12: return "27-node hexahedron";
    case 15: return "1-node point";
    case 16: return "8-node quadrangle";
    case 20: return "9-node triangle";
    case 21: return "10-node triangle";
    case 22: return "12-node triangle";
    case 23: return "15-node triangle";
    case 24: return "15-node triangle";
    case 25: return "21-node triangle";
    case 26: return "4-node line";
    case 27: return "5-node line";
    case 28: return "6-node line";
    case 36: return "16-node quadrangle";
    case 37: return "25-node quadrangle";
    default: return "element of Gmsh type " + std::to_string(type);
  }
}

bool is_triangle(int type) { return type == 2 || type == 9 || (type >= 20 && type <= 25); }

int nodes_of(int type) {
  switch (type) {
    case kLine2: return 2;
    case kQuad4: return 4;
    case kLine3: return 3;
    case kQuad9: return 9;
    case kPoint: return 1;
    default: return 0;  // unsupported
  }
}

// Why a type is refused, and the fix.
std::string refusal(int type) {
  if (is_triangle(type)) {
    return "sem_solver needs quadrangles only: recombine the surface (Recombine Surface{...}; or "
           "Mesh.RecombineAll = 1), and with Mesh.SubdivisionAlgorithm = 1 or a transfinite surface no triangle is left";
  }
  if (type == 16) return "incomplete second-order quadrangles are not supported: set Mesh.SecondOrderIncomplete = 0";
  return "sem_solver reads 4-node and 9-node quadrangles (Gmsh types 3, 10; Mesh.ElementOrder = 1 or 2), 2-node "
         "and 3-node boundary lines (types 1, 8) and points (type 15) only";
}

// ---- raw file contents -------------------------------------------------------------------------------------
struct RawElement {
  std::int64_t tag = 0;
  int entity = 0;
  int type = 0;
  std::array<std::int64_t, 9> nodes{};
  int line = 0;  // line in the file (ASCII) or 0
};

struct RawMsh {
  bool binary = false;
  std::map<std::pair<int, int>, std::string> names;          // (dimension, tag) → name
  std::set<std::pair<int, int>> groups;                       // (dimension, tag) of every physical group seen
  std::unordered_map<int, std::vector<int>> curve_groups;     // curve entity → physical tags
  std::unordered_map<int, std::vector<int>> surface_groups;   // surface entity → physical tags
  bool has_entities = false;
  std::unordered_map<std::int64_t, std::size_t> node_index;   // node tag → index into coordinates
  std::vector<std::array<double, 3>> coordinates;
  std::vector<std::int64_t> node_tags;
  std::vector<RawElement> quads;
  std::vector<RawElement> lines;
};

// Sequential reader over the bytes of the file, in ASCII or binary mode, that knows where it is.
class MshReader {
 public:
  MshReader(const std::string& bytes, std::string source) : data_(bytes), source_(std::move(source)) {}

  bool binary = false;

  [[nodiscard]] bool at_end() {
    skip_space();
    return pos_ >= data_.size();
  }
  [[nodiscard]] int line() const { return line_; }
  [[nodiscard]] std::string where() const {
    return binary_section_ ? source_ + ": byte " + std::to_string(pos_) : source_ + ":" + std::to_string(line_);
  }
  [[noreturn]] void fail(const std::string& what) const { throw Error(where() + ": " + what); }

  void set_binary_section(bool on) { binary_section_ = on && binary; }

  /// The rest of the current line (without '\r' '\n'); counts the line.
  std::string read_line() {
    if (pos_ >= data_.size()) fail("unexpected end of file");
    const std::size_t end = data_.find('\n', pos_);
    std::string text = data_.substr(pos_, end == std::string::npos ? std::string::npos : end - pos_);
    pos_ = end == std::string::npos ? data_.size() : end + 1;
    ++line_;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    return text;
  }

  /// Skips whitespace (ASCII mode) and reads one token.
  std::string token(const char* what) {
    skip_space();
    const std::size_t begin = pos_;
    while (pos_ < data_.size() && !std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    if (pos_ == begin) fail(std::string("unexpected end of file while reading ") + what);
    return data_.substr(begin, pos_ - begin);
  }

  std::int64_t ascii_integer(const char* what) {
    const std::string text = token(what);
    char* end = nullptr;
    errno = 0;
    const long long value = std::strtoll(text.c_str(), &end, 10);
    if (end != text.c_str() + text.size() || errno != 0) fail(std::string("expected an integer (") + what + "), got '" + text + "'");
    return value;
  }

  double ascii_real(const char* what) {
    const std::string text = token(what);
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size()) fail(std::string("expected a number (") + what + "), got '" + text + "'");
    if (!std::isfinite(value)) fail(std::string("non-finite ") + what + " '" + text + "'");
    return value;
  }

  template <class T>
  T raw(const char* what) {
    if (data_.size() - pos_ < sizeof(T)) fail(std::string("unexpected end of file while reading ") + what);
    T value;
    std::memcpy(&value, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }

  /// A count or tag stored as size_t in binary files; `limit` bounds it (counts against the file size).
  std::int64_t size_value(const char* what) {
    std::int64_t value = 0;
    if (binary_section_) {
      const std::uint64_t v = raw<std::uint64_t>(what);
      if (v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) fail(std::string("invalid ") + what);
      value = static_cast<std::int64_t>(v);
    } else {
      value = ascii_integer(what);
    }
    return value;
  }
  int int_value(const char* what) {
    if (binary_section_) return raw<std::int32_t>(what);
    const std::int64_t v = ascii_integer(what);
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) fail(std::string("invalid ") + what);
    return static_cast<int>(v);
  }
  double real(const char* what) {
    if (!binary_section_) return ascii_real(what);
    const double v = raw<double>(what);
    if (!std::isfinite(v)) fail(std::string("non-finite ") + what);
    return v;
  }
  /// A count, checked non-negative and no larger than the bytes left (each item takes at least one byte).
  std::size_t count(const char* what) {
    const std::int64_t n = size_value(what);
    if (n < 0 || static_cast<std::uint64_t>(n) > data_.size() - pos_)
      fail(std::string("invalid ") + what + " " + std::to_string(n) + " (the file is truncated or corrupt)");
    return static_cast<std::size_t>(n);
  }

  /// After a section's data: the marker line "$End<name>".
  void expect_end(const std::string& name) {
    set_binary_section(false);
    skip_space();
    const std::string text = read_line();
    if (text != "$End" + name) fail("expected $End" + name + ", found '" + text.substr(0, 40) + "'");
  }

  /// Skips an unknown section up to and including its "$End<name>" line.
  void skip_section(const std::string& name) {
    const std::string marker = "$End" + name;
    std::size_t at = data_.find(marker, pos_);
    while (at != std::string::npos && at > 0 && data_[at - 1] != '\n') at = data_.find(marker, at + 1);
    if (at == std::string::npos) fail("section $" + name + " has no " + marker);
    line_ += static_cast<int>(std::count(data_.begin() + static_cast<std::ptrdiff_t>(pos_),
                                         data_.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
    pos_ = at;
    read_line();
  }

 private:
  void skip_space() {
    while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) {
      if (data_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }

  const std::string& data_;
  std::string source_;
  std::size_t pos_ = 0;
  int line_ = 1;  // line of pos_ (1-based)
  bool binary_section_ = false;
};

void read_format(MshReader& in, RawMsh& msh) {
  const std::string version = in.token("the format version");
  const std::int64_t file_type = in.ascii_integer("the file type");
  const std::int64_t data_size = in.ascii_integer("the data size");
  if (version != "4.1") {
    in.fail("MSH format version " + version + " is not supported: write version 4.1 (gmsh -format msh41, or "
            "Mesh.MshFileVersion = 4.1)");
  }
  if (file_type != 0 && file_type != 1) in.fail("file type " + std::to_string(file_type) + ": expected 0 (ASCII) or 1 (binary)");
  if (data_size != 8) in.fail("data size " + std::to_string(data_size) + ": expected 8 (size_t of 8 bytes)");
  msh.binary = file_type == 1;
  in.binary = msh.binary;
  if (msh.binary) {
    in.read_line();  // end of the version line
    const auto one = in.raw<std::int32_t>("the binary endianness check");
    if (one != 1) in.fail("binary file written with another byte order (check integer " + std::to_string(one) +
                          "): only little-endian binary files are supported");
  }
  in.expect_end("MeshFormat");
}

void read_physical_names(MshReader& in, RawMsh& msh) {
  const std::size_t n = in.count("number of physical names");
  in.read_line();
  for (std::size_t k = 0; k < n; ++k) {
    const std::string text = in.read_line();
    std::istringstream s(text);
    int dim = 0;
    int tag = 0;
    if (!(s >> dim >> tag)) in.fail("expected 'dimension tag \"name\"' in $PhysicalNames, got '" + text + "'");
    const std::size_t open = text.find('"');
    const std::size_t close = text.rfind('"');
    if (open == std::string::npos || close == open) in.fail("physical name without quotes: '" + text + "'");
    msh.names[{dim, tag}] = text.substr(open + 1, close - open - 1);
    msh.groups.insert({dim, tag});
  }
  in.expect_end("PhysicalNames");
}

void read_entities(MshReader& in, RawMsh& msh) {
  in.set_binary_section(true);
  msh.has_entities = true;
  std::size_t n[4];
  for (auto& c : n) c = in.count("number of entities");
  for (int dim = 0; dim < 4; ++dim) {
    for (std::size_t k = 0; k < n[dim]; ++k) {
      const int tag = in.int_value("entity tag");
      for (int c = 0; c < (dim == 0 ? 3 : 6); ++c) in.real("entity coordinate");
      const std::size_t n_physical = in.count("number of physical tags");
      std::vector<int> physical;
      for (std::size_t p = 0; p < n_physical; ++p) {
        physical.push_back(in.int_value("physical tag"));
        msh.groups.insert({dim, physical.back()});
      }
      if (dim == 1) msh.curve_groups[tag] = physical;
      if (dim == 2) msh.surface_groups[tag] = physical;
      if (dim > 0) {
        const std::size_t n_bounding = in.count("number of bounding entities");
        for (std::size_t b = 0; b < n_bounding; ++b) in.int_value("bounding entity tag");
      }
    }
  }
  in.expect_end("Entities");
}

void read_nodes(MshReader& in, RawMsh& msh) {
  in.set_binary_section(true);
  const std::size_t n_blocks = in.count("number of node blocks");
  const std::size_t n_nodes = in.count("number of nodes");
  in.size_value("minimum node tag");
  in.size_value("maximum node tag");
  msh.coordinates.reserve(n_nodes);
  msh.node_tags.reserve(n_nodes);
  for (std::size_t b = 0; b < n_blocks; ++b) {
    const int dim = in.int_value("entity dimension");
    in.int_value("entity tag");
    const int parametric = in.int_value("parametric flag");
    const std::size_t n = in.count("number of nodes in the block");
    for (std::size_t k = 0; k < n; ++k) {
      const std::int64_t tag = in.size_value("node tag");
      if (!msh.node_index.emplace(tag, msh.node_tags.size()).second) in.fail("node " + std::to_string(tag) + " is defined twice");
      msh.node_tags.push_back(tag);
    }
    const int extra = parametric != 0 ? std::clamp(dim, 0, 3) : 0;
    for (std::size_t k = 0; k < n; ++k) {
      std::array<double, 3> c{};
      for (double& v : c) v = in.real("node coordinate");
      for (int e = 0; e < extra; ++e) in.real("parametric coordinate");
      msh.coordinates.push_back(c);
    }
  }
  if (msh.node_tags.size() != n_nodes) {
    in.fail("$Nodes announces " + std::to_string(n_nodes) + " nodes but its blocks hold " +
            std::to_string(msh.node_tags.size()));
  }
  in.expect_end("Nodes");
}

void read_elements(MshReader& in, RawMsh& msh, const std::string& source) {
  in.set_binary_section(true);
  const std::size_t n_blocks = in.count("number of element blocks");
  in.count("number of elements");
  in.size_value("minimum element tag");
  in.size_value("maximum element tag");
  for (std::size_t b = 0; b < n_blocks; ++b) {
    const int dim = in.int_value("entity dimension");
    const int entity = in.int_value("entity tag");
    const int type = in.int_value("element type");
    const std::size_t n = in.count("number of elements in the block");
    const int n_nodes = nodes_of(type);
    if (n_nodes == 0 && n > 0) {
      const int line = in.line() + 1;
      const std::int64_t tag = in.size_value("element tag");
      throw Error(source + (msh.binary ? "" : ":" + std::to_string(line)) +
                  ": element " + std::to_string(tag) + " (Gmsh tag) is a " + type_name(type) + " (type " +
                  std::to_string(type) + ", entity of dimension " + std::to_string(dim) + "): " + refusal(type));
    }
    for (std::size_t k = 0; k < n; ++k) {
      RawElement element;
      element.line = msh.binary ? 0 : in.line() + 1;
      element.tag = in.size_value("element tag");
      element.entity = entity;
      element.type = type;
      for (int a = 0; a < n_nodes; ++a) element.nodes[static_cast<std::size_t>(a)] = in.size_value("element node tag");
      if (type == kQuad4 || type == kQuad9) msh.quads.push_back(element);
      if (type == kLine2 || type == kLine3) msh.lines.push_back(element);
    }
    (void)dim;
  }
  in.expect_end("Elements");
}

RawMsh read_raw(const std::string& bytes, const std::string& source) {
  MshReader in(bytes, source);
  RawMsh msh;
  bool seen_format = false, seen_nodes = false, seen_elements = false;
  while (!in.at_end()) {
    const std::string marker = in.read_line();
    if (marker.empty() || marker[0] != '$') in.fail("expected a section marker such as $Nodes, found '" + marker.substr(0, 40) + "'");
    const std::string name = marker.substr(1);
    if (!seen_format && name != "MeshFormat") in.fail("not a Gmsh MSH file: it must start with $MeshFormat");
    if (name == "MeshFormat") {
      if (seen_format) in.fail("second $MeshFormat section");
      read_format(in, msh);
      seen_format = true;
    } else if (name == "PhysicalNames") {
      read_physical_names(in, msh);
    } else if (name == "Entities") {
      read_entities(in, msh);
    } else if (name == "Nodes") {
      if (seen_nodes) in.fail("second $Nodes section");
      read_nodes(in, msh);
      seen_nodes = true;
    } else if (name == "Elements") {
      if (seen_elements) in.fail("second $Elements section");
      read_elements(in, msh, source);
      seen_elements = true;
    } else {
      in.skip_section(name);  // $PartitionedEntities, $Periodic, $NodeData, ...: not needed
    }
  }
  if (!seen_format) throw Error(source + ": empty file, not a Gmsh MSH file");
  if (!seen_nodes) throw Error(source + ": no $Nodes section");
  if (!seen_elements) throw Error(source + ": no $Elements section");
  return msh;
}

// ---- from the raw file to the SEM mesh ------------------------------------------------------------------------
struct Builder {
  const RawMsh& raw;
  const std::string& source;

  std::string element_label(const RawElement& element) const {
    return source + (element.line > 0 ? ":" + std::to_string(element.line) : "") + ": element " +
           std::to_string(element.tag) + " (Gmsh tag, " + type_name(element.type) + ")";
  }
  std::string group_label(int tag) const {
    auto it = raw.names.find({1, tag});
    return it != raw.names.end() ? "'" + it->second + "' (tag " + std::to_string(tag) + ")"
                                 : "'" + std::to_string(tag) + "' (an unnamed physical curve)";
  }
  std::size_t node(const RawElement& element, int a) const {
    const std::int64_t tag = element.nodes[static_cast<std::size_t>(a)];
    auto it = raw.node_index.find(tag);
    if (it == raw.node_index.end()) throw Error(element_label(element) + " refers to node " + std::to_string(tag) + ", which $Nodes does not define");
    return it->second;
  }
};

// The physical curves named by the configuration: physical tag → role. Throws GmshGroupError.
std::map<int, BoundaryTag> resolve_groups(const RawMsh& raw, const std::string& source, const GmshBoundaryGroups& groups) {
  auto available = [&]() {
    std::string list;
    for (const auto& [dim, tag] : raw.groups) {
      if (dim != 1) continue;
      auto it = raw.names.find({1, tag});
      list += (list.empty() ? "" : ", ") + ("'" + (it != raw.names.end() ? it->second : std::to_string(tag)) + "'");
    }
    return list.empty() ? std::string("it has no physical curve (define them with Physical Curve(\"name\") = {...};)")
                        : "its physical curves are " + list;
  };
  auto find = [&](const std::string& name, const std::string& key) {
    std::vector<std::pair<int, int>> found;  // (dimension, tag)
    for (const auto& [id, text] : raw.names) {
      if (text == name) found.push_back(id);
    }
    // An unnamed group is named by its tag.
    const bool is_number = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; });
    if (found.empty() && is_number && name.size() < 10) {
      const int tag = std::stoi(name);
      for (const auto& id : raw.groups) {
        if (id.second == tag && raw.names.find(id) == raw.names.end()) found.push_back(id);
      }
    }
    std::vector<int> curves;
    int other_dimension = -1;
    for (const auto& [dim, tag] : found) {
      if (dim == 1) {
        curves.push_back(tag);
      } else {
        other_dimension = dim;
      }
    }
    if (curves.empty() && other_dimension >= 0) {
      throw GmshGroupError(key, "physical group '" + name + "' of " + source + " has dimension " +
                                    std::to_string(other_dimension) + ": name physical curves (dimension 1); " + available());
    }
    if (curves.empty()) throw GmshGroupError(key, "physical group '" + name + "' is not in " + source + "; " + available());
    return curves;
  };
  std::map<int, BoundaryTag> role;
  std::map<int, std::string> named_by;
  const std::pair<const std::vector<std::string>*, std::pair<std::string, BoundaryTag>> lists[] = {
      {&groups.absorbing, {"absorbing", BoundaryTag::absorbing}},
      {&groups.free_surface, {"free_surface", BoundaryTag::free_surface}}};
  for (const auto& [names, what] : lists) {
    for (const std::string& name : *names) {
      for (const int tag : find(name, what.first)) {
        auto it = named_by.find(tag);
        if (it != named_by.end()) {
          throw GmshGroupError(what.first, "physical curve '" + name + "' of " + source + " is named twice (in " +
                                               it->second + " and in " + what.first + ")");
        }
        named_by[tag] = what.first;
        role[tag] = what.second;
      }
    }
  }
  for (const auto& [dim, tag] : raw.groups) {
    if (dim == 1 && role.find(tag) == role.end()) {
      auto it = raw.names.find({1, tag});
      const std::string name = it != raw.names.end() ? it->second : std::to_string(tag);
      throw GmshGroupError("", "physical curve '" + name + "' (tag " + std::to_string(tag) + ") of " + source +
                                   " is named neither in absorbing nor in free_surface: add it to one of them");
    }
  }
  return role;
}

GmshMesh build_mesh(const RawMsh& raw, const std::string& source, const GmshBoundaryGroups& groups, int degree) {
  const Builder b{raw, source};
  GmshMesh out;
  out.binary = raw.binary;
  if (raw.quads.empty()) {
    throw Error(source + ": no quadrangle in $Elements (a 2-D mesh of Gmsh type 3 or 10 elements is needed; with "
                         "physical groups defined, Gmsh saves only the elements of physical groups: add a Physical "
                         "Surface)");
  }
  const int type = raw.quads.front().type;
  out.order = type == kQuad9 ? 2 : 1;
  for (const RawElement& q : raw.quads) {
    if (q.type != type) {
      throw Error(b.element_label(q) + " mixes orders: the first quadrangle is a " + type_name(type) +
                  "; all must be of one order");
    }
  }

  // Extent, for the plane check and tolerances.
  double lo[2] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
  double hi[2] = {-lo[0], -lo[1]};
  for (const auto& c : raw.coordinates) {
    for (int d = 0; d < 2; ++d) {
      lo[d] = std::min(lo[d], c[static_cast<std::size_t>(d)]);
      hi[d] = std::max(hi[d], c[static_cast<std::size_t>(d)]);
    }
  }
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], 1e-300});
  for (std::size_t k = 0; k < raw.coordinates.size(); ++k) {
    if (std::abs(raw.coordinates[k][2]) > 1e-10 * extent) {
      throw Error(source + ": node " + std::to_string(raw.node_tags[k]) + " has z = " + fmt(raw.coordinates[k][2]) +
                  ": the mesh must lie in the plane z = 0 (Gmsh's x, y are the SEM's x, z with z up)");
    }
  }

  // Vertices: the corner nodes of the quadrangles; curved nodes: the others.
  QuadMesh& mesh = out.mesh;
  std::unordered_map<std::size_t, int> vertex_of;  // node index → vertex
  auto vertex = [&](std::size_t node) {
    auto [it, inserted] = vertex_of.emplace(node, mesh.n_vertices());
    if (inserted) mesh.vertices.push_back({raw.coordinates[node][0], raw.coordinates[node][1]});
    return it->second;
  };
  for (const RawElement& q : raw.quads) {
    std::array<int, 4> v{};
    for (int a = 0; a < 4; ++a) v[static_cast<std::size_t>(a)] = vertex(b.node(q, a));
    mesh.elements.push_back(v);
    out.element_tags.push_back(q.tag);
    if (type == kQuad9) {
      std::array<std::array<double, 2>, 5> mid{};
      for (int a = 0; a < 5; ++a) {
        const auto& c = raw.coordinates[b.node(q, 4 + a)];
        mid[static_cast<std::size_t>(a)] = {c[0], c[1]};
      }
      mesh.curved_nodes.push_back(mid);
    }
  }

  // Jacobian at every GLL point of the configured degree.
  const GllBasis basis = make_gll_basis(degree);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    double worst = std::numeric_limits<double>::max();
    MapPoint worst_point;
    int worst_i = 0, worst_j = 0, n_negative = 0;
    const int np = degree + 1;
    for (int j = 0; j < np; ++j) {
      for (int i = 0; i < np; ++i) {
        const MapPoint p = mesh.map(e, basis.nodes[static_cast<std::size_t>(i)], basis.nodes[static_cast<std::size_t>(j)]);
        const double jac = p.jacobian();
        n_negative += jac < 0.0 ? 1 : 0;
        if (!(jac >= worst)) {
          worst = jac;
          worst_point = p;
          worst_i = i;
          worst_j = j;
        }
      }
    }
    // Non-positive, or positive only by round-off (a collapsed corner gives J ~ 1e-16 h²).
    const auto& eb = mesh.elements[static_cast<std::size_t>(e)];
    double h2 = 0.0;
    for (int a = 0; a < 4; ++a) {
      const auto& p = mesh.vertices[static_cast<std::size_t>(eb[static_cast<std::size_t>(a)])];
      const auto& r = mesh.vertices[static_cast<std::size_t>(eb[static_cast<std::size_t>((a + 2) % 4)])];
      h2 = std::max(h2, (p[0] - r[0]) * (p[0] - r[0]) + (p[1] - r[1]) * (p[1] - r[1]));
    }
    if (!(worst > 1e-12 * h2)) {
      const RawElement& q = raw.quads[static_cast<std::size_t>(e)];
      const std::string why = n_negative == np * np
                                  ? "it is inverted (its nodes run clockwise): reverse the surface's orientation "
                                    "(e.g. a counter-clockwise Curve Loop, or ReverseMesh Surface{...};)"
                                  : "it is degenerate or folded (collapsed corner, self-intersecting, or an edge too "
                                    "curved for its size): remesh or refine there";
      throw Error(b.element_label(q) + " has a non-positive Jacobian " + fmt(worst) + " m^2 at GLL point (i, j) = (" +
                  std::to_string(worst_i) + ", " + std::to_string(worst_j) + ") of degree " + std::to_string(degree) +
                  ", (x, z) = (" + fmt(worst_point.x) + ", " + fmt(worst_point.z) + ") m: " + why);
    }
  }

  // Edges: key (min vertex, max vertex) → the elements using it.
  struct EdgeUse {
    int element[2] = {-1, -1};
    int local[2] = {-1, -1};
    int count = 0;
  };
  const std::int64_t nv = mesh.n_vertices();
  std::unordered_map<std::int64_t, EdgeUse> edges;
  edges.reserve(static_cast<std::size_t>(mesh.n_elements()) * 2);
  auto key_of = [nv](int va, int vb) { return static_cast<std::int64_t>(std::min(va, vb)) * nv + std::max(va, vb); };
  for (int e = 0; e < mesh.n_elements(); ++e) {
    for (int k = 0; k < 4; ++k) {
      const auto& v = mesh.elements[static_cast<std::size_t>(e)];
      EdgeUse& use = edges[key_of(v[static_cast<std::size_t>(k)], v[static_cast<std::size_t>((k + 1) % 4)])];
      if (use.count == 2) {
        throw Error(b.element_label(raw.quads[static_cast<std::size_t>(e)]) + " shares its edge " + std::to_string(k) +
                    " with two other elements (" + std::to_string(out.element_tags[static_cast<std::size_t>(use.element[0])]) +
                    ", " + std::to_string(out.element_tags[static_cast<std::size_t>(use.element[1])]) +
                    "): the mesh is not a 2-D manifold");
      }
      use.element[use.count] = e;
      use.local[use.count] = k;
      ++use.count;
    }
  }
  auto middle_node = [&](int e, int k) { return raw.quads[static_cast<std::size_t>(e)].nodes[static_cast<std::size_t>(4 + k)]; };
  if (type == kQuad9) {
    for (const auto& [key, use] : edges) {
      if (use.count == 2 && middle_node(use.element[0], use.local[0]) != middle_node(use.element[1], use.local[1])) {
        throw Error(b.element_label(raw.quads[static_cast<std::size_t>(use.element[0])]) + " and element " +
                    std::to_string(out.element_tags[static_cast<std::size_t>(use.element[1])]) +
                    " share an edge but not its middle node (" +
                    std::to_string(middle_node(use.element[0], use.local[0])) + " against " +
                    std::to_string(middle_node(use.element[1], use.local[1])) + "): the mesh is not conforming");
      }
    }
  }

  // Boundary groups.
  const std::map<int, BoundaryTag> role = resolve_groups(raw, source, groups);
  std::map<std::int64_t, int> edge_group;  // boundary edge key → physical tag
  std::map<int, int> edges_per_group;
  const int line_type = type == kQuad9 ? kLine3 : kLine2;
  for (const RawElement& line : raw.lines) {
    auto entity = raw.curve_groups.find(line.entity);
    if (entity == raw.curve_groups.end() || entity->second.empty()) continue;  // in no physical group
    const int group = entity->second.front();
    if (line.type != line_type) {
      throw Error(b.element_label(line) + " of physical curve " + b.group_label(group) + " does not match the " +
                  type_name(type) + "s: boundary lines must be " + type_name(line_type) + "s");
    }
    const std::size_t n0 = b.node(line, 0);
    const std::size_t n1 = b.node(line, 1);
    auto v0 = vertex_of.find(n0);
    auto v1 = vertex_of.find(n1);
    auto edge = (v0 != vertex_of.end() && v1 != vertex_of.end()) ? edges.find(key_of(v0->second, v1->second)) : edges.end();
    const auto& c0 = raw.coordinates[n0];
    const auto& c1 = raw.coordinates[n1];
    const std::string span = " from (" + fmt(c0[0]) + ", " + fmt(c0[1]) + ") to (" + fmt(c1[0]) + ", " + fmt(c1[1]) + ") m";
    if (edge == edges.end()) {
      throw Error(b.element_label(line) + " of physical curve " + b.group_label(group) + span +
                  " is not an edge of any quadrangle");
    }
    if (edge->second.count != 1) {
      throw Error(b.element_label(line) + " of physical curve " + b.group_label(group) + span +
                  " lies inside the mesh (its edge is shared by elements " +
                  std::to_string(out.element_tags[static_cast<std::size_t>(edge->second.element[0])]) + " and " +
                  std::to_string(out.element_tags[static_cast<std::size_t>(edge->second.element[1])]) +
                  "): boundary groups must be on the mesh's boundary");
    }
    if (line_type == kLine3 && raw.node_tags[b.node(line, 2)] != middle_node(edge->second.element[0], edge->second.local[0])) {
      throw Error(b.element_label(line) + " of physical curve " + b.group_label(group) + " has middle node " +
                  std::to_string(line.nodes[2]) + " but its quadrangle's edge has " +
                  std::to_string(middle_node(edge->second.element[0], edge->second.local[0])));
    }
    for (const int tag : entity->second) {
      auto r = role.find(tag);
      if (r == role.end()) continue;  // e.g. a 1-D group of the file that is not a physical curve of ours
      auto [it, inserted] = edge_group.emplace(edge->first, tag);
      if (!inserted && it->second != tag && role.at(it->second) != r->second) {
        throw Error(b.element_label(line) + span + " is in physical curve " + b.group_label(it->second) + " (" +
                    to_string(role.at(it->second)) + ") and in " + b.group_label(tag) + " (" + to_string(r->second) +
                    "): an edge is either absorbing or free");
      }
      if (inserted) ++edges_per_group[tag];
    }
  }
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto& v = mesh.elements[static_cast<std::size_t>(e)];
    for (int k = 0; k < 4; ++k) {
      const std::int64_t key = key_of(v[static_cast<std::size_t>(k)], v[static_cast<std::size_t>((k + 1) % 4)]);
      if (edges.at(key).count != 1) continue;
      auto it = edge_group.find(key);
      if (it == edge_group.end()) {
        const auto& a = mesh.vertices[static_cast<std::size_t>(v[static_cast<std::size_t>(k)])];
        const auto& c = mesh.vertices[static_cast<std::size_t>(v[static_cast<std::size_t>((k + 1) % 4)])];
        throw Error(b.element_label(raw.quads[static_cast<std::size_t>(e)]) + ": its boundary edge " + std::to_string(k) +
                    " from (" + fmt(a[0]) + ", " + fmt(a[1]) + ") to (" + fmt(c[0]) + ", " + fmt(c[1]) +
                    ") m is in no physical curve named by absorbing or free_surface: put every boundary curve in a "
                    "Physical Curve and name it in one of the two lists");
      }
      mesh.boundary_edges.push_back({e, k, role.at(it->second)});
    }
  }
  for (const auto& [tag, r] : role) {
    GmshPhysicalCurve curve;
    curve.tag = tag;
    auto name = raw.names.find({1, tag});
    curve.name = name != raw.names.end() ? name->second : std::to_string(tag);
    curve.n_edges = edges_per_group.count(tag) ? edges_per_group.at(tag) : 0;
    curve.role = r;
    if (curve.n_edges == 0) {
      throw GmshGroupError(r == BoundaryTag::absorbing ? "absorbing" : "free_surface",
                           "physical curve '" + curve.name + "' of " + source + " holds no boundary line of the mesh");
    }
    out.curves.push_back(curve);
  }

  // Physical surfaces: every 2-D group of the file, and per quadrangle those of its surface entity.
  std::map<int, int> surface_index;  // physical tag → index into out.surfaces
  for (const auto& [dim, tag] : raw.groups) {
    if (dim != 2) continue;
    GmshPhysicalSurface surface;
    surface.tag = tag;
    auto name = raw.names.find({2, tag});
    surface.name = name != raw.names.end() ? name->second : std::to_string(tag);
    surface_index[tag] = static_cast<int>(out.surfaces.size());
    out.surfaces.push_back(surface);
  }
  out.surface_offsets.assign(1, 0);
  for (const RawElement& q : raw.quads) {
    auto entity = raw.surface_groups.find(q.entity);
    std::vector<int> members;
    if (entity != raw.surface_groups.end()) {
      for (const int tag : entity->second) members.push_back(surface_index.at(tag));
    }
    std::sort(members.begin(), members.end());
    members.erase(std::unique(members.begin(), members.end()), members.end());
    for (const int s : members) {
      out.surface_members.push_back(s);
      ++out.surfaces[static_cast<std::size_t>(s)].n_elements;
    }
    out.surface_offsets.push_back(static_cast<int>(out.surface_members.size()));
  }
  mesh.validate();
  return out;
}

}  // namespace

std::vector<int> GmshMesh::surfaces_of(int element) const {
  const auto e = static_cast<std::size_t>(element);
  require(element >= 0 && e + 1 < surface_offsets.size(), "GmshMesh::surfaces_of: no element " + std::to_string(element));
  return {surface_members.begin() + surface_offsets[e], surface_members.begin() + surface_offsets[e + 1]};
}

bool GmshMesh::in_surface(int element, int surface) const {
  const std::vector<int> members = surfaces_of(element);
  return std::binary_search(members.begin(), members.end(), surface);
}

int find_physical_surface(const GmshMesh& mesh, const std::string& name) {
  for (std::size_t s = 0; s < mesh.surfaces.size(); ++s) {
    if (mesh.surfaces[s].name == name) return static_cast<int>(s);
  }
  const bool is_number = !name.empty() && name.size() < 10 &&
                         std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (!is_number) return -1;
  const int tag = std::stoi(name);
  for (std::size_t s = 0; s < mesh.surfaces.size(); ++s) {
    if (mesh.surfaces[s].tag == tag) return static_cast<int>(s);
  }
  return -1;
}

std::string describe_physical_groups(const GmshMesh& mesh) {
  std::string text;
  for (const GmshPhysicalSurface& s : mesh.surfaces) {
    text += (text.empty() ? "" : ", ") + ("'" + s.name + "' (tag " + std::to_string(s.tag) + ", " +
                                          std::to_string(s.n_elements) + " quadrangles)");
  }
  text = text.empty() ? std::string("it has no physical surface (define them with Physical Surface(\"name\") = {...};)")
                      : "its physical surfaces are " + text;
  std::string curves;
  for (const GmshPhysicalCurve& c : mesh.curves) curves += (curves.empty() ? "" : ", ") + ("'" + c.name + "'");
  if (!curves.empty()) text += "; its physical curves (boundaries, not materials) are " + curves;
  return text;
}

GmshMesh parse_gmsh_mesh(const std::string& bytes, const std::string& source, const GmshBoundaryGroups& groups,
                         int degree) {
  require(degree >= 1 && degree <= kMaxDegree, "parse_gmsh_mesh: degree " + std::to_string(degree) + " outside 1.." +
                                                   std::to_string(kMaxDegree));
  const RawMsh raw = read_raw(bytes, source);
  return build_mesh(raw, source, groups, degree);
}

GmshMesh read_gmsh_mesh(const std::string& file, const GmshBoundaryGroups& groups, int degree) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("cannot open the Gmsh mesh file '" + file + "'");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error("cannot read the Gmsh mesh file '" + file + "'");
  return parse_gmsh_mesh(bytes, file, groups, degree);
}

GmshMeshConfig parse_gmsh_mesh_config(ConfigTable& table) {
  GmshMeshConfig config;
  config.file = table.string("file");
  if (config.file.empty()) throw table.error("file", "expected the path of a Gmsh .msh file");
  const std::filesystem::path file(config.file);
  config.path = file.is_absolute() ? file.string()
                                   : (std::filesystem::path(table.file()).parent_path() / file).lexically_normal().string();
  config.degree = static_cast<int>(table.integer_or("degree", 4, 1, 10));
  config.groups.absorbing = table.string_array_or("absorbing", {});
  config.groups.free_surface = table.string_array_or("free_surface", {});
  table.finish();
  try {
    config.mesh = std::make_shared<const GmshMesh>(read_gmsh_mesh(config.path, config.groups, config.degree));
  } catch (const GmshGroupError& error) {
    throw table.error(error.key(), error.what());
  } catch (const ConfigError&) {
    throw;
  } catch (const Error& error) {
    throw table.error("file", error.what());
  }
  return config;
}

}  // namespace cosim::sem
