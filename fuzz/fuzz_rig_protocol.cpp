// libFuzzer target: arbitrary datagrams into every decoder of both protocol versions, the
// sequence filter and the replay window. Decoding must never crash or read out of bounds, and
// a datagram is accepted only when its re-encoding is byte-for-byte the datagram (so no two
// datagrams mean the same packet, reserved bytes included).
//
// v2 datagrams are tried twice: as they are (the tag must fail: a random 128-bit tag never
// verifies), and "signed", with the last 16 bytes replaced by the correct tag under the test
// key, so that the fuzzer explores the value checks behind the authentication too.
#include <array>
#include <cstdint>
#include <cstring>
#include <span>
#include <type_traits>
#include <vector>

#include "flexid/rig/protocol.hpp"

using namespace flexid::rig::protocol;

namespace {

const MacKey& fuzz_key() {
  static const MacKey k = [] {
    Key raw{};
    for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = static_cast<std::uint8_t>(i * 29 + 1);
    return MacKey(raw);
  }();
  return k;
}

// Version 1 when k is null (sensor and command packets only), else version 2 under *k.
template <typename Packet>
void check_round_trip(std::span<const std::uint8_t> in, const MacKey* k) {
  Packet p;
  std::array<std::uint8_t, kMaxPacketSize> out{};
  std::size_t n = 0;
  if constexpr (std::is_same_v<Packet, SensorPacket> || std::is_same_v<Packet, CommandPacket>) {
    if (k == nullptr) {
      if (decode(in, p) != DecodeError::kNone) return;
      n = encode(p, out);
    }
  }
  if (k != nullptr) {
    if (decode(in, *k, p) != DecodeError::kNone) return;
    n = encode(p, *k, out);
  }
  if (n == 0) return;
  if (n != in.size() || std::memcmp(out.data(), in.data(), n) != 0) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  static SequenceFilter filter;
  static ReplayWindow window;
  static DropCounters counters;

  // Version 1.
  SensorPacket s;
  if (const DecodeError e = decode(in, s); e == DecodeError::kNone) {
    filter.accept(static_cast<std::uint32_t>(s.sequence), counters);
  } else {
    count_decode_error(e, counters);
  }
  check_round_trip<SensorPacket>(in, nullptr);
  check_round_trip<CommandPacket>(in, nullptr);

  // Version 2, unsigned: nothing may verify.
  std::uint16_t version = 0;
  PacketType type{};
  (void)peek(in, version, type);
  {
    SensorPacket a;
    CommandPacket b;
    Hello h;
    Welcome w;
    if (decode(in, fuzz_key(), a) == DecodeError::kNone ||
        decode(in, fuzz_key(), b) == DecodeError::kNone ||
        decode(in, fuzz_key(), h) == DecodeError::kNone ||
        decode(in, fuzz_key(), w) == DecodeError::kNone) {
      // Possible only if the fuzzer guessed a 128-bit tag: report it.
      __builtin_trap();
    }
  }

  // Version 2, signed with the test key.
  if (size >= kHeaderSize + kTagSize && size <= kMaxPacketSize) {
    std::vector<std::uint8_t> signed_in(in.begin(), in.end());
    fuzz_key().tag({signed_in.data(), size - kTagSize},
                   std::span<std::uint8_t, kTagSize>(signed_in.data() + size - kTagSize, kTagSize));
    const std::span<const std::uint8_t> v2(signed_in);
    check_round_trip<SensorPacket>(v2, &fuzz_key());
    check_round_trip<CommandPacket>(v2, &fuzz_key());
    check_round_trip<Hello>(v2, &fuzz_key());
    check_round_trip<Welcome>(v2, &fuzz_key());
    SensorPacket a;
    if (decode(v2, fuzz_key(), a) == DecodeError::kNone) window.accept(a.sequence, counters);
  }
  return 0;
}
