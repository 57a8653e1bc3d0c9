// Cost of the rig protocol per packet: v2 (HMAC-SHA-256 truncated to 16 bytes, libsodium,
// keyed state precomputed) against v1 (CRC-32) in the same run, encode and decode of the
// 96-byte sensor packet and the 56-byte command packet. Issue 14's target: MAC <= 2 us.
//
//   bench_rig_protocol
#include <benchmark/benchmark.h>

#include <array>

#include "flexid/rig/protocol.hpp"

namespace {

using namespace flexid::rig::protocol;

SensorPacket sample() {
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

MacKey bench_key() {
  Key k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(i * 13 + 5);
  return MacKey(k);
}

void BM_SensorEncodeDecodeV1Crc(benchmark::State& state) {
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  SensorPacket s = sample(), d;
  for (auto _ : state) {
    ++s.sequence;
    const std::size_t n = encode(s, buf);
    benchmark::DoNotOptimize(decode({buf.data(), n}, d));
  }
}
BENCHMARK(BM_SensorEncodeDecodeV1Crc);

void BM_SensorEncodeDecodeV2Hmac(benchmark::State& state) {
  const MacKey k = bench_key();
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  SensorPacket s = sample(), d;
  for (auto _ : state) {
    ++s.sequence;
    const std::size_t n = encode(s, k, buf);
    benchmark::DoNotOptimize(decode({buf.data(), n}, k, d));
  }
}
BENCHMARK(BM_SensorEncodeDecodeV2Hmac);

void BM_CommandEncodeDecodeV2Hmac(benchmark::State& state) {
  const MacKey k = bench_key();
  std::array<std::uint8_t, kMaxPacketSize> buf{};
  CommandPacket c{1, 0, CommandMode::kTorque, true, 0.25}, d;
  for (auto _ : state) {
    ++c.sequence;
    const std::size_t n = encode(c, k, buf);
    benchmark::DoNotOptimize(decode({buf.data(), n}, k, d));
  }
}
BENCHMARK(BM_CommandEncodeDecodeV2Hmac);

// One tag over a 80-byte sensor payload: the MAC alone, what one direction costs per packet.
void BM_MacTagEightyBytes(benchmark::State& state) {
  const MacKey k = bench_key();
  std::array<std::uint8_t, 80> msg{};
  std::array<std::uint8_t, kTagSize> tag{};
  for (auto _ : state) {
    ++msg[8];
    k.tag(msg, tag);
    benchmark::DoNotOptimize(tag);
  }
}
BENCHMARK(BM_MacTagEightyBytes);

}  // namespace

BENCHMARK_MAIN();
