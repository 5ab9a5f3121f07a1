#pragma once
// The SEM physics of one run: mesh, operator, point source and receivers, and the central-difference state.
// No I/O and no transport: the driver (sem_run.hpp) or a coupler calls it and decides what to record.
//
// One time step, split where a coupler inserts the multiplier correction (DESIGN §2–3):
//   predict()                      u⁺ = u + dt v + dt²/2 a,  v* = v + dt/2 a
//   compute_free_acceleration()    ã = M⁻¹(F(t⁺) − K u⁺), and on the Stacey dofs
//                                  ã = (F − K u⁺ − C_abs v*) / (M + dt/2 C_abs)  (damping implicit in v⁺)
//   (a coupler subtracts M⁻¹ C1ᵀ Λ here)
//   correct()                      v⁺ = v* + dt/2 a⁺, t ← t + dt
// step() runs the three in order. Work terms for the energy balance are accumulated every step on the few
// degrees of freedom they involve (source and absorbing edges), as force·(u⁺ − u) with the trapezoidal rule.
//
// Sources (problem_config.hpp): a point force f(t) at x_s is spread by the basis, F_g = φ_g(x_s) f(t); a
// moment tensor M(t) = R(t) T at x_s by the basis gradients, F_g = M(t)·∇φ_g(x_s) (the weak form of the body
// force −∇·(M δ), whose work Σ F_g·u_g = M : ∇u(x_s) is the moment against the strain at the source; on an
// element edge or vertex ∇φ_g is the angle-weighted mean of the one-sided gradients, mesh.hpp). The moment
// source is as sharp as one element: it stands for a point source at wavelengths of a few elements and more.
//
// Memory traffic. The displacement update of predict() is carried out by the element sweep of
// compute_free_acceleration() (ElasticOperator::sweep_time_step: each point is predicted when the sweep first
// touches it), so between predict() and compute_free_acceleration() the state still reads as the start of the
// step; step() also fuses the velocity correction into the sweep. K u is not stored: the strain energy is the
// sum of the elements' u_eᵀ K_e u_e, which the sweep returns per block.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cosim/common/checkpoint.hpp"
#include "cosim/common/central_difference.hpp"
#include "cosim/common/partition_of_unity.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/common/sparse_triplets.hpp"
#include "cosim/common/problem_config.hpp"
#include "cosim/sem/elastic_operator.hpp"
#include "cosim/sem/interface_rows.hpp"
#include "cosim/sem/local_time_stepping.hpp"
#include "cosim/sem/mesh.hpp"
#include "cosim/sem/mesh_partition.hpp"
#include "cosim/common/material_model.hpp"
#include "cosim/sem/sem_config.hpp"

