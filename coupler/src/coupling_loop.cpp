#include "cosim/coupler/coupling_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"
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
  std::vector<std::size_t> differing;
  for (std::size_t k = 0; k < points.n_points(); ++k) {
    const double modulus = b.lambda_Pa[k] + 2.0 * b.mu_Pa[k];
    const bool same = std::abs(a.density_kg_per_m3[k] - b.density_kg_per_m3[k]) <= kTolerance * b.density_kg_per_m3[k] &&
                      std::abs(a.lambda_Pa[k] - b.lambda_Pa[k]) <= kTolerance * modulus &&
                      std::abs(a.mu_Pa[k] - b.mu_Pa[k]) <= kTolerance * b.mu_Pa[k];
    if (!same) differing.push_back(k);
  }
  if (differing.empty()) return;
  // The first point in full, then where the others are: a layer the other model lacks shows as a band of points.
  const std::size_t k = differing.front();
  double x_low = points.x_m[k], x_high = x_low, z_low = points.z_m[k], z_high = z_low;
  for (const std::size_t j : differing) {
    x_low = std::min(x_low, points.x_m[j]);
    x_high = std::max(x_high, points.x_m[j]);
    z_low = std::min(z_low, points.z_m[j]);
    z_high = std::max(z_high, points.z_m[j]);
  }
  throw Error("coupler: the two models describe different media where they are tied: at interface point " +
              std::to_string(k) + ", (x, z) = (" + format_number(points.x_m[k]) + ", " + format_number(points.z_m[k]) +
              ") m, '" + name_a + "' has " + describe_material(a.density_kg_per_m3[k], a.lambda_Pa[k], a.mu_Pa[k]) +
              " from " + a.material_origin + ", '" + name_b + "' has " +
              describe_material(b.density_kg_per_m3[k], b.lambda_Pa[k], b.mu_Pa[k]) + " from " + b.material_origin +
              "; they differ at " + std::to_string(differing.size()) + " of the " + std::to_string(points.n_points()) +
              " interface points, x in [" + format_number(x_low) + ", " + format_number(x_high) + "] m, z in [" +
              format_number(z_low) + ", " + format_number(z_high) + "] m; make the two materials agree");
}

// One coupled run, from the coupler's side. run() is the method in a screenful: set up (handshake, the interface
// points, H and its factorisation, dt), then for each time level gather the free accelerations, solve H Λ = S,
// broadcast Λ (preceded by a Checkpoint request when one is due), record the energies, commit a checkpoint.
class CouplingRun {
 public:
  CouplingRun(transport::Endpoint& endpoint, const CouplerSettings& settings)
      : endpoint_(endpoint), settings_(settings), participants_{settings.point_owner, settings.point_receiver} {}

  CouplerResult run() {
    set_up();
    const std::int64_t first_level = result_.start_level == 0 ? 0 : result_.start_level + 1;
    ProgressReporter progress(logger_, static_cast<long>(result_.n_steps), settings_.progress_interval);
    loop_start_ = last_checkpoint_time_ = mark_ = Clock::now();
    for (std::int64_t level = first_level; level <= result_.n_steps; ++level) {  // level 0: initial accelerations
      gather_free_accelerations(level);
      solve(level);
      const std::optional<protocol::Checkpoint> checkpoint = checkpoint_due(level);
      broadcast_multipliers(level, checkpoint);
      if (level % energy_every_ == 0 || level == result_.n_steps) record_energy(level);
      progress.update(static_cast<long>(level), free_accelerations_.back().time_s);
      result_.timings.energy_s += seconds_since_mark();
      result_.last_level = level;
      if (checkpoint) {
        commit_checkpoint(*checkpoint);
        if (checkpoint->stop) {
          result_.stopped = true;
          logger_.warning("stopped on request after time level " + std::to_string(level) + " of " +
                          std::to_string(result_.n_steps) + "; resume with `coupler run --restart DIR CONFIG`");
          break;
        }
      }
      mark_ = Clock::now();  // the checkpoint's time is not the loop's
    }
    result_.timings.loop_s = std::chrono::duration<double>(Clock::now() - loop_start_).count();
    for (const std::string& name : participants_) {
      protocol::receive_message<protocol::Goodbye>(endpoint_, name, settings_.setup_timeout, "at the end of the run");
      endpoint_.expect_disconnect(name);
    }
    progress.finish(static_cast<long>(result_.last_level), static_cast<double>(result_.last_level) * result_.time_step);
    result_.last_multipliers = multipliers_;
    report_summary(first_level);
    return result_;
  }

