// The SEM as an MPI program (sem_solver/include/cosim/sem/mesh_partition.hpp, docs/SEM.md "MPI"): the same
// configuration under `mpirun -np 1, 2, 4` gives the serial run's seismograms bit for bit (each rank computes its
// own elements' points with the serial run's arithmetic, in the serial order) and its energies to round-off (the
// sums over the mesh are grouped by rank). Cases: a surface force (Lamb), a moment source on an element edge
// (its elements are kept on one rank), a layered medium, a gridded medium, and a curved Gmsh mesh; the snapshots
// (one file per rank, one XDMF for all). Then what an MPI run refuses,
// and a rank killed mid-run. Needs mpirun (Debian's openmpi-bin): without it these tests fail, they never skip.

#include <catch2/catch.hpp>

#include <H5Cpp.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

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

const fs::path kDir = fs::path(COSIM_BINARY_DIR) / "test_sem_mpi";

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// configs/<name>.toml with its duration cut to `duration` s (fewer steps; the same physics), written to kDir under
/// a name that holds the duration: the test cases run concurrently under ctest -j, and one case rewriting another's
/// copy with its own duration between that case's serial and MPI runs made their time series differ.
fs::path shortened_config(const std::string& name, double duration, const fs::path& source_dir = fs::path(COSIM_SOURCE_DIR) / "configs") {
  fs::create_directories(kDir);
  std::string text = read_text(source_dir / (name + ".toml"));
  const std::regex line(R"(\nduration = [0-9.eE+-]+)");
  REQUIRE(std::regex_search(text, line));
  text = std::regex_replace(text, line, "\nduration = " + std::to_string(duration));
  std::ostringstream file_name;
  file_name << name << "_" << duration << "s.toml";
  const fs::path file = kDir / file_name.str();
  std::ofstream(file) << text;
  return file;
}

std::string solver() { return std::string(COSIM_BINARY_DIR) + "/bin/sem_solver"; }

/// Runs `config` serially and on 1, 2 and 4 ranks; checks and records the differences.
void check_ranks_against_serial(const fs::path& config, const std::string& label) {
  const fs::path out = kDir / label;
  fs::create_directories(out);
  const std::string serial = (out / "serial").string();
  REQUIRE(cosim::testing::run_command(solver() + " '" + config.string() + "' --threads 1 -q -o '" + serial + "'",
                                      serial + ".log") == 0);
  for (const int n_ranks : {1, 2, 4}) {
    const std::string run = (out / ("np" + std::to_string(n_ranks))).string();
    REQUIRE(cosim::testing::run_command(cosim::testing::mpirun_command(n_ranks) + " " + solver() + " '" +
                                            config.string() + "' --threads 1 -q -o '" + run + "'",
                                        run + ".log") == 0);
    const double seismograms = cosim::testing::seismogram_difference(serial, run);
    const double energies = cosim::testing::energy_difference(
        serial, run, {"kinetic", "strain", "absorbed", "source_work", "balance"});
    std::printf("[sem mpi] %s, %d rank(s): seismograms differ by %.3g (relative), energies by %.3g of their scale\n",
                label.c_str(), n_ranks, seismograms, energies);
    record_result("mpi.sem." + label + ".np" + std::to_string(n_ranks) + ".seismograms", seismograms, equal_to(0.0),
                  Unit::ratio, label + ": mpirun -np " + std::to_string(n_ranks) +
                                   " against the serial run, seismograms (max relative difference)");
    // Round-off: the energies are sums over the whole mesh, grouped by rank. 1e-12 of the run's energy scale
    // leaves a margin of 10^2-10^3 over the ~1e-15..1e-14 measured.
    record_result("mpi.sem." + label + ".np" + std::to_string(n_ranks) + ".energy", energies, at_most(1e-12),
                  Unit::ratio, label + ": mpirun -np " + std::to_string(n_ranks) +
                                   " against the serial run, energy terms (relative to their scale)",
                  Shown::round_off);
    CHECK(seismograms == 0.0);
    CHECK(energies <= 1e-12);
  }
}

}  // namespace

TEST_CASE("SEM under mpirun -np 1, 2 and 4: a surface force, a moment source on an element edge, a layered and a "
          "gridded medium give the serial seismograms bit for bit and its energies to round-off",
          "[integration][mpi]") {
  SECTION("Lamb's problem, a surface force (configs/lamb_sem_small.toml, 0.4 s)") {
    check_ranks_against_serial(shortened_config("lamb_sem_small", 0.4), "lamb_small");
  }
  SECTION("an explosion on an element edge, its elements on one rank (configs/explosive_sem.toml, 0.35 s)") {
    check_ranks_against_serial(shortened_config("explosive_sem", 0.35), "explosive");
  }
  SECTION("a layer over a half-space (configs/layered_sem_small.toml, 0.4 s)") {
    check_ranks_against_serial(shortened_config("layered_sem_small", 0.4), "layered_small");
  }
  SECTION("a gridded medium, evaluated at the GLL points (configs/gridded_sem_small.toml, 0.4 s)") {
    // Its grid, made by the command in the example's header, next to the shortened copy.
    const std::string header = read_text(fs::path(COSIM_SOURCE_DIR) / "configs" / "gridded_sem_small.toml");
    std::smatch command;
    REQUIRE(std::regex_search(header, command, std::regex(R"(/usr/bin/python3 (scripts/make_material_grid.py) configs/gridded_sem_small.h5([^\n]*))")));
    const fs::path config = shortened_config("gridded_sem_small", 0.4);
    REQUIRE(cosim::testing::run_command("/usr/bin/python3 " + std::string(COSIM_SOURCE_DIR) + "/" + command[1].str() +
                                            " '" + (kDir / "gridded_sem_small.h5").string() + "'" + command[2].str(),
                                        (kDir / "make_grid.log").string()) == 0);
    check_ranks_against_serial(config, "gridded_small");
  }
}

