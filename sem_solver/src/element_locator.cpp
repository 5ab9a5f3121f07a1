#include "cosim/sem/element_locator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "cosim/common/error.hpp"

namespace cosim::sem {

std::array<double, 4> element_bounding_box(const QuadMesh& mesh, int element) {
  const auto& v = mesh.elements[static_cast<std::size_t>(element)];
  std::array<double, 4> box{std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(),
                            std::numeric_limits<double>::max(), -std::numeric_limits<double>::max()};
  auto grow = [&box](double x, double z) {
    box[0] = std::min(box[0], x);
    box[1] = std::max(box[1], x);
    box[2] = std::min(box[2], z);
    box[3] = std::max(box[3], z);
  };
  for (int a = 0; a < 4; ++a) {
    const auto& p = mesh.vertices[static_cast<std::size_t>(v[a])];
    grow(p[0], p[1]);
  }
  if (!mesh.is_curved()) return box;
  // The element lies in the convex hull of its Bézier control net: per direction, the control point of the
  // middle node m between end nodes a, b is 2m − (a + b)/2. Lagrange grid L[a][b] (a along ξ, b along η) →
  // Bézier net B = T L Tᵀ with T = [[1,0,0],[-½,2,-½],[0,0,1]].
  const auto& mid = mesh.curved_nodes[static_cast<std::size_t>(element)];
  using Point = std::array<double, 2>;
  const std::array<Point, 4> corner = {mesh.vertices[v[0]], mesh.vertices[v[1]], mesh.vertices[v[2]],
                                       mesh.vertices[v[3]]};
  const std::array<std::array<Point, 3>, 3> grid = {{{corner[0], mid[3], corner[3]},
                                                     {mid[0], mid[4], mid[2]},
                                                     {corner[1], mid[1], corner[2]}}};
  const double t[3][3] = {{1, 0, 0}, {-0.5, 2, -0.5}, {0, 0, 1}};
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      double bx = 0.0, bz = 0.0;
      for (int p = 0; p < 3; ++p) {
        for (int q = 0; q < 3; ++q) {
          bx += t[a][p] * t[b][q] * grid[p][q][0];
          bz += t[a][p] * t[b][q] * grid[p][q][1];
        }
      }
      grow(bx, bz);
    }
  }
  return box;
}

bool invert_element_map(const QuadMesh& mesh, int element, double size, double x, double z, double& xi,
                        double& eta) {
  xi = 0.0;
  eta = 0.0;
  for (int it = 0; it < 50; ++it) {
    const MapPoint p = mesh.map(element, xi, eta);
    const double fx = p.x - x;
    const double fz = p.z - z;
    const double a = p.x_xi, b = p.x_eta, c = p.z_xi, d = p.z_eta;
    const double det = a * d - b * c;
    if (!(std::abs(det) > 0.0)) return false;
    const double dx = (d * fx - b * fz) / det;
    const double de = (-c * fx + a * fz) / det;
    xi -= dx;
    eta -= de;
    // Keep the iterate in a sane range (the point may be far outside this element).
    xi = std::clamp(xi, -3.0, 3.0);
    eta = std::clamp(eta, -3.0, 3.0);
    if (std::abs(fx) + std::abs(fz) <= 1e-14 * size && std::abs(dx) + std::abs(de) < 1e-14) break;
    if (std::abs(dx) + std::abs(de) < 1e-15) break;
  }
  const double tol = 1e-10;
  return std::abs(xi) <= 1.0 + tol && std::abs(eta) <= 1.0 + tol;
}

