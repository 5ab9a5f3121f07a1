#pragma once
// The coupler's side of a coupled run (DESIGN §2; seed eqs. 14-15): it owns the multipliers, H and its CHOLMOD
// factorisation, the run's clock and the global energy record. It sees no mesh and no particle.
//
//   accept the participants (Hello: names, roles, schema version, configuration hash)
//   forward the point owner's InterfacePoints to the point receiver
//   receive each InterfaceOperator H_i; H = Σ H_i, checked SPD, factorised once
//   choose dt (min stable dt × safety, or the configured dt if it is stable); send RunSettings
//   each step: receive g_i from every participant, solve H Λ = Σ g_i, send Λ to every participant
//   every energy_every steps: receive EnergyReports; record energies and the drift max |Σ C_i U_i|
//   receive Goodbye from every participant

#include <atomic>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/output.hpp"
#include "cosim/runtime/transport.hpp"

namespace cosim::coupler {

struct CouplerSettings {
  std::string point_owner;     ///< participant name of the point owner (the DEM)
  std::string point_receiver;  ///< participant name of the point receiver (the SEM)
  std::string config_hash;     ///< protocol::configuration_hash of the shared configuration
  double duration = 0.0;                   ///< s
  std::optional<double> time_step;         ///< s; nullopt: safety_factor × the smallest participant limit
  double safety_factor = 0.9;
  int energy_every = 10;
  /// Each model at its own time step ([coupling] time_step_ratio): 1, every participant steps at every level;
  /// N > 1, the participant that reported a coarse stable step takes one step of its own every N levels; 0,
  /// N = its coarse stable step × safety_factor / dt, rounded down ("auto"). The run's length, energy_every and
  /// checkpoint_every are then rounded up to multiples of N (and a stop waits for the next multiple).
  int time_step_ratio = 1;
  std::chrono::milliseconds setup_timeout{60000};
  std::chrono::milliseconds step_timeout{30000};
  double progress_interval = 5.0;  ///< s of wall time between progress lines

  // Checkpoints (every participant and the coupler at the same time level; see docs/COUPLING.md).
  std::int64_t checkpoint_every = 0;  ///< time levels between checkpoints; 0: none by level count
  double checkpoint_interval = 0.0;   ///< s of wall time between checkpoints; 0: none by the clock
  std::string checkpoint_directory;   ///< where coupler.h5 goes; empty: no checkpoints (a stop request fails)
  /// Set asynchronously (SIGINT/SIGTERM): checkpoint at the next level, then stop. May be null.
  const std::atomic<bool>* stop_requested = nullptr;
  /// A restart: the coupler's own checkpoint (read_coupler_checkpoint); the run resumes after its level.
  std::optional<StateArchive> restart;
};

/// Where the coupler's time goes in the time loop (wall seconds summed over the levels).
struct CouplerTimings {
  double waiting_s = 0.0;      ///< blocked in receive for the participants' free accelerations
  double decoding_s = 0.0;     ///< decoding and validating them
  double solving_s = 0.0;      ///< the right-hand side and the CHOLMOD solve of H Λ = S
  double sending_s = 0.0;      ///< encoding and queueing the multipliers
  double energy_s = 0.0;       ///< receiving and recording the energy reports
  double loop_s = 0.0;         ///< the whole time loop
};

struct CouplerResult {
  double time_step = 0.0;
  std::int64_t time_step_ratio = 1;      ///< levels per step of the sub-cycling participant (1: none)
  std::string subcycling_participant;    ///< its name (empty: none)
  std::int64_t n_steps = 0;
  std::int64_t n_interface_rows = 0;
  /// t, then for each participant P: P.<energy name> columns, then total_mechanical, balance, drift, velocity_drift.
  TimeSeriesTable energy{{"t"}};
  double max_drift = 0.0;          ///< max over the run of max_k |Σ_i (C_i U_i)_k|, m
  double max_velocity_drift = 0.0; ///< the same for Σ_i C_i V_i, m/s (0 when a participant does not report V)
  double max_relative_residual = 0.0;  ///< of the H Λ = S solves checked (first and last step)
  std::vector<double> last_multipliers;
  CouplerTimings timings;
  std::int64_t start_level = 0;        ///< 0, or the checkpoint level a restart resumed from
  std::int64_t last_level = 0;         ///< the last level computed (n_steps unless stopped)
  std::int64_t last_checkpoint = 0;    ///< the last committed checkpoint's level (0: none)
  bool stopped = false;                ///< stopped after a checkpoint on request (resumable with --restart)
};

/// DIR/coupler.h5: the coupler's checkpoint; its presence commits the participants' checkpoint of its level.
std::string coupler_checkpoint_file(const std::string& checkpoint_directory);

/// Runs the coupler over a bound `endpoint` until every participant said Goodbye. On any error sends Abort
/// to every participant (best effort) and rethrows.
CouplerResult run_coupling(transport::Endpoint& endpoint, const CouplerSettings& settings);

}  // namespace cosim::coupler
