// lamb_analytic: writes the exact surface seismograms of Lamb's problem for the receivers of a configuration.
//
// Lamb's problem (DESIGN §4): a vertical line force f = -F(t) e_z at a surface point of an elastic
// half-space z < 0, plane strain; F is the configuration's Ricker. The displacement at each surface receiver
// is evaluated by the Cagniard–de Hoop solution (common/src/lamb_analytic.cpp) and written in the same
// format as the solvers' output (seismograms.h5 and receivers/NAME.csv), so any run can be compared.
//
//   build/bin/lamb_analytic configs/lamb_sem.toml --output results/analytic
//
// Reads [material], [source], [time] (duration, and dt when it is a number) and [[receivers]]; other tables
// of the file belong to the solvers and are not read here.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "analytic_app.hpp"
#include "cosim/common/lamb_analytic.hpp"

int main(int argc, char** argv) {
  try {
    CLI::App app{
        "Exact 2-D Lamb solution (vertical line force on the surface of an elastic half-space, plane strain)\n"
        "for the surface receivers of CONFIG, convolved with its Ricker source. Writes DIR/seismograms.h5 and\n"
        "DIR/receivers/NAME.csv (t,ux,uz in s and m, z up)."};
    cosim::analytic_app::Options options;
    options.output_directory = "results/analytic";
    cosim::analytic_app::add_options(app, options, "[material], [source], [time], [[receivers]]");
    CLI11_PARSE(app, argc, argv);
    if (options.quiet) cosim::set_log_level(cosim::LogLevel::warning);

    const cosim::Logger logger("lamb_analytic");
    const auto problem = cosim::analytic_app::read_problem(options);
    if (problem.materials.has_grid()) {
      throw cosim::Error(problem.materials.grid_source().origin + ": Lamb's solution is for a homogeneous half-space, "
                         "not a gridded medium");
    }
    if (!problem.materials.is_homogeneous()) {
      throw cosim::Error(problem.materials.regions().front().origin + ": Lamb's solution is for a homogeneous "
                         "half-space; for one layer over the [material] half-space use layered_analytic");
    }
    const cosim::Material& material = problem.materials.background();
    const cosim::analytic::ElasticHalfSpace half_space{material.density, material.p_wave_speed, material.s_wave_speed};
    std::vector<std::pair<std::vector<double>, std::vector<double>>> displacements;
    for (const cosim::Receiver& receiver : problem.receivers) {
      if (std::abs(receiver.z) > 1e-9) {
        throw cosim::Error(options.config_file + ": receiver '" + receiver.name +
                           "' is at z = " + cosim::format_number(receiver.z) +
                           " m; the analytic solution is implemented for surface receivers (z = 0) only "
                           "(layered_analytic evaluates buried receivers too)");
      }
      const double offset = receiver.x - problem.source.x;
      if (std::abs(offset) < 1e-9) {
        throw cosim::Error(options.config_file + ": receiver '" + receiver.name +
                           "' is at the source; the line-force solution is singular there");
      }
      auto displacement =
          cosim::analytic::lamb_surface_displacement(half_space, problem.source.time_function, offset, problem.times);
      displacements.emplace_back(std::move(displacement.ux), std::move(displacement.uz));
      logger.info("receiver " + receiver.name + " at x = " + cosim::format_number(receiver.x) + " m: done");
    }
    cosim::analytic_app::write_results(options, problem, std::move(displacements), "lamb_analytic (Cagniard-de Hoop)");
    logger.info("wrote " + options.output_directory + "/seismograms.h5 and " + options.output_directory +
                "/receivers/*.csv");
  } catch (const std::exception& error) {
    std::fprintf(stderr, "lamb_analytic: error: %s\n", error.what());
    return 1;
  }
  return 0;
}
