// Fracture in the coupled run (issue 14): the buried explosion of configs/fracture_coupled.toml breaks a few hundred
// links of the DEM patch (linear softening) while the waves go out into the SEM; its reference is
// configs/fracture_dem.toml, the same lattice, material, failure law, source and receivers with the DEM over the
// whole domain. Checked: the links that break (by position) and when, the coupled energy budget with the
// dissipated energy, the DEM-alone budget, the interface drift, and the seismograms at the SEM's receivers
// against the all-DEM run.
//
// The seismograms differ by the all-DEM run's own dispersion (the 5 m lattice against the 20 m / degree-4 SEM
// outside the patch): 0.8-3.9 % with the same source too weak to break anything, 7-15 % with fracture, whose
// breaks radiate more of their energy above 30 Hz (16 % of the signal's L2 norm, against 9 % for the elastic
// source), where the lattice's dispersion (∝ (a/λ)²) is larger; below 30 Hz the two runs differ by 2.0-3.3 %, the
// elastic level (docs/COUPLING.md, "Fracture and the band"). The 2 % is therefore not met against this
// reference; the bounds below are regression bounds, the target is printed beside them.
//
//   build/bin/test_coupler "[fracture]" -s        (about 1 min, both cases)
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cosim/common/output.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_run.hpp"
#include "../support/coupled_lamb.hpp"
#include "../support/results_record.hpp"

namespace {

using cosim::testing::Unit;

/// The columns of a CSV file with a header line, by name.
std::map<std::string, std::vector<double>> read_csv(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  {
    std::stringstream fields(line);
    for (std::string name; std::getline(fields, name, ',');) names.push_back(name);
  }
  std::map<std::string, std::vector<double>> columns;
  while (std::getline(in, line)) {
    std::stringstream fields(line);
    std::size_t k = 0;
    // strtod, not stod: a wave front brings subnormal numbers, which stod refuses.
    for (std::string value; std::getline(fields, value, ',') && k < names.size(); ++k) {
      columns[names[k]].push_back(std::strtod(value.c_str(), nullptr));
    }
  }
  return columns;
}

/// max |balance − balance(0)| / max |source work| of an energy table.
double balance_ratio(const std::vector<double>& balance, const std::vector<double>& source_work) {
  double worst = 0.0, work = 0.0;
  for (std::size_t i = 0; i < balance.size(); ++i) {
    worst = std::max(worst, std::abs(balance[i] - balance.front()));
    work = std::max(work, std::abs(source_work[i]));
  }
  REQUIRE(work > 0.0);
  return worst / work;
}

/// A broken link's midpoint rounded to 1 µm: the patch's lattice is the reference's, so equal links share it.
std::pair<long, long> position_key(double x, double z) { return {std::lround(x * 1e6), std::lround(z * 1e6)}; }

/// A coupled fracture run and its all-DEM reference, run as a user runs them, and what the test compares.
struct FracturePair {
  cosim::dem::RunResult reference;
  std::string coupled_output;
  double dem_balance = 0.0, coupled_balance = 0.0;   ///< max |balance| / max source work
  double dissipated = 0.0, source_work = 0.0;        ///< the coupled DEM's, J/m, at the end
  double friction = 0.0, reference_friction = 0.0;   ///< J/m at the end
  double max_drift = 0.0;                            ///< m
  std::size_t n_reference_breaks = 0, n_coupled_breaks = 0, n_only_one = 0;
  long worst_step = 0;                               ///< largest difference of a common link's breaking step
};

FracturePair run_fracture_pair(const std::string& dem_config, const std::string& coupled_config,
                               const std::string& folder) {
  const std::string source = COSIM_SOURCE_DIR;
  const std::string output = std::string(COSIM_BINARY_DIR) + "/" + folder;
  std::system(("rm -rf " + output).c_str());
  FracturePair pair;
  // The reference: the DEM over the whole domain.
  cosim::dem::RunOptions options;
  options.output_directory = output + "/all_dem";
  pair.reference = cosim::dem::run_dem(cosim::dem::load_dem_config(source + "/configs/" + dem_config), options);
  const auto reference_energy = read_csv(output + "/all_dem/energy.csv");
  pair.dem_balance = balance_ratio(reference_energy.at("balance"), reference_energy.at("source_work"));
  pair.reference_friction = reference_energy.at("friction").back();
  // The coupled run, as a user starts it.
  pair.coupled_output = output + "/coupled";
  const std::string command = "timeout 600 " + std::string(COSIM_BINARY_DIR) + "/bin/coupler run " + source +
                              "/configs/" + coupled_config + " --output " + pair.coupled_output + " --quiet";
  const int status = std::system(command.c_str());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  const auto energy = read_csv(pair.coupled_output + "/energy.csv");
  pair.coupled_balance = balance_ratio(energy.at("balance"), energy.at("dem.source_work"));
  pair.dissipated = energy.at("dem.released").back();
  pair.friction = energy.at("dem.friction").back();
  pair.source_work = energy.at("dem.source_work").back();
  pair.max_drift = *std::max_element(energy.at("drift").begin(), energy.at("drift").end());
  // The broken links, by position, and when they broke.
  std::map<std::pair<long, long>, long> reference_breaks, coupled_breaks;
  for (const auto& event : pair.reference.break_events) reference_breaks[position_key(event.x, event.z)] = event.step;
  const auto coupled_csv = read_csv(pair.coupled_output + "/dem/broken_links.csv");
  for (std::size_t k = 0; k < coupled_csv.at("x").size(); ++k) {
    coupled_breaks[position_key(coupled_csv.at("x")[k], coupled_csv.at("z")[k])] =
        std::lround(coupled_csv.at("step")[k]);
  }
  for (const auto& [key, step] : reference_breaks) {
    const auto it = coupled_breaks.find(key);
    if (it == coupled_breaks.end()) {
      ++pair.n_only_one;
    } else {
      pair.worst_step = std::max(pair.worst_step, std::abs(it->second - step));
    }
  }
  for (const auto& [key, step] : coupled_breaks) pair.n_only_one += reference_breaks.count(key) == 0 ? 1 : 0;
  pair.n_reference_breaks = reference_breaks.size();
  pair.n_coupled_breaks = coupled_breaks.size();
  std::printf("%s against %s: broken links %zu all-DEM, %zu coupled, %zu in one run only; break steps differ by at "
              "most %ld; dissipated %.4e J/m = %.1f %% of the source work %.4e J/m; friction %.4e J/m (all-DEM "
              "%.4e)\n",
              coupled_config.c_str(), dem_config.c_str(), pair.n_reference_breaks, pair.n_coupled_breaks,
              pair.n_only_one, pair.worst_step, pair.dissipated, 100.0 * pair.dissipated / pair.source_work,
              pair.source_work, pair.friction, pair.reference_friction);
  std::printf("energy balance / source work: coupled %.3e, all-DEM %.3e; max drift %.3e m\n", pair.coupled_balance,
              pair.dem_balance, pair.max_drift);
  return pair;
}

}  // namespace

