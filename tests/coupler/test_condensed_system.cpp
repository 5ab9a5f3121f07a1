// The condensed interface system H Λ = S: assembly from participants' triplets, checks, CHOLMOD solve.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cosim/common/error.hpp"
#include "cosim/coupler/condensed_system.hpp"

namespace {

using cosim::coupler::OperatorContribution;
using cosim::coupler::Triplet;

/// A contribution of explicit entries only (no Woodbury factor).
OperatorContribution explicit_part(std::string participant, std::vector<Triplet> triplets = {}) {
  OperatorContribution contribution;
  contribution.participant = std::move(participant);
  contribution.triplets = std::move(triplets);
  return contribution;
}

// A symmetric positive definite "interface mass operator" like the SEM's: a banded Gram matrix
// H(i,j) = Σ_g φ_g(x_i) φ_g(x_j) / m_g, built here from random positive weights.
OperatorContribution banded_spd(const std::string& name, int n, unsigned seed) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> weight(0.1, 1.0);
  OperatorContribution contribution = explicit_part(name);
  // H = B Bᵀ / m with B lower bidiagonal: SPD, tridiagonal.
  std::vector<double> diagonal(n), lower(n);
  for (int i = 0; i < n; ++i) {
    diagonal[i] = weight(generator);
    lower[i] = 0.5 * weight(generator);
  }
  for (int i = 0; i < n; ++i) {
    double hii = diagonal[i] * diagonal[i] + (i > 0 ? lower[i] * lower[i] : 0.0);
    contribution.triplets.push_back({i, i, 1e-3 * hii});
    if (i + 1 < n) {
      const double hij = 1e-3 * diagonal[i] * lower[i + 1];
      contribution.triplets.push_back({i, i + 1, hij});
      contribution.triplets.push_back({i + 1, i, hij});
    }
  }
  return contribution;
}

}  // namespace

TEST_CASE("condensed system: H = H1 + H2 solved by CHOLMOD to round-off", "[unit][coupler]") {
  const int n = 400;
  OperatorContribution sem = banded_spd("sem", n, 1);
  // The DEM's C2 M2⁻¹ C2ᵀ is diagonal: 1/m per particle dof.
  OperatorContribution dem = explicit_part("dem");
  for (int i = 0; i < n; ++i) dem.triplets.push_back({i, i, 1.0 / (1000.0 + i)});
  cosim::coupler::CondensedSystem system(n, {sem, dem});
  std::vector<double> rhs(n), solution(n);
  for (int i = 0; i < n; ++i) rhs[i] = std::sin(0.1 * i);
  system.solve(rhs.data(), solution.data());
  const double residual = system.relative_residual(rhs.data(), solution.data());
  std::printf("CHOLMOD: n = %lld, nnz = %lld, rcond estimate %.3e, supernodal %d, relative residual %.3e\n",
              static_cast<long long>(system.n_rows()), static_cast<long long>(system.n_nonzeros()),
              system.reciprocal_condition_estimate(), system.supernodal() ? 1 : 0, residual);
  CHECK(system.n_nonzeros() == 3 * n - 2);
  CHECK(residual < 1e-13);  // a few ulps times the condition number (~10 here)
  // A second solve reuses the factor and the workspaces and gives the same numbers.
  std::vector<double> again(n);
  system.solve(rhs.data(), again.data());
  CHECK(again == solution);
}

