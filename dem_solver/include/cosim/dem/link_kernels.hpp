#pragma once
// Link kernels of the discrete-element model: pure functions over contiguous arrays (no I/O, no allocation).
//
// Small-displacement link law (u: particle displacements, θ: rotations, n = (nx, nz) the unit vector from the
// first particle i to the second j in the reference configuration, t = (−nz, nx), h = l/2):
//   normal elongation   δn = (u_j − u_i)·n
//   shear displacement  δs = (u_j − u_i)·t − h (θ_i + θ_j)   (relative displacement at the link midpoint;
//                                                          zero for a rigid rotation)
//   energy  ½ kn δn² + ½ ks δs²
//   force on i  f = kn δn n + ks δs t  (and −f on j);  moment on i and on j  h ks δs.
// Brittle failure: an intact link whose δn exceeds its critical elongation ε_n l (tension only) or whose |δs|
// exceeds its critical shear displacement ε_s l breaks: its stiffnesses are set to zero, its state to
// kNewlyBroken (a link that is not intact, broken or kept elastic, is never checked), and its strain energy at that instant is
// returned as released.
// Mohr–Coulomb (normal–shear links, LinkArrays::section set): the link's stresses on its section s (the shared
// Voronoi edge), σ = kn δn / s (tension > 0) and τ = ks |δs| / s, against a tension cut-off and a shear envelope:
//   tension  σ > σt;    shear  τ > c − σ tan φ   (compression raises the shear strength; tension lowers it),
// brittle as above; the mode (1 tension, 2 shear) is what brittle_failure() returns.
//
// Linear softening (LinkArrays::max_opening set; central links, and normal–shear links whose shear spring is
// damaged with the normal one): a link carries kn δn up to the peak force F0 at
// the onset opening δ0 = F0 / kn0, then a force falling linearly to zero at the final opening δf, unloading and
// reloading along the secant to the origin (damage): with the largest opening δm reached so far,
//   kn = F0 (δf − δm) / ((δf − δ0) δm)   for δ0 < δm < δf,   kn = 0 (broken) once δm ≥ δf;
// in compression (δn < 0) the undamaged kn0 acts, broken or not (the faces of a crack in contact; with contact on,
// contact.hpp takes the broken ones). The energy
// dissipated by a link, D(δm) = F0 δf (δm − δ0) / (2 (δf − δ0)), the area under the force–opening envelope up
// to δm minus the energy the secant can give back, is returned as released as δm grows: ½ F0 δf once broken.
//
// Accumulation without atomics: the caller gives each thread a contiguous block of particles
// [.., own_end) and the links whose first particle is in it (links are sorted by first particle). A link's
// second particle j ≥ own_end belongs to the next block: its contribution goes to `halo` at j − own_end, and
// the caller adds the halos after a barrier. The returned arrays hold the internal force −K u (N/m).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace cosim::dem {

/// kElastic: a link that is never checked, whatever its opening (in a coupled run, the links of the bridging band,
/// where the DEM shares the medium with a model that cannot fail: docs/COUPLING.md, "Fracture and the band").
enum LinkState : std::uint8_t { kIntact = 0, kNewlyBroken = 1, kBroken = 2, kElastic = 3 };

