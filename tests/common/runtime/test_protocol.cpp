// Coupling messages: exact round trips, the documented envelope layout, and a clear ProtocolError for each
// kind of corruption. Corrupt messages are written here with msgpack directly, as a foreign participant
// (Python, Julia) would write them, because encode() refuses to produce invalid ones.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <msgpack.hpp>
#include <string>
#include <variant>
#include <vector>

#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"

using namespace cosim::protocol;
using cosim::Bytes;

namespace {

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  // Bit patterns on purpose: -0.0 must stay -0.0. NOLINTNEXTLINE(bugprone-suspicious-memory-comparison)
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;  // NOLINT(bugprone-suspicious-memory-comparison): bits on purpose
}

// Values that a sloppy encoding would alter: signed zero, subnormals, extremes, non-terminating fractions.
std::vector<double> awkward_values(std::size_t n) {
  const double specials[] = {-0.0,
                             0.0,
                             std::numeric_limits<double>::denorm_min(),
                             -std::numeric_limits<double>::min(),
                             std::numeric_limits<double>::max(),
                             -std::numeric_limits<double>::lowest() / 3.0,
                             1.0 / 3.0,
                             -2.718281828459045e-300,
                             6.02214076e23};
  std::vector<double> values(n);
  for (std::size_t i = 0; i < n; ++i) {
    values[i] = i < 9 ? specials[i] : std::ldexp(std::sin(double(i)), static_cast<int>(i % 400) - 200);
  }
  return values;
}

Hello sample_hello() { return Hello{"dem", Role::point_owner, kSchemaVersion, configuration_hash("a = 1"), 4242}; }

InterfaceOperator sample_operator() {
  InterfaceOperator h;
  h.n_rows = 4;
  h.rows = {0, 0, 2, 1, 2, 3, 3};  // both triangles; (3, 3) twice: duplicates are summed
  h.cols = {0, 2, 0, 1, 2, 3, 3};
  h.values = {2.5e-3, -1.0e-4, -1.0e-4, 2.5e-3, 1.0 / 7.0, 1e-3, 2e-3};
  h.stable_dt_s = 1.25e-5;
  h.density_kg_per_m3 = {2200.0, 2000.0};
  h.lambda_Pa = {7.52e9, 0.0};
  h.mu_Pa = {7.52e9, 1.0 / 3.0 * 1e9};
  h.material_origin = "run.toml:40:1 [sem.material]";
  h.n_inner = 3;
  h.factor_rows = {0, 1, 2, 3, 3};
  h.factor_cols = {0, 1, 2, 2, 0};
  h.factor_values = {0.5, 0.25, 1.0, -0.125, 1.0 / 3.0};
  h.inner = {1e-6, 2e-6, 0.0};
  return h;
}

// ---- raw MessagePack writer for corrupt messages ----
struct Blob {
  std::vector<char> bytes;
};
Blob doubles(const std::vector<double>& v) {
  Blob b{std::vector<char>(8 * v.size())};
  if (!v.empty()) std::memcpy(b.bytes.data(), v.data(), b.bytes.size());  // this machine is little-endian
  return b;
}
Blob int64s(const std::vector<std::int64_t>& v) {
  Blob b{std::vector<char>(8 * v.size())};
  if (!v.empty()) std::memcpy(b.bytes.data(), v.data(), b.bytes.size());
  return b;
}
using Value = std::variant<std::int64_t, double, std::string, Blob>;
using Fields = std::vector<std::pair<std::string, Value>>;

