#include "cosim/sem/sem_participant.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cosim/common/communicator.hpp"
#include "cosim/common/error.hpp"
#include "cosim/sem/patch_coupling.hpp"

namespace cosim::sem {

SemParticipant::SemParticipant(const SemConfig& config, const SemCouplingOptions& coupling, const Communicator* ranks)
    : config_(config), role_(coupling.role), model_(config, coupling, ranks),
      local_time_stepping_(coupling.local_time_stepping) {
  if (role_ == protocol::Role::point_owner) {
    require(coupling.overlap.has_value(), "SemParticipant: a point owner needs the overlap ([coupling.overlap])");
    const RectangleMeshConfig& m = config.mesh;
    const double tolerance = 1e-9 * std::max(m.xmax - m.xmin, m.zmax - m.zmin);
    interface_nodes_ = select_patch_interface(model_.mesh(), *coupling.overlap, tolerance, config.source_file).points;
    model_.set_interface_nodes(interface_nodes_);
    for (const int g : interface_nodes_) {
      interface_x_.push_back(model_.mesh().x()[static_cast<std::size_t>(g)]);
      interface_z_.push_back(model_.mesh().z()[static_cast<std::size_t>(g)]);
    }
  }
  for (const Receiver& receiver : model_.receivers()) {
    seismograms_.push_back(Seismogram{receiver.name, receiver.x, receiver.z, {}, {}, {}});
  }
}

protocol::InterfacePoints SemParticipant::interface_points() const {
  require(role_ == protocol::Role::point_owner, "SemParticipant: only a point owner has interface points to send");
  protocol::InterfacePoints points;
  points.x_m = interface_x_;
  points.z_m = interface_z_;
  return points;
}

void SemParticipant::set_interface_points(const protocol::InterfacePoints& points) {
  require(role_ == protocol::Role::point_receiver, "SemParticipant: a point owner does not receive interface points");
  model_.set_interface_points(points.x_m, points.z_m);
}

std::vector<std::uint8_t> SemParticipant::coverage(const protocol::CoverageQuery& query) const {
  require(role_ == protocol::Role::point_receiver || query.n_points() == 0,
          "SemParticipant: a point owner answers no coverage query");
  return model_.covers(query.x_m, query.z_m);
}

runtime::InterfaceMaterial SemParticipant::interface_material() const {
  runtime::InterfaceMaterial out;
  out.origin = config_.material.background_origin();
  if (role_ == protocol::Role::point_receiver) {
    for (const auto& [material, origin] : model_.interface_materials()) out.add_point(material, origin);
    return out;
  }
  for (std::size_t i = 0; i < interface_x_.size(); ++i) {
    const auto [material, origin] = model_.material_at(interface_x_[i], interface_z_[i]);
    out.add_point(material, origin);
  }
  return out;
}

InterfaceOperatorParts SemParticipant::interface_operator() const {
  if (role_ == protocol::Role::point_receiver) return model_.interface_operator_factors();
  InterfaceOperatorParts h;
  h.matrix = model_.interface_operator();
  return h;
}

double SemParticipant::stable_time_step() const { return 0.98 * model_.time_step_limits().stability; }

double SemParticipant::coarse_stable_time_step() {
  if (!local_time_stepping_) return 0.0;
  if (role_ != protocol::Role::point_receiver) {
    throw Error(config_.source_file + ": [coupling] time_step_ratio: the SEM takes steps of its own only as the point "
                "receiver (the SEM around a DEM patch); as the point owner (an SEM patch) it steps at every level");
  }
  return 0.98 * model_.coupled_coarse_stability_limit();
}

void SemParticipant::set_time_step_ratio(std::int64_t ratio) {
  if (ratio == 1) return;
  require(local_time_stepping_, "SemParticipant: the coupler asks for " + std::to_string(ratio) +
                                    " levels per SEM step, but the SEM reported no step of its own");
  model_.set_local_time_stepping(model_.coupled_fine_elements(), static_cast<int>(ratio));
}

void SemParticipant::set_time_step(double time_step) {
  model_.set_time_step(time_step);
  for (Seismogram& s : seismograms_) {
    s.time.clear();
    s.ux.clear();
    s.uz.clear();
  }
  energy_series_.clear();
  energy_level_ = -1;
  max_work_ = 0.0;
  progress_.reset();
}

void SemParticipant::record(std::int64_t level, std::int64_t n_steps) {
  // With local time stepping the state is whole only at the SEM's own steps (every time_step_ratio() levels).
  if (!model_.at_coarse_level()) return;
  const bool last = level == n_steps;
  if (level % config_.output.seismogram_every == 0) record_receivers();
  if (level == 0 || level % config_.output.energy_every == 0 || last) {
    const SemEnergy& e = current_energy();
    const double multiplier_work = model_.multiplier_work();
    energy_series_.append({model_.time(), e.kinetic, e.strain, e.absorbed, e.source_work, multiplier_work,
                           e.balance() - multiplier_work});
    if (level == 0) max_work_ = std::max(max_work_, e.total_mechanical());
    check_state();
  }
  if (snapshots_ != nullptr && (level % snapshot_every_ == 0 || last)) {
    snapshots_->write(model_.step_index(), model_.time(), model_.integrator().displacement(),
                      model_.integrator().velocity());
  }
  if (!progress_on_) return;
  if (!progress_) progress_ = std::make_unique<ProgressReporter>(logger_, n_steps, config_.output.progress_interval);
  if (last) {
    progress_->finish(level, model_.time());
  } else if (level > 0) {
    progress_->update(level, model_.time());
  }
}

void SemParticipant::record_receivers() {
  for (std::size_t r = 0; r < seismograms_.size(); ++r) {
    const auto u = model_.receiver_displacement(r);
    seismograms_[r].time.push_back(model_.time());
    seismograms_[r].ux.push_back(u[0]);
    seismograms_[r].uz.push_back(u[1]);
  }
}

std::vector<Seismogram> SemParticipant::gathered_seismograms(const Communicator& ranks) const {
  if (!model_.is_distributed()) return seismograms_;
  // The receivers this rank records, ux then uz of each, in receiver order.
  std::vector<double> mine;
  for (std::size_t i = 0; i < seismograms_.size(); ++i) {
    if (model_.receiver_rank(i) != ranks.rank()) continue;
    mine.insert(mine.end(), seismograms_[i].ux.begin(), seismograms_[i].ux.end());
    mine.insert(mine.end(), seismograms_[i].uz.begin(), seismograms_[i].uz.end());
  }
  const std::vector<std::vector<double>> all = ranks.gather(mine, 0);
  if (ranks.rank() != 0) return {};
  std::vector<Seismogram> out = seismograms_;
  std::vector<std::size_t> cursor(all.size(), 0);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto r = static_cast<std::size_t>(model_.receiver_rank(i));
    const std::size_t n = out[i].time.size();
    require(cursor[r] + 2 * n <= all[r].size(), "SemParticipant: rank " + std::to_string(r) +
                                                     " sent fewer receiver samples than expected");
    const auto begin = all[r].begin() + static_cast<std::ptrdiff_t>(cursor[r]);
    out[i].ux.assign(begin, begin + static_cast<std::ptrdiff_t>(n));
    out[i].uz.assign(begin + static_cast<std::ptrdiff_t>(n), begin + static_cast<std::ptrdiff_t>(2 * n));
    cursor[r] += 2 * n;
  }
  return out;
}

