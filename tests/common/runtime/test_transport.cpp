// Transport contract: one test body run against every transport (in-process hub, ZeroMQ over ipc, ZeroMQ over
// tcp, ZeroMQ over tcp with CurveZMQ): handshake, 1000 exchange rounds coupler <-> 2 participants with bit-exact
// payloads, timeouts naming the silent peer, and lost peers (a participant or the coupler going away without
// Goodbye). Participants run in threads; their failures are collected and checked by the main thread (Catch2
// assertions are not thread-safe). ZeroMQ only: a frozen participant or coupler process (SIGSTOP) is detected by
// the heartbeat configured in [coupling], within timeout + interval, and named with its address; CurveZMQ refuses
// unauthorized keys (logged with the key), a key used under another name, and a wrong coupler key.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "cosim/common/config.hpp"
#include "cosim/runtime/coupling_config.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"
#include "cosim/runtime/transport.hpp"

using namespace std::chrono_literals;
using namespace cosim::protocol;
using namespace cosim::transport;
using cosim::Bytes;

namespace {

enum class Kind { inproc, zmq_ipc, zmq_tcp, zmq_tcp_curve };

const char* label(Kind kind) {
  switch (kind) {
    case Kind::inproc:
      return "inproc-hub";
    case Kind::zmq_ipc:
      return "zeromq ipc";
    case Kind::zmq_tcp:
      return "zeromq tcp";
    case Kind::zmq_tcp_curve:
      return "zeromq tcp + CurveZMQ";
  }
  return "?";
}

// A fresh address per test: unique hub names and ipc paths; tcp binds an ephemeral loopback port.
std::string bind_url(Kind kind) {
  static std::atomic<int> counter{0};
  const std::string unique = std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1));
  switch (kind) {
    case Kind::inproc:
      return "inproc-hub://test-" + unique;
    case Kind::zmq_ipc:
      return "ipc:///tmp/cosim-test-" + unique + ".ipc";
    case Kind::zmq_tcp:
    case Kind::zmq_tcp_curve:
      return "tcp://127.0.0.1:*";
  }
  return "";
}

// Heartbeats shorter than the default, but not so short that a process starved for a few hundred ms on a loaded
// machine (load 10 on 2 cores seen) loses its peer in the middle of the 1000-round exchange.
EndpointOptions test_options() {
  EndpointOptions options;
  options.heartbeat_interval = 200ms;
  options.heartbeat_timeout = 1000ms;
  return options;
}

// CurveZMQ keys for the contract: the coupler's, and one pair per participant name the tests use.
struct TestKeys {
  CurveKeyPair coupler = generate_curve_key_pair();
  std::map<std::string, CurveKeyPair> participants = {
      {"sem", generate_curve_key_pair()}, {"dem", generate_curve_key_pair()}, {"fem", generate_curve_key_pair()}};
};

const TestKeys& test_keys() {
  static const TestKeys keys;
  return keys;
}

EndpointOptions bound_options(Kind kind) {
  EndpointOptions options = test_options();
  if (kind == Kind::zmq_tcp_curve) {
    options.curve.enabled = true;
    options.curve.own = test_keys().coupler;
    for (const auto& [name, pair] : test_keys().participants)
      options.curve.authorized.push_back({name, pair.public_key, "test"});
  }
  return options;
}

EndpointOptions connected_options(Kind kind, const std::string& name) {
  EndpointOptions options = test_options();
  if (kind == Kind::zmq_tcp_curve) {
    options.curve.enabled = true;
    options.curve.own = test_keys().participants.at(name);
    options.curve.server_public_key = test_keys().coupler.public_key;
  }
  return options;
}

const std::string kHash = configuration_hash("[coupling]\nn_points = 1000\n");

Hello hello_of(const std::string& name, Role role, const std::string& hash = kHash) {
  return Hello{name, role, kSchemaVersion, hash, current_process_id()};
}

const std::vector<ExpectedParticipant> kExpected = {{"sem", Role::point_receiver}, {"dem", Role::point_owner}};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Freezes the forked peer process `child` (SIGSTOP) and waits on `local` for a message from `peer` that is
// never due, so that only the heartbeat can end the wait; then kills and reaps the child. Returns how long the
// wait took (s) and the PeerLostError's message (empty if none was thrown).
std::pair<double, std::string> time_frozen_peer(Endpoint& local, const std::string& peer, pid_t child) {
  REQUIRE(::kill(child, SIGSTOP) == 0);
  const auto start = std::chrono::steady_clock::now();
  std::string lost;
  try {
    (void)local.receive_from(peer, 10s);
  } catch (const PeerLostError& error) {
    lost = error.what();
  }
  const double elapsed = seconds_since(start);
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  return {elapsed, lost};
}

// Captures what this process writes to stderr (the endpoints' log lines) while it lives.
class StderrCapture {
 public:
  StderrCapture() : file_(std::tmpfile()) {
    std::fflush(stderr);
    saved_ = ::dup(2);
    if (file_ != nullptr) ::dup2(::fileno(file_), 2);
  }
  ~StderrCapture() {
    std::fflush(stderr);
    ::dup2(saved_, 2);
    ::close(saved_);
    if (file_ != nullptr) std::fclose(file_);
  }
  StderrCapture(const StderrCapture&) = delete;
  StderrCapture& operator=(const StderrCapture&) = delete;
  std::string text() {
    std::fflush(stderr);
    std::string text;
    if (file_ == nullptr) return text;
    std::rewind(file_);
    for (int c = std::fgetc(file_); c != EOF; c = std::fgetc(file_)) text.push_back(static_cast<char>(c));
    return text;
  }

