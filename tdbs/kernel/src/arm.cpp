// The arm rebuilt from the public parts of the Python model (tdbs.kernel.arm_description).

#include "arm_impl.hpp"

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

Arm::Arm(const ArmDescription &d) : impl(new Impl) {
  Model &model = impl->model;
  for (const auto &j : d.joints) {
    auto id = model.addJoint(j.parent, joint_of(j.kind, j.axis), se3_of(j.placement),
                             "joint" + std::to_string(model.njoints));
    model.appendBodyToJoint(id, pin::Inertia(j.mass, j.lever, j.inertia), pin::SE3::Identity());
  }
  model.armature = d.armature;
  model.gravity.linear(d.gravity);
  impl->frame = model.addFrame(pin::Frame("task", pin::JointIndex(d.frame_parent), 0,
                                          se3_of(d.frame_placement), pin::OP_FRAME));
  impl->rows = d.rows;
  impl->data = Data(model);
  impl->J6 = Data::Matrix6x::Zero(6, model.nv);
  pose = d.pose;
  n = model.nv;
  m = int(d.rows.size());
}

void Arm::set_body_inertia(int joint, double mass, const Eigen::Vector3d &lever,
                           const Eigen::Matrix3d &inertia) {
  impl->model.inertias.at(joint) = pin::Inertia(mass, lever, inertia);
}

Arm::~Arm() = default;
Arm::Arm(Arm &&) noexcept = default;

}  // namespace tdbs
