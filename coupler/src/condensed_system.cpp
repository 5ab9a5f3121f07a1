#include "cosim/coupler/condensed_system.hpp"

#include <cholmod.h>

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>
#include <thread>

#include "cosim/common/error.hpp"
#include "cosim/coupler/range_team.hpp"

namespace cosim::coupler {

using SparseMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, std::int64_t>;

namespace {

// A CHOLMOD LLᵀ factorisation of one symmetric positive definite matrix, solved for `n_columns` right-hand sides
// at once with reused workspaces (no allocation after the first solve).
class CholmodFactor {
 public:
  // `not_positive_definite(row)` gives the error text when the factorisation stops at `row`.
  CholmodFactor(const SparseMatrix& matrix, int n_columns,
                const std::function<std::string(std::size_t)>& not_positive_definite)
      : n_(matrix.rows()) {
    cholmod_l_start(&common_);
    try {
      build(matrix, n_columns, not_positive_definite);
    } catch (...) {
      release();  // the destructor does not run for a constructor that throws
      throw;
    }
  }
  ~CholmodFactor() { release(); }
  CholmodFactor(const CholmodFactor&) = delete;
  CholmodFactor& operator=(const CholmodFactor&) = delete;

  // The right-hand sides, column-major n × n_columns: fill, then solve().
  double* rhs() { return static_cast<double*>(rhs_->x); }
  const double* solve() {
    const int ok = cholmod_l_solve2(CHOLMOD_A, factor_, rhs_, nullptr, &solution_, nullptr, &work_y_, &work_e_, &common_);
    require(ok != 0 && solution_ != nullptr,
            "condensed system: CHOLMOD solve failed (status " + std::to_string(common_.status) + ")");
    return static_cast<const double*>(solution_->x);
  }
  [[nodiscard]] std::int64_t n_rows() const { return n_; }
  [[nodiscard]] double rcond() const { return rcond_; }
  [[nodiscard]] bool supernodal() const { return factor_->is_super != 0; }

 private:
  void build(const SparseMatrix& matrix, int n_columns,
             const std::function<std::string(std::size_t)>& not_positive_definite) {
    common_.print = 0;     // no messages on stdout: failures become cosim::Error below
    common_.final_ll = 1;  // LLᵀ also in the simplicial path, so that an indefinite matrix fails (LDLᵀ would not)
    const SparseMatrix lower = SparseMatrix(matrix.triangularView<Eigen::Lower>());
    matrix_ = cholmod_l_allocate_sparse(static_cast<std::size_t>(n_), static_cast<std::size_t>(n_),
                                        static_cast<std::size_t>(lower.nonZeros()), 1, 1, -1, CHOLMOD_REAL, &common_);
    require(matrix_ != nullptr, "condensed system: CHOLMOD could not allocate the matrix");
    auto* column_pointers = static_cast<SuiteSparse_long*>(matrix_->p);
    auto* row_indices = static_cast<SuiteSparse_long*>(matrix_->i);
    auto* values = static_cast<double*>(matrix_->x);
    for (std::int64_t col = 0; col <= n_; ++col) column_pointers[col] = lower.outerIndexPtr()[col];
    for (std::int64_t k = 0; k < lower.nonZeros(); ++k) {
      row_indices[k] = lower.innerIndexPtr()[k];
      values[k] = lower.valuePtr()[k];
    }
    factor_ = cholmod_l_analyze(matrix_, &common_);
    require(factor_ != nullptr, "condensed system: CHOLMOD analysis failed (status " + std::to_string(common_.status) + ")");
    cholmod_l_factorize(matrix_, factor_, &common_);
    if (common_.status == CHOLMOD_NOT_POSDEF || factor_->minor < static_cast<std::size_t>(n_)) {
      throw Error(not_positive_definite(factor_->minor));
    }
    require(common_.status >= CHOLMOD_OK,
            "condensed system: CHOLMOD factorisation failed (status " + std::to_string(common_.status) + ")");
    rcond_ = cholmod_l_rcond(factor_, &common_);
    rhs_ = cholmod_l_zeros(static_cast<std::size_t>(n_), static_cast<std::size_t>(n_columns), CHOLMOD_REAL, &common_);
    require(rhs_ != nullptr, "condensed system: CHOLMOD could not allocate the right-hand sides");
  }
  void release() {
    cholmod_l_free_dense(&work_e_, &common_);
    cholmod_l_free_dense(&work_y_, &common_);
    cholmod_l_free_dense(&solution_, &common_);
    cholmod_l_free_dense(&rhs_, &common_);
    cholmod_l_free_factor(&factor_, &common_);
    cholmod_l_free_sparse(&matrix_, &common_);
    cholmod_l_finish(&common_);
  }

