// NumPy <-> Eigen conversions shared by the bindings, with shape checks that name the argument.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "fem/base/errors.hpp"
#include "fem/base/types.hpp"

namespace bindings {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<int, py::array::c_style | py::array::forcecast>;

// Raises ValueError naming `what` unless `a` has `cols` columns (and `rows` rows if >= 0).
inline void check_shape(const py::buffer_info& a, long rows, long cols, const std::string& what) {
  const bool ok = a.ndim == 2 && a.shape[1] == cols && (rows < 0 || a.shape[0] == rows);
  if (!ok) {
    std::string shape = "(";
    for (ssize_t i = 0; i < a.ndim; ++i) shape += (i ? ", " : "") + std::to_string(a.shape[i]);
    shape += a.ndim == 1 ? ",)" : ")";
    throw fem::InputError(what + " must have shape (" + (rows < 0 ? "n" : std::to_string(rows)) +
                          ", " + std::to_string(cols) + "), got " + shape);
  }
}

inline fem::VecX to_vector(const Array& a, long size, const std::string& what) {
  const auto info = a.request();
  if (info.ndim != 1 || (size >= 0 && info.shape[0] != size)) {
    throw fem::InputError(what + " must be a vector of length " + std::to_string(size) +
                          ", got an array of " + std::to_string(info.size) + " values with " +
                          std::to_string(info.ndim) + " dimension(s)");
  }
  return Eigen::Map<const fem::VecX>(a.data(), info.shape[0]);
}

// A 2-D NumPy array as an Eigen matrix (copied), with `rows` rows and `cols` columns (any
// number where < 0); InputError naming `what` otherwise.
inline fem::MatX row_major(const Array& a, long rows, long cols, const std::string& what) {
  const auto info = a.request();
  const bool ok =
      info.ndim == 2 && (rows < 0 || info.shape[0] == rows) && (cols < 0 || info.shape[1] == cols);
  if (!ok) {
    auto size = [](long n, const char* any) {
      return n < 0 ? std::string(any) : std::to_string(n);
    };
    throw fem::InputError(what + " must have shape (" + size(rows, "n") + ", " + size(cols, "m") +
                          ")");
  }
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      a.data(), info.shape[0], info.shape[1]);
}

inline fem::RowPoints to_points(const Array& a, long rows, const std::string& what) {
  const auto info = a.request();
  check_shape(info, rows, 3, what);
  return Eigen::Map<const fem::RowPoints>(a.data(), info.shape[0], 3);
}

// (n, 3) NumPy copy of 3 x n column-major points.
inline py::array_t<double> points_array(const fem::Points& p) {
  py::array_t<double> out({static_cast<py::ssize_t>(p.cols()), py::ssize_t{3}});
  std::copy(p.data(), p.data() + p.size(), out.mutable_data());
  return out;
}

inline py::array_t<double> vector_array(const fem::VecX& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

inline py::array_t<double> matrix_array(const fem::MatX& m) {
  py::array_t<double> out({static_cast<py::ssize_t>(m.rows()), static_cast<py::ssize_t>(m.cols())});
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      out.mutable_data(), m.rows(), m.cols()) = m;
  return out;
}

void define_errors(py::module_& m);
void define_model(py::module_& m);
void define_workspace(py::module_& m);
void define_reduced(py::module_& m);
void define_regions(py::module_& m);
void define_allocation(py::module_& m);

}  // namespace bindings
