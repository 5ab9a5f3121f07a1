#pragma once
// A sparse matrix as (row, col, value) triplets, duplicates summed: the form in which participants hand
// their interface operators H_i = C_i M_i⁻¹ C_iᵀ to the coupler (both triangles stored), explicitly or factored.

#include <cstdint>
#include <vector>

namespace cosim {

struct SparseTriplets {
  std::int64_t n_rows = 0;  ///< square matrix size
  std::vector<std::int64_t> rows;
  std::vector<std::int64_t> cols;
  std::vector<double> values;

  void add(std::int64_t row, std::int64_t col, double value) {
    rows.push_back(row);
    cols.push_back(col);
    values.push_back(value);
  }
  [[nodiscard]] std::size_t size() const { return values.size(); }
};

}  // namespace cosim

namespace cosim {

/// A participant's interface operator in the form it hands over: H_i = matrix + B · diag(inner) · Bᵀ, with
/// `matrix` n_rows × n_rows (both triangles; it may hold no entry) and B = `factor` n_rows × n_inner (its
/// entries in factor_rows / factor_cols / factor_values, duplicates summed), `inner` n_inner values > 0.
/// A model whose H_i = C_i M_i⁻¹ C_iᵀ has many more rows than it has degrees of freedom under the interface (the
/// SEM interpolating at every particle of a band: ~25 GLL points per point, shared by all the points of an
/// element) sends C_i and the diagonal M_i⁻¹ instead of their product, which is dense over each element: the
/// coupler then factorises the small inner system (coupler/condensed_system.hpp, Woodbury's identity).
struct InterfaceOperatorParts {
  SparseTriplets matrix;
  std::int64_t n_inner = 0;
  std::vector<std::int64_t> factor_rows;
  std::vector<std::int64_t> factor_cols;
  std::vector<double> factor_values;
  std::vector<double> inner;

  [[nodiscard]] std::int64_t n_rows() const { return matrix.n_rows; }
  [[nodiscard]] bool has_factor() const { return n_inner > 0; }
};

}  // namespace cosim
