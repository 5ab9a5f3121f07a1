#include "cosim/coupler/process_group.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace cosim::coupler {

namespace {

std::string describe_status(const std::string& name, int status) {
  if (WIFEXITED(status)) return "participant '" + name + "' exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    return "participant '" + name + "' was killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
           strsignal(WTERMSIG(status)) + ")";
  }
  return "participant '" + name + "' ended (status " + std::to_string(status) + ")";
}

}  // namespace

ProcessGroup::~ProcessGroup() { terminate_all(); }

void ProcessGroup::start(const std::string& name, const std::string& command) {
  std::fflush(nullptr);
  const pid_t pid = fork();
  require(pid >= 0, "cannot start participant '" + name + "': fork failed: " + std::strerror(errno));
  if (pid == 0) {
    setpgid(0, 0);
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    std::fprintf(stderr, "coupler: cannot run /bin/sh for participant '%s': %s\n", name.c_str(), std::strerror(errno));
    std::_Exit(127);
  }
  setpgid(pid, pid);  // also from the parent, so that the group exists before any signal is sent
  children_.push_back({name, pid, true, 0});
}

std::vector<std::string> ProcessGroup::reap_failures() {
  std::vector<std::string> failures;
  for (Child& child : children_) {
    if (!child.running) continue;
    int status = 0;
    const pid_t done = waitpid(child.pid, &status, WNOHANG);
    if (done != child.pid) continue;
    child.running = false;
    child.status = status;
    const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!clean) failures.push_back(describe_status(child.name, status));
  }
  return failures;
}

std::optional<std::string> ProcessGroup::poll_failure() {
  const std::vector<std::string> failures = reap_failures();
  if (failures.empty()) return std::nullopt;
  std::string joined = failures.front();
  for (std::size_t i = 1; i < failures.size(); ++i) joined += "; " + failures[i];
  return joined;
}

bool ProcessGroup::any_running() const {
  for (const Child& child : children_) {
    if (child.running) return true;
  }
  return false;
}

std::optional<std::string> ProcessGroup::wait_all(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::optional<std::string> failure;
  for (;;) {
    if (auto found = poll_failure(); found && !failure) failure = found;
    if (!any_running()) return failure;
    if (std::chrono::steady_clock::now() > deadline) {
      std::string names;
      for (const Child& child : children_) {
        if (child.running) names += (names.empty() ? "'" : ", '") + child.name + "'";
      }
      terminate_all();
      return "participant(s) " + names + " did not exit after the run; terminated";
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

void ProcessGroup::terminate_all(std::chrono::milliseconds grace) {
  bool any = false;
  for (const Child& child : children_) {
    if (child.running) {
      kill(-child.pid, SIGTERM);
      any = true;
    }
  }
  if (!any) return;
  const auto deadline = std::chrono::steady_clock::now() + grace;
  while (std::chrono::steady_clock::now() < deadline) {
    (void)reap_failures();
    if (!any_running()) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (Child& child : children_) {
    if (child.running) {
      kill(-child.pid, SIGKILL);
      waitpid(child.pid, &child.status, 0);
      child.running = false;
    }
  }
}

void ProcessGroup::fail_now(const std::string& reason) {
  const Logger logger("coupler");
  // The participants check their own sections concurrently: one that found an error in its input may be a
  // moment behind the one that failed first. Let them end on their own for a short while, so that every
  // participant's message is printed (not only the fastest one's) and each failure is named.
  std::string failures = reason;
  const auto deadline = std::chrono::steady_clock::now() + kFailureGrace;
  for (;;) {
    for (const std::string& failure : reap_failures()) failures += "; " + failure;
    if (!any_running() || std::chrono::steady_clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  logger.error(failures + "; stopping the run");
  terminate_all();
  std::fprintf(stderr, "coupler: error: %s\n", failures.c_str());
  std::fflush(nullptr);
  std::_Exit(1);
}

}  // namespace cosim::coupler
