// VkEngine against the double-precision oracle evaluateReference, and against CpuEvaluator (fp32,
// the reference backend) with the same tolerances, on random networks (Network::random) of
// several architectures, in every precision variant and fallback.
//
// Allowed error, per precision (the characterization table below enforces it):
//   fp32:          |d - ref| <= 1e-4 * max(|ref|, rms of the batch's ref)   (relative; the rms
//                  floor keeps a distance that happens to be near 0 from demanding absolute 0)
//   fp16 variants: |d - ref| <= 0.5 mm  (outputs are in mm inside the network)
// Per motion: the minimum agrees within the same tolerance, and the argmin either equals the
// reference's or is a point whose reference distance ties the reference minimum within twice the
// tolerance (two near-equal distances may swap under rounding). Against the engine's own
// distances the minimum and lowest-index argmin must match exactly.
// Output buffers are poisoned (NaN / 0xffffffff) before every run: an unwritten element fails.
// Batches are small because lavapipe runs about 5 GFLOP/s.
#include <cmath>
#include <ostream>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "swept/cpu_evaluator.hpp"
#include "swept/network.hpp"
#include "swept/random_inputs.hpp"
#include "swept/vk_engine.hpp"

namespace swept {
namespace {

constexpr int kDof = 6;  // the KR6 arm of assets/robots

// Points in the box world's volume (swept/random_inputs.hpp), joints in +-3 rad (about the KR6's).
MotionBatch randomMotions(int k, uint64_t seed) { return swept::randomMotions(k, kDof, seed); }

std::vector<double> reference(const Network& net, const PointCloud& p, const MotionBatch& m) {
  std::vector<double> ref(static_cast<size_t>(p.rows() * m.rows()));
  for (Eigen::Index k = 0; k < m.rows(); ++k) {
    const Eigen::VectorXd q0 = m.row(k).head(kDof).transpose().cast<double>();
    const Eigen::VectorXd q1 = m.row(k).tail(kDof).transpose().cast<double>();
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      ref[static_cast<size_t>(k * p.rows() + i)] = evaluateReference(net, p.row(i).transpose().cast<double>(), q0, q1);
    }
  }
  return ref;
}

struct ParityCase {
  const char* why;
  int width, blocks, points, motions;
  VkPrecision precision;
  const char* disable;  // SWEPT_VK_DISABLE for this case ("" = none)
};

std::string caseName(const ParityCase& c) {
  std::string p = c.precision == VkPrecision::Fp32 ? "fp32" : c.precision == VkPrecision::Fp16 ? "fp16" : "fp16storage";
  std::string s = std::to_string(c.blocks) + "x" + std::to_string(c.width) + "_" + std::to_string(c.points) + "x" +
                  std::to_string(c.motions) + "_" + p;
  if (*c.disable) s += std::string("_no_") + c.disable;
  for (char& ch : s) {
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  }
  return s;
}

void PrintTo(const ParityCase& c, std::ostream* os) { *os << caseName(c) << " (" << c.why << ")"; }

// Widths 48 and 96 are not powers of two and not multiples of the 64-wide tile; 1000 x 3 = 3000
// rows and 777 x 2 do not divide the 64-row tile either.
const ParityCase kCases[] = {
    {"non-power-of-two width, rows not dividing the tile", 48, 2, 1000, 3, VkPrecision::Fp32, ""},
    {"the same in fp16 arithmetic", 48, 2, 1000, 3, VkPrecision::Fp16, ""},
    {"the same with fp16 storage and fp32 arithmetic", 48, 2, 1000, 3, VkPrecision::Fp16Storage, ""},
    {"width 96, 3 blocks", 96, 3, 777, 2, VkPrecision::Fp32, ""},
    {"width 96 in fp16", 96, 3, 777, 2, VkPrecision::Fp16, ""},
    {"no blocks: input and output layers only", 64, 0, 130, 2, VkPrecision::Fp32, ""},
    {"one point, one motion", 96, 1, 1, 1, VkPrecision::Fp16, ""},
    {"the paper's 5x512 in fp32", 512, 5, 150, 2, VkPrecision::Fp32, ""},
    {"the paper's 5x512 in fp16", 512, 5, 150, 2, VkPrecision::Fp16, ""},
    {"deep: 11 blocks in fp16", 128, 11, 200, 2, VkPrecision::Fp16, ""},
    {"fallback without subgroup arithmetic (shared-memory reductions)", 96, 2, 500, 3, VkPrecision::Fp32, "subgroup"},
    {"fallback without shaderFloat16: fp16 storage, fp32 math", 96, 2, 500, 3, VkPrecision::Fp16, "fp16"},
    {"fallback without 16-bit storage: fp32", 96, 2, 300, 2, VkPrecision::Fp16, "fp16,storage16"},
};

class EngineParity : public ::testing::TestWithParam<ParityCase> {};

TEST_P(EngineParity, MatchesDoublePrecisionReference) {
  const ParityCase& c = GetParam();
  SCOPED_TRACE(c.why);
  if (*c.disable) setenv("SWEPT_VK_DISABLE", c.disable, 1);
  const Network net = Network::random(kDof, c.width, c.blocks, 1000 + static_cast<uint64_t>(c.width) * 31 + c.blocks);
  VkEngineOptions options;
  options.precision = c.precision;
  options.poison_outputs = true;
  VkEngine engine(net, options);
  unsetenv("SWEPT_VK_DISABLE");
  if (std::string(c.disable) == "subgroup") { EXPECT_FALSE(engine.info().subgroup_arithmetic); }
  if (std::string(c.disable) == "fp16") { EXPECT_EQ(engine.info().precision, VkPrecision::Fp16Storage); }
  if (std::string(c.disable) == "fp16,storage16") { EXPECT_EQ(engine.info().precision, VkPrecision::Fp32); }
  if (*c.disable) { EXPECT_FALSE(engine.info().fallbacks.empty()); }

  const PointCloud points = randomCloud(c.points, 7 + c.points);
  const MotionBatch motions = randomMotions(c.motions, 11 + c.motions);
  const std::vector<double> ref = reference(net, points, motions);
  double rms = 0;
  for (double r : ref) rms += r * r;
  rms = std::sqrt(rms / static_cast<double>(ref.size()));
  const bool fp32 = engine.info().precision == VkPrecision::Fp32;
  auto tolerance = [&](double r) { return fp32 ? 1e-4 * std::max(std::abs(r), rms) : 0.5e-3; };

  EvaluateOptions all;
  all.all_distances = true;
  const EvaluateResult res = engine.evaluate(points, motions, all);
  ASSERT_EQ(res.all.size(), ref.size());
  ASSERT_EQ(res.motions.size(), static_cast<size_t>(c.motions));
  double worst = 0;
  for (size_t e = 0; e < ref.size(); ++e) {
    ASSERT_TRUE(std::isfinite(res.all[e])) << "distance " << e << " unwritten or not finite";
    const double err = std::abs(res.all[e] - ref[e]);
    worst = std::max(worst, err / tolerance(ref[e]));
    ASSERT_LE(err, tolerance(ref[e])) << "motion " << e / c.points << " point " << e % c.points << ": vulkan "
                                      << res.all[e] << " m, reference " << ref[e] << " m";
  }
  std::printf("  %s on %s: worst error %.3f of the allowed\n", caseName(c).c_str(), engine.name().c_str(), worst);

  const size_t n = static_cast<size_t>(c.points);
  for (int k = 0; k < c.motions; ++k) {
    // Exactly the minimum and lowest-index argmin of the engine's own distances.
    size_t own = 0;
    for (size_t i = 1; i < n; ++i) {
      if (res.all[k * n + i] < res.all[k * n + own]) own = i;
    }
    EXPECT_EQ(res.motions[k].point, static_cast<int32_t>(own)) << "motion " << k;
    EXPECT_EQ(res.motions[k].distance, res.all[k * n + own]) << "motion " << k;
    // Against the reference, with ties inside the tolerance allowed.
    size_t best = 0;
    for (size_t i = 1; i < n; ++i) {
      if (ref[k * n + i] < ref[k * n + best]) best = i;
    }
    const double ref_min = ref[k * n + best];
    EXPECT_NEAR(res.motions[k].distance, ref_min, tolerance(ref_min)) << "motion " << k;
    const double ref_at_argmin = ref[k * n + static_cast<size_t>(res.motions[k].point)];
    EXPECT_LE(ref_at_argmin - ref_min, 2 * tolerance(ref_min))
        << "motion " << k << ": argmin " << res.motions[k].point << " vs reference " << best;
  }

  // CpuEvaluator (fp32) agrees within the same tolerance, minima and argmins included.
  CpuEvaluator cpu(net, CpuEvaluator::Precision::Fp32, 2);
  const EvaluateResult on_cpu = cpu.evaluate(points, motions, all);
  ASSERT_EQ(on_cpu.all.size(), ref.size());
  for (size_t e = 0; e < ref.size(); ++e) {
    ASSERT_LE(std::abs(res.all[e] - on_cpu.all[e]), tolerance(ref[e]))
        << "motion " << e / c.points << " point " << e % c.points << ": vulkan " << res.all[e] << " m, cpu "
        << on_cpu.all[e] << " m";
  }
  for (int k = 0; k < c.motions; ++k) {
    EXPECT_NEAR(res.motions[k].distance, on_cpu.motions[k].distance, tolerance(on_cpu.motions[k].distance));
    const double cpu_at_vk_argmin = on_cpu.all[k * n + static_cast<size_t>(res.motions[k].point)];
    EXPECT_LE(cpu_at_vk_argmin - on_cpu.motions[k].distance, 2 * tolerance(on_cpu.motions[k].distance))
        << "motion " << k << ": vulkan argmin " << res.motions[k].point << ", cpu argmin " << on_cpu.motions[k].point;
  }

  // Minima only: the same numbers, and nothing else read back.
  const EvaluateResult minima = engine.evaluate(points, motions);
  EXPECT_TRUE(minima.all.empty());
  for (int k = 0; k < c.motions; ++k) {
    EXPECT_EQ(minima.motions[k].point, res.motions[k].point);
    EXPECT_EQ(minima.motions[k].distance, res.motions[k].distance);
  }
}

INSTANTIATE_TEST_SUITE_P(Architectures, EngineParity, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<ParityCase>& info) { return caseName(info.param); });

