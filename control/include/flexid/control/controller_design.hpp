#pragma once
// One design dispatch: a controller kind, a design model and the options of every kind ->
// the controller and the design it came from. `flexid design` and the scenario studies both
// design through it, so a kind means the same in a command line and in a scenario file.
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/control/controller.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::control {

/// "inversion" (stable inversion, torque input + joint PD, seed ch. 3), "inversion-joint" (the
/// same planned as a joint-angle reference, seed sec. 3.3.2 and ch. 5), "pf-imc" (path following
/// with internal model control, seed sec. 4.1), "pf-normal" (path following in normal form along
/// the stable-inversion plan, seed sec. 4.2 and App. A).
const std::vector<std::string>& controller_kinds();

/// The options of every kind; design_controller reads those of the kind it designs
/// (inversion.joint_input is set from the kind).
struct ControllerDesignOptions {
  InversionDesignOptions inversion;
  ImcDesignOptions pf_imc;
  NormalFormDesignOptions pf_normal;
};

struct ControllerDesign {
  std::string kind;
  std::shared_ptr<const Controller> controller;
  /// The design of the kind designed (its diagnostics: plan conditioning, residuals, ...).
  std::optional<InversionDesign> inversion;
  std::optional<ImcDesign> pf_imc;
  std::optional<NormalFormDesign> pf_normal;
  /// When the planned motion ends: the task's tf (inversion, pf-normal); 0 for pf-imc, whose
  /// path has no end time (callers say when they judge it).
  double motion_end_s = 0.0;
};

/// Throws std::invalid_argument for an unknown kind (naming the known ones) and when a model of
/// the PD joint loop (options.inversion.model_is_joint_loop) is asked for anything but
/// inversion-joint; the designs' own errors pass through.
ControllerDesign design_controller(std::string_view kind, const model::LinearModel& model,
                                   const ControllerDesignOptions& options);

}  // namespace flexid::control
