#pragma once
// The internal-force operator of a packing: applies −K u with optional brittle breaking (link_kernels.hpp) to
// the packing's link arrays (structure of arrays, sorted by first particle), which it does not copy: the
// packing must outlive the operator and keep its links. It owns what evolves (the link states, and copies of
// the stiffnesses for a breakable operator, since breaking zeroes them) and the thread partition.
//
// Parallel accumulation without atomics: the links are split into one contiguous chunk per thread at particle
// boundaries (chunks balanced by link count); a thread owns the particles of its chunk and writes forces of
// second particles beyond its block into a small private halo (about two rows of particles), added to the
// next block after the chunk loop. The result is deterministic for a given thread count.

#include <cstdint>
#include <limits>
#include <vector>

#include "cosim/dem/link_kernels.hpp"
#include "cosim/dem/packing.hpp"

namespace cosim::dem {

/// How links fail: brittle (a critical strain, in tension and, for Voronoi links, in shear; or, for Voronoi
/// links, a Mohr–Coulomb envelope with a tension cut-off on the link's stresses), or by linear softening in
/// tension (central links: link_kernels.hpp; the link parameters from the material's strength and fracture
/// energy: fracture.hpp). None: links never fail.
struct BreakingThresholds {
  double normal_strain = std::numeric_limits<double>::infinity();  ///< brittle: critical δn / l (tension), > 0
  double shear_strain = std::numeric_limits<double>::infinity();   ///< brittle: critical |δs| / l, > 0
  double peak_force = 0.0;                                         ///< softening, lattice: F0, N/m, > 0
  // softening, normal–shear links: F0 = tensile_stress × the link's section (fracture.hpp)
  double final_opening = std::numeric_limits<double>::infinity();  ///< softening: δf, m (finite: softening on)
  double tensile_stress = std::numeric_limits<double>::infinity();  ///< Mohr–Coulomb: σt on the section, Pa, > 0
  double cohesion = std::numeric_limits<double>::infinity();        ///< Mohr–Coulomb: c, Pa (finite: on), > 0
  double friction_tangent = 0.0;                                    ///< Mohr–Coulomb: tan φ, ≥ 0
  [[nodiscard]] bool softening() const { return final_opening < std::numeric_limits<double>::infinity(); }
  [[nodiscard]] bool mohr_coulomb() const { return cohesion < std::numeric_limits<double>::infinity(); }
  [[nodiscard]] bool enabled() const {
    return normal_strain < std::numeric_limits<double>::infinity() ||
           shear_strain < std::numeric_limits<double>::infinity() || softening() || mohr_coulomb();
  }
};

/// How a link failed: in tension (mode I: the critical elongation or the tensile strength, or softening to the
/// final opening) or in shear (mode II: the critical shear displacement, or the Mohr–Coulomb envelope, of the
/// normal–shear law).
enum class FailureMode : std::uint8_t { tension = 1, shear = 2 };

/// Sets flush-to-zero and denormals-are-zero (x86 MXCSR) on the calling thread and on every OpenMP thread.
/// Ahead of a wavefront, explicit schemes leave displacements decaying to ~1e-308: subnormal arithmetic is
/// 10-100x slower and made a Lamb run 5x slower. Values below 2.2e-308 become 0, far below any physical signal.
/// Called by the drivers (run_dem, dem_bench); a no-op on other architectures.
void flush_denormals_to_zero();

class LinkOperator {
 public:
  /// `packing` must outlive the operator, unchanged (its link arrays are used in place). The links `elastic`
  /// (indices) never fail: state kElastic (breakable operators only; the snap-back check of the softening law
  /// skips them, since they never soften).
  LinkOperator(const Packing& packing, const BreakingThresholds& thresholds, const std::vector<std::size_t>& elastic = {});
  LinkOperator(Packing&&, const BreakingThresholds&, const std::vector<std::size_t>& = {}) = delete;  // would dangle
  // Neither copied nor moved: it refers to its packing by address (a DemModel holds both, so it is neither).
  LinkOperator(const LinkOperator&) = delete;
  LinkOperator& operator=(const LinkOperator&) = delete;

