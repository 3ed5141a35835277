// The swept surface mesh: closed (watertight) for a real KR6 motion, its vertices on the zero
// level to within the grid's interpolation error, and area and shape right on a known body (a
// sphere that does not move: area 4 pi r^2).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "swept/mesh_io.hpp"
#include "swept/swept_sdf.hpp"
#include "swept/swept_surface.hpp"

namespace {

const swept::RobotModel& kr6() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

// One sphere (r = 0.2 m) on the base and an arm link without geometry, so the robot has a joint.
const swept::RobotModel& sphereRobot() {
  static const auto m = swept::RobotModel::fromUrdfString(R"(<?xml version="1.0"?>
<robot name="ball">
  <link name="base"><collision><origin xyz="0.1 0 0.3"/><geometry><sphere radius="0.2"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
  <link name="arm"/>
</robot>)", ".", "ball.urdf");
  return m;
}

}  // namespace

TEST(SweptSurface, SphereHasItsAreaAndRadius) {
  const swept::SweptSdf sdf(sphereRobot());
  Eigen::VectorXd q(1);
  q << 0.3;
  const auto sweep = sdf.prepare(swept::Path::make(sphereRobot(), swept::LinearMotion{q, q}));
  const auto mesh = swept::sweptSurface(sweep, {.cell = 0.01, .tolerance = 1e-4});
  ASSERT_TRUE(mesh.isClosed());
  const double area = swept::surfaceArea(mesh);
  const double exact = 4 * std::numbers::pi * 0.2 * 0.2;
  EXPECT_NEAR(area / exact, 1.0, 0.02) << "area " << area << " vs " << exact;
  for (const auto& v : mesh.vertices) {
    ASSERT_NEAR((v - Eigen::Vector3d(0.1, 0, 0.3)).norm(), 0.2, 0.001) << v.transpose();
  }
}

TEST(SweptSurface, Kr6MotionIsWatertightAndOnTheZeroLevel) {
  Eigen::VectorXd q0(6), q1(6);
  // A motion that turns A1 and bends A2/A3 and the wrist: the sweep has curved envelopes and thin
  // parts (the flange disc is 1 cm thick).
  q0 << -0.8, -1.4, 1.8, 0.5, 0.9, -1.0;
  q1 << 0.6, -0.9, 1.2, -0.4, -0.6, 1.5;
  const swept::SweptSdf sdf(kr6());
  const auto sweep = sdf.prepare(swept::Path::make(kr6(), swept::LinearMotion{q0, q1}));
  const double cell = 0.015;
  const auto mesh = swept::sweptSurface(sweep, {.cell = cell, .tolerance = 1e-3});
  ASSERT_GT(mesh.triangles.size(), 1000u);
  EXPECT_TRUE(mesh.isClosed());
  // Linear interpolation of a 1-Lipschitz field along a cell edge puts the zero within one cell of
  // the true surface; on smooth parts it is far closer.
  double worst = 0, sum = 0;
  for (const auto& v : mesh.vertices) {
    const double d = std::abs(sweep.distance(v));
    worst = std::max(worst, d);
    sum += d;
  }
  EXPECT_LE(worst, cell);
  EXPECT_LE(sum / mesh.vertices.size(), 0.1 * cell);
  const auto path = std::filesystem::temp_directory_path() / "swept_test_surface.ply";
  swept::writePly(mesh, path.string());
  EXPECT_GT(std::filesystem::file_size(path), mesh.triangles.size() * 13);
  std::filesystem::remove(path);
}

TEST(SweptSurface, SamplesAreUniformByArea) {
  // Two triangles of areas 1 and 3: a quarter of the samples fall on the first.
  swept::TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {10, 0, 0}, {13, 0, 0}, {10, 2, 0}};
  m.triangles = {{0, 1, 2}, {3, 4, 5}};
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0, 1);
  const auto points = swept::sampleSurface(m, 40000, [&] { return u(rng); });
  int first = 0;
  for (const auto& p : points) first += p.x() < 5;
  EXPECT_NEAR(first / 40000.0, 0.25, 0.01);
  EXPECT_THROW(swept::sweptSurface(swept::SweptSdf::Sweep{}), std::invalid_argument);
}
