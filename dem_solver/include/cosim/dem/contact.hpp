#pragma once
// Contact between particles that no intact link joins: particles that were never linked, and the two ends of a
// link that has broken. Each particle is a disc of radius r_i, half the distance to its nearest neighbour in the
// reference configuration (so that no two discs overlap at rest: a lattice's r = a/2). Two discs in contact,
// at current positions p = x + u a distance d apart with overlap δ = r_i + r_j − d > 0, unit normal n from i to
// j and tangent t = (−n_z, n_x), exert on j (and the opposite on i)
//   normal      F_n = k_c δ n                        (repulsion only; energy ½ k_c δ²)
//   tangential  F_t = −k_t s t,  |k_t s| ≤ μ F_n     (Coulomb friction with an elastic stick phase)
// where s is the contact's tangential spring, advanced by the relative tangential displacement each step,
// Δs = (Δ(u_j − u_i))·t; when |k_t s| would exceed μ |F_n| the contact slips: s is set back to ±μ|F_n|/k_t and
// the work μ |F_n| |slip| is dissipated (friction work). The spring's energy ½ k_t s² is stored. Leaving contact
// (δ ≤ 0) resets s. Per unit thickness (2-D): k_c, k_t in Pa, forces in N/m.
//
// Neighbour search: a Verlet list of candidate pairs within r_i + r_j + skin of each other, built from a cell list
// on the current positions and rebuilt when a particle has moved more than skin/2 since the last build, so
// that no pair can come into contact unseen. Pairs joined by a link that is not broken are left out (the link
// acts); when a link breaks its pair is added (add_broken_link). An intact packing therefore has an almost empty
// list, and the search costs a pass over the displacements per step.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/material.hpp"
#include "cosim/dem/packing.hpp"

namespace cosim::dem {

struct ContactLaw {
  double normal_stiffness = 0.0;      ///< k_c, Pa (> 0: contact on)
  double tangential_stiffness = 0.0;  ///< k_t, Pa (> 0)
  double friction = 0.0;              ///< μ ≥ 0
  double skin = 0.0;                  ///< Verlet skin, m (> 0)
  [[nodiscard]] bool enabled() const { return normal_stiffness > 0.0; }
};

/// Mindlin's ratio of tangential to normal contact stiffness, 2(1 − ν)/(2 − ν).
inline double mindlin_tangential_ratio(double poisson_ratio) {
  return 2.0 * (1.0 - poisson_ratio) / (2.0 - poisson_ratio);
}

/// The law with friction coefficient `friction`: k_c the packing's median link kn (a contact as stiff as a link,
/// so the stable step is not lowered by more than the extra neighbours), k_t = k_c · 2(1 − ν)/(2 − ν) (Mindlin's
/// ratio of tangential to normal contact stiffness), skin a tenth of the spacing.
ContactLaw default_contact_law(const Packing& packing, const Material& material, double friction);

class ContactOperator {
 public:
  /// `packing` must outlive the operator (its reference positions and links are used in place). Throws
  /// cosim::Error for a law with a non-positive stiffness or skin, a negative friction coefficient.
  ContactOperator(const Packing& packing, const ContactLaw& law);

  /// Adds the contact forces at displacement `u` (2 per particle) to `force`; updates the tangential springs and
  /// the friction work (a step of the time loop, once per step). `link_state` is the links' LinkState.
  void apply(const double* u, const std::uint8_t* link_state, double* force);
  /// Link `link` has broken: its two particles are candidates from now on.
  void add_broken_link(std::size_t link);
  /// Back to rest: no candidate pairs (the next apply() builds the list), no friction work.
  void reset();

  /// Σ ½ k_c δ² + ½ k_t s² over the contacts of the last apply(), J/m.
  [[nodiscard]] double stored_energy() const { return stored_energy_; }
  /// The work dissipated by sliding so far, J/m.
  [[nodiscard]] double friction_work() const { return friction_work_; }
  /// Pairs in contact (δ > 0) at the last apply().
  [[nodiscard]] std::size_t n_active() const { return n_active_; }
  /// Candidate pairs of the Verlet list.
  [[nodiscard]] std::size_t n_candidates() const { return pairs_.size(); }
  [[nodiscard]] std::size_t n_rebuilds() const { return n_rebuilds_; }
  /// The disc radius of every particle, m.
  [[nodiscard]] const std::vector<double>& radius() const { return radius_; }
  [[nodiscard]] const ContactLaw& law() const { return law_; }
  /// The largest overlap δ / (r_i + r_j) of the last apply().
  [[nodiscard]] double max_relative_overlap() const { return max_relative_overlap_; }

  /// The Verlet list with each pair's spring and last relative displacement, the displacements at the last
  /// build and the friction work, under "<prefix>.*": a continued run is the uninterrupted one bit for bit.
  void save_state(StateArchive& archive, const std::string& prefix) const;
  void load_state(const StateArchive& archive, const std::string& prefix);

 private:
  struct Pair {
    std::int32_t i = 0, j = 0;
    double spring = 0.0;                   ///< s, m
    double previous_x = 0.0, previous_z = 0.0;  ///< u_j − u_i at the previous apply (NaN: not yet seen)
  };
  void rebuild(const double* u, const std::uint8_t* link_state);
  [[nodiscard]] bool linked_intact(std::int32_t i, std::int32_t j, const std::uint8_t* link_state) const;

  const Packing* packing_ = nullptr;
  ContactLaw law_;
  std::vector<double> radius_;
  double max_radius_ = 0.0;
  std::vector<std::size_t> link_offset_;  ///< links of first particle i: [link_offset_[i], link_offset_[i + 1])
  std::vector<Pair> pairs_;               ///< sorted by (i, j) after a rebuild
  std::vector<double> u_at_build_;
  bool built_ = false;
  double stored_energy_ = 0.0;
  double friction_work_ = 0.0;
  double max_relative_overlap_ = 0.0;
  std::size_t n_active_ = 0;
  std::size_t n_rebuilds_ = 0;
};

}  // namespace cosim::dem
