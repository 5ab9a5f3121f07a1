// `coupler run` as a user runs it: real processes (coupler, sem_solver, a stand-in participant), ZeroMQ ipc.
// A normal run, a participant that crashes and one that stops answering: the run must stop within seconds,
// name the participant, exit non-zero and leave no process behind.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace {

struct RunOutcome {
  int exit_code = -1;
  double seconds = 0.0;
  std::string output;
  std::string directory;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

RunOutcome coupler_run(const std::string& name, const std::string& masses_extra) {
  const std::string bin = std::string(COSIM_BINARY_DIR) + "/bin/";  // participants: {bin} = the coupler's own
  RunOutcome outcome;
  outcome.directory = std::string(COSIM_BINARY_DIR) + "/test_coupler_run/" + name;
  std::system(("rm -rf " + outcome.directory + " && mkdir -p " + outcome.directory).c_str());
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/sem_point_masses.toml");
  auto replace = [&](const std::string& from, const std::string& to) {
    for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
      text.replace(at, from.size(), to);
    }
  };
  replace("@MASSES_EXTRA@", masses_extra);
  const std::string config = outcome.directory + "/" + name + ".toml";
  std::ofstream(config) << text;
  const std::string log = outcome.directory + "/coupler.log";
  // `timeout` bounds the test even if the coupler misbehaved.
  const std::string command = "timeout 120 " + bin + "coupler run " + config + " --output " + outcome.directory +
                              "/out > " + log + " 2>&1";
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  outcome.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  outcome.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  outcome.output = read_file(log);
  return outcome;
}

// Processes whose command line mentions this run's directory (pgrep -f). The pattern's first character is
// bracketed so that the shell running pgrep, whose command line holds the pattern, does not match it.
int leftover_processes(const RunOutcome& outcome) {
  const std::string pattern = "[" + outcome.directory.substr(0, 1) + "]" + outcome.directory.substr(1) + "/";
  const std::string command = "pgrep -f '" + pattern + "' | wc -l";
  FILE* pipe = popen(command.c_str(), "r");
  int count = 0;
  if (pipe != nullptr) {
    if (std::fscanf(pipe, "%d", &count) != 1) count = -1;
    pclose(pipe);
  }
  return count;
}

}  // namespace

TEST_CASE("coupler run: SEM and a stand-in participant as separate processes", "[integration][coupler]") {
  const RunOutcome run = coupler_run("normal", "");
  std::printf("normal run: exit %d after %.2f s\n", run.exit_code, run.seconds);
  if (run.exit_code != 0) std::printf("%s\n", run.output.c_str());
  REQUIRE(run.exit_code == 0);
  // The coupler's energy record ends with the drift column: it must stay at round-off.
  std::ifstream csv(run.directory + "/out/energy.csv");
  std::string header, line, last;
  std::getline(csv, header);
  CHECK(header.substr(header.rfind(',') + 1) == "drift");
  double max_drift = 0.0;
  while (std::getline(csv, line)) {
    max_drift = std::max(max_drift, std::stod(line.substr(line.rfind(',') + 1)));
    last = line;
  }
  std::printf("max interface drift over the run %.3e m\n", max_drift);
  CHECK(max_drift < 1e-17);  // displacements ~1e-8 m: round-off
  std::ifstream seismograms(run.directory + "/out/sem/receivers/r150.csv");
  CHECK(seismograms.good());
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: a participant that crashes stops the run and is named", "[integration][coupler]") {
  const RunOutcome run = coupler_run("crash", "--crash-at 100");
  std::printf("crash at level 100: exit %d after %.2f s\n%s", run.exit_code, run.seconds, run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("'masses'") != std::string::npos);
  CHECK(run.seconds < 10.0);
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: a participant that stops answering stops the run and is named", "[integration][coupler]") {
  const RunOutcome run = coupler_run("freeze", "--freeze-at 100");
  std::printf("frozen (SIGSTOP) at level 100: exit %d after %.2f s\n%s", run.exit_code, run.seconds,
              run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("lost its connection to 'masses'") != std::string::npos);
  CHECK(run.seconds < 10.0);  // heartbeat timeout 0.8 s
  CHECK(leftover_processes(run) == 0);
}
