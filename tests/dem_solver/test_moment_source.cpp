// The DEM's moment-tensor source (dem_model.hpp): the consistent forces F_k = T·∇N_k on the particles of the
// Delaunay triangle(s) holding the source do the work T : G in any linear field u = G x, sum to zero and have
// no moment for a symmetric T, on the lattice (inside a triangle, on an edge, on a particle: then the six
// neighbours get T·e_k/(3a)) and on a Voronoi packing; the barycentric gradients and the triangles' angles.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/config.hpp"
#include "cosim/common/problem_config.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/dem_run.hpp"
#include "cosim/dem/packing.hpp"
#include "cosim/dem/triangulation.hpp"
#include "../support/results_record.hpp"

namespace {

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
using Tensor = std::array<std::array<double, 2>, 2>;

cosim::PointSource moment_source(double x, double z, const Tensor& tensor) {
  cosim::PointSource source;
  source.mechanism = cosim::SourceMechanism::moment_tensor;
  source.x = x;
  source.z = z;
  source.tensor = tensor;
  source.time_function = {1.0e6, 14.5, 0.1};
  return source;
}

struct ForceChecks {
  double work_error = 0.0;  ///< |Σ F·G(x − x_s) − T:G| / Σ |F||x − x_s||G|
  double net_force = 0.0;   ///< |Σ F| / Σ |F|
  double net_moment = 0.0;  ///< |Σ (x − x_s) × F| / Σ |F||x − x_s|
  std::size_t n_particles = 0;
};

ForceChecks check_forces(const cosim::dem::Packing& packing, const cosim::PointSource& source) {
  const cosim::dem::DemModel model(packing, kMaterial, cosim::dem::BreakingThresholds{}, source, {});
  const std::array<double, 4> g{0.37, -1.21, 0.83, 0.55};  // G, not symmetric
  const double g_norm = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3]);
  double work = 0.0, work_scale = 0.0, fx = 0.0, fz = 0.0, f_scale = 0.0, moment = 0.0, moment_scale = 0.0;
  for (const auto& nodal : model.moment_source_forces()) {
    const auto p = static_cast<std::size_t>(nodal.particle);
    const double dx = packing.x[p] - source.x, dz = packing.z[p] - source.z;
    const auto& f = nodal.force;
    const double f_norm = std::hypot(f[0], f[1]), r = std::hypot(dx, dz);
    work += f[0] * (g[0] * dx + g[1] * dz) + f[1] * (g[2] * dx + g[3] * dz);
    work_scale += f_norm * r * g_norm;
    fx += f[0];
    fz += f[1];
    f_scale += f_norm;
    moment += dx * f[1] - dz * f[0];
    moment_scale += f_norm * r;
  }
  const auto& t = source.tensor;
  const double expected = t[0][0] * g[0] + t[0][1] * g[1] + t[1][0] * g[2] + t[1][1] * g[3];
  return {std::abs(work - expected) / work_scale, std::hypot(fx, fz) / f_scale, std::abs(moment) / moment_scale,
          model.moment_source_forces().size()};
}

}  // namespace

TEST_CASE("barycentric gradients: partition of unity and the identity", "[unit][dem][source]") {
  std::mt19937_64 generator(3);
  std::uniform_real_distribution<double> coordinate(-10.0, 10.0);
  double worst = 0.0;
  for (int trial = 0; trial < 100; ++trial) {
    std::array<cosim::dem::Vec2, 3> c;
    for (auto& p : c) p = {coordinate(generator), coordinate(generator)};
    const auto gradients = cosim::dem::barycentric_gradients(c);
    double sx = 0.0, sz = 0.0, xx = 0.0, xz = 0.0, zx = 0.0, zz = 0.0, scale = 0.0;
    for (std::size_t k = 0; k < 3; ++k) {
      sx += gradients[k].x;
      sz += gradients[k].z;
      xx += c[k].x * gradients[k].x;  // Σ x_k ∂N_k/∂x = ∂x/∂x = 1
      xz += c[k].x * gradients[k].z;
      zx += c[k].z * gradients[k].x;
      zz += c[k].z * gradients[k].z;
      scale = std::max({scale, std::abs(gradients[k].x), std::abs(gradients[k].z)});
    }
    worst = std::max({worst, std::abs(sx) / scale, std::abs(sz) / scale, std::abs(xx - 1.0) / (10.0 * scale),
                      std::abs(xz) / (10.0 * scale), std::abs(zx) / (10.0 * scale), std::abs(zz - 1.0) / (10.0 * scale)});
  }
  std::printf("barycentric gradients of 100 random triangles: Σ∇N = 0 and Σ x⊗∇N = I to %.2e (relative)\n", worst);
  CHECK(worst < 1e-12);
  CHECK_THROWS_WITH(cosim::dem::barycentric_gradients({{{0.0, 0.0}, {1.0, 1.0}, {2.0, 2.0}}}),
                    Catch::Contains("degenerate triangle (zero area)"));
}

