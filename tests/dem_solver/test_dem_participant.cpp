// The DEM as the coupling's point owner (dem_solver/src/dem_participant.cpp): which particles carry the
// multipliers, for `[coupling.overlap] multipliers = "edges"` (within one spacing of Γ2 or Γ1, on the band's side)
// and "band" (every particle of the band), and the operator H2 = diag(1/m) it sends; the affine link law a
// Voronoi band takes when it is tied at every particle.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <set>
#include <utility>
#include <string>

#include "cosim/common/config.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_participant.hpp"
#include "cosim/dem/packing.hpp"

namespace {

// A 5 m lattice on [0, 200] x [-100, 0]; the patch is the whole region, with a band of 20 m on its left, right and
// bottom sides (the top is the free surface).
cosim::dem::DemConfig lattice_config() {
  const std::string text =
      "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n"
      "[packing]\ntype = \"triangular_lattice\"\nspacing = 5.0\n"
      "[packing.region]\ntype = \"rectangle\"\nxmin = 0.0\nxmax = 200.0\nzmin = -100.0\nzmax = 0.0\n"
      "[time]\nduration = 0.01\ndt = \"auto\"\n";
  return cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "participant.toml"));
}

cosim::PartitionOfUnity overlap(cosim::MultiplierPlacement placement) {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(0.0, 200.0, -100.0, 0.0, {"top"});
  pu.overlap_width = 20.0;
  pu.profile = cosim::WeightProfile::linear_ramp;
  pu.multipliers = placement;
  return pu;
}

}  // namespace

TEST_CASE("DEM point owner: the particles that carry multipliers, on Γ or over the band", "[unit][dem][coupling]") {
  const cosim::dem::DemConfig config = lattice_config();
  const double a = 5.0, w = 20.0, tolerance = 1e-9 * a;
  for (const auto placement : {cosim::MultiplierPlacement::edges, cosim::MultiplierPlacement::band}) {
    const cosim::PartitionOfUnity pu = overlap(placement);
    const cosim::dem::DemParticipant participant(config, pu);
    const cosim::dem::Packing& packing = participant.model().packing();
    const std::set<std::size_t> chosen(participant.interface_particles().begin(),
                                       participant.interface_particles().end());
    REQUIRE(chosen.size() == participant.interface_particles().size());  // no particle twice (H would be singular)
    std::size_t expected = 0, wrong = 0;
    bool on_left2 = false, on_right2 = false, on_bottom2 = false, on_left1 = false, on_right1 = false, on_bottom1 = false;
    for (std::size_t i = 0; i < packing.n_particles(); ++i) {
      const double x = packing.x[i], z = packing.z[i];
      const double depth = pu.depth_in_patch(x, z);
      const bool in_band = depth >= -tolerance && depth <= w + tolerance;
      const bool near_gamma = (depth >= -tolerance && depth < a - tolerance) ||
                              (depth > w - a + tolerance && depth <= w + tolerance);
      const bool should = placement == cosim::MultiplierPlacement::band ? in_band : near_gamma;
      if (should) ++expected;
      if (should != (chosen.count(i) == 1)) ++wrong;
      if (chosen.count(i) == 1) {
        on_left2 |= x < a;
        on_right2 |= x > 200.0 - a;
        on_bottom2 |= z < -100.0 + a;
        on_left1 |= std::abs(x - w) < a && z < -w;
        on_right1 |= std::abs(x - (200.0 - w)) < a && z < -w;
        on_bottom1 |= std::abs(z - (-100.0 + w)) < a && x > w && x < 200.0 - w;
      }
    }
    std::printf("multipliers = %s: %zu of %zu particles carry multipliers (expected %zu, %zu misplaced)\n",
                placement == cosim::MultiplierPlacement::band ? "band" : "edges", chosen.size(),
                packing.n_particles(), expected, wrong);
    CHECK(wrong == 0);
    CHECK(chosen.size() == expected);
    // Every side of Γ2 and of Γ1 is tied.
    CHECK(on_left2);
    CHECK(on_right2);
    CHECK(on_bottom2);
    CHECK(on_left1);
    CHECK(on_right1);
    CHECK(on_bottom1);
    // H2 = C2 M2⁻¹ C2ᵀ with C2 = −selection: diagonal, 1/m of the weighted mass of each chosen particle, twice.
    const cosim::SparseTriplets h = participant.interface_operator().matrix;
    REQUIRE(h.n_rows == static_cast<std::int64_t>(2 * chosen.size()));
    REQUIRE(h.size() == 2 * chosen.size());
    for (std::size_t k = 0; k < h.size(); ++k) {
      CHECK(h.rows[k] == h.cols[k]);
      const std::size_t particle = participant.interface_particles()[static_cast<std::size_t>(h.rows[k] / 2)];
      CHECK(h.values[k] == Approx(1.0 / packing.mass[particle]).epsilon(1e-14));
    }
  }
}

