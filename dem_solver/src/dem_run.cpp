#include "cosim/dem/dem_run.hpp"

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
#include "cosim/dem/dem_participant.hpp"
#include "cosim/dem/snapshot.hpp"

namespace cosim::dem {

Packing build_packing(const DemConfig& config, PackingReport* report) {
  const Logger logger("dem");
  const PackingConfig& pc = config.packing;
  const ConvexRegion region(pc.region);
  Packing packing;
  std::optional<CalibrationResult> calibration;
  try {
    if (pc.type == PackingType::triangular_lattice) {
      const auto box = region.bounding_box();
      const Vec2 origin = pc.origin.value_or(Vec2{box[0], box[3]});
      packing = make_triangular_lattice(region, pc.spacing, origin, material_model(config));
      std::vector<std::size_t> corrected;
      const std::size_t n_surface = apply_surface_mass_correction(packing, region, pc.surface_mass_correction,
                                                                  pc.free_surface_edges, &corrected);
      if (pc.surface_mass_correction > 0.0 && n_surface > 0) {
        std::string rows;
        for (const std::size_t k : corrected) {
          const Vec2 p = region.vertices()[k];
          const Vec2 q = region.vertices()[(k + 1) % region.vertices().size()];
          rows += (rows.empty() ? "" : ", ") + std::string("z = ") + format_number(p.z) + " m for x in [" +
                  format_number(q.x) + ", " + format_number(p.x) + "] m";
        }
        logger.info("free-surface row: " + std::to_string(n_surface) + " particles (" + rows + "), masses x " +
                    format_number(1.0 + pc.surface_mass_correction) + " (surface_mass_correction, docs/DEM.md)");
      } else if (pc.surface_mass_correction > 0.0 && pc.free_surface_edges.empty()) {
        logger.warning("surface_mass_correction not applied: no row of particles lies on a horizontal top edge of the "
                       "region (its top is a vertex, or packing.origin puts no row at z_max)");
      } else if (pc.surface_mass_correction > 0.0) {
        logger.info("surface_mass_correction not applied: no row of particles lies on a side of the patch that is on "
                    "the free surface, horizontal and facing up ([coupling.overlap] free_surface)");
      }
    } else {
      const CalibrationConfig& cc = pc.calibration;
      if (cc.mode == CalibrationMode::automatic) {
        calibration = calibrate_voronoi(pc.seeds, cc.sample_size, config.material, cc.tolerance, cc.sample);
      } else {
        calibration = verify_voronoi(pc.seeds, cc.sample_size, config.material,
                                     {cc.normal_modulus_factor * 4.0 * config.material.mu, cc.shear_ratio}, cc.tolerance,
                                     cc.sample);
      }
      if (!calibration->success) throw Error(calibration->message + " (see docs/DEM.md, Calibration)");
      logger.info("Voronoi link law: " + calibration->message);
      const std::vector<Vec2> seeds = pc.given_seeds.empty() ? make_seeds(region, pc.seeds) : pc.given_seeds;
      packing = make_voronoi_packing(region, seeds, pc.spacing, config.material, calibration->links);
      set_rotational_inertia(packing, pc.rotational_inertia);
    }
  } catch (const ConfigError&) {
    throw;
  } catch (const Error& error) {
    throw Error(config.source_file + ": [" + config.table_prefix + "packing]: " + error.what());
  }
  if (report) {
    std::ostringstream out;
    out << (pc.type == PackingType::voronoi ? "Voronoi packing" : "triangular lattice") << ": "
        << packing.n_particles() << " particles, " << packing.n_links() << " links, spacing "
        << format_number(pc.spacing) << " m, link lengths " << format_number(packing.min_link_length()) << ".."
        << format_number(*std::max_element(packing.length.begin(), packing.length.end())) << " m, area "
        << format_number(packing.total_area()) << " m^2 (region " << format_number(region.area()) << " m^2)";
    report->summary = out.str();
    report->calibration = calibration;
  }
  return packing;
}

BreakingThresholds link_strengths(const DemConfig& config, PackingReport& report) {
  if (!config.macroscopic_strength) return config.breaking;
  const MacroscopicStrength& target = *config.macroscopic_strength;
  const PackingConfig& pc = config.packing;
  require(report.calibration.has_value(), config.source_file + ": " + target.origin +
                                              ": strength = \"macroscopic\" needs the Voronoi packing's link law");
  const double side = target.sample_size * pc.spacing;
  const ConvexRegion square = ConvexRegion::rectangle(0.0, side, 0.0, side);
  const Packing sample = make_voronoi_packing(square, make_seeds(square, pc.seeds), pc.spacing, config.material,
                                              report.calibration->links);
  Logger("dem").info("Mohr-Coulomb links: calibrating to the macroscopic c = " + format_number(target.cohesion) +
                     " Pa, phi = " + format_number(target.friction_angle) + " deg by biaxial tests on a " +
                     format_number(side) + " m square sample (" + std::to_string(sample.n_particles()) +
                     " particles; at most 14 sets of three tests)");
  StrengthCalibration calibration =
      calibrate_mohr_coulomb(sample, config.material, target.cohesion, target.friction_angle, target.tolerance);
  if (!calibration.success) {
    throw Error(config.source_file + ": " + target.origin + ": " + calibration.message +
                " (tolerance " + format_number(target.tolerance) + " on c, 2 deg on phi; docs/DEM.md, Mode II)");
  }
  Logger("dem").info("Mohr-Coulomb links: " + calibration.message);
  report.strength = calibration;
  return calibration.links;
}

double choose_time_step(const TimeConfig& time, const DemTimeStepLimits& limits, const std::string& config_file) {
  constexpr double kStabilityMargin = 0.98;
  const double allowed = kStabilityMargin * limits.stability;
  const double dt = time.time_step ? *time.time_step : time.courant_number * limits.cfl_reference;
  if (dt > allowed) {
    std::ostringstream message;
    message << config_file << ": time step " << format_number(dt) << " s"
            << (time.time_step ? " (time.dt)" : " (time.courant_number x spacing / vp)")
            << " is above the stable limit " << format_number(allowed)
            << " s (0.98 x 2/sqrt(lambda_max) of the links = " << format_number(limits.stability)
            << " s; Courant number " << format_number(dt / limits.cfl_reference)
            << " on the spacing). Use dt <= " << format_number(allowed) << " s or dt = \"auto\".";
    throw Error(message.str());
  }
  return dt;
}

namespace {

// How the links fail, for the log: ", brittle (critical normal strain ...)", ", linear softening (F0 ..., δf ...)".
std::string describe_failure(const BreakingThresholds& breaking) {
  if (breaking.softening() && breaking.peak_force > 0.0) {
    return ", linear softening (peak force F0 = " + format_number(breaking.peak_force) +
           " N/m, final opening δf = " + format_number(breaking.final_opening) + " m)";
  }
  if (breaking.softening()) {
    return ", linear softening (peak force F0 = σt s on each link's section s, σt = " +
           format_number(breaking.tensile_stress) + " Pa; final opening δf = " + format_number(breaking.final_opening) +
           " m; the shear spring damaged with the normal one)";
  }
  if (!breaking.enabled()) return ", unbreakable";
  if (breaking.mohr_coulomb()) {
    return ", brittle Mohr-Coulomb on the link sections (tensile strength " + format_number(breaking.tensile_stress) +
           " Pa, cohesion " + format_number(breaking.cohesion) + " Pa, tan(friction angle) " +
           format_number(breaking.friction_tangent) + ")";
  }
  return ", brittle (critical normal strain " + format_number(breaking.normal_strain) +
         (std::isfinite(breaking.shear_strain) ? ", shear strain " + format_number(breaking.shear_strain)
                                               : std::string()) +
         ")";
}

struct CoupledRun {
  const CouplingConfig* coupling = nullptr;
  std::string config_file, name, url;
};

// The one DEM driver, standalone (`coupled` null) or as participant `coupled->name` of a coupled run: threads,
// denormals flushed, the packing and the model, the time step (its own or the coupler's), the time loop
// (run_time_loop), the result files. Started by mpirun on P > 1 ranks (standalone only), every rank runs it on its
// part of the model (docs/DEM.md, "MPI"); rank 0 logs and writes the files.
RunResult run(const DemConfig& config, const RunOptions& options, const CoupledRun* coupled) {
  const std::string name = coupled ? coupled->name : std::string("dem");
  const Logger logger(name);
  const Communicator& ranks = world();
  if (ranks.rank() > 0) set_thread_log_level(LogLevel::error);  // rank 0 logs for all (their errors stop the run)
#ifdef COSIM_HAVE_OPENMP
  if (options.threads > 0) omp_set_num_threads(options.threads);
#endif
  flush_denormals_to_zero();
  const auto wall_start = std::chrono::steady_clock::now();
  std::unique_ptr<DemParticipant> participant = coupled ? std::make_unique<DemParticipant>(config, coupled->coupling->overlap, &ranks)
                                                        : std::make_unique<DemParticipant>(config, &ranks);
  participant->set_log_name(name);
  participant->report_progress(true);
  logger.info(participant->packing_report().summary);
  const DemModel& model = participant->model();
  RunResult result;
  result.n_particles = model.n_particles_total();
  result.n_links = model.n_links_total();
  {
    std::ostringstream out;
    out << "links: " << (model.link_operator().has_rotations() ? "normal + shear springs with rotations"
                                                              : "central springs")
        << describe_failure(participant->breaking())
        << "; " << model.thread_count() << " thread(s) in the link loop" << (model.decomposed() ? " per rank" : "");
    if (coupled) out << "; " << participant->interface_particles().size() << " particles carry multipliers";
    logger.info(out.str());
  }
  if (model.decomposed()) {
    logger.info(ranks.description() + ", " + std::to_string(ranks.size()) + " ranks, slabs of consecutive particle "
                "rows: " + model.describe_decomposition());
  }
  result.limits = model.time_step_limits();
  if (!coupled) {
    result.time_step = choose_time_step(config.time, result.limits, config.source_file);
    result.n_steps = static_cast<long>(std::ceil(config.time.duration / result.time_step - 1e-9));
    std::ostringstream out;
    out << "time step: dt = " << format_number(result.time_step) << " s (Courant number "
        << format_number(result.time_step / result.limits.cfl_reference) << " on the spacing; stable limit from the links "
        << "2/sqrt(lambda_max) = " << format_number(result.limits.stability) << " s, guaranteed (Gershgorin) "
        << format_number(result.limits.guaranteed) << " s); " << result.n_steps << " steps to t = "
        << format_number(static_cast<double>(result.n_steps) * result.time_step) << " s";
    logger.info(out.str());
    if (options.check_only) return result;
  }

  const std::string program = coupled ? "dem_solver (coupled participant '" + name + "')" : std::string("dem_solver");
  Attributes attributes{{"program", program}, {"configuration", config.text}, {"configuration_file", config.source_file}};
  const bool writes = options.write_files && ranks.rank() == 0;
  if (options.write_files && config.snapshots.every > 0) {  // rank 0 writes, every rank takes part
    participant->set_snapshots(options.output_directory, attributes, config.snapshots.every, writes);
  }
  const auto loop_start = std::chrono::steady_clock::now();
  if (coupled) {
    const auto loop = runtime::connect_and_run(*coupled->coupling, coupled->config_file, name, coupled->url,
                                                *participant, options.output_directory, &ranks);
    result.time_step = loop.time_step;
    result.n_steps = static_cast<long>(loop.last_level);
  } else {
    participant->set_time_step(result.time_step);
    runtime::run_time_loop(*participant, nullptr, result.n_steps, 0, result.time_step);
  }
  const auto end = std::chrono::steady_clock::now();
  result.step_seconds = std::chrono::duration<double>(end - loop_start).count();
  result.wall_seconds = std::chrono::duration<double>(end - wall_start).count();
  result.seismograms = participant->gathered_seismograms();  // on rank 0 (collective)
  result.energy = participant->energy_series();
  result.break_events = participant->model().gathered_break_events();
  {
    std::ostringstream out;
    out << result.n_steps << " steps in " << format_number(result.step_seconds) << " s ("
        << format_number(1e9 * result.step_seconds / static_cast<double>(std::max<long>(1, result.n_steps)) /
                         static_cast<double>(std::max<std::size_t>(1, result.n_links)))
        << " ns per link per step); " << participant->model().n_broken() << " broken link(s)";
    logger.info(out.str());
  }

  if (writes) {
    attributes["time_step_s"] = format_number(result.time_step);
    write_seismograms(options.output_directory, result.seismograms, attributes);
    write_time_series(options.output_directory, "energy", result.energy, attributes);
    write_broken_links(options.output_directory, result.break_events, attributes);
    logger.info("wrote " + options.output_directory + "/seismograms.h5, receivers/*.csv, energy.h5/.csv, " +
                "broken_links.h5/.csv" +
                (participant->n_snapshots() > 0
                     ? ", snapshots.h5 + snapshots.xdmf (" + std::to_string(participant->n_snapshots()) + ")"
                     : ""));
  }
  return result;
}

}  // namespace

RunResult run_dem(const DemConfig& config, const RunOptions& options) { return run(config, options, nullptr); }

RunResult run_dem_participant(const std::string& config_file, const std::string& name, const std::string& url,
                              const RunOptions& options) {
  const auto document = ConfigDocument::parse_file(config_file);
  const CouplingConfig coupling = parse_coupling(document->root().table("coupling"), *document);
  const DemConfig config = parse_dem_section(*document, name);
  const CoupledRun coupled{&coupling, config_file, name, url};
  return run(config, options, &coupled);
}

}  // namespace cosim::dem
