// Request batching on the Vulkan backend (issue 13): ServiceCore::handleBatch runs the network work
// of several clients' requests in one VkEngine::evaluateGroups submission. Every request's answer
// must be exactly (bit for bit) the answer handle() gives it alone: culled rows, errors, FindFirstFree
// (whose exact checks follow the predictions) and a scene replaced between two requests of a batch
// included. Runs on lavapipe (VK_DRIVER_FILES pins it), so networks and clouds are small.
//
// Inputs: random networks (fixed seeds) stamped with the KR6's URDF hash; per client its own cloud
// (seeded) with boxes for the exact checker, one client's cloud 20 m away so that its linear rows
// are culled whole (kCulledPoint); motions random within the joint limits, fixed seeds.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "../../support/kr6_fixture.hpp"
#include "service_core.hpp"
#include "swept/network.hpp"
#include "swept/vk_engine.hpp"

namespace fs = std::filesystem;
using namespace swept;
using namespace swept::service;

namespace {

using test::kr6;
using test::kUrdf;

bool haveLavapipe() {
  for (const std::string& d : VkEngine::listDevices())
    if (d.find("(CPU") != std::string::npos) return true;
  return false;
}

std::string networkFile(const std::string& type, uint64_t seed) {
  const fs::path p = test::scratchDir("swept_service_batch") / (type + std::to_string(seed) + ".safetensors");
  if (!fs::exists(p)) {
    Network net = Network::random(kr6().dof(), 32, 2, seed);
    net.info.robot = kr6().name();
    net.info.robot_hash = kr6().urdfHash();
    net.info.motion_type = type;
    net.save(p.string());
  }
  return p.string();
}

DaemonConfig vulkanConfig() {
  DaemonConfig c;
  c.models = {{"lin", networkFile("linear", 41), kUrdf}, {"spl", networkFile("spline", 42), kUrdf}};
  c.backend = "vulkan";
  c.device = "cpu";
  c.limits.motions_per_request = 16;
  c.limits.segments_per_motion = 3;
  c.exact.steps = 30;
  return c;
}

SceneSpec scene(uint64_t seed, float dz = 0) {
  SceneSpec s;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int i = 0; i < 150; ++i) s.points.insert(s.points.end(), {u(rng), u(rng), 0.6f + 0.6f * u(rng) + dz});
  for (int i = 0; i < 3; ++i) {
    SceneBoxSpec b;
    b.X_WG.position = {0.6 * std::cos(i * 2.1 + seed), 0.6 * std::sin(i * 2.1 + seed), 0.3 + 0.1 * i + dz};
    b.size = {0.15, 0.15, 0.3};
    s.boxes.push_back(b);
  }
  return s;
}

std::vector<double> randomQ(std::mt19937_64& rng) {
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  std::vector<double> q(6);
  for (int j = 0; j < 6; ++j) q[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
  return q;
}

// Linear, spline and a composite of both (two models: two engine groups for one request).
std::vector<MotionSpec> motions(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<MotionSpec> out;
  for (int i = 0; i < n; ++i) {
    MotionSpec m;
    m.type = static_cast<MotionType>(i % 3);
    if (m.type == MotionType::Composite) {
      const auto a = randomQ(rng), b = randomQ(rng), c = randomQ(rng);
      m.segments = {{MotionType::Linear, a, b}, {MotionType::Spline, b, c}};
    } else {
      m.segments.push_back({m.type, randomQ(rng), randomQ(rng)});
    }
    out.push_back(m);
  }
  return out;
}

std::string hex(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%a", v);
  return buf;
}

// Everything an answer says, floats exactly (timings left out).
std::string key(const Answer& a) {
  std::string k = std::string(toString(statusOf(a).code)) + " " + statusOf(a).message;
  if (const auto* e = std::get_if<EvaluateAnswer>(&a)) {
    for (const auto& m : e->motions) {
      k += " " + hex(m.clearance) + "@" + std::to_string(m.point_index) + "/" + std::to_string(m.segment_index);
      for (const float c : m.point) k += "," + hex(c);
    }
  }
  if (const auto* f = std::get_if<FindFreeAnswer>(&a)) {
    k += " found=" + std::to_string(f->found) + " motion=" + std::to_string(f->motion_index) + " exact=" +
         hex(f->exact_clearance) + " predicted=" + hex(f->predicted_clearance) + " checks=" + std::to_string(f->exact_checks) +
         " rows=" + std::to_string(f->motions_evaluated);
  }
  if (const auto* s = std::get_if<SceneAnswer>(&a)) k += " points=" + std::to_string(s->points);
  return k;
}

class ServiceBatch : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!haveLavapipe()) return;
#if defined(__SANITIZE_ADDRESS__)
    return;  // lavapipe's own leaks fail LeakSanitizer (test_service.cpp says why)
