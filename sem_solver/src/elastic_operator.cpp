#include "cosim/sem/elastic_operator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <unordered_map>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "cosim/common/error.hpp"
#include "cosim/sem/kernels/stiffness_kernel.hpp"

namespace cosim::sem {

namespace {

using kernels::kGeneralPerPoint;
using kernels::kLanes;
using kernels::kRectHeader;
using kernels::kRectPerPoint;

template <int N>
void dispatch_entry(const ElasticOperator::Batch* batches, int n_batches, const double* coef, const int* lane_ibool,
                    const double* derivative, const double* u, double* ku) {
  kernels::stiffness_block<N>(batches, n_batches, coef, lane_ibool, derivative, u, ku);
}

using KernelFn = void (*)(const ElasticOperator::Batch*, int, const double*, const int*, const double*,
                          const double*, double*);

KernelFn select_kernel(int degree) {
  switch (degree) {
    case 1: return &dispatch_entry<1>;
    case 2: return &dispatch_entry<2>;
    case 3: return &dispatch_entry<3>;
    case 4: return &dispatch_entry<4>;
    case 5: return &dispatch_entry<5>;
    case 6: return &dispatch_entry<6>;
    case 7: return &dispatch_entry<7>;
    case 8: return &dispatch_entry<8>;
    case 9: return &dispatch_entry<9>;
    case 10: return &dispatch_entry<10>;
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

ElasticOperator::ElasticOperator(const SpectralMesh& mesh, const Material& material, const OperatorOptions& options) {
  build(mesh, [&](int, int) { return material; }, options);
}

void ElasticOperator::build(const SpectralMesh& mesh, const PointMaterial& material, const OperatorOptions& options) {
  degree_ = mesh.degree();
  n_points_ = mesh.n_points();
  n_elements_ = mesh.n_elements();
  derivative_ = mesh.basis().derivative;
  kernel_ = select_kernel(degree_);
  const int n = degree_;
  const int np = n + 1;
  const int npe = np * np;
  const auto& ibool = mesh.ibool();
  const auto& w = mesh.basis().weights;

  // ---- α per global point, and per element point (the integrands' weights) ----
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
  const std::size_t nq = static_cast<std::size_t>(n_elements_) * npe;
  std::vector<double> alpha_at(nq, 1.0);
  alpha_.assign(n_points_, 1.0);
  if (options.weight) {
    auto checked = [](double a, double x, double z) {
      if (!(a > 0.0 && a <= 1.0)) {
        throw Error("ElasticOperator: the weight alpha(" + std::to_string(x) + ", " + std::to_string(z) + ") = " +
                    std::to_string(a) + " is outside (0, 1]");
      }
      return a;
    };
    for (int g = 0; g < n_points_; ++g) alpha_[g] = checked(options.weight(mesh.x()[g], mesh.z()[g]), mesh.x()[g], mesh.z()[g]);
    // ε: the two points are 1e-4 and 2e-4 of the distance to the element's centre inside the element (with α
    // linear on each element's side any ε < ½ gives the exact limit; 1e-4 h/2 stays far above the round-off and the
    // 1e-9 × patch-size tolerance of sem::patch_weight, and far below the distance of a GLL point to a jump inside
    // an element).
    constexpr double kInwards = 1e-4;
    for (int e = 0; e < n_elements_; ++e) {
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
          if (i > 0 && i < n && j > 0 && j < n) {
            alpha_at[eq] = alpha_[g];
            continue;
          }
          const double dx = xc - mesh.x()[g], dz = zc - mesh.z()[g];
          const double x1 = mesh.x()[g] + kInwards * dx, z1 = mesh.z()[g] + kInwards * dz;
          const double x2 = mesh.x()[g] + 2.0 * kInwards * dx, z2 = mesh.z()[g] + 2.0 * kInwards * dz;
          const double a1 = checked(options.weight(x1, z1), x1, z1);
          const double a2 = checked(options.weight(x2, z2), x2, z2);
          alpha_at[eq] = checked(2.0 * a1 - a2, mesh.x()[g], mesh.z()[g]);
        }
      }
    }
  }

  // ---- materials at element points (ρ, λ, μ, vp), lumped mass, CFL ----
  std::vector<double> rho(nq), lam(nq), mu(nq), vp(nq);
  mass_.assign(n_points_, 0.0);
  min_spacing_over_vp_ = std::numeric_limits<double>::max();
  for (int e = 0; e < n_elements_; ++e) {
    double vp_max = 0.0;
    for (int q = 0; q < npe; ++q) {
      const std::size_t eq = static_cast<std::size_t>(e) * npe + q;
      const Material m = material(e, q);
      check_material(m, e);
      rho[eq] = m.density;
      lam[eq] = m.lambda;
      mu[eq] = m.mu;
      vp[eq] = std::sqrt((m.lambda + 2.0 * m.mu) / m.density);
      vp_max = std::max(vp_max, vp[eq]);
      const int g = ibool[eq];
      mass_[g] += alpha_at[eq] * m.density * mesh.jacobian_weight()[eq];
    }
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
    min_spacing_over_vp_ = std::min(min_spacing_over_vp_, hmin / vp_max);
  }
  inverse_mass_.resize(n_points_);
  for (int g = 0; g < n_points_; ++g) {
    if (!(mass_[g] > 0.0)) throw Error("ElasticOperator: non-positive lumped mass at point " + std::to_string(g));
    inverse_mass_[g] = 1.0 / mass_[g];
  }

  // ---- blocks of consecutive elements, greedily coloured so that same-colour blocks share no point ----
  int block = options.block_size > 0 ? options.block_size : std::min(512, std::max(8, n_elements_ / 32));
  const int n_blk = (n_elements_ + block - 1) / block;
  std::vector<int> colour(n_blk, -1);
  {
    // point → blocks touching it (CSR), with a stamp to count each block once per point.
    std::vector<int> stamp(n_points_, -1), count(n_points_ + 1, 0);
    for (int b = 0; b < n_blk; ++b) {
      for (int e = b * block; e < std::min(n_elements_, (b + 1) * block); ++e) {
        for (int q = 0; q < npe; ++q) {
          const int g = ibool[static_cast<std::size_t>(e) * npe + q];
          if (stamp[g] != b) {
            stamp[g] = b;
            ++count[g + 1];
          }
        }
      }
    }
    std::partial_sum(count.begin(), count.end(), count.begin());
    std::vector<int> point_blocks(count[n_points_]);
    std::vector<int> fill(count.begin(), count.end() - 1);
    std::fill(stamp.begin(), stamp.end(), -1);
    for (int b = 0; b < n_blk; ++b) {
      for (int e = b * block; e < std::min(n_elements_, (b + 1) * block); ++e) {
        for (int q = 0; q < npe; ++q) {
          const int g = ibool[static_cast<std::size_t>(e) * npe + q];
          if (stamp[g] != b) {
            stamp[g] = b;
            point_blocks[fill[g]++] = b;
          }
        }
      }
    }
    std::vector<int> used(n_blk + 1, -1);  // used[c] == b: colour c taken by a neighbour of block b
    for (int b = 0; b < n_blk; ++b) {
      for (int e = b * block; e < std::min(n_elements_, (b + 1) * block); ++e) {
        for (int q = 0; q < npe; ++q) {
          const int g = ibool[static_cast<std::size_t>(e) * npe + q];
          for (int k = count[g]; k < count[g + 1]; ++k) {
            const int other = point_blocks[k];
            if (other != b && colour[other] >= 0) used[colour[other]] = b;
          }
        }
      }
      int c = 0;
      while (used[c] == b) ++c;
      colour[b] = c;
    }
  }
  const int n_col = n_blk > 0 ? *std::max_element(colour.begin(), colour.end()) + 1 : 0;
  std::vector<int> order(n_blk);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return colour[a] < colour[b]; });
  colour_blocks_.assign(n_col + 1, 0);
  for (int b = 0; b < n_blk; ++b) ++colour_blocks_[colour[b] + 1];
  std::partial_sum(colour_blocks_.begin(), colour_blocks_.end(), colour_blocks_.begin());