const SemEnergy& SemParticipant::current_energy() const {
  if (energy_level_ != model_.step_index()) {
    energy_ = model_.energy();
    energy_level_ = model_.step_index();
    update_work_bound(energy_);
  }
  return energy_;
}

void SemParticipant::update_work_bound(const SemEnergy& e) const {
  max_work_ = std::max({max_work_, std::abs(e.source_work), std::abs(model_.multiplier_work())});
}

std::map<std::string, double> energy_terms(const SemEnergy& energy, double multiplier_work) {
  return {{"kinetic", energy.kinetic},
          {"strain", energy.strain},
          {"absorbed", energy.absorbed},
          {"source_work", energy.source_work},
          {"multiplier_work", multiplier_work}};
}

std::map<std::string, double> SemParticipant::energies() const {
  return energy_terms(current_energy(), model_.multiplier_work());
}

void SemParticipant::check_state() const {
  // Everything in the SEM came from its initial state, its source or the interface forces (what the DEM's
  // source sends across): bound its energy by 10x the largest of these so far. The 1e-30 J/m floor keeps
  // round-off-level noise before any signal arrives from stopping the run.
  update_work_bound(current_energy());
  model_.check_state(10.0 * max_work_ + 1e-30);
}

void SemParticipant::save_state(StateArchive& archive) const {
  model_.save_state(archive, "sem");
  archive.put_seismograms("receivers", seismograms_);
  archive.put_table("energy", energy_series_);
  archive.put("max_work", max_work_);
}

void SemParticipant::load_state(const StateArchive& archive) {
  model_.load_state(archive, "sem");
  archive.get_seismograms("receivers", seismograms_);
  energy_series_ = archive.get_table("energy");
  max_work_ = archive.number("max_work");
  energy_level_ = -1;
  if (snapshots_ != nullptr) {
    snapshots_->resume_after(model_.step_index());  // the snapshots written after the checkpoint are dropped
  }
}

}  // namespace cosim::sem
