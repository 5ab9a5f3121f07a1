#include "cosim/common/snapshot_series.hpp"

#include <H5Cpp.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <utility>

#include "cosim/common/error.hpp"

namespace cosim {

std::string snapshot_group_name(long step) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "step_%08ld", step);
  return buffer;
}

namespace {

template <class T>
void write_dataset(H5::Group& group, const std::string& name, const std::vector<T>& values,
                   const std::vector<std::size_t>& dims, const H5::PredType& type, const std::string& file) {
  std::size_t count = 1;
  for (std::size_t d : dims) count *= d;
  require(count == values.size(), file + ": dataset '" + name + "' has " + std::to_string(values.size()) +
                                      " values for its shape of " + std::to_string(count));
  const std::vector<hsize_t> shape(dims.begin(), dims.end());
  const H5::DataSpace space(static_cast<int>(shape.size()), shape.data());
  H5::DataSet dataset = group.createDataSet(name, type, space);
  if (!values.empty()) dataset.write(values.data(), type);
}

}  // namespace

struct SnapshotSeries::Impl {
  std::string directory;
  std::string stem;
  std::vector<std::string> collections;
  GridMaker grids;
  H5::H5File file;
  bool open = false;
  H5::Group current;        // the snapshot being written
  std::string current_name;
  double current_time = 0.0;
  std::vector<std::vector<xdmf::Grid>> index;  // index[collection][snapshot]

  std::string h5_path() const { return directory + "/" + stem + ".h5"; }
  std::string xdmf_path() const { return directory + "/" + stem + ".xdmf"; }

  void add_to_index(const std::string& group, double time) {
    const std::vector<xdmf::Grid> made = grids(stem + ".h5", group, time);
    require(made.size() == collections.size(), "snapshot grids: one grid per collection expected");
    for (std::size_t c = 0; c < made.size(); ++c) index[c].push_back(made[c]);
  }

  void write_index() const {
    std::vector<xdmf::Collection> out;
    for (std::size_t c = 0; c < collections.size(); ++c) out.push_back({collections[c], index[c]});
    xdmf::write(xdmf_path(), out);
  }

  [[noreturn]] void fail(const H5::Exception& error) const {
    throw Error("cannot write '" + h5_path() + "': " + error.getDetailMsg());
  }
};

SnapshotSeries::SnapshotSeries(std::string directory, std::string stem, std::vector<std::string> collections,
                               GridMaker grids)
    : impl_(std::make_unique<Impl>()) {
  impl_->directory = std::move(directory);
  impl_->stem = std::move(stem);
  impl_->collections = std::move(collections);
  impl_->grids = std::move(grids);
  impl_->index.resize(impl_->collections.size());
}

SnapshotSeries::~SnapshotSeries() = default;

bool SnapshotSeries::is_open() const { return impl_->open; }
std::size_t SnapshotSeries::n_snapshots() const { return impl_->index.empty() ? 0 : impl_->index.front().size(); }
std::string SnapshotSeries::h5_path() const { return impl_->h5_path(); }
std::string SnapshotSeries::xdmf_path() const { return impl_->xdmf_path(); }

