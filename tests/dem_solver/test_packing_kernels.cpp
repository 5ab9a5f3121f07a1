// Packings, kernels and the model's building blocks: cell areas and link stiffnesses, the fast link operator
// against a plain reference assembly (also with two threads), point location, the time-step estimate against
// the lattice's analytic maximum frequency, and the snapshot files.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/dem_run.hpp"
#include "cosim/dem/link_operator.hpp"
#include "cosim/dem/packing.hpp"
#include "cosim/dem/triangulation.hpp"

namespace {

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
constexpr double kSqrt3 = 1.7320508075688772;

cosim::dem::Packing small_voronoi(double side, std::uint64_t seed) {
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, side, -side, 0.0);
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.seed = seed;
  return cosim::dem::make_voronoi_packing(region, cosim::dem::make_seeds(region, seeds), 5.0, kMaterial,
                                          {4.0 * kMaterial.mu, 0.12});
}

// −K u by a plain loop over links with the textbook formulas (reference for the kernels).
void reference_forces(const cosim::dem::Packing& p, const std::vector<double>& u, const std::vector<double>& theta,
                      std::vector<double>& f, std::vector<double>& m) {
  f.assign(2 * p.n_particles(), 0.0);
  m.assign(p.n_particles(), 0.0);
  for (std::size_t l = 0; l < p.n_links(); ++l) {
    const auto i = static_cast<std::size_t>(p.first[l]);
    const auto j = static_cast<std::size_t>(p.second[l]);
    const double n[2] = {p.nx[l], p.nz[l]};
    const double t[2] = {-p.nz[l], p.nx[l]};
    const double du[2] = {u[2 * j] - u[2 * i], u[2 * j + 1] - u[2 * i + 1]};
    const double h = 0.5 * p.length[l];
    const double dn = du[0] * n[0] + du[1] * n[1];
    const double ds = du[0] * t[0] + du[1] * t[1] - h * (theta.empty() ? 0.0 : theta[i] + theta[j]);
    for (int c = 0; c < 2; ++c) {
      const double fc = p.normal_stiffness[l] * dn * n[c] + p.shear_stiffness[l] * ds * t[c];
      f[2 * i + static_cast<std::size_t>(c)] += fc;
      f[2 * j + static_cast<std::size_t>(c)] -= fc;
    }
    m[i] += h * p.shear_stiffness[l] * ds;
    m[j] += h * p.shear_stiffness[l] * ds;
  }
}

double max_relative_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double scale = 0.0, difference = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    scale = std::max(scale, std::abs(b[k]));
    difference = std::max(difference, std::abs(a[k] - b[k]));
  }
  return difference / scale;
}

}  // namespace

TEST_CASE("lattice and Voronoi cells tile the region, lattice springs are 4 mu / sqrt 3", "[unit][dem][packing]") {
  const double a = 5.0;
  const auto region = cosim::dem::ConvexRegion::rectangle(-52.0, 61.0, -47.0, 0.0);
  const auto lattice = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial);
  const double interior_area = 0.5 * kSqrt3 * a * a;
  std::size_t n_interior = 0;
  double worst_interior = 0.0;
  for (std::size_t i = 0; i < lattice.n_particles(); ++i) {
    if (lattice.on_boundary[i]) continue;
    ++n_interior;
    worst_interior = std::max(worst_interior, std::abs(lattice.area[i] / interior_area - 1.0));
  }
  const double k = 4.0 * kMaterial.mu / kSqrt3;
  std::size_t n_full = 0;
  for (std::size_t l = 0; l < lattice.n_links(); ++l) {
    if (std::abs(lattice.normal_stiffness[l] / k - 1.0) < 1e-12) ++n_full;
  }
  const auto voronoi = small_voronoi(80.0, 5);
  std::printf("lattice: %zu particles (%zu interior, cell area error %.1e), total area %.10g m^2 vs region %.10g; "
              "%zu of %zu links at k = 4 mu/sqrt(3); Voronoi: %zu particles, total area %.10g m^2 vs 6400\n",
              lattice.n_particles(), n_interior, worst_interior, lattice.total_area(), region.area(), n_full,
              lattice.n_links(), voronoi.n_particles(), voronoi.total_area());
  CHECK(worst_interior < 1e-12);
  CHECK(std::abs(lattice.total_area() / region.area() - 1.0) < 1e-12);
  CHECK(std::abs(voronoi.total_area() / 6400.0 - 1.0) < 1e-12);
  CHECK(n_full > lattice.n_links() * 8 / 10);
  CHECK(lattice.total_mass() == Approx(kMaterial.density * region.area()).epsilon(1e-12));
  // Links are sorted by first particle, first < second, and point from first to second.
  for (const auto* p : {&lattice, &voronoi}) {
    for (std::size_t l = 0; l < p->n_links(); ++l) {
      REQUIRE(p->first[l] < p->second[l]);
      if (l > 0) REQUIRE(p->first[l - 1] <= p->first[l]);
    }
  }
}

