// CollisionWitness: is every witness true? A witness says a cloud point lies within its value of the
// robot at some time of the motion. Checked independently of the search: at the time the witness
// names, forward kinematics and the exact signed distance of the link's detailed geometry (ShapeSdf)
// must put some cloud point within the value. Also: every inner sphere lies inside its link's
// geometry (its surface sampled in many directions, every sample inside an element); the grid holds
// every point once, in its cell; at one configuration the search finds a witness exactly when a brute
// force over every point and sphere finds one; and bad input gets clear errors. Robots: the KR6 (primitives), the KR6 with gripper (a mesh palm) and
// the mesh-only arm of test_sphere_model.cpp.
#include <cmath>
#include <random>
#include <map>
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

TEST(CollisionWitness, TheGridHoldsEveryPointOnceInItsCell) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  swept::PointCloud cloud(300, 3);
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) cloud.row(i) << u(rng), u(rng) * 0.5, u(rng) + 1;
  cloud.row(7) = cloud.row(3);  // a repeated point is kept twice
  const double h = 0.03;
  const auto grid = swept::CollisionWitness::Grid::build(cloud, h);
  ASSERT_EQ(grid.cell(), h);
  // The expected cells without the grid: floor((p - lo) / h), lo the cloud's smallest coordinates.
  const Vector3d lo_p = cloud.cast<double>().colwise().minCoeff().transpose();
  std::map<std::tuple<int, int, int>, std::multiset<int>> cells;
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    const Vector3d v = (cloud.row(i).cast<double>().transpose() - lo_p) / h;
    const Eigen::Vector3i c(static_cast<int>(std::floor(v.x())), static_cast<int>(std::floor(v.y())),
                            static_cast<int>(std::floor(v.z())));
    EXPECT_EQ(grid.cellOf(cloud.row(i).cast<double>().transpose()), c);
    cells[{c.x(), c.y(), c.z()}].insert(static_cast<int>(i));
  }
  EXPECT_EQ(grid.occupiedCells(), static_cast<int64_t>(cells.size()));
  ASSERT_EQ(grid.points().size(), static_cast<size_t>(cloud.rows()));
  const Eigen::Vector3i lo = grid.cellOf(Vector3d(-0.3, -0.15, 0.7)), hi = grid.cellOf(Vector3d(0.3, 0.15, 1.3));
  long points = 0;
  for (int x = lo.x() - 3; x <= hi.x() + 3; ++x)
    for (int y = lo.y() - 3; y <= hi.y() + 3; ++y)
      for (int z = lo.z() - 3; z <= hi.z() + 3; ++z) {
        const auto [first, last] = grid.cellRange(x, y, z);
        std::multiset<int> held;
        for (uint32_t i = first; i < last; ++i) {
          held.insert(grid.rows()[i]);
          EXPECT_EQ(grid.points()[i], cloud.row(grid.rows()[i]).transpose()) << "point " << grid.rows()[i];
        }
        const auto it = cells.find({x, y, z});
        ASSERT_EQ(held, it == cells.end() ? std::multiset<int>{} : it->second) << x << " " << y << " " << z;
        points += static_cast<long>(held.size());
        // visitCells over the one cell: the same points.
        std::multiset<int> visited;
        grid.visitCells({x, y, z}, {x, y, z}, [&](uint32_t i) {
          visited.insert(grid.rows()[i]);
          return false;
        });
        ASSERT_EQ(visited, held) << x << " " << y << " " << z;
      }
  EXPECT_EQ(points, cloud.rows());
  // visitCells over a range across blocks visits each point in it once, and stops when asked.
  long all = 0;
  EXPECT_FALSE(grid.visitCells(lo - Eigen::Vector3i::Constant(5), hi + Eigen::Vector3i::Constant(5), [&](uint32_t) {
    ++all;
    return false;
  }));
  EXPECT_EQ(all, cloud.rows());
  long until = 0;
  EXPECT_TRUE(grid.visitCells(lo, hi, [&](uint32_t) { return ++until == 10; }));
  EXPECT_EQ(until, 10);
  // A cloud 15 km long and one cell thick: 500,000 cells on one axis, each point in its own cell,
  // and a centre far beyond the grid clamps to a cell that holds nothing.
  swept::PointCloud line(3, 3);
  line << 0, 0, 0, 15000, 0, 0, 7000.005f, 0, 0;
  const auto long_grid = swept::CollisionWitness::Grid::build(line, h);
  ASSERT_EQ(long_grid.cell(), h);
  EXPECT_EQ(long_grid.occupiedCells(), 3);
  for (Eigen::Index i = 0; i < line.rows(); ++i) {
    const Eigen::Vector3i c = long_grid.cellOf(line.row(i).cast<double>().transpose());
    const auto [first, last] = long_grid.cellRange(c.x(), c.y(), c.z());
    ASSERT_EQ(last - first, 1u) << "point " << i;
    EXPECT_EQ(long_grid.rows()[first], i);
    EXPECT_NEAR(c.x(), line(i, 0) / h, 1.0) << "point " << i;
  }
  for (const double far : {1e9, -1e9}) {
    const Eigen::Vector3i c = long_grid.cellOf(Vector3d(far, 0, 0));
    const auto [first, last] = long_grid.cellRange(c.x(), c.y(), c.z());
    EXPECT_EQ(first, last) << far;
  }
}

