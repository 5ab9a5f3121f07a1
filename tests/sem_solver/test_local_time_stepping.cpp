// The SEM's local time stepping (sem_solver/include/cosim/sem/local_time_stepping.hpp): a fine region at the
// level step and the rest of the mesh at `ratio` levels per step, by impulse splitting of the element forces.
// Checked in a closed free box whose fine region is stiff (vp 3× the surroundings', so its highest modes have
// ω Δt up to ~5 at the coarse step, past the impulse method's first resonance at π, as the DEM's modes are in a
// coupled run), with one layer of soft elements around it in the fine region, as a coupled run takes it:
// stable over 10⁵ coarse steps with no secular change of the energy, close to the single-rate run at the fine
// step, and ratio 1 the single-rate step bit for bit.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/sem/sem_model.hpp"
#include "../support/results_record.hpp"

namespace {

// A free 400 m × 300 m box of 25 m elements (degree 4), with a stiff 100 m × 75 m block in its middle (or, not
// `stiff`, a block of the background's material: the same elements, a homogeneous medium).
cosim::sem::SemConfig box_config(bool stiff) {
  std::string text = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[[material.regions]]
name = "block"
density = 2200.0
poisson_ratio = 0.25
)";
  text += stiff ? "young_modulus = 169.2e9\n" : "young_modulus = 18.8e9\n";
  for (const char* vertex : {"150.0\nz = -187.5", "250.0\nz = -187.5", "250.0\nz = -112.5", "150.0\nz = -112.5"}) {
    text += std::string("[[material.regions.vertices]]\nx = ") + vertex + "\n";
  }
  text += R"(
[mesh]
xmin = 0.0
xmax = 400.0
zmin = -300.0
zmax = 0.0
element_size = 25.0
degree = 4
absorbing = []
[time]
duration = 1.0
dt = "auto"
)";
  return cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(text, "box.toml"));
}

// The block's elements and every element sharing a point with them (the coupled run's one layer).
std::vector<std::uint8_t> fine_region(const cosim::sem::SemModel& model) {
  const auto& mesh = model.mesh();
  const auto per = static_cast<std::size_t>(mesh.points_per_element());
  std::vector<std::uint8_t> stiff_point(static_cast<std::size_t>(mesh.n_points()), 0);
  std::vector<std::uint8_t> fine(static_cast<std::size_t>(mesh.n_elements()), 0);
  for (int e = 0; e < mesh.n_elements(); ++e) {
    const auto& centre = model.mesh().quad_mesh().map(e, 0.0, 0.0);
    if (std::abs(centre.x - 200.0) > 50.0 || std::abs(centre.z + 150.0) > 37.5) continue;
    for (std::size_t q = 0; q < per; ++q) stiff_point[static_cast<std::size_t>(mesh.ibool()[e * per + q])] = 1;
  }
  for (int e = 0; e < mesh.n_elements(); ++e) {
    for (std::size_t q = 0; q < per; ++q) {
      if (stiff_point[static_cast<std::size_t>(mesh.ibool()[e * per + q])] != 0) fine[static_cast<std::size_t>(e)] = 1;
    }
  }
  return fine;
}

// A smooth initial displacement (a Gaussian of 30 m at (120, −150) m, in the soft medium), at rest.
void set_pulse(cosim::sem::SemModel& model) {
  const auto& x = model.mesh().x();
  const auto& z = model.mesh().z();
  std::vector<double> u(2 * x.size(), 0.0), v(2 * x.size(), 0.0);
  for (std::size_t g = 0; g < x.size(); ++g) {
    const double r2 = (x[g] - 120.0) * (x[g] - 120.0) + (z[g] + 150.0) * (z[g] + 150.0);
    u[2 * g] = 1e-3 * std::exp(-r2 / (30.0 * 30.0));
    u[2 * g + 1] = 0.5e-3 * std::exp(-r2 / (30.0 * 30.0));
  }
  model.set_state(u, v);
}

double displacement_at(const cosim::sem::SemModel& model, int point) {
  return model.integrator().displacement()[2 * static_cast<std::size_t>(point) + 1];
}

}  // namespace

