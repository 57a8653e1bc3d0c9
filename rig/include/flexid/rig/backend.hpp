#pragma once
// The one interface every rig backend implements (sim, udp://HOST:PORT, replay:LOG), modelled on
// what QUARC / ros2_control hardware interfaces do: the device owns the clock (read() blocks
// until the device's next sample), outputs go to a safe state on any fault, faults latch.
//
// Life cycle: open -> calibrate -> arm -> { read, write } once per tick -> disarm -> close.
// read() and write() are called from the real-time loop: implementations must not allocate,
// lock or print in them.
#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <string>

#include "flexid/rig/protocol.hpp"
#include "flexid/rig/ring_buffer.hpp"

namespace flexid::rig {

using protocol::CommandMode;
inline constexpr int kGaugeCount = protocol::kGaugeCount;

/// Raw readings as the device delivers them.
struct RawSample {
  std::uint64_t sequence = 0;
  double device_time_s = 0.0;  ///< Device clock at the sample instant.
  std::int32_t encoder_counts = 0;
  std::array<double, kGaugeCount> gauges{};  ///< Raw bridge readings (device units).
  std::uint32_t status = 0;                  ///< protocol::StatusBit flags.
  double applied_torque_n_m = 0.0;           ///< As reported by the device (last period).
  double tip_truth_m = std::numeric_limits<double>::quiet_NaN();
  /// Host CLOCK_REALTIME [ns] when the sample became available (kernel receive time for udp,
  /// the scheduled instant for sim): the loop's latency is measured from here.
  std::int64_t host_receive_ns = 0;
};

/// How raw readings become physical ones. calibrate() measures the offsets.
struct SensorScaling {
  double encoder_counts_per_rev = 8000.0;  ///< 2000-line encoder, quadrature (seed sec. 2.2).
  /// Bridge reading per unit curvature, gauge by gauge: curvature = (raw - offset) / gain.
  std::array<double, kGaugeCount> gauge_gain_per_curvature{1.0, 1.0, 1.0};
};

struct Calibration {
  std::int32_t encoder_zero_counts = 0;
  std::array<double, kGaugeCount> gauge_offsets{};
  int samples = 0;  ///< Samples averaged.
};

/// Calibrated sample handed to safety, controller and log.
struct SensorSample {
  std::uint64_t sequence = 0;
  double time_s = 0.0;  ///< Device time since arm.
  double joint_angle_rad = 0.0;
  std::array<double, kGaugeCount> curvature_per_m{};
  double applied_torque_n_m = 0.0;
  double tip_truth_m = std::numeric_limits<double>::quiet_NaN();
  std::uint32_t status = 0;
  RawSample raw;
};

struct Command {
  CommandMode mode = CommandMode::kTorque;
  double value = 0.0;
  bool enable = false;
};

enum class ReadStatus {
  kOk,       ///< A fresh sample.
  kTimeout,  ///< No fresh sample within the timeout.
  kEnd,      ///< The source is exhausted (replay).
  kFault,    ///< The backend is faulted; see fault().
};

/// Backend faults latch until clear_fault() (and a re-arm).
enum class FaultCode {
  kNone,
  kNotOpen,
  kNotArmed,
  kBumpViolation,  ///< First command after arm did not match the current state.
  kDeviceFault,    ///< The device reported a fault or watchdog trip.
  kIo,             ///< Socket / file error.
  kSimulation,     ///< The simulated rig left its model's validity.
};
struct Fault {
  FaultCode code = FaultCode::kNone;
  char message[160] = {};  ///< Fixed buffer: set from the loop without allocating.
  explicit operator bool() const { return code != FaultCode::kNone; }
};
const char* to_string(FaultCode c);

/// Why a datagram or a sample was not used (the events file of a rig log,
/// docs/log-format.md "Events").
enum class EventKind : std::uint8_t {
  kShort,            ///< Shorter than its packet type (a zero-length datagram too).
  kLong,             ///< Longer than its packet type.
  kCorrupt,          ///< Bad magic, type, CRC or field value.
  kWrongVersion,     ///< Another protocol version (v1 on a v2 link, or the reverse).
  kForeignPeer,      ///< From an address other than the target's.
  kUnauthenticated,  ///< v2 tag does not verify: wrong key, forged, or a stale session.
  kHandshake,        ///< A handshake packet outside the handshake (retransmitted welcome).
  kDuplicate,        ///< A sequence already accepted (replay).
  kOutOfOrder,       ///< Older than the newest accepted sequence.
  kSuperseded,       ///< Valid, but a newer sample was already queued.
  kTimeAnomaly,      ///< Accepted by the transport, rejected by the loop: time not increasing.
  kCommandEcho,      ///< The target reports applying a command this host never sent.
};
const char* to_string(EventKind k);

/// One dropped datagram or rejected sample. Fixed size: recorded from the real-time loop.
struct TransportEvent {
  std::int64_t host_time_ns = 0;  ///< CLOCK_REALTIME at reception.
  EventKind kind = EventKind::kCorrupt;
  std::uint32_t bytes = 0;      ///< Datagram length.
  std::uint32_t peer_ipv4 = 0;  ///< Source address, host byte order (0: not a datagram).
  std::uint16_t peer_port = 0;
  std::uint64_t sequence = 0;  ///< When known (authenticated packets and samples).
  double value = 0.0;          ///< kTimeAnomaly: the sample's device time [s].
};
using EventRing = SpscRing<TransportEvent>;

/// What the backend counted about its transport (udp: per drop reason).
struct BackendCounters {
  protocol::DropCounters sensor;  ///< Incoming sensor data.
  std::uint64_t commands_sent = 0;
  std::uint64_t timeouts = 0;
};

struct BumplessOptions {
  /// Torque mode: |first torque - torque applied before arm (zero: amplifier off)| must not exceed
  /// this.
  double torque_tolerance_n_m = 0.05;
  /// Joint-reference mode: |first reference - measured angle| must not exceed this.
  double angle_tolerance_rad = 1e-3;
};

class Backend {
 public:
  virtual ~Backend() = default;
  /// "sim", "udp://127.0.0.1:5005", "replay:run.csv": what the log's metadata records.
  virtual std::string describe() const = 0;
  /// The device's sample period [s] (the loop period).
  virtual double period_s() const = 0;
  /// Whether read() is paced by a clock (a device, or sim in real time): the loop then checks
  /// the platform's wake-up latency first. false for sim:fast and replay.
  virtual bool paced() const { return true; }
  /// Link facts for the log's metadata (protocol, key id, local address), rig_link_* keys.
  virtual void describe_link(std::map<std::string, std::string>& /*extra*/) const {}

