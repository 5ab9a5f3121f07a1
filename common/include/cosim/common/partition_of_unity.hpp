#pragma once
// The partition of unity of the bridging zone (seed eqs. 4, 5 and 13; DESIGN §3), one function of position
// evaluated identically by both solvers: α1 weights the SEM (continuum) energy, α2 = 1 − α1 the DEM's.
//
// Geometry: the DEM patch is the rectangle P = [xmin, xmax] × [zmin, zmax]; the overlap Ω_c is the band of
// width w inside P along its sides that face the SEM (the top side is excluded when it lies on the free
// surface). Γ2 is the patch's boundary (where the DEM ends), Γ1 the inner edge of the band (where the SEM
// ends: the SEM has a hole inside it). With d the distance from a point of P to Γ2, measured inwards:
//   outside P:           α1 = 1                   (SEM only)
//   in the band, d ≤ w:  constant:  α1 = value;   linear ramp:  α1 = (1 − α_min) − (1 − 2 α_min) d / w
//   deeper (d > w):      α1 = 0                   (DEM only: the SEM's hole)
// Both weights stay ≥ α_min > 0 in the band (DESIGN: α1, α2 > 0 on Ω_c).
//
// Where the Lagrange multipliers sit (the point owner's points, `multipliers` below): on Γ = Γ1 ∪ Γ2 only, as in
// the seed (§3.2) and DESIGN §3, or at every point of the band, as in the bridging-domain method (Xiao and
// Belytschko, Comput. Methods Appl. Mech. Engrg. 193, 2004). docs/COUPLING.md compares the two.

#include <string>

namespace cosim {

enum class WeightProfile { constant, linear_ramp };

/// Which of the point owner's points carry multipliers.
enum class MultiplierPlacement {
  edges,  ///< the points on Γ1 and Γ2 (the seed's and DESIGN's choice)
  band    ///< every point of the band, 0 ≤ d ≤ w: the models are tied over the whole overlap
};

struct PartitionOfUnity {
  double xmin = 0.0, xmax = 0.0, zmin = 0.0, zmax = 0.0;  ///< the DEM patch P, m
  double overlap_width = 0.0;                             ///< w, m
  bool top_on_free_surface = true;                        ///< the top side of P is not an interface
  WeightProfile profile = WeightProfile::linear_ramp;
  double constant_value = 0.5;  ///< α1 in the band for the constant profile, in (0, 1)
  double minimum = 0.05;        ///< α_min for the ramp, in (0, 0.5)
  MultiplierPlacement multipliers = MultiplierPlacement::edges;

  /// Distance (m) from (x, z) inside P to Γ2, inwards; negative outside P.
  [[nodiscard]] double depth_in_patch(double x, double z) const;
  /// α1(x, z): the SEM's weight.
  [[nodiscard]] double continuum_weight(double x, double z) const;
  /// α2(x, z) = 1 − α1(x, z) where the DEM exists (inside P), 0 outside.
  [[nodiscard]] double discrete_weight(double x, double z) const;
  /// True where only the DEM lives (d > w): the SEM removes elements lying entirely there.
  [[nodiscard]] bool in_discrete_only_region(double x, double z) const;

  /// Throws cosim::Error for an empty patch, w ≤ 0, w too wide for the patch, or weights out of range.
  void validate() const;
};

}  // namespace cosim
