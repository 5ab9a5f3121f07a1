#pragma once
// Test support: run a solver serially and under `mpirun -np N`, as a user would, and compare what they wrote
// (seismograms.h5, energy.h5). mpirun is Debian's Open MPI (scripts/install_deps.sh installs it); without it
// the tests that use this fail with a message, they never skip.

#include <sys/wait.h>

#include <H5Cpp.h>
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "cosim/common/output.hpp"

namespace cosim::testing {

/// The MPI launcher found at configure time (FindMPI's MPIEXEC_EXECUTABLE), run as root when the tests are, as
/// the command prefix of `n_ranks` ranks. More ranks than cores need --oversubscribe, and a waiting rank must yield
/// its core (Open MPI polls otherwise, and an oversubscribed run is 5-10x slower). Under AddressSanitizer
/// (scripts/run_sanitized_tests.sh) the ranks do not check for leaks: Open MPI does not free its own memory at
/// MPI_Finalize, and a leak report would make a correct run exit non-zero.
inline std::string mpirun_command(int n_ranks) {
  const std::string launcher = COSIM_MPIEXEC;
  if (launcher.empty() || std::system(("test -x '" + launcher + "'").c_str()) != 0) {
    FAIL("no MPI launcher (mpirun) found at configure time ('" << launcher << "'): install Debian's openmpi-bin "
         "and libopenmpi-dev (scripts/install_deps.sh) and re-run cmake");
  }
  const char* asan = std::getenv("ASAN_OPTIONS");
  const std::string asan_options = std::string(asan != nullptr && *asan != '\0' ? std::string(asan) + ":" : "") +
                                   "detect_leaks=0";
  return launcher + " --allow-run-as-root --oversubscribe --mca mpi_yield_when_idle 1 -x 'ASAN_OPTIONS=" +
         asan_options + "' -np " + std::to_string(n_ranks);
}

/// Runs `command` (a shell command line) with stderr into `log`; returns the exit code and prints the log's
/// last lines on failure.
inline int run_command(const std::string& command, const std::string& log) {
  std::fflush(nullptr);
  const int status = std::system((command + " 2> '" + log + "'").c_str());
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code != 0) std::system(("echo '--- " + command + " exited " + std::to_string(code) + ":'; tail -20 '" + log + "'").c_str());
  return code;
}

/// Largest |a − b| over every receiver and component, relative to the largest |a| of that receiver and component.
inline double seismogram_difference(const std::string& directory_a, const std::string& directory_b) {
  const std::string file_a = directory_a + "/seismograms.h5", file_b = directory_b + "/seismograms.h5";
  const std::vector<std::string> names = list_seismograms(file_a);
  REQUIRE(names == list_seismograms(file_b));
  REQUIRE_FALSE(names.empty());
  double worst = 0.0;
  for (const std::string& name : names) {
    const Seismogram a = read_seismogram(file_a, name), b = read_seismogram(file_b, name);
    REQUIRE(a.time == b.time);
    for (const int component : {0, 1}) {
      const std::vector<double>& x = component == 0 ? a.ux : a.uz;
      const std::vector<double>& y = component == 0 ? b.ux : b.uz;
      REQUIRE(x.size() == y.size());
      double scale = 0.0, difference = 0.0;
      for (std::size_t k = 0; k < x.size(); ++k) {
        scale = std::max(scale, std::abs(x[k]));
        difference = std::max(difference, std::abs(x[k] - y[k]));
      }
      REQUIRE(scale > 0.0);
      worst = std::max(worst, difference / scale);
    }
  }
  return worst;
}

/// A column of DIR/energy.h5.
inline std::vector<double> energy_column(const std::string& directory, const std::string& column) {
  H5::H5File file(directory + "/energy.h5", H5F_ACC_RDONLY);
  H5::DataSet data = file.openDataSet(column);
  std::vector<double> values(static_cast<std::size_t>(data.getSpace().getSimpleExtentNpoints()));
  data.read(values.data(), H5::PredType::NATIVE_DOUBLE);
  return values;
}

/// Largest difference of the energy records' terms (`columns`) between two runs, relative to the largest
/// |value| any of those terms takes in run a (the energy scale of the run).
inline double energy_difference(const std::string& directory_a, const std::string& directory_b,
                                const std::vector<std::string>& columns) {
  REQUIRE(energy_column(directory_a, "t") == energy_column(directory_b, "t"));
  double scale = 0.0, difference = 0.0;
  for (const std::string& column : columns) {
    const std::vector<double> a = energy_column(directory_a, column), b = energy_column(directory_b, column);
    REQUIRE(a.size() == b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      scale = std::max(scale, std::abs(a[k]));
      difference = std::max(difference, std::abs(a[k] - b[k]));
    }
  }
  REQUIRE(scale > 0.0);
  return difference / scale;
}

}  // namespace cosim::testing
