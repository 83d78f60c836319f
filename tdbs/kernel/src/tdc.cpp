// The controller step of laws (34)/(36) (tdbs/control/tdc_python.py, the reference):
// every Jacobian strategy of tdbs/control/jacobian.py, the null-space posture term and the
// low-pass filter of the time-delay estimate. Equations are cited as in the Python modules.
// Eigen only: the model terms come from the Arm (model_terms.cpp).

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

namespace {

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

TDC::TDC(const ArmDescription &arm_description, const TDCSettings &settings)
    : arm(arm_description), s(settings), n(arm.n), m(arm.m) {
  u_min = -s.u_max;
  limited = s.u_max.array().isFinite().any();
  if (s.filter_input) filter = LowPass(s.filter_b, s.filter_a, n);
  dq_prev = tau_prev = ddq_prev = u = h_hat = VectorXd::Zero(n);
  diag = s.diagonal_given ? s.inertia_diagonal : VectorXd::Zero(n);
  Z = VectorXd::Zero(m);
  D.resize(n, n);
  J.resize(m, n);
  drift.resize(m);
  e.resize(m);
  de.resize(m);
}

// TDCBackstepping._reset: the memory of Eq. (8) at rest, u₀ applied before the start.
void TDC::reset(const CRef &q, const CRef &dq, const CRef &u0) {
  u = u0;
  dq_prev = dq;
  tau_prev = s.K.cwiseProduct(u0);
  ddq_prev.setZero();
  if (s.filter_input) filter.z.setZero();
  t_prev = std::numeric_limits<double>::quiet_NaN();
  if (s.diagonal && !s.diagonal_given) {
    arm.inertia(q, D);
    diag = D.diagonal();
  }
}

// PythonLaw.step (tdbs/control/tdc_python.py): laws (34)/(36) with the time-delay estimate (8) and (9).
VectorXd TDC::step(double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                   const CRef &dx_des, const CRef &ddx_des, const CRef &dx, const CRef &u_applied,
                   bool has_applied) {
  if (has_applied) tau_prev = s.K.cwiseProduct(u_applied);  // K̂ u(t − λ) of what was applied
  if (s.diagonal) D = diag.asDiagonal();
  else arm.inertia(q, D);
  arm.jacobian_and_drift(q, dq, J, drift);
  if (s.measured) de = dx - dx_des;  // dx is there: tdbs.control.Controller.step checked
  else de = J * dq - dx_des;
  if (!arm.pose) e = x - x_des;
  else arm.pose_error(x, x_des, e);
  Z = s.mu * e + de;                                                   // (22)/(35)
  const double c = -s.rho / std::max(std::sqrt(Z.dot(Z)), s.sigma);    // γ = c Z, (33)
  VectorXd nu = (c * s.mu) * e + (c - s.mu) * de - drift + ddx_des;    // ν, typo fixed
  VectorXd ddq_cmd;
  if (s.posture) {
    VectorXd p = s.kp.cwiseProduct(s.q_rest - q) - s.kd.cwiseProduct(dq);
    ddq_cmd = with_posture(nu, p, t);
  } else {
    ddq_cmd = command(nu, t);
  }
  double dt = s.period;
  if (!(std::isnan(t_prev) || t <= t_prev || t - t_prev == s.period)) dt = t - t_prev;
  ddq_prev = (dq - dq_prev) / dt;                                      // q̈(t − λ)
  if (s.filter_input == 2) h_hat = tau_prev - D * filter(ddq_prev);
  else h_hat = tau_prev - D * ddq_prev;                                // ĥ, (8)
  if (s.filter_input == 1) h_hat = filter(h_hat);
  VectorXd tau = D * ddq_cmd + h_hat;                                  // (9)
  u = tau.cwiseQuotient(s.K);
  if (limited) u = u.cwiseMax(u_min).cwiseMin(s.u_max);               // Constraint 2.1
  dq_prev = dq;
  tau_prev = s.K.cwiseProduct(u);
  t_prev = t;
  return u;
}

double TDC::damping_squared(const MatrixXd &A) const {
  if (!s.has_w0) return s.damping * s.damping;
  const double w = std::sqrt(std::max(A.determinant(), 0.0));
  return w >= s.w0 ? 0.0 : s.damping * s.damping * (1.0 - (w / s.w0) * (w / s.w0));
}

VectorXd TDC::dls_solve(const VectorXd &b) const {
  MatrixXd A = J * J.transpose();
  A.diagonal().array() += damping_squared(A);
  Eigen::LLT<MatrixXd> llt(A);
  VectorXd y = llt.info() == Eigen::Success ? VectorXd(llt.solve(b)) : VectorXd(A.lu().solve(b));
  return J.transpose() * y;
}

VectorXd TDC::command(const VectorXd &nu, double t) {
  switch (s.strategy) {
    case Strategy::inverse: {
      Eigen::PartialPivLU<MatrixXd> lu(J);
      const double rc = reciprocal_condition(J, lu);
      if (rc < s.rcond) throw Singular(rc, s.rcond, t);
      return lu.solve(nu);
    }
    case Strategy::transpose: return J.transpose() * nu;
    case Strategy::pinv: return minimum_norm(J, nu, s.rcond);
    case Strategy::dls: return dls_solve(nu);
  }
  return VectorXd();
}

// 𝒥 ν + (I − J# J) p, JacobianStrategy.with_posture
VectorXd TDC::with_posture(const VectorXd &nu, const VectorXd &p, double t) {
  switch (s.strategy) {
    case Strategy::pinv: return p + minimum_norm(J, nu - J * p, s.rcond);
    case Strategy::dls: return p + dls_solve(nu - J * p);
    default: return command(nu, t) + (p - minimum_norm(J, J * p, 1e-15));
  }
}

}  // namespace tdbs
