// The pybind11 bindings of the compiled backend (tdbs/kernel/__init__.py wraps them).

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "kernel.hpp"

using namespace tdbs;

namespace {

const VectorXd empty;

// dx and u_applied are optional: None, or a vector the Python side has validated
bool given(const py::object &v) { return !v.is_none(); }

py::dict tdc_state(const TDC &c) {
  py::dict s;
  s["u"] = c.u;
  s["Z"] = c.Z;
  s["h_hat"] = c.h_hat;
  s["t_prev"] = std::isnan(c.t_prev) ? py::object(py::none()) : py::object(py::float_(c.t_prev));
  s["dq_prev"] = c.dq_prev;
  s["tau_prev"] = c.tau_prev;
  s["ddq_prev"] = c.ddq_prev;
  s["inertia_diagonal"] = c.diagonal_mode ? py::object(py::cast(c.diag)) : py::object(py::none());
  s["filter_z"] = c.filter_input ? py::object(py::cast(c.filter.z)) : py::object(py::none());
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
  if (c.diagonal_mode) c.diag = s["inertia_diagonal"].cast<VectorXd>();
  if (c.filter_input) c.filter.z = s["filter_z"].cast<MatrixXd>();
}

}  // namespace

PYBIND11_MODULE(_tdbs_kernel, mod) {
  mod.doc() = "tdbs's optional compiled backend: the TDC-backstepping step and the RK4 plant.";
#ifdef TDBS_KERNEL_SOURCE
  mod.attr("SOURCE_SHA256") = TDBS_KERNEL_SOURCE;  // of the sources, set by tdbs.kernel.build
#else
  mod.attr("SOURCE_SHA256") = py::none();
#endif
  py::class_<Arm>(mod, "Arm")
      .def(py::init<const py::dict &>())
      .def("inertia", [](Arm &a, const CRef &q) { MatrixXd D; a.inertia(q, D); return D; })
      .def("jacobian_and_drift", [](Arm &a, const CRef &q, const CRef &dq) {
        MatrixXd J(a.m, a.n);
        VectorXd d(a.m);
        a.jacobian_and_drift(q, dq, J, d);
        return py::make_tuple(J, d);
      });
  py::class_<TDC>(mod, "TDC")
      .def(py::init<Arm, const py::dict &>())
      .def("reset", &TDC::reset)
      .def("step",
           [](TDC &c, double t, const CRef &q, const CRef &dq, const CRef &x, const CRef &x_des,
              const CRef &dx_des, const CRef &ddx_des, const py::object &dx,
              const py::object &u_applied) {
             const VectorXd dxv = given(dx) ? dx.cast<VectorXd>() : empty;
             const VectorXd uav = given(u_applied) ? u_applied.cast<VectorXd>() : empty;
             return c.step(t, q, dq, x, x_des, dx_des, ddx_des, dxv, given(dx), uav,
                           given(u_applied));
           })
      .def("state", &tdc_state)
      .def("restore", &tdc_restore)
      .def_property_readonly("u", [](const TDC &c) { return VectorXd(c.u); })
      .def_property_readonly("Z", [](const TDC &c) { return VectorXd(c.Z); })
      .def_property_readonly("h_hat", [](const TDC &c) { return VectorXd(c.h_hat); });
  py::class_<Plant>(mod, "Plant")
      .def(py::init<Arm, const py::dict &>())
      .def("step", &Plant::step, py::arg("y").noconvert(), py::arg("u"), py::arg("t"),
           py::arg("h"), py::arg("steps") = 1);
}