// A dense cell keeps its first kMaxPointsPerCell points (in cloud order) and the witnesses they give;
// the other cells keep all of theirs.
TEST(CollisionWitness, ADenseCellKeepsItsFirstPointsAndStillGivesWitnesses) {
  constexpr uint32_t kCap = swept::CollisionWitness::Grid::kMaxPointsPerCell;
  swept::PointCloud cloud(1000 + 3, 3);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.001, 0.009);
  for (Eigen::Index i = 0; i < 1000; ++i) cloud.row(i) << u(rng), u(rng), u(rng);  // one 3 cm cell
  cloud.row(1000) << 0.5f, 0.5f, 0.5f;
  cloud.row(1001) << 0.51f, 0.5f, 0.5f;
  cloud.row(1002) << 0.5f, 0.52f, 0.5f;
  const auto grid = swept::CollisionWitness::Grid::build(cloud, 0.03);
  ASSERT_EQ(grid.points().size(), kCap + 3);
  const auto [first, last] = grid.cellRange(0, 0, 0);
  ASSERT_EQ(last - first, kCap);
  for (uint32_t i = first; i < last; ++i) EXPECT_EQ(grid.rows()[i], static_cast<int>(i - first));  // the first ones
  long far = 0;
  grid.visitCells(grid.cellOf({0.49, 0.49, 0.49}), grid.cellOf({0.53, 0.53, 0.53}), [&](uint32_t i) {
    far += grid.rows()[i] >= 1000;
    return false;
  });
  EXPECT_EQ(far, 3);
  // A robot at rest whose sphere holds the dense cell: a witness, from one of the points kept.
  const swept::CollisionWitness w = swept::CollisionWitness::build(kr6());
  swept::FkWorkspace fk(kr6());
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(kr6().dof());
  swept::forwardKinematics(kr6(), fk, q);
  const auto& s = w.spheres().back();
  swept::PointCloud moved = cloud;
  const Vector3d shift = fk.X_WL[s.link] * s.p_LC - Vector3d(0.005, 0.005, 0.005);
  for (Eigen::Index i = 0; i < moved.rows(); ++i) moved.row(i) += shift.cast<float>().transpose();
  swept::CollisionWitness::Workspace ws(kr6());
  swept::CollisionWitness::Found where;
  const float value = w.find(swept::LinearMotion{q, q}, w.index(moved), w.query(0.005), ws, &where);
  ASSERT_TRUE(std::isfinite(value));
  EXPECT_LT(where.point, static_cast<int>(kCap));
  EXPECT_LE(value, -s.radius + 0.01);
}

