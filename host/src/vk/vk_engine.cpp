#include "swept/vk_engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>
#include <sstream>

#include <spdlog/spdlog.h>

#include "swept/swept_bound.hpp"
#include "vk_context.hpp"

namespace swept {

std::string toString(VkPrecision precision) {
  switch (precision) {
    case VkPrecision::Fp16: return "fp16";
    case VkPrecision::Fp16Storage: return "fp16 storage/fp32 math";
    case VkPrecision::Fp32: return "fp32";
  }
  return "?";
}

namespace {

using vk::Buffer;
using vk::ComputePipeline;
using vk::MemoryUse;

// Mirrors EnginePush in shaders/include/engine_layout.glsl.
struct EnginePush {
  uint32_t rows = 0, chunk_points = 0, point_offset = 0, motion_offset = 0;
  uint32_t total_points = 0, total_motions = 0, width = 0, layers = 0, dof = 0, layer = 0;
  uint32_t weight_offset = 0, aux_a = 0, aux_b = 0, aux_c = 0;
  uint32_t compact = 0, pair_offset = 0;
  float cap = 0;
  uint32_t scan_groups = 0;
  uint32_t cull_c0 = 0, cull_c1 = 0;
  uint32_t point_inputs = 3, aux_bound = 0;
  float query_cap = 0;
};
constexpr uint32_t kBindings = 16;  // engine_layout.glsl: BINDING_H_IN .. BINDING_PAIR_BOUND
enum Binding : uint32_t {
  kHIn = 0, kHOut, kWeights, kAux, kPointNormalized, kPointPart, kMotionPart, kDist, kResult, kPoints, kMotions,
  kPairs, kCullData, kCullIndex, kScan, kPairBound
};
constexpr uint32_t kCullPairsPerGroup = 1024;  // cull_flags.comp / cull_scatter.comp

// The motions' bounds as the device reads them (shaders/include/cull_bound.glsl): all float
// arrays in one buffer, per motion a header of 8 uints and per link (sphere offset, group offset,
// group count).
struct CullPack {
  std::vector<float> data;
  std::vector<uint32_t> index;
};

CullPack packBounds(const std::vector<SweptBoundMotion>& bounds, const PointCloud& cloud, const CloudIndex* index) {
  // The device reads every capsule: bounds prepared on demand are refined in full first (near the
  // cloud's index when it is this cloud's, as eagerly).
  if (index && !index->describes(cloud)) index = nullptr;
  for (const SweptBoundMotion& b : bounds) SweptBound::complete(b, index);
  CullPack pack;
  const size_t K = bounds.size();
  pack.index.assign(8 * K, 0);
  for (size_t k = 0; k < K; ++k) {
    const SweptBoundMotion& b = bounds[k];
    uint32_t* h = &pack.index[8 * k];
    if (b.empty()) continue;
    h[0] = static_cast<uint32_t>(b.links);
    h[1] = static_cast<uint32_t>(b.substeps);
    h[2] = static_cast<uint32_t>(b.chunks);
    h[3] = static_cast<uint32_t>(b.chunk);
    h[4] = static_cast<uint32_t>(pack.data.size());
    pack.data.insert(pack.data.end(), b.nodes.begin(), b.nodes.end());
    h[5] = static_cast<uint32_t>(pack.data.size());
    pack.data.insert(pack.data.end(), b.link_capsules.begin(), b.link_capsules.end());
    // Sphere and group capsules per link, sub-step after sub-step (an unrefined one's block zeros,
    // never read: its link capsule carries the flag).
    const size_t S = static_cast<size_t>(b.substeps);
    std::vector<uint32_t> sphere_offset(b.links), group_offset(b.links);
    const auto lay = [&](bool spheres) {
      uint32_t capsules = 0;
      for (int l = 0; l < b.links; ++l) {
        (spheres ? sphere_offset : group_offset)[l] = capsules;
        const size_t per = static_cast<size_t>(b.group_count[l]) * (spheres ? SweptBound::kGroup : 1);
        for (size_t k = 0; k < S; ++k) {
          const float* block = spheres ? b.sphereCapsules(l, static_cast<int>(k)) : b.groupCapsules(l, static_cast<int>(k));
          if (block) pack.data.insert(pack.data.end(), block, block + 8 * per);
          else pack.data.insert(pack.data.end(), 8 * per, 0.0f);
        }
        capsules += static_cast<uint32_t>(per * S);
      }
    };
    h[6] = static_cast<uint32_t>(pack.data.size());
    lay(true);
    const uint32_t group_caps = static_cast<uint32_t>(pack.data.size());
    lay(false);
    h[7] = static_cast<uint32_t>(pack.index.size());
    pack.index.push_back(group_caps);
    for (int l = 0; l < b.links; ++l) {
      pack.index.push_back(sphere_offset[l]);
      pack.index.push_back(group_offset[l]);
      pack.index.push_back(static_cast<uint32_t>(b.group_count[l]));
    }
    h = &pack.index[8 * k];  // the push_backs may have moved the storage
    (void)h;
  }
  return pack;
}

// llvmpipe (lavapipe) ends every loop of a shader invocation after 65535 iterations of all its
// loops together (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS, a guard against endless loops, not
// reported anywhere): past it the bound's loops stop early and the flag pass culls pairs it must
// keep. So the flag pass runs once per slice of the bounds' chunks, each slice's worst case (every
// test passing, in every loop of cull_bound.glsl and cull_flags.comp) under that cap. Other
// devices have no such cap; the slices still bound the work of one dispatch there.
constexpr uint64_t kShaderLoopCap = 65535;

// Worst-case loop iterations of one flag-pass invocation testing `chunks` chunks of `bounds`
// (counted as llvmpipe counts them: one per pass through a loop body, the pass that exits included;
// lanes of other motions at most take the largest counts of each loop). keepPair and pairBound
// (cull_bound.glsl) have the same loops, so the count holds for both flag passes.
uint64_t cullSliceIterations(const std::vector<SweptBoundMotion>& bounds, uint64_t chunks) {
  uint64_t links = 0, chunk = 0;
  std::vector<uint64_t> groups;  // per link index, the largest group count
  for (const SweptBoundMotion& b : bounds) {
    if (b.empty()) continue;
    links = std::max<uint64_t>(links, b.links);
    chunk = std::max<uint64_t>(chunk, b.chunk);
    groups.resize(links, 0);
    for (int l = 0; l < b.links; ++l) groups[l] = std::max<uint64_t>(groups[l], b.group_count[l]);
  }
  uint64_t per_pair = links + 1;  // the links loop
  for (uint64_t l = 0; l < links; ++l)
    per_pair += (chunks + 1) + chunks * ((chunk + 1) + chunk * (groups[l] + 1));  // chunks, sub-steps, groups
  const uint64_t pairs = kCullPairsPerGroup / 256;  // per invocation (cull_flags.comp)
  return pairs * per_pair + (pairs + 1) + 9;        // + its pairs loop and the 8-step reduction
}

// Chunks per flag-pass slice: the most whose worst case stays under the cap. Throws
// std::invalid_argument on llvmpipe when not even one chunk fits.
uint64_t cullSliceChunks(const std::vector<SweptBoundMotion>& bounds, bool llvmpipe, const std::string& device,
                         const std::string& pass = "culling") {
  uint64_t max_chunks = 1;
  for (const SweptBoundMotion& b : bounds) max_chunks = std::max<uint64_t>(max_chunks, b.chunks);
  uint64_t lo = 0, hi = max_chunks;  // the largest count within the cap, by bisection (monotone)
  while (lo < hi) {
    const uint64_t mid = (lo + hi + 1) / 2;
    if (cullSliceIterations(bounds, mid) <= kShaderLoopCap) lo = mid;
    else hi = mid - 1;
  }
  if (lo == 0 && llvmpipe) {
    throw std::invalid_argument(
        "VkEngine::evaluate: " + pass + " on " + device + " needs up to " +
        std::to_string(cullSliceIterations(bounds, 1)) +
        " shader loop iterations per invocation for one chunk of the motion bounds, above llvmpipe's " +
        "limit of " + std::to_string(kShaderLoopCap) +
        " (LP_MAX_TGSI_LOOP_ITERATIONS); expected fewer spheres per link (a larger SphereModelOptions::cell) " +
        "or fewer sub-steps per chunk (a smaller SweptBoundOptions::chunk)");
  }
  return std::max<uint64_t>(lo, 1);
}

// Where the small fp32 tensors live in the aux buffer (engine_layout.glsl), in floats.
struct AuxLayout {
  uint32_t input_point_cols = 0;  // [width][3]
  uint32_t motion_cols = 0;       // [layers][width][2 dof]
  uint32_t biases = 0;            // [layers][width]
  uint32_t blocks = 0;            // per block: point columns [width][3], then scale [width]
  uint32_t output = 0;            // weight [width], bias, output_scale
  uint32_t bound = 0;             // bound-input networks (bound_input.glsl): clamp, offset, scale, base,
                                  // then the b column of every layer [layers][width]; else 0
  uint32_t blockPointCols(int b, int n) const { return blocks + static_cast<uint32_t>(b * 4 * n); }
  uint32_t blockScale(int b, int n) const { return blockPointCols(b, n) + static_cast<uint32_t>(3 * n); }
};

std::vector<float> packAux(const Network& net, AuxLayout& layout) {
  const int n = net.width, in = net.inputDim(), q = 2 * net.dof, layers = net.blocks + 1, pi = net.pointInputs();
  std::vector<float> aux;
  aux.reserve(static_cast<size_t>(2 * in + 3 * n + layers * n * (q + 1) + net.blocks * 4 * n + n + 2));
  for (int i = 0; i < in; ++i) aux.push_back(net.input_offset[i]);
  for (int i = 0; i < in; ++i) aux.push_back(net.input_scale[i]);
  layout.input_point_cols = static_cast<uint32_t>(aux.size());
  for (int j = 0; j < n; ++j)
    for (int c = 0; c < 3; ++c) aux.push_back(net.input.weight(j, c));
  layout.motion_cols = static_cast<uint32_t>(aux.size());
  for (int l = 0; l < layers; ++l) {
    const Eigen::MatrixXf& w = l == 0 ? net.input.weight : net.block[l - 1].weight;
    const int first = l == 0 ? pi : n + pi;
    for (int j = 0; j < n; ++j)
      for (int c = 0; c < q; ++c) aux.push_back(w(j, first + c));
  }
  layout.biases = static_cast<uint32_t>(aux.size());
  for (int l = 0; l < layers; ++l) {
    const Eigen::VectorXf& b = l == 0 ? net.input.bias : net.block[l - 1].bias;
    for (int j = 0; j < n; ++j) aux.push_back(b[j]);
  }
  layout.blocks = static_cast<uint32_t>(aux.size());
  for (int b = 0; b < net.blocks; ++b) {
    for (int j = 0; j < n; ++j)
      for (int c = 0; c < 3; ++c) aux.push_back(net.block[b].weight(j, n + c));
    for (int j = 0; j < n; ++j) aux.push_back(net.block_scale[b][j]);
  }
  layout.output = static_cast<uint32_t>(aux.size());
  for (int j = 0; j < n; ++j) aux.push_back(net.output.weight(0, j));
  aux.push_back(net.output.bias[0]);
  aux.push_back(net.output_scale);
  layout.bound = 0;
  if (net.bound_input) {
    layout.bound = static_cast<uint32_t>(aux.size());
    aux.push_back(static_cast<float>(net.bound_input->clamp));  // as CpuEvaluator rounds it
    aux.push_back(net.input_offset[3]);
    aux.push_back(net.input_scale[3]);
    aux.push_back(net.bound_input->base ? 1.0f : 0.0f);
    for (int l = 0; l < layers; ++l) {
      const Eigen::MatrixXf& w = l == 0 ? net.input.weight : net.block[l - 1].weight;
      const int column = l == 0 ? 3 : n + 3;
      for (int j = 0; j < n; ++j) aux.push_back(w(j, column));
    }
  }
  return aux;
}

// The blocks' width x width matrices, row-major [output][input], block after block, as fp32 or
// fp16 bits (Eigen::half rounds to nearest even).
std::vector<uint8_t> packBlockMatrices(const Network& net, bool fp16) {
  const size_t n = static_cast<size_t>(net.width);
  const size_t count = static_cast<size_t>(net.blocks) * n * n;
  std::vector<uint8_t> bytes(std::max<size_t>(count, 1) * (fp16 ? 2 : 4));
  size_t e = 0;
  for (int b = 0; b < net.blocks; ++b) {
    for (size_t j = 0; j < n; ++j) {
      for (size_t m = 0; m < n; ++m, ++e) {
        const float w = net.block[b].weight(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(m));
        if (fp16) {
          const uint16_t h = Eigen::numext::bit_cast<uint16_t>(Eigen::half(w));
          std::memcpy(bytes.data() + 2 * e, &h, 2);
        } else {
          std::memcpy(bytes.data() + 4 * e, &w, 4);
        }
      }
    }
  }
  return bytes;
}

uint32_t groups(uint64_t items, uint32_t per_group) {
  // Grid-stride shaders loop, so 65535 groups (the guaranteed minimum limit) always suffice.
  return static_cast<uint32_t>(std::clamp<uint64_t>((items + per_group - 1) / per_group, 1, 65535));
}

std::string mib(uint64_t bytes) { return std::to_string((bytes + (1u << 20) - 1) >> 20) + " MiB"; }

constexpr VkBufferUsageFlags kStorage =
    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;

// Tile sizes of block.comp (specialization constants): 64 x 64 outputs, 4 x 4 per invocation,
// k-steps of 16: 8 KiB of fp32 shared memory, within every device's 16 KiB minimum.
constexpr uint32_t kTileM = 64, kTileN = 64, kTileK = 16, kThreadM = 4, kThreadN = 4;
constexpr uint32_t kOutputRowsPerGroup = 16;
constexpr uint32_t kRowAlignment = 64;  // block_coopmat.comp reads whole 64-row tiles

}  // namespace

struct VkEngine::Impl {
  Network net;
  VkEngineOptions options;
  VkEngineInfo info;
  bool coop = false;
  size_t store_bytes = 4;