TEST_CASE("SEM under mpirun -np 1, 2 and 4 on a curved Gmsh mesh: the serial seismograms bit for bit",
          "[integration][mpi][gmsh]") {
  fs::create_directories(kDir);
  const fs::path msh = kDir / "gmsh_topography.msh";
  if (!fs::exists(msh)) {
    REQUIRE(cosim::testing::run_command("gmsh -2 -format msh41 -o '" + msh.string() + "' '" + COSIM_SOURCE_DIR +
                                            "/configs/gmsh_topography.geo' > /dev/null",
                                        (kDir / "gmsh.log").string()) == 0);
  }
  check_ranks_against_serial(shortened_config("gmsh_topography", 0.5), "gmsh_topography");
}

namespace {

std::vector<double> read_dataset(H5::H5File& file, const std::string& name) {
  H5::DataSet data = file.openDataSet(name);
  std::vector<double> values(static_cast<std::size_t>(data.getSpace().getSimpleExtentNpoints()));
  data.read(values.data(), H5::PredType::NATIVE_DOUBLE);
  return values;
}

}  // namespace

TEST_CASE("SEM snapshots on 2 and 3 ranks: one XDMF of every rank's elements, the serial run's fields bit for bit",
          "[integration][mpi][snapshots]") {
  std::string text = read_text(shortened_config("lamb_sem_small", 0.2));
  text += "\n[snapshots]\nevery = 200\n";
  const fs::path config = kDir / "snapshots.toml";
  std::ofstream(config) << text;
  const fs::path out = kDir / "snapshots";
  fs::create_directories(out);
  const std::string serial = (out / "serial").string();
  REQUIRE(cosim::testing::run_command(solver() + " '" + config.string() + "' -q -o '" + serial + "'", serial + ".log") == 0);
  H5::H5File serial_file(serial + "/snapshots.h5", H5F_ACC_RDONLY);
  const std::vector<double> serial_points = read_dataset(serial_file, "/mesh/points");
  const std::string last_step = "/step_00000600/displacement";  // 0.2 s at dt 3.24e-4 s: 619 steps, every 200
  const std::vector<double> serial_u = read_dataset(serial_file, last_step);
  std::map<std::pair<double, double>, std::size_t> serial_index;
  for (std::size_t i = 0; i < serial_points.size() / 2; ++i) serial_index[{serial_points[2 * i], serial_points[2 * i + 1]}] = i;
  hsize_t serial_cells[2] = {0, 0};
  serial_file.openDataSet("/mesh/cells").getSpace().getSimpleExtentDims(serial_cells);
  for (const int n_ranks : {2, 3}) {
    const std::string run = (out / ("np" + std::to_string(n_ranks))).string();
    REQUIRE(cosim::testing::run_command(cosim::testing::mpirun_command(n_ranks) + " " + solver() + " '" +
                                            config.string() + "' -q -o '" + run + "'",
                                        run + ".log") == 0);
    CHECK(cosim::testing::check_xdmf(run + "/snapshots.xdmf") == 0);
    std::size_t cells = 0, compared = 0, differing = 0, unknown = 0;
    std::vector<char> seen(serial_u.size() / 3, 0);
    for (int r = 0; r < n_ranks; ++r) {
      H5::H5File file(run + "/snapshots_rank" + std::to_string(r) + ".h5", H5F_ACC_RDONLY);
      hsize_t dims[2] = {0, 0};
      file.openDataSet("/mesh/cells").getSpace().getSimpleExtentDims(dims);
      cells += dims[0];
      const std::vector<double> points = read_dataset(file, "/mesh/points");
      const std::vector<double> u = read_dataset(file, last_step);
      for (std::size_t i = 0; i < points.size() / 2; ++i) {
        const auto found = serial_index.find({points[2 * i], points[2 * i + 1]});
        if (found == serial_index.end()) {
          ++unknown;
          continue;
        }
        seen[found->second] = 1;
        ++compared;
        for (std::size_t c = 0; c < 3; ++c) differing += u[3 * i + c] != serial_u[3 * found->second + c] ? 1 : 0;
      }
    }
    const auto missing = static_cast<std::size_t>(std::count(seen.begin(), seen.end(), 0));
    std::printf("[sem mpi] snapshots on %d ranks: %zu cells (serial %llu), %zu points compared, %zu values differ, "
                "%zu points not in the serial mesh, %zu serial points in no rank's file\n",
                n_ranks, cells, static_cast<unsigned long long>(serial_cells[0]), compared, differing, unknown, missing);
    CHECK(cells == serial_cells[0]);
    CHECK(differing == 0);
    CHECK(unknown == 0);
    CHECK(missing == 0);
  }
}

