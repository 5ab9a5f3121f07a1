#include "cosim/coupler/range_team.hpp"

#include <string>

#include "cosim/common/error.hpp"

namespace cosim::coupler {

RangeTeam::RangeTeam(int threads) : threads_(threads) {
  require(threads >= 1, "RangeTeam: need at least one thread, got " + std::to_string(threads));
  helpers_.reserve(static_cast<std::size_t>(threads - 1));
  for (int k = 1; k < threads; ++k) helpers_.emplace_back([this, k] { helper_loop(k); });
}

RangeTeam::~RangeTeam() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& helper : helpers_) helper.join();
}

void RangeTeam::run(std::int64_t n, const std::function<void(std::int64_t, std::int64_t)>& body) {
  const auto parts = static_cast<std::int64_t>(size());
  if (parts == 1 || n < parts) {
    body(0, n);
    return;
  }
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    body_ = &body;
    n_ = n;
    pending_ = static_cast<int>(helpers_.size());
    error_ = nullptr;
    ++generation_;
  }
  wake_.notify_all();
  std::exception_ptr own_error;
  try {
    body(0, n / parts);
  } catch (...) {
    own_error = std::current_exception();
  }
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return pending_ == 0; });
  body_ = nullptr;
  if (own_error) std::rethrow_exception(own_error);
  if (error_) std::rethrow_exception(error_);
}

void RangeTeam::helper_loop(int index) {
  std::uint64_t seen = 0;
  const auto parts = static_cast<std::int64_t>(size());
  for (;;) {
    const std::function<void(std::int64_t, std::int64_t)>* body = nullptr;
    std::int64_t n = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_) return;
      seen = generation_;
      body = body_;
      n = n_;
    }
    std::exception_ptr error;
    try {
      (*body)(index * n / parts, (index + 1) * n / parts);
    } catch (...) {
      error = std::current_exception();
    }
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (error && !error_) error_ = error;
      --pending_;
    }
    done_.notify_one();
  }
}

}  // namespace cosim::coupler
