// The pybind11 bindings of the compiled backend (tdbs/kernel/backends.py wraps them): the
// Python side's dicts of public parameters become the settings structs of kernel.hpp.

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "kernel.hpp"

namespace py = pybind11;
using namespace tdbs;

namespace {

ArmDescription arm_of(const py::dict &d) {
  ArmDescription a;
  for (const auto &item : d["joints"].cast<py::list>()) {
    auto t = item.cast<py::tuple>();
    a.joints.push_back({t[0].cast<std::string>(), t[1].cast<Eigen::Vector3d>(), t[2].cast<int>(),
                        t[3].cast<RowMatrix4>(), t[4].cast<double>(),
                        t[5].cast<Eigen::Vector3d>(), t[6].cast<Eigen::Matrix3d>()});
  }
  a.armature = d["armature"].cast<VectorXd>();
  a.gravity = d["gravity"].cast<Eigen::Vector3d>();
  a.frame_parent = d["frame_parent"].cast<int>();
  a.frame_placement = d["frame_placement"].cast<RowMatrix4>();
  a.rows = d["rows"].cast<std::vector<int>>();
  a.pose = d["pose"].cast<bool>();
  return a;
}

Strategy strategy_of(const std::string &name) {
  if (name == "inverse") return Strategy::inverse;
  if (name == "transpose") return Strategy::transpose;
  if (name == "pinv") return Strategy::pinv;
  if (name == "dls") return Strategy::dls;
  throw std::invalid_argument("strategy " + name + " is not in the compiled kernel");
}

JacobianMap map_of(const py::dict &d) {
  JacobianMap map;
  map.strategy = strategy_of(d["strategy"].cast<std::string>());
  map.rcond = d["rcond"].cast<double>();
  map.damping = d["damping"].cast<double>();
  map.has_w0 = !d["w0"].is_none();
  map.w0 = map.has_w0 ? d["w0"].cast<double>() : 0.0;
  return map;
}

TDCSettings tdc_of(const py::dict &d) {
  TDCSettings s;
  s.mu = d["mu"].cast<double>();
  s.sigma = d["sigma"].cast<double>();
  s.rho = d["rho"].cast<double>();
  s.period = d["period"].cast<double>();
  const JacobianMap map = map_of(d);
  s.strategy = map.strategy;
  s.rcond = map.rcond;
  s.damping = map.damping;
  s.has_w0 = map.has_w0;
  s.w0 = map.w0;
  s.measured = d["measured"].cast<bool>();
  s.diagonal = d["diagonal"].cast<bool>();
  s.diagonal_given = !d["inertia_diagonal"].is_none();
  if (s.diagonal_given) s.inertia_diagonal = d["inertia_diagonal"].cast<VectorXd>();
  s.posture = d["posture"].cast<bool>();
  s.K = d["K"].cast<VectorXd>();
  s.u_max = d["u_max"].cast<VectorXd>();
  s.kp = d["kp"].cast<VectorXd>();
  s.kd = d["kd"].cast<VectorXd>();
  s.q_rest = d["q_rest"].cast<VectorXd>();
  s.filter_input = d["filter_input"].cast<int>();
  s.filter_b = d["filter_b"].cast<VectorXd>();
  s.filter_a = d["filter_a"].cast<VectorXd>();
  return s;
}

PlantSettings plant_of(const py::dict &d) {
  PlantSettings s;
  s.K = d["K"].cast<VectorXd>();
  s.damping = d["damping"].cast<VectorXd>();
  s.Fs = d["Fs"].cast<VectorXd>();
  s.Td_constant = d["Td_constant"].cast<VectorXd>();
  s.Td_amplitude = d["Td_amplitude"].cast<VectorXd>();
  s.Td_omega = d["Td_omega"].cast<VectorXd>();
  s.Td_phase = d["Td_phase"].cast<VectorXd>();
  const auto kind = d["static_friction"].cast<std::string>();
  s.friction = kind == "tanh" ? 1 : kind == "sign" ? 2 : 3;
  s.vs = d["static_friction_velocity"].cast<double>();
  if (d.contains("electrical")) {
    const py::dict e = d["electrical"].cast<py::dict>();
    s.electrical = true;
    s.rate = e["rate"].cast<VectorXd>();
    s.R = e["R"].cast<VectorXd>();
    s.Kb_r = e["Kb_r"].cast<VectorXd>();
    s.Km_r = e["Km_r"].cast<VectorXd>();
    s.Bm_r2 = e["Bm_r2"].cast<VectorXd>();
    s.Fd = e["Fd"].cast<VectorXd>();
    s.i_max = e["i_max"].cast<VectorXd>();
    s.current_limited = s.i_max.array().isFinite().any();
  }
  if (d.contains("compliant")) {
    const py::dict c = d["compliant"].cast<py::dict>();
    s.compliant = c["joints"].cast<std::vector<int>>();
    s.Jr = c["Jr"].cast<VectorXd>();
    s.k = c["k"].cast<VectorXd>();
    s.c = c["c"].cast<VectorXd>();
    s.half = c["half"].cast<VectorXd>();
  }
  return s;
}

// TaskSettings of tdbs.kernel.backends.CompiledLaw for a task-space law: the shared keys, the
// estimated drives and the law's own values (each a number or an array, flattened)
TaskSettings task_of(const py::dict &d) {
  TaskSettings s;
  s.period = d["period"].cast<double>();
  s.map = map_of(d);
  s.measured = d["measured"].cast<bool>();
  s.posture = d["posture"].cast<bool>();
  s.limited = d["limited"].cast<bool>();
  s.kp_post = d["kp_post"].cast<double>();
  s.kd_post = d["kd_post"].cast<double>();
  s.K = d["K"].cast<VectorXd>();
  s.u_max = d["u_max"].cast<VectorXd>();
  s.q_rest = d["q_rest"].cast<VectorXd>();
  for (const auto &item : d["values"].cast<py::dict>())
    s.values[item.first.cast<std::string>()] = item.second.cast<VectorXd>();
  s.drives = plant_of(d["drives"].cast<py::dict>());
  return s;
}

// The memory of a task law as the Python law's state() gives it (arrays, floats or None, a
// flag as a bool; a vector of no values is None), and back
py::dict task_state(TaskLaw &law) {
  const TaskMemory memory = law.memory();
  py::dict out;
  for (const auto &[name, v] : memory.vectors)
    out[py::str(name)] = v.size() ? py::object(py::cast(v)) : py::object(py::none());
  for (const auto &[name, a] : memory.matrices) out[py::str(name)] = a;
  for (const auto &[name, v] : memory.scalars) {
    if (name == "started") out[py::str(name)] = py::bool_(v != 0.0);
    else out[py::str(name)] = std::isnan(v) ? py::object(py::none()) : py::object(py::float_(v));
  }
  return out;
}

void task_restore(TaskLaw &law, const py::dict &state) {
  TaskMemory memory = law.memory();  // its keys
  for (auto &[name, v] : memory.vectors) {
    py::object given = state[py::str(name)];
    v = given.is_none() ? VectorXd() : given.cast<VectorXd>();
  }
  for (auto &[name, a] : memory.matrices) a = state[py::str(name)].cast<MatrixXd>();
  for (auto &[name, v] : memory.scalars) {
    py::object given = state[py::str(name)];
    v = given.is_none() ? std::numeric_limits<double>::quiet_NaN() : given.cast<double>();
  }
  law.restore(memory);
}

const VectorXd empty;

// Law::step from Python: dx and u_applied may be None
template <class L>
VectorXd step_from_python(L &law, double t, const CRef &q, const CRef &dq, const CRef &x,
                      const CRef &x_des, const CRef &dx_des, const CRef &ddx_des,
                      const py::object &dx, const py::object &u_applied) {
  const bool applied = !u_applied.is_none();
  return law.step(t, q, dq, x, x_des, dx_des, ddx_des, dx.is_none() ? empty : dx.cast<VectorXd>(),
                  applied ? u_applied.cast<VectorXd>() : empty, applied);
}

Reference reference_of(const py::dict &given) {
  Reference r;
  py::dict d = given;
  const bool pose = given["kind"].cast<std::string>() == "pose";
  if (pose) d = given["position"].cast<py::dict>();  // tdbs.trajectories.Pose's path
  const auto kind = d["kind"].cast<std::string>();
  r.kind = kind == "circle" ? 1 : kind == "line" ? 2 : 3;
  r.pm = d["m"].cast<int>();
  r.m = pose ? 6 : r.pm;
  if (r.kind == 1) {
    r.omega = d["omega"].cast<double>();
    r.phase = d["phase"].cast<double>();
    r.W = d["W"].cast<MatrixXd>();
  } else {
    r.start = d["start"].cast<VectorXd>();
    if (r.kind == 2) {
      r.velocity = d["velocity"].cast<VectorXd>();
    } else {
      r.goal = d["goal"].cast<VectorXd>();
      r.duration = d["duration"].cast<double>();
      r.t0 = d["t0"].cast<double>();
    }
  }
  if (pose) {
    r.pose = true;
    r.R0 = given["R0"].cast<Eigen::Matrix3d>();
    r.w = given["w"].cast<Eigen::Vector3d>();
    r.axis_world = given["axis_world"].cast<Eigen::Vector3d>();
    r.slerp = given["slerp"].cast<bool>();
    r.slerp_duration = given["duration"].cast<double>();
    r.slerp_t0 = given["t0"].cast<double>();
    r.set_pose();
  }
  return r;
}

// Sensors of tdbs/kernel/loop_sensors.py's settings (tdbs.sim.sensors.Sensors' public values)
Sensors sensors_of(const py::dict &d) {
  Sensors s;
  s.quantised = !d["resolution"].is_none();
  if (s.quantised) s.resolution = d["resolution"].cast<VectorXd>();
  s.difference = d["joint_velocity"].cast<std::string>() == "difference";
  s.rounded = !d["velocity_resolution"].is_none();
  if (s.rounded) s.velocity_resolution = d["velocity_resolution"].cast<double>();
  s.encoders = d["task_source"].cast<std::string>() == "encoders";
  s.task_difference = d["task_velocity"].cast<std::string>() == "difference";
  s.pose = d["pose"].cast<bool>();
  s.every = d["every"].cast<int>();
  s.delay = d["delay"].cast<int>();
  s.m = d["m"].cast<int>();
  s.p = s.pose ? 3 : s.m;
  s.period = d["period"].cast<double>();
  s.noise = d["noise"].cast<double>();
  s.orientation_noise = d["orientation_noise"].cast<double>();
  s.velocity_noise = d["velocity_noise"].cast<double>();
  s.rotors = d["reads_rotors"].cast<bool>();
  return s;
}

py::object frame_of(const SensorFrame &f) { return py::make_tuple(f.k, f.x, f.dx); }

SensorFrame frame_from(const py::handle &given) {
  auto t = given.cast<py::sequence>();
  return {t[0].cast<int>(), t[1].cast<VectorXd>(), t[2].cast<VectorXd>()};
}

// Sensors.state()'s keys but the generator's ("rng": tdbs/kernel/loop_sensors.py keeps it)
py::dict sensors_state(const Sensors &s) {
  const SensorState &st = s.state;
  py::dict out;
  out["q_prev"] = st.q_prev;
  out["dq0"] = st.dq0;
  out["first"] = st.first;
  py::list frames;
  for (const auto &f : st.frames) frames.append(frame_of(f));
  out["frames"] = frames;
  out["current"] = st.has_current ? frame_of(st.current) : py::object(py::none());
  out["frame_prev"] = st.has_prev ? py::object(py::cast(st.frame_prev)) : py::object(py::none());
  out["k"] = st.k;
  return out;
}

void sensors_restore(Sensors &s, const py::dict &d) {
  SensorState st;
  st.q_prev = d["q_prev"].cast<VectorXd>();
  st.dq0 = d["dq0"].cast<VectorXd>();
  st.first = d["first"].cast<bool>();
  for (const auto &f : d["frames"]) st.frames.push_back(frame_from(f));
  st.has_current = !d["current"].is_none();
  if (st.has_current) st.current = frame_from(d["current"]);
  st.has_prev = !d["frame_prev"].is_none();
  if (st.has_prev) st.frame_prev = d["frame_prev"].cast<VectorXd>();
  st.k = d["k"].cast<int>();
  s.state = std::move(st);
}



// run_loop on the caller's arrays (written in place); (the first period not done, u_applied)
py::tuple loop(Law &law, Plant &plant, const Reference &reference, Sensors *sensors,
               Eigen::Ref<VectorXd> y,
               Eigen::Ref<VectorXd> current, Eigen::Ref<VectorXd> rotor,
               Eigen::Ref<RowMatrixXd> pending,
               const Eigen::VectorXi &delays, LogRef state, LogRef x, LogRef dx, LogRef x_des,
               LogRef dx_des, LogRef u, LogRef h_hat, LogRef current_log, LogRef rotor_q_log,
               LogRef rotor_dq_log, LogRef pending_log,
               LogRef q_meas, LogRef dq_meas, LogRef x_meas, LogRef dx_meas,
               int k0, int k_from,
               int k_to, int N, double period, int substeps, double h, double max_error,
               const VectorXd &amp_max, const VectorXd &pwm_step,
               const VectorXd &pwm_limit, bool tell_applied,
               const py::object &u_applied) {
  bool has_applied = !u_applied.is_none();
  VectorXd applied = has_applied ? u_applied.cast<VectorXd>() : VectorXd::Zero(plant.n);
  LoopLog log{state, x, dx, x_des, dx_des, u, h_hat, current_log, rotor_q_log, rotor_dq_log,
              pending_log,
              q_meas, dq_meas, x_meas, dx_meas};
  Delay delay{pending, delays};
  const int k = run_loop(law, plant, reference, sensors, y, current, rotor, delay, log, k0,
                         k_from,
                         k_to, N, period,
                         substeps, h, max_error, amp_max, pwm_step, pwm_limit, tell_applied,
                         applied,
                         has_applied);
  return py::make_tuple(k, has_applied ? py::object(py::cast(applied)) : py::object(py::none()));
}

py::dict tdc_state(const TDC &c) {
  py::dict s;
  s["u"] = c.u;
  s["Z"] = c.Z;
  s["h_hat"] = c.h_hat;
  s["t_prev"] = std::isnan(c.t_prev) ? py::object(py::none()) : py::object(py::float_(c.t_prev));
  s["dq_prev"] = c.dq_prev;
  s["tau_prev"] = c.tau_prev;
  s["ddq_prev"] = c.ddq_prev;
  s["inertia_diagonal"] = c.s.diagonal ? py::object(py::cast(c.diag)) : py::object(py::none());
  s["filter_z"] = c.s.filter_input ? py::object(py::cast(c.filter.z)) : py::object(py::none());
  return s;
}

void tdc_restore(TDC &c, const py::dict &s) {
  c.u = s["u"].cast<VectorXd>();
  c.Z = s["Z"].cast<VectorXd>();
  c.h_hat = s["h_hat"].cast<VectorXd>();
  c.t_prev = s["t_prev"].is_none() ? std::numeric_limits<double>::quiet_NaN()
                                   : s["t_prev"].cast<double>();
  c.dq_prev = s["dq_prev"].cast<VectorXd>();
  c.tau_prev = s["tau_prev"].cast<VectorXd>();
  c.ddq_prev = s["ddq_prev"].cast<VectorXd>();
  if (c.s.diagonal) c.diag = s["inertia_diagonal"].cast<VectorXd>();
  if (c.s.filter_input) c.filter.z = s["filter_z"].cast<MatrixXd>();
}

}  // namespace

