// The measurement model of tdbs.sim.sensors.Sensors for the compiled loop: the encoder's
// quantisation, the joint velocity by differences or a velocity register, the task from the
// encoders, and the vision frames (noise, rate, latency, Ẋ by differences), each computed
// as Sensors.__call__ and Sensors._frame compute it. The random numbers are the Sensors' own
// (rows of `draws`, one a frame in the order _frame draws them). Eigen only: the rotations
// are Pinocchio's exp3 / log3 (model_terms.cpp).

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

// q̃ = Δ · rint(q / Δ): the nearest count (np.rint and std::rint both round half to even)
VectorXd Sensors::quantise(const CRef &q) const {
  if (!quantised) return q;
  return resolution.cwiseProduct(q.cwiseQuotient(resolution).unaryExpr(
      [](double v) { return std::rint(v); }));
}

// Sensors.__call__
void Sensors::read(int k, const CRef &q, const CRef &dq, const CRef &x, const CRef &dx,
                   Arm &arm, VectorXd &q_m, VectorXd &dq_m, VectorXd &x_m, VectorXd &dx_m) {
  SensorState &s = state;
  s.k = k;
  q_m = quantise(q);
  if (!difference) dq_m = dq;
  else if (s.first) dq_m = s.dq0;  // no earlier reading: the initial velocity
  else dq_m = (q_m - s.q_prev) / period;
  if (rounded)
    dq_m = velocity_resolution *
           (dq_m / velocity_resolution).unaryExpr([](double v) { return std::rint(v); });
  s.q_prev = q_m;
  s.first = false;
  if (encoders) {  // X̃, Ẋ̃ = Robot.measure(q̃, q̇̃) of the true plant's kinematics
    arm.measure(q_m, dq_m, x_m, dx_m);
    return;
  }
  if (k % every == 0) {
    SensorFrame f;
    f.k = k;
    frame(x, dx, f.x, f.dx);
    s.frames.push_back(std::move(f));
  }
  while (!s.frames.empty() && (!s.has_current || s.frames.front().k + delay <= k)) {
    s.current = std::move(s.frames.front());
    s.frames.pop_front();
    s.has_current = true;
  }
  x_m = s.current.x;
  dx_m = s.current.dx;
}

// Sensors._frame: one vision frame from the true X, Ẋ
void Sensors::frame(const CRef &x, const CRef &dx, VectorXd &x_m, VectorXd &dx_m) {
  SensorState &s = state;
  if (s.drawn >= draws.rows())
    throw std::logic_error("sensors: the random numbers handed over ran out");
  const auto z = draws.row(s.drawn++);
  x_m = x;
  x_m.head(p) += noise * z.segment(0, p).transpose();
  if (pose) {  // exp(n) applied to the measured orientation, n ~ N(0, σ_R² I)
    const Eigen::Matrix3d rotation = exp3(orientation_noise * z.segment(p, 3).transpose());
    const Eigen::Matrix3d R = Eigen::Quaterniond(x_m[6], x_m[3], x_m[4], x_m[5])
                                  .toRotationMatrix();
    x_m.tail<4>() = Eigen::Quaterniond(Eigen::Matrix3d(rotation * R)).coeffs();
  }
  const VectorXd velocity_noise_ =
      velocity_noise * z.segment(p + (pose ? 3 : 0), m).transpose();
  if (!task_difference) {
    dx_m = dx + velocity_noise_;
  } else if (!s.has_prev) {
    dx_m = dx;  // the first frame: the sensor at rest
  } else {
    const double dt = every * period;
    const VectorXd &prev = s.frame_prev;
    dx_m.resize(m);
    dx_m.head(p) = (x_m.head(p) - prev.head(p)) / dt;
    if (pose) {  // ω from R_j R_{j−1}ᵀ, world axes
      const Eigen::Matrix3d R =
          Eigen::Quaterniond(x_m[6], x_m[3], x_m[4], x_m[5]).toRotationMatrix();
      const Eigen::Matrix3d R_prev =
          Eigen::Quaterniond(prev[6], prev[3], prev[4], prev[5]).toRotationMatrix();
      dx_m.tail<3>() = log3(R * R_prev.transpose()) / dt;
    }
  }
  s.frame_prev = x_m;
  s.has_prev = true;
}

}  // namespace tdbs
