// The SEM on meshes made by the `gmsh` command: curved (order-2) quadrangles under a sinusoidal free surface
// (the example configs/gmsh_topography.{geo,toml}) conserve energy, closed or with Stacey edges; a flat Gmsh
// mesh equal to a structured one gives the structured run's seismograms; Gmsh's ASCII and binary outputs read
// the same. Needs gmsh (scripts/install_deps.sh installs it): without it these tests fail, they never skip.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/sem/gmsh_mesh.hpp"
#include "cosim/sem/sem_model.hpp"
#include "cosim/sem/sem_run.hpp"
#include "../support/results_record.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::path(COSIM_BINARY_DIR) / "test_gmsh_run";

void require_gmsh() {
  static const bool found = std::system("command -v gmsh > /dev/null 2>&1") == 0;
  if (!found) {
    FAIL("the `gmsh` command is not installed: install it (apt-get install -y --no-install-recommends gmsh, or "
         "sudo bash scripts/install_deps.sh) to run the Gmsh tests");
  }
}

// Runs gmsh on `geo` (a file) and writes `msh`; `extra` e.g. "-bin". Fails the test with gmsh's log on error.
void run_gmsh(const fs::path& geo, const fs::path& msh, const std::string& extra = "") {
  require_gmsh();
  const fs::path log = msh.string() + ".log";
  const std::string command = "gmsh -2 -format msh41 " + extra + " -o '" + msh.string() + "' '" + geo.string() +
                              "' > '" + log.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
    std::ifstream in(log);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    FAIL("gmsh failed (" << command << "):\n" << text);
  }
}

std::string read_file(const fs::path& file) {
  std::ifstream in(file);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

cosim::sem::SemConfig config_in(const fs::path& file, const std::string& text) {
  std::ofstream(file) << text;
  return cosim::sem::load_sem_config(file.string());
}

const char* kMaterial = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
)";

// ½ vᵀMv + ½ uᵀKu − dt²/8 aᵀMa, the exact invariant of central differences without damping or force
// (test_sem_model.cpp).
double shadow_energy(const cosim::sem::SemModel& model) {
  const auto& a = model.integrator().acceleration();
  const auto& m = model.elastic_operator().mass();
  double ama = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) ama += a[i] * a[i] * m[i / 2];
  const double dt = model.time_step();
  return model.energy().total_mechanical() - dt * dt / 8.0 * ama;
}

// The example's mesh, generated from configs/gmsh_topography.geo into kDir next to a copy of the example.
fs::path topography_config() {
  fs::create_directories(kDir);
  const fs::path msh = kDir / "gmsh_topography.msh";
  if (!fs::exists(msh)) run_gmsh(fs::path(COSIM_SOURCE_DIR) / "configs" / "gmsh_topography.geo", msh);
  const fs::path config = kDir / "gmsh_topography.toml";
  fs::copy_file(fs::path(COSIM_SOURCE_DIR) / "configs" / "gmsh_topography.toml", config,
                fs::copy_options::overwrite_existing);
  return config;
}

}  // namespace

