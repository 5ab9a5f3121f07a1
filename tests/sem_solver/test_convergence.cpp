// Spatial convergence of the semi-discrete SEM on an exact free-vibration solution.
//
// Exact solution. On the free square [0, L]² the Lamé mode
//     u = (cos kx sin kz, −sin kx cos kz) cos ωt,   k = π/L,   ω = √2 k vs
// solves ρü = div σ for any Poisson ratio: div u = 0 (pure S wave, so ρü = μΔu = −2k²μ u), σxz ≡ 0 and
// σxx = −σzz = −2μk sin kx sin kz vanish on all four sides, so every boundary traction is zero.
// (The shear modes u = (cos πz/H, 0) cos ωt and (0, cos πx/L) cos ωt are NOT free-box modes: for the first,
// σxz = −μ(π/H) sin(πz/H) ≠ 0 on the vertical sides. A test below shows their discrete residual does not
// converge, while the Lamé mode's does.)
//
// Method. The semi-discrete system M ü = −K u is integrated with classical RK4 over one period T = 2π/ω from
// the nodal interpolant of u(0) and v(0) = 0, with ω dt ≤ 2e-3 (RK4 phase error ≈ 2π(ω dt)⁴/120 ≈ 1e-12, far
// below the spatial errors measured) and dt ≤ 2/sqrt(λ_max(M⁻¹K)) (RK4 is stable up to 2.83/sqrt(λ_max)).
// The error is the relative L2 norm of u_h(T) − u(T) computed with (N+3)² Gauss–Legendre points per element
// (not at the GLL nodes, where interpolation errors vanish). Theory: O(h^{N+1}) in L2 at fixed N, and
// exponential convergence in N at fixed h for this analytic solution.

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

#include "cosim/common/material.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/gll.hpp"
#include "cosim/sem/mesh.hpp"
#include "../support/results_record.hpp"

using namespace cosim::sem;

namespace {

const double kL = 1000.0;  // m
const cosim::Material kMat = cosim::Material::from_young_poisson(2000.0, 5.0e9, 0.3);
const double kPi = std::acos(-1.0);
const double kK = kPi / kL;
const double kOmega = std::sqrt(2.0) * kK * kMat.s_wave_speed;

void lame_mode(double x, double z, double& ux, double& uz) {
  ux = std::cos(kK * x) * std::sin(kK * z);
  uz = -std::sin(kK * x) * std::cos(kK * z);
}

// Smooth map fixing the boundary of [0, L]² as a set: interior vertices move by up to 0.05 L, so the
// bilinear elements are genuinely non-affine (and stay convex for ≥ 2 elements per side).
QuadMesh square_mesh(int nel, bool distorted) {
  QuadMesh q = make_rectangle_mesh(0.0, kL, 0.0, kL, nel, nel);
  if (distorted) {
    for (auto& v : q.vertices) {
      const double x = v[0] / kL, z = v[1] / kL;
      v[0] += 0.05 * kL * std::sin(kPi * x) * std::sin(2 * kPi * z);
      v[1] += 0.05 * kL * std::sin(2 * kPi * x) * std::sin(kPi * z);
    }
  }
  return q;
}

void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double t = std::cos(kPi * (i + 0.75) / (n + 0.5));
    for (int it = 0; it < 100; ++it) {
      const double p = legendre(n, t), pm1 = legendre(n - 1, t);
      const double dp = n * (t * p - pm1) / (t * t - 1.0);
      const double dt = p / dp;
      t -= dt;
      if (std::abs(dt) < 1e-16) break;
    }
    const double p = legendre(n, t), pm1 = legendre(n - 1, t);
    const double dp = n * (t * p - pm1) / (t * t - 1.0);
    x[i] = t;
    w[i] = 2.0 / ((1 - t * t) * dp * dp);
  }
}

