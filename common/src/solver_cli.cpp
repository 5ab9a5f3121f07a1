#include "cosim/common/solver_cli.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <string>

#include "cosim/common/communicator.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"

namespace cosim {

namespace {

int parse_and_run(const SolverProgram& program, int argc, const char* const* argv) {
  CLI::App app{program.description, program.name};
  SolverCommandLine line;
  line.output_directory = program.default_output;
  app.add_option("CONFIG", line.config_file, "TOML configuration file")->required();
  app.add_option("-o,--output", line.output_directory, "output directory (created if needed)")->capture_default_str();
  app.add_option("--threads", line.threads, "OpenMP threads (0: the OpenMP default, e.g. OMP_NUM_THREADS)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--check", line.check_only, program.check_help);
  app.add_flag("-q,--quiet", line.quiet, "print warnings and errors only");
  app.add_option("--participant", line.participant,
                 "run as this participant of a coupled configuration (reads its section [NAME] and [coupling]; "
                 "normally started by `coupler run`)");
  app.add_option("--connect", line.connect,
                 "coupler URL (ipc://PATH, tcp://HOST:PORT) for --participant; default: [coupling].url")
      ->needs("--participant");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error);
  }
  if (line.check_only && !line.participant.empty()) {
    throw Error("--check applies to a standalone run, not to --participant");
  }
  if (line.quiet) set_thread_log_level(LogLevel::warning);  // this solver's thread only (--single-process)
  if (line.participant.empty()) {
    program.run_standalone(line);
  } else {
    program.run_participant(line);
  }
  return 0;
}

}  // namespace

int run_solver_program(const SolverProgram& program, int argc, const char* const* argv) {
  try {
    return parse_and_run(program, argc, argv);
  } catch (const std::exception& error) {
    // In an MPI run the other ranks may wait in an exchange with this one: stop them all (MPI_Abort), naming
    // the rank that failed.
    const Communicator* ranks = nullptr;
    try {
      if (started_by_mpi_launcher()) ranks = &world();
    } catch (const std::exception&) {  // a launcher but no MPI in this build: the error says so already
    }
    if (ranks != nullptr && ranks->size() > 1) {
      ranks->abort(program.name + ": error on rank " + std::to_string(ranks->rank()) + " of " +
                       std::to_string(ranks->size()) + ": " + error.what(),
                   1);
    }
    std::fprintf(stderr, "%s: error: %s\n", program.name.c_str(), error.what());
    return 1;
  }
}

}  // namespace cosim
