#include "cosim/common/problem_config.hpp"

#include <cctype>
#include <cmath>
#include <set>
#include <sstream>

namespace cosim {

Material parse_material(ConfigTable table) {
  const double density = table.number("density", Range::positive(), "kg/m^3");
  const double young_modulus = table.number("young_modulus", Range::positive(), "Pa");
  const double poisson_ratio = table.number("poisson_ratio", Range::open(-1.0, 0.5), "dimensionless");
  table.finish();
  return Material::from_young_poisson(density, young_modulus, poisson_ratio);
}

PointForceSource parse_source(ConfigTable table) {
  PointForceSource source;
  table.choice_or("type", "ricker", {"ricker"});
  source.x = table.number("x", Range::any(), "m");
  source.z = table.number("z", Range::any(), "m");
  const std::vector<double> direction = table.number_array("direction", 2, Range::any());
  const double norm = std::hypot(direction[0], direction[1]);
  if (!(norm > 0.0)) throw table.error("direction", "expected a non-zero vector");
  if (std::abs(norm - 1.0) > 1e-12) throw table.error("direction", "expected a unit vector (norm 1)");
  source.direction = {direction[0], direction[1]};
  source.time_function.amplitude = table.number("amplitude", Range::any(), "N/m");
  source.time_function.central_frequency = table.number("central_frequency", Range::positive(), "Hz");
  source.time_function.delay = table.number("delay", Range::non_negative(), "s");
  table.finish();
  return source;
}

std::vector<Receiver> parse_receivers(std::vector<ConfigTable> tables) {
  std::vector<Receiver> receivers;
  std::set<std::string> names;
  for (ConfigTable& table : tables) {
    Receiver receiver;
    receiver.name = table.string("name");
    bool valid = !receiver.name.empty();
    for (const char c : receiver.name) {
      valid = valid && (std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-' || c == '.');
    }
    if (!valid) throw table.error("name", "expected a non-empty name of letters, digits, '_', '-' or '.'");
    if (!names.insert(receiver.name).second) throw table.error("name", "duplicate receiver name");
    receiver.x = table.number("x", Range::any(), "m");
    receiver.z = table.number("z", Range::any(), "m");
    table.finish();
    receivers.push_back(receiver);
  }
  return receivers;
}

TimeConfig parse_time(ConfigTable table) {
  TimeConfig time;
  time.duration = table.number("duration", Range::positive(), "s");
  time.time_step = table.number_or_auto("dt", Range::positive(), "s");
  time.courant_number = table.number_or("courant_number", 0.3, Range{0.0, 1.0, false, true});
  table.finish();
  return time;
}

SnapshotConfig parse_snapshots(std::optional<ConfigTable> table) {
  SnapshotConfig snapshots;
  if (!table) return snapshots;
  snapshots.every = static_cast<int>(table->integer("every", 0, 100000000));
  table->finish();
  return snapshots;
}

OutputConfig parse_output(std::optional<ConfigTable> table) {
  OutputConfig output;
  if (!table) return output;
  output.seismogram_every = static_cast<int>(table->integer_or("seismogram_every", 1, 1, 1000000));
  output.energy_every = static_cast<int>(table->integer_or("energy_every", 10, 1, 1000000));
  output.progress_interval = table->number_or("progress_interval", 5.0, Range::positive(), "s");
  table->finish();
  return output;
}

std::string to_toml(const Material& material) {
  std::ostringstream out;
  out << "[material]\n"
      << "density = " << format_number(material.density) << "  # kg/m^3\n"
      << "young_modulus = " << format_number(material.young_modulus) << "  # Pa\n"
      << "poisson_ratio = " << format_number(material.poisson_ratio) << "\n"
      << "# derived: lambda = " << format_number(material.lambda) << " Pa, mu = " << format_number(material.mu)
      << " Pa, vp = " << format_number(material.p_wave_speed) << " m/s, vs = " << format_number(material.s_wave_speed)
      << " m/s, cR = " << format_number(material.rayleigh_wave_speed) << " m/s\n";
  return out.str();
}

std::string to_toml(const PointForceSource& source) {
  std::ostringstream out;
  out << "[source]\n"
      << "type = \"ricker\"\n"
      << "x = " << format_number(source.x) << "  # m\n"
      << "z = " << format_number(source.z) << "  # m\n"
      << "direction = [" << format_number(source.direction[0]) << ", " << format_number(source.direction[1]) << "]\n"
      << "amplitude = " << format_number(source.time_function.amplitude) << "  # N/m\n"
      << "central_frequency = " << format_number(source.time_function.central_frequency) << "  # Hz\n"
      << "delay = " << format_number(source.time_function.delay) << "  # s\n";
  return out.str();
}

std::string to_toml(const std::vector<Receiver>& receivers) {
  std::ostringstream out;
  for (const Receiver& receiver : receivers) {
    out << "[[receivers]]\nname = \"" << receiver.name << "\"\nx = " << format_number(receiver.x)
        << "\nz = " << format_number(receiver.z) << "\n";
  }
  return out.str();
}

std::string to_toml(const TimeConfig& time, double time_step) {
  std::ostringstream out;
  out << "[time]\n"
      << "duration = " << format_number(time.duration) << "  # s\n"
      << "dt = " << format_number(time_step) << "  # s" << (time.time_step ? "" : " (resolved from \"auto\")") << "\n"
      << "courant_number = " << format_number(time.courant_number) << "\n";
  return out.str();
}

std::string to_toml(const OutputConfig& output) {
  std::ostringstream out;
  out << "[output]\n"
      << "seismogram_every = " << output.seismogram_every << "\n"
      << "energy_every = " << output.energy_every << "\n"
      << "progress_interval = " << format_number(output.progress_interval) << "  # s\n";
  return out.str();
}

}  // namespace cosim
