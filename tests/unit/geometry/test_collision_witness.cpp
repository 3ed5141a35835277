// CollisionWitness: is every witness true? A witness says a cloud point lies within its value of the
// robot at some time of the motion. Checked independently of the search: at the time the witness
// names, forward kinematics and the exact signed distance of the link's detailed geometry (ShapeSdf)
// must put some cloud point within the value. Also: every inner sphere lies inside its link's
// geometry (its surface sampled in many directions, every sample inside an element); the occupancy
// grid marks exactly the cells of the cloud's points, and its blocks never miss an occupied cell; and
// bad input gets clear errors. Robots: the KR6 (primitives), the KR6 with gripper (a mesh palm) and
// the mesh-only arm of test_sphere_model.cpp.
#include <cmath>
#include <random>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

#include "swept/collision_witness.hpp"
#include "swept/kinematics.hpp"
#include "swept/shape_sdf.hpp"
#include "../../support/kr6_fixture.hpp"

const swept::RobotModel& meshArm();  // test_sphere_model.cpp

namespace {

using Eigen::Vector3d;

using swept::test::kr6;
using swept::test::kr6Gripper;
using swept::test::randomQ;

// The link's detailed geometry as exact signed distances in the link frame.
struct LinkSdf {
  std::vector<std::pair<swept::ShapeSdf, swept::Pose>> elements;  // (sdf, X_GL)
  double at(const Vector3d& p_L) const {
    double d = 1e300;
    for (const auto& [sdf, X_GL] : elements) d = std::min(d, sdf.signedDistance(X_GL * p_L));
    return d;
  }
};
std::vector<LinkSdf> linkSdfs(const swept::RobotModel& model) {
  std::vector<LinkSdf> out(model.links().size());
  for (size_t l = 0; l < model.links().size(); ++l)
    for (const auto& e : model.collision(static_cast<int>(l), swept::CollisionVariant::Detailed))
      out[l].elements.emplace_back(swept::ShapeSdf(e.shape), e.X_LG.inverse());
  return out;
}

}  // namespace

TEST(CollisionWitness, InnerSpheresLieInsideTheLinkGeometry) {
  for (const swept::RobotModel* model : {&kr6(), &kr6Gripper(), &meshArm()}) {
    SCOPED_TRACE(model->name());
    const swept::CollisionWitness w = swept::CollisionWitness::build(*model);
    ASSERT_GE(w.spheres().size(), 3u);
    const auto sdfs = linkSdfs(*model);
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g;
    std::vector<int> per_link(model->links().size(), 0);
    for (const auto& s : w.spheres()) {
      ++per_link[s.link];
      EXPECT_GE(s.radius, w.options().min_radius);
      EXPECT_LE(sdfs[s.link].at(s.p_LC), -s.radius);
      // The ball's surface, 400 directions: every point inside (or on) the geometry.
      for (int k = 0; k < 400; ++k) {
        const Vector3d u = Vector3d(g(rng), g(rng), g(rng)).normalized();
        EXPECT_LE(sdfs[s.link].at(s.p_LC + s.radius * u), 1e-9) << "link " << s.link;
      }
    }
    for (int n : per_link) EXPECT_LE(n, w.options().max_spheres_per_link);
  }
}

