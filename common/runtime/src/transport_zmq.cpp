// ZeroMQ transport: the coupler binds a ROUTER, each participant connects a DEALER whose routing id is its
// name. Every message is one frame (plus the routing-id frame the ROUTER adds). Lost peers are detected through
// a socket monitor: a DISCONNECTED event (connection closed, or dropped by the heartbeat timeout) is mapped
// to the peer through the file descriptor its messages arrived on (ZMQ_SRCFD), whose peer address (getpeername:
// IP and port; libzmq's "Peer-Address" metadata holds only the IP, and for ipc the peer's uid:gid:pid) is
// recorded for messages.
//
// CurveZMQ (EndpointOptions::curve): the ROUTER is the CURVE server, each DEALER a CURVE client that knows the
// server's public key. Clients are authenticated by a ZAP handler (ZeroMQ Authentication Protocol, RFC 27)
// served by a thread of the endpoint on inproc://zeromq.zap.01 of the endpoint's own context: it accepts only the
// authorized public keys and answers each with the participant's name as ZAP user id, so the ROUTER can check
// that every message's routing id is the name its key was issued to ("User-Id" metadata). Refusals are logged
// naming the key; a client that is refused learns it from its monitor (HANDSHAKE_FAILED_AUTH) and fails at once.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <atomic>
#include <cstring>
#include <future>
#include <map>
#include <mutex>
#include <thread>
#include <zmq.hpp>

#include "cosim/common/log.hpp"
#include "transport_impl.hpp"