TEST_CASE("link operator against a plain reference assembly, one and two threads", "[unit][dem][kernels]") {
  for (const bool rotations : {false, true}) {
    // ~45000 links, enough for the two-thread partition (>= 20000 links per thread).
    const cosim::dem::Packing p =
        rotations ? small_voronoi(580.0, 9)
                  : cosim::dem::make_triangular_lattice(cosim::dem::ConvexRegion::rectangle(0.0, 900.0, -420.0, 0.0), 5.0,
                                                        {0.0, 0.0}, kMaterial);
    const std::size_t n = p.n_particles();
    std::mt19937_64 generator(1);
    std::uniform_real_distribution<double> uniform(-1e-4, 1e-4);
    std::vector<double> u(2 * n), theta(rotations ? n : 0);
    for (double& v : u) v = uniform(generator);
    for (double& v : theta) v = 1e-3 * uniform(generator);
    std::vector<double> f_ref, m_ref;
    reference_forces(p, u, theta, f_ref, m_ref);
    cosim::dem::LinkOperator op(p, cosim::dem::BreakingThresholds{});
    std::vector<double> f1(2 * n), m1(n), f2(2 * n), m2(n);
    op.set_thread_count(1);
    op.apply(u.data(), theta.data(), f1.data(), m1.data(), false);
    op.set_thread_count(2);
    const int threads = op.thread_count();
    op.apply(u.data(), theta.data(), f2.data(), m2.data(), false);
    const double e1 = max_relative_difference(f1, f_ref);
    const double e2 = max_relative_difference(f2, f_ref);
    std::printf("%s: %zu links; kernel vs reference max relative difference %.1e (1 thread), %.1e (%d threads)",
                rotations ? "Voronoi, normal + shear" : "lattice, central", p.n_links(), e1, e2, threads);
    CHECK(threads == 2);
    CHECK(e1 < 1e-13);  // same arithmetic up to summation order
    CHECK(e2 < 1e-13);
    if (rotations) {
      m1.resize(n);
      const double em = std::max(max_relative_difference(m1, m_ref), max_relative_difference(m2, m_ref));
      std::printf("; moments %.1e", em);
      CHECK(em < 1e-13);
      // The strain energy is ½ uᵀ K u = −½ uᵀ f.
      double work = 0.0;
      for (std::size_t k = 0; k < 2 * n; ++k) work -= 0.5 * u[k] * f_ref[k];
      for (std::size_t k = 0; k < n; ++k) work -= 0.5 * theta[k] * m_ref[k];
      const double energy = op.strain_energy(u.data(), theta.data());
      std::printf("; strain energy vs -u.f/2: %.1e", std::fabs(energy / work - 1.0));
      CHECK(energy == Approx(work).epsilon(1e-12));
    }
    std::printf("\n");
  }
}

