#pragma once
// The coupling protocol: every message exchanged by sem_solver, dem_solver and coupler, defined once.
//
// Exchange (docs/PROTOCOL.md has the full description, enough to write a participant in another language):
//   setup     participant -> coupler  Hello; coupler -> participant  Hello (after every participant passed the
//             checks) or Abort; point owner -> coupler  CoverageQuery; coupler -> point receiver  the same;
//             point receiver -> coupler  Coverage; coupler -> point owner  the same; point owner -> coupler
//             InterfacePoints; coupler -> point receiver  the same InterfacePoints; participant -> coupler
//             InterfaceOperator (H_i, its stable time step and its material at the points; the coupler refuses
//             materials that differ); coupler -> participant  RunSettings (the common time step and the number
//             of steps).
//   each time level participant -> coupler  FreeAcceleration g_i = C_i ã_i; coupler -> participant  Multipliers Λ
//             with (H_1 + H_2) Λ = g_1 + g_2; optionally participant -> coupler  EnergyReport.
//   end       participant -> coupler  Goodbye; either side, at any time, on an error  Abort.
//
// Units: SI, two-dimensional plane strain, so "per unit thickness" (per metre out of plane) where it applies.
// Interface vectors have n_rows = 2 n_points entries, interleaved by point: entry 2k is the x component at
// point k, entry 2k+1 the z component.
//
// Encoding (MessagePack): an envelope [ "cosim", schema_version, type tag, body map ]; float64 and int64
// arrays are one `bin` blob each (little-endian), with their count sent separately and checked. `encode`
// validates before writing and `decode` validates right after reading: a message that leaves or enters a
// process always satisfies `validate()`. Errors are `ProtocolError`s naming the message type, the sender and
// what is wrong.
//
// This header does not include msgpack: only protocol.cpp does.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "cosim/runtime/bytes.hpp"
#include "cosim/common/error.hpp"

namespace cosim::protocol {

/// Version of the message schema. Bump it whenever a field, a unit or the meaning of a message changes.
/// The envelope layout [magic, version, type, body] itself never changes, so every version can read the
/// version of every other and refuse it with a clear message.
/// 2: checkpoints (Checkpoint, CheckpointWritten, start_level); 3: CoverageQuery, Coverage, and in
/// InterfaceOperator the material at the interface points and the factored part B diag(d) Bᵀ; 4: the time level
/// a message belongs to is the field `level` (was `step`) in FreeAcceleration, Multipliers, EnergyReport,
/// Checkpoint and CheckpointWritten (a step advances from one level to the next).
inline constexpr std::int64_t kSchemaVersion = 5;

/// First element of every envelope.
inline constexpr std::string_view kMagic = "cosim";

/// A message that cannot be decoded or violates its invariants; also an unexpected message type.
class ProtocolError : public cosim::Error {
 public:
  using cosim::Error::Error;
};

/// An Abort message arrived where another message was expected. `reason()` is the peer's own text.
class PeerAborted : public ProtocolError {
 public:
  PeerAborted(const std::string& sender, const std::string& reason);
  const std::string& sender() const { return sender_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string sender_;
  std::string reason_;
};

/// Wire tags (the third element of the envelope). Values are part of the schema: never reuse one.
enum class MessageType : std::uint8_t {
  hello = 1,
  interface_points = 2,
  interface_operator = 3,
  free_acceleration = 4,
  multipliers = 5,
  energy_report = 6,
  abort = 7,
  goodbye = 8,
  run_settings = 9,
  checkpoint = 10,
  checkpoint_written = 11,
  coverage_query = 12,
  coverage = 13,
};

/// "Hello", "InterfacePoints", ... (the struct names); "MessageType(<n>)" for an unknown value.
std::string to_string(MessageType type);

/// What a process is in the coupling. On the wire: the strings "point_owner", "point_receiver", "coupler".
enum class Role : std::uint8_t {
  point_owner,     ///< Defines the interface points and sends them (the DEM: multipliers sit on its particles).
  point_receiver,  ///< Receives the points from the coupler and interpolates at them (the SEM).
  coupler,         ///< Sums and factorises H and solves for the multipliers.
};

std::string to_string(Role role);

/// Maximum length of a participant name (it is also the ZeroMQ routing id).
inline constexpr std::size_t kMaxNameLength = 64;

/// True if `name` is 1..kMaxNameLength characters from [A-Za-z0-9_.-].
bool is_valid_name(std::string_view name);

/// First message of each side. A participant sends it to the coupler first; the coupler answers with its own
/// Hello once every expected participant passed the checks (see session.hpp).
struct Hello {
  static constexpr MessageType kType = MessageType::hello;
  std::string participant;                       ///< Sender's name, [A-Za-z0-9_.-], 1..64 characters.
  Role role = Role::point_owner;                 ///< Sender's role.
  std::int64_t schema_version = kSchemaVersion;  ///< Must equal the envelope's version.
  std::string config_hash;                       ///< 16 lowercase hex digits, see configuration_hash() in session.hpp.
  std::int64_t process_id = 0;                   ///< Operating-system process id of the sender (diagnostics), >= 0.

