// The SEM's domain decomposition (sem_solver/include/cosim/sem/mesh_partition.hpp): whole element blocks per rank,
// balanced contiguous ranges, the source's elements on one rank, and halos that hold every element around each
// own element's points (what makes a rank's own points bitwise the serial run's; the MPI runs themselves are
// tests/sem_solver/test_sem_mpi.cpp).

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <cstdio>
#include <map>
#include <set>
#include <utility>

#include "cosim/common/error.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/mesh_partition.hpp"

using cosim::sem::extract_part;
using cosim::sem::partition_elements;

TEST_CASE("Mesh partition: whole blocks in balanced contiguous ranges, halos with every neighbour of the own elements",
          "[unit][mpi]") {
  const cosim::sem::QuadMesh mesh = cosim::sem::make_rectangle_mesh(-800.0, 1600.0, -1000.0, 0.0, 120, 50);
  const int block = cosim::sem::ElasticOperator::block_elements();
  for (const int n_parts : {1, 2, 3, 5}) {
    const std::vector<int> part = partition_elements(mesh, n_parts, block);
    REQUIRE(part.size() == 6000u);
    std::vector<int> count(static_cast<std::size_t>(n_parts), 0);
    for (int e = 0; e < mesh.n_elements(); ++e) {
      CHECK(part[static_cast<std::size_t>(e)] == part[static_cast<std::size_t>(e - e % block)]);  // whole blocks
      if (e > 0) CHECK(part[static_cast<std::size_t>(e)] >= part[static_cast<std::size_t>(e - 1)]);  // ranges
      ++count[static_cast<std::size_t>(part[static_cast<std::size_t>(e)])];
    }
    for (const int c : count) CHECK(std::abs(c - mesh.n_elements() / n_parts) <= block);  // balanced to a block
    for (int p = 0; p < n_parts; ++p) {
      const cosim::sem::MeshPart local = extract_part(mesh, part, p, block);
      CHECK(local.n_own() == count[static_cast<std::size_t>(p)]);
      CHECK(std::is_sorted(local.global_element.begin(), local.global_element.end()));
      const std::set<int> held(local.global_element.begin(), local.global_element.end());
      // Every element sharing a vertex with an own element is held (so an own element's points see all theirs).
      std::set<int> own_vertices;
      for (std::size_t k = 0; k < local.own.size(); ++k) {
        if (local.own[k] == 0) continue;
        for (const int v : mesh.elements[static_cast<std::size_t>(local.global_element[k])]) own_vertices.insert(v);
      }
      for (int e = 0; e < mesh.n_elements(); ++e) {
        const auto& quad = mesh.elements[static_cast<std::size_t>(e)];
        const bool neighbour = std::any_of(quad.begin(), quad.end(), [&](int v) { return own_vertices.count(v) > 0; });
        if (neighbour) CHECK(held.count(e) == 1);
      }
      // The halo is made of whole blocks.
      for (const int e : local.global_element) {
        for (int f = e - e % block; f < std::min(mesh.n_elements(), e - e % block + block); ++f) CHECK(held.count(f) == 1);
      }
    }
  }
}

TEST_CASE("Mesh partition: the elements around a source stay on one rank, even on a cut", "[unit][mpi]") {
  const cosim::sem::QuadMesh mesh = cosim::sem::make_rectangle_mesh(0.0, 100.0, 0.0, 100.0, 10, 10);
  // 100 elements in blocks of 1 (the unit of the test), 2 parts: the cut is at element 50, between rows 4 and 5
  // (z = 50 m). A source at the vertex (50, 50) m is held by elements 44, 45, 54, 55.
  const std::vector<int> free_cut = partition_elements(mesh, 2, 1);
  REQUIRE(free_cut[44] != free_cut[55]);
  const std::vector<int> part = partition_elements(mesh, 2, 1, {{50.0, 50.0}});
  for (const int e : {33, 34, 35, 36, 43, 44, 45, 46, 53, 54, 55, 56, 63, 64, 65, 66}) {  // holders and neighbours
    CHECK(part[static_cast<std::size_t>(e)] == part[44]);
  }
}

TEST_CASE("Mesh partition: more ranks than element blocks is refused, saying so", "[unit][mpi][bad_input]") {
  const cosim::sem::QuadMesh mesh = cosim::sem::make_rectangle_mesh(0.0, 100.0, 0.0, 100.0, 4, 4);
  CHECK_THROWS_WITH(partition_elements(mesh, 3, 8), Catch::Contains("too few for 3 ranks"));
}

TEST_CASE("Mesh partition by METIS (Gmsh meshes): whole blocks, every part used, the same partition on every call, "
          "the source's elements together",
          "[unit][mpi]") {
  // A mesh whose element order is not spatial (the elements of a structured mesh, shuffled deterministically):
  // ranges of it would be scattered, the graph partition is not.
  cosim::sem::QuadMesh mesh = cosim::sem::make_rectangle_mesh(0.0, 640.0, 0.0, 320.0, 32, 16);
  for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
    std::swap(mesh.elements[e], mesh.elements[(e * 7919) % mesh.elements.size()]);
  }
  mesh.boundary_edges.clear();
  const int block = 4;
  const auto method = cosim::sem::PartitionMethod::graph;
  const std::vector<int> part = partition_elements(mesh, 4, block, {{320.0, 160.0}}, method);
  CHECK(part == partition_elements(mesh, 4, block, {{320.0, 160.0}}, method));
  std::vector<int> count(4, 0);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    CHECK(part[static_cast<std::size_t>(e)] == part[static_cast<std::size_t>(e - e % block)]);
    ++count[static_cast<std::size_t>(part[static_cast<std::size_t>(e)])];
  }
  for (const int c : count) CHECK(c > 0);
  // The elements holding (320, 160) m (a vertex of four elements) are on one rank.
  std::set<int> parts_at_source;
  for (int e = 0; e < mesh.n_elements(); ++e) {
    for (const int v : mesh.elements[static_cast<std::size_t>(e)]) {
      const auto& p = mesh.vertices[static_cast<std::size_t>(v)];
      if (p[0] == 320.0 && p[1] == 160.0) parts_at_source.insert(part[static_cast<std::size_t>(e)]);
    }
  }
  CHECK(parts_at_source.size() == 1);
  // Compact parts: the cut (element pairs sharing an edge across parts) is far below that of the shuffled ranges.
  auto cut_edges = [&](const std::vector<int>& p) {
    std::map<std::pair<int, int>, int> edge_owner;
    int cut = 0;
    for (int e = 0; e < mesh.n_elements(); ++e) {
      const auto& q = mesh.elements[static_cast<std::size_t>(e)];
      for (int k = 0; k < 4; ++k) {
        const auto key = std::minmax(q[static_cast<std::size_t>(k)], q[static_cast<std::size_t>((k + 1) % 4)]);
        const auto [it, inserted] = edge_owner.emplace(key, e);
        if (!inserted && p[static_cast<std::size_t>(it->second)] != p[static_cast<std::size_t>(e)]) ++cut;
      }
    }
    return cut;
  };
  const int graph_cut = cut_edges(part), range_cut = cut_edges(partition_elements(mesh, 4, block));
  std::printf("METIS partition of a shuffled 32 x 16 mesh into 4: %d cut edges (ranges of the element order: %d)\n",
              graph_cut, range_cut);
  CHECK(graph_cut * 4 < range_cut);
}
