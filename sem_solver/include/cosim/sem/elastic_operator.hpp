#pragma once
// Spectral-element operators of 2-D P-SV (plane-strain) isotropic elastodynamics on a SpectralMesh:
// matrix-free stiffness K u, lumped (diagonal) mass M, diagonal Stacey absorbing damping C_abs, energies and
// time-step estimates. The semi-discrete system is  M ü + C_abs u̇ + K u = F.
//
// Weighting. A partition-of-unity weight α(x, z) ∈ (0, 1], evaluated at each element's GLL points, multiplies
// the mass and the stiffness integrands (and, for consistency, the Stacey boundary integrand):
//   M_g = Σ_e Σ_q α_eq ρ J w,   (K u)_g = Σ_e Σ_q α_eq J_q w_q σ(u)_q : ∇φ_g(x_q).
// α_eq is α at the point, taken from inside element e where α jumps across an element edge (the edges of a
// constant-valued bridging band): each element integrates its own side's weight.
//
// Vector layout: displacements, forces and the damping diagonal are interleaved per global point,
// [ux0, uz0, ux1, uz1, ...] (n_dofs() = 2 n_points()); the mass is per point (n_points()).
//
// Kernel. Sum factorisation, templated on the degree (runtime dispatch 1..10; kernels/stiffness_kernel.hpp).
// Elements are visited in the mesh's order, in blocks of 16 consecutive elements; inside a block, 4 elements
// of the same kind are processed together, one per SIMD lane. Axis-aligned rectangles use a kernel that reads
// 3 numbers per point (αJw(λ+2μ), αJwλ, αJwμ) plus 2 per element; general quads read 7 per point (the 4
// inverse-Jacobian entries too). Identical coefficient blocks (equal elements) are stored once.
//
// Sweep and threads. The global points are numbered in first-encounter order of the elements (SpectralMesh),
// so a point is first touched by the block that introduces it and last touched a few element rows later: the
// time step is fused into the element sweep (prediction at the first touch, a = −M⁻¹ K u⁺ and the velocity
// correction at the last touch: sweep_time_step()), and each state array streams through memory once per
// step. With several threads, the blocks are cut into one contiguous range per thread; the points a range
// shares with the previous one are predicted before the sweep and their contributions from the later range
// are logged and added afterwards in sweep order. The order in which contributions are summed at every point
// is the single-thread order, whatever the thread count: results are bitwise reproducible.
//
// Energy. Each sweep can also return u_eᵀ K_e u_e summed per block (the elements' strain energies, a sum of
// non-negative terms): ½ Σ of them is ½ uᵀ K u without storing K u.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "cosim/common/material.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

namespace kernels {
struct SweepKernels;  // the sweep kernels of one degree (elastic_operator.cpp)
}

struct OperatorOptions {
  /// Boundary edges with these tags get the first-order Stacey (Clayton–Engquist) absorbing condition.
  std::vector<BoundaryTag> absorbing;
  /// Partition-of-unity weight α(x, z) ∈ (0, 1]; empty means α ≡ 1.
  std::function<double(double x, double z)> weight;
  /// Fewest elements per thread range (0 = automatic, 2048): smaller sweeps run on fewer threads.
  int min_elements_per_thread = 0;
  /// Empty, or one flag per element: the elements this rank owns (mesh_partition.hpp). The others are the halo
  /// of an MPI run: swept for the forces they give the owned elements' points, but left out of the strain
  /// energy (block_energy) and of the CFL spacing.
  std::vector<std::uint8_t> own_elements;
};

class ElasticOperator {
 public:
  using MaterialField = std::function<Material(double x, double z)>;
  /// The material element `element` models at its local GLL point `local_point` (j*(N+1) + i): a point on an
  /// edge may take a different material in each element holding it (each element's own side of an interface).
  using ElementPointMaterial = std::function<Material(int element, int local_point)>;

