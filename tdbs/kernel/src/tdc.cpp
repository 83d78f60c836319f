// The controller step of laws (34)/(36) (tdbs/control/tdc_backstepping.py, the reference):
// every Jacobian strategy of tdbs/control/jacobian.py, the null-space posture term and the
// low-pass filter of the time-delay estimate. Equations are cited as in the Python modules.

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

void Arm::inertia(const CRef &q, MatrixXd &D) {
  pin::crba(model, data, q, pin::Convention::LOCAL);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  D = data.M;
}

void Arm::jacobian_and_drift(const CRef &q, const CRef &dq, MatrixXd &J, VectorXd &drift) {
  pin::forwardKinematics(model, data, q, dq, VectorXd::Zero(n));
  pin::computeJointJacobians(model, data);
  J6.setZero();
  pin::getFrameJacobian(model, data, frame, pin::LOCAL_WORLD_ALIGNED, J6);
  pin::Motion a =
      pin::getFrameClassicalAcceleration(model, data, frame, pin::LOCAL_WORLD_ALIGNED);
  const auto vec = a.toVector();
  for (int i = 0; i < m; ++i) {
    J.row(i) = J6.row(rows[i]);
    drift[i] = vec[rows[i]];
  }
}

namespace {

// The same SingularJacobian as the Python strategy's, made by tdbs.control.jacobian itself.
[[noreturn]] void raise_singular(double rcond, double limit, double t) {
  py::object exc = py::module_::import("tdbs.control.jacobian").attr("singular_jacobian")(rcond, limit, t);
  PyErr_SetObject(reinterpret_cast<PyObject *>(Py_TYPE(exc.ptr())), exc.ptr());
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

}  // namespace

TDC::TDC(Arm arm_, const py::dict &s)
    : arm(std::move(arm_)), n(arm.n), m(arm.m), mu(s["mu"].cast<double>()),
      sigma(s["sigma"].cast<double>()), rho(s["rho"].cast<double>()),
      period(s["period"].cast<double>()), rcond(s["rcond"].cast<double>()),
      damping(s["damping"].cast<double>()), has_w0(!s["w0"].is_none()),
      measured(s["measured"].cast<bool>()), diagonal_mode(s["diagonal"].cast<bool>()),
      diagonal_given(!s["inertia_diagonal"].is_none()), posture(s["posture"].cast<bool>()),
      K(s["K"].cast<VectorXd>()), u_max(s["u_max"].cast<VectorXd>()), kp(s["kp"].cast<VectorXd>()),
      kd(s["kd"].cast<VectorXd>()), q_rest(s["q_rest"].cast<VectorXd>()),
      filter_input(s["filter_input"].cast<int>()) {
  const auto name = s["strategy"].cast<std::string>();
  if (name == "inverse") strategy = Strategy::inverse;
  else if (name == "transpose") strategy = Strategy::transpose;
  else if (name == "pinv") strategy = Strategy::pinv;
  else if (name == "dls") strategy = Strategy::dls;
  else throw std::invalid_argument("strategy " + name + " is not in the compiled kernel");
  w0 = has_w0 ? s["w0"].cast<double>() : 0.0;
  u_min = -u_max;
  limited = u_max.array().isFinite().any();
  if (filter_input)
    filter = LowPass(s["filter_b"].cast<VectorXd>(), s["filter_a"].cast<VectorXd>(), n);
  dq_prev = tau_prev = ddq_prev = u = h_hat = VectorXd::Zero(n);
  diag = diagonal_given ? s["inertia_diagonal"].cast<VectorXd>() : VectorXd::Zero(n);
  Z = VectorXd::Zero(m);
  D.resize(n, n);
  J.resize(m, n);
  drift.resize(m);
  e.resize(m);
  de.resize(m);
}

// TDCBackstepping.reset: the memory of Eq. (8) at rest, u₀ applied before the start.
void TDC::reset(const CRef &q, const CRef &dq, const CRef &u0) {
  u = u0;
  dq_prev = dq;
  tau_prev = K.cwiseProduct(u0);
  ddq_prev.setZero();
  if (filter_input) filter.z.setZero();
  t_prev = std::numeric_limits<double>::quiet_NaN();
  if (diagonal_mode && !diagonal_given) {
    arm.inertia(q, D);
    diag = D.diagonal();
  }
}

// TDCBackstepping's law: (34)/(36) with the time-delay estimate (8) and (9).
VectorXd TDC::step(double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                   const CRef &dx_des, const CRef &ddx_des, const CRef &dx, bool has_dx,
                   const CRef &u_applied, bool has_applied) {
  if (has_applied) tau_prev = K.cwiseProduct(u_applied);  // K̂ u(t − λ) of what was applied
  if (diagonal_mode) D = diag.asDiagonal();
  else arm.inertia(q, D);
  arm.jacobian_and_drift(q, dq, J, drift);
  if (measured) {
    if (!has_dx) throw py::value_error("law (34) needs the measured task velocity dx");
    de = dx - dx_des;
  } else {
    de = J * dq - dx_des;
  }
  if (!arm.pose) {
    e = x - x_des;
  } else {  // (p − p_d, log₃ of q ⊗ q̄_d), Robot.task_error
    e.head<3>() = x.head<3>() - x_des.head<3>();
    const double ax = x[3], ay = x[4], az = x[5], aw = x[6];
    const double bx = x_des[3], by = x_des[4], bz = x_des[5], bw = x_des[6];
    Eigen::Quaterniond rel(aw * bw + ax * bx + ay * by + az * bz,
                           bw * ax - aw * bx - (ay * bz - az * by),
                           bw * ay - aw * by - (az * bx - ax * bz),
                           bw * az - aw * bz - (ax * by - ay * bx));
    e.tail<3>() = pin::quaternion::log3(rel);
  }
  Z = mu * e + de;                                                 // (22)/(35)
  const double c = -rho / std::max(std::sqrt(Z.dot(Z)), sigma);    // γ = c Z, (33)
  VectorXd nu = (c * mu) * e + (c - mu) * de - drift + ddx_des;    // ν, typo fixed
  VectorXd ddq_cmd;
  if (posture) {
    VectorXd p = kp.cwiseProduct(q_rest - q) - kd.cwiseProduct(dq);
    ddq_cmd = with_posture(nu, p, t);
  } else {
    ddq_cmd = command(nu, t);
  }
  double dt = period;
  if (!(std::isnan(t_prev) || t <= t_prev || t - t_prev == period)) dt = t - t_prev;
  ddq_prev = (dq - dq_prev) / dt;                                  // q̈(t − λ)
  if (filter_input == 2) h_hat = tau_prev - D * filter(ddq_prev);
  else h_hat = tau_prev - D * ddq_prev;                            // ĥ, (8)
  if (filter_input == 1) h_hat = filter(h_hat);
  VectorXd tau = D * ddq_cmd + h_hat;                              // (9)
  u = tau.cwiseQuotient(K);
  if (limited) u = u.cwiseMax(u_min).cwiseMin(u_max);             // Constraint 2.1
  dq_prev = dq;
  tau_prev = K.cwiseProduct(u);
  t_prev = t;
  return u;
}

double TDC::damping_squared(const MatrixXd &A) const {
  if (!has_w0) return damping * damping;
  const double w = std::sqrt(std::max(A.determinant(), 0.0));
  return w >= w0 ? 0.0 : damping * damping * (1.0 - (w / w0) * (w / w0));
}

VectorXd TDC::dls_solve(const VectorXd &b) const {
  MatrixXd A = J * J.transpose();
  A.diagonal().array() += damping_squared(A);
  Eigen::LLT<MatrixXd> llt(A);
  VectorXd y = llt.info() == Eigen::Success ? VectorXd(llt.solve(b)) : VectorXd(A.lu().solve(b));
  return J.transpose() * y;
}

VectorXd TDC::command(const VectorXd &nu, double t) {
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
VectorXd TDC::with_posture(const VectorXd &nu, const VectorXd &p, double t) {
  switch (strategy) {
    case Strategy::pinv: return p + minimum_norm(J, nu - J * p, rcond);
    case Strategy::dls: return p + dls_solve(nu - J * p);
    default: return command(nu, t) + (p - minimum_norm(J, J * p, 1e-15));
  }
}

}  // namespace tdbs
