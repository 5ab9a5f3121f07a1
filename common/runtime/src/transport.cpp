// The transport-independent part of Endpoint (timeouts, per-peer receive, expected disconnections) and the
// URL factories.
#include "cosim/runtime/transport.hpp"

#include <algorithm>
#include <cstdlib>

#include "cosim/runtime/protocol.hpp"
#include "transport_impl.hpp"

namespace cosim::transport {

namespace {

std::string in_quotes(const std::string& text) { return "'" + text + "'"; }

std::string in_quotes_list(const std::vector<std::string>& names) {
  std::string text;
  for (const auto& name : names) text += (text.empty() ? "" : ", ") + in_quotes(name);
  return text;
}

std::string milliseconds_text(std::chrono::milliseconds timeout) { return std::to_string(timeout.count()) + " ms"; }

std::string with_diagnosis(const std::string& diagnosis) { return diagnosis.empty() ? "" : "; " + diagnosis; }

void check_name(const std::string& name, const char* what) {
  if (!protocol::is_valid_name(name)) {
    throw TransportError(std::string("invalid ") + what + " '" + name + "': names are 1 to " +
                         std::to_string(protocol::kMaxNameLength) + " characters from [A-Za-z0-9_.-]");
  }
}

// Maximum length of a Unix-domain socket path (sun_path holds 108 bytes including the terminating zero).
constexpr std::size_t kMaxIpcPath = 107;

struct TcpAddress {
  std::string host;  // as written, IPv6 still in brackets
  std::string port;  // digits or "*"
};

TcpAddress parse_tcp(const std::string& url, const std::string& rest) {
  const std::size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size()) {
    throw TransportError("malformed URL '" + url + "': expected tcp://<host>:<port>, e.g. tcp://127.0.0.1:5555");
  }
  TcpAddress address{rest.substr(0, colon), rest.substr(colon + 1)};
  if (address.port != "*") {
    const bool digits =
        std::all_of(address.port.begin(), address.port.end(), [](char c) { return c >= '0' && c <= '9'; });
    const long port = digits && address.port.size() <= 5 ? std::strtol(address.port.c_str(), nullptr, 10) : -1;
    if (port < 0 || port > 65535) {
      throw TransportError("malformed URL '" + url + "': port '" + address.port + "' is not a number in 0..65535 or *");
    }
    if (port == 0) address.port = "*";
  }
  return address;
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

enum class Scheme { inproc_hub, ipc, tcp };

struct ParsedUrl {
  Scheme scheme;
  std::string rest;  // after "scheme://"
};

ParsedUrl parse_url(const std::string& url) {
  const std::string hub = "inproc-hub://";
  const std::string ipc = "ipc://";
  const std::string tcp = "tcp://";
  ParsedUrl parsed{Scheme::inproc_hub, ""};
  if (url.rfind(hub, 0) == 0) {
    parsed = {Scheme::inproc_hub, url.substr(hub.size())};
    check_name(parsed.rest, "inproc hub name");
  } else if (url.rfind(ipc, 0) == 0) {
    parsed = {Scheme::ipc, url.substr(ipc.size())};
    if (parsed.rest.empty()) throw TransportError("malformed URL '" + url + "': expected ipc:///<path>");
    if (parsed.rest.size() > kMaxIpcPath) {
      throw TransportError("ipc path '" + parsed.rest + "' has " + std::to_string(parsed.rest.size()) +
                           " characters; Unix-domain sockets allow at most " + std::to_string(kMaxIpcPath) +
                           ": choose a shorter path (e.g. under /tmp)");
    }
  } else if (url.rfind(tcp, 0) == 0) {
    parsed = {Scheme::tcp, url.substr(tcp.size())};
  } else {
    throw TransportError("unsupported transport URL '" + url +
                         "': use inproc-hub://<name>, ipc:///<path> or tcp://<host>:<port>");
  }
  return parsed;
}

}  // namespace

// ---- Endpoint ----

Received Endpoint::receive(std::chrono::milliseconds timeout) {
  while (!stash_.empty()) {
    Event event = std::move(stash_.front());
    stash_.pop_front();
    if (event.kind == Event::Kind::message) return std::move(event.message);
    if (!disconnect_expected(event.message.peer)) throw_lost(event);
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  Event event;
  while (next_event(deadline, event)) {
    if (event.kind == Event::Kind::message) return std::move(event.message);
    if (!disconnect_expected(event.message.peer)) throw_lost(event);
  }
  std::vector<std::string> known = peers();
  std::sort(known.begin(), known.end());
  throw TimeoutError(
      in_quotes(name_) + " received nothing within " + milliseconds_text(timeout) + " from " +
      (known.empty() ? std::string("any participant (none has connected yet)") : "any of " + in_quotes_list(known)) +
      " (timeout: is the peer running, and at the same step?)" + with_diagnosis(diagnosis()));
}

bool Endpoint::stash_has_message_from(const std::string& peer) const {
  return std::any_of(stash_.begin(), stash_.end(),
                     [&peer](const Event& e) { return e.kind == Event::Kind::message && e.message.peer == peer; });
}

Bytes Endpoint::receive_from(const std::string& peer, std::chrono::milliseconds timeout) {
  // First what is stashed, in order. A stashed loss of another peer becomes due once none of its messages
  // precedes it any more.
  for (auto it = stash_.begin(); it != stash_.end();) {
    const std::string& from = it->message.peer;
    if (it->kind == Event::Kind::message) {
      if (from == peer) {
        Bytes bytes = std::move(it->message.bytes);
        stash_.erase(it);
        return bytes;
      }
      ++it;
      continue;
    }
    const bool due = from == peer || std::none_of(stash_.begin(), it, [&from](const Event& e) {
                       return e.kind == Event::Kind::message && e.message.peer == from;
                     });
    if (!due) {
      ++it;
      continue;
    }
    const Event lost = std::move(*it);
    it = stash_.erase(it);
    if (!disconnect_expected(lost.message.peer)) throw_lost(lost);
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  Event event;
  while (next_event(deadline, event)) {
    const std::string& from = event.message.peer;
    if (event.kind == Event::Kind::message) {
      if (from == peer) return std::move(event.message.bytes);
      stash_.push_back(std::move(event));
    } else if (from != peer && stash_has_message_from(from)) {
      stash_.push_back(std::move(event));  // reported after its unread messages (perhaps a Goodbye)
    } else if (!disconnect_expected(from)) {
      throw_lost(event);
    }
  }
  throw TimeoutError(in_quotes(name_) + " received nothing from " + in_quotes(peer) + " within " +
                     milliseconds_text(timeout) + " (timeout: is " + in_quotes(peer) +
                     " running, and at the same step?)" + with_diagnosis(diagnosis()));
}

void Endpoint::expect_disconnect(const std::string& peer) {
  if (!disconnect_expected(peer)) departed_.push_back(peer);
}

bool Endpoint::disconnect_expected(const std::string& peer) const {
  return std::find(departed_.begin(), departed_.end(), peer) != departed_.end();
}

void Endpoint::throw_lost(const Event& event) const {
  throw PeerLostError(in_quotes(name_) + " lost its connection to " + in_quotes(event.message.peer) +
                          (event.where.empty() ? "" : " at " + event.where) + " (" + event.detail +
                          ") before it said Goodbye: did it crash or hang?",
                      event.message.peer);
}

// ---- factories ----

std::unique_ptr<Endpoint> make_bound_endpoint(const std::string& url, const std::string& own_name,
                                              const EndpointOptions& options) {
  check_name(own_name, "endpoint name");
  const ParsedUrl parsed = parse_url(url);
  switch (parsed.scheme) {
    case Scheme::inproc_hub:
      return detail::make_inproc_bound(parsed.rest, own_name);
    case Scheme::ipc:
      return detail::make_zmq_bound("ipc://" + parsed.rest, own_name, options);
    case Scheme::tcp: {
      const TcpAddress address = parse_tcp(url, parsed.rest);
      if (!options.allow_remote && !options.curve.enabled && !is_loopback(address.host)) {
        throw TransportError("refusing to bind '" + url + "': host '" + address.host +
                             "' is not a loopback address and the coupling traffic is neither authenticated nor "
                             "encrypted; bind to 127.0.0.1, or use CurveZMQ ([coupling.security] mode = \"curve\", "
                             "keys from `coupler keygen`), or, on a trusted network only, set [coupling.security] "
                             "allow_remote_without_curve = true");
      }
      const std::string host = address.host == "localhost" ? std::string("127.0.0.1") : address.host;
      return detail::make_zmq_bound("tcp://" + host + ":" + address.port, own_name, options);
    }
  }
  throw TransportError("unsupported transport URL '" + url + "'");
}

std::unique_ptr<Endpoint> make_connected_endpoint(const std::string& url, const std::string& own_name,
                                                  const std::string& coupler_name, const EndpointOptions& options) {
  check_name(own_name, "participant name");
  check_name(coupler_name, "coupler name");
  if (own_name == coupler_name) {
    throw TransportError("participant name '" + own_name + "' is the coupler's name: choose another");
  }
  const ParsedUrl parsed = parse_url(url);
  switch (parsed.scheme) {
    case Scheme::inproc_hub:
      return detail::make_inproc_connected(parsed.rest, own_name, coupler_name);
    case Scheme::ipc:
      return detail::make_zmq_connected("ipc://" + parsed.rest, own_name, coupler_name, options);
    case Scheme::tcp: {
      const TcpAddress address = parse_tcp(url, parsed.rest);
      if (address.port == "*" || address.host == "*" || address.host == "0.0.0.0") {
        throw TransportError("cannot connect to '" + url +
                             "': give the coupler's host and port, e.g. "
                             "tcp://127.0.0.1:5555");
      }
      return detail::make_zmq_connected("tcp://" + address.host + ":" + address.port, own_name, coupler_name, options);
    }
  }
  throw TransportError("unsupported transport URL '" + url + "'");
}

std::string default_url(const std::string& run_id) {
  check_name(run_id, "run id");
  return "ipc:///tmp/cosim-" + run_id + ".ipc";
}

}  // namespace cosim::transport
