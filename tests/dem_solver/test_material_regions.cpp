// The DEM lattice in a medium that varies in space ([[material.regions]]; make_triangular_lattice): each particle
// the material at its position, a link across two materials its two halves in series. Statically, a bi-material
// column under uniaxial strain is in equilibrium with the piecewise-affine field of the series law, so its
// effective modulus is the series one exactly; dynamically, a plane P wave reflects and transmits at the boundary
// with the impedance contrast; bad combinations are refused.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "../support/material_grid_file.hpp"
#include "../support/results_record.hpp"
#include "cosim/common/config.hpp"
#include "cosim/common/material_model.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/packing.hpp"

namespace {

using cosim::testing::at_most;
using cosim::testing::record_result;
using cosim::testing::Unit;

// The issue's layer above (the background) and the Lamb half-space below z_b (a region); both ν = 1/4.
const cosim::Material kLayer = cosim::Material::from_young_poisson(2000.0, 2000.0 * 2400.0 * 2400.0 / 1.2, 0.25);
const cosim::Material kHalfSpace = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);

cosim::MaterialModel two_layers(double z_boundary) {
  cosim::MaterialModel model(kLayer, "test [material]");
  cosim::MaterialRegion below;
  below.name = "half-space";
  below.origin = "test [material.regions] 'half-space'";
  below.zmax = z_boundary;
  below.material = kHalfSpace;
  model.add_region(below);
  return model;
}

std::string error_of(const std::string& text) {
  try {
    (void)cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "regions.toml"));
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

}  // namespace

TEST_CASE("DEM material regions: a bi-material column under uniaxial strain is in equilibrium with the series "
          "law's field, so its effective modulus is the series one exactly",
          "[unit][regions]") {
  // Rows z_r = −r h (h = a√3/2); the boundary midway between rows 10 and 11. With u_x = 0 and u_z(z) piecewise
  // linear, of slopes ε1 above and ε2 below, M1 ε1 = M2 ε2 (M = λ + 2μ = 3μ for ν = 1/4), the z-force on every
  // particle off the lateral edges must vanish: then this field is the static solution, the stress 3μ ε is the
  // same on both sides, and the column's modulus is L / (L1/M1 + L2/M2) with L1, L2 measured to the boundary.
  const double a = 1.0, h = 0.5 * std::sqrt(3.0) * a;
  const double z_boundary = -10.5 * h;
  const cosim::dem::ConvexRegion region = cosim::dem::ConvexRegion::rectangle(-20.0, 20.0, -20.0 * h - 1e-9, 0.0);
  const cosim::dem::Packing packing = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, two_layers(z_boundary));
  const double m1 = 3.0 * kLayer.mu, m2 = 3.0 * kHalfSpace.mu;
  const double stress = -1e6;  // Pa, compression
  const double strain_1 = stress / m1, strain_2 = stress / m2;
  auto displacement = [&](double z) {  // u_z, zero at the boundary
    return z >= z_boundary ? strain_1 * (z - z_boundary) : strain_2 * (z - z_boundary);
  };
  std::vector<double> force(packing.n_particles(), 0.0);
  double largest_link_force = 0.0;
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    const auto i = static_cast<std::size_t>(packing.first[l]), j = static_cast<std::size_t>(packing.second[l]);
    const double stretch = packing.nz[l] * (displacement(packing.z[j]) - displacement(packing.z[i]));
    const double f = packing.normal_stiffness[l] * stretch;  // tension positive, along n = (i → j)
    force[i] += f * packing.nz[l];
    force[j] -= f * packing.nz[l];
    largest_link_force = std::max(largest_link_force, std::abs(f));
  }
  double largest_residual = 0.0;
  std::size_t n_checked = 0;
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    if (std::abs(packing.x[i]) > 18.0 || packing.z[i] > -0.5 * h || packing.z[i] < -19.5 * h) continue;
    largest_residual = std::max(largest_residual, std::abs(force[i]));
    ++n_checked;
  }
  // The stress transmitted across a cut inside each material: the z-forces of the links crossing it per metre.
  auto cut_stress = [&](double z_cut) {
    double total = 0.0;
    for (std::size_t l = 0; l < packing.n_links(); ++l) {
      const auto i = static_cast<std::size_t>(packing.first[l]), j = static_cast<std::size_t>(packing.second[l]);
      const double middle = 0.5 * (packing.x[i] + packing.x[j]);  // half-open window: 2 links per spacing, any row
      if ((packing.z[i] - z_cut) * (packing.z[j] - z_cut) >= 0.0 || middle < -10.0 || middle >= 10.0) continue;
      const double stretch = packing.nz[l] * (displacement(packing.z[j]) - displacement(packing.z[i]));
      total += packing.normal_stiffness[l] * stretch * packing.nz[l] * (packing.z[j] < packing.z[i] ? 1.0 : -1.0);
    }
    return -total / 20.0;  // the cut's interior part: x in [-10, 10] m, width 20 m
  };
  const double above = cut_stress(-5.25 * h), across = cut_stress(z_boundary), below = cut_stress(-15.25 * h);
  std::printf("%zu interior particles: largest z-force %.2e N/m (links up to %.2e N/m); stress above %.6e, across "
              "%.6e, below %.6e Pa (imposed %.6e)\n",
              n_checked, largest_residual, largest_link_force, above, across, below, stress);
  record_result("dem.regions.bimaterial_column.residual", largest_residual / largest_link_force, at_most(1e-12),
                Unit::ratio, "bi-material lattice column, series law's field: largest force / largest link force",
                cosim::testing::Shown::round_off);
  CHECK(largest_residual <= 1e-12 * largest_link_force);
  CHECK(std::abs(above - stress) <= 1e-12 * std::abs(stress));
  CHECK(std::abs(across - stress) <= 1e-12 * std::abs(stress));
  CHECK(std::abs(below - stress) <= 1e-12 * std::abs(stress));
  // Masses: each particle its own material's density.
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    if (packing.on_boundary[i]) continue;
    const double density = packing.z[i] > z_boundary ? kLayer.density : kHalfSpace.density;
    CHECK(packing.mass[i] == Approx(density * packing.area[i]).epsilon(1e-14));
  }
}