#endif
    core_ = new ServiceCore(vulkanConfig());
    for (int c = 0; c < 6; ++c) {
      const Call upload = SceneCall{"s", SceneOp::Upload, scene(100 + c, c == 3 ? 20.0f : 0.0f)};
      EXPECT_TRUE(statusOf(core_->handle(client(c), upload)).ok());
    }
  }
  static void TearDownTestSuite() {
    delete core_;
    core_ = nullptr;
  }
  void SetUp() override {
    if (!core_) GTEST_SKIP() << "no lavapipe here (or an ASan build)";
  }
  static std::string client(int c) { return "client-" + std::to_string(c); }
  static ServiceCore* core_;
};
ServiceCore* ServiceBatch::core_ = nullptr;

TEST_F(ServiceBatch, EveryRequestOfABatchGetsTheAnswerItGetsAlone) {
  ASSERT_GT(core_->batchLimit(), 1) << core_->info().device;
  EXPECT_NE(core_->info().device.find("batched"), std::string::npos) << core_->info().device;
  std::vector<std::string> clients;
  std::vector<Call> calls;
  // 0: Evaluate; 1: FindFirstFree; 2: a joint value outside its limits; 3: the far cloud (every
  // row culled); 4: an unknown scene; 5: FindFirstFree with a NaN margin; 6: Evaluate naming the
  // spline model for linear motions; 7: FindFirstFree on client 5's scene; 8: Info.
  clients.push_back(client(0));
  calls.push_back(EvaluateCall{"s", "", motions(7, 1)});
  clients.push_back(client(1));
  calls.push_back(FindFreeCall{"s", "", motions(6, 2), 0.01});
  clients.push_back(client(2));
  {
    auto bad = motions(4, 3);
    bad[1].segments[0].q1[2] = 9.0;
    calls.push_back(EvaluateCall{"s", "", bad});
  }
  clients.push_back(client(3));
  calls.push_back(EvaluateCall{"s", "", motions(5, 4)});
  clients.push_back(client(4));
  calls.push_back(EvaluateCall{"nowhere", "", motions(2, 5)});
  clients.push_back(client(4));
  calls.push_back(FindFreeCall{"s", "", motions(2, 6), std::numeric_limits<double>::quiet_NaN()});
  clients.push_back(client(2));
  {
    std::vector<MotionSpec> lin;
    for (const auto& m : motions(6, 7))
      if (m.type == MotionType::Linear) lin.push_back(m);
    calls.push_back(EvaluateCall{"s", "spl", lin});
  }
  clients.push_back(client(5));
  calls.push_back(FindFreeCall{"s", "lin", [] {
                                 std::vector<MotionSpec> lin;
                                 for (const auto& m : motions(9, 8))
                                   if (m.type == MotionType::Linear) lin.push_back(m);
                                 return lin;
                               }(),
                               0.0});
  clients.push_back(client(0));
  calls.push_back(InfoCall{});
  std::vector<std::string> alone;
  for (size_t i = 0; i < calls.size(); ++i) alone.push_back(key(core_->handle(clients[i], calls[i])));
  std::vector<ServiceCore::BatchItem> items;
  for (size_t i = 0; i < calls.size(); ++i) items.push_back({&clients[i], &calls[i]});
  const BatchCounters before = core_->batchCounters();
  const std::vector<Answer> together = core_->handleBatch(items);
  ASSERT_EQ(together.size(), calls.size());
  for (size_t i = 0; i < calls.size() - 1; ++i) EXPECT_EQ(key(together[i]), alone[i]) << "request " << i;
  EXPECT_TRUE(statusOf(together.back()).ok());
  // What the cases were chosen to show.
  EXPECT_EQ(statusOf(together[2]).code, StatusCode::InvalidArgument) << statusOf(together[2]).message;
  EXPECT_NE(statusOf(together[2]).message.find("motion 1: q1[2]"), std::string::npos) << statusOf(together[2]).message;
  EXPECT_EQ(statusOf(together[4]).code, StatusCode::NotFound);
  EXPECT_EQ(statusOf(together[5]).code, StatusCode::InvalidArgument);
  EXPECT_EQ(statusOf(together[6]).code, StatusCode::InvalidArgument);
  // The far cloud: every linear motion's rows culled whole (motions 0 and 3; a spline segment
  // between random configurations is mostly infeasible for IK, and an infeasible row's bound is
  // empty: it culls nothing).
  const auto& far = std::get<EvaluateAnswer>(together[3]).motions;
  EXPECT_EQ(far[0].point_index, kCulledPoint);
  EXPECT_EQ(far[3].point_index, kCulledPoint);
  for (const auto& m : std::get<EvaluateAnswer>(together[0]).motions) EXPECT_NE(m.point_index, kCulledPoint);
  EXPECT_TRUE(statusOf(together[1]).ok()) << statusOf(together[1]).message;
  EXPECT_TRUE(statusOf(together[7]).ok()) << statusOf(together[7]).message;
  const BatchCounters after = core_->batchCounters();
  EXPECT_EQ(after.batches - before.batches, 1) << "one network run for the batch";
  EXPECT_EQ(after.requests - before.requests, 4) << "requests 0, 1, 3 and 7 reach the network";
}

