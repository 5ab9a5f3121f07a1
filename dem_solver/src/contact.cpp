#include "cosim/dem/contact.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>

#include "cosim/common/error.hpp"
#include "cosim/dem/link_kernels.hpp"

namespace cosim::dem {

namespace {

/// A uniform grid of square cells of side `cell` over the points (x, z): the points of each cell, as a
/// counting sort (cell_begin has one entry per cell plus one).
struct CellGrid {
  double x0 = 0.0, z0 = 0.0, cell = 1.0;
  long nx = 1, nz = 1;
  std::vector<std::size_t> cell_begin, order;

  CellGrid(const std::vector<double>& x, const std::vector<double>& z, double cell_size) : cell(cell_size) {
    const auto [xmin, xmax] = std::minmax_element(x.begin(), x.end());
    const auto [zmin, zmax] = std::minmax_element(z.begin(), z.end());
    x0 = *xmin;
    z0 = *zmin;
    const double width = *xmax - x0, height = *zmax - z0;
    require(std::isfinite(width) && std::isfinite(height),
            "contact: a particle has a non-finite position (the run has become unstable)");
    // Cells larger than the reach are still correct (the 3 x 3 cells around a point hold all within reach):
    // widened where the particles have spread so far apart that the grid would hold many empty cells.
    const double most_cells = 16.0 * static_cast<double>(x.size()) + 64.0;
    while ((width / cell + 1.0) * (height / cell + 1.0) > most_cells) cell *= 2.0;
    nx = std::max(1L, static_cast<long>(width / cell) + 1);
    nz = std::max(1L, static_cast<long>(height / cell) + 1);
    std::vector<std::size_t> cell_of(x.size());
    cell_begin.assign(static_cast<std::size_t>(nx * nz) + 1, 0);
    for (std::size_t p = 0; p < x.size(); ++p) {
      cell_of[p] = index(column(x[p]), row(z[p]));
      ++cell_begin[cell_of[p] + 1];
    }
    for (std::size_t c = 1; c < cell_begin.size(); ++c) cell_begin[c] += cell_begin[c - 1];
    order.resize(x.size());
    std::vector<std::size_t> next(cell_begin.begin(), cell_begin.end() - 1);
    for (std::size_t p = 0; p < x.size(); ++p) order[next[cell_of[p]]++] = p;
  }
  // Clamped as doubles before the conversion (a displacement blowing up, or NaN, must not overflow the cast).
  [[nodiscard]] static long clamped(double v, long n) {
    return v > 0.0 ? static_cast<long>(std::min(v, static_cast<double>(n - 1))) : 0L;
  }
  [[nodiscard]] long column(double x) const { return clamped((x - x0) / cell, nx); }
  [[nodiscard]] long row(double z) const { return clamped((z - z0) / cell, nz); }
  [[nodiscard]] std::size_t index(long c, long r) const { return static_cast<std::size_t>(r * nx + c); }
  /// Calls f(q) for every point q in the 3 × 3 cells around (x, z).
  template <class F>
  void around(double x, double z, F&& f) const {
    const long c = column(x), r = row(z);
    for (long rr = std::max(0L, r - 1); rr <= std::min(nz - 1, r + 1); ++rr) {
      for (long cc = std::max(0L, c - 1); cc <= std::min(nx - 1, c + 1); ++cc) {
        const std::size_t k = index(cc, rr);
        for (std::size_t m = cell_begin[k]; m < cell_begin[k + 1]; ++m) f(order[m]);
      }
    }
  }
};

}  // namespace

ContactLaw default_contact_law(const Packing& packing, const Material& material, double friction) {
  require(packing.n_links() > 0, "contact: the packing has no links to take the contact stiffness from");
  std::vector<double> kn = packing.normal_stiffness;
  std::nth_element(kn.begin(), kn.begin() + static_cast<long>(kn.size() / 2), kn.end());
  ContactLaw law;
  law.normal_stiffness = kn[kn.size() / 2];
  law.tangential_stiffness = law.normal_stiffness * mindlin_tangential_ratio(material.poisson_ratio);
  law.friction = friction;
  law.skin = 0.1 * packing.spacing;
  return law;
}

ContactOperator::ContactOperator(const Packing& packing, const ContactLaw& law) : packing_(&packing), law_(law) {
  require(law.normal_stiffness > 0.0 && std::isfinite(law.normal_stiffness),
          "contact: the normal stiffness must be finite and > 0");
  require(law.tangential_stiffness > 0.0 && std::isfinite(law.tangential_stiffness),
          "contact: the tangential stiffness must be finite and > 0");
  require(law.friction >= 0.0 && std::isfinite(law.friction), "contact: the friction coefficient must be >= 0");
  require(law.skin > 0.0 && std::isfinite(law.skin), "contact: the skin must be finite and > 0");
  const std::size_t n = packing.n_particles();
  require(n >= 2, "contact: fewer than two particles");
  // Radii: half the distance to the nearest other particle (a cell list of cells one spacing wide finds it
  // among the 3 x 3 cells around, unless it is farther than a spacing: then a wider search).
  radius_.assign(n, std::numeric_limits<double>::infinity());
  double cell = packing.spacing > 0.0 ? packing.spacing : 1.0;
  for (int attempt = 0; attempt < 8; ++attempt, cell *= 2.0) {
    const CellGrid grid(packing.x, packing.z, cell);
    bool all_found = true;
    for (std::size_t i = 0; i < n; ++i) {
      double nearest = std::numeric_limits<double>::infinity();
      grid.around(packing.x[i], packing.z[i], [&](std::size_t j) {
        if (j != i) nearest = std::min(nearest, std::hypot(packing.x[j] - packing.x[i], packing.z[j] - packing.z[i]));
      });
      if (nearest > cell) all_found = false;  // a nearer one may lie beyond the 3 x 3 cells
      radius_[i] = 0.5 * nearest;
    }
    if (all_found) break;
  }
  max_radius_ = *std::max_element(radius_.begin(), radius_.end());
  require(std::isfinite(max_radius_) && max_radius_ > 0.0, "contact: particles without a neighbour");
  link_offset_.assign(n + 1, 0);
  for (const std::int32_t first : packing.first) ++link_offset_[static_cast<std::size_t>(first) + 1];
  for (std::size_t i = 1; i <= n; ++i) link_offset_[i] += link_offset_[i - 1];
}

bool ContactOperator::linked_intact(std::int32_t i, std::int32_t j, const std::uint8_t* link_state) const {
  const std::int32_t a = std::min(i, j), b = std::max(i, j);
  for (std::size_t l = link_offset_[static_cast<std::size_t>(a)]; l < link_offset_[static_cast<std::size_t>(a) + 1]; ++l) {
    if (packing_->second[l] == b) return link_state[l] != kNewlyBroken && link_state[l] != kBroken;
  }
  return false;
}

void ContactOperator::rebuild(const double* u, const std::uint8_t* link_state) {
  const Packing& p = *packing_;
  const std::size_t n = p.n_particles();
  std::vector<double> x(n), z(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = p.x[i] + u[2 * i];
    z[i] = p.z[i] + u[2 * i + 1];
  }
  const CellGrid grid(x, z, 2.0 * max_radius_ + law_.skin);
  // The springs and last relative displacements of the pairs already in the list carry over.
  std::unordered_map<std::uint64_t, const Pair*> known;
  known.reserve(pairs_.size());
  auto key = [](std::int32_t i, std::int32_t j) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(i)) << 32U) | static_cast<std::uint32_t>(j);
  };
  for (const Pair& pair : pairs_) known.emplace(key(pair.i, pair.j), &pair);
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < n; ++i) {
    grid.around(x[i], z[i], [&](std::size_t j) {
      if (j <= i) return;
      const double reach = radius_[i] + radius_[j] + law_.skin;
      const double dx = x[j] - x[i], dz = z[j] - z[i];
      if (dx * dx + dz * dz >= reach * reach) return;
      const auto a = static_cast<std::int32_t>(i), b = static_cast<std::int32_t>(j);
      if (linked_intact(a, b, link_state)) return;
      Pair pair;
      pair.i = a;
      pair.j = b;
      const auto it = known.find(key(a, b));
      if (it != known.end()) {
        pair = *it->second;
      } else {
        pair.previous_x = std::numeric_limits<double>::quiet_NaN();
      }
      pairs.push_back(pair);
    });
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& l, const Pair& r) { return l.i != r.i ? l.i < r.i : l.j < r.j; });
  pairs_ = std::move(pairs);
  u_at_build_.assign(u, u + 2 * n);
  built_ = true;
  ++n_rebuilds_;
}

