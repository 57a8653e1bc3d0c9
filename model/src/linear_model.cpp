#include "flexid/model/linear_model.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/model/polynomial.hpp"

namespace flexid::model {
namespace {

void check_finite(const Eigen::MatrixXd& m, const char* name) {
  if (!m.allFinite()) {
    throw std::invalid_argument(std::string("LinearModel: matrix ") + name +
                                " has a non-finite entry");
  }
}

void check_channel(const LinearModel& m, int output, int input) {
  if (output < 0 || output >= m.outputs() || input < 0 || input >= m.inputs()) {
    throw std::out_of_range("LinearModel: channel (output " + std::to_string(output) + ", input " +
                            std::to_string(input) + ") outside a model with " +
                            std::to_string(m.outputs()) + " outputs and " +
                            std::to_string(m.inputs()) + " inputs");
  }
}

LinearModel same_labels(LinearModel out, const LinearModel& from) {
  out.state_names = from.state_names;
  out.input_names = from.input_names;
  out.output_names = from.output_names;
  return out;
}

double tustin_k(double ts, double prewarp_rad_s) {
  if (prewarp_rad_s < 0.0 || !std::isfinite(prewarp_rad_s)) {
    throw std::invalid_argument("prewarp_rad_s must be >= 0, got " + std::to_string(prewarp_rad_s));
  }
  if (prewarp_rad_s == 0.0) return 2.0 / ts;
  if (prewarp_rad_s * ts / 2.0 >= M_PI / 2.0) {
    throw std::invalid_argument("prewarp frequency " + std::to_string(prewarp_rad_s) +
                                " rad/s is at or above the Nyquist frequency " +
                                std::to_string(M_PI / ts) + " rad/s");
  }
  return prewarp_rad_s / std::tan(prewarp_rad_s * ts / 2.0);
}

}  // namespace

std::complex<double> TransferFunction::evaluate(std::complex<double> s) const {
  return poly_eval(num, s) / poly_eval(den, s);
}
Eigen::VectorXcd TransferFunction::poles() const { return poly_roots(den); }
Eigen::VectorXcd TransferFunction::zeros() const { return poly_roots(num); }

LinearModel::LinearModel(Eigen::MatrixXd a, Eigen::MatrixXd b, Eigen::MatrixXd c, Eigen::MatrixXd d,
                         double sample_period_s)
    : a_(std::move(a)), b_(std::move(b)), c_(std::move(c)), d_(std::move(d)), ts_(sample_period_s) {
  const auto n = a_.rows();
  if (a_.cols() != n || b_.rows() != n || c_.cols() != n || d_.rows() != c_.rows() ||
      d_.cols() != b_.cols()) {
    throw std::invalid_argument(
        "LinearModel: inconsistent sizes A " + std::to_string(a_.rows()) + "x" +
        std::to_string(a_.cols()) + ", B " + std::to_string(b_.rows()) + "x" +
        std::to_string(b_.cols()) + ", C " + std::to_string(c_.rows()) + "x" +
        std::to_string(c_.cols()) + ", D " + std::to_string(d_.rows()) + "x" +
        std::to_string(d_.cols()) + " (expected A n x n, B n x m, C p x n, D p x m)");
  }
  if (!(ts_ >= 0.0) || !std::isfinite(ts_)) {
    throw std::invalid_argument("LinearModel: sample period must be >= 0 s (0 = continuous), got " +
                                std::to_string(ts_));
  }
  check_finite(a_, "A");
  check_finite(b_, "B");
  check_finite(c_, "C");
  check_finite(d_, "D");
}

LinearModel LinearModel::from_transfer_function(const TransferFunction& tf) {
  Eigen::VectorXd den = poly_trim(tf.den, 0.0);
  Eigen::VectorXd num = poly_trim(tf.num, 0.0);
  if (den.size() == 0 || den(0) == 0.0) {
    throw std::invalid_argument("transfer function: denominator is zero");
  }
  const Eigen::Index n = den.size() - 1;
  if (num.size() - 1 > n) {
    throw std::invalid_argument("transfer function: improper (numerator degree " +
                                std::to_string(num.size() - 1) + " > denominator degree " +
                                std::to_string(n) + ")");
  }
  const double lead = den(0);
  den /= lead;
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n + 1);
  b.tail(num.size()) = num / lead;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n), bm(n, 1), c = Eigen::MatrixXd::Zero(1, n),
                  d(1, 1);
  for (Eigen::Index i = 0; i < n; ++i) {
    a(i, 0) = -den(i + 1);
    if (i + 1 < n) a(i, i + 1) = 1.0;
    bm(i, 0) = b(i + 1) - den(i + 1) * b(0);
  }
  if (n > 0) c(0, 0) = 1.0;
  d(0, 0) = b(0);
  return LinearModel(a, bm, c, d, tf.sample_period_s);
}

