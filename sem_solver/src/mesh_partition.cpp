#include "cosim/sem/mesh_partition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>

#include "cosim/common/communicator.hpp"
#include "cosim/common/error.hpp"

#ifdef COSIM_HAVE_METIS
#include <metis.h>
#endif

namespace cosim::sem {

namespace {

/// Elements of each vertex (compressed rows, elements increasing).
struct VertexElements {
  std::vector<int> offset, element;
  explicit VertexElements(const QuadMesh& mesh) {
    offset.assign(static_cast<std::size_t>(mesh.n_vertices()) + 1, 0);
    for (const auto& quad : mesh.elements) {
      for (const int v : quad) ++offset[static_cast<std::size_t>(v) + 1];
    }
    std::partial_sum(offset.begin(), offset.end(), offset.begin());
    element.resize(static_cast<std::size_t>(offset.back()));
    std::vector<int> next(offset.begin(), offset.end() - 1);
    for (int e = 0; e < mesh.n_elements(); ++e) {
      for (const int v : mesh.elements[static_cast<std::size_t>(e)]) element[static_cast<std::size_t>(next[static_cast<std::size_t>(v)]++)] = e;
    }
  }
  template <class F>
  void for_each(int vertex, F&& f) const {
    for (int k = offset[static_cast<std::size_t>(vertex)]; k < offset[static_cast<std::size_t>(vertex) + 1]; ++k) {
      f(element[static_cast<std::size_t>(k)]);
    }
  }
};

std::array<double, 4> element_box(const QuadMesh& mesh, int e) {
  std::array<double, 4> box{std::numeric_limits<double>::max(), std::numeric_limits<double>::lowest(),
                            std::numeric_limits<double>::max(), std::numeric_limits<double>::lowest()};
  auto grow = [&](const std::array<double, 2>& p) {
    box[0] = std::min(box[0], p[0]);
    box[1] = std::max(box[1], p[0]);
    box[2] = std::min(box[2], p[1]);
    box[3] = std::max(box[3], p[1]);
  };
  for (const int v : mesh.elements[static_cast<std::size_t>(e)]) grow(mesh.vertices[static_cast<std::size_t>(v)]);
  if (mesh.is_curved()) {
    for (const auto& p : mesh.curved_nodes[static_cast<std::size_t>(e)]) grow(p);
  }
  return box;
}

}  // namespace

namespace {

#ifdef COSIM_HAVE_METIS
/// The blocks' parts from METIS (k-way, on the graph of blocks that share a vertex, weighted by their elements).
std::vector<int> graph_partition(const QuadMesh& mesh, int n_parts, int block_elements, int n_blocks) {
  std::vector<std::vector<int>> blocks_of_vertex(static_cast<std::size_t>(mesh.n_vertices()));
  for (int e = 0; e < mesh.n_elements(); ++e) {
    for (const int v : mesh.elements[static_cast<std::size_t>(e)]) {
      auto& list = blocks_of_vertex[static_cast<std::size_t>(v)];
      const int b = e / block_elements;
      if (list.empty() || list.back() != b) list.push_back(b);
    }
  }
  std::vector<std::vector<idx_t>> neighbours(static_cast<std::size_t>(n_blocks));
  for (const auto& list : blocks_of_vertex) {
    for (const int a : list) {
      for (const int b : list) {
        if (a != b) neighbours[static_cast<std::size_t>(a)].push_back(b);
      }
    }
  }
  std::vector<idx_t> offsets(1, 0), adjacency, weights;
  for (int b = 0; b < n_blocks; ++b) {
    auto& list = neighbours[static_cast<std::size_t>(b)];
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
    adjacency.insert(adjacency.end(), list.begin(), list.end());
    offsets.push_back(static_cast<idx_t>(adjacency.size()));
    weights.push_back(static_cast<idx_t>(std::min(block_elements, mesh.n_elements() - b * block_elements)));
  }
  idx_t n_vertices = n_blocks, n_constraints = 1, parts = n_parts, cut = 0;
  idx_t options[METIS_NOPTIONS];
  METIS_SetDefaultOptions(options);
  options[METIS_OPTION_SEED] = 1;  // the same partition on every rank and every run
  options[METIS_OPTION_NUMBERING] = 0;
  std::vector<idx_t> block_part(static_cast<std::size_t>(n_blocks), 0);
  const int status = METIS_PartGraphKway(&n_vertices, &n_constraints, offsets.data(), adjacency.data(), weights.data(),
                                         nullptr, nullptr, &parts, nullptr, nullptr, options, &cut, block_part.data());
  require(status == METIS_OK, "METIS_PartGraphKway failed (status " + std::to_string(status) + ") on the SEM mesh's " +
                                  std::to_string(n_blocks) + " element blocks for " + std::to_string(n_parts) + " ranks");
  return {block_part.begin(), block_part.end()};
}
#endif

}  // namespace

std::vector<int> partition_elements(const QuadMesh& mesh, int n_parts, int block_elements,
                                    const std::vector<std::array<double, 2>>& keep_together, PartitionMethod method) {
  const int n = mesh.n_elements();
  require(n_parts >= 1 && block_elements >= 1, "partition_elements: need at least one part and one element per block");
  const int n_blocks = (n + block_elements - 1) / block_elements;
  require(n_blocks >= n_parts, "the SEM mesh has " + std::to_string(n) + " elements (" + std::to_string(n_blocks) +
                                   " blocks of " + std::to_string(block_elements) + "), too few for " +
                                   std::to_string(n_parts) + " ranks: run on fewer ranks");
  // Contiguous ranges of blocks, balanced by element count: a block goes to the part its middle element falls in
  // when the elements are cut into n_parts equal ranges (each cut within half a block of the ideal one).
  std::vector<int> block_part(static_cast<std::size_t>(n_blocks));
  for (int b = 0; b < n_blocks; ++b) {
    const long long middle = 2LL * b * block_elements + std::min(block_elements, n - b * block_elements);  // ×2
    block_part[static_cast<std::size_t>(b)] =
        std::min(n_parts - 1, static_cast<int>(middle * n_parts / (2LL * n)));
  }
  if (method == PartitionMethod::graph && n_parts > 1) {
#ifdef COSIM_HAVE_METIS
    block_part = graph_partition(mesh, n_parts, block_elements, n_blocks);
#else
    throw Error("partition_elements: this build has no METIS (configure with COSIM_MPI=ON and libmetis-dev)");
#endif
  }
  // The elements around each source point and their vertex neighbours: the blocks from the first to the last of
  // them go to the part of the first.
  if (!keep_together.empty()) {
    const VertexElements adjacency(mesh);
    double size = 0.0;
    for (int e = 0; e < n; ++e) {
      const auto box = element_box(mesh, e);
      size = std::max({size, box[1] - box[0], box[3] - box[2]});
    }
    const double tolerance = 1e-9 * std::max(size, 1.0);
    for (const auto& point : keep_together) {
      int first = n, last = -1;
      for (int h = 0; h < n; ++h) {
        const auto box = element_box(mesh, h);
        if (point[0] < box[0] - tolerance || point[0] > box[1] + tolerance || point[1] < box[2] - tolerance ||
            point[1] > box[3] + tolerance) {
          continue;
        }
        for (const int v : mesh.elements[static_cast<std::size_t>(h)]) {
          adjacency.for_each(v, [&](int e) {
            first = std::min(first, e);
            last = std::max(last, e);
          });
        }
      }
      if (last < 0) continue;  // outside the mesh: the model's own check says so
      const int target = block_part[static_cast<std::size_t>(first / block_elements)];
      for (int b = first / block_elements; b <= last / block_elements; ++b) block_part[static_cast<std::size_t>(b)] = target;
    }
  }
  std::vector<int> part(static_cast<std::size_t>(n));
  std::vector<int> count(static_cast<std::size_t>(n_parts), 0);
  for (int e = 0; e < n; ++e) {
    part[static_cast<std::size_t>(e)] = block_part[static_cast<std::size_t>(e / block_elements)];
    ++count[static_cast<std::size_t>(part[static_cast<std::size_t>(e)])];
  }
  for (int p = 0; p < n_parts; ++p) {
    require(count[static_cast<std::size_t>(p)] > 0,
            "the SEM mesh's partition left rank " + std::to_string(p) + " without elements (" + std::to_string(n) +
                " elements on " + std::to_string(n_parts) + " ranks; the source's elements stay on one rank): run on "
                "fewer ranks");
  }
  return part;
}

int MeshPart::n_own() const { return static_cast<int>(std::count(own.begin(), own.end(), std::uint8_t{1})); }

MeshPart extract_part(const QuadMesh& mesh, const std::vector<int>& part_of_element, int part, int block_elements) {
  require(part_of_element.size() == static_cast<std::size_t>(mesh.n_elements()),
          "extract_part: one part per element expected");
  require(block_elements >= 1, "extract_part: at least one element per block");
  std::vector<std::uint8_t> touches_own(static_cast<std::size_t>(mesh.n_vertices()), 0);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    if (part_of_element[static_cast<std::size_t>(e)] != part) continue;
    for (const int v : mesh.elements[static_cast<std::size_t>(e)]) touches_own[static_cast<std::size_t>(v)] = 1;
  }
  MeshPart out;
  std::vector<int> local_element(static_cast<std::size_t>(mesh.n_elements()), -1);
  std::vector<int> local_vertex(static_cast<std::size_t>(mesh.n_vertices()), -1);
  // The halo: the whole blocks holding an element that shares a vertex with an own element.
  const int n_blocks = (mesh.n_elements() + block_elements - 1) / block_elements;
  std::vector<std::uint8_t> halo_block(static_cast<std::size_t>(n_blocks), 0);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto& quad = mesh.elements[static_cast<std::size_t>(e)];
    if (part_of_element[static_cast<std::size_t>(e)] != part &&
        std::any_of(quad.begin(), quad.end(), [&](int v) { return touches_own[static_cast<std::size_t>(v)] != 0; })) {
      halo_block[static_cast<std::size_t>(e / block_elements)] = 1;
    }
  }
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto& quad = mesh.elements[static_cast<std::size_t>(e)];
    const bool own = part_of_element[static_cast<std::size_t>(e)] == part;
    const bool halo = !own && halo_block[static_cast<std::size_t>(e / block_elements)] != 0;
    if (!own && !halo) continue;
    local_element[static_cast<std::size_t>(e)] = static_cast<int>(out.global_element.size());
    out.global_element.push_back(e);
    out.own.push_back(own ? 1 : 0);
    for (const int v : quad) local_vertex[static_cast<std::size_t>(v)] = 0;
  }
  for (int v = 0; v < mesh.n_vertices(); ++v) {  // increasing global order
    if (local_vertex[static_cast<std::size_t>(v)] < 0) continue;
    local_vertex[static_cast<std::size_t>(v)] = static_cast<int>(out.global_vertex.size());
    out.global_vertex.push_back(v);
    out.mesh.vertices.push_back(mesh.vertices[static_cast<std::size_t>(v)]);
  }
  for (const int e : out.global_element) {
    std::array<int, 4> quad{};
    for (std::size_t k = 0; k < 4; ++k) {
      quad[k] = local_vertex[static_cast<std::size_t>(mesh.elements[static_cast<std::size_t>(e)][k])];
    }
    out.mesh.elements.push_back(quad);
    if (mesh.is_curved()) out.mesh.curved_nodes.push_back(mesh.curved_nodes[static_cast<std::size_t>(e)]);
  }
  for (const BoundaryEdge& edge : mesh.boundary_edges) {
    const int e = local_element[static_cast<std::size_t>(edge.element)];
    if (e >= 0) out.mesh.boundary_edges.push_back({e, edge.local_edge, edge.tag});
  }
  return out;
}

