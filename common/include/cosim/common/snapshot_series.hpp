#pragma once
// A time series of field snapshots in one HDF5 file with its XDMF index, for ParaView (open DIR/<stem>.xdmf with
// the XDMF reader: every snapshot of the run, in time order) and Python (h5py). Shared by the SEM's and the DEM's
// snapshot writers, which decide what the datasets and grids are.
//
//   /mesh/...                    static datasets (connectivity, reference coordinates, masses...)
//   /step_NNNNNNNN/...           one group per snapshot, attributes `time` (s) and `step`
//
// The XDMF file is rewritten after every snapshot, so a run that stops early leaves a readable series. On a
// restart after step k (open_for_restart) the file is reopened, the snapshots after step k — written after the
// checkpoint by the run that died — are removed, and the series goes on: nothing lost, nothing twice.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cosim/common/output.hpp"
#include "cosim/common/xdmf.hpp"

namespace cosim {

class SnapshotSeries {
 public:
  /// The grids (one per collection, in collection order) that index the datasets of snapshot group `group`
  /// (e.g. "step_00000100") at `time`: paths are relative to the XDMF file ("<stem>.h5:/<group>/...").
  using GridMaker = std::function<std::vector<xdmf::Grid>(const std::string& h5_name, const std::string& group,
                                                          double time)>;

  SnapshotSeries(std::string directory, std::string stem, std::vector<std::string> collections, GridMaker grids);
  ~SnapshotSeries();
  SnapshotSeries(const SnapshotSeries&) = delete;
  SnapshotSeries& operator=(const SnapshotSeries&) = delete;

  /// A fresh series: creates (truncates) the file and writes the root attributes; then call put_mesh_*.
  void create(const Attributes& attributes);
  /// A resumed run: reopens the file written before, drops the snapshots after `step`, rebuilds the index.
  /// Throws cosim::Error if the file cannot be read (e.g. the first run wrote none: then call create()).
  void open_for_restart(long step);
  [[nodiscard]] bool is_open() const;

  void put_mesh(const std::string& name, const std::vector<double>& values, const std::vector<std::size_t>& dims);
  void put_mesh(const std::string& name, const std::vector<std::int32_t>& values, const std::vector<std::size_t>& dims);

  /// One snapshot: begin, put its datasets, end (flushes the file and rewrites the XDMF index).
  void begin(long step, double time);
  void put(const std::string& name, const std::vector<double>& values, const std::vector<std::size_t>& dims);
  void put(const std::string& name, const std::vector<std::uint8_t>& values, const std::vector<std::size_t>& dims);
  void end();

  [[nodiscard]] std::size_t n_snapshots() const;
  [[nodiscard]] std::string h5_path() const;
  [[nodiscard]] std::string xdmf_path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// "step_00000100".
std::string snapshot_group_name(long step);

}  // namespace cosim
