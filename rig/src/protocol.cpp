#include "flexid/rig/protocol.hpp"

#include <bit>
#include <cmath>
#include <cstring>

namespace flexid::rig::protocol {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the wire format is little-endian; add byte swapping for big-endian hosts");

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

// Bounds are checked once per packet by the callers; these only copy.
template <typename T>
void put(std::uint8_t*& p, T v) {
  std::memcpy(p, &v, sizeof(T));
  p += sizeof(T);
}
template <typename T>
T get(const std::uint8_t*& p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  p += sizeof(T);
  return v;
}

void put_header(std::uint8_t*& p, PacketType type) {
  put<std::uint32_t>(p, kMagic);
  put<std::uint16_t>(p, kVersion);
  put<std::uint8_t>(p, static_cast<std::uint8_t>(type));
  put<std::uint8_t>(p, 0);
}

void put_crc(std::uint8_t* begin, std::uint8_t*& p) {
  const std::uint32_t c = crc32({begin, static_cast<std::size_t>(p - begin)});
  put<std::uint32_t>(p, c);
}

// Checks everything common to both packet types, in the order that gives the most useful
// error: a foreign datagram is "bad magic" before it is "short".
DecodeError check_frame(std::span<const std::uint8_t> in, PacketType type, std::size_t size) {
  if (in.size() < kHeaderSize) return DecodeError::kShort;
  const std::uint8_t* p = in.data();
  if (get<std::uint32_t>(p) != kMagic) return DecodeError::kBadMagic;
  if (get<std::uint16_t>(p) != kVersion) return DecodeError::kBadVersion;
  if (get<std::uint8_t>(p) != static_cast<std::uint8_t>(type)) return DecodeError::kBadType;
  if (in.size() < size) return DecodeError::kShort;
  if (in.size() > size) return DecodeError::kLong;
  std::uint32_t stored;
  std::memcpy(&stored, in.data() + size - 4, 4);
  if (crc32(in.first(size - 4)) != stored) return DecodeError::kBadChecksum;
  return DecodeError::kNone;
}

}  // namespace

std::string_view to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kNone: return "ok";
    case DecodeError::kShort: return "short packet";
    case DecodeError::kLong: return "oversized packet";
    case DecodeError::kBadMagic: return "not a flexid packet (bad magic)";
    case DecodeError::kBadVersion: return "wrong protocol version";
    case DecodeError::kBadType: return "unexpected packet type";
    case DecodeError::kBadChecksum: return "checksum mismatch";
    case DecodeError::kBadValue: return "invalid field value";
  }
  return "unknown decode error";
}

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t b : bytes) c = kCrcTable[(c ^ b) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::size_t encode(const SensorPacket& s, std::span<std::uint8_t> out) {
  if (out.size() < kSensorPacketSize) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kSensor);
  put(p, s.sequence);
  put(p, s.target_time_ns);
  put(p, s.encoder_counts);
  for (double g : s.gauges) put(p, g);
  put(p, s.status);
  put(p, s.command_sequence);
  put(p, s.applied_torque_n_m);
  put(p, s.tip_truth_m);
  put_crc(out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

std::size_t encode(const CommandPacket& c, std::span<std::uint8_t> out) {
  if (out.size() < kCommandPacketSize) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kCommand);
  put(p, c.sequence);
  put(p, c.sensor_sequence);
  put<std::uint8_t>(p, static_cast<std::uint8_t>(c.mode));
  put<std::uint8_t>(p, c.enable ? 1 : 0);
  put<std::uint16_t>(p, 0);
  put(p, c.value);
  put_crc(out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

DecodeError decode(std::span<const std::uint8_t> in, SensorPacket& out) {
  if (auto e = check_frame(in, PacketType::kSensor, kSensorPacketSize); e != DecodeError::kNone) {
    return e;
  }
  const std::uint8_t* p = in.data() + kHeaderSize;
  SensorPacket s;
  s.sequence = get<std::uint32_t>(p);
  s.target_time_ns = get<std::uint64_t>(p);
  s.encoder_counts = get<std::int32_t>(p);
  for (double& g : s.gauges) g = get<double>(p);
  s.status = get<std::uint32_t>(p);
  s.command_sequence = get<std::uint32_t>(p);
  s.applied_torque_n_m = get<double>(p);
  s.tip_truth_m = get<double>(p);
  // tip_truth_m may be NaN (hardware); everything the controller consumes must be finite.
  for (double g : s.gauges) {
    if (!std::isfinite(g)) return DecodeError::kBadValue;
  }
  if (!std::isfinite(s.applied_torque_n_m)) return DecodeError::kBadValue;
  out = s;
  return DecodeError::kNone;
}

DecodeError decode(std::span<const std::uint8_t> in, CommandPacket& out) {
  if (auto e = check_frame(in, PacketType::kCommand, kCommandPacketSize);
      e != DecodeError::kNone) {
    return e;
  }
  const std::uint8_t* p = in.data() + kHeaderSize;
  CommandPacket c;
  c.sequence = get<std::uint32_t>(p);
  c.sensor_sequence = get<std::uint32_t>(p);
  const auto mode = get<std::uint8_t>(p);
  const auto enable = get<std::uint8_t>(p);
  (void)get<std::uint16_t>(p);
  c.value = get<double>(p);
  if (mode > static_cast<std::uint8_t>(CommandMode::kJointReference) || enable > 1 ||
      !std::isfinite(c.value)) {
    return DecodeError::kBadValue;
  }
  c.mode = static_cast<CommandMode>(mode);
  c.enable = enable == 1;
  out = c;
  return DecodeError::kNone;
}

bool SequenceFilter::accept(std::uint32_t sequence, DropCounters& counters) {
  if (!started_) {
    started_ = true;
    last_ = sequence;
    ++counters.accepted;
    return true;
  }
  // Serial-number arithmetic: the signed 32-bit difference orders sequences across wrap-around.
  const auto diff = static_cast<std::int32_t>(sequence - last_);
  if (diff == 0) {
    ++counters.duplicates;
    return false;
  }
  if (diff < 0) {
    ++counters.out_of_order;
    return false;
  }
  counters.lost += static_cast<std::uint64_t>(diff - 1);
  last_ = sequence;
  ++counters.accepted;
  return true;
}

void count_decode_error(DecodeError e, DropCounters& counters) {
  switch (e) {
    case DecodeError::kNone: break;
    case DecodeError::kShort:
    case DecodeError::kLong: ++counters.short_packets; break;
    case DecodeError::kBadVersion: ++counters.wrong_version; break;
    default: ++counters.corrupt; break;
  }
}

}  // namespace flexid::rig::protocol