  cholmod_common common_{};
  std::int64_t n_ = 0;
  cholmod_sparse* matrix_ = nullptr;  // lower triangle (stype = -1)
  cholmod_factor* factor_ = nullptr;
  cholmod_dense* rhs_ = nullptr;
  cholmod_dense* solution_ = nullptr;
  cholmod_dense* work_y_ = nullptr;
  cholmod_dense* work_e_ = nullptr;
  double rcond_ = 0.0;
};

// A sparse matrix stored by rows (compressed sparse rows, 32-bit column indices) for the products of every time
// level: each row's dot products are a gather in ascending column order (the order of Eigen's column-wise scatter
// of the same matrix, so that the sums are the same), with all right-hand-side columns done in one pass over
// the matrix.
// The products with B and Bᵀ run on a team of threads when B has this many entries or more (the reference
// band's 612 000 at 1.25 m: 0.6 ms a product on one thread); below it a futex wake per product would cost more
// than it saves.
constexpr std::int64_t kParallelEntries = 100000;

int default_solve_threads(std::int64_t entries) {
  if (entries < kParallelEntries) return 1;
  return static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1U, 4U));
}

struct RowCompressed {
  std::vector<std::int64_t> row_start;  // n_rows + 1
  std::vector<std::int32_t> column;
  std::vector<double> value;

  static RowCompressed from(const SparseMatrix& matrix) {
    require(matrix.cols() <= std::numeric_limits<std::int32_t>::max(),
            "condensed system: more than 2^31 columns in an interface operator factor");
    const Eigen::SparseMatrix<double, Eigen::RowMajor, std::int64_t> by_rows = matrix;
    RowCompressed out;
    out.row_start.assign(by_rows.outerIndexPtr(), by_rows.outerIndexPtr() + by_rows.rows() + 1);
    out.column.reserve(static_cast<std::size_t>(by_rows.nonZeros()));
    for (std::int64_t k = 0; k < by_rows.nonZeros(); ++k) {
      out.column.push_back(static_cast<std::int32_t>(by_rows.innerIndexPtr()[k]));
    }
    out.value.assign(by_rows.valuePtr(), by_rows.valuePtr() + by_rows.nonZeros());
    return out;
  }
  [[nodiscard]] std::int64_t n_rows() const { return static_cast<std::int64_t>(row_start.size()) - 1; }

  // For each row r: sums[c] = Σ_j M(r, j) x(j, c) for the `Columns` columns, then done(r, sums). With a team,
  // the rows are split into its ranges by their entries (each row still summed by one thread, in order: the
  // same bits on any number of threads); `done` must write row r's outputs only.
  template <int Columns, class Input, class Done>
  void multiply(const Input& x, const Done& done, RangeTeam* team) const {
    const auto rows_of = [&](std::int64_t first, std::int64_t last) {
      for (std::int64_t r = first; r < last; ++r) {
        double sums[Columns] = {};
        for (std::int64_t k = row_start[static_cast<std::size_t>(r)]; k < row_start[static_cast<std::size_t>(r) + 1]; ++k) {
          const double entry = value[static_cast<std::size_t>(k)];
          const std::int32_t j = column[static_cast<std::size_t>(k)];
          for (int c = 0; c < Columns; ++c) sums[c] += entry * x(j, c);
        }
        done(r, sums);
      }
    };
    if (team == nullptr) {
      rows_of(0, n_rows());
      return;
    }
    team->run(team->size(), [&](std::int64_t first_part, std::int64_t last_part) {
      for (std::int64_t part = first_part; part < last_part; ++part) {
        rows_of(part_start[static_cast<std::size_t>(part)], part_start[static_cast<std::size_t>(part) + 1]);
      }
    });
  }