Network smallNet() { return Network::random(kDof, 48, 2, 5); }

VkEngineOptions poisoned(VkPrecision precision = VkPrecision::Fp32) {
  VkEngineOptions o;
  o.precision = precision;
  o.poison_outputs = true;
  return o;
}

TEST(VkEngine, SplitBatchesGiveTheSameBitsAsOneChunk) {
  // An activation budget of 100 rows (rounded down to 64) splits 1000 points x 3 motions into
  // 16 point chunks per motion inside the one submission; every row is computed the same way, so
  // the results must be bitwise equal.
  const Network net = smallNet();
  VkEngine whole(net, poisoned());
  VkEngineOptions small = poisoned();
  small.max_activation_bytes = 2 * 100 * 48 * 4;
  VkEngine split(net, small);
  const PointCloud points = randomCloud(1000, 21);
  const MotionBatch motions = randomMotions(3, 22);
  EvaluateOptions all;
  all.all_distances = true;
  const EvaluateResult a = whole.evaluate(points, motions, all), b = split.evaluate(points, motions, all);
  ASSERT_EQ(a.all.size(), b.all.size());
  for (size_t e = 0; e < a.all.size(); ++e) ASSERT_EQ(a.all[e], b.all[e]) << "distance " << e;
  for (size_t k = 0; k < a.motions.size(); ++k) {
    EXPECT_EQ(a.motions[k].point, b.motions[k].point);
    EXPECT_EQ(a.motions[k].distance, b.motions[k].distance);
  }
  // Chunks of whole motions: 64 points x 5 motions per chunk from a 320-row budget.
  VkEngineOptions by_motion = poisoned();
  by_motion.max_activation_bytes = 2 * 320 * 48 * 4;
  VkEngine motions_split(net, by_motion);
  const PointCloud few = randomCloud(64, 23);
  const MotionBatch many = randomMotions(12, 24);
  const EvaluateResult c = whole.evaluate(few, many, all), d = motions_split.evaluate(few, many, all);
  for (size_t e = 0; e < c.all.size(); ++e) ASSERT_EQ(c.all[e], d.all[e]) << "distance " << e;
}

