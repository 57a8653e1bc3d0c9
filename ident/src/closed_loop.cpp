#include "flexid/ident/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "flexid/ident/frf.hpp"

namespace flexid::ident {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string num(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string fixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// The controller K(z) = kp + kv c (z - 1) / (z - a) as (Ak, Bk, Ck, Dk), checked by the loop.
struct Feedback {
  double a = 0.0, b = 0.0, c = 0.0, d = 0.0;
};
Feedback feedback_of(const model::JointPdGains& gains, double ts) {
  const model::JointPdLoop loop(gains, ts);  // throws for bad gains or ts
  const double a = loop.filter_pole(), c = (1.0 - a) / ts;
  return {a, -(1.0 - a) * c, gains.kv_n_m_s_per_rad,
          gains.kp_n_m_per_rad + gains.kv_n_m_s_per_rad * c};
}

void require_discrete_siso_input(const model::LinearModel& m, const char* what) {
  if (m.is_continuous()) {
    throw std::invalid_argument(std::string(what) +
                                ": expected a discrete model (sample period > 0), got a "
                                "continuous one");
  }
  if (m.inputs() != 1) {
    throw std::invalid_argument(std::string(what) + ": expected one input, got " +
                                std::to_string(m.inputs()));
  }
}

void require_output(const model::LinearModel& m, int joint_output, const char* what) {
  if (joint_output < 0 || joint_output >= m.outputs()) {
    throw std::invalid_argument("joint_output: expected an output of the " + std::string(what) +
                                " (0.." + std::to_string(m.outputs() - 1) + "), got " +
                                std::to_string(joint_output));
  }
  if (m.d()(joint_output, 0) != 0.0) {
    throw std::invalid_argument(
        std::string(what) + ": the joint angle (output " + std::to_string(joint_output) +
        ") has a feedthrough D = " + num(m.d()(joint_output, 0)) +
        " (expected 0: the angle the loop reads must not move within the sample its input "
        "is applied)");
  }
}

// An orthonormal basis (columns) of the controllable subspace of (a, b) by the staircase
// reduction: each step's SVD separates the directions the previous block reaches (rank by
// tol_abs) from the rest, whose coupling is then the next step's input matrix.
Eigen::MatrixXd controllable_basis(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                   double tol_abs, double& smallest_kept, double& largest_dropped) {
  const Eigen::Index n = a.rows();
  Eigen::MatrixXd q = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd at = a;
  Eigen::MatrixXd bj = b;  // the residual's input, in the residual's coordinates
  Eigen::Index done = 0;
  while (done < n) {
    const Eigen::Index nr = n - done;
    if (bj.cols() == 0) break;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(bj, Eigen::ComputeFullU);
    const Eigen::VectorXd& s = svd.singularValues();
    Eigen::Index rank = 0;
    for (Eigen::Index i = 0; i < s.size(); ++i) {
      if (s(i) > tol_abs) {
        ++rank;
        smallest_kept = std::min(smallest_kept, s(i));
      } else {
        largest_dropped = std::max(largest_dropped, s(i));
      }
    }
    if (rank == 0) break;
    const Eigen::MatrixXd& u = svd.matrixU();  // nr x nr
    q.rightCols(nr) = q.rightCols(nr) * u;
    at.bottomRows(nr) = u.transpose() * at.bottomRows(nr);
    at.rightCols(nr) = at.rightCols(nr) * u;
    const Eigen::Index start = done;
    done += rank;
    if (done == n) break;
    bj = at.block(done, start, n - done, rank);
  }
  return q.leftCols(done);
}

// Solves X = F X F^T + W (F n x n, |eig F| < 1) by the Kronecker form (n stays small here).
Eigen::MatrixXd stein(const Eigen::MatrixXd& f, const Eigen::MatrixXd& w) {
  const Eigen::Index n = f.rows();
  Eigen::MatrixXd k = Eigen::MatrixXd::Identity(n * n, n * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) k.block(i * n, j * n, n, n) -= f(i, j) * f;
  }
  // vec(F X F^T) = (F kron F) vec(X) with column-major vec: block (i, j) of F kron F is f(i,j) F.
  const Eigen::VectorXd x =
      k.partialPivLu().solve(Eigen::Map<const Eigen::VectorXd>(w.data(), n * n));
  Eigen::MatrixXd out = Eigen::Map<const Eigen::MatrixXd>(x.data(), n, n);
  return 0.5 * (out + out.transpose());
}

// A square-root factor L (P = L L^T) of a symmetric positive semi-definite matrix.
Eigen::MatrixXd psd_factor(const Eigen::MatrixXd& p) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(p);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}

}  // namespace

model::LinearModel joint_loop_feedback(const model::JointPdGains& gains, double ts) {
  const Feedback k = feedback_of(gains, ts);
  return model::LinearModel(
      Eigen::MatrixXd::Constant(1, 1, k.a), Eigen::MatrixXd::Constant(1, 1, k.b),
      Eigen::MatrixXd::Constant(1, 1, k.c), Eigen::MatrixXd::Constant(1, 1, k.d), ts);
}

