#pragma once
// SEM field snapshots: DIR/snapshots.h5 and its XDMF index DIR/snapshots.xdmf (ParaView: open the .xdmf with
// the XDMF reader; one temporal collection "sem"; common/snapshot_series.hpp).
//
//   /mesh/points         float64 [n × 2]        the global GLL points (x, z), m (drawn as X, Y)
//   /mesh/cells          int32 [E·N² × 4]       every element sub-divided into its N × N GLL cells (quads,
//                                               counter-clockwise), indices into points
//   /mesh/element        int32 [E·N²]           the element each cell belongs to
//   /mesh/density, /mesh/p_wave_speed, /mesh/s_wave_speed   float64 [E·N²]   each cell's element's ρ (kg/m³),
//                                               vp and vs (m/s): the medium as the SEM models it (layers, regions)
//   /step_NNNNNNNN/      attributes time (s), step
//     displacement       float64 [n × 3]        (ux, uz, 0), m
//     velocity           float64 [n × 3]        (vx, vz, 0), m/s
//
// An MPI run (SnapshotWriter::Part): each rank writes DIR/snapshots_rank<R>.h5 (+ its own .xdmf) with its own
// elements only (their cells, the points they use, renumbered; /mesh/element holds the global element numbers),
// and rank 0 writes DIR/snapshots.xdmf, one temporal collection per rank ("sem_rank<R>"): ParaView opens it as one
// dataset of P blocks, the whole mesh. A writer is then a collective: every rank constructs it and writes the same
// steps.

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "cosim/common/material.hpp"
#include "cosim/common/output.hpp"
#include "cosim/common/snapshot_series.hpp"
#include "cosim/sem/mesh.hpp"

namespace cosim {
class Communicator;
}

namespace cosim::sem {

class SnapshotWriter {
 public:
  /// The material of element e (SemModel::element_material), written once with the mesh; it must outlive the
  /// writer's first snapshot.
  using ElementMaterial = std::function<const Material&(int element)>;
  /// An MPI rank's share: its own elements (one flag per element of `mesh`, the rank's part), their global
  /// numbers, and the ranks.
  struct Part {
    const Communicator* ranks = nullptr;
    std::vector<std::uint8_t> own_elements;
    std::vector<int> global_element;
  };
  SnapshotWriter(const std::string& directory, const SpectralMesh& mesh, ElementMaterial element_material,
                 Attributes attributes, const Part* part = nullptr);

  /// A resumed run: keeps the snapshots up to `step` of the file the interrupted run wrote (if it wrote one).
  void resume_after(long step);
  /// Writes one snapshot (creating the file at the first one) and rewrites the XDMF index.
  void write(long step, double time, const std::vector<double>& displacement, const std::vector<double>& velocity);
  [[nodiscard]] std::size_t n_snapshots() const { return series_.n_snapshots(); }

 private:
  void create_file();

  void write_combined_index();

  const SpectralMesh& mesh_;
  ElementMaterial element_material_;
  Attributes attributes_;
  std::string directory_;
  std::vector<int> elements_;        ///< the elements written (all, or this rank's own), in order
  std::vector<int> element_number_;  ///< the number written for each (its global number in an MPI run)
  std::vector<int> points_;          ///< the mesh points written, in the file's order
  std::size_t n_cells_ = 0;
  // MPI: the ranks, every rank's point and cell counts, and the snapshots so far (for snapshots.xdmf on rank 0).
  const Communicator* ranks_ = nullptr;
  std::vector<std::int64_t> rank_sizes_;
  std::vector<std::pair<std::string, double>> written_;
  SnapshotSeries series_;
};

}  // namespace cosim::sem
