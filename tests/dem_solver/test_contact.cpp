// Contact between particles that no intact link joins (dem_solver/include/cosim/dem/contact.hpp): the normal
// and Coulomb friction forces of one contact against their closed forms, the work of a pressed and sheared
// contact against stored + dissipated energy, no contact in an intact packing at rest, and two lattice blocks
// that collide and slide on each other: the energy budget with friction, the overlap, a restart bit for bit.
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
#include "cosim/dem/contact.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/dem_run.hpp"
#include "cosim/dem/link_kernels.hpp"
#include "cosim/dem/packing.hpp"
#include "../support/results_record.hpp"

namespace {

using cosim::testing::Unit;

const cosim::Material kMaterial = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);

// Two discs of radius 0.5 m touching at rest (centres 1 m apart along x), no link.
cosim::dem::Packing two_discs() {
  cosim::dem::Packing p;
  p.spacing = 1.0;
  p.x = {0.0, 1.0};
  p.z = {0.0, 0.0};
  p.area = {1.0, 1.0};
  p.mass = {1.0, 1.0};
  p.inertia = {0.0, 0.0};
  p.on_boundary = {1, 1};
  return p;
}

// The lattice with the links whose midpoint lies below z_cut − a/4 ... above: removed where they cross z = z_cut,
// so that the two blocks touch along the cut without a link across it.
cosim::dem::Packing two_blocks(double a, double z_cut) {
  cosim::dem::Packing p = cosim::dem::make_triangular_lattice(cosim::dem::ConvexRegion::rectangle(0.0, 30.0, -12.0, 0.0),
                                                              a, {0.0, 0.0}, kMaterial);
  const std::size_t n_links = p.n_links();
  std::vector<std::size_t> kept;
  for (std::size_t l = 0; l < n_links; ++l) {
    const double zi = p.z[static_cast<std::size_t>(p.first[l])], zj = p.z[static_cast<std::size_t>(p.second[l])];
    if ((zi - z_cut) * (zj - z_cut) < 0.0) continue;
    kept.push_back(l);
  }
  auto filter = [&](auto& values) {
    if (values.size() != n_links) return;
    std::remove_reference_t<decltype(values)> out;
    for (const std::size_t l : kept) out.push_back(values[l]);
    values = std::move(out);
  };
  filter(p.first);
  filter(p.second);
  filter(p.nx);
  filter(p.nz);
  filter(p.length);
  filter(p.section);
  filter(p.normal_stiffness);
  filter(p.shear_stiffness);
  return p;
}

}  // namespace

