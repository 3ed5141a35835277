// sweptd end to end over DDS on loopback (run_isolated.sh: a fresh network namespace where
// possible): the daemon in process (or as a child process, for signals), several concurrent
// clients, answers compared with the in-process library (CpuEvaluator, and evaluateReference in
// double precision), every bad input, partitions, deadlines, SIGTERM.
//
// Inputs: random networks (Network::random, fixed seeds) stamped with the KR6's URDF hash, so that
// requireCompatible passes as it would for a trained model; random clouds around the robot and
// random configurations within the joint limits, fixed seeds. Networks are small (width 32, two
// blocks) so that the suite stays fast; the wire and the daemon do not care about the size.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "../support/kr6_fixture.hpp"
#include "daemon.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"
#include "swept_client/client.hpp"

extern char** environ;

namespace fs = std::filesystem;
using namespace swept;
using namespace swept::service;
using namespace std::chrono_literals;

namespace {

using test::kr6;
using test::kUrdf;

fs::path testDir() { return test::scratchDir("swept_it"); }

Network randomNetwork(const std::string& motion_type, uint64_t seed, int width = 32, int blocks = 2) {
  Network net = Network::random(kr6().dof(), width, blocks, seed);
  net.info.robot = kr6().name();
  net.info.robot_hash = kr6().urdfHash();
  net.info.motion_type = motion_type;
  net.info.training = R"({"epochs": 0, "test_mae_mm": 4.2, "note": "random weights for tests, record shaped as tools/train writes it"})";
  return net;
}

DaemonConfig testConfig(const std::string& partition) {
  DaemonConfig c;
  const fs::path lin = testDir() / "lin.safetensors", spl = testDir() / "spl.safetensors";
  if (!fs::exists(lin)) randomNetwork("linear", 11).save(lin.string());
  if (!fs::exists(spl)) randomNetwork("spline", 12).save(spl.string());
  c.models = {{"lin", lin.string(), kUrdf}, {"spl", spl.string(), kUrdf}};
  c.backend = "cpu";
  c.cpu_threads = 1;
  // These tests compare the wire's answers with the unculled CpuEvaluator (Reference below);
  // culling's own answers are tested in tests/unit/service/test_service_core.cpp.
  c.cull.enabled = false;
  c.limits.points_per_scene = 4000;
  c.limits.motions_per_request = 64;
  c.limits.segments_per_motion = 4;
  c.limits.scenes = 6;
  c.limits.scene_memory_bytes = 400'000;
  c.dds.partition = partition;
  c.log_level = "warn";
  return c;
}

std::string uniquePartition(const std::string& what) { return "swept-it-" + what + "-" + std::to_string(::getpid()); }

std::vector<float> randomCloud(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> xy(-1.0f, 1.0f), z(0.0f, 1.2f);
  std::vector<float> p;
  for (int i = 0; i < n; ++i) p.insert(p.end(), {xy(rng), xy(rng), z(rng)});
  return p;
}

SceneSpec cloudScene(std::vector<float> points) {
  SceneSpec s;
  s.points = std::move(points);
  return s;
}

std::vector<double> randomQ(std::mt19937_64& rng) {
  const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
  std::vector<double> q(kr6().dof());
  for (int j = 0; j < kr6().dof(); ++j) q[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
  return q;
}

// A mix of every motion type: linear, spline, and composites of 2-3 chained segments.
std::vector<MotionSpec> randomMotions(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<MotionSpec> motions;
  for (int i = 0; i < n; ++i) {
    MotionSpec m;
    m.type = static_cast<MotionType>(i % 3);
    if (m.type == MotionType::Composite) {
      std::vector<double> q = randomQ(rng);
      for (int s = 0; s < 2 + i % 2; ++s) {
        std::vector<double> next = randomQ(rng);
        m.segments.push_back({s % 2 ? MotionType::Spline : MotionType::Linear, q, next});
        q = next;
      }
    } else {
      m.segments.push_back({m.type, randomQ(rng), randomQ(rng)});
    }
    motions.push_back(m);
  }
  return motions;
}

ClientOptions clientOptions(const std::string& partition, const std::string& id) {
  ClientOptions o;
  o.partition = partition;
  o.client_id = id;
  o.connect_timeout = 10s;
  return o;
}

// The in-process library's answer: each segment through CpuEvaluator on its own, min over segments.
struct Reference {
  CpuEvaluator lin{randomNetwork("linear", 11), CpuEvaluator::Precision::Fp32, 1};
  CpuEvaluator spl{randomNetwork("spline", 12), CpuEvaluator::Precision::Fp32, 1};

  float segmentClearance(const std::vector<float>& cloud, const SegmentSpec& s, int* point = nullptr) {
    const int dof = kr6().dof();
    PointCloud pc = Eigen::Map<const PointCloud>(cloud.data(), static_cast<Eigen::Index>(cloud.size() / 3), 3);
    MotionBatch b(1, 2 * dof);
    for (int j = 0; j < dof; ++j) {
      b(0, j) = static_cast<float>(s.q0[j]);
      b(0, dof + j) = static_cast<float>(s.q1[j]);
    }
    const auto r = (s.type == MotionType::Linear ? lin : spl).evaluate(pc, b);
    if (point) *point = r.motions[0].point;
    return r.motions[0].distance;
  }

  void expectMatches(const std::vector<float>& cloud, const std::vector<MotionSpec>& motions, const EvaluateAnswer& a) {
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    ASSERT_EQ(a.motions.size(), motions.size());
    for (size_t m = 0; m < motions.size(); ++m) {
      float best = std::numeric_limits<float>::infinity();
      for (const auto& s : motions[m].segments) best = std::min(best, segmentClearance(cloud, s));
      // Batching several motions together may reorder float sums inside the evaluator; 1e-5 m is
      // far below anything a clearance means and far above fp32 reordering noise at these sizes.
      EXPECT_NEAR(a.motions[m].clearance, best, 1e-5) << "motion " << m;
      // The reported point and segment attain the reported clearance.
      const auto& ans = a.motions[m];
      ASSERT_LT(ans.segment_index, motions[m].segments.size());
      ASSERT_LT(ans.point_index, cloud.size() / 3);
      for (int c = 0; c < 3; ++c) EXPECT_EQ(ans.point[c], cloud[3 * ans.point_index + c]);
      std::vector<float> one(cloud.begin() + 3 * ans.point_index, cloud.begin() + 3 * ans.point_index + 3);
      EXPECT_NEAR(segmentClearance(one, motions[m].segments[ans.segment_index]), ans.clearance, 1e-5) << "motion " << m;
    }
  }
};

class ServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    partition_ = uniquePartition(::testing::UnitTest::GetInstance()->current_test_info()->name());
    daemon_ = std::make_unique<Daemon>(testConfig(partition_));
  }
  void TearDown() override { daemon_.reset(); }

