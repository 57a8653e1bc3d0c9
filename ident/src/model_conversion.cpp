#include "flexid/ident/model_conversion.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "flexid/ident/continuous.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
namespace {

const Eigen::IOFormat kRow(6, Eigen::DontAlignCols, " ", " ");

using Complex = std::complex<double>;

std::string num_str(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}
std::string root_str(Complex z) {
  if (z.imag() == 0.0) return num_str(z.real());
  return num_str(z.real()) + (z.imag() < 0 ? "-" : "+") + num_str(std::abs(z.imag())) + "j";
}
std::string roots_str(const Eigen::VectorXcd& r) {
  std::string s;
  for (Eigen::Index i = 0; i < r.size(); ++i) s += (i ? ", " : "") + root_str(r(i));
  return s;
}

// prod (s - r_i) in complex arithmetic, real part kept: eigenvalues are conjugate only to
// rounding, which poly_from_roots rejects.
Eigen::VectorXd real_poly(const std::vector<Complex>& r) {
  Eigen::VectorXcd c = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(r.size()) + 1);
  c(0) = 1.0;
  for (std::size_t k = 0; k < r.size(); ++k) {
    for (Eigen::Index i = static_cast<Eigen::Index>(k) + 1; i >= 1; --i) c(i) -= r[k] * c(i - 1);
  }
  return c.real();
}

Eigen::VectorXcd to_vector(const std::vector<Complex>& v) {
  Eigen::VectorXcd out(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) out(static_cast<Eigen::Index>(i)) = v[i];
  return out;
}

const std::vector<model::OutputChannel>& all_channels() {
  using model::OutputChannel;
  static const std::vector<OutputChannel> c = {OutputChannel::kTip, OutputChannel::kHub,
                                               OutputChannel::kGauge1, OutputChannel::kGauge2,
                                               OutputChannel::kGauge3};
  return c;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

Eigen::VectorXcd unstable_zeros_of(const model::LinearModel& m) {
  if (m.outputs() == 0) return {};
  int tip = 0;
  for (int i = 0; i < m.outputs(); ++i) {
    if (i < static_cast<int>(m.output_names.size()) && m.output_names[i] == "tip") tip = i;
  }
  Eigen::VectorXcd z;
  try {
    z = m.zeros(tip, 0);
  } catch (const std::exception&) {
    return {};
  }
  std::vector<Complex> out;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    if (z(i).real() > 1e-9 * std::abs(z(i))) out.push_back(z(i));
  }
  return to_vector(out);
}

}  // namespace

CleanedTransferFunction clean_transfer_function(const Eigen::Ref<const Eigen::VectorXcd>& zeros,
                                                const Eigen::Ref<const Eigen::VectorXcd>& poles,
                                                double gain, const std::vector<bool>& drop_zero,
                                                const DesignConversionOptions& o) {
  if (static_cast<Eigen::Index>(drop_zero.size()) != zeros.size() && !drop_zero.empty()) {
    throw std::invalid_argument("clean_transfer_function: one drop flag per zero");
  }
  double w_max = 0.0;
  for (Eigen::Index i = 0; i < poles.size(); ++i) w_max = std::max(w_max, std::abs(poles(i)));
  std::vector<Complex> z_kept, z_dropped, p_kept(poles.data(), poles.data() + poles.size()),
      p_dropped;
  Complex k = gain;
  for (Eigen::Index i = 0; i < zeros.size(); ++i) {
    const Complex z = zeros(i);
    const bool flagged = !drop_zero.empty() && drop_zero[static_cast<std::size_t>(i)];
    const bool fast = (w_max > 0.0 && std::abs(z) > o.fast_zero_ratio * w_max) ||
                      (o.nyquist_rad_s > 0.0 && std::abs(z) > o.nyquist_rad_s);
    if (flagged || fast) {
      // (s - z) -> (-z): the factor's low-frequency value, so lim s^k G(s) stays.
      k *= -z;
      z_dropped.push_back(z);
    } else {
      z_kept.push_back(z);
    }
  }
  // Cancelling pairs, nearest first.
  for (bool found = true; found;) {
    found = false;
    double best = INFINITY;
    std::size_t bz = 0, bp = 0;
    for (std::size_t i = 0; i < z_kept.size(); ++i) {
      for (std::size_t j = 0; j < p_kept.size(); ++j) {
        const double scale = std::max(std::abs(p_kept[j]), 1e-12);
        const double d = std::abs(z_kept[i] - p_kept[j]) / scale;
        if (d <= o.cancellation_tolerance && d < best) {
          best = d;
          bz = i;
          bp = j;
          found = true;
        }
      }
    }
    if (found) {
      const Complex z = z_kept[bz], p = p_kept[bp];
      if (std::abs(p) > 1e-12) k *= z / p;  // (s - z)/(s - p) -> z/p at low frequency
      z_dropped.push_back(z);
      p_dropped.push_back(p);
      z_kept.erase(z_kept.begin() + static_cast<std::ptrdiff_t>(bz));
      p_kept.erase(p_kept.begin() + static_cast<std::ptrdiff_t>(bp));
    }
  }
  CleanedTransferFunction out;
  out.tf.num = k.real() * real_poly(z_kept);
  out.tf.den = real_poly(p_kept);
  out.tf.sample_period_s = 0.0;
  out.dropped_zeros = to_vector(z_dropped);
  out.dropped_poles = to_vector(p_dropped);
  out.kept_zeros = to_vector(z_kept);
  out.kept_poles = to_vector(p_kept);
  return out;
}

