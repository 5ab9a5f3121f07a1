#pragma once
// The DEM physics of one run: packing, link operator, point source and receivers, and the central-difference
// state (translations, and rotations for the normal–shear law). No I/O: the driver (dem_run.hpp) or a
// coupler calls it and decides what to record.
//
// One time step, split where a coupler inserts the multiplier correction (DESIGN §2–3):
//   predict()                      u⁺ = u + dt v + dt²/2 a,  v* = v + dt/2 a   (and θ, ω likewise)
//   compute_free_acceleration()    links break (if past their threshold at u⁺), then ã = M⁻¹(F(t⁺) − K u⁺)
//   (a coupler subtracts M⁻¹ C2ᵀ Λ here)
//   correct()                      v⁺ = v* + dt/2 a⁺, t ← t + dt
// The energy balance kinetic + strain + released − source_work stays at its initial value up to the O(dt²)
// oscillation of central differences; `released` is the strain energy of links at the instant they broke.
//
// On several ranks (an MPI run; decomposition.hpp, docs/DEM.md "MPI"), each rank holds a DemModel of its part
// (part_for_rank): the same steps on its owned particles and their ghosts, one exchange of the ghosts'
// accelerations per step (at the end of compute_free_acceleration, before a coupler would correct them), and
// energies, break events and n_broken() reduced over the ranks in the serial order: the serial run's numbers bit
// for bit (with one thread per rank). Those calls are then collective: every rank makes them, in the same order.
//
// Source spreading and receivers: linear (barycentric) interpolation on the Delaunay triangle of particles
// containing the point (triangulation.hpp); the point force f is applied as weight_k·f on the triangle's three
// particles, the transpose of the receiver interpolation (a force on a particle goes to that particle only).
// A moment tensor M(t) = R(t) T (problem_config.hpp) is applied as the consistent forces F_k = M·∇N_k on the
// triangle's particles, N_k its linear shape functions (constant gradients): their work Σ F_k·u_k = M : ∇u_h
// is the moment against the strain of the linear interpolant u_h of the particle displacements (the weak
// form of the body force −∇·(M δ)). On an edge or a particle, where ∇u_h jumps, the triangles holding the
// point share it in proportion to the angle each subtends there (the limit of a radially symmetric mollified
// Dirac): on a lattice particle, the six triangles around it, i.e. F = M·e_k/(3a) on its six neighbours for
// an explosion. Limitation: the source is as sharp as the packing (one triangle or one particle's star), so it
// stands for a point source only at wavelengths of many spacings; on an irregular packing a thin triangle
// gives large forces (∇N_k ~ 1/height).

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/communicator.hpp"
#include "cosim/common/central_difference.hpp"
#include "cosim/common/material.hpp"
#include "cosim/common/problem_config.hpp"
#include "cosim/dem/contact.hpp"
#include "cosim/dem/link_operator.hpp"
#include "cosim/dem/packing.hpp"
#include "cosim/dem/triangulation.hpp"

namespace cosim::dem {

/// Energies per metre of thickness (J/m).
struct DemEnergy {
  double kinetic = 0.0;      ///< ½ vᵀ M v + ½ ωᵀ I ω
  double strain = 0.0;       ///< ½ Σ kn δn² + ks δs² over intact links
  double contact = 0.0;      ///< stored in the contacts, Σ ½ k_c δ² + ½ k_t s² (contact.hpp; 0 without contact)
  double released = 0.0;     ///< dissipated by failing links: brittle, their strain energy when they broke; softening, Σ D(δm)
  double friction = 0.0;     ///< dissipated by sliding contacts (0 without contact)
  double source_work = 0.0;  ///< ∫ F·v dt of the source (trapezoidal rule in the force on the displacement increments)
  [[nodiscard]] double total_mechanical() const { return kinetic + strain + contact; }
  [[nodiscard]] double balance() const { return kinetic + strain + contact + released + friction - source_work; }
};

/// Time-step limits, seconds.
struct DemTimeStepLimits {
  double cfl_reference = 0.0;  ///< nominal spacing a / vp (the step at Courant number 1)
  double stability = 0.0;      ///< 2 / sqrt(λ_max(M⁻¹K)), λ_max by power iteration from the links
  double guaranteed = 0.0;     ///< 2 / sqrt(Gershgorin bound of λ_max): always stable below this
};

struct BreakEvent {
  std::size_t link = 0;
  std::int32_t first = 0, second = 0;
  double x = 0.0, z = 0.0;  ///< link midpoint, m
  double time = 0.0;        ///< s
  long step = 0;
  FailureMode mode = FailureMode::tension;
};

class DemModel {
 public:
  /// Builds the operator and the source/receiver weights. Throws cosim::Error for a source or receiver
  /// outside the packing (`config_file` names the configuration in messages). The links `elastic_links` never
  /// fail (LinkOperator; with `breaking` on only). `material` sets the CFL reference step (spacing / vp): in a
  /// medium with regions, the fastest one (fastest_material in dem_config.hpp); the packing holds the rest.
  DemModel(Packing packing, const Material& material, const BreakingThresholds& breaking,
           std::optional<PointSource> source, std::vector<Receiver> receivers, const std::string& config_file = "",
           const std::vector<std::size_t>& elastic_links = {});

