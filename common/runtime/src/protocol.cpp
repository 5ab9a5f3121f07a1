// Encoding, decoding and validation of the coupling messages (MessagePack; layout in docs/PROTOCOL.md).
#include "cosim/runtime/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <msgpack.hpp>
#include <sstream>
#include <type_traits>
#include <utility>

namespace cosim::protocol {

namespace {

// Largest interface vector / triplet count accepted on decode, so that a corrupted count cannot make the
// decoder multiply into an overflow. 2^31 float64 are 16 GiB: far above any interface.
constexpr std::int64_t kMaxCount = std::int64_t{1} << 31;

// Nesting of the deepest message: envelope array > body map > energies map.
constexpr std::size_t kMaxDepth = 4;

std::string in_quotes(std::string_view text) { return "'" + std::string(text) + "'"; }

std::string prefix(std::string_view type_name, std::string_view sender) {
  std::string text = "protocol error: " + std::string(type_name);
  if (!sender.empty()) text += " from " + in_quotes(sender);
  return text + ": ";
}

[[noreturn]] void fail(std::string_view type_name, std::string_view sender, const std::string& what) {
  throw ProtocolError(prefix(type_name, sender) + what);
}

std::string format_double(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

void check_finite(const std::vector<double>& values, const char* field, std::string_view type_name,
                  std::string_view sender) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      fail(type_name, sender,
           std::string(field) + "[" + std::to_string(i) + "] = " + format_double(values[i]) + " is not finite (of " +
               std::to_string(values.size()) + " values)");
    }
  }
}

void check_level_vector(std::int64_t level, double time_s, const std::vector<double>& values, const char* field,
                       bool allow_empty, std::string_view type_name, std::string_view sender) {
  if (level < 0) fail(type_name, sender, "level = " + std::to_string(level) + " is negative");
  if (!std::isfinite(time_s)) fail(type_name, sender, "time_s = " + format_double(time_s) + " is not finite");
  if (values.empty() && !allow_empty) fail(type_name, sender, std::string(field) + " is empty");
  if (values.size() % 2 != 0) {
    fail(type_name, sender,
         std::string(field) + " has " + std::to_string(values.size()) +
             " entries; interface vectors have 2 per point (x, z interleaved), so an even count");
  }
  check_finite(values, field, type_name, sender);
}

bool is_lower_hex(char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); }

// ---- little-endian blobs ----

constexpr bool kLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

template <class T>
void append_le(Bytes& out, const std::vector<T>& values) {
  static_assert(sizeof(T) == 8 && std::is_trivially_copyable_v<T>);
  const std::size_t offset = out.size();
  out.resize(offset + 8 * values.size());
  if constexpr (kLittleEndian) {
    if (!values.empty()) std::memcpy(out.data() + offset, values.data(), 8 * values.size());
  } else {
    for (std::size_t i = 0; i < values.size(); ++i) {
      std::uint64_t bits = 0;
      std::memcpy(&bits, &values[i], 8);
      for (int b = 0; b < 8; ++b) out[offset + 8 * i + b] = static_cast<std::uint8_t>(bits >> (8 * b));
    }
  }
}

template <class T>
std::vector<T> load_le(const char* data, std::size_t count) {
  static_assert(sizeof(T) == 8 && std::is_trivially_copyable_v<T>);
  std::vector<T> values(count);
  if constexpr (kLittleEndian) {
    if (count > 0) std::memcpy(values.data(), data, 8 * count);
  } else {
    for (std::size_t i = 0; i < count; ++i) {
      std::uint64_t bits = 0;
      for (int b = 0; b < 8; ++b) {
        bits |= std::uint64_t{static_cast<unsigned char>(data[8 * i + b])} << (8 * b);
      }
      std::memcpy(&values[i], &bits, 8);
    }
  }
  return values;
}

// ---- encoding ----

// msgpack's packer writes into anything with write(const char*, size_t): append straight to the output.
struct ByteWriter {
  Bytes& out;
  void write(const char* data, std::size_t size) {
    const auto* begin = reinterpret_cast<const std::uint8_t*>(data);
    out.insert(out.end(), begin, begin + size);
  }
};

class Encoder {
 public:
  explicit Encoder(Bytes& out) : out_(out), writer_{out}, packer_(writer_) {}