  std::string partition_;
  std::unique_ptr<Daemon> daemon_;
};

}  // namespace

TEST_F(ServiceTest, ConcurrentClientsGetTheInProcessLibrarysAnswers) {
  // Four clients at once, each with its own cloud under the SAME scene id: scenes are per client,
  // so each must get answers for its own cloud.
  constexpr int kClients = 4;
  std::vector<std::future<void>> done;
  for (int c = 0; c < kClients; ++c) {
    done.push_back(std::async(std::launch::async, [this, c] {
      Client client(clientOptions(partition_, "client-" + std::to_string(c)));
      const std::vector<float> cloud = randomCloud(300 + 50 * c, 100 + c);
      SceneSpec scene;
      scene.points = cloud;
      const SceneAnswer up = client.uploadScene("cell", scene);
      ASSERT_TRUE(up.status.ok()) << up.status.message;
      EXPECT_EQ(up.points, cloud.size() / 3);
      Reference ref;
      for (int r = 0; r < 3; ++r) {
        const auto motions = randomMotions(7 + r, 1000 * c + r);
        ref.expectMatches(cloud, motions, client.evaluate("cell", motions));
      }
    }));
  }
  for (auto& f : done) f.get();

  // And the library's float evaluator against the double-precision oracle, through the service.
  Client client(clientOptions(partition_, "oracle"));
  const std::vector<float> cloud = randomCloud(40, 7);
  ASSERT_TRUE(client.uploadScene("small", cloudScene(cloud)).status.ok());
  const auto motions = randomMotions(3, 8);
  const auto a = client.evaluate("small", motions);
  ASSERT_TRUE(a.status.ok()) << a.status.message;
  const Network lin = randomNetwork("linear", 11);
  const auto& seg = motions[0].segments[0];  // a linear motion
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < cloud.size() / 3; ++i) {
    best = std::min(best, evaluateReference(lin, Eigen::Vector3d(cloud[3 * i], cloud[3 * i + 1], cloud[3 * i + 2]),
                                            Eigen::Map<const Eigen::VectorXd>(seg.q0.data(), 6),
                                            Eigen::Map<const Eigen::VectorXd>(seg.q1.data(), 6)));
  }
  EXPECT_NEAR(a.motions[0].clearance, best, 1e-4);
}

