// The SEM in a gridded medium ([material.grid], material_grid.hpp; sem_model.cpp evaluates the grid at every GLL
// point, each element its own side of an interface):
//   - a grid of the issue's two layers with the interface written as a repeated z on element edges gives the
//     [[material.regions]] layer's seismograms bit for bit (and, without the repeated z, what a one-sided edge
//     row costs);
//   - material_at() and the snapshots' element materials are what the operator integrates;
//   - a grid that does not cover the mesh is refused with both boxes;
//   - a linear velocity gradient: the P arrival times against ray theory.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "../support/material_grid_file.hpp"
#include "cosim/common/config.hpp"
#include "cosim/common/material_grid.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_model.hpp"
#include "cosim/sem/sem_run.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::path(COSIM_BINARY_DIR) / "test_gridded_media";

cosim::sem::SemConfig config_in(const std::string& name, const std::string& text) {
  fs::create_directories(kDir);
  const fs::path file = kDir / name;
  std::ofstream(file) << text;
  return cosim::sem::load_sem_config(file.string());
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

double relative_l2(const std::vector<double>& values, const std::vector<double>& reference) {
  double difference = 0.0, norm = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    difference += (values[i] - reference[i]) * (values[i] - reference[i]);
    norm += reference[i] * reference[i];
  }
  return std::sqrt(difference / norm);
}

// The Lamb half-space (ρ = 2200 kg/m³, E = 18.8 GPa, ν = 1/4) by its wave speeds, and the issue's layer.
const cosim::Material kHalfSpace = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
const cosim::GridSample kHalf{kHalfSpace.density, kHalfSpace.p_wave_speed, kHalfSpace.s_wave_speed};
const cosim::GridSample kLayer{2000.0, 2400.0, 1385.6406};

// The two-layer grid on the box of configs/layered_sem_small.toml, x in [-800, 1600], z in [-1000, 0] m: the
// layer above z = -300 m, the half-space below. `z_below` is the z of the last half-space row: -300 repeats the
// interface's z (a sharp interface); another value leaves a ramp between z_below and -300.
void write_two_layers(const fs::path& file, double z_below) {
  cosim::testing::GridFile grid;
  grid.x = {-800.0, 1600.0};
  grid.z = {-1000.0, z_below, -300.0, 0.0};
  grid.fill([](double, double z) { return z < -300.0 ? kHalf : kLayer; });
  for (std::size_t ix = 0; ix < 2; ++ix) {  // row 1 is the half-space even when z_below == -300
    grid.density[2 + ix] = kHalf.density;
    grid.p_wave_speed[2 + ix] = kHalf.p_wave_speed;
    grid.s_wave_speed[2 + ix] = kHalf.s_wave_speed;
  }
  grid.write(file.string());
}

// configs/layered_sem_small.toml from its [mesh] on, to t = 0.8 s (the layer's Rayleigh wave has passed x500),
// after the given [material] tables.
std::string layered_small(const std::string& material) {
  const std::string text = read_text(fs::path(COSIM_SOURCE_DIR) / "configs" / "layered_sem_small.toml");
  std::string rest = text.substr(text.find("[mesh]"));
  const std::string duration = "duration = 1.1";
  REQUIRE(rest.find(duration) != std::string::npos);
  rest.replace(rest.find(duration), duration.size(), "duration = 0.8");
  return material + "\n" + rest;
}

cosim::sem::RunResult run(const cosim::sem::SemConfig& config) {
  cosim::sem::RunOptions options;
  options.write_files = false;
  return cosim::sem::run_sem(config, options);
}

}  // namespace

