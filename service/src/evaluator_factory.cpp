#include "evaluator_factory.hpp"

#include <stdexcept>

#include "swept/cpu_evaluator.hpp"

namespace swept::service {

std::string resolveBackend(const DaemonConfig& config) {
  if (config.backend == "cpu") return "cpu";
  if (config.backend == "vulkan") {
    throw std::invalid_argument("backend \"vulkan\": this build of sweptd has no Vulkan engine; use \"cpu\" or \"auto\"");
  }
  return "cpu";
}

std::unique_ptr<ClearanceEvaluator> makeEvaluator(const DaemonConfig& config, const std::string& backend, Network net) {
  if (backend != "cpu") throw std::invalid_argument("backend \"" + backend + "\": expected cpu");
  return std::make_unique<CpuEvaluator>(std::move(net), CpuEvaluator::Precision::Fp32, config.cpu_threads);
}

}  // namespace swept::service
