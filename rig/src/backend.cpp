#include "flexid/rig/backend.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

namespace flexid::rig {

const char* to_string(FaultCode c) {
  switch (c) {
    case FaultCode::kNone:
      return "none";
    case FaultCode::kNotOpen:
      return "not open";
    case FaultCode::kNotArmed:
      return "not armed";
    case FaultCode::kBumpViolation:
      return "bump violation";
    case FaultCode::kDeviceFault:
      return "device fault";
    case FaultCode::kIo:
      return "io error";
    case FaultCode::kSimulation:
      return "simulation fault";
  }
  return "unknown";
}

const char* to_string(EventKind k) {
  switch (k) {
    case EventKind::kShort:
      return "short";
    case EventKind::kLong:
      return "long";
    case EventKind::kCorrupt:
      return "corrupt";
    case EventKind::kWrongVersion:
      return "wrong_version";
    case EventKind::kForeignPeer:
      return "foreign_peer";
    case EventKind::kUnauthenticated:
      return "unauthenticated";
    case EventKind::kHandshake:
      return "handshake";
    case EventKind::kDuplicate:
      return "duplicate";
    case EventKind::kOutOfOrder:
      return "out_of_order";
    case EventKind::kSuperseded:
      return "superseded";
    case EventKind::kTimeAnomaly:
      return "time_anomaly";
    case EventKind::kCommandEcho:
      return "command_echo";
  }
  return "unknown";
}

void Backend::latch_fault(FaultCode code, const char* message) {
  if (fault_) return;
  fault_.code = code;
  std::snprintf(fault_.message, sizeof fault_.message, "%s", message);
}

SensorSample Backend::convert(const RawSample& raw) const {
  SensorSample s;
  s.raw = raw;
  s.sequence = raw.sequence;
  s.time_s = raw.device_time_s - arm_time_s_;
  s.joint_angle_rad = static_cast<double>(raw.encoder_counts - calibration_.encoder_zero_counts) *
                      (2.0 * std::numbers::pi / scaling_.encoder_counts_per_rev);
  for (int g = 0; g < kGaugeCount; ++g) {
    s.curvature_per_m[g] =
        (raw.gauges[g] - calibration_.gauge_offsets[g]) / scaling_.gauge_gain_per_curvature[g];
  }
  s.applied_torque_n_m = raw.applied_torque_n_m;
  s.tip_truth_m = raw.tip_truth_m;
  s.status = raw.status;
  return s;
}

Calibration Backend::calibrate(int samples) {
  if (samples < 1) throw std::invalid_argument("calibrate: samples must be >= 1");
  if (armed_) throw std::logic_error("calibrate: disarm first (calibration needs torque off)");
  double counts = 0.0;
  std::array<double, kGaugeCount> gauges{};
  RawSample raw;
  int got = 0, timeouts = 0;
  while (got < samples) {
    const double timeout = 5.0 * period_s() + 0.05;
    const ReadStatus st = read_raw(raw, timeout);
    if (st == ReadStatus::kTimeout) {
      if (++timeouts > 20) {
        throw std::runtime_error(describe() + ": calibration got " + std::to_string(got) + " of " +
                                 std::to_string(samples) + " samples (device not sending)");
      }
      continue;
    }
    if (st == ReadStatus::kEnd) break;
    if (st == ReadStatus::kFault) {
      throw std::runtime_error(describe() + ": fault during calibration: " + fault_.message);
    }
    write_raw(Command{CommandMode::kTorque, 0.0, false});
    counts += raw.encoder_counts;
    for (int g = 0; g < kGaugeCount; ++g) gauges[g] += raw.gauges[g];
    ++got;
  }
  if (got == 0) throw std::runtime_error(describe() + ": no samples for calibration");
  calibration_.encoder_zero_counts = static_cast<std::int32_t>(std::lround(counts / got));
  for (int g = 0; g < kGaugeCount; ++g) calibration_.gauge_offsets[g] = gauges[g] / got;
  calibration_.samples = got;
  return calibration_;
}

void Backend::arm() {
  if (fault_) {
    throw std::runtime_error(describe() + ": cannot arm with a latched fault (" +
                             std::string(fault_.message) + "); clear it first");
  }
  armed_ = true;
  first_command_ = true;
  have_last_ = false;
  arm_time_s_ = 0.0;
  on_arm();
}

ReadStatus Backend::read(SensorSample& out, double timeout_s) {
  RawSample raw;
  const ReadStatus st = read_raw(raw, timeout_s);
  if (st != ReadStatus::kOk) return st;
  if (armed_ && !have_last_) arm_time_s_ = raw.device_time_s;
  out = convert(raw);
  if (armed_ && (raw.status & (protocol::kStatusWatchdogTripped | protocol::kStatusFault))) {
    latch_fault(FaultCode::kDeviceFault, (raw.status & protocol::kStatusWatchdogTripped)
                                             ? "device reports its watchdog tripped (torque off)"
                                             : "device reports a fault (torque off)");
  }
  last_ = out;
  have_last_ = true;
  return fault_ ? ReadStatus::kFault : ReadStatus::kOk;
}

void Backend::write(const Command& c) {
  if (!armed_ || fault_) {
    write_raw(Command{CommandMode::kTorque, 0.0, false});
    if (!armed_ && c.enable) latch_fault(FaultCode::kNotArmed, "command with enable before arm()");
    return;
  }
  if (first_command_ && c.enable) {
    first_command_ = false;
    bool ok = true;
    char msg[160];
    if (c.mode == CommandMode::kTorque) {
      ok = std::abs(c.value) <= bumpless_.torque_tolerance_n_m;
      std::snprintf(msg, sizeof msg,
                    "first torque after arm %.4g N m, the amplifier was off (tolerance %.3g)",
                    c.value, bumpless_.torque_tolerance_n_m);
    } else {
      const double angle = have_last_ ? last_.joint_angle_rad : 0.0;
      ok = have_last_ && std::abs(c.value - angle) <= bumpless_.angle_tolerance_rad;
      std::snprintf(msg, sizeof msg,
                    "first joint reference after arm %.5g rad, measured angle %.5g rad "
                    "(tolerance %.3g)",
                    c.value, angle, bumpless_.angle_tolerance_rad);
    }
    if (!ok) {
      latch_fault(FaultCode::kBumpViolation, msg);
      write_raw(Command{CommandMode::kTorque, 0.0, false});
      return;
    }
  }
  write_raw(c);
}

void Backend::disarm() {
  write_raw(Command{CommandMode::kTorque, 0.0, false});
  armed_ = false;
  first_command_ = false;
}

HostPort parse_host_port(const std::string& text, const std::string& what, bool allow_zero_port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    throw std::invalid_argument(what + " '" + text + "': expected HOST:PORT");
  }
  HostPort h;
  h.host = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  // Digits only: stoi would take "+5", " 5" and wrap nothing, but 99999 must not become 34463.
  const bool digits = !port.empty() && port.size() <= 5 &&
                      port.find_first_not_of("0123456789") == std::string::npos;
  const int value = digits ? std::stoi(port) : -1;
  if (!digits || value > 65535 || value < (allow_zero_port ? 0 : 1)) {
    throw std::invalid_argument(what + " '" + text + "': port '" + port + "' is not a number in " +
                                (allow_zero_port ? "0..65535 (0: any free port)" : "1..65535"));
  }
  h.port = value;
  return h;
}

BackendSpec parse_backend_spec(const std::string& spec) {
  BackendSpec b;
  auto bad = [&](const std::string& why) {
    return std::invalid_argument("--backend '" + spec + "': " + why +
                                 " (expected sim, sim:fast, udp://HOST:PORT or replay:LOG)");
  };
  if (spec == "sim" || spec == "sim:realtime") return b;
  if (spec == "sim:fast") {
    b.realtime = false;
    return b;
  }
  if (spec.rfind("udp://", 0) == 0) {
    b.kind = BackendSpec::Kind::kUdp;
    const std::string rest = spec.substr(6);
    try {
      const HostPort h = parse_host_port(rest, "udp://", false);
      b.host = h.host;
      b.port = h.port;
    } catch (const std::invalid_argument& e) {
      throw bad(std::string(e.what()).substr(7));
    }
    return b;
  }
  if (spec.rfind("replay:", 0) == 0) {
    b.kind = BackendSpec::Kind::kReplay;
    b.path = spec.substr(7);
    if (b.path.empty()) throw bad("missing log path");
    return b;
  }
  throw bad("unknown backend");
}

}  // namespace flexid::rig
