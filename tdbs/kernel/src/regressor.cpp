// The terms of the Slotine–Li law (tdbs/control/adaptive.py) that need Pinocchio: the joint
// torque regressor of the links' inertial parameters (Robot's computeJointTorqueRegressor,
// as tdbs.identify.regressor) and J̇(q, q̇) w (computeJointJacobiansTimeVariation).

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/regressor.hpp>

#include "arm_impl.hpp"

namespace tdbs {

void Arm::torque_regressor(const CRef &q, const CRef &v, const CRef &a, MatrixXd &R) {
  R = pin::computeJointTorqueRegressor(impl->model, impl->data, q, v, a);
}

void Arm::drift_along(const CRef &q, const CRef &dq, const VectorXd &w, VectorXd &out) {
  Impl &a = *impl;
  pin::computeJointJacobiansTimeVariation(a.model, a.data, q, dq);
  Data::Matrix6x dJ = Data::Matrix6x::Zero(6, n);
  pin::getFrameJacobianTimeVariation(a.model, a.data, a.frame, pin::LOCAL_WORLD_ALIGNED, dJ);
  out.resize(m);
  for (int i = 0; i < m; ++i) out[i] = dJ.row(a.rows[i]).dot(w);
}

}  // namespace tdbs
