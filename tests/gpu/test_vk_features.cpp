// One round trip per Vulkan feature the engine relies on (Kompute's habit): fp16 storage, fp16
// arithmetic, subgroup min, push constants, specialization constants. Each runs a tiny shader
// from tests/gpu/shaders on the chosen device (lavapipe in CI) and checks every element against a
// value computed here. Output buffers are poisoned first, so an element left unwritten fails.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "vk_context.hpp"

namespace swept::vk {
SpirvCode testShader(std::string_view name);
}

namespace {

using namespace swept::vk;

class VulkanFeature : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { context = std::make_unique<Context>(ContextOptions{}); }
  static void TearDownTestSuite() { context.reset(); }

  static Buffer hostBuffer(size_t bytes) {
    Buffer b(*context, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, MemoryUse::Upload, "test buffer");
    std::memset(b.mapped(), 0xff, bytes);  // poison: NaN as fp32 and fp16, 0xffffffff as uint
    return b;
  }

  template <class Push>
  static void run(const ComputePipeline& pipeline, const std::vector<const Buffer*>& buffers, const Push& push,
                  uint32_t group_count) {
    DescriptorSets sets(*context, pipeline.setLayout(), 1, static_cast<uint32_t>(buffers.size()));
    for (uint32_t i = 0; i < buffers.size(); ++i) sets.bind(0, i, *buffers[i]);
    VkCommandBuffer cmd = context->begin();
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.handle());
    VkDescriptorSet set = sets.set(0);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.layout(), 0, 1, &set, 0, nullptr);
    if (sizeof(Push) > 1) vkCmdPushConstants(cmd, pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(Push), &push);
    vkCmdDispatch(cmd, group_count, 1, 1);
    context->submitAndWait();
  }

  static inline std::unique_ptr<Context> context;
};

struct NoPush {
  char unused;
};

std::vector<uint16_t> toHalfBits(const std::vector<float>& v) {
  std::vector<uint16_t> bits(v.size());
  for (size_t i = 0; i < v.size(); ++i) bits[i] = Eigen::numext::bit_cast<uint16_t>(Eigen::half(v[i]));
  return bits;
}

float fromHalfBits(uint16_t bits) {
  return static_cast<float>(Eigen::numext::bit_cast<Eigen::half>(bits));
}

// 100 values (not a multiple of the 64-wide workgroup), exactly representable in fp16, as are
// 2v + 1 and v^2 + 0.5 (quarter steps up to 24.75), so the comparisons can be exact.
std::vector<float> halfExactInputs() {
  std::vector<float> v(100);
  for (size_t i = 0; i < v.size(); ++i) v[i] = 0.25f * static_cast<float>(i % 20) - 2.0f;
  return v;
}

TEST_F(VulkanFeature, Fp16StorageRoundTrip) {
  ASSERT_TRUE(context->features().storage_buffer_16bit) << context->deviceName() << " lacks storageBuffer16BitAccess";
  const std::vector<float> in = halfExactInputs();
  const std::vector<uint16_t> bits = toHalfBits(in);
  Buffer input = hostBuffer(bits.size() * 2), output = hostBuffer(bits.size() * 2);
  std::memcpy(input.mapped(), bits.data(), bits.size() * 2);
  ComputePipeline pipeline(*context, testShader("fp16_storage"), 2, 4, {}, "fp16_storage");
  run(pipeline, {&input, &output}, static_cast<uint32_t>(in.size()), 2);
  const auto* out = static_cast<const uint16_t*>(output.mapped());
  for (size_t i = 0; i < in.size(); ++i) EXPECT_EQ(fromHalfBits(out[i]), 2 * in[i] + 1) << "element " << i;
}

TEST_F(VulkanFeature, Fp16ArithmeticRoundTrip) {
  ASSERT_TRUE(context->features().shader_float16) << context->deviceName() << " lacks shaderFloat16";
  const std::vector<float> in = halfExactInputs();
  const std::vector<uint16_t> bits = toHalfBits(in);
  Buffer input = hostBuffer(bits.size() * 2), output = hostBuffer(bits.size() * 2);
  std::memcpy(input.mapped(), bits.data(), bits.size() * 2);
  ComputePipeline pipeline(*context, testShader("fp16_arithmetic"), 2, 4, {}, "fp16_arithmetic");
  run(pipeline, {&input, &output}, static_cast<uint32_t>(in.size()), 2);
  const auto* out = static_cast<const uint16_t*>(output.mapped());
  for (size_t i = 0; i < in.size(); ++i) EXPECT_EQ(fromHalfBits(out[i]), in[i] * in[i] + 0.5f) << "element " << i;
}

