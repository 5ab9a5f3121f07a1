// Energy of the DEM time stepping: conservation in a free, undamped sample (lattice; Voronoi with rotations),
// the energy released by breaking links accounted for, and deterministic breaking.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

namespace {

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);

// ½ vᵀMv + ½ uᵀKu − dt²/8 aᵀMa (rotations included): for central differences on M ü = −K u this quadratic
// form is an exact invariant of the one-step map, so in a free sample it may only change by round-off.
double shadow_energy(const cosim::dem::DemModel& model) {
  const auto& p = model.packing();
  const auto& a = model.integrator().acceleration();
  double ama = 0.0;
  for (std::size_t i = 0; i < p.n_particles(); ++i) {
    ama += p.mass[i] * (a[2 * i] * a[2 * i] + a[2 * i + 1] * a[2 * i + 1]);
  }
  if (const auto* r = model.rotation_integrator()) {
    for (std::size_t i = 0; i < p.n_particles(); ++i) ama += p.inertia[i] * r->acceleration()[i] * r->acceleration()[i];
  }
  const double dt = model.time_step();
  return model.energy().total_mechanical() - dt * dt / 8.0 * ama;
}

// A smooth, non-symmetric initial displacement and velocity.
void initial_state(cosim::dem::DemModel& model, double amplitude, std::vector<double>* rotation = nullptr) {
  const auto& p = model.packing();
  const std::size_t n = p.n_particles();
  std::vector<double> u(2 * n), v(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const double x = p.x[i], z = p.z[i];
    u[2 * i] = amplitude * (std::sin(0.031 * x + 0.2) + 0.5 * std::cos(0.047 * z - 0.013 * x));
    u[2 * i + 1] = amplitude * (std::cos(0.023 * x) * std::sin(0.041 * z + 0.7));
    v[2 * i] = 300.0 * amplitude * std::cos(0.019 * x - 0.029 * z);
    v[2 * i + 1] = 300.0 * amplitude * std::sin(0.037 * x + 0.011 * z);
  }
  if (rotation) {
    rotation->assign(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) (*rotation)[i] = 1e-3 * amplitude * std::sin(0.05 * p.x[i] + 0.03 * p.z[i]);
  }
  model.set_state(u, v, rotation ? *rotation : std::vector<double>{});
}

// Records under dem.energy.<key> for docs/RESULTS.md what it asserts.
void check_conservation(cosim::dem::DemModel& model, const char* name, long n_steps, const std::string& key) {
  const double h0 = shadow_energy(model);
  const double e0 = model.energy().total_mechanical();
  double worst_shadow = 0.0, worst_plain = 0.0;
  double first_quarter = 0.0, last_quarter = 0.0;
  for (long n = 1; n <= n_steps; ++n) {
    model.step();
    const double h = shadow_energy(model);
    const double e = model.energy().total_mechanical();
    worst_shadow = std::max(worst_shadow, std::abs(h - h0) / h0);
    worst_plain = std::max(worst_plain, std::abs(e - e0) / e0);
    const double quarter = static_cast<double>(n_steps / 4);
    if (n <= n_steps / 4) first_quarter += e / quarter;
    if (n > n_steps - n_steps / 4) last_quarter += e / quarter;
  }
  const double drift = (last_quarter - first_quarter) / e0;
  std::printf("%s: %zu particles, %ld steps: shadow energy max relative change %.2e; kinetic + strain max relative "
              "oscillation %.2e, drift between first and last quarters %.2e\n",
              name, model.packing().n_particles(), n_steps, worst_shadow, worst_plain, drift);
  cosim::testing::record_result("dem.energy." + key + ".shadow_energy_change", worst_shadow, cosim::testing::below(1e-10),
                                cosim::testing::Unit::ratio,
                                std::string(name) + ": max relative change of the shadow energy",
                                cosim::testing::Shown::round_off);
  cosim::testing::record_result("dem.energy." + key + ".mean_energy_drift", std::abs(drift), cosim::testing::below(1e-4),
                                cosim::testing::Unit::ratio,
                                std::string(name) + ": |relative drift of the mean energy|, first to last quarter");
  // Round-off of ~1e5 terms accumulated over the run: 1e-10 leaves a factor ~100 of margin.
  CHECK(worst_shadow < 1e-10);
  // The plain energy oscillates by O((ω dt)²) but does not drift: its quarter averages agree to 1e-4.
  CHECK(std::abs(drift) < 1e-4);
}

}  // namespace

