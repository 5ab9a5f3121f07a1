#pragma once
// Geometric quadrilateral mesh (QuadMesh) and its spectral-element discretisation (SpectralMesh).
//
// Reference element [−1, 1]²: vertex 0 = (−1,−1), 1 = (+1,−1), 2 = (+1,+1), 3 = (−1,+1) (counter-clockwise).
// Local edges: 0 = v0→v1 (η = −1), 1 = v1→v2 (ξ = +1), 2 = v2→v3 (η = +1), 3 = v3→v0 (ξ = −1).
// GLL points of element e are numbered p = j*(N+1) + i, i along ξ and j along η.
// Geometry: bilinear from the 4 vertices, or, when QuadMesh::curved_nodes is not empty, the biquadratic map
// of a 9-node Lagrange quad (Gmsh type 10 node order: the 4 vertices, the midpoints of local edges 0..3, the
// centre), so that GLL points lie on curved edges.

#include <array>
#include <cstddef>
#include <memory>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "cosim/sem/gll.hpp"

namespace cosim::sem {

class ElementLocator;

/// What a boundary edge is. `interior_hole` marks the edges exposed by removing elements; `absorbing` and
/// `free_surface` are the edges of an unstructured (Gmsh) mesh, classified by their physical groups.
enum class BoundaryTag { left, right, bottom, top, interior_hole, absorbing, free_surface };

/// "left", "right", "bottom", "top", "interior_hole", "absorbing", "free_surface".
std::string to_string(BoundaryTag tag);

struct BoundaryEdge {
  int element = 0;     ///< element index
  int local_edge = 0;  ///< 0..3, see the convention above
  BoundaryTag tag = BoundaryTag::left;
};

/// The geometric map of an element at one reference point: position (m) and its reference derivatives.
struct MapPoint {
  double x = 0.0, z = 0.0;
  double x_xi = 0.0, x_eta = 0.0, z_xi = 0.0, z_eta = 0.0;
  [[nodiscard]] double jacobian() const { return x_xi * z_eta - x_eta * z_xi; }
};

/// Geometric factors of an element's map at one GLL point (see SpectralMesh::geometric_factors).
struct GeometricFactors {
  double xi_x = 0.0, xi_z = 0.0;    ///< ∂ξ/∂x, ∂ξ/∂z, 1/m
  double eta_x = 0.0, eta_z = 0.0;  ///< ∂η/∂x, ∂η/∂z, 1/m
  double jacobian = 0.0;            ///< J = x_ξ z_η − x_η z_ξ, m²
  double jacobian_weight = 0.0;     ///< J w_i w_j, m²
};

/// A mesh of quadrilaterals: 4-node (bilinear) or, with curved_nodes, 9-node (biquadratic) ones (gmsh_mesh.hpp
/// reads both from Gmsh). Topology (point sharing) comes from the 4 vertices only.
struct QuadMesh {
  std::vector<std::array<double, 2>> vertices;  ///< (x, z) of each vertex, m
  std::vector<std::array<int, 4>> elements;     ///< 4 vertex indices per element, counter-clockwise
  std::vector<BoundaryEdge> boundary_edges;     ///< tagged boundary edges
  /// Empty (bilinear elements) or one entry per element: (x, z) of the midpoints of local edges 0..3 and of
  /// the centre, m. Two elements sharing an edge must give it the same midpoint.
  std::vector<std::array<std::array<double, 2>, 5>> curved_nodes;

  int n_vertices() const { return static_cast<int>(vertices.size()); }
  int n_elements() const { return static_cast<int>(elements.size()); }
  bool is_curved() const { return !curved_nodes.empty(); }

  /// Bilinear or biquadratic map of `element` at reference (ξ, η) ∈ [−1, 1]².
  MapPoint map(int element, double xi, double eta) const;

  /// Checks indices, that edges refer to existing elements and, for bilinear elements, a positive Jacobian at
  /// the 4 corners (which for a bilinear quad means positive everywhere). Curved elements are checked at
  /// their GLL points by SpectralMesh. Throws cosim::Error naming the first offending element.
  void validate() const;
};

/// Structured mesh of [xmin, xmax] × [zmin, zmax] with nx × nz equal rectangles, element (ix, iz) having
/// index iz*nx + ix (row-major from the bottom-left). `removed`, when not empty, has nx*nz entries;
/// removed[iz*nx + ix] = true deletes that element (a hole). Edges on the outer box are tagged
/// left/right/bottom/top; edges exposed by removed elements are tagged interior_hole. Unused vertices are
/// dropped and elements are renumbered in row-major order of the kept ones.
QuadMesh make_rectangle_mesh(double xmin, double xmax, double zmin, double zmax, int nx, int nz,
                             const std::vector<bool>& removed = {});

/// Spectral-element discretisation of a QuadMesh at polynomial degree N: global numbering of GLL points
/// (shared between elements by topology, not by coordinate comparison), coordinates, geometric factors
/// and point location. Throws cosim::Error naming the element, the GLL point and its position when the
/// Jacobian is not positive at a GLL point (an inverted or degenerate element).
class SpectralMesh {
 public:
  SpectralMesh(QuadMesh mesh, int degree);

