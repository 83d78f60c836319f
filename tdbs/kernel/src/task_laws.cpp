// The task-space competitors of the paper's law, compiled: TaskLaw's plumbing
// (tdbs/control/task_law.py) and four laws, each the Python module's step line by line
// (the reference; tests/kernel/test_task_laws.py checks them against it):
//   TDCLaw      classical time-delay control, tdbs/control/tdc.py
//   TDEASMC     TDE with an adaptive sliding-mode gain, tdbs/control/tde_asmc.py
//   ADRCLaw     linear ADRC with a discrete ESO per task axis, tdbs/control/adrc.py
//   STSMCLaw    super-twisting sliding mode on computed torque, tdbs/control/stsmc.py
// Eigen only: the model terms come from the Arm (model_terms.cpp, dynamics.cpp).

#include <cmath>

#include "kernel.hpp"

namespace tdbs {

namespace {

const double NaN = std::numeric_limits<double>::quiet_NaN();

VectorXd sign_of(const VectorXd &v) {
  return v.unaryExpr([](double x) { return double((x > 0) - (x < 0)); });
}

}  // namespace

TaskLaw::TaskLaw(const ArmDescription &arm_description, const TaskSettings &settings)
    : arm(arm_description), s(settings), n(arm.n), m(arm.m) {
  u = VectorXd::Zero(n);
  h_hat = VectorXd::Constant(n, NaN);
  J.resize(m, n);
  drift.resize(m);
  e.resize(m);
  de.resize(m);
}

// TaskSpaceLaw._errors: (Ĵ, dĴ/dt·q̇, e, ė)
void TaskLaw::errors(const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                     const CRef &dx_des, const CRef &dx) {
  arm.jacobian_and_drift(q, dq, J, drift);
  if (!arm.pose) e = x - x_des;
  else arm.pose_error(x, x_des, e);
  if (s.measured) de = dx - dx_des;
  else de = J * dq - dx_des;
}

// TaskSpaceLaw._joint_acceleration: 𝒥(Ĵ) a (+ the null-space posture term)
VectorXd TaskLaw::joint_acceleration(const VectorXd &a, const CRef &q, const CRef &dq,
                                     double t) const {
  if (s.posture) {
    const VectorXd p = s.kp_post * (s.q_rest - q) - s.kd_post * dq;
    return s.map.with_posture(J, a, p, t);
  }
  return s.map.command(J, a, t);
}

// TaskSpaceLaw._voltage: u = τ / K̂ (Eq. 47), within ±û_max (Constraint 2.1)
VectorXd TaskLaw::voltage(const VectorXd &tau) const {
  VectorXd out = tau.cwiseQuotient(s.K);
  if (s.limited) out = out.cwiseMax(-s.u_max).cwiseMin(s.u_max);
  return out;
}

VectorXd TaskLaw::estimated_h(const CRef &q, const CRef &dq, double t) {
  const PlantSettings &d = s.drives;
  VectorXd out;
  arm.coriolis_gravity(q, dq, out);
  VectorXd friction;
  if (d.friction == 1) friction = d.Fs.cwiseProduct((dq.array() / d.vs).tanh().matrix());
  else if (d.friction == 2) friction = d.Fs.cwiseProduct(sign_of(dq));
  else friction = d.Fs;
  VectorXd passive = d.damping.cwiseProduct(dq) + friction;
  if (d.Td_constant.any() || d.Td_amplitude.any())
    passive += d.Td_constant + d.Td_amplitude.cwiseProduct(
                                   (d.Td_omega * t + d.Td_phase).array().sin().matrix());
  return out + passive;
}

double TaskLaw::dt(double t) const {
  return std::isnan(t_prev) || t <= t_prev ? s.period : t - t_prev;
}

TaskMemory TaskLaw::memory() {
  TaskMemory out;
  const MemoryFields f = memory_fields();
  for (const auto &[name, v] : f.vectors) out.vectors[name] = *v;
  for (const auto &[name, a] : f.matrices) out.matrices[name] = *a;
  for (const auto &[name, x] : f.scalars) out.scalars[name] = *x;
  return out;
}

void TaskLaw::restore(const TaskMemory &memory) {
  const MemoryFields f = memory_fields();
  for (const auto &[name, v] : f.vectors) *v = memory.vectors.at(name);
  for (const auto &[name, a] : f.matrices) *a = memory.matrices.at(name);
  for (const auto &[name, x] : f.scalars) *x = memory.scalars.at(name);
}

namespace {

// tdc.py and tde_asmc.py share the time-delay estimate with a constant M̄ (TimeDelayEstimator
// of tdbs/control/tdc_python.py) and M̄ = β diag D̂(q₀) or the given diagonal.
class TimeDelayLaw : public TaskLaw {
 public:
  TimeDelayLaw(const ArmDescription &a, const TaskSettings &settings) : TaskLaw(a, settings) {
    has_estimate = true;
    M_bar = VectorXd::Ones(n);
    dq_prev = tau_prev = ddq_prev = h_hat = VectorXd::Zero(n);
  }
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override {
    u = u0;
    const VectorXd &given = s.values.at("inertia_diagonal");
    if (given.size()) {
      M_bar = given;
    } else {
      MatrixXd D(n, n);
      arm.inertia(q, D);
      M_bar = s.value("inertia_scale") * D.diagonal();
    }
    dq_prev = dq;
    tau_prev = s.K.cwiseProduct(u0);
    ddq_prev.setZero();
    t_prev = NaN;
  }
  MemoryFields memory_fields() override {
    return {{{"u", &u}, {"M_bar", &M_bar}, {"_tde.dq_prev", &dq_prev},
             {"_tde.tau_prev", &tau_prev}, {"_tde.ddq_prev", &ddq_prev}},
            {},
            {{"t_prev", &t_prev}}};
  }

