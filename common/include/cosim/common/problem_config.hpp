#pragma once
// Configuration blocks shared by every solver: [material], [source], [time], [[receivers]], [output].
// Each `parse_*` reads one table strictly (see config.hpp) and returns an immutable value.
//
//   [material]                       [source]                       [time]
//   density = 2200.0     # kg/m^3    type = "ricker"                duration = 1.5        # s
//   young_modulus = 18.8e9 # Pa      x = 0.0                        dt = "auto"           # or seconds
//   poisson_ratio = 0.25             z = 0.0                        courant_number = 0.3  # for "auto"
//                                    direction = [0.0, -1.0]
//   [[receivers]]                    amplitude = 2.0e5  # N/m       [output]
//   name = "x500"                    central_frequency = 14.5 # Hz  seismogram_every = 1  # steps
//   x = 500.0                        delay = 0.1        # s         energy_every = 10     # steps
//   z = 0.0                                                         progress_interval = 5.0 # s wall

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/ricker.hpp"

namespace cosim {

/// A point force f(t) = F(t)·direction (N/m), F the Ricker, at (x, z). direction is a unit vector;
/// DESIGN §4's downward surface force is direction = (0, −1).
struct PointForceSource {
  double x = 0.0;  ///< m
  double z = 0.0;  ///< m
  std::array<double, 2> direction{0.0, -1.0};
  Ricker time_function;
};

struct Receiver {
  std::string name;  ///< used as HDF5 group and CSV file name: [A-Za-z0-9_.-]+
  double x = 0.0;    ///< m
  double z = 0.0;    ///< m
};

struct TimeConfig {
  double duration = 0.0;                ///< simulated time, s
  std::optional<double> time_step;      ///< s; nullopt means "auto"
  double courant_number = 0.3;          ///< dt_auto = courant_number · (smallest spacing / vp)
};

/// [snapshots]: field snapshots for ParaView (HDF5 + XDMF) every this many steps; 0: none.
struct SnapshotConfig {
  int every = 0;
};

struct OutputConfig {
  int seismogram_every = 1;       ///< record receivers every this many steps
  int energy_every = 10;          ///< record the energy every this many steps
  double progress_interval = 5.0; ///< wall-clock seconds between progress lines
};

Material parse_material(ConfigTable table);
SnapshotConfig parse_snapshots(std::optional<ConfigTable> table);
PointForceSource parse_source(ConfigTable table);
std::vector<Receiver> parse_receivers(std::vector<ConfigTable> tables);
TimeConfig parse_time(ConfigTable table);
OutputConfig parse_output(std::optional<ConfigTable> table);

/// The resolved configuration as TOML text (every value, defaults filled in, derived quantities as
/// comments), for the log and the result files. `time_step` is the step actually used (s).
std::string to_toml(const Material& material);
std::string to_toml(const PointForceSource& source);
std::string to_toml(const std::vector<Receiver>& receivers);
std::string to_toml(const TimeConfig& time, double time_step);
std::string to_toml(const OutputConfig& output);

}  // namespace cosim