model::LinearModel close_joint_loop(const model::LinearModel& plant, int joint_output,
                                    const model::JointPdGains& gains) {
  require_discrete_siso_input(plant, "plant");
  require_output(plant, joint_output, "plant");
  const Feedback k = feedback_of(gains, plant.sample_period_s());
  const double kp = gains.kp_n_m_per_rad;
  const Eigen::Index n = plant.states(), p = plant.outputs();
  const Eigen::RowVectorXd ct = plant.c().row(joint_output);
  const Eigen::VectorXd b = plant.b().col(0);
  const Eigen::VectorXd d = plant.d().col(0);
  Eigen::MatrixXd a(n + 1, n + 1), bc(n + 1, 1), c(p, n + 1), dc(p, 1);
  a.topLeftCorner(n, n) = plant.a() - k.d * b * ct;
  a.topRightCorner(n, 1) = -k.c * b;
  a.bottomLeftCorner(1, n) = k.b * ct;
  a(n, n) = k.a;
  bc.topRows(n) = kp * b;
  bc(n, 0) = 0.0;
  c.leftCols(n) = plant.c() - k.d * d * ct;
  c.col(n) = -k.c * d;
  dc = kp * d;
  model::LinearModel out(a, bc, c, dc, plant.sample_period_s());
  out.output_names = plant.output_names;
  out.input_names = {"joint_ref_rad"};
  return out;
}

MinimalRealization minimal_realization(const model::LinearModel& m, double tol) {
  if (!(tol > 0.0 && tol < 1.0)) {
    throw std::invalid_argument("relative_tolerance: expected a value in (0, 1), got " + num(tol));
  }
  MinimalRealization r;
  r.tolerance = tol;
  // Diagonal scaling (exact, powers of 2) first, so that the norms the tolerance refers to are
  // not dominated by one badly scaled state.
  const model::LinearModel mb = model::balance(m);
  double kept = std::numeric_limits<double>::infinity(), dropped = 0.0;
  const double scale_c = std::max({mb.a().norm(), mb.b().norm(), 1e-300});
  const Eigen::MatrixXd t1 = controllable_basis(mb.a(), mb.b(), tol * scale_c, kept, dropped);
  double rel_kept = kept / scale_c, rel_dropped = dropped / scale_c;
  const Eigen::MatrixXd a1 = t1.transpose() * mb.a() * t1, b1 = t1.transpose() * mb.b(),
                        c1 = mb.c() * t1;
  r.uncontrollable_removed = m.states() - static_cast<int>(t1.cols());
  kept = std::numeric_limits<double>::infinity();
  dropped = 0.0;
  const double scale_o = std::max({a1.norm(), c1.norm(), 1e-300});
  const Eigen::MatrixXd t2 =
      controllable_basis(a1.transpose(), c1.transpose(), tol * scale_o, kept, dropped);
  rel_kept = std::min(rel_kept, kept / scale_o);
  rel_dropped = std::max(rel_dropped, dropped / scale_o);
  r.unobservable_removed = static_cast<int>(t1.cols() - t2.cols());
  r.model = model::LinearModel(t2.transpose() * a1 * t2, t2.transpose() * b1, c1 * t2, mb.d(),
                               m.sample_period_s());
  r.model.input_names = m.input_names;
  r.model.output_names = m.output_names;
  r.smallest_kept_relative = std::isfinite(rel_kept) ? rel_kept : 0.0;
  r.largest_dropped_relative = rel_dropped;
  return r;
}