  /// Throws ProtocolError naming `sender` (if not empty) when an invariant is violated.
  void validate(std::string_view sender = {}) const;
};

/// Interface points, sent by the point owner; the coupler forwards the same message to the point receiver.
struct InterfacePoints {
  static constexpr MessageType kType = MessageType::interface_points;
  std::int64_t dimension = 2;  ///< Spatial dimension; only 2 (x horizontal, z vertical, plane strain).
  std::vector<double> x_m;     ///< Horizontal coordinate of each point, m. Length n_points >= 1.
  std::vector<double> z_m;     ///< Vertical coordinate of each point, m. Same length as x_m.

  std::size_t n_points() const { return x_m.size(); }
  /// Length of every interface vector: `dimension` components per point, interleaved (x, z of point 0, ...). The
  /// messages of the time levels take their lengths from here, so only this message knows the dimension.
  std::size_t n_rows() const { return static_cast<std::size_t>(std::max<std::int64_t>(dimension, 0)) * x_m.size(); }
  void validate(std::string_view sender = {}) const;
};

/// Points where the point owner asks whether the point receiver's model is present, sent by the point owner first
/// in the set-up; the coupler forwards it to the point receiver. The DEM asks about its particles and link
/// midpoints deeper than the bridging band (where the SEM has its hole, except in the elements that straddle Γ1:
/// partition_of_unity.hpp). May hold no point (then the answer holds none either).
struct CoverageQuery {
  static constexpr MessageType kType = MessageType::coverage_query;
  std::vector<double> x_m;  ///< Horizontal coordinate of each point, m. Length n_points >= 0.
  std::vector<double> z_m;  ///< Vertical coordinate of each point, m. Same length as x_m.

  std::size_t n_points() const { return x_m.size(); }
  void validate(std::string_view sender = {}) const;
};

/// The point receiver's answer to CoverageQuery, forwarded by the coupler to the point owner: covered[k] is 1 when
/// the receiver's model (the SEM's mesh with its hole) contains point k, 0 otherwise.
struct Coverage {
  static constexpr MessageType kType = MessageType::coverage;
  std::vector<std::uint8_t> covered;  ///< 0 or 1 per queried point, in the query's order.

  void validate(std::string_view sender = {}) const;
};

/// The interface mass operator H_i = C_i M_i⁻¹ C_iᵀ of one participant, plus its stable time step and the material
/// it models at the interface points (the coupler checks that both participants model the same medium there).
///
/// H_i maps interface forces per unit thickness (N/m) to interface accelerations (m/s²): its unit is
/// (m/s²)/(N/m) = m/kg (M_i is a mass per unit thickness, kg/m). It is symmetric positive semi-definite.
/// H_i = A + B diag(d) Bᵀ: an explicit part A and an optional factored part (n_inner > 0).
/// A: triplets of the FULL matrix, both triangles: an off-diagonal entry appears as (r, c) and as (c, r).
/// This costs the setup message a factor < 2 and lets the coupler check that every H_i it receives is
/// symmetric (validate() does not: that needs a tolerance, which the coupler owns). Duplicate (row, col)
/// entries are allowed and are summed, as in finite-element assembly. Indices are 0-based, in [0, n_rows).
/// B: n_rows × n_inner triplets (duplicates summed), d: n_inner values ≥ 0 (m/kg): a participant whose H_i is
/// C_i M_i⁻¹ C_iᵀ sends B = C_i and d = the diagonal of M_i⁻¹ instead of the product (the SEM: fewer entries,
/// and the coupler solves through the small inner system; coupler/condensed_system.hpp).
struct InterfaceOperator {
  static constexpr MessageType kType = MessageType::interface_operator;
  std::int64_t n_rows = 0;         ///< Matrix size: 2 × n_points, >= 2 and even.
  std::vector<std::int64_t> rows;  ///< Row index of each stored entry, 0-based.
  std::vector<std::int64_t> cols;  ///< Column index of each stored entry, 0-based.
  std::vector<double> values;      ///< H_i entries, m/kg. Finite; the summed diagonal is >= 0.
  std::int64_t n_inner = 0;                ///< Columns of B; 0: no factored part.
  std::vector<std::int64_t> factor_rows;   ///< Row of each entry of B, in [0, n_rows).
  std::vector<std::int64_t> factor_cols;   ///< Column of each entry of B, in [0, n_inner).
  std::vector<double> factor_values;       ///< B entries (dimensionless for interpolation weights). Finite.
  std::vector<double> inner;               ///< d, n_inner entries, m/kg. Finite, >= 0.
  double stable_dt_s = 0.0;        ///< Largest stable time step of the sender, s. Finite, > 0.
  /// The largest stable step of the part of the sender's model that can take steps of its own, longer than the
  /// level step (the SEM's local time stepping: its elements away from the interface), s; 0: the sender steps
  /// at every level. Finite, >= 0. Asked for only when [coupling] time_step_ratio is not 1 (else 0).
  double coarse_stable_dt_s = 0.0;
  /// The sender's material at each interface point (n_rows / 2 entries each, or none when the sender models no
  /// continuum there, e.g. point masses): density ρ > 0 (kg/m³) and the Lamé parameters λ, μ (Pa) with μ > 0 and
  /// λ + μ > 0 (plane strain). Finite. On the wire: n_material_points and the blobs density, lambda, mu.
  std::vector<double> density_kg_per_m3;
  std::vector<double> lambda_Pa;
  std::vector<double> mu_Pa;
  /// Where the sender's material comes from, for the coupler's message (e.g. "run.toml:40:1 [sem.material]").
  std::string material_origin;

