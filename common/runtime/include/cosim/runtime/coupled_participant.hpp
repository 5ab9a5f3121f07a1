#pragma once
// The time loop of every solver and the participant's side of a coupled run, written once (docs/PROTOCOL.md).
//
// A solver implements `CoupledModel` (physics and what it records; no transport). `run_time_loop` advances it
// through its time levels, alone or, given a `ParticipantSession`, coupled: a standalone run and a coupled run
// of a solver are the same loop, the coupled one only adds the exchange (and the coupler's energy reports and
// checkpoints). The session speaks the protocol over a transport Endpoint:
//   Hello ↔ Hello; point owner: send CoverageQuery, receive Coverage, send InterfacePoints; point receiver:
//   receive the CoverageQuery, answer Coverage, receive the InterfacePoints and build C_i;
//   send InterfaceOperator (H_i, stable dt, the coarse part's stable dt, the material at the points); receive
//   RunSettings (the coupler's dt, step count and the participant's levels per step of its own);
//   time level 0: send g_i of the initial acceleration, receive Λ, correct it (same initial kinematics);
//   each step to level k: predict; free acceleration; send g_i = C_i ã_i; receive Λ; ã ← ã − M_i⁻¹ C_iᵀ Λ;
//   correct; record; at level 0 and every `energy_every` levels (and the last): send EnergyReport (energies,
//   C_i U_i); if a Checkpoint came before the level's Λ: write checkpoint_<level>.h5, send CheckpointWritten
//   (and with `stop`, end here); finally Goodbye. On a restart (RunSettings::start_level = k > 0) the state
//   comes from checkpoint_<k>.h5 and the loop resumes at level k + 1. Any error: Abort to the coupler, then
//   rethrow.
//
// A participant on several MPI ranks (an `mpirun -np N solver --participant ...` command line) is one
// participant to the coupler: rank 0 holds the connection and the session, and every other rank runs a
// follower of the same session (the ParticipantSession given the ranks' Communicator). Every message from the
// coupler reaches rank 0 and is broadcast to all ranks as bytes, so every rank decodes the same messages and
// calls the model's methods in the same order; the model gathers what it sends to rank 0 (docs/PROTOCOL.md,
// "Participants on MPI ranks"). Each rank writes its own checkpoint file (checkpoint_<level>_rank<R>.h5) and a
// restart needs the same number of ranks.

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/communicator.hpp"
#include "cosim/common/material.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/common/sparse_triplets.hpp"
#include "cosim/runtime/transport.hpp"

namespace cosim::runtime {

/// What a model is at its interface points, for the coupler's check that both models describe the same medium
/// there: density (kg/m³) and Lamé parameters (Pa) per point, and where they come from ("file:line [key]").
/// Empty arrays: the model describes no continuum there (e.g. point masses); the coupler then compares nothing.
struct InterfaceMaterial {
  std::vector<double> density;
  std::vector<double> lambda;
  std::vector<double> mu;
  std::string origin;

  /// Appends the next point's material, configured at `where` ("file:line:column [key]"), which joins `origin`
  /// (", "-separated) unless it is already named there.
  void add_point(const Material& material, const std::string& where);
};

/// A solver's model as the time loop and the session drive it. On an MPI participant every method is called on
/// every rank, in the same order, with the same arguments (collectives are allowed inside); what a method
/// returns or writes for the coupler (interface points, H_i, g_i, C_i U_i, energies, coverage, material) is used
/// on rank 0 only, and the multipliers are given to every rank whole.
class CoupledModel {
 public:
  CoupledModel() = default;
  virtual ~CoupledModel() = default;
  CoupledModel(const CoupledModel&) = delete;
  CoupledModel& operator=(const CoupledModel&) = delete;

