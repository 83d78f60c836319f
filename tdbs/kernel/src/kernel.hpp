// The optional compiled backend of tdbs: the declarations its translation units share.
//
// tdbs's Python code (tdbs/control/tdc_python.py, tdbs/sim/rk4.py) is the reference;
// this backend computes the same law and the same RK4 for the arms it supports, and is tested
// against the Python code to 1e-12 (tests/test_backends.py). `tdbs kernel build`
// (tdbs/kernel/build.py) compiles its translation units in parallel:
//   arm.cpp, model_terms.cpp, dynamics.cpp   the arm: a Pinocchio model rebuilt from the
//                                            Python model's joints (arm_impl.hpp)
//   strategy.cpp the Jacobian strategies and the null-space posture term, Eigen only
//   tdc.cpp      the controller step of laws (34)/(36), Eigen only
//   task_laws.cpp the task-space competitors of tdbs/control/task_law.py (tdc, tde_asmc,
//                adrc, stsmc), Eigen only
//   baselines.cpp the paper's baselines as task laws (computed_torque,
//                jacobian_transpose_pd, joint_pid with its inverse kinematics), Eigen only
//   adaptive.cpp the Slotine–Li adaptive law (adaptive), Eigen only; regressor.cpp its
//                Pinocchio terms (the torque regressor, J̇ w)
//   plant.cpp    the RK4 plant, Eigen only
//   loop.cpp     the compiled closed loop and its reference, Eigen only
//   sensors.cpp  the measurement model of tdbs.sim.sensors for the loop, Eigen only
//   module.cpp   the pybind11 bindings (settings read from the Python side's dicts)
// This header holds no Pinocchio and no pybind11, so that each unit parses only what it uses
// (a compiler's memory is mostly headers and their instantiations). Inputs reach the backend
// already validated (tdbs/control/base.py); it reads only the controller's public, immutable
// parameters and owns its own memory.

#pragma once

#include <Eigen/Dense>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace tdbs {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using CRef = Eigen::Ref<const VectorXd>;

// One joint of tdbs.kernel.arm_description, in model order.
struct JointDescription {
  std::string kind;  // Pinocchio's short name, e.g. JointModelRZ
  Eigen::Vector3d axis;
  int parent;
  RowMatrix4 placement;
  double mass;
  Eigen::Vector3d lever;
  Eigen::Matrix3d inertia;
};

struct ArmDescription {
  std::vector<JointDescription> joints;
  VectorXd armature;
  Eigen::Vector3d gravity;
  int frame_parent;
  RowMatrix4 frame_placement;
  std::vector<int> rows;  // rows of the 6-D frame quantities that make the task
  bool pose;
};

