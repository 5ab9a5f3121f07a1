#include "cosim/common/problem_config.hpp"

#include <cctype>
#include <cmath>
#include <set>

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

OutputConfig parse_output(std::optional<ConfigTable> table) {
  OutputConfig output;
  if (!table) return output;
  output.seismogram_every = static_cast<int>(table->integer_or("seismogram_every", 1, 1, 1000000));
  output.energy_every = static_cast<int>(table->integer_or("energy_every", 10, 1, 1000000));
  output.progress_interval = table->number_or("progress_interval", 5.0, Range::positive(), "s");
  table->finish();
  return output;
}

}  // namespace cosim
