// `coupler run` as a user runs it: real processes (coupler, sem_solver, a stand-in participant), ZeroMQ ipc.
// A normal run, a participant that crashes and one that stops answering: the run must stop within seconds,
// name the participant, exit non-zero and leave no process behind.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <thread>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <map>
#include <vector>

#include "cosim/common/output.hpp"
#include "../support/results_record.hpp"
#include "../support/run_program.hpp"

namespace {

// Records a number of these runs for docs/RESULTS.md: a count of values that differ between two runs (shown as it
// is) or, in metres, an interface drift (at round-off: shown as meeting its bound).
void record_run_number(const std::string& key, double value, const cosim::testing::Target& target,
                       const std::string& description, cosim::testing::Unit unit = cosim::testing::Unit::count) {
  cosim::testing::record_result(key, value, target, unit, description,
                                unit == cosim::testing::Unit::count ? cosim::testing::Shown::value
                                                                    : cosim::testing::Shown::round_off);
}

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

void replace_all(std::string& text, const std::string& from, const std::string& to) {
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
}

// Writes `config_text` to BINARY_DIR/test_coupler_run/NAME/NAME.toml and runs `coupler run FILE --output
// DIR/out EXTRA` there, capturing what it prints.
// `setup`, if given, is a shell command run in DIR before the coupler (e.g. writing keys).
RunOutcome run_coupler_on(const std::string& name, const std::string& config_text, const std::string& extra,
                          const std::string& setup = "") {
  const std::string bin = std::string(COSIM_BINARY_DIR) + "/bin/";  // participants: {bin} = the coupler's own
  RunOutcome outcome;
  outcome.directory = std::string(COSIM_BINARY_DIR) + "/test_coupler_run/" + name;
  std::system(("rm -rf " + outcome.directory + " && mkdir -p " + outcome.directory).c_str());
  if (!setup.empty()) {
    const std::string command = "cd " + outcome.directory + " && " + setup;
    if (std::system(command.c_str()) != 0) outcome.output = "setup failed: " + command + "\n";
  }
  const std::string config = outcome.directory + "/" + name + ".toml";
  std::ofstream(config) << config_text;
  const std::string log = outcome.directory + "/coupler.log";
  // `timeout` bounds the test even if the coupler misbehaved.
  const std::string command = "timeout 120 " + bin + "coupler run " + config + " --output " + outcome.directory +
                              "/out " + extra + " > " + log + " 2>&1";
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  outcome.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  outcome.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  outcome.output += read_file(log);
  return outcome;
}

// The SEM and the stand-in participant (tests/coupler/sem_point_masses.toml), `masses_extra` added to the
// stand-in's command line.
RunOutcome coupler_run(const std::string& name, const std::string& masses_extra) {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/sem_point_masses.toml");
  replace_all(text, "@MASSES_EXTRA@", masses_extra);
  return run_coupler_on(name, text, "");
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
  // The coupler's energy record ends with the drift columns, of displacement and of velocity: they must stay at
  // round-off.
  std::ifstream csv(run.directory + "/out/energy.csv");
  std::string header, line, last;
  std::getline(csv, header);
  CHECK(header.substr(header.rfind(',') + 1) == "velocity_drift");
  const std::string before = header.substr(0, header.rfind(','));
  CHECK(before.substr(before.rfind(',') + 1) == "drift");
  double max_drift = 0.0, max_velocity_drift = 0.0;
  while (std::getline(csv, line)) {
    const std::size_t last_comma = line.rfind(',');
    const std::size_t drift_comma = line.rfind(',', last_comma - 1);
    max_drift = std::max(max_drift, std::stod(line.substr(drift_comma + 1, last_comma - drift_comma - 1)));
    max_velocity_drift = std::max(max_velocity_drift, std::strtod(line.substr(last_comma + 1).c_str(), nullptr));
    last = line;
  }
  std::printf("max interface drift over the run %.3e m, of the velocities %.3e m/s\n", max_drift, max_velocity_drift);
  CHECK(max_velocity_drift < 1e-14);  // velocities ~1e-6 m/s: round-off
  record_run_number("coupling_run.sem_point_masses.drift", max_drift, cosim::testing::below(1e-17),
                           "`coupler run`, SEM + point masses as processes: max interface drift (m)",
                           cosim::testing::Unit::metre);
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
  CHECK(run.seconds < 5.0);
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: a participant that stops answering stops the run and is named", "[integration][coupler]") {
  const RunOutcome run = coupler_run("freeze", "--freeze-at 100");
  std::printf("frozen (SIGSTOP) at level 100: exit %d after %.2f s\n%s", run.exit_code, run.seconds,
              run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("lost its connection to 'masses'") != std::string::npos);
  CHECK(run.seconds < 5.0);  // heartbeat timeout 0.8 s
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: the heartbeat of the configuration detects a frozen participant and names its address",
          "[integration][coupler]") {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/sem_point_masses.toml");
  replace_all(text, "@MASSES_EXTRA@", "--freeze-at 100");
  replace_all(text, "step_timeout = 5.0\n", "step_timeout = 5.0\nheartbeat_interval = 0.1\nheartbeat_timeout = 0.6\n");
  const RunOutcome run = run_coupler_on("freeze_heartbeat", text, "");
  std::printf("frozen (SIGSTOP) at level 100, heartbeat 0.1 s / 0.6 s: exit %d after %.2f s\n%s", run.exit_code,
              run.seconds, run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("lost its connection to 'masses' at ipc:///tmp/cosim-run-") != std::string::npos);
  CHECK(run.output.find("no heartbeat for 600 ms") != std::string::npos);
  CHECK(run.seconds < 5.0);
  CHECK(leftover_processes(run) == 0);
}

namespace {

// The SEM and the stand-in participant over tcp://127.0.0.1 with CurveZMQ, keys written by `coupler keygen keys
// sem masses` in the run's directory; `spoil` (a shell command run there afterwards) may replace a key.
RunOutcome curve_run(const std::string& name, const std::string& spoil) {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/sem_point_masses.toml");
  replace_all(text, "@MASSES_EXTRA@", "");
  replace_all(text, "url = \"auto\"", "url = \"tcp://127.0.0.1:*\"");
  text +=
      "\n[coupling.security]\nmode = \"curve\"\ncoupler_public_key = \"keys/coupler.public\"\n"
      "coupler_secret_key = \"keys/coupler.secret\"\nparticipant_secret_key = \"keys/{name}.secret\"\n"
      "authorized_keys = \"keys\"\n";
  const std::string keygen = std::string(COSIM_BINARY_DIR) + "/bin/coupler keygen keys sem masses > keygen.log";
  return run_coupler_on(name, text, "", spoil.empty() ? keygen : keygen + " && " + spoil);
}

}  // namespace

TEST_CASE("coupler run over tcp with CurveZMQ: keys from `coupler keygen`, the run succeeds",
          "[integration][coupler]") {
  const RunOutcome run = curve_run("curve", "");
  std::printf("CurveZMQ run over tcp://127.0.0.1: exit %d after %.2f s\n", run.exit_code, run.seconds);
  if (run.exit_code != 0) std::printf("%s\n", run.output.c_str());
  REQUIRE(run.exit_code == 0);
  CHECK(run.output.find("listening on tcp://127.0.0.1:") != std::string::npos);
  CHECK(run.output.find("CurveZMQ: 2 authorized participant keys") != std::string::npos);
  CHECK(run.output.find("authenticated the CURVE key of 'masses'") != std::string::npos);
  CHECK(run.output.find("authenticated the CURVE key of 'sem'") != std::string::npos);
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run over tcp with CurveZMQ: a participant with a wrong key is refused, the refusal logged",
          "[integration][coupler]") {
  // masses gets a key pair the coupler does not know.
  const RunOutcome run = curve_run("curve_wrong_key", "mkdir other && " + std::string(COSIM_BINARY_DIR) +
                                                          "/bin/coupler keygen other masses > /dev/null && cp "
                                                          "other/masses.secret keys/masses.secret");
  std::printf("CurveZMQ run, masses with an unknown key: exit %d after %.2f s\n%s", run.exit_code, run.seconds,
              run.output.c_str());
  std::string wrong_key;
  std::ifstream key_file(run.directory + "/other/masses.public");
  for (std::string line; std::getline(key_file, line);) {
    if (!line.empty() && line[0] != '#') wrong_key = line;
  }
  REQUIRE(wrong_key.size() == 40);
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("refused a connection from 127.0.0.1: its CURVE public key '" + wrong_key + "'") !=
        std::string::npos);
  CHECK(run.output.find("'masses' was refused by the coupler at tcp://127.0.0.1:") != std::string::npos);
  CHECK(run.output.find("authenticated the CURVE key of 'masses'") == std::string::npos);
  CHECK(run.seconds < 10.0);
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: a missing key file is a configuration error before anything starts", "[integration][coupler]") {
  const RunOutcome run = curve_run("curve_missing_key", "rm keys/masses.public");
  std::printf("CurveZMQ run without masses.public: exit %d after %.2f s\n%s", run.exit_code, run.seconds,
              run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("keys/masses.public") != std::string::npos);
  CHECK(run.output.find("authorized_keys, participant 'masses'") != std::string::npos);
  CHECK(run.output.find("starting 'sem'") == std::string::npos);
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: a participant of another schema version is refused and named", "[integration][coupler]") {
  const RunOutcome run = coupler_run("schema", "--envelope-version 99");
  std::printf("Hello of schema version 99: exit %d after %.2f s\n%s", run.exit_code, run.seconds, run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("speaks version 99") != std::string::npos);
  CHECK(run.output.find("'masses'") != std::string::npos);
  CHECK(run.seconds < 5.0);
  CHECK(leftover_processes(run) == 0);
}

