// swept-mesh's pieces, each against an answer known independently: the grid mesher on analytic
// SDFs (sphere area 4 pi r^2, a box-capped volume's area), the surface distance on concentric
// spheres (their gap), the network grid against evaluateReference (double precision), the
// rasterizer's PNG read back, and the tool end to end (its refusal of a foreign model, and a run
// with a random network made for the KR6).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#include <stb/stb_image.h>

#include "mesh_compare.hpp"
#include "npy.hpp"
#include "network_grid.hpp"
#include "render.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"
#include "swept/shape_sdf.hpp"
#include "swept/swept_surface.hpp"

namespace fs = std::filesystem;

namespace {

const Eigen::Vector3d kCentre(0.05, -0.02, 0.1);  // off the grid's symmetry, so no cell aligns with it

swept::TriangleMesh sphereMesh(double radius, double cell) {
  const Eigen::AlignedBox3d box(kCentre - Eigen::Vector3d::Constant(radius + 0.05),
                                kCentre + Eigen::Vector3d::Constant(radius + 0.05));
  return swept::isoSurface([&](const Eigen::Vector3d& p) { return (p - kCentre).norm() - radius; }, box, cell);
}

struct Run {
  int status;
  std::string output;
};
Run runTool(const std::string& args) {
  const std::string cmd = std::string(SWEPT_MESH_BIN) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof buffer, pipe)) out.append(buffer, n);
  return {pclose(pipe), out};
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("swept-mesh-test-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

const char* kKr6 = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";

}  // namespace

TEST(IsoSurface, SphereFromACallbackIsClosedWithItsArea) {
  const double r = 0.3;
  const auto mesh = sphereMesh(r, 0.01);
  ASSERT_TRUE(mesh.isClosed());
  const double exact = 4 * std::numbers::pi * r * r;
  EXPECT_NEAR(swept::surfaceArea(mesh) / exact, 1.0, 0.02);
  for (const auto& v : mesh.vertices) ASSERT_NEAR((v - kCentre).norm(), r, 5e-4) << v.transpose();
}

TEST(IsoSurface, VolumeCutByTheGridIsCappedAndClosed) {
  // A sphere (r 0.6) holding the whole box [-0.3, 0.3]^3 (corners at 0.52): every corner inside,
  // so closeAtBoundary makes the box's faces the surface. Every vertex then lies on the box's
  // faces, and the area is the box's 6 * 0.6^2 m^2 less at most the chamfers of its 12 edges
  // (cells without an inside corner: (2 - sqrt 2) * cell * 0.6 m each).
  const double cell = 0.05;
  const Eigen::AlignedBox3d box(Eigen::Vector3d::Constant(-0.3), Eigen::Vector3d::Constant(0.3));
  const auto mesh = swept::isoSurface([](const Eigen::Vector3d& p) { return p.norm() - 0.6; }, box, cell);
  ASSERT_TRUE(mesh.isClosed());
  for (const auto& v : mesh.vertices) ASSERT_NEAR(v.cwiseAbs().maxCoeff(), 0.3, 1e-9) << v.transpose();
  const double area = swept::surfaceArea(mesh);
  EXPECT_LE(area, 6 * 0.36 + 1e-9);
  EXPECT_GE(area, 6 * 0.36 - 12 * (2 - std::sqrt(2.0)) * cell * 0.6);
}

TEST(IsoSurface, RejectsValuesThatDoNotMatchTheGrid) {
  swept::SdfGrid grid = swept::SdfGrid::covering(Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()), 0.5);
  grid.values.assign(5, 1.0f);
  EXPECT_THROW(swept::isoSurface(grid), std::invalid_argument);
  EXPECT_THROW(grid.closeAtBoundary(), std::invalid_argument);
  grid.values.assign(27, -1.0f);  // 3 x 3 x 3 corners, all inside: 26 on the boundary, 1 not
  EXPECT_EQ(grid.closeAtBoundary(), 26);
  EXPECT_EQ(grid.values[grid.index(1, 1, 1)], -1.0f);
  EXPECT_THROW(swept::SdfGrid::covering(Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()), 0.0),
               std::invalid_argument);
}

