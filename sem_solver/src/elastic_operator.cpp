#include "cosim/sem/elastic_operator.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <unordered_map>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "cosim/common/error.hpp"
#include "cosim/common/openmp.hpp"
#include "cosim/sem/kernels/stiffness_kernel.hpp"

namespace cosim::sem {

using SweepFn = kernels::LogEntry* (*)(const kernels::SweepLayout&, const kernels::SweepState&, int, int);

/// The sweep kernels of one degree.
struct kernels::SweepKernels {
  SweepFn stiffness;
  SweepFn acceleration;
  SweepFn step;
};

/// One contiguous range of blocks per thread (elastic_operator.hpp): range t introduces the points
/// [lower[t], lower[t + 1]) and shares with range t − 1 the points boundary[t] (sorted, with the kDeferred
/// flag), all introduced by range t − 1; its contributions to them go to logs[t] during the sweep.
struct ElasticOperator::Partition {
  int n_threads = 1;
  std::vector<int> block_begin;                      // n_threads + 1
  std::vector<std::uint32_t> lower;                  // n_threads
  std::vector<int> log_blocks_end;                   // n_threads: blocks of range t before this one log
  std::vector<int> tail_begin;                       // n_threads: first block of range t touching boundary[t + 1]
  std::vector<std::vector<std::uint32_t>> boundary;  // n_threads (boundary[0] empty)
  mutable std::vector<std::vector<kernels::LogEntry>> logs;
  mutable std::vector<kernels::LogEntry*> log_end;   // n_threads: end of each range's log after the sweep
  // Point-to-point synchronisation of one sweep (sweep number `epoch`): range t's pre-pass is done, its sweep
  // is done. Range t − 1 waits for the first before its tail blocks, range t for the second before its replay.
  std::unique_ptr<std::atomic<std::uint64_t>[]> prepass_done, sweep_done;
};

namespace {

using kernels::kBlockElements;
using kernels::kDeferred;
using kernels::kGeneralPerPoint;
using kernels::kLanes;
using kernels::kLastTouch;
using kernels::kPointMask;
using kernels::kRectHeader;
using kernels::kRectPerPoint;
using kernels::SweepMode;

template <int N>
const kernels::SweepKernels* kernels_of_degree() {
  static const kernels::SweepKernels table{&kernels::sweep_blocks<N, SweepMode::stiffness>,
                                              &kernels::sweep_blocks<N, SweepMode::acceleration>,
                                              &kernels::sweep_blocks<N, SweepMode::step>};
  return &table;
}

const kernels::SweepKernels* select_kernels(int degree) {
  switch (degree) {
    case 1: return kernels_of_degree<1>();
    case 2: return kernels_of_degree<2>();
    case 3: return kernels_of_degree<3>();
    case 4: return kernels_of_degree<4>();
    case 5: return kernels_of_degree<5>();
    case 6: return kernels_of_degree<6>();
    case 7: return kernels_of_degree<7>();
    case 8: return kernels_of_degree<8>();
    case 9: return kernels_of_degree<9>();
    case 10: return kernels_of_degree<10>();
    default: break;
  }
  throw Error("ElasticOperator: no stiffness kernel for degree " + std::to_string(degree));
}

void check_material(const Material& m, int element) {
  // `if` first: this runs for every GLL point, the message is only formatted on failure.
  if (m.density > 0.0 && m.mu > 0.0 && m.lambda + m.mu > 0.0 && std::isfinite(m.lambda) && std::isfinite(m.mu)) return;
  throw Error("ElasticOperator: invalid material in element " + std::to_string(element) + " (density " +
              std::to_string(m.density) + ", lambda " + std::to_string(m.lambda) + ", mu " + std::to_string(m.mu) +
              "); build it with Material::from_young_poisson");
}

/// What the operator needs at one element point.
struct PointData {
  GeometricFactors geometry;
  double rho = 0.0, lambda = 0.0, mu = 0.0, vp = 0.0;
  double alpha = 1.0;  ///< the element's own side's weight at the point
};

}  // namespace

ElasticOperator::ElasticOperator(const SpectralMesh& mesh, const std::vector<Material>& element_materials,
                                 const OperatorOptions& options) {
  require(element_materials.size() == static_cast<std::size_t>(mesh.n_elements()),
          "ElasticOperator: got " + std::to_string(element_materials.size()) + " element materials for a mesh of " +
              std::to_string(mesh.n_elements()) + " elements");
  build(mesh, [&](int e, int) { return element_materials[e]; }, options);
}

ElasticOperator::ElasticOperator(const SpectralMesh& mesh, const MaterialField& material_at,
                                 const OperatorOptions& options) {
  require(static_cast<bool>(material_at), "ElasticOperator: empty material function");
  const int npe = mesh.points_per_element();
  build(
      mesh,
      [&](int e, int q) {
        const int g = mesh.ibool()[static_cast<std::size_t>(e) * npe + q];
        return material_at(mesh.x()[g], mesh.z()[g]);
      },
      options);
}

ElasticOperator::ElasticOperator(const SpectralMesh& mesh, const ElementPointMaterial& material,
                                 const OperatorOptions& options) {
  require(static_cast<bool>(material), "ElasticOperator: empty material function");
  build(mesh, material, options);
}

ElasticOperator::ElasticOperator(const SpectralMesh& mesh, const Material& material, const OperatorOptions& options) {
  build(mesh, [&](int, int) { return material; }, options);
}

ElasticOperator::~ElasticOperator() = default;

int ElasticOperator::block_elements() { return kBlockElements; }

void ElasticOperator::build(const SpectralMesh& mesh, const PointMaterial& material, const OperatorOptions& options) {
  degree_ = mesh.degree();
  n_points_ = mesh.n_points();
  n_elements_ = mesh.n_elements();
  derivative_ = mesh.basis().derivative;
  kernels_ = select_kernels(degree_);
  if (options.min_elements_per_thread > 0) min_elements_per_thread_ = options.min_elements_per_thread;
  require(static_cast<std::uint32_t>(n_points_) <= kPointMask,
          "ElasticOperator: " + std::to_string(n_points_) + " GLL points; at most 2^30 - 1 are supported");
  const int n = degree_;
  const int np = n + 1;
  const int npe = np * np;
  const auto& ibool = mesh.ibool();
  const auto& w = mesh.basis().weights;

  // ---- α per global point (the integrands use each element's own side, element_data below) ----
  // A partition of unity with a constant band value jumps at the band's edges (1 → α outside it, α → 0 or 1
  // past its inner edge), and GLL points lie on those edges. Each element integrates its own side's α, the
  // limit of α at the point from inside the element: an element outside the band keeps α = 1 on its edge
  // points while its neighbour in the band takes the band's value. (Evaluated once per global point, the weight
  // of such a point would be the band's value in both elements: a line of missing mass and stiffness along the
  // band's edge, which reflects waves.) The limit is extrapolated from two points a fraction ε and 2ε of the
  // way towards the element's centre, 2 α(ε) − α(2ε) (ε = 1e-4): exact (to round-off) for α constant or linear on the
  // element's side, so a continuous α (a ramp inside the band, a smooth test weight) gets the same weight at
  // the point as before. Interior points take α at the point: a jump through the inside of an element (the
  // patch SEM's Γ1 on the midline of its 8 m elements) is not resolved by this.
  auto checked = [](double a, double x, double z) {
    if (!(a > 0.0 && a <= 1.0)) {
      throw Error("ElasticOperator: the weight alpha(" + std::to_string(x) + ", " + std::to_string(z) + ") = " +
                  std::to_string(a) + " is outside (0, 1]");
    }
    return a;
  };
  alpha_.assign(n_points_, 1.0);
  if (options.weight) {
    for (int g = 0; g < n_points_; ++g) alpha_[g] = checked(options.weight(mesh.x()[g], mesh.z()[g]), mesh.x()[g], mesh.z()[g]);
  }
  // Everything the operator needs at the points of element e (geometry recomputed by the mesh, materials, α).
  std::vector<GeometricFactors> geometry(static_cast<std::size_t>(npe));
  auto element_data = [&](int e, PointData* out) {
    mesh.geometric_factors(e, geometry.data());
    for (int q = 0; q < npe; ++q) {
      const Material m = material(e, q);
      check_material(m, e);
      PointData& d = out[q];
      d.geometry = geometry[static_cast<std::size_t>(q)];
      d.rho = m.density;
      d.lambda = m.lambda;
      d.mu = m.mu;
      d.vp = std::sqrt((m.lambda + 2.0 * m.mu) / m.density);
      d.alpha = 1.0;
    }
    if (!options.weight) return;
    // ε: the two points are 1e-4 and 2e-4 of the distance to the element's centre inside the element (with α
    // linear on each element's side any ε < ½ gives the exact limit; 1e-4 h/2 stays far above the round-off and the
    // 1e-9 × patch-size tolerance of sem::patch_weight, and far below the distance of a GLL point to a jump inside
    // an element).
    constexpr double kInwards = 1e-4;
    double xc = 0.0, zc = 0.0;
    for (int q = 0; q < npe; ++q) {
      xc += mesh.x()[ibool[static_cast<std::size_t>(e) * npe + q]];
      zc += mesh.z()[ibool[static_cast<std::size_t>(e) * npe + q]];
    }
    xc /= npe;
    zc /= npe;
    for (int j = 0; j < np; ++j) {
      for (int i = 0; i < np; ++i) {
        const std::size_t eq = static_cast<std::size_t>(e) * npe + static_cast<std::size_t>(j * np + i);
        const int g = ibool[eq];
        PointData& d = out[j * np + i];
        if (i > 0 && i < n && j > 0 && j < n) {
          d.alpha = alpha_[g];
          continue;
        }
        const double dx = xc - mesh.x()[g], dz = zc - mesh.z()[g];
        const double x1 = mesh.x()[g] + kInwards * dx, z1 = mesh.z()[g] + kInwards * dz;
        const double x2 = mesh.x()[g] + 2.0 * kInwards * dx, z2 = mesh.z()[g] + 2.0 * kInwards * dz;
        const double a1 = checked(options.weight(x1, z1), x1, z1);
        const double a2 = checked(options.weight(x2, z2), x2, z2);
        d.alpha = checked(2.0 * a1 - a2, mesh.x()[g], mesh.z()[g]);
      }
    }
  };

  // ---- one pass over the blocks of consecutive elements: lumped mass, CFL, batches and coefficients ----
  const int n_blk = (n_elements_ + kBlockElements - 1) / kBlockElements;
  mass_.assign(n_points_, 0.0);
  min_spacing_over_vp_ = std::numeric_limits<double>::max();
  batches_.clear();
  coef_.clear();
  energy_weight_.clear();
  require(options.own_elements.empty() || options.own_elements.size() == static_cast<std::size_t>(n_elements_),
          "ElasticOperator: own_elements needs one flag per element");
  lane_index_.clear();
  block_batches_.assign(1, 0);
  block_points_.assign(static_cast<std::size_t>(n_blk) + 1, 0);
  std::vector<PointData> block_data(static_cast<std::size_t>(kBlockElements) * npe);
  std::unordered_map<std::size_t, std::vector<std::size_t>> dedup;
  int next_point = 0;  // the first point not yet touched by the sweep (first-encounter numbering)
  // Batch of `lanes` elements (block-local indices `local`) of one kind.
  auto add_batch = [&](int block_first, const int* local, int lanes, bool general) {
    Batch bt;
    bt.n_lanes = lanes;
    bt.general = general ? 1 : 0;
    bt.coef_offset = coef_.size();
    bt.ibool_offset = lane_index_.size();
    for (int q = 0; q < npe; ++q) {
      for (int l = 0; l < kLanes; ++l) {
        const int e = block_first + local[l < lanes ? l : 0];
        lane_index_.push_back(static_cast<std::uint32_t>(ibool[static_cast<std::size_t>(e) * npe + q]));
      }
    }
    // value(d): a coefficient of one lane from its point data (padded lanes get 0, so they produce no force).
    auto push = [&](int q, auto&& value) {
      for (int l = 0; l < kLanes; ++l) {
        coef_.push_back(l < lanes ? value(block_data[static_cast<std::size_t>(local[l]) * npe + q]) : 0.0);
      }
    };
    if (!general) {
      push(0, [](const PointData& d) { return d.geometry.xi_x; });
      push(0, [](const PointData& d) { return d.geometry.eta_z; });
    }
    for (int q = 0; q < npe; ++q) {
      auto scale = [](const PointData& d) { return d.alpha * d.geometry.jacobian_weight; };
      if (general) {
        push(q, [](const PointData& d) { return d.geometry.xi_x; });
        push(q, [](const PointData& d) { return d.geometry.xi_z; });
        push(q, [](const PointData& d) { return d.geometry.eta_x; });
        push(q, [](const PointData& d) { return d.geometry.eta_z; });
      }
      push(q, [&](const PointData& d) { return scale(d) * (d.lambda + 2.0 * d.mu); });
      push(q, [&](const PointData& d) { return scale(d) * d.lambda; });
      push(q, [&](const PointData& d) { return scale(d) * d.mu; });
    }
    // Coefficient blocks bitwise equal to a stored one are stored once: equal rectangles of one material (the
    // whole Lamb box; QuadMesh::map takes the derivatives from the vertices' offsets, so equal elements get equal
    // bits wherever they are). This cuts the memory traffic of the kernel. Sharing only exact copies, rather than
    // blocks within a tolerance of the first one stored, makes each element's coefficients a function of that
    // element alone, whatever other elements the operator holds: an MPI rank's part of the mesh computes bitwise
    // what the whole mesh does (mesh_partition.hpp). The hash rounds to 36 mantissa bits only to pick a bucket.
    const std::size_t len = coef_.size() - bt.coef_offset;
    std::size_t hash = len;
    for (std::size_t k = bt.coef_offset; k < coef_.size(); ++k) {
      std::uint64_t bits = 0;
      std::memcpy(&bits, &coef_[k], sizeof(bits));
      bits = (bits + (std::uint64_t{1} << 15)) & ~((std::uint64_t{1} << 16) - 1);
      hash = hash * 1000003u ^ std::hash<std::uint64_t>{}(bits);
    }
    auto& candidates = dedup[hash];
    bool shared = false;
    for (const std::size_t off : candidates) {
      if (std::memcmp(&coef_[off], &coef_[bt.coef_offset], len * sizeof(double)) == 0) {
        coef_.resize(bt.coef_offset);
        bt.coef_offset = off;
        shared = true;
        break;
      }
    }
    if (!shared) candidates.push_back(bt.coef_offset);
    if (!options.own_elements.empty()) {
      for (int l = 0; l < kLanes; ++l) {
        const bool own = l < lanes && options.own_elements[static_cast<std::size_t>(block_first + local[l])] != 0;
        energy_weight_.push_back(own ? 1.0 : 0.0);
      }
    }
    batches_.push_back(bt);
  };
  std::vector<int> rect, general;
  for (int b = 0; b < n_blk; ++b) {
    const int first = b * kBlockElements;
    const int last = std::min(n_elements_, first + kBlockElements);
    block_points_[static_cast<std::size_t>(b)] = static_cast<std::uint32_t>(next_point);
    rect.clear();
    general.clear();
    for (int e = first; e < last; ++e) {
      PointData* data = block_data.data() + static_cast<std::size_t>(e - first) * npe;
      element_data(e, data);
      double vp_max = 0.0;
      int n_new = 0, last_new = next_point - 1;
      for (int q = 0; q < npe; ++q) {
        const std::size_t eq = static_cast<std::size_t>(e) * npe + q;
        vp_max = std::max(vp_max, data[q].vp);
        const int g = ibool[eq];
        mass_[g] += data[q].alpha * data[q].rho * data[q].geometry.jacobian_weight;
        if (g >= next_point) {
          ++n_new;
          last_new = std::max(last_new, g);
        }
      }
      // First-encounter numbering: the points an element introduces are the next ones (in any order).
      require(last_new + 1 - next_point == n_new, "ElasticOperator: the mesh's points are not numbered in "
                                                  "first-encounter order of its elements (SpectralMesh does)");
      next_point += n_new;
      double hmin = std::numeric_limits<double>::max();
      for (int j = 0; j < np; ++j) {
        for (int i = 0; i < np; ++i) {
          const int g = mesh.global_index(e, i, j);
          if (i + 1 < np) {
            const int h = mesh.global_index(e, i + 1, j);
            hmin = std::min(hmin, std::hypot(mesh.x()[h] - mesh.x()[g], mesh.z()[h] - mesh.z()[g]));
          }
          if (j + 1 < np) {
            const int h = mesh.global_index(e, i, j + 1);
            hmin = std::min(hmin, std::hypot(mesh.x()[h] - mesh.x()[g], mesh.z()[h] - mesh.z()[g]));
          }
        }
      }
      if (options.own_elements.empty() || options.own_elements[static_cast<std::size_t>(e)] != 0) {
        min_spacing_over_vp_ = std::min(min_spacing_over_vp_, hmin / vp_max);
      }
      (mesh.is_axis_aligned(e) ? rect : general).push_back(e - first);
    }
    for (std::size_t k = 0; k < rect.size(); k += kLanes) {
      add_batch(first, rect.data() + k, static_cast<int>(std::min<std::size_t>(kLanes, rect.size() - k)), false);
    }
    for (std::size_t k = 0; k < general.size(); k += kLanes) {
      add_batch(first, general.data() + k, static_cast<int>(std::min<std::size_t>(kLanes, general.size() - k)), true);
    }
    block_batches_.push_back(static_cast<int>(batches_.size()));
  }
  block_points_[static_cast<std::size_t>(n_blk)] = static_cast<std::uint32_t>(next_point);
  require(next_point == n_points_, "ElasticOperator: the mesh has points that belong to no element");
  static_assert(kRectHeader == 2 && kRectPerPoint == 3 && kGeneralPerPoint == 7, "layout used above");
  coef_.shrink_to_fit();
  lane_index_.shrink_to_fit();
  batches_.shrink_to_fit();
  inverse_mass_.resize(n_points_);
  for (int g = 0; g < n_points_; ++g) {
    if (!(mass_[g] > 0.0)) throw Error("ElasticOperator: non-positive lumped mass at point " + std::to_string(g));
    inverse_mass_[g] = 1.0 / mass_[g];
  }
  set_deferred_points({});  // flags the last touch of every point

  // ---- Stacey damping on the requested edges ----
  damping_.assign(static_cast<std::size_t>(2) * n_points_, 0.0);
  std::vector<PointData> edge_data(static_cast<std::size_t>(npe));
  for (const auto& edge : mesh.quad_mesh().boundary_edges) {
    if (std::find(options.absorbing.begin(), options.absorbing.end(), edge.tag) == options.absorbing.end()) continue;
    const int e = edge.element;
    element_data(e, edge_data.data());
    for (int k = 0; k < np; ++k) {
      int i = 0;
      int j = 0;
      switch (edge.local_edge) {
        case 0: i = k; j = 0; break;
        case 1: i = n; j = k; break;
        case 2: i = n - k; j = n; break;
        default: i = 0; j = n - k; break;
      }
      const PointData& d = edge_data[static_cast<std::size_t>(j * np + i)];
      const GeometricFactors& f = d.geometry;
      // Jacobian entries from the inverse: x_ξ = J η_z, z_ξ = −J η_x, x_η = −J ξ_z, z_η = J ξ_x.
      const double jac = f.jacobian;
      double tx = 0.0;
      double tz = 0.0;  // tangent along the counter-clockwise traversal, per unit reference coordinate
      switch (edge.local_edge) {
        case 0: tx = jac * f.eta_z; tz = -jac * f.eta_x; break;
        case 1: tx = -jac * f.xi_z; tz = jac * f.xi_x; break;
        case 2: tx = -jac * f.eta_z; tz = jac * f.eta_x; break;
        default: tx = jac * f.xi_z; tz = -jac * f.xi_x; break;
      }
      const double ds = std::hypot(tx, tz);
      const double nx = tz / ds;  // outward normal: tangent rotated clockwise
      const double nz = -tx / ds;
      const int g = mesh.global_index(e, i, j);
      const double vs = std::sqrt(d.mu / d.rho);
      const double fw = d.alpha * d.rho * w[k] * ds;
      damping_[2 * static_cast<std::size_t>(g)] += fw * (d.vp * nx * nx + vs * nz * nz);
      damping_[2 * static_cast<std::size_t>(g) + 1] += fw * (d.vp * nz * nz + vs * nx * nx);
    }
  }
}

void ElasticOperator::set_deferred_points(const std::vector<int>& points) {
  std::vector<char> deferred(static_cast<std::size_t>(n_points_), 0);
  for (const int g : points) {
    require(g >= 0 && g < n_points_, "ElasticOperator::set_deferred_points: point " + std::to_string(g) +
                                         " is not a GLL point of the mesh");
    deferred[static_cast<std::size_t>(g)] = 1;
  }
  // The last scatter event of each point in sweep order (blocks, their batches, points p, lanes).
  std::vector<std::size_t> last(static_cast<std::size_t>(n_points_), 0);
  const int npe = (degree_ + 1) * (degree_ + 1);
  for (const Batch& batch : batches_) {
    for (int p = 0; p < npe; ++p) {
      for (int l = 0; l < batch.n_lanes; ++l) {
        const std::size_t k = batch.ibool_offset + static_cast<std::size_t>(kLanes * p + l);
        lane_index_[k] &= kPointMask;
        last[lane_index_[k]] = k;
      }
    }
    for (int p = 0; p < npe; ++p) {  // padded lanes: never the last touch
      for (int l = batch.n_lanes; l < kLanes; ++l) lane_index_[batch.ibool_offset + static_cast<std::size_t>(kLanes * p + l)] &= kPointMask;
    }
  }
  for (std::size_t g = 0; g < last.size(); ++g) {
    lane_index_[last[g]] |= kLastTouch | (deferred[g] ? kDeferred : 0u);
  }
  const std::lock_guard<std::mutex> lock(partition_mutex_);
  partitions_.clear();  // their boundary lists carry the flags
}

const ElasticOperator::Partition& ElasticOperator::partition(int n_threads) const {
  const std::lock_guard<std::mutex> lock(partition_mutex_);
  n_threads = std::max(1, n_threads);
  if (partitions_.size() <= static_cast<std::size_t>(n_threads)) partitions_.resize(static_cast<std::size_t>(n_threads) + 1);
  std::unique_ptr<Partition>& slot = partitions_[static_cast<std::size_t>(n_threads)];
  if (slot) return *slot;
  const int n_blk = n_blocks();
  const int npe = (degree_ + 1) * (degree_ + 1);
  std::vector<char> deferred(static_cast<std::size_t>(n_points_), 0);
  for (const std::uint32_t entry : lane_index_) {
    if ((entry & kLastTouch) && (entry & kDeferred)) deferred[entry & kPointMask] = 1;
  }
  auto part = std::make_unique<Partition>();
  int t_max = std::max(1, std::min(n_threads, n_elements_ / std::max(1, min_elements_per_thread_)));
  for (int n_ranges = t_max; n_ranges >= 1; --n_ranges) {
    Partition& p = *part;
    p.n_threads = n_ranges;
    p.block_begin.assign(static_cast<std::size_t>(n_ranges) + 1, 0);
    for (int t = 0; t <= n_ranges; ++t) {
      p.block_begin[static_cast<std::size_t>(t)] =
          static_cast<int>(static_cast<long long>(n_blk) * t / n_ranges);
    }
    p.lower.assign(static_cast<std::size_t>(n_ranges), 0);
    p.log_blocks_end.assign(static_cast<std::size_t>(n_ranges), 0);
    p.tail_begin.assign(static_cast<std::size_t>(n_ranges), 0);
    p.boundary.assign(static_cast<std::size_t>(n_ranges), {});
    p.logs.assign(static_cast<std::size_t>(n_ranges), {});
    p.log_end.assign(static_cast<std::size_t>(n_ranges), nullptr);
    bool valid = true;
    for (int t = 0; t < n_ranges && valid; ++t) {
      const auto ut = static_cast<std::size_t>(t);
      p.lower[ut] = block_points_[static_cast<std::size_t>(p.block_begin[ut])];
      if (t == 0) continue;
      if (p.block_begin[ut] == p.block_begin[ut + 1]) valid = false;
      const std::uint32_t previous = p.lower[ut - 1];
      std::size_t n_logged = 0;
      std::vector<std::uint32_t>& shared = p.boundary[ut];
      for (int b = p.block_begin[ut]; b < p.block_begin[ut + 1] && valid; ++b) {
        for (int bt = block_batches_[static_cast<std::size_t>(b)]; bt < block_batches_[static_cast<std::size_t>(b) + 1]; ++bt) {
          const Batch& batch = batches_[static_cast<std::size_t>(bt)];
          for (int q = 0; q < npe * kLanes; ++q) {
            if (q % kLanes >= batch.n_lanes) continue;
            const std::uint32_t g = lane_index_[batch.ibool_offset + static_cast<std::size_t>(q)] & kPointMask;
            if (g >= p.lower[ut]) continue;
            // Only the previous range's points may be shared (so that the ranges' boundary sets are disjoint).
            if (g < previous) valid = false;
            ++n_logged;
            shared.push_back(g);
            p.log_blocks_end[ut] = b + 1;
          }
        }
      }
      std::sort(shared.begin(), shared.end());
      shared.erase(std::unique(shared.begin(), shared.end()), shared.end());
      for (std::uint32_t& g : shared) g |= deferred[g] ? kDeferred : 0u;
      p.logs[ut].resize(n_logged);
    }
    if (valid) {
      // Tails: range t − 1 from its first block touching a point of boundary[t] (the last range has none).
      std::vector<char> shared(static_cast<std::size_t>(n_points_), 0);
      for (int t = 0; t < n_ranges; ++t) {
        const auto ut = static_cast<std::size_t>(t);
        p.tail_begin[ut] = p.block_begin[ut + 1];
        if (t + 1 == n_ranges) continue;
        for (const std::uint32_t entry : p.boundary[ut + 1]) shared[entry & kPointMask] = 1;
        bool found = false;
        for (int b = p.block_begin[ut]; b < p.block_begin[ut + 1] && !found; ++b) {
          for (int bt = block_batches_[static_cast<std::size_t>(b)]; bt < block_batches_[static_cast<std::size_t>(b) + 1] && !found; ++bt) {
            const Batch& batch = batches_[static_cast<std::size_t>(bt)];
            for (int q = 0; q < npe * kLanes && !found; ++q) {
              if (q % kLanes >= batch.n_lanes) continue;
              if (shared[lane_index_[batch.ibool_offset + static_cast<std::size_t>(q)] & kPointMask]) {
                p.tail_begin[ut] = b;
                found = true;
              }
            }
          }
        }
        for (const std::uint32_t entry : p.boundary[ut + 1]) shared[entry & kPointMask] = 0;
      }
      p.prepass_done = std::make_unique<std::atomic<std::uint64_t>[]>(static_cast<std::size_t>(n_ranges));
      p.sweep_done = std::make_unique<std::atomic<std::uint64_t>[]>(static_cast<std::size_t>(n_ranges));
      for (int t = 0; t < n_ranges; ++t) {
        p.prepass_done[static_cast<std::size_t>(t)].store(0);
        p.sweep_done[static_cast<std::size_t>(t)].store(0);
      }
      break;
    }
    part = std::make_unique<Partition>();
  }
  slot = std::move(part);
  return *slot;
}

int ElasticOperator::n_thread_ranges(int n_threads) const { return partition(n_threads).n_threads; }

void ElasticOperator::sweep(Mode mode, double* u, double* v, double* out, double dt, bool predict,
                            double* block_energy) const {
  const Partition& part = partition(max_threads());
  kernels::SweepLayout layout;
  layout.batches = batches_.data();
  layout.block_batches = block_batches_.data();
  layout.block_points = block_points_.data();
  layout.coef = coef_.data();
  layout.lane_index = lane_index_.data();
  layout.energy_weight = energy_weight_.empty() ? nullptr : energy_weight_.data();
  layout.derivative = derivative_.data();
  const SweepMode sweep_mode = mode == Mode::stiffness ? SweepMode::stiffness
                               : mode == Mode::acceleration ? SweepMode::acceleration
                                                            : SweepMode::step;
  const SweepFn kernel = mode == Mode::stiffness      ? kernels_->stiffness
                         : mode == Mode::acceleration ? kernels_->acceleration
                                                      : kernels_->step;
  const int n_ranges = part.n_threads;
  auto state_of = [&](int t) {
    const auto ut = static_cast<std::size_t>(t);
    kernels::SweepState s;
    s.u = u;
    s.v = v;
    s.out = out;
    s.inverse_mass = inverse_mass_.data();
    s.dt = dt;
    s.predict = predict;
    s.block_energy = block_energy;
    s.lower_point = part.lower[ut];
    s.log_blocks_end = part.log_blocks_end[ut];
    s.n_blocks = n_blocks();
    if (t + 1 < n_ranges) {
      s.skip = part.boundary[ut + 1].data();
      s.n_skip = part.boundary[ut + 1].size();
    }
    s.log = part.logs[ut].data();
    return s;
  };
  if (n_ranges == 1) {
    kernel(layout, state_of(0), 0, n_blocks());
    return;
  }
  kernels::LogEntry** ends = part.log_end.data();
  const std::uint64_t epoch = ++sweep_epoch_;
  // Waits until `flag` reaches this sweep (the other range's release), yielding the core after a short spin.
  auto wait_for = [epoch](const std::atomic<std::uint64_t>& flag) {
    for (int spins = 0; flag.load(std::memory_order_acquire) != epoch; ++spins) {
      if (spins > 2000) std::this_thread::yield();
    }
  };
#pragma omp parallel num_threads(n_ranges) default(none) \
    shared(part, layout, kernel, state_of, ends, n_ranges, sweep_mode, epoch, wait_for)
  {
#ifdef _OPENMP
    const int id = omp_get_thread_num();
    const int team = omp_get_num_threads();
#else
    const int id = 0, team = 1;
#endif
    // Pre-pass: the points range t shares with range t − 1 are touched first (predicted or zeroed).
    for (int t = id; t < n_ranges; t += team) {
      const auto ut = static_cast<std::size_t>(t);
      if (t > 0) {
        const kernels::SweepState s = state_of(t);
        for (const std::uint32_t entry : part.boundary[ut]) {
          const std::uint32_t g = entry & kPointMask;
          kernels::first_touch_range(s, sweep_mode, g, g + 1);
        }
      }
      part.prepass_done[ut].store(epoch, std::memory_order_release);
    }
    // The sweep of each range; its tail (blocks touching the next range's shared points) after their pre-pass.
    for (int t = id; t < n_ranges; t += team) {
      const auto ut = static_cast<std::size_t>(t);
      kernels::SweepState s = state_of(t);
      s.log = kernel(layout, s, part.block_begin[ut], part.tail_begin[ut]);
      if (t + 1 < n_ranges) wait_for(part.prepass_done[ut + 1]);
      ends[t] = kernel(layout, s, part.tail_begin[ut], part.block_begin[ut + 1]);
      part.sweep_done[ut].store(epoch, std::memory_order_release);
    }
    // Range t's logged contributions go to the shared points once range t − 1 has added its own.
    for (int t = id; t < n_ranges; t += team) {
      if (t == 0) continue;
      const auto ut = static_cast<std::size_t>(t);
      wait_for(part.sweep_done[ut - 1]);
      kernels::finish_range(state_of(t), sweep_mode, part.logs[ut].data(), ends[t], part.boundary[ut].data(),
                            part.boundary[ut].size());
    }
  }
}

void ElasticOperator::apply_stiffness(const double* u, double* ku, double* block_energy) const {
  sweep(Mode::stiffness, const_cast<double*>(u), nullptr, ku, 0.0, false, block_energy);
}

void ElasticOperator::apply_stiffness(const std::vector<double>& u, std::vector<double>& ku) const {
  require(u.size() == static_cast<std::size_t>(n_dofs()),
          "apply_stiffness: u has " + std::to_string(u.size()) + " entries, expected " + std::to_string(n_dofs()));
  ku.resize(u.size());
  apply_stiffness(u.data(), ku.data());
}

void ElasticOperator::sweep_time_step(double* u, double* v, double* a, const StepOptions& options,
                                      double* block_energy) const {
  require(options.time_step > 0.0, "ElasticOperator::sweep_time_step: the time step must be > 0");
  sweep(options.correct ? Mode::step : Mode::acceleration, u, v, a, options.time_step, options.predict, block_energy);
}

double ElasticOperator::absorbed_power(const double* v) const {
  double s = 0.0;
  for (std::size_t d = 0; d < damping_.size(); ++d) s += damping_[d] * v[d] * v[d];
  return s;
}

double ElasticOperator::strain_energy(const double* u, double* work) const {
  apply_stiffness(u, work);
  double s = 0.0;
  for (int d = 0; d < n_dofs(); ++d) s += u[d] * work[d];
  return 0.5 * s;
}

double ElasticOperator::strain_energy(const double* u) const {
  work_.resize(n_dofs());
  return strain_energy(u, work_.data());
}

namespace {

/// Σ_k term(k) over k in [0, n), in fixed chunks (4096 terms, more for n > 4096², so that there are at most 4096
/// chunks), each summed with kWays interleaved partial sums (vectorisable), the chunk sums added in chunk order:
/// the result depends on n only, not on the thread count. No allocation.
template <class Term>
double chunked_sum(std::ptrdiff_t n, Term term) {
  constexpr std::ptrdiff_t kMaxChunks = 4096;
  constexpr int kWays = 8;
  const std::ptrdiff_t chunk = std::max<std::ptrdiff_t>(4096, (n + kMaxChunks - 1) / kMaxChunks);
  const std::ptrdiff_t n_chunks = (n + chunk - 1) / chunk;
  double partial[kMaxChunks];
  double* out = partial;
#pragma omp parallel for schedule(static) if (n > 100000)
  for (std::ptrdiff_t c = 0; c < n_chunks; ++c) {
    const std::ptrdiff_t k0 = c * chunk;
    const std::ptrdiff_t k1 = std::min(n, k0 + chunk);
    double acc[kWays] = {};
    std::ptrdiff_t k = k0;
    for (; k + kWays <= k1; k += kWays) {
      for (int w = 0; w < kWays; ++w) acc[w] += term(k + w);
    }
    for (; k < k1; ++k) acc[0] += term(k);
    out[c] = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
  }
  double sum = 0.0;
  for (std::ptrdiff_t c = 0; c < n_chunks; ++c) sum += partial[c];
  return sum;
}

}  // namespace

double ElasticOperator::kinetic_energy(const double* v) const {
  const double* m = mass_.data();
  const double s = chunked_sum(n_points_, [&](std::ptrdiff_t g) {
    return m[g] * (v[2 * g] * v[2 * g] + v[2 * g + 1] * v[2 * g + 1]);
  });
  return 0.5 * s;
}

double ElasticOperator::max_eigenvalue_estimate(int iterations, unsigned seed) const {
  const int nd = n_dofs();
  std::vector<double> y(nd), ky(nd);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  for (auto& v : y) v = dist(rng);
  const double* inv_m = inverse_mass_.data();
  const double* m = mass_.data();
  double* py = y.data();
  const double* pky = ky.data();
  // Power iteration on M⁻¹K with the Rayleigh quotient λ = xᵀKx for xᵀMx = 1, x = scale·y: one sweep and one
  // fused pass per iteration (λ = scale² yᵀ K y; y ← scale M⁻¹ K y, whose M-norm² is scale² Σ (Ky)²/m).
  double scale = 1.0 / std::sqrt(chunked_sum(n_points_, [&](std::ptrdiff_t g) {
                   return m[g] * (py[2 * g] * py[2 * g] + py[2 * g + 1] * py[2 * g + 1]);
                 }));
  // The pass over fixed chunks of points: both sums per chunk (kWays partial sums each), added in chunk order.
  constexpr std::ptrdiff_t kChunk = 2048;
  constexpr int kWays = 4;
  const std::ptrdiff_t n_chunks = (n_points_ + kChunk - 1) / kChunk;
  std::vector<double> partial(2 * static_cast<std::size_t>(n_chunks));
  double* sums = partial.data();
  const std::ptrdiff_t n_points = n_points_;
  double lambda = 0.0;
  for (int it = 0; it < iterations; ++it) {
    apply_stiffness(py, ky.data());
    const double s = scale;
#pragma omp parallel for schedule(static) if (n_points > 50000)
    for (std::ptrdiff_t c = 0; c < n_chunks; ++c) {
      const std::ptrdiff_t g0 = c * kChunk;
      const std::ptrdiff_t g1 = std::min(n_points, g0 + kChunk);
      double yky[kWays] = {}, norm2[kWays] = {};
      for (std::ptrdiff_t g = g0; g < g1; g += kWays) {
        for (int w = 0; w < kWays; ++w) {
          if (g + w >= g1) break;
          const std::ptrdiff_t p = g + w;
          const double kx = pky[2 * p], kz = pky[2 * p + 1];
          yky[w] += py[2 * p] * kx + py[2 * p + 1] * kz;
          norm2[w] += (kx * kx + kz * kz) * inv_m[p];
          py[2 * p] = kx * inv_m[p] * s;
          py[2 * p + 1] = kz * inv_m[p] * s;
        }
      }
      sums[2 * c] = (yky[0] + yky[1]) + (yky[2] + yky[3]);
      sums[2 * c + 1] = (norm2[0] + norm2[1]) + (norm2[2] + norm2[3]);
    }
    double yky = 0.0, norm2 = 0.0;
    for (std::ptrdiff_t c = 0; c < n_chunks; ++c) {
      yky += sums[2 * c];
      norm2 += sums[2 * c + 1];
    }
    lambda = s * s * yky;
    scale = 1.0 / (s * std::sqrt(norm2));
  }
  return lambda;
}

std::size_t ElasticOperator::memory_bytes() const {
  std::size_t bytes = batches_.capacity() * sizeof(Batch) + block_batches_.capacity() * sizeof(int) +
                      (block_points_.capacity() + lane_index_.capacity()) * sizeof(std::uint32_t) +
                      (coef_.capacity() + derivative_.capacity() + energy_weight_.capacity()) * sizeof(double) +
                      (mass_.capacity() + inverse_mass_.capacity() + alpha_.capacity() + damping_.capacity() +
                       work_.capacity()) *
                          sizeof(double);
  const std::lock_guard<std::mutex> lock(partition_mutex_);
  for (const auto& p : partitions_) {
    if (!p) continue;
    for (const auto& b : p->boundary) bytes += b.capacity() * sizeof(std::uint32_t);
    for (const auto& l : p->logs) bytes += l.capacity() * sizeof(kernels::LogEntry);
  }
  return bytes;
}

}  // namespace cosim::sem
