#pragma once
// Internal: constructors of the two transport implementations, called by the URL factories in transport.cpp.

#include <memory>
#include <string>

#include "cosim/runtime/transport.hpp"

namespace cosim::transport::detail {

std::unique_ptr<Endpoint> make_inproc_bound(const std::string& hub_name, const std::string& own_name);
std::unique_ptr<Endpoint> make_inproc_connected(const std::string& hub_name, const std::string& own_name,
                                                const std::string& coupler_name);

/// `zmq_address` is a checked ipc:// or tcp:// address as libzmq spells it.
std::unique_ptr<Endpoint> make_zmq_bound(const std::string& zmq_address, const std::string& own_name,
                                         const EndpointOptions& options);
std::unique_ptr<Endpoint> make_zmq_connected(const std::string& zmq_address, const std::string& own_name,
                                             const std::string& coupler_name, const EndpointOptions& options);

}  // namespace cosim::transport::detail
