#pragma once
// Helpers shared by the controller implementations in control/src (not installed): output lookup,
// Bernstein and zero-dynamics pieces, model records, the observer at run time, and the loaders
// behind load_controller.
#include <Eigen/Dense>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "flexid/control/controller.hpp"
#include "flexid/control/observer.hpp"
#include "flexid/control/special_coordinates.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::control::detail {

int require_output(const model::LinearModel& m, const std::string& name, const char* why);

/// Polynomials of degree p - 1 on tau in [0, 1] in the Bernstein basis (bernstein.cpp):
/// the monomial coefficients of the control points, c = T b (p x p, lower triangular), and the
/// j-th derivative of the polynomial with control points b, as control points of the same degree.
Eigen::MatrixXd bernstein_to_monomial(int p);
Eigen::VectorXd bernstein_derivative(const Eigen::VectorXd& b, int j);
/// The Bernstein basis of degree out.size() - 1 at tau: C(d, i) tau^i (1 - tau)^(d - i), O(d)
/// (binom: the d + 1 binomial coefficients C(d, i)).
void bernstein_basis(const Eigen::Ref<const Eigen::VectorXd>& binom, double tau,
                     Eigen::Ref<Eigen::VectorXd> out);
/// bernstein_basis at consecutive samples: column c at tau = (first + c) ts / tf (the same
/// values, bit for bit), four columns at a time.
void bernstein_basis_columns(const Eigen::Ref<const Eigen::VectorXd>& binom, Eigen::Index first,
                             double ts, double tf, Eigen::Ref<Eigen::MatrixXd> out);
/// values(c) = the polynomial with Bernstein control points w (empty: 0) at
/// tau = (first + c) ts / tf, each value w . basis as one sample at a time gives it.
void bernstein_values(const Eigen::VectorXd& w, Eigen::Index first, double ts, double tf,
                      Eigen::Ref<Eigen::VectorXd> values);
/// values(c) = poly_asc(coefficients, (first + c) ts / tf), four samples at a time.
void monomial_values(const Eigen::VectorXd& coefficients, Eigen::Index first, double ts, double tf,
                     Eigen::Ref<Eigen::VectorXd> values);
Eigen::VectorXd binomial_row(int degree);

/// Particular solution of the zero dynamics x_a' = A x_a + L y for a polynomial y(tau) with
/// Bernstein control points b: x_p = sum_j m_j y^(j), m_j = -(tf A)^-(j+1) tf L the columns of
/// m, summed on control points (bernstein_derivative: on monomials the derivatives' factorials
/// cancel); returns x_p's control points (rows: states; seed App. A).
Eigen::MatrixXd zero_dynamics_particular(const Eigen::Ref<const Eigen::MatrixXd>& m,
                                         const Eigen::Ref<const Eigen::VectorXd>& b);

/// |D(output, input)| <= 1e-14 max(1, |c| |b|): a feedthrough of rounding size (a Tustin/d2c
/// round trip leaves ~1e-20), which taken literally puts a zero near infinity.
bool has_rounding_feedthrough(const model::LinearModel& g, int output, int input);
/// g with that D entry set to exactly 0 (names and exact_structure kept).
model::LinearModel without_feedthrough(const model::LinearModel& g, int output, int input);
void write_model(RecordWriter& out, const model::LinearModel& m);
model::LinearModel read_model(const RecordReader& in);

struct ObserverRuntime {
  ObserverDesign d;
  bool enabled = false;
  void save(RecordWriter& out) const;
  void load(const RecordReader& in);
};

struct ObserverState {
  Eigen::VectorXd x_pred, x, meas, innov;
  void size(const ObserverDesign& d);
};

/// x_{k|k} from the measurement (or the state given in the measurement).
const Eigen::VectorXd& observer_correct(const ObserverDesign& d, ObserverState& s,
                                        const Measurement& m);
void observer_predict(const ObserverDesign& d, ObserverState& s, double u);
/// Initial state: least-squares fit of the measurement at rest.
void observer_reset(const ObserverDesign& d, ObserverState& s, const Measurement& m);

/// Stable / unstable split of the zero dynamics (special_coordinates.cpp): x_a = V_s c_s + V_u c_u,
/// c = W^-1 x_a. A zero counts as unstable when Re z >= -tol max(1, |z|) and, with up_to_rad_s,
/// only while its real part is at most that (the leader's split of pf-normal).
struct ZeroDynamicsSplit {
  Eigen::MatrixXd vs, vu, ts, tu, winv;  // ts, tu: c_s' = T_s c_s, c_u' = T_u c_u
  int ns = 0, nu = 0;
};
ZeroDynamicsSplit split_zero_dynamics(const Eigen::MatrixXd& a_aa, double tol = 1e-8,
                                      double up_to_rad_s = INFINITY);

/// Loaders behind load_controller (controller_file.cpp), one per controller type.
std::unique_ptr<Controller> load_inversion_controller(const RecordReader& in);    // designs.cpp
std::unique_ptr<Controller> load_imc_controller(const RecordReader& in);          // pf_imc.cpp
std::unique_ptr<Controller> load_normal_form_controller(const RecordReader& in);  // normal_form.cpp

}  // namespace flexid::control::detail
