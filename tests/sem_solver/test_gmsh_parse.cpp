// Gmsh MSH 4.1 reader (sem_solver/include/cosim/sem/gmsh_mesh.hpp): hand-written ASCII files
// (tests/sem_solver/data/), the same meshes written here in ASCII and in binary, the curved (9-node) geometry
// map, every refused input with its message, truncated files, and the [mesh] type = "gmsh" configuration.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/sem/gmsh_mesh.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/sem_config.hpp"

using Catch::Matchers::Contains;
using cosim::sem::BoundaryTag;
using cosim::sem::GmshBoundaryGroups;
using cosim::sem::GmshMesh;

namespace {

const std::string kData = std::string(COSIM_SOURCE_DIR) + "/tests/sem_solver/data/";

std::string read_bytes(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A small MSH 4.1 writer, ASCII or binary, for meshes described in the test: one node block, element blocks
// as given, curve entities with their physical tags, one surface.
struct TestMsh {
  struct Name {
    int dim, tag;
    std::string name;
  };
  struct Block {
    int dim, entity, type;
    std::vector<std::vector<std::int64_t>> elements;  // element tag, then its node tags
  };
  std::string version = "4.1";
  std::vector<Name> names;
  std::vector<std::pair<int, std::vector<int>>> curves;  // curve entity → physical tags
  std::vector<int> surface_groups;
  std::vector<std::pair<std::int64_t, std::array<double, 3>>> nodes;
  std::vector<Block> blocks;

  std::string write(bool binary) const {
    std::string out;
    auto text = [&](const std::string& s) { out += s; };
    auto size = [&](std::uint64_t v) {
      if (binary) {
        out.append(reinterpret_cast<const char*>(&v), 8);
      } else {
        out += std::to_string(v) + " ";
      }
    };
    auto integer = [&](std::int32_t v) {
      if (binary) {
        out.append(reinterpret_cast<const char*>(&v), 4);
      } else {
        out += std::to_string(v) + " ";
      }
    };
    auto real = [&](double v) {
      if (binary) {
        out.append(reinterpret_cast<const char*>(&v), 8);
      } else {
        char buffer[32];
        std::snprintf(buffer, sizeof buffer, "%.17g ", v);
        out += buffer;
      }
    };
    auto newline = [&]() {
      if (!binary) out += "\n";
    };
    text("$MeshFormat\n" + version + (binary ? " 1 8\n" : " 0 8\n"));
    if (binary) {
      const std::int32_t one = 1;
      out.append(reinterpret_cast<const char*>(&one), 4);
      text("\n");
    }
    text("$EndMeshFormat\n$PhysicalNames\n" + std::to_string(names.size()) + "\n");
    for (const auto& n : names) text(std::to_string(n.dim) + " " + std::to_string(n.tag) + " \"" + n.name + "\"\n");
    text("$EndPhysicalNames\n$Entities\n");
    size(0), size(curves.size()), size(1), size(0), newline();
    for (const auto& [tag, groups] : curves) {
      integer(tag);
      for (int k = 0; k < 6; ++k) real(0.0);
      size(groups.size());
      for (int g : groups) integer(g);
      size(0), newline();
    }
    integer(1);
    for (int k = 0; k < 6; ++k) real(0.0);
    size(surface_groups.size());
    for (int g : surface_groups) integer(g);
    size(0), newline();
    text(binary ? "\n$EndEntities\n$Nodes\n" : "$EndEntities\n$Nodes\n");
    size(1), size(nodes.size()), size(1), size(nodes.size()), newline();
    integer(2), integer(1), integer(0), size(nodes.size()), newline();
    for (const auto& node : nodes) size(static_cast<std::uint64_t>(node.first)), newline();
    for (const auto& node : nodes) real(node.second[0]), real(node.second[1]), real(node.second[2]), newline();
    text(binary ? "\n$EndNodes\n$Elements\n" : "$EndNodes\n$Elements\n");
    std::size_t n_elements = 0;
    for (const auto& b : blocks) n_elements += b.elements.size();
    size(blocks.size()), size(n_elements), size(1), size(100), newline();
    for (const auto& b : blocks) {
      integer(b.dim), integer(b.entity), integer(b.type), size(b.elements.size()), newline();
      for (const auto& e : b.elements) {
        for (auto v : e) size(static_cast<std::uint64_t>(v));
        newline();
      }
    }
    text(binary ? "\n$EndElements\n" : "$EndElements\n");
    return out;
  }
};

// The mesh of data/two_quads.msh: [0, 2] x [-1, 0] as two unit squares (tags 10, 11); curves 1 bottom, 2 right,
// 3 top, 4 left; physical curves 1 "absorbing" (1, 2, 4) and 2 "free_surface" (3), surface 3 "medium".
TestMsh two_quads() {
  TestMsh m;
  m.names = {{1, 1, "absorbing"}, {1, 2, "free_surface"}, {2, 3, "medium"}};
  m.curves = {{1, {1}}, {2, {1}}, {3, {2}}, {4, {1}}};
  m.surface_groups = {3};
  m.nodes = {{1, {0, -1, 0}}, {2, {1, -1, 0}}, {3, {2, -1, 0}}, {4, {0, 0, 0}}, {5, {1, 0, 0}}, {6, {2, 0, 0}}};
  m.blocks = {{1, 1, 1, {{1, 1, 2}, {2, 2, 3}}},
              {1, 2, 1, {{3, 3, 6}}},
              {1, 3, 1, {{4, 6, 5}, {5, 5, 4}}},
              {1, 4, 1, {{6, 4, 1}}},
              {2, 1, 3, {{10, 1, 2, 5, 4}, {11, 2, 3, 6, 5}}}};
  return m;
}

const GmshBoundaryGroups kGroups{{"absorbing"}, {"free_surface"}};

int count_tag(const GmshMesh& mesh, BoundaryTag tag) {
  int n = 0;
  for (const auto& edge : mesh.mesh.boundary_edges) n += edge.tag == tag ? 1 : 0;
  return n;
}

// Parses `m` in ASCII and in binary and requires both to fail with `message`.
void require_refused(const TestMsh& m, const GmshBoundaryGroups& groups, const std::string& message, int degree = 4) {
  for (const bool binary : {false, true}) {
    const std::string source = binary ? "bad.bin.msh" : "bad.msh";
    try {
      cosim::sem::parse_gmsh_mesh(m.write(binary), source, groups, degree);
      FAIL("accepted " << source << " (expected: " << message << ")");
    } catch (const cosim::Error& error) {
      std::printf("  %s\n", error.what());
      CHECK_THAT(error.what(), Contains(message) && Contains(source));
    }
  }
}

}  // namespace

TEST_CASE("Gmsh reader: hand-written ASCII file, and the same mesh in ASCII and binary", "[unit][gmsh]") {
  const GmshMesh file = cosim::sem::read_gmsh_mesh(kData + "two_quads.msh", kGroups, 4);
  const GmshMesh ascii = cosim::sem::parse_gmsh_mesh(two_quads().write(false), "two_quads (ASCII)", kGroups, 4);
  const GmshMesh binary = cosim::sem::parse_gmsh_mesh(two_quads().write(true), "two_quads (binary)", kGroups, 4);
  std::printf("two_quads.msh: %d elements, %d vertices, %zu boundary edges (%d absorbing, %d free), order %d\n",
              file.mesh.n_elements(), file.mesh.n_vertices(), file.mesh.boundary_edges.size(),
              count_tag(file, BoundaryTag::absorbing), count_tag(file, BoundaryTag::free_surface), file.order);
  for (const GmshMesh* m : {&file, &ascii, &binary}) {
    CHECK(m->mesh.n_elements() == 2);
    CHECK(m->mesh.n_vertices() == 6);
    CHECK(m->order == 1);
    CHECK(!m->mesh.is_curved());
    CHECK(m->element_tags == std::vector<std::int64_t>{10, 11});
    CHECK(m->mesh.boundary_edges.size() == 6);
    CHECK(count_tag(*m, BoundaryTag::absorbing) == 4);
    CHECK(count_tag(*m, BoundaryTag::free_surface) == 2);
    REQUIRE(m->curves.size() == 2);
    CHECK(m->curves[0].name == "absorbing");
    CHECK(m->curves[0].n_edges == 4);
    CHECK(m->curves[1].name == "free_surface");
    CHECK(m->curves[1].n_edges == 2);
    CHECK(m->mesh.vertices == file.mesh.vertices);
    CHECK(m->mesh.elements == file.mesh.elements);
  }
  CHECK(!ascii.binary);
  CHECK(binary.binary);
  // Every free edge is on z = 0, every absorbing edge is not.
  cosim::sem::SpectralMesh spectral(file.mesh, 4);
  for (const auto& edge : file.mesh.boundary_edges) {
    const auto mid = spectral.map_to_physical(edge.element, edge.local_edge % 2 == 0 ? 0.0 : (edge.local_edge == 1 ? 1.0 : -1.0),
                                              edge.local_edge % 2 == 1 ? 0.0 : (edge.local_edge == 0 ? -1.0 : 1.0));
    CHECK((edge.tag == BoundaryTag::free_surface) == (std::abs(mid[1]) < 1e-15));
  }
  double area = 0.0;
  for (int e = 0; e < spectral.n_elements(); ++e) {
    for (int q = 0; q < spectral.points_per_element(); ++q) area += spectral.jacobian_weight(e, q);
  }
  std::printf("  area by GLL quadrature %.17g (exact 2)\n", area);
  CHECK(area == Approx(2.0).epsilon(1e-14));
}

TEST_CASE("Gmsh reader: a curved 9-node quadrangle puts its GLL points on the curve", "[unit][gmsh]") {
  // data/curved_quad.msh: [-1, 1] x [-1, top], top z = h (1 - x²) with h = 0.25 (mid node (0, h)), one element.
  const GmshBoundaryGroups groups{{"absorbing"}, {"free_surface"}};
  const GmshMesh m = cosim::sem::read_gmsh_mesh(kData + "curved_quad.msh", groups, 6);
  REQUIRE(m.mesh.n_elements() == 1);
  CHECK(m.order == 2);
  CHECK(m.mesh.is_curved());
  CHECK(m.mesh.boundary_edges.size() == 4);
  CHECK(count_tag(m, BoundaryTag::free_surface) == 1);
  const double h = 0.25;
  for (const int degree : {2, 4, 6}) {
    cosim::sem::SpectralMesh spectral(m.mesh, degree);
    CHECK(!spectral.is_axis_aligned(0));
    double off_curve = 0.0;
    for (int i = 0; i <= degree; ++i) {
      const int g = spectral.global_index(0, i, degree);  // top edge, η = +1
      const double x = spectral.x()[static_cast<std::size_t>(g)];
      off_curve = std::max(off_curve, std::abs(spectral.z()[static_cast<std::size_t>(g)] - h * (1.0 - x * x)));
    }
    double area = 0.0;
    for (int e = 0; e < spectral.n_elements(); ++e) {
    for (int q = 0; q < spectral.points_per_element(); ++q) area += spectral.jacobian_weight(e, q);
  }
    const double exact = 2.0 + 4.0 * h / 3.0;
    // J of a biquadratic map has degree ≤ 3 in each variable: GLL of degree ≥ 2 integrates it exactly.
    std::printf("curved quad, degree %d: max |z - h(1-x^2)| on the top edge %.3e, area %.17g (exact %.17g, error %.2e)\n",
                degree, off_curve, area, exact, std::abs(area - exact));
    CHECK(off_curve < 1e-15);
    CHECK(std::abs(area - exact) < 1e-14);
    // Locating a point just below the curved top finds it (Newton on the biquadratic map).
    const double x0 = 0.3;
    const auto weights = spectral.interpolation_weights(x0, h * (1.0 - x0 * x0) - 1e-9);
    double z = 0.0;
    for (const auto& [g, w] : weights) z += w * spectral.z()[static_cast<std::size_t>(g)];
    CHECK(z == Approx(h * (1.0 - x0 * x0) - 1e-9).margin(1e-13));
  }
  // The point above the curve (inside the bounding box of the corners' chord? no: above the curve) is outside.
  cosim::sem::SpectralMesh spectral(m.mesh, 4);
  CHECK_THROWS_WITH(spectral.locate(0.9, 0.2), Contains("outside the mesh"));
}

TEST_CASE("Gmsh reader: refused meshes name the element or the group and the file", "[unit][gmsh]") {
  SECTION("triangle") {
    TestMsh m = two_quads();
    m.blocks.push_back({2, 1, 2, {{12, 1, 2, 5}}});
    require_refused(m, kGroups, "element 12 (Gmsh tag) is a 3-node triangle (type 2");
  }
  SECTION("second-order triangle") {
    TestMsh m = two_quads();
    m.blocks.push_back({2, 1, 9, {{13, 1, 2, 5, 1, 2, 5}}});
    require_refused(m, kGroups, "element 13 (Gmsh tag) is a 6-node triangle");
  }
  SECTION("8-node quadrangle") {
    TestMsh m = two_quads();
    m.blocks.back() = {2, 1, 16, {{10, 1, 2, 5, 4, 1, 2, 5, 4}}};
    require_refused(m, kGroups, "Mesh.SecondOrderIncomplete = 0");
  }
  SECTION("3-D element") {
    TestMsh m = two_quads();
    m.blocks.push_back({3, 1, 4, {{20, 1, 2, 5, 4}}});
    require_refused(m, kGroups, "element 20 (Gmsh tag) is a 4-node tetrahedron");
  }
  SECTION("inverted (clockwise) element") {
    TestMsh m = two_quads();
    m.blocks.back().elements[1] = {11, 2, 5, 6, 3};
    require_refused(m, kGroups, "element 11 (Gmsh tag, 4-node quadrangle) has a non-positive Jacobian");
    require_refused(m, kGroups, "inverted");
  }
  SECTION("self-intersecting (bow-tie) element") {
    TestMsh m = two_quads();
    m.blocks.back().elements[1] = {11, 2, 3, 5, 6};
    require_refused(m, kGroups, "element 11 (Gmsh tag, 4-node quadrangle) has a non-positive Jacobian");
    require_refused(m, kGroups, "degenerate or folded");
  }
  SECTION("collapsed corner") {
    TestMsh m = two_quads();
    m.nodes[5].second = {1, 0, 0};  // node 6 onto node 5
    require_refused(m, kGroups, "element 11 (Gmsh tag, 4-node quadrangle) has a non-positive Jacobian");
  }
  SECTION("9-node element folded by its curved edge, only at the GLL points of a high degree") {
    // Top mid node pulled down to z = -0.9: the corners stay convex but J < 0 near the top corners.
    std::string text = read_bytes(kData + "curved_quad.msh");
    const std::string from = "0 0.25 0\n";
    text.replace(text.find(from), from.size(), "0 -0.9 0\n");
    try {
      cosim::sem::parse_gmsh_mesh(text, "folded.msh", kGroups, 4);
      FAIL("accepted a folded element");
    } catch (const cosim::Error& error) {
      std::printf("  %s\n", error.what());
      CHECK_THAT(error.what(), Contains("folded.msh:") && Contains("element 7 (Gmsh tag, 9-node quadrangle) has a non-positive Jacobian") &&
                                   Contains("degenerate or folded"));
    }
  }
  SECTION("unknown physical group") {
    require_refused(two_quads(), {{"absorbing", "sponge"}, {"free_surface"}}, "physical group 'sponge' is not in");
    require_refused(two_quads(), {{"absorbing", "sponge"}, {"free_surface"}}, "its physical curves are 'absorbing', 'free_surface'");
  }
  SECTION("physical curve named in neither list") {
    require_refused(two_quads(), {{"absorbing"}, {}}, "physical curve 'free_surface' (tag 2)");
    require_refused(two_quads(), {{"absorbing"}, {}}, "is named neither in absorbing nor in free_surface");
  }
  SECTION("boundary edge in no physical curve (missing group)") {
    TestMsh m = two_quads();
    m.curves[1].second.clear();  // the right side
    require_refused(m, kGroups, "element 11 (Gmsh tag, 4-node quadrangle): its boundary edge 1 from (2, -1) to (2, 0) m is in no physical curve");
  }
  SECTION("no physical curve at all") {
    TestMsh m = two_quads();
    m.names = {{2, 3, "medium"}};
    for (auto& c : m.curves) c.second.clear();
    require_refused(m, kGroups, "it has no physical curve");
  }
  SECTION("a surface named as a boundary") {
    require_refused(two_quads(), {{"absorbing", "medium"}, {"free_surface"}}, "physical group 'medium'");
    require_refused(two_quads(), {{"absorbing", "medium"}, {"free_surface"}}, "has dimension 2");
  }
  SECTION("a group in both lists") {
    require_refused(two_quads(), {{"absorbing"}, {"free_surface", "absorbing"}}, "physical curve 'absorbing'");
    require_refused(two_quads(), {{"absorbing"}, {"free_surface", "absorbing"}}, "is named twice");
  }
  SECTION("unnamed physical curves are named by their tag") {
    TestMsh m = two_quads();
    m.names = {{2, 3, "medium"}};
    const GmshMesh g = cosim::sem::parse_gmsh_mesh(m.write(false), "unnamed.msh", {{"1"}, {"2"}}, 4);
    CHECK(count_tag(g, BoundaryTag::free_surface) == 2);
    require_refused(m, {{"1"}, {"7"}}, "physical group '7' is not in");
  }
  SECTION("a boundary line inside the mesh") {
    TestMsh m = two_quads();
    m.blocks[2].elements.push_back({7, 2, 5});
    require_refused(m, kGroups, "element 7 (Gmsh tag, 2-node line) of physical curve 'free_surface' (tag 2) from (1, -1) to (1, 0) m lies inside the mesh");
  }
  SECTION("an edge both absorbing and free") {
    TestMsh m = two_quads();
    m.blocks[2].elements.push_back({7, 3, 6});  // the right side again, in the free curve
    require_refused(m, kGroups, "an edge is either absorbing or free");
  }
  SECTION("missing node") {
    TestMsh m = two_quads();
    m.blocks.back().elements[1] = {11, 2, 3, 99, 5};
    require_refused(m, kGroups, "element 11 (Gmsh tag, 4-node quadrangle) refers to node 99");
  }
  SECTION("node off the plane z = 0") {
    TestMsh m = two_quads();
    m.nodes[4].second[2] = 0.5;
    require_refused(m, kGroups, "node 5 has z = 0.5: the mesh must lie in the plane z = 0");
  }
  SECTION("format version") {
    TestMsh m = two_quads();
    m.version = "2.2";
    require_refused(m, kGroups, "MSH format version 2.2 is not supported: write version 4.1");
  }
  SECTION("no quadrangle") {
    TestMsh m = two_quads();
    m.blocks.pop_back();
    require_refused(m, kGroups, "no quadrangle in $Elements");
  }
}

TEST_CASE("Gmsh reader: every truncation and a corrupted count give an error, never a crash", "[unit][gmsh]") {
  for (const bool binary : {false, true}) {
    const std::string full = two_quads().write(binary);
    int n_errors = 0;
    for (std::size_t length = 0; length < full.size(); ++length) {
      try {
        cosim::sem::parse_gmsh_mesh(full.substr(0, length), "cut.msh", kGroups, 4);
      } catch (const cosim::Error& error) {
        ++n_errors;
        if (std::strstr(error.what(), "cut.msh") == nullptr) FAIL("message without the file name: " << error.what());
      }
    }
    std::printf("%s: %d of %zu truncations refused with a message naming the file\n", binary ? "binary" : "ASCII",
                n_errors, full.size());
    // A file cut right after "$EndElements" minus its final newline is still complete.
    CHECK(n_errors >= static_cast<int>(full.size()) - 1);
  }
  // A huge node count in binary.
  std::string bytes = two_quads().write(true);
  const std::size_t at = bytes.find("$Nodes\n") + 7 + 8;  // second size_t: the number of nodes
  const std::uint64_t huge = std::uint64_t{1} << 60;
  std::memcpy(&bytes[at], &huge, 8);
  CHECK_THROWS_WITH(cosim::sem::parse_gmsh_mesh(bytes, "huge.msh", kGroups, 4), Contains("huge.msh: byte") && Contains("invalid number of nodes"));
  // Big-endian marker.
  bytes = two_quads().write(true);
  const std::int32_t swapped = 0x01000000;
  std::memcpy(&bytes[bytes.find(" 1 8\n") + 5], &swapped, 4);
  CHECK_THROWS_WITH(cosim::sem::parse_gmsh_mesh(bytes, "be.msh", kGroups, 4), Contains("only little-endian"));
}

TEST_CASE("[mesh] type = \"gmsh\": keys, relative path, errors at the key's location", "[unit][gmsh]") {
  const std::filesystem::path dir = std::filesystem::path(COSIM_BINARY_DIR) / "test_gmsh_config";
  std::filesystem::create_directories(dir / "meshes");
  std::filesystem::copy_file(kData + "two_quads.msh", dir / "meshes" / "two_quads.msh",
                             std::filesystem::copy_options::overwrite_existing);
  auto config_with = [&](const std::string& mesh_table) {
    const std::string text = "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n" +
                             mesh_table + "[time]\nduration = 0.01\ndt = \"auto\"\n";
    const std::filesystem::path file = dir / "run.toml";
    std::ofstream(file) << text;
    return cosim::sem::load_sem_config(file.string());
  };
  const auto config = config_with(
      "[mesh]\ntype = \"gmsh\"\nfile = \"meshes/two_quads.msh\"\ndegree = 3\nabsorbing = [\"absorbing\"]\n"
      "free_surface = [\"free_surface\"]\n");
  REQUIRE(config.gmsh_mesh.has_value());
  CHECK(config.mesh.degree == 3);
  CHECK(config.gmsh_mesh->mesh->mesh.n_elements() == 2);
  CHECK(std::filesystem::equivalent(config.gmsh_mesh->path, dir / "meshes" / "two_quads.msh"));
  const std::string resolved = cosim::sem::to_toml(config, 1e-4);
  CHECK_THAT(resolved, Contains("type = \"gmsh\"") && Contains("free_surface = [\"free_surface\"]"));
  std::printf("resolved [mesh]:\n%s\n", resolved.substr(resolved.find("[mesh]"), 260).c_str());

  auto refused = [&](const std::string& mesh_table, const std::string& message) {
    try {
      config_with(mesh_table);
      FAIL("accepted: " << mesh_table);
    } catch (const cosim::ConfigError& error) {
      std::printf("  %s\n", error.what());
      CHECK_THAT(error.what(), Contains("run.toml:") && Contains(message));
    }
  };
  refused("[mesh]\ntype = \"gmsh\"\nfile = \"meshes/two_quads.msh\"\nabsorbing = [\"absorbing\"]\n"
          "free_surface = [\"free_surface\"]\nelement_size = 20.0\n",
          "element_size");
  refused("[mesh]\ntype = \"gmsh\"\nfile = \"meshes/nowhere.msh\"\n", "cannot open the Gmsh mesh file");
  refused("[mesh]\ntype = \"gmsh\"\nfile = \"meshes/two_quads.msh\"\nabsorbing = [\"absorbin\"]\nfree_surface = [\"free_surface\"]\n",
          "key 'mesh.absorbing' = (an array): physical group 'absorbin' is not in");
  refused("[mesh]\ntype = \"gmsh\"\nfile = \"meshes/two_quads.msh\"\nabsorbing = [\"absorbing\"]\n",
          "physical curve 'free_surface' (tag 2)");
  refused("[mesh]\ntype = \"unstructured\"\n", "key 'mesh.type'");
  refused("[mesh]\ntype = \"gmsh\"\nfile = \"meshes/two_quads.msh\"\ndegree = 11\n", "key 'mesh.degree'");
}
