// Bad input for the DEM: each gives a clear message naming what is wrong, and the executable exits non-zero.
#include <catch2/catch.hpp>

#include "../support/run_program.hpp"

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

namespace {

const std::string kMaterial = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
)";

const std::string kLattice = R"(
[packing]
type = "triangular_lattice"
spacing = 5.0
[packing.region]
type = "rectangle"
xmin = 0.0
xmax = 100.0
zmin = -50.0
zmax = 0.0
)";

const std::string kTime = R"(
[time]
duration = 0.01
)";

using cosim::testing::contains;
using cosim::testing::ExecResult;

std::string binary_dir() { return std::string(COSIM_BINARY_DIR); }

ExecResult run_dem_solver(const std::string& text, const std::string& name) {
  return cosim::testing::run_on_config("dem_solver", "test_dem_bad_input", text, name);
}

}  // namespace

TEST_CASE("dem_solver: overlapping particles", "[integration][dem][bad_input]") {
  const std::string packing = R"(
[packing]
type = "voronoi"
spacing = 5.0
seeding = "given"
[[packing.particles]]
x = 0.0
z = 0.0
[[packing.particles]]
x = 10.0
z = 0.0
[[packing.particles]]
x = 5.0
z = -8.0
[[packing.particles]]
x = 5.0
z = -8.000001
[packing.region]
type = "rectangle"
xmin = 0.0
xmax = 10.0
zmin = -10.0
zmax = 0.0
[packing.calibration]
mode = "given"
normal_modulus_factor = 1.0
shear_ratio = 0.1
tolerance = 0.1
sample_size = 16.0
)";
  const ExecResult r = run_dem_solver(kMaterial + packing + kTime + "dt = \"auto\"\n", "overlap");
  CHECK(r.exit_code == 1);
  CHECK(contains(r.output, "overlapping particles: particles at (x, z) = (5, -8) m and (5, -8.000001) m are 9.99"));
}

TEST_CASE("dem_solver: a region with no particles", "[integration][dem][bad_input]") {
  std::string packing = kLattice;
  packing.replace(packing.find("xmax = 100.0"), 12, "xmax = 2.0");
  packing.replace(packing.find("zmin = -50.0"), 12, "zmin = -2.0");
  packing.replace(packing.find("spacing = 5.0"), 13, "spacing = 5.0\norigin = [1.0, -1.0]");
  const ExecResult r = run_dem_solver(kMaterial + packing + kTime + "dt = \"auto\"\n", "empty_region");
  CHECK(r.exit_code == 1);
  CHECK(contains(r.output, "holds 1 particle(s) at spacing 5 m: a packing needs at least 3"));
}

TEST_CASE("dem_solver: a packing whose calibration failed", "[integration][dem][bad_input]") {
  std::string material = kMaterial;
  material.replace(material.find("poisson_ratio = 0.25"), 20, "poisson_ratio = 0.4");
  std::string packing = kLattice;
  packing.replace(packing.find("\"triangular_lattice\""), 20, "\"voronoi\"");
  packing += "[packing.calibration]\nsample_size = 16.0\n";
  const ExecResult r = run_dem_solver(material + packing + kTime + "dt = \"auto\"\n", "calibration_failed");
  CHECK(r.exit_code == 1);
  CHECK(contains(r.output, "calibration failed: the target Poisson ratio 0.4 is outside the range this link law reaches"));
}

TEST_CASE("dem_solver: given link parameters that miss the target", "[integration][dem][bad_input]") {
  std::string packing = kLattice;
  packing.replace(packing.find("\"triangular_lattice\""), 20, "\"voronoi\"");
  packing += "[packing.calibration]\nmode = \"given\"\nnormal_modulus_factor = 1.3\nshear_ratio = 0.1\nsample_size = 16.0\n";
  const ExecResult r = run_dem_solver(kMaterial + packing + kTime + "dt = \"auto\"\n", "calibration_missed");
  CHECK(r.exit_code == 1);
  CHECK(contains(r.output, "calibration failed: the given parameters miss the target by more than 3 %"));
}

