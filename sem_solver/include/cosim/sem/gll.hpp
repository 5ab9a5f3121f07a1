#pragma once
// Gauss–Lobatto–Legendre (GLL) basis on the reference interval [−1, 1] for the spectral-element method.
//
// The N+1 nodes are ξ_0 = −1 < ξ_1 < … < ξ_N = +1, the interior ones being the roots of P_N'(ξ). The
// quadrature weights are w_i = 2 / (N (N+1) P_N(ξ_i)²); the rule is exact for polynomials of degree
// ≤ 2N−1. The Lagrange polynomials l_j of the nodes form the nodal basis (l_j(ξ_i) = δ_ij).

#include <vector>

namespace cosim::sem {

inline constexpr int kMinDegree = 1;
inline constexpr int kMaxDegree = 10;

struct GllBasis {
  int degree = 0;                  ///< polynomial degree N (N+1 nodes)
  std::vector<double> nodes;       ///< ξ_i, ascending, size N+1
  std::vector<double> weights;     ///< w_i, size N+1
  std::vector<double> derivative;  ///< derivative[i*(N+1)+j] = l_j'(ξ_i), size (N+1)²
};

/// GLL nodes (Newton on (1−ξ²)P_N'(ξ) to round-off), weights and derivative matrix for degree 1..10.
/// Throws cosim::Error for a degree outside [1, 10].
GllBasis make_gll_basis(int degree);

/// Legendre polynomial P_n(x) by the three-term recurrence.
double legendre(int n, double x);

/// out[j] = l_j(xi) for the Lagrange polynomials of `nodes` (out has nodes.size() entries).
void lagrange_values(const std::vector<double>& nodes, double xi, double* out);

/// out[j] = l_j'(xi) for the Lagrange polynomials of `nodes` (exact also when xi coincides with a node).
void lagrange_derivatives(const std::vector<double>& nodes, double xi, double* out);

}  // namespace cosim::sem