  void header(MessageType type, std::size_t n_fields) {
    packer_.pack_array(4);
    string(kMagic);
    packer_.pack_int64(kSchemaVersion);
    packer_.pack_uint64(static_cast<std::uint64_t>(type));
    packer_.pack_map(static_cast<std::uint32_t>(n_fields));
  }
  void string(std::string_view text) {
    packer_.pack_str(static_cast<std::uint32_t>(text.size()));
    packer_.pack_str_body(text.data(), static_cast<std::uint32_t>(text.size()));
  }
  void key(const char* name) { string(name); }
  void field(const char* name, std::int64_t value) {
    key(name);
    packer_.pack_int64(value);
  }
  void field(const char* name, double value) {
    key(name);
    float64(value);
  }
  // Always a MessagePack float64 (0xcb + 8 big-endian bytes): msgpack-cxx's pack_double writes integral values
  // as integers, which would lose -0.0 and change the wire type.
  void float64(double value) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &value, 8);
    std::uint8_t bytes[9];
    bytes[0] = 0xcb;
    for (int b = 0; b < 8; ++b) bytes[1 + b] = static_cast<std::uint8_t>(bits >> (56 - 8 * b));
    out_.insert(out_.end(), bytes, bytes + 9);
  }
  void field(const char* name, std::string_view value) {
    key(name);
    string(value);
  }
  template <class T>
  void blob(const char* name, const std::vector<T>& values) {
    key(name);
    packer_.pack_bin(static_cast<std::uint32_t>(8 * values.size()));
    append_le(out_, values);  // the bin body follows its header directly
  }
  void bytes(const char* name, const std::vector<std::uint8_t>& values) {
    key(name);
    packer_.pack_bin(static_cast<std::uint32_t>(values.size()));
    out_.insert(out_.end(), values.begin(), values.end());
  }
  void energies(const char* name, const std::map<std::string, double>& values) {
    key(name);
    packer_.pack_map(static_cast<std::uint32_t>(values.size()));
    for (const auto& [label, value] : values) {
      string(label);
      float64(value);
    }
  }

 private:
  Bytes& out_;
  ByteWriter writer_;
  msgpack::packer<ByteWriter> packer_;
};

std::int64_t count_of(std::size_t n) { return static_cast<std::int64_t>(n); }

void encode_body(Encoder& e, const Hello& m) {
  e.header(Hello::kType, 5);
  e.field("participant", m.participant);
  e.field("role", to_string(m.role));
  e.field("schema_version", m.schema_version);
  e.field("config_hash", m.config_hash);
  e.field("process_id", m.process_id);
}
void encode_body(Encoder& e, const InterfacePoints& m) {
  e.header(InterfacePoints::kType, 4);
  e.field("dimension", m.dimension);
  e.field("n_points", count_of(m.n_points()));
  e.blob("x", m.x_m);
  e.blob("z", m.z_m);
}
void encode_body(Encoder& e, const InterfaceOperator& m) {
  e.header(InterfaceOperator::kType, 18);
  e.field("n_rows", m.n_rows);
  e.field("n_entries", count_of(m.n_entries()));
  e.blob("rows", m.rows);
  e.blob("cols", m.cols);
  e.blob("values", m.values);
  e.field("n_inner", m.n_inner);
  e.field("n_factor_entries", count_of(m.factor_values.size()));
  e.blob("factor_rows", m.factor_rows);
  e.blob("factor_cols", m.factor_cols);
  e.blob("factor_values", m.factor_values);
  e.blob("inner", m.inner);
  e.field("stable_dt", m.stable_dt_s);
  e.field("coarse_stable_dt", m.coarse_stable_dt_s);
  e.field("n_material_points", count_of(m.density_kg_per_m3.size()));
  e.blob("density", m.density_kg_per_m3);
  e.blob("lambda", m.lambda_Pa);
  e.blob("mu", m.mu_Pa);
  e.field("material_origin", m.material_origin);
}
void encode_body(Encoder& e, const CoverageQuery& m) {
  e.header(CoverageQuery::kType, 3);
  e.field("n_points", count_of(m.n_points()));
  e.blob("x", m.x_m);
  e.blob("z", m.z_m);
}
void encode_body(Encoder& e, const Coverage& m) {
  e.header(Coverage::kType, 2);
  e.field("n_points", count_of(m.covered.size()));
  e.bytes("covered", m.covered);
}
void encode_body(Encoder& e, const RunSettings& m) {
  e.header(RunSettings::kType, 5);
  e.field("time_step", m.time_step_s);
  e.field("n_steps", m.n_steps);
  e.field("energy_every", m.energy_every);
  e.field("start_level", m.start_level);
  e.field("time_step_ratio", m.time_step_ratio);
}
void encode_body(Encoder& e, const Checkpoint& m) {
  e.header(Checkpoint::kType, 2);
  e.field("level", m.level);
  e.field("stop", std::int64_t{m.stop ? 1 : 0});
}
void encode_body(Encoder& e, const CheckpointWritten& m) {
  e.header(CheckpointWritten::kType, 1);
  e.field("level", m.level);
}
template <class LevelMessage>
void encode_level_body(Encoder& e, const LevelMessage& m) {
  e.header(LevelMessage::kType, 4);
  e.field("level", m.level);
  e.field("time", m.time_s);
  e.field("n_values", count_of(m.values.size()));
  e.blob("values", m.values);
}
void encode_body(Encoder& e, const FreeAcceleration& m) { encode_level_body(e, m); }
void encode_body(Encoder& e, const Multipliers& m) { encode_level_body(e, m); }
void encode_body(Encoder& e, const EnergyReport& m) {
  e.header(EnergyReport::kType, 7);
  e.field("level", m.level);
  e.field("time", m.time_s);
  e.energies("energies", m.energies_J_per_m);
  e.field("n_values", count_of(m.interface_displacement_m.size()));
  e.blob("interface_displacement", m.interface_displacement_m);
  e.field("n_velocity_values", count_of(m.interface_velocity_m_per_s.size()));
  e.blob("interface_velocity", m.interface_velocity_m_per_s);
}
void encode_body(Encoder& e, const Abort& m) {
  e.header(Abort::kType, 1);
  e.field("reason", m.reason);
}
void encode_body(Encoder& e, const Goodbye& /*m*/) { e.header(Goodbye::kType, 0); }

// ---- decoding ----

