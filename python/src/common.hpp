#pragma once
// What every binding file of the swept Python module shares: how NumPy arrays cross the boundary.
//
// The rule (the module's docstring says it to users):
//  - Bulk arrays (points, motion batches, mesh vertices) are taken as they are: an ndarray of the
//    documented dtype, shape and C order, else TypeError (dtype) or ValueError (shape, order)
//    naming the argument, what came and what to pass. A list or other sequence is converted once.
//  - Small vectors (a configuration q, a size, a pose) are converted from any sequence of numbers.
//  - Results are NumPy arrays that own the C++ result buffer (moved, not copied) where the C++
//    API hands one over; small per-motion results are copied into contiguous arrays.
// Inputs are validated here, at the edge, before any C++ call whose precondition is only an assert
// (an assert would abort the interpreter).
#include <cmath>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>

#include "swept/conventions.hpp"
#include "swept/robot_model.hpp"

namespace swept::python {

namespace py = pybind11;

/// "float64", "int32", ... of an array, or the Python type name of any other object.
inline std::string describeType(const py::handle& obj) {
  if (py::isinstance<py::array>(obj)) return py::str(py::reinterpret_borrow<py::array>(obj).dtype()).cast<std::string>();
  return py::str(py::type::handle_of(obj).attr("__name__")).cast<std::string>();
}

inline std::string shapeString(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

/// A bulk input array of dtype T and `ndim` dimensions; `cols` >= 0 fixes the last dimension.
/// `expected` describes the wanted shape in messages ("(N, 3)"). ndarrays are never converted:
/// a wrong dtype is a TypeError, a wrong shape or a non-C-contiguous array a ValueError. Other
/// objects (lists) are converted with numpy.asarray.
template <typename T>
py::array_t<T, py::array::c_style> bulkArray(const py::handle& obj, const char* what, int ndim, py::ssize_t cols,
                                             const char* expected) {
  const std::string dtype = py::str(py::dtype::of<T>()).cast<std::string>();
  py::array a;
  if (py::isinstance<py::array>(obj)) {
    a = py::reinterpret_borrow<py::array>(obj);
    if (!a.dtype().is(py::dtype::of<T>()) && !a.dtype().equal(py::dtype::of<T>()))
      throw py::type_error(std::string(what) + ": expected a " + dtype + " array of shape " + expected + ", got " +
                           describeType(obj) + "; convert it once with numpy.asarray(x, dtype=numpy." + dtype + ")");
  } else {
    try {
      a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(obj);
    } catch (const py::error_already_set&) {
      a = py::array();
    }
    if (!a) {
      PyErr_Clear();
      throw py::type_error(std::string(what) + ": expected a " + dtype + " array of shape " + expected + ", got " +
                           describeType(obj));
    }
  }
  if (a.ndim() != ndim || (cols >= 0 && a.shape(ndim - 1) != cols))
    throw py::value_error(std::string(what) + ": expected shape " + expected + ", got " + shapeString(a));
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(what) + ": expected a C-contiguous array, got strides that are not; pass "
                          "numpy.ascontiguousarray(x)");
  return py::array_t<T, py::array::c_style>(a);
}

/// A small vector of doubles from any sequence of numbers; `size` >= 0 requires that length.
inline Eigen::VectorXd toVector(const py::handle& obj, const std::string& what, int size = -1) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
  }
  if (!a) {
    PyErr_Clear();
    throw py::type_error(what + ": expected a sequence of numbers, got " + describeType(obj));
  }
  if (a.ndim() != 1)
    throw py::value_error(what + ": expected a 1-D sequence" + (size >= 0 ? " of " + std::to_string(size) + " values" : "") +
                          ", got shape " + shapeString(a));
  if (size >= 0 && a.shape(0) != size)
    throw py::value_error(what + ": expected " + std::to_string(size) + " values, got " + std::to_string(a.shape(0)));
  return Eigen::Map<const Eigen::VectorXd>(a.data(), a.shape(0));
}

/// A configuration of `robot`: dof() finite values (limits are the C++ API's to check).
inline Eigen::VectorXd toConfiguration(const RobotModel& robot, const py::handle& obj, const std::string& what) {
  Eigen::VectorXd q = toVector(obj, what, robot.dof());
  for (int j = 0; j < q.size(); ++j)
    if (!std::isfinite(q[j]))
      throw py::value_error(what + "[" + std::to_string(j) + "] (" + robot.activeJoint(j).name +
                            "): expected a finite value, got " + std::to_string(q[j]));
  return q;
}

/// A pose X_AB from a 4x4 homogeneous matrix (None: identity). The rotation must be orthonormal
/// with determinant +1 (within 1e-6) and the last row (0, 0, 0, 1).
inline Pose toPose(const py::handle& obj, const std::string& what) {
  if (obj.is_none()) return Pose::Identity();
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
  }
  if (!a) {
    PyErr_Clear();
    throw py::type_error(what + ": expected a 4x4 homogeneous matrix, got " + describeType(obj));
  }
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw py::value_error(what + ": expected a 4x4 homogeneous matrix, got shape " + shapeString(a));
  const Eigen::Matrix4d M = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data());
  if (!M.allFinite()) throw py::value_error(what + ": expected finite values");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 || R.determinant() < 0)
    throw py::value_error(what + ": expected a rotation (orthonormal, determinant +1) in the upper-left 3x3 block");
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-12)
    throw py::value_error(what + ": expected the last row (0, 0, 0, 1)");
  Pose X = Pose::Identity();
  X.linear() = R;
  X.translation() = M.topRightCorner<3, 1>();
  return X;
}

inline py::array_t<double> poseArray(const Pose& X) {
  py::array_t<double> out({4, 4});
  auto v = out.mutable_unchecked<2>();
  const Eigen::Matrix4d M = X.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v(r, c) = M(r, c);
  return out;
}

inline py::array_t<double> vectorArray(const Eigen::VectorXd& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

/// A NumPy array that takes over `values` (no copy): the vector lives in a capsule that the
/// array holds as its base.
template <typename T>
py::array_t<T> adopt(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<T>(std::move(values));
  py::capsule base(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owned->data(), base);
}

CollisionVariant parseVariant(const std::string& text);

void bindRobot(py::module_& m);
void bindNet(py::module_& m);
void bindExact(py::module_& m);
void bindClient(py::module_& m);

}  // namespace swept::python
