// ServiceCore without DDS: its validation and error paths called directly (every bad input an
// answer naming the field, never an exception), and its answers against independent references:
// Evaluate against the CPU evaluator on networkRows, FindFirstFree against the library's GccNn
// with its own ExactChecker, and several threads at once against one thread.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "../../support/kr6_fixture.hpp"
#include "service_core.hpp"
#include "swept/collision_witness.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/exact_checker.hpp"
#include "swept/gcc_nn.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"
#include "swept/sphere_model.hpp"
#include "swept/swept_bound.hpp"

namespace fs = std::filesystem;
using namespace swept;
using namespace swept::service;

namespace {

using test::kr6;
using test::kUrdf;

fs::path testDir() { return test::scratchDir("swept_service_core"); }

Network randomNetwork(const std::string& type, uint64_t seed) {
  Network net = Network::random(kr6().dof(), 16, 1, seed);
  net.info.robot = kr6().name();
  net.info.robot_hash = kr6().urdfHash();
  net.info.motion_type = type;
  return net;
}

std::string networkFile(const std::string& type, uint64_t seed) {
  const fs::path p = testDir() / (type + std::to_string(seed) + ".safetensors");
  if (!fs::exists(p)) randomNetwork(type, seed).save(p.string());
  return p.string();
}

DaemonConfig config(int workers = 1) {
  DaemonConfig c;
  c.models = {{"lin", networkFile("linear", 21), kUrdf}, {"spl", networkFile("spline", 22), kUrdf}};
  c.backend = "cpu";
  c.cpu_threads = 1;
  c.workers = workers;
  c.limits.motions_per_request = 16;
  c.limits.segments_per_motion = 3;
  c.exact.steps = 40;
  return c;
}

ServiceCore& core() {
  static ServiceCore c(config());
  return c;
}

std::vector<double> zeros() { return std::vector<double>(6, 0.0); }

MotionSpec linear(std::vector<double> q0, std::vector<double> q1) {
  MotionSpec m;
  m.type = MotionType::Linear;
  m.segments.push_back({MotionType::Linear, std::move(q0), std::move(q1)});
  return m;
}

std::vector<double> randomQ(std::mt19937_64& rng) {
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  std::vector<double> q(6);
  for (int j = 0; j < 6; ++j) q[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
  return q;
}

SceneSpec boxScene() {
  SceneSpec s;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int i = 0; i < 300; ++i) s.points.insert(s.points.end(), {u(rng), u(rng), 0.6f + 0.6f * u(rng)});
  for (int i = 0; i < 4; ++i) {
    SceneBoxSpec b;
    b.X_WG.position = {0.6 * std::cos(i * 1.6), 0.6 * std::sin(i * 1.6), 0.3 + 0.1 * i};
    b.size = {0.15, 0.15, 0.3};
    s.boxes.push_back(b);
  }
  return s;
}

// The boxes of a scene spec as the library's Scene, for a reference checker of the same boxes.
Scene boxesOf(const SceneSpec& spec) {
  Scene scene;
  for (const auto& b : spec.boxes) {
    BoxObstacle o;
    o.size = Eigen::Vector3d(b.size[0], b.size[1], b.size[2]);
    o.X_WB.translation() = Eigen::Vector3d(b.X_WG.position[0], b.X_WG.position[1], b.X_WG.position[2]);
    scene.boxes.push_back(o);
  }
  return scene;
}

const std::string& boxSceneId() {
  static const std::string id = [] {
    const Status st = std::get<SceneAnswer>(core().handle("me", SceneCall{"boxes", SceneOp::Upload, boxScene()})).status;
    EXPECT_TRUE(st.ok()) << st.message;
    return std::string("boxes");
  }();
  return id;
}

Status statusOfCall(const Call& call, const std::string& client = "me") { return statusOf(core().handle(client, call)); }

EvaluateCall evaluateCall(std::vector<MotionSpec> motions, std::string model = "") {
  EvaluateCall c;
  c.scene_id = boxSceneId();
  c.model = std::move(model);
  c.motions = std::move(motions);
  return c;
}

void expectRefused(const Call& call, StatusCode code, std::initializer_list<const char*> parts) {
  const Status st = statusOfCall(call);
  EXPECT_EQ(st.code, code) << toString(st.code) << ": " << st.message;
  for (const char* part : parts) EXPECT_NE(st.message.find(part), std::string::npos) << part << " not in: " << st.message;
}

}  // namespace

TEST(ServiceCoreValidation, EveryBadMotionIsRefusedNamingTheField) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  expectRefused(evaluateCall({}), StatusCode::InvalidArgument, {"motions: expected at least 1 motion"});
  expectRefused(evaluateCall(std::vector<MotionSpec>(17, linear(zeros(), zeros()))), StatusCode::ResourceExhausted,
                {"at most 16", "limits.motions_per_request", "got 17"});
  expectRefused(evaluateCall({linear(zeros(), zeros()), linear({0, 0, 0}, zeros())}), StatusCode::InvalidArgument,
                {"motion 1: q0: expected 6 joint values", "got 3"});
  expectRefused(evaluateCall({linear(zeros(), {0, 0, nan, 0, 0, 0})}), StatusCode::InvalidArgument,
                {"motion 0: q1[2] (joint_a3): expected a finite value"});
  expectRefused(evaluateCall({linear(zeros(), {0, 0, 0, 0, 0, 1e300})}), StatusCode::InvalidArgument,
                {"motion 0: q1[5] (joint_a6) = 1.0000000000000001e+300 rad is outside its limits"});
  MotionSpec bad_type = linear(zeros(), zeros());
  bad_type.type = static_cast<MotionType>(7);
  expectRefused(evaluateCall({bad_type}), StatusCode::InvalidArgument, {"motion 0 type: expected LINEAR, SPLINE or COMPOSITE, got 7"});
  MotionSpec two = linear(zeros(), zeros());
  two.segments.push_back(two.segments.front());
  expectRefused(evaluateCall({two}), StatusCode::InvalidArgument, {"motion 0: a linear motion has exactly one segment, got 2"});
  MotionSpec gap;
  gap.type = MotionType::Composite;
  gap.segments = {{MotionType::Linear, zeros(), {0.1, 0, 0, 0, 0, 0}}, {MotionType::Spline, {0.2, 0, 0, 0, 0, 0}, zeros()}};
  expectRefused(evaluateCall({gap}), StatusCode::InvalidArgument, {"motion 0: segment 1 q0: a composite's segments must chain"});
  MotionSpec long_one = gap;
  long_one.segments = std::vector<SegmentSpec>(4, {MotionType::Linear, zeros(), zeros()});
  expectRefused(evaluateCall({long_one}), StatusCode::ResourceExhausted, {"at most 3 segments"});
  MotionSpec nested = gap;
  nested.segments[1].type = MotionType::Composite;
  expectRefused(evaluateCall({nested}), StatusCode::InvalidArgument, {"motion 0 segment 1 type: expected LINEAR or SPLINE, got COMPOSITE"});
  expectRefused(evaluateCall({linear(zeros(), zeros())}, "nope"), StatusCode::NotFound, {"model 'nope' is not loaded", "lin (linear)"});
  MotionSpec spline = linear(zeros(), zeros());
  spline.type = MotionType::Spline;
  spline.segments[0].type = MotionType::Spline;
  expectRefused(evaluateCall({spline}, "lin"), StatusCode::InvalidArgument, {"model 'lin' evaluates linear segments, got a spline"});
  EvaluateCall unknown_scene = evaluateCall({linear(zeros(), zeros())});
  unknown_scene.scene_id = "elsewhere";
  expectRefused(unknown_scene, StatusCode::NotFound, {"scene 'elsewhere' is not cached", "cached: boxes"});
  // Another client cannot see this client's scene.
  EXPECT_EQ(statusOfCall(evaluateCall({linear(zeros(), zeros())}), "someone-else").code, StatusCode::NotFound);
}