  // part_start[k]: the first row of part k of `parts` with about equal numbers of entries (for a team).
  void split(int parts) {
    part_start.assign(static_cast<std::size_t>(parts) + 1, n_rows());
    part_start[0] = 0;
    const std::int64_t entries = row_start.back();
    std::int64_t r = 0;
    for (int k = 1; k < parts; ++k) {
      const std::int64_t target = entries * k / parts;
      while (r < n_rows() && row_start[static_cast<std::size_t>(r)] < target) ++r;
      part_start[static_cast<std::size_t>(k)] = r;
    }
  }
  std::vector<std::int64_t> part_start;
};

SparseMatrix assemble(std::int64_t n_rows, std::int64_t n_cols, const std::vector<Triplet>& triplets,
                      const std::string& participant, const char* what) {
  std::vector<Eigen::Triplet<double, std::int64_t>> entries;
  entries.reserve(triplets.size());
  for (const Triplet& t : triplets) {
    if (t.row < 0 || t.row >= n_rows || t.col < 0 || t.col >= n_cols || !std::isfinite(t.value)) {
      std::ostringstream message;
      message << what << " of '" << participant << "': entry (" << t.row << ", " << t.col << ") = " << t.value
              << " is outside the " << n_rows << " x " << n_cols << " system or not finite";
      throw Error(message.str());
    }
    entries.emplace_back(t.row, t.col, t.value);
  }
  SparseMatrix matrix(n_rows, n_cols);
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

// True when `matrix` (rows and columns interleaved by component: 2i is x, 2i + 1 is z) couples only like
// components and both components' blocks are the same matrix, bit for bit: M = Ms ⊗ I2.
bool has_identical_component_blocks(const SparseMatrix& matrix) {
  if (matrix.rows() % 2 != 0 || matrix.cols() % 2 != 0) return false;
  for (std::int64_t col = 0; col < matrix.outerSize(); ++col) {
    for (SparseMatrix::InnerIterator it(matrix, col); it; ++it) {
      if ((it.row() - col) % 2 != 0) return false;
      if (col % 2 == 0 && matrix.coeff(it.row() + 1, col + 1) != it.value()) return false;
      if (col % 2 == 1 && matrix.coeff(it.row() - 1, col - 1) != it.value()) return false;
    }
  }
  return true;
}

bool has_identical_pairs(const std::vector<double>& values) {
  if (values.size() % 2 != 0) return false;
  for (std::size_t k = 0; k < values.size(); k += 2) {
    if (values[k] != values[k + 1]) return false;
  }
  return true;
}

// Every other row and column (the x components) of a matrix with identical component blocks.
SparseMatrix half_block(const SparseMatrix& matrix) {
  std::vector<Eigen::Triplet<double, std::int64_t>> entries;
  entries.reserve(static_cast<std::size_t>(matrix.nonZeros() / 2));
  for (std::int64_t col = 0; col < matrix.outerSize(); col += 2) {
    for (SparseMatrix::InnerIterator it(matrix, col); it; ++it) entries.emplace_back(it.row() / 2, col / 2, it.value());
  }
  SparseMatrix half(matrix.rows() / 2, matrix.cols() / 2);
  half.setFromTriplets(entries.begin(), entries.end());
  half.makeCompressed();
  return half;
}

std::vector<double> every_other(const std::vector<double>& values) {
  std::vector<double> half(values.size() / 2);
  for (std::size_t k = 0; k < half.size(); ++k) half[k] = values[2 * k];
  return half;
}

}  // namespace

