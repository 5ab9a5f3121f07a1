// A material on a grid (common/include/cosim/common/material_grid.hpp) read from HDF5 and interpolated bilinearly:
// exact for a bilinear field, node values bit for bit, interfaces (a repeated coordinate) on the side asked for;
// [material.grid] in a configuration; every bad file refused naming the file, the key, the dataset and, for a bad
// value, its grid indices and (x, z).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>

#include "../support/material_grid_file.hpp"
#include "cosim/common/config.hpp"
#include "cosim/common/material_grid.hpp"
#include "cosim/common/material_model.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::path(COSIM_BINARY_DIR) / "test_material_grid";

fs::path fresh_path(const std::string& name) {
  fs::create_directories(kDir);
  return kDir / name;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// A bilinear field in each quantity, physical on the box below (vp/vs from 1.85 to 2.15, ν from 0.29 to 0.36).
cosim::GridSample bilinear(double x, double z) {
  const double density = 2000.0 + 0.3 * x - 0.2 * z + 1e-4 * x * z;
  const double vs = 1500.0 + 0.5 * x - 0.4 * z - 2e-4 * x * z;
  const double vp = 3000.0 + 1.1 * x - 0.7 * z - 3e-4 * x * z;
  return {density, vp, vs};
}

// A 5 x 4 grid with uneven spacings on x in [-500, 700], z in [-800, 0] m.
cosim::testing::GridFile bilinear_grid() {
  cosim::testing::GridFile grid;
  grid.x = {-500.0, -420.0, 0.0, 310.0, 700.0};
  grid.z = {-800.0, -500.0, -120.0, 0.0};
  grid.fill(bilinear);
  return grid;
}

std::string read_error(const cosim::testing::GridFile& grid, const std::string& name) {
  const fs::path path = fresh_path(name);
  grid.write(path.string());
  try {
    (void)cosim::read_material_grid(path.string());
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

cosim::MaterialModel parse_file(const fs::path& config) {
  auto document = cosim::ConfigDocument::parse_file(config.string());
  cosim::ConfigTable root = document->root();
  cosim::MaterialModel model = cosim::parse_material_model(root.table("material"), config.string() + " [material]");
  root.finish();
  return model;
}

std::string parse_error(const fs::path& config, const std::string& text) {
  std::ofstream(config) << text;
  try {
    (void)parse_file(config);
  } catch (const cosim::ConfigError& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

}  // namespace

TEST_CASE("material grid: bilinear interpolation is exact for a bilinear field, and nodes come back bit for bit",
          "[unit][grid]") {
  const fs::path path = fresh_path("bilinear.h5");
  bilinear_grid().write(path.string());
  const cosim::MaterialGrid grid = cosim::read_material_grid(path.string());
  REQUIRE(grid.n_x() == 5);
  REQUIRE(grid.n_z() == 4);
  CHECK(grid.n_interfaces_x() + grid.n_interfaces_z() == 0);
  // Nodes: the stored values exactly.
  for (std::size_t iz = 0; iz < grid.n_z(); ++iz) {
    for (std::size_t ix = 0; ix < grid.n_x(); ++ix) {
      const cosim::GridSample s = grid.sample(grid.x()[ix], grid.z()[iz]);
      const cosim::GridSample f = bilinear(grid.x()[ix], grid.z()[iz]);
      CHECK(s.density == f.density);
      CHECK(s.p_wave_speed == f.p_wave_speed);
      CHECK(s.s_wave_speed == f.s_wave_speed);
    }
  }
  // Random points, the box's edges and corners included: the field to round-off (1e-13 relative: a few
  // operations on values of 1e3 with coordinates of 1e2..1e3).
  std::mt19937_64 random(20240611);
  std::uniform_real_distribution<double> ux(-500.0, 700.0), uz(-800.0, 0.0);
  double worst = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const double x = k == 0 ? -500.0 : k == 1 ? 700.0 : ux(random);
    const double z = k == 0 ? -800.0 : k == 1 ? 0.0 : uz(random);
    const cosim::GridSample s = grid.sample(x, z);
    const cosim::GridSample f = bilinear(x, z);
    worst = std::max({worst, std::abs(s.density - f.density) / f.density,
                      std::abs(s.p_wave_speed - f.p_wave_speed) / f.p_wave_speed,
                      std::abs(s.s_wave_speed - f.s_wave_speed) / f.s_wave_speed});
  }
  std::printf("bilinear field, 2000 points: largest relative interpolation error %.2e\n", worst);
  CHECK(worst <= 1e-13);
  // The material there is what a region of those speeds gives (Material::from_wave_speeds), bit for bit.
  const cosim::Material m = grid.material(123.0, -456.0);
  const cosim::GridSample s = grid.sample(123.0, -456.0);
  const cosim::Material r = cosim::Material::from_wave_speeds(s.density, s.p_wave_speed, s.s_wave_speed);
  CHECK(m.lambda == r.lambda);
  CHECK(m.mu == r.mu);
  CHECK(std::abs(m.p_wave_speed - s.p_wave_speed) <= 1e-12 * s.p_wave_speed);
  // Outside the grid (farther than the 1e-9 tolerance): an error naming the point and the grid's box.
  CHECK_THROWS_WITH(grid.sample(701.0, -10.0), Catch::Contains("outside the grid x in [-500, 700]"));
  CHECK_NOTHROW(grid.sample(700.0 + 1e-7, -10.0));  // 1e-7 m < 1e-9 x 1200 m: clamped onto the edge
  CHECK(grid.covers({-500.0, 700.0, -800.0, 0.0}));
  CHECK_FALSE(grid.covers({-500.0, 700.1, -800.0, 0.0}));

  // Single-precision datasets are read (as float64): the nodes hold the float values.
  cosim::testing::GridFile single = bilinear_grid();
  single.as_float32 = true;
  const fs::path path32 = fresh_path("bilinear32.h5");
  single.write(path32.string());
  const cosim::MaterialGrid grid32 = cosim::read_material_grid(path32.string());
  CHECK(grid32.sample(0.0, -500.0).p_wave_speed == static_cast<double>(static_cast<float>(bilinear(0.0, -500.0).p_wave_speed)));
}

TEST_CASE("material grid: an interface (a repeated coordinate) gives each side its own values", "[unit][grid]") {
  // The layer (ρ = 2000, vp = 2400, vs = 1385.6406) on z in [-300, 0] m over the Lamb half-space, as a
  // 2 x 4 grid with z = -300 m twice: rows 0-1 the half-space, rows 2-3 the layer.
  const cosim::Material half = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
  cosim::testing::GridFile file;
  file.x = {-1000.0, 1000.0};
  file.z = {-1000.0, -300.0, -300.0, 0.0};
  file.fill([&](double, double z) {
    return z < -300.0 ? cosim::GridSample{half.density, half.p_wave_speed, half.s_wave_speed}
                      : cosim::GridSample{2000.0, 2400.0, 1385.6406};
  });
  for (int c = 0; c < 2; ++c) {  // row 1 (z = -300, below) holds the half-space
    file.density[2 + c] = half.density;
    file.p_wave_speed[2 + c] = half.p_wave_speed;
    file.s_wave_speed[2 + c] = half.s_wave_speed;
  }
  const fs::path path = fresh_path("interface.h5");
  file.write(path.string());
  const cosim::MaterialGrid grid = cosim::read_material_grid(path.string());
  CHECK(grid.n_interfaces_z() == 1);
  const cosim::Material layer = cosim::Material::from_wave_speeds(2000.0, 2400.0, 1385.6406);
  const cosim::Material half_again = cosim::Material::from_wave_speeds(half.density, half.p_wave_speed, half.s_wave_speed);
  // Constant on each side, exactly (f0 + t (f1 − f0) with f1 = f0), and on the interface the side asked for;
  // within 1e-9 of the grid's 1000 m extent of it (GLL round-off) counts as on it.
  for (const double x : {-1000.0, -333.3, 0.0, 1000.0}) {
    CHECK(grid.material(x, -299.0).mu == layer.mu);
    CHECK(grid.material(x, -301.0).mu == half_again.mu);
    CHECK(grid.material(x, -300.0, 1, 1).mu == layer.mu);
    CHECK(grid.material(x, -300.0, 1, -1).mu == half_again.mu);
    CHECK(grid.material(x, -300.0 + 1e-10, 1, -1).mu == half_again.mu);
    CHECK(grid.material(x, -300.0 - 1e-10, 1, 1).lambda == layer.lambda);
    CHECK(grid.material(x, 0.0).density == 2000.0);
    CHECK(grid.material(x, -1000.0).density == half.density);
  }
  // Given by the same ρ, vp, vs, a grid node and a [[material.regions]] entry are the same material bit for bit.
  CHECK(layer.lambda == cosim::Material::from_wave_speeds(2000.0, 2400.0, 1385.6406).lambda);
}

TEST_CASE("material grid: bad files are refused naming the file, the dataset, the indices and (x, z)",
          "[unit][grid][bad_input]") {
  SECTION("no such file") {
    const std::string path = (kDir / "missing.h5").string();
    CHECK_THROWS_WITH(cosim::read_material_grid(path), Catch::Contains("missing.h5") && Catch::Contains("no such file"));
  }
  SECTION("not an HDF5 file") {
    const fs::path path = fresh_path("text.h5");
    std::ofstream(path) << "x,z,density\n";
    CHECK_THROWS_WITH(cosim::read_material_grid(path.string()), Catch::Contains("is not an HDF5 file"));
  }
  SECTION("a dataset missing") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.omit = {"s_wave_speed"};
    const std::string message = read_error(grid, "missing_dataset.h5");
    CHECK(contains(message, "missing_dataset.h5: no dataset '/s_wave_speed'"));
    CHECK(contains(message, "/x (nx), /z (nz)"));
  }
  SECTION("a field of the wrong rank") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.shape_fields = {20};
    const std::string message = read_error(grid, "rank.h5");
    CHECK(contains(message, "dataset '/density' has rank 1 (shape (20))"));
    CHECK(contains(message, "expected a 2-D array of shape (nz, nx)"));
  }
  SECTION("a transposed field") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.shape_fields = {5, 4};
    const std::string message = read_error(grid, "transposed.h5");
    CHECK(contains(message, "dataset '/density' has shape (5, 4); expected (nz, nx) = (4, 5)"));
  }
  SECTION("an axis of the wrong rank") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.shape_x = {5, 1};
    CHECK(contains(read_error(grid, "axis_rank.h5"), "dataset '/x' has rank 2 (shape (5, 1)): expected a 1-D array"));
  }
  SECTION("a decreasing axis") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.z = {0.0, -120.0, -500.0, -800.0};  // written from the top down
    const std::string message = read_error(grid, "decreasing.h5");
    CHECK(contains(message, "dataset '/z' is not increasing (/z[0] = 0 m, /z[1] = -120 m)"));
  }
  SECTION("a repeated end coordinate") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.x = {-500.0, -500.0, 0.0, 310.0, 700.0};
    CHECK(contains(read_error(grid, "repeated_end.h5"), "dataset '/x' repeats its first coordinate"));
  }
  SECTION("a coordinate three times") {
    cosim::testing::GridFile grid;
    grid.x = {0.0, 100.0};
    grid.z = {-300.0, -200.0, -200.0, -200.0, 0.0};
    grid.fill(bilinear);
    CHECK(contains(read_error(grid, "thrice.h5"), "has the coordinate -200 m three times (from index 1)"));
  }
  SECTION("an axis with one node") {
    cosim::testing::GridFile grid;
    grid.x = {0.0};
    grid.z = {-300.0, 0.0};
    grid.fill(bilinear);
    CHECK(contains(read_error(grid, "one_node.h5"), "dataset '/x' has 1 values: a grid needs at least 2 nodes"));
  }
  SECTION("a non-finite value") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.density[2 * 5 + 3] = std::numeric_limits<double>::quiet_NaN();
    const std::string message = read_error(grid, "nan.h5");
    CHECK(contains(message, "/density[2][3] (iz, ix) at (x, z) = (310, -120) m is nan"));
    CHECK(contains(message, "expected a finite density"));
  }
  SECTION("a density of zero") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.density[0] = 0.0;
    CHECK(contains(read_error(grid, "density.h5"), "/density[0][0] (iz, ix) at (x, z) = (-500, -800) m is 0: "
                                                   "expected density > 0"));
  }
  SECTION("a negative S speed") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.s_wave_speed[3 * 5 + 4] = -1.0;
    CHECK(contains(read_error(grid, "vs.h5"), "/s_wave_speed[3][4] (iz, ix) at (x, z) = (700, 0) m is -1: expected "
                                              "s_wave_speed > 0"));
  }
  SECTION("Poisson's ratio <= -1") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.p_wave_speed[1 * 5 + 2] = 1.1 * grid.s_wave_speed[1 * 5 + 2];  // vs < vp <= 2 vs/√3
    const std::string message = read_error(grid, "nu_low.h5");
    CHECK(contains(message, "/p_wave_speed[1][2] (iz, ix) at (x, z) = (0, -500) m"));
    CHECK(contains(message, "expected p_wave_speed > 2 s_wave_speed / sqrt(3)"));
    CHECK(contains(message, "Poisson's ratio would be <= -1"));
  }
  SECTION("Poisson's ratio above 1/2 (vp < vs)") {
    cosim::testing::GridFile grid = bilinear_grid();
    grid.p_wave_speed[5] = 0.9 * grid.s_wave_speed[5];
    CHECK(contains(read_error(grid, "nu_high.h5"), "Poisson's ratio would be above 1/2"));
  }
}