TEST(ServiceCoreValidation, FindFirstFreeRefusesBadMarginsAndScenesWithoutExactGeometry) {
  FindFreeCall f;
  f.scene_id = boxSceneId();
  f.motions = {linear(zeros(), zeros())};
  for (double margin : {-1e-9, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    f.margin = margin;
    expectRefused(f, StatusCode::InvalidArgument, {"margin: expected a finite value >= 0 m"});
  }
  SceneSpec cloud_only;
  cloud_only.points = {1, 1, 1};
  ASSERT_TRUE(statusOfCall(SceneCall{"cloud", SceneOp::Upload, cloud_only}).ok());
  f.scene_id = "cloud";
  f.margin = 0.01;
  expectRefused(f, StatusCode::InvalidArgument, {"FindFirstFree needs geometry for the exact checker"});
  SceneSpec both = boxScene();
  both.cloud_for_exact = true;
  expectRefused(SceneCall{"both", SceneOp::Upload, both}, StatusCode::InvalidArgument, {"got both"});
  expectRefused(SceneCall{"", SceneOp::Upload, cloud_only}, StatusCode::InvalidArgument, {"scene id"});
  expectRefused(SceneCall{"cloud", SceneOp::Upload, cloud_only}, StatusCode::AlreadyExists, {"REPLACE"});
  EXPECT_TRUE(statusOfCall(SceneCall{"cloud", SceneOp::Drop, {}}).ok());
  expectRefused(SceneCall{"cloud", SceneOp::Drop, {}}, StatusCode::NotFound, {"not cached"});
}

TEST(ServiceCoreAnswers, EvaluateIsTheCpuEvaluatorOnNetworkRowsPerModel) {
  // Mixed linear, spline and composite motions: each row goes to its segment's model.
  std::mt19937_64 rng(9);
  std::vector<MotionSpec> specs;
  std::vector<Motion> motions;
  for (int i = 0; i < 9; ++i) {
    const auto a = randomQ(rng), b = randomQ(rng), c = randomQ(rng);
    const auto v = [](const std::vector<double>& q) { return Eigen::Map<const Eigen::VectorXd>(q.data(), 6).eval(); };
    if (i % 3 == 0) motions.push_back(LinearMotion{v(a), v(b)});
    else if (i % 3 == 1) motions.push_back(SplineMotion{v(a), v(b)});
    else motions.push_back(CompositeMotion{{LinearMotion{v(a), v(b)}, SplineMotion{v(b), v(c)}}});
    specs.push_back(MotionSpec::from(motions.back()));
  }
  const Answer answer = core().handle("me", evaluateCall(specs));
  const auto& a = std::get<EvaluateAnswer>(answer);
  ASSERT_TRUE(a.status.ok()) << a.status.message;
  CpuEvaluator lin(randomNetwork("linear", 21), CpuEvaluator::Precision::Fp32, 1);
  CpuEvaluator spl(randomNetwork("spline", 22), CpuEvaluator::Precision::Fp32, 1);
  const auto scene = core().scenes().find("me", boxSceneId());
  std::vector<int> row_motion;
  const MotionBatch rows = networkRows(motions, row_motion);
  const SweptBound kr6_bound(kr6(), SphereModel::build(kr6()));
  const std::vector<SweptBoundMotion> bounds = kr6_bound.prepareRows(motions);
  std::vector<float> expected(motions.size(), std::numeric_limits<float>::infinity());
  for (Eigen::Index r = 0; r < rows.rows(); ++r) {
    const Motion& m = motions[row_motion[r]];
    const bool is_spline = std::holds_alternative<SplineMotion>(m) || (std::holds_alternative<CompositeMotion>(m) && r > 0 &&
                                                                       row_motion[r - 1] == row_motion[r]);
    const MotionBatch one = rows.row(r);
    // The service culls by default: the reference culls the same row at the same cap.
    const std::vector<SweptBoundMotion> bound{bounds[r]};
    EvaluateOptions o;
    o.bounds = &bound;
    o.cap = core().evaluateCap(is_spline ? 1 : 0);
    const float d = (is_spline ? spl : lin).evaluate(scene->cloud, one, o).motions[0].distance;
    expected[row_motion[r]] = std::min(expected[row_motion[r]], d);
  }
  for (size_t m = 0; m < motions.size(); ++m) EXPECT_NEAR(a.motions[m].clearance, expected[m], 1e-5) << "motion " << m;
}

TEST(ServiceCoreAnswers, FindFirstFreeIsTheLibrarysGccNn) {
  std::mt19937_64 rng(12);
  std::vector<MotionSpec> specs;
  std::vector<Motion> motions;
  for (int i = 0; i < 12; ++i) {
    const auto a = randomQ(rng), b = randomQ(rng);
    motions.push_back(LinearMotion{Eigen::Map<const Eigen::VectorXd>(a.data(), 6), Eigen::Map<const Eigen::VectorXd>(b.data(), 6)});
    specs.push_back(MotionSpec::from(motions.back()));
  }
  FindFreeCall f;
  f.scene_id = boxSceneId();
  f.motions = specs;
  f.margin = 0.02;
  f.model = "lin";
  // sweptd at its defaults, and daemons without witnesses (this scene's cloud witnesses every motion,
  // which leaves the first loop nothing to check) at cull.first_loop_slack_m 0 (the paper's first
  // loop) and 1 m (every motion checked in order, as Gcc0), each against GccNn with the same options.
  // A motion in collision goes first, so that the two slacks must differ. A third daemon names no
  // slack and serves the same network from a file whose training record says 1 m: the file's slack
  // is the one it must use (recordedFirstLoopSlack), as the config's 1 m.
  Network with_slack = randomNetwork("linear", 21);
  with_slack.info.training = R"({"first_loop_slack_m": 1.0})";
  const fs::path slack_file = testDir() / "linear21_slack1.safetensors";
  with_slack.save(slack_file.string());
  std::vector<std::unique_ptr<ServiceCore>> others;
  for (const double slack : {0.0, 1.0, -1.0}) {
    DaemonConfig c = config();
    c.cull.witness = false;
    if (slack >= 0) {
      c.cull.first_loop_slack_m = slack;
    } else {
      c.models[0].file = slack_file.string();
    }
    others.push_back(std::make_unique<ServiceCore>(c));
    ASSERT_TRUE(statusOf(others.back()->handle("me", SceneCall{"boxes", SceneOp::Upload, boxScene()})).ok());
  }
  EXPECT_EQ(others[2]->models()[0].first_loop_slack_m, 1.0);
  EXPECT_EQ(others[2]->models()[1].first_loop_slack_m, CullConfig::kDefaultFirstLoopSlackM);  // records none
  EXPECT_NE(others[2]->info().device.find("lin 1000 mm (first_loop_slack of the training record)"), std::string::npos)
      << others[2]->info().device;
  EXPECT_EQ(core().models()[0].first_loop_slack_m, CullConfig::kDefaultFirstLoopSlackM);
  // A slack the config names is every model's, whatever the file records.
  {
    DaemonConfig c = config();
    c.models[0].file = slack_file.string();
    c.cull.first_loop_slack_m = 0.0;  // 0 is a slack (the paper's Algorithm 1), not "none"
    ServiceCore named(c);
    EXPECT_EQ(named.models()[0].first_loop_slack_m, 0.0);
    EXPECT_EQ(named.models()[1].first_loop_slack_m, 0.0);
    EXPECT_NE(named.info().device.find("lin 0 mm (cull.first_loop_slack_m)"), std::string::npos) << named.info().device;
  }
  ASSERT_EQ(boxSceneId(), "boxes");
  std::set<std::vector<uint32_t>> outcomes;  // (found, motion, exact checks) per slack
  // The reference: GccNn over its own evaluator and its own checker of the same boxes.
  const Scene scene = boxesOf(boxScene());
  ExactCheckerOptions eo;
  eo.steps = 40;
  ExactChecker checker(kr6(), scene, eo);
  size_t c = 0;
  while (c < motions.size() && checker.check(motions[c], CheckMode::Discrete, f.margin).free) ++c;
  ASSERT_LT(c, motions.size()) << "no motion in collision";
  std::rotate(motions.begin(), motions.begin() + static_cast<long>(c), motions.end());
  std::rotate(f.motions.begin(), f.motions.begin() + static_cast<long>(c), f.motions.end());
  std::vector<std::vector<uint32_t>> outcome_of;  // per daemon, in order
  for (ServiceCore* sc : {&core(), others[0].get(), others[1].get(), others[2].get()}) {
    const double slack = sc->models()[0].first_loop_slack_m;
    SCOPED_TRACE("first-loop slack " + std::to_string(slack));
    const auto a = std::get<FindFreeAnswer>(sc->handle("me", f));
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    CpuEvaluator lin(randomNetwork("linear", 21), CpuEvaluator::Precision::Fp32, 1);
    GccOptions go;
    go.margin = 0.02;
    const SweptBound kr6_bound(kr6(), SphereModel::build(kr6()));
    go.bound = &kr6_bound;  // the service culls by default, at margin + the model's allowance
    go.cull_allowance = sc->models()[0].cull_allowance_m;
    go.first_loop_slack = slack;
    // On the CPU it settles (cull.settle): motion by motion as Algorithm 1 reaches them, as GccNn's
    // per-motion calls with settle.
    ASSERT_TRUE(sc->settlesFindFree());
    go.network = NetworkCallMode::PerMotion;
    go.lookahead = DaemonConfig{}.cull.lookahead;  // sweptd's default look-ahead (1, GccNn's too)
    // and its collision witnesses (cull.witness), as GccOptions::witness.
    ASSERT_TRUE(DaemonConfig{}.cull.witness);
    const CollisionWitness witness = CollisionWitness::build(kr6());
    go.witness = sc->config().cull.witness ? &witness : nullptr;
    GccNn gcc(checker, lin, go);
    const GccOutcome ref = gcc.run(motions, sc->scenes().find("me", boxSceneId())->cloud);
    ASSERT_EQ(a.found, ref.motion.has_value());
    EXPECT_EQ(a.exact_checks, static_cast<uint32_t>(ref.exact_checks));
    // The first loop's motions (one row each); the second loop's full predictions repeat some.
    EXPECT_EQ(a.motions_evaluated, static_cast<uint32_t>(ref.network_checks - ref.full_predictions));
    EXPECT_LE(a.motions_evaluated, 12u);
    if (a.found) {
      EXPECT_EQ(a.motion_index, static_cast<uint32_t>(*ref.motion));
      EXPECT_DOUBLE_EQ(a.exact_clearance, *ref.clearance);
      EXPECT_GT(a.exact_clearance, 0.02);
      EXPECT_FLOAT_EQ(a.predicted_clearance, gcc.predictions()[*ref.motion]);
    }
    if (sc != &core()) outcomes.insert({a.found, a.found ? a.motion_index : 0u, a.exact_checks});
    outcome_of.push_back({a.found, a.found ? a.motion_index : 0u, a.exact_checks, a.motions_evaluated});
  }
  EXPECT_EQ(outcome_of[3], outcome_of[2]) << "the file's 1 m slack did not act as the config's";
  EXPECT_GT(outcomes.size(), 1u) << "the first-loop slack changed nothing: the test does not show it reaches the loop";
}

// Counts the rows of a wrapped evaluator's settled calls (GCC-NN's first loop).
class SettledRowCounter : public ClearanceEvaluator {
 public:
  explicit SettledRowCounter(ClearanceEvaluator& inner) : inner_(inner) {}
  EvaluateResult evaluate(const PointCloud& points, const MotionBatch& motions, const EvaluateOptions& o) override {
    if (o.settle_below > -std::numeric_limits<float>::infinity()) rows += motions.rows();
    return inner_.evaluate(points, motions, o);
  }
  std::string name() const override { return inner_.name(); }
  bool settles() const override { return inner_.settles(); }
  int64_t rows = 0;

 private:
  ClearanceEvaluator& inner_;
};

// Splines and composites of splines: sweptd searches their collision witnesses on the paths it
// then prepares their bounds on, as GccNn does, so that it finds the same motion with the same exact
// checks and the same first-loop network rows (a daemon that skipped spline witnesses would evaluate
// more). The cloud: the box scene's points with x > 0.1 m, so that some motions have a witness (3 of
// these 14) and some need the network.
TEST(ServiceCoreAnswers, FindFirstFreeSearchesSplineWitnessesAsTheLibrarysGccNn) {
  SceneSpec half = boxScene();
  std::vector<float> kept;
  for (size_t p = 0; p + 2 < half.points.size(); p += 3)
    if (half.points[p] > 0.1f) kept.insert(kept.end(), {half.points[p], half.points[p + 1], half.points[p + 2]});
  half.points = kept;
  ASSERT_TRUE(statusOf(core().handle("me", SceneCall{"half", SceneOp::Upload, half})).ok());
  std::mt19937_64 rng(31);
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  const auto near = [&](const Eigen::VectorXd& q) {
    Eigen::VectorXd out(6);
    for (int j = 0; j < 6; ++j) out[j] = std::clamp(q[j] + std::uniform_real_distribution<double>(-0.3, 0.3)(rng), lo[j], hi[j]);
    return out;
  };
  std::vector<Motion> motions;
  while (motions.size() < 14) {
    const auto a = randomQ(rng);
    const Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(a.data(), 6), q1 = near(q0);
    Motion m = SplineMotion{q0, q1};
    if (motions.size() % 3 == 2) m = CompositeMotion{{SplineMotion{q0, q1}, SplineMotion{q1, near(q1)}}};
    if (Path::tryMake(kr6(), m)) motions.push_back(m);  // feasible ones, so that each has a witness or a bound
  }
  const Scene scene = boxesOf(half);
  ExactCheckerOptions eo;
  eo.steps = 40;
  ExactChecker checker(kr6(), scene, eo);
  CpuEvaluator spl(randomNetwork("spline", 22), CpuEvaluator::Precision::Fp32, 1);
  const SweptBound kr6_bound(kr6(), SphereModel::build(kr6()));
  const CollisionWitness witness = CollisionWitness::build(kr6());
  const PointCloud& cloud = core().scenes().find("me", "half")->cloud;
  ASSERT_TRUE(core().config().cull.witness && core().settlesFindFree());
  // Motions in collision first, so that the first loop passes some before it finds a free one; and
  // the first 4 and 8 alone too (fewer free motions to find).
  std::stable_partition(motions.begin(), motions.end(),
                        [&](const Motion& m) { return !checker.check(m, CheckMode::Discrete, 0.02).free; });
  int witnessed_runs = 0, networked_runs = 0;
  for (const size_t count : {motions.size(), size_t{4}, size_t{8}}) {
    SCOPED_TRACE(std::to_string(count) + " motions");
    const std::vector<Motion> some(motions.begin(), motions.begin() + static_cast<long>(count));
    FindFreeCall f;
    f.scene_id = "half";
    for (const Motion& m : some) f.motions.push_back(MotionSpec::from(m));
    f.margin = 0.02;
    f.model = "spl";
    const auto a = std::get<FindFreeAnswer>(core().handle("me", f));
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    GccOptions go;
    go.margin = f.margin;
    go.bound = &kr6_bound;
    go.cull_allowance = core().models()[1].cull_allowance_m;
    go.first_loop_slack = core().models()[1].first_loop_slack_m;
    go.network = NetworkCallMode::PerMotion;
    go.lookahead = core().config().cull.lookahead;
    go.witness = &witness;
    SettledRowCounter counter(spl);
    GccNn gcc(checker, counter, go);
    const GccOutcome ref = gcc.run(some, cloud);
    witnessed_runs += ref.witnessed > 0;
    networked_runs += counter.rows > 0;
    ASSERT_EQ(a.found, ref.motion.has_value());
    EXPECT_EQ(a.exact_checks, static_cast<uint32_t>(ref.exact_checks));
    EXPECT_EQ(a.motions_evaluated, static_cast<uint32_t>(counter.rows));  // the first loop's rows
    if (a.found) {
      EXPECT_EQ(a.motion_index, static_cast<uint32_t>(*ref.motion));
      EXPECT_DOUBLE_EQ(a.exact_clearance, *ref.clearance);
      EXPECT_FLOAT_EQ(a.predicted_clearance, gcc.predictions()[*ref.motion]);
    }
  }
  EXPECT_GT(witnessed_runs, 0) << "no spline witnessed: the test does not show sweptd searches them";
  EXPECT_GT(networked_runs, 0) << "every motion witnessed: the test does not show the shared paths reach the bound";
}

TEST(ServiceCoreThreads, FourThreadsAtOnceAnswerAsOneThreadDoes) {
  // Two workers (two evaluator sets) behind four caller threads, Evaluate and FindFirstFree mixed
  // on one shared scene: every answer equals the one-thread answer bit for bit.
  ServiceCore two(config(2));
  ASSERT_EQ(two.workers(), 2);
  ASSERT_TRUE(statusOf(two.handle("me", SceneCall{"boxes", SceneOp::Upload, boxScene()})).ok());
  std::mt19937_64 rng(5);
  std::vector<Call> calls;
  for (int i = 0; i < 8; ++i) {
    std::vector<MotionSpec> specs;
    for (int m = 0; m < 4; ++m) specs.push_back(linear(randomQ(rng), randomQ(rng)));
    if (i % 2) {
      FindFreeCall f;
      f.scene_id = "boxes";
      f.motions = specs;
      f.margin = 0.01;
      calls.push_back(f);
    } else {
      EvaluateCall e;
      e.scene_id = "boxes";
      e.motions = specs;
      calls.push_back(e);
    }
  }
  const auto key = [](const Answer& a) {
    std::string k = toString(statusOf(a).code);
    if (const auto* e = std::get_if<EvaluateAnswer>(&a))
      for (const auto& m : e->motions) k += " " + std::to_string(m.clearance) + "@" + std::to_string(m.point_index);
    if (const auto* f = std::get_if<FindFreeAnswer>(&a))
      k += " " + std::to_string(f->found) + ":" + std::to_string(f->motion_index) + ":" + std::to_string(f->exact_clearance) +
           ":" + std::to_string(f->exact_checks);
    return k;
  };
  std::vector<std::string> expected;
  for (const Call& c : calls) expected.push_back(key(two.handle("me", c)));
  std::vector<std::vector<std::string>> got(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 3; ++round)
        for (size_t i = 0; i < calls.size(); ++i) got[t].push_back(key(two.handle("me", calls[(i + t) % calls.size()])));
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t)
    for (size_t j = 0; j < got[t].size(); ++j) EXPECT_EQ(got[t][j], expected[(j % calls.size() + t) % calls.size()]) << t << " " << j;
}

