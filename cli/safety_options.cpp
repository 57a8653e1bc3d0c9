#include "safety_options.hpp"

#include "option_checks.hpp"

namespace flexid::cli {

void add_safety_limit_options(CLI::App* cmd, rig::SafetyLimits& l, const std::string& note) {
  cmd->add_option("--torque-limit", l.torque_limit_n_m, note + "|torque| clamp [N m]")
      ->capture_default_str()
      ->check(finite_in(0.0, 1000.0, "N m", true));
  cmd->add_option("--rate-limit", l.torque_rate_limit_n_m_per_s,
                  note + "|dtorque/dt| limit [N m/s]")
      ->capture_default_str()
      ->check(finite_in(0.0, 1e9, "N m/s", true));
  cmd->add_option("--joint-min", l.joint_min_rad, note + "Joint soft limit [rad]")
      ->capture_default_str()
      ->check(finite_in(-100.0, 100.0, "rad"));
  cmd->add_option("--joint-max", l.joint_max_rad, note + "Joint soft limit [rad]")
      ->capture_default_str()
      ->check(finite_in(-100.0, 100.0, "rad"));
  cmd->add_option("--tip-limit", l.tip_deflection_limit_m,
                  note + "Tip deflection limit from the gauges [m]")
      ->capture_default_str()
      ->check(finite_in(0.0, 1.0, "m", true));
  cmd->add_option("--sensor-timeout", l.sensor_timeout_periods,
                  note + "Periods without fresh data before stopping")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
}

}  // namespace flexid::cli