TEST_CASE("fracture in the coupled run: an explosion breaks the DEM patch as in the all-DEM run",
          "[integration][coupler][fracture]") {
  const FracturePair pair = run_fracture_pair("fracture_dem.toml", "fracture_coupled.toml", "test_fracture_coupled");
  const auto& reference = pair.reference;
  const std::string output = std::string(COSIM_BINARY_DIR) + "/test_fracture_coupled";
  const std::size_t n_only_one = pair.n_only_one;
  const long worst_step = pair.worst_step;
  const double coupled_balance = pair.coupled_balance, dem_balance = pair.dem_balance, max_drift = pair.max_drift;
  const std::size_t n_coupled_breaks = pair.n_coupled_breaks;

  // Seismograms at the SEM's receivers against the all-DEM run (uz; ux where it does not vanish by symmetry).
  struct Scored {
    const char* name;
    bool ux;
  };
  const std::vector<Scored> scored{{"s500", false}, {"s750", true}, {"b800", true}, {"b500", false}, {"s1000", true}};
  double max_u = 0.0;
  for (const Scored& s : scored) {
    const cosim::Seismogram coupled = cosim::read_seismogram(output + "/coupled/sem/seismograms.h5", s.name);
    const auto it = std::find_if(reference.seismograms.begin(), reference.seismograms.end(),
                                 [&](const cosim::Seismogram& r) { return r.name == s.name; });
    REQUIRE(it != reference.seismograms.end());
    REQUIRE(it->time.size() == coupled.time.size());
    for (std::size_t i = 0; i < coupled.time.size(); ++i) {
      max_u = std::max({max_u, std::abs(coupled.ux[i]), std::abs(coupled.uz[i])});
    }
    const double uz = cosim::testing::relative_l2(coupled.uz, it->uz);
    std::printf("%s against the all-DEM run: uz %.2f %%", s.name, 100.0 * uz);
    const std::string key = std::string("fracture_coupled.") + s.name + ".vs_all_dem";
    // Regression bound 20 % (measured 7-15 %): the all-DEM run's lattice dispersion on what the breaks radiate.
    cosim::testing::record_result(key + ".uz", uz, cosim::testing::at_most(0.2), Unit::fraction,
                                  std::string("fracture_coupled.toml: ") + s.name +
                                      " (sem) uz against the all-DEM run (fracture_dem.toml), relative L2 (a "
                                      "regression bound; the issue's 2 % is not met: the lattice's dispersion)");
    CHECK(uz <= 0.2);
    if (s.ux) {
      const double ux = cosim::testing::relative_l2(coupled.ux, it->ux);
      std::printf(", ux %.2f %%", 100.0 * ux);
      cosim::testing::record_result(key + ".ux", ux, cosim::testing::at_most(0.2), Unit::fraction,
                                    std::string("fracture_coupled.toml: ") + s.name +
                                        " (sem) ux against the all-DEM run, relative L2 (a regression bound)");
      CHECK(ux <= 0.2);
    }
    std::printf(" (the issue's target: 2 %% within 300 m of the patch)\n");
  }

  cosim::testing::record_result("fracture_coupled.broken_links", static_cast<double>(n_coupled_breaks),
                                cosim::testing::at_least(200.0), Unit::count,
                                "fracture_coupled.toml: links broken in the coupled run");
  cosim::testing::record_result("fracture_coupled.broken_links_in_one_run_only", static_cast<double>(n_only_one),
                                cosim::testing::equal_to(0.0), Unit::count,
                                "fracture_coupled.toml against fracture_dem.toml: broken links (by position) "
                                "that broke in one run only");
  cosim::testing::record_result("fracture_coupled.break_step_difference", static_cast<double>(worst_step),
                                cosim::testing::at_most(2.0), Unit::count,
                                "fracture_coupled.toml against fracture_dem.toml: largest difference of the step "
                                "at which a link broke");
  cosim::testing::record_result("fracture_coupled.balance", coupled_balance, cosim::testing::at_most(1e-3),
                                Unit::ratio,
                                "fracture_coupled.toml: max |kinetic + strain + absorbed + dissipated - source "
                                "work - multiplier work| / max source work");
  cosim::testing::record_result("fracture_coupled.all_dem_balance", dem_balance, cosim::testing::at_most(1e-3), Unit::ratio,
                                "fracture_dem.toml (the DEM alone): max |kinetic + strain + dissipated - source "
                                "work| / max source work");
  cosim::testing::record_result("fracture_coupled.drift", max_drift, cosim::testing::at_most(1e-10 * max_u),
                                Unit::metre, "fracture_coupled.toml: max interface drift |C1 U1 + C2 U2|",
                                cosim::testing::Shown::round_off);
  CHECK(n_coupled_breaks >= 200);
  CHECK(n_only_one == 0);
  CHECK(worst_step <= 2);
  CHECK(coupled_balance <= 1e-3);
  CHECK(dem_balance <= 1e-3);
  CHECK(max_drift <= 1e-10 * max_u);
}

