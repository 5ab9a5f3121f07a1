// Link failure from the medium's fracture parameters (dem_solver/include/cosim/dem/fracture.hpp): the lattice's
// link parameters from σt and Gc, the energy budget of a fracturing block with the linear softening law, and a
// run restarted from a checkpoint (the links' largest openings in it) continuing bit for bit.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/dem_participant.hpp"
#include "cosim/dem/fracture.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

namespace {

using cosim::testing::Unit;

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
// σt and Gc of the tests: Irwin's length E Gc / σt² = 1.5 m, the snap-back limit of the lattice 4√3 μ Gc / σt² =
// 4.2 m: the spacings below (0.5 to 0.125 m) resolve the cohesive zone by 3 to 12 spacings.
constexpr double kTensileStrength = 5.0e6;  // Pa
constexpr double kFractureEnergy = 2000.0;  // J/m²

}  // namespace

TEST_CASE("linear softening: the lattice's link parameters from the tensile strength and the fracture energy",
          "[unit][dem][fracture]") {
  const double a = 0.5;
  const auto law = cosim::dem::lattice_linear_softening(kTensileStrength, kFractureEnergy, a, kMaterial);
  CHECK(law.peak_force == Approx(kTensileStrength * a / std::sqrt(3.0)).epsilon(1e-15));
  CHECK(law.final_opening == Approx(std::sqrt(3.0) * kFractureEnergy / kTensileStrength).epsilon(1e-15));
  CHECK(law.softening());
  // Strength: a lattice under a uniform stress σ normal to its rows (u_z = ε_zz z, u_x = ε_xx x, plane strain,
  // σ_xx = 0) carries F = σ a / √3 in the links crossing a row gap: they reach F0 at σ = σt.
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 10.0, -10.0, 0.0);
  const cosim::dem::Packing p = cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial);
  const double nu = kMaterial.poisson_ratio, e = kMaterial.young_modulus;
  const double strain_zz = (1.0 - nu * nu) * kTensileStrength / e, strain_xx = -nu * (1.0 + nu) * kTensileStrength / e;
  double largest = 0.0;
  for (std::size_t l = 0; l < p.n_links(); ++l) {
    const double nx = p.nx[l], nz = p.nz[l];
    largest = std::max(largest, p.normal_stiffness[l] * p.length[l] * (strain_xx * nx * nx + strain_zz * nz * nz));
  }
  std::printf("lattice a = %.3g m at sigma_zz = sigma_t: largest link force %.6g N/m, F0 = %.6g N/m\n", a, largest,
              law.peak_force);
  CHECK(largest == Approx(law.peak_force).epsilon(1e-12));
  // A spacing at the snap-back limit 4√3 μ Gc / σt² is refused, naming the limit.
  const double limit = 4.0 * std::sqrt(3.0) * kMaterial.mu * kFractureEnergy / (kTensileStrength * kTensileStrength);
  CHECK_THROWS_WITH(cosim::dem::lattice_linear_softening(kTensileStrength, kFractureEnergy, limit, kMaterial),
                    Catch::Contains("too coarse") && Catch::Contains("snap-back"));
}

