#include "flexid/control/designs.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "flexid/control/closed_loop.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/polynomial.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::control {
namespace {

using flexid::test::roots_near;

model::LinearModel ist_model() {
  using model::OutputChannel;
  return model::FlexibleLinkModel(model::preset("ist"), 1)
      .state_space({OutputChannel::kTip, OutputChannel::kHub, OutputChannel::kGauge1,
                    OutputChannel::kGauge2, OutputChannel::kGauge3});
}

// In-memory record for save/load round trips.
struct MemRecord {
  std::map<std::string, double> numbers;
  std::map<std::string, std::string> texts;
  std::map<std::string, Eigen::MatrixXd> matrices;
  std::map<std::string, std::shared_ptr<MemRecord>> children;
};
class MemWriter : public RecordWriter {
 public:
  explicit MemWriter(MemRecord& r) { stack_.push_back(&r); }
  void number(std::string_view k, double v) override {
    require_finite(k, v);
    stack_.back()->numbers[std::string(k)] = v;
  }
  void integer(std::string_view k, int v) override { stack_.back()->numbers[std::string(k)] = v; }
  void text(std::string_view k, const std::string& v) override {
    stack_.back()->texts[std::string(k)] = v;
  }
  void matrix(std::string_view k, const Eigen::MatrixXd& v) override {
    require_finite(k, v);
    stack_.back()->matrices[std::string(k)] = v;
  }
  void begin(std::string_view k) override {
    auto c = std::make_shared<MemRecord>();
    stack_.back()->children[std::string(k)] = c;
    stack_.push_back(c.get());
  }
  void end() override { stack_.pop_back(); }

 private:
  std::vector<MemRecord*> stack_;
};
class MemReader : public RecordReader {
 public:
  explicit MemReader(std::shared_ptr<MemRecord> r) : r_(std::move(r)) {}
  bool has(std::string_view k) const override {
    const std::string s(k);
    return r_->numbers.count(s) || r_->texts.count(s) || r_->matrices.count(s) ||
           r_->children.count(s);
  }
  double number(std::string_view k) const override { return r_->numbers.at(std::string(k)); }
  int integer(std::string_view k) const override { return static_cast<int>(number(k)); }
  std::string text(std::string_view k) const override { return r_->texts.at(std::string(k)); }
  Eigen::MatrixXd matrix(std::string_view k) const override {
    return r_->matrices.at(std::string(k));
  }
  std::unique_ptr<RecordReader> child(std::string_view k) const override {
    return std::make_unique<MemReader>(r_->children.at(std::string(k)));
  }
  std::string where(std::string_view k) const override { return "<memory>: " + std::string(k); }

