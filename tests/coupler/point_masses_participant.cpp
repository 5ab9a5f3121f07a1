// point_masses_participant: the test double of tests/coupler/point_masses.hpp as a process, so that `coupler
// run` can be tested against a participant that is not a solver of this project (and made to crash or freeze).
//
//   point_masses_participant CONFIG --participant masses --connect URL [--crash-at LEVEL] [--freeze-at LEVEL]
//                            [--envelope-version N | --malformed-hello]
//
// --envelope-version and --malformed-hello replace the Hello by a message of another schema version or by bytes
// that are not MessagePack, then wait (5 s at most) for the coupler's answer and exit 1: the coupler must
// refuse them with a message naming this participant.
// Its section [NAME] of the coupled configuration: mass (kg/m), and points on a segment:
//   x0, z0, x1, z1 (m), n_points.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>

#include "cosim/common/config.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/transport.hpp"
#include "point_masses.hpp"

namespace {

// Sends a Hello with its envelope's schema version patched to `envelope_version` (>= 0), or 0xc1 bytes (never
// valid MessagePack), and reports what the coupler answers.
void send_bad_hello(cosim::transport::Endpoint& endpoint, const std::string& name, const std::string& config_hash,
                    int envelope_version) {
  cosim::Bytes bytes{0xc1, 0xc1, 0xc1, 0xc1};
  if (envelope_version >= 0) {
    cosim::protocol::Hello hello;
    hello.participant = name;
    hello.role = cosim::protocol::Role::point_owner;
    hello.config_hash = config_hash;
    bytes = cosim::protocol::encode(hello);
    // The envelope is [ "cosim", version, tag, body ]: 0x94, fixstr 0xa5 "cosim", then the version as a positive
    // fixint at offset 7.
    constexpr std::size_t version_offset = 7;
    if (bytes.size() <= version_offset || bytes[0] != 0x94 || bytes[1] != 0xa5 ||
        bytes[version_offset] != cosim::protocol::kSchemaVersion) {
      throw cosim::Error("the envelope's layout is not the expected one: cannot patch its version");
    }
    bytes[version_offset] = static_cast<std::uint8_t>(envelope_version);
  }
  endpoint.send("coupler", bytes);
  try {
    const cosim::Bytes answer = endpoint.receive_from("coupler", std::chrono::milliseconds(5000));
    std::fprintf(stderr, "point_masses_participant: the coupler answered a %s\n",
                 cosim::protocol::to_string(cosim::protocol::type_of(cosim::protocol::decode(answer))).c_str());
  } catch (const std::exception& error) {
    std::fprintf(stderr, "point_masses_participant: no answer from the coupler: %s\n", error.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  try {
    CLI::App app{"Point masses glued to the coupled interface: a stand-in participant for the coupler's tests."};
    std::string config_file, name, url;
    long crash_at = -1, freeze_at = -1;
    app.add_option("CONFIG", config_file, "coupled configuration")->required();
    app.add_option("--participant", name, "participant name (its section [NAME])")->required();
    app.add_option("--connect", url, "coupler URL")->required();
    app.add_option("--crash-at", crash_at, "abort() after this time level");
    app.add_option("--freeze-at", freeze_at, "stop itself (SIGSTOP) after this time level");
    int envelope_version = -1;
    bool malformed_hello = false;
    app.add_option("--envelope-version", envelope_version, "send a Hello whose envelope declares this schema version")
        ->check(CLI::Range(0, 127));
    app.add_flag("--malformed-hello", malformed_hello, "send bytes that are not a message instead of the Hello");
    CLI11_PARSE(app, argc, argv);
    const auto document = cosim::ConfigDocument::parse_file(config_file);
    cosim::ConfigTable root = document->root();
    const cosim::CouplingConfig coupling = cosim::parse_coupling(root.table("coupling"), *document);
    cosim::ConfigTable section = root.table(name);
    const double mass = section.number("mass", cosim::Range::positive(), "kg/m");
    const double x0 = section.number("x0", cosim::Range::any(), "m");
    const double z0 = section.number("z0", cosim::Range::any(), "m");
    const double x1 = section.number("x1", cosim::Range::any(), "m");
    const double z1 = section.number("z1", cosim::Range::any(), "m");
    const auto n = section.integer("n_points", 1, 100000);
    section.finish();
    std::vector<double> x, z;
    for (std::int64_t i = 0; i < n; ++i) {
      const double s = n > 1 ? static_cast<double>(i) / static_cast<double>(n - 1) : 0.0;
      x.push_back(x0 + s * (x1 - x0));
      z.push_back(z0 + s * (z1 - z0));
    }
    cosim::testing::PointMasses masses(x, z, mass);
    masses.crash_at_level = crash_at;
    masses.freeze_at_level = freeze_at;
    auto endpoint = cosim::transport::make_connected_endpoint(url, name, "coupler",
                                                              cosim::participant_endpoint_options(coupling, name));
    if (envelope_version >= 0 || malformed_hello) {
      send_bad_hello(*endpoint, name, coupling.config_hash, envelope_version);
      return 1;
    }
    cosim::runtime::ParticipantOptions options;
    options.name = name;
    options.config_hash = coupling.config_hash;
    options.setup_timeout = coupling.setup_timeout;
    options.step_timeout = coupling.step_timeout;
    cosim::runtime::run_coupled_participant(*endpoint, masses, options);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "point_masses_participant: error: %s\n", error.what());
    return 1;
  }
  return 0;
}
