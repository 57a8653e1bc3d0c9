#pragma once
// `sim` backend: the simulated rig in-process (EmulatedRig), paced in real time with absolute
// CLOCK_MONOTONIC deadlines, or as fast as possible.
#include <cstdint>
#include <ctime>

#include "flexid/rig/backend.hpp"
#include "flexid/rig/emulated_rig.hpp"

namespace flexid::rig {

struct SimBackendOptions {
  EmulatedRigOptions rig;
  bool realtime = true;
};

class SimBackend final : public Backend {
 public:
  explicit SimBackend(const SimBackendOptions& o = {});
  std::string describe() const override { return realtime_ ? "sim" : "sim:fast"; }
  bool paced() const override { return realtime_; }
  double period_s() const override { return rig_.period_s(); }
  void open() override;
  void close() override { open_ = false; }
  BackendCounters counters() const override { return counters_; }
  const EmulatedRig& rig() const { return rig_; }

 protected:
  ReadStatus read_raw(RawSample& out, double timeout_s) override;
  void write_raw(const Command& c) override;
  /// The paced schedule restarts at arm: the host time spent between calibration and the first
  /// tick (log files, threads, mlockall, a live-view server) is not the device's, and would
  /// otherwise make the first samples late by all of it.
  void on_arm() override { rebase_ = true; }

 private:
  EmulatedRig rig_;
  bool realtime_;
  bool open_ = false;
  bool started_ = false;
  bool rebase_ = false;
  std::uint64_t sequence_ = 0;
  std::uint32_t command_sequence_ = 0;
  timespec next_{};
  BackendCounters counters_;
};

}  // namespace flexid::rig
