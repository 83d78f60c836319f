// The plant's RK4 step (tdbs/sim/rk4.py) and, with the armature current as a state, the
// step of tdbs/sim/actuated.py for rigid joints; Eigen only: q̈ comes from the Arm
// (dynamics.cpp). Equations are cited as in the Python modules.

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


// ActuatedRK4.set_step: the mean of e^{−at} over each stage's interval of a step hs and
// e^{−a hs} for its end (a = R/L; 0 where L = 0)
void Plant::set_step(double hs) {
  auto mean = [&](double alpha, double beta) {
    VectorXd f(n);
    for (int j = 0; j < n; ++j) {
      const double a = s.rate[j], x = a * (beta - alpha);
      f[j] = a > 0 ? (x > 0 ? std::exp(-a * alpha) * -std::expm1(-x) / x : 1.0) : 0.0;
    }
    return f;
  };
  first = mean(0.0, hs / 6);
  middle = mean(hs / 6, 5 * hs / 6);
  last = mean(5 * hs / 6, hs);
  end = VectorXd::Zero(n);
  for (int j = 0; j < n; ++j)
    if (s.rate[j] > 0) end[j] = std::exp(-s.rate[j] * hs);
  hs_ = hs;
}

// ActuatedRK4.stage_current: i_∞ + (i₀ − i_∞)·factor, i_∞ = (u − K_b ω / r)/R, within ±i_max
VectorXd Plant::stage_current(const CRef &u, const VectorXd &omega, const VectorXd &i0,
                              const VectorXd &factor) const {
  VectorXd i = (u - s.Kb_r.cwiseProduct(omega)).cwiseQuotient(s.R);
  i += (i0 - i).cwiseProduct(factor);
  if (s.current_limited) i = i.cwiseMax(-s.i_max).cwiseMin(s.i_max);
  return i;
}

// ActuatedRK4._derivative of a rigid arm: q̈ = ABA(q, q̇, τ_m − F_d q̇ − F_s(q̇) − T_d(t)),
// τ_m = ηK_m/r i − ηB_m/r² q̇
void Plant::electrical_derivative(const VectorXd &q, const VectorXd &dq, const CRef &u,
                                  const VectorXd &i0, double t, const VectorXd &factor,
                                  VectorXd &ddq) {
  const VectorXd i = stage_current(u, dq, i0, factor);
  const VectorXd tau = (s.Km_r.cwiseProduct(i) - s.Bm_r2.cwiseProduct(dq)) - passive_torque(dq, t);
  arm.forward_dynamics(q, dq, tau, ddq);
}

// F_d q̇ + F_s(q̇) + T_d(t), in the order ActuatedRK4._derivative sums them
VectorXd Plant::passive_torque(const VectorXd &dq, double t) const {
  VectorXd friction = VectorXd::Zero(n);
  if (s.friction == 1) friction = s.Fs.cwiseProduct((dq.array() / s.vs).tanh().matrix());
  else if (s.friction == 2)
    friction = s.Fs.cwiseProduct(dq.unaryExpr([](double v) { return double((v > 0) - (v < 0)); }));
  else if (s.friction == 3) friction = s.Fs;
  VectorXd passive = s.Fd.cwiseProduct(dq) + friction;
  if (s.Td_constant.any() || disturbed)
    passive += s.Td_constant +
               s.Td_amplitude.cwiseProduct((s.Td_omega * t + s.Td_phase).array().sin().matrix());
  return passive;
}

// ActuatedRK4.step with no compliant joint: RK4 on (q̇, q), the current exact per stage
void Plant::step_electrical(Eigen::Ref<VectorXd> y, Eigen::Ref<VectorXd> current,
                            const CRef &u, double t, double h, int steps) {
  if (h != hs_) set_step(h);
  VectorXd k1a(n), k2a(n), k3a(n), k4a(n), dq(n), q(n);
  for (int k = 0; k < steps; ++k) {
    const VectorXd dq0 = y.head(n), q0 = y.tail(n), i0 = current;
    electrical_derivative(q0, dq0, u, i0, t, first, k1a);
    const VectorXd k1v = dq0;
    dq = dq0 + 0.5 * h * k1a;
    q = q0 + 0.5 * h * k1v;
    electrical_derivative(q, dq, u, i0, t + 0.5 * h, middle, k2a);
    const VectorXd k2v = dq;
    dq = dq0 + 0.5 * h * k2a;
    q = q0 + 0.5 * h * k2v;
    electrical_derivative(q, dq, u, i0, t + 0.5 * h, middle, k3a);
    const VectorXd k3v = dq;
    dq = dq0 + h * k3a;
    q = q0 + h * k3v;
    electrical_derivative(q, dq, u, i0, t + h, last, k4a);
    const VectorXd k4v = dq;
    const double w = h / 6.0;
    y.head(n) = dq0 + w * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
    y.tail(n) = q0 + w * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    current = stage_current(u, y.head(n), i0, end);
    t = t + h;
  }
}

}  // namespace tdbs
