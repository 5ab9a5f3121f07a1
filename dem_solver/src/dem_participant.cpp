#include "cosim/dem/dem_participant.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "cosim/common/config.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/runtime/transport.hpp"
#include "cosim/dem/dem_run.hpp"

namespace cosim::dem {

namespace {

// The patch's polygon as the DEM's region, or the [dem.packing.region] the configuration gives, which must be it.
std::vector<Vec2> patch_region(const DemConfig& config, const PartitionOfUnity& overlap) {
  std::vector<Vec2> patch;
  for (const auto& p : overlap.vertices) patch.push_back({p[0], p[1]});
  const std::vector<Vec2>& given = config.packing.region;
  if (given.empty()) return patch;
  const auto box = overlap.bounding_box();
  const double tolerance = 1e-9 * std::max(box[1] - box[0], box[3] - box[2]);
  bool same = given.size() == patch.size();
  // The same polygon, possibly from another first vertex.
  for (std::size_t shift = 0; same && shift < patch.size(); ++shift) {
    bool all = true;
    for (std::size_t k = 0; k < patch.size() && all; ++k) {
      const Vec2 a = given[(k + shift) % patch.size()], b = patch[k];
      all = std::abs(a.x - b.x) <= tolerance && std::abs(a.z - b.z) <= tolerance;
    }
    if (all) {
      std::vector<Vec2> aligned;  // in the patch's order, so that its sides' flags apply
      for (std::size_t k = 0; k < patch.size(); ++k) aligned.push_back(given[(k + shift) % patch.size()]);
      return aligned;
    }
    if (shift + 1 == patch.size()) same = false;
  }
  std::string text;
  for (const Vec2& p : given) text += " (" + format_number(p.x) + ", " + format_number(p.z) + ")";
  throw Error(config.packing.region_origin + ": [packing.region] of the DEM is the polygon" + text + " m, but the patch " +
              "of " + (overlap.origin.empty() ? "[coupling.overlap]" : overlap.origin) + " is " + overlap.describe() +
              ": the DEM must be that patch; remove [packing.region] from the DEM's section (the patch is then taken "
              "from [coupling.overlap]) or make the two agree");
}

// One empty seismogram per receiver, in the receivers' order.
std::vector<Seismogram> empty_seismograms(const std::vector<Receiver>& receivers) {
  std::vector<Seismogram> seismograms;
  seismograms.reserve(receivers.size());
  for (const Receiver& receiver : receivers) seismograms.push_back(Seismogram{receiver.name, receiver.x, receiver.z, {}, {}, {}});
  return seismograms;
}

// Contact from [contact]: the defaults of default_contact_law where a key is absent.
void enable_contact(DemModel& model, const DemConfig& config) {
  if (!config.contact) return;
  const ContactConfig& c = *config.contact;
  ContactLaw law = default_contact_law(model.packing(), config.material, c.friction);
  if (c.normal_stiffness > 0.0) law.normal_stiffness = c.normal_stiffness;
  law.tangential_stiffness =
      (c.tangential_ratio > 0.0 ? c.tangential_ratio : mindlin_tangential_ratio(config.material.poisson_ratio)) *
      law.normal_stiffness;
  if (c.skin > 0.0) law.skin = c.skin;
  model.enable_contact(law);
  Logger("dem").info("contact: k_c = " + format_number(law.normal_stiffness) + " Pa, k_t = " +
                     format_number(law.tangential_stiffness) + " Pa, friction " + format_number(law.friction) +
                     ", skin " + format_number(law.skin) + " m; between particles no intact link joins");
}

}  // namespace

DemParticipant::DemParticipant(const DemConfig& config, const Communicator* ranks) : config_(config) {
  const bool decomposed = ranks != nullptr && ranks->size() > 1;
  if (decomposed) {
    // What does not run on several ranks yet is refused before the packing is built (docs/DEM.md, "MPI").
    const std::string run = " supported with more than one rank (this MPI run has " + std::to_string(ranks->size()) +
                            "): ";
    if (config_.contact) {
      throw Error(config_.source_file + ": [" + config_.table_prefix + "contact]: contact and friction are not" + run +
                  "remove [contact] or run on one rank");
    }
  }
  Packing packing = build_packing(config_, &packing_report_);
  config_.breaking = link_strengths(config_, packing_report_);
  model_ = std::make_unique<DemModel>(std::move(packing), fastest_material(config_), config_.breaking, config_.source,
                                      config_.receivers, config_.source_file);
  enable_contact(*model_, config_);
  if (decomposed) {
    // Rank 0 writes the snapshots of the whole packing (the writer keeps a reference to it).
    if (config_.snapshots.every > 0 && ranks->rank() == 0) {
      whole_packing_ = std::make_unique<Packing>(model_->packing());
    }
    model_ = model_->part_for_rank(*ranks);  // the whole model is released here
    ranks_ = ranks;
  }
  seismograms_ = empty_seismograms(model_->receivers());
}

DemParticipant::DemParticipant(const DemConfig& config, const PartitionOfUnity& overlap, const Communicator* ranks)
    : config_(config), overlap_(overlap) {
  overlap.validate();
  if (ranks != nullptr && ranks->size() > 1) {
    if (config_.contact) {
      throw Error(config_.source_file + ": [" + config_.table_prefix + "contact]: contact and friction are not "
                  "supported with more than one rank (this MPI participant has " + std::to_string(ranks->size()) +
                  "): remove [contact] or run the participant on one rank");
    }
    ranks_ = ranks;  // the model is decomposed at the end of the set-up (set_coverage)
  }
  config_.packing.region = patch_region(config, overlap);
  config_.packing.free_surface_edges = overlap.free_surface;
  Packing packing = build_packing(config_, &packing_report_);
  config_.breaking = link_strengths(config_, packing_report_);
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
  // The depth of every particle and link midpoint; those deeper than the band (in Q) are asked about: the SEM's
  // elements that straddle Γ1 may still cover them (overlap_hole.hpp).
  const double tolerance = 1e-9 * packing.spacing;
  particle_depth_.resize(packing.n_particles());
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    particle_depth_[i] = overlap.depth_in_patch(packing.x[i], packing.z[i]);
    if (particle_depth_[i] > overlap.overlap_width + tolerance) deep_particles_.push_back(i);
  }
  link_depth_.resize(packing.n_links());
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    const auto i = static_cast<std::size_t>(packing.first[l]), j = static_cast<std::size_t>(packing.second[l]);
    link_depth_[l] = overlap.depth_in_patch(0.5 * (packing.x[i] + packing.x[j]), 0.5 * (packing.z[i] + packing.z[j]));
    if (link_depth_[l] > overlap.overlap_width + tolerance) deep_links_.push_back(l);
  }
  // A source must lie where the DEM is alone: deeper than the band (its coverage is asked with the rest).
  if (config_.source) {
    const double depth = overlap.depth_in_patch(config_.source->x, config_.source->z);
    if (!(depth > overlap.overlap_width + tolerance)) {
      throw Error(config_.source_file + ": the DEM's source at (x, z) = (" + format_number(config_.source->x) + ", " +
                  format_number(config_.source->z) + ") m lies " +
                  (depth < 0.0 ? std::string("outside the patch") : "in the bridging band (" + format_number(depth) +
                                                                      " m from the patch's interface sides, < width " +
                                                                      format_number(overlap.overlap_width) + " m)") +
                  ", where the models share the medium: put it in the DEM-only region, or give it to the SEM outside "
                  "the patch");
    }
  }
  unweighted_ = std::make_unique<Packing>(std::move(packing));
  finish_setup(std::vector<std::uint8_t>(n_queried(), 0));
}

