// VkEngine on networks that take the swept-sphere bound as an input (Network::bound_input, issue
// 12): the device computes b = min(LB, clamp) per pair (cull_flags.comp, BOUND_VALUE) and feeds it
// to the input layer, every block and, with base, the output. Checked against CpuEvaluator (the
// reference backend, whose own tests check it against evaluateReference) and against the double
// oracle evaluateReference with the CPU's b, on random 3x32 (and one 2x128) networks for the KR6.
//
// Allowed error (the characterization table kCases below, per case):
//   b itself:      |b - b_cpu| <= kBoundAbs = 1e-6 m. The leaf distances are the CPU's float
//                  expression; the CPU's are not fused into multiply-adds (swept_bound.cpp is
//                  built with -ffp-contract=off) and on lavapipe every pair agrees bit for bit,
//                  but a GPU's compiler may fuse: sqrt(...) - radius of operands near 0.1 m then
//                  differs by an ulp of those operands (about 7e-9 m), which is many ulps of a
//                  small b. Read through a network whose output weights are zero, so that its
//                  distance is exactly b.
//   culling:       the same kept pairs as the CPU (their count equal, every culled distance exactly
//                  the cap on both); pairs whose bound lies within 1e-4 m of the cap are left out
//                  of the cloud, as in test_vk_culling.cpp
//   distances:     fp32: |d - ref| <= 1e-4 * max(|ref|, rms of the batch's ref); fp16 variants
//                  (b and its normalization stay fp32): 0.5 mm, the tolerances of test_vk_engine.cpp
//   no bound:      a motion whose bound is empty: every distance -infinity, minimum (-infinity, -1),
//                  no network rows
// Outputs are poisoned (NaN) before every run: an unwritten element fails.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "swept/cpu_evaluator.hpp"
#include "swept/swept_bound.hpp"
#include "swept/vk_engine.hpp"