struct CondensedSystem::Impl {
  // Direct path: H itself (both triangles), for the residual.
  SparseMatrix full;
  // Woodbury path: H = A + B D Bᵀ with A = diag(a), kept at full size for the residual, and the (possibly
  // half-size) pieces the solve uses.
  std::vector<double> a, d;
  SparseMatrix b;
  std::vector<double> solve_inverse_a;  // 1/a, per solved row
  std::vector<double> solve_a;          // a, per solved row
  std::vector<double> solve_d;          // D at the solved size
  RowCompressed solve_b, solve_bt;      // B and Bᵀ at the solved size
  // Work arrays: solved-size vectors are row-major n × columns (the components interleaved, as S and Λ come and
  // go); inner-size vectors are column-major n_inner × columns (CHOLMOD's right-hand sides).
  std::vector<double> y, first, residual;
  std::vector<double> inner_work;
  std::unique_ptr<CholmodFactor> factor;
  // Threads for the products with B and Bᵀ (null: this thread alone; see kParallelEntries).
  std::unique_ptr<RangeTeam> team;
  std::int64_t n_solved = 0;  // rows per component block solved: n_rows, or n_rows / 2 when split
  int n_columns = 1;
  // Woodbury path: one step of iterative refinement after each solve, when the set-up probe needs it.
  bool refine = false;
  double probe_residual = 0.0;  // relative residual of the unrefined solve of the probe
};

