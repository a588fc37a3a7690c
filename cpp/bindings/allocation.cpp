// fem::allocate_taut for Python: the taut-cable allocation QP in one call (docs/control.md,
// "Allocation").
#include <pybind11/stl.h>

#include <optional>

#include "convert.hpp"
#include "fem/control/taut_allocation.hpp"

namespace bindings {
namespace {

// (status, increment, active rows, predicted tension, residual); None where not solved / taut.
py::tuple allocate(const Array& jacobian, const Array& request, const Array& lo, const Array& hi,
                   const std::optional<Array>& tension, const std::optional<Array>& compliance,
                   double min_tension, double regularization, double rcond) {
  fem::TautAllocationProblem p;
  p.jacobian = row_major(jacobian, -1, -1, "jacobian");
  const long n = static_cast<long>(p.jacobian.cols());
  p.request = to_vector(request, static_cast<long>(p.jacobian.rows()), "request");
  p.lo = to_vector(lo, n, "lo");
  p.hi = to_vector(hi, n, "hi");
  p.taut = tension.has_value();
  if (p.taut) {
    fem::require(compliance.has_value(), "a tension needs the actuator compliance too");
    p.tension = to_vector(*tension, n, "tension");
    p.compliance = row_major(*compliance, n, n, "actuator compliance");
  }
  p.min_tension = min_tension;
  p.regularization = regularization;
  p.rcond = rcond;
  const fem::TautAllocation out = fem::allocate_taut(p);
  const bool solved = out.status == fem::QpStatus::solved;
  py::array_t<int> active(static_cast<py::ssize_t>(out.active_rows.size()));
  std::copy(out.active_rows.begin(), out.active_rows.end(), active.mutable_data());
  py::object increment = solved ? py::object(vector_array(out.increment)) : py::none();
  py::object predicted =
      solved && p.taut ? py::object(vector_array(out.predicted_tension)) : py::none();
  return py::make_tuple(static_cast<int>(out.status), increment, active, predicted, out.residual);
}

}  // namespace

void define_allocation(py::module_& m) {
  m.def("allocate_taut", &allocate, py::arg("jacobian"), py::arg("request"), py::arg("lo"),
        py::arg("hi"), py::arg("tension") = std::nullopt, py::arg("compliance") = std::nullopt,
        py::arg("min_tension") = 0.0, py::arg("regularization") = 1e-6, py::arg("rcond") = 1e-6,
        R"doc(
The taut-cable allocation QP (docs/control.md, "Allocation"), set up and solved by Goldfarb and Idnani's
dual active-set method: returns (status, increment, active_rows, predicted_tension, residual),
status 0 solved, 1 infeasible, 2 iteration limit, 3 not convex. Without ``tension`` (and
``compliance``) the tension rows are left out. The GIL is kept: the call takes microseconds.)doc");
}

}  // namespace bindings