TEST_CASE("DEM material regions: a plane P wave at normal incidence reflects and transmits with the impedance "
          "contrast",
          "[integration][regions]") {
  // As the SEM's test (tests/sem_solver/test_layered_media.cpp): a downgoing Gaussian P pulse (σ = 50 m = 10
  // spacings) starts at z0 = −250 m in the upper medium and meets the boundary midway between two rows near
  // z = −500 m. 1-D theory: R = (Z1 − Z2)/(Z1 + Z2), T = 2 Z1/(Z1 + Z2), Z = ρ vp.
  const double a = 5.0, h = 0.5 * std::sqrt(3.0) * a;
  const double z_boundary = -115.5 * h;  // −500.1 m
  const cosim::dem::ConvexRegion region = cosim::dem::ConvexRegion::rectangle(-1500.0, 1500.0, -1000.0, 0.0);
  cosim::dem::Packing packing = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, two_layers(z_boundary));
  const std::vector<cosim::Receiver> receivers{{"above", 0.0, -400.0}, {"below", 0.0, -650.0}};
  cosim::dem::DemModel model(std::move(packing), kHalfSpace, {}, std::nullopt, receivers);
  const double dt = 0.9 * model.time_step_limits().stability;
  model.set_time_step(dt);
  const double vp1 = kLayer.p_wave_speed;
  const double z1 = kLayer.density * kLayer.p_wave_speed, z2 = kHalfSpace.density * kHalfSpace.p_wave_speed;
  const double expected_r = (z1 - z2) / (z1 + z2), expected_t = 2.0 * z1 / (z1 + z2);
  const double amplitude = 1e-3, sigma = 50.0, z0 = -250.0;
  const cosim::dem::Packing& p = model.packing();
  std::vector<double> u(2 * p.n_particles(), 0.0), v(2 * p.n_particles(), 0.0);
  for (std::size_t i = 0; i < p.n_particles(); ++i) {
    const double s = p.z[i] - z0;
    const double pulse = amplitude * std::exp(-0.5 * s * s / (sigma * sigma));
    u[2 * i + 1] = pulse;
    v[2 * i + 1] = vp1 * (-s / (sigma * sigma)) * pulse;
  }
  model.set_state(u, v);
  double incident = 0.0, reflected = 0.0, transmitted = 0.0;
  auto keep_extremum = [](double& kept, double value) {
    if (std::abs(value) > std::abs(kept)) kept = value;
  };
  while (model.time() < 0.25) {
    model.step();
    const double t = model.time();
    const double above = model.receiver_displacement(0)[1], below = model.receiver_displacement(1)[1];
    if (t < 0.105) keep_extremum(incident, above);
    if (t > 0.105) keep_extremum(reflected, above);
    keep_extremum(transmitted, below);
  }
  const double r = reflected / incident, t = transmitted / incident;
  std::printf("dt = %.3e s; incident peak %.6e m; reflection %.5f (1-D theory %.5f), transmission %.5f (%.5f)\n", dt,
              incident, r, expected_r, t, expected_t);
  // The lattice's dispersion at 10 spacings per σ (c/vp − 1 ~ (ka)²/24, ka ≤ 0.3 over the pulse's band) smears
  // the peaks by a few 1e-4 over the 350-400 m they travel: 2e-3 is 1 % of R.
  record_result("dem.regions.normal_incidence.reflection_error", std::abs(r - expected_r), at_most(2e-3), Unit::ratio,
                "DEM lattice, plane P wave, layer over half-space: |R - (Z1-Z2)/(Z1+Z2)| (R = -0.190)");
  record_result("dem.regions.normal_incidence.transmission_error", std::abs(t - expected_t), at_most(2e-3),
                Unit::ratio, "DEM lattice, plane P wave, layer over half-space: |T - 2 Z1/(Z1+Z2)| (T = 0.810)");
  CHECK(std::abs(r - expected_r) <= 2e-3);
  CHECK(std::abs(t - expected_t) <= 2e-3);
}