  std::unique_ptr<vk::Context> ctx;
  ComputePipeline prepare_points, prepare_motions, init_rows, block, output, reduce;
  ComputePipeline cull_flags, cull_flags_bound, cull_scan, cull_scatter;
  AuxLayout aux_layout;
  Buffer weights, aux;
  // Per-request buffers, grown on demand and kept: no allocation for a request that fits.
  Buffer upload, readback, points, motions, point_normalized, point_part, motion_part, dist, result;
  Buffer pairs, cull_data, cull_index, scan, pair_bound;
  Buffer h[2];
  vk::DescriptorSets sets;
  bool sets_dirty = true;
  bool lost = false;
  std::mutex mutex;  // one request at a time: the buffers and the command buffer are shared

  Impl(Network network, VkEngineOptions opts) : net(std::move(network)), options(std::move(opts)) {
    net.validate();
    build();
  }

  void fallback(const std::string& what) {
    spdlog::warn("swept vulkan fallback on {}: {}", ctx->deviceName(), what);
    info.fallbacks.push_back(what);
  }

  // Device, pipelines and resident weights; again after a device loss.
  void build() {
    for (Buffer* b : {&upload, &readback, &points, &motions, &point_normalized, &point_part, &motion_part, &dist,
                      &result, &weights, &aux, &h[0], &h[1], &pairs, &cull_data, &cull_index, &scan, &group_pairs,
                      &pair_bound}) {
      *b = Buffer();
    }
    sets = vk::DescriptorSets();
    for (ComputePipeline* p : {&prepare_points, &prepare_motions, &init_rows, &block, &output, &reduce, &cull_flags,
                               &cull_flags_bound, &cull_scan, &cull_scatter})
      *p = ComputePipeline();
    ctx.reset();
    coop = false;
    const char* coop_env = std::getenv("SWEPT_VK_COOPMAT");
    const bool coop_allowed = options.cooperative_matrix && !(coop_env && std::string(coop_env) == "0");
    ctx = std::make_unique<vk::Context>(vk::ContextOptions{options.device, coop_allowed});
    const vk::DeviceFeatures& f = ctx->features();
    info = VkEngineInfo{};
    info.device_name = ctx->deviceName();
    info.device_type = ctx->deviceType();
    info.subgroup_size = f.subgroup_size;

    VkPrecision p = options.precision;
    if (p == VkPrecision::Fp16 && !f.shader_float16) {
      fallback("shaderFloat16 is not supported: fp16 storage with fp32 arithmetic instead of fp16 arithmetic");
      p = VkPrecision::Fp16Storage;
    }
    if (p != VkPrecision::Fp32 && !f.storage_buffer_16bit) {
      fallback("storageBuffer16BitAccess is not supported: fp32 instead of fp16 weights and activations");
      p = VkPrecision::Fp32;
    }
    info.precision = p;
    store_bytes = p == VkPrecision::Fp32 ? 4 : 2;
    info.subgroup_arithmetic = f.subgroup_arithmetic;
    if (!f.subgroup_arithmetic) fallback("no subgroup arithmetic in compute shaders: shared-memory reductions");
    if (coop_allowed && f.cooperative_matrix_nv) {
      if (p == VkPrecision::Fp32) {
        fallback("cooperative matrix needs fp16 weights: portable fp32 block shader");
      } else if (net.width % 64 != 0) {
        fallback("cooperative matrix needs a width divisible by 64, got " + std::to_string(net.width) +
                 ": portable block shader");
      } else {
        coop = true;
      }
    }
    info.cooperative_matrix = coop;

    const std::string s = p == VkPrecision::Fp32 ? "f32" : "f16s";
    const std::string sg = f.subgroup_arithmetic ? "_sg" : "";
    const std::string block_name = coop ? "block_coopmat" : p == VkPrecision::Fp16 ? "block_f16" : "block_" + s;
    const uint32_t push = sizeof(EnginePush);
    prepare_points = ComputePipeline(*ctx, vk::engineShader("prepare_points"), kBindings, push, {}, "prepare_points");
    prepare_motions = ComputePipeline(*ctx, vk::engineShader("prepare_motions"), kBindings, push, {}, "prepare_motions");
    init_rows = ComputePipeline(*ctx, vk::engineShader("init_rows_" + s), kBindings, push, {}, "init_rows");
    const std::vector<uint32_t> block_spec =
        coop ? std::vector<uint32_t>{4 * f.subgroup_size}
             : std::vector<uint32_t>{kTileM, kTileN, kTileK, kThreadM, kThreadN, (kTileM / kThreadM) * (kTileN / kThreadN)};
    block = ComputePipeline(*ctx, vk::engineShader(block_name), kBindings, push, block_spec, block_name.c_str());
    output = ComputePipeline(*ctx, vk::engineShader("output_" + s + sg), kBindings, push, {kOutputRowsPerGroup}, "output");
    reduce = ComputePipeline(*ctx, vk::engineShader("reduce_min" + sg), kBindings, push, {}, "reduce_min");
    cull_flags = ComputePipeline(*ctx, vk::engineShader("cull_flags"), kBindings, push, {}, "cull_flags");
    if (net.bound_input)
      cull_flags_bound = ComputePipeline(*ctx, vk::engineShader("cull_flags_bound"), kBindings, push, {}, "cull_flags_bound");
    cull_scan = ComputePipeline(*ctx, vk::engineShader("cull_scan"), kBindings, push, {}, "cull_scan");
    cull_scatter = ComputePipeline(*ctx, vk::engineShader("cull_scatter"), kBindings, push, {}, "cull_scatter");
    sets = vk::DescriptorSets(*ctx, block.setLayout(), 2, kBindings);
    sets_dirty = true;

    uploadWeights();
    // Every binding must point at a buffer before the first dispatch.
    ensureRequestBuffers(1, 1, 1, false);
    lost = false;
    spdlog::info("swept vulkan: {} ready ({} blocks x {} wide, {} weights resident)", name(), net.blocks, net.width,
                 mib(weights.size() + aux.size()));
  }

