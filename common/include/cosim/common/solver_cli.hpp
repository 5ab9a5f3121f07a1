#pragma once
// The command line every solver executable shares (sem_solver, dem_solver), written once:
//
//   PROGRAM CONFIG [-o DIR] [--threads N] [--check] [-q] [--participant NAME [--connect URL]]
//
// A solver describes itself (name, --help text, default output directory) and gives the two things it can
// run; run_solver_program parses argv, sets the log level and calls one of them. Any exception is printed as
// "PROGRAM: error: ..." and gives exit status 1. Because it takes argv and returns a status, the same entry
// point serves the executable's main() and `coupler run --single-process`, which runs each participant's
// command line in a thread of its own process.

#include <functional>
#include <string>

namespace cosim {

struct SolverCommandLine {
  std::string config_file;
  std::string output_directory;
  int threads = 0;          ///< OpenMP threads; 0 keeps the OpenMP default
  bool check_only = false;  ///< build the model, print the time step, do not step
  bool quiet = false;
  std::string participant;  ///< empty: a standalone run
  std::string connect;      ///< coupler URL for a participant; empty: [coupling].url
};

struct SolverProgram {
  std::string name;             ///< the executable's name, used in messages
  std::string description;      ///< first paragraph of --help
  std::string default_output;   ///< default of --output
  std::string check_help;       ///< what --check builds before it stops
  std::function<void(const SolverCommandLine&)> run_standalone;
  std::function<void(const SolverCommandLine&)> run_participant;
};

/// Parses `argv` (argv[0] is the program's name), then runs `program`. Returns 0 on success, 1 after printing
/// the error for any exception, and CLI11's status for --help (0) and usage errors (non-zero).
int run_solver_program(const SolverProgram& program, int argc, const char* const* argv);

}  // namespace cosim
