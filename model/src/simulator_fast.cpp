#include "simulator_fast.hpp"
// Note: Eigen 3.4.0's tail<N>(n) ignores n for N = Dynamic; segment<N>(start, n) is used instead.

#include <algorithm>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

namespace flexid::model::detail {
namespace {

// Friction switches are located on the binary grid T / 2^kEventLevels (3.7 ps at 1 kHz): the
// state lands up to one tick past the switch, an error ~ omega_max * tick relative (2e-8 for
// N = 4; 24 levels gave 4e-8 for N = 2 on the PRBS case).
constexpr int kEventLevels = 28;
constexpr long kTicks = 1L << kEventLevels;

// Whether the cubic Hermite interpolant on [0, 1] with p(0) = ga >= 0, p(1) = gb >= 0,
// p'(0) = ma, p'(1) = mb goes below zero inside: a pair of crossings inside one substep.
bool hermite_dips_below_zero(double ga, double gb, double ma, double mb) {
  if (ma >= 0.0 && mb <= 0.0) return false;  // no interior minimum
  const double b2 = 3.0 * (gb - ga) - 2.0 * ma - mb;
  const double c3 = 2.0 * (ga - gb) + ma + mb;
  auto p = [&](double x) { return ga + x * (ma + x * (b2 + x * c3)); };
  // p'(x) = ma + 2 b2 x + 3 c3 x^2
  const double qa = 3.0 * c3, qb = 2.0 * b2, qc = ma;
  double roots[2];
  int count = 0;
  if (std::abs(qa) < 1e-14 * (std::abs(qb) + std::abs(qc))) {
    if (qb != 0.0) roots[count++] = -qc / qb;
  } else {
    const double disc = qb * qb - 4.0 * qa * qc;
    if (disc >= 0.0) {
      const double sq = std::sqrt(disc);
      const double t = -0.5 * (qb + (qb >= 0.0 ? sq : -sq));
      if (t != 0.0) roots[count++] = qc / t;
      roots[count++] = t / qa;
    }
  }
  for (int i = 0; i < count; ++i) {
    if (roots[i] > 0.0 && roots[i] < 1.0 && p(roots[i]) < 0.0) return true;
  }
  return false;
}

// Whether g (>= 0 at the start) crosses zero over the substep.
// The Hermite basis functions for the slopes are bounded by 4/27 on [0, 1], so the interpolant
// stays >= min(ga, gb) - 4/27 (|ma| + |mb|): most substeps need no root search.
bool crosses(double ga, double gb, double ma, double mb) {
  if (gb < 0.0) return true;
  if (std::min(ga, gb) > (4.0 / 27.0) * (std::abs(ma) + std::abs(mb))) return false;
  return hermite_dips_below_zero(ga, gb, ma, mb);
}

template <int NDOF>
class ExponentialCore final : public ExponentialIntegrator {
  static constexpr int kNy = NDOF == Eigen::Dynamic ? Eigen::Dynamic : 2 * NDOF;
  static constexpr int kNe = NDOF == Eigen::Dynamic ? Eigen::Dynamic : NDOF - 1;
  using VecN = Eigen::Matrix<double, NDOF, 1>;
  using VecE = Eigen::Matrix<double, kNe, 1>;
  using VecY = Eigen::Matrix<double, kNy, 1>;
  using RowY = Eigen::Matrix<double, 1, kNy>;
  using RowN = Eigen::Matrix<double, 1, NDOF>;
  using MatYY = Eigen::Matrix<double, kNy, kNy>;
  using MatEE = Eigen::Matrix<double, kNe, kNe>;
  using MatNE = Eigen::Matrix<double, NDOF, kNe>;
  using MatYN = Eigen::Matrix<double, kNy, NDOF>;
  static constexpr int kNy3 = NDOF == Eigen::Dynamic ? Eigen::Dynamic : 6 * NDOF;
  using Mat3YN = Eigen::Matrix<double, kNy3, NDOF>;
  using Vec3Y = Eigen::Matrix<double, kNy3, 1>;
  using MatYYList = std::vector<MatYY, Eigen::aligned_allocator<MatYY>>;
  // Everything one substep length tau needs; B = [0; I] (the remainder enters the velocities).
  struct Level {
    MatYY phi;   // exp(A tau)
    VecY gamma;  // tau phi1(A tau) c: the held input's response
    MatYN h1;    // tau phi1(A tau) B
    // The ETDRK4 step of length tau (half-step quantities from the next level):
    // [h1(tau/2); exp(A tau/2) h1(tau/2) - h1(tau/2); tau (phi1 - 3 phi2 + 4 phi3) B], applied
    // to N(y) at once, and 2 tau (phi2 - 2 phi3) B, tau (4 phi3 - phi2) B.
    Mat3YN n0_map;
    MatYN w2, w3;
    EIGEN_MAKE_ALIGNED_OPERATOR_NEW
  };
  using LevelList = std::vector<Level, Eigen::aligned_allocator<Level>>;