DesignConversionOptions sampled_design_conversion(double sample_period_s) {
  if (!(sample_period_s > 0.0) || !std::isfinite(sample_period_s)) {
    throw std::invalid_argument("sampled_design_conversion: sample period must be > 0 s, got " +
                                std::to_string(sample_period_s));
  }
  DesignConversionOptions o;
  o.max_mode_rad_s = std::numbers::pi / sample_period_s;
  o.max_default_modes = kDefaultDesignModes;
  return o;
}

DesignModel design_model(const datasets::ModelFile& f, const DesignConversionOptions& o,
                         const std::string& where) {
  DesignModel out;
  out.joint_loop = f.joint_loop;
  out.input = f.inputs.empty() ? std::string() : f.inputs.front();
  switch (f.kind) {
    case datasets::ModelKind::kPhysical: {
      const int n = o.elements > 0 ? o.elements : f.elements;
      // In modal coordinates: the nodal realization's M^-1 K (1e9 at 6 elements) makes its
      // zeros and Markov parameters ill-posed; the modal one's zeros converge with N.
      const model::FlexibleLinkModel link(f.params, n);
      if (o.flexible_modes >= link.dofs()) {
        throw std::invalid_argument(where + ": " + std::to_string(o.flexible_modes) +
                                    " flexible modes requested; " + std::to_string(n) +
                                    " element(s) have " + std::to_string(link.dofs() - 1) +
                                    " (use more elements)");
      }
      int modes = o.flexible_modes;
      if (modes < 0 && (o.max_mode_rad_s > 0.0 || o.max_default_modes > 0)) {
        const Eigen::VectorXd w = link.natural_frequencies_rad_s();
        const Eigen::Index cap = o.max_default_modes > 0 ? o.max_default_modes : w.size();
        modes = 0;
        while (modes < std::min(w.size(), cap) &&
               (o.max_mode_rad_s <= 0.0 || w(modes) < o.max_mode_rad_s)) {
          ++modes;
        }
        if (modes == w.size()) modes = -1;
      }
      const model::ModalModel mm = link.modal_state_space(all_channels(), modes);
      out.model = mm.model;
      out.notes.push_back("physical model, " + std::to_string(n) + " Hermite element" +
                          (n == 1 ? "" : "s") + ": outputs tip, hub, gauge1..3");
      if (modes >= 0 && o.flexible_modes < 0) {
        std::ostringstream note;
        note << "design modes: the lowest " << modes << " below the loop's Nyquist frequency ("
             << o.max_mode_rad_s << " rad/s; a zero-order hold cannot act above it), at most "
             << o.max_default_modes << "; --modes K to choose";
        out.notes.push_back(note.str());
      }
      if (mm.dropped_frequencies_rad_s.size() > 0) {
        std::ostringstream note;
        note << "modal truncation: kept the rigid mode and " << mm.kept_frequencies_rad_s.size()
             << " flexible mode(s) (" << mm.kept_frequencies_rad_s.transpose().format(kRow)
             << " rad/s), dropped " << mm.dropped_frequencies_rad_s.size() << " (from "
             << mm.dropped_frequencies_rad_s(0) << " rad/s); tip error: static "
             << mm.static_error(0) << " m/(N m), peak bound " << mm.hinf_error_bound(0)
             << " m/(N m)";
        out.notes.push_back(note.str());
      }
      break;
    }
    case datasets::ModelKind::kStateSpace: {
      const model::LinearModel& s = f.state_space;
      if (s.inputs() != 1) {
        throw std::invalid_argument(where + ": the state-space model has " +
                                    std::to_string(s.inputs()) + " inputs (" + join(f.inputs) +
                                    "); a design needs one (torque_Nm or joint_ref_rad)");
      }
      if (s.is_continuous()) {
        out.model = s;
      } else {
        try {
          out.model = model::d2c(s, {model::DiscretizationMethod::kZoh});
        } catch (const std::exception& e) {
          throw std::invalid_argument(where +
                                      ": the discrete model (Ts = " + num_str(s.sample_period_s()) +
                                      " s) has no continuous ZOH equivalent: " + e.what());
        }
        out.model.state_names.clear();
        out.model.input_names = s.input_names;
        out.model.output_names = s.output_names;
        out.notes.push_back("discrete state space (Ts = " + num_str(s.sample_period_s()) +
                            " s) made continuous by the exact ZOH inverse");
      }
      break;
    }
    case datasets::ModelKind::kPolynomial: {
      ContinuousOptions co;
      co.method = f.continuous_method == "zoh" ? model::DiscretizationMethod::kZoh
                                               : model::DiscretizationMethod::kTustin;
      co.prewarp_rad_s = f.prewarp_rad_s;
      ContinuousModel c;
      try {
        c = to_continuous(f.polynomial, co);
      } catch (const std::exception& e) {
        throw std::invalid_argument(where + ": " + f.polynomial.structure() +
                                    " has no continuous " + f.continuous_method +
                                    " equivalent: " + e.what());
      }
      const Eigen::VectorXd num = model::poly_trim(c.tf.num, 0.0);
      const double gain = num(0) / c.tf.den(0);
      DesignConversionOptions oc = o;
      oc.nyquist_rad_s = M_PI / f.polynomial.sample_period_s;
      const CleanedTransferFunction clean =
          clean_transfer_function(c.zeros, c.poles, gain, c.discretization_artifact, oc);
      if (!(clean.tf.num.cwiseAbs().maxCoeff() > 0.0)) {
        throw std::invalid_argument(where + ": the model's transfer function is identically zero");
      }
      model::TransferFunction tf = clean.tf;
      tf.num /= tf.den(0);
      tf.den /= tf.den(0);
      // The companion form of a model with poles near 1e3 rad/s spans 18 decades: balanced, its
      // Markov parameters and zeros are computed to working precision.
      out.model = model::balance(model::LinearModel::from_transfer_function(tf));
      out.model.input_names = {out.input};
      out.model.output_names = {datasets::channel_of_column(f.outputs.front())};
      out.dropped_zeros = clean.dropped_zeros;
      out.dropped_poles = clean.dropped_poles;
      out.notes.push_back(f.polynomial.structure() + " -> continuous by " + c.method + ": " +
                          std::to_string(clean.kept_poles.size()) + " poles, " +
                          std::to_string(clean.kept_zeros.size()) + " zeros");
      int artifacts = 0;
      for (bool a : c.discretization_artifact) artifacts += a;
      if (clean.dropped_zeros.size() > 0) {
        out.notes.push_back(
            "dropped zero(s) " + roots_str(clean.dropped_zeros) + " (" + std::to_string(artifacts) +
            " Tustin image(s) of z = infinity; zeros beyond " + num_str(o.fast_zero_ratio) +
            " x the largest pole modulus or the Nyquist frequency " + num_str(oc.nyquist_rad_s) +
            " rad/s; zeros within " + num_str(o.cancellation_tolerance) +
            " x |pole| of a pole, with that pole), low-frequency gain kept");
      }
      if (clean.dropped_poles.size() > 0) {
        out.notes.push_back("dropped pole(s) " + roots_str(clean.dropped_poles) +
                            " cancelled by zeros (tolerance " + num_str(o.cancellation_tolerance) +
                            " relative)");
      }
      break;
    }
  }
  out.unstable_zeros = unstable_zeros_of(out.model);
  if (out.unstable_zeros.size() > 0) {
    out.notes.push_back("non-minimum-phase zero(s) kept: " + roots_str(out.unstable_zeros));
  }
  return out;
}

