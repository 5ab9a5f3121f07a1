// A lattice bar pulled in tension (quasi-static, displacement control) breaks at the load the critical
// strain predicts, and only then.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "cosim/dem/calibration.hpp"
#include "cosim/dem/link_operator.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

TEST_CASE("a bar in tension breaks at the load the critical strain predicts", "[integration][dem][breaking]") {
  const cosim::Material material = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
  const double a = 5.0;
  const double h = 0.5 * std::sqrt(3.0) * a;
  const int n_rows = 6;
  const double length = 60.0 * a;
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, length, -(n_rows - 1) * h, 0.0);
  const auto packing = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, material);
  const double critical_strain = 1e-4;
  cosim::dem::BreakingThresholds thresholds;
  thresholds.normal_strain = critical_strain;
  cosim::dem::LinkOperator op(packing, thresholds);
  op.set_thread_count(1);
  const std::size_t n = packing.n_particles();
  // Predicted failure load (N/m): uniaxial stress σ = E' ε_c over the bar's height H = area / length, with the
  // plane-strain modulus E' = E / (1 − ν²); in the lattice the horizontal links then carry exactly ε_c.
  const double height = packing.total_area() / length;
  const double predicted = material.young_modulus / (1.0 - 0.25 * 0.25) * critical_strain * height;
  // Frictionless grips at both ends (u_x prescribed), one particle held vertically.
  std::vector<std::uint8_t> fixed(2 * n, 0);
  std::size_t anchor = n;
  for (std::size_t i = 0; i < n; ++i) {
    if (packing.x[i] < 0.51 * a || packing.x[i] > length - 0.51 * a) {
      fixed[2 * i] = 1;
      if (anchor == n || packing.z[i] < packing.z[anchor]) anchor = i;
    }
  }
  fixed[2 * anchor + 1] = 1;
  std::vector<double> u(2 * n, 0.0), force(2 * n);
  double load_at_break = 0.0, last_intact_load = 0.0;
  int broken = 0;
  for (int increment = 1; increment <= 200 && broken == 0; ++increment) {
    const double strain = 0.01 * increment * critical_strain;  // 1 % load steps
    for (std::size_t i = 0; i < n; ++i) {
      if (fixed[2 * i]) u[2 * i] = strain * packing.x[i];
    }
    cosim::dem::solve_quasi_static(op, u, fixed);
    op.apply(u.data(), nullptr, force.data(), nullptr, false);
    double load = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (packing.x[i] > length - 0.51 * a) load -= force[2 * i];
    }
    broken = static_cast<int>(op.apply(u.data(), nullptr, force.data(), nullptr, true).n_broken);
    if (broken > 0) {
      load_at_break = load;
    } else {
      last_intact_load = load;
    }
  }
  std::printf("bar %g m x %d rows, critical strain %.1e: predicted failure load %.6e N/m; first break at %.6e N/m "
              "(%+.3f %%, %d links), last intact load %.6e N/m (%+.3f %%)\n",
              length, n_rows, critical_strain, predicted, load_at_break, 100.0 * (load_at_break / predicted - 1.0),
              broken, last_intact_load, 100.0 * (last_intact_load / predicted - 1.0));
  REQUIRE(broken > 0);
  // The 5 %; the 1 % load steps bound the error by 1 % here.
  cosim::testing::record_result("dem.breaking.bar_failure_load_error", std::abs(load_at_break / predicted - 1.0),
                                cosim::testing::below(0.05), cosim::testing::Unit::fraction,
                                "bar in tension: |load at the first break / predicted failure load - 1| (a 1 % load "
                                "step falls on the predicted load: round-off)",
                                cosim::testing::Shown::round_off);
  CHECK(std::abs(load_at_break / predicted - 1.0) < 0.05);
  // ... and only then: nothing broke below the predicted load.
  CHECK(last_intact_load < predicted);
  CHECK(load_at_break >= predicted * (1.0 - 1e-9));
}
