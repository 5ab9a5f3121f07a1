// Plane P and S waves crossing the DEM–SEM overlap (issue 4, verification item 5; DESIGN §6 item 6): how much
// of a plane wave the coupling zone reflects, as a function of the wavelength in lattice spacings, the band
// width, the α profile and where the multipliers sit (on Γ, or over the whole band).
//
// Set-up (x to the right, z up; all lengths in m):
//   SEM box [0, L] x [−H, 0], 20 m elements of degree 4, Stacey on the left and right edges, free top and
//   bottom. The DEM (triangular lattice, a = 5 m) is a vertical slab [x_b, x_b + 2w + W] x [−H, 0] over the whole
//   height: a band of width w on each side (its top and bottom sides lie on the box's free edges:
//   free_surface = ["top", "bottom"]), the SEM's hole in between. A plane right-going Ricker pulse (P: u_x, S: u_z),
//   u(x, 0) = A ψ(x − x_s), v(x, 0) = −c A ψ'(x − x_s), is the SEM's initial state; the DEM starts at rest.
//   Receivers at x_r, between the pulse and the band, near mid-depth.
//
//   The top and bottom edges are not those of an infinite medium (a plane wave along a free edge does not
//   satisfy its traction condition), but what they disturb travels inwards at ≤ vp: H is chosen so that the
//   receivers stay > vp·T + λ from both edges during the whole run T. The run ends (T) once the reflections
//   of the first band have passed the receivers and before anything from the second band comes back.
//
//   Reflected wave = the coupled run's SEM field minus that of the same SEM mesh run monolithically, same dt,
//   same initial state. With v the velocity at a receiver, the energy flux of a plane wave travelling along x
//   is ρ (vp v_x² + vs v_z²) per unit area of wavefront, so
//     incident_energy  = ∫ ρ (vp v_x² + vs v_z²) dt   of the monolithic run,
//     reflected_energy = ∫ ρ (vp Δv_x² + vs Δv_z²) dt of the difference (P→S conversion included),
//   in J/m² (per metre of thickness and of wavefront), and the reflection is their ratio.
//
//   The monolithic reference is checked to be the analytic plane wave A ψ(x − x_s − c t) at the receivers over
//   the whole run (its speed from the arrival of the energy centroid between two receivers λ apart, its
//   residual energy against the analytic wave), so that the difference measures the coupling alone.
//
//   build/bin/test_coupler "plane waves crossing the overlap*" -s        (CI: pulses peaking at 10 and 20 particles / λ)
//   build/bin/test_coupler "[plane_wave_table]"                          (the table of docs/COUPLING.md, slow)
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <map>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"
#include "cosim/runtime/transport.hpp"
#include "cosim/coupler/coupling_loop.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_participant.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_model.hpp"
#include "../support/in_process_coupling.hpp"
#include "../support/initial_wave_sem.hpp"
#include "../support/results_record.hpp"

