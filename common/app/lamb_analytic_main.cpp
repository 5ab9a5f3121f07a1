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
#include <iostream>

#include "cosim/common/config.hpp"
#include "cosim/common/lamb_analytic.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/output.hpp"
#include "cosim/common/problem_config.hpp"

int main(int argc, char** argv) {
  try {
    CLI::App app{
        "Exact 2-D Lamb solution (vertical line force on the surface of an elastic half-space, plane strain)\n"
        "for the surface receivers of CONFIG, convolved with its Ricker source. Writes DIR/seismograms.h5 and\n"
        "DIR/receivers/NAME.csv (t,ux,uz in s and m, z up)."};
    std::string config_file;
    std::string output_directory = "results/analytic";
    double sample_interval = 0.0;
    app.add_option("CONFIG", config_file, "TOML configuration (reads [material], [source], [time], [[receivers]])")
        ->required();
    app.add_option("-o,--output", output_directory, "output directory (created if needed)")->capture_default_str();
    app.add_option("--sample-interval", sample_interval,
                   "sampling interval in s (default: the configuration's dt if it is a number, else 1e-4 s)")
        ->check(CLI::PositiveNumber);
    bool quiet = false;
    app.add_flag("-q,--quiet", quiet, "print warnings and errors only");
    CLI11_PARSE(app, argc, argv);
    if (quiet) cosim::set_log_level(cosim::LogLevel::warning);

    const cosim::Logger logger("lamb_analytic");
    auto document = cosim::ConfigDocument::parse_file(config_file);
    cosim::ConfigTable root = document->root();
    const cosim::Material material = cosim::parse_material(root.table("material"));
    const cosim::PointSource source = cosim::parse_source(root.table("source"));
    const cosim::TimeConfig time = cosim::parse_time(root.table("time"));
    const std::vector<cosim::Receiver> receivers = cosim::parse_receivers(root.table_array("receivers", true));

    if (source.is_moment_source()) {
      throw root.error("source", "the analytic solution is for a vertical point force on the surface (mechanism = "
                                 "\"force\"), not mechanism = \"" + cosim::to_string(source.mechanism) + "\"");
    }
    if (std::abs(source.z) > 1e-9 || std::abs(source.direction[0]) > 1e-12) {
      throw root.error("source",
                       "the analytic solution is for a vertical force on the surface (z = 0, "
                       "direction = [0, ±1])");
    }
    const double dt = sample_interval > 0.0 ? sample_interval : time.time_step.value_or(1e-4);
    const auto n_samples = static_cast<std::size_t>(std::floor(time.duration / dt + 1e-9)) + 1;
    std::vector<double> times(n_samples);
    for (std::size_t i = 0; i < n_samples; ++i) times[i] = static_cast<double>(i) * dt;

    // The solution is for f = -F e_z; a force along +e_z flips the sign of the response.
    const double orientation = -source.direction[1];
    const cosim::analytic::ElasticHalfSpace half_space{material.density, material.p_wave_speed, material.s_wave_speed};
    std::vector<cosim::Seismogram> seismograms;
    for (const cosim::Receiver& receiver : receivers) {
      if (std::abs(receiver.z) > 1e-9) {
        throw cosim::Error(config_file + ": receiver '" + receiver.name +
                           "' is at z = " + cosim::format_number(receiver.z) +
                           " m; the analytic solution is implemented for surface receivers (z = 0) only");
      }
      const double offset = receiver.x - source.x;
      if (std::abs(offset) < 1e-9) {
        throw cosim::Error(config_file + ": receiver '" + receiver.name +
                           "' is at the source; the line-force solution is singular there");
      }
      const auto displacement =
          cosim::analytic::lamb_surface_displacement(half_space, source.time_function, offset, times);
      cosim::Seismogram seismogram{receiver.name, receiver.x, receiver.z, times, displacement.ux, displacement.uz};
      for (double& value : seismogram.ux) value *= orientation;
      for (double& value : seismogram.uz) value *= orientation;
      seismograms.push_back(std::move(seismogram));
      logger.info("receiver " + receiver.name + " at x = " + cosim::format_number(receiver.x) + " m: done");
    }
    cosim::write_seismograms(output_directory, seismograms,
                             {{"program", "lamb_analytic (Cagniard-de Hoop)"}, {"configuration", document->text()}});
    logger.info("wrote " + output_directory + "/seismograms.h5 and " + output_directory + "/receivers/*.csv");
  } catch (const std::exception& error) {
    std::fprintf(stderr, "lamb_analytic: error: %s\n", error.what());
    return 1;
  }
  return 0;
}