namespace cosim::sem {

/// Energies per metre of thickness (J/m). total_mechanical() = kinetic + strain; the balance
/// kinetic + strain + absorbed − source_work stays equal to its initial value to O(dt²).
struct SemEnergy {
  double kinetic = 0.0;      ///< ½ vᵀ M v
  double strain = 0.0;       ///< ½ uᵀ K u
  double absorbed = 0.0;     ///< work done on the absorbing edges, ∫ vᵀ C_abs v dt ≥ 0
  double source_work = 0.0;  ///< work done by the source, ∫ F·v dt (force or moment tensor)
  [[nodiscard]] double total_mechanical() const { return kinetic + strain; }
  [[nodiscard]] double balance() const { return kinetic + strain + absorbed - source_work; }
};

/// Time-step limits of a model, seconds.
struct TimeStepLimits {
  double cfl_reference = 0.0;  ///< smallest GLL spacing / vp (the step at Courant number 1)
  /// 2 / sqrt(λ_max(M⁻¹K)), central difference without damping: by 200 power iterations (good to ~1e-6 of
  /// λ_max), kept to 30 leading bits and rounded down (9e-10 at most), so that the step a coupled run derives
  /// from it is the same on any number of MPI ranks (the closing sums differ there in their last bits).
  double stability = 0.0;
};

/// What the coupled problem adds to a standalone SEM model.
struct SemCouplingOptions {
  /// The bridging zone. Point receiver (the SEM around the patch): the patch is checked against the mesh,
  /// elements lying entirely in its DEM-only region are removed (the SEM's hole, overlap_hole.hpp; from the
  /// structured mesher's or a Gmsh mesh) and α1 weights the mass and stiffness integrands at every GLL point.
  /// Point owner (the SEM is the patch P, patch_coupling.hpp): no hole, α2 = 1 − α1 weights them instead.
  std::optional<PartitionOfUnity> overlap;
  protocol::Role role = protocol::Role::point_receiver;
  /// [coupling] time_step_ratio is not 1: the coupled run may ask the SEM to take steps of its own (local time
  /// stepping, the fine region around the interface at the level step), so it reports its coarse stable step.
  bool local_time_stepping = false;
};

class SemModel {
 public:
  /// Builds the mesh, the operator and the source/receiver interpolation. Throws cosim::Error for a source
  /// or receiver outside the mesh (or in the hole).
  ///
  /// With `ranks` of more than one rank (an MPI run), this rank's model is its part of the mesh with a halo
  /// (mesh_partition.hpp): every step ends by copying the ghost points from their owners, the energies and time
  /// step limits are reduced over the ranks (collectives: every rank calls energy(), time_step_limits(),
  /// check_state() at the same steps), the source is on the one rank that holds its elements, and each receiver
  /// is recorded by one rank (receiver_rank()). The results equal the serial run's bit for bit (seismograms) and
  /// to round-off (energies, summed in another order). A coupled point receiver (the SEM with the hole) runs so
  /// too: each interface point's row is computed by the rank owning the element the serial run interpolates in,
  /// gathered to rank 0, and every rank applies the whole Λ to the points it holds, in the serial order (the
  /// coupling methods below are then collective). Checkpoints are per rank (save_state of this rank's part).
  explicit SemModel(const SemConfig& config, const SemCouplingOptions& coupling = {},
                    const Communicator* ranks = nullptr);

  /// The CFL reference step and the exact central-difference limit (power iteration, ~0.1–1 s to compute).
  [[nodiscard]] TimeStepLimits time_step_limits() const;
  /// Sets dt (s) and resets the state to rest at t = 0.
  void set_time_step(double time_step);
  [[nodiscard]] double time_step() const;

  /// Sets the state at the current time to displacement u and velocity v (n_dofs() entries each, m and
  /// m/s) and recomputes a = M⁻¹(F − K u − C_abs v). Call after set_time_step().
  void set_state(const std::vector<double>& displacement, const std::vector<double>& velocity);

  void predict();
  void compute_free_acceleration();
  void correct();
  void step();

  [[nodiscard]] double time() const { return time_; }
  [[nodiscard]] long step_index() const { return step_index_; }
  /// Energies at the current time (costs two dot products over the mesh).
  [[nodiscard]] SemEnergy energy() const;
  /// Displacement (ux, uz) at receiver i, m.
  [[nodiscard]] std::array<double, 2> receiver_displacement(std::size_t receiver) const;
  [[nodiscard]] const std::vector<Receiver>& receivers() const { return receivers_; }

  /// The nodal forces of a moment source per unit R(t) (N per N·m/m): F_g = T·∇φ_g(x_s), one entry per GLL
  /// point g touched; empty for a point force or without a source.
  struct NodalForce {
    int point = 0;
    std::array<double, 2> force{};
  };
  [[nodiscard]] const std::vector<NodalForce>& moment_source_forces() const { return moment_forces_; }