void ContactOperator::reset() {
  pairs_.clear();
  u_at_build_.clear();
  built_ = false;
  stored_energy_ = friction_work_ = max_relative_overlap_ = 0.0;
  n_active_ = n_rebuilds_ = 0;
}

void ContactOperator::add_broken_link(std::size_t link) {
  require(link < packing_->n_links(), "contact: link " + std::to_string(link) + " out of range");
  if (!built_) return;  // the first build finds it
  Pair pair;
  pair.i = packing_->first[link];
  pair.j = packing_->second[link];
  pair.previous_x = std::numeric_limits<double>::quiet_NaN();
  pairs_.push_back(pair);
}

void ContactOperator::apply(const double* u, const std::uint8_t* link_state, double* force) {
  const Packing& p = *packing_;
  const std::size_t n = p.n_particles();
  bool stale = !built_;
  if (!stale) {
    // Rebuild once a particle has moved half the skin: two particles then may have closed the whole skin.
    const double limit = 0.25 * law_.skin * law_.skin;
    for (std::size_t i = 0; i < n && !stale; ++i) {
      const double dx = u[2 * i] - u_at_build_[2 * i], dz = u[2 * i + 1] - u_at_build_[2 * i + 1];
      stale = dx * dx + dz * dz > limit;
    }
  }
  if (stale) rebuild(u, link_state);
  const double kc = law_.normal_stiffness, kt = law_.tangential_stiffness, mu = law_.friction;
  double stored = 0.0, dissipated = 0.0, worst = 0.0;
  std::size_t active = 0;
  for (Pair& pair : pairs_) {
    const auto i = static_cast<std::size_t>(pair.i), j = static_cast<std::size_t>(pair.j);
    const double rel_x = u[2 * j] - u[2 * i], rel_z = u[2 * j + 1] - u[2 * i + 1];
    if (std::isnan(pair.previous_x)) {
      pair.previous_x = rel_x;
      pair.previous_z = rel_z;
    }
    const double dx = p.x[j] - p.x[i] + rel_x, dz = p.z[j] - p.z[i] + rel_z;
    const double distance = std::hypot(dx, dz);
    const double contact = radius_[i] + radius_[j];
    const double overlap = contact - distance;
    if (overlap > 0.0 && distance > 0.0) {
      const double nx = dx / distance, nz = dz / distance;
      const double tx = -nz, tz = nx;
      const double normal = kc * overlap;
      const double step = (rel_x - pair.previous_x) * tx + (rel_z - pair.previous_z) * tz;
      double spring = pair.spring + step;
      const double limit = mu * normal;
      if (std::abs(kt * spring) > limit) spring = std::copysign(limit / kt, spring);
      // The friction work of the step: the work of the tangential force on the step's tangential displacement
      // (trapezoidal, as the source's work) less what the spring stored. Sticking: 0; sliding at a constant limit
      // L: L |slip|.
      dissipated += 0.5 * kt * (pair.spring + spring) * step - 0.5 * kt * (spring * spring - pair.spring * pair.spring);
      pair.spring = spring;
      const double fx = normal * nx - kt * spring * tx, fz = normal * nz - kt * spring * tz;  // on j
      force[2 * j] += fx;
      force[2 * j + 1] += fz;
      force[2 * i] -= fx;
      force[2 * i + 1] -= fz;
      stored += 0.5 * kc * overlap * overlap + 0.5 * kt * spring * spring;
      worst = std::max(worst, overlap / contact);
      ++active;
    } else {
      pair.spring = 0.0;
    }
    pair.previous_x = rel_x;
    pair.previous_z = rel_z;
  }
  stored_energy_ = stored;
  friction_work_ += dissipated;
  max_relative_overlap_ = worst;
  n_active_ = active;
}

