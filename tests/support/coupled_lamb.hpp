#pragma once
// Test support: run a coupled Lamb configuration with `coupler run` (separate processes, as a user would) and
// score it: the interface drift and the global energy balance from DIR/energy.csv, and the relative L2 misfits
// of the coupled seismograms against the monolithic SEM of the same mesh and against Lamb's exact solution.
// Shared by the coupled Lamb tests (tests/coupler/test_lamb_coupled.cpp, test_lamb_swapping.cpp,
// test_patch_cases.cpp), which record what they assert for docs/RESULTS.md with the record_* helpers below.

#include <sys/wait.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cosim/common/lamb_analytic.hpp"
#include "cosim/common/output.hpp"
#include "cosim/sem/sem_run.hpp"
#include "results_record.hpp"

namespace cosim::testing {

/// ‖values − exact‖₂ / ‖exact‖₂ over the samples.
inline double relative_l2(const std::vector<double>& values, const std::vector<double>& exact) {
  double difference = 0.0, norm = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    difference += (values[i] - exact[i]) * (values[i] - exact[i]);
    norm += exact[i] * exact[i];
  }
  return std::sqrt(difference / norm);
}

/// Linear interpolation of (t, u) at the times `at`.
inline std::vector<double> resample(const std::vector<double>& t, const std::vector<double>& u,
                                    const std::vector<double>& at) {
  std::vector<double> out(at.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < at.size(); ++i) {
    while (k + 2 < t.size() && t[k + 1] < at[i]) ++k;
    const double s = std::clamp((at[i] - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0);
    out[i] = (1.0 - s) * u[k] + s * u[k + 1];
  }
  return out;
}

inline void report_target(const char* what, double misfit, double target) {
  std::printf("  %s: %.2f %% (target %.3g %%: %s)\n", what, 100.0 * misfit, 100.0 * target,
              misfit <= target ? "met" : "MISSED");
}

/// Misfits of one coupled receiver; vs_mono_* are negative when the monolithic run has no such receiver.
struct ReceiverMisfits {
  std::string participant, name;
  /// vs_exact_* are negative where Lamb's surface solution does not apply (a buried receiver).
  double vs_mono_uz = -1.0, vs_mono_ux = -1.0, vs_exact_uz = -1.0, vs_exact_ux = -1.0;
};

struct CoupledLambScore {
  double max_drift_m = 0.0;             ///< max over the energy reports of max |C1 U1 + C2 U2|
  double max_receiver_displacement_m = 0.0;  ///< max |u| over the scored coupled seismograms
  double balance_ratio = 0.0;           ///< max |energy balance| / max |source work|
  double wall_seconds = 0.0;            ///< of `coupler run`
  double time_step_s = 0.0;             ///< of the coupled run (the monolithic one runs with it too)
  std::vector<ReceiverMisfits> receivers;

  [[nodiscard]] const ReceiverMisfits& at(const std::string& name) const {
    const auto it = std::find_if(receivers.begin(), receivers.end(), [&](const auto& r) { return r.name == name; });
    REQUIRE(it != receivers.end());
    return *it;
  }
};

/// A receiver to score: `name` in DIR/<participant>/seismograms.h5.
struct ScoredReceiver {
  std::string participant, name;
};

/// Runs `coupler run` on configs/<config_name> (into BINARY_DIR/<folder>/<config_name>), the monolithic SEM of
/// configs/<mono_config_name>, and scores `receivers`. Prints every number. `source_participant` is the one
/// whose source_work column normalises the energy balance. `config_file` / `mono_config_file`, if given, are run
/// instead of configs/<config_name> / configs/<mono_config_name> (variants a test wrote).
inline CoupledLambScore run_coupled_lamb(const std::string& config_name, const std::string& mono_config_name,
                                         const std::vector<ScoredReceiver>& receivers,
                                         const std::string& folder = "test_lamb_coupled",
                                         const std::string& source_participant = "sem",
                                         const std::string& config_file = "",
                                         const std::string& mono_config_file = "") {
  const std::string source = COSIM_SOURCE_DIR;
  const std::string output = std::string(COSIM_BINARY_DIR) + "/" + folder + "/" + config_name;
  const std::string config = config_file.empty() ? source + "/configs/" + config_name : config_file;
  const std::string command = "rm -rf " + output + " && timeout 900 " + std::string(COSIM_BINARY_DIR) +
                              "/bin/coupler run " + config + " --output " + output + " --quiet";
  CoupledLambScore score;
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  score.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);

  // Energy record: the drift column and the balance of both models together.
  std::ifstream csv(output + "/energy.csv");
  REQUIRE(csv.good());
  std::string header, line;
  std::getline(csv, header);
  std::vector<std::string> names;
  {
    std::stringstream fields(header);
    for (std::string name; std::getline(fields, name, ',');) names.push_back(name);
  }
  auto column = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), name);
    REQUIRE(it != names.end());
    return static_cast<std::size_t>(it - names.begin());
  };
  const std::size_t drift_column = column("drift"), balance_column = column("balance");
  const std::size_t work_column = column(source_participant + ".source_work");
  double max_balance = 0.0, max_work = 0.0;
  std::size_t n_rows = 0;
  while (std::getline(csv, line)) {
    std::vector<double> row;
    std::stringstream fields(line);
    // strtod, not stod: the first wave front brings subnormal numbers (1e-321), which stod refuses.
    for (std::string value; std::getline(fields, value, ',');) row.push_back(std::strtod(value.c_str(), nullptr));
    score.max_drift_m = std::max(score.max_drift_m, row[drift_column]);
    max_balance = std::max(max_balance, std::abs(row[balance_column]));
    max_work = std::max(max_work, std::abs(row[work_column]));
    ++n_rows;
  }
  REQUIRE(n_rows > 0);
  REQUIRE(max_work > 0.0);
  score.balance_ratio = max_balance / max_work;

  // Monolithic SEM of the same mesh without the hole, at the coupled run's time step (so that the difference is
  // the coupling's, not the time step's dispersion: the ramp lowers the SEM's stable step, a fine DEM the coupled
  // one), and the exact solution.
  auto mono_config = cosim::sem::load_sem_config(mono_config_file.empty() ? source + "/configs/" + mono_config_name
                                                                           : mono_config_file);
  {
    REQUIRE(!receivers.empty());
    const cosim::Seismogram first = cosim::read_seismogram(
        output + "/" + receivers.front().participant + "/seismograms.h5", receivers.front().name);
    REQUIRE(first.time.size() > 1);
    mono_config.time.time_step = first.time[1] - first.time[0];
    score.time_step_s = *mono_config.time.time_step;
  }
  cosim::sem::RunOptions options;
  options.write_files = false;
  const auto mono = cosim::sem::run_sem(mono_config, options);
  const cosim::Material& medium = mono_config.material.background();
  const cosim::analytic::ElasticHalfSpace half_space{medium.density, medium.p_wave_speed, medium.s_wave_speed};
  for (const ScoredReceiver& receiver : receivers) {
    const cosim::Seismogram coupled =
        cosim::read_seismogram(output + "/" + receiver.participant + "/seismograms.h5", receiver.name);
    for (std::size_t i = 0; i < coupled.time.size(); ++i) {
      score.max_receiver_displacement_m =
          std::max({score.max_receiver_displacement_m, std::abs(coupled.ux[i]), std::abs(coupled.uz[i])});
    }
    ReceiverMisfits m;
    m.participant = receiver.participant;
    m.name = receiver.name;
    if (coupled.z == 0.0 && mono_config.source->x == 0.0 && mono_config.source->z == 0.0 &&
        mono_config.material.is_homogeneous()) {
      // Lamb's solution is that of the surface line force at x = 0, at surface receivers, in a homogeneous medium.
      const auto exact = cosim::analytic::lamb_surface_displacement(half_space, mono_config.source->time_function,
                                                                    coupled.x, coupled.time);
      m.vs_exact_uz = relative_l2(coupled.uz, exact.uz);
      m.vs_exact_ux = relative_l2(coupled.ux, exact.ux);
    }
    const auto mono_it = std::find_if(mono.seismograms.begin(), mono.seismograms.end(),
                                      [&](const cosim::Seismogram& s) { return s.name == receiver.name; });
    if (mono_it != mono.seismograms.end()) {
      m.vs_mono_uz = relative_l2(coupled.uz, resample(mono_it->time, mono_it->uz, coupled.time));
      m.vs_mono_ux = relative_l2(coupled.ux, resample(mono_it->time, mono_it->ux, coupled.time));
    }
    score.receivers.push_back(m);
  }

  std::printf("coupled Lamb (%s): coupler run %.1f s wall, dt %.6g s (the monolithic run's too); max drift "
              "|C1 U1 + C2 U2| %.3e m = %.2e max|u| (max|u| %.3e m at the scored receivers); max |energy balance| / "
              "source work %.3e\n",
              config_name.c_str(), score.wall_seconds, score.time_step_s, score.max_drift_m,
              score.max_drift_m / score.max_receiver_displacement_m, score.max_receiver_displacement_m,
              score.balance_ratio);
  for (const ReceiverMisfits& m : score.receivers) {
    std::printf("  %s (%s): vs monolithic SEM uz %.2f %%, ux %.2f %%", m.name.c_str(), m.participant.c_str(),
                100.0 * m.vs_mono_uz, 100.0 * m.vs_mono_ux);
    if (m.vs_exact_uz >= 0.0) std::printf("; vs Lamb uz %.2f %%, ux %.2f %%", 100.0 * m.vs_exact_uz, 100.0 * m.vs_exact_ux);
    std::printf("\n");
  }
  return score;
}