Bytes craft(std::uint64_t tag, const Fields& fields, std::int64_t version = kSchemaVersion,
            const std::string& magic = "cosim") {
  msgpack::sbuffer buffer;
  msgpack::packer<msgpack::sbuffer> pk(buffer);
  pk.pack_array(4);
  pk.pack(magic);
  pk.pack_int64(version);
  pk.pack_uint64(tag);
  pk.pack_map(static_cast<std::uint32_t>(fields.size()));
  for (const auto& [key, value] : fields) {
    pk.pack(key);
    if (const auto* i = std::get_if<std::int64_t>(&value)) pk.pack_int64(*i);
    if (const auto* d = std::get_if<double>(&value)) pk.pack_double(*d);
    if (const auto* s = std::get_if<std::string>(&value)) pk.pack(*s);
    if (const auto* b = std::get_if<Blob>(&value)) {
      pk.pack_bin(static_cast<std::uint32_t>(b->bytes.size()));
      pk.pack_bin_body(b->bytes.data(), static_cast<std::uint32_t>(b->bytes.size()));
    }
  }
  const auto* begin = reinterpret_cast<const std::uint8_t*>(buffer.data());
  return Bytes(begin, begin + buffer.size());
}

Fields with(Fields fields, const std::string& key, Value value) {
  for (auto& field : fields) {
    if (field.first == key) {
      field.second = std::move(value);
      return fields;
    }
  }
  fields.emplace_back(key, std::move(value));
  return fields;
}

Fields without(Fields fields, const std::string& key) {
  fields.erase(std::remove_if(fields.begin(), fields.end(), [&key](const auto& f) { return f.first == key; }),
               fields.end());
  return fields;
}

const std::uint64_t kFreeAccelerationTag = 4;
const std::uint64_t kOperatorTag = 3;
const std::uint64_t kPointsTag = 2;
const std::uint64_t kHelloTag = 1;

Fields valid_acceleration() {
  return {{"level", std::int64_t{12}}, {"time", 0.5}, {"n_values", std::int64_t{4}}, {"values", doubles({1, 2, 3, 4})}};
}

Fields valid_operator() {
  return {{"n_rows", std::int64_t{4}},           {"n_entries", std::int64_t{2}},
          {"rows", int64s({0, 1})},              {"cols", int64s({0, 3})},
          {"values", doubles({1e-3, 2e-4})},     {"stable_dt", 1e-5}, {"coarse_stable_dt", 0.0},
          {"n_inner", std::int64_t{0}},          {"n_factor_entries", std::int64_t{0}},
          {"factor_rows", int64s({})},           {"factor_cols", int64s({})},
          {"factor_values", doubles({})},        {"inner", doubles({})},
          {"n_material_points", std::int64_t{2}}, {"density", doubles({2200.0, 2200.0})},
          {"lambda", doubles({7.52e9, 7.52e9})}, {"mu", doubles({7.52e9, 7.52e9})},
          {"material_origin", std::string("run.toml:40:1 [sem.material]")}};
}

Fields valid_points() {
  return {{"dimension", std::int64_t{2}},
          {"n_points", std::int64_t{2}},
          {"x", doubles({0.0, 1.0})},
          {"z", doubles({-1.0, -1.0})}};
}

Fields valid_hello() {
  return {{"participant", std::string("sem")},
          {"role", std::string("point_receiver")},
          {"schema_version", std::int64_t{kSchemaVersion}},
          {"config_hash", std::string("0123456789abcdef")},
          {"process_id", std::int64_t{7}}};
}

// The ProtocolError text for decoding `bytes` from "sem"; fails the test if decoding succeeds.
std::string decode_error(const Bytes& bytes) {
  try {
    (void)decode(bytes, "sem");
  } catch (const ProtocolError& error) {
    std::printf("  message: %s\n", error.what());
    return error.what();
  }
  FAIL("decode accepted a corrupt message");
  return "";
}

}  // namespace