ElementLocator::ElementLocator(const QuadMesh& mesh) {
  const int n_elements = mesh.n_elements();
  require(n_elements > 0, "ElementLocator: the mesh has no elements");
  box_ = {std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
          -std::numeric_limits<double>::max()};
  element_boxes_.resize(static_cast<std::size_t>(n_elements));
  for (int e = 0; e < n_elements; ++e) {
    const auto& eb = element_boxes_[static_cast<std::size_t>(e)] = element_bounding_box(mesh, e);
    box_[0] = std::min(box_[0], eb[0]);
    box_[1] = std::max(box_[1], eb[1]);
    box_[2] = std::min(box_[2], eb[2]);
    box_[3] = std::max(box_[3], eb[3]);
  }
  // About one element per bucket, in proportion to the box's sides.
  const double width = std::max(box_[1] - box_[0], 1e-300), height = std::max(box_[3] - box_[2], 1e-300);
  const double per_side = std::sqrt(static_cast<double>(n_elements) / (width * height));
  nx_ = std::clamp(static_cast<int>(std::ceil(width * per_side)), 1, 1 << 15);
  nz_ = std::clamp(static_cast<int>(std::ceil(height * per_side)), 1, 1 << 15);
  cell_x_ = width / nx_;
  cell_z_ = height / nz_;
  // Elements are registered in every bucket their box (grown by the query tolerance) meets.
  const double tol = 1e-10 * std::max(width, height);
  auto range = [&](const std::array<double, 4>& eb, int& i0, int& i1, int& j0, int& j1) {
    i0 = std::clamp(static_cast<int>(std::floor((eb[0] - tol - box_[0]) / cell_x_)), 0, nx_ - 1);
    i1 = std::clamp(static_cast<int>(std::floor((eb[1] + tol - box_[0]) / cell_x_)), 0, nx_ - 1);
    j0 = std::clamp(static_cast<int>(std::floor((eb[2] - tol - box_[2]) / cell_z_)), 0, nz_ - 1);
    j1 = std::clamp(static_cast<int>(std::floor((eb[3] + tol - box_[2]) / cell_z_)), 0, nz_ - 1);
  };
  const std::size_t n_buckets = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(nz_);
  std::vector<int> count(n_buckets + 1, 0);
  for (int e = 0; e < n_elements; ++e) {
    int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
    range(element_boxes_[static_cast<std::size_t>(e)], i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) ++count[static_cast<std::size_t>(j) * nx_ + i + 1];
    }
  }
  for (std::size_t b = 0; b < n_buckets; ++b) count[b + 1] += count[b];
  bucket_start_ = count;
  bucket_elements_.resize(static_cast<std::size_t>(count[n_buckets]));
  std::vector<int> next(count.begin(), count.end() - 1);
  for (int e = 0; e < n_elements; ++e) {  // increasing e: each bucket's list is sorted
    int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
    range(element_boxes_[static_cast<std::size_t>(e)], i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) bucket_elements_[static_cast<std::size_t>(next[static_cast<std::size_t>(j) * nx_ + i]++)] = e;
    }
  }
}

std::optional<ElementLocator::Location> ElementLocator::locate(const QuadMesh& mesh, double x, double z) const {
  if (!(std::isfinite(x) && std::isfinite(z))) return std::nullopt;
  const double size = std::max(box_[1] - box_[0], box_[3] - box_[2]);
  const double tol = 1e-10 * size;
  if (x < box_[0] - tol || x > box_[1] + tol || z < box_[2] - tol || z > box_[3] + tol) return std::nullopt;
  const int i = std::clamp(static_cast<int>(std::floor((x - box_[0]) / cell_x_)), 0, nx_ - 1);
  const int j = std::clamp(static_cast<int>(std::floor((z - box_[2]) / cell_z_)), 0, nz_ - 1);
  const std::size_t bucket = static_cast<std::size_t>(j) * nx_ + i;
  for (int k = bucket_start_[bucket]; k < bucket_start_[bucket + 1]; ++k) {
    const int e = bucket_elements_[static_cast<std::size_t>(k)];
    const auto& eb = element_boxes_[static_cast<std::size_t>(e)];
    if (x < eb[0] - tol || x > eb[1] + tol || z < eb[2] - tol || z > eb[3] + tol) continue;
    double xi = 0.0, eta = 0.0;
    if (invert_element_map(mesh, e, std::max(eb[1] - eb[0], eb[3] - eb[2]), x, z, xi, eta)) {
      return Location{e, std::clamp(xi, -1.0, 1.0), std::clamp(eta, -1.0, 1.0)};
    }
  }
  return std::nullopt;
}

std::size_t ElementLocator::memory_bytes() const {
  return element_boxes_.capacity() * sizeof(element_boxes_[0]) + bucket_start_.capacity() * sizeof(int) +
         bucket_elements_.capacity() * sizeof(int);
}

}  // namespace cosim::sem