namespace {

// The affine (Cauchy–Born) stiffness of a periodic packing: the energy of a uniform strain with no fluctuation,
// W = (1/2A) Σ kn (n·ε·n)² l² + ks (t·ε·n)² l², as λ and μ of the isotropic fit (C11 + C22)/2 = λ + 2μ, C66 = μ.
std::pair<double, double> affine_lame(const cosim::dem::PeriodicPacking& sample) {
  const cosim::dem::Packing& p = sample.packing;
  auto modulus = [&](double exx, double ezz, double exz) {
    double energy = 0.0;
    for (std::size_t l = 0; l < p.n_links(); ++l) {
      const double nx = p.nx[l], nz = p.nz[l], length = p.length[l];
      const double dux = length * (exx * nx + exz * nz), duz = length * (exz * nx + ezz * nz);
      const double normal = dux * nx + duz * nz, shear = -dux * nz + duz * nx;
      energy += 0.5 * (p.normal_stiffness[l] * normal * normal + p.shear_stiffness[l] * shear * shear);
    }
    return 2.0 * energy / (sample.width * sample.height);
  };
  const double c11 = 0.5 * (modulus(1.0, 0.0, 0.0) + modulus(0.0, 1.0, 0.0));
  const double c66 = modulus(0.0, 0.0, 0.5);
  return {c11 - 2.0 * c66, c66};
}

}  // namespace

TEST_CASE("affine link law: a Voronoi packing strained affinely has the continuum's moduli", "[unit][dem][coupling]") {
  cosim::dem::SeedParameters seeds;
  seeds.spacing = 5.0;
  seeds.perturbation = 0.10;
  for (const double nu : {0.25, 0.2, 0.1}) {
    const auto material = cosim::Material::from_young_poisson(2200.0, 18.8e9, nu);
    const auto links = cosim::dem::affine_link_parameters(material);
    // The closed form: λ = c(1 − α)/4, μ = c(1 + α)/4; ν = 1/4 is the lattice's central spring.
    CHECK(links.normal_modulus * (1.0 - links.shear_ratio) / 4.0 == Approx(material.lambda).epsilon(1e-12));
    CHECK(links.normal_modulus * (1.0 + links.shear_ratio) / 4.0 == Approx(material.mu).epsilon(1e-12));
    if (nu == 0.25) CHECK(links.shear_ratio == Approx(0.0).margin(1e-12));
    // On real periodic packings (three realisations) the affine moduli match within the packing's anisotropy.
    for (const std::uint64_t seed : {2026u, 1u, 7u}) {
      seeds.seed = seed;
      const auto sample = cosim::dem::make_periodic_voronoi_packing(seeds, 60.0, material, links);
      const auto [lambda, mu] = affine_lame(sample);
      std::printf("nu = %.2f, seed %llu: c_n = %.4f x 4 mu, ks/kn = %.4f; affine lambda %+.3f %%, mu %+.3f %% of the target\n",
                  nu, static_cast<unsigned long long>(seed), links.normal_modulus / (4.0 * material.mu), links.shear_ratio,
                  100.0 * (lambda / material.lambda - 1.0), 100.0 * (mu / material.mu - 1.0));
      CHECK(std::abs(lambda / material.lambda - 1.0) < 5e-3);
      CHECK(std::abs(mu / material.mu - 1.0) < 5e-3);
    }
  }
  // ν > 1/4: no spring network strained affinely has it (α < 0).
  CHECK_THROWS_WITH(cosim::dem::affine_link_parameters(cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.3)),
                    Catch::Contains("Poisson's ratio <= 1/4"));
}

