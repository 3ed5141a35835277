// Networks that take the swept-sphere bound as an input (swept/network.hpp, "Bound input"; issue 12).
// CpuEvaluator is checked against the double-precision oracle evaluateReference, fed with the b that
// the definition says: b = min(SweptBound::lowerBound(row's bound, x), clamp), computed here pair by
// pair; with culling on top, the kept pairs are those with LB < cap and the rest read cap. The file
// format round-trips the bound settings and refuses broken ones by name.
// Inputs: random 3x32 networks for the KR6 with the bound as base and as feature only, points near
// and far from the arm, linear motions (one without a bound), fixed seeds.
#include <cmath>
#include <cstdio>
#include <fstream>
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

BoundInput settings(bool base) {
  BoundInput b;
  b.sphere_cell = 0.07;
  b.max_step = 0.1;
  b.chunk = 8;
  b.clamp = 0.6;
  b.base = base;
  return b;
}

struct Scenario {
  PointCloud points;
  MotionBatch rows;
  std::vector<SweptBoundMotion> bounds;
};

Scenario makeScenario(int n_points, int n_motions, uint64_t seed, const SweptBound& bound) {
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
  std::vector<Motion> motions;
  for (int k = 0; k < n_motions; ++k) motions.push_back(LinearMotion{q(), q()});
  s.rows.resize(n_motions, 12);
  for (int k = 0; k < n_motions; ++k) {
    const auto& m = std::get<LinearMotion>(motions[k]);
    s.rows.row(k) << m.q0.cast<float>().transpose(), m.q1.cast<float>().transpose();
  }
  s.bounds = bound.prepareRows(motions);
  return s;
}

const SweptBound& kr6Bound() {
  static const SweptBound b = SweptBound::forNetwork(kr6(), settings(true));
  return b;
}

// The oracle's distance for pair (k, i), with b from the definition.
double oracle(const Network& net, const Scenario& s, int k, int i) {
  const float clamp = static_cast<float>(net.bound_input->clamp);
  const float b = std::min(SweptBound::lowerBound(s.bounds[k], &s.points(i, 0), clamp), clamp);
  const Eigen::VectorXd q0 = s.rows.row(k).head(6).transpose().cast<double>();
  const Eigen::VectorXd q1 = s.rows.row(k).tail(6).transpose().cast<double>();
  return evaluateReference(net, s.points.row(i).transpose().cast<double>(), b, q0, q1);
}

class BoundInputEvaluator : public ::testing::TestWithParam<bool> {};

TEST_P(BoundInputEvaluator, MatchesTheOracleWithTheDefinitionsBound) {
  const Network net = Network::random(6, 32, 3, 71, settings(GetParam()));
  const Scenario s = makeScenario(300, 5, 9, kr6Bound());
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &s.bounds;  // cap +infinity: bounds as input only
  const EvaluateResult r = evaluator.evaluate(s.points, s.rows, o);
  ASSERT_EQ(r.network_pairs, 300 * 5);
  const int N = 300;
  for (int k = 0; k < 5; ++k) {
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < N; ++i) {
      const double ref = oracle(net, s, k, i);
      best = std::min(best, ref);
      ASSERT_NEAR(r.all[k * N + i], ref, 1e-4 * std::max(1.0, std::abs(ref))) << "motion " << k << " point " << i;
    }
    EXPECT_NEAR(r.motions[k].distance, best, 1e-4 * std::max(1.0, std::abs(best))) << "motion " << k;
  }
}

TEST_P(BoundInputEvaluator, CullingKeepsExactlyThePairsBelowTheCap) {
  const Network net = Network::random(6, 32, 3, 72, settings(GetParam()));
  const Scenario s = makeScenario(400, 4, 10, kr6Bound());
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
  const int N = 400;
  for (const float cap : {0.05f, 0.3f, 2.0f}) {  // below the clamp, and above it
    EvaluateOptions o;
    o.all_distances = true;
    o.bounds = &s.bounds;
    o.cap = cap;
    const EvaluateResult r = evaluator.evaluate(s.points, s.rows, o);
    int64_t kept = 0;
    for (int k = 0; k < 4; ++k) {
      double best = cap;
      for (int i = 0; i < N; ++i) {
        const float lb = SweptBound::lowerBound(s.bounds[k], &s.points(i, 0), 10.0f);
        if (lb >= cap) {
          ASSERT_EQ(r.all[k * N + i], cap) << "a culled pair reads the cap";
          continue;
        }
        ++kept;
        const double ref = oracle(net, s, k, i);
        best = std::min(best, ref);
        ASSERT_NEAR(r.all[k * N + i], ref, 1e-4 * std::max(1.0, std::abs(ref))) << "cap " << cap;
      }
      EXPECT_NEAR(r.motions[k].distance, std::min<double>(best, cap), 1e-4 * std::max(1.0, std::abs(best)));
    }
    EXPECT_EQ(r.network_pairs, kept) << "cap " << cap;
  }
}