namespace {

using cosim::MultiplierPlacement;
using cosim::WeightProfile;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDensity = 2200.0;        // kg/m³ (the paper's material: λ = μ, ν = 1/4)
constexpr double kYoungModulus = 18.8e9;   // Pa
constexpr double kPoissonRatio = 0.25;
constexpr double kLatticeSpacing = 5.0;    // a, m
constexpr double kElementSize = 20.0;      // h, m (= 4 a, as configs/lamb_coupled*.toml)
constexpr int kMaxBandElements = 3;        // the geometry is sized for the widest band, so that every band
                                           // width shares one monolithic reference
constexpr double kAmplitude = 1.0e-3;      // A, m (the problem is linear)
// The interface drift allowed, at round-off: the coupler's Woodbury solve without its refinement step leaves a
// residual of 1–3e-14 here (coupler/include/cosim/coupler/condensed_system.hpp, kRefinementThreshold), which
// the drift correction holds to 0.8–1.9e-12 of A (1e-10 of max|u| is the multi-rate issue's bound).
constexpr double kDriftBound = 1e-11 * kAmplitude;
constexpr double kSafetyFactor = 0.44;     // dt = 0.44 x the smallest stable step, as configs/lamb_coupled*.toml

enum class WaveType { p, s };

const char* name_of(WaveType wave) { return wave == WaveType::p ? "P" : "S"; }
// The coupling scheme: the α profile and the multipliers' placement.
struct Scheme {
  WeightProfile profile = WeightProfile::constant;
  MultiplierPlacement multipliers = MultiplierPlacement::edges;
  bool operator<(const Scheme& other) const {
    return std::tie(profile, multipliers) < std::tie(other.profile, other.multipliers);
  }
};
// The seed's (constant ½, multipliers on Γ) and the Lamb configurations' (the ramp, multipliers over the band).
constexpr Scheme kSeedScheme{WeightProfile::constant, MultiplierPlacement::edges};
constexpr Scheme kBandScheme{WeightProfile::linear_ramp, MultiplierPlacement::band};
std::string name_of(const Scheme& scheme) {
  return std::string(scheme.profile == WeightProfile::constant ? "constant 1/2" : "linear ramp") +
         (scheme.multipliers == MultiplierPlacement::band ? ", tied over the band" : ", tied on Γ");
}

const cosim::Material& material() {
  static const cosim::Material m = cosim::Material::from_young_poisson(kDensity, kYoungModulus, kPoissonRatio);
  return m;
}

// ψ(ξ) = (1 − 2 b ξ²) exp(−b ξ²), b = π²/λ²: the Ricker wavelet of dominant wavelength λ (its amplitude spectrum
// peaks at the wavenumber 2π/λ); ψ'(ξ) = −2 b ξ (3 − 2 b ξ²) exp(−b ξ²). Negligible (< 2e-5) beyond |ξ| = 1.2 λ.
double ricker(double xi, double wavelength) {
  const double b = kPi * kPi / (wavelength * wavelength);
  return (1.0 - 2.0 * b * xi * xi) * std::exp(-b * xi * xi);
}
double ricker_derivative(double xi, double wavelength) {
  const double b = kPi * kPi / (wavelength * wavelength);
  return -2.0 * b * xi * (3.0 - 2.0 * b * xi * xi) * std::exp(-b * xi * xi);
}
constexpr double kPulseHalfLength = 1.2;  // in wavelengths

double round_up(double value, double step) { return std::ceil(value / step - 1e-9) * step; }

// Positions and durations of one case (m, s). Depends on the wave and the wavelength only, not on the band
// width or the profile (the slab's DEM-only part W shrinks as the bands widen; its outer edges stay).
struct CrossingGeometry {
  double wavelength = 0.0;        // λ = particles_per_wavelength · a
  double speed = 0.0;             // c: vp or vs
  double pulse_center = 0.0;      // x_s at t = 0
  double receiver_x = 0.0;        // x_r: the reflection is measured here
  double speed_receiver_x = 0.0;  // x_r − λ: with x_r, the reference's speed
  double patch_xmin = 0.0;        // x_b: Γ2 of the first band
  double patch_xmax = 0.0;        // Γ2 of the second band
  double mesh_xmax = 0.0;         // L
  double mesh_height = 0.0;       // H
  double duration = 0.0;          // T
  std::vector<double> receiver_z; // the receivers' depths at x_r (and x_r − λ): mid-depth and ± λ/2
};

CrossingGeometry make_geometry(WaveType wave, double particles_per_wavelength) {
  CrossingGeometry g;
  g.wavelength = particles_per_wavelength * kLatticeSpacing;
  g.speed = wave == WaveType::p ? material().p_wave_speed : material().s_wave_speed;
  const double lambda = g.wavelength;
  const double w_max = kMaxBandElements * kElementSize;
  g.pulse_center = 1.5 * lambda;                 // 1.5 λ from the left (Stacey) edge: ψ there is 1e-8
  // Both receiver columns are more than 1.2 λ ahead of the pulse at t = 0: the whole incident pulse passes
  // them after t = 0 (x_r by 3.7 λ / c, before the first reflection arrives at 4.3 λ / c).
  g.receiver_x = g.pulse_center + 2.5 * lambda;
  g.speed_receiver_x = g.receiver_x - lambda;
  g.patch_xmin = round_up(g.receiver_x + 1.5 * lambda, kElementSize);
  // DEM-only part ≥ 2.5 λ for the widest band: the second band's reflection (travelling ≥ 2 (w + W) further)
  // comes back after T.
  const double dem_only_width = round_up(2.5 * lambda, kElementSize);
  g.patch_xmax = g.patch_xmin + 2.0 * w_max + dem_only_width;
  g.mesh_xmax = round_up(g.patch_xmax + lambda, kElementSize);
  // T: the tail of the pulse (x_s − 1.2 λ) to Γ1 of the widest band and back to x_r, plus λ/2 for the
  // lattice's dispersive tail.
  const double path = 2.0 * (g.patch_xmin + w_max) - (g.pulse_center - kPulseHalfLength * lambda) - g.receiver_x;
  g.duration = (path + 0.5 * lambda) / g.speed;
  // The receivers stay > vp T + λ from the top and bottom edges (the edges' disturbances travel at ≤ vp).
  const double clearance = material().p_wave_speed * g.duration + lambda;
  g.mesh_height = round_up(2.0 * (clearance + 0.5 * lambda), kElementSize);
  const double middle = -0.5 * g.mesh_height;
  g.receiver_z = {middle - 0.5 * lambda, middle, middle + 0.5 * lambda};
  return g;
}

std::string number(double value) {
  char text[64];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

std::string material_toml(const std::string& prefix) {
  return "[" + prefix + "material]\ndensity = " + number(kDensity) + "\nyoung_modulus = " + number(kYoungModulus) +
         "\npoisson_ratio = " + number(kPoissonRatio) + "\n";
}

cosim::sem::SemConfig sem_config(const CrossingGeometry& g) {
  std::string text = material_toml("");
  text += "[mesh]\nxmin = 0.0\nxmax = " + number(g.mesh_xmax) + "\nzmin = " + number(-g.mesh_height) +
          "\nzmax = 0.0\nelement_size = " + number(kElementSize) +
          "\ndegree = 4\nabsorbing = [\"left\", \"right\"]\n[time]\nduration = " + number(g.duration) +
          "\ndt = \"auto\"\n";
  int index = 0;
  for (const double x : {g.speed_receiver_x, g.receiver_x}) {
    for (const double z : g.receiver_z) {
      text += "[[receivers]]\nname = \"r" + std::to_string(index++) + "\"\nx = " + number(x) + "\nz = " + number(z) + "\n";
    }
  }
  return cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(text, "plane_wave_sem.toml"));
}

cosim::dem::DemConfig dem_config(const CrossingGeometry& g) {
  std::string text = material_toml("");
  text += "[packing]\ntype = \"triangular_lattice\"\nspacing = " + number(kLatticeSpacing) + "\norigin = [" +
          number(g.patch_xmin) + ", 0.0]\n[packing.region]\ntype = \"rectangle\"\nxmin = " + number(g.patch_xmin) +
          "\nxmax = " + number(g.patch_xmax) + "\nzmin = " + number(-g.mesh_height) +
          "\nzmax = 0.0\n[time]\nduration = " + number(g.duration) + "\ndt = \"auto\"\n";
  return cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "plane_wave_dem.toml"));
}

