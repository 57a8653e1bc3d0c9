#include "flexid/rig/protocol.hpp"

#include <sodium.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace flexid::rig::protocol {
namespace {

static_assert(sizeof(crypto_auth_hmacsha256_state) <= 208,
              "MacKey::state_ is too small for this libsodium's HMAC state");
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

void put_header(std::uint8_t*& p, PacketType type, std::uint16_t version = kVersion1) {
  put<std::uint32_t>(p, kMagic);
  put<std::uint16_t>(p, version);
  put<std::uint8_t>(p, static_cast<std::uint8_t>(type));
  put<std::uint8_t>(p, 0);
}

void put_crc(std::uint8_t* begin, std::uint8_t*& p) {
  const std::uint32_t c = crc32({begin, static_cast<std::size_t>(p - begin)});
  put<std::uint32_t>(p, c);
}

// Checks everything common to both packet types, in the order that gives the most useful
// error: a foreign datagram is "bad magic" before it is "short".
DecodeError check_header(std::span<const std::uint8_t> in, PacketType type, std::size_t size,
                         std::uint16_t version) {
  if (in.size() < kHeaderSize) return DecodeError::kShort;
  const std::uint8_t* p = in.data();
  if (get<std::uint32_t>(p) != kMagic) return DecodeError::kBadMagic;
  if (get<std::uint16_t>(p) != version) return DecodeError::kBadVersion;
  if (get<std::uint8_t>(p) != static_cast<std::uint8_t>(type)) return DecodeError::kBadType;
  if (in.size() < size) return DecodeError::kShort;
  if (in.size() > size) return DecodeError::kLong;
  return DecodeError::kNone;
}

// The reserved header byte is checked after the integrity check (a corrupted byte is
// "checksum mismatch"/"bad MAC"), so a packet whose re-encoding differs is never accepted.
DecodeError check_reserved(std::span<const std::uint8_t> in) {
  return in[7] == 0 ? DecodeError::kNone : DecodeError::kBadValue;
}

DecodeError check_frame(std::span<const std::uint8_t> in, PacketType type, std::size_t size) {
  if (auto e = check_header(in, type, size, kVersion1); e != DecodeError::kNone) return e;
  std::uint32_t stored;
  std::memcpy(&stored, in.data() + size - 4, 4);
  if (crc32(in.first(size - 4)) != stored) return DecodeError::kBadChecksum;
  return check_reserved(in);
}

DecodeError check_frame_v2(std::span<const std::uint8_t> in, PacketType type, std::size_t size,
                           const MacKey& k) {
  if (auto e = check_header(in, type, size, kVersion2); e != DecodeError::kNone) return e;
  if (!k.verify(in.first(size - kTagSize), in.subspan(size - kTagSize, kTagSize))) {
    return DecodeError::kBadMac;
  }
  return check_reserved(in);
}

// The value rules of both versions, in one place: everything the controller consumes must be
// finite (tip_truth_m may be NaN on hardware); a command has a known mode, enable 0 or 1 and a
// finite value; reserved fields are 0.
DecodeError accept_sensor(const SensorPacket& s, SensorPacket& out) {
  for (double g : s.gauges) {
    if (!std::isfinite(g)) return DecodeError::kBadValue;
  }
  if (!std::isfinite(s.applied_torque_n_m)) return DecodeError::kBadValue;
  out = s;
  return DecodeError::kNone;
}

DecodeError accept_command(CommandPacket c, std::uint8_t mode, std::uint8_t enable,
                           bool reserved_zero, CommandPacket& out) {
  if (mode > static_cast<std::uint8_t>(CommandMode::kJointReference) || enable > 1 ||
      !reserved_zero || !std::isfinite(c.value)) {
    return DecodeError::kBadValue;
  }
  c.mode = static_cast<CommandMode>(mode);
  c.enable = enable == 1;
  out = c;
  return DecodeError::kNone;
}

void put_nonce(std::uint8_t*& p, const Nonce& n) {
  std::memcpy(p, n.data(), kNonceSize);
  p += kNonceSize;
}

void put_tag(const MacKey& k, std::uint8_t* begin, std::uint8_t*& p) {
  k.tag({begin, static_cast<std::size_t>(p - begin)},
        std::span<std::uint8_t, kTagSize>(p, kTagSize));
  p += kTagSize;
}

crypto_auth_hmacsha256_state* state_of(std::array<std::uint8_t, 208>& s) {
  return reinterpret_cast<crypto_auth_hmacsha256_state*>(s.data());
}
const crypto_auth_hmacsha256_state* state_of(const std::array<std::uint8_t, 208>& s) {
  return reinterpret_cast<const crypto_auth_hmacsha256_state*>(s.data());
}

void ensure_sodium() {
  static const int rc = sodium_init();
  if (rc < 0) throw std::runtime_error("libsodium could not be initialised (sodium_init failed)");
}

constexpr std::string_view kLabelHostToTarget = "flexid rig v2 host->target";
constexpr std::string_view kLabelTargetToHost = "flexid rig v2 target->host";
constexpr std::string_view kLabelKeyId = "flexid rig v2 key id";

}  // namespace

