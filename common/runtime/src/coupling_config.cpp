#include "cosim/runtime/coupling_config.hpp"

#include <cmath>
#include <filesystem>

#include "cosim/runtime/curve_keys.hpp"
#include "cosim/common/problem_config.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"

namespace cosim {

namespace {

std::chrono::milliseconds to_milliseconds(double seconds) {
  return std::chrono::milliseconds(static_cast<long>(std::llround(1000.0 * seconds)));
}

// A path from the configuration: relative ones are taken from the configuration file's directory.
std::string resolve_path(const std::string& path, const ConfigDocument& document) {
  const std::filesystem::path given(path);
  if (given.is_absolute()) return given.lexically_normal().string();
  return (std::filesystem::path(document.file()).parent_path() / given).lexically_normal().string();
}

const char* const kKeyFileKeys[] = {"coupler_public_key", "coupler_secret_key", "participant_secret_key",
                                    "authorized_keys"};

CouplingSecurity parse_security(ConfigTable table, const ConfigDocument& document) {
  CouplingSecurity security;
  security.origin = document.file() + " [coupling.security]";
  const std::string mode = table.choice_or("mode", "none", {"none", "curve"});
  security.mode = mode == "curve" ? SecurityMode::curve : SecurityMode::none;
  security.allow_remote_without_curve = table.boolean_or("allow_remote_without_curve", false);
  if (security.mode == SecurityMode::none) {
    for (const char* key : kKeyFileKeys) {
      if (table.has(key)) {
        throw table.error(key,
                          "key files are only used with mode = \"curve\" (mode is \"none\": nothing would be "
                          "authenticated or encrypted); set mode = \"curve\" or remove the key");
      }
    }
  } else {
    if (security.allow_remote_without_curve) {
      throw table.error("allow_remote_without_curve",
                        "only meaningful with mode = \"none\": CurveZMQ runs may bind "
                        "any address");
    }
    auto path = [&](const char* key) {
      const std::string value = table.string(key);
      if (value.empty()) throw table.error(key, "expected a file or directory name, got \"\"");
      return resolve_path(value, document);
    };
    security.coupler_public_key = path("coupler_public_key");
    security.coupler_secret_key = path("coupler_secret_key");
    security.participant_secret_key = path("participant_secret_key");
    security.authorized_keys = path("authorized_keys");
  }
  table.finish();
  return security;
}

std::string origin_of(const CouplingSecurity& security, const std::string& key) { return security.origin + " " + key; }

transport::EndpointOptions heartbeat_options(const CouplingConfig& coupling) {
  transport::EndpointOptions options;
  options.heartbeat_interval = coupling.heartbeat_interval;
  options.heartbeat_timeout = coupling.heartbeat_timeout;
  options.allow_remote = coupling.security.allow_remote_without_curve;
  return options;
}

}  // namespace

CouplingConfig parse_coupling(ConfigTable table, const ConfigDocument& document) {
  CouplingConfig config;
  config.duration = table.number("duration", Range::positive(), "s");
  config.time_step = table.number_or_auto("dt", Range::positive(), "s");
  config.safety_factor = table.number_or("safety_factor", 0.9, Range{0.0, 1.0, false, true});
  config.energy_every = static_cast<int>(table.integer_or("energy_every", 10, 1, 1000000));
  if (table.has("time_step_ratio")) {
    const std::optional<double> ratio = table.number_or_auto("time_step_ratio", Range::closed(1.0, 1000.0));
    if (ratio && *ratio != std::floor(*ratio)) {
      throw table.error("time_step_ratio", "time_step_ratio = " + format_number(*ratio) +
                                               " must be a whole number of levels per step (or \"auto\")");
    }
    config.time_step_ratio = ratio ? static_cast<int>(*ratio) : 0;
  }
  config.url = table.string_or("url", "auto");
  config.setup_timeout = std::chrono::milliseconds(
      static_cast<long>(1000.0 * table.number_or("setup_timeout", 60.0, Range::positive(), "s")));
  config.step_timeout = std::chrono::milliseconds(
      static_cast<long>(1000.0 * table.number_or("step_timeout", 30.0, Range::positive(), "s")));
  config.checkpoint_every = table.integer_or("checkpoint_every", 0, 0, 1000000000);
  config.checkpoint_minutes = table.number_or("checkpoint_minutes", 0.0, Range::non_negative(), "min");
  // ZeroMQ counts heartbeats in whole milliseconds (0 would switch them off).
  const double heartbeat_interval = table.number_or("heartbeat_interval", 0.2, Range::closed(0.001, 3600.0), "s");
  const double heartbeat_timeout = table.number_or("heartbeat_timeout", 0.8, Range::closed(0.001, 3600.0), "s");
  config.heartbeat_interval = to_milliseconds(heartbeat_interval);
  config.heartbeat_timeout = to_milliseconds(heartbeat_timeout);
  if (config.heartbeat_timeout <= config.heartbeat_interval) {
    throw table.error("heartbeat_timeout",
                      "heartbeat_timeout = " + format_number(heartbeat_timeout) +
                          " s must exceed heartbeat_interval = " + format_number(heartbeat_interval) +
                          " s (a few intervals, e.g. 4: one late PING must not drop the peer)");
  }
  if (auto security = table.optional_table("security"))
    config.security = parse_security(std::move(*security), document);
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

transport::EndpointOptions coupler_endpoint_options(const CouplingConfig& coupling) {
  transport::EndpointOptions options = heartbeat_options(coupling);
  const CouplingSecurity& security = coupling.security;
  if (security.mode != SecurityMode::curve) return options;
  options.curve.enabled = true;
  const std::string secret_origin = origin_of(security, "coupler_secret_key");
  options.curve.own.secret_key = read_curve_key(security.coupler_secret_key, CurveKeyKind::secret, secret_origin);
  options.curve.own.public_key = transport::curve_public_key(options.curve.own.secret_key);
  const std::string public_key =
      read_curve_key(security.coupler_public_key, CurveKeyKind::public_key, origin_of(security, "coupler_public_key"));
  if (public_key != options.curve.own.public_key) {
    throw ConfigError(security.coupler_public_key + " (" + origin_of(security, "coupler_public_key") +
                      ") is not the public key of " + security.coupler_secret_key + " (" + secret_origin +
                      "): the participants would not recognise the coupler; use the pair `coupler keygen` wrote");
  }
  for (const auto& participant : coupling.participants) {
    const std::string file =
        (std::filesystem::path(security.authorized_keys) / (participant.name + ".public")).string();
    const std::string key =
        read_curve_key(file, CurveKeyKind::public_key,
                       origin_of(security, "authorized_keys") + ", participant '" + participant.name + "'");
    if (key == options.curve.own.public_key) {
      throw ConfigError(file + ": participant '" + participant.name +
                        "' has the coupler's own key: every participant "
                        "needs its own key pair (`coupler keygen DIR NAME...`)");
    }
    for (const auto& other : options.curve.authorized) {
      if (other.public_key == key) {
        throw ConfigError(file + " and " + other.source + " hold the same public key: participants '" + other.name +
                          "' and '" + participant.name + "' need key pairs of their own");
      }
    }
    options.curve.authorized.push_back({participant.name, key, file});
  }
  return options;
}

transport::EndpointOptions participant_endpoint_options(const CouplingConfig& coupling, const std::string& name) {
  transport::EndpointOptions options = heartbeat_options(coupling);
  const CouplingSecurity& security = coupling.security;
  if (security.mode != SecurityMode::curve) return options;
  options.curve.enabled = true;
  const std::string file = expand_command(security.participant_secret_key, {{"name", name}});
  options.curve.own.secret_key = read_curve_key(
      file, CurveKeyKind::secret, origin_of(security, "participant_secret_key") + ", participant '" + name + "'");
  options.curve.own.public_key = transport::curve_public_key(options.curve.own.secret_key);
  options.curve.server_public_key =
      read_curve_key(security.coupler_public_key, CurveKeyKind::public_key, origin_of(security, "coupler_public_key"));
  return options;
}

}  // namespace cosim