 protected:
  VectorXd M_bar, dq_prev, tau_prev, ddq_prev;
  // K̂ u(t − λ) − M̄ q̈(t − λ), the command K̂ u = M̄ q̈_cmd + ĥ and the memory for the next
  VectorXd estimate_and_command(const CRef &dq, const VectorXd &ddq_cmd, double step) {
    ddq_prev = (dq - dq_prev) / step;
    h_hat = tau_prev - M_bar.cwiseProduct(ddq_prev);
    const VectorXd out = voltage(M_bar.cwiseProduct(ddq_cmd) + h_hat);
    dq_prev = dq;
    tau_prev = s.K.cwiseProduct(out);
    return out;
  }
};

// TimeDelayControl._step (tdc.py)
class TDCLaw : public TimeDelayLaw {
 public:
  using TimeDelayLaw::TimeDelayLaw;
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    if (has_applied) tau_prev = s.K.cwiseProduct(u_applied);
    const VectorXd a = ddx_des - s.value("kd") * de - s.value("kp") * e - drift;
    const VectorXd ddq_cmd = joint_acceleration(a, q, dq, t);
    u = estimate_and_command(dq, ddq_cmd, dt(t));
    t_prev = t;
    return u;
  }
};

// TDEAdaptiveSlidingMode._step (tde_asmc.py) with adapt_gain
class TDEASMC : public TimeDelayLaw {
 public:
  TDEASMC(const ArmDescription &a, const TaskSettings &settings) : TimeDelayLaw(a, settings) {
    gain = VectorXd::Constant(m, s.value("gain_min"));
    integral = sliding = VectorXd::Zero(m);
  }
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override {
    TimeDelayLaw::reset(q, dq, u0);
    gain = VectorXd::Constant(m, s.value("gain_min"));
    integral.setZero();
    sliding.setZero();
  }
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    if (has_applied) tau_prev = s.K.cwiseProduct(u_applied);
    const double step = dt(t), kp = s.value("kp"), kd = s.value("kd");
    const bool first = std::isnan(t_prev);
    if (!first) integral = integral + e * step;  // ∫e dt, the rectangle rule
    sliding = de + kd * e + kp * integral;       // s
    if (!first) {                                // K̇ of Baek et al., explicit Euler
      const double alpha = s.value("alpha"), eps = s.value("epsilon");
      const double floor = s.value("gain_min");
      for (int i = 0; i < m; ++i) {
        const double size = std::abs(sliding[i]);
        const double rate = (size > eps ? size : -(eps * eps) / std::max(size, 1e-300)) / alpha;
        gain[i] = std::max(gain[i] + rate * step, floor);
      }
    }
    const VectorXd a =
        ddx_des - kd * de - kp * e - gain.cwiseProduct(sign_of(sliding)) - drift;
    const VectorXd ddq_cmd = joint_acceleration(a, q, dq, t);
    u = estimate_and_command(dq, ddq_cmd, step);
    t_prev = t;
    return u;
  }
  MemoryFields memory_fields() override {
    MemoryFields f = TimeDelayLaw::memory_fields();
    f.vectors.insert(f.vectors.end(), {{"gain", &gain}, {"integral", &integral}, {"s", &sliding}});
    return f;
  }

 private:
  VectorXd gain, integral, sliding;
};