TEST_F(ServiceTest, EveryBadInputGetsAnErrorNamingItAndDisturbsNoOneElse) {
  // Client "good" evaluates all along; its answers must stay those of the library.
  std::atomic<bool> stop{false};
  auto good = std::async(std::launch::async, [&] {
    Client client(clientOptions(partition_, "good"));
    const std::vector<float> cloud = randomCloud(200, 3);
    EXPECT_TRUE(client.uploadScene("cell", cloudScene(cloud)).status.ok());
    Reference ref;
    int rounds = 0;
    while (!stop || rounds < 3) {
      const auto motions = randomMotions(5, 77 + rounds);
      ref.expectMatches(cloud, motions, client.evaluate("cell", motions));
      ++rounds;
    }
    return rounds;
  });

  Client bad(clientOptions(partition_, "bad"));
  const std::vector<float> cloud = randomCloud(100, 4);
  ASSERT_TRUE(bad.uploadScene("cell", cloudScene(cloud)).status.ok());
  const std::vector<double> q0{0, -1.5, 1.5, 0, 0.5, 0}, q1{0.5, -1.2, 1.2, 0.3, -0.5, 1};
  auto linear = [](std::vector<double> a, std::vector<double> b) {
    return MotionSpec{MotionType::Linear, {{MotionType::Linear, std::move(a), std::move(b)}}};
  };
  auto with = [&](size_t joint, double value) {
    std::vector<double> q = q0;
    q[joint] = value;
    return q;
  };
  struct Case {
    const char* what;
    Call call;
    StatusCode code;
    std::string message;  // a substring the message must hold
  };
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  std::vector<float> nan_cloud = cloud;
  nan_cloud[7] = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Case> cases = {
      {"NaN joint", EvaluateCall{"cell", "", {linear(q0, with(2, nan))}}, StatusCode::InvalidArgument,
       "motion 0: q1[2] (joint_a3): expected a finite value"},
      {"infinite joint", EvaluateCall{"cell", "", {linear(with(4, inf), q1)}}, StatusCode::InvalidArgument,
       "motion 0: q0[4] (joint_a5): expected a finite value"},
      {"wrong joint count", EvaluateCall{"cell", "", {linear(q0, q1), linear({0, 0, 0, 0, 0}, q1)}},
       StatusCode::InvalidArgument, "motion 1: q0: expected 6 joint values for robot 'kr6r900', got 5"},
      {"joint outside limits", EvaluateCall{"cell", "", {linear(q0, with(0, 3.5))}}, StatusCode::InvalidArgument,
       "motion 0: q1[0] (joint_a1) = 3.5 rad is outside its limits"},
      {"empty cloud", SceneCall{"empty", SceneOp::Upload, {}}, StatusCode::InvalidArgument, "empty cloud"},
      {"oversize cloud", SceneCall{"big", SceneOp::Upload, cloudScene(randomCloud(4001, 5))}, StatusCode::ResourceExhausted,
       "expected at most 4000 points (limits.points_per_scene), got 4001"},
      {"NaN in cloud", SceneCall{"nan", SceneOp::Upload, cloudScene(nan_cloud)}, StatusCode::InvalidArgument,
       "scene point 2 coordinate 1: expected a finite value"},
      {"unknown scene", EvaluateCall{"nowhere", "", {linear(q0, q1)}}, StatusCode::NotFound,
       "scene 'nowhere' is not cached for this client (cached: cell)"},
      {"another client's scene", EvaluateCall{"cell-of-good", "", {linear(q0, q1)}}, StatusCode::NotFound, "not cached"},
      {"unknown model", EvaluateCall{"cell", "nope", {linear(q0, q1)}}, StatusCode::NotFound,
       "model 'nope' is not loaded (loaded: lin (linear), spl (spline))"},
      {"model of another type", EvaluateCall{"cell", "spl", {linear(q0, q1)}}, StatusCode::InvalidArgument,
       "model 'spl' evaluates spline segments, got a linear segment"},
      {"linear motion with two segments",
       EvaluateCall{"cell", "", {{MotionType::Linear, {{MotionType::Linear, q0, q1}, {MotionType::Linear, q1, q0}}}}},
       StatusCode::InvalidArgument, "motion 0: a linear motion has exactly one segment, got 2"},
      {"motion without segments", EvaluateCall{"cell", "", {{MotionType::Composite, {}}}}, StatusCode::InvalidArgument,
       "motion 0: expected at least one segment, got none"},
      {"unchained composite",
       EvaluateCall{"cell", "", {{MotionType::Composite, {{MotionType::Linear, q0, q1}, {MotionType::Spline, q0, q1}}}}},
       StatusCode::InvalidArgument, "segment 1 q0"},
      {"composite segment", EvaluateCall{"cell", "", {{MotionType::Composite, {{MotionType::Composite, q0, q1}}}}},
       StatusCode::InvalidArgument, "motion 0 segment 0 type: expected LINEAR or SPLINE, got COMPOSITE"},
      {"segment type differs from motion", EvaluateCall{"cell", "", {{MotionType::Spline, {{MotionType::Linear, q0, q1}}}}},
       StatusCode::InvalidArgument, "a spline motion's segment is spline, got linear"},
      {"too many segments",
       EvaluateCall{"cell", "", {{MotionType::Composite, std::vector<SegmentSpec>(5, {MotionType::Linear, q0, q0})}}},
       StatusCode::ResourceExhausted, "expected at most 4 segments"},
      {"no motions", EvaluateCall{"cell", "", {}}, StatusCode::InvalidArgument, "expected at least 1 motion"},
      {"too many motions", EvaluateCall{"cell", "", std::vector<MotionSpec>(65, linear(q0, q1))},
       StatusCode::ResourceExhausted, "expected at most 64 per request"},
      {"scene id too long", EvaluateCall{std::string(70, 's'), "", {linear(q0, q1)}}, StatusCode::InvalidArgument,
       "scene id: expected at most 64 characters"},
      {"upload over an existing id", SceneCall{"cell", SceneOp::Upload, cloudScene(cloud)}, StatusCode::AlreadyExists,
       "already cached"},
      {"drop of an unknown scene", SceneCall{"nowhere", SceneOp::Drop, {}}, StatusCode::NotFound, "not cached"},
  };
  for (const Case& c : cases) {
    const Answer a = bad.call(c.call);
    EXPECT_EQ(statusOf(a).code, c.code) << c.what << ": " << statusOf(a).message;
    EXPECT_NE(statusOf(a).message.find(c.message), std::string::npos)
        << c.what << ": expected the message to hold \"" << c.message << "\", got \"" << statusOf(a).message << "\"";
  }
  // The bad client's own scene is intact and it is still served.
  Reference ref;
  const auto motions = randomMotions(4, 9);
  ref.expectMatches(cloud, motions, bad.evaluate("cell", motions));
  stop = true;
  EXPECT_GE(good.get(), 3);
}