TEST(CollisionWitness, TheGridMarksExactlyThePointsCellsAndItsBlocksMissNone) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  swept::PointCloud cloud(300, 3);
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) cloud.row(i) << u(rng), u(rng) * 0.5, u(rng) + 1;
  const auto grid = swept::CollisionWitness::Grid::build(cloud, 0.01);
  // The expected cells without the grid: floor((p - lo) / h), lo the cloud's smallest coordinates.
  const Vector3d lo_p = cloud.cast<double>().colwise().minCoeff().transpose();
  std::set<std::tuple<int, int, int>> cells;
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    const Vector3d u = (cloud.row(i).cast<double>().transpose() - lo_p) / 0.01;
    cells.insert({static_cast<int>(std::floor(u.x())), static_cast<int>(std::floor(u.y())), static_cast<int>(std::floor(u.z()))});
    EXPECT_EQ(grid.cellOf(cloud.row(i).cast<double>().transpose()), Eigen::Vector3i(static_cast<int>(std::floor(u.x())),
                                                                                  static_cast<int>(std::floor(u.y())),
                                                                                  static_cast<int>(std::floor(u.z()))));
  }
  EXPECT_EQ(grid.occupiedCells(), static_cast<int64_t>(cells.size()));
  const Eigen::Vector3i lo = grid.cellOf(Vector3d(-0.3, -0.15, 0.7)), hi = grid.cellOf(Vector3d(0.3, 0.15, 1.3));
  constexpr int R = swept::CollisionWitness::Grid::kReach;
  long near_checked = 0;
  for (int x = lo.x() - 8; x <= hi.x() + 8; ++x)
    for (int y = lo.y() - 8; y <= hi.y() + 8; ++y)
      for (int z = lo.z() - 8; z <= hi.z() + 8; ++z) {
        ASSERT_EQ(grid.occupied(x, y, z), cells.count({x, y, z}) == 1) << x << " " << y << " " << z;
        if (grid.nearOccupied({x, y, z})) continue;
        // No occupied cell within kReach on every axis.
        ++near_checked;
        for (const auto& [cx, cy, cz] : cells)
          ASSERT_FALSE(std::abs(cx - x) <= R && std::abs(cy - y) <= R && std::abs(cz - z) <= R) << x << " " << y << " " << z;
      }
  EXPECT_GT(near_checked, 1000);  // the blocks skip something
  // A cloud 15 km long and one cell thick: 1.5 million cells on one axis, each point in its own cell,
  // and a centre far beyond the grid lands where no offset reaches back in.
  swept::PointCloud line(3, 3);
  line << 0, 0, 0, 15000, 0, 0, 7000.005f, 0, 0;
  const auto long_grid = swept::CollisionWitness::Grid::build(line, 0.01);
  ASSERT_EQ(long_grid.cell(), 0.01);
  EXPECT_EQ(long_grid.occupiedCells(), 3);
  for (Eigen::Index i = 0; i < line.rows(); ++i) {
    const Eigen::Vector3i c = long_grid.cellOf(line.row(i).cast<double>().transpose());
    EXPECT_TRUE(long_grid.occupied(c.x(), c.y(), c.z())) << "point " << i;
    EXPECT_NEAR(c.x(), line(i, 0) / 0.01, 1.0) << "point " << i;
  }
  EXPECT_FALSE(long_grid.occupied(1000000, 0, 0));
  for (const double far : {1e9, -1e9}) {
    const Eigen::Vector3i c = long_grid.cellOf(Vector3d(far, 0, 0));
    for (int d = -R; d <= R; ++d) EXPECT_FALSE(long_grid.occupied(c.x() + d, 0, 0)) << far;
  }
}

