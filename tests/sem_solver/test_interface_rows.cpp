// C1 in tensor-product form (sem_solver/include/cosim/sem/interface_rows.hpp) against the (point, weight) pairs
// of SpectralMesh::interpolation_weights, on a distorted mesh (the element maps are not affine).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "cosim/sem/interface_rows.hpp"
#include "cosim/sem/mesh.hpp"
#include "../support/distorted_mesh.hpp"


TEST_CASE("SEM interface rows in tensor form: C1 f and C1^T Lambda as the point weights give them",
          "[unit][sem][coupling]") {
  // Degree 4 (the rows' loops 8 wide) and 9 (11 wide).
  const int degree = GENERATE(4, 9);
  const cosim::sem::SpectralMesh mesh(cosim::test::distorted_test_mesh(11, 0.25), degree);
  // Rows at random points, some on element edges and vertices (a GLL node of two or four elements), and one
  // row another MPI rank would hold (element −1).
  std::mt19937_64 generator(5);
  std::uniform_real_distribution<double> ux(10.0, 190.0), uz(-140.0, -10.0);
  std::vector<double> x, z;
  for (int i = 0; i < 400; ++i) {
    x.push_back(ux(generator));
    z.push_back(uz(generator));
  }
  x.push_back(0.0);  // the left edge
  z.push_back(-75.0);
  x.push_back(200.0);  // a corner
  z.push_back(0.0);
  std::vector<cosim::sem::SpectralMesh::Location> locations;
  for (std::size_t i = 0; i < x.size(); ++i) locations.push_back(mesh.locate(x[i], z[i]));
  locations.push_back({});  // element −1
  const cosim::sem::InterfaceRows rows(mesh, locations);
  REQUIRE(rows.n_rows() == locations.size());

  // A smooth field and its values through the pair weights.
  std::vector<double> f(2 * static_cast<std::size_t>(mesh.n_points()));
  for (int g = 0; g < mesh.n_points(); ++g) {
    const double px = mesh.x()[static_cast<std::size_t>(g)], pz = mesh.z()[static_cast<std::size_t>(g)];
    f[2 * static_cast<std::size_t>(g)] = std::sin(px / 30.0) * std::cos(pz / 40.0);
    f[2 * static_cast<std::size_t>(g) + 1] = 1.0 + px * pz / 3e4;
  }
  std::vector<double> tensor(2 * rows.n_rows());
  rows.interpolate(f.data(), tensor.data());
  double worst = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    double px = 0.0, pz = 0.0;
    for (const auto& [point, w] : mesh.interpolation_weights(x[i], z[i])) {
      px += w * f[2 * static_cast<std::size_t>(point)];
      pz += w * f[2 * static_cast<std::size_t>(point) + 1];
    }
    worst = std::max({worst, std::abs(tensor[2 * i] - px), std::abs(tensor[2 * i + 1] - pz)});
    double one[2];
    rows.interpolate_row(i, f.data(), one);
    CHECK(one[0] == tensor[2 * i]);  // one row alone is the same as in the whole product
    CHECK(one[1] == tensor[2 * i + 1]);
  }
  std::printf("degree %d: max |C1 f (tensor) - C1 f (weights)| = %.2e (|f| <= 1.5)\n", degree, worst);
  CHECK(worst < 1e-14);  // sums of 25 terms of size <= 1.5 in another order: a few ulps
  CHECK(tensor[2 * x.size()] == 0.0);  // the row held elsewhere
  CHECK(tensor[2 * x.size() + 1] == 0.0);

  // C1ᵀ Λ at the rows' elements' points against the transposed weights.
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<double> lambda(2 * rows.n_rows());
  for (double& l : lambda) l = normal(generator);
  std::vector<double> force(2 * rows.points().size());
  rows.transpose(lambda.data(), force.data());
  std::vector<double> expected(2 * static_cast<std::size_t>(mesh.n_points()), 0.0);
  for (std::size_t i = 0; i < x.size(); ++i) {
    for (const auto& [point, w] : mesh.interpolation_weights(x[i], z[i])) {
      expected[2 * static_cast<std::size_t>(point)] += w * lambda[2 * i];
      expected[2 * static_cast<std::size_t>(point) + 1] += w * lambda[2 * i + 1];
    }
  }
  double transpose_worst = 0.0, transpose_scale = 0.0;
  std::vector<char> listed(static_cast<std::size_t>(mesh.n_points()), 0);
  CHECK(std::is_sorted(rows.points().begin(), rows.points().end()));
  for (std::size_t p = 0; p < rows.points().size(); ++p) {
    const auto g = static_cast<std::size_t>(rows.points()[p]);
    listed[g] = 1;
    for (int c = 0; c < 2; ++c) {
      transpose_worst = std::max(transpose_worst, std::abs(force[2 * p + c] - expected[2 * g + c]));
      transpose_scale = std::max(transpose_scale, std::abs(expected[2 * g + c]));
    }
  }
  // Every point the weights reach is listed (the rows' elements' points are a superset).
  for (std::size_t g = 0; g < listed.size(); ++g) {
    if (expected[2 * g] != 0.0 || expected[2 * g + 1] != 0.0) CHECK(listed[g] == 1);
  }
  std::printf("C1^T Lambda at %zu points: max |tensor - weights| / max = %.2e\n", rows.points().size(),
              transpose_worst / transpose_scale);
  CHECK(transpose_worst < 1e-14 * transpose_scale);

  // The elements of a point summed in another order (order_keys reversed): the same to round-off.
  std::vector<std::int64_t> reversed(static_cast<std::size_t>(mesh.n_elements()));
  for (int e = 0; e < mesh.n_elements(); ++e) reversed[static_cast<std::size_t>(e)] = mesh.n_elements() - e;
  const cosim::sem::InterfaceRows reordered(mesh, locations, reversed);
  REQUIRE(reordered.points() == rows.points());
  std::vector<double> reordered_force(force.size());
  reordered.transpose(lambda.data(), reordered_force.data());
  for (std::size_t k = 0; k < force.size(); ++k) CHECK(std::abs(reordered_force[k] - force[k]) <= 1e-14 * transpose_scale);
  CHECK(rows.memory_bytes() > 0);
}
