// sem_solver: standalone 2-D P-SV spectral-element elastodynamics.
//
// Advances M ü + C_abs u̇ + K u = F (lumped GLL mass M, matrix-free stiffness K, Stacey damping C_abs,
// point force F) with explicit central differences (DESIGN §3), records the receivers and the energy, and
// writes DIR/seismograms.h5, DIR/receivers/NAME.csv, DIR/energy.h5 and DIR/energy.csv.
//
//   build/bin/sem_solver configs/lamb_sem.toml --output results/lamb_sem

#include <CLI/CLI.hpp>
#include <cstdio>

#include "cosim/common/log.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_run.hpp"

int main(int argc, char** argv) {
  try {
    CLI::App app{
        "2-D P-SV spectral-element solver (GLL degree 1-10, lumped mass, Stacey absorbing edges,\n"
        "central-difference time stepping). Reads a TOML configuration (see configs/lamb_sem.toml),\n"
        "writes seismograms (HDF5 + CSV) and the energy time series to the output directory."};
    std::string config_file;
    std::string output_directory = "results/sem";
    bool quiet = false;
    bool check_only = false;
    int threads = 0;
    app.add_option("CONFIG", config_file, "TOML configuration file")->required();
    app.add_option("-o,--output", output_directory, "output directory (created if needed)")->capture_default_str();
    app.add_option("--threads", threads, "OpenMP threads (0: the OpenMP default, e.g. OMP_NUM_THREADS)")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    app.add_flag("--check", check_only,
                 "parse the configuration, build the model, print the time step and stop (no time stepping)");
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

    cosim::sem::RunOptions options;
    if (!participant.empty()) {
      options.output_directory = output_directory;
      options.threads = threads;
      cosim::sem::run_sem_participant(config_file, participant, connect, options);
      return 0;
    }
    const cosim::sem::SemConfig config = cosim::sem::load_sem_config(config_file);
    options.output_directory = output_directory;
    options.threads = threads;
    options.check_only = check_only;
    cosim::sem::run_sem(config, options);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "sem_solver: error: %s\n", error.what());
    return 1;
  }
  return 0;
}
