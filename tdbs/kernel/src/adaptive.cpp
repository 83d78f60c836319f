// The Slotine–Li adaptive law of tdbs/control/adaptive.py (SlotineLiAdaptive._step), line by
// line (the reference; tests/kernel/test_task_laws.py checks it against it): the reference
// velocities through 𝒥(Ĵ), the regressor Y(q, q̇, q̇_r, q̈_r) of the links (by polarisation,
// from regressor.cpp's torque regressor) and the drives, the command K̂ u = Y â − K_D s, the
// update â ← â − dt Γ Yᵀ s and the projection on the physically consistent set. Γ and â₀
// come resolved from Python. Eigen only.

#include <Eigen/Eigenvalues>
#include <cmath>

#include "kernel.hpp"

namespace tdbs {

namespace {

const double NaN = std::numeric_limits<double>::quiet_NaN();

// J(π) of tdbs.identify.consistency.pseudo_inertia, π = (m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)
Eigen::Matrix4d pseudo_inertia(const Eigen::Ref<const VectorXd> &p) {
  Eigen::Matrix3d I;
  I << p[4], p[5], p[7], p[5], p[6], p[8], p[7], p[8], p[9];
  Eigen::Matrix4d J;
  J.topLeftCorner<3, 3>() = 0.5 * I.trace() * Eigen::Matrix3d::Identity() - I;
  J.block<3, 1>(0, 3) = p.segment<3>(1);
  J.block<1, 3>(3, 0) = p.segment<3>(1).transpose();
  J(3, 3) = p[0];
  return J;
}

// π of J, consistency.from_pseudo_inertia
void from_pseudo_inertia(const Eigen::Matrix4d &J, Eigen::Ref<VectorXd> p) {
  const Eigen::Matrix3d sigma = J.topLeftCorner<3, 3>();
  const Eigen::Matrix3d I = sigma.trace() * Eigen::Matrix3d::Identity() - sigma;
  p << J(3, 3), J(0, 3), J(1, 3), J(2, 3), I(0, 0), I(0, 1), I(1, 1), I(0, 2), I(1, 2), I(2, 2);
}

class AdaptiveLaw : public TaskLaw {
 public:
  AdaptiveLaw(const ArmDescription &a, const TaskSettings &settings) : TaskLaw(a, settings) {
    initial = s.values.at("initial_estimate");
    size = int(initial.size());
    Gamma = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic,
                                           Eigen::RowMajor>>(s.values.at("gamma").data(),
                                                             size, size);
    estimate = initial;
    k_damping = VectorXd::Ones(n);
    sliding = VectorXd::Zero(n);
  }
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override {
    u = u0;
    estimate = initial;
    MatrixXd D(n, n);
    arm.inertia(q, D);
    k_damping = s.value("k_s") * D.diagonal();
    sliding.setZero();
    t_prev = NaN;
  }
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    const double lam = s.value("surface_gain");
    const VectorXd v = dx_des - lam * e;
    const VectorXd dq_r = s.posture ? s.map.with_posture(J, v, s.kp_post * (s.q_rest - q), t)
                                    : s.map.command(J, v, t);
    VectorXd along;
    arm.drift_along(q, dq, dq_r, along);
    const VectorXd ddq_r = s.map.command(J, ddx_des - lam * de - along, t);
    const VectorXd s_now = dq - dq_r;
    regressor(q, dq, dq_r, ddq_r);
    u = voltage(Y * estimate - k_damping.cwiseProduct(s_now));
    const double step = dt(t);
    estimate = estimate - step * (Gamma * (Y.transpose() * s_now));
    project();
    sliding = s_now;
    t_prev = t;
    return u;
  }
  const MatrixXd &regressor_at(const CRef &q, const CRef &dq, const VectorXd &dq_r,
                               const VectorXd &ddq_r) {
    regressor(q, dq, dq_r, ddq_r);
    return Y;
  }
  MemoryFields memory_fields() override {
    return {{{"u", &u}, {"estimate", &estimate}, {"k_damping", &k_damping}, {"s", &sliding}},
            {},
            {{"t_prev", &t_prev}}};
  }

 private:
  VectorXd initial, estimate, k_damping, sliding;
  MatrixXd Gamma, Y, R;
  int size = 0;

  // SlotineLiAdaptive.regressor: D q̈_r + C(q̇) q̇_r + G = ¼ R(q, q̇ + q̇_r, 4 q̈_r)
  // − ¼ R(q, q̇ − q̇_r, 0) + R(q, 0, 0), and the drive columns I_a, B_v, F_s, c
  void regressor(const CRef &q, const CRef &dq, const VectorXd &dq_r, const VectorXd &ddq_r) {
    const VectorXd zero = VectorXd::Zero(n);
    Y = MatrixXd::Zero(n, size);
    auto links = Y.leftCols(10 * n);
    arm.torque_regressor(q, dq + dq_r, 4.0 * ddq_r, R);
    links += 0.25 * R;
    arm.torque_regressor(q, dq - dq_r, zero, R);
    links -= 0.25 * R;
    arm.torque_regressor(q, zero, zero, R);
    links += R;
    const PlantSettings &d = s.drives;
    const int start = 10 * n;
    for (int i = 0; i < n; ++i) {
      double shape = 0.0;  // "constant": the c column carries it
      if (d.friction == 1) shape = std::tanh(dq[i] / d.vs);
      else if (d.friction == 2) shape = double((dq[i] > 0) - (dq[i] < 0));
      Y(i, start + i) = ddq_r[i];
      Y(i, start + n + i) = dq_r[i];
      Y(i, start + 2 * n + i) = shape;
      Y(i, start + 3 * n + i) = 1.0;
    }
  }

  // project_consistent: each link's pseudo-inertia made positive semidefinite (its negative
  // eigenvalues set to 0), I_a, B_v, F_s clipped at 0
  void project() {
    for (int j = 0; j < n; ++j) {
      auto p = estimate.segment(10 * j, 10);
      const Eigen::Matrix4d J4 = pseudo_inertia(p);
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(J4);
      if (eig.eigenvalues()[0] < 0.0) {
        const Eigen::Vector4d w = eig.eigenvalues().cwiseMax(0.0);
        const Eigen::Matrix4d V = eig.eigenvectors();
        from_pseudo_inertia(V * w.asDiagonal() * V.transpose(), p);
      }
    }
    auto drives = estimate.segment(10 * n, 3 * n);  // I_a, B_v, F_s (DRIVE's first three)
    drives = drives.cwiseMax(0.0);
  }
};

}  // namespace

std::unique_ptr<TaskLaw> make_adaptive(const ArmDescription &arm, const TaskSettings &settings) {
  return std::make_unique<AdaptiveLaw>(arm, settings);
}

MatrixXd adaptive_regressor(TaskLaw &law, const CRef &q, const CRef &dq, const CRef &dq_r,
                            const CRef &ddq_r) {
  auto *adaptive = dynamic_cast<AdaptiveLaw *>(&law);
  if (adaptive == nullptr) throw std::invalid_argument("not the adaptive law: no regressor");
  return adaptive->regressor_at(q, dq, dq_r, ddq_r);
}

}  // namespace tdbs
