#include "evaluator_factory.hpp"

#include <stdexcept>

#include "swept/cpu_evaluator.hpp"
#if SWEPT_SERVICE_HAVE_VK
#include "swept/vk_engine.hpp"
#endif

namespace swept::service {

namespace {
#if SWEPT_SERVICE_HAVE_VK
// VkEngine::listDevices() lines read "index: name (type, Vulkan x.y)".
bool gpuPresent() {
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
}  // namespace

std::string resolveBackend(const DaemonConfig& config) {
  if (config.backend == "cpu") return "cpu";
#if SWEPT_SERVICE_HAVE_VK
  if (config.backend == "vulkan") return "vulkan";
  return gpuPresent() ? "vulkan" : "cpu";
#else
  if (config.backend == "vulkan") {
    throw std::invalid_argument("backend \"vulkan\": this build of sweptd has no Vulkan engine (swept_vk); use \"cpu\" or \"auto\"");
  }
  return "cpu";
#endif
}

std::unique_ptr<ClearanceEvaluator> makeEvaluator(const DaemonConfig& config, const std::string& backend, Network net) {
  if (backend == "cpu") return std::make_unique<CpuEvaluator>(std::move(net), CpuEvaluator::Precision::Fp32, config.cpu_threads);
#if SWEPT_SERVICE_HAVE_VK
  if (backend == "vulkan") {
    VkEngineOptions options;
    // "auto" picked Vulkan because a GPU is there: insist on it. An explicit "vulkan" takes the
    // configured device (lavapipe included) or VkEngine's own default.
    options.device = !config.device.empty() ? config.device : config.backend == "auto" ? "gpu" : "";
    return std::make_unique<VkEngine>(std::move(net), options);
  }
#endif
  throw std::invalid_argument("backend \"" + backend + "\": expected cpu" +
#if SWEPT_SERVICE_HAVE_VK
                              std::string(" or vulkan")
#else
                              std::string()
#endif
  );
}

}  // namespace swept::service