TEST_CASE("energy is conserved in a free, undamped lattice sample", "[integration][dem][energy]") {
  const double a = 5.0;
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 150.0, -100.0, 0.0);
  cosim::dem::DemModel model(cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial), kMaterial,
                             cosim::dem::BreakingThresholds{}, std::nullopt, {});
  model.set_time_step(0.9 * model.time_step_limits().stability);
  initial_state(model, 1e-5);
  check_conservation(model, "lattice, dt = 0.9 x stable", 3000, "lattice");
}

TEST_CASE("energy is conserved in a free, undamped Voronoi sample with rotations", "[integration][dem][energy]") {
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 150.0, -100.0, 0.0);
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.seed = 11;
  cosim::dem::DemModel model(cosim::dem::make_voronoi_packing(region, cosim::dem::make_seeds(region, seeds), 5.0,
                                                              kMaterial, {4.0 * kMaterial.mu, 0.12}),
                             kMaterial, cosim::dem::BreakingThresholds{}, std::nullopt, {});
  model.set_time_step(0.9 * model.time_step_limits().stability);
  std::vector<double> rotation;
  initial_state(model, 1e-5, &rotation);
  check_conservation(model, "Voronoi, dt = 0.9 x stable", 3000, "voronoi");
}

TEST_CASE("energy released by breaking links is accounted for, and breaking is deterministic",
          "[integration][dem][energy][breaking]") {
  // A free lattice block stretched by an initial velocity v_x = V (x − x_c)/L: the links fail in tension.
  const double a = 5.0;
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 200.0, -60.0, 0.0);
  cosim::dem::BreakingThresholds breaking;
  breaking.normal_strain = 2e-5;
  struct Outcome {
    std::vector<cosim::dem::BreakEvent> events;
    double balance_error = 0.0;   ///< max |balance − initial| / initial
    double released = 0.0;        ///< J/m
    double initial = 0.0;         ///< J/m
  };
  auto run = [&](double courant_fraction, double duration) {
    cosim::dem::DemModel model(cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial), kMaterial,
                               breaking, std::nullopt, {});
    model.set_time_step(courant_fraction * model.time_step_limits().stability);
    const auto& p = model.packing();
    std::vector<double> u(2 * p.n_particles(), 0.0), v(2 * p.n_particles(), 0.0);
    for (std::size_t i = 0; i < p.n_particles(); ++i) {
      v[2 * i] = 0.2 * (p.x[i] - 100.0) / 100.0 * (1.0 + 0.3 * std::sin(0.1 * p.z[i]));
    }
    model.set_state(u, v);
    Outcome outcome;
    outcome.initial = model.energy().balance();
    const long n_steps = std::lround(duration / model.time_step());
    for (long n = 0; n < n_steps; ++n) {
      model.step();
      outcome.balance_error = std::max(outcome.balance_error,
                                       std::abs(model.energy().balance() - outcome.initial) / outcome.initial);
    }
    outcome.released = model.energy().released;
    outcome.events = model.break_events();
    std::printf("breaking block, dt = %.2f x stable, %ld steps: %zu of %zu links broken, released %.4e J/m of %.4e J/m "
                "initial (%.1f %%); balance kinetic + strain + released: max relative change %.2e\n",
                courant_fraction, n_steps, outcome.events.size(), p.n_links(), outcome.released, outcome.initial,
                100.0 * outcome.released / outcome.initial, outcome.balance_error);
    return outcome;
  };
  const double duration = 0.06;  // s
  const Outcome coarse = run(0.5, duration);
  const Outcome fine = run(0.25, duration);
  CHECK(coarse.events.size() > 100);
  // Accounted for: without `released` the balance would be off by released/initial (~20 %). What remains is the
  // time-discretisation error at each break (the link's force vanishes between two steps; the shadow invariant
  // of central differences jumps), first order in dt: it must be a small fraction of the released energy and
  // shrink with dt.
  cosim::testing::record_result("dem.energy.breaking.balance_dt050", coarse.balance_error,
                                cosim::testing::below(0.1 * coarse.released / coarse.initial),
                                cosim::testing::Unit::ratio,
                                "breaking block, dt = 0.5 x stable: max relative change of kinetic + strain + released "
                                "(bound: 0.1 x released / initial)");
  cosim::testing::record_result("dem.energy.breaking.balance_dt025", fine.balance_error,
                                cosim::testing::below(0.75 * coarse.balance_error), cosim::testing::Unit::ratio,
                                "breaking block, dt = 0.25 x stable: the same (bound: 0.75 x the value at 0.5)");
  CHECK(coarse.balance_error < 0.1 * coarse.released / coarse.initial);
  CHECK(fine.balance_error < 0.75 * coarse.balance_error);
  // Deterministic: the same input gives the same breaks, link by link and step by step.
  const Outcome again = run(0.5, duration);
  REQUIRE(coarse.events.size() == again.events.size());
  bool identical = true;
  for (std::size_t k = 0; k < coarse.events.size(); ++k) {
    identical = identical && coarse.events[k].link == again.events[k].link && coarse.events[k].step == again.events[k].step;
  }
  std::printf("two identical runs: %zu break events each, identical: %s\n", coarse.events.size(), identical ? "yes" : "no");
  CHECK(identical);
  // The lattice's central links fail in tension only (mode I).
  CHECK(std::all_of(coarse.events.begin(), coarse.events.end(),
                    [](const auto& b) { return b.mode == cosim::dem::FailureMode::tension; }));
}