TEST_CASE("gridded SEM: two layers on a grid, the interface a repeated z on element edges, give the "
          "[[material.regions]] layer's seismograms bit for bit",
          "[integration][layered][grid]") {
  // configs/layered_sem_small.toml (20 m elements: z = -300 m is an element edge) three ways:
  //   regions: the half-space as [material] (by its wave speeds) and the layer as [[material.regions]]: each
  //            element takes the material at its centre;
  //   grid:    a 2 x 4 grid whose z = -300 m is written twice (half-space values below, the layer's above): the
  //            grid at every GLL point, a point on the interface taking the side of the element evaluating it.
  //            Every element point then has its element's material, so the operators, and the seismograms, are
  //            the same bits;
  //   ramp:    the same grid with the half-space's last row at z = -301 m instead: bilinear interpolation is
  //            continuous, so the GLL points on z = -300 m take the layer's value in the elements below too
  //            (no GLL point lies in the 1 m ramp: the nearest inner row is 3.45 m from an edge at degree 4).
  fs::create_directories(kDir);
  write_two_layers(kDir / "two_layers.h5", -300.0);
  write_two_layers(kDir / "two_layers_ramp.h5", -301.0);
  const std::string half = "[material]\ndensity = " + cosim::format_number(kHalf.density) + "\np_wave_speed = " +
                           cosim::format_number(kHalf.p_wave_speed) + "\ns_wave_speed = " +
                           cosim::format_number(kHalf.s_wave_speed) + "\n";
  const std::string layer = "[[material.regions]]\nname = \"sediments\"\nzmin = -300.0\nzmax = 0.0\n"
                            "density = 2000.0\np_wave_speed = 2400.0\ns_wave_speed = 1385.6406\n";
  const cosim::sem::SemConfig regions = config_in("layers_regions.toml", layered_small(half + layer));
  const cosim::sem::SemConfig grid =
      config_in("layers_grid.toml", layered_small("[material]\n[material.grid]\nfile = \"two_layers.h5\"\n"));
  const cosim::sem::SemConfig ramp =
      config_in("layers_ramp.toml", layered_small("[material]\n[material.grid]\nfile = \"two_layers_ramp.h5\"\n"));

  // The elements' materials (at their centres, what the snapshots show): 1800 in the layer, 4200 below.
  const cosim::sem::SemModel model(grid);
  int n_layer = 0, n_half = 0;
  for (int e = 0; e < model.mesh().n_elements(); ++e) {
    const cosim::Material& m = model.element_material(e);
    n_layer += m.density == kLayer.density && m.p_wave_speed == cosim::Material::from_wave_speeds(2000.0, 2400.0, 1385.6406).p_wave_speed;
    n_half += m.density == kHalf.density;
  }
  std::printf("grid model: %d elements of the layer, %d of the half-space (of %d)\n", n_layer, n_half,
              model.mesh().n_elements());
  CHECK(n_layer == 1800);
  CHECK(n_half == 4200);
  // On the interface material_at() answers for the element locate() picks (the lowest index: the one below).
  CHECK(model.material_at(500.0, -300.0).first.density == kHalf.density);
  CHECK(model.material_at(500.0, -299.0).first.density == kLayer.density);
  CHECK(model.material_at(500.0, -300.0).second.find("key 'material.grid.file'") != std::string::npos);
  const cosim::sem::SemModel ramp_model(ramp);
  CHECK(ramp_model.material_at(500.0, -300.0).first.density == kLayer.density);  // the ramp's edge row

  const auto a = run(regions);
  const auto b = run(grid);
  const auto c = run(ramp);
  REQUIRE(a.time_step == b.time_step);  // the same CFL step (the same vp at every point)
  REQUIRE(a.limits.stability == b.limits.stability);
  REQUIRE(a.seismograms.size() == b.seismograms.size());
  double largest = 0.0;
  for (std::size_t r = 0; r < a.seismograms.size(); ++r) {
    const cosim::Seismogram& sa = a.seismograms[r];
    const cosim::Seismogram& sb = b.seismograms[r];
    const cosim::Seismogram& sc = c.seismograms[r];
    REQUIRE(sa.uz.size() == sb.uz.size());
    long n_different = 0;
    for (std::size_t n = 0; n < sa.uz.size(); ++n) {
      n_different += (sa.ux[n] != sb.ux[n]) + (sa.uz[n] != sb.uz[n]);
      largest = std::max(largest, std::abs(sa.uz[n]));
    }
    const std::size_t n_ramp = std::min(sa.uz.size(), sc.uz.size());
    const double ramp_ux = relative_l2({sc.ux.begin(), sc.ux.begin() + static_cast<long>(n_ramp)},
                                       {sa.ux.begin(), sa.ux.begin() + static_cast<long>(n_ramp)});
    const double ramp_uz = relative_l2({sc.uz.begin(), sc.uz.begin() + static_cast<long>(n_ramp)},
                                       {sa.uz.begin(), sa.uz.begin() + static_cast<long>(n_ramp)});
    std::printf("%-10s grid vs regions: %ld of %zu samples differ; ramp grid vs regions: ux %.3f %%, uz %.3f %%\n",
                sa.name.c_str(), n_different, 2 * sa.uz.size(), 100.0 * ramp_ux, 100.0 * ramp_uz);
    CHECK(n_different == 0);
    // The ramp grid is another model: the half-space's top GLL row has the layer's material, a slice of about
    // w_0 h / 2 = 0.1 x 20 m / 2 = 1 m of every element below the interface, as if the layer were ~1 m thicker.
    // The surface waves feel it most: their phase velocity changes by ~1e-3 and over the 0.8 s to x1000 that is
    // a shift of ~0.8 ms, 2π f δt ≈ 7 % of a 14.5 Hz pulse (measured: 0.4-1 % at x250-x500, 4-6 % at x1000).
    // Asserted: the one-sided edge row matters (> 0.1 % everywhere), and a regression bound of 10 %.
    CHECK(std::min(ramp_ux, ramp_uz) > 1e-3);
    CHECK(std::max(ramp_ux, ramp_uz) < 0.1);
  }
  CHECK(largest > 1e-8);  // the waves got there
}

