// Culling in CpuEvaluator (EvaluateOptions::bounds, cap): the answer must be exactly what the
// definition says, computed here independently from the unculled evaluation: per motion,
// min(cap, the unculled network value minimum over the points SweptBound::beyond keeps), point -1
// when that is the cap, the network work equal to the kept pairs, and the kept distances unchanged.
// Inputs: a random 3x64 network for the KR6 (the values are meaningless, the bookkeeping is what is
// tested), a cloud of points near the arm and far from it, linear motions, fixed seeds; caps
// chosen so that some motions keep many points, some few, one none.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "swept/cpu_evaluator.hpp"
#include "swept/swept_bound.hpp"

namespace swept {
namespace {

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

struct Scenario {
  PointCloud points;
  std::vector<Motion> motions;
  MotionBatch rows;
  std::vector<SweptBoundMotion> bounds;
};

Scenario makeSetup(int n_points, int n_motions, uint64_t seed) {
  Scenario s;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.2f, 1.2f);
  s.points.resize(n_points, 3);
  for (int i = 0; i < n_points; ++i) s.points.row(i) << u(rng), u(rng), 0.5f + u(rng);
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  auto q = [&] {
    Eigen::VectorXd v(6);
    for (int j = 0; j < 6; ++j) v[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
    return v;
  };
  const Eigen::VectorXd start = q();
  for (int k = 0; k < n_motions; ++k) s.motions.push_back(LinearMotion{start, k == 0 ? start : q()});
  s.rows.resize(n_motions, 12);
  for (int k = 0; k < n_motions; ++k) {
    const auto& m = std::get<LinearMotion>(s.motions[k]);
    s.rows.row(k) << m.q0.cast<float>().transpose(), m.q1.cast<float>().transpose();
  }
  static const SweptBound bound(kr6(), SphereModel::build(kr6()));
  s.bounds = bound.prepareRows(s.motions);
  return s;
}

void expectCulledAnswer(CpuEvaluator& evaluator, const Scenario& s, float cap) {
  const int N = static_cast<int>(s.points.rows()), K = static_cast<int>(s.rows.rows());
  const EvaluateResult full = evaluator.evaluate(s.points, s.rows, {.all_distances = true});
  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &s.bounds;
  o.cap = cap;
  const EvaluateResult culled = evaluator.evaluate(s.points, s.rows, o);
  ASSERT_EQ(culled.motions.size(), static_cast<size_t>(K));
  int64_t kept_pairs = 0;
  for (int k = 0; k < K; ++k) {
    float expect = cap;
    int expect_point = -1;
    for (int i = 0; i < N; ++i) {
      const bool kept = !SweptBound::beyond(s.bounds[k], &s.points(i, 0), cap);
      const float d = full.all[static_cast<size_t>(k) * N + i], c = culled.all[static_cast<size_t>(k) * N + i];
      if (kept) {
        ++kept_pairs;
        EXPECT_NEAR(c, d, 1e-5f * std::max(1.0f, std::abs(d))) << "motion " << k << " point " << i;
        if (c < expect) {
          expect = c;
          expect_point = i;
        }
      } else {
        EXPECT_EQ(c, cap) << "a culled entry holds the cap";
      }
    }
    EXPECT_EQ(culled.motions[k].distance, expect) << "motion " << k << ", cap " << cap;
    EXPECT_EQ(culled.motions[k].point, expect_point) << "motion " << k;
  }
  EXPECT_EQ(culled.network_pairs, kept_pairs);
  EXPECT_EQ(full.network_pairs, static_cast<int64_t>(N) * K);
}

TEST(Culling, CpuAnswerIsTheDefinition) {
  const Scenario s = makeSetup(700, 9, 3);
  for (int threads : {1, 2}) {
    CpuEvaluator evaluator(Network::random(6, 64, 3, 21), CpuEvaluator::Precision::Fp32, threads);
    for (float cap : {0.02f, 0.1f, 0.3f}) expectCulledAnswer(evaluator, s, cap);
  }
}

TEST(Culling, FarCloudCostsNoNetworkWork) {
  Scenario s = makeSetup(300, 4, 4);
  s.points.col(0).array() += 10.0f;  // 10 m away from the arm
  CpuEvaluator evaluator(Network::random(6, 64, 3, 22), CpuEvaluator::Precision::Fp32, 2);
  EvaluateOptions o;
  o.bounds = &s.bounds;
  o.cap = 0.1f;
  const EvaluateResult r = evaluator.evaluate(s.points, s.rows, o);
  EXPECT_EQ(r.network_pairs, 0);
  for (const auto& m : r.motions) {
    EXPECT_EQ(m.distance, 0.1f);
    EXPECT_EQ(m.point, -1);
  }
}

TEST(Culling, EmptyBoundCullsNothing) {
  Scenario s = makeSetup(200, 3, 5);
  s.bounds[1] = SweptBoundMotion{};
  s.points.col(0).array() += 10.0f;
  CpuEvaluator evaluator(Network::random(6, 64, 3, 23), CpuEvaluator::Precision::Fp32, 1);
  EvaluateOptions o;
  o.bounds = &s.bounds;
  o.cap = 0.1f;
  EXPECT_EQ(evaluator.evaluate(s.points, s.rows, o).network_pairs, 200);
}

TEST(Culling, RejectsBadCullingOptions) {
  const Scenario s = makeSetup(50, 3, 6);
  CpuEvaluator evaluator(Network::random(6, 64, 3, 24), CpuEvaluator::Precision::Fp32, 1);
  std::vector<SweptBoundMotion> two(s.bounds.begin(), s.bounds.begin() + 2);
  EvaluateOptions o;
  o.bounds = &two;
  o.cap = 0.1f;
  EXPECT_THROW(evaluator.evaluate(s.points, s.rows, o), std::invalid_argument);
  o.bounds = &s.bounds;
  for (float cap : {0.0f, -1.0f, HUGE_VALF, std::nanf("")}) {
    o.cap = cap;
    EXPECT_THROW(evaluator.evaluate(s.points, s.rows, o), std::invalid_argument) << cap;
  }
  o.cap = 0.1f;
  EXPECT_NO_THROW(evaluator.evaluate(s.points, s.rows, o)) << "the evaluator stays usable";
}

}  // namespace
}  // namespace swept