TEST_F(VulkanFeature, SubgroupMinMatchesBruteForce) {
  ASSERT_TRUE(context->features().subgroup_arithmetic) << context->deviceName() << " lacks subgroup arithmetic";
  // 256 distinct values in a scrambled order, so each subgroup's minimum sits at a different lane.
  const size_t count = 256;
  std::vector<float> in(count);
  for (size_t i = 0; i < count; ++i) in[i] = static_cast<float>((i * 97) % count) - 100.0f;
  Buffer input = hostBuffer(count * 4), minima = hostBuffer(count * 4), sizes = hostBuffer(count * 4);
  std::memcpy(input.mapped(), in.data(), count * 4);
  ComputePipeline pipeline(*context, testShader("subgroup_min"), 3, 0, {}, "subgroup_min");
  run(pipeline, {&input, &minima, &sizes}, NoPush{}, count / 64);
  const auto* size = static_cast<const uint32_t*>(sizes.mapped());
  const uint32_t s = size[0];
  ASSERT_EQ(s, context->features().subgroup_size);
  ASSERT_TRUE(s >= 1 && 64 % s == 0) << "subgroup size " << s;
  const auto* m = static_cast<const float*>(minima.mapped());
  for (size_t first = 0; first < count; first += s) {
    EXPECT_EQ(size[first], s);
    float expected = in[first];
    for (size_t i = first; i < first + s; ++i) expected = std::min(expected, in[i]);
    EXPECT_EQ(m[first], expected) << "subgroup starting at " << first;
  }
}

TEST_F(VulkanFeature, PushConstantsReachTheShader) {
  struct Push {
    uint32_t count;
    float scale, offset;
  };
  // 70 elements: one full and one partial workgroup, so `count` must cut the second.
  const Push push{70, 0.5f, -3.0f};
  Buffer output = hostBuffer(128 * 4);
  ComputePipeline pipeline(*context, testShader("push_constants"), 1, sizeof(Push), {}, "push_constants");
  run(pipeline, {&output}, push, 2);
  const auto* out = static_cast<const float*>(output.mapped());
  for (uint32_t i = 0; i < push.count; ++i) EXPECT_EQ(out[i], push.scale * static_cast<float>(i) + push.offset) << i;
  for (uint32_t i = push.count; i < 128; ++i) EXPECT_TRUE(std::isnan(out[i])) << "element " << i << " past count was written";
}

TEST_F(VulkanFeature, LoopIterationsOfOneInvocation) {
  // The platform fact behind the culling flag pass's slices (vk_engine.cpp, kShaderLoopCap): on
  // llvmpipe all loops of one invocation together stop after 65535 iterations, silently; a
  // conformant GPU runs them all. 40,000 + 40,000 iterations: each loop alone fits, both do not.
  struct Push {
    uint32_t first, second;
  };
  const Push push{40000, 40000};
  Buffer ones = hostBuffer(4 * 4), done = hostBuffer(2 * 4);
  for (int i = 0; i < 4; ++i) static_cast<uint32_t*>(ones.mapped())[i] = 1;
  ComputePipeline pipeline(*context, testShader("loop_iterations"), 2, sizeof(Push), {}, "loop_iterations");
  run(pipeline, {&ones, &done}, push, 1);
  const auto* out = static_cast<const uint32_t*>(done.mapped());
  std::printf("loop iterations done on %s: %u + %u of %u + %u\n", context->deviceName().c_str(), out[0], out[1],
              push.first, push.second);
  EXPECT_EQ(out[0], push.first);
  if (context->deviceName().find("llvmpipe") != std::string::npos) {
    EXPECT_LT(out[1], push.second) << "llvmpipe ran past 65535 loop iterations: kShaderLoopCap may be relaxed";
    EXPECT_GE(out[0] + out[1], 65530u);
    EXPECT_LE(out[0] + out[1], 65535u);
  } else {
    EXPECT_EQ(out[1], push.second);
  }
}

TEST_F(VulkanFeature, SpecializationConstantsSetWorkgroupSizeAndArrays) {
  // Two specializations of one module: the defaults would give 1 * 64.
  for (const std::vector<uint32_t>& spec : {std::vector<uint32_t>{128, 3, 16}, std::vector<uint32_t>{48, 7, 48}}) {
    const uint32_t groups = 3;
    Buffer sums = hostBuffer(groups * 4), sizes = hostBuffer(groups * 4);
    ComputePipeline pipeline(*context, testShader("spec_constants"), 2, 0, spec, "spec_constants");
    run(pipeline, {&sums, &sizes}, NoPush{}, groups);
    const auto* s = static_cast<const uint32_t*>(sums.mapped());
    const auto* z = static_cast<const uint32_t*>(sizes.mapped());
    for (uint32_t g = 0; g < groups; ++g) {
      EXPECT_EQ(z[g], spec[0]) << "group " << g;
      EXPECT_EQ(s[g], spec[0] * spec[1]) << "group " << g;
    }
  }
}

}  // namespace