TEST_CASE("gridded SEM: material_at() and the element materials are what the operator integrates",
          "[unit][grid]") {
  // A smooth bilinear grid with an interface at z = -100 m (an element edge) on a 10 x 10 mesh of 20 m: at each
  // GLL point inside an element the lumped mass is ρ(x, z) J w of that element alone, with ρ the grid's value
  // there, which material_at() returns; on the interface each element contributes its own side's ρ.
  fs::create_directories(kDir);
  cosim::testing::GridFile file;
  file.x = {-100.0, 0.0, 100.0};
  file.z = {-200.0, -100.0, -100.0, 0.0};
  auto smooth = [](double x, double z) {
    return cosim::GridSample{2000.0 + 0.5 * x - 0.3 * z + 1e-3 * x * z, 3000.0 + x - z, 1700.0 + 0.4 * x - 0.5 * z};
  };
  file.fill(smooth);
  for (std::size_t ix = 0; ix < 3; ++ix) {  // row 2 (z = -100 m, above the interface): a softer medium
    file.density[2 * 3 + ix] = 1800.0;
    file.p_wave_speed[2 * 3 + ix] = 2000.0;
    file.s_wave_speed[2 * 3 + ix] = 1100.0;
  }
  for (std::size_t ix = 0; ix < 3; ++ix) {  // row 3 (z = 0) too: the upper cells are constant
    file.density[3 * 3 + ix] = 1800.0;
    file.p_wave_speed[3 * 3 + ix] = 2000.0;
    file.s_wave_speed[3 * 3 + ix] = 1100.0;
  }
  file.write((kDir / "smooth.h5").string());
  const cosim::sem::SemConfig config = config_in("smooth.toml", R"(
[material]
[material.grid]
file = "smooth.h5"

[mesh]
xmin = -100.0
xmax = 100.0
zmin = -200.0
zmax = 0.0
element_size = 20.0
degree = 4

[time]
duration = 0.01
dt = "auto"
)");
  const cosim::sem::SemModel model(config);
  const cosim::MaterialGrid& grid = config.material.grid();
  const auto& mesh = model.mesh();
  const auto& mass = model.elastic_operator().mass();
  const int n = mesh.degree();
  double worst_inside = 0.0, worst_interface = 0.0;
  int n_interface = 0;
  for (int e = 0; e < mesh.n_elements(); ++e) {
    for (int j = 0; j <= n; ++j) {
      for (int i = 0; i <= n; ++i) {
        const int g = mesh.global_index(e, i, j);
        const double x = mesh.x()[static_cast<std::size_t>(g)], z = mesh.z()[static_cast<std::size_t>(g)];
        const double jw = mesh.jacobian_weight(e, j * (n + 1) + i);
        if (i > 0 && i < n && j > 0 && j < n) {
          const double rho = model.material_at(x, z).first.density;
          CHECK(rho == grid.sample(x, z).density);
          worst_inside = std::max(worst_inside, std::abs(mass[static_cast<std::size_t>(g)] - rho * jw) / (rho * jw));
        } else if (j == n && i > 0 && i < n && std::abs(z + 100.0) < 1e-9) {
          // The top edge of an element below the interface: this element's ρ (the smooth field's) plus the
          // element above's (1800).
          ++n_interface;
          const double expected = smooth(x, -100.0).density * jw + 1800.0 * jw;
          worst_interface = std::max(worst_interface, std::abs(mass[static_cast<std::size_t>(g)] - expected) / expected);
        }
      }
    }
    // The snapshots' value: the grid at the element's centre.
    const auto centre = mesh.map_to_physical(e, 0.0, 0.0);
    CHECK(model.element_material(e).density == grid.sample(centre[0], centre[1]).density);
  }
  std::printf("lumped mass against rho J w: inner GLL points %.2e, %d interface points (both sides) %.2e\n",
              worst_inside, n_interface, worst_interface);
  CHECK(worst_inside <= 1e-15);
  CHECK(n_interface == 10 * (n - 1));
  CHECK(worst_interface <= 1e-15);
  // On the interface, material_at() answers for the element below (the lowest index), whose side is the smooth
  // field's; just above, the soft medium.
  CHECK(model.material_at(10.0, -100.0).first.density == smooth(10.0, -100.0).density);
  CHECK(model.material_at(10.0, -99.0).first.density == 1800.0);
}

