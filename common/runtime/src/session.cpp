// Handshake between the coupler and its participants; configuration hash.
#include "cosim/runtime/session.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <map>

namespace cosim::protocol {

namespace {

std::string in_quotes(const std::string& text) { return "'" + text + "'"; }

std::string names_of(const std::vector<std::string>& names) {
  std::string text;
  for (const auto& name : names) text += (text.empty() ? "" : ", ") + in_quotes(name);
  return text;
}

// The coupler's handshake state: who has been heard from, so that an error can reach them all.
class Acceptor {
 public:
  Acceptor(transport::Endpoint& coupler, const std::vector<ExpectedParticipant>& expected, std::string config_hash)
      : coupler_(coupler), expected_(expected), config_hash_(std::move(config_hash)) {}

  [[noreturn]] void reject(const std::string& reason) {
    abort_peers(coupler_, heard_, reason);
    throw HandshakeError("handshake failed: " + reason);
  }

  void note_sender(const std::string& peer) {
    if (std::find(heard_.begin(), heard_.end(), peer) == heard_.end()) heard_.push_back(peer);
  }

  // Checks one Hello; returns normally if it is acceptable.
  void check(const std::string& peer, const Bytes& bytes, std::map<std::string, Hello>& accepted) {
    note_sender(peer);
    Header header;
    try {
      header = peek_header(bytes, peer);
    } catch (const ProtocolError& error) {
      reject(error.what());
    }
    if (header.schema_version != kSchemaVersion) {
      reject("schema version mismatch: participant " + in_quotes(peer) + " speaks version " +
             std::to_string(header.schema_version) + ", coupler " + in_quotes(coupler_.name()) + " speaks version " +
             std::to_string(kSchemaVersion) + " (rebuild both from the same protocol.hpp)");
    }
    Hello hello;
    try {
      hello = decode_as<Hello>(bytes, peer, "as the first message");
    } catch (const ProtocolError& error) {
      reject(error.what());
    }
    if (hello.participant != peer) {
      reject("participant connected as " + in_quotes(peer) + " but its Hello names " + in_quotes(hello.participant));
    }
    const auto wanted = std::find_if(expected_.begin(), expected_.end(),
                                     [&peer](const ExpectedParticipant& e) { return e.name == peer; });
    if (wanted == expected_.end()) {
      std::vector<std::string> names;
      for (const auto& e : expected_) names.push_back(e.name);
      reject("unexpected participant " + in_quotes(peer) + " (coupler " + in_quotes(coupler_.name()) + " expects " +
             names_of(names) + ")");
    }
    if (accepted.count(peer) != 0) reject("participant " + in_quotes(peer) + " sent Hello twice");
    if (hello.role != wanted->role) {
      reject("role mismatch: participant " + in_quotes(peer) + " declares role " + to_string(hello.role) +
             ", coupler " + in_quotes(coupler_.name()) + " expects " + to_string(wanted->role));
    }
    if (hello.config_hash != config_hash_) {
      reject("configuration hash mismatch: participant " + in_quotes(peer) + " (pid " +
             std::to_string(hello.process_id) + ") has " + hello.config_hash + ", coupler " +
             in_quotes(coupler_.name()) + " has " + config_hash_ +
             ": start every process from the same configuration file");
    }
    accepted.emplace(peer, std::move(hello));
  }

  const std::vector<std::string>& heard() const { return heard_; }

 private:
  transport::Endpoint& coupler_;
  const std::vector<ExpectedParticipant>& expected_;
  std::string config_hash_;
  std::vector<std::string> heard_;
};

}  // namespace

std::uint64_t fnv1a_64(std::string_view bytes) {
  std::uint64_t hash = 14695981039346656037ULL;
  for (const char c : bytes) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 1099511628211ULL;
  }
  return hash;
}