  // ---- coupling (DESIGN §2; seed eqs. 14-15) -------------------------------------------------------------
  /// True when (x, z) lies in the (holed) mesh: what the point owner's CoverageQuery asks.
  [[nodiscard]] bool covers(double x, double z) const;
  /// covers() at each point: 1 or 0 per point (MPI: a collective; 1 where any rank's part covers it).
  [[nodiscard]] std::vector<std::uint8_t> covers(const std::vector<double>& x, const std::vector<double>& z) const;
  /// Sets the interface points (the multipliers' positions, owned by the other participant) and builds C1:
  /// row 2i+c interpolates component c at point i, (C1 u)_{2i+c} = Σ_g φ_g(x_i) u_{2g+c}. Throws
  /// cosim::Error naming a point outside the (holed) mesh or on a Stacey edge.
  void set_interface_points(const std::vector<double>& x, const std::vector<double>& z);
  /// Point owner: the multipliers sit on these GLL points (global indices) and C2 = −selection,
  /// (C2 u)_{2i+c} = −u_{2 p_i + c}; everything below then holds with these rows (H2 = diag(1/M)).
  void set_interface_nodes(const std::vector<int>& points);
  [[nodiscard]] std::size_t n_interface_rows() const { return 2 * interface_weights_.size(); }
  /// H1 = C1 M1⁻¹ C1ᵀ (m/kg), both triangles: H1(2i+c, 2j+c) = Σ_g φ_g(x_i) φ_g(x_j) / M_g.
  [[nodiscard]] SparseTriplets interface_operator() const;
  /// The same H1 as its factors: B = C1 restricted to the GLL points it touches (numbered j in increasing global
  /// index; B(2i+c, 2j+c) = φ_{g_j}(x_i)) and inner = 1/M at those points, for the coupler's Woodbury solve.
  /// Over a band, each element's ~25 GLL points serve all the points inside it: H1 has (points per element)²
  /// entries per element, B only 25 per point.
  [[nodiscard]] InterfaceOperatorParts interface_operator_factors() const;
  /// g1 = C1 ã (m/s²), to call after compute_free_acceleration().
  void interface_acceleration(double* out) const;
  /// C1 u (m) at the current displacement.
  void interface_displacement(double* out) const;
  /// C1 v (m/s) at the current velocity.
  void interface_velocity(double* out) const;
  /// a ← a − M1⁻¹ C1ᵀ Λ (Λ in N/m, n_interface_rows() entries), between compute_free_acceleration() and
  /// correct(). Accumulates the multipliers' work −Λ·C1 (u⁺ − u) with the trapezoidal rule.
  void apply_interface_multipliers(const double* multipliers);
  /// Work done on the SEM by the interface forces −C1ᵀ Λ since t = 0, J/m (MPI: rank 0 sums it in the serial
  /// order; a collective that gives every rank that value).
  [[nodiscard]] double multiplier_work() const;
  /// material_at() at every interface point (after set_interface_points()); MPI: a collective, the whole list on
  /// rank 0 (empty elsewhere).
  [[nodiscard]] std::vector<std::pair<Material, std::string>> interface_materials() const;

  /// Throws cosim::Error naming step, time and the place of the largest displacement when the state is
  /// not finite or its mechanical energy exceeds `energy_bound` (J/m).
  void check_state(double energy_bound) const;

  /// Everything that evolves in time (u, v, a, K u, the work sums and their previous terms, t, the step
  /// count), under "<prefix>.*", so that a run continued from load_state() is bit for bit the uninterrupted
  /// one. load_state() needs set_time_step() first and checks every array's length against this model.
  void save_state(StateArchive& archive, const std::string& prefix) const;
  void load_state(const StateArchive& archive, const std::string& prefix);

  [[nodiscard]] const SpectralMesh& mesh() const { return *mesh_; }
  [[nodiscard]] const ElasticOperator& elastic_operator() const { return *operator_; }
  /// The material of element e at its centre: its region's, or the background's (with [material.grid], the
  /// grid's value at the centre; the operator evaluates the grid at every GLL point). What snapshots show.
  [[nodiscard]] const Material& element_material(int element) const;
  /// The material the SEM models at (x, z), exactly as the operator uses it there: that of the element holding
  /// the point (on an edge, the lowest element index, SpectralMesh::locate): its region's, or the background's
  /// (the grid's bilinear value at (x, z), on a grid interface the element's side), and where it is configured.
  /// Throws if (x, z) is outside the mesh.
  [[nodiscard]] std::pair<Material, std::string> material_at(double x, double z) const;
  [[nodiscard]] const CentralDifference& integrator() const { return *integrator_; }
  [[nodiscard]] std::size_t memory_bytes() const;

