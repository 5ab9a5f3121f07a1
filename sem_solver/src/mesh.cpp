#include "cosim/sem/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "cosim/common/error.hpp"
#include "cosim/sem/element_locator.hpp"

namespace cosim::sem {

std::string to_string(BoundaryTag tag) {
  switch (tag) {
    case BoundaryTag::left: return "left";
    case BoundaryTag::right: return "right";
    case BoundaryTag::bottom: return "bottom";
    case BoundaryTag::top: return "top";
    case BoundaryTag::interior_hole: return "interior_hole";
    case BoundaryTag::absorbing: return "absorbing";
    case BoundaryTag::free_surface: return "free_surface";
  }
  return "unknown";
}

namespace {

// Bilinear shape functions and their reference derivatives at (ξ, η).
void shape(double xi, double eta, double* n, double* dn_dxi, double* dn_deta) {
  n[0] = 0.25 * (1 - xi) * (1 - eta);
  n[1] = 0.25 * (1 + xi) * (1 - eta);
  n[2] = 0.25 * (1 + xi) * (1 + eta);
  n[3] = 0.25 * (1 - xi) * (1 + eta);
  dn_dxi[0] = -0.25 * (1 - eta);
  dn_dxi[1] = 0.25 * (1 - eta);
  dn_dxi[2] = 0.25 * (1 + eta);
  dn_dxi[3] = -0.25 * (1 + eta);
  dn_deta[0] = -0.25 * (1 - xi);
  dn_deta[1] = -0.25 * (1 + xi);
  dn_deta[2] = 0.25 * (1 + xi);
  dn_deta[3] = 0.25 * (1 - xi);
}

// 1-D quadratic Lagrange polynomials on the nodes −1, 0, +1 and their derivatives.
void quadratic(double s, double* l, double* dl) {
  l[0] = 0.5 * s * (s - 1.0);
  l[1] = (1.0 - s) * (1.0 + s);
  l[2] = 0.5 * s * (s + 1.0);
  dl[0] = s - 0.5;
  dl[1] = -2.0 * s;
  dl[2] = s + 0.5;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

}  // namespace

MapPoint QuadMesh::map(int element, double xi, double eta) const {
  const auto& v = elements[static_cast<std::size_t>(element)];
  MapPoint p;
  if (curved_nodes.empty()) {
    double n[4];
    double dn_dxi[4];
    double dn_deta[4];
    shape(xi, eta, n, dn_dxi, dn_deta);
    // The derivatives from the vertices' offsets to vertex 0 (the shape functions' derivatives sum to zero): the
    // same for two elements equal up to a translation whose offsets are equal, whatever their position. The
    // operator then gets bitwise equal coefficients for them, stores them once, and an MPI rank's part of a mesh
    // computes what the whole mesh does (elastic_operator.cpp, mesh_partition.hpp).
    const auto& origin = vertices[static_cast<std::size_t>(v[0])];
    for (int a = 0; a < 4; ++a) {
      const auto& c = vertices[static_cast<std::size_t>(v[a])];
      p.x += n[a] * c[0];
      p.z += n[a] * c[1];
      if (a == 0) continue;
      const double dx = c[0] - origin[0], dz = c[1] - origin[1];
      p.x_xi += dn_dxi[a] * dx;
      p.x_eta += dn_deta[a] * dx;
      p.z_xi += dn_dxi[a] * dz;
      p.z_eta += dn_deta[a] * dz;
    }
    return p;
  }
  // 9-node Lagrange quad: node (a, b) of the 3×3 grid (a along ξ, b along η, 0/1/2 at −1/0/+1).
  const auto& mid = curved_nodes[static_cast<std::size_t>(element)];
  const std::array<double, 2>* grid[3][3] = {
      {&vertices[static_cast<std::size_t>(v[0])], &mid[3], &vertices[static_cast<std::size_t>(v[3])]},
      {&mid[0], &mid[4], &mid[2]},
      {&vertices[static_cast<std::size_t>(v[1])], &mid[1], &vertices[static_cast<std::size_t>(v[2])]}};
  double lx[3], dlx[3], lz[3], dlz[3];
  quadratic(xi, lx, dlx);
  quadratic(eta, lz, dlz);
  const auto& origin = *grid[0][0];  // derivatives from the offsets to vertex 0, as above
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      const auto& c = *grid[a][b];
      const double n = lx[a] * lz[b];
      const double n_xi = dlx[a] * lz[b];
      const double n_eta = lx[a] * dlz[b];
      p.x += n * c[0];
      p.z += n * c[1];
      const double dx = c[0] - origin[0], dz = c[1] - origin[1];
      p.x_xi += n_xi * dx;
      p.x_eta += n_eta * dx;
      p.z_xi += n_xi * dz;
      p.z_eta += n_eta * dz;
    }
  }
  return p;
}