TEST(ServiceCoreConfig, WorkersIsValidated) {
  DaemonConfig c = config(0);
  EXPECT_THROW(ServiceCore{c}, std::invalid_argument);
  const auto parsed = DaemonConfig::fromJsonText(R"({"models": [{"file": "a.safetensors", "robot": "r.urdf"}], "workers": 3})", "/x", "t.json");
  EXPECT_EQ(parsed.workers, 3);
  try {
    DaemonConfig::fromJsonText(R"({"models": [{"file": "a.safetensors", "robot": "r.urdf"}], "workers": 0})", "/x", "t.json");
    FAIL() << "workers 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("workers"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("expected 1..256, got 0"), std::string::npos) << e.what();
  }
  EXPECT_GE(DaemonConfig::defaultWorkers(), 1);
  EXPECT_LE(DaemonConfig::defaultWorkers(), 8);
}

// Culling (issue 11) with the shipped linear model, whose file records its p99 error: culled and
// unculled services side by side on a box-world-like scene.
namespace {

const std::string kShippedLinear = std::string(SWEPT_ASSETS_DIR) + "/models/kr6r900_linear.safetensors";

DaemonConfig shippedConfig(bool cull) {
  DaemonConfig c = config();
  c.models = {{"lin", kShippedLinear, kUrdf}};
  c.cull.enabled = cull;
  return c;
}

// A small box world: boxes around the arm and a cloud sampled on their surfaces.
SceneSpec boxWorld() {
  SceneSpec s;
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 6; ++i) {
    SceneBoxSpec b;
    const double a = i * 1.05;
    b.X_WG.position = {0.65 * std::cos(a), 0.65 * std::sin(a), 0.15 + 0.12 * (i % 3)};
    b.size = {0.2, 0.2, 0.3};
    s.boxes.push_back(b);
    for (int k = 0; k < 60; ++k) {
      std::array<double, 3> p{u(rng), u(rng), u(rng)};
      p[k % 3] = p[k % 3] < 0 ? -1 : 1;  // on a face
      for (int c = 0; c < 3; ++c) s.points.push_back(static_cast<float>(b.X_WG.position[c] + 0.5 * b.size[c] * p[c]));
    }
  }
  return s;
}

