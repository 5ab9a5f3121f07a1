#include "cosim/dem/dem_model.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <utility>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/dem/decomposition.hpp"

namespace cosim::dem {

namespace {

/// Largest eigenvalue of the symmetric tridiagonal matrix with diagonal `d` and off-diagonal `e` (e.size() ≥
/// d.size() − 1), by bisection on the Sturm sequence count (exact to round-off, no library).
double largest_tridiagonal_eigenvalue(const std::vector<double>& d, const std::vector<double>& e) {
  const std::size_t n = d.size();
  if (n == 1 || e.size() + 1 < n) return d[0];
  double low = d[0], high = d[0];
  for (std::size_t k = 0; k < n; ++k) {
    const double radius = (k > 0 ? std::abs(e[k - 1]) : 0.0) + (k + 1 < n ? std::abs(e[k]) : 0.0);
    low = std::min(low, d[k] - radius);
    high = std::max(high, d[k] + radius);
  }
  // count(x): number of eigenvalues below x.
  auto count_below = [&](double x) {
    std::size_t count = 0;
    double q = 1.0;
    for (std::size_t k = 0; k < n; ++k) {
      const double off = k > 0 ? e[k - 1] * e[k - 1] : 0.0;
      q = d[k] - x - (k > 0 ? off / q : 0.0);
      if (q == 0.0) q = -1e-300;
      if (q < 0.0) ++count;
    }
    return count;
  };
  for (int iteration = 0; iteration < 200 && high - low > 1e-15 * std::max(std::abs(low), std::abs(high)); ++iteration) {
    const double middle = 0.5 * (low + high);
    if (count_below(middle) == n) {
      high = middle;
    } else {
      low = middle;
    }
  }
  return high;
}

}  // namespace

namespace {

/// The nodal forces per unit R(t) of a moment source spread over the disc of radius R around (x_s, z_s): the body
/// force −M·∇w of the weight w(r) ∝ 1 + cos(π r/R) (r < R), on each particle within R its value times the
/// particle's area, F_i = T·B g_i with g_i = −∇w(x_i) A_i; the net force removed (Σ g_i = 0: the weights'
/// discrete asymmetry) and B chosen so that Σ (x_i − x_s) g_iᵀ Bᵀ = I, the point moment's first moment: a uniform
/// strain ε receives the work T : ε per unit R, as from the point source.
std::vector<DemModel::NodalForce> distributed_moment_forces(const PointSource& source, const Packing& packing,
                                                  const std::string& where) {
  const double radius = source.radius;
  std::vector<std::size_t> inside;
  std::vector<std::array<double, 2>> g;
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    const double dx = packing.x[i] - source.x, dz = packing.z[i] - source.z;
    const double r = std::hypot(dx, dz);
    if (r >= radius || r == 0.0) continue;  // ∇w vanishes at the centre
    const double slope = M_PI / (2.0 * radius) * std::sin(M_PI * r / radius);  // −dw/dr for w = ½ (1 + cos)
    inside.push_back(i);
    g.push_back({slope * dx / r * packing.area[i], slope * dz / r * packing.area[i]});
  }
  if (inside.size() < 6) {
    throw Error(where + ": key 'source.radius': " + std::to_string(inside.size()) + " particles lie within " +
                format_number(radius) + " m of the source (at least 6 needed to spread its moment): make the radius "
                "a few spacings at least (packing spacing " + format_number(packing.spacing) + " m)");
  }
  double mean_x = 0.0, mean_z = 0.0;
  for (const auto& v : g) {
    mean_x += v[0];
    mean_z += v[1];
  }
  mean_x /= static_cast<double>(g.size());
  mean_z /= static_cast<double>(g.size());
  double s[2][2] = {{0.0, 0.0}, {0.0, 0.0}};  // Σ (x_i − x_s) g_iᵀ
  for (std::size_t k = 0; k < g.size(); ++k) {
    g[k][0] -= mean_x;
    g[k][1] -= mean_z;
    const double d[2] = {packing.x[inside[k]] - source.x, packing.z[inside[k]] - source.z};
    for (int p = 0; p < 2; ++p) {
      for (int q = 0; q < 2; ++q) s[p][q] += d[p] * g[k][static_cast<std::size_t>(q)];
    }
  }
  // Bᵀ = S⁻¹, so B = S⁻ᵀ.
  const double det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
  require(std::abs(det) > 0.0, where + ": key 'source.radius': the particles around the source do not span the plane");
  const double b[2][2] = {{s[1][1] / det, -s[1][0] / det}, {-s[0][1] / det, s[0][0] / det}};
  std::vector<DemModel::NodalForce> forces;
  for (std::size_t k = 0; k < g.size(); ++k) {
    const double gb[2] = {b[0][0] * g[k][0] + b[0][1] * g[k][1], b[1][0] * g[k][0] + b[1][1] * g[k][1]};
    const std::array<double, 2> f = source.moment_nodal_force(gb[0], gb[1]);
    forces.push_back({static_cast<std::int32_t>(inside[k]), {f[0], f[1]}});
  }
  return forces;
}

/// The packing without spare capacity: the model keeps it for its whole life (the link operator uses its
/// link arrays in place).
Packing compacted(Packing packing) {
  packing.shrink_to_fit();
  return packing;
}

// Σ m_p (vx² + vz²) and Σ I_p ω_p² over particles [begin, end), added to `sum` one particle at a time: over all
// particles from 0, the serial kinetic energy's sums; a decomposed model continues them from rank to rank over the
// owned particles (Communicator::fold_in_rank_order). Out of line, so that both run the same instructions.
[[gnu::noinline]] double translational_kinetic_sum(const double* mass, const double* v, std::size_t begin,
                                                   std::size_t end, double sum) {
  for (std::size_t p = begin; p < end; ++p) sum += mass[p] * (v[2 * p] * v[2 * p] + v[2 * p + 1] * v[2 * p + 1]);
  return sum;
}

[[gnu::noinline]] double rotational_kinetic_sum(const double* inertia, const double* w, std::size_t begin,
                                                std::size_t end, double sum) {
  for (std::size_t p = begin; p < end; ++p) sum += inertia[p] * w[p] * w[p];
  return sum;
}

// A decomposed model's released energies of one rank are listed as records [step, n, term_1 .. term_n]; the
// released energy of a step is the sum of every rank's terms of that step in rank order (each rank's terms are in
// the order of its owned links, consecutive in the packing's order), added from 0 as the serial kernel's tally.
// Adds, step by step, to `released` and returns it.
double add_released(double released, const std::vector<std::vector<double>>& logs, std::size_t first_entry) {
  std::vector<std::size_t> at(logs.size(), first_entry);
  for (;;) {
    double step = -1.0;
    for (std::size_t r = 0; r < logs.size(); ++r) {
      if (at[r] < logs[r].size() && (step < 0.0 || logs[r][at[r]] < step)) step = logs[r][at[r]];
    }
    if (step < 0.0) return released;
    double in_step = 0.0;
    for (std::size_t r = 0; r < logs.size(); ++r) {
      if (at[r] >= logs[r].size() || logs[r][at[r]] != step) continue;
      const auto n = static_cast<std::size_t>(logs[r][at[r] + 1]);
      for (std::size_t k = 0; k < n; ++k) in_step += logs[r][at[r] + 2 + k];
      at[r] += 2 + n;
    }
    released += in_step;
  }
}

}  // namespace

