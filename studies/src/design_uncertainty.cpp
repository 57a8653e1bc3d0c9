#include "flexid/studies/design_uncertainty.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include "flexid/control/designs.hpp"
#include "flexid/datasets/dataset.hpp"

namespace flexid::studies {
namespace {

// The plan's table of the design (what the controller feeds forward).
const Eigen::VectorXd& plan_table(const DesignOutcome& d) { return d.design.inversion->u_table; }

std::complex<double> nearest(const Eigen::VectorXcd& roots, std::complex<double> to) {
  std::complex<double> best(std::numeric_limits<double>::quiet_NaN(), 0.0);
  double dist = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < roots.size(); ++i) {
    if (std::abs(roots(i) - to) < dist) {
      dist = std::abs(roots(i) - to);
      best = roots(i);
    }
  }
  return best;
}

}  // namespace

DesignUncertainty design_uncertainty(const datasets::ModelFile& file, const std::string& where,
                                     const DesignTask& task,
                                     const DesignUncertaintyOptions& options) {
  if (task.kind != "inversion" && task.kind != "inversion-joint") {
    throw std::invalid_argument(
        "--uncertainty applies to design inversion (the planned input is "
        "what it propagates to); got " +
        task.kind);
  }
  if (file.kind != datasets::ModelKind::kPolynomial) {
    throw std::invalid_argument(
        where + " is a " + datasets::to_string(file.kind) +
        " model: --uncertainty needs a polynomial model with its parameter covariance "
        "(identify arx|armax|oe write one)");
  }
  if (options.samples < 2) {
    throw std::invalid_argument("--uncertainty: expected at least 2 sampled models, got " +
                                std::to_string(options.samples));
  }
  const Eigen::MatrixXd cov = ident::parameter_covariance(file.estimate, where);
  if (cov.rows() != file.polynomial.parameter_count()) {
    throw std::invalid_argument(where + ": estimate has " + std::to_string(cov.rows()) +
                                " parameters, the polynomial " +
                                std::to_string(file.polynomial.parameter_count()));
  }
  const DesignOutcome nominal = design_from_model(&file, where, task);
  DesignUncertainty out;
  const bool joint = nominal.design.kind == "inversion-joint";
  out.signal = std::string(joint ? datasets::columns::kJointReference : datasets::columns::kTorque);
  out.sample_period_s = task.ts;
  const Eigen::VectorXd& u0 = plan_table(nominal);
  const Eigen::Index n = u0.size();
  out.nominal = u0;
  out.nominal_peak = n > 0 ? u0.cwiseAbs().maxCoeff() : 0.0;
  out.time_s = Eigen::VectorXd::LinSpaced(n, 0.0, static_cast<double>(n - 1) * task.ts);

  // First-order confidence of the kept unstable zeros of the design model: its zeros are not a
  // pointwise map of the discrete ones under the ZOH inverse (only Tustin maps zeros to zeros),
  // and the cleanup decides which are kept, so the Jacobian is taken through design_model itself
  // by central differences (2 p conversions, no designs).
  const Eigen::VectorXcd& nz = nominal.model.unstable_zeros;
  out.unstable_zeros.resize(static_cast<std::size_t>(nz.size()));
  if (nz.size() > 0) {
    const ident::DesignConversionOptions co = design_conversion(task);
    const Eigen::VectorXd theta = file.polynomial.parameters();
    const Eigen::Index p = theta.size();
    Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(2 * nz.size(), p);
    datasets::ModelFile moved = file;
    bool ok = true;
    for (Eigen::Index k = 0; k < p && ok; ++k) {
      const double sd = std::sqrt(cov(k, k));
      if (!(sd > 0.0)) continue;  // a parameter known exactly moves nothing
      const double h = 1e-3 * sd;
      Eigen::VectorXcd side[2];
      for (int s = 0; s < 2 && ok; ++s) {
        Eigen::VectorXd th = theta;
        th(k) += s == 0 ? h : -h;
        moved.polynomial = model::with_parameters(file.polynomial, th);
        try {
          side[s] = ident::design_model(moved, co, where).unstable_zeros;
        } catch (const std::exception&) {
          ok = false;
        }
        ok = ok && side[s].size() == nz.size();
      }
      if (!ok) break;
      for (Eigen::Index i = 0; i < nz.size(); ++i) {
        const std::complex<double> d =
            (nearest(side[0], nz(i)) - nearest(side[1], nz(i))) / (2.0 * h);
        jac(2 * i, k) = d.real();
        jac(2 * i + 1, k) = d.imag();
      }
    }
    for (Eigen::Index i = 0; i < nz.size(); ++i) {
      const auto ji = jac.middleRows(2 * i, 2);
      // !ok: a step of 1e-3 sigma changed the zeros' count: no first-order answer (infinite).
      out.unstable_zeros[static_cast<std::size_t>(i)].linearized = ident::root_confidence(
          nz(i), ok ? Eigen::Matrix2d(ji * cov * ji.transpose())
                    : Eigen::Matrix2d::Constant(std::numeric_limits<double>::infinity()));
    }
  }

  const std::vector<model::PolynomialModel> draws =
      ident::sample_models(file.polynomial, cov, options.samples, options.seed);
  out.samples = options.samples;
  Eigen::MatrixXd tables(n, options.samples);  // column j: sampled plan j (designed ones first)
  std::vector<double> peaks;
  std::vector<std::vector<std::complex<double>>> zero_draws(out.unstable_zeros.size());
  std::map<std::string, int> failures;
  datasets::ModelFile sample = file;
  for (int j = 0; j < options.samples; ++j) {
    sample.polynomial = draws[static_cast<std::size_t>(j)];
    try {
      const DesignOutcome d = design_from_model(&sample, where, task);
      const Eigen::VectorXd& u = plan_table(d);
      auto col = tables.col(out.designed);
      const Eigen::Index m = std::min(n, u.size());
      col.head(m) = u.head(m);
      if (m < n) col.tail(n - m).setConstant(m > 0 ? u(m - 1) : 0.0);
      peaks.push_back(u.size() > 0 ? u.cwiseAbs().maxCoeff() : 0.0);
      ++out.designed;
      const Eigen::VectorXcd& uz = d.model.unstable_zeros;
      if (uz.size() != nz.size()) ++out.changed_unstable_zero_count;
      for (std::size_t i = 0; i < out.unstable_zeros.size() && uz.size() > 0; ++i) {
        zero_draws[i].push_back(nearest(uz, nz(static_cast<Eigen::Index>(i))));
      }
    } catch (const std::exception& e) {
      // A sampled model the design refuses is an outcome of the uncertainty, not an error.
      std::string why = e.what();
      if (why.size() > 160) why = why.substr(0, 157) + "...";
      ++failures[why];
    }
    if (options.progress) options.progress(j + 1, options.samples);
  }
  for (const auto& [why, count] : failures) {
    out.failures.push_back(why + ": " + std::to_string(count));
  }
  const int k = out.designed;
  out.mean = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  out.std_dev = out.lower_2_5 = out.upper_97_5 = out.minimum = out.maximum = out.mean;
  if (k > 0) {
    const auto used = tables.leftCols(k);
    out.mean = used.rowwise().mean();
    out.std_dev =
        k > 1 ? Eigen::VectorXd(
                    ((used.colwise() - out.mean).rowwise().squaredNorm() / (k - 1)).cwiseSqrt())
              : Eigen::VectorXd::Zero(n);
    out.minimum = used.rowwise().minCoeff();
    out.maximum = used.rowwise().maxCoeff();
    std::vector<double> row(static_cast<std::size_t>(k));
    // Quantiles by linear interpolation between order statistics (numpy's default).
    const auto quantile = [&](double q) {
      const double pos = q * (k - 1);
      const auto lo = static_cast<std::size_t>(std::floor(pos));
      const std::size_t hi = std::min(lo + 1, row.size() - 1);
      return row[lo] + (pos - lo) * (row[hi] - row[lo]);
    };
    for (Eigen::Index t = 0; t < n; ++t) {
      for (int j = 0; j < k; ++j) row[static_cast<std::size_t>(j)] = used(t, j);
      std::sort(row.begin(), row.end());
      out.lower_2_5(t) = quantile(0.025);
      out.upper_97_5(t) = quantile(0.975);
    }
    const Eigen::Map<const Eigen::VectorXd> p(peaks.data(), static_cast<Eigen::Index>(k));
    out.peak_mean = p.mean();
    out.peak_std = k > 1 ? std::sqrt((p.array() - out.peak_mean).square().sum() / (k - 1)) : 0.0;
    out.peak_max = p.maxCoeff();
  }
  for (std::size_t i = 0; i < out.unstable_zeros.size(); ++i) {
    const auto& zs = zero_draws[i];
    UncertainZero& z = out.unstable_zeros[i];
    z.sampled = static_cast<int>(zs.size());
    if (zs.size() < 2) continue;
    double mr = 0.0, mi = 0.0;
    for (const auto& v : zs) {
      mr += v.real();
      mi += v.imag();
    }
    mr /= zs.size();
    mi /= zs.size();
    double vr = 0.0, vi = 0.0;
    for (const auto& v : zs) {
      vr += (v.real() - mr) * (v.real() - mr);
      vi += (v.imag() - mi) * (v.imag() - mi);
    }
    z.sampled_re_std = std::sqrt(vr / (zs.size() - 1));
    z.sampled_im_std = std::sqrt(vi / (zs.size() - 1));
  }
  return out;
}

}  // namespace flexid::studies
