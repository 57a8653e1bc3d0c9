#include "flexid/rig/protocol.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "flexid/rig/ring_buffer.hpp"

namespace flexid::rig::protocol {
namespace {

SensorPacket sample_sensor() {
  SensorPacket s;
  s.sequence = 4242;
  s.target_time_ns = 123456789012ull;
  s.encoder_counts = -1234;
  s.gauges = {0.125, -3.5e-3, 7.0};
  s.status = kStatusArmed | kStatusTorqueOn;
  s.command_sequence = 4241;
  s.applied_torque_n_m = -0.75;
  s.tip_truth_m = 0.0123;
  return s;
}

TEST(Crc32, MatchesTheStandardCheckValue) {
  const char* text = "123456789";
  EXPECT_EQ(crc32({reinterpret_cast<const std::uint8_t*>(text), 9}), 0xCBF43926u);
}

TEST(Protocol, SensorPacketRoundTripsExactly) {
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  const SensorPacket s = sample_sensor();
  ASSERT_EQ(encode(s, buf), kSensorPacketSize);
  SensorPacket d;
  ASSERT_EQ(decode({buf.data(), kSensorPacketSize}, d), DecodeError::kNone);
  EXPECT_EQ(d.sequence, s.sequence);
  EXPECT_EQ(d.target_time_ns, s.target_time_ns);
  EXPECT_EQ(d.encoder_counts, s.encoder_counts);
  EXPECT_EQ(d.gauges, s.gauges);
  EXPECT_EQ(d.status, s.status);
  EXPECT_EQ(d.command_sequence, s.command_sequence);
  EXPECT_EQ(d.applied_torque_n_m, s.applied_torque_n_m);
  EXPECT_EQ(d.tip_truth_m, s.tip_truth_m);
}

TEST(Protocol, CommandPacketRoundTripsExactly) {
  std::array<std::uint8_t, kCommandPacketSize> buf{};
  CommandPacket c{7, 6, CommandMode::kJointReference, true, 0.3};
  ASSERT_EQ(encode(c, buf), kCommandPacketSize);
  CommandPacket d;
  ASSERT_EQ(decode(buf, d), DecodeError::kNone);
  EXPECT_EQ(d.sequence, 7u);
  EXPECT_EQ(d.sensor_sequence, 6u);
  EXPECT_EQ(d.mode, CommandMode::kJointReference);
  EXPECT_TRUE(d.enable);
  EXPECT_EQ(d.value, 0.3);
}

TEST(Protocol, EveryMalformedDatagramIsRejectedWithItsReason) {
  std::array<std::uint8_t, kMaxPacketSize + 4> buf{};
  encode(sample_sensor(), buf);
  SensorPacket d;
  EXPECT_EQ(decode({buf.data(), 4}, d), DecodeError::kShort);
  EXPECT_EQ(decode({buf.data(), kSensorPacketSize - 1}, d), DecodeError::kShort);
  EXPECT_EQ(decode({buf.data(), kSensorPacketSize + 1}, d), DecodeError::kLong);
  auto flipped = buf;
  flipped[20] ^= 0x10;  // One bit in the payload.
  EXPECT_EQ(decode({flipped.data(), kSensorPacketSize}, d), DecodeError::kBadChecksum);
  auto version = buf;
  version[4] = 2;
  EXPECT_EQ(decode({version.data(), kSensorPacketSize}, d), DecodeError::kBadVersion);
  auto magic = buf;
  magic[0] = 'X';
  EXPECT_EQ(decode({magic.data(), kSensorPacketSize}, d), DecodeError::kBadMagic);
  CommandPacket c;
  EXPECT_EQ(decode({buf.data(), kSensorPacketSize}, c), DecodeError::kBadType);
  // A valid checksum over a non-finite value is still rejected.
  SensorPacket nan = sample_sensor();
  nan.gauges[1] = std::numeric_limits<double>::quiet_NaN();
  encode(nan, buf);
  EXPECT_EQ(decode({buf.data(), kSensorPacketSize}, d), DecodeError::kBadValue);
}

TEST(Protocol, RandomAndTruncatedDatagramsNeverDecodeAndNeverCrash) {
  std::mt19937 rng(3);
  std::array<std::uint8_t, 256> buf{};
  std::array<std::uint8_t, kMaxPacketSize> good{};
  encode(sample_sensor(), good);
  int accepted = 0;
  for (int i = 0; i < 200000; ++i) {
    const std::size_t n = rng() % buf.size();
    for (std::size_t k = 0; k < n; ++k) buf[k] = static_cast<std::uint8_t>(rng());
    if (i % 3 == 0) {  // Valid header, random tail: reaches the checksum.
      std::memcpy(buf.data(), good.data(), std::min<std::size_t>(n, kHeaderSize));
    }
    if (i % 5 == 0) {  // Truncations and single-byte corruptions of a good packet.
      std::memcpy(buf.data(), good.data(), kSensorPacketSize);
      buf[rng() % kSensorPacketSize] ^= static_cast<std::uint8_t>(1u + rng() % 255u);
    }
    SensorPacket s;
    CommandPacket c;
    accepted += decode({buf.data(), n}, s) == DecodeError::kNone;
    accepted += decode({buf.data(), n}, c) == DecodeError::kNone;
  }
  EXPECT_EQ(accepted, 0);
}

TEST(SequenceFilter, CountsDuplicatesReorderingAndGapsSoEverySequenceIsAccountedFor) {
  SequenceFilter f;
  DropCounters c;
  const std::vector<std::uint32_t> arrivals = {0, 1, 1, 3, 2, 4, 7, 5, 8};
  int accepted = 0;
  for (auto s : arrivals) accepted += f.accept(s, c);
  EXPECT_EQ(accepted, 6);  // 0 1 3 4 7 8
  EXPECT_EQ(c.duplicates, 1u);
  EXPECT_EQ(c.out_of_order, 2u);  // 2 and 5 arrived after newer ones
  EXPECT_EQ(c.lost, 3u);          // 2, 5, 6 missing at acceptance time
  // accepted + lost spans first..last.
  EXPECT_EQ(c.accepted + c.lost, 8u - 0u + 1u);
}

TEST(SequenceFilter, HandlesThirtyTwoBitWrapAround) {
  SequenceFilter f;
  DropCounters c;
  EXPECT_TRUE(f.accept(0xFFFFFFFEu, c));
  EXPECT_TRUE(f.accept(0xFFFFFFFFu, c));
  EXPECT_TRUE(f.accept(0u, c));
  EXPECT_FALSE(f.accept(0xFFFFFFFFu, c));
  EXPECT_EQ(c.lost, 0u);
  EXPECT_EQ(c.out_of_order, 1u);
}

TEST(SpscRing, DeliversEveryItemInOrderAcrossThreads) {
  SpscRing<std::uint64_t> ring(64);
  constexpr std::uint64_t kCount = 200000;
  std::uint64_t sum = 0, expected_next = 0;
  bool ordered = true;
  std::thread consumer([&] {
    std::uint64_t v;
    while (expected_next < kCount) {
      if (ring.pop(v)) {
        ordered &= v == expected_next++;
        sum += v;
      }
    }
  });
  for (std::uint64_t i = 0; i < kCount;) {
    if (ring.push(i)) ++i;
  }
  consumer.join();
  EXPECT_TRUE(ordered);
  EXPECT_EQ(sum, kCount * (kCount - 1) / 2);
}

TEST(SpscRing, RefusesWhenFull) {
  SpscRing<int> ring(4);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(9));
  int v;
  EXPECT_TRUE(ring.pop(v));
  EXPECT_EQ(v, 0);
  EXPECT_TRUE(ring.push(9));
}

}  // namespace
}  // namespace flexid::rig::protocol