 private:
  using Clock = std::chrono::steady_clock;

  // The handshake, the coverage query, the interface points, both operators and H's factorisation, dt, and the
  // restart state; ends by sending RunSettings.
  void set_up() {
    protocol::accept_participants(endpoint_,
                                  {{settings_.point_owner, protocol::Role::point_owner},
                                   {settings_.point_receiver, protocol::Role::point_receiver}},
                                  settings_.config_hash, settings_.setup_timeout);
    logger_.info("participants '" + settings_.point_owner + "' (point owner) and '" + settings_.point_receiver +
                 "' (point receiver) joined");
    forward_coverage();
    const auto points = protocol::receive_message<protocol::InterfacePoints>(endpoint_, settings_.point_owner,
                                                                             settings_.setup_timeout, "during setup");
    protocol::send_message(endpoint_, settings_.point_receiver, points);
    n_rows_ = static_cast<std::int64_t>(points.n_rows());
    logger_.info(std::to_string(points.n_points()) + " interface points, " + std::to_string(n_rows_) + " multipliers");
    const double smallest_stable = build_condensed_system(points);

    require(settings_.energy_every >= 1, "coupler: energy_every must be >= 1 (the drift check needs the reports)");
    result_.n_interface_rows = n_rows_;
    if (settings_.time_step) {
      if (*settings_.time_step > smallest_stable) {
        throw Error("coupler: configured dt = " + format_number(*settings_.time_step) +
                    " s is above the smallest stable step of the participants, " + format_number(smallest_stable) +
                    " s");
      }
      result_.time_step = *settings_.time_step;
    } else {
      result_.time_step = settings_.safety_factor * smallest_stable;
    }
    choose_time_step_ratio(smallest_stable);
    result_.n_steps = static_cast<std::int64_t>(std::ceil(settings_.duration / result_.time_step - 1e-9));
    const std::int64_t ratio = result_.time_step_ratio;
    result_.n_steps = ratio * ((result_.n_steps + ratio - 1) / ratio);  // the run ends on a coarse level
    energy_every_ = ratio * ((settings_.energy_every + ratio - 1) / ratio);
    checkpoint_every_ = ratio * ((settings_.checkpoint_every + ratio - 1) / ratio);
    logger_.info("dt = " + format_number(result_.time_step) + " s, " + std::to_string(result_.n_steps) + " steps");
    if (settings_.restart) load_restart(*settings_.restart);

    protocol::RunSettings run_settings;
    run_settings.time_step_s = result_.time_step;
    run_settings.n_steps = result_.n_steps;
    run_settings.energy_every = energy_every_;
    run_settings.start_level = result_.start_level;
    for (const std::string& name : participants_) {
      run_settings.time_step_ratio = name == result_.subcycling_participant ? result_.time_step_ratio : 1;
      protocol::send_message(endpoint_, name, run_settings);
    }
    rhs_.assign(n_rows_, 0.0);
    multipliers_.assign(n_rows_, 0.0);
    free_accelerations_.resize(participants_.size());
  }

  // Which of the point owner's deep points the receiver still covers (its hole need not follow Γ1).
  void forward_coverage() {
    const auto query = protocol::receive_message<protocol::CoverageQuery>(endpoint_, settings_.point_owner,
                                                                          settings_.setup_timeout, "during setup");
    protocol::send_message(endpoint_, settings_.point_receiver, query);
    const auto coverage = protocol::receive_message<protocol::Coverage>(endpoint_, settings_.point_receiver,
                                                                        settings_.setup_timeout, "during setup");
    if (coverage.covered.size() != query.n_points()) {
      throw protocol::ProtocolError("Coverage from '" + settings_.point_receiver + "' answers " +
                                    std::to_string(coverage.covered.size()) + " points; the query had " +
                                    std::to_string(query.n_points()));
    }
    protocol::send_message(endpoint_, settings_.point_owner, coverage);
  }