CondensedSystem::CondensedSystem(std::int64_t n_rows, const std::vector<OperatorContribution>& contributions,
                                 double symmetry_tolerance, int threads)
    : impl_(std::make_unique<Impl>()), n_rows_(n_rows) {
  require(n_rows > 0, "condensed system: no interface degrees of freedom");
  require(!contributions.empty(), "condensed system: no participant contributed an interface operator");
  SparseMatrix explicit_sum(n_rows, n_rows);
  std::vector<Eigen::Triplet<double, std::int64_t>> factor_entries;
  std::vector<double> inner;
  std::string names;
  for (const OperatorContribution& contribution : contributions) {
    const SparseMatrix part =
        assemble(n_rows, n_rows, contribution.triplets, contribution.participant, "interface operator");
    check_symmetric(part, contribution.participant, symmetry_tolerance);
    explicit_sum += part;
    names += (names.empty() ? "'" : ", '") + contribution.participant + "'";
    require(contribution.inner.size() == static_cast<std::size_t>(contribution.n_inner),
            "interface operator of '" + contribution.participant + "': " + std::to_string(contribution.inner.size()) +
                " inner values for n_inner = " + std::to_string(contribution.n_inner));
    const SparseMatrix factor = assemble(n_rows, contribution.n_inner, contribution.factor, contribution.participant,
                                         "interface operator factor");
    const auto offset = static_cast<std::int64_t>(inner.size());
    for (std::int64_t col = 0; col < factor.outerSize(); ++col) {
      for (SparseMatrix::InnerIterator it(factor, col); it; ++it) factor_entries.emplace_back(it.row(), offset + col, it.value());
    }
    for (const double value : contribution.inner) {
      require(std::isfinite(value) && value >= 0.0, "interface operator of '" + contribution.participant +
                                                         "': an inner value is negative or not finite");
      inner.push_back(value);
    }
  }
  explicit_sum.makeCompressed();
  const auto n_inner = static_cast<std::int64_t>(inner.size());
  SparseMatrix factor(n_rows, n_inner);
  factor.setFromTriplets(factor_entries.begin(), factor_entries.end());
  factor.makeCompressed();

  // Woodbury needs A diagonal and positive, and D positive; otherwise H is formed and factorised directly.
  bool diagonal_a = n_inner > 0;
  std::vector<double> a(static_cast<std::size_t>(n_rows), 0.0);
  for (std::int64_t col = 0; col < explicit_sum.outerSize() && diagonal_a; ++col) {
    for (SparseMatrix::InnerIterator it(explicit_sum, col); it; ++it) {
      if (it.row() != col && it.value() != 0.0) diagonal_a = false;
      if (it.row() == col) a[static_cast<std::size_t>(col)] = it.value();
    }
  }
  woodbury_ = diagonal_a && std::all_of(a.begin(), a.end(), [](double v) { return v > 0.0; }) &&
              std::all_of(inner.begin(), inner.end(), [](double v) { return v > 0.0; });

  Impl& impl = *impl_;
  if (!woodbury_) {
    SparseMatrix total = explicit_sum;
    if (n_inner > 0) {
      const SparseMatrix scaled = factor * Eigen::Map<const Eigen::VectorXd>(inner.data(), n_inner).asDiagonal();
      const SparseMatrix product = SparseMatrix(scaled * factor.transpose());
      total += product;
    }
    total.makeCompressed();
    impl.full = total;
    n_nonzeros_ = total.nonZeros();
    split_components_ = has_identical_component_blocks(total);
    const SparseMatrix solved = split_components_ ? half_block(total) : total;
    impl.n_columns = split_components_ ? 2 : 1;
    impl.n_solved = solved.rows();
    impl.factor = std::make_unique<CholmodFactor>(solved, impl.n_columns, [&](std::size_t minor) {
      // In the split form, row r of Hs is rows 2r and 2r + 1 of H.
      const std::size_t row = split_components_ ? 2 * minor : minor;
      std::ostringstream message;
      message << "condensed system H = sum of the interface operators of " << names
              << " is not positive definite: CHOLMOD stopped at row " << row << " of " << n_rows
              << ". Is an interface point outside a participant's model, duplicated, or massless?";
      return message.str();
    });
    rcond_ = impl.factor->rcond();
    return;
  }

  // K = D⁻¹ + Bᵀ A⁻¹ B: symmetric positive definite (D, A > 0), the size of the inner space.
  impl.a = a;
  impl.d = inner;
  impl.b = factor;
  split_components_ = has_identical_pairs(a) && has_identical_pairs(inner) && has_identical_component_blocks(factor);
  impl.n_columns = split_components_ ? 2 : 1;
  const std::vector<double> solved_a = split_components_ ? every_other(a) : a;
  const std::vector<double> solved_d = split_components_ ? every_other(inner) : inner;
  const SparseMatrix solve_b = split_components_ ? half_block(factor) : factor;
  const SparseMatrix solve_bt = solve_b.transpose();
  impl.solve_b = RowCompressed::from(solve_b);
  impl.solve_bt = RowCompressed::from(solve_bt);
  require(threads >= 0, "condensed system: threads must be >= 0 (0: chosen), got " + std::to_string(threads));
  const int team_size = threads > 0 ? threads : default_solve_threads(solve_b.nonZeros());
  if (team_size > 1) {
    impl.team = std::make_unique<RangeTeam>(team_size);
    impl.solve_b.split(team_size);
    impl.solve_bt.split(team_size);
  }
  impl.solve_inverse_a.resize(solved_a.size());
  for (std::size_t k = 0; k < solved_a.size(); ++k) impl.solve_inverse_a[k] = 1.0 / solved_a[k];
  const Eigen::Map<const Eigen::VectorXd> inverse_a(impl.solve_inverse_a.data(), static_cast<std::int64_t>(solved_a.size()));
  SparseMatrix k_matrix = SparseMatrix(solve_bt * inverse_a.asDiagonal() * solve_b);
  SparseMatrix inverse_d(static_cast<std::int64_t>(solved_d.size()), static_cast<std::int64_t>(solved_d.size()));
  {
    std::vector<Eigen::Triplet<double, std::int64_t>> diagonal;
    for (std::size_t k = 0; k < solved_d.size(); ++k) {
      diagonal.emplace_back(static_cast<std::int64_t>(k), static_cast<std::int64_t>(k), 1.0 / solved_d[k]);
    }
    inverse_d.setFromTriplets(diagonal.begin(), diagonal.end());
  }
  k_matrix += inverse_d;
  k_matrix.makeCompressed();
  n_nonzeros_ = split_components_ ? 2 * k_matrix.nonZeros() : k_matrix.nonZeros();
  impl.n_solved = static_cast<std::int64_t>(solved_a.size());
  impl.solve_a = solved_a;
  impl.solve_d = solved_d;
  for (std::vector<double>* work : {&impl.y, &impl.first, &impl.residual}) {
    work->assign(static_cast<std::size_t>(impl.n_solved * impl.n_columns), 0.0);
  }
  impl.inner_work.assign(solved_d.size() * static_cast<std::size_t>(impl.n_columns), 0.0);
  impl.factor = std::make_unique<CholmodFactor>(k_matrix, impl.n_columns, [&](std::size_t minor) {
    std::ostringstream message;
    message << "condensed system: the inner matrix K = D^-1 + B^T A^-1 B of the interface operators of " << names
            << " is not positive definite at row " << minor << " of " << k_matrix.rows()
            << " (a factor with non-finite or huge entries?)";
    return message.str();
  });
  rcond_ = impl.factor->rcond();

  // The refinement step costs four of the solve's six products with B. It is kept only when the unrefined
  // solve of the probes leaves a relative residual above kRefinementThreshold. Two probes: a uniform S (the
  // smoothest mode, whose Λ is largest, as the smooth interface accelerations of a run are) and pseudo-random
  // entries in [−1, 1] (every mode).
  std::vector<double> probe(static_cast<std::size_t>(n_rows_), 1.0), probe_solution(probe.size());
  solve(probe.data(), probe_solution.data());
  impl.probe_residual = relative_residual(probe.data(), probe_solution.data());
  std::uint64_t state = 0x9E3779B97F4A7C15ULL;
  for (double& value : probe) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;  // Knuth's MMIX LCG: deterministic
    value = 2.0 * static_cast<double>(state >> 11) * 0x1.0p-53 - 1.0;
  }
  solve(probe.data(), probe_solution.data());
  impl.probe_residual = std::max(impl.probe_residual, relative_residual(probe.data(), probe_solution.data()));
  impl.refine = impl.probe_residual > kRefinementThreshold;
}