  // ---- local time stepping (local_time_stepping.hpp; docs/THEORY.md, "Each model at its own time step") ----
  /// The elements that must step at the level step when the SEM takes `ratio` levels per step of its own:
  /// every element holding a point that C1 touches or a point with α1 < 1, and one layer of elements around them
  /// (those sharing a GLL point), so that the coarse kicks never move a tied point. After set_interface_points().
  [[nodiscard]] std::vector<std::uint8_t> coupled_fine_elements() const;
  /// From the next set_time_step(dt) on, the elements flagged in `fine_elements` step at dt (a level) and the
  /// others at ratio × dt, by the impulse splitting of local_time_stepping.hpp; ratio 1 turns it off (the
  /// single-rate step, bit for bit). A level is then one fine step: predict(), compute_free_acceleration(),
  /// correct() as before; every `ratio` levels correct() ends the coarse step. Between coarse levels the points
  /// on coarse elements only hold the last coarse level's displacement, and energy() is that of the last coarse
  /// level: record and report at coarse levels (at_coarse_level()). Throws cosim::Error on an MPI run, when a
  /// fine element touches a Stacey edge, or when the source's points lie on both sides.
  void set_local_time_stepping(const std::vector<std::uint8_t>& fine_elements, int ratio);
  /// Levels per coarse step (1: single rate).
  [[nodiscard]] int time_step_ratio() const { return local_ ? local_->ratio() : 1; }
  /// True at a coarse level (always in a single-rate run).
  [[nodiscard]] bool at_coarse_level() const { return sub_level_ == 0; }
  /// The central-difference limit of the coarse part alone, 2 / sqrt(λ_max(M⁻¹ K_coarse)), rounded as
  /// TimeStepLimits::stability: the largest stable coarse step (after set_local_time_stepping()).
  [[nodiscard]] double coarse_stability_limit() const;
  /// coarse_stability_limit() with the fine region coupled_fine_elements(), which is built for the estimate and
  /// dropped again (the model is single-rate until set_local_time_stepping(); call set_time_step() after).
  [[nodiscard]] double coupled_coarse_stability_limit();
  [[nodiscard]] const LocalTimeStepping* local_time_stepping() const { return local_.get(); }

  // ---- MPI (see the constructor) -------------------------------------------------------------------------
  /// True when this model is one rank's part of a decomposed mesh.
  [[nodiscard]] bool is_distributed() const { return halo_ != nullptr; }
  /// The rank that records receiver i (0 in a serial run); receiver_displacement() is only meaningful there.
  [[nodiscard]] int receiver_rank(std::size_t receiver) const { return receiver_rank_.at(receiver); }
  /// This rank's part and its ghost-point exchange (null in a serial run).
  [[nodiscard]] const MeshPart* mesh_part() const { return part_.get(); }
  [[nodiscard]] const HaloExchange* halo_exchange() const { return halo_.get(); }

 private:
  struct PointWeights {
    std::vector<std::pair<int, double>> weights;  ///< (global point, basis weight)
  };
  /// C1ᵀ by points: the GLL points the interface rows touch, each with its rows (in row order) and weights.
  struct InterfacePointRows {
    std::vector<int> point;
    std::vector<std::size_t> start{0};  ///< point p's entries are [start[p], start[p + 1])
    std::vector<std::int32_t> row;
    std::vector<double> weight;
    static InterfacePointRows of(const std::vector<PointWeights>& rows);
  };
  /// out[2i], out[2i + 1] = row i's interpolation of the two-component field f (every row).
  static void interpolate_rows(const std::vector<PointWeights>& rows, const std::vector<double>& f, double* out);
  /// C1 f for every row (interface_rows_ for interpolated ties, the weights for node ties), and for row i alone.
  void apply_interface_rows(const std::vector<double>& f, double* out) const;
  void apply_interface_row(std::size_t i, const std::vector<double>& f, double* out) const;
  /// The GLL points C1 reads and C1ᵀ writes.
  [[nodiscard]] const std::vector<int>& interface_touched_points() const;
  /// True when the multipliers' work is summed over the points (serial, interpolated ties), not the rows.
  [[nodiscard]] bool point_space_work() const { return ranks_ == nullptr && !interface_rows_.empty(); }