TEST_CASE("linear softening: the energy budget of a free block that fractures closes", "[integration][dem][fracture]") {
  // A free lattice block stretched by an initial velocity v_x = V (x − x_c) / L: links soften and break; kinetic +
  // strain + dissipated stays at the initial energy (no work from outside).
  const double a = 0.25;
  const auto region = cosim::dem::ConvexRegion::rectangle(0.0, 20.0, -6.0, 0.0);
  const auto law = cosim::dem::lattice_linear_softening(kTensileStrength, kFractureEnergy, a, kMaterial);
  // The block at rest strained, moving apart at v_x = V (x − x_c) / L (modulated in z so that cracks do not all
  // start on one row), stepped at `courant_fraction` of its stable step.
  auto make = [&](double courant_fraction) {
    auto model = std::make_unique<cosim::dem::DemModel>(
        cosim::dem::make_triangular_lattice(region, a, {0.0, 0.0}, kMaterial), kMaterial, law, std::nullopt,
        std::vector<cosim::Receiver>{});
    model->set_time_step(courant_fraction * model->time_step_limits().stability);
    const auto& p = model->packing();
    std::vector<double> u(2 * p.n_particles(), 0.0), v(2 * p.n_particles(), 0.0);
    for (std::size_t i = 0; i < p.n_particles(); ++i) {
      v[2 * i] = 2.0 * (p.x[i] - 10.0) / 10.0 * (1.0 + 0.3 * std::sin(1.3 * p.z[i]));
    }
    model->set_state(u, v);
    return model;
  };
  auto run = [&](double courant_fraction) {
    const auto model = make(courant_fraction);
    const auto& p = model->packing();
    const double initial = model->energy().balance();
    double worst = 0.0;
    const long n_steps = std::lround(0.02 / model->time_step());
    for (long k = 0; k < n_steps; ++k) {
      model->step();
      worst = std::max(worst, std::abs(model->energy().balance() - initial) / initial);
    }
    const cosim::dem::DemEnergy e = model->energy();
    std::printf("fracturing free block, dt = %.2f x stable, %ld steps: %zu of %zu links broken, dissipated %.4e J/m of "
                "%.4e J/m initial (%.1f %%); kinetic + strain + dissipated: max relative change %.2e\n",
                courant_fraction, n_steps, model->n_broken(), p.n_links(), e.released, initial,
                100.0 * e.released / initial, worst);
    CHECK(model->n_broken() > 20);
    CHECK(e.released > 0.05 * initial);
    return worst;
  };
  const double coarse = run(0.5), fine = run(0.25);
  // Restart: 300 steps, a checkpoint, 321 more, against the 621 steps uninterrupted (dt = 0.5 x stable).
  const auto reference = make(0.5);
  for (int k = 0; k < 621; ++k) reference->step();
  const auto first = make(0.5);
  for (int k = 0; k < 300; ++k) first->step();
  cosim::StateArchive archive;
  first->save_state(archive, "dem");
  const std::string path = std::string(COSIM_BINARY_DIR) + "/test_dem_fracture_checkpoint.h5";
  archive.write_atomically(path);
  const auto second = make(0.5);
  second->load_state(cosim::StateArchive::read(path), "dem");
  for (int k = 0; k < 321; ++k) second->step();
  std::size_t n_different = 0;
  for (std::size_t i = 0; i < reference->integrator().displacement().size(); ++i) {
    n_different += reference->integrator().displacement()[i] != second->integrator().displacement()[i] ? 1 : 0;
  }
  const auto& opened = reference->link_operator().max_opening();
  const auto& opened_again = second->link_operator().max_opening();
  std::printf("fracturing block restarted at step 300 of 621: %zu displacements differ, largest openings identical: %s, "
              "dissipated %.17g against %.17g J/m\n",
              n_different, opened == opened_again ? "yes" : "no", second->energy().released, reference->energy().released);
  cosim::testing::record_result("dem.fracture.restart.differing_displacements", static_cast<double>(n_different),
                                cosim::testing::equal_to(0.0), Unit::count,
                                "fracturing block continued from a checkpoint: displacements that differ from the "
                                "uninterrupted run");
  CHECK(n_different == 0);
  CHECK(opened == opened_again);
  CHECK(second->energy().released == reference->energy().released);
  CHECK(second->n_broken() == reference->n_broken());
  cosim::testing::record_result("dem.fracture.free_block.balance_dt050", coarse, cosim::testing::below(1e-3),
                                Unit::ratio,
                                "fracturing free block, dt = 0.5 x stable: max |kinetic + strain + dissipated - "
                                "initial| / initial");
  cosim::testing::record_result("dem.fracture.free_block.balance_dt025", fine, cosim::testing::below(1e-3),
                                Unit::ratio, "the same at dt = 0.25 x stable");
  CHECK(coarse < 1e-3);
  CHECK(fine < 1e-3);
}