namespace flexid::rig::protocol {
namespace {

std::vector<std::uint8_t> from_hex(const std::string& hex) {
  std::vector<std::uint8_t> v;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
    v.push_back(static_cast<std::uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  }
  return v;
}
std::string to_hex(std::span<const std::uint8_t> b) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (auto x : b) {
    s += d[x >> 4];
    s += d[x & 15];
  }
  return s;
}

// docs/rig-protocol.md, "Test vectors": computed with Python's hmac and struct modules (not
// with libsodium or this code), so a target implementer and this implementation check against
// the same independent numbers.
struct Vectors {
  Key key{};
  Nonce host{}, target{};
  Vectors() {
    for (int i = 0; i < 32; ++i) key[i] = static_cast<std::uint8_t>(i);
    for (int i = 0; i < 16; ++i) host[i] = static_cast<std::uint8_t>(0xa0 + i);
    for (int i = 0; i < 16; ++i) target[i] = static_cast<std::uint8_t>(0xb0 + i);
  }
};

TEST(ProtocolV2, SessionKeysKeyIdAndPacketsMatchTheIndependentTestVectors) {
  const Vectors v;
  const MacKey key(v.key);
  EXPECT_EQ(to_hex(session_key_bytes(key, true, v.host, v.target)),
            "b4d3e589b4541d8a6c19be8dc79ae06b2a4ee50e9a76c30a9c65103aa452cce9");
  EXPECT_EQ(to_hex(session_key_bytes(key, false, v.host, v.target)),
            "122082d72671bb1f31c4a718d1034528c7373b696123b585d5f32ce0914bd1af");
  EXPECT_EQ(key_id(key), "ab053f3558211b58");
  const SessionKeys s = derive_session_keys(key, v.host, v.target);
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  std::size_t n = encode(Hello{v.host}, key, buf);
  EXPECT_EQ(to_hex({buf.data(), n}),
            "4658494402000300a0a1a2a3a4a5a6a7a8a9aaabacadaeaf65590ac2c1f7e468f9958b6952bdba7b");
  n = encode(Welcome{v.host, v.target}, key, buf);
  EXPECT_EQ(to_hex({buf.data(), n}),
            "4658494402000400a0a1a2a3a4a5a6a7a8a9aaabacadaeafb0b1b2b3b4b5b6b7b8b9babbbcbdbebf"
            "728f3f23a9a3325f400e20e5f701eda1");
  n = encode(CommandPacket{7, 6, CommandMode::kJointReference, true, 0.3}, s.host_to_target, buf);
  EXPECT_EQ(n, kCommandPacketSizeV2);
  EXPECT_EQ(to_hex({buf.data(), n}),
            "4658494402000200070000000000000006000000000000000101000000000000333333333333d33f"
            "540e44226d402bdd05237f00b65052cc");
  n = encode(sample_sensor(), s.target_to_host, buf);
  EXPECT_EQ(n, kSensorPacketSizeV2);
  EXPECT_EQ(to_hex({buf.data(), n}),
            "46584944020001009210000000000000141a99be1c0000002efbffff03000000000000000000c03f"
            "79e9263108ac6cbf0000000000001c409110000000000000000000000000e8bf8d28ed0dbe30893f"
            "d82e814703e4cb8d424072e6d5974c8c");
  // And the vectors decode, under the right key only.
  SensorPacket d;
  const auto bytes = from_hex(to_hex({buf.data(), n}));
  EXPECT_EQ(decode(bytes, s.target_to_host, d), DecodeError::kNone);
  EXPECT_EQ(d.sequence, 4242u);
  EXPECT_EQ(decode(bytes, s.host_to_target, d), DecodeError::kBadMac);
}

TEST(ProtocolV2, EverySingleBitFlipOfAPacketIsRejected) {
  const Vectors v;
  const SessionKeys s = derive_session_keys(MacKey(v.key), v.host, v.target);
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  const std::size_t n = encode(sample_sensor(), s.target_to_host, buf);
  SensorPacket d;
  for (std::size_t byte = 0; byte < n; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      auto f = buf;
      f[byte] ^= static_cast<std::uint8_t>(1u << bit);
      EXPECT_NE(decode({f.data(), n}, s.target_to_host, d), DecodeError::kNone)
          << "byte " << byte << " bit " << bit;
    }
  }
}

