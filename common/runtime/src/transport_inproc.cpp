// In-process transport: endpoints of one process meet in a named hub; each endpoint owns a mailbox (a FIFO of
// messages and "peer lost" notices) guarded by the hub's mutex. Semantics follow the ZeroMQ transport:
// a participant may connect before the coupler binds (its messages wait in the coupler's mailbox); closing or
// destroying an endpoint notifies its peers in order, after every message it sent.
#include <condition_variable>
#include <map>
#include <mutex>

#include "transport_impl.hpp"

namespace cosim::transport::detail {

namespace {

struct Item {
  bool lost = false;  // a "peer lost" notice instead of a message
  std::string peer;
  Bytes bytes;
};

struct Mailbox {
  enum class State { pending, attached, left } state = State::pending;
  bool is_server = false;
  std::string server;  // for a client: the name of the coupler it talks to
  std::deque<Item> items;
  std::condition_variable arrived;
};

class Hub {
 public:
  explicit Hub(std::string name) : name_(std::move(name)) {}
  const std::string& name() const { return name_; }

  std::shared_ptr<Mailbox> attach(const std::string& own, bool is_server, const std::string& server) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (is_server) {
      for (const auto& [other, box] : boxes_) {
        if (box->is_server && box->state == Mailbox::State::attached) {
          throw TransportError("inproc hub '" + name_ + "' already has a bound endpoint '" + other +
                               "': one coupler per hub");
        }
      }
    }
    std::shared_ptr<Mailbox>& box = boxes_[own];
    if (box && box->state == Mailbox::State::attached) {
      throw TransportError("the name '" + own + "' is already in use on inproc hub '" + name_ +
                           "': every participant needs its own name");
    }
    if (!box || box->state == Mailbox::State::left) box = std::make_shared<Mailbox>();
    box->state = Mailbox::State::attached;  // a pending box keeps the messages sent before the bind
    box->is_server = is_server;
    box->server = server;
    return box;
  }

  void detach(const std::string& own) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto found = boxes_.find(own);
    if (found == boxes_.end()) return;
    Mailbox& box = *found->second;
    box.state = Mailbox::State::left;
    box.items.clear();
    for (auto& [other, peer_box] : boxes_) {
      if (other == own || peer_box->state != Mailbox::State::attached) continue;
      const bool connected = box.is_server ? peer_box->server == own : peer_box->is_server && box.server == other;
      if (connected) {
        peer_box->items.push_back({true, own, {}});
        peer_box->arrived.notify_all();
      }
    }
  }

  void send(const std::string& own, const Mailbox& sender_box, const std::string& peer, const Bytes& bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (sender_box.is_server) {
      const auto found = boxes_.find(peer);
      if (found == boxes_.end() || found->second->state != Mailbox::State::attached || found->second->server != own) {
        throw TransportError("'" + own + "' cannot send to '" + peer + "': it is not connected to inproc hub '" +
                             name_ + "'");
      }
      found->second->items.push_back({false, own, bytes});
      found->second->arrived.notify_all();
      return;
    }
    if (peer != sender_box.server) {
      throw TransportError("participant '" + own + "' can only send to its coupler '" + sender_box.server +
                           "', not to '" + peer + "'");
    }
    std::shared_ptr<Mailbox>& box = boxes_[peer];
    if (!box) box = std::make_shared<Mailbox>();  // the coupler has not bound yet: keep the message for it
    if (box->state == Mailbox::State::left) {
      throw TransportError("'" + own + "' cannot send to '" + peer + "': it has left inproc hub '" + name_ + "'");
    }
    box->items.push_back({false, own, bytes});
    box->arrived.notify_all();
  }

  bool next(Mailbox& box, std::chrono::steady_clock::time_point deadline, Item& item) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!box.arrived.wait_until(lock, deadline, [&box] { return !box.items.empty(); })) return false;
    item = std::move(box.items.front());
    box.items.pop_front();
    return true;
  }

  std::vector<std::string> peers_of(const std::string& own, const Mailbox& box) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!box.is_server) return {box.server};
    std::vector<std::string> names;
    for (const auto& [other, peer_box] : boxes_) {
      if (peer_box->state == Mailbox::State::attached && !peer_box->is_server && peer_box->server == own) {
        names.push_back(other);
      }
    }
    return names;
  }

 private:
  std::string name_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Mailbox>> boxes_;
};

// Hubs by name. A hub lives as long as one of its endpoints; the registry only holds weak references.
std::shared_ptr<Hub> find_hub(const std::string& name) {
  static std::mutex registry_mutex;
  static std::map<std::string, std::weak_ptr<Hub>> registry;
  std::lock_guard<std::mutex> lock(registry_mutex);
  std::shared_ptr<Hub> hub = registry[name].lock();
  if (!hub) {
    hub = std::make_shared<Hub>(name);
    registry[name] = hub;
  }
  return hub;
}

class InprocEndpoint final : public Endpoint {
 public:
  InprocEndpoint(const std::string& hub_name, const std::string& own_name, bool is_server,
                 const std::string& server_name)
      : Endpoint(own_name), hub_(find_hub(hub_name)), box_(hub_->attach(own_name, is_server, server_name)) {}

  ~InprocEndpoint() override { InprocEndpoint::close(); }

  std::string address() const override { return "inproc-hub://" + hub_->name(); }

  void send(const std::string& peer, const Bytes& bytes) override {
    check_open();
    hub_->send(name(), *box_, peer, bytes);
  }

  std::vector<std::string> peers() const override { return hub_->peers_of(name(), *box_); }

  void close() override {
    if (closed_) return;
    closed_ = true;
    hub_->detach(name());
  }

 protected:
  bool next_event(std::chrono::steady_clock::time_point deadline, Event& event) override {
    check_open();
    Item item;
    if (!hub_->next(*box_, deadline, item)) return false;
    event.kind = item.lost ? Event::Kind::peer_lost : Event::Kind::message;
    event.message = {std::move(item.peer), std::move(item.bytes)};
    event.detail = item.lost ? "its endpoint was closed or destroyed" : "";
    return true;
  }

 private:
  void check_open() const {
    if (closed_) throw TransportError("endpoint '" + name() + "' is closed");
  }

  std::shared_ptr<Hub> hub_;
  std::shared_ptr<Mailbox> box_;
  bool closed_ = false;
};

}  // namespace

std::unique_ptr<Endpoint> make_inproc_bound(const std::string& hub_name, const std::string& own_name) {
  return std::make_unique<InprocEndpoint>(hub_name, own_name, true, "");
}

std::unique_ptr<Endpoint> make_inproc_connected(const std::string& hub_name, const std::string& own_name,
                                                const std::string& coupler_name) {
  return std::make_unique<InprocEndpoint>(hub_name, own_name, false, coupler_name);
}

}  // namespace cosim::transport::detail