  // ---- batches (4 elements of one kind, one per lane) and their coefficients ----
  batches_.clear();
  coef_.clear();
  lane_ibool_.clear();
  block_batches_.assign(1, 0);
  const auto& xix = mesh.dxi_dx();
  const auto& xiz = mesh.dxi_dz();
  const auto& etax = mesh.deta_dx();
  const auto& etaz = mesh.deta_dz();
  const auto& jw = mesh.jacobian_weight();
  std::unordered_map<std::size_t, std::vector<std::size_t>> dedup;
  auto add_batch = [&](const int* elems, int lanes, bool general) {
    Batch bt;
    bt.n_lanes = lanes;
    bt.general = general ? 1 : 0;
    bt.coef_offset = coef_.size();
    bt.ibool_offset = lane_ibool_.size();
    for (int q = 0; q < npe; ++q) {
      for (int l = 0; l < kLanes; ++l) {
        const int e = elems[l < lanes ? l : 0];
        lane_ibool_.push_back(ibool[static_cast<std::size_t>(e) * npe + q]);
      }
    }
    // value(l, k): coefficient k of lane l at point q (padded lanes get 0, so they produce no force).
    auto push = [&](auto&& value) {
      for (int l = 0; l < kLanes; ++l) coef_.push_back(l < lanes ? value(elems[l]) : 0.0);
    };
    if (!general) {
      push([&](int e) { return xix[static_cast<std::size_t>(e) * npe]; });
      push([&](int e) { return etaz[static_cast<std::size_t>(e) * npe]; });
    }
    for (int q = 0; q < npe; ++q) {
      auto at = [&](int e) { return static_cast<std::size_t>(e) * npe + q; };
      auto scale = [&](int e) { return alpha_at[at(e)] * jw[at(e)]; };
      if (general) {
        push([&](int e) { return xix[at(e)]; });
        push([&](int e) { return xiz[at(e)]; });
        push([&](int e) { return etax[at(e)]; });
        push([&](int e) { return etaz[at(e)]; });
      }
      push([&](int e) { return scale(e) * (lam[at(e)] + 2.0 * mu[at(e)]); });
      push([&](int e) { return scale(e) * lam[at(e)]; });
      push([&](int e) { return scale(e) * mu[at(e)]; });
    }
    // Coefficient blocks equal to a stored one within 1e-12 relative per entry (equal rectangles of one material
    // whose sizes differ only by the round-off of the vertex coordinates, e.g. the whole Lamb box) are stored once:
    // this cuts the memory traffic of the kernel. The hash uses the values rounded to 36 mantissa bits, so
    // near-equal blocks usually (not always: then they are just not shared) land in the same bucket.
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
      bool same = true;
      for (std::size_t k = 0; k < len && same; ++k) {
        const double a = coef_[off + k];
        const double b = coef_[bt.coef_offset + k];
        same = std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b));
      }
      if (same) {
        coef_.resize(bt.coef_offset);
        bt.coef_offset = off;
        shared = true;
        break;
      }
    }
    if (!shared) candidates.push_back(bt.coef_offset);
    batches_.push_back(bt);
  };
  std::vector<int> rect, general;
  for (int k = 0; k < n_blk; ++k) {
    const int b = order[k];
    rect.clear();
    general.clear();
    for (int e = b * block; e < std::min(n_elements_, (b + 1) * block); ++e) {
      (mesh.is_axis_aligned(e) ? rect : general).push_back(e);
    }
    for (std::size_t s = 0; s < rect.size(); s += kLanes) {
      add_batch(rect.data() + s, static_cast<int>(std::min<std::size_t>(kLanes, rect.size() - s)), false);
    }
    for (std::size_t s = 0; s < general.size(); s += kLanes) {
      add_batch(general.data() + s, static_cast<int>(std::min<std::size_t>(kLanes, general.size() - s)), true);
    }
    block_batches_.push_back(static_cast<int>(batches_.size()));
  }
  static_assert(kRectHeader == 2 && kRectPerPoint == 3 && kGeneralPerPoint == 7, "layout used above");
  coef_.shrink_to_fit();
  lane_ibool_.shrink_to_fit();
  batches_.shrink_to_fit();

  // ---- Stacey damping on the requested edges ----
  damping_.assign(static_cast<std::size_t>(2) * n_points_, 0.0);
  for (const auto& edge : mesh.quad_mesh().boundary_edges) {
    if (std::find(options.absorbing.begin(), options.absorbing.end(), edge.tag) == options.absorbing.end()) continue;
    const int e = edge.element;
    for (int k = 0; k < np; ++k) {
      int i = 0;
      int j = 0;
      switch (edge.local_edge) {
        case 0: i = k; j = 0; break;
        case 1: i = n; j = k; break;
        case 2: i = n - k; j = n; break;
        default: i = 0; j = n - k; break;
      }
      const std::size_t eq = static_cast<std::size_t>(e) * npe + j * np + i;
      // Jacobian entries from the stored inverse: x_ξ = J η_z, z_ξ = −J η_x, x_η = −J ξ_z, z_η = J ξ_x.
      const double jac = mesh.jacobian()[eq];
      double tx = 0.0;
      double tz = 0.0;  // tangent along the counter-clockwise traversal, per unit reference coordinate
      switch (edge.local_edge) {
        case 0: tx = jac * etaz[eq]; tz = -jac * etax[eq]; break;
        case 1: tx = -jac * xiz[eq]; tz = jac * xix[eq]; break;
        case 2: tx = -jac * etaz[eq]; tz = jac * etax[eq]; break;
        default: tx = jac * xiz[eq]; tz = -jac * xix[eq]; break;
      }
      const double ds = std::hypot(tx, tz);
      const double nx = tz / ds;  // outward normal: tangent rotated clockwise
      const double nz = -tx / ds;
      const int g = ibool[eq];
      const double vs = std::sqrt(mu[eq] / rho[eq]);
      const double f = alpha_at[eq] * rho[eq] * w[k] * ds;
      damping_[2 * static_cast<std::size_t>(g)] += f * (vp[eq] * nx * nx + vs * nz * nz);
      damping_[2 * static_cast<std::size_t>(g) + 1] += f * (vp[eq] * nz * nz + vs * nx * nx);
    }
  }
}

