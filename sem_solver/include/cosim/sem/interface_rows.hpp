#pragma once
// C1, the SEM's side of the ties, in tensor-product form: row i is the interpolation at an interface point x_i
// inside element e_i, u(x_i) = Σ_j l_j(η_i) Σ_k l_k(ξ_i) u_e(k, j), with l the degree-N Lagrange polynomials of
// the GLL nodes and (ξ_i, η_i) the point's reference coordinates. A row is stored as its element and its 2 (N + 1)
// basis values (84 bytes at degree 4) instead of its (N + 1)² (point, weight) pairs (400 bytes), held by element
// and by function (l_k(ξ) of all the element's rows, then the next k; each element's rows padded with zeros to a
// multiple of kLanes), so that a product gathers each element's field once and runs vector loops over its rows:
// the rows of a band tied at every particle are applied several times a level (docs/SEM.md, local time stepping).
//
//   interpolate(f)            out_i = (C1 f)_i, both components, every row
//   transpose(Λ)              F_g = (C1ᵀ Λ)_g at every point the rows' elements hold
//
// Both are the same bit for bit on any number of OpenMP threads, and interpolate_row() gives interpolate()'s
// bits: each row's value is a fixed sequence of multiply-adds; each element's local sums of C1ᵀ Λ are dot products
// over its rows with kLanes partial sums added in lane order; each point's F_g sums its elements' local sums in
// the order of the elements' `order_keys` (an MPI rank's global element numbers, so that every rank holding the
// point gets the same value). This class holds geometry and numbers only: no field, no I/O.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

class InterfaceRows {
 public:
  /// The width of the partial sums of C1ᵀ Λ's dot products over an element's rows.
  static constexpr std::size_t kLanes = 8;
  InterfaceRows() = default;
  /// Row i at `locations[i]` (element −1: not held here, an MPI rank's row of another part: its values are 0 and
  /// it adds nothing to C1ᵀ Λ). `order_keys[e]`: the key that orders element e among the elements of a point
  /// (empty: e itself).
  InterfaceRows(const SpectralMesh& mesh, const std::vector<SpectralMesh::Location>& locations,
                const std::vector<std::int64_t>& order_keys = {});

  [[nodiscard]] std::size_t n_rows() const { return row_element_.size(); }
  [[nodiscard]] bool empty() const { return row_element_.empty(); }
  /// The points of the rows' elements (sorted): where C1ᵀ Λ may be non-zero and what C1 reads.
  [[nodiscard]] const std::vector<int>& points() const { return points_; }

  /// out[0], out[1] = row i of C1 applied to f (two components per point, interleaved as u is).
  void interpolate_row(std::size_t i, const double* f, double* out) const;
  /// out[2i], out[2i + 1] for every row.
  void interpolate(const double* f, double* out) const;
  /// force[2p], force[2p + 1] = (C1ᵀ Λ) at points()[p], for Λ with two components per row (interleaved).
  void transpose(const double* multipliers, double* force) const;

  /// Bytes held (the rows, the elements' points, the transpose's maps and work array).
  [[nodiscard]] std::size_t memory_bytes() const;

 private:
  int np_ = 0;                              ///< N + 1
  std::vector<std::int32_t> row_element_;   ///< per row: its element's index in elements_ (−1: none)
  std::vector<std::size_t> rows_elsewhere_; ///< the rows with no element here
  /// Element b's rows padded to a multiple of kLanes (the vector loops' partial sums).
  [[nodiscard]] std::size_t padded_rows(std::size_t b) const {
    const std::size_t count = element_start_[b + 1] - element_start_[b];
    return (count + kLanes - 1) / kLanes * kLanes;
  }
  std::vector<double> element_basis_;       ///< per element: l_k(ξ_r) runs, then l_j(η_r) runs, padded rows
  std::vector<std::size_t> basis_start_;    ///< element b's runs start at element_basis_[basis_start_[b]]
  std::vector<std::int32_t> row_local_;     ///< per row: its place among its element's rows
  std::size_t max_padded_rows_ = 0;
  std::vector<int> element_points_;         ///< per element of elements_: its np² points, (k, j) → j np + k
  std::vector<std::size_t> element_start_;  ///< element b's rows are element_rows_[element_start_[b] ...)
  std::vector<std::int32_t> element_rows_;  ///< in row order
  std::vector<int> points_;
  std::vector<std::size_t> point_start_;    ///< point p's partial sums are point_entries_[point_start_[p] ...)
  std::vector<std::int32_t> point_entries_; ///< the point's local sums' places in partial_, in element order
  mutable std::vector<double> partial_;     ///< per element: its np² local sums of x, then of z (work)
};

}  // namespace cosim::sem
