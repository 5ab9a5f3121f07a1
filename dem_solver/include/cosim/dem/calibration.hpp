#pragma once
// Quasi-static tests of a packing and the calibration of the Voronoi link law (docs/DEM.md, "Calibration").
//
// Three tests, each a static equilibrium solved by Jacobi-preconditioned conjugate gradients with the link
// operator (matrix-free); rotations are always free.
//
// 1. Periodic tests (the calibration's measure, default): a periodic Voronoi sample (a torus, no boundary at
//    all; make_periodic_voronoi_packing) under the homogeneous strain ε, u = ε·x + ũ with ũ and θ periodic;
//    the relaxed energy U = ½ A ε:C:ε (A = the torus area) gives the effective stiffness tensor of the bulk:
//      uniaxial strain ε_xx → C11,  uniaxial strain ε_zz → C22,  ε_xx = ε_zz → C12,  pure shear ε_xz → C66.
// 2. Kinematic tests on a bounded square sample (the previous measure, `sample = "bounded"`): u = ε·x
//    prescribed on every boundary particle (its clipped cell touches the region's boundary), the interior
//    relaxes, and the relaxed strain energy of the particles of an interior window (at least 4 a inside; each
//    particle holds half the energy of each of its links) gives C over the window's cell areas. The sample's
//    boundary layer (boundary seeds every a, the interior seeds kept ≥ a/2 inside them: an irregular, sparse
//    strip along the vertical edges, where the lattice rows do not match the seeds every a) is softer than the
//    bulk and takes more than its share of the prescribed strain: the window reads μ low, by 0.5–4 % at
//    40–200 a and not monotonically in the size (−1.7 % at 100 a for the Lamb packing; docs/DEM.md).
//    Isotropic fit of either: μ = C66, λ + 2μ = (C11 + C22)/2 (the two wave moduli, vs² = μ/ρ and
//    vp² = (λ+2μ)/ρ, are matched), then ν = λ / (2(λ + μ)) and E = 2μ(1 + ν) (plane strain).
// 3. Uniaxial-stress test along x (a cross-check with free surfaces, bounded samples only): the particles
//    within 0.51 a of the left and right ends are frictionless grips, u_x = ε (x − x_centre), u_z free except
//    one grip particle, top and bottom free. With H = area / L: σ_xx = reaction / H, E' = σ_xx / ε,
//    ν' = −ε_zz / ε (ε_zz from the mean u_z of the top and bottom boundary particles), ν = ν' / (1 + ν'),
//    E = E' (1 − ν²).
// For the triangular lattice all are exact (homogeneous response). For a random packing the bounded tests
// differ from the periodic one by boundary layers of O(a / sample size) (docs/DEM.md).

#include <string>

#include <cstdint>
#include <vector>

#include "cosim/common/material.hpp"
#include "cosim/dem/link_operator.hpp"
#include "cosim/dem/packing.hpp"

namespace cosim::dem {

struct QuasiStaticSolve {
  int iterations = 0;
};

/// Static equilibrium K x = f on the free dofs (prescribed[d] == 0), x given on the others; f = `load` (same
/// layout as x; nullptr: f = 0). dofs: 2 translations per particle, then (normal–shear law) one rotation per
/// particle. `x` holds the prescribed values and the initial guess on entry, the solution on return.
/// Jacobi-preconditioned conjugate gradients to a residual of 1e-11 of that of x = 0 on the free dofs; dofs no
/// link acts on are held at their given value. Links do not break here (call op.apply(..., true) on the
/// solution to check). Throws cosim::Error on non-convergence.
QuasiStaticSolve solve_quasi_static(LinkOperator& op, std::vector<double>& x, const std::vector<std::uint8_t>& prescribed,
                                    const std::vector<double>* load = nullptr);

/// Which sample the calibration measures (`[packing.calibration] sample`).
enum class CalibrationSample {
  periodic,  ///< periodic tests on a torus (default): the bulk moduli, no boundary layer
  bounded,   ///< kinematic tests on a bounded square (biased by its boundary layer; kept for comparison)
};

struct ElasticMeasurement {
  double young_modulus = 0.0;   ///< E (plane strain) of the isotropic fit of the kinematic tests, Pa
  double poisson_ratio = 0.0;   ///< ν of the same fit
  double shear_modulus = 0.0;   ///< μ = C66, Pa
  double c11 = 0.0, c22 = 0.0, c12 = 0.0, c66 = 0.0;  ///< effective stiffness (kinematic tests), Pa
  bool has_uniaxial = false;            ///< the uniaxial-stress test was run (bounded samples)
  double uniaxial_young_modulus = 0.0;  ///< E from the uniaxial-stress test, Pa
  double uniaxial_poisson_ratio = 0.0;  ///< ν from the uniaxial-stress test
  int iterations = 0;                   ///< conjugate-gradient iterations, all tests
};

/// Runs the kinematic and the uniaxial-stress tests on `packing` at strain `strain`.
/// Throws cosim::Error if conjugate gradients do not converge.
ElasticMeasurement measure_elastic_constants(const Packing& packing, double strain = 1e-5);

/// The periodic tests on a periodic packing (make_periodic_voronoi_packing) at strain `strain`: C11, C22, C12,
/// C66 and the isotropic fit (no uniaxial-stress test: has_uniaxial is false). Throws cosim::Error if
/// conjugate gradients do not converge.
ElasticMeasurement measure_periodic_elastic_constants(const PeriodicPacking& sample, double strain = 1e-5);

/// The square bounded calibration sample: side `sample_size` × a, at the packing's seeding parameters.
Packing make_calibration_sample(const SeedParameters& seeds, double sample_size, const Material& material,
                                const VoronoiLinkParameters& links);

/// Measures `links` on the calibration sample of the given kind (periodic torus or bounded square).
ElasticMeasurement measure_calibration_sample(const SeedParameters& seeds, double sample_size, const Material& material,
                                              const VoronoiLinkParameters& links, CalibrationSample sample);

struct CalibrationResult {
  VoronoiLinkParameters links;    ///< c_n (Pa) and α
  CalibrationSample sample = CalibrationSample::periodic;
  ElasticMeasurement measured;    ///< on the calibration sample, with `links`
  double young_error = 0.0;       ///< (E − E_target) / E_target
  double poisson_error = 0.0;     ///< (ν − ν_target) / ν_target
  int n_evaluations = 0;
  bool success = false;
  std::string message;            ///< what was done, or why it failed (with the reachable ν range)
};

/// Finds α (bisection on ν(α), which decreases with α) so that ν = target ν, then c_n so that E = target E,
/// on the calibration sample (periodic by default). success is false when the target ν is outside
/// [ν(α = 1), ν(α = 0)] or the final errors exceed `tolerance`.
CalibrationResult calibrate_voronoi(const SeedParameters& seeds, double sample_size, const Material& target,
                                    double tolerance, CalibrationSample sample = CalibrationSample::periodic);

/// Measures given parameters on the calibration sample (mode = "given"): success when E and ν are within
/// `tolerance` of the target.
CalibrationResult verify_voronoi(const SeedParameters& seeds, double sample_size, const Material& target,
                                 const VoronoiLinkParameters& links, double tolerance,
                                 CalibrationSample sample = CalibrationSample::periodic);

}  // namespace cosim::dem