namespace {

/// The key of local point (i, j) of local element e (see the header).
PointKey point_key(const SpectralMesh& mesh, const MeshPart& part, int e, int i, int j) {
  const int n = mesh.degree();
  const auto& quad = mesh.quad_mesh().elements[static_cast<std::size_t>(e)];
  auto vertex = [&](int k) -> std::int64_t { return part.global_vertex[static_cast<std::size_t>(quad[static_cast<std::size_t>(k)])]; };
  const bool left = i == 0, right = i == n, bottom = j == 0, top = j == n;
  if ((left || right) && (bottom || top)) {
    const int k = bottom ? (left ? 0 : 1) : (right ? 2 : 3);
    return {0, vertex(k), 0};
  }
  // Inside an edge: from vertex `from` to vertex `to` at position s (1..N−1).
  auto edge = [&](int from, int to, int s) -> PointKey {
    std::int64_t a = vertex(from), b = vertex(to);
    if (a > b) {
      std::swap(a, b);
      s = n - s;
    }
    return {1, a, b * (n + 1) + s};
  };
  if (bottom) return edge(0, 1, i);
  if (right) return edge(1, 2, j);
  if (top) return edge(3, 2, i);
  if (left) return edge(0, 3, j);
  return {2, part.global_element[static_cast<std::size_t>(e)], j * (n + 1) + i};
}

}  // namespace