TEST_P(BoundInputEvaluator, Bf16StaysCloseToFp32) {
  if (!CpuEvaluator::bf16Supported()) GTEST_SKIP() << "no AVX512_BF16 on this CPU";
  const Network net = Network::random(6, 32, 3, 73, settings(GetParam()));
  const Scenario s = makeScenario(200, 3, 11, kr6Bound());
  CpuEvaluator fp32(net, CpuEvaluator::Precision::Fp32, 2), bf16(net, CpuEvaluator::Precision::Bf16, 2);
  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &s.bounds;
  const EvaluateResult a = fp32.evaluate(s.points, s.rows, o), b = bf16.evaluate(s.points, s.rows, o);
  double scale = 0, worst = 0;
  for (size_t e = 0; e < a.all.size(); ++e) {
    scale = std::max(scale, std::abs(double(a.all[e])));
    worst = std::max(worst, std::abs(double(a.all[e]) - b.all[e]));
  }
  EXPECT_LT(worst, 0.02 * scale);  // bf16's 8 significant bits in the GEMM inputs
}

INSTANTIATE_TEST_SUITE_P(BaseAndFeature, BoundInputEvaluator, ::testing::Values(true, false),
                         [](const auto& info) { return info.param ? "Base" : "FeatureOnly"; });

TEST(BoundInput, FieldsOutOfRangeAreNamed) {
  // A 1e-7 m sphere cell in a model file took 13 s and 2 GB before std::bad_alloc.
  EXPECT_EQ(swept::BoundInput{}.problem(), "");
  swept::BoundInput b;
  b.sphere_cell = 1e-7;
  EXPECT_EQ(b.problem(), "sphere_cell: expected 0.001 to 10 m, got 1e-07");
  b = {};
  b.max_step = std::nan("");
  EXPECT_EQ(b.problem(), "max_step: expected 0.001 to 10 m, got nan");
  b = {};
  b.chunk = 0;
  EXPECT_EQ(b.problem(), "chunk: expected 1 to 4096 sub-steps, got 0");
  b = {};
  b.clamp = std::nan("");
  EXPECT_EQ(b.problem(), "clamp_m: expected more than 0 and at most 100 m, got nan");
}

TEST(BoundInput, AMotionWithoutABoundIsPredictedInCollision) {
  const Network net = Network::random(6, 32, 2, 74, settings(true));
  Scenario s = makeScenario(50, 3, 12, kr6Bound());
  s.bounds[1] = SweptBoundMotion{};  // an infeasible row: no bound, so no input for the network
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
  EvaluateOptions o;
  o.all_distances = true;
  o.bounds = &s.bounds;
  const EvaluateResult r = evaluator.evaluate(s.points, s.rows, o);
  EXPECT_EQ(r.motions[1].distance, -std::numeric_limits<float>::infinity());
  EXPECT_EQ(r.motions[1].point, -1);
  EXPECT_EQ(r.network_pairs, 2 * 50);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(r.all[50 + i], -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isfinite(r.motions[0].distance) && std::isfinite(r.motions[2].distance));
}

TEST(BoundInput, EvaluateWithoutBoundsIsRefusedByName) {
  const Network net = Network::random(6, 16, 1, 75, settings(true));
  const Scenario s = makeScenario(10, 2, 13, kr6Bound());
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 1);
  try {
    evaluator.evaluate(s.points, s.rows);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("swept-sphere bound as an input"), std::string::npos) << e.what();
  }
  EvaluateOptions o;
  o.bounds = &s.bounds;
  o.cap = -1;
  EXPECT_THROW(evaluator.evaluate(s.points, s.rows, o), std::invalid_argument);
  EXPECT_THROW(evaluateReference(net, Eigen::Vector3d::Zero(), Eigen::VectorXd::Zero(6), Eigen::VectorXd::Zero(6)),
               std::invalid_argument);
  const Network plain = Network::random(6, 16, 1, 76);
  EXPECT_THROW(evaluateReference(plain, Eigen::Vector3d::Zero(), 0.1, Eigen::VectorXd::Zero(6), Eigen::VectorXd::Zero(6)),
               std::invalid_argument);
}

TEST(BoundInput, NetworkBoundIsTheOneItsSettingsName) {
  const SweptBound& b = kr6Bound();
  EXPECT_TRUE(b.matches(settings(true)));
  BoundInput other = settings(true);
  other.sphere_cell = 0.05;
  EXPECT_FALSE(b.matches(other));
  EXPECT_EQ(b.options().max_step, 0.1);
  EXPECT_EQ(b.spheres().options().cell, 0.07);
}

std::string tempPath(const std::string& name) { return ::testing::TempDir() + "/" + name; }