 public:
  explicit ExponentialCore(const ExponentialModel& md)
      : n_(static_cast<int>(md.m.rows())),
        ne_(n_ - 1),
        ny_(2 * n_),
        nonlinear_(md.nonlinear),
        stick_slip_(md.stick_slip),
        viscous_(md.viscous),
        coulomb_(md.coulomb),
        breakaway_(md.breakaway),
        u0_(md.u0),
        period_(md.sample_period_s),
        rtol_(md.relative_tolerance),
        atol_(md.absolute_tolerance),
        max_accuracy_level_(md.max_accuracy_level) {
    using Eigen::MatrixXd;
    const int n = n_, ne = ne_, ny = ny_;
    thdd_row_.resize(ny);
    kc_row_.resize(ny);
    hold_row_.resize(ny);
    hold_rate_row_.resize(ny);
    g_ = md.g;
    u_ = md.u;
    ue_ = md.u.tail(ne);
    p_ = md.m_inv.rightCols(ne);
    tip_row_ = md.deflection_tip_row;

    // Slipping: y' = A y + c tau_total (+ N), viscous joint friction in A.
    MatrixXd c_slip = md.c;
    c_slip(0, 0) += viscous_;
    MatrixXd a_slip = MatrixXd::Zero(ny, ny);
    a_slip.topRightCorner(n, n).setIdentity();
    a_slip.bottomLeftCorner(n, n) = -md.m_inv * md.k;
    a_slip.bottomRightCorner(n, n) = -md.m_inv * c_slip;
    Eigen::VectorXd c0 = Eigen::VectorXd::Zero(ny);
    c0.tail(n) = md.u;
    thdd_row_ = a_slip.row(n);
    kc_row_.head(n) = -(md.u.transpose() * md.k);
    kc_row_.tail(n) = -(md.u.transpose() * c_slip);

    // Stuck: theta' = theta'' = 0, the beam vibrates on the clamped hub (linear: the quadratic
    // terms all carry theta'). The holding torque is linear in the state.
    MatrixXd a_stick = MatrixXd::Zero(ny, ny);
    a_stick.block(1, n + 1, ne, ne).setIdentity();
    a_stick.block(n + 1, 0, ne, n) = -md.mee_inv * md.k.bottomRows(ne);
    a_stick.block(n + 1, n, ne, n) = -md.mee_inv * md.c.bottomRows(ne);
    a_stick.col(n).setZero();
    const Eigen::RowVectorXd bm = md.b.transpose() * md.mee_inv;
    hold_row_.head(n) = md.k.row(0) - bm * md.k.bottomRows(ne);
    hold_row_.tail(n) = md.c.row(0) - bm * md.c.bottomRows(ne);
    hold_row_(n) = 0.0;
    hold_rate_row_ = hold_row_ * a_stick;

    // Transitions for tau_j = T / 2^j; the ETDRK4 step at level j also uses level j + 1.
    levels_ = std::max(max_accuracy_level_, stick_slip_ ? kEventLevels : 0) + 2;
    slip_.resize(levels_);
    phi_stick_.resize(stick_slip_ ? levels_ : 0);
    tau_.resize(levels_);
    // exp([[A tau, B tau, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]]) has the top block row
    // [exp(A tau), tau phi1 B, tau phi2 B, tau phi3 B] (phi_k(z) = sum_i z^i / (i + k)!).
    // The exponentials are taken in scaled coordinates [q; q' / s], s ~ the highest natural
    // frequency: A = [[0, I], [-M^-1 K, -M^-1 C]] has a norm ~ omega_max^2 and would need ~15
    // squarings at 1 ms for N = 4 (measured: 4e-7 relative error against CVODES); scaled, its
    // norm is ~ omega_max and the error is at rounding level. phi_k(A t) = D phi_k(D^-1 A D t)
    // D^-1.
    const double s =
        std::sqrt(std::max(1.0, (md.m_inv * md.k).cwiseAbs().rowwise().sum().maxCoeff()));
    Eigen::VectorXd d = Eigen::VectorXd::Ones(ny);
    d.tail(n).setConstant(s);
    const MatrixXd a_slip_scaled = d.cwiseInverse().asDiagonal() * a_slip * d.asDiagonal();
    const MatrixXd a_stick_scaled = d.cwiseInverse().asDiagonal() * a_stick * d.asDiagonal();
    const int na = ny + 3 * n;
    MatrixXd z = MatrixXd::Zero(na, na);
    z.block(ny, ny + n, n, n).setIdentity();
    z.block(ny + n, ny + 2 * n, n, n).setIdentity();
    for (int j = 0; j < levels_; ++j) {
      tau_[j] = std::ldexp(period_, -j);
      z.topLeftCorner(ny, ny) = a_slip_scaled * tau_[j];
      z.block(n, ny, n, n) = MatrixXd::Identity(n, n) * (tau_[j] / s);  // D^-1 B tau
      const MatrixXd e = d.asDiagonal() * z.exp().topRows(ny);
      Level& l = slip_[j];
      l.phi = e.leftCols(ny) * d.cwiseInverse().asDiagonal();
      l.h1 = e.block(0, ny, ny, n);
      const MatrixXd f2 = e.block(0, ny + n, ny, n), f3 = e.block(0, ny + 2 * n, ny, n);
      l.n0_map.resize(3 * ny, n);
      l.n0_map.bottomRows(ny) = l.h1 - 3.0 * f2 + 4.0 * f3;
      l.w2 = 2.0 * (f2 - 2.0 * f3);
      l.w3 = 4.0 * f3 - f2;
      l.gamma = l.h1 * md.u;
      if (stick_slip_) {
        phi_stick_[j] =
            d.asDiagonal() * (a_stick_scaled * tau_[j]).exp() * d.cwiseInverse().asDiagonal();
      }
    }
    (void)c0;
    // c-stage: exp(A tau/2) a = exp(A tau) y + (gamma(tau) - gamma(tau/2)) tau_total
    //          + exp(A tau/2) h1(tau/2) N(y), so no third full-state product is needed.
    for (int j = 0; j + 1 < levels_; ++j) {
      const Level& half = slip_[j + 1];
      slip_[j].n0_map.topRows(ny) = half.h1;
      slip_[j].n0_map.middleRows(ny, ny) = half.phi * half.h1 - half.h1;
    }
    resize(y_);
    resize(trial_);
    resize(eh_);
    resize(y2_);
    resize(y3_);
    v3_.resize(3 * ny);
    n_cur_.resize(n);
    n_next_.resize(n);
    k2_.resize(n);
    k3_.resize(n);
    k4_.resize(n);
    sum_.resize(n);
    gw_.resize(ne);
  }