  void uploadWeights() {
    const std::vector<float> aux_host = packAux(net, aux_layout);
    const std::vector<uint8_t> w_host = packBlockMatrices(net, store_bytes == 2);
    const VkDeviceSize aux_bytes = aux_host.size() * sizeof(float);
    weights = Buffer(*ctx, w_host.size(), kStorage, MemoryUse::DeviceLocal, "network weights");
    aux = Buffer(*ctx, aux_bytes, kStorage, MemoryUse::DeviceLocal, "network small tensors");
    Buffer staging(*ctx, w_host.size() + aux_bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::Upload, "weight staging");
    std::memcpy(staging.mapped(), w_host.data(), w_host.size());
    std::memcpy(static_cast<uint8_t*>(staging.mapped()) + w_host.size(), aux_host.data(), aux_bytes);
    VkCommandBuffer cmd = ctx->begin();
    VkBufferCopy to_weights{0, 0, w_host.size()};
    VkBufferCopy to_aux{w_host.size(), 0, aux_bytes};
    vkCmdCopyBuffer(cmd, staging.handle(), weights.handle(), 1, &to_weights);
    vkCmdCopyBuffer(cmd, staging.handle(), aux.handle(), 1, &to_aux);
    ctx->submitAndWait();
  }

  // Grows `buffer` to at least `bytes`; the old one stays valid when allocation fails.
  void ensure(Buffer& buffer, VkDeviceSize bytes, VkBufferUsageFlags usage, MemoryUse use, const char* what) {
    bytes = std::max<VkDeviceSize>(bytes, 16);
    if (buffer && buffer.size() >= bytes) return;
    buffer = Buffer(*ctx, bytes, usage, use, what);
    sets_dirty = true;
  }

  // cull_floats / cull_uints: the packed bounds (0 without culling).
  void ensureRequestBuffers(size_t n_points, size_t n_motions, size_t chunk_rows, bool all, size_t cull_floats = 0,
                            size_t cull_uints = 0) {
    const size_t n = static_cast<size_t>(net.width), q = 2 * static_cast<size_t>(net.dof);
    const size_t layers = static_cast<size_t>(net.blocks) + 1;
    const size_t rows = (chunk_rows + kRowAlignment - 1) / kRowAlignment * kRowAlignment;
    for (Buffer& b : h) ensure(b, rows * n * store_bytes, kStorage, MemoryUse::DeviceLocal, "activations");
    ensure(points, n_points * 3 * 4, kStorage, MemoryUse::DeviceLocal, "points");
    ensure(motions, n_motions * q * 4, kStorage, MemoryUse::DeviceLocal, "motions");
    ensure(point_normalized, n_points * 16, kStorage, MemoryUse::DeviceLocal, "normalized points");
    ensure(point_part, n_points * n * 4, kStorage, MemoryUse::DeviceLocal, "point part of the input layer");
    ensure(motion_part, n_motions * layers * n * 4, kStorage, MemoryUse::DeviceLocal, "motion parts");
    ensure(dist, n_points * n_motions * 4, kStorage, MemoryUse::DeviceLocal, "distances");
    ensure(result, n_motions * 8, kStorage, MemoryUse::DeviceLocal, "per-motion minima");
    ensure(upload, (n_points * 3 + n_motions * q + cull_floats + cull_uints) * 4, VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
           MemoryUse::Upload, "input upload");
    ensure(readback, n_motions * 8 + (all ? n_points * n_motions * 4 : 0) + 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT,
           MemoryUse::Readback, "readback");
    if (cull_floats + cull_uints > 0) {
      const size_t pairs_total = n_points * n_motions;
      ensure(pairs, pairs_total * 4, kStorage, MemoryUse::DeviceLocal, "compacted pairs");
      ensure(scan, (pairs_total + pairs_total / kCullPairsPerGroup + 2) * 4, kStorage, MemoryUse::DeviceLocal, "cull flags");
      ensure(cull_data, cull_floats * 4, kStorage, MemoryUse::DeviceLocal, "motion bounds");
      ensure(cull_index, cull_uints * 4, kStorage, MemoryUse::DeviceLocal, "motion bound index");
    } else {
      for (Buffer* b : {&pairs, &scan, &cull_data, &cull_index}) ensure(*b, 16, kStorage, MemoryUse::DeviceLocal, "culling (unused)");
    }
    ensure(pair_bound, net.bound_input ? n_points * n_motions * 4 : 16, kStorage, MemoryUse::DeviceLocal,
           "bound per pair (network input)");
    if (!sets_dirty) return;
    // set 0: h_in = h[1], h_out = h[0];  set 1: h_in = h[0], h_out = h[1]  (ping-pong)
    for (uint32_t s = 0; s < 2; ++s) {
      sets.bind(s, kHIn, h[1 - s]);
      sets.bind(s, kHOut, h[s]);
      sets.bind(s, kWeights, weights);
      sets.bind(s, kAux, aux);
      sets.bind(s, kPointNormalized, point_normalized);
      sets.bind(s, kPointPart, point_part);
      sets.bind(s, kMotionPart, motion_part);
      sets.bind(s, kDist, dist);
      sets.bind(s, kResult, result);
      sets.bind(s, kPoints, points);
      sets.bind(s, kMotions, motions);
      sets.bind(s, kPairs, pairs);
      sets.bind(s, kCullData, cull_data);
      sets.bind(s, kCullIndex, cull_index);
      sets.bind(s, kScan, scan);
      sets.bind(s, kPairBound, pair_bound);
    }
    sets_dirty = false;
  }

  std::string name() const {
    return "vulkan " + toString(info.precision) + (coop ? " + cooperative matrix" : "") + " on " + info.device_name;
  }

  void validate(const PointCloud& cloud, const MotionBatch& batch) const {
    if (cloud.rows() == 0) throw std::invalid_argument("VkEngine::evaluate: expected at least one point, got an empty cloud");
    if (batch.rows() == 0) throw std::invalid_argument("VkEngine::evaluate: expected at least one motion, got none");
    if (batch.cols() != 2 * net.dof) {
      throw std::invalid_argument("VkEngine::evaluate: expected motion rows of 2 x dof = " + std::to_string(2 * net.dof) +
                                  " values (q0, q1), got " + std::to_string(batch.cols()));
    }
    for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
      if (!cloud.row(i).allFinite()) {
        throw std::invalid_argument("VkEngine::evaluate: expected finite point coordinates, point " + std::to_string(i) +
                                    " has NaN or infinity");
      }
    }
    for (Eigen::Index k = 0; k < batch.rows(); ++k) {
      if (!batch.row(k).allFinite()) {
        throw std::invalid_argument("VkEngine::evaluate: expected finite joint values, motion " + std::to_string(k) +
                                    " has NaN or infinity");
      }
    }
  }

  struct Plan {
    size_t chunk_points = 0, chunk_motions = 0;
    size_t max_rows = 0;  // rows of one chunk (compacted pairs when culling)
  };

  Plan plan(size_t n_points, size_t n_motions) const {
    const VkPhysicalDeviceLimits& lim = ctx->properties().limits;
    const size_t n = static_cast<size_t>(net.width);
    const size_t range = lim.maxStorageBufferRange;
    auto refuse = [&](const std::string& what) {
      throw BatchTooLarge("VkEngine::evaluate: " + std::to_string(n_points) + " points x " + std::to_string(n_motions) +
                          " motions refused on " + info.device_name + ": " + what);
    };
    const size_t distances = n_points * n_motions;
    if (options.max_distances && distances > options.max_distances) {
      refuse("expected at most max_distances = " + std::to_string(options.max_distances) + " points x motions");
    }
    if (distances * 4 > range) {
      refuse("the distances need " + mib(distances * 4) + ", above maxStorageBufferRange " + mib(range) +
             "; split the motions into smaller batches");
    }
    if (n_points * n * 4 > range) {
      refuse("the input layer's point part needs " + mib(n_points * n * 4) + ", above maxStorageBufferRange " + mib(range));
    }
    if (n_motions * (static_cast<size_t>(net.blocks) + 1) * n * 4 > range) {
      refuse("the motion parts need more than maxStorageBufferRange " + mib(range));
    }
    if (n_motions > lim.maxComputeWorkGroupCount[0]) {
      refuse("expected at most " + std::to_string(lim.maxComputeWorkGroupCount[0]) + " motions per call (one workgroup each)");
    }
    const size_t heap = ctx->deviceLocalHeapBytes();
    const size_t budget = options.max_activation_bytes ? options.max_activation_bytes
                                                       : std::min<size_t>(size_t{1} << 30, heap / 4);
    const size_t row_bytes = n * store_bytes;
    // Dispatches cover rows with one workgroup per 64 (block) or 16 (output) rows.
    size_t max_rows = std::min({budget / (2 * row_bytes), range / row_bytes,
                                static_cast<size_t>(lim.maxComputeWorkGroupCount[0]) * kOutputRowsPerGroup});
    // Whole 64-row tiles, so the padded activation rows stay within the budget and the range.
    if (max_rows >= kRowAlignment) max_rows = max_rows / kRowAlignment * kRowAlignment;
    if (max_rows == 0) {
      refuse("one activation row needs " + std::to_string(2 * row_bytes) + " bytes, above the activation budget of " +
             std::to_string(budget) + " bytes");
    }
    Plan p;
    p.max_rows = max_rows;
    p.chunk_points = std::min(n_points, max_rows);
    p.chunk_motions = std::max<size_t>(1, std::min(n_motions, max_rows / p.chunk_points));
    return p;
  }

