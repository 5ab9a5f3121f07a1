#pragma once
// The shared part of a coupled configuration file, read identically by the coupler and every participant:
//
//   [coupling]
//   duration = 1.5            # s
//   dt = "auto"               # or s: "auto" is safety_factor x the smallest participant stable step
//   safety_factor = 0.9
//   energy_every = 10         # time levels between energy reports
//   url = "auto"              # "auto": ipc:///tmp/cosim-<run>.ipc; or tcp://127.0.0.1:PORT, inproc-hub://NAME
//   setup_timeout = 60.0      # s, handshake and setup messages
//   step_timeout = 30.0       # s, one exchange
//   checkpoint_every = 0      # time levels between checkpoints (0: none); every participant and the coupler
//   checkpoint_minutes = 0.0  # write one at the same level: also every this many minutes of wall time (0: no)
//   heartbeat_interval = 0.2  # s, ZeroMQ PING interval (>= 1 ms), on the coupler's and every participant's socket
//   heartbeat_timeout = 0.8   # s, > heartbeat_interval: a peer silent this long is lost (dead host, SIGSTOP);
//                             # detected within about timeout + interval, whether or not a message is due
//
//   [coupling.security]       # optional; ZeroMQ transports only (the in-process one ignores it)
//   mode = "none"             # "none" (default): no keys, loopback tcp and ipc only; "curve": CurveZMQ
//   allow_remote_without_curve = false   # mode "none": let the coupler bind a non-loopback tcp address
//                             # anyway (no authentication, no encryption: a trusted private network only)
//   # mode = "curve": the files `coupler keygen DIR NAME...` writes; paths relative to this file's directory
//   coupler_public_key = "keys/coupler.public"      # read by every participant
//   coupler_secret_key = "keys/coupler.secret"      # read by the coupler only (mode 0600)
//   participant_secret_key = "keys/{name}.secret"   # read by each participant, {name}: its name (mode 0600)
//   authorized_keys = "keys"  # read by the coupler: a directory holding <name>.public for every participant;
//                             # the coupler accepts exactly these keys, each for its participant's name only
//
//   [coupling.overlap]        # the DEM patch and its bridging band (cosim::PartitionOfUnity)
//   type = "rectangle"        # (default) or "polygon"
//   xmin = 300.0  xmax = 900.0  zmin = -400.0  zmax = 0.0   # m (a rectangle)
//   # [[coupling.overlap.vertices]]  x = ...  z = ...       # m (a polygon: convex, counter-clockwise)
//   free_surface = ["top"]    # the sides lying on the model's free surface (no band along them): a rectangle's
//                             # "bottom", "right", "top", "left"; a polygon's side numbers k (vertex k to k + 1),
//                             # e.g. free_surface = [2]. Default: none (a buried patch). The SEM checks the list
//                             # against its mesh and refuses a side listed but inside the medium, or not listed
//                             # but on the free surface.
//   width = 60.0              # m
//   profile = "linear_ramp"   # (default) or "constant"
//   minimum = 0.05            # α_min of the ramp; for "constant": value = 0.5 (α1 in the band)
//   multipliers = "edges"     # (default) on Γ1 and Γ2 only, or "band": at every point where both models are
//                             # present (with the ramp, what configs/lamb_coupled*.toml use; docs/COUPLING.md)
//
//   [coupling.participants]   # name = command line; {bin} (the coupler's own directory), {config}, {url},
//                             # {output} and {name} are substituted
//   sem = "{bin}/sem_solver {config} --participant {name} --connect {url} --output {output}/{name}"
//   dem = "{bin}/dem_solver {config} --participant {name} --connect {url} --output {output}/{name}"
//   point_owner = "dem"       # the participant whose particles carry the multipliers
//
// Each participant's own configuration is the table named after it ([sem], [dem]).

#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/runtime/transport.hpp"

namespace cosim {

enum class SecurityMode { none, curve };

/// [coupling.security]: paths are resolved against the configuration file's directory; the key files are
/// only read when an endpoint is made (each process reads the ones it needs).
struct CouplingSecurity {
  SecurityMode mode = SecurityMode::none;
  bool allow_remote_without_curve = false;
  std::string coupler_public_key;      ///< file
  std::string coupler_secret_key;      ///< file
  std::string participant_secret_key;  ///< file; "{name}" stands for the participant's name
  std::string authorized_keys;         ///< directory of <participant>.public
  std::string origin;                  ///< "<config file> [coupling.security]", for messages
};

struct ParticipantCommand {
  std::string name;
  std::string command;  ///< before substitution
};

struct CouplingConfig {
  double duration = 0.0;
  std::optional<double> time_step;
  double safety_factor = 0.9;
  int energy_every = 10;
  /// Each model at its own time step: levels per step of the participant that can take steps of its own (the
  /// SEM), 1 (the default: every model at the level step), N, or 0 for "auto" (the ratio of its coarse stable
  /// step to the level step, rounded down).
  int time_step_ratio = 1;
  std::string url = "auto";
  std::chrono::milliseconds setup_timeout{60000};
  std::chrono::milliseconds step_timeout{30000};
  std::int64_t checkpoint_every = 0;  ///< time levels; 0: none by count
  double checkpoint_minutes = 0.0;    ///< min of wall time; 0: none by the clock
  std::chrono::milliseconds heartbeat_interval{200};
  std::chrono::milliseconds heartbeat_timeout{800};
  CouplingSecurity security;
  PartitionOfUnity overlap;
  std::vector<ParticipantCommand> participants;  ///< in file order
  std::string point_owner;
  std::string point_receiver;
  std::string config_hash;  ///< protocol::configuration_hash of the whole file's text
};

CouplingConfig parse_coupling(ConfigTable table, const ConfigDocument& document);

/// A participant's command line with every "{key}" replaced by values.at(key) (bin, config, url, output, name).
/// Placeholders with no value are left as they are.
std::string expand_command(std::string command, const std::map<std::string, std::string>& values);

/// The coupler's transport options: heartbeats, and with mode "curve" its key pair (from coupler_secret_key,
/// checked against coupler_public_key) and one authorized key per participant (authorized_keys/<name>.public).
/// Throws ConfigError for a missing, unreadable, malformed or too widely readable key file.
transport::EndpointOptions coupler_endpoint_options(const CouplingConfig& coupling);
/// Participant `name`'s transport options: heartbeats, and with mode "curve" its key pair (from
/// participant_secret_key with {name} replaced) and the coupler's public key.
transport::EndpointOptions participant_endpoint_options(const CouplingConfig& coupling, const std::string& name);

}  // namespace cosim
