#pragma once
// The ranks of one solver's run: a rank's index and count, deterministic reductions, and the exchanges a
// domain decomposition needs. The solvers' physics sees this interface only; MPI stays behind it
// (communicator.cpp), so the kernels include no transport and a serial build or run needs no MPI.
//
// Determinism. Every reduction gathers the ranks' values to every rank and combines them there in rank order,
// so all ranks obtain bitwise the same result, and the same inputs give the same result on every run (MPI's own
// reductions may reorder a floating-point sum with the algorithm it picks). The reductions are for a few values
// at a time (energies, time-step limits, owners): their cost is one latency.
//
// A run is an MPI run when the process was started by an MPI launcher (`mpirun -np N ...`): world() then
// initialises MPI once and finalises it at exit. Without a launcher world() is the serial communicator (rank 0
// of 1) and MPI is never initialised.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace cosim {

class Communicator {
 public:
  virtual ~Communicator() = default;
  [[nodiscard]] virtual int rank() const = 0;
  [[nodiscard]] virtual int size() const = 0;
  /// "MPI (Open MPI 4.1.4)" or "serial".
  [[nodiscard]] virtual std::string description() const = 0;

  /// Every rank's `values` (the same count on every rank), concatenated in rank order, on every rank.
  [[nodiscard]] virtual std::vector<double> all_gather(const std::vector<double>& values) const = 0;
  [[nodiscard]] virtual std::vector<std::int64_t> all_gather(const std::vector<std::int64_t>& values) const = 0;
  /// Variable-length gather to `root`: on root, one vector per rank (rank order); elsewhere empty.
  [[nodiscard]] virtual std::vector<std::vector<double>> gather(const std::vector<double>& values, int root) const = 0;
  /// Variable-length gather to every rank: one vector per rank (rank order), on every rank.
  [[nodiscard]] virtual std::vector<std::vector<double>> all_gather_variable(
      const std::vector<double>& values) const = 0;
  /// Bytes from `root` to every rank (resized on the others).
  virtual void broadcast(std::vector<std::uint8_t>& bytes, int root) const = 0;
  virtual void barrier() const = 0;

  /// One message of an exchange: `count` doubles (or int64) to or from rank `peer`.
  struct Message {
    int peer = 0;
    void* data = nullptr;
    std::size_t count = 0;
  };
  /// Posts every receive, then every send, and waits for all (non-blocking underneath: the order of the
  /// messages does not matter and no pair of ranks can deadlock). Messages between the same pair of ranks are
  /// matched in the order they are listed.
  virtual void exchange(const std::vector<Message>& sends, const std::vector<Message>& receives) const = 0;
  virtual void exchange_int64(const std::vector<Message>& sends, const std::vector<Message>& receives) const = 0;

  /// Stops every rank of the run (MPI_Abort) after printing `message`; the serial communicator exits.
  [[noreturn]] virtual void abort(const std::string& message, int code) const = 0;

  // ---- reductions built on all_gather (rank order, bitwise the same on every rank) ----
  /// Σ over ranks of each entry, summed in rank order.
  [[nodiscard]] std::vector<double> sum(const std::vector<double>& values) const;
  [[nodiscard]] double sum(double value) const { return sum(std::vector<double>{value})[0]; }
  [[nodiscard]] double min(double value) const;
  [[nodiscard]] double max(double value) const;
  [[nodiscard]] std::int64_t min(std::int64_t value) const;
  [[nodiscard]] std::int64_t max(std::int64_t value) const;
  [[nodiscard]] std::int64_t sum(std::int64_t value) const;

  /// A running computation continued from rank to rank, in rank order: rank 0 applies `fold` to `start`, sends
  /// the result to rank 1, which applies its own `fold` to it, and so on; every rank returns the last rank's
  /// result. When each rank holds a consecutive part of a sequence, a sum folded this way adds the terms in the
  /// order of one pass over the whole sequence: the serial run's bits, whatever the number of ranks (the DEM's
  /// energies, docs/DEM.md "MPI"). The ranks run one after the other (the time of the serial pass).
  [[nodiscard]] std::vector<double> fold_in_rank_order(std::vector<double> start,
                                                       const std::function<void(std::vector<double>&)>& fold) const;

  /// A table of `n_rows` rows of `per_row` values spread over the ranks: each row is computed by the one rank
  /// for which `computes(i)` holds, which gives it by `values(i, out)`. On `root`, the whole table, row-major in
  /// row order; elsewhere empty. (One variable-length gather; the rows travel with their index.)
  [[nodiscard]] std::vector<double> gather_rows(std::size_t n_rows, std::size_t per_row,
                                                const std::function<bool(std::size_t)>& computes,
                                                const std::function<void(std::size_t, double*)>& values,
                                                int root = 0) const;
};

/// The single rank of a run without MPI.
class SerialCommunicator final : public Communicator {
 public:
  [[nodiscard]] int rank() const override { return 0; }
  [[nodiscard]] int size() const override { return 1; }
  [[nodiscard]] std::string description() const override { return "serial"; }
  [[nodiscard]] std::vector<double> all_gather(const std::vector<double>& values) const override { return values; }
  [[nodiscard]] std::vector<std::int64_t> all_gather(const std::vector<std::int64_t>& values) const override {
    return values;
  }
  [[nodiscard]] std::vector<std::vector<double>> gather(const std::vector<double>& values, int root) const override;
  [[nodiscard]] std::vector<std::vector<double>> all_gather_variable(const std::vector<double>& values) const override {
    return {values};
  }
  void broadcast(std::vector<std::uint8_t>& /*bytes*/, int /*root*/) const override {}
  void barrier() const override {}
  void exchange(const std::vector<Message>& sends, const std::vector<Message>& receives) const override;
  void exchange_int64(const std::vector<Message>& sends, const std::vector<Message>& receives) const override;
  [[noreturn]] void abort(const std::string& message, int code) const override;
};

/// The communicator of this process: MPI_COMM_WORLD when started by an MPI launcher (MPI initialised on the first
/// call, finalised at exit), else a SerialCommunicator. Throws cosim::Error when a launcher started the process
/// but this build has no MPI.
const Communicator& world();
/// True when this process was started by an MPI launcher (Open MPI, MPICH/Hydra or a PMIx launcher).
bool started_by_mpi_launcher();

}  // namespace cosim