TEST_CASE("contact: one contact pressed and sheared, normal force, Coulomb friction and its work",
          "[unit][dem][contact]") {
  const cosim::dem::Packing packing = two_discs();
  cosim::dem::ContactLaw law;
  law.normal_stiffness = 1.0e9;
  law.tangential_stiffness = 0.8e9;
  law.friction = 0.5;
  law.skin = 0.05;
  cosim::dem::ContactOperator contact(packing, law);
  CHECK(contact.radius() == std::vector<double>{0.5, 0.5});
  const std::vector<std::uint8_t> no_links;
  // Pressed: disc 1 pushed 1 mm towards disc 0, in 100 steps, then sheared 4 mm along z in 400 steps (stick until
  // k_t s = μ k_c δ at s = 0.625 mm, sliding after), then released.
  const double overlap = 1e-3, shear = 4e-3;
  std::vector<double> u(4, 0.0), force(4, 0.0);
  double work = 0.0;                       // Σ ½ (F_ext + F_ext') · Δu on disc 1, F_ext = −contact force on it
  std::vector<double> previous(2, 0.0);    // the contact force on disc 1 at the previous state
  auto move_to = [&](double ux, double uz) {
    const double dux = ux - u[2], duz = uz - u[3];
    u[2] = ux;
    u[3] = uz;
    std::fill(force.begin(), force.end(), 0.0);
    contact.apply(u.data(), no_links.data(), force.data());
    work += -0.5 * (previous[0] + force[2]) * dux - 0.5 * (previous[1] + force[3]) * duz;
    previous = {force[2], force[3]};
  };
  for (int k = 1; k <= 100; ++k) move_to(-overlap * k / 100.0, 0.0);
  const double normal = law.normal_stiffness * overlap;
  CHECK(force[2] == Approx(normal).epsilon(1e-12));   // pushed back along +x
  CHECK(force[0] == Approx(-normal).epsilon(1e-12));
  CHECK(contact.n_active() == 1);
  double max_friction_error = 0.0;
  for (int k = 1; k <= 400; ++k) {
    move_to(-overlap, shear * k / 400.0);
    const double s = shear * k / 400.0;
    // The tangent rotates with the normal (the contact point moves 4 mm on 1 m): compare in the contact frame.
    const double dx = 1.0 + u[2], dz = u[3], d = std::hypot(dx, dz);
    const double fn = force[2] * dx / d + force[3] * dz / d, ft = -force[2] * dz / d + force[3] * dx / d;
    if (s > 2.0 * law.friction * law.normal_stiffness * overlap / law.tangential_stiffness) {
      max_friction_error = std::max(max_friction_error, std::abs(std::abs(ft) / (law.friction * fn) - 1.0));
    }
  }
  const double slid = contact.friction_work() / (law.friction * normal);
  const double energy_error = std::abs(work - contact.stored_energy() - contact.friction_work()) / work;
  std::printf("pressed and sheared contact: |F_t| / (mu F_n) - 1 while sliding: max %.2e; slid %.4e m (imposed %.4e "
              "beyond the stick phase); work %.6e J/m = stored %.6e + dissipated %.6e (relative error %.2e)\n",
              max_friction_error, slid, shear - law.friction * normal / law.tangential_stiffness, work,
              contact.stored_energy(), contact.friction_work(), energy_error);
  cosim::testing::record_result("dem.contact.sliding_friction_error", max_friction_error, cosim::testing::below(0.01),
                                Unit::ratio, "one sliding contact: max | |F_t| / (mu F_n) - 1 |");
  cosim::testing::record_result("dem.contact.pressed_sheared_energy_error", energy_error, cosim::testing::below(1e-3),
                                Unit::ratio,
                                "one contact pressed then sheared: |work - stored - dissipated| / work");
  CHECK(max_friction_error < 0.01);
  // The overlap falls as the disc is sheared at a fixed ux (δ = r_i + r_j − |d| ≈ δ0 − s²/2: 0.8 % at the end), and
  // the friction limit with it: the slip work is within 1 % of μ k_c δ0 times the slip.
  CHECK(slid == Approx(shear - law.friction * normal / law.tangential_stiffness).epsilon(1e-2));
  CHECK(energy_error < 1e-3);
  // Released: no force, and the spring forgets.
  move_to(0.01, shear);
  CHECK(force == std::vector<double>(4, 0.0));
  CHECK(contact.n_active() == 0);
  CHECK(contact.stored_energy() == 0.0);
  // Bad laws are refused.
  cosim::dem::ContactLaw bad = law;
  bad.friction = -0.1;
  CHECK_THROWS_WITH(cosim::dem::ContactOperator(packing, bad), Catch::Contains("friction"));
  bad = law;
  bad.skin = 0.0;
  CHECK_THROWS_WITH(cosim::dem::ContactOperator(packing, bad), Catch::Contains("skin"));
}

TEST_CASE("contact: none in an intact lattice at rest, and a broken link's pair resists interpenetration",
          "[unit][dem][contact]") {
  const auto packing = cosim::dem::make_triangular_lattice(cosim::dem::ConvexRegion::rectangle(0.0, 10.0, -5.0, 0.0),
                                                           0.5, {0.0, 0.0}, kMaterial);
  cosim::dem::ContactOperator contact(packing, cosim::dem::default_contact_law(packing, kMaterial, 0.6));
  std::vector<std::uint8_t> state(packing.n_links(), cosim::dem::kIntact);
  std::vector<double> u(2 * packing.n_particles(), 0.0), force(2 * packing.n_particles(), 0.0);
  contact.apply(u.data(), state.data(), force.data());
  CHECK(contact.n_candidates() == 0);  // every neighbour is linked
  CHECK(*std::max_element(force.begin(), force.end()) == 0.0);
  CHECK(contact.radius()[0] == Approx(0.25).epsilon(1e-12));
  // Link 0 breaks; its particles are pushed 1 % of a spacing into each other along the link.
  state[0] = cosim::dem::kBroken;
  contact.add_broken_link(0);
  const auto i = static_cast<std::size_t>(packing.first[0]), j = static_cast<std::size_t>(packing.second[0]);
  u[2 * j] = -0.005 * packing.nx[0];
  u[2 * j + 1] = -0.005 * packing.nz[0];
  contact.apply(u.data(), state.data(), force.data());
  const double expected = contact.law().normal_stiffness * 0.005;
  std::printf("broken link pushed 1 %% of a spacing together: contact force %.6e N/m (k_c delta = %.6e)\n",
              force[2 * j] * packing.nx[0] + force[2 * j + 1] * packing.nz[0], expected);
  CHECK(contact.n_active() == 1);
  CHECK(force[2 * j] * packing.nx[0] + force[2 * j + 1] * packing.nz[0] == Approx(expected).epsilon(1e-9));
  CHECK(force[2 * i] * packing.nx[0] + force[2 * i + 1] * packing.nz[0] == Approx(-expected).epsilon(1e-9));
}

