// The closed loop of tdbs.sim.simulate, compiled (tdbs/kernel/loop.py drives it): the reference
// of the shipped path types (a pose's too), the true plant's measurement, the sensors, the
// law, the amplifier, the log into the caller's preallocated arrays and the RK4, period by
// period, in the Python loop's order. Eigen only: the Pinocchio calls are the Arm's.

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

namespace {

// MinimumJerk.profile: (s, ṡ [1/s], s̈ [1/s²]) at t
Eigen::Vector3d profile(double t, double T, double t0) {
  const double tau = std::min(std::max((t - t0) / T, 0.0), 1.0);
  return {tau * tau * tau * (10 - 15 * tau + 6 * (tau * tau)),
          30 * (tau * tau) * ((1 - tau) * (1 - tau)) / T,
          60 * tau * (1 - tau) * (1 - 2 * tau) / (T * T)};
}

}  // namespace

// Pose.__call__: (p, quaternion), (ṗ, ṡ R₀ w), (p̈, s̈ R₀ w)
void Reference::operator()(double t, VectorXd &x, VectorXd &dx, VectorXd &ddx) const {
  if (!pose) {
    position(t, x, dx, ddx);
    return;
  }
  VectorXd p, dp, ddp;
  position(t, p, dp, ddp);
  const Eigen::Vector3d s = slerp ? profile(t, slerp_duration, slerp_t0)
                                  : Eigen::Vector3d::Zero();
  x.resize(7);
  dx.resize(6);
  ddx.resize(6);
  x.head<3>() = p;
  x.tail<4>() = s[0] == 0.0 ? quat0 : s[0] == 1.0 ? quat1 : orientation(s[0]);
  dx.head<3>() = dp;
  ddx.head<3>() = ddp;
  dx.tail<3>() = axis_world * s[1];
  ddx.tail<3>() = axis_world * s[2];
}

// Pose._orientation: the quaternion (x, y, z, w) of R₀ Exp(s w)
Eigen::Vector4d Reference::orientation(double s) const {
  const Eigen::Matrix3d R = R0 * exp3(s * w);
  return Eigen::Quaterniond(R).coeffs();
}

void Reference::set_pose() {
  quat0 = orientation(0.0);
  quat1 = orientation(1.0);
}

// Circle.__call__, Line.__call__, MinimumJerk.__call__ (tdbs/trajectories.py)
void Reference::position(double t, VectorXd &x, VectorXd &dx, VectorXd &ddx) const {
  const int m = pm;
  if (kind == 1) {
    const double a = omega * t + phase;
    const Eigen::RowVector3d basis(std::cos(a), std::sin(a), 1.0);
    const Eigen::RowVectorXd out = basis * W;
    x = out.segment(0, m).transpose();
    dx = out.segment(m, m).transpose();
    ddx = out.segment(2 * m, m).transpose();
  } else if (kind == 2) {
    x = start + velocity * t;
    dx = velocity;
    ddx.setZero(m);
  } else {
    const Eigen::Vector3d s = profile(t, duration, t0);
    const VectorXd d = goal - start;
    x = start + s[0] * d;
    dx = s[1] * d;
    ddx = s[2] * d;
  }
}