TEST_CASE("point location: barycentric weights reproduce linear fields", "[unit][dem][packing]") {
  const auto p = small_voronoi(60.0, 2);
  std::vector<cosim::dem::Vec2> points(p.n_particles());
  for (std::size_t i = 0; i < p.n_particles(); ++i) points[i] = {p.x[i], p.z[i]};
  const cosim::dem::TriangleLocator locator(points);
  double worst = 0.0;
  for (const auto& q : {cosim::dem::Vec2{13.3, -27.1}, cosim::dem::Vec2{0.0, 0.0}, cosim::dem::Vec2{31.0, 0.0},
                        cosim::dem::Vec2{60.0, -60.0}, cosim::dem::Vec2{59.9, -0.1}}) {
    const auto w = locator.locate(q);
    REQUIRE(w.has_value());
    double value = 0.0;
    for (std::size_t k = 0; k < 3; ++k) {
      const auto i = static_cast<std::size_t>(w->particle[k]);
      CHECK(w->weight[k] >= 0.0);
      value += w->weight[k] * (2.0 * p.x[i] - 3.0 * p.z[i] + 1.0);
    }
    worst = std::max(worst, std::abs(value - (2.0 * q.x - 3.0 * q.z + 1.0)));
  }
  std::printf("barycentric interpolation of a linear field: max error %.1e\n", worst);
  CHECK(worst < 1e-11);
  CHECK_FALSE(locator.locate({70.0, -10.0}).has_value());
}

TEST_CASE("time-step estimate against the lattice's analytic maximum frequency", "[unit][dem][timestep]") {
  // Periodic triangular lattice: ω_max² = 6 k/m (wave vector at the M point), so dt_crit = 2/sqrt(6 k/m).
  const auto packing = cosim::dem::make_periodic_triangular_lattice(24, 24, 5.0, kMaterial);
  const double k = packing.normal_stiffness[0];
  const double m = packing.mass[0];
  const double exact = 2.0 / std::sqrt(6.0 * k / m);
  const cosim::dem::DemModel model(packing, kMaterial, cosim::dem::BreakingThresholds{}, std::nullopt, {});
  const auto limits = model.time_step_limits();
  std::printf("periodic lattice: stable dt estimate %.8e s, analytic %.8e s (error %+.2e); Gershgorin %.6e s; "
              "critical Courant number on the spacing %.4f (analytic sqrt(3)/2 = %.4f)\n",
              limits.stability, exact, limits.stability / exact - 1.0, limits.guaranteed,
              limits.stability / limits.cfl_reference, 0.5 * kSqrt3);
  // Lanczos converges to the extreme eigenvalue from below (the estimate can only be slightly too large).
  CHECK(limits.stability == Approx(exact).epsilon(1e-6));
  CHECK(limits.guaranteed <= limits.stability);
}

