// coupler: runs a coupled DEM–SEM problem (DESIGN §2; seed §3.2).
//
// `coupler run CONFIG` binds the coupler's endpoint, starts the participants named in [coupling.participants]
// (each a command line: swapping a solver means changing one line), and runs the coupling loop: H = Σ H_i
// factorised once with CHOLMOD, then one H Λ = Σ C_i ã_i solve per time level, Λ broadcast to everyone.
// It writes DIR/energy.h5 and DIR/energy.csv (each model's energies, the total, the balance and the interface
// drift |C1 U1 + C2 U2|) and returns non-zero if anything failed. A participant that crashes, exits or stops
// answering stops the whole run within seconds with a message naming it; no process is left behind.
// `coupler run --single-process CONFIG` runs the same command lines' solvers in threads of this process over
// the in-process transport (single_process.hpp).
// Checkpoints ([coupling] checkpoint_every / checkpoint_minutes, and on SIGINT/SIGTERM, which then stops the
// run with status 128 + signal) go to DIR/checkpoint and DIR/<participant>/checkpoint; `coupler run --restart
// DIR CONFIG` resumes from the last committed one, bit for bit.
//
// `coupler keygen DIR NAME...` writes CurveZMQ key pairs for the coupler and the participants NAME... into DIR
// ([coupling.security] mode = "curve", for runs across hosts; docs/PROTOCOL.md, section 5).
//
//   build/bin/coupler run configs/lamb_coupled.toml --output results/lamb_coupled
//   build/bin/coupler keygen configs/keys sem dem

#include <CLI/CLI.hpp>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/runtime/curve_keys.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/output.hpp"
#include "cosim/runtime/transport.hpp"
#include "cosim/coupler/coupling_loop.hpp"
#include "cosim/coupler/process_group.hpp"
#include "single_process.hpp"