std::vector<MotionSpec> randomLinear(uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  std::vector<MotionSpec> specs;
  for (int i = 0; i < n; ++i) specs.push_back(linear(randomQ(rng), randomQ(rng)));
  return specs;
}

// FindFirstFree of 16 random linear motions on scene "w" with the linear model.
FindFreeCall randomFindFree(uint64_t seed, double margin) {
  FindFreeCall f;
  f.scene_id = "w";
  f.motions = randomLinear(seed, 16);
  f.margin = margin;
  f.model = "lin";
  return f;
}

Motion toMotion(const MotionSpec& m) {
  const auto& s = m.segments.front();
  return LinearMotion{Eigen::Map<const Eigen::VectorXd>(s.q0.data(), 6), Eigen::Map<const Eigen::VectorXd>(s.q1.data(), 6)};
}

}  // namespace

TEST(ServiceCoreCulling, EvaluateIsTheUnculledClearanceBelowTheCapAndTheCapAbove) {
  ServiceCore culled(shippedConfig(true)), full(shippedConfig(false));
  ASSERT_TRUE(culled.culling());
  ASSERT_FALSE(full.culling());
  // The allowance is the file's test_p99_mm (83.7 mm, assets/models/kr6r900_linear.md).
  EXPECT_NEAR(culled.models()[0].cull_allowance_m, 0.0837, 1e-4);
  EXPECT_NE(culled.info().device.find("culling on"), std::string::npos) << culled.info().device;
  EXPECT_NE(full.info().device.find("culling off"), std::string::npos) << full.info().device;
  const SceneSpec world = boxWorld();
  for (ServiceCore* c : {&culled, &full}) ASSERT_TRUE(statusOf(c->handle("me", SceneCall{"w", SceneOp::Upload, world})).ok());
  const float cap = culled.evaluateCap(0);
  const SweptBound bound(kr6(), SphereModel::build(kr6()));
  const auto cloud = culled.scenes().find("me", "w")->cloud;
  int below = 0, above = 0, network_erred = 0, all_culled = 0;
  for (uint64_t seed : {41, 42}) {
    EvaluateCall call;
    call.scene_id = "w";
    call.motions = randomLinear(seed, 16);
    const auto a = std::get<EvaluateAnswer>(culled.handle("me", call));
    const auto b = std::get<EvaluateAnswer>(full.handle("me", call));
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    ASSERT_TRUE(b.status.ok()) << b.status.message;
    for (size_t m = 0; m < call.motions.size(); ++m) {
      const float c = a.motions[m].clearance, u = b.motions[m].clearance;
      EXPECT_LE(c, cap) << "motion " << m;
      // Never lower than the network and the cap: culling only removes points.
      EXPECT_GE(c, std::min(u, cap) - 1e-5f) << "motion " << m;
      if (a.motions[m].point_index == kCulledPoint) {
        ++all_culled;
        EXPECT_EQ(c, cap);
        EXPECT_TRUE(std::isnan(a.motions[m].point[0]));
      }
      if (u >= cap) {
        ++above;
        EXPECT_EQ(c, cap) << "motion " << m;
        continue;
      }
      ++below;
      const SweptBoundMotion prepared = bound.prepareRows({toMotion(call.motions[m])}).front();
      const float* p = cloud.row(b.motions[m].point_index).data();
      if (SweptBound::beyond(prepared, p, cap)) {
        // The network put a point certified >= cap below every other: the culled answer is higher.
        ++network_erred;
        EXPECT_GT(c, u) << "motion " << m;
      } else {
        EXPECT_NEAR(c, u, 1e-5) << "motion " << m;
        EXPECT_EQ(a.motions[m].point_index, b.motions[m].point_index) << "motion " << m;
      }
    }
  }
  std::printf("cap %.1f mm: %d motions below it, %d at or above (%d with every point culled), %d where the network "
              "put a culled point lowest\n", cap * 1e3, below, above, all_culled, network_erred);
  EXPECT_GT(below, 0);  // the scene exercises both sides of the cap
  EXPECT_GT(above, 0);
  // Culling really skipped work; without it every pair was evaluated.
  const CullCounters cc = culled.cullCounters(), fc = full.cullCounters();
  EXPECT_EQ(cc.offered_pairs, 32 * cloud.rows());
  EXPECT_LT(cc.network_pairs, cc.offered_pairs / 2) << cc.network_pairs;
  EXPECT_EQ(fc.network_pairs, fc.offered_pairs);
  EXPECT_EQ(fc.culled_rows, 0);
  std::printf("network pairs culled %lld of %lld, unculled %lld\n", static_cast<long long>(cc.network_pairs),
              static_cast<long long>(cc.offered_pairs), static_cast<long long>(fc.network_pairs));
}