std::size_t DemParticipant::n_queried() const {
  return deep_particles_.size() + deep_links_.size() + (config_.source ? 1 : 0);
}

protocol::CoverageQuery DemParticipant::coverage_query() const {
  protocol::CoverageQuery query;
  const Packing& packing = unweighted_ ? *unweighted_ : model_->packing();
  for (const std::size_t i : deep_particles_) {
    query.x_m.push_back(packing.x[i]);
    query.z_m.push_back(packing.z[i]);
  }
  for (const std::size_t l : deep_links_) {
    const auto i = static_cast<std::size_t>(packing.first[l]), j = static_cast<std::size_t>(packing.second[l]);
    query.x_m.push_back(0.5 * (packing.x[i] + packing.x[j]));
    query.z_m.push_back(0.5 * (packing.z[i] + packing.z[j]));
  }
  if (config_.source) {
    query.x_m.push_back(config_.source->x);
    query.z_m.push_back(config_.source->z);
  }
  return query;
}

void DemParticipant::set_coverage(const std::vector<std::uint8_t>& covered) {
  require(unweighted_ != nullptr, "DemParticipant::set_coverage: called twice, or on a standalone DEM");
  require(covered.size() == n_queried(), "DemParticipant::set_coverage: " + std::to_string(covered.size()) +
                                            " answers for " + std::to_string(n_queried()) + " queried points");
  if (config_.source && covered.back() != 0) {
    throw Error(config_.source_file + ": the DEM's source at (x, z) = (" + format_number(config_.source->x) + ", " +
                format_number(config_.source->z) + ") m lies in an SEM element that straddles Γ1, where both models "
                "are present: move it deeper into the DEM-only region");
  }
  if (std::find(covered.begin(), covered.end(), std::uint8_t{1}) != covered.end()) finish_setup(covered);
  const auto n_covered = static_cast<std::size_t>(std::count(covered.begin(), covered.begin() + static_cast<long>(deep_particles_.size()), std::uint8_t{1}));
  if (n_covered > 0) {
    Logger("dem").info(std::to_string(n_covered) + " particles deeper than the band lie in SEM elements that straddle "
                       "Γ1: weighted " + format_number(overlap_->inner_discrete_weight()) +
                       (overlap_->multipliers == MultiplierPlacement::band ? ", and tied" : ""));
  }
  unweighted_.reset();  // the set-up copy is no longer needed
  if (ranks_ != nullptr) decompose();
}