TEST_CASE("SEM local time stepping: a stiff fine region, 1e5 coarse steps, energy without drift",
          "[integration][sem][multirate]") {
  const cosim::sem::SemConfig config = box_config(true);
  cosim::sem::SemModel probe(config);
  const std::vector<std::uint8_t> fine = fine_region(probe);
  const auto n_fine = std::count(fine.begin(), fine.end(), std::uint8_t{1});
  const double whole_limit = probe.time_step_limits().stability;  // set by the stiff block
  // The fine step at 0.6 of the whole mesh's limit (the stiff block's): with 4 fine steps the coarse step is 0.87
  // of the coarse part's limit, and the stiff block's highest modes turn by up to ω Δt = 4.8 in it.
  const double fine_step = 0.6 * whole_limit;
  // The same oscillation measure for the single-rate run at the fine step, over 40 000 steps.
  double single_oscillation = 0.0;
  {
    cosim::sem::SemModel single(config);
    single.set_time_step(fine_step);
    set_pulse(single);
    const double initial = single.energy().total_mechanical();
    double low = initial, high = initial;
    for (long n = 1; n <= 40000; ++n) {
      single.step();
      low = std::min(low, single.energy().total_mechanical());
      high = std::max(high, single.energy().total_mechanical());
    }
    single_oscillation = (high - low) / initial;
    std::printf("single rate at the fine step %.4e s, 40000 steps: energy oscillation %.3e\n", fine_step,
                single_oscillation);
  }
  for (const int ratio : {2, 3, 4}) {
    cosim::sem::SemModel model(config);
    model.set_local_time_stepping(fine, ratio);
    const double coarse_limit = model.coarse_stability_limit();
    const double coarse_step = ratio * fine_step;
    REQUIRE(coarse_step <= 0.9 * coarse_limit);
    model.set_time_step(fine_step);
    set_pulse(model);
    const double initial = model.energy().total_mechanical();
    const long n_coarse = 100000;
    double low = initial, high = initial, first_quarter = 0.0, last_quarter = 0.0;
    for (long n = 1; n <= n_coarse; ++n) {
      for (int k = 0; k < ratio; ++k) model.step();
      if (!model.at_coarse_level()) FAIL("level " << model.step_index() << " is not a coarse level");
      const double e = model.energy().total_mechanical();
      low = std::min(low, e);
      high = std::max(high, e);
      if (n <= n_coarse / 4) first_quarter += e;
      if (n > n_coarse - n_coarse / 4) last_quarter += e;
    }
    const double quarter = static_cast<double>(n_coarse / 4);
    const double drift = std::abs(last_quarter - first_quarter) / quarter / initial;
    const double oscillation = (high - low) / initial;
    std::printf("local time stepping, ratio %d: %ld of %d elements fine; coarse limit %.4e s (whole mesh %.4e s, "
                "x%.2f); fine step %.4e s, %ld coarse steps (%.1f s): energy oscillation %.3e, drift of the mean "
                "%.3e\n",
                ratio, static_cast<long>(n_fine), probe.mesh().n_elements(), coarse_limit, whole_limit,
                coarse_limit / whole_limit, fine_step, n_coarse, static_cast<double>(n_coarse) * coarse_step,
                oscillation, drift);
    using namespace cosim::testing;
    const std::string key = "sem.local_time_stepping.closed_box.ratio" + std::to_string(ratio);
    const std::string what = "SEM local time stepping, closed box with a stiff fine region (fine step 0.6 of its "
                             "limit), ratio " + std::to_string(ratio) + ", 1e5 coarse steps";
    // No secular change: the mean energy of the last quarter against the first, 1e-4 (the issue's bound for the
    // total energy; a resonance of the impulse splitting grows without bound and fails it). The plain energy
    // kinetic + strain oscillates at O(Δt²) about the conserved shadow one, as in any central-difference run: its
    // oscillation, bounded by twice the single-rate run's at the fine step (it grows with the coarse step).
    record_result(key + ".energy_drift", drift, below(1e-4), Unit::ratio, what + ": drift of the mean energy");
    record_result(key + ".energy_oscillation_vs_single_rate", oscillation / single_oscillation, below(2.0),
                  Unit::ratio, what + ": oscillation of kinetic + strain energy / the single-rate run's at the fine step");
    CHECK(drift < 1e-4);
    CHECK(oscillation < 2.0 * single_oscillation);
  }
}