 private:
  std::FILE* file_;
  int saved_ = -1;
};

// A complete [coupling] table with `extra` lines in it (heartbeats, security).
cosim::CouplingConfig coupling_with(const std::string& extra) {
  const std::string text = "[coupling]\nduration = 1.0\ndt = \"auto\"\n" + extra +
                           "\n[coupling.overlap]\nxmin = 0.0\nxmax = 1.0\nzmin = -1.0\nzmax = 0.0\nwidth = 0.1\n"
                           "[coupling.participants]\npoint_owner = \"dem\"\nsem = \"x\"\ndem = \"y\"\n";
  const auto document = cosim::ConfigDocument::parse_string(text, "heartbeat.toml");
  return cosim::parse_coupling(document->root().table("coupling"), *document);
}

// Runs `body` in a thread and keeps its exception for the main thread.
class Participant {
 public:
  explicit Participant(std::function<void()> body)
      : thread_([this, body = std::move(body)] {
          try {
            body();
          } catch (...) {
            error_ = std::current_exception();
          }
        }) {}
  ~Participant() { join(); }
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  void join() {
    if (thread_.joinable()) thread_.join();
  }
  // The exception's text after join(), or "" if the body returned normally.
  std::string error_text() {
    join();
    if (!error_) return "";
    try {
      std::rethrow_exception(error_);
    } catch (const std::exception& error) {
      return error.what();
    }
    return "unknown exception";
  }

 private:
  std::exception_ptr error_;  // declared before thread_: set by the running thread
  std::thread thread_;
};

// Deterministic payloads that exercise every bit: signed zeros, subnormals, wide exponents.
std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::vector<double> payload(const std::string& name, std::int64_t step, std::size_t n) {
  std::vector<double> values(n);
  const std::uint64_t seed = fnv1a_64(name) ^ static_cast<std::uint64_t>(step) * 0x100000001b3ULL;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint64_t r = splitmix64(seed + i);
    const double mantissa = static_cast<double>(r >> 11) * 0x1.0p-53;  // [0, 1)
    const int exponent = static_cast<int>(r % 600) - 300;
    values[i] = ((r >> 10) & 1 ? -1.0 : 1.0) * std::ldexp(mantissa, exponent);
  }
  values[0] = -0.0;
  values[1] = std::numeric_limits<double>::denorm_min() * static_cast<double>(step % 7);
  return values;
}

std::vector<double> multipliers_for(std::int64_t step, std::size_t n) {
  const std::vector<double> g1 = payload("sem", step, n);
  const std::vector<double> g2 = payload("dem", step, n);
  std::vector<double> lambda(n);
  for (std::size_t i = 0; i < n; ++i) lambda[i] = g1[i] + g2[i];
  return lambda;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), 8 * a.size()) == 0;
}

InterfacePoints points_of(std::size_t n_points) {
  InterfacePoints points;
  for (std::size_t k = 0; k < n_points; ++k) {
    points.x_m.push_back(0.01 * static_cast<double>(k) - 5.0);
    points.z_m.push_back(-1.0 / 3.0);
  }
  return points;
}

InterfaceOperator operator_of(const std::string& name, std::size_t n_rows) {
  InterfaceOperator h;
  h.n_rows = static_cast<std::int64_t>(n_rows);
  for (std::size_t r = 0; r < n_rows; ++r) {
    h.rows.push_back(static_cast<std::int64_t>(r));
    h.cols.push_back(static_cast<std::int64_t>(r));
    h.values.push_back(name == "sem" ? 1.0 / (3.0 + static_cast<double>(r)) : 0.125);
  }
  h.stable_dt_s = name == "sem" ? 1.0e-5 : 2.0e-6;
  return h;
}

double percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(fraction * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

// Sets the flag when destroyed, so that participant threads waiting for it end even if a REQUIRE fails.
struct Release {
  std::atomic<bool>& flag;
  ~Release() { flag = true; }
};

constexpr std::size_t kPoints = 1000;
constexpr std::size_t kRows = 2 * kPoints;  // 2000 doubles per interface vector
constexpr std::int64_t kSteps = 1000;

// ---- the contract ----

void contract_exchange(Kind kind) {
  auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
  const std::string url = coupler->address();
  std::vector<double> round_trip_us[2];
  std::atomic<int> mismatches{0};

  auto participant = [&](const std::string& name, Role role, std::vector<double>& times) {
    auto endpoint = make_connected_endpoint(url, name, "coupler", connected_options(kind, name));
    const Hello reply = join_coupling(*endpoint, hello_of(name, role), 5s);
    if (reply.role != Role::coupler || reply.participant != "coupler") ++mismatches;
    if (role == Role::point_owner) {
      send_message(*endpoint, "coupler", points_of(kPoints));
    } else {
      const auto points = receive_message<InterfacePoints>(*endpoint, "coupler", 5s);
      if (!same_bits(points.x_m, points_of(kPoints).x_m) || !same_bits(points.z_m, points_of(kPoints).z_m)) {
        ++mismatches;
      }
    }
    send_message(*endpoint, "coupler", operator_of(name, kRows));
    const auto settings = receive_message<RunSettings>(*endpoint, "coupler", 5s);
    if (settings.time_step_s != 1e-5 || settings.energy_every != 0) ++mismatches;
    for (std::int64_t step = 0; step < settings.n_steps; ++step) {
      const double time_s = 1e-5 * static_cast<double>(step);
      const auto start = std::chrono::steady_clock::now();
      send_message(*endpoint, "coupler", FreeAcceleration{step, time_s, payload(name, step, kRows)});
      const auto lambda = decode_level<Multipliers>(endpoint->receive_from("coupler", 5s), "coupler", step, kRows);
      times.push_back(1e6 * seconds_since(start));
      if (!same_bits(lambda.values, multipliers_for(step, kRows)) || lambda.time_s != time_s) ++mismatches;
    }
    send_message(*endpoint, "coupler", Goodbye{});
    endpoint->close();
  };

  Participant sem([&] { participant("sem", Role::point_receiver, round_trip_us[0]); });
  Participant dem([&] { participant("dem", Role::point_owner, round_trip_us[1]); });

  const auto hellos = accept_participants(*coupler, kExpected, kHash, 5s);
  REQUIRE(hellos.size() == 2);
  CHECK(hellos[0].participant == "sem");
  CHECK(hellos[1].role == Role::point_owner);
  // Setup: forward the owner's points unchanged, collect both operators.
  const Bytes points_bytes = coupler->receive_from("dem", 5s);
  const auto points = decode_as<InterfacePoints>(points_bytes, "dem");
  CHECK(points.n_rows() == kRows);
  coupler->send("sem", points_bytes);
  for (const std::string name : {"sem", "dem"}) {
    const auto h = receive_message<InterfaceOperator>(*coupler, name, 5s);
    CHECK(same_bits(h.values, operator_of(name, kRows).values));
    CHECK(h.stable_dt_s == operator_of(name, kRows).stable_dt_s);
  }
  for (const std::string name : {"sem", "dem"}) send_message(*coupler, name, RunSettings{1e-5, kSteps, 0});
  int coupler_mismatches = 0;
  for (std::int64_t step = 0; step < kSteps; ++step) {
    const auto g1 = decode_level<FreeAcceleration>(coupler->receive_from("sem", 5s), "sem", step, kRows);
    const auto g2 = decode_level<FreeAcceleration>(coupler->receive_from("dem", 5s), "dem", step, kRows);
    if (!same_bits(g1.values, payload("sem", step, kRows)) || !same_bits(g2.values, payload("dem", step, kRows))) {
      ++coupler_mismatches;
    }
    Multipliers lambda{step, g1.time_s, std::vector<double>(kRows)};
    for (std::size_t i = 0; i < kRows; ++i) lambda.values[i] = g1.values[i] + g2.values[i];
    const Bytes bytes = encode(lambda);
    coupler->send("sem", bytes);
    coupler->send("dem", bytes);
  }
  for (const std::string name : {"sem", "dem"}) {
    (void)receive_message<Goodbye>(*coupler, name, 5s);
    coupler->expect_disconnect(name);
  }
  // Both have closed after Goodbye: that is not an error, so nothing but a timeout may come now.
  CHECK_THROWS_AS(coupler->receive(300ms), TimeoutError);

  CHECK(sem.error_text() == "");
  CHECK(dem.error_text() == "");
  CHECK(coupler_mismatches == 0);
  CHECK(mismatches.load() == 0);
  std::vector<double> all = round_trip_us[0];
  all.insert(all.end(), round_trip_us[1].begin(), round_trip_us[1].end());
  std::printf(
      "[%s] %lld exchange rounds of %zu doubles (coupler <-> 2 participants), round trip seen by a "
      "participant: median %.1f us, p90 %.1f us, p99 %.1f us\n",
      label(kind), static_cast<long long>(kSteps), kRows, percentile(all, 0.5), percentile(all, 0.9),
      percentile(all, 0.99));
}

// Runs a single participant `name` that tries to join with `hello`; returns the Abort reason it received.
class Joiner {
 public:
  Joiner(Kind kind, const std::string& url, const Hello& hello)
      : thread_([this, kind, url, hello] {
          auto endpoint =
              make_connected_endpoint(url, hello.participant, "coupler", connected_options(kind, hello.participant));
          try {
            (void)join_coupling(*endpoint, hello, 5s);
            outcome_ = "joined";
          } catch (const PeerAborted& error) {
            outcome_ = std::string("aborted: ") + error.what();
          } catch (const std::exception& error) {
            outcome_ = std::string("failed: ") + error.what();
          }
        }) {}
  std::string outcome() {
    thread_.join();
    return outcome_;
  }

 private:
  std::string outcome_;
  Participant thread_;
};

void contract_handshake_errors(Kind kind) {
  auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
  const std::string url = coupler->address();
  SECTION("configuration hash mismatch: the error names the participant and both values; it receives Abort") {
    const std::string other_hash = configuration_hash("[coupling]\nn_points = 999\n");
    Joiner dem(kind, url, hello_of("dem", Role::point_owner, other_hash));
    std::string text;
    try {
      (void)accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s);
    } catch (const HandshakeError& error) {
      text = error.what();
    }
    std::printf("[%s] coupler: %s\n", label(kind), text.c_str());
    CHECK_THAT(text, Catch::Contains("configuration hash mismatch: participant 'dem'") &&
                         Catch::Contains("has " + other_hash) && Catch::Contains("has " + kHash));
    CHECK_THAT(dem.outcome(), Catch::StartsWith("aborted: 'coupler' aborted the coupling: configuration hash"));
  }
  SECTION("a missing participant: the handshake times out naming it and Aborts those heard from") {
    Joiner sem(kind, url, hello_of("sem", Role::point_receiver));
    const auto start = std::chrono::steady_clock::now();
    REQUIRE_THROWS_WITH(accept_participants(*coupler, kExpected, kHash, 400ms),
                        Catch::Contains("received no Hello from 'dem' within 400 ms"));
    const double elapsed = seconds_since(start);
    CHECK(elapsed >= 0.4);
    CHECK(elapsed < 0.4 + 1.0);
    CHECK_THAT(sem.outcome(), Catch::StartsWith("aborted: 'coupler' aborted the coupling") && Catch::Contains("'dem'"));
  }
  SECTION("a wrong role is refused") {
    Joiner dem(kind, url, hello_of("dem", Role::point_receiver));
    REQUIRE_THROWS_WITH(accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s),
                        Catch::Contains("role mismatch: participant 'dem' declares role point_receiver, coupler "
                                        "'coupler' expects point_owner"));
    CHECK_THAT(dem.outcome(), Catch::StartsWith("aborted: "));
  }
  SECTION("an unexpected participant is refused") {
    Joiner intruder(kind, url, hello_of("fem", Role::point_receiver));
    REQUIRE_THROWS_WITH(accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s),
                        Catch::Contains("unexpected participant 'fem' (coupler 'coupler' expects 'dem')"));
    CHECK_THAT(intruder.outcome(), Catch::StartsWith("aborted: "));
  }
  SECTION("accepted participants get the coupler's Hello") {
    Joiner dem(kind, url, hello_of("dem", Role::point_owner));
    const auto hellos = accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s);
    CHECK(hellos.at(0).config_hash == kHash);
    CHECK(dem.outcome() == "joined");
  }
}

