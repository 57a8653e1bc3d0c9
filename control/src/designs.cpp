#include "flexid/control/designs.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "flexid/control/planned_trajectory.hpp"
#include "flexid/control/riccati.hpp"
#include "flexid/model/polynomial.hpp"
#include "internal.hpp"

// The stable-inversion design (seed ch. 3) and its controller, the joint PD by pole placement,
// the model-channel helpers every design uses, and the closed-loop runner. The observer, the
// paths and pf-imc, special coordinates and the controller-file registry have files of their own.
namespace flexid::control {

int find_output(const model::LinearModel& m, const std::string& name) {
  for (size_t i = 0; i < m.output_names.size(); ++i) {
    if (m.output_names[i] == name) return static_cast<int>(i);
  }
  if (name == "tip" && m.output_names.empty() && m.outputs() >= 1) return 0;
  return -1;
}

namespace detail {

bool has_rounding_feedthrough(const model::LinearModel& g, int output, int input) {
  const double d = g.d()(output, input);
  const double cb = g.c().row(output).norm() * g.b().col(input).norm();
  return d != 0.0 && std::abs(d) <= 1e-14 * std::max(1.0, cb);
}

model::LinearModel without_feedthrough(const model::LinearModel& g, int output, int input) {
  Eigen::MatrixXd d = g.d();
  d(output, input) = 0.0;
  model::LinearModel out(g.a(), g.b(), g.c(), d, g.sample_period_s());
  out.state_names = g.state_names;
  out.input_names = g.input_names;
  out.output_names = g.output_names;
  out.exact_structure = g.exact_structure;
  return out;
}

int require_output(const model::LinearModel& m, const std::string& name, const char* why) {
  const int i = find_output(m, name);
  if (i < 0) {
    throw std::domain_error(std::string(why) + ": the model has no output named '" + name +
                            "' (outputs: " + std::to_string(m.outputs()) + ")");
  }
  return i;
}

}  // namespace detail

namespace {
using namespace detail;

// ------------------------------------------------------------------ inversion controller
class InversionController final : public Controller {
 public:
  struct Data {
    double ts = 1e-3, kp = 0, kv = 0, rate_filter_s = 0.002;
    bool joint_input = false;
    Eigen::VectorXd u, theta, theta_rate, y;  // tables at ts
    // Plan summary (for the record).
    double tf = 0, yf = 0, y0 = 0, condition = 0;
    Eigen::VectorXd a, b;
    model::LinearModel model;
  };
  explicit InversionController(Data d) : d_(std::move(d)) {
    if (d_.u.size() == 0 || d_.theta.size() != d_.u.size() || d_.theta_rate.size() != d_.u.size() ||
        d_.y.size() != d_.u.size()) {
      throw std::invalid_argument(
          "inversion controller: tables must be non-empty and equally long");
    }
    // The one joint loop; the file keeps the filter as its time constant (rate_filter_s).
    loop_ = model::JointPdLoop(
        {d_.kp, d_.kv, model::velocity_filter_hz_for_time_constant(d_.rate_filter_s, d_.ts)},
        d_.ts);
  }
  std::string type() const override { return "inversion"; }
  std::string description() const override {
    std::ostringstream os;
    os << "stable inversion to yf = " << d_.yf << " m in tf = " << d_.tf << " s, "
       << (d_.joint_input ? "joint-angle input (PD kp = " : "torque + joint PD (kp = ") << d_.kp
       << ", kv = " << d_.kv << ")";
    return os.str();
  }
  double sample_period_s() const override { return d_.ts; }
  struct Ws : Workspace {
    model::JointPdState joint;
  };
  std::unique_ptr<Workspace> make_workspace() const override { return std::make_unique<Ws>(); }
  void reset(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    loop_.reset(ws.joint, m.joint_angle_rad);
    ws.tip_ref_m = d_.y(0);  // the plan's start: the log has a tip_ref_m column
    ws.ticks = 0;
  }
  double update(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    // The velocity estimate starts at the first update's angle.
    if (ws.ticks == 0) loop_.reset(ws.joint, m.joint_angle_rad);
    const long n = d_.u.size();
    long k = std::lround(m.time_s / d_.ts);
    k = std::clamp(k, 0L, n - 1);
    ++ws.ticks;
    ws.tip_ref_m = d_.y(k);
    ws.joint_ref_rad = d_.theta(k);
    // Joint input: the rig's PD of seed eq. 3.22 (no rate feedforward); torque input: u_ff plus
    // the PD on the planned angle and its rate.
    if (d_.joint_input) return loop_.update(ws.joint, m.joint_angle_rad, d_.theta(k));
    return d_.u(k) + loop_.update(ws.joint, m.joint_angle_rad, d_.theta(k), d_.theta_rate(k));
  }
  void save(RecordWriter& out) const override {
    out.text("type", type());
    out.number("sample_period_s", d_.ts);
    out.text("mode", d_.joint_input ? "joint-input" : "torque");
    out.number("kp", d_.kp);
    out.number("kv", d_.kv);
    out.number("rate_filter_s", d_.rate_filter_s);
    out.number("tf_s", d_.tf);
    out.number("y0_m", d_.y0);
    out.number("yf_m", d_.yf);
    out.number("plan_condition_number", d_.condition);
    out.matrix("output_coefficients", d_.a);
    out.matrix("particular_coefficients", d_.b);
    out.matrix("u_table", d_.u);
    out.matrix("theta_table", d_.theta);
    out.matrix("theta_rate_table", d_.theta_rate);
    out.matrix("y_table", d_.y);
    write_model(out, d_.model);
  }
  static std::unique_ptr<Controller> load(const RecordReader& in) {
    Data d;
    d.ts = in.number("sample_period_s");
    d.joint_input = in.text("mode") == "joint-input";
    d.kp = in.number("kp");
    d.kv = in.number("kv");
    d.rate_filter_s = in.number("rate_filter_s");
    d.tf = in.number("tf_s");
    d.y0 = in.number("y0_m");
    d.yf = in.number("yf_m");
    d.condition = in.number("plan_condition_number");
    d.a = in.matrix("output_coefficients");
    d.b = in.matrix("particular_coefficients");
    d.u = in.matrix("u_table");
    d.theta = in.matrix("theta_table");
    d.theta_rate = in.matrix("theta_rate_table");
    d.y = in.matrix("y_table");
    d.model = read_model(in);
    if (!(d.ts > 0)) throw std::invalid_argument(in.where("sample_period_s") + ": must be > 0");
    return std::make_unique<InversionController>(std::move(d));
  }

