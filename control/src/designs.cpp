#include "flexid/control/designs.hpp"

#include <algorithm>
#include <memory>
#include <set>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/normal_form.hpp"
#include "flexid/control/riccati.hpp"
#include "internal.hpp"
#include "flexid/model/names.hpp"
#include "flexid/model/polynomial.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::control {

void require_finite(std::string_view key, const Eigen::MatrixXd& m) {
  if (!m.allFinite()) {
    throw std::domain_error("controller value '" + std::string(key) +
                            "' has a non-finite entry; refusing to write it");
  }
}
void require_finite(std::string_view key, double v) {
  if (!std::isfinite(v)) {
    throw std::domain_error("controller value '" + std::string(key) +
                            "' is not finite; refusing to write it");
  }
}

int find_output(const model::LinearModel& m, const std::string& name) {
  for (size_t i = 0; i < m.output_names.size(); ++i) {
    if (m.output_names[i] == name) return static_cast<int>(i);
  }
  if (name == "tip" && m.output_names.empty() && m.outputs() >= 1) return 0;
  return -1;
}

namespace detail {

Eigen::MatrixXd zero_dynamics_particular(const Eigen::Ref<const Eigen::MatrixXd>& m,
                                         const Eigen::Ref<const Eigen::VectorXd>& b) {
  const int p = static_cast<int>(b.size());
  const Eigen::VectorXd points = b;
  Eigen::MatrixXd xb = Eigen::MatrixXd::Zero(m.rows(), p);  // x_p's control points
  for (int j = 0; j < p && j < m.cols(); ++j) {
    xb.noalias() += m.col(j) * bernstein_derivative(points, j).transpose();
  }
  return xb;
}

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

void write_model(RecordWriter& out, const model::LinearModel& m) {
  out.begin("model");
  out.matrix("A", m.a());
  out.matrix("B", m.b());
  out.matrix("C", m.c());
  out.matrix("D", m.d());
  out.number("Ts", m.sample_period_s());
  std::string names;
  for (size_t i = 0; i < m.output_names.size(); ++i) names += (i ? "," : "") + m.output_names[i];
  out.text("output_names", names);
  out.end();
}

model::LinearModel read_model(const RecordReader& in) {
  const auto r = in.child("model");
  model::LinearModel m(r->matrix("A"), r->matrix("B"), r->matrix("C"), r->matrix("D"),
                       r->number("Ts"));
  const std::string names = r->has("output_names") ? r->text("output_names") : "";
  std::stringstream ss(names);
  std::string item;
  while (std::getline(ss, item, ',')) m.output_names.push_back(item);
  return m;
}

// Observer at run time.
void ObserverRuntime::save(RecordWriter& out) const {
    out.begin("observer");
    out.matrix("Phi", d.phi);
    out.matrix("Gamma", d.gam);
    out.matrix("H", d.h);
    out.matrix("L", d.l);
    Eigen::MatrixXd ch(1, d.channels.size());
    for (size_t i = 0; i < d.channels.size(); ++i) ch(0, i) = d.channels[i];
    out.matrix("channels", ch);
    if (d.tip_weights.size() > 0) out.matrix("tip_weights", d.tip_weights);
    out.end();
}
void ObserverRuntime::load(const RecordReader& in) {
    const auto r = in.child("observer");
    d.phi = r->matrix("Phi");
    d.gam = r->matrix("Gamma");
    d.h = r->matrix("H");
    d.l = r->matrix("L");
    const Eigen::MatrixXd ch = r->matrix("channels");
    d.channels.clear();
    for (Eigen::Index i = 0; i < ch.size(); ++i) {
      const int c = static_cast<int>(ch(i));
      if (c < 0 || c > 4 || c != ch(i)) {
        throw std::invalid_argument(in.where("observer") + ": channels: expected 0..4, got " +
                                    std::to_string(ch(i)));
      }
      d.channels.push_back(c);
    }
    d.tip_weights = Eigen::RowVectorXd();
    if (r->has("tip_weights")) d.tip_weights = r->matrix("tip_weights").reshaped().transpose();
    const bool needs_weights =
        std::find(d.channels.begin(), d.channels.end(), 4) != d.channels.end();
    if (needs_weights && d.tip_weights.size() != 4) {
      throw std::invalid_argument(in.where("observer") +
                                  ": the reconstructed tip (channel 4) needs tip_weights (4 values)");
    }
    if (d.phi.rows() != d.phi.cols() || d.gam.rows() != d.phi.rows() || d.h.cols() != d.phi.rows() ||
        d.l.rows() != d.phi.rows() || d.l.cols() != d.h.rows() ||
        static_cast<Eigen::Index>(d.channels.size()) != d.h.rows()) {
      throw std::invalid_argument(in.where("observer") + ": inconsistent observer sizes");
    }
    enabled = true;
}

void ObserverState::size(const ObserverDesign& d) {
  x_pred = Eigen::VectorXd::Zero(d.phi.rows());
  x = x_pred;
  meas = Eigen::VectorXd::Zero(d.h.rows());
  innov = meas;
}

namespace {
double channel_value(const ObserverDesign& d, const Measurement& m, int ch) {
  if (ch == 4) {
    return d.tip_weights(0) * m.joint_angle_rad + d.tip_weights(1) * m.gauge_curvature_per_m[0] +
           d.tip_weights(2) * m.gauge_curvature_per_m[1] + d.tip_weights(3) * m.gauge_curvature_per_m[2];
  }
  return ch == 0 ? m.joint_angle_rad : m.gauge_curvature_per_m[ch - 1];
}
}  // namespace

// x_{k|k} from the measurement (or the given state).
const Eigen::VectorXd& observer_correct(const ObserverDesign& d, ObserverState& s,
                                        const Measurement& m) {
  if (m.state && m.state_size == s.x.size()) {
    for (Eigen::Index i = 0; i < s.x.size(); ++i) s.x(i) = m.state[i];
    return s.x;
  }
  for (size_t i = 0; i < d.channels.size(); ++i) s.meas(i) = channel_value(d, m, d.channels[i]);
  s.innov.noalias() = s.meas - d.h * s.x_pred;
  s.x = s.x_pred;
  s.x.noalias() += d.l * s.innov;
  return s.x;
}
void observer_predict(const ObserverDesign& d, ObserverState& s, double u) {
  s.x_pred.noalias() = d.phi * s.x;
  s.x_pred += d.gam.col(0) * u;
}
// Initial state: least-squares fit of the measurement at rest.
void observer_reset(const ObserverDesign& d, ObserverState& s, const Measurement& m) {
  s.size(d);
  if (m.state && m.state_size == s.x.size()) {
    for (Eigen::Index i = 0; i < s.x.size(); ++i) s.x_pred(i) = m.state[i];
    return;
  }
  for (size_t i = 0; i < d.channels.size(); ++i) s.meas(i) = channel_value(d, m, d.channels[i]);
  s.x_pred = d.h.completeOrthogonalDecomposition().solve(s.meas);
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
      throw std::invalid_argument("inversion controller: tables must be non-empty and equally long");
    }
    // The one joint loop; the file keeps the filter as its time constant (rate_filter_s).
    loop_ = model::JointPdLoop(
        {d_.kp, d_.kv, model::velocity_filter_hz_for_time_constant(d_.rate_filter_s, d_.ts)}, d_.ts);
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
    ws.reference_m = d_.y(k);
    ws.joint_reference_rad = d_.theta(k);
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

double rigid_inertia_from_model(const model::LinearModel& m) {
  const int hub = require_output(m, "hub", "rigid_inertia_from_model");
  const model::TransferFunction tf = m.transfer_function(hub, 0);
  const Eigen::VectorXd den = model::poly_trim(tf.den, 1e-14), num = model::poly_trim(tf.num, 1e-14);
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

model::LinearModel joint_closed_loop(const model::LinearModel& plant, const model::JointPdGains& g) {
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

ObserverDesign design_observer(const model::LinearModel& m, double ts, const ObserverOptions& o) {
  if (!m.is_continuous()) throw std::invalid_argument("design_observer: needs a continuous model");
  ObserverDesign d;
  std::vector<int> rows;
  const char* names[4] = {"hub", "gauge1", "gauge2", "gauge3"};
  for (int c = 0; c < 4; ++c) {
    const int i = find_output(m, names[c]);
    if (i >= 0 && !(c == 0 && m.output_names.empty())) {
      rows.push_back(i);
      d.channels.push_back(c);
    }
  }
  const int tip = find_output(m, "tip");
  if (rows.empty() && tip >= 0 && o.tip_weights.size() == 4) {
    // Only a tip output: observe it as the rig reconstructs it from the encoder and gauges.
    rows.push_back(tip);
    d.channels.push_back(4);
    d.tip_weights = o.tip_weights;
  }
  if (rows.empty()) {
    throw std::domain_error(
        "design_observer: the model has no measured output ('hub', 'gauge1'..'gauge3') and no "
        "tip reconstruction was given; the state cannot be estimated from the rig's sensors");
  }
  const model::LinearModel dm = model::c2d(m, ts);
  d.phi = dm.a();
  d.gam = dm.b().col(0);
  const int n = m.states();
  d.h.resize(rows.size(), n);
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(rows.size(), rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    d.h.row(i) = dm.c().row(rows[i]);
    if (d.channels[i] == 4) {
      // Noise of the reconstruction: the encoder's and each gauge's through their weights.
      const Eigen::RowVectorXd& w = d.tip_weights;
      v(i, i) = w(0) * w(0) * o.encoder_noise_rad * o.encoder_noise_rad +
                w.tail(3).squaredNorm() * o.gauge_noise_per_m * o.gauge_noise_per_m;
    } else {
      const double s = d.channels[i] == 0 ? o.encoder_noise_rad : o.gauge_noise_per_m;
      v(i, i) = s * s;
    }
  }
  const Eigen::MatrixXd w = d.gam * d.gam.transpose() * (o.torque_noise_n_m * o.torque_noise_n_m) +
                            Eigen::MatrixXd::Identity(n, n) * (o.state_noise * o.state_noise);
  d.l = steady_state_kalman(d.phi, d.h, w, v).l;
  return d;
}

InversionDesign design_inversion(const model::LinearModel& plant, const InversionDesignOptions& o) {
  if (!plant.is_continuous() || plant.inputs() != 1) {
    throw std::invalid_argument("design_inversion: needs a continuous single-input model");
  }
  if (!(o.sample_period_s > 0)) throw std::invalid_argument("design_inversion: sample period must be > 0");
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
    if (hub < 0) throw std::domain_error("design_inversion: joint-angle input needs a 'hub' output");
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
         << during << " until tf = " << o.task.tf_s << " s, " << after << " after it (to "
         << t_end << " s)"
         << (o.task.hold_after_tf ? "" : "; the plan does not hold the unstable zero dynamics "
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
    out.theta_rate_table = out.plan.tabulate_output(d.ts, (samples - 1) * d.ts, 1) / o.rigid_radius_m;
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
    if (!v->allFinite()) throw std::domain_error("design_inversion: the plan produced non-finite tables");
  }
  out.controller = std::make_shared<InversionController>(std::move(d));
  return out;
}

// ------------------------------------------------------------------ paths
bool path_limited(const PathSpec& p) { return p.kind == PathKind::kArc; }

Exosystem path_exosystem(const PathSpec& p) {
  Exosystem e;
  if (p.kind == PathKind::kSmoothStep) {
    // w = [1, e^{-wd g}, g e^{-wd g}]: y_d = yf (w1 - w2 - wd w3) (seed eq. 4.21). S is not skew
    // (a decaying path), but its modes are bounded, which is what the regulator needs.
    e.s = Eigen::MatrixXd::Zero(3, 3);
    e.s(1, 1) = -p.wd;
    e.s(2, 1) = 1.0;
    e.s(2, 2) = -p.wd;
    e.q.resize(1, 3);
    e.q << p.yf, -p.yf, -p.yf * p.wd;
    e.w0 = Eigen::Vector3d(1, 1, 0);
  } else {
    const double om = M_PI / 2;
    e.s.resize(2, 2);
    e.s << 0, om, -om, 0;  // S + S^T = 0
    e.q.resize(1, 2);
    e.q << p.yf, 0;
    e.w0 = Eigen::Vector2d(0, 1);
  }
  return e;
}

void path_state(const PathSpec& p, double g, Eigen::Ref<Eigen::VectorXd> w) {
  if (p.kind == PathKind::kSmoothStep) {
    const double ex = std::exp(-p.wd * g);
    w(0) = 1;
    w(1) = ex;
    w(2) = g * ex;
  } else {
    w(0) = std::sin(M_PI / 2 * g);
    w(1) = std::cos(M_PI / 2 * g);
  }
}

void path_output(const PathSpec& p, double g, double out[3]) {
  if (p.kind == PathKind::kSmoothStep) {
    const double ex = std::exp(-p.wd * g), wd = p.wd;
    out[0] = (1 - ex * (1 + wd * g)) * p.yf;
    out[1] = wd * wd * g * ex * p.yf;
    out[2] = wd * wd * ex * (1 - wd * g) * p.yf;
  } else {
    const double om = M_PI / 2;
    out[0] = p.yf * std::sin(om * g);
    out[1] = p.yf * om * std::cos(om * g);
    out[2] = -p.yf * om * om * std::sin(om * g);
  }
}

void path_speed(const PathSpec& p, double g, double out[2]) {
  if (p.kind == PathKind::kSmoothStep) {
    out[0] = p.speed;
    out[1] = 0;
    return;
  }
  // Seed eq. (4.22): tip speed ms (arctan((g - a1)/a2)/pi + 1/2) on [0, 0.5), mirrored on
  // [0.5, 1]; gamma' = tip speed / |dy_d/dg|, with |dy_d/dg| floored at 5 % of its maximum (it
  // vanishes at g = 1, where the seed's law divides by zero).
  double y[3];
  path_output(p, g, y);
  const double dmax = std::abs(p.yf) * M_PI / 2, floor = 0.05 * dmax;
  double dd = std::abs(y[1]), ddp = (y[1] >= 0 ? 1.0 : -1.0) * y[2];
  if (dd < floor) {
    dd = floor;
    ddp = 0;
  }
  double x, sgn;
  if (g < 0.5) {
    x = (g - p.a1) / p.a2;
    sgn = 1;
  } else {
    x = (1 - g - p.a1) / p.a2;
    sgn = -1;
  }
  const double s = std::atan(x) / M_PI + 0.5;
  const double sp = sgn / (M_PI * p.a2 * (1 + x * x));
  out[0] = p.ms * s / dd;
  out[1] = p.ms * (sp * dd - s * ddp) / (dd * dd);
}

namespace {
using namespace detail;

// ------------------------------------------------------------------ pf-imc controller
class ImcController final : public Controller {
 public:
  struct Data {
    double ts = 1e-3, k1 = 5, k2 = 5;
    PathSpec path;
    Eigen::RowVectorXd k;
    Eigen::VectorXd speeds;
    Eigen::MatrixXd l_table;
    Eigen::RowVectorXd c_tip;
    ObserverRuntime obs;
    model::LinearModel model;
  };
  explicit ImcController(Data d) : d_(std::move(d)) {
    if (d_.speeds.size() < 2 || d_.l_table.rows() != d_.speeds.size() ||
        d_.k.size() != d_.obs.d.phi.rows()) {
      throw std::invalid_argument("pf-imc controller: inconsistent schedule / gain sizes");
    }
  }
  std::string type() const override { return "pf-imc"; }
  std::string description() const override {
    std::ostringstream os;
    os << "path following (internal model), "
       << (d_.path.kind == PathKind::kArc ? "arc" : "smooth-step") << " path to yf = " << d_.path.yf
       << " m";
    return os.str();
  }
  double sample_period_s() const override { return d_.ts; }
  struct Ws : Workspace {
    ObserverState obs;
    Eigen::VectorXd w;
    double gamma_d = 0;
  };
  std::unique_ptr<Workspace> make_workspace() const override {
    auto w = std::make_unique<Ws>();
    w->obs.size(d_.obs.d);
    w->w = Eigen::VectorXd::Zero(d_.l_table.cols());
    return w;
  }
  void reset(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    observer_reset(d_.obs.d, ws.obs, m);
    ws.gamma = ws.gamma_rate = ws.gamma_d = 0;
    ws.ticks = 0;
  }
  double update(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    const Eigen::VectorXd& x = observer_correct(d_.obs.d, ws.obs, m);
    // Timing law (seed eqs. 4.11-4.20 with the k1 e' term the seed drops).
    double vd[2];
    path_speed(d_.path, ws.gamma_d, vd);
    const double e = ws.gamma - ws.gamma_d, ed = ws.gamma_rate - vd[0];
    const double z1 = ed + d_.k1 * e;
    const double acc = vd[1] * vd[0] - e - d_.k1 * ed - d_.k2 * z1;
    // Control u = -K x + L(gamma') w(gamma) (seed eqs. 4.5, 4.10).
    path_state(d_.path, ws.gamma, ws.w);
    const double v = std::clamp(ws.gamma_rate, d_.speeds(0), d_.speeds(d_.speeds.size() - 1));
    const double dv = d_.speeds(1) - d_.speeds(0);
    Eigen::Index i = std::min<Eigen::Index>(static_cast<Eigen::Index>((v - d_.speeds(0)) / dv),
                                            d_.speeds.size() - 2);
    const double f = (v - d_.speeds(i)) / dv;
    double lw = 0;
    for (Eigen::Index j = 0; j < ws.w.size(); ++j)
      lw += ((1 - f) * d_.l_table(i, j) + f * d_.l_table(i + 1, j)) * ws.w(j);
    const double u = -d_.k.dot(x) + lw;
    double y[3];
    path_output(d_.path, ws.gamma, y);
    ws.reference_m = y[0];
    ws.estimated_output_m = d_.c_tip.dot(x);
    observer_predict(d_.obs.d, ws.obs, u);
    // Leader and reference integration over the period.
    const double t = d_.ts;
    double vd1[2];
    path_speed(d_.path, ws.gamma_d + 0.5 * t * vd[0], vd1);
    ws.gamma_d += t * vd1[0];
    ws.gamma += t * ws.gamma_rate + 0.5 * t * t * acc;
    ws.gamma_rate += t * acc;
    if (path_limited(d_.path)) {
      ws.gamma_d = std::clamp(ws.gamma_d, 0.0, 1.0);
      if (ws.gamma >= 1.0) {
        ws.gamma = 1.0;
        ws.gamma_rate = std::min(ws.gamma_rate, 0.0);
      } else if (ws.gamma <= 0.0) {
        ws.gamma = 0.0;
        ws.gamma_rate = std::max(ws.gamma_rate, 0.0);
      }
    }
    ++ws.ticks;
    return u;
  }
  void save(RecordWriter& out) const override {
    out.text("type", type());
    out.number("sample_period_s", d_.ts);
    out.begin("path");
    out.text("kind", d_.path.kind == PathKind::kArc ? "arc" : "smooth-step");
    out.number("yf_m", d_.path.yf);
    out.number("wd", d_.path.wd);
    out.number("speed", d_.path.speed);
    out.number("a1", d_.path.a1);
    out.number("a2", d_.path.a2);
    out.number("ms", d_.path.ms);
    out.end();
    out.number("k1", d_.k1);
    out.number("k2", d_.k2);
    out.matrix("K", d_.k);
    out.matrix("speeds", d_.speeds);
    out.matrix("L_table", d_.l_table);
    out.matrix("C_tip", d_.c_tip);
    d_.obs.save(out);
    write_model(out, d_.model);
  }
  static std::unique_ptr<Controller> load(const RecordReader& in) {
    Data d;
    d.ts = in.number("sample_period_s");
    const auto p = in.child("path");
    const std::string kind = p->text("kind");
    if (kind != "arc" && kind != "smooth-step") {
      throw std::invalid_argument(p->where("kind") + ": expected 'arc' or 'smooth-step', got '" +
                                  kind + "'");
    }
    d.path.kind = kind == "arc" ? PathKind::kArc : PathKind::kSmoothStep;
    d.path.yf = p->number("yf_m");
    d.path.wd = p->number("wd");
    d.path.speed = p->number("speed");
    d.path.a1 = p->number("a1");
    d.path.a2 = p->number("a2");
    d.path.ms = p->number("ms");
    d.k1 = in.number("k1");
    d.k2 = in.number("k2");
    d.k = in.matrix("K").reshaped().transpose();
    d.speeds = in.matrix("speeds").reshaped();
    d.l_table = in.matrix("L_table");
    d.c_tip = in.matrix("C_tip").reshaped().transpose();
    d.obs.load(in);
    d.model = read_model(in);
    // The constructor's consistency check, here with the file and key (a hand-edited file).
    if (d.speeds.size() < 2) {
      throw std::invalid_argument(in.where("speeds") + ": expected at least 2 path speeds, got " +
                                  std::to_string(d.speeds.size()));
    }
    if (d.l_table.rows() != d.speeds.size()) {
      throw std::invalid_argument(in.where("L_table") + ": expected one row per path speed (" +
                                  std::to_string(d.speeds.size()) + "), got " +
                                  std::to_string(d.l_table.rows()));
    }
    if (d.k.size() != d.obs.d.phi.rows()) {
      throw std::invalid_argument(in.where("K") + ": expected one gain per observer state (" +
                                  std::to_string(d.obs.d.phi.rows()) + "), got " +
                                  std::to_string(d.k.size()));
    }
    return std::make_unique<ImcController>(std::move(d));
  }

 private:
  Data d_;
};

}  // namespace

ImcDesign design_pf_imc(const model::LinearModel& plant, const ImcDesignOptions& o) {
  if (!plant.is_continuous() || plant.inputs() != 1) {
    throw std::invalid_argument("design_pf_imc: needs a continuous single-input model");
  }
  if (!(o.sample_period_s > 0) || !(o.max_speed > 0) || o.speed_points < 2 || !(o.r_weight > 0) ||
      !(o.q_weight > 0)) {
    throw std::invalid_argument("design_pf_imc: sample period, max speed, q and r must be > 0 and "
                                "speed_points >= 2");
  }
  const int tip = require_output(plant, "tip", "design_pf_imc");
  ImcDesign out;
  out.model = plant;
  const Eigen::MatrixXd c = plant.c().row(tip);
  const Eigen::MatrixXd d = plant.d().row(tip);
  const CareResult lq = lqr(plant.a(), plant.b(), o.q_weight * c.transpose() * c,
                            Eigen::MatrixXd::Constant(1, 1, o.r_weight));
  out.k = lq.k;
  out.care_residual = lq.relative_residual;
  out.exo = path_exosystem(o.path);
  out.speeds = Eigen::VectorXd::LinSpaced(o.speed_points, 0.0, o.max_speed);
  out.l_table.resize(o.speed_points, out.exo.s.rows());
  for (int i = 0; i < o.speed_points; ++i) {
    const RegulatorSolution r =
        solve_regulator_equations(plant.a(), plant.b(), c, d, out.exo.s, out.exo.q, out.speeds(i));
    out.max_regulator_residual = std::max(out.max_regulator_residual, r.relative_residual);
    out.l_table.row(i) = r.gamma + out.k * r.pi;
  }
  ImcController::Data cd;
  cd.ts = o.sample_period_s;
  cd.k1 = o.k1;
  cd.k2 = o.k2;
  cd.path = o.path;
  cd.k = out.k;
  cd.speeds = out.speeds;
  cd.l_table = out.l_table;
  cd.c_tip = c;
  cd.obs.d = design_observer(plant, o.sample_period_s, o.observer);
  cd.obs.enabled = true;
  cd.model = plant;
  out.controller = std::make_shared<ImcController>(std::move(cd));
  return out;
}

// ------------------------------------------------------------------ special coordinate basis
SpecialCoordinateBasis special_coordinate_basis(const model::LinearModel& m, int output, int input) {
  const int n = m.states();
  if (m.d()(output, input) != 0.0) {
    throw std::domain_error("special_coordinate_basis: needs a strictly proper channel (D = 0)");
  }
  SpecialCoordinateBasis s;
  s.relative_degree = m.relative_degree(output, input);  // throws for a zero transfer function
  const int r = s.relative_degree, na = n - r;
  const Eigen::MatrixXd& a = m.a();
  const Eigen::VectorXd b = m.b().col(input);
  Eigen::MatrixXd zd(r, n);
  zd.row(0) = m.c().row(output);
  for (int i = 1; i < r; ++i) zd.row(i) = zd.row(i - 1) * a;
  s.beta = zd.row(r - 1).dot(b);
  // Z0 = V^T (I - B C A^(r-1) / beta): Z0 B = 0, Z0 V = I, V an orthonormal basis of ker Zd
  // (seed App. A steps 2-4).
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(zd.transpose());
  const Eigen::MatrixXd qf = qr.householderQ();
  const Eigen::MatrixXd v = qf.rightCols(na);
  const Eigen::MatrixXd p = Eigen::MatrixXd::Identity(n, n) - b * zd.row(r - 1) / s.beta;
  const Eigen::MatrixXd z0 = v.transpose() * p;
  Eigen::MatrixXd t0(n, n);
  t0 << z0, zd;
  const Eigen::MatrixXd t0inv = t0.inverse();
  const Eigen::MatrixXd w = t0inv.rightCols(r);  // x = V z + W xi
  const Eigen::MatrixXd az = z0 * a * v;          // = V^T P A V
  const Eigen::MatrixXd bz = z0 * a * w;          // z' = Az z + Bz xi
  // Step 5: x_a = z - N xi with N = [n_1 .. n_{r-1}, 0], n_{r-1} = b_r, n_{j-1} = Az n_j + b_j,
  // removes x_2..x_r from the zero dynamics; L_ad = Az n_1 + b_1.
  Eigen::MatrixXd nmat = Eigen::MatrixXd::Zero(na, r);
  if (r >= 2) {
    nmat.col(r - 2) = bz.col(r - 1);
    for (int j = r - 2; j >= 1; --j) nmat.col(j - 1) = az * nmat.col(j) + bz.col(j);
    s.l_ad = az * nmat.col(0) + bz.col(0);
  } else {
    s.l_ad = bz.col(0);
  }
  s.a_aa = az;
  s.t.resize(n, n);
  s.t << z0 - nmat * zd, zd;
  // Last chain equation: x_r' = C A^r x + beta u, in the new coordinates.
  const Eigen::RowVectorXd car = zd.row(r - 1) * a;
  const Eigen::RowVectorXd in_new = car * s.t.inverse();
  s.e_da = in_new.head(na);
  s.e_d = in_new.tail(r);
  return s;
}

void sampled_zero_dynamics(const SpecialCoordinateBasis& scb, double ts, Eigen::MatrixXd& a_zd,
                           Eigen::VectorXd& b_zd) {
  const Eigen::Index na = scb.a_aa.rows();
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(na + 1, na + 1);
  big.topLeftCorner(na, na) = scb.a_aa * ts;
  big.topRightCorner(na, 1) = scb.l_ad * ts;
  const Eigen::MatrixXd e = big.exp();
  a_zd = e.topLeftCorner(na, na);
  b_zd = e.topRightCorner(na, 1);
}

// ------------------------------------------------------------------ closed loop
ClosedLoopReport run_closed_loop(const Controller& c, model::Simulator& sim,
                                 const ClosedLoopOptions& o) {
  const double ts = sim.options().sample_period_s;
  if (std::abs(ts - c.sample_period_s()) > 1e-12) {
    throw std::invalid_argument("run_closed_loop: simulator period " + std::to_string(ts) +
                                " s differs from the controller's " +
                                std::to_string(c.sample_period_s()) + " s");
  }
  const int steps = static_cast<int>(std::lround(o.duration_s / ts));
  const auto& gauges = sim.params().gauge_positions_m;
  auto ws = c.make_workspace();
  ClosedLoopReport r;
  r.log.resize(steps, 6);
  Measurement m;
  auto measure = [&](double t) {
    m.time_s = t;
    m.joint_angle_rad = sim.hub_angle_rad();
    for (size_t g = 0; g < 3 && g < gauges.size(); ++g) m.gauge_curvature_per_m[g] = sim.curvature_per_m(gauges[g]);
  };
  measure(0.0);
  c.reset(m, *ws);
  const double motion_end = o.motion_end_s >= 0 ? o.motion_end_s : 0.0;
  double sum_tail = 0;
  int n_tail = 0;
  for (int k = 0; k < steps; ++k) {
    const double t = k * ts;
    measure(t);
    const double u = c.update(m, *ws);
    const double y = sim.tip_displacement_m(), defl = sim.tip_deflection_m();
    const double e = y - ws->reference_m;
    r.max_tracking_error_m = std::max(r.max_tracking_error_m, std::abs(e));
    r.l2_error += e * e * ts;
    if (k >= steps - steps / 10) {
      sum_tail += std::abs(e);
      ++n_tail;
    }
    if (t >= motion_end + 0.5) r.residual_vibration_m = std::max(r.residual_vibration_m, std::abs(defl));
    r.log.row(k) << t, y, ws->reference_m, u, ws->gamma, defl;
    const double dist = o.disturbance_torque ? o.disturbance_torque(t) : 0.0;
    const model::SimStep st = sim.step(u, dist);
    r.peak_torque_n_m = std::max(r.peak_torque_n_m, std::abs(st.applied_torque_n_m));
  }
  r.l2_error = std::sqrt(r.l2_error);
  r.stationary_error_m = n_tail ? sum_tail / n_tail : 0.0;
  r.final_gamma = ws->gamma;
  return r;
}

namespace {

// Which keys of a controller file the loader consulted: a key it never looked at is unknown to
// the controller type (a typo such as "rate_filter" for "rate_filter_s" would otherwise be
// dropped silently and the default used).
struct KeyLedger {
  struct Map {
    std::vector<std::string> keys;
    std::vector<std::string> where;  // in.where(key), taken while the reader is alive
    std::set<std::string> used;
  };
  std::vector<Map> maps;
};

class TrackingReader final : public RecordReader {
 public:
  TrackingReader(const RecordReader& in, std::shared_ptr<KeyLedger> ledger)
      : in_(in), ledger_(std::move(ledger)), index_(ledger_->maps.size()) {
    KeyLedger::Map m;
    m.keys = in.keys();
    for (const auto& k : m.keys) m.where.push_back(in.where(k));
    ledger_->maps.push_back(std::move(m));
  }
  TrackingReader(std::unique_ptr<RecordReader> owned, std::shared_ptr<KeyLedger> ledger)
      : TrackingReader(*owned, std::move(ledger)) {
    owned_ = std::move(owned);
  }
  bool has(std::string_view k) const override { return mark(k).in_.has(k); }
  double number(std::string_view k) const override { return mark(k).in_.number(k); }
  int integer(std::string_view k) const override { return mark(k).in_.integer(k); }
  std::string text(std::string_view k) const override { return mark(k).in_.text(k); }
  Eigen::MatrixXd matrix(std::string_view k) const override { return mark(k).in_.matrix(k); }
  std::unique_ptr<RecordReader> child(std::string_view k) const override {
    return std::make_unique<TrackingReader>(mark(k).in_.child(k), ledger_);
  }
  std::string where(std::string_view k) const override { return in_.where(k); }
  std::vector<std::string> keys() const override { return in_.keys(); }

 private:
  const TrackingReader& mark(std::string_view k) const {
    ledger_->maps[index_].used.emplace(k);
    return *this;
  }
  std::unique_ptr<RecordReader> owned_;  // declared first: in_ may refer to it
  const RecordReader& in_;
  std::shared_ptr<KeyLedger> ledger_;
  std::size_t index_;
};

std::unique_ptr<Controller> load_by_type(const RecordReader& in) {
  if (!in.has("type")) throw std::invalid_argument(in.where("type") + ": missing controller type");
  const std::string t = in.text("type");
  if (t == "inversion") return InversionController::load(in);
  if (t == "pf-imc") return ImcController::load(in);
  if (t == "pf-normal") return detail::load_normal_form_controller(in);
  throw std::invalid_argument(in.where("type") + ": unknown controller type '" + t +
                              "' (known: inversion, pf-imc, pf-normal)");
}

}  // namespace

std::unique_ptr<Controller> load_controller(const RecordReader& in) {
  auto ledger = std::make_shared<KeyLedger>();
  const TrackingReader tracked(in, ledger);
  std::unique_ptr<Controller> c = load_by_type(tracked);
  for (const KeyLedger::Map& m : ledger->maps) {
    for (std::size_t i = 0; i < m.keys.size(); ++i) {
      if (m.used.count(m.keys[i])) continue;
      const std::vector<std::string> used(m.used.begin(), m.used.end());
      const std::string near = model::closest_key(m.keys[i], used);
      std::string known;
      for (const std::string& k : m.keys) {
        if (m.used.count(k)) known += (known.empty() ? "" : ", ") + k;
      }
      throw std::invalid_argument(m.where[i] + ": unknown key '" + m.keys[i] +
                                  "' for controller type " + c->type() +
                                  (near.empty() ? "" : " (did you mean '" + near + "'?)") +
                                  " (known here: " + known + ")");
    }
  }
  return c;
}

}  // namespace flexid::control
