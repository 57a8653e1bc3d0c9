#pragma once
// `replay:LOG` backend: feeds a recorded log's sensor columns (joint_angle_rad, gauge1..3_per_m,
// torque_Nm, tip_m) to the loop, sample by sample, for dry runs and regression checks. The
// calibration is the identity (the log holds calibrated values), so a controller sees exactly
// the numbers it saw when the log was recorded: replaying a sim run reproduces its commands bit
// for bit. Commands are recorded (commands()) but drive nothing. read() returns kEnd after the
// last row. Paced in real time or as fast as possible.
#include <Eigen/Dense>
#include <cstdint>
#include <vector>

#include "flexid/datasets/log_import.hpp"
#include "flexid/rig/backend.hpp"

namespace flexid::rig {

struct ReplayBackendOptions {
  std::string path;
  bool realtime = false;
  /// How to read the log: a flexid log, or another tool's file with its columns mapped to the
  /// roles above (datasets/log_import.hpp: column_map, sample_period_s, ...).
  datasets::LogImportOptions log_import;
};

class ReplayBackend final : public Backend {
 public:
  explicit ReplayBackend(const ReplayBackendOptions& o);
  std::string describe() const override { return "replay:" + options_.path; }
  bool paced() const override { return false; }
  double period_s() const override { return period_s_; }
  void open() override;
  void close() override {}
  BackendCounters counters() const override { return counters_; }
  /// Commands written while armed, in order (reserved at open: no allocation per tick).
  const std::vector<Command>& commands() const { return commands_; }

 protected:
  ReadStatus read_raw(RawSample& out, double timeout_s) override;
  void write_raw(const Command& c) override;
  void on_arm() override { next_ = 0; }

 private:
  ReplayBackendOptions options_;
  double period_s_ = 1e-3;
  Eigen::MatrixXd data_;  // rows: time, angle, g1, g2, g3, torque, tip
  Eigen::Index next_ = 0;
  std::vector<Command> commands_;
  BackendCounters counters_;
  std::int64_t next_deadline_ = 0;
};

}  // namespace flexid::rig
