#pragma once
// The flexid rig UDP protocol (docs/rig-protocol.md): fixed-size little-endian datagrams. A
// real-time target (embedded board, Simulink Real-Time model with UDP blocks, `flexid
// rig-emulator`) sends one sensor packet per control period; the host answers each with one
// command packet.
//
// Version 2 (the default) authenticates every datagram: a handshake (host and target nonces)
// under a pre-shared 32-byte key, then per-direction session keys and a 16-byte truncated
// HMAC-SHA-256 tag on every packet (libsodium), with a 64-packet anti-replay window. Version 1
// (CRC-32 only, anybody on the network can drive the arm) remains for `--insecure` only.
//
// Encoding and decoding are pure functions on byte buffers: no allocation, no exceptions, every
// malformed or unauthenticated input is a DecodeError value (the fuzz target calls these).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace flexid::rig::protocol {

inline constexpr std::uint32_t kMagic = 0x44495846u;  ///< "FXID" in little-endian byte order.
inline constexpr std::uint16_t kVersion1 = 1;         ///< CRC-32 only: `--insecure`.
inline constexpr std::uint16_t kVersion2 = 2;         ///< Authenticated (HMAC-SHA-256/128).
inline constexpr int kGaugeCount = 3;

enum class PacketType : std::uint8_t {
  kSensor = 1,   ///< target -> host, every period.
  kCommand = 2,  ///< host -> target, one per sensor packet.
  kHello = 3,    ///< v2 host -> target: opens a session (host nonce).
  kWelcome = 4,  ///< v2 target -> host: accepts it (host and target nonces).
};

/// The v2 pre-shared key (`flexid rig keygen`), nonces and tags.
inline constexpr std::size_t kKeySize = 32;
inline constexpr std::size_t kNonceSize = 16;
inline constexpr std::size_t kTagSize = 16;
using Key = std::array<std::uint8_t, kKeySize>;
using Nonce = std::array<std::uint8_t, kNonceSize>;
/// "No command applied yet" in SensorPacket::command_sequence (v2).
inline constexpr std::uint64_t kNoCommand = ~std::uint64_t{0};

/// Status bits of a sensor packet (what the target reports about itself).
enum StatusBit : std::uint32_t {
  kStatusArmed = 1u << 0,            ///< The target accepted an enable command.
  kStatusTorqueOn = 1u << 1,         ///< The amplifier is driving (armed and not tripped).
  kStatusWatchdogTripped = 1u << 2,  ///< No valid command within the target's watchdog time.
  kStatusSaturated = 1u << 3,        ///< The applied torque hit the amplifier limit.
  kStatusFault = 1u << 4,            ///< Any other target-side fault (latched until disarm).
  kStatusSimulated = 1u << 5,        ///< tip_truth_m carries simulation truth.
};

enum class CommandMode : std::uint8_t {
  kTorque = 0,          ///< value is the motor torque [N m].
  kJointReference = 1,  ///< value is the joint-angle reference [rad] for the target's servo.
};

/// Target -> host, once per period. 76 bytes on the wire (v1), 96 (v2).
struct SensorPacket {
  std::uint64_t sequence = 0;                ///< Increments by one per period, from 0 per session.
  std::uint64_t target_time_ns = 0;          ///< Target clock at the sample instant.
  std::int32_t encoder_counts = 0;           ///< Raw joint encoder (quadrature counts).
  std::array<double, kGaugeCount> gauges{};  ///< Raw gauge readings (target units, see docs).
  std::uint32_t status = 0;                  ///< StatusBit flags.
  /// Sequence of the last command applied (v2: kNoCommand before the first; v1: 0).
  std::uint64_t command_sequence = 0;
  double applied_torque_n_m = 0.0;  ///< Torque actually applied over the last period.
  double tip_truth_m = 0.0;         ///< Simulated tip position; NaN on hardware.
};

/// Host -> target, once per sensor packet. 32 bytes on the wire (v1), 56 (v2).
struct CommandPacket {
  std::uint64_t sequence = 0;         ///< Increments by one per command, from 0 per session.
  std::uint64_t sensor_sequence = 0;  ///< The sensor packet this command answers.
  CommandMode mode = CommandMode::kTorque;
  bool enable = false;  ///< false: torque off (the amplifier is disabled).
  double value = 0.0;
};