void contract_timeout(Kind kind) {
  auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
  const std::string url = coupler->address();
  std::atomic<bool> release{false};
  auto participant = [&](const std::string& name, Role role, bool silent) {
    auto endpoint = make_connected_endpoint(url, name, "coupler", connected_options(kind, name));
    (void)join_coupling(*endpoint, hello_of(name, role), 5s);
    if (!silent) send_message(*endpoint, "coupler", FreeAcceleration{0, 0.0, payload(name, 0, kRows)});
    while (!release) std::this_thread::sleep_for(1ms);  // stays connected, but sends nothing
  };
  Participant sem([&] { participant("sem", Role::point_receiver, false); });
  Participant dem([&] { participant("dem", Role::point_owner, true); });
  const Release release_on_exit{release};  // destroyed before the participants are joined
  (void)accept_participants(*coupler, kExpected, kHash, 5s);

  (void)decode_level<FreeAcceleration>(coupler->receive_from("sem", 5s), "sem", 0, kRows);
  const auto start = std::chrono::steady_clock::now();
  std::string text;
  try {
    (void)coupler->receive_from("dem", 300ms);
  } catch (const TimeoutError& error) {
    text = error.what();
  }
  const double elapsed = seconds_since(start);
  std::printf("[%s] after %.3f s: %s\n", label(kind), elapsed, text.c_str());
  CHECK_THAT(text, Catch::Contains("'coupler' received nothing from 'dem' within 300 ms"));
  CHECK(elapsed >= 0.3);
  CHECK(elapsed < 0.3 + 1.0);
  // The same for a receive from anyone: the text names everyone it waited for.
  CHECK_THROWS_WITH(coupler->receive(100ms), Catch::Contains("from any of 'dem', 'sem'"));
  release = true;
  CHECK(sem.error_text() == "");
  CHECK(dem.error_text() == "");
}