const char* msgpack_type_name(msgpack::type::object_type type) {
  switch (type) {
    case msgpack::type::NIL:
      return "nil";
    case msgpack::type::BOOLEAN:
      return "boolean";
    case msgpack::type::POSITIVE_INTEGER:
      return "positive integer";
    case msgpack::type::NEGATIVE_INTEGER:
      return "negative integer";
    case msgpack::type::FLOAT32:
      return "float32";
    case msgpack::type::FLOAT64:
      return "float64";
    case msgpack::type::STR:
      return "str";
    case msgpack::type::BIN:
      return "bin";
    case msgpack::type::ARRAY:
      return "array";
    case msgpack::type::MAP:
      return "map";
    case msgpack::type::EXT:
      return "ext";
  }
  return "unknown";
}

msgpack::object_handle unpack_envelope(const Bytes& bytes, std::string_view sender) {
  const std::string_view what = "message";
  if (bytes.empty()) fail(what, sender, "empty buffer (0 bytes)");
  std::size_t offset = 0;
  msgpack::object_handle handle;
  try {
    // Every element takes at least one byte, so no valid count exceeds the buffer size: without these limits
    // a corrupted array header (0xdd ff ff ff ff) makes msgpack allocate ~100 GB before reading anything.
    const std::size_t n = bytes.size();
    const msgpack::unpack_limit limit(n, n, n, n, 0, kMaxDepth);
    handle = msgpack::unpack(reinterpret_cast<const char*>(bytes.data()), n, offset, nullptr, nullptr, limit);
  } catch (const msgpack::insufficient_bytes&) {
    fail(what, sender, "truncated: " + std::to_string(bytes.size()) + " bytes end inside a MessagePack value");
  } catch (const std::exception& error) {
    fail(what, sender, std::string("malformed MessagePack (") + error.what() + ")");
  }
  if (offset != bytes.size()) {
    fail(what, sender,
         std::to_string(bytes.size() - offset) + " trailing bytes after the envelope (" + std::to_string(offset) +
             " of " + std::to_string(bytes.size()) + " bytes used)");
  }
  return handle;
}

bool integer_value(const msgpack::object& o, std::int64_t& value) {
  if (o.type == msgpack::type::POSITIVE_INTEGER) {
    if (o.via.u64 > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) return false;
    value = static_cast<std::int64_t>(o.via.u64);
    return true;
  }
  if (o.type == msgpack::type::NEGATIVE_INTEGER) {
    value = o.via.i64;
    return true;
  }
  return false;
}

// Floats; integers are accepted too (a script may write `time = 0`, and many MessagePack libraries write an
// integral float as an integer).
bool real_value(const msgpack::object& o, double& value) {
  switch (o.type) {
    case msgpack::type::FLOAT32:
    case msgpack::type::FLOAT64:
      value = o.via.f64;
      return true;
    case msgpack::type::POSITIVE_INTEGER:
      value = static_cast<double>(o.via.u64);
      return true;
    case msgpack::type::NEGATIVE_INTEGER:
      value = static_cast<double>(o.via.i64);
      return true;
    default:
      return false;
  }
}

// Checks magic and returns the envelope's four elements; does not look at the version.
const msgpack::object* envelope_elements(const msgpack::object& root, std::string_view sender) {
  const std::string_view what = "message";
  if (root.type != msgpack::type::ARRAY || root.via.array.size != 4) {
    fail(what, sender,
         std::string("not a cosim envelope: expected an array [\"cosim\", version, type, body], got ") +
             (root.type == msgpack::type::ARRAY ? "an array of " + std::to_string(root.via.array.size) + " elements"
                                                : std::string("a ") + msgpack_type_name(root.type)));
  }
  const msgpack::object* items = root.via.array.ptr;
  if (items[0].type != msgpack::type::STR || std::string_view(items[0].via.str.ptr, items[0].via.str.size) != kMagic) {
    fail(what, sender, "not a cosim envelope: the first element is not the string \"cosim\"");
  }
  return items;
}

Header read_header(const msgpack::object* items, std::string_view sender) {
  const std::string_view what = "message";
  Header header;
  if (!integer_value(items[1], header.schema_version)) {
    fail(what, sender, std::string("schema version is a ") + msgpack_type_name(items[1].type) + ", not an integer");
  }
  if (items[2].type != msgpack::type::POSITIVE_INTEGER) {
    fail(what, sender, std::string("type tag is a ") + msgpack_type_name(items[2].type) + ", not a positive integer");
  }
  header.type_tag = items[2].via.u64;
  return header;
}

// The fields of one body map: each must be taken exactly once; leftovers are unknown fields.
class Body {
 public:
  Body(const msgpack::object& map, std::string_view type_name, std::string_view sender)
      : type_name_(type_name), sender_(sender) {
    if (map.type != msgpack::type::MAP) {
      error(std::string("body is a ") + msgpack_type_name(map.type) + ", expected a map of named fields");
    }
    for (std::uint32_t i = 0; i < map.via.map.size; ++i) {
      const msgpack::object_kv& kv = map.via.map.ptr[i];
      if (kv.key.type != msgpack::type::STR) {
        error(std::string("field name ") + std::to_string(i) + " is a " + msgpack_type_name(kv.key.type) +
              ", expected a str");
      }
      std::string_view name(kv.key.via.str.ptr, kv.key.via.str.size);
      for (const auto& field : fields_) {
        if (field.name == name) error("duplicate field '" + std::string(name) + "'");
      }
      fields_.push_back({name, &kv.val, false});
    }
  }

