#pragma once
// Dense linear-algebra kernels of the controller designs: ordered Schur invariant subspaces,
// Sylvester/Lyapunov (Bartels-Stewart), the continuous and discrete algebraic Riccati equations,
// LQR (seed eq. 4.9), the regulator equations of output regulation (seed eqs. 4.6-4.8) and a
// steady-state Kalman filter. Every solver checks its residual; bad input (an unstabilizable
// pair, a zero on an eigenvalue of the exosystem, ...) throws std::domain_error naming it.
#include <Eigen/Dense>
#include <complex>
#include <functional>

namespace flexid::control {

using MatRef = const Eigen::Ref<const Eigen::MatrixXd>&;

/// Real orthonormal basis V (n x k) of the invariant subspace of A for the selected eigenvalues
/// (A V = V T), computed from a complex Schur form reordered by Givens swaps. The selection must
/// be closed under conjugation (std::domain_error when the computed eigenvalues are not).
/// restriction = V^T A V (k x k, real).
struct InvariantSubspace {
  Eigen::MatrixXd basis;
  Eigen::MatrixXd restriction;
  Eigen::VectorXcd eigenvalues;  ///< The selected eigenvalues (k).
};
InvariantSubspace invariant_subspace(MatRef a,
                                     const std::function<bool(std::complex<double>)>& select);

/// Complex Schur form A = Q T Q^H reordered so that the selected eigenvalues lead; returns the
/// number selected. Exposed for tests.
int ordered_complex_schur(MatRef a, const std::function<bool(std::complex<double>)>& select,
                          Eigen::MatrixXcd& q, Eigen::MatrixXcd& t);

/// X with A X + X B = C (Bartels-Stewart on complex Schur forms). Throws std::domain_error when
/// A and -B share an eigenvalue (relative separation below 1e-13).
Eigen::MatrixXd solve_sylvester(MatRef a, MatRef b, MatRef c);
/// X with A^T X + X A + Q = 0 (continuous Lyapunov).
Eigen::MatrixXd solve_lyapunov(MatRef a, MatRef q);

/// Relative residual ||A^T X + X A - (XB + N) R^-1 (B^T X + N^T) + Q||_F divided by the sum of the
/// norms of the terms.
double care_relative_residual(MatRef a, MatRef b, MatRef q, MatRef r, MatRef n, MatRef x);

struct CareResult {
  Eigen::MatrixXd x;  ///< Stabilizing solution, symmetric positive semidefinite.
  Eigen::MatrixXd k;  ///< R^-1 (B^T X + N^T): u = -K x is optimal (MATLAB's lqr sign).
  Eigen::VectorXcd closed_loop_poles;  ///< eig(A - B K).
  double relative_residual = 0;
  int newton_steps = 0;  ///< Refinement steps taken after the Schur solution.
};
struct CareOptions {
  double max_relative_residual = 1e-9;
  int max_newton_steps = 4;
};
/// Continuous-time ARE A^T X + X A - (XB + N) R^-1 (B^T X + N^T) + Q = 0 by the ordered Schur
/// method on the Hamiltonian (Laub), balanced by a diagonal state scaling, refined by Newton
/// (Kleinman) steps until the relative residual meets the option. N may be empty (zero).
/// Throws std::invalid_argument for bad sizes / R not positive definite, std::domain_error when
/// (A, B) is not stabilizable or (Q, A) has an unobservable mode on the imaginary axis, or when
/// the residual cannot be met.
CareResult solve_care(MatRef a, MatRef b, MatRef q, MatRef r, MatRef n = Eigen::MatrixXd(),
                      const CareOptions& options = {});
/// LQR with cost int x^T Q x + u^T R u + 2 x^T N u dt (seed eq. 4.9): the same as solve_care.
inline CareResult lqr(MatRef a, MatRef b, MatRef q, MatRef r, MatRef n = Eigen::MatrixXd(),
                      const CareOptions& options = {}) {
  return solve_care(a, b, q, r, n, options);
}

/// Uncontrollable eigenvalues of (A, B) with Re >= -margin (PBH test); empty when stabilizable.
Eigen::VectorXcd unstabilizable_modes(MatRef a, MatRef b, double margin = 0.0);

struct DareResult {
  Eigen::MatrixXd
      x;  ///< Stabilizing solution of X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q.
  Eigen::MatrixXd k;  ///< (R + B^T X B)^-1 B^T X A.
  double relative_residual = 0;
  int iterations = 0;
};
/// Discrete ARE by the structure-preserving doubling algorithm (quadratic convergence).
/// Throws std::domain_error when it does not converge (unstabilizable / undetectable).
DareResult solve_dare(MatRef a, MatRef b, MatRef q, MatRef r);

/// Steady-state Kalman filter of x+ = Phi x + Gam u + w, m = H x + v (E ww^T = W, E vv^T = V):
/// predicted covariance P and the measurement-update gain L = P H^T (H P H^T + V)^-1, i.e.
/// x_{k|k} = x_{k|k-1} + L (m_k - H x_{k|k-1}).
struct KalmanGain {
  Eigen::MatrixXd p, l;
  double relative_residual = 0;
};
KalmanGain steady_state_kalman(MatRef phi, MatRef h, MatRef w, MatRef v);

/// Regulator (Francis) equations of seed eq. (4.6) for speed v:
///   v Pi S = A Pi + B Gamma,   0 = C Pi + D Gamma - Q,
/// solved as the Kronecker system of seed eqs. (4.7)-(4.8) (with the speed factor the seed drops).
struct RegulatorSolution {
  Eigen::MatrixXd pi, gamma;
  double relative_residual = 0;
  double condition_estimate = 0;  ///< 1-norm condition estimate of the Kronecker matrix.
};
/// Throws std::domain_error when the system is singular (a transmission zero coincides with an
/// eigenvalue of v S, or the plant is not right-invertible).
RegulatorSolution solve_regulator_equations(MatRef a, MatRef b, MatRef c, MatRef d, MatRef s,
                                            MatRef q, double speed = 1.0);

}  // namespace flexid::control