// ActiveDisturbanceRejection._step (adrc.py) with ExtendedStateObserver.update
class ADRCLaw : public TaskLaw {
 public:
  ADRCLaw(const ArmDescription &a, const TaskSettings &settings) : TaskLaw(a, settings) {
    const VectorXd &phi = s.values.at("Phi");
    Phi = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(phi.data());
    Gamma = s.values.at("Gamma");
    L = s.values.at("L");
    clear();
  }
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override {
    u = u0;
    clear();
  }
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    if (started == 0.0) {  // z = (e, ė, 0)
      z.row(0) = e.transpose();
      z.row(1) = de.transpose();
      z.row(2).setZero();
      started = 1.0;
    } else {  // B₀ u applied over the last period, then predict and correct
      const VectorXd applied = has_applied ? VectorXd(u_applied) : u;
      const VectorXd w = J_prev * D_prev.lu().solve(s.K.cwiseProduct(applied));
      MatrixXd next = Phi * z + Gamma * (w - ddx_des_prev).transpose();
      next += L * (e.transpose() - next.row(0));
      z = next;
    }
    const VectorXd w = ddx_des - z.row(2).transpose() - s.value("kp") * z.row(0).transpose() -
                       s.value("kd") * z.row(1).transpose();
    MatrixXd D(n, n);
    arm.inertia(q, D);
    const VectorXd ddq_cmd = joint_acceleration(w, q, dq, t);
    u = voltage(D * ddq_cmd);
    J_prev = J;
    D_prev = D;
    ddx_des_prev = ddx_des;
    t_prev = t;
    return u;
  }
  MemoryFields memory_fields() override {
    return {{{"u", &u}, {"ddx_des_prev", &ddx_des_prev}},
            {{"J_prev", &J_prev}, {"D_prev", &D_prev}, {"_eso.z", &z}},
            {{"t_prev", &t_prev}, {"started", &started}}};
  }

 private:
  Eigen::Matrix3d Phi;
  Eigen::Vector3d Gamma, L;
  MatrixXd z, J_prev, D_prev;
  VectorXd ddx_des_prev;
  double started = 0.0;  // the observer has its first measurement (a flag, 0 or 1)
  void clear() {
    z = MatrixXd::Zero(3, m);
    J_prev = MatrixXd::Zero(m, n);
    D_prev = MatrixXd::Identity(n, n);
    ddx_des_prev = VectorXd::Zero(m);
    started = 0.0;
    t_prev = NaN;
  }
};

// SuperTwistingSlidingMode._step (stsmc.py) with SuperTwisting.step
class STSMCLaw : public TaskLaw {
 public:
  STSMCLaw(const ArmDescription &a, const TaskSettings &settings) : TaskLaw(a, settings) {
    v = sliding = VectorXd::Zero(m);
  }
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override {
    u = u0;
    v.setZero();
    sliding.setZero();
    t_prev = NaN;
  }
  VectorXd command(const Period &p) override {
    const auto &[t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied] = p;
    const double c = s.value("c");
    sliding = de + c * e;
    const double step = dt(t);
    const VectorXd sign = sign_of(sliding);
    const VectorXd v_st = v - (s.value("k1") * sliding.cwiseAbs().cwiseSqrt()).cwiseProduct(sign);
    v = v - s.value("k2") * sign * step;
    const VectorXd a = ddx_des - c * de + v_st - drift;
    const VectorXd ddq_cmd = joint_acceleration(a, q, dq, t);
    MatrixXd D(n, n);
    arm.inertia(q, D);
    u = voltage(D * ddq_cmd + estimated_h(q, dq, t));
    t_prev = t;
    return u;
  }
  MemoryFields memory_fields() override {
    return {{{"u", &u}, {"s", &sliding}, {"_twisting.v", &v}}, {}, {{"t_prev", &t_prev}}};
  }

 private:
  VectorXd v, sliding;
};

}  // namespace

std::unique_ptr<TaskLaw> make_task_law(const std::string &kind, const ArmDescription &arm,
                                       const TaskSettings &settings) {
  if (kind == "tdc") return std::make_unique<TDCLaw>(arm, settings);
  if (kind == "tde_asmc") return std::make_unique<TDEASMC>(arm, settings);
  if (kind == "adrc") return std::make_unique<ADRCLaw>(arm, settings);
  if (kind == "stsmc") return std::make_unique<STSMCLaw>(arm, settings);
  if (kind == "adaptive") return make_adaptive(arm, settings);
  if (auto baseline = make_baseline(kind, arm, settings)) return baseline;
  throw std::invalid_argument("the task-space law " + kind + " is not in the compiled kernel");
}

}  // namespace tdbs
