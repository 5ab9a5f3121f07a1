#include "cosim/common/material_grid.hpp"

#include <H5Cpp.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <utility>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"

namespace cosim {

namespace {

// Points within this fraction of an axis's extent of an interface (a repeated coordinate) count as on it, and
// points this close outside the grid are clamped onto it: GLL coordinates carry the round-off of the mesh's map.
constexpr double kRelativeTolerance = 1e-9;

std::string point_text(double x, double z) { return "(x, z) = (" + format_number(x) + ", " + format_number(z) + ") m"; }

// The interpolation along one axis: the value is f[lower] + t (f[upper] − f[lower]), t in [0, 1). At a node
// t = 0 and lower is the node (its value comes back exactly; on an interface, the copy of the requested side).
struct Bracket {
  std::size_t lower = 0;
  std::size_t upper = 0;
  double t = 0.0;
};

Bracket bracket(const std::vector<double>& axis, double value, int side) {
  const std::size_t n = axis.size();
  const double tolerance = kRelativeTolerance * (axis.back() - axis.front());
  value = std::clamp(value, axis.front(), axis.back());
  // An interface within the tolerance: the side's copy, exactly.
  const auto near = static_cast<std::size_t>(std::lower_bound(axis.begin(), axis.end(), value - tolerance) - axis.begin());
  for (std::size_t k = near; k + 1 < n && axis[k] <= value + tolerance; ++k) {
    if (axis[k] == axis[k + 1]) {
      const std::size_t copy = side < 0 ? k : k + 1;
      return {copy, copy, 0.0};
    }
  }
  // Otherwise the cell [axis[j], axis[j+1]) holding the value (axis[j + 1] > axis[j] there: an interface would
  // have been caught above), or the last node.
  const auto j = static_cast<std::size_t>(std::upper_bound(axis.begin(), axis.end(), value) - axis.begin()) - 1;
  if (axis[j] == value || j + 1 == n) return {j, j, 0.0};
  return {j, j + 1, (value - axis[j]) / (axis[j + 1] - axis[j])};
}

// Increasing, with interfaces as single repeats away from the ends; finite.
void check_axis(const std::vector<double>& axis, const char* name, const std::string& source) {
  const std::string dataset = std::string("/") + name;
  if (axis.size() < 2) {
    throw Error(source + ": dataset '" + dataset + "' has " + std::to_string(axis.size()) +
                " values: a grid needs at least 2 nodes along each axis");
  }
  for (std::size_t k = 0; k < axis.size(); ++k) {
    if (!std::isfinite(axis[k])) {
      throw Error(source + ": " + dataset + "[" + std::to_string(k) + "] = " + format_number(axis[k]) + " is not finite");
    }
  }
  const std::size_t n = axis.size();
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const std::string pair = dataset + "[" + std::to_string(k) + "] = " + format_number(axis[k]) + " m, " + dataset +
                             "[" + std::to_string(k + 1) + "] = " + format_number(axis[k + 1]) + " m";
    if (axis[k + 1] < axis[k]) {
      throw Error(source + ": dataset '" + dataset + "' is not increasing (" + pair + "): write the axis in "
                  "increasing order (" + name + " up), the rows or columns of the values with it");
    }
    if (axis[k + 1] == axis[k]) {
      if (k == 0 || k + 2 == n) {
        throw Error(source + ": dataset '" + dataset + "' repeats its " + (k == 0 ? "first" : "last") + " coordinate (" +
                    pair + "): a repeated coordinate is an interface inside the grid, with values on both sides");
      }
      if (axis[k + 2] == axis[k]) {
        throw Error(source + ": dataset '" + dataset + "' has the coordinate " + format_number(axis[k]) +
                    " m three times (from index " + std::to_string(k) + "): an interface is one repeated coordinate");
      }
    }
  }
}

std::array<double, 2> range_of(const std::vector<double>& values) {
  const auto [low, high] = std::minmax_element(values.begin(), values.end());
  return {*low, *high};
}

}  // namespace

