// The DEM on several MPI ranks (docs/DEM.md, "MPI"): the serial dem_solver against `mpirun -np 1, 2, 4 dem_solver`
// (4 ranks oversubscribed on a 2-core machine) on CI-sized configurations, every dataset of seismograms.h5,
// energy.h5, broken_links.h5 and snapshots.h5 (when written) compared bit for bit (the decomposition keeps the serial
// order of every sum: the claim is bitwise identity, with one thread per rank). Then what is refused on more than one
// rank, and (no MPI needed) the layouts of a decomposition checked against their definition.
//
//   build/bin/test_dem_solver "[mpi]" -s
//
// Needs mpirun (Debian's openmpi-bin, scripts/install_deps.sh): without it the tests fail, they do not skip.
#include <catch2/catch.hpp>

#include <H5Cpp.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "../support/mpi_runs.hpp"
#include "../support/run_program.hpp"
#include "cosim/dem/decomposition.hpp"
#include "cosim/dem/packing.hpp"

namespace {

const std::string kSource = COSIM_SOURCE_DIR;
const std::string kBinary = COSIM_BINARY_DIR;
const std::string kWork = kBinary + "/test_dem_mpi";

struct Exec {
  int exit_code = 0;
  std::string output;  ///< stdout and stderr
};

Exec run(const std::string& command, const std::string& log) {
  std::fflush(nullptr);
  const int status = std::system((command + " > " + log + " 2>&1").c_str());
  Exec result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  result.output.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return result;
}

/// Fails the test when there is no MPI launcher (support/mpi_runs.hpp).
void require_mpirun() { (void)cosim::testing::mpirun_command(1); }

/// mpirun's command prefix for `n` ranks (support/mpi_runs.hpp); fails the test when there is no launcher.
std::string mpirun(int n) { return cosim::testing::mpirun_command(n) + " "; }

/// Every dataset of an HDF5 file by path, read as float64 (the integer datasets convert exactly).
void read_group(const H5::Group& group, const std::string& path, std::map<std::string, std::vector<double>>& out) {
  for (hsize_t k = 0; k < group.getNumObjs(); ++k) {
    const std::string name = group.getObjnameByIdx(k);
    const H5G_obj_t type = group.getObjTypeByIdx(k);
    if (type == H5G_GROUP) {
      read_group(group.openGroup(name), path + "/" + name, out);
    } else if (type == H5G_DATASET) {
      const H5::DataSet dataset = group.openDataSet(name);
      std::vector<double> values(static_cast<std::size_t>(dataset.getSpace().getSimpleExtentNpoints()));
      if (!values.empty()) dataset.read(values.data(), H5::PredType::NATIVE_DOUBLE);
      out[path + "/" + name] = std::move(values);
    }
  }
}

std::map<std::string, std::vector<double>> read_outputs(const std::string& directory) {
  std::map<std::string, std::vector<double>> out;
  for (const char* file : {"seismograms.h5", "energy.h5", "broken_links.h5", "snapshots.h5"}) {
    if (std::string(file) == "snapshots.h5" && !std::ifstream(directory + "/" + file).good()) continue;  // optional
    const H5::H5File h5(directory + "/" + file, H5F_ACC_RDONLY);
    read_group(h5.openGroup("/"), file, out);
  }
  return out;
}

struct Difference {
  bool bitwise = true;
  double max_relative = 0.0;    ///< max over datasets of max |a − b| / max |a|
  std::string worst;            ///< the dataset where it is largest
  std::string first_different;  ///< the first dataset that is not bit for bit the same
};

Difference compare(const std::map<std::string, std::vector<double>>& reference,
                   const std::map<std::string, std::vector<double>>& other) {
  Difference d;
  REQUIRE(reference.size() == other.size());
  for (const auto& [name, a] : reference) {
    const auto it = other.find(name);
    REQUIRE(it != other.end());
    const std::vector<double>& b = it->second;
    REQUIRE(a.size() == b.size());
    if (!a.empty() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) != 0) {
      d.bitwise = false;
      if (d.first_different.empty()) d.first_different = name;
    }
    double scale = 0.0, diff = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      scale = std::max(scale, std::abs(a[k]));
      diff = std::max(diff, std::abs(a[k] - b[k]));
    }
    const double relative = scale > 0.0 ? diff / scale : diff;
    if (relative > d.max_relative) {
      d.max_relative = relative;
      d.worst = name;
    }
  }
  return d;
}