TEST_F(ServiceTest, SceneCacheLimitsAndInfo) {
  Client client(clientOptions(partition_, "scenes"));
  const auto cloud = randomCloud(1000, 6);
  const SceneAnswer first = client.uploadScene("a", cloudScene(cloud));
  EXPECT_TRUE(first.status.ok());
  const SceneAnswer replaced = client.uploadScene("a", cloudScene(randomCloud(500, 7)), /*replace=*/true);
  EXPECT_TRUE(replaced.status.ok());
  EXPECT_EQ(replaced.points, 500u);
  EXPECT_EQ(replaced.scenes_cached, 1u);
  // A scene costs its cloud (12 bytes a point) and the cloud's index (a sorted copy, per point a
  // cell and an order entry, per occupied cell a ball and a start): more than the cloud, at most
  // 32 bytes a point and 20 a cell, and a cell per point at most.
  EXPECT_GT(replaced.bytes, 500u * 12);
  EXPECT_LE(replaced.bytes, 500u * (32 + 20));
  EXPECT_GT(first.bytes, replaced.bytes);
  // 400,000 bytes hold 6 clouds of 1,000 points (about 50,000 bytes each) but the count limit (6)
  // comes first.
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(client.uploadScene("s" + std::to_string(i), cloudScene(cloud)).status.ok());
  const SceneAnswer full = client.uploadScene("one-more", cloudScene(cloud));
  EXPECT_EQ(full.status.code, StatusCode::ResourceExhausted);
  EXPECT_NE(full.status.message.find("limit of 6 scenes"), std::string::npos) << full.status.message;
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(client.dropScene("s" + std::to_string(i)).status.ok());
  // Scenes of 4,000 points (the point limit) until the memory limit refuses one: the refusal
  // quotes what the cache holds, which is what the accepted scenes said they cost.
  uint64_t held = replaced.bytes;
  int heavy = 0;
  for (;; ++heavy) {
    ASSERT_LT(heavy, 6) << "the memory limit never refused a scene";
    const SceneAnswer h = client.uploadScene("h" + std::to_string(heavy), cloudScene(randomCloud(4000, 8 + heavy)));
    if (!h.status.ok()) {
      EXPECT_EQ(h.status.code, StatusCode::ResourceExhausted);
      EXPECT_NE(h.status.message.find("bytes; the cache holds " + std::to_string(held) + " of its limit of 400000"),
                std::string::npos) << h.status.message;
      break;
    }
    held += h.bytes;
    EXPECT_LE(held, 400'000u);
  }
  EXPECT_GE(heavy, 1);

  const InfoAnswer info = client.info();
  ASSERT_TRUE(info.status.ok()) << info.status.message;
  ASSERT_EQ(info.models.size(), 2u);
  EXPECT_EQ(info.models[0].name, "lin");
  EXPECT_EQ(info.models[0].motion_type, "linear");
  EXPECT_EQ(info.models[1].motion_type, "spline");
  EXPECT_EQ(info.models[0].robot_hash, kr6().urdfHash());
  EXPECT_EQ(info.models[0].architecture, "2 blocks x 32, input x,y,z,q0[6],q1[6]");
  EXPECT_DOUBLE_EQ(info.models[0].measured_mae_m, 0.0042);
  EXPECT_NE(info.device.find("cpu"), std::string::npos) << info.device;
  EXPECT_EQ(info.scenes_cached, 1u + heavy);
  EXPECT_EQ(info.scene_bytes, held);
  EXPECT_EQ(info.queue_depth, 0u);
  EXPECT_EQ(info.points_per_scene_limit, 4000u);
}

TEST_F(ServiceTest, ParticipantOutsideThePartitionGetsNoAnswers) {
  ClientOptions outside = clientOptions("some-other-cell", "intruder");
  outside.connect_timeout = 1500ms;
  outside.request_timeout = 300ms;
  outside.reply_grace = 200ms;
  Client intruder(outside);
  EXPECT_FALSE(intruder.waitForService(0ms));
  const InfoAnswer no = intruder.info();
  EXPECT_EQ(no.status.code, StatusCode::NoReply) << no.status.message;
  EXPECT_NE(no.status.message.find("no participant reads this client's requests"), std::string::npos) << no.status.message;
  EXPECT_NE(no.status.message.find("partition 'some-other-cell'"), std::string::npos) << no.status.message;
  const SceneAnswer up = intruder.uploadScene("cell", cloudScene(randomCloud(10, 1)));
  EXPECT_EQ(up.status.code, StatusCode::NoReply);
  // The daemon never heard of it: only the insider's own info request was served.
  Client insider(clientOptions(partition_, "insider"));
  const InfoAnswer info = insider.info();
  ASSERT_TRUE(info.status.ok()) << info.status.message;
  EXPECT_EQ(info.scenes_cached, 0u);
  EXPECT_EQ(info.requests_served, 0u);  // counted after its own reply is written
}

TEST_F(ServiceTest, RequestPastItsDeadlineGetsATimeoutStatus) {
  Client client(clientOptions(partition_, "hurried"));
  ASSERT_TRUE(client.uploadScene("cell", cloudScene(randomCloud(4000, 11))).status.ok());
  // 4,000 points x 64 motions x ~3,500 multiply-adds: ~0.9 GMAC, far more than 1 ms on any CPU.
  const auto motions = randomMotions(64, 12);
  const Answer late = client.call(EvaluateCall{"cell", "", motions}, 1ms);
  EXPECT_EQ(statusOf(late).code, StatusCode::DeadlineExceeded) << statusOf(late).message;
  EXPECT_NE(statusOf(late).message.find("deadline of 1 ms"), std::string::npos) << statusOf(late).message;
  // With time enough the same request is answered.
  EXPECT_TRUE(client.evaluate("cell", motions).status.ok());
}

namespace {

struct Child {
  pid_t pid = -1;
  fs::path log;
};

Child spawnSweptd(const std::vector<std::string>& args, const std::vector<std::string>& extra_env) {
  Child c;
  c.log = testDir() / ("sweptd_" + std::to_string(::getpid()) + "_" + std::to_string(std::rand()) + ".log");
  std::vector<std::string> argv_s{SWEPTD_PATH};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) env_s.emplace_back(*e);
  env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> env;
  for (auto& e : env_s) env.push_back(e.data());
  env.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, c.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  EXPECT_EQ(posix_spawn(&c.pid, SWEPTD_PATH, &fa, nullptr, argv.data(), env.data()), 0);
  posix_spawn_file_actions_destroy(&fa);
  return c;
}

int waitExit(pid_t pid, std::chrono::seconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (std::chrono::steady_clock::now() < until) {
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(20ms);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

}  // namespace

TEST(Sweptd, WithoutAShippedModelSaysSoAndExitsNonZero) {
  const Child c = spawnSweptd({}, {"SWEPT_ASSETS_DIR=" + (testDir() / "no-assets").string()});
  EXPECT_EQ(waitExit(c.pid, 30s), 1);
  const std::string log = readAll(c.log);
  // Every file it would have taken, the default first.
  EXPECT_NE(log.find("no shipped model: expected one of " +
                     (testDir() / "no-assets/models/kr6r900_linear_bound_q20.safetensors").string()),
            std::string::npos)
      << log;
  EXPECT_NE(log.find((testDir() / "no-assets/models/kr6r900_linear.safetensors").string()), std::string::npos) << log;
}

TEST(Sweptd, SigtermAnswersWorkInFlightAndRefusesQueuedWorkThenExitsCleanly) {
  const std::string partition = uniquePartition("sigterm");
  // A wider network than elsewhere (64 x 3 blocks, ~16,000 multiply-adds per evaluation), so that
  // one request lasts long enough to be caught in flight.
  const fs::path big = testDir() / "big_lin.safetensors";
  randomNetwork("linear", 21, 64, 3).save(big.string());
  const fs::path config = testDir() / "sigterm.json";
  std::ofstream(config) << R"({"models": [{"name": "lin", "file": ")" << big.string() << R"(", "robot": ")" << kUrdf
                        << R"("}], "backend": "cpu", "cpu_threads": 1, "limits": {"points_per_scene": 4000,
                        "motions_per_request": 1024}, "dds": {"partition": ")"
                        << partition << R"("}})";
  const Child c = spawnSweptd({"--config", config.string()}, {});
  ClientOptions options = clientOptions(partition, "stopper");
  options.request_timeout = 120s;
  Client client(options);
  ASSERT_TRUE(client.waitForService(20s)) << readAll(c.log);
  ASSERT_TRUE(client.uploadScene("cell", cloudScene(randomCloud(4000, 13))).status.ok());
  // One request big enough to be in flight when the signal comes (4,000 x 1,024 evaluations,
  // ~65 GMAC: seconds on one core), two behind it in the same client's queue.
  std::vector<MotionSpec> linear_only;
  for (const auto& m : randomMotions(3 * 1024, 14)) {
    if (m.type == MotionType::Linear) linear_only.push_back(m);
  }
  linear_only.resize(1024);
  auto first = std::async(std::launch::async, [&] { return client.evaluate("cell", linear_only); });
  std::this_thread::sleep_for(100ms);
  auto second = std::async(std::launch::async, [&] { return client.evaluate("cell", {linear_only[0]}); });
  auto third = std::async(std::launch::async, [&] { return client.evaluate("cell", {linear_only[1]}); });
  // Info is answered beside the work: wait until both followers are queued behind the first.
  const auto until = std::chrono::steady_clock::now() + 20s;
  uint32_t depth = 0;
  while (std::chrono::steady_clock::now() < until && (depth = client.info().queue_depth) < 2) std::this_thread::sleep_for(5ms);
  ASSERT_EQ(depth, 2u) << "the first request finished before the others queued; make it bigger";
  ASSERT_EQ(kill(c.pid, SIGTERM), 0);
  const EvaluateAnswer a1 = first.get(), a2 = second.get(), a3 = third.get();
  EXPECT_TRUE(a1.status.ok()) << a1.status.message;
  EXPECT_EQ(a1.motions.size(), 1024u);
  EXPECT_EQ(a2.status.code, StatusCode::ShuttingDown) << a2.status.message;
  EXPECT_EQ(a3.status.code, StatusCode::ShuttingDown) << a3.status.message;
  EXPECT_EQ(waitExit(c.pid, 30s), 0) << readAll(c.log);
  const std::string log = readAll(c.log);
  EXPECT_NE(log.find("signal SIGTERM: stopping"), std::string::npos) << log;
  EXPECT_NE(log.find("kind=evaluate scene=cell motions=1024 segments=1024"), std::string::npos) << log;
  EXPECT_NE(log.find("status=shutting_down"), std::string::npos) << log;
}

