#include "cosim/sem/snapshot.hpp"

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "cosim/common/communicator.hpp"

namespace cosim::sem {

namespace {

/// (ux, uz, 0) at `points` of an interleaved field.
std::vector<double> as_vector3(const std::vector<double>& field, const std::vector<int>& points) {
  std::vector<double> out(3 * points.size(), 0.0);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto g = static_cast<std::size_t>(points[i]);
    out[3 * i] = field[2 * g];
    out[3 * i + 1] = field[2 * g + 1];
  }
  return out;
}

}  // namespace

namespace {

/// The XDMF grid of one snapshot of a file with n_points points and n_cells cells.
xdmf::Grid snapshot_grid(const std::string& name, const std::string& h5, const std::string& group, double time,
                         std::size_t n_points, std::size_t n_cells) {
  xdmf::Grid grid;
  grid.name = name;
  grid.time = time;
  grid.topology = xdmf::Topology::quadrilateral;
  grid.n_elements = n_cells;
  grid.nodes_per_element = 4;
  grid.connectivity = {h5 + ":/mesh/cells", {n_cells, 4}, xdmf::NumberType::int32};
  grid.geometry = {h5 + ":/mesh/points", {n_points, 2}, xdmf::NumberType::float64};
  grid.attributes.push_back({"displacement", xdmf::Center::node, {h5 + ":/" + group + "/displacement", {n_points, 3}}});
  grid.attributes.push_back({"velocity", xdmf::Center::node, {h5 + ":/" + group + "/velocity", {n_points, 3}}});
  grid.attributes.push_back({"element", xdmf::Center::cell, {h5 + ":/mesh/element", {n_cells}, xdmf::NumberType::int32}});
  for (const char* field : {"density", "p_wave_speed", "s_wave_speed"}) {
    grid.attributes.push_back({field, xdmf::Center::cell, {h5 + ":/mesh/" + field, {n_cells}}});
  }
  return grid;
}

std::string rank_stem(const SnapshotWriter::Part* part) {
  return part == nullptr || part->ranks == nullptr ? std::string("snapshots")
                                                   : "snapshots_rank" + std::to_string(part->ranks->rank());
}

}  // namespace

SnapshotWriter::SnapshotWriter(const std::string& directory, const SpectralMesh& mesh,
                               ElementMaterial element_material, Attributes attributes, const Part* part)
    : mesh_(mesh),
      element_material_(std::move(element_material)),
      attributes_(std::move(attributes)),
      directory_(directory),
      ranks_(part != nullptr ? part->ranks : nullptr),
      series_(directory, rank_stem(part), {"sem"},
              [this](const std::string& h5, const std::string& group, double time) {
                return std::vector<xdmf::Grid>{
                    snapshot_grid("sem_" + group, h5, group, time, points_.size(), n_cells_)};
              }) {
  // The elements written, and the points they use in first-use order (all of them in a serial run, in the
  // mesh's own order).
  for (int e = 0; e < mesh.n_elements(); ++e) {
    if (part != nullptr && part->ranks != nullptr && part->own_elements[static_cast<std::size_t>(e)] == 0) continue;
    elements_.push_back(e);
    element_number_.push_back(part != nullptr && part->ranks != nullptr ? part->global_element[static_cast<std::size_t>(e)]
                                                                        : e);
  }
  if (ranks_ == nullptr) {
    points_.resize(static_cast<std::size_t>(mesh.n_points()));
    for (std::size_t g = 0; g < points_.size(); ++g) points_[g] = static_cast<int>(g);
  } else {
    std::vector<int> index(static_cast<std::size_t>(mesh.n_points()), -1);
    for (const int e : elements_) {
      for (int q = 0; q < mesh.points_per_element(); ++q) {
        const auto g = static_cast<std::size_t>(mesh.ibool()[static_cast<std::size_t>(e) * mesh.points_per_element() + q]);
        if (index[g] < 0) {
          index[g] = static_cast<int>(points_.size());
          points_.push_back(static_cast<int>(g));
        }
      }
    }
    rank_sizes_ = ranks_->all_gather(std::vector<std::int64_t>{
        static_cast<std::int64_t>(points_.size()),
        static_cast<std::int64_t>(elements_.size()) * mesh.degree() * mesh.degree()});
  }
  n_cells_ = elements_.size() * static_cast<std::size_t>(mesh.degree() * mesh.degree());
}