TEST_CASE("Gmsh topography (order 2): the example mesh, ASCII and binary, and its energy balance with Stacey edges",
          "[integration][gmsh]") {
  const fs::path file = topography_config();
  cosim::sem::SemConfig config = cosim::sem::load_sem_config(file.string());
  const cosim::sem::GmshMesh& mesh = *config.gmsh_mesh->mesh;
  int n_free = 0, n_absorbing = 0;
  for (const auto& edge : mesh.mesh.boundary_edges) (edge.tag == cosim::sem::BoundaryTag::free_surface ? n_free : n_absorbing)++;
  std::printf("gmsh_topography.msh: %d quadrangles of order %d, %d vertices; %d free and %d absorbing edges\n",
              mesh.mesh.n_elements(), mesh.order, mesh.mesh.n_vertices(), n_free, n_absorbing);
  CHECK(mesh.order == 2);
  CHECK(mesh.mesh.n_elements() > 50);
  CHECK(n_free > 10);

  // Gmsh's binary output of the same geometry reads to the same mesh.
  const fs::path binary = kDir / "gmsh_topography.bin.msh";
  run_gmsh(fs::path(COSIM_SOURCE_DIR) / "configs" / "gmsh_topography.geo", binary, "-bin");
  const cosim::sem::GmshMesh from_binary = cosim::sem::read_gmsh_mesh(binary.string(), config.gmsh_mesh->groups, 4);
  CHECK(from_binary.binary);
  REQUIRE(from_binary.mesh.vertices.size() == mesh.mesh.vertices.size());
  REQUIRE(from_binary.mesh.curved_nodes.size() == mesh.mesh.curved_nodes.size());
  CHECK(from_binary.mesh.elements == mesh.mesh.elements);
  CHECK(from_binary.element_tags == mesh.element_tags);
  CHECK(from_binary.mesh.boundary_edges.size() == mesh.mesh.boundary_edges.size());
  // The ASCII file carries 16 significant digits, the binary one all 17: equal to ~1e-16 relative.
  double difference = 0.0;
  for (std::size_t v = 0; v < mesh.mesh.vertices.size(); ++v) {
    for (std::size_t c = 0; c < 2; ++c) {
      difference = std::max(difference, std::abs(from_binary.mesh.vertices[v][c] - mesh.mesh.vertices[v][c]));
    }
  }
  for (std::size_t e = 0; e < mesh.mesh.curved_nodes.size(); ++e) {
    for (std::size_t k = 0; k < 5; ++k) {
      for (std::size_t c = 0; c < 2; ++c) {
        difference =
            std::max(difference, std::abs(from_binary.mesh.curved_nodes[e][k][c] - mesh.mesh.curved_nodes[e][k][c]));
      }
    }
  }
  std::printf("  ASCII and binary Gmsh files: same topology, node coordinates within %.2e m\n", difference);
  CHECK(difference < 1e-9);

  // GLL points of the free edges lie on the surface z = 30 sin(2π x / 400) up to the quadratic interpolation
  // of Gmsh's spline (a few cm at most on ~40 m edges).
  const cosim::sem::SemModel geometry(config);
  const auto& sm = geometry.mesh();
  const int n = sm.degree();
  double off_surface = 0.0;
  for (const auto& edge : mesh.mesh.boundary_edges) {
    if (edge.tag != cosim::sem::BoundaryTag::free_surface) continue;
    for (int k = 0; k <= n; ++k) {
      const int i = edge.local_edge == 0 ? k : edge.local_edge == 1 ? n : edge.local_edge == 2 ? n - k : 0;
      const int j = edge.local_edge == 0 ? 0 : edge.local_edge == 1 ? k : edge.local_edge == 2 ? n : n - k;
      const auto g = static_cast<std::size_t>(sm.global_index(edge.element, i, j));
      off_surface = std::max(off_surface, std::abs(sm.z()[g] - 30.0 * std::sin(2.0 * M_PI * sm.x()[g] / 400.0)));
    }
  }
  // Quadratic interpolation of the sinusoid on 40 m edges: about f'''(x) (h/2)^3 / (9 sqrt 3) = 0.06 m.
  std::printf("  max distance (in z) of the free-edge GLL points from the sinusoid: %.3e m\n", off_surface);
  CHECK(off_surface < 0.1);

  config.output.energy_every = 1;
  cosim::sem::RunOptions options;
  options.write_files = false;
  const cosim::sem::RunResult result = cosim::sem::run_sem(config, options);
  const auto& balance = result.energy.column("balance");
  const auto& work = result.energy.column("source_work");
  const auto& absorbed = result.energy.column("absorbed");
  const double max_work = *std::max_element(work.begin(), work.end());
  double worst = 0.0;
  for (double b : balance) worst = std::max(worst, std::abs(b));
  std::printf("  Stacey run: %ld steps of %.4g s; source work %.6e J/m, absorbed %.6e J/m; "
              "max |E_k + E_s + W_abs - W_src| / W_src = %.3e\n",
              result.n_steps, result.time_step, work.back(), absorbed.back(), worst / max_work);
  for (const auto& s : result.seismograms) {
    double peak = 0.0;
    for (std::size_t k = 0; k < s.uz.size(); ++k) peak = std::max(peak, std::hypot(s.ux[k], s.uz[k]));
    std::printf("  receiver %-6s (%g, %g): peak |u| %.4e m\n", s.name.c_str(), s.x, s.z, peak);
    CHECK(peak > 0.0);
  }
  // Same bound as the structured absorbing box (test_sem_model.cpp): O(dt²) of the trapezoidal work sums.
  cosim::testing::record_result("sem.energy.gmsh_topography.balance", worst / max_work, cosim::testing::below(2e-3),
                                cosim::testing::Unit::ratio,
                                "Gmsh topography mesh (order 2) with Stacey edges: max |E_k + E_s + W_abs - W_src| / "
                                "max W_src");
  CHECK(worst / max_work < 2e-3);
  CHECK(absorbed.back() > 0.5 * max_work);
}