CondensedSystem::~CondensedSystem() = default;

bool CondensedSystem::refines() const { return woodbury_ && impl_->refine; }

double CondensedSystem::probe_residual() const { return woodbury_ ? impl_->probe_residual : 0.0; }

bool CondensedSystem::supernodal() const { return impl_->factor->supernodal(); }

int CondensedSystem::solve_threads() const { return impl_->team ? impl_->team->size() : 1; }

std::int64_t CondensedSystem::n_factor_rows() const { return impl_->factor->n_rows(); }

void CondensedSystem::solve(const double* rhs, double* solution) {
  Impl& impl = *impl_;
  const std::int64_t n = impl.n_solved;
  const int columns = impl.n_columns;
  if (!woodbury_) {
    double* b = impl.factor->rhs();
    if (split_components_) {
      for (std::int64_t i = 0; i < n; ++i) {
        b[i] = rhs[2 * i];
        b[n + i] = rhs[2 * i + 1];
      }
    } else {
      std::copy(rhs, rhs + n_rows_, b);
    }
    const double* x = impl.factor->solve();
    if (split_components_) {
      for (std::int64_t i = 0; i < n; ++i) {
        solution[2 * i] = x[i];
        solution[2 * i + 1] = x[n + i];
      }
    } else {
      std::copy(x, x + n_rows_, solution);
    }
    return;
  }
  // Λ = y − A⁻¹ B u with y = A⁻¹ S and K u = Bᵀ y (one column per component when split). The two terms nearly
  // cancel where the SEM's share of H dominates (near Γ1, where α1 is small), which costs digits (residual
  // ~6e-15 on the Lamb bands instead of the direct solve's 2e-16); when the set-up probes lose more (see
  // kRefinementThreshold), one step of iterative refinement on the residual S − H Λ = S − A Λ − B (D Bᵀ Λ)
  // restores them. S and Λ are interleaved n × columns, as they come and go.
  if (columns == 2) {
    solve_woodbury<2>(impl, rhs, solution);
  } else {
    solve_woodbury<1>(impl, rhs, solution);
  }
}

