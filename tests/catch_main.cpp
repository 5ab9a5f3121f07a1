#define CATCH_CONFIG_MAIN
#include <catch2/catch.hpp>

#include <algorithm>

#include "support/results_record.hpp"

namespace {

// Empties each test case's records file of the results table when the test case starts (tests/support/
// results_record.hpp), so that a test that no longer records leaves no rows behind.
struct ResultsRecordListener : Catch::TestEventListenerBase {
  using TestEventListenerBase::TestEventListenerBase;
  void testCaseStarting(const Catch::TestCaseInfo& info) override {
    const bool slow = std::find(info.lcaseTags.begin(), info.lcaseTags.end(), "slow") != info.lcaseTags.end();
    cosim::testing::start_recording(info.name, slow);
  }
};

}  // namespace

CATCH_REGISTER_LISTENER(ResultsRecordListener)
