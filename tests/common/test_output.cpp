// HDF5 and CSV result files round-trip.
#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "cosim/common/output.hpp"

TEST_CASE("seismograms round-trip through HDF5 and CSV", "[unit][output]") {
  const std::string directory = std::string(COSIM_BINARY_DIR) + "/test_output_seismograms";
  std::filesystem::remove_all(directory);
  cosim::Seismogram s{"x500", 500.0, 0.0, {0.0, 0.1, 0.2}, {1e-9, 2e-9, -3e-9}, {0.5, -0.25, 0.125}};
  cosim::write_seismograms(directory, {s}, {{"program", "test"}});
  const auto names = cosim::list_seismograms(directory + "/seismograms.h5");
  REQUIRE(names.size() == 1);
  CHECK(names[0] == "x500");
  const cosim::Seismogram back = cosim::read_seismogram(directory + "/seismograms.h5", "x500");
  CHECK(back.x == 500.0);
  CHECK(back.time == s.time);
  CHECK(back.ux == s.ux);
  CHECK(back.uz == s.uz);
  std::ifstream csv(directory + "/receivers/x500.csv");
  std::string header;
  std::getline(csv, header);
  CHECK(header == "t,ux,uz");
  std::string first;
  std::getline(csv, first);
  CHECK(first == "0,1.0000000000000001e-09,0.5");
}

TEST_CASE("an unwritable output directory is a clear error", "[unit][output]") {
  CHECK_THROWS_WITH(cosim::make_directory("/proc/cannot_create_here"), Catch::Contains("/proc/cannot_create_here"));
}
