#pragma once
// Response of a LinearModel to a sampled input (MATLAB's lsim).
#include <Eigen/Dense>

#include "flexid/model/linear_model.hpp"

namespace flexid::model {

struct LsimResult {
  Eigen::MatrixXd y;  ///< samples x outputs
  Eigen::MatrixXd x;  ///< samples x states (state at each sample instant, before the update)
};

/// u: samples x inputs. A discrete model runs at its own period; a continuous one is
/// discretized by ZOH at sample_period_s (the input is held between samples, as on a rig).
/// x0 defaults to zero. Throws std::invalid_argument on size mismatches.
LsimResult lsim(const LinearModel& model, const Eigen::Ref<const Eigen::MatrixXd>& u,
                double sample_period_s = 0.0,
                const Eigen::Ref<const Eigen::VectorXd>& x0 = Eigen::VectorXd());

}  // namespace flexid::model
