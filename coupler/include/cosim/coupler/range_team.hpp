#pragma once
// A few threads that split a loop over [0, n) into contiguous ranges, one per thread, and sleep between loops.
//
// Why not OpenMP: the coupler computes while its participants wait and waits while they compute. libgomp reads
// its wait policy once, when the process starts; left active (the default), a thread that finished its share
// spins for up to ~300 000 pause instructions (milliseconds) on a core a participant needs. The team's helpers
// block on a condition variable instead: one futex wake per loop.
//
// Each index is computed by exactly one thread with the caller's arithmetic, so a loop whose iterations write
// disjoint outputs (the rows of a sparse product) gives the same bits on any number of threads.

#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace cosim::coupler {

class RangeTeam {
 public:
  /// `threads` ≥ 1 threads in all, the caller's included (threads − 1 helpers are started).
  explicit RangeTeam(int threads);
  ~RangeTeam();
  RangeTeam(const RangeTeam&) = delete;
  RangeTeam& operator=(const RangeTeam&) = delete;

  [[nodiscard]] int size() const { return threads_; }

  /// body(begin, end) over the ranges of [0, n); range k of size() is [k n / size(), (k + 1) n / size()). The
  /// caller's thread takes range 0 and returns once every range is done. An exception in a body is rethrown
  /// here (the first one, if several).
  void run(std::int64_t n, const std::function<void(std::int64_t, std::int64_t)>& body);

 private:
  void helper_loop(int index);

  const int threads_;
  std::vector<std::thread> helpers_;
  std::mutex mutex_;
  std::condition_variable wake_;  // the helpers wait here for a new loop
  std::condition_variable done_;  // the caller waits here for the helpers' ranges
  const std::function<void(std::int64_t, std::int64_t)>* body_ = nullptr;
  std::int64_t n_ = 0;
  std::uint64_t generation_ = 0;  // bumped by each run()
  int pending_ = 0;               // helpers still working on the current loop
  bool stopping_ = false;
  std::exception_ptr error_;
};

}  // namespace cosim::coupler
