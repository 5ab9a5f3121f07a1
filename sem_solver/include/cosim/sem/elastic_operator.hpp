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
// Kernel. Sum factorisation, templated on the degree (runtime dispatch 1..10). Elements are grouped in
// blocks of consecutive elements; the blocks are greedily coloured so that blocks of one colour share no
// GLL point, and one thread processes a whole block: the scatter needs no atomics, and the order in which
// contributions are summed is independent of the number of threads (results are bitwise reproducible).
// Inside a block, 4 elements of the same kind are processed together, one per SIMD lane. Axis-aligned
// rectangles use a kernel that reads 3 numbers per point (αJw(λ+2μ), αJwλ, αJwμ) plus 2 per element;
// general bilinear quads read 7 per point (the 4 inverse-Jacobian entries too).

#include <cstddef>
#include <functional>
#include <vector>

#include "cosim/common/material.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

struct OperatorOptions {
  /// Boundary edges with these tags get the first-order Stacey (Clayton–Engquist) absorbing condition.
  std::vector<BoundaryTag> absorbing;
  /// Partition-of-unity weight α(x, z) ∈ (0, 1]; empty means α ≡ 1.
  std::function<double(double x, double z)> weight;
  /// Elements per colouring block (0 = automatic, min(512, max(8, n_elements/32))).
  int block_size = 0;
};

class ElasticOperator {
 public:
  using MaterialField = std::function<Material(double x, double z)>;

  /// One material per element of the mesh (element_materials.size() == mesh.n_elements()).
  ElasticOperator(const SpectralMesh& mesh, const std::vector<Material>& element_materials,
                  const OperatorOptions& options = {});
  /// Material evaluated at each GLL point (at the global point coordinates).
  ElasticOperator(const SpectralMesh& mesh, const MaterialField& material_at, const OperatorOptions& options = {});
  /// Homogeneous material.
  ElasticOperator(const SpectralMesh& mesh, const Material& material, const OperatorOptions& options = {});

  int degree() const { return degree_; }
  int n_points() const { return n_points_; }
  int n_dofs() const { return 2 * n_points_; }
  int n_elements() const { return n_elements_; }

  /// ku = K u (overwrites ku; both have n_dofs() entries and must not alias). Matrix-free, OpenMP over
  /// blocks of elements, no allocation.
  void apply_stiffness(const double* u, double* ku) const;
  void apply_stiffness(const std::vector<double>& u, std::vector<double>& ku) const;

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
  int n_blocks() const { return static_cast<int>(block_batches_.size()) - 1; }
  int n_colours() const { return static_cast<int>(colour_blocks_.size()) - 1; }

  /// Kernel lane layout (internal, exposed for the kernels): see elastic_operator.cpp.
  struct Batch {
    int n_lanes = 0;               ///< elements in this batch (1..4)
    int general = 0;               ///< 0: axis-aligned kernel, 1: general bilinear kernel
    std::size_t coef_offset = 0;   ///< first lane vector of this batch in coef_
    std::size_t ibool_offset = 0;  ///< first entry of this batch in lane_ibool_
  };

 private:
  using PointMaterial = std::function<Material(int element, int local_point)>;
  void build(const SpectralMesh& mesh, const PointMaterial& material, const OperatorOptions& options);

  int degree_ = 0;
  int n_points_ = 0;
  int n_elements_ = 0;
  std::vector<double> derivative_;  // (N+1)² GLL derivative matrix
  std::vector<Batch> batches_;
  std::vector<int> block_batches_;  // batches of block b: [block_batches_[b], block_batches_[b+1])
  std::vector<int> colour_blocks_;  // blocks of colour c: [colour_blocks_[c], colour_blocks_[c+1]) (blocks sorted)
  std::vector<double> coef_;        // lane-interleaved kernel coefficients (4 doubles per lane vector)
  std::vector<int> lane_ibool_;     // per batch: points_per_element × 4 global indices
  std::vector<double> mass_, inverse_mass_, alpha_, damping_;
  double min_spacing_over_vp_ = 0.0;
  mutable std::vector<double> work_;
  using BlockKernel = void (*)(const ElasticOperator::Batch* batches, int n_batches, const double* coef,
                               const int* lane_ibool, const double* derivative, const double* u, double* ku);
  BlockKernel kernel_ = nullptr;
};

}  // namespace cosim::sem