cosim::PartitionOfUnity overlap(const CrossingGeometry& g, int band_elements, const Scheme& scheme) {
  // The slab over the whole height: its top and bottom sides lie on the box's free edges, bands on its left and
  // right sides only.
  cosim::PartitionOfUnity pu =
      cosim::PartitionOfUnity::rectangle(g.patch_xmin, g.patch_xmax, -g.mesh_height, 0.0, {"top", "bottom"});
  pu.overlap_width = band_elements * kElementSize;
  pu.profile = scheme.profile;
  pu.multipliers = scheme.multipliers;
  pu.constant_value = 0.5;
  pu.minimum = 0.05;
  return pu;
}

// The SEM's initial state: the right-going plane pulse, nodal values at the GLL points.
void set_plane_wave_state(cosim::sem::SemModel& model, WaveType wave, const CrossingGeometry& g) {
  const auto& x = model.mesh().x();
  const int component = wave == WaveType::p ? 0 : 1;
  std::vector<double> displacement(2 * x.size(), 0.0), velocity(2 * x.size(), 0.0);
  for (std::size_t point = 0; point < x.size(); ++point) {
    const double xi = x[point] - g.pulse_center;
    displacement[2 * point + component] = kAmplitude * ricker(xi, g.wavelength);
    velocity[2 * point + component] = -g.speed * kAmplitude * ricker_derivative(xi, g.wavelength);
  }
  model.set_state(displacement, velocity);
}

// Receiver displacements, one sample per time level from t = 0: traces[r] = (u_x, u_z) series.
struct Traces {
  std::vector<std::vector<double>> ux, uz;
  void clear(std::size_t n_receivers) {
    ux.assign(n_receivers, {});
    uz.assign(n_receivers, {});
  }
  void record(const cosim::sem::SemModel& model) {
    for (std::size_t r = 0; r < ux.size(); ++r) {
      const auto u = model.receiver_displacement(r);
      ux[r].push_back(u[0]);
      uz[r].push_back(u[1]);
    }
  }
};

// The SEM side of the coupled run: the SEM model started from the plane pulse instead of rest (what
// SemParticipant does otherwise, without its source bookkeeping). Records every receiver every step.
class PlaneWaveSem final : public cosim::testing::InitialWaveSem {
 public:
  PlaneWaveSem(const cosim::sem::SemConfig& config, const cosim::PartitionOfUnity& pu, WaveType wave,
               const CrossingGeometry& geometry)
      : InitialWaveSem(config, pu), wave_(wave), geometry_(geometry) {}

  [[nodiscard]] const Traces& traces() const { return traces_; }

 private:
  void start(cosim::sem::SemModel& model, double /*time_step*/) override {
    set_plane_wave_state(model, wave_, geometry_);
    traces_.clear(model.receivers().size());
  }
  void sample(const cosim::sem::SemModel& model) override { traces_.record(model); }

  WaveType wave_;
  CrossingGeometry geometry_;
  Traces traces_;
};

struct CoupledRun {
  Traces traces;
  double time_step = 0.0;  // s
  std::int64_t n_steps = 0;
  double max_drift = 0.0;  // m
  std::size_t n_particles = 0, n_interface_particles = 0;
};

