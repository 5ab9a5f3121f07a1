// Coupled runs whose participants are MPI jobs (`mpirun -np N {bin}/sem_solver ...` as a participant's command
// line; common/runtime/include/cosim/runtime/coupled_participant.hpp, docs/PROTOCOL.md "Participants on MPI
// ranks"): the coupled Lamb problem with the SEM and the DEM on two ranks each gives the serial run's seismograms
// bit for bit and its energies to round-off; one rank killed stops the whole run within 5 s, naming the
// participant; a run killed with SIGKILL resumes from its per-rank checkpoints bit for bit. Needs mpirun
// (Debian's openmpi-bin): without it these tests fail, they never skip.

#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/mpi_runs.hpp"
#include "../support/results_record.hpp"
#include "../support/run_program.hpp"

namespace fs = std::filesystem;
using cosim::testing::at_most;
using cosim::testing::equal_to;
using cosim::testing::record_result;
using cosim::testing::Shown;
using cosim::testing::Unit;

namespace {

const fs::path kDir = fs::path(COSIM_BINARY_DIR) / "test_coupled_mpi";

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// `text` with each participant's command line started by `mpirun -np N` (N = 1: as it is, one process) and,
/// if `duration` > 0, the run cut to it.
std::string with_ranks(std::string text, int sem_ranks, int dem_ranks, double duration = 0.0) {
  for (const auto& [solver, n_ranks] : {std::pair<std::string, int>{"sem_solver", sem_ranks}, {"dem_solver", dem_ranks}}) {
    if (n_ranks == 1) continue;
    const std::string program = "\"{bin}/" + solver;
    const std::size_t at = text.find(program);
    REQUIRE(at != std::string::npos);
    text.replace(at, program.size(), "\"" + cosim::testing::mpirun_command(n_ranks) + " {bin}/" + solver);
  }
  if (duration > 0.0) {
    const std::regex line(R"(\nduration = [0-9.eE+-]+)");
    REQUIRE(std::regex_search(text, line));
    text = std::regex_replace(text, line, "\nduration = " + std::to_string(duration), std::regex_constants::format_first_only);
  }
  return text;
}

/// Writes `text` to kDir/NAME.toml and runs `coupler run` on it into kDir/NAME (its log: kDir/NAME.log).
int run_coupled(const std::string& name, const std::string& text) {
  fs::create_directories(kDir);
  fs::remove_all(kDir / name);
  const fs::path config = kDir / (name + ".toml");
  std::ofstream(config) << text;
  return cosim::testing::run_command("timeout 600 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run '" +
                                         config.string() + "' --threads 1 --quiet -o '" + (kDir / name).string() + "'",
                                     (kDir / (name + ".log")).string());
}

const std::vector<std::string> kSemTerms{"kinetic", "strain", "absorbed", "source_work", "multiplier_work", "balance"};
const std::vector<std::string> kDemTerms{"kinetic", "strain", "released", "source_work", "multiplier_work", "balance"};
const std::vector<std::string> kCouplerTerms{"sem.kinetic", "sem.strain", "sem.absorbed", "sem.multiplier_work",
                                             "dem.kinetic", "dem.strain", "dem.multiplier_work", "balance",
                                             "total_mechanical"};

struct Differences {
  double seismograms = 0.0;  ///< both models' receivers, relative to each record's largest |u|
  double energies = 0.0;     ///< every energy record's terms, relative to each record's scale
};

Differences compare(const fs::path& a, const fs::path& b) {
  Differences d;
  d.seismograms = std::max(cosim::testing::seismogram_difference((a / "sem").string(), (b / "sem").string()),
                           cosim::testing::seismogram_difference((a / "dem").string(), (b / "dem").string()));
  d.energies = std::max({cosim::testing::energy_difference((a / "sem").string(), (b / "sem").string(), kSemTerms),
                         cosim::testing::energy_difference((a / "dem").string(), (b / "dem").string(), kDemTerms),
                         cosim::testing::energy_difference(a.string(), b.string(), kCouplerTerms)});
  return d;
}

/// The processes whose command line names `directory` (pgrep -f; the bracket keeps pgrep's own shell out).
int processes_naming(const fs::path& directory) {
  const std::string path = directory.string();
  FILE* pipe = popen(("pgrep -f '[" + path.substr(0, 1) + "]" + path.substr(1) + "' | wc -l").c_str(), "r");
  int n = 0;
  if (pipe != nullptr) {
    if (std::fscanf(pipe, "%d", &n) != 1) n = -1;
    pclose(pipe);
  }
  return n;
}

/// processes_naming(directory) once it reaches 0, or after 5 s (mpirun takes its ranks down after the coupler
/// has stopped: the run's target, everything gone within 5 s).
int processes_left(const fs::path& directory) {
  int n = processes_naming(directory);
  for (int i = 0; i < 100 && n != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    n = processes_naming(directory);
  }
  return n;
}

/// `coupler run` in the background (fork + sh -c), its log to `log`; its pid.
pid_t start_coupled(const fs::path& config, const fs::path& output, const fs::path& log) {
  const std::string command = "exec " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run '" + config.string() +
                              "' --threads 1 -o '" + output.string() + "' > '" + log.string() + "' 2>&1";
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  return pid;
}

int exit_code(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// Waits up to `seconds` for `file`; false if the run `pid` ended first.
bool wait_for_file(pid_t pid, const fs::path& file, double seconds) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (fs::exists(file)) return true;
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

}  // namespace

TEST_CASE("Coupled Lamb, the SEM on 2 MPI ranks and the DEM on 2: the serial run's numbers",
          "[integration][mpi][coupler]") {
  const std::string text = read_text(fs::path(COSIM_SOURCE_DIR) / "configs" / "lamb_coupled_small.toml");
  REQUIRE(run_coupled("serial", text) == 0);
  struct Case {
    std::string name;
    int sem_ranks, dem_ranks;
    double duration;  // 0: the configuration's
  };
  // The issue's case (2 + 2, the whole run), and each solver swapped alone (a shorter run: the same code paths).
  bool short_reference_run = false;  // made by this test's run, never left over from an earlier build's
  for (const Case& c : {Case{"sem2_dem2", 2, 2, 0.0}, Case{"sem3_dem1", 3, 1, 0.3}, Case{"sem1_dem3", 1, 3, 0.3}}) {
    const fs::path reference = kDir / (c.duration > 0.0 ? "serial_short" : "serial");
    if (c.duration > 0.0 && !short_reference_run) {
      REQUIRE(run_coupled("serial_short", with_ranks(text, 1, 1, c.duration)) == 0);
      short_reference_run = true;
    }
    REQUIRE(run_coupled(c.name, with_ranks(text, c.sem_ranks, c.dem_ranks, c.duration)) == 0);
    const Differences d = compare(reference, kDir / c.name);
    std::printf("[coupled mpi] lamb_coupled_small, SEM on %d rank(s), DEM on %d: seismograms differ by %.3g "
                "(relative), energies by %.3g of their scale\n",
                c.sem_ranks, c.dem_ranks, d.seismograms, d.energies);
    const std::string what = "coupled Lamb (CI size), SEM on " + std::to_string(c.sem_ranks) + " rank(s), DEM on " +
                             std::to_string(c.dem_ranks) + ", against the serial run";
    record_result("mpi.coupled.lamb_small." + c.name + ".seismograms", d.seismograms, equal_to(0.0), Unit::ratio,
                  what + ": seismograms of both models (max relative difference)");
    // The SEM's energies are sums over the mesh grouped by rank (its seismograms are exact); 1e-12 of the scale
    // leaves 25-1000 over the 1e-15..4e-14 measured.
    record_result("mpi.coupled.lamb_small." + c.name + ".energy", d.energies, at_most(1e-12), Unit::ratio,
                  what + ": every energy record's terms (relative to their scale)", Shown::round_off);
    CHECK(d.seismograms == 0.0);
    CHECK(d.energies <= 1e-12);
  }
}

TEST_CASE("A coupled run with a rank of its MPI SEM killed stops within 5 s, naming the participant",
          "[integration][mpi][coupler]") {
  fs::create_directories(kDir);
  const std::string text = with_ranks(read_text(fs::path(COSIM_SOURCE_DIR) / "configs" / "lamb_coupled_small.toml"),
                                      2, 2, 60.0);  // minutes of work: it must be stopped
  const fs::path config = kDir / "killed_rank.toml", output = kDir / "killed_rank", log = kDir / "killed_rank.log";
  fs::remove_all(output);
  std::ofstream(config) << text;
  const pid_t coupler = start_coupled(config, output, log);
  // Into the time loop: the coupler logs the run's dt and step count when the set-up is done.
  const std::string ranks = "pgrep -f -- '^" + std::string(COSIM_BINARY_DIR) + "/bin/sem_solver .*" + output.string() + "/sem'";
  bool running = false;
  for (int i = 0; i < 1200 && !running; ++i) {
    running = std::regex_search(read_text(log), std::regex(R"(info: dt = \S+ s, [0-9]+ steps)"));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  const auto killed_at = std::chrono::steady_clock::now();
  REQUIRE(std::system((ranks + " | tail -1 | xargs -r kill -9").c_str()) == 0);
  const int code = exit_code(coupler);
  const double stopped_after = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed_at).count();
  const int left = processes_left(output);
  const std::string said = read_text(log);
  std::printf("[coupled mpi] killed one of the SEM's 2 ranks: the coupler exited %d after %.2f s, %d process(es) "
              "left; it said:\n%s\n",
              code, stopped_after, left, said.c_str());
  if (left > 0) std::system(("pkill -9 -f -- '" + output.string() + "'").c_str());
  // A wall time (it varies with the machine's load): the table shows only that it meets the target.
  record_result("mpi.coupled.killed_rank.stop_seconds", stopped_after, at_most(5.0), Unit::ratio,
                "seconds from SIGKILL of one of the MPI SEM participant's 2 ranks to the coupled run stopped",
                Shown::wall_time);
  CHECK(running);
  CHECK(stopped_after <= 5.0);
  CHECK(code == 1);
  CHECK(left == 0);
  CHECK(cosim::testing::contains(said, "'sem'"));
  CHECK(cosim::testing::contains(said, "signal 9"));
}

TEST_CASE("An MPI coupled run killed with SIGKILL resumes from its per-rank checkpoints bit for bit",
          "[integration][mpi][coupler][restart]") {
  std::string text = read_text(fs::path(COSIM_SOURCE_DIR) / "tests" / "coupler" / "lamb_coupled_tiny.toml");
  text = std::regex_replace(text, std::regex(R"(\nduration = 0\.3)"), "\nduration = 0.6");
  text = std::regex_replace(text, std::regex(R"(\nstep_timeout = 30\.0)"), "\nstep_timeout = 30.0\ncheckpoint_every = 150");
  text = with_ranks(text, 2, 2);
  // The DEM's rank count from the environment (the same configuration text, so the same hash): a resumed run
  // on another count must be refused with the count to use.
  const std::string dem_ranks = "-np 2 {bin}/dem_solver";
  REQUIRE(text.find(dem_ranks) != std::string::npos);
  text.replace(text.find(dem_ranks), dem_ranks.size(), "-np ${COSIM_TEST_DEM_RANKS:-2} {bin}/dem_solver");
  REQUIRE(run_coupled("restart_reference", text) == 0);

  // The same run, a DEM rank killed with SIGKILL once the second checkpoint (level 300) is written.
  const fs::path config = kDir / "restart_killed.toml", output = kDir / "restart_killed";
  fs::remove_all(output);
  std::ofstream(config) << text;
  const pid_t coupler = start_coupled(config, output, kDir / "restart_killed.log");
  REQUIRE(wait_for_file(coupler, output / "dem" / "checkpoint" / "checkpoint_300_rank1.h5", 300.0));
  CHECK(std::system(("pkill -KILL -f -- '^" + std::string(COSIM_BINARY_DIR) + "/bin/dem_solver .*" + output.string() +
                     "/dem'")
                        .c_str()) == 0);
  const int killed = exit_code(coupler);
  std::printf("[coupled mpi] killed run: coupler exit %d\n%s\n", killed, read_text(kDir / "restart_killed.log").c_str());
  CHECK(killed == 1);
  CHECK(processes_left(output) == 0);

  // Resumed with the DEM on one process instead of two: refused, naming the count of the checkpoint.
  const int refused = cosim::testing::run_command(
      "COSIM_TEST_DEM_RANKS=1 timeout 600 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart '" +
          output.string() + "' '" + config.string() + "' --threads 1 --quiet",
      (kDir / "restart_refused.log").string());
  const std::string refusal = read_text(kDir / "restart_refused.log");
  std::printf("[coupled mpi] resumed on 1 DEM rank instead of 2: exit %d\n%s\n", refused, refusal.c_str());
  CHECK(refused != 0);
  CHECK(cosim::testing::contains(refusal, "restart it with mpirun -np 2"));
  CHECK(processes_left(output) == 0);

  const int resumed = cosim::testing::run_command("timeout 600 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run --restart '" +
                                                      output.string() + "' '" + config.string() + "' --threads 1 --quiet",
                                                  (kDir / "restart_resumed.log").string());
  REQUIRE(resumed == 0);
  const Differences d = compare(kDir / "restart_reference", output);
  std::printf("[coupled mpi] resumed against uninterrupted (SEM and DEM on 2 ranks each): seismograms differ by "
              "%.3g, energies by %.3g\n",
              d.seismograms, d.energies);
  record_result("mpi.coupled.restart_after_kill.difference", std::max(d.seismograms, d.energies), equal_to(0.0),
                Unit::ratio,
                "MPI coupled run (2 + 2 ranks) killed mid-run and resumed: largest relative difference from the "
                "uninterrupted run (seismograms and energies)");
  CHECK(d.seismograms == 0.0);
  CHECK(d.energies == 0.0);
}