TEST_CASE("Gmsh topography (order 2), closed and free: the discrete energy is conserved to round-off",
          "[integration][gmsh]") {
  const fs::path file = topography_config();
  // Every edge free: the absorbing sides and bottom of the example become free too (names are just names).
  std::string text = read_file(file);
  const std::string from = "absorbing = [\"absorbing\"]";
  text.replace(text.find(from), from.size(), "absorbing = []");
  const std::string free_from = "free_surface = [\"free_surface\"]";
  text.replace(text.find(free_from), free_from.size(), "free_surface = [\"free_surface\", \"absorbing\"]");
  cosim::sem::SemConfig config = config_in(kDir / "gmsh_topography_closed.toml", text);
  // No force: the body starts from a Gaussian displacement bump (40 m wide) centred under the surface, at rest,
  // so every step is free of external work.
  config.source.reset();
  cosim::sem::SemModel model(config);
  const double dt = cosim::sem::choose_time_step(config.time, model.time_step_limits(), "closed");
  model.set_time_step(dt);
  const auto& x = model.mesh().x();
  const auto& z = model.mesh().z();
  std::vector<double> u(2 * x.size(), 0.0), v(2 * x.size(), 0.0);
  for (std::size_t p = 0; p < x.size(); ++p) {
    const double r2 = ((x[p] - 560.0) * (x[p] - 560.0) + (z[p] + 150.0) * (z[p] + 150.0)) / (40.0 * 40.0);
    u[2 * p] = 1e-3 * std::exp(-r2);
    u[2 * p + 1] = -2e-3 * std::exp(-r2);
  }
  model.set_state(u, v);
  const long n_steps = 600;  // 0.35 s: the waves reach and reflect off the curved surface and the sides
  const double reference = shadow_energy(model);
  double max_change = 0.0;
  for (long k = 1; k <= n_steps; ++k) {
    model.step();
    max_change = std::max(max_change, std::abs(shadow_energy(model) - reference));
  }
  std::printf("closed curved body: %ld elements of order 2, degree %d, dt = %.4g s; energy %.6e J/m; shadow energy "
              "max relative change over %ld steps %.3e\n",
              static_cast<long>(model.mesh().n_elements()), model.mesh().degree(), dt, reference, n_steps,
              max_change / reference);
  CHECK(reference > 0.0);
  // As in the structured closed box (6.7e-15 there): round-off of ~600 steps.
  cosim::testing::record_result("sem.energy.gmsh_topography_closed.shadow_energy_change", max_change / reference,
                                cosim::testing::below(1e-10), cosim::testing::Unit::ratio,
                                "Gmsh topography mesh (order 2), closed and free: max relative change of the shadow "
                                "energy", cosim::testing::Shown::round_off);
  CHECK(max_change / reference < 1e-10);
}

