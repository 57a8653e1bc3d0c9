// libFuzzer target: arbitrary datagrams into both decoders and the sequence filter. Decoding
// must never crash, read out of bounds or accept a datagram whose re-encoding differs.
#include <cstdint>
#include <cstring>
#include <span>

#include "flexid/rig/protocol.hpp"

using namespace flexid::rig::protocol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  static SequenceFilter filter;
  static DropCounters counters;
  SensorPacket s;
  if (const DecodeError e = decode(in, s); e == DecodeError::kNone) {
    std::uint8_t out[kMaxPacketSize];
    const std::size_t n = encode(s, out);
    if (n != size || std::memcmp(out, data, n) != 0) __builtin_trap();
    filter.accept(s.sequence, counters);
  } else {
    count_decode_error(e, counters);
  }
  CommandPacket c;
  if (decode(in, c) == DecodeError::kNone) {
    std::uint8_t out[kCommandPacketSize];
    const std::size_t n = encode(c, out);
    // Reserved bytes are ignored on decode, so compare everything else.
    if (n != size || std::memcmp(out, data, 8 + 10) != 0 || std::memcmp(out + 20, data + 20, 8) != 0) {
      __builtin_trap();
    }
  }
  return 0;
}
