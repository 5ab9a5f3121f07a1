#include "cosim/sem/local_time_stepping.hpp"

#include <algorithm>
#include <string>

#include "cosim/common/error.hpp"
#include "cosim/sem/overlap_hole.hpp"

namespace cosim::sem {

namespace {
// Loops over this many points run on the OpenMP threads (pointwise arithmetic: the same on any thread count).
constexpr std::ptrdiff_t kParallelPoints = 8192;
}  // namespace

LocalTimeStepping::LocalTimeStepping(const SpectralMesh& mesh, const std::vector<std::uint8_t>& fine_elements,
                                     int ratio, const ElasticOperator::ElementPointMaterial& material,
                                     const OperatorOptions& options)
    : ratio_(ratio) {
  const auto n_elements = static_cast<std::size_t>(mesh.n_elements());
  require(fine_elements.size() == n_elements, "LocalTimeStepping: expected one flag per element (" +
                                                  std::to_string(n_elements) + "), got " +
                                                  std::to_string(fine_elements.size()));
  require(ratio >= 1, "LocalTimeStepping: the time step ratio must be >= 1, got " + std::to_string(ratio));
  std::vector<bool> removed(n_elements);
  std::vector<int> whole_element;  // fine mesh element → whole mesh element
  for (std::size_t e = 0; e < n_elements; ++e) {
    removed[e] = fine_elements[e] == 0;
    if (!removed[e]) whole_element.push_back(static_cast<int>(e));
  }
  require(!whole_element.empty() && whole_element.size() < n_elements,
          "LocalTimeStepping: the fine region must hold some of the elements, not none or all (" +
              std::to_string(whole_element.size()) + " of " + std::to_string(n_elements) + ")");
  fine_mesh_ = std::make_unique<SpectralMesh>(remove_elements(mesh.quad_mesh(), removed), mesh.basis().degree);
  OperatorOptions fine_options;
  fine_options.weight = options.weight;
  fine_options.min_elements_per_thread = options.min_elements_per_thread;
  const ElasticOperator::ElementPointMaterial fine_material = [&material, &whole_element](int e, int q) {
    return material(whole_element[static_cast<std::size_t>(e)], q);
  };
  fine_operator_ = std::make_unique<ElasticOperator>(*fine_mesh_, fine_material, fine_options);

  const auto per_element = static_cast<std::size_t>(mesh.points_per_element());
  const auto n_points = static_cast<std::size_t>(mesh.n_points());
  fine_to_whole_.assign(static_cast<std::size_t>(fine_mesh_->n_points()), -1);
  fine_flag_.assign(n_points, 0);
  slow_flag_.assign(n_points, 0);
  for (std::size_t e = 0; e < whole_element.size(); ++e) {
    const auto whole = static_cast<std::size_t>(whole_element[e]);
    for (std::size_t q = 0; q < per_element; ++q) {
      const int point = mesh.ibool()[whole * per_element + q];
      fine_to_whole_[static_cast<std::size_t>(fine_mesh_->ibool()[e * per_element + q])] = point;
      fine_flag_[static_cast<std::size_t>(point)] = 1;
    }
  }
  for (std::size_t e = 0; e < n_elements; ++e) {
    if (!removed[e]) continue;
    for (std::size_t q = 0; q < per_element; ++q) slow_flag_[static_cast<std::size_t>(mesh.ibool()[e * per_element + q])] = 1;
  }
  for (std::size_t g = 0; g < n_points; ++g) {
    if (fine_flag_[g] != 0) fine_points_.push_back(static_cast<int>(g));
    if (slow_flag_[g] != 0) slow_points_.push_back(static_cast<int>(g));
    if (slow_flag_[g] != 0 && fine_flag_[g] == 0) coarse_only_points_.push_back(static_cast<int>(g));
  }
  fine_u_.assign(2 * fine_to_whole_.size(), 0.0);
  fine_ku_.assign(2 * fine_to_whole_.size(), 0.0);
}

void LocalTimeStepping::gather_fine(const double* whole) {
  const auto n = static_cast<std::ptrdiff_t>(fine_to_whole_.size());
#pragma omp parallel for schedule(static) if (n >= kParallelPoints)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const auto g = static_cast<std::size_t>(fine_to_whole_[static_cast<std::size_t>(i)]);
    fine_u_[2 * i] = whole[2 * g];
    fine_u_[2 * i + 1] = whole[2 * g + 1];
  }
}

void LocalTimeStepping::fine_acceleration(const double* u, const std::vector<double>& inverse_mass,
                                          double* acceleration) {
  gather_fine(u);
  fine_operator_->apply_stiffness(fine_u_.data(), fine_ku_.data());
  const auto n = static_cast<std::ptrdiff_t>(fine_to_whole_.size());
#pragma omp parallel for schedule(static) if (n >= kParallelPoints)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const auto g = static_cast<std::size_t>(fine_to_whole_[static_cast<std::size_t>(i)]);
    acceleration[2 * g] = -fine_ku_[2 * i] * inverse_mass[g];
    acceleration[2 * g + 1] = -fine_ku_[2 * i + 1] * inverse_mass[g];
  }
}

void LocalTimeStepping::subtract_fine_stiffness(double* ku) const {
  for (std::size_t i = 0; i < fine_to_whole_.size(); ++i) {
    const auto g = static_cast<std::size_t>(fine_to_whole_[i]);
    if (slow_flag_[g] == 0) continue;  // a point on fine elements only: no coarse force
    ku[2 * g] -= fine_ku_[2 * i];
    ku[2 * g + 1] -= fine_ku_[2 * i + 1];
  }
}

void LocalTimeStepping::apply_coarse_stiffness(const ElasticOperator& whole, const double* y, double* ky) {
  whole.apply_stiffness(y, ky);
  gather_fine(y);
  fine_operator_->apply_stiffness(fine_u_.data(), fine_ku_.data());
  subtract_fine_stiffness(ky);
  for (const int g : fine_points_) {
    if (slow_flag_[static_cast<std::size_t>(g)] != 0) continue;
    ky[2 * static_cast<std::size_t>(g)] = 0.0;
    ky[2 * static_cast<std::size_t>(g) + 1] = 0.0;
  }
}

std::size_t LocalTimeStepping::memory_bytes() const {
  return fine_operator_->memory_bytes() + (fine_to_whole_.size() + fine_points_.size() + slow_points_.size() +
                                           coarse_only_points_.size()) * sizeof(int) +
         (fine_flag_.size() + slow_flag_.size()) + (fine_u_.size() + fine_ku_.size()) * sizeof(double);
}

}  // namespace cosim::sem