void ElasticOperator::apply_stiffness(const double* u, double* ku) const {
  const std::ptrdiff_t n_dof = 2 * static_cast<std::ptrdiff_t>(n_points_);
  const int n_col = n_colours();
  const Batch* batches = batches_.data();
  const double* coef = coef_.data();
  const int* lane_ibool = lane_ibool_.data();
  const double* derivative = derivative_.data();
  const int* block_batches = block_batches_.data();
  const int* colour_blocks = colour_blocks_.data();
  const BlockKernel kernel = kernel_;
#pragma omp parallel default(none) shared(u, ku, batches, coef, lane_ibool, derivative, block_batches, colour_blocks, \
                                          kernel, n_dof, n_col)
  {
#pragma omp for schedule(static)
    for (std::ptrdiff_t d = 0; d < n_dof; ++d) ku[d] = 0.0;
    for (int c = 0; c < n_col; ++c) {
#pragma omp for schedule(static)
      for (int k = colour_blocks[c]; k < colour_blocks[c + 1]; ++k) {
        kernel(batches + block_batches[k], block_batches[k + 1] - block_batches[k], coef, lane_ibool, derivative, u,
               ku);
      }
    }
  }
}

void ElasticOperator::apply_stiffness(const std::vector<double>& u, std::vector<double>& ku) const {
  require(u.size() == static_cast<std::size_t>(n_dofs()),
          "apply_stiffness: u has " + std::to_string(u.size()) + " entries, expected " + std::to_string(n_dofs()));
  ku.resize(u.size());
  apply_stiffness(u.data(), ku.data());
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

double ElasticOperator::kinetic_energy(const double* v) const {
  double s = 0.0;
  for (int g = 0; g < n_points_; ++g) s += mass_[g] * (v[2 * g] * v[2 * g] + v[2 * g + 1] * v[2 * g + 1]);
  return 0.5 * s;
}

double ElasticOperator::max_eigenvalue_estimate(int iterations, unsigned seed) const {
  const int nd = n_dofs();
  std::vector<double> x(nd), kx(nd);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  for (auto& v : x) v = dist(rng);
  double lambda = 0.0;
  for (int it = 0; it < iterations; ++it) {
    // Normalise in the M-norm, then x ← M⁻¹ K x; Rayleigh quotient xᵀKx / xᵀMx.
    double xmx = 0.0;
    for (int d = 0; d < nd; ++d) xmx += mass_[d / 2] * x[d] * x[d];
    const double s = 1.0 / std::sqrt(xmx);
    for (auto& v : x) v *= s;
    apply_stiffness(x.data(), kx.data());
    double xkx = 0.0;
    for (int d = 0; d < nd; ++d) xkx += x[d] * kx[d];
    lambda = xkx;
    for (int d = 0; d < nd; ++d) x[d] = kx[d] * inverse_mass_[d / 2];
  }
  return lambda;
}

std::size_t ElasticOperator::memory_bytes() const {
  return batches_.capacity() * sizeof(Batch) + (block_batches_.capacity() + colour_blocks_.capacity()) * sizeof(int) +
         (coef_.capacity() + derivative_.capacity()) * sizeof(double) + lane_ibool_.capacity() * sizeof(int) +
         (mass_.capacity() + inverse_mass_.capacity() + alpha_.capacity() + damping_.capacity() + work_.capacity()) *
             sizeof(double);
}

}  // namespace cosim::sem
