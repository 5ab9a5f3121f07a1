// [source] parsing: the point force (mechanism = "force", the default), the explosive and the general moment
// tensor source; every refusal names the file, line, key and the fix; the resolved TOML reads back the same.
#include <catch2/catch.hpp>

#include <cstdio>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/problem_config.hpp"

namespace {

cosim::PointSource parse(const std::string& text) {
  auto document = cosim::ConfigDocument::parse_string(text, "source.toml");
  cosim::ConfigTable root = document->root();
  cosim::PointSource source = cosim::parse_source(root.table("source"));
  root.finish();
  return source;
}

std::string error_of(const std::string& text) {
  try {
    (void)parse(text);
  } catch (const cosim::ConfigError& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

const std::string kExplosive = R"([source]
mechanism = "explosive"
x = 500.0
z = -250.0
moment = 1.0e6
central_frequency = 14.5
delay = 0.1
)";

const std::string kForce = R"([source]
type = "ricker"
x = 0.0
z = 0.0
direction = [0.0, -1.0]
amplitude = 2.0e5
central_frequency = 14.5
delay = 0.1
)";

std::string replaced(std::string text, const std::string& what, const std::string& with) {
  const auto at = text.find(what);
  REQUIRE(at != std::string::npos);
  return text.replace(at, what.size(), with);
}

}  // namespace

TEST_CASE("[source]: a point force is the default mechanism, unchanged", "[unit][config][source]") {
  const cosim::PointSource force = parse(kForce);
  CHECK(force.mechanism == cosim::SourceMechanism::force);
  CHECK_FALSE(force.is_moment_source());
  CHECK(force.direction[1] == -1.0);
  CHECK(force.time_function.amplitude == 2.0e5);
  CHECK(force.location == "source.toml:3:5");  // where the value of x starts
  CHECK(parse(replaced(kForce, "type = \"ricker\"", "mechanism = \"force\"")).time_function.amplitude == 2.0e5);
}

TEST_CASE("[source]: explosive and moment-tensor sources parse", "[unit][config][source]") {
  const cosim::PointSource explosive = parse(kExplosive);
  CHECK(explosive.mechanism == cosim::SourceMechanism::explosive);
  CHECK(explosive.is_moment_source());
  CHECK(explosive.time_function.amplitude == 1.0e6);  // the moment, N·m/m
  CHECK(explosive.tensor[0][0] == 1.0);
  CHECK(explosive.tensor[0][1] == 0.0);
  CHECK(explosive.tensor[1][1] == 1.0);
  // F = T·∇φ: for the identity, the force is the gradient itself.
  const auto f = explosive.moment_nodal_force(0.25, -0.5);
  CHECK(f[0] == 0.25);
  CHECK(f[1] == -0.5);

  const cosim::PointSource tensor = parse(replaced(replaced(kExplosive, "\"explosive\"", "\"moment_tensor\""),
                                                   "moment = 1.0e6", "moment = 2.0e6\ntensor = [[0.5, 1.0], [1.0, -0.5]]"));
  CHECK(tensor.mechanism == cosim::SourceMechanism::moment_tensor);
  CHECK(tensor.tensor[0][0] == 0.5);
  CHECK(tensor.tensor[0][1] == 1.0);
  CHECK(tensor.tensor[1][0] == 1.0);
  CHECK(tensor.tensor[1][1] == -0.5);
  const auto g = tensor.moment_nodal_force(1.0, 2.0);
  CHECK(g[0] == 2.5);   // 0.5·1 + 1·2
  CHECK(g[1] == 0.0);   // 1·1 − 0.5·2
}

TEST_CASE("[source]: the resolved TOML reads back as the same source", "[unit][config][source]") {
  const std::string tensor_text = replaced(replaced(kExplosive, "\"explosive\"", "\"moment_tensor\""), "moment = 1.0e6",
                                           "moment = -3.5e5\ntensor = [[0.3, -0.7], [-0.7, 1.9]]");
  for (const std::string& text : {kForce, kExplosive, tensor_text}) {
    const cosim::PointSource source = parse(text);
    const std::string resolved = cosim::to_toml(source);
    std::printf("%s", resolved.c_str());
    const cosim::PointSource again = parse(resolved);
    CHECK(again.mechanism == source.mechanism);
    CHECK(again.x == source.x);
    CHECK(again.z == source.z);
    CHECK(again.direction == source.direction);
    CHECK(again.tensor == source.tensor);
    CHECK(again.time_function.amplitude == source.time_function.amplitude);
    CHECK(again.time_function.central_frequency == source.time_function.central_frequency);
    CHECK(again.time_function.delay == source.time_function.delay);
  }
}

