#pragma once
// VkEngine: the network in Vulkan compute shaders with its weights resident on the device.
//
// One evaluate() call is one queue submission for N points x K motions: the input layer's point
// part once per point, every layer's motion part (the (q0, q1) columns and the bias) once per
// motion, the residual blocks as tiled matrix products over (motion, point) rows, and per motion
// the minimum distance and its lowest-index argmin reduced on the device. Only the per-motion
// results (and, when asked, every distance) are read back.
//
// A network with a bound input (Network::bound_input) gets its b = min(LB, clamp) per (point,
// motion) pair from the device too (shaders/cull_flags.comp, BOUND_VALUE), computed as
// CpuEvaluator computes it and fed to the input layer, every block and (with base) the output in
// fp32 in every precision variant; the semantics of EvaluateOptions::bounds and cap are
// CpuEvaluator's (bounds required, cap +infinity: no culling, a motion without a bound -infinity).
//
// Device choice: VkEngineOptions::device, else the environment variable SWEPT_VK_DEVICE, each
// "auto" (a discrete GPU, then integrated, virtual, CPU), "gpu" (a GPU or an error), "cpu"
// (Mesa lavapipe) or a physical-device index. Precision falls back, with a warning in the log,
// when the device lacks a feature: fp16 arithmetic -> fp16 storage -> fp32. A tensor-core path
// (VK_NV_cooperative_matrix) replaces the portable block shader where available; set
// SWEPT_VK_COOPMAT=0 or the option to keep the portable one. SWEPT_VK_DISABLE=fp16,storage16,
// subgroup,coopmat (any subset) treats those device features as missing, to exercise a fallback.
// Subgroup operations run on fp32 values only, so shaderSubgroupExtendedTypes is not required.
// Conventions: swept/conventions.hpp.
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "swept/evaluator.hpp"
#include "swept/network.hpp"

namespace swept {

/// The Vulkan driver failed: device lost, out of device or host memory, or a call that returned
/// an error. The message names the call, the device and the request. After a device loss the next
/// evaluate() recreates the device and uploads the weights again.
class VulkanError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A request the engine refuses because it exceeds a device limit it cannot split around (the
/// message names the limit). The engine stays usable.
class BatchTooLarge : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

enum class VkPrecision {
  Fp16,         ///< fp16 weights and activations, fp16 multiply-add (shaderFloat16 + 16-bit storage)
  Fp16Storage,  ///< fp16 weights and activations, fp32 multiply-add (16-bit storage)
  Fp32,         ///< fp32 throughout
};
std::string toString(VkPrecision precision);

struct VkEngineOptions {
  /// "auto", "gpu", "cpu" or a device index; empty: SWEPT_VK_DEVICE, else "auto".
  std::string device;
  VkPrecision precision = VkPrecision::Fp16;
  /// Use the cooperative-matrix block shader where the device has it (and the width is a multiple
  /// of 64, and precision is fp16). SWEPT_VK_COOPMAT=0 in the environment turns it off too.
  bool cooperative_matrix = true;
  /// Device memory for the two activation buffers together; a request with more (motion, point)
  /// rows is split into chunks inside its one submission. 0: a quarter of the device-local heap,
  /// at most 1 GiB, within maxStorageBufferRange.
  size_t max_activation_bytes = 0;
  /// Largest N x K accepted (distances are kept on the device for the reduction); 0: as many as
  /// maxStorageBufferRange and the heap allow.
  size_t max_distances = 0;
  /// Fill every output buffer with NaN / 0xffffffff before each run (tests: an element the shaders
  /// failed to write then fails loudly instead of passing with stale data).
  bool poison_outputs = false;
  /// How evaluateGroups() runs a batch: Auto is OnePass on a GPU and OneAfterAnother on a CPU
  /// device (lavapipe: the device is the host's own cores, there is no idle device to fill, and one
  /// pass costs a reduction over every group's points per motion). OnePass falls back to
  /// OneAfterAnother where the groups side by side exceed a device limit.
  enum class Groups { Auto, OnePass, OneAfterAnother };
  Groups groups = Groups::Auto;
};

/// What the engine runs on, after feature checks and fallbacks.
struct VkEngineInfo {
  std::string device_name;
  std::string device_type;  ///< "discrete GPU", "integrated GPU", "CPU", ...
  VkPrecision precision = VkPrecision::Fp32;
  bool subgroup_arithmetic = false;
  bool cooperative_matrix = false;
  unsigned subgroup_size = 0;
  std::vector<std::string> fallbacks;  ///< one line per fallback taken, also logged as warnings
};

class VkEngine final : public ClearanceEvaluator {
 public:
  /// Creates the device, compiles the pipelines and uploads the weights once (through a staging
  /// buffer into device-local memory). Throws std::invalid_argument for an invalid network or a
  /// device request that matches no device (listing the devices), VulkanError when the driver fails.
  explicit VkEngine(Network net, VkEngineOptions options = {});
  ~VkEngine() override;
  VkEngine(const VkEngine&) = delete;
  VkEngine& operator=(const VkEngine&) = delete;

  /// See ClearanceEvaluator. Also throws BatchTooLarge (naming the limit) and VulkanError; the
  /// engine stays usable after either. Calls from several threads are served one at a time.
  EvaluateResult evaluate(const PointCloud& points, const MotionBatch& motions,
                          const EvaluateOptions& options = {}) override;
  /// See ClearanceEvaluator: every group as evaluate() would run it alone (same answers, bit for
  /// bit, and each group's own BatchTooLarge or std::invalid_argument), recorded one after another
  /// into one submission (two with culling) instead of one or two per group. Throws VulkanError
  /// when the submission fails (device lost: the next call recreates the device).
  std::vector<GroupOutcome> evaluateGroups(const std::vector<EvaluateGroup>& groups) override;
  std::string name() const override;

  const VkEngineInfo& info() const;
  const Network& network() const;

  /// "index: name (type, Vulkan x.y)" for every physical device the loader reports.
  static std::vector<std::string> listDevices();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swept
