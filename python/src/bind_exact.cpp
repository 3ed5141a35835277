// Scene, ExactChecker (FCL), GccNn / Gcc0 (the paper's Algorithm 1 and its baseline), box world.
#include <pybind11/stl.h>

#include "common.hpp"
#include "swept/box_world.hpp"
#include "swept/exact_checker.hpp"
#include "swept/gcc_nn.hpp"
#include "swept/mesh_io.hpp"
#include "swept/scene.hpp"

namespace swept::python {

namespace {

PointCloud toCloud(const py::object& obj, const char* what) {
  const auto a = bulkArray<float>(obj, what, 2, 3, "(N, 3)");
  return Eigen::Map<const PointCloud>(a.data(), a.shape(0), 3);
}

py::array_t<float> cloudArray(const PointCloud& c) {
  py::array_t<float> out({static_cast<py::ssize_t>(c.rows()), py::ssize_t{3}});
  std::copy(c.data(), c.data() + c.size(), out.mutable_data());
  return out;
}

MeshPtr toMesh(const py::object& vertices_obj, const py::object& triangles_obj, const std::string& source) {
  const auto v = bulkArray<double>(vertices_obj, "vertices", 2, 3, "(V, 3)");
  // Triangles of any integer dtype (int32 from Scene.meshes, int64 from NumPy's defaults); the
  // index range is checked below.
  py::object tri = triangles_obj;
  if (py::isinstance<py::array>(tri) && std::string("iu").find(py::reinterpret_borrow<py::array>(tri).dtype().kind()) != std::string::npos)
    tri = py::module_::import("numpy").attr("ascontiguousarray")(tri, "int64");
  const auto t = bulkArray<int64_t>(tri, "triangles", 2, 3, "(T, 3)");
  auto mesh = std::make_shared<TriangleMesh>();
  mesh->source = source;
  for (py::ssize_t i = 0; i < v.shape(0); ++i) mesh->vertices.emplace_back(v.at(i, 0), v.at(i, 1), v.at(i, 2));
  for (py::ssize_t i = 0; i < t.shape(0); ++i) {
    for (int c = 0; c < 3; ++c)
      if (t.at(i, c) < 0 || t.at(i, c) >= v.shape(0))
        throw py::value_error("triangles: row " + std::to_string(i) + " indexes vertex " + std::to_string(t.at(i, c)) +
                              ", expected 0.." + std::to_string(v.shape(0) - 1));
    mesh->triangles.emplace_back(static_cast<int>(t.at(i, 0)), static_cast<int>(t.at(i, 1)), static_cast<int>(t.at(i, 2)));
  }
  return mesh;
}

py::tuple meshArrays(const TriangleMesh& mesh) {
  py::array_t<double> v({static_cast<py::ssize_t>(mesh.vertices.size()), py::ssize_t{3}});
  py::array_t<int32_t> t({static_cast<py::ssize_t>(mesh.triangles.size()), py::ssize_t{3}});
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    for (int c = 0; c < 3; ++c) v.mutable_at(i, c) = mesh.vertices[i][c];
  for (size_t i = 0; i < mesh.triangles.size(); ++i)
    for (int c = 0; c < 3; ++c) t.mutable_at(i, c) = mesh.triangles[i][c];
  return py::make_tuple(v, t);
}

CheckMode mode(const std::string& text) { return parseCheckMode(text); }

NetworkCallMode networkCall(const std::string& text) {
  if (text == "batch") return NetworkCallMode::Batch;
  if (text == "per_motion") return NetworkCallMode::PerMotion;
  throw std::invalid_argument("network_call: expected \"batch\" or \"per_motion\", got \"" + text + "\"");
}

GccOptions gccOptions(double margin, const std::string& check_mode, const std::string& network_call,
                      double first_loop_slack = GccOptions{}.first_loop_slack) {
  if (!std::isfinite(margin) || margin < 0)
    throw std::invalid_argument("margin: expected a finite value >= 0 (m), got " + std::to_string(margin));
  if (!std::isfinite(first_loop_slack) || first_loop_slack < 0)
    throw std::invalid_argument("first_loop_slack: expected a finite value >= 0 (m), got " + std::to_string(first_loop_slack));
  GccOptions o;
  o.margin = margin;
  o.first_loop_slack = first_loop_slack;
  o.mode = mode(check_mode);
  o.network = networkCall(network_call);
  return o;
}

std::string optionalRepr(const std::optional<double>& v) { return v ? std::to_string(*v) : "None"; }

}  // namespace

void bindExact(py::module_& m) {
  py::class_<Scene>(m, "Scene", R"doc(The environment: solid boxes and triangle meshes for the exact checker, a point cloud
for the network (and, on request, as an octree for the exact checker).

Scene(points=None, description=""), then add_box / add_mesh / add_mesh_file. Poses are 4x4 X_WB.)doc")
      .def(py::init([](const py::object& points, const std::string& description) {
             Scene s;
             if (!points.is_none()) s.points = toCloud(points, "points");
             s.description = description;
             return s;
           }),
           py::arg("points") = py::none(), py::arg("description") = "")
      .def(
          "add_box",
          [](Scene& s, const py::object& size, const py::object& pose) {
            BoxObstacle b;
            b.size = toVector(size, "size", 3);
            b.X_WB = toPose(pose, "pose");
            s.boxes.push_back(b);
          },
          py::arg("size"), py::arg("pose") = py::none(),
          "A solid box of full side lengths size (3,), centre and axes given by pose X_WB (None: identity).")
      .def(
          "add_mesh",
          [](Scene& s, const py::object& vertices, const py::object& triangles, const py::object& pose, const std::string& name) {
            s.meshes.push_back({toMesh(vertices, triangles, name.empty() ? "python mesh" : name), toPose(pose, "pose"), name});
          },
          py::arg("vertices"), py::arg("triangles"), py::arg("pose") = py::none(), py::arg("name") = "",
          R"doc(A triangle mesh: vertices (V, 3) float64, triangles (T, 3) of an integer dtype (counter-clockwise from outside),
placed by pose X_WM. A closed convex mesh is a solid; any other mesh a surface only.)doc")
      .def(
          "add_mesh_file",
          [](Scene& s, const std::string& path, const py::object& pose, const py::object& scale, const std::string& name) {
            const Eigen::Vector3d k = scale.is_none() ? Eigen::Vector3d::Ones() : Eigen::Vector3d(toVector(scale, "scale", 3));
            s.meshes.push_back({loadMesh(path, k), toPose(pose, "pose"), name.empty() ? path : name});
          },
          py::arg("path"), py::arg("pose") = py::none(), py::arg("scale") = py::none(), py::arg("name") = "",
          "A mesh file (STL, OBJ, DAE, ... via assimp), scaled per axis, placed by pose X_WM.")
      .def_property(
          "points", [](const Scene& s) { return cloudArray(s.points); },
          [](Scene& s, const py::object& p) { s.points = toCloud(p, "points"); },
          // A copy, not a view: assigning a new cloud frees the old buffer, which a view would outlive.
          "The point cloud p_WQ, (N, 3) float32 (a copy; assign to replace it).")
      .def_readwrite("description", &Scene::description)
      .def_property_readonly(
          "boxes",
          [](const Scene& s) {
            py::list out;
            for (const auto& b : s.boxes) out.append(py::make_tuple(vectorArray(b.size), poseArray(b.X_WB)));
            return out;
          },
          "[(size (3,), pose (4, 4)), ...]")
      .def_property_readonly(
          "meshes",
          [](const Scene& s) {
            py::list out;
            for (const auto& mo : s.meshes) {
              py::tuple vt = meshArrays(*mo.mesh);
              out.append(py::make_tuple(vt[0], vt[1], poseArray(mo.X_WM), mo.name));
            }
            return out;
          },
          "[(vertices (V, 3), triangles (T, 3), pose (4, 4), name), ...]")
      .def("validate", &Scene::validate, "ValueError naming the first bad element.")
      .def("__repr__", [](const Scene& s) {
        return "<swept.Scene " + std::to_string(s.boxes.size()) + " boxes, " + std::to_string(s.meshes.size()) + " meshes, " +
               std::to_string(s.points.rows()) + " points" + (s.description.empty() ? "" : ": " + s.description) + ">";
      });

  py::class_<Certificate>(m, "Certificate", "Certified mode: intervals of s proven clear, with their lower bounds.")
      .def_property_readonly(
          "intervals",
          [](const Certificate& c) {
            py::array_t<double> out({static_cast<py::ssize_t>(c.intervals.size()), py::ssize_t{3}});
            for (size_t i = 0; i < c.intervals.size(); ++i) {
              out.mutable_at(i, 0) = c.intervals[i].s0;
              out.mutable_at(i, 1) = c.intervals[i].s1;
              out.mutable_at(i, 2) = c.intervals[i].lower_bound;
            }
            return out;
          },
          "(M, 3) rows (s0, s1, lower_bound), covering [0, 1] in order when the motion is free.")
      .def_readonly("min_lower_bound", &Certificate::min_lower_bound)
      .def_readonly("bisections", &Certificate::bisections);

  py::class_<ExactResult>(m, "ExactResult", "The exact checker's verdict on one motion (host/include/swept/exact_checker.hpp).")
      .def_property_readonly("mode", [](const ExactResult& r) { return std::string(toString(r.mode)); })
      .def_readonly("margin", &ExactResult::margin)
      .def_readonly("free", &ExactResult::free, "clearance > margin, as this mode proves it")
      .def_readonly("decided", &ExactResult::decided, "certified only: False when the budget ran out (then free is False)")
      .def_readonly("clearance", &ExactResult::clearance,
                    "discrete: minimum signed distance over the steps (m); certified: minimum over its samples; decision: None")
      .def_readonly("critical_step", &ExactResult::critical_step)
      .def_readonly("critical_s", &ExactResult::critical_s)
      .def_readonly("configurations", &ExactResult::configurations)
      .def_readonly("fcl_queries", &ExactResult::fcl_queries)
      .def_readonly("fcl_mesh_queries", &ExactResult::fcl_mesh_queries)
      .def_readonly("fcl_failures", &ExactResult::fcl_failures)
      .def_readonly("failure", &ExactResult::failure)
      .def_readonly("seconds", &ExactResult::seconds)
      .def_readonly("certificate", &ExactResult::certificate)
      .def("__repr__", [](const ExactResult& r) {
        return std::string("<swept.ExactResult ") + toString(r.mode) + " free=" + (r.free ? "True" : "False") +
               " clearance=" + optionalRepr(r.clearance) + " critical_step=" + std::to_string(r.critical_step) + ">";
      });

  py::class_<ExactChecker>(m, "ExactChecker", R"doc(FCL clearance of the robot's motions against a Scene: the ground truth GccNn trusts.

ExactChecker(robot, scene, robot_geometry="detailed", scene_geometry="obstacles",
boxes_as_meshes=False, octree_resolution=0.01, steps=200, certified_max_depth=24,
certified_max_samples=20000). scene_geometry "obstacles" (boxes, meshes) or "point_cloud" (the
points as an octree). The scene is copied in; robot is kept alive. Not for two threads at once.)doc")
      .def(py::init([](const RobotModel& robot, const Scene& scene, const std::string& robot_geometry,
                       const std::string& scene_geometry, bool boxes_as_meshes, double octree_resolution, int steps,
                       int certified_max_depth, int certified_max_samples) {
             ExactCheckerOptions o;
             o.robot_geometry = parseVariant(robot_geometry);
             if (scene_geometry == "obstacles") o.scene_geometry = SceneGeometry::Obstacles;
             else if (scene_geometry == "point_cloud") o.scene_geometry = SceneGeometry::PointCloud;
             else throw std::invalid_argument("scene_geometry: expected \"obstacles\" or \"point_cloud\", got \"" + scene_geometry + "\"");
             o.boxes_as_meshes = boxes_as_meshes;
             o.octree_resolution = octree_resolution;
             o.steps = steps;
             o.certified_max_depth = certified_max_depth;
             o.certified_max_samples = certified_max_samples;
             py::gil_scoped_release release;
             return std::make_unique<ExactChecker>(robot, scene, o);
           }),
           py::arg("robot"), py::arg("scene"), py::arg("robot_geometry") = "detailed", py::arg("scene_geometry") = "obstacles",
           py::arg("boxes_as_meshes") = false, py::arg("octree_resolution") = 0.01, py::arg("steps") = 200,
           py::arg("certified_max_depth") = 24, py::arg("certified_max_samples") = 20000, py::keep_alive<1, 2>())
      .def(
          "check",
          [](ExactChecker& c, const Motion& motion, const std::string& check_mode, double margin) {
            const CheckMode cm = mode(check_mode);
            py::gil_scoped_release release;
            return c.check(motion, cm, margin);
          },
          py::arg("motion"), py::arg("mode") = "discrete", py::arg("margin") = 0.0,
          R"doc(Checks a motion in mode "discrete" (the paper's: signed distance at steps + 1 configurations),
"decision" (yes/no, fastest) or "certified" (continuous time). Free means clearance > margin.
ValueError for a bad motion or margin, InfeasibleMotion for a spline the arm cannot follow.)doc")
      .def(
          "check",
          [](ExactChecker& c, const Path& path, const std::string& check_mode, double margin) {
            const CheckMode cm = mode(check_mode);
            py::gil_scoped_release release;
            return c.check(path, cm, margin);
          },
          py::arg("path"), py::arg("mode") = "discrete", py::arg("margin") = 0.0, "As above, on a prepared Path.")
      .def(
          "distance",
          [](ExactChecker& c, const py::object& q) {
            const Eigen::VectorXd v = toVector(q, "q");
            py::gil_scoped_release release;
            return c.distance(v);
          },
          py::arg("q"), "Signed distance (m) of the robot at configuration q to the scene.")
      .def(
          "collides",
          [](ExactChecker& c, const py::object& q) {
            const Eigen::VectorXd v = toVector(q, "q");
            py::gil_scoped_release release;
            return c.collides(v);
          },
          py::arg("q"), "True when the robot at q touches or penetrates the scene.")
      .def("reproduction", &ExactChecker::reproduction, py::arg("motion"), py::arg("s"), py::arg("what") = "",
           "Paste-able C++ reproducing a check of motion at s (robot, configurations, every pose).")
      .def("describe", &ExactChecker::describe)
      .def_property_readonly("robot_elements", &ExactChecker::robotElements);

  py::class_<GccOutcome>(m, "GccOutcome", "What GccNn.run or Gcc0.run found, with its counters and timings.")
      .def_readonly("motion", &GccOutcome::motion, "index of the first verified free motion, None when none is free")
      .def_readonly("clearance", &GccOutcome::clearance, "its exact clearance (certified: the proven bound; decision: None)")
      .def_readonly("exact_checks", &GccOutcome::exact_checks)
      .def_readonly("network_checks", &GccOutcome::network_checks, "network rows evaluated (segments for composites)")
      .def_readonly("network_calls", &GccOutcome::network_calls)
      .def_readonly("second_loop", &GccOutcome::second_loop, "GccNn reached its second loop")
      .def_readonly("exact_seconds", &GccOutcome::exact_seconds)
      .def_readonly("network_seconds", &GccOutcome::network_seconds)
      .def_readonly("checked", &GccOutcome::checked, "motions exact-checked, in order")
      .def_property_readonly("total_seconds", &GccOutcome::totalSeconds)
      .def("__repr__", [](const GccOutcome& o) {
        return "<swept.GccOutcome motion=" + (o.motion ? std::to_string(*o.motion) : std::string("None")) +
               " clearance=" + optionalRepr(o.clearance) + " exact_checks=" + std::to_string(o.exact_checks) +
               " network_checks=" + std::to_string(o.network_checks) + ">";
      });

  py::class_<GccNn>(m, "GccNn", R"doc(GCC-NN, the paper's Algorithm 1: find the first motion of a set whose exact clearance
exceeds the margin, using the network only to order the exact checks.

GccNn(exact, network, margin=0.005, mode="discrete", network_call="batch", first_loop_slack=0.005)
  exact:   an ExactChecker for the robot and scene (kept alive).
  network: a CpuEvaluator or VkEngine (kept alive).
  margin:  e in metres; free means exact clearance > e.
  mode:    the exact checker's mode, "discrete", "decision" or "certified".
  network_call: "batch" (one evaluator call on every motion before the first loop) or
           "per_motion" (the paper's: one call per motion as the first loop reaches it).
  first_loop_slack: metres; the first loop checks motions predicted > margin - first_loop_slack
           (GccOptions::first_loop_slack; 0: the paper's Algorithm 1).

run(motions, cloud) asks the network for every motion's predicted clearance over cloud
((N, 3) float32), exact-checks in the given order those predicted > margin - first_loop_slack (the first loop), then
the rest by descending prediction (the second loop), and returns a GccOutcome: motion (index or
None), clearance, exact_checks, network_checks, network_calls, second_loop, exact_seconds,
network_seconds, checked. Only the exact checker can call a motion free. A spline the arm cannot
follow counts as a check that is not free. predictions holds the last run's predictions (K,).
The GIL is released during run; not for two threads at once.)doc")
      .def(py::init([](ExactChecker& exact, ClearanceEvaluator& network, double margin, const std::string& check_mode,
                       const std::string& network_call, double first_loop_slack) {
             return std::make_unique<GccNn>(exact, network, gccOptions(margin, check_mode, network_call, first_loop_slack));
           }),
           py::arg("exact"), py::arg("network"), py::arg("margin") = 0.005, py::arg("mode") = "discrete",
           py::arg("network_call") = "batch", py::arg("first_loop_slack") = GccOptions{}.first_loop_slack,
           py::keep_alive<1, 2>(), py::keep_alive<1, 3>())
      .def(
          "run",
          [](GccNn& g, const std::vector<Motion>& motions, const py::object& cloud) {
            const PointCloud c = toCloud(cloud, "cloud");
            py::gil_scoped_release release;
            return g.run(motions, c);
          },
          py::arg("motions"), py::arg("cloud"), "Runs Algorithm 1 over motions (a list) in their order; see the class doc.")
      .def_property_readonly("predictions", [](const GccNn& g) {
        py::array_t<float> out(static_cast<py::ssize_t>(g.predictions().size()));
        std::copy(g.predictions().begin(), g.predictions().end(), out.mutable_data());
        return out;
      }, "The last run's predicted clearance per motion (m), (K,) float32.");

  py::class_<Gcc0>(m, "Gcc0", R"doc(GCC0, the baseline: exact-check the motions in their given order until one is free.

Gcc0(exact, margin=0.005, mode="discrete"); run(motions) -> GccOutcome (network counters 0).)doc")
      .def(py::init([](ExactChecker& exact, double margin, const std::string& check_mode) {
             return std::make_unique<Gcc0>(exact, gccOptions(margin, check_mode, "batch"));
           }),
           py::arg("exact"), py::arg("margin") = 0.005, py::arg("mode") = "discrete", py::keep_alive<1, 2>())
      .def(
          "run",
          [](Gcc0& g, const std::vector<Motion>& motions) {
            py::gil_scoped_release release;
            return g.run(motions);
          },
          py::arg("motions"));

  py::class_<BoxWorld>(m, "BoxWorld", "One scene of the paper's box-world experiment: scene, start, motions (LinearMotion start -> goal).")
      .def_readonly("scene", &BoxWorld::scene)
      .def_property_readonly("start", [](const BoxWorld& w) { return vectorArray(w.start); })
      .def_readonly("motions", &BoxWorld::motions)
      .def_readonly("seed", &BoxWorld::seed);

  m.def(
      "make_box_world",
      [](const RobotModel& robot, uint64_t seed, int boxes, int goals, double side_min, double side_max,
         double point_density, bool collision_free_start, double start_margin) {
        BoxWorldOptions o;
        o.boxes = boxes;
        o.goals = goals;
        o.side_min = side_min;
        o.side_max = side_max;
        o.point_density = point_density;
        o.collision_free_start = collision_free_start;
        o.start_margin = start_margin;
        py::gil_scoped_release release;
        return makeBoxWorld(robot, seed, o);
      },
      py::arg("robot"), py::arg("seed"), py::arg("boxes") = 50, py::arg("goals") = 100, py::arg("side_min") = 0.01,
      py::arg("side_max") = 0.10, py::arg("point_density") = 1000.0, py::arg("collision_free_start") = true,
      py::arg("start_margin") = 0.005,
      R"doc(The paper's box world (section VI-C) from a seed, bit for bit as swept-bench boxworld makes
scene i from seed + i: boxes of random pose and size around the robot, surface points for the
network, a collision-free start and `goals` linear motions.)doc");
}

}  // namespace swept::python