std::string_view to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kNone:
      return "ok";
    case DecodeError::kShort:
      return "short packet";
    case DecodeError::kLong:
      return "oversized packet";
    case DecodeError::kBadMagic:
      return "not a flexid packet (bad magic)";
    case DecodeError::kBadVersion:
      return "wrong protocol version";
    case DecodeError::kBadType:
      return "unexpected packet type";
    case DecodeError::kBadChecksum:
      return "checksum mismatch";
    case DecodeError::kBadValue:
      return "invalid field value";
    case DecodeError::kBadMac:
      return "authentication failed (wrong key, forged or stale)";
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
  put(p, static_cast<std::uint32_t>(s.sequence));
  put(p, s.target_time_ns);
  put(p, s.encoder_counts);
  for (double g : s.gauges) put(p, g);
  put(p, s.status);
  put(p, static_cast<std::uint32_t>(s.command_sequence));
  put(p, s.applied_torque_n_m);
  put(p, s.tip_truth_m);
  put_crc(out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

std::size_t encode(const CommandPacket& c, std::span<std::uint8_t> out) {
  if (out.size() < kCommandPacketSize) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kCommand);
  put(p, static_cast<std::uint32_t>(c.sequence));
  put(p, static_cast<std::uint32_t>(c.sensor_sequence));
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
  return accept_sensor(s, out);
}

DecodeError decode(std::span<const std::uint8_t> in, CommandPacket& out) {
  if (auto e = check_frame(in, PacketType::kCommand, kCommandPacketSize); e != DecodeError::kNone) {
    return e;
  }
  const std::uint8_t* p = in.data() + kHeaderSize;
  CommandPacket c;
  c.sequence = get<std::uint32_t>(p);
  c.sensor_sequence = get<std::uint32_t>(p);
  const auto mode = get<std::uint8_t>(p);
  const auto enable = get<std::uint8_t>(p);
  const auto reserved = get<std::uint16_t>(p);
  c.value = get<double>(p);
  return accept_command(c, mode, enable, reserved == 0, out);
}

// ---------------------------------------------------------------------------------------------
// Version 2

MacKey::MacKey() = default;
MacKey::MacKey(std::span<const std::uint8_t> key) {
  ensure_sodium();
  crypto_auth_hmacsha256_init(state_of(state_), key.data(), key.size());
  valid_ = true;
}
MacKey::~MacKey() { sodium_memzero(state_.data(), state_.size()); }
MacKey::MacKey(const MacKey& o) : state_(o.state_), valid_(o.valid_) {}
MacKey& MacKey::operator=(const MacKey& o) {
  state_ = o.state_;
  valid_ = o.valid_;
  return *this;
}

void MacKey::hmac(std::span<const std::uint8_t> bytes, std::span<std::uint8_t, 32> out) const {
  // The keyed state (inner and outer pads absorbed) is copied, so the key is hashed only once.
  crypto_auth_hmacsha256_state st = *state_of(state_);
  crypto_auth_hmacsha256_update(&st, bytes.data(), bytes.size());
  crypto_auth_hmacsha256_final(&st, out.data());
  sodium_memzero(&st, sizeof st);
}

