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
//
//   [coupling.overlap]        # the DEM patch and its bridging band (cosim::PartitionOfUnity)
//   xmin = 300.0  xmax = 900.0  zmin = -400.0  zmax = 0.0   # m
//   width = 60.0              # m
//   profile = "constant"      # or "linear_ramp" (see docs/COUPLING.md: the ramp reflects)
//   value = 0.5               # α1 in the band; for the ramp: minimum = 0.05 (α_min)
//   top_on_free_surface = true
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

namespace cosim {

struct ParticipantCommand {
  std::string name;
  std::string command;  ///< before substitution
};

struct CouplingConfig {
  double duration = 0.0;
  std::optional<double> time_step;
  double safety_factor = 0.9;
  int energy_every = 10;
  std::string url = "auto";
  std::chrono::milliseconds setup_timeout{60000};
  std::chrono::milliseconds step_timeout{30000};
  std::int64_t checkpoint_every = 0;  ///< time levels; 0: none by count
  double checkpoint_minutes = 0.0;    ///< min of wall time; 0: none by the clock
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
PartitionOfUnity parse_overlap(ConfigTable table);

}  // namespace cosim
