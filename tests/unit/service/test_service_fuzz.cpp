// A property test of everything a client can send to ServiceCore's scene building, Evaluate and
// FindFirstFree: random scenes and motions made of extreme values (huge, tiny, denormal, NaN, inf,
// negative zero; leaves, coordinates, sizes, quaternions, joint values, margins, indices). It
// asserts: no crash (the suite also runs it under the Asan build: ASan + UBSan), no exception out
// of handle(), never INTERNAL, every refusal a message, and - the property that matters - an
// obstacle planted where the arm is at the start of motion 0 is never reported free through.
// Seeded: SWEPT_FUZZ_SEED and SWEPT_FUZZ_ROUNDS reproduce or extend a run.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "../../support/kr6_fixture.hpp"
#include "service_core.hpp"
#include "swept/kinematics.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"

namespace fs = std::filesystem;
using namespace swept;
using namespace swept::service;

namespace {

using test::kr6;
using test::kUrdf;

uint64_t envOr(const char* name, uint64_t fallback) {
  const char* v = std::getenv(name);
  return v ? std::strtoull(v, nullptr, 10) : fallback;
}

ServiceCore& core() {
  static ServiceCore c([] {
    const fs::path dir = fs::temp_directory_path() / ("swept_fuzz_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    DaemonConfig c;
    for (const char* type : {"linear", "spline"}) {
      Network net = Network::random(kr6().dof(), 8, 1, 3);
      net.info.robot = kr6().name();
      net.info.robot_hash = kr6().urdfHash();
      net.info.motion_type = type;
      const fs::path p = dir / (std::string(type) + ".safetensors");
      net.save(p.string());
      c.models.push_back({type, p.string(), kUrdf});
    }
    c.backend = "cpu";
    c.cpu_threads = 1;
    c.workers = 1;
    c.limits.points_per_scene = 400;
    c.limits.motions_per_request = 6;
    c.limits.segments_per_motion = 3;
    c.limits.scenes = 4;
    c.limits.scene_memory_bytes = 8 << 20;
    c.exact.mode = "decision";  // the fastest verdict: the fuzz wants many rounds
    c.exact.steps = 24;
    return c;
  }());
  return c;
}

class Gen {
 public:
  explicit Gen(uint64_t seed) : rng_(seed) {}

  bool coin(double p = 0.5) { return std::bernoulli_distribution(p)(rng_); }
  int upTo(int n) { return std::uniform_int_distribution<int>(0, n)(rng_); }
  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }

  /// A wild round draws extremes often; a tame one only in-range values (so that requests reach
  /// the exact checker, where a false "free" would show).
  void startRound() { wild_ = coin(0.4); }
  bool wild() const { return wild_; }
  bool odd(double p) { return wild_ && coin(p); }

  // Mostly sane values, in a wild round often one of the extremes a wire can carry.
  double value(double lo, double hi) {
    static const double extremes[] = {0.0, -0.0, 5e-324, -5e-324, 1e-310, 1e-30, 1e-12, 1e-7, 1e-6, 1e-5, 2e-5,
                                      1.0, -1.0, 1e4, -1e4, 1.0001e4, 1e5, 1e30, -1e30, 1e300, -1e300,
                                      std::numeric_limits<double>::max(), std::numeric_limits<double>::lowest(),
                                      std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                                      -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::epsilon()};
    if (!wild_ || coin(0.75)) return uniform(lo, hi);
    return extremes[upTo(std::size(extremes) - 1)];
  }
  float fvalue(double lo, double hi) { return static_cast<float>(value(lo, hi)); }  // 1e300 becomes inf

  WirePose pose() {
    WirePose p;
    for (auto& c : p.position) c = value(-1, 1);
    if (!odd(0.3)) {
      Eigen::Quaterniond q(uniform(-1, 1), uniform(-1, 1), uniform(-1, 1), uniform(-1, 1));
      if (q.norm() < 1e-3) q = Eigen::Quaterniond::Identity();
      q.normalize();
      p.orientation = {q.x(), q.y(), q.z(), q.w()};
    } else {
      for (auto& c : p.orientation) c = value(-1, 1);
    }
    return p;
  }

  std::vector<double> q() {
    const Eigen::VectorXd lo = kr6().samplingLower(), hi = kr6().samplingUpper();
    std::vector<double> out(odd(0.03) ? upTo(8) : 6);
    for (size_t j = 0; j < out.size(); ++j) out[j] = j < 6 && !odd(0.1) ? uniform(lo[j], hi[j]) : value(-4, 4);
    return out;
  }

  std::mt19937_64& rng() { return rng_; }

 private:
  std::mt19937_64 rng_;
  bool wild_ = false;
};

std::vector<MotionSpec> motionsFor(Gen& g) {
  std::vector<MotionSpec> out(1 + g.upTo(6));  // sometimes past motions_per_request
  for (auto& m : out) {
    const int kind = g.upTo(9);
    m.type = g.odd(0.03) ? static_cast<MotionType>(g.upTo(9))
             : kind < 5  ? MotionType::Linear
             : kind < 8  ? MotionType::Spline
                         : MotionType::Composite;
    const int segments = m.type == MotionType::Composite ? 1 + g.upTo(3) : (g.odd(0.05) ? g.upTo(2) : 1);
    std::vector<double> q = g.q();
    for (int s = 0; s < segments; ++s) {
      SegmentSpec seg;
      seg.type = m.type == MotionType::Composite ? (g.coin() ? MotionType::Linear : MotionType::Spline) : m.type;
      if (g.odd(0.03)) seg.type = static_cast<MotionType>(g.upTo(5));
      seg.q0 = g.odd(0.05) ? g.q() : q;
      seg.q1 = g.q();
      q = seg.q1;
      m.segments.push_back(seg);
    }
  }
  return out;
}

// Where the arm's wrist (link_5's origin, inside its solid wrist cylinder) is at q.
std::optional<Eigen::Vector3d> wristAt(const std::vector<double>& q) {
  if (q.size() != 6) return std::nullopt;
  const Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(q.data(), 6);
  try {
    kr6().checkConfiguration(v);
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
  FkWorkspace ws(kr6());
  forwardKinematics(kr6(), ws, v);
  return ws.X_WL[kr6().linkIndex("link_5")].translation();
}

SceneSpec sceneFor(Gen& g, const std::optional<Eigen::Vector3d>& plant) {
  SceneSpec s;
  const int points = g.odd(0.05) ? 0 : 1 + g.upTo(g.odd(0.1) ? 500 : 40);
  for (int i = 0; i < points; ++i)
    for (int c = 0; c < 3; ++c) s.points.push_back(g.odd(0.03) ? g.fvalue(-1, 1) : static_cast<float>(g.uniform(-1.2, 1.2)));
  if (g.odd(0.02)) s.points.push_back(0.5f);  // not a multiple of 3
  const int representation = g.upTo(2);  // 0: boxes, 1: meshes, 2: the cloud as an octree
  if (representation == 2 || g.odd(0.05)) {
    s.cloud_for_exact = true;
    static const double leaves[] = {0.01, 0.02, 0.05, 1e-3, 2e-5, 1e-5, 1e-6, 1e-7, 5e-324, 0.0, -0.01, 1.0, 2.0,
                                    1e300, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()};
    s.cloud_resolution = g.wild() ? leaves[g.upTo(std::size(leaves) - 1)] : leaves[g.upTo(5)];  // 2e-5, 1e-5: too fine
    if (plant) {
      // A clump inside the wrist cylinder (radius 42 mm): any leaf that holds it collides.
      for (int i = 0; i < 5; ++i)
        for (int c = 0; c < 3; ++c) s.points.push_back(static_cast<float>((*plant)[c] + g.uniform(-0.01, 0.01)));
    }
  }
  if (representation == 0 || g.odd(0.05)) {
    for (int b = g.upTo(3); b > 0; --b) {
      SceneBoxSpec box;
      box.X_WG = g.pose();
      for (auto& c : box.size) c = g.odd(0.15) ? g.value(0, 1) : g.uniform(0.01, 0.5);
      s.boxes.push_back(box);
    }
    if (plant) {
      SceneBoxSpec box;
      box.X_WG.position = {(*plant)[0], (*plant)[1], (*plant)[2]};
      box.size = {0.03, 0.03, 0.03};
      s.boxes.push_back(box);
    }
  }
  if (representation == 1 || g.odd(0.05)) {
    for (int k = g.upTo(2) + (plant ? 1 : 0); k > 0; --k) {
      SceneMeshSpec mesh;
      mesh.X_WG = g.pose();
      const bool planted = plant && k == 1;
      if (planted) mesh.X_WG = WirePose{{(*plant)[0], (*plant)[1], (*plant)[2]}, {0, 0, 0, 1}};
      // A cube of side h (closed, convex), sometimes with a vertex or an index gone wild.
      const double h = planted ? 0.02 : g.odd(0.2) ? g.value(0, 1) : g.uniform(0.01, 0.3);
      for (int c = 0; c < 8; ++c)
        for (int a = 0; a < 3; ++a) mesh.vertices.push_back(static_cast<float>((c >> a) & 1 ? h / 2 : -h / 2));
      mesh.triangles = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
      if (!planted && g.odd(0.2)) mesh.vertices[g.upTo(mesh.vertices.size() - 1)] = g.fvalue(-1, 1);
      if (!planted && g.odd(0.05)) mesh.triangles[g.upTo(mesh.triangles.size() - 1)] = static_cast<uint32_t>(g.upTo(12));
      if (!planted && g.odd(0.05)) mesh.triangles.resize(g.upTo(mesh.triangles.size()));
      s.meshes.push_back(mesh);
    }
  }
  return s;
}

void expectAnswered(const Status& st, const std::string& what) {
  EXPECT_NE(st.code, StatusCode::Internal) << what << ": " << st.message;
  if (!st.ok()) {
    EXPECT_FALSE(st.message.empty()) << what << ": refused (" << toString(st.code) << ") without a message";
  }
}

}  // namespace

TEST(ServiceFuzz, ExtremeScenesAndMotionsGetAClearErrorOrACorrectAnswer) {
  const uint64_t seed = envOr("SWEPT_FUZZ_SEED", 20261214), rounds = envOr("SWEPT_FUZZ_ROUNDS", 200);
  Gen g(seed);
  int accepted = 0, found = 0, planted_checked = 0;
  for (uint64_t round = 0; round < rounds; ++round) {
    const std::string what = "seed " + std::to_string(seed) + " round " + std::to_string(round);
    g.startRound();
    const std::vector<MotionSpec> motions = motionsFor(g);
    const auto plant = g.coin(0.7) && !motions.front().segments.empty() ? wristAt(motions.front().segments.front().q0)
                                                                        : std::nullopt;
    const SceneSpec scene = sceneFor(g, plant);
    const std::string id = "f" + std::to_string(round % 3);
    Answer up;
    ASSERT_NO_THROW(up = core().handle("fuzz", SceneCall{id, SceneOp::Replace, scene})) << what;
    const Status& st = statusOf(up);
    expectAnswered(st, what + " upload");
    if (!st.ok()) continue;
    ++accepted;
    EvaluateCall e{id, g.coin(0.1) ? "linear" : "", motions};
    Answer ea;
    ASSERT_NO_THROW(ea = core().handle("fuzz", e)) << what;
    expectAnswered(statusOf(ea), what + " evaluate");
    FindFreeCall f{id, e.model, motions, g.odd(0.3) ? g.value(0, 1) : g.uniform(0, 0.05)};
    Answer fa;
    ASSERT_NO_THROW(fa = core().handle("fuzz", f)) << what;
    const auto& ff = std::get<FindFreeAnswer>(fa);
    expectAnswered(ff.status, what + " find_first_free");
    if (!ff.status.ok()) continue;
    found += ff.found;
    if (plant) {
      ++planted_checked;
      EXPECT_FALSE(ff.found && ff.motion_index == 0)
          << what << ": motion 0 reported free through an obstacle planted at its start (" << (*plant).transpose() << ")";
    }
    if (ff.found) {
      EXPECT_LT(ff.motion_index, motions.size()) << what;
      if (!std::isnan(ff.exact_clearance)) {
        EXPECT_GT(ff.exact_clearance, f.margin) << what;
      }
    }
  }
  // The generator must reach the interesting part, not only refusals.
  EXPECT_GT(accepted, static_cast<int>(rounds / 4));
  EXPECT_GT(planted_checked, static_cast<int>(rounds / 8));
  std::printf("fuzz seed %llu: %llu rounds, %d scenes accepted, %d FindFirstFree found a motion, %d with a planted obstacle\n",
              static_cast<unsigned long long>(seed), static_cast<unsigned long long>(rounds), accepted, found, planted_checked);
}

TEST(ServiceFuzz, NoLeafSizeHidesAnObstacleAtTheArm) {
  // The octree case of issue 13 on its own: leaves log-uniform in 1e-6 .. 0.1 m, an obstacle
  // clump at the wrist's start position plus a few far points; the motion is never free.
  Gen g(envOr("SWEPT_FUZZ_SEED", 20261214) + 1);
  int refused = 0, answered = 0;
  for (int round = 0; round < 120; ++round) {
    MotionSpec m;
    m.type = MotionType::Linear;
    m.segments.push_back({MotionType::Linear, g.q(), g.q()});
    const auto wrist = wristAt(m.segments[0].q0);
    ASSERT_TRUE(wrist.has_value());
    SceneSpec s;
    s.cloud_for_exact = true;
    s.cloud_resolution = std::pow(10.0, g.uniform(-6, -1));
    for (int i = 0; i < 5; ++i)
      for (int c = 0; c < 3; ++c) s.points.push_back(static_cast<float>((*wrist)[c] + g.uniform(-0.01, 0.01)));
    for (int i = g.upTo(3); i > 0; --i)
      for (int c = 0; c < 3; ++c) s.points.push_back(static_cast<float>(g.uniform(-0.3, 0.3)));
    const Answer up = core().handle("fuzz-leaf", SceneCall{"leaf", SceneOp::Replace, s});
    if (!statusOf(up).ok()) {
      EXPECT_EQ(statusOf(up).code, StatusCode::InvalidArgument) << statusOf(up).message;
      ++refused;
      continue;
    }
    const auto f = std::get<FindFreeAnswer>(core().handle("fuzz-leaf", FindFreeCall{"leaf", "", {m}, 0.0}));
    ASSERT_TRUE(f.status.ok()) << f.status.message;
    ++answered;
    EXPECT_FALSE(f.found) << "round " << round << ": free through the obstacle at " << wrist->transpose() << " with leaf "
                          << s.cloud_resolution;
  }
  EXPECT_GT(refused, 10);
  EXPECT_GT(answered, 10);
}
