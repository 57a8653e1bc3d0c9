#pragma once
// A controller regenerated from a model file, as `flexid design` and the Python module's
// design() make it: the model file (or a preset) to a design model (ident/model_conversion.hpp),
// the task and gains to the design options of the kind, and the design itself
// (control::design_controller). One owner above ident and control, so the command line and
// Python give the same controller, byte for byte.
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "flexid/control/controller.hpp"
#include "flexid/control/controller_design.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/model/params.hpp"

namespace flexid::studies {

/// What `flexid design` takes: the same names and defaults as its options (Python passes them
/// as keywords of these names).
struct DesignTask {
  std::string kind = "inversion";  ///< inversion | inversion-joint | pf-imc | pf-normal
  std::string preset;  ///< Design on this preset's physical model instead of a model file.
  std::string sim_preset{model::kDefaultPreset};  ///< The rig of a model with no parameters.
  int elements = 0;  ///< Physical models: Hermite elements (0: the file's; 1 for a preset).
  int modes = -1;    ///< Physical models: flexible modes kept (-1: all).
  double fast_zero_ratio = 10.0, cancellation_tolerance = 1e-2;  ///< Identified models.
  /// Joint-loop models: the PD gains they were identified under (NaN: the file's record).
  double joint_kp = NAN, joint_kv = NAN, velocity_filter_hz = NAN;
  double ts = 1e-3;                     ///< Controller sample period [s].
  double yf = NAN, tf = NAN, y0 = 0.0;  ///< Final tip [m], motion time [s], start [m].
  // inversion
  double kp = 4.0, kv = 0.03, pole = -50.0;
  bool joint_input = false, seed_constraints = false;
  // pf-imc
  std::string path = "smooth-step";
  double wd = 20, speed = 1.0, a1 = 0.1, a2 = 0.1, ms = 0.1, q = 100, r = 1e-3, k1 = 5, k2 = 5;
  double max_speed = 5.0;
  // pf-normal
  double chain_pole = -120.0, zd_decay = 1.0, leader_pole = -20.0, leader_horizon = 0.1,
         leader_weight = 1.0, min_speed = 0.25, max_path_speed = 2.0;
};

struct DesignOutcome {
  control::ControllerDesign design;  ///< kind, controller and the kind's design figures
  std::shared_ptr<const control::Controller> controller;
  ident::DesignModel model;        ///< What the design used (its notes say how it was made).
  datasets::ModelKind model_kind;  ///< Of the file (physical for a preset).
  std::string model_structure;
  std::string where;                  ///< "preset ist" or the file's name.
  model::PhysicalParams rig;          ///< The physical model's parameters, else sim_preset's.
  double motion_end_s = 0.0;          ///< End of the planned motion (residual vibration after it).
  double default_duration_s = 5.0;    ///< A simulation that shows the whole task.
  std::vector<std::string> notes;     ///< How the task was mapped (e.g. the joint PD's target).
  std::vector<std::string> warnings;  ///< Gains given that differ from the recorded loop, ...
};

/// How design_from_model turns a model file into the design model for this task (the sample
/// period's Nyquist limit and default modes, elements, modes, the zero cleanup's tolerances):
/// one place, for the design and for what differentiates through it (design_uncertainty).
ident::DesignConversionOptions design_conversion(const DesignTask& task);

/// Designs task.kind from `file` (nullptr: task.preset's physical model), named `where` in
/// messages. Throws std::invalid_argument for a task that cannot apply (a tip beyond reach, a
/// kind the model's input does not allow, missing gains, ...) and what control::design_controller
/// throws (std::domain_error: the design failed).
DesignOutcome design_from_model(const datasets::ModelFile* file, const std::string& where,
                                const DesignTask& task);

}  // namespace flexid::studies
