// Oblique plane P and S waves crossing the DEM–SEM overlap (issue 11, its last verification item): the energy the
// coupling zone reflects at incidence θ = 0°, 30°, 60°, from the SEM into the DEM and from the DEM out into the
// SEM, with the Lamb configurations' coupling (configs/lamb_coupled.toml: a band of three 20 m elements, the
// linear ramp α1 = 0.95 → 0.05, multipliers over the band) for every case. Target: |R|² ≤ 0.1 % (lattice),
// ≤ 0.5 % (Voronoi) at ≥ 10 particles per wavelength. docs/COUPLING.md, "Oblique plane waves".
//
// Set-up (x right, z up, m; ObliqueGeometry): SEM box [0, L] × [−H, 0], 20 m elements of degree 4, Stacey on
// every edge. The band is vertical (β = 0; Sizing::band_tilt_degrees tilts it); the beam travels at θ to its
// normal, along b = cos θ n + sin θ t. A buried DEM patch (triangular lattice a = 5 m, or the Lamb Voronoi
// packing), a parallelogram: its left and right sides along the band, its bottom and top sides along the beam
// (which never runs into them), bands along all four. The SEM starts with a beam: u = A B(s) ψ(r − r_s) e,
// v = −c A B(s) ψ'(r − r_s) e, ψ a Ricker pulse peaking at λ = n a, e = b (P) or b⊥ (S), B flat over 3 λ with
// Gaussian edges (σ = 2 λ, cut at 3 σ); the DEM starts at rest. Γ2 of the left band lies 0.3 h off the
// element grid (Γ2 and Γ1 cut the SEM's elements).
//
// Measurement: a line parallel to the band, D = 30 m upstream of Γ2 (outside every element the band touches),
// sampled every λ/10; at each point the traction t = σ n and the velocity from the SEM's basis; the energy
// crossing it is Σ Δτ Σ ±(t·v) dt, and per frequency Re(t̂ · v̂*) (its spectral density), over a window per point
// computed from the plane-wave arrival times of every reflected mode (P and S, propagating ones), kept open
// 2 λ / c after the last (Sizing::dispersive_tail). Three runs per case, all at the coupled dt:
//   monolithic SEM (no DEM)                                    → the incident flux towards the band;
//   coupled with a wide patch (DEM-only width W_A)             → minus the monolithic: what the left band
//                                                                reflects (SEM → DEM), before anything from
//                                                                the wide patch's right band can arrive;
//   coupled with a narrow patch (W_B = max(λ, 3 h); the same   → minus the wide run: what the narrow patch's
//   lattice, or the same Voronoi seeds but near its right side)  right band reflects back into the DEM and out
//                                                                through the left band (DEM → SEM), over the
//                                                                energy that entered the DEM.
// |R|²(n) = reflected / incident spectral density at f = c / (n a); "Ricker" = the broadband ratio of the pulse.
// Validation: the reference is the beam (its flux through the line against its initial energy; its arrival
// along b at c); the same measurement of a welded contrast (E × 0.6 beyond d = 0, on element edges of a mesh
// whose columns follow the band) against the beam-averaged Zoeppritz energy ratio.
//
//   build/bin/test_coupler "oblique plane waves crossing the overlap*" -s    (CI: lattice, P and S at 0° and 30°)
//   build/bin/test_coupler "[oblique_validation]" -s                         (the welded contrast, slow)
//   WAVE=S ANGLE=60 PPW=10 PACKING=voronoi build/bin/test_coupler "[oblique_case]" -s   (one cell of the table)
//   build/bin/test_coupler "[oblique_table]" -s                              (the whole table, hours)
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "cosim/common/central_difference.hpp"
#include "cosim/common/config.hpp"
#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"
#include "cosim/runtime/transport.hpp"
#include "cosim/coupler/coupling_loop.hpp"
#include "cosim/dem/calibration.hpp"
#include "cosim/dem/dem_config.hpp"
#include "cosim/dem/dem_participant.hpp"
#include "cosim/dem/geometry.hpp"
#include "cosim/dem/packing.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/gll.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/sem_config.hpp"
#include "cosim/sem/sem_model.hpp"
#include "../support/in_process_coupling.hpp"
#include "../support/initial_wave_sem.hpp"
#include "../support/results_record.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDensity = 2200.0;        // kg/m³ (the paper's material: λ = μ, ν = 1/4)
constexpr double kYoungModulus = 18.8e9;   // Pa
constexpr double kPoissonRatio = 0.25;
constexpr double kLatticeSpacing = 5.0;    // a, m
constexpr double kElementSize = 20.0;      // h, m (= 4 a, as configs/lamb_coupled*.toml)
constexpr int kDegree = 4;
constexpr double kBandWidth = 60.0;        // w, m: three elements, the Lamb configurations' band
constexpr double kAmplitude = 1.0e-3;      // A, m (the problem is linear)
constexpr double kSafetyFactor = 0.44;     // dt = 0.44 x the smallest stable step, as configs/lamb_coupled*.toml
constexpr double kPulseHalfLength = 1.2;   // in wavelengths: the Ricker pulse is < 2e-5 of its peak beyond

enum class WaveType { p, s };
enum class PackingKind { lattice, voronoi };

const char* name_of(WaveType wave) { return wave == WaveType::p ? "P" : "S"; }
const char* name_of(PackingKind packing) { return packing == PackingKind::lattice ? "lattice" : "Voronoi"; }

const cosim::Material& material() {
  static const cosim::Material m = cosim::Material::from_young_poisson(kDensity, kYoungModulus, kPoissonRatio);
  return m;
}
double speed_of(WaveType wave) { return wave == WaveType::p ? material().p_wave_speed : material().s_wave_speed; }

struct Point {
  double x = 0.0, z = 0.0;
};
Point operator+(Point a, Point b) { return {a.x + b.x, a.z + b.z}; }
Point operator*(double s, Point a) { return {s * a.x, s * a.z}; }
double dot(Point a, Point b) { return a.x * b.x + a.z * b.z; }

// ψ(ξ) = (1 − 2 b ξ²) exp(−b ξ²), b = π²/λ²: the Ricker wavelet of dominant wavelength λ; ψ' its derivative.
double ricker(double xi, double wavelength) {
  const double b = kPi * kPi / (wavelength * wavelength);
  return (1.0 - 2.0 * b * xi * xi) * std::exp(-b * xi * xi);
}
double ricker_derivative(double xi, double wavelength) {
  const double b = kPi * kPi / (wavelength * wavelength);
  return -2.0 * b * xi * (3.0 - 2.0 * b * xi * xi) * std::exp(-b * xi * xi);
}

double round_up(double value, double step) { return std::ceil(value / step - 1e-9) * step; }

