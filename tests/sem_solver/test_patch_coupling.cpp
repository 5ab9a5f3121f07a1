// The SEM as the patch of the bridging zone (point owner, sem_solver/include/cosim/sem/patch_coupling.hpp): the
// GLL points that carry the multipliers are exactly those on Γ1 ∪ Γ2, the masses are weighted by α2, H2 is
// diag(1/m) of those weighted masses, C2 = −selection, and the configuration of the role is strict.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/sem/patch_coupling.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_model.hpp"
#include "cosim/sem/sem_participant.hpp"

namespace {

// The patch P = [0, 160] x [-96, 0] m, band w = 40 m: 16 m elements of degree 4 put their midpoints on Γ1
// (40 m = 2.5 elements), as the 8 m elements of configs/lamb_coupled_sem_sem*.toml do for w = 60 m.
constexpr double kXmin = 0.0, kXmax = 160.0, kZmin = -96.0, kZmax = 0.0, kWidth = 40.0;

// A coupled configuration: a surrounding SEM `sem` (not used here beyond parsing) and the patch `patch`.
// `patch_extra` goes into [patch.coupling]; `mesh_size` and `absorbing` into [patch.mesh].
std::string coupled_text(const std::string& patch_coupling, double element_size = 16.0,
                         const std::string& absorbing = "[]", const std::string& point_owner = "patch",
                         double patch_xmin = kXmin) {
  return R"(
[coupling]
duration = 0.1
dt = "auto"
[coupling.overlap]
xmin = 0.0
xmax = 160.0
zmin = -96.0
zmax = 0.0
width = 40.0
profile = "constant"
value = 0.5
[coupling.participants]
point_owner = ")" + point_owner + R"("
sem = "sem_solver"
patch = "sem_solver"
[sem.material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[sem.mesh]
xmin = -200.0
xmax = 400.0
zmin = -300.0
zmax = 0.0
element_size = 20.0
[patch.coupling]
)" + patch_coupling + R"(
[patch.material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[patch.mesh]
xmin = )" + cosim::format_number(patch_xmin) + R"(
xmax = 160.0
zmin = -96.0
zmax = 0.0
element_size = )" + cosim::format_number(element_size) + R"(
degree = 4
absorbing = )" + absorbing + "\n";
}

cosim::PartitionOfUnity overlap() {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(kXmin, kXmax, kZmin, kZmax, {"top"});
  pu.overlap_width = kWidth;
  pu.profile = cosim::WeightProfile::constant;
  pu.constant_value = 0.5;
  return pu;
}

cosim::sem::SemConfig patch_config(const std::string& text = coupled_text("role = \"point_owner\"")) {
  return cosim::sem::parse_sem_section(*cosim::ConfigDocument::parse_string(text, "patch.toml"), "patch");
}

cosim::sem::SemCouplingOptions owner_options() {
  cosim::sem::SemCouplingOptions options;
  options.overlap = overlap();
  options.role = cosim::protocol::Role::point_owner;
  return options;
}

// Independent of patch_coupling.cpp: Γ2 is P's left, right and bottom edges (the top is the free surface),
// Γ1 the hole's left, right and bottom edges x = 40, x = 120 (z ≥ −56), z = −56 (40 ≤ x ≤ 120).
bool on_gamma(double x, double z) {
  const double eps = 1e-6;
  auto near = [eps](double a, double b) { return std::abs(a - b) < eps; };
  const bool gamma2 = near(x, kXmin) || near(x, kXmax) || near(z, kZmin);
  const bool in_hole_x = x > kXmin + kWidth - eps && x < kXmax - kWidth + eps;
  const bool gamma1 = ((near(x, kXmin + kWidth) || near(x, kXmax - kWidth)) && z > kZmin + kWidth - eps) ||
                      (near(z, kZmin + kWidth) && in_hole_x);
  return gamma2 || gamma1;
}

}  // namespace

TEST_CASE("SEM point owner: the multipliers sit exactly on the GLL points of Gamma1 and Gamma2",
          "[unit][sem][coupling]") {
  const auto config = patch_config();
  CHECK(config.coupling_role == cosim::protocol::Role::point_owner);
  const cosim::sem::SemParticipant participant(config, owner_options());
  CHECK(participant.role() == cosim::protocol::Role::point_owner);
  const auto& mesh = participant.model().mesh();
  CHECK(mesh.n_elements() == 10 * 6);  // the whole patch: no hole

  std::vector<int> expected;
  for (int g = 0; g < mesh.n_points(); ++g) {
    if (on_gamma(mesh.x()[static_cast<std::size_t>(g)], mesh.z()[static_cast<std::size_t>(g)])) expected.push_back(g);
  }
  // 41 x 25 GLL lines. Γ2: 25 + 25 + 39 = 89 points; Γ1: 15 + 15 + 19 = 49 (z = −56 is GLL line 14 from the top).
  std::printf("interface GLL points: %zu selected, %zu expected (89 on Gamma2 + 49 on Gamma1)\n",
              participant.interface_nodes().size(), expected.size());
  CHECK(expected.size() == 89 + 49);
  CHECK(participant.interface_nodes() == expected);

  // The points sent to the coupler are those points' coordinates.
  const auto points = participant.interface_points();
  REQUIRE(points.x_m.size() == expected.size());
  for (std::size_t k = 0; k < expected.size(); ++k) {
    CHECK(points.x_m[k] == mesh.x()[static_cast<std::size_t>(expected[k])]);
    CHECK(points.z_m[k] == mesh.z()[static_cast<std::size_t>(expected[k])]);
  }
}

TEST_CASE("SEM point owner: multipliers over the band are refused with the fix", "[unit][sem][coupling][config]") {
  const auto config = patch_config();
  const cosim::sem::SemModel model(config, owner_options());
  auto pu = overlap();
  pu.multipliers = cosim::MultiplierPlacement::band;
  try {
    (void)cosim::sem::select_patch_interface(model.mesh(), pu, 1e-7, "patch.toml");
    FAIL("a SEM point owner accepted multipliers = \"band\"");
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    CHECK_THAT(error.what(), Catch::Contains("patch.toml") && Catch::Contains("multipliers = \"edges\""));
  }
}

TEST_CASE("SEM point owner: alpha2-weighted masses, H2 = diag(1/m), C2 = -selection", "[unit][sem][coupling]") {
  const auto config = patch_config();
  cosim::sem::SemModel model(config, owner_options());  // what SemParticipant holds, driven directly here
  const auto& mesh = model.mesh();
  const auto pu = overlap();
  const std::vector<int> nodes = cosim::sem::select_patch_interface(mesh, pu, 1e-7, "patch.toml").points;
  model.set_interface_nodes(nodes);
  const cosim::sem::SemModel unweighted(config);  // the same mesh with α ≡ 1

  // α2 = 1 in the DEM-only region (depth > w), ½ in the band and on Γ (never 0). Each element integrates its own
  // side's α2 at its edge points (ElasticOperator), but here Γ1 runs along the midlines of the 16 m elements
  // (as in configs/lamb_coupled_sem_sem*.toml with 8 m elements): its GLL points are inside the elements that
  // straddle it, or on edges between two such elements, and take α2(Γ1) = ½ in all of them. So M = α2 M(α ≡ 1)
  // at every point, and the total mass misses part of the DEM-only side of those elements (GLL does not
  // integrate a jump inside an element exactly). The case with Γ1 on element edges is the next test.
  double worst = 0.0, total = 0.0;
  for (int g = 0; g < mesh.n_points(); ++g) {
    const auto p = static_cast<std::size_t>(g);
    const double depth = pu.depth_in_patch(mesh.x()[p], mesh.z()[p]);
    const double alpha2 = depth > kWidth + 1e-6 ? 1.0 : 0.5;
    CHECK(model.elastic_operator().weight()[p] == alpha2);
    worst = std::max(worst, std::abs(model.elastic_operator().mass()[p] /
                                     (alpha2 * unweighted.elastic_operator().mass()[p]) - 1.0));
    total += model.elastic_operator().mass()[p];
  }
  const double area = (kXmax - kXmin) * (kZmax - kZmin);
  const double deep_area = (kXmax - kXmin - 2.0 * kWidth) * (kZmax - kZmin - kWidth);
  const double exact_total = 2200.0 * (0.5 * (area - deep_area) + deep_area);
  std::printf("Gamma1 inside elements: max |M / (alpha2 M_unweighted) - 1| = %.3e; total mass %.9e kg/m, "
              "rho * int alpha2 = %.9e (rel. %.3e)\n",
              worst, total, exact_total, total / exact_total - 1.0);
  CHECK(worst < 1e-14);
  CHECK(total < exact_total * (1.0 - 1e-3));  // a jump inside the elements: not integrated exactly

  // H2 = C2 M2⁻¹ C2ᵀ: exactly one diagonal entry per row, 1/m of the weighted mass at the point.
  const cosim::SparseTriplets h = model.interface_operator();
  std::map<std::pair<std::int64_t, std::int64_t>, double> dense;
  for (std::size_t k = 0; k < h.size(); ++k) dense[{h.rows[k], h.cols[k]}] += h.values[k];
  CHECK(h.n_rows == static_cast<std::int64_t>(2 * nodes.size()));
  CHECK(dense.size() == 2 * nodes.size());
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    const double inverse_mass = 1.0 / model.elastic_operator().mass()[static_cast<std::size_t>(nodes[k])];
    for (int c = 0; c < 2; ++c) {
      const auto r = static_cast<std::int64_t>(2 * k + c);
      CHECK(dense[{r, r}] == Approx(inverse_mass).epsilon(1e-15));
    }
  }

