#pragma once
// One LTI type for continuous and discrete models: state space with a transfer-function view.
// Used by model/ (physics), ident/ (identified models) and control/ (design).
#include <Eigen/Dense>
#include <complex>
#include <string>
#include <vector>

namespace flexid::model {

/// SISO transfer function, coefficients in descending powers of s (or z).
struct TransferFunction {
  Eigen::VectorXd num;
  Eigen::VectorXd den;
  double sample_period_s = 0.0;  ///< 0 for continuous time.

  std::complex<double> evaluate(std::complex<double> s_or_z) const;
  Eigen::VectorXcd poles() const;
  Eigen::VectorXcd zeros() const;
};

/// SISO factored form: G = gain * prod(s - zeros) / prod(s - poles). What a many-mode model's
/// algorithms should use: its coefficients in s span 1e25 at 12 poles (seed Table 2.1 link, five
/// flexible modes), so any relative trimming of "small" leading coefficients drops poles.
struct ZeroPoleGain {
  Eigen::VectorXcd zeros;
  Eigen::VectorXcd poles;
  double gain = 0.0;         ///< First nonzero Markov parameter (D, or C A^(r-1) B); 0: G = 0.
  int relative_degree = -1;  ///< -1 when G is identically zero.
  double sample_period_s = 0.0;
};

class LinearModel {
 public:
  LinearModel() = default;
  /// sample_period_s == 0 makes a continuous-time model; > 0 a discrete one.
  /// Throws std::invalid_argument when the dimensions disagree or an entry is not finite.
  LinearModel(Eigen::MatrixXd a, Eigen::MatrixXd b, Eigen::MatrixXd c, Eigen::MatrixXd d,
              double sample_period_s = 0.0);

  /// Observable canonical realization of num/den (proper: deg num <= deg den).
  static LinearModel from_transfer_function(const TransferFunction& tf);

  const Eigen::MatrixXd& a() const { return a_; }
  const Eigen::MatrixXd& b() const { return b_; }
  const Eigen::MatrixXd& c() const { return c_; }
  const Eigen::MatrixXd& d() const { return d_; }
  double sample_period_s() const { return ts_; }
  bool is_continuous() const { return ts_ == 0.0; }
  int states() const { return static_cast<int>(a_.rows()); }
  int inputs() const { return static_cast<int>(b_.cols()); }
  int outputs() const { return static_cast<int>(c_.rows()); }

  /// Eigenvalues of A.
  Eigen::VectorXcd poles() const;
  /// Invariant zeros of the channel input -> output (eigenvalues of the zero dynamics,
  /// see zero_dynamics_matrix()).
  Eigen::VectorXcd zeros(int output = 0, int input = 0) const;
  /// Relative degree r of the channel: first r with C A^(r-1) B != 0 (0 when D != 0).
  /// Throws std::domain_error when the channel's transfer function is identically zero.
  int relative_degree(int output = 0, int input = 0) const;
  /// Matrix whose eigenvalues are the channel's invariant zeros: the restriction of
  /// (I - B (C A^(r-1) B)^-1 C A^(r-1)) A to ker [C; CA; ...; CA^(r-1)] (seed App. A).
  Eigen::MatrixXd zero_dynamics_matrix(int output = 0, int input = 0) const;

  /// Transfer function of one channel: den = characteristic polynomial of A,
  /// num = (first Markov parameter) * prod(s - zero).
  TransferFunction transfer_function(int output = 0, int input = 0) const;
  /// The same channel factored (zeros and relative degree as above, poles = eig A).
  ZeroPoleGain zero_pole_gain(int output = 0, int input = 0) const;
  /// Steady-state gain: G(0) (continuous) or G(1) (discrete); +-inf with integrators.
  double dc_gain(int output = 0, int input = 0) const;
  /// G(j w) (continuous) or G(exp(j w T)) (discrete), all channels.
  Eigen::MatrixXcd frequency_response(double omega_rad_s) const;

  /// Keeps the listed outputs and inputs.
  LinearModel select(const std::vector<int>& outputs, const std::vector<int>& inputs) const;
  /// Same dynamics with another output map.
  LinearModel with_output(Eigen::MatrixXd c, Eigen::MatrixXd d) const;

  /// Optional labels (carried into files and reports).
  std::vector<std::string> state_names, input_names, output_names;
  /// True for a realization built from physics whose zero entries of A, B, C are exact (the
  /// finite-element model, nodal or modal), false for a computed one (a ZOH inverse, a fit).
  /// relative_degree() then judges C A^(r-1) B against its own rounding scale |C| |A|^(r-1) |B|
  /// rather than against norms (the stiff modes make ||A|| huge while the tip's C A B is genuine).
  /// Kept by select(), with_output(), balance(), series() and feedback() of such models.
  bool exact_structure = false;

 private:
  Eigen::MatrixXd a_, b_, c_, d_;
  double ts_ = 0.0;
};

/// The same model in diagonally scaled state coordinates x' = D^-1 x, chosen so that the rows
/// and columns of [A B; C 0] through each state have comparable norms (Parlett-Reinsch, as
/// LAPACK dgebal without permutations and MATLAB ssbal; D holds powers of 2, so the scaling is
/// exact). Poles, zeros and transfer functions are unchanged; tests on Markov parameters and
/// eigenvalue problems become well posed for realizations with widely spread coefficients (the
/// companion form of a transfer function with poles at 1e3 rad/s has entries up to 1e18).
LinearModel balance(const LinearModel& m);

/// u -> first -> second -> y.
LinearModel series(const LinearModel& first, const LinearModel& second);
/// Closed loop y = G (r + sign * H y); sign = -1 is negative feedback.
LinearModel feedback(const LinearModel& g, const LinearModel& h, int sign = -1);

enum class DiscretizationMethod { kZoh, kTustin };
struct DiscretizationOptions {
  DiscretizationMethod method = DiscretizationMethod::kZoh;
  /// Tustin only: frequency matched exactly by the bilinear map; 0 means no prewarp.
  double prewarp_rad_s = 0.0;
};
LinearModel c2d(const LinearModel& continuous, double sample_period_s,
                const DiscretizationOptions& options = {});
LinearModel d2c(const LinearModel& discrete, const DiscretizationOptions& options = {});
/// Exact resampling of a ZOH-discretized model to another sample period (integer ratios use
/// the exact lifted form; others go through the ZOH inverse).
LinearModel resample(const LinearModel& discrete, double new_sample_period_s);

}  // namespace flexid::model