// The arm of tdbs.model.Robot: a Pinocchio model and data behind this interface.
class Arm {
 public:
  explicit Arm(const ArmDescription &description);  // arm.cpp
  ~Arm();
  Arm(Arm &&) noexcept;
  int n = 0, m = 0;
  bool pose = false;
  // D(q) of Robot.inertia, both triangles (model_terms.cpp)
  void inertia(const CRef &q, MatrixXd &D);
  // (J, J̇q̇) of Robot.jacobian_and_drift: one forward-kinematics pass (model_terms.cpp)
  void jacobian_and_drift(const CRef &q, const CRef &dq, MatrixXd &J, VectorXd &drift);
  // e = (p − p_d, log₃ of q ⊗ q̄_d) of a pose task, Robot.task_error (model_terms.cpp)
  void pose_error(const CRef &x, const CRef &x_des, VectorXd &e) const;
  // (X, Ẋ) of Robot.measure: one forward-kinematics pass; a pose task's X is (p, the
  // quaternion x, y, z, w), its Ẋ the twist (v, ω) (model_terms.cpp)
  void measure(const CRef &q, const CRef &dq, Eigen::Ref<VectorXd> x, Eigen::Ref<VectorXd> dx);
  // X(q) of Robot.task_position: the selected axes of the frame's origin [m], or for a pose
  // task (p [m], quaternion x, y, z, w) (model_terms.cpp)
  void task_position(const CRef &q, VectorXd &x);
  // J(q) of Robot.jacobian: computeFrameJacobian, the task's rows (model_terms.cpp)
  void jacobian(const CRef &q, MatrixXd &J);
  // the joint torque regressor R(q, v, a) (n × 10n) of the links' inertial parameters,
  // R π = D a + c(v) + G (regressor.cpp)
  void torque_regressor(const CRef &q, const CRef &v, const CRef &a, MatrixXd &R);
  // J̇(q, q̇) w of the task's rows (regressor.cpp)
  void drift_along(const CRef &q, const CRef &dq, const VectorXd &w, VectorXd &out);
  // body `joint`'s inertia from now on (a payload picked up, PythonRK4.set_body_inertia;
  // arm.cpp)
  void set_body_inertia(int joint, double mass, const Eigen::Vector3d &lever,
                        const Eigen::Matrix3d &inertia);
  // V_m(q, q̇) q̇ + G(q) = RNEA(q, q̇, 0) of Robot.coriolis_gravity (dynamics.cpp)
  void coriolis_gravity(const CRef &q, const CRef &dq, VectorXd &out);
  // q̈ = ABA(q, q̇, τ) (dynamics.cpp)
  void forward_dynamics(const VectorXd &q, const VectorXd &dq, const VectorXd &tau,
                        VectorXd &ddq);
  struct Impl;
  std::unique_ptr<Impl> impl;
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

// Raised by the inverse strategy at a singular Ĵ; module.cpp turns it into tdbs's
// SingularJacobian, made by tdbs.errors.SingularJacobian.of_inverse (the same message).
struct Singular : std::runtime_error {
  double rcond, limit, time;
  Singular(double r, double l, double t)
      : std::runtime_error("singular Jacobian"), rcond(r), limit(l), time(t) {}
};

enum class Strategy { inverse, transpose, pinv, dls };

// The map of a task acceleration to joint accelerations, 𝒥(Ĵ) ν, and with the null-space
// posture term 𝒥 ν + (I − J# J) p: JacobianStrategy.__call__ and with_posture of
// tdbs/control/jacobian.py for the four built-in strategies (strategy.cpp).
struct JacobianMap {
  Strategy strategy = Strategy::inverse;
  double rcond = 0.0, damping = 0.0, w0 = 0.0;
  bool has_w0 = false;
  VectorXd command(const MatrixXd &J, const VectorXd &nu, double t) const;
  VectorXd with_posture(const MatrixXd &J, const VectorXd &nu, const VectorXd &p,
                        double t) const;

 private:
  double damping_squared(const MatrixXd &A) const;
  VectorXd dls_solve(const MatrixXd &J, const VectorXd &b) const;
};

// What the compiled loop (loop.cpp) calls: one law's reset and step, and its last values.
// TDC (laws 34/36) and the task-space laws (task_laws.cpp) implement it.
class Law {
 public:
  virtual ~Law() = default;
  virtual void reset(const CRef &q, const CRef &dq, const CRef &u0) = 0;
  virtual VectorXd step(double t, const CRef &q, const CRef &dq, const CRef &x,
                        const CRef &x_des, const CRef &dx_des, const CRef &ddx_des,
                        const CRef &dx, const CRef &u_applied, bool has_applied) = 0;
  VectorXd u, h_hat;  // the last command [V] and time-delay estimate [N·m] (NaN: none)
};

// The public parameters of a TDCBackstepping, as tdbs.kernel.backends.CompiledLaw gives them.
struct TDCSettings {
  double mu, sigma, rho, period;
  Strategy strategy;
  double rcond, damping, w0;
  bool has_w0, measured, diagonal, diagonal_given, posture;
  VectorXd inertia_diagonal, K, u_max, kp, kd, q_rest;
  int filter_input;  // 0 none, 1 estimate (ĥ), 2 acceleration (q̈)
  VectorXd filter_b, filter_a;
};

// The controller step of TDCBackstepping (tdc.cpp).
class TDC : public Law {
 public:
  TDC(const ArmDescription &arm_description, const TDCSettings &settings);
  void reset(const CRef &q, const CRef &dq, const CRef &u0) override;
  VectorXd step(double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                const CRef &dx_des, const CRef &ddx_des, const CRef &dx, const CRef &u_applied,
                bool has_applied) override;

  Arm arm;
  TDCSettings s;
  int n, m;
  VectorXd u_min;
  bool limited;
  LowPass filter;
  // memory from one period to the next (Eq. 8), and the last values, for logging
  VectorXd dq_prev, tau_prev, ddq_prev, diag;
  double t_prev = std::numeric_limits<double>::quiet_NaN();
  VectorXd Z;