#include "swept/exact_checker.hpp"
#include "swept/gcc_nn.hpp"
#include "swept/scene.hpp"

namespace {

// Three boxes around the KR6 (base at the origin, stretched along +x at q = 0): a table under
// the reach, a wall at x = 0.75 and a pillar behind; random motions then split into free and not.
std::vector<SceneBoxSpec> cellBoxes() {
  std::vector<SceneBoxSpec> boxes(3);
  boxes[0].X_WG.position = {0.5, 0, -0.05};
  boxes[0].size = {0.6, 0.6, 0.1};
  boxes[1].X_WG.position = {0.75, 0, 0.5};
  boxes[1].size = {0.1, 1.5, 1.0};
  boxes[2].X_WG.position = {-0.5, 0.4, 0.5};
  boxes[2].X_WG.orientation = {0, 0, std::sin(0.3), std::cos(0.3)};
  boxes[2].size = {0.2, 0.2, 1.0};
  return boxes;
}

Scene libraryScene(const std::vector<SceneBoxSpec>& boxes, const std::vector<float>& cloud) {
  Scene s;
  for (const auto& b : boxes) {
    Pose X = Pose::Identity();
    X.translation() = Eigen::Vector3d(b.X_WG.position[0], b.X_WG.position[1], b.X_WG.position[2]);
    X.linear() = Eigen::Quaterniond(b.X_WG.orientation[3], b.X_WG.orientation[0], b.X_WG.orientation[1], b.X_WG.orientation[2])
                     .toRotationMatrix();
    s.boxes.push_back({X, Eigen::Vector3d(b.size[0], b.size[1], b.size[2])});
  }
  s.points = Eigen::Map<const PointCloud>(cloud.data(), static_cast<Eigen::Index>(cloud.size() / 3), 3);
  return s;
}

Motion toMotion(const MotionSpec& spec) {
  auto seg = [](const SegmentSpec& s) -> Segment {
    const Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(s.q0.data(), s.q0.size());
    const Eigen::VectorXd q1 = Eigen::Map<const Eigen::VectorXd>(s.q1.data(), s.q1.size());
    if (s.type == MotionType::Linear) return LinearMotion{q0, q1};
    return SplineMotion{q0, q1};
  };
  if (spec.type == MotionType::Composite) {
    CompositeMotion c;
    for (const auto& s : spec.segments) c.segments.push_back(seg(s));
    return c;
  }
  const Segment s = seg(spec.segments[0]);
  if (spec.type == MotionType::Linear) return std::get<LinearMotion>(s);
  return std::get<SplineMotion>(s);
}

}  // namespace

