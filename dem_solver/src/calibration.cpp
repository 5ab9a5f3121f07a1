#include "cosim/dem/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/dem/link_operator.hpp"

namespace cosim::dem {

namespace {

constexpr double kWindowMargin = 4.0;  ///< interior window of the kinematic tests: this many spacings inside

using StaticSolve = QuasiStaticSolve;

}  // namespace

QuasiStaticSolve solve_quasi_static(LinkOperator& op, std::vector<double>& x, const std::vector<std::uint8_t>& prescribed,
                                    const std::vector<double>* load) {
  const std::size_t n = op.n_particles();
  const std::size_t n_dofs = x.size();
  std::vector<double> diag_u, diag_r;
  op.diagonal(diag_u, diag_r);
  std::vector<double> diag(n_dofs, 0.0);
  std::copy(diag_u.begin(), diag_u.end(), diag.begin());
  std::copy(diag_r.begin(), diag_r.end(), diag.begin() + static_cast<std::ptrdiff_t>(2 * n));
  std::vector<std::uint8_t> fixed = prescribed;
  for (std::size_t d = 0; d < n_dofs; ++d) {
    if (!(diag[d] > 0.0)) fixed[d] = 1;  // a dof no link acts on (e.g. rotations without shear springs)
  }
  std::vector<double> force(2 * n), moment(op.has_rotations() ? n : 0);
  // −K v for a full dof vector v.
  auto minus_k = [&](const std::vector<double>& v, std::vector<double>& out) {
    op.apply(v.data(), op.has_rotations() ? v.data() + 2 * n : nullptr, force.data(), moment.data(), false);
    std::copy(force.begin(), force.end(), out.begin());
    std::copy(moment.begin(), moment.end(), out.begin() + static_cast<std::ptrdiff_t>(2 * n));
  };
  require(load == nullptr || load->size() == n_dofs, "solve_quasi_static: the load must have one entry per dof");
  std::vector<double> r(n_dofs), z(n_dofs), p(n_dofs, 0.0), q(n_dofs);
  // r = f − K x.
  auto residual = [&](const std::vector<double>& v) {
    minus_k(v, r);
    if (load) {
      for (std::size_t d = 0; d < n_dofs; ++d) r[d] += (*load)[d];
    }
  };
  // Reference residual: that of the prescribed values alone (free dofs at zero).
  std::vector<double> reference_x(n_dofs, 0.0);
  for (std::size_t d = 0; d < n_dofs; ++d) reference_x[d] = fixed[d] ? x[d] : 0.0;
  residual(reference_x);
  double reference = 0.0;
  for (std::size_t d = 0; d < n_dofs; ++d) reference += fixed[d] ? 0.0 : r[d] * r[d];
  reference = std::sqrt(reference);
  residual(x);
  double rz = 0.0;
  for (std::size_t d = 0; d < n_dofs; ++d) {
    if (fixed[d]) {
      r[d] = 0.0;
      z[d] = 0.0;
    } else {
      z[d] = r[d] / diag[d];
    }
    p[d] = z[d];
    rz += r[d] * z[d];
  }
  const double tolerance = 1e-11 * std::max(reference, std::numeric_limits<double>::min());
  const int max_iterations = 20 * static_cast<int>(std::sqrt(static_cast<double>(n_dofs))) + 2000;
  StaticSolve result;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    double r_norm = 0.0;
    for (const double v : r) r_norm += v * v;
    if (std::sqrt(r_norm) <= tolerance) return result;
    minus_k(p, q);
    double pq = 0.0;
    for (std::size_t d = 0; d < n_dofs; ++d) {
      q[d] = fixed[d] ? 0.0 : -q[d];  // K p
      pq += p[d] * q[d];
    }
    if (!(pq > 0.0)) break;
    const double alpha = rz / pq;
    double rz_new = 0.0;
    for (std::size_t d = 0; d < n_dofs; ++d) {
      if (fixed[d]) continue;
      x[d] += alpha * p[d];
      r[d] -= alpha * q[d];
      z[d] = r[d] / diag[d];
      rz_new += r[d] * z[d];
    }
    const double beta = rz_new / rz;
    rz = rz_new;
    for (std::size_t d = 0; d < n_dofs; ++d) p[d] = fixed[d] ? 0.0 : z[d] + beta * p[d];
    ++result.iterations;
  }
  double r_norm = 0.0;
  for (const double v : r) r_norm += v * v;
  if (std::sqrt(r_norm) <= 1e3 * tolerance) return result;
  std::ostringstream message;
  message << "quasi-static test: conjugate gradients did not converge in " << result.iterations
          << " iterations (residual " << std::sqrt(r_norm) / reference << " of the initial one); is the packing "
          << "connected (a mechanism, a loose particle)?";
  throw Error(message.str());
}