TEST_CASE("every message survives encode and decode bit for bit", "[unit][protocol]") {
  const std::vector<double> values = awkward_values(2000);

  SECTION("Hello") {
    const Hello in = sample_hello();
    const Hello out = decode_as<Hello>(encode(in), "dem");
    CHECK(out.participant == in.participant);
    CHECK(out.role == in.role);
    CHECK(out.schema_version == kSchemaVersion);
    CHECK(out.config_hash == in.config_hash);
    CHECK(out.process_id == 4242);
  }
  SECTION("InterfacePoints") {
    InterfacePoints in;
    in.x_m = values;
    in.z_m.assign(values.rbegin(), values.rend());
    const auto out = decode_as<InterfacePoints>(encode(in));
    CHECK(out.dimension == 2);
    CHECK(out.n_points() == 2000);
    CHECK(same_bits(out.x_m, in.x_m));
    CHECK(same_bits(out.z_m, in.z_m));
  }
  SECTION("InterfaceOperator") {
    const InterfaceOperator in = sample_operator();
    const auto out = decode_as<InterfaceOperator>(encode(in));
    CHECK(out.n_rows == 4);
    CHECK(same_bits(out.rows, in.rows));
    CHECK(same_bits(out.cols, in.cols));
    CHECK(same_bits(out.values, in.values));
    CHECK(same_bits(out.stable_dt_s, in.stable_dt_s));
    CHECK(out.n_inner == 3);
    CHECK(same_bits(out.factor_rows, in.factor_rows));
    CHECK(same_bits(out.factor_cols, in.factor_cols));
    CHECK(same_bits(out.factor_values, in.factor_values));
    CHECK(same_bits(out.inner, in.inner));
    CHECK(same_bits(out.density_kg_per_m3, in.density_kg_per_m3));
    CHECK(same_bits(out.lambda_Pa, in.lambda_Pa));
    CHECK(same_bits(out.mu_Pa, in.mu_Pa));
    CHECK(out.material_origin == in.material_origin);
    InterfaceOperator without_material = in;  // a participant without a continuum sends none
    without_material.density_kg_per_m3.clear();
    without_material.lambda_Pa.clear();
    without_material.mu_Pa.clear();
    CHECK(decode_as<InterfaceOperator>(encode(without_material)).mu_Pa.empty());
  }
  SECTION("CoverageQuery and Coverage") {
    CoverageQuery query;
    query.x_m = values;
    query.z_m.assign(values.rbegin(), values.rend());
    const auto out = decode_as<CoverageQuery>(encode(query));
    CHECK(same_bits(out.x_m, query.x_m));
    CHECK(same_bits(out.z_m, query.z_m));
    CHECK(decode_as<CoverageQuery>(encode(CoverageQuery{})).n_points() == 0);  // may hold no point
    Coverage coverage;
    for (std::size_t k = 0; k < 1001; ++k) coverage.covered.push_back(static_cast<std::uint8_t>(k % 3 == 0));
    CHECK(decode_as<Coverage>(encode(coverage)).covered == coverage.covered);
  }
  SECTION("RunSettings") {
    const RunSettings in{1.0 / 3.0 * 1e-5, 20000, 10, 4000, 5};
    const auto out = decode_as<RunSettings>(encode(in), "coupler");
    CHECK(same_bits(out.time_step_s, in.time_step_s));
    CHECK(out.n_steps == 20000);
    CHECK(out.energy_every == 10);
    CHECK(out.start_level == 4000);
    CHECK(out.time_step_ratio == 5);
  }
  SECTION("Checkpoint and CheckpointWritten") {
    const auto request = decode_as<Checkpoint>(encode(Checkpoint{250, true}), "coupler");
    CHECK(request.level == 250);
    CHECK(request.stop);
    CHECK_FALSE(decode_as<Checkpoint>(encode(Checkpoint{3, false})).stop);
    CHECK(decode_as<CheckpointWritten>(encode(CheckpointWritten{250}), "dem").level == 250);
  }
  SECTION("FreeAcceleration and Multipliers") {
    const FreeAcceleration g{123456789012, 0.1 + 0.2, values};
    const auto g_out = decode_level<FreeAcceleration>(encode(g), "sem", 123456789012, 2000);
    CHECK(g_out.level == g.level);
    CHECK(same_bits(g_out.time_s, g.time_s));
    CHECK(same_bits(g_out.values, values));
    const Multipliers lambda{7, -3.5e-9, values};
    const auto l_out = decode_level<Multipliers>(encode(lambda), "coupler", 7, 2000);
    CHECK(l_out.level == 7);
    CHECK(same_bits(l_out.time_s, lambda.time_s));
    CHECK(same_bits(l_out.values, values));
  }
  SECTION("EnergyReport") {
    EnergyReport in;
    in.level = 99;
    in.time_s = 1.5;
    in.energies_J_per_m = {{"kinetic", 1.0 / 3.0},
                           {"strain", -0.0},
                           {"source_work", 2.5},
                           {"absorbed", 1e-300},
                           {"multiplier_work", -7.25}};
    in.interface_displacement_m = values;
    std::vector<double> velocities(values.size());
    for (std::size_t k = 0; k < values.size(); ++k) velocities[k] = -0.5 * values[k];
    in.interface_velocity_m_per_s = velocities;
    const auto out = decode_as<EnergyReport>(encode(in));
    CHECK(out.level == 99);
    REQUIRE(out.energies_J_per_m.size() == 5);
    for (const auto& [name, value] : in.energies_J_per_m) CHECK(same_bits(out.energies_J_per_m.at(name), value));
    CHECK(same_bits(out.interface_displacement_m, values));
    CHECK(same_bits(out.interface_velocity_m_per_s, velocities));
    in.interface_velocity_m_per_s.resize(values.size() - 2);  // as many velocities as displacements, or none
    CHECK_THROWS_WITH(decode_as<EnergyReport>(encode(in)), Catch::Contains("expected as many (or none)"));
    in.interface_velocity_m_per_s.clear();
    in.interface_displacement_m.clear();  // optional: may be empty
    CHECK(decode_as<EnergyReport>(encode(in)).interface_displacement_m.empty());
  }
  SECTION("Abort and Goodbye") {
    CHECK(decode_as<Abort>(encode(Abort{"SEM: time step 2e-5 s exceeds the stable 1.2e-5 s"})).reason ==
          "SEM: time step 2e-5 s exceeds the stable 1.2e-5 s");
    CHECK(std::holds_alternative<Goodbye>(decode(encode(Goodbye{}))));
  }
}

