// The coupler's team of threads (coupler/include/cosim/coupler/range_team.hpp): every index of a loop exactly
// once, in the documented ranges, on any number of threads; exceptions reach the caller; reused across loops.
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "cosim/coupler/range_team.hpp"

TEST_CASE("range team: each index once, in the documented ranges, for any size", "[unit][coupler]") {
  for (const int threads : {1, 2, 3, 5}) {
    cosim::coupler::RangeTeam team(threads);
    CHECK(team.size() == threads);
    for (const std::int64_t n : {0, 1, 2, 3, 4, 7, 1000, 1001}) {
      std::vector<int> visits(static_cast<std::size_t>(n), 0);
      std::vector<std::int64_t> begins;
      std::mutex mutex;
      team.run(n, [&](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) ++visits[static_cast<std::size_t>(i)];
        const std::lock_guard<std::mutex> lock(mutex);
        begins.push_back(begin);
      });
      for (const int v : visits) CHECK(v == 1);
      if (n >= threads) {  // split: range k starts at k n / threads
        CHECK(begins.size() == static_cast<std::size_t>(threads));
        for (int k = 0; k < threads; ++k) {
          CHECK(std::count(begins.begin(), begins.end(), k * n / threads) >= 1);
        }
      }
    }
  }
}

TEST_CASE("range team: an exception in any range reaches the caller, and the team still works", "[unit][coupler]") {
  cosim::coupler::RangeTeam team(3);
  CHECK_THROWS_WITH(team.run(30, [](std::int64_t begin, std::int64_t) {
    if (begin > 0) throw std::runtime_error("helper failed");
  }), "helper failed");
  CHECK_THROWS_WITH(team.run(30, [](std::int64_t begin, std::int64_t) {
    if (begin == 0) throw std::runtime_error("caller failed");
  }), "caller failed");
  std::atomic<std::int64_t> sum{0};
  for (int repeat = 0; repeat < 200; ++repeat) {
    team.run(300, [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t i = begin; i < end; ++i) sum += i;
    });
  }
  CHECK(sum == 200 * (299 * 300 / 2));
  CHECK_THROWS_WITH(cosim::coupler::RangeTeam(0), Catch::Contains("at least one thread"));
}