TEST(ServiceCoreCulling, FindFirstFreeAnswersAsUnculledAndAsTheLibrarysCulledGccNn) {
  ServiceCore culled(shippedConfig(true)), full(shippedConfig(false));
  const SceneSpec world = boxWorld();
  for (ServiceCore* c : {&culled, &full}) ASSERT_TRUE(statusOf(c->handle("me", SceneCall{"w", SceneOp::Upload, world})).ok());
  const Scene scene = boxesOf(world);
  ExactCheckerOptions eo;
  eo.steps = 40;
  ExactChecker checker(kr6(), scene, eo);
  const SweptBound bound(kr6(), SphereModel::build(kr6()));
  CpuEvaluator lin(Network::load(kShippedLinear), CpuEvaluator::Precision::Fp32, 1);
  int same = 0, found = 0;
  for (uint64_t seed : {51, 52, 53}) {
    FindFreeCall f;
    f.scene_id = "w";
    f.motions = randomLinear(seed, 16);
    f.margin = 0.005;
    const auto a = std::get<FindFreeAnswer>(culled.handle("me", f));
    const auto b = std::get<FindFreeAnswer>(full.handle("me", f));
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    ASSERT_TRUE(b.status.ok()) << b.status.message;
    // Algorithm 1 exact-checks every motion before it says none: found is culling-independent.
    ASSERT_EQ(a.found, b.found) << "seed " << seed;
    // The culled answer is the library's culled GccNn (cap = margin + the file's p99).
    std::vector<Motion> motions;
    for (const auto& m : f.motions) motions.push_back(toMotion(m));
    GccOptions go;
    go.margin = f.margin;
    go.bound = &bound;
    go.cull_allowance = culled.models()[0].cull_allowance_m;
    GccNn gcc(checker, lin, go);
    const GccOutcome ref = gcc.run(motions, culled.scenes().find("me", "w")->cloud);
    ASSERT_EQ(a.found, ref.motion.has_value());
    EXPECT_EQ(a.exact_checks, static_cast<uint32_t>(ref.exact_checks)) << "seed " << seed;
    if (!a.found) continue;
    EXPECT_EQ(a.motion_index, static_cast<uint32_t>(*ref.motion)) << "seed " << seed;
    EXPECT_GT(a.exact_clearance, f.margin);
    EXPECT_GT(b.exact_clearance, f.margin);
    // Whichever each picked, the exact checker (independent of both services) says free.
    EXPECT_TRUE(checker.check(motions[a.motion_index], CheckMode::Discrete, f.margin).free);
    ++found;
    same += a.motion_index == b.motion_index;
    // Culling may lift a prediction over the margin and so reorder the exact checks (both answers
    // are then verified free); on these requests it does not: the same motion.
    EXPECT_EQ(a.motion_index, b.motion_index) << "seed " << seed;
  }
  std::printf("FindFirstFree: %d of 3 requests found a free motion, the same culled and unculled in %d\n", found, same);
  EXPECT_GT(found, 0);
  EXPECT_LT(culled.cullCounters().network_pairs, culled.cullCounters().offered_pairs);
}

