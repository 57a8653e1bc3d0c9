// The one design dispatch (`flexid design` and the scenario studies).
#include "flexid/control/controller_design.hpp"

#include <algorithm>
#include <stdexcept>

namespace flexid::control {

const std::vector<std::string>& controller_kinds() {
  static const std::vector<std::string> kinds = {"inversion", "inversion-joint", "pf-imc",
                                                 "pf-normal"};
  return kinds;
}

ControllerDesign design_controller(std::string_view kind, const model::LinearModel& model,
                                   const ControllerDesignOptions& o) {
  const auto& kinds = controller_kinds();
  if (std::find(kinds.begin(), kinds.end(), kind) == kinds.end()) {
    std::string known;
    for (const auto& k : kinds) known += (known.empty() ? "" : ", ") + k;
    throw std::invalid_argument("unknown controller kind '" + std::string(kind) +
                                "' (known: " + known + ")");
  }
  if (o.inversion.model_is_joint_loop && kind != "inversion-joint") {
    throw std::invalid_argument(
        "a model of the PD joint loop (input joint_ref_rad) designs only inversion-joint (the "
        "joint reference planned on it, under the gains it was identified with), not " +
        std::string(kind) + ", which commands torque");
  }
  ControllerDesign d;
  d.kind = kind;
  if (kind == "pf-imc") {
    d.pf_imc = design_pf_imc(model, o.pf_imc);
    d.controller = d.pf_imc->controller;
  } else if (kind == "pf-normal") {
    d.pf_normal = design_pf_normal(model, o.pf_normal);
    d.controller = d.pf_normal->controller;
    d.motion_end_s = o.pf_normal.task.tf_s;
  } else {
    InversionDesignOptions io = o.inversion;
    io.joint_input = kind == "inversion-joint";
    d.inversion = design_inversion(model, io);
    d.controller = d.inversion->controller;
    d.motion_end_s = io.task.tf_s;
  }
  return d;
}

}  // namespace flexid::control