  ExponentialStepResult advance(double* yp, double input, bool& stuck, double& direction,
                                int max_switches) override {
    ExponentialStepResult out;
    Eigen::Map<VecY> ym(yp, ny_);
    long pos = 0;
    int bracket = 0;  // > 0 while bisecting a switch: the level of the bracket's halves
    double tau_total = input - coulomb_ * direction;
    if (!stuck && nonlinear_) {
      if (cache_valid_ && ym == y_) {
        n_cur_ -= (cache_sm_ * u0_ * (tau_total - cache_tau_)) * u_;
        sm_cur_ = cache_sm_;
      } else {
        y_ = ym;
        sm_cur_ = remainder(y_, tau_total, n_cur_, delta_cur_);
        ++out.nonlinear_evaluations;
      }
    } else {
      y_ = ym;
    }
    cache_valid_ = false;
    while (pos < kTicks) {
      int j = stuck ? bracket : std::max(level_, bracket);
      while (pos & ((kTicks >> j) - 1)) ++j;  // steps stay on the binary grid
      bool event = false;
      double err = 0.0;
      if (stuck) {
        trial_.noalias() = phi_stick_[j] * y_;
        const double ha = hold_row_.dot(y_) - input, hb = hold_row_.dot(trial_) - input;
        const double ma = tau_[j] * hold_rate_row_.dot(y_),
                     mb = tau_[j] * hold_rate_row_.dot(trial_);
        event = crosses(breakaway_ - ha, breakaway_ - hb, -ma, -mb) ||
                crosses(breakaway_ + ha, breakaway_ + hb, ma, mb);
      } else {
        // Substeps finer than the accuracy level (bisecting a switch, or back to the coarse
        // grid after one) try the exponential Euler step first: accepted if its own estimate
        // meets 1/16 of the tolerance (its first-order estimate is cruder than the ETDRK4 one;
        // at the full tolerance the PRBS case lost a factor 10 in accuracy), else ETDRK4.
        err = j > level_ ? 16.0 * etd1_step(j, tau_total, out) : 2.0;
        if (err > 1.0) err = etd_step(j, tau_total, out);
        if (err > 1.0 && j < max_accuracy_level_) {
          level_ = j + 1;  // reject: halve the substep
          continue;
        }
        if (stick_slip_ && direction != 0.0) {
          const double ga = direction * y_(n_), gb = direction * trial_(n_);
          const double ma = direction * tau_[j] * hub_acceleration(y_, tau_total, n_cur_);
          const double mb = direction * tau_[j] * hub_acceleration(trial_, tau_total, n_next_);
          event = crosses(ga, gb, ma, mb);
        }
      }
      if (event && j < kEventLevels) {
        bracket = j + 1;  // bisect: try the first half
        continue;
      }
      y_ = trial_;
      pos += kTicks >> j;
      ++out.substeps;
      if (!stuck && nonlinear_) {
        n_cur_ = n_next_;
        sm_cur_ = sm_next_;
        delta_cur_ = delta_next_;
      }
      if (event) {
        if (++out.friction_switches > max_switches) {
          throw FrictionChatter{static_cast<double>(pos) / kTicks * period_};
        }
        out.last_switch_offset_s = static_cast<double>(pos) / kTicks * period_;
        if (!stuck) y_(n_) = 0.0;  // theta' reached zero
        decide(y_, input, stuck, direction);
        tau_total = input - coulomb_ * direction;
        if (!stuck && nonlinear_) {
          sm_cur_ = remainder(y_, tau_total, n_cur_, delta_cur_);
          ++out.nonlinear_evaluations;
        }
        bracket = 0;
        continue;
      }
      // The bracket's second half passed without a switch (the interpolant's alarm was false).
      if (bracket > 0 && (pos & ((kTicks >> (bracket - 1)) - 1)) == 0) bracket = 0;
      // Coarsen when the estimate is far below the tolerance (it scales as tau^4: 16x per level).
      if (!stuck && level_ > 0 && err < 1.0 / 32.0 && j == level_) --level_;
    }
    ym = y_;
    if (stuck) {
      out.friction_torque_n_m = hold_row_.dot(y_) - input;
    } else {
      out.friction_torque_n_m = -viscous_ * y_(n_) - coulomb_ * direction;
    }
    out.tip_deflection_m = tip_row_.dot(y_.template head<NDOF>(n_));
    if (nonlinear_) {
      if (stuck) {
        gw_.noalias() = g_ * y_.template segment<kNe>(1, ne_);
        delta_cur_ = y_.template segment<kNe>(1, ne_).dot(gw_);
      } else {
        cache_valid_ = true;
        cache_tau_ = tau_total;
        cache_sm_ = sm_cur_;
      }
      out.mass_determinant_ratio = 1.0 + delta_cur_ * u0_;
    }
    return out;
  }

