// An explosive line source in a DEM lattice box against the SEM run of the same problem (the same free box,
// material, source and receivers, the same time step) and against the exact full-space solution
// (line_source_analytic.hpp); the energy balance against the point force's in the same box.
//
// Lattice: a = 5 m, fc = 14.5 Hz: 17.7 particles per minimum P wavelength (λ_min = vp / 2.5 fc = 88 m), 44 at fc.
// SEM reference: 20 m elements of degree 5 (22 GLL points per minimum wavelength; 0.05–0.1 % from the exact
// solution at 20 points, tests/sem_solver/test_explosive_source.cpp). Both step with dt = 0.2 a / vp, so the
// central-difference phase error is common to both and the DEM–SEM difference is the lattice's own error: the
// dispersion of its P wave (−0.34 % of vp at 20 particles per wavelength, docs/DEM.md) and the spread of the
// source over the six triangles around the source particle (one triangle when the source is inside one).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/line_source_analytic.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_run.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_run.hpp"
#include "../support/results_record.hpp"

namespace {

struct Azimuth {
  double degrees;
  const char* name;
};

// Receivers at 300 m (3.4 λ_min) at azimuths along a lattice direction (0°), between two (30°), across the
// rows (90°) and generic (15°). The box is ±750 m around the source: the first reflection off its free edges
// reaches a receiver at (2·750 − 300)/vp + t0 − 1.5/fc = 0.37 s, after the window (0.30 s, when the pulse has
// passed 300 m; both models have the same free box, so the window only keeps the comparison in the full space).
constexpr double kDistance = 300.0;
const std::vector<Azimuth> kAzimuths{{0.0, "a0"}, {15.0, "a15"}, {30.0, "a30"}, {90.0, "a90"}};

std::string shared_tables(double xs, double zs, const std::string& source_kind, double dt) {
  std::ostringstream text;
  text.precision(17);
  text << "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n[source]\n" << source_kind
       << "x = " << xs << "\nz = " << zs << "\ncentral_frequency = 14.5\ndelay = 0.1\n"
       << "[time]\nduration = 0.30\ndt = " << dt << "\n[output]\nenergy_every = 5\n";
  for (const Azimuth& a : kAzimuths) {
    const double angle = a.degrees * M_PI / 180.0;
    text << "[[receivers]]\nname = \"" << a.name << "\"\nx = " << xs + kDistance * std::cos(angle)
         << "\nz = " << zs + kDistance * std::sin(angle) << "\n";
  }
  return text.str();
}

const std::string kExplosive = "mechanism = \"explosive\"\nmoment = 1.0e6\n";
const std::string kForce = "direction = [0.6, -0.8]\namplitude = 2.0e5\n";

std::string dem_text(double xs, double zs, const std::string& source_kind, double dt, double spacing = 5.0,
                     double half_width = 750.0) {
  std::ostringstream packing;
  packing.precision(17);
  packing << "[packing]\ntype = \"triangular_lattice\"\nspacing = " << spacing << "\norigin = [0.0, 0.0]\n"
          << "surface_mass_correction = 0.0\n[packing.region]\ntype = \"rectangle\"\nxmin = " << -half_width
          << "\nxmax = " << half_width << "\nzmin = " << -half_width << "\nzmax = " << half_width << "\n";
  return packing.str() + shared_tables(xs, zs, source_kind, dt);
}

std::string sem_text(double xs, double zs, const std::string& source_kind, double dt) {
  return "[mesh]\nxmin = -750.0\nxmax = 750.0\nzmin = -750.0\nzmax = 750.0\nelement_size = 20.0\ndegree = 5\n"
         "absorbing = []\n" + shared_tables(xs, zs, source_kind, dt);
}

double relative_l2(const std::vector<double>& values, const std::vector<double>& reference) {
  double difference = 0.0, norm = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    difference += (values[i] - reference[i]) * (values[i] - reference[i]);
    norm += reference[i] * reference[i];
  }
  return std::sqrt(difference / norm);
}

// ‖values‖ / ‖reference‖.
double norm_ratio(const std::vector<double>& values, const std::vector<double>& reference) {
  double value_norm = 0.0, reference_norm = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    value_norm += values[i] * values[i];
    reference_norm += reference[i] * reference[i];
  }
  return std::sqrt(value_norm / reference_norm);
}

// Radial displacement of a seismogram, the source at (xs, zs).
std::vector<double> radial(const cosim::Seismogram& s, double xs, double zs) {
  const double dx = s.x - xs, dz = s.z - zs, r = std::hypot(dx, dz);
  std::vector<double> u(s.time.size());
  for (std::size_t k = 0; k < u.size(); ++k) u[k] = (s.ux[k] * dx + s.uz[k] * dz) / r;
  return u;
}