std::string config(const std::string& name) { return kSource + "/tests/dem_solver/mpi_" + name + ".toml"; }

/// Runs the serial dem_solver and mpirun -np 1, 2, 4 on tests/dem_solver/mpi_<name>.toml and checks that every
/// output dataset is the serial run's bit for bit. Returns the serial run's outputs.
std::map<std::string, std::vector<double>> check_ranks_against_serial(const std::string& name) {
  require_mpirun();
  std::system(("mkdir -p " + kWork).c_str());
  const std::string solver = kBinary + "/bin/dem_solver " + config(name) + " --threads 1 --output ";
  const std::string serial_dir = kWork + "/" + name + "_serial";
  const Exec serial = run(solver + serial_dir + " --quiet", serial_dir + ".log");
  INFO(serial.output);
  REQUIRE(serial.exit_code == 0);
  const auto reference = read_outputs(serial_dir);
  for (const int n : {1, 2, 4}) {
    const std::string dir = kWork + "/" + name + "_np" + std::to_string(n);
    const Exec ranks = run(mpirun(n) + solver + dir, dir + ".log");
    INFO("mpirun -np " << n << ": " << ranks.output);
    REQUIRE(ranks.exit_code == 0);
    // The run was decomposed (rank 0's log line on the slabs), not P copies of the serial run.
    if (n > 1) {
      CHECK(cosim::testing::contains(ranks.output, std::to_string(n) + " ranks, slabs of consecutive particle rows"));
    }
    const Difference d = compare(reference, read_outputs(dir));
    std::printf("%s, mpirun -np %d against the serial run: %zu datasets, %s (max relative difference %.3g%s%s)\n",
                name.c_str(), n, reference.size(),
                d.bitwise ? "bit for bit" : ("NOT bit for bit, from " + d.first_different).c_str(), d.max_relative,
                d.worst.empty() ? "" : ", in ", d.worst.c_str());
    CHECK(d.bitwise);
    CHECK(d.max_relative <= 1e-12);
  }
  return reference;
}

std::size_t count(const std::vector<double>& values, double value) {
  return static_cast<std::size_t>(std::count(values.begin(), values.end(), value));
}

}  // namespace

TEST_CASE("DEM on 1, 2 and 4 MPI ranks: a lattice with a point force, the serial run bit for bit",
          "[integration][dem][mpi]") {
  const auto serial = check_ranks_against_serial("lattice");
  // The run did something: the receivers moved, the source worked.
  const std::vector<double>& uz = serial.at("seismograms.h5/surface/uz");
  CHECK(*std::max_element(uz.begin(), uz.end()) - *std::min_element(uz.begin(), uz.end()) > 0.0);
  CHECK(serial.at("energy.h5/source_work").back() > 0.0);
  CHECK(serial.at("broken_links.h5/link").empty());
}

TEST_CASE("DEM on 1, 2 and 4 MPI ranks: linear softening, links breaking across the ranks, the serial run bit for bit",
          "[integration][dem][mpi][fracture]") {
  const auto serial = check_ranks_against_serial("fracture");
  const std::vector<double>& z = serial.at("broken_links.h5/z");
  const auto [low, high] = std::minmax_element(z.begin(), z.end());
  std::printf("fracture: %zu links broken, z in [%.1f, %.1f] m (the slabs of 2 and 4 ranks meet near z = -250 m)\n",
              z.size(), *low, *high);
  CHECK(z.size() > 50);
  CHECK(*low < -260.0);  // on both sides of the slab boundary
  CHECK(*high > -240.0);
  CHECK(serial.at("energy.h5/released").back() > 0.0);
  CHECK(serial.count("snapshots.h5/step_00000897/damage") == 1);  // the last level's snapshot, compared above
}