// FindFirstFree settling (cull.settle, on by default on the CPU) against the batch path (off):
// the same exact checks in the same order, so the same answer, with the network asked for fewer
// motions and (point, motion) pairs. Box worlds with free and blocked motions, margins of 5 mm to
// 30 cm, requests that end in the first loop and in the second.
TEST(ServiceCoreCulling, FindFirstFreeSettlesWithTheBatchPathsExactChecks) {
  // Both networks: the shipped model (accurate: most requests end in the first loop) and a random
  // one (its predictions send many requests to the second loop, where the full ones are asked for).
  for (const bool shipped : {true, false}) {
    DaemonConfig settle_config = shipped ? shippedConfig(true) : config();
    settle_config.cull.witness = false;  // witnesses spare exact checks too: their own test below
    DaemonConfig batch_config = settle_config;
    batch_config.cull.settle = false;
    DaemonConfig ahead_config = settle_config;  // three motions per settled call (cull.lookahead)
    ahead_config.cull.lookahead = 3;
    ServiceCore settled(settle_config), batch(batch_config), ahead(ahead_config);
    ASSERT_TRUE(settled.settlesFindFree());
    ASSERT_FALSE(batch.settlesFindFree());
    const SceneSpec world = boxWorld();
    for (ServiceCore* c : {&settled, &batch, &ahead})
      ASSERT_TRUE(statusOf(c->handle("me", SceneCall{"w", SceneOp::Upload, world})).ok());
    int found = 0, second_loop = 0, second_found = 0, fewer = 0;
    for (uint64_t seed : {61, 62, 63, 64, 65, 66}) {
      for (const double margin : {0.005, 0.05, 0.15, 0.25}) {
        const FindFreeCall f = randomFindFree(seed, margin);
        const auto a = std::get<FindFreeAnswer>(settled.handle("me", f));
        const auto b = std::get<FindFreeAnswer>(batch.handle("me", f));
        const auto c = std::get<FindFreeAnswer>(ahead.handle("me", f));
        ASSERT_TRUE(a.status.ok()) << a.status.message;
        ASSERT_TRUE(b.status.ok()) << b.status.message;
        ASSERT_TRUE(c.status.ok()) << c.status.message;
        ASSERT_EQ(a.found, b.found) << "seed " << seed;
        EXPECT_EQ(a.exact_checks, b.exact_checks) << "seed " << seed << " margin " << margin;
        // Look-ahead: the same exact checks and answer, at least as many motions predicted.
        ASSERT_EQ(c.found, a.found) << "seed " << seed;
        EXPECT_EQ(c.exact_checks, a.exact_checks) << "seed " << seed << " margin " << margin;
        EXPECT_GE(c.motions_evaluated, a.motions_evaluated);
        if (a.found) {
          EXPECT_EQ(c.motion_index, a.motion_index) << "seed " << seed << " margin " << margin;
        }
        EXPECT_EQ(b.motions_evaluated, 16u);
        EXPECT_LE(a.motions_evaluated, b.motions_evaluated);
        fewer += a.motions_evaluated < b.motions_evaluated;
        // Every motion predicted in the first loop: it found none free (or, rarely, the last one),
        // and the second loop ran on the full predictions it asked for, lazily.
        second_loop += a.motions_evaluated == 16u;
        second_found += a.motions_evaluated == 16u && a.found;
        if (!a.found) continue;
        ++found;
        EXPECT_EQ(a.motion_index, b.motion_index) << "seed " << seed << " margin " << margin;
        EXPECT_DOUBLE_EQ(a.exact_clearance, b.exact_clearance);
        EXPECT_GT(a.exact_clearance, margin);
      }
    }
    std::printf("FindFirstFree settled, %s network: %d of 24 found, %d with fewer motions predicted, %d in the second "
                "loop (%d found there)\n", shipped ? "shipped" : "random", found, fewer, second_loop, second_found);
    EXPECT_GT(found, 0);
    EXPECT_GT(fewer, 0);
    EXPECT_GT(second_loop, 0);
    if (!shipped) {
      EXPECT_GT(second_found, 0);
    }
    EXPECT_LT(settled.cullCounters().network_pairs, batch.cullCounters().network_pairs);
  }
}