TEST(ProtocolV2, APacketOfAnotherSessionOrKeyFailsAuthentication) {
  const Vectors v;
  const MacKey key(v.key);
  const SessionKeys a = derive_session_keys(key, v.host, v.target);
  Nonce other = v.target;
  other[0] ^= 1;
  const SessionKeys b = derive_session_keys(key, v.host, other);
  Key wrong = v.key;
  wrong[31] ^= 0x80;
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  const std::size_t n =
      encode(CommandPacket{1, 0, CommandMode::kTorque, true, 2.0}, a.host_to_target, buf);
  CommandPacket c;
  EXPECT_EQ(decode({buf.data(), n}, a.host_to_target, c), DecodeError::kNone);
  EXPECT_EQ(decode({buf.data(), n}, b.host_to_target, c), DecodeError::kBadMac);  // stale session
  EXPECT_EQ(decode({buf.data(), n}, a.target_to_host, c), DecodeError::kBadMac);  // reflected
  Hello h;
  const std::size_t m = encode(Hello{v.host}, MacKey(wrong), buf);
  EXPECT_EQ(decode({buf.data(), m}, key, h), DecodeError::kBadMac);
  // A v1 packet on a v2 receiver is "wrong version", whatever it claims.
  const std::size_t k = encode(CommandPacket{100000, 0, CommandMode::kTorque, true, 2.0}, buf);
  EXPECT_EQ(decode({buf.data(), k}, a.host_to_target, c), DecodeError::kBadVersion);
}

