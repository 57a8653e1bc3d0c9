#include "flexid/studies/design_task.hpp"

#include <cstdio>
#include <stdexcept>

#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/datasets/dataset.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/reconstruction.hpp"

namespace flexid::studies {
namespace {

// How the rig reconstructs the tip from its encoder and gauges (one element; the rig's gauges):
// the observer's measurement for a model whose only output is the tip.
Eigen::RowVectorXd tip_weights(const model::PhysicalParams& rig) {
  std::vector<model::GaugeCalibration> gauges;
  for (double x : rig.gauge_positions_m) gauges.push_back({.position_m = x});
  if (gauges.size() != 3) return {};
  return model::tip_reconstruction_weights(model::FlexibleLinkModel(rig, 1), gauges);
}

// A model of the PD-closed joint loop (input joint_ref_rad, seed ch. 5) runs under the gains it
// was identified with: from the file's joint_loop, or given.
void joint_loop_options(const DesignTask& a, const ident::DesignModel& dm, const std::string& name,
                        control::InversionDesignOptions& o, std::vector<std::string>& warnings) {
  if (!a.joint_input) {
    throw std::invalid_argument(
        name + ": its input is " + dm.input +
        " (a model of the PD joint loop): plan the joint reference with --joint-input");
  }
  double kp = a.joint_kp, kv = a.joint_kv, filter_hz = a.velocity_filter_hz;
  if (dm.joint_loop) {
    const auto& j = *dm.joint_loop;
    const auto differs = [](double given, double recorded) {
      return std::isfinite(given) && std::abs(given - recorded) > 1e-12 * std::abs(recorded);
    };
    if (differs(kp, j.kp_n_m_per_rad) || differs(kv, j.kv_n_m_s_per_rad)) {
      char text[256];
      std::snprintf(text, sizeof text,
                    "--joint-kp/--joint-kv differ from the gains the model was identified under "
                    "(kp = %.6g, kv = %.6g): the plan assumes the recorded loop",
                    j.kp_n_m_per_rad, j.kv_n_m_s_per_rad);
      warnings.push_back(text);
    }
    if (!std::isfinite(kp)) kp = j.kp_n_m_per_rad;
    if (!std::isfinite(kv)) kv = j.kv_n_m_s_per_rad;
    if (!std::isfinite(filter_hz)) filter_hz = j.velocity_filter_hz;
  }
  if (!std::isfinite(kp) || !std::isfinite(kv)) {
    throw std::invalid_argument(name +
                                " records no joint loop (joint_loop: kp, kv): give --joint-kp and "
                                "--joint-kv, the PD gains the model was identified under");
  }
  if (!std::isfinite(filter_hz)) filter_hz = 0.0;
  o.model_is_joint_loop = true;
  o.joint_kp = kp;
  o.joint_kv = kv;
  o.rate_filter_s = model::velocity_filter_time_constant_s(filter_hz, a.ts);
}

}  // namespace

ident::DesignConversionOptions design_conversion(const DesignTask& a) {
  ident::DesignConversionOptions co = ident::sampled_design_conversion(a.ts);
  co.elements = a.elements > 0 ? a.elements : (a.preset.empty() ? 0 : 1);
  co.flexible_modes = a.modes;
  co.fast_zero_ratio = a.fast_zero_ratio;
  co.cancellation_tolerance = a.cancellation_tolerance;
  return co;
}

DesignOutcome design_from_model(const datasets::ModelFile* given, const std::string& where_in,
                                const DesignTask& task) {
  DesignTask a = task;
  if (a.kind == "inversion-joint") {
    a.kind = "inversion";
    a.joint_input = true;
  }
  DesignOutcome out;
  datasets::ModelFile file;
  if (!a.preset.empty() && given) {
    throw std::invalid_argument("give --model or --preset, not both");
  }
  if (!a.preset.empty()) {
    file.kind = datasets::ModelKind::kPhysical;
    file.params = model::preset(a.preset);
    file.preset = a.preset;
    file.inputs = {std::string(datasets::columns::kTorque)};
    file.outputs = {std::string(datasets::columns::kTip)};
    out.where = "preset " + a.preset;
  } else {
    if (!given) throw std::invalid_argument("--model FILE or --preset NAME is required");
    file = *given;
    out.where = where_in;
  }
  // In messages about the model's input: the file's name, or "the model" for a preset.
  const std::string name = a.preset.empty() && !where_in.empty() ? where_in : "the model";
  if ((a.elements > 0 || a.modes >= 0) && file.kind != datasets::ModelKind::kPhysical) {
    throw std::invalid_argument(std::string(a.elements > 0 ? "--elements" : "--modes") +
                                " applies to physical models; " + out.where + " is a " +
                                datasets::to_string(file.kind) + " model");
  }
  out.model_kind = file.kind;
  out.model_structure = file.structure;
  out.rig = file.kind == datasets::ModelKind::kPhysical ? file.params : model::preset(a.sim_preset);
  out.model = ident::design_model(file, design_conversion(a), out.where);
  const ident::DesignModel& dm = out.model;
  const model::PhysicalParams& params = out.rig;
  // A tip position the arm cannot reach is a typo, not a plan (1e6 m was planned and written).
  const double reach = params.tip_reach_m();
  if (std::isfinite(a.yf) && std::abs(a.yf) > reach) {
    throw std::invalid_argument("--yf " + std::to_string(a.yf) +
                                " m is beyond the arm's reach: |yf| <= " + std::to_string(reach) +
                                " m (half a turn of the " +
                                std::to_string(params.hub_radius_m + params.beam_length_m) +
                                " m arm)");
  }
  if (std::isfinite(a.tf) && !(a.tf > 0.0 && a.tf <= 3600.0)) {
    throw std::invalid_argument(
        "--tf " + std::to_string(a.tf) +
        " s: tf must be > 0 and at most 3600 s (the planned motion's duration)");
  }
  const model::LinearModel& g = dm.model;
  const bool joint_loop_model = dm.input == datasets::columns::kJointReference;
  if (joint_loop_model && a.kind != "inversion") {
    throw std::invalid_argument(
        name + ": its input is joint_ref_rad (a model of the PD joint loop); " + a.kind +
        " commands torque and needs a torque-input model "
        "(torque_Nm)");
  }
  if (!joint_loop_model && dm.input != datasets::columns::kTorque) {
    throw std::invalid_argument(name + ": its input is '" + dm.input +
                                "'; a design needs torque_Nm or joint_ref_rad");
  }
  control::ControllerDesignOptions options;
  if (a.kind == "inversion") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf)) {
      throw std::invalid_argument("inversion needs --yf and --tf (or --task)");
    }
    control::InversionDesignOptions o;
    o.task = a.seed_constraints ? control::seed_eq320_task(a.tf, a.yf) : control::InversionTask{};
    o.task.tf_s = a.tf;
    o.task.yf = a.yf;
    o.task.y0 = a.y0;
    o.sample_period_s = a.ts;
    o.kp = a.kp;
    o.kv = a.kv;
    o.joint_input = a.joint_input;
    o.joint_pole_rad_s = a.pole;
    if (joint_loop_model) joint_loop_options(a, dm, name, o, out.warnings);
    if (!joint_loop_model && control::find_output(g, "hub") < 0 && (a.kp != 0 || a.kv != 0)) {
      // A tip-only torque model (identified OE): the joint PD (seed sec. 3.3.1) follows the
      // rigid-body angle of the planned tip over the rig's r + L, exact where the beam is at
      // rest, as the observers reconstruct the tip from the rig's encoder and gauges.
      o.rigid_radius_m = params.hub_radius_m + params.beam_length_m;
      char note[512];
      std::snprintf(note, sizeof note,
                    "%s has no joint-angle output: the joint PD follows theta_d = y_d / "
                    "(r + L) = y_d / %.4g m (the rig's %s; exact at rest, off by the deflection "
                    "during the motion); --kp 0 --kv 0 for the feedforward torque alone",
                    name.c_str(), o.rigid_radius_m, a.sim_preset.c_str());
      out.notes.push_back(note);
    }
    options.inversion = o;
    out.design =
        control::design_controller(a.joint_input ? "inversion-joint" : "inversion", g, options);
    out.controller = out.design.inversion->controller;
    out.motion_end_s = a.tf;
    out.default_duration_s = a.tf + 2.0;
  } else if (a.kind == "pf-imc") {
    control::ImcDesignOptions o;
    if (a.path != "smooth-step" && a.path != "arc") {
      throw std::invalid_argument("--path must be smooth-step or arc");
    }
    o.path.kind = a.path == "arc" ? control::PathKind::kArc : control::PathKind::kSmoothStep;
    o.path.yf = std::isfinite(a.yf) ? a.yf : (a.path == "arc" ? 0.575 * M_PI / 2 : M_PI / 8);
    o.path.wd = a.wd;
    o.path.speed = a.speed;
    o.path.a1 = a.a1;
    o.path.a2 = a.a2;
    o.path.ms = a.ms;
    o.q_weight = a.q;
    o.r_weight = a.r;
    o.k1 = a.k1;
    o.k2 = a.k2;
    o.max_speed = a.max_speed;
    o.sample_period_s = a.ts;
    o.observer.tip_weights = tip_weights(params);
    options.pf_imc = o;
    out.design = control::design_controller("pf-imc", g, options);
    out.controller = out.design.pf_imc->controller;
    out.default_duration_s = 15.0;
    out.motion_end_s = a.path == "arc" ? 12.0 : 5.0;
  } else if (a.kind == "pf-normal") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf)) {
      throw std::invalid_argument("pf-normal needs --yf and --tf (or --task)");
    }
    control::NormalFormDesignOptions o;
    o.task.tf_s = a.tf;
    o.task.yf = a.yf;
    o.task.y0 = a.y0;
    o.sample_period_s = a.ts;
    o.chain_pole_rad_s = a.chain_pole;
    o.zero_dynamics_min_decay_rad_s = a.zd_decay;
    o.leader_pole_rad_s = a.leader_pole;
    o.leader_horizon_s = a.leader_horizon;
    o.leader_weight = a.leader_weight;
    o.min_speed = a.min_speed;
    o.max_speed = a.max_path_speed;
    o.observer.tip_weights = tip_weights(params);
    options.pf_normal = o;
    out.design = control::design_controller("pf-normal", g, options);
    out.controller = out.design.pf_normal->controller;
    out.motion_end_s = a.tf;
    out.default_duration_s = a.tf + 2.0;
  } else {
    // The library's message names the known kinds.
    control::design_controller(a.kind, g, options);
    throw std::invalid_argument("unknown design '" + a.kind + "'");
  }
  return out;
}

}  // namespace flexid::studies