void DemParticipant::decompose() {
  whole_points_ = interface_points();
  whole_operator_ = interface_operator();
  whole_material_ = interface_material();
  if (config_.snapshots.every > 0 && ranks_->rank() == 0) {
    whole_packing_ = std::make_unique<Packing>(model_->packing());
  }
  model_ = model_->part_for_rank(*ranks_);  // the whole model is released here
  interface_local_.assign(interface_particles_.size(), -1);
  interface_owned_.assign(interface_particles_.size(), 0);
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    interface_local_[k] = model_->held_particle(interface_particles_[k]);
    interface_owned_[k] = interface_local_[k] >= 0 && model_->owns_particle(interface_local_[k]) ? 1 : 0;
  }
  seismograms_ = empty_seismograms(model_->receivers());
}

double DemParticipant::shared_multiplier_work() const {
  if (ranks_ == nullptr) return multiplier_work_;
  return ranks_->all_gather(std::vector<double>{multiplier_work_})[0];  // rank 0's sum
}

void DemParticipant::finish_setup(const std::vector<std::uint8_t>& covered) {
  Packing packing = *unweighted_;
  const PartitionOfUnity& overlap = *overlap_;
  // α2 on every particle and link: 1 in the DEM-only region, the ramp's complement in the band, and 1 − α1 where
  // the SEM covers a point of Q. A particle on Γ2 may compute a depth of −1e-13: it takes the band's edge value,
  // never 0.
  const double edge_value = overlap.outer_discrete_weight();
  const double covered_value = overlap.inner_discrete_weight();
  auto weight = [&](double depth, double x, double z) {
    return depth < 0.0 ? edge_value : overlap.discrete_weight(x, z);
  };
  std::vector<double> particle_weight(packing.n_particles()), link_weight(packing.n_links());
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    particle_weight[i] = weight(particle_depth_[i], packing.x[i], packing.z[i]);
  }
  for (std::size_t l = 0; l < packing.n_links(); ++l) {
    const auto i = static_cast<std::size_t>(packing.first[l]), j = static_cast<std::size_t>(packing.second[l]);
    link_weight[l] = weight(link_depth_[l], 0.5 * (packing.x[i] + packing.x[j]), 0.5 * (packing.z[i] + packing.z[j]));
  }
  std::vector<char> particle_covered(packing.n_particles(), 0);
  for (std::size_t k = 0; k < deep_particles_.size(); ++k) {
    if (covered[k] == 0) continue;
    particle_weight[deep_particles_[k]] = covered_value;
    particle_covered[deep_particles_[k]] = 1;
  }
  for (std::size_t k = 0; k < deep_links_.size(); ++k) {
    if (covered[deep_particles_.size() + k] != 0) link_weight[deep_links_[k]] = covered_value;
  }
  apply_energy_weights(packing, particle_weight, link_weight);
  // Multipliers. With `multipliers = "edges"`: the particles within one spacing of Γ2 (the patch's edge facing
  // the SEM) or of Γ1 (the hole's edge), on the band's side of each, so that every multiplier point lies inside
  // both models. The "within half a spacing of Γ" (a window a wide, centred on Γ) would put points of Γ1
  // inside the SEM's hole; a one-sided window must be a whole spacing wide, or a lattice row (0.866 a apart) can
  // miss it — with a/2, lamb_coupled_small.toml had no multiplier on the bottom of Γ1 and missed monolithic by
  // 12 % (docs/COUPLING.md). With `multipliers = "band"`: every particle where both models are present: the
  // band, 0 ≤ d ≤ w, and the particles of Q that the SEM still covers.
  const double window = packing.spacing;
  const double tolerance = 1e-9 * packing.spacing;
  const double w = overlap.overlap_width;
  const bool whole_band = overlap.multipliers == MultiplierPlacement::band;
  interface_particles_.clear();
  std::vector<std::size_t> per_side(overlap.n_sides(), 0);
  for (std::size_t i = 0; i < packing.n_particles(); ++i) {
    const double depth = particle_depth_[i];
    const bool in_band = depth >= -tolerance && depth <= w + tolerance;
    // Half-open windows [0, a) and (w − a, w]: one particle per lattice row across a vertical edge, one row (two
    // when a row lies within 0.134 a of Γ) along a horizontal one.
    const bool near_gamma2 = depth >= -tolerance && depth < window - tolerance;
    const bool near_gamma1 = depth > w - window + tolerance && depth <= w + tolerance;
    if (whole_band ? (in_band || particle_covered[i] != 0) : (near_gamma2 || near_gamma1)) {
      interface_particles_.push_back(i);
      if (in_band) {  // the interface side it is tied along: the nearest one
        std::size_t nearest = 0;
        double best = std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < overlap.n_sides(); ++k) {
          if (overlap.free_surface[k]) continue;
          const double distance = overlap.distance_to_side_line(k, packing.x[i], packing.z[i]);
          if (distance < best) {
            best = distance;
            nearest = k;
          }
        }
        ++per_side[nearest];
      }
    }
  }
  for (std::size_t k = 0; k < overlap.n_sides(); ++k) {
    if (overlap.free_surface[k] || per_side[k] > 0) continue;
    throw Error(config_.source_file + ": [coupling.overlap] width = " + format_number(w) + " m: the band along the " +
                "patch's " + overlap.describe_side(k) + " holds no DEM particle " +
                (whole_band ? "" : "within one spacing of Γ ") + "(packing spacing " + format_number(packing.spacing) +
                " m), so nothing ties the models there; widen the band (w of a few spacings at least) or refine the "
                "packing");
  }
  // Where both models are present (α2 < 1: the band, and the points of Q the SEM still covers) the links stay
  // elastic: the SEM there cannot fail, and the multipliers hold the DEM to it (docs/COUPLING.md, "Fracture and
  // the band"). Failure stops at the band; record() says when it reaches it.
  std::vector<std::size_t> shared_links;
  for (std::size_t l = 0; l < link_weight.size() && config_.breaking.enabled(); ++l) {
    if (link_weight[l] < 1.0) shared_links.push_back(l);
  }
  const std::size_t n_links = packing.n_links();
  model_ = std::make_unique<DemModel>(std::move(packing), fastest_material(config_), config_.breaking, config_.source,
                                      config_.receivers, config_.source_file, shared_links);
  enable_contact(*model_, config_);
  n_elastic_ = shared_links.size();
  if (n_elastic_ > 0) {
    Logger("dem").info(std::to_string(n_elastic_) + " links where the SEM is present too (the bridging band) are "
                       "kept elastic; the others of the " + std::to_string(n_links) +
                       " can fail (docs/COUPLING.md, \"Fracture and the band\")");
  }
  // One process: each interface particle is held and owned here.
  interface_local_.assign(interface_particles_.begin(), interface_particles_.end());
  interface_owned_.assign(interface_particles_.size(), 1);
  seismograms_ = empty_seismograms(model_->receivers());
}

