#pragma once
// Transport of encoded messages between the coupler and its participants: one interface, two implementations.
//
// Topology: a star. The coupler `bind`s one endpoint; each participant `connect`s one endpoint under its own
// name. The coupler's endpoint has N named peers (the participant names); a participant's endpoint has one
// peer (the coupler, named "coupler" unless told otherwise). Both ends use the same `Endpoint` interface.
//
// URLs (make_bound_endpoint / make_connected_endpoint):
//   inproc-hub://<name>       in-process: thread-safe queues in a hub shared by every endpoint of the process
//                             that uses the same <name>. For single-process runs and tests (threads).
//   ipc:///<absolute path>    ZeroMQ over a Unix-domain socket (one machine; path <= 107 characters).
//   tcp://<host>:<port>       ZeroMQ over TCP (several machines). Binding is restricted to loopback addresses
//                             (127.x.x.x, localhost, ::1) unless CurveZMQ is on (EndpointOptions::curve) or
//                             EndpointOptions::allow_remote is set; port "*" (or 0) binds an ephemeral port, see
//                             Endpoint::address().
// ZeroMQ: the coupler binds a ROUTER, participants connect DEALERs whose routing id is their name; heartbeats
// detect a dead or frozen peer (EndpointOptions). With EndpointOptions::curve, CurveZMQ encrypts the traffic
// and the coupler authenticates every participant (a ZAP handler accepting only the authorized public keys,
// each bound to one participant name). Only the transport sources include zmq.hpp.
//
// Failures are TransportErrors: a receive that times out (TimeoutError, naming who was awaited), a peer whose
// connection dropped without a prior expect_disconnect() (PeerLostError, naming the peer), a send to a peer that
// is not connected. An Endpoint is used by one thread at a time; different endpoints may live in different
// threads.

#include <chrono>
#include <deque>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cosim/runtime/bytes.hpp"
#include "cosim/common/error.hpp"

namespace cosim::transport {

class TransportError : public cosim::Error {
 public:
  using cosim::Error::Error;
};

/// Nothing arrived from the awaited peer(s) within the timeout.
class TimeoutError : public TransportError {
 public:
  using TransportError::TransportError;
};

/// A peer's connection dropped (process died, socket closed, heartbeat lost) without expect_disconnect().
class PeerLostError : public TransportError {
 public:
  PeerLostError(const std::string& message, std::string peer) : TransportError(message), peer_(std::move(peer)) {}
  const std::string& peer() const { return peer_; }

 private:
  std::string peer_;
};

/// One received message and the name of the peer that sent it.
struct Received {
  std::string peer;
  Bytes bytes;
};

/// A CurveZMQ key pair, each key as 40 Z85 characters (32 bytes).
struct CurveKeyPair {
  std::string public_key;
  std::string secret_key;
};

/// A client the coupler accepts: the participant `name` and the public key it must present. Its messages must
/// then come under that name (a key cannot be used to speak for another participant).
struct AuthorizedKey {
  std::string name;
  std::string public_key;  ///< Z85
  std::string source;      ///< where the key came from (a file), for messages
};

/// CurveZMQ (ZeroMQ's CURVE mechanism: Curve25519 key exchange, every message encrypted and authenticated).
/// Ignored by the in-process transport.
struct CurveOptions {
  bool enabled = false;
  CurveKeyPair own;                       ///< this endpoint's keys (coupler: the server's; participant: its own)
  std::string server_public_key;          ///< connected endpoint: the coupler's public key (Z85)
  std::vector<AuthorizedKey> authorized;  ///< bound endpoint: the only clients accepted (ZAP handler)
};

struct EndpointOptions {
  /// ZeroMQ heartbeat: a PING every interval; the connection is dropped (and the peer reported lost) when no
  /// traffic arrived for `heartbeat_timeout` (> heartbeat_interval). A dead or frozen peer is detected within
  /// about heartbeat_timeout + heartbeat_interval, whether or not a message is due. Configured by [coupling]
  /// heartbeat_interval / heartbeat_timeout.
  std::chrono::milliseconds heartbeat_interval{200};
  std::chrono::milliseconds heartbeat_timeout{800};
  /// How long close() may block to deliver messages still queued (a final Goodbye or Abort). Destroying an
  /// endpoint without close() discards them (ZeroMQ linger 0), so a dead peer can never block shutdown.
  std::chrono::milliseconds close_linger{500};
  /// A send that cannot be queued (peer's queue full) fails after this long.
  std::chrono::milliseconds send_timeout{5000};
  /// Allow a tcp:// bind to a non-loopback or wildcard address without CurveZMQ (no authentication, no
  /// encryption: a trusted private network only). Not needed with curve.enabled.
  bool allow_remote = false;
  CurveOptions curve;
};

class Endpoint {
 public:
  virtual ~Endpoint() = default;
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;