namespace cosim::transport::detail {

namespace {

int to_int_ms(std::chrono::milliseconds duration) { return static_cast<int>(duration.count()); }

std::string unique_inproc(const std::string& what) {
  static std::atomic<unsigned long> counter{0};
  return "inproc://cosim-" + what + "-" + std::to_string(counter.fetch_add(1));
}

constexpr const char* kZapEndpoint = "inproc://zeromq.zap.01";  // fixed by RFC 27
constexpr const char* kZapDomain = "cosim";

// Repeated events (a refused client reconnects every ~100 ms) are logged the 1st, 10th, 100th ... time.
bool worth_logging(long count) {
  while (count >= 10 && count % 10 == 0) count /= 10;
  return count == 1;
}

std::string times_text(long n) { return n == 1 ? "once" : std::to_string(n) + " times"; }

// "IP:port" ("[IPv6]:port") of a connected TCP socket; "" for anything else (ipc).
std::string socket_peer(int fd) {
  sockaddr_storage address{};
  socklen_t length = sizeof address;
  if (fd < 0 || ::getpeername(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) return "";
  char host[INET6_ADDRSTRLEN] = {};
  if (address.ss_family == AF_INET) {
    const auto* in4 = reinterpret_cast<const sockaddr_in*>(&address);
    if (::inet_ntop(AF_INET, &in4->sin_addr, host, sizeof host) == nullptr) return "";
    return std::string(host) + ":" + std::to_string(ntohs(in4->sin_port));
  }
  if (address.ss_family == AF_INET6) {
    const auto* in6 = reinterpret_cast<const sockaddr_in6*>(&address);
    if (::inet_ntop(AF_INET6, &in6->sin6_addr, host, sizeof host) == nullptr) return "";
    return "[" + std::string(host) + "]:" + std::to_string(ntohs(in6->sin6_port));
  }
  return "";
}

// Answers ZAP requests for one bound endpoint's context, in its own thread, until destroyed.
class ZapHandler {
 public:
  ZapHandler(zmq::context_t& context, std::vector<AuthorizedKey> authorized, const std::string& owner)
      : context_(context),
        authorized_(std::move(authorized)),
        logger_(owner),
        control_(context, zmq::socket_type::pair) {
    const std::string control = unique_inproc("zap-control");
    control_.set(zmq::sockopt::linger, 0);
    control_.bind(control);
    std::promise<void> ready;
    std::future<void> bound = ready.get_future();
    thread_ = std::thread([this, control, ready = std::move(ready)]() mutable { serve(control, ready); });
    try {
      bound.get();  // the handler must be there before the server socket accepts anyone
    } catch (...) {
      thread_.join();
      throw;
    }
  }
  ~ZapHandler() {
    try {
      control_.send(zmq::str_buffer("stop"), zmq::send_flags::dontwait);  // the thread may have ended already
    } catch (const zmq::error_t&) {
      // The thread also ends when the context is shut down.
    }
    thread_.join();
  }
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;

  /// The refusals so far, e.g. "refused CURVE key 'x' (from 127.0.0.1) 12 times"; "" if none.
  std::string refusals() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    std::string text;
    for (const auto& [key, count] : refused_) {
      text += (text.empty() ? "" : "; ") + std::string("refused the unauthorized CURVE key '") + key + "' " +
              times_text(count);
    }
    return text;
  }

 private:
  void serve(const std::string& control_address, std::promise<void>& ready) {
    try {
      zmq::socket_t zap(context_, zmq::socket_type::rep);
      zmq::socket_t control(context_, zmq::socket_type::pair);
      zap.set(zmq::sockopt::linger, 0);
      zap.bind(kZapEndpoint);
      control.connect(control_address);
      ready.set_value();
      for (;;) {
        std::vector<zmq::pollitem_t> items = {{zap.handle(), 0, ZMQ_POLLIN, 0}, {control.handle(), 0, ZMQ_POLLIN, 0}};
        try {
          zmq::poll(items, std::chrono::milliseconds(-1));
        } catch (const zmq::error_t& error) {
          if (error.num() == EINTR) continue;
          throw;
        }
        if ((items[1].revents & ZMQ_POLLIN) != 0) return;
        if ((items[0].revents & ZMQ_POLLIN) != 0) answer(zap);
      }
    } catch (const zmq::error_t& error) {
      if (error.num() == ETERM) return;
      try {
        ready.set_exception(std::make_exception_ptr(
            TransportError("cannot start the CurveZMQ authentication handler: " + std::string(error.what()))));
      } catch (const std::future_error&) {
        logger_.error("CurveZMQ authentication handler stopped: " + std::string(error.what()));
      }
    }
  }

  // One request: version, request id, domain, address, identity, mechanism, credentials (RFC 27).
  void answer(zmq::socket_t& zap) {
    std::vector<std::string> frames;
    for (bool more = true; more;) {
      zmq::message_t frame;
      if (!zap.recv(frame, zmq::recv_flags::none)) return;
      frames.emplace_back(static_cast<const char*>(frame.data()), frame.size());
      more = frame.more();
    }
    std::string status = "400";
    std::string status_text = "not an authorized CurveZMQ key";
    std::string user;
    const std::string address = frames.size() > 3 ? frames[3] : "?";
    if (frames.size() < 7 || frames[0] != "1.0") {
      status = "500";
      status_text = "malformed ZAP request";
      logger_.error("malformed ZAP request (" + std::to_string(frames.size()) + " frames): connection refused");
    } else if (frames[5] != "CURVE" || frames[6].size() != 32) {
      status_text = "only CURVE clients are accepted";
      logger_.error("refused a " + frames[5] + " connection from " + address + ": only CurveZMQ clients are accepted");
    } else {
      char z85[41] = {};
      zmq_z85_encode(z85, reinterpret_cast<const std::uint8_t*>(frames[6].data()), 32);
      const std::string key(z85);
      for (const auto& entry : authorized_) {
        if (entry.public_key == key) user = entry.name;
      }
      if (!user.empty()) {
        status = "200";
        status_text = "OK";
        logger_.info("authenticated the CURVE key of '" + user + "' from " + address);
      } else {
        long count = 0;
        {
          const std::lock_guard<std::mutex> lock(mutex_);
          count = ++refused_[key];
        }
        if (worth_logging(count)) {
          std::string known;
          for (const auto& entry : authorized_) {
            known += (known.empty() ? "'" : ", '") + entry.name + "' (" + entry.source + ")";
          }
          logger_.error("refused a connection from " + address + ": its CURVE public key '" + key +
                        "' is not an authorized key (" + times_text(count) +
                        " so far; authorized: " + (known.empty() ? std::string("none") : known) + ")");
        }
      }
    }
    const std::vector<std::string> reply = {"1.0", frames.size() > 1 ? frames[1] : "", status, status_text, user, ""};
    for (std::size_t i = 0; i < reply.size(); ++i) {
      zap.send(zmq::buffer(reply[i]), i + 1 < reply.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    }
  }

  zmq::context_t& context_;
  std::vector<AuthorizedKey> authorized_;
  Logger logger_;
  zmq::socket_t control_;
  std::thread thread_;
  mutable std::mutex mutex_;
  std::map<std::string, long> refused_;  // key -> number of refusals
};

class ZmqEndpoint final : public Endpoint {
 public:
  ZmqEndpoint(const std::string& address, const std::string& own_name, bool is_router, const std::string& coupler_name,
              const EndpointOptions& options)
      : Endpoint(own_name),
        is_router_(is_router),
        coupler_name_(coupler_name),
        options_(options),
        context_(1),
        socket_(context_, is_router ? zmq::socket_type::router : zmq::socket_type::dealer),
        monitor_(context_, zmq::socket_type::pair) {
    try {
      socket_.set(zmq::sockopt::linger, 0);
      socket_.set(zmq::sockopt::heartbeat_ivl, to_int_ms(options.heartbeat_interval));
      socket_.set(zmq::sockopt::heartbeat_timeout, to_int_ms(options.heartbeat_timeout));
      socket_.set(zmq::sockopt::sndtimeo, to_int_ms(options.send_timeout));
      if (address.rfind("tcp://[", 0) == 0) socket_.set(zmq::sockopt::ipv6, 1);
      if (is_router) {
        socket_.set(zmq::sockopt::router_mandatory, 1);  // a send to an unknown peer fails instead of vanishing
      } else {
        socket_.set(zmq::sockopt::routing_id, own_name);
      }
      if (options.curve.enabled) set_up_curve(options.curve);
      const std::string monitor = unique_inproc("monitor");
      if (zmq_socket_monitor(socket_.handle(), monitor.c_str(),
                             ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_HANDSHAKE_SUCCEEDED |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) != 0) {
        throw zmq::error_t();
      }
      monitor_.connect(monitor);
      if (is_router) {
        if (options.curve.enabled) zap_ = std::make_unique<ZapHandler>(context_, options.curve.authorized, own_name);
        socket_.bind(address);
        address_ = socket_.get(zmq::sockopt::last_endpoint);
      } else {
        socket_.connect(address);
        address_ = address;
      }
    } catch (const zmq::error_t& error) {
      throw TransportError("'" + own_name + "' cannot " + (is_router ? "bind " : "connect to ") + address + ": " +
                           error.what() + (is_router ? " (is another coupler running on this address?)" : ""));
    }
  }

  void set_up_curve(const CurveOptions& curve) {
    if (zmq_has("curve") == 0) throw TransportError("this libzmq was built without CURVE security");
    if (!is_curve_key(curve.own.secret_key) || !is_curve_key(curve.own.public_key)) {
      throw TransportError("'" + name() + "': CurveZMQ is on but its own key pair is missing or not 40 Z85 characters");
    }
    if (is_router_) {
      socket_.set(zmq::sockopt::curve_server, 1);
      socket_.set(zmq::sockopt::curve_secretkey, curve.own.secret_key);
      socket_.set(zmq::sockopt::zap_domain, kZapDomain);  // every client goes through the ZAP handler
    } else {
      if (!is_curve_key(curve.server_public_key)) {
        throw TransportError("'" + name() + "': CurveZMQ is on but the coupler's public key is missing or invalid");
      }
      socket_.set(zmq::sockopt::curve_serverkey, curve.server_public_key);
      socket_.set(zmq::sockopt::curve_publickey, curve.own.public_key);
      socket_.set(zmq::sockopt::curve_secretkey, curve.own.secret_key);
    }
  }

  ~ZmqEndpoint() override { shut(std::chrono::milliseconds{0}); }

  std::string address() const override { return address_; }

  void send(const std::string& peer, const Bytes& bytes) override {
    check_open();
    try {
      if (is_router_) {
        if (peer == name()) throw TransportError("'" + name() + "' cannot send to itself");
        if (!socket_.send(zmq::buffer(peer), zmq::send_flags::sndmore)) timed_out(peer);
      } else if (peer != coupler_name_) {
        throw TransportError("participant '" + name() + "' can only send to its coupler '" + coupler_name_ +
                             "', not to '" + peer + "'");
      }
      if (!socket_.send(zmq::buffer(bytes.data(), bytes.size()), zmq::send_flags::none)) timed_out(peer);
    } catch (const zmq::error_t& error) {
      if (error.num() == EHOSTUNREACH) {
        throw TransportError("'" + name() + "' cannot send to '" + peer +
                             "': not connected (it has not sent anything yet, or its connection dropped)");
      }
      throw TransportError("'" + name() + "' failed to send to '" + peer + "': " + error.what());
    }
  }

  std::vector<std::string> peers() const override {
    if (!is_router_) return {coupler_name_};
    std::vector<std::string> names;
    for (const auto& [fd, peer] : peer_by_fd_) names.push_back(peer);
    return names;
  }

  void close() override { shut(options_.close_linger); }

  std::string diagnosis() const override {
    std::string text;
    auto add = [&text](const std::string& part) {
      if (!part.empty()) text += (text.empty() ? "" : "; ") + part;
    };
    if (zap_) add(zap_->refusals());
    if (handshake_failures_ > 0) {
      add(std::to_string(handshake_failures_) + " connection(s) on " + address_ +
          " failed the ZeroMQ security handshake (do both ends use the same [coupling.security] mode, CurveZMQ or "
          "none, and is the participants' coupler_public_key the coupler's?)");
    }
    if (!is_router_ && !connected_ && handshake_failures_ == 0) {
      if (dropped_before_handshake_ > 0) {
        add(std::to_string(dropped_before_handshake_) + " connection(s) to the coupler at " + address_ +
            " were closed before the ZeroMQ handshake completed" +
            (options_.curve.enabled ? " (CurveZMQ: is [coupling.security] coupler_public_key the coupler's key?)"
                                    : " (does the coupler use CurveZMQ, [coupling.security] mode = \"curve\"?)"));
      } else {
        add("no connection to the coupler at " + address_ + " has been established");
      }
    }
    return text;
  }

 protected:
  bool next_event(std::chrono::steady_clock::time_point deadline, Event& event) override {
    check_open();
    try {
      return wait_for_event(deadline, event);
    } catch (const zmq::error_t& error) {
      throw TransportError("'" + name() + "' failed to receive: " + error.what());
    }
  }

 private:
  bool wait_for_event(std::chrono::steady_clock::time_point deadline, Event& event) {
    for (;;) {
      drain_monitor();
      // Messages first: a peer's last messages are queued before its disconnection is reported.
      if (!auth_refusal_.empty()) throw TransportError(auth_refusal_);
      if (try_receive(event)) return true;
      if (!lost_.empty()) {
        event = std::move(lost_.front());
        lost_.pop_front();
        return true;
      }
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) return false;
      const auto wait = std::chrono::ceil<std::chrono::milliseconds>(deadline - now);
      std::vector<zmq::pollitem_t> items = {{socket_.handle(), 0, ZMQ_POLLIN, 0},
                                            {monitor_.handle(), 0, ZMQ_POLLIN, 0}};
      try {
        zmq::poll(items, wait);
      } catch (const zmq::error_t& error) {
        if (error.num() != EINTR) throw;
      }
    }
  }

  [[noreturn]] void timed_out(const std::string& peer) const {
    throw TransportError("'" + name() + "' could not queue a message for '" + peer + "' within " +
                         std::to_string(options_.send_timeout.count()) + " ms (its queue is full: is it stuck?)");
  }

  void check_open() const {
    if (closed_) throw TransportError("endpoint '" + name() + "' is closed");
  }

  // Reads one message without waiting; false if none is queued. Messages refused by the CURVE name check are
  // dropped (and logged).
  bool try_receive(Event& event) {
    for (;;) {
      const int accepted = try_receive_one(event);
      if (accepted >= 0) return accepted == 1;
    }
  }

  // 1: a message; 0: none queued; -1: one was dropped.
  int try_receive_one(Event& event) {
    zmq::message_t first;
    if (!socket_.recv(first, zmq::recv_flags::dontwait)) return 0;
    std::string peer = coupler_name_;
    zmq::message_t payload;
    if (is_router_) {
      peer.assign(static_cast<const char*>(first.data()), first.size());
      if (!first.more() || !socket_.recv(payload, zmq::recv_flags::none)) {
        throw TransportError("'" + name() + "' received a message from '" + peer + "' without a payload frame");
      }
    } else {
      payload = std::move(first);
    }
    std::size_t extra_frames = 0;
    while (payload.more()) {
      zmq::message_t extra;
      if (!socket_.recv(extra, zmq::recv_flags::none)) break;
      ++extra_frames;
      if (!extra.more()) break;
    }
    if (extra_frames > 0) {
      throw TransportError("'" + name() + "' received a message of " + std::to_string(extra_frames + 1) +
                           " frames from '" + peer +
                           "'; the protocol sends one frame per message (use a DEALER socket, no empty delimiter)");
    }
    if (is_router_) {
      const int fd = zmq_msg_get(payload.handle(), ZMQ_SRCFD);
      if (options_.curve.enabled && !name_matches_key(peer, fd, payload)) return -1;
      if (fd >= 0) {
        const auto [it, inserted] = peer_by_fd_.try_emplace(fd, peer);
        if (inserted || it->second != peer) {  // a new connection: look up its address once
          it->second = peer;
          address_of_[peer] = peer_address(fd, payload);
        }
      }
    }
    const auto* data = static_cast<const std::uint8_t*>(payload.data());
    event.kind = Event::Kind::message;
    event.message.peer = std::move(peer);
    event.message.bytes.assign(data, data + payload.size());
    event.detail.clear();
    event.where.clear();
    return 1;
  }

  // Where a message came from: tcp "IP:port"; ipc "ipc://<path>, process <pid>".
  std::string peer_address(int fd, const zmq::message_t& message) const {
    std::string where = socket_peer(fd);
    if (!where.empty()) return where;
    where = address_;
    const char* metadata = zmq_msg_gets(message.handle(), "Peer-Address");  // ipc: "localhost:<uid>:<gid>:<pid>"
    const std::string text = metadata != nullptr ? metadata : "";
    const std::size_t colon = text.rfind(':');
    if (text.rfind("localhost:", 0) == 0 && colon != std::string::npos) where += ", process " + text.substr(colon + 1);
    return where;
  }

  // CURVE: the ZAP handler answered the client's key with the name it was issued to; the routing id must be it.
  bool name_matches_key(const std::string& peer, int fd, const zmq::message_t& message) {
    const char* user = zmq_msg_gets(message.handle(), "User-Id");
    if (user != nullptr && peer == user) return true;
    const std::string owner = user != nullptr ? user : "";
    if (worth_logging(++impostors_[peer + "/" + owner])) {
      Logger(name()).error("refused a message from " + peer_address(fd, message) + " sent as '" + peer +
                           "': its CURVE key is authorized for '" + owner + "' only (the message is dropped)");
    }
    return false;
  }

  // Turns queued monitor events into "peer lost" notices.
  void drain_monitor() {
    for (;;) {
      zmq::message_t header;
      if (!monitor_.recv(header, zmq::recv_flags::dontwait)) return;
      zmq::message_t endpoint;
      if (header.more()) (void)monitor_.recv(endpoint, zmq::recv_flags::none);
      if (header.size() < 6) continue;
      std::uint16_t id = 0;
      std::uint32_t value = 0;
      std::memcpy(&id, header.data(), 2);
      std::memcpy(&value, static_cast<const char*>(header.data()) + 2, 4);
      // The dealer counts as connected once the ZMTP handshake (CURVE's included) has succeeded: a connection
      // that fails its handshake and is closed is a refusal, not the loss of the coupler.
      if (id == ZMQ_EVENT_HANDSHAKE_SUCCEEDED) {
        connected_ = true;
      } else if (id == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) {
        if (!is_router_) {
          auth_refusal_ = "'" + name() + "' was refused by the coupler at " + address_ + " (ZAP status " +
                          std::to_string(value) +
                          "): its CurveZMQ key is not among the coupler's authorized keys; "
                          "check [coupling.security] participant_secret_key and authorized_keys (the coupler's "
                          "log names the refused public key)";
        }
      } else if (id == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL || id == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) {
        ++handshake_failures_;
        if (worth_logging(handshake_failures_)) {
          Logger(name()).warning("a connection on " + address_ + " failed the ZeroMQ security handshake (" +
                                 times_text(handshake_failures_) + " so far): " +
                                 (options_.curve.enabled ? "wrong CurveZMQ keys, or a peer without CurveZMQ"
                                                         : "a peer that uses CurveZMQ while this end does not"));
        }
      } else if (id == ZMQ_EVENT_DISCONNECTED) {
        const std::string how =
            "connection closed, or no heartbeat for " + std::to_string(options_.heartbeat_timeout.count()) + " ms";
        if (is_router_) {
          const auto found = peer_by_fd_.find(static_cast<int>(value));
          if (found == peer_by_fd_.end()) continue;  // a peer that never sent anything: nobody waits for it
          lost_.push_back({Event::Kind::peer_lost, {found->second, {}}, how, address_of_[found->second]});
          peer_by_fd_.erase(found);
        } else if (connected_) {
          connected_ = false;
          lost_.push_back({Event::Kind::peer_lost, {coupler_name_, {}}, how, address_});
        } else {
          ++dropped_before_handshake_;
        }
      }
    }
  }

  void shut(std::chrono::milliseconds linger) {
    if (closed_) return;
    closed_ = true;
    try {
      zmq_socket_monitor(socket_.handle(), nullptr, 0);
      monitor_.close();
      socket_.set(zmq::sockopt::linger, to_int_ms(linger));
      socket_.close();
      zap_.reset();
      context_.close();
    } catch (const zmq::error_t&) {
      // Closing cannot fail in a way the caller could act on; the context is released regardless.
    }
  }

  bool is_router_;
  std::string coupler_name_;
  EndpointOptions options_;
  zmq::context_t context_;
  zmq::socket_t socket_;
  zmq::socket_t monitor_;
  std::string address_;
  std::map<int, std::string> peer_by_fd_;  // router: the connection each peer's messages arrive on
  std::map<std::string, std::string> address_of_;  // router: each peer's address, for messages
  std::deque<Event> lost_;
  std::unique_ptr<ZapHandler> zap_;        // router with CURVE: the authentication handler
  std::map<std::string, long> impostors_;  // router with CURVE: refused name/key combinations
  long handshake_failures_ = 0;
  long dropped_before_handshake_ = 0;  // dealer: connections closed before a handshake succeeded
  std::string auth_refusal_;           // dealer: the coupler refused this endpoint's key
  bool connected_ = false;  // dealer: a connection to the coupler has been established
  bool closed_ = false;
};

}  // namespace

std::unique_ptr<Endpoint> make_zmq_bound(const std::string& zmq_address, const std::string& own_name,
                                         const EndpointOptions& options) {
  return std::make_unique<ZmqEndpoint>(zmq_address, own_name, true, "", options);
}

std::unique_ptr<Endpoint> make_zmq_connected(const std::string& zmq_address, const std::string& own_name,
                                             const std::string& coupler_name, const EndpointOptions& options) {
  return std::make_unique<ZmqEndpoint>(zmq_address, own_name, false, coupler_name, options);
}

}  // namespace cosim::transport::detail