TEST_CASE("snapshots: HDF5 with an XDMF companion, and broken-link output", "[integration][dem][output]") {
  const std::string dir = std::string(COSIM_BINARY_DIR) + "/test_dem_snapshots";
  const std::string text = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[packing]
type = "triangular_lattice"
spacing = 5.0
[packing.region]
type = "rectangle"
xmin = 0.0
xmax = 100.0
zmin = -40.0
zmax = 0.0
[breaking]
normal_strain = 1e-8
[source]
x = 50.0
z = 0.0
direction = [0.0, -1.0]
amplitude = 2.0e5
central_frequency = 50.0
delay = 0.01
[time]
duration = 0.03
dt = "auto"
[[receivers]]
name = "r1"
x = 52.5
z = 0.0
[snapshots]
every = 10
)";
  const auto config = cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "snapshots.toml"));
  cosim::dem::RunOptions options;
  options.output_directory = dir;
  const auto result = cosim::dem::run_dem(config, options);
  std::ifstream xdmf(dir + "/snapshots.xdmf");
  REQUIRE(xdmf.good());
  std::stringstream content;
  content << xdmf.rdbuf();
  const std::string xml = content.str();
  std::size_t n_grids = 0;
  for (std::size_t at = xml.find("<Grid Name=\"particles_"); at != std::string::npos; at = xml.find("<Grid Name=\"particles_", at + 1)) {
    ++n_grids;
  }
  const long expected = result.n_steps / 10 + 1 + (result.n_steps % 10 ? 1 : 0);
  std::printf("snapshots: %zu particle grids in the XDMF file (expected %ld); %zu links broken; files in %s\n", n_grids,
              expected, result.break_events.size(), dir.c_str());
  CHECK(static_cast<long>(n_grids) == expected);
  CHECK(xml.find("TopologyType=\"Polyvertex\"") != std::string::npos);
  CHECK(xml.find("TopologyType=\"Polyline\"") != std::string::npos);
  CHECK(!result.break_events.empty());
  for (const char* file : {"/snapshots.h5", "/seismograms.h5", "/receivers/r1.csv", "/energy.h5", "/broken_links.h5",
                           "/broken_links.csv"}) {
    CHECK(std::ifstream(dir + file).good());
  }
  // Every dataset the XDMF file references exists with the stated shape (h5py, when available).
  const std::string script = dir + "/check_xdmf.py";
  std::ofstream(script) << "import re, sys, h5py\n"
                           "xml = open(sys.argv[1] + '/snapshots.xdmf').read()\n"
                           "items = re.findall(r'Dimensions=\"([0-9 ]+)\"[^>]*>snapshots.h5:([^<]+)<', xml)\n"
                           "f = h5py.File(sys.argv[1] + '/snapshots.h5', 'r')\n"
                           "bad = [p for d, p in items if tuple(int(x) for x in d.split()) != f[p].shape]\n"
                           "print(len(items), 'references,', len(bad), 'bad')\n"
                           "last = sorted(k for k in f if k.startswith('step_'))[-1]\n"
                           "broken, damage = f[last + '/broken'][:], f[last + '/damage'][:]\n"
                           "same = bool(((damage == 1.0) == (broken == 1)).all() and ((damage == 0.0) | (damage == 1.0)).all())\n"
                           "print(int(broken.sum()), 'broken links in', last, '; brittle damage is 0 or 1, 1 where broken:', same)\n"
                           "sys.exit(1 if bad or not items or not same or broken.sum() == 0 else 0)\n";
  if (std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") == 0) {
    CHECK(std::system(("/usr/bin/python3 " + script + " " + dir).c_str()) == 0);
  } else {
    WARN("h5py not available: XDMF references not checked against the HDF5 file");
  }
}

TEST_CASE("Poisson-disk seeds: minimum distance, coverage, a valid packing", "[unit][dem][packing]") {
  const auto region = cosim::dem::ConvexRegion({{0.0, -80.0}, {90.0, -70.0}, {100.0, 0.0}, {-10.0, 0.0}});
  cosim::dem::SeedParameters seeds;
  seeds.process = cosim::dem::SeedProcess::poisson_disk;
  seeds.spacing = 5.0;
  seeds.min_distance = 0.85;
  seeds.seed = 4;
  const auto points = cosim::dem::make_seeds(region, seeds);
  double closest = 1e300;
  for (std::size_t i = 0; i < points.size(); ++i) {
    for (std::size_t j = i + 1; j < points.size(); ++j) {
      closest = std::min(closest, std::hypot(points[i].x - points[j].x, points[i].z - points[j].z));
    }
  }
  const auto packing = cosim::dem::make_voronoi_packing(region, points, 5.0, kMaterial, {4.0 * kMaterial.mu, 0.1});
  const double mean_area = packing.total_area() / static_cast<double>(packing.n_particles());
  std::printf("Poisson disk: %zu seeds in a %.0f m^2 quadrilateral, closest pair %.3f m (min %.3f), mean cell %.2f m^2, "
              "%zu links, total area error %.1e\n",
              points.size(), region.area(), closest, 0.85 * 5.0, mean_area, packing.n_links(),
              packing.total_area() / region.area() - 1.0);
  // Interior seeds keep the Poisson distance 0.85 a from every seed; boundary seeds are L / round(L / a) apart
  // along an edge of length L ≥ a, which is ≥ 2a/3.
  CHECK(closest >= 2.0 / 3.0 * 5.0 * (1.0 - 1e-12));
  CHECK(std::abs(packing.total_area() / region.area() - 1.0) < 1e-12);
  CHECK(mean_area > 10.0);
  CHECK(mean_area < 30.0);
}

