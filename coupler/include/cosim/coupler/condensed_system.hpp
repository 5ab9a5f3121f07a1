#pragma once
// The condensed interface system of the coupling (seed eq. 15, DESIGN §2):
//   H Λ = S,   H = Σ_i C_i M_i⁻¹ C_iᵀ,   S = Σ_i C_i ã_i,
// assembled from the participants' sparse triplets, checked symmetric positive definite, factorised once with
// CHOLMOD (H is constant while the masses and the interface points are), then solved every time step.
//
// Units: H maps interface forces per unit thickness (N/m) to accelerations (m/s²), i.e. m²/(kg) per metre of
// thickness: [H] = m/(N·s²)·m = 1/(kg/m); S is in m/s² and Λ in N/m.
// This class sees no mesh and no particle: only interface-sized numbers.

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

/// One participant's contribution H_i (both triangles given; duplicates are summed).
struct OperatorContribution {
  std::string participant;
  std::vector<Triplet> triplets;
};

class CondensedSystem {
 public:
  /// Sums the contributions into H (n_rows × n_rows), checks that each is symmetric to
  /// `symmetry_tolerance` relative to its largest entry, and that H is positive definite (CHOLMOD's
  /// factorisation succeeds); throws cosim::Error naming the participant, the entry or the row otherwise.
  CondensedSystem(std::int64_t n_rows, const std::vector<OperatorContribution>& contributions,
                  double symmetry_tolerance = 1e-12);
  ~CondensedSystem();
  CondensedSystem(const CondensedSystem&) = delete;
  CondensedSystem& operator=(const CondensedSystem&) = delete;

  /// Λ = H⁻¹ S. `rhs` and `solution` have n_rows() entries. Reuses CHOLMOD workspaces: no allocation after
  /// the first call.
  void solve(const double* rhs, double* solution);

  [[nodiscard]] std::int64_t n_rows() const { return n_rows_; }
  [[nodiscard]] std::int64_t n_nonzeros() const { return n_nonzeros_; }
  /// CHOLMOD's cheap reciprocal condition estimate of the factor (diagonal-based).
  [[nodiscard]] double reciprocal_condition_estimate() const { return rcond_; }
  [[nodiscard]] bool supernodal() const;
  /// True when H = Hs ⊗ I2 (only like components coupled, both blocks equal bit for bit: both solvers' operators)
  /// and CHOLMOD factorises the half-size Hs, solving both components with one pass; else H itself.
  [[nodiscard]] bool split_components() const { return split_components_; }
  /// ‖H x − b‖∞ / ‖b‖∞ with the assembled H (allocates; for checks, not for every step).
  [[nodiscard]] double relative_residual(const double* rhs, const double* solution) const;

 private:
  struct Cholmod;
  std::unique_ptr<Cholmod> cholmod_;
  std::int64_t n_rows_ = 0;
  std::int64_t n_nonzeros_ = 0;
  double rcond_ = 0.0;
  bool split_components_ = false;
};

}  // namespace cosim::coupler
