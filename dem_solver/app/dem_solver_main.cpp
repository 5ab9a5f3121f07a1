// dem_solver: standalone 2-D discrete-element elastodynamics with brittle cohesive links (Delaplace type).
//
// Advances M ü = F − K u (lumped particle masses M, link stiffness K of a triangular lattice or a calibrated
// Voronoi packing, point force F spread on the particles around it) with explicit central differences
// (DESIGN §3); links past their critical strain break for good. Records the receivers, the energies and the
// broken links, and writes DIR/seismograms.h5, DIR/receivers/NAME.csv, DIR/energy.h5/.csv,
// DIR/broken_links.h5/.csv and, with [snapshots], DIR/snapshots.h5 + DIR/snapshots.xdmf (ParaView).
//
//   build/bin/dem_solver configs/lamb_dem.toml --output results/lamb_dem

#include <CLI/CLI.hpp>

#include <cstdio>

#include "cosim/common/log.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_run.hpp"

namespace {

int run(int argc, char** argv) {
  CLI::App app{
      "2-D discrete-element solver: particles with lumped masses and cohesive links that break (triangular\n"
      "lattice or calibrated Voronoi packing, central-difference time stepping). Reads a TOML configuration\n"
      "(see configs/lamb_dem.toml), writes seismograms (HDF5 + CSV), energies, broken links and snapshots\n"
      "(HDF5 + XDMF) to the output directory."};
  std::string config_file;
  std::string output_directory = "results/dem";
  bool quiet = false;
  bool check_only = false;
  int threads = 0;
  app.add_option("CONFIG", config_file, "TOML configuration file")->required();
  app.add_option("-o,--output", output_directory, "output directory (created if needed)")->capture_default_str();
  app.add_option("--threads", threads, "OpenMP threads (0: the OpenMP default, e.g. OMP_NUM_THREADS)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--check", check_only,
               "parse the configuration, build the packing, print the time step and stop (no time stepping)");
  app.add_flag("-q,--quiet", quiet, "print warnings and errors only");
  std::string participant;
  std::string connect;
  app.add_option("--participant", participant,
                 "run as this participant of a coupled configuration (reads its section [NAME] and [coupling]; "
                 "normally started by `coupler run`)");
  app.add_option("--connect", connect, "coupler URL (ipc://..., tcp://HOST:PORT) for --participant")
      ->needs("--participant");
  CLI11_PARSE(app, argc, argv);
  if (quiet) cosim::set_log_level(cosim::LogLevel::warning);

  try {
    cosim::dem::RunOptions options;
    if (!participant.empty()) {
      options.output_directory = output_directory;
      options.threads = threads;
      cosim::dem::run_dem_participant(config_file, participant, connect, options);
      return 0;
    }
    const cosim::dem::DemConfig config = cosim::dem::load_dem_config(config_file);
    options.output_directory = output_directory;
    options.threads = threads;
    options.check_only = check_only;
    cosim::dem::run_dem(config, options);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "dem_solver: error: %s\n", error.what());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& error) {  // CLI11 construction errors, std::bad_alloc
    std::fprintf(stderr, "%s: error: %s\n", "dem_solver", error.what());
    return 1;
  }
}