TEST_CASE("DEM moment source: work T:G in a linear field, no net force, no moment", "[unit][dem][source]") {
  const double a = 5.0;
  const auto region = cosim::dem::ConvexRegion::rectangle(-60.0, 60.0, -60.0, 60.0);
  const cosim::dem::Packing lattice = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial);
  cosim::dem::SeedParameters seeds;
  seeds.spacing = a;
  seeds.seed = 5;
  const cosim::dem::Packing voronoi = cosim::dem::make_voronoi_packing(
      region, cosim::dem::make_seeds(region, seeds), a, kMaterial, {4.0 * kMaterial.mu, 0.12});
  const Tensor explosion{{{1.0, 0.0}, {0.0, 1.0}}};
  const Tensor general{{{0.7, -1.3}, {-1.3, 0.4}}};
  struct Point {
    const char* name;
    const cosim::dem::Packing* packing;
    double x, z;
    std::size_t expected_particles;  ///< 0: not checked
  };
  const double row = 0.5 * std::sqrt(3.0) * a;
  const std::size_t voronoi_particle = 200;
  const std::vector<Point> points{
      {"lattice, inside a triangle", &lattice, 1.3, 0.9, 3},
      {"lattice, on an edge", &lattice, 0.5 * a, 0.0, 4},
      {"lattice, on a particle", &lattice, a, 2.0 * row, 6},  // its six neighbours (its own force is 0)
      {"Voronoi, generic point", &voronoi, 3.7, -2.9, 3},
      {"Voronoi, on a particle", &voronoi, voronoi.x[voronoi_particle], voronoi.z[voronoi_particle], 0},
  };
  for (const Point& p : points) {
    for (const bool is_explosion : {true, false}) {
      const ForceChecks checks = check_forces(*p.packing, moment_source(p.x, p.z, is_explosion ? explosion : general));
      std::printf("%-27s %s: %zu particles loaded, work error %.2e, net force %.2e, net moment %.2e\n", p.name,
                  is_explosion ? "explosion" : "general  ", checks.n_particles, checks.work_error,
                  checks.net_force, checks.net_moment);
      CHECK(checks.work_error < 1e-13);
      CHECK(checks.net_force < 1e-13);
      CHECK(checks.net_moment < 1e-13);
      // On a particle the forces may give it an exact 0 entry (the lattice) or not (round-off); count loads.
      if (p.expected_particles > 0 && is_explosion) CHECK(checks.n_particles >= p.expected_particles);
    }
  }
}