Eigen::VectorXcd LinearModel::poles() const {
  if (states() == 0) return Eigen::VectorXcd(0);
  return Eigen::EigenSolver<Eigen::MatrixXd>(a_, false).eigenvalues();
}

int LinearModel::relative_degree(int output, int input) const {
  check_channel(*this, output, input);
  const double dscale = std::abs(d_(output, input));
  const double cnorm = c_.row(output).norm(), bnorm = b_.col(input).norm();
  if (dscale > 1e-14 * (1.0 + cnorm * bnorm)) return 0;
  // C A^(r-1) B counts as nonzero above 1e-10 of ||C|| ||A||^(r-1) ||B||, the scale of the
  // errors of a computed realization (a ZOH inverse's C B is 1e-17 of it, not 0). A realization
  // with exact structure is judged against 1e-8 of |C| |A|^(r-1) |B| instead, the entrywise-
  // absolute product: the scale of the product's own rounding error, blind to entries of A it
  // does not reach. (Against norms, the stiff modes of the finite-element model, ||A|| ~ 1e5 in
  // modal coordinates at 8 elements and 1e9 in nodal ones at 6, declared the tip's genuine
  // C A B = 0.006 zero, and then every Markov parameter.)
  const Eigen::VectorXd b = b_.col(input), abs_b = b.cwiseAbs();
  const Eigen::MatrixXd abs_a = a_.cwiseAbs();
  Eigen::RowVectorXd cak = c_.row(output), abs_cak = cak.cwiseAbs();
  double anorm_k = 1.0;
  const double anorm = a_.norm();
  for (int r = 1; r <= states(); ++r) {
    const double markov = std::abs(cak.dot(b));
    const double scale =
        exact_structure ? 1e-8 * abs_cak.dot(abs_b) : 1e-10 * cnorm * anorm_k * bnorm;
    if (markov > scale) return r;
    cak = cak * a_;
    if (exact_structure) abs_cak = abs_cak * abs_a;
    anorm_k *= anorm;
  }
  throw std::domain_error("LinearModel: the transfer function from input " + std::to_string(input) +
                          " to output " + std::to_string(output) + " is identically zero");
}

Eigen::MatrixXd LinearModel::zero_dynamics_matrix(int output, int input) const {
  const int r = relative_degree(output, input);
  const int n = states();
  const Eigen::VectorXd b = b_.col(input);
  if (r == 0) {
    const double d = d_(output, input);
    return a_ - b * c_.row(output) / d;
  }
  Eigen::MatrixXd zd(r, n);
  zd.row(0) = c_.row(output);
  for (int i = 1; i < r; ++i) zd.row(i) = zd.row(i - 1) * a_;
  const double markov = zd.row(r - 1).dot(b);
  // Projection onto ker(C A^(r-1)) along B; the zero dynamics live on ker(Zd), which is invariant
  // under P A (seed App. A, steps 2-4).
  const Eigen::MatrixXd p = Eigen::MatrixXd::Identity(n, n) - b * zd.row(r - 1) / markov;
  if (n == r) return Eigen::MatrixXd(0, 0);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(zd.transpose());
  const Eigen::MatrixXd q = qr.householderQ();
  const Eigen::MatrixXd v = q.rightCols(n - r);
  return v.transpose() * p * a_ * v;
}

Eigen::VectorXcd LinearModel::zeros(int output, int input) const {
  const Eigen::MatrixXd az = zero_dynamics_matrix(output, input);
  if (az.rows() == 0) return Eigen::VectorXcd(0);
  return Eigen::EigenSolver<Eigen::MatrixXd>(az, false).eigenvalues();
}