void QuadMesh::validate() const {
  const int nv = n_vertices();
  if (!curved_nodes.empty() && curved_nodes.size() != elements.size())
    throw Error("QuadMesh: " + std::to_string(curved_nodes.size()) + " curved-node sets for " +
                std::to_string(elements.size()) + " elements");
  for (int e = 0; e < n_elements(); ++e) {
    for (int a = 0; a < 4; ++a) {
      if (!(elements[e][a] >= 0 && elements[e][a] < nv))
        throw Error("QuadMesh: element " + std::to_string(e) + " refers to vertex " + std::to_string(elements[e][a]) +
                    " but the mesh has " + std::to_string(nv) + " vertices");
    }
    if (!curved_nodes.empty()) continue;  // checked at the GLL points by SpectralMesh
    // For a bilinear map J(ξ,η) is bilinear, so positivity at the 4 corners implies positivity inside.
    for (int a = 0; a < 4; ++a) {
      const auto& p = vertices[elements[e][a]];
      const auto& q = vertices[elements[e][(a + 1) % 4]];
      const auto& r = vertices[elements[e][(a + 3) % 4]];
      const double cross = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
      if (!(cross > 0.0))
        throw Error("QuadMesh: element " + std::to_string(e) +
                               " is not strictly convex and counter-clockwise (non-positive Jacobian at its corner " +
                               std::to_string(a) + ", vertex (" + fmt(p[0]) + ", " + fmt(p[1]) + "))");
    }
  }
  for (const auto& edge : boundary_edges) {
    if (!(edge.element >= 0 && edge.element < n_elements() && edge.local_edge >= 0 && edge.local_edge < 4))
      throw Error("QuadMesh: boundary edge (element " + std::to_string(edge.element) + ", local edge " +
                std::to_string(edge.local_edge) + ") is out of range");
  }
}