TEST_CASE("DEM explosion on a lattice particle: M0·e_k / (3a) on its six neighbours", "[unit][dem][source]") {
  const double a = 5.0, row = 0.5 * std::sqrt(3.0) * a;
  const auto region = cosim::dem::ConvexRegion::rectangle(-30.0, 30.0, -30.0, 30.0);
  const cosim::dem::Packing lattice = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial);
  const double xs = a, zs = 2.0 * row;
  cosim::PointSource source = moment_source(xs, zs, {{{1.0, 0.0}, {0.0, 1.0}}});
  source.mechanism = cosim::SourceMechanism::explosive;
  const cosim::dem::DemModel model(lattice, kMaterial, cosim::dem::BreakingThresholds{}, source, {});
  double worst = 0.0, centre = 0.0;
  std::size_t n_neighbours = 0;
  for (const auto& nodal : model.moment_source_forces()) {
    const auto p = static_cast<std::size_t>(nodal.particle);
    const double dx = lattice.x[p] - xs, dz = lattice.z[p] - zs, r = std::hypot(dx, dz);
    if (r < 1e-9) {
      centre = std::hypot(nodal.force[0], nodal.force[1]);
      continue;
    }
    CHECK(r == Approx(a).epsilon(1e-12));
    ++n_neighbours;
    const double expected = 1.0 / (3.0 * a);  // per unit moment, N per N·m/m
    worst = std::max({worst, std::abs(nodal.force[0] - expected * dx / r), std::abs(nodal.force[1] - expected * dz / r)});
  }
  std::printf("explosion on a lattice particle: %zu neighbours at M0 e_k/(3a) to %.2e of it; force on the particle "
              "itself %.2e of it\n", n_neighbours, worst * 3.0 * a, centre * 3.0 * a);
  CHECK(n_neighbours == 6);
  CHECK(worst * 3.0 * a < 1e-13);
  CHECK(centre * 3.0 * a < 1e-13);
  // The six triangles around the particle subtend π/3 each.
  std::vector<cosim::dem::Vec2> positions;
  for (std::size_t i = 0; i < lattice.n_particles(); ++i) positions.push_back({lattice.x[i], lattice.z[i]});
  const cosim::dem::TriangleLocator locator(positions);
  const auto holders = locator.locate_all({xs, zs});
  REQUIRE(holders.size() == 6);
  for (const auto& holder : holders) CHECK(holder.subtended_angle == Approx(M_PI / 3.0).epsilon(1e-12));
  // Within round-off of the particle (1e-13 m, a barycentric weight 2e-14 from 1): the same six triangles, so a
  // position typed to 17 digits finds the particle's star (configs/explosive_dem.toml).
  CHECK(locator.locate_all({xs + 1e-13, zs - 1e-13}).size() == 6);
  CHECK(locator.locate_all({0.5 * a, 0.0}).size() == 2);
  CHECK(locator.locate_all({0.5 * a, 1e-13}).size() == 2);
  CHECK(locator.locate_all({1.3, 0.9}).size() == 1);
  CHECK(locator.locate_all({100.0, 0.0}).empty());
}

TEST_CASE("DEM explosive source: a run continued from a checkpoint is bit for bit the uninterrupted one",
          "[integration][dem][source][restart]") {
  const double a = 5.0;
  const auto region = cosim::dem::ConvexRegion::rectangle(-150.0, 150.0, -150.0, 150.0);
  const cosim::dem::Packing lattice = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial);
  cosim::PointSource source = moment_source(1.3, 0.9, {{{1.0, 0.0}, {0.0, 1.0}}});
  source.mechanism = cosim::SourceMechanism::explosive;
  // A DemModel is neither copied nor moved (its link operator refers to its packing by address): build it in place.
  auto make = [&]() {
    auto model = std::make_unique<cosim::dem::DemModel>(lattice, kMaterial, cosim::dem::BreakingThresholds{},
                                                        source, std::vector<cosim::Receiver>{});
    model->set_time_step(0.2 * a / kMaterial.p_wave_speed);
    return model;
  };
  const long n_first = 300, n_second = 250;  // the source peaks at t0 = 0.1 s ≈ step 320: both halves load
  const auto reference_model = make();
  cosim::dem::DemModel& reference = *reference_model;
  for (long n = 0; n < n_first + n_second; ++n) reference.step();
  const auto first_model = make();
  cosim::dem::DemModel& first = *first_model;
  for (long n = 0; n < n_first; ++n) first.step();
  cosim::StateArchive archive;
  first.save_state(archive, "dem");
  const std::string path = std::string(COSIM_BINARY_DIR) + "/test_dem_explosive_checkpoint.h5";
  archive.write_atomically(path);
  const auto second_model = make();
  cosim::dem::DemModel& second = *second_model;
  second.load_state(cosim::StateArchive::read(path), "dem");
  for (long n = 0; n < n_second; ++n) second.step();
  const auto& u_reference = reference.integrator().displacement();
  const auto& u_restarted = second.integrator().displacement();
  std::size_t n_different = 0;
  for (std::size_t i = 0; i < u_reference.size(); ++i) n_different += u_reference[i] != u_restarted[i] ? 1 : 0;
  std::printf("DEM restart at step %ld of %ld: %zu of %zu displacements differ; source work %.17g vs %.17g J/m\n",
              n_first, n_first + n_second, n_different, u_reference.size(), reference.energy().source_work,
              second.energy().source_work);
  cosim::testing::record_result("dem.explosive.restart.differing_displacements", static_cast<double>(n_different),
                                cosim::testing::equal_to(0.0), cosim::testing::Unit::count,
                                "DEM run continued from a checkpoint: displacements that differ from the uninterrupted run");
  CHECK(n_different == 0);
  CHECK(second.energy().source_work == reference.energy().source_work);
  CHECK(reference.energy().source_work > 0.0);
}

