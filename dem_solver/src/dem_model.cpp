#include "cosim/dem/dem_model.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"

namespace cosim::dem {

DemModel::DemModel(Packing packing, const Material& material, const BreakingThresholds& breaking,
                   std::optional<PointForceSource> source, std::vector<Receiver> receivers,
                   const std::string& config_file)
    : packing_(std::move(packing)),
      material_(material),
      operator_(packing_, breaking),
      source_(std::move(source)),
      receivers_(std::move(receivers)) {
  const std::size_t n = packing_.n_particles();
  inverse_mass_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    require(packing_.mass[i] > 0.0, "DEM: particle " + std::to_string(i) + " has no mass");
    inverse_mass_[i] = 1.0 / packing_.mass[i];
  }
  if (operator_.has_rotations()) {
    inverse_inertia_.resize(n);
    for (std::size_t i = 0; i < n; ++i) inverse_inertia_[i] = 1.0 / packing_.inertia[i];
  }
  force_.assign(2 * n, 0.0);
  moment_.assign(operator_.has_rotations() ? n : 0, 0.0);

  if (source_ || !receivers_.empty()) {
    std::vector<Vec2> points(n);
    for (std::size_t i = 0; i < n; ++i) points[i] = {packing_.x[i], packing_.z[i]};
    const TriangleLocator locator(points);
    auto locate = [&](double x, double z, const std::string& what) {
      const auto weights = locator.locate({x, z});
      if (!weights) {
        std::ostringstream message;
        message << (config_file.empty() ? "" : config_file + ": ") << what << " at (x, z) = (" << format_number(x)
                << ", " << format_number(z) << ") m is outside the packing (the convex hull of its particles)";
        throw Error(message.str());
      }
      return *weights;
    };
    if (source_) source_weights_ = locate(source_->x, source_->z, "the source");
    for (const Receiver& receiver : receivers_) {
      receiver_weights_.push_back(locate(receiver.x, receiver.z, "receiver '" + receiver.name + "'"));
    }
  }
}

DemTimeStepLimits DemModel::time_step_limits() const {
  DemTimeStepLimits limits;
  limits.cfl_reference = packing_.min_link_length() / material_.p_wave_speed;
  limits.guaranteed = 2.0 / std::sqrt(operator_.gershgorin_bound(inverse_mass_, inverse_inertia_));
  // Power iteration on the symmetric M^{-1/2} K M^{-1/2} (translations and rotations), from a fixed start.
  const std::size_t n = packing_.n_particles();
  const bool rot = operator_.has_rotations();
  std::vector<double> x(2 * n), theta(rot ? n : 0), u(2 * n), th(rot ? n : 0), f(2 * n), m(rot ? n : 0);
  std::mt19937_64 generator(20260101);
  auto random = [&]() { return static_cast<double>(generator() >> 11) * 0x1.0p-53 - 0.5; };
  for (double& v : x) v = random();
  for (double& v : theta) v = random();
  LinkOperator op = operator_;  // a copy: apply() only reads the link state without breaking
  double lambda = 0.0;
  constexpr int kMaxIterations = 2000;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    double norm = 0.0;
    for (const double v : x) norm += v * v;
    for (const double v : theta) norm += v * v;
    norm = std::sqrt(norm);
    if (!(norm > 0.0)) break;
    for (std::size_t k = 0; k < 2 * n; ++k) u[k] = x[k] / norm * std::sqrt(inverse_mass_[k / 2]);
    for (std::size_t k = 0; k < th.size(); ++k) th[k] = theta[k] / norm * std::sqrt(inverse_inertia_[k]);
    op.apply(u.data(), th.data(), f.data(), m.data(), false);
    // y = M^{-1/2} K M^{-1/2} x̂;  Rayleigh quotient x̂ᵀ y.
    double rayleigh = 0.0;
    for (std::size_t k = 0; k < 2 * n; ++k) {
      x[k] = -f[k] * std::sqrt(inverse_mass_[k / 2]);
      rayleigh += x[k] * u[k] / std::sqrt(inverse_mass_[k / 2]);
    }
    for (std::size_t k = 0; k < th.size(); ++k) {
      theta[k] = -m[k] * std::sqrt(inverse_inertia_[k]);
      rayleigh += theta[k] * th[k] / std::sqrt(inverse_inertia_[k]);
    }
    const bool converged = iteration > 20 && std::abs(rayleigh - lambda) < 1e-7 * rayleigh;
    lambda = rayleigh;
    if (converged) break;
  }
  limits.stability = lambda > 0.0 ? 2.0 / std::sqrt(lambda) : limits.guaranteed;
  return limits;
}

