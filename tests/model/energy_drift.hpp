#pragma once
// The energy test both integrators share: without damping, friction or torque the simulated
// arm conserves E = T + V (seed eq. 2.3 with the quadratic terms, docs/simulator.md).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::test {

struct EnergyDrift {
  double worst_relative = 0.0;  ///< max_k |E_k - E_0| / E_0 over the run.
  double final_hub_angle_rad = 0.0;
};

/// The IST arm with a 20 g tip mass, released from the static shape under a tip load (2 cm tip
/// deflection) on a hub spinning at 3 rad/s, so the Coriolis and centrifugal terms act all the
/// time; 10,000 steps of o.sample_period_s with zero torque. o's damping and friction are
/// switched off here.
inline EnergyDrift energy_drift_of_a_spinning_release(model::SimulatorOptions o) {
  o.structural_damping = false;
  o.friction = false;
  model::PhysicalParams p = model::preset("ist");
  p.tip_mass_kg = 0.02;
  model::Simulator sim(p, o);
  const int n = sim.link().dofs(), ne = n - 1;
  const Eigen::MatrixXd kee = sim.link().stiffness().bottomRightCorner(ne, ne);
  Eigen::VectorXd w = kee.ldlt().solve(Eigen::VectorXd::Unit(ne, ne - 2));
  w *= 0.02 / w(ne - 2);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(n), qd = Eigen::VectorXd::Zero(n);
  q.tail(ne) = w;
  qd(0) = 3.0;
  sim.reset({q, qd, 0.0});
  const double e0 = sim.energy_j();
  EnergyDrift d;
  for (int k = 0; k < 10000; ++k) {
    sim.step(0.0);
    d.worst_relative = std::max(d.worst_relative, std::abs(sim.energy_j() - e0) / e0);
  }
  d.final_hub_angle_rad = sim.hub_angle_rad();
  return d;
}

}  // namespace flexid::test