/// The state a decomposed model adds (decomposition.hpp). Its reductions update `released` and empty
/// `release_log` from const members (energy()): they are bookkeeping of the whole model's sums, not of the part.
struct DemModel::RankPart {
  const Communicator* ranks = nullptr;
  RankLayout layout;
  std::unique_ptr<GhostExchange> ghosts;
  DemTimeStepLimits limits;            ///< of the whole model
  std::size_t n_particles_total = 0, n_links_total = 0;
  std::vector<int> receiver_rank;      ///< the rank that interpolates each receiver
  int source_rank = 0;                 ///< the rank that accumulates the source's work
  std::vector<double> release_log;     ///< this rank's released energies since the last energy(): [step, n, terms]
  double released = 0.0;              ///< the whole model's released energy up to the last energy()
  std::int64_t n_owned_broken = 0;     ///< links this rank owns that have broken
  [[nodiscard]] int rank() const { return ranks->rank(); }
};

DemModel::~DemModel() = default;

DemModel::DemModel(Packing packing, const Material& material, const BreakingThresholds& breaking,
                   std::optional<PointSource> source, std::vector<Receiver> receivers,
                   const std::string& config_file, const std::vector<std::size_t>& elastic_links)
    : packing_(compacted(std::move(packing))),
      material_(material),
      operator_(packing_, breaking, elastic_links),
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
    if (source_) {
      const std::string where = source_->location.empty() ? config_file : source_->location;
      std::ostringstream outside;
      outside << (where.empty() ? "" : where + ": ") << "key 'source.x', 'source.z': the source at (x, z) = ("
              << format_number(source_->x) << ", " << format_number(source_->z)
              << ") m is outside the packing (the convex hull of its particles); move it inside the packing's region";
      if (source_->is_moment_source() && source_->radius > 0.0) {
        moment_forces_ = distributed_moment_forces(*source_, packing_, where);
      } else if (source_->is_moment_source()) {
        const std::vector<TriangleLocator::Holder> holders = locator.locate_all({source_->x, source_->z});
        if (holders.empty()) throw Error(outside.str());
        double total_angle = 0.0;
        for (const auto& holder : holders) total_angle += holder.subtended_angle;
        for (const auto& holder : holders) {
          std::array<Vec2, 3> corners;
          for (std::size_t k = 0; k < 3; ++k) {
            const auto p = static_cast<std::size_t>(holder.weights.particle[k]);
            corners[k] = {packing_.x[p], packing_.z[p]};
          }
          const std::array<Vec2, 3> gradients = barycentric_gradients(corners);
          const double share = holder.subtended_angle / total_angle;
          for (std::size_t k = 0; k < 3; ++k) {
            const std::array<double, 2> f = source_->moment_nodal_force(gradients[k].x, gradients[k].z);
            moment_forces_.push_back({holder.weights.particle[k], {share * f[0], share * f[1]}});
          }
        }
        // One entry per particle (a particle shared by several triangles sums its parts, in triangle order).
        std::stable_sort(moment_forces_.begin(), moment_forces_.end(),
                         [](const NodalForce& a, const NodalForce& b) { return a.particle < b.particle; });
        std::vector<NodalForce> merged;
        for (const NodalForce& f : moment_forces_) {
          if (!merged.empty() && merged.back().particle == f.particle) {
            merged.back().force[0] += f.force[0];
            merged.back().force[1] += f.force[1];
          } else {
            merged.push_back(f);
          }
        }
        moment_forces_ = std::move(merged);
      } else {
        const auto weights = locator.locate({source_->x, source_->z});
        if (!weights) throw Error(outside.str());
        source_weights_ = *weights;
      }
    }
    for (const Receiver& receiver : receivers_) {
      receiver_weights_.push_back(locate(receiver.x, receiver.z, "receiver '" + receiver.name + "'"));
    }
  }
}

