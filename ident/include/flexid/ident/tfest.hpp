#pragma once
// A continuous transfer function fitted to frequency-domain data (MATLAB's tfest on frd data):
// G(s) = N(s) / (s^k D(s)) with a chosen number of free poles and zeros and k fixed integrators
// (the rigid mode of a torque -> tip or hub channel), by weighted nonlinear least squares on
// the FRF (Ceres, Levenberg-Marquardt):
//   min sum_k w_k^2 |H(j w_k) - G(j w_k)|^2,   w_k = 1 / sigma_k (ident/modal.hpp's weights),
// started from the modes of the LSCF stabilization diagram (ident/modal.hpp), so the iteration
// begins beside the minimum instead of searching for it. The poles are parameterized as
// second-order factors s^2 + 2 zeta w s + w^2 (w = exp(q) > 0) and real factors s + p, in s
// scaled by the band's top frequency, so the coefficients stay O(1) (in raw s they span 1e12
// at four modes). docs/identification.md, "tfest".
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/modal.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

struct TfestOptions {
  int poles = 4;        ///< Free poles (pairs first: poles / 2 modes, one real pole if odd).
  int zeros = 2;        ///< Zeros; poles + integrators >= zeros (proper).
  int integrators = 0;  ///< Poles fixed at s = 0.
  int output = 0;       ///< The column of the data fitted.
  int max_iterations = 100;
  /// The start: fit_modes on the same data with these options (max_order 0: 4 per pair + 8,
  /// at least 12); the most persistent modes give the pairs, then the most prominent peaks of
  /// |H|, then log-even frequencies over the band.
  ModalOptions start{.max_order = 0};
};

struct TfestFit {
  model::TransferFunction tf;  ///< Continuous num/den, descending powers of s.
  Eigen::VectorXcd poles, zeros;
  /// Natural frequency [Hz] and damping of each complex pair, ascending.
  std::vector<double> frequency_hz, damping_ratio;
  std::vector<double> frequency_std_hz, damping_std;  ///< From the covariance (NaN: singular).
  /// 100 (1 - ||W (H - G)|| / ||W H||) over the lines used (MATLAB's "fit to estimation data").
  double fit_percent = 0.0;
  /// Parameter vector in the fit's scaling (for the model file's estimate): names, values and
  /// standard deviations from sigma^2 (J'J)^-1, sigma^2 the residual variance.
  std::vector<std::string> parameter_names;
  Eigen::VectorXd parameters, parameter_std;
  FitReport report;
  std::string start;  ///< How the iteration was started ("LSCF: 2 stable modes ...").
  std::vector<std::string> warnings;
};

/// Throws std::invalid_argument naming the option (counts, an improper model, an output out
/// of range) or for malformed data (ident/modal.hpp's checks).
TfestFit fit_tfest(const FrequencyData& data, const TfestOptions& options = {});

/// The model file of a fit (docs/model-format.md): kind state_space, continuous (a balanced
/// observable realization of num/den), input and output named by their log columns, the fit's
/// parameters with standard deviations, and num, den, poles, zeros and the modes under details.
/// Provenance (command, log, FRF settings) is the caller's to add.
datasets::ModelFile tfest_model_file(const TfestFit& fit, const std::string& input,
                                     const std::string& output);

}  // namespace flexid::ident