TEST_CASE("gridded SEM: a grid that does not cover the mesh is refused with both boxes", "[unit][grid][bad_input]") {
  fs::create_directories(kDir);
  cosim::testing::GridFile file;
  file.x = {-100.0, 90.0};
  file.z = {-200.0, 0.0};
  file.fill([](double, double) { return kLayer; });
  file.write((kDir / "short.h5").string());
  const cosim::sem::SemConfig config = config_in("short.toml", R"(
[material]
[material.grid]
file = "short.h5"

[mesh]
xmin = -100.0
xmax = 100.0
zmin = -200.0
zmax = 0.0
element_size = 20.0

[time]
duration = 0.01
dt = "auto"
)");
  try {
    const cosim::sem::SemModel model(config);
    FAIL("the grid does not cover the mesh: expected an error");
  } catch (const cosim::Error& error) {
    const std::string message = error.what();
    std::printf("  message: %s\n", message.c_str());
    CHECK(message.find("short.toml:4:8: key 'material.grid.file' = \"short.h5\"") != std::string::npos);
    CHECK(message.find("the grid (x in [-100, 90], z in [-200, 0] m) does not cover the mesh's bounding box (x in "
                       "[-100, 100], z in [-200, 0] m)") != std::string::npos);
  }
}

TEST_CASE("gridded SEM: P arrival times in a linear velocity gradient against ray theory", "[integration][grid]") {
  // vp(z) = v0 + k (−z), v0 = 2000 m/s at the surface, k = 2 /s (4400 m/s at z = −1200 m), vs = vp/√3, ρ = 2200:
  // a 2 x 2 grid, exactly linear in z. An explosive line source at (0, −600) m radiates P; receivers 400 m away
  // up, down, sideways and obliquely. In a medium whose speed is linear in depth the rays are circular arcs and
  // the travel time between two points at distance R, of speeds v1 and v2, is
  //     T = (1/k) arccosh(1 + k² R² / (2 v1 v2))
  // (straight up or down: (1/k) |ln(v2/v1)|). The SEM's arrival is measured against a homogeneous run (vp =
  // v(source) = 3200 m/s, where it is R/3200 s) by the lag of the cross-correlation of the radial displacements:
  // T = R/3200 + lag. The same measure between two homogeneous media (3200 and 2400 m/s) gives the method's own
  // error, from the 2-D waveform's dependence on the travel time (the line source's 1/sqrt(t² − T²) tail) and the
  // SEM's dispersion.
  constexpr double kV0 = 2000.0, kGradient = 2.0, kDelay = 0.1, kDt = 2e-4;
  fs::create_directories(kDir);
  cosim::testing::GridFile file;
  file.x = {-600.0, 600.0};
  file.z = {-1200.0, 0.0};
  file.fill([&](double, double z) {
    const double vp = kV0 - kGradient * z;
    return cosim::GridSample{2200.0, vp, vp / std::sqrt(3.0)};
  });
  file.write((kDir / "gradient.h5").string());
  struct Station {
    const char* name;
    double x, z;
  };
  const double d = 400.0 / std::sqrt(2.0);
  const Station stations[] = {{"up", 0.0, -200.0}, {"down", 0.0, -1000.0}, {"side", 400.0, -600.0},
                              {"up_side", d, -600.0 + d}, {"down_side", -d, -600.0 - d}};
  auto problem = [&](const std::string& material, double duration) {
    std::string text = material + R"(
[mesh]
xmin = -600.0
xmax = 600.0
zmin = -1200.0
zmax = 0.0
element_size = 20.0
degree = 4
absorbing = ["left", "right", "bottom", "top"]

[source]
mechanism = "explosive"
x = 0.0
z = -600.0
moment = 1.0e6
central_frequency = 14.5
delay = 0.1

[time]
duration = )" + cosim::format_number(duration) + "\ndt = " + cosim::format_number(kDt) + "\n";
    for (const Station& s : stations) {
      text += "\n[[receivers]]\nname = \"" + std::string(s.name) + "\"\nx = " + cosim::format_number(s.x) +
              "\nz = " + cosim::format_number(s.z) + "\n";
    }
    return text;
  };
  auto homogeneous = [](double vp) {
    return "[material]\ndensity = 2200.0\np_wave_speed = " + cosim::format_number(vp) + "\ns_wave_speed = " +
           cosim::format_number(vp / std::sqrt(3.0)) + "\n";
  };
  const double duration = 0.36;  // the latest arrival (0.144 s) + the delay + a Ricker width
  const auto gradient = run(config_in("gradient.toml", problem("[material]\n[material.grid]\nfile = \"gradient.h5\"\n", duration)));
  const auto reference = run(config_in("gradient_reference.toml", problem(homogeneous(3200.0), duration)));
  const auto slow = run(config_in("gradient_slow.toml", problem(homogeneous(2400.0), 0.4)));

  // The lag (s) maximising Σ a(t) b(t − lag) over t within ±0.08 s of `centre`, to a fraction of dt (parabola
  // through the best integer lag and its neighbours).
  auto radial = [](const cosim::Seismogram& s) {
    const double r = std::hypot(s.x, s.z + 600.0);
    std::vector<double> u(s.ux.size());
    for (std::size_t n = 0; n < u.size(); ++n) u[n] = (s.ux[n] * s.x + s.uz[n] * (s.z + 600.0)) / r;
    return u;
  };
  auto lag_of = [&](const std::vector<double>& a, const std::vector<double>& b, double centre) {
    const long first = static_cast<long>((centre - 0.08) / kDt), last = static_cast<long>((centre + 0.08) / kDt);
    auto correlation = [&](long m) {
      double sum = 0.0;
      for (long n = first; n <= last; ++n) {
        const long k = n - m;
        if (n >= 0 && n < static_cast<long>(a.size()) && k >= 0 && k < static_cast<long>(b.size())) sum += a[n] * b[k];
      }
      return sum;
    };
    long best = 0;
    double best_value = -1e300;
    for (long m = -200; m <= 300; ++m) {
      const double c = correlation(m);
      if (c > best_value) {
        best_value = c;
        best = m;
      }
    }
    const double cm = correlation(best - 1), c0 = best_value, cp = correlation(best + 1);
    return (static_cast<double>(best) + 0.5 * (cm - cp) / (cm - 2.0 * c0 + cp)) * kDt;
  };

  // The method's own error: two homogeneous media, lag R/2400 − R/3200 exactly.
  const double expected_lag = 400.0 / 2400.0 - 400.0 / 3200.0;
  double method_error = 0.0;
  for (std::size_t r = 0; r < slow.seismograms.size(); ++r) {
    const double lag = lag_of(radial(slow.seismograms[r]), radial(reference.seismograms[r]), kDelay + 400.0 / 2400.0);
    method_error = std::max(method_error, std::abs(lag - expected_lag));
  }
  std::printf("control, homogeneous 2400 against 3200 m/s: lag error up to %.3f ms (of %.3f ms)\n", 1e3 * method_error,
              1e3 * expected_lag);
  CHECK(method_error <= 2e-4);

  double worst = 0.0;
  for (std::size_t r = 0; r < gradient.seismograms.size(); ++r) {
    const cosim::Seismogram& s = gradient.seismograms[r];
    const double v1 = kV0 + kGradient * 600.0, v2 = kV0 - kGradient * s.z;
    const double distance = std::hypot(s.x, s.z + 600.0);
    const double ray = std::acosh(1.0 + kGradient * kGradient * distance * distance / (2.0 * v1 * v2)) / kGradient;
    const double measured =
        distance / 3200.0 + lag_of(radial(s), radial(reference.seismograms[r]), kDelay + ray);
    const double error = measured - ray;
    worst = std::max(worst, std::abs(error));
    std::printf("%-9s (%7.2f, %8.2f) m: ray theory %.4f ms, SEM %.4f ms (error %+.3f ms; homogeneous %.4f ms)\n",
                s.name.c_str(), s.x, s.z, 1e3 * ray, 1e3 * measured, 1e3 * error, 1e3 * distance / 3200.0);
  }
  // The gradient moves the arrivals from the homogeneous 125 ms by -13.4 ms (down) to +18.8 ms (up), the bending
  // of the sideways ray by -0.32 ms. Measured errors: at most 0.05 ms (0.04 % of T), within the method's own
  // (0.06 ms). Bound: 0.2 ms, 0.15 % of T and about 1 % of the gradient's shift of the up and down arrivals.
  CHECK(worst <= 2e-4);
}

