// A DEM patch anywhere (issue 11), as a user runs it (`coupler run`, real processes): what is refused and how.
// Bad geometry (a free-surface side that is not on the free surface and the converse, a patch outside the mesh, a
// polygon that is not convex, a band wider than the patch allows, a band that holds no particle), the patch or the
// material given twice and differing, a source where the models share the medium: each stops the run before the
// first time level, non-zero, naming the file (and line where it has one), the key and the fix.
#include <catch2/catch.hpp>

#include <string>

#include "../support/run_program.hpp"

namespace {

using cosim::testing::contains;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// tests/coupler/lamb_coupled_tiny.toml (a surface patch [200, 400] x [-100, 0] m in a 1200 x 400 m SEM, a 5 m
// lattice) with `from` replaced by `to`.
std::string tiny(const std::string& from = "", const std::string& to = "") {
  std::string text = read_file(std::string(COSIM_SOURCE_DIR) + "/tests/coupler/lamb_coupled_tiny.toml");
  if (!from.empty()) {
    const auto at = text.find(from);
    REQUIRE(at != std::string::npos);
    text.replace(at, from.size(), to);
  }
  return text;
}

cosim::testing::ExecResult run(const std::string& name, const std::string& text) {
  return cosim::testing::run_on_config("coupler run", "test_patch_geometry", text, name);
}

const char* kOverlapTop = "zmax = 0.0\nfree_surface = [\"top\"]     # the patch's top side lies on the free surface z = 0: no band along it";

}  // namespace

TEST_CASE("patch geometry: the free-surface sides are checked against the SEM mesh", "[integration][coupler]") {
  // A buried patch whose top side is said to be on the free surface: the former default's silent crack.
  // Its DEM receiver is moved inside the patch, so that the only error is the one under test (the participants
  // check their sections concurrently, and the first to fail would otherwise depend on timing).
  std::string buried_text = tiny(kOverlapTop, "zmax = -20.0\nfree_surface = [\"top\"]");
  const std::string dem_receiver = "x = 300.0\nz = 0.0";
  REQUIRE(buried_text.rfind(dem_receiver) != std::string::npos);
  buried_text.replace(buried_text.rfind(dem_receiver), dem_receiver.size(), "x = 300.0\nz = -50.0");
  const auto buried_top = run("buried_top", buried_text);
  CHECK(buried_top.exit_code != 0);
  CHECK(contains(buried_top.output, "buried_top.toml: [coupling.overlap]"));
  CHECK(contains(buried_top.output, "free_surface lists the patch's side 'top' from (400, -20) to (200, -20) m"));
  CHECK(contains(buried_top.output, "remove it from free_surface"));
  // A surface patch whose top side is not listed: it would be an interface with nothing above it.
  const auto unlisted = run("unlisted", tiny(kOverlapTop, "zmax = 0.0"));
  CHECK(unlisted.exit_code != 0);
  CHECK(contains(unlisted.output, "the patch's side 'top'"));
  CHECK(contains(unlisted.output, "its free surface"));
  CHECK(contains(unlisted.output, "list it in [coupling.overlap] free_surface = [\"top\"]"));
  // The former key is refused with its replacement and its line.
  const auto former = run("former", tiny(kOverlapTop, "zmax = 0.0\ntop_on_free_surface = true"));
  CHECK(former.exit_code != 0);
  CHECK(contains(former.output, "former.toml:18"));
  CHECK(contains(former.output, "replaced by free_surface = [\"top\"]"));
}

TEST_CASE("patch geometry: a patch outside the mesh, not convex, or with a band too wide or empty is refused",
          "[integration][coupler]") {
  const auto outside = run("outside", tiny("xmax = 400.0\nzmin = -100.0", "xmax = 900.0\nzmin = -100.0"));
  CHECK(outside.exit_code != 0);
  CHECK(contains(outside.output, "outside.toml: [coupling.overlap]: the patch the rectangle [200, 900] x [-100, 0] m"));
  CHECK(contains(outside.output, "is not inside the SEM mesh (x in [-400, 800]"));
  CHECK(contains(outside.output, "move the patch into the mesh"));
  // A dart: not convex. The polygon's own keys replace the rectangle's.
  const std::string dart = "type = \"polygon\"\nfree_surface = [3]\n"
                           "[[coupling.overlap.vertices]]\nx = 200.0\nz = -100.0\n"
                           "[[coupling.overlap.vertices]]\nx = 300.0\nz = -60.0\n"
                           "[[coupling.overlap.vertices]]\nx = 400.0\nz = -100.0\n"
                           "[[coupling.overlap.vertices]]\nx = 400.0\nz = 0.0\n"
                           "[[coupling.overlap.vertices]]\nx = 200.0\nz = 0.0\n[coupling.overlap.more]\n";
  std::string text = tiny("xmin = 200.0\nxmax = 400.0\nzmin = -100.0\n" + std::string(kOverlapTop), "");
  const auto participants = text.find("[coupling.participants]");
  text.insert(participants, dart.substr(0, dart.find("[coupling.overlap.more]")));
  // The keys of [coupling.overlap] that follow the width stay above the vertex tables.
  const auto not_convex = run("not_convex", text);
  CHECK(not_convex.exit_code != 0);
  CHECK(contains(not_convex.output, "not_convex.toml:"));
  CHECK(contains(not_convex.output, "'coupling.overlap.vertices'"));
  CHECK(contains(not_convex.output, "not convex"));
  // A band as wide as half the patch: no DEM-only region.
  const auto wide = run("wide", tiny("width = 40.0", "width = 100.0"));
  CHECK(wide.exit_code != 0);
  CHECK(contains(wide.output, "wide.toml:19"));
  CHECK(contains(wide.output, "'coupling.overlap.width' = 100"));
  CHECK(contains(wide.output, "leaves no DEM-only region"));
  // A band so thin that no lattice row lies in it along the bottom (rows every 4.33 m from z = 0: the lowest at
  // -99.59 m, 0.41 m above the bottom side).
  const auto empty = run("empty_band", tiny("width = 40.0", "width = 0.3"));
  CHECK(empty.exit_code != 0);
  CHECK(contains(empty.output, "empty_band.toml: [coupling.overlap] width = 0.3 m: the band along the patch's side "
                               "'bottom'"));
  CHECK(contains(empty.output, "holds no DEM particle"));
  CHECK(contains(empty.output, "widen the band"));
}