TEST_CASE("the envelope has the layout documented in docs/PROTOCOL.md", "[unit][protocol]") {
  // [ "cosim", 5, 8, {} ]: fixarray(4), fixstr(5) "cosim", fixint 5 (the schema version), fixint 8, fixmap(0).
  const Bytes goodbye = encode(Goodbye{});
  const Bytes expected = {0x94, 0xa5, 'c', 'o', 's', 'i', 'm', 0x05, 0x08, 0x80};
  CHECK(goodbye == expected);
  const Header header = peek_header(encode(Multipliers{3, 0.0, {1.0, 2.0}}));
  CHECK(header.schema_version == kSchemaVersion);
  CHECK(header.type_tag == 5);
  // The values blob: bin8 header (0xc4, 16) followed by the two little-endian doubles.
  const Bytes bytes = encode(Multipliers{3, 0.0, {1.0, 2.0}});
  const std::uint8_t blob_header[] = {0xc4, 16};
  const auto at = std::search(bytes.begin(), bytes.end(), std::begin(blob_header), std::end(blob_header));
  REQUIRE(at != bytes.end());
  double first = 0.0;
  std::memcpy(&first, &*(at + 2), 8);
  CHECK(first == 1.0);
  CHECK(bytes.end() - at == 2 + 16);  // the blob is the last field
  // Scalars are always float64 (0xcb, big-endian), even integral ones and -0.0.
  const Bytes one = encode(FreeAcceleration{0, 1.0, {0.0, 0.0}});
  const std::uint8_t time_field[] = {0xa4, 't', 'i', 'm', 'e', 0xcb, 0x3f, 0xf0, 0, 0, 0, 0, 0, 0};
  CHECK(std::search(one.begin(), one.end(), std::begin(time_field), std::end(time_field)) != one.end());
  CHECK(std::signbit(decode_as<FreeAcceleration>(encode(FreeAcceleration{0, -0.0, {0.0, 0.0}})).time_s));
}

TEST_CASE("a message written by another implementation is accepted", "[unit][protocol]") {
  // Fields in another order, and an integer where a float is expected (a script writing time = 0).
  const Bytes bytes = craft(kFreeAccelerationTag, {{"values", doubles({0.5, -0.5})},
                                                   {"n_values", std::int64_t{2}},
                                                   {"time", std::int64_t{0}},
                                                   {"level", std::int64_t{0}}});
  const auto g = decode_level<FreeAcceleration>(bytes, "julia_dem", 0, 2);
  CHECK(g.time_s == 0.0);
  CHECK(g.values == std::vector<double>{0.5, -0.5});
}

