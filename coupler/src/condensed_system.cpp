#include "cosim/coupler/condensed_system.hpp"

#include <cholmod.h>

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "cosim/common/error.hpp"

namespace cosim::coupler {

using SparseMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, std::int64_t>;

struct CondensedSystem::Cholmod {
  cholmod_common common{};
  cholmod_sparse* matrix = nullptr;  // lower triangle (stype = -1)
  cholmod_factor* factor = nullptr;
  cholmod_dense* rhs = nullptr;
  cholmod_dense* solution = nullptr;
  cholmod_dense* work_y = nullptr;
  cholmod_dense* work_e = nullptr;
  SparseMatrix full;  // the assembled H, both triangles, for residual checks
  std::int64_t n_factor_rows = 0;  // n_rows, or n_rows / 2 when the two components share one block (below)

  Cholmod() {
    cholmod_l_start(&common);
    common.print = 0;     // no messages on stdout: failures become cosim::Error below
    common.final_ll = 1;  // LLᵀ also in the simplicial path, so that an indefinite H fails (LDLᵀ would not)
  }
  ~Cholmod() {
    cholmod_l_free_dense(&work_e, &common);
    cholmod_l_free_dense(&work_y, &common);
    cholmod_l_free_dense(&solution, &common);
    cholmod_l_free_dense(&rhs, &common);
    cholmod_l_free_factor(&factor, &common);
    cholmod_l_free_sparse(&matrix, &common);
    cholmod_l_finish(&common);
  }
  Cholmod(const Cholmod&) = delete;
  Cholmod& operator=(const Cholmod&) = delete;
};

namespace {

SparseMatrix assemble(std::int64_t n_rows, const std::vector<Triplet>& triplets, const std::string& participant) {
  std::vector<Eigen::Triplet<double, std::int64_t>> entries;
  entries.reserve(triplets.size());
  for (const Triplet& t : triplets) {
    if (t.row < 0 || t.row >= n_rows || t.col < 0 || t.col >= n_rows || !std::isfinite(t.value)) {
      std::ostringstream message;
      message << "interface operator of '" << participant << "': entry (" << t.row << ", " << t.col
              << ") = " << t.value << " is outside the " << n_rows << " x " << n_rows << " system or not finite";
      throw Error(message.str());
    }
    entries.emplace_back(t.row, t.col, t.value);
  }
  SparseMatrix matrix(n_rows, n_rows);
  matrix.setFromTriplets(entries.begin(), entries.end());
  matrix.makeCompressed();
  return matrix;
}

void check_symmetric(const SparseMatrix& matrix, const std::string& participant, double tolerance) {
  const SparseMatrix transpose = matrix.transpose();
  const SparseMatrix difference = matrix - transpose;
  double largest = 0.0;
  for (std::int64_t k = 0; k < matrix.nonZeros(); ++k) largest = std::max(largest, std::abs(matrix.valuePtr()[k]));
  for (std::int64_t col = 0; col < difference.outerSize(); ++col) {
    for (SparseMatrix::InnerIterator it(difference, col); it; ++it) {
      if (std::abs(it.value()) > tolerance * largest) {
        std::ostringstream message;
        message << "interface operator of '" << participant << "' is not symmetric: H(" << it.row() << ", "
                << it.col() << ") - H(" << it.col() << ", " << it.row() << ") = " << it.value()
                << " (largest entry " << largest << ", tolerance " << tolerance << " relative)";
        throw Error(message.str());
      }
    }
  }
}

// True when H couples only like components (x with x, z with z: rows 2i and 2i + 1 are a point's two
// components) and both components' blocks are the same matrix, bit for bit: H = Hs ⊗ I2. Both solvers' H_i
// have that form (lumped masses, the same interpolation weights for u_x and u_z), so H Λ = S is two solves
// with one factor of the half-size Hs: half the factorisation and one pass over the factor for both.
bool has_identical_component_blocks(const SparseMatrix& matrix) {
  if (matrix.rows() % 2 != 0) return false;
  for (std::int64_t col = 0; col < matrix.outerSize(); ++col) {
    for (SparseMatrix::InnerIterator it(matrix, col); it; ++it) {
      if ((it.row() - col) % 2 != 0) return false;
      if (col % 2 == 0 && matrix.coeff(it.row() + 1, col + 1) != it.value()) return false;
      if (col % 2 == 1 && matrix.coeff(it.row() - 1, col - 1) != it.value()) return false;
    }
  }
  return true;
}

}  // namespace

CondensedSystem::CondensedSystem(std::int64_t n_rows, const std::vector<OperatorContribution>& contributions,
                                 double symmetry_tolerance)
    : cholmod_(std::make_unique<Cholmod>()), n_rows_(n_rows) {
  require(n_rows > 0, "condensed system: no interface degrees of freedom");
  require(!contributions.empty(), "condensed system: no participant contributed an interface operator");
  SparseMatrix total(n_rows, n_rows);
  std::string names;
  for (const OperatorContribution& contribution : contributions) {
    const SparseMatrix part = assemble(n_rows, contribution.triplets, contribution.participant);
    check_symmetric(part, contribution.participant, symmetry_tolerance);
    total += part;
    names += (names.empty() ? "'" : ", '") + contribution.participant + "'";
  }
  total.makeCompressed();
  cholmod_->full = total;
  n_nonzeros_ = total.nonZeros();

  // The matrix CHOLMOD factorises: Hs (every other row and column) when H = Hs ⊗ I2, else H itself; its lower
  // triangle in CHOLMOD's own storage (stype = -1).
  split_components_ = has_identical_component_blocks(total);
  SparseMatrix factored = total;
  if (split_components_) {
    std::vector<Eigen::Triplet<double, std::int64_t>> entries;
    entries.reserve(static_cast<std::size_t>(total.nonZeros() / 2));
    for (std::int64_t col = 0; col < total.outerSize(); col += 2) {
      for (SparseMatrix::InnerIterator it(total, col); it; ++it) entries.emplace_back(it.row() / 2, col / 2, it.value());
    }
    factored = SparseMatrix(n_rows / 2, n_rows / 2);
    factored.setFromTriplets(entries.begin(), entries.end());
    factored.makeCompressed();
  }
  const std::int64_t n_factor = factored.rows();
  cholmod_->n_factor_rows = n_factor;
  const SparseMatrix lower = SparseMatrix(factored.triangularView<Eigen::Lower>());
  cholmod_common* common = &cholmod_->common;
  cholmod_->matrix = cholmod_l_allocate_sparse(static_cast<std::size_t>(n_factor), static_cast<std::size_t>(n_factor),
                                               static_cast<std::size_t>(lower.nonZeros()), 1, 1, -1, CHOLMOD_REAL,
                                               common);
  require(cholmod_->matrix != nullptr, "condensed system: CHOLMOD could not allocate H");
  auto* column_pointers = static_cast<SuiteSparse_long*>(cholmod_->matrix->p);
  auto* row_indices = static_cast<SuiteSparse_long*>(cholmod_->matrix->i);
  auto* values = static_cast<double*>(cholmod_->matrix->x);
  for (std::int64_t col = 0; col <= n_factor; ++col) column_pointers[col] = lower.outerIndexPtr()[col];
  for (std::int64_t k = 0; k < lower.nonZeros(); ++k) {
    row_indices[k] = lower.innerIndexPtr()[k];
    values[k] = lower.valuePtr()[k];
  }

  cholmod_->factor = cholmod_l_analyze(cholmod_->matrix, common);
  require(cholmod_->factor != nullptr, "condensed system: CHOLMOD analysis failed (status " +
                                           std::to_string(common->status) + ")");
  cholmod_l_factorize(cholmod_->matrix, cholmod_->factor, common);
  if (common->status == CHOLMOD_NOT_POSDEF ||
      cholmod_->factor->minor < static_cast<std::size_t>(n_factor)) {
    // In the split form, row r of Hs is rows 2r and 2r + 1 of H.
    const std::size_t row = split_components_ ? 2 * cholmod_->factor->minor : cholmod_->factor->minor;
    std::ostringstream message;
    message << "condensed system H = sum of the interface operators of " << names
            << " is not positive definite: CHOLMOD stopped at row " << row << " of " << n_rows
            << ". Is an interface point outside a participant's model, duplicated, or massless?";
    throw Error(message.str());
  }
  require(common->status >= CHOLMOD_OK, "condensed system: CHOLMOD factorisation failed (status " +
                                            std::to_string(common->status) + ")");
  rcond_ = cholmod_l_rcond(cholmod_->factor, common);
  // One column per component in the split form (x, z), so that one pass over the factor solves both.
  cholmod_->rhs = cholmod_l_zeros(static_cast<std::size_t>(n_factor), split_components_ ? 2 : 1, CHOLMOD_REAL, common);
}

CondensedSystem::~CondensedSystem() = default;

bool CondensedSystem::supernodal() const { return cholmod_->factor->is_super != 0; }

void CondensedSystem::solve(const double* rhs, double* solution) {
  cholmod_common* common = &cholmod_->common;
  auto* b = static_cast<double*>(cholmod_->rhs->x);
  const std::int64_t n = cholmod_->n_factor_rows;
  if (split_components_) {
    for (std::int64_t i = 0; i < n; ++i) {
      b[i] = rhs[2 * i];
      b[n + i] = rhs[2 * i + 1];
    }
  } else {
    std::copy(rhs, rhs + n_rows_, b);
  }
  const int ok = cholmod_l_solve2(CHOLMOD_A, cholmod_->factor, cholmod_->rhs, nullptr, &cholmod_->solution, nullptr,
                                  &cholmod_->work_y, &cholmod_->work_e, common);
  require(ok != 0 && cholmod_->solution != nullptr, "condensed system: CHOLMOD solve failed (status " +
                                                        std::to_string(common->status) + ")");
  const auto* x = static_cast<const double*>(cholmod_->solution->x);
  if (split_components_) {
    for (std::int64_t i = 0; i < n; ++i) {
      solution[2 * i] = x[i];
      solution[2 * i + 1] = x[n + i];
    }
  } else {
    std::copy(x, x + n_rows_, solution);
  }

}

double CondensedSystem::relative_residual(const double* rhs, const double* solution) const {
  const Eigen::Map<const Eigen::VectorXd> x(solution, n_rows_);
  const Eigen::Map<const Eigen::VectorXd> b(rhs, n_rows_);
  const double b_norm = b.lpNorm<Eigen::Infinity>();
  const Eigen::VectorXd residual = cholmod_->full * x - b;
  return b_norm > 0.0 ? residual.lpNorm<Eigen::Infinity>() / b_norm : residual.lpNorm<Eigen::Infinity>();
}

}  // namespace cosim::coupler