// FindFirstFree with collision witnesses (cull.witness, on by default with settling) against the
// same daemon without them: a free motion found exactly when without, always one the exact checker
// proved free, with fewer network rows where the cloud proves motions in collision.
TEST(ServiceCoreCulling, FindFirstFreeWithWitnessesFindsAsWithoutForFewerNetworkRows) {
  DaemonConfig with_config = shippedConfig(true);
  ASSERT_TRUE(with_config.cull.witness);
  DaemonConfig without_config = with_config;
  without_config.cull.witness = false;
  ServiceCore with(with_config), without(without_config);
  const SceneSpec world = boxWorld();
  for (ServiceCore* c : {&with, &without}) ASSERT_TRUE(statusOf(c->handle("me", SceneCall{"w", SceneOp::Upload, world})).ok());
  uint32_t rows_with = 0, rows_without = 0;
  int found = 0;
  for (uint64_t seed : {61, 62, 63, 64, 65, 66}) {
    for (const double margin : {0.005, 0.05}) {
      const FindFreeCall f = randomFindFree(seed, margin);
      const auto a = std::get<FindFreeAnswer>(with.handle("me", f));
      const auto b = std::get<FindFreeAnswer>(without.handle("me", f));
      ASSERT_TRUE(a.status.ok()) << a.status.message;
      ASSERT_TRUE(b.status.ok()) << b.status.message;
      ASSERT_EQ(a.found, b.found) << "seed " << seed << " margin " << margin;
      rows_with += a.motions_evaluated;
      rows_without += b.motions_evaluated;
      // The cloud samples the checker's boxes here, so a witnessed motion collides: the same motion
      // found, with at most as many exact checks.
      EXPECT_LE(a.exact_checks, b.exact_checks) << "seed " << seed << " margin " << margin;
      if (!a.found) continue;
      ++found;
      EXPECT_EQ(a.motion_index, b.motion_index) << "seed " << seed << " margin " << margin;
      EXPECT_GT(a.exact_clearance, margin);
    }
  }
  EXPECT_GT(found, 0);
  EXPECT_LT(rows_with, rows_without) << "no motion had a witness: the test does not cover them";
}

