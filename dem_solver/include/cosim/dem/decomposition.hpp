#pragma once
// The DEM on several ranks (an MPI run, `mpirun -np P dem_solver ...`; docs/DEM.md, "MPI"): which rank owns which
// particles, what else each rank holds (its ghosts), its part of the packing, and the one exchange per step that
// keeps the ghosts equal to their owners' particles. No transport here: the exchange goes through
// cosim::Communicator (common/include/cosim/common/communicator.hpp).
//
// Owner computes, with ghosts. The particles are cut into P consecutive ranges of the packing's order (row-major,
// rows from the top: each range is a horizontal slab of rows), balanced by particle count, and rank r owns range
// r. A rank holds its owned particles, every particle one of their links joins them to (its ghosts), and the
// particles its receivers' and source's triangles use; it holds every link with an owned end, in the packing's
// order. Because the held links are the packing's links in the packing's order, a rank accumulates the force on
// each of its owned particles from all of its links in the serial order: bit for bit the serial run's (one
// thread). It integrates everything it holds and then overwrites its ghosts' accelerations (and angular
// accelerations) with their owners' (GhostExchange): ghost and owner then go through the same arithmetic on the same
// values, so a ghost's u, v and a stay its owner's bit for bit, and a link joining two ranks is evaluated by both
// from identical data, so both break it (or soften it) at the same step. Consecutive ranges also make each rank's
// owned particles and owned links (those whose first particle it owns) consecutive parts of the serial order, so
// that a sum over them continued from rank to rank (Communicator::fold_in_rank_order) is the serial sum.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "cosim/common/communicator.hpp"
#include "cosim/dem/packing.hpp"

namespace cosim::dem {

/// Consecutive particle ranges, one per rank.
struct SlabPartition {
  std::vector<std::int32_t> particle_begin;  ///< n_ranks + 1 boundaries: rank r owns [begin[r], begin[r + 1])
  [[nodiscard]] int n_ranks() const { return static_cast<int>(particle_begin.size()) - 1; }
  /// The rank owning `particle` (an index of the packing).
  [[nodiscard]] int owner(std::int32_t particle) const;
};

/// Balanced by particle count: rank r owns [⌊r N / P⌋, ⌊(r + 1) N / P⌋). Throws cosim::Error when a rank would own
/// fewer than 2 particles (more ranks than the packing can use).
SlabPartition make_slab_partition(std::size_t n_particles, int n_ranks);

/// What one rank holds, in its local numbering: the held particles in increasing packing order, the held links in
/// the packing's order.
struct RankLayout {
  int rank = 0;
  std::vector<std::int32_t> particles;          ///< packing index of each held particle, increasing
  std::int32_t owned_begin = 0, owned_end = 0;  ///< local indices of the owned particles: [begin, end)
  std::vector<std::int32_t> links;              ///< packing index of each held link, increasing
  /// Local links from here on have an owned first particle: the rank's own links (each link has one owner, the
  /// owner of its first particle); those before join a ghost (first) to an owned particle.
  std::size_t owned_links_begin = 0;
  struct Peer {
    int rank = 0;
    std::vector<std::int32_t> send;     ///< local indices of owned particles the peer holds as ghosts, increasing
    std::vector<std::int32_t> receive;  ///< local indices of ghosts the peer owns, increasing
  };
  std::vector<Peer> peers;  ///< in rank order

  /// The local index of packing particle `particle`; −1 when this rank does not hold it.
  [[nodiscard]] std::int32_t local(std::int32_t particle) const;
  [[nodiscard]] std::size_t n_owned() const { return static_cast<std::size_t>(owned_end - owned_begin); }
  [[nodiscard]] std::size_t n_ghosts() const { return particles.size() - n_owned(); }
};

/// Rank `rank`'s layout. `needs[r]` lists packing particles that rank r must hold besides its owned particles'
/// link neighbours (the corners of the triangles it interpolates receivers on, the source's particles); every
/// rank's needs are given, so that a rank also knows which of its particles its peers hold.
RankLayout make_rank_layout(const Packing& packing, const SlabPartition& partition, int rank,
                            const std::vector<std::vector<std::int32_t>>& needs);

/// The held particles and links of `layout` as a packing in the local numbering (the same values, in the same
/// order; links still sorted by first particle with first < second).
Packing restrict_packing(const Packing& packing, const RankLayout& layout);

/// The exchange of one step: every rank sends its peers the accelerations of the particles they hold as ghosts and
/// overwrites its own ghosts' with what their owners send (non-blocking underneath; no pair can deadlock).
class GhostExchange {
 public:
  /// `rotations`: the particles also have an angular acceleration (normal–shear links).
  GhostExchange(const RankLayout& layout, bool rotations);
  /// `acceleration`: 2 per held particle (interleaved); `angular_acceleration`: 1 per held particle (with rotations).
  void update(const Communicator& ranks, double* acceleration, double* angular_acceleration);
  /// Bytes this rank sends per exchange (8 per value).
  [[nodiscard]] std::size_t bytes_sent() const;
  [[nodiscard]] std::size_t n_peers() const { return peers_.size(); }

 private:
  struct Buffers {
    int rank = 0;
    std::vector<std::int32_t> send, receive;
    std::vector<double> send_values, receive_values;
  };
  std::vector<Buffers> peers_;
  std::size_t values_per_particle_ = 2;
};

}  // namespace cosim::dem
