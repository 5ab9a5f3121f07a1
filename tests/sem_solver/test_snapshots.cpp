// SEM field snapshots for ParaView: `sem_solver` with [snapshots] writes DIR/snapshots.h5 and DIR/snapshots.xdmf;
// tests/tools/check_xdmf.py reads them as a reader would (XML parse, every referenced dataset with its declared
// shape and type, connectivity within the points, counter-clockwise cells, increasing times).
#include <catch2/catch.hpp>

#include <H5Cpp.h>

#include <string>

#include "../support/run_program.hpp"

TEST_CASE("snapshots: the SEM's displacement and velocity as an XDMF time series of GLL cells",
          "[integration][sem][snapshots]") {
  const std::string text = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[mesh]
xmin = 0.0
xmax = 200.0
zmin = -100.0
zmax = 0.0
element_size = 20.0
degree = 3
absorbing = ["left", "right", "bottom"]
[source]
type = "ricker"
x = 100.0
z = -50.0
direction = [0.0, -1.0]
amplitude = 1.0e5
central_frequency = 14.5
delay = 0.02
[[receivers]]
name = "r"
x = 150.0
z = 0.0
[time]
duration = 0.05
dt = "auto"
[snapshots]
every = 40
)";
  const auto run = cosim::testing::run_on_config("sem_solver", "test_snapshots", text, "sem_snapshots");
  REQUIRE(run.exit_code == 0);
  const std::string directory = std::string(COSIM_BINARY_DIR) + "/test_snapshots/out_sem_snapshots";
  // With ParaView installed (optional: Debian packages paraview python3-paraview xvfb), it also loads the series in
  // ParaView, checks the times, points and cells it reads, and renders the last snapshot.
  CHECK(cosim::testing::check_xdmf(directory + "/snapshots.xdmf --render " + directory + "/snapshot.png") == 0);
  // 10 × 5 elements of degree 3: 450 GLL cells on 31 × 16 points; the last snapshot carries the wave.
  H5::H5File file(directory + "/snapshots.h5", H5F_ACC_RDONLY);
  hsize_t cells[2] = {0, 0};
  file.openDataSet("/mesh/cells").getSpace().getSimpleExtentDims(cells);
  hsize_t points[2] = {0, 0};
  file.openDataSet("/mesh/points").getSpace().getSimpleExtentDims(points);
  std::printf("snapshots: %llu cells, %llu points, %llu groups\n", static_cast<unsigned long long>(cells[0]),
              static_cast<unsigned long long>(points[0]), static_cast<unsigned long long>(file.getNumObjs()));
  CHECK(cells[0] == 450);
  CHECK(points[0] == 31 * 16);
  CHECK(file.getNumObjs() >= 3);  // /mesh and at least two snapshots (t = 0 and the last step)
}
