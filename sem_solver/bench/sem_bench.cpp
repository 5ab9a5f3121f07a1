// sem_bench: timings of the matrix-free elastic stiffness and of a whole explicit time step of the SEM model
// (SemModel::step(): prediction, K u, accelerations, Stacey, point source, velocity correction) on the Lamb box
// x ∈ [−2000, 2000] m, z ∈ [−2000, 0] m (Stacey on left/right/bottom, the Ricker source of configs/lamb_sem.toml),
// single-threaded and with several threads in the same run; and the memory of the model. Reports the median
// over repetitions in ns per global GLL point.
//
//   build/bin/sem_bench                        # 40, 20, 10 m elements of degree 4, 1 and all threads
//   build/bin/sem_bench -s 40 20 10 5 -r 9     # up to 5.1 million points
//   build/bin/sem_bench -s 5 --memory-only     # memory of one model only (RSS is per process: one size per run)

#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/openmp.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_model.hpp"

namespace {

using Clock = std::chrono::steady_clock;

bool g_fastest = false;   // --fastest: report the fastest repetition instead of the median
bool g_cpu_time = false;  // --cpu-time: process CPU time instead of wall-clock time

double now_seconds() {
  if (g_cpu_time) {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  }
  return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  if (g_fastest) return v.front();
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

/// Resident set size of this process (VmRSS) and its peak (VmHWM), bytes; 0 where /proc is not available.
std::pair<double, double> resident_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  double rss = 0.0, peak = 0.0;
  while (std::getline(status, line)) {
    std::istringstream in(line);
    std::string key;
    double kb = 0.0;
    in >> key >> kb;
    if (key == "VmRSS:") rss = 1024.0 * kb;
    if (key == "VmHWM:") peak = 1024.0 * kb;
  }
  return {rss, peak};
}

// Median of `reps` repetitions, each timing `calls` invocations of f; returns seconds per invocation.
template <class F>
double time_median(int reps, int calls, F&& f) {
  f();  // warm-up (page faults, caches, thread ranges)
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const double t0 = now_seconds();
    for (int c = 0; c < calls; ++c) f();
    t.push_back((now_seconds() - t0) / calls);
  }
  return median(t);
}

/// The Lamb box of configs/lamb_sem.toml (material, source, receivers) meshed with elements of size h.
cosim::sem::SemConfig lamb_box(double h, int degree) {
  std::ostringstream toml;
  toml.precision(17);
  toml << "[material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n"
       << "[mesh]\nxmin = -2000.0\nxmax = 2000.0\nzmin = -2000.0\nzmax = 0.0\nelement_size = " << h
       << "\ndegree = " << degree << "\nabsorbing = [\"left\", \"right\", \"bottom\"]\n"
       << "[source]\ntype = \"ricker\"\nx = 0.0\nz = 0.0\ndirection = [0.0, -1.0]\namplitude = 2.0e5\n"
       << "central_frequency = 14.5\ndelay = 0.1\n"
       << "[time]\nduration = 1.5\ndt = \"auto\"\n";
  for (const int x : {250, 500, 1000, 1500}) {
    toml << "[[receivers]]\nname = \"x" << x << "\"\nx = " << x << ".0\nz = 0.0\n";
  }
  const auto document = cosim::ConfigDocument::parse_string(toml.str(), "sem_bench");
  return cosim::sem::parse_sem_config(*document);
}

struct Timing {
  double apply_ns = 0.0;  // K u, per point per call
  double step_ns = 0.0;   // SemModel::step(), per point per step
};

Timing run(cosim::sem::SemModel& model, const std::vector<double>& u0, int reps, int calls) {
  const cosim::sem::ElasticOperator& op = model.elastic_operator();
  const int npt = op.n_points();
  std::vector<double> ku(op.n_dofs());
  Timing t;
  t.apply_ns = 1e9 * time_median(reps, calls, [&] { op.apply_stiffness(u0.data(), ku.data()); }) / npt;
  model.set_state(u0, std::vector<double>(u0.size(), 0.0));
  t.step_ns = 1e9 * time_median(reps, calls, [&] { model.step(); }) / npt;
  return t;
}

}  // namespace