TEST_CASE("coupler run: a malformed message stops the run and names its sender", "[integration][coupler]") {
  const RunOutcome run = coupler_run("malformed", "--malformed-hello");
  std::printf("malformed Hello: exit %d after %.2f s\n%s", run.exit_code, run.seconds, run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("malformed") != std::string::npos);
  CHECK(run.output.find("'masses'") != std::string::npos);
  CHECK(run.seconds < 5.0);
  CHECK(leftover_processes(run) == 0);
}

namespace {

// The columns of an energy record (DIR/energy.csv, or a participant's DIR/<name>/energy.csv) into `record`,
// each named `prefix` + its header.
void read_energy_csv(const std::string& file, const std::string& prefix,
                     std::map<std::string, std::vector<double>>& record) {
  std::ifstream csv(file);
  REQUIRE(csv.good());
  std::string header, line;
  std::getline(csv, header);
  std::vector<std::string> names;
  std::stringstream header_fields(header);
  for (std::string name; std::getline(header_fields, name, ',');) names.push_back(prefix + name);
  while (std::getline(csv, line)) {
    std::stringstream fields(line);
    std::size_t column = 0;
    // strtod, not stod: a wave front's first samples can be subnormal (~1e-321), which stod refuses.
    for (std::string value; std::getline(fields, value, ','); ++column) {
      record[names.at(column)].push_back(std::strtod(value.c_str(), nullptr));
    }
  }
}

// Every receiver of the run in DIR/out/<participant>/seismograms.h5, the coupler's energy record and each
// participant's own (DIR/out/<participant>/energy.csv: the same time loop writes it standalone and coupled).
std::map<std::string, std::vector<double>> run_record(const RunOutcome& run) {
  std::map<std::string, std::vector<double>> record;
  for (const auto& [participant, receivers] :
       std::vector<std::pair<std::string, std::vector<std::string>>>{{"sem", {"x100", "x600"}}, {"dem", {"x300"}}}) {
    for (const auto& receiver : receivers) {
      const auto seismogram = cosim::read_seismogram(run.directory + "/out/" + participant + "/seismograms.h5", receiver);
      record[participant + "." + receiver + ".ux"] = seismogram.ux;
      record[participant + "." + receiver + ".uz"] = seismogram.uz;
    }
    read_energy_csv(run.directory + "/out/" + participant + "/energy.csv", "energy." + participant + ".", record);
  }
  read_energy_csv(run.directory + "/out/energy.csv", "energy.", record);
  return record;
}

struct RecordComparison {
  std::size_t differing_values = 0;  ///< values not bitwise equal (a length mismatch counts every value)
  double max_difference = 0.0;       ///< max |difference| of the displacements, m
  double max_displacement = 0.0;     ///< max |u| of the expected run's seismograms, m
};

// Compares two runs' records (run_record) value by value.
RecordComparison compare_runs(const RunOutcome& expected_run, const RunOutcome& actual_run) {
  const auto expected = run_record(expected_run);
  const auto actual = run_record(actual_run);
  REQUIRE(actual.size() == expected.size());
  RecordComparison comparison;
  for (const auto& [name, values] : expected) {
    const auto& other = actual.at(name);
    if (other.size() != values.size()) {
      std::printf("  %s: %zu values, expected %zu\n", name.c_str(), other.size(), values.size());
      comparison.differing_values += std::max(other.size(), values.size());
      continue;
    }
    const bool displacement = name.rfind("energy.", 0) != 0;
    for (std::size_t k = 0; k < values.size(); ++k) {
      if (values[k] != other[k]) ++comparison.differing_values;
      if (displacement) {
        comparison.max_displacement = std::max(comparison.max_displacement, std::abs(values[k]));
        comparison.max_difference = std::max(comparison.max_difference, std::abs(values[k] - other[k]));
      }
    }
  }
  return comparison;
}

}  // namespace