  ~DemModel();
  DemModel(const DemModel&) = delete;
  DemModel& operator=(const DemModel&) = delete;

  /// This rank's part of the model for a run on `ranks` (decomposition.hpp): its owned particles (a slab of
  /// consecutive particles, balanced by count), their ghosts, its links, the source and receivers it needs, and the
  /// whole model's time-step limits (computed here: the part alone cannot). Every rank calls it on the same whole
  /// model, before set_time_step(); the part then takes set_time_step() and the steps. Throws cosim::Error with
  /// contact on (not supported on more than one rank).
  [[nodiscard]] std::unique_ptr<DemModel> part_for_rank(const Communicator& ranks) const;
  /// Whether this is one rank's part of a decomposed model.
  [[nodiscard]] bool decomposed() const { return part_ != nullptr; }
  /// One line on the decomposition (particles owned and held, links, peers, bytes exchanged per step), per rank,
  /// gathered to every rank (collective); "" when not decomposed.
  [[nodiscard]] std::string describe_decomposition() const;
  /// Whether this rank computes receiver `receiver` (it holds its triangle; each receiver has one such rank; every
  /// receiver when not decomposed). receiver_displacement() is meaningful there only.
  [[nodiscard]] bool records_receiver(std::size_t receiver) const;
  /// The local index of particle `particle` of the whole packing, −1 when this rank does not hold it (not
  /// decomposed: `particle`).
  [[nodiscard]] std::int32_t held_particle(std::size_t particle) const;
  /// Whether this rank owns held particle `local` (computes it; the other holders have it as a ghost).
  [[nodiscard]] bool owns_particle(std::int32_t local) const;
  /// The particles and links of the whole model (the part's own counts are packing().n_particles(), n_links()).
  [[nodiscard]] std::size_t n_particles_total() const;
  [[nodiscard]] std::size_t n_links_total() const;

  [[nodiscard]] DemTimeStepLimits time_step_limits() const;
  /// Sets dt (s) and resets the state to rest at t = 0.
  void set_time_step(double time_step);
  [[nodiscard]] double time_step() const;
  /// Sets displacement/velocity (2 per particle) and, with rotations, θ and ω (1 per particle; may be empty
  /// for zero); recomputes a = M⁻¹(F − K u) without breaking. Call after set_time_step().
  void set_state(const std::vector<double>& displacement, const std::vector<double>& velocity,
                 const std::vector<double>& rotation = {}, const std::vector<double>& angular_velocity = {});

  void predict();
  void compute_free_acceleration();
  void correct();
  void step();

  void set_thread_count(int n_threads) { operator_.set_thread_count(n_threads); }
  [[nodiscard]] int thread_count() const { return operator_.thread_count(); }

  [[nodiscard]] double time() const { return time_; }
  [[nodiscard]] long step_index() const { return step_index_; }
  /// The energies of the whole model (a decomposed model: summed over the ranks in the serial order, bitwise the
  /// serial run's, the same on every rank; collective).
  [[nodiscard]] DemEnergy energy() const;
  [[nodiscard]] std::array<double, 2> receiver_displacement(std::size_t receiver) const;
  [[nodiscard]] const std::vector<Receiver>& receivers() const { return receivers_; }
  /// The links broken so far, in the order they broke (a decomposed model: those this rank owns, with the whole
  /// packing's link and particle indices; gathered_break_events() has them all).
  [[nodiscard]] const std::vector<BreakEvent>& break_events() const { return break_events_; }
  /// Every rank's break events on rank 0, in the serial run's order (step, then link), empty on the others; the
  /// same as break_events() when not decomposed. Collective.
  [[nodiscard]] std::vector<BreakEvent> gathered_break_events() const;
  /// The number of broken links (a decomposed model: of the whole model; collective).
  [[nodiscard]] std::size_t n_broken() const;
  /// What a snapshot shows of the whole model (snapshot.hpp): u and v (2 per particle), every link's state and kn.
  struct Fields {
    std::vector<double> displacement, velocity;
    std::vector<std::uint8_t> link_state;
    std::vector<double> link_stiffness;
  };
  /// The whole model's fields on rank 0 (a decomposed model: each rank's owned particles and links gathered, in
  /// the packing's order; empty on the other ranks; collective); the model's own arrays otherwise.
  [[nodiscard]] Fields gathered_fields() const;
  /// Links kept elastic whose opening (or shear) is past their strength now (LinkOperator::n_elastic_past_strength).
  [[nodiscard]] std::size_t n_elastic_past_strength() const;
  /// Contact between particles no intact link joins, from now on (before set_time_step; contact.hpp). With the
  /// softening law the broken links then no longer act in compression: the contacts take their pairs.
  void enable_contact(const ContactLaw& law);
  /// The contact operator; null without contact.
  [[nodiscard]] const ContactOperator* contact() const { return contact_.get(); }

