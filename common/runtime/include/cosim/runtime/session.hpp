#pragma once
// The connection handshake and small helpers that combine the protocol with a transport Endpoint.
//
// Handshake: every participant sends Hello (name, role, schema version, configuration hash, pid). The coupler
// waits for a Hello from each expected participant, checks schema version, name, role and configuration
// hash, and only when all of them passed answers each with its own Hello (role coupler). On the first
// mismatch it sends Abort (with the error text) to every participant heard from so far and throws a
// HandshakeError naming the participant and both values. A participant that receives Abort instead of the
// coupler's Hello throws PeerAborted with the coupler's reason.

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/transport.hpp"

namespace cosim::protocol {

/// Version, name, role or configuration mismatch found during the handshake (or a handshake timeout).
class HandshakeError : public ProtocolError {
 public:
  using ProtocolError::ProtocolError;
};

/// FNV-1a, 64 bit (offset basis 14695981039346656037, prime 1099511628211) over `bytes`.
std::uint64_t fnv1a_64(std::string_view bytes);

/// The configuration hash both ends put into Hello: FNV-1a 64 of `text` after canonicalisation (every "\r\n"
/// becomes "\n"; trailing spaces, tabs and newlines at the very end are dropped), as 16 lowercase hex digits.
/// Hash the same text on every side, e.g. the shared coupling section of the configuration file.
std::string configuration_hash(std::string_view text);

/// The operating-system process id of this process (for Hello::process_id).
std::int64_t current_process_id();

/// encode(message), then endpoint.send(peer, ...).
void send_message(transport::Endpoint& endpoint, const std::string& peer, const Message& message);

/// endpoint.receive_from(peer, timeout), then decode_as<T>(bytes, peer, context).
template <class T>
T receive_message(transport::Endpoint& endpoint, const std::string& peer, std::chrono::milliseconds timeout,
                  std::string_view context = {}) {
  return decode_as<T>(endpoint.receive_from(peer, timeout), peer, context);
}

struct ExpectedParticipant {
  std::string name;
  Role role = Role::point_owner;
};

/// Coupler side of the handshake (see the top of this file). Waits at most `timeout` in total. Returns the
/// participants' Hellos in the order of `expected`. Throws HandshakeError (after sending Abort to everyone
/// heard from) on a mismatch, an unexpected or duplicate participant, a message other than Hello, or a
/// timeout (naming the participants still missing); PeerLostError if a participant disconnects meanwhile.
std::vector<Hello> accept_participants(transport::Endpoint& coupler, const std::vector<ExpectedParticipant>& expected,
                                       const std::string& config_hash, std::chrono::milliseconds timeout);

/// Participant side: sends `hello` to `coupler_name` and waits at most `timeout` for the coupler's Hello.
/// Returns it. Throws PeerAborted if the coupler answers with Abort, HandshakeError if the coupler's schema
/// version, role or configuration hash differ, TimeoutError if it does not answer.
Hello join_coupling(transport::Endpoint& participant, const Hello& hello, std::chrono::milliseconds timeout,
                    const std::string& coupler_name = "coupler");

/// Best effort, for error paths: sends Abort{reason} to each of `peers`, ignoring transport failures.
void abort_peers(transport::Endpoint& endpoint, const std::vector<std::string>& peers, const std::string& reason);

}  // namespace cosim::protocol