void MacKey::tag(std::span<const std::uint8_t> bytes, std::span<std::uint8_t, kTagSize> out) const {
  std::array<std::uint8_t, 32> full;
  hmac(bytes, full);
  std::memcpy(out.data(), full.data(), kTagSize);
}

bool MacKey::verify(std::span<const std::uint8_t> bytes, std::span<const std::uint8_t> tag) const {
  if (!valid_ || tag.size() != kTagSize) return false;
  std::array<std::uint8_t, 32> full;
  hmac(bytes, full);
  return sodium_memcmp(full.data(), tag.data(), kTagSize) == 0;
}

std::array<std::uint8_t, 32> session_key_bytes(const MacKey& key, bool host_to_target,
                                               const Nonce& host, const Nonce& target) {
  const std::string_view label = host_to_target ? kLabelHostToTarget : kLabelTargetToHost;
  std::array<std::uint8_t, 64 + 2 * kNonceSize> msg{};
  std::memcpy(msg.data(), label.data(), label.size());
  std::memcpy(msg.data() + label.size(), host.data(), kNonceSize);
  std::memcpy(msg.data() + label.size() + kNonceSize, target.data(), kNonceSize);
  std::array<std::uint8_t, 32> out;
  key.hmac({msg.data(), label.size() + 2 * kNonceSize}, out);
  sodium_memzero(msg.data(), msg.size());
  return out;
}

SessionKeys derive_session_keys(const MacKey& key, const Nonce& host, const Nonce& target) {
  auto h2t = session_key_bytes(key, true, host, target);
  auto t2h = session_key_bytes(key, false, host, target);
  SessionKeys k{MacKey(h2t), MacKey(t2h)};
  sodium_memzero(h2t.data(), h2t.size());
  sodium_memzero(t2h.data(), t2h.size());
  return k;
}

std::string key_id(const MacKey& key) {
  std::array<std::uint8_t, 32> h;
  key.hmac({reinterpret_cast<const std::uint8_t*>(kLabelKeyId.data()), kLabelKeyId.size()}, h);
  char hex[17];
  for (int i = 0; i < 8; ++i) std::snprintf(hex + 2 * i, 3, "%02x", h[i]);
  return std::string(hex, 16);
}

Nonce random_nonce() {
  ensure_sodium();
  Nonce n;
  randombytes_buf(n.data(), n.size());
  return n;
}

DecodeError peek(std::span<const std::uint8_t> in, std::uint16_t& version, PacketType& type) {
  if (in.size() < kHeaderSize) return DecodeError::kShort;
  const std::uint8_t* p = in.data();
  if (get<std::uint32_t>(p) != kMagic) return DecodeError::kBadMagic;
  version = get<std::uint16_t>(p);
  type = static_cast<PacketType>(get<std::uint8_t>(p));
  return DecodeError::kNone;
}

