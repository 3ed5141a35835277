// GccNn and Gcc0: Algorithm 1's order of checks on hand-made cases, and a property test over
// random box scenes with honest, noisy and lying test-double evaluators: nothing is returned free
// unless the exact checker proves it, and GccNn finds a free motion exactly when Gcc0 does.
#include <cmath>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "swept/box_world.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/gcc_nn.hpp"

using namespace swept;

namespace {

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

Eigen::VectorXd randomQ(std::mt19937_64& rng) {
  Eigen::VectorXd q(kr6().dof());
  for (int i = 0; i < kr6().dof(); ++i)
    q[i] = std::uniform_real_distribution<double>(kr6().samplingLower()[i], kr6().samplingUpper()[i])(rng);
  return q;
}

Scene randomBoxes(std::mt19937_64& rng, int count) {
  std::uniform_real_distribution<double> xy(-1, 1), z(0, 1.5), side(0.01, 0.1), u(-1, 1);
  Scene s;
  for (int i = 0; i < count; ++i) {
    BoxObstacle b;
    b.size = Eigen::Vector3d(side(rng), side(rng), side(rng));
    b.X_WB.linear() = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().toRotationMatrix();
    b.X_WB.translation() = Eigen::Vector3d(xy(rng), xy(rng), z(rng));
    s.boxes.push_back(b);
  }
  return s;
}

// A test double: it knows every motion's true clearance (looked up by its row) and answers with
// the truth, noisy truth, or a lie. Lying evaluators are legitimate: GccNn must stay correct.
class ScriptedEvaluator final : public ClearanceEvaluator {
 public:
  enum class Kind { Truth, Noisy, Inverted, AllFree, AllBlocked, Random };
  ScriptedEvaluator(Kind kind, MotionBatch rows, std::vector<double> truth, uint64_t seed)
      : kind_(kind), rows_(std::move(rows)), truth_(std::move(truth)), rng_(seed) {}

  EvaluateResult evaluate(const PointCloud& points, const MotionBatch& motions, const EvaluateOptions&) override {
    EXPECT_GT(points.rows(), 0);
    EvaluateResult out;
    for (Eigen::Index r = 0; r < motions.rows(); ++r) {
      Eigen::Index k = 0;
      while (k < rows_.rows() && rows_.row(k) != motions.row(r)) ++k;
      EXPECT_LT(k, rows_.rows()) << "the evaluator was asked about a motion that is not in the set";
      const double t = truth_[k];
      double p = t;
      switch (kind_) {
        case Kind::Truth: break;
        case Kind::Noisy: p = t + std::normal_distribution<double>(0, 0.02)(rng_); break;
        case Kind::Inverted: p = -t; break;
        case Kind::AllFree: p = 1.0; break;
        case Kind::AllBlocked: p = -1.0; break;
        case Kind::Random: p = std::uniform_real_distribution<double>(-0.5, 0.5)(rng_); break;
      }
      out.motions.push_back({static_cast<float>(p), 0});
    }
    return out;
  }
  std::string name() const override { return "scripted test double"; }

 private:
  Kind kind_;
  MotionBatch rows_;
  std::vector<double> truth_;
  std::mt19937_64 rng_;
};

// GccNn as it runs the shipped bound-input model by default: per motion, culled with the network's
// own bound at the model's p99 allowance (37 mm), settled at the margin.
GccOptions settledOptions(const SweptBound& bound, double margin) {
  GccOptions options;
  options.network = NetworkCallMode::PerMotion;
  options.margin = margin;
  options.bound = &bound;
  options.input_bound = &bound;
  options.cull_allowance = 0.037;
  return options;
}

}  // namespace

TEST(Algorithm1, FirstLoopInOrderThenTheRestByDescendingPrediction) {
  const std::vector<float> predicted{-1.0f, 0.1f, 0.002f, 0.3f};
  const std::vector<int> order{0, 1, 2, 3};
  // Motion 3 is free: the first loop checks 1 (predicted free, is not), then 3.
  auto a = algorithm1(order, predicted, 0.005, [](int i) { return i == 3; });
  EXPECT_EQ(a.motion, 3);
  EXPECT_EQ(a.checked, (std::vector<int>{1, 3}));
  EXPECT_FALSE(a.second_loop);
  EXPECT_EQ(a.network_checks, 4);
  // Only motion 0 is free: the first loop checks 1 and 3, the second 2 (0.002) before 0 (-1).
  auto b = algorithm1(order, predicted, 0.005, [](int i) { return i == 0; });
  EXPECT_EQ(b.motion, 0);
  EXPECT_EQ(b.checked, (std::vector<int>{1, 3, 2, 0}));
  EXPECT_TRUE(b.second_loop);
  // None free: every motion is checked exactly once.
  auto c = algorithm1(order, predicted, 0.005, [](int) { return false; });
  EXPECT_FALSE(c.motion.has_value());
  EXPECT_EQ(c.exact_checks, 4);
  // The first loop stops as soon as it finds one: the paper's per-motion network count is 2.
  auto d = algorithm1(std::vector<int>{3, 2, 1, 0}, predicted, 0.005, [](int i) { return i == 3; });
  EXPECT_EQ(d.network_checks, 1);
  EXPECT_EQ(baselineInOrder(order, [](int i) { return i >= 2; }).checked, (std::vector<int>{0, 1, 2}));
  EXPECT_THROW(algorithm1(std::vector<int>{0, 1, 1, 3}, predicted, 0.005, [](int) { return false; }),
               std::invalid_argument);
}