  [[noreturn]] void error(const std::string& what) const { fail(type_name_, sender_, what); }

  const msgpack::object& take(std::string_view name, msgpack::type::object_type expected, const char* expected_name) {
    const msgpack::object& value = take_any(name);
    if (value.type != expected) {
      error("field '" + std::string(name) + "' is a " + msgpack_type_name(value.type) + ", expected " + expected_name);
    }
    return value;
  }
  const msgpack::object& take_any(std::string_view name) {
    const auto found =
        std::find_if(fields_.begin(), fields_.end(), [name](const Field& field) { return field.name == name; });
    if (found == fields_.end()) error("missing field '" + std::string(name) + "'");
    found->taken = true;
    return *found->value;
  }

  std::int64_t integer(std::string_view name) {
    const msgpack::object& o = take_any(name);
    std::int64_t value = 0;
    if (!integer_value(o, value)) {
      error("field '" + std::string(name) + "' is a " + msgpack_type_name(o.type) + ", expected an integer (int64)");
    }
    return value;
  }
  double real(std::string_view name) {
    const msgpack::object& o = take_any(name);
    double value = 0.0;
    if (!real_value(o, value)) {
      error("field '" + std::string(name) + "' is a " + msgpack_type_name(o.type) + ", expected a float64");
    }
    return value;
  }
  std::string string(std::string_view name) {
    const msgpack::object& o = take(name, msgpack::type::STR, "a str");
    return std::string(o.via.str.ptr, o.via.str.size);
  }
  std::int64_t count(std::string_view name) {
    const std::int64_t n = integer(name);
    if (n < 0 || n > kMaxCount) {
      error("field '" + std::string(name) + "' = " + std::to_string(n) + " is outside [0, " +
            std::to_string(kMaxCount) + "]");
    }
    return n;
  }
  template <class T>
  std::vector<T> blob(std::string_view name, std::int64_t n, std::string_view count_name) {
    const msgpack::object& o = take(name, msgpack::type::BIN, "a bin blob of little-endian 8-byte values");
    const std::size_t size = o.via.bin.size;
    if (size % 8 != 0) {
      error("blob '" + std::string(name) + "' holds " + std::to_string(size) +
            " bytes, not a multiple of 8 (truncated or not 8-byte values)");
    }
    if (size / 8 != static_cast<std::size_t>(n)) {
      error("blob '" + std::string(name) + "' holds " + std::to_string(size / 8) + " values (" + std::to_string(size) +
            " bytes), but " + std::string(count_name) + " = " + std::to_string(n));
    }
    return load_le<T>(o.via.bin.ptr, size / 8);
  }
  std::vector<std::uint8_t> bytes(std::string_view name, std::int64_t n, std::string_view count_name) {
    const msgpack::object& o = take(name, msgpack::type::BIN, "a bin blob of one byte per value");
    if (o.via.bin.size != static_cast<std::size_t>(n)) {
      error("blob '" + std::string(name) + "' holds " + std::to_string(o.via.bin.size) + " bytes, but " +
            std::string(count_name) + " = " + std::to_string(n));
    }
    const auto* begin = reinterpret_cast<const std::uint8_t*>(o.via.bin.ptr);
    return std::vector<std::uint8_t>(begin, begin + o.via.bin.size);
  }
  std::map<std::string, double> energies(std::string_view name) {
    const msgpack::object& o = take(name, msgpack::type::MAP, "a map of str to float64");
    std::map<std::string, double> values;
    for (std::uint32_t i = 0; i < o.via.map.size; ++i) {
      const msgpack::object_kv& kv = o.via.map.ptr[i];
      if (kv.key.type != msgpack::type::STR) error("energy name " + std::to_string(i) + " is not a str");
      std::string label(kv.key.via.str.ptr, kv.key.via.str.size);
      double value = 0.0;
      if (!real_value(kv.val, value)) {
        error("energy '" + label + "' is a " + msgpack_type_name(kv.val.type) + ", expected a float64");
      }
      if (!values.emplace(label, value).second) error("duplicate energy '" + label + "'");
    }
    return values;
  }

  void finish() const {
    for (const auto& field : fields_) {
      if (!field.taken) error("unknown field '" + std::string(field.name) + "'");
    }
  }

 private:
  struct Field {
    std::string_view name;
    const msgpack::object* value;
    bool taken;
  };
  std::string_view type_name_;
  std::string_view sender_;
  std::vector<Field> fields_;
};

Role role_from_string(const std::string& text, const Body& body) {
  for (Role role : {Role::point_owner, Role::point_receiver, Role::coupler}) {
    if (text == to_string(role)) return role;
  }
  body.error("role '" + text + "' is not one of 'point_owner', 'point_receiver', 'coupler'");
}