 private:
  Data d_;
  model::JointPdLoop loop_;
};

}  // namespace

namespace detail {
std::unique_ptr<Controller> load_inversion_controller(const RecordReader& in) {
  return InversionController::load(in);
}
}  // namespace detail

double rigid_inertia_from_model(const model::LinearModel& m) {
  const int hub = require_output(m, "hub", "rigid_inertia_from_model");
  const model::TransferFunction tf = m.transfer_function(hub, 0);
  const Eigen::VectorXd den = model::poly_trim(tf.den, 1e-14),
                        num = model::poly_trim(tf.num, 1e-14);
  // At low frequency the arm is a rigid body: tau/theta = D(s)/N(s) = c0 + c1 s + c2 s^2 + ...
  // with c0 = 0 (no joint spring), c1 = joint viscous friction and c2 = the rigid inertia J.
  // Taylor coefficients of D/N at s = 0 from the ascending coefficients.
  const auto asc = [](const Eigen::VectorXd& p, int k) {
    return k < p.size() ? p(p.size() - 1 - k) : 0.0;
  };
  const double n0 = asc(num, 0);
  if (n0 == 0.0) throw std::domain_error("rigid_inertia_from_model: theta/tau has a zero at s = 0");
  const double c0 = asc(den, 0) / n0;
  const double c1 = (asc(den, 1) - c0 * asc(num, 1)) / n0;
  const double c2 = (asc(den, 2) - c0 * asc(num, 2) - c1 * asc(num, 1)) / n0;
  const double scale = den.cwiseAbs().maxCoeff() / std::abs(n0);
  if (std::abs(c0) > 1e-9 * scale) {
    throw std::domain_error(
        "rigid_inertia_from_model: theta/tau has no integrator (the joint is held by a spring)");
  }
  if (!(c2 > 0.0) || !std::isfinite(c2)) {
    throw std::domain_error("rigid_inertia_from_model: theta/tau has no rigid-body inertia term");
  }
  return c2;
}

model::JointPdGains joint_pd_by_pole_placement(double j, double p) {
  if (!(j > 0) || !(p < 0) || !std::isfinite(j) || !std::isfinite(p)) {
    throw std::invalid_argument("joint_pd_by_pole_placement: needs inertia > 0 and pole < 0, got " +
                                std::to_string(j) + ", " + std::to_string(p));
  }
  return {j * p * p, -2.0 * j * p, 0.0};
}

model::LinearModel joint_closed_loop(const model::LinearModel& plant,
                                     const model::JointPdGains& g) {
  const int hub = require_output(plant, "hub", "joint_closed_loop");
  const Eigen::RowVectorXd ch = plant.c().row(hub);
  if (std::abs(ch.dot(plant.b().col(0))) > 1e-12 * (ch.norm() * plant.b().norm())) {
    throw std::domain_error("joint_closed_loop: theta must not depend directly on the torque");
  }
  const Eigen::RowVectorXd f = g.kp_n_m_per_rad * ch + g.kv_n_m_s_per_rad * ch * plant.a();
  const Eigen::MatrixXd a = plant.a() - plant.b().col(0) * f;
  model::LinearModel out(a, plant.b().col(0) * g.kp_n_m_per_rad, plant.c(), plant.d().col(0) * 0.0);
  out.output_names = plant.output_names;
  out.state_names = plant.state_names;
  out.exact_structure = plant.exact_structure;  // only the velocity rows changed
  return out;
}

InversionDesign design_inversion(const model::LinearModel& plant, const InversionDesignOptions& o) {
  if (!plant.is_continuous() || plant.inputs() != 1) {
    throw std::invalid_argument("design_inversion: needs a continuous single-input model");
  }
  if (!(o.sample_period_s > 0))
    throw std::invalid_argument("design_inversion: sample period must be > 0");
  const int tip = require_output(plant, "tip", "design_inversion");
  const int hub = o.model_is_joint_loop ? -1 : find_output(plant, "hub");
  InversionDesign out;
  out.model = plant;
  InversionController::Data d;
  d.ts = o.sample_period_s;
  d.rate_filter_s = o.rate_filter_s;
  d.joint_input = o.joint_input || o.model_is_joint_loop;
  if (o.model_is_joint_loop) {
    if (!(o.joint_kp > 0) || !(o.joint_kv >= 0)) {
      throw std::invalid_argument(
          "design_inversion: a joint-loop model runs under the PD gains it was identified with "
          "(joint_kp > 0, joint_kv >= 0)");
    }
    out.joint_gains = {o.joint_kp, o.joint_kv, 0.0};
    out.planned_model = plant;
    d.kp = o.joint_kp;
    d.kv = o.joint_kv;
  } else if (o.joint_input) {
    if (hub < 0)
      throw std::domain_error("design_inversion: joint-angle input needs a 'hub' output");
    out.joint_gains = o.joint_kp > 0 ? model::JointPdGains{o.joint_kp, o.joint_kv, 0.0}
                                     : joint_pd_by_pole_placement(rigid_inertia_from_model(plant),
                                                                  o.joint_pole_rad_s);
    out.planned_model = joint_closed_loop(plant, out.joint_gains);
    d.kp = out.joint_gains.kp_n_m_per_rad;
    d.kv = out.joint_gains.kv_n_m_s_per_rad;
  } else {
    if (hub < 0 && (o.kp != 0 || o.kv != 0) && !(o.rigid_radius_m > 0.0)) {
      throw std::domain_error(
          "design_inversion: the joint PD needs a 'hub' output, a rigid radius (theta_d = "
          "y_d / (r + L)) or kp = kv = 0");
    }
    if (!std::isfinite(o.rigid_radius_m) || o.rigid_radius_m < 0.0) {
      throw std::invalid_argument("design_inversion: rigid_radius_m must be >= 0 and finite");
    }
    out.planned_model = plant;
    d.kp = o.kp;
    d.kv = o.kv;
  }
  out.plan = plan_stable_inversion(out.planned_model, o.task, tip, 0);
  const double t_end = std::max(out.plan.settle_time_s, o.task.tf_s) + o.tail_s;
  out.u_table = out.plan.tabulate_input(d.ts, t_end);
  const int samples = static_cast<int>(out.u_table.size());
  {
    // A plan whose input does not come to rest after tf (the seed's eq. 3.20 conditions leave
    // the unstable zero dynamics free there: 1e83 N m by 3.6 s) must never reach a rig.
    const int k_tf = std::min(samples, static_cast<int>(std::ceil(o.task.tf_s / d.ts)) + 1);
    const double during = k_tf > 0 ? out.u_table.head(k_tf).cwiseAbs().maxCoeff() : 0.0;
    const double after =
        samples > k_tf ? out.u_table.tail(samples - k_tf).cwiseAbs().maxCoeff() : 0.0;
    if (!out.u_table.allFinite() || after > 10.0 * during) {
      std::ostringstream os;
      os << "design_inversion: the planned input does not come to rest after tf: max |u| = "
         << during << " until tf = " << o.task.tf_s << " s, " << after << " after it (to " << t_end
         << " s)"
         << (o.task.hold_after_tf ? ""
                                  : "; the plan does not hold the unstable zero dynamics "
                                    "at rest after tf (seed eq. 3.20's conditions): use the "
                                    "default conditions");
      throw std::domain_error(os.str());
    }
  }
  // theta_d and theta_d' from the model state along the plan, in closed form (see
  // planned_trajectory; an RK4 replay only for plans not exactly trackable from rest). The
  // joint-input variant needs no state: its planned input is theta_r itself.
  // Only the two rows needed (hub C and C A) are formed, not the whole state trajectory.
  out.theta_table = Eigen::VectorXd::Zero(samples);
  out.theta_rate_table = Eigen::VectorXd::Zero(samples);
  out.y_table = out.plan.tabulate_output(d.ts, (samples - 1) * d.ts);
  if (d.joint_input) {
    out.theta_table = out.u_table;  // the planned input is theta_r
  } else if (hub >= 0) {
    Eigen::MatrixXd rows(2, plant.states());
    rows.row(0) = plant.c().row(hub);
    rows.row(1) = plant.c().row(hub) * plant.a();
    const Eigen::MatrixXd th =
        planned_trajectory_rows(out.plan, out.planned_model, rows, d.ts, samples, tip, 0).projected;
    out.theta_table = th.row(0).transpose();
    out.theta_rate_table = th.row(1).transpose();
  } else if (o.rigid_radius_m > 0.0) {
    out.theta_table = out.y_table / o.rigid_radius_m;
    out.theta_rate_table =
        out.plan.tabulate_output(d.ts, (samples - 1) * d.ts, 1) / o.rigid_radius_m;
  }
  d.u = d.joint_input ? Eigen::VectorXd::Zero(samples) : out.u_table;
  d.theta = out.theta_table;
  d.theta_rate = out.theta_rate_table;
  d.y = out.y_table;
  d.tf = o.task.tf_s;
  d.yf = o.task.yf;
  d.y0 = o.task.y0;
  d.condition = out.plan.condition_number;
  d.a = out.plan.output_coefficients;
  d.b = out.plan.particular_coefficients;
  d.model = plant;
  for (auto* v : {&d.u, &d.theta, &d.theta_rate, &d.y}) {
    if (!v->allFinite())
      throw std::domain_error("design_inversion: the plan produced non-finite tables");
  }
  out.controller = std::make_shared<InversionController>(std::move(d));
  return out;
}

}  // namespace flexid::control