/// v2 handshake, host -> target: a fresh random nonce, tagged with the pre-shared key.
struct Hello {
  Nonce host_nonce{};
};
/// v2 handshake, target -> host: the host's nonce echoed and the target's fresh one, tagged
/// with the pre-shared key. Both sides then derive the session keys from the two nonces.
struct Welcome {
  Nonce host_nonce{};
  Nonce target_nonce{};
};

inline constexpr std::size_t kHeaderSize = 8;  // magic u32, version u16, type u8, reserved u8
inline constexpr std::size_t kSensorPacketSize = kHeaderSize + 64 + 4;   ///< v1
inline constexpr std::size_t kCommandPacketSize = kHeaderSize + 20 + 4;  ///< v1
inline constexpr std::size_t kSensorPacketSizeV2 = kHeaderSize + 72 + kTagSize;
inline constexpr std::size_t kCommandPacketSizeV2 = kHeaderSize + 32 + kTagSize;
inline constexpr std::size_t kHelloSize = kHeaderSize + kNonceSize + kTagSize;
inline constexpr std::size_t kWelcomeSize = kHeaderSize + 2 * kNonceSize + kTagSize;
inline constexpr std::size_t kMaxPacketSize = kSensorPacketSizeV2;

enum class DecodeError {
  kNone = 0,
  kShort,        ///< Fewer bytes than the packet type needs (or than a header).
  kLong,         ///< More bytes than the packet type has.
  kBadMagic,     ///< Not a flexid packet.
  kBadVersion,   ///< Another protocol version.
  kBadType,      ///< Not the packet type expected on this side.
  kBadChecksum,  ///< CRC-32 mismatch: corrupted in transit.
  kBadValue,     ///< Well-formed but invalid content (unknown mode, non-finite, reserved != 0).
  kBadMac,       ///< v2: the tag does not verify (wrong key, forged, corrupted or stale session).
};
std::string_view to_string(DecodeError e);

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, init and final xor 0xFFFFFFFF);
/// crc32("123456789") == 0xCBF43926.
std::uint32_t crc32(std::span<const std::uint8_t> bytes);

/// HMAC-SHA-256 under one key, keyed once (the inner and outer pad states are precomputed), so
/// tagging a packet costs three SHA-256 blocks and never allocates. It holds key material: the
/// state is wiped on destruction.
class MacKey {
 public:
  MacKey();
  explicit MacKey(std::span<const std::uint8_t> key);
  ~MacKey();
  MacKey(const MacKey& o);
  MacKey& operator=(const MacKey& o);
  bool valid() const { return valid_; }
  /// The full 32-byte HMAC-SHA-256 of bytes.
  void hmac(std::span<const std::uint8_t> bytes, std::span<std::uint8_t, 32> out) const;
  /// The wire tag: the first kTagSize bytes of the HMAC.
  void tag(std::span<const std::uint8_t> bytes, std::span<std::uint8_t, kTagSize> out) const;
  /// Constant-time comparison of tag(bytes) with the given tag.
  bool verify(std::span<const std::uint8_t> bytes, std::span<const std::uint8_t> tag) const;

 private:
  alignas(16) std::array<std::uint8_t, 208> state_{};  // crypto_auth_hmacsha256_state
  bool valid_ = false;
};

/// Per-direction session keys (docs/rig-protocol.md, "Session keys"):
/// K_dir = HMAC-SHA-256(key, label_dir || host_nonce || target_nonce), label "flexid rig v2
/// host->target" or "flexid rig v2 target->host" (ASCII, no terminator).
struct SessionKeys {
  MacKey host_to_target;
  MacKey target_to_host;
};
SessionKeys derive_session_keys(const MacKey& key, const Nonce& host, const Nonce& target);
/// The raw session key bytes (test vectors; nothing else needs them).
std::array<std::uint8_t, 32> session_key_bytes(const MacKey& key, bool host_to_target,
                                               const Nonce& host, const Nonce& target);
/// 16 hex digits identifying a key without revealing it: the first 8 bytes of
/// HMAC-SHA-256(key, "flexid rig v2 key id"). Logged so both ends can be compared.
std::string key_id(const MacKey& key);
/// Fills a nonce from the operating system's CSPRNG (libsodium randombytes).
Nonce random_nonce();

/// Version and type of a datagram without checking anything else (receivers dispatch on it).
/// kShort when fewer than kHeaderSize bytes, kBadMagic when not a flexid packet.
DecodeError peek(std::span<const std::uint8_t> in, std::uint16_t& version, PacketType& type);