std::size_t encode(const SensorPacket& s, const MacKey& k, std::span<std::uint8_t> out) {
  if (out.size() < kSensorPacketSizeV2) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kSensor, kVersion2);
  put(p, s.sequence);
  put(p, s.target_time_ns);
  put(p, s.encoder_counts);
  put(p, s.status);
  for (double g : s.gauges) put(p, g);
  put(p, s.command_sequence);
  put(p, s.applied_torque_n_m);
  put(p, s.tip_truth_m);
  put_tag(k, out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

std::size_t encode(const CommandPacket& c, const MacKey& k, std::span<std::uint8_t> out) {
  if (out.size() < kCommandPacketSizeV2) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kCommand, kVersion2);
  put(p, c.sequence);
  put(p, c.sensor_sequence);
  put<std::uint8_t>(p, static_cast<std::uint8_t>(c.mode));
  put<std::uint8_t>(p, c.enable ? 1 : 0);
  put<std::uint16_t>(p, 0);
  put<std::uint32_t>(p, 0);
  put(p, c.value);
  put_tag(k, out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

std::size_t encode(const Hello& h, const MacKey& k, std::span<std::uint8_t> out) {
  if (out.size() < kHelloSize) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kHello, kVersion2);
  put_nonce(p, h.host_nonce);
  put_tag(k, out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

std::size_t encode(const Welcome& w, const MacKey& k, std::span<std::uint8_t> out) {
  if (out.size() < kWelcomeSize) return 0;
  std::uint8_t* p = out.data();
  put_header(p, PacketType::kWelcome, kVersion2);
  put_nonce(p, w.host_nonce);
  put_nonce(p, w.target_nonce);
  put_tag(k, out.data(), p);
  return static_cast<std::size_t>(p - out.data());
}

DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, SensorPacket& out) {
  if (auto e = check_frame_v2(in, PacketType::kSensor, kSensorPacketSizeV2, k);
      e != DecodeError::kNone) {
    return e;
  }
  const std::uint8_t* p = in.data() + kHeaderSize;
  SensorPacket s;
  s.sequence = get<std::uint64_t>(p);
  s.target_time_ns = get<std::uint64_t>(p);
  s.encoder_counts = get<std::int32_t>(p);
  s.status = get<std::uint32_t>(p);
  for (double& g : s.gauges) g = get<double>(p);
  s.command_sequence = get<std::uint64_t>(p);
  s.applied_torque_n_m = get<double>(p);
  s.tip_truth_m = get<double>(p);
  return accept_sensor(s, out);
}

DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, CommandPacket& out) {
  if (auto e = check_frame_v2(in, PacketType::kCommand, kCommandPacketSizeV2, k);
      e != DecodeError::kNone) {
    return e;
  }
  const std::uint8_t* p = in.data() + kHeaderSize;
  CommandPacket c;
  c.sequence = get<std::uint64_t>(p);
  c.sensor_sequence = get<std::uint64_t>(p);
  const auto mode = get<std::uint8_t>(p);
  const auto enable = get<std::uint8_t>(p);
  const auto reserved16 = get<std::uint16_t>(p);
  const auto reserved32 = get<std::uint32_t>(p);
  c.value = get<double>(p);
  return accept_command(c, mode, enable, reserved16 == 0 && reserved32 == 0, out);
}

DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, Hello& out) {
  if (auto e = check_frame_v2(in, PacketType::kHello, kHelloSize, k); e != DecodeError::kNone) {
    return e;
  }
  std::memcpy(out.host_nonce.data(), in.data() + kHeaderSize, kNonceSize);
  return DecodeError::kNone;
}

DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, Welcome& out) {
  if (auto e = check_frame_v2(in, PacketType::kWelcome, kWelcomeSize, k); e != DecodeError::kNone) {
    return e;
  }
  std::memcpy(out.host_nonce.data(), in.data() + kHeaderSize, kNonceSize);
  std::memcpy(out.target_nonce.data(), in.data() + kHeaderSize + kNonceSize, kNonceSize);
  return DecodeError::kNone;
}

bool ReplayWindow::accept(std::uint64_t sequence, DropCounters& counters) {
  if (!started_) {
    started_ = true;
    last_ = sequence;
    seen_ = 1;
    ++counters.accepted;
    return true;
  }
  if (sequence > last_) {
    const std::uint64_t shift = sequence - last_;
    counters.lost += shift - 1;
    seen_ = shift >= kWidth ? 1 : (seen_ << shift) | 1;
    last_ = sequence;
    ++counters.accepted;
    return true;
  }
  const std::uint64_t age = last_ - sequence;
  if (age >= kWidth) {
    ++counters.out_of_order;
    return false;
  }
  const std::uint64_t bit = std::uint64_t{1} << age;
  if (seen_ & bit) {
    ++counters.duplicates;
    return false;
  }
  seen_ |= bit;  // A second copy of this late packet is a replay.
  ++counters.out_of_order;
  return false;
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
    case DecodeError::kNone:
      break;
    case DecodeError::kShort:
    case DecodeError::kLong:
      ++counters.short_packets;
      break;
    case DecodeError::kBadVersion:
      ++counters.wrong_version;
      break;
    case DecodeError::kBadMac:
      ++counters.unauthenticated;
      break;
    default:
      ++counters.corrupt;
      break;
  }
}

}  // namespace flexid::rig::protocol