protocol::InterfacePoints DemParticipant::interface_points() const {
  if (whole_points_) return *whole_points_;
  protocol::InterfacePoints points;
  for (const std::size_t i : interface_particles_) {
    points.x_m.push_back(model_->packing().x[i]);
    points.z_m.push_back(model_->packing().z[i]);
  }
  return points;
}

runtime::InterfaceMaterial DemParticipant::interface_material() const {
  if (whole_material_) return *whole_material_;
  // Each particle's material is the one at its position (make_triangular_lattice).
  const MaterialModel materials = material_model(config_);
  runtime::InterfaceMaterial out;
  out.origin = config_.material_origin;
  for (const std::size_t i : interface_particles_) {
    const double x = model_->packing().x[i], z = model_->packing().z[i];
    out.add_point(materials.at(x, z), materials.origin_at(x, z));
  }
  return out;
}

InterfaceOperatorParts DemParticipant::interface_operator() const {
  if (whole_operator_) return *whole_operator_;
  InterfaceOperatorParts h;  // C2 M2⁻¹ C2ᵀ with C2 = −selection: diag(1/m)
  h.matrix.n_rows = static_cast<std::int64_t>(2 * interface_particles_.size());
  const std::vector<double>& inverse_mass = model_->inverse_mass();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    const double value = inverse_mass[interface_particles_[k]];
    for (int c = 0; c < 2; ++c) {
      h.matrix.add(static_cast<std::int64_t>(2 * k + c), static_cast<std::int64_t>(2 * k + c), value);
    }
  }
  return h;
}

