#pragma once
// The partition of unity of the bridging zone (seed eqs. 4, 5 and 13; DESIGN §3), one function of position
// evaluated identically by both solvers: α1 weights the SEM (continuum) energy, α2 = 1 − α1 the DEM's.
//
// Geometry: the DEM patch P is a convex polygon (a rectangle is the common case). Each side of P is either an
// interface side (it lies inside the medium and faces the SEM) or a free-surface side (it lies on the model's
// traction-free boundary: no band along it). The depth of a point of P is its distance to the nearest interface
// side's line, d(x) = min_k n_k·(x − p_k) over the interface sides k (n_k the inward unit normal, p_k a point of
// side k); inside a convex polygon this is the distance to those sides. The bridging band Ω_c is 0 ≤ d ≤ w along
// the interface sides; Γ2 is P's interface boundary (d = 0, where the DEM ends), Γ1 the inner edge of the band
// (d = w); the inner region Q = {d > w} is the DEM-only region, where the SEM cuts its hole out of every element
// lying wholly inside it (docs/COUPLING.md, "Patches of any shape"). With that d:
//   outside P:           α1 = 1                   (SEM only)
//   in the band, d ≤ w:  constant:  α1 = value;   linear ramp:  α1 = (1 − α_min) − (1 − 2 α_min) d / w
//   deeper (d > w):      α1 = 0 where the SEM has its hole; the SEM's elements that straddle Γ1 keep α1 at its
//                        Γ1 value (α_min, or the constant) in their part of Q, and the DEM takes α2 = 1 − α1
//                        there: the point owner asks the point receiver which of its deep points it covers
//                        (docs/PROTOCOL.md, CoverageQuery).
// Both weights stay ≥ α_min > 0 wherever both models are present (DESIGN: α1, α2 > 0 on Ω_c).
//
// Where the Lagrange multipliers sit (the point owner's points, `multipliers` below): on Γ = Γ1 ∪ Γ2 only, as in
// the seed (§3.2) and DESIGN §3, or at every point where both models are present, as in the bridging-domain
// method (Xiao and Belytschko, Comput. Methods Appl. Mech. Engrg. 193, 2004). docs/COUPLING.md compares the two.

#include <array>
#include <string>
#include <vector>

namespace cosim {

enum class WeightProfile { constant, linear_ramp };

/// Which of the point owner's points carry multipliers.
enum class MultiplierPlacement {
  edges,  ///< the points on Γ1 and Γ2 (the seed's and DESIGN's choice)
  band    ///< every point where both models are present (the band, and the SEM's part of Q): tied over the overlap
};

struct PartitionOfUnity {
  /// The patch P: a convex polygon, counter-clockwise (x right, z up) vertices (x, z), m. Side k runs from
  /// vertex k to vertex k + 1 (mod n).
  std::vector<std::array<double, 2>> vertices;
  /// Per side: true when the side lies on the model's free surface (not an interface: no band along it).
  std::vector<bool> free_surface;
  /// Per side: its name in messages ("left", "bottom", "right", "top" for a rectangle, "k" for polygon side k).
  std::vector<std::string> side_names;
  double overlap_width = 0.0;  ///< w, m
  WeightProfile profile = WeightProfile::linear_ramp;
  double constant_value = 0.5;  ///< α1 in the band for the constant profile, in (0, 1)
  double minimum = 0.05;        ///< α_min for the ramp, in (0, 0.5)
  /// Built in code: edges unless set; read from [coupling.overlap] (parse_overlap): band unless set.
  MultiplierPlacement multipliers = MultiplierPlacement::edges;
  /// Where it was read ("file:line:column [coupling.overlap]"), for messages; empty when built in code.
  std::string origin;

  /// The rectangle [xmin, xmax] × [zmin, zmax], sides named "bottom", "right", "top", "left" (in that order,
  /// counter-clockwise from (xmin, zmin)); the sides named in `free_surface_sides` lie on the free surface.
  static PartitionOfUnity rectangle(double xmin, double xmax, double zmin, double zmax,
                                    const std::vector<std::string>& free_surface_sides = {});
  /// A convex polygon; side k from vertex k to k + 1 is named "k"; `free_surface_sides` lists side indices.
  static PartitionOfUnity polygon(std::vector<std::array<double, 2>> vertices,
                                  const std::vector<int>& free_surface_sides = {});

  [[nodiscard]] std::size_t n_sides() const { return vertices.size(); }
  /// n_k·(x − p_k) for side k: the signed distance (m) to the line of side k, positive on P's side.
  [[nodiscard]] double distance_to_side_line(std::size_t side, double x, double z) const;
  /// Distance (m) from (x, z) inside P to Γ2 (the nearest interface side), inwards; negative outside P (then
  /// the signed distance to the nearest side whose line the point is beyond).
  [[nodiscard]] double depth_in_patch(double x, double z) const;
  /// α1(x, z): the SEM's weight, 0 in Q (d > w; the SEM weights its elements straddling Γ1 with
  /// inner_continuum_weight() there).
  [[nodiscard]] double continuum_weight(double x, double z) const;
  /// α2(x, z) = 1 − α1(x, z) where the DEM exists (inside P), 0 outside; 1 in Q.
  [[nodiscard]] double discrete_weight(double x, double z) const;
  /// True where only the DEM lives (d > w): the SEM removes elements lying entirely there.
  [[nodiscard]] bool in_discrete_only_region(double x, double z) const;
  /// α1 on Γ1 seen from the band: α_min for the ramp, the constant otherwise. The SEM keeps it in the part of
  /// Q its elements straddling Γ1 cover, and the DEM takes 1 − it at its particles there.
  [[nodiscard]] double inner_continuum_weight() const;
  /// α1 on Γ2 seen from the band: 1 − α_min for the ramp, the constant otherwise.
  [[nodiscard]] double outer_continuum_weight() const;
  /// α2 on Γ2 (α_min for the ramp, 1 − the constant) and on Γ1 (1 − α_min, or 1 − the constant), each written
  /// once so that both solvers compute the same bits.
  [[nodiscard]] double outer_discrete_weight() const;
  [[nodiscard]] double inner_discrete_weight() const;

  /// The largest depth inside P (m): the radius of the largest disc in P clear of the interface sides (the free
  /// sides may cut it). The band must be narrower.
  [[nodiscard]] double max_depth() const;
  /// {xmin, xmax, zmin, zmax} of P, m.
  [[nodiscard]] std::array<double, 4> bounding_box() const;
  /// "the rectangle [300, 900] x [-400, 0] m (free surface: top)" or "the polygon (x, z) ... m (free surface: 2)".
  [[nodiscard]] std::string describe() const;
  /// "side 'top' from (300, 0) to (900, 0) m".
  [[nodiscard]] std::string describe_side(std::size_t side) const;
  /// True for the axis-aligned rectangle of rectangle().
  [[nodiscard]] bool is_rectangle() const;

  /// Throws cosim::Error for fewer than 3 vertices, a non-finite coordinate, a polygon that is not convex or
  /// not counter-clockwise, no interface side, w ≤ 0, a band as wide as the patch's depth (no DEM-only region),
  /// or weights out of range. The message names the problem and the fix.
  void validate() const;
};

class ConfigTable;

/// The patch and its bridging band from a configuration table ([coupling.overlap]: type "rectangle" with xmin, xmax,
/// zmin, zmax, or "polygon" with [[vertices]]; free_surface; width; profile; minimum or value; multipliers),
/// validated; errors name the file, line and key.
PartitionOfUnity parse_overlap(ConfigTable table);

}  // namespace cosim