TEST_CASE("An MPI SEM run refuses bad input on every rank, with the key",
          "[bad_input][mpi]") {
  fs::create_directories(kDir);
  const std::string base = read_text(shortened_config("lamb_sem_small", 0.05));
  auto run = [&](const std::string& name, const std::string& text, int n_ranks) {
    const fs::path file = kDir / (name + ".toml");
    std::ofstream(file) << text;
    const std::string log = (kDir / (name + ".log")).string();
    const int code = cosim::testing::run_command(cosim::testing::mpirun_command(n_ranks) + " " + solver() + " '" +
                                                     file.string() + "' -q -o '" + (kDir / name).string() + "'",
                                                 log);
    const std::string said = read_text(log);
    std::printf("[%s] exit %d: %s\n", name.c_str(), code, said.c_str());
    CHECK(code != 0);
    return said;
  };
  SECTION("more ranks than element blocks") {
    std::string text = std::regex_replace(base, std::regex(R"(\nelement_size = [0-9.]+)"), "\nelement_size = 200.0");
    const std::string said = run("mpi_too_many_ranks", text, 4);
    CHECK(cosim::testing::contains(said, "too few for 4 ranks"));
  }
  SECTION("a receiver outside the mesh") {
    const std::string said = run("mpi_receiver_outside", base + "\n[[receivers]]\nname = \"far\"\nx = 5000.0\nz = 0.0\n", 2);
    CHECK(cosim::testing::contains(said, "receiver 'far'"));
    CHECK(cosim::testing::contains(said, "outside the mesh"));
    CHECK(cosim::testing::contains(said, "error on rank"));  // every rank stops, saying which it is
  }
}

TEST_CASE("A SEM rank killed mid-run stops the whole MPI run within 5 s, naming the rank, no process left",
          "[integration][mpi]") {
  const fs::path config = shortened_config("lamb_sem_small", 60.0);  // minutes of work: it must be stopped
  const fs::path out = kDir / "killed_rank";
  fs::remove_all(out);
  const std::string log = (kDir / "killed_rank.log").string();
  const std::string pid_file = (kDir / "killed_rank.pid").string();
  fs::remove(pid_file + ".exit");  // written when mpirun exits
  std::system(("(" + cosim::testing::mpirun_command(2) + " " + solver() + " '" + config.string() +
               "' --threads 1 -q -o '" + out.string() + "' 2> '" + log + "'; echo $? > '" + pid_file +
               ".exit') & echo $! > '" + pid_file + "'")
                  .c_str());
  // The ranks: the sem_solver processes writing to `out` (their command lines name it).
  // (Anchored at the program's path: mpirun's own command line names the output directory too.)
  const std::string ranks = "pgrep -f -- '^" + solver() + " .*-o " + out.string() + "'";
  auto count_ranks = [&]() {
    FILE* pipe = popen((ranks + " | wc -l").c_str(), "r");
    int n = 0;
    if (pipe != nullptr) {
      if (std::fscanf(pipe, "%d", &n) != 1) n = 0;
      pclose(pipe);
    }
    return n;
  };
  for (int i = 0; i < 200 && count_ranks() < 2; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  if (count_ranks() != 2) std::system(("pkill -9 -f -- '" + out.string() + "'").c_str());  // leave nothing running
  REQUIRE(count_ranks() == 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // into the time loop
  const auto killed_at = std::chrono::steady_clock::now();
  REQUIRE(std::system((ranks + " | tail -1 | xargs kill -9").c_str()) == 0);
  const std::string exit_file = pid_file + ".exit";
  double stopped_after = 1e9;
  for (int i = 0; i < 200; ++i) {
    if (fs::exists(exit_file) && !read_text(exit_file).empty() && count_ranks() == 0) {
      stopped_after = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed_at).count();
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const std::string said = read_text(log);
  std::printf("[sem mpi] killed one rank: the run stopped after %.2f s, mpirun exited %s and said:\n%s\n",
              stopped_after, fs::exists(exit_file) ? read_text(exit_file).c_str() : "(not yet)", said.c_str());
  if (count_ranks() > 0) std::system((ranks + " | xargs -r kill -9").c_str());
  // A wall time (it varies with the machine's load): the table shows only that it meets the target.
  record_result("mpi.sem.killed_rank.stop_seconds", stopped_after, at_most(5.0), Unit::ratio,
                "seconds from SIGKILL of one of 2 SEM ranks to the whole run stopped", Shown::wall_time);
  CHECK(stopped_after <= 5.0);
  CHECK(std::stoi(read_text(exit_file)) != 0);
  CHECK(cosim::testing::contains(said, "rank"));
  CHECK(cosim::testing::contains(said, "signal 9"));
}
