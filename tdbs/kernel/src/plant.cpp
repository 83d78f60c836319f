// The arm rebuilt from the Python model, and the plant's RK4 step (tdbs/sim/plant.py).
// Equations are cited as in the Python modules.

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

namespace {

typedef pin::JointModelTpl<double, 0, ArmJointsTpl> JointModel;

pin::SE3 se3_of(const RowMatrix4 &H) {
  return pin::SE3(Eigen::Matrix3d(H.topLeftCorner<3, 3>()),
                  Eigen::Vector3d(H.topRightCorner<3, 1>()));
}

JointModel joint_of(const std::string &kind, const Eigen::Vector3d &axis) {
  if (kind == "JointModelRX") return pin::JointModelRX();
  if (kind == "JointModelRY") return pin::JointModelRY();
  if (kind == "JointModelRZ") return pin::JointModelRZ();
  if (kind == "JointModelRevoluteUnaligned") return pin::JointModelRevoluteUnaligned(axis);
  if (kind == "JointModelPX") return pin::JointModelPX();
  if (kind == "JointModelPY") return pin::JointModelPY();
  if (kind == "JointModelPZ") return pin::JointModelPZ();
  if (kind == "JointModelPrismaticUnaligned") return pin::JointModelPrismaticUnaligned(axis);
  throw std::invalid_argument("joint type " + kind + " is not in the compiled kernel");
}

}  // namespace

// joints: (kind, axis, parent, placement 4×4, mass, lever 3, inertia 3×3) in model order
Arm::Arm(const py::dict &d) {
  for (const auto &item : d["joints"].cast<py::list>()) {
    auto t = item.cast<py::tuple>();
    auto id = model.addJoint(t[2].cast<int>(),
                             joint_of(t[0].cast<std::string>(), t[1].cast<Eigen::Vector3d>()),
                             se3_of(t[3].cast<RowMatrix4>()),
                             "joint" + std::to_string(model.njoints));
    model.appendBodyToJoint(id, pin::Inertia(t[4].cast<double>(), t[5].cast<Eigen::Vector3d>(),
                                             t[6].cast<Eigen::Matrix3d>()),
                            pin::SE3::Identity());
  }
  model.armature = d["armature"].cast<VectorXd>();
  model.gravity.linear(d["gravity"].cast<Eigen::Vector3d>());
  frame = model.addFrame(pin::Frame("task", pin::JointIndex(d["frame_parent"].cast<int>()), 0,
                                    se3_of(d["frame_placement"].cast<RowMatrix4>()),
                                    pin::OP_FRAME));
  rows = d["rows"].cast<std::vector<int>>();
  pose = d["pose"].cast<bool>();
  data = Data(model);
  n = model.nv;
  m = int(rows.size());
  J6 = Data::Matrix6x::Zero(6, n);
}

LowPass::LowPass(const VectorXd &b_, const VectorXd &a_, int n)
    : b(b_), a(a_), order(int(b_.size()) - 1) {
  z = MatrixXd::Zero(order, n);
  y = VectorXd::Zero(n);
  tmp = VectorXd::Zero(n);
}

const VectorXd &LowPass::operator()(const VectorXd &x) {
  y = b[0] * x + z.row(0).transpose();
  for (int i = 1; i <= order; ++i) {  // zᵢ₋₁ = bᵢ x − aᵢ y + zᵢ
    tmp = b[i] * x - a[i] * y;
    if (i < order) tmp += z.row(i).transpose();
    z.row(i - 1) = tmp.transpose();
  }
  return y;
}

Plant::Plant(Arm arm_, const py::dict &s)
    : arm(std::move(arm_)), n(arm.n), K(s["K"].cast<VectorXd>()),
      damping(s["damping"].cast<VectorXd>()), Fs(s["Fs"].cast<VectorXd>()),
      Tc(s["Td_constant"].cast<VectorXd>()), Ta(s["Td_amplitude"].cast<VectorXd>()),
      Tw(s["Td_omega"].cast<VectorXd>()), Tp(s["Td_phase"].cast<VectorXd>()),
      vs(s["static_friction_velocity"].cast<double>()) {
  const auto kind = s["static_friction"].cast<std::string>();
  friction = !Fs.any() ? 0 : kind == "tanh" ? 1 : kind == "sign" ? 2 : 3;
  disturbed = Ta.any();
}

// q̈ = ABA(q, q̇, K u − h_p(q̇, t)) at the stage time t + δ (Plant's right-hand side)
void Plant::derivative(const VectorXd &q, const VectorXd &dq, const VectorXd &Ku, double t,
                       double delta, VectorXd &ddq) {
  VectorXd tau = Ku - damping.cwiseProduct(dq) - Tc;
  if (friction == 1) tau -= Fs.cwiseProduct((dq.array() / vs).tanh().matrix());
  else if (friction == 2)
    tau -= Fs.cwiseProduct(dq.unaryExpr([](double v) { return double((v > 0) - (v < 0)); }));
  else if (friction == 3) tau -= Fs;
  if (disturbed)  // ω t + (ω δ + φ), as the Python plant evaluates it
    tau -= Ta.cwiseProduct((Tw * t + (Tw * delta + Tp)).array().sin().matrix());
  pin::aba(arm.model, arm.data, q, dq, tau, pin::Convention::LOCAL);
  ddq = arm.data.ddq;
}

// Plant.step: `steps` classical RK4 steps of h with the voltages u held; y = (q̇, q) in place.
void Plant::step(Eigen::Ref<VectorXd> y, const CRef &u, double t, double h, int steps) {
  const VectorXd Ku = K.cwiseProduct(u);
  VectorXd k1a(n), k2a(n), k3a(n), k4a(n);
  VectorXd dq(n), q(n);
  for (int s = 0; s < steps; ++s) {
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
