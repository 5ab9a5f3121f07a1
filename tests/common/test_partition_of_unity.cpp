// The partition of unity of the bridging zone: α1 + α2 = 1 on the patch, both ≥ α_min in the band.
#include <catch2/catch.hpp>

#include <cstdio>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/coupling_config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/partition_of_unity.hpp"

TEST_CASE("partition of unity: ramp from Γ2 to Γ1 with a floor", "[unit][coupling]") {
  cosim::PartitionOfUnity pu;
  pu.xmin = 300.0;
  pu.xmax = 900.0;
  pu.zmin = -400.0;
  pu.zmax = 0.0;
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
  double worst = 0.0;
  for (double x = 290.0; x <= 910.0; x += 3.7) {
    for (double z = -410.0; z <= 0.0; z += 2.9) {
      const double sum = pu.continuum_weight(x, z) + pu.discrete_weight(x, z);
      const bool in_patch = pu.depth_in_patch(x, z) >= 0.0;
      if (in_patch) worst = std::max(worst, std::abs(sum - 1.0));
      if (in_patch && !pu.in_discrete_only_region(x, z)) {
        CHECK(pu.continuum_weight(x, z) >= 0.05 - 1e-15);
        CHECK(pu.discrete_weight(x, z) >= 0.05 - 1e-15);
      }
    }
  }
  std::printf("max |alpha1 + alpha2 - 1| on the patch: %.3e\n", worst);
  CHECK(worst < 1e-15);
}

TEST_CASE("partition of unity: bad geometry is refused", "[unit][coupling]") {
  cosim::PartitionOfUnity pu;
  pu.xmin = 0.0;
  pu.xmax = 100.0;
  pu.zmin = -100.0;
  pu.zmax = 0.0;
  pu.overlap_width = 60.0;
  CHECK_THROWS_WITH(pu.validate(), Catch::Contains("leaves no DEM-only region"));
  pu.overlap_width = 20.0;
  pu.minimum = 0.5;
  CHECK_THROWS_WITH(pu.validate(), Catch::Contains("must be in (0, 0.5)"));
  pu.profile = cosim::WeightProfile::constant;
  pu.constant_value = 1.0;
  CHECK_THROWS_WITH(pu.validate(), Catch::Contains("must be in (0, 1)"));
}

TEST_CASE("partition of unity: [coupling.overlap] multipliers = \"edges\" | \"band\"", "[unit][coupling][config]") {
  const std::string geometry = "[coupling.overlap]\nxmin = 0.0\nxmax = 100.0\nzmin = -100.0\nzmax = 0.0\nwidth = 20.0\n";
  auto parse = [&](const std::string& extra) {
    const auto document = cosim::ConfigDocument::parse_string(geometry + extra, "overlap.toml");
    return cosim::parse_overlap(document->root().table("coupling").table("overlap"));
  };
  CHECK(parse("").multipliers == cosim::MultiplierPlacement::edges);  // the seed's and DESIGN's default
  CHECK(parse("multipliers = \"edges\"\n").multipliers == cosim::MultiplierPlacement::edges);
  CHECK(parse("multipliers = \"band\"\n").multipliers == cosim::MultiplierPlacement::band);
  try {
    (void)parse("multipliers = \"everywhere\"\n");
    FAIL("an unknown placement was accepted");
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    CHECK_THAT(error.what(), Catch::Contains("overlap.toml:7") && Catch::Contains("multipliers") &&
                                 Catch::Contains("band"));
  }
}