TEST_CASE("dem_solver: unknown rotational inertia rule or calibration sample", "[integration][dem][bad_input]") {
  std::string packing = kLattice;
  packing.replace(packing.find("\"triangular_lattice\""), 20, "\"voronoi\"");
  std::string inertia = packing;
  inertia.replace(inertia.find("spacing = 5.0"), 13, "spacing = 5.0\nrotational_inertia = \"rigid\"");
  const ExecResult r = run_dem_solver(kMaterial + inertia + kTime + "dt = \"auto\"\n", "rotational_inertia");
  CHECK(r.exit_code == 1);
  CHECK(contains(r.output, "key 'packing.rotational_inertia' = \"rigid\": unknown value: expected one of \"balanced\", \"cell\""));
  const ExecResult s = run_dem_solver(kMaterial + packing + "[packing.calibration]\nsample = \"torus\"\n" + kTime +
                                          "dt = \"auto\"\n",
                                      "calibration_sample");
  CHECK(s.exit_code == 1);
  CHECK(contains(s.output, "key 'packing.calibration.sample' = \"torus\": unknown value: expected one of \"periodic\", \"bounded\""));
  // The lattice has no rotations: the key is unknown there.
  std::string lattice = kLattice;
  lattice.replace(lattice.find("spacing = 5.0"), 13, "spacing = 5.0\nrotational_inertia = \"cell\"");
  const ExecResult l = run_dem_solver(kMaterial + lattice + kTime + "dt = \"auto\"\n", "lattice_inertia");
  CHECK(l.exit_code == 1);
  CHECK(contains(l.output, "unknown key 'packing.rotational_inertia'"));
}

TEST_CASE("dem_solver: a critical strain <= 0", "[integration][dem][bad_input]") {
  for (const char* value : {"0.0", "-1e-3"}) {
    const ExecResult r = run_dem_solver(kMaterial + kLattice + "[breaking]\nnormal_strain = " + value + "\n" + kTime +
                                            "dt = \"auto\"\n",
                                        "critical_strain");
    CHECK(r.exit_code == 1);
    CHECK(contains(r.output, "critical_strain.toml:17:"));
    CHECK(contains(r.output, "key 'breaking.normal_strain' = " + std::string(value[0] == '0' ? "0" : "-0.001") +
                                 ": out of range: expected a number > 0"));
  }
}

TEST_CASE("dem_solver: dt above the stable limit", "[integration][dem][bad_input]") {
  const ExecResult r = run_dem_solver(kMaterial + kLattice + kTime + "dt = 5e-3\n", "dt_unstable");
  CHECK(r.exit_code == 1);
  CHECK(contains(r.output, "time step 0.005 s (time.dt) is above the stable limit"));
  CHECK(contains(r.output, "Use dt <= "));
}

TEST_CASE("dem_solver: unknown key and receiver outside the packing", "[integration][dem][bad_input]") {
  const ExecResult typo = run_dem_solver(kMaterial + kLattice + "spacingg = 3.0\n" + kTime + "dt = \"auto\"\n", "unknown_key");
  CHECK(typo.exit_code == 1);
  CHECK(contains(typo.output, "unknown key 'packing.region.spacingg'"));
  const ExecResult far = run_dem_solver(
      kMaterial + kLattice + kTime + "dt = \"auto\"\n[[receivers]]\nname = \"far\"\nx = 500.0\nz = 0.0\n", "receiver_outside");
  CHECK(far.exit_code == 1);
  CHECK(contains(far.output, "receiver 'far' at (x, z) = (500, 0) m is outside the packing"));
}