namespace cosim::transport {

namespace {
constexpr std::size_t kZ85KeyLength = 40;
}  // namespace

CurveKeyPair generate_curve_key_pair() {
  char public_key[kZ85KeyLength + 1] = {};
  char secret_key[kZ85KeyLength + 1] = {};
  if (zmq_has("curve") == 0 || zmq_curve_keypair(public_key, secret_key) != 0) {
    throw TransportError("cannot generate a CurveZMQ key pair: this libzmq has no CURVE support (zmq_curve_keypair: " +
                         std::string(zmq_strerror(zmq_errno())) + ")");
  }
  return {public_key, secret_key};
}

bool is_curve_key(const std::string& key) {
  static const std::string alphabet =
      "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";
  if (key.size() != kZ85KeyLength || key.find_first_not_of(alphabet) != std::string::npos) return false;
  std::uint8_t decoded[32];
  return zmq_z85_decode(decoded, key.c_str()) != nullptr;
}

std::string curve_public_key(const std::string& secret_key) {
  if (!is_curve_key(secret_key)) throw TransportError("not a CurveZMQ key (40 Z85 characters)");
  char public_key[kZ85KeyLength + 1] = {};
  if (zmq_curve_public(public_key, secret_key.c_str()) != 0) {
    throw TransportError("cannot derive the CurveZMQ public key: " + std::string(zmq_strerror(zmq_errno())));
  }
  return public_key;
}

}  // namespace cosim::transport