TEST_CASE("Voronoi links fail in shear and their energy is accounted for", "[integration][dem][energy][breaking]") {
  // A free Voronoi block sheared by an initial velocity v_x = V (z − z_c)/H; the normal threshold is out of
  // reach, so every failure is a shear failure (|δs| > γ_c l).
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 150.0, -80.0, 0.0);
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.seed = 21;
  cosim::dem::BreakingThresholds breaking;
  breaking.normal_strain = 1.0;
  breaking.shear_strain = 2e-5;
  cosim::dem::DemModel model(cosim::dem::make_voronoi_packing(region, cosim::dem::make_seeds(region, seeds), 5.0,
                                                              kMaterial, {4.0 * kMaterial.mu, 0.12}),
                             kMaterial, breaking, std::nullopt, {});
  model.set_time_step(0.25 * model.time_step_limits().stability);
  const auto& p = model.packing();
  std::vector<double> u(2 * p.n_particles(), 0.0), v(2 * p.n_particles(), 0.0);
  for (std::size_t i = 0; i < p.n_particles(); ++i) v[2 * i] = 0.3 * (p.z[i] + 40.0) / 40.0;
  model.set_state(u, v);
  const double initial = model.energy().balance();
  double worst = 0.0;
  for (int n = 0; n < 300; ++n) {
    model.step();
    worst = std::max(worst, std::abs(model.energy().balance() - initial) / initial);
  }
  const auto e = model.energy();
  std::printf("sheared Voronoi block: %zu of %zu links broken in shear, released %.4e J/m of %.4e J/m (%.1f %%); "
              "balance max relative change %.2e\n",
              model.n_broken(), p.n_links(), e.released, initial, 100.0 * e.released / initial, worst);
  CHECK(model.n_broken() > 10);
  // Every break is recorded as a shear failure (mode II).
  const auto shear_breaks = std::count_if(model.break_events().begin(), model.break_events().end(), [](const auto& b) {
    return b.mode == cosim::dem::FailureMode::shear;
  });
  CHECK(static_cast<std::size_t>(shear_breaks) == model.break_events().size());
  // As for the tensile block: the remaining error is first order in dt and a small fraction of the release.
  cosim::testing::record_result("dem.energy.shear_breaking.balance", worst, cosim::testing::below(0.1 * e.released / initial),
                                cosim::testing::Unit::ratio,
                                "sheared Voronoi block: max relative change of kinetic + strain + released (bound: 0.1 x "
                                "released / initial)");
  CHECK(worst < 0.1 * e.released / initial);
}