TEST_CASE("patch geometry: the patch and the material are said once or checked", "[integration][coupler]") {
  // The DEM's region, when given, must be the patch: a region 100 m wider is refused with both tables.
  const std::string region = "[dem.packing.region]\ntype = \"rectangle\"\nxmin = 200.0\nxmax = 500.0\nzmin = -100.0\n"
                             "zmax = 0.0\n\n";
  std::string text = tiny();
  text.insert(text.find("[[dem.receivers]]") != std::string::npos ? text.find("[[dem.receivers]]") : text.size(), region);
  const auto wider = run("wider_region", text);
  CHECK(wider.exit_code != 0);
  CHECK(contains(wider.output, "wider_region.toml:"));
  CHECK(contains(wider.output, "[packing.region] of the DEM is the polygon (200, -100) (500, -100) (500, 0) (200, 0) m"));
  CHECK(contains(wider.output, "[coupling.overlap] is the rectangle [200, 400] x [-100, 0] m"));
  CHECK(contains(wider.output, "remove [packing.region]"));
  // The same region as the patch is accepted (the patch said twice, and agreeing).
  std::string same = tiny();
  std::string same_region = region;
  same_region.replace(same_region.find("xmax = 500.0"), 12, "xmax = 400.0");
  same.insert(same.find("[[dem.receivers]]") != std::string::npos ? same.find("[[dem.receivers]]") : same.size(),
              same_region);
  CHECK(run("same_region", same).exit_code == 0);
  // A DEM of another Young's modulus: the coupler names both values and where they come from.
  std::string stiffer = tiny();
  const auto dem_material = stiffer.find("[dem.material]");
  REQUIRE(dem_material != std::string::npos);
  stiffer.replace(stiffer.find("young_modulus = 18.8e9", dem_material), 22, "young_modulus = 30.0e9");
  const auto mismatch = run("stiffer", stiffer);
  CHECK(mismatch.exit_code != 0);
  CHECK(contains(mismatch.output, "the two models describe different media where they are tied"));
  CHECK(contains(mismatch.output, "'dem' has density 2200 kg/m^3, E = 3e+10 Pa, nu = 0.25"));
  CHECK(contains(mismatch.output, "'sem' has density 2200 kg/m^3, E = 1.88e+10 Pa, nu = 0.25"));
  CHECK(contains(mismatch.output, "stiffer.toml:"));
  CHECK(contains(mismatch.output, "[dem.material]"));
  CHECK(contains(mismatch.output, "[sem.material]"));
  CHECK(contains(mismatch.output, "make the two materials agree"));
}

TEST_CASE("patch geometry: a source where the models share the medium is refused", "[integration][coupler]") {
  // The SEM's source inside the patch.
  const auto sem_source = run("sem_source", tiny("[sem.source]\ntype = \"ricker\"\nx = 0.0\nz = 0.0",
                                                 "[sem.source]\ntype = \"ricker\"\nx = 300.0\nz = -50.0"));
  CHECK(sem_source.exit_code != 0);
  CHECK(contains(sem_source.output, "sem_source.toml: the SEM's source at (x, z) = (300, -50) m lies in the DEM patch"));
  CHECK(contains(sem_source.output, "give the source to the DEM"));
  // The DEM's source in the band (10 m from the bottom side, the band is 40 m).
  std::string dem_band = tiny("[sem.source]\ntype = \"ricker\"", "[dem.source]\ntype = \"ricker\"");
  dem_band.replace(dem_band.find("x = 0.0\nz = 0.0"), 15, "x = 300.0\nz = -90.0");
  const auto in_band = run("dem_source_band", dem_band);
  CHECK(in_band.exit_code != 0);
  CHECK(contains(in_band.output, "the DEM's source at (x, z) = (300, -90) m lies in the bridging band"));
  CHECK(contains(in_band.output, "put it in the DEM-only region"));
}
