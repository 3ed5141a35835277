#include "evaluator_factory.hpp"

#include <stdexcept>

#include "swept/backends.hpp"

namespace swept::service {

std::string resolveBackend(const DaemonConfig& config) {
  if (config.backend != "auto") return findBackend(config.backend).name;  // throws for one this build lacks
  for (const Backend& b : backends()) {
    if (b.accelerated()) return b.name;
  }
  for (const Backend& b : backends()) {
    if (b.reference) return b.name;
  }
  throw std::logic_error("the backend registry has no reference backend");
}

std::unique_ptr<ClearanceEvaluator> makeEvaluator(const DaemonConfig& config, const std::string& backend, Network net) {
  BackendOptions options;  // precision: each backend's default (cpu fp32, vulkan fp16)
  options.threads = config.cpu_threads;
  // "auto" picked an accelerated backend because a GPU is there: insist on it. An explicit choice
  // takes the configured device (lavapipe included) or the backend's own default.
  options.device = !config.device.empty() ? config.device : config.backend == "auto" ? "gpu" : "";
  return findBackend(backend).make(std::move(net), options);
}

}  // namespace swept::service
