// The SEM's moment-tensor source (sem_model.hpp, mesh.hpp basis_gradients): the equivalent nodal forces
// F_g = T·∇φ_g(x_s) do the work T : G in any linear field u = G x (exact for straight elements, distorted or
// not, at every degree, and for curved ones at degree ≥ 2), sum to zero and have no moment for a symmetric
// T; the gradients are those of the interpolation (finite differences); on an edge or a vertex they are the
// angle-weighted mean of the elements' (mirror-symmetric forces at a vertex of a uniform mesh).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/problem_config.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/sem_model.hpp"
#include "../support/distorted_mesh.hpp"

namespace {

using cosim::sem::SpectralMesh;
using Tensor = std::array<std::array<double, 2>, 2>;

// An 8 × 6 mesh of 25 m squares on [0, 200] × [−150, 0].
cosim::sem::QuadMesh uniform_mesh() { return cosim::test::uniform_test_mesh(); }

// The same with every interior vertex moved by up to 30 % of the element size (bilinear, non-parallel sides).
cosim::sem::QuadMesh distorted_mesh() { return cosim::test::distorted_test_mesh(7, 0.3); }

// Curved 9-node elements: the uniform mesh under the smooth map (x, z) → (x + 6 sin(z/40), z + 5 sin(x/35)),
// edge midpoints and centres mapped too (shared midpoints agree: the same point maps to the same point).
std::array<double, 2> bend(double x, double z) { return {x + 6.0 * std::sin(z / 40.0), z + 5.0 * std::sin(x / 35.0)}; }

cosim::sem::QuadMesh curved_mesh() {
  cosim::sem::QuadMesh straight = uniform_mesh();
  cosim::sem::QuadMesh mesh = straight;
  for (auto& v : mesh.vertices) v = bend(v[0], v[1]);
  for (const auto& element : straight.elements) {
    std::array<std::array<double, 2>, 4> c;
    for (int k = 0; k < 4; ++k) c[k] = straight.vertices[static_cast<std::size_t>(element[k])];
    std::array<std::array<double, 2>, 5> nodes;
    for (int k = 0; k < 4; ++k) {
      const auto& a = c[k];
      const auto& b = c[(k + 1) % 4];
      nodes[k] = bend(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
    }
    nodes[4] = bend(0.25 * (c[0][0] + c[1][0] + c[2][0] + c[3][0]), 0.25 * (c[0][1] + c[1][1] + c[2][1] + c[3][1]));
    mesh.curved_nodes.push_back(nodes);
  }
  return mesh;
}

struct ForceChecks {
  double work_error = 0.0;    ///< |Σ F·G(x − x_s) − T:G| / Σ |F||x − x_s||G|
  double net_force = 0.0;     ///< |Σ F| / Σ |F|
  double net_moment = 0.0;    ///< |Σ (x − x_s) × F| / Σ |F||x − x_s|
};

ForceChecks check_forces(const SpectralMesh& mesh, double xs, double zs, const Tensor& tensor,
                         const std::array<double, 4>& g) {
  cosim::PointSource source;
  source.mechanism = cosim::SourceMechanism::moment_tensor;
  source.tensor = tensor;
  double work = 0.0, work_scale = 0.0, fx = 0.0, fz = 0.0, f_scale = 0.0, moment = 0.0, moment_scale = 0.0;
  const double g_norm = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3]);
  for (const auto& gradient : mesh.basis_gradients(xs, zs)) {
    const auto f = source.moment_nodal_force(gradient.d_dx, gradient.d_dz);
    const double dx = mesh.x()[static_cast<std::size_t>(gradient.point)] - xs;
    const double dz = mesh.z()[static_cast<std::size_t>(gradient.point)] - zs;
    const double ux = g[0] * dx + g[1] * dz;  // u = G (x − x_s): the same work as G x, since Σ F = 0
    const double uz = g[2] * dx + g[3] * dz;
    const double f_norm = std::hypot(f[0], f[1]);
    const double r = std::hypot(dx, dz);
    work += f[0] * ux + f[1] * uz;
    work_scale += f_norm * r * g_norm;
    fx += f[0];
    fz += f[1];
    f_scale += f_norm;
    moment += dx * f[1] - dz * f[0];
    moment_scale += f_norm * r;
  }
  const double expected = tensor[0][0] * g[0] + tensor[0][1] * g[1] + tensor[1][0] * g[2] + tensor[1][1] * g[3];
  return {std::abs(work - expected) / work_scale, std::hypot(fx, fz) / f_scale, std::abs(moment) / moment_scale};
}

}  // namespace

