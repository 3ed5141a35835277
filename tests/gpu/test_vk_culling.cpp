// Culling on the device (VkEngine: bound, flags, prefix sum and compaction in cull_*.comp) against
// the CPU path (CpuEvaluator with the same bounds and cap), fp32, on a small random network for the
// KR6 (lavapipe is slow: 1,200 points x 6 motions). Pairs whose bound lies within 1e-4 m of the cap
// are left out of the cloud: there the last bit of sqrt or a fused multiply-add may decide, and the
// two engines are not asked to agree on rounding. Then the kept pairs must be the same set (their
// count equal, every culled distance exactly the cap on both) and the answers equal within the
// fp32 tolerance of test_vk_engine.cpp. Outputs are poisoned before every run.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "swept/cpu_evaluator.hpp"
#include "swept/swept_bound.hpp"
#include "swept/vk_engine.hpp"

namespace swept {
namespace {

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

struct Case {
  PointCloud points;
  MotionBatch rows;
  std::vector<SweptBoundMotion> bounds;
};

const SweptBound& defaultBound() {
  static const SweptBound bound(kr6(), SphereModel::build(kr6()));
  return bound;
}

Case makeCase(int n_points, int n_motions, float cap, uint64_t seed, const SweptBound& bound = defaultBound()) {
  std::mt19937_64 rng(seed);
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  std::vector<Motion> motions;
  Eigen::VectorXd start(6);
  for (int j = 0; j < 6; ++j) start[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
  for (int k = 0; k < n_motions; ++k) {
    Eigen::VectorXd goal(6);
    for (int j = 0; j < 6; ++j) goal[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
    motions.push_back(LinearMotion{start, goal});
  }
  Case c;
  c.bounds = bound.prepareRows(motions);
  c.rows.resize(n_motions, 12);
  for (int k = 0; k < n_motions; ++k) {
    const auto& m = std::get<LinearMotion>(motions[k]);
    c.rows.row(k) << m.q0.cast<float>().transpose(), m.q1.cast<float>().transpose();
  }
  std::uniform_real_distribution<float> xy(-1.1f, 1.1f), z(-0.1f, 1.3f);
  std::vector<Eigen::Vector3f> kept;
  while (static_cast<int>(kept.size()) < n_points) {
    const Eigen::Vector3f p(xy(rng), xy(rng), z(rng));
    bool borderline = false;
    for (const auto& b : c.bounds) borderline |= std::abs(SweptBound::lowerBound(b, p.data(), HUGE_VALF) - cap) < 1e-4f;
    if (!borderline) kept.push_back(p);
  }
  c.points.resize(n_points, 3);
  for (int i = 0; i < n_points; ++i) c.points.row(i) = kept[i].transpose();
  return c;
}

VkEngine makeEngine(const Network& net) {
  VkEngineOptions o;
  o.precision = VkPrecision::Fp32;
  o.poison_outputs = true;
  return VkEngine(net, o);
}

TEST(VkCulling, SameAnswerAsCpu) {
  const Network net = Network::random(6, 64, 3, 31);
  VkEngine vk = makeEngine(net);
  CpuEvaluator cpu(net, CpuEvaluator::Precision::Fp32, 2);
  for (const float cap : {0.05f, 0.25f}) {
    SCOPED_TRACE(cap);
    const Case c = makeCase(1200, 6, cap, 9);
    EvaluateOptions o;
    o.all_distances = true;
    o.bounds = &c.bounds;
    o.cap = cap;
    const EvaluateResult a = vk.evaluate(c.points, c.rows, o), b = cpu.evaluate(c.points, c.rows, o);
    EXPECT_EQ(a.network_pairs, b.network_pairs);
    EXPECT_GT(b.network_pairs, 0);
    EXPECT_LT(b.network_pairs, c.points.rows() * c.rows.rows()) << "the case should cull something";
    float rms = 0;
    for (float d : b.all) rms += d * d;
    rms = std::sqrt(rms / b.all.size());
    ASSERT_EQ(a.all.size(), b.all.size());
    for (size_t e = 0; e < a.all.size(); ++e) {
      if (b.all[e] == cap) {
        EXPECT_EQ(a.all[e], cap) << "pair " << e;
      } else {
        EXPECT_NEAR(a.all[e], b.all[e], 1e-4f * std::max(std::abs(b.all[e]), rms)) << "pair " << e;
      }
    }
    for (size_t k = 0; k < a.motions.size(); ++k) {
      EXPECT_NEAR(a.motions[k].distance, b.motions[k].distance, 1e-4f * std::max(std::abs(b.motions[k].distance), rms));
      EXPECT_EQ(a.motions[k].point == -1, b.motions[k].point == -1) << "motion " << k;
    }
  }
}

// Bounds prepared near a cloud (SweptBound::prepare with a CloudIndex: unrefined link capsules
// flagged, their spheres left out). On the cloud's own points the device must keep what the fully
// refined bounds keep on the CPU; on points elsewhere, which reach the flagged capsules, the device
// must read the flag as the CPU does (a shader that ignored it would test zeroed spheres). The
// index covers one side of the workspace, so that some link sub-steps stay unrefined.
TEST(VkCulling, BoundsPreparedNearTheCloudReadTheFlagAsTheCpu) {
  const Network net = Network::random(6, 64, 3, 34);
  VkEngine vk = makeEngine(net);
  CpuEvaluator cpu(net, CpuEvaluator::Precision::Fp32, 2);
  const float cap = 0.1f;
  const Case c = makeCase(1200, 6, cap, 12);
  std::vector<Eigen::Index> side;
  for (Eigen::Index i = 0; i < c.points.rows(); ++i)
    if (c.points(i, 0) > 0.3f) side.push_back(i);
  PointCloud near_cloud(static_cast<Eigen::Index>(side.size()), 3);
  for (size_t j = 0; j < side.size(); ++j) near_cloud.row(static_cast<Eigen::Index>(j)) = c.points.row(side[j]);
  const CloudIndex index = CloudIndex::build(near_cloud);
  std::vector<Motion> motions;
  for (Eigen::Index k = 0; k < c.rows.rows(); ++k)
    motions.push_back(LinearMotion{c.rows.row(k).head(6).transpose().cast<double>(), c.rows.row(k).tail(6).transpose().cast<double>()});
  const std::vector<SweptBoundMotion> near = defaultBound().prepareRows(motions, {}, &index, cap);
  int refined = 0, all = 0;
  for (const auto& b : near) {
    refined += b.refined;
    all += b.links * b.substeps;
  }
  ASSERT_LT(refined, all) << "the case should leave link sub-steps unrefined";
  // Off the index's side the near bounds have values of their own: leave out their borderline pairs.
  std::vector<Eigen::Index> clear;
  for (Eigen::Index i = 0; i < c.points.rows(); ++i) {
    bool borderline = false;
    for (const auto& b : near) borderline |= std::abs(SweptBound::lowerBound(b, &c.points(i, 0), HUGE_VALF) - cap) < 1e-4f;
    if (!borderline) clear.push_back(i);
  }
  PointCloud everywhere(static_cast<Eigen::Index>(clear.size()), 3);
  for (size_t j = 0; j < clear.size(); ++j) everywhere.row(static_cast<Eigen::Index>(j)) = c.points.row(clear[j]);
  const auto compare = [&](const PointCloud& cloud, const std::vector<SweptBoundMotion>& cpu_bounds, const char* what) {
    SCOPED_TRACE(what);
    EvaluateOptions on_device;
    on_device.all_distances = true;
    on_device.bounds = &near;
    on_device.cap = cap;
    EvaluateOptions on_cpu = on_device;
    on_cpu.bounds = &cpu_bounds;
    const EvaluateResult a = vk.evaluate(cloud, c.rows, on_device), b = cpu.evaluate(cloud, c.rows, on_cpu);
    EXPECT_EQ(a.network_pairs, b.network_pairs);
    EXPECT_GT(b.network_pairs, 0);
    ASSERT_EQ(a.all.size(), b.all.size());
    for (size_t e = 0; e < a.all.size(); ++e) {
      if (b.all[e] == cap) EXPECT_EQ(a.all[e], cap) << "pair " << e;
      else EXPECT_NEAR(a.all[e], b.all[e], 1e-4f * std::max(1.0f, std::abs(b.all[e]))) << "pair " << e;
    }
    std::printf("%s: %d of %d link sub-steps refined, %lld pairs kept on both\n", what, refined, all,
                static_cast<long long>(b.network_pairs));
  };
  compare(near_cloud, c.bounds, "the index's own points, device near bounds against CPU full bounds");
  compare(everywhere, near, "points everywhere, near bounds on both");
  // Bounds refined on demand (what a settled CPU call gets) are completed near the index before
  // the upload: the device answers exactly as with the eager near bounds.
  const std::vector<SweptBoundMotion> deferred =
      defaultBound().prepareRows(motions, {}, &index, cap, SweptBound::Refinement::OnDemand);
  ASSERT_TRUE(deferred[0].deferred.has_value());
  EvaluateOptions eager_o;
  eager_o.all_distances = true;
  eager_o.bounds = &near;
  eager_o.cap = cap;
  eager_o.cloud_index = &index;
  EvaluateOptions deferred_o = eager_o;
  deferred_o.bounds = &deferred;
  const EvaluateResult e = vk.evaluate(near_cloud, c.rows, eager_o), d = vk.evaluate(near_cloud, c.rows, deferred_o);
  EXPECT_FALSE(deferred[0].deferred.has_value()) << "the engine should have completed the bound";
  EXPECT_EQ(e.network_pairs, d.network_pairs);
  ASSERT_EQ(e.all.size(), d.all.size());
  for (size_t j = 0; j < e.all.size(); ++j) ASSERT_EQ(e.all[j], d.all[j]) << "pair " << j;
  for (size_t k = 0; k < near.size(); ++k) EXPECT_EQ(near[k].refined, deferred[k].refined) << "motion " << k;
}

TEST(VkCulling, FarCloudCostsNoNetworkWorkAndUnculledStillWorks) {
  const Network net = Network::random(6, 64, 3, 32);
  VkEngine vk = makeEngine(net);
  Case c = makeCase(300, 3, 0.1f, 10);
  c.points.col(2).array() += 20.0f;
  EvaluateOptions o;
  o.bounds = &c.bounds;
  o.cap = 0.1f;
  const EvaluateResult r = vk.evaluate(c.points, c.rows, o);
  EXPECT_EQ(r.network_pairs, 0);
  for (const auto& m : r.motions) {
    EXPECT_EQ(m.distance, 0.1f);
    EXPECT_EQ(m.point, -1);
  }
  // The same engine without culling afterwards: every pair evaluated, a real argmin.
  const EvaluateResult full = vk.evaluate(c.points, c.rows);
  EXPECT_EQ(full.network_pairs, 900);
  for (const auto& m : full.motions) EXPECT_GE(m.point, 0);
  std::vector<SweptBoundMotion> wrong(2);
  o.bounds = &wrong;
  EXPECT_THROW(vk.evaluate(c.points, c.rows, o), std::invalid_argument);
}

// A finer cover (cell 50 mm, 30 mm sub-steps: 28 MB of bound arrays for these six motions, up to
// 400 sub-steps each). Before the flag pass was cut into slices of chunks, a pair's loops ran past
// llvmpipe's 65535 loop iterations per invocation (VulkanFeature.LoopIterationsOfOneInvocation)
// and lavapipe kept 43 of the 231 pairs the CPU keeps (or reported a garbage count at cell 45 mm).
TEST(VkCulling, FinerCoverKeepsTheSamePairsAsCpu) {
  SphereModelOptions cover;
  cover.cell = 0.05;
  SweptBoundOptions steps;
  steps.max_step = 0.03;
  const SweptBound bound(kr6(), SphereModel::build(kr6(), cover), steps);
  const float cap = 0.25f;
  const Case c = makeCase(200, 6, cap, 9, bound);
  int max_substeps = 0;
  for (const auto& b : c.bounds) max_substeps = std::max(max_substeps, b.substeps);
  ASSERT_GE(max_substeps, 400) << "the case should need many sub-steps (it failed at 400)";
  const Network net = Network::random(6, 64, 3, 31);
  VkEngine vk = makeEngine(net);
  CpuEvaluator cpu(net, CpuEvaluator::Precision::Fp32, 2);
  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &c.bounds;
  o.cap = cap;
  const EvaluateResult a = vk.evaluate(c.points, c.rows, o), b = cpu.evaluate(c.points, c.rows, o);
  EXPECT_EQ(a.network_pairs, b.network_pairs);
  EXPECT_GT(b.network_pairs, 0);
  ASSERT_EQ(a.all.size(), b.all.size());
  int64_t host_kept = 0;
  for (size_t e = 0; e < a.all.size(); ++e) {
    const size_t k = e / c.points.rows(), i = e % c.points.rows();
    const bool kept = !SweptBound::beyond(c.bounds[k], &c.points(static_cast<Eigen::Index>(i), 0), cap);
    host_kept += kept;
    EXPECT_EQ(a.all[e] != cap, kept) << "motion " << k << " point " << i;
    EXPECT_EQ(b.all[e] != cap, kept) << "motion " << k << " point " << i;
  }
  EXPECT_EQ(a.network_pairs, host_kept);
}

TEST(VkCulling, RefusesOnLavapipeAChunkAboveItsLoopLimit) {
  // All 400 sub-steps in one chunk: one chunk alone needs more loop iterations than llvmpipe runs
  // per invocation, so no slicing of chunks can help there; elsewhere it is merely slow.
  SweptBoundOptions steps;
  steps.max_step = 0.03;
  steps.chunk = 512;
  const SweptBound bound(kr6(), SphereModel::build(kr6()), steps);
  const Case c = makeCase(50, 2, 0.25f, 9, bound);
  VkEngine vk = makeEngine(Network::random(6, 64, 3, 31));
  EvaluateOptions o;
  o.bounds = &c.bounds;
  o.cap = 0.25f;
  if (vk.info().device_name.find("llvmpipe") == std::string::npos) GTEST_SKIP() << "not llvmpipe";
  try {
    vk.evaluate(c.points, c.rows, o);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("65535"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("SweptBoundOptions::chunk"), std::string::npos) << e.what();
  }
}

// evaluateGroups (issue 13: the service batches requests this way): every group's answer is bit
// for bit the answer evaluate() gives it alone, whatever the other groups are (other clouds, sizes,
// caps, culling on or off, every distance asked for or not), and a bad group gets the error it
// would get alone while the others are answered. Groups chosen to cover: culled with partly culled
// motions (A), unculled with every distance (B), bad input (C: NaN point; E: wrong row width), a
// larger cap with every distance (D), a far cloud whose every motion is culled (F, point -1).
// Four engines: fp32 with poisoned outputs and fp16 (the service's default) in one pass
// (Groups::OnePass); the same with max_distances 1300, which refuses the one pass (850 points x
// 14 motions side by side), so the groups are recorded one after another, and refuses group G
// alone (400 x 4), which must then be G's error only; and Groups::Auto (one after another on
// lavapipe, a CPU device; one pass on a GPU).
class VkEngineGroups : public ::testing::TestWithParam<int> {};

TEST_P(VkEngineGroups, EachGroupGetsWhatItGetsAlone) {
  const Network net = Network::random(6, 64, 3, 33);
  VkEngineOptions options;
  options.precision = GetParam() == 1 ? VkPrecision::Fp16 : VkPrecision::Fp32;
  options.poison_outputs = GetParam() != 1;
  options.groups = GetParam() == 3 ? VkEngineOptions::Groups::Auto : VkEngineOptions::Groups::OnePass;
  if (GetParam() == 2) options.max_distances = 1300;
  VkEngine vk(net, options);
  Case g7 = makeCase(400, 4, 0.2f, 15);
  Case a = makeCase(300, 4, 0.15f, 11), b = makeCase(200, 3, 0.2f, 12), d = makeCase(250, 5, 0.3f, 13),
       f = makeCase(100, 2, 0.1f, 14);
  f.points.col(2).array() += 20.0f;
  PointCloud bad_points = b.points;
  bad_points(17, 1) = std::numeric_limits<float>::quiet_NaN();
  const MotionBatch bad_rows = MotionBatch::Zero(2, 10);
  std::vector<EvaluateGroup> groups(7);
  groups[0] = {&a.points, &a.rows, {}};
  groups[0].options.bounds = &a.bounds;
  groups[0].options.cap = 0.15f;
  groups[1] = {&b.points, &b.rows, {}};
  groups[1].options.all_distances = true;
  groups[2] = {&bad_points, &b.rows, {}};
  groups[3] = {&d.points, &d.rows, {}};
  groups[3].options.bounds = &d.bounds;
  groups[3].options.cap = 0.3f;
  groups[3].options.all_distances = true;
  groups[4] = {&a.points, &bad_rows, {}};
  groups[5] = {&f.points, &f.rows, {}};
  groups[5].options.bounds = &f.bounds;
  groups[5].options.cap = 0.1f;
  groups[6] = {&g7.points, &g7.rows, {}};
  groups[6].options.bounds = &g7.bounds;
  groups[6].options.cap = 0.2f;
  // Twice: the second time the buffers exist already (the grown-buffer and the reuse paths).
  for (int round = 0; round < 2; ++round) {
    SCOPED_TRACE(round);
    const std::vector<GroupOutcome> together = vk.evaluateGroups(groups);
    ASSERT_EQ(together.size(), groups.size());
    int culled_rows = 0, partly_culled = 0;
    for (size_t g = 0; g < groups.size(); ++g) {
      SCOPED_TRACE(g);
      std::string alone_error;
      EvaluateResult alone;
      try {
        alone = vk.evaluate(*groups[g].points, *groups[g].motions, groups[g].options);
      } catch (const std::exception& e) {
        alone_error = e.what();
      }
      if (!alone_error.empty()) {
        ASSERT_TRUE(together[g].error) << "expected the error alone gives: " << alone_error;
        try {
          std::rethrow_exception(together[g].error);
        } catch (const std::exception& e) {
          EXPECT_EQ(std::string(e.what()), alone_error);
        }
        continue;
      }
      ASSERT_FALSE(together[g].error);
      const EvaluateResult& t = together[g].result;
      ASSERT_EQ(t.motions.size(), alone.motions.size());
      for (size_t k = 0; k < t.motions.size(); ++k) {
        EXPECT_EQ(t.motions[k].distance, alone.motions[k].distance) << "motion " << k;
        EXPECT_EQ(t.motions[k].point, alone.motions[k].point) << "motion " << k;
        culled_rows += t.motions[k].point == -1;
      }
      EXPECT_EQ(t.network_pairs, alone.network_pairs);
      if (groups[g].options.bounds) partly_culled += t.network_pairs > 0 && t.network_pairs < groups[g].points->rows() * groups[g].motions->rows();
      EXPECT_EQ(t.all, alone.all);
    }
    EXPECT_TRUE(together[2].error && together[4].error);
    EXPECT_EQ(static_cast<bool>(together[6].error), GetParam() == 2) << "G is refused by max_distances only";
    EXPECT_EQ(culled_rows, 2) << "group F's two motions are culled whole, no other";
    EXPECT_EQ(together[5].result.network_pairs, 0);
    EXPECT_GE(partly_culled, 2) << "groups A and D should cull some pairs, not all";
    if (GetParam() == 2) {  // the other groups are still answered (checked above against alone)
      try {
        std::rethrow_exception(together[6].error);
      } catch (const BatchTooLarge& e) {
        EXPECT_NE(std::string(e.what()).find("max_distances"), std::string::npos) << e.what();
      }
    }
    EXPECT_EQ(together[1].result.all.size(), size_t{200 * 3});
  }
}
INSTANTIATE_TEST_SUITE_P(OnePassFp32Fp16AndOneAfterAnother, VkEngineGroups, ::testing::Values(0, 1, 2, 3));

}  // namespace
}  // namespace swept