TEST_CASE("Gmsh flat mesh equal to the structured one: the same seismograms", "[integration][gmsh]") {
  fs::create_directories(kDir);
  const std::string tail = R"(
[source]
x = 330.0
z = -130.0
direction = [0.6, -0.8]
amplitude = 2.0e5
central_frequency = 10.0
delay = 0.1
[time]
duration = 0.3
dt = 4.0e-4
[[receivers]]
name = "surface"
x = 610.0
z = 0.0
[[receivers]]
name = "inside"
x = 123.0
z = -271.0
)";
  cosim::sem::RunOptions options;
  options.write_files = false;
  const cosim::sem::SemConfig structured = config_in(kDir / "flat_structured.toml", std::string(kMaterial) + R"(
[mesh]
xmin = 0.0
xmax = 800.0
zmin = -400.0
zmax = 0.0
element_size = 40.0
degree = 4
absorbing = ["left", "right", "bottom"]
)" + tail);
  const cosim::sem::RunResult reference = cosim::sem::run_sem(structured, options);
  for (const int order : {1, 2}) {
    const fs::path geo = kDir / ("flat_order" + std::to_string(order) + ".geo");
    std::ofstream(geo) << "Point(1) = {0, -400, 0}; Point(2) = {800, -400, 0}; Point(3) = {800, 0, 0}; Point(4) = {0, 0, 0};\n"
                          "Line(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};\n"
                          "Curve Loop(1) = {1, 2, 3, 4}; Plane Surface(1) = {1};\n"
                          "Transfinite Curve{1, 3} = 21; Transfinite Curve{2, 4} = 11;\n"
                          "Transfinite Surface{1}; Recombine Surface{1};\n"
                          "Physical Curve(\"bottom_and_sides\") = {1, 2, 4}; Physical Curve(\"top\") = {3};\n"
                          "Physical Surface(\"medium\") = {1};\n"
                       << "Mesh.ElementOrder = " << order << ";\n";
    const fs::path msh = kDir / ("flat_order" + std::to_string(order) + ".msh");
    run_gmsh(geo, msh);
    const cosim::sem::SemConfig gmsh = config_in(kDir / ("flat_gmsh" + std::to_string(order) + ".toml"),
                                                 std::string(kMaterial) + "[mesh]\ntype = \"gmsh\"\nfile = \"" +
                                                     msh.filename().string() +
                                                     "\"\ndegree = 4\nabsorbing = [\"bottom_and_sides\"]\n"
                                                     "free_surface = [\"top\"]\n" + tail);
    CHECK(gmsh.gmsh_mesh->mesh->mesh.n_elements() == 200);
    // Node positions: Gmsh places transfinite nodes with a relative round-off of its own.
    double node_offset = 0.0;
    for (const auto& v : gmsh.gmsh_mesh->mesh->mesh.vertices) {
      node_offset = std::max({node_offset, std::abs(v[0] / 40.0 - std::round(v[0] / 40.0)) * 40.0,
                              std::abs(v[1] / 40.0 - std::round(v[1] / 40.0)) * 40.0});
    }
    const cosim::sem::RunResult result = cosim::sem::run_sem(gmsh, options);
    REQUIRE(result.seismograms.size() == reference.seismograms.size());
    CHECK(result.time_step == reference.time_step);
    for (std::size_t r = 0; r < result.seismograms.size(); ++r) {
      const auto& a = result.seismograms[r];
      const auto& b = reference.seismograms[r];
      REQUIRE(a.uz.size() == b.uz.size());
      double peak = 0.0, difference = 0.0;
      for (std::size_t k = 0; k < a.uz.size(); ++k) {
        peak = std::max({peak, std::abs(b.ux[k]), std::abs(b.uz[k])});
        difference = std::max({difference, std::abs(a.ux[k] - b.ux[k]), std::abs(a.uz[k] - b.uz[k])});
      }
      std::printf("flat Gmsh mesh of order %d (vertices off the 40 m grid by %.2e m) vs structured, receiver %s: "
                  "max |du| / max |u| = %.3e over %zu samples\n",
                  order, node_offset, a.name.c_str(), difference / peak, a.uz.size());
      // Equal meshes up to Gmsh's node round-off (~1e-12 m): the runs differ by the summation order and that
      // round-off only.
      CHECK(difference / peak < 1e-9);
    }
  }
}

