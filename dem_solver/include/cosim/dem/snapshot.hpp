#pragma once
// Particle snapshots: DIR/snapshots.h5 and its XDMF companion DIR/snapshots.xdmf (ParaView: open the .xdmf
// with the XDMF reader; two temporal collections, "particles" and "links").
//
//   /mesh/vertices        int32 [n]        0..n−1 (polyvertex connectivity)
//   /mesh/links           int32 [L × 2]    the link ends (polyline connectivity)
//   /mesh/reference       float64 [n × 2]  reference positions (x, z), m
//   /step_NNNNNNNN/       attributes time (s), step
//     position            float64 [n × 2]  current positions x + u (x, z), m (drawn as X, Y)
//     displacement        float64 [n × 3]  (ux, uz, 0), m
//     velocity            float64 [n × 3]  (vx, vz, 0), m/s
//     broken              uint8 [L]        1 for a broken link
//     damage              float64 [L]      1 − kn / kn0: 0 intact, 1 broken, between for a softening link

#include <memory>
#include <string>
#include <vector>

#include "cosim/common/output.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/packing.hpp"

namespace cosim::dem {

class SnapshotWriter {
 public:
  SnapshotWriter(const std::string& directory, const Packing& packing, const Attributes& attributes);
  ~SnapshotWriter();
  SnapshotWriter(const SnapshotWriter&) = delete;
  SnapshotWriter& operator=(const SnapshotWriter&) = delete;

  /// A resumed run: keeps the snapshots up to `step` of the file the interrupted run wrote (if it wrote one).
  void resume_after(long step);
  /// Writes one snapshot (creating the file at the first one) and rewrites the XDMF file (so a run that stops
  /// early stays readable). `link_state` and `link_stiffness` are the links' LinkState and current kn
  /// (LinkOperator::state(), normal_stiffness()).
  void write(long step, double time, const std::vector<double>& displacement, const std::vector<double>& velocity,
             const std::vector<std::uint8_t>& link_state, const std::vector<double>& link_stiffness);
  [[nodiscard]] std::size_t n_snapshots() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Writes DIR/broken_links.h5 (datasets link, first, second (int64), x, z, time (float64), step, mode (int64:
/// 1 tension, 2 shear)) and DIR/broken_links.csv with the same columns.
void write_broken_links(const std::string& directory, const std::vector<BreakEvent>& events, const Attributes& attributes);

}  // namespace cosim::dem
