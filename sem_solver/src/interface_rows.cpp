#include "cosim/sem/interface_rows.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <string>
#include <type_traits>
#include <utility>

#include "cosim/common/error.hpp"
#include "cosim/sem/gll.hpp"

namespace cosim::sem {

namespace {

// Loops over this many rows and more run on the OpenMP threads (each row's and each point's arithmetic is the
// same on any number of threads).
constexpr std::ptrdiff_t kParallelRows = 8192;

}  // namespace

InterfaceRows::InterfaceRows(const SpectralMesh& mesh, const std::vector<SpectralMesh::Location>& locations,
                             const std::vector<std::int64_t>& order_keys)
    : np_(mesh.basis().degree + 1) {
  const auto np = static_cast<std::size_t>(np_);
  require(np >= 2 && np <= 11, "InterfaceRows: degree " + std::to_string(np_ - 1) + " (1 to 10 supported)");
  const auto key = [&](int e) { return order_keys.empty() ? static_cast<std::int64_t>(e) : order_keys.at(static_cast<std::size_t>(e)); };
  // The rows' elements, ordered by key.
  std::vector<int> elements;
  for (const SpectralMesh::Location& location : locations) {
    if (location.element >= 0) elements.push_back(location.element);
  }
  std::sort(elements.begin(), elements.end(), [&](int a, int b) { return key(a) < key(b) || (key(a) == key(b) && a < b); });
  elements.erase(std::unique(elements.begin(), elements.end()), elements.end());
  std::vector<std::int32_t> index_of(static_cast<std::size_t>(mesh.n_elements()), -1);
  for (std::size_t b = 0; b < elements.size(); ++b) index_of[static_cast<std::size_t>(elements[b])] = static_cast<std::int32_t>(b);

  row_element_.resize(locations.size(), -1);
  std::vector<double> row_basis(2 * np * locations.size(), 0.0);  // per row: l(ξ), then l(η)
  std::vector<std::size_t> count(elements.size() + 1, 0);
  for (std::size_t i = 0; i < locations.size(); ++i) {
    const SpectralMesh::Location& location = locations[i];
    if (location.element < 0) {
      rows_elsewhere_.push_back(i);
      continue;
    }
    require(location.element < mesh.n_elements(), "InterfaceRows: row " + std::to_string(i) + " names element " +
                                                      std::to_string(location.element) + " of a mesh of " +
                                                      std::to_string(mesh.n_elements()));
    const std::int32_t b = index_of[static_cast<std::size_t>(location.element)];
    row_element_[i] = b;
    ++count[static_cast<std::size_t>(b) + 1];
    lagrange_values(mesh.basis().nodes, location.xi, row_basis.data() + 2 * np * i);
    lagrange_values(mesh.basis().nodes, location.eta, row_basis.data() + 2 * np * i + np);
  }
  // Each element's rows, in row order.
  std::partial_sum(count.begin(), count.end(), count.begin());
  element_start_ = count;
  element_rows_.resize(element_start_.back());
  std::vector<std::size_t> next(element_start_.begin(), element_start_.end() - 1);
  for (std::size_t i = 0; i < locations.size(); ++i) {
    if (row_element_[i] >= 0) element_rows_[next[static_cast<std::size_t>(row_element_[i])]++] = static_cast<std::int32_t>(i);
  }
  // Each element's rows' basis values by function, over its rows (padded with zeros to kLanes rows):
  // l_k(ξ_r) for k < np, then l_j(η_r) for j < np, each a run of padded_rows(b) values.
  basis_start_.assign(elements.size() + 1, 0);
  row_local_.assign(locations.size(), 0);
  std::size_t largest = 0;
  for (std::size_t b = 0; b < elements.size(); ++b) {
    const std::size_t padded = padded_rows(b);
    basis_start_[b + 1] = basis_start_[b] + 2 * np * padded;
    largest = std::max(largest, padded);
  }
  max_padded_rows_ = largest;
  element_basis_.assign(basis_start_.back(), 0.0);
  for (std::size_t b = 0; b < elements.size(); ++b) {
    const std::size_t padded = padded_rows(b);
    for (std::size_t r = element_start_[b]; r < element_start_[b + 1]; ++r) {
      const auto i = static_cast<std::size_t>(element_rows_[r]);
      const std::size_t local = r - element_start_[b];
      row_local_[i] = static_cast<std::int32_t>(local);
      for (std::size_t q = 0; q < 2 * np; ++q) element_basis_[basis_start_[b] + q * padded + local] = row_basis[2 * np * i + q];
    }
  }
  // The elements' points, and for each point its elements' local sums in element order.
  require(2 * elements.size() * np * np < static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()),
          "InterfaceRows: " + std::to_string(elements.size()) + " elements hold interface rows: too many for 32-bit "
          "offsets");
  element_points_.resize(elements.size() * np * np);
  std::vector<std::pair<int, std::int32_t>> entries;  // (point, index of the local sum)
  entries.reserve(element_points_.size());
  for (std::size_t b = 0; b < elements.size(); ++b) {
    for (std::size_t j = 0; j < np; ++j) {
      for (std::size_t k = 0; k < np; ++k) {
        const std::size_t local = b * np * np + j * np + k;
        element_points_[local] = mesh.global_index(elements[b], static_cast<int>(k), static_cast<int>(j));
        // The local sum's place in partial_ (its x; its z is np² further).
        entries.emplace_back(element_points_[local], static_cast<std::int32_t>(2 * b * np * np + j * np + k));
      }
    }
  }
  std::stable_sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  point_start_.assign(1, 0);
  for (std::size_t n = 0; n < entries.size(); ++n) {
    if (n == 0 || entries[n].first != entries[n - 1].first) {
      if (n > 0) point_start_.push_back(n);
      points_.push_back(entries[n].first);
    }
    point_entries_.push_back(entries[n].second);
  }
  point_start_.push_back(entries.size());
  if (points_.empty()) point_start_.assign(1, 0);
  partial_.assign(2 * elements.size() * np * np, 0.0);
}