void contract_lost_peers(Kind kind) {
  SECTION("a participant that goes away without Goodbye is reported, after the messages it sent") {
    auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
    const std::string url = coupler->address();
    std::string dem_error;
    Participant sem([&] {
      auto endpoint = make_connected_endpoint(url, "sem", "coupler", connected_options(kind, "sem"));
      (void)join_coupling(*endpoint, hello_of("sem", Role::point_receiver), 5s);
      send_message(*endpoint, "coupler", FreeAcceleration{0, 0.0, payload("sem", 0, kRows)});
      endpoint->close();  // closes without Goodbye (close() still delivers what was sent)
    });
    Participant dem([&] {
      auto endpoint = make_connected_endpoint(url, "dem", "coupler", connected_options(kind, "dem"));
      (void)join_coupling(*endpoint, hello_of("dem", Role::point_owner), 5s);
      try {
        (void)receive_message<Multipliers>(*endpoint, "coupler", 5s);
      } catch (const PeerAborted& error) {
        dem_error = error.reason();
      }
    });
    (void)accept_participants(*coupler, kExpected, kHash, 5s);
    sem.join();
    // The message sent before leaving still arrives ...
    const auto g = decode_level<FreeAcceleration>(coupler->receive_from("sem", 5s), "sem", 0, kRows);
    CHECK(same_bits(g.values, payload("sem", 0, kRows)));
    // ... then the loss, long before the 5 s timeout.
    const auto start = std::chrono::steady_clock::now();
    std::string lost;
    try {
      (void)coupler->receive_from("sem", 5s);
    } catch (const PeerLostError& error) {
      lost = error.peer();
      abort_peers(*coupler, {"dem"}, error.what());
    }
    const double elapsed = seconds_since(start);
    dem.join();
    std::printf("[%s] participant loss detected after %.3f s; dem was told: %s\n", label(kind), elapsed,
                dem_error.c_str());
    CHECK(lost == "sem");
    CHECK(elapsed < 2.0);
    CHECK_THAT(dem_error, Catch::Contains("lost its connection to 'sem'"));
  }
  SECTION("a peer's loss is reported only after the messages it sent before leaving") {
    // dem leaves first; its messages and its departure arrive while the coupler waits for sem.
    for (const bool goodbye : {true, false}) {
      INFO("dem's last message: " << (goodbye ? "Goodbye" : "FreeAcceleration"));
      auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
      const std::string url = coupler->address();
      auto sem = make_connected_endpoint(url, "sem", "coupler", connected_options(kind, "sem"));
      auto dem = make_connected_endpoint(url, "dem", "coupler", connected_options(kind, "dem"));
      send_message(*sem, "coupler", hello_of("sem", Role::point_receiver));
      send_message(*dem, "coupler", hello_of("dem", Role::point_owner));
      (void)accept_participants(*coupler, kExpected, kHash, 5s);
      if (goodbye) {
        send_message(*dem, "coupler", Goodbye{});
      } else {
        send_message(*dem, "coupler", FreeAcceleration{0, 0.0, {1.0, 2.0}});
      }
      dem->close();
      std::this_thread::sleep_for(100ms);  // lets the departure reach the coupler first (the test holds either way)
      send_message(*sem, "coupler", FreeAcceleration{0, 0.0, {3.0, 4.0}});
      CHECK(receive_message<FreeAcceleration>(*coupler, "sem", 5s).values == std::vector<double>{3.0, 4.0});
      if (goodbye) {
        (void)receive_message<Goodbye>(*coupler, "dem", 5s);
        coupler->expect_disconnect("dem");
        CHECK_THROWS_AS(coupler->receive_from("sem", 200ms), TimeoutError);
      } else {
        CHECK(receive_message<FreeAcceleration>(*coupler, "dem", 5s).values == std::vector<double>{1.0, 2.0});
        CHECK_THROWS_WITH(coupler->receive_from("sem", 5s), Catch::Contains("lost its connection to 'dem'"));
      }
    }
  }
  SECTION("a participant thread that exits without closing is reported") {
    auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
    const std::string url = coupler->address();
    Participant sem([&] {
      auto endpoint = make_connected_endpoint(url, "sem", "coupler", connected_options(kind, "sem"));
      (void)join_coupling(*endpoint, hello_of("sem", Role::point_receiver), 5s);
    });  // the endpoint is destroyed as the thread ends: queued messages are discarded (ZeroMQ linger 0)
    (void)accept_participants(*coupler, {{"sem", Role::point_receiver}}, kHash, 5s);
    const auto start = std::chrono::steady_clock::now();
    CHECK_THROWS_WITH(coupler->receive(5s), Catch::Contains("'coupler' lost its connection to 'sem'"));
    CHECK(seconds_since(start) < 2.0);
    CHECK(sem.error_text() == "");
  }
  SECTION("the coupler going away is reported to the participants") {
    auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
    const std::string url = coupler->address();
    std::string lost[2];
    double elapsed[2] = {0.0, 0.0};
    std::atomic<int> joined{0};
    auto participant = [&](const std::string& name, Role role, int slot) {
      auto endpoint = make_connected_endpoint(url, name, "coupler", connected_options(kind, name));
      (void)join_coupling(*endpoint, hello_of(name, role), 5s);
      ++joined;
      const auto start = std::chrono::steady_clock::now();
      try {
        (void)endpoint->receive_from("coupler", 5s);
      } catch (const PeerLostError& error) {
        lost[slot] = error.what();
      }
      elapsed[slot] = seconds_since(start);
    };
    Participant sem([&] { participant("sem", Role::point_receiver, 0); });
    Participant dem([&] { participant("dem", Role::point_owner, 1); });
    (void)accept_participants(*coupler, kExpected, kHash, 5s);
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    while (joined < 2 && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(1ms);
    coupler.reset();
    sem.join();
    dem.join();
    std::printf("[%s] coupler loss detected after %.3f s and %.3f s: %s\n", label(kind), elapsed[0], elapsed[1],
                lost[0].c_str());
    for (int i = 0; i < 2; ++i) {
      CHECK_THAT(lost[i], Catch::Contains("lost its connection to 'coupler'"));
      CHECK(elapsed[i] < 2.0);
    }
  }
}

}  // namespace

TEST_CASE("transport contract: handshake and 1000 bit-exact exchange rounds", "[integration][transport]") {
  const Kind kind = GENERATE(Kind::inproc, Kind::zmq_ipc, Kind::zmq_tcp, Kind::zmq_tcp_curve);
  INFO("transport: " << label(kind));
  contract_exchange(kind);
}

TEST_CASE("transport contract: handshake errors", "[integration][transport]") {
  const Kind kind = GENERATE(Kind::inproc, Kind::zmq_ipc, Kind::zmq_tcp, Kind::zmq_tcp_curve);
  INFO("transport: " << label(kind));
  contract_handshake_errors(kind);
}

TEST_CASE("transport contract: a silent participant times out, naming it", "[integration][transport]") {
  const Kind kind = GENERATE(Kind::inproc, Kind::zmq_ipc, Kind::zmq_tcp, Kind::zmq_tcp_curve);
  INFO("transport: " << label(kind));
  contract_timeout(kind);
}

TEST_CASE("transport contract: lost peers are detected", "[integration][transport]") {
  const Kind kind = GENERATE(Kind::inproc, Kind::zmq_ipc, Kind::zmq_tcp, Kind::zmq_tcp_curve);
  INFO("transport: " << label(kind));
  contract_lost_peers(kind);
}