TEST(SurfaceDistance, ConcentricSpheresAreTheirGapApart) {
  // Radii 0.3 and 0.4: every point of one sphere is exactly 0.1 m from the other. The meshes'
  // facets lie within ~0.1 mm of their spheres at 1 cm cells, hence the 1 mm tolerance.
  const auto inner = sphereMesh(0.3, 0.01), outer = sphereMesh(0.4, 0.01);
  const auto inner_to_outer = swept::mesh::surfaceDistance(
      inner, [](const Eigen::Vector3d& p) { return (p - kCentre).norm() - 0.4; }, 5000, 1);
  EXPECT_NEAR(inner_to_outer.mean, 0.1, 1e-3);
  EXPECT_NEAR(inner_to_outer.max, 0.1, 1e-3);
  const swept::MeshSdf inner_sdf(std::make_shared<const swept::TriangleMesh>(inner));
  const auto outer_to_inner = swept::mesh::surfaceDistance(
      outer, [&](const Eigen::Vector3d& p) { return inner_sdf.distance(p); }, 5000, 2);
  EXPECT_NEAR(outer_to_inner.mean, 0.1, 1e-3);
  EXPECT_NEAR(outer_to_inner.max, 0.1, 1e-3);
  EXPECT_EQ(outer_to_inner.samples, 5000);
  EXPECT_THROW(swept::mesh::surfaceDistance(inner, [](const Eigen::Vector3d&) { return 0.0; }, 0, 1), std::invalid_argument);
}

TEST(NetworkGrid, MatchesTheDoublePrecisionReference) {
  // A small random network; a batch of 7 so the last batch is partial and batches cross rows.
  swept::Network net = swept::Network::random(6, 16, 2, 11);
  Eigen::VectorXd q0(6), q1(6);
  q0 << 0.1, -0.5, 0.7, 0.2, -0.3, 0.4;
  q1 << -0.6, 0.2, 0.1, -0.8, 0.5, 1.0;
  swept::CpuEvaluator evaluator(net, swept::CpuEvaluator::Precision::Fp32, 1);
  const Eigen::AlignedBox3d box(Eigen::Vector3d(-0.4, -0.3, 0.0), Eigen::Vector3d(0.4, 0.3, 0.5));
  int64_t last_done = 0;
  const auto grid = swept::mesh::networkGrid(evaluator, q0, q1, box, 0.1, 7, [&](int64_t done, int64_t) { last_done = done; });
  ASSERT_EQ(grid.corners, (std::array<int, 3>{9, 7, 6}));
  EXPECT_EQ(last_done, grid.size());
  for (int k = 0; k < grid.corners[2]; ++k)
    for (int j = 0; j < grid.corners[1]; ++j)
      for (int i = 0; i < grid.corners[0]; ++i) {
        const double expected = swept::evaluateReference(net, grid.point(i, j, k), q0, q1);
        ASSERT_NEAR(grid.values[grid.index(i, j, k)], expected, 1e-4 * std::abs(expected) + 1e-6) << i << " " << j << " " << k;
      }
  EXPECT_THROW(swept::mesh::networkGrid(evaluator, q0.head(5), q1, box, 0.1), std::invalid_argument);
}

TEST(Render, WritesAPngOfTheRightSizeWithBothColours) {
  const auto a = sphereMesh(0.3, 0.03), b = sphereMesh(0.25, 0.03);
  const auto image = swept::mesh::renderSideBySide({{&a, swept::mesh::kTruthGrey}, {&b, swept::mesh::kNetworkRed}}, 64, 48, a);
  const fs::path png = scratch("render") / "two.png";
  swept::mesh::writePng(image, png.string());
  int w = 0, h = 0, channels = 0;
  unsigned char* pixels = stbi_load(png.c_str(), &w, &h, &channels, 3);
  ASSERT_NE(pixels, nullptr);
  EXPECT_EQ(w, 128);
  EXPECT_EQ(h, 48);
  int grey_left = 0, red_right = 0, red_left = 0, background = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const unsigned char* p = pixels + (y * w + x) * 3;
      const bool white = p[0] == 255 && p[1] == 255 && p[2] == 255;
      const bool grey = !white && p[0] == p[1] && p[1] == p[2] && p[0] > 20;
      const bool red = p[0] > 40 && p[0] > 3 * p[1] && p[0] > 3 * p[2];
      background += white;
      if (x < 64) grey_left += grey, red_left += red;
      else red_right += red;
    }
  stbi_image_free(pixels);
  EXPECT_GT(grey_left, 500);  // the sphere fills most of its 64x48 tile
  EXPECT_GT(red_right, 300);
  EXPECT_EQ(red_left, 0);
  EXPECT_GT(background, 0);
  EXPECT_THROW(swept::mesh::renderSideBySide({}, 64, 48, a), std::invalid_argument);
  EXPECT_THROW(swept::mesh::renderSideBySide({{&a, swept::mesh::kTruthGrey}}, 64, 48, swept::TriangleMesh{}), std::invalid_argument);
}