namespace {

// Balanced truncation of the exponentially weighted system (A / rho, B, C): states whose Hankel
// singular value relative to the largest is below tol are removed (tol <= 0: none), each output
// first scaled to unit weighted H2 norm so that metres, radians and 1/m weigh alike.
model::LinearModel balanced_truncation(const model::LinearModel& m, double tol,
                                       Eigen::VectorXd& hsv_relative, int& removed) {
  removed = 0;
  const Eigen::Index n = m.states();
  hsv_relative.resize(0);
  if (n == 0) return m;
  const Eigen::VectorXcd z = m.poles();
  const double rho = 1.001 * std::max(1.0, z.cwiseAbs().maxCoeff());
  const Eigen::MatrixXd f = m.a() / rho;
  const Eigen::MatrixXd p = stein(f, m.b() * m.b().transpose());
  Eigen::VectorXd w(m.outputs());
  for (Eigen::Index i = 0; i < m.outputs(); ++i) {
    const double h2 = std::sqrt(std::max(0.0, (m.c().row(i) * p * m.c().row(i).transpose())(0, 0)));
    w(i) = h2 > 0.0 ? 1.0 / h2 : 1.0;
  }
  const Eigen::MatrixXd cw = w.asDiagonal() * m.c();
  const Eigen::MatrixXd q = stein(f.transpose(), cw.transpose() * cw);
  const Eigen::MatrixXd lc = psd_factor(p), lo = psd_factor(q);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(lo.transpose() * lc,
                                        Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd s = svd.singularValues();
  hsv_relative = s(0) > 0.0 ? Eigen::VectorXd(s / s(0)) : s;
  if (!(tol > 0.0) || !(s(0) > 0.0)) return m;
  Eigen::Index r = 0;
  while (r < n && hsv_relative(r) >= tol) ++r;
  if (r == n || r == 0) return m;
  const Eigen::VectorXd isq = s.head(r).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd tr = lc * svd.matrixV().leftCols(r) * isq.asDiagonal();
  const Eigen::MatrixXd tl =
      isq.asDiagonal() * svd.matrixU().leftCols(r).transpose() * lo.transpose();
  removed = static_cast<int>(n - r);
  model::LinearModel out(tl * m.a() * tr, tl * m.b(), m.c() * tr, m.d(), m.sample_period_s());
  out.input_names = m.input_names;
  out.output_names = m.output_names;
  return out;
}

}  // namespace

PlantRecovery recover_plant(const model::LinearModel& cl, int joint_output,
                            const model::JointPdGains& gains, const PlantRecoveryOptions& o) {
  require_discrete_siso_input(cl, "closed_loop");
  require_output(cl, joint_output, "closed loop");
  if (!(gains.kp_n_m_per_rad > 0.0)) {
    throw std::invalid_argument("gains: kp must be > 0 N m/rad to recover the plant (got " +
                                num(gains.kp_n_m_per_rad) +
                                "): the loop passes nothing of the reference without it");
  }
  const Feedback k = feedback_of(gains, cl.sample_period_s());
  const double kp = gains.kp_n_m_per_rad;
  const Eigen::Index n = cl.states(), p = cl.outputs();
  const Eigen::RowVectorXd ct = cl.c().row(joint_output);
  const Eigen::VectorXd b = cl.b().col(0) / kp, d = cl.d().col(0) / kp;
  Eigen::MatrixXd a(n + 1, n + 1), bp(n + 1, 1), c(p, n + 1);
  a.topLeftCorner(n, n) = cl.a() + k.d * b * ct;
  a.topRightCorner(n, 1) = k.c * b;
  a.bottomLeftCorner(1, n) = k.b * ct;
  a(n, n) = k.a;
  bp.topRows(n) = b;
  bp(n, 0) = 0.0;
  c.leftCols(n) = cl.c() + k.d * d * ct;
  c.col(n) = k.c * d;
  model::LinearModel augmented(a, bp, c, d, cl.sample_period_s());
  augmented.output_names = cl.output_names;
  augmented.input_names = {"torque_Nm"};
  PlantRecovery r;
  r.closed_loop_states = static_cast<int>(n);
  r.augmented_states = static_cast<int>(n + 1);
  r.minimal = minimal_realization(augmented, o.minimal_tolerance);
  r.plant = balanced_truncation(r.minimal.model, o.hankel_tolerance,
                                r.hankel_singular_values_relative, r.truncated);
  for (int i = 0; i < r.plant.states(); ++i)
    r.plant.state_names.push_back("x" + std::to_string(i + 1));
  std::ostringstream note;
  note << "the loop's inversion has " << r.augmented_states << " states (" << n
       << " of the closed loop, 1 of the controller); the minimal realization (tolerance "
       << num(o.minimal_tolerance) << ") removed " << r.minimal.uncontrollable_removed
       << " uncontrollable and " << r.minimal.unobservable_removed
       << " unobservable (singular values kept >= " << num(r.minimal.smallest_kept_relative)
       << ", dropped <= " << num(r.minimal.largest_dropped_relative) << ")";
  if (r.truncated > 0) {
    note << "; balanced truncation (Hankel tolerance " << num(o.hankel_tolerance) << ") removed "
         << r.truncated << " more (relative Hankel singular values";
    for (Eigen::Index i = r.plant.states(); i < r.hankel_singular_values_relative.size(); ++i)
      note << " " << num(r.hankel_singular_values_relative(i));
    note << ")";
  }
  note << ": " << r.plant.states() << " plant states";
  r.notes.push_back(note.str());
  return r;
}

Eigen::MatrixXcd plant_frf_from_closed_loop(const Eigen::Ref<const Eigen::VectorXd>& f_hz,
                                            const Eigen::Ref<const Eigen::MatrixXcd>& t,
                                            int joint_output, const model::JointPdGains& gains,
                                            double ts) {
  if (t.rows() != f_hz.size()) {
    throw std::invalid_argument("closed_loop: expected one row per frequency (" +
                                std::to_string(f_hz.size()) + "), got " + std::to_string(t.rows()));
  }
  if (joint_output < 0 || joint_output >= t.cols()) {
    throw std::invalid_argument("joint_output: expected a column of closed_loop (0.." +
                                std::to_string(t.cols() - 1) + "), got " +
                                std::to_string(joint_output));
  }
  const Feedback k = feedback_of(gains, ts);
  Eigen::MatrixXcd g(t.rows(), t.cols());
  for (Eigen::Index i = 0; i < t.rows(); ++i) {
    const std::complex<double> z = std::polar(1.0, 2.0 * std::numbers::pi * f_hz(i) * ts);
    const std::complex<double> kz = k.d + k.c * k.b / (z - k.a);
    const std::complex<double> su = gains.kp_n_m_per_rad - kz * t(i, joint_output);
    g.row(i) = t.row(i) / su;
  }
  return g;
}

ModalSummary modal_summary(const model::LinearModel& m, double max_damping, double rigid_below_hz) {
  if (m.is_continuous()) {
    throw std::invalid_argument("model: expected a discrete model (sample period > 0)");
  }
  if (!(max_damping > 0.0 && max_damping < 1.0)) {
    throw std::invalid_argument("max_damping: expected a damping ratio in (0, 1), got " +
                                num(max_damping));
  }
  if (!(rigid_below_hz >= 0.0) || !std::isfinite(rigid_below_hz)) {
    throw std::invalid_argument("rigid_below_hz: expected a frequency >= 0 Hz, got " +
                                num(rigid_below_hz));
  }
  const double ts = m.sample_period_s();
  const double rigid_rad_s = 2.0 * std::numbers::pi * rigid_below_hz;
  const Eigen::VectorXcd z = m.poles();
  ModalSummary out;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    if (z(i).imag() < 0.0) continue;  // the conjugate of an upper-half-plane pole
    if (std::abs(z(i)) == 0.0) {
      out.other_poles_s.emplace_back(-std::numeric_limits<double>::infinity(), 0.0);
      continue;
    }
    const std::complex<double> s = std::log(z(i)) / ts;
    const double wn = std::abs(s);
    if (wn < rigid_rad_s) {
      out.rigid_poles_s.push_back(s);
    } else if (z(i).imag() > 0.0 && -s.real() / wn < max_damping) {
      out.flexible.push_back({wn / (2.0 * std::numbers::pi), -s.real() / wn, z(i), s});
    } else {
      out.other_poles_s.push_back(s);  // real, heavily damped, or negative real z (Nyquist)
    }
  }
  std::sort(out.flexible.begin(), out.flexible.end(),
            [](const ModalMode& x, const ModalMode& y) { return x.frequency_hz < y.frequency_hz; });
  const auto slower = [](std::complex<double> x, std::complex<double> y) {
    return std::abs(x) < std::abs(y);
  };
  std::sort(out.rigid_poles_s.begin(), out.rigid_poles_s.end(), slower);
  std::sort(out.other_poles_s.begin(), out.other_poles_s.end(), slower);
  return out;
}

