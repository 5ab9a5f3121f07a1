#pragma once
// A sparse matrix as (row, col, value) triplets, duplicates summed: the form in which participants hand
// their interface operators H_i = C_i M_i⁻¹ C_iᵀ to the coupler (both triangles stored).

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