TEST(BoundInputFile, RoundTripsItsSettingsAndWeights) {
  Network net = Network::random(6, 24, 2, 77, settings(false));
  net.info.robot = "kr6r900";
  net.info.robot_hash = kr6().urdfHash();
  const std::string path = tempPath("bound-net.safetensors");
  net.save(path);
  const Network back = Network::load(path);
  ASSERT_TRUE(back.bound_input.has_value());
  EXPECT_EQ(*back.bound_input, *net.bound_input);
  EXPECT_EQ(back.inputDim(), 16);
  EXPECT_TRUE(back.input.weight.isApprox(net.input.weight));
  EXPECT_TRUE(back.block[1].weight.isApprox(net.block[1].weight));
  const Network plain = Network::random(6, 8, 1, 78);
  plain.save(tempPath("plain-net.safetensors"));
  EXPECT_FALSE(Network::load(tempPath("plain-net.safetensors")).bound_input.has_value());
}

// Rewrites one metadata value of a saved file (same length or not: the header is rebuilt).
void rewriteMeta(const std::string& in, const std::string& out, const std::string& from, const std::string& to) {
  std::ifstream f(in, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(f)), {});
  uint64_t len;
  std::memcpy(&len, bytes.data(), 8);
  std::string header = bytes.substr(8, len), data = bytes.substr(8 + len);
  const size_t at = header.find(from);
  ASSERT_NE(at, std::string::npos) << from;
  header.replace(at, from.size(), to);
  while ((8 + header.size()) % 8) header.push_back(' ');
  len = header.size();
  std::ofstream o(out, std::ios::binary);
  o.write(reinterpret_cast<const char*>(&len), 8);
  o << header << data;
}

TEST(BoundInputFile, BrokenSettingsAreRefusedByName) {
  Network net = Network::random(6, 8, 1, 79, settings(true));
  const std::string path = tempPath("bound-broken.safetensors");
  net.save(path);
  struct Case {
    std::string from, to, message;
  };
  const std::vector<Case> cases = {
      {"\\\"chunk\\\":8", "\\\"chunks\\\":8", "bound_input"},
      {"\\\"clamp_m\\\":0.6", "\\\"clamp_m\\\":-0.6", "clamp_m"},
      {"x,y,z,b,q0", "x,y,z,q0", "input_layout"},
      {"\"format_version\":\"2\"", "\"format_version\":\"3\"", "format_version"},
  };
  for (const Case& c : cases) {
    const std::string broken = tempPath("bound-broken-case.safetensors");
    rewriteMeta(path, broken, c.from, c.to);
    try {
      Network::load(broken);
      ADD_FAILURE() << "loaded a file with " << c.to;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(c.message), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace swept

namespace swept {
namespace {

// The full query of a far point starts from the spheres of its nearest group capsule (seedBest in
// swept_bound.cpp) instead of from the cap: the result must be the pruned search's minimum all the
// same. Checked against the minimum over every sphere capsule by brute force, near and far: equal
// to the float for nearly every point, never below it.
TEST(BoundInput, SeededFullQueryFindsTheMinimumOverEverySphereCapsule) {
  const Scenario s = makeScenario(1500, 3, 16, kr6Bound());
  int far = 0, equal = 0, total = 0;
  for (int k = 0; k < 3; ++k) {
    const SweptBoundMotion& m = s.bounds[k];
    for (int i = 0; i < 1500; ++i) {
      float brute = std::numeric_limits<float>::infinity();
      for (size_t c = 0; c < m.sphere_capsules.size() / 8; ++c) {
        const float* cap = &m.sphere_capsules[8 * c];
        const Eigen::Vector3f a(cap[0], cap[1], cap[2]), b(cap[4], cap[5], cap[6]), p = s.points.row(i).transpose();
        const float t = std::clamp((p - a).dot(b - a) / std::max((b - a).squaredNorm(), 1e-30f), 0.0f, 1.0f);
        brute = std::min(brute, (p - a - t * (b - a)).norm() - cap[3]);
      }
      if (!(brute > 0)) continue;  // inside a capsule the bound says nothing
      const float lb = SweptBound::lowerBound(m, &s.points(i, 0), 10.0f);
      ++total;
      far += brute > 0.3f;
      equal += std::abs(lb - brute) <= 1e-6f;
      // The search returns the minimum over the sphere capsules it did not prune: never below the
      // brute-force minimum, and above it only where a coarser capsule (which bounds the swept
      // spheres, not the finer capsules) pruned one by a hair (seen: 0.18 mm, 1 point in 4,500).
      EXPECT_GE(lb, brute - 1e-6f) << "motion " << k << " point " << i;
      EXPECT_LE(lb - brute, 1e-3f) << "motion " << k << " point " << i;
    }
  }
  EXPECT_GT(far, 300);
  EXPECT_GE(equal, total * 99 / 100) << equal << " of " << total << " equal to the float";
}

}  // namespace
}  // namespace swept