TEST_F(ServiceTest, FindFirstFreeIsTheLibrarysGccNnAndTheExactCheckerAgrees) {
  Client client(clientOptions(partition_, "planner"));
  const std::vector<float> cloud = randomCloud(300, 21);
  SceneSpec scene;
  scene.points = cloud;
  scene.boxes = cellBoxes();
  const SceneAnswer up = client.uploadScene("cell", scene);
  ASSERT_TRUE(up.status.ok()) << up.status.message;
  const Scene lib_scene = libraryScene(scene.boxes, cloud);
  ExactChecker exact(kr6(), lib_scene);
  // Linear motions only on the library side's single evaluator; seeds chosen so that the set holds
  // both free and colliding motions for the 5 mm margin.
  std::vector<MotionSpec> specs;
  for (const auto& m : randomMotions(30, 22)) {
    if (m.type == MotionType::Linear) specs.push_back(m);
  }
  std::vector<Motion> motions;
  for (const auto& s : specs) motions.push_back(toMotion(s));
  CpuEvaluator lin(randomNetwork("linear", 11), CpuEvaluator::Precision::Fp32, 1);
  int colliding = 0;
  for (const auto& m : motions) colliding += exact.check(m, CheckMode::Discrete, 0.005).free ? 0 : 1;
  ASSERT_GT(colliding, 0) << "the set must hold colliding motions, or GCC-NN's order is not exercised";
  ASSERT_LT(colliding, static_cast<int>(motions.size()));
  for (const double margin : {0.005, 0.2, 10.0}) {  // 10 m: nothing is free
    GccOptions options;
    options.margin = margin;
    GccNn library(exact, lin, options);
    const GccOutcome expected = library.run(motions, lib_scene.points);
    const FindFreeAnswer a = client.findFirstFree("cell", specs, margin);
    ASSERT_TRUE(a.status.ok()) << a.status.message;
    ASSERT_EQ(a.found, expected.motion.has_value()) << "margin " << margin;
    if (margin == 0.005) {
      EXPECT_TRUE(a.found);
    }
    if (margin == 10.0) {
      EXPECT_FALSE(a.found);
    }
    EXPECT_EQ(a.exact_checks, static_cast<uint32_t>(expected.exact_checks));
    if (a.found) {
      EXPECT_EQ(a.motion_index, static_cast<uint32_t>(*expected.motion));
      EXPECT_DOUBLE_EQ(a.exact_clearance, *expected.clearance);
      // Independently: the answer is free by the exact checker's own discrete check.
      const ExactResult check = exact.check(motions[a.motion_index], CheckMode::Discrete, margin);
      EXPECT_TRUE(check.free);
      EXPECT_GT(*check.clearance, margin);
    } else {
      for (const auto& m : motions) EXPECT_FALSE(exact.check(m, CheckMode::Discrete, margin).free);
    }
  }
  // A composite mixing linear and spline segments goes to both models.
  const auto mixed = randomMotions(3, 23);
  const FindFreeAnswer m = client.findFirstFree("cell", mixed, 0.0);
  EXPECT_TRUE(m.status.ok()) << m.status.message;

  // Bad input of its own.
  EXPECT_EQ(client.findFirstFree("cell", specs, -0.01).status.code, StatusCode::InvalidArgument);
  EXPECT_NE(client.findFirstFree("cell", specs, std::nan("")).status.message.find("margin: expected a finite value >= 0"),
            std::string::npos);
  ASSERT_TRUE(client.uploadScene("cloud-only", cloudScene(cloud)).status.ok());
  const FindFreeAnswer none = client.findFirstFree("cloud-only", specs, 0.005);
  EXPECT_EQ(none.status.code, StatusCode::InvalidArgument);
  EXPECT_NE(none.status.message.find("needs geometry for the exact checker"), std::string::npos) << none.status.message;
  SceneSpec both = scene;
  both.cloud_for_exact = true;
  const SceneAnswer refused = client.uploadScene("both", both);
  EXPECT_EQ(refused.status.code, StatusCode::InvalidArgument);
  EXPECT_NE(refused.status.message.find("got both"), std::string::npos) << refused.status.message;
}