  int degree() const { return basis_.degree; }
  int points_per_side() const { return basis_.degree + 1; }
  int points_per_element() const { return (basis_.degree + 1) * (basis_.degree + 1); }
  int n_elements() const { return quad_.n_elements(); }
  int n_points() const { return n_points_; }
  const GllBasis& basis() const { return basis_; }
  const QuadMesh& quad_mesh() const { return quad_; }

  /// ibool[e * points_per_element() + j*(N+1) + i]: global index of local point (i, j) of element e.
  const std::vector<int>& ibool() const { return ibool_; }
  int global_index(int element, int i, int j) const {
    return ibool_[static_cast<std::size_t>(element) * points_per_element() + j * (basis_.degree + 1) + i];
  }
  /// The numbering of every SpectralMesh of `quad` at `degree` (first encounter in element order): fills
  /// `ibool` as ibool() and returns the number of points. (An MPI rank numbers its part's points with it in the
  /// whole mesh's order: sem_model.cpp.)
  static int number_gll_points(const QuadMesh& quad, int degree, std::vector<int>& ibool);
  /// Coordinates of the global points, m.
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& z() const { return z_; }

  /// Geometric factors of element e at its GLL points (points_per_element() entries, indexed like ibool:
  /// j*(N+1) + i): ∂ξ/∂x, ∂ξ/∂z, ∂η/∂x, ∂η/∂z, the Jacobian determinant J and J·w_i·w_j. They are not stored
  /// (six doubles per element point were 3/4 of the mesh's memory): each call recomputes them from the
  /// element's map, with the same arithmetic every time, so repeated calls give identical values.
  void geometric_factors(int element, GeometricFactors* out) const;
  /// J·w_i·w_j at local point `local_point` of element e (the quadrature weight of ∫ f dA), m².
  double jacobian_weight(int element, int local_point) const;

  /// True when element e is an axis-aligned rectangle with v0 bottom-left (∂ξ/∂z = ∂η/∂x = 0 and the
  /// Jacobian is constant, to round-off): the operator uses a cheaper kernel for those.
  bool is_axis_aligned(int element) const { return axis_aligned_[element] != 0; }

  /// Geometric map (bilinear or biquadratic) of element e at reference (ξ, η).
  std::array<double, 2> map_to_physical(int element, double xi, double eta) const;

  struct Location {
    int element = -1;
    double xi = 0.0;
    double eta = 0.0;
  };
  /// Element containing (x, z) and the reference coordinates (Newton inversion of the geometric map).
  /// A point on an edge shared by several elements resolves to the lowest element index. Throws
  /// cosim::Error naming the point and the mesh bounding box when the point is outside the mesh (this
  /// includes holes).
  Location locate(double x, double z) const;

  /// (global point, weight) pairs of the tensor-product Lagrange basis at (x, z): u(x, z) = Σ w u_g, and a
  /// point force f at (x, z) contributes F_g += w f (the exact weak form of a Dirac force).
  std::vector<std::pair<int, double>> interpolation_weights(double x, double z) const;

  /// Every element holding (x, z) (one inside an element, two on an edge, up to four or more at a vertex),
  /// in increasing element order, with `subtended_angle` the angle (rad) the element's closure subtends at
  /// the point: 2π inside, π on an edge, the angle between its two edges at a vertex (from the tangents of
  /// the geometric map there). Throws cosim::Error (as locate()) when the point is outside the mesh.
  struct Holder {
    Location location;
    double subtended_angle = 0.0;
  };
  std::vector<Holder> locate_all(double x, double z) const;

  /// Physical gradient of the basis function of a global point at a source point, 1/m.
  struct BasisGradient {
    int point = 0;
    double d_dx = 0.0;  ///< ∂φ_g/∂x
    double d_dz = 0.0;  ///< ∂φ_g/∂z
  };
  /// ∇φ_g(x, z) for every global point g whose basis function is not identically zero near (x, z), sorted by
  /// g: the gradients a moment-tensor source needs (F_g = M·∇φ_g, sem_model.hpp). Inside an element these are
  /// that element's; on an edge or vertex, where ∇φ_g jumps, the one-sided gradients of the elements holding the
  /// point are averaged with weights proportional to their subtended angles (the limit of a radially
  /// symmetric mollified Dirac: halves on a straight edge, quarters at a vertex of a structured mesh). Each
  /// one-sided gradient reproduces a linear field's gradient exactly on straight-sided elements (and on
  /// curved ones at degree ≥ 2), so the average does too. Throws cosim::Error outside the mesh.
  std::vector<BasisGradient> basis_gradients(double x, double z) const;

  /// Bounding box {xmin, xmax, zmin, zmax} of the mesh.
  std::array<double, 4> bounding_box() const { return bbox_; }

  /// Heap memory held by this object, bytes.
  std::size_t memory_bytes() const;

 private:
  void number_points();
  void compute_geometry();
  GeometricFactors factors_at(int element, int i, int j) const;

  QuadMesh quad_;
  GllBasis basis_;
  int n_points_ = 0;
  std::vector<int> ibool_;
  std::vector<double> x_, z_;
  std::vector<std::uint8_t> axis_aligned_;
  std::vector<std::array<double, 4>> element_bbox_;
  std::array<double, 4> bbox_{};
  std::shared_ptr<const ElementLocator> locator_;  ///< buckets over the element boxes (shared by copies)
};

}  // namespace cosim::sem
