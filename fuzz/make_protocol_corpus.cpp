// Writes one valid encoded message of each type (and a few variants) into DIR: the seed corpus of
// fuzz_protocol.cpp.
//
//   make_protocol_corpus DIR

#include <cstdio>
#include <fstream>
#include <string>

#include "cosim/runtime/protocol.hpp"

using namespace cosim::protocol;

namespace {

int written = 0;

void write(const std::string& directory, const std::string& name, const Message& message) {
  const cosim::Bytes bytes = encode(message);
  std::ofstream out(directory + "/" + name + ".msgpack", std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  ++written;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_protocol_corpus DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  try {
    Hello hello;
    hello.participant = "dem";
    hello.role = Role::point_owner;
    hello.config_hash = "0123456789abcdef";
    hello.process_id = 4242;
    write(dir, "hello", hello);
    hello.participant = "sem-2.a_b";
    hello.role = Role::point_receiver;
    write(dir, "hello_receiver", hello);

    InterfacePoints points;
    points.x_m = {300.0, 302.5, 305.0};
    points.z_m = {0.0, -2.5, -5.0};
    write(dir, "interface_points", points);

    InterfaceOperator h;
    h.n_rows = 4;
    h.rows = {0, 1, 2, 3, 0, 2};
    h.cols = {0, 1, 2, 3, 2, 0};
    h.values = {1e-6, 1e-6, 2e-6, 2e-6, 5e-7, 5e-7};
    h.stable_dt_s = 3.2e-4;
    write(dir, "interface_operator", h);
    h.density_kg_per_m3 = {2200.0, 2200.0};
    h.lambda_Pa = {7.52e9, 7.52e9};
    h.mu_Pa = {7.52e9, 7.52e9};
    h.material_origin = "run.toml:40:1 [sem.material]";
    write(dir, "interface_operator_material", h);

    CoverageQuery query;
    query.x_m = {400.0, 402.5};
    query.z_m = {-200.0, -200.0};
    write(dir, "coverage_query", query);
    write(dir, "coverage_query_empty", CoverageQuery{});
    write(dir, "coverage", Coverage{{1, 0}});

    RunSettings settings;
    settings.time_step_s = 3.1e-4;
    settings.n_steps = 4800;
    settings.energy_every = 10;
    write(dir, "run_settings", settings);
    settings.start_level = 1200;
    write(dir, "run_settings_restart", settings);

    FreeAcceleration g;
    g.level = 17;
    g.time_s = 17 * 3.1e-4;
    g.values = {0.5, -0.25, 1e-12, -3.0};
    write(dir, "free_acceleration", g);
    g.level = 0;
    g.values.assign(64, 1.0);
    write(dir, "free_acceleration_64", g);

    Multipliers lambda;
    lambda.level = 17;
    lambda.time_s = g.time_s;
    lambda.values = {1e3, -2e3, 0.0, 4.5};
    write(dir, "multipliers", lambda);

    EnergyReport report;
    report.level = 20;
    report.time_s = 20 * 3.1e-4;
    report.energies_J_per_m = {{"kinetic", 1.5}, {"strain", 0.75}, {"source_work", 2.5}, {"multiplier_work", 0.0}};
    report.interface_displacement_m = {1e-7, -2e-7, 3e-7, 0.0};
    write(dir, "energy_report", report);
    report.interface_displacement_m.clear();
    write(dir, "energy_report_no_displacement", report);

    Abort abort_message;
    abort_message.reason = "participant 'dem' failed: NaN at step 12";
    write(dir, "abort", abort_message);
    write(dir, "goodbye", Goodbye{});
    write(dir, "checkpoint", Checkpoint{300, false});
    write(dir, "checkpoint_stop", Checkpoint{301, true});
    write(dir, "checkpoint_written", CheckpointWritten{300});
  } catch (const std::exception& error) {
    std::fprintf(stderr, "make_protocol_corpus: %s\n", error.what());
    return 1;
  }
  std::printf("%d messages written to %s\n", written, dir.c_str());
  return 0;
}
