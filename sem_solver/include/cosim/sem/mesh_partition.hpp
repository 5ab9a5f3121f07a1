#pragma once
// The SEM's domain decomposition over the ranks of an MPI run (docs/SEM.md, "MPI").
//
// Owner computes, with a halo of whole element blocks. Each element belongs to one part (rank). A rank holds its
// own elements and, as a halo, every block (ElasticOperator's kBlockElements consecutive elements) holding an
// element of another part that shares a vertex with one of its own, all in the global element order. Every GLL
// point of an own element then has all its elements on the rank, in the global order and in the same blocks and
// SIMD batches as in the serial run: its K u is summed in the serial run's order (elastic_operator.hpp), so its
// acceleration, and its state, is bitwise the serial one. The points that lie only on halo elements (the ghost
// points) miss elements beyond the halo: after each step's acceleration, theirs is copied from the rank that owns
// them (HaloExchange), before the velocity correction, and their u and v then follow by the same arithmetic as on
// the owner. Nothing is summed across ranks: the seismograms do not depend on the number of ranks, bit for bit.
// The cost: the halo's elements, computed twice (about one element row or column per cut, rounded up to whole
// blocks), and one exchange of two numbers per ghost point per step.
//
// The partition: for the built-in mesher, contiguous ranges of blocks in its row-major element order, of equal
// element counts (horizontal strips); for a Gmsh mesh, whose element order is the file's, METIS's partition of the
// graph of blocks (PartitionMethod). Any partition into whole blocks keeps the identity with the serial run.
// The elements around a source point (those whose box holds it, and their vertex neighbours) are kept in one
// part, so that one rank computes the source's nodal forces exactly as the serial run does (a moment source
// averages the gradients of every element holding the point).
//
// Global point identity (PointKey): a GLL point is a vertex of the quad mesh, a point inside an edge (the edge's
// two vertices and the position along it from the lower vertex), or a point inside an element; from the global
// vertex and element numbers, which every rank knows.

#include <array>
#include <cstdint>
#include <vector>

#include "cosim/common/communicator.hpp"
#include "cosim/sem/mesh.hpp"


namespace cosim::sem {

/// How the blocks are shared out: `ranges`, contiguous ranges of the element order (strips of the built-in
/// mesher's row-major elements); `graph`, METIS's k-way partition of the graph of blocks that share a vertex
/// (compact regions of a Gmsh mesh, whatever its element order).
enum class PartitionMethod { ranges, graph };

/// The part (0..n_parts−1) of every element, whole blocks of `block_elements` consecutive elements per part, the
/// elements around each `keep_together` point in one part. Throws cosim::Error if a part would be empty.
std::vector<int> partition_elements(const QuadMesh& mesh, int n_parts, int block_elements,
                                    const std::vector<std::array<double, 2>>& keep_together = {},
                                    PartitionMethod method = PartitionMethod::ranges);

/// The elements a rank holds: its own and its halo, in increasing global element number.
struct MeshPart {
  QuadMesh mesh;                        ///< own + halo elements, vertices renumbered, boundary edges kept
  std::vector<int> global_element;      ///< local element → global element
  std::vector<std::uint8_t> own;        ///< local element: 1 own, 0 halo
  std::vector<int> global_vertex;       ///< local vertex → global vertex
  [[nodiscard]] int n_own() const;
};

/// The part `part` of `mesh` under `part_of_element` (one entry per element), its halo in whole blocks.
MeshPart extract_part(const QuadMesh& mesh, const std::vector<int>& part_of_element, int part, int block_elements);

/// A GLL point's global identity: {kind, a, b} with kind 0 a vertex (a = vertex), 1 inside an edge (a < b its
/// vertices' numbers times (N+1) plus the position from a), 2 inside an element (a = element, b = local point).
using PointKey = std::array<std::int64_t, 3>;

/// The copying of ghost points from their owners (see the header), built once per mesh part.
class HaloExchange {
 public:
  /// `mesh` is the SpectralMesh of `part` (the same element order); `part_of_element` the global partition.
  HaloExchange(const SpectralMesh& mesh, const MeshPart& part, const QuadMesh& global_mesh,
               const std::vector<int>& part_of_element, const Communicator& ranks);

  /// Copies the ghost points' entries of each array (2 doubles per point, interleaved like u) from their owners.
  void exchange(const std::vector<double*>& arrays) const;
  /// The ghost points, increasing (the points whose velocity correction the sweep leaves to the model).
  [[nodiscard]] std::vector<int> ghost_point_list() const;

  /// 1 for the points this rank owns (the lowest part whose own elements hold the point): each point of the
  /// mesh is owned by exactly one rank, which counts it in the energies.
  [[nodiscard]] const std::vector<std::uint8_t>& owned_points() const { return owned_; }
  /// 1 for the points on no own element of this rank (their state is copied from the owner).
  [[nodiscard]] const std::vector<std::uint8_t>& ghost_points() const { return ghost_; }
  [[nodiscard]] std::size_t n_ghost_points() const { return n_ghosts_; }
  /// Doubles this rank sends per exchanged array (2 per point sent).
  [[nodiscard]] std::size_t doubles_sent_per_array() const;
  [[nodiscard]] int n_peers() const { return static_cast<int>(peers_.size()); }

 private:
  struct Peer {
    int rank = 0;
    std::vector<int> send_points;     ///< local points whose state goes to the peer (the peer's ghosts)
    std::vector<int> receive_points;  ///< local ghost points the peer owns
  };
  const Communicator& ranks_;
  std::vector<Peer> peers_;
  std::vector<std::uint8_t> owned_, ghost_;
  std::size_t n_ghosts_ = 0;
  mutable std::vector<std::vector<double>> send_buffers_, receive_buffers_;
  mutable std::vector<Communicator::Message> send_messages_, receive_messages_;
};

}  // namespace cosim::sem
