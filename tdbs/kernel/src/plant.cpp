// The plant's RK4 step (tdbs/sim/rk4.py), Eigen only: q̈ comes from the Arm (dynamics.cpp).
// Equations are cited as in the Python module.

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

Plant::Plant(const ArmDescription &arm_description, const PlantSettings &settings)
    : arm(arm_description), s(settings), n(arm.n) {
  if (!s.Fs.any()) s.friction = 0;
  disturbed = s.Td_amplitude.any();
}

// q̈ = ABA(q, q̇, K u − h_p(q̇, t)) at the stage time t + δ (Plant's right-hand side)
void Plant::derivative(const VectorXd &q, const VectorXd &dq, const VectorXd &Ku, double t,
                       double delta, VectorXd &ddq) {
  VectorXd tau = Ku - s.damping.cwiseProduct(dq) - s.Td_constant;
  if (s.friction == 1) tau -= s.Fs.cwiseProduct((dq.array() / s.vs).tanh().matrix());
  else if (s.friction == 2)
    tau -= s.Fs.cwiseProduct(dq.unaryExpr([](double v) { return double((v > 0) - (v < 0)); }));
  else if (s.friction == 3) tau -= s.Fs;
  if (disturbed)  // ω t + (ω δ + φ), as the Python plant evaluates it
    tau -= s.Td_amplitude.cwiseProduct(
        (s.Td_omega * t + (s.Td_omega * delta + s.Td_phase)).array().sin().matrix());
  arm.forward_dynamics(q, dq, tau, ddq);
}

// Plant.step: `steps` classical RK4 steps of h with the voltages u held; y = (q̇, q) in place.
void Plant::step(Eigen::Ref<VectorXd> y, const CRef &u, double t, double h, int steps) {
  const VectorXd Ku = s.K.cwiseProduct(u);
  VectorXd k1a(n), k2a(n), k3a(n), k4a(n);
  VectorXd dq(n), q(n);
  for (int i = 0; i < steps; ++i) {
    const VectorXd dq0 = y.head(n), q0 = y.tail(n);
    derivative(q0, dq0, Ku, t, 0.0, k1a);
    const VectorXd k1v = dq0;
    dq = dq0 + 0.5 * h * k1a;
    q = q0 + 0.5 * h * k1v;
    derivative(q, dq, Ku, t, 0.5 * h, k2a);
    const VectorXd k2v = dq;
    dq = dq0 + 0.5 * h * k2a;
    q = q0 + 0.5 * h * k2v;
    derivative(q, dq, Ku, t, 0.5 * h, k3a);
    const VectorXd k3v = dq;
    dq = dq0 + h * k3a;
    q = q0 + h * k3v;
    derivative(q, dq, Ku, t, h, k4a);
    const VectorXd k4v = dq;
    const double w1 = h / 6.0, w2 = 2.0 * (h / 6.0);
    y.head(n) += w1 * k1a + w2 * k2a + w2 * k3a + w1 * k4a;
    y.tail(n) += w1 * k1v + w2 * k2v + w2 * k3v + w1 * k4v;
    t = t + h;
  }
}

}  // namespace tdbs
