// SphereModel: is the cover conservative? Every link's geometry is sampled densely, on its surface
// (primitives: surfaceSamples at 2 mm; meshes: every triangle sampled at 2 mm) and in its volume
// (random points of the element's bounding box with signed distance <= 0), and every sample must lie
// in one of the link's spheres (to 1e-9 m). Robots: the KR6 (boxes, cylinders, spheres), the KR6
// with gripper (a mesh palm, box fingers) and a mesh-only arm built here from the test meshes
// (scaled and rotated cubes, the palm), because a primitive robot would never exercise the mesh
// path. The knob must trade count against tightness monotonically on the KR6.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "swept/shape_sdf.hpp"
#include "swept/sphere_model.hpp"

namespace {

using Eigen::Vector3d;

const swept::RobotModel& kr6() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}
const swept::RobotModel& kr6Gripper() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  return m;
}

const char* kMeshArm = R"(<?xml version="1.0"?>
<robot name="mesh_arm">
  <link name="base"><collision><origin xyz="0 0 0.05"/><geometry>
    <mesh filename="CUBE" scale="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="arm">
    <collision><origin xyz="0.15 0 0" rpy="0.3 0.2 0.1"/><geometry><mesh filename="CUBE" scale="0.3 0.06 0.08"/></geometry></collision>
    <collision><origin xyz="0.3 0 0.05" rpy="0 0.7 0"/><geometry><mesh filename="PALM"/></geometry></collision>
  </link>
  <link name="tip"><collision><origin xyz="0 0 0.04" rpy="0.5 0 0.9"/><geometry>
    <mesh filename="CUBE" scale="0.05 0.05 0.08"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.15"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="tip"/><origin xyz="0.35 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>)";

}  // namespace

// A mesh-only arm from the repository's test meshes (shared with test_swept_bound.cpp).
const swept::RobotModel& meshArm() {
  static const auto m = [] {
    std::string xml = kMeshArm;
    const std::string cube = SWEPT_TEST_DATA_DIR "/meshes/unit_cube.stl";
    const std::string palm = SWEPT_ASSETS_DIR "/robots/kr6r900/meshes/gripper_palm.stl";
    for (size_t at; (at = xml.find("CUBE")) != std::string::npos;) xml.replace(at, 4, cube);
    for (size_t at; (at = xml.find("PALM")) != std::string::npos;) xml.replace(at, 4, palm);
    return swept::RobotModel::fromUrdfString(xml, SWEPT_TEST_DATA_DIR, "mesh_arm.urdf");
  }();
  return m;
}