int main(int argc, char** argv) try {
  CLI::App app{"sem_bench: SEM stiffness and whole time step (SemModel::step) timings and memory on the Lamb box"};
  int degree = 4;
  std::vector<double> sizes{40.0, 20.0, 10.0};
  int reps = 7;
  double target_seconds = 0.2;
  int threads = cosim::max_threads();
  bool memory_only = false;
  app.add_option("-N,--degree", degree, "polynomial degree (1..10)")->capture_default_str();
  app.add_option("-s,--sizes", sizes, "element sizes in m (box 4000 x 2000 m)")->capture_default_str();
  app.add_option("-r,--repetitions", reps, "timed repetitions (the median is reported)")->capture_default_str();
  app.add_option("--seconds", target_seconds, "approximate duration of one repetition, s")->capture_default_str();
  app.add_option("-t,--threads", threads, "threads of the multi-threaded run")->capture_default_str();
  app.add_flag("--memory-only", memory_only, "build the models and report their memory, no timing");
  app.add_flag("--cpu-time", g_cpu_time, "time with the process' CPU time (single-threaded comparisons on a busy "
                                         "machine: time spent descheduled is not counted; meaningless with threads)");
  app.add_flag("--fastest", g_fastest, "report the fastest repetition instead of the median (other processes on the "
                                       "machine only ever slow a repetition down)");
  CLI11_PARSE(app, argc, argv);

  try {
    if (!memory_only) {
      std::printf("degree %d, threads 1 and %d, %s of %d repetitions\n", degree, threads,
                  g_fastest ? "fastest" : "median", reps);
    }
    std::printf("%8s %9s %10s %6s | %12s %12s | %12s %12s | %8s %8s | %8s %8s %8s\n", "h [m]", "elements", "points",
                "ranges", "Ku 1t", "Ku Nt", "step 1t", "step Nt", "Ku x", "step x", "B/point", "RSS/pt", "peak/pt");
    std::printf("%8s %9s %10s %6s | %12s %12s | %12s %12s | %8s %8s | %8s %8s %8s\n", "", "", "", "", "[ns/pt]",
                "[ns/pt]", "[ns/pt]", "[ns/pt]", "", "", "", "", "");
    for (const double h : sizes) {
      const cosim::sem::SemConfig config = lamb_box(h, degree);
      const auto before = resident_bytes();
      cosim::sem::SemModel model(config);
      const double dt = model.elastic_operator().cfl_time_step(0.4);
      model.set_time_step(dt);
      const int npt = model.mesh().n_points();
      const auto after = resident_bytes();
      // A random state (no subnormal numbers, every point active).
      std::vector<double> u0(2 * static_cast<std::size_t>(npt));
      std::mt19937 rng(7);
      std::uniform_real_distribution<double> dist(-1e-3, 1e-3);
      for (auto& x : u0) x = dist(rng);
      // Memory: what the model holds (mesh, operator, u, v, a, per-block energies), and the process' growth.
      const double bytes = static_cast<double>(model.memory_bytes()) / npt;
      const double rss = (after.first - before.first) / npt;
      const double peak = (after.second - before.second) / npt;
      Timing t1, tn;
      if (!memory_only) {
        // Calls per repetition so that one repetition lasts about target_seconds at ~10 ns/point.
        const int calls = std::max(1, static_cast<int>(target_seconds / (10e-9 * npt)));
        set_threads(1);
        t1 = run(model, u0, reps, calls);
        set_threads(threads);
        tn = run(model, u0, reps, calls);
      }
      std::printf("%8.1f %9d %10d %6d | %12.2f %12.2f | %12.2f %12.2f | %8.2f %8.2f | %8.0f %8.0f %8.0f\n", h,
                  model.mesh().n_elements(), npt, model.elastic_operator().n_thread_ranges(threads), t1.apply_ns,
                  tn.apply_ns, t1.step_ns, tn.step_ns, t1.apply_ns / tn.apply_ns, t1.step_ns / tn.step_ns, bytes, rss,
                  peak);
      std::fflush(stdout);
    }
    std::printf("B/point: SemModel::memory_bytes() per GLL point (mesh, operator, u, v, a); RSS/pt, peak/pt: growth\n"
                "of the process' resident set (VmRSS) and of its peak (VmHWM) while building the model, per point\n"
                "(meaningful for the first size of a run only: later sizes reuse freed memory).\n");
  } catch (const std::exception& e) {  // cosim::Error (bad input) or allocation failure
    std::cerr << "sem_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
} catch (const std::exception& e) {
  std::cerr << "sem_bench: " << e.what() << "\n";
  return 1;
}