TEST_CASE(
    "DEM on 1, 2 and 4 MPI ranks: a Voronoi packing, brittle links in tension and shear, the serial run bit for bit",
    "[integration][dem][mpi][fracture]") {
  const auto serial = check_ranks_against_serial("voronoi");
  const std::vector<double>& mode = serial.at("broken_links.h5/mode");
  std::printf("voronoi: %zu links broken, %zu in tension, %zu in shear\n", mode.size(), count(mode, 1.0),
              count(mode, 2.0));
  CHECK(count(mode, 1.0) > 0);
  CHECK(count(mode, 2.0) > 0);
}

TEST_CASE("DEM decomposition: owned slabs, ghosts, held links and the peers' lists agree with their definition",
          "[unit][dem][mpi]") {
  const cosim::Material material = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 100.0, -60.0, 0.0);
  const cosim::dem::Packing packing = cosim::dem::make_triangular_lattice(region, 5.0, {0.0, 0.0}, material);
  const std::size_t n = packing.n_particles(), n_links = packing.n_links();
  for (const int n_ranks : {1, 2, 3, 5}) {
    const cosim::dem::SlabPartition slabs = cosim::dem::make_slab_partition(n, n_ranks);
    // Rank 1 also needs two particles far from its slab (a receiver's corners, say).
    std::vector<std::vector<std::int32_t>> needs(static_cast<std::size_t>(n_ranks));
    if (n_ranks > 1) needs[1] = {0, static_cast<std::int32_t>(n - 1)};
    std::vector<cosim::dem::RankLayout> layouts;
    for (int r = 0; r < n_ranks; ++r) layouts.push_back(cosim::dem::make_rank_layout(packing, slabs, r, needs));
    std::vector<std::int32_t> owned_links;  // every rank's own links, in rank order
    std::size_t n_ghosts = 0;
    for (int r = 0; r < n_ranks; ++r) {
      const cosim::dem::RankLayout& layout = layouts[static_cast<std::size_t>(r)];
      CHECK(std::is_sorted(layout.particles.begin(), layout.particles.end()));
      CHECK(std::is_sorted(layout.links.begin(), layout.links.end()));
      for (std::int32_t k = layout.owned_begin; k < layout.owned_end; ++k) {
        CHECK(slabs.owner(layout.particles[static_cast<std::size_t>(k)]) == r);
      }
      n_ghosts += layout.n_ghosts();
      // The held links: exactly those with an owned end; the own ones, those with an owned first particle.
      std::size_t expected = 0;
      for (std::size_t l = 0; l < n_links; ++l) {
        expected += slabs.owner(packing.first[l]) == r || slabs.owner(packing.second[l]) == r ? 1 : 0;
      }
      CHECK(layout.links.size() == expected);
      for (std::size_t k = 0; k < layout.links.size(); ++k) {
        const int first_owner = slabs.owner(packing.first[static_cast<std::size_t>(layout.links[k])]);
        CHECK((first_owner == r) == (k >= layout.owned_links_begin));
      }
      owned_links.insert(owned_links.end(),
                         layout.links.begin() + static_cast<std::ptrdiff_t>(layout.owned_links_begin),
                         layout.links.end());
      if (r == 1) CHECK((layout.local(0) >= 0 && layout.local(static_cast<std::int32_t>(n - 1)) >= 0));
      // The part: the same values in the local numbering, links still sorted with first < second.
      const cosim::dem::Packing part = cosim::dem::restrict_packing(packing, layout);
      REQUIRE(part.n_particles() == layout.particles.size());
      for (std::size_t k = 0; k < part.n_links(); ++k) {
        const auto l = static_cast<std::size_t>(layout.links[k]);
        CHECK(layout.particles[static_cast<std::size_t>(part.first[k])] == packing.first[l]);
        CHECK(layout.particles[static_cast<std::size_t>(part.second[k])] == packing.second[l]);
        CHECK(part.normal_stiffness[k] == packing.normal_stiffness[l]);
        CHECK((k == 0 || part.first[k - 1] <= part.first[k]));
      }
      // What a rank sends a peer is what the peer receives from it, particle for particle.
      for (const auto& peer : layout.peers) {
        const cosim::dem::RankLayout& other = layouts[static_cast<std::size_t>(peer.rank)];
        const auto it =
            std::find_if(other.peers.begin(), other.peers.end(), [r](const auto& p) { return p.rank == r; });
        REQUIRE(it != other.peers.end());
        REQUIRE(it->receive.size() == peer.send.size());
        for (std::size_t k = 0; k < peer.send.size(); ++k) {
          CHECK(other.particles[static_cast<std::size_t>(it->receive[k])] ==
                layout.particles[static_cast<std::size_t>(peer.send[k])]);
        }
      }
    }
    // Each link has one owner, and the owners' lists in rank order are the packing's links in order.
    REQUIRE(owned_links.size() == n_links);
    for (std::size_t l = 0; l < n_links; ++l) CHECK(owned_links[l] == static_cast<std::int32_t>(l));
    std::printf("decomposition of %zu particles on %d rank(s): %zu ghosts in all\n", n, n_ranks, n_ghosts);
  }
  CHECK_THROWS_WITH(cosim::dem::make_slab_partition(5, 3), Catch::Contains("too few for 3 ranks"));
}

