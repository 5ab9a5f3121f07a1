// The SEM around a DEM patch (sem_solver/src/overlap_hole.cpp, element_locator.cpp): the hole cut by the patch's
// geometry from any quad mesh, the same mesh as the structured mesher's own mask; the patch checked against the
// mesh's boundary; point location by buckets against a scan of every element.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cosim/common/error.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/sem/element_locator.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/overlap_hole.hpp"

namespace {

using cosim::PartitionOfUnity;
using cosim::sem::BoundaryTag;
using cosim::sem::QuadMesh;

// The minimum over the element of the depth in the patch, sampled densely (a check of the exact edge minima).
double sampled_min_depth(const QuadMesh& mesh, int element, const PartitionOfUnity& pu) {
  double lowest = 1e300;
  for (int i = 0; i <= 40; ++i) {
    for (int j = 0; j <= 40; ++j) {
      const auto p = mesh.map(element, -1.0 + i / 20.0, -1.0 + j / 20.0);
      lowest = std::min(lowest, pu.depth_in_patch(p.x, p.z));
    }
  }
  return lowest;
}

// A structured mesh with its interior vertices moved at random (straight-sided, distorted elements).
QuadMesh distorted_mesh(unsigned seed) {
  QuadMesh mesh = cosim::sem::make_rectangle_mesh(0.0, 400.0, -300.0, 0.0, 20, 15);
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> shift(-4.0, 4.0);
  for (auto& v : mesh.vertices) {
    if (v[0] > 0.0 && v[0] < 400.0 && v[1] > -300.0 && v[1] < 0.0) {
      v[0] += shift(generator);
      v[1] += shift(generator);
    }
  }
  return mesh;
}

}  // namespace

TEST_CASE("SEM hole: the structured mesher's mask and the geometric cut give the same mesh", "[unit][sem][coupling]") {
  // The Lamb configurations' patch in a coarse box: the hole follows element edges.
  PartitionOfUnity pu = PartitionOfUnity::rectangle(300.0, 900.0, -400.0, 0.0, {"top"});
  pu.overlap_width = 60.0;
  const QuadMesh full = cosim::sem::make_rectangle_mesh(-2000.0, 2000.0, -2000.0, 0.0, 200, 100);
  const std::vector<bool> removed = cosim::sem::hole_elements(full, pu);
  const QuadMesh cut = cosim::sem::remove_elements(full, removed);
  const QuadMesh masked = cosim::sem::make_rectangle_mesh(-2000.0, 2000.0, -2000.0, 0.0, 200, 100, removed);
  std::size_t n_removed = 0;
  for (const bool r : removed) n_removed += r ? 1 : 0;
  std::printf("hole: %zu elements of 20 m removed (the DEM-only region [360, 840] x [-340, 0] holds 24 x 17)\n",
              n_removed);
  CHECK(n_removed == 24 * 17);
  REQUIRE(cut.n_elements() == masked.n_elements());
  CHECK(cut.vertices == masked.vertices);
  CHECK(cut.elements == masked.elements);
  REQUIRE(cut.boundary_edges.size() == masked.boundary_edges.size());
  for (std::size_t k = 0; k < cut.boundary_edges.size(); ++k) {
    CHECK(cut.boundary_edges[k].element == masked.boundary_edges[k].element);
    CHECK(cut.boundary_edges[k].local_edge == masked.boundary_edges[k].local_edge);
    CHECK(cut.boundary_edges[k].tag == masked.boundary_edges[k].tag);
  }
}

