#pragma once
// Black-box identification of one input-output channel as `flexid identify` and the Python
// module's identify_* run it: the method's default orders, the fit (RLS, least squares, ARMAX
// or OE by prediction error), validation on held-out data, the continuous view (Tustin or ZOH),
// and the model file of the result (docs/model-format.md, kind polynomial). One owner, so the
// command line and Python give the same model for the same data, number for number.
#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/continuous.hpp"
#include "flexid/ident/pem.hpp"
#include "flexid/ident/validation.hpp"

namespace flexid::ident {

struct IdentifyOptions {
  std::string method = "arx";  ///< rls | arx | armax | oe
  /// armax: na,nb,nc,nk (default 6,6,4,1, seed ch. 5); arx and rls: na,nb,nk or na,nb,nc,nk
  /// (nc ignored) (default 6,6,1); oe: nb,nf,nk (default 6,6,1). Empty: the default.
  std::vector<int> orders;
  int max_iterations = kDefaultMaxIterations;  ///< armax, oe.
  /// armax, oe: also start from a subspace (n4sid) model (ArmaxOptions::subspace_start).
  bool subspace_start = false;
  double forgetting_factor = 1.0;     ///< rls, in (0, 1].
  std::string continuous = "tustin";  ///< tustin | zoh
  double prewarp_rad_s = 0.0;         ///< Tustin prewarp (0: none).
  InitialCondition validation_initial_condition = InitialCondition::kEstimate;
  std::function<bool()> stop_requested{};  ///< armax, oe: see ArmaxOptions::stop_requested.
};

struct Identification {
  PolynomialFit fit;
  /// Absent when the model has no continuous equivalent (the fit's warnings say why).
  std::optional<ContinuousModel> continuous;
};

/// The orders of `method` (defaults filled in, arx's 4-number form reduced); throws
/// std::invalid_argument naming the expected form.
std::vector<int> identify_orders(const std::string& method, std::vector<int> orders);

/// Fits u -> y at sample period ts; with validation data (both or neither) attaches the
/// validation fits and residual tests. Throws std::invalid_argument for an unknown method,
/// continuous method or bad orders (and what the fits throw for bad data).
Identification identify_polynomial(const Eigen::Ref<const Eigen::VectorXd>& u,
                                   const Eigen::Ref<const Eigen::VectorXd>& y, double ts,
                                   const IdentifyOptions& options,
                                   const Eigen::VectorXd* u_validation = nullptr,
                                   const Eigen::VectorXd* y_validation = nullptr);

/// The model file of an identification: kind polynomial, the fit figures (validation fit when
/// there is one), the estimate with its standard deviations (.inf where the covariance does not
/// determine them), and the report figures and continuous view under details. Provenance
/// (command, logs, ranges, inputs and outputs, joint loop) is the caller's to add.
datasets::ModelFile polynomial_model_file(const Identification& id, const IdentifyOptions& options);

/// For a model whose input is the joint reference (a model of the PD-closed joint loop, seed
/// ch. 5): the PD gains the log recorded (datasets::recorded_joint_loop) into f.joint_loop, or a
/// warning that design will need them given. Throws std::invalid_argument naming `log` when the
/// recorded gains are malformed. Does nothing for other inputs.
void attach_joint_loop(datasets::ModelFile& f, const std::string& input,
                       const datasets::Dataset& data, const std::string& log);

}  // namespace flexid::ident
