#include "cosim/sem/sem_model.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

#include "cosim/common/communicator.hpp"
#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/sem/overlap_hole.hpp"
#include "cosim/sem/patch_coupling.hpp"

namespace cosim::sem {

namespace {

// Loops over this many points or interface rows and more run on the OpenMP threads; each point's or row's
// arithmetic is the same on any number of threads (no sums across points), so the results are too.
constexpr std::ptrdiff_t kParallelPoints = 8192;

// y += step · x at both components of the given points (the kicks and drifts of the local time stepping).
void kick(const std::vector<int>& points, double step, const std::vector<double>& x, std::vector<double>& y) {
  const auto n = static_cast<std::ptrdiff_t>(points.size());
#pragma omp parallel for schedule(static) if (n >= kParallelPoints)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const std::size_t dof = 2 * static_cast<std::size_t>(points[static_cast<std::size_t>(i)]);
    y[dof] += step * x[dof];
    y[dof + 1] += step * x[dof + 1];
  }
}

BoundaryTag tag_from_name(const std::string& name) {
  if (name == "left") return BoundaryTag::left;
  if (name == "right") return BoundaryTag::right;
  if (name == "bottom") return BoundaryTag::bottom;
  if (name == "top") return BoundaryTag::top;
  throw Error("unknown boundary name '" + name + "'");
}

// What a physical-surface region holds: the Gmsh mesh, the Gmsh index of each element of the SEM's mesh (the hole
// of a coupled run renumbers them) and, per region, the index of its physical surface (−1: a layer or polygon).
struct SurfaceMembership {
  const GmshMesh* gmsh = nullptr;
  std::vector<int> gmsh_element;
  std::vector<int> region_surface;
  [[nodiscard]] bool holds(int region, int element) const {
    const int surface = region_surface[static_cast<std::size_t>(region)];
    return surface >= 0 && gmsh->in_surface(gmsh_element[static_cast<std::size_t>(element)], surface);
  }
};

// The region deciding the material of element e at its point (x, z): the last one holding it (a layer or polygon
// containing the point, a physical surface containing the element), −1 for the background.
int region_of(const MaterialModel& materials, const SurfaceMembership& surfaces, int element, double x, double z) {
  const auto& regions = materials.regions();
  for (std::size_t k = regions.size(); k-- > 0;) {
    const MaterialRegion& region = regions[k];
    if (region.is_physical_surface() ? surfaces.holds(static_cast<int>(k), element) : region.contains(x, z)) {
      return static_cast<int>(k);
    }
  }
  return -1;
}

// "rho = 2000 kg/m^3, vp = ..." or, for a grid, the ranges of its node values.
std::string material_text(const Material& m) {
  return "rho = " + format_number(m.density) + " kg/m^3, vp = " + format_number(m.p_wave_speed) + " m/s, vs = " +
         format_number(m.s_wave_speed) + " m/s";
}
std::string grid_text(const MaterialGrid& grid) {
  auto range = [](const std::array<double, 2>& r, const char* unit) {
    return "[" + format_number(r[0]) + ", " + format_number(r[1]) + "] " + unit;
  };
  return "rho in " + range(grid.density_range(), "kg/m^3") + ", vp in " + range(grid.p_wave_speed_range(), "m/s") +
         ", vs in " + range(grid.s_wave_speed_range(), "m/s");
}

// Per element, the region of `materials` at its centre (−1: the background). The SEM takes one material per
// element for a region, as SPECFEM does: a region boundary through an element becomes a staircase of element
// edges. An element is counted as cut when a point just inside one of its corners or edge midpoints lies in
// another region; the log says how many, per region, so that a user who wants the boundary on element edges can
// see it is not. (A physical surface is a set of whole elements: it cuts none, though a later layer or polygon may
// cut its elements.) In an MPI run (`part`, `ranks`) each rank counts its own elements and the log gives the sums.
std::vector<int> element_regions(const SpectralMesh& mesh, const MaterialModel& materials,
                                 const SurfaceMembership& surfaces, const MeshPart* part, const Communicator* ranks) {
  std::vector<int> region(static_cast<std::size_t>(mesh.n_elements()), -1);
  if (materials.is_homogeneous()) return region;
  constexpr double kInside = 1.0 - 1e-6;  // reference coordinate of the probes, just inside the element
  std::vector<long> n_elements(materials.regions().size() + 1, 0), n_cut(materials.regions().size() + 1, 0);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto centre = mesh.map_to_physical(e, 0.0, 0.0);
    const int k = region_of(materials, surfaces, e, centre[0], centre[1]);
    region[static_cast<std::size_t>(e)] = k;
    const std::size_t slot = k < 0 ? 0 : static_cast<std::size_t>(k) + 1;  // 0: the background
    if (part != nullptr && part->own[static_cast<std::size_t>(e)] == 0) continue;  // another rank counts it
    ++n_elements[slot];
    bool cut = false;
    for (const double xi : {-kInside, 0.0, kInside}) {
      for (const double eta : {-kInside, 0.0, kInside}) {
        const auto p = mesh.map_to_physical(e, xi, eta);
        cut = cut || region_of(materials, surfaces, e, p[0], p[1]) != k;
      }
    }
    if (cut) ++n_cut[slot];
  }
  if (ranks != nullptr) {  // the whole mesh's counts
    for (std::size_t k = 0; k < n_elements.size(); ++k) {
      n_elements[k] = static_cast<long>(ranks->sum(static_cast<std::int64_t>(n_elements[k])));
      n_cut[k] = static_cast<long>(ranks->sum(static_cast<std::int64_t>(n_cut[k])));
    }
  }
  const Logger logger("sem");
  for (std::size_t k = 0; k < n_elements.size(); ++k) {
    std::string line;
    if (k == 0 && materials.has_grid()) {
      const MaterialGrid& grid = materials.grid();
      line = "background [material.grid] " + materials.grid_source().file + " (" + std::to_string(grid.n_x()) + " x " +
             std::to_string(grid.n_z()) + " nodes, " + std::to_string(grid.n_interfaces_x() + grid.n_interfaces_z()) +
             " interfaces): " + std::to_string(n_elements[k]) + " elements, evaluated at their GLL points; " +
             grid_text(grid);
    } else if (k == 0) {
      line = "background [material]: " + std::to_string(n_elements[k]) + " elements, " +
             material_text(materials.background());
    } else {
      const MaterialRegion& r = materials.regions()[k - 1];
      line = "region '" + r.name + "' (" + r.describe() + "): " + std::to_string(n_elements[k]) + " elements, " +
             material_text(r.material);
    }
    if (n_cut[k] > 0) {
      line += "; " + std::to_string(n_cut[k]) + " of them are cut by another region's boundary and take the material "
              "at their centre";
    }
    logger.info(line);
  }
  return region;
}

// Where element e lies as seen from a point of its closure: towards its centre, per axis (−1 or +1; +1 when the
// point is level with the centre). A point on a grid interface takes the values of this side.
std::array<int, 2> side_towards_centre(const std::array<double, 2>& centre, double x, double z) {
  return {centre[0] < x ? -1 : 1, centre[1] < z ? -1 : 1};
}

}  // namespace

const Material& SemModel::element_material(int element) const {
  return element_materials_.at(static_cast<std::size_t>(element));
}

Material SemModel::material_in_element(int element, double x, double z, GridMaterialCache* cache) const {
  const int k = element_region_[static_cast<std::size_t>(element)];
  if (k >= 0) return materials_.regions()[static_cast<std::size_t>(k)].material;
  if (!materials_.has_grid()) return materials_.background();
  const auto side = side_towards_centre(element_centres_[static_cast<std::size_t>(element)], x, z);
  const MaterialGrid& grid = materials_.grid();
  const GridSample sample = grid.sample(x, z, side[0], side[1]);
  if (cache == nullptr) return grid.to_material(sample, x, z);
  // The same sample gives the same material: the element points of a row share their z (and their values, in a
  // grid that varies in z only), and the Rayleigh-speed bisection of each conversion is most of the cost.
  if (!cache->valid || !(cache->sample == sample)) {
    cache->material = grid.to_material(sample, x, z);
    cache->sample = sample;
    cache->valid = true;
  }
  return cache->material;
}

std::pair<Material, std::string> SemModel::material_at(double x, double z) const {
  const int e = mesh_->locate(x, z).element;
  const int k = element_region_.at(static_cast<std::size_t>(e));
  if (k >= 0) {
    const MaterialRegion& region = materials_.regions()[static_cast<std::size_t>(k)];
    return {region.material, region.origin};
  }
  return {material_in_element(e, x, z),
          materials_.has_grid() ? materials_.grid_source().origin : materials_.background_origin()};
}