void SnapshotWriter::create_file() {
  Attributes attributes = attributes_;
  attributes["units"] = "coordinates and displacements in m (x, z; z up), velocities in m/s, time in s";
  if (ranks_ != nullptr) {
    attributes["mpi_rank"] = std::to_string(ranks_->rank()) + " of " + std::to_string(ranks_->size()) +
                             " (this rank's own elements; snapshots.xdmf gathers every rank's file)";
  }
  series_.create(attributes);
  const std::size_t n = points_.size();
  std::vector<int> file_index(static_cast<std::size_t>(mesh_.n_points()), -1);
  std::vector<double> points(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto g = static_cast<std::size_t>(points_[i]);
    file_index[g] = static_cast<int>(i);
    points[2 * i] = mesh_.x()[g];
    points[2 * i + 1] = mesh_.z()[g];
  }
  series_.put_mesh("points", points, {n, 2});
  const int degree = mesh_.degree();
  std::vector<std::int32_t> cells;
  std::vector<std::int32_t> element;
  cells.reserve(4 * n_cells_);
  element.reserve(n_cells_);
  std::vector<double> density, vp, vs;
  density.reserve(n_cells_);
  vp.reserve(n_cells_);
  vs.reserve(n_cells_);
  auto at = [&](int e, int i, int j) { return file_index[static_cast<std::size_t>(mesh_.global_index(e, i, j))]; };
  for (std::size_t k = 0; k < elements_.size(); ++k) {
    const int e = elements_[k];
    const Material& m = element_material_(e);
    for (int j = 0; j < degree; ++j) {
      for (int i = 0; i < degree; ++i) {  // (i, j) → (i+1, j) → (i+1, j+1) → (i, j+1): counter-clockwise
        cells.insert(cells.end(), {at(e, i, j), at(e, i + 1, j), at(e, i + 1, j + 1), at(e, i, j + 1)});
        element.push_back(element_number_[k]);
        density.push_back(m.density);
        vp.push_back(m.p_wave_speed);
        vs.push_back(m.s_wave_speed);
      }
    }
  }
  series_.put_mesh("cells", cells, {n_cells_, 4});
  series_.put_mesh("element", element, {n_cells_});
  series_.put_mesh("density", density, {n_cells_});
  series_.put_mesh("p_wave_speed", vp, {n_cells_});
  series_.put_mesh("s_wave_speed", vs, {n_cells_});
}

void SnapshotWriter::resume_after(long step) {
  if (std::filesystem::exists(series_.h5_path())) series_.open_for_restart(step);
}

void SnapshotWriter::write(long step, double time, const std::vector<double>& displacement,
                           const std::vector<double>& velocity) {
  if (!series_.is_open()) create_file();
  const std::size_t n = points_.size();
  series_.begin(step, time);
  series_.put("displacement", as_vector3(displacement, points_), {n, 3});
  series_.put("velocity", as_vector3(velocity, points_), {n, 3});
  series_.end();
  if (ranks_ == nullptr) return;
  char group[32];
  std::snprintf(group, sizeof group, "step_%08ld", step);
  written_.emplace_back(group, time);
  if (ranks_->rank() == 0) write_combined_index();
}

void SnapshotWriter::write_combined_index() {
  std::vector<xdmf::Collection> collections;
  for (int r = 0; r < ranks_->size(); ++r) {
    xdmf::Collection collection{"sem_rank" + std::to_string(r), {}};
    const std::string h5 = "snapshots_rank" + std::to_string(r) + ".h5";
    const auto n_points = static_cast<std::size_t>(rank_sizes_[2 * static_cast<std::size_t>(r)]);
    const auto n_cells = static_cast<std::size_t>(rank_sizes_[2 * static_cast<std::size_t>(r) + 1]);
    for (const auto& [group, time] : written_) {
      collection.grids.push_back(snapshot_grid("sem_rank" + std::to_string(r) + "_" + group, h5, group, time,
                                               n_points, n_cells));
    }
    collections.push_back(std::move(collection));
  }
  xdmf::write(directory_ + "/snapshots.xdmf", collections);
}

}  // namespace cosim::sem
