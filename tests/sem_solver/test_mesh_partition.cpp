// The SEM's domain decomposition (sem_solver/include/cosim/sem/mesh_partition.hpp): whole element blocks per rank,
// balanced contiguous ranges, the source's elements on one rank, and halos that hold every element around each
// own element's points (what makes a rank's own points bitwise the serial run's; the MPI runs themselves are
// tests/sem_solver/test_sem_mpi.cpp).

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <set>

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