ZeroPoleGain LinearModel::zero_pole_gain(int output, int input) const {
  check_channel(*this, output, input);
  ZeroPoleGain z;
  z.sample_period_s = ts_;
  z.poles = poles();
  try {
    z.relative_degree = relative_degree(output, input);
  } catch (const std::domain_error&) {
    return z;
  }
  z.gain = d_(output, input);
  if (z.relative_degree > 0) {
    Eigen::RowVectorXd cak = c_.row(output);
    for (int i = 1; i < z.relative_degree; ++i) cak = cak * a_;
    z.gain = cak.dot(b_.col(input));
  }
  z.zeros = zeros(output, input);
  return z;
}

TransferFunction LinearModel::transfer_function(int output, int input) const {
  const ZeroPoleGain z = zero_pole_gain(output, input);
  TransferFunction tf;
  tf.sample_period_s = ts_;
  tf.den = poly_from_roots(z.poles);
  tf.num = Eigen::VectorXd::Zero(states() + 1);
  if (z.relative_degree < 0) return tf;
  const Eigen::VectorXd num = z.gain * poly_from_roots(z.zeros);
  tf.num.tail(num.size()) = num;
  return tf;
}

double LinearModel::dc_gain(int output, int input) const {
  check_channel(*this, output, input);
  const TransferFunction tf = transfer_function(output, input);
  const std::complex<double> at = is_continuous() ? 0.0 : 1.0;
  const double den = poly_eval(tf.den, at).real(), num = poly_eval(tf.num, at).real();
  const double scale = tf.den.cwiseAbs().sum();
  if (std::abs(den) <= 1e-12 * scale) {
    if (num == 0.0) return std::numeric_limits<double>::quiet_NaN();
    return num > 0 ? std::numeric_limits<double>::infinity()
                   : -std::numeric_limits<double>::infinity();
  }
  return num / den;
}

Eigen::MatrixXcd LinearModel::frequency_response(double omega_rad_s) const {
  const std::complex<double> j(0.0, 1.0);
  const std::complex<double> s =
      is_continuous() ? j * omega_rad_s : std::exp(j * omega_rad_s * ts_);
  const int n = states();
  Eigen::MatrixXcd m = s * Eigen::MatrixXcd::Identity(n, n) - a_.cast<std::complex<double>>();
  Eigen::MatrixXcd x = m.partialPivLu().solve(b_.cast<std::complex<double>>());
  return c_.cast<std::complex<double>>() * x + d_.cast<std::complex<double>>();
}

LinearModel LinearModel::select(const std::vector<int>& outs, const std::vector<int>& ins) const {
  Eigen::MatrixXd b(states(), ins.size()), c(outs.size(), states()), d(outs.size(), ins.size());
  for (std::size_t j = 0; j < ins.size(); ++j) {
    check_channel(*this, 0, ins[j]);
    b.col(j) = b_.col(ins[j]);
  }
  for (std::size_t i = 0; i < outs.size(); ++i) {
    check_channel(*this, outs[i], 0);
    c.row(i) = c_.row(outs[i]);
    for (std::size_t j = 0; j < ins.size(); ++j) d(i, j) = d_(outs[i], ins[j]);
  }
  LinearModel out(a_, b, c, d, ts_);
  out.state_names = state_names;
  out.exact_structure = exact_structure;
  for (int j : ins) {
    if (j < static_cast<int>(input_names.size())) out.input_names.push_back(input_names[j]);
  }
  for (int i : outs) {
    if (i < static_cast<int>(output_names.size())) out.output_names.push_back(output_names[i]);
  }
  return out;
}

LinearModel LinearModel::with_output(Eigen::MatrixXd c, Eigen::MatrixXd d) const {
  LinearModel out(a_, b_, std::move(c), std::move(d), ts_);
  out.state_names = state_names;
  out.exact_structure = exact_structure;
  out.input_names = input_names;
  return out;
}