  /// One material per element of the mesh (element_materials.size() == mesh.n_elements()).
  ElasticOperator(const SpectralMesh& mesh, const std::vector<Material>& element_materials,
                  const OperatorOptions& options = {});
  /// Material evaluated at each GLL point (at the global point coordinates).
  ElasticOperator(const SpectralMesh& mesh, const MaterialField& material_at, const OperatorOptions& options = {});
  /// Material per element and local GLL point (called for every element point, again for the Stacey edges'
  /// elements: it must return the same value every time).
  ElasticOperator(const SpectralMesh& mesh, const ElementPointMaterial& material, const OperatorOptions& options = {});
  /// Homogeneous material.
  ElasticOperator(const SpectralMesh& mesh, const Material& material, const OperatorOptions& options = {});
  ~ElasticOperator();
  ElasticOperator(const ElasticOperator&) = delete;
  ElasticOperator& operator=(const ElasticOperator&) = delete;

  /// Elements per block of the sweep (4 SIMD batches): the unit of an MPI rank's halo (mesh_partition.hpp).
  static int block_elements();

  int degree() const { return degree_; }
  int n_points() const { return n_points_; }
  int n_dofs() const { return 2 * n_points_; }
  int n_elements() const { return n_elements_; }

  /// ku = K u (overwrites ku; both have n_dofs() entries and must not alias). Matrix-free, OpenMP over
  /// ranges of elements, no allocation after the first call with a given thread count. `block_energy`, when
  /// not null (n_blocks() entries), receives u_eᵀ K_e u_e summed over each block's elements. Not safe to call
  /// concurrently on one operator (the thread ranges keep scratch logs).
  void apply_stiffness(const double* u, double* ku, double* block_energy = nullptr) const;
  void apply_stiffness(const std::vector<double>& u, std::vector<double>& ku) const;

  /// What sweep_time_step() does besides a = −M⁻¹ K u⁺.
  struct StepOptions {
    double time_step = 0.0;  ///< dt, s
    /// First touch: u⁺ = u + dt v + dt²/2 a, v* = v + dt/2 a (CentralDifference::predict). Off: u is u⁺ already.
    bool predict = true;
    /// Last touch: v⁺ = v* + dt/2 a (CentralDifference::correct) at every point but the deferred ones.
    bool correct = false;
  };
  /// One fused sweep of a central-difference step: (predict,) a = −M⁻¹ K u⁺ at every point, (correct). u, v,
  /// a have n_dofs() entries (interleaved). The deferred points (set_deferred_points) get a = −M⁻¹ K u⁺ and
  /// keep v*: the caller adds its point terms there (source, Stacey) and corrects them. `block_energy` as
  /// for apply_stiffness (of u⁺). Same threading, ordering and concurrency rules as apply_stiffness.
  void sweep_time_step(double* u, double* v, double* a, const StepOptions& options, double* block_energy) const;
  /// Points whose velocity correction sweep_time_step() leaves to the caller (global point indices; replaces
  /// the previous set). The Stacey points are not deferred by default.
  void set_deferred_points(const std::vector<int>& points);

  /// Lumped mass per global point, Σ α ρ J w (kg per metre of thickness), and its inverse.
  const std::vector<double>& mass() const { return mass_; }
  const std::vector<double>& inverse_mass() const { return inverse_mass_; }
  /// α at each global point (where α jumps, the value of the function at the point itself; the integrands use
  /// each element's own side, see the header).
  const std::vector<double>& weight() const { return alpha_; }

  /// Diagonal Stacey damping per dof (interleaved like u), N·s/m per metre of thickness. On each absorbing
  /// edge the traction t = −ρ [vp (v·n) n + vs (v − (v·n) n)] is integrated with the edge GLL weights and the
  /// edge's exact (constant) outward normal n: C_xx = Σ α ρ w ds (vp n_x² + vs n_z²),
  /// C_zz = Σ α ρ w ds (vp n_z² + vs n_x²). The coupling term α ρ w ds (vp − vs) n_x n_z is dropped
  /// (zero on axis-aligned edges, where the diagonal is exact). Corner points sum both edges.
  const std::vector<double>& absorbing_damping() const { return damping_; }
  /// Power absorbed by the boundary, vᵀ C_abs v (W per metre of thickness).
  double absorbed_power(const double* v) const;