double DemParticipant::stable_time_step() const { return 0.98 * model_->time_step_limits().stability; }

void DemParticipant::set_time_step(double time_step) {
  model_->set_time_step(time_step);
  increment_.assign(2 * interface_particles_.size(), 0.0);
  root_increment_.assign(2 * interface_particles_.size(), 0.0);
  multipliers_previous_.assign(2 * interface_particles_.size(), 0.0);
  multiplier_work_ = 0.0;
  energy_multiplier_work_ = 0.0;
  if (writes_snapshots_ && snapshot_every_ > 0 && !snapshots_) {
    snapshots_ = std::make_unique<SnapshotWriter>(snapshot_directory_, snapshot_packing(), snapshot_attributes_);
  }
  max_work_ = 0.0;
  for (Seismogram& s : seismograms_) {
    s.time.clear();
    s.ux.clear();
    s.uz.clear();
  }
  energy_series_.clear();
  energy_level_ = -1;
  progress_.reset();
}

void DemParticipant::predict() {
  const double dt = model_->time_step();
  const auto& v = model_->integrator().velocity();
  const auto& a = model_->integrator().acceleration();
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    if (interface_owned_[k] == 0) continue;  // another rank's row
    for (int c = 0; c < 2; ++c) {
      const std::size_t dof = 2 * static_cast<std::size_t>(interface_local_[k]) + c;
      increment_[2 * k + c] = dt * v[dof] + 0.5 * dt * dt * a[dof];
    }
  }
  model_->predict();
}

std::vector<double> DemParticipant::gather_interface_rows(
    std::size_t per_row, const std::function<void(std::size_t, double*)>& values) const {
  const std::size_t n_rows = interface_particles_.size();
  if (ranks_ == nullptr) {
    std::vector<double> rows(per_row * n_rows);
    for (std::size_t k = 0; k < n_rows; ++k) values(k, rows.data() + per_row * k);
    return rows;
  }
  return ranks_->gather_rows(n_rows, per_row, [&](std::size_t k) { return interface_owned_[k] != 0; }, values);
}

void DemParticipant::interface_acceleration(double* out) const {
  const auto& a = model_->integrator().acceleration();
  if (ranks_ == nullptr) {
    for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
      out[2 * k] = -a[2 * interface_particles_[k]];  // C2 ã2 = −ã2 at the particle
      out[2 * k + 1] = -a[2 * interface_particles_[k] + 1];
    }
    return;
  }
  // An MPI participant: each owner sends rank 0 its rows' −ã2 and the step's u⁺ − u (for the multipliers' work).
  const std::vector<double> rows = gather_interface_rows(4, [&](std::size_t k, double* values) {
    const auto i = static_cast<std::size_t>(interface_local_[k]);
    values[0] = -a[2 * i];
    values[1] = -a[2 * i + 1];
    values[2] = increment_[2 * k];
    values[3] = increment_[2 * k + 1];
  });
  for (std::size_t k = 0; k < rows.size() / 4; ++k) {
    out[2 * k] = rows[4 * k];
    out[2 * k + 1] = rows[4 * k + 1];
    root_increment_[2 * k] = rows[4 * k + 2];
    root_increment_[2 * k + 1] = rows[4 * k + 3];
  }
}