SemModel::SemModel(const SemConfig& config, const SemCouplingOptions& coupling, const Communicator* ranks)
    : source_(config.source), receivers_(config.receivers) {
  if (ranks != nullptr && ranks->size() > 1) ranks_ = ranks;
  const RectangleMeshConfig& m = config.mesh;
  OperatorOptions options;
  QuadMesh quad;
  std::vector<int> gmsh_element;  // the Gmsh mesh's index of each element (physical surfaces)
  if (config.gmsh_mesh) {  // gmsh_mesh.hpp: edges already classified by their physical curves
    quad = config.gmsh_mesh->mesh->mesh;
    gmsh_element.resize(static_cast<std::size_t>(quad.n_elements()));
    for (std::size_t e = 0; e < gmsh_element.size(); ++e) gmsh_element[e] = static_cast<int>(e);
    options.absorbing = {BoundaryTag::absorbing};
  } else {
    quad = make_rectangle_mesh(m.xmin, m.xmax, m.zmin, m.zmax, m.n_elements_x, m.n_elements_z);
    for (const std::string& name : m.absorbing) options.absorbing.push_back(tag_from_name(name));
  }
  if (coupling.overlap && coupling.role == protocol::Role::point_owner) {
    // The SEM is the patch itself: no hole, α2 at every GLL point.
    const PartitionOfUnity pu = *coupling.overlap;
    pu.validate();
    const double tolerance = 1e-9 * std::max(m.xmax - m.xmin, m.zmax - m.zmin);
    options.weight = [pu, tolerance](double x, double z) { return patch_weight(pu, x, z, tolerance); };
  } else if (coupling.overlap) {
    const PartitionOfUnity& pu = *coupling.overlap;
    pu.validate();
    const std::string origin = config.source_file + ": [coupling.overlap]";
    check_patch_against_mesh(quad, options.absorbing, pu, origin);
    // Inside the patch the SEM is weighted by α1 < 1 or absent: a source there belongs to the DEM.
    if (config.source && pu.depth_in_patch(config.source->x, config.source->z) >= -1e-9 * pu.overlap_width) {
      throw Error(config.source_file + ": the SEM's source at (x, z) = (" + format_number(config.source->x) + ", " +
                  format_number(config.source->z) + ") m lies in the DEM patch " + pu.describe() +
                  ", where the SEM is weighted by alpha1 < 1 or has its hole: give the source to the DEM (its "
                  "[source] table) in the patch's DEM-only region, or move it out of the patch");
    }
    // The hole: the elements lying wholly in the DEM-only region (overlap_hole.hpp), from any quad mesh.
    const std::vector<bool> removed = hole_elements(quad, pu);
    const auto n_removed = static_cast<std::size_t>(std::count(removed.begin(), removed.end(), true));
    require(n_removed > 0, origin + ": the DEM-only region of the patch " + pu.describe() +
                               " (deeper than the band's " + format_number(pu.overlap_width) +
                               " m) contains no whole SEM element; widen the DEM patch, narrow the band or refine "
                               "the SEM mesh");
    quad = remove_elements(quad, removed);
    if (!gmsh_element.empty()) {  // remove_elements keeps the other elements in their order
      std::vector<int> kept;
      for (std::size_t e = 0; e < removed.size(); ++e) {
        if (!removed[e]) kept.push_back(gmsh_element[e]);
      }
      gmsh_element = std::move(kept);
    }
    // α1 at every GLL point; points of Q (the hole's edge, and the part of Q in the elements that straddle Γ1)
    // take the band's inner value, never 0. (The operator integrates each element with its own side's α at its
    // edge points: on Γ2 the outside elements keep α1 = 1.) α1 jumps at Γ2 (1 outside, the band's outer value
    // on it); a GLL point inside an element that Γ2 crosses can lie on Γ2 exactly (a patch side through the
    // elements' midlines). Such a point belongs to the band, as the DEM's particles on Γ2 do (their α2 is the
    // band's edge value), within 1e-9 of the mesh's size: without that tolerance the round-off of the point's
    // coordinates chose between 1 and the band's value, and the coupled seismograms moved by 0.45 % when the
    // element map's last bits did (docs/COUPLING.md, "The partition of unity at Γ2").
    const double inner_value = pu.inner_continuum_weight();
    const double outer_value = pu.outer_continuum_weight();
    double extent = 0.0;  // the mesh's size (a Gmsh mesh has no [mesh] box)
    for (const auto& vertex : quad.vertices) {
      extent = std::max({extent, std::abs(vertex[0] - quad.vertices.front()[0]), std::abs(vertex[1] - quad.vertices.front()[1])});
    }
    const double on_gamma2 = 1e-9 * extent;
    options.weight = [pu, inner_value, outer_value, on_gamma2](double x, double z) {
      const double depth = pu.depth_in_patch(x, z);
      if (depth > pu.overlap_width) return inner_value;
      if (depth < 0.0 && depth >= -on_gamma2) return outer_value;
      return pu.continuum_weight(x, z);
    };
  }
  // MPI: this rank's elements and their halo (mesh_partition.hpp), the source's elements kept on one rank.
  std::vector<int> part_of_element;
  QuadMesh global_quad;
  if (ranks_ != nullptr) {
    require(!(coupling.overlap && coupling.role == protocol::Role::point_owner),
            config.source_file + ": the SEM as the point owner (the patch of an SEM-SEM coupling) runs on one rank: "
                                 "start it without mpirun (the SEM with the hole, the point receiver, runs on several)");
    std::vector<std::array<double, 2>> keep_together;
    if (source_) keep_together.push_back({source_->x, source_->z});
    const int block = ElasticOperator::block_elements();
    part_of_element = partition_elements(quad, ranks_->size(), block, keep_together,
                                         config.gmsh_mesh ? PartitionMethod::graph : PartitionMethod::ranges);
    part_ = std::make_unique<MeshPart>(extract_part(quad, part_of_element, ranks_->rank(), block));
    global_quad = std::move(quad);
    quad = part_->mesh;
    options.own_elements = part_->own;
  }
  mesh_ = std::make_unique<SpectralMesh>(std::move(quad), m.degree);
  weight_ = options.weight;
  materials_ = config.material;
  if (part_ && !gmsh_element.empty()) {  // the Gmsh index of each of this rank's elements
    std::vector<int> local(part_->global_element.size());
    for (std::size_t e = 0; e < local.size(); ++e) {
      local[e] = gmsh_element[static_cast<std::size_t>(part_->global_element[e])];
    }
    gmsh_element = std::move(local);
  }
  build_materials(config, gmsh_element);
  if (materials_.is_homogeneous()) {
    operator_ = std::make_unique<ElasticOperator>(*mesh_, materials_.background(), options);
  } else if (!materials_.has_grid()) {
    operator_ = std::make_unique<ElasticOperator>(*mesh_, element_materials_, options);
  } else {
    // The grid at every GLL point, each element evaluating its own side of an interface; region elements keep
    // their region's material (material_in_element, which material_at() also answers with). The point's position
    // comes from the element's own map (a function of the element alone: an MPI rank's halo element then takes
    // the same values as in the whole mesh, mesh_partition.hpp).
    const int np = mesh_->points_per_side();
    GridMaterialCache cache;
    const ElasticOperator::ElementPointMaterial at_point = [this, np, &cache](int e, int q) {
      const auto& nodes = mesh_->basis().nodes;
      const auto p = mesh_->map_to_physical(e, nodes[static_cast<std::size_t>(q % np)], nodes[static_cast<std::size_t>(q / np)]);
      return material_in_element(e, p[0], p[1], &cache);
    };
    operator_ = std::make_unique<ElasticOperator>(*mesh_, at_point, options);
  }

  if (ranks_ != nullptr) halo_ = std::make_unique<HaloExchange>(*mesh_, *part_, global_quad, part_of_element, *ranks_);
  if (ranks_ != nullptr && coupling.overlap) {
    // The whole mesh's numbering of this rank's points: the coupler's factor B of H1 is indexed by it, so that
    // its columns (and the sums over them) come in the serial run's order. Set-up only; every rank numbers the
    // whole mesh once (integers; docs/SEM.md "MPI").
    std::vector<int> whole;
    SpectralMesh::number_gll_points(global_quad, m.degree, whole);
    const auto per_element = static_cast<std::size_t>(mesh_->points_per_element());
    serial_point_.assign(static_cast<std::size_t>(mesh_->n_points()), -1);
    for (std::size_t e = 0; e < part_->global_element.size(); ++e) {
      const auto global = static_cast<std::size_t>(part_->global_element[e]);
      for (std::size_t q = 0; q < per_element; ++q) {
        serial_point_[static_cast<std::size_t>(mesh_->ibool()[e * per_element + q])] = whole[global * per_element + q];
      }
    }
  }
  // MPI: whether this rank holds (x, z) in one of its own elements (the source's elements are all on one rank).
  auto on_own_element = [&](double x, double z) {
    if (ranks_ == nullptr) return true;
    try {
      return part_->own[static_cast<std::size_t>(mesh_->locate(x, z).element)] != 0;
    } catch (const Error&) {
      return false;
    }
  };
  auto locate = [&](double x, double z, const std::string& what) {
    try {
      return PointWeights{mesh_->interpolation_weights(x, z)};
    } catch (const Error& error) {
      throw Error(config.source_file + ": " + what + " at (x, z) = (" + format_number(x) + ", " +
                  format_number(z) + ") m is outside the mesh: " + error.what());
    }
  };
  const bool source_here = source_ && on_own_element(source_->x, source_->z);
  if (ranks_ != nullptr && source_ && ranks_->sum(static_cast<std::int64_t>(source_here ? 1 : 0)) == 0) {
    throw Error((source_->location.empty() ? config.source_file : source_->location) +
                ": key 'source.x', 'source.z': the source at (x, z) = (" + format_number(source_->x) + ", " +
                format_number(source_->z) + ") m is outside the mesh; move the source inside the mesh");
  }
  if (source_here) {
    // The source's own message names the key and the fix (a hole of the coupled problem is outside too).
    const std::string where = source_->location.empty() ? config.source_file : source_->location;
    if (source_->radius > 0.0) {
      throw Error(where + ": key 'source.radius': a moment source of finite size is implemented in the DEM only; "
                          "remove it for the SEM (a point moment)");
    }
    const std::string outside = where + ": key 'source.x', 'source.z': the source at (x, z) = (" +
                                format_number(source_->x) + ", " + format_number(source_->z) + ") m is outside the mesh: ";
    const std::string fix = "; move the source inside the mesh (and out of the coupled problem's hole)";
    try {
      if (source_->is_moment_source()) {
        for (const SpectralMesh::BasisGradient& g : mesh_->basis_gradients(source_->x, source_->z)) {
          moment_forces_.push_back({g.point, source_->moment_nodal_force(g.d_dx, g.d_dz)});
        }
      } else {
        source_weights_ = PointWeights{mesh_->interpolation_weights(source_->x, source_->z)};
      }
    } catch (const Error& error) {
      throw Error(outside + error.what() + fix);
    }
  }
  // Each receiver is recorded by the rank owning the lowest element that holds it (the serial run's element).
  receiver_rank_.assign(receivers_.size(), 0);
  if (ranks_ == nullptr) {
    for (const Receiver& receiver : receivers_) {
      receiver_weights_.push_back(locate(receiver.x, receiver.z, "receiver '" + receiver.name + "'"));
    }
  } else {
    constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max();
    std::vector<std::int64_t> element(receivers_.size(), kNone);
    for (std::size_t i = 0; i < receivers_.size(); ++i) {
      if (!on_own_element(receivers_[i].x, receivers_[i].z)) continue;
      element[i] = part_->global_element[static_cast<std::size_t>(mesh_->locate(receivers_[i].x, receivers_[i].z).element)];
    }
    const std::vector<std::int64_t> all = ranks_->all_gather(element);
    for (std::size_t i = 0; i < receivers_.size(); ++i) {
      std::int64_t lowest = kNone;
      for (int r = 0; r < ranks_->size(); ++r) {
        const std::int64_t candidate = all[static_cast<std::size_t>(r) * receivers_.size() + i];
        if (candidate < lowest) {
          lowest = candidate;
          receiver_rank_[i] = r;
        }
      }
      const bool here = lowest != kNone && receiver_rank_[i] == ranks_->rank();
      if (lowest == kNone) {
        throw Error(config.source_file + ": receiver '" + receivers_[i].name + "' at (x, z) = (" +
                    format_number(receivers_[i].x) + ", " + format_number(receivers_[i].z) +
                    ") m is outside the mesh");
      }
      receiver_weights_.push_back(here ? locate(receivers_[i].x, receivers_[i].z, "receiver '" + receivers_[i].name + "'")
                                       : PointWeights{});
    }
  }

  const std::vector<double>& damping = operator_->absorbing_damping();
  for (std::size_t dof = 0; dof < damping.size(); ++dof) {
    if (damping[dof] != 0.0) absorbing_dofs_.push_back(static_cast<int>(dof));
  }
  absorbing_force_previous_.assign(absorbing_dofs_.size(), 0.0);
  absorbing_increment_.assign(absorbing_dofs_.size(), 0.0);
  absorbing_owned_.assign(absorbing_dofs_.size(), 1);
  if (halo_) {
    for (std::size_t k = 0; k < absorbing_dofs_.size(); ++k) {
      absorbing_owned_[k] = halo_->owned_points()[static_cast<std::size_t>(absorbing_dofs_[k] / 2)];
    }
  }
}

