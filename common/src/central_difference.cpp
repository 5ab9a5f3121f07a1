#include "cosim/common/central_difference.hpp"

#include "cosim/common/error.hpp"

namespace cosim {

CentralDifference::CentralDifference(std::size_t n_dofs, double time_step)
    : time_step_(time_step), displacement_(n_dofs, 0.0), velocity_(n_dofs, 0.0), acceleration_(n_dofs, 0.0) {
  require(time_step > 0.0, "CentralDifference: the time step must be > 0");
}

void CentralDifference::predict() {
  const double dt = time_step_;
  const double half_dt = 0.5 * dt;
  const double half_dt2 = 0.5 * dt * dt;
  double* u = displacement_.data();
  double* v = velocity_.data();
  const double* a = acceleration_.data();
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(displacement_.size());
#pragma omp parallel for simd schedule(static) if (n > 32768)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    u[i] += dt * v[i] + half_dt2 * a[i];
    v[i] += half_dt * a[i];
  }
}

void CentralDifference::correct() {
  const double half_dt = 0.5 * time_step_;
  double* v = velocity_.data();
  const double* a = acceleration_.data();
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(velocity_.size());
#pragma omp parallel for simd schedule(static) if (n > 32768)
  for (std::ptrdiff_t i = 0; i < n; ++i) v[i] += half_dt * a[i];
}

}  // namespace cosim
