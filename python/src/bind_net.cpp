// Network, the evaluators (CpuEvaluator, VkEngine) and their common evaluate().
#include <pybind11/stl.h>

#include "common.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/gcc_nn.hpp"
#include "swept/network.hpp"
#ifdef SWEPT_PY_HAVE_VK
#include "swept/vk_engine.hpp"
#endif

namespace swept::python {

namespace {

// The C++ API takes Eigen matrices by const reference, so the points and motions are copied once
// into them (12 bytes per point; the network then spends about 2 * 1.4 MFLOP per point and motion
// on a 5x512 model). The (K, N) distances are handed over without a copy.
py::tuple evaluate(ClearanceEvaluator& evaluator, const py::object& points_obj, const py::object& motions_obj,
                   bool all_distances) {
  const auto points = bulkArray<float>(points_obj, "points", 2, 3, "(N, 3)");
  const auto motions = bulkArray<float>(motions_obj, "motions", 2, -1, "(K, 2 * dof)");
  PointCloud cloud = Eigen::Map<const PointCloud>(points.data(), points.shape(0), 3);
  MotionBatch batch = Eigen::Map<const MotionBatch>(motions.data(), motions.shape(0), motions.shape(1));
  EvaluateOptions options;
  options.all_distances = all_distances;
  EvaluateResult r;
  {
    py::gil_scoped_release release;
    r = evaluator.evaluate(cloud, batch, options);
  }
  const auto k = static_cast<py::ssize_t>(r.motions.size());
  if (k != motions.shape(0))
    throw std::runtime_error(evaluator.name() + " answered " + std::to_string(k) + " motions for " +
                             std::to_string(motions.shape(0)));
  py::array_t<float> clearance(k);
  py::array_t<int32_t> argmin(k);
  for (py::ssize_t i = 0; i < k; ++i) {
    clearance.mutable_data()[i] = r.motions[i].distance;
    argmin.mutable_data()[i] = r.motions[i].point;
  }
  py::object all = py::none();
  if (all_distances) all = adopt(std::move(r.all), {k, points.shape(0)});
  return py::make_tuple(clearance, argmin, all);
}

const char* kEvaluateDoc = R"doc(evaluate(points, motions, all_distances=False) -> (clearance, argmin, all)

points: (N, 3) float32 C-contiguous, p_WQ in metres. motions: (K, 2 * dof) float32, one motion per
row as (q0, q1). Returns clearance (K,) float32, the minimum predicted signed distance (m) over
the points per motion; argmin (K,) int32, the index of the point attaining it (lowest index on
ties); all (K, N) float32 with every distance when all_distances is set, else None.
Raises ValueError for an empty cloud or batch, a row of the wrong width or a non-finite value
(naming the row). The GIL is released while the network runs.)doc";

}  // namespace