 private:
  JacobianMap map;
  MatrixXd D, J;
  VectorXd drift, e, de;
};

// The true drives' public parameters, as tdbs.kernel.backends.CompiledRK4 gives them.
struct PlantSettings {
  VectorXd K, damping, Fs, Td_constant, Td_amplitude, Td_omega, Td_phase;
  int friction;  // 0 none, 1 tanh, 2 sign, 3 constant
  double vs;
  // the armature current as a state (issue 31; tdbs/sim/actuated.py, rigid joints): R/L
  // [1/s] (0 where L = 0), R [Ω], K_b/r [V·s/rad], ηK_m/r [N·m/A], ηB_m/r² [N·m·s/rad],
  // F_d [N·m·s/rad], i_max [A] (inf: none)
  bool electrical = false, current_limited = false;
  VectorXd rate, R, Kb_r, Km_r, Bm_r2, Fd, i_max;
  // the compliant gears' rotors as states (tdbs/sim/actuated.py; the current's parameters
  // above are then given too): the compliant joints, their rotor inertias J_r [kg·m²] at
  // the link scale (the arm's armature is 0 there), stiffnesses k [N·m/rad], spring
  // dampings c [N·m·s/rad] and half backlashes b/2 [rad]
  std::vector<int> compliant;
  VectorXd Jr, k, c, half;
};

// The settings every task-space law shares (tdbs.control.task_law.TaskSpaceLaw, resolved by
// tdbs.control.task_law.ResolvedTaskLaw) and each law's own values by name (its gains and
// what was derived from them once, in Python: vectors, matrices as row-major vectors).
struct TaskSettings {
  double period;
  JacobianMap map;
  bool measured, posture, limited;
  double kp_post, kd_post;  // null-space posture k_p [1/s²], k_d [1/s]
  VectorXd K, u_max, q_rest;
  std::map<std::string, VectorXd> values;
  PlantSettings drives;  // the estimated model's drives (a law that computes ĥ(q, q̇, t))
  double value(const std::string &name) const { return values.at(name)[0]; }
};

// The memory of a task law by the keys of the Python law's state(): vectors, matrices and
// scalars (NaN: None; a flag: 0 or 1).
struct TaskMemory {
  std::map<std::string, VectorXd> vectors;
  std::map<std::string, MatrixXd> matrices;
  std::map<std::string, double> scalars;
};

// One period's inputs of a task law, after TaskLaw::errors (e, ė, Ĵ, J̇̂ q̇ are its members).
struct Period {
  double t;
  const CRef &q, &dq, &x_des, &dx_des, &ddx_des, &u_applied;
  bool has_applied;
};

// The plumbing of TaskSpaceLaw (tdbs/control/task_law.py): the errors, the joint
// acceleration command with the posture term, the voltage and the period's dt. Its step
// computes the errors (where the law uses them) and calls the law's command.
class TaskLaw : public Law {
 public:
  TaskLaw(const ArmDescription &arm_description, const TaskSettings &settings);
  VectorXd step(double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
                const CRef &dx_des, const CRef &ddx_des, const CRef &dx, const CRef &u_applied,
                bool has_applied) final {
    if (uses_errors) errors(q, dq, x, x_des, dx_des, dx);
    return command({t, q, dq, x_des, dx_des, ddx_des, u_applied, has_applied});
  }
  Arm arm;
  TaskSettings s;
  int n, m;
  double t_prev = std::numeric_limits<double>::quiet_NaN();
  bool has_estimate = false;  // the law publishes a time-delay estimate ĥ
  // the memory by the Python law's state() keys, read from and set into memory_fields()
  TaskMemory memory();
  void restore(const TaskMemory &memory);

