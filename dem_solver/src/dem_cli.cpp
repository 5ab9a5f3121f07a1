// The dem_solver command line (dem_solver/app/dem_solver_main.cpp; `coupler run --single-process`).

#include "cosim/dem/dem_cli.hpp"

#include "cosim/common/solver_cli.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_run.hpp"

namespace cosim::dem {

int dem_solver_main(int argc, const char* const* argv) {
  SolverProgram program;
  program.name = "dem_solver";
  program.description =
      "2-D discrete-element solver: particles with lumped masses and cohesive links that break (triangular\n"
      "lattice or calibrated Voronoi packing, central-difference time stepping). Reads a TOML configuration\n"
      "(see configs/lamb_dem.toml), writes seismograms (HDF5 + CSV), energies, broken links and snapshots\n"
      "(HDF5 + XDMF) to the output directory.";
  program.default_output = "results/dem";
  program.check_help =
      "parse the configuration, build the packing, print the time step and stop (no time stepping)";
  program.run_standalone = [](const SolverCommandLine& line) {
    RunOptions options;
    options.output_directory = line.output_directory;
    options.threads = line.threads;
    options.check_only = line.check_only;
    run_dem(load_dem_config(line.config_file), options);
  };
  program.run_participant = [](const SolverCommandLine& line) {
    RunOptions options;
    options.output_directory = line.output_directory;
    options.threads = line.threads;
    run_dem_participant(line.config_file, line.participant, line.connect, options);
  };
  return run_solver_program(program, argc, argv);
}

}  // namespace cosim::dem