namespace {

// The kernels below take the number of points per direction NP as a compile-time constant, so that their loops
// are fixed-length (unrolled and vectorised); `with_np` dispatches a runtime np to them (degrees 1 to 10).
template <class Function>
void with_np(std::size_t np, Function&& function) {
  switch (np) {
    case 2: function(std::integral_constant<std::size_t, 2>{}); break;
    case 3: function(std::integral_constant<std::size_t, 3>{}); break;
    case 4: function(std::integral_constant<std::size_t, 4>{}); break;
    case 5: function(std::integral_constant<std::size_t, 5>{}); break;
    case 6: function(std::integral_constant<std::size_t, 6>{}); break;
    case 7: function(std::integral_constant<std::size_t, 7>{}); break;
    case 8: function(std::integral_constant<std::size_t, 8>{}); break;
    case 9: function(std::integral_constant<std::size_t, 9>{}); break;
    case 10: function(std::integral_constant<std::size_t, 10>{}); break;
    case 11: function(std::integral_constant<std::size_t, 11>{}); break;
    default: throw Error("InterfaceRows: " + std::to_string(np) + " points per direction (degree 1 to 10 supported)");
  }
}

// An element's rows at once, over its padded rows (vector loops over the rows; each row's arithmetic is a fixed
// sequence of multiply-adds whatever its place, the same as row_value()'s):
//   g_j = Σ_k f(j, k) l_k(ξ),   value = Σ_j l_j(η) g_j.
// `basis`: the element's runs of l_k(ξ) then l_j(η) (kPad rows each); `g`, `value`: work of NP kPad and kPad.
template <std::size_t NP>
void element_values(std::size_t padded, const double* basis, const double* field, double* g, double* value) {
  for (std::size_t j = 0; j < NP; ++j) {
    double* gj = g + j * padded;
    std::fill(gj, gj + padded, 0.0);
    for (std::size_t k = 0; k < NP; ++k) {
      const double f = field[j * NP + k];
      const double* lk = basis + k * padded;
      for (std::size_t r = 0; r < padded; ++r) gj[r] += f * lk[r];
    }
  }
  std::fill(value, value + padded, 0.0);
  for (std::size_t j = 0; j < NP; ++j) {
    const double* lj = basis + (NP + j) * padded;
    const double* gj = g + j * padded;
    for (std::size_t r = 0; r < padded; ++r) value[r] += lj[r] * gj[r];
  }
}

// The same for the one row `r` of the element (an MPI rank's row): the same multiply-adds in the same order.
template <std::size_t NP>
[[gnu::noinline]] double row_value(std::size_t padded, std::size_t r, const double* basis, const double* field) {
  double value = 0.0;
  for (std::size_t j = 0; j < NP; ++j) {
    double g = 0.0;
    for (std::size_t k = 0; k < NP; ++k) g += field[j * NP + k] * basis[k * padded + r];
    value += basis[(NP + j) * padded + r] * g;
  }
  return value;
}

// The element's field, NP × NP per component.
template <std::size_t NP>
inline void gather_element(const int* points, const double* f, double* fx, double* fz) {
  for (std::size_t q = 0; q < NP * NP; ++q) {
    const std::size_t dof = 2 * static_cast<std::size_t>(points[q]);
    fx[q] = f[dof];
    fz[q] = f[dof + 1];
  }
}

// Σ_r a_r b_r over `padded` (a multiple of kLanes) values: kLanes partial sums, added in lane order (vectorised,
// and the same on any machine that runs this binary).
inline double lane_dot(std::size_t padded, const double* a, const double* b) {
  double lanes[InterfaceRows::kLanes] = {};
  for (std::size_t r = 0; r < padded; r += InterfaceRows::kLanes) {
    for (std::size_t l = 0; l < InterfaceRows::kLanes; ++l) lanes[l] += a[r + l] * b[r + l];
  }
  double sum = 0.0;
  for (const double lane : lanes) sum += lane;
  return sum;
}

// One element's local sums of C1ᵀ Λ: s(j, k) = Σ_r l_k(ξ_r) (l_j(η_r) Λ_r), from its rows' multipliers `mx`, `mz`
// (padded with zeros); `wx`, `wz`: work of kPad.
template <std::size_t NP>
void element_sums(std::size_t padded, const double* basis, const double* mx, const double* mz, double* wx, double* wz,
                  double* sx, double* sz) {
  for (std::size_t j = 0; j < NP; ++j) {
    const double* lj = basis + (NP + j) * padded;
    for (std::size_t r = 0; r < padded; ++r) {
      wx[r] = lj[r] * mx[r];
      wz[r] = lj[r] * mz[r];
    }
    for (std::size_t k = 0; k < NP; ++k) {
      const double* lk = basis + k * padded;
      sx[j * NP + k] = lane_dot(padded, wx, lk);
      sz[j * NP + k] = lane_dot(padded, wz, lk);
    }
  }
}

}  // namespace

