// RobotModel, forward kinematics, the motion types, Path and the ground-truth swept SDF.
#include <optional>

#include <pybind11/stl.h>

#include <tbb/parallel_for.h>

#include "common.hpp"
#include "swept/kinematics.hpp"
#include "swept/motion.hpp"
#include "swept/swept_sdf.hpp"

namespace swept::python {

namespace {

LoadOptions loadOptions(const std::optional<std::vector<std::string>>& package_paths, double hull_spacing) {
  LoadOptions o;
  if (package_paths) o.package_path = *package_paths;
  o.hull_spacing = hull_spacing;
  return o;
}

// (L, 4, 4) link poses X_WL of one configuration, written into `out` at link-major offset.
void writePoses(const FkWorkspace& ws, double* out) {
  for (size_t l = 0; l < ws.X_WL.size(); ++l) {
    const Eigen::Matrix4d M = ws.X_WL[l].matrix();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) out[16 * l + 4 * r + c] = M(r, c);
  }
}

template <typename M>
M makeEndpoints(const py::object& q0, const py::object& q1) {
  return M{toVector(q0, "q0"), toVector(q1, "q1")};
}

PathOptions pathOptions(int linear_steps, double spline_step, double spline_rotation_radius, int spline_min_steps,
                        double spline_max_joint_step) {
  PathOptions o;
  o.linear_steps = linear_steps;
  o.spline_step = spline_step;
  o.spline_rotation_radius = spline_rotation_radius;
  o.spline_min_steps = spline_min_steps;
  o.spline_max_joint_step = spline_max_joint_step;
  return o;
}

// Signed distances of every point to one sweep, in parallel (Sweep::distance is const and
// thread-safe).
template <typename T>
py::array_t<double> sweepDistances(const SweptSdf& sdf, const Path& path, const py::object& points_obj,
                                   double query_tolerance) {
  const auto points = bulkArray<T>(points_obj, "points", 2, 3, "(N, 3)");
  const py::ssize_t n = points.shape(0);
  py::array_t<double> out(n);
  const T* p = points.data();
  double* d = out.mutable_data();
  for (py::ssize_t i = 0; i < 3 * n; ++i)
    if (!std::isfinite(static_cast<double>(p[i])))
      throw py::value_error("points: row " + std::to_string(i / 3) + " is not finite");
  {
    py::gil_scoped_release release;
    const SweptSdf::Sweep sweep = sdf.prepare(path);
    tbb::parallel_for(py::ssize_t{0}, n, [&](py::ssize_t i) {
      const Eigen::Vector3d x(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
      d[i] = query_tolerance > 0 ? sweep.distance(x, query_tolerance) : sweep.distance(x);
    });
  }
  return out;
}

py::array_t<double> sweptDistances(const SweptSdf& sdf, const Motion& motion, const py::object& points,
                                   double query_tolerance) {
  Path path = [&] {
    py::gil_scoped_release release;
    return Path::make(sdf.model(), motion);
  }();
  if (py::isinstance<py::array>(points)) {
    const py::dtype dtype = py::reinterpret_borrow<py::array>(points).dtype();
    if (dtype.equal(py::dtype::of<float>())) return sweepDistances<float>(sdf, path, points, query_tolerance);
    if (!dtype.equal(py::dtype::of<double>()))
      throw py::type_error("points: expected a float32 or float64 array of shape (N, 3), got " + describeType(points));
  }
  return sweepDistances<double>(sdf, path, points, query_tolerance);
}

}  // namespace

void bindRobot(py::module_& m) {
  py::class_<RobotModel>(m, "RobotModel", R"doc(An immutable robot built once from a URDF (urdfdom): joints, limits, links and
collision geometry in two variants ("detailed" as the URDF gives it, "convex": one hull per link).
Joint order: the URDF's active joints from base to tip.)doc")
      .def_static(
          "from_urdf",
          [](const std::string& path, std::optional<std::vector<std::string>> package_paths, double hull_spacing) {
            const LoadOptions o = loadOptions(package_paths, hull_spacing);
            py::gil_scoped_release release;
            return RobotModel::fromUrdfFile(path, o);
          },
          py::arg("path"), py::arg("package_paths") = py::none(), py::arg("hull_spacing") = 0.01,
          R"doc(Parses a URDF file; relative mesh paths resolve against its folder.

package_paths: folders searched for package://NAME/... (a folder named NAME is that package,
else NAME is looked up inside it); None uses ROS_PACKAGE_PATH; the URDF's own folder and its
ancestors are tried last. hull_spacing: sample spacing (m) for the convex variant.
Raises ValueError (naming file and element) for a bad description.)doc")
      .def_static(
          "from_urdf_string",
          [](const std::string& xml, const std::string& base_dir, const std::string& origin,
             std::optional<std::vector<std::string>> package_paths, double hull_spacing) {
            const LoadOptions o = loadOptions(package_paths, hull_spacing);
            py::gil_scoped_release release;
            return RobotModel::fromUrdfString(xml, base_dir, origin, o);
          },
          py::arg("xml"), py::arg("base_dir") = ".", py::arg("origin") = "<string>", py::arg("package_paths") = py::none(),
          py::arg("hull_spacing") = 0.01, "As from_urdf, from URDF text; base_dir resolves relative mesh paths.")
      .def_property_readonly("name", &RobotModel::name)
      .def_property_readonly("urdf_hash", &RobotModel::urdfHash, "FNV-1a 64 hash of the URDF text (network files record it).")
      .def_property_readonly("source_path", &RobotModel::sourcePath)
      .def_property_readonly("dof", &RobotModel::dof, "Number of active joints (length of a configuration).")
      .def_property_readonly("lower_limits", [](const RobotModel& r) { return vectorArray(r.lowerLimits()); })
      .def_property_readonly("upper_limits", [](const RobotModel& r) { return vectorArray(r.upperLimits()); })
      .def_property_readonly(
          "limits", [](const RobotModel& r) { return py::make_tuple(vectorArray(r.lowerLimits()), vectorArray(r.upperLimits())); },
          "(lower, upper) joint position limits, (dof,) each; +-inf for continuous joints.")
      .def_property_readonly("sampling_lower", [](const RobotModel& r) { return vectorArray(r.samplingLower()); })
      .def_property_readonly("sampling_upper", [](const RobotModel& r) { return vectorArray(r.samplingUpper()); },
                             "Upper end of the sampling range: the limits, with [-pi, pi] for continuous joints.")
      .def_property_readonly(
          "joint_names",
          [](const RobotModel& r) {
            std::vector<std::string> names;
            for (int j = 0; j < r.dof(); ++j) names.push_back(r.activeJoint(j).name);
            return names;
          },
          "Names of the active joints, in configuration order.")
      .def_property_readonly(
          "link_names",
          [](const RobotModel& r) {
            std::vector<std::string> names;
            for (const auto& l : r.links()) names.push_back(l.name);
            return names;
          },
          "Names of every link, in the order of forward_kinematics' first axis.")
      .def("link_index", &RobotModel::linkIndex, py::arg("name"))
      .def_property_readonly("flange_link", &RobotModel::flangeLink, "Index of the link a spline motion moves.")
      .def_property_readonly("chain_tip", &RobotModel::chainTip)
      .def(
          "check_configuration",
          [](const RobotModel& r, const py::object& q, const std::string& what) { r.checkConfiguration(toVector(q, what), what); },
          py::arg("q"), py::arg("what") = "q",
          "Raises ValueError unless q has dof finite values within the limits.")
      .def(
          "forward_kinematics",
          [](const RobotModel& r, const py::object& q_obj) {
            py::array_t<double, py::array::c_style | py::array::forcecast> qa;
            try {
              qa = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(q_obj);
            } catch (const py::error_already_set&) {
            }
            if (!qa) {
              PyErr_Clear();
              throw py::type_error("q: expected a sequence of numbers, got " + describeType(q_obj));
            }
            const int dof = r.dof();
            if (qa.ndim() > 2 || qa.ndim() == 0 || qa.shape(qa.ndim() - 1) != dof)
              throw py::value_error("q: expected shape (" + std::to_string(dof) + ",) or (M, " + std::to_string(dof) +
                                    "), got " + shapeString(qa));
            const py::ssize_t n = qa.ndim() == 2 ? qa.shape(0) : 1, links = static_cast<py::ssize_t>(r.links().size());
            for (py::ssize_t i = 0; i < n * dof; ++i)
              if (!std::isfinite(qa.data()[i]))
                throw py::value_error("q: " + (qa.ndim() == 2 ? "row " + std::to_string(i / dof) + " " : std::string()) +
                                      "value " + std::to_string(i % dof) + " (" + r.activeJoint(static_cast<int>(i % dof)).name +
                                      ") is not finite");
            std::vector<py::ssize_t> shape{links, 4, 4};
            if (qa.ndim() == 2) shape.insert(shape.begin(), n);
            py::array_t<double> out(shape);
            double* o = out.mutable_data();
            const double* q = qa.data();
            py::gil_scoped_release release;
            FkWorkspace ws(r);
            for (py::ssize_t i = 0; i < n; ++i) {
              forwardKinematics(r, ws, Eigen::Map<const Eigen::VectorXd>(q + i * dof, dof));
              writePoses(ws, o + 16 * links * i);
            }
            return out;
          },
          py::arg("q"),
          R"doc(Link poses X_WL as an (L, 4, 4) array indexed like link_names, for a configuration q
(dof values); a batch (M, dof) gives (M, L, 4, 4). Limits are not enforced (check_configuration does).)doc")
      .def("summary", &RobotModel::summary)
      .def("__repr__", [](const RobotModel& r) {
        return "<swept.RobotModel '" + r.name() + "' dof=" + std::to_string(r.dof()) + " links=" +
               std::to_string(r.links().size()) + ">";
      });

  py::class_<LinearMotion>(m, "LinearMotion", "Joint-space linear motion q(s) = q0 + s (q1 - q0).")
      .def(py::init(&makeEndpoints<LinearMotion>), py::arg("q0"), py::arg("q1"))
      .def_property("q0", [](const LinearMotion& x) { return vectorArray(x.q0); },
                    [](LinearMotion& x, const py::object& v) { x.q0 = toVector(v, "q0"); })
      .def_property("q1", [](const LinearMotion& x) { return vectorArray(x.q1); },
                    [](LinearMotion& x, const py::object& v) { x.q1 = toVector(v, "q1"); })
      .def_property_readonly("type", [](const LinearMotion&) { return MotionTraits<LinearMotion>::name; })
      .def("__repr__", [](const LinearMotion& x) {
        return "LinearMotion(q0=" + py::repr(vectorArray(x.q0)).cast<std::string>() + ", q1=" +
               py::repr(vectorArray(x.q1)).cast<std::string>() + ")";
      });
  py::class_<SplineMotion>(m, "SplineMotion",
                           R"doc(Task-space motion: the flange moves on a straight line (orientation by slerp) from
FK(q0) to FK(q1), joints by IK at equidistant flange steps; it must end on q1 itself.)doc")
      .def(py::init(&makeEndpoints<SplineMotion>), py::arg("q0"), py::arg("q1"))
      .def_property("q0", [](const SplineMotion& x) { return vectorArray(x.q0); },
                    [](SplineMotion& x, const py::object& v) { x.q0 = toVector(v, "q0"); })
      .def_property("q1", [](const SplineMotion& x) { return vectorArray(x.q1); },
                    [](SplineMotion& x, const py::object& v) { x.q1 = toVector(v, "q1"); })
      .def_property_readonly("type", [](const SplineMotion&) { return MotionTraits<SplineMotion>::name; })
      .def("__repr__", [](const SplineMotion& x) {
        return "SplineMotion(q0=" + py::repr(vectorArray(x.q0)).cast<std::string>() + ", q1=" +
               py::repr(vectorArray(x.q1)).cast<std::string>() + ")";
      });
  py::class_<CompositeMotion>(m, "CompositeMotion",
                              "Segments (LinearMotion or SplineMotion) through via points; each starts where the previous ended.")
      .def(py::init([](std::vector<Segment> segments) { return CompositeMotion{std::move(segments)}; }), py::arg("segments"))
      .def_readwrite("segments", &CompositeMotion::segments)
      .def_property_readonly("type", [](const CompositeMotion&) { return MotionTraits<CompositeMotion>::name; })
      .def_property_readonly("q0", [](const CompositeMotion& x) {
        const Motion motion{x};
        return vectorArray(startOf(motion));
      })
      .def_property_readonly("q1", [](const CompositeMotion& x) {
        const Motion motion{x};
        return vectorArray(goalOf(motion));
      })
      .def("__repr__", [](const CompositeMotion& x) {
        return "<swept.CompositeMotion with " + std::to_string(x.segments.size()) + " segments>";
      });

  py::class_<Path>(m, "Path", R"doc(A motion made evaluable: q(s) for s in [0, 1], piecewise linear between its knots.

Path(robot, motion, linear_steps=200, spline_step=0.005, spline_rotation_radius=0.1,
spline_min_steps=10, spline_max_joint_step=0.15) validates every configuration (ValueError) and,
for splines, runs IK along the flange line (InfeasibleMotion when the arm cannot follow).)doc")
      .def(py::init([](const RobotModel& robot, const Motion& motion, int linear_steps, double spline_step,
                       double spline_rotation_radius, int spline_min_steps, double spline_max_joint_step) {
             const PathOptions o = pathOptions(linear_steps, spline_step, spline_rotation_radius, spline_min_steps,
                                               spline_max_joint_step);
             py::gil_scoped_release release;
             return Path::make(robot, motion, o);
           }),
           py::arg("robot"), py::arg("motion"), py::arg("linear_steps") = 200, py::arg("spline_step") = 0.005,
           py::arg("spline_rotation_radius") = 0.1, py::arg("spline_min_steps") = 10, py::arg("spline_max_joint_step") = 0.15)
      .def_property_readonly("dof", &Path::dof)
      .def_property_readonly("type", [](const Path& p) { return std::string(toString(p.type())); })
      .def_property_readonly("steps", &Path::steps, "The path's own steps (knots - 1).")
      .def(
          "at",
          [](const Path& p, double s) {
            if (!std::isfinite(s)) throw py::value_error("s: expected a finite value in [0, 1]");
            return vectorArray(p.at(s));
          },
          py::arg("s"), "q(s), s clamped to [0, 1].")
      .def(
          "discretize",
          [](const Path& p, int n) {
            if (n < 1) throw py::value_error("n: expected at least 1 step, got " + std::to_string(n));
            const std::vector<Eigen::VectorXd> qs = p.discretize(n);
            py::array_t<double> out({static_cast<py::ssize_t>(qs.size()), static_cast<py::ssize_t>(p.dof())});
            double* o = out.mutable_data();
            for (size_t k = 0; k < qs.size(); ++k) std::copy(qs[k].data(), qs[k].data() + p.dof(), o + k * p.dof());
            return out;
          },
          py::arg("n"), "n + 1 configurations at s = k / n as an (n + 1, dof) array.")
      .def_property_readonly(
          "knots",
          [](py::object self) {
            // Eigen's dof x (steps + 1) column-major knots are an (steps + 1, dof) C array: a view.
            const Path& p = self.cast<const Path&>();
            const Eigen::MatrixXd& k = p.knots();
            py::array_t<double> view({static_cast<py::ssize_t>(k.cols()), static_cast<py::ssize_t>(k.rows())},
                                     {static_cast<py::ssize_t>(k.rows() * sizeof(double)), static_cast<py::ssize_t>(sizeof(double))},
                                     k.data(), self);
            py::detail::array_proxy(view.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
            return view;
          },
          "The path's own configurations, (steps + 1, dof), read-only view at s = knot_s.")
      .def_property_readonly("knot_s", [](const Path& p) {
        py::array_t<double> out(static_cast<py::ssize_t>(p.knotS().size()));
        std::copy(p.knotS().begin(), p.knotS().end(), out.mutable_data());
        return out;
      });

  py::class_<SweptSdf>(m, "SweptSdf", R"doc(Ground-truth signed distance from points to a motion's swept volume (continuous s).

SweptSdf(robot, variant="detailed", tolerance=5e-4): outside, the value d satisfies
f <= d <= f + tolerance for the true distance f; inside it is minus the largest depth in any one
collision element (never deeper than the truth). Keeps robot alive.)doc")
      .def(py::init([](const RobotModel& robot, const std::string& variant, double tolerance) {
             return SweptSdf(robot, parseVariant(variant), tolerance);
           }),
           py::arg("robot"), py::arg("variant") = "detailed", py::arg("tolerance") = 5e-4, py::keep_alive<1, 2>())
      .def_property_readonly("tolerance", &SweptSdf::tolerance)
      .def("distance", &sweptDistances, py::arg("motion"), py::arg("points"), py::arg("query_tolerance") = 0.0,
           R"doc(Signed distance (m) of each point (N, 3) float32 or float64 to the motion's swept volume, (N,) float64.
query_tolerance > tolerance trades accuracy for speed. Runs on every core without the GIL.)doc");

  m.def(
      "swept_sdf",
      [](const RobotModel& robot, const Motion& motion, const py::object& points, double tolerance, const std::string& variant) {
        const SweptSdf sdf(robot, parseVariant(variant), tolerance);
        return sweptDistances(sdf, motion, points, 0.0);
      },
      py::arg("robot"), py::arg("motion"), py::arg("points"), py::arg("tolerance") = 5e-4, py::arg("variant") = "detailed",
      "Ground-truth signed distances (N,) of points (N, 3) to the motion's swept volume: SweptSdf(robot, variant, tolerance).distance(motion, points).");
}

}  // namespace swept::python