TEST_F(ServiceBatch, SceneReplacedBetweenTwoRequestsOfABatch) {
  // Client 0 evaluates scene "r", replaces it, evaluates again, in one batch, beside client 1:
  // the first answer is the old scene's, the second the new one's, as one after another.
  const std::string c0 = client(0), c1 = client(1);
  const Call old_scene = SceneCall{"r", SceneOp::Replace, scene(7)}, new_scene = SceneCall{"r", SceneOp::Replace, scene(8)};
  const Call eval = EvaluateCall{"r", "", motions(4, 9)}, other = EvaluateCall{"s", "", motions(3, 10)};
  ASSERT_TRUE(statusOf(core_->handle(c0, old_scene)).ok());
  const std::string on_old = key(core_->handle(c0, eval)), of_other = key(core_->handle(c1, other));
  ASSERT_TRUE(statusOf(core_->handle(c0, new_scene)).ok());
  const std::string on_new = key(core_->handle(c0, eval));
  ASSERT_NE(on_old, on_new) << "the two scenes should give different answers";
  ASSERT_TRUE(statusOf(core_->handle(c0, old_scene)).ok());
  const std::vector<Answer> got = core_->handleBatch({{&c0, &eval}, {&c1, &other}, {&c0, &new_scene}, {&c0, &eval}});
  EXPECT_EQ(key(got[0]), on_old);
  EXPECT_EQ(key(got[1]), of_other);
  EXPECT_TRUE(statusOf(got[2]).ok());
  EXPECT_EQ(key(got[3]), on_new);
}