  // C2 U = −U at those points; C2 a = −a; the correction a ← a − M2⁻¹ C2ᵀ Λ = a + Λ/m, so C2 a = g2 − H2 Λ.
  model.set_time_step(1e-4);
  std::mt19937 generator(11);
  std::normal_distribution<double> normal(0.0, 1.0e-6);
  std::vector<double> u(2 * static_cast<std::size_t>(mesh.n_points())), v(u.size());
  for (double& value : u) value = normal(generator);
  for (double& value : v) value = normal(generator);
  model.set_state(u, v);
  const std::size_t n = 2 * nodes.size();
  std::vector<double> cu(n), g(n), corrected(n), lambda(n);
  model.interface_displacement(cu.data());
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    for (int c = 0; c < 2; ++c) CHECK(cu[2 * k + c] == -u[2 * static_cast<std::size_t>(nodes[k]) + c]);
  }
  model.predict();
  model.compute_free_acceleration();
  model.interface_acceleration(g.data());
  const auto& a = model.integrator().acceleration();
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    for (int c = 0; c < 2; ++c) CHECK(g[2 * k + c] == -a[2 * static_cast<std::size_t>(nodes[k]) + c]);
  }
  std::normal_distribution<double> force(0.0, 1.0e3);
  for (double& l : lambda) l = force(generator);
  model.apply_interface_multipliers(lambda.data());
  model.interface_acceleration(corrected.data());
  double residual = 0.0, scale = 0.0;
  for (std::size_t r = 0; r < n; ++r) {
    const double h_lambda = dense[{static_cast<std::int64_t>(r), static_cast<std::int64_t>(r)}] * lambda[r];
    residual = std::max(residual, std::abs(corrected[r] - (g[r] - h_lambda)));
    scale = std::max(scale, std::abs(h_lambda));
  }
  std::printf("max |C2 a - (g2 - H2 Lambda)| / max |H2 Lambda| = %.3e\n", residual / scale);
  CHECK(residual / scale < 1e-13);
}