  [[nodiscard]] virtual protocol::Role role() const = 0;
  /// Point owner: the points (m) where it needs to know whether the receiver's model is present (the DEM asks
  /// about its particles and link midpoints deeper than the band). Default: none.
  [[nodiscard]] virtual protocol::CoverageQuery coverage_query() const { return {}; }
  /// Point owner: the answer, one 0/1 per queried point; called before interface_points(). Default: expects no
  /// point.
  virtual void set_coverage(const std::vector<std::uint8_t>& covered);
  /// Point receiver: 1 where its model contains the point, 0 elsewhere. Default: refuses a non-empty query.
  [[nodiscard]] virtual std::vector<std::uint8_t> coverage(const protocol::CoverageQuery& query) const;
  /// Point owner: where the multipliers sit (m). Point receiver: not called.
  [[nodiscard]] virtual protocol::InterfacePoints interface_points() const;
  /// Point receiver: build C_i at these points. Point owner: not called.
  virtual void set_interface_points(const protocol::InterfacePoints& points);
  /// H_i = C_i M_i⁻¹ C_iᵀ, m/kg: explicit (both triangles), or as its factors C_i and diag(M_i⁻¹)
  /// (sparse_triplets.hpp).
  [[nodiscard]] virtual InterfaceOperatorParts interface_operator() const = 0;
  /// The material at each interface point (after the points are known). Default: none (no continuum).
  [[nodiscard]] virtual InterfaceMaterial interface_material() const { return {}; }
  /// The largest stable time step of this model alone, s.
  [[nodiscard]] virtual double stable_time_step() const = 0;
  /// Each model at its own time step: the largest stable step of the part of this model that can take steps of
  /// its own, longer than the level step (the SEM's elements away from the interface, local_time_stepping.hpp),
  /// s; 0 (the default): this model steps at every level. Called after interface_operator().
  [[nodiscard]] virtual double coarse_stable_time_step() { return 0.0; }
  /// Called with RunSettings::time_step_ratio before set_time_step(): from then on, one step of its own every
  /// `ratio` levels (its records, energy reports and checkpoints at those levels). The default refuses a
  /// ratio other than 1.
  virtual void set_time_step_ratio(std::int64_t ratio);
  /// Sets dt and resets the state to rest at t = 0, with the free initial acceleration M⁻¹F(0) (the
  /// runner then sends its C_i a(0) and applies the level-0 multipliers).
  virtual void set_time_step(double time_step) = 0;

  virtual void predict() = 0;
  virtual void compute_free_acceleration() = 0;
  /// g_i = C_i ã_i (m/s²), n_rows entries.
  virtual void interface_acceleration(double* out) const = 0;
  /// ã ← ã − M_i⁻¹ C_iᵀ Λ (Λ in N/m).
  virtual void apply_interface_multipliers(const double* multipliers) = 0;
  /// Finishes the step (v⁺, t ← t + dt).
  virtual void correct() = 0;
  /// One whole step of the model alone (a standalone run): predict, free acceleration, correct, which a model
  /// may fuse into one pass. The default calls the three.
  virtual void step();
  /// After time level `level` (0: the initial state of a fresh start; not called again on a restart): whatever
  /// the solver records (receivers, energies, snapshots, progress), the same in a standalone and a coupled run.
  virtual void record(std::int64_t /*level*/, std::int64_t /*n_steps*/) {}

  /// C_i U_i (m), n_rows entries.
  virtual void interface_displacement(double* out) const = 0;
  /// C_i V_i (m/s), n_rows entries, for the coupler's velocity drift; returns false (the default) when this model
  /// does not report it.
  virtual bool interface_velocity(double* /*out*/) const { return false; }
  /// Named energies and work terms, J/m (e.g. kinetic, strain, absorbed, source_work, multiplier_work).
  [[nodiscard]] virtual std::map<std::string, double> energies() const = 0;
  /// Throws cosim::Error if the state is not finite or has blown up.
  virtual void check_state() const {}

  /// Checkpoints: everything this model (and what it records) needs to continue from the current time level
  /// bit for bit as if it had never stopped. load_state() is called after set_time_step(). The defaults throw:
  /// a model without checkpoints can still run, but not with checkpointing on.
  virtual void save_state(StateArchive& archive) const;
  virtual void load_state(const StateArchive& archive);
};

struct ParticipantOptions {
  std::string name;         ///< the participant's name in the coupling (also its transport name)
  std::string config_hash;  ///< configuration_hash() of the shared coupling configuration
  std::chrono::milliseconds setup_timeout{60000};  ///< handshake and setup messages
  std::chrono::milliseconds step_timeout{30000};   ///< waiting for the multipliers of one step
  /// Where this participant's checkpoints go (checkpoint_<level>.h5, the last two kept) and are read from on a
  /// restart. Empty: checkpoints are refused.
  std::string checkpoint_directory;
};

struct ParticipantResult {
  std::int64_t n_steps = 0;      ///< the run's total (RunSettings::n_steps)
  std::int64_t last_level = 0;   ///< the last time level computed (< n_steps if stopped after a checkpoint)
  double time_step = 0.0;
  bool stopped = false;          ///< stopped early by the coupler (Checkpoint with stop), resumable
};

/// The participant's side of the protocol, driven by run_time_loop. Not thread-safe; one per coupled run.
class ParticipantSession {
 public:
  /// `endpoint`: the connection to the coupler, on rank 0 of `ranks` only (null on the other ranks). `ranks`:
  /// the participant's MPI ranks (null: one process).
  ParticipantSession(transport::Endpoint* endpoint, CoupledModel& model, ParticipantOptions options,
                     const Communicator* ranks = nullptr);
  ParticipantSession(transport::Endpoint& endpoint, CoupledModel& model, ParticipantOptions options)
      : ParticipantSession(&endpoint, model, std::move(options)) {}

