#include "cosim/sem/sem_participant.hpp"

#include <algorithm>
#include <cmath>

#include "cosim/common/error.hpp"
#include "cosim/sem/patch_coupling.hpp"

namespace cosim::sem {

SemParticipant::SemParticipant(const SemConfig& config, const SemCouplingOptions& coupling)
    : config_(config), role_(coupling.role), model_(config, coupling) {
  if (role_ == protocol::Role::point_owner) {
    require(coupling.overlap.has_value(), "SemParticipant: a point owner needs the overlap ([coupling.overlap])");
    const RectangleMeshConfig& m = config.mesh;
    const double tolerance = 1e-9 * std::max(m.xmax - m.xmin, m.zmax - m.zmin);
    interface_nodes_ = select_patch_interface(model_.mesh(), *coupling.overlap, tolerance, config.source_file).points;
    model_.set_interface_nodes(interface_nodes_);
  }
  for (const Receiver& receiver : model_.receivers()) {
    seismograms_.push_back(Seismogram{receiver.name, receiver.x, receiver.z, {}, {}, {}});
  }
}

protocol::InterfacePoints SemParticipant::interface_points() const {
  require(role_ == protocol::Role::point_owner, "SemParticipant: only a point owner has interface points to send");
  protocol::InterfacePoints points;
  for (const int g : interface_nodes_) {
    points.x_m.push_back(model_.mesh().x()[static_cast<std::size_t>(g)]);
    points.z_m.push_back(model_.mesh().z()[static_cast<std::size_t>(g)]);
  }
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

coupling::InterfaceMaterial SemParticipant::interface_material() const {
  const std::size_t n = model_.n_interface_rows() / 2;
  const Material& m = config_.material;
  return {std::vector<double>(n, m.density), std::vector<double>(n, m.lambda), std::vector<double>(n, m.mu),
          config_.material_origin};
}

InterfaceOperatorParts SemParticipant::interface_operator() const {
  if (role_ == protocol::Role::point_receiver) return model_.interface_operator_factors();
  InterfaceOperatorParts h;
  h.matrix = model_.interface_operator();
  return h;
}

double SemParticipant::stable_time_step() const { return 0.98 * model_.time_step_limits().stability; }

void SemParticipant::set_time_step(double time_step) {
  model_.set_time_step(time_step);
  for (Seismogram& s : seismograms_) {
    s.time.clear();
    s.ux.clear();
    s.uz.clear();
  }
  max_source_work_ = 0.0;
  record_receivers();
  initial_snapshot_due_ = snapshots_ != nullptr;  // a fresh start is at rest at t = 0 (docs/PROTOCOL.md)
}

void SemParticipant::correct() {
  model_.correct();
  if (model_.step_index() % config_.output.seismogram_every == 0) record_receivers();
  if (snapshots_ == nullptr) return;
  if (initial_snapshot_due_) {
    const std::vector<double> rest(model_.integrator().displacement().size(), 0.0);
    snapshots_->write(0, 0.0, rest, rest);
    initial_snapshot_due_ = false;
  }
  if (model_.step_index() % snapshot_every_ == 0) {
    snapshots_->write(model_.step_index(), model_.time(), model_.integrator().displacement(),
                      model_.integrator().velocity());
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

std::map<std::string, double> SemParticipant::energies() const {
  const SemEnergy e = model_.energy();
  max_source_work_ = std::max({max_source_work_, std::abs(e.source_work), std::abs(model_.multiplier_work())});
  return {{"kinetic", e.kinetic},
          {"strain", e.strain},
          {"absorbed", e.absorbed},
          {"source_work", e.source_work},
          {"multiplier_work", model_.multiplier_work()}};
}

void SemParticipant::check_state() const {
  // The interface forces can put energy into the SEM (what the DEM's source sends across): bound by 10x the
  // work done on the SEM by the source and the multipliers so far. The 1e-30 J/m floor keeps round-off-level
  // noise before any signal arrives from stopping the run.
  const SemEnergy e = model_.energy();
  max_source_work_ = std::max({max_source_work_, std::abs(e.source_work), std::abs(model_.multiplier_work())});
  model_.check_state(10.0 * max_source_work_ + 1e-30);
}

void SemParticipant::save_state(StateArchive& archive) const {
  model_.save_state(archive, "sem");
  archive.put_seismograms("receivers", seismograms_);
  archive.put("max_source_work", max_source_work_);
}

void SemParticipant::load_state(const StateArchive& archive) {
  model_.load_state(archive, "sem");
  archive.get_seismograms("receivers", seismograms_);
  max_source_work_ = archive.number("max_source_work");
  if (snapshots_ != nullptr) {
    snapshots_->resume_after(model_.step_index());  // the snapshots written after the checkpoint are dropped
    initial_snapshot_due_ = false;
  }
}

}  // namespace cosim::sem