// The coupler, the SEM and the DEM in three threads over the in-process transport (as test_coupling_loop.cpp).
CoupledRun run_coupled(WaveType wave, const CrossingGeometry& g, int band_elements, const Scheme& scheme) {
  static std::atomic<int> run_counter{0};
  const std::string url = "inproc-hub://plane-wave-" + std::to_string(run_counter++);
  const std::string hash = cosim::protocol::configuration_hash("test_plane_wave_crossing");
  const cosim::PartitionOfUnity pu = overlap(g, band_elements, scheme);
  cosim::coupler::CouplerSettings settings;
  settings.point_owner = "dem";
  settings.point_receiver = "sem";
  settings.config_hash = hash;
  settings.duration = g.duration;
  settings.safety_factor = kSafetyFactor;
  settings.energy_every = 20;
  settings.setup_timeout = std::chrono::milliseconds(300000);
  settings.step_timeout = std::chrono::milliseconds(60000);
  settings.progress_interval = 1e9;

  PlaneWaveSem sem(sem_config(g), pu, wave, g);
  cosim::dem::DemParticipant dem(dem_config(g), pu);
  const std::chrono::milliseconds setup_timeout(300000), step_timeout(60000);
  const cosim::coupler::CouplerResult result = cosim::testing::run_in_process(
      url, settings,
      {{sem, cosim::testing::participant_options("sem", hash, setup_timeout, step_timeout)},
       {dem, cosim::testing::participant_options("dem", hash, setup_timeout, step_timeout)}});
  CoupledRun run;
  run.time_step = result.time_step;
  run.n_steps = result.n_steps;
  run.max_drift = result.max_drift;
  run.traces = sem.traces();
  run.n_particles = dem.model().packing().n_particles();
  run.n_interface_particles = dem.interface_particles().size();
  return run;
}

// The same SEM mesh without the DEM (no hole, α1 = 1), the same dt and initial state, n_steps steps.
Traces run_monolithic(WaveType wave, const CrossingGeometry& g, double time_step, std::int64_t n_steps) {
  cosim::sem::SemModel model(sem_config(g));
  model.set_time_step(time_step);
  set_plane_wave_state(model, wave, g);
  Traces traces;
  traces.clear(model.receivers().size());
  traces.record(model);
  for (std::int64_t k = 0; k < n_steps; ++k) {
    model.step();
    traces.record(model);
  }
  return traces;
}

// ∫ ρ (vp v_x² + vs v_z²) dt (J/m²) of a displacement trace, v by central differences in time.
double energy_flux(const std::vector<double>& ux, const std::vector<double>& uz, double dt) {
  const double rho = material().density, vp = material().p_wave_speed, vs = material().s_wave_speed;
  double sum = 0.0;
  for (std::size_t k = 1; k + 1 < ux.size(); ++k) {
    const double vx = (ux[k + 1] - ux[k - 1]) / (2.0 * dt);
    const double vz = (uz[k + 1] - uz[k - 1]) / (2.0 * dt);
    sum += rho * (vp * vx * vx + vs * vz * vz) * dt;
  }
  return sum;
}

std::vector<double> difference(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> d(a.size());
  for (std::size_t k = 0; k < a.size(); ++k) d[k] = a[k] - b[k];
  return d;
}

// The same flux at one frequency: ρ (vp |V_x(f)|² + vs |V_z(f)|²) with V(f) = Σ_k v_k exp(−2πi f t_k) dt,
// the spectral density of the energy that crossed the receiver (J/m² per Hz², up to a constant factor).
double energy_spectrum(const std::vector<double>& ux, const std::vector<double>& uz, double dt, double frequency) {
  const double rho = material().density, vp = material().p_wave_speed, vs = material().s_wave_speed;
  double x_re = 0.0, x_im = 0.0, z_re = 0.0, z_im = 0.0;
  for (std::size_t k = 1; k + 1 < ux.size(); ++k) {
    const double vx = (ux[k + 1] - ux[k - 1]) / (2.0 * dt);
    const double vz = (uz[k + 1] - uz[k - 1]) / (2.0 * dt);
    const double phase = -2.0 * kPi * frequency * static_cast<double>(k) * dt;
    x_re += vx * std::cos(phase) * dt;
    x_im += vx * std::sin(phase) * dt;
    z_re += vz * std::cos(phase) * dt;
    z_im += vz * std::sin(phase) * dt;
  }
  return rho * (vp * (x_re * x_re + x_im * x_im) + vs * (z_re * z_re + z_im * z_im));
}

// Time (s) of the centroid of the squared velocity of the polarised component.
double energy_centroid_time(const std::vector<double>& u, double dt) {
  double weighted = 0.0, total = 0.0;
  for (std::size_t k = 1; k + 1 < u.size(); ++k) {
    const double v = (u[k + 1] - u[k - 1]) / (2.0 * dt);
    weighted += static_cast<double>(k) * dt * v * v;
    total += v * v;
  }
  return weighted / total;
}

