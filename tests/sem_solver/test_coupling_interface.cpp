// The SEM's side of the coupling: the hole and the α1 weighting of the bridging zone, C1 (interpolation at
// the interface points), H1 = C1 M1⁻¹ C1ᵀ and the multiplier correction a ← a − M1⁻¹ C1ᵀ Λ.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include "cosim/common/config.hpp"
#include "cosim/sem/sem_model.hpp"

namespace {

cosim::sem::SemConfig small_config() {
  return cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[mesh]
xmin = 0.0
xmax = 400.0
zmin = -200.0
zmax = 0.0
element_size = 20.0
degree = 4
absorbing = ["left", "right", "bottom"]
[source]
x = 60.0
z = 0.0
direction = [0.0, -1.0]
amplitude = 2.0e5
central_frequency = 14.5
delay = 0.05
[time]
duration = 0.1
dt = "auto"
)",
                                                                            "coupling.toml"));
}

cosim::PartitionOfUnity patch() {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(140.0, 300.0, -120.0, 0.0, {"top"});
  pu.overlap_width = 40.0;  // two SEM elements
  pu.minimum = 0.1;
  return pu;
}

}  // namespace

TEST_CASE("SEM hole and alpha1 weighting of the bridging zone", "[unit][sem][coupling]") {
  const auto config = small_config();
  const cosim::sem::SemModel full(config);
  const cosim::sem::SemModel holed(config, {patch()});
  // DEM-only region [180, 260] x [-80, 0]: 4 x 4 = 16 elements of 20 m removed.
  std::printf("elements: %d without the hole, %d with it\n", full.mesh().n_elements(), holed.mesh().n_elements());
  CHECK(full.mesh().n_elements() - holed.mesh().n_elements() == 16);
  // The weighted mass is ρ ∫ α1 over the holed mesh: between ρ·(area − patch) and ρ·(area − hole).
  double mass = 0.0;
  for (double m : holed.elastic_operator().mass()) mass += m;
  const double rho = 2200.0;
  const double area = 400.0 * 200.0, patch_area = 160.0 * 120.0, hole_area = 80.0 * 80.0;
  std::printf("weighted mass %.6e kg/m, bounds [%.6e, %.6e]\n", mass, rho * (area - patch_area), rho * (area - hole_area));
  CHECK(mass > rho * (area - patch_area));
  CHECK(mass < rho * (area - hole_area));
  // α1 on the hole's edge is the floor, never zero (no massless point).
  double smallest = 1.0;
  for (double a : holed.elastic_operator().weight()) smallest = std::min(smallest, a);
  CHECK(smallest == Approx(0.1));
}

TEST_CASE("SEM interface operator H1 = C1 M1^-1 C1^T and the multiplier correction", "[unit][sem][coupling]") {
  const auto config = small_config();
  cosim::sem::SemModel model(config, {patch()});
  model.set_time_step(1e-4);
  // Interface points along Γ1 and Γ2 at a spacing that is not commensurate with the GLL points.
  std::vector<double> x, z;
  for (double s = 140.0; s <= 300.0; s += 7.3) { x.push_back(s); z.push_back(-120.0); }
  for (double s = -117.0; s <= 0.0; s += 6.1) { x.push_back(140.0); z.push_back(s); x.push_back(300.0); z.push_back(s); }
  for (double s = -80.0; s <= 0.0; s += 5.9) { x.push_back(180.0); z.push_back(s); }
  model.set_interface_points(x, z);
  const std::size_t n = model.n_interface_rows();
  const cosim::SparseTriplets h = model.interface_operator();
  std::map<std::pair<std::int64_t, std::int64_t>, double> dense;
  for (std::size_t k = 0; k < h.size(); ++k) dense[{h.rows[k], h.cols[k]}] += h.values[k];
  double asymmetry = 0.0, largest = 0.0;
  for (const auto& [index, value] : dense) {
    largest = std::max(largest, std::abs(value));
    asymmetry = std::max(asymmetry, std::abs(value - dense[{index.second, index.first}]));
  }
  std::printf("H1: %zu rows, %zu stored entries, max |H - H^T| / max |H| = %.3e\n", n, dense.size(), asymmetry / largest);
  CHECK(asymmetry == 0.0);  // built symmetric entry by entry
  CHECK(dense.size() == h.size());  // assembled: each entry sent once (points in one element share its GLL points)
  for (std::size_t r = 0; r < n; ++r) CHECK(dense[{static_cast<std::int64_t>(r), static_cast<std::int64_t>(r)}] > 0.0);

  // Step once with the source, then apply random multipliers: the corrected interface acceleration must be
  // C1 a = g1 − H1 Λ exactly (to round-off): the correction is consistent with the operator sent to the coupler.
  for (int step = 0; step < 600; ++step) model.step();
  model.predict();
  model.compute_free_acceleration();
  std::vector<double> g(n), corrected(n), lambda(n);
  model.interface_acceleration(g.data());
  std::mt19937 generator(7);
  std::normal_distribution<double> normal(0.0, 1.0e3);
  for (double& l : lambda) l = normal(generator);
  model.apply_interface_multipliers(lambda.data());
  model.interface_acceleration(corrected.data());
  double worst = 0.0, scale = 0.0;
  for (std::size_t r = 0; r < n; ++r) {
    double h_lambda = 0.0;
    for (std::size_t c = 0; c < n; ++c) {
      const auto it = dense.find({static_cast<std::int64_t>(r), static_cast<std::int64_t>(c)});
      if (it != dense.end()) h_lambda += it->second * lambda[c];
    }
    worst = std::max(worst, std::abs(corrected[r] - (g[r] - h_lambda)));
    scale = std::max(scale, std::abs(h_lambda));
  }
  std::printf("max |C1 a - (g1 - H1 Lambda)| / max |H1 Lambda| = %.3e\n", worst / scale);
  CHECK(worst / scale < 1e-13);
}

