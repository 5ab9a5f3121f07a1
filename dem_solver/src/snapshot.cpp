#include "cosim/dem/snapshot.hpp"

#include <H5Cpp.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>

#include "cosim/common/error.hpp"
#include "cosim/common/snapshot_series.hpp"
#include "cosim/common/xdmf.hpp"
#include "cosim/dem/link_kernels.hpp"
#include "cosim/dem/dem_model.hpp"

namespace cosim::dem {

namespace {

template <class T>
void write_dataset(H5::Group& group, const std::string& name, const std::vector<T>& data,
                   const std::vector<hsize_t>& dims, const H5::PredType& type) {
  const H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DataSet dataset = group.createDataSet(name, type, space);
  if (!data.empty()) dataset.write(data.data(), type);
}

void write_string_attribute(H5::H5Object& object, const std::string& name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute attribute = object.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  attribute.write(type, value);
}

}  // namespace

struct SnapshotWriter::Impl {
  Impl(const std::string& directory, const Packing& packing_, Attributes attributes_)
      : packing(packing_),
        attributes(std::move(attributes_)),
        n_particles(packing_.n_particles()),
        n_links(packing_.n_links()),
        series(directory, "snapshots", {"particles", "links"},
               [n = n_particles, nl = n_links](const std::string& h5, const std::string& group, double time) {
                 xdmf::Grid particles;
                 particles.name = "particles_" + group;
                 particles.time = time;
                 particles.topology = xdmf::Topology::polyvertex;
                 particles.n_elements = n;
                 particles.nodes_per_element = 1;
                 particles.connectivity = {h5 + ":/mesh/vertices", {n}, xdmf::NumberType::int32};
                 particles.geometry = {h5 + ":/" + group + "/position", {n, 2}, xdmf::NumberType::float64};
                 particles.attributes.push_back(
                     {"displacement", xdmf::Center::node, {h5 + ":/" + group + "/displacement", {n, 3}}});
                 particles.attributes.push_back(
                     {"velocity", xdmf::Center::node, {h5 + ":/" + group + "/velocity", {n, 3}}});
                 particles.attributes.push_back({"mass", xdmf::Center::node, {h5 + ":/mesh/mass", {n}}});
                 xdmf::Grid links;
                 links.name = "links_" + group;
                 links.time = time;
                 links.topology = xdmf::Topology::polyline;
                 links.n_elements = nl;
                 links.nodes_per_element = 2;
                 links.connectivity = {h5 + ":/mesh/links", {nl, 2}, xdmf::NumberType::int32};
                 links.geometry = particles.geometry;
                 links.attributes.push_back({"broken", xdmf::Center::cell,
                                             {h5 + ":/" + group + "/broken", {nl}, xdmf::NumberType::uint8}});
                 links.attributes.push_back({"damage", xdmf::Center::cell, {h5 + ":/" + group + "/damage", {nl}}});
                 return std::vector<xdmf::Grid>{particles, links};
               }) {}

  void create_file() {
    Attributes all = attributes;
    all["units"] = "positions and displacements in m (x, z; z up), velocities in m/s, time in s";
    series.create(all);
    const std::size_t n = n_particles;
    std::vector<std::int32_t> vertices(n);
    for (std::size_t i = 0; i < n; ++i) vertices[i] = static_cast<std::int32_t>(i);
    series.put_mesh("vertices", vertices, {n});
    std::vector<std::int32_t> links(2 * n_links);
    for (std::size_t l = 0; l < n_links; ++l) {
      links[2 * l] = packing.first[l];
      links[2 * l + 1] = packing.second[l];
    }
    series.put_mesh("links", links, {n_links, 2});
    std::vector<double> reference(2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      reference[2 * i] = packing.x[i];
      reference[2 * i + 1] = packing.z[i];
    }
    series.put_mesh("reference", reference, {n, 2});
    series.put_mesh("mass", packing.mass, {n});
  }