TEST_CASE("configs/explosive_dem.toml: the explosion sits on a particle (its six-triangle star)", "[integration][dem][source]") {
  const auto config = cosim::dem::load_dem_config(std::string(COSIM_SOURCE_DIR) + "/configs/explosive_dem.toml");
  const cosim::dem::Packing packing = cosim::dem::build_packing(config);
  const cosim::dem::DemModel model(packing, config.material, config.breaking, config.source, config.receivers);
  std::size_t n_neighbours = 0;
  for (const auto& nodal : model.moment_source_forces()) {
    const auto p = static_cast<std::size_t>(nodal.particle);
    const double r = std::hypot(packing.x[p] - config.source->x, packing.z[p] - config.source->z);
    if (std::hypot(nodal.force[0], nodal.force[1]) > 1e-9 / packing.spacing) {
      CHECK(r == Approx(packing.spacing).epsilon(1e-12));
      ++n_neighbours;
    }
  }
  std::printf("explosive_dem.toml: %zu particles loaded, %zu of them the source particle's neighbours\n",
              model.moment_source_forces().size(), n_neighbours);
  CHECK(n_neighbours == 6);
}

TEST_CASE("DEM moment source of finite size: exact first moment, the point source's far field filtered by its "
          "shape, the same work at two spacings",
          "[integration][dem][source]") {
  // Spread over a disc of radius R (weight ∝ 1 + cos(π r/R)), the moment's discrete forces do the work T:G in
  // any linear field, with no net force or moment, exactly (normalised so).
  const double radius = 20.0;
  const auto region = cosim::dem::ConvexRegion::rectangle(-600.0, 600.0, -600.0, 600.0);
  auto lattice = [&](double a) { return cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial); };
  const cosim::dem::Packing coarse = lattice(5.0);
  const Tensor general{{{0.7, -1.3}, {-1.3, 0.4}}};
  for (const bool is_explosion : {true, false}) {
    cosim::PointSource source = moment_source(1.3, 0.9, is_explosion ? Tensor{{{1.0, 0.0}, {0.0, 1.0}}} : general);
    source.radius = radius;
    const ForceChecks checks = check_forces(coarse, source);
    std::printf("finite %s source, R = %.0f m on the 5 m lattice: %zu particles loaded, work error %.2e, net force "
                "%.2e, net moment %.2e\n",
                is_explosion ? "explosive" : "general", radius, checks.n_particles, checks.work_error,
                checks.net_force, checks.net_moment);
    CHECK(checks.n_particles > 40);
    CHECK(checks.work_error < 1e-13);
    CHECK(checks.net_force < 1e-13);
    CHECK(checks.net_moment < 1e-13);
  }
  // Far field: the explosion's P wave at r = 300 m is the point source's times the disc's transform
  // W(k) = ∫ w J0(k r) r dr / ∫ w r dr (k = 2π f / vp), so the two differ by
  // δ = sqrt(∫ |S|² (1 − W)² df / ∫ |S|² df) over the Ricker spectrum S(f) ∝ (f/fc)² exp(−(f/fc)²): predicted
  // here, measured below (relative L2 over the record, free edges 600 m away: no reflection before 0.35 s).
  const double vp = std::sqrt((kMaterial.lambda + 2.0 * kMaterial.mu) / kMaterial.density);
  const double fc = 14.5;
  double numerator = 0.0, denominator = 0.0;
  for (int m = 1; m <= 2000; ++m) {
    const double f = 0.04 * m, k = 2.0 * M_PI * f / vp;
    double top = 0.0, bottom = 0.0;
    for (int q = 0; q < 2000; ++q) {
      const double r = (q + 0.5) * radius / 2000.0, w = 1.0 + std::cos(M_PI * r / radius);
      top += w * std::cyl_bessel_j(0.0, k * r) * r;
      bottom += w * r;
    }
    const double spectrum = (f / fc) * (f / fc) * std::exp(-(f / fc) * (f / fc));
    numerator += spectrum * spectrum * (1.0 - top / bottom) * (1.0 - top / bottom);
    denominator += spectrum * spectrum;
  }
  const double predicted = std::sqrt(numerator / denominator);
  struct Run {
    std::vector<double> ux;
    double work = 0.0;
  };
  auto run = [&](const cosim::dem::Packing& packing, double source_radius) {
    cosim::PointSource source = moment_source(0.0, 0.0, Tensor{{{1.0, 0.0}, {0.0, 1.0}}});
    source.mechanism = cosim::SourceMechanism::explosive;
    source.radius = source_radius;
    cosim::dem::DemModel model(packing, kMaterial, cosim::dem::BreakingThresholds{}, source,
                               {cosim::Receiver{"r300", 300.0, 0.0}});
    model.set_time_step(0.2 * packing.spacing / vp);
    Run out;
    const long n_steps = std::lround(0.35 / model.time_step());
    for (long k = 0; k < n_steps; ++k) {
      model.step();
      out.ux.push_back(model.receiver_displacement(0)[0]);
    }
    out.work = model.energy().source_work;
    return out;
  };
  const Run point = run(coarse, 0.0), finite = run(coarse, radius);
  double difference = 0.0, norm = 0.0;
  for (std::size_t k = 0; k < point.ux.size(); ++k) {
    difference += (point.ux[k] - finite.ux[k]) * (point.ux[k] - finite.ux[k]);
    norm += point.ux[k] * point.ux[k];
  }
  const double measured = std::sqrt(difference / norm);
  const Run fine = run(lattice(2.5), radius);
  const double work_change = std::abs(fine.work - finite.work) / finite.work;
  std::printf("finite explosion, R = %.0f m: at 300 m it differs from the point source by %.3f %% (the disc's "
              "transform predicts %.3f %%); its work %.6e J/m at a = 5 m, %.6e at 2.5 m (%.3f %% apart)\n",
              radius, 100.0 * measured, 100.0 * predicted, finite.work, fine.work, 100.0 * work_change);
  cosim::testing::record_result("dem.source.finite.far_field_vs_predicted", measured / predicted,
                                cosim::testing::within(1.0, 0.1), cosim::testing::Unit::ratio,
                                "explosion spread over R = 20 m: its difference from the point source at 300 m / "
                                "the difference its shape's transform predicts");
  cosim::testing::record_result("dem.source.finite.work_spacing_change", work_change, cosim::testing::below(0.02),
                                cosim::testing::Unit::ratio,
                                "explosion spread over R = 20 m: relative change of its work from a = 5 m to 2.5 m");
  CHECK(measured / predicted == Approx(1.0).margin(0.1));
  CHECK(work_change < 0.02);
  // Refused: a radius holding too few particles, a finite force.
  cosim::PointSource tiny = moment_source(1.3, 0.9, Tensor{{{1.0, 0.0}, {0.0, 1.0}}});
  tiny.radius = 3.0;
  CHECK_THROWS_WITH(cosim::dem::DemModel(coarse, kMaterial, cosim::dem::BreakingThresholds{}, tiny, {}),
                    Catch::Contains("source.radius") && Catch::Contains("particles"));
  // The key: [source] radius (m), for moment sources.
  const auto config = cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(
      "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n[packing]\ntype = "
      "\"triangular_lattice\"\nspacing = 5.0\n[packing.region]\ntype = \"rectangle\"\nxmin = -100.0\nxmax = 100.0\n"
      "zmin = -100.0\nzmax = 0.0\n[source]\nmechanism = \"explosive\"\nx = 0.0\nz = -50.0\nmoment = 1.0e6\n"
      "radius = 20.0\ncentral_frequency = 14.5\ndelay = 0.1\n[time]\nduration = 0.1\ndt = \"auto\"\n",
      "finite_source.toml"));
  REQUIRE(config.source.has_value());
  CHECK(config.source->radius == 20.0);
}
