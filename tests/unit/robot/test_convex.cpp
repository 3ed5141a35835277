// The convex variant must contain the detailed geometry, or a checker using it could miss contact.
#include <algorithm>
#include <array>

#include <gtest/gtest.h>

#include "swept/geometry.hpp"
#include "swept/robot_model.hpp"

TEST(ConvexVariant, EveryLinkHullContainsItsDetailedGeometry) {
  for (const char* file : {"kr6r900.urdf", "kr6r900_gripper.urdf"}) {
    const auto m = swept::RobotModel::fromUrdfFile(std::string(SWEPT_ASSETS_DIR "/robots/kr6r900/") + file);
    for (size_t li = 0; li < m.links().size(); ++li) {
      const auto& link = m.links()[li];
      if (link.collision.empty()) {
        EXPECT_FALSE(link.convex);
        continue;
      }
      ASSERT_TRUE(link.convex);
      EXPECT_TRUE(link.convex->isClosed()) << link.name;
      ASSERT_EQ(m.collision(static_cast<int>(li), swept::CollisionVariant::Convex).size(), 1u);
      // Dense exact surface samples (not the circumscribed ones the hull was built from).
      for (const auto& e : link.collision) {
        for (const auto& p_G : swept::surfaceSamples(e.shape, 0.002)) {
          const Eigen::Vector3d p = e.X_LG * p_G;
          for (const auto& t : link.convex->triangles) {
            const auto& a = link.convex->vertices[t[0]];
            const Eigen::Vector3d n =
                (link.convex->vertices[t[1]] - a).cross(link.convex->vertices[t[2]] - a).normalized();
            ASSERT_LE(n.dot(p - a), 1e-9) << link.name << " " << e.name << " point " << p.transpose();
          }
        }
      }
    }
  }
}

TEST(ConvexHull, OfACubeIsTwelveOutwardTriangles) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 8; ++i) pts.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  pts.emplace_back(0.5, 0.5, 0.5);  // interior point must be dropped
  const auto hull = swept::convexHull(pts, "cube");
  EXPECT_EQ(hull.vertices.size(), 8u);
  EXPECT_EQ(hull.triangles.size(), 12u);
  EXPECT_TRUE(hull.isClosed());
  EXPECT_THROW(swept::convexHull({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}, "flat"), std::invalid_argument);
}

// The exact checker's broad phase puts an oriented box around every link hull of a mesh robot:
// every vertex of the hull (and so of the link, which the hull holds) must lie inside it, and a box
// in any orientation, a cube included, must come back as itself (the fit must not fall back to a
// loose frame).
TEST(OrientedBoundingBox, HoldsEveryHullVertexAndFitsARotatedBoxExactly) {
  auto inside = [](const swept::OrientedBox& b, const Eigen::Vector3d& p) {
    const Eigen::Vector3d c = b.X_MB.inverse() * p;
    return (c.cwiseAbs() - b.size / 2).maxCoeff() <= 0;
  };
  for (const char* file : {"kr6r900/kr6r900.urdf", "kr6r900/kr6r900_gripper.urdf", "kr6r900_mesh/kr6r900_mesh.urdf"}) {
    const auto m = swept::RobotModel::fromUrdfFile(std::string(SWEPT_ASSETS_DIR "/robots/") + file);
    for (const auto& link : m.links()) {
      if (!link.convex) continue;
      const auto box = swept::orientedBoundingBox(*link.convex);
      ASSERT_TRUE(box.X_MB.matrix().allFinite());
      EXPECT_NEAR((box.X_MB.linear().transpose() * box.X_MB.linear() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
      for (const auto& v : link.convex->vertices) ASSERT_TRUE(inside(box, v)) << file << " " << link.name << " " << v.transpose();
      // No larger than the axis-aligned box of the same vertices (one of the frames it tries).
      Eigen::Vector3d lo = link.convex->vertices[0], hi = lo;
      for (const auto& v : link.convex->vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
      EXPECT_LE(box.size.prod(), (hi - lo).prod() * (1 + 1e-6)) << link.name;
    }
  }
  for (int trial = 0; trial < 20; ++trial) {
    // A cube's vertices have no principal axes: only the facets can give its frame.
    const Eigen::Vector3d size = trial % 2 ? Eigen::Vector3d(0.3, 0.12, 0.05) : Eigen::Vector3d::Constant(0.2);
    swept::Pose X = swept::Pose::Identity();
    X.linear() = Eigen::Quaterniond(Eigen::Vector4d::Random().normalized()).toRotationMatrix();
    X.translation() = Eigen::Vector3d::Random();
    swept::TriangleMesh mesh = swept::boxMesh(size);
    for (auto& v : mesh.vertices) v = X * v;
    const auto box = swept::orientedBoundingBox(swept::convexHull(mesh.vertices, "rotated box"));
    std::array<double, 3> got{box.size[0], box.size[1], box.size[2]}, want{size[0], size[1], size[2]};
    std::sort(got.begin(), got.end());
    std::sort(want.begin(), want.end());
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(got[a], want[a], 1e-9) << "trial " << trial;
    EXPECT_NEAR((box.X_MB.translation() - X.translation()).norm(), 0, 1e-9);
  }
  EXPECT_THROW(swept::orientedBoundingBox(swept::TriangleMesh{}), std::invalid_argument);
}
