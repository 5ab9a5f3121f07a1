#pragma once
// Minimal logging: one line per message on stderr, "[elapsed s] [component] level: text".
// Each class holds a named `Logger`; the global verbosity is set once by main().

#include <chrono>
#include <string>

namespace cosim {

enum class LogLevel { debug = 0, info = 1, warning = 2, error = 3, quiet = 4 };

/// Sets the process-wide threshold (messages below it are dropped; default: info), for every thread that has
/// not set its own.
void set_log_level(LogLevel level);
/// The calling thread's own level, overriding the process-wide one for this thread only: a solver running as a
/// thread of `coupler run --single-process` keeps its --quiet to itself.
void set_thread_log_level(LogLevel level);
/// The level in force for the calling thread.
LogLevel log_level();

class Logger {
 public:
  explicit Logger(std::string component) : component_(std::move(component)) {}
  void debug(const std::string& text) const { write(LogLevel::debug, text); }
  void info(const std::string& text) const { write(LogLevel::info, text); }
  void warning(const std::string& text) const { write(LogLevel::warning, text); }
  void error(const std::string& text) const { write(LogLevel::error, text); }

 private:
  void write(LogLevel level, const std::string& text) const;
  std::string component_;
};

/// Prints "step n/N, t = ..., elapsed, remaining" at most every `interval_s` seconds of wall time, and only
/// once the run has lasted longer than `interval_s` (short runs stay silent).
class ProgressReporter {
 public:
  ProgressReporter(const Logger& logger, long total_steps, double interval_s);
  void update(long step, double time_s);
  void finish(long step, double time_s);

 private:
  const Logger& logger_;
  long total_steps_;
  double interval_s_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace cosim