std::string number(double value) {
  char text[64];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

// ---- geometry -------------------------------------------------------------------------------------------------

// Sizes of a case, in wavelengths λ of the pulse unless said otherwise.
struct Sizing {
  double plateau = 3.0;          // P: height of the beam's flat part
  double taper = 2.0;            // σ: beyond the flat part the beam's profile is exp(−(s/σ)²) ...
  double taper_cut = 3.0;        // ... cut to 0 beyond this many σ (exp(−9) = 1.2e-4)
  double corner_amplitude = 1e-3;  // the beam's amplitude (of its flat part's) left at the patch's corners
  double line_end_amplitude = 1e-3;  // ... and the reflected beam's at the measuring line's ends
  double dispersive_tail = 2.0;  // the windows stay open this long (in λ / c) after a reflected pulse has passed:
                                 // margin for the lattice's slower short waves (a P wave at 10 particles per λ
                                 // converts to S at 5.8 per S wavelength; with 0.5 the windows cut its tail:
                                 // P 30° DEM → SEM |R|²(10) 0.0044 % instead of 0.0102 %)
  double line_offset_m = 30.0;   // D, m: the measuring line lies D upstream of Γ2, outside every element Γ2 cuts
  bool band_on_element_edges = false;  // Γ2 of the left band on an element edge (a vertical band only)
  double band_tilt_degrees = 0.0;      // β: the band's sides tilted β from vertical (0: vertical, the beam tilted
                                       // θ; θ: the beam horizontal, as in the first draft)
};

// A plane wave reflected by a line parallel to the band: type, speed, direction of travel and polarisation
// (unit vectors), the cosine of its angle to the band's normal and its normal slowness. Propagating ones only.
struct PlaneMode {
  WaveType type = WaveType::p;
  double speed = 0.0;
  Point direction, polarisation;
  double normal_cosine = 0.0;
  double normal_slowness = 0.0;  // q = cos / speed, s/m
  [[nodiscard]] double tangent_of_angle() const {
    return std::sqrt(1.0 - normal_cosine * normal_cosine) / normal_cosine;
  }
};

// One oblique case. The band's sides are tilted β from vertical (β = 0 by default: a vertical band); the
// left side (Γ2 of the left band) passes through C = (x_m, z_c), which the axis of the beam's flat part crosses.
// Band coordinates: τ along the sides (unit t = (sin β, cos β)), d across (unit n = (cos β, −sin β), the left
// Γ2's inward normal, d = 0 on it): (x, z) = C + τ t + d n. The beam travels along b = cos θ n + sin θ t (θ the
// incidence), its transverse coordinate s = (x − C)·b⊥, b⊥ = cos θ t − sin θ n (b turned +90°), its pulse
// coordinate r = (x − C)·b. The patch P is the parallelogram 0 ≤ d ≤ 2 w + W, s_low ≤ s ≤ s_high: its left
// and right sides along the band, its bottom and top sides along the beam (which never runs into them).
struct ObliqueGeometry {
  WaveType wave = WaveType::p;
  double angle = 0.0;           // θ, rad (incidence)
  double tilt = 0.0;            // β, rad (the band's sides from vertical)
  Point direction, across;      // b, b⊥
  double wavelength = 0.0;      // λ, m
  double speed = 0.0;           // c of the incident wave, m/s
  Point normal, tangent;        // n, t
  double middle_x = 0.0, center_z = 0.0;  // x_m, z_c, m
  double pulse_center = 0.0;    // r_s: the pulse's centre at t = 0 is on r = r_s, m
  double plateau = 0.0;         // P, m
  double taper_width = 0.0;     // σ, m
  double taper_cut = 0.0;       // the profile is 0 beyond taper_cut σ
  double patch_bottom = 0.0, patch_top = 0.0;  // s_low, s_high: the transverse coordinates of P's bottom and top sides, m
  double mesh_xmax = 0.0;       // L, m (the box is [0, L] x [−H, 0], Stacey on every edge)
  double mesh_height = 0.0;     // H, m
  double narrow_dem_only = 0.0; // W_B: the narrow patch's DEM-only width (across the band), m
  double wide_dem_only = 0.0;   // W_A, m
  double line_offset = 0.0;     // D, m
  std::vector<double> line_tau; // the measuring line's points, τ (m) at d = −D, Δτ apart
  double line_spacing = 0.0;    // Δτ, m
  // Per line point, s: when the reflection starts and has passed it (SEM → DEM: the left band's; DEM → SEM: the
  // narrow patch's right band's).
  std::vector<double> into_dem_start, into_dem_end, out_of_dem_start, out_of_dem_end;
  double duration = 0.0;        // T, s
  std::vector<PlaneMode> modes; // the reflected plane waves

  [[nodiscard]] Point at(double tau, double depth) const {
    return Point{middle_x, center_z} + tau * tangent + depth * normal;
  }
  /// τ of the point at transverse coordinate s and depth d (s = τ cos θ − d sin θ).
  [[nodiscard]] double tau_of(double s, double depth) const {
    return (s + depth * std::sin(angle)) / std::cos(angle);
  }
  /// The point at transverse coordinate s and pulse coordinate r.
  [[nodiscard]] Point beam_point(double s, double r) const {
    return Point{middle_x, center_z} + s * across + r * direction;
  }
  /// The patch's vertices (counter-clockwise from the bottom-left) for a DEM-only width W; every side is an
  /// interface side (a buried patch).
  [[nodiscard]] std::vector<std::array<double, 2>> patch(double dem_only_width) const {
    const double width = 2.0 * kBandWidth + dem_only_width;
    std::vector<std::array<double, 2>> vertices;
    for (const auto& [depth, s] : {std::pair{0.0, patch_bottom}, std::pair{width, patch_bottom},
                                   std::pair{width, patch_top}, std::pair{0.0, patch_top}}) {
      const Point p = at(tau_of(s, depth), depth);
      vertices.push_back({p.x, p.z});
    }
    return vertices;
  }
  /// The beam's profile across its direction: 1 on the flat part, exp(−(s/σ)²) at s beyond it, 0 beyond the cut.
  [[nodiscard]] double beam_profile(double s) const {
    const double beyond = std::max({-0.5 * plateau - s, s - 0.5 * plateau, 0.0});
    return beyond > taper_cut * taper_width ? 0.0 : std::exp(-(beyond / taper_width) * (beyond / taper_width));
  }
  /// Time (s) at which the centre of the pulse reflected as `mode` by the line at depth `line_depth` reaches
  /// the point (τ, `observer_depth`), observer_depth < line_depth: the incident's phase on that line,
  /// (r − r_s)/c with r = τ sin θ + d cos θ, then the reflected plane wave's travel across, q (line_depth −
  /// observer_depth).
  [[nodiscard]] double arrival(const PlaneMode& mode, double tau, double observer_depth, double line_depth) const {
    return (tau * std::sin(angle) + line_depth * std::cos(angle) - pulse_center) / speed +
           mode.normal_slowness * (line_depth - observer_depth);
  }
};

std::vector<PlaneMode> reflected_modes(double angle, double speed, Point normal, Point tangent) {
  const double p = std::sin(angle) / speed;
  std::vector<PlaneMode> modes;
  for (const WaveType type : {WaveType::p, WaveType::s}) {
    const double c = speed_of(type);
    const double q2 = 1.0 / (c * c) - p * p;
    if (q2 <= 0.0) continue;  // evanescent: it carries no energy away
    PlaneMode m;
    m.type = type;
    m.speed = c;
    m.normal_slowness = std::sqrt(q2);
    m.direction = (c * p) * tangent + (-c * m.normal_slowness) * normal;
    m.polarisation = type == WaveType::p ? m.direction : Point{-m.direction.z, m.direction.x};
    m.normal_cosine = c * m.normal_slowness;
    modes.push_back(m);
  }
  return modes;
}

ObliqueGeometry make_geometry(WaveType wave, double angle_degrees, double wavelength, const Sizing& sizing) {
  ObliqueGeometry g;
  g.wave = wave;
  g.angle = angle_degrees * kPi / 180.0;
  g.tilt = sizing.band_tilt_degrees * kPi / 180.0;
  g.wavelength = wavelength;
  g.speed = speed_of(wave);
  const double lambda = wavelength, w = kBandWidth;
  const double sin_t = std::sin(g.angle), cos_t = std::cos(g.angle), tan_t = std::tan(g.angle);
  g.normal = {std::cos(g.tilt), -std::sin(g.tilt)};
  g.tangent = {std::sin(g.tilt), std::cos(g.tilt)};
  g.direction = cos_t * g.normal + sin_t * g.tangent;
  g.across = cos_t * g.tangent + (-sin_t) * g.normal;
  g.modes = reflected_modes(g.angle, g.speed, g.normal, g.tangent);
  g.plateau = sizing.plateau * lambda;
  g.taper_width = sizing.taper * lambda;
  g.taper_cut = sizing.taper_cut;
  g.line_offset = sizing.line_offset_m;
  // Elements straddling Γ1 keep the SEM (α1 = α_min) up to an element's diagonal into the DEM-only region: the
  // coupling reaches that deep.
  const double straddle = kElementSize * std::sqrt(2.0);
  const double pulse = kPulseHalfLength * lambda / g.speed;  // half-duration of the pulse at a point, s
  const double tail = sizing.dispersive_tail * lambda / g.speed;
  const double D = g.line_offset;
  g.narrow_dem_only = round_up(std::max(lambda, 3.0 * kElementSize), kLatticeSpacing);

  // First in coordinates relative to (x_m, z_c) = (0, 0). The pulse: its centre 2 λ behind Γ2 over the whole
  // beam (ψ(2 λ) ~ 1e-15), and every line point it crosses ahead of its front (the whole incident pulse crosses
  // the line after t = 0).
  const double support = 0.5 * g.plateau + g.taper_cut * g.taper_width;  // the beam's half-width (in s), m
  g.pulse_center = -support * tan_t - std::max(2.0 * lambda, D / cos_t + (kPulseHalfLength + 0.1) * lambda);
  // How far the beam's edges spread by diffraction (a Gaussian edge of width σ widens to σ (1 + (X λ / (π σ²))²)^½
  // over a distance X): X the farthest the beam travels, to the narrow patch's right band at the top of the beam,
  // and back to the line.
  auto spread_over = [&](double travel) {
    return g.taper_width * std::sqrt(1.0 + std::pow(travel * lambda / (kPi * g.taper_width * g.taper_width), 2.0));
  };
  const double travel = support * tan_t + (2.0 * w + g.narrow_dem_only) / cos_t - g.pulse_center;
  const double spread = spread_over(travel), spread_back = spread_over(2.0 * travel);
  // The measuring line spans where the incident beam crosses it and where the reflections land: a ray of mode m
  // leaving the line at depth d_l, at τ_s, crosses d = −D at τ_s + (d_l + D) tan θ_m. Sources: the beam's
  // width range on the left band (d from 0 to the elements straddling Γ1: SEM → DEM) and on the narrow
  // patch's right band (DEM → SEM).
  double tau_low = 1e300, tau_high = -1e300;
  auto tau_of = [&](double s, double depth) { return g.tau_of(s, depth); };
  for (const double s : {-support, support}) {
    tau_low = std::min(tau_low, tau_of(s, -D));
    tau_high = std::max(tau_high, tau_of(s, -D));
    for (const double line : {0.0, w + straddle, w + g.narrow_dem_only - straddle, 2.0 * w + g.narrow_dem_only}) {
      for (const PlaneMode& m : g.modes) {
        const double landing = tau_of(s, line) + (line + D) * m.tangent_of_angle();
        tau_low = std::min(tau_low, landing);
        tau_high = std::max(tau_high, landing);
      }
    }
  }
  g.line_spacing = lambda / 10.0;
  // ... and beyond, to where the reflected beam's spread edges have fallen to 1e-3 (1e-6 of its energy).
  const double line_margin =
      std::max(lambda, std::sqrt(std::log(1.0 / sizing.line_end_amplitude)) * spread_back / cos_t);
  tau_low -= line_margin;
  tau_high += line_margin;
  for (double tau = tau_low; tau <= tau_high + 1e-9; tau += g.line_spacing) g.line_tau.push_back(tau);
  // Windows at each line point: SEM → DEM until the left band's reflection (from its deepest line, the
  // straddling elements) has passed; DEM → SEM until the narrow patch's right band's (from its Γ2) has.
  for (const double tau : g.line_tau) {
    // (Plane-wave arrivals: at line points far upstream of the beam they may be < 0; no ray of the beam lands
    // there, and line_flux skips a window that ends before t = 0.)
    double into = -1e300, out = -1e300, into_start = 1e300, out_start = 1e300;
    for (const PlaneMode& m : g.modes) {
      into_start = std::min(into_start, g.arrival(m, tau, -D, 0.0) - pulse);
      into = std::max(into, g.arrival(m, tau, -D, w + straddle) + pulse + tail);
      out_start = std::min(out_start, g.arrival(m, tau, -D, w + g.narrow_dem_only - straddle) - pulse);
      out = std::max(out, g.arrival(m, tau, -D, 2.0 * w + g.narrow_dem_only) + pulse + tail);
    }
    g.into_dem_start.push_back(into_start);
    g.into_dem_end.push_back(into);
    g.out_of_dem_start.push_back(out_start);
    g.out_of_dem_end.push_back(out);
    g.duration = std::max(g.duration, std::max(into, out));
  }
  // The wide patch's right band must send nothing to a line point before its windows end: its first influence,
  // from the elements straddling its Γ1 at d = w + W_A − straddle, comes later (arrivals grow with the line's
  // depth at cos θ / c + q_m).
  double deepest = 0.0;
  for (std::size_t k = 0; k < g.line_tau.size(); ++k) {
    for (const PlaneMode& m : g.modes) {
      const double rate = cos_t / g.speed + m.normal_slowness;
      const double end = std::max(g.into_dem_end[k], g.out_of_dem_end[k]);
      deepest = std::max(deepest, (end + pulse - g.arrival(m, g.line_tau[k], -D, 0.0)) / rate);
    }
  }
  g.wide_dem_only = round_up(deepest - w + straddle, kLatticeSpacing);
  // The patch's top and bottom sides, where the beam must not reach: beyond its cut, and where its spread edges
  // have fallen to `corner_amplitude`; and above where the narrow patch's right band sends its reflections back
  // across Γ2 (so that they leave through the left band).
  const double corner_margin = std::max(support - 0.5 * g.plateau + 0.5 * lambda,
                                        spread * std::sqrt(std::log(1.0 / sizing.corner_amplitude)));
  g.patch_bottom = -0.5 * g.plateau - corner_margin;
  g.patch_top = 0.5 * g.plateau + corner_margin;
  for (const double s : {-support, support}) {
    for (const double line : {w + g.narrow_dem_only - straddle, 2.0 * w + g.narrow_dem_only}) {
      for (const PlaneMode& m : g.modes) {
        const double tau_on_gamma2 = tau_of(s, line) + line * m.tangent_of_angle();
        g.patch_top = std::max(g.patch_top, tau_on_gamma2 * cos_t + 2.0 * lambda);
      }
    }
  }
  // The box: Stacey edges a wavelength beyond the patch, the line and the initial pulse (its support, r_s ± 1.5 λ
  // across the whole beam). C = (0, 0) for now.
  std::vector<Point> inside = {g.at(g.line_tau.front(), -D), g.at(g.line_tau.back(), -D)};
  for (const auto& v : g.patch(g.wide_dem_only)) inside.push_back({v[0], v[1]});
  for (const double s : {-support, support}) {
    for (const double r : {g.pulse_center - 1.5 * lambda, g.pulse_center + 1.5 * lambda}) {
      inside.push_back(g.beam_point(s, r));
    }
  }
  double x_low = 1e300, x_high = -1e300, z_low = 1e300, z_high = -1e300;
  for (const Point& p : inside) {
    x_low = std::min(x_low, p.x - lambda);
    x_high = std::max(x_high, p.x + lambda);
    z_low = std::min(z_low, p.z - lambda);
    z_high = std::max(z_high, p.z + lambda);
  }
  // Shift to the box [0, L] x [−H, 0] with element-multiple sides; x_m 0.3 h off the element grid (Γ2 and Γ1 cut
  // the elements), or on it.
  const double shift_z = -round_up(z_high, kElementSize);
  const double shift_x = round_up(-x_low, kElementSize) + (sizing.band_on_element_edges ? 0.0 : 0.3 * kElementSize);
  if (sizing.band_on_element_edges) REQUIRE(sizing.band_tilt_degrees == 0.0);
  g.middle_x = shift_x;
  g.center_z = shift_z;
  g.mesh_height = round_up(-(z_low + shift_z), kElementSize);
  g.mesh_xmax = round_up(x_high + shift_x, kElementSize);
  return g;
}

}  // namespace