TEST_CASE("SEM hole: a tilted patch removes exactly the elements lying wholly in its DEM-only region",
          "[unit][sem][coupling]") {
  // A band dipping 30 degrees, buried, over distorted straight-sided elements and over curved ones.
  const double pi = 3.14159265358979323846, dip = 30.0 * pi / 180.0;
  const double ux = std::cos(dip), uz = -std::sin(dip), nx = std::sin(dip), nz = std::cos(dip);
  const double cx = 200.0, cz = -150.0, h = 60.0, l = 130.0;
  PartitionOfUnity pu = PartitionOfUnity::polygon({{cx - l * ux - h * nx, cz - l * uz - h * nz},
                                                   {cx + l * ux - h * nx, cz + l * uz - h * nz},
                                                   {cx + l * ux + h * nx, cz + l * uz + h * nz},
                                                   {cx - l * ux + h * nx, cz - l * uz + h * nz}});
  pu.overlap_width = 25.0;
  pu.validate();
  QuadMesh curved = distorted_mesh(7);
  // Curve every edge a little (9-node elements): the middle nodes off the chords by up to 1.5 m.
  std::mt19937 generator(3);
  std::uniform_real_distribution<double> bulge(-1.5, 1.5);
  std::map<std::pair<int, int>, std::array<double, 2>> middles;
  for (int e = 0; e < curved.n_elements(); ++e) {
    std::array<std::array<double, 2>, 5> nodes{};
    const auto& v = curved.elements[static_cast<std::size_t>(e)];
    for (int k = 0; k < 4; ++k) {
      const auto key = std::minmax(v[k], v[(k + 1) % 4]);
      auto it = middles.find(key);
      if (it == middles.end()) {
        const auto& a = curved.vertices[static_cast<std::size_t>(v[k])];
        const auto& b = curved.vertices[static_cast<std::size_t>(v[(k + 1) % 4])];
        const bool outer = (a[0] == b[0] && (a[0] == 0.0 || a[0] == 400.0)) || (a[1] == b[1] && (a[1] == 0.0 || a[1] == -300.0));
        const double d = outer ? 0.0 : bulge(generator);
        it = middles.emplace(key, std::array<double, 2>{0.5 * (a[0] + b[0]) + d, 0.5 * (a[1] + b[1]) - d}).first;
      }
      nodes[static_cast<std::size_t>(k)] = it->second;
    }
    double xc = 0.0, zc = 0.0;
    for (int a = 0; a < 4; ++a) {
      xc += 0.25 * curved.vertices[static_cast<std::size_t>(v[a])][0];
      zc += 0.25 * curved.vertices[static_cast<std::size_t>(v[a])][1];
    }
    nodes[4] = {xc, zc};
    curved.curved_nodes.push_back(nodes);
  }
  for (const QuadMesh* mesh : {static_cast<const QuadMesh*>(nullptr), static_cast<const QuadMesh*>(&curved)}) {
    const QuadMesh straight = distorted_mesh(7);
    const QuadMesh& m = mesh == nullptr ? straight : *mesh;
    const std::vector<bool> removed = cosim::sem::hole_elements(m, pu);
    std::size_t n_removed = 0, wrong = 0;
    for (int e = 0; e < m.n_elements(); ++e) {
      const double lowest = sampled_min_depth(m, e, pu);
      const bool wholly_inside = lowest >= pu.overlap_width;
      n_removed += removed[static_cast<std::size_t>(e)] ? 1 : 0;
      // A dense sample can miss the exact minimum by a hair: only elements clear of Γ1 by 1 cm are judged.
      if (std::abs(lowest - pu.overlap_width) > 0.01 && wholly_inside != removed[static_cast<std::size_t>(e)]) ++wrong;
    }
    std::printf("%s elements: %zu removed, %zu misjudged against a 41 x 41 sample of each\n",
                mesh == nullptr ? "straight" : "curved", n_removed, wrong);
    CHECK(n_removed > 10);
    CHECK(wrong == 0);
    const QuadMesh cut = cosim::sem::remove_elements(m, removed);
    CHECK(cut.n_elements() == m.n_elements() - static_cast<int>(n_removed));
    std::size_t n_hole_edges = 0;
    for (const auto& edge : cut.boundary_edges) n_hole_edges += edge.tag == BoundaryTag::interior_hole ? 1 : 0;
    CHECK(n_hole_edges >= 4);
    CHECK(cut.is_curved() == m.is_curved());
  }
}