QuadMesh make_rectangle_mesh(double xmin, double xmax, double zmin, double zmax, int nx, int nz,
                             const std::vector<bool>& removed) {
  require(nx >= 1 && nz >= 1, "make_rectangle_mesh: need nx, nz >= 1 (got " + std::to_string(nx) + ", " +
                                  std::to_string(nz) + ")");
  require(xmax > xmin && zmax > zmin, "make_rectangle_mesh: empty box [" + fmt(xmin) + ", " + fmt(xmax) + "] x [" +
                                          fmt(zmin) + ", " + fmt(zmax) + "]");
  require(removed.empty() || removed.size() == static_cast<std::size_t>(nx) * nz,
          "make_rectangle_mesh: the element mask has " + std::to_string(removed.size()) + " entries, expected nx*nz = " +
              std::to_string(nx * nz));
  auto is_kept = [&](int ix, int iz) {
    if (ix < 0 || ix >= nx || iz < 0 || iz >= nz) return false;
    return removed.empty() || !removed[static_cast<std::size_t>(iz) * nx + ix];
  };
  QuadMesh mesh;
  const int nvx = nx + 1;
  std::vector<int> vertex_id(static_cast<std::size_t>(nvx) * (nz + 1), -1);
  auto vertex = [&](int ix, int iz) {
    int& id = vertex_id[static_cast<std::size_t>(iz) * nvx + ix];
    if (id < 0) {
      id = mesh.n_vertices();
      // Exact end points: no accumulated round-off at xmax, zmax.
      const double x = ix == nx ? xmax : xmin + (xmax - xmin) * ix / nx;
      const double z = iz == nz ? zmax : zmin + (zmax - zmin) * iz / nz;
      mesh.vertices.push_back({x, z});
    }
    return id;
  };
  for (int iz = 0; iz < nz; ++iz) {
    for (int ix = 0; ix < nx; ++ix) {
      if (!is_kept(ix, iz)) continue;
      const int e = mesh.n_elements();
      mesh.elements.push_back({vertex(ix, iz), vertex(ix + 1, iz), vertex(ix + 1, iz + 1), vertex(ix, iz + 1)});
      // Neighbours across local edges 0 (below), 1 (right), 2 (above), 3 (left).
      const int nbx[4] = {ix, ix + 1, ix, ix - 1};
      const int nbz[4] = {iz - 1, iz, iz + 1, iz};
      const BoundaryTag outer[4] = {BoundaryTag::bottom, BoundaryTag::right, BoundaryTag::top, BoundaryTag::left};
      for (int k = 0; k < 4; ++k) {
        const bool outside = nbx[k] < 0 || nbx[k] >= nx || nbz[k] < 0 || nbz[k] >= nz;
        if (outside) {
          mesh.boundary_edges.push_back({e, k, outer[k]});
        } else if (!is_kept(nbx[k], nbz[k])) {
          mesh.boundary_edges.push_back({e, k, BoundaryTag::interior_hole});
        }
      }
    }
  }
  require(mesh.n_elements() > 0, "make_rectangle_mesh: the element mask removes every element");
  return mesh;
}

SpectralMesh::SpectralMesh(QuadMesh mesh, int degree) : quad_(std::move(mesh)), basis_(make_gll_basis(degree)) {
  require(quad_.n_elements() > 0, "SpectralMesh: the quad mesh has no elements");
  quad_.validate();
  number_points();
  compute_geometry();
  locator_ = std::make_shared<const ElementLocator>(quad_);
}

void SpectralMesh::number_points() { n_points_ = number_gll_points(quad_, basis_.degree, ibool_); }

int SpectralMesh::number_gll_points(const QuadMesh& quad, int degree, std::vector<int>& ibool) {
  const int n = degree;
  const int np = n + 1;
  const int ne = quad.n_elements();
  ibool.assign(static_cast<std::size_t>(ne) * np * np, -1);
  std::vector<int> vertex_gid(quad.n_vertices(), -1);
  std::unordered_map<std::int64_t, int> edge_base;  // key min*nv+max → first id of its N−1 interior points
  const std::int64_t nv = quad.n_vertices();
  int next = 0;
  // Number in first-encounter order while sweeping the elements: neighbouring elements get nearby indices,
  // which keeps the gather/scatter of the stiffness kernel cache-friendly.
  for (int e = 0; e < ne; ++e) {
    const auto& v = quad.elements[e];
    for (int j = 0; j < np; ++j) {
      for (int i = 0; i < np; ++i) {
        int& gid = ibool[static_cast<std::size_t>(e) * np * np + static_cast<std::size_t>(j * np + i)];
        const bool bi = (i == 0 || i == n);
        const bool bj = (j == 0 || j == n);
        if (bi && bj) {  // corner
          const int corner = (j == 0) ? (i == 0 ? 0 : 1) : (i == n ? 2 : 3);
          int& g = vertex_gid[v[corner]];
          if (g < 0) g = next++;
          gid = g;
        } else if (bi || bj) {  // edge interior point: local edge and position k from its first vertex
          int edge = 0;
          int k = 0;
          if (j == 0) {
            edge = 0;
            k = i;
          } else if (i == n) {
            edge = 1;
            k = j;
          } else if (j == n) {
            edge = 2;
            k = n - i;
          } else {
            edge = 3;
            k = n - j;
          }
          const int va = v[edge];
          const int vb = v[(edge + 1) % 4];
          const std::int64_t key = std::min(va, vb) * nv + std::max(va, vb);
          auto it = edge_base.find(key);
          if (it == edge_base.end()) {
            it = edge_base.emplace(key, next).first;
            next += n - 1;
          }
          const int pos = (va < vb) ? k : n - k;  // position from the lower-numbered vertex
          gid = it->second + pos - 1;
        } else {
          gid = next++;
        }
      }
    }
  }
  return next;
}

