#include "cosim/sem/sem_run.hpp"

#include "cosim/sem/snapshot.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#ifdef COSIM_HAVE_OPENMP
#include <omp.h>
#endif

#include "cosim/common/communicator.hpp"
#include "cosim/common/config.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/common/log.hpp"
#include "cosim/runtime/transport.hpp"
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

namespace {

// The one SEM driver, standalone (`coupled` null) or as participant `coupled->name` of a coupled run: threads,
// the model, the time step (its own or the coupler's), the time loop (run_time_loop), the result files.
struct CoupledRun {
  const CouplingConfig* coupling = nullptr;
  std::string config_file, name, url;
};

RunResult run(const SemConfig& config, const RunOptions& options, const CoupledRun* coupled) {
  const std::string name = coupled ? coupled->name : std::string("sem");
  // An MPI run (started by mpirun): rank 0 logs and writes the files; the others log warnings and errors only.
  const Communicator& ranks = world();
  const bool root = ranks.rank() == 0;
  const Communicator* distributed = ranks.size() > 1 ? &ranks : nullptr;
  if (!root) set_log_level(LogLevel::warning);
  const Logger logger(name);
#ifdef COSIM_HAVE_OPENMP
  if (options.threads > 0) omp_set_num_threads(options.threads);
  const int n_threads = omp_get_max_threads();
#else
  const int n_threads = 1;
#endif
  const auto wall_start = std::chrono::steady_clock::now();
  SemCouplingOptions coupling_options;
  if (coupled) {
    coupling_options.overlap = coupled->coupling->overlap;
    coupling_options.local_time_stepping = coupled->coupling->time_step_ratio != 1;
    coupling_options.role = config.coupling_role;
  }
  SemParticipant participant(config, coupling_options, distributed);
  participant.set_log_name(name);
  participant.report_progress(true);
  const SemModel& model = participant.model();
  const SpectralMesh& mesh = model.mesh();
  {
    const bool owner = coupled && config.coupling_role == protocol::Role::point_owner;
    std::ostringstream out;
    out << (coupled ? (owner ? "patch mesh (point owner): " : "mesh with the hole: ") : "mesh: ") << mesh.n_elements()
        << " elements of degree " << mesh.degree() << ", " << mesh.n_points() << " GLL points, "
        << 2 * mesh.n_points() << " dofs; " << n_threads << " thread(s)";
    if (owner) out << "; " << participant.interface_nodes().size() << " GLL points carry multipliers";
    if (distributed != nullptr) {
      // Rank 0's part, and the whole run's: the elements each rank owns and the halo it sweeps as well.
      const MeshPart& part = *model.mesh_part();
      const HaloExchange& halo = *model.halo_exchange();
      const auto own = static_cast<std::int64_t>(part.n_own());
      const auto halo_elements = static_cast<std::int64_t>(part.own.size()) - own;
      const std::int64_t total = ranks.sum(own), max_own = ranks.max(own), max_halo = ranks.max(halo_elements);
      const std::int64_t max_sent = ranks.max(static_cast<std::int64_t>(halo.doubles_sent_per_array()));
      out.str("");
      out << "MPI run on " << ranks.size() << " ranks (" << ranks.description() << "), " << n_threads
          << " thread(s) each: " << total << " elements of degree " << mesh.degree()
          << ", parts of at most " << max_own << " own + " << max_halo
          << " halo elements per rank; rank 0 holds " << mesh.n_points() << " GLL points ("
          << halo.n_ghost_points() << " ghosts); each step sends at most " << max_sent * sizeof(double)
          << " bytes per rank (the accelerations of the points other ranks hold as ghosts)";
    }
    logger.info(out.str());
  }

  RunResult result;
  result.limits = model.time_step_limits();
  if (!coupled) {
    result.time_step = choose_time_step(config.time, result.limits, config.source_file);
    result.n_steps = static_cast<long>(std::ceil(config.time.duration / result.time_step - 1e-9));
    std::ostringstream out;
    out << "time step: dt = " << format_number(result.time_step) << " s (Courant number "
        << format_number(result.time_step / result.limits.cfl_reference) << " on the smallest GLL spacing; CFL reference "
        << format_number(result.limits.cfl_reference) << " s; stability limit 2/sqrt(lambda_max) = "
        << format_number(result.limits.stability) << " s); " << result.n_steps << " steps to t = "
        << format_number(static_cast<double>(result.n_steps) * result.time_step) << " s";
    logger.info(out.str());
    logger.debug("resolved configuration:\n" + to_toml(config, result.time_step));
    if (options.check_only) return result;
  }

  const std::string program = coupled ? "sem_solver (coupled participant '" + name + "')" : std::string("sem_solver");
  std::unique_ptr<SnapshotWriter> snapshots;
  if (options.write_files && config.snapshots.every > 0) {
    SnapshotWriter::Part part;  // MPI: this rank's own elements (snapshot.hpp)
    if (distributed != nullptr) part = {distributed, model.mesh_part()->own, model.mesh_part()->global_element};
    snapshots = std::make_unique<SnapshotWriter>(
        options.output_directory, mesh, [&model](int e) -> const Material& { return model.element_material(e); },
        Attributes{{"program", program}, {"configuration", config.text}, {"configuration_file", config.source_file}},
        &part);
    participant.set_snapshots(snapshots.get(), config.snapshots.every);
  }
  if (coupled) {
    const auto loop = runtime::connect_and_run(*coupled->coupling, coupled->config_file, name, coupled->url,
                                                participant, options.output_directory, distributed);
    result.time_step = loop.time_step;
    result.n_steps = static_cast<long>(loop.last_level);
  } else {
    participant.set_time_step(result.time_step);
    runtime::run_time_loop(participant, nullptr, result.n_steps, 0, result.time_step);
  }
  result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  result.seismograms = participant.gathered_seismograms(ranks);
  result.energy = participant.energy_series();

  if (options.write_files && root) {
    Attributes attributes{{"program", program},
                          {"configuration", config.text},
                          {"configuration_file", config.source_file},
                          {"time_step_s", format_number(result.time_step)}};
    if (!coupled) attributes["resolved_configuration"] = to_toml(config, result.time_step);
    write_seismograms(options.output_directory, result.seismograms, attributes);
    write_time_series(options.output_directory, "energy", result.energy, attributes);
    logger.info("wrote " + options.output_directory + "/seismograms.h5, receivers/*.csv, energy.h5, energy.csv" +
                (snapshots ? ", snapshots.h5 + snapshots.xdmf (" + std::to_string(snapshots->n_snapshots()) + ")" : ""));
  }
  return result;
}

}  // namespace

RunResult run_sem(const SemConfig& config, const RunOptions& options) { return run(config, options, nullptr); }

RunResult run_sem_participant(const std::string& config_file, const std::string& name, const std::string& url,
                              const RunOptions& options) {
  const auto document = ConfigDocument::parse_file(config_file);
  const CouplingConfig coupling = parse_coupling(document->root().table("coupling"), *document);
  const SemConfig config = parse_sem_section(*document, name);
  const CoupledRun coupled{&coupling, config_file, name, url};
  return run(config, options, &coupled);
}

}  // namespace cosim::sem