TEST_CASE("fracture in the coupled run with contact: the crack faces rub, the budget closes",
          "[integration][coupler][fracture][contact]") {
  // configs/fracture_coupled_contact.toml against configs/fracture_dem_contact.toml (Courant number 0.07). The
  // links break as in the all-DEM run but for 8 of 236: the last links of the six radial cracks' tips (r = 53.8 m,
  // within 1.5 ms of the last common break), where the cracks arrest. Where an arrest falls is decided by small
  // differences of the load, and the two runs do differ outside the patch (the SEM against the lattice, the band's
  // small reflection); with the longer cracks and the waves that return, the friction work differs by ~13 %. Both
  // are regression bounds. The budgets and the drift are the method's and hold.
  const FracturePair pair =
      run_fracture_pair("fracture_dem_contact.toml", "fracture_coupled_contact.toml", "test_fracture_coupled_contact");
  const double only_one_fraction = static_cast<double>(pair.n_only_one) / static_cast<double>(pair.n_reference_breaks);
  const double friction_change = std::abs(pair.friction - pair.reference_friction) / pair.reference_friction;
  double max_u = 0.0;
  for (const char* name : {"s500", "s750", "b800", "b500", "s1000"}) {
    const cosim::Seismogram s = cosim::read_seismogram(pair.coupled_output + "/sem/seismograms.h5", name);
    for (std::size_t i = 0; i < s.time.size(); ++i) max_u = std::max({max_u, std::abs(s.ux[i]), std::abs(s.uz[i])});
  }
  cosim::testing::record_result("fracture_coupled.contact.balance", pair.coupled_balance, cosim::testing::at_most(1e-3),
                                Unit::ratio,
                                "fracture_coupled_contact.toml: max |kinetic + strain + contact + absorbed + dissipated "
                                "+ friction - source work - multiplier work| / max source work");
  cosim::testing::record_result("fracture_coupled.contact.drift", pair.max_drift, cosim::testing::at_most(1e-10 * max_u),
                                Unit::metre, "fracture_coupled_contact.toml: max interface drift |C1 U1 + C2 U2|",
                                cosim::testing::Shown::round_off);
  cosim::testing::record_result("fracture_coupled.contact.broken_links_in_one_run_only", only_one_fraction,
                                cosim::testing::at_most(0.1), Unit::fraction,
                                "fracture_coupled_contact.toml against fracture_dem_contact.toml: links broken in one "
                                "run only / links broken in the all-DEM run (a regression bound)");
  cosim::testing::record_result("fracture_coupled.contact.friction_change", friction_change,
                                cosim::testing::at_most(0.25), Unit::fraction,
                                "the same: |friction work coupled - all-DEM| / all-DEM (a regression bound)");
  CHECK(pair.coupled_balance <= 1e-3);
  CHECK(pair.dem_balance <= 1e-3);
  CHECK(pair.max_drift <= 1e-10 * max_u);
  CHECK(pair.friction > 0.01 * pair.source_work);
  CHECK(only_one_fraction <= 0.1);
  CHECK(friction_change <= 0.25);
}
