// The true plant's forward dynamics, q̈ = ABA(q, q̇, τ) (tdbs.model.Robot.forward_dynamics).

#include <pinocchio/algorithm/aba.hpp>

#include "arm_impl.hpp"

namespace tdbs {

void Arm::forward_dynamics(const VectorXd &q, const VectorXd &dq, const VectorXd &tau,
                           VectorXd &ddq) {
  pin::aba(impl->model, impl->data, q, dq, tau, pin::Convention::LOCAL);
  ddq = impl->data.ddq;
}

}  // namespace tdbs