void SnapshotSeries::create(const Attributes& attributes) {
  make_directory(impl_->directory);
  try {
    H5::Exception::dontPrint();
    impl_->file = H5::H5File(impl_->h5_path(), H5F_ACC_TRUNC);
    H5::Group root = impl_->file.openGroup("/");
    const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
    for (const auto& [name, value] : attributes) {
      root.createAttribute(name, type, H5::DataSpace(H5S_SCALAR)).write(type, value);
    }
    impl_->file.createGroup("/mesh");
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
  impl_->open = true;
  for (auto& grids : impl_->index) grids.clear();
}

void SnapshotSeries::open_for_restart(long step) {
  const std::string path = impl_->h5_path();
  if (!std::filesystem::exists(path)) throw Error("cannot resume snapshots: '" + path + "' does not exist");
  try {
    H5::Exception::dontPrint();
    impl_->file = H5::H5File(path, H5F_ACC_RDWR);
    H5::Group root = impl_->file.openGroup("/");
    std::vector<std::pair<long, double>> kept;
    std::vector<std::string> dropped;
    for (hsize_t i = 0; i < root.getNumObjs(); ++i) {
      const std::string name = root.getObjnameByIdx(i);
      if (name.rfind("step_", 0) != 0) continue;
      const H5::Group group = root.openGroup(name);
      std::int64_t group_step = 0;
      double time = 0.0;
      group.openAttribute("step").read(H5::PredType::NATIVE_INT64, &group_step);
      group.openAttribute("time").read(H5::PredType::NATIVE_DOUBLE, &time);
      if (group_step > step) {
        dropped.push_back(name);
      } else {
        kept.emplace_back(static_cast<long>(group_step), time);
      }
    }
    for (const std::string& name : dropped) root.unlink(name);
    std::sort(kept.begin(), kept.end());
    for (auto& grids : impl_->index) grids.clear();
    for (const auto& [group_step, time] : kept) impl_->add_to_index(snapshot_group_name(group_step), time);
    impl_->file.flush(H5F_SCOPE_GLOBAL);
  } catch (const H5::Exception& error) {
    throw Error("cannot resume snapshots in '" + path + "': " + error.getDetailMsg());
  }
  impl_->open = true;
  impl_->write_index();
}

void SnapshotSeries::put_mesh(const std::string& name, const std::vector<double>& values,
                              const std::vector<std::size_t>& dims) {
  require(impl_->open, "SnapshotSeries: create() first");
  try {
    H5::Group mesh = impl_->file.openGroup("/mesh");
    write_dataset(mesh, name, values, dims, H5::PredType::NATIVE_DOUBLE, impl_->h5_path());
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
}

void SnapshotSeries::put_mesh(const std::string& name, const std::vector<std::int32_t>& values,
                              const std::vector<std::size_t>& dims) {
  require(impl_->open, "SnapshotSeries: create() first");
  try {
    H5::Group mesh = impl_->file.openGroup("/mesh");
    write_dataset(mesh, name, values, dims, H5::PredType::NATIVE_INT32, impl_->h5_path());
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
}

void SnapshotSeries::begin(long step, double time) {
  require(impl_->open, "SnapshotSeries: create() or open_for_restart() first");
  impl_->current_name = snapshot_group_name(step);
  impl_->current_time = time;
  try {
    impl_->current = impl_->file.createGroup("/" + impl_->current_name);
    const H5::DataSpace scalar(H5S_SCALAR);
    impl_->current.createAttribute("time", H5::PredType::NATIVE_DOUBLE, scalar).write(H5::PredType::NATIVE_DOUBLE, &time);
    const std::int64_t step64 = step;
    impl_->current.createAttribute("step", H5::PredType::NATIVE_INT64, scalar).write(H5::PredType::NATIVE_INT64, &step64);
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
}

void SnapshotSeries::put(const std::string& name, const std::vector<double>& values,
                         const std::vector<std::size_t>& dims) {
  try {
    write_dataset(impl_->current, name, values, dims, H5::PredType::NATIVE_DOUBLE, impl_->h5_path());
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
}

void SnapshotSeries::put(const std::string& name, const std::vector<std::uint8_t>& values,
                         const std::vector<std::size_t>& dims) {
  try {
    write_dataset(impl_->current, name, values, dims, H5::PredType::NATIVE_UINT8, impl_->h5_path());
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
}

void SnapshotSeries::end() {
  try {
    impl_->current.close();
    impl_->file.flush(H5F_SCOPE_GLOBAL);
  } catch (const H5::Exception& error) {
    impl_->fail(error);
  }
  impl_->add_to_index(impl_->current_name, impl_->current_time);
  impl_->write_index();
}

}  // namespace cosim