namespace {

QuasiStaticSolve solve_static(LinkOperator& op, std::vector<double>& x, const std::vector<std::uint8_t>& prescribed,
                              const std::vector<double>* load = nullptr) {
  return solve_quasi_static(op, x, prescribed, load);
}

/// Isotropic fit of the four stiffness components: μ = C66, λ + 2μ = (C11 + C22)/2.
void isotropic_fit(ElasticMeasurement& result) {
  result.shear_modulus = result.c66;
  const double mu = result.c66;
  const double lambda = 0.5 * (result.c11 + result.c22) - 2.0 * mu;
  result.poisson_ratio = lambda / (2.0 * (lambda + mu));
  result.young_modulus = 2.0 * mu * (1.0 + result.poisson_ratio);
}

}  // namespace

ElasticMeasurement measure_elastic_constants(const Packing& packing, double strain) {
  require(packing.n_particles() >= 3 && strain > 0.0, "measure_elastic_constants: needs >= 3 particles and a strain > 0");
  const std::size_t n = packing.n_particles();
  const bool rotations = packing.law == LinkLaw::normal_shear;
  const std::size_t n_dofs = (rotations ? 3 : 2) * n;
  LinkOperator op(packing, BreakingThresholds{});
  op.set_thread_count(1);
  const double xmin = *std::min_element(packing.x.begin(), packing.x.end());
  const double xmax = *std::max_element(packing.x.begin(), packing.x.end());
  const double zmin = *std::min_element(packing.z.begin(), packing.z.end());
  const double zmax = *std::max_element(packing.z.begin(), packing.z.end());
  const double xc = 0.5 * (xmin + xmax);
  const double zc = 0.5 * (zmin + zmax);
  const double grip = 0.51 * packing.spacing;
  const double edge = 1e-6 * packing.spacing;
  const double area = packing.total_area();
  ElasticMeasurement result;

  // ---- uniaxial stress along x (free top and bottom) ----
  {
    std::vector<double> x(n_dofs, 0.0);
    std::vector<std::uint8_t> fixed(n_dofs, 0);
    std::size_t anchor = n;
    for (std::size_t i = 0; i < n; ++i) {
      x[2 * i] = strain * (packing.x[i] - xc);  // affine initial guess everywhere
      x[2 * i + 1] = 0.0;
      if (packing.x[i] < xmin + grip || packing.x[i] > xmax - grip) {
        fixed[2 * i] = 1;
        if (anchor == n || packing.z[i] < packing.z[anchor]) anchor = i;
      }
    }
    fixed[2 * anchor + 1] = 1;
    result.iterations += solve_static(op, x, fixed).iterations;
    std::vector<double> force(2 * n), moment(rotations ? n : 0);
    op.apply(x.data(), rotations ? x.data() + 2 * n : nullptr, force.data(), moment.data(), false);
    double reaction = 0.0;
    double top = 0.0, bottom = 0.0;
    int n_top = 0, n_bottom = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (packing.x[i] > xmax - grip) reaction -= force[2 * i];
      if (packing.z[i] > zmax - edge) {
        top += x[2 * i + 1];
        ++n_top;
      }
      if (packing.z[i] < zmin + edge) {
        bottom += x[2 * i + 1];
        ++n_bottom;
      }
    }
    require(n_top > 0 && n_bottom > 0, "measure_elastic_constants: no particles on the top or bottom boundary");
    const double width = xmax - xmin;
    const double height = area / width;
    const double lateral = (top / n_top - bottom / n_bottom) / (zmax - zmin);
    const double plane_strain_modulus = reaction / height / strain;
    const double lateral_ratio = -lateral / strain;
    result.has_uniaxial = true;
    result.uniaxial_poisson_ratio = lateral_ratio / (1.0 + lateral_ratio);
    result.uniaxial_young_modulus = plane_strain_modulus * (1.0 - result.uniaxial_poisson_ratio * result.uniaxial_poisson_ratio);
  }
  // ---- kinematic tests: u = E·(x − x_c) on every boundary particle ----
  auto kinematic = [&](double exx, double ezz, double exz) {
    std::vector<double> x(n_dofs, 0.0);
    std::vector<std::uint8_t> fixed(n_dofs, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const double dx = packing.x[i] - xc;
      const double dz = packing.z[i] - zc;
      x[2 * i] = exx * dx + exz * dz;
      x[2 * i + 1] = exz * dx + ezz * dz;
      if (packing.on_boundary[i]) {
        fixed[2 * i] = 1;
        fixed[2 * i + 1] = 1;
      }
    }
    result.iterations += solve_static(op, x, fixed).iterations;
    // U_W = ½ A_W ε:C:ε over the particles of an interior window (at least kWindowMargin·a inside the sample's
    // bounding box): each particle holds half the energy of each of its links and its cell area A_i.
    const double margin = kWindowMargin * packing.spacing;
    auto inside = [&](std::size_t i) {
      return packing.x[i] > xmin + margin && packing.x[i] < xmax - margin && packing.z[i] > zmin + margin &&
             packing.z[i] < zmax - margin;
    };
    double energy = 0.0, window_area = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (inside(i)) window_area += packing.area[i];
    }
    for (std::size_t l = 0; l < packing.n_links(); ++l) {
      const auto i = static_cast<std::size_t>(packing.first[l]);
      const auto j = static_cast<std::size_t>(packing.second[l]);
      const int share = (inside(i) ? 1 : 0) + (inside(j) ? 1 : 0);
      if (share == 0) continue;
      const double dux = x[2 * j] - x[2 * i];
      const double duz = x[2 * j + 1] - x[2 * i + 1];
      const double dn = dux * packing.nx[l] + duz * packing.nz[l];
      const double ds = -dux * packing.nz[l] + duz * packing.nx[l] -
                        (rotations ? 0.5 * packing.length[l] * (x[2 * n + i] + x[2 * n + j]) : 0.0);
      energy += 0.25 * share * (packing.normal_stiffness[l] * dn * dn + packing.shear_stiffness[l] * ds * ds);
    }
    require(window_area > 0.0, "measure_elastic_constants: the sample is too small for an interior window (needs > " +
                                   format_number(2.0 * kWindowMargin) + " spacings)");
    return 2.0 * energy / (window_area * strain * strain);
  };
  result.c11 = kinematic(strain, 0.0, 0.0);
  result.c22 = kinematic(0.0, strain, 0.0);
  result.c12 = 0.5 * (kinematic(strain, strain, 0.0) - result.c11 - result.c22);
  result.c66 = kinematic(0.0, 0.0, 0.5 * strain);  // ε_xz = ε/2: ε:C:ε = 4 C66 ε_xz² = C66 ε²
  isotropic_fit(result);
  return result;
}

