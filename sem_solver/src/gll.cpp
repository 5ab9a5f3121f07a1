#include "cosim/sem/gll.hpp"

#include <cmath>
#include <string>

#include "cosim/common/error.hpp"

namespace cosim::sem {

namespace {

// P_{n-1}(x) and P_n(x) together (n ≥ 1).
void legendre_pair(int n, double x, double& p_nm1, double& p_n) {
  double p0 = 1.0;
  double p1 = x;
  for (int k = 2; k <= n; ++k) {
    const double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
    p0 = p1;
    p1 = p2;
  }
  p_nm1 = p0;
  p_n = p1;
}

}  // namespace

double legendre(int n, double x) {
  if (n == 0) return 1.0;
  double a = 0.0;
  double b = 0.0;
  legendre_pair(n, x, a, b);
  return b;
}

GllBasis make_gll_basis(int degree) {
  require(degree >= kMinDegree && degree <= kMaxDegree,
          "GLL basis: polynomial degree " + std::to_string(degree) + " is outside the supported range [" +
              std::to_string(kMinDegree) + ", " + std::to_string(kMaxDegree) + "]");
  const int n = degree;
  const int np = n + 1;
  GllBasis basis;
  basis.degree = n;
  basis.nodes.assign(np, 0.0);
  basis.weights.assign(np, 0.0);
  basis.derivative.assign(static_cast<std::size_t>(np) * np, 0.0);

  // Nodes. f(ξ) = (1−ξ²) P_N'(ξ) = N (P_{N−1} − ξ P_N) and, by Legendre's equation, f'(ξ) = −N(N+1) P_N,
  // so the Newton step is ξ ← ξ + (P_{N−1} − ξ P_N) / ((N+1) P_N). Start from the Chebyshev–Gauss–Lobatto
  // points, which interlace the GLL points closely enough for quadratic convergence from the first step.
  const double pi = std::acos(-1.0);
  basis.nodes[0] = -1.0;
  basis.nodes[n] = 1.0;
  for (int i = 1; i < n; ++i) {
    double x = -std::cos(pi * i / n);
    for (int it = 0; it < 100; ++it) {
      double pm1 = 0.0;
      double p = 0.0;
      legendre_pair(n, x, pm1, p);
      const double dx = (pm1 - x * p) / ((n + 1.0) * p);
      x += dx;
      if (std::abs(dx) < 1e-16) break;
    }
    basis.nodes[i] = x;
  }
  // Enforce the exact symmetry ξ_i = −ξ_{N−i} (removes the last-bit asymmetry of the Newton iterates).
  for (int i = 0; i <= n / 2; ++i) {
    const double s = 0.5 * (basis.nodes[n - i] - basis.nodes[i]);
    basis.nodes[i] = -s;
    basis.nodes[n - i] = s;
  }
  if (n % 2 == 0) basis.nodes[n / 2] = 0.0;

  std::vector<double> pn(np);
  for (int i = 0; i < np; ++i) {
    pn[i] = legendre(n, basis.nodes[i]);
    basis.weights[i] = 2.0 / (n * (n + 1.0) * pn[i] * pn[i]);
  }

  // Derivative matrix D_ij = l_j'(ξ_i) = P_N(ξ_i) / (P_N(ξ_j)(ξ_i − ξ_j)) for i ≠ j; the diagonal is the
  // negative row sum (derivative of a constant is zero), which is more accurate than the closed form.
  for (int i = 0; i < np; ++i) {
    double row_sum = 0.0;
    for (int j = 0; j < np; ++j) {
      if (i == j) continue;
      const double d = pn[i] / (pn[j] * (basis.nodes[i] - basis.nodes[j]));
      basis.derivative[static_cast<std::size_t>(i) * np + j] = d;
      row_sum += d;
    }
    basis.derivative[static_cast<std::size_t>(i) * np + i] = -row_sum;
  }
  return basis;
}

void lagrange_values(const std::vector<double>& nodes, double xi, double* out) {
  const int np = static_cast<int>(nodes.size());
  for (int j = 0; j < np; ++j) {
    double v = 1.0;
    for (int k = 0; k < np; ++k) {
      if (k != j) v *= (xi - nodes[k]) / (nodes[j] - nodes[k]);
    }
    out[j] = v;
  }
}

void lagrange_derivatives(const std::vector<double>& nodes, double xi, double* out) {
  // l_j'(ξ) = Σ_{m≠j} 1/(ξ_j−ξ_m) Π_{k≠j,m} (ξ−ξ_k)/(ξ_j−ξ_k): valid everywhere, including at the nodes.
  const int np = static_cast<int>(nodes.size());
  for (int j = 0; j < np; ++j) {
    double sum = 0.0;
    for (int m = 0; m < np; ++m) {
      if (m == j) continue;
      double prod = 1.0 / (nodes[j] - nodes[m]);
      for (int k = 0; k < np; ++k) {
        if (k != j && k != m) prod *= (xi - nodes[k]) / (nodes[j] - nodes[k]);
      }
      sum += prod;
    }
    out[j] = sum;
  }
}

}  // namespace cosim::sem