namespace {

// A flat box of two Gmsh surfaces, rock (z < -200 m, physical tag 11) under sediments (tag 12), 40 m transfinite
// quadrangles (100 in each), generated into kDir.
fs::path two_surfaces_mesh() {
  fs::create_directories(kDir);
  const fs::path geo = kDir / "two_surfaces.geo";
  std::ofstream(geo) << "Point(1) = {0, -400, 0}; Point(2) = {800, -400, 0}; Point(3) = {800, -200, 0};\n"
                        "Point(4) = {0, -200, 0}; Point(5) = {800, 0, 0}; Point(6) = {0, 0, 0};\n"
                        "Line(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};\n"
                        "Line(5) = {3, 5}; Line(6) = {5, 6}; Line(7) = {6, 4};\n"
                        "Curve Loop(1) = {1, 2, 3, 4}; Plane Surface(1) = {1};\n"
                        "Curve Loop(2) = {-3, 5, 6, 7}; Plane Surface(2) = {2};\n"
                        "Transfinite Curve{1, 3, 6} = 21; Transfinite Curve{2, 4, 5, 7} = 6;\n"
                        "Transfinite Surface{1, 2}; Recombine Surface{1, 2};\n"
                        "Physical Curve(\"absorbing\") = {1, 2, 4, 5, 7}; Physical Curve(\"top\") = {6};\n"
                        "Physical Surface(\"rock\", 11) = {1}; Physical Surface(\"sediments\", 12) = {2};\n";
  const fs::path msh = kDir / "two_surfaces.msh";
  run_gmsh(geo, msh);
  return msh;
}

const char* kTwoSurfacesRun = R"(
[mesh]
type = "gmsh"
file = "two_surfaces.msh"
degree = 4
absorbing = ["absorbing"]
free_surface = ["top"]

[source]
x = 330.0
z = -130.0
direction = [0.6, -0.8]
amplitude = 2.0e5
central_frequency = 10.0
delay = 0.1

[time]
duration = 0.3
dt = 4.0e-4

[[receivers]]
name = "surface"
x = 610.0
z = 0.0

[[receivers]]
name = "below"
x = 123.0
z = -271.0
)";

// The sediments' material, then `where`: the region's physical_surface or its geometry.
std::string sediments(const std::string& where) {
  return "[[material.regions]]\nname = \"sediments\"\n" + where +
         "\ndensity = 2000.0\np_wave_speed = 2400.0\ns_wave_speed = 1385.6406\n";
}

