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
//
// [source] describes a point source with the Ricker time function R(t) of ricker.hpp (R(t0) = A/2 for the
// scale A; `type` names the time function, "ricker" is the only one and the default). `mechanism` says
// what the source is (default "force"):
//
//   mechanism = "force"          f(t) = R(t)·direction, a line force (N/m). Keys: x, z, direction (a unit
//                                vector), amplitude (A, N/m), central_frequency, delay.
//   mechanism = "explosive"      an isotropic moment tensor M(t) = R(t)·I (a line explosion, N·m/m = N per
//                                metre of thickness, plane strain). Keys: x, z, moment (A, N·m/m),
//                                central_frequency, delay.
//   mechanism = "moment_tensor"  M(t) = R(t)·T with T = [[Txx, Txz], [Tzx, Tzz]] dimensionless and symmetric
//                                (Txz = Tzx: no net torque), e.g. [[0, 1], [1, 0]] a double couple on a
//                                vertical or horizontal fault. Keys: x, z, moment (A, N·m/m), tensor,
//                                central_frequency, delay.
//
// A moment tensor acts on the medium as the body force f = −∇·(M δ(x − x_s)) (outwards for an explosion with
// R > 0); its weak form is ∫ f·w = M : ∇w(x_s), the work M : ε(w) at the source point. Each solver spreads it
// by the gradients of its own basis (docs/SEM.md, docs/DEM.md). Keys of another mechanism (direction with a
// moment source, moment or tensor with a force) are errors, as are non-finite values, a non-unit direction,
// a zero or non-symmetric tensor.

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/ricker.hpp"

namespace cosim {

/// What a point source is (see the header comment).
enum class SourceMechanism { force, explosive, moment_tensor };

/// "force", "explosive", "moment_tensor" (the configuration's spelling).
std::string to_string(SourceMechanism mechanism);

/// A point source at (x, z) with the Ricker time function R(t) = time_function(t):
///   force:                 f(t) = R(t)·direction (N/m); time_function.amplitude in N/m; direction a unit
///                          vector (DESIGN §4's downward surface force is direction = (0, −1));
///   explosive, moment_tensor: M(t) = R(t)·tensor (N·m/m); time_function.amplitude is the moment in N·m/m and
///                          tensor[i][j] = T_ij (dimensionless, symmetric; the identity for "explosive"),
///                          indices 0 = x, 1 = z.
struct PointSource {
  SourceMechanism mechanism = SourceMechanism::force;
  double x = 0.0;  ///< m
  double z = 0.0;  ///< m
  std::array<double, 2> direction{0.0, -1.0};  ///< force only
  std::array<std::array<double, 2>, 2> tensor{{{1.0, 0.0}, {0.0, 1.0}}};  ///< moment sources only
  Ricker time_function;
  /// Moment sources: 0 for a point; > 0, the moment spread over a disc of this radius (m) with the weight
  /// w(r) ∝ 1 + cos(π r / R), its body force −M·∇w bounded (the DEM only: a point moment's near-field stress
  /// grows without bound as the packing is refined, and so does the damage of a fracturing medium).
  double radius = 0.0;
  /// "file:line:column" of the source's x key, for the messages of the solvers that locate it (empty when
  /// the source was not read from a file).
  std::string location;

  [[nodiscard]] bool is_moment_source() const { return mechanism != SourceMechanism::force; }

  /// Moment sources: the nodal force, per unit R(t), on a node whose shape function φ has the gradient
  /// (dphi_dx, dphi_dz) (1/m) at the source point: F = T·∇φ (N per N·m/m of moment). From the body force
  /// f = −∇·(M δ(x − x_s)): F_i = ∫ f_i φ dx = −M_ij ∫ ∂_j δ φ dx = +M_ij ∂_j φ(x_s) (integration by parts).
  /// Summed over the nodes against their displacements, Σ F·u = T : ∇u(x_s), the source's work per unit R.
  [[nodiscard]] std::array<double, 2> moment_nodal_force(double dphi_dx, double dphi_dz) const {
    return {tensor[0][0] * dphi_dx + tensor[0][1] * dphi_dz, tensor[1][0] * dphi_dx + tensor[1][1] * dphi_dz};
  }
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
/// The keys xmin, xmax, zmin, zmax (m) of a rectangle in `table`, as {xmin, xmax, zmin, zmax}; refuses an empty one.
std::array<double, 4> parse_box(ConfigTable& table);
/// The array of tables `key` ([[key]] with x and z, m) of a polygon in `table`, in file order.
std::vector<std::array<double, 2>> parse_vertices(ConfigTable& table, const std::string& key = "vertices");
SnapshotConfig parse_snapshots(std::optional<ConfigTable> table);
PointSource parse_source(ConfigTable table);
std::vector<Receiver> parse_receivers(std::vector<ConfigTable> tables);
TimeConfig parse_time(ConfigTable table);
OutputConfig parse_output(std::optional<ConfigTable> table);

/// The resolved configuration as TOML text (every value, defaults filled in, derived quantities as
/// comments), for the log and the result files. `time_step` is the step actually used (s).
std::string to_toml(const Material& material);
std::string to_toml(const PointSource& source);
std::string to_toml(const std::vector<Receiver>& receivers);
std::string to_toml(const TimeConfig& time, double time_step);
std::string to_toml(const OutputConfig& output);

}  // namespace cosim