ElasticMeasurement measure_periodic_elastic_constants(const PeriodicPacking& sample, double strain) {
  const Packing& packing = sample.packing;
  require(packing.n_particles() >= 3 && strain > 0.0 && packing.law == LinkLaw::normal_shear,
          "measure_periodic_elastic_constants: needs a periodic Voronoi packing of >= 3 particles and a strain > 0");
  const std::size_t n = packing.n_particles();
  const std::size_t n_dofs = 3 * n;
  LinkOperator op(packing, BreakingThresholds{});
  op.set_thread_count(1);
  ElasticMeasurement result;
  // u = ε·x + ũ, θ = θ̃ (a symmetric ε has no rotation), ũ and θ̃ periodic. A link's relative displacement is
  // ε·(l n) + (ũ_j − ũ_i): the affine part enters as the load f = −K u_affine (the link forces of the affine
  // relative displacements), and K ũ = f is solved for the fluctuation with particle 0's translation held
  // (the rigid translations are the only null space of the torus).
  auto periodic = [&](double exx, double ezz, double exz) {
    std::vector<double> affine_n(packing.n_links()), affine_s(packing.n_links());
    std::vector<double> load(n_dofs, 0.0);
    for (std::size_t l = 0; l < packing.n_links(); ++l) {
      const double nx = packing.nx[l], nz = packing.nz[l], length = packing.length[l];
      const double dux = length * (exx * nx + exz * nz);
      const double duz = length * (exz * nx + ezz * nz);
      affine_n[l] = dux * nx + duz * nz;
      affine_s[l] = -dux * nz + duz * nx;
      // The force law of link_kernels.hpp: on i, fn n + fs t; on j, the opposite; moment h fs on both.
      const double fn = packing.normal_stiffness[l] * affine_n[l];
      const double fs = packing.shear_stiffness[l] * affine_s[l];
      const auto i = static_cast<std::size_t>(packing.first[l]);
      const auto j = static_cast<std::size_t>(packing.second[l]);
      load[2 * i] += fn * nx - fs * nz;
      load[2 * i + 1] += fn * nz + fs * nx;
      load[2 * j] -= fn * nx - fs * nz;
      load[2 * j + 1] -= fn * nz + fs * nx;
      load[2 * n + i] += 0.5 * length * fs;
      load[2 * n + j] += 0.5 * length * fs;
    }
    std::vector<double> x(n_dofs, 0.0);
    std::vector<std::uint8_t> fixed(n_dofs, 0);
    fixed[0] = fixed[1] = 1;
    result.iterations += solve_static(op, x, fixed, &load).iterations;
    double energy = 0.0;
    for (std::size_t l = 0; l < packing.n_links(); ++l) {
      const auto i = static_cast<std::size_t>(packing.first[l]);
      const auto j = static_cast<std::size_t>(packing.second[l]);
      const double dux = x[2 * j] - x[2 * i];
      const double duz = x[2 * j + 1] - x[2 * i + 1];
      const double dn = affine_n[l] + dux * packing.nx[l] + duz * packing.nz[l];
      const double ds = affine_s[l] - dux * packing.nz[l] + duz * packing.nx[l] -
                        0.5 * packing.length[l] * (x[2 * n + i] + x[2 * n + j]);
      energy += 0.5 * (packing.normal_stiffness[l] * dn * dn + packing.shear_stiffness[l] * ds * ds);
    }
    return 2.0 * energy / (sample.width * sample.height * strain * strain);
  };
  result.c11 = periodic(strain, 0.0, 0.0);
  result.c22 = periodic(0.0, strain, 0.0);
  result.c12 = 0.5 * (periodic(strain, strain, 0.0) - result.c11 - result.c22);
  result.c66 = periodic(0.0, 0.0, 0.5 * strain);
  isotropic_fit(result);
  return result;
}