TEST_CASE("validate() catches each kind of corruption with a message naming type, sender and fault",
          "[unit][protocol]") {
  SECTION("wrong sizes") {
    auto text = decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "n_values", std::int64_t{5})));
    CHECK(contains(text, "FreeAcceleration from 'sem'"));
    CHECK(contains(text, "holds 4 values (32 bytes), but n_values = 5"));
    Blob ragged = doubles({1, 2, 3, 4});
    ragged.bytes.pop_back();
    text = decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "values", ragged)));
    CHECK(contains(text, "31 bytes, not a multiple of 8"));
    text = decode_error(craft(kFreeAccelerationTag, with(with(valid_acceleration(), "n_values", std::int64_t{3}),
                                                         "values", doubles({1, 2, 3}))));
    CHECK(contains(text, "3 entries"));
    text = decode_error(craft(kPointsTag, with(valid_points(), "z", doubles({1.0}))));
    CHECK(contains(text, "InterfacePoints from 'sem'"));
    CHECK(contains(text, "blob 'z' holds 1 values"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "cols", int64s({0}))));
    CHECK(contains(text, "InterfaceOperator from 'sem'"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "n_rows", std::int64_t{3})));
    CHECK(contains(text, "n_rows = 3"));
    text = decode_error(craft(kPointsTag, with(valid_points(), "dimension", std::int64_t{3})));
    CHECK(contains(text, "dimension = 3"));
  }
  SECTION("non-finite values") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    auto text =
        decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "values", doubles({1, 2, nan, 4}))));
    CHECK(contains(text, "values[2] = nan is not finite"));
    text = decode_error(craft(kPointsTag, with(valid_points(), "x", doubles({0.0, -inf}))));
    CHECK(contains(text, "x[1] = -inf"));
    text = decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "time", nan)));
    CHECK(contains(text, "time_s = nan"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "values", doubles({1e-3, inf}))));
    CHECK(contains(text, "values[1] = inf"));
  }
  SECTION("indices out of range, negative diagonal, negative level") {
    auto text = decode_error(craft(kOperatorTag, with(valid_operator(), "cols", int64s({0, 4}))));
    CHECK(contains(text, "entry 1 (row 1, col 4) is outside [0, n_rows = 4)"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "rows", int64s({-1, 1}))));
    CHECK(contains(text, "entry 0 (row -1, col 0)"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "values", doubles({-1e-3, 2e-4}))));
    CHECK(contains(text, "H(0, 0) = -0.001"));
    // A negative diagonal entry is fine as long as the summed diagonal is not.
    CHECK(
        decode_as<InterfaceOperator>(
            craft(kOperatorTag, with(with(with(with(valid_operator(), "rows", int64s({0, 0})), "cols", int64s({0, 0})),
                                          "values", doubles({-1e-3, 2e-3})),
                                     "n_entries", std::int64_t{2})))
            .n_entries() == 2);
    text = decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "level", std::int64_t{-1})));
    CHECK(contains(text, "level = -1 is negative"));
  }
  SECTION("time step and run settings") {
    const Fields settings = {{"time_step", 1e-5},
                             {"n_steps", std::int64_t{100}},
                             {"energy_every", std::int64_t{0}},
                             {"start_level", std::int64_t{0}},
                             {"time_step_ratio", std::int64_t{1}}};
    CHECK(decode_as<RunSettings>(craft(9, settings)).n_steps == 100);
    CHECK(contains(decode_error(craft(9, with(settings, "time_step_ratio", std::int64_t{0}))),
                   "time_step_ratio = 0 must be >= 1"));
    CHECK(contains(decode_error(craft(9, with(settings, "time_step_ratio", std::int64_t{3}))),
                   "must be multiples of time_step_ratio = 3"));
    CHECK(contains(decode_error(craft(9, with(settings, "time_step", -1e-5))), "RunSettings from 'sem': time_step_s"));
    CHECK(contains(decode_error(craft(9, with(settings, "n_steps", std::int64_t{0}))), "n_steps = 0 must be >= 1"));
    CHECK(contains(decode_error(craft(9, with(settings, "energy_every", std::int64_t{-2}))), "energy_every = -2"));
    CHECK(contains(decode_error(craft(9, with(settings, "start_level", std::int64_t{100}))),
                   "start_level = 100 must be >= 0 and < n_steps = 100"));
    CHECK(contains(decode_error(craft(10, {{"level", std::int64_t{0}}, {"stop", std::int64_t{0}}})),
                   "Checkpoint from 'sem': level = 0 must be >= 1"));
    CHECK(contains(decode_error(craft(10, {{"level", std::int64_t{5}}, {"stop", std::int64_t{2}}})),
                   "stop = 2 must be 0 or 1"));
    CHECK(contains(decode_error(craft(11, {{"level", std::int64_t{-1}}})), "CheckpointWritten from 'sem'"));
    auto text = decode_error(craft(kOperatorTag, with(valid_operator(), "stable_dt", -1e-5)));
    CHECK(contains(text, "stable_dt_s = -1.0000000000000001e-05 s must be finite and > 0"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "stable_dt", 0.0)));
    CHECK(contains(text, "stable_dt_s = 0 s"));
    text = decode_error(craft(kOperatorTag, with(valid_operator(), "coarse_stable_dt", -1.0)));
    CHECK(contains(text, "coarse_stable_dt_s = -1 s must be finite and >= 0"));
  }
  SECTION("wrong schema version, magic or type tag") {
    auto text = decode_error(craft(kFreeAccelerationTag, valid_acceleration(), kSchemaVersion + 1));
    CHECK(contains(text, "FreeAcceleration from 'sem'"));
    CHECK(contains(text, "schema version " + std::to_string(kSchemaVersion + 1) + ", this build speaks version " +
                             std::to_string(kSchemaVersion)));
    CHECK(peek_header(craft(kFreeAccelerationTag, valid_acceleration(), 7)).schema_version == 7);
    text = decode_error(craft(kFreeAccelerationTag, valid_acceleration(), kSchemaVersion, "cosmo"));
    CHECK(contains(text, "not a cosim envelope"));
    text = decode_error(craft(99, valid_acceleration()));
    CHECK(contains(text, "type tag 99"));
    CHECK(contains(text, "unknown type tag"));
    const Bytes lambda = encode(Multipliers{12, 0.5, {1.0, 2.0}});
    REQUIRE_THROWS_WITH(decode_as<FreeAcceleration>(lambda, "coupler", "for level 12"),
                        "protocol error: expected FreeAcceleration for level 12 from 'coupler', got Multipliers");
    REQUIRE_THROWS_WITH(decode_level<FreeAcceleration>(lambda, "coupler", 12, 2),
                        "protocol error: expected FreeAcceleration for level 12 from 'coupler', got Multipliers");
    const Bytes g = encode(FreeAcceleration{11, 0.5, {1.0, 2.0}});
    REQUIRE_THROWS_WITH(decode_level<FreeAcceleration>(g, "sem", 12, 2),
                        Catch::Contains("level 11 arrived while level 12 was expected"));
    REQUIRE_THROWS_WITH(decode_level<FreeAcceleration>(g, "sem", 11, 4),
                        Catch::Contains("2 values, expected n_rows = 4"));
  }
  SECTION("an Abort where data was expected carries the peer's reason") {
    try {
      (void)decode_level<Multipliers>(encode(Abort{"H is not positive definite"}), "coupler", 3, 2);
      FAIL("no exception");
    } catch (const PeerAborted& error) {
      CHECK(error.sender() == "coupler");
      CHECK(error.reason() == "H is not positive definite");
      CHECK(std::string(error.what()) == "'coupler' aborted the coupling: H is not positive definite");
    }
  }
  SECTION("truncated and padded bytes") {
    const Bytes whole = encode(sample_operator());
    for (std::size_t n = 0; n < whole.size(); ++n) {
      const Bytes part(whole.begin(), whole.begin() + static_cast<std::ptrdiff_t>(n));
      CHECK_THROWS_AS(decode(part, "sem"), ProtocolError);
    }
    CHECK(contains(decode_error(Bytes(whole.begin(), whole.begin() + 20)), "truncated"));
    Bytes padded = whole;
    padded.push_back(0xc0);
    CHECK(contains(decode_error(padded), "1 trailing bytes"));
    CHECK(contains(decode_error(Bytes{0xc1, 0x00}), "malformed"));
  }
  SECTION("missing, unknown, duplicate and mistyped fields") {
    CHECK(contains(decode_error(craft(kFreeAccelerationTag, without(valid_acceleration(), "time"))),
                   "missing field 'time'"));
    CHECK(contains(decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "tiem", 0.5))),
                   "unknown field 'tiem'"));
    Fields twice = valid_acceleration();
    twice.emplace_back("level", std::int64_t{12});
    CHECK(contains(decode_error(craft(kFreeAccelerationTag, twice)), "duplicate field 'level'"));
    CHECK(contains(decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "level", std::string("12")))),
                   "field 'level' is a str, expected an integer"));
    CHECK(contains(decode_error(craft(kFreeAccelerationTag, with(valid_acceleration(), "values", std::string("x")))),
                   "field 'values' is a str, expected a bin blob"));
  }
  SECTION("Hello fields") {
    CHECK(contains(decode_error(craft(kHelloTag, with(valid_hello(), "participant", std::string("dem solver")))),
                   "participant name 'dem solver'"));
    CHECK(contains(decode_error(craft(kHelloTag, with(valid_hello(), "config_hash", std::string("0123")))),
                   "config_hash '0123' is not 16 lowercase hex digits"));
    CHECK(contains(decode_error(craft(kHelloTag, with(valid_hello(), "role", std::string("owner")))),
                   "role 'owner' is not one of"));
    CHECK(contains(decode_error(craft(kHelloTag, with(valid_hello(), "schema_version", std::int64_t{2}))),
                   "declares schema version 2"));
  }
  SECTION("encode refuses an invalid message") {
    REQUIRE_THROWS_WITH(encode(FreeAcceleration{1, 0.0, {1.0, std::nan("")}}),
                        Catch::Contains("FreeAcceleration: values[1] = nan"));
    InterfaceOperator h = sample_operator();
    h.stable_dt_s = -1.0;
    REQUIRE_THROWS_AS(encode(h), ProtocolError);
    InterfaceOperator soft = sample_operator();
    soft.mu_Pa[1] = -1.0;
    REQUIRE_THROWS_WITH(encode(soft), Catch::Contains("material at interface point 1") && Catch::Contains("mu > 0"));
    InterfaceOperator short_material = sample_operator();
    short_material.density_kg_per_m3.pop_back();
    REQUIRE_THROWS_WITH(encode(short_material), Catch::Contains("one per interface point"));
    REQUIRE_THROWS_WITH(encode(Coverage{{0, 1, 2}}), Catch::Contains("covered[2] = 2 must be 0 or 1"));
    InterfaceOperator bad_factor = sample_operator();
    bad_factor.factor_cols[1] = 3;
    REQUIRE_THROWS_WITH(encode(bad_factor), Catch::Contains("factor entry 1 (row 1, col 3) is outside"));
    InterfaceOperator negative_inner = sample_operator();
    negative_inner.inner[0] = -1.0;
    REQUIRE_THROWS_WITH(encode(negative_inner), Catch::Contains("inner[0] = -1 m/kg is negative"));
    REQUIRE_THROWS_WITH(encode(CoverageQuery{{0.0, 1.0}, {0.0}}), Catch::Contains("x has 2 coordinates but z has 1"));
    REQUIRE_THROWS_AS(encode(Abort{""}), ProtocolError);
  }
}

