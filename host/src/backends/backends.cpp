#include "swept/backends.hpp"

#include <stdexcept>

#include "swept/cpu_evaluator.hpp"
#if SWEPT_HAVE_VK
#include "swept/vk_engine.hpp"
#endif

namespace swept {

namespace {

#if SWEPT_HAVE_VK
// VkEngine::listDevices() lines read "index: name (type, Vulkan x.y)".
bool vulkanGpuPresent() {
  try {
    for (const std::string& d : VkEngine::listDevices()) {
      if (d.find("discrete GPU") != std::string::npos || d.find("integrated GPU") != std::string::npos) return true;
    }
  } catch (const std::exception&) {
    // No Vulkan loader or driver: no GPU for us.
  }
  return false;
}
#endif

std::vector<Backend> makeRegistry() {
  std::vector<Backend> list;
  list.push_back(Backend{
      "cpu", "CpuEvaluator: Eigen/oneDNN on the host CPU, fp32 or bf16 (the reference)", true, [] { return false; },
      [] { return CpuEvaluator::bf16Supported(); },
      [](Network net, const BackendOptions& o) -> std::unique_ptr<ClearanceEvaluator> {
        const auto precision = o.reduced_precision.value_or(false) ? CpuEvaluator::Precision::Bf16 : CpuEvaluator::Precision::Fp32;
        return std::make_unique<CpuEvaluator>(std::move(net), precision, o.threads);
      }});
#if SWEPT_HAVE_VK
  list.push_back(Backend{
      "vulkan", "VkEngine: Vulkan compute on a GPU (or lavapipe), fp16 or fp32", false, vulkanGpuPresent,
      [] { return true; },
      [](Network net, const BackendOptions& o) -> std::unique_ptr<ClearanceEvaluator> {
        VkEngineOptions v;
        v.device = o.device;
        if (o.reduced_precision) v.precision = *o.reduced_precision ? VkPrecision::Fp16 : VkPrecision::Fp32;
        v.cooperative_matrix = o.cooperative_matrix;
        return std::make_unique<VkEngine>(std::move(net), v);
      }});
#endif
  return list;
}

}  // namespace

const std::vector<Backend>& backends() {
  static const std::vector<Backend> registry = makeRegistry();
  return registry;
}

std::string backendNames() {
  std::string names;
  for (const Backend& b : backends()) names += (names.empty() ? "" : ", ") + b.name;
  return names;
}

const Backend& findBackend(const std::string& name) {
  for (const Backend& b : backends()) {
    if (b.name == name) return b;
  }
  throw std::invalid_argument("backend \"" + name + "\": expected one of " + backendNames() + " (the backends of this build)");
}

}  // namespace swept