MaterialGrid::MaterialGrid(std::vector<double> x, std::vector<double> z, std::vector<double> density,
                           std::vector<double> p_wave_speed, std::vector<double> s_wave_speed, std::string source)
    : x_(std::move(x)),
      z_(std::move(z)),
      density_(std::move(density)),
      p_wave_speed_(std::move(p_wave_speed)),
      s_wave_speed_(std::move(s_wave_speed)),
      source_(std::move(source)) {
  check_axis(x_, "x", source_);
  check_axis(z_, "z", source_);
  const std::size_t nx = x_.size(), nz = z_.size();
  for (const auto& [values, name] : {std::pair{&density_, "density"}, std::pair{&p_wave_speed_, "p_wave_speed"},
                                     std::pair{&s_wave_speed_, "s_wave_speed"}}) {
    if (values->size() != nz * nx) {
      throw Error(source_ + ": '/" + name + "' has " + std::to_string(values->size()) + " values; expected nz x nx = " +
                  std::to_string(nz) + " x " + std::to_string(nx) + " (from /z and /x)");
    }
  }
  // Every node: finite, ρ > 0, vs > 0, vp > 2 vs/√3, named by its indices and position.
  for (std::size_t iz = 0; iz < nz; ++iz) {
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const std::size_t k = iz * nx + ix;
      const double rho = density_[k], vp = p_wave_speed_[k], vs = s_wave_speed_[k];
      const std::string at = "[" + std::to_string(iz) + "][" + std::to_string(ix) + "] (iz, ix) at " +
                             point_text(x_[ix], z_[iz]);
      auto fail = [&](const char* name, double value, const std::string& expected) {
        throw Error(source_ + ": /" + name + at + " is " + format_number(value) + ": expected " + expected);
      };
      if (!std::isfinite(rho)) fail("density", rho, "a finite density, kg/m^3");
      if (!std::isfinite(vp)) fail("p_wave_speed", vp, "a finite speed, m/s");
      if (!std::isfinite(vs)) fail("s_wave_speed", vs, "a finite speed, m/s");
      if (!(rho > 0.0)) fail("density", rho, "density > 0 kg/m^3");
      if (!(vs > 0.0)) fail("s_wave_speed", vs, "s_wave_speed > 0 m/s (a fluid is not supported)");
      const double vp_min = 2.0 * vs / std::sqrt(3.0);
      if (!(vp > vp_min)) {
        fail("p_wave_speed", vp,
             "p_wave_speed > 2 s_wave_speed / sqrt(3) = " + format_number(vp_min) + " m/s (s_wave_speed there is " +
                 format_number(vs) + " m/s): Poisson's ratio would be " +
                 (vp < vs ? std::string("above 1/2") : std::string("<= -1")));
      }
    }
  }
}

GridSample MaterialGrid::sample(double x, double z, int side_x, int side_z) const {
  const auto box = bounding_box();
  const double tx = kRelativeTolerance * (box[1] - box[0]), tz = kRelativeTolerance * (box[3] - box[2]);
  if (!(x >= box[0] - tx && x <= box[1] + tx && z >= box[2] - tz && z <= box[3] + tz)) {
    throw Error(source_ + ": the point " + point_text(x, z) + " is outside the grid x in [" + format_number(box[0]) +
                ", " + format_number(box[1]) + "], z in [" + format_number(box[2]) + ", " + format_number(box[3]) +
                "] m");
  }
  const Bracket bx = bracket(x_, x, side_x);
  const Bracket bz = bracket(z_, z, side_z);
  const std::size_t nx = x_.size();
  // f0 + t (f1 − f0), first along x on the two rows, then along z: exact for constant cells (and at nodes), and
  // to round-off for a bilinear field.
  auto interpolate = [&](const std::vector<double>& f) {
    auto along_x = [&](std::size_t iz) {
      const double f0 = f[iz * nx + bx.lower];
      return bx.t == 0.0 ? f0 : f0 + bx.t * (f[iz * nx + bx.upper] - f0);
    };
    const double g0 = along_x(bz.lower);
    return bz.t == 0.0 ? g0 : g0 + bz.t * (along_x(bz.upper) - g0);
  };
  return {interpolate(density_), interpolate(p_wave_speed_), interpolate(s_wave_speed_)};
}

Material MaterialGrid::material(double x, double z, int side_x, int side_z) const {
  return to_material(sample(x, z, side_x, side_z), x, z);
}

Material MaterialGrid::to_material(const GridSample& s, double x, double z) const {
  try {
    return Material::from_wave_speeds(s.density, s.p_wave_speed, s.s_wave_speed);
  } catch (const Error& error) {  // cannot happen for checked nodes but for round-off at ν → −1
    throw Error(source_ + ": at " + point_text(x, z) + ": " + error.what());
  }
}

std::array<double, 4> MaterialGrid::bounding_box() const { return {x_.front(), x_.back(), z_.front(), z_.back()}; }