TEST_CASE("transport contract: round trip of one 2000-double exchange", "[integration][transport]") {
  // One participant; the coupler echoes each FreeAcceleration as Multipliers (decode, encode, send).
  const Kind kind = GENERATE(Kind::inproc, Kind::zmq_ipc, Kind::zmq_tcp, Kind::zmq_tcp_curve);
  INFO("transport: " << label(kind));
  auto coupler = make_bound_endpoint(bind_url(kind), "coupler", bound_options(kind));
  const std::string url = coupler->address();
  constexpr std::int64_t n_rounds = 500;
  std::vector<double> times;
  int mismatches = 0;
  Participant sem([&] {
    auto endpoint = make_connected_endpoint(url, "sem", "coupler", connected_options(kind, "sem"));
    (void)join_coupling(*endpoint, hello_of("sem", Role::point_receiver), 5s);
    for (std::int64_t step = 0; step < n_rounds; ++step) {
      const std::vector<double> g = payload("sem", step, kRows);
      const auto start = std::chrono::steady_clock::now();
      send_message(*endpoint, "coupler", FreeAcceleration{step, 0.0, g});
      const auto lambda = decode_level<Multipliers>(endpoint->receive_from("coupler", 5s), "coupler", step, kRows);
      times.push_back(1e6 * seconds_since(start));
      if (!same_bits(lambda.values, g)) ++mismatches;
    }
    send_message(*endpoint, "coupler", Goodbye{});
    endpoint->close();
  });
  (void)accept_participants(*coupler, {{"sem", Role::point_receiver}}, kHash, 5s);
  for (std::int64_t step = 0; step < n_rounds; ++step) {
    auto g = decode_level<FreeAcceleration>(coupler->receive_from("sem", 5s), "sem", step, kRows);
    send_message(*coupler, "sem", Multipliers{g.level, g.time_s, std::move(g.values)});
  }
  (void)receive_message<Goodbye>(*coupler, "sem", 5s);
  CHECK(sem.error_text() == "");
  CHECK(mismatches == 0);
  std::printf(
      "[%s] round trip of one exchange of %zu doubles (encode, send, decode, echo): median %.1f us, "
      "p90 %.1f us over %lld rounds\n",
      label(kind), kRows, percentile(times, 0.5), percentile(times, 0.9), static_cast<long long>(n_rounds));
}

TEST_CASE("participants may connect before the coupler binds", "[integration][transport]") {
  const Kind kind = GENERATE(Kind::inproc, Kind::zmq_ipc);
  INFO("transport: " << label(kind));
  const std::string url = bind_url(kind);
  auto dem = make_connected_endpoint(url, "dem", "coupler", test_options());
  send_message(*dem, "coupler", hello_of("dem", Role::point_owner));  // queued until the coupler is there
  auto coupler = make_bound_endpoint(url, "coupler", test_options());
  const auto hellos = accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s);
  CHECK(hellos.at(0).participant == "dem");
  CHECK(receive_message<Hello>(*dem, "coupler", 5s).role == Role::coupler);
}

TEST_CASE("zeromq heartbeat detects a frozen participant process", "[integration][transport]") {
  const std::string url = bind_url(Kind::zmq_ipc);
  // Fork before any ZeroMQ context exists in this test (contexts must be created after fork).
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    int status = 0;
    try {
      auto endpoint = make_connected_endpoint(url, "dem", "coupler", test_options());
      (void)join_coupling(*endpoint, hello_of("dem", Role::point_owner), 5s);
      (void)endpoint->receive_from("coupler", 10s);  // frozen here by the parent
    } catch (...) {
      status = 1;
    }
    ::_exit(status);
  }
  auto coupler = make_bound_endpoint(url, "coupler", test_options());
  (void)accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s);
  const auto [elapsed, lost] = time_frozen_peer(*coupler, "dem", child);
  std::printf("[zeromq ipc] frozen participant detected after %.3f s (heartbeat 200 ms, timeout 1000 ms): %s\n",
              elapsed, lost.c_str());
  CHECK_THAT(lost, Catch::Contains("lost its connection to 'dem'") && Catch::Contains("no heartbeat for 1000 ms"));
  CHECK(elapsed < 2.0);
}

namespace {

// A participant process (forked before any ZeroMQ context exists here) joins the coupler bound at `url` with
// `options` and is then frozen with SIGSTOP; returns how long the coupler took to report it, and the report.
std::pair<double, std::string> frozen_participant(const std::string& url, const EndpointOptions& coupler_options,
                                                  const EndpointOptions& participant_options) {
  int address_pipe[2];
  REQUIRE(::pipe(address_pipe) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::close(address_pipe[1]);
    int status = 0;
    try {
      std::string address;  // the coupler's actual address (an ephemeral tcp port), from the parent
      char c = 0;
      while (::read(address_pipe[0], &c, 1) == 1 && c != '\n') address.push_back(c);
      auto endpoint = make_connected_endpoint(address, "dem", "coupler", participant_options);
      (void)join_coupling(*endpoint, hello_of("dem", Role::point_owner), 5s);
      (void)endpoint->receive_from("coupler", 10s);  // frozen here by the parent
    } catch (...) {
      status = 1;
    }
    ::_exit(status);
  }
  ::close(address_pipe[0]);
  auto coupler = make_bound_endpoint(url, "coupler", coupler_options);
  const std::string address = coupler->address() + "\n";
  REQUIRE(::write(address_pipe[1], address.data(), address.size()) == static_cast<ssize_t>(address.size()));
  ::close(address_pipe[1]);
  (void)accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s);
  std::this_thread::sleep_for(50ms);  // the participant is inside its receive, its heartbeat running
  return time_frozen_peer(*coupler, "dem", child);  // no message is due: only the heartbeat can tell
}

}  // namespace

