#include "flexid/rig/protocol.hpp"

#include <cstring>
#include <limits>
#include <thread>
#include <random>
#include <vector>

#include <gtest/gtest.h>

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