Packing make_calibration_sample(const SeedParameters& seeds, double sample_size, const Material& material,
                                const VoronoiLinkParameters& links) {
  const double side = sample_size * seeds.spacing;
  const ConvexRegion region = ConvexRegion::rectangle(0.0, side, -side, 0.0);
  return make_voronoi_packing(region, make_seeds(region, seeds), seeds.spacing, material, links);
}

ElasticMeasurement measure_calibration_sample(const SeedParameters& seeds, double sample_size, const Material& material,
                                              const VoronoiLinkParameters& links, CalibrationSample sample) {
  if (sample == CalibrationSample::periodic) {
    return measure_periodic_elastic_constants(make_periodic_voronoi_packing(seeds, sample_size, material, links));
  }
  return measure_elastic_constants(make_calibration_sample(seeds, sample_size, material, links));
}

namespace {

const char* sample_name(CalibrationSample sample) {
  return sample == CalibrationSample::periodic ? "periodic" : "bounded";
}

CalibrationResult finish(CalibrationResult result, const Material& target, double tolerance) {
  result.young_error = (result.measured.young_modulus - target.young_modulus) / target.young_modulus;
  result.poisson_error = (result.measured.poisson_ratio - target.poisson_ratio) / target.poisson_ratio;
  result.success = std::abs(result.young_error) <= tolerance && std::abs(result.poisson_error) <= tolerance;
  std::ostringstream message;
  if (!result.message.empty()) message << result.message << "; measured: ";
  message << "c_n = " << format_number(result.links.normal_modulus / (4.0 * target.mu)) << " x 4 mu, alpha = ks/kn = "
          << format_number(result.links.shear_ratio) << ": E = " << result.measured.young_modulus
          << " Pa (target " << target.young_modulus << ", error " << 100.0 * result.young_error
          << " %), nu = " << result.measured.poisson_ratio << " (target " << target.poisson_ratio << ", error "
          << 100.0 * result.poisson_error << " %) from the " << sample_name(result.sample) << " tests (C11 = "
          << result.measured.c11
          << ", C22 = " << result.measured.c22 << ", C12 = " << result.measured.c12 << ", C66 = " << result.measured.c66
          << " Pa)";
  if (result.measured.has_uniaxial) {
    message << "; uniaxial-stress cross-check E = " << result.measured.uniaxial_young_modulus
            << " Pa, nu = " << result.measured.uniaxial_poisson_ratio;
  }
  result.message = message.str();
  return result;
}

}  // namespace

