// sem_bench: timings of the matrix-free elastic stiffness and of a whole explicit central-difference step on
// the Lamb box x ∈ [−2000, 2000] m, z ∈ [−2000, 0] m (Stacey on left/right/bottom), single-threaded and with
// several threads in the same run. Reports the median over repetitions in ns per global GLL point.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "cosim/common/error.hpp"
#include "cosim/common/material.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/mesh.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

void set_threads(int t) {
#ifdef _OPENMP
  omp_set_num_threads(t);
#else
  (void)t;
#endif
}

int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

struct Timing {
  double apply_ns = 0.0;  // per point per call
  double step_ns = 0.0;   // per point per step
};

// Median of `reps` repetitions, each timing `calls` invocations of f; returns seconds per invocation.
template <class F>
double time_median(int reps, int calls, F&& f) {
  f();  // warm-up (page faults, caches)
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    for (int c = 0; c < calls; ++c) f();
    t.push_back(std::chrono::duration<double>(Clock::now() - t0).count() / calls);
  }
  return median(t);
}

Timing run(const cosim::sem::ElasticOperator& op, int reps, int calls, double dt) {
  const int nd = op.n_dofs();
  const int npt = op.n_points();
  std::vector<double> u(nd), v(nd, 0.0), a(nd, 0.0), f(nd, 0.0), ku(nd);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> dist(-1e-3, 1e-3);
  for (auto& x : u) x = dist(rng);
  const double* inv_m = op.inverse_mass().data();
  const double* c_abs = op.absorbing_damping().data();
  Timing t;
  t.apply_ns = 1e9 * time_median(reps, calls, [&] { op.apply_stiffness(u.data(), ku.data()); }) / npt;
  double* pu = u.data();
  double* pv = v.data();
  double* pa = a.data();
  const double* pf = f.data();
  double* pku = ku.data();
  const double h = 0.5 * dt;
  const double h2 = 0.5 * dt * dt;
  auto step = [&] {
    // u⁺ = u + dt v + dt²/2 a;  v* = v + dt/2 a;  a⁺ = M⁻¹(F − K u⁺ − C v*);  v⁺ = v* + dt/2 a⁺
#pragma omp parallel for schedule(static)
    for (int d = 0; d < nd; ++d) {
      pu[d] += dt * pv[d] + h2 * pa[d];
      pv[d] += h * pa[d];
    }
    op.apply_stiffness(pu, pku);
#pragma omp parallel for schedule(static)
    for (int g = 0; g < npt; ++g) {
      for (int c = 0; c < 2; ++c) {
        const int d = 2 * g + c;
        pa[d] = inv_m[g] * (pf[d] - pku[d] - c_abs[d] * pv[d]);
        pv[d] += h * pa[d];
      }
    }
  };
  t.step_ns = 1e9 * time_median(reps, calls, step) / npt;
  return t;
}

}  // namespace

int main(int argc, char** argv) try {
  CLI::App app{"sem_bench: matrix-free SEM stiffness and central-difference step timings on the Lamb box"};
  int degree = 4;
  std::vector<double> sizes{40.0, 20.0, 10.0};
  int reps = 7;
  double target_seconds = 0.2;
  int threads = max_threads();
  app.add_option("-N,--degree", degree, "polynomial degree (1..10)")->capture_default_str();
  app.add_option("-s,--sizes", sizes, "element sizes in m (box 4000 x 2000 m)")->capture_default_str();
  app.add_option("-r,--repetitions", reps, "timed repetitions (the median is reported)")->capture_default_str();
  app.add_option("--seconds", target_seconds, "approximate duration of one repetition, s")->capture_default_str();
  app.add_option("-t,--threads", threads, "threads of the multi-threaded run")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    const cosim::Material rock = cosim::Material::from_young_poisson(2000.0, 5.0e9, 0.25);  // vs = 1000 m/s
    std::printf("degree %d, threads 1 and %d, median of %d repetitions\n", degree, threads, reps);
    std::printf("%8s %9s %10s %8s | %12s %12s | %12s %12s | %8s %8s | %10s\n", "h [m]", "elements", "points",
                "ranges", "Ku 1t", "Ku Nt", "step 1t", "step Nt", "Ku x", "step x", "B/point");
    std::printf("%8s %9s %10s %8s | %12s %12s | %12s %12s | %8s %8s | %10s\n", "", "", "", "", "[ns/pt]", "[ns/pt]",
                "[ns/pt]", "[ns/pt]", "", "", "");
    for (const double h : sizes) {
      const int nx = static_cast<int>(std::lround(4000.0 / h));
      const int nz = static_cast<int>(std::lround(2000.0 / h));
      cosim::sem::SpectralMesh mesh(cosim::sem::make_rectangle_mesh(-2000.0, 2000.0, -2000.0, 0.0, nx, nz), degree);
      cosim::sem::OperatorOptions options;
      options.absorbing = {cosim::sem::BoundaryTag::left, cosim::sem::BoundaryTag::right,
                           cosim::sem::BoundaryTag::bottom};
      const cosim::sem::ElasticOperator op(mesh, rock, options);
      const double dt = op.cfl_time_step(0.4);
      const int npt = op.n_points();
      // Calls per repetition so that one repetition lasts about target_seconds at ~10 ns/point.
      const int calls = std::max(1, static_cast<int>(target_seconds / (10e-9 * npt)));
      set_threads(1);
      const Timing t1 = run(op, reps, calls, dt);
      set_threads(threads);
      const Timing tn = run(op, reps, calls, dt);
      // Memory: mesh (geometry, numbering) + operator (kernel data, mass, damping) + u, v, a, F, Ku.
      const double state = 5.0 * 2.0 * sizeof(double) * npt;
      const double bytes_op = static_cast<double>(op.memory_bytes()) / npt;
      const double bytes_all = (static_cast<double>(mesh.memory_bytes() + op.memory_bytes()) + state) / npt;
      std::printf("%8.1f %9d %10d %8d | %12.2f %12.2f | %12.2f %12.2f | %8.2f %8.2f | %4.0f (%3.0f)\n", h,
                  mesh.n_elements(), npt, op.n_thread_ranges(threads), t1.apply_ns, tn.apply_ns, t1.step_ns, tn.step_ns,
                  t1.apply_ns / tn.apply_ns, t1.step_ns / tn.step_ns, bytes_all, bytes_op);
    }
    std::printf("B/point: all (mesh + operator + 5 state vectors); in parentheses the operator alone.\n");
  } catch (const std::exception& e) {  // cosim::Error (bad input) or allocation failure
    std::cerr << "sem_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
} catch (const std::exception& e) {
  std::cerr << "sem_bench: " << e.what() << "\n";
  return 1;
}