TEST_CASE("SEM local time stepping: about as accurate as the single-rate run at the coarse step, and ratio 1 is "
          "the single-rate run bit for bit", "[integration][sem][multirate]") {
  // A homogeneous box (the block of the background's material), so that the single-rate run at the coarse step
  // is stable too: its misfit to the run at the fine step is the time error the coarse step costs. The local
  // time stepping takes that step outside the fine region and splits the forces at its edge: its misfit is of the
  // same order, second order in Δt.
  const cosim::sem::SemConfig config = box_config(false);
  cosim::sem::SemModel reference(config);
  const std::vector<std::uint8_t> fine = fine_region(reference);
  const double whole_limit = reference.time_step_limits().stability;
  const double fine_step = 0.2 * whole_limit;
  reference.set_time_step(fine_step);
  set_pulse(reference);
  const auto& x = reference.mesh().x();
  const auto& z = reference.mesh().z();
  const auto nearest = [&](double px, double pz) {
    int best = 0;
    for (int g = 1; g < reference.mesh().n_points(); ++g) {
      const auto d = [&](int p) { return std::hypot(x[static_cast<std::size_t>(p)] - px, z[static_cast<std::size_t>(p)] - pz); };
      if (d(g) < d(best)) best = g;
    }
    return best;
  };
  const int inside = nearest(200.0, -150.0), beyond = nearest(300.0, -150.0);  // in the block; past it
  const long n_levels = 4 * static_cast<long>(std::ceil(0.08 / fine_step / 4.0));  // the pulse crosses the block
  std::vector<double> reference_inside, reference_beyond;
  for (long n = 1; n <= n_levels; ++n) {
    reference.step();
    reference_inside.push_back(displacement_at(reference, inside));
    reference_beyond.push_back(displacement_at(reference, beyond));
  }
  // Relative L2 misfit to the fine-step run at the coarse levels, at both points.
  const auto misfit = [&](cosim::sem::SemModel& model, int ratio) {
    double norm = 0.0, error = 0.0, largest = 0.0;
    for (long n = 1; n * ratio <= n_levels; ++n) {
      model.step();
      const auto k = static_cast<std::size_t>(n * ratio - 1);
      for (const auto& [point, values] : {std::pair{inside, &reference_inside}, std::pair{beyond, &reference_beyond}}) {
        const double difference = displacement_at(model, point) - (*values)[k];
        norm += (*values)[k] * (*values)[k];
        error += difference * difference;
        largest = std::max(largest, std::abs(difference));
      }
    }
    return std::pair{std::sqrt(error / norm), largest};
  };
  for (const int ratio : {1, 2, 4}) {
    cosim::sem::SemModel local(config);
    local.set_local_time_stepping(fine, ratio);
    local.set_time_step(fine_step);
    set_pulse(local);
    // The local model's levels are fine steps: compare it level by level at its coarse levels.
    double norm = 0.0, error = 0.0, largest = 0.0;
    for (long n = 1; n <= n_levels; ++n) {
      local.step();
      if (!local.at_coarse_level()) continue;
      for (const auto& [point, values] : {std::pair{inside, &reference_inside}, std::pair{beyond, &reference_beyond}}) {
        const double difference = displacement_at(local, point) - (*values)[static_cast<std::size_t>(n - 1)];
        norm += (*values)[static_cast<std::size_t>(n - 1)] * (*values)[static_cast<std::size_t>(n - 1)];
        error += difference * difference;
        largest = std::max(largest, std::abs(difference));
      }
    }
    const double local_misfit = std::sqrt(error / norm);
    cosim::sem::SemModel coarse(config);
    coarse.set_time_step(ratio * fine_step);
    set_pulse(coarse);
    const double coarse_misfit = misfit(coarse, ratio).first;
    std::printf("ratio %d, %ld fine steps: misfit to the fine-step run %.3e with local time stepping, %.3e with every "
                "element at the coarse step\n",
                ratio, n_levels, local_misfit, coarse_misfit);
    if (ratio == 1) {
      CHECK(largest == 0.0);
      continue;
    }
    using namespace cosim::testing;
    // Measured 1.12 and 1.11: the impulse splitting's error constant is a little above the plain step's at the
    // same coarse step, and both fall as Δt² (the misfits grow 5.1× from ratio 2 to 4, both ways). Bound 1.25.
    const std::string key = "sem.local_time_stepping.against_coarse_step.ratio" + std::to_string(ratio);
    record_result(key, local_misfit / coarse_misfit, below(1.25), Unit::ratio,
                  "SEM local time stepping, ratio " + std::to_string(ratio) +
                      ", homogeneous box: its misfit to the fine-step run / the single-rate coarse step's");
    CHECK(local_misfit < 1.25 * coarse_misfit);
  }
}