CalibrationResult calibrate_voronoi(const SeedParameters& seeds, double sample_size, const Material& target,
                                    double tolerance, CalibrationSample sample_kind) {
  VoronoiLinkParameters links{4.0 * target.mu, 0.0};
  // One of the two samples is built (the other stays empty); the link law is reset on it for each measure.
  PeriodicPacking periodic_sample;
  Packing bounded_sample;
  if (sample_kind == CalibrationSample::periodic) {
    periodic_sample = make_periodic_voronoi_packing(seeds, sample_size, target, links);
  } else {
    bounded_sample = make_calibration_sample(seeds, sample_size, target, links);
  }
  const std::size_t n_particles = sample_kind == CalibrationSample::periodic ? periodic_sample.packing.n_particles()
                                                                              : bounded_sample.n_particles();
  CalibrationResult result;
  result.sample = sample_kind;
  auto measure_links = [&]() {
    ++result.n_evaluations;
    if (sample_kind == CalibrationSample::periodic) {
      set_voronoi_link_stiffness(periodic_sample.packing, links);
      return measure_periodic_elastic_constants(periodic_sample);
    }
    set_voronoi_link_stiffness(bounded_sample, links);
    return measure_elastic_constants(bounded_sample);
  };
  auto measure = [&](double alpha) {
    links.shear_ratio = alpha;
    return measure_links();
  };
  const double nu_target = target.poisson_ratio;
  double low = 0.0, high = 1.0;
  const ElasticMeasurement at_low = measure(low);
  const ElasticMeasurement at_high = measure(high);
  if (!(at_low.poisson_ratio >= nu_target && at_high.poisson_ratio <= nu_target)) {
    result.links = links;
    result.measured = nu_target > at_low.poisson_ratio ? at_low : at_high;
    result.links.shear_ratio = nu_target > at_low.poisson_ratio ? 0.0 : 1.0;
    std::ostringstream message;
    message << "calibration failed: the target Poisson ratio " << format_number(nu_target)
            << " is outside the range this link law reaches on the packing, nu in ["
            << at_high.poisson_ratio << ", " << at_low.poisson_ratio << "] for alpha = ks/kn in [1, 0]";
    result.message = message.str();
    result = finish(result, target, tolerance);
    result.success = false;
    return result;
  }
  // Bisection with a secant step (ν(α) is smooth and decreasing).
  double nu_low = at_low.poisson_ratio, nu_high = at_high.poisson_ratio;
  ElasticMeasurement best = std::abs(nu_low - nu_target) < std::abs(nu_high - nu_target) ? at_low : at_high;
  double best_alpha = std::abs(nu_low - nu_target) < std::abs(nu_high - nu_target) ? low : high;
  for (int iteration = 0; iteration < 30; ++iteration) {
    double alpha = low + (nu_low - nu_target) / (nu_low - nu_high) * (high - low);
    alpha = std::clamp(alpha, low + 0.05 * (high - low), high - 0.05 * (high - low));
    const ElasticMeasurement m = measure(alpha);
    if (std::abs(m.poisson_ratio - nu_target) < std::abs(best.poisson_ratio - nu_target)) {
      best = m;
      best_alpha = alpha;
    }
    if (std::abs(m.poisson_ratio - nu_target) < 1e-4 * nu_target) break;
    if (m.poisson_ratio > nu_target) {
      low = alpha;
      nu_low = m.poisson_ratio;
    } else {
      high = alpha;
      nu_high = m.poisson_ratio;
    }
  }
  // E scales linearly with c_n at fixed α (ν does not change).
  links.shear_ratio = best_alpha;
  links.normal_modulus = 4.0 * target.mu * target.young_modulus / best.young_modulus;
  result.measured = measure_links();
  result.links = links;
  result.message = "calibrated in " + std::to_string(result.n_evaluations) + " quasi-static measurements on a " +
                   std::string(sample_name(sample_kind)) + " " + format_number(sample_size) + " x " +
                   format_number(sample_size) + " spacing sample of " + std::to_string(n_particles) + " particles";
  result = finish(result, target, tolerance);
  if (!result.success) {
    result.message = "calibration failed: the final parameters miss the target by more than " +
                     format_number(100.0 * tolerance) + " % (enlarge packing.calibration.sample_size): " + result.message;
  }
  return result;
}

CalibrationResult verify_voronoi(const SeedParameters& seeds, double sample_size, const Material& target,
                                 const VoronoiLinkParameters& links, double tolerance, CalibrationSample sample_kind) {
  CalibrationResult result;
  result.sample = sample_kind;
  result.links = links;
  result.measured = measure_calibration_sample(seeds, sample_size, target, links, sample_kind);
  result.n_evaluations = 1;
  result.message = "given parameters measured on a " + std::string(sample_name(sample_kind)) + " " +
                   format_number(sample_size) + " x " + format_number(sample_size) + " spacing sample";
  result = finish(result, target, tolerance);
  if (!result.success) {
    result.message = "calibration failed: the given parameters miss the target by more than " +
                     format_number(100.0 * tolerance) + " % (use mode = \"auto\"): " + result.message;
  }
  return result;
}

}  // namespace cosim::dem