// Relative L2 error of the nodal field u against the Lamé mode times `phase`, by Gauss quadrature.
double l2_error(const SpectralMesh& sm, const std::vector<double>& u, double phase) {
  const int np = sm.degree() + 1;
  std::vector<double> gx, gw;
  gauss_legendre(sm.degree() + 3, gx, gw);
  std::vector<double> lx(np), lz(np);
  double err = 0.0, ref = 0.0;
  const auto& quad = sm.quad_mesh();
  for (int e = 0; e < sm.n_elements(); ++e) {
    for (std::size_t b = 0; b < gx.size(); ++b) {
      for (std::size_t a = 0; a < gx.size(); ++a) {
        const double xi = gx[a], eta = gx[b];
        lagrange_values(sm.basis().nodes, xi, lx.data());
        lagrange_values(sm.basis().nodes, eta, lz.data());
        double ux = 0.0, uz = 0.0;
        for (int j = 0; j < np; ++j) {
          for (int i = 0; i < np; ++i) {
            const int g = sm.global_index(e, i, j);
            ux += lx[i] * lz[j] * u[2 * g];
            uz += lx[i] * lz[j] * u[2 * g + 1];
          }
        }
        const double dnx[4] = {-(1 - eta) / 4, (1 - eta) / 4, (1 + eta) / 4, -(1 + eta) / 4};
        const double dne[4] = {-(1 - xi) / 4, -(1 + xi) / 4, (1 + xi) / 4, (1 - xi) / 4};
        double xa = 0, xb = 0, za = 0, zb = 0;
        for (int c = 0; c < 4; ++c) {
          const auto& v = quad.vertices[quad.elements[e][c]];
          xa += dnx[c] * v[0];
          xb += dne[c] * v[0];
          za += dnx[c] * v[1];
          zb += dne[c] * v[1];
        }
        const double jw = (xa * zb - xb * za) * gw[a] * gw[b];
        const auto p = sm.map_to_physical(e, xi, eta);
        double ex = 0.0, ez = 0.0;
        lame_mode(p[0], p[1], ex, ez);
        ex *= phase;
        ez *= phase;
        err += jw * ((ux - ex) * (ux - ex) + (uz - ez) * (uz - ez));
        ref += jw * (ex * ex + ez * ez);
      }
    }
  }
  return std::sqrt(err / ref);
}

// RK4 on M ü = −K u over one period; returns the relative L2 displacement error at T.
double period_error(int nel, int degree, bool distorted) {
  const SpectralMesh sm(square_mesh(nel, distorted), degree);
  const ElasticOperator op(sm, kMat);
  const int nd = op.n_dofs();
  std::vector<double> u(nd), v(nd, 0.0);
  for (int g = 0; g < sm.n_points(); ++g) lame_mode(sm.x()[g], sm.z()[g], u[2 * g], u[2 * g + 1]);
  const double period = 2.0 * kPi / kOmega;
  const double lmax = op.max_eigenvalue_estimate(100);
  const double dt_max = std::min(2e-3 / kOmega, 2.0 / std::sqrt(1.1 * lmax));
  const int steps = static_cast<int>(std::ceil(period / dt_max));
  const double dt = period / steps;
  std::vector<double> ku(nd), u1(nd), v1(nd), ku_acc(nd), v_acc(nd);
  const auto& im = op.inverse_mass();
  auto accel = [&](const std::vector<double>& x, std::vector<double>& a) {
    op.apply_stiffness(x.data(), ku.data());
    for (int d = 0; d < nd; ++d) a[d] = -im[d / 2] * ku[d];
  };
  std::vector<double> a(nd);
  for (int s = 0; s < steps; ++s) {
    // Stage k_i = (v_i, a_i). Accumulate Σ b_i k_i in (v_acc, ku_acc).
    accel(u, a);  // stage 1 at (u, v)
    for (int d = 0; d < nd; ++d) {
      v_acc[d] = v[d];
      ku_acc[d] = a[d];
      u1[d] = u[d] + 0.5 * dt * v[d];
      v1[d] = v[d] + 0.5 * dt * a[d];
    }
    accel(u1, a);  // stage 2 at (u1, v1)
    for (int d = 0; d < nd; ++d) {
      v_acc[d] += 2 * v1[d];
      ku_acc[d] += 2 * a[d];
      const double vv = v1[d];
      u1[d] = u[d] + 0.5 * dt * vv;
      v1[d] = v[d] + 0.5 * dt * a[d];
    }
    accel(u1, a);  // stage 3
    for (int d = 0; d < nd; ++d) {
      v_acc[d] += 2 * v1[d];
      ku_acc[d] += 2 * a[d];
      const double vv = v1[d];
      u1[d] = u[d] + dt * vv;
      v1[d] = v[d] + dt * a[d];
    }
    accel(u1, a);  // stage 4
    for (int d = 0; d < nd; ++d) {
      v_acc[d] += v1[d];
      ku_acc[d] += a[d];
      u[d] += dt / 6.0 * v_acc[d];
      v[d] += dt / 6.0 * ku_acc[d];
    }
  }
  return l2_error(sm, u, std::cos(kOmega * steps * dt));
}

}  // namespace

TEST_CASE("Lame mode: spectral convergence in N at fixed h (distorted 4x4 mesh)", "[integration]") {
  std::vector<double> err;
  for (int n = 1; n <= 8; ++n) {
    err.push_back(period_error(4, n, true));
    std::printf("spectral: N=%d, 4x4 distorted, L2 error after one period %.3e%s\n", n, err.back(),
                n > 1 ? (" (ratio " + std::to_string(err[n - 2] / err.back()) + ")").c_str() : "");
  }
  for (int n = 2; n <= 8; ++n) {
    // Floor: time/round-off error ~1e-11; above it every +1 in N must gain at least a factor 5.
    if (err[n - 1] > 1e-10) {
      cosim::testing::record_result("sem.lame_mode.spectral.n" + std::to_string(n) + ".error_ratio",
                                    err[n - 2] / err[n - 1], cosim::testing::at_least(5.0), cosim::testing::Unit::ratio,
                                    "Lamé mode, 4x4 distorted mesh: L2 error at degree " + std::to_string(n - 1) +
                                        " / at degree " + std::to_string(n));
      CHECK(err[n - 2] / err[n - 1] >= 5.0);
    }
  }
  cosim::testing::record_result("sem.lame_mode.spectral.n8.error", err.back(), cosim::testing::below(1e-6),
                                cosim::testing::Unit::fraction,
                                "Lamé mode, 4x4 distorted mesh, degree 8: relative L2 error after one period (at "
                                "the time step's and round-off's floor)",
                                cosim::testing::Shown::round_off);
  CHECK(err.back() < 1e-6);
}