TEST_CASE("[source]: bad moment sources are refused with the key and the fix", "[unit][config][source][bad_input]") {
  SECTION("unknown mechanism") {
    const std::string message = error_of(replaced(kExplosive, "\"explosive\"", "\"implosion\""));
    CHECK(contains(message, "source.toml:2:13: key 'source.mechanism' = \"implosion\": unknown value: expected one of "
                            "\"force\", \"explosive\", \"moment_tensor\""));
  }
  SECTION("missing moment") {
    const std::string message = error_of(replaced(kExplosive, "moment = 1.0e6\n", ""));
    CHECK(contains(message, "missing required key 'source.moment': expected a finite number (N*m/m)"));
  }
  SECTION("non-finite moment") {
    const std::string message = error_of(replaced(kExplosive, "moment = 1.0e6", "moment = nan"));
    CHECK(contains(message, "source.toml:5:10: key 'source.moment' = nan: out of range: expected a finite number"));
    CHECK(contains(error_of(replaced(kExplosive, "moment = 1.0e6", "moment = inf")), "expected a finite number"));
  }
  SECTION("non-finite position") {
    const std::string message = error_of(replaced(kExplosive, "x = 500.0", "x = -inf"));
    CHECK(contains(message, "key 'source.x' = -inf: out of range: expected a finite number (m)"));
  }
  SECTION("a force's keys with a moment source") {
    const std::string direction = error_of(replaced(kExplosive, "moment = 1.0e6", "moment = 1.0e6\ndirection = [0.0, 1.0]"));
    CHECK(contains(direction, "source.toml:6:13: key 'source.direction' = (an array): not used by mechanism = "
                              "\"explosive\" (a force's key); remove it, or set mechanism = \"force\""));
    const std::string amplitude = error_of(replaced(kExplosive, "moment = 1.0e6", "amplitude = 1.0e6"));
    CHECK(contains(amplitude, "key 'source.amplitude' = 1e+06: not used by mechanism = \"explosive\""));
  }
  SECTION("a moment with a force") {
    const std::string message = error_of(replaced(kForce, "amplitude = 2.0e5", "moment = 2.0e5"));
    CHECK(contains(message, "key 'source.moment' = 200000: not used by mechanism = \"force\" (a moment source's key); "
                            "remove it (a force's scale is 'amplitude')"));
  }
  SECTION("a tensor with an explosive source") {
    const std::string message = error_of(replaced(kExplosive, "moment = 1.0e6", "moment = 1.0e6\ntensor = [[1, 0], [0, 1]]"));
    CHECK(contains(message, "key 'source.tensor' = (an array): not used by mechanism = \"explosive\"; remove it, or set "
                            "mechanism = \"moment_tensor\""));
  }
  const std::string tensor_base = replaced(kExplosive, "\"explosive\"", "\"moment_tensor\"");
  SECTION("missing tensor") {
    CHECK(contains(error_of(tensor_base), "missing required key 'source.tensor': expected an array of 2 arrays of 2 "
                                          "numbers (row by row), each a finite number"));
  }
  SECTION("non-symmetric tensor") {
    const std::string message = error_of(replaced(tensor_base, "moment = 1.0e6", "moment = 1.0e6\ntensor = [[1.0, 0.5], [0.25, 1.0]]"));
    CHECK(contains(message, "source.toml:6:10: key 'source.tensor' = (an array): expected a symmetric tensor (Txz = Tzx: "
                            "a moment tensor without net torque), got Txz = 0.5 and Tzx = 0.25; make the two "
                            "off-diagonal entries equal"));
  }
  SECTION("zero tensor") {
    const std::string message = error_of(replaced(tensor_base, "moment = 1.0e6", "moment = 1.0e6\ntensor = [[0, 0], [0, 0]]"));
    CHECK(contains(message, "expected a non-zero tensor [[Txx, Txz], [Tzx, Tzz]]"));
  }
  SECTION("non-finite or malformed tensor") {
    CHECK(contains(error_of(replaced(tensor_base, "moment = 1.0e6", "moment = 1.0e6\ntensor = [[nan, 0], [0, 1]]")),
                   "key 'source.tensor' = (an array): expected an array of 2 arrays of 2 numbers (row by row), each a "
                   "finite number"));
    CHECK(contains(error_of(replaced(tensor_base, "moment = 1.0e6", "moment = 1.0e6\ntensor = [1, 0, 0, 1]")),
                   "expected an array of 2 arrays of 2 numbers"));
    CHECK(contains(error_of(replaced(tensor_base, "moment = 1.0e6", "moment = 1.0e6\ntensor = [[1, 0, 0], [0, 1, 0]]")),
                   "expected an array of 2 arrays of 2 numbers"));
  }
  SECTION("unknown key") {
    const std::string message = error_of(replaced(kExplosive, "moment = 1.0e6", "moment = 1.0e6\nmomnet = 2.0"));
    CHECK(contains(message, "source.toml:6:1: unknown key 'source.momnet'"));
  }
}
