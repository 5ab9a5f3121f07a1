// libFuzzer target for the message decoder (common/runtime/src/protocol.cpp), the code that reads bytes from the network.
//
// For any input: peek_header and decode either succeed or throw cosim::Error (ProtocolError); anything else (a
// crash, a sanitizer report, another exception type, a hang) is a bug. A message that decodes must satisfy its
// validate(), survive encode → decode unchanged, and decode_step must accept it for its own step and size.
//
//   bash scripts/fuzz_protocol.sh [SECONDS]    (builds this with clang -fsanitize=fuzzer,address,undefined)

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <variant>

#include "cosim/runtime/protocol.hpp"

namespace {

using namespace cosim::protocol;

[[noreturn]] void fail() { std::abort(); }

template <class T>
void check_step_message(const T& message, const cosim::Bytes& bytes) {
  const T again = decode_level<T>(bytes, "fuzz", message.level, message.values.size());
  if (again.values != message.values && !message.values.empty()) fail();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const cosim::Bytes bytes(data, data + size);
  try {
    (void)peek_header(bytes, "fuzz");
  } catch (const cosim::Error&) {
  }
  Message message;
  try {
    message = decode(bytes, "fuzz");
  } catch (const cosim::Error&) {
    return 0;  // refused with a message: the expected outcome for almost every input
  }
  std::visit([](const auto& m) { m.validate("fuzz"); }, message);  // decode validated: must not throw
  const cosim::Bytes encoded = encode(message);
  const Message round_trip = decode(encoded, "fuzz");
  if (round_trip.index() != message.index() || encode(round_trip) != encoded) fail();
  if (const auto* g = std::get_if<FreeAcceleration>(&message)) check_step_message(*g, encoded);
  if (const auto* lambda = std::get_if<Multipliers>(&message)) check_step_message(*lambda, encoded);
  return 0;
}