  /// Threads used by apply(); 0 means the OpenMP maximum. Tiny problems (< 20000 links per thread) use fewer.
  void set_thread_count(int n_threads);
  [[nodiscard]] int thread_count() const { return n_threads_; }

  /// force = −K u (2 per particle, interleaved) and, with rotations, moment (1 per particle). With
  /// `check_breaking`, links past their threshold break first (see link_kernels.hpp). `theta`/`moment` are
  /// ignored for the central law.
  BreakTally apply(const double* u, const double* theta, double* force, double* moment, bool check_breaking);
  /// The same without breaking (the links are not modified): force = −K u, moment.
  void apply_linear(const double* u, const double* theta, double* force, double* moment) const;

  /// ½ Σ kn δn² + ks δs², J/m.
  [[nodiscard]] double strain_energy(const double* u, const double* theta) const;
  /// Σ kn δn² + ks δs² of links [begin, end) added in order to `sum` (twice their strain energy; one thread):
  /// over [0, n_links()) from 0 it is 2 × strain_energy() with one thread, bit for bit (link_strain_energy_sum).
  [[nodiscard]] double strain_energy_sum(const double* u, const double* theta, std::size_t begin, std::size_t end,
                                         double sum) const;

  /// From now on apply() also lists, in link order, every energy the links from `first_link` on release
  /// (link_kernels.hpp, release()): a decomposed run sums its ranks' lists in the serial order.
  void list_released_energies(std::size_t first_link);
  /// The energies listed by the last apply() (J/m), in link order; empty unless list_released_energies() was called.
  [[nodiscard]] const double* released_terms() const { return released_terms_.data(); }
  [[nodiscard]] std::size_t n_released_terms() const { return n_released_terms_; }
  /// Diagonal of K (2 per particle) and of its rotational block (1 per particle): for Jacobi preconditioning
  /// and the Gershgorin bound.
  void diagonal(std::vector<double>& translation, std::vector<double>& rotation) const;
  /// Gershgorin bound on λ_max(M⁻¹K) from the link stiffnesses (rad²/s²), given 1/m and 1/I.
  [[nodiscard]] double gershgorin_bound(const std::vector<double>& inverse_mass,
                                        const std::vector<double>& inverse_inertia) const;

  /// The links that never fail (the constructor's `elastic`, or restored by set_states).
  [[nodiscard]] const std::vector<std::size_t>& elastic_links() const { return elastic_; }
  /// Links kept elastic that are past the point where they would start to fail: an opening beyond δ0 = F0/kn0
  /// (softening), beyond ε_n l or a shear beyond ε_s l, or outside the Mohr–Coulomb envelope (brittle). 0 when
  /// nothing is kept elastic.
  [[nodiscard]] std::size_t n_elastic_past_strength(const double* u, const double* theta) const;
  /// Which criterion link `l` (just broken, at displacement u) met: tension when its elongation is past the
  /// critical one or its normal stress past σt (always with softening or central links), shear otherwise.
  [[nodiscard]] FailureMode failure_mode(std::size_t l, const double* u) const;
  /// Links broken since the previous call (state kNewlyBroken), marked kBroken.
  std::vector<std::size_t> collect_new_breaks();
  [[nodiscard]] std::size_t n_broken() const { return n_broken_; }
  /// Restores every link's state (kIntact, kNewlyBroken, kBroken, kElastic), e.g. from a checkpoint; recounts
  /// n_broken().
  /// With softening, also each link's largest opening δm (`max_opening`, m; its stiffness follows from it) and,
  /// for normal–shear links, its shear displacement at the previous step (`previous_shear`, m).
  void set_states(const std::vector<std::uint8_t>& states, const std::vector<double>& max_opening = {},
                  const std::vector<double>& previous_shear = {});
  /// Softening normal–shear links: sets their previous δs to that of (u, θ) (a state set from outside, so that its
  /// first step's shear release is the integration's); a no-op otherwise.
  void remember_shear(const double* u, const double* theta);
  /// Softening normal–shear links only: δs at the previous breaking call, m (empty otherwise).
  [[nodiscard]] const std::vector<double>& previous_shear() const { return previous_shear_; }
  /// Softening only: the largest opening of every link so far, m (δ0 for a link still on its elastic branch).
  [[nodiscard]] const std::vector<double>& max_opening() const { return max_opening_; }
  /// Softening only: the energy dissipated by the links' normal springs, Σ F0 δf (δm − δ0) / (2 (δf − δ0)), J/m
  /// (normal–shear links also give up their shear energy as they damage, which the kernels' tally adds).
  [[nodiscard]] double dissipated_energy() const;
  [[nodiscard]] bool softening() const { return thresholds_.softening(); }
  /// Softening: whether broken links still act in compression (true by default; false when a contact operator
  /// takes their pairs).
  void set_broken_act_in_compression(bool on) { broken_act_in_compression_ = on; }

