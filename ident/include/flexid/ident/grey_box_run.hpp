#pragma once
// The grey-box identification of seed sec. 4.3 from a log, as `flexid greybox` and the Python
// module's greybox() run it: the generalized coordinates from the encoder and the gauges, the
// structured RLS (sg), its output-error refinement (sg-oe, the default) or the ZOH-exact
// regression (zoh), and the model file of the result (kind state_space: tip, hub and gauge
// outputs). One owner, so the command line and Python give the same model.
#include <Eigen/Core>
#include <string>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"

namespace flexid::ident {

struct GreyBoxRunOptions {
  std::string method = "sg-oe";       ///< sg-oe | sg | zoh
  std::string oe_structure = "beam";  ///< sg-oe: beam (uniform-beam shapes) | free
  int half_window = 15;               ///< sg, sg-oe: Savitzky-Golay half window [samples].
  int iv_iterations = 3;              ///< zoh: instrumental-variable refinements.
  bool coulomb_friction = false;      ///< zoh: estimate a Coulomb friction term.
};

struct GreyBoxRun {
  GreyBoxModel model;
  FitReport report;
  /// Continuous model torque_Nm -> tip, hub, gauge1.. (the file's state space).
  model::LinearModel state_space;
  model::LinearModel nominal;  ///< The parameters' own model, torque -> tip (for comparison).
  std::string method_label;    ///< "RLS + output-error refinement", ...
  std::string details;         ///< Lines for people: the fits' intermediate figures.
  /// The model file without provenance (command, logs): the caller adds it.
  datasets::ModelFile file;
};

/// Runs the grey-box fit on a log's data with its sensor record (gauge positions, gains,
/// offsets, noise, encoder resolution) and the rig's parameters (beam geometry). Throws
/// std::invalid_argument naming `where` when the log lacks the columns or gauges it needs, or for
/// an unknown method.
GreyBoxRun run_grey_box(const datasets::Dataset& data, const datasets::SensorInfo& sensors,
                        const model::PhysicalParams& params, const GreyBoxRunOptions& options,
                        const std::string& where);

/// Roots for people, on one line: " -1.2 -0.5+3j -0.5-3j" (5 significant digits).
std::string format_roots(const Eigen::VectorXcd& roots);

}  // namespace flexid::ident
