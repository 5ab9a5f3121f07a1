#pragma once
// Test support: a coupled run inside the test process. The coupler runs on the calling thread over `url` (an
// inproc-hub:// or ipc:// address it binds), each participant in a thread of its own through
// run_coupled_participant. Errors are rethrown after every thread has joined: the coupler's first, then the
// participants' in their order. Shared by tests/coupler/test_coupling_loop.cpp and the plane-wave tests.

#include <chrono>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "cosim/runtime/coupled_participant.hpp"
#include "cosim/runtime/transport.hpp"
#include "cosim/coupler/coupling_loop.hpp"

namespace cosim::testing {

struct InProcessParticipant {
  cosim::runtime::CoupledModel& model;
  cosim::runtime::ParticipantOptions options;  ///< options.name is the participant's name
};

inline cosim::coupler::CouplerResult run_in_process(const std::string& url,
                                                    const cosim::coupler::CouplerSettings& settings,
                                                    const std::vector<InProcessParticipant>& participants) {
  auto coupler_endpoint = cosim::transport::make_bound_endpoint(url);
  std::vector<std::exception_ptr> errors(participants.size());
  std::vector<std::thread> threads;
  threads.reserve(participants.size());
  for (std::size_t p = 0; p < participants.size(); ++p) {
    threads.emplace_back([&, p] {
      try {
        auto endpoint = cosim::transport::make_connected_endpoint(url, participants[p].options.name);
        cosim::runtime::run_coupled_participant(*endpoint, participants[p].model, participants[p].options);
      } catch (...) {
        errors[p] = std::current_exception();
      }
    });
  }
  cosim::coupler::CouplerResult result;
  std::exception_ptr coupler_error;
  try {
    result = cosim::coupler::run_coupling(*coupler_endpoint, settings);
  } catch (...) {
    coupler_error = std::current_exception();
  }
  for (std::thread& thread : threads) thread.join();
  coupler_endpoint->close();
  if (coupler_error) std::rethrow_exception(coupler_error);
  for (const std::exception_ptr& error : errors) {
    if (error) std::rethrow_exception(error);
  }
  return result;
}

/// Participant options with a name, a configuration hash and the two timeouts.
inline cosim::runtime::ParticipantOptions participant_options(const std::string& name, const std::string& hash,
                                                               std::chrono::milliseconds setup_timeout,
                                                               std::chrono::milliseconds step_timeout) {
  cosim::runtime::ParticipantOptions options;
  options.name = name;
  options.config_hash = hash;
  options.setup_timeout = setup_timeout;
  options.step_timeout = step_timeout;
  return options;
}

}  // namespace cosim::testing