void DemModel::set_time_step(double time_step) {
  const std::size_t n = packing_.n_particles();
  integrator_ = std::make_unique<CentralDifference>(2 * n, time_step);
  rotations_ = operator_.has_rotations() ? std::make_unique<CentralDifference>(n, time_step) : nullptr;
  source_work_ = 0.0;
  released_ = 0.0;
  time_ = 0.0;
  step_index_ = 0;
  std::fill(force_.begin(), force_.end(), 0.0);
  std::fill(moment_.begin(), moment_.end(), 0.0);
  source_force_previous_ = source_ ? source_->time_function(0.0) : 0.0;
  accelerations_from_forces(0.0);
}

double DemModel::time_step() const {
  require(integrator_ != nullptr, "DemModel: set_time_step() has not been called");
  return integrator_->time_step();
}

void DemModel::set_state(const std::vector<double>& displacement, const std::vector<double>& velocity,
                         const std::vector<double>& rotation, const std::vector<double>& angular_velocity) {
  require(integrator_ != nullptr, "DemModel::set_state: call set_time_step() first");
  const std::size_t n = packing_.n_particles();
  require(displacement.size() == 2 * n && velocity.size() == 2 * n,
          "DemModel::set_state: expected " + std::to_string(2 * n) + " displacement and velocity entries");
  integrator_->displacement() = displacement;
  integrator_->velocity() = velocity;
  if (rotations_) {
    if (!rotation.empty()) {
      require(rotation.size() == n, "DemModel::set_state: expected one rotation per particle");
      rotations_->displacement() = rotation;
    }
    if (!angular_velocity.empty()) {
      require(angular_velocity.size() == n, "DemModel::set_state: expected one angular velocity per particle");
      rotations_->velocity() = angular_velocity;
    }
  }
  operator_.apply(integrator_->displacement().data(), rotations_ ? rotations_->displacement().data() : nullptr,
                  force_.data(), moment_.data(), false);
  accelerations_from_forces(time_);
}

void DemModel::accelerations_from_forces(double time) {
  const std::size_t n = packing_.n_particles();
  double* a = integrator_->acceleration().data();
  const double* f = force_.data();
  const double* inv_m = inverse_mass_.data();
  const auto n_particles = static_cast<std::ptrdiff_t>(n);
  const int n_threads = operator_.thread_count();
#pragma omp parallel for simd schedule(static) num_threads(n_threads) if (n_threads > 1)
  for (std::ptrdiff_t p = 0; p < n_particles; ++p) {
    a[2 * p] = f[2 * p] * inv_m[p];
    a[2 * p + 1] = f[2 * p + 1] * inv_m[p];
  }
  if (rotations_) {
    double* alpha = rotations_->acceleration().data();
    const double* m = moment_.data();
    const double* inv_i = inverse_inertia_.data();
#pragma omp parallel for simd schedule(static) num_threads(n_threads) if (n_threads > 1)
    for (std::ptrdiff_t p = 0; p < n_particles; ++p) alpha[p] = m[p] * inv_i[p];
  }
  if (source_) {
    const double amplitude = source_->time_function(time);
    for (std::size_t k = 0; k < 3; ++k) {
      const auto p = static_cast<std::size_t>(source_weights_->particle[k]);
      for (std::size_t c = 0; c < 2; ++c) {
        a[2 * p + c] += source_weights_->weight[k] * amplitude * source_->direction[c] * inverse_mass_[p];
      }
    }
  }
}

void DemModel::predict() {
  require(integrator_ != nullptr, "DemModel: set_time_step() has not been called");
  if (source_) {
    const double dt = integrator_->time_step();
    const std::vector<double>& v = integrator_->velocity();
    const std::vector<double>& a = integrator_->acceleration();
    source_increment_ = {0.0, 0.0};
    for (std::size_t k = 0; k < 3; ++k) {
      const auto p = static_cast<std::size_t>(source_weights_->particle[k]);
      for (std::size_t c = 0; c < 2; ++c) {
        source_increment_[c] += source_weights_->weight[k] * (dt * v[2 * p + c] + 0.5 * dt * dt * a[2 * p + c]);
      }
    }
  }
  integrator_->predict();
  if (rotations_) rotations_->predict();
}

