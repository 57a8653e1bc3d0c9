#pragma once
// What the parameter covariance of an identified polynomial model says about the things people
// look at: the frequency response (a +-sigma band on the Bode plot), the poles and zeros
// (confidence ellipses, in the z-plane or mapped to the s-plane) and, through sampled models,
// anything computed from the model (the planned torque of a stable inversion, flexid design
// --uncertainty).
//
// Band and ellipses are first-order (delta-method) propagation of Sigma = sigma^2 (J'J)^-1, as
// MATLAB's showConfidence does: for a quantity q(theta), Cov q = (dq/dtheta) Sigma (dq/dtheta)'.
// The derivatives are closed forms: for G = B/(A F) at z = e^{jwT},
//   dG/da_k = -G z^-k / A,  dG/db_k = z^-(nk+k-1) / (A F),  dG/df_k = -G z^-k / F,
// and a simple root r of a polynomial p(z) = sum_j p_j z^(m-j) moves by dr/dp_j = -r^(m-j) / p'(r).
// sample_models() draws from N(theta, Sigma) for quantities with no closed-form derivative (and
// checks the linearization: the tests compare the two).
#include <Eigen/Dense>
#include <complex>
#include <cstdint>
#include <vector>

#include "flexid/datasets/model_file.hpp"
#include "flexid/model/polynomial_model.hpp"

namespace flexid::ident {

/// Sigma = D R D from a model file's estimate (D: standard deviations, R: correlations; the
/// identity when the file records none). Throws std::invalid_argument naming `where` and the
/// parameter when a standard deviation is missing, infinite (not determined by the data) or the
/// sizes disagree.
Eigen::MatrixXd parameter_covariance(const datasets::ParameterEstimate& estimate,
                                     const std::string& where = "model");

/// First-order +-1 sigma of the frequency response at each frequency (Hz).
struct ResponseBand {
  Eigen::VectorXd frequency_hz;
  Eigen::VectorXcd response;
  Eigen::VectorXd magnitude_db, phase_deg;  ///< phase in (-180, 180], not unwrapped.
  Eigen::VectorXd magnitude_db_std, phase_deg_std;
  /// Per frequency: covariance of (Re G, Im G).
  std::vector<Eigen::Matrix2d> covariance;
};
/// G = B/(A F) of `m` with `covariance` over m.parameters() (parameter_count() square). Throws
/// std::invalid_argument when the sizes disagree or a frequency is not in [0, Nyquist].
ResponseBand response_band(const model::PolynomialModel& m,
                           const Eigen::Ref<const Eigen::MatrixXd>& covariance,
                           const Eigen::Ref<const Eigen::VectorXd>& frequency_hz);

/// A pole or zero with the covariance of (Re, Im). A repeated root has no first-order
/// sensitivity: its covariance is +inf.
struct RootConfidence {
  std::complex<double> value;
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  /// Standard deviations of |r| and of arg(r) (rad).
  double modulus_std = 0.0, angle_std = 0.0;
};
/// A complex quantity with the covariance of its (Re, Im) and the first-order deviations of
/// its modulus and argument that follow (+inf when the covariance is not finite; the argument's
/// +inf at 0). One place for roots, mapped roots and frequency responses alike.
RootConfidence root_confidence(std::complex<double> value, const Eigen::Matrix2d& covariance);
struct PoleZeroConfidence {
  /// Poles: the roots of A and of F (the delays' poles at z = 0 are exact and left out); zeros:
  /// the finite roots of B (b1 .. b_nb). Continuous after to_s_plane.
  std::vector<RootConfidence> poles, zeros;
  double sample_period_s = 0.0;  ///< 0 after to_s_plane.
};
PoleZeroConfidence pole_zero_confidence(const model::PolynomialModel& m,
                                        const Eigen::Ref<const Eigen::MatrixXd>& covariance);

/// How z maps to s: kZoh s = ln(z) / T (exact for the poles of a sampled continuous system);
/// kTustin s = c (z - 1)/(z + 1), c = 2/T or, with a prewarp w0, w0 / tan(w0 T / 2) (seed eq.
/// 5.1). The covariance follows the map's derivative (first order).
enum class SPlaneMap { kZoh, kTustin };
PoleZeroConfidence to_s_plane(const PoleZeroConfidence& z_plane, SPlaneMap map,
                              double prewarp_rad_s = 0.0);
/// One root mapped.
RootConfidence map_to_s_plane(const RootConfidence& r, double sample_period_s, SPlaneMap map,
                              double prewarp_rad_s = 0.0);

/// Points (closed: the first repeated last) of the ellipse {x : (x - r)' C^-1 (x - r) = k^2}
/// around the root, k = `sigmas`; empty when the covariance is not finite. Degenerate
/// (real-root) covariances give the segment +-k sigma along the real axis.
std::vector<std::complex<double>> confidence_ellipse(const RootConfidence& r, double sigmas,
                                                     int points = 48);

/// `count` models with parameters drawn from N(m.parameters(), covariance), reproducible from
/// `seed`. A positive semi-definite covariance is accepted (its null directions are not
/// perturbed); throws std::invalid_argument for a covariance that is not symmetric PSD (relative
/// 1e-9) or of the wrong size.
std::vector<model::PolynomialModel> sample_models(
    const model::PolynomialModel& m, const Eigen::Ref<const Eigen::MatrixXd>& covariance, int count,
    std::uint64_t seed = 1);

}  // namespace flexid::ident
