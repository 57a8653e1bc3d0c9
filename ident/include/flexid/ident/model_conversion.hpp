#pragma once
// From a model file (datasets/model_file.hpp) of any kind to what each consumer needs: the one
// place where a physical, state-space or polynomial model becomes
//   - a continuous design model (flexid design, scenarios): physical -> FE state space with tip,
//     hub and gauge outputs; discrete state space -> ZOH inverse; polynomial -> Tustin (seed eq.
//     5.1) or ZOH inverse, with the zeros no design should invert removed: Tustin images of
//     z = infinity, near-infinite zeros and near-cancelling pole/zero pairs (reported, with the
//     tolerances, and the low-frequency gain kept);
//   - a discrete simulation model at a log's sample period (flexid validate, report model).
#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

#include "flexid/datasets/model_file.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/polynomial_model.hpp"

namespace flexid::ident {

struct DesignConversionOptions {
  /// A zero whose modulus exceeds this multiple of the largest pole modulus carries no
  /// information the data could hold (beyond the model's bandwidth; for Tustin, a sampling zero
  /// near z = -1 maps to |s| >> 2/T) and is dropped.
  double fast_zero_ratio = 10.0;
  /// A discrete model's zeros beyond its Nyquist frequency pi/T (modulus in rad/s) are dropped
  /// too: sampled data hold nothing about the plant there. (Set by design_model from the model's
  /// sample period; 0: no such limit.)
  double nyquist_rad_s = 0.0;
  /// A zero within this distance of a pole, relative to the pole's modulus, cancels it: both are
  /// dropped (identified models of over-estimated order place such pairs in the noise).
  double cancellation_tolerance = 1e-2;
  /// Physical models: Hermite elements when the file does not say.
  int elements = 0;  ///< 0: the file's.
  /// Physical models: keep the rigid mode and this many of the lowest flexible modes (modal
  /// truncation, model::ModalModel; the dropped modes' static and peak gains go to the notes).
  /// -1: every mode of the elements below max_mode_rad_s.
  int flexible_modes = -1;
  /// Physical models without flexible_modes: the modes at or above this frequency are dropped
  /// (0: none). A controller sampled at T sets pi / T: a mode above the Nyquist frequency cannot
  /// be acted on through a zero-order hold (its response aliases), and a many-element model's
  /// top modes are its least accurate (discretization), yet their zeros, at 1e4-1e5 rad/s, are
  /// what made a plan ill-conditioned.
  double max_mode_rad_s = 0.0;
  /// ... and at most this many (0: no limit).
  int max_default_modes = 0;
};

/// The designs' default (flexid design, scenarios) for a controller sampled at T: modes below
/// pi / T, at most kDefaultDesignModes. Two: on the 8-element ist-rig simulator a third mode
/// changed inversion's rms from 0.680 to 0.697 mm and pf-imc's from 0.971 to 0.941 mm
/// (docs/control.md), not worth a degree-21 plan stored in monomials of t, which at four modes
/// (degree 27) no longer evaluates to 1e-6.
inline constexpr int kDefaultDesignModes = 2;
DesignConversionOptions sampled_design_conversion(double sample_period_s);

/// A continuous single-input model ready for control::design_*: outputs named "tip", "hub",
/// "gauge1".. (model-level names, datasets::channel_of_column), the input named by its log column.
struct DesignModel {
  model::LinearModel model;
  std::string input;  ///< torque_Nm or joint_ref_rad (or another log column).
  std::optional<model::JointPdGains> joint_loop;
  /// What the conversion did, for people and files ("tustin: dropped 1 Tustin image ...").
  std::vector<std::string> notes;
  Eigen::VectorXcd dropped_zeros, dropped_poles;
  /// Zeros with Re > 0 that were kept (what stable inversion plans around).
  Eigen::VectorXcd unstable_zeros;
};

/// Throws std::invalid_argument naming the file (`where`) when the model cannot become a
/// continuous single-input model (several inputs, a discrete model without a continuous
/// equivalent: ZOH poles on the negative real axis, a Tustin pole at z = -1).
DesignModel design_model(const datasets::ModelFile& file,
                         const DesignConversionOptions& options = {},
                         const std::string& where = "model");

/// The model output that simulation_model() should take to compare with log column `column`:
/// the column itself when the model has that output (a physical model has them all), else ""
/// (the model's own output, compared with `column` all the same: an identified tip model against
/// a reconstructed tip, say).
std::string model_output_for_column(const datasets::ModelFile& file, const std::string& column);

/// A discrete simulation model of one output at sample period ts, for validation on a log.
/// Polynomial models are used as they are (their sample period must equal ts); state-space and
/// physical models are discretized by ZOH (the input is held over each sample on the rig) or,
/// when discrete at another period, resampled. `output` is a log column among file.outputs (for a
/// physical model: tip_m, joint_angle_rad or gaugeN_per_m).
struct SimulationModel {
  bool polynomial = false;
  model::PolynomialModel poly;  ///< polynomial == true
  model::LinearModel ss;        ///< otherwise (discrete, one output)
  std::string input, output;    ///< Log columns.
  std::string description;      ///< "ARMAX(6,6,4,1)", "state space (6 states, ZOH at 1 ms)".
};
SimulationModel simulation_model(const datasets::ModelFile& file, double ts,
                                 const std::string& output = {},
                                 const std::string& where = "model");

/// Transfer-function cleanup used by design_model (exposed for tests): removes flagged zeros,
/// zeros beyond fast_zero_ratio * max|pole| or beyond nyquist_rad_s, and cancelling pairs from
/// num/den (descending powers of s), keeping lim s^k G(s) at s -> 0 (k: the integrators) unchanged.
struct CleanedTransferFunction {
  model::TransferFunction tf;
  Eigen::VectorXcd dropped_zeros, dropped_poles, kept_zeros, kept_poles;
};
CleanedTransferFunction clean_transfer_function(const Eigen::Ref<const Eigen::VectorXcd>& zeros,
                                                const Eigen::Ref<const Eigen::VectorXcd>& poles,
                                                double gain, const std::vector<bool>& drop_zero,
                                                const DesignConversionOptions& options);

}  // namespace flexid::ident