// What the monolithic run says about itself: is it the analytic plane wave at the receivers?
struct ReferenceCheck {
  double measured_speed = 0.0;        // m/s, from the energy centroids at x_r − λ and x_r (mid-depth)
  double speed_error = 0.0;           // measured / exact − 1
  double residual_energy_ratio = 0.0; // worst over the receivers at x_r: flux energy of (reference − analytic)
                                      // over the incident energy (the SEM's and the time step's dispersion)
  double late_energy_ratio = 0.0;     // worst over the receivers at x_r: flux energy of the reference after the
                                      // analytic pulse has passed (t > (x_r − x_s + 1.5 λ) / c), over the
                                      // incident energy: what reaches the receivers in the window where the
                                      // reflection is measured (edges, boundaries), the floor of the measure
  double predicted_speed_error = 0.0; // the central difference's group-velocity error at the Ricker's mean ω²
  double planarity_spread = 0.0;      // max |u_r − u_mid| / max |u_mid| over the receivers at x_r
};

// Wavelengths (in lattice spacings) at which the monochromatic reflection |R(f)|², f = c / λ, is evaluated.
const std::vector<double> kSpectralParticlesPerWavelength = {5.0, 7.0, 10.0, 14.0, 20.0, 28.0, 40.0};

struct CrossingResult {
  double incident_energy = 0.0;         // J/m², mid-depth receiver at x_r
  double reflected_energy = 0.0;        // J/m², mid-depth receiver at x_r
  double reflection = 0.0;              // reflected / incident, mid-depth
  double reflection_spread = 0.0;       // max − min of the ratio over the three receivers at x_r
  double reflected_energy_late = 0.0;   // fraction of the reflected energy in the last 10 % of the run
  // |R(f)|² = reflected / incident energy spectral density at f = c / (n a), n in kSpectralParticlesPerWavelength
  // (mid-depth); NaN where the pulse carries < 1e-3 of its peak spectral density (too little to measure).
  std::vector<double> spectral_reflection;
  CoupledRun coupled;
  double wall_seconds = 0.0;
};

constexpr std::size_t kMiddle = 1;  // index of the mid-depth receiver within a column of three

ReferenceCheck check_reference(WaveType wave, const CrossingGeometry& g, const Traces& reference, double dt) {
  ReferenceCheck check;
  const auto& polarised = wave == WaveType::p ? reference.ux : reference.uz;
  const double t_near = energy_centroid_time(polarised[kMiddle], dt);
  const double t_far = energy_centroid_time(polarised[3 + kMiddle], dt);
  check.measured_speed = (g.receiver_x - g.speed_receiver_x) / (t_far - t_near);
  check.speed_error = check.measured_speed / g.speed - 1.0;
  const std::size_t n = polarised[0].size();
  std::vector<double> analytic(n), zero(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    analytic[k] = kAmplitude * ricker(g.receiver_x - g.pulse_center - g.speed * static_cast<double>(k) * dt, g.wavelength);
  }
  const std::vector<double>& analytic_x = wave == WaveType::p ? analytic : zero;
  const std::vector<double>& analytic_z = wave == WaveType::p ? zero : analytic;
  const double incident = energy_flux(analytic_x, analytic_z, dt);
  double peak = 0.0;
  for (const double u : polarised[3 + kMiddle]) peak = std::max(peak, std::abs(u));
  const auto first_late = static_cast<long>(
      std::ceil((g.receiver_x - g.pulse_center + 1.5 * g.wavelength) / (g.speed * dt)));
  // Central differences: (2/dt) sin(ω_h dt/2) = ω, so the group velocity is c / sqrt(1 − (ω dt/2)²) ≈
  // c (1 + (ω dt)²/8); the centroid of v² of a Ricker pulse of peak ω0 moves with the mean ω² = 1.75 ω0².
  const double omega0 = 2.0 * kPi * g.speed / g.wavelength;
  check.predicted_speed_error = 1.75 * omega0 * omega0 * dt * dt / 8.0;
  for (std::size_t r = 3; r < 6; ++r) {
    const double late = energy_flux(std::vector<double>(reference.ux[r].begin() + first_late - 1, reference.ux[r].end()),
                                    std::vector<double>(reference.uz[r].begin() + first_late - 1, reference.uz[r].end()), dt);
    check.late_energy_ratio = std::max(check.late_energy_ratio, late / incident);
    const double residual =
        energy_flux(difference(reference.ux[r], analytic_x), difference(reference.uz[r], analytic_z), dt);
    check.residual_energy_ratio = std::max(check.residual_energy_ratio, residual / incident);
    for (std::size_t k = 0; k < n; ++k) {
      check.planarity_spread =
          std::max(check.planarity_spread, std::abs(polarised[r][k] - polarised[3 + kMiddle][k]) / peak);
    }
  }
  return check;
}