  std::size_t n_entries() const { return values.size(); }
  void validate(std::string_view sender = {}) const;
};

/// The coupler's decision after setup, sent to every participant once both InterfaceOperators arrived: every
/// participant runs with the same time step for the same number of steps, starting at rest at t = 0 or, on a
/// restart, from its checkpoint of time level start_level.
struct RunSettings {
  static constexpr MessageType kType = MessageType::run_settings;
  double time_step_s = 0.0;  ///< dt, s. Finite, > 0 (the coupler keeps it <= every participant's stable_dt_s).
  std::int64_t n_steps = 0;  ///< Steps to run: time levels 0 .. n_steps are exchanged. >= 1.
  /// A participant sends an EnergyReport at level 0, at every level k with k % energy_every == 0 and at the
  /// last level k = n_steps. 0: no EnergyReports. >= 0.
  std::int64_t energy_every = 0;
  /// 0: a fresh start (level 0 is exchanged). k >= 1: resume after time level k from the participant's own
  /// checkpoint of level k; levels k+1 .. n_steps are exchanged. 0 <= start_level < n_steps.
  std::int64_t start_level = 0;
  /// Levels per step of the receiving participant (each model at its own time step): 1, it steps at every level;
  /// r > 1, it takes one step of its own (its coarse part) every r levels, and its EnergyReports, checkpoints
  /// and the run's end fall on those levels (n_steps, start_level and energy_every are multiples of r). >= 1.
  std::int64_t time_step_ratio = 1;

  void validate(std::string_view sender = {}) const;
};

/// g_i = C_i ã_i: the sender's interface acceleration predicted without interface force, for one step.
struct FreeAcceleration {
  static constexpr MessageType kType = MessageType::free_acceleration;
  std::int64_t level = 0;      ///< Time level k, >= 0 (t = k dt; 0: the initial acceleration, k >= 1: after the step to k dt).
  double time_s = 0.0;         ///< Time at which the accelerations apply, s. Finite.
  std::vector<double> values;  ///< g_i, m/s², length n_rows. Finite.

  void validate(std::string_view sender = {}) const;
};

/// Λ with (H_1 + H_2) Λ = g_1 + g_2, broadcast by the coupler to every participant after each step's
/// FreeAcceleration messages. Participant i applies the interface force −C_iᵀ Λ (the sign convention makes
/// C_1 Ü_1 + C_2 Ü_2 = 0 with Ü_i = ã_i − M_i⁻¹ C_iᵀ Λ).
struct Multipliers {
  static constexpr MessageType kType = MessageType::multipliers;
  std::int64_t level = 0;      ///< Time level, equal to the FreeAcceleration's it answers.
  double time_s = 0.0;         ///< Same time as the FreeAcceleration messages, s.
  std::vector<double> values;  ///< Λ, interface force per unit thickness, N/m, length n_rows. Finite.