void SemModel::build_materials(const SemConfig& config, const std::vector<int>& gmsh_element) {
  SurfaceMembership surfaces;
  if (config.gmsh_mesh) {
    surfaces.gmsh = config.gmsh_mesh->mesh.get();
    surfaces.gmsh_element = gmsh_element;
  }
  for (const MaterialRegion& region : materials_.regions()) {
    int surface = -1;
    if (region.is_physical_surface()) {
      // sem_config.cpp checked the name; a model built from another configuration is checked here too.
      require(surfaces.gmsh != nullptr, region.physical_surface_origin + ": a physical surface needs a Gmsh mesh");
      surface = find_physical_surface(*surfaces.gmsh, region.physical_surface);
      require(surface >= 0, region.physical_surface_origin + ": not a physical surface of " + config.gmsh_mesh->path +
                                "; " + describe_physical_groups(*surfaces.gmsh));
    }
    surfaces.region_surface.push_back(surface);
  }
  if (materials_.has_grid()) {
    // The grid is evaluated at every GLL point: it must cover them all (their bounding box).
    const MaterialGrid& grid = materials_.grid();
    const auto box = mesh_->bounding_box();
    if (!grid.covers(box)) {
      const auto g = grid.bounding_box();
      auto text = [](const std::array<double, 4>& b) {
        return "x in [" + format_number(b[0]) + ", " + format_number(b[1]) + "], z in [" + format_number(b[2]) + ", " +
               format_number(b[3]) + "] m";
      };
      throw Error(materials_.grid_source().origin + ": the grid (" + text(g) + ") does not cover the mesh's bounding "
                  "box (" + text(box) + "), where the SEM evaluates it: extend the grid to the whole mesh");
    }
  }
  element_region_ = element_regions(*mesh_, materials_, surfaces, part_.get(), ranks_);
  element_centres_.resize(static_cast<std::size_t>(mesh_->n_elements()));
  element_materials_.resize(static_cast<std::size_t>(mesh_->n_elements()));
  for (int e = 0; e < mesh_->n_elements(); ++e) {
    const auto centre = mesh_->map_to_physical(e, 0.0, 0.0);
    element_centres_[static_cast<std::size_t>(e)] = centre;
    element_materials_[static_cast<std::size_t>(e)] = material_in_element(e, centre[0], centre[1]);
  }
}

TimeStepLimits SemModel::time_step_limits() const {
  TimeStepLimits limits;
  // The own elements' spacings (the halo's are another rank's): the minimum is the serial one exactly.
  limits.cfl_reference = operator_->min_gll_spacing_over_vp();
  if (ranks_ != nullptr) limits.cfl_reference = ranks_->min(limits.cfl_reference);
  limits.stability = leading_bits(2.0 / std::sqrt(max_eigenvalue()), 30);
  return limits;
}

double SemModel::leading_bits(double value, int bits) {
  int exponent = 0;
  const double mantissa = std::frexp(value, &exponent);  // value = mantissa 2^exponent, 0.5 <= mantissa < 1
  return std::ldexp(std::floor(std::ldexp(mantissa, bits)), exponent - bits);
}

double SemModel::max_eigenvalue(int iterations) const {
  return max_eigenvalue([this](const double* y, double* ky) { operator_->apply_stiffness(y, ky); }, iterations);
}

double SemModel::max_eigenvalue(const std::function<void(const double*, double*)>& stiffness, int iterations) const {
  // Power iteration on M⁻¹K, the same on one rank and on many: the iterate is rescaled by powers of two (exact),
  // so it does not depend on the round-off of the sums, which differ with the decomposition; only the closing
  // Rayleigh quotient does, in its last bits, which time_step_limits() drops.
  const auto n_points = static_cast<std::size_t>(mesh_->n_points());
  const std::vector<double>& mass = operator_->mass();
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  const std::vector<std::uint8_t>* owned = halo_ ? &halo_->owned_points() : nullptr;
  const auto sum_owned = [&](const auto& term) {
    double sum = 0.0;
    for (std::size_t g = 0; g < n_points; ++g) {
      if (owned == nullptr || (*owned)[g] != 0) sum += term(g);
    }
    return ranks_ != nullptr ? ranks_->sum(sum) : sum;
  };
  std::vector<double> y(2 * n_points), ky(2 * n_points);
  // A start vector that does not depend on the partition (a hash of the position), rich in every mode.
  for (std::size_t g = 0; g < n_points; ++g) {
    for (std::size_t c = 0; c < 2; ++c) {
      const double phase = 12.9898 * mesh_->x()[g] + 78.233 * mesh_->z()[g] + 37.719 * static_cast<double>(c + 1);
      const double hashed = std::sin(phase) * 43758.5453;
      y[2 * g + c] = 2.0 * (hashed - std::floor(hashed)) - 1.0;
    }
  }
  if (halo_) halo_->exchange({y.data()});
  const auto mass_norm2 = [&](std::size_t g) { return mass[g] * (y[2 * g] * y[2 * g] + y[2 * g + 1] * y[2 * g + 1]); };
  const auto normalise = [&]() {
    const int exponent = std::ilogb(sum_owned(mass_norm2)) / 2;  // yᵀMy brought to about 1
    // A product with the normal number 2^−exponent is rounded as ldexp(value, −exponent) is (both are the exact
    // product, correctly rounded), at a fraction of its cost (ldexp per value was ~7 % of a coupled set-up).
    if (std::abs(exponent) < 1000) {
      const double scale = std::ldexp(1.0, -exponent);
      for (double& value : y) value *= scale;
    } else {
      for (double& value : y) value = std::ldexp(value, -exponent);
    }
  };
  normalise();
  for (int it = 0; it < iterations; ++it) {
    stiffness(y.data(), ky.data());  // complete at the points of own elements
    for (std::size_t g = 0; g < n_points; ++g) {
      y[2 * g] = ky[2 * g] * inverse_mass[g];
      y[2 * g + 1] = ky[2 * g + 1] * inverse_mass[g];
    }
    if (halo_) halo_->exchange({y.data()});
    normalise();
  }
  stiffness(y.data(), ky.data());
  const double yky = sum_owned([&](std::size_t g) { return y[2 * g] * ky[2 * g] + y[2 * g + 1] * ky[2 * g + 1]; });
  return yky / sum_owned(mass_norm2);  // the Rayleigh quotient
}

void SemModel::exchange_ghost_accelerations() {
  if (halo_) halo_->exchange({integrator_->acceleration().data()});
}

void SemModel::set_time_step(double time_step) {
  integrator_ = std::make_unique<CentralDifference>(static_cast<std::size_t>(operator_->n_dofs()), time_step);
  block_energy_.assign(static_cast<std::size_t>(operator_->n_blocks()), 0.0);
  prediction_pending_ = false;
  // The points whose step the fused sweep leaves to add_point_terms(): the source's (a point force's or a
  // moment tensor's) and the Stacey edges'.
  deferred_points_.clear();
  for (const int dof : absorbing_dofs_) deferred_points_.push_back(dof / 2);
  for (const auto& [point, w] : source_weights_.weights) deferred_points_.push_back(point);
  for (const NodalForce& nodal : moment_forces_) deferred_points_.push_back(nodal.point);
  // MPI: the ghost points, whose acceleration comes from their owner before the velocity correction.
  if (halo_) {
    const std::vector<int> ghosts = halo_->ghost_point_list();
    deferred_points_.insert(deferred_points_.end(), ghosts.begin(), ghosts.end());
  }
  std::sort(deferred_points_.begin(), deferred_points_.end());
  deferred_points_.erase(std::unique(deferred_points_.begin(), deferred_points_.end()), deferred_points_.end());
  operator_->set_deferred_points(deferred_points_);
  absorbing_mass_.resize(absorbing_dofs_.size());
  absorbing_denominator_.resize(absorbing_dofs_.size());
  for (std::size_t k = 0; k < absorbing_dofs_.size(); ++k) {
    const auto dof = static_cast<std::size_t>(absorbing_dofs_[k]);
    absorbing_mass_[k] = 1.0 / operator_->inverse_mass()[dof / 2];
    absorbing_denominator_[k] = absorbing_mass_[k] + 0.5 * time_step * operator_->absorbing_damping()[dof];
  }
  std::fill(absorbing_force_previous_.begin(), absorbing_force_previous_.end(), 0.0);
  absorbed_work_ = 0.0;
  source_work_ = 0.0;
  time_ = 0.0;
  step_index_ = 0;
  moment_increment_ = 0.0;
  // Initial acceleration at rest: a(0) = M⁻¹ F(0).
  source_force_previous_ = source_ ? source_->time_function(0.0) : 0.0;
  add_source_acceleration(source_force_previous_, integrator_->acceleration());
  exchange_ghost_accelerations();
  sub_level_ = 0;
  if (local_) {
    // The coarse part's terms: M⁻¹ F(0) on the coarse side if the source is there, Stacey at the coarse step.
    slow_acceleration_.assign(integrator_->n_dofs(), 0.0);
    whole_stiffness_.assign(integrator_->n_dofs(), 0.0);
    if (!source_on_fine_points_) {
      std::fill(integrator_->acceleration().begin(), integrator_->acceleration().end(), 0.0);
      add_source_acceleration(source_force_previous_, slow_acceleration_);
    }
    const double coarse_step = time_step * local_->ratio();
    for (std::size_t k = 0; k < absorbing_dofs_.size(); ++k) {
      const auto dof = static_cast<std::size_t>(absorbing_dofs_[k]);
      absorbing_denominator_[k] = absorbing_mass_[k] + 0.5 * coarse_step * operator_->absorbing_damping()[dof];
    }
  }
}

void SemModel::add_source_acceleration(double amplitude, std::vector<double>& a) const {
  if (!source_) return;
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  if (source_->is_moment_source()) {
    for (const NodalForce& nodal : moment_forces_) {
      const auto point = static_cast<std::size_t>(nodal.point);
      for (std::size_t c = 0; c < 2; ++c) a[2 * point + c] += amplitude * nodal.force[c] * inverse_mass[point];
    }
    return;
  }
  for (const auto& [point, w] : source_weights_.weights) {
    for (int c = 0; c < 2; ++c) {
      a[2 * point + c] += w * amplitude * source_->direction[c] * inverse_mass[point];
    }
  }
}