namespace {

using cosim::coupler::CouplerResult;
using cosim::coupler::CouplerSettings;

// SIGINT / SIGTERM: checkpoint at the next time level, then stop (a second signal kills: SA_RESETHAND).
std::atomic<bool> g_stop_requested{false};
std::atomic<int> g_stop_signal{0};

extern "C" void request_stop(int signal) {
  g_stop_signal = signal;
  g_stop_requested = true;
}

void install_stop_handlers() {
  struct sigaction action {};
  action.sa_handler = request_stop;
  action.sa_flags = SA_RESTART | SA_RESETHAND;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

// The directory of this executable ({bin} in participant command lines): the project's other executables
// are built beside it.
std::string executable_directory() {
  std::error_code error;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", error);
  return error ? std::string(".") : self.parent_path().string();
}

// OpenMP threads per participant. `requested` > 0 is the user's choice; 0 means OMP_NUM_THREADS if the user set
// it (returns 0: leave it alone), else every core for every participant: they do not compute at the same time
// so much as in turn (the SEM's sweep, then the coupler's solve while the SEM waits, the DEM's share being small),
// so each may use the whole machine while the others wait, and a waiting participant's threads sleep
// (OMP_WAIT_POLICY=passive, set for the participants' processes) instead of spinning on cores the others need.
// Splitting the cores evenly instead gave the SEM, which holds nearly all the work, half of them (docs/COUPLING.md,
// "Threads", has the measurements). The rule depends on the machine only, never on timings: the DEM's round-off
// depends on its thread count, and a run must be reproducible.
int participant_threads(int requested) {
  if (requested > 0) return requested;
  if (std::getenv("OMP_NUM_THREADS") != nullptr) return 0;
  return static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
}

CouplerSettings settings_of(const cosim::CouplingConfig& coupling) {
  CouplerSettings settings;
  settings.point_owner = coupling.point_owner;
  settings.point_receiver = coupling.point_receiver;
  settings.config_hash = coupling.config_hash;
  settings.duration = coupling.duration;
  settings.time_step = coupling.time_step;
  settings.safety_factor = coupling.safety_factor;
  settings.energy_every = coupling.energy_every;
  settings.time_step_ratio = coupling.time_step_ratio;
  settings.setup_timeout = coupling.setup_timeout;
  settings.step_timeout = coupling.step_timeout;
  settings.checkpoint_every = coupling.checkpoint_every;
  settings.checkpoint_interval = 60.0 * coupling.checkpoint_minutes;
  settings.stop_requested = &g_stop_requested;
  return settings;
}

// The participants as processes, over ZeroMQ (or the transport [coupling].url names), each with `threads`
// OpenMP threads (OMP_NUM_THREADS in its environment; 0: inherited unchanged).
CouplerResult run_multi_process(const cosim::CouplingConfig& coupling, const CouplerSettings& settings,
                                std::map<std::string, std::string> substitutions, int threads) {
  const cosim::Logger logger("coupler");
  if (threads > 0) ::setenv("OMP_NUM_THREADS", std::to_string(threads).c_str(), 1);
  ::setenv("OMP_WAIT_POLICY", "passive", 0);  // the user's own setting wins
  const std::string url =
      coupling.url == "auto" ? cosim::transport::default_url("run-" + std::to_string(::getpid())) : coupling.url;
  const cosim::transport::EndpointOptions options = cosim::coupler_endpoint_options(coupling);
  auto endpoint = cosim::transport::make_bound_endpoint(url, "coupler", options);
  logger.info("listening on " + endpoint->address() +
              (options.curve.enabled
                   ? " (CurveZMQ: " + std::to_string(options.curve.authorized.size()) + " authorized participant keys)"
                   : ""));
  substitutions["url"] = endpoint->address();

  cosim::coupler::ProcessGroup processes;
  for (const auto& participant : coupling.participants) {
    substitutions["name"] = participant.name;
    const std::string command = cosim::expand_command(participant.command, substitutions);
    logger.info("starting '" + participant.name + "': " + command);
    processes.start(participant.name, command);
  }
  // The loop runs in a worker thread; this thread watches the participants' processes, so that one that
  // dies before or during the run stops everything at once, whatever the loop is waiting for.
  CouplerResult result =
      processes.run_watched([&] { return cosim::coupler::run_coupling(*endpoint, settings); });
  endpoint->close();
  return result;
}

// `coupler keygen DIR NAME...`: the files, and the [coupling.security] table that uses them.
int keygen(const std::string& directory, const std::vector<std::string>& names) {
  for (const std::string& file : cosim::write_curve_keys(directory, names)) std::printf("wrote %s\n", file.c_str());
  std::printf(
      "\n[coupling.security]   # paths are relative to the configuration file: adjust %s if needed\n"
      "mode = \"curve\"\n"
      "coupler_public_key = \"%s/coupler.public\"\ncoupler_secret_key = \"%s/coupler.secret\"\n"
      "participant_secret_key = \"%s/{name}.secret\"\nauthorized_keys = \"%s\"\n"
      "\nThe coupler's host needs coupler.secret and every <name>.public; participant <name>'s host needs "
      "coupler.public and <name>.secret.\n",
      directory.c_str(), directory.c_str(), directory.c_str(), directory.c_str(), directory.c_str());
  return 0;
}

int run(const std::string& config_file, const std::string& output_directory, bool single_process,
        int requested_threads, bool restart) {
  const cosim::Logger logger("coupler");
  const auto document = cosim::ConfigDocument::parse_file(config_file);
  cosim::ConfigTable root = document->root();
  const cosim::CouplingConfig coupling = cosim::parse_coupling(root.table("coupling"), *document);
  // Every other top-level table must be a participant's section: a typo must not be ignored.
  for (const std::string& key : root.keys()) {
    bool known = key == "coupling";
    for (const auto& participant : coupling.participants) known = known || key == participant.name;
    if (!known) throw root.error(key, "unknown top-level table: expected [coupling] or a participant's section");
  }
  cosim::make_directory(output_directory);
  const std::map<std::string, std::string> substitutions{
      {"bin", executable_directory()}, {"config", config_file}, {"output", output_directory}};
  CouplerSettings settings = settings_of(coupling);
  settings.checkpoint_directory = output_directory + "/checkpoint";
  if (restart) {
    const std::string file = cosim::coupler::coupler_checkpoint_file(settings.checkpoint_directory);
    if (!std::filesystem::exists(file)) {
      throw cosim::Error("--restart " + output_directory + ": no committed checkpoint (" + file +
                         " does not exist): nothing to resume");
    }
    settings.restart = cosim::StateArchive::read(file);
    if (settings.restart->text("config_hash") != coupling.config_hash) {  // before starting anyone
      throw cosim::Error(file + ": the checkpoint was written with a configuration whose hash is " +
                         settings.restart->text("config_hash") + "; " + config_file + "'s is " + coupling.config_hash +
                         ": a run can only be resumed with the configuration it started with");
    }
  }
  install_stop_handlers();
  const int threads = participant_threads(requested_threads);
  logger.info(threads > 0 ? "OpenMP threads per participant: " + std::to_string(threads)
                          : std::string("OpenMP threads per participant: OMP_NUM_THREADS=") + std::getenv("OMP_NUM_THREADS"));
  const CouplerResult result = single_process
                                   ? cosim::coupler::run_single_process(coupling, settings, substitutions, threads)
                                   : run_multi_process(coupling, settings, substitutions, threads);
  cosim::write_time_series(output_directory, "energy", result.energy,
                           {{"program", single_process ? "coupler (single process)" : "coupler"},
                            {"configuration", document->text()},
                            {"configuration_file", config_file},
                            {"time_step_s", cosim::format_number(result.time_step)},
                            {"max_interface_drift_m", cosim::format_number(result.max_drift)}});
  logger.info("wrote " + output_directory + "/energy.h5 and energy.csv");
  if (result.stopped) {
    std::fprintf(stderr,
                 "coupler: stopped by signal %d after time level %lld of %lld; checkpoint of level %lld in "
                 "%s/checkpoint; resume with: coupler run --restart %s %s\n",
                 g_stop_signal.load(), static_cast<long long>(result.last_level),
                 static_cast<long long>(result.n_steps), static_cast<long long>(result.last_checkpoint),
                 output_directory.c_str(), output_directory.c_str(),
                 config_file.c_str());
    return 128 + g_stop_signal.load();
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    CLI::App app{"DEM-SEM coupler: solves the condensed multiplier system H Lambda = S each step (CHOLMOD) for\n"
                 "the participants of a coupled configuration."};
    app.require_subcommand(1);
    CLI::App* run_command = app.add_subcommand(
        "run", "start the participants named in [coupling.participants] and run the coupled problem");
    std::string config_file;
    std::string output_directory = "results/coupled";
    bool quiet = false;
    run_command->add_option("CONFIG", config_file, "coupled TOML configuration ([coupling] and one section per participant)")
        ->required();
    run_command->add_option("-o,--output", output_directory, "output directory (created if needed)")
        ->capture_default_str();
    run_command->add_flag("-q,--quiet", quiet, "print warnings and errors only");
    int threads = 0;
    run_command->add_option("--threads", threads,
                            "OpenMP threads of each participant (0: OMP_NUM_THREADS if set, else all the cores\n"
                            "for each: the participants mostly compute in turn, and a waiting participant's\n"
                            "threads sleep: OMP_WAIT_POLICY=passive unless set); a participant's own --threads\n"
                            "wins")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    std::string restart_directory;
    run_command->add_option("--restart", restart_directory,
                            "resume the run whose output directory DIR holds a committed checkpoint (DIR/checkpoint/);\n"
                            "the outputs go to DIR again, complete from t = 0")
        ->excludes("--output");
    bool single_process = false;
    run_command->add_flag("--single-process", single_process,
                          "run the participants' solvers (sem_solver, dem_solver) in threads of this process over\n"
                          "the in-process transport instead of as separate processes; same command lines, same\n"
                          "outputs, same numbers");
    CLI::App* keygen_command = app.add_subcommand(
        "keygen",
        "write CurveZMQ key pairs (Z85 text; .secret files mode 0600) for the coupler and the named\n"
        "participants, for [coupling.security] mode = \"curve\"");
    std::string key_directory;
    std::vector<std::string> key_names;
    keygen_command->add_option("DIR", key_directory, "directory for the key files (created if needed)")->required();
    keygen_command->add_option("NAME", key_names, "the participants' names ([coupling.participants])")->required();
    CLI11_PARSE(app, argc, argv);
    if (keygen_command->parsed()) return keygen(key_directory, key_names);
    if (quiet) cosim::set_log_level(cosim::LogLevel::warning);
    const bool restart = !restart_directory.empty();
    return run(config_file, restart ? restart_directory : output_directory, single_process, threads, restart);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "coupler: error: %s\n", error.what());
    return 1;
  }
}
