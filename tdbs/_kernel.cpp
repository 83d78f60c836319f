// The hot loop of tdbs in C++: the controller step of laws (34)/(36) and the plant's RK4 step.
//
// A compiled twin of tdbs/control/tdc_backstepping.py (TDCBackstepping.step with every
// Jacobian strategy, the posture term and the filter of the time-delay estimate) and of
// tdbs/sim/plant.py (Plant.step). The Python code is the reference: the tests compare the two
// to 1e-12 (tests/test_kernel.py) and both to the plain formulation of tests/reference_law.py.
// Equations are cited as in the Python modules; docs/performance.md says why this exists.
//
// Pinocchio is used header-only (no libpinocchio at link time): the arm is rebuilt here from
// the joint list of the Python model (tdbs/kernel.py), so the module depends on the Python
// side only through numpy arrays.

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace py = pybind11;
namespace pin = pinocchio;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using CRef = Eigen::Ref<const VectorXd>;

namespace {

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
typedef pin::JointModelTpl<double, 0, ArmJointsTpl> JointModel;

// --- the arm -------------------------------------------------------------------------------

pin::SE3 se3_of(const RowMatrix4 &H) {
  return pin::SE3(Eigen::Matrix3d(H.topLeftCorner<3, 3>()), Eigen::Vector3d(H.topRightCorner<3, 1>()));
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

// A Pinocchio model with its data, task frame and task rows (tdbs.model.Robot's view of it).
struct Arm {
  Model model;
  Data data;
  pin::FrameIndex frame = 0;
  std::vector<int> rows;  // rows of the 6-D frame quantities that make the task
  bool pose = false;
  int n = 0, m = 0;
  Data::Matrix6x J6;

  // joints: (kind, axis, parent, placement 4×4, mass, lever 3, inertia 3×3) in model order
  Arm(const py::list &joints, const VectorXd &armature, const Eigen::Vector3d &gravity,
      int frame_parent, const RowMatrix4 &frame_placement, const std::vector<int> &task_rows,
      bool pose_task)
      : rows(task_rows), pose(pose_task) {
    for (const auto &item : joints) {
      auto t = item.cast<py::tuple>();
      auto kind = t[0].cast<std::string>();
      auto axis = t[1].cast<Eigen::Vector3d>();
      auto parent = t[2].cast<int>();
      auto placement = t[3].cast<RowMatrix4>();
      auto mass = t[4].cast<double>();
      auto lever = t[5].cast<Eigen::Vector3d>();
      auto inertia = t[6].cast<Eigen::Matrix3d>();
      auto id = model.addJoint(parent, joint_of(kind, axis), se3_of(placement),
                               "joint" + std::to_string(model.njoints));
      model.appendBodyToJoint(id, pin::Inertia(mass, lever, inertia), pin::SE3::Identity());
    }
    model.armature = armature;
    model.gravity.linear(gravity);
    frame = model.addFrame(pin::Frame("task", pin::JointIndex(frame_parent), 0,
                                      se3_of(frame_placement), pin::OP_FRAME));
    data = Data(model);
    n = model.nv;
    m = int(rows.size());
    J6 = Data::Matrix6x::Zero(6, n);
  }

  // D(q) of Robot.inertia: CRBA with the armature, both triangles.
  void inertia(const CRef &q, MatrixXd &D) {
    pin::crba(model, data, q, pin::Convention::LOCAL);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    D = data.M;
  }

  // (J, J̇q̇) of Robot.jacobian_and_drift: one forward-kinematics pass.
  void jacobian_and_drift(const CRef &q, const CRef &dq, MatrixXd &J, VectorXd &drift) {
    pin::forwardKinematics(model, data, q, dq, VectorXd::Zero(n));
    pin::computeJointJacobians(model, data);
    J6.setZero();
    pin::getFrameJacobian(model, data, frame, pin::LOCAL_WORLD_ALIGNED, J6);
    pin::Motion a = pin::getFrameClassicalAcceleration(model, data, frame, pin::LOCAL_WORLD_ALIGNED);
    const auto vec = a.toVector();
    for (int i = 0; i < m; ++i) {
      J.row(i) = J6.row(rows[i]);
      drift[i] = vec[rows[i]];
    }
  }
};

// --- a Butterworth low-pass filter, direct form II transposed (tdbs/control/filters.py) -----

struct LowPass {
  VectorXd b, a;  // normalised: a[0] = 1
  MatrixXd z;     // (order, n) delay line
  VectorXd y, tmp;
  int order = 0;

  LowPass() = default;
  LowPass(const VectorXd &b_, const VectorXd &a_, int n) : b(b_), a(a_), order(int(b_.size()) - 1) {
    z = MatrixXd::Zero(order, n);
    y = VectorXd::Zero(n);
    tmp = VectorXd::Zero(n);
  }
  const VectorXd &operator()(const VectorXd &x) {
    y = b[0] * x + z.row(0).transpose();
    for (int i = 1; i <= order; ++i) {
      tmp = b[i] * x - a[i] * y;
      if (i < order) tmp += z.row(i).transpose();
      z.row(i - 1) = tmp.transpose();
    }
    return y;
  }
};

[[noreturn]] void raise_singular(double rcond, double limit, double t) {
  char text[200];
  std::snprintf(text, sizeof text,
                "estimated Jacobian is singular (reciprocal condition number %.2e < %.0e); the "
                "inverse law (34) cannot pass this point",
                rcond, limit);
  py::object cls = py::module_::import("tdbs.errors").attr("SingularJacobian");
  py::object exc = cls(std::string(text), py::arg("time") = t,
                       py::arg("hint") = "use the transpose law (36) or 'dls' for paths through singular points");
  PyErr_SetObject(cls.ptr(), exc.ptr());
  throw py::error_already_set();
}

// 1/(‖J‖₁ ‖J⁻¹‖₁), 0 for a singular J (the exact reciprocal condition number of the 1-norm).
double reciprocal_condition(const MatrixXd &J, const Eigen::PartialPivLU<MatrixXd> &lu) {
  const double det = lu.determinant();
  if (det == 0.0 || !std::isfinite(det)) return 0.0;
  const double norm = J.cwiseAbs().colwise().sum().maxCoeff();
  const double norm_inv = lu.inverse().cwiseAbs().colwise().sum().maxCoeff();
  if (norm == 0.0 || !std::isfinite(norm_inv)) return 0.0;
  return 1.0 / (norm * norm_inv);
}

enum class Strategy { inverse, transpose, pinv, dls };

// J⁺ b, numpy.linalg.pinv's cut-off (singular values ≤ rcond·σ_max dropped).
//
// A well-conditioned J of full row rank drops nothing, and then J⁺ = Jᵀ (J Jᵀ)⁻¹: Cholesky
// of J Jᵀ (0.3 µs for 6×6) instead of the SVD (6 µs). Its error grows as cond(J)², so it is
// taken only when LLT's estimate of 1/cond₁(J Jᵀ) exceeds 1e-3 and 100·rcond² (cond(J) below
// about 80 and far from the cut-off: error below 1e-12); otherwise the SVD decides.
VectorXd minimum_norm(const MatrixXd &J, const VectorXd &b, double rcond) {
  if (J.rows() <= J.cols()) {
    Eigen::LLT<MatrixXd> llt(J * J.transpose());
    if (llt.info() == Eigen::Success && llt.rcond() > std::max(1e-3, 100.0 * rcond * rcond))
      return J.transpose() * llt.solve(b);
  }
  Eigen::JacobiSVD<MatrixXd> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto &s = svd.singularValues();
  VectorXd c = svd.matrixU().transpose() * b;
  const double cut = s.size() ? rcond * s[0] : 0.0;
  for (int i = 0; i < s.size(); ++i) c[i] = s[i] > cut ? c[i] / s[i] : 0.0;
  return svd.matrixV() * c;
}

// --- the controller -----------------------------------------------------------------------

class TDC {
 public:
  Arm arm;
  int n, m;
  double mu, sigma, rho, period;
  Strategy strategy;
  double rcond, damping, w0;
  bool has_w0, measured, diagonal, posture;
  VectorXd K, u_min, u_max, kp, kd, q_rest;
  bool limited;
  MatrixXd D_diag;
  int filter_input = 0;  // 0 none, 1 estimate (ĥ), 2 acceleration (q̈)
  LowPass filter;
  // memory from one period to the next (Eq. 8)
  VectorXd dq_prev, tau_prev, ddq_prev;
  double t_prev = std::numeric_limits<double>::quiet_NaN();
  // last values, for logging
  VectorXd u, Z, h_hat;

  TDC(Arm arm_, double mu_, double sigma_, double rho_, double period_, const std::string &strategy_,
      double rcond_, double damping_, py::object w0_, bool measured_, const VectorXd &K_,
      const VectorXd &u_max_, bool posture_, const VectorXd &kp_, const VectorXd &kd_,
      const VectorXd &q_rest_, int filter_input_, const VectorXd &fb, const VectorXd &fa)
      : arm(std::move(arm_)), n(arm.n), m(arm.m), mu(mu_), sigma(sigma_), rho(rho_), period(period_),
        rcond(rcond_), damping(damping_), has_w0(!w0_.is_none()), measured(measured_), diagonal(false),
        posture(posture_), K(K_), u_max(u_max_), kp(kp_), kd(kd_), q_rest(q_rest_), filter_input(filter_input_) {
    if (strategy_ == "inverse") strategy = Strategy::inverse;
    else if (strategy_ == "transpose") strategy = Strategy::transpose;
    else if (strategy_ == "pinv") strategy = Strategy::pinv;
    else if (strategy_ == "dls") strategy = Strategy::dls;
    else throw std::invalid_argument("unknown strategy " + strategy_);
    w0 = has_w0 ? w0_.cast<double>() : 0.0;
    u_min = -u_max;
    limited = u_max.array().isFinite().any();
    if (filter_input) filter = LowPass(fb, fa, n);
    dq_prev = tau_prev = ddq_prev = u = h_hat = VectorXd::Zero(n);
    Z = VectorXd::Zero(m);
    D.resize(n, n);
    J.resize(m, n);
    drift.resize(m);
    e.resize(m);
    de.resize(m);
  }

  void set_diagonal(py::object diag) {
    diagonal = !diag.is_none();
    if (diagonal) D_diag = diag.cast<VectorXd>().asDiagonal();
  }

  // TDCBackstepping.step: laws (34)/(36) with the time-delay estimate (8) and (9).
  VectorXd step(double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                const CRef &dx_des, const CRef &ddx_des, py::object dx_obj) {
    const int size = arm.pose ? 7 : m;
    check("q", q, n);
    check("dq", dq, n);
    check("x", x, size);
    check("x_des", x_des, size);
    check("dx_des", dx_des, m);
    check("ddx_des", ddx_des, m);
    if (diagonal) D = D_diag;
    else arm.inertia(q, D);
    arm.jacobian_and_drift(q, dq, J, drift);
    if (measured) {
      if (dx_obj.is_none()) throw py::value_error("law (34) needs the measured task velocity dx");
      const VectorXd dx = dx_obj.cast<VectorXd>();
      check("dx", dx, m);
      de = dx - dx_des;
    } else {
      de = J * dq - dx_des;
    }
    if (!arm.pose) {
      e = x - x_des;
    } else {  // (p − p_d, log₃ of q ⊗ q̄_d), Robot.task_error
      e.head<3>() = x.head<3>() - x_des.head<3>();
      Eigen::Quaterniond a(x[6], x[3], x[4], x[5]), b(x_des[6], x_des[3], x_des[4], x_des[5]);
      const double ax = a.x(), ay = a.y(), az = a.z(), aw = a.w();
      const double bx = b.x(), by = b.y(), bz = b.z(), bw = b.w();
      Eigen::Quaterniond rel(aw * bw + ax * bx + ay * by + az * bz,
                             bw * ax - aw * bx - (ay * bz - az * by),
                             bw * ay - aw * by - (az * bx - ax * bz),
                             bw * az - aw * bz - (ax * by - ay * bx));
      e.tail<3>() = pin::quaternion::log3(rel);
    }
    Z = mu * e + de;                                             // (22)/(35)
    const double c = -rho / std::max(std::sqrt(Z.dot(Z)), sigma);  // γ = c Z, (33)
    VectorXd nu = (c * mu) * e + (c - mu) * de - drift + ddx_des;  // ν, typo fixed
    VectorXd ddq_cmd;
    if (posture) {
      VectorXd p = kp.cwiseProduct(q_rest - q) - kd.cwiseProduct(dq);
      ddq_cmd = with_posture(nu, p, t);
    } else {
      ddq_cmd = command(nu, t);
    }
    double dt = period;
    if (!(std::isnan(t_prev) || t <= t_prev || t - t_prev == period)) dt = t - t_prev;
    ddq_prev = (dq - dq_prev) / dt;                              // q̈(t − λ)
    if (filter_input == 2) h_hat = tau_prev - D * filter(ddq_prev);
    else h_hat = tau_prev - D * ddq_prev;                        // ĥ, (8)
    if (filter_input == 1) h_hat = filter(h_hat);
    VectorXd tau = D * ddq_cmd + h_hat;                          // (9)
    u = tau.cwiseQuotient(K);
    if (limited) u = u.cwiseMax(u_min).cwiseMin(u_max);         // Constraint 2.1
    dq_prev = dq;
    tau_prev = K.cwiseProduct(u);
    t_prev = t;
    return u;
  }

  void set_limits(const VectorXd &limits) {
    u_max = limits;
    u_min = -limits;
    limited = u_max.array().isFinite().any();
  }

 private:
  MatrixXd D, J;
  VectorXd drift, e, de;

  static void check(const char *name, const Eigen::Ref<const VectorXd> &v, int size) {
    if (v.size() != size)
      throw py::value_error(std::string(name) + " needs " + std::to_string(size) + " values, got " +
                            std::to_string(v.size()));
  }

  double damping_squared(const MatrixXd &A) const {
    if (!has_w0) return damping * damping;
    const double w = std::sqrt(std::max(A.determinant(), 0.0));
    return w >= w0 ? 0.0 : damping * damping * (1.0 - (w / w0) * (w / w0));
  }

  VectorXd dls_solve(const VectorXd &b) const {
    MatrixXd A = J * J.transpose();
    A.diagonal().array() += damping_squared(A);
    Eigen::LLT<MatrixXd> llt(A);
    VectorXd y = llt.info() == Eigen::Success ? VectorXd(llt.solve(b)) : VectorXd(A.lu().solve(b));
    return J.transpose() * y;
  }

  VectorXd command(const VectorXd &nu, double t) {
    switch (strategy) {
      case Strategy::inverse: {
        Eigen::PartialPivLU<MatrixXd> lu(J);
        const double rc = reciprocal_condition(J, lu);
        if (rc < rcond) raise_singular(rc, rcond, t);
        return lu.solve(nu);
      }
      case Strategy::transpose: return J.transpose() * nu;
      case Strategy::pinv: return minimum_norm(J, nu, rcond);
      case Strategy::dls: return dls_solve(nu);
    }
    return VectorXd();
  }

  // 𝒥 ν + (I − J# J) p, JacobianStrategy.with_posture
  VectorXd with_posture(const VectorXd &nu, const VectorXd &p, double t) {
    switch (strategy) {
      case Strategy::pinv: return p + minimum_norm(J, nu - J * p, rcond);
      case Strategy::dls: return p + dls_solve(nu - J * p);
      default: return command(nu, t) + (p - minimum_norm(J, J * p, 1e-15));
    }
  }
};

// --- the plant ----------------------------------------------------------------------------

class Plant {
 public:
  Arm arm;
  int n;
  VectorXd K, damping, Fs, Tc, Ta, Tw, Tp;
  int friction;  // 0 none, 1 tanh, 2 sign, 3 constant
  double vs;
  bool disturbed;

  Plant(Arm arm_, const VectorXd &K_, const VectorXd &damping_, const VectorXd &Fs_,
        const std::string &friction_, double vs_, const VectorXd &Tc_, const VectorXd &Ta_,
        const VectorXd &Tw_, const VectorXd &Tp_)
      : arm(std::move(arm_)), n(arm.n), K(K_), damping(damping_), Fs(Fs_), Tc(Tc_), Ta(Ta_), Tw(Tw_), Tp(Tp_), vs(vs_) {
    friction = !Fs.any() ? 0 : friction_ == "tanh" ? 1 : friction_ == "sign" ? 2 : 3;
    disturbed = Ta.any();
  }

  // q̈ = ABA(q, q̇, K u − h_p(q̇, t)) at the stage time t + δ (Plant's right-hand side)
  void derivative(const VectorXd &q, const VectorXd &dq, const VectorXd &Ku, double t, double delta,
                  VectorXd &ddq) {
    VectorXd tau = Ku - damping.cwiseProduct(dq) - Tc;
    if (friction == 1) tau -= Fs.cwiseProduct((dq.array() / vs).tanh().matrix());
    else if (friction == 2) tau -= Fs.cwiseProduct(dq.unaryExpr([](double v) { return double((v > 0) - (v < 0)); }));
    else if (friction == 3) tau -= Fs;
    if (disturbed)  // ω t + (ω δ + φ), as the Python plant evaluates it
      tau -= Ta.cwiseProduct((Tw * t + (Tw * delta + Tp)).array().sin().matrix());
    pin::aba(arm.model, arm.data, q, dq, tau, pin::Convention::LOCAL);
    ddq = arm.data.ddq;
  }

  // Plant.step: `steps` classical RK4 steps of h with the voltages u held; y = (q̇, q) in place.
  void step(Eigen::Ref<VectorXd> y, const CRef &u, double t, double h, int steps) {
    if (y.size() != 2 * n || u.size() != n)
      throw py::value_error("the plant needs " + std::to_string(n) + " voltages and a state of " +
                            std::to_string(2 * n) + " values");
    const VectorXd Ku = K.cwiseProduct(u);
    VectorXd k1a(n), k2a(n), k3a(n), k4a(n);
    VectorXd dq(n), q(n);
    for (int s = 0; s < steps; ++s) {
      const VectorXd dq0 = y.head(n), q0 = y.tail(n);
      derivative(q0, dq0, Ku, t, 0.0, k1a);
      const VectorXd k1v = dq0;
      dq = dq0 + 0.5 * h * k1a; q = q0 + 0.5 * h * k1v;
      derivative(q, dq, Ku, t, 0.5 * h, k2a);
      const VectorXd k2v = dq;
      dq = dq0 + 0.5 * h * k2a; q = q0 + 0.5 * h * k2v;
      derivative(q, dq, Ku, t, 0.5 * h, k3a);
      const VectorXd k3v = dq;
      dq = dq0 + h * k3a; q = q0 + h * k3v;
      derivative(q, dq, Ku, t, h, k4a);
      const VectorXd k4v = dq;
      const double w1 = h / 6.0, w2 = 2.0 * (h / 6.0);
      y.head(n) += w1 * k1a + w2 * k2a + w2 * k3a + w1 * k4a;
      y.tail(n) += w1 * k1v + w2 * k2v + w2 * k3v + w1 * k4v;
      t = t + h;
    }
  }
};

py::array_t<double> view(VectorXd &v, py::handle owner) {
  return py::array_t<double>({v.size()}, {sizeof(double)}, v.data(), owner);
}

py::array_t<double> view(MatrixXd &M, py::handle owner) {  // column-major (order, n)
  return py::array_t<double>({M.rows(), M.cols()}, {sizeof(double), sizeof(double) * M.rows()},
                             M.data(), owner);
}

}  // namespace

PYBIND11_MODULE(_kernel, mod) {
  mod.doc() = "The compiled hot loop of tdbs: TDC-backstepping step and RK4 plant (see tdbs/kernel.py).";
#ifdef TDBS_KERNEL_SOURCE
  mod.attr("SOURCE_SHA256") = TDBS_KERNEL_SOURCE;  // of tdbs/_kernel.cpp, set by setup.py
#else
  mod.attr("SOURCE_SHA256") = py::none();
#endif
  py::class_<Arm>(mod, "Arm")
      .def(py::init<const py::list &, const VectorXd &, const Eigen::Vector3d &, int, const RowMatrix4 &,
                    const std::vector<int> &, bool>())
      .def("inertia", [](Arm &a, const CRef &q) { MatrixXd D; a.inertia(q, D); return D; })
      .def("jacobian_and_drift", [](Arm &a, const CRef &q, const CRef &dq) {
        MatrixXd J(a.m, a.n);
        VectorXd d(a.m);
        a.jacobian_and_drift(q, dq, J, d);
        return py::make_tuple(J, d);
      });
  py::class_<TDC>(mod, "TDC")
      .def(py::init<Arm, double, double, double, double, const std::string &, double, double, py::object, bool,
                    const VectorXd &, const VectorXd &, bool, const VectorXd &, const VectorXd &, const VectorXd &,
                    int, const VectorXd &, const VectorXd &>())
      .def("step", &TDC::step, py::arg("t"), py::arg("q"), py::arg("dq"), py::arg("x"), py::arg("x_des"),
           py::arg("dx_des"), py::arg("ddx_des"), py::arg("dx") = py::none())
      .def("set_diagonal", &TDC::set_diagonal)
      .def("set_limits", &TDC::set_limits)
      .def_property_readonly("dq_prev", [](py::object self) { return view(self.cast<TDC &>().dq_prev, self); })
      .def_property_readonly("tau_prev", [](py::object self) { return view(self.cast<TDC &>().tau_prev, self); })
      .def_property_readonly("ddq_prev", [](py::object self) { return view(self.cast<TDC &>().ddq_prev, self); })
      .def_property_readonly("filter_z", [](py::object self) { return view(self.cast<TDC &>().filter.z, self); })
      .def_readwrite("t_prev", &TDC::t_prev)
      .def_property("u", [](TDC &c) { return VectorXd(c.u); }, [](TDC &c, const VectorXd &v) { c.u = v; })
      .def_property("Z", [](TDC &c) { return VectorXd(c.Z); }, [](TDC &c, const VectorXd &v) { c.Z = v; })
      .def_property("h_hat", [](TDC &c) { return VectorXd(c.h_hat); },
                    [](TDC &c, const VectorXd &v) { c.h_hat = v; });
  py::class_<Plant>(mod, "Plant")
      .def(py::init<Arm, const VectorXd &, const VectorXd &, const VectorXd &, const std::string &, double,
                    const VectorXd &, const VectorXd &, const VectorXd &, const VectorXd &>())
      .def("step", &Plant::step, py::arg("y").noconvert(), py::arg("u"), py::arg("t"), py::arg("h"),
           py::arg("steps") = 1);
}
