#include "vk_context.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <utility>

#include <spdlog/spdlog.h>

#include "swept/vk_engine.hpp"

namespace swept::vk {

std::string resultName(VkResult result) {
  switch (result) {
    case VK_SUCCESS: return "VK_SUCCESS";
    case VK_TIMEOUT: return "VK_TIMEOUT";
    case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY (out of host memory)";
    case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY (out of device memory)";
    case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
    case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST (the device was lost: driver reset, hang or removal)";
    case VK_ERROR_MEMORY_MAP_FAILED: return "VK_ERROR_MEMORY_MAP_FAILED";
    case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
    case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
    case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
    case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER (no Vulkan 1.2 driver: is an ICD installed?)";
    case VK_ERROR_TOO_MANY_OBJECTS: return "VK_ERROR_TOO_MANY_OBJECTS";
    case VK_ERROR_OUT_OF_POOL_MEMORY: return "VK_ERROR_OUT_OF_POOL_MEMORY";
    default: return "VkResult " + std::to_string(static_cast<int>(result));
  }
}

void check(VkResult result, const char* what) {
  if (result >= 0) return;
  if (result == VK_ERROR_DEVICE_LOST) throw DeviceLost(std::string("Vulkan: ") + what + " failed: " + resultName(result));
  throw VulkanError(std::string("Vulkan: ") + what + " failed: " + resultName(result));
}

namespace {

std::string typeName(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU";
    default: return "other";
  }
}

VkInstance createInstance() {
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "swept";
  app.apiVersion = VK_API_VERSION_1_2;
  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  info.pApplicationInfo = &app;
  VkInstance instance = VK_NULL_HANDLE;
  check(vkCreateInstance(&info, nullptr, &instance), "vkCreateInstance");
  return instance;
}

std::vector<VkPhysicalDevice> physicalDevices(VkInstance instance) {
  uint32_t count = 0;
  check(vkEnumeratePhysicalDevices(instance, &count, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devices(count);
  check(vkEnumeratePhysicalDevices(instance, &count, devices.data()), "vkEnumeratePhysicalDevices");
  devices.resize(count);
  return devices;
}

std::string describe(VkPhysicalDevice device, size_t index) {
  VkPhysicalDeviceProperties p;
  vkGetPhysicalDeviceProperties(device, &p);
  std::ostringstream os;
  os << index << ": " << p.deviceName << " (" << typeName(p.deviceType) << ", Vulkan "
     << VK_API_VERSION_MAJOR(p.apiVersion) << "." << VK_API_VERSION_MINOR(p.apiVersion) << ")";
  return os.str();
}

std::string deviceList(const std::vector<VkPhysicalDevice>& devices) {
  std::string s;
  for (size_t i = 0; i < devices.size(); ++i) s += (i ? "; " : "") + describe(devices[i], i);
  return s.empty() ? "no Vulkan devices" : s;
}

bool hasExtension(VkPhysicalDevice device, const char* name) {
  uint32_t count = 0;
  vkEnumerateDeviceExtensionProperties(device, nullptr, &count, nullptr);
  std::vector<VkExtensionProperties> ext(count);
  vkEnumerateDeviceExtensionProperties(device, nullptr, &count, ext.data());
  return std::any_of(ext.begin(), ext.end(), [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

// Picks the device named by `request` (see VkEngineOptions::device).
size_t chooseDevice(const std::vector<VkPhysicalDevice>& devices, const std::string& request) {
  auto type = [&](size_t i) {
    VkPhysicalDeviceProperties p;
    vkGetPhysicalDeviceProperties(devices[i], &p);
    return p.apiVersion >= VK_API_VERSION_1_2 ? p.deviceType : VK_PHYSICAL_DEVICE_TYPE_MAX_ENUM;
  };
  auto first = [&](std::initializer_list<VkPhysicalDeviceType> order) -> long {
    for (VkPhysicalDeviceType t : order) {
      for (size_t i = 0; i < devices.size(); ++i) {
        if (type(i) == t) return static_cast<long>(i);
      }
    }
    return -1;
  };
  long chosen = -1;
  if (request == "auto") {
    chosen = first({VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU, VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU,
                    VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU, VK_PHYSICAL_DEVICE_TYPE_CPU, VK_PHYSICAL_DEVICE_TYPE_OTHER});
  } else if (request == "gpu") {
    chosen = first({VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU, VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU,
                    VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU});
  } else if (request == "cpu") {
    chosen = first({VK_PHYSICAL_DEVICE_TYPE_CPU});
  } else if (!request.empty() && std::all_of(request.begin(), request.end(), [](unsigned char c) { return std::isdigit(c); })) {
    const unsigned long index = std::stoul(request);
    if (index < devices.size() && type(index) != VK_PHYSICAL_DEVICE_TYPE_MAX_ENUM) chosen = static_cast<long>(index);
  } else {
    throw std::invalid_argument("Vulkan device request: expected auto, gpu, cpu or a device index, got '" + request + "'");
  }
  if (chosen < 0) {
    throw std::invalid_argument("Vulkan device request '" + request +
                                "': expected a matching Vulkan 1.2 device, found " + deviceList(devices));
  }
  return static_cast<size_t>(chosen);
}

bool cooperativeMatrixShapeSupported(VkInstance instance, VkPhysicalDevice device) {
  auto get = reinterpret_cast<PFN_vkGetPhysicalDeviceCooperativeMatrixPropertiesNV>(
      vkGetInstanceProcAddr(instance, "vkGetPhysicalDeviceCooperativeMatrixPropertiesNV"));
  if (!get) return false;
  uint32_t count = 0;
  if (get(device, &count, nullptr) != VK_SUCCESS) return false;
  std::vector<VkCooperativeMatrixPropertiesNV> props(count, {VK_STRUCTURE_TYPE_COOPERATIVE_MATRIX_PROPERTIES_NV});
  if (get(device, &count, props.data()) != VK_SUCCESS) return false;
  // block_coopmat.comp uses exactly this shape and these types.
  return std::any_of(props.begin(), props.end(), [](const VkCooperativeMatrixPropertiesNV& p) {
    return p.MSize == 16 && p.NSize == 16 && p.KSize == 16 && p.AType == VK_COMPONENT_TYPE_FLOAT16_NV &&
           p.BType == VK_COMPONENT_TYPE_FLOAT16_NV && p.CType == VK_COMPONENT_TYPE_FLOAT32_NV &&
           p.DType == VK_COMPONENT_TYPE_FLOAT32_NV && p.scope == VK_SCOPE_SUBGROUP_NV;
  });
}

uint32_t findMemoryType(const VkPhysicalDeviceMemoryProperties& mem, uint32_t type_bits,
                        VkMemoryPropertyFlags required, VkMemoryPropertyFlags preferred) {
  for (VkMemoryPropertyFlags want : {required | preferred, required}) {
    for (uint32_t i = 0; i < mem.memoryTypeCount; ++i) {
      if ((type_bits & (1u << i)) && (mem.memoryTypes[i].propertyFlags & want) == want) return i;
    }
  }
  return UINT32_MAX;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
Buffer::Buffer(Context& context, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use, const char* what)
    : device_(context.device()), size_(size) {
  try {
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = std::max<VkDeviceSize>(size, 16);
    info.usage = usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(device_, &info, nullptr, &buffer_), "vkCreateBuffer");
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(device_, buffer_, &req);
    VkMemoryPropertyFlags required = 0, preferred = 0;
    switch (use) {
      case MemoryUse::DeviceLocal: preferred = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT; break;
      case MemoryUse::Upload: required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT; break;
      case MemoryUse::Readback:
        required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
        preferred = VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
        break;
    }
    const uint32_t type = findMemoryType(context.memoryProperties(), req.memoryTypeBits, required, preferred);
    if (type == UINT32_MAX) throw VulkanError(std::string("Vulkan: no memory type for ") + what + " on " + context.deviceName());
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    const VkResult r = vkAllocateMemory(device_, &alloc, nullptr, &memory_);
    if (r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_HOST_MEMORY) {
      std::ostringstream os;
      os << "Vulkan: out of " << (r == VK_ERROR_OUT_OF_DEVICE_MEMORY ? "device" : "host") << " memory allocating "
         << (req.size >> 20) << " MiB for " << what << " on " << context.deviceName() << " (largest device-local heap "
         << (context.deviceLocalHeapBytes() >> 20) << " MiB); use a smaller batch";
      throw VulkanError(os.str());
    }
    check(r, "vkAllocateMemory");
    check(vkBindBufferMemory(device_, buffer_, memory_, 0), "vkBindBufferMemory");
    if (use != MemoryUse::DeviceLocal) check(vkMapMemory(device_, memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
  } catch (...) {
    release();
    throw;
  }
}

void Buffer::release() {
  if (device_ == VK_NULL_HANDLE) return;
  if (buffer_) vkDestroyBuffer(device_, buffer_, nullptr);
  if (memory_) vkFreeMemory(device_, memory_, nullptr);  // also unmaps
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
  size_ = 0;
}

Buffer::~Buffer() { release(); }

Buffer::Buffer(Buffer&& other) noexcept { *this = std::move(other); }

Buffer& Buffer::operator=(Buffer&& other) noexcept {
  if (this != &other) {
    release();
    device_ = std::exchange(other.device_, VK_NULL_HANDLE);
    buffer_ = std::exchange(other.buffer_, VK_NULL_HANDLE);
    memory_ = std::exchange(other.memory_, VK_NULL_HANDLE);
    size_ = std::exchange(other.size_, 0);
    mapped_ = std::exchange(other.mapped_, nullptr);
  }
  return *this;
}

// ---------------------------------------------------------------------------------------------
ComputePipeline::ComputePipeline(Context& context, const SpirvCode& code, uint32_t binding_count,
                                 uint32_t push_bytes, const std::vector<uint32_t>& specialization, const char* what)
    : device_(context.device()) {
  try {
    VkShaderModuleCreateInfo module{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    module.codeSize = code.word_count * sizeof(uint32_t);
    module.pCode = code.words;
    check(vkCreateShaderModule(device_, &module, nullptr, &module_), what);

    std::vector<VkDescriptorSetLayoutBinding> bindings(binding_count);
    for (uint32_t i = 0; i < binding_count; ++i) {
      bindings[i] = {i, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
    }
    VkDescriptorSetLayoutCreateInfo set{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    set.bindingCount = binding_count;
    set.pBindings = bindings.data();
    check(vkCreateDescriptorSetLayout(device_, &set, nullptr, &set_layout_), what);

    VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes};
    VkPipelineLayoutCreateInfo layout{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    layout.setLayoutCount = 1;
    layout.pSetLayouts = &set_layout_;
    layout.pushConstantRangeCount = push_bytes ? 1 : 0;
    layout.pPushConstantRanges = &push;
    check(vkCreatePipelineLayout(device_, &layout, nullptr, &layout_), what);

    std::vector<VkSpecializationMapEntry> entries(specialization.size());
    for (uint32_t i = 0; i < entries.size(); ++i) entries[i] = {i, i * 4u, 4u};
    VkSpecializationInfo spec{static_cast<uint32_t>(entries.size()), entries.data(), specialization.size() * 4,
                              specialization.data()};
    VkComputePipelineCreateInfo info{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    info.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
    info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    info.stage.module = module_;
    info.stage.pName = "main";
    info.stage.pSpecializationInfo = specialization.empty() ? nullptr : &spec;
    info.layout = layout_;
    check(vkCreateComputePipelines(device_, VK_NULL_HANDLE, 1, &info, nullptr, &pipeline_), what);
  } catch (...) {
    release();
    throw;
  }
}

void ComputePipeline::release() {
  if (device_ == VK_NULL_HANDLE) return;
  if (pipeline_) vkDestroyPipeline(device_, pipeline_, nullptr);
  if (layout_) vkDestroyPipelineLayout(device_, layout_, nullptr);
  if (set_layout_) vkDestroyDescriptorSetLayout(device_, set_layout_, nullptr);
  if (module_) vkDestroyShaderModule(device_, module_, nullptr);
  pipeline_ = VK_NULL_HANDLE;
  layout_ = VK_NULL_HANDLE;
  set_layout_ = VK_NULL_HANDLE;
  module_ = VK_NULL_HANDLE;
}

ComputePipeline::~ComputePipeline() { release(); }

ComputePipeline::ComputePipeline(ComputePipeline&& other) noexcept { *this = std::move(other); }

ComputePipeline& ComputePipeline::operator=(ComputePipeline&& other) noexcept {
  if (this != &other) {
    release();
    device_ = std::exchange(other.device_, VK_NULL_HANDLE);
    module_ = std::exchange(other.module_, VK_NULL_HANDLE);
    set_layout_ = std::exchange(other.set_layout_, VK_NULL_HANDLE);
    layout_ = std::exchange(other.layout_, VK_NULL_HANDLE);
    pipeline_ = std::exchange(other.pipeline_, VK_NULL_HANDLE);
  }
  return *this;
}

// ---------------------------------------------------------------------------------------------
DescriptorSets::DescriptorSets(Context& context, VkDescriptorSetLayout layout, uint32_t set_count,
                               uint32_t binding_count)
    : device_(context.device()) {
  VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, set_count * binding_count};
  VkDescriptorPoolCreateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  info.maxSets = set_count;
  info.poolSizeCount = 1;
  info.pPoolSizes = &size;
  check(vkCreateDescriptorPool(device_, &info, nullptr, &pool_), "vkCreateDescriptorPool");
  std::vector<VkDescriptorSetLayout> layouts(set_count, layout);
  VkDescriptorSetAllocateInfo alloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  alloc.descriptorPool = pool_;
  alloc.descriptorSetCount = set_count;
  alloc.pSetLayouts = layouts.data();
  sets_.resize(set_count);
  const VkResult r = vkAllocateDescriptorSets(device_, &alloc, sets_.data());
  if (r != VK_SUCCESS) {
    release();
    check(r, "vkAllocateDescriptorSets");
  }
}

void DescriptorSets::bind(uint32_t i, uint32_t binding, const Buffer& buffer) {
  VkDescriptorBufferInfo info{buffer.handle(), 0, VK_WHOLE_SIZE};
  VkWriteDescriptorSet write{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
  write.dstSet = sets_[i];
  write.dstBinding = binding;
  write.descriptorCount = 1;
  write.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
  write.pBufferInfo = &info;
  vkUpdateDescriptorSets(device_, 1, &write, 0, nullptr);
}

void DescriptorSets::release() {
  if (device_ && pool_) vkDestroyDescriptorPool(device_, pool_, nullptr);  // frees the sets
  pool_ = VK_NULL_HANDLE;
  sets_.clear();
}

DescriptorSets::~DescriptorSets() { release(); }

DescriptorSets::DescriptorSets(DescriptorSets&& other) noexcept { *this = std::move(other); }

DescriptorSets& DescriptorSets::operator=(DescriptorSets&& other) noexcept {
  if (this != &other) {
    release();
    device_ = std::exchange(other.device_, VK_NULL_HANDLE);
    pool_ = std::exchange(other.pool_, VK_NULL_HANDLE);
    sets_ = std::move(other.sets_);
  }
  return *this;
}

// ---------------------------------------------------------------------------------------------
Context::Context(const ContextOptions& options) {
  std::string request = options.device;
  if (request.empty()) {
    const char* env = std::getenv("SWEPT_VK_DEVICE");
    request = env && *env ? env : "auto";
  }
  instance_ = createInstance();
  try {
    const std::vector<VkPhysicalDevice> devices = physicalDevices(instance_);
    const size_t index = chooseDevice(devices, request);
    physical_ = devices[index];
    vkGetPhysicalDeviceProperties(physical_, &properties_);
    vkGetPhysicalDeviceMemoryProperties(physical_, &memory_properties_);
    spdlog::info("swept vulkan: device {} (request '{}'; devices: {})", describe(physical_, index), request,
                 deviceList(devices));

    // Probe what the shaders need.
    const bool has_coop_ext = options.want_cooperative_matrix && hasExtension(physical_, VK_NV_COOPERATIVE_MATRIX_EXTENSION_NAME);
    VkPhysicalDeviceCooperativeMatrixFeaturesNV coop{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_COOPERATIVE_MATRIX_FEATURES_NV};
    VkPhysicalDeviceVulkan12Features f12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    VkPhysicalDeviceVulkan11Features f11{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES};
    f11.pNext = &f12;
    if (has_coop_ext) f12.pNext = &coop;
    VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    f2.pNext = &f11;
    vkGetPhysicalDeviceFeatures2(physical_, &f2);
    VkPhysicalDeviceSubgroupProperties subgroup{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &subgroup;
    vkGetPhysicalDeviceProperties2(physical_, &p2);
    features_.shader_float16 = f12.shaderFloat16;
    features_.storage_buffer_16bit = f11.storageBuffer16BitAccess;
    features_.subgroup_extended_types = f12.shaderSubgroupExtendedTypes;
    features_.vulkan_memory_model = f12.vulkanMemoryModel;
    features_.subgroup_size = subgroup.subgroupSize;
    const VkSubgroupFeatureFlags need = VK_SUBGROUP_FEATURE_BASIC_BIT | VK_SUBGROUP_FEATURE_ARITHMETIC_BIT;
    features_.subgroup_arithmetic = (subgroup.supportedOperations & need) == need &&
                                    (subgroup.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT);
    features_.cooperative_matrix_nv = has_coop_ext && coop.cooperativeMatrix && f12.vulkanMemoryModel &&
                                      f12.shaderFloat16 && f11.storageBuffer16BitAccess &&
                                      cooperativeMatrixShapeSupported(instance_, physical_);
    // SWEPT_VK_DISABLE=fp16,storage16,subgroup,coopmat treats those features as missing, so the
    // fallback paths can be tested (and compared) on a device that has everything.
    if (const char* disable = std::getenv("SWEPT_VK_DISABLE")) {
      const std::string list = std::string(",") + disable + ",";
      auto off = [&](const char* name) { return list.find(std::string(",") + name + ",") != std::string::npos; };
      if (off("fp16")) features_.shader_float16 = false;
      if (off("storage16")) features_.storage_buffer_16bit = false;
      if (off("subgroup")) features_.subgroup_arithmetic = false;
      if (off("coopmat")) features_.cooperative_matrix_nv = false;
      spdlog::warn("swept vulkan: SWEPT_VK_DISABLE={} treats those features as missing", disable);
    }

    uint32_t family_count = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(physical_, &family_count, nullptr);
    std::vector<VkQueueFamilyProperties> families(family_count);
    vkGetPhysicalDeviceQueueFamilyProperties(physical_, &family_count, families.data());
    queue_family_ = UINT32_MAX;
    for (uint32_t i = 0; i < family_count && queue_family_ == UINT32_MAX; ++i) {
      if (families[i].queueFlags & VK_QUEUE_COMPUTE_BIT) queue_family_ = i;
    }
    if (queue_family_ == UINT32_MAX) throw VulkanError("Vulkan: " + deviceName() + " has no compute queue");

    // Enable exactly the features we use (PLATFORM.md: fp16 and 16-bit storage must be enabled
    // at device creation or the shaders using them fail).
    VkPhysicalDeviceCooperativeMatrixFeaturesNV coop_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_COOPERATIVE_MATRIX_FEATURES_NV};
    coop_on.cooperativeMatrix = VK_TRUE;
    VkPhysicalDeviceVulkan12Features f12_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    f12_on.shaderFloat16 = features_.shader_float16;
    f12_on.shaderSubgroupExtendedTypes = features_.subgroup_extended_types;
    f12_on.vulkanMemoryModel = features_.cooperative_matrix_nv;
    if (features_.cooperative_matrix_nv) f12_on.pNext = &coop_on;
    VkPhysicalDeviceVulkan11Features f11_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES};
    f11_on.storageBuffer16BitAccess = features_.storage_buffer_16bit;
    f11_on.pNext = &f12_on;
    const float priority = 1.0f;
    VkDeviceQueueCreateInfo queue{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    queue.queueFamilyIndex = queue_family_;
    queue.queueCount = 1;
    queue.pQueuePriorities = &priority;
    const char* coop_ext = VK_NV_COOPERATIVE_MATRIX_EXTENSION_NAME;
    VkDeviceCreateInfo info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    info.pNext = &f11_on;
    info.queueCreateInfoCount = 1;
    info.pQueueCreateInfos = &queue;
    info.enabledExtensionCount = features_.cooperative_matrix_nv ? 1 : 0;
    info.ppEnabledExtensionNames = &coop_ext;
    check(vkCreateDevice(physical_, &info, nullptr, &device_), "vkCreateDevice");
    vkGetDeviceQueue(device_, queue_family_, 0, &queue_);

    VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool.queueFamilyIndex = queue_family_;
    check(vkCreateCommandPool(device_, &pool, nullptr, &pool_), "vkCreateCommandPool");
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = pool_;
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    check(vkAllocateCommandBuffers(device_, &alloc, &cmd_), "vkAllocateCommandBuffers");
    VkFenceCreateInfo fence{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    check(vkCreateFence(device_, &fence, nullptr, &fence_), "vkCreateFence");
  } catch (...) {
    destroy();
    throw;
  }
}

Context::~Context() { destroy(); }

void Context::destroy() {
  if (device_) {
    vkDeviceWaitIdle(device_);
    if (fence_) vkDestroyFence(device_, fence_, nullptr);
    if (pool_) vkDestroyCommandPool(device_, pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
  device_ = VK_NULL_HANDLE;
  instance_ = VK_NULL_HANDLE;
  fence_ = VK_NULL_HANDLE;
  pool_ = VK_NULL_HANDLE;
}

std::string Context::deviceType() const { return typeName(properties_.deviceType); }

VkDeviceSize Context::deviceLocalHeapBytes() const {
  VkDeviceSize best = 0;
  for (uint32_t i = 0; i < memory_properties_.memoryHeapCount; ++i) {
    if (memory_properties_.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) {
      best = std::max(best, memory_properties_.memoryHeaps[i].size);
    }
  }
  if (best == 0) {  // devices without a device-local heap (some CPU drivers): the largest heap
    for (uint32_t i = 0; i < memory_properties_.memoryHeapCount; ++i) best = std::max(best, memory_properties_.memoryHeaps[i].size);
  }
  return best;
}

VkCommandBuffer Context::begin() {
  if (in_flight_) {  // a previous submission ended in an exception before its wait finished
    check(vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences (previous submission)");
    in_flight_ = false;
  }
  check(vkResetCommandBuffer(cmd_, 0), "vkResetCommandBuffer");
  VkCommandBufferBeginInfo info{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  info.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(cmd_, &info), "vkBeginCommandBuffer");
  return cmd_;
}

void Context::submitAndWait() {
  // The host reads what the last commands wrote: make it visible to the host domain.
  VkMemoryBarrier to_host{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  to_host.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  to_host.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &to_host, 0, nullptr, 0, nullptr);
  check(vkEndCommandBuffer(cmd_), "vkEndCommandBuffer");
  check(vkResetFences(device_, 1, &fence_), "vkResetFences");
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &cmd_;
  check(vkQueueSubmit(queue_, 1, &submit, fence_), "vkQueueSubmit");
  in_flight_ = true;
  check(vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
  in_flight_ = false;
}

void Context::barrier(VkCommandBuffer cmd) {
  VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                    VK_ACCESS_TRANSFER_WRITE_BIT;
  const VkPipelineStageFlags stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  vkCmdPipelineBarrier(cmd, stages, stages, 0, 1, &b, 0, nullptr, 0, nullptr);
}

std::vector<std::string> Context::listDevices() {
  VkInstance instance = createInstance();
  std::vector<std::string> out;
  try {
    const auto devices = physicalDevices(instance);
    for (size_t i = 0; i < devices.size(); ++i) out.push_back(describe(devices[i], i));
  } catch (...) {
    vkDestroyInstance(instance, nullptr);
    throw;
  }
  vkDestroyInstance(instance, nullptr);
  return out;
}

}  // namespace swept::vk