TEST(ServiceCoreConfig, CullKeysAreValidated) {
  const std::string model = R"({"models": [{"file": "a.safetensors", "robot": "r.urdf"}])";
  const auto parsed = DaemonConfig::fromJsonText(
      model + R"(, "cull": {"enabled": false, "settle": false, "lookahead": 3, "witness": false, "first_loop_slack_m": 0, "cap_m": 0.05, "allowance_m": 0.02}})", "/x",
      "t.json");
  EXPECT_EQ(parsed.cull.lookahead, 3);
  EXPECT_FALSE(parsed.cull.enabled);
  EXPECT_FALSE(parsed.cull.settle);
  EXPECT_FALSE(parsed.cull.witness);
  EXPECT_DOUBLE_EQ(parsed.cull.cap_m, 0.05);
  EXPECT_DOUBLE_EQ(parsed.cull.allowance_m, 0.02);
  ASSERT_TRUE(parsed.cull.first_loop_slack_m.has_value());  // named: it overrides every model file's own
  EXPECT_EQ(*parsed.cull.first_loop_slack_m, 0.0);
  const auto defaults = DaemonConfig::fromJsonText(model + "}", "/x", "t.json");
  EXPECT_TRUE(defaults.cull.enabled);
  EXPECT_TRUE(defaults.cull.settle);
  EXPECT_TRUE(defaults.cull.witness);
  EXPECT_DOUBLE_EQ(defaults.cull.cap_m, 0.1);
  EXPECT_EQ(defaults.cull.lookahead, 1);
  EXPECT_FALSE(defaults.cull.first_loop_slack_m.has_value());  // not named: each model file's own, else the default
  EXPECT_DOUBLE_EQ(CullConfig::kDefaultFirstLoopSlackM, swept::GccOptions{}.first_loop_slack);
  const std::vector<std::pair<std::string, std::vector<std::string>>> bad = {
      {R"({"enabled": "yes"})", {"cull.enabled", "expected true or false", "\"yes\""}},
      {R"({"settle": 1})", {"cull.settle", "expected true or false", "1"}},
      {R"({"witness": "on"})", {"cull.witness", "expected true or false", "\"on\""}},
      {R"({"lookahead": 0})", {"cull.lookahead", "0"}},
      {R"({"lookahead": 65})", {"cull.lookahead", "65"}},
      {R"({"lookahead": 1.5})", {"cull.lookahead"}},
      {R"({"cap_m": -1})", {"cull.cap_m", "expected a value in (0, 10] m", "-1"}},
      {R"({"cap_m": 0})", {"cull.cap_m", "(0, 10]"}},
      {R"({"cap_m": "0.1"})", {"cull.cap_m", "expected a number of metres"}},
      {R"({"allowance_m": 11})", {"cull.allowance_m", "(0, 10]", "11"}},
      {R"({"first_loop_slack_m": -0.001})", {"cull.first_loop_slack_m", "expected a value in [0, 1] m", "-0.001"}},
      {R"({"first_loop_slack_m": 2})", {"cull.first_loop_slack_m", "[0, 1]", "2"}},
      {R"({"first_loop_slack_m": "5 mm"})", {"cull.first_loop_slack_m", "expected a number of metres"}},
      {R"({"cap": 0.1})", {"cull.cap", "unknown key", "cap_m"}},
      {R"(true)", {"cull", "expected an object"}},
  };
  for (const auto& [cull, parts] : bad) {
    try {
      DaemonConfig::fromJsonText(model + R"(, "cull": )" + cull + "}", "/x", "t.json");
      ADD_FAILURE() << cull << " accepted";
    } catch (const std::invalid_argument& e) {
      for (const auto& part : parts) EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << part << " not in: " << e.what();
    }
  }
}

// A config built in code is checked as one read from JSON.
TEST(ServiceCoreConfig, LookaheadOutOfRangeIsRefusedByName) {
  for (const int lookahead : {0, -3, 65}) {
    DaemonConfig c = config();
    c.cull.lookahead = lookahead;
    try {
      ServiceCore s(c);
      ADD_FAILURE() << "cull.lookahead " << lookahead << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("cull.lookahead"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(std::to_string(lookahead)), std::string::npos) << e.what();
    }
  }
  for (const double slack : {-0.001, std::nan(""), 2.0}) {
    DaemonConfig c = config();
    c.cull.first_loop_slack_m = slack;
    try {
      ServiceCore s(c);
      ADD_FAILURE() << "cull.first_loop_slack_m " << slack << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("cull.first_loop_slack_m"), std::string::npos) << e.what();
    }
  }
}

TEST(ServiceCoreCulling, AllowanceFallsBackToTheConfigWhenTheFileRecordsNone) {
  DaemonConfig c = config();
  c.cull.allowance_m = 0.03;
  c.cull.cap_m = 0.05;
  ServiceCore s(c);
  EXPECT_DOUBLE_EQ(s.models()[0].cull_allowance_m, 0.03);  // a random network: no training record
  EXPECT_FLOAT_EQ(s.evaluateCap(0), 0.08f);
  EXPECT_NE(s.info().device.find("cull.allowance_m"), std::string::npos) << s.info().device;
  EXPECT_DOUBLE_EQ(measuredP99(R"({"test_p99_mm": 83.7})"), 0.0837);
  EXPECT_DOUBLE_EQ(measuredP99(R"({"test_p99_m": 0.05})"), 0.05);
  EXPECT_EQ(measuredP99(R"({"test_mae_mm": 11})"), -1);
  EXPECT_EQ(measuredP99("not json"), -1);
}

// Issue 12: a network that takes the swept-sphere bound as an input is served with its own bound
// (SweptBound::forNetwork of its settings, not the culling default), culled or not, and answers as
// the CpuEvaluator given that bound does.
TEST(ServiceCoreBoundInput, EvaluateUsesTheNetworksOwnBoundCulledOrNot) {
  BoundInput settings;
  settings.sphere_cell = 0.09;  // not the culling default (0.07): the service must build this one
  settings.clamp = 0.4;
  Network net = Network::random(kr6().dof(), 16, 2, 31, settings);
  net.info.robot = kr6().name();
  net.info.robot_hash = kr6().urdfHash();
  net.info.motion_type = "linear";
  const fs::path file = testDir() / "bound31.safetensors";
  net.save(file.string());
  std::mt19937_64 rng(14);
  std::vector<MotionSpec> specs;
  std::vector<Motion> motions;
  for (int i = 0; i < 5; ++i) {
    const auto a = randomQ(rng), b = randomQ(rng);
    motions.push_back(LinearMotion{Eigen::Map<const Eigen::VectorXd>(a.data(), 6), Eigen::Map<const Eigen::VectorXd>(b.data(), 6)});
    specs.push_back(MotionSpec::from(motions.back()));
  }
  const SweptBound own = SweptBound::forNetwork(kr6(), settings);
  const std::vector<SweptBoundMotion> bounds = own.prepareRows(motions);
  CpuEvaluator reference(net, CpuEvaluator::Precision::Fp32, 1);
  for (const bool cull : {true, false}) {
    DaemonConfig c = config();
    c.models = {{"bound", file.string(), kUrdf}};
    c.cull.enabled = cull;
    ServiceCore sc(c);
    ASSERT_TRUE(statusOf(sc.handle("me", SceneCall{"boxes", SceneOp::Upload, boxScene()})).ok());
    EvaluateCall call;
    call.scene_id = "boxes";
    call.motions = specs;
    const auto a = std::get<EvaluateAnswer>(sc.handle("me", call));
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    EvaluateOptions o;
    o.bounds = &bounds;
    if (cull) o.cap = sc.evaluateCap(0);
    std::vector<int> row_motion;
    const EvaluateResult r = reference.evaluate(sc.scenes().find("me", "boxes")->cloud, networkRows(motions, row_motion), o);
    for (size_t m = 0; m < motions.size(); ++m)
      EXPECT_NEAR(a.motions[m].clearance, r.motions[m].distance, 1e-5) << (cull ? "culled" : "unculled") << " motion " << m;
  }
}
