// URDF parsing: every geometry kind, path resolution, and every error a user can make.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>

#include <gtest/gtest.h>

#include "swept/error.hpp"
#include "swept/mesh_io.hpp"
#include "swept/robot_model.hpp"

namespace fs = std::filesystem;
using swept::RobotDescriptionError;
using swept::RobotModel;

namespace {

const std::string kKr6 = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
const std::string kKr6Gripper = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf";
const std::string kMeshes = SWEPT_TEST_DATA_DIR "/meshes";

// A one-joint robot whose link carries `geometry`; `joint` replaces the joint element.
std::string robot(const std::string& geometry, const std::string& joint = "") {
  const std::string j = joint.empty() ? R"(<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>)"
                                      : joint;
  return R"(<?xml version="1.0"?><robot name="t"><link name="base"/>)" + j +
         R"(<link name="arm"><collision><geometry>)" + geometry + R"(</geometry></collision></link></robot>)";
}

RobotModel parse(const std::string& xml, const swept::LoadOptions& options = {}) {
  return RobotModel::fromUrdfString(xml, kMeshes, "test.urdf", options);
}

// Expects a RobotDescriptionError whose message contains every fragment.
template <typename F>
void expectError(F&& f, std::initializer_list<std::string> fragments) {
  try {
    f();
    FAIL() << "expected RobotDescriptionError";
  } catch (const RobotDescriptionError& e) {
    for (const auto& fragment : fragments) EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(Urdf, Kr6HasSixJointsWithPublishedLimits) {
  const auto m = RobotModel::fromUrdfFile(kKr6);
  ASSERT_EQ(m.dof(), 6);
  const double deg = std::numbers::pi / 180;
  const double lower[] = {-170, -190, -120, -185, -120, -350}, upper[] = {170, 45, 156, 185, 120, 350};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(m.activeJoint(i).name, "joint_a" + std::to_string(i + 1));
    EXPECT_NEAR(m.activeJoint(i).lower, lower[i] * deg, 1e-9);
    EXPECT_NEAR(m.activeJoint(i).upper, upper[i] * deg, 1e-9);
  }
  EXPECT_EQ(m.links()[m.flangeLink()].name, "flange");
  EXPECT_EQ(m.links()[m.chainTip()].name, "flange");
  EXPECT_EQ(m.urdfHash().size(), 16u);
}

TEST(Urdf, GripperVariantResolvesPackageMeshBesideTheUrdf) {
  const auto m = RobotModel::fromUrdfFile(kKr6Gripper);
  const auto& gripper = m.links()[m.linkIndex("gripper")];
  ASSERT_EQ(gripper.collision.size(), 3u);
  const auto& palm = std::get<swept::MeshPtr>(gripper.collision[0].shape);
  EXPECT_EQ(palm->triangles.size(), 20u);
  EXPECT_TRUE(palm->isClosed());
  EXPECT_EQ(m.links()[m.flangeLink()].name, "flange");
  EXPECT_EQ(m.links()[m.chainTip()].name, "tcp");
}

TEST(Urdf, PrimitivesKeepTheirSizesAndPoses) {
  const auto m = parse(R"(<?xml version="1.0"?><robot name="t"><link name="base">
      <collision><origin xyz="1 2 3" rpy="0 0 1.5707963267948966"/><geometry><box size="0.1 0.2 0.3"/></geometry></collision>
      <collision><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
      <collision name="ball"><geometry><sphere radius="0.07"/></geometry></collision></link></robot>)");
  const auto& c = m.links()[0].collision;
  ASSERT_EQ(c.size(), 3u);
  EXPECT_TRUE(std::get<swept::Box>(c[0].shape).size.isApprox(Eigen::Vector3d(0.1, 0.2, 0.3)));
  EXPECT_TRUE(c[0].X_LG.translation().isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE((c[0].X_LG.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_DOUBLE_EQ(std::get<swept::Cylinder>(c[1].shape).length, 0.4);
  EXPECT_DOUBLE_EQ(std::get<swept::Sphere>(c[2].shape).radius, 0.07);
  EXPECT_EQ(c[2].name, "ball");
  EXPECT_EQ(c[1].name, "base/1");
}

TEST(Urdf, MeshesInEveryFormatLoadWithScale) {
  for (const std::string file : {"unit_cube.stl", "unit_cube.obj", "unit_cube.dae"}) {
    const auto m = parse(robot(R"(<mesh filename=")" + file + R"(" scale="0.1 0.2 0.3"/>)"));
    const auto& mesh = std::get<swept::MeshPtr>(m.links()[1].collision[0].shape);
    ASSERT_EQ(mesh->triangles.size(), 12u) << file;
    EXPECT_TRUE(mesh->isClosed()) << file;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
    for (const auto& v : mesh->vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    EXPECT_TRUE((hi - lo).isApprox(Eigen::Vector3d(0.1, 0.2, 0.3), 1e-6)) << file << ": " << (hi - lo).transpose();
  }
}

TEST(Urdf, AMeshWithANanVertexIsRefused) {
  // A NaN vertex compared equal to every other when vertices were welded: it was merged into an
  // arbitrary one and its triangles bent or dropped, an obstacle or link with holes.
  std::string bytes;
  {
    std::ifstream in(kMeshes + "/unit_cube.stl", std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const size_t at = bytes.find("vertex ");
  ASSERT_NE(at, std::string::npos) << "the test expects the ASCII STL";
  const size_t x = at + 7, end = bytes.find(' ', x);
  bytes.replace(x, end - x, "nan");  // the first triangle's first vertex: x = nan
  const fs::path file = fs::temp_directory_path() / "swept_nan_vertex.stl";
  std::ofstream(file, std::ios::binary) << bytes;
  expectError([&] { swept::loadMesh(file.string()); }, {"swept_nan_vertex.stl", "is not finite", "expected finite coordinates"});
  fs::remove(file);
}

TEST(Urdf, PackageUrisSearchThePackagePath) {
  // "meshes" is the package: a directory of that name on the path, or a directory holding it.
  const std::string xml = robot(R"(<mesh filename="package://meshes/unit_cube.obj"/>)");
  swept::LoadOptions direct;
  direct.package_path = {kMeshes};
  EXPECT_NO_THROW(RobotModel::fromUrdfString(xml, "/nonexistent", "t.urdf", direct));
  swept::LoadOptions parent;
  parent.package_path = {"/nonexistent", SWEPT_TEST_DATA_DIR};
  EXPECT_NO_THROW(RobotModel::fromUrdfString(xml, "/nonexistent", "t.urdf", parent));
  swept::LoadOptions nowhere;
  nowhere.package_path = {"/nonexistent"};
  expectError([&] { RobotModel::fromUrdfString(xml, "/tmp", "t.urdf", nowhere); },
              {"t.urdf", "link 'arm'", "package 'meshes'", "/nonexistent"});
}

TEST(Urdf, ErrorsNameTheFileTheElementAndWhatWasExpected) {
  expectError([] { RobotModel::fromUrdfFile("/nonexistent/robot.urdf"); }, {"/nonexistent/robot.urdf", "missing"});
  expectError([] { parse("<robot name='t'><link name='a'></robot>"); }, {"test.urdf", "not a valid URDF"});
  expectError([] { parse(robot(R"(<mesh filename="no_such.stl"/>)")); }, {"link 'arm'", "no_such.stl", "missing"});
  expectError([] { parse(robot(R"(<mesh filename="corrupt.stl"/>)")); }, {"corrupt.stl", "cannot be read"});
  expectError([] { parse(robot(R"(<box size="0.1 0 0.1"/>)")); }, {"link 'arm'", "box size y", "positive"});
  expectError([] { parse(robot(R"(<sphere radius="-1"/>)")); }, {"sphere radius", "positive"});
  expectError(
      [] {
        parse(robot("<sphere radius='1'/>", R"(<joint name="free" type="floating"><parent link="base"/><child link="arm"/></joint>)"));
      },
      {"joint 'free'", "floating", "expected revolute, continuous, prismatic or fixed"});
  expectError(
      [] {
        parse(robot("<sphere radius='1'/>", R"(<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
            <axis xyz="0 0 1"/><limit lower="0.5" upper="0.5" effort="0" velocity="1"/></joint>)"));
      },
      {"joint 'j1'", "lower < upper", "lower=0.5"});
  expectError(
      [] {
        parse(robot("<sphere radius='1'/>", R"(<joint name="j1" type="prismatic"><parent link="base"/><child link="arm"/>
            <axis xyz="0 0 1"/><limit lower="1" upper="-1" effort="0" velocity="1"/></joint>)"));
      },
      {"joint 'j1'", "lower < upper"});
  expectError(
      [] {
        parse(robot("<sphere radius='1'/>", R"(<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="-2"/></joint>)"));
      },
      {"joint 'j1'", "velocity >= 0"});
  // urdfdom itself refuses a revolute joint without <limit>; the reason it logs is passed on.
  expectError(
      [] {
        parse(robot("<sphere radius='1'/>", R"(<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
            <axis xyz="0 0 1"/></joint>)"));
      },
      {"test.urdf", "not a valid URDF", "j1"});
}

TEST(Urdf, ANumberThatDoesNotParseIsRefusedNotDroppedWithItsLink) {
  // urdfdom logs an error for size="nan ..." and returns a model without that link's collision
  // elements, all of them: a robot short of geometry whose motions would read "free" through it.
  // The link keeps a second, valid element here, so that a silent drop would show as a count.
  const std::string valid = R"(</geometry></collision><collision><geometry><sphere radius="0.05"/>)";
  expectError([&] { parse(robot(R"(<box size="nan 0.1 0.1"/>)" + valid)); }, {"test.urdf", "urdfdom reported", "[nan]", "arm"});
  expectError([&] { parse(robot(R"(<cylinder radius="inf" length="0.1"/>)" + valid)); }, {"urdfdom reported", "inf", "arm"});
  expectError([&] { parse(robot(R"(<mesh filename="unit_cube.stl" scale="nan 1 1"/>)" + valid)); }, {"urdfdom reported", "scale"});
  // Lengths past 100 m are mistakes (the convex variant of a 1 km box took minutes and gigabytes).
  expectError([&] { parse(robot(R"(<box size="1e6 1 1"/>)")); }, {"link 'arm'", "box size x", "at most 100 m"});
  expectError([&] { parse(robot(R"(<mesh filename="unit_cube.stl" scale="1000 1 1"/>)")); }, {"unit_cube.stl", "every vertex within 100 m"});
  expectError([&] { parse(robot(R"(<sphere radius="0.1"/></geometry><origin xyz="1e4 0 0"/><geometry>)")); },
              {"link 'arm' collision", "origin within 100 m"});
  expectError(
      [] {
        parse(robot("<sphere radius='1'/>", R"(<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
            <origin xyz="1e7 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>)"));
      },
      {"joint 'j1'", "origin within 100 m"});
  const RobotModel ok = parse(robot(R"(<box size="0.1 0.1 0.1"/>)" + valid));
  EXPECT_EQ(ok.collision(ok.chainTip(), swept::CollisionVariant::Detailed).size(), 2u);
}

TEST(Urdf, ATreeIsRefusedWhereAChainIsNeeded) {
  const auto m = parse(R"(<?xml version="1.0"?><robot name="tree"><link name="base"/>
      <joint name="left" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
      <joint name="right" type="revolute"><parent link="base"/><child link="r"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
      <link name="l"/><link name="r"/></robot>)");
  EXPECT_EQ(m.dof(), 2);
  expectError([&] { m.chainTip(); }, {"robot 'tree'", "branches at link 'base'", "serial chain"});
}

TEST(Urdf, ConfigurationChecksNameTheJoint) {
  const auto m = RobotModel::fromUrdfFile(kKr6);
  auto message = [&](const Eigen::VectorXd& q) {
    try {
      m.checkConfiguration(q, "q0");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(Eigen::VectorXd::Zero(5)).find("q0: expected 6 joint values for robot 'kr6r900', got 5"), std::string::npos);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  EXPECT_EQ(message(q), "");
  q[2] = std::nan("");
  EXPECT_NE(message(q).find("q0[2] (joint_a3): expected a finite value"), std::string::npos);
  q[2] = 3.0;
  EXPECT_NE(message(q).find("q0[2] (joint_a3) = 3 rad is outside its limits"), std::string::npos);
}