std::string model_output_for_column(const datasets::ModelFile& file, const std::string& column) {
  const bool has = !column.empty() && (file.kind == datasets::ModelKind::kPhysical ||
                                       std::find(file.outputs.begin(), file.outputs.end(),
                                                 column) != file.outputs.end());
  return has ? column : std::string();
}

SimulationModel simulation_model(const datasets::ModelFile& f, double ts, const std::string& output,
                                 const std::string& where) {
  if (!(ts > 0.0)) throw std::invalid_argument(where + ": simulation needs a sample period > 0");
  SimulationModel out;
  out.input = f.inputs.empty() ? std::string() : f.inputs.front();
  const auto output_index = [&]() -> int {
    if (output.empty()) return 0;
    for (std::size_t i = 0; i < f.outputs.size(); ++i) {
      if (f.outputs[i] == output) return static_cast<int>(i);
    }
    throw std::invalid_argument(where + ": the model has no output '" + output +
                                "' (outputs: " + join(f.outputs) + ")");
  };
  char period[64];
  std::snprintf(period, sizeof period, "%g ms", ts * 1e3);
  switch (f.kind) {
    case datasets::ModelKind::kPolynomial: {
      const int i = output_index();
      (void)i;
      const double mts = f.polynomial.sample_period_s;
      if (std::abs(mts - ts) > 1e-9 * ts) {
        throw std::invalid_argument(where + ": model sample period " + num_str(mts) +
                                    " s differs from the log's " + num_str(ts) +
                                    " s (identify a model at the log's rate, or resample the log)");
      }
      out.polynomial = true;
      out.poly = f.polynomial;
      out.output = f.outputs.front();
      out.description = f.polynomial.structure();
      break;
    }
    case datasets::ModelKind::kStateSpace: {
      const int i = output_index();
      const model::LinearModel one = f.state_space.select({i}, {0});
      out.output = f.outputs[static_cast<std::size_t>(i)];
      if (one.is_continuous()) {
        out.ss = model::c2d(one, ts, {model::DiscretizationMethod::kZoh});
        out.description =
            "state space (" + std::to_string(one.states()) + " states), ZOH at " + period;
      } else if (std::abs(one.sample_period_s() - ts) <= 1e-9 * ts) {
        out.ss = one;
        out.description = "state space (" + std::to_string(one.states()) + " states, discrete)";
      } else {
        out.ss = model::resample(one, ts);
        out.description =
            "state space (" + std::to_string(one.states()) + " states), resampled to " + period;
      }
      break;
    }
    case datasets::ModelKind::kPhysical: {
      out.output = output.empty() ? f.outputs.front() : output;
      model::OutputChannel ch;
      try {
        ch = model::parse_output_channel(datasets::channel_of_column(out.output));
      } catch (const std::invalid_argument&) {
        throw std::invalid_argument(where + ": a physical model has no output '" + out.output +
                                    "' (tip_m, joint_angle_rad, gauge1_per_m .. gauge3_per_m)");
      }
      const model::LinearModel c = model::FlexibleLinkModel(f.params, f.elements).state_space({ch});
      out.ss = model::c2d(c, ts, {model::DiscretizationMethod::kZoh});
      out.description = "physical model (" + std::to_string(f.elements) + " element" +
                        (f.elements == 1 ? "" : "s") + "), ZOH at " + period;
      break;
    }
  }
  return out;
}

}  // namespace flexid::ident