std::unique_ptr<DemModel> DemModel::part_for_rank(const Communicator& ranks) const {
  require(integrator_ == nullptr, "DemModel::part_for_rank: call it on the whole model, before set_time_step()");
  require(part_ == nullptr, "DemModel::part_for_rank: this is already one rank's part");
  if (contact_) {
    throw Error("[contact] (contact and friction between particles) is not supported with more than one rank (MPI): "
                "run on one rank");
  }
  auto part = std::make_unique<RankPart>();
  part->ranks = &ranks;
  part->limits = time_step_limits();
  part->n_particles_total = packing_.n_particles();
  part->n_links_total = packing_.n_links();
  const SlabPartition slabs = make_slab_partition(packing_.n_particles(), ranks.size());
  // A receiver is interpolated, and the source's work accumulated, by the owner of their first particle, which
  // then holds all their particles.
  std::vector<std::vector<std::int32_t>> needs(static_cast<std::size_t>(ranks.size()));
  for (const TriangleWeights& w : receiver_weights_) {
    const int r = slabs.owner(w.particle[0]);
    part->receiver_rank.push_back(r);
    auto& need = needs[static_cast<std::size_t>(r)];
    need.insert(need.end(), w.particle.begin(), w.particle.end());
  }
  if (source_weights_) {
    part->source_rank = slabs.owner(source_weights_->particle[0]);
    auto& need = needs[static_cast<std::size_t>(part->source_rank)];
    need.insert(need.end(), source_weights_->particle.begin(), source_weights_->particle.end());
  } else if (!moment_forces_.empty()) {
    part->source_rank = slabs.owner(moment_forces_.front().particle);
    for (const NodalForce& f : moment_forces_) needs[static_cast<std::size_t>(part->source_rank)].push_back(f.particle);
  }
  part->layout = make_rank_layout(packing_, slabs, ranks.rank(), needs);
  Packing packing = restrict_packing(packing_, part->layout);
  return std::unique_ptr<DemModel>(new DemModel(*this, std::move(part), std::move(packing)));
}

namespace {

// The links of `links` (packing indices) that `layout` holds, in its numbering.
std::vector<std::size_t> held_links(const std::vector<std::size_t>& links, const RankLayout& layout) {
  std::vector<std::size_t> held;
  for (const std::size_t l : links) {
    const auto it = std::lower_bound(layout.links.begin(), layout.links.end(), static_cast<std::int32_t>(l));
    if (it != layout.links.end() && *it == static_cast<std::int32_t>(l)) {
      held.push_back(static_cast<std::size_t>(it - layout.links.begin()));
    }
  }
  return held;
}

}  // namespace

DemModel::DemModel(const DemModel& whole, std::unique_ptr<RankPart> part, Packing packing)
    : packing_(compacted(std::move(packing))),
      material_(whole.material_),
      operator_(packing_, whole.operator_.thresholds(), held_links(whole.operator_.elastic_links(), part->layout)),
      source_(whole.source_),
      receivers_(whole.receivers_),
      part_(std::move(part)) {
  const std::size_t n = packing_.n_particles();
  inverse_mass_.resize(n);
  for (std::size_t i = 0; i < n; ++i) inverse_mass_[i] = 1.0 / packing_.mass[i];  // as the whole model's
  if (operator_.has_rotations()) {
    inverse_inertia_.resize(n);
    for (std::size_t i = 0; i < n; ++i) inverse_inertia_[i] = 1.0 / packing_.inertia[i];
  }
  force_.assign(2 * n, 0.0);
  moment_.assign(operator_.has_rotations() ? n : 0, 0.0);
  // The source and receivers in the local numbering: −1 for a particle this rank does not hold (then it neither
  // interpolates that receiver nor accumulates the source's work; it still applies the source's forces to the
  // particles it holds).
  const RankLayout& layout = part_->layout;
  auto localised = [&layout](TriangleWeights w) {
    for (int& p : w.particle) p = layout.local(p);
    return w;
  };
  if (whole.source_weights_) source_weights_ = localised(*whole.source_weights_);
  for (const NodalForce& f : whole.moment_forces_) {
    const std::int32_t p = layout.local(f.particle);
    if (p >= 0) moment_forces_.push_back({p, f.force});
  }
  for (const TriangleWeights& w : whole.receiver_weights_) receiver_weights_.push_back(localised(w));
  part_->ghosts = std::make_unique<GhostExchange>(layout, operator_.has_rotations());
  if (operator_.breakable()) operator_.list_released_energies(layout.owned_links_begin);
}