CrossingResult measure(const CrossingGeometry& g, const Traces& reference, CoupledRun coupled) {
  CrossingResult result;
  const double dt = coupled.time_step;
  double lowest = 1e300, highest = 0.0;
  for (std::size_t r = 3; r < 6; ++r) {
    const double incident = energy_flux(reference.ux[r], reference.uz[r], dt);
    const std::vector<double> dx = difference(coupled.traces.ux[r], reference.ux[r]);
    const std::vector<double> dz = difference(coupled.traces.uz[r], reference.uz[r]);
    const double reflected = energy_flux(dx, dz, dt);
    lowest = std::min(lowest, reflected / incident);
    highest = std::max(highest, reflected / incident);
    if (r == 3 + kMiddle) {
      result.incident_energy = incident;
      result.reflected_energy = reflected;
      const std::size_t late = dx.size() - dx.size() / 10;
      const double late_energy = energy_flux(std::vector<double>(dx.begin() + static_cast<long>(late) - 1, dx.end()),
                                             std::vector<double>(dz.begin() + static_cast<long>(late) - 1, dz.end()), dt);
      result.reflected_energy_late = late_energy / reflected;
      const double peak_frequency = g.speed / g.wavelength;
      const double peak_density = energy_spectrum(reference.ux[r], reference.uz[r], dt, peak_frequency);
      for (const double n : kSpectralParticlesPerWavelength) {
        const double frequency = g.speed / (n * kLatticeSpacing);
        const double incident_density = energy_spectrum(reference.ux[r], reference.uz[r], dt, frequency);
        result.spectral_reflection.push_back(incident_density < 1e-3 * peak_density
                                                 ? std::nan("")
                                                 : energy_spectrum(dx, dz, dt, frequency) / incident_density);
      }
    }
  }
  result.reflection = result.reflected_energy / result.incident_energy;
  result.reflection_spread = highest - lowest;
  result.coupled = std::move(coupled);
  return result;
}

struct ReferenceRun {
  Traces traces;
  ReferenceCheck check;
  double time_step = 0.0;
  std::int64_t n_steps = 0;
};

// One coupled case; the reference is computed on the first call for its (wave, wavelength) and reused.
CrossingResult run_case(WaveType wave, double particles_per_wavelength, int band_elements, const Scheme& scheme,
                        ReferenceRun& reference) {
  const auto start = std::chrono::steady_clock::now();
  const CrossingGeometry g = make_geometry(wave, particles_per_wavelength);
  CoupledRun coupled = run_coupled(wave, g, band_elements, scheme);
  if (reference.n_steps != coupled.n_steps || reference.time_step != coupled.time_step) {
    reference.traces = run_monolithic(wave, g, coupled.time_step, coupled.n_steps);
    reference.check = check_reference(wave, g, reference.traces, coupled.time_step);
    reference.time_step = coupled.time_step;
    reference.n_steps = coupled.n_steps;
  }
  CrossingResult result = measure(g, reference.traces, std::move(coupled));
  result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

void print_case(WaveType wave, double particles_per_wavelength, int band_elements, const Scheme& scheme,
                const CrossingResult& r, const ReferenceRun& reference) {
  const CrossingGeometry g = make_geometry(wave, particles_per_wavelength);
  std::printf("%s wave, %g particles/λ (λ = %g m), band %d elements (%g m), α %s: reflected / incident energy "
              "%.3e (%.4f %%; spread over 3 receivers %.1e; last 10 %% of the run holds %.1e of it); incident %.4e "
              "J/m^2; box %g x %g m, %zu particles (%zu tied), %lld steps of %.4g s, drift %.1e m; %.1f s\n",
              name_of(wave), particles_per_wavelength, g.wavelength, band_elements, band_elements * kElementSize,
              name_of(scheme).c_str(), r.reflection, 100.0 * r.reflection, r.reflection_spread, r.reflected_energy_late,
              r.incident_energy, g.mesh_xmax, g.mesh_height, r.coupled.n_particles, r.coupled.n_interface_particles,
              static_cast<long long>(r.coupled.n_steps), r.coupled.time_step, r.coupled.max_drift, r.wall_seconds);
  std::printf("  monochromatic |R|^2:");
  for (std::size_t i = 0; i < kSpectralParticlesPerWavelength.size(); ++i) {
    std::printf(" %g particles/λ %.3e;", kSpectralParticlesPerWavelength[i], r.spectral_reflection[i]);
  }
  std::printf("\n  reference (monolithic SEM): speed %.2f m/s vs %.2f m/s exact (%+.3f %%; the time step's group-velocity "
              "error predicts %+.3f %%); residual energy against the analytic plane wave %.1e of the incident, after "
              "it has passed %.1e; planarity spread %.1e\n",
              reference.check.measured_speed, g.speed, 100.0 * reference.check.speed_error,
              100.0 * reference.check.predicted_speed_error, reference.check.residual_energy_ratio,
              reference.check.late_energy_ratio, reference.check.planarity_spread);
}

}  // namespace

// Where the monochromatic |R|² at n particles per wavelength is read: from the run whose pulse peaks there.
double monochromatic_at_peak(const CrossingResult& r, double particles_per_wavelength) {
  const auto it = std::find(kSpectralParticlesPerWavelength.begin(), kSpectralParticlesPerWavelength.end(),
                            particles_per_wavelength);
  return r.spectral_reflection[static_cast<std::size_t>(it - kSpectralParticlesPerWavelength.begin())];
}

