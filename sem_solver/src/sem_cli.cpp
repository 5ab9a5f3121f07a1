// The sem_solver command line (sem_solver/app/sem_solver_main.cpp; `coupler run --single-process`).

#include "cosim/sem/sem_cli.hpp"

#include "cosim/common/solver_cli.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_run.hpp"

namespace cosim::sem {

int sem_solver_main(int argc, const char* const* argv) {
  SolverProgram program;
  program.name = "sem_solver";
  program.description =
      "2-D P-SV spectral-element solver (GLL degree 1-10, lumped mass, Stacey absorbing edges,\n"
      "central-difference time stepping). Reads a TOML configuration (see configs/lamb_sem.toml),\n"
      "writes seismograms (HDF5 + CSV) and the energy time series to the output directory.";
  program.default_output = "results/sem";
  program.check_help = "parse the configuration, build the model, print the time step and stop (no time stepping)";
  program.run_standalone = [](const SolverCommandLine& line) {
    RunOptions options;
    options.output_directory = line.output_directory;
    options.threads = line.threads;
    options.check_only = line.check_only;
    run_sem(load_sem_config(line.config_file), options);
  };
  program.run_participant = [](const SolverCommandLine& line) {
    RunOptions options;
    options.output_directory = line.output_directory;
    options.threads = line.threads;
    run_sem_participant(line.config_file, line.participant, line.connect, options);
  };
  return run_solver_program(program, argc, argv);
}

}  // namespace cosim::sem