TEST_F(ServiceBatch, APairLimitSplitsTheBatchAndChangesNoAnswer) {
  DaemonConfig c = vulkanConfig();
  c.limits.batch_pairs = 150 * 8;  // two requests of 4 rows on 150 points fit, a third does not
  ServiceCore small(c);
  std::vector<std::string> clients;
  std::vector<Call> calls;
  for (int i = 0; i < 5; ++i) {
    clients.push_back(client(i));
    ASSERT_TRUE(statusOf(small.handle(clients.back(), SceneCall{"s", SceneOp::Upload, scene(200 + i)})).ok());
    std::vector<MotionSpec> lin;
    for (const auto& m : motions(12, 20 + i))
      if (m.type != MotionType::Composite && lin.size() < 4) lin.push_back(m);
    calls.push_back(EvaluateCall{"s", "", lin});
  }
  std::vector<std::string> alone;
  std::vector<ServiceCore::BatchItem> items;
  for (size_t i = 0; i < calls.size(); ++i) {
    alone.push_back(key(small.handle(clients[i], calls[i])));
    items.push_back({&clients[i], &calls[i]});
  }
  const std::vector<Answer> got = small.handleBatch(items);
  for (size_t i = 0; i < calls.size(); ++i) EXPECT_EQ(key(got[i]), alone[i]) << "request " << i;
  const BatchCounters n = small.batchCounters();
  EXPECT_EQ(n.batches, 3) << "the batch in runs of 2, 2 and 1 (handle() alone is not counted)";
  EXPECT_EQ(n.largest, 2);
}

// handleBatch on the CPU backend (ClearanceEvaluator's default evaluateGroups, one group after
// another): the same path without a Vulkan device, so that the ASan build (which skips lavapipe)
// runs it too; every answer equal to handle()'s, errors included.
TEST(ServiceBatchCpu, HandleBatchAnswersAsHandleDoes) {
  DaemonConfig c = vulkanConfig();
  c.backend = "cpu";
  c.cpu_threads = 1;
  ServiceCore core(c);
  std::vector<std::string> clients;
  std::vector<Call> calls;
  for (int i = 0; i < 4; ++i) {
    clients.push_back("cpu-" + std::to_string(i));
    ASSERT_TRUE(statusOf(core.handle(clients.back(), SceneCall{"s", SceneOp::Upload, scene(300 + i)})).ok());
  }
  calls.push_back(EvaluateCall{"s", "", motions(5, 31)});
  calls.push_back(FindFreeCall{"s", "", motions(4, 32), 0.005});
  auto bad = motions(3, 33);
  bad[2].segments[0].q0[0] = std::numeric_limits<double>::infinity();
  calls.push_back(EvaluateCall{"s", "", bad});
  calls.push_back(EvaluateCall{"missing", "", motions(2, 34)});
  std::vector<std::string> alone;
  std::vector<ServiceCore::BatchItem> items;
  for (size_t i = 0; i < calls.size(); ++i) {
    alone.push_back(key(core.handle(clients[i], calls[i])));
    items.push_back({&clients[i], &calls[i]});
  }
  const std::vector<Answer> got = core.handleBatch(items);
  for (size_t i = 0; i < calls.size(); ++i) EXPECT_EQ(key(got[i]), alone[i]) << "request " << i;
  EXPECT_EQ(statusOf(got[2]).code, StatusCode::InvalidArgument);
  EXPECT_EQ(statusOf(got[3]).code, StatusCode::NotFound);
  EXPECT_EQ(core.batchCounters().largest, 2);
}

TEST(ServiceBatchConfig, BatchKeysAreValidatedAndOnlyVulkanBatches) {
  const std::string head = R"({"models": [{"file": "a.safetensors", "robot": "r.urdf"}], "limits": )";
  const auto parsed = DaemonConfig::fromJsonText(head + R"({"batch_requests": 4, "batch_pairs": 1000}})", "/x", "t.json");
  EXPECT_EQ(parsed.limits.batch_requests, 4u);
  EXPECT_EQ(parsed.limits.batch_pairs, 1000u);
  EXPECT_EQ(DaemonConfig{}.limits.batch_requests, 16u);
  for (const char* bad : {R"({"batch_requests": 0}})", R"({"batch_requests": 257}})", R"({"batch_pairs": 0}})",
                          R"({"batch_requests": -1}})", R"({"batch_pairs": "many"}})"}) {
    try {
      DaemonConfig::fromJsonText(head + bad, "/x", "t.json");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("limits.batch_"), std::string::npos) << e.what();
    }
  }
  DaemonConfig cpu = vulkanConfig();
  cpu.backend = "cpu";
  cpu.cpu_threads = 1;
  EXPECT_EQ(ServiceCore(cpu).batchLimit(), 1) << "CPU workers run requests side by side instead";
}

}  // namespace