TEST_CASE("condensed system: two identical component blocks are factorised once, at half size", "[unit][coupler]") {
  // What both solvers send: H(2i + c, 2j + c) = Hs(i, j) for c = 0 (x) and 1 (z), no x-z coupling.
  const int n = 300;
  const OperatorContribution scalar = banded_spd("sem", n, 3);
  OperatorContribution sem = explicit_part("sem"), dem = explicit_part("dem");
  for (const Triplet& t : scalar.triplets) {
    for (int c = 0; c < 2; ++c) sem.triplets.push_back({2 * t.row + c, 2 * t.col + c, t.value});
  }
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 2; ++c) dem.triplets.push_back({2 * i + c, 2 * i + c, 1.0 / (1000.0 + i)});
  }
  std::vector<double> rhs(2 * n), solution(2 * n);
  for (int i = 0; i < 2 * n; ++i) rhs[i] = std::sin(0.1 * i) + (i % 2 == 1 ? 2.0 : 0.0);
  cosim::coupler::CondensedSystem split(2 * n, {sem, dem});
  split.solve(rhs.data(), solution.data());
  const double residual = split.relative_residual(rhs.data(), solution.data());
  std::printf("split components %d: relative residual %.3e\n", split.split_components() ? 1 : 0, residual);
  CHECK(split.split_components());
  CHECK(residual < 1e-13);
  // One entry of the z block off by one ulp: the blocks differ, the full system is factorised, same answer.
  OperatorContribution uneven = dem;
  uneven.triplets[1].value = std::nextafter(uneven.triplets[1].value, 1.0);
  cosim::coupler::CondensedSystem full(2 * n, {sem, uneven});
  std::vector<double> full_solution(2 * n);
  full.solve(rhs.data(), full_solution.data());
  CHECK_FALSE(full.split_components());
  CHECK(full.relative_residual(rhs.data(), full_solution.data()) < 1e-13);
  double largest_difference = 0.0, largest = 0.0;
  for (int i = 0; i < 2 * n; ++i) {
    largest_difference = std::max(largest_difference, std::abs(full_solution[i] - solution[i]));
    largest = std::max(largest, std::abs(solution[i]));
  }
  CHECK(largest_difference <= 1e-12 * largest);
  // An x-z coupling also keeps the full system.
  OperatorContribution coupled = dem;
  coupled.triplets.push_back({0, 1, 1e-9});
  coupled.triplets.push_back({1, 0, 1e-9});
  CHECK_FALSE(cosim::coupler::CondensedSystem(2 * n, {sem, coupled}).split_components());
  // Not positive definite in the split form: the row is reported in H's numbering (2r).
  OperatorContribution negative = explicit_part("dem");
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 2; ++c) negative.triplets.push_back({2 * i + c, 2 * i + c, i == 7 ? -1.0 : 1.0});
  }
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(2 * n, {negative}),
                    Catch::Contains("not positive definite") && Catch::Contains("row 14 of 600"));
}

TEST_CASE("condensed system: duplicate triplets are summed", "[unit][coupler]") {
  OperatorContribution a = explicit_part("a", {{0, 0, 1.0}, {0, 0, 1.0}, {1, 1, 4.0}});
  cosim::coupler::CondensedSystem system(2, {a});
  const double rhs[2] = {2.0, 4.0};
  double x[2];
  system.solve(rhs, x);
  CHECK(x[0] == Approx(1.0).epsilon(1e-15));
  CHECK(x[1] == Approx(1.0).epsilon(1e-15));
}

TEST_CASE("condensed system: non-symmetric, indefinite or malformed operators are refused", "[unit][coupler]") {
  OperatorContribution skew = explicit_part("sem", {{0, 0, 1.0}, {1, 1, 1.0}, {0, 1, 0.5}, {1, 0, 0.4}});
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(2, {skew}),
                    Catch::Contains("'sem' is not symmetric") && Catch::Contains("H(1, 0)"));
  OperatorContribution indefinite = explicit_part("dem", {{0, 0, 1.0}, {1, 1, -1.0}});
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(2, {indefinite}),
                    Catch::Contains("not positive definite") && Catch::Contains("row 1"));
  OperatorContribution singular = explicit_part("dem", {{0, 0, 1.0}});  // row 1 empty: an interface point nobody holds
  CHECK_THROWS_AS(cosim::coupler::CondensedSystem(2, {singular}), cosim::Error);
  OperatorContribution outside = explicit_part("sem", {{0, 2, 1.0}});
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(2, {outside}), Catch::Contains("outside the 2 x 2 system"));
  OperatorContribution nan = explicit_part("sem", {{0, 0, std::nan("")}});
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(1, {nan}), Catch::Contains("not finite"));
}