TEST_CASE("dem_solver: a surface mass correction out of range, on a Voronoi packing, or with no surface row", "[integration][dem][bad_input]") {
  std::string lattice = kLattice;
  lattice.insert(lattice.find("[packing.region]"), "surface_mass_correction = -0.01\n");
  const ExecResult negative = run_dem_solver(kMaterial + lattice + kTime + "dt = \"auto\"\n", "surface_negative");
  CHECK(negative.exit_code == 1);
  CHECK(contains(negative.output, "surface_negative.toml:"));
  CHECK(contains(negative.output, "key 'packing.surface_mass_correction' = -0.01: out of range"));
  std::string voronoi = kLattice;
  voronoi.replace(voronoi.find("triangular_lattice"), std::string("triangular_lattice").size(), "voronoi");
  voronoi.insert(voronoi.find("[packing.region]"), "surface_mass_correction = 0.026\n");
  const ExecResult wrong_type = run_dem_solver(kMaterial + voronoi + kTime + "dt = \"auto\"\n", "surface_voronoi");
  CHECK(wrong_type.exit_code == 1);
  CHECK(contains(wrong_type.output, "surface_mass_correction"));
  CHECK(contains(wrong_type.output, "applies to type = \"triangular_lattice\" only"));
  // A region whose top is a vertex has no free-surface row: the run goes on, and says the correction is not applied.
  const std::string peaked = R"(
[packing]
type = "triangular_lattice"
spacing = 5.0
origin = [50.0, 0.0]
[packing.region]
type = "polygon"
[[packing.region.vertices]]
x = 0.0
z = -50.0
[[packing.region.vertices]]
x = 100.0
z = -50.0
[[packing.region.vertices]]
x = 50.0
z = 0.0
)";
  const ExecResult vertex_top = run_dem_solver(kMaterial + peaked + kTime + "dt = \"auto\"\n", "surface_vertex_top");
  CHECK(vertex_top.exit_code == 0);
  CHECK(contains(vertex_top.output, "surface_mass_correction not applied: no row of particles lies on a horizontal top edge"));
}

TEST_CASE("dem_solver --help documents every option", "[integration][dem][bad_input]") {
  for (const char* program : {"dem_solver", "dem_calibrate"}) {
    const std::string command = binary_dir() + "/bin/" + program + " --help 2>&1";
    FILE* pipe = popen(command.c_str(), "r");
    REQUIRE(pipe != nullptr);
    std::string output;
    char buffer[512];
    while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
    CHECK(pclose(pipe) == 0);
    CHECK(contains(output, "CONFIG"));
    if (std::string(program) == "dem_solver") {
      for (const char* option : {"--output", "--threads", "--check", "--quiet"}) CHECK(contains(output, option));
    }
  }
}

TEST_CASE("dem_solver: an explosive source outside the packing, a force's key with it", "[integration][dem][bad_input][source]") {
  const std::string explosive = "dt = \"auto\"\n[source]\nmechanism = \"explosive\"\nx = 500.0\nz = -20.0\n"
                                "moment = 1.0e6\ncentral_frequency = 20.0\ndelay = 0.06\n";
  const ExecResult outside = run_dem_solver(kMaterial + kLattice + kTime + explosive, "explosive_outside");
  CHECK(outside.exit_code == 1);
  // The file, line and column of source.x, the keys, the point and the fix.
  CHECK(contains(outside.output, "explosive_outside.toml:22:5: key 'source.x', 'source.z': the source at (x, z) = "
                                 "(500, -20) m is outside the packing (the convex hull of its particles); move it "
                                 "inside the packing's region"));
  std::string with_direction = explosive;
  with_direction.replace(with_direction.find("x = 500.0"), 9, "x = 50.0");
  const ExecResult direction =
      run_dem_solver(kMaterial + kLattice + kTime + with_direction + "direction = [0.0, -1.0]\n", "explosive_direction");
  CHECK(direction.exit_code == 1);
  CHECK(contains(direction.output, "explosive_direction.toml:27:13: key 'source.direction' = (an array): not used by "
                                   "mechanism = \"explosive\" (a force's key); remove it, or set mechanism = \"force\""));
}