TEST_CASE("DEM material regions: what the lattice cannot model is refused", "[unit][regions][bad_input]") {
  const std::string packing = R"(
[packing]
type = "triangular_lattice"
spacing = 5.0
[packing.region]
type = "rectangle"
xmin = 0.0
xmax = 100.0
zmin = -100.0
zmax = 0.0
[time]
duration = 0.1
dt = "auto"
)";
  const std::string layer = "[[material.regions]]\nzmax = -50.0\ndensity = 2200.0\nyoung_modulus = 18.8e9\n"
                            "poisson_ratio = 0.25\n";
  const std::string background = "[material]\ndensity = 2000.0\nyoung_modulus = 9.6e9\npoisson_ratio = 0.25\n";
  SECTION("a Poisson's ratio the lattice does not have") {
    const std::string message =
        error_of("[material]\ndensity = 2000.0\nyoung_modulus = 9.6e9\npoisson_ratio = 0.3\n" + packing);
    CHECK(contains(message, "regions.toml:"));
    CHECK(contains(message, "nu = 1/4 exactly"));
    CHECK(contains(message, "voronoi"));
  }
  SECTION("a region with another Poisson's ratio") {
    const std::string message = error_of(background + "[[material.regions]]\nzmax = -50.0\ndensity = 2200.0\n"
                                                      "young_modulus = 18.8e9\npoisson_ratio = 0.3\n" + packing);
    CHECK(contains(message, "[material.regions]"));
    CHECK(contains(message, "nu = 1/4 exactly"));
  }
  SECTION("regions with breaking links") {
    const std::string message = error_of(background + layer + packing +
                                         "[breaking]\nlaw = \"brittle\"\nnormal_strain = 1e-3\n");
    CHECK(contains(message, "not supported yet"));
    CHECK(contains(message, "[breaking]"));
  }
  SECTION("regions with contact") {
    const std::string message = error_of(background + layer + packing + "[contact]\nfriction = 0.5\n");
    CHECK(contains(message, "[contact]"));
  }
  SECTION("a valid one parses") {
    const cosim::dem::DemConfig config =
        cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(background + layer + packing, "ok.toml"));
    REQUIRE(config.material_regions.size() == 1);
    CHECK(cosim::dem::fastest_material(config).density == 2200.0);
    CHECK(cosim::dem::material_model(config).at(10.0, -60.0).young_modulus == 18.8e9);
  }
}

TEST_CASE("DEM material regions: a gridded medium and Gmsh physical surfaces (the SEM's only) are refused",
          "[unit][regions][bad_input]") {
  const std::string packing = R"(
[packing]
type = "triangular_lattice"
spacing = 5.0
[packing.region]
type = "rectangle"
xmin = 0.0
xmax = 100.0
zmin = -100.0
zmax = 0.0
[time]
duration = 0.1
dt = "auto"
)";
  SECTION("[material.grid]") {
    const std::filesystem::path dir = std::filesystem::path(COSIM_BINARY_DIR) / "test_material_regions";
    std::filesystem::create_directories(dir);
    cosim::testing::GridFile grid;
    grid.x = {0.0, 100.0};
    grid.z = {-100.0, 0.0};
    grid.fill([](double, double) { return cosim::GridSample{2000.0, 2400.0, 1385.6406}; });
    grid.write((dir / "grid.h5").string());
    const std::string message =
        error_of("[material]\n[material.grid]\nfile = \"" + (dir / "grid.h5").string() + "\"\n" + packing);
    CHECK(contains(message, "regions.toml:3:8: key 'material.grid.file'"));
    CHECK(contains(message, "[material.grid] is not supported by the DEM"));
  }
  SECTION("a physical surface") {
    const std::string message = error_of("[material]\ndensity = 2000.0\nyoung_modulus = 9.6e9\npoisson_ratio = 0.25\n"
                                         "[[material.regions]]\nphysical_surface = \"basin\"\ndensity = 2200.0\n"
                                         "young_modulus = 18.8e9\npoisson_ratio = 0.25\n" + packing);
    CHECK(contains(message, "regions.toml:6:20: key 'material.regions[0].physical_surface' = \"basin\""));
    CHECK(contains(message, "the DEM has no Gmsh mesh"));
  }
}
