#include "cosim/dem/decomposition.hpp"

#include <algorithm>
#include <string>

#include "cosim/common/error.hpp"

namespace cosim::dem {

int SlabPartition::owner(std::int32_t particle) const {
  const auto it = std::upper_bound(particle_begin.begin(), particle_begin.end(), particle);
  return static_cast<int>(it - particle_begin.begin()) - 1;
}

SlabPartition make_slab_partition(std::size_t n_particles, int n_ranks) {
  require(n_ranks >= 1, "make_slab_partition: at least one rank");
  const auto n = static_cast<std::size_t>(n_ranks);
  if (n_particles < 2 * n) {
    throw Error("the packing has " + std::to_string(n_particles) + " particles: too few for " +
                std::to_string(n_ranks) + " ranks (each must own 2 at least); run with fewer ranks");
  }
  SlabPartition partition;
  partition.particle_begin.resize(n + 1);
  for (std::size_t r = 0; r <= n; ++r) {
    partition.particle_begin[r] = static_cast<std::int32_t>(r * n_particles / n);
  }
  return partition;
}

std::int32_t RankLayout::local(std::int32_t particle) const {
  const auto it = std::lower_bound(particles.begin(), particles.end(), particle);
  return it != particles.end() && *it == particle ? static_cast<std::int32_t>(it - particles.begin()) : -1;
}

namespace {

void sort_unique(std::vector<std::int32_t>& values) {
  std::sort(values.begin(), values.end());
  values.erase(std::unique(values.begin(), values.end()), values.end());
}

}  // namespace

RankLayout make_rank_layout(const Packing& packing, const SlabPartition& partition, int rank,
                            const std::vector<std::vector<std::int32_t>>& needs) {
  const int n_ranks = partition.n_ranks();
  require(rank >= 0 && rank < n_ranks && needs.size() == static_cast<std::size_t>(n_ranks),
          "make_rank_layout: a rank and one list of needs per rank");
  const auto ur = static_cast<std::size_t>(rank);
  const std::int32_t begin = partition.particle_begin[ur], end = partition.particle_begin[ur + 1];
  auto owned = [&](std::int32_t p) { return p >= begin && p < end; };
  // Per peer: the owned particles it holds as ghosts (send) and its particles held here as ghosts (receive), in
  // packing indices for now.
  std::vector<std::vector<std::int32_t>> send(static_cast<std::size_t>(n_ranks)),
      receive(static_cast<std::size_t>(n_ranks));
  RankLayout layout;
  layout.rank = rank;
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    const std::int32_t i = packing.first[l], j = packing.second[l];
    const bool has_i = owned(i), has_j = owned(j);
    if (!has_i && !has_j) continue;
    layout.links.push_back(static_cast<std::int32_t>(l));
    if (has_i && !has_j) {
      receive[static_cast<std::size_t>(partition.owner(j))].push_back(j);
      send[static_cast<std::size_t>(partition.owner(j))].push_back(i);
    } else if (has_j && !has_i) {
      receive[static_cast<std::size_t>(partition.owner(i))].push_back(i);
      send[static_cast<std::size_t>(partition.owner(i))].push_back(j);
    }
  }
  for (int r = 0; r < n_ranks; ++r) {
    for (const std::int32_t p : needs[static_cast<std::size_t>(r)]) {
      require(p >= 0 && static_cast<std::size_t>(p) < packing.n_particles(),
              "make_rank_layout: a needed particle outside the packing");
      const int o = partition.owner(p);
      if (r == rank && o != rank) receive[static_cast<std::size_t>(o)].push_back(p);
      if (r != rank && o == rank) send[static_cast<std::size_t>(r)].push_back(p);
    }
  }
  for (int q = 0; q < n_ranks; ++q) {
    sort_unique(send[static_cast<std::size_t>(q)]);
    sort_unique(receive[static_cast<std::size_t>(q)]);
  }
  // The held particles: the ghosts below, the owned range, the ghosts above (ranks own increasing ranges).
  for (int q = 0; q < rank; ++q) {
    const auto& r = receive[static_cast<std::size_t>(q)];
    layout.particles.insert(layout.particles.end(), r.begin(), r.end());
  }
  layout.owned_begin = static_cast<std::int32_t>(layout.particles.size());
  for (std::int32_t p = begin; p < end; ++p) layout.particles.push_back(p);
  layout.owned_end = static_cast<std::int32_t>(layout.particles.size());
  for (int q = rank + 1; q < n_ranks; ++q) {
    const auto& r = receive[static_cast<std::size_t>(q)];
    layout.particles.insert(layout.particles.end(), r.begin(), r.end());
  }
  // The links whose first particle is a ghost (owned by a lower rank) come first in the packing's order.
  layout.owned_links_begin = 0;
  while (layout.owned_links_begin < layout.links.size() &&
         !owned(packing.first[static_cast<std::size_t>(layout.links[layout.owned_links_begin])])) {
    ++layout.owned_links_begin;
  }
  for (std::size_t k = layout.owned_links_begin; k < layout.links.size(); ++k) {
    require(owned(packing.first[static_cast<std::size_t>(layout.links[k])]),
            "make_rank_layout: the packing's links are not sorted by first particle");
  }
  for (int q = 0; q < n_ranks; ++q) {
    if (q == rank) continue;
    const auto uq = static_cast<std::size_t>(q);
    if (send[uq].empty() && receive[uq].empty()) continue;
    RankLayout::Peer peer;
    peer.rank = q;
    for (const std::int32_t p : send[uq]) peer.send.push_back(layout.local(p));
    for (const std::int32_t p : receive[uq]) peer.receive.push_back(layout.local(p));
    layout.peers.push_back(std::move(peer));
  }
  return layout;
}

