#include "cosim/common/checkpoint.hpp"

#include <H5Cpp.h>

#include <cstdio>
#include <filesystem>

#include "cosim/common/error.hpp"

namespace cosim {

void StateArchive::put(const std::string& name, std::vector<double> values) { doubles_[name] = std::move(values); }
void StateArchive::put_integers(const std::string& name, std::vector<std::int64_t> values) {
  integers_[name] = std::move(values);
}
void StateArchive::put_text(const std::string& name, std::string text) { texts_[name] = std::move(text); }

void StateArchive::put_seismograms(const std::string& prefix, const std::vector<Seismogram>& seismograms) {
  put_integer(prefix + ".count", static_cast<std::int64_t>(seismograms.size()));
  for (std::size_t i = 0; i < seismograms.size(); ++i) {
    const Seismogram& s = seismograms[i];
    const std::string key = prefix + "." + std::to_string(i);
    put_text(key + ".name", s.name);
    put(key + ".position", std::vector<double>{s.x, s.z});
    put(key + ".t", s.time);
    put(key + ".ux", s.ux);
    put(key + ".uz", s.uz);
  }
}

void StateArchive::get_seismograms(const std::string& prefix, std::vector<Seismogram>& seismograms) const {
  const std::int64_t count = integer(prefix + ".count");
  if (count != static_cast<std::int64_t>(seismograms.size())) {
    throw Error(source_ + ": checkpoint holds " + std::to_string(count) + " receivers under '" + prefix +
                "', the model has " + std::to_string(seismograms.size()));
  }
  for (std::size_t i = 0; i < seismograms.size(); ++i) {
    Seismogram& s = seismograms[i];
    const std::string key = prefix + "." + std::to_string(i);
    if (text(key + ".name") != s.name) {
      throw Error(source_ + ": checkpoint receiver " + std::to_string(i) + " is '" + text(key + ".name") +
                  "', the model's is '" + s.name + "'");
    }
    s.time = doubles(key + ".t");
    s.ux = doubles(key + ".ux", s.time.size());
    s.uz = doubles(key + ".uz", s.time.size());
  }
}

void StateArchive::put_table(const std::string& prefix, const TimeSeriesTable& table) {
  std::string names;
  for (const auto& column : table.columns) names += (names.empty() ? "" : "\n") + column;
  put_text(prefix + ".columns", names);
  for (std::size_t c = 0; c < table.columns.size(); ++c) put(prefix + ".column." + std::to_string(c), table.values[c]);
}

TimeSeriesTable StateArchive::get_table(const std::string& prefix) const {
  std::vector<std::string> columns;
  const std::string& names = text(prefix + ".columns");
  for (std::size_t begin = 0; begin <= names.size();) {
    const std::size_t end = std::min(names.find('\n', begin), names.size());
    columns.push_back(names.substr(begin, end - begin));
    begin = end + 1;
  }
  TimeSeriesTable table(columns);
  for (std::size_t c = 0; c < columns.size(); ++c) {
    table.values[c] = doubles(prefix + ".column." + std::to_string(c));
    if (table.values[c].size() != table.values[0].size()) {
      throw Error(source_ + ": checkpoint table '" + prefix + "' has columns of different lengths");
    }
  }
  return table;
}

void StateArchive::missing(const std::string& name, const std::string& kind) const {
  throw Error((source_.empty() ? std::string("checkpoint") : source_) + ": no " + kind + " '" + name +
              "' (a checkpoint of another model or version?)");
}

const std::vector<double>& StateArchive::doubles(const std::string& name) const {
  const auto it = doubles_.find(name);
  if (it == doubles_.end()) missing(name, "real array");
  return it->second;
}

const std::vector<double>& StateArchive::doubles(const std::string& name, std::size_t size) const {
  const auto& values = doubles(name);
  if (values.size() != size) {
    throw Error(source_ + ": '" + name + "' holds " + std::to_string(values.size()) + " values, the model needs " +
                std::to_string(size) + " (a checkpoint of another mesh or packing?)");
  }
  return values;
}

const std::vector<std::int64_t>& StateArchive::integers(const std::string& name) const {
  const auto it = integers_.find(name);
  if (it == integers_.end()) missing(name, "integer array");
  return it->second;
}

std::int64_t StateArchive::integer(const std::string& name) const {
  const auto& values = integers(name);
  if (values.size() != 1) throw Error(source_ + ": '" + name + "' is not a single integer");
  return values.front();
}

const std::string& StateArchive::text(const std::string& name) const {
  const auto it = texts_.find(name);
  if (it == texts_.end()) missing(name, "text");
  return it->second;
}

bool StateArchive::contains(const std::string& name) const {
  return doubles_.count(name) != 0 || integers_.count(name) != 0 || texts_.count(name) != 0;
}

namespace {

template <class T>
void write_dataset(H5::H5File& file, const std::string& name, const std::vector<T>& values,
                   const H5::PredType& type) {
  const hsize_t size = values.size();
  const H5::DataSpace space(1, &size);
  H5::DataSet dataset = file.createDataSet(name, type, space);
  if (size > 0) dataset.write(values.data(), type);
}

}  // namespace

void StateArchive::write_atomically(const std::string& path) const {
  const std::string temporary = path + ".tmp";
  try {
    H5::Exception::dontPrint();
    {
      H5::H5File file(temporary, H5F_ACC_TRUNC);
      for (const auto& [name, values] : doubles_) write_dataset(file, name, values, H5::PredType::NATIVE_DOUBLE);
      for (const auto& [name, values] : integers_) write_dataset(file, name, values, H5::PredType::NATIVE_INT64);
      H5::Group root = file.openGroup("/");
      const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
      for (const auto& [name, text] : texts_) {
        H5::Attribute attribute = root.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
        attribute.write(type, text);
      }
      file.flush(H5F_SCOPE_GLOBAL);
    }  // closed here, before the rename
  } catch (const H5::Exception& error) {
    std::remove(temporary.c_str());
    throw Error("cannot write checkpoint " + temporary + ": " + error.getDetailMsg());
  }
  std::error_code code;
  std::filesystem::rename(temporary, path, code);
  if (code) throw Error("cannot rename checkpoint " + temporary + " to " + path + ": " + code.message());
}

StateArchive StateArchive::read(const std::string& path) {
  StateArchive archive;
  archive.source_ = path;
  if (!std::filesystem::exists(path)) throw Error("checkpoint " + path + " does not exist");
  try {
    H5::Exception::dontPrint();
    const H5::H5File file(path, H5F_ACC_RDONLY);
    const H5::Group root = file.openGroup("/");
    for (hsize_t i = 0; i < root.getNumObjs(); ++i) {
      const std::string name = root.getObjnameByIdx(i);
      const H5::DataSet dataset = root.openDataSet(name);
      const H5::DataSpace space = dataset.getSpace();
      if (space.getSimpleExtentNdims() != 1) throw Error("checkpoint " + path + ": '" + name + "' is not 1-D");
      hsize_t size = 0;
      space.getSimpleExtentDims(&size);
      if (dataset.getTypeClass() == H5T_FLOAT) {
        std::vector<double> values(size);
        if (size > 0) dataset.read(values.data(), H5::PredType::NATIVE_DOUBLE);
        archive.doubles_[name] = std::move(values);
      } else if (dataset.getTypeClass() == H5T_INTEGER) {
        std::vector<std::int64_t> values(size);
        if (size > 0) dataset.read(values.data(), H5::PredType::NATIVE_INT64);
        archive.integers_[name] = std::move(values);
      } else {
        throw Error("checkpoint " + path + ": '" + name + "' is neither real nor integer");
      }
    }
    for (int i = 0; i < root.getNumAttrs(); ++i) {
      const H5::Attribute attribute = root.openAttribute(static_cast<unsigned>(i));
      std::string text;
      attribute.read(attribute.getStrType(), text);
      archive.texts_[attribute.getName()] = text;
    }
  } catch (const H5::Exception& error) {
    throw Error("cannot read checkpoint " + path + ": " + error.getDetailMsg());
  }
  return archive;
}

}  // namespace cosim
