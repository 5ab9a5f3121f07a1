#include "cosim/dem/dem_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#ifdef COSIM_HAVE_OPENMP
#include <omp.h>
#endif

#include "cosim/common/config.hpp"
#include "cosim/common/log.hpp"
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
      packing = make_triangular_lattice(region, pc.spacing, origin, config.material);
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
    throw Error(config.source_file + ": [packing]: " + error.what());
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

RunResult run_dem(const DemConfig& config, const RunOptions& options) {
  const Logger logger("dem");
#ifdef COSIM_HAVE_OPENMP
  if (options.threads > 0) omp_set_num_threads(options.threads);
#endif
  flush_denormals_to_zero();
  const auto wall_start = std::chrono::steady_clock::now();
  PackingReport report;
  Packing packing = build_packing(config, &report);
  logger.info(report.summary);
  DemModel model(std::move(packing), config.material, config.breaking, config.source, config.receivers,
                 config.source_file);
  RunResult result;
  result.n_particles = model.packing().n_particles();
  result.n_links = model.packing().n_links();
  {
    std::ostringstream out;
    out << "links: " << (model.link_operator().has_rotations() ? "normal + shear springs with rotations"
                                                              : "central springs")
        << (config.breaking.enabled() ? ", brittle (critical normal strain " + format_number(config.breaking.normal_strain) +
                                            (std::isfinite(config.breaking.shear_strain)
                                                 ? ", shear strain " + format_number(config.breaking.shear_strain)
                                                 : std::string()) +
                                            ")"
                                      : ", unbreakable")
        << "; " << model.thread_count() << " thread(s) in the link loop";
    logger.info(out.str());
  }
  result.limits = model.time_step_limits();
  result.time_step = choose_time_step(config.time, result.limits, config.source_file);
  const double dt = result.time_step;
  result.n_steps = static_cast<long>(std::ceil(config.time.duration / dt - 1e-9));
  {
    std::ostringstream out;
    out << "time step: dt = " << format_number(dt) << " s (Courant number "
        << format_number(dt / result.limits.cfl_reference) << " on the spacing; stable limit from the links "
        << "2/sqrt(lambda_max) = " << format_number(result.limits.stability) << " s, guaranteed (Gershgorin) "
        << format_number(result.limits.guaranteed) << " s); " << result.n_steps << " steps to t = "
        << format_number(static_cast<double>(result.n_steps) * dt) << " s";
    logger.info(out.str());
  }
  if (options.check_only) return result;

  model.set_time_step(dt);
  const Attributes attributes{{"program", "dem_solver"},
                              {"configuration", config.text},
                              {"configuration_file", config.source_file},
                              {"time_step_s", format_number(dt)}};
  std::unique_ptr<SnapshotWriter> snapshots;
  if (options.write_files && config.snapshots.every > 0) {
    snapshots = std::make_unique<SnapshotWriter>(options.output_directory, model.packing(), attributes);
  }
  auto write_snapshot = [&]() {
    if (snapshots) {
      snapshots->write(model.step_index(), model.time(), model.integrator().displacement(),
                       model.integrator().velocity(), model.link_operator().state());
    }
  };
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
    const DemEnergy e = model.energy();
    result.energy.append({model.time(), e.kinetic, e.strain, e.released, e.source_work, e.balance(),
                          static_cast<double>(model.n_broken())});
    max_source_work = std::max(max_source_work, std::abs(e.source_work));
    model.check_state(10.0 * std::max(initial_energy, max_source_work) + 1e-300);
  };

  record_receivers();
  record_energy();
  write_snapshot();
  ProgressReporter progress(logger, result.n_steps, config.output.progress_interval);
  const auto loop_start = std::chrono::steady_clock::now();
  for (long n = 1; n <= result.n_steps; ++n) {
    model.step();
    if (n % config.output.seismogram_every == 0) record_receivers();
    if (n % config.output.energy_every == 0 || n == result.n_steps) record_energy();
    if (snapshots && (n % config.snapshots.every == 0 || n == result.n_steps)) write_snapshot();
    progress.update(n, model.time());
  }
  progress.finish(result.n_steps, model.time());
  const auto end = std::chrono::steady_clock::now();
  result.step_seconds = std::chrono::duration<double>(end - loop_start).count();
  result.wall_seconds = std::chrono::duration<double>(end - wall_start).count();
  result.break_events = model.break_events();
  {
    std::ostringstream out;
    out << result.n_steps << " steps in " << format_number(result.step_seconds) << " s ("
        << format_number(1e9 * result.step_seconds / static_cast<double>(std::max<long>(1, result.n_steps)) /
                         static_cast<double>(std::max<std::size_t>(1, result.n_links)))
        << " ns per link per step); " << model.n_broken() << " broken link(s)";
    logger.info(out.str());
  }

  if (options.write_files) {
    write_seismograms(options.output_directory, result.seismograms, attributes);
    write_time_series(options.output_directory, "energy", result.energy, attributes);
    write_broken_links(options.output_directory, result.break_events, attributes);
    logger.info("wrote " + options.output_directory + "/seismograms.h5, receivers/*.csv, energy.h5/.csv, " +
                "broken_links.h5/.csv" + (snapshots ? ", snapshots.h5 + snapshots.xdmf" : ""));
  }
  return result;
}

}  // namespace cosim::dem
