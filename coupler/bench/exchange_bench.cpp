// exchange_bench: round-trip latency of one coupling exchange, as the coupled run does it every time level:
// the participant encodes and sends its FreeAcceleration (n_rows doubles), the coupler receives and decodes it
// and answers with Multipliers (n_rows doubles), which the participant receives and decodes.
//
//   build/bin/exchange_bench [--rows N]... [--exchanges K] [--repeats R]
//
// ZeroMQ (ipc://, tcp:// on loopback) between two processes (the participant is a forked child), and the
// in-process hub between two threads. Prints, per transport and size, the median over R repeats of the mean
// round trip of K exchanges, and the fastest repeat, in microseconds.

#include <CLI/CLI.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/session.hpp"
#include "cosim/runtime/transport.hpp"

namespace {

using cosim::protocol::FreeAcceleration;
using cosim::protocol::Multipliers;
constexpr std::chrono::milliseconds kTimeout{20000};

// The participant's side: `exchanges` × (send g, receive Λ) for each of `repeats`, plus one warm-up round.
void participant_side(const std::string& url, std::int64_t rows, int exchanges, int repeats) {
  auto endpoint = cosim::transport::make_connected_endpoint(url, "bench");
  FreeAcceleration g;
  g.values.assign(static_cast<std::size_t>(rows), 1.0);
  for (int round = 0; round < (repeats + 1) * exchanges; ++round) {
    g.level = round;
    cosim::protocol::send_message(*endpoint, "coupler", g);
    (void)cosim::protocol::receive_message<Multipliers>(*endpoint, "coupler", kTimeout, "in the benchmark");
  }
  endpoint->close();
}

// The coupler's side; returns the mean round trip (s) of each repeat.
std::vector<double> coupler_side(cosim::transport::Endpoint& endpoint, std::int64_t rows, int exchanges,
                                 int repeats) {
  Multipliers lambda;
  lambda.values.assign(static_cast<std::size_t>(rows), 2.0);
  std::vector<double> means;
  for (int repeat = -1; repeat < repeats; ++repeat) {  // repeat -1: warm-up
    const auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < exchanges; ++k) {
      const auto g = cosim::protocol::receive_message<FreeAcceleration>(endpoint, "bench", kTimeout, "in the benchmark");
      lambda.level = g.level;
      cosim::protocol::send_message(endpoint, "bench", lambda);
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (repeat >= 0) means.push_back(seconds / exchanges);
  }
  endpoint.expect_disconnect("bench");
  return means;
}

void report(const std::string& transport, std::int64_t rows, std::vector<double> means) {
  std::sort(means.begin(), means.end());
  std::printf("%-8s %7lld rows (%7.1f KiB each way): round trip median %8.1f us, fastest %8.1f us\n",
              transport.c_str(), static_cast<long long>(rows), 8.0 * static_cast<double>(rows) / 1024.0,
              1e6 * means[means.size() / 2], 1e6 * means.front());
}

}  // namespace

int main(int argc, char** argv) {
  try {
    CLI::App app{"Round-trip latency of one coupling exchange (FreeAcceleration out, Multipliers back)."};
    std::vector<std::int64_t> row_counts{200, 2000, 20000};
    int exchanges = 2000;
    int repeats = 5;
    app.add_option("--rows", row_counts, "interface rows (multipliers) per message")->capture_default_str();
    app.add_option("--exchanges", exchanges, "exchanges per repeat")->check(CLI::PositiveNumber)->capture_default_str();
    app.add_option("--repeats", repeats, "repeats (the median is reported)")->check(CLI::PositiveNumber)->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    for (const std::int64_t rows : row_counts) {
      for (const std::string kind : {"ipc", "tcp"}) {
        const std::string url = kind == "ipc" ? cosim::transport::default_url("bench-" + std::to_string(::getpid()))
                                              : std::string("tcp://127.0.0.1:*");
        auto endpoint = cosim::transport::make_bound_endpoint(url);
        std::fflush(nullptr);
        const pid_t child = fork();
        if (child < 0) throw cosim::Error("fork failed");
        if (child == 0) {
          int status = 0;
          try {
            participant_side(endpoint->address(), rows, exchanges, repeats);
          } catch (const std::exception& error) {
            std::fprintf(stderr, "exchange_bench (participant): %s\n", error.what());
            status = 1;
          }
          std::_Exit(status);
        }
        const auto means = coupler_side(*endpoint, rows, exchanges, repeats);
        endpoint->close();
        int status = 0;
        waitpid(child, &status, 0);
        report(kind, rows, means);
      }
      const std::string url = "inproc-hub://bench";
      auto endpoint = cosim::transport::make_bound_endpoint(url);
      std::thread participant([&] { participant_side(url, rows, exchanges, repeats); });
      const auto means = coupler_side(*endpoint, rows, exchanges, repeats);
      participant.join();
      endpoint->close();
      report("inproc", rows, means);
    }
  } catch (const std::exception& error) {
    std::fprintf(stderr, "exchange_bench: error: %s\n", error.what());
    return 1;
  }
  return 0;
}