std::string ClosedLoopComparison::verdict() const {
  std::ostringstream os;
  os << (agree ? "agree" : "DISAGREE") << ": worst "
     << fixed(worst_frequency_disagreement_percent, 2) << " % in frequency over " << judged_modes
     << " excited mode(s) (tolerance " << num(agreement_percent) << " %)";
  int unmatched = 0;
  for (const auto& m : modes) unmatched += m.excited && !m.matched;
  if (unmatched > 0) os << ", " << unmatched << " excited mode(s) found by one method only";
  if (judged_modes < static_cast<int>(modes.size()))
    os << "; " << modes.size() - static_cast<std::size_t>(judged_modes)
       << " not excited, not judged";
  return os.str();
}

namespace {

void check_series(const Eigen::Ref<const Eigen::MatrixXd>& x, const char* name) {
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      if (!std::isfinite(x(r, c))) {
        throw std::invalid_argument(std::string(name) + ": expected finite samples, got " +
                                    num(x(r, c)) + " at sample " + std::to_string(r) +
                                    (x.cols() > 1 ? ", column " + std::to_string(c) : ""));
      }
    }
  }
}

// RMS of the logged torque minus the recorded loop run on the logged angle and reference, in %
// of the torque's RMS, from sample `skip` on (the filter's start-up on a slice of a log).
double controller_mismatch(const Eigen::Ref<const Eigen::VectorXd>& r,
                           const Eigen::Ref<const Eigen::VectorXd>& tau,
                           const Eigen::Ref<const Eigen::VectorXd>& theta,
                           const model::JointPdGains& g, double ts) {
  const model::JointPdLoop loop(g, ts);
  model::JointPdState s;
  loop.reset(s, theta(0));
  const Eigen::Index skip = std::min<Eigen::Index>(50, r.size() / 10);
  double err = 0.0, ref = 0.0;
  for (Eigen::Index k = 0; k < r.size(); ++k) {
    const double t = loop.update(s, theta(k), r(k));
    if (k < skip) continue;
    err += (tau(k) - t) * (tau(k) - t);
    ref += tau(k) * tau(k);
  }
  return ref > 0.0 ? 100.0 * std::sqrt(err / ref) : kNaN;
}

// States the inversion found cancelled. A loop model that holds the loop's own controller state
// cancels two (the copy's difference from it, uncontrollable; the loop's own, unobservable).
int cancelled(const PlantRecovery& r) {
  return r.minimal.uncontrollable_removed + r.minimal.unobservable_removed + r.truncated;
}
constexpr int kControllerCancellations = 2;

}  // namespace