void InterfaceRows::interpolate_row(std::size_t i, const double* f, double* out) const {
  const std::int32_t b = row_element_[i];
  if (b < 0) {
    out[0] = out[1] = 0.0;
    return;
  }
  const auto np = static_cast<std::size_t>(np_);
  const auto element = static_cast<std::size_t>(b);
  const int* points = element_points_.data() + element * np * np;
  double field[2 * 11 * 11];
  with_np(np, [&](auto n) {
    constexpr std::size_t NP = decltype(n)::value;
    gather_element<NP>(points, f, field, field + NP * NP);
    const double* basis = element_basis_.data() + basis_start_[element];
    const auto r = static_cast<std::size_t>(row_local_[i]);
    out[0] = row_value<NP>(padded_rows(element), r, basis, field);
    out[1] = row_value<NP>(padded_rows(element), r, basis, field + NP * NP);
  });
}

void InterfaceRows::interpolate(const double* f, double* out) const {
  const auto n_elements = static_cast<std::ptrdiff_t>(element_start_.size()) - 1;
  const bool parallel = static_cast<std::ptrdiff_t>(n_rows()) >= kParallelRows;
  // Each element's field gathered once, then its rows together.
  with_np(static_cast<std::size_t>(np_), [&](auto n) {
    constexpr std::size_t NP = decltype(n)::value;
#pragma omp parallel if (parallel)
    {
      std::vector<double> work((NP + 1) * max_padded_rows_);
      double* g = work.data();
      double* value = work.data() + NP * max_padded_rows_;
#pragma omp for schedule(static)
      for (std::ptrdiff_t b = 0; b < n_elements; ++b) {
        const auto element = static_cast<std::size_t>(b);
        const std::size_t padded = padded_rows(element);
        const double* basis = element_basis_.data() + basis_start_[element];
        double fx[NP * NP], fz[NP * NP];
        gather_element<NP>(element_points_.data() + element * NP * NP, f, fx, fz);
        const std::size_t first = element_start_[element], count = element_start_[element + 1] - first;
        element_values<NP>(padded, basis, fx, g, value);
        for (std::size_t r = 0; r < count; ++r) out[2 * static_cast<std::size_t>(element_rows_[first + r])] = value[r];
        element_values<NP>(padded, basis, fz, g, value);
        for (std::size_t r = 0; r < count; ++r) out[2 * static_cast<std::size_t>(element_rows_[first + r]) + 1] = value[r];
      }
    }
  });
  // Rows held by no element here (another MPI rank's) are 0.
  for (const std::size_t i : rows_elsewhere_) out[2 * i] = out[2 * i + 1] = 0.0;
}