  /// Adds the source's forces times `amplitude` (R(t): N/m for a force, N·m/m for a moment) divided by the
  /// lumped mass to the acceleration a.
  void add_source_acceleration(double amplitude, std::vector<double>& a) const;

  std::unique_ptr<SpectralMesh> mesh_;
  std::unique_ptr<ElasticOperator> operator_;
  /// The regions per element (physical surfaces resolved through the Gmsh mesh), the elements' centres and
  /// their materials there; checks that a grid covers the mesh.
  void build_materials(const SemConfig& config, const std::vector<int>& gmsh_element);
  /// The last grid sample converted to a Material (material_in_element), while the operator is built.
  struct GridMaterialCache {
    bool valid = false;
    GridSample sample;
    Material material;
  };
  /// The material element e models at (x, z) of its closure: its region's, or the background (a grid's value,
  /// taking e's side of an interface). `cache`, when given, saves the conversion of repeated samples.
  [[nodiscard]] Material material_in_element(int element, double x, double z,
                                             GridMaterialCache* cache = nullptr) const;

  MaterialModel materials_;
  std::vector<int> element_region_;  ///< per element: the index of its region in materials_, −1 the background
  std::vector<std::array<double, 2>> element_centres_;  ///< per element: the map of (0, 0), m
  std::vector<Material> element_materials_;             ///< per element: the material at its centre
  std::unique_ptr<CentralDifference> integrator_;
  std::optional<PointSource> source_;
  PointWeights source_weights_;             ///< point force: φ_g(x_s)
  std::vector<NodalForce> moment_forces_;   ///< moment source: T·∇φ_g(x_s)
  std::vector<Receiver> receivers_;
  std::vector<PointWeights> receiver_weights_;
  std::vector<double> block_energy_;     ///< u_eᵀ K_e u_e per block of elements at the current u (½ Σ = strain)
  bool prediction_pending_ = false;      ///< predict() ran; the sweep of compute_free_acceleration() updates u, v
  std::vector<int> deferred_points_;     ///< source (force or moment) and Stacey points: finished after the sweep

  /// The source at t⁺ added to a, and its work over the step (trapezoidal in the force, on the step's increments).
  void add_source_term(double time_next);
  /// The source at t⁺ and the implicit Stacey damping, on a = −M⁻¹ K u⁺ (after the sweep).
  void add_point_terms(double time_next);
  /// MPI: copies the ghost points' accelerations from their owners, before the velocity correction (nothing in a
  /// serial run); their u and v then follow on this rank by the owner's arithmetic.
  void exchange_ghost_accelerations();
  /// Local time stepping: the parts of a level (predict, free acceleration, correct) and the end of a coarse
  /// step (the drift of the coarse-only points, the coarse kick).
  void predict_local();
  void compute_free_acceleration_local();
  void correct_local();
  void finish_coarse_step();
  /// The increments u⁺ − u of the step that the work terms need, at the interface points, at the source's points
  /// (`source_terms`) and at the Stacey points (`absorbing_terms`). A local time step takes the coarse points'
  /// increments over the coarse step instead (finish_coarse_step()).
  void compute_step_increments(bool source_terms, bool absorbing_terms);
  /// The material element e models at its local GLL point q, as the whole operator takes it.
  [[nodiscard]] Material material_at_element_point(int element, int local_point) const;

  /// λ_max(M⁻¹K) by power iteration (MPI: over the decomposed mesh, sums over owned points reduced), the same
  /// iterates on any number of ranks.
  [[nodiscard]] double max_eigenvalue(int iterations = 200) const;
  /// The same for M⁻¹ applied to `stiffness(y, ky)` (ky = K y at every point).
  [[nodiscard]] double max_eigenvalue(const std::function<void(const double*, double*)>& stiffness,
                                      int iterations) const;
  /// `value` rounded down to its `bits` leading bits.
  [[nodiscard]] static double leading_bits(double value, int bits);

  /// C1 `field` (interleaved like u) into `out` (rank 0 of an MPI run: every row, gathered).
  void interpolate_at_interface(const std::vector<double>& field, double* out) const;
  /// MPI, coupled: gathers `per_row` values of each interface row this rank computes (interface_rank_), given by
  /// `values(i, out)`, to rank 0, which gets them in row order (elsewhere: empty).
  [[nodiscard]] std::vector<double> gather_interface_rows(
      std::size_t per_row, const std::function<void(std::size_t, double*)>& values) const;