void SemModel::set_state(const std::vector<double>& displacement, const std::vector<double>& velocity) {
  require(integrator_ != nullptr, "SemModel::set_state: call set_time_step() first");
  const auto n_dofs = static_cast<std::size_t>(operator_->n_dofs());
  require(displacement.size() == n_dofs && velocity.size() == n_dofs,
          "SemModel::set_state: expected " + std::to_string(n_dofs) + " entries");
  integrator_->displacement() = displacement;
  integrator_->velocity() = velocity;
  prediction_pending_ = false;
  // a = M⁻¹(F(t) − K u − C_abs v): compute_free_acceleration() evaluates at t + dt with v*, so do it here.
  std::vector<double> internal_force(n_dofs);
  operator_->apply_stiffness(displacement.data(), internal_force.data(), block_energy_.data());
  std::vector<double>& a = integrator_->acceleration();
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  const std::vector<double>& damping = operator_->absorbing_damping();
  for (std::size_t dof = 0; dof < n_dofs; ++dof) {
    a[dof] = -(internal_force[dof] + damping[dof] * velocity[dof]) * inverse_mass[dof / 2];
  }
  for (std::size_t k = 0; k < absorbing_dofs_.size(); ++k) {
    const auto dof = static_cast<std::size_t>(absorbing_dofs_[k]);
    absorbing_force_previous_[k] = damping[dof] * velocity[dof];
  }
  add_source_acceleration(source_force_previous_, a);
  if (halo_) halo_->exchange({integrator_->displacement().data(), integrator_->velocity().data(), a.data()});
  if (local_) {
    // The split: a = −M⁻¹ K_fine u at the fine points, M⁻¹ f_coarse at the slow points (the source on its side).
    std::fill(a.begin(), a.end(), 0.0);
    local_->fine_acceleration(displacement.data(), inverse_mass, a.data());
    local_->subtract_fine_stiffness(internal_force.data());
    slow_acceleration_.assign(n_dofs, 0.0);
    for (const int point : local_->slow_points()) {
      for (std::size_t c = 0; c < 2; ++c) {
        const std::size_t dof = 2 * static_cast<std::size_t>(point) + c;
        slow_acceleration_[dof] = -(internal_force[dof] + damping[dof] * velocity[dof]) * inverse_mass[dof / 2];
      }
    }
    add_source_acceleration(source_force_previous_, source_on_fine_points_ ? a : slow_acceleration_);
    sub_level_ = 0;
  }
}

double SemModel::time_step() const {
  require(integrator_ != nullptr, "SemModel: set_time_step() has not been called");
  return integrator_->time_step();
}

void SemModel::predict() {
  require(integrator_ != nullptr, "SemModel: set_time_step() has not been called");
  if (local_) {
    predict_local();
    return;
  }
  compute_step_increments(true, true);
  prediction_pending_ = true;  // u⁺, v* are computed by the sweep of compute_free_acceleration()
}

void SemModel::compute_step_increments(bool source_terms, bool absorbing_terms) {
  const double dt = integrator_->time_step();
  const std::vector<double>& v = integrator_->velocity();
  const std::vector<double>& a = integrator_->acceleration();
  // Displacement increments u⁺ − u where the work terms need them, before the update.
  for (std::size_t k = 0; absorbing_terms && k < absorbing_dofs_.size(); ++k) {
    const auto dof = static_cast<std::size_t>(absorbing_dofs_[k]);
    absorbing_increment_[k] = dt * v[dof] + 0.5 * dt * dt * a[dof];
  }
  if (source_terms) {
    source_increment_ = {0.0, 0.0};
    for (const auto& [point, w] : source_weights_.weights) {
      for (int c = 0; c < 2; ++c) {
        const std::size_t dof = 2 * static_cast<std::size_t>(point) + c;
        source_increment_[c] += w * (dt * v[dof] + 0.5 * dt * dt * a[dof]);
      }
    }
    moment_increment_ = 0.0;
    for (const NodalForce& nodal : moment_forces_) {
      for (std::size_t c = 0; c < 2; ++c) {
        const std::size_t dof = 2 * static_cast<std::size_t>(nodal.point) + c;
        moment_increment_ += nodal.force[c] * (dt * v[dof] + 0.5 * dt * dt * a[dof]);
      }
    }
  }
  if (interface_weights_.empty()) return;
  // C1 (u⁺ − u) per row: u⁺ − u once at each point the rows touch, then the rows' interpolation of it.
  const std::vector<int>& touched = interface_touched_points();
  const auto n_touched = static_cast<std::ptrdiff_t>(touched.size());
#pragma omp parallel for schedule(static) if (n_touched >= kParallelPoints)
  for (std::ptrdiff_t p = 0; p < n_touched; ++p) {
    const std::size_t dof = 2 * static_cast<std::size_t>(touched[static_cast<std::size_t>(p)]);
    for (std::size_t c = 0; c < 2; ++c) point_increment_[dof + c] = dt * v[dof + c] + 0.5 * dt * dt * a[dof + c];
  }
  if (!point_space_work()) apply_interface_rows(point_increment_, interface_increment_.data());
}

void SemModel::compute_free_acceleration() {
  require(integrator_ != nullptr, "SemModel: set_time_step() has not been called");
  if (local_) {
    compute_free_acceleration_local();
    return;
  }
  ElasticOperator::StepOptions options;
  options.time_step = integrator_->time_step();
  options.predict = prediction_pending_;
  options.correct = false;
  operator_->sweep_time_step(integrator_->displacement().data(), integrator_->velocity().data(),
                             integrator_->acceleration().data(), options, block_energy_.data());
  prediction_pending_ = false;
  add_point_terms(time_ + integrator_->time_step());
  // MPI, coupled: the interface rows read the free acceleration at ghost points too.
  if (!interface_weights_.empty()) exchange_ghost_accelerations();
}

void SemModel::add_source_term(double time_next) {
  // The source at t⁺, and its work over the step, trapezoidal in the force.
  if (!source_) return;
  const double amplitude = source_->time_function(time_next);
  add_source_acceleration(amplitude, integrator_->acceleration());
  if (source_->is_moment_source()) {
    source_work_ += 0.5 * (source_force_previous_ + amplitude) * moment_increment_;
  } else {
    for (int c = 0; c < 2; ++c) {
      source_work_ += 0.5 * (source_force_previous_ + amplitude) * source_->direction[c] * source_increment_[c];
    }
  }
  source_force_previous_ = amplitude;
}

void SemModel::add_point_terms(double time_next) {
  const std::vector<double>& v_star = integrator_->velocity();
  double* acc = integrator_->acceleration().data();
  const std::vector<double>& damping = operator_->absorbing_damping();
  add_source_term(time_next);
  // Stacey damping, implicit in v⁺ as in SPECFEM2D: with v⁺ = v* + dt/2 a⁺, the equation
  // M a⁺ = R − C v⁺ (R = F − K u⁺) gives (M + dt/2 C) a⁺ = R − C v*, diagonal per dof. Unlike the explicit
  // −C v* form, this never lowers the stability limit of the undamped scheme (the explicit form is unstable
  // near it on coarse meshes, where dt·C/M at edge points exceeds 2). Work done: trapezoidal rule on C v⁺.
  const double half_dt = 0.5 * integrator_->time_step();
  for (std::size_t k = 0; k < absorbing_dofs_.size(); ++k) {
    const auto dof = static_cast<std::size_t>(absorbing_dofs_[k]);
    const double mass = absorbing_mass_[k];  // 1 / (1 / M) and M + dt/2 C, formed by set_time_step()
    const double residual = acc[dof] * mass - damping[dof] * v_star[dof];
    acc[dof] = residual / absorbing_denominator_[k];
    const double damping_force = damping[dof] * (v_star[dof] + half_dt * acc[dof]);
    if (absorbing_owned_[k] != 0) {
      absorbed_work_ += 0.5 * (absorbing_force_previous_[k] + damping_force) * absorbing_increment_[k];
    }
    absorbing_force_previous_[k] = damping_force;
  }
}

void SemModel::correct() {
  if (local_) {
    correct_local();
    return;
  }
  exchange_ghost_accelerations();
  integrator_->correct();
  ++step_index_;
  time_ = static_cast<double>(step_index_) * integrator_->time_step();
}

void SemModel::step() {
  if (local_) {
    predict();
    compute_free_acceleration();
    correct();
    return;
  }
  // predict(), compute_free_acceleration() and correct() in one sweep over the elements: the sweep predicts,
  // computes a = −M⁻¹ K u⁺ and corrects the velocity at every point but the deferred ones (source, Stacey),
  // which add_point_terms() and the loop below finish with the same arithmetic as the separate calls.
  predict();
  ElasticOperator::StepOptions options;
  options.time_step = integrator_->time_step();
  options.predict = true;
  options.correct = true;
  operator_->sweep_time_step(integrator_->displacement().data(), integrator_->velocity().data(),
                             integrator_->acceleration().data(), options, block_energy_.data());
  prediction_pending_ = false;
  add_point_terms(time_ + integrator_->time_step());
  exchange_ghost_accelerations();
  const double half_dt = 0.5 * integrator_->time_step();
  double* v = integrator_->velocity().data();
  const double* a = integrator_->acceleration().data();
  for (const int point : deferred_points_) {
    for (int c = 0; c < 2; ++c) {
      const std::size_t dof = 2 * static_cast<std::size_t>(point) + c;
      v[dof] += half_dt * a[dof];
    }
  }
  ++step_index_;
  time_ = static_cast<double>(step_index_) * integrator_->time_step();
}

// ---- local time stepping ------------------------------------------------------------------------------------

Material SemModel::material_at_element_point(int element, int local_point) const {
  if (materials_.is_homogeneous()) return materials_.background();
  if (!materials_.has_grid()) return element_materials_[static_cast<std::size_t>(element)];
  const int np = mesh_->points_per_side();
  const auto& nodes = mesh_->basis().nodes;
  const auto p = mesh_->map_to_physical(element, nodes[static_cast<std::size_t>(local_point % np)],
                                        nodes[static_cast<std::size_t>(local_point / np)]);
  return material_in_element(element, p[0], p[1]);
}

std::vector<std::uint8_t> SemModel::coupled_fine_elements() const {
  require(!interface_weights_.empty(), "SemModel::coupled_fine_elements: call set_interface_points() first");
  const auto n_points = static_cast<std::size_t>(mesh_->n_points());
  const auto n_elements = static_cast<std::size_t>(mesh_->n_elements());
  const auto per_element = static_cast<std::size_t>(mesh_->points_per_element());
  const std::vector<int>& ibool = mesh_->ibool();
  // The points that must move with the fine levels: those C1 touches and those weighted by α1 < 1.
  std::vector<std::uint8_t> tied(n_points, 0);
  for (const PointWeights& row : interface_weights_) {
    for (const auto& [point, w] : row.weights) tied[static_cast<std::size_t>(point)] = 1;
  }
  for (std::size_t g = 0; g < n_points; ++g) {
    if (operator_->weight()[g] < 1.0) tied[g] = 1;
  }
  std::vector<std::uint8_t> core(n_elements, 0), near_core(n_points, 0);
  for (std::size_t e = 0; e < n_elements; ++e) {
    for (std::size_t q = 0; q < per_element && core[e] == 0; ++q) {
      if (tied[static_cast<std::size_t>(ibool[e * per_element + q])] != 0) core[e] = 1;
    }
    if (core[e] == 0) continue;
    for (std::size_t q = 0; q < per_element; ++q) near_core[static_cast<std::size_t>(ibool[e * per_element + q])] = 1;
  }
  std::vector<std::uint8_t> fine(n_elements, 0);  // the core and every element sharing a point with it
  for (std::size_t e = 0; e < n_elements; ++e) {
    for (std::size_t q = 0; q < per_element && fine[e] == 0; ++q) {
      if (near_core[static_cast<std::size_t>(ibool[e * per_element + q])] != 0) fine[e] = 1;
    }
  }
  return fine;
}