std::vector<double> transverse(const cosim::Seismogram& s, double xs, double zs) {
  const double dx = s.x - xs, dz = s.z - zs, r = std::hypot(dx, dz);
  std::vector<double> u(s.time.size());
  for (std::size_t k = 0; k < u.size(); ++k) u[k] = (-s.ux[k] * dz + s.uz[k] * dx) / r;
  return u;
}

double max_balance(const cosim::TimeSeriesTable& energy, double* max_work) {
  const auto& balance = energy.column("balance");
  const auto& work = energy.column("source_work");
  *max_work = *std::max_element(work.begin(), work.end());
  double worst = 0.0;
  for (const double b : balance) worst = std::max(worst, std::abs(b));
  return worst / *max_work;
}

struct Comparison {
  std::vector<double> dem_vs_sem, dem_vs_exact, sem_vs_exact, dem_transverse;
  double dem_balance = 0.0, sem_balance = 0.0;
};

constexpr double kCourantNumber = 0.2;  // on the lattice spacing (docs/DEM.md: accuracy sets it)

Comparison compare(double xs, double zs, double spacing, const char* label) {
  const double dt = kCourantNumber * spacing / cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25).p_wave_speed;
  const auto dem = cosim::dem::parse_dem_config(
      *cosim::ConfigDocument::parse_string(dem_text(xs, zs, kExplosive, dt, spacing), "dem.toml"));
  const auto sem = cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(sem_text(xs, zs, kExplosive, dt), "sem.toml"));
  cosim::dem::RunOptions dem_options;
  dem_options.write_files = false;
  cosim::sem::RunOptions sem_options;
  sem_options.write_files = false;
  const cosim::dem::RunResult dem_run = cosim::dem::run_dem(dem, dem_options);
  const cosim::sem::RunResult sem_run = cosim::sem::run_sem(sem, sem_options);
  REQUIRE(dem_run.time_step == sem_run.time_step);
  const cosim::analytic::ElasticFullSpace medium{dem.material.density, dem.material.p_wave_speed};
  Comparison c;
  std::printf("%s: source (%g, %g) m, %zu particles, dt = %.4g s (%ld steps)\n", label, xs, zs, dem_run.n_particles,
              dem_run.time_step, dem_run.n_steps);
  for (std::size_t i = 0; i < kAzimuths.size(); ++i) {
    const cosim::Seismogram& d = dem_run.seismograms[i];
    const cosim::Seismogram& s = sem_run.seismograms[i];
    REQUIRE(d.time.size() == s.time.size());
    const std::vector<double> u_dem = radial(d, xs, zs), u_sem = radial(s, xs, zs);
    const std::vector<double> exact = cosim::analytic::explosive_line_source_radial_displacement(
        medium, dem.source->time_function, kDistance, d.time);
    c.dem_vs_sem.push_back(relative_l2(u_dem, u_sem));
    c.dem_vs_exact.push_back(relative_l2(u_dem, exact));
    c.sem_vs_exact.push_back(relative_l2(u_sem, exact));
    c.dem_transverse.push_back(norm_ratio(transverse(d, xs, zs), exact));
    std::printf("  azimuth %4.0f deg, r = %g m: u_r DEM vs SEM %.3f %%, DEM vs exact %.3f %%, SEM vs exact %.3f %%; "
                "DEM transverse %.3f %% of u_r\n",
                kAzimuths[i].degrees, kDistance, 100.0 * c.dem_vs_sem.back(), 100.0 * c.dem_vs_exact.back(),
                100.0 * c.sem_vs_exact.back(), 100.0 * c.dem_transverse.back());
  }
  double dem_work = 0.0, sem_work = 0.0;
  c.dem_balance = max_balance(dem_run.energy, &dem_work);
  c.sem_balance = max_balance(sem_run.energy, &sem_work);
  std::printf("  energy balance max |E_k + E_s - W_src| / max W_src: DEM %.3e (W_src %.4e J/m), SEM %.3e (%.4e J/m)\n",
              c.dem_balance, dem_work, c.sem_balance, sem_work);
  return c;
}