namespace {

std::vector<Vector3d> denseSamples(const swept::Shape& shape, double spacing, std::mt19937_64& rng) {
  std::vector<Vector3d> out;
  if (const auto* mesh = std::get_if<swept::MeshPtr>(&shape)) {
    const auto& m = **mesh;
    std::uniform_real_distribution<double> u(0, 1);
    for (const auto& t : m.triangles) {
      const Vector3d a = m.vertices[t[0]], b = m.vertices[t[1]], c = m.vertices[t[2]];
      const double area = 0.5 * (b - a).cross(c - a).norm();
      const int n = 3 + static_cast<int>(area / (spacing * spacing));
      for (int i = 0; i < n; ++i) {
        double x = u(rng), y = u(rng);
        if (x + y > 1) x = 1 - x, y = 1 - y;
        out.push_back(a + x * (b - a) + y * (c - a));
      }
      out.push_back(a);
    }
  } else {
    out = swept::surfaceSamples(shape, spacing);
  }
  // Volume: random points of the bounding box that are inside.
  const swept::ShapeSdf sdf(shape);
  std::uniform_real_distribution<double> u(-1, 1);
  const Vector3d c = sdf.boundCenter();
  const double r = sdf.boundRadius();
  for (int i = 0; i < 3000; ++i) {
    const Vector3d p = c + r * Vector3d(u(rng), u(rng), u(rng));
    if (sdf.signedDistance(p) <= 0) out.push_back(p);
  }
  return out;
}

void expectCovers(const swept::RobotModel& model, const swept::SphereModel& cover) {
  std::mt19937_64 rng(11);
  long checked = 0;
  for (const auto& ls : cover.links()) {
    for (const auto& ce : model.collision(ls.link, swept::CollisionVariant::Detailed)) {
      for (const Vector3d& p_G : denseSamples(ce.shape, 0.002, rng)) {
        const Vector3d p_L = ce.X_LG * p_G;
        double worst = 1e300;
        for (const auto& s : ls.spheres) worst = std::min(worst, (p_L - s.head<3>()).norm() - s.w());
        ASSERT_LE(worst, 1e-9) << model.name() << " link " << model.links()[ls.link].name << " element " << ce.name
                               << ": sample (" << p_L.transpose() << ") outside every sphere by " << worst << " m";
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10000) << "too few samples to mean anything";
}

}  // namespace

TEST(SphereModel, CoversKr6) {
  for (double cell : {0.02, 0.04, 0.08}) {
    swept::SphereModelOptions o;
    o.cell = cell;
    expectCovers(kr6(), swept::SphereModel::build(kr6(), o));
  }
}

TEST(SphereModel, CoversKr6WithGripper) { expectCovers(kr6Gripper(), swept::SphereModel::build(kr6Gripper())); }

TEST(SphereModel, CoversMeshOnlyArm) {
  for (double cell : {0.02, 0.05}) {
    swept::SphereModelOptions o;
    o.cell = cell;
    const auto cover = swept::SphereModel::build(meshArm(), o);
    EXPECT_EQ(cover.links().size(), 3u);
    expectCovers(meshArm(), cover);
  }
}

// The knob: a finer cell gives more spheres and never a looser cover.
TEST(SphereModel, KnobTradesCountForTightness) {
  int last_count = 0;
  double last_worst = 1e300;
  for (double cell : {0.08, 0.04, 0.02}) {
    swept::SphereModelOptions o;
    o.cell = cell;
    const auto cover = swept::SphereModel::build(kr6(), o);
    double worst = 0;
    for (const auto& l : cover.links()) {
      worst = std::max(worst, l.worst_excess);
      EXPECT_LE(l.mean_excess, l.worst_excess);
    }
    EXPECT_GT(cover.count(), last_count) << "cell " << cell;
    EXPECT_LT(worst, last_worst) << "cell " << cell;
    // A kept cell touches the element, so no point of its sphere is farther from it than the
    // cell's diagonal.
    EXPECT_LE(worst, std::sqrt(3.0) * cell + 1e-9) << "cell " << cell;
    last_count = cover.count();
    last_worst = worst;
  }
}

TEST(SphereModel, DeterministicAndWritesPly) {
  const auto a = swept::SphereModel::build(kr6()), b = swept::SphereModel::build(kr6());
  ASSERT_EQ(a.count(), b.count());
  for (size_t l = 0; l < a.links().size(); ++l)
    for (size_t i = 0; i < a.links()[l].spheres.size(); ++i)
      EXPECT_EQ(a.links()[l].spheres[i], b.links()[l].spheres[i]);
  const auto path = std::filesystem::temp_directory_path() / "swept_sphere_cover_test.ply";
  a.writePly(kr6(), Eigen::VectorXd::Zero(kr6().dof()), path.string());
  std::ifstream in(path, std::ios::binary);
  std::string magic;
  in >> magic;
  EXPECT_EQ(magic, "ply");
  EXPECT_GT(std::filesystem::file_size(path), static_cast<uintmax_t>(a.count()) * 42 * 12);
  std::filesystem::remove(path);
  EXPECT_NE(a.summary(kr6()).find("spheres"), std::string::npos);
}

TEST(SphereModel, RejectsBadOptions) {
  swept::SphereModelOptions o;
  o.cell = 0;
  EXPECT_THROW(swept::SphereModel::build(kr6(), o), std::invalid_argument);
  o.cell = std::nan("");
  EXPECT_THROW(swept::SphereModel::build(kr6(), o), std::invalid_argument);
  o.cell = 0.04;
  o.excess_directions = 2;
  EXPECT_THROW(swept::SphereModel::build(kr6(), o), std::invalid_argument);
}