TEST_CASE("Lame mode: algebraic convergence O(h^(N+1)) at fixed N", "[integration]") {
  for (const bool distorted : {false, true}) {
    for (int n = 1; n <= 4; ++n) {
      std::vector<int> levels = n <= 2 ? std::vector<int>{4, 8, 16, 32} : std::vector<int>{4, 8, 16};
      std::vector<double> err;
      for (int nel : levels) err.push_back(period_error(nel, n, distorted));
      std::printf("h-convergence N=%d (%s):", n, distorted ? "distorted" : "rectangles");
      for (std::size_t i = 0; i < levels.size(); ++i) {
        std::printf(" h=L/%d %.3e", levels[i], err[i]);
        if (i > 0) std::printf(" (order %.2f)", std::log2(err[i - 1] / err[i]));
      }
      std::printf("\n");
      const double order = std::log2(err[err.size() - 2] / err.back());
      // L2 theory for Q_N elements: order N+1; allow 0.3 for pre-asymptotic effects.
      cosim::testing::record_result(
          std::string("sem.lame_mode.h_convergence.") + (distorted ? "distorted" : "rectangles") + ".n" +
              std::to_string(n) + ".order",
          order, cosim::testing::at_least(n + 1 - 0.3), cosim::testing::Unit::ratio,
          std::string("Lamé mode, ") + (distorted ? "distorted" : "rectangular") + " elements of degree " +
              std::to_string(n) + ": convergence order in h (last two levels)");
      CHECK(order >= n + 1 - 0.3);
    }
  }
}

TEST_CASE("Only a traction-free mode is consistent with the free-boundary operator", "[integration]") {
  // Residual r = K u − ω² M u of the nodal interpolant of a mode. It converges for the Lamé mode, and it does
  // not for the shear mode u = (cos πz/L, 0) (ω = π vs/L) whose traction σxz on x = 0, L is not zero.
  const double w_shear = kPi * kMat.s_wave_speed / kL;
  double prev_lame = 0.0, prev_shear = 0.0;
  for (int nel : {4, 8, 16}) {
    const SpectralMesh sm(square_mesh(nel, false), 3);
    const ElasticOperator op(sm, kMat);
    std::vector<double> u(op.n_dofs()), s(op.n_dofs()), ku(op.n_dofs());
    for (int g = 0; g < sm.n_points(); ++g) {
      lame_mode(sm.x()[g], sm.z()[g], u[2 * g], u[2 * g + 1]);
      s[2 * g] = std::cos(kPi * sm.z()[g] / kL);
      s[2 * g + 1] = 0.0;
    }
    auto rel_residual = [&](const std::vector<double>& f, double w) {
      op.apply_stiffness(f.data(), ku.data());
      double r = 0.0, m = 0.0;
      for (int d = 0; d < op.n_dofs(); ++d) {
        const double mu = w * w * op.mass()[d / 2] * f[d];
        r += (ku[d] - mu) * (ku[d] - mu);
        m += mu * mu;
      }
      return std::sqrt(r / m);
    };
    const double rl = rel_residual(u, kOmega), rs = rel_residual(s, w_shear);
    std::printf("consistency N=3, h=L/%d: Lame residual %.3e, shear-mode residual %.3e\n", nel, rl, rs);
    if (prev_lame > 0.0) {
      const std::string level = "h=L/" + std::to_string(nel);
      cosim::testing::record_result("sem.consistency.n3.L" + std::to_string(nel) + ".lame_residual_ratio",
                                    prev_lame / rl, cosim::testing::above(4.0), cosim::testing::Unit::ratio,
                                    "degree 3, " + level + ": Lamé mode's residual at h*2 / at h (converges)");
      cosim::testing::record_result("sem.consistency.n3.L" + std::to_string(nel) + ".shear_residual_ratio",
                                    prev_shear / rs, cosim::testing::below(1.0), cosim::testing::Unit::ratio,
                                    "degree 3, " + level + ": shear mode's residual at h*2 / at h (does not converge)");
      CHECK(prev_lame / rl > 4.0);   // converges (observed ~ h^4 here)
      CHECK(prev_shear / rs < 1.0);  // does not converge (grows like h^-1/2: boundary tractions)
    }
    prev_lame = rl;
    prev_shear = rs;
  }
}