LinearModel series(const LinearModel& g1, const LinearModel& g2) {
  if (g1.outputs() != g2.inputs() || g1.sample_period_s() != g2.sample_period_s()) {
    throw std::invalid_argument("series: first model has " + std::to_string(g1.outputs()) +
                                " outputs and Ts " + std::to_string(g1.sample_period_s()) +
                                ", second has " + std::to_string(g2.inputs()) + " inputs and Ts " +
                                std::to_string(g2.sample_period_s()));
  }
  const int n1 = g1.states(), n2 = g2.states();
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n1 + n2, n1 + n2);
  a.topLeftCorner(n1, n1) = g1.a();
  a.bottomLeftCorner(n2, n1) = g2.b() * g1.c();
  a.bottomRightCorner(n2, n2) = g2.a();
  Eigen::MatrixXd b(n1 + n2, g1.inputs());
  b << g1.b(), g2.b() * g1.d();
  Eigen::MatrixXd c(g2.outputs(), n1 + n2);
  c << g2.d() * g1.c(), g2.c();
  LinearModel out(a, b, c, g2.d() * g1.d(), g1.sample_period_s());
  out.exact_structure = g1.exact_structure && g2.exact_structure;
  return out;
}

LinearModel feedback(const LinearModel& g, const LinearModel& h, int sign) {
  if (g.outputs() != h.inputs() || h.outputs() != g.inputs() ||
      g.sample_period_s() != h.sample_period_s()) {
    throw std::invalid_argument("feedback: G must map the outputs of H and back, at one Ts");
  }
  const double s = sign < 0 ? -1.0 : 1.0;
  const int ng = g.states(), nh = h.states(), m = g.inputs();
  const Eigen::MatrixXd e = (Eigen::MatrixXd::Identity(m, m) - s * h.d() * g.d()).inverse();
  // u = E (r + s Dh Cg xg + s Ch xh); y = Cg xg + Dg u.
  const Eigen::MatrixXd u_xg = s * e * h.d() * g.c(), u_xh = s * e * h.c(), u_r = e;
  const Eigen::MatrixXd y_xg = g.c() + g.d() * u_xg, y_xh = g.d() * u_xh, y_r = g.d() * u_r;
  Eigen::MatrixXd a(ng + nh, ng + nh), b(ng + nh, m), c(g.outputs(), ng + nh);
  a << g.a() + g.b() * u_xg, g.b() * u_xh, h.b() * y_xg, h.a() + h.b() * y_xh;
  b << g.b() * u_r, h.b() * y_r;
  c << y_xg, y_xh;
  LinearModel out(a, b, c, y_r, g.sample_period_s());
  out.exact_structure = g.exact_structure && (h.exact_structure || h.states() == 0);
  return out;
}

LinearModel c2d(const LinearModel& m, double ts, const DiscretizationOptions& o) {
  if (!m.is_continuous()) throw std::invalid_argument("c2d: model is already discrete");
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument("c2d: sample period must be > 0 s, got " + std::to_string(ts));
  }
  const int n = m.states(), nu = m.inputs();
  if (o.method == DiscretizationMethod::kZoh) {
    Eigen::MatrixXd big = Eigen::MatrixXd::Zero(n + nu, n + nu);
    big.topLeftCorner(n, n) = m.a() * ts;
    big.topRightCorner(n, nu) = m.b() * ts;
    const Eigen::MatrixXd e = big.exp();
    return same_labels(
        LinearModel(e.topLeftCorner(n, n), e.topRightCorner(n, nu), m.c(), m.d(), ts), m);
  }
  const double k = tustin_k(ts, o.prewarp_rad_s);
  const Eigen::MatrixXd i = Eigen::MatrixXd::Identity(n, n);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(i - m.a() / k);
  const Eigen::MatrixXd ad = lu.solve(i + m.a() / k);
  const Eigen::MatrixXd inv_b = lu.solve(m.b());
  const Eigen::MatrixXd cd = m.c() * lu.inverse();
  return same_labels(LinearModel(ad, inv_b * (2.0 / k), cd, m.d() + m.c() * inv_b / k, ts), m);
}