ClosedLoopComparison identify_closed_loop(const Eigen::Ref<const Eigen::VectorXd>& r_in,
                                          const Eigen::Ref<const Eigen::VectorXd>& tau_in,
                                          const Eigen::Ref<const Eigen::MatrixXd>& y_in,
                                          int joint_output, double ts,
                                          const model::JointPdGains& gains,
                                          const ClosedLoopOptions& o) {
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument("ts: expected a sample period > 0 s, got " + num(ts));
  }
  if (r_in.size() != tau_in.size() || r_in.size() != y_in.rows()) {
    throw std::invalid_argument(
        "reference, torque and outputs: expected the same number of "
        "samples, got " +
        std::to_string(r_in.size()) + ", " + std::to_string(tau_in.size()) + " and " +
        std::to_string(y_in.rows()));
  }
  if (y_in.cols() < 1) throw std::invalid_argument("outputs: expected at least one column, got 0");
  if (joint_output < 0 || joint_output >= y_in.cols()) {
    throw std::invalid_argument("joint_output: expected a column of outputs (0.." +
                                std::to_string(y_in.cols() - 1) +
                                ") holding the joint angle, got " + std::to_string(joint_output));
  }
  check_series(r_in, "reference");
  check_series(tau_in, "torque");
  check_series(y_in, "outputs");
  if (!(r_in.maxCoeff() > r_in.minCoeff())) {
    throw std::invalid_argument(
        "reference: expected a varying joint reference (the indirect method identifies the loop "
        "from it), got a constant " +
        num(r_in(0)));
  }
  if (!(gains.kp_n_m_per_rad > 0.0)) {
    throw std::invalid_argument("gains: kp must be > 0 N m/rad, got " + num(gains.kp_n_m_per_rad));
  }
  (void)feedback_of(gains, ts);  // the other gains
  if (!(o.agreement_percent > 0.0)) {
    throw std::invalid_argument("agreement_percent: expected > 0, got " + num(o.agreement_percent));
  }
  if (!(o.min_coherence >= 0.0 && o.min_coherence <= 1.0)) {
    throw std::invalid_argument("min_coherence: expected a value in [0, 1], got " +
                                num(o.min_coherence));
  }
  if (!(o.band_low_hz >= 0.0) || !(o.band_high_hz >= 0.0) ||
      (o.band_high_hz > 0.0 && !(o.band_high_hz > o.band_low_hz))) {
    throw std::invalid_argument(
        "band_low_hz, band_high_hz: expected 0 <= low < high (or both 0), "
        "got " +
        num(o.band_low_hz) + " and " + num(o.band_high_hz));
  }
  if (!(o.band_fraction > 0.0 && o.band_fraction < 1.0)) {
    throw std::invalid_argument("band_fraction: expected a value in (0, 1), got " +
                                num(o.band_fraction));
  }
  if (o.direct_output >= y_in.cols() || o.direct_output < -1) {
    throw std::invalid_argument("direct_output: expected -1 or a column of outputs (0.." +
                                std::to_string(y_in.cols() - 1) + "), got " +
                                std::to_string(o.direct_output));
  }
  if (o.direct_order < 0) {
    throw std::invalid_argument(
        "direct_order: expected >= 0 (0: the indirect plant's order), got " +
        std::to_string(o.direct_order));
  }
  ClosedLoopComparison out;
  out.agreement_percent = o.agreement_percent;

  // The loop's own check runs on the data as logged (the controller saw the offsets).
  out.controller_mismatch_percent =
      controller_mismatch(r_in, tau_in, y_in.col(joint_output), gains, ts);
  const Eigen::Ref<const Eigen::VectorXd>& tau = tau_in;
  Eigen::VectorXd r = r_in;
  Eigen::MatrixXd y = y_in;
  if (o.remove_means) {
    // Not the torque's: through the rigid mode's integrator a constant torque is a ramp, so
    // removing it would make torque and angle disagree; an output offset is a constant state.
    r.array() -= r.mean();
    y.rowwise() -= y.colwise().mean();
  }
  if (!(out.controller_mismatch_percent <= o.controller_mismatch_percent)) {
    out.warnings.push_back(
        "the recorded loop (" + model::JointPdLoop(gains, ts).describe() +
        ") run on the logged angle and reference differs from the logged torque by " +
        fixed(out.controller_mismatch_percent, 2) +
        " % RMS (expected <= " + num(o.controller_mismatch_percent) +
        " %): wrong gains, saturation or another control law; the indirect estimate inverts the "
        "wrong controller");
  }

  // Indirect: the closed loop r -> outputs, then the loop undone.
  N4sidOptions no;
  no.order = o.closed_loop_order;
  no.max_order = o.max_order;
  no.horizon = o.horizon;
  try {
    out.closed_loop = fit_n4sid(r, y, ts, no);
    out.indirect = recover_plant(out.closed_loop.model(), joint_output, gains, o.recovery);
    out.closed_loop_order_choice = o.closed_loop_order > 0 ? "given" : "gap";
    if (o.closed_loop_order == 0 && cancelled(out.indirect) < kControllerCancellations) {
      // Up from the gap, at the same horizon, to the first order whose inversion cancels.
      const int cap =
          std::min(o.max_order, (out.closed_loop.horizon - 1) * static_cast<int>(y.cols()));
      no.horizon = out.closed_loop.horizon;
      bool found = false;
      for (int n = out.closed_loop.order + 1; n <= cap && !found; ++n) {
        no.order = n;
        N4sidFit fit = fit_n4sid(r, y, ts, no);
        PlantRecovery rec = recover_plant(fit.model(), joint_output, gains, o.recovery);
        if (cancelled(rec) >= kControllerCancellations) {
          out.closed_loop = std::move(fit);
          out.indirect = std::move(rec);
          out.closed_loop_order_choice = "cancellation";
          found = true;
        }
      }
      if (!found) {
        out.warnings.push_back(
            "no closed-loop order from the singular-value gap (" +
            std::to_string(out.closed_loop.order) + ") up to " + std::to_string(cap) +
            " gave an inversion that cancels the controller's state: the gap's order is used, "
            "and the loop model may lack the loop's own dynamics; give the order");
      }
    }
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("closed loop (n4sid of reference -> outputs): ") +
                                e.what());
  }
  for (const auto& w : out.closed_loop.warnings) out.warnings.push_back("closed loop n4sid: " + w);

  // Direct: torque -> output(s) from the logged torque.
  const int order = o.direct_order > 0 ? o.direct_order : out.indirect.plant.states();
  if (o.direct == DirectMethod::kArmax) {
    int col = o.direct_output;
    if (col < 0) col = joint_output;
    ArmaxOptions ao;
    ao.na = ao.nb = ao.nc = order;
    ao.nk = 1;
    ao.max_iterations = o.max_iterations;
    ao.stop_requested = o.stop_requested;
    ao.residual_tests = false;
    PolynomialFit fit;
    try {
      fit = fit_armax(tau, y.col(col), ts, ao);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("direct (ARMAX of torque -> output ") +
                                  std::to_string(col) + "): " + e.what());
    }
    out.direct = model::to_linear_model(fit.model);
    out.direct_method = fit.report.structure + " (PEM) on output " + std::to_string(col);
    out.direct_report = fit.report;
    out.direct_armax = std::move(fit);
  } else {
    N4sidOptions d;
    d.order = order;
    d.horizon = o.horizon;
    N4sidFit fit;
    try {
      fit = fit_n4sid(tau, y, ts, d);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("direct (n4sid of torque -> outputs): ") + e.what());
    }
    out.direct = fit.model();
    out.direct_method = "n4sid (PO-MOESP) on the torque, " + std::to_string(order) + " states";
    out.direct_report = n4sid_report(fit);
  }
  for (const auto& w : out.direct_report.warnings) out.warnings.push_back("direct: " + w);
  if (!out.direct_report.converged()) {
    out.warnings.push_back("direct: " + out.direct_report.method + " ended " +
                           to_string(out.direct_report.termination) + " (" +
                           out.direct_report.message + ")");
  }

  out.indirect_modes = modal_summary(out.indirect.plant, o.max_mode_damping, o.rigid_below_hz);
  out.direct_modes = modal_summary(out.direct, o.max_mode_damping, o.rigid_below_hz);

  // Match the modes: repeatedly the closest pair (relative frequency) of unmatched modes.
  const auto keep = [&](const ModalMode& m) {
    return o.max_mode_hz <= 0.0 || m.frequency_hz <= o.max_mode_hz;
  };
  std::vector<ModalMode> mi, md;
  for (const auto& m : out.indirect_modes.flexible)
    if (keep(m)) mi.push_back(m);
  for (const auto& m : out.direct_modes.flexible)
    if (keep(m)) md.push_back(m);
  std::vector<int> partner_of_i(mi.size(), -1), partner_of_d(md.size(), -1);
  for (;;) {
    double best = std::numeric_limits<double>::infinity();
    int bi = -1, bd = -1;
    for (std::size_t i = 0; i < mi.size(); ++i) {
      if (partner_of_i[i] >= 0) continue;
      for (std::size_t j = 0; j < md.size(); ++j) {
        if (partner_of_d[j] >= 0) continue;
        const double rel = std::abs(md[j].frequency_hz - mi[i].frequency_hz) / mi[i].frequency_hz;
        if (rel < best) {
          best = rel;
          bi = static_cast<int>(i);
          bd = static_cast<int>(j);
        }
      }
    }
    // Partners within a factor 1.5: further apart they are different modes, each unmatched.
    if (bi < 0 || best > 0.5) break;
    partner_of_i[static_cast<std::size_t>(bi)] = bd;
    partner_of_d[static_cast<std::size_t>(bd)] = bi;
  }
  for (std::size_t i = 0; i < mi.size(); ++i) {
    ModeComparison c;
    c.indirect_hz = mi[i].frequency_hz;
    c.indirect_damping = mi[i].damping_ratio;
    if (partner_of_i[i] >= 0) {
      const ModalMode& d = md[static_cast<std::size_t>(partner_of_i[i])];
      c.direct_hz = d.frequency_hz;
      c.direct_damping = d.damping_ratio;
      c.matched = true;
      c.frequency_disagreement_percent =
          100.0 * std::abs(c.direct_hz - c.indirect_hz) / c.indirect_hz;
      c.damping_disagreement_percent =
          100.0 * std::abs(c.direct_damping - c.indirect_damping) / c.indirect_damping;
    } else {
      c.direct_hz = c.direct_damping = kNaN;
      c.frequency_disagreement_percent = c.damping_disagreement_percent = kNaN;
    }
    out.modes.push_back(c);
  }
  for (std::size_t j = 0; j < md.size(); ++j) {
    if (partner_of_d[j] >= 0) continue;
    ModeComparison c;
    c.indirect_hz = c.indirect_damping = kNaN;
    c.direct_hz = md[j].frequency_hz;
    c.direct_damping = md[j].damping_ratio;
    c.frequency_disagreement_percent = c.damping_disagreement_percent = kNaN;
    out.modes.push_back(c);
  }
  const auto freq = [](const ModeComparison& c) {
    return std::isnan(c.indirect_hz) ? c.direct_hz : c.indirect_hz;
  };
  std::sort(out.modes.begin(), out.modes.end(),
            [&](const ModeComparison& x, const ModeComparison& y) { return freq(x) < freq(y); });

  // Excitation: coherence of the reference with the outputs around each mode.
  FrfOptions fo;
  fo.segment_length = o.coherence_segment;
  const FrfEstimate frf = estimate_frf(r, y, ts, fo);
  const double bin = frf.frequency_hz.size() > 1 ? frf.frequency_hz(1) - frf.frequency_hz(0) : 0.0;
  out.worst_frequency_disagreement_percent = 0.0;
  int judged = 0, matched_modes = 0, matched_excited = 0;
  bool within = true;
  // The coherence averaged over [f0, f1], of the output that has the most.
  const auto band_coherence = [&](double f0, double f1) {
    double best = 0.0;
    for (Eigen::Index k = 0; k < frf.coherence.cols(); ++k) {
      double sum = 0.0;
      int count = 0;
      for (Eigen::Index i = 0; i < frf.frequency_hz.size(); ++i) {
        if (frf.frequency_hz(i) >= f0 && frf.frequency_hz(i) <= f1) {
          sum += frf.coherence(i, k);
          ++count;
        }
      }
      if (count > 0) best = std::max(best, sum / count);
    }
    return best;
  };
  for (auto& c : out.modes) {
    const double f = freq(c);
    const double half = std::max(o.band_fraction * f, 3.0 * bin);
    const double best = band_coherence(f - half, f + half);
    c.coherence = best;
    c.excited = best >= o.min_coherence;
    if (c.matched) ++matched_modes;
    if (!c.excited) {
      out.warnings.push_back("the reference does not excite the band of the mode at " +
                             fixed(f, 3) + " Hz" +
                             (c.matched                   ? ""
                              : std::isnan(c.indirect_hz) ? " (direct only)"
                                                          : " (indirect only)") +
                             ": coherence of the reference with the outputs " + fixed(best, 3) +
                             " in " + fixed(f - half, 2) + ".." + fixed(f + half, 2) +
                             " Hz (expected >= " + num(o.min_coherence) +
                             "); the data do not support it, and it is not judged");
      continue;
    }
    ++judged;
    if (c.matched) {
      ++matched_excited;
      out.worst_frequency_disagreement_percent =
          std::max(out.worst_frequency_disagreement_percent, c.frequency_disagreement_percent);
      if (c.frequency_disagreement_percent > o.agreement_percent) within = false;
    } else {
      within = false;  // an excited mode that only one method has
    }
  }
  out.judged_modes = judged;
  out.agree = judged > 0 && within;
  out.excited = matched_modes > 0 && matched_excited == matched_modes;
  if (o.band_high_hz > o.band_low_hz) {
    out.band_coherence = band_coherence(o.band_low_hz, o.band_high_hz);
    if (!(out.band_coherence >= o.min_coherence)) {
      out.excited = false;
      out.warnings.push_back(
          "the reference does not excite the band of interest " + fixed(o.band_low_hz, 2) + ".." +
          fixed(o.band_high_hz, 2) + " Hz: coherence of the reference with the outputs " +
          fixed(out.band_coherence, 3) + " there (expected >= " + num(o.min_coherence) + ")");
    }
  }
  if (!out.agree && o.closed_loop_order == 0) {
    out.warnings.push_back(
        "the closed loop's order " + std::to_string(out.closed_loop.order) +
        " was chosen from the data; the loop of a plant with the rigid mode and m flexible modes "
        "has 2 m + 3 states (2 m + 2 and the velocity filter's): give the order if that is not "
        "it");
  }
  if (out.modes.empty()) {
    out.warnings.push_back(
        "no flexible mode (complex pole pair with damping < " + num(o.max_mode_damping) +
        " above " + num(o.rigid_below_hz) +
        " Hz) in either estimate: nothing to compare; the reference does not excite a flexible "
        "band, or the plant has none");
  }
  return out;
}

