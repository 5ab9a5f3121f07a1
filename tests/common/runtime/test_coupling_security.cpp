// [coupling] heartbeats and [coupling.security] (CurveZMQ keys): strict parsing, key files as `coupler keygen`
// writes them, and the endpoint options every process builds from them; a missing, malformed or exposed key
// file is a configuration error naming the file, the configuration key and the fix.
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/runtime/curve_keys.hpp"
#include "cosim/runtime/transport.hpp"

namespace {

namespace fs = std::filesystem;

// A fresh directory for this test case under the build tree.
std::string scratch(const std::string& name) {
  const fs::path directory = fs::path(COSIM_BINARY_DIR) / "test_coupling_security" / name;
  fs::remove_all(directory);
  fs::create_directories(directory);
  return directory.string();
}

// A configuration with `extra` inside [coupling] (before its sub-tables) and `tables` after them, written to
// DIR/run.toml: key paths are resolved against DIR.
std::string coupling_text(const std::string& extra, const std::string& tables = "") {
  return "[coupling]\nduration = 1.0\ndt = \"auto\"\n" + extra +
         "\n[coupling.overlap]\nxmin = 0.0\nxmax = 1.0\nzmin = -1.0\nzmax = 0.0\nwidth = 0.1\n"
         "[coupling.participants]\npoint_owner = \"dem\"\nsem = \"x\"\ndem = \"y\"\n" +
         tables;
}

cosim::CouplingConfig parse_in(const std::string& directory, const std::string& text) {
  const std::string file = directory + "/run.toml";
  std::ofstream(file) << text;
  const auto document = cosim::ConfigDocument::parse_file(file);
  return cosim::parse_coupling(document->root().table("coupling"), *document);
}

std::string error_of(const std::function<void()>& action) {
  try {
    action();
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

const char* const kCurve = R"(
[coupling.security]
mode = "curve"
coupler_public_key = "keys/coupler.public"
coupler_secret_key = "keys/coupler.secret"
participant_secret_key = "keys/{name}.secret"
authorized_keys = "keys"
)";

std::string first_key_line(const std::string& file) {
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line[0] != '#') return line;
  }
  return "";
}

}  // namespace

TEST_CASE("heartbeats: defaults, configured values, and the checks", "[unit][config][transport]") {
  const std::string directory = scratch("heartbeat");
  const auto defaults = parse_in(directory, coupling_text(""));
  CHECK(defaults.heartbeat_interval.count() == 200);
  CHECK(defaults.heartbeat_timeout.count() == 800);
  CHECK(defaults.security.mode == cosim::SecurityMode::none);
  const auto configured = parse_in(directory, coupling_text("heartbeat_interval = 0.5\nheartbeat_timeout = 3.0\n"));
  CHECK(configured.heartbeat_interval.count() == 500);
  CHECK(configured.heartbeat_timeout.count() == 3000);
  for (const auto& options :
       {cosim::coupler_endpoint_options(configured), cosim::participant_endpoint_options(configured, "sem")}) {
    CHECK(options.heartbeat_interval.count() == 500);
    CHECK(options.heartbeat_timeout.count() == 3000);
    CHECK_FALSE(options.curve.enabled);
    CHECK_FALSE(options.allow_remote);
  }
  CHECK_THAT(
      error_of([&] { parse_in(directory, coupling_text("heartbeat_interval = 1.0\nheartbeat_timeout = 1.0\n")); }),
      Catch::Contains("run.toml:5:") &&
          Catch::Contains("heartbeat_timeout = 1 s must exceed heartbeat_interval = 1 s"));
  CHECK_THAT(error_of([&] { parse_in(directory, coupling_text("heartbeat_interval = 0.0\n")); }),
             Catch::Contains("key 'coupling.heartbeat_interval' = 0"));
  CHECK_THAT(error_of([&] { parse_in(directory, coupling_text("heartbeat_timeout = \"1 s\"\n")); }),
             Catch::Contains("coupling.heartbeat_timeout"));
}

TEST_CASE("security: [coupling.security] is parsed strictly", "[unit][config][transport]") {
  const std::string directory = scratch("strict");
  CHECK_THAT(error_of([&] { parse_in(directory, coupling_text("", "[coupling.security]\nmode = \"tls\"\n")); }),
             Catch::Contains("coupling.security.mode") && Catch::Contains("curve"));
  CHECK_THAT(error_of([&] {
               parse_in(directory, coupling_text("", "[coupling.security]\ncoupler_secret_key = \"keys/c.secret\"\n"));
             }),
             Catch::Contains("coupler_secret_key") && Catch::Contains("only used with mode = \"curve\""));
  CHECK_THAT(error_of([&] { parse_in(directory, coupling_text("", "[coupling.security]\nmode = \"curve\"\n")); }),
             Catch::Contains("missing required key 'coupling.security.coupler_public_key'"));
  CHECK_THAT(
      error_of([&] { parse_in(directory, coupling_text("", std::string(kCurve) + "authorised_keys = \"k\"\n")); }),
      Catch::Contains("authorised_keys"));
  CHECK_THAT(error_of([&] {
               parse_in(directory, coupling_text("", std::string(kCurve) + "allow_remote_without_curve = true\n"));
             }),
             Catch::Contains("only meaningful with mode = \"none\""));
  const auto allowed =
      parse_in(directory, coupling_text("", "[coupling.security]\nallow_remote_without_curve = true\n"));
  CHECK(cosim::coupler_endpoint_options(allowed).allow_remote);
  // Paths are taken from the configuration file's directory.
  const auto curve = parse_in(directory, coupling_text("", kCurve));
  CHECK(curve.security.mode == cosim::SecurityMode::curve);
  CHECK(curve.security.coupler_secret_key == directory + "/keys/coupler.secret");
  CHECK(curve.security.participant_secret_key == directory + "/keys/{name}.secret");
  CHECK(curve.security.authorized_keys == directory + "/keys");
}

