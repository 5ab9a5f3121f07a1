#include "cosim/dem/dem_participant.hpp"

#include <algorithm>
#include <cmath>

#include "cosim/common/config.hpp"
#include "cosim/common/coupling_config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/transport.hpp"
#include "cosim/dem/dem_run.hpp"
#include "cosim/dem/dem_participant.hpp"

namespace cosim::dem {

DemParticipant::DemParticipant(const DemConfig& config, const PartitionOfUnity& overlap) : config_(config) {
  overlap.validate();
  Packing packing = build_packing(config);
  // Tied over the band, the DEM there follows the SEM's smooth field (Cauchy–Born): its links take the law whose
  // affine response is the continuum's (affine_link_parameters), before the energy weights. The lattice's central
  // springs already are that law.
  if (overlap.multipliers == MultiplierPlacement::band && packing.law == LinkLaw::normal_shear) {
    VoronoiLinkParameters affine;
    try {
      affine = affine_link_parameters(config.material);
    } catch (const Error& error) {
      throw Error(config.source_file + ": [coupling.overlap] multipliers = \"band\" with a Voronoi packing: " +
                  error.what() + "; use multipliers = \"edges\"");
    }
    const std::size_t n_band_links = set_voronoi_link_stiffness(
        packing, affine, [&overlap](double x, double z) { return overlap.depth_in_patch(x, z) <= overlap.overlap_width; });
    Logger("dem").info("tied band: " + std::to_string(n_band_links) + " links take the affine link law c_n = " +
                       format_number(affine.normal_modulus / (4.0 * config.material.mu)) + " x 4 mu, ks/kn = " +
                       format_number(affine.shear_ratio) + " (docs/COUPLING.md)");
  }
  // α2 on every particle and link: 1 in the DEM-only region, the ramp's complement in the band.
  // A particle on Γ2 may compute a depth of −1e-13: it takes the band's edge value, never 0.
  const double edge_value = overlap.profile == WeightProfile::constant ? 1.0 - overlap.constant_value : overlap.minimum;
  apply_energy_weight(packing, [overlap, edge_value](double x, double z) {
    return overlap.depth_in_patch(x, z) < 0.0 ? edge_value : overlap.discrete_weight(x, z);
  });
  // Multipliers. With `multipliers = "edges"`: the particles within one spacing of Γ2 (the patch's edge facing
  // the SEM) or of Γ1 (the hole's edge), on the band's side of each, so that every multiplier point lies inside
  // both models. The "within half a spacing of Γ" (a window a wide, centred on Γ) would put points of Γ1
  // inside the SEM's hole; a one-sided window must be a whole spacing wide, or a lattice row (0.866 a apart) can
  // miss it — with a/2, lamb_coupled_small.toml had no multiplier on the bottom of Γ1 and missed monolithic by
  // 12 % (docs/COUPLING.md). With `multipliers = "band"`: every particle of the band, 0 ≤ d ≤ w.
  const double window = packing.spacing;
  const double tolerance = 1e-9 * packing.spacing;
  const double w = overlap.overlap_width;
  const bool whole_band = overlap.multipliers == MultiplierPlacement::band;
  for (std::size_t i = 0; i < packing.x.size(); ++i) {
    const double depth = overlap.depth_in_patch(packing.x[i], packing.z[i]);
    const bool in_band = depth >= -tolerance && depth <= w + tolerance;
    // Half-open windows [0, a) and (w − a, w]: one particle per lattice row across a vertical edge, one row (two
    // when a row lies within 0.134 a of Γ) along a horizontal one.
    const bool near_gamma2 = depth >= -tolerance && depth < window - tolerance;
    const bool near_gamma1 = depth > w - window + tolerance && depth <= w + tolerance;
    if (whole_band ? in_band : (near_gamma2 || near_gamma1)) interface_particles_.push_back(i);
  }
  require(!interface_particles_.empty(),
          config.source_file + (whole_band ? ": no DEM particle lies in the overlap band"
                                           : ": no DEM particle lies within one spacing of the overlap's edges") +
              "; check [coupling.overlap] against the packing");
  model_ = std::make_unique<DemModel>(std::move(packing), config.material, config.breaking, config.source,
                                      config.receivers, config.source_file);
  for (const Receiver& receiver : model_->receivers()) {
    seismograms_.push_back(Seismogram{receiver.name, receiver.x, receiver.z, {}, {}, {}});
  }
}

protocol::InterfacePoints DemParticipant::interface_points() const {
  protocol::InterfacePoints points;
  for (const std::size_t i : interface_particles_) {
    points.x_m.push_back(model_->packing().x[i]);
    points.z_m.push_back(model_->packing().z[i]);
  }
  return points;
}

SparseTriplets DemParticipant::interface_operator() const {
  SparseTriplets h;  // C2 M2⁻¹ C2ᵀ with C2 = −selection: diag(1/m)
  h.n_rows = static_cast<std::int64_t>(2 * interface_particles_.size());
  const std::vector<double>& inverse_mass = model_->inverse_mass();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    const double value = inverse_mass[interface_particles_[k]];
    for (int c = 0; c < 2; ++c) h.add(static_cast<std::int64_t>(2 * k + c), static_cast<std::int64_t>(2 * k + c), value);
  }
  return h;
}