void DemParticipant::apply_interface_multipliers(const double* multipliers) {
  std::vector<double>& a = model_->acceleration();
  const std::vector<double>& inverse_mass = model_->inverse_mass();
  // Every copy of a particle (owner, ghosts) takes Λ; rank 0 (or the one process) sums the work of every row.
  const bool sums_work = ranks_ == nullptr || ranks_->rank() == 0;
  const std::vector<double>& increment = ranks_ != nullptr ? root_increment_ : increment_;
  for (std::size_t k = 0; k < interface_particles_.size(); ++k) {
    const std::int32_t i = interface_local_[k];
    for (int c = 0; c < 2; ++c) {
      // ã − M2⁻¹ C2ᵀ Λ = ã + Λ/m: the interface force on the particle is −C2ᵀ Λ = +Λ.
      if (i >= 0) {
        const auto dof = 2 * static_cast<std::size_t>(i) + static_cast<std::size_t>(c);
        a[dof] += inverse_mass[static_cast<std::size_t>(i)] * multipliers[2 * k + c];
      }
      if (sums_work) {
        multiplier_work_ += 0.5 * (multipliers_previous_[2 * k + c] + multipliers[2 * k + c]) * increment[2 * k + c];
      }
      multipliers_previous_[2 * k + c] = multipliers[2 * k + c];
    }
  }
}

void DemParticipant::record(std::int64_t level, std::int64_t n_steps) {
  const bool last = level == n_steps;
  if (level % config_.output.seismogram_every == 0) record_receivers();
  if (level == 0 || level % config_.output.energy_every == 0 || last) {
    const DemEnergy& e = current_energy();
    energy_series_.append({model_->time(), e.kinetic, e.strain, e.contact, e.released, e.friction, e.source_work,
                           energy_multiplier_work_, e.balance() - energy_multiplier_work_,
                           static_cast<double>(model_->n_broken())});
    if (level == 0) max_work_ = std::max(max_work_, e.total_mechanical());
    check_state();
    if (n_elastic_ > 0) report_band_damage(last);
  }
  // A decomposed model gathers the fields to rank 0, the only rank with a writer (every rank takes part).
  if (snapshot_every_ > 0 && (snapshots_ != nullptr || ranks_ != nullptr) && (level % snapshot_every_ == 0 || last)) {
    const DemModel::Fields fields = model_->gathered_fields();
    if (snapshots_ != nullptr) {
      snapshots_->write(model_->step_index(), model_->time(), fields.displacement, fields.velocity, fields.link_state,
                        fields.link_stiffness);
    }
  }
  if (!progress_on_) return;
  if (!progress_) progress_ = std::make_unique<ProgressReporter>(logger_, n_steps, config_.output.progress_interval);
  if (last) {
    progress_->finish(level, model_->time());
  } else if (level > 0) {
    progress_->update(level, model_->time());
  }
}

void DemParticipant::report_band_damage(bool last) {
  const std::size_t n_past = model_->n_elastic_past_strength();
  if (n_past > 0 && most_elastic_past_strength_ == 0) {
    logger_.warning("t = " + format_number(model_->time()) + " s: " + std::to_string(n_past) + " of the " +
                    std::to_string(n_elastic_) + " links of the bridging band are past their strength; they are "
                    "kept elastic, so the damage stops at the band: enlarge the patch if it must grow further");
  }
  most_elastic_past_strength_ = std::max(most_elastic_past_strength_, n_past);
  if (last && most_elastic_past_strength_ > 0) {
    logger_.warning("up to " + std::to_string(most_elastic_past_strength_) + " links of the bridging band were past "
                    "their strength at once (kept elastic)");
  }
}

void DemParticipant::record_receivers() {
  for (std::size_t r = 0; r < seismograms_.size(); ++r) {
    if (!model_->records_receiver(r)) continue;  // another rank interpolates it
    const auto u = model_->receiver_displacement(r);
    seismograms_[r].time.push_back(model_->time());
    seismograms_[r].ux.push_back(u[0]);
    seismograms_[r].uz.push_back(u[1]);
  }
}