TEST_CASE("security: keygen writes the key pairs, each process loads the keys it needs", "[unit][config][transport]") {
  const std::string directory = scratch("keygen");
  const auto files = cosim::write_curve_keys(directory + "/keys", {"sem", "dem"});
  REQUIRE(files.size() == 6);
  struct stat status {};
  REQUIRE(::stat((directory + "/keys/dem.secret").c_str(), &status) == 0);
  CHECK((status.st_mode & 0777) == 0600);
  REQUIRE(::stat((directory + "/keys/dem.public").c_str(), &status) == 0);
  CHECK((status.st_mode & 0777) == 0644);
  CHECK_THAT(error_of([&] { cosim::write_curve_keys(directory + "/keys", {"sem"}); }),
             Catch::Contains("exists already: keygen never overwrites keys"));
  CHECK_THAT(error_of([&] {
               cosim::write_curve_keys(directory + "/other", {"sem", "sem"});
             }),
             Catch::Contains("twice"));

  const auto coupling = parse_in(directory, coupling_text("", kCurve));
  const auto coupler = cosim::coupler_endpoint_options(coupling);
  CHECK(coupler.curve.enabled);
  CHECK(coupler.curve.own.public_key == first_key_line(directory + "/keys/coupler.public"));
  REQUIRE(coupler.curve.authorized.size() == 2);
  CHECK(coupler.curve.authorized[0].name == "sem");
  CHECK(coupler.curve.authorized[0].public_key == first_key_line(directory + "/keys/sem.public"));
  CHECK(coupler.curve.authorized[1].name == "dem");
  const auto dem = cosim::participant_endpoint_options(coupling, "dem");
  CHECK(dem.curve.enabled);
  CHECK(dem.curve.own.secret_key == first_key_line(directory + "/keys/dem.secret"));
  CHECK(dem.curve.own.public_key == first_key_line(directory + "/keys/dem.public"));
  CHECK(dem.curve.server_public_key == coupler.curve.own.public_key);
}

TEST_CASE("security: a missing, malformed or exposed key file is a clear configuration error",
          "[unit][config][transport]") {
  const std::string directory = scratch("bad_keys");
  (void)cosim::write_curve_keys(directory + "/keys", {"sem", "dem"});
  const auto coupling = parse_in(directory, coupling_text("", kCurve));
  const std::string keys = directory + "/keys/";
  SECTION("missing") {
    fs::remove(keys + "dem.public");
    const std::string message = error_of([&] { cosim::coupler_endpoint_options(coupling); });
    CHECK_THAT(message, Catch::Contains(keys + "dem.public") && Catch::Contains("authorized_keys, participant 'dem'") &&
                            Catch::Contains("No such file") && Catch::Contains("coupler keygen DIR NAME..."));
    fs::remove(keys + "sem.secret");
    CHECK_THAT(error_of([&] { cosim::participant_endpoint_options(coupling, "sem"); }),
               Catch::Contains(keys + "sem.secret") && Catch::Contains("participant_secret_key, participant 'sem'"));
  }
  SECTION("not a key") {
    std::ofstream(keys + "dem.public", std::ios::trunc) << "# a comment\nnot-a-key\n";
    CHECK_THAT(error_of([&] { cosim::coupler_endpoint_options(coupling); }),
               Catch::Contains("expected one line of 40 Z85 characters") && Catch::Contains("9 characters"));
    std::ofstream(keys + "dem.public", std::ios::trunc) << std::string(40, '~') << "\n";
    CHECK_THAT(error_of([&] { cosim::coupler_endpoint_options(coupling); }),
               Catch::Contains("outside the Z85 alphabet"));
  }
  SECTION("a secret key readable by others") {
    REQUIRE(::chmod((keys + "coupler.secret").c_str(), 0644) == 0);
    CHECK_THAT(error_of([&] { cosim::coupler_endpoint_options(coupling); }),
               Catch::Contains("readable by group or others (mode 0644)") && Catch::Contains("chmod 600"));
  }
  SECTION("a secret key where a public one belongs") {
    fs::copy_file(keys + "dem.secret", keys + "dem.public", fs::copy_options::overwrite_existing);
    CHECK_THAT(error_of([&] { cosim::coupler_endpoint_options(coupling); }),
               Catch::Contains("this is a secret key file"));
  }
  SECTION("the coupler's public key is not its secret key's") {
    (void)cosim::write_curve_keys(directory + "/other", {"x"});
    fs::copy_file(directory + "/other/coupler.public", keys + "coupler.public", fs::copy_options::overwrite_existing);
    CHECK_THAT(error_of([&] { cosim::coupler_endpoint_options(coupling); }),
               Catch::Contains("is not the public key of"));
  }
  SECTION("two participants with the same key") {
    fs::copy_file(keys + "sem.public", keys + "dem.public", fs::copy_options::overwrite_existing);
    CHECK_THAT(error_of([&] { cosim::coupler_endpoint_options(coupling); }),
               Catch::Contains("hold the same public key"));
  }
}
