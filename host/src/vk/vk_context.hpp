#pragma once
// The Vulkan plumbing under VkEngine (and the GPU feature tests): instance, device choice with
// feature probing, buffers, compute pipelines with specialization constants, one-shot submission.
// Internal: never included from host/include.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <vulkan/vulkan.h>

#include "spirv_code.hpp"
#include "swept/vk_engine.hpp"

namespace swept::vk {

/// The device was lost (VK_ERROR_DEVICE_LOST): the owner must recreate the device.
class DeviceLost : public VulkanError {
 public:
  using VulkanError::VulkanError;
};

/// Throws swept::VulkanError (DeviceLost for VK_ERROR_DEVICE_LOST) naming `what` and the VkResult when `result` is an error.
void check(VkResult result, const char* what);
std::string resultName(VkResult result);

/// What a chosen physical device offers for our shaders.
struct DeviceFeatures {
  bool shader_float16 = false;              ///< fp16 arithmetic
  bool storage_buffer_16bit = false;        ///< fp16 in storage buffers
  bool subgroup_arithmetic = false;         ///< subgroupAdd/Min in compute shaders
  bool subgroup_extended_types = false;     ///< subgroup operations on fp16 (unused by our shaders)
  bool vulkan_memory_model = false;         ///< needed by the cooperative-matrix shader
  bool cooperative_matrix_nv = false;       ///< VK_NV_cooperative_matrix with 16x16x16 fp16->fp32
  uint32_t subgroup_size = 0;
};

enum class MemoryUse { DeviceLocal, Upload, Readback };

class Context;

/// A buffer with its own memory; move-only. Upload and Readback buffers stay mapped.
class Buffer {
 public:
  Buffer() = default;
  Buffer(Context& context, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use, const char* what);
  ~Buffer();
  Buffer(Buffer&& other) noexcept;
  Buffer& operator=(Buffer&& other) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  VkBuffer handle() const { return buffer_; }
  VkDeviceSize size() const { return size_; }
  void* mapped() const { return mapped_; }
  explicit operator bool() const { return buffer_ != VK_NULL_HANDLE; }

 private:
  void release();
  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
};

/// A compute pipeline over storage-buffer bindings 0..binding_count-1 and push constants.
class ComputePipeline {
 public:
  ComputePipeline() = default;
  /// `specialization` gives constant_id i the value specialization[i].
  ComputePipeline(Context& context, const SpirvCode& code, uint32_t binding_count, uint32_t push_bytes,
                  const std::vector<uint32_t>& specialization, const char* what);
  ~ComputePipeline();
  ComputePipeline(ComputePipeline&& other) noexcept;
  ComputePipeline& operator=(ComputePipeline&& other) noexcept;
  ComputePipeline(const ComputePipeline&) = delete;
  ComputePipeline& operator=(const ComputePipeline&) = delete;

  VkPipeline handle() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSetLayout setLayout() const { return set_layout_; }

 private:
  void release();
  VkDevice device_ = VK_NULL_HANDLE;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
};

struct ContextOptions {
  std::string device;          ///< "auto", "gpu", "cpu" or an index; empty: SWEPT_VK_DEVICE, else auto
  bool want_cooperative_matrix = true;
};

/// Instance, one device with one compute queue, a command pool and one reusable command buffer.
class Context {
 public:
  explicit Context(const ContextOptions& options);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  VkDevice device() const { return device_; }
  VkPhysicalDevice physicalDevice() const { return physical_; }
  const VkPhysicalDeviceProperties& properties() const { return properties_; }
  const VkPhysicalDeviceMemoryProperties& memoryProperties() const { return memory_properties_; }
  const DeviceFeatures& features() const { return features_; }
  std::string deviceName() const { return properties_.deviceName; }
  std::string deviceType() const;
  /// Size of the largest device-local heap.
  VkDeviceSize deviceLocalHeapBytes() const;

  /// Begins recording into the context's command buffer (waiting for the previous submission).
  VkCommandBuffer begin();
  /// Ends, submits and waits. Throws VulkanError (device lost, ...).
  void submitAndWait();
  /// A compute->compute, transfer->compute and compute->transfer barrier over all memory.
  static void barrier(VkCommandBuffer cmd);

  static std::vector<std::string> listDevices();

 private:
  void destroy();
  VkInstance instance_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer cmd_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  bool in_flight_ = false;
  VkPhysicalDeviceProperties properties_{};
  VkPhysicalDeviceMemoryProperties memory_properties_{};
  DeviceFeatures features_;
};

/// Descriptor sets of storage buffers for one layout; one pool per owner.
class DescriptorSets {
 public:
  DescriptorSets() = default;
  DescriptorSets(Context& context, VkDescriptorSetLayout layout, uint32_t set_count, uint32_t binding_count);
  ~DescriptorSets();
  DescriptorSets(DescriptorSets&& other) noexcept;
  DescriptorSets& operator=(DescriptorSets&& other) noexcept;
  DescriptorSets(const DescriptorSets&) = delete;
  DescriptorSets& operator=(const DescriptorSets&) = delete;

  VkDescriptorSet set(uint32_t i) const { return sets_[i]; }
  /// Points binding `binding` of set `i` at the whole of `buffer`.
  void bind(uint32_t i, uint32_t binding, const Buffer& buffer);

 private:
  void release();
  VkDevice device_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
  std::vector<VkDescriptorSet> sets_;
};

}  // namespace swept::vk