int run_loop(Law &law, Plant &plant, const Reference &reference, Sensors *sensors,
             Eigen::Ref<VectorXd> y,
             Eigen::Ref<VectorXd> current, Eigen::Ref<VectorXd> rotor, Delay &delay,
             LoopLog &log, int k0, int k_from,
             int k_to, int N,
             double period, int substeps,
             double h, double max_error, const VectorXd &amp_max,
             const VectorXd &pwm_step, const VectorXd &pwm_limit, bool tell_applied,
             VectorXd &u_applied, bool &has_applied) {
  const int n = plant.n, m = reference.m, dmax = int(delay.pending.rows());
  const int size = reference.pose ? 7 : m, p = reference.pose ? 3 : m;
  VectorXd q(n), dq(n), x(size), dx(m), x_des(size), dx_des(m), ddx_des(m), u(n);
  VectorXd q_m(n), dq_m(n), x_m(size), dx_m(m), q_read(n), dq_read(n);
  SensorState before;
  const VectorXd amp_min = -amp_max;
  for (int k = k_from; k < k_to; ++k) {
    const int i = k - k0;
    const double t = k * period;
    log.state.row(i) = y.transpose();
    if (!y.allFinite()) return k;
    dq = y.head(n);
    q = y.tail(n);
    plant.arm.measure(q, dq, x, dx);  // Robot.measure of the true plant
    log.x.row(i) = x.transpose();
    log.dx.row(i) = dx.transpose();
    reference(t, x_des, dx_des, ddx_des);
    // Period.__call__'s bound on the true position (the sensors' readings do not enter it,
    // so it is judged before they are read: a period returned to Python is read there)
    const VectorXd e = x.head(p) - x_des.head(p);
    if (std::sqrt(e.dot(e)) > max_error) return k;
    try {
      if (sensors) {  // the period's reading (undone if the law stops the run here)
        before = sensors->state;
        if (sensors->rotors) {  // a motor-side encoder on a compliant gear: θ, θ̇
          const int nc = int(plant.s.compliant.size());
          q_read = q;
          dq_read = dq;
          for (int a = 0; a < nc; ++a) {
            dq_read[plant.s.compliant[a]] = rotor[a];
            q_read[plant.s.compliant[a]] = rotor[nc + a];
          }
          sensors->read(k, q_read, dq_read, x, dx, plant.arm, q_m, dq_m, x_m, dx_m);
        } else {
          sensors->read(k, q, dq, x, dx, plant.arm, q_m, dq_m, x_m, dx_m);
        }
        log.q_meas.row(i) = q_m.transpose();
        log.dq_meas.row(i) = dq_m.transpose();
        log.x_meas.row(i) = x_m.transpose();
        log.dx_meas.row(i) = dx_m.transpose();
        u = law.step(t, q_m, dq_m, x_m, x_des, dx_des, ddx_des, dx_m, u_applied, has_applied);
      } else {
        u = law.step(t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied, has_applied);
      }
    } catch (const Singular &) {
      if (sensors) sensors->state = before;
      return k;
    }
    u = u.cwiseMax(amp_min).cwiseMin(amp_max);  // Amplifier.apply: the clip, then PWM
    for (int j = 0; j < n; ++j)  // tdbs.model.amplifier.quantise: the nearest level (rint)
      if (pwm_step[j] > 0)
        u[j] = std::min(std::max(pwm_step[j] * std::nearbyint(u[j] / pwm_step[j]),
                                 -pwm_limit[j]),
                        pwm_limit[j]);
    has_applied = tell_applied;
    if (tell_applied) u_applied = u;
    log.x_des.row(i) = x_des.transpose();
    log.dx_des.row(i) = dx_des.transpose();
    log.u.row(i) = u.transpose();
    log.h_hat.row(i) = law.h_hat.transpose();
    if (log.current.cols()) log.current.row(i) = current.transpose();  // of the sample
    if (log.rotor_q.cols()) {  // Plant.rotor_q, rotor_dq of the sample
      const int nc = int(plant.s.compliant.size());
      log.rotor_q.row(i) = y.tail(n).transpose();
      log.rotor_dq.row(i) = y.head(n).transpose();
      for (int a = 0; a < nc; ++a) {
        log.rotor_dq(i, plant.s.compliant[a]) = rotor[a];
        log.rotor_q(i, plant.s.compliant[a]) = rotor[nc + a];
      }
    }
    if (dmax) {  // the commands on their way at the sample, flattened
      for (int r = 0; r < dmax; ++r) log.u_pending.row(i).segment(r * n, n) = delay.pending.row(r);
    }
    if (k < N - 1) {
      VectorXd applied_now = u;
      if (dmax) {  // Plant._delayed: joint j gets its command of delay_j periods ago
        for (int j = 0; j < n; ++j)
          if (delay.periods[j] > 0) applied_now[j] = delay.pending(dmax - delay.periods[j], j);
        for (int r = 0; r + 1 < dmax; ++r) delay.pending.row(r) = delay.pending.row(r + 1);
        delay.pending.row(dmax - 1) = u.transpose();
      }
      if (!plant.s.compliant.empty())
        plant.step_compliant(y, rotor, current, applied_now, t, h, substeps);
      else if (plant.s.electrical)
        plant.step_electrical(y, current, applied_now, t, h, substeps);
      else plant.step(y, applied_now, t, h, substeps);
    }
  }
  return k_to;
}

}  // namespace tdbs