void SemModel::set_local_time_stepping(const std::vector<std::uint8_t>& fine_elements, int ratio) {
  require(ratio >= 1, "SemModel::set_local_time_stepping: the ratio must be >= 1, got " + std::to_string(ratio));
  integrator_.reset();  // set_time_step() again
  if (ratio == 1) {
    local_.reset();
    return;
  }
  if (ranks_ != nullptr) {
    throw Error("the SEM's local time stepping (each model at its own time step) runs on one process: start the SEM "
                "without mpirun, or run both models at one step");
  }
  OperatorOptions options;
  options.weight = weight_;
  auto local = std::make_unique<LocalTimeStepping>(
      *mesh_, fine_elements, ratio,
      [this](int element, int local_point) { return material_at_element_point(element, local_point); }, options);
  const std::vector<double>& damping = operator_->absorbing_damping();
  for (const int point : local->fine_points()) {
    if (damping[2 * static_cast<std::size_t>(point)] != 0.0 || damping[2 * static_cast<std::size_t>(point) + 1] != 0.0) {
      throw Error("the SEM's fine region (the elements stepping at the fine step) touches a Stacey absorbing edge at "
                  "(x, z) = (" + format_number(mesh_->x()[static_cast<std::size_t>(point)]) + ", " +
                  format_number(mesh_->z()[static_cast<std::size_t>(point)]) +
                  ") m; keep the DEM patch at least two elements away from the absorbing edges, or run both models "
                  "at one step");
    }
  }
  for (const PointWeights& row : interface_weights_) {
    for (const auto& [point, w] : row.weights) {
      require(!local->is_slow_point(point), "SemModel::set_local_time_stepping: interface point on GLL point " +
                                                std::to_string(point) + " would take the coarse kicks; the fine "
                                                "region must hold every point C1 touches and one layer beyond");
    }
  }
  // The source goes with the side its points are on; across the two (an edge between them) it is refused.
  std::vector<int> source_points;
  for (const auto& [point, w] : source_weights_.weights) source_points.push_back(point);
  for (const NodalForce& nodal : moment_forces_) source_points.push_back(nodal.point);
  std::size_t on_fine = 0;
  for (const int point : source_points) on_fine += local->is_fine_point(point) ? 1 : 0;
  std::size_t on_coarse_only = 0;
  for (const int point : source_points) on_coarse_only += local->is_fine_point(point) ? 0 : 1;
  if (on_fine > 0 && on_coarse_only > 0) {
    throw Error("the SEM's source at (x, z) = (" + format_number(source_->x) + ", " + format_number(source_->z) +
                ") m lies on the edge of the fine region (the elements stepping at the fine step): move it into an "
                "element wholly inside or outside that region");
  }
  source_on_fine_points_ = !source_points.empty() && on_coarse_only == 0;
  // The pointwise passes of a coarse step, fused (predict_local, finish_coarse_step): which slow points drift,
  // and which wait for the source's and the Stacey edges' terms before their end kick.
  coarse_only_point_.assign(static_cast<std::size_t>(mesh_->n_points()), 0);
  for (const int point : local->coarse_only_points()) coarse_only_point_[static_cast<std::size_t>(point)] = 1;
  std::vector<std::uint8_t> later(static_cast<std::size_t>(mesh_->n_points()), 0);
  for (const int dof : absorbing_dofs_) later[static_cast<std::size_t>(dof / 2)] = 1;
  if (!source_on_fine_points_) {
    for (const int point : source_points) later[static_cast<std::size_t>(point)] = 1;
  }
  kicked_later_.assign(later.size(), 0);
  slow_kicked_later_.clear();
  for (const int point : local->slow_points()) {
    if (later[static_cast<std::size_t>(point)] == 0) continue;
    kicked_later_[static_cast<std::size_t>(point)] = 1;
    slow_kicked_later_.push_back(point);
  }
  local_ = std::move(local);
  Logger("sem").info("local time stepping, " + std::to_string(local_->n_fine_elements()) + " of " +
           std::to_string(mesh_->n_elements()) + " elements at the fine step (" +
           std::to_string(local_->fine_points().size()) + " points), the others at " + std::to_string(ratio) +
           " fine steps; the source steps with the " + (source_on_fine_points_ ? "fine" : "coarse") + " region");
}

double SemModel::coarse_stability_limit() const {
  require(local_ != nullptr, "SemModel::coarse_stability_limit: no local time stepping set");
  const double lambda = max_eigenvalue([this](const double* y, double* ky) {
    local_->apply_coarse_stiffness(*operator_, y, ky);
  }, 200);
  return leading_bits(2.0 / std::sqrt(lambda), 30);
}

double SemModel::coupled_coarse_stability_limit() {
  set_local_time_stepping(coupled_fine_elements(), 2);  // the ratio does not enter the limit
  const double limit = coarse_stability_limit();
  set_local_time_stepping({}, 1);
  return limit;
}

void SemModel::predict_local() {
  const double dt = integrator_->time_step();
  const double coarse_step = dt * local_->ratio();
  std::vector<double>& u = integrator_->displacement();
  std::vector<double>& v = integrator_->velocity();
  const std::vector<double>& a = integrator_->acceleration();
  if (sub_level_ == 0) {
    // The start of the coarse step's work increments.
    coarse_start_.clear();
    if (!source_on_fine_points_) {
      for (const auto& [point, w] : source_weights_.weights) {
        coarse_start_.push_back(u[2 * static_cast<std::size_t>(point)]);
        coarse_start_.push_back(u[2 * static_cast<std::size_t>(point) + 1]);
      }
      for (const NodalForce& nodal : moment_forces_) {
        coarse_start_.push_back(u[2 * static_cast<std::size_t>(nodal.point)]);
        coarse_start_.push_back(u[2 * static_cast<std::size_t>(nodal.point) + 1]);
      }
    }
    // The first half of the coarse kick and, in the same pass, the drift of the coarse-only points over the
    // whole coarse step at the kicked velocity (u ← u + Δt v). Nothing moves those points' v during the fine
    // levels (no fine element holds them, and the ties touch fine points only), so drifting now gives the bits
    // of drifting at the step's end; between coarse levels they hold the coming coarse level's displacement.
    const std::vector<int>& slow = local_->slow_points();
    const auto n_slow = static_cast<std::ptrdiff_t>(slow.size());
    const double half_step = 0.5 * coarse_step;
#pragma omp parallel for schedule(static) if (n_slow >= kParallelPoints)
    for (std::ptrdiff_t i = 0; i < n_slow; ++i) {
      const auto point = static_cast<std::size_t>(slow[static_cast<std::size_t>(i)]);
      const std::size_t dof = 2 * point;
      v[dof] += half_step * slow_acceleration_[dof];
      v[dof + 1] += half_step * slow_acceleration_[dof + 1];
      if (coarse_only_point_[point] != 0) {
        u[dof] += coarse_step * v[dof];
        u[dof + 1] += coarse_step * v[dof + 1];
      }
    }
  }
  compute_step_increments(source_on_fine_points_, false);
  const std::vector<int>& fine = local_->fine_points();
  const auto n_fine = static_cast<std::ptrdiff_t>(fine.size());
#pragma omp parallel for schedule(static) if (n_fine >= kParallelPoints)
  for (std::ptrdiff_t i = 0; i < n_fine; ++i) {
    for (std::size_t c = 0; c < 2; ++c) {
      const std::size_t dof = 2 * static_cast<std::size_t>(fine[static_cast<std::size_t>(i)]) + c;
      u[dof] += dt * v[dof] + 0.5 * dt * dt * a[dof];
      v[dof] += 0.5 * dt * a[dof];
    }
  }
}

void SemModel::compute_free_acceleration_local() {
  std::vector<double>& a = integrator_->acceleration();
  local_->fine_acceleration(integrator_->displacement().data(), operator_->inverse_mass(), a.data());
  if (source_on_fine_points_) add_source_term(time_ + integrator_->time_step());
}

void SemModel::correct_local() {
  kick(local_->fine_points(), 0.5 * integrator_->time_step(), integrator_->acceleration(), integrator_->velocity());
  ++step_index_;
  time_ = static_cast<double>(step_index_) * integrator_->time_step();
  if (++sub_level_ == local_->ratio()) {
    sub_level_ = 0;
    finish_coarse_step();
  }
}

void SemModel::finish_coarse_step() {
  const double coarse_step = integrator_->time_step() * local_->ratio();
  std::vector<double>& u = integrator_->displacement();
  std::vector<double>& v = integrator_->velocity();
  // (The coarse-only points drifted with the step's first half kick: predict_local.)
  // f_coarse = −(K u − K_fine u) at the slow points; the whole sweep also gives the elements' strain energies.
  operator_->apply_stiffness(u.data(), whole_stiffness_.data(), block_energy_.data());
  local_->subtract_fine_stiffness(whole_stiffness_.data());
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  const std::vector<int>& slow = local_->slow_points();
  const auto n_slow = static_cast<std::ptrdiff_t>(slow.size());
  const double half_step = 0.5 * coarse_step;
  // The slow acceleration and, in the same pass, the second half kick, except at the points whose acceleration
  // the source and the Stacey edges still change (kicked below).
#pragma omp parallel for schedule(static) if (n_slow >= kParallelPoints)
  for (std::ptrdiff_t i = 0; i < n_slow; ++i) {
    const auto point = static_cast<std::size_t>(slow[static_cast<std::size_t>(i)]);
    for (std::size_t c = 0; c < 2; ++c) slow_acceleration_[2 * point + c] = -whole_stiffness_[2 * point + c] * inverse_mass[point];
    if (kicked_later_[point] == 0) {
      for (std::size_t c = 0; c < 2; ++c) v[2 * point + c] += half_step * slow_acceleration_[2 * point + c];
    }
  }
  if (source_ && !source_on_fine_points_) {
    const double amplitude = source_->time_function(time_);
    add_source_acceleration(amplitude, slow_acceleration_);
    double work = 0.0;  // force · (u⁺ − u) over the coarse step, trapezoidal in the force
    std::size_t k = 0;
    for (const auto& [point, w] : source_weights_.weights) {
      for (std::size_t c = 0; c < 2; ++c, ++k) {
        const double increment = u[2 * static_cast<std::size_t>(point) + c] - coarse_start_[k];
        work += w * source_->direction[c] * increment;
      }
    }
    for (const NodalForce& nodal : moment_forces_) {
      for (std::size_t c = 0; c < 2; ++c, ++k) {
        work += nodal.force[c] * (u[2 * static_cast<std::size_t>(nodal.point) + c] - coarse_start_[k]);
      }
    }
    source_work_ += 0.5 * (source_force_previous_ + amplitude) * work;
    source_force_previous_ = amplitude;
  }
  // Stacey, implicit in the coarse kick as in the single-rate step (the Stacey points are coarse-only: their
  // velocity v* is constant over the fine levels, and u⁺ − u = Δt v*).
  const std::vector<double>& damping = operator_->absorbing_damping();
  for (std::size_t k = 0; k < absorbing_dofs_.size(); ++k) {
    const auto dof = static_cast<std::size_t>(absorbing_dofs_[k]);
    const double residual = slow_acceleration_[dof] * absorbing_mass_[k] - damping[dof] * v[dof];
    slow_acceleration_[dof] = residual / absorbing_denominator_[k];
    const double damping_force = damping[dof] * (v[dof] + 0.5 * coarse_step * slow_acceleration_[dof]);
    absorbed_work_ += 0.5 * (absorbing_force_previous_[k] + damping_force) * (coarse_step * v[dof]);
    absorbing_force_previous_[k] = damping_force;
  }
  kick(slow_kicked_later_, half_step, slow_acceleration_, v);
}

