#pragma once
// The backend registry: the one list of ClearanceEvaluator backends (name, availability,
// construction from options) that sweptd, every bench and the parity tests iterate. Adding a
// backend (CUDA, say) is a ClearanceEvaluator and one entry in backends.cpp (CONTRIBUTING.md).
// The registry is its own library (swept_backends) because it links every backend this build has.
#include <functional>
#include <optional>
#include <memory>
#include <string>
#include <vector>

#include "swept/evaluator.hpp"
#include "swept/network.hpp"

namespace swept {

/// How to build an evaluator. Fields a backend does not have are ignored by it.
struct BackendOptions {
  /// The backend's 16-bit arithmetic (cpu: bf16 where the CPU has AVX512_BF16; vulkan: fp16) or fp32.
  /// Unset: the backend's own default (cpu fp32, vulkan fp16).
  std::optional<bool> reduced_precision;
  int threads = 0;                  ///< cpu: worker threads (0: every core)
  std::string device;               ///< vulkan: "gpu", "cpu", "auto" or an index; empty: SWEPT_VK_DEVICE, else auto
  bool cooperative_matrix = true;   ///< vulkan: the cooperative-matrix shader where the device has it
};

struct Backend {
  std::string name;         ///< "cpu", "vulkan": as in configs and --evaluator / --backends flags
  std::string description;  ///< one line for help texts
  /// True for the reference every other backend is compared against (CpuEvaluator).
  bool reference = false;
  /// Whether a device that is not the host CPU (a GPU) is present for it; "auto" choices prefer
  /// such a backend. Never throws.
  std::function<bool()> accelerated;
  /// Whether reduced_precision = true can be honoured here.
  std::function<bool()> has_reduced_precision;
  /// Throws std::invalid_argument when the backend cannot run this network (saying why).
  std::function<std::unique_ptr<ClearanceEvaluator>(Network, const BackendOptions&)> make;
};

/// Every backend this build has, the reference first.
const std::vector<Backend>& backends();
/// "cpu, vulkan": for messages.
std::string backendNames();
/// The backend called `name`; throws std::invalid_argument naming the backends this build has.
const Backend& findBackend(const std::string& name);

}  // namespace swept