// Settled first-loop predictions (upper bounds of the full ones at or below the margin): the second
// loop asks for full predictions best first, only as far as it goes, and checks in the order of
// sorting them all, ties in the given order. Checked against algorithm1 on the full predictions over
// random sets, with ties.
TEST(Algorithm1, SettledPredictionsGiveTheSameChecksAskingOnlyForTheFullOnesNeeded) {
  std::mt19937_64 rng(12);
  int asked_fewer = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + static_cast<int>(rng() % 12);
    std::vector<float> full(n), settled(n);
    for (int i = 0; i < n; ++i) {
      full[i] = 0.002f * static_cast<float>(static_cast<int>(rng() % 9) - 6);  // ties on a 2 mm grid
      // A settled value lies between the full one and the margin (5 mm); above it, it is the full one.
      // (A settled value is at or below the margin by construction: 0, 45 or 90 % of the way.)
      settled[i] = full[i] > 0.005f ? full[i] : full[i] + (0.005f - full[i]) * 0.45f * static_cast<float>(rng() % 3);
    }
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    const int free_one = static_cast<int>(rng() % (n + 1)) - 1;  // -1: none free
    const auto free = [&](int i) { return i == free_one; };
    int asked = 0;
    const GccOutcome a = algorithm1(order, full, 0.005, free);
    const GccOutcome b = algorithm1Settled(order, settled, 0.005, [&](int i) { ++asked; return full[i]; }, free);
    ASSERT_EQ(a.checked, b.checked) << "trial " << trial;
    EXPECT_EQ(a.motion, b.motion);
    EXPECT_EQ(b.full_predictions, asked);
    // algorithm1Lazy (sweptd's settled FindFirstFree): the same, with the first loop's predictions
    // asked for as it reaches them, each once, none after the first verified free motion.
    std::vector<int> predicted_order;
    const GccOutcome c = algorithm1Lazy(
        order, n, [&](int i) { predicted_order.push_back(i); return settled[i]; }, 0.005, free,
        [&](int i) { return full[i]; });
    ASSERT_EQ(c.checked, a.checked) << "trial " << trial;
    EXPECT_EQ(c.motion, a.motion);
    EXPECT_EQ(c.full_predictions, b.full_predictions);
    const size_t reached = c.second_loop ? order.size()
                                         : static_cast<size_t>(std::find(order.begin(), order.end(), *c.motion) - order.begin()) + 1;
    EXPECT_EQ(predicted_order, std::vector<int>(order.begin(), order.begin() + reached)) << "trial " << trial;
    int left = 0;
    for (int i = 0; i < n; ++i) left += !(full[i] > 0.005f);
    EXPECT_LE(asked, a.second_loop ? left : 0);
    asked_fewer += a.second_loop && asked < left;
  }
  EXPECT_GT(asked_fewer, 0) << "no trial stopped the second loop before every full prediction was asked for";
  EXPECT_THROW(algorithm1Lazy(std::vector<int>{0, 0}, 2, [](int) { return 0.0f; }, 0.005, [](int) { return false; }),
               std::invalid_argument);
  // A settled key (value + the heap's 1e-4 m rounding allowance) equal to another motion's full
  // value: the settled one is asked first, since its full value may tie and it comes first in the
  // order. Motion 0: settled 0, full 1e-4; motion 1: full 1e-4 (settled at its full value).
  const std::vector<float> full{1e-4f, 1e-4f}, settled{0.0f, 1e-4f};
  const std::vector<int> order{0, 1};
  const GccOutcome a = algorithm1(order, full, 0.005, [](int) { return false; });
  const GccOutcome b = algorithm1Settled(order, settled, 0.005, [&](int i) { return full[i]; }, [](int) { return false; });
  EXPECT_EQ(a.checked, (std::vector<int>{0, 1}));
  EXPECT_EQ(b.checked, a.checked);
}

