// Simulator: options checks, construction and integrator choice, stepping (CVODES or exponential).
#include "flexid/model/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "simulator_impl.hpp"

namespace flexid::model {
namespace detail {

std::string format_double(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

}  // namespace detail

namespace {

using detail::format_double;

// Auto method choice: Adams (non-stiff) while the highest natural frequency of the
// discretization is moderate; BDF once the finite-element modes make the system stiff.
constexpr double kAdamsMaxFrequencyRadS = 5000.0;
constexpr int kMaxFrictionSwitchesPerStep = 200;

void validate_options(const SimulatorOptions& o) {
  auto bad = [](const std::string& name, const std::string& expected, double v) {
    throw std::invalid_argument("simulator option '" + name + "': expected " + expected + ", got " +
                                format_double(v));
  };
  if (o.elements < 1 || o.elements > kMaxElements) {
    bad("elements", "an integer in 1.." + std::to_string(kMaxElements), o.elements);
  }
  if (!(std::isfinite(o.sample_period_s) && o.sample_period_s > 0.0)) {
    bad("sample_period_s", "a finite number > 0", o.sample_period_s);
  }
  if (!(std::isfinite(o.relative_tolerance) && o.relative_tolerance > 0.0 &&
        o.relative_tolerance < 1.0)) {
    bad("relative_tolerance", "a number in (0, 1)", o.relative_tolerance);
  }
  if (!(std::isfinite(o.absolute_tolerance) && o.absolute_tolerance > 0.0)) {
    bad("absolute_tolerance", "a finite number > 0", o.absolute_tolerance);
  }
  if (!(std::isfinite(o.exponential_relative_tolerance) && o.exponential_relative_tolerance > 0.0 &&
        o.exponential_relative_tolerance < 1.0)) {
    bad("exponential_relative_tolerance", "a number in (0, 1)", o.exponential_relative_tolerance);
  }
  if (!(std::isfinite(o.exponential_absolute_tolerance) &&
        o.exponential_absolute_tolerance > 0.0)) {
    bad("exponential_absolute_tolerance", "a finite number > 0", o.exponential_absolute_tolerance);
  }
  if (o.exponential_max_level < 0 || o.exponential_max_level > 24) {
    bad("exponential_max_level", "an integer in [0, 24]", o.exponential_max_level);
  }
  if (!(std::isfinite(o.max_tip_deflection_fraction) && o.max_tip_deflection_fraction > 0.0)) {
    bad("max_tip_deflection_fraction", "a finite number > 0", o.max_tip_deflection_fraction);
  }
  if (!(std::isfinite(o.min_mass_determinant_ratio) && o.min_mass_determinant_ratio > 0.0 &&
        o.min_mass_determinant_ratio < 1.0)) {
    bad("min_mass_determinant_ratio", "a number in (0, 1)", o.min_mass_determinant_ratio);
  }
}

}  // namespace

Simulator::Impl::Impl(const PhysicalParams& p, const SimulatorOptions& o)
    : params(p), opts((validate_options(o), o)), link(p, o.elements) {
  n = link.dofs();
  ne = n - 1;
  ny = 2 * n;
  m = link.mass();
  k = link.stiffness();
  c = link.damping();
  c(0, 0) -= params.joint_viscous_friction_n_m_s_per_rad;  // joint friction handled below
  if (!opts.structural_damping) c.setZero();
  g = Mat::Zero(ne, ne);
  if (opts.nonlinear) {
    // The hub-inertia growth comes from the distance nu of each beam point from the radial
    // line: int rho A nu^2 (+ m_tip nu(L)^2). elastic_mass() also carries the tip's rotary
    // inertia on the tip slope, which turns with the hub and does not move off-axis.
    Mat mnn = link.elastic_mass();
    mnn(ne - 1, ne - 1) -= params.tip_inertia_kg_m2;
    g = mnn - link.geometric_stiffness_per_rate2().bottomRightCorner(ne, ne);
    g = 0.5 * (g + g.transpose());
  }
  m_inv = m.llt().solve(Mat::Identity(n, n));
  m_inv = 0.5 * (m_inv + m_inv.transpose());
  const Mat mee = m.bottomRightCorner(ne, ne);
  mee_inv = mee.llt().solve(Mat::Identity(ne, ne));
  u = m_inv.col(0);
  u0 = u(0);
  b = m.col(0).tail(ne);
  tip_row = link.tip_displacement_row();
  deflection_tip_row = link.deflection_row(params.beam_length_m);

  if (opts.friction) {
    viscous = params.joint_viscous_friction_n_m_s_per_rad;
    coulomb = params.joint_coulomb_friction_n_m;
    breakaway = params.joint_static_friction_n_m > 0.0 ? params.joint_static_friction_n_m : coulomb;
    stick_slip = coulomb > 0.0 || breakaway > 0.0;
  }

  f.resize(n);
  qdd.resize(n);
  gw.resize(ne);
  gwd.resize(ne);
  tmp_n.resize(n);
  y.resize(ny);
  ydot_scratch.resize(ny);
  a.resize(n, n);
  dfdq.resize(n, n);
  dfdqd.resize(n, n);
  dq.resize(n, n);
  dqd.resize(n, n);
  acceleration = Vec::Zero(n);

  if (opts.method == IntegrationMethod::kExponential) {
    detail::ExponentialModel em;
    em.m = m;
    em.k = k;
    em.c = c;
    em.g = g;
    em.m_inv = m_inv;
    em.mee_inv = mee_inv;
    em.u = u;
    em.b = b;
    em.u0 = u0;
    em.deflection_tip_row = deflection_tip_row;
    em.nonlinear = opts.nonlinear;
    em.viscous = viscous;
    em.coulomb = coulomb;
    em.breakaway = breakaway;
    em.stick_slip = stick_slip;
    em.sample_period_s = opts.sample_period_s;
    em.relative_tolerance = opts.exponential_relative_tolerance;
    em.absolute_tolerance = opts.exponential_absolute_tolerance;
    em.max_accuracy_level = opts.exponential_max_level;
    fast = detail::make_exponential_integrator(em);
    return;
  }
  detail::CvodesSettings settings;
  settings.relative_tolerance = opts.relative_tolerance;
  settings.absolute_tolerance = opts.absolute_tolerance;
  IntegrationMethod method = opts.method;
  if (method == IntegrationMethod::kAuto) {
    const double w_max = link.natural_frequencies_rad_s().maxCoeff();
    method = w_max <= kAdamsMaxFrequencyRadS ? IntegrationMethod::kAdams : IntegrationMethod::kBdf;
  }
  adams = method == IntegrationMethod::kAdams;
  settings.method = method == IntegrationMethod::kAdams ? detail::LinearMultistep::kAdams
                                                        : detail::LinearMultistep::kBdf;
  integrator = std::make_unique<detail::CvodesIntegrator>(ny, stick_slip ? 2 : 0, this, settings);
}

// kExponential: one sample period (same ZOH, saturation and friction-mode logic as CVODES).
void Simulator::Impl::fast_step(double joint_input, double t1, SimStep& out) {
  load_state();
  if (need_restart || joint_input != input) {
    input = joint_input;
    prepare_restart();
    need_restart = false;
  }
  bool is_stuck = mode == Mode::kStick;
  detail::ExponentialStepResult r;
  try {
    r = fast->advance(y.data(), input, is_stuck, slip_direction, kMaxFrictionSwitchesPerStep);
  } catch (const detail::FrictionChatter& e) {
    need_restart = true;
    throw ValidityError("simulator: at t = " + format_double(state.time_s + e.offset_s) +
                        " s more than " + std::to_string(kMaxFrictionSwitchesPerStep) +
                        " stick/slip switches in one sample period (friction chatter)");
  }
  mode = is_stuck ? Mode::kStick : Mode::kSlip;
  fast_substeps += r.substeps;
  fast_evaluations += r.nonlinear_evaluations;
  try {
    check_validity_values(r.tip_deflection_m, r.mass_determinant_ratio, t1);
  } catch (...) {
    need_restart = true;
    throw;
  }
  if (r.friction_switches > 0) {
    out.last_friction_switch_time_s = state.time_s + r.last_switch_offset_s;
  }
  store_state(t1);
  ++step_index;
  last_friction = r.friction_torque_n_m;
  acceleration_current = false;
  out.friction_switches = r.friction_switches;
  out.integrator_steps = r.substeps;
}

Simulator::Simulator(const PhysicalParams& p, const SimulatorOptions& o)
    : impl_(std::make_unique<Impl>(p, o)) {
  reset();
}

Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;

void Simulator::reset(const SimState& s) {
  Impl& im = *impl_;
  const int n = im.n;
  auto check_size = [n](const Eigen::VectorXd& v, const char* name) {
    if (v.size() != 0 && v.size() != n) {
      throw std::invalid_argument(std::string("Simulator::reset: state ") + name + " has " +
                                  std::to_string(v.size()) + " entries, expected " +
                                  std::to_string(n) + " (theta and 2 per element) or none");
    }
    if (!v.allFinite()) {
      throw std::invalid_argument(std::string("Simulator::reset: state ") + name +
                                  " has a non-finite entry");
    }
  };
  check_size(s.q, "q");
  check_size(s.qdot, "qdot");
  if (!std::isfinite(s.time_s)) {
    throw std::invalid_argument("Simulator::reset: time_s must be finite");
  }
  SimState next;
  next.q = s.q.size() ? s.q : Eigen::VectorXd::Zero(n);
  next.qdot = s.qdot.size() ? s.qdot : Eigen::VectorXd::Zero(n);
  next.time_s = s.time_s;
  im.check_validity(next.q, next.time_s);
  im.state = std::move(next);
  im.start_time = s.time_s;
  im.step_index = 0;
  im.input = 0.0;
  im.mode = Impl::Mode::kSlip;
  im.slip_direction = 0.0;
  im.load_state();
  im.prepare_restart();
  if (im.mode == Impl::Mode::kStick) im.state.qdot(0) = 0.0;
  im.need_restart = true;
  im.finish_sample();
}

SimStep Simulator::step(double torque_command_n_m, double disturbance_torque_n_m) {
  Impl& im = *impl_;
  if (!std::isfinite(torque_command_n_m) || !std::isfinite(disturbance_torque_n_m)) {
    throw std::invalid_argument("Simulator::step: torque command and disturbance must be finite");
  }
  SimStep out;
  const double limit = im.params.torque_limit_n_m;
  out.commanded_torque_n_m = torque_command_n_m;
  out.applied_torque_n_m = std::clamp(torque_command_n_m, -limit, limit);
  out.saturated = out.applied_torque_n_m != torque_command_n_m;
  out.disturbance_torque_n_m = disturbance_torque_n_m;
  const double joint_input = out.applied_torque_n_m + disturbance_torque_n_m;

  const double t0 = im.state.time_s;
  const double t1 =
      im.start_time + static_cast<double>(im.step_index + 1) * im.opts.sample_period_s;
  if (im.fast) {
    im.fast_step(joint_input, t1, out);
    out.time_s = t1;
    out.friction_torque_n_m = im.last_friction;
    out.stuck = im.mode == Impl::Mode::kStick;
    return out;
  }
  const long steps_before = im.integrator->total_steps();
  im.load_state();
  try {
    // Inputs are held over the period; the integrator keeps its history across samples while
    // the input stays the same and restarts at the sample instant when it changes (ZOH
    // discontinuity), so it never integrates across a jump in the right-hand side.
    if (im.need_restart || joint_input != im.input) {
      im.input = joint_input;
      im.prepare_restart();
      im.integrator->restart(t0, im.y.data());
      im.need_restart = false;
    }
    double t = t0;
    while (true) {
      const auto r = im.integrator->advance(t1, im.y.data(), &t);
      if (r == detail::CvodesIntegrator::Result::kReachedTime) break;
      if (++out.friction_switches > kMaxFrictionSwitchesPerStep) {
        throw ValidityError("simulator: at t = " + format_double(t) + " s more than " +
                            std::to_string(kMaxFrictionSwitchesPerStep) +
                            " stick/slip switches in one sample period (friction chatter)");
      }
      out.last_friction_switch_time_s = t;
      if (im.mode == Impl::Mode::kSlip) im.y(im.n) = 0.0;  // theta' reached zero
      im.decide_mode_at_rest();
      im.integrator->restart(t, im.y.data());
    }
  } catch (const detail::CvodesError& e) {
    im.need_restart = true;
    throw ValidityError(std::string("simulator: integration failed at t = ") + format_double(t0) +
                        " s: " + e.what());
  }
  // Validate before committing: the simulator keeps the last valid state.
  const Eigen::Map<const Eigen::VectorXd> q_new(im.y.data(), im.n);
  try {
    im.check_validity(q_new, t1);
  } catch (...) {
    im.need_restart = true;
    throw;
  }
  im.store_state(t1);
  ++im.step_index;
  im.finish_sample();
  out.time_s = t1;
  out.friction_torque_n_m = im.last_friction;
  out.stuck = im.mode == Impl::Mode::kStick;
  out.integrator_steps = im.integrator->total_steps() - steps_before;
  return out;
}

const SimState& Simulator::state() const { return impl_->state; }
const Eigen::VectorXd& Simulator::acceleration() const { return impl_->current_acceleration(); }
double Simulator::time_s() const { return impl_->state.time_s; }
double Simulator::hub_angle_rad() const { return impl_->state.q(0); }
double Simulator::hub_rate_rad_s() const { return impl_->state.qdot(0); }
double Simulator::tip_displacement_m() const { return impl_->tip_row.dot(impl_->state.q); }
double Simulator::tip_deflection_m() const { return impl_->deflection_tip_row.dot(impl_->state.q); }
double Simulator::curvature_per_m(double s_from_root_m) const {
  return impl_->link.curvature_at(s_from_root_m, impl_->state.q);
}
double Simulator::energy_j() const {
  const Impl& im = *impl_;
  const auto& q = im.state.q;
  const auto& qd = im.state.qdot;
  im.tmp_n.noalias() = im.m * qd;
  double kinetic = 0.5 * qd.dot(im.tmp_n);
  if (im.opts.nonlinear) {
    const auto w = q.tail(im.ne);
    im.gw.noalias() = im.g * w;
    kinetic += 0.5 * qd(0) * qd(0) * w.dot(im.gw);
  }
  im.tmp_n.noalias() = im.k * q;
  return kinetic + 0.5 * q.dot(im.tmp_n);
}
IntegratorStatistics Simulator::integrator_statistics() const {
  if (impl_->fast) {
    IntegratorStatistics s;
    s.steps = impl_->fast_substeps;
    s.rhs_evaluations = impl_->fast_evaluations;
    s.exponential = true;
    return s;
  }
  const detail::CvodesStatistics c = impl_->integrator->statistics();
  IntegratorStatistics s;
  s.steps = c.steps;
  s.rhs_evaluations = c.rhs_evaluations;
  s.restarts = c.restarts;
  s.error_test_failures = c.error_test_failures;
  s.nonlinear_convergence_failures = c.nonlinear_convergence_failures;
  s.jacobian_evaluations = c.jacobian_evaluations;
  s.last_step_s = c.last_step_s;
  s.last_order = c.last_order;
  s.adams = impl_->adams;
  return s;
}

bool Simulator::stuck() const { return impl_->mode == Impl::Mode::kStick; }
const FlexibleLinkModel& Simulator::link() const { return impl_->link; }
const SimulatorOptions& Simulator::options() const { return impl_->opts; }
const PhysicalParams& Simulator::params() const { return impl_->params; }

Eigen::VectorXd Simulator::rhs(const Eigen::VectorXd& y, double input_torque_n_m) const {
  Impl& im = *impl_;
  if (y.size() != im.ny) {
    throw std::invalid_argument("Simulator::rhs: y has " + std::to_string(y.size()) +
                                " entries, expected " + std::to_string(im.ny));
  }
  const double saved = im.input;
  im.input = input_torque_n_m;
  Eigen::VectorXd out(im.ny);
  im.rhs(0.0, y.data(), out.data());
  im.input = saved;
  return out;
}

Eigen::MatrixXd Simulator::jacobian(const Eigen::VectorXd& y, double input_torque_n_m) const {
  Impl& im = *impl_;
  if (y.size() != im.ny) {
    throw std::invalid_argument("Simulator::jacobian: y has " + std::to_string(y.size()) +
                                " entries, expected " + std::to_string(im.ny));
  }
  const double saved = im.input;
  im.input = input_torque_n_m;
  Eigen::MatrixXd out(im.ny, im.ny);
  im.jacobian(0.0, y.data(), nullptr, out.data());
  im.input = saved;
  return out;
}

IntegrationMethod parse_integrator(const std::string& name) {
  if (name == "cvodes") return IntegrationMethod::kAuto;
  if (name == "exponential") return IntegrationMethod::kExponential;
  throw std::invalid_argument("unknown integrator '" + name + "' (known: cvodes, exponential)");
}

std::string integrator_name(IntegrationMethod method) {
  return method == IntegrationMethod::kExponential ? "exponential" : "cvodes";
}

}  // namespace flexid::model