namespace {

// ---- the models ------------------------------------------------------------------------------------------------

std::string material_toml() {
  return "[material]\ndensity = " + number(kDensity) + "\nyoung_modulus = " + number(kYoungModulus) +
         "\npoisson_ratio = " + number(kPoissonRatio) + "\n";
}

cosim::sem::SemConfig sem_config(const ObliqueGeometry& g) {
  std::string text = material_toml();
  text += "[mesh]\nxmin = 0.0\nxmax = " + number(g.mesh_xmax) + "\nzmin = " + number(-g.mesh_height) +
          "\nzmax = 0.0\nelement_size = " + number(kElementSize) + "\ndegree = " + std::to_string(kDegree) +
          "\nabsorbing = [\"left\", \"right\", \"bottom\", \"top\"]\n[time]\nduration = " + number(g.duration) +
          "\ndt = \"auto\"\n";
  return cosim::sem::parse_sem_config(*cosim::ConfigDocument::parse_string(text, "plane_wave_oblique_sem.toml"));
}

// The Lamb Voronoi settings (configs/lamb_coupled_voronoi_small.toml): perturbed lattice 0.10, seed 2026,
// calibrated on a periodic 100 a sample to 3 %.
cosim::dem::SeedParameters voronoi_seed_parameters() {
  cosim::dem::SeedParameters seeds;
  seeds.process = cosim::dem::SeedProcess::perturbed_lattice;
  seeds.spacing = kLatticeSpacing;
  seeds.perturbation = 0.10;
  seeds.seed = 2026;
  return seeds;
}
constexpr double kCalibrationSampleSize = 100.0;  // spacings
constexpr double kCalibrationTolerance = 0.03;

// The calibrated link law, measured once per process (~4 s); each DEM then only verifies it (mode "given").
const cosim::dem::VoronoiLinkParameters& calibrated_voronoi_links() {
  static const cosim::dem::VoronoiLinkParameters links = [] {
    const cosim::dem::CalibrationResult result = cosim::dem::calibrate_voronoi(
        voronoi_seed_parameters(), kCalibrationSampleSize, material(), kCalibrationTolerance);
    REQUIRE(result.success);
    return result.links;
  }();
  return links;
}

std::vector<cosim::dem::Vec2> to_dem(const std::vector<std::array<double, 2>>& vertices) {
  std::vector<cosim::dem::Vec2> out;
  for (const auto& v : vertices) out.push_back({v[0], v[1]});
  return out;
}

// Seeds of the two patches. The wide patch's are make_seeds' (what a Voronoi DEM builds itself: a boundary row
// every ≈ a along each side, the perturbed lattice inside); the narrow patch takes the same seeds where it
// overlaps the wide one, except within a/2 of its own right side, which gets its boundary row like any side.
// The two packings are then the same but within a/2 of the narrow patch's right Γ2 (inside its band).
struct PatchSeeds {
  std::vector<cosim::dem::Vec2> wide, narrow;
};
PatchSeeds voronoi_seeds(const ObliqueGeometry& g) {
  PatchSeeds seeds;
  const cosim::dem::ConvexRegion wide(to_dem(g.patch(g.wide_dem_only)));
  const std::vector<cosim::dem::Vec2> narrow_vertices = to_dem(g.patch(g.narrow_dem_only));
  const cosim::dem::ConvexRegion narrow(narrow_vertices);
  seeds.wide = cosim::dem::make_seeds(wide, voronoi_seed_parameters());
  const cosim::dem::Vec2 bottom = narrow_vertices[1], top = narrow_vertices[2];
  const double right_offset = g.normal.x * bottom.x + g.normal.z * bottom.z;  // n·x on the right side
  for (const cosim::dem::Vec2& s : seeds.wide) {
    if (narrow.contains(s, 1e-9 * kLatticeSpacing) &&
        right_offset - (g.normal.x * s.x + g.normal.z * s.z) >= 0.5 * kLatticeSpacing) {
      seeds.narrow.push_back(s);
    }
  }
  const double length = std::hypot(top.x - bottom.x, top.z - bottom.z);
  const long n_segments = std::max(1L, std::lround(length / kLatticeSpacing));
  for (long k = 0; k <= n_segments; ++k) {
    const double t = static_cast<double>(k) / static_cast<double>(n_segments);
    seeds.narrow.push_back({bottom.x + t * (top.x - bottom.x), bottom.z + t * (top.z - bottom.z)});
  }
  return seeds;
}

cosim::dem::DemConfig dem_config(const ObliqueGeometry& g, PackingKind packing, double dem_only_width,
                                 const std::vector<cosim::dem::Vec2>& voronoi_seeds) {
  std::string text = material_toml();
  if (packing == PackingKind::lattice) {
    // A particle at the patch's top-left vertex (the same for every DEM-only width), rows horizontal: both
    // patches hold the same lattice.
    const auto top_left = g.patch(0.0)[3];
    text += "[packing]\ntype = \"triangular_lattice\"\nspacing = " + number(kLatticeSpacing) + "\norigin = [" +
            number(top_left[0]) + ", " + number(top_left[1]) + "]\n";
  } else {
    text += "[packing]\ntype = \"voronoi\"\nspacing = " + number(kLatticeSpacing) +
            "\nseeding = \"perturbed_lattice\"\nperturbation = 0.10\nseed = 2026\n"
            "[packing.calibration]\nmode = \"given\"\nnormal_modulus_factor = " +
            number(calibrated_voronoi_links().normal_modulus / (4.0 * material().mu)) +
            "\nshear_ratio = " + number(calibrated_voronoi_links().shear_ratio) + "\ntolerance = " +
            number(kCalibrationTolerance) + "\nsample_size = " + number(kCalibrationSampleSize) + "\n";
  }
  text += "[packing.region]\ntype = \"polygon\"\n";
  for (const auto& v : g.patch(dem_only_width)) {
    text += "[[packing.region.vertices]]\nx = " + number(v[0]) + "\nz = " + number(v[1]) + "\n";
  }
  text += "[time]\nduration = " + number(g.duration) + "\ndt = \"auto\"\n";
  cosim::dem::DemConfig config =
      cosim::dem::parse_dem_config(*cosim::ConfigDocument::parse_string(text, "plane_wave_oblique_dem.toml"));
  config.packing.given_seeds = voronoi_seeds;  // empty for the lattice
  return config;
}

// The Lamb configurations' coupling: w = 60 m, the linear ramp (α_min = 0.05), multipliers over the band.
cosim::PartitionOfUnity overlap(const ObliqueGeometry& g, double dem_only_width) {
  cosim::PartitionOfUnity pu = cosim::PartitionOfUnity::polygon(g.patch(dem_only_width));
  pu.overlap_width = kBandWidth;
  pu.profile = cosim::WeightProfile::linear_ramp;
  pu.minimum = 0.05;
  pu.multipliers = cosim::MultiplierPlacement::band;
  return pu;
}

// The initial state: the beam travelling along b, u = A B(s) ψ(r − r_s) e, v = −c A B(s) ψ'(r − r_s) e (e = b for
// P, b⊥ for S; B the beam's profile) at the points (x, z).
void beam_state(const ObliqueGeometry& g, const std::vector<double>& x, const std::vector<double>& z,
                std::vector<double>& displacement, std::vector<double>& velocity) {
  const Point e = g.wave == WaveType::p ? g.direction : g.across;
  displacement.assign(2 * x.size(), 0.0);
  velocity.assign(2 * x.size(), 0.0);
  for (std::size_t point = 0; point < x.size(); ++point) {
    const Point relative{x[point] - g.middle_x, z[point] - g.center_z};
    const double profile = g.beam_profile(dot(relative, g.across));
    if (profile == 0.0) continue;
    const double xi = dot(relative, g.direction) - g.pulse_center;
    const double u = kAmplitude * profile * ricker(xi, g.wavelength);
    const double v = -g.speed * kAmplitude * profile * ricker_derivative(xi, g.wavelength);
    displacement[2 * point] = u * e.x;
    displacement[2 * point + 1] = u * e.z;
    velocity[2 * point] = v * e.x;
    velocity[2 * point + 1] = v * e.z;
  }
}

// ---- the measuring line ----------------------------------------------------------------------------------------

// The SEM field on the measuring line: at each point the traction on the band-parallel line, σ n (Pa), and
// the velocity (m/s), from the element's basis (its values and gradients at the point). The line lies where
// α1 = 1, so σ = λ tr(ε) I + 2 μ ε with the material's λ, μ.
class LineProbe {
 public:
  LineProbe(const cosim::sem::SpectralMesh& mesh, const std::vector<Point>& points, Point normal,
            const cosim::Material& medium)
      : normal_(normal), lambda_(medium.lambda), mu_(medium.mu) {
    const int np = mesh.points_per_side();
    std::vector<double> lx(np), lz(np), dx(np), dz(np);
    for (const Point& p : points) {
      const cosim::sem::SpectralMesh::Location loc = mesh.locate(p.x, p.z);
      cosim::sem::lagrange_values(mesh.basis().nodes, loc.xi, lx.data());
      cosim::sem::lagrange_values(mesh.basis().nodes, loc.eta, lz.data());
      cosim::sem::lagrange_derivatives(mesh.basis().nodes, loc.xi, dx.data());
      cosim::sem::lagrange_derivatives(mesh.basis().nodes, loc.eta, dz.data());
      const cosim::sem::MapPoint map = mesh.quad_mesh().map(loc.element, loc.xi, loc.eta);
      const double jac = map.jacobian();
      const double xi_x = map.z_eta / jac, xi_z = -map.x_eta / jac, eta_x = -map.z_xi / jac, eta_z = map.x_xi / jac;
      std::vector<Weight> weights;
      for (int j = 0; j < np; ++j) {
        for (int i = 0; i < np; ++i) {
          const double d_xi = dx[i] * lz[j], d_eta = lx[i] * dz[j];
          weights.push_back({mesh.global_index(loc.element, i, j), lx[i] * lz[j], d_xi * xi_x + d_eta * eta_x,
                             d_xi * xi_z + d_eta * eta_z});
        }
      }
      weights_.push_back(std::move(weights));
    }
  }
  [[nodiscard]] std::size_t n_points() const { return weights_.size(); }
  /// Appends (t_x, t_z, v_x, v_z) of every point to `out`.
  void sample(const std::vector<double>& u, const std::vector<double>& v, std::vector<float>& out) const {
    for (const std::vector<Weight>& weights : weights_) {
      double ux_x = 0.0, ux_z = 0.0, uz_x = 0.0, uz_z = 0.0, vx = 0.0, vz = 0.0;
      for (const Weight& w : weights) {
        const auto g = static_cast<std::size_t>(w.point);
        ux_x += w.d_dx * u[2 * g];
        ux_z += w.d_dz * u[2 * g];
        uz_x += w.d_dx * u[2 * g + 1];
        uz_z += w.d_dz * u[2 * g + 1];
        vx += w.value * v[2 * g];
        vz += w.value * v[2 * g + 1];
      }
      const double trace = lambda_ * (ux_x + uz_z);
      const double sxx = trace + 2.0 * mu_ * ux_x, szz = trace + 2.0 * mu_ * uz_z, sxz = mu_ * (ux_z + uz_x);
      out.push_back(static_cast<float>(sxx * normal_.x + sxz * normal_.z));
      out.push_back(static_cast<float>(sxz * normal_.x + szz * normal_.z));
      out.push_back(static_cast<float>(vx));
      out.push_back(static_cast<float>(vz));
    }
  }