// At one configuration (q0 = q1: every sampled time the same) the search is exact: it finds a
// witness if and only if some cloud point lies within reach of some inner sphere, a brute force over
// every pair, and its value is that pair's |p - c| - r + slack.
TEST(CollisionWitness, AtOneConfigurationTheSearchFindsAWitnessExactlyWhenABruteForceDoes) {
  for (const swept::RobotModel* model : {&kr6(), &kr6Gripper(), &meshArm()}) {
    SCOPED_TRACE(model->name());
    const swept::CollisionWitness w = swept::CollisionWitness::build(*model);
    swept::CollisionWitness::Workspace ws(*model);
    swept::FkWorkspace fk(*model);
    std::mt19937_64 rng(5);
    std::normal_distribution<double> g;
    int found = 0, trials = 0;
    for (int trial = 0; trial < 40; ++trial) {
      const Eigen::VectorXd q = randomQ(*model, rng);
      swept::forwardKinematics(*model, fk, q);
      // A few points about the inner spheres' surfaces, 3 cm inside to 6 cm outside: within reach of
      // one at some thresholds and not at others.
      swept::PointCloud cloud(4, 3);
      for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
        const auto& s = w.spheres()[std::uniform_int_distribution<size_t>(0, w.spheres().size() - 1)(rng)];
        const double out = s.radius + std::uniform_real_distribution<double>(-0.03, 0.06)(rng);
        const Vector3d p = fk.X_WL[s.link] * s.p_LC + out * Vector3d(g(rng), g(rng), g(rng)).normalized();
        cloud.row(i) = p.cast<float>().transpose();
      }
      const auto grid = w.index(cloud);
      for (const double threshold : {0.005, -0.01, 0.03}) {
        const auto query = w.query(threshold);
        double best = 1e300;
        for (const auto& s : w.spheres())
          for (Eigen::Index i = 0; i < cloud.rows(); ++i)
            best = std::min(best, (cloud.row(i).cast<double>().transpose() - fk.X_WL[s.link] * s.p_LC).norm() - s.radius);
        swept::CollisionWitness::Found where;
        const float value = w.find(swept::LinearMotion{q, q}, grid, query, ws, &where);
        ++trials;
        // Pairs within 1e-7 m of the threshold may go either way (rounding): none were drawn so close.
        const double margin_left = threshold - (best + swept::CollisionWitness::kSlack);
        if (std::abs(margin_left) < 1e-7) continue;
        ASSERT_EQ(std::isfinite(value), margin_left > 0) << "best pair " << best << " m, threshold " << threshold;
        if (!std::isfinite(value)) continue;
        ++found;
        EXPECT_LE(value, threshold);
        // The value is the pair's, of the point and sphere the search names.
        const auto& s = w.spheres()[static_cast<size_t>(where.sphere)];
        ASSERT_GE(where.point, 0);
        const double pair = (cloud.row(where.point).cast<double>().transpose() - where.p_WC).norm() - s.radius;
        EXPECT_NEAR(value, pair + swept::CollisionWitness::kSlack, 1e-6);
        EXPECT_GE(static_cast<double>(value), pair);
      }
    }
    EXPECT_GT(found, trials / 5);
    EXPECT_LT(found, trials);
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
          // The point it names lies within its value of the link's geometry.
          ASSERT_GE(where.point, 0);
          ASSERT_LT(where.point, cloud.rows());
          const Vector3d p = cloud.row(where.point).cast<double>().transpose();
          EXPECT_LE(sdfs[sphere.link].at(fk.X_WL[sphere.link].inverse() * p), value + 1e-9)
              << "a witness of value " << value << " m, but its point is not that near the link";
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
                "expected a grid of 0.03 m cells, got 0.02 m");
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
  // Any finite threshold.
  EXPECT_NO_THROW(w.query(2.0));
}

// The reach of each sphere: radius + threshold - slack, so that a point at the reach is a witness of
// value exactly the threshold.
TEST(CollisionWitness, QueryReachIsRadiusPlusThresholdLessTheSlack) {
  const swept::CollisionWitness w = swept::CollisionWitness::build(kr6());
  for (const double threshold : {0.005, 0.0, -0.02, 0.1}) {
    const auto q = w.query(threshold);
    ASSERT_EQ(q.reach.size(), w.spheres().size());
    EXPECT_EQ(q.threshold, threshold);
    for (size_t s = 0; s < w.spheres().size(); ++s)
      EXPECT_DOUBLE_EQ(q.reach[s], w.spheres()[s].radius + threshold - swept::CollisionWitness::kSlack);
  }
}