TEST_CASE("coupler run --single-process: the same numbers as the multi-process run", "[integration][coupler]") {
  const std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/lamb_coupled_tiny.toml");
  const RunOutcome multi = run_coupler_on("tiny_multi", text, "--quiet");
  const RunOutcome single = run_coupler_on("tiny_single", text, "--quiet --single-process");
  std::printf("tiny coupled Lamb: multi-process exit %d in %.2f s, single-process exit %d in %.2f s\n",
              multi.exit_code, multi.seconds, single.exit_code, single.seconds);
  if (multi.exit_code != 0 || single.exit_code != 0) std::printf("%s\n%s\n", multi.output.c_str(), single.output.c_str());
  REQUIRE(multi.exit_code == 0);
  REQUIRE(single.exit_code == 0);
  const RecordComparison c = compare_runs(multi, single);
  std::printf("single vs multi-process: max |difference| %.3e m of max |u| %.3e m; %zu of the values differ at all "
              "(seismograms and energy record)\n", c.max_difference, c.max_displacement, c.differing_values);
  record_run_number("coupling_run.single_vs_multi_process.differing_values",
                           static_cast<double>(c.differing_values), cosim::testing::equal_to(0.0),
                           "tiny coupled Lamb, `--single-process` against processes: values not bit for bit equal "
                           "(seismograms, energy records)");
  CHECK(c.max_displacement > 0.0);
  CHECK(c.max_difference <= 1e-12 * c.max_displacement);  // the issue's bound; the aim, met today, is bit for bit:
  CHECK(c.differing_values == 0);
  CHECK(leftover_processes(multi) == 0);

  // Each participant's own energy record: the interface forces −C_iᵀΛ do equal and opposite work (their sum is
  // Λ·(C1 ΔU1 + C2 ΔU2) summed over the steps, i.e. the drift: round-off), and each balance, which subtracts
  // its multiplier work, closes to the central-difference error O(dt²) (the SEM's standalone bound: 2e-3 of the
  // source work).
  const auto record = run_record(multi);
  const auto& sem_work = record.at("energy.sem.multiplier_work");
  const auto& dem_work = record.at("energy.dem.multiplier_work");
  REQUIRE(sem_work.size() == dem_work.size());
  double max_work = 0.0, max_sum = 0.0, max_source = 0.0;
  for (std::size_t k = 0; k < sem_work.size(); ++k) {
    max_work = std::max({max_work, std::abs(sem_work[k]), std::abs(dem_work[k])});
    max_sum = std::max(max_sum, std::abs(sem_work[k] + dem_work[k]));
  }
  for (const char* model : {"sem", "dem"}) {
    for (const double w : record.at("energy." + std::string(model) + ".source_work")) max_source = std::max(max_source, std::abs(w));
  }
  std::printf("participants' energy records: max |W_sem| %.4e J/m, max |W_sem + W_dem| %.3e J/m; source work %.4e J/m\n",
              max_work, max_sum, max_source);
  CHECK(max_work > 1e-3 * max_source);  // the interface does carry energy in this run
  CHECK(max_sum <= 1e-9 * max_work);
  for (const char* model : {"sem", "dem"}) {
    double max_balance = 0.0;
    for (const double b : record.at("energy." + std::string(model) + ".balance")) max_balance = std::max(max_balance, std::abs(b));
    std::printf("  %s: max |balance| / max source work = %.3e\n", model, max_balance / max_source);
    CHECK(max_balance <= 2e-3 * max_source);
  }
}