/// Structure-of-arrays view of the links (sorted by `first`, first < second). The geometry is the packing's
/// (one copy); h = l/2 and the critical values ε l are formed where they are used.
struct LinkArrays {
  const std::int32_t* first = nullptr;
  const std::int32_t* second = nullptr;
  const double* nx = nullptr;
  const double* nz = nullptr;
  const double* length = nullptr;        ///< l, m (normal–shear law, breaking)
  double* kn = nullptr;                  ///< normal stiffness, Pa (N/m per m of thickness); written on breaking only
  double* ks = nullptr;                  ///< shear stiffness, Pa (normal–shear law only); written on breaking only
  double normal_strain = std::numeric_limits<double>::infinity();  ///< critical elongation / l (+∞: unbreakable)
  double shear_strain = std::numeric_limits<double>::infinity();   ///< critical |shear displacement| / l
  std::uint8_t* state = nullptr;         ///< LinkState (breaking only)
  // Mohr–Coulomb (normal–shear law; section null: off):
  const double* section = nullptr;       ///< s, m: the link's section (shared Voronoi edge)
  double tensile_stress = std::numeric_limits<double>::infinity();  ///< σt, Pa
  double cohesion = std::numeric_limits<double>::infinity();        ///< c, Pa
  double friction_tangent = 0.0;                                    ///< tan φ
  // Linear softening (all null/zero for brittle breaking):
  const double* initial_kn = nullptr;    ///< kn0, the undamaged stiffness, Pa
  const double* initial_ks = nullptr;    ///< ks0 (normal–shear law): the shear spring is damaged as kn/kn0
  double* max_opening = nullptr;         ///< δm, the largest opening so far, m (initially δ0 = F0 / kn0)
  const double* peak_force = nullptr;    ///< F0 of each link, N/m
  double* previous_shear = nullptr;      ///< normal–shear: δs at the previous breaking call, m (written then)
  double final_opening = 0.0;            ///< δf, m
  /// Softening: a broken link still pushes back in compression with kn0 (crack faces in contact); false when
  /// the contact operator (contact.hpp) takes the broken links' pairs.
  bool broken_act_in_compression = true;
  // The list of released energies, term by term (release()): null and SIZE_MAX, off.
  double* released_terms = nullptr;      ///< J/m, written from slot 0 of the call on
  std::size_t log_from = std::numeric_limits<std::size_t>::max();  ///< the first link whose releases are listed
};

struct BreakTally {
  double released_energy = 0.0;  ///< J/m
  std::int64_t n_broken = 0;
  std::size_t n_terms = 0;       ///< released energies listed in LinkArrays::released_terms (see release())
};

/// Adds the energy `energy` (J/m) released by link l to the tally and, for the links from LinkArrays::log_from
/// on, lists it in released_terms (one slot per release; the caller sizes it: at most two releases per link
/// and call). A decomposed run (dem_model.hpp, docs/DEM.md "MPI") sums the listed terms of all ranks in the
/// serial order, so its `released` is the serial run's bit for bit. Off by default (log_from = SIZE_MAX).
inline void release(const LinkArrays& links, std::size_t l, double energy, BreakTally& tally) {
  tally.released_energy += energy;
  if (l >= links.log_from) links.released_terms[tally.n_terms++] = energy;
}

/// Linear softening of link l at an opening dn beyond its largest so far (see the top of this file): updates δm,
/// kn and the state; adds the dissipated energy to the tally.
inline void soften_link(const LinkArrays& links, std::size_t l, double dn, BreakTally& tally) {
  const double f0 = links.peak_force[l];
  const double df = links.final_opening;
  const double d0 = f0 / links.initial_kn[l];
  const double reached = dn < df ? dn : df;
  release(links, l, f0 * df * (reached - links.max_opening[l]) / (2.0 * (df - d0)), tally);
  links.max_opening[l] = reached;
  if (reached >= df) {
    links.kn[l] = 0.0;
    links.state[l] = kNewlyBroken;
    ++tally.n_broken;
  } else {
    links.kn[l] = f0 * (df - reached) / ((df - d0) * reached);
  }
}

/// Whether normal–shear link l at (δn, δs), with stiffnesses kn, ks, is past its brittle strength: 0 not, 1 in
/// tension (δn beyond ε_n l, or σ beyond σt), 2 in shear (|δs| beyond ε_s l, or τ beyond the Mohr–Coulomb
/// envelope). The values are FailureMode's (link_operator.hpp).
inline std::uint8_t brittle_failure(const LinkArrays& links, std::size_t l, double dn, double ds, double kn, double ks) {
  if (dn > links.normal_strain * links.length[l]) return 1;
  if (std::abs(ds) > links.shear_strain * links.length[l]) return 2;
  if (links.section == nullptr) return 0;
  const double s = links.section[l];
  const double normal_force = kn * dn;  // σ s
  if (normal_force > links.tensile_stress * s) return 1;
  if (ks * std::abs(ds) > links.cohesion * s - normal_force * links.friction_tangent) return 2;
  return 0;
}