// Witnessed motions wait at the end of the second loop, but they are still checked: a witnessed
// motion that is free after all (a cloud that shows more than the checker's geometry) is found, last.
TEST(Algorithm1, WitnessedMotionsAreCheckedLastButStillChecked) {
  const std::vector<int> order{0, 1, 2, 3};
  const std::vector<float> settled{0.001f, 0.004f, -0.02f, 0.003f};  // all at or below the margin
  const auto only3free = [](int i) { return i == 3; };
  const auto full = [&](int i) { return settled[i] - 0.001f; };
  // Motion 3, the only free one, has a witness: every other motion is checked before it.
  const GccOutcome a = algorithm1Settled(order, settled, 0.005, full, only3free, [](int i) { return i == 3; });
  ASSERT_TRUE(a.motion.has_value());
  EXPECT_EQ(*a.motion, 3);
  EXPECT_EQ(a.checked, (std::vector<int>{1, 0, 2, 3}));
  // Without witnesses: by descending prediction, 1 (0.003) then 3 (0.002).
  const GccOutcome b = algorithm1Settled(order, settled, 0.005, full, only3free);
  EXPECT_EQ(b.checked, (std::vector<int>{1, 3}));
  // The lazy form, as sweptd runs it, the same.
  const GccOutcome c = algorithm1Lazy(order, 4, [&](int i) { return settled[i]; }, 0.005, only3free, full,
                                      [](int i) { return i == 3; });
  EXPECT_EQ(c.checked, a.checked);
  // No motion free: every one checked, witnessed or not.
  const GccOutcome d = algorithm1Settled(order, settled, 0.005, full, [](int) { return false; }, [](int i) { return i < 2; });
  EXPECT_FALSE(d.motion.has_value());
  EXPECT_EQ(d.checked, (std::vector<int>{3, 2, 1, 0}));
}

