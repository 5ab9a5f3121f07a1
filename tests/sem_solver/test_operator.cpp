// Elastic operator: patch test, symmetry, rigid-body modes, mass, Stacey damping, assembled reference,
// threading, interpolation and point location.
#include <catch2/catch.hpp>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "cosim/common/error.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/gll.hpp"
#include "cosim/sem/mesh.hpp"

using namespace cosim::sem;

namespace {

const cosim::Material kRock = cosim::Material::from_young_poisson(2500.0, 3.0e10, 0.25);

// Randomly moves every vertex that is not on the outer bounding box by up to `amp` × element size
// (amp <= 0.2 keeps the quads convex); hole vertices move too.
void distort(QuadMesh& m, double amp, double h, unsigned seed) {
  double xmin = 1e300, xmax = -1e300, zmin = 1e300, zmax = -1e300;
  for (const auto& v : m.vertices) {
    xmin = std::min(xmin, v[0]);
    xmax = std::max(xmax, v[0]);
    zmin = std::min(zmin, v[1]);
    zmax = std::max(zmax, v[1]);
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amp * h, amp * h);
  for (auto& v : m.vertices) {
    const double eps = 1e-9 * h;
    const bool on_x = std::abs(v[0] - xmin) < eps || std::abs(v[0] - xmax) < eps;
    const bool on_z = std::abs(v[1] - zmin) < eps || std::abs(v[1] - zmax) < eps;
    if (!on_x) v[0] += u(rng);
    if (!on_z) v[1] += u(rng);
  }
}

double norm(const std::vector<double>& a) {
  double s = 0.0;
  for (double x : a) s += x * x;
  return std::sqrt(s);
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

std::vector<double> random_vector(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

// ||K r|| / ||K u_random|| (scaled to the same norm) at worst over the three rigid-body modes r: the two
// translations and the infinitesimal rotation (−z, x). `ku` = K `u`, u a random vector.
double worst_rigid_body_response(const SpectralMesh& sm, const ElasticOperator& op, const std::vector<double>& u,
                                 const std::vector<double>& ku) {
  double worst = 0.0;
  for (int mode = 0; mode < 3; ++mode) {
    std::vector<double> r(op.n_dofs()), kr(op.n_dofs());
    for (int g = 0; g < op.n_points(); ++g) {
      r[2 * g] = mode == 0 ? 1.0 : (mode == 1 ? 0.0 : -sm.z()[g]);
      r[2 * g + 1] = mode == 0 ? 0.0 : (mode == 1 ? 1.0 : sm.x()[g]);
    }
    op.apply_stiffness(r.data(), kr.data());
    worst = std::max(worst, norm(kr) / (norm(ku) * norm(r) / norm(u)));
  }
  return worst;
}

// Heterogeneous material and weight used by several tests (smooth functions of position on [0, 3]²).
cosim::Material varying_material(double x, double z) {
  return cosim::Material::from_young_poisson(2000.0 + 100.0 * x, 2.0e10 * (1.0 + 0.2 * std::sin(x + 2.0 * z)),
                                             0.22 + 0.02 * z);
}
double varying_alpha(double x, double z) { return 0.55 + 0.15 * x - 0.05 * z; }  // in [0.4, 1] on [0, 3]²

// Dense stiffness assembled element by element from BᵀDB at the GLL points (B from lagrange_derivatives and a
// Jacobian recomputed here from the vertices: independent of the operator's precombined factors and kernel).
// `alpha(e, x, z)` is the weight of element e at its GLL point (x, z).
Eigen::MatrixXd assemble_dense_elementwise(const SpectralMesh& sm,
                                           const std::function<cosim::Material(double, double)>& mat,
                                           const std::function<double(int, double, double)>& alpha) {
  const int n = sm.degree();
  const int np = n + 1;
  const int npe = np * np;
  const auto& nodes = sm.basis().nodes;
  const auto& w = sm.basis().weights;
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(2 * sm.n_points(), 2 * sm.n_points());
  std::vector<double> dl(np), l(np);
  for (int e = 0; e < sm.n_elements(); ++e) {
    const auto& quad = sm.quad_mesh();
    double vx[4], vz[4];
    for (int a = 0; a < 4; ++a) {
      vx[a] = quad.vertices[quad.elements[e][a]][0];
      vz[a] = quad.vertices[quad.elements[e][a]][1];
    }
    Eigen::MatrixXd ke = Eigen::MatrixXd::Zero(2 * npe, 2 * npe);
    for (int b = 0; b < np; ++b) {
      for (int a = 0; a < np; ++a) {
        const double xi = nodes[a], eta = nodes[b];
        const double dnx[4] = {-(1 - eta) / 4, (1 - eta) / 4, (1 + eta) / 4, -(1 + eta) / 4};
        const double dne[4] = {-(1 - xi) / 4, -(1 + xi) / 4, (1 + xi) / 4, (1 - xi) / 4};
        double x_xi = 0, x_eta = 0, z_xi = 0, z_eta = 0;
        for (int c = 0; c < 4; ++c) {
          x_xi += dnx[c] * vx[c];
          x_eta += dne[c] * vx[c];
          z_xi += dnx[c] * vz[c];
          z_eta += dne[c] * vz[c];
        }
        const double jac = x_xi * z_eta - x_eta * z_xi;
        const int g = sm.global_index(e, a, b);
        const cosim::Material m = mat(sm.x()[g], sm.z()[g]);
        const double al = alpha ? alpha(e, sm.x()[g], sm.z()[g]) : 1.0;
        Eigen::Matrix3d d;
        d << m.lambda + 2 * m.mu, m.lambda, 0, m.lambda, m.lambda + 2 * m.mu, 0, 0, 0, m.mu;
        Eigen::MatrixXd bm = Eigen::MatrixXd::Zero(3, 2 * npe);
        cosim::sem::lagrange_derivatives(nodes, xi, dl.data());
        std::vector<double> dl_eta(np);
        cosim::sem::lagrange_derivatives(nodes, eta, dl_eta.data());
        for (int j = 0; j < np; ++j) {
          for (int i = 0; i < np; ++i) {
            // φ_ij = l_i(ξ) l_j(η) at node (a, b): l_i(ξ_a) = δ_ia.
            const double dxi = dl[i] * (j == b ? 1.0 : 0.0);
            const double deta = (i == a ? 1.0 : 0.0) * dl_eta[j];
            const double dx = (z_eta * dxi - z_xi * deta) / jac;
            const double dz = (-x_eta * dxi + x_xi * deta) / jac;
            const int p = j * np + i;
            bm(0, 2 * p) = dx;
            bm(1, 2 * p + 1) = dz;
            bm(2, 2 * p) = dz;
            bm(2, 2 * p + 1) = dx;
          }
        }
        ke += (al * jac * w[a] * w[b]) * bm.transpose() * d * bm;
      }
    }
    for (int p = 0; p < npe; ++p) {
      for (int q = 0; q < npe; ++q) {
        const int gp = sm.ibool()[static_cast<std::size_t>(e) * npe + p];
        const int gq = sm.ibool()[static_cast<std::size_t>(e) * npe + q];
        for (int c = 0; c < 2; ++c) {
          for (int d2 = 0; d2 < 2; ++d2) k(2 * gp + c, 2 * gq + d2) += ke(2 * p + c, 2 * q + d2);
        }
      }
    }
  }
  return k;
}

// The same with a weight evaluated once per global point (continuous weights: both conventions agree).
Eigen::MatrixXd assemble_dense(const SpectralMesh& sm, const std::function<cosim::Material(double, double)>& mat,
                               const std::function<double(double, double)>& alpha) {
  if (!alpha) return assemble_dense_elementwise(sm, mat, {});
  return assemble_dense_elementwise(sm, mat, [&](int, double x, double z) { return alpha(x, z); });
}

// A bridging band with a constant α whose edges lie on element edges, as in configs/lamb_coupled*.toml: the box
// [0, 4] x [-2, 0] in 8 x 4 elements of 0.5 m, the patch P = [1, 3] x [-1.5, 0] with a band w = 0.5 m (one
// element) at α1 = 1/2; Γ2 = P's edges (x = 1, 3, z = -1.5), Γ1 = the band's inner edges (x = 1.5, 2.5,
// z = -1). `patch` false: the surrounding SEM (α1, its hole [1.5, 2.5] x [-1, 0] removed); true: the patch
// SEM on P (α2 = 1 - α1, 1/2 in the band, 1 in the DEM-only region). The partition of unity takes the band's
// value on Γ1 and Γ2 themselves, so a point there has the band's α in every element evaluated per point.
struct BandCase {
  QuadMesh mesh;
  cosim::PartitionOfUnity pu;
  bool patch = false;
  double exact_alpha_area = 0.0;  // ∫ α dA over the mesh
  double weight(double x, double z) const {
    return patch ? pu.discrete_weight(x, z) : pu.continuum_weight(x, z);
  }
  // The element's own α: α at its centroid (constant on each element).
  double element_weight(int e) const {
    double xc = 0.0, zc = 0.0;
    for (int a = 0; a < 4; ++a) {
      xc += 0.25 * mesh.vertices[mesh.elements[e][a]][0];
      zc += 0.25 * mesh.vertices[mesh.elements[e][a]][1];
    }
    return weight(xc, zc);
  }
};

BandCase band_case(bool patch, bool distorted) {
  BandCase c;
  c.patch = patch;
  c.pu = cosim::PartitionOfUnity::rectangle(1.0, 3.0, -1.5, 0.0, {"top"});
  c.pu.overlap_width = 0.5;
  c.pu.profile = cosim::WeightProfile::constant;
  c.pu.constant_value = 0.5;
  c.pu.validate();
  if (patch) {
    c.mesh = make_rectangle_mesh(1.0, 3.0, -1.5, 0.0, 4, 3);
    // band: P minus the DEM-only region [1.5, 2.5] x [-1, 0]; α2 = 1/2 there, 1 in the DEM-only region.
    c.exact_alpha_area = 0.5 * (2.0 * 1.5 - 1.0 * 1.0) + 1.0 * 1.0;
  } else {
    std::vector<bool> removed(8 * 4, false);
    for (int iz = 0; iz < 4; ++iz) {
      for (int ix = 0; ix < 8; ++ix) {
        removed[static_cast<std::size_t>(iz) * 8 + ix] = c.pu.in_discrete_only_region(0.5 * ix + 0.25, -2.0 + 0.5 * iz + 0.25);
      }
    }
    c.mesh = make_rectangle_mesh(0.0, 4.0, -2.0, 0.0, 8, 4, removed);
    // α1 = 1 outside P (8 - 3 m²), 1/2 in the band (3 - 1 m²); the hole (1 m²) is not meshed.
    c.exact_alpha_area = 1.0 * (8.0 - 3.0) + 0.5 * (3.0 - 1.0);
  }
  if (distorted) {
    // Move only the interior vertices (four elements around them) whose elements all have the same α (off Γ1,
    // Γ2, the hole's edge and the outer box), so the band's edges stay on element edges while the general
    // (non-rectangle) kernel is exercised.
    std::vector<std::set<double>> alphas(c.mesh.vertices.size());
    std::vector<int> n_around(c.mesh.vertices.size(), 0);
    for (int e = 0; e < c.mesh.n_elements(); ++e) {
      for (int a = 0; a < 4; ++a) {
        alphas[c.mesh.elements[e][a]].insert(c.element_weight(e));
        ++n_around[c.mesh.elements[e][a]];
      }
    }
    std::mt19937 rng(31);
    std::uniform_real_distribution<double> u(-0.06, 0.06);
    const double xlo = patch ? 1.0 : 0.0, xhi = patch ? 3.0 : 4.0, zlo = patch ? -1.5 : -2.0;
    int moved = 0;
    for (std::size_t v = 0; v < c.mesh.vertices.size(); ++v) {
      auto& p = c.mesh.vertices[v];
      const bool on_box = std::abs(p[0] - xlo) < 1e-12 || std::abs(p[0] - xhi) < 1e-12 ||
                          std::abs(p[1] - zlo) < 1e-12 || std::abs(p[1]) < 1e-12;
      if (on_box || n_around[v] != 4 || alphas[v].size() != 1) continue;
      p[0] += u(rng);
      p[1] += u(rng);
      ++moved;
    }
    REQUIRE(moved > 0);
  }
  return c;
}

std::vector<bool> centre_hole_3x3() {
  std::vector<bool> removed(9, false);
  removed[4] = true;
  return removed;
}

// Global points lying on any boundary edge (outer or hole).
std::set<int> boundary_points(const SpectralMesh& sm) {
  std::set<int> s;
  const int n = sm.degree();
  for (const auto& edge : sm.quad_mesh().boundary_edges) {
    for (int k = 0; k <= n; ++k) {
      int i = 0, j = 0;
      switch (edge.local_edge) {
        case 0: i = k; j = 0; break;
        case 1: i = n; j = k; break;
        case 2: i = n - k; j = n; break;
        default: i = 0; j = n - k; break;
      }
      s.insert(sm.global_index(edge.element, i, j));
    }
  }
  return s;
}

}  // namespace

TEST_CASE("Matrix-free stiffness equals the assembled BtDB reference", "[unit]") {
  for (const bool distorted : {false, true}) {
    for (const int n : {1, 2, 4, 7, 10}) {
      QuadMesh q = make_rectangle_mesh(0.0, 3.0, 0.0, 3.0, 3, 3, centre_hole_3x3());
      if (distorted) distort(q, 0.15, 1.0, 11);
      const SpectralMesh sm(q, n);
      OperatorOptions opt;
      opt.weight = varying_alpha;
      const ElasticOperator op(sm, ElasticOperator::MaterialField(varying_material), opt);
      const Eigen::MatrixXd k = assemble_dense(sm, varying_material, varying_alpha);
      const auto u = random_vector(op.n_dofs(), 5 + n);
      std::vector<double> ku(op.n_dofs());
      op.apply_stiffness(u.data(), ku.data());
      const Eigen::VectorXd ref = k * Eigen::Map<const Eigen::VectorXd>(u.data(), op.n_dofs());
      const double err = (Eigen::Map<const Eigen::VectorXd>(ku.data(), op.n_dofs()) - ref).norm() / ref.norm();
      const double se = op.strain_energy(u.data());
      const double se_ref = 0.5 * Eigen::Map<const Eigen::VectorXd>(u.data(), op.n_dofs()).dot(ref);
      std::printf("K u vs assembled (%s, N=%2d, %d points): relative error %.2e, strain energy rel. diff %.2e\n",
                  distorted ? "distorted" : "rectangles", n, op.n_points(), err, std::abs(se - se_ref) / se_ref);
      // Same quadrature, different evaluation order: differences are round-off amplified by the condition of the
      // sum (~N² for the derivative matrix), ~1e-15..1e-14; 1e-12 is the required bound.
      CHECK(err < 1e-12);
      CHECK(std::abs(se - se_ref) < 1e-12 * se_ref);
    }
  }
}

TEST_CASE("Stiffness is symmetric and annihilates rigid-body modes", "[unit]") {
  QuadMesh q = make_rectangle_mesh(0.0, 3.0, 0.0, 3.0, 6, 6);
  distort(q, 0.18, 0.5, 21);
  for (const int n : {1, 3, 5, 8}) {
    const SpectralMesh sm(q, n);
    OperatorOptions opt;
    opt.weight = varying_alpha;
    const ElasticOperator op(sm, ElasticOperator::MaterialField(varying_material), opt);
    const auto u = random_vector(op.n_dofs(), 1);
    const auto v = random_vector(op.n_dofs(), 2);
    std::vector<double> ku(op.n_dofs()), kv(op.n_dofs());
    op.apply_stiffness(u.data(), ku.data());
    op.apply_stiffness(v.data(), kv.data());
    const double asym = std::abs(dot(v, ku) - dot(u, kv)) / (norm(v) * norm(ku));
    // Rigid modes: translations and the infinitesimal rotation. Scale: ||K r|| for a random r of the same norm.
    const double worst_rigid = worst_rigid_body_response(sm, op, u, ku);
    std::printf("N=%d: |v.Ku - u.Kv|/(|v||Ku|) = %.2e; rigid-body ||Kr||/||K rand|| = %.2e\n", n, asym, worst_rigid);
    // Round-off of sums of O(n_dofs) terms: ~1e-16 × sqrt(n); 1e-13 required.
    CHECK(asym < 1e-13);
    // The rotation is exactly represented (bilinear map) and GLL integrates it to zero strain: round-off only.
    CHECK(worst_rigid < 1e-12);
    // A non-rigid field is not in the null space (the check above can fail).
    CHECK(norm(ku) > 0.0);
  }
}

TEST_CASE("Patch test: a linear field has zero interior residual and the exact boundary traction", "[unit]") {
  const double lx = 3.0, lz = 3.0;
  QuadMesh q = make_rectangle_mesh(0.0, lx, 0.0, lz, 3, 3, centre_hole_3x3());
  distort(q, 0.15, 1.0, 4);
  for (const int n : {1, 3, 6}) {
    const SpectralMesh sm(q, n);
    const ElasticOperator op(sm, kRock);
    // Plane-strain uniaxial stress σxx = s (σzz = σxz = 0): εxx = e, εzz = −λ/(λ+2μ) e, plus a rigid offset
    // of the same size as the strain part (a much larger offset only adds cancellation round-off in ∇u).
    const double e = 1e-4;
    const double lam = kRock.lambda, mu = kRock.mu;
    const double ezz = -lam / (lam + 2 * mu) * e;
    const double sxx = (lam + 2 * mu) * e + lam * ezz;
    std::vector<double> u(op.n_dofs()), ku(op.n_dofs());
    for (int g = 0; g < op.n_points(); ++g) {
      u[2 * g] = e * sm.x()[g] + 3e-4;
      u[2 * g + 1] = ezz * sm.z()[g] - 1e-4;
    }
    op.apply_stiffness(u.data(), ku.data());
    const auto bnd = boundary_points(sm);
    double interior = 0.0, boundary = 0.0, right = 0.0, left = 0.0, total_x = 0.0, total_z = 0.0;
    for (int g = 0; g < op.n_points(); ++g) {
      const double r = std::hypot(ku[2 * g], ku[2 * g + 1]);
      (bnd.count(g) ? boundary : interior) = std::max(bnd.count(g) ? boundary : interior, r);
      if (std::abs(sm.x()[g] - lx) < 1e-12) right += ku[2 * g];
      if (std::abs(sm.x()[g]) < 1e-12) left += ku[2 * g];
      total_x += ku[2 * g];
      total_z += ku[2 * g + 1];
    }
    std::printf("patch N=%d: max interior |Ku|/max boundary |Ku| = %.2e; right-edge force %.12e vs sxx*H %.12e "
                "(rel %.1e); left %.3e; net (%.1e, %.1e)\n",
                n, interior / boundary, right, sxx * lz, std::abs(right - sxx * lz) / (sxx * lz), left, total_x,
                total_z);
    // GLL integrates σ:∇φ J exactly for a constant σ on bilinear quads (degree N per direction ≤ 2N−1):
    // the interior residual is round-off (~1e-15 relative), the bound 1e-12 is the specification.
    CHECK(interior / boundary < 1e-12);
    CHECK(std::abs(right - sxx * lz) < 1e-12 * sxx * lz);
    CHECK(std::abs(left + sxx * lz) < 1e-12 * sxx * lz);
    CHECK(std::abs(total_x) < 1e-12 * sxx * lz);
    CHECK(std::abs(total_z) < 1e-12 * sxx * lz);
  }
}

TEST_CASE("Lumped mass integrates density (and alpha-weighted density) exactly", "[unit]") {
  QuadMesh q = make_rectangle_mesh(0.0, 3.0, 0.0, 3.0, 3, 3, centre_hole_3x3());
  distort(q, 0.15, 1.0, 9);
  // Reference integrals over the bilinear quads with 3-point Gauss–Legendre (exact for the degree-2-per-direction
  // integrands ρ J and α ρ J with α linear), independent of the GLL machinery.
  const double gp[3] = {-std::sqrt(0.6), 0.0, std::sqrt(0.6)};
  const double gw[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  auto alpha = [](double x, double z) { return 0.3 + 0.15 * x + 0.05 * z; };  // in [0.3, 0.9]
  double area = 0.0, alpha_area = 0.0;
  for (const auto& el : q.elements) {
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) {
        const double xi = gp[a], eta = gp[b];
        const double sh[4] = {(1 - xi) * (1 - eta) / 4, (1 + xi) * (1 - eta) / 4, (1 + xi) * (1 + eta) / 4,
                              (1 - xi) * (1 + eta) / 4};
        const double dnx[4] = {-(1 - eta) / 4, (1 - eta) / 4, (1 + eta) / 4, -(1 + eta) / 4};
        const double dne[4] = {-(1 - xi) / 4, -(1 + xi) / 4, (1 + xi) / 4, (1 - xi) / 4};
        double x = 0, z = 0, xa = 0, xb = 0, za = 0, zb = 0;
        for (int c = 0; c < 4; ++c) {
          const auto& v = q.vertices[el[c]];
          x += sh[c] * v[0];
          z += sh[c] * v[1];
          xa += dnx[c] * v[0];
          xb += dne[c] * v[0];
          za += dnx[c] * v[1];
          zb += dne[c] * v[1];
        }
        const double jw = (xa * zb - xb * za) * gw[a] * gw[b];
        area += jw;
        alpha_area += alpha(x, z) * jw;
      }
    }
  }
  for (const int n : {1, 2, 5, 10}) {
    const SpectralMesh sm(q, n);
    const ElasticOperator op(sm, kRock);
    OperatorOptions opt;
    opt.weight = alpha;
    const ElasticOperator opw(sm, kRock, opt);
    double m = 0.0, mw = 0.0;
    for (double v : op.mass()) m += v;
    for (double v : opw.mass()) mw += v;
    std::printf("mass N=%2d: sum M = %.15e vs rho*area = %.15e (rel %.1e); alpha-weighted rel %.1e\n", n, m,
                kRock.density * area, std::abs(m / (kRock.density * area) - 1), std::abs(mw / (kRock.density * alpha_area) - 1));
    // ρJ has degree 1 per direction, αρJ degree 2: GLL (exact to 2N−1) integrates the first exactly for all N and
    // the second for N ≥ 2 (at N = 1 the α-weighted sum has a genuine quadrature error, printed above, ~1e-4).
    // Exact cases: round-off of ~n_points additions, 1e-13.
    CHECK(std::abs(m / (kRock.density * area) - 1) < 1e-13);
    if (n >= 2) {
      CHECK(std::abs(mw / (kRock.density * alpha_area) - 1) < 1e-13);
    } else {
      CHECK(std::abs(mw / (kRock.density * alpha_area) - 1) > 1e-8);
    }
    for (int g = 0; g < op.n_points(); ++g) REQUIRE(op.inverse_mass()[g] * op.mass()[g] == Approx(1.0).epsilon(1e-15));
  }
}

TEST_CASE("Stacey damping integrates rho*vp and rho*vs over the absorbing edges", "[unit]") {
  const double lx = 4.0, lz = 2.0;
  const double rho = kRock.density, vp = kRock.p_wave_speed, vs = kRock.s_wave_speed;
  for (const double angle : {0.0, 0.3}) {
    QuadMesh q = make_rectangle_mesh(0.0, lx, -lz, 0.0, 8, 4);
    const double c = std::cos(angle), s = std::sin(angle);
    for (auto& v : q.vertices) v = {c * v[0] - s * v[1], s * v[0] + c * v[1]};  // rotate the whole box
    const SpectralMesh sm(q, 4);
    OperatorOptions opt;
    opt.absorbing = {BoundaryTag::bottom};
    const ElasticOperator bottom(sm, kRock, opt);
    opt.absorbing = {BoundaryTag::left, BoundaryTag::right, BoundaryTag::bottom};
    const ElasticOperator three(sm, kRock, opt);
    double bx = 0, bz = 0, tx = 0, tz = 0;
    for (int g = 0; g < sm.n_points(); ++g) {
      bx += bottom.absorbing_damping()[2 * g];
      bz += bottom.absorbing_damping()[2 * g + 1];
      tx += three.absorbing_damping()[2 * g];
      tz += three.absorbing_damping()[2 * g + 1];
    }
    // Bottom outward normal n = (sin θ, −cos θ): C_xx = ρ L (vp n_x² + vs n_z²), C_zz = ρ L (vp n_z² + vs n_x²).
    const double nx = s, nz = -c;
    const double bx_ref = rho * lx * (vp * nx * nx + vs * nz * nz);
    const double bz_ref = rho * lx * (vp * nz * nz + vs * nx * nx);
    std::printf("Stacey angle %.1f: bottom sum Cxx rel err %.1e, Czz %.1e\n", angle, std::abs(bx / bx_ref - 1),
                std::abs(bz / bz_ref - 1));
    CHECK(std::abs(bx / bx_ref - 1) < 1e-13);  // exact integration of a constant: round-off
    CHECK(std::abs(bz / bz_ref - 1) < 1e-13);
    if (angle == 0.0) {
      const double tx_ref = rho * (vs * lx + 2 * vp * lz), tz_ref = rho * (vp * lx + 2 * vs * lz);
      std::printf("Stacey 3 edges: sum Cxx rel err %.1e, Czz %.1e\n", std::abs(tx / tx_ref - 1),
                  std::abs(tz / tz_ref - 1));
      CHECK(std::abs(tx / tx_ref - 1) < 1e-13);
      CHECK(std::abs(tz / tz_ref - 1) < 1e-13);
      // Power: vᵀ C v for a uniform horizontal velocity 1 m/s = sum Cxx.
      std::vector<double> v(three.n_dofs(), 0.0);
      for (int g = 0; g < sm.n_points(); ++g) v[2 * g] = 1.0;
      CHECK(three.absorbed_power(v.data()) == Approx(tx_ref).epsilon(1e-13));
    }
  }
}

TEST_CASE("Threaded and single-threaded stiffness agree bitwise", "[unit]") {
#ifdef _OPENMP
  QuadMesh q = make_rectangle_mesh(0.0, 40.0, 0.0, 40.0, 40, 40);
  // Distort only the left half: the mesh mixes the axis-aligned and the general kernels.
  for (auto& v : q.vertices) {
    if (v[0] > 0.5 && v[0] < 19.5 && v[1] > 0.5 && v[1] < 39.5) v[0] += 0.15 * std::sin(3.0 * v[1]);
  }
  const SpectralMesh sm(q, 4);
  OperatorOptions opt;
  opt.min_elements_per_thread = 64;  // so that 2..4 threads cut the 1600 elements into ranges
  const ElasticOperator op(sm, kRock, opt);
  const auto u = random_vector(op.n_dofs(), 77);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  std::vector<double> k1(op.n_dofs()), e1(op.n_blocks());
  op.apply_stiffness(u.data(), k1.data(), e1.data());
  for (const int threads : {2, 3, 4}) {
    omp_set_num_threads(threads);
    std::vector<double> k2(op.n_dofs()), e2(op.n_blocks());
    op.apply_stiffness(u.data(), k2.data(), e2.data());
    double diff = 0.0, diff_energy = 0.0;
    for (int d = 0; d < op.n_dofs(); ++d) diff = std::max(diff, std::abs(k1[d] - k2[d]));
    for (int b = 0; b < op.n_blocks(); ++b) diff_energy = std::max(diff_energy, std::abs(e1[b] - e2[b]));
    std::printf("threads: %d blocks, %d ranges on %d threads, max |K1 u - K%d u| = %.3e (max |Ku| %.3e), block "
                "energies %.3e\n",
                op.n_blocks(), op.n_thread_ranges(threads), threads, threads, diff, norm(k1), diff_energy);
    // The summation order does not depend on the thread count (ranges of blocks, logged shared points).
    CHECK(diff == 0.0);
    CHECK(diff_energy == 0.0);
    CHECK(op.n_thread_ranges(threads) == threads);
  }
  omp_set_num_threads(saved);
#else
  WARN("built without OpenMP: nothing to compare");
#endif
}

TEST_CASE("The fused time-step sweep equals the separate operations, bitwise, for any thread count", "[unit]") {
  // sweep_time_step(): u⁺ = u + dt v + dt²/2 a, v* = v + dt/2 a at each point's first touch, a = −M⁻¹ K u⁺ and
  // v⁺ = v* + dt/2 a at its last touch (deferred points keep v*). The same expressions written out here, with
  // K u from apply_stiffness, must give the same bits; a mesh mixing both kernels, cut into thread ranges.
  QuadMesh q = make_rectangle_mesh(0.0, 40.0, 0.0, 40.0, 40, 40);
  for (auto& v : q.vertices) {
    if (v[0] > 0.5 && v[0] < 19.5 && v[1] > 0.5 && v[1] < 39.5) v[0] += 0.15 * std::sin(3.0 * v[1]);
  }
  const SpectralMesh sm(q, 4);
  OperatorOptions opt;
  opt.min_elements_per_thread = 64;
  opt.absorbing = {BoundaryTag::left, BoundaryTag::bottom};
  ElasticOperator op(sm, kRock, opt);
  const std::vector<int> deferred = {0, 17, 400, op.n_points() - 1};
  op.set_deferred_points(deferred);
  const auto u0 = random_vector(op.n_dofs(), 3), v0 = random_vector(op.n_dofs(), 4), a0 = random_vector(op.n_dofs(), 5);
  const double dt = 1e-5;
  const double half_dt = 0.5 * dt, half_dt2 = 0.5 * dt * dt;
  // Reference: the separate passes.
  std::vector<double> u = u0, v = v0, a = a0, ku(op.n_dofs()), e_ref(op.n_blocks());
  for (int d = 0; d < op.n_dofs(); ++d) {
    u[d] += dt * v[d] + half_dt2 * a[d];
    v[d] += half_dt * a[d];
  }
  op.apply_stiffness(u.data(), ku.data(), e_ref.data());
  for (int g = 0; g < op.n_points(); ++g) {
    a[2 * g] = -ku[2 * g] * op.inverse_mass()[g];
    a[2 * g + 1] = -ku[2 * g + 1] * op.inverse_mass()[g];
  }
  std::vector<double> v_star = v;
  for (int d = 0; d < op.n_dofs(); ++d) v[d] += half_dt * a[d];
  for (const int g : deferred) {
    v[2 * g] = v_star[2 * g];
    v[2 * g + 1] = v_star[2 * g + 1];
  }
#ifdef _OPENMP
  const int saved = omp_get_max_threads();
  for (const int threads : {1, 2, 3, 4}) {
    omp_set_num_threads(threads);
#else
  for (const int threads : {1}) {
#endif
    for (const bool correct : {true, false}) {
      std::vector<double> uf = u0, vf = v0, af = a0, e(op.n_blocks());
      ElasticOperator::StepOptions step;
      step.time_step = dt;
      step.predict = true;
      step.correct = correct;
      op.sweep_time_step(uf.data(), vf.data(), af.data(), step, e.data());
      // Bitwise comparisons, as booleans (Catch would print whole vectors).
      const bool same_u = uf == u, same_v = vf == (correct ? v : v_star), same_a = af == a, same_e = e == e_ref;
      std::printf("fused sweep, %d threads (%d ranges), correct %d: u %s, v %s, a %s, block energies %s\n", threads,
                  op.n_thread_ranges(threads), correct ? 1 : 0, same_u ? "equal" : "DIFFER",
                  same_v ? "equal" : "DIFFER", same_a ? "equal" : "DIFFER", same_e ? "equal" : "DIFFER");
      CHECK(same_u);
      CHECK(same_v);
      CHECK(same_a);
      CHECK(same_e);
    }
  }
#ifdef _OPENMP
  omp_set_num_threads(saved);
#endif
  // The block energies are u_eᵀ K_e u_e: their half-sum is the strain energy ½ uᵀ K u.
  double sum = 0.0;
  for (const double x : e_ref) sum += x;
  const double strain = 0.5 * dot(u, ku);
  std::printf("½ Σ block energies %.15e, ½ uᵀKu %.15e (rel. diff %.2e)\n", 0.5 * sum, strain,
              std::abs(0.5 * sum - strain) / strain);
  CHECK(std::abs(0.5 * sum - strain) < 1e-13 * strain);
}

TEST_CASE("Interpolation weights reproduce polynomials of degree N, locate() rejects outside points", "[unit]") {
  QuadMesh q = make_rectangle_mesh(0.0, 3.0, 0.0, 3.0, 3, 3, centre_hole_3x3());
  distort(q, 0.15, 1.0, 13);
  for (const int n : {1, 4, 7}) {
    const SpectralMesh sm(q, n);
    // Total degree N polynomial: in Q_N of (ξ, η) also on bilinear (non-affine) quads.
    auto poly = [n](double x, double z) {
      double s = 0.0;
      for (int a = 0; a <= n; ++a) {
        for (int b = 0; a + b <= n; ++b) s += (1.0 + 0.1 * a - 0.2 * b) * std::pow(x - 1.5, a) * std::pow(z - 1.2, b);
      }
      return s;
    };
    std::vector<double> f(sm.n_points());
    for (int g = 0; g < sm.n_points(); ++g) f[g] = poly(sm.x()[g], sm.z()[g]);
    std::mt19937 rng(n);
    std::uniform_real_distribution<double> u(0.0, 3.0);
    double worst = 0.0;
    int tested = 0;
    for (int t = 0; t < 400 && tested < 100; ++t) {
      const double x = u(rng), z = u(rng);
      std::vector<std::pair<int, double>> w;
      try {
        w = sm.interpolation_weights(x, z);
      } catch (const cosim::Error&) {
        continue;  // in the hole
      }
      double s = 0.0, sw = 0.0;
      for (const auto& [g, wt] : w) {
        s += wt * f[g];
        sw += wt;
      }
      worst = std::max(worst, std::abs(s - poly(x, z)) / std::max(1.0, std::abs(poly(x, z))));
      CHECK(std::abs(sw - 1.0) < 1e-12);
      ++tested;
    }
    // A shared vertex resolves deterministically (lowest element index) and interpolates the nodal value.
    const auto& v = q.vertices[q.elements[4][0]];
    const auto loc = sm.locate(v[0], v[1]);
    const auto wv = sm.interpolation_weights(v[0], v[1]);
    double sv = 0.0;
    for (const auto& [g, wt] : wv) sv += wt * f[g];
    std::printf("interpolation N=%d: %d points, max rel error %.2e; vertex -> element %d, error %.1e\n", n, tested,
                worst, loc.element, std::abs(sv - poly(v[0], v[1])));
    // Lagrange interpolation is exact in Q_N; errors are round-off of the Newton inversion (1e-14) times the
    // polynomial's gradient: 1e-11 relative.
    CHECK(tested >= 50);
    CHECK(worst < 1e-11);
    CHECK(std::abs(sv - poly(v[0], v[1])) < 1e-11 * std::abs(poly(v[0], v[1])));
  }
  const SpectralMesh sm(q, 3);
  CHECK_THROWS_AS(sm.locate(3.5, 1.0), cosim::Error);
  CHECK_THROWS_WITH(sm.locate(-1.0, 7.25), Catch::Matchers::Contains("(-1, 7.25)") &&
                                               Catch::Matchers::Contains("bounding box"));
  CHECK_THROWS_WITH(sm.locate(1.5, 1.5), Catch::Matchers::Contains("hole"));  // the removed centre element
  CHECK_NOTHROW(sm.locate(3.0, 3.0));  // corner of the box
}

TEST_CASE("Time-step estimates: CFL spacing and power-iteration eigenvalue", "[unit]") {
  const SpectralMesh sm(make_rectangle_mesh(0.0, 4.0, 0.0, 2.0, 4, 2), 4);
  const ElasticOperator op(sm, kRock);
  const double xi1 = sm.basis().nodes[1] - sm.basis().nodes[0];
  const double expected = 0.5 * xi1 / kRock.p_wave_speed;  // h = 1: spacing (h/2)(ξ1 − ξ0)
  std::printf("CFL: min spacing/vp = %.6e s (expected %.6e)\n", op.min_gll_spacing_over_vp(), expected);
  CHECK(op.min_gll_spacing_over_vp() == Approx(expected).epsilon(1e-12));
  // λ_max of M⁻¹K from a dense symmetric eigen-solve of M^{-1/2} K M^{-1/2}.
  const Eigen::MatrixXd k = assemble_dense(sm, [](double, double) { return kRock; }, {});
  Eigen::VectorXd s(op.n_dofs());
  for (int d = 0; d < op.n_dofs(); ++d) s[d] = 1.0 / std::sqrt(op.mass()[d / 2]);
  const Eigen::MatrixXd a = s.asDiagonal() * k * s.asDiagonal();
  const double lmax = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(a, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
  const double est = op.max_eigenvalue_estimate(2000);
  std::printf("lambda_max: power iteration %.8e, dense %.8e (ratio %.6f)\n", est, lmax, est / lmax);
  // The Rayleigh quotient is a lower bound; with 2000 iterations on this 450-dof problem it is within 2 %.
  CHECK(est <= lmax * (1 + 1e-12));
  CHECK(est >= 0.98 * lmax);
}

TEST_CASE("A constant-alpha band on element edges: each element integrates its own side's alpha",
          "[unit][weight]") {
  // The operator's K must equal Σ_e α_e B_eᵀ D B_e (α_e the element's own, constant α), its mass Σ_e α_e ρ J w
  // point by point, and Σ M = ρ ∫ α dA exactly. The per-point convention (α of the point in all its elements)
  // is assembled too, to show that these checks tell the two apart (they would fail on it).
  for (const bool patch : {false, true}) {
    for (const bool distorted : {false, true}) {
      const BandCase c = band_case(patch, distorted);
      auto mat = [](double, double) { return kRock; };
      for (const int n : {1, 2, 4}) {
        const SpectralMesh sm(c.mesh, n);
        OperatorOptions opt;
        opt.weight = [&c](double x, double z) { return c.weight(x, z); };
        const ElasticOperator op(sm, kRock, opt);
        const ElasticOperator unweighted(sm, kRock);
        const Eigen::MatrixXd k_elem =
            assemble_dense_elementwise(sm, mat, [&c](int e, double, double) { return c.element_weight(e); });
        const Eigen::MatrixXd k_point = assemble_dense(sm, mat, [&c](double x, double z) { return c.weight(x, z); });
        const auto u = random_vector(op.n_dofs(), 40 + n);
        const auto v = random_vector(op.n_dofs(), 80 + n);
        std::vector<double> ku(op.n_dofs()), kv(op.n_dofs());
        op.apply_stiffness(u.data(), ku.data());
        op.apply_stiffness(v.data(), kv.data());
        const Eigen::Map<const Eigen::VectorXd> uu(u.data(), op.n_dofs()), kuu(ku.data(), op.n_dofs());
        const Eigen::VectorXd ref = k_elem * uu, ref_point = k_point * uu;
        const double err = (kuu - ref).norm() / ref.norm();
        const double err_point = (kuu - ref_point).norm() / ref_point.norm();
        const double asym = std::abs(dot(v, ku) - dot(u, kv)) / (norm(v) * norm(ku));
        // Rigid-body modes: each element's α_e B_eᵀ D B_e annihilates them on its own.
        const double worst_rigid = worst_rigid_body_response(sm, op, u, ku);
        // Mass: element-wise assembly of α_e ρ J w, and the exact integral of α.
        std::vector<double> m_elem(op.n_points(), 0.0), m_point(op.n_points(), 0.0);
        const int npe = sm.points_per_element();
        for (int e = 0; e < sm.n_elements(); ++e) {
          for (int q = 0; q < npe; ++q) {
            const std::size_t eq = static_cast<std::size_t>(e) * npe + q;
            const int g = sm.ibool()[eq];
            m_elem[g] += c.element_weight(e) * kRock.density * sm.jacobian_weight(e, q);
          }
        }
        double worst_mass = 0.0, total = 0.0, total_point = 0.0;
        for (int g = 0; g < op.n_points(); ++g) {
          worst_mass = std::max(worst_mass, std::abs(op.mass()[g] / m_elem[g] - 1.0));
          total += op.mass()[g];
          total_point += c.weight(sm.x()[g], sm.z()[g]) * unweighted.mass()[g];  // the per-point convention
        }
        const double exact = kRock.density * c.exact_alpha_area;
        std::printf("band (%s, %s, N=%d): K u vs element-wise BtDB %.2e (vs per-point %.2e); asym %.1e; rigid %.1e; "
                    "M vs element-wise %.1e; sum M / (rho int alpha) - 1 = %.1e (per-point %.2e)\n",
                    patch ? "patch, alpha2" : "surrounding, alpha1", distorted ? "distorted" : "rectangles", n, err,
                    err_point, asym, worst_rigid, worst_mass, total / exact - 1.0, total_point / exact - 1.0);
        CHECK(err < 1e-12);
        CHECK(err_point > 1e-3);  // the per-point weight is a different operator: the check above can fail
        CHECK(asym < 1e-13);
        CHECK(worst_rigid < 1e-12);
        CHECK(worst_mass < 1e-13);
        // ρ J is integrated exactly by GLL and α is constant on each element: Σ M is exact (round-off).
        CHECK(std::abs(total / exact - 1.0) < 1e-13);
        CHECK(std::abs(total_point / exact - 1.0) > 1e-3);
      }
    }
  }
}

TEST_CASE("A constant-alpha band does not lower the stable time step", "[unit][weight]") {
  // With α constant on each element, K = Σ α_e K_e and M = Σ α_e M_e (lumped), so every Rayleigh quotient
  // uᵀKu / uᵀMu is a weighted mean of element quotients: λ_max(M⁻¹K) ≤ max_e λ_max(M_e⁻¹K_e), the bound of the
  // unweighted mesh; the weight changes neither element's wave speed. Dense eigen-solves of both operators.
  for (const bool patch : {false, true}) {
    const BandCase c = band_case(patch, true);
    const SpectralMesh sm(c.mesh, 4);
    auto mat = [](double, double) { return kRock; };
    OperatorOptions opt;
    opt.weight = [&c](double x, double z) { return c.weight(x, z); };
    const ElasticOperator op(sm, kRock, opt);
    const ElasticOperator unweighted(sm, kRock);
    auto lambda_max = [](const Eigen::MatrixXd& k, const std::vector<double>& mass) {
      Eigen::VectorXd s(k.rows());
      for (Eigen::Index d = 0; d < k.rows(); ++d) s[d] = 1.0 / std::sqrt(mass[static_cast<std::size_t>(d / 2)]);
      const Eigen::MatrixXd a = s.asDiagonal() * k * s.asDiagonal();
      return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(a, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
    };
    const double l_weighted =
        lambda_max(assemble_dense_elementwise(sm, mat, [&c](int e, double, double) { return c.element_weight(e); }),
                   op.mass());
    const double l_unweighted = lambda_max(assemble_dense(sm, mat, {}), unweighted.mass());
    // For comparison, the per-point convention (α of the point in all its elements, mass α_g M_g).
    std::vector<double> m_point(unweighted.mass());
    for (int g = 0; g < sm.n_points(); ++g) m_point[g] *= c.weight(sm.x()[g], sm.z()[g]);
    const double l_point =
        lambda_max(assemble_dense(sm, mat, [&c](double x, double z) { return c.weight(x, z); }), m_point);
    // The element bound: max over elements of λ_max of the element's own (unweighted) K_e, M_e.
    double bound = 0.0;
    for (int e = 0; e < sm.n_elements(); ++e) {
      QuadMesh one;
      for (int a = 0; a < 4; ++a) one.vertices.push_back(c.mesh.vertices[c.mesh.elements[e][a]]);
      one.elements.push_back({0, 1, 2, 3});
      const SpectralMesh se(one, 4);
      const ElasticOperator oe(se, kRock);
      bound = std::max(bound, lambda_max(assemble_dense(se, mat, {}), oe.mass()));
    }
    const double est = op.max_eigenvalue_estimate(2000);
    std::printf("stable step (%s): lambda_max weighted %.8e, unweighted %.8e (ratio %.6f), element bound %.8e; "
                "power iteration %.8e (ratio %.4f); dt limit 2/sqrt(lambda) weighted/unweighted %.6f (per-point "
                "convention %.6f)\n",
                patch ? "patch" : "surrounding", l_weighted, l_unweighted, l_weighted / l_unweighted, bound, est,
                est / l_weighted, std::sqrt(l_unweighted / l_weighted), std::sqrt(l_unweighted / l_point));
    CHECK(l_weighted <= bound * (1.0 + 1e-12));
    CHECK(l_unweighted <= bound * (1.0 + 1e-12));
    CHECK(est <= l_weighted * (1.0 + 1e-12));
    CHECK(est >= 0.95 * l_weighted);
  }
}

TEST_CASE("Operator rejects bad inputs", "[unit]") {
  const SpectralMesh sm(make_rectangle_mesh(0.0, 1.0, 0.0, 1.0, 2, 2), 2);
  OperatorOptions opt;
  opt.weight = [](double x, double) { return x - 0.5; };  // ≤ 0 on half of the mesh
  CHECK_THROWS_AS(ElasticOperator(sm, kRock, opt), cosim::Error);
  CHECK_THROWS_AS(ElasticOperator(sm, std::vector<cosim::Material>(3, kRock)), cosim::Error);
  CHECK_THROWS_AS(make_rectangle_mesh(0.0, 1.0, 0.0, 1.0, 0, 2), cosim::Error);
  QuadMesh bad = make_rectangle_mesh(0.0, 1.0, 0.0, 1.0, 1, 1);
  std::swap(bad.elements[0][1], bad.elements[0][3]);  // clockwise
  CHECK_THROWS_AS(SpectralMesh(bad, 2), cosim::Error);
}