  void decide_at_rest(double* yp, double input, bool& stuck, double& direction) const override {
    Eigen::Map<VecY> y(yp, ny_);
    decide(y, input, stuck, direction);
  }

 private:
  template <typename V>
  void resize(V& v) {
    v.resize(ny_);
    v.setZero();
  }

  template <typename Y>
  void decide(Y& y, double input, bool& stuck, double& direction) const {
    y(n_) = 0.0;
    const double hold = hold_row_.dot(y) - input;
    if (std::abs(hold) <= breakaway_) {
      stuck = true;
      direction = 0.0;
    } else {
      stuck = false;
      direction = hold > 0.0 ? -1.0 : 1.0;
    }
  }

  // The quadratic remainder of q'' while slipping (see simulator.hpp): with M(q) = M(0) + delta
  // e0 e0^T, delta = w^T G w, Sherman-Morrison gives
  //   q'' = M(0)^-1 (f_lin + f_nl) - delta (u^T f) / (1 + delta u0) u
  // and f_nl = e0 a + [0; theta'^2 G w], a = -2 theta' w^T G w'.
  // Returns sm = delta / (1 + delta u0); delta = w^T G w into delta_out.
  double remainder(const VecY& y, double tau_total, VecN& out, double& delta_out) const {
    const auto w = y.template segment<kNe>(1, ne_);
    const auto wd = y.template segment<kNe>(n_ + 1, ne_);
    const double thd = y(n_);
    VecE local;  // fixed sizes: on the stack; dynamic: the preallocated member
    VecE& gw = NDOF == Eigen::Dynamic ? gw_ : local;
    gw.noalias() = g_ * w;
    const double delta = w.dot(gw);
    const double a = -2.0 * thd * gw.dot(wd);
    const double uf = kc_row_.dot(y) + u0_ * (tau_total + a) + thd * thd * ue_.dot(gw);
    const double sm = delta / (1.0 + delta * u0_);
    out = (a - sm * uf) * u_;
    out.noalias() += (thd * thd) * (p_ * gw);
    delta_out = delta;
    return sm;
  }

