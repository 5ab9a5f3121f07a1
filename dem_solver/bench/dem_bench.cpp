// dem_bench: cost of the DEM link loop and of a whole central-difference step, in ns per link per step and
// per particle per step, for triangular lattices (and optionally Voronoi packings) of 1e4, 1e5 and 1e6
// particles, single-threaded and with several threads in the same run. Median over repetitions.
//
//   build/bin/dem_bench                      # lattice, 1e4 1e5 1e6 particles, 1 and 2 threads
//   build/bin/dem_bench --voronoi --sizes 1e5 --threads 1,2
//
// Columns B/part: DemModel::memory_bytes() per particle (its packing with the links, the link states, the
// central-difference state); RSS/part: the resident set of the whole process (VmRSS) per particle after the
// model is built (the packing is moved into the model; meaningful for the largest size). Column alt_ns/link: the same link loop
// with the alternative accumulation "one full force buffer per thread, summed afterwards" (lattice only), for
// comparison with the library's halo partition (link_operator.hpp). Columns brittle_ns/link and soft_ns/link: the
// link loop of a breakable operator checking every link at every step, brittle (a critical strain) and linear
// softening (lattice only; fracture.hpp, σt = 2 MPa, Gc = 1000 J/m² as in configs/fracture_dem.toml), on the same state, below every link's
// strength (the common case: most links of a fracturing packing are intact). Column contact_ns/part: the contact
// operator's step (contact.hpp: the Verlet list's staleness pass over the displacements and its pairs) on the
// intact packing, and contact_cut_ns/part the same with every link crossing the middle row cut (a crack through
// the packing, its pairs in the list).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "cosim/common/material.hpp"
#include "cosim/dem/contact.hpp"
#include "cosim/dem/dem_model.hpp"
#include "cosim/dem/fracture.hpp"
#include "cosim/dem/link_kernels.hpp"
#include "cosim/dem/link_operator.hpp"
#include "cosim/dem/packing.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

/// Resident set size of this process (VmRSS), bytes; 0 where /proc is not available.
double resident_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return 1024.0 * std::stod(line.substr(6));
  }
  return 0.0;
}

template <class F>
double seconds_per_call(int repetitions, int calls, F&& f) {
  f();
  std::vector<double> samples;
  for (int r = 0; r < repetitions; ++r) {
    const auto start = Clock::now();
    for (int c = 0; c < calls; ++c) f();
    samples.push_back(std::chrono::duration<double>(Clock::now() - start).count() / calls);
  }
  return median(samples);
}

}  // namespace

