#include "flexid/control/normal_form.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/riccati.hpp"
#include "internal.hpp"

namespace flexid::control {

namespace {

// e^{Re z H} the leader's prediction may span (e^30 = 1e13).
constexpr double kLeaderMaxGrowth = 30.0;

using detail::split_zero_dynamics;
using detail::ZeroDynamicsSplit;

}  // namespace

// ------------------------------------------------------------------ pf-normal controller
namespace {
using namespace detail;

class NormalFormController final : public Controller {
 public:
  struct Data {
    double ts = 1e-3, tf = 1, y0 = 0, yf = 0;
    int r = 2;
    double beta = 1;
    Eigen::RowVectorXd kc;  // r
    Eigen::MatrixXd ck;     // (r+1) x n: rows C~ A^k
    Eigen::MatrixXd pu;     // nu x n: unstable coordinates of x_a
    Eigen::MatrixXd e_h, phi_h;
    double rho = 0;  // effective leader weight (< 0: feedback off)
    double leader_lambda = 20;
    double min_speed = 0.25, max_speed = 2.0;  // relative to 1/tf
    double gamma_step = 1e-3;
    Eigen::MatrixXd table;  // rows: [y_d, f_0..f_r, cu (nu), gu (nu)]
    Eigen::RowVectorXd c_tip, f;
    double chain_pole = -40;
    Eigen::VectorXd plan_a;
    ObserverRuntime obs;
    model::LinearModel model;
  };
  explicit NormalFormController(Data d) : d_(std::move(d)) {
    const Eigen::Index n = d_.obs.d.phi.rows(), nu = d_.pu.rows();
    if (d_.r < 1 || d_.r > 4 || d_.kc.size() != d_.r || d_.ck.rows() != d_.r + 1 ||
        d_.ck.cols() != n || d_.pu.cols() != n || d_.e_h.rows() != nu || d_.e_h.cols() != nu ||
        d_.phi_h.rows() != nu || d_.phi_h.cols() != nu || d_.table.rows() < 2 ||
        d_.table.cols() != 1 + (d_.r + 1) + 2 * nu || d_.c_tip.size() != n ||
        !(d_.gamma_step > 0) || !(d_.ts > 0) || !(d_.tf > 0) || d_.beta == 0.0) {
      throw std::invalid_argument("pf-normal controller: inconsistent sizes or parameters");
    }
    // Leader speed filter (s + lambda)^(r-1) coefficients, ascending.
    const int m = d_.r - 1;
    lc_.assign(m + 1, 0.0);
    for (int j = 0; j <= m; ++j) {
      double bin = 1.0;
      for (int q = 0; q < j; ++q) bin = bin * (m - q) / (q + 1);
      lc_[j] = bin * std::pow(d_.leader_lambda, m - j);  // coefficient of s^(m-j)
    }
  }
  std::string type() const override { return "pf-normal"; }
  std::string description() const override {
    std::ostringstream os;
    os << "normal-form path following to yf = " << d_.yf << " m, nominal tf = " << d_.tf
       << " s, relative degree " << d_.r << ", chain poles " << d_.chain_pole << " rad/s, "
       << d_.pu.rows() << " unstable zero(s) held by the leader";
    return os.str();
  }
  double sample_period_s() const override { return d_.ts; }
  struct Ws : Workspace {
    ObserverState obs;
    Eigen::RowVectorXd row;
    Eigen::VectorXd du, duh, h;
    std::array<double, 5> g{};  // gamma, gamma', ..., gamma^(r-1)
  };
  std::unique_ptr<Workspace> make_workspace() const override {
    auto w = std::make_unique<Ws>();
    w->obs.size(d_.obs.d);
    w->row = Eigen::RowVectorXd::Zero(d_.table.cols());
    w->du = Eigen::VectorXd::Zero(d_.pu.rows());
    w->duh = w->du;
    w->h = w->du;
    return w;
  }
  void reset(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    observer_reset(d_.obs.d, ws.obs, m);
    ws.g.fill(0.0);
    ws.g[1] = d_.r >= 2 ? 1.0 / d_.tf : 0.0;
    ws.gamma_1 = 0;
    ws.gamma_ref_1 = 0;
    ws.gamma_rate_per_s = 1.0 / d_.tf;
    ws.tip_ref_m = d_.table(0, 0);  // y~_d at gamma = 0
    ws.ticks = 0;
  }
  double update(const Measurement& m, Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    const Eigen::VectorXd& x = observer_correct(d_.obs.d, ws.obs, m);
    const int r = d_.r;
    const Eigen::Index nu = d_.pu.rows(), rows = d_.table.rows();
    const double gamma_end = (rows - 1) * d_.gamma_step;
    const double gam = ws.g[0];
    // Path table at gamma (linear interpolation; exact at the nodes of the nominal timing).
    const double pos = std::clamp(gam / d_.gamma_step, 0.0, static_cast<double>(rows - 1));
    const Eigen::Index i = std::min<Eigen::Index>(static_cast<Eigen::Index>(pos), rows - 2);
    const double fr = pos - static_cast<double>(i);
    ws.row = (1.0 - fr) * d_.table.row(i) + fr * d_.table.row(i + 1);
    // Leader: commanded path speed from the sampled unstable zero dynamics (eq. 4.35 over the
    // horizon H): minimize |E_H du - Phi_H g_u mu|^2 + rho mu^2 over the speed change mu.
    const double v_nom = 1.0 / d_.tf;
    double v = 0.0;
    const bool moving = gam < gamma_end;
    if (moving) {
      double mu = 0.0;
      if (d_.rho >= 0.0 && nu > 0) {
        ws.du.noalias() = d_.pu * x;
        ws.du -= ws.row.segment(1 + r + 1, nu).transpose();
        ws.duh.noalias() = d_.e_h * ws.du;
        ws.h.noalias() = d_.phi_h * ws.row.segment(1 + r + 1 + nu, nu).transpose();
        const double hh = ws.h.squaredNorm();
        if (hh + d_.rho > 0) mu = ws.h.dot(ws.duh) / (hh + d_.rho);
      }
      v = std::clamp(v_nom + mu, d_.min_speed * v_nom, d_.max_speed * v_nom);
    }
    // gamma^(r) = w: (r-1)-th order filter of the commanded speed.
    double gd[5] = {gam, 0, 0, 0, 0};
    double wv;
    if (r == 1) {
      wv = moving ? v : 0.0;
      gd[1] = wv;
    } else {
      wv = 0.0;
      if (moving) {
        wv = lc_[r - 1] * v;
        for (int j = 1; j < r; ++j) wv -= lc_[r - j] * ws.g[j];
      }
      for (int j = 1; j < r; ++j) gd[j] = ws.g[j];
      gd[r] = wv;
    }
    // Time derivatives of y~_d(gamma(t)) (Faa di Bruno), f_k = d^k y~_d / d gamma^k.
    const double* f = ws.row.data() + 1;
    double dd[5] = {f[0], 0, 0, 0, 0};
    const double g1 = gd[1], g2 = gd[2], g3 = gd[3], g4 = gd[4];
    dd[1] = f[1] * g1;
    if (r >= 2) dd[2] = f[2] * g1 * g1 + f[1] * g2;
    if (r >= 3) dd[3] = f[3] * g1 * g1 * g1 + 3 * f[2] * g1 * g2 + f[1] * g3;
    if (r >= 4) {
      dd[4] = f[4] * g1 * g1 * g1 * g1 + 6 * f[3] * g1 * g1 * g2 +
              f[2] * (3 * g2 * g2 + 4 * g1 * g3) + f[1] * g4;
    }
    // Follower (seed eq. 4.38 on the chain of y~): e^(r) = -k_c e.
    double acc = dd[r] - d_.ck.row(r).dot(x);
    for (int k = 0; k < r; ++k) acc -= d_.kc(k) * (d_.ck.row(k).dot(x) - dd[k]);
    const double u = acc / d_.beta;
    ws.tip_ref_m = ws.row(0);
    ws.estimated_tip_m = d_.c_tip.dot(x);
    ws.gamma_1 = gam;
    ws.gamma_rate_per_s = gd[1];
    ws.gamma_ref_1 = std::min(m.time_s * v_nom, gamma_end);  // the nominal timing t / tf
    observer_predict(d_.obs.d, ws.obs, u);
    // Leader chain over the period with w held (exact).
    const double t = d_.ts;
    if (moving) {
      double nxt[5] = {0, 0, 0, 0, 0};
      for (int j = 0; j < r; ++j) {
        double s = 0.0, tp = 1.0, fact = 1.0;
        for (int q = 0; j + q <= r; ++q) {
          const double val = (j + q == r) ? wv : (j + q == 0 ? gam : ws.g[j + q]);
          s += val * tp / fact;
          tp *= t;
          fact *= (q + 1);
        }
        nxt[j] = s;
      }
      if (r == 1) nxt[0] = gam + wv * t;
      for (int j = 0; j < r; ++j) ws.g[j] = nxt[j];
      if (ws.g[0] >= gamma_end) {
        ws.g.fill(0.0);
        ws.g[0] = gamma_end;
      }
    }
    ++ws.ticks;
    return u;
  }
  void save(RecordWriter& out) const override {
    out.text("type", type());
    out.number("sample_period_s", d_.ts);
    out.number("tf_s", d_.tf);
    out.number("y0_m", d_.y0);
    out.number("yf_m", d_.yf);
    out.integer("relative_degree", d_.r);
    out.number("beta", d_.beta);
    out.number("chain_pole_rad_s", d_.chain_pole);
    out.matrix("k_c", d_.kc);
    out.matrix("F", d_.f);
    out.matrix("chain_rows", d_.ck);
    out.matrix("unstable_projection", d_.pu);
    out.begin("leader");
    out.number("pole_rad_s", -d_.leader_lambda);
    out.number("rho", d_.rho);
    out.matrix("E_H", d_.e_h);
    out.matrix("Phi_H", d_.phi_h);
    out.number("min_speed", d_.min_speed);
    out.number("max_speed", d_.max_speed);
    out.end();
    out.number("gamma_step", d_.gamma_step);
    out.matrix("output_coefficients_normalized", d_.plan_a);
    out.matrix("path_table", d_.table);
    out.matrix("C_tip", d_.c_tip);
    d_.obs.save(out);
    write_model(out, d_.model);
  }
  static std::unique_ptr<Controller> load(const RecordReader& in) {
    Data d;
    d.ts = in.number("sample_period_s");
    d.tf = in.number("tf_s");
    d.y0 = in.number("y0_m");
    d.yf = in.number("yf_m");
    d.r = in.integer("relative_degree");
    d.beta = in.number("beta");
    d.chain_pole = in.number("chain_pole_rad_s");
    d.kc = in.matrix("k_c").reshaped().transpose();
    d.f = in.matrix("F").reshaped().transpose();
    d.ck = in.matrix("chain_rows");
    d.pu = in.matrix("unstable_projection");
    const auto l = in.child("leader");
    d.leader_lambda = -l->number("pole_rad_s");
    d.rho = l->number("rho");
    d.e_h = l->matrix("E_H");
    d.phi_h = l->matrix("Phi_H");
    d.min_speed = l->number("min_speed");
    d.max_speed = l->number("max_speed");
    d.gamma_step = in.number("gamma_step");
    d.plan_a = in.matrix("output_coefficients_normalized").reshaped();
    d.table = in.matrix("path_table");
    d.c_tip = in.matrix("C_tip").reshaped().transpose();
    d.obs.load(in);
    d.model = read_model(in);
    if (d.pu.size() == 0) {
      // An empty matrix may come back as 0 x 0: keep the column count consistent.
      d.pu.resize(0, d.c_tip.size());
      d.e_h.resize(0, 0);
      d.phi_h.resize(0, 0);
    }
    try {
      return std::make_unique<NormalFormController>(std::move(d));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(in.where("path_table") + ": " + e.what());
    }
  }