  double hub_acceleration(const VecY& y, double tau_total, const VecN& rem) const {
    return thdd_row_.dot(y) + u0_ * tau_total + (nonlinear_ ? rem(0) : 0.0);
  }

  // One ETDRK4 step (Cox & Matthews 2002) of length tau_j from y_ into trial_ (and N(trial_)
  // into n_next_): exact for the linear part and the held input, and for a remainder constant
  // over the substep (Lawson's integrating-factor form is not, and loses accuracy once the
  // highest mode turns by more than a radian per substep). Returns the error estimate's weighted
  // max norm (0 for the linear model, which is exact).
  double etd_step(int j, double tau_total, ExponentialStepResult& out) {
    const Level& l0 = slip_[j];
    const Level& l1 = slip_[j + 1];
    trial_.noalias() = l0.phi * y_;
    trial_ += l0.gamma * tau_total;  // exact affine flow over tau
    if (!nonlinear_) return 0.0;
    const int ny = ny_;
    double delta = 0.0;
    v3_.noalias() = l0.n0_map * n_cur_;
    eh_.noalias() = l1.phi * y_;
    eh_ += l1.gamma * tau_total;  // exact affine flow over tau / 2
    y2_ = eh_ + v3_.template segment<kNy>(0, ny);
    remainder(y2_, tau_total, k2_, delta);  // N(a)
    y3_ = eh_;
    y3_.noalias() += l1.h1 * k2_;
    remainder(y3_, tau_total, k3_, delta);  // N(b)
    y2_ = trial_ + v3_.template segment<kNy>(ny, ny);
    y2_.noalias() += l1.h1 * (2.0 * k3_);
    remainder(y2_, tau_total, k4_, delta);  // N(c)
    sum_ = k2_ + k3_;
    trial_ += v3_.template segment<kNy>(2 * ny, ny);
    trial_.noalias() += l0.w2 * sum_;
    trial_.noalias() += l0.w3 * k4_;
    sm_next_ = remainder(trial_, tau_total, n_next_, delta_next_);
    out.nonlinear_evaluations += 4;
    // Embedded third-order estimate from the FSAL stage (in the non-stiff limit the classical
    // RK4 pair with weights 1/6, 1/3, 1/3, 0, 1/6): tau / 6 (N(c) - N(y_new)), velocities.
    return error_norm(tau_[j] / 6.0, k4_, n_next_);
  }