/// Version 1 (CRC-32): writes the packet into out (which must hold at least the packet size);
/// returns bytes used. Sequences are truncated to 32 bits.
std::size_t encode(const SensorPacket& p, std::span<std::uint8_t> out);
std::size_t encode(const CommandPacket& p, std::span<std::uint8_t> out);
/// Version 1: decodes one datagram; on error p is left unchanged.
DecodeError decode(std::span<const std::uint8_t> in, SensorPacket& p);
DecodeError decode(std::span<const std::uint8_t> in, CommandPacket& p);

/// Version 2: sensor and command packets tagged with the direction's session key, handshake
/// packets with the pre-shared key. Return bytes used (0 when out is too small).
std::size_t encode(const SensorPacket& p, const MacKey& k, std::span<std::uint8_t> out);
std::size_t encode(const CommandPacket& p, const MacKey& k, std::span<std::uint8_t> out);
std::size_t encode(const Hello& p, const MacKey& k, std::span<std::uint8_t> out);
std::size_t encode(const Welcome& p, const MacKey& k, std::span<std::uint8_t> out);
/// Version 2: checks framing, then the tag, then the values; on error p is left unchanged.
DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, SensorPacket& p);
DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, CommandPacket& p);
DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, Hello& p);
DecodeError decode(std::span<const std::uint8_t> in, const MacKey& k, Welcome& p);

/// Counts of datagrams dropped by a receiver, by reason.
struct DropCounters {
  std::uint64_t received = 0;  ///< Datagrams seen (accepted or not).
  std::uint64_t accepted = 0;
  std::uint64_t short_packets = 0;  ///< kShort or kLong (a zero-length datagram is short).
  std::uint64_t corrupt = 0;        ///< kBadMagic, kBadChecksum, kBadType, kBadValue.
  std::uint64_t wrong_version = 0;
  std::uint64_t foreign_peer = 0;     ///< From an address other than the session's peer.
  std::uint64_t unauthenticated = 0;  ///< v2: tag does not verify (kBadMac).
  /// v2: handshake packets not taken (retransmissions, a hello refused because another host
  /// holds the session, a welcome for a nonce this host did not send).
  std::uint64_t handshake = 0;
  std::uint64_t no_session = 0;  ///< v2 target: a command before any handshake.
  std::uint64_t duplicates = 0;  ///< Sequence already accepted (a replay, in v2).
  /// Sequence older than the newest accepted one (late, or beyond the replay window).
  std::uint64_t out_of_order = 0;
  std::uint64_t lost = 0;  ///< Sequence gaps among accepted packets (never arrived).
  /// Valid and in order but superseded by a newer packet already queued (the receiver fell
  /// behind; the control loop uses the freshest sample).
  std::uint64_t superseded = 0;
  std::uint64_t dropped() const {
    return short_packets + corrupt + wrong_version + foreign_peer + unauthenticated + handshake +
           no_session + duplicates + out_of_order + superseded;
  }
};

/// Sequence filter for one direction: accepts strictly increasing sequence numbers (with 32-bit
/// wrap-around, serial-number arithmetic), counts duplicates, reordering and gaps.
class SequenceFilter {
 public:
  /// Returns true when sequence is newer than everything accepted so far.
  bool accept(std::uint32_t sequence, DropCounters& counters);
  void reset() { started_ = false; }
  bool started() const { return started_; }
  std::uint32_t last() const { return last_; }

 private:
  bool started_ = false;
  std::uint32_t last_ = 0;
};

/// v2 anti-replay: a 64-packet sliding window over 64-bit sequences (as in IPsec/DTLS). Only a
/// sequence newer than every accepted one is accepted (the control loop wants the freshest
/// sample); one inside the window that was never seen is late (out of order), one seen before
/// is a duplicate (replay), one older than the window is out of order. Sequences start at 0 per
/// session and never wrap (2^64 periods).
class ReplayWindow {
 public:
  static constexpr int kWidth = 64;
  bool accept(std::uint64_t sequence, DropCounters& counters);
  void reset() {
    started_ = false;
    seen_ = 0;
  }
  bool started() const { return started_; }
  std::uint64_t last() const { return last_; }

 private:
  bool started_ = false;
  std::uint64_t last_ = 0;
  std::uint64_t seen_ = 0;  // bit k: last_ - k was seen.
};

/// Books a decode error into the counters.
void count_decode_error(DecodeError e, DropCounters& counters);

}  // namespace flexid::rig::protocol
