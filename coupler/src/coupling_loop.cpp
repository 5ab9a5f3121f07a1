#include "cosim/coupler/coupling_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/protocol.hpp"
#include "cosim/common/session.hpp"
#include "cosim/coupler/condensed_system.hpp"

namespace cosim::coupler {

namespace {

OperatorContribution to_contribution(const std::string& participant, const protocol::InterfaceOperator& message) {
  OperatorContribution contribution;  // both triangles: CondensedSystem checks the symmetry
  contribution.participant = participant;
  contribution.triplets.reserve(message.n_entries());
  for (std::size_t k = 0; k < message.n_entries(); ++k) {
    contribution.triplets.push_back({message.rows[k], message.cols[k], message.values[k]});
  }
  contribution.n_inner = message.n_inner;
  contribution.factor.reserve(message.factor_values.size());
  for (std::size_t k = 0; k < message.factor_values.size(); ++k) {
    contribution.factor.push_back({message.factor_rows[k], message.factor_cols[k], message.factor_values[k]});
  }
  contribution.inner = message.inner;
  return contribution;
}

// Plane-strain E and ν of Lamé parameters, for messages in the units users write.
std::string describe_material(double density, double lambda, double mu) {
  const double young = mu * (3.0 * lambda + 2.0 * mu) / (lambda + mu);
  const double poisson = lambda / (2.0 * (lambda + mu));
  std::ostringstream out;
  out << "density " << format_number(density) << " kg/m^3, E = " << format_number(young) << " Pa, nu = "
      << format_number(poisson) << " (lambda = " << format_number(lambda) << " Pa, mu = " << format_number(mu) << " Pa)";
  return out.str();
}

// Both models must describe the same medium where they are tied: refuses the first interface point where their
// density or Lamé parameters differ by more than 1e-6 (relative to ρ, λ + 2μ and μ: the same material given as
// E, ν in one file and derived in another agrees to round-off).
void check_interface_materials(const protocol::InterfacePoints& points,
                               const std::vector<std::pair<std::string, protocol::InterfaceOperator>>& operators) {
  const auto& [name_a, a] = operators[0];
  const auto& [name_b, b] = operators[1];
  if (a.density_kg_per_m3.empty() || b.density_kg_per_m3.empty()) return;  // a participant without a continuum
  constexpr double kTolerance = 1e-6;
  for (std::size_t k = 0; k < points.n_points(); ++k) {
    const double modulus = b.lambda_Pa[k] + 2.0 * b.mu_Pa[k];
    const bool same = std::abs(a.density_kg_per_m3[k] - b.density_kg_per_m3[k]) <= kTolerance * b.density_kg_per_m3[k] &&
                      std::abs(a.lambda_Pa[k] - b.lambda_Pa[k]) <= kTolerance * modulus &&
                      std::abs(a.mu_Pa[k] - b.mu_Pa[k]) <= kTolerance * b.mu_Pa[k];
    if (same) continue;
    throw Error("coupler: the two models describe different media where they are tied: at interface point " +
                std::to_string(k) + ", (x, z) = (" + format_number(points.x_m[k]) + ", " + format_number(points.z_m[k]) +
                ") m, '" + name_a + "' has " + describe_material(a.density_kg_per_m3[k], a.lambda_Pa[k], a.mu_Pa[k]) +
                " from " + a.material_origin + ", '" + name_b + "' has " +
                describe_material(b.density_kg_per_m3[k], b.lambda_Pa[k], b.mu_Pa[k]) + " from " + b.material_origin +
                "; make the two materials agree");
  }
}

CouplerResult run(transport::Endpoint& endpoint, const CouplerSettings& settings) {
  const Logger logger("coupler");
  const std::vector<std::string> participants{settings.point_owner, settings.point_receiver};
  protocol::accept_participants(endpoint,
                                {{settings.point_owner, protocol::Role::point_owner},
                                 {settings.point_receiver, protocol::Role::point_receiver}},
                                settings.config_hash, settings.setup_timeout);
  logger.info("participants '" + settings.point_owner + "' (point owner) and '" + settings.point_receiver +
              "' (point receiver) joined");

  // Which of the point owner's deep points the receiver still covers (its hole need not follow Γ1).
  const auto query = protocol::receive_message<protocol::CoverageQuery>(endpoint, settings.point_owner,
                                                                        settings.setup_timeout, "during setup");
  protocol::send_message(endpoint, settings.point_receiver, query);
  const auto coverage = protocol::receive_message<protocol::Coverage>(endpoint, settings.point_receiver,
                                                                      settings.setup_timeout, "during setup");
  if (coverage.covered.size() != query.n_points()) {
    throw protocol::ProtocolError("Coverage from '" + settings.point_receiver + "' answers " +
                                  std::to_string(coverage.covered.size()) + " points; the query had " +
                                  std::to_string(query.n_points()));
  }
  protocol::send_message(endpoint, settings.point_owner, coverage);

  const auto points = protocol::receive_message<protocol::InterfacePoints>(endpoint, settings.point_owner,
                                                                           settings.setup_timeout, "during setup");
  protocol::send_message(endpoint, settings.point_receiver, points);
  const auto n_rows = static_cast<std::int64_t>(points.n_rows());
  logger.info(std::to_string(points.n_points()) + " interface points, " + std::to_string(n_rows) + " multipliers");

  std::vector<OperatorContribution> contributions;
  std::vector<std::pair<std::string, protocol::InterfaceOperator>> operators;
  double smallest_stable = 0.0;
  for (const std::string& name : participants) {
    auto h = protocol::receive_message<protocol::InterfaceOperator>(endpoint, name, settings.setup_timeout,
                                                                    "during setup");
    if (h.n_rows != n_rows) {
      throw protocol::ProtocolError("InterfaceOperator from '" + name + "' has " + std::to_string(h.n_rows) +
                                    " rows; the interface has " + std::to_string(n_rows));
    }
    smallest_stable = contributions.empty() ? h.stable_dt_s : std::min(smallest_stable, h.stable_dt_s);
    logger.info("'" + name + "': H with " + std::to_string(h.n_entries()) + " stored entries" +
                (h.n_inner > 0 ? " and a factored part B D B^T (B " + std::to_string(h.factor_values.size()) +
                                     " entries, " + std::to_string(h.n_inner) + " inner values)"
                               : std::string()) +
                ", stable dt " + format_number(h.stable_dt_s) + " s");
    contributions.push_back(to_contribution(name, h));
    h.rows.clear();  // only the material is kept for the check below
    h.cols.clear();
    h.values.clear();
    h.factor_rows.clear();
    h.factor_cols.clear();
    h.factor_values.clear();
    operators.emplace_back(name, std::move(h));
  }
  check_interface_materials(points, operators);
  CondensedSystem system(n_rows, contributions);
  contributions.clear();
  logger.info(system.describe());

  require(settings.energy_every >= 1, "coupler: energy_every must be >= 1 (the drift check needs the reports)");
  CouplerResult result;
  result.n_interface_rows = n_rows;
  if (settings.time_step) {
    if (*settings.time_step > smallest_stable) {
      throw Error("coupler: configured dt = " + format_number(*settings.time_step) +
                  " s is above the smallest stable step of the participants, " + format_number(smallest_stable) +
                  " s");
    }
    result.time_step = *settings.time_step;
  } else {
    result.time_step = settings.safety_factor * smallest_stable;
  }
  result.n_steps = static_cast<std::int64_t>(std::ceil(settings.duration / result.time_step - 1e-9));
  logger.info("dt = " + format_number(result.time_step) + " s, " + std::to_string(result.n_steps) + " steps");
  // Energy record: columns appear with the first reports (or come from the checkpoint).
  std::vector<std::string> columns;
  if (settings.restart) {
    const StateArchive& archive = *settings.restart;
    const std::string& file = archive.source();
    if (archive.text("config_hash") != settings.config_hash) {
      throw Error(file + ": the checkpoint was written with a configuration whose hash is " +
                  archive.text("config_hash") + "; this configuration's is " + settings.config_hash +
                  ": a run can only be resumed with the configuration it started with");
    }
    if (archive.number("time_step") != result.time_step || archive.integer("n_steps") != result.n_steps) {
      throw Error(file + ": the checkpoint's run has dt = " + format_number(archive.number("time_step")) + " s and " +
                  std::to_string(archive.integer("n_steps")) + " steps; the participants now give dt = " +
                  format_number(result.time_step) + " s and " + std::to_string(result.n_steps) + " steps");
    }
    result.start_level = archive.integer("level");
    result.last_checkpoint = result.start_level;
    result.energy = archive.get_table("energy");
    columns = result.energy.columns;
    result.max_drift = archive.number("max_drift");
    result.max_relative_residual = archive.number("max_relative_residual");
    logger.info("resuming after time level " + std::to_string(result.start_level) + " from " + file);
  }
  protocol::RunSettings run_settings;
  run_settings.time_step_s = result.time_step;
  run_settings.n_steps = result.n_steps;
  run_settings.energy_every = settings.energy_every;
  run_settings.start_level = result.start_level;
  for (const std::string& name : participants) protocol::send_message(endpoint, name, run_settings);

  auto record_energy = [&](std::int64_t step) {
    std::map<std::string, protocol::EnergyReport> reports;
    for (const std::string& name : participants) {
      auto report = protocol::receive_message<protocol::EnergyReport>(endpoint, name, settings.step_timeout,
                                                                      "after step " + std::to_string(step));
      if (report.step != step) {
        throw protocol::ProtocolError("EnergyReport from '" + name + "' is for step " + std::to_string(report.step) +
                                      ", expected " + std::to_string(step));
      }
      if (static_cast<std::int64_t>(report.interface_displacement_m.size()) != n_rows) {
        throw protocol::ProtocolError("EnergyReport from '" + name + "' carries " +
                                      std::to_string(report.interface_displacement_m.size()) +
                                      " interface displacements, expected " + std::to_string(n_rows));
      }
      reports.emplace(name, std::move(report));
    }
    if (columns.empty()) {
      columns.push_back("t");
      for (const std::string& name : participants) {
        for (const auto& [key, value] : reports.at(name).energies_J_per_m) columns.push_back(name + "." + key);
      }
      columns.insert(columns.end(), {"total_mechanical", "balance", "drift"});
      result.energy = TimeSeriesTable(columns);
    }
    std::vector<double> row{reports.at(participants[0]).time_s};
    double mechanical = 0.0, balance = 0.0;
    for (const std::string& name : participants) {
      const auto& energies = reports.at(name).energies_J_per_m;
      for (const auto& [key, value] : energies) row.push_back(value);
      auto get = [&](const char* key) {
        const auto it = energies.find(key);
        return it == energies.end() ? 0.0 : it->second;
      };
      mechanical += get("kinetic") + get("strain");
      balance += get("kinetic") + get("strain") + get("absorbed") + get("released") - get("source_work") -
                 get("multiplier_work");
    }
    double drift = 0.0;
    for (std::int64_t k = 0; k < n_rows; ++k) {
      double sum = 0.0;
      for (const std::string& name : participants) sum += reports.at(name).interface_displacement_m[k];
      drift = std::max(drift, std::abs(sum));
    }
    result.max_drift = std::max(result.max_drift, drift);
    row.insert(row.end(), {mechanical, balance, drift});
    if (row.size() != columns.size()) {
      throw protocol::ProtocolError("EnergyReport at step " + std::to_string(step) +
                                    " names other energies than the first report did");
    }
    result.energy.append(row);
  };

  // One solve per time level k = 0..n_steps: level 0 constrains the initial accelerations.
  std::vector<double> rhs(n_rows), multipliers(n_rows);
  ProgressReporter progress(logger, static_cast<long>(result.n_steps), settings.progress_interval);
  using Clock = std::chrono::steady_clock;
  const auto seconds_since = [](Clock::time_point& mark) {
    const Clock::time_point now = Clock::now();
    const double elapsed = std::chrono::duration<double>(now - mark).count();
    mark = now;
    return elapsed;
  };
  CouplerTimings& timings = result.timings;
  const Clock::time_point loop_start = Clock::now();
  Clock::time_point mark = loop_start;
  Clock::time_point last_checkpoint_time = loop_start;
  // A checkpoint is taken after a level, never after level 0 or the last one.
  auto checkpoint_due = [&](std::int64_t level) -> std::optional<protocol::Checkpoint> {
    if (level == 0 || level >= result.n_steps) return std::nullopt;
    const bool stop = settings.stop_requested != nullptr && settings.stop_requested->load();
    const bool by_level = settings.checkpoint_every > 0 && level % settings.checkpoint_every == 0;
    const bool by_clock = settings.checkpoint_interval > 0.0 &&
                          std::chrono::duration<double>(Clock::now() - last_checkpoint_time).count() >=
                              settings.checkpoint_interval;
    if (!stop && !by_level && !by_clock) return std::nullopt;
    if (settings.checkpoint_directory.empty()) {
      throw Error("coupler: a checkpoint is due at level " + std::to_string(level) + " but no checkpoint directory "
                  "was given");
    }
    return protocol::Checkpoint{level, stop};
  };
  auto commit_checkpoint = [&](const protocol::Checkpoint& checkpoint) {
    for (const std::string& name : participants) {
      const auto written = protocol::receive_message<protocol::CheckpointWritten>(
          endpoint, name, settings.setup_timeout, "after the checkpoint of level " + std::to_string(checkpoint.step));
      if (written.step != checkpoint.step) {
        throw protocol::ProtocolError("CheckpointWritten from '" + name + "' is for level " +
                                      std::to_string(written.step) + ", expected " + std::to_string(checkpoint.step));
      }
    }
    make_directory(settings.checkpoint_directory);
    StateArchive archive;
    archive.put_text("config_hash", settings.config_hash);
    archive.put_integer("level", checkpoint.step);
    archive.put("time_step", result.time_step);
    archive.put_integer("n_steps", result.n_steps);
    archive.put_table("energy", result.energy);
    archive.put("max_drift", result.max_drift);
    archive.put("max_relative_residual", result.max_relative_residual);
    archive.write_atomically(coupler_checkpoint_file(settings.checkpoint_directory));
    result.last_checkpoint = checkpoint.step;
    last_checkpoint_time = Clock::now();
    logger.info("checkpoint of time level " + std::to_string(checkpoint.step) + " committed (" +
                coupler_checkpoint_file(settings.checkpoint_directory) + ")");
  };
  std::vector<protocol::FreeAcceleration> free_accelerations(participants.size());
  const std::int64_t first_level = result.start_level == 0 ? 0 : result.start_level + 1;
  for (std::int64_t level = first_level; level <= result.n_steps; ++level) {
    for (std::size_t p = 0; p < participants.size(); ++p) {
      const Bytes bytes = endpoint.receive_from(participants[p], settings.step_timeout);
      timings.waiting_s += seconds_since(mark);
      free_accelerations[p] = protocol::decode_step<protocol::FreeAcceleration>(bytes, participants[p], level,
                                                                               static_cast<std::size_t>(n_rows));
      timings.decoding_s += seconds_since(mark);
    }
    std::fill(rhs.begin(), rhs.end(), 0.0);
    for (const auto& g : free_accelerations) {
      for (std::int64_t k = 0; k < n_rows; ++k) rhs[k] += g.values[k];
    }
    system.solve(rhs.data(), multipliers.data());
    if (level == 1 || level == result.n_steps) {
      result.max_relative_residual =
          std::max(result.max_relative_residual, system.relative_residual(rhs.data(), multipliers.data()));
    }
    timings.solving_s += seconds_since(mark);
    protocol::Multipliers message;
    message.step = level;
    message.time_s = free_accelerations.back().time_s;
    message.values = multipliers;
    const std::optional<protocol::Checkpoint> checkpoint = checkpoint_due(level);
    for (const std::string& name : participants) {
      if (checkpoint) protocol::send_message(endpoint, name, *checkpoint);
      protocol::send_message(endpoint, name, message);
    }
    timings.sending_s += seconds_since(mark);
    if (level % settings.energy_every == 0 || level == result.n_steps) record_energy(level);
    progress.update(static_cast<long>(level), message.time_s);
    timings.energy_s += seconds_since(mark);
    result.last_level = level;
    if (checkpoint) {
      commit_checkpoint(*checkpoint);
      if (checkpoint->stop) {
        result.stopped = true;
        logger.warning("stopped on request after time level " + std::to_string(level) + " of " +
                       std::to_string(result.n_steps) + "; resume with `coupler run --restart DIR CONFIG`");
        break;
      }
    }
    mark = Clock::now();  // the checkpoint's time is not the loop's
  }
  timings.loop_s = std::chrono::duration<double>(Clock::now() - loop_start).count();
  for (const std::string& name : participants) {
    protocol::receive_message<protocol::Goodbye>(endpoint, name, settings.setup_timeout, "at the end of the run");
    endpoint.expect_disconnect(name);
  }
  progress.finish(static_cast<long>(result.last_level), static_cast<double>(result.last_level) * result.time_step);
  result.last_multipliers = multipliers;
  {
    std::ostringstream out;
    out << "max interface drift |C1 U1 + C2 U2| = " << result.max_drift << " m; max relative residual of H Lambda = S "
        << result.max_relative_residual;
    logger.info(out.str());
    const double per_level = 1e6 / static_cast<double>(std::max<std::int64_t>(1, result.last_level - first_level + 1));
    char line[400];
    std::snprintf(line, sizeof line,
                  "time per level (us): %.1f in all = waiting %.1f + decoding %.2f + solving %.2f + sending %.2f + "
                  "energy/progress %.2f",
                  timings.loop_s * per_level, timings.waiting_s * per_level, timings.decoding_s * per_level,
                  timings.solving_s * per_level, timings.sending_s * per_level, timings.energy_s * per_level);
    logger.info(line);
  }
  return result;
}

}  // namespace

std::string coupler_checkpoint_file(const std::string& checkpoint_directory) {
  return checkpoint_directory + "/coupler.h5";
}

CouplerResult run_coupling(transport::Endpoint& endpoint, const CouplerSettings& settings) {
  try {
    return run(endpoint, settings);
  } catch (const protocol::PeerAborted& aborted) {
    protocol::abort_peers(endpoint, {settings.point_owner, settings.point_receiver},
                          "participant '" + aborted.sender() + "' aborted: " + aborted.reason());
    throw;
  } catch (const std::exception& error) {
    protocol::abort_peers(endpoint, {settings.point_owner, settings.point_receiver}, error.what());
    throw;
  }
}

}  // namespace cosim::coupler