TEST_CASE("SEM local time stepping: the energy balance with a source and Stacey edges on the coarse side",
          "[integration][sem][multirate]") {
  // Lamb's set-up in small: a vertical surface force, Stacey edges left, right and bottom, and a fine region of
  // 2 × 2 elements (and its layer) in the middle. The source's work and the absorbed work are summed over the
  // coarse step on the coarse side: kinetic + strain + absorbed − source work stays at its initial 0 to the
  // O(Δt²) of the trapezoidal sums, as in the single-rate run. And the refusals of the fine region's edge cases.
  const std::string base = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[mesh]
xmin = -300.0
xmax = 300.0
zmin = -300.0
zmax = 0.0
element_size = 25.0
degree = 4
absorbing = ["left", "right", "bottom"]
[source]
x = -150.0
z = 0.0
direction = [0.0, -1.0]
amplitude = 1.0e6
central_frequency = 14.5
delay = 0.08
[time]
duration = 0.6
dt = "auto"
)";
  const cosim::sem::SemConfig config =
      cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(base, "lamb_box.toml"));
  const auto balance_of = [](const cosim::sem::SemModel& model) {
    const cosim::sem::SemEnergy e = model.energy();
    return std::pair{e.balance(), e.source_work};
  };
  cosim::sem::SemModel probe(config);
  const auto fine_around = [&](double cx, double cz, double half) {
    std::vector<std::uint8_t> fine(static_cast<std::size_t>(probe.mesh().n_elements()), 0);
    for (int e = 0; e < probe.mesh().n_elements(); ++e) {
      const auto centre = probe.mesh().quad_mesh().map(e, 0.0, 0.0);
      if (std::abs(centre.x - cx) < half && std::abs(centre.z - cz) < half) fine[static_cast<std::size_t>(e)] = 1;
    }
    return fine;
  };
  const double dt = 0.2 * probe.time_step_limits().stability;  // the coarse step at 0.8 of the limit
  const long n_levels = 4 * static_cast<long>(std::ceil(0.6 / dt / 4.0));
  // The single-rate runs at the fine and at the coarse step, for scale: their worst balance over the run.
  const auto single_worst = [&](double step) {
    cosim::sem::SemModel single(config);
    single.set_time_step(step);
    double worst_balance = 0.0;
    const auto n_steps = static_cast<long>(std::lround(static_cast<double>(n_levels) * dt / step));
    for (long n = 0; n < n_steps; ++n) {
      single.step();
      worst_balance = std::max(worst_balance, std::abs(balance_of(single).first));
    }
    return worst_balance / balance_of(single).second;
  };
  const double fine_balance = single_worst(dt), coarse_balance = single_worst(4.0 * dt);
  cosim::sem::SemModel local(config);
  local.set_local_time_stepping(fine_around(50.0, -150.0, 40.0), 4);
  local.set_time_step(dt);
  double worst = 0.0, work = 0.0;
  for (long n = 1; n <= n_levels; ++n) {
    local.step();
    if (!local.at_coarse_level()) continue;
    const auto [balance, source_work] = balance_of(local);
    worst = std::max(worst, std::abs(balance));
    work = source_work;
  }
  const cosim::sem::SemEnergy end = local.energy();
  std::printf("local time stepping, ratio 4, source and Stacey on the coarse side: source work %.4e J/m, absorbed "
              "%.4e J/m, worst |balance| / source work %.3e (single rate: %.3e at the fine step, %.3e at the coarse)\n",
              work, end.absorbed, worst / work, fine_balance, coarse_balance);
  using namespace cosim::testing;
  // The source's work is summed at the coarse step: the balance is that of the single-rate run at the coarse
  // step (measured 8.26e-4 against 8.30e-4), not the fine one's (5.2e-5).
  record_result("sem.local_time_stepping.lamb_box.energy_balance", worst / work, below(1e-3), Unit::ratio,
                "SEM local time stepping, ratio 4, surface force and Stacey edges on the coarse side: worst |kinetic "
                "+ strain + absorbed - source work| / source work");
  record_result("sem.local_time_stepping.lamb_box.energy_balance_vs_coarse_step", worst / work / coarse_balance,
                below(1.25), Unit::ratio,
                "the same / the single-rate run's at the coarse step");
  CHECK(worst / work < 1e-3);
  CHECK(worst / work < 1.25 * coarse_balance);
  CHECK(end.absorbed > 0.5 * work);  // most of the work has left through the edges by 0.6 s

  // Refused: a fine region on a Stacey edge; a moment source on a vertex between a fine and a coarse element
  // (its nodal forces reach the points of the four elements there).
  cosim::sem::SemModel edge(config);
  CHECK_THROWS_WITH(edge.set_local_time_stepping(fine_around(-290.0, -150.0, 40.0), 2),
                    Catch::Contains("touches a Stacey absorbing edge") && Catch::Contains("run both models at one step"));
  std::string moment = base;
  moment.replace(moment.find("[source]"), moment.find("[time]") - moment.find("[source]"),
                 "[source]\nmechanism = \"moment_tensor\"\nx = 0.0\nz = -150.0\nmoment = 1.0e6\n"
                 "tensor = [[1.0, 0.0], [0.0, 1.0]]\ncentral_frequency = 14.5\ndelay = 0.08\n");
  cosim::sem::SemModel across(cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(moment, "moment.toml")));
  CHECK_THROWS_WITH(across.set_local_time_stepping(fine_around(12.5, -137.5, 10.0), 2),
                    Catch::Contains("on the edge of the fine region"));
}
