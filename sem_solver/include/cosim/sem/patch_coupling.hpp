#pragma once
// The SEM as the patch of the bridging zone (the point owner, in place of the DEM; DESIGN §2-3, issue 4 item 6):
// its mesh is the patch P of [coupling.overlap] itself, with no hole. What the DEM participant does with its
// particles, this does with its GLL points:
//   weight: α2 = 1 − α1 (1 in the DEM-only region, the band's complement in Ω_c), each element taking its own
//   side's value at its edge points;
//   multipliers: the GLL points lying on Γ2 (P's edges facing the other model, depth 0) or on Γ1 (the other
//   model's hole edge, depth w), so C2 = −selection and H2 = C2 M2⁻¹ C2ᵀ = diag(1/m) with the α2-weighted masses.
// The DEM takes its particles within one spacing of Γ on the band's side; a GLL mesh can put points exactly on
// Γ, and this requires it (element size and degree such that x = xmin + w, x = xmax − w, z = zmin + w are GLL
// lines: e.g. 8 m elements of degree 4 put their midpoints on Γ1 for w = 60 m), so both models meet at the same
// places.
// Geometry only: no I/O.

#include <vector>

#include "cosim/common/partition_of_unity.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim::sem {

/// α2(x, z) at a GLL point of the patch, `tolerance` (m) absorbing the round-off of the point coordinates.
/// Points on Γ2 (depth ≤ 0) and on Γ1 (depth = w) take the band's value (never 0). The operator integrates each
/// element with its own side's α at its edge points (the limit from inside the element, ElasticOperator), so
/// where Γ1 lies on element edges a DEM-only element keeps α2 = 1 there; where Γ1 runs inside elements (the
/// midlines of the 8 m elements of configs/lamb_coupled_sem_sem*.toml) its GLL points take this value in the
/// elements that straddle it, which GLL does not integrate exactly (docs/COUPLING.md).
[[nodiscard]] double patch_weight(const PartitionOfUnity& overlap, double x, double z, double tolerance);

/// The GLL points of `mesh` on Γ = Γ1 ∪ Γ2 (within `tolerance`, m), in increasing global index.
struct PatchInterface {
  std::vector<int> points;
  std::size_t n_on_gamma1 = 0;
  std::size_t n_on_gamma2 = 0;
};

/// Throws cosim::Error naming `source_file` for `multipliers = "band"` (not available here), and when a side of Γ1 (the left, right and bottom lines of the hole,
/// and the top line when P's top is not on the free surface) passes through no GLL point of `mesh`.
[[nodiscard]] PatchInterface select_patch_interface(const SpectralMesh& mesh, const PartitionOfUnity& overlap,
                                                    double tolerance, const std::string& source_file);

}  // namespace cosim::sem