TEST_CASE("contact: two blocks collide and slide, the energy budget closes with friction, a restart is bit for bit",
          "[integration][dem][contact]") {
  const double a = 0.5;
  const double z_cut = -6.0 * a * std::sqrt(3.0) / 2.0 + 0.1 * a;  // between rows 6 and 5 below the top
  auto make = [&](double friction, double courant_fraction = 0.5) {
    auto model = std::make_unique<cosim::dem::DemModel>(two_blocks(a, z_cut), kMaterial,
                                                        cosim::dem::BreakingThresholds{}, std::nullopt,
                                                        std::vector<cosim::Receiver>{});
    model->enable_contact(cosim::dem::default_contact_law(model->packing(), kMaterial, friction));
    model->set_time_step(courant_fraction * model->time_step_limits().stability);
    const auto& p = model->packing();
    // The upper block moves right at 4 m/s and down at 1 m/s onto the lower one, which moves up at 1 m/s.
    std::vector<double> u(2 * p.n_particles(), 0.0), v(2 * p.n_particles(), 0.0);
    for (std::size_t k = 0; k < p.n_particles(); ++k) {
      const bool upper = p.z[k] > z_cut;
      v[2 * k] = upper ? 4.0 : 0.0;
      v[2 * k + 1] = upper ? -1.0 : 1.0;
    }
    model->set_state(u, v);
    return model;
  };
  struct Outcome {
    double balance_error = 0.0, friction = 0.0, initial = 0.0, max_overlap = 0.0;
    std::size_t most_active = 0;
  };
  auto run = [&](double friction, long n_steps, double courant_fraction = 0.5) {
    const auto model = make(friction, courant_fraction);
    Outcome out;
    out.initial = model->energy().balance();
    for (long k = 0; k < n_steps; ++k) {
      model->step();
      out.balance_error = std::max(out.balance_error, std::abs(model->energy().balance() - out.initial) / out.initial);
      out.max_overlap = std::max(out.max_overlap, model->contact()->max_relative_overlap());
      out.most_active = std::max(out.most_active, model->contact()->n_active());
    }
    out.friction = model->energy().friction;
    std::printf("colliding blocks, mu = %.2f, %ld steps: up to %zu contacts, max overlap %.2e of the contact distance, "
                "friction work %.4e J/m (%.1f %% of the initial energy %.4e J/m); kinetic + strain + contact + "
                "friction: max relative change %.2e; %zu list rebuilds\n",
                friction, n_steps, out.most_active, out.max_overlap, out.friction, 100.0 * out.friction / out.initial,
                out.initial, out.balance_error, model->contact()->n_rebuilds());
    return out;
  };
  // The same 0.1 s at a quarter and an eighth of the stable step (Courant numbers 0.17 and 0.09): a contact
  // switching on is a jump of the stiffness, which central differences integrate with an energy error of
  // order (ω dt)² per contact event; the budget must converge at that order.
  const long n_steps = 3000;
  const Outcome coarse = run(0.5, n_steps, 0.25), sliding = run(0.5, 2 * n_steps, 0.125);
  const Outcome frictionless = run(0.0, 2 * n_steps, 0.125);
  const double order = std::log2(coarse.balance_error / sliding.balance_error);
  std::printf("budget error %.2e at dt = 1/4 stable, %.2e at 1/8: order %.2f; friction work %.5e and %.5e J/m\n",
              coarse.balance_error, sliding.balance_error, order, coarse.friction, sliding.friction);
  cosim::testing::record_result("dem.contact.colliding_blocks.balance_dt0125", sliding.balance_error,
                                cosim::testing::below(1e-3), Unit::ratio,
                                "two lattice blocks collide and slide (mu = 0.5), dt = 1/8 stable: max |kinetic + "
                                "strain + contact + friction - initial| / initial");
  cosim::testing::record_result("dem.contact.colliding_blocks.balance_dt025", coarse.balance_error,
                                cosim::testing::below(2e-3), Unit::ratio,
                                "the same at dt = 1/4 stable (regression bound; 4x the finer step's at second order)");
  cosim::testing::record_result("dem.contact.colliding_blocks.balance_order", order, cosim::testing::above(1.8),
                                Unit::ratio, "the same: order of convergence of the budget error in dt");
  cosim::testing::record_result("dem.contact.colliding_blocks.max_overlap", sliding.max_overlap,
                                cosim::testing::below(0.05), Unit::ratio,
                                "the same: largest overlap / contact distance");
  CHECK(sliding.most_active > 20);
  CHECK(sliding.friction > 0.01 * sliding.initial);
  CHECK(sliding.balance_error < 1e-3);
  CHECK(coarse.balance_error < 2e-3);
  CHECK(order > 1.8);
  CHECK(frictionless.friction == 0.0);
  CHECK(frictionless.balance_error < 1e-3);
  CHECK(sliding.max_overlap < 0.05);

  // Restart: 400 steps, a checkpoint, 400 more, against 800 uninterrupted.
  const auto reference = make(0.5);
  for (int k = 0; k < 800; ++k) reference->step();
  const auto first = make(0.5);
  for (int k = 0; k < 400; ++k) first->step();
  cosim::StateArchive archive;
  first->save_state(archive, "dem");
  const std::string path = std::string(COSIM_BINARY_DIR) + "/test_dem_contact_checkpoint.h5";
  archive.write_atomically(path);
  const auto second = make(0.5);
  second->load_state(cosim::StateArchive::read(path), "dem");
  for (int k = 0; k < 400; ++k) second->step();
  std::size_t n_different = 0;
  for (std::size_t k = 0; k < reference->integrator().displacement().size(); ++k) {
    n_different += reference->integrator().displacement()[k] != second->integrator().displacement()[k] ? 1 : 0;
  }
  std::printf("colliding blocks restarted at step 400 of 800: %zu displacements differ; friction work %.17g against "
              "%.17g J/m\n", n_different, second->energy().friction, reference->energy().friction);
  CHECK(n_different == 0);
  CHECK(second->energy().friction == reference->energy().friction);
}