// GccOptions::first_loop_slack: the first loop checks a motion whose prediction is above
// margin - slack, unless it has a witness; the second loop is unchanged.
TEST(Algorithm1, FirstLoopSlackChecksMotionsJustBelowTheMarginButNoWitnessedOne) {
  const std::vector<int> order{0, 1, 2, 3};
  const std::vector<float> predicted{-0.01f, 0.003f, 0.002f, 0.004f};  // all at or below the 5 mm margin
  const auto only2free = [](int i) { return i == 2; };
  const auto full = [&](int i) { return predicted[i]; };
  // Slack 0 (the paper's): nothing above the margin, so the second loop by descending prediction.
  const GccOutcome a = algorithm1Settled(order, predicted, 0.005, full, only2free);
  EXPECT_TRUE(a.second_loop);
  EXPECT_EQ(a.checked, (std::vector<int>{3, 1, 2}));
  // Slack 2.5 mm (threshold 2.5 mm): the first loop checks 1 (3 mm), then 3 (4 mm); 2 (2 mm) is below.
  const GccOutcome b = algorithm1Settled(order, predicted, 0.005, full, only2free, {}, 0.0025);
  EXPECT_TRUE(b.second_loop);
  EXPECT_EQ(b.checked, (std::vector<int>{1, 3, 2}));
  // Slack 5 mm (threshold 0): the first loop checks 1, then 2, which is free: no second loop.
  const GccOutcome c = algorithm1Settled(order, predicted, 0.005, full, only2free, {}, 0.005);
  EXPECT_FALSE(c.second_loop);
  ASSERT_TRUE(c.motion.has_value());
  EXPECT_EQ(*c.motion, 2);
  EXPECT_EQ(c.checked, (std::vector<int>{1, 2}));
  // A witnessed motion is not checked in the first loop, whatever the slack: 1 is witnessed here.
  const auto witnessed1 = [](int i) { return i == 1; };
  const GccOutcome d = algorithm1Settled(order, predicted, 0.005, full, only2free, witnessed1, 0.005);
  EXPECT_EQ(d.checked, (std::vector<int>{2}));
  // The lazy form, as sweptd runs it, the same; with no motion free every one is still checked.
  const GccOutcome e = algorithm1Lazy(order, 4, [&](int i) { return predicted[i]; }, 0.005, only2free, full, witnessed1, 0.005);
  EXPECT_EQ(e.checked, d.checked);
  const GccOutcome f = algorithm1Settled(order, predicted, 0.005, full, [](int) { return false; }, witnessed1, 0.005);
  EXPECT_FALSE(f.motion.has_value());
  EXPECT_EQ(f.checked, (std::vector<int>{2, 3, 0, 1}));
  for (const double bad : {-0.001, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(algorithm1Settled(order, predicted, 0.005, full, only2free, {}, bad), std::invalid_argument) << bad;
    EXPECT_THROW(algorithm1Lazy(order, 4, full, 0.005, only2free, {}, {}, bad), std::invalid_argument) << bad;
  }
}

TEST(GccNn, CompositeMotionsGiveOneNetworkRowPerSegment) {
  std::mt19937_64 rng(3);
  const Eigen::VectorXd a = randomQ(rng), b = randomQ(rng), c = randomQ(rng);
  const std::vector<Motion> motions{LinearMotion{a, b}, CompositeMotion{{LinearMotion{a, b}, LinearMotion{b, c}}}};
  std::vector<int> owner;
  const MotionBatch rows = networkRows(motions, owner);
  ASSERT_EQ(rows.rows(), 3);
  EXPECT_EQ(owner, (std::vector<int>{0, 1, 1}));
  EXPECT_TRUE(rows.row(2).head(6).isApprox(b.cast<float>().transpose()));
  EXPECT_TRUE(rows.row(2).tail(6).isApprox(c.cast<float>().transpose()));
  EXPECT_THROW(networkRows({}, owner), std::invalid_argument);
}

TEST(GccNn, NeverReturnsAMotionTheExactCheckerDidNotProveFreeWhateverTheNetworkSays) {
  // 3 random scenes x 10 motions (kept small: 2 CI cores); 14 boxes make roughly half of the
  // motions collide. The last scene also has a box around the robot's base, so no motion there is
  // free: both outcomes are exercised.
  std::mt19937_64 rng(99);
  const double margin = 0.005;
  PointCloud cloud(1, 3);
  cloud.setZero();
  int scenes_with_free = 0, scenes_without = 0;
  for (int scene = 0; scene < 3; ++scene) {
    Scene s = randomBoxes(rng, 14);
    if (scene == 2) s.boxes.push_back({Pose::Identity(), Eigen::Vector3d(0.3, 0.3, 0.1)});
    ExactChecker checker(kr6(), s);
    const Eigen::VectorXd start = randomQ(rng);
    std::vector<Motion> motions;
    for (int k = 0; k < 10; ++k) motions.push_back(LinearMotion{start, randomQ(rng)});
    // The truth, by the paper's check on every motion.
    std::vector<double> truth;
    std::vector<bool> free;
    for (const auto& m : motions) {
      const ExactResult r = checker.check(m, CheckMode::Discrete, margin);
      truth.push_back(*r.clearance);
      free.push_back(r.free);
    }
    const auto first_free = std::find(free.begin(), free.end(), true);
    const bool any_free = first_free != free.end();
    (any_free ? scenes_with_free : scenes_without)++;
    std::vector<int> owner;
    const MotionBatch rows = networkRows(motions, owner);

    GccOptions options;
    options.margin = margin;
    options.mode = CheckMode::Decision;
    const GccOutcome base = Gcc0(checker, options).run(motions);
    EXPECT_EQ(base.motion.has_value(), any_free);
    if (any_free) {
      EXPECT_EQ(*base.motion, first_free - free.begin()) << "Gcc0 returns the first free motion in order";
    }

    using K = ScriptedEvaluator::Kind;
    for (K kind : {K::Truth, K::Noisy, K::Inverted, K::AllFree, K::AllBlocked, K::Random}) {
      for (NetworkCallMode call : {NetworkCallMode::Batch, NetworkCallMode::PerMotion}) {
        ScriptedEvaluator net(kind, rows, truth, 1000 + scene);
        options.network = call;
        GccNn gcc(checker, net, options);
        const GccOutcome out = gcc.run(motions, cloud);
        const std::string what = "scene " + std::to_string(scene) + " evaluator kind " +
                                 std::to_string(static_cast<int>(kind)) + " " + toString(call);
        EXPECT_EQ(out.motion.has_value(), base.motion.has_value()) << what;
        if (out.motion) {
          EXPECT_TRUE(free[*out.motion]) << what;
          EXPECT_EQ(out.checked.back(), *out.motion) << what;
        }
        std::vector<int> sorted = out.checked;
        std::sort(sorted.begin(), sorted.end());
        EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "checked twice: " << what;
        EXPECT_EQ(out.exact_checks, static_cast<int>(out.checked.size()));
        if (!any_free) {
          EXPECT_EQ(out.exact_checks, 10) << what;
        }
        if (call == NetworkCallMode::Batch) {
          EXPECT_EQ(out.network_calls, 1);
          EXPECT_EQ(out.network_checks, 10);
        } else {
          EXPECT_EQ(out.network_calls, out.network_checks);
          EXPECT_LE(out.network_checks, 10);
        }
        if (kind == K::Truth && any_free) {
          // With the first-loop slack a motion in collision whose clearance lies in (margin -
          // slack, margin] is checked too: a perfect network needs one check more per such motion
          // before the first free one, and exactly one without the slack.
          const int ahead = static_cast<int>(std::count_if(motions.begin(), motions.end(), [&](const Motion& m) {
            const size_t k = &m - motions.data();
            return static_cast<long>(k) < first_free - free.begin() && truth[k] > margin - options.first_loop_slack;
          }));
          EXPECT_EQ(out.exact_checks, 1 + ahead) << "a perfect network needs one check, and one per motion in the slack";
          GccOptions paper = options;
          paper.first_loop_slack = 0;
          ScriptedEvaluator again(kind, rows, truth, 1000 + scene);
          EXPECT_EQ(GccNn(checker, again, paper).run(motions, cloud).exact_checks, 1) << "a perfect network needs one check";
        }
      }
    }
  }
  EXPECT_GT(scenes_with_free, 0);
  EXPECT_GT(scenes_without, 0);
}

// Culling inside GccNn (GccOptions::bound): with a real (random) network on the CPU and a cloud
// of box-surface points, the culled run offers every (point, row) pair, evaluates fewer, prepares
// the bounds once per call, and still returns only a motion the exact checker proved free, the
// same one as the run without culling whenever the two predictions agree on which motions pass
// the margin (here: checked directly). Inputs: 12 random boxes, 8 motions, fixed seeds.
TEST(GccNn, CullingSkipsFarPairsAndStillReturnsOnlyProvenFreeMotions) {
  std::mt19937_64 rng(5);
  Scene s = randomBoxes(rng, 12);
  ExactChecker checker(kr6(), s);
  PointCloud cloud(600, 3);
  std::uniform_real_distribution<float> u(-1.2f, 1.2f);
  for (int i = 0; i < cloud.rows(); ++i) cloud.row(i) << u(rng), u(rng), 0.6f + u(rng);
  const Eigen::VectorXd start = randomQ(rng);
  std::vector<Motion> motions;
  for (int k = 0; k < 8; ++k) motions.push_back(LinearMotion{start, randomQ(rng)});
  CpuEvaluator net(Network::random(6, 64, 3, 41), CpuEvaluator::Precision::Fp32, 1);
  const SweptBound bound(kr6(), SphereModel::build(kr6()));
  for (NetworkCallMode call : {NetworkCallMode::Batch, NetworkCallMode::PerMotion}) {
    GccOptions options;
    options.network = call;
    GccNn plain(checker, net, options);
    const GccOutcome a = plain.run(motions, cloud);
    options.bound = &bound;
    options.cull_allowance = 0.05;
    GccNn culled(checker, net, options);
    const GccOutcome b = culled.run(motions, cloud);
    EXPECT_EQ(b.offered_pairs, b.network_checks * cloud.rows());
    EXPECT_LT(b.network_pairs, b.offered_pairs) << toString(call);
    EXPECT_GT(b.bound_seconds, 0.0);
    EXPECT_EQ(a.bound_seconds, 0.0);
    EXPECT_EQ(a.network_pairs, a.offered_pairs);
    if (b.motion) {
      const ExactResult r = checker.check(motions[*b.motion], options.mode, options.margin);
      EXPECT_TRUE(r.free) << "culling must never let an unproven motion through";
    }
    EXPECT_EQ(a.motion.has_value(), b.motion.has_value()) << "a free motion exists or not, whatever the ordering";
    // A culled prediction is min(cap, the network over the kept points): never above the cap
    // (motions the per-motion loop never reached keep +infinity).
    for (size_t k = 0; k < motions.size(); ++k)
      if (std::isfinite(culled.predictions()[k])) {
        EXPECT_LE(culled.predictions()[k], options.margin + options.cull_allowance + 1e-6f);
      }
  }
  GccOptions bad;
  bad.bound = &bound;
  bad.cull_allowance = 0;
  EXPECT_THROW(GccNn refused(checker, net, bad), std::invalid_argument);
}

// A network that takes the bound as an input (issue 12): GccNn gives every call its rows' bounds
// from GccOptions::input_bound, culled or not, and its predictions are the evaluator's on those
// bounds; culling and the input must share one bound.
TEST(GccNn, BoundInputNetworksGetTheirRowsBoundsCulledOrNot) {
  std::mt19937_64 rng(6);
  Scene s = randomBoxes(rng, 8);
  ExactChecker checker(kr6(), s);
  PointCloud cloud(300, 3);
  std::uniform_real_distribution<float> u(-1.2f, 1.2f);
  for (int i = 0; i < cloud.rows(); ++i) cloud.row(i) << u(rng), u(rng), 0.6f + u(rng);
  std::vector<Motion> motions;
  for (int k = 0; k < 6; ++k) motions.push_back(LinearMotion{randomQ(rng), randomQ(rng)});
  BoundInput settings;
  settings.clamp = 0.3;
  CpuEvaluator net(Network::random(6, 32, 2, 42, settings), CpuEvaluator::Precision::Fp32, 1);
  const SweptBound bound = SweptBound::forNetwork(kr6(), settings);
  std::vector<int> owner;
  const MotionBatch rows = networkRows(motions, owner);
  const std::vector<SweptBoundMotion> bounds = bound.prepareRows(motions);
  GccOptions options;
  GccNn without(checker, net, options);
  EXPECT_THROW(without.run(motions, cloud), std::invalid_argument) << "no bound for a bound-input network";
  options.input_bound = &bound;
  GccNn unculled(checker, net, options);
  unculled.run(motions, cloud);
  EvaluateOptions eo;
  eo.bounds = &bounds;
  const EvaluateResult direct = net.evaluate(cloud, rows, eo);
  for (size_t k = 0; k < motions.size(); ++k) EXPECT_EQ(unculled.predictions()[k], direct.motions[k].distance) << k;
  options.bound = &bound;
  options.cull_allowance = 0.05;
  GccNn culled(checker, net, options);
  const GccOutcome c = culled.run(motions, cloud);
  EXPECT_LT(c.network_pairs, c.offered_pairs);
  eo.cap = static_cast<float>(options.margin + options.cull_allowance);
  const EvaluateResult direct_culled = net.evaluate(cloud, rows, eo);
  for (size_t k = 0; k < motions.size(); ++k) EXPECT_EQ(culled.predictions()[k], direct_culled.motions[k].distance) << k;
  const SweptBound other(kr6(), SphereModel::build(kr6()));
  options.bound = &other;
  EXPECT_THROW(GccNn two(checker, net, options), std::invalid_argument);
}

// Settling (GccOptions::settle, EvaluateOptions::settle_below): the first loop's calls only ask
// whether a prediction is above the margin, so they may stop at the first point below it. Run on
// box worlds with the shipped bound-input model, GccNn must make the same exact checks in the same
// order as with every prediction in full, the second loop included (it orders by full predictions,
// asked for again), for fewer network pairs. Margins 5 mm (the paper's) and 0.1 m (few motions free:
// the second loop is reached); linear motions and composites of two (two rows each).
TEST(GccNn, SettlingAtTheMarginMakesTheSameExactChecksInTheSameOrder) {
  Network net = Network::load(SWEPT_ASSETS_DIR "/models/kr6r900_linear_bound.safetensors");
  const SweptBound bound = SweptBound::forNetwork(kr6(), *net.bound_input);
  CpuEvaluator evaluator(std::move(net), CpuEvaluator::Precision::Fp32, 1);
  int runs = 0, second_loops = 0;
  int64_t settled_pairs = 0, full_pairs = 0;
  for (const uint64_t seed : {1, 2, 3}) {
    BoxWorldOptions world;
    world.goals = 16;
    const BoxWorld w = makeBoxWorld(kr6(), seed, world);
    ExactChecker checker(kr6(), w.scene);
    // The box world's linear motions, and composites of two of them (start -> goal k -> goal k+1:
    // two network rows per motion, each settled on its own).
    std::vector<Motion> composites;
    for (size_t k = 0; k + 1 < w.motions.size(); k += 2) {
      const auto& a = std::get<LinearMotion>(w.motions[k]);
      const auto& b = std::get<LinearMotion>(w.motions[k + 1]);
      CompositeMotion c;
      c.segments.push_back(LinearMotion{a.q0, a.q1});
      c.segments.push_back(LinearMotion{a.q1, b.q1});
      composites.push_back(c);
    }
    for (const auto& [margin, motions] : {std::pair<double, const std::vector<Motion>*>{0.005, &w.motions},
                                          {0.1, &w.motions}, {0.005, &composites}})
    for (const double slack : {0.0, GccOptions{}.first_loop_slack}) {
      SCOPED_TRACE("box world " + std::to_string(seed) + ", margin " + std::to_string(margin) +
                   (motions == &composites ? ", composite motions" : ", linear motions") + ", first-loop slack " +
                   std::to_string(slack));
      GccOptions options = settledOptions(bound, margin);
      options.first_loop_slack = slack;
      options.settle = false;
      GccNn full(checker, evaluator, options);
      const GccOutcome a = full.run(*motions, w.scene.points);
      options.settle = true;
      options.lookahead = 1;
      GccNn settled(checker, evaluator, options);
      const GccOutcome b = settled.run(*motions, w.scene.points);
      EXPECT_EQ(a.checked, b.checked);
      EXPECT_EQ(a.motion, b.motion);
      EXPECT_EQ(a.second_loop, b.second_loop);
      // Look-ahead: the same predictions of every motion both runs predicted, the same exact checks,
      // fewer calls.
      for (const int lookahead : {2, 3}) {
        options.lookahead = lookahead;
        GccNn ahead(checker, evaluator, options);
        const GccOutcome c = ahead.run(*motions, w.scene.points);
        EXPECT_EQ(c.checked, b.checked) << "look-ahead " << lookahead;
        EXPECT_EQ(c.motion, b.motion) << "look-ahead " << lookahead;
        EXPECT_EQ(c.second_loop, b.second_loop) << "look-ahead " << lookahead;
        EXPECT_GE(c.network_checks, b.network_checks) << "look-ahead " << lookahead;
        EXPECT_LE(c.network_calls, b.network_calls) << "look-ahead " << lookahead;
        for (size_t k = 0; k < motions->size(); ++k)
          if (std::isfinite(settled.predictions()[k])) {
            EXPECT_EQ(ahead.predictions()[k], settled.predictions()[k]) << "look-ahead " << lookahead << " motion " << k;
          }
      }
      options.lookahead = 0;
      EXPECT_THROW(GccNn(checker, evaluator, options), std::invalid_argument);
      ++runs;
      second_loops += b.second_loop;
      // Pairs at the margin itself: with the slack the second loop's full predictions of the motions
      // settled just below the margin can outweigh what settling saved on these small scenes.
      if (slack == 0) {
        settled_pairs += b.network_pairs;
        full_pairs += a.network_pairs;
      }
      // A motion predicted above the first loop's threshold was predicted in full.
      for (size_t k = 0; k < motions->size(); ++k)
        if (settled.predictions()[k] > margin - slack && std::isfinite(settled.predictions()[k])) {
          EXPECT_NEAR(settled.predictions()[k], full.predictions()[k], 1e-5f) << "motion " << k;
        }
    }
  }
  EXPECT_GT(second_loops, 0) << "no run reached the second loop: the test does not cover it";
  EXPECT_LT(second_loops, runs);
  EXPECT_LT(settled_pairs, full_pairs);
}

// Collision witnesses (GccOptions::witness): a motion with one is never free (the cloud samples the
// boxes' surfaces), so sparing it the network changes no answer's safety: GccNn still returns only
// motions the exact checker proves free, finds one exactly when Gcc0 does, makes the same checks
// with every look-ahead, and needs fewer network calls than without the witnesses.
TEST(GccNn, CollisionWitnessesSpareNetworkCallsAndChangeNoAnswersSafety) {
  Network net = Network::load(SWEPT_ASSETS_DIR "/models/kr6r900_linear_bound.safetensors");
  const SweptBound bound = SweptBound::forNetwork(kr6(), *net.bound_input);
  CpuEvaluator evaluator(std::move(net), CpuEvaluator::Precision::Fp32, 1);
  const CollisionWitness witness = CollisionWitness::build(kr6());
  int witnessed = 0, network_with = 0, network_without = 0, second_loops = 0, slack_changed = 0, checked_witnessed = 0;
  for (const uint64_t seed : {1, 2, 3, 4}) {
    BoxWorldOptions world;
    world.goals = 24;
    const BoxWorld w = makeBoxWorld(kr6(), seed, world);
    ExactChecker checker(kr6(), w.scene);
    for (const double margin : {0.005, 0.1}) {
      SCOPED_TRACE("box world " + std::to_string(seed) + ", margin " + std::to_string(margin));
      // Every motion with a witness collides at the margin (the exact checker's verdict).
      const auto grid = witness.index(w.scene.points);
      const auto query = witness.query(margin);
      CollisionWitness::Workspace ws(kr6());
      for (size_t k = 0; k < w.motions.size(); ++k)
        if (witness.find(w.motions[k], grid, query, ws) <= margin) {
          EXPECT_FALSE(checker.check(w.motions[k], CheckMode::Discrete, margin).free) << "motion " << k;
        }
      GccOptions options = settledOptions(bound, margin);
      options.lookahead = 1;
      const GccOutcome plain = GccNn(checker, evaluator, options).run(w.motions, w.scene.points);
      options.witness = &witness;
      GccNn with(checker, evaluator, options);
      const GccOutcome a = with.run(w.motions, w.scene.points);
      const GccOutcome base = Gcc0(checker, options).run(w.motions);
      EXPECT_EQ(a.motion.has_value(), base.motion.has_value());
      if (a.motion) {
        EXPECT_TRUE(checker.check(w.motions[*a.motion], CheckMode::Discrete, margin).free);
      }
      for (const int lookahead : {2, 3}) {
        options.lookahead = lookahead;
        const GccOutcome c = GccNn(checker, evaluator, options).run(w.motions, w.scene.points);
        EXPECT_EQ(c.checked, a.checked) << "look-ahead " << lookahead;
        EXPECT_EQ(c.motion, a.motion) << "look-ahead " << lookahead;
      }
      // A motion with a witness at the margin is never checked in the first loop and waits at the end
      // of the second: in the checks, no motion without one follows a witnessed one. Also with a wide
      // slack (50 mm), which puts the first loop's threshold below most witnesses' values.
      for (const double slack : {GccOptions{}.first_loop_slack, 0.05}) {
        options.first_loop_slack = slack;
        const GccOutcome o = GccNn(checker, evaluator, options).run(w.motions, w.scene.points);
        EXPECT_EQ(o.motion.has_value(), base.motion.has_value()) << "slack " << slack;
        bool seen_witnessed = false;
        for (const int k : o.checked) {
          const bool has = witness.find(w.motions[k], grid, query, ws) <= margin;
          EXPECT_FALSE(seen_witnessed && !has)
              << "slack " << slack << ": motion " << k << " without a witness checked after a witnessed one";
          seen_witnessed |= has;
          checked_witnessed += has;
        }
      }
      options.first_loop_slack = GccOptions{}.first_loop_slack;
      // The paper's first loop (no slack): as safe, the same found-or-not; the slack changes which
      // motions are checked when in some runs.
      options.lookahead = 1;
      options.first_loop_slack = 0;
      const GccOutcome paper = GccNn(checker, evaluator, options).run(w.motions, w.scene.points);
      options.first_loop_slack = GccOptions{}.first_loop_slack;
      EXPECT_EQ(paper.motion.has_value(), base.motion.has_value());
      if (paper.motion) {
        EXPECT_TRUE(checker.check(w.motions[*paper.motion], CheckMode::Discrete, margin).free);
      }
      slack_changed += paper.checked != a.checked;
      witnessed += a.witnessed;
      network_with += a.network_checks;
      network_without += plain.network_checks;
      second_loops += a.second_loop;
      EXPECT_GT(a.witness_seconds, 0);
    }
  }
  EXPECT_GT(witnessed, 0) << "no motion had a witness: the test does not cover them";
  EXPECT_LT(network_with, network_without);
  EXPECT_GT(second_loops, 0) << "no run reached the second loop, where witnessed motions go last";
  EXPECT_GT(slack_changed, 0) << "the first-loop slack changed no run: the test does not cover it";
  EXPECT_GT(checked_witnessed, 0) << "no witnessed motion was checked: the order test does not cover them";
  {
    // A cloud too spread out for the witness's 3 cm grid (coarsened) and a margin above 1 m: GccNn
    // runs, without witnesses for that cloud.
    BoxWorldOptions world;
    world.goals = 6;
    const BoxWorld w = makeBoxWorld(kr6(), 5, world);
    ExactChecker checker(kr6(), w.scene);
    PointCloud spread = w.scene.points;
    spread(0, 0) += 20.0f;
    spread(1, 1) -= 20.0f;
    spread(2, 2) += 20.0f;
    GccOptions options = settledOptions(bound, 0.005);
    options.witness = &witness;
    const GccOutcome g = GccNn(checker, evaluator, options).run(w.motions, spread);
    EXPECT_EQ(g.witnessed, 0);
    if (g.motion) {
      EXPECT_TRUE(checker.check(w.motions[*g.motion], CheckMode::Discrete, options.margin).free);
    }
    options.margin = 1.5;
    EXPECT_NO_THROW(GccNn(checker, evaluator, options).run(w.motions, w.scene.points));
  }
  // A witness of another robot is refused.
  const RobotModel gripper = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  const CollisionWitness other = CollisionWitness::build(gripper);
  GccOptions bad;
  bad.bound = &bound;
  bad.witness = &other;
  BoxWorldOptions world;
  world.goals = 2;
  ExactChecker checker(kr6(), makeBoxWorld(kr6(), 1, world).scene);
  EXPECT_THROW(GccNn(checker, evaluator, bad), std::invalid_argument);
  GccOptions negative;
  negative.first_loop_slack = -0.001;
  EXPECT_THROW(GccNn(checker, evaluator, negative), std::invalid_argument);
}