void SpectralMesh::compute_geometry() {
  const int np = basis_.degree + 1;
  const int npe = np * np;
  const int ne = quad_.n_elements();
  x_.assign(n_points_, 0.0);
  z_.assign(n_points_, 0.0);
  axis_aligned_.assign(ne, 0);
  element_bbox_.assign(ne, {0, 0, 0, 0});
  bbox_ = {std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(),
           std::numeric_limits<double>::max(), -std::numeric_limits<double>::max()};
  for (int e = 0; e < ne; ++e) {
    double vx[4];
    double vz[4];
    for (int a = 0; a < 4; ++a) {
      vx[a] = quad_.vertices[quad_.elements[e][a]][0];
      vz[a] = quad_.vertices[quad_.elements[e][a]][1];
    }
    auto& eb = element_bbox_[e];
    eb = element_bounding_box(quad_, e);
    bool straight = true;  // curved nodes (if any) at their bilinear positions
    if (quad_.is_curved()) {
      const auto& mid = quad_.curved_nodes[static_cast<std::size_t>(e)];
      const double ref[5][2] = {{0, -1}, {1, 0}, {0, 1}, {-1, 0}, {0, 0}};
      const double size0 = std::max(*std::max_element(vx, vx + 4) - *std::min_element(vx, vx + 4),
                                    *std::max_element(vz, vz + 4) - *std::min_element(vz, vz + 4));
      for (int k = 0; k < 5; ++k) {
        double n[4], dn_dxi[4], dn_deta[4];
        shape(ref[k][0], ref[k][1], n, dn_dxi, dn_deta);
        for (int c = 0; c < 2; ++c) {
          double bilinear = 0.0;  // where node k would be on the bilinear element
          for (int a = 0; a < 4; ++a) bilinear += n[a] * (c == 0 ? vx[a] : vz[a]);
          straight = straight && std::abs(mid[k][c] - bilinear) <= 1e-13 * size0;
        }
      }
    }
    bbox_[0] = std::min(bbox_[0], eb[0]);
    bbox_[1] = std::max(bbox_[1], eb[1]);
    bbox_[2] = std::min(bbox_[2], eb[2]);
    bbox_[3] = std::max(bbox_[3], eb[3]);
    const double size = std::max(eb[1] - eb[0], eb[3] - eb[2]);
    const double tol = 1e-13 * size;
    axis_aligned_[e] = (straight && std::abs(vz[1] - vz[0]) <= tol && std::abs(vx[2] - vx[1]) <= tol &&
                        std::abs(vz[3] - vz[2]) <= tol && std::abs(vx[0] - vx[3]) <= tol && vx[1] > vx[0] &&
                        vz[3] > vz[0])
                           ? 1
                           : 0;
    for (int j = 0; j < np; ++j) {
      for (int i = 0; i < np; ++i) {
        const MapPoint p = quad_.map(e, basis_.nodes[i], basis_.nodes[j]);
        const double jac = p.jacobian();
        if (!(jac > 0.0)) {
          throw Error("SpectralMesh: element " + std::to_string(e) + " is inverted or degenerate: Jacobian " +
                      fmt(jac) + " m^2 at GLL point (i, j) = (" + std::to_string(i) + ", " + std::to_string(j) +
                      "), (x, z) = (" + fmt(p.x) + ", " + fmt(p.z) + ") m (degree " + std::to_string(np - 1) + ")");
        }
        const std::size_t q = static_cast<std::size_t>(e) * npe + j * np + i;
        // Corners/edges are shared: every element computes the same map value along a shared edge (the same
        // 2 or 3 nodes) up to round-off; the last writer wins, which is deterministic.
        const int g = ibool_[q];
        x_[g] = p.x;
        z_[g] = p.z;
      }
    }
  }
}

