#pragma once
// The backend is a config choice: every model gets a ClearanceEvaluator of the configured kind.
#include <memory>
#include <string>

#include "config.hpp"
#include "swept/evaluator.hpp"
#include "swept/network.hpp"

namespace swept::service {

/// "cpu" or "vulkan" for config.backend "auto": vulkan when this build has it and a GPU (not a CPU
/// implementation such as lavapipe) is present, else cpu.
std::string resolveBackend(const DaemonConfig& config);

/// Throws std::invalid_argument when the backend cannot run this network (saying why).
std::unique_ptr<ClearanceEvaluator> makeEvaluator(const DaemonConfig& config, const std::string& backend, Network net);

}  // namespace swept::service