std::string DemModel::describe_decomposition() const {
  if (!part_) return "";
  const RankLayout& layout = part_->layout;
  const std::vector<std::int64_t> mine{static_cast<std::int64_t>(layout.n_owned()),
                                       static_cast<std::int64_t>(layout.n_ghosts()),
                                       static_cast<std::int64_t>(packing_.n_links()),
                                       static_cast<std::int64_t>(packing_.n_links() - layout.owned_links_begin),
                                       static_cast<std::int64_t>(part_->ghosts->n_peers()),
                                       static_cast<std::int64_t>(part_->ghosts->bytes_sent())};
  const std::vector<std::int64_t> all = part_->ranks->all_gather(mine);
  std::ostringstream out;
  std::int64_t bytes = 0;
  for (int r = 0; r < part_->ranks->size(); ++r) {
    const std::int64_t* v = all.data() + static_cast<std::size_t>(r) * mine.size();
    out << (r > 0 ? "; " : "") << "rank " << r << ": " << v[0] << " particles owned + " << v[1] << " ghosts, "
        << v[2] << " links (" << v[3] << " its own), " << v[4] << " peer(s), " << v[5] << " B sent per step";
    bytes += v[5];
  }
  out << "; " << bytes << " B exchanged per step in all";
  return out.str();
}

bool DemModel::records_receiver(std::size_t receiver) const {
  return !part_ || part_->receiver_rank[receiver] == part_->rank();
}

std::int32_t DemModel::held_particle(std::size_t particle) const {
  return part_ ? part_->layout.local(static_cast<std::int32_t>(particle)) : static_cast<std::int32_t>(particle);
}

bool DemModel::owns_particle(std::int32_t local) const {
  return !part_ || (local >= part_->layout.owned_begin && local < part_->layout.owned_end);
}

bool DemModel::computes_source_work() const { return !part_ || part_->source_rank == part_->rank(); }

std::size_t DemModel::n_particles_total() const { return part_ ? part_->n_particles_total : packing_.n_particles(); }

std::size_t DemModel::n_links_total() const { return part_ ? part_->n_links_total : packing_.n_links(); }

std::size_t DemModel::n_broken() const {
  if (!part_) return operator_.n_broken();
  return static_cast<std::size_t>(part_->ranks->sum(part_->n_owned_broken));
}

std::vector<BreakEvent> DemModel::gathered_break_events() const {
  if (!part_) return break_events_;
  constexpr std::size_t kFields = 8;
  std::vector<double> mine;
  mine.reserve(kFields * break_events_.size());
  for (const BreakEvent& e : break_events_) {
    mine.insert(mine.end(), {static_cast<double>(e.link), static_cast<double>(e.first), static_cast<double>(e.second),
                             e.x, e.z, e.time, static_cast<double>(e.step), static_cast<double>(e.mode)});
  }
  const std::vector<std::vector<double>> all = part_->ranks->gather(mine, 0);
  std::vector<BreakEvent> events;
  for (const std::vector<double>& values : all) {
    for (std::size_t k = 0; k + kFields <= values.size(); k += kFields) {
      BreakEvent e;
      e.link = static_cast<std::size_t>(values[k]);
      e.first = static_cast<std::int32_t>(values[k + 1]);
      e.second = static_cast<std::int32_t>(values[k + 2]);
      e.x = values[k + 3];
      e.z = values[k + 4];
      e.time = values[k + 5];
      e.step = static_cast<long>(values[k + 6]);
      e.mode = static_cast<FailureMode>(static_cast<int>(values[k + 7]));
      events.push_back(e);
    }
  }
  // The serial order: by step, and within a step by link (collect_new_breaks scans the links in order).
  std::stable_sort(events.begin(), events.end(), [](const BreakEvent& a, const BreakEvent& b) {
    return a.step != b.step ? a.step < b.step : a.link < b.link;
  });
  return events;
}

DemModel::Fields DemModel::gathered_fields() const {
  Fields fields;
  if (!part_) {
    fields = {integrator_->displacement(), integrator_->velocity(), operator_.state(), operator_.normal_stiffness()};
    return fields;
  }
  // Owned particles and owned links are consecutive in the packing's order and ranks own them in rank order, so the
  // rank-order concatenation is the whole model's order.
  const RankLayout& layout = part_->layout;
  const auto dofs_begin = integrator_->displacement().begin() + 2 * layout.owned_begin;
  const auto dofs_end = integrator_->displacement().begin() + 2 * layout.owned_end;
  const auto velocity_begin = integrator_->velocity().begin() + 2 * layout.owned_begin;
  const auto links_begin = static_cast<std::ptrdiff_t>(layout.owned_links_begin);
  // [n owned, n owned links, u, v, link states (0..3, exact as doubles), kn]
  std::vector<double> mine{static_cast<double>(layout.n_owned()),
                           static_cast<double>(packing_.n_links() - layout.owned_links_begin)};
  mine.insert(mine.end(), dofs_begin, dofs_end);
  mine.insert(mine.end(), velocity_begin, velocity_begin + (dofs_end - dofs_begin));
  mine.insert(mine.end(), operator_.state().begin() + links_begin, operator_.state().end());
  mine.insert(mine.end(), operator_.normal_stiffness().begin() + links_begin, operator_.normal_stiffness().end());
  const std::vector<std::vector<double>> all = part_->ranks->gather(mine, 0);  // empty except on rank 0
  for (const std::vector<double>& values : all) {
    const auto n = static_cast<std::ptrdiff_t>(2 * values[0]), nl = static_cast<std::ptrdiff_t>(values[1]);
    const auto at = values.begin() + 2;
    fields.displacement.insert(fields.displacement.end(), at, at + n);
    fields.velocity.insert(fields.velocity.end(), at + n, at + 2 * n);
    for (auto it = at + 2 * n; it != at + 2 * n + nl; ++it) fields.link_state.push_back(static_cast<std::uint8_t>(*it));
    fields.link_stiffness.insert(fields.link_stiffness.end(), at + 2 * n + nl, at + 2 * n + 2 * nl);
  }
  return fields;
}

