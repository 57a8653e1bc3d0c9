#pragma once
// What the studies' sources share (not installed).
#include <Eigen/Dense>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "flexid/control/controller.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"
#include "flexid/rig/backend.hpp"
#include "flexid/studies/campaign.hpp"
#include "flexid/studies/scenario_file.hpp"

namespace flexid::studies::detail {

/// Scalar PhysicalParams members a parameter spread may perturb.
const std::vector<std::pair<std::string, double model::PhysicalParams::*>>& spread_members();

/// The design model: the scenario file's model file, else the design preset's physical model,
/// its tip numerator scaled (model error).
model::LinearModel design_model(const ScenarioFile& f, double numerator_scale);

/// The scenario's controller entry designed through control::design_controller.
std::shared_ptr<const control::Controller> design(const ScenarioFile& f,
                                                  const ScenarioController& c,
                                                  const model::LinearModel& plant);

/// Measurement-noise standard deviations of a run (scaled to the nominal run's maxima).
struct NoiseScales {
  double joint_rad = 0, torque_n_m = 0;
  std::array<double, 3> gauge_per_m{};
};

/// One in-process closed-loop run on the nonlinear simulator; the per-tick log in the
/// control::ClosedLoopColumn layout. status becomes "fault: ..." when the simulator stops it.
Eigen::MatrixXd simulate(const ScenarioFile& f, const control::Controller& ctrl,
                         const model::PhysicalParams& rig, const Perturbation& p,
                         const NoiseScales& noise, std::uint64_t seed, std::string& status);

/// One run through the rig loop on a backend; the same log layout, read back from its file.
Eigen::MatrixXd run_on_backend(const ScenarioFile& f,
                               const std::shared_ptr<const control::Controller>& ctrl,
                               const model::PhysicalParams& rig, const Perturbation& p,
                               const NoiseScales& noise, std::uint64_t seed,
                               const rig::BackendSpec& spec, const ScenarioRunOptions& o,
                               const std::string& log_path, bool first_run, std::string& status);

}  // namespace flexid::studies::detail
