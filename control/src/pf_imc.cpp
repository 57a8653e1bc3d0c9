#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "flexid/control/designs.hpp"
#include "flexid/control/riccati.hpp"
#include "internal.hpp"

// Path following with internal model control (seed sec. 4.1): the paths of sec. 4.1.3 and their
// exosystems, the pf-imc controller and its design.
namespace flexid::control {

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
    ws.gamma_1 = ws.gamma_rate_per_s = ws.gamma_d = ws.gamma_ref_1 = 0;
    double y[3];
    path_output(d_.path, 0.0, y);
    ws.tip_ref_m = y[0];
    ws.ticks = 0;
  }
  double update(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    const Eigen::VectorXd& x = observer_correct(d_.obs.d, ws.obs, m);
    // Timing law (seed eqs. 4.11-4.20 with the k1 e' term the seed drops).
    double vd[2];
    path_speed(d_.path, ws.gamma_d, vd);
    const double e = ws.gamma_1 - ws.gamma_d, ed = ws.gamma_rate_per_s - vd[0];
    const double z1 = ed + d_.k1 * e;
    const double acc = vd[1] * vd[0] - e - d_.k1 * ed - d_.k2 * z1;
    // Control u = -K x + L(gamma') w(gamma) (seed eqs. 4.5, 4.10).
    path_state(d_.path, ws.gamma_1, ws.w);
    const double v = std::clamp(ws.gamma_rate_per_s, d_.speeds(0), d_.speeds(d_.speeds.size() - 1));
    const double dv = d_.speeds(1) - d_.speeds(0);
    Eigen::Index i = std::min<Eigen::Index>(static_cast<Eigen::Index>((v - d_.speeds(0)) / dv),
                                            d_.speeds.size() - 2);
    const double f = (v - d_.speeds(i)) / dv;
    double lw = 0;
    for (Eigen::Index j = 0; j < ws.w.size(); ++j)
      lw += ((1 - f) * d_.l_table(i, j) + f * d_.l_table(i + 1, j)) * ws.w(j);
    const double u = -d_.k.dot(x) + lw;
    double y[3];
    path_output(d_.path, ws.gamma_1, y);
    ws.tip_ref_m = y[0];
    ws.estimated_tip_m = d_.c_tip.dot(x);
    observer_predict(d_.obs.d, ws.obs, u);
    // Leader and reference integration over the period.
    const double t = d_.ts;
    double vd1[2];
    path_speed(d_.path, ws.gamma_d + 0.5 * t * vd[0], vd1);
    ws.gamma_d += t * vd1[0];
    ws.gamma_1 += t * ws.gamma_rate_per_s + 0.5 * t * t * acc;
    ws.gamma_rate_per_s += t * acc;
    if (path_limited(d_.path)) {
      ws.gamma_d = std::clamp(ws.gamma_d, 0.0, 1.0);
      if (ws.gamma_1 >= 1.0) {
        ws.gamma_1 = 1.0;
        ws.gamma_rate_per_s = std::min(ws.gamma_rate_per_s, 0.0);
      } else if (ws.gamma_1 <= 0.0) {
        ws.gamma_1 = 0.0;
        ws.gamma_rate_per_s = std::max(ws.gamma_rate_per_s, 0.0);
      }
    }
    ws.gamma_ref_1 = ws.gamma_d;  // the leader, at the same instant as gamma_1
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

namespace detail {
std::unique_ptr<Controller> load_imc_controller(const RecordReader& in) {
  return ImcController::load(in);
}
}  // namespace detail

ImcDesign design_pf_imc(const model::LinearModel& plant, const ImcDesignOptions& o) {
  if (!plant.is_continuous() || plant.inputs() != 1) {
    throw std::invalid_argument("design_pf_imc: needs a continuous single-input model");
  }
  if (!(o.sample_period_s > 0) || !(o.max_speed > 0) || o.speed_points < 2 || !(o.r_weight > 0) ||
      !(o.q_weight > 0)) {
    throw std::invalid_argument(
        "design_pf_imc: sample period, max speed, q and r must be > 0 and "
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

}  // namespace flexid::control
