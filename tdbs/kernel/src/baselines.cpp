// The paper's textbook baselines as task laws (tdbs/control/task_law.py), each the Python
// module's step line by line (the reference; tests/kernel/test_task_laws.py checks them
// against it):
//   ComputedTorqueLaw  task-space computed torque on the estimated model, computed_torque.py
//   TransposePDLaw     Jacobian-transpose PD with gravity compensation, transpose_pd.py
//   JointPIDLaw        joint PID on the inverse kinematics of the path, joint_pid.py, with
//                      tdbs/model/ik.py's damped Newton solver
// Eigen only: the model terms come from the Arm (model_terms.cpp, dynamics.cpp).

#include <cmath>
#include <limits>
#include <vector>

#include "kernel.hpp"

namespace tdbs {

namespace {

// What the baselines share: Ĝ(q), and a memory that is the last command alone (the joint
// PID, which has more, overrides reset and memory_fields)
class BaselineLaw : public TaskLaw {
 public:
  using TaskLaw::TaskLaw;
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override { u = u0; }
  MemoryFields memory_fields() override { return {{{"u", &u}}, {}, {}}; }

 protected:
  // Ĝ(q) = RNEA(q, 0, 0) of the estimated model (Robot.gravity_torque) [N·m]
  VectorXd gravity(const CRef &q) {
    VectorXd G;
    arm.coriolis_gravity(q, VectorXd::Zero(n), G);
    return G;
  }
};

// ComputedTorque._step: K̂ u = D̂ 𝒥(Ĵ)(Ẍ_d − k_d ė − k_p e − J̇̂ q̇) + ĥ(q, q̇, t)
class ComputedTorqueLaw : public BaselineLaw {
 public:
  using BaselineLaw::BaselineLaw;
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    const VectorXd a = ddx_des - s.value("kd") * de - s.value("kp") * e - drift;
    const VectorXd ddq_cmd = joint_acceleration(a, q, dq, t);
    MatrixXd D(n, n);
    arm.inertia(q, D);
    u = voltage(D * ddq_cmd + estimated_h(q, dq, t));
    return u;
  }
};

// JacobianTransposePD._step: K̂ u = Ĵᵀ (−k_p e − k_d ė) [+ Ĝ(q)]
class TransposePDLaw : public BaselineLaw {
 public:
  using BaselineLaw::BaselineLaw;
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    VectorXd tau = J.transpose() * (-s.value("kp") * e - s.value("kd") * de);
    if (s.value("gravity") != 0.0) tau += gravity(q);
    u = voltage(tau);
    return u;
  }
};

// JointPID._step on the inverse kinematics of the task path (joint_reference)
class JointPIDLaw : public BaselineLaw {
 public:
  JointPIDLaw(const ArmDescription &a, const TaskSettings &settings)
      : BaselineLaw(a, settings), lower(s.values.at("lower")), upper(s.values.at("upper")) {
    integral = q_des = dq_des = VectorXd::Zero(n);
    // q̇_d = Ĵ(q_d)⁺ Ẋ_d with numpy.linalg.lstsq's cut-off (rcond=None: ε max(m, n))
    least_squares.strategy = Strategy::pinv;
    least_squares.rcond = std::numeric_limits<double>::epsilon() * std::max(m, n);
    uses_errors = false;  // the inverse kinematics of X_d, not the task errors
  }
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override {
    u = u0;
    integral.setZero();
    guess = q;
  }
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    q_des = inverse_kinematics(x_des, guess.size() ? guess : q_des);
    arm.jacobian(q_des, Jd);
    dq_des = least_squares.command(Jd, dx_des, t);
    guess.resize(0);
    const VectorXd err = q_des - q;
    VectorXd out = s.value("kp") * err + s.value("ki") * integral + s.value("kd") * (dq_des - dq);
    if (s.value("gravity") != 0.0) out += gravity(q).cwiseQuotient(s.K);
    for (int i = 0; i < n; ++i) {  // conditional integration, against wind-up
      const bool winding_up = std::abs(out[i]) >= s.u_max[i] &&
                              (err[i] > 0) - (err[i] < 0) == (out[i] > 0) - (out[i] < 0);
      integral[i] += winding_up ? 0.0 : err[i] * s.period;
    }
    u = out.cwiseMax(-s.u_max).cwiseMin(s.u_max);
    return u;
  }
  MemoryFields memory_fields() override {
    return {{{"u", &u}, {"integral", &integral}, {"q_des", &q_des}, {"dq_des", &dq_des},
             {"_guess", &guess}},
            {},
            {}};
  }

 private:
  VectorXd lower, upper, integral, q_des, dq_des;
  VectorXd guess;  // the start q until the first period (no values: None, the last q_d)
  MatrixXd Jd;
  JacobianMap least_squares;

  // tdbs.model.ik.inverse_kinematics: damped Newton steps from q, a joint at a limit that a
  // step pushes further out held there (a projected Gauss-Newton step), steps of ≤ 0.5
  VectorXd inverse_kinematics(const CRef &target, VectorXd q) {
    const double tol = s.value("ik_tol"), damping = s.value("ik_damping");
    const int iterations = int(s.value("ik_iterations"));
    VectorXd X, err(m), step(n);
    MatrixXd Jq;
    for (int it = 0; it < iterations; ++it) {
      arm.task_position(q, X);
      if (arm.pose) arm.pose_error(X, target, err);
      else err = X - target;
      err = -err;
      if (std::sqrt(err.dot(err)) < tol) break;
      arm.jacobian(q, Jq);
      std::vector<int> free;
      for (int i = 0; i < n; ++i) free.push_back(i);
      while (true) {
        MatrixXd Jf(m, int(free.size()));
        for (size_t j = 0; j < free.size(); ++j) Jf.col(j) = Jq.col(free[j]);
        MatrixXd A = Jf * Jf.transpose();
        A.diagonal().array() += damping;
        const VectorXd sf = Jf.transpose() * A.partialPivLu().solve(err);
        step.setZero();
        for (size_t j = 0; j < free.size(); ++j) step[free[j]] = sf[j];
        std::vector<int> kept;
        for (const int i : free)
          if (!((q[i] <= lower[i] && step[i] < 0) || (q[i] >= upper[i] && step[i] > 0)))
            kept.push_back(i);
        if (kept.size() == free.size()) break;
        free = kept;
      }
      const double norm = std::sqrt(step.dot(step));
      if (norm > 0.5) step *= 0.5 / norm;
      q = (q + step).cwiseMax(lower).cwiseMin(upper);
    }
    return q;
  }
};

}  // namespace

std::unique_ptr<TaskLaw> make_baseline(const std::string &kind, const ArmDescription &arm,
                                       const TaskSettings &settings) {
  if (kind == "computed_torque") return std::make_unique<ComputedTorqueLaw>(arm, settings);
  if (kind == "jacobian_transpose_pd") return std::make_unique<TransposePDLaw>(arm, settings);
  if (kind == "joint_pid") return std::make_unique<JointPIDLaw>(arm, settings);
  return nullptr;
}

}  // namespace tdbs
