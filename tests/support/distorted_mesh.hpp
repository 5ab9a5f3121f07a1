#pragma once
// Test meshes: an 8 × 6 mesh of 25 m squares on [0, 200] × [−150, 0], and the same with every interior vertex
// moved at random by up to `fraction` of the element size (bilinear elements with non-parallel sides).
#include <random>

#include "cosim/sem/mesh.hpp"

namespace cosim::test {

inline sem::QuadMesh uniform_test_mesh() { return sem::make_rectangle_mesh(0.0, 200.0, -150.0, 0.0, 8, 6); }

inline sem::QuadMesh distorted_test_mesh(unsigned seed, double fraction) {
  sem::QuadMesh mesh = uniform_test_mesh();
  std::mt19937_64 generator(seed);
  std::uniform_real_distribution<double> offset(-fraction * 25.0, fraction * 25.0);
  for (auto& v : mesh.vertices) {
    const bool interior = v[0] > 1e-9 && v[0] < 200.0 - 1e-9 && v[1] > -150.0 + 1e-9 && v[1] < -1e-9;
    if (interior) {
      v[0] += offset(generator);
      v[1] += offset(generator);
    }
  }
  return mesh;
}

}  // namespace cosim::test