  // Each model at its own time step: which participant takes steps of its own (the one that reported a coarse
  // stable step), and how many levels each lasts. "auto": as many levels of today's step as its coarse step
  // holds (never a smaller level step than a single-rate run's); N: its step N levels long, the level step lowered
  // if needed so that this step is safety_factor × its coarse stable step at most (with dt "auto"), or refused
  // (with a configured dt).
  void choose_time_step_ratio(double smallest_stable) {
    const int requested = settings_.time_step_ratio;
    if (requested == 1) return;
    std::string name;
    double coarse = 0.0;
    for (const auto& [participant, stable] : coarse_stable_) {
      if (stable > coarse) {
        name = participant;
        coarse = stable;
      }
    }
    const std::string asked = requested == 0 ? std::string("\"auto\"") : std::to_string(requested);
    if (name.empty()) {
      throw Error("coupler: [coupling] time_step_ratio = " + asked + " asks a participant to take steps of its own, "
                  "but neither '" + participants_[0] + "' nor '" + participants_[1] + "' can (both reported a coarse "
                  "stable step of 0: they step at every level); remove time_step_ratio or set it to 1");
    }
    if (requested == 0) {
      // With dt "auto" the level step is safety_factor × smallest_stable, and the participant's step may be
      // safety_factor × coarse: the ratio of the two limits. With a configured dt, as many as fit in coarse.
      const double levels = settings_.time_step ? coarse / result_.time_step : coarse / smallest_stable;
      result_.time_step_ratio = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::floor(levels * (1.0 + 1e-12))));
    } else if (settings_.time_step) {
      if (requested * result_.time_step > coarse) {
        throw Error("coupler: [coupling] time_step_ratio = " + asked + " with dt = " +
                    format_number(result_.time_step) + " s gives '" + name + "' steps of " +
                    format_number(requested * result_.time_step) + " s, above its coarse stable step " +
                    format_number(coarse) + " s; lower dt or the ratio");
      }
      result_.time_step_ratio = requested;
    } else {
      result_.time_step_ratio = requested;
      result_.time_step = settings_.safety_factor * std::min(smallest_stable, coarse / requested);
    }
    result_.subcycling_participant = result_.time_step_ratio > 1 ? name : std::string();
    const double own_step = static_cast<double>(result_.time_step_ratio) * result_.time_step;
    logger_.info("each model at its own time step: '" + name + "' takes " + std::to_string(result_.time_step_ratio) +
                 " levels per step of its own (" + format_number(own_step) + " s; its coarse stable step " +
                 format_number(coarse) + " s, the levels' " + format_number(smallest_stable) + " s)");
  }

  // Receives both InterfaceOperators, checks the materials at the points, factorises H; returns the smaller
  // stable step of the two.
  double build_condensed_system(const protocol::InterfacePoints& points) {
    std::vector<OperatorContribution> contributions;
    std::vector<std::pair<std::string, protocol::InterfaceOperator>> operators;
    double smallest_stable = 0.0;
    for (const std::string& name : participants_) {
      auto h = protocol::receive_message<protocol::InterfaceOperator>(endpoint_, name, settings_.setup_timeout,
                                                                      "during setup");
      if (h.n_rows != n_rows_) {
        throw protocol::ProtocolError("InterfaceOperator from '" + name + "' has " + std::to_string(h.n_rows) +
                                      " rows; the interface has " + std::to_string(n_rows_));
      }
      smallest_stable = contributions.empty() ? h.stable_dt_s : std::min(smallest_stable, h.stable_dt_s);
      coarse_stable_.emplace_back(name, h.coarse_stable_dt_s);
      logger_.info("'" + name + "': H with " + std::to_string(h.n_entries()) + " stored entries" +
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
    system_.emplace(n_rows_, contributions);
    logger_.info(system_->describe());
    return smallest_stable;
  }

  void load_restart(const StateArchive& archive) {
    const std::string& file = archive.source();
    if (archive.text("config_hash") != settings_.config_hash) {
      throw Error(file + ": the checkpoint was written with a configuration whose hash is " +
                  archive.text("config_hash") + "; this configuration's is " + settings_.config_hash +
                  ": a run can only be resumed with the configuration it started with");
    }
    if (archive.number("time_step") != result_.time_step || archive.integer("n_steps") != result_.n_steps) {
      throw Error(file + ": the checkpoint's run has dt = " + format_number(archive.number("time_step")) + " s and " +
                  std::to_string(archive.integer("n_steps")) + " steps; the participants now give dt = " +
                  format_number(result_.time_step) + " s and " + std::to_string(result_.n_steps) + " steps");
    }
    const std::int64_t ratio = archive.contains("time_step_ratio") ? archive.integer("time_step_ratio") : 1;
    if (ratio != result_.time_step_ratio) {
      throw Error(file + ": the checkpoint's run took " + std::to_string(ratio) + " levels per step of its own; the "
                  "participants now give " + std::to_string(result_.time_step_ratio));
    }
    result_.start_level = archive.integer("level");
    result_.last_checkpoint = result_.start_level;
    result_.energy = archive.get_table("energy");
    columns_ = result_.energy.columns;
    result_.max_drift = archive.number("max_drift");
    result_.max_velocity_drift = archive.contains("max_velocity_drift") ? archive.number("max_velocity_drift") : 0.0;
    if (archive.contains("drift_correction_level")) {
      correction_level_ = archive.integer("drift_correction_level");
      correction_ = archive.doubles("drift_correction", correction_level_ >= 0 ? static_cast<std::size_t>(n_rows_) : 0);
      second_correction_ = archive.doubles("drift_correction_next");
    }
    result_.max_relative_residual = archive.number("max_relative_residual");
    logger_.info("resuming after time level " + std::to_string(result_.start_level) + " from " + file);
  }

  void gather_free_accelerations(std::int64_t level) {
    for (std::size_t p = 0; p < participants_.size(); ++p) {
      const Bytes bytes = endpoint_.receive_from(participants_[p], settings_.step_timeout);
      result_.timings.waiting_s += seconds_since_mark();
      free_accelerations_[p] = protocol::decode_level<protocol::FreeAcceleration>(bytes, participants_[p], level,
                                                                                static_cast<std::size_t>(n_rows_));
      result_.timings.decoding_s += seconds_since_mark();
    }
  }

  // H Λ = S with S = Σ_i g_i; the residual is checked at the first and the last level.
  void solve(std::int64_t level) {
    std::fill(rhs_.begin(), rhs_.end(), 0.0);
    for (const auto& g : free_accelerations_) {
      for (std::int64_t k = 0; k < n_rows_; ++k) rhs_[k] += g.values[k];
    }
    // The drift correction planned from the last energy reports (plan_drift_correction), due at this level.
    applied_correction_level_ = -1;
    if (correction_level_ == level) {
      for (std::int64_t k = 0; k < n_rows_; ++k) rhs_[k] += correction_[static_cast<std::size_t>(k)];
      applied_correction_.swap(correction_);
      applied_correction_level_ = level;
      correction_.swap(second_correction_);  // the plan's second level, due at the next one (if this was its first)
      correction_level_ = correction_.empty() ? -1 : level + 1;
      second_correction_.clear();
    }
    system_->solve(rhs_.data(), multipliers_.data());
    if (level == 1 || level == result_.n_steps) {
      result_.max_relative_residual =
          std::max(result_.max_relative_residual, system_->relative_residual(rhs_.data(), multipliers_.data()));
    }
    result_.timings.solving_s += seconds_since_mark();
  }

  void broadcast_multipliers(std::int64_t level, const std::optional<protocol::Checkpoint>& checkpoint) {
    protocol::Multipliers message;
    message.level = level;
    message.time_s = free_accelerations_.back().time_s;
    message.values = multipliers_;
    for (const std::string& name : participants_) {
      if (checkpoint) protocol::send_message(endpoint_, name, *checkpoint);
      protocol::send_message(endpoint_, name, message);
    }
    result_.timings.sending_s += seconds_since_mark();
  }

  // The participants' EnergyReports of a level: one row of the energy record (their energies, the total
  // mechanical energy, the global balance, the drift max_k |Σ_i (C_i U_i)_k|).
  void record_energy(std::int64_t level) {
    std::map<std::string, protocol::EnergyReport> reports;
    for (const std::string& name : participants_) {
      auto report = protocol::receive_message<protocol::EnergyReport>(endpoint_, name, settings_.step_timeout,
                                                                      "after time level " + std::to_string(level));
      if (report.level != level) {
        throw protocol::ProtocolError("EnergyReport from '" + name + "' is for time level " + std::to_string(report.level) +
                                      ", expected " + std::to_string(level));
      }
      if (static_cast<std::int64_t>(report.interface_displacement_m.size()) != n_rows_) {
        throw protocol::ProtocolError("EnergyReport from '" + name + "' carries " +
                                      std::to_string(report.interface_displacement_m.size()) +
                                      " interface displacements, expected " + std::to_string(n_rows_));
      }
      reports.emplace(name, std::move(report));
    }
    if (columns_.empty()) {  // the columns appear with the first reports (or come from the checkpoint)
      columns_.push_back("t");
      for (const std::string& name : participants_) {
        for (const auto& [key, value] : reports.at(name).energies_J_per_m) columns_.push_back(name + "." + key);
      }
      columns_.insert(columns_.end(), {"total_mechanical", "balance", "drift", "velocity_drift"});
      result_.energy = TimeSeriesTable(columns_);
    }
    std::vector<double> row{reports.at(participants_[0]).time_s};
    double mechanical = 0.0, balance = 0.0;
    for (const std::string& name : participants_) {
      const auto& energies = reports.at(name).energies_J_per_m;
      for (const auto& [key, value] : energies) row.push_back(value);
      auto get = [&](const char* key) {
        const auto it = energies.find(key);
        return it == energies.end() ? 0.0 : it->second;
      };
      mechanical += get("kinetic") + get("strain") + get("contact");
      balance += get("kinetic") + get("strain") + get("contact") + get("absorbed") + get("released") +
                 get("friction") - get("source_work") - get("multiplier_work");
    }
    // The participants' interface vectors in participants_ order (no map lookup per row: 10⁵ rows at 1.25 m).
    std::vector<const double*> displacements, velocities_of;
    for (const std::string& name : participants_) {
      displacements.push_back(reports.at(name).interface_displacement_m.data());
      velocities_of.push_back(reports.at(name).interface_velocity_m_per_s.data());
    }
    double drift = 0.0;
    for (std::int64_t k = 0; k < n_rows_; ++k) {
      double sum = 0.0;
      for (const double* u : displacements) sum += u[k];
      drift = std::max(drift, std::abs(sum));
    }
    result_.max_drift = std::max(result_.max_drift, drift);
    // The same for the velocities, when every participant reports them (else the column holds 0).
    double velocity_drift = 0.0;
    bool velocities = true;
    for (const std::string& name : participants_) {
      const std::size_t n = reports.at(name).interface_velocity_m_per_s.size();
      if (n == 0) velocities = false;
      if (n != 0 && static_cast<std::int64_t>(n) != n_rows_) {
        throw protocol::ProtocolError("EnergyReport from '" + name + "' carries " + std::to_string(n) +
                                      " interface velocities, expected " + std::to_string(n_rows_));
      }
    }
    for (std::int64_t k = 0; velocities && k < n_rows_; ++k) {
      double sum = 0.0;
      for (const double* v : velocities_of) sum += v[k];
      velocity_drift = std::max(velocity_drift, std::abs(sum));
    }
    result_.max_velocity_drift = std::max(result_.max_velocity_drift, velocity_drift);
    if (velocities) plan_drift_correction(level, displacements, velocities_of);
    row.insert(row.end(), {mechanical, balance, drift, velocity_drift});
    if (row.size() != columns_.size()) {
      throw protocol::ProtocolError("EnergyReport at time level " + std::to_string(level) +
                                    " names other energies than the first report did");
    }
    result_.energy.append(row);
  }

  // The ties act on the accelerations, so the round-off of the interface velocities (Σ C_i V_i, a drift with a
  // non-zero mean) integrates into the displacements: over 2·10⁵ levels to 2e-10 of max|u| (docs/COUPLING.md).
  // Solving H Λ = S + c makes Σ C_i a_i = −c at that level. From a level k's reports (d_u = Σ C_i U_i and
  // d_v = Σ C_i V_i, after the level's correction c_k, if any), central differences take the drift to zero at
  // level k + 3, with nothing left to correct there, by c = (U1 + dt W) / dt² at level k + 1 and c = −U1 / dt² at
  // level k + 2, where W = d_v − dt/2 c_k and U1 = d_u + dt W are level k + 1's predicted velocity and displacement
  // drifts (a single correction would zero the displacements and leave the velocities drifting: it grows). A plan
  // replaces the previous one (which the reports already include). In exact arithmetic d_u = d_v = 0 and c = 0:
  // the correction changes the run at round-off only.
  // `displacements` and `velocities`: each participant's C_i U_i and C_i V_i, in participants_ order.
  void plan_drift_correction(std::int64_t level, const std::vector<const double*>& displacements,
                             const std::vector<const double*>& velocities) {
    const double dt = result_.time_step, dt2 = dt * dt;
    const auto n = static_cast<std::size_t>(n_rows_);
    correction_.assign(n, 0.0);
    second_correction_.assign(n, 0.0);
    for (std::size_t k = 0; k < n; ++k) {
      double du = 0.0, dv = 0.0;
      for (std::size_t p = 0; p < displacements.size(); ++p) {
        du += displacements[p][k];
        dv += velocities[p][k];
      }
      const double applied = applied_correction_level_ == level ? applied_correction_[k] : 0.0;
      const double w = dv - 0.5 * dt * applied;
      const double u1 = du + dt * w;
      correction_[k] = (u1 + dt * w) / dt2;
      second_correction_[k] = -u1 / dt2;
    }
    correction_level_ = level + 1;
  }

  // A checkpoint is taken after a level, never after level 0 or the last one.
  std::optional<protocol::Checkpoint> checkpoint_due(std::int64_t level) const {
    if (level == 0 || level >= result_.n_steps) return std::nullopt;
    const bool stop = settings_.stop_requested != nullptr && settings_.stop_requested->load();
    if (level % result_.time_step_ratio != 0) return std::nullopt;  // a participant is inside a step of its own
    const bool by_level = checkpoint_every_ > 0 && level % checkpoint_every_ == 0;
    const bool by_clock = settings_.checkpoint_interval > 0.0 &&
                          std::chrono::duration<double>(Clock::now() - last_checkpoint_time_).count() >=
                              settings_.checkpoint_interval;
    if (!stop && !by_level && !by_clock) return std::nullopt;
    if (settings_.checkpoint_directory.empty()) {
      throw Error("coupler: a checkpoint is due at level " + std::to_string(level) + " but no checkpoint directory "
                  "was given");
    }
    return protocol::Checkpoint{level, stop};
  }

  // Once every participant has written its checkpoint of the level, the coupler's own file commits it.
  void commit_checkpoint(const protocol::Checkpoint& checkpoint) {
    for (const std::string& name : participants_) {
      const auto written = protocol::receive_message<protocol::CheckpointWritten>(
          endpoint_, name, settings_.setup_timeout, "after the checkpoint of level " + std::to_string(checkpoint.level));
      if (written.level != checkpoint.level) {
        throw protocol::ProtocolError("CheckpointWritten from '" + name + "' is for level " +
                                      std::to_string(written.level) + ", expected " + std::to_string(checkpoint.level));
      }
    }
    make_directory(settings_.checkpoint_directory);
    StateArchive archive;
    archive.put_text("config_hash", settings_.config_hash);
    archive.put_integer("level", checkpoint.level);
    archive.put("time_step", result_.time_step);
    archive.put_integer("n_steps", result_.n_steps);
    archive.put_integer("time_step_ratio", result_.time_step_ratio);
    archive.put_table("energy", result_.energy);
    archive.put("max_drift", result_.max_drift);
    archive.put("max_velocity_drift", result_.max_velocity_drift);
    archive.put_integer("drift_correction_level", correction_level_);
    archive.put("drift_correction", correction_);
    archive.put("drift_correction_next", second_correction_);
    archive.put("max_relative_residual", result_.max_relative_residual);
    archive.write_atomically(coupler_checkpoint_file(settings_.checkpoint_directory));
    result_.last_checkpoint = checkpoint.level;
    last_checkpoint_time_ = Clock::now();
    logger_.info("checkpoint of time level " + std::to_string(checkpoint.level) + " committed (" +
                 coupler_checkpoint_file(settings_.checkpoint_directory) + ")");
  }

  void report_summary(std::int64_t first_level) const {
    std::ostringstream out;
    out << "max interface drift |C1 U1 + C2 U2| = " << result_.max_drift << " m, |C1 V1 + C2 V2| = "
        << result_.max_velocity_drift << " m/s; max relative residual of H Lambda = S "
        << result_.max_relative_residual;
    logger_.info(out.str());
    const CouplerTimings& t = result_.timings;
    const double per_level = 1e6 / static_cast<double>(std::max<std::int64_t>(1, result_.last_level - first_level + 1));
    char line[400];
    std::snprintf(line, sizeof line,
                  "time per level (us): %.1f in all = waiting %.1f + decoding %.2f + solving %.2f + sending %.2f + "
                  "energy/progress %.2f",
                  t.loop_s * per_level, t.waiting_s * per_level, t.decoding_s * per_level, t.solving_s * per_level,
                  t.sending_s * per_level, t.energy_s * per_level);
    logger_.info(line);
  }

  // Wall time since the last mark, and moves the mark to now.
  double seconds_since_mark() {
    const Clock::time_point now = Clock::now();
    const double elapsed = std::chrono::duration<double>(now - mark_).count();
    mark_ = now;
    return elapsed;
  }

  transport::Endpoint& endpoint_;
  const CouplerSettings& settings_;
  const std::vector<std::string> participants_;  ///< the point owner, then the point receiver
  const Logger logger_{"coupler"};
  std::int64_t n_rows_ = 0;
  std::vector<std::pair<std::string, double>> coarse_stable_;  ///< each participant's coarse stable step, s
  std::int64_t energy_every_ = 1, checkpoint_every_ = 0;      ///< the settings', multiples of the ratio
  // The drift correction (plan_drift_correction): the one due at correction_level_, the one applied at
  // applied_correction_level_ (m/s², per row).
  std::vector<double> correction_, second_correction_, applied_correction_;
  std::int64_t correction_level_ = -1, applied_correction_level_ = -1;
  std::optional<CondensedSystem> system_;
  CouplerResult result_;
  std::vector<std::string> columns_;  ///< of the energy record
  std::vector<protocol::FreeAcceleration> free_accelerations_;
  std::vector<double> rhs_, multipliers_;
  Clock::time_point loop_start_, last_checkpoint_time_, mark_;
};

}  // namespace

std::string coupler_checkpoint_file(const std::string& checkpoint_directory) {
  return checkpoint_directory + "/coupler.h5";
}

CouplerResult run_coupling(transport::Endpoint& endpoint, const CouplerSettings& settings) {
  try {
    return CouplingRun(endpoint, settings).run();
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