 private:
  Data d_;
  std::vector<double> lc_;
};

}  // namespace

std::unique_ptr<Controller> detail::load_normal_form_controller(const RecordReader& in) {
  return NormalFormController::load(in);
}

NormalFormDesign design_pf_normal(const model::LinearModel& plant,
                                  const NormalFormDesignOptions& o) {
  if (!plant.is_continuous() || plant.inputs() != 1) {
    throw std::invalid_argument("design_pf_normal: needs a continuous single-input model");
  }
  if (!(o.sample_period_s > 0) || !(o.chain_pole_rad_s < 0) || !(o.leader_pole_rad_s < 0) ||
      !(o.leader_horizon_s > 0) || !(o.min_speed > 0) || !(o.min_speed <= 1.0) ||
      !(o.max_speed >= 1.0) || !(o.zero_dynamics_min_decay_rad_s > 0) || !(o.tail_s >= 0)) {
    throw std::invalid_argument(
        "design_pf_normal: needs sample period > 0, chain and leader poles < 0, horizon > 0, "
        "0 < min_speed <= 1 <= max_speed, zero_dynamics_min_decay_rad_s > 0, tail >= 0");
  }
  const int tip = detail::require_output(plant, "tip", "design_pf_normal");
  NormalFormDesign out;
  out.model = plant;
  out.scb = special_coordinate_basis(plant, tip, 0);
  const int n = plant.states(), r = out.scb.relative_degree, na = n - r;
  if (r < 1 || r > 4) {
    throw std::domain_error("design_pf_normal: relative degree " + std::to_string(r) +
                            " of the tip channel is not supported (1..4)");
  }
  out.plan = plan_stable_inversion(plant, o.task, tip, 0);
  const double tf = o.task.tf_s;
  const ZeroDynamicsSplit sp = split_zero_dynamics(out.scb.a_aa);
  out.unstable_zeros = sp.nu;
  // Zero-dynamics stabilization through the output, F: in the coordinates [c_s; c_u] of the
  // stable/unstable split, A_aa - L_ad F_u P_u is block triangular, so placing eig(Lambda_u -
  // b_u F_u) at the mirror images of the unstable zeros (placed on the small unstable block)
  // leaves the stable zeros exactly where they are.
  out.f = Eigen::RowVectorXd::Zero(na);
  if (sp.nu > 0) {
    const int nu = sp.nu;
    const Eigen::MatrixXd pz = sp.winv.bottomRows(nu);
    const Eigen::MatrixXd lu = sp.tu;
    const Eigen::VectorXd bu = pz * out.scb.l_ad;
    // Single-input placement in the eigenvector coordinates of Lambda_u (residues of the
    // closed-loop characteristic polynomial): f_i b_i = (l_i - t_i) prod_{j != i} (l_i - t_j) /
    // (l_i - l_j). Ackermann's Krylov matrix [b, Lb, ..] was rank-deficient to its 1e-10 test
    // already at four unstable zeros spread over a decade (two-element beam: "not controllable
    // through y"); the eigenvector form stays at the eigenvectors' conditioning.
    Eigen::EigenSolver<Eigen::MatrixXd> es(lu);
    const Eigen::VectorXcd lam = es.eigenvalues();
    const Eigen::MatrixXcd x = es.eigenvectors();
    const Eigen::PartialPivLU<Eigen::MatrixXcd> xl(x);
    Eigen::JacobiSVD<Eigen::MatrixXcd> xs(x);
    const double cx = xs.singularValues()(0) / xs.singularValues()(nu - 1);
    if (!(cx < 1e10)) {
      throw std::domain_error(
          "design_pf_normal: the unstable zero dynamics is defective or nearly "
          "so (eigenvector condition " +
          std::to_string(cx) + "): repeated unstable zeros cannot be placed");
    }
    const Eigen::MatrixXcd xinv = xl.inverse();
    const Eigen::VectorXcd bmodal = xinv * bu.cast<std::complex<double>>();
    Eigen::VectorXcd target(nu);
    for (int i = 0; i < nu; ++i) {
      // Mirrored unstable zeros, decay at least the option.
      target(i) = {-std::max(std::abs(lam(i).real()), o.zero_dynamics_min_decay_rad_s),
                   lam(i).imag()};
    }
    Eigen::VectorXcd fm(nu);
    const double bscale = bu.norm() * xinv.norm();
    for (int i = 0; i < nu; ++i) {
      if (!(std::abs(bmodal(i)) > 1e-10 * bscale) || bscale == 0.0) {
        std::ostringstream os;
        os << "design_pf_normal: the unstable zero dynamics is not controllable through y (the "
              "path cannot keep the mode of the zero "
           << lam(i) << " rad/s bounded)";
        throw std::domain_error(os.str());
      }
      std::complex<double> v = lam(i) - target(i);
      for (int j = 0; j < nu; ++j) {
        if (j != i) v *= (lam(i) - target(j)) / (lam(i) - lam(j));
      }
      fm(i) = v / bmodal(i);
    }
    // Real: the targets are closed under conjugation, so the imaginary part is rounding.
    const Eigen::RowVectorXd fu = (fm.transpose() * xinv).real();
    out.f = fu * pz;
  }
  out.zero_dynamics_poles = na > 0 ? Eigen::VectorXcd(Eigen::EigenSolver<Eigen::MatrixXd>(
                                                          out.scb.a_aa - out.scb.l_ad * out.f)
                                                          .eigenvalues())
                                   : Eigen::VectorXcd();
  // k_c: (s - p)^r = s^r + k_{r-1} s^(r-1) + ... + k_0.
  out.k_c.resize(r);
  const double lam = -o.chain_pole_rad_s;
  for (int j = 0; j < r; ++j) {
    double bin = 1.0;
    for (int q = 0; q < j; ++q) bin = bin * (r - q) / (q + 1);
    out.k_c(j) = bin * std::pow(lam, r - j);
  }
  sampled_zero_dynamics(out.scb, o.sample_period_s, out.a_zd, out.b_zd);
  // Redefined output y~ = y + F x_a and its chain rows.
  const Eigen::MatrixXd ta = out.scb.t.topRows(na);
  const Eigen::RowVectorXd ctip = plant.c().row(tip);
  const Eigen::RowVectorXd cy = ctip + out.f * ta;
  Eigen::MatrixXd ck(r + 1, n);
  ck.row(0) = cy;
  for (int k = 1; k <= r; ++k) ck.row(k) = ck.row(k - 1) * plant.a();
  const double beta = ck.row(r - 1).dot(plant.b().col(0));
  // Path table along the nominal timing gamma = t / tf.
  const double t_end = std::max(out.plan.settle_time_s, tf) + o.tail_s;
  const int samples = static_cast<int>(std::floor(t_end / o.sample_period_s + 1e-9)) + 1;
  // The leader keeps the unstable modes slow enough to predict over its horizon at their bounded
  // solution: e^{z H} of a 4889 rad/s zero (four elements) over 0.1 s overflows, and such a mode
  // has F's mirror-image stabilization and, along the plan, its fast-zero end pins.
  const ZeroDynamicsSplit lp =
      split_zero_dynamics(out.scb.a_aa, 1e-8, kLeaderMaxGrowth / o.leader_horizon_s);
  out.leader_zeros = lp.nu;
  const int nu = lp.nu;
  const Eigen::MatrixXd pz =
      nu > 0 ? Eigen::MatrixXd(lp.winv.bottomRows(nu)) : Eigen::MatrixXd(0, na);
  const Eigen::MatrixXd pu = nu > 0 ? Eigen::MatrixXd(pz * ta) : Eigen::MatrixXd(0, n);
  out.gamma_step = o.sample_period_s / tf;
  // Every column of the table is linear in the planned state x_d (and u for y~^(r)): the rows
  // C~ A^j, the unstable coordinates P z = P T_a x and their rate P (A_aa T_a + L_ad c_tip) x,
  // formed along the plan without the whole state trajectory (planned_trajectory_rows).
  Eigen::MatrixXd rows(r + 1 + 2 * nu, n);
  rows.topRows(r + 1) = ck;
  if (nu > 0) {
    rows.middleRows(r + 1, nu) = pz * ta;
    rows.bottomRows(nu) = pz * (out.scb.a_aa * ta + out.scb.l_ad * ctip);
  }
  const double t_last = (samples - 1) * o.sample_period_s;
  const Eigen::MatrixXd along =
      planned_trajectory_rows(out.plan, plant, rows, o.sample_period_s, samples, tip, 0).projected;
  const Eigen::VectorXd u_plan = out.plan.tabulate_input(o.sample_period_s, t_last);
  out.path_table.resize(samples, 1 + (r + 1) + 2 * nu);
  out.path_table.col(0) = out.plan.tabulate_output(o.sample_period_s, t_last);
  for (int j = 0; j <= r; ++j) {
    out.path_table.col(1 + j) = along.row(j).transpose() * std::pow(tf, j);
  }
  out.path_table.col(1 + r) += beta * std::pow(tf, r) * u_plan;
  if (nu > 0) {
    out.path_table.middleCols(2 + r, nu) = along.middleRows(r + 1, nu).transpose();
    out.path_table.rightCols(nu) = tf * along.bottomRows(nu).transpose();
  }
  if (!out.path_table.allFinite()) {
    throw std::domain_error("design_pf_normal: the path table is not finite");
  }
  NormalFormController::Data d;
  d.ts = o.sample_period_s;
  d.tf = tf;
  d.y0 = o.task.y0;
  d.yf = o.task.yf;
  d.r = r;
  d.beta = beta;
  d.kc = out.k_c;
  d.ck = ck;
  d.pu = pu;
  d.leader_lambda = -o.leader_pole_rad_s;
  d.min_speed = o.min_speed;
  d.max_speed = o.max_speed;
  d.gamma_step = out.gamma_step;
  d.table = out.path_table;
  d.c_tip = ctip;
  d.f = out.f;
  d.chain_pole = o.chain_pole_rad_s;
  d.plan_a = out.plan.output_coefficients_normalized;
  if (nu > 0) {
    const double h = o.leader_horizon_s;
    d.e_h = (lp.tu * h).exp();
    Eigen::MatrixXd big = Eigen::MatrixXd::Zero(2 * nu, 2 * nu);
    big.topLeftCorner(nu, nu) = lp.tu * h;
    big.topRightCorner(nu, nu) = Eigen::MatrixXd::Identity(nu, nu) * h;
    d.phi_h = big.exp().topRightCorner(nu, nu);
    double href = 0.0;
    for (int k = 0; k < samples; ++k) {
      href = std::max(
          href, (d.phi_h * out.path_table.block(k, 2 + r + nu, 1, nu).transpose()).squaredNorm());
    }
    d.rho = o.leader_weight < 0 ? -1.0 : o.leader_weight * href;
  } else {
    d.e_h.resize(0, 0);
    d.phi_h.resize(0, 0);
    d.rho = -1.0;
  }
  d.obs.d = design_observer(plant, o.sample_period_s, o.observer);
  d.obs.enabled = true;
  d.model = plant;
  out.controller = std::make_shared<NormalFormController>(std::move(d));
  return out;
}

}  // namespace flexid::control