DemTimeStepLimits DemModel::time_step_limits() const {
  if (part_) return part_->limits;
  DemTimeStepLimits limits;
  limits.cfl_reference = packing_.spacing / material_.p_wave_speed;
  limits.guaranteed = 2.0 / std::sqrt(operator_.gershgorin_bound(inverse_mass_, inverse_inertia_));
  // Largest eigenvalue of the symmetric M^{-1/2} K M^{-1/2} (translations and rotations) by Lanczos from a fixed
  // start vector (the largest Ritz value converges from below, much faster than power iteration).
  const std::size_t n = packing_.n_particles();
  const bool rot = operator_.has_rotations();
  const std::size_t n_dofs = (rot ? 3 : 2) * n;
  std::vector<double> scale(n_dofs);
  for (std::size_t k = 0; k < 2 * n; ++k) scale[k] = std::sqrt(inverse_mass_[k / 2]);
  for (std::size_t k = 2 * n; k < n_dofs; ++k) scale[k] = std::sqrt(inverse_inertia_[k - 2 * n]);
  std::vector<double> q(n_dofs), q_previous(n_dofs, 0.0), w(n_dofs), y(n_dofs), f(2 * n), m(rot ? n : 0);
  std::mt19937_64 generator(20260101);
  double norm = 0.0;
  for (double& v : q) {
    v = static_cast<double>(generator() >> 11) * 0x1.0p-53 - 0.5;
    norm += v * v;
  }
  for (double& v : q) v /= std::sqrt(norm);
  std::vector<double> alpha, beta;
  double lambda = 0.0;
  constexpr int kMaxIterations = 300;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    for (std::size_t k = 0; k < n_dofs; ++k) y[k] = q[k] * scale[k];
    operator_.apply_linear(y.data(), rot ? y.data() + 2 * n : nullptr, f.data(), m.data());
    double a = 0.0;
    for (std::size_t k = 0; k < n_dofs; ++k) {
      w[k] = -(k < 2 * n ? f[k] : m[k - 2 * n]) * scale[k];
      a += w[k] * q[k];
    }
    const double b_previous = beta.empty() ? 0.0 : beta.back();
    double b = 0.0;
    for (std::size_t k = 0; k < n_dofs; ++k) {
      w[k] -= a * q[k] + b_previous * q_previous[k];
      b += w[k] * w[k];
    }
    b = std::sqrt(b);
    alpha.push_back(a);
    const double ritz = largest_tridiagonal_eigenvalue(alpha, beta);
    const bool converged = iteration > 10 && std::abs(ritz - lambda) < 1e-10 * ritz;
    lambda = ritz;
    if (converged || !(b > 1e-14 * std::abs(a))) break;
    beta.push_back(b);
    q_previous.swap(q);
    for (std::size_t k = 0; k < n_dofs; ++k) q[k] = w[k] / b;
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
  if (contact_) contact_->reset();  // at rest: no contact
  time_ = 0.0;
  step_index_ = 0;
  std::fill(force_.begin(), force_.end(), 0.0);
  std::fill(moment_.begin(), moment_.end(), 0.0);
  moment_increment_ = 0.0;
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
  require(part_ == nullptr, "DemModel::set_state: not on one rank's part of a decomposed model");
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
  operator_.apply_linear(integrator_->displacement().data(),
                         rotations_ ? rotations_->displacement().data() : nullptr, force_.data(), moment_.data());
  operator_.remember_shear(integrator_->displacement().data(), rotations_ ? rotations_->displacement().data() : nullptr);
  if (contact_) contact_->apply(integrator_->displacement().data(), operator_.state().data(), force_.data());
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
  if (source_ && source_->is_moment_source()) {
    const double amplitude = source_->time_function(time);
    for (const NodalForce& nodal : moment_forces_) {
      const auto p = static_cast<std::size_t>(nodal.particle);
      for (std::size_t c = 0; c < 2; ++c) a[2 * p + c] += amplitude * nodal.force[c] * inverse_mass_[p];
    }
  } else if (source_) {
    const double amplitude = source_->time_function(time);
    for (std::size_t k = 0; k < 3; ++k) {
      if (source_weights_->particle[k] < 0) continue;  // a decomposed model: a particle this rank does not hold
      const auto p = static_cast<std::size_t>(source_weights_->particle[k]);
      for (std::size_t c = 0; c < 2; ++c) {
        a[2 * p + c] += source_weights_->weight[k] * amplitude * source_->direction[c] * inverse_mass_[p];
      }
    }
  }
  // A decomposed model: the ghosts take their owners' accelerations (the forces computed here on them miss the
  // links this rank does not hold).
  if (part_) part_->ghosts->update(*part_->ranks, a, rotations_ ? rotations_->acceleration().data() : nullptr);
}

