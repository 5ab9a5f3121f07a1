#include "cosim/common/log.hpp"

#include <atomic>
#include <cstdio>
#include <iomanip>
#include <sstream>

namespace cosim {

namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::info)};
thread_local int t_level = -1;  // < 0: this thread follows g_level
const auto g_start = std::chrono::steady_clock::now();

const char* level_name(LogLevel level) {
  switch (level) {
    case LogLevel::debug: return "debug";
    case LogLevel::info: return "info";
    case LogLevel::warning: return "warning";
    case LogLevel::error: return "error";
    case LogLevel::quiet: return "";
  }
  return "";
}

std::string format_duration(double seconds) {
  std::ostringstream out;
  if (seconds < 120.0) {
    out << std::fixed << std::setprecision(1) << seconds << " s";
  } else if (seconds < 7200.0) {
    out << std::fixed << std::setprecision(1) << seconds / 60.0 << " min";
  } else {
    out << std::fixed << std::setprecision(2) << seconds / 3600.0 << " h";
  }
  return out.str();
}
}  // namespace

void set_log_level(LogLevel level) { g_level = static_cast<int>(level); }
void set_thread_log_level(LogLevel level) { t_level = static_cast<int>(level); }
LogLevel log_level() { return static_cast<LogLevel>(t_level >= 0 ? t_level : g_level.load()); }

void Logger::write(LogLevel level, const std::string& text) const {
  if (level < log_level()) return;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - g_start).count();
  std::fprintf(stderr, "[%9.3f] [%s] %s: %s\n", elapsed, component_.c_str(), level_name(level), text.c_str());
  std::fflush(stderr);
}

ProgressReporter::ProgressReporter(const Logger& logger, long total_steps, double interval_s)
    : logger_(logger),
      total_steps_(total_steps),
      interval_s_(interval_s),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

void ProgressReporter::update(long step, double time_s) {
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_).count() < interval_s_) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double remaining = step > 0 ? elapsed * static_cast<double>(total_steps_ - step) / static_cast<double>(step) : 0.0;
  std::ostringstream out;
  out << "step " << step << "/" << total_steps_ << " (" << std::fixed << std::setprecision(1)
      << 100.0 * static_cast<double>(step) / static_cast<double>(total_steps_) << " %), t = " << std::setprecision(4)
      << time_s << " s, elapsed " << format_duration(elapsed) << ", remaining ~" << format_duration(remaining);
  logger_.info(out.str());
}

void ProgressReporter::finish(long step, double time_s) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::ostringstream out;
  out << "finished " << step << " steps, t = " << std::setprecision(6) << time_s << " s, in "
      << format_duration(elapsed) << " (" << std::fixed << std::setprecision(3) << elapsed << " s of wall time)";
  logger_.info(out.str());
}

}  // namespace cosim
