#pragma once
// The participants' processes of a coupled run: started from command lines, watched while the coupling loop
// runs, and never left behind (POSIX: fork + /bin/sh -c, one process group each).

#include <sys/types.h>

#include <chrono>
#include <cstdio>
#include <exception>
#include <future>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cosim/common/error.hpp"
#include "cosim/common/log.hpp"

namespace cosim::coupler {

class ProcessGroup {
 public:
  ProcessGroup() = default;
  /// Terminates every process still running (SIGTERM to its group, SIGKILL after 2 s) and reaps it.
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  /// Starts `command` through /bin/sh -c in a new process group; `name` is used in messages.
  void start(const std::string& name, const std::string& command);

  /// Reaps any process that has ended; describes those that ended abnormally (non-zero status or a
  /// signal), joined by "; ". A clean exit is not a failure here: the transport judges whether it said Goodbye.
  std::optional<std::string> poll_failure();
  /// Waits up to `timeout` for every process to end; returns the description of a failure, if any.
  std::optional<std::string> wait_all(std::chrono::milliseconds timeout);
  /// SIGTERM to every running group, SIGKILL after `grace`, and reaps them.
  void terminate_all(std::chrono::milliseconds grace = std::chrono::milliseconds(2000));

  /// Runs `body` in a worker thread while watching the processes every 50 ms. If a process fails while `body`
  /// runs, the others are terminated and this process exits with status 1 after saying which participant
  /// failed (the worker may be blocked on a transport: it cannot be joined). If `body` throws, the exception
  /// is rethrown, completed by what the processes say. After `body` returns, waits for the processes.
  template <class Body>
  auto run_watched(Body&& body) -> decltype(body());

 private:
  struct Child {
    std::string name;
    pid_t pid = -1;
    bool running = false;
    int status = 0;
  };
  /// How long the others may take to end on their own once one participant has failed (their own error
  /// messages are printed too); then they are terminated.
  static constexpr std::chrono::milliseconds kFailureGrace{1000};
  /// Says which participants failed (`reason` first), terminates the rest and exits with status 1.
  [[noreturn]] void fail_now(const std::string& reason);
  /// Reaps the processes that have ended; describes each that ended abnormally.
  std::vector<std::string> reap_failures();
  bool any_running() const;
  std::vector<Child> children_;
};

template <class Body>
auto ProcessGroup::run_watched(Body&& body) -> decltype(body()) {
  using Result = decltype(body());
  std::packaged_task<Result()> task(std::forward<Body>(body));
  std::future<Result> future = task.get_future();
  std::thread worker(std::move(task));
  while (future.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
    if (auto failure = poll_failure()) fail_now(*failure);
  }
  worker.join();
  try {
    Result result = future.get();
    if (auto failure = wait_all(std::chrono::milliseconds(30000))) throw Error(*failure);
    return result;
  } catch (const std::exception& error) {
    // Give a participant that crashed a moment to be reaped, so that the message can name it.
    std::string detail;
    for (int attempt = 0; attempt < 20 && detail.empty(); ++attempt) {
      if (auto failure = poll_failure()) detail = *failure;
      else std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    terminate_all();
    throw Error(std::string(error.what()) + (detail.empty() ? "" : "; " + detail));
  }
}

}  // namespace cosim::coupler
