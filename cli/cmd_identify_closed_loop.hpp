#pragma once
// flexid identify closed-loop LOG: the open-loop plant torque -> outputs of a log recorded under
// the joint PD loop, by the indirect method (n4sid of the loop, the recorded gains undone) and
// the direct method (ARMAX or n4sid on the logged torque), with the comparison of their modes
// (ident/closed_loop.hpp). cmd_identify.cpp parses the options it shares with n4sid and hands
// over here; this file owns the closed-loop-only options and the run.
#include <CLI/CLI.hpp>
#include <limits>
#include <string>
#include <vector>

#include "log_options.hpp"

namespace flexid::cli {

struct ClosedLoopArgs {
  std::string reference = "joint_ref_rad";
  double kp = std::numeric_limits<double>::quiet_NaN();  ///< NaN: the log's recorded gains.
  double kv = std::numeric_limits<double>::quiet_NaN();
  double velocity_filter_hz = std::numeric_limits<double>::quiet_NaN();
  std::string direct = "armax";
  int direct_order = 0;
  std::string direct_output;  ///< Empty: the first output that is not the joint angle.
  double agreement_percent = 2.0;
  double min_coherence = 0.5;
  double max_mode_hz = 0.0;
  std::string band_hz;  ///< --band-hz F0:F1, or empty.
};

/// Registers the closed-loop-only options on `identify`.
void add_closed_loop_options(CLI::App* cmd, ClosedLoopArgs& a);
/// Their names, for refusing them with the other methods.
const std::vector<std::string>& closed_loop_option_names();

/// What closed-loop takes from identify's shared options.
struct ClosedLoopRun {
  std::string log;
  LogOptions log_options;
  std::string torque;   ///< --input (default torque_Nm).
  std::string outputs;  ///< --outputs, comma separated; empty: joint angle (+ tip_m if logged).
  int order = 0, max_order = 10, horizon = 0;
  std::string estimate;  ///< --estimate T0:T1 or empty.
  std::string out;
  bool force = false;
};
void run_closed_loop(const ClosedLoopRun& run, const ClosedLoopArgs& a);

}  // namespace flexid::cli