 private:
  struct Weight {
    int point = 0;
    double value = 0.0, d_dx = 0.0, d_dz = 0.0;  // φ, ∂φ/∂x, ∂φ/∂z (1/m) at the probe point
  };
  std::vector<std::vector<Weight>> weights_;
  Point normal_;
  double lambda_ = 0.0, mu_ = 0.0;
};

// What the line saw, one sample per time level from t = 0: [level][point][t_x, t_z, v_x, v_z] (float: the
// flux needs ~6 digits, and the 40-particles-per-wavelength table runs hold ~10⁸ samples).
struct LineRecord {
  std::size_t n_points = 0;
  std::vector<float> samples;
  [[nodiscard]] std::size_t n_levels() const { return samples.size() / (4 * n_points); }
  [[nodiscard]] const float* at(std::size_t level, std::size_t point) const {
    return samples.data() + 4 * (level * n_points + point);
  }
};

std::vector<Point> line_points(const ObliqueGeometry& g) {
  std::vector<Point> points;
  for (const double tau : g.line_tau) points.push_back(g.at(tau, -g.line_offset));
  return points;
}

// The SEM side of the coupled run: the SEM model started from the beam (what SemParticipant does otherwise,
// without its source bookkeeping); records the measuring line every step.
class BeamSem final : public cosim::testing::InitialWaveSem {
 public:
  BeamSem(const cosim::sem::SemConfig& config, const cosim::PartitionOfUnity& pu, const ObliqueGeometry& geometry)
      : InitialWaveSem(config, pu), geometry_(geometry) {}

  [[nodiscard]] const LineRecord& record() const { return record_; }

 private:
  void start(cosim::sem::SemModel& model, double time_step) override {
    std::vector<double> u, v;
    beam_state(geometry_, model.mesh().x(), model.mesh().z(), u, v);
    model.set_state(u, v);
    probe_ = std::make_unique<LineProbe>(model.mesh(), line_points(geometry_), geometry_.normal, material());
    record_.n_points = probe_->n_points();
    record_.samples.clear();
    record_.samples.reserve(4 * probe_->n_points() * static_cast<std::size_t>(geometry_.duration / time_step + 2));
  }
  void sample(const cosim::sem::SemModel& model) override {
    probe_->sample(model.integrator().displacement(), model.integrator().velocity(), record_.samples);
  }

  ObliqueGeometry geometry_;
  std::unique_ptr<LineProbe> probe_;
  LineRecord record_;
};

struct CoupledRun {
  LineRecord line;
  double time_step = 0.0;  // s
  std::int64_t n_steps = 0;
  double max_drift = 0.0;  // m
  std::size_t n_particles = 0, n_tied = 0;
  double wall_seconds = 0.0;
};

// The coupler, the SEM and the DEM in three threads over the in-process transport (as test_coupling_loop.cpp),
// the patch of DEM-only width `dem_only_width`, at `time_step` (s) or the coupler's choice.
CoupledRun run_coupled(const ObliqueGeometry& g, PackingKind packing, double dem_only_width,
                       const std::vector<cosim::dem::Vec2>& seeds, std::optional<double> time_step) {
  const auto start = std::chrono::steady_clock::now();
  static std::atomic<int> run_counter{0};
  const std::string url = "inproc-hub://plane-wave-oblique-" + std::to_string(run_counter++);
  const std::string hash = cosim::protocol::configuration_hash("test_plane_wave_oblique");
  const cosim::PartitionOfUnity pu = overlap(g, dem_only_width);
  cosim::coupler::CouplerSettings settings;
  settings.point_owner = "dem";
  settings.point_receiver = "sem";
  settings.config_hash = hash;
  settings.duration = g.duration;
  settings.time_step = time_step;
  settings.safety_factor = kSafetyFactor;
  settings.energy_every = 50;
  settings.setup_timeout = std::chrono::milliseconds(600000);
  settings.step_timeout = std::chrono::milliseconds(120000);
  settings.progress_interval = 1e9;

  BeamSem sem(sem_config(g), pu, g);
  cosim::dem::DemParticipant dem(dem_config(g, packing, dem_only_width, seeds), pu);
  const std::chrono::milliseconds setup_timeout(600000), step_timeout(120000);
  const cosim::coupler::CouplerResult result = cosim::testing::run_in_process(
      url, settings,
      {{sem, cosim::testing::participant_options("sem", hash, setup_timeout, step_timeout)},
       {dem, cosim::testing::participant_options("dem", hash, setup_timeout, step_timeout)}});
  CoupledRun run;
  run.time_step = result.time_step;
  run.n_steps = result.n_steps;
  run.max_drift = result.max_drift;
  run.line = sem.record();
  run.n_particles = dem.model().packing().n_particles();
  run.n_tied = dem.interface_particles().size();
  run.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return run;
}

struct MonolithicRun {
  LineRecord line;
  double initial_energy = 0.0;  // J/m: the beam's
};

// The same SEM mesh without the DEM (no hole, α1 = 1), the same dt and initial state, n_steps steps.
MonolithicRun run_monolithic(const ObliqueGeometry& g, double time_step, std::int64_t n_steps) {
  cosim::sem::SemModel model(sem_config(g));
  model.set_time_step(time_step);
  std::vector<double> u, v;
  beam_state(g, model.mesh().x(), model.mesh().z(), u, v);
  model.set_state(u, v);
  const LineProbe probe(model.mesh(), line_points(g), g.normal, material());
  MonolithicRun run;
  run.initial_energy = model.energy().total_mechanical();
  run.line.n_points = probe.n_points();
  probe.sample(model.integrator().displacement(), model.integrator().velocity(), run.line.samples);
  for (std::int64_t k = 0; k < n_steps; ++k) {
    model.step();
    probe.sample(model.integrator().displacement(), model.integrator().velocity(), run.line.samples);
  }
  return run;
}

}  // namespace

