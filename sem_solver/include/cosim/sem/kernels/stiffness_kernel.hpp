#pragma once
// Sum-factorisation kernel of the 2-D isotropic elastic stiffness and the element sweep built on it, templated
// on the polynomial degree N. Internal to cosim::sem (used by elastic_operator.cpp); see ElasticOperator for the
// data layout. Pure functions: no allocation, no I/O, no OpenMP (the caller partitions the sweep).
//
// One batch = up to kLanes consecutive elements of one kind, one per SIMD lane (GCC/Clang vector extension: 8
// doubles in one AVX-512 register where the target has AVX-512, else 4 doubles, one AVX2 register or two SSE2
// registers). The lane count sets the order of the scatter, hence the round-off of K u: builds for the two kinds
// of targets agree to round-off, not bitwise. For each batch:
//   gather   u_e(p) = u[ibool(e, p)]                                   ((ux, uz) pairs, de-interleaved)
//   grad     ∂u/∂ξ (i,j) = Σ_k D_ik u(k,j),  ∂u/∂η (i,j) = Σ_k D_jk u(i,k)  (sum factorisation, O(N³))
//   flux     F1 = αJw σ·∇ξ,  F2 = αJw σ·∇η  at each point (precombined coefficients)
//   div      f(i,j) = Σ_k D_ki F1(k,j) + Σ_k D_kj F2(i,k)
//   scatter  out[ibool(e, p)] += f_e(p)  (lane after lane: elements of one batch may share points)
// Coefficients per point: axis-aligned batch [sx, sz] then (P, L, M) per point, with sx = ∂ξ/∂x,
// sz = ∂η/∂z, P = αJw(λ+2μ), L = αJwλ, M = αJwμ; general batch (ξx, ξz, ηx, ηz, P, L, M) per point.
//
// The sweep. Elements are visited block after block (a block = kBlockElements consecutive elements), and the
// global points are numbered in first-encounter order of that same element order (SpectralMesh), so block b
// is the first to touch exactly the points [block_points[b], block_points[b + 1]). Each point's state is
// therefore touched once per sweep at both ends while it is in cache:
//   first touch (before the block):  stiffness: out = 0;   time step: u⁺ = u + dt v + dt²/2 a,
//                                    v* = v + dt/2 a, then a = 0 (a accumulates K u⁺)
//   last touch (the scatter event flagged kLastTouch in the lane index: no later event adds to the point):
//                                    a = −(K u⁺) M⁻¹, and for a whole step v⁺ = v* + dt/2 a, except at the
//                                    points flagged kDeferred (Stacey edges, source), which the caller finishes.
// The arithmetic per point is exactly that of cosim::CentralDifference and the former separate passes; only
// the order in which element contributions are summed at a shared point is fixed by this sweep (the same for
// any thread count).
//
// Thread ranges (elastic_operator.cpp): range t is a contiguous run of blocks; the points it shares with the
// previous ranges (ids below `lower_point`) are touched first in a pre-pass, its contributions to them are
// logged (in sweep order) and added after the sweep, so that every sum keeps the single-thread order.

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <cstring>

#include "cosim/sem/elastic_operator.hpp"