namespace {

// An SEM-like factored part: n_points interface points, each interpolating from `per_point` of n_nodes nodes
// (B(i, g) = positive weights summing to 1, clustered like a band's elements: a partition of unity, as a
// Lagrange basis), D = 1/m_g with the α1-weighted masses of GLL points carrying ~25 m² of a 2200 kg/m³ medium;
// component-interleaved twice.
OperatorContribution factored_sem(int n_points, int n_nodes, int per_point, unsigned seed) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> weight(0.05, 1.0), mass(0.05 * 5.5e4, 0.95 * 5.5e4);
  OperatorContribution sem = explicit_part("sem");
  sem.n_inner = 2 * n_nodes;
  for (int g = 0; g < n_nodes; ++g) {
    const double inverse_mass = 1.0 / mass(generator);
    sem.inner.push_back(inverse_mass);
    sem.inner.push_back(inverse_mass);
  }
  for (int i = 0; i < n_points; ++i) {
    const int first = std::min(n_nodes - per_point, (i * n_nodes) / n_points);
    std::vector<double> w(static_cast<std::size_t>(per_point));
    double sum = 0.0;
    for (double& value : w) sum += (value = weight(generator));
    for (int k = 0; k < per_point; ++k) {
      for (int c = 0; c < 2; ++c) sem.factor.push_back({2 * i + c, 2 * (first + k) + c, w[k] / sum});
    }
  }
  return sem;
}

OperatorContribution diagonal_dem(int n_points, double heavy) {
  OperatorContribution dem = explicit_part("dem");
  for (int i = 0; i < n_points; ++i) {
    // Particle masses of a ramped band: α2 from 0.05 to 0.95 of a 5 m lattice cell (4.8e4 kg/m), times `heavy`.
    const double m = heavy * 4.8e4 * (0.05 + 0.9 * i / (n_points - 1.0));
    for (int c = 0; c < 2; ++c) dem.triplets.push_back({2 * i + c, 2 * i + c, 1.0 / m});
  }
  return dem;
}

// The same contribution with its factored part multiplied out into explicit triplets.
OperatorContribution multiplied_out(const OperatorContribution& factored) {
  std::map<std::pair<std::int64_t, std::int64_t>, double> entries;
  std::map<std::int64_t, std::vector<std::pair<std::int64_t, double>>> by_column;
  for (const Triplet& t : factored.factor) by_column[t.col].emplace_back(t.row, t.value);
  for (const auto& [col, column] : by_column) {
    for (const auto& [r, vr] : column) {
      for (const auto& [s, vs] : column) entries[{r, s}] += vr * vs * factored.inner[static_cast<std::size_t>(col)];
    }
  }
  OperatorContribution out = explicit_part(factored.participant, factored.triplets);
  for (const auto& [key, value] : entries) out.triplets.push_back({key.first, key.second, value});
  return out;
}

}  // namespace