namespace {

// ---- the measure -----------------------------------------------------------------------------------------------

// Wavelengths (in lattice spacings, of the incident wave) at which the reflection |R(f)|², f = c / (n a), is read.
const std::vector<double> kSpectralParticlesPerWavelength = {5.0, 7.0, 10.0, 14.0, 20.0, 28.0, 40.0};

// The energy that crossed the measuring line (J per metre of thickness), of the field a − b (b may be null), in
// the direction −n (away from the band: `away` true) or +n, each point over its window [0, end]: Σ_p Δτ
// Σ_k ±(t·v) dt, t = σ n the traction of that field on the line; per frequency, the same with t·v replaced by
// Re(t̂ · conj(v̂)), t̂(f) = Σ_k t_k exp(−2πi f k dt) dt over the window (its energy spectral density, up to a
// factor common to every flux measured this way). `late`: the fraction of the broadband flux in the last tenth
// of each point's window [start, end].
struct LineFlux {
  double broadband = 0.0;
  std::vector<double> spectral;  // at kSpectralParticlesPerWavelength
  double late = 0.0;
};

LineFlux line_flux(const ObliqueGeometry& g, const LineRecord& a, const LineRecord* b, bool away,
                   const std::vector<double>& window_start, const std::vector<double>& window_end, double dt) {
  const double sign = away ? 1.0 : -1.0;
  const std::size_t n_levels = b ? std::min(a.n_levels(), b->n_levels()) : a.n_levels();
  std::vector<double> frequencies;
  for (const double n : kSpectralParticlesPerWavelength) frequencies.push_back(g.speed / (n * kLatticeSpacing));
  std::vector<double> cosines(frequencies.size() * n_levels), sines(frequencies.size() * n_levels);
  for (std::size_t j = 0; j < frequencies.size(); ++j) {
    for (std::size_t k = 0; k < n_levels; ++k) {
      const double phase = 2.0 * kPi * frequencies[j] * static_cast<double>(k) * dt;
      cosines[j * n_levels + k] = std::cos(phase);
      sines[j * n_levels + k] = -std::sin(phase);
    }
  }
  LineFlux flux;
  flux.spectral.assign(frequencies.size(), 0.0);
  double late = 0.0;
  for (std::size_t p = 0; p < a.n_points; ++p) {
    if (window_end[p] <= 0.0) continue;
    const auto last = std::min(n_levels - 1, static_cast<std::size_t>(window_end[p] / dt));
    const double late_from = window_end[p] - 0.1 * (window_end[p] - window_start[p]);
    std::vector<std::complex<double>> spectrum(4 * frequencies.size(), 0.0);
    for (std::size_t k = 0; k <= last; ++k) {
      double field[4];
      const float* sa = a.at(k, p);
      for (int c = 0; c < 4; ++c) field[c] = static_cast<double>(sa[c]) - (b ? static_cast<double>(b->at(k, p)[c]) : 0.0);
      const double power = sign * (field[0] * field[2] + field[1] * field[3]) * dt * g.line_spacing;
      flux.broadband += power;
      if (static_cast<double>(k) * dt >= late_from) late += power;
      for (std::size_t j = 0; j < frequencies.size(); ++j) {
        const std::complex<double> twiddle(cosines[j * n_levels + k] * dt, sines[j * n_levels + k] * dt);
        for (int c = 0; c < 4; ++c) spectrum[4 * j + static_cast<std::size_t>(c)] += field[c] * twiddle;
      }
    }
    for (std::size_t j = 0; j < frequencies.size(); ++j) {
      const std::complex<double>* s = &spectrum[4 * j];
      flux.spectral[j] += sign * std::real(s[0] * std::conj(s[2]) + s[1] * std::conj(s[3])) * g.line_spacing;
    }
  }
  flux.late = late / flux.broadband;
  return flux;
}

// The reflection of one crossing: reflected / incident energy, broadband and per frequency (NaN where the
// incident carries < 1e-3 of its peak spectral density).
struct Reflection {
  double ratio = 0.0;
  std::vector<double> spectral;
  double late = 0.0;
  double reflected = 0.0, incident = 0.0;  // J/m
};

Reflection ratio_of(const LineFlux& reflected, const LineFlux& incident, const LineFlux* lost) {
  Reflection r;
  r.reflected = reflected.broadband;
  r.incident = incident.broadband - (lost ? lost->broadband : 0.0);
  r.ratio = r.reflected / r.incident;
  r.late = reflected.late;
  const double peak = *std::max_element(incident.spectral.begin(), incident.spectral.end());
  for (std::size_t j = 0; j < incident.spectral.size(); ++j) {
    const double in = incident.spectral[j] - (lost ? lost->spectral[j] : 0.0);
    r.spectral.push_back(incident.spectral[j] < 1e-3 * peak ? std::nan("") : reflected.spectral[j] / in);
  }
  return r;
}

double spectral_at(const Reflection& r, double particles_per_wavelength) {
  const auto it = std::find(kSpectralParticlesPerWavelength.begin(), kSpectralParticlesPerWavelength.end(),
                            particles_per_wavelength);
  return r.spectral[static_cast<std::size_t>(it - kSpectralParticlesPerWavelength.begin())];
}

struct CaseResult {
  ObliqueGeometry g;
  Reflection into_dem, out_of_dem;  // SEM → DEM (the wide patch's left band), DEM → SEM (the narrow's right band)
  double initial_energy = 0.0;      // J/m, the beam's
  // The reference is the beam: the worst, over three line points across its flat part (s = −P/4, 0, P/4), of
  // the relative error of the incident flux's centroid in time (over predicted ± 1.5 λ / c) against the plane
  // wave's arrival (r − r_s)/c
  // (signed, > 0: late).
  double arrival_error = 0.0;
  CoupledRun wide, narrow;
  double wall_seconds = 0.0;
};

CaseResult run_case(WaveType wave, double angle_degrees, double wavelength, PackingKind packing, const Sizing& sizing) {
  const auto start = std::chrono::steady_clock::now();
  CaseResult c;
  c.g = make_geometry(wave, angle_degrees, wavelength, sizing);
  const ObliqueGeometry& g = c.g;
  PatchSeeds seeds;
  if (packing == PackingKind::voronoi) seeds = voronoi_seeds(g);
  c.wide = run_coupled(g, packing, g.wide_dem_only, seeds.wide, std::nullopt);
  const double dt = c.wide.time_step;
  const MonolithicRun reference = run_monolithic(g, dt, c.wide.n_steps);
  c.narrow = run_coupled(g, packing, g.narrow_dem_only, seeds.narrow, dt);
  REQUIRE(c.narrow.n_steps == c.wide.n_steps);
  c.initial_energy = reference.initial_energy;
  const LineFlux incident = line_flux(g, reference.line, nullptr, false, g.into_dem_start, g.into_dem_end, dt);
  const LineFlux into = line_flux(g, c.wide.line, &reference.line, true, g.into_dem_start, g.into_dem_end, dt);
  const LineFlux out = line_flux(g, c.narrow.line, &c.wide.line, true, g.out_of_dem_start, g.out_of_dem_end, dt);
  c.into_dem = ratio_of(into, incident, nullptr);
  c.out_of_dem = ratio_of(out, incident, &into);
  for (const double s : {-0.25 * g.plateau, 0.0, 0.25 * g.plateau}) {
    const double tau = g.tau_of(s, -g.line_offset);
    const auto nearest = static_cast<std::size_t>(std::lround((tau - g.line_tau.front()) / g.line_spacing));
    const double tau_p = g.line_tau[nearest];
    const double predicted =
        (tau_p * std::sin(g.angle) - g.line_offset * std::cos(g.angle) - g.pulse_center) / g.speed;
    // Over the incident pulse's passage, predicted ± 1.5 λ / c (not the SEM's own dispersive tail after it).
    double weighted = 0.0, total = 0.0;
    const double half = 1.5 * g.wavelength / g.speed;
    const auto first = static_cast<std::size_t>(std::max(0.0, (predicted - half) / dt));
    const auto last = std::min(reference.line.n_levels() - 1, static_cast<std::size_t>((predicted + half) / dt));
    for (std::size_t k = first; k <= last; ++k) {
      const float* f = reference.line.at(k, nearest);
      const double power = -(static_cast<double>(f[0]) * f[2] + static_cast<double>(f[1]) * f[3]);
      weighted += power * static_cast<double>(k) * dt;
      total += power;
    }
    const double error = weighted / total / predicted - 1.0;  // > 0: late
    if (std::abs(error) > std::abs(c.arrival_error)) c.arrival_error = error;
  }
  c.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return c;
}

void print_reflection(const char* what, const Reflection& r) {
  std::printf("  %s: reflected / incident energy %.3e (%.4f %%; %.3e of %.3e J/m; last tenth of the windows %.1e)\n"
              "    |R|^2:", what, r.ratio, 100.0 * r.ratio, r.reflected, r.incident, r.late);
  for (std::size_t i = 0; i < kSpectralParticlesPerWavelength.size(); ++i) {
    std::printf(" %g: %.3e;", kSpectralParticlesPerWavelength[i], r.spectral[i]);
  }
  std::printf("\n");
}

void print_case(PackingKind packing, const CaseResult& c) {
  const ObliqueGeometry& g = c.g;
  std::printf("%s %s %.0f deg, lambda %g m (%g particles): box %g x %g m, patch s [%g, %g] m, W_A %g / W_B %g m, "
              "line %zu points, T %.4f s, %lld steps of %.4g s; wide %zu particles (%zu tied, %.1f s), narrow %zu "
              "(%zu, %.1f s); drift %.1e / %.1e m; %.1f s\n",
              name_of(packing), name_of(g.wave), g.angle * 180.0 / kPi, g.wavelength, g.wavelength / kLatticeSpacing,
              g.mesh_xmax, g.mesh_height, g.patch_bottom, g.patch_top, g.wide_dem_only, g.narrow_dem_only,
              g.line_tau.size(), g.duration, static_cast<long long>(c.wide.n_steps), c.wide.time_step,
              c.wide.n_particles, c.wide.n_tied, c.wide.wall_seconds, c.narrow.n_particles, c.narrow.n_tied,
              c.narrow.wall_seconds, c.wide.max_drift, c.narrow.max_drift, c.wall_seconds);
  std::printf("  beam: flat over s in [%g, %g] m, taper %g m (cut at %g); incident energy through the line %.4e J/m, the beam's "
              "%.4e J/m (ratio %.4f)\n",
              -0.5 * g.plateau, 0.5 * g.plateau, g.taper_width, g.taper_cut, c.into_dem.incident,
              c.initial_energy, c.into_dem.incident / c.initial_energy);
  std::printf("  reference: the incident flux's centroid arrives %+.2e (relative, worst of three points on the beam's "
              "flat part) from the plane wave's time\n", c.arrival_error);
  print_reflection("SEM -> DEM", c.into_dem);
  print_reflection("DEM -> SEM", c.out_of_dem);
  std::fflush(stdout);
}

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

}  // namespace