void DemModel::predict() {
  require(integrator_ != nullptr, "DemModel: set_time_step() has not been called");
  // The source's displacement increment over the step, for its work (a decomposed model: on the rank that
  // accumulates it, which holds all its particles).
  const bool source_work = source_ && computes_source_work();
  if (source_work && source_->is_moment_source()) {
    const double dt = integrator_->time_step();
    const std::vector<double>& v = integrator_->velocity();
    const std::vector<double>& a = integrator_->acceleration();
    moment_increment_ = 0.0;
    for (const NodalForce& nodal : moment_forces_) {
      const auto p = static_cast<std::size_t>(nodal.particle);
      for (std::size_t c = 0; c < 2; ++c) {
        moment_increment_ += nodal.force[c] * (dt * v[2 * p + c] + 0.5 * dt * dt * a[2 * p + c]);
      }
    }
  } else if (source_work) {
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
  if (!part_) {
    released_ += tally.released_energy;  // softening links dissipate before (and without) breaking
  } else if (operator_.n_released_terms() > 0) {  // this rank's owned links' releases, summed at the next energy()
    std::vector<double>& log = part_->release_log;
    log.push_back(static_cast<double>(step_index_ + 1));
    log.push_back(static_cast<double>(operator_.n_released_terms()));
    log.insert(log.end(), operator_.released_terms(), operator_.released_terms() + operator_.n_released_terms());
  }
  if (tally.n_broken > 0) {
    for (const std::size_t l : operator_.collect_new_breaks()) {
      // A decomposed model records the links it owns only (a link joining two ranks breaks on both), with the
      // whole packing's indices.
      if (part_ && l < part_->layout.owned_links_begin) continue;
      const auto i = static_cast<std::size_t>(packing_.first[l]), j = static_cast<std::size_t>(packing_.second[l]);
      BreakEvent event;
      event.link = part_ ? static_cast<std::size_t>(part_->layout.links[l]) : l;
      event.first = part_ ? part_->layout.particles[i] : packing_.first[l];
      event.second = part_ ? part_->layout.particles[j] : packing_.second[l];
      event.x = 0.5 * (packing_.x[i] + packing_.x[j]);
      event.z = 0.5 * (packing_.z[i] + packing_.z[j]);
      event.time = time_next;
      event.step = step_index_ + 1;
      event.mode = operator_.failure_mode(l, integrator_->displacement().data());
      break_events_.push_back(event);
      if (part_) ++part_->n_owned_broken;
      if (contact_) contact_->add_broken_link(l);
    }
  }
  if (contact_) contact_->apply(integrator_->displacement().data(), operator_.state().data(), force_.data());
  accelerations_from_forces(time_next);
  if (source_ && computes_source_work()) {  // the source's work over the step, trapezoidal in the force
    const double amplitude = source_->time_function(time_next);
    if (source_->is_moment_source()) {
      source_work_ += 0.5 * (source_force_previous_ + amplitude) * moment_increment_;
    } else {
      for (std::size_t c = 0; c < 2; ++c) {
        source_work_ += 0.5 * (source_force_previous_ + amplitude) * source_->direction[c] * source_increment_[c];
      }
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
  if (part_) return part_energy();
  DemEnergy energy;
  const std::size_t n = packing_.n_particles();
  double kinetic = translational_kinetic_sum(packing_.mass.data(), integrator_->velocity().data(), 0, n, 0.0);
  if (rotations_) {
    kinetic = rotational_kinetic_sum(packing_.inertia.data(), rotations_->velocity().data(), 0, n, kinetic);
  }
  energy.kinetic = 0.5 * kinetic;
  energy.strain = operator_.strain_energy(integrator_->displacement().data(),
                                          rotations_ ? rotations_->displacement().data() : nullptr);
  energy.released = released_;
  if (contact_) {
    energy.contact = contact_->stored_energy();
    energy.friction = contact_->friction_work();
  }
  energy.source_work = source_work_;
  return energy;
}

DemEnergy DemModel::part_energy() const {
  const Communicator& ranks = *part_->ranks;
  const RankLayout& layout = part_->layout;
  const auto begin = static_cast<std::size_t>(layout.owned_begin), end = static_cast<std::size_t>(layout.owned_end);
  const double* u = integrator_->displacement().data();
  const double* theta = rotations_ ? rotations_->displacement().data() : nullptr;
  // The serial sums continued from rank to rank over the owned particles and links: Σ m v² and Σ (kn δn² + ks δs²),
  // then Σ I ω² after the translations of every rank (the serial kinetic sum adds the rotations last).
  const std::vector<double> sums = ranks.fold_in_rank_order({0.0, 0.0}, [&](std::vector<double>& s) {
    s[0] = translational_kinetic_sum(packing_.mass.data(), integrator_->velocity().data(), begin, end, s[0]);
    s[1] = operator_.strain_energy_sum(u, theta, layout.owned_links_begin, packing_.n_links(), s[1]);
  });
  double kinetic = sums[0];
  if (rotations_) {
    kinetic = ranks.fold_in_rank_order({kinetic}, [&](std::vector<double>& s) {
      s[0] = rotational_kinetic_sum(packing_.inertia.data(), rotations_->velocity().data(), begin, end, s[0]);
    })[0];
  }
  // The source's work from the rank that accumulates it, and the released energies listed since the last call.
  std::vector<double> mine{computes_source_work() ? source_work_ : 0.0};
  mine.insert(mine.end(), part_->release_log.begin(), part_->release_log.end());
  const std::vector<std::vector<double>> all = ranks.all_gather_variable(mine);
  part_->released = add_released(part_->released, all, 1);
  part_->release_log.clear();
  DemEnergy energy;
  energy.kinetic = 0.5 * kinetic;
  energy.strain = 0.5 * sums[1];
  energy.released = part_->released;
  energy.source_work = all[static_cast<std::size_t>(part_->source_rank)][0];
  return energy;
}

std::array<double, 2> DemModel::receiver_displacement(std::size_t receiver) const {
  require(records_receiver(receiver), "DemModel::receiver_displacement: another rank interpolates this receiver");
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

void DemModel::enable_contact(const ContactLaw& law) {
  require(part_ == nullptr, "[contact] is not supported with more than one rank (MPI)");
  contact_ = std::make_unique<ContactOperator>(packing_, law);
  operator_.set_broken_act_in_compression(false);
}

std::size_t DemModel::n_elastic_past_strength() const {
  return operator_.n_elastic_past_strength(integrator_->displacement().data(),
                                           rotations_ ? rotations_->displacement().data() : nullptr);
}

void DemModel::check_state(double energy_bound) const { check_state(energy_bound, energy()); }

void DemModel::check_state(double energy_bound, const DemEnergy& e) const {
  const std::vector<double>& u = integrator_->displacement();
  const std::vector<double>& v = integrator_->velocity();
  // A decomposed model checks the particles it owns (its ghosts are copies of other ranks' particles).
  const std::size_t begin = part_ ? static_cast<std::size_t>(part_->layout.owned_begin) : 0;
  const std::size_t end = part_ ? static_cast<std::size_t>(part_->layout.owned_end) : packing_.n_particles();
  std::size_t worst = 2 * begin;
  double worst_value = 0.0;
  bool finite = true;
  for (std::size_t k = 2 * begin; k < 2 * end; ++k) {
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
    for (std::size_t p = begin; p < end; ++p) {
      if (!std::isfinite(rotations_->displacement()[p]) || !std::isfinite(rotations_->velocity()[p])) {
        finite = false;
        worst = 2 * p;
        break;
      }
    }
  }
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
  message << " at particle " << (part_ ? static_cast<std::size_t>(part_->layout.particles[particle]) : particle)
          << " (x, z) = (" << packing_.x[particle] << ", " << packing_.z[particle]
          << ") m, |u| = " << worst_value << " m. Reduce dt (time.dt or time.courant_number).";
  throw Error(message.str());
}

std::size_t DemModel::memory_bytes() const {
  std::size_t bytes = operator_.memory_bytes() + packing_.memory_bytes();
  bytes += (force_.capacity() + moment_.capacity() + inverse_mass_.capacity() + inverse_inertia_.capacity()) * sizeof(double);
  if (integrator_) bytes += 3 * integrator_->n_dofs() * sizeof(double);
  if (rotations_) bytes += 3 * rotations_->n_dofs() * sizeof(double);
  return bytes;
}

void DemModel::save_state(StateArchive& archive, const std::string& prefix) const {
  require(integrator_ != nullptr, "DemModel::save_state: call set_time_step() first");
  // A rank's part: its own arrays (in its local numbering; the restart is on the same ranks, which
  // coupled_participant.cpp checks), and its share of the whole model's sums.
  if (part_) {
    archive.put_integer(prefix + ".part.held_particles", static_cast<std::int64_t>(packing_.n_particles()));
    archive.put(prefix + ".part.release_log", part_->release_log);
    archive.put(prefix + ".part.released", part_->released);
    archive.put_integer(prefix + ".part.n_owned_broken", part_->n_owned_broken);
  }
  archive.put(prefix + ".displacement", integrator_->displacement());
  archive.put(prefix + ".velocity", integrator_->velocity());
  archive.put(prefix + ".acceleration", integrator_->acceleration());
  if (rotations_) {
    archive.put(prefix + ".rotation", rotations_->displacement());
    archive.put(prefix + ".angular_velocity", rotations_->velocity());
    archive.put(prefix + ".angular_acceleration", rotations_->acceleration());
  }
  archive.put(prefix + ".force", force_);
  archive.put(prefix + ".moment", moment_);
  const auto& states = operator_.state();
  archive.put_integers(prefix + ".link_state", std::vector<std::int64_t>(states.begin(), states.end()));
  if (operator_.softening()) archive.put(prefix + ".link_max_opening", operator_.max_opening());
  if (!operator_.previous_shear().empty()) archive.put(prefix + ".link_previous_shear", operator_.previous_shear());
  std::vector<std::int64_t> break_integers;
  std::vector<double> break_reals;
  for (const BreakEvent& event : break_events_) {
    break_integers.insert(break_integers.end(), {static_cast<std::int64_t>(event.link), event.first, event.second,
                                                 static_cast<std::int64_t>(event.step)});
    break_reals.insert(break_reals.end(), {event.x, event.z, event.time});
  }
  archive.put_integers(prefix + ".break_events.integers", break_integers);
  archive.put(prefix + ".break_events.reals", break_reals);
  std::vector<std::int64_t> modes;
  modes.reserve(break_events_.size());
  for (const BreakEvent& event : break_events_) modes.push_back(static_cast<std::int64_t>(event.mode));
  archive.put_integers(prefix + ".break_events.modes", modes);
  archive.put(prefix + ".source_increment", std::vector<double>(source_increment_.begin(), source_increment_.end()));
  archive.put(prefix + ".source_moment_increment", moment_increment_);
  archive.put(prefix + ".source_force_previous", source_force_previous_);
  archive.put(prefix + ".source_work", source_work_);
  archive.put(prefix + ".released", released_);
  if (contact_) contact_->save_state(archive, prefix + ".contact");
  archive.put(prefix + ".time", time_);
  archive.put_integer(prefix + ".step_index", step_index_);
}

void DemModel::load_state(const StateArchive& archive, const std::string& prefix) {
  require(integrator_ != nullptr, "DemModel::load_state: call set_time_step() first");
  require((part_ != nullptr) == archive.contains(prefix + ".part.held_particles"),
          archive.source() + (part_ ? ": a checkpoint of a DEM on one rank, and this run is decomposed"
                                    : ": a checkpoint of one rank's part of a decomposed DEM, and this run is not"));
  if (part_) {
    require(archive.integer(prefix + ".part.held_particles") == static_cast<std::int64_t>(packing_.n_particles()),
            archive.source() + ": written by a rank holding " +
                std::to_string(archive.integer(prefix + ".part.held_particles")) + " particles, this rank holds " +
                std::to_string(packing_.n_particles()) + ": restart on the ranks of the checkpoint");
    part_->release_log = archive.doubles(prefix + ".part.release_log");
    part_->released = archive.number(prefix + ".part.released");
    part_->n_owned_broken = archive.integer(prefix + ".part.n_owned_broken");
  }
  const std::size_t n_dofs = integrator_->n_dofs();
  integrator_->displacement() = archive.doubles(prefix + ".displacement", n_dofs);
  integrator_->velocity() = archive.doubles(prefix + ".velocity", n_dofs);
  integrator_->acceleration() = archive.doubles(prefix + ".acceleration", n_dofs);
  if (rotations_) {
    const std::size_t n_rotations = rotations_->n_dofs();
    rotations_->displacement() = archive.doubles(prefix + ".rotation", n_rotations);
    rotations_->velocity() = archive.doubles(prefix + ".angular_velocity", n_rotations);
    rotations_->acceleration() = archive.doubles(prefix + ".angular_acceleration", n_rotations);
  }
  force_ = archive.doubles(prefix + ".force", force_.size());
  moment_ = archive.doubles(prefix + ".moment", moment_.size());
  const auto& states = archive.integers(prefix + ".link_state");
  std::vector<std::uint8_t> link_states(states.size());
  for (std::size_t l = 0; l < states.size(); ++l) {
    require(states[l] >= 0 && states[l] <= 255, archive.source() + ": link state out of range");
    link_states[l] = static_cast<std::uint8_t>(states[l]);
  }
  operator_.set_states(link_states,
                       operator_.softening() ? archive.doubles(prefix + ".link_max_opening", link_states.size())
                                             : std::vector<double>{},
                       operator_.previous_shear().empty()
                           ? std::vector<double>{}
                           : archive.doubles(prefix + ".link_previous_shear", link_states.size()));
  const auto& break_integers = archive.integers(prefix + ".break_events.integers");
  const auto& break_reals = archive.doubles(prefix + ".break_events.reals");
  require(break_integers.size() % 4 == 0 && break_reals.size() / 3 == break_integers.size() / 4 &&
              break_reals.size() % 3 == 0,
          archive.source() + ": inconsistent break events");
  break_events_.clear();
  // Checkpoints written before failure modes were recorded have none: exact only where a link can fail in
  // tension alone (central links, or softening).
  const std::string modes_name = prefix + ".break_events.modes";
  std::vector<std::int64_t> modes(break_integers.size() / 4, static_cast<std::int64_t>(FailureMode::tension));
  if (archive.contains(modes_name)) {
    modes = archive.integers(modes_name);
    require(modes.size() == break_integers.size() / 4, archive.source() + ": inconsistent break events (modes)");
  } else {
    require(modes.empty() || !operator_.has_rotations() || operator_.softening(),
            archive.source() + ": the checkpoint has no failure modes of its broken links (written by an older "
                               "version); restart the run from t = 0");
  }
  for (std::size_t e = 0; e < break_integers.size() / 4; ++e) {
    BreakEvent event;
    require(modes[e] == 1 || modes[e] == 2, archive.source() + ": unknown failure mode " + std::to_string(modes[e]));
    event.mode = static_cast<FailureMode>(modes[e]);
    event.link = static_cast<std::size_t>(break_integers[4 * e]);
    event.first = static_cast<std::int32_t>(break_integers[4 * e + 1]);
    event.second = static_cast<std::int32_t>(break_integers[4 * e + 2]);
    event.step = static_cast<long>(break_integers[4 * e + 3]);
    event.x = break_reals[3 * e];
    event.z = break_reals[3 * e + 1];
    event.time = break_reals[3 * e + 2];
    break_events_.push_back(event);
  }
  const auto& source_increment = archive.doubles(prefix + ".source_increment", 2);
  source_increment_ = {source_increment[0], source_increment[1]};
  // Checkpoints written before moment sources existed have no moment increment (their sources are forces).
  const std::string moment_increment = prefix + ".source_moment_increment";
  require(archive.contains(moment_increment) || moment_forces_.empty(),
          archive.source() + ": no '" + moment_increment + "' in the checkpoint, but the model has a moment source");
  moment_increment_ = archive.contains(moment_increment) ? archive.number(moment_increment) : 0.0;
  source_force_previous_ = archive.number(prefix + ".source_force_previous");
  source_work_ = archive.number(prefix + ".source_work");
  released_ = archive.number(prefix + ".released");
  if (contact_) contact_->load_state(archive, prefix + ".contact");
  time_ = archive.number(prefix + ".time");
  step_index_ = static_cast<long>(archive.integer(prefix + ".step_index"));
}

}  // namespace cosim::dem