TEST_CASE("SEM moment source: work T:G in a linear field, no net force, no moment", "[unit][sem][source]") {
  const std::array<double, 4> gradient{0.37, -1.21, 0.83, 0.55};  // G = [[gxx, gxz], [gzx, gzz]], not symmetric
  const Tensor explosion{{{1.0, 0.0}, {0.0, 1.0}}};
  const Tensor general{{{0.7, -1.3}, {-1.3, 0.4}}};
  // Source points of the uniform mesh: inside an element, on an edge, at a vertex (the distorted and curved
  // meshes move the vertex at (100, −75), so there these points are generic, edge-free or not).
  const std::vector<std::array<double, 2>> points{{63.7, -41.3}, {75.0, -41.3}, {100.0, -75.0}, {0.0, -20.0}};
  struct Case {
    const char* name;
    cosim::sem::QuadMesh mesh;
    int min_degree;
  };
  // Curved elements at degree 1 cannot represent their own geometry (x is biquadratic): degree ≥ 2 there.
  const std::vector<Case> cases{{"uniform", uniform_mesh(), 1}, {"distorted", distorted_mesh(), 1}, {"curved", curved_mesh(), 2}};
  for (const Case& c : cases) {
    ForceChecks worst;
    for (int degree = c.min_degree; degree <= 10; ++degree) {
      const SpectralMesh mesh(c.mesh, degree);
      for (const auto& p : points) {
        for (const Tensor& t : {explosion, general}) {
          const ForceChecks checks = check_forces(mesh, p[0], p[1], t, gradient);
          worst.work_error = std::max(worst.work_error, checks.work_error);
          worst.net_force = std::max(worst.net_force, checks.net_force);
          worst.net_moment = std::max(worst.net_moment, checks.net_moment);
        }
      }
    }
    std::printf("%-9s mesh, degrees %d-10, 4 points, 2 tensors: work error %.2e, net force %.2e, net moment %.2e "
                "(relative)\n", c.name, c.min_degree, worst.work_error, worst.net_force, worst.net_moment);
    // Round-off of sums of ~(N+1)² terms with gradients up to ~N²/h: 1e-12 leaves ample margin.
    CHECK(worst.work_error < 1e-12);
    CHECK(worst.net_force < 1e-12);
    CHECK(worst.net_moment < 1e-12);
  }
}

TEST_CASE("SEM basis gradients: the gradient of the interpolation, angle-weighted on edges and vertices",
          "[unit][sem][source]") {
  const SpectralMesh mesh(distorted_mesh(), 5);
  // Inside an element: a centred difference of the interpolation weights (step 1e-5 m: error ~1e-10 relative).
  const double xs = 63.7, zs = -41.3, h = 1e-5;
  const auto gradients = mesh.basis_gradients(xs, zs);
  auto weight_of = [&](double x, double z, int point) {
    for (const auto& [g, w] : mesh.interpolation_weights(x, z)) {
      if (g == point) return w;
    }
    return 0.0;
  };
  double worst = 0.0, scale = 0.0;
  for (const auto& g : gradients) {
    const double d_dx = (weight_of(xs + h, zs, g.point) - weight_of(xs - h, zs, g.point)) / (2.0 * h);
    const double d_dz = (weight_of(xs, zs + h, g.point) - weight_of(xs, zs - h, g.point)) / (2.0 * h);
    worst = std::max({worst, std::abs(d_dx - g.d_dx), std::abs(d_dz - g.d_dz)});
    scale = std::max({scale, std::abs(g.d_dx), std::abs(g.d_dz)});
  }
  std::printf("basis gradients vs centred differences of the interpolation: %.2e of the largest (%.3e 1/m)\n",
              worst / scale, scale);
  CHECK(worst / scale < 1e-7);

  // Holders and their angles: on an edge of the uniform mesh two halves, at a vertex four quarters.
  const SpectralMesh uniform(uniform_mesh(), 4);
  const auto edge = uniform.locate_all(75.0, -41.3);
  REQUIRE(edge.size() == 2);
  CHECK(edge[0].subtended_angle == Approx(M_PI).epsilon(1e-14));
  const auto vertex = uniform.locate_all(100.0, -75.0);
  REQUIRE(vertex.size() == 4);
  for (const auto& holder : vertex) CHECK(holder.subtended_angle == Approx(0.5 * M_PI).epsilon(1e-12));
  CHECK(uniform.locate_all(0.0, -75.0).size() == 2);  // a vertex on the mesh's edge
  // An explosion at that vertex pushes outwards with mirror symmetry: F(x_s + d) = mirror of F(x_s − d).
  cosim::PointSource source;
  source.mechanism = cosim::SourceMechanism::explosive;
  const auto at_vertex = uniform.basis_gradients(100.0, -75.0);
  double asymmetry = 0.0, largest = 0.0, outward = 0.0;
  for (const auto& g : at_vertex) {
    const auto f = source.moment_nodal_force(g.d_dx, g.d_dz);
    const double dx = uniform.x()[static_cast<std::size_t>(g.point)] - 100.0;
    const double dz = uniform.z()[static_cast<std::size_t>(g.point)] + 75.0;
    outward += f[0] * dx + f[1] * dz;
    largest = std::max(largest, std::hypot(f[0], f[1]));
    for (const auto& other : at_vertex) {  // the point mirrored in x = 100
      const double ox = uniform.x()[static_cast<std::size_t>(other.point)] - 100.0;
      const double oz = uniform.z()[static_cast<std::size_t>(other.point)] + 75.0;
      if (std::abs(ox + dx) < 1e-9 && std::abs(oz - dz) < 1e-9) {
        const auto fo = source.moment_nodal_force(other.d_dx, other.d_dz);
        asymmetry = std::max({asymmetry, std::abs(fo[0] + f[0]), std::abs(fo[1] - f[1])});
      }
    }
  }
  std::printf("explosion at a vertex: %zu points, mirror asymmetry %.2e of the largest force; Σ F·(x − x_s) = %.15f "
              "(tr I = 2)\n", at_vertex.size(), asymmetry / largest, outward);
  CHECK(asymmetry / largest < 1e-13);
  CHECK(outward == Approx(2.0).epsilon(1e-12));  // the work in u = x − x_s: an explosion pushes outwards
}