#if defined(__GNUC__) || defined(__clang__)
#define COSIM_RESTRICT __restrict__
#else
#define COSIM_RESTRICT
#endif

/// Central springs: adds the internal forces of links [begin, end) to `force` (2 per particle, interleaved)
/// or, for second particles ≥ own_end, to `halo` (kHalo; without it every second particle must be < own_end).
/// With kBreakable, checks δn against the critical elongation, or (kSoftening) softens the links opened past
/// their largest opening; kSoftening also gives compressed links their undamaged stiffness.
template <bool kBreakable, bool kHalo, bool kSoftening = false>
inline BreakTally accumulate_central(const LinkArrays& links, std::size_t begin, std::size_t end,
                                     const double* COSIM_RESTRICT u, double* COSIM_RESTRICT force,
                                     std::int32_t own_end, double* COSIM_RESTRICT halo) {
  BreakTally tally;
  const std::int32_t* COSIM_RESTRICT first = links.first;
  const std::int32_t* COSIM_RESTRICT second = links.second;
  const double* COSIM_RESTRICT nx = links.nx;
  const double* COSIM_RESTRICT nz = links.nz;
  double* COSIM_RESTRICT kn = links.kn;
  // kSoftening: LinkOperator::accumulate has checked that the view holds initial_kn and max_opening.
  for (std::size_t l = begin; l < end; ++l) {
    const std::int32_t i = first[l];
    const std::int32_t j = second[l];
    const double dn = (u[2 * j] - u[2 * i]) * nx[l] + (u[2 * j + 1] - u[2 * i + 1]) * nz[l];
    if constexpr (kBreakable && kSoftening) {
      if (links.state[l] == kIntact && dn > links.max_opening[l]) soften_link(links, l, dn, tally);
    } else if constexpr (kBreakable) {
      if (links.state[l] == kIntact && dn > links.normal_strain * links.length[l]) {
        release(links, l, 0.5 * kn[l] * dn * dn, tally);
        ++tally.n_broken;
        kn[l] = 0.0;
        links.state[l] = kNewlyBroken;
      }
    }
    double stiffness = kn[l];
    if constexpr (kSoftening) {
      if (dn < 0.0 && (kn[l] > 0.0 || links.broken_act_in_compression)) stiffness = links.initial_kn[l];
    }
    const double f = stiffness * dn;
    const double fx = f * nx[l];
    const double fz = f * nz[l];
    force[2 * i] += fx;
    force[2 * i + 1] += fz;
    if constexpr (kHalo) {
      double* target = j < own_end ? force + 2 * static_cast<std::ptrdiff_t>(j)
                                   : halo + 2 * static_cast<std::ptrdiff_t>(j - own_end);
      target[0] -= fx;
      target[1] -= fz;
    } else {
      force[2 * j] -= fx;
      force[2 * j + 1] -= fz;
    }
  }
  return tally;
}