TEST_CASE("corrupted bytes give a ProtocolError or a valid message, never anything else", "[unit][protocol]") {
  // Deterministic single-byte corruptions of every message type (run under the sanitizers too): a foreign
  // or broken peer must not be able to crash the decoder or make it allocate without bound.
  EnergyReport energy{5, 0.25, {{"kinetic", 1.0}, {"strain", 2.0}}, {1.0, 2.0}, {0.5, 0.25}};
  const std::vector<Message> messages = {sample_hello(),
                                         InterfacePoints{2, {0.0, 1.0}, {-1.0, -1.0}},
                                         sample_operator(),
                                         RunSettings{1e-5, 100, 10},
                                         FreeAcceleration{3, 0.5, {1.0, 2.0, 3.0, 4.0}},
                                         Multipliers{3, 0.5, {1.0, 2.0}},
                                         energy,
                                         Abort{"stop"},
                                         Goodbye{},
                                         CoverageQuery{{0.0, 1.0}, {-1.0, -2.0}},
                                         Coverage{{0, 1, 1}}};
  std::uint64_t state = 12345;
  std::size_t n_rejected = 0;
  std::size_t n_accepted = 0;
  for (const Message& message : messages) {
    const Bytes whole = encode(message);
    for (std::size_t at = 0; at < whole.size(); ++at) {
      for (int k = 0; k < 8; ++k) {
        state = state * 6364136223846793005ULL + 1442695040888963407ULL;
        Bytes bytes = whole;
        // Half the corruptions are bytes that MessagePack reads as large sizes (array32, map32, str32, bin32).
        const std::uint8_t large[] = {0xdd, 0xdf, 0xdb, 0xc6, 0xff};
        bytes[at] = k < 4 ? static_cast<std::uint8_t>(state >> 56) : large[(state >> 60) % 5];
        try {
          (void)decode(bytes, "fuzz");
          ++n_accepted;
        } catch (const ProtocolError&) {
          ++n_rejected;
        }  // anything else propagates and fails the test
      }
    }
  }
  std::printf("corrupted messages: %zu rejected with a ProtocolError, %zu still valid\n", n_rejected, n_accepted);
  CHECK(n_rejected > 0);
}

