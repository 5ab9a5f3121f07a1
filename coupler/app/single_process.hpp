#pragma once
// `coupler run --single-process CONFIG`: the same coupled run with every participant in this process.
//
// This driver is the one place that links the solver libraries (the coupler library itself sees interface
// vectors and H_i only). Each participant's command line from [coupling.participants] is expanded as for a
// multi-process run, with {url} an in-process hub; its first word names the solver (sem_solver, dem_solver),
// and the rest is handed, as argv, to that solver's own command-line entry point in a thread of its own. So
// a configuration runs unchanged in both modes, with the same options and output directories, and the
// numbers are the same (tests/coupler/test_single_process.cpp).

#include <map>
#include <string>
#include <vector>

#include "cosim/runtime/coupling_config.hpp"
#include "cosim/coupler/coupling_loop.hpp"

namespace cosim::coupler {

using SolverMain = int (*)(int argc, const char* const* argv);

struct BuiltinSolver {
  std::string program;  ///< executable name, e.g. "sem_solver"
  SolverMain main;
};

/// The solvers a --single-process run can host, by executable name.
const std::vector<BuiltinSolver>& builtin_solvers();

/// The argv of an expanded participant command line: split at blanks (no shell: quotes, variables,
/// redirections and other shell syntax are refused), argv[0] reduced to the executable's name, which must
/// be a built-in solver. Throws cosim::Error naming the participant otherwise.
std::vector<std::string> in_process_arguments(const std::string& participant, const std::string& command);

/// Runs the coupled problem with the participants in threads over the in-process transport. `substitutions`
/// are the placeholders of the command lines except {url} and {name}, which this sets. Each participant's
/// thread gets `threads` OpenMP threads (0: the OpenMP default; its own --threads wins). A participant that fails
/// stops the run (the coupler is told through the transport; if it cannot be, this process exits with status 1
/// after naming the participant, as the multi-process launcher does).
CouplerResult run_single_process(const CouplingConfig& coupling, const CouplerSettings& settings,
                                 std::map<std::string, std::string> substitutions, int threads);

}  // namespace cosim::coupler
