// softservo._fem: the FEM core for Python. Declarations only; the logic lives in cpp/fem.
#include <pybind11/pybind11.h>

#include "convert.hpp"
#include "fem/linalg/threads.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_fem, m) {
  m.doc() = "Quasi-static corotational FEM of cable-driven soft robots (softservo's C++ core).";
  bindings::define_errors(m);
  bindings::define_model(m);
  bindings::define_workspace(m);
  bindings::define_reduced(m);
  bindings::define_regions(m);
  bindings::define_allocation(m);
  m.def("set_factor_threads", &fem::set_factor_threads, py::arg("n"),
        "Threads CHOLMOD and its BLAS may use per factorisation (default 1).");
  m.def("factor_threads", &fem::factor_threads);
  m.def("openblas_found", &fem::openblas_found,
        "Whether CHOLMOD's BLAS is OpenBLAS (its thread count is then controlled).");
  fem::set_factor_threads(1);
}