// Every witness found over random motions and clouds near them: at its time, some cloud point lies
// within its value of the link's exact geometry; most motions that pass through the cloud have one;
// a cloud far away gives none.
TEST(CollisionWitness, EveryWitnessIsACloudPointWithinItsValueOfTheRobotAtItsTime) {
  for (const swept::RobotModel* model : {&kr6(), &kr6Gripper(), &meshArm()}) {
    SCOPED_TRACE(model->name());
    const swept::CollisionWitness w = swept::CollisionWitness::build(*model);
    const auto sdfs = linkSdfs(*model);
    swept::CollisionWitness::Workspace ws(*model);
    swept::FkWorkspace fk(*model);
    std::mt19937_64 rng(11);
    int found = 0, tried = 0;
    for (int trial = 0; trial < 30; ++trial) {
      const Eigen::VectorXd q0 = randomQ(*model, rng), q1 = randomQ(*model, rng), q2 = randomQ(*model, rng);
      std::vector<swept::Motion> motions{swept::LinearMotion{q0, q1}};
      if (model == &kr6Gripper()) {
        if (swept::Path::tryMake(*model, swept::SplineMotion{q0, q1})) motions.push_back(swept::SplineMotion{q0, q1});
        motions.push_back(swept::CompositeMotion{{swept::LinearMotion{q0, q1}, swept::LinearMotion{q1, q2}}});
      }
      for (const auto& motion : motions) {
        // A cloud around the robot at random times of the first segment: points on random rays from
        // link origins, 0 to 15 cm out, so some lie inside the robot and some near it.
        const swept::Path path = std::visit([&](const auto& s) { return swept::Path::make(*model, swept::Motion(s)); },
                                            swept::segmentsOf(motion).front());
        swept::PointCloud cloud(200, 3);
        std::normal_distribution<double> g;
        for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
          swept::forwardKinematics(*model, fk, path.at(std::uniform_real_distribution<double>(0, 1)(rng)));
          const int l = std::uniform_int_distribution<int>(0, static_cast<int>(model->links().size()) - 1)(rng);
          const Vector3d p = fk.X_WL[l].translation() +
                             std::uniform_real_distribution<double>(0, 0.15)(rng) * Vector3d(g(rng), g(rng), g(rng)).normalized();
          cloud.row(i) = p.cast<float>().transpose();
        }
        for (const double threshold : {0.005, -0.01, 0.05}) {
          const auto query = w.query(threshold);
          const auto grid = w.index(cloud);
          swept::CollisionWitness::Found where;
          const float value = w.find(motion, grid, query, ws, &where);
          ++tried;
          if (!std::isfinite(value)) continue;
          ++found;
          ASSERT_LE(value, threshold);
          // Independently: the robot at that time, the sphere's link, the nearest cloud point.
          const swept::Segment seg = swept::segmentsOf(motion)[static_cast<size_t>(where.segment)];
          const swept::Path at = std::visit([&](const auto& s) { return swept::Path::make(*model, swept::Motion(s)); }, seg);
          Eigen::VectorXd q(model->dof());
          if (std::holds_alternative<swept::LinearMotion>(seg)) {
            const auto& lin = std::get<swept::LinearMotion>(seg);
            q = lin.q0 + where.s * (lin.q1 - lin.q0);
          } else {
            at.at(where.s, q);
          }
          swept::forwardKinematics(*model, fk, q);
          const auto& sphere = w.spheres()[static_cast<size_t>(where.sphere)];
          EXPECT_LT((fk.X_WL[sphere.link] * sphere.p_LC - where.p_WC).norm(), 1e-9);
          double nearest = 1e300;
          for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
            const Vector3d p = cloud.row(i).cast<double>().transpose();
            nearest = std::min(nearest, sdfs[sphere.link].at(fk.X_WL[sphere.link].inverse() * p));
          }
          EXPECT_LE(nearest, value + 1e-9) << "a witness of value " << value << " m, but no cloud point that near the link";
        }
        // The same cloud 5 m away: nothing.
        swept::PointCloud far = cloud;
        far.col(0).array() += 5.0f;
        EXPECT_EQ(w.find(motion, w.index(far), w.query(0.005), ws), std::numeric_limits<float>::infinity());
      }
    }
    EXPECT_GT(found, tried / 3) << "the search finds too few witnesses for this test to mean much";
  }
}