#if SWEPT_SERVICE_HAVE_VK
#include "swept/vk_engine.hpp"


// The backend is a config choice: the same calls through a Vulkan-backed core (lavapipe here)
// answer as the CPU-backed one, within the fp16 tolerance tests/gpu uses (0.5 mm).
TEST(ServiceBackends, VulkanBackendAnswersAsTheCpuBackend) {
  bool has_cpu_device = false;
  for (const std::string& d : VkEngine::listDevices()) has_cpu_device |= d.find("(CPU") != std::string::npos;
  if (!has_cpu_device) GTEST_SKIP() << "no CPU Vulkan device (lavapipe) here";
#if defined(__SANITIZE_ADDRESS__)
  // Mesa's lavapipe leaks small buffers per device inside the driver (LeakSanitizer reports them
  // from an unloaded module, so they cannot be suppressed); the service's own memory errors are
  // covered by every other test here under ASan.
  GTEST_SKIP() << "lavapipe's own leaks fail LeakSanitizer";
#endif
  DaemonConfig cpu_config = testConfig("unused");
  DaemonConfig vk_config = cpu_config;
  vk_config.backend = "vulkan";
  vk_config.device = "cpu";
  ServiceCore cpu(cpu_config), vk(vk_config);
  EXPECT_NE(vk.info().device.find("vulkan"), std::string::npos) << vk.info().device;
  // 200 points x 6 motions: small, since lavapipe is slow and JIT-compiles on first use.
  const Call upload = SceneCall{"cell", SceneOp::Upload, cloudScene(randomCloud(200, 31))};
  ASSERT_TRUE(statusOf(cpu.handle("c", upload)).ok());
  ASSERT_TRUE(statusOf(vk.handle("c", upload)).ok());
  const Call evaluate = EvaluateCall{"cell", "", randomMotions(6, 32)};
  const auto a = std::get<EvaluateAnswer>(cpu.handle("c", evaluate));
  const auto b = std::get<EvaluateAnswer>(vk.handle("c", evaluate));
  ASSERT_TRUE(a.status.ok()) << a.status.message;
  ASSERT_TRUE(b.status.ok()) << b.status.message;
  ASSERT_EQ(a.motions.size(), b.motions.size());
  for (size_t k = 0; k < a.motions.size(); ++k) EXPECT_NEAR(a.motions[k].clearance, b.motions[k].clearance, 0.5e-3) << "motion " << k;
}

