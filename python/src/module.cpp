// The extension module swept._swept; python/swept/__init__.py re-exports it as `swept`.
#include <exception>
#include <new>
#include <stdexcept>

#include "common.hpp"
#include "swept/error.hpp"

namespace swept::python {

CollisionVariant parseVariant(const std::string& text) {
  if (text == "detailed") return CollisionVariant::Detailed;
  if (text == "convex") return CollisionVariant::Convex;
  throw std::invalid_argument("collision variant: expected \"detailed\" or \"convex\", got \"" + text + "\"");
}

}  // namespace swept::python

namespace {
PyObject* g_infeasible_motion = nullptr;
}

PYBIND11_MODULE(_swept, m) {
  namespace py = pybind11;
  using namespace swept::python;
  m.doc() = R"doc(swept: neural implicit swept volumes for fast collision detection, from Python.

The C++ library (robot, motions, ground-truth swept SDF, network evaluators, FCL exact checker,
GCC-NN) and the sweptd client, with NumPy arrays in and out. Conventions as in C++: metres and
radians; signed distance positive outside, negative inside; touching is a collision; a motion is
free for margin e when its clearance is > e; poses X_AB are 4x4 homogeneous matrices (frame B in
frame A), points p_WQ are rows of an (N, 3) array in the robot base frame W.

Arrays: bulk inputs (points (N, 3) float32, motion batches (K, 2*dof) float32, mesh vertices)
must have the documented dtype, shape and C order: a wrong dtype raises TypeError, a wrong shape
or a non-contiguous array ValueError, each naming the argument and what to pass. Small vectors (a
configuration q) are converted from any sequence. Results are fresh NumPy arrays; the (K, N)
array of every distance takes over the C++ buffer without a copy.

Errors: bad input raises ValueError (C++ std::invalid_argument) with the C++ message; other
failures RuntimeError; a spline the arm cannot follow swept.InfeasibleMotion (a RuntimeError
with .reason and .s); a refused service request swept.ServiceError (.code, .message).

Threads: long calls (URDF loading, swept SDF, evaluate, exact checks, GCC-NN, client calls)
release the GIL. As in C++, one CpuEvaluator, ExactChecker or GccNn must not be used from two
threads at once; VkEngine and Client serialize calls themselves.)doc";

  // The contract (ARCHITECTURE.md, Errors): std::invalid_argument is bad input -> ValueError, any
  // other C++ exception RuntimeError, with the C++ message. pybind11 alone would turn
  // std::out_of_range into IndexError and std::length_error into ValueError. Registered first,
  // so it is tried after the more specific translators below; pybind11's own exceptions (our
  // TypeError / ValueError checks) and bad_alloc (MemoryError) pass through to its defaults.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const py::builtin_exception&) {
      throw;
    } catch (const py::error_already_set&) {
      throw;
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const std::exception& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });

  g_infeasible_motion = PyErr_NewExceptionWithDoc(
      "swept.InfeasibleMotion",
      "A motion the arm cannot follow (a spline through an unreachable pose, a joint limit, a singularity or a "
      "jump between IK branches). Attributes: reason (str), s (float, the path parameter where it failed).",
      PyExc_RuntimeError, nullptr);
  m.add_object("InfeasibleMotion", py::handle(g_infeasible_motion));
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const swept::InfeasibleMotion& e) {
      py::object exc = py::reinterpret_borrow<py::object>(g_infeasible_motion)(e.what());
      exc.attr("reason") = e.reason();
      exc.attr("s") = e.s();
      PyErr_SetObject(g_infeasible_motion, exc.ptr());
    }
  });

  bindRobot(m);
  bindNet(m);
  bindExact(m);
#ifdef SWEPT_PY_HAVE_CLIENT
  bindClient(m);
  m.attr("HAVE_CLIENT") = true;
#else
  m.attr("HAVE_CLIENT") = false;
#endif
#ifdef SWEPT_PY_HAVE_VK
  m.attr("HAVE_VULKAN") = true;
#else
  m.attr("HAVE_VULKAN") = false;
#endif
}