  /// Throws cosim::Error naming step, time, particle and position when the state is not finite or the
  /// mechanical energy exceeds `energy_bound` (J/m).
  void check_state(double energy_bound) const;
  /// The same with the current energy() already computed (`energy`).
  void check_state(double energy_bound, const DemEnergy& energy) const;

  /// Everything that evolves in time (u, v, a, rotations, forces, link states, break events, the work sums,
  /// t, the step count), under "<prefix>.*", so that a run continued from load_state() is bit for bit the
  /// uninterrupted one. load_state() needs set_time_step() first and checks lengths against this packing.
  void save_state(StateArchive& archive, const std::string& prefix) const;
  void load_state(const StateArchive& archive, const std::string& prefix);

  [[nodiscard]] const Packing& packing() const { return packing_; }
  [[nodiscard]] const LinkOperator& link_operator() const { return operator_; }
  [[nodiscard]] const CentralDifference& integrator() const { return *integrator_; }
  /// The translational acceleration after compute_free_acceleration() (2 per particle): a coupler subtracts
  /// M⁻¹ C2ᵀ Λ here before correct().
  std::vector<double>& acceleration() { return integrator_->acceleration(); }
  [[nodiscard]] const CentralDifference* rotation_integrator() const { return rotations_.get(); }
  [[nodiscard]] const std::vector<double>& inverse_mass() const { return inverse_mass_; }
  [[nodiscard]] const std::vector<double>& internal_force() const { return force_; }
  /// The source weights (particles and barycentric weights); empty without a source or for a moment source.
  [[nodiscard]] const std::optional<TriangleWeights>& source_weights() const { return source_weights_; }
  /// The forces of a moment source per unit R(t) (N per N·m/m), F_k = T·∇N_k, one entry per particle touched
  /// (sorted by particle); empty for a point force or without a source.
  struct NodalForce {
    int particle = 0;
    std::array<double, 2> force{};
  };
  [[nodiscard]] const std::vector<NodalForce>& moment_source_forces() const { return moment_forces_; }
  [[nodiscard]] std::size_t memory_bytes() const;

 private:
  struct RankPart;  // the decomposed model's own state (dem_model.cpp)
  /// The part of `whole` that `layout` holds (part_for_rank).
  DemModel(const DemModel& whole, std::unique_ptr<RankPart> part, Packing packing);
  void accelerations_from_forces(double time);
  /// A decomposed model's energy(): sums continued from rank to rank, and the released energies listed per step.
  [[nodiscard]] DemEnergy part_energy() const;
  /// Whether this rank computes the source's work (it holds all the source's particles; every run when not
  /// decomposed).
  [[nodiscard]] bool computes_source_work() const;

  Packing packing_;
  Material material_;
  LinkOperator operator_;
  std::unique_ptr<ContactOperator> contact_;
  std::unique_ptr<CentralDifference> integrator_;
  std::unique_ptr<CentralDifference> rotations_;  ///< θ, ω, α for the normal–shear law
  std::vector<double> inverse_mass_, inverse_inertia_;
  std::vector<double> force_, moment_;
  std::optional<PointSource> source_;
  std::optional<TriangleWeights> source_weights_;  ///< point force
  std::vector<NodalForce> moment_forces_;          ///< moment source
  std::vector<Receiver> receivers_;
  std::vector<TriangleWeights> receiver_weights_;
  std::vector<BreakEvent> break_events_;

  std::array<double, 2> source_increment_{};  ///< point force: interpolated u⁺ − u at the source
  double moment_increment_ = 0.0;             ///< moment source: Σ_k T·∇N_k · (u⁺ − u)_k
  double source_force_previous_ = 0.0;
  double source_work_ = 0.0;
  double released_ = 0.0;
  double time_ = 0.0;
  long step_index_ = 0;
  std::unique_ptr<RankPart> part_;  ///< null unless this is one rank's part of a decomposed model
};

}  // namespace cosim::dem
