// Strict configuration parsing: every bad input gives a ConfigError naming file, line, key, value and
// what was expected.
#include <catch2/catch.hpp>

#include <cstdio>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/problem_config.hpp"

namespace {

const char* const kMaterial = R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
)";

std::string error_of(const std::string& text) {
  try {
    auto document = cosim::ConfigDocument::parse_string(text, "test.toml");
    cosim::ConfigTable root = document->root();
    (void)cosim::parse_material(root.table("material"));
    root.finish();
  } catch (const cosim::ConfigError& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

}  // namespace

TEST_CASE("a valid material parses and derives the reference wave speeds", "[unit][config]") {
  auto document = cosim::ConfigDocument::parse_string(kMaterial, "test.toml");
  const cosim::Material m = cosim::parse_material(document->root().table("material"));
  std::printf("lambda = %.6g Pa, mu = %.6g Pa, vp = %.6f m/s, vs = %.6f m/s, cR = %.6f m/s\n", m.lambda, m.mu,
              m.p_wave_speed, m.s_wave_speed, m.rayleigh_wave_speed);
  CHECK(m.lambda == Approx(7.52e9).epsilon(1e-12));
  CHECK(m.mu == Approx(7.52e9).epsilon(1e-12));
  CHECK(m.p_wave_speed == Approx(3202.3).epsilon(1e-4));   // DESIGN §3 quotes 5 digits
  CHECK(m.s_wave_speed == Approx(1848.9).epsilon(1e-4));
  // For ν = 1/4 the Rayleigh speed is exactly vs·sqrt(2 − 2/√3).
  const double exact_ratio = std::sqrt(2.0 - 2.0 / std::sqrt(3.0));
  std::printf("cR/vs = %.15f (exact %.15f)\n", m.rayleigh_wave_speed / m.s_wave_speed, exact_ratio);
  CHECK(m.rayleigh_wave_speed / m.s_wave_speed == Approx(exact_ratio).epsilon(1e-13));
}

TEST_CASE("a missing key names the table, the key and what is expected", "[unit][config]") {
  const std::string message = error_of("[material]\ndensity = 2200.0\npoisson_ratio = 0.25\n");
  CHECK(contains(message, "test.toml:1:"));
  CHECK(contains(message, "missing required key 'material.young_modulus'"));
  CHECK(contains(message, "Pa"));
}

TEST_CASE("an unknown key (a typo) is an error with its line", "[unit][config]") {
  const std::string message = error_of(std::string(kMaterial) + "poisson_ration = 0.3\n");
  CHECK(contains(message, "test.toml:6:"));
  CHECK(contains(message, "unknown key 'material.poisson_ration'"));
}

TEST_CASE("an unknown top-level table is an error", "[unit][config]") {
  const std::string message = error_of(std::string(kMaterial) + "[materail]\ndensity = 1.0\n");
  CHECK(contains(message, "unknown key 'materail'"));
}

TEST_CASE("a wrong type names the value and the expected type", "[unit][config]") {
  const std::string message = error_of("[material]\ndensity = \"heavy\"\nyoung_modulus = 1e9\npoisson_ratio = 0.2\n");
  CHECK(contains(message, "test.toml:2:"));
  CHECK(contains(message, "'material.density' = \"heavy\""));
  CHECK(contains(message, "wrong type"));
}

TEST_CASE("a negative modulus is out of range", "[unit][config]") {
  const std::string message = error_of("[material]\ndensity = 2200.0\nyoung_modulus = -1e9\npoisson_ratio = 0.2\n");
  CHECK(contains(message, "test.toml:3:"));
  CHECK(contains(message, "'material.young_modulus' = -1e+09"));
  CHECK(contains(message, "> 0"));
}

TEST_CASE("Poisson's ratio at or above 0.5 is out of range", "[unit][config]") {
  for (const char* value : {"0.5", "0.6"}) {
    const std::string message =
        error_of(std::string("[material]\ndensity = 2200.0\nyoung_modulus = 1e9\npoisson_ratio = ") + value + "\n");
    CHECK(contains(message, "test.toml:4:"));
    CHECK(contains(message, "(-1, 0.5)"));
  }
}

TEST_CASE("a TOML syntax error gives its line", "[unit][config]") {
  const std::string message = error_of("[material]\ndensity = = 3\n");
  CHECK(contains(message, "test.toml:2:"));
  CHECK(contains(message, "syntax error"));
}

TEST_CASE("an unreadable file is a clear error", "[unit][config]") {
  try {
    (void)cosim::ConfigDocument::parse_file("/nonexistent/dir/run.toml");
    FAIL("no error for a missing file");
  } catch (const cosim::ConfigError& error) {
    std::printf("  message: %s\n", error.what());
    CHECK(contains(error.what(), "/nonexistent/dir/run.toml"));
    CHECK(contains(error.what(), "cannot open"));
  }
}

TEST_CASE("dt accepts \"auto\" or a positive number", "[unit][config]") {
  auto parse = [](const std::string& dt) {
    auto document = cosim::ConfigDocument::parse_string("[time]\nduration = 1.0\ndt = " + dt + "\n", "t.toml");
    return cosim::parse_time(document->root().table("time"));
  };
  CHECK_FALSE(parse("\"auto\"").time_step.has_value());
  CHECK(*parse("1e-4").time_step == 1e-4);
  CHECK_THROWS_AS(parse("\"fast\""), cosim::ConfigError);
  CHECK_THROWS_AS(parse("-1e-4"), cosim::ConfigError);
}

TEST_CASE("receivers need unique, file-safe names", "[unit][config]") {
  auto parse = [](const std::string& text) {
    auto document = cosim::ConfigDocument::parse_string(text, "r.toml");
    return cosim::parse_receivers(document->root().table_array("receivers", true));
  };
  CHECK(parse("[[receivers]]\nname = \"a\"\nx = 1.0\nz = 0.0\n").size() == 1);
  CHECK_THROWS_WITH(parse("[[receivers]]\nname = \"a\"\nx = 1\nz = 0\n[[receivers]]\nname = \"a\"\nx = 2\nz = 0\n"),
                    Catch::Contains("duplicate receiver name"));
  CHECK_THROWS_WITH(parse("[[receivers]]\nname = \"../a\"\nx = 1\nz = 0\n"), Catch::Contains("letters, digits"));
}