Packing restrict_packing(const Packing& packing, const RankLayout& layout) {
  const std::size_t n = packing.n_particles(), n_links = packing.n_links();
  Packing part;
  part.law = packing.law;
  part.spacing = packing.spacing;
  // Per-particle and per-link arrays: copied where the packing has them (some are empty for some packings).
  // The held entries of a per-particle or per-link array (an array of another length, e.g. empty, stays empty).
  auto copy_held = [](const auto& from, auto& to, std::size_t whole, const std::vector<std::int32_t>& held) {
    if (from.size() != whole) return;
    to.reserve(held.size());
    for (const std::int32_t k : held) to.push_back(from[static_cast<std::size_t>(k)]);
  };
  auto copy_particles = [&](const auto& from, auto& to) { copy_held(from, to, n, layout.particles); };
  auto copy_links = [&](const auto& from, auto& to) { copy_held(from, to, n_links, layout.links); };
  copy_particles(packing.x, part.x);
  copy_particles(packing.z, part.z);
  copy_particles(packing.area, part.area);
  copy_particles(packing.mass, part.mass);
  copy_particles(packing.inertia, part.inertia);
  copy_particles(packing.on_boundary, part.on_boundary);
  part.first.reserve(layout.links.size());
  part.second.reserve(layout.links.size());
  for (const std::int32_t l : layout.links) {
    const std::int32_t i = layout.local(packing.first[static_cast<std::size_t>(l)]);
    const std::int32_t j = layout.local(packing.second[static_cast<std::size_t>(l)]);
    require(i >= 0 && j >= 0, "restrict_packing: a held link with a particle the rank does not hold");
    part.first.push_back(i);
    part.second.push_back(j);
  }
  copy_links(packing.nx, part.nx);
  copy_links(packing.nz, part.nz);
  copy_links(packing.length, part.length);
  copy_links(packing.section, part.section);
  copy_links(packing.normal_stiffness, part.normal_stiffness);
  copy_links(packing.shear_stiffness, part.shear_stiffness);
  return part;
}

GhostExchange::GhostExchange(const RankLayout& layout, bool rotations) : values_per_particle_(rotations ? 3 : 2) {
  for (const RankLayout::Peer& peer : layout.peers) {
    Buffers b;
    b.rank = peer.rank;
    b.send = peer.send;
    b.receive = peer.receive;
    b.send_values.resize(values_per_particle_ * b.send.size());
    b.receive_values.resize(values_per_particle_ * b.receive.size());
    peers_.push_back(std::move(b));
  }
}

void GhostExchange::update(const Communicator& ranks, double* acceleration, double* angular_acceleration) {
  const std::size_t m = values_per_particle_;
  std::vector<Communicator::Message> sends, receives;
  sends.reserve(peers_.size());
  receives.reserve(peers_.size());
  for (Buffers& b : peers_) {
    for (std::size_t k = 0; k < b.send.size(); ++k) {
      const auto p = static_cast<std::size_t>(b.send[k]);
      b.send_values[m * k] = acceleration[2 * p];
      b.send_values[m * k + 1] = acceleration[2 * p + 1];
      if (m == 3) b.send_values[m * k + 2] = angular_acceleration[p];
    }
    sends.push_back({b.rank, b.send_values.data(), b.send_values.size()});
    receives.push_back({b.rank, b.receive_values.data(), b.receive_values.size()});
  }
  ranks.exchange(sends, receives);
  for (const Buffers& b : peers_) {
    for (std::size_t k = 0; k < b.receive.size(); ++k) {
      const auto p = static_cast<std::size_t>(b.receive[k]);
      acceleration[2 * p] = b.receive_values[m * k];
      acceleration[2 * p + 1] = b.receive_values[m * k + 1];
      if (m == 3) angular_acceleration[p] = b.receive_values[m * k + 2];
    }
  }
}

std::size_t GhostExchange::bytes_sent() const {
  std::size_t n = 0;
  for (const Buffers& b : peers_) n += b.send_values.size() * sizeof(double);
  return n;
}

}  // namespace cosim::dem