std::string config_error(const fs::path& file, const std::string& text) {
  try {
    (void)config_in(file, text);
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

}  // namespace

TEST_CASE("Gmsh physical surfaces as materials: each element its surface's region, the same run as the geometric "
          "region",
          "[integration][gmsh][regions]") {
  const fs::path msh = two_surfaces_mesh();
  (void)msh;
  const cosim::sem::SemConfig by_name =
      config_in(kDir / "surfaces_by_name.toml", std::string(kMaterial) + sediments("physical_surface = \"sediments\"") +
                                                    kTwoSurfacesRun);
  const cosim::sem::GmshMesh& mesh = *by_name.gmsh_mesh->mesh;
  REQUIRE(mesh.surfaces.size() == 2);
  CHECK(mesh.surfaces[0].name == "rock");
  CHECK(mesh.surfaces[0].tag == 11);
  CHECK(mesh.surfaces[1].name == "sediments");
  CHECK(mesh.surfaces[1].tag == 12);
  // Each quadrangle is in the surface its centre says.
  int n_misplaced = 0;
  for (int e = 0; e < mesh.mesh.n_elements(); ++e) {
    const auto surfaces = mesh.surfaces_of(e);
    const auto centre = mesh.mesh.map(e, 0.0, 0.0);
    n_misplaced += !(surfaces.size() == 1 && surfaces[0] == (centre.z > -200.0 ? 1 : 0));
  }
  std::printf("two_surfaces.msh: 'rock' (tag %d) %d quadrangles, 'sediments' (tag %d) %d; %d misplaced\n",
              mesh.surfaces[0].tag, mesh.surfaces[0].n_elements, mesh.surfaces[1].tag, mesh.surfaces[1].n_elements,
              n_misplaced);
  CHECK(mesh.surfaces[0].n_elements == 100);
  CHECK(mesh.surfaces[1].n_elements == 100);
  CHECK(n_misplaced == 0);

  // The SEM's elements: 100 of the sediments' material, 100 of the background.
  auto count = [](const cosim::sem::SemModel& model, double density) {
    int n = 0;
    for (int e = 0; e < model.mesh().n_elements(); ++e) n += model.element_material(e).density == density;
    return n;
  };
  const cosim::sem::SemModel model(by_name);
  CHECK(count(model, 2000.0) == 100);
  CHECK(count(model, 2200.0) == 100);
  CHECK(model.material_at(400.0, -100.0).second.find("'sediments'") != std::string::npos);

  // Later regions override earlier ones, whichever their kind: a layer over everything, the sediments' surface
  // over it, and a thin top layer (its 2 element rows, centres at z = -20 and -60 m) over that.
  const cosim::sem::SemConfig stacked = config_in(
      kDir / "surfaces_stacked.toml",
      std::string(kMaterial) +
          "[[material.regions]]\nname = \"all\"\nzmax = 0.0\ndensity = 2100.0\nyoung_modulus = 18.8e9\n"
          "poisson_ratio = 0.25\n" +
          sediments("physical_surface = \"12\"") +
          "[[material.regions]]\nname = \"top\"\nzmin = -80.0\ndensity = 1900.0\nyoung_modulus = 4e9\n"
          "poisson_ratio = 0.25\n" +
          kTwoSurfacesRun);
  const cosim::sem::SemModel stacked_model(stacked);
  std::printf("stacked: %d elements 'all', %d 'sediments' (by tag \"12\"), %d 'top'\n", count(stacked_model, 2100.0),
              count(stacked_model, 2000.0), count(stacked_model, 1900.0));
  CHECK(count(stacked_model, 2100.0) == 100);
  CHECK(count(stacked_model, 2000.0) == 60);
  CHECK(count(stacked_model, 1900.0) == 40);

  // The same medium as a geometric layer (the surfaces' boundary is on element edges): the same run, bit for bit.
  const cosim::sem::SemConfig by_layer = config_in(
      kDir / "surfaces_by_layer.toml", std::string(kMaterial) + sediments("zmin = -200.0") + kTwoSurfacesRun);
  cosim::sem::RunOptions options;
  options.write_files = false;
  const auto a = cosim::sem::run_sem(by_name, options);
  const auto b = cosim::sem::run_sem(by_layer, options);
  REQUIRE(a.seismograms.size() == b.seismograms.size());
  for (std::size_t r = 0; r < a.seismograms.size(); ++r) {
    long n_different = 0;
    double peak = 0.0;
    for (std::size_t k = 0; k < a.seismograms[r].uz.size(); ++k) {
      n_different += (a.seismograms[r].ux[k] != b.seismograms[r].ux[k]) + (a.seismograms[r].uz[k] != b.seismograms[r].uz[k]);
      peak = std::max(peak, std::abs(a.seismograms[r].uz[k]));
    }
    std::printf("receiver %-8s physical surface vs layer: %ld of %zu samples differ (peak |uz| %.3e m)\n",
                a.seismograms[r].name.c_str(), n_different, 2 * a.seismograms[r].uz.size(), peak);
    CHECK(n_different == 0);
    CHECK(peak > 0.0);
  }
}

TEST_CASE("Gmsh physical surfaces as materials: bad names and meshes are refused with the key and the groups",
          "[integration][gmsh][regions][bad_input]") {
  two_surfaces_mesh();
  SECTION("a name the file does not have: the physical surfaces it has") {
    const std::string message = config_error(
        kDir / "surfaces_unknown.toml",
        std::string(kMaterial) + sediments("physical_surface = \"basin\"") + kTwoSurfacesRun);
    CHECK(message.find("surfaces_unknown.toml:8:20: key 'material.regions[0].physical_surface' = \"basin\"") !=
          std::string::npos);
    CHECK(message.find("not a physical surface (2-D physical group) of") != std::string::npos);
    CHECK(message.find("its physical surfaces are 'rock' (tag 11, 100 quadrangles), 'sediments' (tag 12, 100 "
                       "quadrangles)") != std::string::npos);
  }
  SECTION("a physical curve's name") {
    const std::string message = config_error(
        kDir / "surfaces_curve.toml", std::string(kMaterial) + sediments("physical_surface = \"top\"") + kTwoSurfacesRun);
    CHECK(message.find("not a physical surface") != std::string::npos);
    CHECK(message.find("its physical curves (boundaries, not materials) are 'absorbing', 'top'") != std::string::npos);
  }
  SECTION("the built-in structured mesh") {
    const std::string message = config_error(kDir / "surfaces_structured.toml",
                                             std::string(kMaterial) + sediments("physical_surface = \"sediments\"") +
                                                 "[mesh]\nxmin = 0.0\nxmax = 800.0\nzmin = -400.0\nzmax = 0.0\n"
                                                 "element_size = 40.0\n[time]\nduration = 0.1\ndt = \"auto\"\n");
    CHECK(message.find("key 'material.regions[0].physical_surface' = \"sediments\"") != std::string::npos);
    CHECK(message.find("needs a Gmsh mesh ([mesh] type = \"gmsh\"); the built-in structured mesh has no physical "
                       "groups") != std::string::npos);
  }
}