TEST(VkEngine, TiesGoToTheLowestIndex) {
  // The cloud three times over: every distance appears at i, i + n and i + 2n, so each motion's
  // minimum is an exact three-way tie that must resolve to the first copy.
  const Network net = smallNet();
  VkEngine engine(net, poisoned(VkPrecision::Fp16));
  const int n = 300;
  const PointCloud base = randomCloud(n, 31);
  PointCloud tripled(3 * n, 3);
  tripled << base, base, base;
  const MotionBatch motions = randomMotions(4, 32);
  const EvaluateResult once = engine.evaluate(base, motions), thrice = engine.evaluate(tripled, motions);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(thrice.motions[k].point, once.motions[k].point) << "motion " << k;
    EXPECT_LT(thrice.motions[k].point, n);
    EXPECT_EQ(thrice.motions[k].distance, once.motions[k].distance);
  }
}

TEST(VkEngine, BadInputIsRefusedAndTheEngineStaysUsable) {
  const Network net = smallNet();
  VkEngineOptions options = poisoned();
  options.max_distances = 1000;
  VkEngine engine(net, options);
  const PointCloud points = randomCloud(50, 41);
  const MotionBatch motions = randomMotions(2, 42);
  const EvaluateResult before = engine.evaluate(points, motions);

  auto expectMessage = [](auto&& call, const std::string& part) {
    try {
      call();
      ADD_FAILURE() << "expected an exception mentioning '" << part << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expectMessage([&] { engine.evaluate(PointCloud(0, 3), motions); }, "empty cloud");
  expectMessage([&] { engine.evaluate(points, MotionBatch(0, 2 * kDof)); }, "at least one motion");
  expectMessage([&] { engine.evaluate(points, MotionBatch::Zero(2, 2 * kDof - 1)); }, "got 11");
  PointCloud nan_point = points;
  nan_point(3, 1) = std::nanf("");
  expectMessage([&] { engine.evaluate(nan_point, motions); }, "point 3");
  MotionBatch inf_motion = motions;
  inf_motion(1, 4) = INFINITY;
  expectMessage([&] { engine.evaluate(points, inf_motion); }, "motion 1");
  // 600 x 2 = 1200 distances > max_distances = 1000.
  try {
    engine.evaluate(randomCloud(600, 43), motions);
    ADD_FAILURE() << "expected BatchTooLarge";
  } catch (const BatchTooLarge& e) {
    EXPECT_NE(std::string(e.what()).find("max_distances = 1000"), std::string::npos) << e.what();
  }

  const EvaluateResult after = engine.evaluate(points, motions);
  for (size_t k = 0; k < before.motions.size(); ++k) {
    EXPECT_EQ(after.motions[k].point, before.motions[k].point);
    EXPECT_EQ(after.motions[k].distance, before.motions[k].distance);
  }
}

TEST(VkEngine, BatchBeyondTheStorageBufferRangeIsRefusedNamingIt) {
  VkEngine engine(smallNet(), poisoned());
  if (engine.info().device_type != "CPU") GTEST_SKIP() << "sized for lavapipe's 128 MiB maxStorageBufferRange";
  // 350,000 points x 100 motions = 35 M distances = 140 MB > 128 MiB: refused before any work.
  const PointCloud points = PointCloud::Constant(350000, 3, 0.5f);
  const MotionBatch motions = randomMotions(100, 51);
  try {
    engine.evaluate(points, motions);
    ADD_FAILURE() << "expected BatchTooLarge";
  } catch (const BatchTooLarge& e) {
    EXPECT_NE(std::string(e.what()).find("maxStorageBufferRange"), std::string::npos) << e.what();
  }
  EXPECT_EQ(engine.evaluate(randomCloud(10, 52), randomMotions(1, 53)).motions.size(), 1u);
}

TEST(VkEngine, DeviceRequestIsHonouredOrRefused) {
  VkEngineOptions options;
  options.device = "banana";
  EXPECT_THROW(VkEngine(smallNet(), options), std::invalid_argument);
  options.device = "99";
  try {
    VkEngine engine(smallNet(), options);
    ADD_FAILURE() << "device 99 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("found 0:"), std::string::npos) << "should list the devices: " << e.what();
  }
  bool has_cpu = false;
  for (const std::string& d : VkEngine::listDevices()) has_cpu |= d.find("(CPU") != std::string::npos;
  if (!has_cpu) GTEST_SKIP() << "no CPU Vulkan device (lavapipe) here";
  const char* previous = std::getenv("SWEPT_VK_DEVICE");
  const std::string saved = previous ? previous : "";
  setenv("SWEPT_VK_DEVICE", "cpu", 1);
  VkEngine engine(smallNet(), VkEngineOptions{});
  if (previous) {
    setenv("SWEPT_VK_DEVICE", saved.c_str(), 1);  // the other tests keep the device they were given
  } else {
    unsetenv("SWEPT_VK_DEVICE");
  }
  EXPECT_EQ(engine.info().device_type, "CPU");
  EXPECT_NE(engine.name().find(engine.info().device_name), std::string::npos);
}

}  // namespace
}  // namespace swept