  /// This endpoint's own name ("coupler" or the participant's name).
  const std::string& name() const { return name_; }

  /// The URL actually in use (for a tcp bind to port "*", the port chosen by the system).
  virtual std::string address() const = 0;

  /// Queues `bytes` for `peer`. A participant can only send to its coupler (also before the coupler has
  /// bound: the message waits); the coupler only to a connected participant (in practice: one whose Hello it
  /// has received). Throws TransportError otherwise.
  virtual void send(const std::string& peer, const Bytes& bytes) = 0;

  /// The next message from any peer, waiting at most `timeout`. Throws TimeoutError (naming the peers waited
  /// for, or "any participant" if none is known yet) or PeerLostError.
  Received receive(std::chrono::milliseconds timeout);

  /// The next message from `peer`, waiting at most `timeout`; messages from other peers that arrive meanwhile
  /// are kept, in order, for later receive calls. Throws TimeoutError naming `peer`, or PeerLostError (also
  /// when another peer is lost while waiting and none of its messages is still unread: the coupling cannot go
  /// on without it).
  Bytes receive_from(const std::string& peer, std::chrono::milliseconds timeout);

  /// The peer said Goodbye (or was told to stop): its disconnection is no longer an error.
  void expect_disconnect(const std::string& peer);

  /// Peers known so far (coupler: participants seen; participant: the coupler).
  virtual std::vector<std::string> peers() const = 0;

  /// What the transport saw that may explain a timeout (CurveZMQ keys refused, failed security handshakes, no
  /// connection yet); "" if nothing. Appended to this endpoint's TimeoutError texts.
  virtual std::string diagnosis() const { return {}; }

  /// Delivers queued messages (at most EndpointOptions::close_linger) and disconnects. Idempotent; the
  /// endpoint cannot be used afterwards.
  virtual void close() = 0;

 protected:
  explicit Endpoint(std::string name) : name_(std::move(name)) {}

  /// What the implementations report from their queue.
  struct Event {
    enum class Kind { message, peer_lost } kind = Kind::message;
    Received message;    ///< For peer_lost: message.peer is the lost peer, message.bytes empty.
    std::string detail;  ///< For peer_lost: how the loss was noticed.
    std::string where;   ///< For peer_lost: the peer's address, if known (tcp: IP:port; ipc: the socket path).
  };
  /// Waits until `deadline` for the next event; returns false on timeout.
  virtual bool next_event(std::chrono::steady_clock::time_point deadline, Event& event) = 0;

 private:
  [[noreturn]] void throw_lost(const Event& event) const;
  bool disconnect_expected(const std::string& peer) const;
  bool stash_has_message_from(const std::string& peer) const;

  std::string name_;
  // Events that arrived while another peer was awaited, in arrival order. A peer's loss is kept here (and not
  // reported yet) while messages it sent before leaving are still unread: its last message may be a Goodbye.
  std::deque<Event> stash_;
  std::vector<std::string> departed_;
};

/// The coupler's endpoint: binds `url` under the name `own_name`.
std::unique_ptr<Endpoint> make_bound_endpoint(const std::string& url, const std::string& own_name = "coupler",
                                              const EndpointOptions& options = {});

/// A participant's endpoint: connects to the coupler at `url` as `own_name` (which becomes its routing id);
/// its only peer is called `coupler_name`. Connecting before the coupler has bound is allowed.
std::unique_ptr<Endpoint> make_connected_endpoint(const std::string& url, const std::string& own_name,
                                                  const std::string& coupler_name = "coupler",
                                                  const EndpointOptions& options = {});

/// A fresh CurveZMQ key pair (zmq_curve_keypair). Throws TransportError if libzmq was built without CURVE.
CurveKeyPair generate_curve_key_pair();
/// True if `key` is 40 characters of the Z85 alphabet (a 32-byte CurveZMQ key as ZeroMQ writes it).
bool is_curve_key(const std::string& key);
/// The public key belonging to the Z85 secret key `secret_key` (zmq_curve_public).
std::string curve_public_key(const std::string& secret_key);

/// Default URL for a run on one machine: ipc:///tmp/cosim-<run_id>.ipc (run_id must be a valid name).
std::string default_url(const std::string& run_id);

}  // namespace cosim::transport