TEST_CASE("linear softening: the keys of the breaking table, and what is refused", "[unit][dem][fracture][config]") {
  const std::string head = "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n"
                           "[time]\nduration = 0.1\ndt = \"auto\"\n";
  const std::string lattice = "[packing]\ntype = \"triangular_lattice\"\nspacing = 0.5\n"
                              "[packing.region]\ntype = \"rectangle\"\nxmin = 0.0\nxmax = 10.0\nzmin = -5.0\nzmax = 0.0\n";
  auto parse = [](const std::string& text) {
    return cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "fracture.toml"));
  };
  const auto config = parse(head + lattice +
                            "[breaking]\nlaw = \"linear_softening\"\ntensile_strength = 5.0e6\nfracture_energy = 2000.0\n");
  const auto expected = cosim::dem::lattice_linear_softening(kTensileStrength, kFractureEnergy, 0.5, kMaterial);
  CHECK(config.breaking.peak_force == expected.peak_force);
  CHECK(config.breaking.final_opening == expected.final_opening);
  // The brittle law stays the default.
  CHECK(parse(head + lattice + "[breaking]\nnormal_strain = 1e-3\n").breaking.normal_strain == 1e-3);
  // Too coarse a lattice for the fracture energy: refused at the key, with the largest spacing.
  try {
    (void)parse(head + lattice + "[breaking]\nlaw = \"linear_softening\"\ntensile_strength = 5.0e6\nfracture_energy = 100.0\n");
    FAIL("a spacing beyond the snap-back limit was accepted");
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    CHECK_THAT(error.what(), Catch::Contains("fracture.toml") && Catch::Contains("fracture_energy") &&
                                 Catch::Contains("use a spacing below"));
  }
  // The brittle keys with the softening law (and the converse) are unknown keys, refused.
  CHECK_THROWS_WITH(parse(head + lattice + "[breaking]\nlaw = \"linear_softening\"\ntensile_strength = 5.0e6\n"
                                           "fracture_energy = 2000.0\nnormal_strain = 1e-3\n"),
                    Catch::Contains("normal_strain"));
  // A coupled DEM (a patch with its bridging band) takes the softening law; the links of the band stay elastic
  // (the test below), the others soften.
  cosim::PartitionOfUnity patch = cosim::PartitionOfUnity::rectangle(0.0, 10.0, -5.0, 0.0, {"top"});
  patch.overlap_width = 2.0;
  const cosim::dem::DemParticipant coupled(config, patch);
  const auto& packing = coupled.model().packing();
  const auto& state = coupled.model().link_operator().state();
  std::size_t n_band = 0, n_band_elastic = 0, n_inner = 0, n_inner_intact = 0;
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    const auto i = static_cast<std::size_t>(packing.first[l]), j = static_cast<std::size_t>(packing.second[l]);
    const double depth = patch.depth_in_patch(0.5 * (packing.x[i] + packing.x[j]), 0.5 * (packing.z[i] + packing.z[j]));
    if (depth < patch.overlap_width - 1e-6) {
      ++n_band;
      n_band_elastic += state[l] == cosim::dem::kElastic ? 1 : 0;
    } else if (depth > patch.overlap_width + 1e-6) {
      ++n_inner;
      n_inner_intact += state[l] == cosim::dem::kIntact ? 1 : 0;
    }
  }
  std::printf("coupled softening DEM: %zu of %zu band links elastic, %zu of %zu inner links breakable\n", n_band_elastic,
              n_band, n_inner_intact, n_inner);
  CHECK(n_band > 0);
  CHECK(n_band_elastic == n_band);
  CHECK(n_inner > 0);
  CHECK(n_inner_intact == n_inner);
  // The Voronoi packing's normal and shear links: brittle only.
  const std::string voronoi = "[packing]\ntype = \"voronoi\"\nspacing = 0.5\n"
                              "[packing.region]\ntype = \"rectangle\"\nxmin = 0.0\nxmax = 10.0\nzmin = -5.0\nzmax = 0.0\n";
  CHECK_THROWS_WITH(parse(head + voronoi + "[breaking]\nlaw = \"linear_softening\"\ntensile_strength = 5.0e6\n"
                                           "fracture_energy = 2000.0\n"),
                    Catch::Contains("central links") && Catch::Contains("law = \"brittle\""));
}