std::vector<Seismogram> DemParticipant::gathered_seismograms() const {
  if (ranks_ == nullptr) return seismograms_;
  // Each rank sends [receiver, n, t (n), ux (n), uz (n)] for the receivers it interpolates.
  std::vector<double> mine;
  for (std::size_t r = 0; r < seismograms_.size(); ++r) {
    if (!model_->records_receiver(r)) continue;
    const Seismogram& s = seismograms_[r];
    mine.push_back(static_cast<double>(r));
    mine.push_back(static_cast<double>(s.time.size()));
    for (const auto* series : {&s.time, &s.ux, &s.uz}) mine.insert(mine.end(), series->begin(), series->end());
  }
  const std::vector<std::vector<double>> all = ranks_->gather(mine, 0);
  if (ranks_->rank() != 0) return {};
  std::vector<Seismogram> gathered = empty_seismograms(model_->receivers());
  for (const std::vector<double>& values : all) {
    for (std::size_t k = 0; k < values.size();) {
      Seismogram& s = gathered[static_cast<std::size_t>(values[k])];
      const auto n = static_cast<std::ptrdiff_t>(values[k + 1]);
      const auto t = values.begin() + static_cast<std::ptrdiff_t>(k) + 2;
      s.time.assign(t, t + n);
      s.ux.assign(t + n, t + 2 * n);
      s.uz.assign(t + 2 * n, t + 3 * n);
      k += 2 + 3 * static_cast<std::size_t>(n);
    }
  }
  return gathered;
}

void DemParticipant::interface_rows_of(const std::vector<double>& field, double* out) const {
  const std::vector<double> rows = gather_interface_rows(2, [&](std::size_t k, double* values) {
    const auto i = static_cast<std::size_t>(interface_local_[k]);
    values[0] = -field[2 * i];
    values[1] = -field[2 * i + 1];
  });
  std::copy(rows.begin(), rows.end(), out);
}

void DemParticipant::interface_displacement(double* out) const { interface_rows_of(model_->integrator().displacement(), out); }

bool DemParticipant::interface_velocity(double* out) const {
  interface_rows_of(model_->integrator().velocity(), out);
  return true;
}

const DemEnergy& DemParticipant::current_energy() const {
  if (energy_level_ != model_->step_index()) {
    energy_ = model_->energy();
    energy_multiplier_work_ = shared_multiplier_work();
    energy_level_ = model_->step_index();
    max_work_ = std::max({max_work_, std::abs(energy_.source_work), std::abs(energy_multiplier_work_)});
  }
  return energy_;
}

std::map<std::string, double> DemParticipant::energies() const {
  const DemEnergy& e = current_energy();
  return {{"kinetic", e.kinetic},
          {"strain", e.strain},
          {"contact", e.contact},
          {"released", e.released},
          {"friction", e.friction},
          {"source_work", e.source_work},
          {"multiplier_work", energy_multiplier_work_}};
}

void DemParticipant::check_state() const {
  // Everything in the DEM came from its initial state, its source or the interface forces: bound its energy by
  // 10x the largest of these so far. The 1e-30 J/m floor keeps round-off-level noise before any signal arrives
  // from stopping the run.
  const DemEnergy& e = current_energy();
  model_->check_state(10.0 * max_work_ + 1e-30, e);
}

void DemParticipant::save_state(StateArchive& archive) const {
  model_->save_state(archive, "dem");
  archive.put("coupling.increment", increment_);
  archive.put("coupling.multipliers_previous", multipliers_previous_);
  archive.put("coupling.multiplier_work", multiplier_work_);
  archive.put_seismograms("receivers", seismograms_);
  archive.put_table("energy", energy_series_);
  archive.put("max_work", max_work_);
}

void DemParticipant::load_state(const StateArchive& archive) {
  model_->load_state(archive, "dem");
  increment_ = archive.doubles("coupling.increment", increment_.size());
  multipliers_previous_ = archive.doubles("coupling.multipliers_previous", multipliers_previous_.size());
  multiplier_work_ = archive.number("coupling.multiplier_work");
  archive.get_seismograms("receivers", seismograms_);
  energy_series_ = archive.get_table("energy");
  max_work_ = archive.number("max_work");
  energy_level_ = -1;
  if (snapshots_ != nullptr) {
    snapshots_->resume_after(model_->step_index());  // the snapshots written after the checkpoint are dropped
  }
}

}  // namespace cosim::dem
