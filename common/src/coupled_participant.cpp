#include "cosim/common/coupled_participant.hpp"

#include <cmath>

#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"
#include "cosim/common/session.hpp"

namespace cosim::coupling {

protocol::InterfacePoints CoupledModel::interface_points() const {
  throw Error("this model does not own interface points (it is a point receiver)");
}

void CoupledModel::set_interface_points(const protocol::InterfacePoints& /*points*/) {
  throw Error("this model does not receive interface points (it is the point owner)");
}

namespace {

protocol::InterfaceOperator to_message(const SparseTriplets& h, double stable_dt) {
  protocol::InterfaceOperator message;  // both triangles, as SparseTriplets holds them
  message.n_rows = h.n_rows;
  message.rows = h.rows;
  message.cols = h.cols;
  message.values = h.values;
  message.stable_dt_s = stable_dt;
  return message;
}

ParticipantResult run(transport::Endpoint& endpoint, CoupledModel& model, const ParticipantOptions& options) {
  const Logger logger(options.name);
  const std::string coupler = "coupler";
  protocol::Hello hello;
  hello.participant = options.name;
  hello.role = model.role();
  hello.config_hash = options.config_hash;
  hello.process_id = protocol::current_process_id();
  protocol::join_coupling(endpoint, hello, options.setup_timeout, coupler);
  logger.info("joined the coupling as " + protocol::to_string(model.role()));

  std::size_t n_rows = 0;
  if (model.role() == protocol::Role::point_owner) {
    const protocol::InterfacePoints points = model.interface_points();
    n_rows = points.n_rows();
    protocol::send_message(endpoint, coupler, points);
  } else {
    const auto points =
        protocol::receive_message<protocol::InterfacePoints>(endpoint, coupler, options.setup_timeout, "during setup");
    model.set_interface_points(points);
    n_rows = points.n_rows();
  }
  logger.info(std::to_string(n_rows / 2) + " interface points");
  const SparseTriplets h = model.interface_operator();
  require(static_cast<std::size_t>(h.n_rows) == n_rows, "interface operator has " + std::to_string(h.n_rows) +
                                                             " rows for " + std::to_string(n_rows) + " interface rows");
  protocol::send_message(endpoint, coupler, to_message(h, model.stable_time_step()));

  const auto settings =
      protocol::receive_message<protocol::RunSettings>(endpoint, coupler, options.setup_timeout, "during setup");
  model.set_time_step(settings.time_step_s);

  auto send_energy = [&](std::int64_t level, double time) {
    protocol::EnergyReport report;
    report.step = level;
    report.time_s = time;
    report.energies_J_per_m = model.energies();
    report.interface_displacement_m.resize(n_rows);
    model.interface_displacement(report.interface_displacement_m.data());
    protocol::send_message(endpoint, coupler, report);
  };
  // One exchange per time level k = 0..n_steps (t = k dt). Level 0 constrains the initial acceleration, so
  // that both models start with the same interface kinematics; level k ≥ 1 is the step from (k−1) dt to k dt.
  auto exchange = [&](std::int64_t level, double time) {
    protocol::FreeAcceleration free_acceleration;
    free_acceleration.step = level;
    free_acceleration.time_s = time;
    free_acceleration.values.resize(n_rows);
    model.interface_acceleration(free_acceleration.values.data());
    protocol::send_message(endpoint, coupler, free_acceleration);
    const auto multipliers = protocol::decode_step<protocol::Multipliers>(
        endpoint.receive_from(coupler, options.step_timeout), coupler, level, n_rows);
    model.apply_interface_multipliers(multipliers.values.data());
  };
  const bool reports = settings.energy_every > 0;
  exchange(0, 0.0);
  if (reports) send_energy(0, 0.0);
  for (std::int64_t level = 1; level <= settings.n_steps; ++level) {
    const double time = static_cast<double>(level) * settings.time_step_s;
    model.predict();
    model.compute_free_acceleration();
    exchange(level, time);
    model.correct();
    if (reports && (level % settings.energy_every == 0 || level == settings.n_steps)) {
      model.check_state();
      send_energy(level, time);
    }
  }
  protocol::send_message(endpoint, coupler, protocol::Goodbye{});
  endpoint.expect_disconnect(coupler);
  endpoint.close();
  logger.info("finished " + std::to_string(settings.n_steps) + " coupled steps");
  return {settings.n_steps, settings.time_step_s};
}

}  // namespace

ParticipantResult run_coupled_participant(transport::Endpoint& endpoint, CoupledModel& model,
                                          const ParticipantOptions& options) {
  try {
    return run(endpoint, model, options);
  } catch (const protocol::PeerAborted&) {
    throw;  // the coupler stopped the run: nothing to tell it
  } catch (const std::exception& error) {
    protocol::abort_peers(endpoint, {"coupler"}, options.name + ": " + error.what());
    throw;
  }
}

ParticipantResult connect_and_run(const CouplingConfig& coupling, const std::string& config_file,
                                  const std::string& name, const std::string& url, CoupledModel& model) {
  const std::string address = url.empty() ? coupling.url : url;
  require(address != "auto", config_file + ": [coupling] url = \"auto\" is resolved by the coupler; start this "
                             "participant with --connect URL (coupler run passes it)");
  auto endpoint = transport::make_connected_endpoint(address, name);
  ParticipantOptions options;
  options.name = name;
  options.config_hash = coupling.config_hash;
  options.setup_timeout = coupling.setup_timeout;
  options.step_timeout = coupling.step_timeout;
  return run_coupled_participant(*endpoint, model, options);
}

}  // namespace cosim::coupling