  /// Connects / starts the device. Throws std::runtime_error with the reason on failure.
  virtual void open() = 0;
  /// Averages `samples` readings with torque off: encoder zero (rounded mean counts) and gauge
  /// offsets. The arm must be at rest. Throws std::runtime_error when the device does not
  /// deliver the samples.
  Calibration calibrate(int samples = 200);
  /// Enables the amplifier. The next write() is the first command and must be bumpless.
  void arm();
  /// Blocks until the next device sample or timeout_s. Real-time safe.
  ReadStatus read(SensorSample& out, double timeout_s);
  /// Sends one command. Real-time safe. The first command after arm() is checked against the
  /// last sample (BumplessOptions); a violation latches kBumpViolation and sends torque off.
  void write(const Command& c);
  /// Torque off (sends enable=false) and leaves the armed state.
  void disarm();
  virtual void close() = 0;

  const Fault& fault() const { return fault_; }
  void clear_fault() { fault_ = {}; }
  bool armed() const { return armed_; }
  const Calibration& calibration() const { return calibration_; }
  void set_calibration(const Calibration& c) { calibration_ = c; }
  SensorScaling& scaling() { return scaling_; }
  const SensorScaling& scaling() const { return scaling_; }
  BumplessOptions& bumpless() { return bumpless_; }
  virtual BackendCounters counters() const { return {}; }
  /// Sample converted with the current calibration.
  SensorSample convert(const RawSample& raw) const;
  /// Where drop events go (owned by the caller, drained by another thread; null: counted only).
  void set_event_ring(EventRing* ring) { events_ = ring; }
  /// Records an event from the real-time path: no allocation, never blocks.
  void record_event(const TransportEvent& e) {
    if (events_ == nullptr || !events_->push(e)) ++events_overflowed_;
  }
  /// Events that did not fit the ring (or had no ring): counted, not recorded.
  std::uint64_t events_overflowed() const { return events_overflowed_; }

 protected:
  /// Device primitives. read_raw blocks until a fresh sample or timeout.
  virtual ReadStatus read_raw(RawSample& out, double timeout_s) = 0;
  virtual void write_raw(const Command& c) = 0;
  /// Called by arm() (replay rewinds to the first row).
  virtual void on_arm() {}
  /// Latches a fault (first one wins) from real-time code.
  void latch_fault(FaultCode code, const char* message);

 private:
  Fault fault_;
  Calibration calibration_;
  SensorScaling scaling_;
  BumplessOptions bumpless_;
  bool armed_ = false;
  bool first_command_ = false;
  double arm_time_s_ = 0.0;
  bool have_last_ = false;
  SensorSample last_;
  EventRing* events_ = nullptr;
  std::uint64_t events_overflowed_ = 0;
};

/// Parses a --backend spec: "sim", "sim:fast" (as fast as possible), "udp://HOST:PORT",
/// "replay:LOG". Throws std::invalid_argument naming the spec and the accepted forms.
struct BackendSpec {
  enum class Kind { kSim, kUdp, kReplay } kind = Kind::kSim;
  bool realtime = true;  ///< sim only.
  std::string host;
  int port = 0;
  std::string path;
};
BackendSpec parse_backend_spec(const std::string& spec);

/// "HOST:PORT" with PORT digits only in 1..65535 (0 too when allowed: any free port). Throws
/// std::invalid_argument naming `what`, the text and the accepted range.
struct HostPort {
  std::string host;
  int port = 0;
};
HostPort parse_host_port(const std::string& text, const std::string& what, bool allow_zero_port);

}  // namespace flexid::rig