TEST_CASE("SEM interface points outside the mesh or on a Stacey edge are refused", "[unit][sem][coupling]") {
  const auto config = small_config();
  cosim::sem::SemModel model(config, {patch()});
  CHECK_THROWS_WITH(model.set_interface_points({220.0}, {-40.0}), Catch::Contains("is not in the SEM mesh"));
  CHECK_THROWS_WITH(model.set_interface_points({100.0}, {-200.0}), Catch::Contains("Stacey absorbing edge"));
}

TEST_CASE("SEM alpha1 on Gamma2 through the elements' midlines does not depend on the coordinates' round-off",
          "[unit][sem][coupling]") {
  // The patch's sides x = 150 and x = 290 run through the middle GLL column of 20 m elements of degree 4 (their
  // points at x = 150 exactly, up to the round-off of the element map). α1 jumps there, from 1 outside to the
  // band's outer value 1 − minimum: such a point belongs to the band (as the DEM's particles on Γ2 do), whatever
  // the last bits of its x. The same patch moved by ±1e-13 m (a round-off-sized shift of Γ2 across those points)
  // must give the same weights.
  const auto config = small_config();
  auto weights = [&](double shift) {
    cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(150.0 + shift, 290.0 + shift, -120.0, 0.0, {"top"});
    pu.overlap_width = 40.0;
    pu.minimum = 0.1;
    const cosim::sem::SemModel model(config, {pu});
    return std::make_pair(model.elastic_operator().weight(), model.mesh().x());
  };
  const auto [reference, x] = weights(0.0);
  std::size_t on_gamma2 = 0;
  for (std::size_t g = 0; g < x.size(); ++g) {
    if (std::abs(x[g] - 150.0) < 1e-9 || std::abs(x[g] - 290.0) < 1e-9) ++on_gamma2;
  }
  double worst = 0.0;
  for (const double shift : {-1e-13, 1e-13}) {
    const auto moved = weights(shift).first;
    REQUIRE(moved.size() == reference.size());
    for (std::size_t g = 0; g < moved.size(); ++g) worst = std::max(worst, std::abs(moved[g] - reference[g]));
  }
  std::printf("alpha1 at the %zu GLL points on the vertical sides of Gamma2: max change %.3g under a 1e-13 m shift\n",
              on_gamma2, worst);
  CHECK(on_gamma2 > 0);
  CHECK(worst <= 1e-12);  // the ramp's own change over 1e-13 m is ~2e-15
}

#ifdef COSIM_HAVE_OPENMP
#include <omp.h>

TEST_CASE("SEM interface rows on several threads: C1 a, C1^T Lambda and the multipliers' work bit for bit",
          "[unit][sem][coupling]") {
  // Tied points every metre over the band (12 641 rows, ~25 weights each: above the loops' thresholds, so the
  // interface loops run on the threads), the same state and multipliers at 1 and at 2 threads. Only the
  // interface operations change thread count; the sweeps run on one.
  const int default_threads = omp_get_max_threads();
  std::vector<double> x, z;
  for (double px = 140.0; px <= 300.0; px += 1.0) {
    for (double pz = -120.0; pz <= 0.0; pz += 1.0) {
      if (px > 179.5 && px < 260.5 && pz > -80.5) continue;  // the hole [180, 260] x [-80, 0] and its edges
      x.push_back(px);
      z.push_back(pz);
    }
  }
  struct Outcome {
    std::vector<double> free, corrected, displacement;
    double work = 0.0;
  };
  auto run = [&](int threads) {
    omp_set_num_threads(1);
    cosim::sem::SemModel model(small_config(), {patch()});
    model.set_time_step(1e-4);
    model.set_interface_points(x, z);
    const std::size_t n = model.n_interface_rows();
    std::vector<double> lambda(n);
    std::mt19937 generator(3);
    std::normal_distribution<double> normal(0.0, 1.0e3);
    for (double& l : lambda) l = normal(generator);
    Outcome out{std::vector<double>(n), std::vector<double>(n), std::vector<double>(n), 0.0};
    for (int step = 0; step < 400; ++step) model.step();
    for (int level = 0; level < 2; ++level) {  // two levels: the work's trapezoid uses the previous Λ
      omp_set_num_threads(threads);
      model.predict();  // u⁺ − u at the touched points, C1 (u⁺ − u) per row
      omp_set_num_threads(1);
      model.compute_free_acceleration();
      omp_set_num_threads(threads);
      model.interface_acceleration(out.free.data());
      model.apply_interface_multipliers(lambda.data());
      model.interface_acceleration(out.corrected.data());
      omp_set_num_threads(1);
      model.correct();
    }
    omp_set_num_threads(threads);
    model.interface_displacement(out.displacement.data());
    out.work = model.multiplier_work();
    return out;
  };
  const Outcome one = run(1), two = run(2);
  std::printf("%zu interface rows; multipliers' work %.17g J/m on 1 thread, %.17g on 2\n", x.size(), one.work, two.work);
  CHECK(x.size() > 8192);
  CHECK(one.free == two.free);
  CHECK(one.corrected == two.corrected);
  CHECK(one.displacement == two.displacement);
  CHECK(one.work == two.work);
  CHECK(one.work != 0.0);
  omp_set_num_threads(default_threads);
}
#endif