// The Vulkan daemon's one worker batches the requests that are waiting (limits.batch_requests):
// four clients at once over DDS, each with its own cloud, get exactly (bit for bit) what the same
// config's core answers each request alone, and a fifth client sending bad input at the same time
// gets its error every time without costing the others theirs.
TEST(ServiceBackends, VulkanDaemonBatchesConcurrentClientsAndEachGetsItsAnswerAlone) {
  bool has_cpu_device = false;
  for (const std::string& d : VkEngine::listDevices()) has_cpu_device |= d.find("(CPU") != std::string::npos;
  if (!has_cpu_device) GTEST_SKIP() << "no CPU Vulkan device (lavapipe) here";
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "lavapipe's own leaks fail LeakSanitizer";
#endif
  const std::string partition = uniquePartition("vkbatch");
  DaemonConfig config = testConfig(partition);
  config.backend = "vulkan";
  config.device = "cpu";
  ServiceCore alone(config);
  Daemon daemon(config);
  ASSERT_GT(daemon.core().batchLimit(), 1) << daemon.core().info().device;
  constexpr int kClients = 4, kRounds = 5;
  std::vector<std::vector<EvaluateAnswer>> got(kClients);
  std::vector<std::future<void>> done;
  for (int c = 0; c < kClients; ++c) {
    done.push_back(std::async(std::launch::async, [&, c] {
      Client client(clientOptions(partition, "vk-client-" + std::to_string(c)));
      ASSERT_TRUE(client.uploadScene("cell", cloudScene(randomCloud(400 + 50 * c, 300 + c))).status.ok());
      for (int r = 0; r < kRounds; ++r) got[c].push_back(client.evaluate("cell", randomMotions(8, 3000 + 10 * c + r)));
    }));
  }
  done.push_back(std::async(std::launch::async, [&] {
    Client client(clientOptions(partition, "vk-bad"));
    ASSERT_TRUE(client.uploadScene("cell", cloudScene(randomCloud(100, 9))).status.ok());
    auto bad = randomMotions(3, 10);
    bad[0].segments[0].q0[1] = 7.0;  // outside joint_a2's limits
    for (int r = 0; r < kRounds; ++r) {
      const auto a = client.evaluate("cell", bad);
      EXPECT_EQ(a.status.code, StatusCode::InvalidArgument) << a.status.message;
      EXPECT_NE(a.status.message.find("motion 0: q0[1]"), std::string::npos) << a.status.message;
    }
  }));
  for (auto& f : done) f.get();
  for (int c = 0; c < kClients; ++c) {
    const std::string me = "reference-" + std::to_string(c);
    ASSERT_TRUE(statusOf(alone.handle(me, SceneCall{"cell", SceneOp::Upload, cloudScene(randomCloud(400 + 50 * c, 300 + c))})).ok());
    ASSERT_EQ(got[c].size(), static_cast<size_t>(kRounds));
    for (int r = 0; r < kRounds; ++r) {
      const auto ref = std::get<EvaluateAnswer>(alone.handle(me, EvaluateCall{"cell", "", randomMotions(8, 3000 + 10 * c + r)}));
      const EvaluateAnswer& a = got[c][r];
      ASSERT_TRUE(a.status.ok()) << a.status.message;
      ASSERT_EQ(a.motions.size(), ref.motions.size());
      for (size_t k = 0; k < a.motions.size(); ++k) {
        EXPECT_EQ(a.motions[k].clearance, ref.motions[k].clearance) << "client " << c << " round " << r << " motion " << k;
        EXPECT_EQ(a.motions[k].point_index, ref.motions[k].point_index) << "client " << c << " round " << r << " motion " << k;
        EXPECT_EQ(a.motions[k].segment_index, ref.motions[k].segment_index);
      }
    }
  }
  const BatchCounters b = daemon.core().batchCounters();
  EXPECT_GT(b.largest, 1) << "five clients sending at once should have shared a submission (" << b.batches
                          << " network runs for " << b.requests << " requests)";
}
#endif