TEST_CASE("plane waves crossing the overlap: reflected energy at >= 10 particles per wavelength",
          "[integration][coupler]") {
  // A band of three 20 m elements, lattice 5 m, as in the coupled Lamb runs; the Lamb configurations' scheme
  // (the ramp, multipliers over the band) and the seed's (constant α = ½, multipliers on Γ).
  const int band_elements = 3;
  // The broadband ratio of the Ricker pulses. Seed scheme, measured P 4.09 / 0.60 %, S 0.33 / 0.08 % at 10 / 20
  // particles per dominant wavelength: 1 % is met but for P at 10, whose energy above the peak frequency (up to
  // ~2.5 f0, i.e. 4-7 particles per wavelength) reflects much more (docs/COUPLING.md): a regression bound ~15 %
  // above there. Band scheme, measured P 0.046 / 0.003 %, S 0.016 / 0.0007 %: the target.
  const std::map<std::tuple<Scheme, WaveType, double>, double> broadband_bound = {
      {{kSeedScheme, WaveType::p, 10.0}, 0.047}, {{kSeedScheme, WaveType::p, 20.0}, 0.01},
      {{kSeedScheme, WaveType::s, 10.0}, 0.01},  {{kSeedScheme, WaveType::s, 20.0}, 0.01},
      {{kBandScheme, WaveType::p, 10.0}, 0.01},  {{kBandScheme, WaveType::p, 20.0}, 0.01},
      {{kBandScheme, WaveType::s, 10.0}, 0.01},  {{kBandScheme, WaveType::s, 20.0}, 0.01}};
  for (const Scheme& scheme : {kBandScheme, kSeedScheme}) {
  for (const WaveType wave : {WaveType::p, WaveType::s}) {
    for (const double particles_per_wavelength : {10.0, 20.0}) {
      ReferenceRun reference;
      const CrossingResult r = run_case(wave, particles_per_wavelength, band_elements, scheme, reference);
      print_case(wave, particles_per_wavelength, band_elements, scheme, r, reference);
      const double monochromatic = monochromatic_at_peak(r, particles_per_wavelength);
      // The worst monochromatic |R|² at ≥ 10 particles per wavelength among those the pulse carries.
      double worst_monochromatic = 0.0, worst_at = 0.0;
      for (std::size_t i = 0; i < kSpectralParticlesPerWavelength.size(); ++i) {
        if (kSpectralParticlesPerWavelength[i] >= 10.0 && r.spectral_reflection[i] > worst_monochromatic) {
          worst_monochromatic = r.spectral_reflection[i];
          worst_at = kSpectralParticlesPerWavelength[i];
        }
      }
      std::printf("  asserted: monochromatic |R|^2 at %g particles/λ = %.3f %% (<= 1 %%: %s); broadband Ricker %.3f %% "
                  "(1 %%: %s; regression bound %.2f %%)\n",
                  particles_per_wavelength, 100.0 * monochromatic, monochromatic <= 0.01 ? "met" : "MISSED",
                  100.0 * r.reflection, r.reflection <= 0.01 ? "met" : "MISSED",
                  100.0 * broadband_bound.at({scheme, wave, particles_per_wavelength}));
      std::printf("  asserted: worst monochromatic |R|^2 at >= 10 particles/λ = %.3f %% at %g (1 %%: %s)\n",
                  100.0 * worst_monochromatic, worst_at, worst_monochromatic <= 0.01 ? "met" : "MISSED");
      {
        using namespace cosim::testing;
        const bool band = scheme.profile == WeightProfile::linear_ramp;  // kBandScheme, else kSeedScheme
        const std::string key = std::string("plane_waves.normal.") + (band ? "band." : "seed.") +
                                (wave == WaveType::p ? "p" : "s") + ".n" + number(particles_per_wavelength);
        char what[160];
        std::snprintf(what, sizeof what, "normal incidence, %s wave at %g particles/λ, %s", name_of(wave),
                      particles_per_wavelength, name_of(scheme).c_str());
        record_result(key + ".reflection_at_peak", monochromatic, at_most(0.01), Unit::fraction,
                      std::string(what) + ": monochromatic |R|² at the pulse's peak wavelength");
        record_result(key + ".worst_reflection_from_10", worst_monochromatic, at_most(0.01), Unit::fraction,
                      std::string(what) + ": worst monochromatic |R|² at >= 10 particles/λ");
        record_result(key + ".broadband_reflection", r.reflection,
                      at_most(broadband_bound.at({scheme, wave, particles_per_wavelength})), Unit::fraction,
                      std::string(what) + ": reflected / incident energy of the Ricker pulse");
        record_result(key + ".drift", r.coupled.max_drift, below(kDriftBound), Unit::metre,
                      std::string(what) + ": max interface drift", Shown::round_off);
        record_result(key + ".reference_speed_error", std::abs(reference.check.speed_error), below(3e-3),
                      Unit::fraction, std::string(what) + ": monolithic reference, |measured / exact speed - 1|");
        record_result(key + ".reference_late_energy", reference.check.late_energy_ratio,
                      below(particles_per_wavelength >= 20.0 ? 1e-6 : 2e-3), Unit::ratio,
                      std::string(what) + ": monolithic reference, energy after the pulse / incident energy");
      }
      // The reference is a plane wave at the receivers. Its speed: the centroid of v² moves at the group
      // velocity, c (1 + (ω dt)²/8) for central differences, which is what is measured at 20 particles/λ; at
      // 10 the SEM's own dispersion (20 m degree-4 elements, 2.5 per dominant λ) adds −0.24 %.
      CHECK(std::abs(reference.check.speed_error) < 3e-3);
      if (particles_per_wavelength >= 20.0) {
        CHECK(std::abs(reference.check.speed_error - reference.check.predicted_speed_error) < 2e-4);
      }
      // Nothing reaches the receivers after the pulse but, at 10 particles/λ, the SEM's own dispersive tail
      // (measured 1.3e-3 of the incident energy: the pulse's upper band has ~1 element per wavelength); it is
      // in both runs and cancels in the difference. At 20: 1.9e-7.
      CHECK(reference.check.late_energy_ratio < (particles_per_wavelength >= 20.0 ? 1e-6 : 2e-3));
      CHECK(reference.check.planarity_spread < 1e-3);
      // The reflected wave is plane (the same ratio at three depths λ/2 apart) and has passed by the end: the
      // last tenth of the run holds < 5 % of it, or < 1e-4 of the incident energy (the band scheme at 10
      // particles/λ: 18-26 % of a reflection of 0.02-0.05 %, i.e. 4-8e-5; whatever has not yet arrived cannot
      // bring such a reflection near the 1 % target).
      CHECK(r.reflection_spread < 0.1 * r.reflection);
      CHECK((r.reflected_energy_late < 0.05 || r.reflected_energy_late * r.reflection < 1e-4));
      CHECK(r.coupled.max_drift < kDriftBound);
      // Issue 4, verification item 5, at the pulse's peak wavelength.
      CHECK(monochromatic <= 0.01);
      // Between the samples: with each SEM element integrating its own side's α on the band's edges the worst is
      // P 0.65 % (at 14, from 10) and 0.61 % (at 10, from 20), S 0.20 / 0.19 %: the target holds for both. (With the per-point weight P reached 1.25-1.37 % at 14, where
      // the reflections of Γ2 and Γ1 added up, and had a regression bound of 1.5 %.)
      CHECK(worst_monochromatic <= 0.01);
      CHECK(r.reflection <= broadband_bound.at({scheme, wave, particles_per_wavelength}));
    }
  }
  }
}