  /// Handshake and set-up (coverage, interface points, H_i, RunSettings); sets the model's dt (the coupler's);
  /// on a restart loads the checkpoint, else exchanges time level 0 and sends its energy report.
  void start();
  [[nodiscard]] std::int64_t n_steps() const { return settings_.n_steps; }
  [[nodiscard]] std::int64_t start_level() const { return settings_.start_level; }
  [[nodiscard]] double time_step() const { return settings_.time_step_s; }
  /// Sends the free interface acceleration g_i = C_i ã_i of time level `level`, receives Λ (and a Checkpoint
  /// request before it, if any) and applies it to the model.
  void exchange(std::int64_t level);
  /// After the level's correction and record: the energy report (and check_state) at the coupler's levels;
  /// the checkpoint if one was requested. Returns true if the coupler asked the run to stop here.
  bool finish_level(std::int64_t level);
  /// Goodbye; the coupler then closes the connection.
  void close(const ParticipantResult& result);

 private:
  void send_energy(std::int64_t level);
  /// Rank 0 (or a serial participant): the one that speaks to the coupler.
  [[nodiscard]] bool root() const { return endpoint_ != nullptr; }
  /// The next message from the coupler, on every rank: received by rank 0 and broadcast.
  [[nodiscard]] Bytes receive_shared(std::chrono::milliseconds timeout);
  void send(const protocol::Message& message);

  transport::Endpoint* endpoint_;
  const Communicator* ranks_;
  CoupledModel& model_;
  ParticipantOptions options_;
  protocol::RunSettings settings_;
  std::size_t n_rows_ = 0;
  std::optional<protocol::Checkpoint> checkpoint_;  ///< requested for the current level
  std::vector<std::int64_t> written_levels_;         ///< this run's checkpoints still on disk
  std::size_t broadcast_bytes_ = 0;                  ///< an MPI participant: rank 0's broadcasts so far
};

/// The time loop of every solver: levels start + 1 .. n_steps. Standalone (`session` null), each level is
/// model.step(); coupled, predict, free acceleration, the session's exchange, correct. Then model.record(level)
/// and, coupled, the session's finish_level. A fresh start (start == 0) records level 0 first.
ParticipantResult run_time_loop(CoupledModel& model, ParticipantSession* session, std::int64_t n_steps,
                                std::int64_t start, double time_step);

/// Runs `model` through a coupled run over `endpoint` (connected to the coupler; on an MPI participant, rank 0's,
/// and null on the other ranks of `ranks`): a ParticipantSession and run_time_loop. On any error rank 0 sends
/// Abort to the coupler (best effort), and the error is rethrown.
ParticipantResult run_coupled_participant(transport::Endpoint* endpoint, CoupledModel& model,
                                          const ParticipantOptions& options, const Communicator* ranks = nullptr);
inline ParticipantResult run_coupled_participant(transport::Endpoint& endpoint, CoupledModel& model,
                                                 const ParticipantOptions& options) {
  return run_coupled_participant(&endpoint, model, options);
}

/// The file of this participant's checkpoint of time level `level` in `directory`; on an MPI participant of
/// `n_ranks` > 1 ranks, rank `rank`'s (checkpoint_<level>_rank<R>.h5).
std::string checkpoint_file(const std::string& directory, std::int64_t level, int rank = 0, int n_ranks = 1);

/// What a solver's `--participant NAME --connect URL` mode does: connects as `name` to `url` (the configuration's
/// [coupling].url when empty; "auto" there is an error naming `config_file`: only the coupler resolves it), with
/// the configuration's hash and timeouts, and runs `model` through the coupled run; its checkpoints go to
/// `output_directory`/checkpoint. On an MPI participant (`ranks` of more than one rank) rank 0 connects and the
/// others follow it.
ParticipantResult connect_and_run(const CouplingConfig& coupling, const std::string& config_file,
                                  const std::string& name, const std::string& url, CoupledModel& model,
                                  const std::string& output_directory, const Communicator* ranks = nullptr);

}  // namespace cosim::runtime
