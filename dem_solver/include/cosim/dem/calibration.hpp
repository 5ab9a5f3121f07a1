#pragma once
// Quasi-static tests of a packing and the calibration of the Voronoi link law (docs/DEM.md, "Calibration").
//
// Uniaxial-stress test (x): the particles within 0.51 a of the left and right ends of the sample are
// frictionless grips, u_x = ε (x − x_centre) (the affine value at each grip particle), u_z free except one
// grip particle; everything else (and every rotation) is free, the top and bottom are free surfaces.
// Static equilibrium K u = 0 on the free dofs is solved by Jacobi-preconditioned conjugate gradients with the
// link operator (matrix-free). Then, with H = sample area / L:
//   σ_xx = (reaction on the right grip) / H,  E' = σ_xx / ε,  ν' = −ε_zz / ε,
//   ε_zz = (mean u_z of the top boundary − mean u_z of the bottom boundary) / (z_top − z_bottom),
//   plane strain: ν = ν' / (1 + ν'),  E = E' (1 − ν²).
// Shear test: u = (γ/2)(z, x) (pure shear) prescribed on every boundary particle, interior free:
//   μ = 2 U / (A γ²), U the relaxed strain energy (an upper bound under kinematic boundary conditions, exact
//   for a homogeneous response).

#include <string>

#include "cosim/common/material.hpp"
#include "cosim/dem/packing.hpp"

namespace cosim::dem {

struct ElasticMeasurement {
  double young_modulus = 0.0;         ///< E (plane strain), Pa
  double poisson_ratio = 0.0;         ///< ν
  double shear_modulus = 0.0;         ///< μ from the shear test, Pa
  double plane_strain_modulus = 0.0;  ///< E' = E / (1 − ν²), Pa
  double lateral_ratio = 0.0;         ///< ν' = ν / (1 − ν)
  int iterations = 0;                 ///< conjugate-gradient iterations, both tests
};

/// Measures E, ν (uniaxial-stress test along x) and μ (pure-shear test) of `packing` at strain `strain`.
/// Throws cosim::Error if conjugate gradients do not converge.
ElasticMeasurement measure_elastic_constants(const Packing& packing, double strain = 1e-5);

/// The square calibration sample: side `sample_size` × a, at the packing's seeding parameters.
Packing make_calibration_sample(const SeedParameters& seeds, double sample_size, const Material& material,
                                const VoronoiLinkParameters& links);

struct CalibrationResult {
  VoronoiLinkParameters links;    ///< c_n (Pa) and α
  ElasticMeasurement measured;    ///< on the calibration sample, with `links`
  double young_error = 0.0;       ///< (E − E_target) / E_target
  double poisson_error = 0.0;     ///< (ν − ν_target) / ν_target
  int n_evaluations = 0;
  bool success = false;
  std::string message;            ///< what was done, or why it failed (with the reachable ν range)
};

/// Finds α (bisection on ν(α), which decreases with α) so that ν = target ν, then c_n so that E = target E,
/// on the calibration sample. success is false when the target ν is outside [ν(α = 1), ν(α = 0)] or the
/// final errors exceed `tolerance`.
CalibrationResult calibrate_voronoi(const SeedParameters& seeds, double sample_size, const Material& target,
                                    double tolerance);

/// Measures given parameters on the calibration sample (mode = "given"): success when E and ν are within
/// `tolerance` of the target.
CalibrationResult verify_voronoi(const SeedParameters& seeds, double sample_size, const Material& target,
                                 const VoronoiLinkParameters& links, double tolerance);

}  // namespace cosim::dem