TEST_CASE("DEM point owner: a Voronoi band tied at every particle takes the affine link law", "[unit][dem][coupling]") {
  const std::string text =
      "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n"
      "[packing]\ntype = \"voronoi\"\nspacing = 5.0\nperturbation = 0.10\nseed = 3\n"
      "[packing.calibration]\nmode = \"auto\"\nsample_size = 30.0\n"
      "[packing.region]\ntype = \"rectangle\"\nxmin = 0.0\nxmax = 200.0\nzmin = -100.0\nzmax = 0.0\n"
      "[time]\nduration = 0.01\ndt = \"auto\"\n";
  const auto config = cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "voronoi.toml"));
  const double mu = config.material.mu;
  for (const auto placement : {cosim::MultiplierPlacement::edges, cosim::MultiplierPlacement::band}) {
    const cosim::PartitionOfUnity pu = overlap(placement);
    const cosim::dem::DemParticipant participant(config, pu);
    const cosim::dem::Packing& p = participant.model().packing();
    // kn = c_n (s / l) α2(midpoint): recover c_n and ks/kn link by link.
    std::size_t n_band = 0, n_affine = 0, n_interior = 0, n_calibrated = 0;
    double interior_modulus = 0.0;
    for (std::size_t l = 0; l < p.n_links(); ++l) {
      const auto i = static_cast<std::size_t>(p.first[l]), j = static_cast<std::size_t>(p.second[l]);
      const double xm = 0.5 * (p.x[i] + p.x[j]), zm = 0.5 * (p.z[i] + p.z[j]);
      const double depth = pu.depth_in_patch(xm, zm);
      const double weight = depth < 0.0 ? pu.minimum : pu.discrete_weight(xm, zm);
      const double modulus = p.normal_stiffness[l] * p.length[l] / (p.section[l] * weight);
      const double ratio = p.shear_stiffness[l] / p.normal_stiffness[l];
      if (depth <= pu.overlap_width) {
        ++n_band;
        if (std::abs(modulus / (4.0 * mu) - 1.0) < 1e-12 && ratio == 0.0) ++n_affine;
      } else {
        if (n_interior == 0) interior_modulus = modulus;
        ++n_interior;
        if (std::abs(modulus / interior_modulus - 1.0) < 1e-12 && ratio > 0.0) ++n_calibrated;
      }
    }
    std::printf("multipliers = %s: %zu band links, %zu with the affine law (4 mu, ks = 0); %zu interior links, %zu "
                "with the calibrated law (c_n = %.5f x 4 mu)\n",
                placement == cosim::MultiplierPlacement::band ? "band" : "edges", n_band, n_affine, n_interior,
                n_calibrated, interior_modulus / (4.0 * mu));
    CHECK(n_interior == n_calibrated);  // the DEM-only region keeps the calibrated law
    CHECK(interior_modulus != Approx(4.0 * mu).epsilon(1e-6));
    if (placement == cosim::MultiplierPlacement::band) {
      CHECK(n_affine == n_band);
    } else {
      CHECK(n_affine == 0);  // tied on Γ only, the band deforms freely: the calibrated law everywhere
    }
  }
}

TEST_CASE("DEM point owner: a tied Voronoi band with nu > 1/4 is refused with the fix", "[unit][dem][coupling][bad_input]") {
  // The relaxed calibration reaches ν up to 0.255 on this packing (perturbation 0.10), but no spring network strained affinely
  // exceeds ν = 1/4 (plane strain): the tied band cannot have the continuum's moduli.
  const std::string text =
      "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.252\n"
      "[packing]\ntype = \"voronoi\"\nspacing = 5.0\nperturbation = 0.10\nseed = 3\n"
      "[packing.calibration]\nmode = \"auto\"\nsample_size = 30.0\n"
      "[packing.region]\ntype = \"rectangle\"\nxmin = 0.0\nxmax = 200.0\nzmin = -100.0\nzmax = 0.0\n"
      "[time]\nduration = 0.01\ndt = \"auto\"\n";
  const auto config = cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "nu0252.toml"));
  CHECK_NOTHROW(cosim::dem::DemParticipant(config, overlap(cosim::MultiplierPlacement::edges)));
  try {
    const cosim::dem::DemParticipant participant(config, overlap(cosim::MultiplierPlacement::band));
    FAIL("a tied Voronoi band with nu = 0.252 was accepted");
  } catch (const cosim::Error& error) {
    std::printf("  message: %s\n", error.what());
    CHECK_THAT(error.what(), Catch::Contains("nu0252.toml") && Catch::Contains("multipliers = \"band\"") &&
                                 Catch::Contains("Poisson's ratio <= 1/4") && Catch::Contains("multipliers = \"edges\""));
  }
}