template <int Columns>
void CondensedSystem::solve_woodbury(Impl& impl, const double* s, double* lambda) {
  const std::int64_t n_inner = impl.factor->n_rows();
  const std::vector<double>& inverse_a = impl.solve_inverse_a;
  // out = A⁻¹ right − A⁻¹ B K⁻¹ Bᵀ A⁻¹ right (the Woodbury form of H⁻¹ right).
  auto apply_inverse = [&](const double* right, double* out) {
    for (std::int64_t i = 0; i < impl.n_solved; ++i) {
      for (int c = 0; c < Columns; ++c) impl.y[Columns * i + c] = inverse_a[i] * right[Columns * i + c];
    }
    double* t = impl.factor->rhs();
    impl.solve_bt.multiply<Columns>([&](std::int32_t i, int c) { return impl.y[Columns * i + c]; },
                                    [&](std::int64_t g, const double* sums) {
                                      for (int c = 0; c < Columns; ++c) t[c * n_inner + g] = sums[c];
                                    }, impl.team.get());
    const double* u = impl.factor->solve();
    impl.solve_b.multiply<Columns>([&](std::int32_t g, int c) { return u[c * n_inner + g]; },
                                   [&](std::int64_t i, const double* sums) {
                                     for (int c = 0; c < Columns; ++c) {
                                       out[Columns * i + c] = impl.y[Columns * i + c] - inverse_a[i] * sums[c];
                                     }
                                   }, impl.team.get());
  };
  apply_inverse(s, lambda);
  if (!impl.refine) return;
  // The residual of the first solution: S − A Λ − B (D Bᵀ Λ).
  impl.solve_bt.multiply<Columns>([&](std::int32_t i, int c) { return lambda[Columns * i + c]; },
                                  [&](std::int64_t g, const double* sums) {
                                    for (int c = 0; c < Columns; ++c) impl.inner_work[c * n_inner + g] = impl.solve_d[g] * sums[c];
                                  }, impl.team.get());
  impl.solve_b.multiply<Columns>([&](std::int32_t g, int c) { return impl.inner_work[c * n_inner + g]; },
                                 [&](std::int64_t i, const double* sums) {
                                   for (int c = 0; c < Columns; ++c) {
                                     const std::int64_t k = Columns * i + c;
                                     impl.residual[k] = (s[k] - impl.solve_a[i] * lambda[k]) - sums[c];
                                   }
                                 }, impl.team.get());
  apply_inverse(impl.residual.data(), impl.first.data());
  for (std::int64_t k = 0; k < Columns * impl.n_solved; ++k) lambda[k] += impl.first[k];
}

double CondensedSystem::relative_residual(const double* rhs, const double* solution) const {
  const Eigen::Map<const Eigen::VectorXd> x(solution, n_rows_);
  const Eigen::Map<const Eigen::VectorXd> b(rhs, n_rows_);
  const double b_norm = b.lpNorm<Eigen::Infinity>();
  Eigen::VectorXd hx;
  if (woodbury_) {
    const Impl& impl = *impl_;
    const Eigen::VectorXd bt_x = impl.b.transpose() * x;
    const Eigen::VectorXd d_bt_x =
        Eigen::Map<const Eigen::VectorXd>(impl.d.data(), static_cast<std::int64_t>(impl.d.size())).cwiseProduct(bt_x);
    hx = Eigen::Map<const Eigen::VectorXd>(impl.a.data(), n_rows_).cwiseProduct(x) + impl.b * d_bt_x;
  } else {
    hx = impl_->full * x;
  }
  const Eigen::VectorXd residual = hx - b;
  return b_norm > 0.0 ? residual.lpNorm<Eigen::Infinity>() / b_norm : residual.lpNorm<Eigen::Infinity>();
}

std::string CondensedSystem::describe() const {
  std::ostringstream out;
  if (woodbury_) {
    out << "H = A + B D B^T (A diagonal: " << n_rows_ << " rows; B " << n_rows_ << " x " << impl_->b.cols()
        << " with " << impl_->b.nonZeros() << " entries): solved through the inner system K = D^-1 + B^T A^-1 B, "
        << impl_->b.cols() << " rows, " << n_nonzeros_ << " non-zeros, factorised by CHOLMOD";
  } else {
    out << "H factorised by CHOLMOD: " << n_rows_ << " rows, " << n_nonzeros_ << " non-zeros";
  }
  out << ", reciprocal condition estimate " << rcond_;
  if (split_components_) out << "; the two components share one half-size block, solved at once";
  if (woodbury_) {
    out << "; unrefined residual of the probes " << impl_->probe_residual
        << (impl_->refine ? ": one step of iterative refinement a solve" : ": no refinement step");
  }
  if (solve_threads() > 1) out << "; the products with B on " << solve_threads() << " threads";
  return out.str();
}

}  // namespace cosim::coupler
