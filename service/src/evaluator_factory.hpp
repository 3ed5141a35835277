#pragma once
// The backend is a config choice: every model gets a ClearanceEvaluator of the configured kind,
// built by the backend registry (swept/backends.hpp).
#include <memory>
#include <string>

#include "config.hpp"
#include "swept/evaluator.hpp"
#include "swept/network.hpp"

namespace swept::service {

/// The backend config.backend names; for "auto", the first backend of the registry with a GPU (not a
/// CPU implementation such as lavapipe) present, else the reference (cpu). Throws
/// std::invalid_argument for a backend this build does not have.
std::string resolveBackend(const DaemonConfig& config);

/// Throws std::invalid_argument when the backend cannot run this network (saying why).
std::unique_ptr<ClearanceEvaluator> makeEvaluator(const DaemonConfig& config, const std::string& backend, Network net);

}  // namespace swept::service