Message decode_body(MessageType type, Body& b) {
  switch (type) {
    case MessageType::hello: {
      Hello m;
      m.participant = b.string("participant");
      m.role = role_from_string(b.string("role"), b);
      m.schema_version = b.integer("schema_version");
      m.config_hash = b.string("config_hash");
      m.process_id = b.integer("process_id");
      return m;
    }
    case MessageType::interface_points: {
      InterfacePoints m;
      m.dimension = b.integer("dimension");
      const std::int64_t n = b.count("n_points");
      m.x_m = b.blob<double>("x", n, "n_points");
      m.z_m = b.blob<double>("z", n, "n_points");
      return m;
    }
    case MessageType::interface_operator: {
      InterfaceOperator m;
      m.n_rows = b.integer("n_rows");
      const std::int64_t n = b.count("n_entries");
      m.rows = b.blob<std::int64_t>("rows", n, "n_entries");
      m.cols = b.blob<std::int64_t>("cols", n, "n_entries");
      m.values = b.blob<double>("values", n, "n_entries");
      m.n_inner = b.count("n_inner");
      const std::int64_t n_factor = b.count("n_factor_entries");
      m.factor_rows = b.blob<std::int64_t>("factor_rows", n_factor, "n_factor_entries");
      m.factor_cols = b.blob<std::int64_t>("factor_cols", n_factor, "n_factor_entries");
      m.factor_values = b.blob<double>("factor_values", n_factor, "n_factor_entries");
      m.inner = b.blob<double>("inner", m.n_inner, "n_inner");
      m.stable_dt_s = b.real("stable_dt");
      m.coarse_stable_dt_s = b.real("coarse_stable_dt");
      const std::int64_t n_points = b.count("n_material_points");
      m.density_kg_per_m3 = b.blob<double>("density", n_points, "n_material_points");
      m.lambda_Pa = b.blob<double>("lambda", n_points, "n_material_points");
      m.mu_Pa = b.blob<double>("mu", n_points, "n_material_points");
      m.material_origin = b.string("material_origin");
      return m;
    }
    case MessageType::coverage_query: {
      CoverageQuery m;
      const std::int64_t n = b.count("n_points");
      m.x_m = b.blob<double>("x", n, "n_points");
      m.z_m = b.blob<double>("z", n, "n_points");
      return m;
    }
    case MessageType::coverage: {
      Coverage m;
      const std::int64_t n = b.count("n_points");
      m.covered = b.bytes("covered", n, "n_points");
      return m;
    }
    case MessageType::run_settings: {
      RunSettings m;
      m.time_step_s = b.real("time_step");
      m.n_steps = b.integer("n_steps");
      m.energy_every = b.integer("energy_every");
      m.start_level = b.integer("start_level");
      m.time_step_ratio = b.integer("time_step_ratio");
      return m;
    }
    case MessageType::checkpoint: {
      Checkpoint m;
      m.level = b.integer("level");
      const std::int64_t stop = b.integer("stop");
      if (stop != 0 && stop != 1) b.error("stop = " + std::to_string(stop) + " must be 0 or 1");
      m.stop = stop == 1;
      return m;
    }
    case MessageType::checkpoint_written:
      return CheckpointWritten{b.integer("level")};
    case MessageType::free_acceleration:
    case MessageType::multipliers: {
      const std::int64_t level = b.integer("level");
      const double time_s = b.real("time");
      const std::int64_t n = b.count("n_values");
      std::vector<double> values = b.blob<double>("values", n, "n_values");
      if (type == MessageType::free_acceleration) return FreeAcceleration{level, time_s, std::move(values)};
      return Multipliers{level, time_s, std::move(values)};
    }
    case MessageType::energy_report: {
      EnergyReport m;
      m.level = b.integer("level");
      m.time_s = b.real("time");
      m.energies_J_per_m = b.energies("energies");
      const std::int64_t n = b.count("n_values");
      m.interface_displacement_m = b.blob<double>("interface_displacement", n, "n_values");
      const std::int64_t n_velocity = b.count("n_velocity_values");
      m.interface_velocity_m_per_s = b.blob<double>("interface_velocity", n_velocity, "n_velocity_values");
      return m;
    }
    case MessageType::abort:
      return Abort{b.string("reason")};
    case MessageType::goodbye:
      return Goodbye{};
  }
  b.error("unhandled type");  // unreachable: the tag was checked by the caller
}

bool is_known_tag(std::uint64_t tag) { return tag >= 1 && tag <= 13; }

}  // namespace

// ---- public functions ----

PeerAborted::PeerAborted(const std::string& sender, const std::string& reason)
    : ProtocolError((sender.empty() ? std::string("peer") : in_quotes(sender)) + " aborted the coupling: " + reason),
      sender_(sender),
      reason_(reason) {}

std::string to_string(MessageType type) {
  switch (type) {
    case MessageType::hello:
      return "Hello";
    case MessageType::interface_points:
      return "InterfacePoints";
    case MessageType::interface_operator:
      return "InterfaceOperator";
    case MessageType::free_acceleration:
      return "FreeAcceleration";
    case MessageType::multipliers:
      return "Multipliers";
    case MessageType::energy_report:
      return "EnergyReport";
    case MessageType::abort:
      return "Abort";
    case MessageType::goodbye:
      return "Goodbye";
    case MessageType::run_settings:
      return "RunSettings";
    case MessageType::checkpoint:
      return "Checkpoint";
    case MessageType::checkpoint_written:
      return "CheckpointWritten";
    case MessageType::coverage_query:
      return "CoverageQuery";
    case MessageType::coverage:
      return "Coverage";
  }
  return "MessageType(" + std::to_string(static_cast<unsigned>(type)) + ")";
}