TEST_CASE("links kept elastic never fail, are counted past their strength, and survive a restart",
          "[unit][dem][fracture]") {
  // A lattice block stretched uniformly along x to 5 δf: every link with an x component fails, except those kept
  // elastic, which keep their stiffness and are reported past their strength.
  const double a = 0.5;
  const auto packing = cosim::dem::make_triangular_lattice(cosim::dem::ConvexRegion::rectangle(0.0, 5.0, -3.0, 0.0), a,
                                                           {0.0, 0.0}, kMaterial);
  const auto law = cosim::dem::lattice_linear_softening(kTensileStrength, kFractureEnergy, a, kMaterial);
  std::vector<std::size_t> elastic;
  for (std::size_t l = 0; l < packing.n_links(); l += 3) elastic.push_back(l);
  cosim::dem::LinkOperator links(packing, law, elastic);
  CHECK(links.elastic_links() == elastic);
  const double strain = 5.0 * law.final_opening / a;  // δn ≥ 5 δf / 4 on every link (60° ones: nx² = 1/4)
  std::vector<double> u(2 * packing.n_particles(), 0.0), force(2 * packing.n_particles(), 0.0);
  for (std::size_t i = 0; i < packing.n_particles(); ++i) u[2 * i] = strain * packing.x[i];
  (void)links.apply(u.data(), nullptr, force.data(), nullptr, true);
  std::size_t n_stretched = 0, n_elastic_stretched = 0, n_wrong = 0;
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    const bool stretched = std::abs(packing.nx[l]) > 0.1;  // δn = ε l nx² > δf
    const bool kept = l % 3 == 0;
    n_stretched += stretched ? 1 : 0;
    n_elastic_stretched += stretched && kept ? 1 : 0;
    const bool broken = links.state()[l] == cosim::dem::kNewlyBroken;
    const bool expected_broken = stretched && !kept;
    n_wrong += broken != expected_broken ? 1 : 0;
    if (kept) n_wrong += links.normal_stiffness()[l] == packing.normal_stiffness[l] ? 0 : 1;
  }
  const std::size_t n_past = links.n_elastic_past_strength(u.data(), nullptr);
  std::printf("stretched block: %zu of %zu links stretched past failure, %zu of them kept elastic and reported past "
              "their strength: %zu; links in the wrong state or stiffness: %zu; broken: %zu\n",
              n_stretched, packing.n_links(), n_elastic_stretched, n_past, n_wrong, links.n_broken());
  CHECK(n_wrong == 0);
  CHECK(n_past == n_elastic_stretched);
  CHECK(links.n_broken() == n_stretched - n_elastic_stretched);
  // A restart restores the elastic links (states and openings as a checkpoint holds them).
  cosim::dem::LinkOperator restored(packing, law);
  restored.set_states(links.state(), links.max_opening());
  CHECK(restored.elastic_links() == elastic);
  CHECK(restored.n_broken() == links.n_broken());
  CHECK(restored.n_elastic_past_strength(u.data(), nullptr) == n_past);
  CHECK(restored.normal_stiffness() == links.normal_stiffness());
  // An unbreakable operator has nothing to keep elastic.
  CHECK_THROWS_WITH(cosim::dem::LinkOperator(packing, cosim::dem::BreakingThresholds{}, elastic),
                    Catch::Contains("never fail"));
}