double DemParticipant::stable_time_step() const { return 0.98 * model_->time_step_limits().stability; }

void DemParticipant::set_time_step(double time_step) {
  model_->set_time_step(time_step);
  increment_.assign(2 * interface_particles_.size(), 0.0);
  multipliers_previous_.assign(2 * interface_particles_.size(), 0.0);
  multiplier_work_ = 0.0;
  max_work_ = 0.0;
  for (Seismogram& s : seismograms_) {
    s.time.clear();
    s.ux.clear();
    s.uz.clear();
  }
  record_receivers();
  initial_snapshot_due_ = snapshots_ != nullptr;  // a fresh start is at rest at t = 0 (docs/PROTOCOL.md)
}

void DemParticipant::predict() {
  const double dt = model_->time_step();
  const auto& v = model_->integrator().velocity();
  const auto& a = model_->integrator().acceleration();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    for (int c = 0; c < 2; ++c) {
      const std::size_t dof = 2 * interface_particles_[k] + c;
      increment_[2 * k + c] = dt * v[dof] + 0.5 * dt * dt * a[dof];
    }
  }
  model_->predict();
}

void DemParticipant::interface_acceleration(double* out) const {
  const auto& a = model_->integrator().acceleration();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    out[2 * k] = -a[2 * interface_particles_[k]];  // C2 ã2 = −ã2 at the particle
    out[2 * k + 1] = -a[2 * interface_particles_[k] + 1];
  }
}

void DemParticipant::apply_interface_multipliers(const double* multipliers) {
  std::vector<double>& a = model_->acceleration();
  const std::vector<double>& inverse_mass = model_->inverse_mass();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    const std::size_t i = interface_particles_[k];
    for (int c = 0; c < 2; ++c) {
      // ã − M2⁻¹ C2ᵀ Λ = ã + Λ/m: the interface force on the particle is −C2ᵀ Λ = +Λ.
      a[2 * i + c] += inverse_mass[i] * multipliers[2 * k + c];
      multiplier_work_ += 0.5 * (multipliers_previous_[2 * k + c] + multipliers[2 * k + c]) * increment_[2 * k + c];
      multipliers_previous_[2 * k + c] = multipliers[2 * k + c];
    }
  }
}

void DemParticipant::correct() {
  model_->correct();
  if (model_->step_index() % config_.output.seismogram_every == 0) record_receivers();
  if (snapshots_ == nullptr) return;
  const auto& states = model_->link_operator().state();
  if (initial_snapshot_due_) {
    const std::vector<double> rest(model_->integrator().displacement().size(), 0.0);
    snapshots_->write(0, 0.0, rest, rest, std::vector<std::uint8_t>(states.size(), 0));
    initial_snapshot_due_ = false;
  }
  if (model_->step_index() % snapshot_every_ == 0) {
    snapshots_->write(model_->step_index(), model_->time(), model_->integrator().displacement(),
                      model_->integrator().velocity(), states);
  }
}