TEST_CASE("condensed system: a factored H1 = B D Bᵀ is solved through the inner system (Woodbury) to round-off",
          "[unit][coupler]") {
  // Many more points than nodes, as when the DEM is tied at every particle of the band: 1200 points share 150
  // nodes, 25 each.
  const int n_points = 1200, n_nodes = 150;
  const OperatorContribution sem = factored_sem(n_points, n_nodes, 25, 11);
  std::vector<double> rhs(2 * n_points), woodbury_solution(2 * n_points), direct_solution(2 * n_points);
  for (int i = 0; i < 2 * n_points; ++i) rhs[i] = std::sin(0.01 * i) + (i % 2 == 1 ? 0.5 : 0.0);
  // The lattice's particles, and particles 1000 times heavier (the SEM's share then dominates H: the two terms of
  // the Woodbury formula nearly cancel, which the refinement step repairs).
  for (const double heavy : {1.0, 1000.0}) {
    const OperatorContribution dem = diagonal_dem(n_points, heavy);
    cosim::coupler::CondensedSystem woodbury(2 * n_points, {sem, dem});
    cosim::coupler::CondensedSystem direct(2 * n_points, {multiplied_out(sem), dem});
    REQUIRE(woodbury.woodbury());
    REQUIRE_FALSE(direct.woodbury());
    CHECK(woodbury.split_components());
    CHECK(direct.split_components());
    CHECK(woodbury.n_factor_rows() == n_nodes);       // the inner system, half size
    CHECK(direct.n_factor_rows() == n_points);
    woodbury.solve(rhs.data(), woodbury_solution.data());
    direct.solve(rhs.data(), direct_solution.data());
    double difference = 0.0, largest = 0.0;
    for (int i = 0; i < 2 * n_points; ++i) {
      difference = std::max(difference, std::abs(woodbury_solution[i] - direct_solution[i]));
      largest = std::max(largest, std::abs(direct_solution[i]));
    }
    const double residual = woodbury.relative_residual(rhs.data(), woodbury_solution.data());
    const double direct_residual = direct.relative_residual(rhs.data(), direct_solution.data());
    std::printf("Woodbury (particle masses x %g): %s\n  residual %.2e (direct %.2e), max |Λ_W − Λ_direct| / max |Λ| = "
                "%.2e; H non-zeros %lld direct, K %lld\n",
                heavy, woodbury.describe().c_str(), residual, direct_residual, difference / largest,
                static_cast<long long>(direct.n_nonzeros()), static_cast<long long>(woodbury.n_nonzeros()));
    // Backward stable as the direct solve is (measured: at or below its residual, 2e-15 and 1e-13 here, where
    // the condition grows with the particles' weight; 2e-16 in the Lamb runs).
    CHECK(residual < 2.0 * direct_residual + 1e-16);
    CHECK(difference <= 1e-12 * largest);
    // The refinement step is taken only where the probes lose more than kRefinementThreshold: for the heavy
    // particles, not for the lattice's (probe residual 1.2e-14).
    std::printf("  probe residual %.2e: %s\n", woodbury.probe_residual(), woodbury.refines() ? "refined" : "not refined");
    CHECK(woodbury.refines() == (heavy > 1.0));
    CHECK(woodbury.refines() == (woodbury.probe_residual() > cosim::coupler::kRefinementThreshold));
    if (!woodbury.refines()) CHECK(residual <= cosim::coupler::kRefinementThreshold);
    CHECK(woodbury.n_nonzeros() < direct.n_nonzeros() / 10);
  }
  // A non-diagonal explicit part: H is multiplied out and factorised directly, the same Λ.
  OperatorContribution coupled = diagonal_dem(n_points, 1.0);
  coupled.triplets.push_back({0, 2, 1e-9});
  coupled.triplets.push_back({2, 0, 1e-9});
  cosim::coupler::CondensedSystem fallback(2 * n_points, {sem, coupled});
  CHECK_FALSE(fallback.woodbury());
  fallback.solve(rhs.data(), woodbury_solution.data());
  CHECK(fallback.relative_residual(rhs.data(), woodbury_solution.data()) < 1e-13);
  // A point no node reaches and no particle holds: H is singular, refused.
  OperatorContribution orphan = sem;
  orphan.factor.erase(std::remove_if(orphan.factor.begin(), orphan.factor.end(),
                                     [](const Triplet& t) { return t.row < 2; }),
                      orphan.factor.end());
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(2 * n_points, {orphan}), Catch::Contains("not positive definite"));
}

TEST_CASE("condensed system: the Woodbury products on several threads give the one-thread solution bit for bit",
          "[unit][coupler]") {
  // As large as the threshold at which the threads are chosen by default (B: 100 000 entries per component).
  const int n_points = 4000, n_nodes = 500;
  const OperatorContribution sem = factored_sem(n_points, n_nodes, 25, 5);
  const OperatorContribution dem = diagonal_dem(n_points, 3.0);
  std::vector<double> rhs(2 * n_points);
  for (int i = 0; i < 2 * n_points; ++i) rhs[i] = std::cos(0.003 * i) - (i % 2 == 0 ? 0.25 : 0.0);
  cosim::coupler::CondensedSystem one(2 * n_points, {sem, dem}, 1e-12, 1);
  REQUIRE(one.woodbury());
  CHECK(one.solve_threads() == 1);
  std::vector<double> reference(2 * n_points);
  one.solve(rhs.data(), reference.data());
  for (const int threads : {2, 3, 4}) {
    cosim::coupler::CondensedSystem team(2 * n_points, {sem, dem}, 1e-12, threads);
    CHECK(team.solve_threads() == threads);
    std::vector<double> solution(2 * n_points);
    for (int repeat = 0; repeat < 3; ++repeat) {  // the team's helpers are reused between solves
      team.solve(rhs.data(), solution.data());
      CHECK(solution == reference);
    }
  }
  CHECK_THROWS_WITH(cosim::coupler::CondensedSystem(2 * n_points, {sem, dem}, 1e-12, -1),
                    Catch::Contains("threads must be >= 0"));
}