/// Normal and shear springs with rotations: forces (2 per particle) and moments (1 per particle). With
/// kSoftening the normal spring softens as the central one does (soften_link) and the shear spring with it,
/// ks = ks0 kn/kn0 (one damage for the link), and the shear energy the drop gives up is dissipated too
/// (released), as ½ (ks_before − ks) δs⁻ δs⁺ with δs⁻ the previous step's: the energy the time integration sees
/// (the step's work ½ (F⁻ + F⁺)·Δu less the change of ½ ks δs²; with ½ (ks_before − ks) δs⁺² instead the budget
/// drifts at first order in dt); in compression the undamaged kn0 acts.
template <bool kBreakable, bool kSoftening = false>
inline BreakTally accumulate_normal_shear(const LinkArrays& links, std::size_t begin, std::size_t end,
                                          const double* u, const double* theta, double* force, double* moment,
                                          std::int32_t own_end, double* halo_force, double* halo_moment) {
  BreakTally tally;
  for (std::size_t l = begin; l < end; ++l) {
    const std::int32_t i = links.first[l];
    const std::int32_t j = links.second[l];
    const double n_x = links.nx[l];
    const double n_z = links.nz[l];
    const double h = 0.5 * links.length[l];
    const double dux = u[2 * j] - u[2 * i];
    const double duz = u[2 * j + 1] - u[2 * i + 1];
    const double dn = dux * n_x + duz * n_z;
    const double ds = -dux * n_z + duz * n_x - h * (theta[i] + theta[j]);
    if constexpr (kBreakable && kSoftening) {
      if (links.state[l] == kIntact && dn > links.max_opening[l]) {
        const double ks_before = links.ks[l];
        soften_link(links, l, dn, tally);
        links.ks[l] = links.initial_ks[l] * (links.kn[l] / links.initial_kn[l]);
        release(links, l, 0.5 * (ks_before - links.ks[l]) * links.previous_shear[l] * ds, tally);
      }
      links.previous_shear[l] = ds;
    } else if constexpr (kBreakable) {
      if (links.state[l] == kIntact && brittle_failure(links, l, dn, ds, links.kn[l], links.ks[l]) != 0) {
        release(links, l, 0.5 * (links.kn[l] * dn * dn + links.ks[l] * ds * ds), tally);
        ++tally.n_broken;
        links.kn[l] = 0.0;
        links.ks[l] = 0.0;
        links.state[l] = kNewlyBroken;
      }
    }
    double normal_stiffness = links.kn[l];
    if constexpr (kSoftening) {
      if (dn < 0.0 && (links.kn[l] > 0.0 || links.broken_act_in_compression)) normal_stiffness = links.initial_kn[l];
    }
    const double fn = normal_stiffness * dn;
    const double fs = links.ks[l] * ds;
    const double fx = fn * n_x - fs * n_z;
    const double fz = fn * n_z + fs * n_x;
    const double m = h * fs;
    force[2 * i] += fx;
    force[2 * i + 1] += fz;
    moment[i] += m;
    if (j < own_end) {
      force[2 * j] -= fx;
      force[2 * j + 1] -= fz;
      moment[j] += m;
    } else {
      const std::ptrdiff_t k = j - own_end;
      halo_force[2 * k] -= fx;
      halo_force[2 * k + 1] -= fz;
      halo_moment[k] += m;
    }
  }
  return tally;
}

/// Σ (kn δn² + ks δs²) of links [begin, end) added one link at a time to `sum` (twice the strain energy, J/m):
/// continued from one range to the next it gives the sum over both in the order of a single pass (a decomposed
/// run continues the sum from rank to rank: Communicator::fold_in_rank_order). `theta` may be null (central law).
inline double link_strain_energy_sum(const LinkArrays& links, std::size_t begin, std::size_t end, const double* u,
                                     const double* theta, double sum) {
  double energy = sum;
  for (std::size_t l = begin; l < end; ++l) {
    const std::int32_t i = links.first[l];
    const std::int32_t j = links.second[l];
    const double dux = u[2 * j] - u[2 * i];
    const double duz = u[2 * j + 1] - u[2 * i + 1];
    const double dn = dux * links.nx[l] + duz * links.nz[l];
    const bool compressed = links.initial_kn != nullptr && dn < 0.0 && (links.kn[l] > 0.0 || links.broken_act_in_compression);
    energy += (compressed ? links.initial_kn[l] : links.kn[l]) * dn * dn;
    if (theta != nullptr) {
      const double ds = -dux * links.nz[l] + duz * links.nx[l] - 0.5 * links.length[l] * (theta[i] + theta[j]);
      energy += links.ks[l] * ds * ds;
    }
  }
  return energy;
}

/// Strain energy ½ Σ (kn δn² + ks δs²) of links [begin, end), J/m. `theta` may be null (central law).
inline double link_strain_energy(const LinkArrays& links, std::size_t begin, std::size_t end, const double* u,
                                 const double* theta) {
  return 0.5 * link_strain_energy_sum(links, begin, end, u, theta, 0.0);
}

}  // namespace cosim::dem
