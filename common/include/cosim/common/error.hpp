#pragma once
// The project's error type and its always-on checking function.
//
// `cosim::Error` is thrown for every runtime failure a user can cause or fix (bad input, missing file,
// unstable time step, a point outside the mesh). Its message says what was wrong, the value, where it came
// from and, where possible, the fix. `main()` functions catch it, print it and exit non-zero.
// Debug-only invariants use `COSIM_ASSERT` (compiled out with NDEBUG); user-facing checks use `require`.

#include <cassert>
#include <stdexcept>
#include <string>

namespace cosim {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// Throws cosim::Error(message) when `condition` is false. Always compiled in.
inline void require(bool condition, const std::string& message) {
  if (!condition) throw Error(message);
}

}  // namespace cosim

#define COSIM_ASSERT(condition) assert(condition)