GeometricFactors SpectralMesh::factors_at(int element, int i, int j) const {
  const MapPoint p = quad_.map(element, basis_.nodes[i], basis_.nodes[j]);
  GeometricFactors f;
  f.jacobian = p.jacobian();
  f.jacobian_weight = f.jacobian * basis_.weights[i] * basis_.weights[j];
  f.xi_x = p.z_eta / f.jacobian;
  f.xi_z = -p.x_eta / f.jacobian;
  f.eta_x = -p.z_xi / f.jacobian;
  f.eta_z = p.x_xi / f.jacobian;
  return f;
}

void SpectralMesh::geometric_factors(int element, GeometricFactors* out) const {
  const int np = basis_.degree + 1;
  for (int j = 0; j < np; ++j) {
    for (int i = 0; i < np; ++i) out[j * np + i] = factors_at(element, i, j);
  }
}

double SpectralMesh::jacobian_weight(int element, int local_point) const {
  const int np = basis_.degree + 1;
  return factors_at(element, local_point % np, local_point / np).jacobian_weight;
}

std::array<double, 2> SpectralMesh::map_to_physical(int element, double xi, double eta) const {
  const MapPoint p = quad_.map(element, xi, eta);
  return {p.x, p.z};
}

SpectralMesh::Location SpectralMesh::locate(double x, double z) const {
  const double size = std::max(bbox_[1] - bbox_[0], bbox_[3] - bbox_[2]);
  const double tol = 1e-10 * size;
  auto outside_message = [&]() {
    return "point (" + fmt(x) + ", " + fmt(z) + ") is outside the mesh (bounding box x in [" + fmt(bbox_[0]) + ", " +
           fmt(bbox_[1]) + "], z in [" + fmt(bbox_[2]) + ", " + fmt(bbox_[3]) + "]" +
           ((x >= bbox_[0] - tol && x <= bbox_[1] + tol && z >= bbox_[2] - tol && z <= bbox_[3] + tol)
                ? "; the point is inside the bounding box but in no element, e.g. in a hole)"
                : ")");
  };
  const auto found = locator_->locate(quad_, x, z);
  if (!found) throw Error(outside_message());
  return {found->element, found->xi, found->eta};
}

std::vector<std::pair<int, double>> SpectralMesh::interpolation_weights(double x, double z) const {
  const Location loc = locate(x, z);
  const int np = basis_.degree + 1;
  double lx[kMaxDegree + 1];
  double lz[kMaxDegree + 1];
  lagrange_values(basis_.nodes, loc.xi, lx);
  lagrange_values(basis_.nodes, loc.eta, lz);
  std::vector<std::pair<int, double>> out;
  out.reserve(static_cast<std::size_t>(np) * np);
  for (int j = 0; j < np; ++j) {
    for (int i = 0; i < np; ++i) out.emplace_back(global_index(loc.element, i, j), lx[i] * lz[j]);
  }
  return out;
}

std::vector<SpectralMesh::Holder> SpectralMesh::locate_all(double x, double z) const {
  const Location first = locate(x, z);  // throws with the bounding box when the point is in no element
  const double size = std::max(bbox_[1] - bbox_[0], bbox_[3] - bbox_[2]);
  const double tol = 1e-10 * size;
  // A reference coordinate this close to ±1 puts the point on that edge (invert_element_map accepts 1 + 1e-10).
  constexpr double kOnEdgeTolerance = 1e-9;
  std::vector<Holder> holders;
  for (int e = first.element; e < n_elements(); ++e) {
    const auto& eb = element_bbox_[e];
    if (x < eb[0] - tol || x > eb[1] + tol || z < eb[2] - tol || z > eb[3] + tol) continue;
    double xi = 0.0;
    double eta = 0.0;
    if (!invert_element_map(quad_, e, std::max(eb[1] - eb[0], eb[3] - eb[2]), x, z, xi, eta)) continue;
    Holder holder;
    holder.location = {e, std::clamp(xi, -1.0, 1.0), std::clamp(eta, -1.0, 1.0)};
    const bool on_xi_edge = std::abs(holder.location.xi) > 1.0 - kOnEdgeTolerance;
    const bool on_eta_edge = std::abs(holder.location.eta) > 1.0 - kOnEdgeTolerance;
    if (on_xi_edge && on_eta_edge) {
      // A vertex: the tangents of the two edges there, pointing into the element.
      const MapPoint p = quad_.map(e, holder.location.xi, holder.location.eta);
      const double sxi = holder.location.xi > 0.0 ? -1.0 : 1.0;
      const double seta = holder.location.eta > 0.0 ? -1.0 : 1.0;
      const double ax = sxi * p.x_xi, az = sxi * p.z_xi;
      const double bx = seta * p.x_eta, bz = seta * p.z_eta;
      holder.subtended_angle = std::atan2(std::abs(ax * bz - az * bx), ax * bx + az * bz);
    } else if (on_xi_edge || on_eta_edge) {
      holder.subtended_angle = M_PI;
    } else {
      holder.subtended_angle = 2.0 * M_PI;
    }
    holders.push_back(holder);
  }
  return holders;
}