SemEnergy SemModel::energy() const {
  SemEnergy energy;
  // ½ uᵀ K u as the sum of the elements' energies u_eᵀ K_e u_e (non-negative terms), in block order (an MPI
  // rank's blocks count its own elements only: ElasticOperator's own_elements).
  double work = 0.0;
  for (const double e : block_energy_) work += e;
  energy.strain = 0.5 * work;
  energy.absorbed = absorbed_work_;
  energy.source_work = source_work_;
  if (!halo_) {
    energy.kinetic = operator_->kinetic_energy(integrator_->velocity().data());
    return energy;
  }
  const std::vector<double>& v = integrator_->velocity();
  const std::vector<double>& mass = operator_->mass();
  const std::vector<std::uint8_t>& owned = halo_->owned_points();
  double twice_kinetic = 0.0;
  for (std::size_t g = 0; g < owned.size(); ++g) {
    if (owned[g] != 0) twice_kinetic += mass[g] * (v[2 * g] * v[2 * g] + v[2 * g + 1] * v[2 * g + 1]);
  }
  const std::vector<double> total =
      ranks_->sum(std::vector<double>{0.5 * twice_kinetic, energy.strain, energy.absorbed, energy.source_work});
  energy.kinetic = total[0];
  energy.strain = total[1];
  energy.absorbed = total[2];
  energy.source_work = total[3];
  return energy;
}

bool SemModel::covers(double x, double z) const {
  try {
    (void)mesh_->locate(x, z);
    return true;
  } catch (const Error&) {
    return false;
  }
}

std::vector<std::uint8_t> SemModel::covers(const std::vector<double>& x, const std::vector<double>& z) const {
  require(x.size() == z.size(), "SemModel::covers: need as many x as z");
  std::vector<std::uint8_t> covered(x.size(), 0);
  for (std::size_t k = 0; k < x.size(); ++k) covered[k] = covers(x[k], z[k]) ? 1 : 0;
  if (ranks_ == nullptr) return covered;
  const std::vector<std::int64_t> all = ranks_->all_gather(std::vector<std::int64_t>(covered.begin(), covered.end()));
  for (std::size_t r = 1; r < static_cast<std::size_t>(ranks_->size()); ++r) {
    for (std::size_t k = 0; k < x.size(); ++k) covered[k] |= static_cast<std::uint8_t>(all[r * x.size() + k]);
  }
  return covered;
}

std::array<double, 2> SemModel::receiver_displacement(std::size_t receiver) const {
  const std::vector<double>& u = integrator_->displacement();
  std::array<double, 2> value{0.0, 0.0};
  for (const auto& [point, w] : receiver_weights_[receiver].weights) {
    value[0] += w * u[2 * static_cast<std::size_t>(point)];
    value[1] += w * u[2 * static_cast<std::size_t>(point) + 1];
  }
  return value;
}

void SemModel::set_interface_points(const std::vector<double>& x, const std::vector<double>& z) {
  require(x.size() == z.size() && !x.empty(), "SemModel::set_interface_points: need as many x as z, at least one");
  const std::vector<double>& damping = operator_->absorbing_damping();
  interface_weights_.clear();
  interface_x_ = x;
  interface_z_ = z;
  // MPI: the rank computing each row owns the lowest element holding the point (the serial run's); the ranks
  // holding that element as a halo element take its weights too (own points always have all their elements).
  std::vector<std::int64_t> holder;  // the serial run's element of each point (MPI)
  interface_rank_.assign(x.size(), 0);
  if (ranks_ != nullptr) {
    constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max();
    std::vector<std::int64_t> element(x.size(), kNone);
    for (std::size_t i = 0; i < x.size(); ++i) {
      try {
        const int e = mesh_->locate(x[i], z[i]).element;
        if (part_->own[static_cast<std::size_t>(e)] != 0) element[i] = part_->global_element[static_cast<std::size_t>(e)];
      } catch (const Error&) {
        // not in this rank's part
      }
    }
    const std::vector<std::int64_t> all = ranks_->all_gather(element);
    holder.assign(x.size(), kNone);
    for (std::size_t i = 0; i < x.size(); ++i) {
      for (int r = 0; r < ranks_->size(); ++r) {
        const std::int64_t candidate = all[static_cast<std::size_t>(r) * x.size() + i];
        if (candidate < holder[i]) {
          holder[i] = candidate;
          interface_rank_[i] = r;
        }
      }
      if (holder[i] == kNone) {
        throw Error("interface point " + std::to_string(i) + " at (x, z) = (" + format_number(x[i]) + ", " +
                    format_number(z[i]) + ") m is not in the SEM mesh (no rank's part holds it)");
      }
    }
  }
  // MPI: the first row (over all ranks) touching a Stacey edge, so that every rank refuses the same point.
  std::int64_t first_on_edge = std::numeric_limits<std::int64_t>::max();
  std::vector<SpectralMesh::Location> locations(x.size());  // element −1: the row is another rank's
  for (std::size_t i = 0; i < x.size(); ++i) {
    PointWeights weights;
    if (ranks_ != nullptr && !std::binary_search(part_->global_element.begin(), part_->global_element.end(),
                                                 static_cast<int>(holder[i]))) {
      interface_weights_.push_back(std::move(weights));  // no point of this rank is in the row
      continue;
    }
    if (ranks_ != nullptr) {
      require(part_->global_element[static_cast<std::size_t>(mesh_->locate(x[i], z[i]).element)] == holder[i],
              "SemModel::set_interface_points: rank " + std::to_string(ranks_->rank()) + " locates interface point " +
                  std::to_string(i) + " in another element than the whole mesh does");
    }
    try {
      weights.weights = mesh_->interpolation_weights(x[i], z[i]);
      locations[i] = mesh_->locate(x[i], z[i]);
    } catch (const Error& error) {
      throw Error("interface point " + std::to_string(i) + " at (x, z) = (" + format_number(x[i]) + ", " +
                  format_number(z[i]) + ") m is not in the SEM mesh: " + error.what());
    }
    // Drop the exact zeros of the tensor-product basis (a point on an element edge touches fewer points).
    auto& list = weights.weights;
    list.erase(std::remove_if(list.begin(), list.end(), [](const auto& entry) { return entry.second == 0.0; }),
               list.end());
    for (const auto& [point, w] : list) {
      if (damping[2 * static_cast<std::size_t>(point)] != 0.0) {
        first_on_edge = std::min(first_on_edge, static_cast<std::int64_t>(i));
      }
    }
    interface_weights_.push_back(std::move(weights));
  }
  if (ranks_ != nullptr) first_on_edge = ranks_->min(first_on_edge);
  if (first_on_edge != std::numeric_limits<std::int64_t>::max()) {
    const auto i = static_cast<std::size_t>(first_on_edge);
    throw Error("interface point " + std::to_string(i) + " at (x, z) = (" + format_number(x[i]) + ", " +
                format_number(z[i]) + ") m touches a Stacey absorbing edge; keep the overlap away from them");
  }
  interface_increment_.assign(n_interface_rows(), 0.0);
  root_increment_.assign(n_interface_rows(), 0.0);
  interface_force_previous_.assign(n_interface_rows(), 0.0);
  multiplier_work_ = 0.0;
  // The steps' C1 and C1ᵀ in tensor form; an MPI rank orders a point's elements by their global numbers.
  std::vector<std::int64_t> order_keys;
  if (part_) order_keys.assign(part_->global_element.begin(), part_->global_element.end());
  interface_rows_ = InterfaceRows(*mesh_, locations, order_keys);
  interface_point_force_.assign(2 * interface_rows_.points().size(), 0.0);
  point_force_previous_.assign(interface_point_force_.size(), 0.0);
  interface_point_rows_ = InterfacePointRows{};
  point_increment_.assign(2 * static_cast<std::size_t>(mesh_->n_points()), 0.0);
}

void SemModel::set_interface_nodes(const std::vector<int>& points) {
  require(!points.empty(), "SemModel::set_interface_nodes: need at least one point");
  std::vector<int> sorted = points;
  std::sort(sorted.begin(), sorted.end());
  require(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end(),
          "SemModel::set_interface_nodes: a GLL point is listed twice (its two rows would make H singular)");
  interface_weights_.clear();
  for (const int point : points) {
    require(point >= 0 && point < mesh_->n_points(), "SemModel::set_interface_nodes: point " +
                                                         std::to_string(point) + " is not a GLL point of the mesh");
    require(operator_->absorbing_damping()[2 * static_cast<std::size_t>(point)] == 0.0,
            "SemModel::set_interface_nodes: GLL point " + std::to_string(point) + " lies on a Stacey absorbing edge");
    interface_weights_.push_back(PointWeights{{{point, -1.0}}});
  }
  interface_rows_ = InterfaceRows{};
  interface_point_force_.clear();
  point_force_previous_.clear();
  interface_increment_.assign(n_interface_rows(), 0.0);
  interface_force_previous_.assign(n_interface_rows(), 0.0);
  multiplier_work_ = 0.0;
  interface_point_rows_ = InterfacePointRows::of(interface_weights_);
  point_increment_.assign(2 * static_cast<std::size_t>(mesh_->n_points()), 0.0);
}

SemModel::InterfacePointRows SemModel::InterfacePointRows::of(const std::vector<PointWeights>& rows) {
  // Counting sort of the (row, point, weight) entries by point; within a point the rows stay in row order.
  int max_point = -1;
  for (const PointWeights& row : rows) {
    for (const auto& [point, w] : row.weights) max_point = std::max(max_point, point);
  }
  std::vector<std::size_t> count(static_cast<std::size_t>(max_point + 1), 0);
  for (const PointWeights& row : rows) {
    for (const auto& [point, w] : row.weights) ++count[static_cast<std::size_t>(point)];
  }
  InterfacePointRows out;
  std::vector<std::size_t> slot(count.size(), 0);
  out.start.assign(1, 0);
  for (std::size_t g = 0; g < count.size(); ++g) {
    if (count[g] == 0) continue;
    slot[g] = out.start.back();
    out.point.push_back(static_cast<int>(g));
    out.start.push_back(out.start.back() + count[g]);
  }
  out.row.resize(out.start.back());
  out.weight.resize(out.start.back());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (const auto& [point, w] : rows[i].weights) {
      const std::size_t k = slot[static_cast<std::size_t>(point)]++;
      out.row[k] = static_cast<std::int32_t>(i);
      out.weight[k] = w;
    }
  }
  return out;
}

