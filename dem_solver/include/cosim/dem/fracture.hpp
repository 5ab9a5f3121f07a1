#pragma once
// Link failure from the medium's fracture parameters: the tensile strength σt (Pa) and the mode-I fracture energy
// Gc (J/m², energy per unit crack area, i.e. J/m per m of crack length in 2-D) give the peak force F0 and the final
// opening δf of the linear softening law of the links (link_kernels.hpp), so that a crack dissipates Gc per unit
// length whatever the particle spacing.
//
// Triangular lattice of spacing a (rows along x, rows √3 a / 2 apart, central links kn = 4μ/√3, ν = 1/4), and a
// crack between two rows:
//   links crossing the gap   each particle of the upper row has two links to the row below, at ±60° from x:
//                            2 / a of them per unit length of crack;
//   strength                 a uniform stress σ normal to the rows is carried across the gap by these links alone
//                            (those along the rows are parallel to it): (2/a) F sin 60° = σ, F = σ a / √3. The
//                            links reach F0 when σ = σt:  F0 = σt a / √3;
//   fracture energy          a link has dissipated ½ F0 δf when it breaks, a crack (2/a) ½ F0 δf per unit length;
//                            this is Gc for  δf = Gc a / F0 = √3 Gc / σt  (independent of a);
//   softening exists         when δf exceeds the onset opening δ0 = F0 / kn = σt a / (4μ), i.e. for
//                            a < 4√3 μ Gc / σt² (≈ 2.8 E Gc / σt² at ν = 1/4); the links along the region's
//                            edges have half that kn, so twice δ0: a < 2√3 μ Gc / σt² for them, the limit
//                            enforced (coarser packings are refused).
// A crack across the rows instead (along z) cuts 4/(√3 a) links per unit length: up to 2/√3 = 1.15 Gc, the
// lattice's own anisotropy. The softening law needs central links: the Voronoi packing (normal and shear links)
// fails by the brittle thresholds only.

#include "cosim/common/material.hpp"
#include "cosim/dem/link_operator.hpp"

namespace cosim::dem {

/// F0 and δf of the triangular lattice of `spacing` (m) in `material` (ν = 1/4) for σt = `tensile_strength` (Pa)
/// and Gc = `fracture_energy` (J/m²). Throws cosim::Error for a non-positive value or a spacing at or beyond the
/// snap-back limit of the edge links 2√3 μ Gc / σt², naming that limit.
BreakingThresholds lattice_linear_softening(double tensile_strength, double fracture_energy, double spacing,
                                            const Material& material);

}  // namespace cosim::dem