LinearModel d2c(const LinearModel& m, const DiscretizationOptions& o) {
  if (m.is_continuous()) throw std::invalid_argument("d2c: model is already continuous");
  const double ts = m.sample_period_s();
  const int n = m.states(), nu = m.inputs();
  if (o.method == DiscretizationMethod::kZoh) {
    const Eigen::VectorXcd p = m.poles();
    for (Eigen::Index i = 0; i < p.size(); ++i) {
      if (std::abs(p(i).imag()) < 1e-12 && p(i).real() <= 0.0) {
        throw std::domain_error(
            "d2c (ZOH): pole at z = " + std::to_string(p(i).real()) +
            " on the negative real axis has no continuous-time ZOH equivalent; use Tustin");
      }
    }
    Eigen::MatrixXd big = Eigen::MatrixXd::Identity(n + nu, n + nu);
    big.topLeftCorner(n, n) = m.a();
    big.topRightCorner(n, nu) = m.b();
    const Eigen::MatrixXd l = big.log() / ts;
    return same_labels(
        LinearModel(l.topLeftCorner(n, n), l.topRightCorner(n, nu), m.c(), m.d(), 0.0), m);
  }
  const double k = tustin_k(ts, o.prewarp_rad_s);
  const Eigen::MatrixXd i = Eigen::MatrixXd::Identity(n, n);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(m.a() + i);
  if (std::abs(lu.determinant()) < 1e-14) {
    throw std::domain_error("d2c (Tustin): pole at z = -1 has no continuous-time equivalent");
  }
  const Eigen::MatrixXd a = k * lu.solve(m.a() - i);
  const Eigen::MatrixXd inv_b = lu.solve(m.b());
  const Eigen::MatrixXd c = 2.0 * m.c() * lu.inverse();
  return same_labels(LinearModel(a, k * inv_b, c, m.d() - m.c() * inv_b, 0.0), m);
}

LinearModel resample(const LinearModel& m, double new_ts) {
  if (m.is_continuous()) throw std::invalid_argument("resample: model is continuous; use c2d");
  if (!(new_ts > 0.0) || !std::isfinite(new_ts)) {
    throw std::invalid_argument("resample: sample period must be > 0 s, got " +
                                std::to_string(new_ts));
  }
  const double ratio = new_ts / m.sample_period_s();
  const double rounded = std::round(ratio);
  if (rounded >= 1.0 && std::abs(ratio - rounded) < 1e-9 * ratio) {
    // Input held over `ratio` old periods: x[k+1] = Ad^m x + sum_i Ad^i Bd u (exact).
    const int steps = static_cast<int>(rounded);
    Eigen::MatrixXd ad = Eigen::MatrixXd::Identity(m.states(), m.states());
    Eigen::MatrixXd bd = Eigen::MatrixXd::Zero(m.states(), m.inputs());
    for (int i = 0; i < steps; ++i) {
      bd += ad * m.b();
      ad = ad * m.a();
    }
    return same_labels(LinearModel(ad, bd, m.c(), m.d(), new_ts), m);
  }
  return c2d(d2c(m), new_ts);
}

LinearModel balance(const LinearModel& m) {
  const int n = m.states();
  Eigen::MatrixXd a = m.a(), b = m.b(), c = m.c();
  Eigen::VectorXd d = Eigen::VectorXd::Ones(n);
  constexpr double kRadix = 2.0, kRadix2 = kRadix * kRadix;
  for (bool done = false; !done;) {
    done = true;
    for (int i = 0; i < n; ++i) {
      // Off-diagonal column norm (with C's column) against row norm (with B's row) of state i.
      double col = c.col(i).cwiseAbs().sum(), row = b.row(i).cwiseAbs().sum();
      for (int j = 0; j < n; ++j) {
        if (j == i) continue;
        col += std::abs(a(j, i));
        row += std::abs(a(i, j));
      }
      if (col == 0.0 || row == 0.0 || !std::isfinite(col) || !std::isfinite(row)) continue;
      const double sum = col + row;
      double f = 1.0;
      for (double g = row / kRadix; col < g && f < 1e300; col *= kRadix2) f *= kRadix;
      for (double g = row * kRadix; col >= g && f > 1e-300; col /= kRadix2) f /= kRadix;
      if ((col + row) / f < 0.95 * sum) {
        done = false;
        d(i) *= f;
        a.row(i) /= f;
        b.row(i) /= f;
        a.col(i) *= f;
        c.col(i) *= f;
      }
    }
  }
  LinearModel out(a, b, c, m.d(), m.sample_period_s());
  out.state_names = m.state_names;
  out.input_names = m.input_names;
  out.output_names = m.output_names;
  out.exact_structure = m.exact_structure;  // scaling by powers of 2 keeps zeros and values
  return out;
}

}  // namespace flexid::model
