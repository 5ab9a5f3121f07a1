#pragma once
// The byte buffer that crosses a transport: one encoded protocol message (see cosim/runtime/protocol.hpp).

#include <cstdint>
#include <vector>

namespace cosim {

using Bytes = std::vector<std::uint8_t>;

}  // namespace cosim
