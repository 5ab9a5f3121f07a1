#include "cosim/runtime/coupled_participant.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/output.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"

namespace cosim::runtime {

void InterfaceMaterial::add_point(const Material& material, const std::string& where) {
  density.push_back(material.density);
  lambda.push_back(material.lambda);
  mu.push_back(material.mu);
  if (origin.empty()) {
    origin = where;
  } else if (origin != where && origin.find(where) == std::string::npos) {
    origin += ", " + where;
  }
}

protocol::InterfacePoints CoupledModel::interface_points() const {
  throw Error("this model does not own interface points (it is a point receiver)");
}

void CoupledModel::set_coverage(const std::vector<std::uint8_t>& covered) {
  require(covered.empty(), "this model asked about no point but received " + std::to_string(covered.size()) +
                               " coverage answers");
}

std::vector<std::uint8_t> CoupledModel::coverage(const protocol::CoverageQuery& query) const {
  require(query.n_points() == 0, "this model cannot tell which of " + std::to_string(query.n_points()) +
                                     " queried points it covers");
  return {};
}

void CoupledModel::set_interface_points(const protocol::InterfacePoints& /*points*/) {
  throw Error("this model does not receive interface points (it is the point owner)");
}

void CoupledModel::save_state(StateArchive& /*archive*/) const {
  throw Error("this model does not support checkpoints");
}

void CoupledModel::load_state(const StateArchive& /*archive*/) {
  throw Error("this model does not support checkpoints (cannot restart it)");
}

std::string checkpoint_file(const std::string& directory, std::int64_t level, int rank, int n_ranks) {
  const std::string base = directory + "/checkpoint_" + std::to_string(level);
  return n_ranks > 1 ? base + "_rank" + std::to_string(rank) + ".h5" : base + ".h5";
}

namespace {

// The participant's rank and number of ranks (0 of 1 for one process).
struct RankOf {
  int rank = 0, size = 1;
};

RankOf rank_of(const Communicator* ranks) {
  return ranks == nullptr ? RankOf{} : RankOf{ranks->rank(), ranks->size()};
}

// What identifies a participant's checkpoint besides the model's own state.
void put_identity(StateArchive& archive, const ParticipantOptions& options, std::int64_t level, double time_step,
                  RankOf ranks) {
  archive.put_text("participant", options.name);
  archive.put_text("config_hash", options.config_hash);
  archive.put_integer("level", level);
  archive.put("time_step", time_step);
  archive.put_integer("rank", ranks.rank);
  archive.put_integer("n_ranks", ranks.size);
}

void check_identity(const StateArchive& archive, const ParticipantOptions& options, std::int64_t level,
                    double time_step, RankOf ranks) {
  const std::string& file = archive.source();
  // Checkpoints written before MPI participants existed are of one process.
  const std::int64_t written_ranks = archive.contains("n_ranks") ? archive.integer("n_ranks") : 1;
  const std::int64_t written_rank = archive.contains("rank") ? archive.integer("rank") : 0;
  if (written_ranks != ranks.size || written_rank != ranks.rank) {
    throw Error(file + ": written by rank " + std::to_string(written_rank) + " of a participant on " +
                std::to_string(written_ranks) + " rank(s); this is rank " + std::to_string(ranks.rank) + " of " +
                std::to_string(ranks.size) + ": restart the participant on " + std::to_string(written_ranks) +
                " rank(s) (mpirun -np " + std::to_string(written_ranks) + ")");
  }
  if (archive.text("participant") != options.name) {
    throw Error(file + ": a checkpoint of participant '" + archive.text("participant") + "', not of '" + options.name +
                "'");
  }
  if (archive.text("config_hash") != options.config_hash) {
    throw Error(file + ": written with a configuration whose hash is " + archive.text("config_hash") +
                ", this run's is " + options.config_hash + ": a restart needs the configuration of the checkpoint");
  }
  if (archive.integer("level") != level) {
    throw Error(file + ": holds time level " + std::to_string(archive.integer("level")) + ", the coupler resumes at " +
                std::to_string(level));
  }
  if (archive.number("time_step") != time_step) {
    throw Error(file + ": written with dt = " + format_number(archive.number("time_step")) + " s, the coupler now "
                "sets dt = " + format_number(time_step) + " s");
  }
}

// This rank's checkpoint file of `level`, or an error that names the number of ranks the checkpoint was written on
// when this run has another (its file is then missing: checkpoint_<level>.h5 against checkpoint_<level>_rank<R>.h5).
std::string checkpoint_to_read(const std::string& directory, std::int64_t level, RankOf ranks) {
  const std::string file = checkpoint_file(directory, level, ranks.rank, ranks.size);
  if (std::filesystem::exists(file)) return file;
  int written_ranks = 0;  // checkpoint_<level>_rank0.h5, _rank1.h5, ...
  while (std::filesystem::exists(checkpoint_file(directory, level, written_ranks, 2))) ++written_ranks;
  const bool one_process = std::filesystem::exists(checkpoint_file(directory, level));
  if (written_ranks > 0 || one_process) {
    const std::string how = one_process ? "as one process: restart it without mpirun"
                                        : "on " + std::to_string(written_ranks) + " MPI ranks: restart it with mpirun -np " +
                                              std::to_string(written_ranks);
    throw Error(file + " does not exist: the checkpoint of time level " + std::to_string(level) +
                " was written by this participant " + how + " (this is rank " + std::to_string(ranks.rank) + " of " +
                std::to_string(ranks.size) + ")");
  }
  return file;  // missing altogether: StateArchive::read says so
}

// Writes checkpoint_<level>.h5 (one per rank on an MPI participant) atomically and removes the ones older than
// the previous checkpoint (the coupler may not have committed `level` yet if it crashes now: the previous one
// must stay).
void write_checkpoint(const CoupledModel& model, const ParticipantOptions& options, std::int64_t level,
                      double time_step, RankOf ranks, std::vector<std::int64_t>& written_levels) {
  require(!options.checkpoint_directory.empty(), "participant '" + options.name + "' was asked for a checkpoint but "
                                                 "has no checkpoint directory");
  make_directory(options.checkpoint_directory);
  StateArchive archive;
  put_identity(archive, options, level, time_step, ranks);
  model.save_state(archive);
  archive.write_atomically(checkpoint_file(options.checkpoint_directory, level, ranks.rank, ranks.size));
  written_levels.push_back(level);
  while (written_levels.size() > 2) {
    std::remove(checkpoint_file(options.checkpoint_directory, written_levels.front(), ranks.rank, ranks.size).c_str());
    written_levels.erase(written_levels.begin());
  }
}

protocol::InterfaceOperator to_message(InterfaceOperatorParts h, double stable_dt, double coarse_stable_dt,
                                       InterfaceMaterial material) {
  protocol::InterfaceOperator message;  // both triangles, as SparseTriplets holds them
  message.n_rows = h.matrix.n_rows;
  message.rows = std::move(h.matrix.rows);
  message.cols = std::move(h.matrix.cols);
  message.values = std::move(h.matrix.values);
  message.n_inner = h.n_inner;
  message.factor_rows = std::move(h.factor_rows);
  message.factor_cols = std::move(h.factor_cols);
  message.factor_values = std::move(h.factor_values);
  message.inner = std::move(h.inner);
  message.stable_dt_s = stable_dt;
  message.coarse_stable_dt_s = coarse_stable_dt;
  message.density_kg_per_m3 = std::move(material.density);
  message.lambda_Pa = std::move(material.lambda);
  message.mu_Pa = std::move(material.mu);
  message.material_origin = std::move(material.origin);
  return message;
}

}  // namespace

void CoupledModel::set_time_step_ratio(std::int64_t ratio) {
  if (ratio != 1) {
    throw Error("the coupler asks this participant to take one step every " + std::to_string(ratio) +
                " levels, but it steps at every level (it reported no step of its own)");
  }
}

void CoupledModel::step() {
  predict();
  compute_free_acceleration();
  correct();
}

ParticipantSession::ParticipantSession(transport::Endpoint* endpoint, CoupledModel& model, ParticipantOptions options,
                                       const Communicator* ranks)
    : endpoint_(endpoint), ranks_(ranks != nullptr && ranks->size() > 1 ? ranks : nullptr), model_(model),
      options_(std::move(options)) {
  const bool is_root = ranks_ == nullptr || ranks_->rank() == 0;
  require(is_root == (endpoint_ != nullptr), "ParticipantSession: rank 0 (only) holds the connection to the coupler");
}

Bytes ParticipantSession::receive_shared(std::chrono::milliseconds timeout) {
  Bytes bytes;
  if (root()) bytes = endpoint_->receive_from("coupler", timeout);
  if (ranks_ != nullptr) {
    ranks_->broadcast(bytes, 0);
    broadcast_bytes_ += bytes.size();
  }
  return bytes;
}

void ParticipantSession::send(const protocol::Message& message) {
  if (root()) protocol::send_message(*endpoint_, "coupler", message);
}

void ParticipantSession::start() {
  const Logger logger(options_.name);
  const std::string coupler = "coupler";
  if (root()) {
    protocol::Hello hello;
    hello.participant = options_.name;
    hello.role = model_.role();
    hello.config_hash = options_.config_hash;
    hello.process_id = protocol::current_process_id();
    protocol::join_coupling(*endpoint_, hello, options_.setup_timeout, coupler);
  }
  if (ranks_ != nullptr) ranks_->barrier();  // every rank past the handshake (a rejected one aborts them all)
  logger.info("joined the coupling as " + protocol::to_string(model_.role()) +
              (ranks_ != nullptr ? " on " + std::to_string(ranks_->size()) + " MPI ranks" : std::string()));

  const auto timeout = options_.setup_timeout;
  std::size_t n_points = 0;
  if (model_.role() == protocol::Role::point_owner) {
    const protocol::CoverageQuery query = model_.coverage_query();
    send(query);
    const auto coverage = protocol::decode_as<protocol::Coverage>(receive_shared(timeout), coupler, "during setup");
    require(coverage.covered.size() == query.n_points(),
            "the coverage answer holds " + std::to_string(coverage.covered.size()) + " values for " +
                std::to_string(query.n_points()) + " queried points");
    model_.set_coverage(coverage.covered);
    const protocol::InterfacePoints points = model_.interface_points();
    n_rows_ = points.n_rows();
    n_points = points.n_points();
    send(points);
  } else {
    const auto query = protocol::decode_as<protocol::CoverageQuery>(receive_shared(timeout), coupler, "during setup");
    send(protocol::Coverage{model_.coverage(query)});
    const auto points = protocol::decode_as<protocol::InterfacePoints>(receive_shared(timeout), coupler, "during setup");
    model_.set_interface_points(points);
    n_rows_ = points.n_rows();
    n_points = points.n_points();
  }
  logger.info(std::to_string(n_points) + " interface points");
  InterfaceOperatorParts h = model_.interface_operator();
  const double stable_dt = model_.stable_time_step();
  const double coarse_stable_dt = model_.coarse_stable_time_step();
  InterfaceMaterial material = model_.interface_material();
  if (root()) {
    require(static_cast<std::size_t>(h.n_rows()) == n_rows_, "interface operator has " + std::to_string(h.n_rows()) +
                                                                 " rows for " + std::to_string(n_rows_) +
                                                                 " interface rows");
  }
  send(to_message(std::move(h), stable_dt, coarse_stable_dt, std::move(material)));

  settings_ = protocol::decode_as<protocol::RunSettings>(receive_shared(timeout), coupler, "during setup");
  model_.set_time_step_ratio(settings_.time_step_ratio);
  model_.set_time_step(settings_.time_step_s);
  if (settings_.start_level > 0) {
    require(!options_.checkpoint_directory.empty(),
            "participant '" + options_.name + "': the coupler resumes a run but this participant has no checkpoint "
            "directory");
    const RankOf rank = rank_of(ranks_);
    const StateArchive archive =
        StateArchive::read(checkpoint_to_read(options_.checkpoint_directory, settings_.start_level, rank));
    check_identity(archive, options_, settings_.start_level, settings_.time_step_s, rank);
    model_.load_state(archive);
    written_levels_.push_back(settings_.start_level);
    logger.info("resumed from " + archive.source() + " (time level " + std::to_string(settings_.start_level) + ")");
  } else {
    // Level 0 constrains the initial acceleration, so that both models start with the same interface
    // kinematics; level k ≥ 1 is the step from (k−1) dt to k dt.
    exchange(0);
  }
}

void ParticipantSession::send_energy(std::int64_t level) {
  protocol::EnergyReport report;
  report.level = level;
  report.time_s = static_cast<double>(level) * settings_.time_step_s;
  report.energies_J_per_m = model_.energies();
  report.interface_displacement_m.resize(n_rows_);
  model_.interface_displacement(report.interface_displacement_m.data());
  report.interface_velocity_m_per_s.resize(n_rows_);
  if (!model_.interface_velocity(report.interface_velocity_m_per_s.data())) report.interface_velocity_m_per_s.clear();
  send(report);
}

void ParticipantSession::exchange(std::int64_t level) {
  const std::string coupler = "coupler";
  protocol::FreeAcceleration free_acceleration;
  free_acceleration.level = level;
  free_acceleration.time_s = static_cast<double>(level) * settings_.time_step_s;
  free_acceleration.values.resize(n_rows_);
  model_.interface_acceleration(free_acceleration.values.data());
  send(free_acceleration);
  // The coupler may precede a level's Multipliers with a Checkpoint request for that level.
  Bytes bytes = receive_shared(options_.step_timeout);
  checkpoint_.reset();
  if (protocol::peek_header(bytes, coupler).type_tag == static_cast<std::uint64_t>(protocol::MessageType::checkpoint)) {
    checkpoint_ = protocol::decode_as<protocol::Checkpoint>(bytes, coupler);
    if (checkpoint_->level != level) {
      throw protocol::ProtocolError("Checkpoint for level " + std::to_string(checkpoint_->level) + " from '" + coupler +
                                    "' arrived at level " + std::to_string(level));
    }
    bytes = receive_shared(options_.step_timeout);
  }
  const auto multipliers = protocol::decode_level<protocol::Multipliers>(bytes, coupler, level, n_rows_);
  model_.apply_interface_multipliers(multipliers.values.data());
}

bool ParticipantSession::finish_level(std::int64_t level) {
  const bool reports = settings_.energy_every > 0;
  if (reports && (level == 0 || level % settings_.energy_every == 0 || level == settings_.n_steps)) {
    if (level > 0) model_.check_state();
    send_energy(level);
  }
  if (!checkpoint_ || level == 0) return false;
  write_checkpoint(model_, options_, level, settings_.time_step_s, rank_of(ranks_), written_levels_);
  if (ranks_ != nullptr) ranks_->barrier();  // every rank's file is written before the coupler hears of it
  send(protocol::CheckpointWritten{level});
  return checkpoint_->stop;
}

void ParticipantSession::close(const ParticipantResult& result) {
  if (root()) {
    protocol::send_message(*endpoint_, "coupler", protocol::Goodbye{});
    endpoint_->expect_disconnect("coupler");
    endpoint_->close();
  }
  const Logger logger(options_.name);
  logger.info(result.stopped ? "stopped after time level " + std::to_string(result.last_level) + " (checkpoint written)"
                             : "finished " + std::to_string(settings_.n_steps) + " coupled steps");
  if (ranks_ != nullptr && result.last_level > settings_.start_level) {
    logger.info("rank 0 broadcast " + std::to_string(broadcast_bytes_) + " bytes of the coupler's messages to the " +
                std::to_string(ranks_->size() - 1) + " other rank(s), " +
                format_number(static_cast<double>(broadcast_bytes_) /
                              static_cast<double>(result.last_level - settings_.start_level + 1)) +
                " per time level");
  }
}

ParticipantResult run_time_loop(CoupledModel& model, ParticipantSession* session, std::int64_t n_steps,
                                std::int64_t start, double time_step) {
  ParticipantResult result{n_steps, start, time_step, false};
  if (start == 0) {
    model.record(0, n_steps);
    if (session != nullptr) session->finish_level(0);
  }
  for (std::int64_t level = start + 1; level <= n_steps; ++level) {
    if (session == nullptr) {
      model.step();
    } else {
      model.predict();
      model.compute_free_acceleration();
      session->exchange(level);
      model.correct();
    }
    model.record(level, n_steps);
    result.last_level = level;
    if (session != nullptr && session->finish_level(level)) {
      result.stopped = true;
      break;
    }
  }
  return result;
}

ParticipantResult run_coupled_participant(transport::Endpoint* endpoint, CoupledModel& model,
                                          const ParticipantOptions& options, const Communicator* ranks) {
  try {
    ParticipantSession session(endpoint, model, options, ranks);
    session.start();
    const ParticipantResult result =
        run_time_loop(model, &session, session.n_steps(), session.start_level(), session.time_step());
    session.close(result);
    return result;
  } catch (const protocol::PeerAborted&) {
    throw;  // the coupler stopped the run: nothing to tell it
  } catch (const std::exception& error) {
    if (endpoint != nullptr) protocol::abort_peers(*endpoint, {"coupler"}, options.name + ": " + error.what());
    throw;
  }
}

ParticipantResult connect_and_run(const CouplingConfig& coupling, const std::string& config_file,
                                  const std::string& name, const std::string& url, CoupledModel& model,
                                  const std::string& output_directory, const Communicator* ranks) {
  const std::string address = url.empty() ? coupling.url : url;
  require(address != "auto", config_file + ": [coupling] url = \"auto\" is resolved by the coupler; start this "
                             "participant with --connect URL (coupler run passes it)");
  const bool root = ranks == nullptr || ranks->rank() == 0;
  std::unique_ptr<transport::Endpoint> endpoint;  // rank 0's connection; the other ranks follow it
  if (root) {
    endpoint =
        transport::make_connected_endpoint(address, name, "coupler", participant_endpoint_options(coupling, name));
  }
  ParticipantOptions options;
  options.name = name;
  options.config_hash = coupling.config_hash;
  options.setup_timeout = coupling.setup_timeout;
  options.step_timeout = coupling.step_timeout;
  options.checkpoint_directory = output_directory + "/checkpoint";
  return run_coupled_participant(endpoint.get(), model, options, ranks);
}

}  // namespace cosim::runtime