TEST_CASE("SEM hole: the patch is checked against the mesh's boundary", "[unit][sem][coupling]") {
  const QuadMesh mesh = cosim::sem::make_rectangle_mesh(-400.0, 800.0, -400.0, 0.0, 60, 20);
  const std::vector<BoundaryTag> absorbing = {BoundaryTag::left, BoundaryTag::right, BoundaryTag::bottom};
  auto message = [&](const PartitionOfUnity& pu) -> std::string {
    try {
      cosim::sem::check_patch_against_mesh(mesh, absorbing, pu, "run.toml: [coupling.overlap]");
    } catch (const cosim::Error& error) {
      std::printf("  message: %s\n", error.what());
      return error.what();
    }
    return "";
  };
  PartitionOfUnity surface = PartitionOfUnity::rectangle(200.0, 400.0, -100.0, 0.0, {"top"});
  surface.overlap_width = 20.0;
  CHECK(message(surface).empty());
  PartitionOfUnity buried = PartitionOfUnity::rectangle(200.0, 400.0, -100.0, -20.0);
  buried.overlap_width = 20.0;
  CHECK(message(buried).empty());
  CHECK_THAT(message(PartitionOfUnity::rectangle(200.0, 400.0, -100.0, 0.0)),
             Catch::Contains("run.toml: [coupling.overlap]") && Catch::Contains("its free surface") &&
                 Catch::Contains("free_surface = [\"top\"]"));
  CHECK_THAT(message(PartitionOfUnity::rectangle(200.0, 400.0, -100.0, -20.0, {"top"})),
             Catch::Contains("lies inside the medium") && Catch::Contains("remove it from free_surface"));
  CHECK_THAT(message(PartitionOfUnity::rectangle(200.0, 900.0, -100.0, 0.0, {"top"})),
             Catch::Contains("is not inside the SEM mesh") && Catch::Contains("move the patch into the mesh"));
  CHECK_THAT(message(PartitionOfUnity::rectangle(200.0, 400.0, -400.0, 0.0, {"top", "bottom"})),
             Catch::Contains("Stacey absorbing edge"));
  // A polygon whose side 2 lies on the surface: listed by number.
  const PartitionOfUnity fault = PartitionOfUnity::polygon({{300.0, -200.0}, {400.0, -200.0}, {500.0, 0.0}, {400.0, 0.0}}, {2});
  CHECK(message(fault).empty());
  CHECK_THAT(message(PartitionOfUnity::polygon({{300.0, -200.0}, {400.0, -200.0}, {500.0, 0.0}, {400.0, 0.0}})),
             Catch::Contains("side '2'") && Catch::Contains("free_surface = [2]"));
}

TEST_CASE("element locator: buckets give the scan's answer, the lowest element on shared edges", "[unit][sem]") {
  const QuadMesh mesh = distorted_mesh(11);
  const cosim::sem::ElementLocator locator(mesh);
  std::mt19937 generator(5);
  std::uniform_real_distribution<double> x(-20.0, 420.0), z(-320.0, 20.0);
  std::size_t n_inside = 0, wrong = 0;
  for (int k = 0; k < 20000; ++k) {
    const double px = k < 2000 ? 20.0 * (k % 21) : x(generator);  // shared vertices and edges too
    const double pz = k < 2000 ? -20.0 * ((k / 21) % 16) : z(generator);
    const auto found = locator.locate(mesh, px, pz);
    int scan = -1;
    for (int e = 0; e < mesh.n_elements() && scan < 0; ++e) {
      double xi = 0.0, eta = 0.0;
      const auto& box = locator.element_box(e);
      const double tol = 1e-10 * 440.0;
      if (px < box[0] - tol || px > box[1] + tol || pz < box[2] - tol || pz > box[3] + tol) continue;
      if (cosim::sem::invert_element_map(mesh, e, std::max(box[1] - box[0], box[3] - box[2]), px, pz, xi, eta)) scan = e;
    }
    n_inside += found ? 1 : 0;
    if ((found ? found->element : -1) != scan) ++wrong;
  }
  std::printf("element locator: %zu of 20000 points inside, %zu differ from the scan\n", n_inside, wrong);
  CHECK(wrong == 0);
  CHECK(n_inside > 10000);
  CHECK_FALSE(locator.locate(mesh, std::nan(""), 0.0).has_value());
}
