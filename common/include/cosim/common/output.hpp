#pragma once
// Result files (DESIGN §7). HDF5 is the primary format; a CSV copy is written for quick looks.
//
//   DIR/seismograms.h5    one group per receiver: datasets t (s), ux, uz (m, z up), float64;
//                         attributes x, z (m); root attributes: program, configuration (the TOML text),
//                         and any extra attributes the caller gives (e.g. the time step).
//   DIR/receivers/NAME.csv   header "t,ux,uz"
//   DIR/energy.h5 / energy.csv   one float64 dataset / column per series (J/m), first column t (s).

#include <map>
#include <string>
#include <vector>

namespace cosim {

struct Seismogram {
  std::string name;
  double x = 0.0;  ///< m
  double z = 0.0;  ///< m
  std::vector<double> time;  ///< s
  std::vector<double> ux;    ///< m
  std::vector<double> uz;    ///< m
};

/// Named columns of equal length, the first one being time; written to HDF5 and CSV.
struct TimeSeriesTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> values;  ///< values[column][row]

  explicit TimeSeriesTable(std::vector<std::string> column_names);
  void append(const std::vector<double>& row);
  /// Removes every row (the columns stay).
  void clear() {
    for (auto& series : values) series.clear();
  }
  [[nodiscard]] std::size_t n_rows() const { return values.empty() ? 0 : values.front().size(); }
  [[nodiscard]] const std::vector<double>& column(const std::string& name) const;
};

/// Text attributes stored at the root of each HDF5 file (program name, configuration text, ...).
using Attributes = std::map<std::string, std::string>;

/// Creates `directory` (and parents) if needed; throws cosim::Error naming it on failure.
void make_directory(const std::string& directory);

void write_seismograms(const std::string& directory, const std::vector<Seismogram>& seismograms,
                       const Attributes& attributes);
/// Writes DIR/<stem>.h5 and DIR/<stem>.csv.
void write_time_series(const std::string& directory, const std::string& stem, const TimeSeriesTable& table,
                       const Attributes& attributes);

/// Reads back a seismogram written by write_seismograms (for tests and comparison tools).
Seismogram read_seismogram(const std::string& h5_file, const std::string& name);
/// Names of the receiver groups in a seismograms.h5 file.
std::vector<std::string> list_seismograms(const std::string& h5_file);

}  // namespace cosim
