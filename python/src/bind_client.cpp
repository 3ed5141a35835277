// Client for sweptd (service/client/include/swept_client/client.hpp). Every refused request is
// raised as swept.ServiceError carrying the service's status code and message.
#include <chrono>
#include <exception>

#include <pybind11/stl.h>

#include "common.hpp"
#include "swept/scene.hpp"
#include "swept_client/client.hpp"

namespace swept::python {

namespace {

using namespace swept::service;

PyObject* g_service_error = nullptr;

/// Thrown (GIL held or not) for a non-OK status; the translator turns it into swept.ServiceError.
struct ServiceFailure : std::exception {
  Status status;
  std::string text;
  explicit ServiceFailure(Status s) : status(std::move(s)), text(std::string(toString(status.code)) + ": " + status.message) {}
  const char* what() const noexcept override { return text.c_str(); }
};

void require(const Status& s) {
  if (!s.ok()) throw ServiceFailure(s);
}

std::chrono::milliseconds milliseconds(double seconds, const char* what) {
  if (!std::isfinite(seconds) || seconds < 0)
    throw std::invalid_argument(std::string(what) + ": expected a finite number of seconds >= 0, got " + std::to_string(seconds));
  return std::chrono::milliseconds(static_cast<long long>(seconds * 1000.0 + 0.5));
}

WirePose wirePose(const Pose& X) {
  WirePose w;
  const Eigen::Quaterniond r(X.linear());
  w.position = {X.translation().x(), X.translation().y(), X.translation().z()};
  w.orientation = {r.x(), r.y(), r.z(), r.w()};
  return w;
}

SceneSpec sceneSpec(const Scene& scene, bool cloud_for_exact, double cloud_resolution) {
  SceneSpec s;
  s.points = flattenPoints(scene.points);
  for (const auto& b : scene.boxes) s.boxes.push_back({wirePose(b.X_WB), {b.size.x(), b.size.y(), b.size.z()}});
  for (const auto& m : scene.meshes) {
    SceneMeshSpec ms;
    ms.X_WG = wirePose(m.X_WM);
    for (const auto& v : m.mesh->vertices) ms.vertices.insert(ms.vertices.end(), {float(v.x()), float(v.y()), float(v.z())});
    for (const auto& t : m.mesh->triangles)
      ms.triangles.insert(ms.triangles.end(), {uint32_t(t[0]), uint32_t(t[1]), uint32_t(t[2])});
    s.meshes.push_back(std::move(ms));
  }
  s.cloud_for_exact = cloud_for_exact;
  s.cloud_resolution = cloud_resolution;
  return s;
}

py::dict timingsDict(const Timings& t) {
  py::dict d;
  d["queue_ms"] = t.queue_ms;
  d["compute_ms"] = t.compute_ms;
  return d;
}

struct PyEvaluateAnswer {
  py::array_t<float> clearance, point;
  py::array_t<uint32_t> point_index, segment_index;
  double queue_ms = 0, compute_ms = 0;
};

PyEvaluateAnswer toPython(const EvaluateAnswer& a) {
  const auto k = static_cast<py::ssize_t>(a.motions.size());
  PyEvaluateAnswer r{py::array_t<float>(k), py::array_t<float>({k, py::ssize_t{3}}), py::array_t<uint32_t>(k),
                     py::array_t<uint32_t>(k), a.timings.queue_ms, a.timings.compute_ms};
  for (py::ssize_t i = 0; i < k; ++i) {
    const auto& m = a.motions[i];
    r.clearance.mutable_at(i) = m.clearance;
    r.point_index.mutable_at(i) = m.point_index;
    r.segment_index.mutable_at(i) = m.segment_index;
    for (int c = 0; c < 3; ++c) r.point.mutable_at(i, c) = m.point[c];
  }
  return r;
}

}  // namespace

void bindClient(py::module_& m) {
  g_service_error = PyErr_NewExceptionWithDoc(
      "swept.ServiceError",
      "sweptd refused a request, or no reply came (code \"no_reply\"). Attributes: code (str: invalid_argument, "
      "not_found, already_exists, resource_exhausted, deadline_exceeded, shutting_down, infeasible, internal, "
      "no_reply) and message (str, the service's own words).",
      PyExc_RuntimeError, nullptr);
  m.add_object("ServiceError", py::handle(g_service_error));
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ServiceFailure& e) {
      py::object exc = py::reinterpret_borrow<py::object>(g_service_error)(e.what());
      exc.attr("code") = std::string(toString(e.status.code));
      exc.attr("message") = e.status.message;
      PyErr_SetObject(g_service_error, exc.ptr());
    }
  });

  py::class_<PyEvaluateAnswer>(m, "EvaluateAnswer", "sweptd's predicted clearance per motion.")
      .def_readonly("clearance", &PyEvaluateAnswer::clearance, "(K,) float32: minimum predicted signed distance over the cloud (m)")
      .def_readonly("point_index", &PyEvaluateAnswer::point_index, "(K,) uint32: the cloud point attaining it; 0xFFFFFFFF: every point culled, the clearance is the cap (at least)")
      .def_readonly("point", &PyEvaluateAnswer::point, "(K, 3) float32: p_WQ of that point")
      .def_readonly("segment_index", &PyEvaluateAnswer::segment_index, "(K,) uint32: the segment attaining it")
      .def_readonly("queue_ms", &PyEvaluateAnswer::queue_ms)
      .def_readonly("compute_ms", &PyEvaluateAnswer::compute_ms);

  py::class_<FindFreeAnswer>(m, "FindFreeAnswer", "sweptd's GCC-NN answer: the first motion the exact checker verified free, if any.")
      .def_readonly("found", &FindFreeAnswer::found)
      .def_property_readonly("motion_index", [](const FindFreeAnswer& a) -> py::object {
        return a.found ? py::object(py::int_(a.motion_index)) : py::object(py::none());
      }, "index of the free motion, None when none is free")
      .def_readonly("exact_clearance", &FindFreeAnswer::exact_clearance)
      .def_readonly("predicted_clearance", &FindFreeAnswer::predicted_clearance)
      .def_readonly("exact_checks", &FindFreeAnswer::exact_checks)
      .def_readonly("motions_evaluated", &FindFreeAnswer::motions_evaluated)
      .def_readonly("network_ms", &FindFreeAnswer::network_ms)
      .def_readonly("exact_ms", &FindFreeAnswer::exact_ms)
      .def_property_readonly("timings", [](const FindFreeAnswer& a) { return timingsDict(a.timings); })
      .def("__repr__", [](const FindFreeAnswer& a) {
        return "<swept.FindFreeAnswer found=" + std::string(a.found ? "True" : "False") + " motion_index=" +
               (a.found ? std::to_string(a.motion_index) : std::string("None")) + " exact_checks=" +
               std::to_string(a.exact_checks) + ">";
      });

  py::class_<ModelInfoAnswer>(m, "ModelInfo", "One model sweptd serves.")
      .def_readonly("name", &ModelInfoAnswer::name)
      .def_readonly("robot", &ModelInfoAnswer::robot)
      .def_readonly("robot_hash", &ModelInfoAnswer::robot_hash)
      .def_readonly("motion_type", &ModelInfoAnswer::motion_type)
      .def_readonly("architecture", &ModelInfoAnswer::architecture)
      .def_readonly("dof", &ModelInfoAnswer::dof)
      .def_readonly("measured_mae_m", &ModelInfoAnswer::measured_mae_m, "< 0 when the file records none")
      .def_readonly("training", &ModelInfoAnswer::training)
      .def("__repr__", [](const ModelInfoAnswer& i) { return "<swept.ModelInfo '" + i.name + "' " + i.motion_type + " " + i.architecture + ">"; });

  py::class_<InfoAnswer>(m, "InfoAnswer", "What sweptd serves and how busy it is.")
      .def_readonly("models", &InfoAnswer::models)
      .def_readonly("device", &InfoAnswer::device)
      .def_readonly("exact_checker", &InfoAnswer::exact_checker)
      .def_readonly("queue_depth", &InfoAnswer::queue_depth)
      .def_readonly("queue_limit", &InfoAnswer::queue_limit)
      .def_readonly("scenes_cached", &InfoAnswer::scenes_cached)
      .def_readonly("scene_bytes", &InfoAnswer::scene_bytes)
      .def_readonly("scene_bytes_limit", &InfoAnswer::scene_bytes_limit)
      .def_readonly("points_per_scene_limit", &InfoAnswer::points_per_scene_limit)
      .def_readonly("motions_per_request_limit", &InfoAnswer::motions_per_request_limit)
      .def_readonly("uptime_s", &InfoAnswer::uptime_s)
      .def_readonly("requests_served", &InfoAnswer::requests_served);

  py::class_<SceneAnswer>(m, "SceneAnswer", "sweptd's answer to an upload or drop.")
      .def_readonly("points", &SceneAnswer::points)
      .def_readonly("bytes", &SceneAnswer::bytes)
      .def_readonly("scenes_cached", &SceneAnswer::scenes_cached);

  py::class_<Client>(m, "Client", R"doc(A cell controller's connection to sweptd over DDS (one participant in its domain and partition).

Client(domain=0, partition="swept", client_id="", connect_timeout=5.0, request_timeout=10.0,
reply_grace=2.0): times in seconds; client_id unique in the partition (empty: host/pid/random).
The constructor waits up to connect_timeout to discover a daemon and does not fail when none is
there: calls then raise ServiceError with code "no_reply". Scenes are cached per (client_id,
scene_id). Every refused request raises ServiceError(code, message). Calls release the GIL and
may come from several threads. Pin DDS to an interface with CYCLONEDDS_URI.)doc")
      .def(py::init([](uint32_t domain, const std::string& partition, const std::string& client_id, double connect_timeout,
                       double request_timeout, double reply_grace) {
             ClientOptions o;
             o.domain = domain;
             o.partition = partition;
             o.client_id = client_id;
             o.connect_timeout = milliseconds(connect_timeout, "connect_timeout");
             o.request_timeout = milliseconds(request_timeout, "request_timeout");
             o.reply_grace = milliseconds(reply_grace, "reply_grace");
             py::gil_scoped_release release;
             return std::make_unique<Client>(o);
           }),
           py::arg("domain") = 0, py::arg("partition") = "swept", py::arg("client_id") = "", py::arg("connect_timeout") = 5.0,
           py::arg("request_timeout") = 10.0, py::arg("reply_grace") = 2.0)
      .def_property_readonly("client_id", &Client::clientId)
      .def(
          "wait_for_service",
          [](Client& c, double timeout) {
            const auto t = milliseconds(timeout, "timeout");
            py::gil_scoped_release release;
            return c.waitForService(t);
          },
          py::arg("timeout") = 5.0, "True once a daemon is matched; waits up to timeout seconds.")
      .def(
          "upload",
          [](Client& c, const std::string& scene_id, const py::object& scene_obj, bool replace, bool cloud_for_exact,
             double cloud_resolution) {
            SceneSpec spec;
            if (py::isinstance<Scene>(scene_obj)) {
              spec = sceneSpec(scene_obj.cast<const Scene&>(), cloud_for_exact, cloud_resolution);
            } else {
              const auto pts = bulkArray<float>(scene_obj, "scene", 2, 3, "(N, 3) (or a swept.Scene)");
              spec.points.assign(pts.data(), pts.data() + pts.size());
              spec.cloud_for_exact = cloud_for_exact;
              spec.cloud_resolution = cloud_resolution;
            }
            SceneAnswer a;
            {
              py::gil_scoped_release release;
              a = c.uploadScene(scene_id, spec, replace);
            }
            require(a.status);
            return a;
          },
          py::arg("scene_id"), py::arg("scene"), py::arg("replace") = false, py::arg("cloud_for_exact") = false,
          py::arg("cloud_resolution") = 0.02,
          R"doc(Uploads a scene: a swept.Scene (points, boxes, meshes) or just a cloud (N, 3) float32.
replace=True overwrites a cached id (else ServiceError "already_exists"); cloud_for_exact makes
the exact checker see the cloud as an octree of leaf cloud_resolution (m).)doc")
      .def(
          "drop",
          [](Client& c, const std::string& scene_id) {
            SceneAnswer a;
            {
              py::gil_scoped_release release;
              a = c.dropScene(scene_id);
            }
            require(a.status);
            return a;
          },
          py::arg("scene_id"))
      .def(
          "evaluate",
          [](Client& c, const std::string& scene_id, const std::vector<Motion>& motions, const std::string& model) {
            EvaluateAnswer a;
            {
              py::gil_scoped_release release;
              a = c.evaluate(scene_id, motions, model);
            }
            require(a.status);
            return toPython(a);
          },
          py::arg("scene_id"), py::arg("motions"), py::arg("model") = "",
          "Predicted clearance of each motion (a list) against the cached scene, by the model of its type (or model).")
      .def(
          "find_first_free",
          [](Client& c, const std::string& scene_id, const std::vector<Motion>& motions, double margin, const std::string& model) {
            FindFreeAnswer a;
            {
              py::gil_scoped_release release;
              a = c.findFirstFree(scene_id, motions, margin, model);
            }
            require(a.status);
            return a;
          },
          py::arg("scene_id"), py::arg("motions"), py::arg("margin"), py::arg("model") = "",
          "GCC-NN in the daemon: the first motion the exact checker verifies free for margin (m), or found=False.")
      .def(
          "info",
          [](Client& c) {
            InfoAnswer a;
            {
              py::gil_scoped_release release;
              a = c.info();
            }
            require(a.status);
            return a;
          },
          "The loaded models, device, exact checker and queue of the daemon.");
}

}  // namespace swept::python
