#pragma once
// The dem_solver executable's command line as a function of argv, so that `coupler run --single-process` can
// run a participant's command line in a thread (common/include/cosim/common/solver_cli.hpp).

namespace cosim::dem {

/// Parses argv (argv[0] the program name) and runs the standalone solver or the coupled participant.
/// Returns the exit status; errors are printed as "dem_solver: error: ...".
int dem_solver_main(int argc, const char* const* argv);

}  // namespace cosim::dem