void DemParticipant::record_receivers() {
  for (std::size_t r = 0; r < seismograms_.size(); ++r) {
    const auto u = model_->receiver_displacement(r);
    seismograms_[r].time.push_back(model_->time());
    seismograms_[r].ux.push_back(u[0]);
    seismograms_[r].uz.push_back(u[1]);
  }
}

void DemParticipant::interface_displacement(double* out) const {
  const auto& u = model_->integrator().displacement();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    out[2 * k] = -u[2 * interface_particles_[k]];
    out[2 * k + 1] = -u[2 * interface_particles_[k] + 1];
  }
}

std::map<std::string, double> DemParticipant::energies() const {
  const DemEnergy e = model_->energy();
  max_work_ = std::max({max_work_, std::abs(e.source_work), std::abs(multiplier_work_)});
  return {{"kinetic", e.kinetic},
          {"strain", e.strain},
          {"released", e.released},
          {"source_work", e.source_work},
          {"multiplier_work", multiplier_work_}};
}

void DemParticipant::check_state() const {
  // Everything in the DEM came in through its source or the interface forces: bound by 10x their work so far.
  // The 1e-30 J/m floor keeps round-off-level noise before any signal arrives from stopping the run.
  const DemEnergy e = model_->energy();
  max_work_ = std::max({max_work_, std::abs(e.source_work), std::abs(multiplier_work_)});
  model_->check_state(10.0 * max_work_ + 1e-30);
}

void DemParticipant::save_state(StateArchive& archive) const {
  model_->save_state(archive, "dem");
  archive.put("coupling.increment", increment_);
  archive.put("coupling.multipliers_previous", multipliers_previous_);
  archive.put("coupling.multiplier_work", multiplier_work_);
  archive.put_seismograms("receivers", seismograms_);
  archive.put("max_work", max_work_);
}

void DemParticipant::load_state(const StateArchive& archive) {
  model_->load_state(archive, "dem");
  increment_ = archive.doubles("coupling.increment", increment_.size());
  multipliers_previous_ = archive.doubles("coupling.multipliers_previous", multipliers_previous_.size());
  multiplier_work_ = archive.number("coupling.multiplier_work");
  archive.get_seismograms("receivers", seismograms_);
  max_work_ = archive.number("max_work");
  if (snapshots_ != nullptr) {
    snapshots_->resume_after(model_->step_index());  // the snapshots written after the checkpoint are dropped
    initial_snapshot_due_ = false;
  }
}

void run_dem_participant(const std::string& config_file, const std::string& name, const std::string& url,
                         const RunOptions& options) {
  const Logger logger(name);
  const auto document = ConfigDocument::parse_file(config_file);
  const CouplingConfig coupling = parse_coupling(document->root().table("coupling"), *document);
  const DemConfig config = parse_dem_section(*document, name);
  DemParticipant participant(config, coupling.overlap);
  const Attributes attributes{{"program", "dem_solver (coupled participant '" + name + "')"},
                              {"configuration", config.text},
                              {"configuration_file", config.source_file}};
  std::unique_ptr<SnapshotWriter> snapshots;
  if (options.write_files && config.snapshots.every > 0) {
    snapshots = std::make_unique<SnapshotWriter>(options.output_directory, participant.model().packing(), attributes);
    participant.set_snapshots(snapshots.get(), config.snapshots.every);
  }
  logger.info(std::to_string(participant.model().packing().x.size()) + " particles, " +
              std::to_string(participant.interface_particles().size()) + " carry multipliers");
  const auto result =
      coupling::connect_and_run(coupling, config_file, name, url, participant, options.output_directory);
  if (options.write_files) {
    Attributes with_dt = attributes;
    with_dt["time_step_s"] = format_number(result.time_step);
    write_seismograms(options.output_directory, participant.seismograms(), with_dt);
    write_broken_links(options.output_directory, participant.model().break_events(), with_dt);
    logger.info("wrote " + options.output_directory + "/seismograms.h5, receivers/*.csv, broken_links.h5/.csv" +
                (snapshots ? ", snapshots.h5 + snapshots.xdmf (" + std::to_string(snapshots->n_snapshots()) + ")"
                           : ""));
  }
}

}  // namespace cosim::dem