TEST_CASE(
    "heartbeats from the configuration: a frozen participant is detected within timeout + interval, named "
    "with its address",
    "[integration][transport]") {
  // Not the default (200/800 ms): a detection near 0.8 s would fail the lower bound.
  const cosim::CouplingConfig coupling = coupling_with("heartbeat_interval = 0.25\nheartbeat_timeout = 1.5\n");
  const double interval = 0.25, timeout = 1.5, margin = 0.5;  // margin: scheduling on a loaded 2-core machine
  const EndpointOptions coupler_options = cosim::coupler_endpoint_options(coupling);
  const EndpointOptions participant_options = cosim::participant_endpoint_options(coupling, "dem");
  CHECK(coupler_options.heartbeat_interval == 250ms);
  CHECK(coupler_options.heartbeat_timeout == 1500ms);
  CHECK(participant_options.heartbeat_timeout == 1500ms);
  SECTION("tcp: the error names the participant and its IP:port") {
    const auto [elapsed, lost] = frozen_participant("tcp://127.0.0.1:*", coupler_options, participant_options);
    std::printf(
        "[zeromq tcp] frozen participant detected after %.3f s (configured heartbeat %.2f s, timeout %.2f s; "
        "bound %.2f s): %s\n",
        elapsed, interval, timeout, timeout + interval + margin, lost.c_str());
    CHECK_THAT(lost, Catch::Contains("lost its connection to 'dem' at 127.0.0.1:") &&
                         Catch::Contains("no heartbeat for 1500 ms"));
    CHECK(elapsed > timeout - 0.1);  // the PING before the freeze may have gone unanswered
    CHECK(elapsed < timeout + interval + margin);
  }
  SECTION("ipc: the error names the participant, the socket path and its process") {
    const std::string url = bind_url(Kind::zmq_ipc);
    const auto [elapsed, lost] = frozen_participant(url, coupler_options, participant_options);
    std::printf(
        "[zeromq ipc] frozen participant detected after %.3f s (configured heartbeat %.2f s, timeout %.2f s; "
        "bound %.2f s): %s\n",
        elapsed, interval, timeout, timeout + interval + margin, lost.c_str());
    CHECK_THAT(lost, Catch::Contains("lost its connection to 'dem' at " + url + ", process ") &&
                         Catch::Contains("no heartbeat for 1500 ms"));
    CHECK(elapsed > timeout - 0.1);  // the PING before the freeze may have gone unanswered
    CHECK(elapsed < timeout + interval + margin);
  }
}

TEST_CASE("heartbeats from the configuration: a frozen coupler is detected by a waiting participant",
          "[integration][transport]") {
  const cosim::CouplingConfig coupling = coupling_with("heartbeat_interval = 0.2\nheartbeat_timeout = 1.0\n");
  const double interval = 0.2, timeout = 1.0, margin = 0.5;
  const std::string url = bind_url(Kind::zmq_ipc);
  int ready[2];
  REQUIRE(::pipe(ready) == 0);
  const pid_t child = ::fork();  // the coupler; no ZeroMQ context exists in this process yet
  REQUIRE(child >= 0);
  if (child == 0) {
    ::close(ready[0]);
    int status = 0;
    try {
      auto coupler = make_bound_endpoint(url, "coupler", cosim::coupler_endpoint_options(coupling));
      (void)accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 5s);
      (void)::write(ready[1], "j", 1);
      (void)coupler->receive_from("dem", 10s);  // frozen here by the parent
    } catch (...) {
      status = 1;
    }
    ::_exit(status);
  }
  ::close(ready[1]);
  auto dem = make_connected_endpoint(url, "dem", "coupler", cosim::participant_endpoint_options(coupling, "dem"));
  (void)join_coupling(*dem, hello_of("dem", Role::point_owner), 5s);
  char byte = 0;
  REQUIRE(::read(ready[0], &byte, 1) == 1);
  ::close(ready[0]);
  const auto [elapsed, lost] = time_frozen_peer(*dem, "coupler", child);
  std::printf(
      "[zeromq ipc] frozen coupler detected by 'dem' after %.3f s (configured heartbeat %.2f s, timeout "
      "%.2f s): %s\n",
      elapsed, interval, timeout, lost.c_str());
  CHECK_THAT(lost, Catch::Contains("'dem' lost its connection to 'coupler' at " + url) &&
                       Catch::Contains("no heartbeat for 1000 ms"));
  CHECK(elapsed > timeout - 0.1);
  CHECK(elapsed < timeout + interval + margin);
}

TEST_CASE("CurveZMQ: a participant whose key is not authorized is refused, and the refusal is logged naming the key",
          "[integration][transport][curve]") {
  auto coupler = make_bound_endpoint("tcp://127.0.0.1:*", "coupler", bound_options(Kind::zmq_tcp_curve));
  const std::string url = coupler->address();
  EndpointOptions intruder = connected_options(Kind::zmq_tcp_curve, "dem");
  intruder.curve.own = generate_curve_key_pair();  // right coupler key, but a key of its own nobody authorized
  StderrCapture log;
  std::string refusal;
  double elapsed = 0.0;
  Participant dem([&] {
    auto endpoint = make_connected_endpoint(url, "dem", "coupler", intruder);
    const auto start = std::chrono::steady_clock::now();
    try {
      (void)join_coupling(*endpoint, hello_of("dem", Role::point_owner), 5s);
    } catch (const TransportError& error) {
      refusal = error.what();
    }
    elapsed = seconds_since(start);
  });
  std::string coupler_error;
  try {
    (void)accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 1500ms);
  } catch (const HandshakeError& error) {
    coupler_error = error.what();
  }
  dem.join();
  const std::string text = log.text();
  std::printf("participant (after %.3f s): %s\ncoupler: %s\ncoupler's log:\n%s", elapsed, refusal.c_str(),
              coupler_error.c_str(), text.c_str());
  const std::string key = intruder.curve.own.public_key;
  CHECK_THAT(refusal, Catch::Contains("'dem' was refused by the coupler at " + url) &&
                          Catch::Contains("not among the coupler's authorized keys"));
  CHECK(elapsed < 2.0);  // refused at once, not after the 5 s timeout
  // The coupler never saw a Hello; its timeout says why.
  CHECK_THAT(coupler_error, Catch::Contains("received no Hello from 'dem' within 1500 ms") &&
                                Catch::Contains("refused the unauthorized CURVE key '" + key + "'"));
  CHECK_THAT(text, Catch::Contains("refused a connection from 127.0.0.1: its CURVE public key '" + key +
                                   "' is not an authorized key"));
}