TEST_CASE("contact: the [contact] table", "[unit][dem][contact][config]") {
  const std::string head = "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n"
                           "[packing]\ntype = \"triangular_lattice\"\nspacing = 0.5\n"
                           "[packing.region]\ntype = \"rectangle\"\nxmin = 0.0\nxmax = 10.0\nzmin = -5.0\nzmax = 0.0\n"
                           "[time]\nduration = 0.01\ndt = \"auto\"\n";
  auto parse = [&](const std::string& text) {
    return cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "contact.toml"));
  };
  CHECK_FALSE(parse(head).contact.has_value());
  const auto config = parse(head + "[contact]\nfriction = 0.6\nskin = 0.02\n");
  REQUIRE(config.contact.has_value());
  CHECK(config.contact->friction == 0.6);
  CHECK(config.contact->skin == 0.02);
  CHECK(config.contact->normal_stiffness == 0.0);  // the default: the packing's links
  CHECK_THROWS_WITH(parse(head + "[contact]\nfriction = -1.0\n"),
                    Catch::Contains("contact.toml") && Catch::Contains("friction"));
  CHECK_THROWS_WITH(parse(head + "[contact]\nskin = 0.1\n"), Catch::Contains("friction"));
  CHECK_THROWS_WITH(parse(head + "[contact]\nfriction = 0.5\nfrction = 0.5\n"), Catch::Contains("frction"));
}

TEST_CASE("configs/fracture_dem_contact.toml: an explosion fractures the lattice, the crack faces rub, the budget "
          "closes", "[integration][dem][contact]") {
  const auto config = cosim::dem::load_dem_config(std::string(COSIM_SOURCE_DIR) + "/configs/fracture_dem_contact.toml");
  REQUIRE(config.contact.has_value());
  cosim::dem::RunOptions options;
  options.write_files = false;
  const auto result = cosim::dem::run_dem(config, options);
  const auto& balance = result.energy.column("balance");
  const auto& work = result.energy.column("source_work");
  const auto& friction = result.energy.column("friction");
  double worst = 0.0, max_work = 0.0;
  for (std::size_t k = 0; k < balance.size(); ++k) {
    worst = std::max(worst, std::abs(balance[k] - balance.front()));
    max_work = std::max(max_work, std::abs(work[k]));
  }
  const double ratio = worst / max_work;
  std::printf("fracture_dem_contact.toml: %zu links broken, friction work %.4e J/m (%.1f %% of the source work), "
              "balance %.3e of the source work\n",
              result.break_events.size(), friction.back(), 100.0 * friction.back() / work.back(), ratio);
  cosim::testing::record_result("dem.contact.fracture_dem_contact.balance", ratio, cosim::testing::at_most(1e-3),
                                Unit::ratio,
                                "fracture_dem_contact.toml: max |kinetic + strain + contact + dissipated + friction - "
                                "source work| / max source work");
  CHECK(result.break_events.size() > 100);
  CHECK(friction.back() > 0.01 * work.back());
  CHECK(ratio <= 1e-3);
}
