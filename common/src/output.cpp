#include "cosim/common/output.hpp"

#include <H5Cpp.h>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>

#include "cosim/common/error.hpp"

namespace cosim {

namespace {

void write_string_attribute(H5::H5Object& object, const std::string& name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute attribute = object.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  attribute.write(type, value);
}

void write_double_attribute(H5::H5Object& object, const std::string& name, double value) {
  H5::Attribute attribute = object.createAttribute(name, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(H5S_SCALAR));
  attribute.write(H5::PredType::NATIVE_DOUBLE, &value);
}

void write_vector(H5::Group& group, const std::string& name, const std::vector<double>& data) {
  const hsize_t size = data.size();
  const H5::DataSpace space(1, &size);
  H5::DataSet dataset = group.createDataSet(name, H5::PredType::NATIVE_DOUBLE, space);
  if (size > 0) dataset.write(data.data(), H5::PredType::NATIVE_DOUBLE);
}

std::vector<double> read_vector(const H5::Group& group, const std::string& name) {
  H5::DataSet dataset = group.openDataSet(name);
  const H5::DataSpace space = dataset.getSpace();
  hsize_t size = 0;
  space.getSimpleExtentDims(&size);
  std::vector<double> data(size);
  if (size > 0) dataset.read(data.data(), H5::PredType::NATIVE_DOUBLE);
  return data;
}

double read_double_attribute(const H5::Group& group, const std::string& name) {
  double value = 0.0;
  group.openAttribute(name).read(H5::PredType::NATIVE_DOUBLE, &value);
  return value;
}

std::ofstream open_csv(const std::string& path) {
  std::ofstream out(path);
  require(static_cast<bool>(out), "cannot write '" + path + "'");
  out << std::setprecision(std::numeric_limits<double>::max_digits10);
  return out;
}

}  // namespace

TimeSeriesTable::TimeSeriesTable(std::vector<std::string> column_names)
    : columns(std::move(column_names)), values(columns.size()) {}

void TimeSeriesTable::append(const std::vector<double>& row) {
  COSIM_ASSERT(row.size() == columns.size());
  for (std::size_t i = 0; i < row.size(); ++i) values[i].push_back(row[i]);
}

const std::vector<double>& TimeSeriesTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return values[i];
  }
  throw Error("time series has no column '" + name + "'");
}

void make_directory(const std::string& directory) {
  std::error_code code;
  std::filesystem::create_directories(directory, code);
  require(!code, "cannot create the output directory '" + directory + "': " + code.message());
}

void write_seismograms(const std::string& directory, const std::vector<Seismogram>& seismograms,
                       const Attributes& attributes) {
  make_directory(directory);
  make_directory(directory + "/receivers");
  const std::string h5_path = directory + "/seismograms.h5";
  try {
    H5::Exception::dontPrint();
    H5::H5File file(h5_path, H5F_ACC_TRUNC);
    H5::Group root = file.openGroup("/");
    for (const auto& [name, value] : attributes) write_string_attribute(root, name, value);
    write_string_attribute(root, "units", "t in s; ux, uz in m (z up); x, z in m");
    for (const Seismogram& seismogram : seismograms) {
      H5::Group group = file.createGroup("/" + seismogram.name);
      write_double_attribute(group, "x", seismogram.x);
      write_double_attribute(group, "z", seismogram.z);
      write_vector(group, "t", seismogram.time);
      write_vector(group, "ux", seismogram.ux);
      write_vector(group, "uz", seismogram.uz);
    }
  } catch (const H5::Exception& error) {
    throw Error("cannot write '" + h5_path + "': " + error.getDetailMsg());
  }
  for (const Seismogram& seismogram : seismograms) {
    std::ofstream csv = open_csv(directory + "/receivers/" + seismogram.name + ".csv");
    csv << "t,ux,uz\n";
    for (std::size_t i = 0; i < seismogram.time.size(); ++i) {
      csv << seismogram.time[i] << ',' << seismogram.ux[i] << ',' << seismogram.uz[i] << '\n';
    }
  }
}

void write_time_series(const std::string& directory, const std::string& stem, const TimeSeriesTable& table,
                       const Attributes& attributes) {
  make_directory(directory);
  const std::string h5_path = directory + "/" + stem + ".h5";
  try {
    H5::Exception::dontPrint();
    H5::H5File file(h5_path, H5F_ACC_TRUNC);
    H5::Group root = file.openGroup("/");
    for (const auto& [name, value] : attributes) write_string_attribute(root, name, value);
    for (std::size_t i = 0; i < table.columns.size(); ++i) write_vector(root, table.columns[i], table.values[i]);
  } catch (const H5::Exception& error) {
    throw Error("cannot write '" + h5_path + "': " + error.getDetailMsg());
  }
  std::ofstream csv = open_csv(directory + "/" + stem + ".csv");
  for (std::size_t i = 0; i < table.columns.size(); ++i) csv << (i > 0 ? "," : "") << table.columns[i];
  csv << '\n';
  for (std::size_t row = 0; row < table.n_rows(); ++row) {
    for (std::size_t i = 0; i < table.columns.size(); ++i) csv << (i > 0 ? "," : "") << table.values[i][row];
    csv << '\n';
  }
}

Seismogram read_seismogram(const std::string& h5_file, const std::string& name) {
  try {
    H5::Exception::dontPrint();
    const H5::H5File file(h5_file, H5F_ACC_RDONLY);
    const H5::Group group = file.openGroup("/" + name);
    Seismogram seismogram;
    seismogram.name = name;
    seismogram.x = read_double_attribute(group, "x");
    seismogram.z = read_double_attribute(group, "z");
    seismogram.time = read_vector(group, "t");
    seismogram.ux = read_vector(group, "ux");
    seismogram.uz = read_vector(group, "uz");
    return seismogram;
  } catch (const H5::Exception& error) {
    throw Error("cannot read receiver '" + name + "' from '" + h5_file + "': " + error.getDetailMsg());
  }
}

std::vector<std::string> list_seismograms(const std::string& h5_file) {
  try {
    H5::Exception::dontPrint();
    const H5::H5File file(h5_file, H5F_ACC_RDONLY);
    const H5::Group root = file.openGroup("/");
    std::vector<std::string> names;
    for (hsize_t i = 0; i < root.getNumObjs(); ++i) names.push_back(root.getObjnameByIdx(i));
    return names;
  } catch (const H5::Exception& error) {
    throw Error("cannot read '" + h5_file + "': " + error.getDetailMsg());
  }
}

}  // namespace cosim