 protected:
  MatrixXd J;
  VectorXd drift, e, de;
  // the members that carry a run, by the keys of the Python law's state_attributes
  struct MemoryFields {
    std::vector<std::pair<std::string, VectorXd *>> vectors;
    std::vector<std::pair<std::string, MatrixXd *>> matrices;
    std::vector<std::pair<std::string, double *>> scalars;  // NaN: None
  };
  virtual MemoryFields memory_fields() = 0;
  // the law's step, its errors computed (unless uses_errors is false)
  virtual VectorXd command(const Period &p) = 0;
  bool uses_errors = true;
  void errors(const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
              const CRef &dx_des, const CRef &dx);
  VectorXd joint_acceleration(const VectorXd &a, const CRef &q, const CRef &dq, double t) const;
  VectorXd voltage(const VectorXd &tau) const;
  double dt(double t) const;
  // ĥ(q, q̇, t) of the estimated model, Robot.h: RNEA(q, q̇, 0) + B q̇ + F_s(q̇) + T_d(t)
  VectorXd estimated_h(const CRef &q, const CRef &dq, double t);
};

// Builds the task-space law of that name (task_laws.cpp): "tdc", "tde_asmc", "adrc",
// "stsmc", or a baseline of make_baseline.
std::unique_ptr<TaskLaw> make_task_law(const std::string &kind, const ArmDescription &arm,
                                       const TaskSettings &settings);
// The baseline of that name (baselines.cpp): "computed_torque", "jacobian_transpose_pd",
// "joint_pid"; nullptr for another name.
std::unique_ptr<TaskLaw> make_baseline(const std::string &kind, const ArmDescription &arm,
                                       const TaskSettings &settings);
// The Slotine–Li adaptive law (adaptive.cpp)
std::unique_ptr<TaskLaw> make_adaptive(const ArmDescription &arm, const TaskSettings &settings);
// Its regressor Y(q, q̇, q̇_r, q̈_r) (n × the parameters), for the tests; invalid_argument for
// another law (adaptive.cpp)
MatrixXd adaptive_regressor(TaskLaw &law, const CRef &q, const CRef &dq, const CRef &dq_r,
                            const CRef &ddq_r);

// The RK4 plant of tdbs.sim.Plant (plant.cpp).
class Plant {
 public:
  Plant(const ArmDescription &arm_description, const PlantSettings &settings);
  void step(Eigen::Ref<VectorXd> y, const CRef &u, double t, double h, int steps);
  // ActuatedRK4.step for rigid joints: y = (q̇, q) and the currents i [A] in place
  void step_electrical(Eigen::Ref<VectorXd> y, Eigen::Ref<VectorXd> current, const CRef &u,
                       double t, double h, int steps);
  // ActuatedRK4.step with compliant gears: y = (q̇, q), the rotors (θ̇, θ) of the compliant
  // joints [rad/s, rad] and the currents i [A] of every joint in place (compliant_plant.cpp)
  void step_compliant(Eigen::Ref<VectorXd> y, Eigen::Ref<VectorXd> rotor,
                      Eigen::Ref<VectorXd> current, const CRef &u, double t, double h,
                      int steps);
  // ActuatedRK4.substeps: the RK4 sub-steps of a step h [s] at the joint angles q
  int substeps(const VectorXd &q, double h);

  Arm arm;
  PlantSettings s;
  int n;
  bool disturbed;

 private:
  void derivative(const VectorXd &q, const VectorXd &dq, const VectorXd &Ku, double t,
                  double delta, VectorXd &ddq);
  VectorXd stage_current(const CRef &u, const VectorXd &omega, const VectorXd &i0,
                         const VectorXd &factor) const;
  void electrical_derivative(const VectorXd &q, const VectorXd &dq, const CRef &u,
                             const VectorXd &i0, double t, const VectorXd &factor,
                             VectorXd &ddq);
  // the link's F_d q̇ + F_s(q̇) + T_d(t) [N·m] (Drives.passive_torque without the motor's B)
  VectorXd passive_torque(const VectorXd &dq, double t) const;
  void compliant_derivative(const VectorXd &z, double t, const CRef &u, const VectorXd &i0,
                            const VectorXd &factor, VectorXd &out);
  void set_step(double hs);
  double hs_ = -1.0;
  VectorXd first, middle, last, end;  // ActuatedRK4.set_step's factors
};

// X_d(t) of tdbs.trajectories' Circle, Line and MinimumJerk, from their public values
// (loop.cpp).
struct Reference {
  int kind = 0;  // 1 circle, 2 line, 3 minimum jerk
  int m = 0;     // the task's dimension (6 for a pose)
  int pm = 0;    // the position path's dimension (m, or 3 in a pose)
  double omega = 0, phase = 0;  // circle: (cos a, sin a, 1) · W, a = ω t + φ
  MatrixXd W;                   // (3, 3m): (X_d | Ẋ_d | Ẍ_d) side by side
  VectorXd start, velocity, goal;
  double duration = 1, t0 = 0;
  // tdbs.trajectories.Pose around the path above: R(s) = R₀ Exp(s w), s the minimum-jerk
  // timing over slerp_duration from slerp_t0 (slerp false: s = 0), ω = ṡ R₀ w, α = s̈ R₀ w
  bool pose = false, slerp = false;
  Eigen::Matrix3d R0 = Eigen::Matrix3d::Identity();
  Eigen::Vector3d w = Eigen::Vector3d::Zero(), axis_world = Eigen::Vector3d::Zero();
  double slerp_duration = 1, slerp_t0 = 0;
  Eigen::Vector4d quat0, quat1;  // (x, y, z, w) at s = 0 and s = 1, computed once
  void set_pose();               // quat0, quat1 from R0 and w
  void operator()(double t, VectorXd &x, VectorXd &dx, VectorXd &ddx) const;