TEST(SweptMeshTool, RefusesAModelMadeForAnotherRobot) {
  // The committed golden network was trained on a synthetic dataset, not for the KR6.
  const auto run = runTool(std::string("--model ") + SWEPT_TEST_DATA_DIR "/net/model.safetensors --robot " + kKr6 +
                           " --q0 0,0,0,0,0,0 --q1 0.1,0,0,0,0,0 --out " + (scratch("refuse") / "m").string());
  EXPECT_NE(run.status, 0);
  EXPECT_NE(run.output.find("refused"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("urdf hash"), std::string::npos) << run.output;
}

TEST(SweptMeshTool, RunsEndToEndWithARandomKr6Network) {
  const auto robot = swept::RobotModel::fromUrdfFile(kKr6);
  swept::Network net = swept::Network::random(6, 32, 2, 3);
  net.info.robot = "kr6r900";
  net.info.robot_hash = robot.urdfHash();
  net.info.motion_type = "linear";
  const fs::path dir = scratch("e2e");
  net.save((dir / "random.safetensors").string());
  // A coarse 5 cm grid keeps it fast; the motion turns A1 and bends A2/A3.
  const auto run = runTool("--model " + (dir / "random.safetensors").string() + " --robot " + kKr6 +
                           " --q0 -0.5,-1.4,1.6,0,0.5,0 --q1 0.5,-1.0,1.2,0.3,-0.4,0.8 --cell 0.05 --samples 300"
                           " --image-size 96 --threads 1 --out " + (dir / "m").string());
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("network grid:"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("ETA"), std::string::npos) << run.output;
  for (const char* f : {"m-truth.ply", "m-network.ply", "m.png"}) EXPECT_TRUE(fs::exists(dir / f)) << f;
  int w = 0, h = 0, channels = 0;
  ASSERT_TRUE(stbi_info((dir / "m.png").c_str(), &w, &h, &channels));
  EXPECT_EQ(w, 192);
  EXPECT_EQ(h, 96);
  std::printf("%s", run.output.c_str());
}

TEST(SweptMeshTool, TakesTheKthTestMotionOfADataset) {
  // A hand-written dataset (manifest + one test shard of two motions; the tool reads only
  // motions.npy): motion 1 of the test split must be the one meshed, motion 2 does not exist.
  const auto robot = swept::RobotModel::fromUrdfFile(kKr6);
  const fs::path dir = scratch("dataset");
  fs::create_directories(dir / "shard-00000");
  const std::vector<float> q = {0, -1.5f, 1.5f, 0, 0, 0, 0.1f, -1.5f, 1.5f, 0, 0, 0,
                                0.25f, -1.25f, 1.5f, 0, 0.5f, 0, -0.25f, -1.0f, 1.0f, 0, 0.5f, 0};
  swept::gen::writeNpy((dir / "shard-00000" / "motions.npy").string(), "<f4", {2, 12}, q.data(), q.size() * 4);
  std::ofstream(dir / "manifest.json") << R"({"format": "swept-dataset", "version": 1, "robot": "kr6r900", "robot_hash": ")"
                                       << robot.urdfHash()
                                       << R"(", "motion_type": "linear", "dof": 6, "motions": 2, "points": 0,
    "shards": [{"name": "shard-00000", "split": "test", "motions": 2, "points": 0}]})";
  swept::Network net = swept::Network::random(6, 8, 1, 3);
  net.info.robot_hash = robot.urdfHash();
  net.info.motion_type = "linear";
  net.save((dir / "random.safetensors").string());
  const std::string common = "--model " + (dir / "random.safetensors").string() + " --robot " + kKr6 + " --dataset " +
                             dir.string() + " --cell 0.08 --samples 100 --image-size 32 --out " + (dir / "m").string();
  const auto run = runTool(common + " --test-motion 1");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("q0 = [0.25, -1.25, 1.5, 0, 0.5, 0]"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("q1 = [-0.25, -1, 1, 0, 0.5, 0]"), std::string::npos) << run.output;
  const auto beyond = runTool(common + " --test-motion 2");
  EXPECT_NE(beyond.status, 0);
  EXPECT_NE(beyond.output.find("--test-motion: expected an index below 2"), std::string::npos) << beyond.output;
  // Sizes that ran for hours or failed to allocate after all the work are refused first.
  auto with = [&](const std::string& from, const std::string& to) {
    std::string command = common;
    command.replace(command.find(from), from.size(), to);
    return runTool(command + " --test-motion 0");
  };
  const auto fine = with("--cell 0.08", "--cell 1e-4");
  EXPECT_NE(fine.status, 0);
  EXPECT_NE(fine.output.find("--cell: expected a finite grid spacing >= 0.001 m"), std::string::npos) << fine.output;
  const auto huge = with("--image-size 32", "--image-size 1000000");
  EXPECT_NE(huge.status, 0);
  EXPECT_NE(huge.output.find("--image-size: expected 8 to 8192 pixels, got 1000000"), std::string::npos) << huge.output;
}
