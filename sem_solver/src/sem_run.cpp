#include "cosim/sem/sem_run.hpp"

#include "cosim/sem/snapshot.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#ifdef COSIM_HAVE_OPENMP
#include <omp.h>
#endif

#include "cosim/common/config.hpp"
#include "cosim/common/coupling_config.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/transport.hpp"
#include "cosim/sem/sem_participant.hpp"

namespace cosim::sem {

double choose_time_step(const TimeConfig& time, const TimeStepLimits& limits, const std::string& config_file) {
  constexpr double kStabilityMargin = 0.98;
  const double allowed = kStabilityMargin * limits.stability;
  const double dt = time.time_step ? *time.time_step : time.courant_number * limits.cfl_reference;
  if (dt > allowed) {
    std::ostringstream message;
    message << config_file << ": time step " << format_number(dt) << " s"
            << (time.time_step ? " (time.dt)" : " (time.courant_number x smallest GLL spacing / vp)")
            << " is above the stable limit " << format_number(allowed) << " s (0.98 x 2/sqrt(lambda_max) = "
            << format_number(limits.stability) << " s; Courant number " << format_number(dt / limits.cfl_reference)
            << " on the smallest GLL spacing). Use dt <= " << format_number(allowed) << " s or dt = \"auto\".";
    throw Error(message.str());
  }
  return dt;
}

RunResult run_sem(const SemConfig& config, const RunOptions& options) {
  const Logger logger("sem");
#ifdef COSIM_HAVE_OPENMP
  if (options.threads > 0) omp_set_num_threads(options.threads);
  const int n_threads = omp_get_max_threads();
#else
  const int n_threads = 1;
#endif
  const auto wall_start = std::chrono::steady_clock::now();
  SemModel model(config);
  const SpectralMesh& mesh = model.mesh();
  {
    std::ostringstream out;
    out << "mesh: " << mesh.n_elements() << " elements of degree " << mesh.degree() << ", " << mesh.n_points()
        << " GLL points, " << 2 * mesh.n_points() << " dofs; " << n_threads << " thread(s)";
    logger.info(out.str());
  }

  RunResult result;
  result.limits = model.time_step_limits();
  result.time_step = choose_time_step(config.time, result.limits, config.source_file);
  const double dt = result.time_step;
  result.n_steps = static_cast<long>(std::ceil(config.time.duration / dt - 1e-9));
  {
    std::ostringstream out;
    out << "time step: dt = " << format_number(dt) << " s (Courant number "
        << format_number(dt / result.limits.cfl_reference) << " on the smallest GLL spacing; CFL reference "
        << format_number(result.limits.cfl_reference) << " s; stability limit 2/sqrt(lambda_max) = "
        << format_number(result.limits.stability) << " s); " << result.n_steps << " steps to t = "
        << format_number(static_cast<double>(result.n_steps) * dt) << " s";
    logger.info(out.str());
  }
  logger.debug("resolved configuration:\n" + to_toml(config, dt));
  if (options.check_only) return result;

  model.set_time_step(dt);
  const std::size_t n_receivers = model.receivers().size();
  for (const Receiver& receiver : model.receivers()) {
    result.seismograms.push_back(Seismogram{receiver.name, receiver.x, receiver.z, {}, {}, {}});
  }
  auto record_receivers = [&]() {
    for (std::size_t r = 0; r < n_receivers; ++r) {
      const auto u = model.receiver_displacement(r);
      result.seismograms[r].time.push_back(model.time());
      result.seismograms[r].ux.push_back(u[0]);
      result.seismograms[r].uz.push_back(u[1]);
    }
  };
  const double initial_energy = model.energy().total_mechanical();
  double max_source_work = 0.0;
  auto record_energy = [&]() {
    const SemEnergy e = model.energy();
    result.energy.append({model.time(), e.kinetic, e.strain, e.absorbed, e.source_work, e.balance()});
    max_source_work = std::max(max_source_work, std::abs(e.source_work));
    model.check_state(10.0 * std::max(initial_energy, max_source_work) + 1e-300);
  };

  std::unique_ptr<SnapshotWriter> snapshots;
  if (options.write_files && config.snapshots.every > 0) {
    snapshots = std::make_unique<SnapshotWriter>(
        options.output_directory, model.mesh(),
        Attributes{{"program", "sem_solver"}, {"configuration", config.text}, {"configuration_file", config.source_file}});
  }
  auto write_snapshot = [&]() {
    if (snapshots) snapshots->write(model.step_index(), model.time(), model.integrator().displacement(),
                                    model.integrator().velocity());
  };

  record_receivers();
  record_energy();
  write_snapshot();
  ProgressReporter progress(logger, result.n_steps, config.output.progress_interval);
  for (long n = 1; n <= result.n_steps; ++n) {
    model.step();
    if (n % config.output.seismogram_every == 0) record_receivers();
    if (n % config.output.energy_every == 0 || n == result.n_steps) record_energy();
    if (snapshots && (n % config.snapshots.every == 0 || n == result.n_steps)) write_snapshot();
    progress.update(n, model.time());
  }
  progress.finish(result.n_steps, model.time());
  result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  if (options.write_files) {
    const Attributes attributes{{"program", "sem_solver"},
                                {"configuration", config.text},
                                {"configuration_file", config.source_file},
                                {"resolved_configuration", to_toml(config, dt)},
                                {"time_step_s", format_number(dt)}};
    write_seismograms(options.output_directory, result.seismograms, attributes);
    write_time_series(options.output_directory, "energy", result.energy, attributes);
    logger.info("wrote " + options.output_directory + "/seismograms.h5, receivers/*.csv, energy.h5, energy.csv" +
                (snapshots ? ", snapshots.h5 + snapshots.xdmf (" + std::to_string(snapshots->n_snapshots()) + ")" : ""));
  }
  return result;
}

void run_sem_participant(const std::string& config_file, const std::string& name, const std::string& url,
                         const RunOptions& options) {
  const Logger logger(name);
#ifdef COSIM_HAVE_OPENMP
  if (options.threads > 0) omp_set_num_threads(options.threads);
#endif
  const auto document = ConfigDocument::parse_file(config_file);
  const CouplingConfig coupling = parse_coupling(document->root().table("coupling"), *document);
  const SemConfig config = parse_sem_section(*document, name);
  SemCouplingOptions coupling_options;
  coupling_options.overlap = coupling.overlap;
  coupling_options.role = config.coupling_role;
  SemParticipant participant(config, coupling_options);
  std::unique_ptr<SnapshotWriter> snapshots;
  if (options.write_files && config.snapshots.every > 0) {
    snapshots = std::make_unique<SnapshotWriter>(
        options.output_directory, participant.model().mesh(),
        Attributes{{"program", "sem_solver (coupled participant '" + name + "')"},
                   {"configuration", config.text},
                   {"configuration_file", config.source_file}});
    participant.set_snapshots(snapshots.get(), config.snapshots.every);
  }
  const bool owner = config.coupling_role == protocol::Role::point_owner;
  logger.info(std::string(owner ? "patch mesh (point owner): " : "mesh with the hole: ") +
              std::to_string(participant.model().mesh().n_elements()) + " elements, " +
              std::to_string(participant.model().mesh().n_points()) + " GLL points" +
              (owner ? ", " + std::to_string(participant.interface_nodes().size()) + " carry multipliers" : ""));
  const auto result =
      coupling::connect_and_run(coupling, config_file, name, url, participant, options.output_directory);
  if (options.write_files) {
    const Attributes attributes{{"program", "sem_solver (coupled participant '" + name + "')"},
                                {"configuration", config.text},
                                {"configuration_file", config.source_file},
                                {"time_step_s", format_number(result.time_step)}};
    write_seismograms(options.output_directory, participant.seismograms(), attributes);
    logger.info("wrote " + options.output_directory + "/seismograms.h5 and receivers/*.csv");
  }
}

}  // namespace cosim::sem