TEST_CASE("plane waves crossing the overlap: the reflection table of docs/COUPLING.md",
          "[integration][coupler][plane_wave_table][slow]") {
  struct Cell {
    double broadband = 0.0, monochromatic = 0.0;
  };
  const std::vector<double> wavelengths = {10.0, 20.0, 40.0};
  std::map<std::tuple<WaveType, Scheme, int>, std::vector<Cell>> table;
  for (const WaveType wave : {WaveType::p, WaveType::s}) {
    for (const double particles_per_wavelength : wavelengths) {
      ReferenceRun reference;
      for (const Scheme& scheme : {kSeedScheme, Scheme{WeightProfile::linear_ramp, MultiplierPlacement::edges}, kBandScheme}) {
        for (int band_elements = 1; band_elements <= kMaxBandElements; ++band_elements) {
          const CrossingResult r = run_case(wave, particles_per_wavelength, band_elements, scheme, reference);
          print_case(wave, particles_per_wavelength, band_elements, scheme, r, reference);
          std::fflush(stdout);
          CHECK(std::abs(reference.check.speed_error) < 3e-3);
          CHECK(reference.check.late_energy_ratio < 2e-3);
          CHECK(r.coupled.max_drift < kDriftBound);
          table[{wave, scheme, band_elements}].push_back({r.reflection, monochromatic_at_peak(r, particles_per_wavelength)});
        }
      }
    }
  }
  std::printf("\nReflected / incident energy, %% (lattice a = %g m, SEM h = %g m, degree 4). Ricker: the broadband "
              "ratio of a Ricker pulse peaking at n particles per wavelength; |R|^2: its monochromatic value at n.\n\n",
              kLatticeSpacing, kElementSize);
  std::printf("| wave | α profile, multipliers | band | Ricker n = 10 | 20 | 40 | \\|R\\|² n = 10 | 20 | 40 |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& [key, cells] : table) {
    const auto& [wave, scheme, band_elements] = key;
    std::printf("| %s | %s | %d el. (%g m) |", name_of(wave), name_of(scheme).c_str(), band_elements,
                band_elements * kElementSize);
    for (const Cell& c : cells) std::printf(" %.3g |", 100.0 * c.broadband);  // 3 digits: the band scheme's are ~1e-3 %
    for (const Cell& c : cells) std::printf(" %.3g |", 100.0 * c.monochromatic);
    std::printf("\n");
  }
}