TEST_CASE("blow-up detection names step, time and particle", "[unit][dem][timestep]") {
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 100.0, -50.0, 0.0);
  cosim::dem::DemModel model(cosim::dem::make_triangular_lattice(region, 5.0, {0.0, 0.0}, kMaterial), kMaterial,
                             cosim::dem::BreakingThresholds{}, std::nullopt, {});
  // 5 % above the stable limit (bypassing the driver's check): the highest mode grows by ~|λ| per step.
  model.set_time_step(1.05 * model.time_step_limits().stability);
  const auto& p = model.packing();
  std::vector<double> u(2 * p.n_particles()), v(2 * p.n_particles(), 0.0);
  for (std::size_t i = 0; i < p.n_particles(); ++i) u[2 * i] = 1e-9 * std::sin(0.37 * static_cast<double>(i));
  model.set_state(u, v);
  const double bound = 10.0 * model.energy().total_mechanical();
  std::string message;
  long failed_at = -1;
  for (long n = 1; n <= 5000 && failed_at < 0; ++n) {
    model.step();
    if (n % 10 == 0) {
      try {
        model.check_state(bound);
      } catch (const cosim::Error& error) {
        message = error.what();
        failed_at = n;
      }
    }
  }
  std::printf("dt = 1.05 x stable: stopped at step %ld: %s\n", failed_at, message.c_str());
  REQUIRE(failed_at > 0);
  CHECK(message.find("DEM run unstable at step " + std::to_string(failed_at)) != std::string::npos);
  CHECK(message.find(" at particle ") != std::string::npos);
  CHECK(message.find("Reduce dt") != std::string::npos);
}

TEST_CASE("a packing in a convex polygon from the configuration, a non-convex one is refused", "[unit][dem][packing]") {
  auto text = [](const std::string& vertices) {
    return R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[packing]
type = "triangular_lattice"
spacing = 5.0
origin = [0.0, 0.0]
[packing.region]
type = "polygon"
)" + vertices + R"(
[time]
duration = 0.01
dt = "auto"
)";
  };
  const std::string pentagon = "[[packing.region.vertices]]\nx = -50.0\nz = 0.0\n[[packing.region.vertices]]\nx = -40.0\n"
                               "z = -60.0\n[[packing.region.vertices]]\nx = 30.0\nz = -80.0\n[[packing.region.vertices]]\n"
                               "x = 70.0\nz = -20.0\n[[packing.region.vertices]]\nx = 60.0\nz = 0.0\n";
  const auto config = cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text(pentagon), "polygon.toml"));
  const auto packing = cosim::dem::build_packing(config);
  const cosim::dem::ConvexRegion region(config.packing.region);
  std::printf("pentagon region: %zu particles, %zu links, area %.6f m^2 (region %.6f m^2)\n", packing.n_particles(),
              packing.n_links(), packing.total_area(), region.area());
  CHECK(packing.total_area() == Approx(region.area()).epsilon(1e-12));
  const std::string dart = "[[packing.region.vertices]]\nx = 0.0\nz = 0.0\n[[packing.region.vertices]]\nx = 50.0\n"
                           "z = -50.0\n[[packing.region.vertices]]\nx = 0.0\nz = -20.0\n[[packing.region.vertices]]\n"
                           "x = -50.0\nz = -50.0\n";
  try {
    cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text(dart), "dart.toml"));
    FAIL("a non-convex region was accepted");
  } catch (const cosim::ConfigError& error) {
    std::printf("non-convex region: %s\n", error.what());
    CHECK(std::string(error.what()).find("not convex") != std::string::npos);
  }
}