HaloExchange::HaloExchange(const SpectralMesh& mesh, const MeshPart& part, const QuadMesh& global_mesh,
                           const std::vector<int>& part_of_element, const Communicator& ranks)
    : ranks_(ranks) {
  const int n = mesh.degree();
  const int np = n + 1;
  const auto n_points = static_cast<std::size_t>(mesh.n_points());
  const VertexElements adjacency(global_mesh);
  // Per point: its key, the lowest part among the elements holding it (its owner), on an own element or not.
  std::vector<PointKey> key(n_points);
  std::vector<int> owner(n_points, -1);
  std::vector<std::uint8_t> on_own(n_points, 0);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    for (int j = 0; j < np; ++j) {
      for (int i = 0; i < np; ++i) {
        const auto g = static_cast<std::size_t>(mesh.global_index(e, i, j));
        if (part.own[static_cast<std::size_t>(e)] != 0) on_own[g] = 1;
        if (owner[g] >= 0) continue;
        const PointKey k = point_key(mesh, part, e, i, j);
        key[g] = k;
        int lowest = std::numeric_limits<int>::max();
        if (k[0] == 0) {
          adjacency.for_each(static_cast<int>(k[1]), [&](int ge) {
            lowest = std::min(lowest, part_of_element[static_cast<std::size_t>(ge)]);
          });
        } else if (k[0] == 1) {
          const auto b = static_cast<int>(k[2] / np);
          adjacency.for_each(static_cast<int>(k[1]), [&](int ge) {
            const auto& quad = global_mesh.elements[static_cast<std::size_t>(ge)];
            if (std::find(quad.begin(), quad.end(), b) != quad.end()) {
              lowest = std::min(lowest, part_of_element[static_cast<std::size_t>(ge)]);
            }
          });
        } else {
          lowest = part_of_element[static_cast<std::size_t>(k[1])];
        }
        owner[g] = lowest;
      }
    }
  }
  const int rank = ranks.rank();
  const int size = ranks.size();
  owned_.assign(n_points, 0);
  ghost_.assign(n_points, 0);
  std::vector<std::vector<std::pair<PointKey, int>>> requests(static_cast<std::size_t>(size));
  for (std::size_t g = 0; g < n_points; ++g) {
    owned_[g] = owner[g] == rank ? 1 : 0;
    if (on_own[g] != 0) continue;
    ghost_[g] = 1;
    ++n_ghosts_;
    require(owner[g] != rank, "HaloExchange: a ghost point owned by its own rank");
    requests[static_cast<std::size_t>(owner[g])].emplace_back(key[g], static_cast<int>(g));
  }
  // Who asks whom for how many points (a size × size table on every rank; set-up only).
  std::vector<std::int64_t> counts(static_cast<std::size_t>(size));
  for (int q = 0; q < size; ++q) counts[static_cast<std::size_t>(q)] = static_cast<std::int64_t>(requests[static_cast<std::size_t>(q)].size());
  const std::vector<std::int64_t> table = ranks.all_gather(counts);  // table[r * size + q]: r asks q
  // The keys: each rank sends its requests (sorted by key) to the owners.
  std::vector<std::vector<std::int64_t>> send_keys, receive_keys;
  std::vector<Communicator::Message> sends, receives;
  std::vector<int> asked_by;
  for (int q = 0; q < size; ++q) {
    auto& list = requests[static_cast<std::size_t>(q)];
    std::sort(list.begin(), list.end());
    if (!list.empty()) {
      Peer peer;
      peer.rank = q;
      std::vector<std::int64_t> flat;
      for (const auto& [k, g] : list) {
        flat.insert(flat.end(), k.begin(), k.end());
        peer.receive_points.push_back(g);
      }
      peers_.push_back(std::move(peer));
      send_keys.push_back(std::move(flat));
    }
    const std::int64_t asked = table[static_cast<std::size_t>(q) * size + rank];
    if (asked > 0) {
      asked_by.push_back(q);
      receive_keys.emplace_back(static_cast<std::size_t>(3 * asked));
    }
  }
  for (std::size_t k = 0; k < send_keys.size(); ++k) {
    sends.push_back({peers_[k].rank, send_keys[k].data(), send_keys[k].size()});
  }
  for (std::size_t k = 0; k < asked_by.size(); ++k) {
    receives.push_back({asked_by[k], receive_keys[k].data(), receive_keys[k].size()});
  }
  ranks.exchange_int64(sends, receives);
  // The keys of this rank's points on own elements, to answer the requests.
  std::vector<std::pair<PointKey, int>> mine;
  for (std::size_t g = 0; g < n_points; ++g) {
    if (on_own[g] != 0) mine.emplace_back(key[g], static_cast<int>(g));
  }
  std::sort(mine.begin(), mine.end());
  for (std::size_t k = 0; k < asked_by.size(); ++k) {
    const int q = asked_by[k];
    auto it = std::find_if(peers_.begin(), peers_.end(), [q](const Peer& p) { return p.rank == q; });
    if (it == peers_.end()) {
      Peer peer;
      peer.rank = q;
      peers_.push_back(std::move(peer));
      it = peers_.end() - 1;
    }
    const auto& flat = receive_keys[k];
    for (std::size_t m = 0; m < flat.size(); m += 3) {
      const PointKey wanted{flat[m], flat[m + 1], flat[m + 2]};
      const auto found = std::lower_bound(mine.begin(), mine.end(), std::make_pair(wanted, -1));
      require(found != mine.end() && found->first == wanted,
              "HaloExchange: rank " + std::to_string(q) + " asks rank " + std::to_string(rank) +
                  " for a GLL point it does not hold (the two ranks disagree on the partition): key (" +
                  std::to_string(wanted[0]) + ", " + std::to_string(wanted[1]) + ", " + std::to_string(wanted[2]) + ")");
      it->send_points.push_back(found->second);
    }
  }
  std::sort(peers_.begin(), peers_.end(), [](const Peer& a, const Peer& b) { return a.rank < b.rank; });
  send_buffers_.resize(peers_.size());
  receive_buffers_.resize(peers_.size());
}

