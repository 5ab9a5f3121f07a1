#include "single_process.hpp"

#ifdef COSIM_HAVE_OPENMP
#include <omp.h>
#endif

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <future>
#include <memory>
#include <sstream>
#include <thread>

#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/runtime/transport.hpp"
#include "cosim/dem/dem_cli.hpp"
#include "cosim/sem/sem_cli.hpp"

namespace cosim::coupler {

const std::vector<BuiltinSolver>& builtin_solvers() {
  static const std::vector<BuiltinSolver> solvers{{"sem_solver", &sem::sem_solver_main},
                                                  {"dem_solver", &dem::dem_solver_main}};
  return solvers;
}

namespace {

SolverMain find_solver(const std::string& program) {
  for (const auto& solver : builtin_solvers()) {
    if (solver.program == program) return solver.main;
  }
  return nullptr;
}

std::string builtin_names() {
  std::string names;
  for (const auto& solver : builtin_solvers()) names += (names.empty() ? "" : ", ") + solver.program;
  return names;
}

// One participant's solver, running its command line in a thread.
struct ParticipantThread {
  std::string name;
  std::vector<std::string> arguments;
  SolverMain main = nullptr;
  std::atomic<bool> finished{false};
  std::atomic<int> status{0};
  std::thread thread;

  void start(int threads) {
    thread = std::thread([this, threads] {
#ifdef COSIM_HAVE_OPENMP
      if (threads > 0) omp_set_num_threads(threads);  // this thread's own OpenMP setting, as a process's would be
#else
      (void)threads;
#endif
      std::vector<const char*> argv;
      argv.reserve(arguments.size());
      for (const auto& argument : arguments) argv.push_back(argument.c_str());
      int result = 1;
      try {
        result = main(static_cast<int>(argv.size()), argv.data());
      } catch (...) {  // the solvers' entry points catch everything; this is the last line of defence
        result = 1;
      }
      status = result;
      finished = true;
    });
  }
};

std::string describe(const ParticipantThread& participant) {
  return "participant '" + participant.name + "' (" + participant.arguments.front() + ", in process) ended with " +
         "status " + std::to_string(participant.status.load());
}

// Gives `participants` up to `grace` to finish, joins those that did; if one has not, reports `reason` and
// leaves the process (a thread blocked in a solver cannot be stopped from outside).
void join_or_exit(std::vector<std::unique_ptr<ParticipantThread>>& participants, std::chrono::milliseconds grace,
                  const std::string& reason) {
  const auto deadline = std::chrono::steady_clock::now() + grace;
  for (auto& participant : participants) {
    while (!participant->finished && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (!participant->finished) {
      std::fprintf(stderr, "coupler: error: %s; participant '%s' did not stop within %.1f s\n", reason.c_str(),
                   participant->name.c_str(), std::chrono::duration<double>(grace).count());
      std::fflush(nullptr);
      std::_Exit(1);
    }
    participant->thread.join();
  }
}

}  // namespace

std::vector<std::string> in_process_arguments(const std::string& participant, const std::string& command) {
  const std::string shell_syntax = "'\"\\$`;&|<>()*?[]#~";
  if (const auto at = command.find_first_of(shell_syntax); at != std::string::npos) {
    throw Error("participant '" + participant + "': command line '" + command + "' contains '" + command[at] +
                "': --single-process runs a built-in solver's command line itself, split at blanks, without a "
                "shell (no quotes, variables or redirections)");
  }
  std::vector<std::string> arguments;
  std::istringstream words(command);
  for (std::string word; words >> word;) arguments.push_back(word);
  if (arguments.empty()) throw Error("participant '" + participant + "': empty command line");
  const std::string program = std::filesystem::path(arguments.front()).filename().string();
  if (find_solver(program) == nullptr) {
    throw Error("participant '" + participant + "' runs '" + arguments.front() + "', which is not a built-in solver (" +
                builtin_names() + "): --single-process cannot host it; run without --single-process");
  }
  arguments.front() = program;
  return arguments;
}

CouplerResult run_single_process(const CouplingConfig& coupling, const CouplerSettings& settings,
                                 std::map<std::string, std::string> substitutions, int threads) {
  const Logger logger("coupler");
  const std::string url = "inproc-hub://single-process";
  substitutions["url"] = url;
  std::vector<std::unique_ptr<ParticipantThread>> participants;
  for (const auto& command : coupling.participants) {  // every command line checked before anything starts
    substitutions["name"] = command.name;
    auto participant = std::make_unique<ParticipantThread>();
    participant->name = command.name;
    participant->arguments = in_process_arguments(command.name, expand_command(command.command, substitutions));
    participant->main = find_solver(participant->arguments.front());
    participants.push_back(std::move(participant));
  }

  auto endpoint = transport::make_bound_endpoint(url);
  logger.info("single process: the participants run in threads, over " + endpoint->address());
  for (auto& participant : participants) {
    std::string line;
    for (const auto& argument : participant->arguments) line += (line.empty() ? "" : " ") + argument;
    logger.info("starting '" + participant->name + "' in process: " + line);
    participant->start(threads);
  }

  std::packaged_task<CouplerResult()> task([&] { return run_coupling(*endpoint, settings); });
  std::future<CouplerResult> outcome = task.get_future();
  std::thread coupler_thread(std::move(task));
  // A participant that ends while the loop still runs has failed (or printed --help): if it could not tell the
  // coupler (it failed before connecting), the loop would wait for its setup timeout. Give the loop a moment
  // to hear an Abort, then stop, as the multi-process launcher does for a process that exits.
  constexpr std::chrono::milliseconds grace{3000};
  std::chrono::steady_clock::time_point first_ended{};
  while (outcome.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
    for (const auto& participant : participants) {
      if (!participant->finished) continue;
      const auto now = std::chrono::steady_clock::now();
      if (first_ended == std::chrono::steady_clock::time_point{}) first_ended = now;
      if (now - first_ended > grace) {
        std::fprintf(stderr, "coupler: error: %s before the coupled run finished\n", describe(*participant).c_str());
        std::fflush(nullptr);
        std::_Exit(1);
      }
    }
  }
  coupler_thread.join();
  try {
    CouplerResult result = outcome.get();
    endpoint->close();
    join_or_exit(participants, std::chrono::milliseconds(60000), "the coupled run finished");
    for (const auto& participant : participants) {
      if (participant->status != 0) throw Error(describe(*participant) + " after the coupled run");
    }
    return result;
  } catch (const std::exception& error) {
    endpoint->close();  // participants still waiting for the coupler see it gone
    join_or_exit(participants, grace, error.what());
    std::string detail;
    for (const auto& participant : participants) {
      if (participant->status != 0) detail += "; " + describe(*participant);
    }
    throw Error(std::string(error.what()) + detail);
  }
}

}  // namespace cosim::coupler
