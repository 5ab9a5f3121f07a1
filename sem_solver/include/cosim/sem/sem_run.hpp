#pragma once
// The SEM driver, one for both kinds of run: a standalone run chooses and checks its time step, a coupled
// participant takes the coupler's; both step through the one time loop (coupled_participant.hpp:
// run_time_loop) with the same threads, records (SemParticipant::record: receivers, energies, snapshots,
// progress) and result files (common/include/cosim/common/output.hpp).

#include <string>
#include <vector>

#include "cosim/common/output.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_model.hpp"

namespace cosim::sem {

struct RunOptions {
  std::string output_directory = "results/sem";
  int threads = 0;          ///< OpenMP threads; 0 keeps the OpenMP default
  bool check_only = false;  ///< build the model and report the time step, do not step
  bool write_files = true;
};

struct RunResult {
  double time_step = 0.0;  ///< s
  TimeStepLimits limits;
  long n_steps = 0;
  std::vector<Seismogram> seismograms;
  /// t, kinetic, strain, absorbed, source_work, multiplier_work (0 standalone), balance (J/m)
  TimeSeriesTable energy{{"t", "kinetic", "strain", "absorbed", "source_work", "multiplier_work", "balance"}};
  double wall_seconds = 0.0;
};

/// The time step a configuration asks for, checked against the model's limits: "auto" gives
/// courant_number × cfl_reference; any step above 0.98 × the stability limit (2% margin for the power
/// iteration's under-estimate of λ_max and for the Stacey damping) is a cosim::Error saying both values.
double choose_time_step(const TimeConfig& time, const TimeStepLimits& limits, const std::string& config_file);

RunResult run_sem(const SemConfig& config, const RunOptions& options);

/// Runs the SEM as participant `name` of the coupled configuration `config_file` (its section [name] and
/// [coupling]), connected to the coupler at `url` ("" means [coupling].url): the same driver as run_sem with the
/// coupler's dt. Writes the seismograms, energies and snapshots to options.output_directory. Throws on any error
/// (after telling the coupler).
RunResult run_sem_participant(const std::string& config_file, const std::string& name, const std::string& url,
                              const RunOptions& options);

}  // namespace cosim::sem
