// Simulator::Impl's model: equations of motion, CVODES callbacks, friction modes, validity.
#include <cmath>
#include <string>

#include "simulator_impl.hpp"

namespace flexid::model {
namespace {

using detail::format_double;

}  // namespace

// --- Equations of motion --------------------------------------------------------------------

// Generalized forces without joint friction: f = e0 input - K q - C q' - h(q, q'), and the
// quadratic-model quantities delta = w^T G w, G w, G w'.
template <typename Q, typename QD>
double Simulator::Impl::forces(const Q& q, const QD& qd, double tau) const {
  const auto w = q.tail(ne);
  const auto wd = qd.tail(ne);
  const double thd = qd(0);
  f.noalias() = -k * q;
  f.noalias() -= c * qd;
  f(0) += tau;
  double delta = 0.0;
  if (opts.nonlinear) {
    gw.noalias() = g * w;
    gwd.noalias() = g * wd;
    delta = w.dot(gw);
    f(0) -= 2.0 * thd * w.dot(gwd);  // Coriolis: d/dt (w^T G w) theta'
    f.tail(ne) += thd * thd * gw;    // centrifugal softening (M_nn) and stiffening (K_g)
  } else {
    gw.setZero();
    gwd.setZero();
  }
  return delta;
}

// Friction torque while slipping.
double Simulator::Impl::slip_friction(double thd) const {
  return -viscous * thd - coulomb * slip_direction;
}

// q'' for the given mode; returns the joint friction torque (the holding reaction if stuck).
template <typename Q, typename QD>
double Simulator::Impl::accelerations(const Q& q, const QD& qd, Mode md, double* delta_out) const {
  const double delta = forces(q, qd, input);
  if (delta_out) *delta_out = delta;
  if (md == Mode::kStick) {
    qdd(0) = 0.0;
    qdd.tail(ne).noalias() = mee_inv * f.tail(ne);
    return b.dot(qdd.tail(ne)) - f(0);
  }
  const double fr = slip_friction(qd(0));
  f(0) += fr;
  // M(q) = M(0) + delta e0 e0^T: Sherman-Morrison on the constant inverse.
  qdd.noalias() = m_inv * f;
  qdd -= (delta * u.dot(f) / (1.0 + delta * u0)) * u;
  return fr;
}

// Friction torque that would hold the hub still at state (q, q') with the current input.
template <typename Q, typename QD>
double Simulator::Impl::holding_torque(const Q& q, const QD& qd) const {
  return accelerations(q, qd, Mode::kStick);
}

// The Jacobian of [q'; q''] w.r.t. [q; q'] in mode md, column-major into jac (ny x ny).
template <typename Q, typename QD>
void Simulator::Impl::jacobian_into(const Q& q, const QD& qd, Mode md, double* jac) const {
  Eigen::Map<Mat> j(jac, ny, ny);
  j.setZero();
  j.topRightCorner(n, n).setIdentity();
  double delta = 0.0;
  accelerations(q, qd, md, &delta);  // fills f (with friction if slipping), gw, gwd
  const double thd = qd(0);
  dfdq = -k;
  dfdqd = -c;
  if (opts.nonlinear) {
    dfdq.row(0).tail(ne) -= 2.0 * thd * gwd.transpose();
    dfdq.bottomRightCorner(ne, ne) += thd * thd * g;
    const auto w = q.tail(ne);
    dfdqd(0, 0) -= 2.0 * w.dot(gwd);
    dfdqd.row(0).tail(ne) -= 2.0 * thd * gw.transpose();
    dfdqd.col(0).tail(ne) += 2.0 * thd * gw;
  }
  if (md == Mode::kStick) {
    j.block(n + 1, 0, ne, n).noalias() = mee_inv * dfdq.bottomRows(ne);
    j.block(n + 1, n, ne, n).noalias() = mee_inv * dfdqd.bottomRows(ne);
    return;
  }
  dfdqd(0, 0) -= viscous;
  const double s = delta / (1.0 + delta * u0);
  a = m_inv;
  a.noalias() -= s * u * u.transpose();
  dq.noalias() = a * dfdq;
  dqd.noalias() = a * dfdqd;
  if (opts.nonlinear) {
    // d/dw of -delta/(1 + delta u0) u (u^T f) with d delta/dw = 2 G w.
    const double scale = -u.dot(f) / ((1.0 + delta * u0) * (1.0 + delta * u0));
    dq.rightCols(ne).noalias() += (scale * 2.0) * u * gw.transpose();
  }
  j.bottomLeftCorner(n, n) = dq;
  j.bottomRightCorner(n, n) = dqd;
}

// --- OdeSystem ------------------------------------------------------------------------------

int Simulator::Impl::rhs(double, const double* yp, double* ydot) {
  const ConstMapVec yv(yp, ny);
  Eigen::Map<Vec> yd(ydot, ny);
  accelerations(yv.head(n), yv.tail(n), mode);
  yd.head(n) = yv.tail(n);
  if (mode == Mode::kStick) yd(0) = 0.0;
  yd.tail(n) = qdd;
  return 0;
}

int Simulator::Impl::jacobian(double, const double* yp, const double*, double* jac) {
  const ConstMapVec yv(yp, ny);
  jacobian_into(yv.head(n), yv.tail(n), mode, jac);
  if (mode == Mode::kStick) jac[0 + n * ny] = 0.0;  // d theta_dot/d theta' held at 0
  return 0;
}

int Simulator::Impl::roots(double, const double* yp, double* gout) {
  const ConstMapVec yv(yp, ny);
  if (mode == Mode::kSlip) {
    gout[0] = yv(n);  // theta' crossing zero: stick or reverse
    gout[1] = 1.0;
  } else {
    const double hold = holding_torque(yv.head(n), yv.tail(n));
    gout[0] = breakaway - hold;
    gout[1] = breakaway + hold;
  }
  return 0;
}

// --- Hybrid friction logic ------------------------------------------------------------------

// Decides stick or slip at a state with theta' = 0 (or when stuck): stick while the holding
// torque is within the break-away level, else slip in the direction the net torque drives.
void Simulator::Impl::decide_mode_at_rest() {
  const double hold = holding_torque(y.head(n), y.tail(n));
  if (std::abs(hold) <= breakaway) {
    mode = Mode::kStick;
    slip_direction = 0.0;
    y(n) = 0.0;
  } else {
    mode = Mode::kSlip;
    slip_direction = hold > 0.0 ? -1.0 : 1.0;
  }
}

void Simulator::Impl::prepare_restart() {
  if (!stick_slip) {
    mode = Mode::kSlip;
    slip_direction = 0.0;
    return;
  }
  const double thd = y(n);
  if (mode == Mode::kStick || thd == 0.0) {
    decide_mode_at_rest();
  } else {
    mode = Mode::kSlip;
    slip_direction = thd > 0.0 ? 1.0 : -1.0;
  }
}

void Simulator::Impl::load_state() {
  y.head(n) = state.q;
  y.tail(n) = state.qdot;
}

void Simulator::Impl::store_state(double t) {
  state.q = y.head(n);
  state.qdot = y.tail(n);
  state.time_s = t;
}

void Simulator::Impl::check_validity_values(double nu_l, double ratio, double t) const {
  const double limit = opts.max_tip_deflection_fraction * params.beam_length_m;
  if (!(std::abs(nu_l) <= limit)) {
    throw ValidityError("simulator: at t = " + format_double(t) +
                        " s the tip deflection |nu(L)| = " + format_double(std::abs(nu_l)) +
                        " m exceeds " + format_double(opts.max_tip_deflection_fraction) +
                        " x L = " + format_double(limit) +
                        " m, beyond which the model quadratic in the deformation is not valid "
                        "(reduce the torque or raise max_tip_deflection_fraction)");
  }
  if (!(ratio >= opts.min_mass_determinant_ratio)) {
    throw ValidityError("simulator: at t = " + format_double(t) +
                        " s the mass matrix M(q) is losing positive definiteness (det M(q) / "
                        "det M(0) = " +
                        format_double(ratio) + " < " +
                        format_double(opts.min_mass_determinant_ratio) +
                        "): the deformation is outside the quadratic model's validity");
  }
}

void Simulator::Impl::finish_sample() {
  last_friction = accelerations(state.q, state.qdot, mode);
  acceleration = qdd;
  acceleration_current = true;
}

const Simulator::Impl::Vec& Simulator::Impl::current_acceleration() const {
  if (!acceleration_current) {
    accelerations(state.q, state.qdot, mode);
    acceleration = qdd;
    acceleration_current = true;
  }
  return acceleration;
}

}  // namespace flexid::model
