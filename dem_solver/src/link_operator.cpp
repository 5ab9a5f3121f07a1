#include "cosim/dem/link_operator.hpp"

#include <algorithm>
#include <cmath>

#ifdef COSIM_HAVE_OPENMP
#include <omp.h>
#endif

#include "cosim/common/error.hpp"
#include "cosim/common/openmp.hpp"

#if defined(__SSE__) || defined(__x86_64__)
#include <xmmintrin.h>
#define COSIM_HAVE_MXCSR 1
#endif

namespace cosim::dem {

namespace {

constexpr std::size_t kMinLinksPerThread = 20000;

// Σ kn δn² + ks δs² of links [begin, end) added to `sum` (link_strain_energy_sum), out of line so that the whole
// sum (strain_energy) and its parts continued from rank to rank (strain_energy_sum) run the same instructions and
// agree bit for bit.
[[gnu::noinline]] double strain_sum(const LinkArrays& links, std::size_t begin, std::size_t end, const double* u,
                                    const double* theta, double sum) {
  return link_strain_energy_sum(links, begin, end, u, theta, sum);
}

}  // namespace

void flush_denormals_to_zero() {
#ifdef COSIM_HAVE_MXCSR
  constexpr unsigned int kFlushToZero = 0x8000;
  constexpr unsigned int kDenormalsAreZero = 0x0040;
  _mm_setcsr(_mm_getcsr() | kFlushToZero | kDenormalsAreZero);
#pragma omp parallel
  { _mm_setcsr(_mm_getcsr() | kFlushToZero | kDenormalsAreZero); }
#endif
}

LinkOperator::LinkOperator(const Packing& packing, const BreakingThresholds& thresholds,
                           const std::vector<std::size_t>& elastic)
    : packing_(&packing),
      n_particles_(packing.n_particles()),
      n_links_(packing.n_links()),
      has_rotations_(packing.law == LinkLaw::normal_shear),
      thresholds_(thresholds) {
  require(thresholds.normal_strain > 0.0 && thresholds.shear_strain > 0.0,
          "link breaking: the critical strains must be > 0");
  require(!thresholds.mohr_coulomb() || (packing.law == LinkLaw::normal_shear && thresholds.cohesion > 0.0 &&
                                         thresholds.tensile_stress > 0.0 && thresholds.friction_tangent >= 0.0 &&
                                         std::isfinite(thresholds.friction_tangent) && packing.section.size() == n_links_),
          "link breaking: the Mohr-Coulomb envelope needs normal and shear links (the Voronoi packing) with their "
          "sections, a cohesion and a tensile strength > 0 and tan(friction angle) >= 0");
  const std::size_t n = n_links_;
  require(packing.second.size() == n && packing.nx.size() == n && packing.nz.size() == n &&
              packing.length.size() == n && packing.normal_stiffness.size() == n &&
              (!has_rotations_ || packing.shear_stiffness.size() == n),
          "LinkOperator: the packing's link arrays have different lengths");
  for (std::size_t l = 0; l < n; ++l) {
    require(packing.first[l] < packing.second[l] && (l == 0 || packing.first[l - 1] <= packing.first[l]),
            "LinkOperator: links must be sorted by first particle with first < second");
  }
  state_.assign(n, kIntact);
  if (!elastic.empty()) {
    require(thresholds.enabled(), "LinkOperator: links kept elastic, but the links of this operator never fail");
    for (const std::size_t l : elastic) {
      require(l < n, "LinkOperator: link " + std::to_string(l) + " kept elastic, of " + std::to_string(n));
      if (state_[l] == kElastic) continue;
      state_[l] = kElastic;
      elastic_.push_back(l);
    }
  }
  if (breakable()) {
    kn_ = packing.normal_stiffness;
    if (has_rotations_) ks_ = packing.shear_stiffness;
  }
  if (softening()) {
    // F0 per link: the lattice's from the thresholds; a normal–shear link's σt s (the stress on its section).
    peak_force_.assign(n, thresholds.peak_force);
    if (has_rotations_) {
      require(std::isfinite(thresholds.tensile_stress) && thresholds.tensile_stress > 0.0 &&
                  packing.section.size() == n && !thresholds.mohr_coulomb(),
              "link softening of normal and shear links: needs the tensile strength and the links' sections (and "
              "no Mohr-Coulomb envelope besides)");
      for (std::size_t l = 0; l < n; ++l) peak_force_[l] = thresholds.tensile_stress * packing.section[l];
      previous_shear_.assign(n, 0.0);  // at rest
    } else {
      require(thresholds.peak_force > 0.0 && std::isfinite(thresholds.peak_force),
              "link softening: the peak force must be finite and > 0");
    }
    max_opening_.resize(n);
    for (std::size_t l = 0; l < n; ++l) {
      max_opening_[l] = peak_force_[l] / packing.normal_stiffness[l];
      require(state_[l] == kElastic || max_opening_[l] < thresholds.final_opening,
              "link softening: link " + std::to_string(l) + " (length " + std::to_string(packing.length[l]) +
                  " m) reaches its peak force at an opening of " + std::to_string(max_opening_[l]) +
                  " m, beyond the final opening " + std::to_string(thresholds.final_opening) +
                  " m (snap-back: the packing is too coarse for the fracture energy; refine it, or raise "
                  "fracture_energy)");
    }
  }
  partition(0);
}

LinkArrays LinkOperator::view() const {
  LinkArrays v;
  v.first = packing_->first.data();
  v.second = packing_->second.data();
  v.nx = packing_->nx.data();
  v.nz = packing_->nz.data();
  v.length = packing_->length.data();
  // The kernels write kn, ks (and the states) only when breaking, which needs a breakable operator: its own
  // copies. An unbreakable operator reads the packing's stiffnesses in place.
  if (breakable()) {
    v.kn = const_cast<double*>(kn_.data());
    v.ks = has_rotations_ ? const_cast<double*>(ks_.data()) : nullptr;
  } else {
    v.kn = const_cast<double*>(packing_->normal_stiffness.data());
    v.ks = has_rotations_ ? const_cast<double*>(packing_->shear_stiffness.data()) : nullptr;
  }
  v.normal_strain = thresholds_.normal_strain;
  v.shear_strain = thresholds_.shear_strain;
  if (thresholds_.mohr_coulomb()) {
    v.section = packing_->section.data();
    v.tensile_stress = thresholds_.tensile_stress;
    v.cohesion = thresholds_.cohesion;
    v.friction_tangent = thresholds_.friction_tangent;
  }
  v.state = const_cast<std::uint8_t*>(state_.data());
  if (softening()) {
    v.initial_kn = packing_->normal_stiffness.data();
    if (has_rotations_) {
      v.initial_ks = packing_->shear_stiffness.data();
      v.previous_shear = const_cast<double*>(previous_shear_.data());
    }
    v.max_opening = const_cast<double*>(max_opening_.data());
    v.peak_force = peak_force_.data();
    v.final_opening = thresholds_.final_opening;
    v.broken_act_in_compression = broken_act_in_compression_;
  }
  return v;
}

void LinkOperator::set_thread_count(int n_threads) { partition(n_threads); }

void LinkOperator::partition(int requested) {
  const std::size_t link_count = n_links_;
  const std::vector<std::int32_t>& first_ = packing_->first;
  const std::vector<std::int32_t>& second_ = packing_->second;
  int n_threads = requested > 0 ? requested : max_threads();
  n_threads = static_cast<int>(std::clamp<std::size_t>(link_count / kMinLinksPerThread, 1, static_cast<std::size_t>(n_threads)));
  for (; n_threads > 1; --n_threads) {
    // Chunks balanced by link count, cut at particle boundaries.
    particle_begin_.assign(static_cast<std::size_t>(n_threads) + 1, 0);
    link_begin_.assign(static_cast<std::size_t>(n_threads) + 1, 0);
    particle_begin_.back() = static_cast<std::int32_t>(n_particles_);
    link_begin_.back() = link_count;
    for (int t = 1; t < n_threads; ++t) {
      const std::int32_t p = first_[link_count * static_cast<std::size_t>(t) / static_cast<std::size_t>(n_threads)];
      particle_begin_[static_cast<std::size_t>(t)] = p;
      link_begin_[static_cast<std::size_t>(t)] =
          static_cast<std::size_t>(std::lower_bound(first_.begin(), first_.end(), p) - first_.begin());
    }
    halo_size_.assign(static_cast<std::size_t>(n_threads), 0);
    bool valid = true;
    for (int t = 0; t < n_threads; ++t) {
      const auto ut = static_cast<std::size_t>(t);
      std::int32_t max_second = particle_begin_[ut + 1] - 1;
      for (std::size_t l = link_begin_[ut]; l < link_begin_[ut + 1]; ++l) max_second = std::max(max_second, second_[l]);
      halo_size_[ut] = max_second + 1 - particle_begin_[ut + 1];
      // A halo must land inside the next block (so that merging halos needs no synchronisation).
      if (t + 1 < n_threads && halo_size_[ut] > particle_begin_[ut + 2] - particle_begin_[ut + 1]) valid = false;
      if (particle_begin_[ut + 1] <= particle_begin_[ut]) valid = false;
    }
    if (valid) break;
  }
  if (n_threads <= 1) {
    n_threads = 1;
    particle_begin_ = {0, static_cast<std::int32_t>(n_particles_)};
    link_begin_ = {0, link_count};
    halo_size_ = {0};
  }
  n_threads_ = n_threads;
  halo_force_.assign(static_cast<std::size_t>(n_threads), {});
  halo_moment_.assign(static_cast<std::size_t>(n_threads), {});
  for (int t = 0; t < n_threads; ++t) {
    halo_force_[static_cast<std::size_t>(t)].assign(2 * static_cast<std::size_t>(halo_size_[static_cast<std::size_t>(t)]) + 2, 0.0);
    halo_moment_[static_cast<std::size_t>(t)].assign(static_cast<std::size_t>(halo_size_[static_cast<std::size_t>(t)]) + 1, 0.0);
  }
  tallies_.assign(static_cast<std::size_t>(n_threads), {});
}

BreakTally LinkOperator::apply(const double* u, const double* theta, double* force, double* moment,
                               bool check_breaking) {
  const BreakTally total = accumulate(u, theta, force, moment, check_breaking && thresholds_.enabled());
  n_broken_ += static_cast<std::size_t>(total.n_broken);
  n_released_terms_ = total.n_terms;
  return total;
}

void LinkOperator::apply_linear(const double* u, const double* theta, double* force, double* moment) const {
  accumulate(u, theta, force, moment, false);
}

BreakTally LinkOperator::accumulate(const double* u, const double* theta, double* force, double* moment,
                                    bool breaking) const {
  const LinkArrays shared = view();
  const bool rotations = has_rotations_;
  const bool softening = shared.initial_kn != nullptr && shared.max_opening != nullptr;
  require(softening == thresholds_.softening(), "LinkOperator: a softening law without its link arrays");
  const int n_threads = n_threads_;
  const bool listing = breaking && !released_terms_.empty();
  auto run_chunk = [&](int t) {
    const auto ut = static_cast<std::size_t>(t);
    const std::int32_t p0 = particle_begin_[ut];
    const std::int32_t p1 = particle_begin_[ut + 1];
    LinkArrays links = shared;
    if (listing) {
      links.released_terms = released_terms_.data() + terms_per_link_ * link_begin_[ut];
      links.log_from = log_from_;
    }
    std::fill(force + 2 * static_cast<std::ptrdiff_t>(p0), force + 2 * static_cast<std::ptrdiff_t>(p1), 0.0);
    std::vector<double>& hf = halo_force_[ut];
    std::vector<double>& hm = halo_moment_[ut];
    std::fill(hf.begin(), hf.end(), 0.0);
    const std::size_t l0 = link_begin_[ut];
    const std::size_t l1 = link_begin_[ut + 1];
    if (rotations) {
      std::fill(moment + p0, moment + p1, 0.0);
      std::fill(hm.begin(), hm.end(), 0.0);
      if (softening) {
        tallies_[ut] = breaking ? accumulate_normal_shear<true, true>(links, l0, l1, u, theta, force, moment, p1, hf.data(), hm.data())
                                : accumulate_normal_shear<false, true>(links, l0, l1, u, theta, force, moment, p1, hf.data(), hm.data());
      } else {
        tallies_[ut] = breaking ? accumulate_normal_shear<true>(links, l0, l1, u, theta, force, moment, p1, hf.data(), hm.data())
                                : accumulate_normal_shear<false>(links, l0, l1, u, theta, force, moment, p1, hf.data(), hm.data());
      }
    } else {
      if (softening && n_threads == 1) {
        tallies_[ut] = breaking ? accumulate_central<true, false, true>(links, l0, l1, u, force, p1, nullptr)
                                : accumulate_central<false, false, true>(links, l0, l1, u, force, p1, nullptr);
      } else if (softening) {
        tallies_[ut] = breaking ? accumulate_central<true, true, true>(links, l0, l1, u, force, p1, hf.data())
                                : accumulate_central<false, true, true>(links, l0, l1, u, force, p1, hf.data());
      } else if (n_threads == 1) {  // every second particle is inside the single block: no halo test
        tallies_[ut] = breaking ? accumulate_central<true, false>(links, l0, l1, u, force, p1, nullptr)
                                : accumulate_central<false, false>(links, l0, l1, u, force, p1, nullptr);
      } else {
        tallies_[ut] = breaking ? accumulate_central<true, true>(links, l0, l1, u, force, p1, hf.data())
                                : accumulate_central<false, true>(links, l0, l1, u, force, p1, hf.data());
      }
    }
  };
  if (n_threads == 1) {
    run_chunk(0);
  } else {
#pragma omp parallel for schedule(static, 1) num_threads(n_threads)
    for (int t = 0; t < n_threads; ++t) run_chunk(t);
#pragma omp parallel for schedule(static, 1) num_threads(n_threads)
    for (int t = 1; t < n_threads; ++t) {
      const auto ut = static_cast<std::size_t>(t);
      const std::int32_t p0 = particle_begin_[ut];
      const std::int32_t h = halo_size_[ut - 1];
      const double* hf = halo_force_[ut - 1].data();
      double* f = force + 2 * static_cast<std::ptrdiff_t>(p0);
      for (std::int32_t k = 0; k < 2 * h; ++k) f[k] += hf[k];
      if (rotations) {
        const double* hm = halo_moment_[ut - 1].data();
        for (std::int32_t k = 0; k < h; ++k) moment[p0 + k] += hm[k];
      }
    }
  }
  BreakTally total;
  for (const BreakTally& tally : tallies_) {
    total.released_energy += tally.released_energy;
    total.n_broken += tally.n_broken;
  }
  if (listing) {  // the chunks' lists, one after the other (each starts at or after the end of the previous one)
    double* terms = released_terms_.data();
    std::size_t n = 0;
    for (std::size_t t = 0; t < tallies_.size(); ++t) {
      const double* from = terms + terms_per_link_ * link_begin_[t];
      std::copy(from, from + tallies_[t].n_terms, terms + n);
      n += tallies_[t].n_terms;
    }
    total.n_terms = n;
  }
  return total;
}

void LinkOperator::list_released_energies(std::size_t first_link) {
  terms_per_link_ = has_rotations_ && softening() ? 2 : 1;  // a softening normal-shear link: normal and shear parts
  released_terms_.assign(terms_per_link_ * std::max<std::size_t>(n_links_, 1), 0.0);
  log_from_ = first_link;
  n_released_terms_ = 0;
}

double LinkOperator::strain_energy_sum(const double* u, const double* theta, std::size_t begin, std::size_t end,
                                       double sum) const {
  return strain_sum(view(), begin, end, u, has_rotations_ ? theta : nullptr, sum);
}

double LinkOperator::strain_energy(const double* u, const double* theta) const {
  const LinkArrays links = view();
  double energy = 0.0;
  const int n_threads = n_threads_;
  std::vector<double> partial(static_cast<std::size_t>(n_threads), 0.0);
#pragma omp parallel for schedule(static, 1) num_threads(n_threads) if (n_threads > 1)
  for (int t = 0; t < n_threads; ++t) {
    const auto ut = static_cast<std::size_t>(t);
    partial[ut] =
        0.5 * strain_sum(links, link_begin_[ut], link_begin_[ut + 1], u, has_rotations_ ? theta : nullptr, 0.0);
  }
  for (const double p : partial) energy += p;
  return energy;
}

void LinkOperator::diagonal(std::vector<double>& translation, std::vector<double>& rotation) const {
  translation.assign(2 * n_particles_, 0.0);
  rotation.assign(has_rotations_ ? n_particles_ : 0, 0.0);
  const LinkArrays links = view();
  for (std::size_t l = 0; l < n_links_; ++l) {
    const auto i = static_cast<std::size_t>(links.first[l]);
    const auto j = static_cast<std::size_t>(links.second[l]);
    const double ks = links.ks != nullptr ? links.ks[l] : 0.0;
    const double xx = links.kn[l] * links.nx[l] * links.nx[l] + ks * links.nz[l] * links.nz[l];
    const double zz = links.kn[l] * links.nz[l] * links.nz[l] + ks * links.nx[l] * links.nx[l];
    translation[2 * i] += xx;
    translation[2 * i + 1] += zz;
    translation[2 * j] += xx;
    translation[2 * j + 1] += zz;
    if (has_rotations_) {
      const double h = 0.5 * links.length[l];
      const double rr = ks * h * h;
      rotation[i] += rr;
      rotation[j] += rr;
    }
  }
}

double LinkOperator::gershgorin_bound(const std::vector<double>& inverse_mass,
                                      const std::vector<double>& inverse_inertia) const {
  // Row sums of |M^{-1/2} K M^{-1/2}|: each link couples the dofs (u_i, u_j, θ_i, θ_j) through the 6×6
  // matrix k_n b_n b_nᵀ + k_s b_s b_sᵀ with b_n = (−n, n, 0, 0), b_s = (−t, t, −h, −h).
  const LinkArrays links = view();
  std::vector<double> row(3 * n_particles_, 0.0);
  for (std::size_t l = 0; l < n_links_; ++l) {
    const auto i = static_cast<std::size_t>(links.first[l]);
    const auto j = static_cast<std::size_t>(links.second[l]);
    const double h = 0.5 * links.length[l];
    const double nx = links.nx[l], nz = links.nz[l];
    const double kn = links.kn[l];
    const double ks = links.ks != nullptr ? links.ks[l] : 0.0;
    const double bn[6] = {-nx, -nz, nx, nz, 0.0, 0.0};
    const double bs[6] = {nz, -nx, -nz, nx, -h, -h};
    const std::size_t dof[6] = {2 * i, 2 * i + 1, 2 * j, 2 * j + 1, 2 * n_particles_ + i, 2 * n_particles_ + j};
    double scale[6];
    for (int a = 0; a < 6; ++a) {
      const std::size_t d = dof[a];
      const double inv = d < 2 * n_particles_ ? inverse_mass[d / 2]
                                              : (has_rotations_ ? inverse_inertia[d - 2 * n_particles_] : 0.0);
      scale[a] = std::sqrt(inv);
    }
    for (int a = 0; a < 6; ++a) {
      double sum = 0.0;
      for (int b = 0; b < 6; ++b) sum += std::abs(kn * bn[a] * bn[b] + ks * bs[a] * bs[b]) * scale[b];
      row[dof[a]] += scale[a] * sum;
    }
  }
  return row.empty() ? 0.0 : *std::max_element(row.begin(), row.end());
}

namespace {

// δs = (u_j − u_i)·t − (l/2)(θ_i + θ_j) of link l (link_kernels.hpp).
double shear_displacement(const Packing& p, std::size_t l, const double* u, const double* theta) {
  const auto i = static_cast<std::size_t>(p.first[l]), j = static_cast<std::size_t>(p.second[l]);
  const double dux = u[2 * j] - u[2 * i], duz = u[2 * j + 1] - u[2 * i + 1];
  return -dux * p.nz[l] + duz * p.nx[l] - 0.5 * p.length[l] * (theta[i] + theta[j]);
}

}  // namespace

std::size_t LinkOperator::n_elastic_past_strength(const double* u, const double* theta) const {
  std::size_t count = 0;
  const Packing& p = *packing_;
  const LinkArrays links = view();
  for (const std::size_t l : elastic_) {
    const auto i = static_cast<std::size_t>(p.first[l]), j = static_cast<std::size_t>(p.second[l]);
    const double dux = u[2 * j] - u[2 * i], duz = u[2 * j + 1] - u[2 * i + 1];
    const double dn = dux * p.nx[l] + duz * p.nz[l];
    if (softening()) {
      if (dn * p.normal_stiffness[l] > peak_force_[l]) ++count;
      continue;
    }
    const double ds = has_rotations_ ? shear_displacement(p, l, u, theta) : 0.0;
    const double ks = has_rotations_ ? p.shear_stiffness[l] : 0.0;
    if (brittle_failure(links, l, dn, ds, p.normal_stiffness[l], ks) != 0) ++count;
  }
  return count;
}

FailureMode LinkOperator::failure_mode(std::size_t l, const double* u) const {
  if (softening() || !has_rotations_) return FailureMode::tension;
  const Packing& p = *packing_;
  const auto i = static_cast<std::size_t>(p.first[l]), j = static_cast<std::size_t>(p.second[l]);
  const double dn = (u[2 * j] - u[2 * i]) * p.nx[l] + (u[2 * j + 1] - u[2 * i + 1]) * p.nz[l];
  const bool tension = dn > thresholds_.normal_strain * p.length[l] ||
                       (thresholds_.mohr_coulomb() && p.normal_stiffness[l] * dn > thresholds_.tensile_stress * p.section[l]);
  return tension ? FailureMode::tension : FailureMode::shear;
}

std::vector<std::size_t> LinkOperator::collect_new_breaks() {
  std::vector<std::size_t> links;
  for (std::size_t l = 0; l < state_.size(); ++l) {
    if (state_[l] == kNewlyBroken) {
      state_[l] = kBroken;
      links.push_back(l);
    }
  }
  return links;
}

void LinkOperator::set_states(const std::vector<std::uint8_t>& states, const std::vector<double>& max_opening,
                              const std::vector<double>& previous_shear) {
  require(previous_shear.size() == previous_shear_.size(),
          "link states: " + std::to_string(previous_shear.size()) + " previous shear displacements given for " +
              std::to_string(previous_shear_.size()) + " softening normal-shear links");
  previous_shear_ = previous_shear;
  require(states.size() == state_.size(), "link states: " + std::to_string(states.size()) + " given for " +
                                              std::to_string(state_.size()) + " links");
  require(max_opening.size() == (softening() ? state_.size() : 0),
          "link states: " + std::to_string(max_opening.size()) + " largest openings given for " +
              std::to_string(softening() ? state_.size() : 0) + " softening links");
  n_broken_ = 0;
  elastic_.clear();
  for (std::size_t l = 0; l < states.size(); ++l) {
    require(states[l] <= kElastic,
            "link states: link " + std::to_string(l) + " has unknown state " + std::to_string(states[l]));
    require(states[l] != kElastic || breakable(),
            "link states: link " + std::to_string(l) + " is kept elastic, but the links cannot fail here");
    state_[l] = states[l];
    if (states[l] == kElastic) elastic_.push_back(l);
    const bool broken = states[l] == kNewlyBroken || states[l] == kBroken;
    if (broken) {
      ++n_broken_;
      // A broken link has no stiffness (as when it broke); restoring intact links keeps the packing's values.
      if (breakable()) {
        kn_[l] = 0.0;
        if (has_rotations_) ks_[l] = 0.0;
      }
    } else if (breakable()) {
      kn_[l] = packing_->normal_stiffness[l];
      if (has_rotations_) ks_[l] = packing_->shear_stiffness[l];
    }
    if (softening()) {
      // The stiffness the kernel gave the link when it last opened further (link_kernels.hpp, soften_link).
      const double f0 = peak_force_[l];
      const double df = thresholds_.final_opening;
      const double d0 = f0 / packing_->normal_stiffness[l];
      const double reached = max_opening[l];
      require(states[l] == kElastic || (reached >= d0 && reached <= df), "link states: link " + std::to_string(l) + " has a largest opening of " +
                                                  std::to_string(reached) + " m, outside [δ0, δf]");
      max_opening_[l] = reached;
      if (!broken && reached > d0) {
        kn_[l] = f0 * (df - reached) / ((df - d0) * reached);
        if (has_rotations_) ks_[l] = packing_->shear_stiffness[l] * (kn_[l] / packing_->normal_stiffness[l]);
      }
    }
  }
}

void LinkOperator::remember_shear(const double* u, const double* theta) {
  if (previous_shear_.empty()) return;
  for (std::size_t l = 0; l < n_links_; ++l) previous_shear_[l] = shear_displacement(*packing_, l, u, theta);
}

double LinkOperator::dissipated_energy() const {
  if (!softening()) return 0.0;
  const double df = thresholds_.final_opening;
  double energy = 0.0;
  for (std::size_t l = 0; l < n_links_; ++l) {
    const double f0 = peak_force_[l];
    const double d0 = f0 / packing_->normal_stiffness[l];
    energy += f0 * df * (max_opening_[l] - d0) / (2.0 * (df - d0));
  }
  return energy;
}

std::size_t LinkOperator::memory_bytes() const {
  std::size_t bytes = (kn_.capacity() + ks_.capacity() + max_opening_.capacity() + peak_force_.capacity() +
                       previous_shear_.capacity()) * sizeof(double) + state_.capacity() +
                      elastic_.capacity() * sizeof(std::size_t) +
                      (particle_begin_.capacity() + halo_size_.capacity()) * sizeof(std::int32_t) +
                      link_begin_.capacity() * sizeof(std::size_t) + tallies_.capacity() * sizeof(BreakTally);
  for (const auto& h : halo_force_) bytes += h.capacity() * sizeof(double);
  for (const auto& h : halo_moment_) bytes += h.capacity() * sizeof(double);
  return bytes;
}

}  // namespace cosim::dem