std::vector<SpectralMesh::BasisGradient> SpectralMesh::basis_gradients(double x, double z) const {
  const std::vector<Holder> holders = locate_all(x, z);
  double total_angle = 0.0;
  for (const Holder& holder : holders) total_angle += holder.subtended_angle;
  const int np = basis_.degree + 1;
  double lx[kMaxDegree + 1], dlx[kMaxDegree + 1];
  double lz[kMaxDegree + 1], dlz[kMaxDegree + 1];
  std::vector<BasisGradient> gradients;
  for (const Holder& holder : holders) {
    const Location& loc = holder.location;
    const double share = holder.subtended_angle / total_angle;
    lagrange_values(basis_.nodes, loc.xi, lx);
    lagrange_derivatives(basis_.nodes, loc.xi, dlx);
    lagrange_values(basis_.nodes, loc.eta, lz);
    lagrange_derivatives(basis_.nodes, loc.eta, dlz);
    // Inverse Jacobian of the geometric map at the point: ∂ξ/∂x = z_η/J, ∂ξ/∂z = −x_η/J, ∂η/∂x = −z_ξ/J,
    // ∂η/∂z = x_ξ/J.
    const MapPoint p = quad_.map(loc.element, loc.xi, loc.eta);
    const double jacobian = p.jacobian();
    const double xi_x = p.z_eta / jacobian, xi_z = -p.x_eta / jacobian;
    const double eta_x = -p.z_xi / jacobian, eta_z = p.x_xi / jacobian;
    for (int j = 0; j < np; ++j) {
      for (int i = 0; i < np; ++i) {
        const double d_dxi = dlx[i] * lz[j];
        const double d_deta = lx[i] * dlz[j];
        gradients.push_back({global_index(loc.element, i, j), share * (d_dxi * xi_x + d_deta * eta_x),
                             share * (d_dxi * xi_z + d_deta * eta_z)});
      }
    }
  }
  // Merge the entries of points shared by several holders.
  std::stable_sort(gradients.begin(), gradients.end(),
                   [](const BasisGradient& a, const BasisGradient& b) { return a.point < b.point; });
  std::vector<BasisGradient> merged;
  for (const BasisGradient& g : gradients) {
    if (!merged.empty() && merged.back().point == g.point) {
      merged.back().d_dx += g.d_dx;
      merged.back().d_dz += g.d_dz;
    } else {
      merged.push_back(g);
    }
  }
  return merged;
}

std::size_t SpectralMesh::memory_bytes() const {
  std::size_t bytes = 0;
  bytes += quad_.vertices.capacity() * sizeof(quad_.vertices[0]);
  bytes += quad_.elements.capacity() * sizeof(quad_.elements[0]);
  bytes += quad_.boundary_edges.capacity() * sizeof(BoundaryEdge);
  bytes += ibool_.capacity() * sizeof(int);
  bytes += (x_.capacity() + z_.capacity()) * sizeof(double);
  bytes += axis_aligned_.capacity() + element_bbox_.capacity() * sizeof(element_bbox_[0]);
  bytes += locator_->memory_bytes();
  return bytes;
}

}  // namespace cosim::sem