 private:
  void position(double t, VectorXd &x, VectorXd &dx, VectorXd &ddx) const;
  Eigen::Vector4d orientation(double s) const;  // Pose._orientation
};

// pin.exp3 and pin.log3 (model_terms.cpp: Pinocchio's own)
Eigen::Matrix3d exp3(const Eigen::Vector3d &v);
Eigen::Vector3d log3(const Eigen::Matrix3d &R);

// The measurement model of tdbs.sim.sensors.Sensors (sensors.cpp), read once a period by the
// compiled loop: its settings, and its state by the keys of Sensors.state() (the random
// numbers are not drawn here: tdbs/kernel/loop_sensors.py hands over the block of the frames a
// call of run_loop may take, drawn from the Sensors' own generator in its order).
struct SensorFrame {
  int k = 0;
  VectorXd x, dx;
};

struct SensorState {
  VectorXd q_prev, dq0;
  bool first = true;
  std::deque<SensorFrame> frames;
  bool has_current = false, has_prev = false;
  SensorFrame current;
  VectorXd frame_prev;
  int k = -1;     // the last sample read
  int drawn = 0;  // the rows of `draws` taken
};

struct Sensors {
  bool quantised = false, difference = false, rounded = false, encoders = false;
  bool task_difference = false, pose = false;
  bool rotors = false;  // the encoders read the compliant rotors (Sensors.reads_rotors)
  VectorXd resolution;             // Δ at the joint [rad]
  double velocity_resolution = 0;  // Δ_v [rad/s]
  int every = 1, delay = 0, m = 0, p = 0;
  double period = 0, noise = 0, orientation_noise = 0, velocity_noise = 0;
  SensorState state;
  MatrixXd draws;  // a row of N(0, 1) a frame: p position, 3 orientation (pose), m velocity
  // Sensors.__call__ at sample k from the true q, q̇, X, Ẋ (the task from the encoders on
  // `arm`, the true plant's kinematics)
  void read(int k, const CRef &q, const CRef &dq, const CRef &x, const CRef &dx, Arm &arm,
            VectorXd &q_m, VectorXd &dq_m, VectorXd &x_m, VectorXd &dx_m);

 private:
  void frame(const CRef &x, const CRef &dx, VectorXd &x_m, VectorXd &dx_m);
  VectorXd quantise(const CRef &q) const;
};

using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using LogRef = Eigen::Ref<RowMatrixXd>;

// The log of tdbs.sim.simulate: one row per period, preallocated by the caller.
struct LoopLog {
  LogRef state, x, dx, x_des, dx_des, u, h_hat;
  LogRef current;    // the plant's armature currents (no columns without the state)
  LogRef rotor_q, rotor_dq;  // the rotors at the link scale, a rigid joint's its link's
                             // (no columns without a compliant gear)
  LogRef u_pending;  // the commands on their way, flattened (no columns without a delay)
  LogRef q_meas, dq_meas, x_meas, dx_meas;  // the sensors' readings (no columns without)
};

// The amplifier's delay of tdbs.sim.plant.Plant (_delayed): the live buffer of the commands
// on their way, oldest first (max delay × n; no rows without a delay), each joint's delay.
struct Delay {
  Eigen::Ref<RowMatrixXd> pending;
  Eigen::VectorXi periods;
};

// The closed loop of tdbs.sim.simulate for periods k_from ≤ k < k_to: measure, reference,
// the sensors (none: nullptr), law, amplifier, log, RK4. Returns the first period it did not
// do: k_to, or the period where the state is not finite, the error exceeds max_error or the
// law meets a singular Jacobian (the Python loop then does that period and says why).
// y: the plant's live state (q̇, q); u_applied / has_applied: carried between calls.
// current: the plant's live currents (Plant.step_electrical), empty without the state;
// rotor: the compliant joints' live rotors (θ̇, θ) (Plant.step_compliant), empty without.
// pwm_step, pwm_limit: each joint's PWM quantum [V] (0: a continuous voltage) and the
// drive's u_max [V] the levels lie within (Amplifier.apply).
int run_loop(Law &law, Plant &plant, const Reference &reference, Sensors *sensors,
             Eigen::Ref<VectorXd> y,
             Eigen::Ref<VectorXd> current, Eigen::Ref<VectorXd> rotor, Delay &delay,
             LoopLog &log, int k0, int k_from,
             int k_to, int N,
             double period, int substeps,
             double h, double max_error, const VectorXd &amp_max,
             const VectorXd &pwm_step, const VectorXd &pwm_limit, bool tell_applied,
             VectorXd &u_applied, bool &has_applied);

}  // namespace tdbs