void ContactOperator::save_state(StateArchive& archive, const std::string& prefix) const {
  std::vector<std::int64_t> ends;
  std::vector<double> reals;
  ends.reserve(2 * pairs_.size());
  reals.reserve(3 * pairs_.size());
  for (const Pair& pair : pairs_) {
    ends.insert(ends.end(), {pair.i, pair.j});
    reals.insert(reals.end(), {pair.spring, pair.previous_x, pair.previous_z});
  }
  archive.put_integers(prefix + ".pairs", ends);
  archive.put(prefix + ".pair_state", reals);
  archive.put(prefix + ".displacement_at_build", u_at_build_);
  archive.put(prefix + ".friction_work", friction_work_);
  archive.put_integers(prefix + ".built_and_rebuilds", {built_ ? 1 : 0, static_cast<std::int64_t>(n_rebuilds_)});
}

void ContactOperator::load_state(const StateArchive& archive, const std::string& prefix) {
  const auto& ends = archive.integers(prefix + ".pairs");
  const auto& reals = archive.doubles(prefix + ".pair_state", 3 * (ends.size() / 2));
  const auto& flags = archive.integers(prefix + ".built_and_rebuilds");
  require(ends.size() % 2 == 0 && flags.size() == 2, archive.source() + ": " + prefix + ": malformed contact state");
  const auto n = static_cast<std::int64_t>(packing_->n_particles());
  pairs_.clear();
  for (std::size_t k = 0; k < ends.size() / 2; ++k) {
    require(ends[2 * k] >= 0 && ends[2 * k] < ends[2 * k + 1] && ends[2 * k + 1] < n,
            archive.source() + ": " + prefix + ": contact pair " + std::to_string(k) + " names particles outside the packing");
    Pair pair;
    pair.i = static_cast<std::int32_t>(ends[2 * k]);
    pair.j = static_cast<std::int32_t>(ends[2 * k + 1]);
    pair.spring = reals[3 * k];
    pair.previous_x = reals[3 * k + 1];
    pair.previous_z = reals[3 * k + 2];
    pairs_.push_back(pair);
  }
  built_ = flags[0] != 0;
  n_rebuilds_ = static_cast<std::size_t>(flags[1]);
  u_at_build_ = built_ ? archive.doubles(prefix + ".displacement_at_build", 2 * packing_->n_particles())
                       : std::vector<double>{};
  friction_work_ = archive.number(prefix + ".friction_work");
}

}  // namespace cosim::dem
