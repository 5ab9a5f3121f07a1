#pragma once
// A material given on a rectilinear grid (SPECFEM's "tomography file" idea): density, vp and vs at the nodes of
// a grid in x and z, interpolated bilinearly in each cell. The HDF5 layout (docs/SEM.md, "Gridded media"):
//
//   /x              (nx)      m, increasing, nx >= 2
//   /z              (nz)      m, increasing (z up, so from the deepest row to the shallowest), nz >= 2
//   /density        (nz, nx)  kg/m^3   row-major: density[iz][ix] is the value at (x[ix], z[iz])
//   /p_wave_speed   (nz, nx)  m/s
//   /s_wave_speed   (nz, nx)  m/s
//
// Every dataset is floating point (float32 or float64; read as float64); attributes and other objects in the
// file are ignored (write units or provenance there). SI units, no scaling.
//
// Interfaces. Bilinear interpolation is continuous, so a smooth model needs nothing more. A sharp interface (a
// sediment/bedrock contact) is written by repeating a coordinate once: z[k] == z[k+1] (not at either end of the
// axis, never three times) makes the field jump at z = z[k], row k holding the values just below it and row k+1
// those just above (columns likewise for x). A point on an interface takes the side it is asked for (sample()'s
// `side_x`, `side_z`); the SEM asks for the side of the element it evaluates (sem_model.cpp), so that an
// interface on element edges is honoured exactly, each element integrating its own side's material. A point
// within 1e-9 of the axis's extent of an interface counts as on it (the round-off of computed GLL coordinates).
//
// Checks (cosim::Error naming the file, the dataset, the grid indices [iz][ix] and (x, z)): the datasets present,
// of rank 1 or 2 with the shapes above, finite; the axes increasing as above; at every node ρ > 0, vs > 0 and
// vp > 2 vs/√3 (Poisson's ratio in (−1, 1/2): vp ≤ 2 vs/√3 is ν ≤ −1 for vs < vp, ν > 1/2 for vp < vs). Every
// interpolated value is a convex combination of node values, so these hold everywhere in the grid.

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "cosim/common/material.hpp"

namespace cosim {

/// ρ, vp and vs at one point, kg/m^3 and m/s.
struct GridSample {
  double density = 0.0;
  double p_wave_speed = 0.0;
  double s_wave_speed = 0.0;
  [[nodiscard]] bool operator==(const GridSample& other) const {
    return density == other.density && p_wave_speed == other.p_wave_speed && s_wave_speed == other.s_wave_speed;
  }
};

class MaterialGrid {
 public:
  /// The nodes: x (nx) and z (nz) in m; density, p_wave_speed, s_wave_speed with nz·nx entries each, row-major
  /// (entry iz·nx + ix at (x[ix], z[iz])). `source` names the grid in messages (its file). Throws cosim::Error
  /// for any of the faults listed above.
  MaterialGrid(std::vector<double> x, std::vector<double> z, std::vector<double> density,
               std::vector<double> p_wave_speed, std::vector<double> s_wave_speed, std::string source);

  /// The bilinear interpolation at (x, z), which must lie in the grid (within 1e-9 of its extent: it is then
  /// clamped onto it; farther out is a cosim::Error). On an interface, side < 0 takes the lower (left) values
  /// and side >= 0 the upper (right) ones; elsewhere the sides make no difference. Exact (to round-off) for a
  /// field bilinear in each cell; a node's own values come back bit for bit.
  [[nodiscard]] GridSample sample(double x, double z, int side_x = 1, int side_z = 1) const;
  /// sample() as a Material (Material::from_wave_speeds: the same bits as a region of those ρ, vp, vs).
  [[nodiscard]] Material material(double x, double z, int side_x = 1, int side_z = 1) const;
  /// A sample (taken at (x, z), for the message) as a Material: what material() does after sample(). Costs a
  /// Rayleigh-speed bisection (~2 µs): callers evaluating many equal samples may keep the last one.
  [[nodiscard]] Material to_material(const GridSample& sample, double x, double z) const;

  /// {xmin, xmax, zmin, zmax} of the nodes, m.
  [[nodiscard]] std::array<double, 4> bounding_box() const;
  /// Whether the box {xmin, xmax, zmin, zmax} (m) lies in the grid, within 1e-9 of the grid's extent.
  [[nodiscard]] bool covers(const std::array<double, 4>& box) const;

  [[nodiscard]] std::size_t n_x() const { return x_.size(); }
  [[nodiscard]] std::size_t n_z() const { return z_.size(); }
  [[nodiscard]] const std::vector<double>& x() const { return x_; }
  [[nodiscard]] const std::vector<double>& z() const { return z_; }
  [[nodiscard]] const std::vector<double>& density() const { return density_; }
  [[nodiscard]] const std::vector<double>& p_wave_speed() const { return p_wave_speed_; }
  [[nodiscard]] const std::vector<double>& s_wave_speed() const { return s_wave_speed_; }
  /// The smallest and largest node values {min, max} of each quantity (every interpolated value lies between).
  [[nodiscard]] std::array<double, 2> density_range() const;
  [[nodiscard]] std::array<double, 2> p_wave_speed_range() const;
  [[nodiscard]] std::array<double, 2> s_wave_speed_range() const;
  /// How many repeated coordinates (interfaces) each axis has.
  [[nodiscard]] int n_interfaces_x() const;
  [[nodiscard]] int n_interfaces_z() const;
  [[nodiscard]] const std::string& source() const { return source_; }

 private:
  std::vector<double> x_, z_;
  std::vector<double> density_, p_wave_speed_, s_wave_speed_;
  std::string source_;
};

/// Reads the layout above from the HDF5 file `path`. Throws cosim::Error naming the file and what is wrong: the
/// file missing or not HDF5, a dataset missing, of the wrong rank, shape or type, and every check of
/// MaterialGrid.
[[nodiscard]] MaterialGrid read_material_grid(const std::string& path);

}  // namespace cosim