void InterfaceRows::transpose(const double* multipliers, double* force) const {
  const auto n_elements = static_cast<std::ptrdiff_t>(element_start_.size()) - 1;
  const auto n_points = static_cast<std::ptrdiff_t>(points_.size());
  const bool parallel = static_cast<std::ptrdiff_t>(n_rows()) >= kParallelRows;
  // Each element's local sums over its rows, then each point's over its elements (in order).
  with_np(static_cast<std::size_t>(np_), [&](auto n) {
    constexpr std::size_t NP = decltype(n)::value;
#pragma omp parallel if (parallel)
    {
      std::vector<double> work(4 * max_padded_rows_, 0.0);
      double* mx = work.data();
      double* mz = mx + max_padded_rows_;
      double* wx = mz + max_padded_rows_;
      double* wz = wx + max_padded_rows_;
#pragma omp for schedule(static)
      for (std::ptrdiff_t b = 0; b < n_elements; ++b) {
        const auto element = static_cast<std::size_t>(b);
        const std::size_t padded = padded_rows(element);
        const std::size_t first = element_start_[element], count = element_start_[element + 1] - first;
        for (std::size_t r = 0; r < padded; ++r) {
          const bool row = r < count;
          const std::size_t i = row ? static_cast<std::size_t>(element_rows_[first + r]) : 0;
          mx[r] = row ? multipliers[2 * i] : 0.0;
          mz[r] = row ? multipliers[2 * i + 1] : 0.0;
        }
        double* sx = partial_.data() + 2 * element * NP * NP;
        element_sums<NP>(padded, element_basis_.data() + basis_start_[element], mx, mz, wx, wz, sx, sx + NP * NP);
      }
#pragma omp for schedule(static)
      for (std::ptrdiff_t p = 0; p < n_points; ++p) {
        double x = 0.0, z = 0.0;
        for (std::size_t e = point_start_[static_cast<std::size_t>(p)]; e < point_start_[static_cast<std::size_t>(p) + 1]; ++e) {
          const double* sum = partial_.data() + point_entries_[e];
          x += sum[0];
          z += sum[NP * NP];
        }
        force[2 * p] = x;
        force[2 * p + 1] = z;
      }
    }
  });
}

std::size_t InterfaceRows::memory_bytes() const {
  return row_element_.capacity() * sizeof(std::int32_t) + element_basis_.capacity() * sizeof(double) +
         basis_start_.capacity() * sizeof(std::size_t) + row_local_.capacity() * sizeof(std::int32_t) +
         element_points_.capacity() * sizeof(int) + element_start_.capacity() * sizeof(std::size_t) +
         element_rows_.capacity() * sizeof(std::int32_t) + points_.capacity() * sizeof(int) +
         point_start_.capacity() * sizeof(std::size_t) + point_entries_.capacity() * sizeof(std::int32_t) +
         partial_.capacity() * sizeof(double) + rows_elsewhere_.capacity() * sizeof(std::size_t);
}

}  // namespace cosim::sem