TEST_CASE("gridded SEM: configs/gridded_sem_small.toml, its grid made by the command it documents, runs with its "
          "energy balanced",
          "[integration][grid]") {
  // The command is read from the example's header (the line running scripts/make_material_grid.py) and run with
  // the output redirected here, so that the documented command is the tested one.
  fs::create_directories(kDir);
  const fs::path example = fs::path(COSIM_SOURCE_DIR) / "configs" / "gridded_sem_small.toml";
  std::string command;
  {
    std::ifstream in(example);
    for (std::string line; std::getline(in, line);) {
      if (line.find("make_material_grid.py") != std::string::npos && line.find("/usr/bin/python3") != std::string::npos) {
        command = line.substr(line.find("/usr/bin/python3"));
        break;
      }
    }
  }
  REQUIRE_FALSE(command.empty());
  const std::string output = "configs/gridded_sem_small.h5";
  REQUIRE(command.find(output) != std::string::npos);
  command.replace(command.find(output), output.size(), "'" + (kDir / "gridded_sem_small.h5").string() + "'");
  command.replace(0, std::string("/usr/bin/python3").size(), COSIM_TEST_PYTHON);
  command = "cd '" + std::string(COSIM_SOURCE_DIR) + "' && " + command;
  std::printf("%s\n", command.c_str());
  REQUIRE(std::system(command.c_str()) == 0);
  fs::copy_file(example, kDir / "gridded_sem_small.toml", fs::copy_options::overwrite_existing);
  cosim::sem::SemConfig config = cosim::sem::load_sem_config((kDir / "gridded_sem_small.toml").string());
  REQUIRE(config.material.has_grid());
  CHECK(config.material.grid().n_interfaces_z() == 1);

  // As documented: linear in z in the sediments (at an element's centre z = -150 m: vp 2300 m/s, ρ 2000 kg/m³),
  // the Lamb half-space below -300 m, exactly.
  const cosim::sem::SemModel model(config);
  const cosim::Material& sediment = model.element_material(model.mesh().locate(10.0, -150.0).element);
  const cosim::Material& half = model.element_material(model.mesh().locate(10.0, -310.0).element);
  std::printf("element centred at z = -150 m: rho %.6f, vp %.6f, vs %.6f; below -300 m: vp %.12g m/s\n",
              sediment.density, sediment.p_wave_speed, sediment.s_wave_speed, half.p_wave_speed);
  CHECK(std::abs(sediment.p_wave_speed - 2300.0) <= 1e-9);
  CHECK(std::abs(sediment.density - 2000.0) <= 1e-9);
  CHECK(std::abs(sediment.s_wave_speed - 2300.0 / std::sqrt(3.0)) <= 1e-9);
  CHECK(std::abs(half.p_wave_speed - kHalfSpace.p_wave_speed) <= 1e-9);

  config.output.energy_every = 1;
  const auto result = run(config);
  const auto& balance = result.energy.column("balance");
  const auto& work = result.energy.column("source_work");
  const double max_work = *std::max_element(work.begin(), work.end());
  double worst = 0.0;
  for (const double b : balance) worst = std::max(worst, std::abs(b));
  std::printf("%ld steps of %.4g s: max |E_k + E_s + W_abs - W_src| / max W_src = %.3e\n", result.n_steps,
              result.time_step, worst / max_work);
  // The bound of the structured and Gmsh runs (test_sem_model.cpp, test_gmsh_run.cpp): O(dt²) of the work sums.
  CHECK(worst / max_work < 2e-3);
  for (const cosim::Seismogram& s : result.seismograms) {
    double peak = 0.0;
    for (std::size_t n = 0; n < s.uz.size(); ++n) peak = std::max(peak, std::hypot(s.ux[n], s.uz[n]));
    CHECK(peak > 0.0);
    CHECK(std::isfinite(peak));
  }
}