void DemModel::compute_free_acceleration() {
  const double time_next = time_ + integrator_->time_step();
  const BreakTally tally = operator_.apply(integrator_->displacement().data(),
                                           rotations_ ? rotations_->displacement().data() : nullptr, force_.data(),
                                           moment_.data(), true);
  if (tally.n_broken > 0) {
    released_ += tally.released_energy;
    for (const std::size_t l : operator_.collect_new_breaks()) {
      BreakEvent event;
      event.link = l;
      event.first = packing_.first[l];
      event.second = packing_.second[l];
      event.x = 0.5 * (packing_.x[static_cast<std::size_t>(event.first)] + packing_.x[static_cast<std::size_t>(event.second)]);
      event.z = 0.5 * (packing_.z[static_cast<std::size_t>(event.first)] + packing_.z[static_cast<std::size_t>(event.second)]);
      event.time = time_next;
      event.step = step_index_ + 1;
      break_events_.push_back(event);
    }
  }
  accelerations_from_forces(time_next);
  if (source_) {
    const double amplitude = source_->time_function(time_next);
    for (std::size_t c = 0; c < 2; ++c) {
      source_work_ += 0.5 * (source_force_previous_ + amplitude) * source_->direction[c] * source_increment_[c];
    }
    source_force_previous_ = amplitude;
  }
}

void DemModel::correct() {
  integrator_->correct();
  if (rotations_) rotations_->correct();
  ++step_index_;
  time_ = static_cast<double>(step_index_) * integrator_->time_step();
}

void DemModel::step() {
  predict();
  compute_free_acceleration();
  correct();
}

DemEnergy DemModel::energy() const {
  DemEnergy energy;
  const std::size_t n = packing_.n_particles();
  const std::vector<double>& v = integrator_->velocity();
  double kinetic = 0.0;
  for (std::size_t p = 0; p < n; ++p) kinetic += packing_.mass[p] * (v[2 * p] * v[2 * p] + v[2 * p + 1] * v[2 * p + 1]);
  if (rotations_) {
    const std::vector<double>& w = rotations_->velocity();
    for (std::size_t p = 0; p < n; ++p) kinetic += packing_.inertia[p] * w[p] * w[p];
  }
  energy.kinetic = 0.5 * kinetic;
  energy.strain = operator_.strain_energy(integrator_->displacement().data(),
                                          rotations_ ? rotations_->displacement().data() : nullptr);
  energy.released = released_;
  energy.source_work = source_work_;
  return energy;
}

std::array<double, 2> DemModel::receiver_displacement(std::size_t receiver) const {
  const std::vector<double>& u = integrator_->displacement();
  const TriangleWeights& w = receiver_weights_[receiver];
  std::array<double, 2> value{0.0, 0.0};
  for (std::size_t k = 0; k < 3; ++k) {
    const auto p = static_cast<std::size_t>(w.particle[k]);
    value[0] += w.weight[k] * u[2 * p];
    value[1] += w.weight[k] * u[2 * p + 1];
  }
  return value;
}

void DemModel::check_state(double energy_bound) const {
  const std::vector<double>& u = integrator_->displacement();
  const std::vector<double>& v = integrator_->velocity();
  std::size_t worst = 0;
  double worst_value = 0.0;
  bool finite = true;
  for (std::size_t k = 0; k < u.size(); ++k) {
    if (!std::isfinite(u[k]) || !std::isfinite(v[k])) {
      finite = false;
      worst = k;
      break;
    }
    if (std::abs(u[k]) > worst_value) {
      worst_value = std::abs(u[k]);
      worst = k;
    }
  }
  if (finite && rotations_) {
    for (std::size_t p = 0; p < packing_.n_particles(); ++p) {
      if (!std::isfinite(rotations_->displacement()[p]) || !std::isfinite(rotations_->velocity()[p])) {
        finite = false;
        worst = 2 * p;
        break;
      }
    }
  }
  const DemEnergy e = finite ? energy() : DemEnergy{};
  const bool bounded = std::isfinite(e.total_mechanical()) && e.total_mechanical() <= energy_bound;
  if (finite && bounded) return;
  const std::size_t particle = worst / 2;
  std::ostringstream message;
  message << "DEM run unstable at step " << step_index_ << ", t = " << time_ << " s: ";
  if (!finite) {
    message << "non-finite displacement, velocity or rotation";
  } else {
    message << "mechanical energy " << e.total_mechanical() << " J/m exceeds the bound " << energy_bound
            << " J/m (10x the energy put in)";
  }
  message << " at particle " << particle << " (x, z) = (" << packing_.x[particle] << ", " << packing_.z[particle]
          << ") m, |u| = " << worst_value << " m. Reduce dt (time.dt or time.courant_number).";
  throw Error(message.str());
}

std::size_t DemModel::memory_bytes() const {
  std::size_t bytes = operator_.memory_bytes();
  bytes += (packing_.x.capacity() * 8 + packing_.first.capacity() * 2 + packing_.nx.capacity() * 6) * sizeof(double);
  bytes += (force_.capacity() + moment_.capacity() + inverse_mass_.capacity() + inverse_inertia_.capacity()) * sizeof(double);
  if (integrator_) bytes += 3 * integrator_->n_dofs() * sizeof(double);
  if (rotations_) bytes += 3 * rotations_->n_dofs() * sizeof(double);
  return bytes;
}

}  // namespace cosim::dem
