#pragma once
// One closed-loop runner and one definition of its metrics: a controller on the simulator, one
// update per simulator step (`flexid design --simulate`, the scenario studies in process), and
// the metrics of any closed-loop log in this layout (also the studies' runs through the rig loop,
// read back from their log files).
#include <Eigen/Dense>
#include <functional>

#include "flexid/control/controller.hpp"

namespace flexid::model {
class Simulator;
}

namespace flexid::control {

/// Columns of a closed-loop log: one row per tick, the simulator's values at the tick (before
/// its step) and the torque applied over it.
enum ClosedLoopColumn : int {
  kLoopTime,        ///< t [s] since the controller's reset
  kLoopTip,         ///< tip position y [m]
  kLoopTipRef,      ///< the controller's tip_ref_m (NaN when it has none)
  kLoopTorque,      ///< applied torque [N m] (after the simulator's actuator)
  kLoopDeflection,  ///< tip deflection nu(L) [m]
  kLoopJointAngle,  ///< hub angle [rad]
  kLoopGamma,       ///< path variable (0 for a controller without one)
  kLoopColumns
};

struct ClosedLoopMetricsOptions {
  double sample_period_s = 1e-3;
  /// When the planned motion ends (the task's tf; 0: at once).
  double motion_end_s = 0.0;
  /// Residual vibration counts from motion_end_s + this (0: the seed's "after tf", sec. 3.3).
  double vibration_grace_s = 0.0;
  /// Settling: |tip - final reference| stays below this [m].
  double settle_band_m = 0.005;
};

/// What a closed-loop run is judged by. With e = y_d - y over the run's n samples:
struct ClosedLoopMetrics {
  double rms_error_m = 0;         ///< sqrt(mean e^2)
  double peak_error_m = 0;        ///< max |e|
  double l2_error = 0;            ///< sqrt(sum e^2 Ts) [m s^0.5]
  double stationary_error_m = 0;  ///< mean |e| over the last 10 % of the samples
  /// max |tip deflection| for t >= motion_end_s + vibration_grace_s.
  double residual_vibration_m = 0;
  double peak_torque_n_m = 0;  ///< max |applied torque|
  /// The first instant after which |y - y_d(end)| stays within the settle band; infinity when
  /// the tip is outside it at the last sample.
  double settling_time_s = 0;
};

/// The metrics of a log with the ClosedLoopColumn layout (at least kLoopJointAngle columns).
/// An empty log (a run that faulted at once) scores infinity everywhere. Throws
/// std::invalid_argument for fewer columns.
ClosedLoopMetrics closed_loop_metrics(const Eigen::Ref<const Eigen::MatrixXd>& log,
                                      const ClosedLoopMetricsOptions& options);

struct ClosedLoopOptions {
  double duration_s = 5.0;
  /// When the planned motion ends (plan tf; < 0: 0).
  double motion_end_s = -1;
  /// Residual vibration from motion_end_s + this (`flexid design --simulate`: 0.5 s, the
  /// transient of the joint loop; scenarios: 0, the seed's "after tf").
  double vibration_grace_s = 0.5;
  double settle_band_m = 0.005;
  /// Disturbance torque at t [N m] acting on the arm beside the command; may be empty. Called
  /// once per tick, in time order.
  std::function<double(double)> disturbance_torque;
  /// Perturbations as a real rig has them (scenarios): noise on what the controller measures
  /// (called once per tick, the first tick's measurement serving reset() and update() alike)
  /// and on the command it sends (called after update()). May be empty.
  std::function<void(Measurement&)> measurement_noise;
  std::function<double(double)> command_noise;
};

struct ClosedLoopReport : ClosedLoopMetrics {
  double final_gamma = 0;
  Eigen::MatrixXd log;  ///< ClosedLoopColumn layout.
  /// Empty, or the simulator's validity message when the run stopped early (the log then ends
  /// at the last valid tick and the metrics are of those ticks).
  std::string fault;
};

/// Runs the controller on the (nonlinear) simulator, one update per simulator step. Throws
/// std::invalid_argument when the periods differ; a model::ValidityError during the run ends it
/// (report.fault).
ClosedLoopReport run_closed_loop(const Controller& c, model::Simulator& sim,
                                 const ClosedLoopOptions& o);

}  // namespace flexid::control
