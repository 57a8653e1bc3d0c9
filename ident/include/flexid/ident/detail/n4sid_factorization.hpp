#pragma once
// Internal to flexid, not part of its API: fit_n4sid with the factorization behind its LQ step
// chosen, so that tests can compare the fast path with the reference one on the same data.
#include <Eigen/Dense>

#include "flexid/ident/subspace.hpp"

namespace flexid::ident::detail {

enum class N4sidFactorization {
  /// What fit_n4sid does: the Cholesky factor of the block Hankel matrix's Gram matrix
  /// (kGramCholesky), or the Householder QR of the Hankel matrix (kHouseholderQr) when the Gram
  /// matrix is too ill-conditioned for it (noise-free data of an exactly low order).
  kAuto,
  kGramCholesky,   ///< (reported in `used` only)
  kHouseholderQr,  ///< The QR of the N x 2 s (m + p) Hankel matrix, always.
};

/// fit_n4sid(u, Y, ts, options) with the LQ step's factorization requested (kAuto or
/// kHouseholderQr); the one that ran is stored in *used when given.
N4sidFit fit_n4sid(const Eigen::Ref<const Eigen::MatrixXd>& u,
                   const Eigen::Ref<const Eigen::MatrixXd>& Y, double ts,
                   const N4sidOptions& options, N4sidFactorization factorization,
                   N4sidFactorization* used = nullptr);

}  // namespace flexid::ident::detail
