// The convex variant must contain the detailed geometry, or a checker using it could miss contact.
#include <gtest/gtest.h>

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