SparseTriplets SemModel::interface_operator() const {
  SparseTriplets h;
  h.n_rows = static_cast<std::int64_t>(n_interface_rows());
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  // H1 = C1 M1⁻¹ C1ᵀ, the same for both components (M1 is lumped): rows i and j couple through every GLL point
  // g they share, by w_i(g) w_j(g) / m(g). Assembled row by row with a dense accumulator, so that each entry is
  // sent once: points in the same element share all its GLL points, and with multipliers over the whole band
  // (~18 points per element) the unassembled sum had tens of times more terms than H has entries.
  std::vector<std::vector<std::pair<std::size_t, double>>> rows_of_point(static_cast<std::size_t>(mesh_->n_points()));
  for (std::size_t i = 0; i < interface_weights_.size(); ++i) {
    for (const auto& [point, w] : interface_weights_[i].weights) rows_of_point[static_cast<std::size_t>(point)].emplace_back(i, w);
  }
  std::vector<double> row_values(interface_weights_.size(), 0.0);
  std::vector<char> touched(interface_weights_.size(), 0);
  std::vector<std::size_t> columns;
  for (std::size_t i = 0; i < interface_weights_.size(); ++i) {
    for (const auto& [point, wi] : interface_weights_[i].weights) {
      const auto g = static_cast<std::size_t>(point);
      for (const auto& [j, wj] : rows_of_point[g]) {
        if (touched[j] == 0) {
          touched[j] = 1;
          columns.push_back(j);
        }
        row_values[j] += wi * wj * inverse_mass[g];
      }
    }
    std::sort(columns.begin(), columns.end());
    for (int c = 0; c < 2; ++c) {
      for (const std::size_t j : columns) {
        h.add(static_cast<std::int64_t>(2 * i + c), static_cast<std::int64_t>(2 * j + c), row_values[j]);
      }
    }
    for (const std::size_t j : columns) {
      row_values[j] = 0.0;
      touched[j] = 0;
    }
    columns.clear();
  }
  return h;
}

namespace {

// H1's factors from C1's rows, each a list of (GLL point, weight), and 1/M at those points: B's columns are the
// points touched, in increasing point index (interface_operator_factors).
InterfaceOperatorParts factors_from_rows(const std::vector<std::vector<std::pair<std::int64_t, double>>>& rows,
                                         const std::function<double(std::int64_t)>& inverse_mass) {
  InterfaceOperatorParts h;
  h.matrix.n_rows = static_cast<std::int64_t>(2 * rows.size());
  std::vector<std::int64_t> points;
  for (const auto& row : rows) {
    for (const auto& [point, w] : row) points.push_back(point);
  }
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  h.n_inner = static_cast<std::int64_t>(2 * points.size());
  for (const std::int64_t point : points) {
    for (int c = 0; c < 2; ++c) h.inner.push_back(inverse_mass(point));
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (const auto& [point, w] : rows[i]) {
      const auto j = static_cast<std::int64_t>(std::lower_bound(points.begin(), points.end(), point) - points.begin());
      for (int c = 0; c < 2; ++c) {
        h.factor_rows.push_back(static_cast<std::int64_t>(2 * i + c));
        h.factor_cols.push_back(2 * j + c);
        h.factor_values.push_back(w);
      }
    }
  }
  return h;
}

}  // namespace

std::vector<double> SemModel::gather_interface_rows(std::size_t per_row,
                                                    const std::function<void(std::size_t, double*)>& values) const {
  return ranks_->gather_rows(
      interface_weights_.size(), per_row, [&](std::size_t i) { return interface_rank_[i] == ranks_->rank(); }, values);
}

InterfaceOperatorParts SemModel::interface_operator_factors() const {
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  std::vector<std::vector<std::pair<std::int64_t, double>>> rows(interface_weights_.size());
  if (ranks_ == nullptr) {
    for (std::size_t i = 0; i < rows.size(); ++i) {
      for (const auto& [point, w] : interface_weights_[i].weights) rows[i].emplace_back(point, w);
    }
    return factors_from_rows(rows, [&](std::int64_t point) { return inverse_mass[static_cast<std::size_t>(point)]; });
  }
  // MPI: each row from the rank computing it, [n, (point in the whole mesh's numbering, weight, 1/M) × n],
  // padded to the largest row (rows of one element hold at most its points).
  const auto per_element = static_cast<std::size_t>(mesh_->points_per_element());
  const std::size_t per_row = 1 + 3 * per_element;
  const std::vector<double> gathered = gather_interface_rows(per_row, [&](std::size_t i, double* out) {
    const auto& weights = interface_weights_[i].weights;
    out[0] = static_cast<double>(weights.size());
    for (std::size_t k = 0; k < weights.size(); ++k) {
      const auto point = static_cast<std::size_t>(weights[k].first);
      out[1 + 3 * k] = static_cast<double>(serial_point_[point]);
      out[2 + 3 * k] = weights[k].second;
      out[3 + 3 * k] = inverse_mass[point];
    }
    std::fill(out + 1 + 3 * weights.size(), out + per_row, 0.0);
  });
  if (ranks_->rank() != 0) return {};
  std::vector<std::pair<std::int64_t, double>> mass_of_point;  // (point, 1/M)
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double* row = gathered.data() + per_row * i;
    for (std::size_t k = 0; k < static_cast<std::size_t>(row[0]); ++k) {
      const auto point = static_cast<std::int64_t>(row[1 + 3 * k]);
      rows[i].emplace_back(point, row[2 + 3 * k]);
      mass_of_point.emplace_back(point, row[3 + 3 * k]);
    }
  }
  std::sort(mass_of_point.begin(), mass_of_point.end());
  return factors_from_rows(rows, [&](std::int64_t point) {
    return std::lower_bound(mass_of_point.begin(), mass_of_point.end(), std::make_pair(point, -1.0))->second;
  });
}

namespace {

// Row i of C1 applied to the field `f` (2 per point, interleaved): out[0], out[1].
void interpolate_row(const std::vector<std::pair<int, double>>& weights, const std::vector<double>& f, double* out) {
  double x = 0.0, z = 0.0;
  for (const auto& [point, w] : weights) {
    x += w * f[2 * static_cast<std::size_t>(point)];
    z += w * f[2 * static_cast<std::size_t>(point) + 1];
  }
  out[0] = x;
  out[1] = z;
}

}  // namespace

void SemModel::interpolate_rows(const std::vector<PointWeights>& rows, const std::vector<double>& f, double* out) {
  const auto n = static_cast<std::ptrdiff_t>(rows.size());
#pragma omp parallel for schedule(static) if (n >= kParallelPoints)
  for (std::ptrdiff_t i = 0; i < n; ++i) interpolate_row(rows[static_cast<std::size_t>(i)].weights, f, out + 2 * i);
}

void SemModel::apply_interface_rows(const std::vector<double>& f, double* out) const {
  if (interface_rows_.empty()) {
    interpolate_rows(interface_weights_, f, out);
  } else {
    interface_rows_.interpolate(f.data(), out);
  }
}

void SemModel::apply_interface_row(std::size_t i, const std::vector<double>& f, double* out) const {
  if (interface_rows_.empty()) {
    interpolate_row(interface_weights_[i].weights, f, out);
  } else {
    interface_rows_.interpolate_row(i, f.data(), out);
  }
}

const std::vector<int>& SemModel::interface_touched_points() const {
  return interface_rows_.empty() ? interface_point_rows_.point : interface_rows_.points();
}

void SemModel::interface_acceleration(double* out) const {
  const std::vector<double>& a = integrator_->acceleration();
  if (ranks_ == nullptr) {
    apply_interface_rows(a, out);
    return;
  }
  // MPI: g1 and the step's C1 (u⁺ − u) of each row, from the rank computing it; rank 0 keeps the increments for
  // the multipliers' work.
  const std::vector<double> rows = gather_interface_rows(4, [&](std::size_t i, double* values) {
    apply_interface_row(i, a, values);
    values[2] = interface_increment_[2 * i];
    values[3] = interface_increment_[2 * i + 1];
  });
  for (std::size_t i = 0; i < rows.size() / 4; ++i) {
    out[2 * i] = rows[4 * i];
    out[2 * i + 1] = rows[4 * i + 1];
    root_increment_[2 * i] = rows[4 * i + 2];
    root_increment_[2 * i + 1] = rows[4 * i + 3];
  }
}

void SemModel::interpolate_at_interface(const std::vector<double>& field, double* out) const {
  if (ranks_ == nullptr) {
    apply_interface_rows(field, out);
    return;
  }
  const std::vector<double> rows =
      gather_interface_rows(2, [&](std::size_t i, double* values) { apply_interface_row(i, field, values); });
  std::copy(rows.begin(), rows.end(), out);
}

void SemModel::interface_displacement(double* out) const { interpolate_at_interface(integrator_->displacement(), out); }

void SemModel::interface_velocity(double* out) const { interpolate_at_interface(integrator_->velocity(), out); }

double SemModel::multiplier_work() const {
  if (ranks_ == nullptr) return multiplier_work_;
  return ranks_->all_gather(std::vector<double>{multiplier_work_})[0];  // rank 0's sum
}

std::vector<std::pair<Material, std::string>> SemModel::interface_materials() const {
  std::vector<std::pair<Material, std::string>> out;
  if (ranks_ == nullptr) {
    for (std::size_t i = 0; i < interface_x_.size(); ++i) out.push_back(material_at(interface_x_[i], interface_z_[i]));
    return out;
  }
  // MPI: from the rank computing each row: the material's eight values and its region (−1: the background).
  const std::vector<double> rows = gather_interface_rows(9, [&](std::size_t i, double* values) {
    const Material m = material_at(interface_x_[i], interface_z_[i]).first;
    const double fields[8] = {m.density, m.young_modulus, m.poisson_ratio, m.lambda,
                              m.mu, m.p_wave_speed, m.s_wave_speed, m.rayleigh_wave_speed};
    std::copy(fields, fields + 8, values);
    values[8] = element_region_[static_cast<std::size_t>(mesh_->locate(interface_x_[i], interface_z_[i]).element)];
  });
  for (std::size_t i = 0; i < rows.size() / 9; ++i) {
    const double* v = rows.data() + 9 * i;
    Material m;
    m.density = v[0];
    m.young_modulus = v[1];
    m.poisson_ratio = v[2];
    m.lambda = v[3];
    m.mu = v[4];
    m.p_wave_speed = v[5];
    m.s_wave_speed = v[6];
    m.rayleigh_wave_speed = v[7];
    const auto k = static_cast<int>(v[8]);
    out.emplace_back(m, k >= 0 ? materials_.regions()[static_cast<std::size_t>(k)].origin
                               : (materials_.has_grid() ? materials_.grid_source().origin : materials_.background_origin()));
  }
  return out;
}