 private:
  std::shared_ptr<MemRecord> r_;
};

TEST(JointLoop, PolePlacementWithCorrectRigidInertia) {
  const model::LinearModel g = ist_model();
  const double j = rigid_inertia_from_model(g);
  EXPECT_NEAR(j, model::preset("ist").rigid_inertia_kg_m2(), 1e-6 * j);
  const model::JointPdGains k = joint_pd_by_pole_placement(j, -50.0);
  EXPECT_NEAR(k.kp_n_m_per_rad, j * 2500.0, 1e-12);
  EXPECT_NEAR(k.kv_n_m_s_per_rad, 100.0 * j, 1e-12);
  // The rigid closed loop J s^2 + kv s + kp has the double pole at -50.
  const double disc = k.kv_n_m_s_per_rad * k.kv_n_m_s_per_rad - 4 * j * k.kp_n_m_per_rad;
  EXPECT_NEAR(disc, 0.0, 1e-12);
  // theta_r -> tip keeps the plant's zeros and is stable.
  const model::LinearModel cl = joint_closed_loop(g, k);
  for (int i = 0; i < cl.states(); ++i) EXPECT_LT(cl.poles()(i).real(), 0.0);
  EXPECT_TRUE(roots_near(cl.zeros(0, 0), g.zeros(0, 0), 1e-6));
  EXPECT_NEAR(cl.dc_gain(1, 0), 1.0, 1e-9);  // theta follows theta_r statically
}

TEST(JointLoop, RigidInertiaWithJointViscousFrictionAndDampingIsStillTheClosedForm) {
  // ist-rig: viscous joint friction moves one integrator to -b/J, and modal damping; the
  // low-frequency expansion tau/theta = b s + J s^2 + ... still gives J.
  using model::OutputChannel;
  const model::PhysicalParams p = model::preset("ist-rig");
  const model::LinearModel g =
      model::FlexibleLinkModel(p, 1).state_space({OutputChannel::kTip, OutputChannel::kHub});
  EXPECT_NEAR(rigid_inertia_from_model(g), p.rigid_inertia_kg_m2(), 1e-6 * p.rigid_inertia_kg_m2());
}

TEST(SpecialCoordinateBasis, ZeroDynamicsEigenvaluesAreTheTransmissionZeros) {
  const model::LinearModel g = ist_model().select({0}, {0});
  const SpecialCoordinateBasis s = special_coordinate_basis(g);
  EXPECT_EQ(s.relative_degree, 2);
  const Eigen::VectorXcd lz = Eigen::EigenSolver<Eigen::MatrixXd>(s.a_aa).eigenvalues();
  EXPECT_TRUE(roots_near(lz, g.zeros(), 1e-8));
  // Structure of seed eq. (A.28): T A T^-1 has the integrator chain, the zero dynamics driven
  // by y only, and T B = [0 ... 0 beta].
  const Eigen::MatrixXd at = s.t * g.a() * s.t.inverse();
  const Eigen::VectorXd bt = s.t * g.b();
  const int na = 4;
  EXPECT_LE((at.topLeftCorner(na, na) - s.a_aa).norm(), 1e-8 * at.norm());
  EXPECT_LE((at.block(0, na, na, 1) - s.l_ad).norm(), 1e-8 * at.norm());
  EXPECT_LE(at.block(0, na + 1, na, 1).norm(), 1e-8 * at.norm());
  EXPECT_NEAR(at(na, na + 1), 1.0, 1e-9);
  EXPECT_LE(bt.head(na + 1).norm(), 1e-9 * std::abs(s.beta));
  EXPECT_NEAR(bt(na + 1), s.beta, 1e-9 * std::abs(s.beta));
  Eigen::MatrixXd azd;
  Eigen::VectorXd bzd;
  sampled_zero_dynamics(s, 1e-3, azd, bzd);
  const Eigen::VectorXcd ld = Eigen::EigenSolver<Eigen::MatrixXd>(azd).eigenvalues();
  Eigen::VectorXcd expected =
      lz.array().unaryExpr([](std::complex<double> z) { return std::exp(z * 1e-3); });
  EXPECT_TRUE(roots_near(ld, expected, 1e-10));
}

TEST(SpecialCoordinateBasis, RandomSystemsOfEveryRelativeDegree) {
  std::mt19937 rng(9);
  std::normal_distribution<double> nd(0, 1);
  for (int trial = 0; trial < 12; ++trial) {
    const int n = 3 + trial % 5, r = 1 + trial % n;
    // Transfer function with n - r random real zeros.
    Eigen::VectorXcd zeros(n - r), poles(n);
    for (int i = 0; i < n - r; ++i) zeros(i) = nd(rng) * 2;
    for (int i = 0; i < n; ++i) poles(i) = -std::abs(nd(rng)) - 0.1 * i;
    model::TransferFunction tf{model::poly_from_roots(zeros), model::poly_from_roots(poles)};
    model::LinearModel g = model::LinearModel::from_transfer_function(tf);
    // Random similarity so the structure is hidden.
    Eigen::MatrixXd t(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) t(i, j) = nd(rng) + (i == j ? 3 : 0);
    g = model::LinearModel(t * g.a() * t.inverse(), t * g.b(), g.c() * t.inverse(), g.d());
    const SpecialCoordinateBasis s = special_coordinate_basis(g);
    EXPECT_EQ(s.relative_degree, r);
    if (n - r > 0) {
      const Eigen::VectorXcd lz = Eigen::EigenSolver<Eigen::MatrixXd>(s.a_aa).eigenvalues();
      EXPECT_TRUE(roots_near(lz, zeros, 1e-8, 1e-8)) << trial;
    }
  }
}

TEST(Inversion, PdClosedLoopOnNonlinearSimulatorReachesTarget) {
  InversionDesignOptions o;
  o.task.tf_s = 2.7;
  o.task.yf = -0.35;
  const InversionDesign d = design_inversion(ist_model(), o);
  model::SimulatorOptions so;
  so.sample_period_s = 1e-3;
  model::Simulator sim(model::preset("ist"), so);
  ClosedLoopOptions co;
  co.duration_s = 5.0;
  co.motion_end_s = 2.7;
  const ClosedLoopReport r = run_closed_loop(*d.controller, sim, co);
  // Seed sec. 3.3.1: stationary error 2.5e-7 m, residual vibration ~2e-7 m (quadratic model).
  std::cout << "inversion+PD (Kp=4, Kv=0.03) on the nonlinear IST model: stationary error "
            << r.stationary_error_m << " m, residual vibration " << r.residual_vibration_m
            << " m, max tracking error " << r.peak_error_m << " m, peak torque "
            << r.peak_torque_n_m << " N m\n";
  EXPECT_LT(r.stationary_error_m, 1e-6);
  EXPECT_LT(r.residual_vibration_m, 1e-6);
  EXPECT_LT(r.peak_error_m, 5e-3);
}

TEST(Inversion, JointInputVariantOnNonlinearSimulator) {
  InversionDesignOptions o;
  o.task.tf_s = 2.7;
  o.task.yf = -0.35;
  o.joint_input = true;
  const InversionDesign d = design_inversion(ist_model(), o);
  model::SimulatorOptions so;
  model::Simulator sim(model::preset("ist-rig"), so);
  ClosedLoopOptions co;
  co.duration_s = 5.0;
  co.motion_end_s = 2.7;
  const ClosedLoopReport r = run_closed_loop(*d.controller, sim, co);
  std::cout << "inversion, joint-angle input (pole -50) on the nonlinear IST rig model: stationary "
            << r.stationary_error_m << " m, vibration " << r.residual_vibration_m << " m\n";
  EXPECT_LT(r.stationary_error_m, 2e-3);
}

TEST(Inversion, SaveLoadRoundTripGivesTheSameCommands) {
  InversionDesignOptions o;
  o.task.tf_s = 1.5;
  o.task.yf = 0.2;
  const InversionDesign d = design_inversion(ist_model(), o);
  auto rec = std::make_shared<MemRecord>();
  MemWriter w(*rec);
  d.controller->save(w);
  const auto loaded = load_controller(MemReader(rec));
  auto w1 = d.controller->make_workspace(), w2 = loaded->make_workspace();
  Measurement m;
  d.controller->reset(m, *w1);
  loaded->reset(m, *w2);
  for (int k = 0; k < 1000; ++k) {
    m.time_s = k * 1e-3;
    m.joint_angle_rad = 0.1 * std::sin(k * 1e-2);
    EXPECT_EQ(d.controller->update(m, *w1), loaded->update(m, *w2));
  }
}

TEST(PathFollowingImc, ConvergesOnLinearModelWithBoundedStates) {
  ImcDesignOptions o;
  o.path.kind = PathKind::kSmoothStep;
  o.path.yf = M_PI / 8;
  o.path.wd = 7;
  o.path.speed = 1.0;
  const model::LinearModel g = ist_model();
  const ImcDesign d = design_pf_imc(g, o);
  EXPECT_LE(d.care_residual, 1e-9);
  EXPECT_LE(d.max_regulator_residual, 1e-9);
  model::SimulatorOptions so;
  so.nonlinear = false;
  model::Simulator sim(model::preset("ist"), so);
  ClosedLoopOptions co;
  co.duration_s = 6.0;
  const ClosedLoopReport r = run_closed_loop(*d.controller, sim, co);
  std::cout << "pf-imc (4.21, wd = 7) linear: L2 error " << r.l2_error << ", stationary "
            << r.stationary_error_m << " m, final gamma " << r.final_gamma << "\n";
  EXPECT_LT(r.stationary_error_m, 1e-3);
  EXPECT_NEAR(r.final_gamma, 6.0, 0.5);
}

// The desired path variable the rig logs (ctrl_gamma_ref_1) is the leader gamma_d of the timing
// law: on a smooth-step path its speed is the constant `speed`, so after k periods it is
// k T speed, whatever gamma itself does.
TEST(PathFollowingImc, DesiredPathVariableIsTheLeadersTimingLaw) {
  ImcDesignOptions o;
  o.path.kind = PathKind::kSmoothStep;
  o.path.yf = M_PI / 8;
  o.path.wd = 7;
  o.path.speed = 0.8;
  const ImcDesign d = design_pf_imc(ist_model(), o);
  auto ws = d.controller->make_workspace();
  Measurement m;
  d.controller->reset(m, *ws);
  EXPECT_EQ(ws->gamma_ref_1, 0.0);
  for (int k = 1; k <= 1500; ++k) {
    m.time_s = k * 1e-3;
    m.joint_angle_rad = 0.01 * k * 1e-3;  // gamma follows its own dynamics, gamma_d does not
    d.controller->update(m, *ws);
  }
  EXPECT_NEAR(ws->gamma_ref_1, 1500 * 1e-3 * 0.8, 1e-9);
  EXPECT_NE(ws->gamma_1, ws->gamma_ref_1);
}

TEST(PathFollowingImc, ArcOnNonlinearModelRecoversFromTorqueSteps) {
  ImcDesignOptions o;
  o.path.kind = PathKind::kArc;
  o.path.yf = 0.575 * M_PI / 2;
  const ImcDesign d = design_pf_imc(ist_model(), o);
  model::Simulator sim(model::preset("ist"), {});
  ClosedLoopOptions co;
  co.duration_s = 15.0;
  co.motion_end_s = 12.0;
  co.disturbance_torque = [](double t) { return (t > 4 && t < 6) ? 1.0 : 0.0; };
  const ClosedLoopReport r = run_closed_loop(*d.controller, sim, co);
  std::cout << "pf-imc arc (a1 = a2 = ms = 0.1) nonlinear, 1 N m step at 4-6 s: max error "
            << r.peak_error_m << " m, stationary " << r.stationary_error_m << " m, final gamma "
            << r.final_gamma << "\n";
  EXPECT_LT(r.stationary_error_m, 5e-3);
}

TEST(Designs, RejectModelWithoutMeasuredOutputs) {
  const model::LinearModel tip_only =
      model::FlexibleLinkModel(model::preset("ist"), 1).state_space();
  model::LinearModel unnamed(tip_only.a(), tip_only.b(), tip_only.c(), tip_only.d());
  EXPECT_THROW(design_pf_imc(unnamed, {}), std::domain_error);
  InversionDesignOptions o;
  o.task.tf_s = 2;
  o.task.yf = 0.1;
  EXPECT_THROW(design_inversion(unnamed, o), std::domain_error);
}

TEST(Designs, NonFiniteValuesAreNeverWritten) {
  MemRecord rec;
  MemWriter w(rec);
  EXPECT_THROW(w.number("x", NAN), std::domain_error);
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(2, 2);
  m(1, 0) = INFINITY;
  EXPECT_THROW(w.matrix("m", m), std::domain_error);
}

}  // namespace
}  // namespace flexid::control