namespace {

// ---- a case whose answer is known: a welded interface between two media ------------------------------------

struct Medium {
  double density = 0.0, lambda = 0.0, mu = 0.0;  // kg/m³, Pa
  [[nodiscard]] double speed(WaveType type) const {
    return std::sqrt((type == WaveType::p ? lambda + 2.0 * mu : mu) / density);
  }
};
Medium medium_of(const cosim::Material& m) { return {m.density, m.lambda, m.mu}; }

// Fractions of the normal energy flux of an incident plane wave (type `incident`, tangential slowness p, s/m)
// that a welded interface from medium `from` to medium `to` reflects and transmits as P and S waves (Zoeppritz:
// continuity of displacement and traction; a wave whose normal slowness is imaginary is evanescent and carries
// none). In band coordinates (τ along the interface, d across it, the incident travelling towards +d) a plane
// wave u = A e exp(iω(p τ + s q d − t)), s = ±1 its direction across, has polarisation e = c (p, s q) (P) or
// c (s q, −p) (S) and traction on the interface iω [λ (e·k) n + μ (e k_d + k e_d)], k = (p, s q); its energy
// flux across is ½ ρ ω² |A|² c² q.
struct InterfaceEnergies {
  double reflected_p = 0.0, reflected_s = 0.0, transmitted_p = 0.0, transmitted_s = 0.0;
  [[nodiscard]] double reflected() const { return reflected_p + reflected_s; }
  [[nodiscard]] double total() const { return reflected_p + reflected_s + transmitted_p + transmitted_s; }
};

InterfaceEnergies welded_interface(const Medium& from, const Medium& to, WaveType incident, double p) {
  using Complex = std::complex<double>;
  struct Wave {
    const Medium* medium;
    WaveType type;
    double direction;  // s = +1 towards +d, −1 away
    Complex q;
    std::array<Complex, 4> column;  // (e_τ, e_d, t_τ, t_d) per unit amplitude (traction without the factor iω)
  };
  auto make = [p](const Medium& m, WaveType type, double direction) {
    Wave wave{&m, type, direction, 0.0, {}};
    const double c = m.speed(type);
    const double q2 = 1.0 / (c * c) - p * p;
    wave.q = q2 >= 0.0 ? Complex(std::sqrt(q2), 0.0) : Complex(0.0, std::sqrt(-q2));  // decays away from d = 0
    const Complex kd = direction * wave.q;
    const Complex e_tau = type == WaveType::p ? c * p : c * kd;
    const Complex e_d = type == WaveType::p ? c * kd : Complex(-c * p);
    const Complex divergence = e_tau * p + e_d * kd;
    wave.column = {e_tau, e_d, m.mu * (e_tau * kd + p * e_d), m.lambda * divergence + 2.0 * m.mu * e_d * kd};
    return wave;
  };
  const Wave in = make(from, incident, 1.0);
  const std::array<Wave, 4> out = {make(from, WaveType::p, -1.0), make(from, WaveType::s, -1.0),
                                   make(to, WaveType::p, 1.0), make(to, WaveType::s, 1.0)};
  // Σ (incident + reflected) = Σ transmitted for the four components: M a = b, columns +reflected, −transmitted.
  std::array<std::array<Complex, 5>, 4> m{};
  for (int r = 0; r < 4; ++r) {
    for (int j = 0; j < 4; ++j) m[r][j] = (j < 2 ? 1.0 : -1.0) * out[j].column[r];
    m[r][4] = -in.column[r];
  }
  for (int col = 0; col < 4; ++col) {  // Gaussian elimination with partial pivoting
    int pivot = col;
    for (int r = col + 1; r < 4; ++r) {
      if (std::abs(m[r][col]) > std::abs(m[pivot][col])) pivot = r;
    }
    std::swap(m[col], m[pivot]);
    for (int r = 0; r < 4; ++r) {
      if (r == col) continue;
      const Complex factor = m[r][col] / m[col][col];
      for (int k = col; k < 5; ++k) m[r][k] -= factor * m[col][k];
    }
  }
  auto flux = [](const Wave& wave, Complex amplitude) {
    if (wave.q.imag() != 0.0) return 0.0;
    const double c = wave.medium->speed(wave.type);
    return wave.medium->density * c * c * wave.q.real() * std::norm(amplitude);
  };
  const double incoming = flux(in, 1.0);
  std::array<double, 4> e{};
  for (int j = 0; j < 4; ++j) e[j] = flux(out[j], m[j][4] / m[j][j]) / incoming;
  return {e[0], e[1], e[2], e[3]};
}

}  // namespace