std::string configuration_hash(std::string_view text) {
  std::string canonical;
  canonical.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\r' && i + 1 < text.size() && text[i + 1] == '\n') continue;
    canonical.push_back(text[i]);
  }
  while (!canonical.empty() && (canonical.back() == ' ' || canonical.back() == '\t' || canonical.back() == '\n')) {
    canonical.pop_back();
  }
  char digits[17];
  std::snprintf(digits, sizeof digits, "%016llx", static_cast<unsigned long long>(fnv1a_64(canonical)));
  return digits;
}

std::int64_t current_process_id() { return static_cast<std::int64_t>(::getpid()); }

void send_message(transport::Endpoint& endpoint, const std::string& peer, const Message& message) {
  endpoint.send(peer, encode(message));
}

std::vector<Hello> accept_participants(transport::Endpoint& coupler, const std::vector<ExpectedParticipant>& expected,
                                       const std::string& config_hash, std::chrono::milliseconds timeout) {
  Acceptor acceptor(coupler, expected, config_hash);
  std::map<std::string, Hello> accepted;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (accepted.size() < expected.size()) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    transport::Received received;
    try {
      received = coupler.receive(std::max(left, std::chrono::milliseconds{0}));
    } catch (const transport::TimeoutError&) {
      std::vector<std::string> missing;
      for (const auto& e : expected) {
        if (accepted.count(e.name) == 0) missing.push_back(e.name);
      }
      acceptor.reject("coupler " + in_quotes(coupler.name()) + " received no Hello from " + names_of(missing) +
                      " within " + std::to_string(timeout.count()) + " ms (is it running, and connected to " +
                      coupler.address() + "?)" +
                      (coupler.diagnosis().empty() ? std::string() : "; " + coupler.diagnosis()));
    } catch (const transport::PeerLostError&) {
      abort_peers(coupler, acceptor.heard(), "a participant was lost during the handshake");
      throw;
    }
    acceptor.check(received.peer, received.bytes, accepted);
  }
  Hello reply;
  reply.participant = coupler.name();
  reply.role = Role::coupler;
  reply.config_hash = config_hash;
  reply.process_id = current_process_id();
  const Bytes bytes = encode(reply);
  std::vector<Hello> hellos;
  for (const auto& e : expected) {
    coupler.send(e.name, bytes);
    hellos.push_back(accepted.at(e.name));
  }
  return hellos;
}

Hello join_coupling(transport::Endpoint& participant, const Hello& hello, std::chrono::milliseconds timeout,
                    const std::string& coupler_name) {
  send_message(participant, coupler_name, hello);
  const Bytes bytes = participant.receive_from(coupler_name, timeout);
  const Header header = peek_header(bytes, coupler_name);
  if (header.schema_version != kSchemaVersion) {
    throw HandshakeError("handshake failed: schema version mismatch: coupler " + in_quotes(coupler_name) +
                         " speaks version " + std::to_string(header.schema_version) + ", participant " +
                         in_quotes(hello.participant) + " speaks version " + std::to_string(kSchemaVersion));
  }
  Hello reply = decode_as<Hello>(bytes, coupler_name, "in reply to Hello");
  if (reply.role != Role::coupler) {
    throw HandshakeError("handshake failed: " + in_quotes(coupler_name) + " answered with role " +
                         to_string(reply.role) + ", expected coupler");
  }
  if (reply.config_hash != hello.config_hash) {
    throw HandshakeError("handshake failed: configuration hash mismatch: coupler " + in_quotes(coupler_name) + " has " +
                         reply.config_hash + ", participant " + in_quotes(hello.participant) + " has " +
                         hello.config_hash + ": start every process from the same configuration file");
  }
  return reply;
}

void abort_peers(transport::Endpoint& endpoint, const std::vector<std::string>& peers, const std::string& reason) {
  const Bytes bytes = encode(Abort{reason.empty() ? std::string("unspecified error") : reason});
  for (const auto& peer : peers) {
    try {
      endpoint.send(peer, bytes);
    } catch (const transport::TransportError&) {
      // The peer may be gone already; the others must still be told.
    }
  }
}

}  // namespace cosim::protocol