namespace swept {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kBoundAbs = 1e-6;  // m

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

BoundInput settings(bool base) {
  BoundInput b;  // test_bound_input.cpp's settings
  b.sphere_cell = 0.07;
  b.max_step = 0.1;
  b.chunk = 8;
  b.clamp = 0.6;
  b.base = base;
  return b;
}

const SweptBound& defaultBound() {
  static const SweptBound b = SweptBound::forNetwork(kr6(), settings(true));
  return b;
}

struct Scenario {
  PointCloud points;
  MotionBatch rows;
  std::vector<SweptBoundMotion> bounds;
};

// Linear motions from one start (as the planner asks), points in the arm's reach, none within
// 1e-4 m of `cap` (when finite) for any motion.
Scenario makeScenario(int n_points, int n_motions, float cap, uint64_t seed, const SweptBound& bound = defaultBound()) {
  std::mt19937_64 rng(seed);
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  auto q = [&] {
    Eigen::VectorXd v(6);
    for (int j = 0; j < 6; ++j) v[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
    return v;
  };
  const Eigen::VectorXd start = q();
  std::vector<Motion> motions;
  for (int k = 0; k < n_motions; ++k) motions.push_back(LinearMotion{start, q()});
  Scenario s;
  s.bounds = bound.prepareRows(motions);
  s.rows.resize(n_motions, 12);
  for (int k = 0; k < n_motions; ++k) {
    const auto& m = std::get<LinearMotion>(motions[k]);
    s.rows.row(k) << m.q0.cast<float>().transpose(), m.q1.cast<float>().transpose();
  }
  std::uniform_real_distribution<float> xy(-1.1f, 1.1f), z(-0.1f, 1.3f);
  std::vector<Eigen::Vector3f> kept;
  while (static_cast<int>(kept.size()) < n_points) {
    const Eigen::Vector3f p(xy(rng), xy(rng), z(rng));
    bool borderline = false;
    for (const auto& b : s.bounds)
      borderline |= std::isfinite(cap) && std::abs(SweptBound::lowerBound(b, p.data(), kInf) - cap) < 1e-4f;
    if (!borderline) kept.push_back(p);
  }
  s.points.resize(n_points, 3);
  for (int i = 0; i < n_points; ++i) s.points.row(i) = kept[i].transpose();
  return s;
}

// The CPU's bound of pair (k, i) (cpu_evaluator.cpp): culled iff value >= cap, value the bound up
// to the query cap (the cap, or the clamp without culling); the network's b = min(value, clamp).
struct PairBound {
  float value, b;
};
PairBound cpuBound(const Network& net, const Scenario& s, float cap, int k, int i) {
  const float clamp = static_cast<float>(net.bound_input->clamp);
  const float query_cap = std::isfinite(cap) ? cap : clamp;
  const float value = SweptBound::lowerBound(s.bounds[k], &s.points(i, 0), query_cap);
  return {value, std::min(value, clamp)};
}

VkEngine makeEngine(const Network& net, VkPrecision precision, size_t activation_rows = 0) {
  VkEngineOptions o;
  o.precision = precision;
  o.poison_outputs = true;
  if (activation_rows) o.max_activation_bytes = 2 * activation_rows * static_cast<size_t>(net.width) * 4;
  return VkEngine(net, o);
}

// A network whose distance is exactly its b: base, output weights and bias zero.
Network boundReadout(uint64_t seed, const BoundInput& settings_) {
  BoundInput b = settings_;
  b.base = true;
  Network net = Network::random(6, 32, 2, seed, b);
  net.output.weight.setZero();
  net.output.bias.setZero();
  return net;
}

// b on the device against the CPU's; returns the largest difference (m).
double compareBounds(VkEngine& vk, const Network& net, const Scenario& s, float cap) {
  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &s.bounds;
  o.cap = cap;
  const EvaluateResult r = vk.evaluate(s.points, s.rows, o);
  const int N = static_cast<int>(s.points.rows()), K = static_cast<int>(s.rows.rows());
  EXPECT_EQ(r.all.size(), static_cast<size_t>(N) * K);
  double worst = 0;
  int64_t kept = 0, exact = 0;
  for (int k = 0; k < K; ++k) {
    for (int i = 0; i < N; ++i) {
      const float got = r.all[static_cast<size_t>(k) * N + i];
      const PairBound want = cpuBound(net, s, cap, k, i);
      if (want.value >= cap) {
        EXPECT_EQ(got, cap) << "a pair the CPU culls, motion " << k << " point " << i;
        continue;
      }
      ++kept;
      exact += got == want.b;
      worst = std::max(worst, std::abs(double(got) - want.b));
      EXPECT_NEAR(got, want.b, kBoundAbs) << "motion " << k << " point " << i;
    }
  }
  EXPECT_EQ(r.network_pairs, kept);
  std::printf("  cap %g m: %lld pairs kept, b bit-equal to the CPU's for %lld, worst difference %.3g m\n", cap,
              static_cast<long long>(kept), static_cast<long long>(exact), worst);
  return worst;
}

TEST(VkBoundInput, DeviceBoundIsTheCpuBound) {
  const Network net = boundReadout(81, settings(true));
  VkEngine vk = makeEngine(net, VkPrecision::Fp32);
  for (const float cap : {kInf, 0.05f, 0.3f, 2.0f}) {  // none, below the clamp 0.6, above it
    SCOPED_TRACE(cap);
    const Scenario s = makeScenario(400, 4, cap, 5);
    compareBounds(vk, net, s, cap);
  }
}

// A finer cover (cell 50 mm, 30 mm sub-steps, over 400 sub-steps): without culling every pair
// walks its bound up to the clamp, many slices of chunks on lavapipe (its loop cap, README.md
// "Device path: llvmpipe's loop cap"); unsliced, the value would stop short and differ.
TEST(VkBoundInput, FinerCoverBoundIsTheCpuBoundAcrossSlices) {
  BoundInput fine = settings(true);
  fine.sphere_cell = 0.05;
  fine.max_step = 0.03;
  const SweptBound bound = SweptBound::forNetwork(kr6(), fine);
  const Network net = boundReadout(82, fine);
  const Scenario s = makeScenario(60, 3, kInf, 9, bound);
  int max_substeps = 0;
  for (const auto& b : s.bounds) max_substeps = std::max(max_substeps, b.substeps);
  ASSERT_GE(max_substeps, 400) << "the case should need many sub-steps";
  VkEngine vk = makeEngine(net, VkPrecision::Fp32);
  for (const float cap : {kInf, 0.25f}) {
    SCOPED_TRACE(cap);
    compareBounds(vk, net, s, cap);
  }
}

TEST(VkBoundInput, RefusesOnLavapipeAChunkAboveItsLoopLimit) {
  // All sub-steps in one chunk (test_vk_culling.cpp's case): one chunk alone needs more loop
  // iterations than llvmpipe runs per invocation; refused by name, before any work.
  BoundInput one_chunk = settings(true);
  one_chunk.max_step = 0.03;
  one_chunk.chunk = 512;
  const SweptBound bound = SweptBound::forNetwork(kr6(), one_chunk);
  const Scenario s = makeScenario(20, 2, kInf, 14, bound);
  VkEngine vk = makeEngine(Network::random(6, 32, 2, 96, one_chunk), VkPrecision::Fp32);
  if (vk.info().device_name.find("llvmpipe") == std::string::npos) GTEST_SKIP() << "not llvmpipe";
  EvaluateOptions o;
  o.bounds = &s.bounds;
  try {
    vk.evaluate(s.points, s.rows, o);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("the bound input (no culling)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("65535"), std::string::npos) << e.what();
  }
}

struct BoundCase {
  const char* why;
  int blocks, width;
  bool base;
  VkPrecision precision;
  float cap;             // +infinity: no culling
  int points, motions;
  int empty_motion;      // this motion gets an empty bound (-1: none)
  size_t activation_rows;  // VkEngineOptions::max_activation_bytes in rows (0: default)
  const char* disable;   // SWEPT_VK_DISABLE ("" = none)
};

std::string caseName(const BoundCase& c) {
  std::string p = c.precision == VkPrecision::Fp32 ? "fp32" : c.precision == VkPrecision::Fp16 ? "fp16" : "fp16storage";
  std::string s = std::to_string(c.blocks) + "x" + std::to_string(c.width) + "_" + (c.base ? "base_" : "feature_") + p + (std::isfinite(c.cap) ? "_cap" + std::to_string(
                                                                                          static_cast<int>(c.cap * 1000)) + "mm"
                                                                                    : "_nocull");
  if (c.empty_motion >= 0) s += "_empty";
  if (c.activation_rows) s += "_split";
  if (*c.disable) s += std::string("_no_") + c.disable;
  for (char& ch : s)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return s;
}

void PrintTo(const BoundCase& c, std::ostream* os) { *os << caseName(c) << " (" << c.why << ")"; }

const BoundCase kCases[] = {
    {"base, no culling: every pair with b up to the clamp", 3, 32, true, VkPrecision::Fp32, kInf, 300, 3, -1, 0, ""},
    {"feature only, no culling", 3, 32, false, VkPrecision::Fp32, kInf, 300, 3, -1, 0, ""},
    {"base, culling below the clamp", 3, 32, true, VkPrecision::Fp32, 0.1f, 500, 4, -1, 0, ""},
    {"feature only, culling above the clamp", 3, 32, false, VkPrecision::Fp32, 1.0f, 300, 3, -1, 0, ""},
    {"a motion without a bound, no culling", 3, 32, true, VkPrecision::Fp32, kInf, 200, 3, 1, 0, ""},
    {"a motion without a bound, culling", 3, 32, false, VkPrecision::Fp32, 0.2f, 200, 3, 0, 0, ""},
    {"kept rows split into chunks (100-row budget)", 3, 32, true, VkPrecision::Fp32, 0.3f, 400, 3, 2, 100, ""},
    {"fp16 arithmetic, base, no culling", 3, 32, true, VkPrecision::Fp16, kInf, 300, 3, -1, 0, ""},
    {"fp16 arithmetic, feature only, culling", 3, 32, false, VkPrecision::Fp16, 0.2f, 300, 3, 1, 0, ""},
    {"fp16 storage with fp32 arithmetic, base, culling", 3, 32, true, VkPrecision::Fp16Storage, 0.1f, 300, 3, -1, 0, ""},
    {"fallback without subgroup arithmetic", 3, 32, false, VkPrecision::Fp32, kInf, 200, 2, -1, 0, "subgroup"},
    {"width 128 (the cooperative-matrix path where the device has it), fp16", 2, 128, true, VkPrecision::Fp16, 0.3f, 200, 2, -1, 0, ""},
};

class BoundParity : public ::testing::TestWithParam<BoundCase> {};

TEST_P(BoundParity, MatchesCpuAndTheOracle) {
  const BoundCase& c = GetParam();
  SCOPED_TRACE(c.why);
  const Network net = Network::random(6, c.width, c.blocks, 90 + (c.base ? 1 : 0), settings(c.base));
  if (*c.disable) setenv("SWEPT_VK_DISABLE", c.disable, 1);
  VkEngine vk = makeEngine(net, c.precision, c.activation_rows);
  unsetenv("SWEPT_VK_DISABLE");
  Scenario s = makeScenario(c.points, c.motions, c.cap, 100 + c.points + c.motions);
  if (c.empty_motion >= 0) s.bounds[static_cast<size_t>(c.empty_motion)] = SweptBoundMotion{};
  const int N = c.points, K = c.motions;

  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &s.bounds;
  o.cap = c.cap;
  CpuEvaluator cpu_engine(net, CpuEvaluator::Precision::Fp32, 2);
  const EvaluateResult a = vk.evaluate(s.points, s.rows, o), cpu = cpu_engine.evaluate(s.points, s.rows, o);
  ASSERT_EQ(a.all.size(), cpu.all.size());
  EXPECT_EQ(a.network_pairs, cpu.network_pairs);
  if (std::isfinite(c.cap)) {
    EXPECT_GT(cpu.network_pairs, 0);
    EXPECT_LT(cpu.network_pairs, int64_t{N - 1} * K) << "the case should cull something";
  }

  // The oracle with the CPU's b for the kept pairs; the rms of the evaluated distances.
  std::vector<double> ref(a.all.size(), std::nan(""));
  double rms = 0;
  int64_t evaluated = 0;
  for (int k = 0; k < K; ++k) {
    if (s.bounds[k].empty()) continue;
    const Eigen::VectorXd q0 = s.rows.row(k).head(6).transpose().cast<double>();
    const Eigen::VectorXd q1 = s.rows.row(k).tail(6).transpose().cast<double>();
    for (int i = 0; i < N; ++i) {
      const PairBound b = cpuBound(net, s, c.cap, k, i);
      if (b.value >= c.cap) continue;
      const double r = evaluateReference(net, s.points.row(i).transpose().cast<double>(), b.b, q0, q1);
      ref[static_cast<size_t>(k) * N + i] = r;
      rms += r * r;
      ++evaluated;
    }
  }
  rms = std::sqrt(rms / std::max<int64_t>(evaluated, 1));
  const bool fp32 = vk.info().precision == VkPrecision::Fp32;
  auto tolerance = [&](double r) { return fp32 ? 1e-4 * std::max(std::abs(r), rms) : 0.5e-3; };

  double worst = 0;
  for (int k = 0; k < K; ++k) {
    for (int i = 0; i < N; ++i) {
      const size_t e = static_cast<size_t>(k) * N + i;
      if (s.bounds[k].empty()) {
        ASSERT_EQ(a.all[e], -kInf) << "motion " << k << " has no bound";
        ASSERT_EQ(cpu.all[e], -kInf);
      } else if (std::isnan(ref[e])) {
        ASSERT_EQ(a.all[e], c.cap) << "a culled pair reads the cap: motion " << k << " point " << i;
        ASSERT_EQ(cpu.all[e], c.cap);
      } else {
        ASSERT_TRUE(std::isfinite(a.all[e])) << "motion " << k << " point " << i << " unwritten";
        const double err = std::max(std::abs(a.all[e] - ref[e]), std::abs(double(a.all[e]) - cpu.all[e]));
        worst = std::max(worst, err / tolerance(ref[e]));
        ASSERT_LE(err, tolerance(ref[e])) << "motion " << k << " point " << i << ": vulkan " << a.all[e]
                                          << " m, oracle " << ref[e] << " m, cpu " << cpu.all[e] << " m";
      }
    }
  }
  std::printf("  %s on %s: %lld pairs evaluated, worst error %.3f of the allowed\n", caseName(c).c_str(),
              vk.name().c_str(), static_cast<long long>(a.network_pairs), worst);

  for (int k = 0; k < K; ++k) {
    SCOPED_TRACE(k);
    if (s.bounds[k].empty()) {
      EXPECT_EQ(a.motions[k].distance, -kInf);
      EXPECT_EQ(a.motions[k].point, -1);
      continue;
    }
    EXPECT_NEAR(a.motions[k].distance, cpu.motions[k].distance, tolerance(cpu.motions[k].distance));
    EXPECT_EQ(a.motions[k].point == -1, cpu.motions[k].point == -1);
    if (a.motions[k].point >= 0) {
      EXPECT_EQ(a.motions[k].distance, a.all[static_cast<size_t>(k) * N + a.motions[k].point]);
      EXPECT_LE(cpu.all[static_cast<size_t>(k) * N + a.motions[k].point] - cpu.motions[k].distance,
                2 * tolerance(cpu.motions[k].distance));
    }
  }

  // Minima only: the same numbers.
  EvaluateOptions minima_only = o;
  minima_only.all_distances = false;
  const EvaluateResult m = vk.evaluate(s.points, s.rows, minima_only);
  EXPECT_TRUE(m.all.empty());
  for (int k = 0; k < K; ++k) {
    EXPECT_EQ(m.motions[k].distance, a.motions[k].distance) << "motion " << k;
    EXPECT_EQ(m.motions[k].point, a.motions[k].point) << "motion " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, BoundParity, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<BoundCase>& info) { return caseName(info.param); });

TEST(VkBoundInput, RefusesCallsWithoutBoundsByNameAndStaysUsable) {
  const Network net = Network::random(6, 32, 3, 95, settings(true));
  VkEngine vk = makeEngine(net, VkPrecision::Fp32);
  const Scenario s = makeScenario(40, 2, kInf, 12);
  try {
    vk.evaluate(s.points, s.rows);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("swept-sphere bound as an input"), std::string::npos) << e.what();
  }
  EvaluateOptions o;
  o.bounds = &s.bounds;
  o.cap = -1;
  EXPECT_THROW(vk.evaluate(s.points, s.rows, o), std::invalid_argument);
  o.cap = kInf;
  const EvaluateResult r = vk.evaluate(s.points, s.rows, o);
  EXPECT_EQ(r.network_pairs, 80);
  for (const auto& m : r.motions) EXPECT_GE(m.point, 0);
}

// The service's batching (evaluateGroups) with a bound-input network: each group answers exactly
// as it does alone (the batch runs them one after another through the same passes), and a group
// without bounds gets its own error while the others are answered.
TEST(VkBoundInput, EvaluateGroupsAnswersEachGroupAsAlone) {
  const Network net = Network::random(6, 32, 2, 96, settings(true));
  VkEngine vk = makeEngine(net, VkPrecision::Fp32);
  const Scenario a = makeScenario(60, 3, 0.1f, 21), b = makeScenario(45, 2, kInf, 22);
  std::vector<EvaluateGroup> groups(3);
  groups[0] = {&a.points, &a.rows, {}};
  groups[0].options.bounds = &a.bounds;
  groups[0].options.cap = 0.1f;
  groups[1] = {&b.points, &b.rows, {}};  // no bounds: refused alone
  groups[2] = {&b.points, &b.rows, {}};
  groups[2].options.bounds = &b.bounds;
  const std::vector<GroupOutcome> out = vk.evaluateGroups(groups);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_TRUE(out[1].error);
  for (const int g : {0, 2}) {
    ASSERT_FALSE(out[g].error) << g;
    const EvaluateResult alone = vk.evaluate(*groups[g].points, *groups[g].motions, groups[g].options);
    ASSERT_EQ(out[g].result.motions.size(), alone.motions.size());
    for (size_t k = 0; k < alone.motions.size(); ++k) {
      EXPECT_EQ(out[g].result.motions[k].distance, alone.motions[k].distance) << g << " " << k;
      EXPECT_EQ(out[g].result.motions[k].point, alone.motions[k].point) << g << " " << k;
    }
  }
}

}  // namespace
}  // namespace swept
