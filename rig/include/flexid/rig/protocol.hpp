#pragma once
// The flexid rig UDP protocol (docs/rig-protocol.md): fixed-size little-endian datagrams with a
// CRC-32 trailer. A real-time target (embedded board, Simulink Real-Time model with UDP blocks,
// `flexid rig-emulator`) sends one sensor packet per control period; the host answers each with
// one command packet. Encoding and decoding are pure functions on byte buffers: no allocation,
// no exceptions, every malformed input is a DecodeError value (the fuzz target calls these).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace flexid::rig::protocol {

inline constexpr std::uint32_t kMagic = 0x44495846u;  ///< "FXID" in little-endian byte order.
inline constexpr std::uint16_t kVersion = 1;
inline constexpr int kGaugeCount = 3;

enum class PacketType : std::uint8_t { kSensor = 1, kCommand = 2 };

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

/// Target -> host, once per period. 76 bytes on the wire.
struct SensorPacket {
  std::uint32_t sequence = 0;        ///< Increments by one per period, from 0 after open.
  std::uint64_t target_time_ns = 0;  ///< Target clock at the sample instant.
  std::int32_t encoder_counts = 0;   ///< Raw joint encoder (quadrature counts).
  std::array<double, kGaugeCount> gauges{};  ///< Raw gauge readings (target units, see docs).
  std::uint32_t status = 0;          ///< StatusBit flags.
  std::uint32_t command_sequence = 0;  ///< Sequence of the last command applied.
  double applied_torque_n_m = 0.0;   ///< Torque actually applied over the last period.
  double tip_truth_m = 0.0;          ///< Simulated tip position; NaN on hardware.
};

/// Host -> target, once per sensor packet. 32 bytes on the wire.
struct CommandPacket {
  std::uint32_t sequence = 0;         ///< Increments by one per command.
  std::uint32_t sensor_sequence = 0;  ///< The sensor packet this command answers.
  CommandMode mode = CommandMode::kTorque;
  bool enable = false;                ///< false: torque off (the amplifier is disabled).
  double value = 0.0;
};

inline constexpr std::size_t kHeaderSize = 8;  // magic u32, version u16, type u8, reserved u8
inline constexpr std::size_t kSensorPacketSize = kHeaderSize + 64 + 4;
inline constexpr std::size_t kCommandPacketSize = kHeaderSize + 20 + 4;
inline constexpr std::size_t kMaxPacketSize = kSensorPacketSize;

enum class DecodeError {
  kNone = 0,
  kShort,        ///< Fewer bytes than the packet type needs (or than a header).
  kLong,         ///< More bytes than the packet type has.
  kBadMagic,     ///< Not a flexid packet.
  kBadVersion,   ///< Another protocol version.
  kBadType,      ///< Not the packet type expected on this side.
  kBadChecksum,  ///< CRC-32 mismatch: corrupted in transit.
  kBadValue,     ///< Well-formed but invalid content (unknown mode, non-finite value).
};
std::string_view to_string(DecodeError e);

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, init and final xor 0xFFFFFFFF);
/// crc32("123456789") == 0xCBF43926.
std::uint32_t crc32(std::span<const std::uint8_t> bytes);

/// Writes the packet into out (which must hold at least the packet size); returns bytes used.
std::size_t encode(const SensorPacket& p, std::span<std::uint8_t> out);
std::size_t encode(const CommandPacket& p, std::span<std::uint8_t> out);
/// Decodes one datagram; on error p is left unchanged.
DecodeError decode(std::span<const std::uint8_t> in, SensorPacket& p);
DecodeError decode(std::span<const std::uint8_t> in, CommandPacket& p);

/// Counts of datagrams dropped by a receiver, by reason.
struct DropCounters {
  std::uint64_t received = 0;     ///< Datagrams seen (accepted or not).
  std::uint64_t accepted = 0;
  std::uint64_t short_packets = 0;   ///< kShort or kLong.
  std::uint64_t corrupt = 0;         ///< kBadMagic, kBadChecksum, kBadType, kBadValue.
  std::uint64_t wrong_version = 0;
  std::uint64_t foreign_peer = 0;    ///< From an address other than the connected peer.
  std::uint64_t duplicates = 0;      ///< Sequence equal to the last accepted one.
  std::uint64_t out_of_order = 0;    ///< Sequence older than the last accepted one.
  std::uint64_t lost = 0;            ///< Sequence gaps among accepted packets (never arrived).
  /// Valid and in order but superseded by a newer packet already queued (the receiver fell
  /// behind; the control loop uses the freshest sample).
  std::uint64_t superseded = 0;
  std::uint64_t dropped() const {
    return short_packets + corrupt + wrong_version + foreign_peer + duplicates + out_of_order +
           superseded;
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

/// Books a decode error into the counters.
void count_decode_error(DecodeError e, DropCounters& counters);

}  // namespace flexid::rig::protocol