TEST(CollisionWitness, BadInputGetsClearErrors) {
  const auto expectMessage = [](auto&& f, const std::string& part) {
    try {
      f();
      ADD_FAILURE() << "no exception; expected one naming '" << part << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  swept::CollisionWitnessOptions o;
  o.grid_cell = 0;
  expectMessage([&] { swept::CollisionWitness::build(kr6(), o); }, "grid cell");
  o = {};
  o.min_radius = std::nan("");
  expectMessage([&] { swept::CollisionWitness::build(kr6(), o); }, "minimum radius");
  o = {};
  o.min_radius = 1.0;
  expectMessage([&] { swept::CollisionWitness::build(kr6(), o); }, "holds a sphere of at least 1 m");
  o = {};
  o.max_times = 1;
  expectMessage([&] { swept::CollisionWitness::build(kr6(), o); }, "sampled times");
  const swept::CollisionWitness w = swept::CollisionWitness::build(kr6());
  expectMessage([&] { w.query(std::nan("")); }, "threshold");
  swept::PointCloud cloud(1, 3);
  cloud << 0.5f, 0, 0.5f;
  expectMessage([&] { swept::CollisionWitness::Grid::build(swept::PointCloud(0, 3), 0.01); }, "empty cloud");
  swept::PointCloud nan_cloud = cloud;
  nan_cloud(0, 1) = std::nanf("");
  expectMessage([&] { w.index(nan_cloud); }, "point 0 is not finite");
  swept::CollisionWitness::Workspace ws(kr6());
  const auto query = w.query(0.005);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(kr6().dof());
  expectMessage([&] { w.find(swept::LinearMotion{q, q}, swept::CollisionWitness::Grid::build(cloud, 0.02), query, ws); },
                "expected a grid of 0.01 m cells, got 0.02 m");
  expectMessage([&] { w.find(swept::LinearMotion{Eigen::VectorXd::Zero(3), Eigen::VectorXd::Zero(3)}, w.index(cloud), query, ws); },
                "expected a motion of 6 joints");
  const swept::CollisionWitness other = swept::CollisionWitness::build(kr6Gripper());
  expectMessage([&] { w.find(swept::LinearMotion{q, q}, w.index(cloud), other.query(0.005), ws); }, "query made by this witness");
  // Another witness object with the same spheres but other options: its query is refused too.
  swept::CollisionWitnessOptions wide;
  wide.step = 0.2;
  const swept::CollisionWitness same_spheres = swept::CollisionWitness::build(kr6(), wide);
  expectMessage([&] { w.find(swept::LinearMotion{q, q}, w.index(cloud), same_spheres.query(0.005), ws); },
                "query made by this witness");
  // Any finite threshold: a margin of 2 m finds witnesses within the offsets' reach.
  EXPECT_NO_THROW(w.query(2.0));
}

// The search's claim in closed form: a point of the cell at offset d lies within the farthest corner
// distance of the two cells, sqrt(sum (|d_i| + 1)^2) h, of the centre, whose cell is the first one.
// Every offset's value must cover that (minus the sphere's radius) and stay at or below the threshold;
// offsets are nearest first and at most max_offsets.
TEST(CollisionWitness, QueryValuesCoverTheFarthestPointsOfTheirCells) {
  const swept::CollisionWitness w = swept::CollisionWitness::build(kr6());
  for (const double threshold : {0.005, 0.0, -0.02, 0.1}) {
    const auto q = w.query(threshold);
    ASSERT_EQ(q.begin.size(), w.spheres().size() + 1);
    long offsets = 0;
    for (size_t s = 0; s < w.spheres().size(); ++s) {
      const double r = w.spheres()[s].radius, h = q.cell;
      ASSERT_LE(q.begin[s + 1] - q.begin[s], w.options().max_offsets);
      double last = -1e300;
      for (int o = q.begin[s]; o < q.begin[s + 1]; ++o) {
        const Eigen::Vector3i d = q.offsets[static_cast<size_t>(o)];
        const double far = std::sqrt(std::pow(std::abs(d.x()) + 1, 2) + std::pow(std::abs(d.y()) + 1, 2) +
                                     std::pow(std::abs(d.z()) + 1, 2)) * h;
        EXPECT_GE(q.value[static_cast<size_t>(o)], far - r) << "sphere " << s << " offset " << d.transpose();
        EXPECT_LE(q.value[static_cast<size_t>(o)], threshold);
        EXPECT_GE(q.value[static_cast<size_t>(o)], last);
        last = q.value[static_cast<size_t>(o)];
        ++offsets;
      }
    }
    if (threshold >= 0) EXPECT_GT(offsets, 0);
  }
}