namespace cosim::sem::kernels {

#if defined(__AVX512F__)
#define COSIM_SEM_LANES 8
#else
#define COSIM_SEM_LANES 4
#endif
inline constexpr int kLanes = COSIM_SEM_LANES;  // 8: one AVX-512 register; 4: one AVX2 (or two SSE2) registers
typedef double vd __attribute__((vector_size(8 * kLanes)));  // one lane per element of a batch
typedef double v2d __attribute__((vector_size(16)));          // an (x, z) pair of one point
inline constexpr int kBlockElements = 4 * kLanes;
inline constexpr int kRectHeader = 2;  // lane vectors before the per-point coefficients (sx, sz)
inline constexpr int kRectPerPoint = 3;
inline constexpr int kGeneralPerPoint = 7;

// Lane index entries: the global point in the low 30 bits, and two flags.
inline constexpr std::uint32_t kLastTouch = 1u << 31;  ///< no later scatter event of the sweep adds to the point
inline constexpr std::uint32_t kDeferred = 1u << 30;   ///< the caller finishes the point's step (no v correction)
inline constexpr std::uint32_t kPointMask = kDeferred - 1;

/// What the sweep does at the first and last touch of each point.
enum class SweepMode {
  stiffness,          ///< out = K u
  acceleration,       ///< a = −M⁻¹ K u⁺ (with the prediction when `predict`)
  step,               ///< the same, then v⁺ = v* + dt/2 a at every point not flagged kDeferred
};

/// A contribution to a point owned by an earlier thread range, added after the sweep.
struct LogEntry {
  std::uint32_t point;
  double fx, fz;
};

/// The operator's sweep structure (read-only).
struct SweepLayout {
  const ElasticOperator::Batch* batches = nullptr;
  const int* block_batches = nullptr;          ///< batches of block b: [block_batches[b], block_batches[b+1])
  const std::uint32_t* block_points = nullptr; ///< block b first touches [block_points[b], block_points[b+1])
  const double* coef = nullptr;
  const std::uint32_t* lane_index = nullptr;
  const double* derivative = nullptr;  ///< (N+1)² GLL derivative matrix, row-major D[i][k] = l_k'(ξ_i)
  const double* energy_weight = nullptr;  ///< null, or kLanes per batch: the lanes counted in block_energy
};

/// The state the sweep updates, and one thread range's bookkeeping.
struct SweepState {
  double* u = nullptr;                  ///< displacement (read; predicted at first touch when `predict`)
  double* v = nullptr;                  ///< velocity (acceleration/step modes)
  double* out = nullptr;                ///< K u (stiffness mode) or the acceleration a
  const double* inverse_mass = nullptr; ///< per point (acceleration/step modes)
  double dt = 0.0;                      ///< time step, s
  bool predict = false;                 ///< first touch predicts u, v (acceleration/step); else out = 0 only
  double* block_energy = nullptr;       ///< u_eᵀ K_e u_e summed over each block's elements, or nullptr
  std::uint32_t lower_point = 0;        ///< points below this belong to earlier ranges: contributions logged
  int log_blocks_end = 0;               ///< only blocks before this one can touch such points
  const std::uint32_t* skip = nullptr;  ///< sorted points (with flags) touched first by a later range's pre-pass
  std::size_t n_skip = 0;
  LogEntry* log = nullptr;              ///< next free log entry
  int n_blocks = 0;                     ///< blocks of the layout (for prefetching the next one)
};

inline vd load_lanes(const double* p) {
  vd r;
  std::memcpy(&r, p, sizeof(r));  // unaligned vector load
  return r;
}
inline v2d load2(const double* p) {
  v2d r;
  std::memcpy(&r, p, sizeof(r));
  return r;
}
inline void store2(double* p, v2d x) { std::memcpy(p, &x, sizeof(x)); }

/// First touch of the points [lo, hi): the prediction of central differences (exactly CentralDifference::
/// predict) and a ← 0, or out ← 0.
inline void first_touch_range(const SweepState& s, SweepMode mode, std::uint32_t lo, std::uint32_t hi) {
  const std::ptrdiff_t d0 = 2 * static_cast<std::ptrdiff_t>(lo);
  const std::ptrdiff_t d1 = 2 * static_cast<std::ptrdiff_t>(hi);
  double* out = s.out;
  if (mode != SweepMode::stiffness && s.predict) {
    const double dt = s.dt;
    const double half_dt = 0.5 * dt;
    const double half_dt2 = 0.5 * dt * dt;
    double* u = s.u;
    double* v = s.v;
#pragma omp simd
    for (std::ptrdiff_t i = d0; i < d1; ++i) {
      u[i] += dt * v[i] + half_dt2 * out[i];
      v[i] += half_dt * out[i];
      out[i] = 0.0;
    }
  } else {
#pragma omp simd
    for (std::ptrdiff_t i = d0; i < d1; ++i) out[i] = 0.0;
  }
}

/// Last touch of point g (its K u is complete in out): a = −(K u) M⁻¹, and v += dt/2 a for a whole step.
template <SweepMode kMode>
inline void last_touch(const SweepState& s, std::uint32_t entry, double half_dt) {
  const std::size_t g = entry & kPointMask;
  double* a = s.out + 2 * g;
  const double inv_m = s.inverse_mass[g];
  const v2d acc = -load2(a) * inv_m;
  store2(a, acc);
  if (kMode == SweepMode::step && (entry & kDeferred) == 0) {
    double* v = s.v + 2 * g;
    store2(v, load2(v) + half_dt * acc);
  }
}

/// (ux, uz) of the kLanes points `ip` (entries with flags), de-interleaved into one vector per component.
inline void gather_pairs(const double* u, const std::uint32_t* ip, vd& ux, vd& uz) {
  auto pair = [&](int l) { return load2(u + 2 * static_cast<std::size_t>(ip[l] & kPointMask)); };
#if COSIM_SEM_LANES == 8
  // lo = pairs of the even lanes, hi = of the odd lanes; then ux = (lo0, hi0, lo2, hi2, ...).
  {
    const auto lo01 = __builtin_shufflevector(pair(0), pair(2), 0, 1, 2, 3);
    const auto lo23 = __builtin_shufflevector(pair(4), pair(6), 0, 1, 2, 3);
    const auto hi01 = __builtin_shufflevector(pair(1), pair(3), 0, 1, 2, 3);
    const auto hi23 = __builtin_shufflevector(pair(5), pair(7), 0, 1, 2, 3);
    const vd lo = __builtin_shufflevector(lo01, lo23, 0, 1, 2, 3, 4, 5, 6, 7);
    const vd hi = __builtin_shufflevector(hi01, hi23, 0, 1, 2, 3, 4, 5, 6, 7);
    ux = __builtin_shufflevector(lo, hi, 0, 8, 2, 10, 4, 12, 6, 14);
    uz = __builtin_shufflevector(lo, hi, 1, 9, 3, 11, 5, 13, 7, 15);
  }
#else
  const vd lo = __builtin_shufflevector(pair(0), pair(2), 0, 1, 2, 3);
  const vd hi = __builtin_shufflevector(pair(1), pair(3), 0, 1, 2, 3);
  ux = __builtin_shufflevector(lo, hi, 0, 4, 2, 6);
  uz = __builtin_shufflevector(lo, hi, 1, 5, 3, 7);
#endif
}

/// The (fx, fz) pairs of the kLanes lanes: even lanes l in t0 at (l, l + 1), odd lanes in t1 at (l − 1, l).
struct LanePairs {
  vd t0, t1;
  LanePairs(vd fx, vd fz) {
#if COSIM_SEM_LANES == 8
    t0 = __builtin_shufflevector(fx, fz, 0, 8, 2, 10, 4, 12, 6, 14);
    t1 = __builtin_shufflevector(fx, fz, 1, 9, 3, 11, 5, 13, 7, 15);
#else
    t0 = __builtin_shufflevector(fx, fz, 0, 4, 2, 6);
    t1 = __builtin_shufflevector(fx, fz, 1, 5, 3, 7);
#endif
  }
  template <int l>
  v2d get() const {
    if constexpr (l % 2 == 0) {
      return __builtin_shufflevector(t0, t0, l, l + 1);
    } else {
      return __builtin_shufflevector(t1, t1, l - 1, l);
    }
  }
  v2d operator[](int l) const {
    switch (l) {
      case 0: return get<0>();
      case 1: return get<1>();
      case 2: return get<2>();
      case 3: return get<3>();
      default: break;
    }
#if COSIM_SEM_LANES == 8
    switch (l) {
      case 4: return get<4>();
      case 5: return get<5>();
      case 6: return get<6>();
      default: return get<7>();
    }
#else
    return get<3>();
#endif
  }
};
static_assert(kLanes == 4 || kLanes == 8, "gather_pairs and LanePairs are written for 4 or 8 lanes");

/// The reference-coordinate derivatives of (ux, uz) at point (i, j) of an element: a1, b1 = ∂/∂ξ of ux, uz;
/// a2, b2 = ∂/∂η (sums over k in increasing order, the kernel's order of operations).
template <int N>
[[gnu::always_inline]] inline void reference_gradients(const double (&D)[N + 1][N + 1], const vd* ux, const vd* uz,
                                                       int i, int j, vd& a1, vd& b1, vd& a2, vd& b2) {
  constexpr int n = N + 1;
  a1 = D[i][0] * ux[j * n];
  b1 = D[i][0] * uz[j * n];
  a2 = D[j][0] * ux[i];
  b2 = D[j][0] * uz[i];
#pragma GCC unroll 11
  for (int k = 1; k < n; ++k) {
    a1 += D[i][k] * ux[j * n + k];
    b1 += D[i][k] * uz[j * n + k];
    a2 += D[j][k] * ux[k * n + i];
    b2 += D[j][k] * uz[k * n + i];
  }
}

/// Element forces of one batch: f = K_e u_e for each lane (gathered from u), and Σ_p u·f added to `energy`.
template <int N>
inline void batch_forces(const ElasticOperator::Batch& batch, const double* coef, const std::uint32_t* ib,
                         const double (&D)[N + 1][N + 1], const double* u, vd (&fxo)[(N + 1) * (N + 1)],
                         vd (&fzo)[(N + 1) * (N + 1)], vd& energy) {
  constexpr int n = N + 1;
  constexpr int npe = n * n;
  vd ux[npe], uz[npe], f1x[npe], f2x[npe], f1z[npe], f2z[npe];
#pragma GCC unroll 8
  for (int p = 0; p < npe; ++p) {
    gather_pairs(u, ib + kLanes * p, ux[p], uz[p]);
  }
  const double* c = coef + batch.coef_offset;
  if (!batch.general) {
    const vd sx = load_lanes(c);
    const vd sz = load_lanes(c + kLanes);
    c += kRectHeader * kLanes;
    for (int j = 0; j < n; ++j) {
#pragma GCC unroll 11
      for (int i = 0; i < n; ++i) {
        vd a1, b1, a2, b2;
        reference_gradients<N>(D, ux, uz, i, j, a1, b1, a2, b2);
        const int p = j * n + i;
        const double* cp = c + kRectPerPoint * kLanes * p;
        const vd P = load_lanes(cp);
        const vd L = load_lanes(cp + kLanes);
        const vd M = load_lanes(cp + 2 * kLanes);
        const vd exx = sx * a1;
        const vd ezz = sz * b2;
        const vd sxz = M * (sz * a2 + sx * b1);
        f1x[p] = sx * (P * exx + L * ezz);
        f2z[p] = sz * (L * exx + P * ezz);
        f2x[p] = sz * sxz;
        f1z[p] = sx * sxz;
      }
    }
  } else {
    for (int j = 0; j < n; ++j) {
#pragma GCC unroll 11
      for (int i = 0; i < n; ++i) {
        vd a1, b1, a2, b2;
        reference_gradients<N>(D, ux, uz, i, j, a1, b1, a2, b2);
        const int p = j * n + i;
        const double* cp = c + kGeneralPerPoint * kLanes * p;
        const vd xix = load_lanes(cp);
        const vd xiz = load_lanes(cp + kLanes);
        const vd etax = load_lanes(cp + 2 * kLanes);
        const vd etaz = load_lanes(cp + 3 * kLanes);
        const vd P = load_lanes(cp + 4 * kLanes);
        const vd L = load_lanes(cp + 5 * kLanes);
        const vd M = load_lanes(cp + 6 * kLanes);
        const vd dux_dx = xix * a1 + etax * a2;
        const vd dux_dz = xiz * a1 + etaz * a2;
        const vd duz_dx = xix * b1 + etax * b2;
        const vd duz_dz = xiz * b1 + etaz * b2;
        const vd sxx = P * dux_dx + L * duz_dz;
        const vd szz = L * dux_dx + P * duz_dz;
        const vd sxz = M * (dux_dz + duz_dx);
        f1x[p] = xix * sxx + xiz * sxz;
        f2x[p] = etax * sxx + etaz * sxz;
        f1z[p] = xix * sxz + xiz * szz;
        f2z[p] = etax * sxz + etaz * szz;
      }
    }
  }
  for (int j = 0; j < n; ++j) {
#pragma GCC unroll 11
    for (int i = 0; i < n; ++i) {
      vd fx = D[0][i] * f1x[j * n] + D[0][j] * f2x[i];
      vd fz = D[0][i] * f1z[j * n] + D[0][j] * f2z[i];
#pragma GCC unroll 11
      for (int k = 1; k < n; ++k) {
        fx += D[k][i] * f1x[j * n + k] + D[k][j] * f2x[k * n + i];
        fz += D[k][i] * f1z[j * n + k] + D[k][j] * f2z[k * n + i];
      }
      const int p = j * n + i;
      fxo[p] = fx;
      fzo[p] = fz;
      energy += ux[p] * fx + uz[p] * fz;
    }
  }
}

/// One block of the sweep: first touch of its points, element forces and scatter with last touch. With kLog,
/// contributions to points below s.lower_point go to the log.
template <int N, SweepMode kMode, bool kLog>
inline void sweep_block(const SweepLayout& layout, const SweepState& s, int b, const double (&D)[N + 1][N + 1],
                        std::size_t& skip_pos, LogEntry*& log) {
  constexpr int n = N + 1;
  constexpr int npe = n * n;
  vd fx[npe], fz[npe];
  double* out = s.out;
  const double half_dt = 0.5 * s.dt;
  // First touch of the block's points, around those a later range's pre-pass has touched already.
  std::uint32_t lo = layout.block_points[b];
  const std::uint32_t hi = layout.block_points[b + 1];
  while (skip_pos < s.n_skip && (s.skip[skip_pos] & kPointMask) < hi) {
    const std::uint32_t point = s.skip[skip_pos] & kPointMask;
    if (point >= lo) {
      first_touch_range(s, kMode, lo, point);
      lo = point + 1;
    }
    ++skip_pos;
  }
  first_touch_range(s, kMode, lo, hi);

  // Prefetch the next block's points (u, v, a or out, M⁻¹) and lane indices, a few cache lines per scatter
  // iteration of this block, so that its first touch does not wait for memory.
  constexpr std::size_t kLine = 64;
  const bool has_next = b + 1 < s.n_blocks;
  const std::uint32_t next_lo = hi;
  const std::uint32_t next_hi = has_next ? layout.block_points[b + 2] : hi;
  const std::size_t state_lines = (16 * static_cast<std::size_t>(next_hi - next_lo) + kLine - 1) / kLine;
  const char* next_index =
      has_next ? reinterpret_cast<const char*>(layout.lane_index +
                                               layout.batches[layout.block_batches[b + 1]].ibool_offset)
               : nullptr;
  const std::size_t index_lines =
      has_next ? (static_cast<std::size_t>(layout.block_batches[b + 2] - layout.block_batches[b + 1]) * npe * kLanes *
                      sizeof(std::uint32_t) + kLine - 1) / kLine
               : 0;
  const char* next_u = reinterpret_cast<const char*>(s.u + 2 * static_cast<std::size_t>(next_lo));
  const char* next_out = reinterpret_cast<const char*>(out + 2 * static_cast<std::size_t>(next_lo));
  const char* next_v = kMode != SweepMode::stiffness ? reinterpret_cast<const char*>(s.v + 2 * static_cast<std::size_t>(next_lo)) : nullptr;
  const char* next_m = kMode != SweepMode::stiffness ? reinterpret_cast<const char*>(s.inverse_mass + next_lo) : nullptr;
  const std::size_t total_lines = state_lines + index_lines;
  const std::size_t slots = static_cast<std::size_t>(layout.block_batches[b + 1] - layout.block_batches[b]) * npe;
  const std::size_t per_slot = (total_lines + slots - 1) / std::max<std::size_t>(slots, 1);
  std::size_t cursor = 0;
  auto prefetch_next = [&]() {
    for (std::size_t k = 0; k < per_slot && cursor < total_lines; ++k, ++cursor) {
      if (cursor < state_lines) {
        const std::size_t o = cursor * kLine;
        __builtin_prefetch(next_u + o, 1);
        __builtin_prefetch(next_out + o, 1);
        if (kMode != SweepMode::stiffness) {
          __builtin_prefetch(next_v + o, 1);
          if (cursor % 2 == 0) __builtin_prefetch(next_m + o / 2, 0);
        }
      } else {
        __builtin_prefetch(next_index + (cursor - state_lines) * kLine, 0);
      }
    }
  };

  vd energy = {};
  for (int bt = layout.block_batches[b]; bt < layout.block_batches[b + 1]; ++bt) {
    const ElasticOperator::Batch& batch = layout.batches[bt];
    const std::uint32_t* ib = layout.lane_index + batch.ibool_offset;
    if (layout.energy_weight == nullptr) {
      batch_forces<N>(batch, layout.coef, ib, D, s.u, fx, fz, energy);
    } else {  // an MPI rank's sweep: its halo elements' lanes do not count
      vd batch_energy = {};
      batch_forces<N>(batch, layout.coef, ib, D, s.u, fx, fz, batch_energy);
      vd weight;
      std::memcpy(&weight, layout.energy_weight + static_cast<std::size_t>(bt) * kLanes, sizeof(weight));
      energy += weight * batch_energy;
    }
    const int lanes = batch.n_lanes;
    auto add = [&](std::uint32_t entry, v2d pair) {
      const std::uint32_t g = entry & kPointMask;
      if (kLog && g < s.lower_point) {  // a point of an earlier range: added after the sweep, in this order
        *log++ = LogEntry{g, pair[0], pair[1]};
        return;
      }
      double* target = out + 2 * static_cast<std::size_t>(g);
      store2(target, load2(target) + pair);
      if constexpr (kMode != SweepMode::stiffness) {
        if (entry & kLastTouch) last_touch<kMode>(s, entry, half_dt);
      }
    };
#pragma GCC unroll 2
    for (int p = 0; p < npe; ++p) {
      // Added lane after lane, in lane order (lanes of one batch may share a point).
      prefetch_next();
      const LanePairs pairs(fx[p], fz[p]);
      const std::uint32_t* ip = ib + kLanes * p;
      if (lanes == kLanes) {
        add(ip[0], pairs.get<0>());
        add(ip[1], pairs.get<1>());
        add(ip[2], pairs.get<2>());
        add(ip[3], pairs.get<3>());
#if COSIM_SEM_LANES == 8
        add(ip[4], pairs.get<4>());
        add(ip[5], pairs.get<5>());
        add(ip[6], pairs.get<6>());
        add(ip[7], pairs.get<7>());
#endif
      } else {
        for (int l = 0; l < lanes; ++l) add(ip[l], pairs[l]);
      }
    }
  }
  if (s.block_energy != nullptr) {
    double sum = 0.0;
    for (int l = 0; l < kLanes; ++l) sum += energy[l];
    s.block_energy[b] = sum;
  }
}

/// Sweeps blocks [block_begin, block_end) of the layout in order (see the header). Returns the next free log
/// entry.
template <int N, SweepMode kMode>
LogEntry* sweep_blocks(const SweepLayout& layout, const SweepState& s, int block_begin, int block_end) {
  constexpr int n = N + 1;
  double D[n][n];
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < n; ++k) D[i][k] = layout.derivative[i * n + k];
  }
  LogEntry* log = s.log;
  std::size_t skip_pos = 0;
  const int log_end = std::min(block_end, s.log_blocks_end);
  int b = block_begin;
  for (; b < log_end; ++b) sweep_block<N, kMode, true>(layout, s, b, D, skip_pos, log);
  for (; b < block_end; ++b) sweep_block<N, kMode, false>(layout, s, b, D, skip_pos, log);
  return log;
}

/// After the sweep of range t: adds its logged contributions (in sweep order) and finishes the points it
/// shares with earlier ranges (`boundary`, sorted, with flags).
inline void finish_range(const SweepState& s, SweepMode mode, const LogEntry* log_begin, const LogEntry* log_end,
                         const std::uint32_t* boundary, std::size_t n_boundary) {
  for (const LogEntry* e = log_begin; e != log_end; ++e) {
    double* target = s.out + 2 * static_cast<std::size_t>(e->point);
    target[0] += e->fx;
    target[1] += e->fz;
  }
  if (mode == SweepMode::acceleration) {
    for (std::size_t k = 0; k < n_boundary; ++k) last_touch<SweepMode::acceleration>(s, boundary[k], 0.5 * s.dt);
  } else if (mode == SweepMode::step) {
    for (std::size_t k = 0; k < n_boundary; ++k) last_touch<SweepMode::step>(s, boundary[k], 0.5 * s.dt);
  }
}

}  // namespace cosim::sem::kernels
