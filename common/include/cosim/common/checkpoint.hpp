#pragma once
// Checkpoints (issue 5): a model's state at one time level as named arrays, in one HDF5 file.
//
// Each name becomes a 1-D dataset at the file's root: float64 for real arrays (bit-exact: restart must
// reproduce an uninterrupted run bit for bit), int64 for integer arrays, and a string attribute for texts.
// Files are written to "<path>.tmp" and renamed over <path> only once complete and closed, so a crash during
// a checkpoint leaves the previous one intact (rename(2) is atomic within a file system).
//
// What a model stores is its own business (CoupledModel::save_state); the archive only guarantees that what
// was put is what is read, and that a missing name or a length mismatch is a cosim::Error naming the file.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "cosim/common/output.hpp"

namespace cosim {

class StateArchive {
 public:
  void put(const std::string& name, std::vector<double> values);
  void put(const std::string& name, double value) { put(name, std::vector<double>{value}); }
  void put_integers(const std::string& name, std::vector<std::int64_t> values);
  void put_integer(const std::string& name, std::int64_t value) { put_integers(name, {value}); }
  void put_text(const std::string& name, std::string text);
  /// A seismogram so far (its name, position and samples) under "<prefix>.<name>.*".
  void put_seismograms(const std::string& prefix, const std::vector<Seismogram>& seismograms);
  /// A time-series table so far under "<prefix>.*".
  void put_table(const std::string& prefix, const TimeSeriesTable& table);

  /// Throws cosim::Error naming the file and the missing name.
  [[nodiscard]] const std::vector<double>& doubles(const std::string& name) const;
  /// `doubles(name)`, which must hold exactly `size` values.
  [[nodiscard]] const std::vector<double>& doubles(const std::string& name, std::size_t size) const;
  [[nodiscard]] double number(const std::string& name) const { return doubles(name, 1).front(); }
  [[nodiscard]] const std::vector<std::int64_t>& integers(const std::string& name) const;
  [[nodiscard]] std::int64_t integer(const std::string& name) const;
  [[nodiscard]] const std::string& text(const std::string& name) const;
  /// Restores seismograms put by put_seismograms into `seismograms` (same receivers, in the same order).
  void get_seismograms(const std::string& prefix, std::vector<Seismogram>& seismograms) const;
  [[nodiscard]] TimeSeriesTable get_table(const std::string& prefix) const;
  [[nodiscard]] bool contains(const std::string& name) const;

  /// Writes the archive to `path` through "<path>.tmp" and an atomic rename. Throws cosim::Error on failure.
  void write_atomically(const std::string& path) const;
  /// Reads an archive written by write_atomically. Throws cosim::Error naming `path` if it cannot.
  static StateArchive read(const std::string& path);

  /// Where the archive came from (for messages); empty for one being written.
  [[nodiscard]] const std::string& source() const { return source_; }

 private:
  [[noreturn]] void missing(const std::string& name, const std::string& kind) const;

  std::map<std::string, std::vector<double>> doubles_;
  std::map<std::string, std::vector<std::int64_t>> integers_;
  std::map<std::string, std::string> texts_;
  std::string source_;
};

}  // namespace cosim