TEST_CASE("SEM point owner: the role's configuration is strict", "[unit][sem][coupling]") {
  using Catch::Contains;
  auto parse = [](const std::string& text) { return patch_config(text); };
  // The default role of a section is point_receiver; the named point owner must be the patch and vice versa.
  CHECK_THROWS_WITH(parse(coupled_text("")), Contains("patch.toml:") && Contains("role = \"point_owner\""));
  CHECK_THROWS_WITH(parse(coupled_text("role = \"point_owner\"", 16.0, "[]", "sem")),
                    Contains("patch.coupling.role") && Contains("the two must agree"));
  CHECK_THROWS_WITH(parse(coupled_text("role = \"owner\"")), Contains("patch.coupling.role") && Contains("point_owner"));
  CHECK_THROWS_WITH(parse(coupled_text("role = \"point_owner\"\nrol = 1")), Contains("patch.coupling.rol"));
  // The patch's mesh is P, without absorbing edges.
  CHECK_THROWS_WITH(parse(coupled_text("role = \"point_owner\"", 16.0, "[\"bottom\"]")),
                    Contains("patch.mesh.absorbing") && Contains("absorbing = []"));
  CHECK_THROWS_WITH(parse(coupled_text("role = \"point_owner\"", 16.0, "[]", "patch", -16.0)),
                    Contains("patch.mesh.xmin") && Contains("expected xmin = 0"));
  // A mesh whose GLL points miss Γ1 (32 m elements of degree 4: nothing at 40 m from the edges).
  const auto coarse = parse(coupled_text("role = \"point_owner\"", 32.0));
  CHECK_THROWS_WITH(cosim::sem::SemParticipant(coarse, owner_options()),
                    Contains("side of Γ1") && Contains("passes through no GLL point"));
  // A standalone file has no [coupling] table in it.
  CHECK_THROWS_WITH(cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(R"(
[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25
[mesh]
xmin = 0.0
xmax = 160.0
zmin = -96.0
zmax = 0.0
element_size = 16.0
[time]
duration = 0.1
dt = "auto"
[coupling]
role = "point_owner"
)", "standalone.toml")), Contains("standalone.toml:") && Contains("coupling"));
}

TEST_CASE("SEM point owner: with Gamma1 on element edges, each element's own alpha2 makes the mass exact",
          "[unit][sem][coupling]") {
  // 8 m elements: Γ1 (x = 40, 120, z = −56) lies on element edges. A point there belongs to band elements (α2 = ½)
  // and DEM-only elements (α2 = 1); each integrates its own side's weight, so the point's mass is strictly
  // between ½ and all of its unweighted mass, every other point has M = α2 M(α ≡ 1), and Σ M = ρ ∫ α2 dA exactly.
  const auto config = patch_config(coupled_text("role = \"point_owner\"", 8.0));
  const cosim::sem::SemModel model(config, owner_options());
  const cosim::sem::SemModel unweighted(config);
  const auto& mesh = model.mesh();
  const auto pu = overlap();
  double worst = 0.0, total = 0.0;
  int on_gamma1 = 0;
  for (int g = 0; g < mesh.n_points(); ++g) {
    const auto p = static_cast<std::size_t>(g);
    const double depth = pu.depth_in_patch(mesh.x()[p], mesh.z()[p]);
    const double alpha2 = depth > kWidth + 1e-6 ? 1.0 : 0.5;
    CHECK(model.elastic_operator().weight()[p] == alpha2);  // α at the point itself
    const double mass = model.elastic_operator().mass()[p], full = unweighted.elastic_operator().mass()[p];
    total += mass;
    if (std::abs(depth - kWidth) < 1e-6) {
      ++on_gamma1;
      CHECK(mass > 0.5 * full * (1.0 + 1e-12));
      CHECK(mass < full * (1.0 - 1e-12));
    } else {
      worst = std::max(worst, std::abs(mass / (alpha2 * full) - 1.0));
    }
  }
  const double area = (kXmax - kXmin) * (kZmax - kZmin);
  const double deep_area = (kXmax - kXmin - 2.0 * kWidth) * (kZmax - kZmin - kWidth);
  const double exact_total = 2200.0 * (0.5 * (area - deep_area) + deep_area);
  std::printf("Gamma1 on element edges: %d points on Gamma1; max |M / (alpha2 M_unweighted) - 1| off Gamma1 = "
              "%.3e; total mass %.9e kg/m, exact %.9e (rel. %.1e)\n",
              on_gamma1, worst, total, exact_total, total / exact_total - 1.0);
  CHECK(on_gamma1 == 2 * 29 + 39);  // x = 40 and 120 for z in [−56, 0] (7 elements × 4 + 1), z = −56 for x in [40, 120]
  CHECK(worst < 1e-14);
  CHECK(total == Approx(exact_total).epsilon(1e-13));
}
