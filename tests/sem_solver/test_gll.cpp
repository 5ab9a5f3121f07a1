// GLL basis: quadrature exactness, derivative matrix, Lagrange interpolation.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "cosim/common/error.hpp"
#include "cosim/sem/gll.hpp"

using cosim::sem::GllBasis;
using cosim::sem::make_gll_basis;

namespace {
double ipow(double x, int k) {
  double r = 1.0;
  for (int i = 0; i < k; ++i) r *= x;
  return r;
}
double exact_moment(int k) { return k % 2 ? 0.0 : 2.0 / (k + 1); }
}  // namespace

TEST_CASE("GLL nodes are the roots of (1-x^2) P_N'(x), symmetric and ascending", "[unit]") {
  for (int n = 1; n <= 10; ++n) {
    const GllBasis b = make_gll_basis(n);
    REQUIRE(b.nodes.size() == static_cast<std::size_t>(n + 1));
    REQUIRE(b.nodes.front() == -1.0);
    REQUIRE(b.nodes.back() == 1.0);
    double worst = 0.0;
    for (int i = 0; i <= n; ++i) {
      // (1−x²)P_N'(x) = N (P_{N−1}(x) − x P_N(x)); its values are O(1), so round-off is ~1e-15.
      const double x = b.nodes[i];
      const double f = n * ((n >= 1 ? cosim::sem::legendre(n - 1, x) : 0.0) - x * cosim::sem::legendre(n, x));
      worst = std::max(worst, std::abs(f));
      if (i > 0) CHECK(b.nodes[i] > b.nodes[i - 1]);
      CHECK(b.nodes[i] == -b.nodes[n - i]);
    }
    std::printf("GLL N=%2d: max |(1-x^2)P_N'(x_i)| = %.2e\n", n, worst);
    CHECK(worst < 1e-13);  // ~100 ulp of O(1) quantities
  }
}

TEST_CASE("GLL quadrature is exact up to degree 2N-1 and not at 2N", "[unit]") {
  for (int n = 1; n <= 10; ++n) {
    const GllBasis b = make_gll_basis(n);
    double worst = 0.0;
    for (int k = 0; k <= 2 * n - 1; ++k) {
      double s = 0.0;
      for (int i = 0; i <= n; ++i) s += b.weights[i] * ipow(b.nodes[i], k);
      worst = std::max(worst, std::abs(s - exact_moment(k)));
    }
    double s2n = 0.0;
    for (int i = 0; i <= n; ++i) s2n += b.weights[i] * ipow(b.nodes[i], 2 * n);
    const double err2n = std::abs(s2n - exact_moment(2 * n));
    std::printf("GLL N=%2d: max error x^k, k<=2N-1: %.2e; error at x^2N: %.3e\n", n, worst, err2n);
    // Sums of N+1 terms of size <= 2: round-off ~ 1e-15; 1e-14 leaves a factor 10.
    CHECK(worst < 1e-14);
    // GLL is never exact at degree 2N (the error is (2N)!-scaled and > 1e-4 for N <= 10): the test can fail.
    CHECK(err2n > 1e-6);
  }
}

TEST_CASE("GLL derivative matrix differentiates polynomials of degree <= N exactly", "[unit]") {
  for (int n = 1; n <= 10; ++n) {
    const GllBasis b = make_gll_basis(n);
    double worst = 0.0;
    for (int k = 0; k <= n; ++k) {
      for (int i = 0; i <= n; ++i) {
        double d = 0.0;
        for (int j = 0; j <= n; ++j) d += b.derivative[i * (n + 1) + j] * ipow(b.nodes[j], k);
        const double exact = k == 0 ? 0.0 : k * ipow(b.nodes[i], k - 1);
        worst = std::max(worst, std::abs(d - exact));
      }
    }
    std::printf("GLL N=%2d: max derivative error on x^k, k<=N: %.2e\n", n, worst);
    // |D_ij| <= N(N+1)/4 ≈ 28 at N=10 and N+1 terms: round-off ~ 1e-13.
    CHECK(worst < 1e-12);
    // Not exact beyond degree N (shows the check can fail): x^{N+1}.
    double beyond = 0.0;
    for (int i = 0; i <= n; ++i) {
      double d = 0.0;
      for (int j = 0; j <= n; ++j) d += b.derivative[i * (n + 1) + j] * ipow(b.nodes[j], n + 1);
      beyond = std::max(beyond, std::abs(d - (n + 1) * ipow(b.nodes[i], n)));
    }
    CHECK(beyond > 1e-3);
  }
}

TEST_CASE("Lagrange values: partition of unity, nodal interpolation, polynomial reproduction", "[unit]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 1; n <= 10; ++n) {
    const GllBasis b = make_gll_basis(n);
    std::vector<double> l(n + 1), dl(n + 1);
    double pou = 0.0, nodal = 0.0, repro = 0.0, dmat = 0.0, drepro = 0.0;
    for (int i = 0; i <= n; ++i) {
      cosim::sem::lagrange_values(b.nodes, b.nodes[i], l.data());
      cosim::sem::lagrange_derivatives(b.nodes, b.nodes[i], dl.data());
      for (int j = 0; j <= n; ++j) {
        nodal = std::max(nodal, std::abs(l[j] - (i == j ? 1.0 : 0.0)));
        dmat = std::max(dmat, std::abs(dl[j] - b.derivative[i * (n + 1) + j]));
      }
    }
    for (int t = 0; t < 50; ++t) {
      const double x = u(rng);
      cosim::sem::lagrange_values(b.nodes, x, l.data());
      cosim::sem::lagrange_derivatives(b.nodes, x, dl.data());
      double s = 0.0, p = 0.0, dp = 0.0;
      for (int j = 0; j <= n; ++j) {
        s += l[j];
        p += l[j] * ipow(b.nodes[j], n);
        dp += dl[j] * ipow(b.nodes[j], n);
      }
      pou = std::max(pou, std::abs(s - 1.0));
      repro = std::max(repro, std::abs(p - ipow(x, n)));
      drepro = std::max(drepro, std::abs(dp - n * ipow(x, n - 1)));
    }
    std::printf("Lagrange N=%2d: |sum-1| %.1e, nodal %.1e, x^N %.1e, d/dx x^N %.1e, vs D %.1e\n", n, pou, nodal,
                repro, drepro, dmat);
    // Lebesgue constant of GLL nodes is < 3 for N <= 10: interpolation round-off stays ~1e-15; derivatives
    // carry the N² factor of the differentiation, hence 1e-12.
    CHECK(pou < 1e-13);
    CHECK(nodal < 1e-15);
    CHECK(repro < 1e-13);
    CHECK(drepro < 1e-12);
    CHECK(dmat < 1e-12);
  }
}

TEST_CASE("GLL basis rejects degrees outside 1..10", "[unit]") {
  CHECK_THROWS_AS(make_gll_basis(0), cosim::Error);
  CHECK_THROWS_AS(make_gll_basis(11), cosim::Error);
  CHECK_THROWS_WITH(make_gll_basis(-3), Catch::Matchers::Contains("-3"));
  CHECK_NOTHROW(make_gll_basis(10));
}