datasets::ModelFile closed_loop_model_file(const ClosedLoopComparison& c,
                                           const model::JointPdGains& gains,
                                           const std::vector<std::string>& outputs,
                                           const std::string& torque_column) {
  const model::LinearModel& g = c.indirect.plant;
  if (static_cast<int>(outputs.size()) != g.outputs()) {
    throw std::invalid_argument("outputs: expected " + std::to_string(g.outputs()) +
                                " names (rows of C), got " + std::to_string(outputs.size()));
  }
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kStateSpace;
  f.method = "closed-loop indirect (n4sid of the joint loop + PD inversion)";
  f.structure = "state space, " + std::to_string(g.states()) + " states, discrete";
  f.sample_period_s = g.sample_period_s();
  f.inputs = {torque_column};
  f.outputs = outputs;
  f.state_space = g;
  f.state_space.input_names = {torque_column};
  f.state_space.output_names.clear();
  for (const auto& o : outputs)
    f.state_space.output_names.push_back(datasets::channel_of_column(o));
  f.state_space.state_names.clear();
  for (int i = 0; i < g.states(); ++i)
    f.state_space.state_names.push_back("x" + std::to_string(i + 1));
  // The plant's own fit cannot be read off closed-loop data without the loop: the figure is the
  // closed loop's (r -> first output), which the plant reproduces under the recorded gains.
  if (c.closed_loop.fit_percent.size() > 0) {
    f.fit_percent = c.closed_loop.fit_percent(0);
    f.fit_kind = "simulation, x0 estimated (closed loop r -> " + outputs[0] + ")";
    f.fit_data = "estimation";
  }
  f.warnings = c.warnings;
  auto& d = f.details;
  const auto row = [](const std::vector<double>& v) {
    return Eigen::MatrixXd(
        Eigen::Map<const Eigen::RowVectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
  };
  d.emplace_back("identified_under_kp_n_m_per_rad", gains.kp_n_m_per_rad);
  d.emplace_back("identified_under_kv_n_m_s_per_rad", gains.kv_n_m_s_per_rad);
  d.emplace_back("identified_under_velocity_filter_hz", gains.velocity_filter_hz);
  d.emplace_back("closed_loop_order", static_cast<double>(c.closed_loop.order));
  d.emplace_back("closed_loop_horizon", static_cast<double>(c.closed_loop.horizon));
  d.emplace_back("closed_loop_fit_percent_per_output",
                 Eigen::MatrixXd(c.closed_loop.fit_percent.transpose()));
  d.emplace_back("uncontrollable_removed",
                 static_cast<double>(c.indirect.minimal.uncontrollable_removed));
  d.emplace_back("unobservable_removed",
                 static_cast<double>(c.indirect.minimal.unobservable_removed));
  d.emplace_back("balanced_truncation_removed", static_cast<double>(c.indirect.truncated));
  d.emplace_back("direct_method", c.direct_method);
  // The matched modes one row each (YAML matrices hold no NaN): indirect Hz, damping, direct
  // Hz, damping, frequency disagreement %, coherence; the modes one method alone found apart.
  std::vector<std::vector<double>> rows;
  std::vector<double> indirect_only, direct_only;
  for (const auto& m : c.modes) {
    if (m.matched) {
      rows.push_back({m.indirect_hz, m.indirect_damping, m.direct_hz, m.direct_damping,
                      m.frequency_disagreement_percent, m.coherence});
    } else if (std::isnan(m.direct_hz)) {
      indirect_only.push_back(m.indirect_hz);
    } else {
      direct_only.push_back(m.direct_hz);
    }
  }
  Eigen::MatrixXd modes(static_cast<Eigen::Index>(rows.size()), 6);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (Eigen::Index j = 0; j < 6; ++j)
      modes(static_cast<Eigen::Index>(i), j) = rows[i][static_cast<std::size_t>(j)];
  }
  d.emplace_back(
      "mode_columns",
      std::vector<std::string>{"indirect_hz", "indirect_damping", "direct_hz", "direct_damping",
                               "frequency_disagreement_percent", "coherence"});
  d.emplace_back("modes", modes);
  d.emplace_back("indirect_only_mode_hz", row(indirect_only));
  d.emplace_back("direct_only_mode_hz", row(direct_only));
  d.emplace_back("agreement_percent", c.agreement_percent);
  d.emplace_back("methods_agree", std::string(c.agree ? "yes" : "no"));
  d.emplace_back("reference_excites_modes", std::string(c.excited ? "yes" : "no"));
  if (std::isfinite(c.controller_mismatch_percent))
    d.emplace_back("controller_mismatch_percent", c.controller_mismatch_percent);
  d.emplace_back("poles", datasets::complex_rows(g.poles()));
  return f;
}

}  // namespace flexid::ident
