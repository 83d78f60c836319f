// The Pinocchio side of tdbs::Arm, for the units that compute with it (arm.cpp,
// model_terms.cpp, dynamics.cpp). Pinocchio is used header-only: nothing links libpinocchio.

#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#include "kernel.hpp"

namespace tdbs {

namespace pin = pinocchio;

// The joints a serial arm's URDF gives (revolute and prismatic, axis-aligned or not): a
// variant of 8 types instead of Pinocchio's 25 compiles in a fraction of the time.
template <typename _Scalar, int _Options>
struct ArmJointsTpl {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pin::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pin::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  // Pinocchio 4's Model and Data look for mimic joints by type, so the variant holds it
  typedef pin::JointModelMimicTpl<Scalar, Options, ArmJointsTpl> JointModelMimic;
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned,
                         JointModelPX, JointModelPY, JointModelPZ, JointModelPrismaticUnaligned,
                         boost::recursive_wrapper<JointModelMimic>>
      JointModelVariant;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pin::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pin::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef pin::JointDataMimicTpl<Scalar, Options, ArmJointsTpl> JointDataMimic;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned,
                         JointDataPX, JointDataPY, JointDataPZ, JointDataPrismaticUnaligned,
                         boost::recursive_wrapper<JointDataMimic>>
      JointDataVariant;
};

typedef pin::ModelTpl<double, 0, ArmJointsTpl> Model;
typedef pin::DataTpl<double, 0, ArmJointsTpl> Data;

struct Arm::Impl {
  Model model;
  Data data;
  pin::FrameIndex frame = 0;
  std::vector<int> rows;
  Data::Matrix6x J6;
};

}  // namespace tdbs