  const Communicator* ranks_ = nullptr;
  std::unique_ptr<MeshPart> part_;
  std::unique_ptr<HaloExchange> halo_;
  std::vector<int> receiver_rank_;
  std::vector<std::uint8_t> absorbing_owned_;  ///< per absorbing dof: counted in the absorbed work on this rank

  // Work bookkeeping on the absorbing and source dofs only.
  std::vector<int> absorbing_dofs_;
  std::vector<double> absorbing_force_previous_;  ///< C_abs v* of the previous step, per absorbing dof
  std::vector<double> absorbing_increment_;       ///< u⁺ − u of the current step, per absorbing dof
  std::vector<double> absorbing_mass_;            ///< 1 / (1 / M) per absorbing dof (set_time_step)
  std::vector<double> absorbing_denominator_;     ///< M + dt/2 C_abs per absorbing dof (set_time_step)
  std::array<double, 2> source_increment_{};      ///< point force: interpolated u⁺ − u at the source
  double moment_increment_ = 0.0;                 ///< moment source: Σ_g T·∇φ_g · (u⁺ − u)_g = T : ∇(u⁺ − u)
  double source_force_previous_ = 0.0;            ///< R(t) of the previous step (scalar amplitude)
  double absorbed_work_ = 0.0;
  double source_work_ = 0.0;

  // Coupling: C1 as interpolation weights per interface point, and the multipliers' work bookkeeping.
  std::vector<PointWeights> interface_weights_;     ///< (set-up: H1's factor, the fine region, the MPI ranks)
  InterfaceRows interface_rows_;                    ///< C1 of interpolated ties in tensor form (the steps' C1, C1ᵀ)
  std::vector<double> interface_point_force_;       ///< C1ᵀ Λ at interface_rows_.points() (work)
  std::vector<double> point_force_previous_;        ///< the previous step's C1ᵀ Λ there (point_space_work())
  InterfacePointRows interface_point_rows_;         ///< node ties (set_interface_nodes): the weights by point
  std::vector<double> point_increment_;             ///< u⁺ − u of the step at the points the rows touch (work)
  std::vector<double> interface_increment_;         ///< C1 (u⁺ − u) of the current step (unless point_space_work())
  std::vector<double> interface_force_previous_;    ///< Λ of the previous step
  double multiplier_work_ = 0.0;
  // MPI, coupled: each interface point's row is computed by one rank, the one owning the element the serial run
  // interpolates in (its weights are also held by every rank holding that element, to apply Λ to its points).
  std::vector<int> interface_rank_;
  std::vector<double> interface_x_, interface_z_;   ///< the interface points, m
  std::vector<std::int64_t> serial_point_;          ///< this rank's GLL point → the whole (serial) mesh's index
  mutable std::vector<double> root_increment_;      ///< rank 0: every row's C1 (u⁺ − u), gathered each step

  // Local time stepping (null: single rate).
  std::function<double(double, double)> weight_;  ///< the operator's α(x, z) (empty: α ≡ 1)
  std::unique_ptr<LocalTimeStepping> local_;
  std::vector<double> slow_acceleration_;  ///< M⁻¹ f_coarse at the slow points of the last coarse level
  std::vector<double> whole_stiffness_;    ///< K u of the whole mesh at the coarse level (work)
  std::vector<double> coarse_start_;       ///< u at the coarse step's start at the slow source's and Stacey dofs
  bool source_on_fine_points_ = false;     ///< the source steps with the fine region (else with the coarse)
  std::vector<std::uint8_t> coarse_only_point_;  ///< per point: on coarse elements only (drifts)
  std::vector<std::uint8_t> kicked_later_;       ///< per point: a slow point whose end kick waits for point terms
  std::vector<int> slow_kicked_later_;           ///< those points
  int sub_level_ = 0;                      ///< levels done in the current coarse step

  double time_ = 0.0;
  long step_index_ = 0;
};

}  // namespace cosim::sem