  // Exponential Euler: y+ = exp(A tau) y + gamma tau_total + tau phi1(A tau) B N(y), local error
  // ~ tau^2/2 N'; estimated as tau/2 |N(y+) - N(y)| (the second-order correction).
  double etd1_step(int j, double tau_total, ExponentialStepResult& out) {
    const Level& l0 = slip_[j];
    trial_.noalias() = l0.phi * y_;
    trial_ += l0.gamma * tau_total;
    if (!nonlinear_) return 0.0;
    trial_.noalias() += l0.h1 * n_cur_;
    sm_next_ = remainder(trial_, tau_total, n_next_, delta_next_);
    out.nonlinear_evaluations += 1;
    return error_norm(0.5 * tau_[j], n_cur_, n_next_);
  }

  // max_i c |x_i - y_i| / (atol + rtol max(|q'_i| before, after)).
  double error_norm(double c, const VecN& x, const VecN& y) const {
    double worst = 0.0;
    for (int i = 0; i < n_; ++i) {
      const double e = c * std::abs(x(i) - y(i));
      const double scale = atol_ + rtol_ * std::max(std::abs(y_(n_ + i)), std::abs(trial_(n_ + i)));
      worst = std::max(worst, e / scale);
    }
    return worst;
  }

  int n_, ne_, ny_;
  bool nonlinear_, stick_slip_;
  double viscous_, coulomb_, breakaway_, u0_, period_, rtol_, atol_;
  int max_accuracy_level_;
  int levels_ = 0;
  int level_ = 0;  // current accuracy level (substep T / 2^level_), kept across samples

  MatEE g_;
  VecN u_;
  VecE ue_;
  MatNE p_;
  RowN tip_row_;
  RowY thdd_row_, kc_row_, hold_row_, hold_rate_row_;
  LevelList slip_;
  MatYYList phi_stick_;
  std::vector<double> tau_;

  VecY y_, trial_, eh_, y2_, y3_;
  Vec3Y v3_;
  // N(y_) at the end of the last advance() for cache_tau_: reused by the next sample (the
  // remainder is affine in tau_total with slope -sm u0 u).
  bool cache_valid_ = false;
  double cache_tau_ = 0.0, cache_sm_ = 0.0, sm_cur_ = 0.0, sm_next_ = 0.0, delta_cur_ = 0.0,
         delta_next_ = 0.0;
  VecN n_cur_, n_next_, k2_, k3_, k4_, sum_;
  mutable VecE gw_;
};

}  // namespace

std::unique_ptr<ExponentialIntegrator> make_exponential_integrator(const ExponentialModel& model) {
  switch (model.m.rows()) {
    case 3:
      return std::make_unique<ExponentialCore<3>>(model);
    case 5:
      return std::make_unique<ExponentialCore<5>>(model);
    case 9:
      return std::make_unique<ExponentialCore<9>>(model);
    default:
      return std::make_unique<ExponentialCore<Eigen::Dynamic>>(model);
  }
}

}  // namespace flexid::model::detail
