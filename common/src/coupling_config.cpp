#include "cosim/common/coupling_config.hpp"

#include <cmath>

#include "cosim/common/protocol.hpp"
#include "cosim/common/session.hpp"

namespace cosim {

PartitionOfUnity parse_overlap(ConfigTable table) {
  PartitionOfUnity pu;
  pu.xmin = table.number("xmin", Range::any(), "m");
  pu.xmax = table.number("xmax", Range::any(), "m");
  pu.zmin = table.number("zmin", Range::any(), "m");
  pu.zmax = table.number("zmax", Range::any(), "m");
  pu.overlap_width = table.number("width", Range::positive(), "m");
  const std::string profile = table.choice_or("profile", "linear_ramp", {"linear_ramp", "constant"});
  pu.profile = profile == "constant" ? WeightProfile::constant : WeightProfile::linear_ramp;
  if (pu.profile == WeightProfile::constant) {
    pu.constant_value = table.number_or("value", 0.5, Range::open(0.0, 1.0));
  } else {
    pu.minimum = table.number_or("minimum", 0.05, Range::open(0.0, 0.5));
  }
  pu.top_on_free_surface = table.boolean_or("top_on_free_surface", true);
  try {
    pu.validate();
  } catch (const Error& error) {
    throw table.error("", error.what());
  }
  table.finish();
  return pu;
}

CouplingConfig parse_coupling(ConfigTable table, const ConfigDocument& document) {
  CouplingConfig config;
  config.duration = table.number("duration", Range::positive(), "s");
  config.time_step = table.number_or_auto("dt", Range::positive(), "s");
  config.safety_factor = table.number_or("safety_factor", 0.9, Range{0.0, 1.0, false, true});
  config.energy_every = static_cast<int>(table.integer_or("energy_every", 10, 1, 1000000));
  config.url = table.string_or("url", "auto");
  config.setup_timeout = std::chrono::milliseconds(
      static_cast<long>(1000.0 * table.number_or("setup_timeout", 60.0, Range::positive(), "s")));
  config.step_timeout = std::chrono::milliseconds(
      static_cast<long>(1000.0 * table.number_or("step_timeout", 30.0, Range::positive(), "s")));
  config.checkpoint_every = table.integer_or("checkpoint_every", 0, 0, 1000000000);
  config.checkpoint_minutes = table.number_or("checkpoint_minutes", 0.0, Range::non_negative(), "min");
  config.overlap = parse_overlap(table.table("overlap"));
  ConfigTable participants = table.table("participants");
  config.point_owner = participants.string("point_owner");
  for (const std::string& key : participants.keys()) {
    if (key == "point_owner") continue;
    if (!protocol::is_valid_name(key)) throw participants.error(key, "participant names are [A-Za-z0-9_.-], 1-64 characters");
    config.participants.push_back({key, participants.string(key)});
  }
  participants.finish();
  if (config.participants.size() != 2) {
    throw table.error("participants", "expected exactly two participants (name = \"command line\"), found " +
                                          std::to_string(config.participants.size()));
  }
  bool owner_known = false;
  for (const auto& participant : config.participants) {
    if (participant.name == config.point_owner) owner_known = true;
    else config.point_receiver = participant.name;
  }
  if (!owner_known) {
    throw table.error("participants", "point_owner = \"" + config.point_owner + "\" is not one of the participants");
  }
  table.finish();
  config.config_hash = protocol::configuration_hash(document.text());
  return config;
}

std::string expand_command(std::string command, const std::map<std::string, std::string>& values) {
  for (const auto& [key, value] : values) {
    const std::string pattern = "{" + key + "}";
    for (std::size_t at = command.find(pattern); at != std::string::npos;
         at = command.find(pattern, at + value.size())) {
      command.replace(at, pattern.size(), value);
    }
  }
  return command;
}

}  // namespace cosim