TEST_CASE("configuration hash is FNV-1a 64 over canonical text", "[unit][protocol]") {
  // Reference values of the FNV-1a 64-bit test suite.
  CHECK(fnv1a_64("") == 0xcbf29ce484222325ULL);
  CHECK(fnv1a_64("a") == 0xaf63dc4c8601ec8cULL);
  CHECK(fnv1a_64("foobar") == 0x85944171f73967e8ULL);
  CHECK(configuration_hash("") == "cbf29ce484222325");
  CHECK(configuration_hash("dt = 1e-5\r\nsteps = 10\r\n") == configuration_hash("dt = 1e-5\nsteps = 10"));
  CHECK(configuration_hash("dt = 1e-5\nsteps = 10") != configuration_hash("dt = 1e-5\nsteps = 11"));
  CHECK(to_string(MessageType::free_acceleration) == "FreeAcceleration");
  CHECK(to_string(static_cast<MessageType>(42)) == "MessageType(42)");
  CHECK(to_string(Role::point_receiver) == "point_receiver");
}

TEST_CASE("cost of encoding and decoding 2000 doubles", "[unit][protocol]") {
  const FreeAcceleration g{1, 0.0, awkward_values(2000)};
  std::vector<double> encode_us;
  std::vector<double> decode_us;
  std::size_t size = 0;
  for (int i = 0; i < 200; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const Bytes bytes = encode(g);
    const auto t1 = std::chrono::steady_clock::now();
    const auto back = decode_level<FreeAcceleration>(bytes, "sem", 1, 2000);
    const auto t2 = std::chrono::steady_clock::now();
    REQUIRE(back.values.size() == 2000);
    size = bytes.size();
    encode_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    decode_us.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
  }
  std::nth_element(encode_us.begin(), encode_us.begin() + 100, encode_us.end());
  std::nth_element(decode_us.begin(), decode_us.begin() + 100, decode_us.end());
  std::printf(
      "FreeAcceleration of 2000 doubles: %zu bytes, median encode %.2f us (incl. validate), "
      "median decode %.2f us (incl. validate)\n",
      size, encode_us[100], decode_us[100]);
}