  void dispatch(VkCommandBuffer cmd, const ComputePipeline& pipeline, uint32_t set, const EnginePush& push, uint32_t gx,
                uint32_t gy = 1) {
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.handle());
    VkDescriptorSet s = sets.set(set);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.layout(), 0, 1, &s, 0, nullptr);
    vkCmdPushConstants(cmd, pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
    vkCmdDispatch(cmd, gx, gy, 1);
  }

  // The network over push.rows rows (set up by the caller: compacted pairs or a chunk of points x
  // motions): the input layer, the blocks ping-ponging between the two activation sets, the output.
  void runNetwork(VkCommandBuffer cmd, EnginePush& push, uint32_t tile_m, uint32_t tile_n) {
    const uint32_t n = static_cast<uint32_t>(net.width);
    dispatch(cmd, init_rows, 0, push, groups(uint64_t{push.rows} * n, 256));
    vk::Context::barrier(cmd);
    for (int b = 0; b < net.blocks; ++b) {
      push.layer = static_cast<uint32_t>(b) + 1;
      push.weight_offset = static_cast<uint32_t>(b) * n * n;
      push.aux_a = aux_layout.blockPointCols(b, net.width);
      push.aux_b = aux_layout.blockScale(b, net.width);
      dispatch(cmd, block, b % 2 == 0 ? 1 : 0, push, (push.rows + tile_m - 1) / tile_m, (n + tile_n - 1) / tile_n);
      vk::Context::barrier(cmd);
    }
    push.aux_a = aux_layout.output;
    dispatch(cmd, output, net.blocks % 2 == 0 ? 1 : 0, push, (push.rows + kOutputRowsPerGroup - 1) / kOutputRowsPerGroup);
    vk::Context::barrier(cmd);
  }

  EvaluateResult evaluate(const PointCloud& cloud, const MotionBatch& batch, const EvaluateOptions& opt) {
    validate(cloud, batch);
    const std::lock_guard<std::mutex> lock(mutex);
    if (lost) {
      spdlog::warn("swept vulkan: recreating the device after it was lost");
      build();
    }
    const size_t n_points = static_cast<size_t>(cloud.rows()), n_motions = static_cast<size_t>(batch.rows());
    const Plan p = plan(n_points, n_motions);
    try {
      return run(cloud, batch, opt, p);
    } catch (const vk::DeviceLost& e) {
      lost = true;
      std::ostringstream os;
      os << e.what() << " on " << info.device_name << " while evaluating " << n_points << " points x " << n_motions
         << " motions (" << net.blocks << " blocks x " << net.width << "); the next call recreates the device";
      throw VulkanError(os.str());
    }
  }

  EvaluateResult run(const PointCloud& cloud, const MotionBatch& batch, const EvaluateOptions& opt, const Plan& p) {
    const uint32_t n_points = static_cast<uint32_t>(cloud.rows()), n_motions = static_cast<uint32_t>(batch.rows());
    const uint32_t n = static_cast<uint32_t>(net.width), q = static_cast<uint32_t>(2 * net.dof);
    // A bound-input network (issue 12) always computes the bound and runs over the compacted pairs:
    // those below the cap, or without culling (cap +infinity) those of every motion with a bound.
    const bool bound_input = net.bound_input.has_value();
    const bool culling = SweptBound::checkCulling(opt, n_motions, "VkEngine::evaluate", bound_input);
    const bool listed = culling || bound_input;
    const float cap = culling ? opt.cap : std::numeric_limits<float>::infinity();
    const float query_cap = culling ? cap : bound_input ? static_cast<float>(net.bound_input->clamp) : 0.0f;
    const auto t_start = std::chrono::steady_clock::now();
    CullPack pack;
    if (listed) {
      pack = packBounds(*opt.bounds, cloud, culling ? opt.cloud_index : nullptr);
      if (pack.data.empty()) pack.data.push_back(0.0f);
    }
    const uint64_t total_pairs = uint64_t{n_points} * n_motions;
    const uint64_t scan_groups = (total_pairs + kCullPairsPerGroup - 1) / kCullPairsPerGroup;
    if (listed && scan_groups > ctx->properties().limits.maxComputeWorkGroupCount[0])
      throw BatchTooLarge(std::string("VkEngine::evaluate: ") + (culling ? "culling" : "the bound input") + " handles at most " +
                          std::to_string(uint64_t{ctx->properties().limits.maxComputeWorkGroupCount[0]} * kCullPairsPerGroup) +
                          " (point, motion) pairs per call, got " + std::to_string(total_pairs));
    const uint64_t slice_chunks =
        listed ? cullSliceChunks(*opt.bounds, info.device_name.find("llvmpipe") != std::string::npos, info.device_name,
                                 culling ? "culling" : "the bound input (no culling)")
               : 0;
    ensureRequestBuffers(n_points, n_motions, p.chunk_points * p.chunk_motions, opt.all_distances, pack.data.size(),
                         pack.index.size());

    const size_t point_bytes = size_t{n_points} * 3 * 4, motion_bytes = size_t{n_motions} * q * 4;
    const size_t cull_data_bytes = pack.data.size() * 4, cull_index_bytes = pack.index.size() * 4;
    uint8_t* up = static_cast<uint8_t*>(upload.mapped());
    std::memcpy(up, cloud.data(), point_bytes);
    std::memcpy(up + point_bytes, batch.data(), motion_bytes);
    if (listed) {
      std::memcpy(up + point_bytes + motion_bytes, pack.data.data(), cull_data_bytes);
      std::memcpy(up + point_bytes + motion_bytes + cull_data_bytes, pack.index.data(), cull_index_bytes);
    }

    VkCommandBuffer cmd = ctx->begin();
    VkBufferCopy copy_points{0, 0, point_bytes}, copy_motions{point_bytes, 0, motion_bytes};
    vkCmdCopyBuffer(cmd, upload.handle(), points.handle(), 1, &copy_points);
    vkCmdCopyBuffer(cmd, upload.handle(), motions.handle(), 1, &copy_motions);
    if (listed) {
      VkBufferCopy copy_data{point_bytes + motion_bytes, 0, cull_data_bytes};
      VkBufferCopy copy_index{point_bytes + motion_bytes + cull_data_bytes, 0, cull_index_bytes};
      vkCmdCopyBuffer(cmd, upload.handle(), cull_data.handle(), 1, &copy_data);
      vkCmdCopyBuffer(cmd, upload.handle(), cull_index.handle(), 1, &copy_index);
    }
    if (options.poison_outputs) {
      for (Buffer* b : {&dist, &result, &h[0], &h[1], &point_part, &motion_part, &point_normalized, &pair_bound}) {
        vkCmdFillBuffer(cmd, b->handle(), 0, VK_WHOLE_SIZE, 0xffffffffu);  // NaN in fp32 and fp16
      }
    }
    if (culling) {
      // Culled pairs keep the cap as their distance; the network overwrites the kept ones.
      uint32_t cap_bits;
      std::memcpy(&cap_bits, &opt.cap, 4);
      vkCmdFillBuffer(cmd, dist.handle(), 0, total_pairs * 4, cap_bits);
    }
    vk::Context::barrier(cmd);

    EnginePush push;
    push.total_points = n_points;
    push.total_motions = n_motions;
    push.width = n;
    push.layers = static_cast<uint32_t>(net.blocks) + 1;
    push.dof = static_cast<uint32_t>(net.dof);
    push.point_inputs = static_cast<uint32_t>(net.pointInputs());
    push.aux_bound = aux_layout.bound;
    push.query_cap = query_cap;
    push.aux_a = aux_layout.input_point_cols;
    dispatch(cmd, prepare_points, 0, push, groups(uint64_t{n_points} * n, 256));
    push.aux_a = aux_layout.motion_cols;
    push.aux_b = aux_layout.biases;
    dispatch(cmd, prepare_motions, 0, push, groups(uint64_t{n_motions} * push.layers * n, 256));
    vk::Context::barrier(cmd);

    uint32_t kept = 0;
    double cull_seconds = 0;
    if (listed) {
      // Flags (and with a bound input the bound's value), offsets, compaction; then the host reads
      // the count to plan the network's chunks.
      push.cap = cap;
      push.scan_groups = static_cast<uint32_t>(scan_groups);
      uint64_t max_chunks = 1;
      for (const SweptBoundMotion& b : *opt.bounds) max_chunks = std::max<uint64_t>(max_chunks, b.chunks);
      for (uint64_t c0 = 0; c0 < max_chunks; c0 += slice_chunks) {
        push.cull_c0 = static_cast<uint32_t>(c0);
        push.cull_c1 = static_cast<uint32_t>(std::min(max_chunks, c0 + slice_chunks));
        dispatch(cmd, bound_input ? cull_flags_bound : cull_flags, 0, push, static_cast<uint32_t>(scan_groups));
        vk::Context::barrier(cmd);
      }
      dispatch(cmd, cull_scan, 0, push, 1);
      vk::Context::barrier(cmd);
      dispatch(cmd, cull_scatter, 0, push, static_cast<uint32_t>(scan_groups));
      vk::Context::barrier(cmd);
      VkBufferCopy copy_count{(total_pairs + scan_groups) * 4, 0, 4};
      vkCmdCopyBuffer(cmd, scan.handle(), readback.handle(), 1, &copy_count);
      ctx->submitAndWait();
      std::memcpy(&kept, readback.mapped(), 4);
      if (kept > total_pairs)
        throw VulkanError("VkEngine: the flag pass reported " + std::to_string(kept) + " kept pairs of " +
                          std::to_string(total_pairs) + " on " + info.device_name);
      cull_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
      cmd = ctx->begin();
      push.compact = 1;
      push.chunk_points = 1;
      push.point_offset = push.motion_offset = 0;
      const uint32_t tile_m = coop ? 64 : kTileM, tile_n = coop ? 64 : kTileN;
      for (uint32_t r0 = 0; r0 < kept; r0 += static_cast<uint32_t>(p.max_rows)) {
        push.rows = std::min<uint32_t>(static_cast<uint32_t>(p.max_rows), kept - r0);
        push.pair_offset = r0;
        runNetwork(cmd, push, tile_m, tile_n);
      }
      push.compact = 0;
    }

    for (uint32_t k0 = 0; !listed && k0 < n_motions; k0 += p.chunk_motions) {
      for (uint32_t p0 = 0; p0 < n_points; p0 += p.chunk_points) {
        const uint32_t chunk_points = std::min<uint32_t>(p.chunk_points, n_points - p0);
        const uint32_t chunk_motions = std::min<uint32_t>(p.chunk_motions, n_motions - k0);
        push.rows = chunk_points * chunk_motions;
        push.chunk_points = chunk_points;
        push.point_offset = p0;
        push.motion_offset = k0;
        const uint32_t tile_m = coop ? 64 : kTileM, tile_n = coop ? 64 : kTileN;
        runNetwork(cmd, push, tile_m, tile_n);
      }
    }
    dispatch(cmd, reduce, 0, push, n_motions);
    vk::Context::barrier(cmd);
    const VkDeviceSize result_bytes = VkDeviceSize{n_motions} * 8, dist_bytes = VkDeviceSize{n_points} * n_motions * 4;
    VkBufferCopy copy_result{0, 0, result_bytes};
    vkCmdCopyBuffer(cmd, result.handle(), readback.handle(), 1, &copy_result);
    if (opt.all_distances) {
      VkBufferCopy copy_dist{0, result_bytes, dist_bytes};
      vkCmdCopyBuffer(cmd, dist.handle(), readback.handle(), 1, &copy_dist);
    }
    ctx->submitAndWait();

    EvaluateResult out;
    out.motions.resize(n_motions);
    const uint8_t* mapped = static_cast<const uint8_t*>(readback.mapped());
    for (uint32_t k = 0; k < n_motions; ++k) {
      float d;
      uint32_t index;
      std::memcpy(&d, mapped + 8 * size_t{k}, 4);
      std::memcpy(&index, mapped + 8 * size_t{k} + 4, 4);
      if (index >= n_points) {
        throw VulkanError("VkEngine: motion " + std::to_string(k) + " got no minimum (every distance NaN, or the device " +
                          "did not write it) on " + info.device_name);
      }
      out.motions[k] = {d, static_cast<int32_t>(index)};
      if (culling && !(d < opt.cap)) out.motions[k] = {opt.cap, -1};
      if (bound_input && (*opt.bounds)[k].empty()) out.motions[k] = {-std::numeric_limits<float>::infinity(), -1};
    }
    out.network_pairs = listed ? kept : static_cast<int64_t>(total_pairs);
    out.cull_seconds = cull_seconds;
    if (opt.all_distances) {
      out.all.resize(size_t{n_points} * n_motions);
      std::memcpy(out.all.data(), mapped + result_bytes, dist_bytes);
    }
    return out;
  }

  // ---- evaluateGroups (issue 13: the service's request batching) ----
  //
  // Several requests' queries, each with its own cloud, motions, cap and options, answered bit for
  // bit as evaluate() answers each alone. Two ways, the first where it fits:
  // - runMerged: the groups side by side in the buffers and ONE network pass over a pair list that
  //   names only each group's own pairs (the compact rows culling already uses), one reduction:
  //   small requests fill the device together (a 1,000-point x 8-motion request is a few thousand
  //   rows; a GPU wants far more in flight), and two submissions for the batch instead of two per
  //   request. Its distance buffer spans (sum of points) x (sum of motions), so it is refused by
  //   the same device limits as evaluate() (max_distances, maxStorageBufferRange) for large ones.
  // - runGroups' own recording: every group recorded exactly as run() records it alone, one after
  //   another in the same command buffer, with its inputs at their own places in the upload buffer
  //   and its answers copied to their own places in the readback buffer: one (two with culling)
  //   submissions for the batch, the groups' network passes still one after another.
  // Culled groups need the host between their culling and their network (it sizes the network's
  // dispatches from the kept count, and in runMerged re-encodes the kept pairs, 4 bytes each), so
  // both run every culled group's flag, scan and scatter passes in submission 1 and the networks in
  // submission 2.
  struct GroupRun {
    size_t index = 0;
    Plan plan;
    bool culling = false;
    CullPack pack;
    uint64_t scan_groups = 0, slice_chunks = 0, max_chunks = 1;
    size_t upload_offset = 0, readback_offset = 0, pairs_offset = 0;
    uint32_t kept = 0;
  };
  Buffer group_pairs;  // the culled groups' compacted pairs between the two submissions

  std::vector<GroupOutcome> evaluateGroups(const std::vector<EvaluateGroup>& groups) {
    std::vector<GroupOutcome> out(groups.size());
    if (groups.empty()) return out;
    const std::lock_guard<std::mutex> lock(mutex);
    if (lost) {
      spdlog::warn("swept vulkan: recreating the device after it was lost");
      build();
    }
    // A network that takes the bound (issue 12) computes it in run()'s own passes, which the
    // batch paths below do not record: its groups run one after another through run(), each
    // exactly as alone (the batching then saves the queueing, not the submissions).
    if (net.bound_input) {
      for (size_t g = 0; g < groups.size(); ++g) {
        try {
          const EvaluateGroup& group = groups[g];
          if (!group.points || !group.motions) throw std::invalid_argument("VkEngine::evaluateGroups: group without a cloud or motions");
          validate(*group.points, *group.motions);
          const Plan p = plan(static_cast<size_t>(group.points->rows()), static_cast<size_t>(group.motions->rows()));
          out[g].result = run(*group.points, *group.motions, group.options, p);
        } catch (const vk::DeviceLost& e) {
          lost = true;
          throw VulkanError(std::string(e.what()) + " on " + info.device_name + " while evaluating a batch; the next call "
                            "recreates the device");
        } catch (...) {
          out[g].error = std::current_exception();
        }
      }
      return out;
    }
    // The checks evaluate() and run() make before recording anything, group by group: a group
    // that fails one gets its own error and is left out.
    std::vector<GroupRun> runs;
    for (size_t g = 0; g < groups.size(); ++g) {
      const EvaluateGroup& group = groups[g];
      try {
        if (!group.points || !group.motions) throw std::invalid_argument("VkEngine::evaluateGroups: group without a cloud or motions");
        validate(*group.points, *group.motions);
        const size_t n_points = static_cast<size_t>(group.points->rows()), n_motions = static_cast<size_t>(group.motions->rows());
        GroupRun r;
        r.index = g;
        r.plan = plan(n_points, n_motions);
        r.culling = SweptBound::checkCulling(group.options, static_cast<int64_t>(n_motions), "VkEngine::evaluate");
        if (r.culling) {
          r.pack = packBounds(*group.options.bounds, *group.points, group.options.cloud_index);
          if (r.pack.data.empty()) r.pack.data.push_back(0.0f);
          const uint64_t total_pairs = uint64_t{n_points} * n_motions;
          r.scan_groups = (total_pairs + kCullPairsPerGroup - 1) / kCullPairsPerGroup;
          if (r.scan_groups > ctx->properties().limits.maxComputeWorkGroupCount[0])
            throw BatchTooLarge("VkEngine::evaluate: culling handles at most " +
                                std::to_string(uint64_t{ctx->properties().limits.maxComputeWorkGroupCount[0]} *
                                               kCullPairsPerGroup) +
                                " (point, motion) pairs per call, got " + std::to_string(total_pairs));
          r.slice_chunks = cullSliceChunks(*group.options.bounds, info.device_name.find("llvmpipe") != std::string::npos,
                                           info.device_name);
          for (const SweptBoundMotion& b : *group.options.bounds) r.max_chunks = std::max<uint64_t>(r.max_chunks, b.chunks);
        }
        runs.push_back(std::move(r));
      } catch (...) {
        out[g].error = std::current_exception();
      }
    }
    if (runs.empty()) return out;
    try {
      runGroups(groups, runs, out);
    } catch (const vk::DeviceLost& e) {
      lost = true;
      throw VulkanError(std::string(e.what()) + " on " + info.device_name + " while evaluating a batch of " +
                        std::to_string(runs.size()) + " groups; the next call recreates the device");
    }
    return out;
  }

  // The batch as ONE network pass: the groups' clouds and motions side by side in the point and
  // motion buffers (group g's at offsets point_base, motion_base), and one compacted pair list
  // naming only each group's own (motion, point) pairs, encoded as the compact rows always are
  // (motion * N + point, N = every group's points together). The shaders need no change: each pair
  // is computed by the same per-row arithmetic as alone (a row's result does not depend on the rows
  // beside it in a tile), so the answers are bit for bit those of evaluate(). Each group's rows of
  // the distance buffer are filled with its cap (+inf without culling) beforehand, so the one
  // reduction over N per motion finds the group's own minimum. Culled groups: submission 1 runs
  // their flag, scan and scatter passes one after another (as alone) and reads back their kept
  // pairs, which the host re-encodes into the batch's list (4 bytes a pair) before submission 2.
  // Returns false, doing nothing, when the side-by-side sizes exceed a device limit (the distances
  // grow with (sum of points) x (sum of motions)): runGroups then runs the groups one after another.
  bool runMerged(const std::vector<EvaluateGroup>& batch, std::vector<GroupRun>& runs, std::vector<GroupOutcome>& out) {
    const uint32_t n = static_cast<uint32_t>(net.width), q = static_cast<uint32_t>(2 * net.dof);
    uint64_t n_all = 0, k_all = 0, unculled_pairs = 0, culled_pairs = 0;
    bool any_culling = false, any_all = false;
    std::vector<uint64_t> point_base(runs.size()), motion_base(runs.size());
    for (size_t i = 0; i < runs.size(); ++i) {
      const EvaluateGroup& g = batch[runs[i].index];
      point_base[i] = n_all;
      motion_base[i] = k_all;
      n_all += static_cast<uint64_t>(g.points->rows());
      k_all += static_cast<uint64_t>(g.motions->rows());
      const uint64_t pairs_g = uint64_t(g.points->rows()) * uint64_t(g.motions->rows());
      (runs[i].culling ? culled_pairs : unculled_pairs) += pairs_g;
      any_culling |= runs[i].culling;
      any_all |= g.options.all_distances;
    }
    Plan p;
    try {
      p = plan(n_all, k_all);
    } catch (const BatchTooLarge&) {
      return false;
    }
    const uint64_t max_list = unculled_pairs + culled_pairs;
    if (max_list * 4 > ctx->properties().limits.maxStorageBufferRange) return false;

    // Buffers: the culling of the largest culled group, then the batch side by side.
    for (const GroupRun& r : runs) {
      if (!r.culling) continue;
      const EvaluateGroup& g = batch[r.index];
      ensureRequestBuffers(g.points->rows(), g.motions->rows(), 1, false, r.pack.data.size(), r.pack.index.size());
    }
    const size_t chunk_rows = std::min<uint64_t>(p.max_rows, std::max<uint64_t>(max_list, 1));
    ensureRequestBuffers(n_all, k_all, chunk_rows, false);
    ensure(pairs, max_list * 4, kStorage, MemoryUse::DeviceLocal, "compacted pairs");
    // Upload: points, motions, the culled groups' bounds, the pair list. Readback: the kept counts
    // and pairs of culled groups, the minima, every distance asked for.
    size_t up_bytes = (n_all * 3 + k_all * q) * 4;
    std::vector<size_t> bound_at(runs.size(), 0), kept_at(runs.size(), 0), all_at(runs.size(), 0);
    size_t rb_bytes = 4 * runs.size();
    for (size_t i = 0; i < runs.size(); ++i) {
      const GroupRun& r = runs[i];
      if (!r.culling) continue;
      bound_at[i] = up_bytes;
      up_bytes += (r.pack.data.size() + r.pack.index.size()) * 4;
      kept_at[i] = rb_bytes;
      rb_bytes += size_t(batch[r.index].points->rows()) * size_t(batch[r.index].motions->rows()) * 4;
    }
    const size_t list_at = up_bytes;
    up_bytes += max_list * 4;
    rb_bytes = (rb_bytes + 7) / 8 * 8;
    const size_t result_at = rb_bytes;
    rb_bytes += k_all * 8;
    for (size_t i = 0; i < runs.size(); ++i) {
      const EvaluateGroup& g = batch[runs[i].index];
      if (!g.options.all_distances) continue;
      all_at[i] = rb_bytes;
      rb_bytes += size_t(g.points->rows()) * size_t(g.motions->rows()) * 4;
    }
    ensure(upload, up_bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::Upload, "input upload");
    ensure(readback, rb_bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::Readback, "readback");
    ensureRequestBuffers(1, 1, 1, false);  // rebinds the descriptor sets if any buffer grew

    uint8_t* up = static_cast<uint8_t*>(upload.mapped());
    for (size_t i = 0; i < runs.size(); ++i) {
      const GroupRun& r = runs[i];
      const EvaluateGroup& g = batch[r.index];
      std::memcpy(up + point_base[i] * 12, g.points->data(), size_t(g.points->rows()) * 12);
      std::memcpy(up + n_all * 12 + motion_base[i] * q * 4, g.motions->data(), size_t(g.motions->rows()) * q * 4);
      if (r.culling) {
        std::memcpy(up + bound_at[i], r.pack.data.data(), r.pack.data.size() * 4);
        std::memcpy(up + bound_at[i] + r.pack.data.size() * 4, r.pack.index.data(), r.pack.index.size() * 4);
      }
    }
    const auto t_start = std::chrono::steady_clock::now();
    double cull_seconds = 0;
    if (any_culling) {  // submission 1: each culled group's passes, alone in the buffers' first places
      VkCommandBuffer cmd = ctx->begin();
      for (size_t i = 0; i < runs.size(); ++i) {
        const GroupRun& r = runs[i];
        if (!r.culling) continue;
        const EvaluateGroup& g = batch[r.index];
        const size_t point_bytes = size_t(g.points->rows()) * 12, motion_bytes = size_t(g.motions->rows()) * q * 4;
        const size_t data_bytes = r.pack.data.size() * 4, index_bytes = r.pack.index.size() * 4;
        VkBufferCopy copy_points{point_base[i] * 12, 0, point_bytes};
        VkBufferCopy copy_motions{n_all * 12 + motion_base[i] * q * 4, 0, motion_bytes};
        VkBufferCopy copy_data{bound_at[i], 0, data_bytes}, copy_index{bound_at[i] + data_bytes, 0, index_bytes};
        vkCmdCopyBuffer(cmd, upload.handle(), points.handle(), 1, &copy_points);
        vkCmdCopyBuffer(cmd, upload.handle(), motions.handle(), 1, &copy_motions);
        vkCmdCopyBuffer(cmd, upload.handle(), cull_data.handle(), 1, &copy_data);
        vkCmdCopyBuffer(cmd, upload.handle(), cull_index.handle(), 1, &copy_index);
        vk::Context::barrier(cmd);
        EnginePush push;
        push.total_points = static_cast<uint32_t>(g.points->rows());
        push.total_motions = static_cast<uint32_t>(g.motions->rows());
        push.width = n;
        push.layers = static_cast<uint32_t>(net.blocks) + 1;
        push.dof = static_cast<uint32_t>(net.dof);
        push.cap = g.options.cap;
        push.scan_groups = static_cast<uint32_t>(r.scan_groups);
        for (uint64_t c0 = 0; c0 < r.max_chunks; c0 += r.slice_chunks) {
          push.cull_c0 = static_cast<uint32_t>(c0);
          push.cull_c1 = static_cast<uint32_t>(std::min(r.max_chunks, c0 + r.slice_chunks));
          dispatch(cmd, cull_flags, 0, push, static_cast<uint32_t>(r.scan_groups));
          vk::Context::barrier(cmd);
        }
        dispatch(cmd, cull_scan, 0, push, 1);
        vk::Context::barrier(cmd);
        dispatch(cmd, cull_scatter, 0, push, static_cast<uint32_t>(r.scan_groups));
        vk::Context::barrier(cmd);
        const uint64_t total_pairs = uint64_t{push.total_points} * push.total_motions;
        VkBufferCopy copy_count{(total_pairs + r.scan_groups) * 4, 4 * i, 4};
        vkCmdCopyBuffer(cmd, scan.handle(), readback.handle(), 1, &copy_count);
        VkBufferCopy copy_pairs{0, kept_at[i], total_pairs * 4};
        vkCmdCopyBuffer(cmd, pairs.handle(), readback.handle(), 1, &copy_pairs);
        vk::Context::barrier(cmd);  // the next group's copies overwrite what these passes read
      }
      ctx->submitAndWait();
      cull_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    }
    // The batch's pair list, each group's pairs in its own motion-major order.
    const uint8_t* rb = static_cast<const uint8_t*>(readback.mapped());
    uint32_t* list = reinterpret_cast<uint32_t*>(up + list_at);
    uint64_t listed = 0;
    std::vector<bool> live(runs.size(), true);
    for (size_t i = 0; i < runs.size(); ++i) {
      GroupRun& r = runs[i];
      const EvaluateGroup& g = batch[r.index];
      const uint64_t n_g = uint64_t(g.points->rows()), k_g = uint64_t(g.motions->rows());
      if (r.culling) {
        std::memcpy(&r.kept, rb + 4 * i, 4);
        if (r.kept > n_g * k_g) {
          out[r.index].error = std::make_exception_ptr(
              VulkanError("VkEngine: the culling pass reported " + std::to_string(r.kept) + " kept pairs of " +
                          std::to_string(n_g * k_g) + " on " + info.device_name));
          live[i] = false;
          continue;
        }
        const uint32_t* kept = reinterpret_cast<const uint32_t*>(rb + kept_at[i]);
        for (uint32_t j = 0; j < r.kept; ++j) {
          const uint64_t motion = kept[j] / n_g, point = kept[j] % n_g;
          list[listed++] = static_cast<uint32_t>((motion_base[i] + motion) * n_all + point_base[i] + point);
        }
      } else {
        for (uint64_t motion = 0; motion < k_g; ++motion)
          for (uint64_t point = 0; point < n_g; ++point)
            list[listed++] = static_cast<uint32_t>((motion_base[i] + motion) * n_all + point_base[i] + point);
      }
    }

    // Submission 2: the batch's network over its pair list, and the minima.
    VkCommandBuffer cmd = ctx->begin();
    VkBufferCopy copy_points{0, 0, n_all * 12}, copy_motions{n_all * 12, 0, k_all * q * 4};
    vkCmdCopyBuffer(cmd, upload.handle(), points.handle(), 1, &copy_points);
    vkCmdCopyBuffer(cmd, upload.handle(), motions.handle(), 1, &copy_motions);
    if (listed > 0) {
      VkBufferCopy copy_list{list_at, 0, listed * 4};
      vkCmdCopyBuffer(cmd, upload.handle(), pairs.handle(), 1, &copy_list);
    }
    if (options.poison_outputs) {
      for (Buffer* b : {&dist, &result, &h[0], &h[1], &point_part, &motion_part, &point_normalized}) {
        vkCmdFillBuffer(cmd, b->handle(), 0, VK_WHOLE_SIZE, 0xffffffffu);
      }
    }
    for (size_t i = 0; i < runs.size(); ++i) {  // a group's motions' rows: its cap (culled) or +inf
      const EvaluateGroup& g = batch[runs[i].index];
      const float fill = runs[i].culling ? g.options.cap : std::numeric_limits<float>::infinity();
      uint32_t bits;
      std::memcpy(&bits, &fill, 4);
      vkCmdFillBuffer(cmd, dist.handle(), motion_base[i] * n_all * 4, uint64_t(g.motions->rows()) * n_all * 4, bits);
    }
    vk::Context::barrier(cmd);
    EnginePush push;
    push.total_points = static_cast<uint32_t>(n_all);
    push.total_motions = static_cast<uint32_t>(k_all);
    push.width = n;
    push.layers = static_cast<uint32_t>(net.blocks) + 1;
    push.dof = static_cast<uint32_t>(net.dof);
    push.aux_a = aux_layout.input_point_cols;
    dispatch(cmd, prepare_points, 0, push, groups(n_all * n, 256));
    push.aux_a = aux_layout.motion_cols;
    push.aux_b = aux_layout.biases;
    dispatch(cmd, prepare_motions, 0, push, groups(k_all * push.layers * n, 256));
    vk::Context::barrier(cmd);
    push.compact = 1;
    push.chunk_points = 1;
    push.point_offset = push.motion_offset = 0;
    const uint32_t tile_m = coop ? 64 : kTileM, tile_n = coop ? 64 : kTileN;
    for (uint64_t r0 = 0; r0 < listed; r0 += p.max_rows) {
      push.rows = static_cast<uint32_t>(std::min<uint64_t>(p.max_rows, listed - r0));
      push.pair_offset = static_cast<uint32_t>(r0);
      runNetwork(cmd, push, tile_m, tile_n);
    }
    push.compact = 0;
    dispatch(cmd, reduce, 0, push, static_cast<uint32_t>(k_all));
    vk::Context::barrier(cmd);
    VkBufferCopy copy_result{0, result_at, k_all * 8};
    vkCmdCopyBuffer(cmd, result.handle(), readback.handle(), 1, &copy_result);
    for (size_t i = 0; i < runs.size(); ++i) {  // every distance of a group that asked, row by row
      const EvaluateGroup& g = batch[runs[i].index];
      if (!g.options.all_distances) continue;
      const uint64_t n_g = uint64_t(g.points->rows());
      std::vector<VkBufferCopy> rows(static_cast<size_t>(g.motions->rows()));
      for (size_t k = 0; k < rows.size(); ++k)
        rows[k] = {((motion_base[i] + k) * n_all + point_base[i]) * 4, all_at[i] + k * n_g * 4, n_g * 4};
      vkCmdCopyBuffer(cmd, dist.handle(), readback.handle(), static_cast<uint32_t>(rows.size()), rows.data());
    }
    ctx->submitAndWait();

    for (size_t i = 0; i < runs.size(); ++i) {
      if (!live[i]) continue;
      const GroupRun& r = runs[i];
      const EvaluateGroup& g = batch[r.index];
      const uint32_t n_g = static_cast<uint32_t>(g.points->rows()), k_g = static_cast<uint32_t>(g.motions->rows());
      EvaluateResult res;
      res.motions.resize(k_g);
      bool ok = true;
      for (uint32_t k = 0; k < k_g; ++k) {
        float d;
        uint32_t index;
        std::memcpy(&d, rb + result_at + 8 * (motion_base[i] + k), 4);
        std::memcpy(&index, rb + result_at + 8 * (motion_base[i] + k) + 4, 4);
        if (r.culling && !(d < g.options.cap)) {  // as alone: at the cap, "every point culled"
          res.motions[k] = {g.options.cap, -1};
          continue;
        }
        if (index < point_base[i] || index >= point_base[i] + n_g) {
          out[r.index].error = std::make_exception_ptr(
              VulkanError("VkEngine: motion " + std::to_string(k) + " got no minimum (every distance NaN, or the device " +
                          "did not write it) on " + info.device_name));
          ok = false;
          break;
        }
        res.motions[k] = {d, static_cast<int32_t>(index - point_base[i])};
      }
      if (!ok) continue;
      res.network_pairs = r.culling ? r.kept : static_cast<int64_t>(uint64_t{n_g} * k_g);
      res.cull_seconds = r.culling ? cull_seconds : 0;
      if (g.options.all_distances) {
        res.all.resize(size_t{n_g} * k_g);
        std::memcpy(res.all.data(), rb + all_at[i], res.all.size() * 4);
      }
      out[r.index].result = std::move(res);
    }
    return true;
  }

  void runGroups(const std::vector<EvaluateGroup>& batch, std::vector<GroupRun>& runs, std::vector<GroupOutcome>& out) {
    const bool one_pass = options.groups == VkEngineOptions::Groups::OnePass ||
                          (options.groups == VkEngineOptions::Groups::Auto && info.device_type != "CPU");
    if (one_pass && runMerged(batch, runs, out)) return;
    const uint32_t n = static_cast<uint32_t>(net.width), q = static_cast<uint32_t>(2 * net.dof);
    const auto t_start = std::chrono::steady_clock::now();
    // Buffers for the largest group (they only grow), then the upload, readback and pair space of all.
    size_t upload_bytes = 0, readback_bytes = 4 * runs.size(), pairs_bytes = 0;
    bool any_culling = false;
    for (GroupRun& r : runs) {
      const EvaluateGroup& g = batch[r.index];
      const size_t n_points = static_cast<size_t>(g.points->rows()), n_motions = static_cast<size_t>(g.motions->rows());
      size_t chunk_rows = r.plan.chunk_points * r.plan.chunk_motions;
      if (r.culling) chunk_rows = std::max(chunk_rows, std::min(r.plan.max_rows, n_points * n_motions));
      ensureRequestBuffers(n_points, n_motions, chunk_rows, g.options.all_distances, r.pack.data.size(), r.pack.index.size());
      r.upload_offset = upload_bytes;
      upload_bytes += (n_points * 3 + n_motions * q + r.pack.data.size() + r.pack.index.size()) * 4;
      readback_bytes = (readback_bytes + 7) / 8 * 8;
      r.readback_offset = readback_bytes;
      readback_bytes += n_motions * 8 + (g.options.all_distances ? n_points * n_motions * 4 : 0);
      if (r.culling) {
        r.pairs_offset = pairs_bytes;
        pairs_bytes += n_points * n_motions * 4;
        any_culling = true;
      }
    }
    ensure(upload, upload_bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::Upload, "input upload");
    ensure(readback, readback_bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::Readback, "readback");
    if (any_culling) {
      ensure(group_pairs, pairs_bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT,
             MemoryUse::DeviceLocal, "batched compacted pairs");
    }
    ensureRequestBuffers(1, 1, 1, false);  // rebinds the descriptor sets if any buffer grew

    uint8_t* up = static_cast<uint8_t*>(upload.mapped());
    for (const GroupRun& r : runs) {
      const EvaluateGroup& g = batch[r.index];
      const size_t point_bytes = size_t(g.points->rows()) * 3 * 4, motion_bytes = size_t(g.motions->rows()) * q * 4;
      uint8_t* at = up + r.upload_offset;
      std::memcpy(at, g.points->data(), point_bytes);
      std::memcpy(at + point_bytes, g.motions->data(), motion_bytes);
      if (r.culling) {
        std::memcpy(at + point_bytes + motion_bytes, r.pack.data.data(), r.pack.data.size() * 4);
        std::memcpy(at + point_bytes + motion_bytes + r.pack.data.size() * 4, r.pack.index.data(), r.pack.index.size() * 4);
      }
    }
    const auto basePush = [&](const EvaluateGroup& g) {
      EnginePush push;
      push.total_points = static_cast<uint32_t>(g.points->rows());
      push.total_motions = static_cast<uint32_t>(g.motions->rows());
      push.width = n;
      push.layers = static_cast<uint32_t>(net.blocks) + 1;
      push.dof = static_cast<uint32_t>(net.dof);
      return push;
    };
    // The group's points and motions (and bounds) from its place in the upload buffer.
    const auto copyInputs = [&](VkCommandBuffer cmd, const GroupRun& r, bool bounds) {
      const EvaluateGroup& g = batch[r.index];
      const size_t point_bytes = size_t(g.points->rows()) * 3 * 4, motion_bytes = size_t(g.motions->rows()) * q * 4;
      VkBufferCopy copy_points{r.upload_offset, 0, point_bytes}, copy_motions{r.upload_offset + point_bytes, 0, motion_bytes};
      vkCmdCopyBuffer(cmd, upload.handle(), points.handle(), 1, &copy_points);
      vkCmdCopyBuffer(cmd, upload.handle(), motions.handle(), 1, &copy_motions);
      if (bounds) {
        const size_t data_bytes = r.pack.data.size() * 4, index_bytes = r.pack.index.size() * 4;
        VkBufferCopy copy_data{r.upload_offset + point_bytes + motion_bytes, 0, data_bytes};
        VkBufferCopy copy_index{r.upload_offset + point_bytes + motion_bytes + data_bytes, 0, index_bytes};
        vkCmdCopyBuffer(cmd, upload.handle(), cull_data.handle(), 1, &copy_data);
        vkCmdCopyBuffer(cmd, upload.handle(), cull_index.handle(), 1, &copy_index);
      }
    };

    double cull_seconds = 0;
    if (any_culling) {  // submission 1: flags, offsets, compaction of every culled group
      VkCommandBuffer cmd = ctx->begin();
      for (size_t i = 0; i < runs.size(); ++i) {
        const GroupRun& r = runs[i];
        if (!r.culling) continue;
        const EvaluateGroup& g = batch[r.index];
        copyInputs(cmd, r, true);
        vk::Context::barrier(cmd);
        EnginePush push = basePush(g);
        push.cap = g.options.cap;
        push.scan_groups = static_cast<uint32_t>(r.scan_groups);
        for (uint64_t c0 = 0; c0 < r.max_chunks; c0 += r.slice_chunks) {
          push.cull_c0 = static_cast<uint32_t>(c0);
          push.cull_c1 = static_cast<uint32_t>(std::min(r.max_chunks, c0 + r.slice_chunks));
          dispatch(cmd, cull_flags, 0, push, static_cast<uint32_t>(r.scan_groups));
          vk::Context::barrier(cmd);
        }
        dispatch(cmd, cull_scan, 0, push, 1);
        vk::Context::barrier(cmd);
        dispatch(cmd, cull_scatter, 0, push, static_cast<uint32_t>(r.scan_groups));
        vk::Context::barrier(cmd);
        const uint64_t total_pairs = uint64_t{push.total_points} * push.total_motions;
        VkBufferCopy copy_count{(total_pairs + r.scan_groups) * 4, 4 * i, 4};
        vkCmdCopyBuffer(cmd, scan.handle(), readback.handle(), 1, &copy_count);
        VkBufferCopy copy_pairs{0, r.pairs_offset, total_pairs * 4};
        vkCmdCopyBuffer(cmd, pairs.handle(), group_pairs.handle(), 1, &copy_pairs);
        vk::Context::barrier(cmd);  // the next group's copies overwrite what these passes read
      }
      ctx->submitAndWait();
      const uint8_t* mapped = static_cast<const uint8_t*>(readback.mapped());
      for (size_t i = 0; i < runs.size(); ++i) {
        if (runs[i].culling) std::memcpy(&runs[i].kept, mapped + 4 * i, 4);
      }
      cull_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    }

    // Submission 2: every group's network and reduction, as run() records them.
    std::vector<bool> recorded(runs.size(), false);
    VkCommandBuffer cmd = ctx->begin();
    for (size_t i = 0; i < runs.size(); ++i) {
      GroupRun& r = runs[i];
      const EvaluateGroup& g = batch[r.index];
      const uint32_t n_points = static_cast<uint32_t>(g.points->rows()), n_motions = static_cast<uint32_t>(g.motions->rows());
      const uint64_t total_pairs = uint64_t{n_points} * n_motions;
      if (r.culling && r.kept > total_pairs) {
        out[r.index].error = std::make_exception_ptr(
            VulkanError("VkEngine: the culling pass reported " + std::to_string(r.kept) + " kept pairs of " +
                        std::to_string(total_pairs) + " on " + info.device_name));
        continue;
      }
      recorded[i] = true;
      copyInputs(cmd, r, false);
      if (options.poison_outputs) {
        for (Buffer* b : {&dist, &result, &h[0], &h[1], &point_part, &motion_part, &point_normalized}) {
          vkCmdFillBuffer(cmd, b->handle(), 0, VK_WHOLE_SIZE, 0xffffffffu);
        }
      }
      if (r.culling) {
        uint32_t cap_bits;
        std::memcpy(&cap_bits, &g.options.cap, 4);
        vkCmdFillBuffer(cmd, dist.handle(), 0, total_pairs * 4, cap_bits);
        if (r.kept > 0) {
          VkBufferCopy copy_pairs{r.pairs_offset, 0, VkDeviceSize{r.kept} * 4};
          vkCmdCopyBuffer(cmd, group_pairs.handle(), pairs.handle(), 1, &copy_pairs);
        }
      }
      vk::Context::barrier(cmd);
      EnginePush push = basePush(g);
      push.aux_a = aux_layout.input_point_cols;
      dispatch(cmd, prepare_points, 0, push, groups(uint64_t{n_points} * n, 256));
      push.aux_a = aux_layout.motion_cols;
      push.aux_b = aux_layout.biases;
      dispatch(cmd, prepare_motions, 0, push, groups(uint64_t{n_motions} * push.layers * n, 256));
      vk::Context::barrier(cmd);
      const uint32_t tile_m = coop ? 64 : kTileM, tile_n = coop ? 64 : kTileN;
      if (r.culling) {
        push.cap = g.options.cap;
        push.scan_groups = static_cast<uint32_t>(r.scan_groups);
        push.compact = 1;
        push.chunk_points = 1;
        push.point_offset = push.motion_offset = 0;
        for (uint32_t r0 = 0; r0 < r.kept; r0 += static_cast<uint32_t>(r.plan.max_rows)) {
          push.rows = std::min<uint32_t>(static_cast<uint32_t>(r.plan.max_rows), r.kept - r0);
          push.pair_offset = r0;
          runNetwork(cmd, push, tile_m, tile_n);
        }
        push.compact = 0;
      } else {
        for (uint32_t k0 = 0; k0 < n_motions; k0 += r.plan.chunk_motions) {
          for (uint32_t p0 = 0; p0 < n_points; p0 += r.plan.chunk_points) {
            const uint32_t chunk_points = std::min<uint32_t>(r.plan.chunk_points, n_points - p0);
            const uint32_t chunk_motions = std::min<uint32_t>(r.plan.chunk_motions, n_motions - k0);
            push.rows = chunk_points * chunk_motions;
            push.chunk_points = chunk_points;
            push.point_offset = p0;
            push.motion_offset = k0;
            runNetwork(cmd, push, tile_m, tile_n);
          }
        }
      }
      dispatch(cmd, reduce, 0, push, n_motions);
      vk::Context::barrier(cmd);
      const VkDeviceSize result_bytes = VkDeviceSize{n_motions} * 8;
      VkBufferCopy copy_result{0, r.readback_offset, result_bytes};
      vkCmdCopyBuffer(cmd, result.handle(), readback.handle(), 1, &copy_result);
      if (g.options.all_distances) {
        VkBufferCopy copy_dist{0, r.readback_offset + result_bytes, total_pairs * 4};
        vkCmdCopyBuffer(cmd, dist.handle(), readback.handle(), 1, &copy_dist);
      }
      vk::Context::barrier(cmd);  // the next group overwrites dist and result
    }
    ctx->submitAndWait();

    const uint8_t* mapped = static_cast<const uint8_t*>(readback.mapped());
    for (size_t i = 0; i < runs.size(); ++i) {
      if (!recorded[i]) continue;
      const GroupRun& r = runs[i];
      const EvaluateGroup& g = batch[r.index];
      const uint32_t n_points = static_cast<uint32_t>(g.points->rows()), n_motions = static_cast<uint32_t>(g.motions->rows());
      EvaluateResult res;
      res.motions.resize(n_motions);
      const uint8_t* at = mapped + r.readback_offset;
      bool ok = true;
      for (uint32_t k = 0; k < n_motions && ok; ++k) {
        float d;
        uint32_t index;
        std::memcpy(&d, at + 8 * size_t{k}, 4);
        std::memcpy(&index, at + 8 * size_t{k} + 4, 4);
        if (index >= n_points) {
          out[r.index].error = std::make_exception_ptr(
              VulkanError("VkEngine: motion " + std::to_string(k) + " got no minimum (every distance NaN, or the device " +
                          "did not write it) on " + info.device_name));
          ok = false;
          break;
        }
        res.motions[k] = {d, static_cast<int32_t>(index)};
        if (r.culling && !(d < g.options.cap)) res.motions[k] = {g.options.cap, -1};
      }
      if (!ok) continue;
      res.network_pairs = r.culling ? r.kept : static_cast<int64_t>(uint64_t{n_points} * n_motions);
      res.cull_seconds = r.culling ? cull_seconds : 0;
      if (g.options.all_distances) {
        res.all.resize(size_t{n_points} * n_motions);
        std::memcpy(res.all.data(), at + size_t{n_motions} * 8, res.all.size() * 4);
      }
      out[r.index].result = std::move(res);
    }
  }
};

VkEngine::VkEngine(Network net, VkEngineOptions options)
    : impl_(std::make_unique<Impl>(std::move(net), std::move(options))) {}
VkEngine::~VkEngine() = default;

EvaluateResult VkEngine::evaluate(const PointCloud& points, const MotionBatch& motions, const EvaluateOptions& options) {
  return impl_->evaluate(points, motions, options);
}

std::vector<GroupOutcome> VkEngine::evaluateGroups(const std::vector<EvaluateGroup>& groups) {
  return impl_->evaluateGroups(groups);
}

std::string VkEngine::name() const { return impl_->name(); }
const VkEngineInfo& VkEngine::info() const { return impl_->info; }
const Network& VkEngine::network() const { return impl_->net; }
std::vector<std::string> VkEngine::listDevices() { return vk::Context::listDevices(); }

}  // namespace swept