TEST_CASE("CurveZMQ: an authorized key cannot speak for another participant", "[integration][transport][curve]") {
  auto coupler = make_bound_endpoint("tcp://127.0.0.1:*", "coupler", bound_options(Kind::zmq_tcp_curve));
  EndpointOptions impostor = connected_options(Kind::zmq_tcp_curve, "sem");            // sem's keys ...
  auto dem = make_connected_endpoint(coupler->address(), "dem", "coupler", impostor);  // ... under the name dem
  StderrCapture log;
  send_message(*dem, "coupler", hello_of("dem", Role::point_owner));
  CHECK_THROWS_WITH(accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 1s),
                    Catch::Contains("received no Hello from 'dem'"));
  const std::string text = log.text();
  std::printf("coupler's log:\n%s", text.c_str());
  CHECK_THAT(text, Catch::Contains("sent as 'dem': its CURVE key is authorized for 'sem' only"));
}

TEST_CASE("CurveZMQ: a participant with the wrong coupler key, or none, times out with a diagnosis",
          "[integration][transport][curve]") {
  auto coupler = make_bound_endpoint("tcp://127.0.0.1:*", "coupler", bound_options(Kind::zmq_tcp_curve));
  const std::string url = coupler->address();
  SECTION("wrong coupler public key") {
    EndpointOptions options = connected_options(Kind::zmq_tcp_curve, "dem");
    options.curve.server_public_key = generate_curve_key_pair().public_key;
    auto dem = make_connected_endpoint(url, "dem", "coupler", options);
    std::string text;
    try {
      (void)join_coupling(*dem, hello_of("dem", Role::point_owner), 1s);
    } catch (const TimeoutError& error) {
      text = error.what();
    }
    std::printf("wrong coupler key: %s\n", text.c_str());
    CHECK_THAT(text, Catch::Contains("'dem' received nothing from 'coupler' within 1000 ms") &&
                         Catch::Contains("coupler_public_key"));
  }
  SECTION("no CurveZMQ on the participant") {
    auto dem = make_connected_endpoint(url, "dem", "coupler", test_options());
    std::string text;
    try {
      (void)join_coupling(*dem, hello_of("dem", Role::point_owner), 1s);
    } catch (const TimeoutError& error) {
      text = error.what();
    }
    std::printf("participant without CurveZMQ: %s\n", text.c_str());
    CHECK_THAT(text, Catch::Contains("received nothing from 'coupler' within 1000 ms") && Catch::Contains("CurveZMQ"));
  }
  CHECK_THROWS_WITH(accept_participants(*coupler, {{"dem", Role::point_owner}}, kHash, 200ms),
                    Catch::Contains("received no Hello from 'dem'"));
}

TEST_CASE("transport URLs are checked before anything is opened", "[unit][transport]") {
  // CurveZMQ lifts the loopback restriction.
  CHECK_NOTHROW(make_bound_endpoint("tcp://0.0.0.0:*", "coupler", bound_options(Kind::zmq_tcp_curve)));
  CHECK_THROWS_WITH(make_bound_endpoint("tcp://0.0.0.0:5555"), Catch::Contains("[coupling.security] mode = \"curve\""));
  CHECK(is_curve_key(test_keys().coupler.public_key));
  CHECK(curve_public_key(test_keys().coupler.secret_key) == test_keys().coupler.public_key);
  CHECK_FALSE(is_curve_key(std::string(40, '~')));
  CHECK_FALSE(is_curve_key("abc"));
  CHECK_THROWS_WITH(make_bound_endpoint("udp://127.0.0.1:5555"), Catch::Contains("unsupported transport URL"));
  CHECK_THROWS_WITH(make_bound_endpoint("tcp://0.0.0.0:5555"), Catch::Contains("not a loopback address"));
  CHECK_THROWS_WITH(make_bound_endpoint("tcp://127.0.0.1:70000"), Catch::Contains("not a number in 0..65535"));
  CHECK_THROWS_WITH(make_bound_endpoint("ipc:///tmp/" + std::string(120, 'x')),
                    Catch::Contains("Unix-domain sockets allow at most 107"));
  CHECK_THROWS_WITH(make_connected_endpoint("inproc-hub://h", "sem solver"),
                    Catch::Contains("invalid participant name"));
  CHECK_THROWS_WITH(make_connected_endpoint("tcp://127.0.0.1:*", "sem"), Catch::Contains("give the coupler's host"));
  CHECK(default_url("run1") == "ipc:///tmp/cosim-run1.ipc");
  // One coupler and unique participant names per hub.
  auto coupler = make_bound_endpoint("inproc-hub://unique-names");
  CHECK_THROWS_WITH(make_bound_endpoint("inproc-hub://unique-names", "coupler2"), Catch::Contains("one coupler"));
  auto sem = make_connected_endpoint("inproc-hub://unique-names", "sem");
  CHECK_THROWS_WITH(make_connected_endpoint("inproc-hub://unique-names", "sem"), Catch::Contains("already in use"));
  CHECK_THROWS_WITH(sem->send("dem", Bytes{1}), Catch::Contains("can only send to its coupler 'coupler'"));
  CHECK_THROWS_WITH(coupler->send("dem", Bytes{1}), Catch::Contains("cannot send to 'dem'"));
}