void SemModel::apply_interface_multipliers(const double* multipliers) {
  std::vector<double>& a = integrator_->acceleration();
  const std::vector<double>& inverse_mass = operator_->inverse_mass();
  if (!interface_rows_.empty()) {
    // a −= M⁻¹ C1ᵀ Λ: the same bit for bit on any number of threads, and (MPI) on every rank holding the point
    // (InterfaceRows::transpose).
    interface_rows_.transpose(multipliers, interface_point_force_.data());
    const std::vector<int>& points = interface_rows_.points();
    const auto n_points = static_cast<std::ptrdiff_t>(points.size());
#pragma omp parallel for schedule(static) if (n_points >= kParallelPoints)
    for (std::ptrdiff_t p = 0; p < n_points; ++p) {
      const auto g = static_cast<std::size_t>(points[static_cast<std::size_t>(p)]);
      a[2 * g] -= inverse_mass[g] * interface_point_force_[2 * static_cast<std::size_t>(p)];
      a[2 * g + 1] -= inverse_mass[g] * interface_point_force_[2 * static_cast<std::size_t>(p) + 1];
    }
  } else {
    // Node ties: point by point, each point summing its rows in row order (interface_point_rows_).
    const InterfacePointRows& by_point = interface_point_rows_;
    const auto n_points = static_cast<std::ptrdiff_t>(by_point.point.size());
    for (std::ptrdiff_t p = 0; p < n_points; ++p) {
      double x = 0.0, z = 0.0;
      for (std::size_t k = by_point.start[static_cast<std::size_t>(p)]; k < by_point.start[static_cast<std::size_t>(p) + 1]; ++k) {
        const auto row = static_cast<std::size_t>(by_point.row[k]);
        x += by_point.weight[k] * multipliers[2 * row];
        z += by_point.weight[k] * multipliers[2 * row + 1];
      }
      const auto g = static_cast<std::size_t>(by_point.point[static_cast<std::size_t>(p)]);
      a[2 * g] -= inverse_mass[g] * x;
      a[2 * g + 1] -= inverse_mass[g] * z;
    }
  }
  // The interface force on the SEM is −C1ᵀ Λ: its work over the step, trapezoidal in Λ. Serial, interpolated
  // ties: from the points, Σ_r Λ_r (C1 Δu)_r = Σ_g (C1ᵀ Λ)_g Δu_g (1 629 points instead of 25 838 rows on the
  // 1.25 m band, and no product C1 Δu). MPI: on rank 0, from every row's increment, in the serial order.
  if (point_space_work()) {
    const std::vector<int>& points = interface_rows_.points();
    for (std::size_t p = 0; p < points.size(); ++p) {
      const std::size_t dof = 2 * static_cast<std::size_t>(points[p]);
      for (std::size_t c = 0; c < 2; ++c) {
        multiplier_work_ -= 0.5 * (point_force_previous_[2 * p + c] + interface_point_force_[2 * p + c]) *
                            point_increment_[dof + c];
      }
    }
    point_force_previous_ = interface_point_force_;
    std::copy(multipliers, multipliers + n_interface_rows(), interface_force_previous_.begin());
    return;
  }
  if (ranks_ != nullptr && ranks_->rank() != 0) return;
  const std::vector<double>& increment = ranks_ != nullptr ? root_increment_ : interface_increment_;
  for (std::size_t r = 0; r < n_interface_rows(); ++r) {
    multiplier_work_ -= 0.5 * (interface_force_previous_[r] + multipliers[r]) * increment[r];
    interface_force_previous_[r] = multipliers[r];
  }
}

void SemModel::check_state(double energy_bound) const {
  const std::vector<double>& u = integrator_->displacement();
  const std::vector<double>& v = integrator_->velocity();
  {
    // Fast path: 0·x is 0 for a finite x and NaN otherwise; the sum is 0 exactly when every value is finite.
    double probe = 0.0;
    const double* pu = u.data();
    const double* pv = v.data();
    const auto n = static_cast<std::ptrdiff_t>(u.size());
#pragma omp parallel for simd reduction(+ : probe) schedule(static) if (n > 200000)
    for (std::ptrdiff_t i = 0; i < n; ++i) probe += 0.0 * pu[i] + 0.0 * pv[i];
    // MPI: every rank takes the same branch (energy() is a collective).
    const bool all_finite = ranks_ == nullptr ? probe == 0.0 : ranks_->max(probe == 0.0 ? 0.0 : 1.0) == 0.0;
    if (all_finite) {
      const SemEnergy e = energy();
      if (std::isfinite(e.total_mechanical()) && e.total_mechanical() <= energy_bound) return;
    }
  }
  // Something is wrong: find the place of the largest (or the first non-finite) displacement for the message.
  std::size_t worst = 0;
  double worst_value = 0.0;
  bool finite = true;
  for (std::size_t i = 0; i < u.size(); ++i) {
    const double value = std::abs(u[i]);
    if (!std::isfinite(value) || !std::isfinite(v[i])) {
      finite = false;
      worst = i;
      break;
    }
    if (value > worst_value) {
      worst_value = value;
      worst = i;
    }
  }
  if (ranks_ != nullptr) finite = ranks_->min(finite ? 1.0 : 0.0) == 1.0;
  const SemEnergy e = finite ? energy() : SemEnergy{};
  const bool bounded = std::isfinite(e.total_mechanical()) && e.total_mechanical() <= energy_bound;
  if (finite && bounded) return;
  const std::size_t point = worst / 2;
  std::ostringstream message;
  message << "SEM run unstable at step " << step_index_ << ", t = " << time_ << " s: ";
  if (!finite) {
    message << "non-finite displacement or velocity";
  } else {
    message << "mechanical energy " << e.total_mechanical() << " J/m exceeds the bound " << energy_bound
            << " J/m (10x the energy put in)";
  }
  message << " at global point " << point << " (x, z) = (" << mesh_->x()[point] << ", " << mesh_->z()[point]
          << ") m, |u| = " << worst_value << " m. Reduce dt (time.dt or time.courant_number).";
  throw Error(message.str());
}

std::size_t SemModel::memory_bytes() const {
  std::size_t bytes = mesh_->memory_bytes() + operator_->memory_bytes();
  bytes += block_energy_.capacity() * sizeof(double) + deferred_points_.capacity() * sizeof(int);
  if (integrator_) bytes += 3 * integrator_->n_dofs() * sizeof(double);
  if (local_) bytes += local_->memory_bytes() + (slow_acceleration_.capacity() + whole_stiffness_.capacity()) * sizeof(double);
  bytes += point_increment_.capacity() * sizeof(double);  // coupled runs only: u⁺ − u at the touched points
  bytes += interface_rows_.memory_bytes() +
           (interface_point_force_.capacity() + point_force_previous_.capacity()) * sizeof(double);
  return bytes;
}

void SemModel::save_state(StateArchive& archive, const std::string& prefix) const {
  require(integrator_ != nullptr, "SemModel::save_state: call set_time_step() first");
  archive.put(prefix + ".displacement", integrator_->displacement());
  archive.put(prefix + ".velocity", integrator_->velocity());
  archive.put(prefix + ".acceleration", integrator_->acceleration());
  archive.put(prefix + ".absorbing_force_previous", absorbing_force_previous_);
  archive.put(prefix + ".absorbing_increment", absorbing_increment_);
  archive.put(prefix + ".source_increment", std::vector<double>(source_increment_.begin(), source_increment_.end()));
  archive.put(prefix + ".source_moment_increment", moment_increment_);
  archive.put(prefix + ".source_force_previous", source_force_previous_);
  archive.put(prefix + ".absorbed_work", absorbed_work_);
  archive.put(prefix + ".source_work", source_work_);
  archive.put(prefix + ".interface_increment", interface_increment_);
  archive.put(prefix + ".interface_force_previous", interface_force_previous_);
  archive.put(prefix + ".multiplier_work", multiplier_work_);
  archive.put(prefix + ".time", time_);
  archive.put_integer(prefix + ".step_index", step_index_);
  if (local_) {
    require(sub_level_ == 0, "SemModel::save_state: a checkpoint of the SEM with local time stepping is taken at a "
                             "coarse level (every " + std::to_string(local_->ratio()) + " levels), not at level " +
                             std::to_string(step_index_));
    archive.put_integer(prefix + ".local_time_step_ratio", local_->ratio());
    archive.put(prefix + ".slow_acceleration", slow_acceleration_);
  }
}

void SemModel::load_state(const StateArchive& archive, const std::string& prefix) {
  require(integrator_ != nullptr, "SemModel::load_state: call set_time_step() first");
  const std::size_t n_dofs = integrator_->n_dofs();
  integrator_->displacement() = archive.doubles(prefix + ".displacement", n_dofs);
  integrator_->velocity() = archive.doubles(prefix + ".velocity", n_dofs);
  integrator_->acceleration() = archive.doubles(prefix + ".acceleration", n_dofs);
  absorbing_force_previous_ = archive.doubles(prefix + ".absorbing_force_previous", absorbing_force_previous_.size());
  absorbing_increment_ = archive.doubles(prefix + ".absorbing_increment", absorbing_increment_.size());
  const auto& source_increment = archive.doubles(prefix + ".source_increment", 2);
  source_increment_ = {source_increment[0], source_increment[1]};
  // Checkpoints written before moment sources existed have no moment increment (their sources are forces).
  const std::string moment_increment = prefix + ".source_moment_increment";
  require(archive.contains(moment_increment) || moment_forces_.empty(),
          archive.source() + ": no '" + moment_increment + "' in the checkpoint, but the model has a moment source");
  moment_increment_ = archive.contains(moment_increment) ? archive.number(moment_increment) : 0.0;
  source_force_previous_ = archive.number(prefix + ".source_force_previous");
  absorbed_work_ = archive.number(prefix + ".absorbed_work");
  source_work_ = archive.number(prefix + ".source_work");
  interface_increment_ = archive.doubles(prefix + ".interface_increment", interface_increment_.size());
  interface_force_previous_ = archive.doubles(prefix + ".interface_force_previous", interface_force_previous_.size());
  // C1ᵀ of the previous Λ, as the uninterrupted run computed it (the same function of the same numbers).
  if (point_space_work()) interface_rows_.transpose(interface_force_previous_.data(), point_force_previous_.data());
  multiplier_work_ = archive.number(prefix + ".multiplier_work");
  time_ = archive.number(prefix + ".time");
  step_index_ = static_cast<long>(archive.integer(prefix + ".step_index"));
  prediction_pending_ = false;
  const std::string ratio_key = prefix + ".local_time_step_ratio";
  const std::int64_t saved_ratio = archive.contains(ratio_key) ? archive.integer(ratio_key) : 1;
  require(saved_ratio == time_step_ratio(),
          archive.source() + ": the checkpoint was written with " + std::to_string(saved_ratio) +
              " levels per SEM step, this run takes " + std::to_string(time_step_ratio()) +
              "; restart with the same time steps");
  sub_level_ = 0;
  if (local_) slow_acceleration_ = archive.doubles(prefix + ".slow_acceleration", n_dofs);
  // The elements' energies at the restored u (K u is not stored): the same sweep gives the same values.
  std::vector<double> internal_force(n_dofs);
  operator_->apply_stiffness(integrator_->displacement().data(), internal_force.data(), block_energy_.data());
}

}  // namespace cosim::sem
