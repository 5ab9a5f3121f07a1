// ZeroMQ transport: the coupler binds a ROUTER, each participant connects a DEALER whose routing id is its
// name. Every message is one frame (plus the routing-id frame the ROUTER adds). Lost peers are detected through
// a socket monitor: a DISCONNECTED event (connection closed, or dropped by the heartbeat timeout) is mapped
// to the peer through the file descriptor its messages arrived on (ZMQ_SRCFD).
#include <atomic>
#include <cstring>
#include <map>
#include <zmq.hpp>

#include "transport_impl.hpp"

namespace cosim::transport::detail {

namespace {

int to_int_ms(std::chrono::milliseconds duration) { return static_cast<int>(duration.count()); }

std::string monitor_address() {
  static std::atomic<unsigned long> counter{0};
  return "inproc://cosim-monitor-" + std::to_string(counter.fetch_add(1));
}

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
      const std::string monitor = monitor_address();
      if (zmq_socket_monitor(socket_.handle(), monitor.c_str(),
                             ZMQ_EVENT_CONNECTED | ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_HANDSHAKE_SUCCEEDED) != 0) {
        throw zmq::error_t();
      }
      monitor_.connect(monitor);
      if (is_router) {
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

  // Reads one message without waiting; false if none is queued.
  bool try_receive(Event& event) {
    zmq::message_t first;
    if (!socket_.recv(first, zmq::recv_flags::dontwait)) return false;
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
      if (fd >= 0) peer_by_fd_[fd] = peer;
    }
    const auto* data = static_cast<const std::uint8_t*>(payload.data());
    event.kind = Event::Kind::message;
    event.message.peer = std::move(peer);
    event.message.bytes.assign(data, data + payload.size());
    event.detail.clear();
    return true;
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
      if (id == ZMQ_EVENT_CONNECTED || id == ZMQ_EVENT_HANDSHAKE_SUCCEEDED) {
        connected_ = true;
      } else if (id == ZMQ_EVENT_DISCONNECTED) {
        const std::string how =
            "connection closed, or no heartbeat for " + std::to_string(options_.heartbeat_timeout.count()) + " ms";
        if (is_router_) {
          const auto found = peer_by_fd_.find(static_cast<int>(value));
          if (found == peer_by_fd_.end()) continue;  // a peer that never sent anything: nobody waits for it
          lost_.push_back({Event::Kind::peer_lost, {found->second, {}}, how});
          peer_by_fd_.erase(found);
        } else if (connected_) {
          connected_ = false;
          lost_.push_back({Event::Kind::peer_lost, {coupler_name_, {}}, how});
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
  std::deque<Event> lost_;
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
