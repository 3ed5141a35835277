// FindFirstFree never returns "free" through geometry the scene holds, for each exact
// representation (the cloud as an octree, solid boxes, meshes), through ServiceCore with no DDS.
// The reproductions of issue 13 are here: 20,000 cloud points with a 2e-5 m leaf that octomap
// silently dropped (a motion "free" straight through them), and one point with a 1e-5 m leaf that
// crashed sweptd (SIGSEGV on the empty octree).
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "../../support/kr6_fixture.hpp"
#include "service_core.hpp"
#include "swept/exact_checker.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"

namespace fs = std::filesystem;
using namespace swept;
using namespace swept::service;

namespace {

using test::kr6;
using test::kUrdf;

fs::path testDir() { return test::scratchDir("swept_exact_scenes"); }

DaemonConfig coreConfig() {
  DaemonConfig c;
  const fs::path lin = testDir() / "lin.safetensors";
  if (!fs::exists(lin)) {
    Network net = Network::random(kr6().dof(), 16, 1, 5);
    net.info.robot = kr6().name();
    net.info.robot_hash = kr6().urdfHash();
    net.info.motion_type = "linear";
    net.save(lin.string());
  }
  c.models = {{"lin", lin.string(), kUrdf}};
  c.backend = "cpu";
  c.cpu_threads = 1;
  c.limits.points_per_scene = 30'000;
  c.log_level = "warn";
  return c;
}

ServiceCore& core() {
  static ServiceCore c(coreConfig());
  return c;
}

// A1 from -1.2 to 1.2 rad with the arm stretched out along its x: at A1 = 0 the forearm reaches
// x = 0.98 m at z = 0.4 m; at either end it is back at x = 0.35 m.
MotionSpec sweepA1() {
  MotionSpec m;
  m.type = MotionType::Linear;
  m.segments.push_back({MotionType::Linear, {-1.2, 0, 0, 0, 0, 0}, {1.2, 0, 0, 0, 0, 0}});
  return m;
}

// 20,000 points in a 2 cm slab at x = 0.70..0.72 m that the sweep crosses, plus one point behind
// the robot (x = -0.5 m) that it never comes near.
std::vector<float> wallCloud(int n = 20'000) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> x(0.70f, 0.72f), y(-0.3f, 0.3f), z(0.25f, 0.6f);
  std::vector<float> p;
  for (int i = 0; i < n - 1; ++i) p.insert(p.end(), {x(rng), y(rng), z(rng)});
  p.insert(p.end(), {-0.5f, 0.0f, 0.05f});
  return p;
}

int uploads = 0;

struct Outcome {
  Status scene;
  FindFreeAnswer find;
};

// Uploads `spec` under a fresh id and asks FindFirstFree over `motions` at margin `margin`.
Outcome uploadAndFind(const SceneSpec& spec, const std::vector<MotionSpec>& motions, double margin = 0.0) {
  const std::string id = "s" + std::to_string(++uploads);
  Outcome o;
  const Answer up = core().handle("test", SceneCall{id, SceneOp::Upload, spec});
  o.scene = std::get<SceneAnswer>(up).status;
  if (!o.scene.ok()) return o;
  FindFreeCall call;
  call.scene_id = id;
  call.motions = motions;
  call.margin = margin;
  o.find = std::get<FindFreeAnswer>(core().handle("test", call));
  core().handle("test", SceneCall{id, SceneOp::Drop, {}});
  return o;
}

SceneSpec cloudForExact(std::vector<float> points, double leaf) {
  SceneSpec s;
  s.points = std::move(points);
  s.cloud_for_exact = true;
  s.cloud_resolution = leaf;
  return s;
}

}  // namespace

TEST(ExactScenes, TheWallCollidesAtACentimetreLeaf) {
  // The control: with a 1 cm leaf the same motion runs into the same cloud.
  const Outcome o = uploadAndFind(cloudForExact(wallCloud(), 0.01), {sweepA1()});
  ASSERT_TRUE(o.scene.ok()) << o.scene.message;
  ASSERT_TRUE(o.find.status.ok()) << o.find.status.message;
  EXPECT_FALSE(o.find.found) << "exact clearance " << o.find.exact_clearance;
}

TEST(ExactScenes, AFineLeafThatCannotHoldTheCloudIsRefused_Issue13FalseFree) {
  // 2e-5 m leaves address +-0.655 m around the origin only: the wall lies outside. Before the fix
  // octomap dropped it and FindFirstFree answered free (exact clearance 0.37 m) through it.
  const Outcome o = uploadAndFind(cloudForExact(wallCloud(), 2e-5), {sweepA1()});
  ASSERT_FALSE(o.scene.ok()) << "found " << o.find.found << ", exact clearance " << o.find.exact_clearance;
  EXPECT_EQ(o.scene.code, StatusCode::InvalidArgument);
  for (const char* part : {"scene cloud_resolution", "[-0.65536, 0.65536) m", "32768", "expected a leaf >= 2.2e-05 m",
                           "got 2e-05"})
    EXPECT_NE(o.scene.message.find(part), std::string::npos) << part << " not in: " << o.scene.message;
}

