// Frequency-domain identification and uncertainty for Python (docs/python.md): the FRF of
// `flexid frf`, the modal fit of `frf --modes`, tfest of `identify tfest`, and the first-order
// Bode band and root confidence of ident/uncertainty.hpp. Arrays in, the libraries' results out.
#include <pybind11/complex.h>

#include <stdexcept>
#include <tuple>
#include <vector>

#include "bindings.hpp"
#include "flexid/ident/frf.hpp"
#include "flexid/ident/modal.hpp"
#include "flexid/ident/tfest.hpp"
#include "flexid/ident/uncertainty.hpp"

namespace flexid::python {
namespace {

ident::FrfMethod frf_method(const std::string& m) {
  if (m == "welch") return ident::FrfMethod::kWelch;
  if (m == "lpm") return ident::FrfMethod::kLocalPolynomial;
  if (m == "lrm") return ident::FrfMethod::kLocalRational;
  throw std::invalid_argument("frf: method must be welch, lpm or lrm, got '" + m + "'");
}

ident::FrfEstimate frf(const Eigen::VectorXd& u, const Eigen::MatrixXd& y, double ts,
                       const std::optional<Eigen::VectorXd>& reference, const std::string& method,
                       int segment_length, double overlap, const std::string& window,
                       const std::string& estimator, int period_samples, int skip_periods,
                       int lpm_degree) {
  ident::FrfOptions o;
  o.method = frf_method(method);
  o.segment_length = segment_length;
  o.overlap = overlap;
  o.window = window;
  if (estimator != "h1" && estimator != "h2") {
    throw std::invalid_argument("frf: estimator must be h1 or h2, got '" + estimator + "'");
  }
  o.estimator = estimator == "h2" ? ident::FrfEstimator::kH2 : ident::FrfEstimator::kH1;
  o.period_samples = period_samples;
  o.skip_periods = skip_periods;
  o.lpm_degree = lpm_degree;
  return ident::estimate_frf(u, y, ts, o, reference ? &*reference : nullptr);
}

ident::FrequencyData frf_data(const Eigen::VectorXd& f, const Eigen::MatrixXcd& g,
                              const Eigen::MatrixXd& sd, const Eigen::MatrixXd& coh, double ts,
                              double min_coherence, double min_hz, double max_hz) {
  ident::FrfEstimate e;
  e.frequency_hz = f;
  e.response = g;
  e.std_dev = sd;
  e.coherence = coh;
  return ident::frequency_data(e, ts, min_coherence, min_hz, max_hz);
}

}  // namespace

void bind_frequency(py::module_& m) {
  py::class_<ident::FrfEstimate>(m, "_FrfEstimate")
      .def_readonly("frequency_hz", &ident::FrfEstimate::frequency_hz)
      .def_readonly("response", &ident::FrfEstimate::response)
      .def_readonly("coherence", &ident::FrfEstimate::coherence)
      .def_readonly("std_dev", &ident::FrfEstimate::std_dev)
      .def_readonly("averages", &ident::FrfEstimate::averages)
      .def_readonly("segment_length", &ident::FrfEstimate::segment_length)
      .def_readonly("method", &ident::FrfEstimate::method)
      .def_readonly("unexcited_odd_rms", &ident::FrfEstimate::unexcited_odd_rms)
      .def_readonly("unexcited_even_rms", &ident::FrfEstimate::unexcited_even_rms)
      .def_readonly("noise_rms", &ident::FrfEstimate::noise_rms)
      .def_readonly("warnings", &ident::FrfEstimate::warnings);
  // A log: its columns, its sample period, and the reference chosen as flexid frf chooses it
  // ("auto": datasets::closed_loop_instrument). Returns the estimate and the reference used.
  m.def(
      "_frf_log",
      [](const std::string& log, const std::string& input, std::vector<std::string> outputs,
         const std::string& reference, const std::string& method, int segment_length,
         double overlap, const std::string& window, const std::string& estimator,
         int period_samples, int skip_periods, int lpm_degree,
         const datasets::LogImportOptions& format) {
        const datasets::Dataset data = load_dataset(log, format);
        const Eigen::VectorXd u = column_of(data, input, log);
        if (outputs.empty()) outputs = {datasets::default_output_column(data)};
        Eigen::MatrixXd y(u.size(), static_cast<Eigen::Index>(outputs.size()));
        for (std::size_t j = 0; j < outputs.size(); ++j) {
          y.col(static_cast<Eigen::Index>(j)) = column_of(data, outputs[j], log);
        }
        const std::string r =
            reference == "auto" ? datasets::closed_loop_instrument(data, input) : reference;
        std::optional<Eigen::VectorXd> ref;
        if (r != "none") ref = column_of(data, r, log);
        return std::make_tuple(
            frf(u, y, data.sample_period_s(), ref, method, segment_length, overlap, window,
                estimator, period_samples, skip_periods, lpm_degree),
            r, outputs, data.sample_period_s());
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("log"), py::arg("input"),
      py::arg("outputs"), py::arg("reference"), py::arg("method"), py::arg("segment_length"),
      py::arg("overlap"), py::arg("window"), py::arg("estimator"), py::arg("period_samples"),
      py::arg("skip_periods"), py::arg("lpm_degree"), py::arg("format"));
  m.def("_frf", &frf, py::call_guard<py::gil_scoped_release>(), py::arg("u"), py::arg("y"),
        py::arg("ts"), py::arg("reference"), py::arg("method"), py::arg("segment_length"),
        py::arg("overlap"), py::arg("window"), py::arg("estimator"), py::arg("period_samples"),
        py::arg("skip_periods"), py::arg("lpm_degree"));

  py::class_<ident::Mode>(m, "_Mode")
      .def_readonly("frequency_hz", &ident::Mode::frequency_hz)
      .def_readonly("damping_ratio", &ident::Mode::damping_ratio)
      .def_readonly("frequency_spread_hz", &ident::Mode::frequency_spread_hz)
      .def_readonly("damping_spread", &ident::Mode::damping_spread)
      .def_readonly("stable_orders", &ident::Mode::stable_orders)
      .def_readonly("residues", &ident::Mode::residues)
      .def_readonly("shape", &ident::Mode::shape)
      .def_readonly("complexity", &ident::Mode::complexity);
  py::class_<ident::ModalFit>(m, "_ModalFit")
      .def_readonly("modes", &ident::ModalFit::modes)
      .def_readonly("orders", &ident::ModalFit::orders)
      .def_readonly("warnings", &ident::ModalFit::warnings);
  m.def(
      "_modes_from_frf",
      [](const Eigen::VectorXd& f, const Eigen::MatrixXcd& g, const Eigen::MatrixXd& sd,
         const Eigen::MatrixXd& coh, double ts, double min_coherence, double min_hz, double max_hz,
         int modes, int max_order) {
        ident::ModalOptions o;
        o.modes = modes;
        o.max_order = max_order;
        return ident::fit_modes(frf_data(f, g, sd, coh, ts, min_coherence, min_hz, max_hz), o);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("frequency_hz"), py::arg("response"),
      py::arg("std_dev"), py::arg("coherence"), py::arg("ts"), py::arg("min_coherence"),
      py::arg("min_hz"), py::arg("max_hz"), py::arg("modes"), py::arg("max_order"));
  m.def(
      "_modes_from_record",
      [](const Eigen::VectorXd& u, const Eigen::MatrixXd& y, double ts, double min_hz,
         double max_hz, int modes, int max_order) {
        ident::ModalOptions o;
        o.modes = modes;
        o.max_order = max_order;
        return ident::fit_modes(ident::record_spectra(u, y, ts, min_hz, max_hz), o);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("u"), py::arg("y"), py::arg("ts"),
      py::arg("min_hz"), py::arg("max_hz"), py::arg("modes"), py::arg("max_order"));

  py::class_<ident::TfestFit>(m, "_TfestFit")
      .def_readonly("poles", &ident::TfestFit::poles)
      .def_readonly("zeros", &ident::TfestFit::zeros)
      .def_readonly("frequency_hz", &ident::TfestFit::frequency_hz)
      .def_readonly("damping_ratio", &ident::TfestFit::damping_ratio)
      .def_readonly("frequency_std_hz", &ident::TfestFit::frequency_std_hz)
      .def_readonly("damping_std", &ident::TfestFit::damping_std)
      .def_readonly("fit_percent", &ident::TfestFit::fit_percent)
      .def_readonly("start", &ident::TfestFit::start)
      .def_readonly("warnings", &ident::TfestFit::warnings)
      .def_property_readonly("num", [](const ident::TfestFit& f) { return f.tf.num; })
      .def_property_readonly("den", [](const ident::TfestFit& f) { return f.tf.den; });
  m.def(
      "_tfest",
      [](const Eigen::VectorXd& f, const Eigen::MatrixXcd& g, const Eigen::MatrixXd& sd,
         const Eigen::MatrixXd& coh, double ts, double min_coherence, double min_hz, double max_hz,
         int poles, int zeros, int integrators, int output, const std::string& input_name,
         const std::string& output_name) {
        ident::TfestOptions o;
        o.poles = poles;
        o.zeros = zeros;
        o.integrators = integrators;
        o.output = output;
        const ident::TfestFit fit =
            ident::fit_tfest(frf_data(f, g, sd, coh, ts, min_coherence, min_hz, max_hz), o);
        return std::make_pair(fit, ident::tfest_model_file(fit, input_name, output_name));
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("frequency_hz"), py::arg("response"),
      py::arg("std_dev"), py::arg("coherence"), py::arg("ts"), py::arg("min_coherence"),
      py::arg("min_hz"), py::arg("max_hz"), py::arg("poles"), py::arg("zeros"),
      py::arg("integrators"), py::arg("output"), py::arg("input_name"), py::arg("output_name"));

  py::class_<ident::ResponseBand>(m, "_ResponseBand")
      .def_readonly("frequency_hz", &ident::ResponseBand::frequency_hz)
      .def_readonly("response", &ident::ResponseBand::response)
      .def_readonly("magnitude_db", &ident::ResponseBand::magnitude_db)
      .def_readonly("phase_deg", &ident::ResponseBand::phase_deg)
      .def_readonly("magnitude_db_std", &ident::ResponseBand::magnitude_db_std)
      .def_readonly("phase_deg_std", &ident::ResponseBand::phase_deg_std);
  m.def(
      "_response_band",
      [](const datasets::ModelFile& file, const Eigen::VectorXd& f, const std::string& where) {
        if (file.kind != datasets::ModelKind::kPolynomial) {
          throw std::invalid_argument(where +
                                      ": the band needs a polynomial model (identify "
                                      "arx|armax|oe) with its parameter covariance");
        }
        return ident::response_band(file.polynomial,
                                    ident::parameter_covariance(file.estimate, where), f);
      },
      py::arg("model"), py::arg("frequency_hz"), py::arg("where"));
  py::class_<ident::RootConfidence>(m, "_RootConfidence")
      .def_readonly("value", &ident::RootConfidence::value)
      .def_readonly("covariance", &ident::RootConfidence::covariance)
      .def_readonly("modulus_std", &ident::RootConfidence::modulus_std)
      .def_readonly("angle_std", &ident::RootConfidence::angle_std);
  m.def(
      "_pole_zero_confidence",
      [](const datasets::ModelFile& file, const std::string& plane, const std::string& where) {
        if (file.kind != datasets::ModelKind::kPolynomial) {
          throw std::invalid_argument(where +
                                      ": root confidence needs a polynomial model "
                                      "(identify arx|armax|oe) with its covariance");
        }
        if (plane != "z" && plane != "s") {
          throw std::invalid_argument("plane must be 's' or 'z', got '" + plane + "'");
        }
        ident::PoleZeroConfidence pz = ident::pole_zero_confidence(
            file.polynomial, ident::parameter_covariance(file.estimate, where));
        if (plane == "s") {
          pz = ident::to_s_plane(
              pz,
              file.continuous_method == "zoh" ? ident::SPlaneMap::kZoh : ident::SPlaneMap::kTustin,
              file.prewarp_rad_s);
        }
        return std::make_pair(pz.poles, pz.zeros);
      },
      py::arg("model"), py::arg("plane"), py::arg("where"));
}

}  // namespace flexid::python
