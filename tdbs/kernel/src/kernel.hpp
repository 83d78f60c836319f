// The optional compiled backend of tdbs: declarations shared by its translation units.
//
// tdbs's Python code (tdbs/control/tdc_backstepping.py, tdbs/sim/plant.py) is the reference;
// this backend computes the same law and the same RK4 for the arms it supports, and is tested
// against the Python code to 1e-12 (tests/test_backends.py). It is built by `tdbs kernel
// build` (tdbs/kernel/build.py) as three translation units compiled in parallel:
//   plant.cpp   the arm (a Pinocchio model rebuilt from the Python model's joints) and the RK4
//   tdc.cpp     the controller step of laws (34)/(36)
//   module.cpp  the pybind11 bindings
// Inputs reach it already validated (tdbs/control/base.py); it reads only the controller's
// public, immutable parameters and owns its own memory (state() / restore()).

#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pybind11/pybind11.h>

#include <Eigen/Dense>
#include <limits>
#include <string>
#include <vector>

namespace tdbs {

namespace py = pybind11;
namespace pin = pinocchio;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using CRef = Eigen::Ref<const VectorXd>;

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

// A Pinocchio model with its data, task frame and task rows (tdbs.model.Robot's view of it).
struct Arm {
  Model model;
  Data data;
  pin::FrameIndex frame = 0;
  std::vector<int> rows;  // rows of the 6-D frame quantities that make the task
  bool pose = false;
  int n = 0, m = 0;
  Data::Matrix6x J6;

  // description: the dict of tdbs.kernel.arm_description (joints, armature, gravity, frame)
  explicit Arm(const py::dict &description);

  // D(q) of Robot.inertia: CRBA with the armature, both triangles (tdc.cpp).
  void inertia(const CRef &q, MatrixXd &D);
  // (J, J̇q̇) of Robot.jacobian_and_drift: one forward-kinematics pass (tdc.cpp).
  void jacobian_and_drift(const CRef &q, const CRef &dq, MatrixXd &J, VectorXd &drift);
};

// A Butterworth low-pass filter, direct form II transposed (tdbs/control/filters.py).
struct LowPass {
  VectorXd b, a;  // normalised: a[0] = 1
  MatrixXd z;     // (order, n) delay line
  VectorXd y, tmp;
  int order = 0;

  LowPass() = default;
  LowPass(const VectorXd &b_, const VectorXd &a_, int n);
  const VectorXd &operator()(const VectorXd &x);
};

enum class Strategy { inverse, transpose, pinv, dls };

// The controller step of TDCBackstepping (tdc.cpp).
class TDC {
 public:
  Arm arm;
  int n, m;
  double mu, sigma, rho, period;
  Strategy strategy;
  double rcond, damping, w0;
  bool has_w0, measured, diagonal_mode, diagonal_given, posture;
  VectorXd K, u_min, u_max, kp, kd, q_rest;
  bool limited;
  int filter_input = 0;  // 0 none, 1 estimate (ĥ), 2 acceleration (q̈)
  LowPass filter;
  // memory from one period to the next (Eq. 8), and the last values, for logging
  VectorXd dq_prev, tau_prev, ddq_prev, diag;
  double t_prev = std::numeric_limits<double>::quiet_NaN();
  VectorXd u, Z, h_hat;

  // settings: the dict of tdbs.kernel.tdc_settings (the controller's public parameters)
  TDC(Arm arm_, const py::dict &settings);
  void reset(const CRef &q, const CRef &dq, const CRef &u0);
  VectorXd step(double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                const CRef &dx_des, const CRef &ddx_des, const CRef &dx, bool has_dx,
                const CRef &u_applied, bool has_applied);

 private:
  MatrixXd D, J;
  VectorXd drift, e, de;
  double damping_squared(const MatrixXd &A) const;
  VectorXd dls_solve(const VectorXd &b) const;
  VectorXd command(const VectorXd &nu, double t);
  VectorXd with_posture(const VectorXd &nu, const VectorXd &p, double t);
};

// The RK4 plant of tdbs.sim.Plant (plant.cpp).
class Plant {
 public:
  Arm arm;
  int n;
  VectorXd K, damping, Fs, Tc, Ta, Tw, Tp;
  int friction;  // 0 none, 1 tanh, 2 sign, 3 constant
  double vs;
  bool disturbed;

  // settings: the dict of tdbs.kernel.plant_settings (the true drives' public parameters)
  Plant(Arm arm_, const py::dict &settings);
  void derivative(const VectorXd &q, const VectorXd &dq, const VectorXd &Ku, double t,
                  double delta, VectorXd &ddq);
  void step(Eigen::Ref<VectorXd> y, const CRef &u, double t, double h, int steps);
};

}  // namespace tdbs