bool MaterialGrid::covers(const std::array<double, 4>& box) const {
  const auto grid = bounding_box();
  const double tx = kRelativeTolerance * (grid[1] - grid[0]), tz = kRelativeTolerance * (grid[3] - grid[2]);
  return box[0] >= grid[0] - tx && box[1] <= grid[1] + tx && box[2] >= grid[2] - tz && box[3] <= grid[3] + tz;
}

std::array<double, 2> MaterialGrid::density_range() const { return range_of(density_); }
std::array<double, 2> MaterialGrid::p_wave_speed_range() const { return range_of(p_wave_speed_); }
std::array<double, 2> MaterialGrid::s_wave_speed_range() const { return range_of(s_wave_speed_); }

int MaterialGrid::n_interfaces_x() const {
  int n = 0;
  for (std::size_t k = 0; k + 1 < x_.size(); ++k) n += x_[k] == x_[k + 1] ? 1 : 0;
  return n;
}

int MaterialGrid::n_interfaces_z() const {
  int n = 0;
  for (std::size_t k = 0; k + 1 < z_.size(); ++k) n += z_[k] == z_[k + 1] ? 1 : 0;
  return n;
}

MaterialGrid read_material_grid(const std::string& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) {
      throw Error("cannot open the material grid file '" + path + "'" +
                  (std::filesystem::exists(path) ? std::string(" (unreadable)") : std::string(" (no such file)")));
    }
  }
  H5::Exception::dontPrint();
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 <= 0) {
    throw Error("the material grid file '" + path + "' is not an HDF5 file (write it with h5py or the HDF5 library: "
                "scripts/make_material_grid.py)");
  }
  try {
    const H5::H5File file(path, H5F_ACC_RDONLY);
    // A dataset of the expected rank, as float64; `shape` receives its dimensions.
    auto read = [&](const std::string& name, int rank, std::vector<hsize_t>& shape) {
      const std::string where = path + ": dataset '/" + name + "'";
      if (H5Lexists(file.getId(), name.c_str(), H5P_DEFAULT) <= 0 || file.childObjType(name) != H5O_TYPE_DATASET) {
        throw Error(path + ": no dataset '/" + name + "'; a material grid holds /x (nx), /z (nz), /density, "
                    "/p_wave_speed and /s_wave_speed (nz, nx), SI units (docs/SEM.md, \"Gridded media\")");
      }
      const H5::DataSet dataset = file.openDataSet(name);
      if (dataset.getTypeClass() != H5T_FLOAT) throw Error(where + " is not floating point (float32 or float64)");
      const H5::DataSpace space = dataset.getSpace();
      const int n_dims = space.getSimpleExtentNdims();
      shape.assign(static_cast<std::size_t>(std::max(n_dims, 0)), 0);
      if (n_dims > 0) space.getSimpleExtentDims(shape.data());
      if (n_dims != rank) {
        std::string text;
        for (std::size_t d = 0; d < shape.size(); ++d) text += (d > 0 ? ", " : "") + std::to_string(shape[d]);
        throw Error(where + " has rank " + std::to_string(n_dims) + " (shape (" + text + ")): expected " +
                    (rank == 1 ? "a 1-D array" : "a 2-D array of shape (nz, nx)"));
      }
      hsize_t size = 1;
      for (const hsize_t d : shape) size *= d;
      std::vector<double> values(static_cast<std::size_t>(size));
      if (size > 0) dataset.read(values.data(), H5::PredType::NATIVE_DOUBLE);
      return values;
    };
    std::vector<hsize_t> shape_x, shape_z, shape;
    std::vector<double> x = read("x", 1, shape_x);
    std::vector<double> z = read("z", 1, shape_z);
    std::vector<double> fields[3];
    const char* names[3] = {"density", "p_wave_speed", "s_wave_speed"};
    for (int f = 0; f < 3; ++f) {
      fields[f] = read(names[f], 2, shape);
      if (shape[0] != shape_z[0] || shape[1] != shape_x[0]) {
        throw Error(path + ": dataset '/" + names[f] + "' has shape (" + std::to_string(shape[0]) + ", " +
                    std::to_string(shape[1]) + "); expected (nz, nx) = (" + std::to_string(shape_z[0]) + ", " +
                    std::to_string(shape_x[0]) + ") from /z and /x (row iz, column ix: a transposed array has "
                    "shape (nx, nz))");
      }
    }
    return MaterialGrid(std::move(x), std::move(z), std::move(fields[0]), std::move(fields[1]), std::move(fields[2]),
                        path);
  } catch (const H5::Exception& error) {
    throw Error("cannot read the material grid file '" + path + "': " + error.getDetailMsg());
  }
}

}  // namespace cosim