// The shipped fuzz target found this: a sensor packet with the reserved header byte set was
// accepted although its re-encoding differs. Both versions now refuse it.
TEST(Protocol, ANonZeroReservedByteIsRejectedInBothVersions) {
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  encode(sample_sensor(), buf);
  buf[7] = 1;
  const std::uint32_t crc = crc32({buf.data(), kSensorPacketSize - 4});
  std::memcpy(buf.data() + kSensorPacketSize - 4, &crc, 4);
  SensorPacket d;
  EXPECT_EQ(decode({buf.data(), kSensorPacketSize}, d), DecodeError::kBadValue);

  const MacKey k(Vectors{}.key);
  const std::size_t n = encode(sample_sensor(), k, buf);
  buf[7] = 1;
  k.tag({buf.data(), n - kTagSize},
        std::span<std::uint8_t, kTagSize>(buf.data() + n - kTagSize, kTagSize));
  EXPECT_EQ(decode({buf.data(), n}, k, d), DecodeError::kBadValue);
}

TEST(ReplayWindow, AcceptsOnlyNewerSequencesAndTellsReplaysFromLatePackets) {
  ReplayWindow w;
  DropCounters c;
  EXPECT_TRUE(w.accept(10, c));
  EXPECT_TRUE(w.accept(11, c));
  EXPECT_TRUE(w.accept(15, c));  // 12..14 lost so far
  EXPECT_EQ(c.lost, 3u);
  EXPECT_FALSE(w.accept(15, c));  // replay of the newest
  EXPECT_FALSE(w.accept(11, c));  // replay of an older one
  EXPECT_EQ(c.duplicates, 2u);
  EXPECT_FALSE(w.accept(13, c));  // late, never seen: out of order, not a replay
  EXPECT_EQ(c.out_of_order, 1u);
  EXPECT_FALSE(w.accept(13, c));  // ... but its second copy is a replay
  EXPECT_EQ(c.duplicates, 3u);
  EXPECT_TRUE(w.accept(15 + 200, c));
  EXPECT_FALSE(w.accept(15, c));  // beyond the 64-packet window
  EXPECT_EQ(c.out_of_order, 2u);
  EXPECT_EQ(c.accepted, 4u);
  // No wrap-around in 64 bits: a huge jump is only ever newer, never "older".
  EXPECT_TRUE(w.accept(std::uint64_t{1} << 40, c));
  EXPECT_FALSE(w.accept(216, c));
}

}  // namespace
}  // namespace flexid::rig::protocol