  void validate(std::string_view sender = {}) const;
};

/// Energy bookkeeping of one participant after a step, for the coupler's global energy balance and the
/// interface drift check (C_1 U_1 + C_2 U_2 should stay at round-off).
struct EnergyReport {
  static constexpr MessageType kType = MessageType::energy_report;
  std::int64_t level = 0;  ///< Time level at which the energies are evaluated, >= 0.
  double time_s = 0.0;    ///< Time of the evaluation, s. Finite.
  /// Named energies per unit thickness, J/m, e.g. "kinetic", "strain", "source_work", "absorbed",
  /// "multiplier_work". Names are non-empty [A-Za-z0-9_.-]; values finite.
  std::map<std::string, double> energies_J_per_m;
  /// C_i U_i, the sender's interface displacement, m, length n_rows (or empty when not reported). Finite.
  std::vector<double> interface_displacement_m;
  /// C_i V_i, the sender's interface velocity, m/s, length n_rows (or empty when not reported). Finite.
  std::vector<double> interface_velocity_m_per_s;

  void validate(std::string_view sender = {}) const;
};

/// Stop now: the sender met an error it cannot recover from. Sent by `main()` to its peers before exiting.
struct Abort {
  static constexpr MessageType kType = MessageType::abort;
  std::string reason;  ///< Human-readable cause (the text of the exception), non-empty.

  void validate(std::string_view sender = {}) const;
};

/// Sent by the coupler just before the Multipliers of time level `level`: once the participant has finished that
/// level (corrected, and sent its EnergyReport if one is due), it writes a checkpoint of level `level` and
/// answers CheckpointWritten. With `stop`, it then says Goodbye and ends (SIGINT/SIGTERM to the coupler).
struct Checkpoint {
  static constexpr MessageType kType = MessageType::checkpoint;
  std::int64_t level = 0;  ///< Time level of the checkpoint, >= 1.
  bool stop = false;      ///< End the run after writing it.

  void validate(std::string_view sender = {}) const;
};

/// The participant's answer to Checkpoint: its checkpoint of level `level` is complete on disk (renamed into
/// place), so the coupler may commit its own.
struct CheckpointWritten {
  static constexpr MessageType kType = MessageType::checkpoint_written;
  std::int64_t level = 0;  ///< >= 1, the Checkpoint's.

  void validate(std::string_view sender = {}) const;
};

/// Orderly end of a participant's run; it sends nothing afterwards and may close its connection.
struct Goodbye {
  static constexpr MessageType kType = MessageType::goodbye;
  void validate(std::string_view /*sender*/ = {}) const {}
};

using Message = std::variant<Hello, InterfacePoints, InterfaceOperator, RunSettings, FreeAcceleration, Multipliers,
                             EnergyReport, Abort, Goodbye, Checkpoint, CheckpointWritten, CoverageQuery, Coverage>;

MessageType type_of(const Message& message);

/// The envelope's header, readable for every schema version (used to report version mismatches).
struct Header {
  std::int64_t schema_version = 0;
  std::uint64_t type_tag = 0;  ///< Raw tag; may be outside MessageType for a foreign or newer sender.
};

/// Reads only magic, version and type tag. Throws ProtocolError if the bytes are not a cosim envelope.
Header peek_header(const Bytes& bytes, std::string_view sender = {});

/// Validates `message`, then encodes it (throws ProtocolError, without a sender, if invalid).
Bytes encode(const Message& message);

/// Decodes and validates one message. `sender` (the transport's peer name) only appears in error texts.
/// Throws ProtocolError on malformed or truncated bytes, trailing bytes, a wrong magic, a schema version
/// other than kSchemaVersion, an unknown type tag, missing/unknown/duplicate fields, a field of the wrong
/// MessagePack type, a blob whose length disagrees with its count, or a failed validate().
Message decode(const Bytes& bytes, std::string_view sender = {});

/// Decodes a message that must be of type T. `context` completes the error text, e.g. "for level 12":
/// "expected FreeAcceleration for level 12 from 'sem', got Multipliers". An Abort where T was expected
/// throws PeerAborted carrying the peer's reason (unless T is Abort).
template <class T>
T decode_as(const Bytes& bytes, std::string_view sender = {}, std::string_view context = {});

/// decode_as<T> for the messages of every time level (FreeAcceleration, Multipliers), plus: the level must equal
/// `expected_level` and the length must equal `expected_n_rows`.
template <class T>
T decode_level(const Bytes& bytes, std::string_view sender, std::int64_t expected_level, std::size_t expected_n_rows);

}  // namespace cosim::protocol