  [[nodiscard]] bool has_rotations() const { return has_rotations_; }
  [[nodiscard]] bool breakable() const { return thresholds_.enabled(); }
  [[nodiscard]] const BreakingThresholds& thresholds() const { return thresholds_; }
  [[nodiscard]] std::size_t n_links() const { return n_links_; }
  [[nodiscard]] std::size_t n_particles() const { return n_particles_; }
  [[nodiscard]] const std::vector<std::int32_t>& first() const { return packing_->first; }
  [[nodiscard]] const std::vector<std::int32_t>& second() const { return packing_->second; }
  [[nodiscard]] const std::vector<std::uint8_t>& state() const { return state_; }
  /// Current kn of every link (0 once broken).
  [[nodiscard]] const std::vector<double>& normal_stiffness() const {
    return breakable() ? kn_ : packing_->normal_stiffness;
  }
  /// Heap memory the operator owns (not the packing's link arrays), bytes.
  [[nodiscard]] std::size_t memory_bytes() const;

 private:
  [[nodiscard]] LinkArrays view() const;
  void partition(int n_threads);
  BreakTally accumulate(const double* u, const double* theta, double* force, double* moment, bool breaking) const;

  const Packing* packing_ = nullptr;
  std::size_t n_particles_ = 0;
  std::size_t n_links_ = 0;
  bool has_rotations_ = false;
  BreakingThresholds thresholds_;
  std::vector<double> kn_, ks_;       // breakable only: the stiffnesses, zeroed as links break
  std::vector<std::uint8_t> state_;
  std::vector<double> max_opening_;   // softening only: δm per link
  std::vector<double> peak_force_;    // softening only: F0 per link
  std::vector<double> previous_shear_;  // softening normal–shear links only: δs at the previous breaking call
  std::size_t n_broken_ = 0;
  std::vector<std::size_t> elastic_;  // the links marked kElastic
  bool broken_act_in_compression_ = true;

  int n_threads_ = 1;
  std::vector<std::int32_t> particle_begin_;  ///< n_threads + 1 block boundaries
  std::vector<std::size_t> link_begin_;       ///< n_threads + 1 chunk boundaries
  std::vector<std::int32_t> halo_size_;       ///< particles past the block touched by each chunk
  mutable std::vector<std::vector<double>> halo_force_, halo_moment_;  // scratch of accumulate()
  mutable std::vector<BreakTally> tallies_;
  // list_released_energies(): slots for the listed releases (terms_per_link_ per link, each chunk writing from its
  // first link's slots), how many the last apply() listed, and the first link listed.
  mutable std::vector<double> released_terms_;  // scratch of accumulate()
  std::size_t terms_per_link_ = 0;
  std::size_t n_released_terms_ = 0;
  std::size_t log_from_ = std::numeric_limits<std::size_t>::max();
};

}  // namespace cosim::dem
