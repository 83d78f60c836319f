// The plant's step with compliant, backlashed gears (tdbs/sim/actuated.py, ActuatedRK4):
// RK4 on z = (q̇, q, θ̇, θ) over ⌈h ω_max / 0.2⌉ sub-steps a step, the armature current exact
// per stage as in Plant::step_electrical, the gear's torque that of
// tdbs.model.transmission.spring_torque. Equations as cited in those modules.

#include <algorithm>
#include <cmath>

#include "kernel.hpp"

namespace tdbs {

namespace {

// tdbs.sim.actuated.SUBSTEP_RATE: the largest ω h of the springs in one RK4 sub-step
constexpr double SUBSTEP_RATE = 0.2;

// spring_torque: k (δ − clip(δ, −b/2, b/2)) + c δ̇ outside the dead zone [N·m]
double spring_torque(double delta, double ddelta, double k, double c, double half) {
  const double e = delta - std::min(std::max(delta, -half), half);
  return k * e + (e != 0.0 ? c * ddelta : 0.0);
}

}  // namespace

// ActuatedRK4.substeps: the springs' fastest rate, √(k (1/J_r + 1/J_l)) or c (1/J_r + 1/J_l),
// J_l = D_l(q)ᵢᵢ of the link without its rotor
int Plant::substeps(const VectorXd &q, double h) {
  MatrixXd D;
  arm.inertia(q, D);
  double oscillation = 0.0, damping = 0.0;
  for (size_t a = 0; a < s.compliant.size(); ++a) {
    const int j = s.compliant[a];
    const double inverse = 1.0 / s.Jr[a] + 1.0 / D(j, j);
    oscillation = std::max(oscillation, std::sqrt(s.k[a] * inverse));
    damping = std::max(damping, s.c[a] * inverse);
  }
  return std::max(1, int(std::ceil(h * std::max(oscillation, damping) / SUBSTEP_RATE)));
}

// ActuatedRK4._derivative: dz/dt at time t (the stage's), the rotor J_r θ̈ = τ_m − τ_s and
// the link D_l q̈ + … = τ with τ = τ_s at a compliant joint, τ_m at a rigid one
void Plant::compliant_derivative(const VectorXd &z, double t, const CRef &u, const VectorXd &i0,
                                 const VectorXd &factor, VectorXd &out) {
  const int nc = int(s.compliant.size());
  const VectorXd dq = z.head(n), q = z.segment(n, n);
  VectorXd omega = dq;
  for (int a = 0; a < nc; ++a) omega[s.compliant[a]] = z[2 * n + a];
  const VectorXd i = stage_current(u, omega, i0, factor);
  const VectorXd tau_m = s.Km_r.cwiseProduct(i) - s.Bm_r2.cwiseProduct(omega);
  VectorXd tau = tau_m;
  for (int a = 0; a < nc; ++a) {
    const int j = s.compliant[a];
    const double rdq = z[2 * n + a], rq = z[2 * n + nc + a];
    const double tau_s = spring_torque(rq - q[j], rdq - dq[j], s.k[a], s.c[a], s.half[a]);
    tau[j] = tau_s;
    out[2 * n + a] = (tau_m[j] - tau_s) / s.Jr[a];
    out[2 * n + nc + a] = rdq;
  }
  tau -= passive_torque(dq, t);
  VectorXd ddq(n);
  arm.forward_dynamics(q, dq, tau, ddq);
  out.head(n) = ddq;
  out.segment(n, n) = dq;
}

void Plant::step_compliant(Eigen::Ref<VectorXd> y, Eigen::Ref<VectorXd> rotor,
                           Eigen::Ref<VectorXd> current, const CRef &u, double t, double h,
                           int steps) {
  const int nc = int(s.compliant.size()), size = 2 * n + 2 * nc;
  VectorXd z(size), k1(size), k2(size), k3(size), k4(size), omega(n);
  z.head(2 * n) = y;
  z.tail(2 * nc) = rotor;
  for (int k = 0; k < steps; ++k) {
    const int count = substeps(z.segment(n, n), h);
    const double hs = h / count;
    if (hs != hs_) set_step(hs);
    for (int sub = 0; sub < count; ++sub) {
      const VectorXd i0 = current;
      compliant_derivative(z, t + 0.0, u, i0, first, k1);
      compliant_derivative(z + 0.5 * hs * k1, t + 0.5 * hs, u, i0, middle, k2);
      compliant_derivative(z + 0.5 * hs * k2, t + 0.5 * hs, u, i0, middle, k3);
      compliant_derivative(z + hs * k3, t + hs, u, i0, last, k4);
      z = z + (hs / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      omega = z.head(n);
      for (int a = 0; a < nc; ++a) omega[s.compliant[a]] = z[2 * n + a];
      current = stage_current(u, omega, i0, end);
      t = t + hs;
    }
    y = z.head(2 * n);
  }
  rotor = z.tail(2 * nc);
}

}  // namespace tdbs