namespace {

int run(int argc, char** argv) {
  CLI::App app{"Benchmark of the DEM link loop and time step (ns per link and per particle per step)."};
  std::vector<double> sizes{1e4, 1e5, 1e6};
  std::vector<int> threads{1, 2};
  bool voronoi = false;
  int repetitions = 5;
  app.add_option("--sizes", sizes, "numbers of particles")->delimiter(',')->capture_default_str();
  app.add_option("--threads", threads, "thread counts")->delimiter(',')->capture_default_str();
  app.add_flag("--voronoi", voronoi, "Voronoi packing (normal + shear springs with rotations) instead of the lattice");
  app.add_option("--repetitions", repetitions, "timed repetitions (median reported)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  cosim::dem::flush_denormals_to_zero();
  const cosim::Material material = cosim::Material::from_young_poisson(2200.0, 18.8e9, 0.25);
  std::printf("%-9s %-9s %10s %10s %8s %8s %8s %14s %14s %14s %9s %13s %16s %13s %16s %20s\n", "packing", "particles",
              "links", "memory_MB", "B/part", "RSS/part", "threads", "link_ns/link", "step_ns/link", "step_ns/part",
              "speedup", "alt_ns/link", "brittle_ns/link", "soft_ns/link", "contact_ns/part", "contact_cut_ns/part");
  for (const double size : sizes) {
    const double spacing = 5.0;
    const double area = size * 0.5 * std::sqrt(3.0) * spacing * spacing;
    const double side = std::sqrt(area);
    const auto region = cosim::dem::ConvexRegion::rectangle(0.0, side, -side, 0.0);
    cosim::dem::Packing built;
    if (voronoi) {
      cosim::dem::SeedParameters seeds;
      seeds.spacing = spacing;
      seeds.seed = 7;
      built = cosim::dem::make_voronoi_packing(region, cosim::dem::make_seeds(region, seeds), spacing, material,
                                                 {4.0 * material.mu, 0.08});
    } else {
      built = cosim::dem::make_triangular_lattice(region, spacing, {0.0, 0.0}, material);
    }
    const std::size_t n = built.n_particles();
    const std::size_t n_links = built.n_links();
    cosim::dem::DemModel model(std::move(built), material, cosim::dem::BreakingThresholds{}, std::nullopt, {});
    const cosim::dem::Packing& packing = model.packing();  // the one copy, used by the link loops below too
    const double dt = 0.5 * model.time_step_limits().stability;
    model.set_time_step(dt);
    // The model's own memory (its packing, links, state), and the whole process' resident set per particle.
    const double bytes_per_particle = static_cast<double>(model.memory_bytes()) / static_cast<double>(n);
    const double rss_per_particle = resident_bytes() / static_cast<double>(n);
    // A smooth non-zero state, so that no subnormal numbers appear.
    std::vector<double> u(2 * n), v(2 * n, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      u[2 * i] = 1e-6 * std::sin(0.01 * packing.x[i] + 0.02 * packing.z[i]);
      u[2 * i + 1] = 1e-6 * std::cos(0.015 * packing.x[i] - 0.01 * packing.z[i]);
    }
    model.set_state(u, v);
    cosim::dem::LinkOperator op(packing, cosim::dem::BreakingThresholds{});
    cosim::dem::BreakingThresholds brittle;
    brittle.normal_strain = 1e-3;  // the state's strains are ~1e-8
    if (voronoi) brittle.shear_strain = 3e-3;
    cosim::dem::LinkOperator brittle_op(packing, brittle);
    cosim::dem::ContactOperator contact(packing, cosim::dem::default_contact_law(packing, material, 0.6));
    cosim::dem::ContactOperator cut_contact(packing, cosim::dem::default_contact_law(packing, material, 0.6));
    std::vector<std::uint8_t> intact(packing.n_links(), cosim::dem::kIntact), cut(packing.n_links(), cosim::dem::kIntact);
    {
      const double z_cut = -0.5 * side;
      for (std::size_t l = 0; l < packing.n_links(); ++l) {
        const double zi = packing.z[static_cast<std::size_t>(packing.first[l])];
        const double zj = packing.z[static_cast<std::size_t>(packing.second[l])];
        if ((zi - z_cut) * (zj - z_cut) < 0.0) cut[l] = cosim::dem::kBroken;
      }
    }
    std::unique_ptr<cosim::dem::LinkOperator> softening_op;
    if (!voronoi) {
      softening_op = std::make_unique<cosim::dem::LinkOperator>(
          packing, cosim::dem::lattice_linear_softening(2.0e6, 1000.0, spacing, material));
    }
    std::vector<double> force(2 * n), theta(n, 0.0), moment(n);
    const int calls = std::max(1, static_cast<int>(2e7 / static_cast<double>(n_links)));
    double single_step = 0.0;
    for (const int t : threads) {
#ifdef _OPENMP
      omp_set_num_threads(t);
#endif
      op.set_thread_count(t);
      model.set_thread_count(t);
      brittle_op.set_thread_count(t);
      const double link_s = seconds_per_call(repetitions, calls, [&] {
        op.apply(u.data(), theta.data(), force.data(), moment.data(), false);
      });
      const double brittle_s = seconds_per_call(repetitions, calls, [&] {
        brittle_op.apply(u.data(), theta.data(), force.data(), moment.data(), true);
      });
      const double contact_s = seconds_per_call(repetitions, calls, [&] {
        contact.apply(u.data(), intact.data(), force.data());
      });
      const double cut_contact_s = seconds_per_call(repetitions, calls, [&] {
        cut_contact.apply(u.data(), cut.data(), force.data());
      });
      double softening_s = 0.0;
      if (softening_op) {
        softening_op->set_thread_count(t);
        softening_s = seconds_per_call(repetitions, calls, [&] {
          softening_op->apply(u.data(), theta.data(), force.data(), moment.data(), true);
        });
      }
      const double step_s = seconds_per_call(repetitions, calls, [&] { model.step(); });
      if (t == threads.front()) single_step = step_s;
      // Alternative: per-thread full force buffers, each chunk of links accumulated without halo, then summed.
      double alt_s = 0.0;
      if (!voronoi) {
        std::vector<std::vector<double>> buffers(static_cast<std::size_t>(t), std::vector<double>(2 * n, 0.0));
        std::vector<double> kn = packing.normal_stiffness;
        cosim::dem::LinkArrays view;
        view.first = packing.first.data();
        view.second = packing.second.data();
        view.nx = packing.nx.data();
        view.nz = packing.nz.data();
        view.kn = kn.data();
        const auto n_particles = static_cast<std::int32_t>(n);
        alt_s = seconds_per_call(repetitions, calls, [&] {
#pragma omp parallel num_threads(t)
          {
#ifdef _OPENMP
            const int id = omp_get_thread_num();
            const int team = omp_get_num_threads();
#else
            const int id = 0, team = 1;
#endif
            std::vector<double>& b = buffers[static_cast<std::size_t>(id)];
            std::fill(b.begin(), b.end(), 0.0);
            const std::size_t l0 = n_links * static_cast<std::size_t>(id) / static_cast<std::size_t>(team);
            const std::size_t l1 = n_links * static_cast<std::size_t>(id + 1) / static_cast<std::size_t>(team);
            cosim::dem::accumulate_central<false, false>(view, l0, l1, u.data(), b.data(), n_particles, nullptr);
#pragma omp barrier
#pragma omp for schedule(static)
            for (std::ptrdiff_t k = 0; k < static_cast<std::ptrdiff_t>(2 * n); ++k) {
              double sum = 0.0;
              for (int b_id = 0; b_id < team; ++b_id) sum += buffers[static_cast<std::size_t>(b_id)][static_cast<std::size_t>(k)];
              force[static_cast<std::size_t>(k)] = sum;
            }
          }
        });
      }
      std::printf("%-9s %-9zu %10zu %10.1f %8.0f %8.0f %8d %14.3f %14.3f %14.3f %9.2f %13.3f %16.3f %13.3f %16.3f %20.3f\n",
                  voronoi ? "voronoi" : "lattice", n, n_links, static_cast<double>(model.memory_bytes()) / 1e6,
                  bytes_per_particle, rss_per_particle, op.thread_count(),
                  1e9 * link_s / static_cast<double>(n_links), 1e9 * step_s / static_cast<double>(n_links),
                  1e9 * step_s / static_cast<double>(n), single_step / step_s, 1e9 * alt_s / static_cast<double>(n_links),
                  1e9 * brittle_s / static_cast<double>(n_links), 1e9 * softening_s / static_cast<double>(n_links),
                  1e9 * contact_s / static_cast<double>(n), 1e9 * cut_contact_s / static_cast<double>(n));
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& error) {  // CLI11 construction errors, std::bad_alloc
    std::fprintf(stderr, "%s: error: %s\n", "dem_bench", error.what());
    return 1;
  }
}