/// Records the max interface drift |C1 U1 + C2 U2| (round-off: the table shows that it meets `target`, in m).
inline void record_drift(const std::string& key_prefix, const std::string& what, const CoupledLambScore& score,
                         const Target& target) {
  record_result(key_prefix + ".drift", score.max_drift_m, target, Unit::metre,
                what + ": max interface drift |C1 U1 + C2 U2|", Shown::round_off);
}

/// Records the max |energy balance| of both models over the max |source work|.
inline void record_balance(const std::string& key_prefix, const std::string& what, const CoupledLambScore& score,
                           const Target& target) {
  record_result(key_prefix + ".balance", score.balance_ratio, target, Unit::ratio,
                what + ": max |energy balance| / max |source work|");
}

/// Records a receiver's relative L2 misfits (uz and ux) against the monolithic SEM, each with `bound` (<=).
inline void record_misfits_vs_monolithic(const std::string& key_prefix, const std::string& what,
                                         const ReceiverMisfits& m, double bound) {
  record_result(key_prefix + "." + m.name + ".vs_monolithic.uz", m.vs_mono_uz, at_most(bound), Unit::fraction,
                what + ": " + m.name + " (" + m.participant + ") uz against the monolithic SEM, relative L2");
  record_result(key_prefix + "." + m.name + ".vs_monolithic.ux", m.vs_mono_ux, at_most(bound), Unit::fraction,
                what + ": " + m.name + " (" + m.participant + ") ux against the monolithic SEM, relative L2");
}

/// Records a surface receiver's relative L2 misfits (uz and ux) against Lamb's exact solution, with `bound` (<=).
inline void record_misfits_vs_lamb(const std::string& key_prefix, const std::string& what, const ReceiverMisfits& m,
                                   double bound) {
  record_result(key_prefix + "." + m.name + ".vs_lamb.uz", m.vs_exact_uz, at_most(bound), Unit::fraction,
                what + ": " + m.name + " (" + m.participant + ") uz against Lamb's solution, relative L2");
  record_result(key_prefix + "." + m.name + ".vs_lamb.ux", m.vs_exact_ux, at_most(bound), Unit::fraction,
                what + ": " + m.name + " (" + m.participant + ") ux against Lamb's solution, relative L2");
}

}  // namespace cosim::testing