TEST_CASE("DEM on 2 MPI ranks: contact is refused, standalone and as a coupled participant, naming the key",
          "[integration][dem][mpi][bad_input]") {
  require_mpirun();
  std::system(("mkdir -p " + kWork).c_str());
  std::ifstream in(config("lattice"));
  const std::string base((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  struct Case {
    std::string name, addition, expected;
  };
  for (const Case& c : {Case{"contact", "\n[contact]\nfriction = 0.5\n", "[contact]"}}) {
    const std::string file = kWork + "/refused_" + c.name + ".toml";
    std::ofstream(file) << base << c.addition;
    const Exec result = run(mpirun(2) + kBinary + "/bin/dem_solver " + file + " --output " + kWork + "/refused_" +
                                c.name,
                            kWork + "/refused_" + c.name + ".log");
    std::printf("[%s] exit %d: %s", c.name.c_str(), result.exit_code, result.output.c_str());
    CHECK(result.exit_code != 0);
    CHECK(cosim::testing::contains(result.output, c.expected));
    CHECK(cosim::testing::contains(result.output, "not supported with more than one rank"));
  }
  // The same configuration on one rank runs (the refusal is about the ranks, not the key).
  const std::string one = kWork + "/refused_contact.toml";
  const Exec single = run(mpirun(1) + kBinary + "/bin/dem_solver " + one + " --check --output " + kWork + "/one",
                          kWork + "/refused_one.log");
  CHECK(single.exit_code == 0);
  // A coupled participant on 2 ranks runs (tests/coupler/test_coupled_mpi.cpp), but not with contact: refused
  // before it connects.
  const Exec participant = run(mpirun(2) + kBinary + "/bin/dem_solver " + kSource +
                                   "/configs/fracture_coupled_contact.toml --participant dem --connect "
                                   "tcp://127.0.0.1:1 --output " + kWork + "/refused_participant",
                               kWork + "/refused_participant.log");
  std::printf("[participant] exit %d: %s", participant.exit_code, participant.output.c_str());
  CHECK(participant.exit_code != 0);
  CHECK(cosim::testing::contains(participant.output, "[dem.contact]"));
  CHECK(cosim::testing::contains(participant.output, "not supported with more than one rank"));
}
