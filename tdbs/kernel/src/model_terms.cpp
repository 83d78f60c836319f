// The estimated model's terms a controller step needs: D̂(q) by CRBA, (Ĵ, dĴ/dt·q̇) from one
// forward-kinematics pass, the pose error, (X, Ẋ) of the task, X(q) and J(q) alone for the
// inverse kinematics (tdbs.model.Robot.inertia, jacobian_and_drift, task_error, measure,
// task_position, jacobian), and pin.exp3 / pin.log3 for the compiled loop.

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include "arm_impl.hpp"

namespace tdbs {

void Arm::inertia(const CRef &q, MatrixXd &D) {
  Data &data = impl->data;
  pin::crba(impl->model, data, q, pin::Convention::LOCAL);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  D = data.M;
}

void Arm::jacobian_and_drift(const CRef &q, const CRef &dq, MatrixXd &J, VectorXd &drift) {
  Impl &a = *impl;
  pin::forwardKinematics(a.model, a.data, q, dq, VectorXd::Zero(n));
  pin::computeJointJacobians(a.model, a.data);
  a.J6.setZero();
  pin::getFrameJacobian(a.model, a.data, a.frame, pin::LOCAL_WORLD_ALIGNED, a.J6);
  pin::Motion acc =
      pin::getFrameClassicalAcceleration(a.model, a.data, a.frame, pin::LOCAL_WORLD_ALIGNED);
  const auto vec = acc.toVector();
  for (int i = 0; i < m; ++i) {
    J.row(i) = a.J6.row(a.rows[i]);
    drift[i] = vec[a.rows[i]];
  }
}

void Arm::task_position(const CRef &q, VectorXd &x) {
  Impl &a = *impl;
  pin::forwardKinematics(a.model, a.data, q);
  const pin::SE3 &placement = pin::updateFramePlacement(a.model, a.data, a.frame);
  if (pose) {
    x.resize(7);
    x.head<3>() = placement.translation();
    x.tail<4>() = Eigen::Quaterniond(placement.rotation()).coeffs();  // (x, y, z, w)
    return;
  }
  x.resize(m);
  for (int i = 0; i < m; ++i) x[i] = placement.translation()[a.rows[i]];
}

void Arm::jacobian(const CRef &q, MatrixXd &J) {
  Impl &a = *impl;
  a.J6.setZero();
  pin::computeFrameJacobian(a.model, a.data, q, a.frame, pin::LOCAL_WORLD_ALIGNED, a.J6);
  J.resize(m, n);
  for (int i = 0; i < m; ++i) J.row(i) = a.J6.row(a.rows[i]);
}

void Arm::measure(const CRef &q, const CRef &dq, Eigen::Ref<VectorXd> x,
                  Eigen::Ref<VectorXd> dx) {
  Impl &a = *impl;
  pin::forwardKinematics(a.model, a.data, q, dq);
  const pin::SE3 &placement = pin::updateFramePlacement(a.model, a.data, a.frame);
  const pin::Motion twist =
      pin::getFrameVelocity(a.model, a.data, a.frame, pin::LOCAL_WORLD_ALIGNED);
  if (pose) {  // (p, pin.Quaternion(R).coeffs()), twist.vector
    x.head<3>() = placement.translation();
    x.tail<4>() = Eigen::Quaterniond(placement.rotation()).coeffs();
    dx = twist.toVector();
    return;
  }
  for (int i = 0; i < m; ++i) {
    x[i] = placement.translation()[a.rows[i]];
    dx[i] = twist.linear()[a.rows[i]];
  }
}

void Arm::pose_error(const CRef &x, const CRef &x_des, VectorXd &e) const {
  e.head<3>() = x.head<3>() - x_des.head<3>();
  const double ax = x[3], ay = x[4], az = x[5], aw = x[6];
  const double bx = x_des[3], by = x_des[4], bz = x_des[5], bw = x_des[6];
  Eigen::Quaterniond rel(aw * bw + ax * bx + ay * by + az * bz,
                         bw * ax - aw * bx - (ay * bz - az * by),
                         bw * ay - aw * by - (az * bx - ax * bz),
                         bw * az - aw * bz - (ax * by - ay * bx));
  e.tail<3>() = pin::quaternion::log3(rel);
}

Eigen::Matrix3d exp3(const Eigen::Vector3d &v) { return pin::exp3(v); }

Eigen::Vector3d log3(const Eigen::Matrix3d &R) { return pin::log3(R); }

}  // namespace tdbs