std::vector<int> HaloExchange::ghost_point_list() const {
  std::vector<int> points;
  for (std::size_t g = 0; g < ghost_.size(); ++g) {
    if (ghost_[g] != 0) points.push_back(static_cast<int>(g));
  }
  return points;
}

std::size_t HaloExchange::doubles_sent_per_array() const {
  std::size_t total = 0;
  for (const Peer& peer : peers_) total += 2 * peer.send_points.size();
  return total;
}

void HaloExchange::exchange(const std::vector<double*>& arrays) const {
  if (peers_.empty()) return;
  // Every step: the message lists and buffers are members, reused (no allocation after the first call).
  std::vector<Communicator::Message>& sends = send_messages_;
  std::vector<Communicator::Message>& receives = receive_messages_;
  sends.clear();
  receives.clear();
  const std::size_t width = 2 * arrays.size();
  for (std::size_t k = 0; k < peers_.size(); ++k) {
    const Peer& peer = peers_[k];
    auto& out = send_buffers_[k];
    out.resize(width * peer.send_points.size());
    std::size_t m = 0;
    for (const int g : peer.send_points) {
      for (const double* array : arrays) {
        out[m++] = array[2 * static_cast<std::size_t>(g)];
        out[m++] = array[2 * static_cast<std::size_t>(g) + 1];
      }
    }
    receive_buffers_[k].resize(width * peer.receive_points.size());
    if (!out.empty()) sends.push_back({peer.rank, out.data(), out.size()});
    if (!receive_buffers_[k].empty()) receives.push_back({peer.rank, receive_buffers_[k].data(), receive_buffers_[k].size()});
  }
  ranks_.exchange(sends, receives);
  for (std::size_t k = 0; k < peers_.size(); ++k) {
    const auto& in = receive_buffers_[k];
    std::size_t m = 0;
    for (const int g : peers_[k].receive_points) {
      for (double* array : arrays) {
        array[2 * static_cast<std::size_t>(g)] = in[m++];
        array[2 * static_cast<std::size_t>(g) + 1] = in[m++];
      }
    }
  }
}

}  // namespace cosim::sem
