// The partition of unity of the bridging zone: α1 + α2 = 1 on the patch, both ≥ α_min in the band; patches of any
// convex shape with any subset of their sides on the free surface; bad geometry refused.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/partition_of_unity.hpp"

namespace {

// Scans a box around the patch: max |α1 + α2 − 1| inside P, and checks the floors in the band.
double worst_partition_error(const cosim::PartitionOfUnity& pu, double step) {
  const auto box = pu.bounding_box();
  double worst = 0.0;
  for (double x = box[0] - 10.0; x <= box[1] + 10.0; x += step) {
    for (double z = box[2] - 10.0; z <= box[3] + 10.0; z += 0.77 * step) {
      const double sum = pu.continuum_weight(x, z) + pu.discrete_weight(x, z);
      const bool in_patch = pu.depth_in_patch(x, z) >= 0.0;
      if (in_patch) worst = std::max(worst, std::abs(sum - 1.0));
      if (in_patch && !pu.in_discrete_only_region(x, z)) {
        CHECK(pu.continuum_weight(x, z) >= pu.minimum - 1e-15);
        CHECK(pu.discrete_weight(x, z) >= pu.minimum - 1e-15);
      }
      if (!in_patch) CHECK(pu.continuum_weight(x, z) == 1.0);
    }
  }
  return worst;
}

cosim::PartitionOfUnity parse(const std::string& text) {
  const auto document = cosim::ConfigDocument::parse_string(text, "overlap.toml");
  return cosim::parse_overlap(document->root().table("coupling").table("overlap"));
}

std::string message_of(const std::string& text) {
  try {
    (void)parse(text);
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  FAIL("accepted: " << text);
  return "";
}

}  // namespace

TEST_CASE("partition of unity: ramp from Γ2 to Γ1 with a floor", "[unit][coupling]") {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(300.0, 900.0, -400.0, 0.0, {"top"});
  pu.overlap_width = 60.0;
  pu.minimum = 0.05;
  pu.validate();
  CHECK(pu.continuum_weight(250.0, -10.0) == 1.0);              // outside the patch: SEM only
  CHECK(pu.discrete_weight(250.0, -10.0) == 0.0);
  CHECK(pu.continuum_weight(300.0, -200.0) == Approx(0.95));     // on Γ2
  CHECK(pu.continuum_weight(360.0, -200.0) == Approx(0.05));     // on Γ1
  CHECK(pu.continuum_weight(330.0, -200.0) == Approx(0.5));      // mid-band
  CHECK(pu.continuum_weight(600.0, -200.0) == 0.0);              // DEM only
  CHECK(pu.in_discrete_only_region(600.0, -200.0));
  CHECK_FALSE(pu.in_discrete_only_region(600.0, -350.0));        // bottom band
  CHECK(pu.continuum_weight(600.0, -370.0) == Approx(0.5));
  // The top side is the free surface, not an interface: no band under it.
  CHECK(pu.continuum_weight(600.0, -1.0) == 0.0);
  CHECK(pu.continuum_weight(600.0, 1.0) == 1.0);                 // above it: outside
  CHECK(pu.max_depth() == Approx(300.0));                        // half the width: the sides, not the top
  const double worst = worst_partition_error(pu, 3.7);
  std::printf("max |alpha1 + alpha2 - 1| on the patch: %.3e\n", worst);
  CHECK(worst < 1e-15);
}

TEST_CASE("partition of unity: a buried patch has a band on all four sides", "[unit][coupling]") {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(300.0, 700.0, -400.0, -100.0);
  pu.overlap_width = 60.0;
  pu.validate();
  CHECK(pu.continuum_weight(500.0, -100.0) == Approx(0.95));  // the top side is Γ2 now
  CHECK(pu.continuum_weight(500.0, -130.0) == Approx(0.5));
  CHECK(pu.continuum_weight(500.0, -250.0) == 0.0);
  CHECK(pu.continuum_weight(320.0, -120.0) == Approx(0.95 - 0.9 * 20.0 / 60.0));  // the corner: the nearer side
  CHECK(pu.max_depth() == Approx(150.0));
  CHECK(worst_partition_error(pu, 3.1) < 1e-15);
}

TEST_CASE("partition of unity: a tilted fault-zone band (convex polygon), depth = distance to the interface sides",
          "[unit][coupling]") {
  // A band dipping at 60°: a parallelogram 120 m thick (measured across), its upper side on the free surface.
  const double pi = 3.14159265358979323846, dip = 60.0 * pi / 180.0;
  const double thickness = 120.0, length = 400.0;
  const double dx = thickness / std::sin(dip);  // horizontal width at the surface
  const double bx = -length * std::cos(dip), bz = -length * std::sin(dip);  // down-dip vector
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::polygon(
      {{500.0 + bx, bz}, {500.0 + dx + bx, bz}, {500.0 + dx, 0.0}, {500.0, 0.0}}, {2});
  pu.overlap_width = 30.0;
  pu.validate();
  CHECK(pu.max_depth() == Approx(60.0));  // half the thickness: the disc touching both long sides
  // A point on the band's centre line, 200 m down dip: depth = half the thickness.
  const double cx = 500.0 + 0.5 * dx + 0.5 * bx, cz = 0.5 * bz;
  CHECK(pu.depth_in_patch(cx, cz) == Approx(60.0));
  CHECK(pu.in_discrete_only_region(cx, cz));
  // 10 m inside the hanging-wall side (side 3, from (500, 0) down dip), measured along its inward normal.
  const double nx = std::sin(dip), nz = -std::cos(dip);  // inward normal of side 3
  const double px = 500.0 + 0.25 * bx + 10.0 * nx, pz = 0.25 * bz + 10.0 * nz;
  CHECK(pu.depth_in_patch(px, pz) == Approx(10.0));
  CHECK(pu.continuum_weight(px, pz) == Approx(0.95 - 0.9 * 10.0 / 30.0));
  CHECK(worst_partition_error(pu, 2.3) < 1e-15);
  CHECK_THROWS_WITH([&] {
    cosim::PartitionOfUnity wide = pu;
    wide.overlap_width = 61.0;
    wide.validate();
  }(), Catch::Contains("leaves no DEM-only region") && Catch::Contains("from its interface sides"));
}

TEST_CASE("partition of unity: bad geometry is refused", "[unit][coupling]") {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(0.0, 100.0, -100.0, 0.0, {"top"});
  pu.overlap_width = 60.0;
  CHECK_THROWS_WITH(pu.validate(), Catch::Contains("leaves no DEM-only region"));
  pu.overlap_width = 20.0;
  pu.minimum = 0.5;
  CHECK_THROWS_WITH(pu.validate(), Catch::Contains("must be in (0, 0.5)"));
  pu.profile = cosim::WeightProfile::constant;
  pu.constant_value = 1.0;
  CHECK_THROWS_WITH(pu.validate(), Catch::Contains("must be in (0, 1)"));
  // Not convex; clockwise; every side on the free surface.
  cosim::PartitionOfUnity dart =
      cosim::PartitionOfUnity::polygon({{0.0, -100.0}, {100.0, -100.0}, {50.0, -60.0}, {100.0, 0.0}, {0.0, 0.0}});
  dart.overlap_width = 10.0;
  CHECK_THROWS_WITH(dart.validate(), Catch::Contains("not convex"));
  cosim::PartitionOfUnity clockwise =
      cosim::PartitionOfUnity::polygon({{0.0, 0.0}, {100.0, 0.0}, {100.0, -100.0}, {0.0, -100.0}});
  clockwise.overlap_width = 10.0;
  CHECK_THROWS_WITH(clockwise.validate(), Catch::Contains("counter-clockwise"));
  cosim::PartitionOfUnity all_free = cosim::PartitionOfUnity::rectangle(0.0, 100.0, -100.0, 0.0,
                                                                         {"top", "bottom", "left", "right"});
  all_free.overlap_width = 10.0;
  CHECK_THROWS_WITH(all_free.validate(), Catch::Contains("at least one must face the SEM"));
}

TEST_CASE("partition of unity: [coupling.overlap] keys, file, line and fix", "[unit][coupling][config]") {
  const std::string rectangle = "[coupling.overlap]\nxmin = 0.0\nxmax = 100.0\nzmin = -100.0\nzmax = 0.0\nwidth = 20.0\n";
  CHECK(parse(rectangle).multipliers == cosim::MultiplierPlacement::band);  // the default: tied over the band
  CHECK(parse(rectangle + "multipliers = \"band\"\n").multipliers == cosim::MultiplierPlacement::band);
  CHECK_THAT(message_of(rectangle + "multipliers = \"everywhere\"\n"),
             Catch::Contains("overlap.toml:7") && Catch::Contains("multipliers") && Catch::Contains("band"));
  // No side on the free surface unless listed.
  const cosim::PartitionOfUnity buried = parse(rectangle);
  CHECK(buried.free_surface == std::vector<bool>{false, false, false, false});
  const cosim::PartitionOfUnity surface = parse(rectangle + "free_surface = [\"top\"]\n");
  CHECK(surface.free_surface == std::vector<bool>{false, false, true, false});
  CHECK_THAT(message_of(rectangle + "free_surface = [\"up\"]\n"),
             Catch::Contains("free_surface") && Catch::Contains("\"up\"") && Catch::Contains("top"));
  // The former key is refused with its replacement.
  CHECK_THAT(message_of(rectangle + "top_on_free_surface = true\n"),
             Catch::Contains("overlap.toml:7") && Catch::Contains("free_surface = [\"top\"]"));
  // A band wider than half the patch: the key and the depth.
  CHECK_THAT(message_of("[coupling.overlap]\nxmin = 0.0\nxmax = 100.0\nzmin = -100.0\nzmax = 0.0\nwidth = 50.0\n"),
             Catch::Contains("overlap.toml:6") && Catch::Contains("width") && Catch::Contains("50 m"));
  // A polygon: side numbers on the free surface; not convex is refused at its vertices.
  const std::string polygon = "[coupling.overlap]\ntype = \"polygon\"\nwidth = 10.0\nfree_surface = [2]\n"
                              "[[coupling.overlap.vertices]]\nx = 0.0\nz = -100.0\n"
                              "[[coupling.overlap.vertices]]\nx = 100.0\nz = -100.0\n"
                              "[[coupling.overlap.vertices]]\nx = 150.0\nz = 0.0\n"
                              "[[coupling.overlap.vertices]]\nx = 50.0\nz = 0.0\n";
  const cosim::PartitionOfUnity tilted = parse(polygon);
  CHECK(tilted.free_surface == std::vector<bool>{false, false, true, false});
  CHECK(tilted.n_sides() == 4);
  CHECK_THAT(message_of("[coupling.overlap]\ntype = \"polygon\"\nwidth = 10.0\nfree_surface = [4]\n"
                        "[[coupling.overlap.vertices]]\nx = 0.0\nz = 0.0\n[[coupling.overlap.vertices]]\nx = 1.0\nz = 0.0\n"
                        "[[coupling.overlap.vertices]]\nx = 1.0\nz = 1.0\n[[coupling.overlap.vertices]]\nx = 0.0\nz = 1.0\n"),
             Catch::Contains("free_surface") && Catch::Contains("[0, 3]"));
  CHECK_THAT(message_of("[coupling.overlap]\ntype = \"polygon\"\nwidth = 1.0\n"
                        "[[coupling.overlap.vertices]]\nx = 0.0\nz = 0.0\n[[coupling.overlap.vertices]]\nx = 10.0\nz = 0.0\n"
                        "[[coupling.overlap.vertices]]\nx = 5.0\nz = 2.0\n[[coupling.overlap.vertices]]\nx = 10.0\nz = 10.0\n"
                        "[[coupling.overlap.vertices]]\nx = 0.0\nz = 10.0\n"),
             Catch::Contains("vertices") && Catch::Contains("not convex"));
}