TEST_CASE("DEM point owner: a buried patch, its deep points covered by the SEM, and no surface correction inside",
          "[unit][dem][coupling]") {
  // A buried patch [0, 200] x [-100, 0] (its top an interface now): the 5 m lattice of lattice_config(), whose
  // region equals the patch.
  const cosim::dem::DemConfig config = lattice_config();
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::rectangle(0.0, 200.0, -100.0, 0.0);
  pu.overlap_width = 20.0;
  pu.multipliers = cosim::MultiplierPlacement::band;
  cosim::dem::DemParticipant participant(config, pu);
  // Before any coverage answer every particle of Q (d > w) is the DEM's alone: α2 = 1, untied.
  const cosim::protocol::CoverageQuery query = participant.coverage_query();
  const cosim::dem::Packing& before = participant.model().packing();
  // The query lists the deep particles first, in order, then the deep links' midpoints.
  std::size_t n_deep = 0, misplaced = 0;
  for (std::size_t i = 0; i < before.n_particles(); ++i) {
    if (pu.depth_in_patch(before.x[i], before.z[i]) <= 20.0 + 1e-6) continue;
    if (query.x_m[n_deep] != before.x[i] || query.z_m[n_deep] != before.z[i]) ++misplaced;
    ++n_deep;
  }
  CHECK(misplaced == 0);
  REQUIRE(query.n_points() > n_deep);
  // No row of a buried patch is on the free surface: the top row keeps its half-cell mass (ρ √3/4 a² × α2).
  const double cell = 2200.0 * 0.5 * std::sqrt(3.0) * 25.0;
  for (std::size_t i = 0; i < before.n_particles(); ++i) {
    if (before.z[i] == 0.0 && before.x[i] > 1.0 && before.x[i] < 199.0) {
      CHECK(before.mass[i] == Approx(0.5 * cell * pu.minimum).epsilon(1e-12));
    }
  }
  // The SEM answers that it covers the deep points within 5 m of Γ1 (an element straddling it): those take
  // α2 = 1 − α_min and, tied over the band, carry multipliers.
  std::vector<std::uint8_t> covered(query.n_points(), 0);
  for (std::size_t k = 0; k < query.n_points(); ++k) {
    covered[k] = pu.depth_in_patch(query.x_m[k], query.z_m[k]) < 25.0 ? 1 : 0;
  }
  const std::size_t n_tied_before = participant.interface_particles().size();
  participant.set_coverage(covered);
  const cosim::dem::Packing& after = participant.model().packing();
  const std::set<std::size_t> tied(participant.interface_particles().begin(), participant.interface_particles().end());
  std::size_t n_covered = 0, wrong_weight = 0, untied = 0;
  for (std::size_t i = 0; i < after.n_particles(); ++i) {
    const double depth = pu.depth_in_patch(after.x[i], after.z[i]);
    if (depth <= 20.0 + 1e-6 || depth >= 25.0) continue;
    ++n_covered;
    const double full = after.area[i] * 2200.0;
    if (std::abs(after.mass[i] / full - (1.0 - pu.minimum)) > 1e-12) ++wrong_weight;
    if (tied.count(i) == 0) ++untied;
  }
  std::printf("buried patch: %zu deep particles covered by the SEM: weight 1 - alpha_min (%zu wrong), tied (%zu not); "
              "%zu tied before, %zu after\n",
              n_covered, wrong_weight, untied, n_tied_before, tied.size());
  CHECK(n_covered > 0);
  CHECK(wrong_weight == 0);
  CHECK(untied == 0);
  CHECK(tied.size() == n_tied_before + n_covered);
  CHECK_THROWS_WITH(participant.set_coverage(covered), Catch::Contains("called twice"));
}