TEST_CASE("coupler run --single-process: a failing participant stops the run and is named", "[integration][coupler]") {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/lamb_coupled_tiny.toml");
  SECTION("a configuration error in a participant's section") {
    replace_all(text, "spacing = 5.0", "spacing = -5.0");
    const RunOutcome run = run_coupler_on("single_bad_dem", text, "--single-process");
    std::printf("bad [dem] section: exit %d after %.2f s\n%s", run.exit_code, run.seconds, run.output.c_str());
    CHECK(run.exit_code == 1);
    CHECK(run.output.find("dem.packing.spacing") != std::string::npos);
    CHECK(run.output.find("participant 'dem'") != std::string::npos);
    CHECK(run.seconds < 10.0);
  }
  SECTION("a participant that is not a built-in solver") {
    replace_all(text, "{bin}/dem_solver", "{bin}/point_masses_participant");
    const RunOutcome run = run_coupler_on("single_foreign", text, "--single-process");
    std::printf("foreign participant: exit %d after %.2f s\n%s", run.exit_code, run.seconds, run.output.c_str());
    CHECK(run.exit_code == 1);
    CHECK(run.output.find("not a built-in solver") != std::string::npos);
  }
}

namespace {

// `coupler run` started in the background (fork + /bin/sh -c), so that a test can act on the run meanwhile.
struct BackgroundRun {
  pid_t pid = -1;
  std::chrono::steady_clock::time_point start;
};

BackgroundRun start_coupler(const std::string& arguments, const std::string& log) {
  const std::string command = "exec " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run " + arguments + " > " + log +
                              " 2>&1";
  BackgroundRun run;
  run.start = std::chrono::steady_clock::now();
  std::fflush(nullptr);
  run.pid = fork();
  if (run.pid == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  return run;
}

int wait_exit_code(const BackgroundRun& run) {
  int status = 0;
  waitpid(run.pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// Waits (at most 60 s) until `file` exists; false if the run ended first.
bool wait_for_file(const BackgroundRun& run, const std::string& file) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    if (std::ifstream(file).good()) return true;
    int status = 0;
    if (waitpid(run.pid, &status, WNOHANG) == run.pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

std::size_t count_differences(const RunOutcome& expected_run, const RunOutcome& actual_run) {
  return compare_runs(expected_run, actual_run).differing_values;
}

std::string restart_config_text() {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/lamb_coupled_tiny.toml");
  replace_all(text, "duration = 0.3", "duration = 0.8");
  replace_all(text, "step_timeout = 30.0", "step_timeout = 30.0\ncheckpoint_every = 150");
  // Snapshots every 100 steps: the restarted run must leave the same series, none lost, none twice.
  text += "\n[sem.snapshots]\nevery = 100\n\n[dem.snapshots]\nevery = 100\n";
  return text;
}

}  // namespace

TEST_CASE("coupler run --restart: a run killed mid-run resumes bit for bit", "[integration][coupler][restart]") {
  const std::string text = restart_config_text();
  const RunOutcome reference = run_coupler_on("restart_reference", text, "--quiet");
  REQUIRE(reference.exit_code == 0);

  // The same run, its DEM killed with SIGKILL once the second checkpoint (level 300) is committed, at whatever
  // level it has reached by then.
  RunOutcome killed;
  killed.directory = std::string(COSIM_BINARY_DIR) + "/test_coupler_run/restart_killed";
  std::system(("rm -rf " + killed.directory + " && mkdir -p " + killed.directory).c_str());
  const std::string config = killed.directory + "/restart_killed.toml";
  std::ofstream(config) << text;
  const std::string output = killed.directory + "/out";
  const BackgroundRun run = start_coupler(config + " --output " + output + " --quiet", killed.directory + "/run.log");
  REQUIRE(wait_for_file(run, output + "/dem/checkpoint/checkpoint_300.h5"));
  const std::string kill = "pkill -KILL -f '[d]em_solver " + config + "'";
  CHECK(std::system(kill.c_str()) == 0);
  const int killed_status = wait_exit_code(run);
  const std::string killed_log = read_file(killed.directory + "/run.log");
  std::printf("killed run: coupler exit %d\n%s", killed_status, killed_log.c_str());
  CHECK(killed_status == 1);
  CHECK(killed_log.find("'dem'") != std::string::npos);
  CHECK(leftover_processes(killed) == 0);

  // Resume from the last committed checkpoint, in the same directory.
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(("timeout 120 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart " +
                                  output + " " + config + " > " + killed.directory + "/restart.log 2>&1")
                                     .c_str());
  const std::string restart_log = read_file(killed.directory + "/restart.log");
  std::printf("restart: exit %d after %.2f s\n%s", WIFEXITED(status) ? WEXITSTATUS(status) : -1,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), restart_log.c_str());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  CHECK(restart_log.find("resuming after time level") != std::string::npos);
  const std::size_t differing = count_differences(reference, killed);
  std::printf("restarted vs uninterrupted run: %zu values differ (seismograms of both models and the energy record)\n",
              differing);
  record_run_number("coupling_run.restart_after_kill.differing_values", static_cast<double>(differing),
                           cosim::testing::equal_to(0.0),
                           "tiny coupled Lamb killed mid-run and resumed: values that differ from the uninterrupted run");
  CHECK(differing == 0);
  // The field snapshots (ParaView): a valid XDMF time series, the same as the uninterrupted run's.
  for (const char* model : {"sem", "dem"}) {
    const std::string file = "/out/" + std::string(model) + "/snapshots.xdmf";
    CHECK(cosim::testing::check_xdmf(killed.directory + file + " --same-as " + reference.directory + file) == 0);
  }
}

TEST_CASE("coupler run: SIGTERM checkpoints and stops, --restart finishes bit for bit, another configuration is refused",
          "[integration][coupler][restart]") {
  const std::string text = restart_config_text();
  const RunOutcome reference = run_coupler_on("signal_reference", text, "--quiet --single-process");
  REQUIRE(reference.exit_code == 0);

  RunOutcome stopped;
  stopped.directory = std::string(COSIM_BINARY_DIR) + "/test_coupler_run/signal_stopped";
  std::system(("rm -rf " + stopped.directory + " && mkdir -p " + stopped.directory).c_str());
  const std::string config = stopped.directory + "/signal_stopped.toml";
  std::ofstream(config) << text;
  const std::string output = stopped.directory + "/out";
  const BackgroundRun run = start_coupler(config + " --output " + output, stopped.directory + "/run.log");
  REQUIRE(wait_for_file(run, output + "/checkpoint/coupler.h5"));
  kill(run.pid, SIGTERM);
  const int stop_status = wait_exit_code(run);
  const double stop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - run.start).count();
  const std::string log = read_file(stopped.directory + "/run.log");
  std::printf("SIGTERM: exit %d after %.2f s\n%s", stop_status, stop_seconds, log.substr(log.rfind("coupler:")).c_str());
  CHECK(stop_status == 128 + SIGTERM);
  CHECK(log.find("resume with: coupler run --restart") != std::string::npos);
  CHECK(leftover_processes(stopped) == 0);

  // Another configuration (a different source amplitude) must not resume this run.
  std::string other = text;
  replace_all(other, "amplitude = 2.0e5", "amplitude = 3.0e5");
  const std::string other_config = stopped.directory + "/other.toml";
  std::ofstream(other_config) << other;
  const int refused = std::system(("timeout 60 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart " +
                                   output + " " + other_config + " > " + stopped.directory + "/refused.log 2>&1")
                                      .c_str());
  const std::string refused_log = read_file(stopped.directory + "/refused.log");
  std::printf("restart with another configuration: exit %d\n%s", WEXITSTATUS(refused), refused_log.c_str());
  CHECK(WEXITSTATUS(refused) == 1);
  CHECK(refused_log.find("can only be resumed with the configuration it started with") != std::string::npos);

  // The multi-process run stopped by the signal, finished in a single process: still the same numbers.
  const int status = std::system(("timeout 120 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart " +
                                  output + " " + config + " --quiet --single-process > " + stopped.directory +
                                  "/restart.log 2>&1")
                                     .c_str());
  REQUIRE(WEXITSTATUS(status) == 0);
  const std::size_t differing = count_differences(reference, stopped);
  std::printf("stopped by SIGTERM and resumed vs uninterrupted run: %zu values differ\n", differing);
  record_run_number("coupling_run.restart_after_sigterm.differing_values", static_cast<double>(differing),
                           cosim::testing::equal_to(0.0),
                           "tiny coupled Lamb stopped by SIGTERM and resumed: values that differ from the uninterrupted "
                           "run");
  CHECK(differing == 0);
  for (const char* model : {"sem", "dem"}) {
    const std::string file = "/out/" + std::string(model) + "/snapshots.xdmf";
    CHECK(cosim::testing::check_xdmf(stopped.directory + file + " --same-as " + reference.directory + file) == 0);
  }
}

TEST_CASE("each model at its own time step: --single-process the same numbers, and a run killed mid-run resumes "
          "bit for bit", "[integration][coupler][restart][multirate]") {
  // The tiny coupled Lamb with the SEM taking one step of its own every 2 levels: the checkpoints (every 150
  // levels) fall on its own steps and hold its coarse accelerations.
  std::string text = restart_config_text();
  replace_all(text, "energy_every = 10", "energy_every = 10\ntime_step_ratio = 2");
  const RunOutcome reference = run_coupler_on("multirate_reference", text, "");
  if (reference.exit_code != 0) std::printf("%s\n", reference.output.c_str());
  REQUIRE(reference.exit_code == 0);
  CHECK(reference.output.find("'sem' takes 2 levels per step of its own") != std::string::npos);
  const RunOutcome single = run_coupler_on("multirate_single", text, "--quiet --single-process");
  REQUIRE(single.exit_code == 0);
  const std::size_t single_differing = count_differences(reference, single);

  RunOutcome killed;
  killed.directory = std::string(COSIM_BINARY_DIR) + "/test_coupler_run/multirate_killed";
  std::system(("rm -rf " + killed.directory + " && mkdir -p " + killed.directory).c_str());
  const std::string config = killed.directory + "/multirate_killed.toml";
  std::ofstream(config) << text;
  const std::string output = killed.directory + "/out";
  const BackgroundRun run = start_coupler(config + " --output " + output + " --quiet", killed.directory + "/run.log");
  REQUIRE(wait_for_file(run, output + "/sem/checkpoint/checkpoint_300.h5"));
  CHECK(std::system(("pkill -KILL -f '[s]em_solver " + config + "'").c_str()) == 0);
  CHECK(wait_exit_code(run) == 1);
  CHECK(leftover_processes(killed) == 0);
  const int status = std::system(("timeout 120 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart " +
                                  output + " " + config + " > " + killed.directory + "/restart.log 2>&1")
                                     .c_str());
  const std::string restart_log = read_file(killed.directory + "/restart.log");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) std::printf("%s\n", restart_log.c_str());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  CHECK(restart_log.find("resuming after time level") != std::string::npos);
  const std::size_t restart_differing = count_differences(reference, killed);
  std::printf("each model at its own time step (ratio 2): --single-process %zu values differ; restarted after SIGKILL "
              "%zu values differ (seismograms of both models and the energy record)\n",
              single_differing, restart_differing);
  record_run_number("coupling_run.multirate.single_vs_multi_process.differing_values",
                    static_cast<double>(single_differing), cosim::testing::equal_to(0.0),
                    "tiny coupled Lamb, the SEM at 2 levels per step: `--single-process` against processes, values "
                    "not bit for bit equal");
  record_run_number("coupling_run.multirate.restart_after_kill.differing_values",
                    static_cast<double>(restart_differing), cosim::testing::equal_to(0.0),
                    "tiny coupled Lamb, the SEM at 2 levels per step, killed mid-run and resumed: values that differ "
                    "from the uninterrupted run");
  CHECK(single_differing == 0);
  CHECK(restart_differing == 0);
}

TEST_CASE("coupler run: checkpoints by wall-clock time, and checkpointing changes no number", "[integration][coupler][restart]") {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/lamb_coupled_tiny.toml");
  const RunOutcome plain = run_coupler_on("clock_plain", text, "--quiet");
  // A checkpoint every 0.001 minutes (0.06 s) of wall time, none by level count.
  replace_all(text, "step_timeout = 30.0", "step_timeout = 30.0\ncheckpoint_minutes = 0.001");
  const RunOutcome checkpointed = run_coupler_on("clock_checkpointed", text, "");
  REQUIRE(plain.exit_code == 0);
  REQUIRE(checkpointed.exit_code == 0);
  std::size_t commits = 0;
  for (std::size_t at = checkpointed.output.find("committed"); at != std::string::npos;
       at = checkpointed.output.find("committed", at + 1)) {
    ++commits;
  }
  const std::size_t differing = count_differences(plain, checkpointed);
  std::printf("checkpoints by the clock: %zu committed in a %.2f s run; %zu values differ from the run without\n",
              commits, checkpointed.seconds, differing);
  CHECK(commits >= 1);
  CHECK(std::ifstream(checkpointed.directory + "/out/checkpoint/coupler.h5").good());
  record_run_number("coupling_run.checkpointing.differing_values", static_cast<double>(differing),
                           cosim::testing::equal_to(0.0),
                           "tiny coupled Lamb with checkpoints by the clock: values that differ from the run without");
  CHECK(differing == 0);
  // Resuming a run that committed no checkpoint is a clear error.
  const std::string log = plain.directory + "/no_checkpoint.log";
  const int status = std::system(("timeout 60 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart " +
                                  plain.directory + "/out " + plain.directory + "/clock_plain.toml > " + log + " 2>&1")
                                     .c_str());
  const std::string message = read_file(log);
  std::printf("--restart without a checkpoint: exit %d: %s", WEXITSTATUS(status), message.c_str());
  CHECK(WEXITSTATUS(status) == 1);
  CHECK(message.find("no committed checkpoint") != std::string::npos);
}

namespace {

// The point-mass run's record (tests/coupler/sem_point_masses.toml): the SEM's seismogram at r150, the SEM's own
// energy record and the coupler's (which holds the masses' energies, the balance and the drift).
std::map<std::string, std::vector<double>> point_masses_record(const RunOutcome& run) {
  std::map<std::string, std::vector<double>> record;
  const auto seismogram = cosim::read_seismogram(run.directory + "/out/sem/seismograms.h5", "r150");
  record["sem.r150.ux"] = seismogram.ux;
  record["sem.r150.uz"] = seismogram.uz;
  read_energy_csv(run.directory + "/out/sem/energy.csv", "energy.sem.", record);
  read_energy_csv(run.directory + "/out/energy.csv", "energy.", record);
  return record;
}

// The configuration of the point-mass run with its `masses` participant started by `masses_command` (CONFIG and
// the options follow it), `coupling_extra` added to [coupling].
std::string point_masses_config(const std::string& masses_command, const std::string& coupling_extra = "") {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/sem_point_masses.toml");
  replace_all(text, "@MASSES_EXTRA@", "");
  replace_all(text, "{bin}/point_masses_participant", masses_command);
  replace_all(text, "step_timeout = 5.0\n", "step_timeout = 5.0\n" + coupling_extra);
  return text;
}

// The Python participant, after checking that its interpreter has what it needs: the test fails (it does not
// skip) if not.
std::string python_participant() {
  const std::string python = COSIM_TEST_PYTHON;
  const std::string probe = python + " -c 'import zmq, msgpack, tomllib' > /dev/null 2>&1";
  if (std::system(probe.c_str()) != 0) {
    FAIL(python + " cannot import zmq, msgpack and tomllib: the Python participant needs Python >= 3.11 with "
         "Debian's python3-zmq and python3-msgpack (scripts/install_deps.sh); another interpreter: cmake "
         "-DCOSIM_TEST_PYTHON=...");
  }
  return python + " " + COSIM_SOURCE_DIR + "/tests/coupler/point_masses_participant.py";
}

}  // namespace

TEST_CASE("coupler run: the point masses in Python, written from docs/PROTOCOL.md, give the C++ stand-in's numbers",
          "[integration][coupler][python]") {
  const std::string python = python_participant();
  const RunOutcome cpp = run_coupler_on("python_reference", point_masses_config("{bin}/point_masses_participant"), "");
  const RunOutcome py = run_coupler_on("python_participant", point_masses_config(python), "");
  std::printf("SEM + C++ point masses: exit %d after %.2f s; SEM + Python point masses: exit %d after %.2f s\n",
              cpp.exit_code, cpp.seconds, py.exit_code, py.seconds);
  if (cpp.exit_code != 0) std::printf("%s\n", cpp.output.c_str());
  if (py.exit_code != 0) std::printf("%s\n", py.output.c_str());
  REQUIRE(cpp.exit_code == 0);
  REQUIRE(py.exit_code == 0);
  CHECK(py.output.find("point_masses_participant.py") != std::string::npos);  // it was the Python one that ran

  // Every value of the SEM's seismogram and of both energy records, compared bitwise: the script does the C++
  // model's operations in the same order (and the stand-in is built without FMA contraction), so any
  // difference is a difference of arithmetic or of protocol, not round-off to be tolerated.
  const auto expected = point_masses_record(cpp);
  const auto actual = point_masses_record(py);
  REQUIRE(actual.size() == expected.size());
  std::size_t n_values = 0, differing = 0;
  double max_relative = 0.0;  // max |difference| / max |value| of its series
  for (const auto& [name, values] : expected) {
    const auto& other = actual.at(name);
    REQUIRE(other.size() == values.size());
    double scale = 0.0, difference = 0.0;
    for (std::size_t k = 0; k < values.size(); ++k) {
      scale = std::max(scale, std::abs(values[k]));
      difference = std::max(difference, std::abs(values[k] - other[k]));
      if (values[k] != other[k]) ++differing;
    }
    n_values += values.size();
    if (difference > 0.0) {
      std::printf("  %s: max |difference| %.3e of max |value| %.3e\n", name.c_str(), difference, scale);
      max_relative = std::max(max_relative, scale > 0.0 ? difference / scale : 1.0);
    }
  }
  std::printf("Python vs C++ point masses: %zu of %zu values differ (seismogram, SEM and coupler energy records); "
              "max relative difference %.3e\n", differing, n_values, max_relative);
  record_run_number("coupling_run.python_point_masses.differing_values", static_cast<double>(differing),
                           cosim::testing::equal_to(0.0),
                           "SEM + the Python point masses against the C++ ones: values not bit for bit equal");
  CHECK(differing == 0);
  CHECK(max_relative <= 1e-12);  // what a difference of one rounding somewhere would give; implied by the above

  // The run did something (the pushed mass moved, the SEM was shaken) and the two models stayed glued.
  double max_uz = 0.0, max_kinetic = 0.0, max_drift = 0.0;
  for (const double u : actual.at("sem.r150.uz")) max_uz = std::max(max_uz, std::abs(u));
  for (const double e : actual.at("energy.masses.kinetic")) max_kinetic = std::max(max_kinetic, e);
  for (const double d : actual.at("energy.drift")) max_drift = std::max(max_drift, d);
  std::printf("Python run: max |uz| at r150 %.3e m, max kinetic energy of the masses %.3e J/m, max interface drift "
              "%.3e m\n", max_uz, max_kinetic, max_drift);
  CHECK(max_uz > 0.0);
  CHECK(max_kinetic > 0.0);
  CHECK(max_drift < 1e-17);  // displacements ~1e-8 m: round-off
  CHECK(leftover_processes(cpp) == 0);
  CHECK(leftover_processes(py) == 0);
}

TEST_CASE("coupler run: the Python participant refuses a checkpoint it cannot write, and the run stops saying why",
          "[integration][coupler][python]") {
  const RunOutcome run =
      run_coupler_on("python_checkpoint", point_masses_config(python_participant(), "checkpoint_every = 50\n"), "");
  std::printf("Python participant asked for a checkpoint: exit %d after %.2f s\n%s", run.exit_code, run.seconds,
              run.output.c_str());
  CHECK(run.exit_code == 1);
  CHECK(run.output.find("'masses' aborted the coupling") != std::string::npos);
  CHECK(run.output.find("asks for a checkpoint of level 50, but this participant (point_masses_participant.py) "
                        "cannot write checkpoints") != std::string::npos);
  CHECK(run.seconds < 30.0);
  CHECK(leftover_processes(run) == 0);
}