namespace {

// A structured mesh of parallelograms whose columns are tilted θ: vertex (i, j) at (x0 + i h + (z_j − z_c) tan θ,
// z_j), z_j = zmin + j h; the box's edges tagged left, right, bottom, top.
cosim::sem::QuadMesh sheared_mesh(double x0, int n_x, double zmin, int n_z, double tan_t, double z_c) {
  cosim::sem::QuadMesh mesh;
  for (int j = 0; j <= n_z; ++j) {
    const double z = zmin + j * kElementSize;
    for (int i = 0; i <= n_x; ++i) mesh.vertices.push_back({x0 + i * kElementSize + (z - z_c) * tan_t, z});
  }
  auto vertex = [n_x](int i, int j) { return j * (n_x + 1) + i; };
  for (int j = 0; j < n_z; ++j) {
    for (int i = 0; i < n_x; ++i) {
      const int e = static_cast<int>(mesh.elements.size());
      mesh.elements.push_back({vertex(i, j), vertex(i + 1, j), vertex(i + 1, j + 1), vertex(i, j + 1)});
      if (j == 0) mesh.boundary_edges.push_back({e, 0, cosim::sem::BoundaryTag::bottom});
      if (i == n_x - 1) mesh.boundary_edges.push_back({e, 1, cosim::sem::BoundaryTag::right});
      if (j == n_z - 1) mesh.boundary_edges.push_back({e, 2, cosim::sem::BoundaryTag::top});
      if (i == 0) mesh.boundary_edges.push_back({e, 3, cosim::sem::BoundaryTag::left});
    }
  }
  return mesh;
}

// The monolithic SEM on a mesh whose columns are tilted like the band, with the medium `lower` (or the
// reference medium again, `with_contrast` false) beyond the left side's line d = 0: a welded interface exactly on
// element edges, where the band's Γ2 would be. The same beam, the same measuring line; Stacey on every edge.
struct WeldedRun {
  LineRecord line;
  double time_step = 0.0;
  std::int64_t n_steps = 0;
};
WeldedRun run_welded(const ObliqueGeometry& g, const cosim::Material& lower, bool with_contrast,
                     std::optional<double> time_step) {
  const double tan_t = std::tan(g.tilt), lambda = g.wavelength;
  const double support = 0.5 * g.plateau + g.taper_cut * g.taper_width;
  // Columns: the pulse and the line inside; the interface on column line i_k; beyond it as far as the wide
  // patch's right side (whose influence the windows exclude), and a wavelength. A column's x at z is
  // x0 + i h + (z − z_c) tan β: the points needed, by that sheared coordinate.
  auto sheared = [&](Point p) { return p.x - (p.z - g.center_z) * tan_t; };
  double x0_needed = std::min(sheared(g.at(g.line_tau.front(), -g.line_offset)),
                              sheared(g.at(g.line_tau.back(), -g.line_offset)));
  for (const double s : {-support, support}) {
    x0_needed = std::min(x0_needed, sheared(g.beam_point(s, g.pulse_center - 1.5 * lambda)));
  }
  x0_needed -= lambda;
  const int i_k = static_cast<int>(std::ceil((g.middle_x - x0_needed) / kElementSize));
  const double x0 = g.middle_x - i_k * kElementSize;
  const int n_x = i_k + static_cast<int>(std::ceil(((2.0 * kBandWidth + g.wide_dem_only) / std::cos(g.tilt) + lambda) /
                                                   kElementSize));
  const int n_z = static_cast<int>(std::lround(g.mesh_height / kElementSize));
  const cosim::sem::SpectralMesh mesh(sheared_mesh(x0, n_x, -g.mesh_height, n_z, tan_t, g.center_z), kDegree);
  std::vector<cosim::Material> materials;
  for (int e = 0; e < mesh.n_elements(); ++e) {
    materials.push_back(with_contrast && e % n_x >= i_k ? lower : material());
  }
  cosim::sem::OperatorOptions options;
  options.absorbing = {cosim::sem::BoundaryTag::left, cosim::sem::BoundaryTag::right, cosim::sem::BoundaryTag::bottom,
                       cosim::sem::BoundaryTag::top};
  const cosim::sem::ElasticOperator op(mesh, materials, options);
  WeldedRun run;
  run.time_step = time_step ? *time_step : kSafetyFactor * 2.0 / std::sqrt(op.max_eigenvalue_estimate());
  run.n_steps = static_cast<std::int64_t>(std::ceil(g.duration / run.time_step - 1e-9));
  cosim::CentralDifference state(static_cast<std::size_t>(op.n_dofs()), run.time_step);
  beam_state(g, mesh.x(), mesh.z(), state.displacement(), state.velocity());
  const std::vector<double>& inverse_mass = op.inverse_mass();
  const std::vector<double>& damping = op.absorbing_damping();
  std::vector<double> ku(static_cast<std::size_t>(op.n_dofs()));
  // a = M⁻¹(−K u) with the Stacey damping implicit in v⁺ on its dofs, (M + dt/2 C) a = −K u − C v* (as SemModel).
  auto acceleration = [&](bool initial) {
    op.apply_stiffness(state.displacement().data(), ku.data());
    for (std::size_t dof = 0; dof < ku.size(); ++dof) {
      const double mass = 1.0 / inverse_mass[dof / 2];
      const double residual = -ku[dof] - damping[dof] * state.velocity()[dof];
      state.acceleration()[dof] = residual / (mass + (initial ? 0.0 : 0.5 * run.time_step * damping[dof]));
    }
  };
  acceleration(true);
  const LineProbe probe(mesh, line_points(g), g.normal, material());
  run.line.n_points = probe.n_points();
  probe.sample(state.displacement(), state.velocity(), run.line.samples);
  for (std::int64_t k = 0; k < run.n_steps; ++k) {
    state.predict();
    acceleration(false);
    state.correct();
    probe.sample(state.displacement(), state.velocity(), run.line.samples);
  }
  return run;
}

// The welded interface's reflection averaged over the beam's plane waves: at frequency f (k = 2π f / c) the
// beam's profile B(z) holds the plane waves exp(i k_z z), |k_z| < k, at angles φ = asin(k_z / k) from +x, which
// meet the interface at θ + φ; weighted by their energy flux across it, |B̂(k_z)|² cos(θ + φ).
double beam_averaged_reflection(const ObliqueGeometry& g, const Medium& upper, const Medium& lower, double frequency) {
  const double k = 2.0 * kPi * frequency / g.speed;
  const double support = 0.5 * g.plateau + g.taper_cut * g.taper_width, dz = g.wavelength / 40.0;
  double sum = 0.0, weights = 0.0;
  const int n_k = 400;
  for (int i = -n_k + 1; i < n_k; ++i) {
    const double kz = k * i / n_k;
    std::complex<double> transform = 0.0;
    for (double z = -support; z <= support; z += dz) {
      transform += g.beam_profile(z) * std::exp(std::complex<double>(0.0, -kz * z)) * dz;
    }
    const double incidence = g.angle + std::asin(kz / k);
    if (std::abs(incidence) >= 0.5 * kPi) continue;
    const double weight = std::norm(transform) * std::cos(incidence);
    sum += weight * welded_interface(upper, lower, g.wave, std::sin(incidence) / g.speed).reflected();
    weights += weight;
  }
  return sum / weights;
}

}  // namespace

TEST_CASE("welded-interface energies: Zoeppritz conserves energy and gives the impedance contrast at 0 deg",
          "[unit][coupler]") {
  const Medium upper = medium_of(material());
  const Medium lower = medium_of(cosim::Material::from_young_poisson(1.1 * kDensity, 1.3 * kYoungModulus, kPoissonRatio));
  for (const WaveType wave : {WaveType::p, WaveType::s}) {
    for (double degrees = 0.0; degrees < 89.0; degrees += 7.5) {
      const double p = std::sin(degrees * kPi / 180.0) / upper.speed(wave);
      const InterfaceEnergies e = welded_interface(upper, lower, wave, p);
      CAPTURE(name_of(wave), degrees, e.reflected_p, e.reflected_s, e.transmitted_p, e.transmitted_s);
      CHECK(std::abs(e.total() - 1.0) < 1e-12);
      const InterfaceEnergies same = welded_interface(upper, upper, wave, p);
      CHECK(same.reflected() < 1e-24);
    }
    const double z1 = upper.density * upper.speed(wave), z2 = lower.density * lower.speed(wave);
    const InterfaceEnergies normal = welded_interface(upper, lower, wave, 0.0);
    CHECK(std::abs(normal.reflected() - std::pow((z2 - z1) / (z2 + z1), 2.0)) < 1e-14);
  }
}


namespace {

// The welded-interface check of the measurement: the monolithic SEM on the tilted-column mesh with the medium
// `lower` beyond d = 0 (a welded contrast where the band's Γ2 would be), against the same mesh of one medium;
// the same beam, line, windows and spectral estimate as the SEM → DEM measurement.
struct WeldedCheck {
  ObliqueGeometry g;
  Reflection measured;
  std::vector<double> expected;  // the beam-averaged Zoeppritz ratio at kSpectralParticlesPerWavelength
  double plane_wave = 0.0;       // Zoeppritz for the plane wave at θ
  std::int64_t n_steps = 0;
  double wall_seconds = 0.0;
};

WeldedCheck welded_check(WaveType wave, double angle_degrees, double particles_per_wavelength, const Sizing& sizing,
                         const cosim::Material& lower) {
  const auto start = std::chrono::steady_clock::now();
  WeldedCheck c;
  c.g = make_geometry(wave, angle_degrees, particles_per_wavelength * kLatticeSpacing, sizing);
  const ObliqueGeometry& g = c.g;
  const WeldedRun contrast = run_welded(g, lower, true, std::nullopt);
  const WeldedRun reference = run_welded(g, lower, false, contrast.time_step);
  const double dt = contrast.time_step;
  const LineFlux incident = line_flux(g, reference.line, nullptr, false, g.into_dem_start, g.into_dem_end, dt);
  const LineFlux reflected = line_flux(g, contrast.line, &reference.line, true, g.into_dem_start, g.into_dem_end, dt);
  c.measured = ratio_of(reflected, incident, nullptr);
  for (const double n : kSpectralParticlesPerWavelength) {
    c.expected.push_back(beam_averaged_reflection(g, medium_of(material()), medium_of(lower), g.speed / (n * kLatticeSpacing)));
  }
  c.plane_wave = welded_interface(medium_of(material()), medium_of(lower), wave, std::sin(g.angle) / g.speed).reflected();
  c.n_steps = contrast.n_steps;
  c.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return c;
}

// The measurement's sizes: the beam 3 λ flat with Gaussian edges of 2 λ cut at 3 σ, the patch's corners and
// the line's ends where the beam has fallen to 1e-3 (the first draft's, unchanged).
Sizing default_sizing() { return Sizing{}; }

const cosim::Material& soft_material() {
  static const cosim::Material m = cosim::Material::from_young_poisson(kDensity, 0.6 * kYoungModulus, kPoissonRatio);
  return m;
}

}  // namespace

// The measurement against a known answer: a welded contrast (E x 0.6 beyond the line d = 0, on element edges)
// reflects the beam-averaged Zoeppritz ratio, within 5 % at 14-40 particles per wavelength. The pulse peaks at
// 20 particles per wavelength (λ = 100 m, 5 SEM elements per λ): at ≤ 10 the SEM resolves the soft side poorly
// (2 elements per λ) and its own contrast departs from Zoeppritz by up to 15 %. 0° and 30° only: at 60° and 20
// particles per λ each of the two monolithic runs is ~10⁵ elements for ~9000 steps.
TEST_CASE("oblique plane waves: the line-flux measurement reproduces Zoeppritz at a welded contrast",
          "[integration][coupler][oblique_validation][slow]") {
  for (const WaveType wave : {WaveType::p, WaveType::s}) {
    for (const double angle : {0.0, 30.0}) {
      const WeldedCheck c = welded_check(wave, angle, 20.0, default_sizing(), soft_material());
      std::printf("welded contrast, %s %.0f deg, pulse at 20 particles/λ: %lld steps, %.1f s; plane-wave Zoeppritz "
                  "%.4e; broadband measured %.4e\n  n:        ",
                  name_of(wave), angle, static_cast<long long>(c.n_steps), c.wall_seconds, c.plane_wave, c.measured.ratio);
      for (const double n : kSpectralParticlesPerWavelength) std::printf(" %9g", n);
      std::printf("\n  measured: ");
      for (const double r : c.measured.spectral) std::printf(" %9.3e", r);
      std::printf("\n  expected: ");
      for (const double r : c.expected) std::printf(" %9.3e", r);
      std::printf("\n");
      std::fflush(stdout);
      for (std::size_t i = 0; i < kSpectralParticlesPerWavelength.size(); ++i) {
        if (kSpectralParticlesPerWavelength[i] < 14.0 || kSpectralParticlesPerWavelength[i] > 40.0) continue;
        CAPTURE(name_of(wave), angle, kSpectralParticlesPerWavelength[i]);
        CHECK(std::abs(c.measured.spectral[i] / c.expected[i] - 1.0) < 0.05);
      }
    }
  }
}

