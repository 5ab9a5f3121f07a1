#pragma once
// Test support: writes a material grid file (common/include/cosim/common/material_grid.hpp: /x, /z, /density,
// /p_wave_speed, /s_wave_speed) with the HDF5 C++ API, the datasets' shapes chosen by the test so that it can also
// write the bad files the reader must refuse.
//
//   cosim::testing::GridFile grid;
//   grid.x = {0.0, 100.0};  grid.z = {-100.0, 0.0};
//   grid.fill([](double x, double z) { return cosim::GridSample{2000.0, 2400.0, 1385.6}; });
//   grid.write(path);

#include <H5Cpp.h>

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "cosim/common/material_grid.hpp"

namespace cosim::testing {

struct GridFile {
  std::vector<double> x, z;
  std::vector<double> density, p_wave_speed, s_wave_speed;  ///< nz·nx each, row-major (iz·nx + ix)
  /// Dataset shapes as written: {} means the natural one ((nx), (nz), (nz, nx)).
  std::vector<hsize_t> shape_x, shape_z, shape_fields;
  std::vector<std::string> omit;  ///< datasets not to write ("density", ...)
  bool as_float32 = false;        ///< write the fields in single precision

  /// The values at the nodes from f(x, z) (a doubled coordinate gets f at the same point: set those rows by hand).
  void fill(const std::function<GridSample(double x, double z)>& f) {
    density.clear();
    p_wave_speed.clear();
    s_wave_speed.clear();
    for (const double zz : z) {
      for (const double xx : x) {
        const GridSample s = f(xx, zz);
        density.push_back(s.density);
        p_wave_speed.push_back(s.p_wave_speed);
        s_wave_speed.push_back(s.s_wave_speed);
      }
    }
  }

  void write(const std::string& path) const {
    H5::Exception::dontPrint();
    H5::H5File file(path, H5F_ACC_TRUNC);
    auto put = [&](const std::string& name, const std::vector<double>& values, std::vector<hsize_t> shape,
                   bool single) {
      for (const std::string& skipped : omit) {
        if (skipped == name) return;
      }
      const H5::DataSpace space(static_cast<int>(shape.size()), shape.data());
      const H5::PredType& type = single ? H5::PredType::NATIVE_FLOAT : H5::PredType::NATIVE_DOUBLE;
      H5::DataSet dataset = file.createDataSet(name, type, space);
      if (single) {
        const std::vector<float> narrow(values.begin(), values.end());
        dataset.write(narrow.data(), H5::PredType::NATIVE_FLOAT);
      } else {
        dataset.write(values.data(), H5::PredType::NATIVE_DOUBLE);
      }
    };
    const std::vector<hsize_t> fields =
        shape_fields.empty() ? std::vector<hsize_t>{z.size(), x.size()} : shape_fields;
    put("x", x, shape_x.empty() ? std::vector<hsize_t>{x.size()} : shape_x, false);
    put("z", z, shape_z.empty() ? std::vector<hsize_t>{z.size()} : shape_z, false);
    put("density", density, fields, as_float32);
    put("p_wave_speed", p_wave_speed, fields, as_float32);
    put("s_wave_speed", s_wave_speed, fields, as_float32);
  }
};

}  // namespace cosim::testing