void bindNet(py::module_& m) {
  py::class_<Network>(m, "Network", R"doc(The paper's residual MLP in inference form (host/include/swept/network.hpp) with its
safetensors file: input (x, y, z, q0[dof], q1[dof]) in SI units, output the signed distance in metres.)doc")
      .def_static(
          "load",
          [](const std::string& path) {
            py::gil_scoped_release release;
            return Network::load(path);
          },
          py::arg("path"), "Loads a .safetensors network file; ValueError naming the file and what is wrong.")
      .def_static(
          "random",
          [](int dof, int width, int blocks, uint64_t seed) {
            // Checked here: Network::random trusts its sizes (it is a test helper in C++).
            if (dof < 1 || width < 1 || blocks < 0)
              throw std::invalid_argument("Network.random: expected dof >= 1, width >= 1, blocks >= 0, got dof=" +
                                          std::to_string(dof) + " width=" + std::to_string(width) +
                                          " blocks=" + std::to_string(blocks));
            return Network::random(dof, width, blocks, seed);
          },
          py::arg("dof"), py::arg("width"), py::arg("blocks"), py::arg("seed"),
                  "Random weights for tests and benches, deterministic in seed.")
      .def("save", &Network::save, py::arg("path"), py::arg("fp16") = false, "Writes a safetensors file (F32, or F16).")
      .def("validate", &Network::validate)
      .def("require_compatible", &Network::requireCompatible, py::arg("robot_hash"), py::arg("motion_type"),
           "ValueError when the file was trained for another robot or motion type.")
      .def_readonly("dof", &Network::dof)
      .def_readonly("width", &Network::width)
      .def_readonly("blocks", &Network::blocks)
      .def_property_readonly("input_dim", &Network::inputDim)
      .def_property_readonly("flops_per_evaluation", &Network::flopsPerEvaluation)
      .def_property("robot", [](const Network& n) { return n.info.robot; }, [](Network& n, std::string v) { n.info.robot = std::move(v); })
      .def_property("robot_hash", [](const Network& n) { return n.info.robot_hash; },
                    [](Network& n, std::string v) { n.info.robot_hash = std::move(v); })
      .def_property("motion_type", [](const Network& n) { return n.info.motion_type; },
                    [](Network& n, std::string v) { n.info.motion_type = std::move(v); })
      .def_property("training", [](const Network& n) { return n.info.training; },
                    [](Network& n, std::string v) { n.info.training = std::move(v); }, "The training record (JSON text).")
      .def_property_readonly("output_unit", [](const Network& n) { return n.info.output_unit; })
      .def_property_readonly("fp16_weights", [](const Network& n) { return n.info.fp16_weights; })
      .def("__repr__", [](const Network& n) {
        return "<swept.Network " + std::to_string(n.blocks) + "x" + std::to_string(n.width) + " dof=" + std::to_string(n.dof) +
               " robot='" + n.info.robot + "' motion_type='" + n.info.motion_type + "'>";
      });

  m.def(
      "evaluate_reference",
      [](const Network& net, const py::object& p, const py::object& q0, const py::object& q1) {
        return evaluateReference(net, toVector(p, "p_WQ", 3), toVector(q0, "q0", net.dof), toVector(q1, "q1", net.dof));
      },
      py::arg("network"), py::arg("p_WQ"), py::arg("q0"), py::arg("q1"),
      "The oracle: one evaluation in double precision straight from the equations (slow).");

  m.def(
      "network_rows",
      [](const std::vector<Motion>& motions) {
        std::vector<int> row_motion;
        const MotionBatch rows = networkRows(motions, row_motion);
        py::array_t<float> r({static_cast<py::ssize_t>(rows.rows()), static_cast<py::ssize_t>(rows.cols())});
        std::copy(rows.data(), rows.data() + rows.size(), r.mutable_data());
        py::array_t<int32_t> owner(static_cast<py::ssize_t>(row_motion.size()));
        std::copy(row_motion.begin(), row_motion.end(), owner.mutable_data());
        return py::make_tuple(r, owner);
      },
      py::arg("motions"),
      "The rows (R, 2 * dof) float32 the network sees for a list of motions (one per segment) and the motion (R,) int32 each belongs to.");

  py::class_<ClearanceEvaluator>(m, "ClearanceEvaluator", "A network backend: CpuEvaluator or VkEngine.")
      .def("evaluate", &evaluate, py::arg("points"), py::arg("motions"), py::arg("all_distances") = false, kEvaluateDoc)
      .def_property_readonly("name", &ClearanceEvaluator::name);

  py::class_<CpuEvaluator, ClearanceEvaluator>(m, "CpuEvaluator", R"doc(The network on the CPU (oneDNN fp32 or bf16), batched over points x motions on all cores:
the reference every other backend is compared to.

CpuEvaluator(network, precision="fp32", threads=0): precision "fp32" or "bf16" (CPUs with
AVX512_BF16 only, else ValueError); threads 0 uses every core. The network is copied in.)doc")
      .def(py::init([](const Network& net, const std::string& precision, int threads) {
             CpuEvaluator::Precision p;
             if (precision == "fp32") p = CpuEvaluator::Precision::Fp32;
             else if (precision == "bf16") p = CpuEvaluator::Precision::Bf16;
             else throw std::invalid_argument("precision: expected \"fp32\" or \"bf16\", got \"" + precision + "\"");
             if (threads < 0) throw std::invalid_argument("threads: expected >= 0 (0: every core), got " + std::to_string(threads));
             return std::make_unique<CpuEvaluator>(net, p, threads);
           }),
           py::arg("network"), py::arg("precision") = "fp32", py::arg("threads") = 0)
      .def_property_readonly("network", &CpuEvaluator::network)
      .def_static("bf16_supported", &CpuEvaluator::bf16Supported);

#ifdef SWEPT_PY_HAVE_VK
  py::class_<VkEngine, ClearanceEvaluator>(m, "VkEngine", R"doc(The network in Vulkan compute shaders, weights resident on the device.

VkEngine(network, device="", precision="fp16", cooperative_matrix=True, max_activation_bytes=0,
max_distances=0): device "auto", "gpu", "cpu" (Mesa lavapipe) or an index, empty for
SWEPT_VK_DEVICE; precision "fp16", "fp16_storage" or "fp32" (falls back where the device lacks
a feature; info says which). ValueError for a device that matches none, RuntimeError when the
driver fails. Calls are served one at a time.)doc")
      .def(py::init([](const Network& net, const std::string& device, const std::string& precision, bool coopmat,
                       size_t max_activation_bytes, size_t max_distances) {
             VkEngineOptions o;
             o.device = device;
             if (precision == "fp16") o.precision = VkPrecision::Fp16;
             else if (precision == "fp16_storage") o.precision = VkPrecision::Fp16Storage;
             else if (precision == "fp32") o.precision = VkPrecision::Fp32;
             else throw std::invalid_argument("precision: expected \"fp16\", \"fp16_storage\" or \"fp32\", got \"" + precision + "\"");
             o.cooperative_matrix = coopmat;
             o.max_activation_bytes = max_activation_bytes;
             o.max_distances = max_distances;
             py::gil_scoped_release release;
             return std::make_unique<VkEngine>(net, o);
           }),
           py::arg("network"), py::arg("device") = "", py::arg("precision") = "fp16", py::arg("cooperative_matrix") = true,
           py::arg("max_activation_bytes") = 0, py::arg("max_distances") = 0)
      .def_property_readonly("network", &VkEngine::network)
      .def_property_readonly(
          "info",
          [](const VkEngine& e) {
            const VkEngineInfo& i = e.info();
            py::dict d;
            d["device_name"] = i.device_name;
            d["device_type"] = i.device_type;
            d["precision"] = toString(i.precision);
            d["subgroup_arithmetic"] = i.subgroup_arithmetic;
            d["cooperative_matrix"] = i.cooperative_matrix;
            d["subgroup_size"] = i.subgroup_size;
            d["fallbacks"] = i.fallbacks;
            return d;
          },
          "What the engine runs on after feature checks and fallbacks, as a dict.")
      .def_static("list_devices", &VkEngine::listDevices);
#endif
}

}  // namespace swept::python