std::string to_string(Role role) {
  switch (role) {
    case Role::point_owner:
      return "point_owner";
    case Role::point_receiver:
      return "point_receiver";
    case Role::coupler:
      return "coupler";
  }
  return "Role(" + std::to_string(static_cast<unsigned>(role)) + ")";
}

bool is_valid_name(std::string_view name) {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
           c == '.';
  });
}

void Hello::validate(std::string_view sender) const {
  const std::string type_name = to_string(kType);
  if (!is_valid_name(participant)) {
    fail(type_name, sender,
         "participant name '" + participant + "' must be 1 to " + std::to_string(kMaxNameLength) +
             " characters from [A-Za-z0-9_.-]");
  }
  if (schema_version != kSchemaVersion) {
    fail(type_name, sender,
         "participant '" + participant + "' declares schema version " + std::to_string(schema_version) +
             ", this build speaks version " + std::to_string(kSchemaVersion));
  }
  if (config_hash.size() != 16 || !std::all_of(config_hash.begin(), config_hash.end(), is_lower_hex)) {
    fail(type_name, sender, "config_hash '" + config_hash + "' is not 16 lowercase hex digits");
  }
  if (process_id < 0) fail(type_name, sender, "process_id = " + std::to_string(process_id) + " is negative");
}

void InterfacePoints::validate(std::string_view sender) const {
  const std::string type_name = to_string(kType);
  if (dimension != 2) {
    fail(type_name, sender, "dimension = " + std::to_string(dimension) + ", only 2 (x, z plane strain) is supported");
  }
  if (x_m.size() != z_m.size()) {
    fail(type_name, sender,
         "x has " + std::to_string(x_m.size()) + " coordinates but z has " + std::to_string(z_m.size()));
  }
  if (x_m.empty()) fail(type_name, sender, "no interface points (n_points = 0)");
  check_finite(x_m, "x", type_name, sender);
  check_finite(z_m, "z", type_name, sender);
}

void InterfaceOperator::validate(std::string_view sender) const {
  const std::string type_name = to_string(kType);
  if (n_rows < 2 || n_rows % 2 != 0 || n_rows > kMaxCount) {
    fail(type_name, sender,
         "n_rows = " + std::to_string(n_rows) + " must be 2 x n_points (even, >= 2, <= " + std::to_string(kMaxCount) +
             ")");
  }
  if (rows.size() != values.size() || cols.size() != values.size()) {
    fail(type_name, sender,
         "triplet arrays differ in length: rows " + std::to_string(rows.size()) + ", cols " +
             std::to_string(cols.size()) + ", values " + std::to_string(values.size()));
  }
  std::vector<std::pair<std::int64_t, double>> diagonal;
  for (std::size_t k = 0; k < values.size(); ++k) {
    const std::int64_t r = rows[k];
    const std::int64_t c = cols[k];
    if (r < 0 || r >= n_rows || c < 0 || c >= n_rows) {
      fail(type_name, sender,
           "entry " + std::to_string(k) + " (row " + std::to_string(r) + ", col " + std::to_string(c) +
               ") is outside [0, n_rows = " + std::to_string(n_rows) + ")");
    }
    if (r == c) diagonal.emplace_back(r, values[k]);
  }
  check_finite(values, "values", type_name, sender);
  if (n_inner < 0 || n_inner > kMaxCount || inner.size() != static_cast<std::size_t>(n_inner)) {
    fail(type_name, sender,
         "n_inner = " + std::to_string(n_inner) + " with " + std::to_string(inner.size()) + " inner values");
  }
  if (factor_rows.size() != factor_values.size() || factor_cols.size() != factor_values.size()) {
    fail(type_name, sender,
         "factor triplet arrays differ in length: rows " + std::to_string(factor_rows.size()) + ", cols " +
             std::to_string(factor_cols.size()) + ", values " + std::to_string(factor_values.size()));
  }
  for (std::size_t k = 0; k < factor_values.size(); ++k) {
    if (factor_rows[k] < 0 || factor_rows[k] >= n_rows || factor_cols[k] < 0 || factor_cols[k] >= n_inner) {
      fail(type_name, sender,
           "factor entry " + std::to_string(k) + " (row " + std::to_string(factor_rows[k]) + ", col " +
               std::to_string(factor_cols[k]) + ") is outside [0, n_rows = " + std::to_string(n_rows) +
               ") x [0, n_inner = " + std::to_string(n_inner) + ")");
    }
  }
  check_finite(factor_values, "factor_values", type_name, sender);
  check_finite(inner, "inner", type_name, sender);
  for (std::size_t k = 0; k < inner.size(); ++k) {
    if (inner[k] < 0.0) {
      fail(type_name, sender, "inner[" + std::to_string(k) + "] = " + format_double(inner[k]) +
                                  " m/kg is negative; B diag(d) B^T is positive semi-definite");
    }
  }
  // H_i = C_i M_i⁻¹ C_iᵀ is positive semi-definite, so every (summed) diagonal entry is >= 0.
  std::sort(diagonal.begin(), diagonal.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t k = 0; k < diagonal.size();) {
    double sum = 0.0;
    std::size_t end = k;
    for (; end < diagonal.size() && diagonal[end].first == diagonal[k].first; ++end) sum += diagonal[end].second;
    if (sum < 0.0) {
      fail(type_name, sender,
           "diagonal entry H(" + std::to_string(diagonal[k].first) + ", " + std::to_string(diagonal[k].first) +
               ") = " + format_double(sum) + " m/kg is negative; C M^-1 C^T is positive semi-definite");
    }
    k = end;
  }
  if (!std::isfinite(stable_dt_s) || stable_dt_s <= 0.0) {
    fail(type_name, sender, "stable_dt_s = " + format_double(stable_dt_s) + " s must be finite and > 0");
  }
  if (!std::isfinite(coarse_stable_dt_s) || coarse_stable_dt_s < 0.0) {
    fail(type_name, sender,
         "coarse_stable_dt_s = " + format_double(coarse_stable_dt_s) + " s must be finite and >= 0 (0: no step of its own)");
  }
  const auto n_points = static_cast<std::size_t>(n_rows / 2);
  const std::size_t n_material = density_kg_per_m3.size();
  if ((n_material != 0 && n_material != n_points) || lambda_Pa.size() != n_material || mu_Pa.size() != n_material) {
    fail(type_name, sender,
         "the material arrays have " + std::to_string(density_kg_per_m3.size()) + ", " +
             std::to_string(lambda_Pa.size()) + " and " + std::to_string(mu_Pa.size()) +
             " entries; expected one per interface point, n_rows / 2 = " + std::to_string(n_points) +
             " (or none: no continuum)");
  }
  for (std::size_t k = 0; k < n_material; ++k) {
    const double rho = density_kg_per_m3[k], lambda = lambda_Pa[k], mu = mu_Pa[k];
    if (!(std::isfinite(rho) && std::isfinite(lambda) && std::isfinite(mu) && rho > 0.0 && mu > 0.0 &&
          lambda + mu > 0.0)) {
      fail(type_name, sender,
           "material at interface point " + std::to_string(k) + ": density " + format_double(rho) + " kg/m^3, lambda " +
               format_double(lambda) + " Pa, mu " + format_double(mu) +
               " Pa; expected finite values with density > 0, mu > 0 and lambda + mu > 0");
    }
  }
}