  const Packing& packing;
  Attributes attributes;
  std::size_t n_particles = 0;
  std::size_t n_links = 0;
  SnapshotSeries series;
};

SnapshotWriter::SnapshotWriter(const std::string& directory, const Packing& packing, const Attributes& attributes)
    : impl_(std::make_unique<Impl>(directory, packing, attributes)) {}

SnapshotWriter::~SnapshotWriter() = default;

std::size_t SnapshotWriter::n_snapshots() const { return impl_->series.n_snapshots(); }

void SnapshotWriter::resume_after(long step) {
  if (std::filesystem::exists(impl_->series.h5_path())) impl_->series.open_for_restart(step);
}

void SnapshotWriter::write(long step, double time, const std::vector<double>& displacement,
                           const std::vector<double>& velocity, const std::vector<std::uint8_t>& link_state,
                           const std::vector<double>& link_stiffness) {
  if (!impl_->series.is_open()) impl_->create_file();
  const std::size_t n = impl_->n_particles;
  const std::size_t nl = impl_->n_links;
  std::vector<double> position(2 * n), u3(3 * n), v3(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    position[2 * i] = impl_->packing.x[i] + displacement[2 * i];
    position[2 * i + 1] = impl_->packing.z[i] + displacement[2 * i + 1];
    u3[3 * i] = displacement[2 * i];
    u3[3 * i + 1] = displacement[2 * i + 1];
    u3[3 * i + 2] = 0.0;
    v3[3 * i] = velocity[2 * i];
    v3[3 * i + 1] = velocity[2 * i + 1];
    v3[3 * i + 2] = 0.0;
  }
  std::vector<std::uint8_t> broken(nl);
  std::vector<double> damage(nl);
  for (std::size_t l = 0; l < nl; ++l) {
    broken[l] = link_state[l] == kNewlyBroken || link_state[l] == kBroken ? 1 : 0;
    damage[l] = broken[l] != 0 ? 1.0 : 1.0 - link_stiffness[l] / impl_->packing.normal_stiffness[l];
  }
  impl_->series.begin(step, time);
  impl_->series.put("position", position, {n, 2});
  impl_->series.put("displacement", u3, {n, 3});
  impl_->series.put("velocity", v3, {n, 3});
  impl_->series.put("broken", broken, {nl});
  impl_->series.put("damage", damage, {nl});
  impl_->series.end();
}

void write_broken_links(const std::string& directory, const std::vector<BreakEvent>& events,
                        const Attributes& attributes) {
  make_directory(directory);
  const std::string h5_path = directory + "/broken_links.h5";
  const std::size_t n = events.size();
  std::vector<std::int64_t> link(n), first(n), second(n), step(n), mode(n);
  std::vector<double> x(n), z(n), time(n);
  for (std::size_t k = 0; k < n; ++k) {
    link[k] = static_cast<std::int64_t>(events[k].link);
    first[k] = events[k].first;
    second[k] = events[k].second;
    step[k] = events[k].step;
    mode[k] = static_cast<std::int64_t>(events[k].mode);
    x[k] = events[k].x;
    z[k] = events[k].z;
    time[k] = events[k].time;
  }
  try {
    H5::Exception::dontPrint();
    H5::H5File file(h5_path, H5F_ACC_TRUNC);
    H5::Group root = file.openGroup("/");
    for (const auto& [name, value] : attributes) write_string_attribute(root, name, value);
    write_string_attribute(root, "units", "x, z: link midpoint in m; time in s; mode: 1 tension (mode I), 2 shear (mode II)");
    write_dataset(root, "link", link, {n}, H5::PredType::NATIVE_INT64);
    write_dataset(root, "first", first, {n}, H5::PredType::NATIVE_INT64);
    write_dataset(root, "second", second, {n}, H5::PredType::NATIVE_INT64);
    write_dataset(root, "x", x, {n}, H5::PredType::NATIVE_DOUBLE);
    write_dataset(root, "z", z, {n}, H5::PredType::NATIVE_DOUBLE);
    write_dataset(root, "time", time, {n}, H5::PredType::NATIVE_DOUBLE);
    write_dataset(root, "step", step, {n}, H5::PredType::NATIVE_INT64);
    write_dataset(root, "mode", mode, {n}, H5::PredType::NATIVE_INT64);
  } catch (const H5::Exception& error) {
    throw Error("cannot write '" + h5_path + "': " + error.getDetailMsg());
  }
  std::ofstream csv(directory + "/broken_links.csv");
  require(static_cast<bool>(csv), "cannot write '" + directory + "/broken_links.csv'");
  csv << std::setprecision(std::numeric_limits<double>::max_digits10);
  csv << "link,first,second,x,z,time,step,mode\n";
  for (std::size_t k = 0; k < n; ++k) {
    csv << link[k] << ',' << first[k] << ',' << second[k] << ',' << x[k] << ',' << z[k] << ',' << time[k] << ','
        << step[k] << ',' << mode[k] << '\n';
  }
}

}  // namespace cosim::dem