  /// ½ uᵀ K u, using `work` (n_dofs() entries) for K u.
  double strain_energy(const double* u, double* work) const;
  /// ½ uᵀ K u with an internal work buffer (allocated on first use; not safe to call concurrently).
  double strain_energy(const double* u) const;
  /// ½ vᵀ M v.
  double kinetic_energy(const double* v) const;

  /// min over elements of (smallest distance between neighbouring GLL points of the element / largest vp
  /// in the element), seconds. A CFL step is courant × this.
  double min_gll_spacing_over_vp() const { return min_spacing_over_vp_; }
  double cfl_time_step(double courant) const { return courant * min_spacing_over_vp_; }
  /// Largest eigenvalue of M⁻¹K by power iteration with a Rayleigh quotient (a lower bound that converges
  /// from below; the central-difference stability limit is dt < 2 / sqrt(λ_max)). Allocates 3 vectors.
  double max_eigenvalue_estimate(int iterations = 200, unsigned seed = 12345) const;

  /// Heap memory held by the operator (kernel data, mass, damping, α), bytes.
  std::size_t memory_bytes() const;
  /// Blocks of consecutive elements of the sweep (the entries of block_energy).
  int n_blocks() const { return static_cast<int>(block_batches_.size()) - 1; }
  /// Thread ranges a sweep uses when n_threads threads are available (1 for small meshes).
  int n_thread_ranges(int n_threads) const;

  /// Kernel lane layout (internal, exposed for the kernels): see elastic_operator.cpp.
  struct Batch {
    int n_lanes = 0;               ///< elements in this batch (1..8)
    int general = 0;               ///< 0: axis-aligned kernel, 1: general bilinear kernel
    std::size_t coef_offset = 0;   ///< first lane vector of this batch in coef_
    std::size_t ibool_offset = 0;  ///< first entry of this batch in lane_index_
  };

 private:
  using PointMaterial = ElementPointMaterial;
  struct Partition;
  enum class Mode { stiffness, acceleration, step };
  void build(const SpectralMesh& mesh, const PointMaterial& material, const OperatorOptions& options);
  const Partition& partition(int n_threads) const;
  void sweep(Mode mode, double* u, double* v, double* out, double dt, bool predict, double* block_energy) const;

  int degree_ = 0;
  int n_points_ = 0;
  int n_elements_ = 0;
  int min_elements_per_thread_ = 2048;
  std::vector<double> derivative_;   // (N+1)² GLL derivative matrix
  std::vector<Batch> batches_;
  std::vector<int> block_batches_;   // batches of block b: [block_batches_[b], block_batches_[b+1])
  std::vector<std::uint32_t> block_points_;  // block b first touches the points [block_points_[b], block_points_[b+1])
  std::vector<double> coef_;         // lane-interleaved kernel coefficients (8 doubles per lane vector)
  std::vector<double> energy_weight_;  // empty, or kLanes per batch: 1 for an own element's lane, 0 for a halo's
  std::vector<std::uint32_t> lane_index_;  // per batch: points_per_element × 8 point indices with flags
  std::vector<double> mass_, inverse_mass_, alpha_, damping_;
  double min_spacing_over_vp_ = 0.0;
  mutable std::vector<double> work_;
  const kernels::SweepKernels* kernels_ = nullptr;
  mutable std::uint64_t sweep_epoch_ = 0;  // sweeps so far (the thread ranges' synchronisation, elastic_operator.cpp)
  mutable std::mutex partition_mutex_;
  mutable std::vector<std::unique_ptr<Partition>> partitions_;  // by requested thread count, built on first use
};

}  // namespace cosim::sem