void CoverageQuery::validate(std::string_view sender) const {
  const std::string type_name = to_string(kType);
  if (x_m.size() != z_m.size()) {
    fail(type_name, sender,
         "x has " + std::to_string(x_m.size()) + " coordinates but z has " + std::to_string(z_m.size()));
  }
  check_finite(x_m, "x", type_name, sender);
  check_finite(z_m, "z", type_name, sender);
}

void Coverage::validate(std::string_view sender) const {
  for (std::size_t k = 0; k < covered.size(); ++k) {
    if (covered[k] > 1) {
      fail(to_string(kType), sender,
           "covered[" + std::to_string(k) + "] = " + std::to_string(covered[k]) + " must be 0 or 1");
    }
  }
}

void RunSettings::validate(std::string_view sender) const {
  const std::string type_name = to_string(kType);
  if (!std::isfinite(time_step_s) || time_step_s <= 0.0) {
    fail(type_name, sender, "time_step_s = " + format_double(time_step_s) + " s must be finite and > 0");
  }
  if (n_steps < 1) fail(type_name, sender, "n_steps = " + std::to_string(n_steps) + " must be >= 1");
  if (energy_every < 0) {
    fail(type_name, sender, "energy_every = " + std::to_string(energy_every) + " must be >= 0 (0: no EnergyReports)");
  }
  if (start_level < 0 || start_level >= n_steps) {
    fail(type_name, sender,
         "start_level = " + std::to_string(start_level) + " must be >= 0 and < n_steps = " + std::to_string(n_steps));
  }
  if (time_step_ratio < 1) {
    fail(type_name, sender, "time_step_ratio = " + std::to_string(time_step_ratio) + " must be >= 1");
  }
  if (n_steps % time_step_ratio != 0 || start_level % time_step_ratio != 0 || energy_every % time_step_ratio != 0) {
    fail(type_name, sender,
         "n_steps = " + std::to_string(n_steps) + ", start_level = " + std::to_string(start_level) +
             " and energy_every = " + std::to_string(energy_every) + " must be multiples of time_step_ratio = " +
             std::to_string(time_step_ratio) + " (the participant's own steps end there)");
  }
}

void Checkpoint::validate(std::string_view sender) const {
  if (level < 1) fail(to_string(kType), sender, "level = " + std::to_string(level) + " must be >= 1");
}

void CheckpointWritten::validate(std::string_view sender) const {
  if (level < 1) fail(to_string(kType), sender, "level = " + std::to_string(level) + " must be >= 1");
}

void FreeAcceleration::validate(std::string_view sender) const {
  check_level_vector(level, time_s, values, "values", false, to_string(kType), sender);
}

void Multipliers::validate(std::string_view sender) const {
  check_level_vector(level, time_s, values, "values", false, to_string(kType), sender);
}

void EnergyReport::validate(std::string_view sender) const {
  const std::string type_name = to_string(kType);
  check_level_vector(level, time_s, interface_displacement_m, "interface_displacement_m", true, type_name, sender);
  check_level_vector(level, time_s, interface_velocity_m_per_s, "interface_velocity_m_per_s", true, type_name, sender);
  if (!interface_velocity_m_per_s.empty() && interface_velocity_m_per_s.size() != interface_displacement_m.size()) {
    fail(type_name, sender,
         "interface_velocity has " + std::to_string(interface_velocity_m_per_s.size()) + " values and "
         "interface_displacement " + std::to_string(interface_displacement_m.size()) + "; expected as many (or none)");
  }
  for (const auto& [name, value] : energies_J_per_m) {
    if (!is_valid_name(name)) fail(type_name, sender, "energy name '" + name + "' must be 1 to 64 of [A-Za-z0-9_.-]");
    if (!std::isfinite(value)) {
      fail(type_name, sender, "energy '" + name + "' = " + format_double(value) + " J/m is not finite");
    }
  }
}

