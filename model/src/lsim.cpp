#include "flexid/model/lsim.hpp"

#include <stdexcept>
#include <string>

namespace flexid::model {

LsimResult lsim(const LinearModel& model, const Eigen::Ref<const Eigen::MatrixXd>& u,
                double sample_period_s, const Eigen::Ref<const Eigen::VectorXd>& x0) {
  if (u.cols() != model.inputs()) {
    throw std::invalid_argument("lsim: input has " + std::to_string(u.cols()) +
                                " columns, the model has " + std::to_string(model.inputs()) +
                                " inputs");
  }
  if (x0.size() != 0 && x0.size() != model.states()) {
    throw std::invalid_argument("lsim: x0 has " + std::to_string(x0.size()) +
                                " entries, the model has " + std::to_string(model.states()) +
                                " states");
  }
  const LinearModel d = model.is_continuous() ? c2d(model, sample_period_s) : model;
  LsimResult r;
  r.y.resize(u.rows(), d.outputs());
  r.x.resize(u.rows(), d.states());
  Eigen::VectorXd x = x0.size() ? Eigen::VectorXd(x0) : Eigen::VectorXd::Zero(d.states());
  Eigen::VectorXd next(d.states());
  for (Eigen::Index k = 0; k < u.rows(); ++k) {
    r.x.row(k) = x.transpose();
    r.y.row(k).noalias() = (d.c() * x + d.d() * u.row(k).transpose()).transpose();
    next.noalias() = d.a() * x + d.b() * u.row(k).transpose();
    x.swap(next);
  }
  return r;
}

}  // namespace flexid::model
