#pragma once
// Local time stepping of the SEM: a fine region of elements advanced at the level step δt, the rest of the mesh
// at the coarse step Δt = r δt (issue 15; docs/THEORY.md, "Each model at its own time step").
//
// The scheme is an impulse (r-RESPA) splitting of the element forces, K = K_fine + K_coarse, over the elements:
//   v ← v + Δt/2 M⁻¹ f_coarse(u)                   at the slow points (touched by a coarse element)
//   r times: one central-difference level of δt with the fine elements' forces only (the coupled run's level:
//            predict, free acceleration, multipliers, correct); the points on no fine element drift, u ← u + Δt v
//            once at the end (their velocity is constant over the fine levels)
//   v ← v + Δt/2 M⁻¹ f_coarse(u⁺)
// f_coarse = −K_coarse u (+ the source, if it lies on coarse points, and the Stacey damping, which the fine region
// must not touch). M is the whole mesh's lumped mass at every point. The step is symplectic (each stage is a
// kick or a drift of one part of a split Hamiltonian): no energy drift, the energy error bounded at O(Δt²).
// In a coupled run the fine region holds every point C1 touches plus one layer of elements beyond, so that the
// coarse kicks never move a tied point: the ties then hold at every fine level exactly as in the single-rate
// scheme, and the 1-D study (scripts/multirate_stability.py) finds the step's spectral radius 1 to round-off at
// every ratio and Courant number tried (without the layer, a kick on the tied points grows by 4e-3..1.5e-2 a step).
//
// K_fine u comes from an operator built on the fine elements alone (a sub-mesh with the same geometry, materials
// and weights); K_coarse u at the slow points is the whole operator's K u less K_fine u at the points the fine
// region shares with the coarse one (elsewhere K_coarse u = K u: the whole mesh's sums, unchanged).

#include <cstdint>
#include <memory>
#include <vector>

#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

class LocalTimeStepping {
 public:
  /// `fine_elements`: one flag per element of `mesh` (at least one set, at least one clear). `material` and
  /// `options` as for the whole operator (options.absorbing is ignored: the fine region may not touch a Stacey
  /// edge, which the caller checks).
  LocalTimeStepping(const SpectralMesh& mesh, const std::vector<std::uint8_t>& fine_elements, int ratio,
                    const ElasticOperator::ElementPointMaterial& material, const OperatorOptions& options);

  [[nodiscard]] int ratio() const { return ratio_; }
  /// The whole mesh's points on a fine element (increasing): they step at δt.
  [[nodiscard]] const std::vector<int>& fine_points() const { return fine_points_; }
  /// The points on a coarse element (increasing): they take the coarse kicks.
  [[nodiscard]] const std::vector<int>& slow_points() const { return slow_points_; }
  /// The slow points on no fine element: they drift through the fine levels.
  [[nodiscard]] const std::vector<int>& coarse_only_points() const { return coarse_only_points_; }
  [[nodiscard]] bool is_fine_point(int point) const { return fine_flag_[static_cast<std::size_t>(point)] != 0; }
  [[nodiscard]] bool is_slow_point(int point) const { return slow_flag_[static_cast<std::size_t>(point)] != 0; }
  [[nodiscard]] int n_fine_elements() const { return fine_mesh_->n_elements(); }

  /// K_fine u at the fine points (u: the whole mesh's displacement), kept for coarse_stiffness(); writes
  /// −K_fine u / M into `acceleration` at the fine points (inverse_mass: the whole mesh's, per point).
  void fine_acceleration(const double* u, const std::vector<double>& inverse_mass, double* acceleration);
  /// ku (the whole operator's K u) less the last fine_acceleration()'s K_fine u at the fine points: K_coarse u.
  void subtract_fine_stiffness(double* ku) const;
  /// K_coarse y for the power iteration (y and ky: the whole mesh's dofs; `whole` the whole operator).
  void apply_coarse_stiffness(const ElasticOperator& whole, const double* y, double* ky);

  [[nodiscard]] std::size_t memory_bytes() const;

 private:
  int ratio_ = 1;
  std::unique_ptr<SpectralMesh> fine_mesh_;
  std::unique_ptr<ElasticOperator> fine_operator_;
  std::vector<int> fine_to_whole_;  ///< fine mesh point → whole mesh point
  /// fine_u_ = the whole mesh's two-component field at the fine region's points.
  void gather_fine(const double* whole);

  std::vector<int> fine_points_, slow_points_, coarse_only_points_;
  std::vector<std::uint8_t> fine_flag_, slow_flag_;
  std::vector<double> fine_u_, fine_ku_;
};

}  // namespace cosim::sem
