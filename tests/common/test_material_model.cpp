// A medium that varies in space (common/include/cosim/common/material_model.hpp): layers and convex polygons
// over a background, the later region winning; materials given by moduli or by wave speeds; every bad input
// refused with the file, the line, the key and the fix.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/material_model.hpp"

namespace {

const char* const kBackground = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
)";

cosim::MaterialModel parse(const std::string& text) {
  auto document = cosim::ConfigDocument::parse_string(text, "test.toml");
  cosim::ConfigTable root = document->root();
  cosim::MaterialModel model = cosim::parse_material_model(root.table("material"), "test.toml [material]");
  root.finish();
  return model;
}

std::string error_of(const std::string& text) {
  try {
    (void)parse(text);
  } catch (const cosim::ConfigError& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

}  // namespace

TEST_CASE("material model: a layer and a basin over the background, the later region winning", "[unit][config]") {
  const cosim::MaterialModel model = parse(std::string(kBackground) + R"(
[[material.regions]]
name = "sediments"
zmin = -300.0
zmax = 0.0
density = 2000.0
p_wave_speed = 2400.0
s_wave_speed = 1385.6406

[[material.regions]]
name = "basin"
density = 1800.0
young_modulus = 2.0e9
poisson_ratio = 0.3
[[material.regions.vertices]]
x = 100.0
z = 0.0
[[material.regions.vertices]]
x = -100.0
z = 0.0
[[material.regions.vertices]]
x = 0.0
z = -100.0
)");
  REQUIRE(model.regions().size() == 2);
  CHECK_FALSE(model.is_homogeneous());
  // Given by wave speeds, the layer's material reproduces them (through E and ν) to round-off.
  const cosim::Material& layer = model.regions()[0].material;
  std::printf("layer: vp = %.10f m/s, vs = %.10f m/s, nu = %.12f\n", layer.p_wave_speed, layer.s_wave_speed,
              layer.poisson_ratio);
  CHECK(std::abs(layer.p_wave_speed - 2400.0) <= 1e-12 * 2400.0);
  CHECK(std::abs(layer.s_wave_speed - 1385.6406) <= 1e-12 * 1385.6406);
  CHECK(std::abs(layer.mu - 2000.0 * 1385.6406 * 1385.6406) <= 1e-12 * layer.mu);

  CHECK(model.region_at(500.0, -100.0) == 0);   // in the layer, outside the basin
  CHECK(model.region_at(0.0, -50.0) == 1);      // in the basin, which overrides the layer
  CHECK(model.region_at(0.0, -100.0) == 1);     // the basin's lowest vertex: boundaries belong to the region
  CHECK(model.region_at(0.0, -300.0) == 0);     // the layer's base
  CHECK(model.region_at(0.0, -300.5) == -1);    // below it: the background
  CHECK(model.at(0.0, -1000.0).density == 2200.0);
  CHECK(model.origin_at(0.0, -50.0).find("'basin'") != std::string::npos);
  CHECK(model.origin_at(0.0, -1000.0) == "test.toml [material]");
  CHECK(model.max_p_wave_speed() == model.background().p_wave_speed);
  // The polygon was given clockwise: stored counter-clockwise.
  const auto& p = model.regions()[1].polygon;
  const double twice_area = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
  CHECK(twice_area > 0.0);

  // The resolved TOML reads back as the same model.
  const cosim::MaterialModel again = parse(cosim::to_toml(model));
  REQUIRE(again.regions().size() == 2);
  CHECK(again.regions()[0].material.lambda == layer.lambda);
  CHECK(again.regions()[0].material.mu == layer.mu);
  CHECK(*again.regions()[0].zmin == -300.0);
  CHECK(again.region_at(0.0, -50.0) == 1);
}

TEST_CASE("material model: bad regions are refused with the file, line, key and fix", "[unit][config][bad_input]") {
  const std::string base(kBackground);
  SECTION("a layer upside down") {
    const std::string message = error_of(base + "[[material.regions]]\nzmin = 0.0\nzmax = -300.0\n"
                                                "density = 2000.0\nyoung_modulus = 1e9\npoisson_ratio = 0.25\n");
    CHECK(contains(message, "test.toml:"));
    CHECK(contains(message, "zmax"));
    CHECK(contains(message, "expected zmax > zmin"));
  }
  SECTION("a region with no extent") {
    const std::string message =
        error_of(base + "[[material.regions]]\ndensity = 2000.0\nyoung_modulus = 1e9\npoisson_ratio = 0.25\n");
    CHECK(contains(message, "zmin, zmax or both"));
  }
  SECTION("a polygon that is not convex") {
    std::string text = base + "[[material.regions]]\ndensity = 2000.0\nyoung_modulus = 1e9\npoisson_ratio = 0.25\n";
    for (const char* vertex : {"0.0\nz = 0.0", "100.0\nz = 0.0", "50.0\nz = -10.0", "100.0\nz = -100.0",
                               "0.0\nz = -100.0"}) {
      text += std::string("[[material.regions.vertices]]\nx = ") + vertex + "\n";
    }
    const std::string message = error_of(text);
    CHECK(contains(message, "vertices"));
    CHECK(contains(message, "not convex at the vertex (50, -10) m"));
    CHECK(contains(message, "split the region"));
  }
  SECTION("a layer that is also a polygon") {
    std::string text = base + "[[material.regions]]\nzmax = 0.0\ndensity = 2000.0\nyoung_modulus = 1e9\n"
                              "poisson_ratio = 0.25\n";
    for (const char* vertex : {"0.0\nz = 0.0", "100.0\nz = 0.0", "0.0\nz = -100.0"}) {
      text += std::string("[[material.regions.vertices]]\nx = ") + vertex + "\n";
    }
    CHECK(contains(error_of(text), "not both"));
  }
  SECTION("wave speeds with a Poisson's ratio below -1") {
    const std::string message = error_of(base + "[[material.regions]]\nzmax = 0.0\ndensity = 2000.0\n"
                                                "p_wave_speed = 1000.0\ns_wave_speed = 1000.0\n");
    CHECK(contains(message, "p_wave_speed"));
    CHECK(contains(message, "2 s_wave_speed / sqrt(3)"));
  }
  SECTION("moduli and wave speeds both") {
    const std::string message = error_of(base + "[[material.regions]]\nzmax = 0.0\ndensity = 2000.0\n"
                                                "young_modulus = 1e9\npoisson_ratio = 0.25\np_wave_speed = 2400.0\n"
                                                "s_wave_speed = 1385.0\n");
    CHECK(contains(message, "not both"));
  }
  SECTION("a negative density") {
    const std::string message = error_of(base + "[[material.regions]]\nzmax = 0.0\ndensity = -2000.0\n"
                                                "young_modulus = 1e9\npoisson_ratio = 0.25\n");
    CHECK(contains(message, "density"));
  }
  SECTION("Poisson's ratio of an incompressible solid") {
    const std::string message = error_of(base + "[[material.regions]]\nzmax = 0.0\ndensity = 2000.0\n"
                                                "young_modulus = 1e9\npoisson_ratio = 0.5\n");
    CHECK(contains(message, "poisson_ratio"));
  }
  SECTION("an unknown key") {
    const std::string message = error_of(base + "[[material.regions]]\nzmax = 0.0\ndensity = 2000.0\n"
                                                "young_modulus = 1e9\npoisson_ratio = 0.25\nthickness = 3.0\n");
    CHECK(contains(message, "thickness"));
  }
}

TEST_CASE("material model: a region by Gmsh physical surface, and what it cannot be", "[unit][config]") {
  const cosim::MaterialModel model = parse(std::string(kBackground) + R"(
[[material.regions]]
name = "basin"
physical_surface = "basin"
density = 1800.0
p_wave_speed = 2000.0
s_wave_speed = 1000.0
)");
  REQUIRE(model.regions().size() == 1);
  const cosim::MaterialRegion& region = model.regions().front();
  CHECK(region.is_physical_surface());
  CHECK(region.physical_surface == "basin");
  CHECK(region.describe() == "the Gmsh physical surface 'basin'");
  CHECK(contains(region.physical_surface_origin, "test.toml:9:20: key 'material.regions[0].physical_surface' = \"basin\""));
  CHECK(model.has_physical_surfaces());
  // A set of elements has no shape: questions from (x, z) alone are refused (the SEM answers them from its mesh).
  CHECK_THROWS_WITH(model.region_at(0.0, 0.0), Catch::Contains("is a Gmsh physical surface"));
  CHECK_THROWS_AS(model.at(0.0, 0.0), cosim::Error);
  // The resolved TOML keeps it.
  const cosim::MaterialModel again = parse(cosim::to_toml(model));
  REQUIRE(again.regions().size() == 1);
  CHECK(again.regions().front().physical_surface == "basin");
  CHECK(again.regions().front().material.mu == region.material.mu);
}

TEST_CASE("material model: a physical-surface region with a geometry too, or without a name, is refused",
          "[unit][config][bad_input]") {
  const std::string base = std::string(kBackground) + "[[material.regions]]\ndensity = 2000.0\nyoung_modulus = 1e9\n"
                                                      "poisson_ratio = 0.25\n";
  SECTION("a physical surface and a layer") {
    const std::string message = error_of(base + "physical_surface = \"basin\"\nzmax = -10.0\n");
    CHECK(contains(message, "test.toml:10:20: key 'material.regions[0].physical_surface' = \"basin\""));
    CHECK(contains(message, "a Gmsh physical surface or a shape, not both: remove 'zmax' or 'physical_surface'"));
  }
  SECTION("a physical surface and a polygon") {
    std::string text = base + "physical_surface = \"2\"\n";
    for (const char* vertex : {"0.0\nz = 0.0", "100.0\nz = 0.0", "0.0\nz = -100.0"}) {
      text += std::string("[[material.regions.vertices]]\nx = ") + vertex + "\n";
    }
    CHECK(contains(error_of(text), "remove 'vertices' or 'physical_surface'"));
  }
  SECTION("an empty name") {
    const std::string message = error_of(base + "physical_surface = \"\"\n");
    CHECK(contains(message, "key 'material.regions[0].physical_surface'"));
    CHECK(contains(message, "2-D physical group"));
  }
  SECTION("not a string") {
    CHECK(contains(error_of(base + "physical_surface = 3\n"), "physical_surface"));
  }
}