PYBIND11_MODULE(_tdbs_kernel, mod) {
  mod.doc() = "tdbs's optional compiled backend: the TDC-backstepping step, the RK4 plant, the loop.";
#ifdef TDBS_KERNEL_SOURCE
  mod.attr("SOURCE_SHA256") = TDBS_KERNEL_SOURCE;  // of the sources, set by tdbs.kernel.build
#else
  mod.attr("SOURCE_SHA256") = py::none();
#endif
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Singular &e) {  // tdbs's own error, with its own message
      py::object exc = py::module_::import("tdbs.errors")
                           .attr("SingularJacobian")
                           .attr("of_inverse")(e.rcond, e.limit, e.time);
      PyErr_SetObject(reinterpret_cast<PyObject *>(Py_TYPE(exc.ptr())), exc.ptr());
    }
  });
  py::class_<Law>(mod, "Law");
  py::class_<TaskLaw, Law>(mod, "TaskLaw")
      .def(py::init([](const std::string &kind, const py::dict &arm, const py::dict &settings) {
        return make_task_law(kind, arm_of(arm), task_of(settings)).release();
      }))
      .def("reset", &TaskLaw::reset)
      .def("step", &step_from_python<TaskLaw>)
      .def("state", &task_state)
      .def("restore", &task_restore)
      .def("regressor", &adaptive_regressor)
      .def_property_readonly("u", [](const TaskLaw &c) { return VectorXd(c.u); })
      .def_property_readonly("h_hat", [](const TaskLaw &c) {
        return c.has_estimate ? py::object(py::cast(VectorXd(c.h_hat))) : py::object(py::none());
      });
  py::class_<TDC, Law>(mod, "TDC")
      .def(py::init([](const py::dict &arm, const py::dict &settings) {
        return new TDC(arm_of(arm), tdc_of(settings));
      }))
      .def("reset", &TDC::reset)
      .def("step", &step_from_python<TDC>)
      .def("state", &tdc_state)
      .def("restore", &tdc_restore)
      .def_property_readonly("u", [](const TDC &c) { return VectorXd(c.u); })
      .def_property_readonly("Z", [](const TDC &c) { return VectorXd(c.Z); })
      .def_property_readonly("h_hat", [](const TDC &c) { return VectorXd(c.h_hat); });
  py::class_<Plant>(mod, "Plant")
      .def(py::init([](const py::dict &arm, const py::dict &settings) {
        return new Plant(arm_of(arm), plant_of(settings));
      }))
      .def("step", &Plant::step, py::arg("y").noconvert(), py::arg("u"), py::arg("t"),
           py::arg("h"), py::arg("steps") = 1)
      .def("step_electrical", &Plant::step_electrical, py::arg("y").noconvert(),
           py::arg("current").noconvert(), py::arg("u"), py::arg("t"), py::arg("h"),
           py::arg("steps") = 1)
      .def("step_compliant", &Plant::step_compliant, py::arg("y").noconvert(),
           py::arg("rotor").noconvert(), py::arg("current").noconvert(), py::arg("u"),
           py::arg("t"), py::arg("h"), py::arg("steps") = 1)
      .def("substeps", [](Plant &p, const VectorXd &q, double h) { return p.substeps(q, h); })
      .def("set_body_inertia", [](Plant &p, int joint, double mass, const Eigen::Vector3d &lever,
                                  const Eigen::Matrix3d &inertia) {
        p.arm.set_body_inertia(joint, mass, lever, inertia);
      });
  py::class_<Sensors>(mod, "Sensors")
      .def(py::init([](const py::dict &settings) { return new Sensors(sensors_of(settings)); }))
      .def("state", &sensors_state)
      .def("restore", &sensors_restore)
      .def("set_draws", [](Sensors &s, const MatrixXd &draws) {
        s.draws = draws;
        s.state.drawn = 0;
      })
      .def_property_readonly("drawn", [](const Sensors &s) { return s.state.drawn; });
  py::class_<Reference>(mod, "Reference")
      .def(py::init([](const py::dict &d) { return new Reference(reference_of(d)); }))
      .def("__call__", [](const Reference &r, double t) {
        VectorXd x, dx, ddx;
        r(t, x, dx, ddx);
        return py::make_tuple(x, dx, ddx);
      });
  mod.def("run_loop", &loop, py::arg("law"), py::arg("plant"), py::arg("reference"),
          py::arg("sensors").none(true), py::arg("y"), py::arg("current"), py::arg("rotor"),
          py::arg("pending"),
          py::arg("delays"), py::arg("state"), py::arg("x"), py::arg("dx"), py::arg("x_des"),
          py::arg("dx_des"), py::arg("u"), py::arg("h_hat"), py::arg("current_log"),
          py::arg("rotor_q_log"), py::arg("rotor_dq_log"),
          py::arg("pending_log"), py::arg("q_meas"), py::arg("dq_meas"), py::arg("x_meas"),
          py::arg("dx_meas"), py::arg("k0"), py::arg("k_from"), py::arg("k_to"), py::arg("N"),
          py::arg("period"), py::arg("substeps"), py::arg("h"), py::arg("max_error"),
          py::arg("amp_max"), py::arg("pwm_step"),
          py::arg("pwm_limit"), py::arg("tell_applied"), py::arg("u_applied").none(true));
}