void Abort::validate(std::string_view sender) const {
  if (reason.empty()) fail(to_string(kType), sender, "empty reason");
}

MessageType type_of(const Message& message) {
  return std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kType; }, message);
}

Header peek_header(const Bytes& bytes, std::string_view sender) {
  msgpack::object_handle handle = unpack_envelope(bytes, sender);
  return read_header(envelope_elements(handle.get(), sender), sender);
}

Bytes encode(const Message& message) {
  std::visit([](const auto& m) { m.validate(); }, message);
  Bytes out;
  Encoder encoder(out);
  std::visit([&encoder](const auto& m) { encode_body(encoder, m); }, message);
  return out;
}

Message decode(const Bytes& bytes, std::string_view sender) {
  msgpack::object_handle handle = unpack_envelope(bytes, sender);
  const msgpack::object* items = envelope_elements(handle.get(), sender);
  const Header header = read_header(items, sender);
  const std::string type_name = is_known_tag(header.type_tag)
                                    ? to_string(static_cast<MessageType>(header.type_tag))
                                    : "message with type tag " + std::to_string(header.type_tag);
  if (header.schema_version != kSchemaVersion) {
    fail(type_name, sender,
         "schema version " + std::to_string(header.schema_version) + ", this build speaks version " +
             std::to_string(kSchemaVersion) + " (build both sides from the same protocol.hpp)");
  }
  if (!is_known_tag(header.type_tag)) fail(type_name, sender, "unknown type tag (known: 1 to 13)");
  const auto type = static_cast<MessageType>(header.type_tag);
  Body body(items[3], type_name, sender);
  Message message = decode_body(type, body);
  body.finish();
  std::visit([sender](const auto& m) { m.validate(sender); }, message);
  return message;
}

template <class T>
T decode_as(const Bytes& bytes, std::string_view sender, std::string_view context) {
  Message message = decode(bytes, sender);
  if (auto* wanted = std::get_if<T>(&message)) return std::move(*wanted);
  if constexpr (!std::is_same_v<T, Abort>) {
    if (auto* abort = std::get_if<Abort>(&message)) throw PeerAborted(std::string(sender), abort->reason);
  }
  std::string text = "protocol error: expected " + to_string(T::kType);
  if (!context.empty()) text += " " + std::string(context);
  if (!sender.empty()) text += " from " + in_quotes(sender);
  throw ProtocolError(text + ", got " + to_string(type_of(message)));
}

template <class T>
T decode_level(const Bytes& bytes, std::string_view sender, std::int64_t expected_level, std::size_t expected_n_rows) {
  static_assert(std::is_same_v<T, FreeAcceleration> || std::is_same_v<T, Multipliers>);
  T message = decode_as<T>(bytes, sender, "for level " + std::to_string(expected_level));
  const std::string type_name = to_string(T::kType);
  if (message.level != expected_level) {
    fail(type_name, sender,
         "level " + std::to_string(message.level) + " arrived while level " + std::to_string(expected_level) +
             " was expected (the two sides are out of step)");
  }
  if (message.values.size() != expected_n_rows) {
    fail(type_name, sender,
         "level " + std::to_string(message.level) + ": " + std::to_string(message.values.size()) +
             " values, expected n_rows = " + std::to_string(expected_n_rows) + " (2 x n_points)");
  }
  return message;
}

template Hello decode_as<Hello>(const Bytes&, std::string_view, std::string_view);
template InterfacePoints decode_as<InterfacePoints>(const Bytes&, std::string_view, std::string_view);
template InterfaceOperator decode_as<InterfaceOperator>(const Bytes&, std::string_view, std::string_view);
template FreeAcceleration decode_as<FreeAcceleration>(const Bytes&, std::string_view, std::string_view);
template Multipliers decode_as<Multipliers>(const Bytes&, std::string_view, std::string_view);
template EnergyReport decode_as<EnergyReport>(const Bytes&, std::string_view, std::string_view);
template Abort decode_as<Abort>(const Bytes&, std::string_view, std::string_view);
template Goodbye decode_as<Goodbye>(const Bytes&, std::string_view, std::string_view);
template RunSettings decode_as<RunSettings>(const Bytes&, std::string_view, std::string_view);
template Checkpoint decode_as<Checkpoint>(const Bytes&, std::string_view, std::string_view);
template CheckpointWritten decode_as<CheckpointWritten>(const Bytes&, std::string_view, std::string_view);
template CoverageQuery decode_as<CoverageQuery>(const Bytes&, std::string_view, std::string_view);
template Coverage decode_as<Coverage>(const Bytes&, std::string_view, std::string_view);
template FreeAcceleration decode_level<FreeAcceleration>(const Bytes&, std::string_view, std::int64_t, std::size_t);
template Multipliers decode_level<Multipliers>(const Bytes&, std::string_view, std::int64_t, std::size_t);

}  // namespace cosim::protocol