// Records for docs/RESULTS.md, under dem.explosive.<key>.<azimuth>, the misfits a test asserts: the DEM against the
// SEM with `dem_bound`, the SEM against the exact solution with `sem_bound` (if > 0), and the DEM's energy balance.
void record(const Comparison& c, const std::string& key, const std::string& what, double dem_bound, double sem_bound) {
  using namespace cosim::testing;
  for (std::size_t i = 0; i < c.dem_vs_sem.size(); ++i) {
    const std::string receiver = key + "." + kAzimuths[i].name;
    char where[64];
    std::snprintf(where, sizeof where, "r = %g m, azimuth %g°", kDistance, kAzimuths[i].degrees);
    record_result(receiver + ".dem_vs_sem", c.dem_vs_sem[i], below(dem_bound), Unit::fraction,
                  what + ", " + where + ": DEM u_r against the SEM's, relative L2");
    if (sem_bound > 0.0) {
      record_result(receiver + ".sem_vs_exact", c.sem_vs_exact[i], below(sem_bound), Unit::fraction,
                    what + ", " + where + ": SEM u_r against the exact solution, relative L2");
    }
  }
  record_result(key + ".dem_balance", c.dem_balance, below(2e-3), Unit::ratio,
                what + ": DEM max |E_k + E_s - W_src| / max W_src");
}

}  // namespace

TEST_CASE("DEM explosive source against the SEM of the same problem (17.7 particles per wavelength)",
          "[integration][dem][source][explosive]") {
  SECTION("source on a lattice particle (the six triangles around it)") {
    const Comparison c = compare(0.0, 0.0, 5.0, "explosion on a particle");
    record(c, "dem.explosive.on_particle", "explosion on a lattice particle, 5 m", 0.03, 0.005);
    for (std::size_t i = 0; i < c.dem_vs_sem.size(); ++i) {
      CHECK(c.dem_vs_sem[i] < 0.03);
      CHECK(c.sem_vs_exact[i] < 0.005);
    }
    CHECK(c.dem_balance < 2e-3);
  }
  SECTION("source inside a triangle") {
    const Comparison c = compare(1.3, 0.9, 5.0, "explosion inside a triangle");
    record(c, "dem.explosive.in_triangle", "explosion inside a lattice triangle, 5 m", 0.05, 0.0);
    for (std::size_t i = 0; i < c.dem_vs_sem.size(); ++i) CHECK(c.dem_vs_sem[i] < 0.05);
    CHECK(c.dem_balance < 2e-3);
  }
}

TEST_CASE("DEM energy balance: the explosive source closes it as the point force does", "[integration][dem][source][energy]") {
  const double dt = kCourantNumber * 5.0 / cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25).p_wave_speed;
  double balance[2] = {0.0, 0.0}, work[2] = {0.0, 0.0};
  const std::string kinds[2] = {kForce, kExplosive};
  for (int k = 0; k < 2; ++k) {
    // A closed box of ±400 m: the waves reflect inside it, which the balance must (and does) follow; the
    // receivers at 300 m are still inside.
    const auto config = cosim::dem::parse_dem_config(
        *cosim::ConfigDocument::parse_string(dem_text(1.3, 0.9, kinds[k], dt, 5.0, 400.0), "dem.toml"));
    cosim::dem::RunOptions options;
    options.write_files = false;
    balance[k] = max_balance(cosim::dem::run_dem(config, options).energy, &work[k]);
  }
  std::printf("DEM box of 800 m, dt = %.4g s: max |E_k + E_s - W_src| / max W_src: point force %.3e (W_src %.4e J/m), "
              "explosion %.3e (W_src %.4e J/m)\n", dt, balance[0], work[0], balance[1], work[1]);
  // The same O(dt²) error of the trapezoidal work sum and of the plain energy of central differences.
  cosim::testing::record_result("dem.explosive.closed_box.balance", balance[1],
                                cosim::testing::below(std::max(2e-3, 3.0 * balance[0])), cosim::testing::Unit::ratio,
                                "explosion in a closed 800 m DEM box: max |E_k + E_s - W_src| / max W_src (bound: "
                                "max(2e-3, 3 x the point force's))");
  CHECK(balance[1] < std::max(2e-3, 3.0 * balance[0]));
}

TEST_CASE("DEM explosive source against the SEM at half the spacing (35 particles per wavelength)",
          "[slow][dem][source][explosive]") {
  // The lattice's dispersion error falls as a²: a quarter of the 5 m misfits is expected.
  const Comparison c = compare(0.0, 0.0, 2.5, "explosion on a particle, a = 2.5 m");
  for (std::size_t i = 0; i < c.dem_vs_sem.size(); ++i) {
    cosim::testing::record_result(std::string("dem.explosive.on_particle_2_5m.") + kAzimuths[i].name + ".dem_vs_sem",
                                  c.dem_vs_sem[i], cosim::testing::below(0.01), cosim::testing::Unit::fraction,
                                  std::string("explosion on a lattice particle, 2.5 m, azimuth ") + kAzimuths[i].name +
                                      ": DEM u_r against the SEM's, relative L2");
  }
  for (std::size_t i = 0; i < c.dem_vs_sem.size(); ++i) CHECK(c.dem_vs_sem[i] < 0.01);
}
