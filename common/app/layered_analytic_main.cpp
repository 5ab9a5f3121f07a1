// layered_analytic: writes the semi-analytic seismograms of a layer over a half-space for the receivers of a
// configuration.
//
// The problem (issue 16): a vertical line force f = -F(t) e_z at a surface point of an elastic layer (thickness H)
// welded to an elastic half-space, plane strain; F is the configuration's Ricker. The displacement at each receiver
// (at the surface, in the layer or below it) is evaluated by frequency–wavenumber integration
// (common/src/layered_analytic.cpp) and written in the solvers' format (seismograms.h5 and receivers/NAME.csv), so
// a run of the SEM on the same file can be compared with it.
//
//   build/bin/layered_analytic CONFIG --output results/layered_analytic
//
// Reads [material] as the SEM does (material_model.hpp): the background is the half-space and exactly one
// [[material.regions]] layer with zmin = -H and zmax >= 0 (or no zmax) is the layer; a [material] without regions
// is a homogeneous half-space (then buried receivers are allowed too, which lamb_analytic does not do). Reads
// [source] (a vertical force on the surface), [time] (duration, and dt when it is a number) and [[receivers]]
// (z <= 0); other tables of the file belong to the solvers and are not read here.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "analytic_app.hpp"
#include "cosim/common/layered_analytic.hpp"
#include "cosim/common/material_model.hpp"

namespace {

cosim::analytic::ElasticHalfSpace to_half_space(const cosim::Material& material) {
  return {material.density, material.p_wave_speed, material.s_wave_speed};
}

/// The configuration's medium as a layer over a half-space, or an error saying what the solution covers.
cosim::analytic::LayerOverHalfSpace layer_over_half_space(const cosim::MaterialModel& model,
                                                          const std::string& config_file) {
  if (model.has_grid()) {
    throw cosim::Error(model.grid_source().origin + ": the layered analytic solution is for one horizontal layer on "
                       "top of the [material] half-space, not a gridded medium");
  }
  const auto half_space = to_half_space(model.background());
  if (model.is_homogeneous()) return {1000.0, half_space, half_space};  // any H: the interface is fictitious
  const auto refuse = [&](const std::string& why) {
    return cosim::Error(config_file + ": the layered analytic solution is for one horizontal layer on top of the "
                        "[material] half-space (one [[material.regions]] with zmin = -H < 0 and zmax >= 0 or no "
                        "zmax); " + why);
  };
  if (model.regions().size() != 1)
    throw refuse("the file has " + std::to_string(model.regions().size()) + " regions");
  const cosim::MaterialRegion& region = model.regions().front();
  if (region.is_physical_surface()) throw refuse(region.origin + " is a Gmsh physical surface, not a layer");
  if (!region.polygon.empty()) throw refuse(region.origin + " is a polygon, not a layer");
  if (!region.zmin || !(*region.zmin < 0.0))
    throw refuse(region.origin + " (" + region.describe() + ") has no finite bottom zmin < 0");
  if (region.zmax && *region.zmax < 0.0)
    throw refuse(region.origin + " (" + region.describe() + ") does not reach the free surface z = 0");
  return {-*region.zmin, to_half_space(region.material), half_space};
}

}  // namespace

int main(int argc, char** argv) {
  try {
    CLI::App app{
        "Semi-analytic 2-D solution of a layer over a half-space (vertical line force on the free surface, plane\n"
        "strain, frequency-wavenumber integration) for the receivers of CONFIG, convolved with its Ricker source.\n"
        "Writes DIR/seismograms.h5 and DIR/receivers/NAME.csv (t,ux,uz in s and m, z up)."};
    cosim::analytic_app::Options options;
    options.output_directory = "results/layered_analytic";
    cosim::analytic_app::add_options(app, options, "[material] with its layer, [source], [time], [[receivers]]");
    CLI11_PARSE(app, argc, argv);
    if (options.quiet) cosim::set_log_level(cosim::LogLevel::warning);

    const cosim::Logger logger("layered_analytic");
    const auto problem = cosim::analytic_app::read_problem(options);
    const cosim::MaterialModel& model = problem.materials;
    const cosim::analytic::LayerOverHalfSpace medium = layer_over_half_space(model, options.config_file);

    std::vector<cosim::analytic::LayeredReceiver> points;
    for (const cosim::Receiver& receiver : problem.receivers) {
      if (receiver.z > 1e-9) {
        throw cosim::Error(options.config_file + ": receiver '" + receiver.name + "' is at z = " +
                           cosim::format_number(receiver.z) + " m, above the free surface z = 0");
      }
      const double offset = receiver.x - problem.source.x;
      if (std::abs(offset) < 1e-9 && std::abs(receiver.z) < 1e-9) {
        throw cosim::Error(options.config_file + ": receiver '" + receiver.name +
                           "' is at the source; the line-force solution is singular there");
      }
      points.push_back({offset, std::min(receiver.z, 0.0)});
    }
    logger.info("layer H = " + cosim::format_number(medium.thickness) + " m (rho " +
                cosim::format_number(medium.layer.density) + " kg/m^3, vp " +
                cosim::format_number(medium.layer.p_wave_speed) + ", vs " +
                cosim::format_number(medium.layer.s_wave_speed) + " m/s) over rho " +
                cosim::format_number(medium.half_space.density) + ", vp " +
                cosim::format_number(medium.half_space.p_wave_speed) + ", vs " +
                cosim::format_number(medium.half_space.s_wave_speed) + (model.is_homogeneous() ? " (homogeneous)" : ""));
    const auto start = std::chrono::steady_clock::now();
    auto solutions = cosim::analytic::layered_displacements(medium, problem.source.time_function, points, problem.times);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    logger.info(std::to_string(points.size()) + " receivers x " + std::to_string(problem.times.size()) +
                " samples in " + cosim::format_number(seconds) + " s");
    std::vector<std::pair<std::vector<double>, std::vector<double>>> displacements;
    for (auto& solution : solutions) displacements.emplace_back(std::move(solution.ux), std::move(solution.uz));
    cosim::analytic_app::write_results(options, problem, std::move(displacements),
                                       "layered_analytic (frequency-wavenumber)");
    logger.info("wrote " + options.output_directory + "/seismograms.h5 and " + options.output_directory +
                "/receivers/*.csv");
  } catch (const std::exception& error) {
    std::fprintf(stderr, "layered_analytic: error: %s\n", error.what());
    return 1;
  }
  return 0;
}