namespace {

// The two directions of one case at the wavelengths asserted: |R|² at 10 and 20 particles per wavelength read
// from the pulse peaking at `pulse_particles`.
void print_asserted(const char* packing, const CaseResult& c, double bound) {
  for (const auto& [direction, r] : {std::pair<const char*, const Reflection*>{"SEM -> DEM", &c.into_dem},
                                     std::pair<const char*, const Reflection*>{"DEM -> SEM", &c.out_of_dem}}) {
    const double r10 = spectral_at(*r, 10.0), r20 = spectral_at(*r, 20.0);
    std::printf("  asserted (%s %s %.0f deg %s): |R|^2 at 10 particles/λ %.4f %%, at 20 %.4f %% (<= %.1f %%: %s); "
                "broadband Ricker %.4f %%\n",
                packing, name_of(c.g.wave), c.g.angle * 180.0 / kPi, direction, 100.0 * r10, 100.0 * r20,
                100.0 * bound, (r10 <= bound && r20 <= bound) ? "met" : "MISSED", 100.0 * r->ratio);
  }
  std::fflush(stdout);
}

// Records what check_case asserts for docs/RESULTS.md, under plane_waves.oblique.<packing>.<wave>.<angle>deg.
void record_case(PackingKind packing, const CaseResult& c, double bound) {
  using namespace cosim::testing;
  char key[96], what[128];
  std::snprintf(key, sizeof key, "plane_waves.oblique.%s.%s.%.0fdeg",
                packing == PackingKind::lattice ? "lattice" : "voronoi", c.g.wave == WaveType::p ? "p" : "s",
                c.g.angle * 180.0 / kPi);
  std::snprintf(what, sizeof what, "%s, %s wave at %.0f°, pulse at %g particles/λ", name_of(packing),
                name_of(c.g.wave), c.g.angle * 180.0 / kPi, c.g.wavelength / kLatticeSpacing);
  const std::string prefix = key, description = what;
  record_result(prefix + ".incident_energy_error", std::abs(c.into_dem.incident / c.initial_energy - 1.0), below(0.03),
                Unit::fraction, description + ": reference, |incident flux through the line / the beam's energy - 1|");
  record_result(prefix + ".arrival_error", std::abs(c.arrival_error), below(6e-3), Unit::fraction,
                description + ": reference, |relative error of the incident flux's arrival|");
  record_result(prefix + ".drift", std::max(c.wide.max_drift, c.narrow.max_drift), below(1e-11 * kAmplitude),
                Unit::metre, description + ": max interface drift of both runs", Shown::round_off);
  for (const auto& [direction, r] : {std::pair<std::string, const Reflection*>{"into_dem", &c.into_dem},
                                     std::pair<std::string, const Reflection*>{"out_of_dem", &c.out_of_dem}}) {
    const std::string arrow = direction == "into_dem" ? "SEM -> DEM" : "DEM -> SEM";
    record_result(prefix + "." + direction + ".reflection_n10", spectral_at(*r, 10.0), at_most(bound), Unit::fraction,
                  description + ", " + arrow + ": monochromatic |R|² at 10 particles/λ");
    record_result(prefix + "." + direction + ".reflection_n20", spectral_at(*r, 20.0), at_most(bound), Unit::fraction,
                  description + ", " + arrow + ": monochromatic |R|² at 20 particles/λ");
  }
}

void check_case(const CaseResult& c, double bound) {
  CAPTURE(name_of(c.g.wave), c.g.angle * 180.0 / kPi, c.g.wavelength);
  // The reference is the beam: all of it crosses the line (its flux there against its energy: 0.1 % at 20
  // particles per λ, 0.1-1.7 % at 10, the SEM's traction interpolated at 2.5 elements per λ), along b at c
  // (within 0.12 % at 20 particles per λ; at 10 up to 0.5 %: the SEM's own dispersion, and the centroid taken
  // over the pulse's passage only).
  CHECK(std::abs(c.into_dem.incident / c.initial_energy - 1.0) < 0.03);
  CHECK(std::abs(c.arrival_error) < 6e-3);
  CHECK(c.wide.max_drift < 1e-11 * kAmplitude);
  CHECK(c.narrow.max_drift < 1e-11 * kAmplitude);
  for (const Reflection* r : {&c.into_dem, &c.out_of_dem}) {
    CHECK(spectral_at(*r, 10.0) <= bound);
    CHECK(spectral_at(*r, 20.0) <= bound);
  }
}

constexpr double kLatticeBound = 1e-3;  // issue 11: |R|² ≤ 0.1 % for the lattice,
constexpr double kVoronoiBound = 5e-3;  // ≤ 0.5 % for Voronoi

}  // namespace

// CI: the lattice, P and S at 0° and 30°, both directions, from pulses peaking at 10 particles per wavelength
// (|R|² at 10 and at 20 read from their spectra; the table reads 20 from pulses peaking there too). Not here:
// 60° (~15 min a case: the beam's footprint along the band grows as 1/cos θ) and Voronoi, whose measured ratio
// at 10 particles/λ includes the packing's own backscatter, grows with the window and reaches 0.55 % (P 30°,
// SEM → DEM; docs/COUPLING.md "Oblique plane waves").
TEST_CASE("oblique plane waves crossing the overlap: |R|^2 at 10 and 20 particles per wavelength",
          "[integration][coupler]") {
  const auto start = std::chrono::steady_clock::now();
  for (const WaveType wave : {WaveType::p, WaveType::s}) {
    for (const double angle : {0.0, 30.0}) {
      const CaseResult c = run_case(wave, angle, 10.0 * kLatticeSpacing, PackingKind::lattice, default_sizing());
      print_case(PackingKind::lattice, c);
      print_asserted("lattice", c, kLatticeBound);
      record_case(PackingKind::lattice, c, kLatticeBound);
      check_case(c, kLatticeBound);
    }
  }
  std::printf("oblique CI cases: %.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
}

// One case of the table: WAVE = P | S, ANGLE (degrees), PPW (the pulse's peak, particles per wavelength),
// PACKING = lattice | voronoi (defaults P, 0, 10, lattice); TAIL (Sizing::dispersive_tail, 0.5 λ / c) to check
// that the windows hold the whole reflection. For running the table's cells one at a time.
TEST_CASE("oblique plane waves: one case from the environment", "[.][oblique_case][slow]") {
  const char* wave_name = std::getenv("WAVE");
  const char* packing_name = std::getenv("PACKING");
  const WaveType wave = wave_name && std::string(wave_name) == "S" ? WaveType::s : WaveType::p;
  const PackingKind packing =
      packing_name && std::string(packing_name) == "voronoi" ? PackingKind::voronoi : PackingKind::lattice;
  Sizing sizing = default_sizing();
  sizing.dispersive_tail = env_or("TAIL", sizing.dispersive_tail);  // a diagnostic: longer windows (and W_A)
  const CaseResult c = run_case(wave, env_or("ANGLE", 0.0), env_or("PPW", 10.0) * kLatticeSpacing, packing, sizing);
  print_case(packing, c);
  print_asserted(name_of(packing), c, packing == PackingKind::lattice ? kLatticeBound : kVoronoiBound);
}

// The table of docs/COUPLING.md "Oblique plane waves": lattice and Voronoi, P and S, 0°, 30°, 60°, pulses
// peaking at 10 and 20 particles per wavelength, both directions. Slow (hours at 60° and 20 particles/λ).
TEST_CASE("oblique plane waves: the reflection table of docs/COUPLING.md", "[.][oblique_table][slow]") {
  struct Row {
    double r10 = std::nan(""), r20 = std::nan(""), r20_from10 = std::nan(""), ricker10 = std::nan(""),
           ricker20 = std::nan("");
  };
  std::map<std::tuple<int, int, double, int>, Row> rows;  // (packing, wave, angle, direction)
  for (const PackingKind packing : {PackingKind::lattice, PackingKind::voronoi}) {
    for (const WaveType wave : {WaveType::p, WaveType::s}) {
      for (const double angle : {0.0, 30.0, 60.0}) {
        for (const double ppw : {10.0, 20.0}) {
          const CaseResult c = run_case(wave, angle, ppw * kLatticeSpacing, packing, default_sizing());
          print_case(packing, c);
          int direction = 0;
          for (const Reflection* r : {&c.into_dem, &c.out_of_dem}) {
            Row& row = rows[{static_cast<int>(packing), static_cast<int>(wave), angle, direction++}];
            if (ppw == 10.0) {
              row.r10 = spectral_at(*r, 10.0);
              row.r20_from10 = spectral_at(*r, 20.0);
              row.ricker10 = r->ratio;
            } else {
              row.r20 = spectral_at(*r, 20.0);
              row.ricker20 = r->ratio;
            }
          }
        }
      }
    }
  }
  std::printf("\n| DEM | wave | incidence | direction | |R|² n = 10 | n = 20 | (20, from the pulse at 10) | Ricker 10 | Ricker 20 |\n"
              "|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& [key, row] : rows) {
    const auto& [packing, wave, angle, direction] = key;
    std::printf("| %s | %s | %.0f° | %s | %.4f | %.4f | %.4f | %.4f | %.4f |\n",
                name_of(static_cast<PackingKind>(packing)), name_of(static_cast<WaveType>(wave)), angle,
                direction == 0 ? "SEM → DEM" : "DEM → SEM", 100.0 * row.r10, 100.0 * row.r20, 100.0 * row.r20_from10,
                100.0 * row.ricker10, 100.0 * row.ricker20);
  }
}
