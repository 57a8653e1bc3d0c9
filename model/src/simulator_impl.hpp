#pragma once
// Private: Simulator::Impl, the nonlinear model behind Simulator (shared by simulator*.cpp).
#include <Eigen/Dense>
#include <memory>
#include <string>

#include "cvodes_integrator.hpp"
#include "flexid/model/simulator.hpp"
#include "simulator_fast.hpp"

namespace flexid::model {
namespace detail {

std::string format_double(double v);

}  // namespace detail

struct Simulator::Impl final : detail::OdeSystem {
  using Vec = Eigen::VectorXd;
  using Mat = Eigen::MatrixXd;
  using ConstMapVec = Eigen::Map<const Eigen::VectorXd>;

  enum class Mode { kSlip, kStick };

  PhysicalParams params;
  SimulatorOptions opts;
  FlexibleLinkModel link;
  int n, ne, ny;

  // Constant matrices of the quadratic model (see simulator.hpp / docs/simulator.md).
  Mat m, k, c;      // M(0), K, C (structural damping only; joint friction is separate)
  Mat g;            // G = M_nn - K_g on the elastic coordinates (zero if linear)
  Mat m_inv;        // M(0)^-1
  Mat mee_inv;      // M_ee^-1 (the hub held still)
  Vec u;            // M(0)^-1 e_0
  Vec b;            // M_e0: rigid-elastic coupling
  double u0 = 0.0;  // e_0^T M(0)^-1 e_0
  Eigen::RowVectorXd tip_row, deflection_tip_row;

  double viscous = 0.0, coulomb = 0.0, breakaway = 0.0;
  bool stick_slip = false;  // Coulomb or stiction present: hybrid friction with root finding

  // Hybrid friction state.
  Mode mode = Mode::kSlip;
  double slip_direction = 0.0;  // sign of theta' while slipping against Coulomb friction
  double input = 0.0;           // held torque at the joint: saturated command + disturbance
  bool need_restart = true;
  bool adams = false;

  // Workspace (no allocation in step()).
  mutable Vec f, qdd, gw, gwd, tmp_n, y, ydot_scratch;
  mutable Mat a, dfdq, dfdqd, dq, dqd;

  SimState state;
  mutable Vec acceleration;
  mutable bool acceleration_current = false;  // the fast path computes q'' only on request
  long step_index = 0;
  double start_time = 0.0;
  double last_friction = 0.0;

  std::unique_ptr<detail::CvodesIntegrator> integrator;  // CVODES methods
  std::unique_ptr<detail::ExponentialIntegrator> fast;   // kExponential
  long fast_substeps = 0, fast_evaluations = 0;

  // simulator.cpp
  Impl(const PhysicalParams& p, const SimulatorOptions& o);

  // --- Equations of motion (simulator_model.cpp) -------------------------------------------------

  template <typename Q, typename QD>
  double forces(const Q& q, const QD& qd, double tau) const;
  double slip_friction(double thd) const;
  template <typename Q, typename QD>
  double accelerations(const Q& q, const QD& qd, Mode md, double* delta_out = nullptr) const;
  template <typename Q, typename QD>
  double holding_torque(const Q& q, const QD& qd) const;
  template <typename Q, typename QD>
  void jacobian_into(const Q& q, const QD& qd, Mode md, double* jac) const;

  // --- OdeSystem (simulator_model.cpp) -----------------------------------------------------------

  int rhs(double, const double* yp, double* ydot) override;
  int jacobian(double, const double* yp, const double*, double* jac) override;
  int roots(double, const double* yp, double* gout) override;

  // --- Hybrid friction logic and validity (simulator_model.cpp) ----------------------------------

  void decide_mode_at_rest();
  void prepare_restart();
  void load_state();
  void store_state(double t);

  template <typename Q>
  double mass_determinant_ratio(const Q& q) const {
    if (!opts.nonlinear) return 1.0;
    const auto w = q.tail(ne);
    gw.noalias() = g * w;
    return 1.0 + w.dot(gw) * u0;
  }

  template <typename Q>
  void check_validity(const Q& q, double t) const {
    check_validity_values(deflection_tip_row.dot(q), mass_determinant_ratio(q), t);
  }

  void check_validity_values(double nu_l, double ratio, double t) const;
  void finish_sample();
  const Vec& current_acceleration() const;

  // --- Exponential path (simulator.cpp) ----------------------------------------------------------

  void fast_step(double joint_input, double t1, SimStep& out);
};

}  // namespace flexid::model