TEST_CASE("material grid: [material.grid] in a configuration, relative to the file, and its errors at the key",
          "[unit][grid][config]") {
  const fs::path dir = kDir / "configs";
  fs::create_directories(dir);
  bilinear_grid().write((dir / "model.h5").string());
  const fs::path config = dir / "grid.toml";
  std::ofstream(config) << "[material]\n[material.grid]\nfile = \"model.h5\"\n\n"
                           "[[material.regions]]\nname = \"basin\"\nzmin = -100.0\ndensity = 1800.0\n"
                           "p_wave_speed = 2000.0\ns_wave_speed = 1000.0\n";
  const cosim::MaterialModel model = parse_file(config);
  REQUIRE(model.has_grid());
  CHECK_FALSE(model.is_homogeneous());
  CHECK(model.grid().n_x() == 5);
  CHECK(contains(model.grid_source().origin, "grid.toml:3:8: key 'material.grid.file' = \"model.h5\""));
  // The grid is the background, the region overrides it.
  CHECK(model.at(0.0, -50.0).density == 1800.0);
  CHECK(model.at(0.0, -500.0).density == bilinear(0.0, -500.0).density);
  CHECK(model.origin_at(0.0, -500.0) == model.grid_source().origin);
  CHECK(model.max_p_wave_speed() == model.grid().p_wave_speed_range()[1]);
  CHECK_THROWS_WITH(model.background(), Catch::Contains("the background is the grid"));
  // The resolved TOML (the file's absolute path) reads back as the same model.
  const fs::path again = dir / "again.toml";
  std::ofstream(again) << cosim::to_toml(model);
  const cosim::MaterialModel reread = parse_file(again);
  REQUIRE(reread.has_grid());
  CHECK(reread.at(123.0, -456.0).lambda == model.at(123.0, -456.0).lambda);
  CHECK(reread.regions().size() == 1);

  SECTION("the file missing: the key, and the resolved path") {
    const std::string message = parse_error(dir / "missing.toml", "[material]\n[material.grid]\nfile = \"none.h5\"\n");
    CHECK(contains(message, "missing.toml:3:8: key 'material.grid.file' = \"none.h5\""));
    CHECK(contains(message, (dir / "none.h5").string()));
    CHECK(contains(message, "no such file"));
  }
  SECTION("a bad value in the file: the key, the dataset, the indices and (x, z)") {
    cosim::testing::GridFile bad = bilinear_grid();
    bad.s_wave_speed[7] = 0.0;
    bad.write((dir / "bad.h5").string());
    const std::string message = parse_error(dir / "bad.toml", "[material]\n[material.grid]\nfile = \"bad.h5\"\n");
    CHECK(contains(message, "bad.toml:3:8: key 'material.grid.file' = \"bad.h5\""));
    CHECK(contains(message, "/s_wave_speed[1][2] (iz, ix) at (x, z) = (0, -500) m is 0"));
  }
  SECTION("the grid and the background's own keys") {
    const std::string message = parse_error(
        dir / "both.toml", "[material]\ndensity = 2200.0\n[material.grid]\nfile = \"model.h5\"\n");
    CHECK(contains(message, "both.toml:2:11: key 'material.density'"));
    CHECK(contains(message, "the grid is the background"));
  }
  SECTION("an unknown key") {
    const std::string message = parse_error(
        dir / "unknown.toml", "[material]\n[material.grid]\nfile = \"model.h5\"\ninterpolation = \"nearest\"\n");
    CHECK(contains(message, "interpolation"));
  }
}
