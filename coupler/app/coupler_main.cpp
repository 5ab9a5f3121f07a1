// coupler: runs a coupled DEM–SEM problem (DESIGN §2; seed §3.2).
//
// `coupler run CONFIG` binds the coupler's endpoint, starts the participants named in [coupling.participants]
// (each a command line: swapping a solver means changing one line), and runs the coupling loop: H = Σ H_i
// factorised once with CHOLMOD, then one H Λ = Σ C_i ã_i solve per time level, Λ broadcast to everyone.
// It writes DIR/energy.h5 and DIR/energy.csv (each model's energies, the total, the balance and the interface
// drift |C1 U1 + C2 U2|) and returns non-zero if anything failed. A participant that crashes, exits or stops
// answering stops the whole run within seconds with a message naming it; no process is left behind.
//
//   build/bin/coupler run configs/lamb_coupled.toml --output results/lamb_coupled

#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

#include "cosim/common/config.hpp"
#include "cosim/common/coupling_config.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/output.hpp"
#include "cosim/common/transport.hpp"
#include "cosim/coupler/coupling_loop.hpp"
#include "cosim/coupler/process_group.hpp"

namespace {

std::string substitute(std::string text, const std::map<std::string, std::string>& values) {
  for (const auto& [key, value] : values) {
    const std::string pattern = "{" + key + "}";
    for (std::size_t at = text.find(pattern); at != std::string::npos; at = text.find(pattern, at + value.size())) {
      text.replace(at, pattern.size(), value);
    }
  }
  return text;
}

// The directory of this executable ({bin} in participant command lines): the project's other executables
// are built beside it.
std::string executable_directory() {
  std::error_code error;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", error);
  return error ? std::string(".") : self.parent_path().string();
}

int run(const std::string& config_file, const std::string& output_directory) {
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

  const std::string url =
      coupling.url == "auto" ? cosim::transport::default_url("run-" + std::to_string(::getpid())) : coupling.url;
  auto endpoint = cosim::transport::make_bound_endpoint(url);
  logger.info("listening on " + endpoint->address());
  cosim::make_directory(output_directory);

  cosim::coupler::ProcessGroup processes;
  for (const auto& participant : coupling.participants) {
    const std::string command = substitute(participant.command, {{"bin", executable_directory()},
                                                                 {"config", config_file},
                                                                 {"url", endpoint->address()},
                                                                 {"output", output_directory},
                                                                 {"name", participant.name}});
    logger.info("starting '" + participant.name + "': " + command);
    processes.start(participant.name, command);
  }

  cosim::coupler::CouplerSettings settings;
  settings.point_owner = coupling.point_owner;
  settings.point_receiver = coupling.point_receiver;
  settings.config_hash = coupling.config_hash;
  settings.duration = coupling.duration;
  settings.time_step = coupling.time_step;
  settings.safety_factor = coupling.safety_factor;
  settings.energy_every = coupling.energy_every;
  settings.setup_timeout = coupling.setup_timeout;
  settings.step_timeout = coupling.step_timeout;

  // The loop runs in a worker thread; this thread watches the participants' processes, so that one that
  // dies before or during the run stops everything at once, whatever the loop is waiting for.
  const auto outcome = processes.run_watched([&] { return cosim::coupler::run_coupling(*endpoint, settings); });
  endpoint->close();
  const cosim::coupler::CouplerResult& result = outcome;
  cosim::write_time_series(output_directory, "energy", result.energy,
                           {{"program", "coupler"},
                            {"configuration", document->text()},
                            {"configuration_file", config_file},
                            {"time_step_s", cosim::format_number(result.time_step)},
                            {"max_interface_drift_m", cosim::format_number(result.max_drift)}});
  logger.info("wrote " + output_directory + "/energy.h5 and energy.csv");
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
    CLI11_PARSE(app, argc, argv);
    if (quiet) cosim::set_log_level(cosim::LogLevel::warning);
    return run(config_file, output_directory);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "coupler: error: %s\n", error.what());
    return 1;
  }
}
