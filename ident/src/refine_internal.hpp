#pragma once
// Internals shared by the refine_*.cpp sources (not installed): free parameters and prepared logs.
#include <Eigen/Dense>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/refine.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::ident::detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// --- Free parameters (refine_parameters.cpp) ---------------------------------------------------

enum class Kind {
  kFlexuralRigidity,
  kMassPerLength,
  kHubInertia,
  kZeta,
  kViscous,
  kCoulomb,
  kStatic,
  kTipMass,
  kTorqueGain,
  kGaugeGain,
  kGaugeOffset,
};

// One free parameter: its physical value is start * exp(z) (log scale, strictly positive
// parameters) or start + typical * z (linear scale, parameters that may be 0 or negative).
// Either way z is dimensionless and a unit change of z is a relative change of order one, so
// the scaled information matrix is well conditioned when the data determine the parameters.
struct Spec {
  std::string name, unit;
  Kind kind;
  int index = 0;  // zeta / gauge index
  bool log_scale = true;
  double start = 0.0, typical = 1.0;
  double lower = -kInf, upper = kInf;  // physical
  double z_lower = -kInf, z_upper = kInf;

  double value(double z) const { return log_scale ? start * std::exp(z) : start + typical * z; }
  double derivative(double z) const { return log_scale ? value(z) : typical; }
  double to_z(double v) const {
    if (log_scale) return v <= 0.0 ? -kInf : std::log(v / start);
    return (v - start) / typical;
  }
};

int gauge_number(const std::string& name, const std::string& suffix);
std::vector<double> with_default(std::vector<double> v, std::size_t n, double fill);
Spec make_spec(const std::string& raw, const model::PhysicalParams& p, const RefineOptions& o,
               int gauges, int modes);
void apply(const std::vector<Spec>& specs, const Eigen::Ref<const Eigen::VectorXd>& z,
           model::PhysicalParams& p, RefineCalibration& c);

// --- Logs (refine_experiment.cpp) ---------------------------------------------------------------

double metadata_number(const datasets::Dataset& d, const std::string& key, double fallback);

struct PreparedLog {
  std::string name;
  int n = 0;
  double ts = 0.0;
  bool pd = false;
  Eigen::VectorXd input;    // applied torque [N m] or joint reference [rad]
  model::JointPdLoop loop;  // the PD joint loop of a joint-pd log (model/joint_loop.hpp)
  double half_count = 0.0;
  bool exact_encoder = false;
  double theta0 = 0.0;
  std::vector<int> gauge;  // per channel: -1 encoder, else gauge index
  std::vector<std::string> channels;
  Eigen::MatrixXd measured;  // n x channels
  Eigen::VectorXd weight;    // per channel, 1 / noise std
  Eigen::VectorXd signal_std;
  int offset = 0;  // first residual
};

PreparedLog prepare(const RefineLog& in, const model::PhysicalParams& p, int index);
void simulate_prepared(const model::PhysicalParams& p_in, const RefineCalibration& cal,
                       const PreparedLog& L, const model::SimulatorOptions& so_in,
                       Eigen::MatrixXd& out);

}  // namespace flexid::ident::detail