TEST(ExactScenes, OnePointAndATenMicronLeafIsRefused_Issue13Segv) {
  // Before the fix octomap dropped the only point and FCL dereferenced the empty tree's root.
  const Outcome o = uploadAndFind(cloudForExact({0.5f, 0.0f, 0.4f}, 1e-5), {sweepA1()});
  ASSERT_FALSE(o.scene.ok());
  EXPECT_EQ(o.scene.code, StatusCode::InvalidArgument);
  EXPECT_NE(o.scene.message.find("expected a leaf >= 1.53e-05 m"), std::string::npos) << o.scene.message;
}

TEST(ExactScenes, AFineLeafThatHoldsTheCloudStillSeesIt) {
  // The same wall moved to x = 0.60..0.62 m fits a 2e-5 m leaf: accepted, and not free.
  std::vector<float> wall = wallCloud(400);
  for (size_t i = 0; i + 3 < wall.size(); i += 3) wall[i] -= 0.10f;
  const Outcome o = uploadAndFind(cloudForExact(wall, 2e-5), {sweepA1()});
  ASSERT_TRUE(o.scene.ok()) << o.scene.message;
  ASSERT_TRUE(o.find.status.ok()) << o.find.status.message;
  EXPECT_FALSE(o.find.found) << "exact clearance " << o.find.exact_clearance;
}

namespace {

// The wall of wallCloud as a solid box, x = 0.70..0.72 m.
SceneBoxSpec wallBox() {
  SceneBoxSpec b;
  b.X_WG.position = {0.71, 0.0, 0.425};
  b.size = {0.02, 0.6, 0.35};
  return b;
}

SceneSpec withCloud(SceneSpec s) {
  s.points = {-0.5f, 0.0f, 0.05f};
  return s;
}

}  // namespace

TEST(ExactScenes, NoMotionThroughASolidBoxIsFree) {
  SceneSpec s = withCloud({});
  s.boxes.push_back(wallBox());
  const Outcome o = uploadAndFind(s, {sweepA1()});
  ASSERT_TRUE(o.scene.ok()) << o.scene.message;
  ASSERT_TRUE(o.find.status.ok()) << o.find.status.message;
  EXPECT_FALSE(o.find.found) << "exact clearance " << o.find.exact_clearance;
  // The control: the half of the sweep that stays short of the wall is free.
  MotionSpec short_of_it = sweepA1();
  short_of_it.segments[0].q1 = {-0.9, 0, 0, 0, 0, 0};
  const Outcome c = uploadAndFind(s, {short_of_it});
  ASSERT_TRUE(c.find.status.ok()) << c.find.status.message;
  EXPECT_TRUE(c.find.found);
  EXPECT_GT(c.find.exact_clearance, 0.1);
}

TEST(ExactScenes, NoMotionThroughAMeshIsFree_ClosedConvexAndOpenSurface) {
  // The wall as a closed box mesh (a convex solid to FCL), and as one open quad in x = 0.71 m
  // (a BVH surface): the sweep crosses both.
  SceneMeshSpec closed;
  closed.X_WG = wallBox().X_WG;
  for (int c = 0; c < 8; ++c)
    closed.vertices.insert(closed.vertices.end(), {c & 1 ? 0.01f : -0.01f, c & 2 ? 0.3f : -0.3f, c & 4 ? 0.175f : -0.175f});
  closed.triangles = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  SceneMeshSpec quad;
  quad.X_WG = wallBox().X_WG;
  quad.vertices = {0, -0.3f, -0.175f, 0, 0.3f, -0.175f, 0, 0.3f, 0.175f, 0, -0.3f, 0.175f};
  quad.triangles = {0, 1, 2, 0, 2, 3};
  for (const SceneMeshSpec& mesh : {closed, quad}) {
    SceneSpec s = withCloud({});
    s.meshes.push_back(mesh);
    const Outcome o = uploadAndFind(s, {sweepA1()});
    ASSERT_TRUE(o.scene.ok()) << o.scene.message;
    ASSERT_TRUE(o.find.status.ok()) << o.find.status.message;
    EXPECT_FALSE(o.find.found) << mesh.triangles.size() / 3 << " triangles, exact clearance " << o.find.exact_clearance;
  }
}
