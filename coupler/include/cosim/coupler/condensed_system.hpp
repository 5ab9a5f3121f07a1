#pragma once
// The condensed interface system of the coupling (seed eq. 15, DESIGN §2):
//   H Λ = S,   H = Σ_i C_i M_i⁻¹ C_iᵀ,   S = Σ_i C_i ã_i,
// assembled from the participants' sparse triplets, checked symmetric positive definite, factorised once with
// CHOLMOD (H is constant while the masses and the interface points are), then solved every time step.
//
// Two ways to solve, chosen from what the participants send (common/sparse_triplets.hpp):
//   direct:   every H_i explicit: H = Σ H_i is factorised.
//   Woodbury: H = A + B D Bᵀ, with A the sum of the explicit parts and diagonal (the DEM's H2 = diag(1/m): its
//             C2 selects particles), B D Bᵀ the factored parts (the SEM's C1 M1⁻¹ C1ᵀ, B = C1, D = M1⁻¹ at the
//             GLL points under the interface). Then H⁻¹ = A⁻¹ − A⁻¹ B K⁻¹ Bᵀ A⁻¹ with the inner matrix
//             K = D⁻¹ + Bᵀ A⁻¹ B (Woodbury's identity), whose size is the number of GLL points under the
//             interface and whose sparsity is that of an element mass matrix: tied over a band, H has (points
//             per element)² entries per element and grows with the fourth power of the particle density; K does
//             not grow at all. Λ = y − A⁻¹ B u with y = A⁻¹ S and K u = Bᵀ y. The same Λ to round-off.
// Either way, when H = Hs ⊗ I2 (only like components coupled, both blocks equal bit for bit: both solvers'
// operators) the half-size system is factorised once and both components solved in one pass.
//
// Units: H maps interface forces per unit thickness (N/m) to accelerations (m/s²): [H] = m/kg; S is in m/s² and
// Λ in N/m. This class sees no mesh and no particle: only interface-sized numbers.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cosim::coupler {

struct Triplet {
  std::int64_t row = 0;
  std::int64_t col = 0;
  double value = 0.0;
};

/// One participant's contribution H_i = matrix + factor · diag(inner) · factorᵀ: `triplets` n_rows × n_rows (both
/// triangles; duplicates are summed), `factor` n_rows × n_inner (duplicates summed), `inner` n_inner values ≥ 0.
struct OperatorContribution {
  std::string participant;
  std::vector<Triplet> triplets;
  std::int64_t n_inner = 0;
  std::vector<Triplet> factor;
  std::vector<double> inner;
};

/// Above this relative residual of the unrefined Woodbury solve of the set-up probes, each solve takes a step of
/// iterative refinement (four more products with B). The bound is the one the coupling loop's verification holds
/// H Λ = S to (RESULTS.md coupling_loop.condensed_residual): the ties then hold to 1e-12 of S a level, and the
/// drift correction (docs/COUPLING.md) takes what that integrates to back to round-off. Every coupled
/// configuration shipped has probes at 4e-14–1e-13 (the runs' own residuals: 2e-16 refined, 6e-15 not).
inline constexpr double kRefinementThreshold = 1e-12;

class CondensedSystem {
 public:
  /// Sums the contributions into H (n_rows × n_rows), checks that each explicit part is symmetric to
  /// `symmetry_tolerance` relative to its largest entry, and that H is positive definite (CHOLMOD's
  /// factorisation succeeds); throws cosim::Error naming the participant, the entry or the row otherwise.
  /// `threads`: threads for the Woodbury path's products with B and Bᵀ (the participants wait while the coupler
  /// solves); 0 chooses: the machine's cores (at most 4) when B has 100 000 entries or more, else 1. The
  /// solution is the same bit for bit on any number of threads.
  CondensedSystem(std::int64_t n_rows, const std::vector<OperatorContribution>& contributions,
                  double symmetry_tolerance = 1e-12, int threads = 0);
  ~CondensedSystem();
  CondensedSystem(const CondensedSystem&) = delete;
  CondensedSystem& operator=(const CondensedSystem&) = delete;

  /// Λ = H⁻¹ S. `rhs` and `solution` have n_rows() entries and do not overlap. Reuses CHOLMOD workspaces: no
  /// allocation after the first call.
  void solve(const double* rhs, double* solution);

  [[nodiscard]] std::int64_t n_rows() const { return n_rows_; }
  /// Rows of the matrix CHOLMOD factorises: H's, or the inner K's (Woodbury), halved when split.
  [[nodiscard]] std::int64_t n_factor_rows() const;
  /// Non-zeros of the factorised matrix (H, or K), both triangles, before any halving.
  [[nodiscard]] std::int64_t n_nonzeros() const { return n_nonzeros_; }
  /// CHOLMOD's cheap reciprocal condition estimate of the factor (diagonal-based).
  [[nodiscard]] double reciprocal_condition_estimate() const { return rcond_; }
  [[nodiscard]] bool supernodal() const;
  /// True when H = Hs ⊗ I2 and the half-size system is factorised (see the top of this file).
  [[nodiscard]] bool split_components() const { return split_components_; }
  /// True when H is solved through the inner system K (Woodbury), false for the direct factorisation of H.
  [[nodiscard]] bool woodbury() const { return woodbury_; }
  /// Threads the products with B and Bᵀ run on (1 on the direct path).
  [[nodiscard]] int solve_threads() const;
  /// Woodbury path: whether each solve takes a step of iterative refinement (false on the direct path). Chosen
  /// at set-up: true when the unrefined solve of a probe leaves a relative residual above kRefinementThreshold.
  [[nodiscard]] bool refines() const;
  /// The relative residual of the unrefined Woodbury solve of the set-up probe (0 on the direct path).
  [[nodiscard]] double probe_residual() const;
  /// ‖H x − b‖∞ / ‖b‖∞ with H applied from its parts (allocates; for checks, not for every step).
  [[nodiscard]] double relative_residual(const double* rhs, const double* solution) const;
  /// One line for the log: which path, sizes, non-zeros, condition estimate.
  [[nodiscard]] std::string describe() const;

 private:
  struct Impl;
  template <int Columns>
  static void solve_woodbury(Impl& impl, const double* s, double* lambda);
  std::unique_ptr<Impl> impl_;
  std::int64_t n_rows_ = 0;
  std::int64_t n_nonzeros_ = 0;
  double rcond_ = 0.0;
  bool split_components_ = false;
  bool woodbury_ = false;
};

}  // namespace cosim::coupler
