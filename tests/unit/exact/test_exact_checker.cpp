// ExactChecker against independent references: closed-form distances for a sphere on a slider or
// on a swinging arm, brute-force dense sampling for the continuous certificate, FK-sampled element
// points for the motion bound, and agreement between the three modes on the KR6 among boxes.
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <octomap/octomap.h>

#include "swept/exact_checker.hpp"
#include "swept/kinematics.hpp"

using namespace swept;

namespace {

// One prismatic joint along x carrying a sphere of radius 0.1 m: its distance to a solid box
// whose near face is the plane x = 0.9 is 0.8 - q, by hand.
RobotModel slider() {
  const char* xml = R"(<robot name="slider">
    <link name="base"/>
    <joint name="x" type="prismatic"><parent link="base"/><child link="ball"/>
      <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
    <link name="ball"><collision name="s"><geometry><sphere radius="0.1"/></geometry></collision></link>
  </robot>)";
  return RobotModel::fromUrdfString(xml, "/tmp", "slider.urdf");
}

// One revolute joint about z carrying a 5 mm sphere 1 m out along x.
RobotModel swinger() {
  const char* xml = R"(<robot name="swinger">
    <link name="base"/>
    <joint name="a" type="revolute"><parent link="base"/><child link="arm"/>
      <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="0" velocity="1"/></joint>
    <link name="arm"><collision name="tip"><origin xyz="1 0 0"/><geometry><sphere radius="0.005"/></geometry></collision></link>
  </robot>)";
  return RobotModel::fromUrdfString(xml, "/tmp", "swinger.urdf");
}

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

Scene wallAt(double x_face, double thickness = 0.2) {
  Scene s;
  BoxObstacle b;
  b.size = Eigen::Vector3d(thickness, 2, 2);
  b.X_WB.translation() = Eigen::Vector3d(x_face + thickness / 2, 0, 0);
  s.boxes.push_back(b);
  return s;
}

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(v.size());
  int i = 0;
  for (double x : v) out[i++] = x;
  return out;
}

// A few random boxes around the KR6: dense enough that some motions collide and some are free.
Scene randomBoxes(uint64_t seed, int count) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> xy(-1, 1), z(0, 1.5), side(0.01, 0.1), u(0, 1);
  Scene s;
  for (int i = 0; i < count; ++i) {
    BoxObstacle b;
    b.size = Eigen::Vector3d(side(rng), side(rng), side(rng));
    b.X_WB.linear() = Eigen::Quaterniond(u(rng), u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized().toRotationMatrix();
    b.X_WB.translation() = Eigen::Vector3d(xy(rng), xy(rng), z(rng));
    s.boxes.push_back(b);
  }
  return s;
}

Eigen::VectorXd randomQ(const RobotModel& m, std::mt19937_64& rng) {
  Eigen::VectorXd q(m.dof());
  for (int i = 0; i < m.dof(); ++i)
    q[i] = std::uniform_real_distribution<double>(m.samplingLower()[i], m.samplingUpper()[i])(rng);
  return q;
}

}  // namespace

TEST(ExactChecker, DiscreteMatchesClosedFormOnSlider) {
  const RobotModel robot = slider();
  ExactChecker checker(robot, wallAt(0.9));
  for (double q : {-0.5, 0.0, 0.3, 0.79}) EXPECT_NEAR(checker.distance(vec({q})), 0.8 - q, 1e-6) << q;
  EXPECT_LT(checker.distance(vec({0.85})), 0) << "penetration of a solid box has a negative depth";
  EXPECT_TRUE(checker.collides(vec({0.85})));
  EXPECT_FALSE(checker.collides(vec({0.7})));

  const ExactResult r = checker.check(LinearMotion{vec({0.0}), vec({0.5})}, CheckMode::Discrete, 0.005);
  ASSERT_TRUE(r.clearance.has_value());
  EXPECT_NEAR(*r.clearance, 0.3, 1e-6);
  EXPECT_EQ(r.critical_step, 200);
  EXPECT_TRUE(r.free);
  EXPECT_EQ(r.configurations, 201);
  EXPECT_GE(r.fcl_queries, 201);
}

TEST(ExactChecker, DecisionAndCertifiedAgreeWithClosedFormAroundTheMargin) {
  const RobotModel robot = slider();
  ExactChecker checker(robot, wallAt(0.9));
  const Motion m = LinearMotion{vec({0.0}), vec({0.5})};  // clearance 0.3 at s = 1
  for (CheckMode mode : {CheckMode::Decision, CheckMode::Certified}) {
    EXPECT_TRUE(checker.check(m, mode, 0.29).free) << toString(mode);
    const ExactResult no = checker.check(m, mode, 0.31);
    EXPECT_FALSE(no.free) << toString(mode);
    // The first configuration within 0.31 m is q > 0.49, i.e. s > 0.98.
    EXPECT_GE(no.critical_s, 0.98) << toString(mode);
  }
  const ExactResult c = checker.check(m, CheckMode::Certified, 0.29);
  ASSERT_FALSE(c.certificate.intervals.empty());
  EXPECT_DOUBLE_EQ(c.certificate.intervals.front().s0, 0.0);
  EXPECT_DOUBLE_EQ(c.certificate.intervals.back().s1, 1.0);
  for (size_t i = 1; i < c.certificate.intervals.size(); ++i)
    EXPECT_DOUBLE_EQ(c.certificate.intervals[i].s0, c.certificate.intervals[i - 1].s1);
  EXPECT_GT(c.certificate.min_lower_bound, 0.29);
  EXPECT_LE(c.certificate.min_lower_bound, 0.3 + 1e-6) << "a lower bound cannot exceed the true clearance";
}

TEST(ExactChecker, CertifiedCatchesACollisionBetweenSamplesThatDiscreteMisses) {
  // The tip sweeps an arc of 1 m radius; 200 steps over 2.8 rad are 14 mm apart. A 2 mm slab
  // crossing the arc sits at the angle half-way between samples 100 and 101: the nearest samples
  // are 1 m x sin(7 mrad) = 6.99994 mm from its mid-plane, so their clearance is 0.99994 mm (minus
  // the slab's 1 mm and the sphere's 5 mm) and the discrete check calls the motion free for a
  // 0.9 mm margin although the 5 mm sphere passes right through the slab.
  const RobotModel robot = swinger();
  const double a0 = -1.4, a1 = 1.4;
  const double mid = a0 + (a1 - a0) * 100.5 / 200;
  Scene s;
  BoxObstacle slab;
  slab.size = Eigen::Vector3d(0.5, 0.002, 0.5);  // thin along the direction of motion
  slab.X_WB.linear() = Eigen::AngleAxisd(mid, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  slab.X_WB.translation() = Eigen::Vector3d(std::cos(mid), std::sin(mid), 0);
  s.boxes.push_back(slab);
  ExactChecker checker(robot, s);
  const Motion m = LinearMotion{vec({a0}), vec({a1})};
  const double margin = 0.0009;
  const ExactResult d = checker.check(m, CheckMode::Discrete, margin);
  EXPECT_TRUE(d.free) << "the samples straddle the slab: clearance " << *d.clearance;
  EXPECT_NEAR(*d.clearance, 0.00099994, 1e-7) << "sphere-box distance is exact";
  const ExactResult c = checker.check(m, CheckMode::Certified, margin);
  EXPECT_FALSE(c.free);
  EXPECT_TRUE(c.decided);
  ASSERT_GT(c.critical_s, 100.0 / 200);
  ASSERT_LT(c.critical_s, 101.0 / 200);
  // The violation it reports is real: at that angle the tip is within the margin of the slab.
  const double angle = a0 + (a1 - a0) * c.critical_s;
  EXPECT_LE(checker.distance(vec({angle})), margin);
}

TEST(ExactChecker, LeverArmsBoundEveryElementPointsDisplacement) {
  // For random pairs (q, q'), every surface sample of every element moves no more than
  // sum_j |q'_j - q_j| R_j: the bound the Certified mode rests on, checked through FK.
  ExactChecker checker(kr6(), randomBoxes(1, 1));
  FkWorkspace a(kr6()), b(kr6());
  std::mt19937_64 rng(7);
  int element = 0;
  std::vector<std::pair<int, std::vector<Eigen::Vector3d>>> samples;  // link, points in L
  for (int li = 0; li < static_cast<int>(kr6().links().size()); ++li)
    for (const auto& ce : kr6().collision(li, CollisionVariant::Detailed)) {
      std::vector<Eigen::Vector3d> pts;
      for (const auto& p : surfaceSamples(ce.shape, 0.01)) pts.push_back(ce.X_LG * p);
      samples.push_back({li, pts});
    }
  ASSERT_EQ(static_cast<int>(samples.size()), checker.robotElements());
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd q = randomQ(kr6(), rng);
    // Small and large steps: the bound must hold for both.
    const Eigen::VectorXd dq = (randomQ(kr6(), rng) - q) * (trial % 2 ? 1.0 : 0.02);
    forwardKinematics(kr6(), a, q);
    forwardKinematics(kr6(), b, q + dq);
    element = 0;
    for (const auto& [li, pts] : samples) {
      double bound = 0;
      for (int j = 0; j < kr6().dof(); ++j) bound += std::abs(dq[j]) * checker.leverArm(element, j);
      for (const auto& p : pts) {
        const double moved = (b.X_WL[li] * p - a.X_WL[li] * p).norm();
        ASSERT_LE(moved, bound + 1e-12) << "element " << element << " trial " << trial;
      }
      ++element;
    }
  }
}

TEST(ExactChecker, ModesAgreeOnKr6AmongBoxesAndCertifiedHoldsUnderDenseSampling) {
  // 3 scenes x 10 motions: small, since every Discrete check is 201 distance queries. Seeds fixed.
  std::mt19937_64 rng(2024);
  const double margin = 0.005;
  int free_count = 0, total = 0;
  for (uint64_t scene_seed = 11; scene_seed < 14; ++scene_seed) {
    ExactChecker checker(kr6(), randomBoxes(scene_seed, 12));
    const Eigen::VectorXd start = randomQ(kr6(), rng);
    for (int k = 0; k < 10; ++k) {
      const Motion m = LinearMotion{start, randomQ(kr6(), rng)};
      const ExactResult d = checker.check(m, CheckMode::Discrete, margin);
      const ExactResult x = checker.check(m, CheckMode::Decision, margin);
      const ExactResult c = checker.check(m, CheckMode::Certified, margin);
      ASSERT_TRUE(d.clearance.has_value());
      EXPECT_EQ(d.free, *d.clearance > margin);
      EXPECT_EQ(x.free, d.free) << checker.reproduction(m, d.critical_s, "decision disagrees with discrete");
      EXPECT_LE(x.fcl_queries, d.fcl_queries) << "decision should never need more queries than discrete";
      if (c.free) {
        EXPECT_TRUE(d.free) << "a certified-free motion is free at the discrete steps too";
        EXPECT_LE(c.certificate.min_lower_bound, *d.clearance + 1e-9);
        // Brute force: 1,000 configurations between the steps, each farther than the margin.
        const Path path = Path::make(kr6(), m);
        for (int i = 0; i < 1000; ++i) {
          const double s = (i + 0.5) / 1000;
          ASSERT_GT(checker.distance(path.at(s)), margin) << checker.reproduction(m, s, "certified but violated");
        }
        ++free_count;
      } else if (c.decided) {
        // Its violation is real.
        EXPECT_LE(checker.distance(Path::make(kr6(), m).at(c.critical_s)), margin);
      }
      ++total;
    }
  }
  // The scenes were chosen so both outcomes occur; otherwise the agreement above proves little.
  EXPECT_GT(free_count, 0);
  EXPECT_LT(free_count, total);
}

TEST(ExactChecker, SolidBoxesSeeABodyInsideThemAndBoxMeshesDoNot) {
  const RobotModel robot = slider();
  Scene s;
  BoxObstacle big;
  big.size = Eigen::Vector3d(1, 1, 1);  // the 0.1 m ball at q = 0 lies wholly inside
  s.boxes.push_back(big);
  ExactChecker solid(robot, s);
  EXPECT_TRUE(solid.collides(vec({0.0})));
  EXPECT_LT(solid.distance(vec({0.0})), 0);
  ExactCheckerOptions paper;
  paper.boxes_as_meshes = true;
  ExactChecker surface(robot, s, paper);
  EXPECT_FALSE(surface.collides(vec({0.0}))) << "a mesh is a surface: the paper's representation misses this";
  EXPECT_TRUE(surface.collides(vec({0.42})));  // the ball crosses the face at x = 0.5
  EXPECT_NEAR(surface.distance(vec({-0.9})), 0.3, 1e-6);  // ball surface at -0.8, face at -0.5
}

TEST(ExactChecker, PointCloudOctreeIsConservativeWithinOneLeaf) {
  const RobotModel robot = slider();
  Scene s;
  s.points.resize(1, 3);
  s.points << 0.6f, 0.0f, 0.0f;
  ExactCheckerOptions o;
  o.scene_geometry = SceneGeometry::PointCloud;
  o.octree_resolution = 0.01;
  ExactChecker checker(robot, s, o);
  for (double q : {-0.4, 0.0, 0.3}) {
    const double exact = 0.6 - q - 0.1;  // ball surface to the point
    const double d = checker.distance(vec({q}));
    EXPECT_LE(d, exact + 1e-9) << "the leaf contains the point, so it is never farther";
    EXPECT_GE(d, exact - 0.01 * std::sqrt(3.0)) << "and never more than one leaf diagonal nearer";
  }
  EXPECT_TRUE(checker.collides(vec({0.55})));  // the ball holds the point
}

TEST(ExactChecker, BadInputThrowsAndSaysWhatWasExpected) {
  const RobotModel robot = slider();
  ExactChecker checker(robot, wallAt(0.9));
  const Motion m = LinearMotion{vec({0.0}), vec({0.5})};
  EXPECT_THROW(checker.check(m, CheckMode::Discrete, -0.001), std::invalid_argument);
  EXPECT_THROW(checker.check(m, CheckMode::Discrete, std::nan("")), std::invalid_argument);
  EXPECT_THROW(checker.check(LinearMotion{vec({0.0, 1.0}), vec({0.5, 1.0})}, CheckMode::Discrete, 0.0),
               std::invalid_argument);
  EXPECT_THROW(checker.distance(vec({2.0})), std::invalid_argument);  // outside the limits
  Scene bad = wallAt(0.9);
  bad.boxes[0].size.x() = 0;
  try {
    ExactChecker c(robot, bad);
    FAIL() << "a box with a zero side was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("box 0"), std::string::npos) << e.what();
  }
  ExactCheckerOptions cloud;
  cloud.scene_geometry = SceneGeometry::PointCloud;
  EXPECT_THROW(ExactChecker(robot, wallAt(0.9), cloud), std::invalid_argument);
  EXPECT_THROW(parseCheckMode("exact"), std::invalid_argument);
}

TEST(ExactChecker, ConvexSolidTestAndTheGrippersMeshesAreSolids) {
  // The bin-picking bench relies on the gripper's detailed elements all being convex solids (so
  // FCL sees solids, with penetration depth): the palm mesh must pass the test.
  const auto robot = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  int meshes = 0;
  for (int li = 0; li < static_cast<int>(robot.links().size()); ++li)
    for (const auto& ce : robot.collision(li, CollisionVariant::Detailed))
      if (const auto* m = std::get_if<MeshPtr>(&ce.shape)) {
        EXPECT_TRUE(isConvexSolid(**m, 1e-7)) << ce.name;
        ++meshes;
      }
  EXPECT_EQ(meshes, 1);
  TriangleMesh cube = convexHull({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}}, "cube");
  EXPECT_TRUE(isConvexSolid(cube));
  TriangleMesh dented = cube;
  for (auto& v : dented.vertices)
    if (v.isApprox(Eigen::Vector3d(1, 1, 1))) v = Eigen::Vector3d(0.6, 0.6, 0.6);  // pushes a corner in
  EXPECT_FALSE(isConvexSolid(dented));
  TriangleMesh open = cube;
  open.triangles.pop_back();
  EXPECT_FALSE(isConvexSolid(open));
}

TEST(ExactChecker, FaceToFaceContactWhereFclOnceThrewIsAContact) {
  // A configuration met in the bin-picking bench: the gripper palm (a 12-vertex convex block) lies
  // face to face on a part's boss (a 64-vertex hull), and libccd's EPA threw there ("the origin is
  // outside of the polytope"). The poses are FCL's own printout, to full precision; here the palm
  // sits at a slider's link origin and the boss at the relative pose, which is not bit-identical,
  // so the throw itself may not recur: what must hold is that the checker never lets an exception
  // out, calls the pair a contact, and reports any failure with FCL's message.
  const char* xml = R"(<robot name="palm_slider">
    <link name="base"/>
    <joint name="x" type="prismatic"><parent link="base"/><child link="palm"/>
      <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
    <link name="palm"><collision name="palm"><geometry>
      <mesh filename=")" SWEPT_ASSETS_DIR R"(/robots/kr6r900/meshes/gripper_palm.stl"/></geometry></collision></link>
  </robot>)";
  const RobotModel robot = RobotModel::fromUrdfString(xml, "/tmp", "palm_slider.urdf");
  Eigen::Matrix4d boss_pose, palm_pose;
  boss_pose << -0.92188919606360131276, 0.38745362326503907102, 0, 0.59062979850562646877,
      -0.38745362326503907102, -0.92188919606360131276, 0, 0.044502976157642759603, 0, 0, 1, 0.24749999999999999778,
      0, 0, 0, 1;
  palm_pose << 0.99992988450703901293, 0.011841708902878446755, -2.2619946637111569321e-18, 0.57968472648548852177,
      0.011841708902878491858, -0.99992988450703867986, -2.1906136973487950121e-17, 0.12326638901191074027,
      -4.948564006166519543e-17, 3.2420983359067627939e-17, -1.000000000000000222, 0.30999999999985639043, 0, 0, 0, 1;
  Scene s;
  MeshObstacle boss;
  boss.mesh = std::make_shared<const TriangleMesh>(convexHull(surfaceSamples(Cylinder{0.02, 0.025}, 0.004), "boss"));
  boss.X_WM = Pose(palm_pose.inverse() * boss_pose);
  s.meshes.push_back(boss);
  ExactChecker checker(robot, s);
  for (double dx : {1e-3, 1e-4, 1e-5, 1e-6}) {  // sliding along the touching faces
    ExactResult r;
    ASSERT_NO_THROW(r = checker.check(LinearMotion{vec({-dx}), vec({dx})}, CheckMode::Discrete, 0.005));
    EXPECT_FALSE(r.free);
    if (r.fcl_failures > 0) {
      EXPECT_NE(r.failure.find("X_FS1"), std::string::npos) << r.failure;
    }
    EXPECT_LE(*r.clearance, 1e-6) << "palm face on the boss top: touching";
  }
}

// --- what an octree can hold (issue 13) ---------------------------------------------------------

TEST(ExactCheckerOctree, ItsExtentCheckAgreesWithOctomapItself) {
  // The reference is octomap's own key arithmetic (coordToKeyChecked), which silently drops what
  // it cannot address: at smallestOctreeLeaf every point must be addressable, and 1 % finer some
  // point must not be (the bound is tight).
  std::mt19937_64 rng(3);
  for (double reach : {0.05, 0.66, 1.3, 7.0, 9999.0}) {
    std::uniform_real_distribution<float> c(-reach, reach);
    Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> points(200, 3);
    for (Eigen::Index r = 0; r < points.rows(); ++r) points.row(r) << c(rng), c(rng), c(rng);
    points(17, 2) = static_cast<float>(reach);  // one point on the extreme
    const double leaf = smallestOctreeLeaf(points);
    octomap::OcTree fits(leaf), finer(leaf * 0.99);
    octomap::OcTreeKey key;
    int dropped_fits = 0, dropped_finer = 0;
    for (Eigen::Index r = 0; r < points.rows(); ++r) {
      const octomap::point3d p(points(r, 0), points(r, 1), points(r, 2));
      dropped_fits += !fits.coordToKeyChecked(p, key);
      dropped_finer += !finer.coordToKeyChecked(p, key);
    }
    EXPECT_EQ(dropped_fits, 0) << "reach " << reach << " leaf " << leaf;
    EXPECT_EQ(octreeUnaddressablePoint(points, leaf), -1);
    if (leaf * 0.99 >= ExactLimits::kMinOctreeLeaf) {
      EXPECT_GT(dropped_finer, 0) << "reach " << reach << " leaf " << leaf << ": the bound is not tight";
      EXPECT_GE(octreeUnaddressablePoint(points, leaf * 0.99), 0);
    }
  }
}

TEST(ExactCheckerOctree, RefusesALeafThatWouldDropPointsAndNeverBuildsAnEmptyTree) {
  const RobotModel robot = slider();
  ExactCheckerOptions o;
  o.scene_geometry = SceneGeometry::PointCloud;
  Scene one;  // the issue's crash: one point, 1e-5 m leaves (+-0.33 m), and FCL on the empty tree
  one.points.resize(1, 3);
  one.points << 0.5f, 0.0f, 0.0f;
  o.octree_resolution = 1e-5;
  try {
    ExactChecker c(robot, one, o);
    FAIL() << "a leaf that cannot hold the point was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("octree_resolution"), std::string::npos) << what;
    EXPECT_NE(what.find("point 0 at (0.5, 0, 0)"), std::string::npos) << what;
    EXPECT_NE(what.find("expected a leaf >= 1.53e-05 m"), std::string::npos) << what;
  }
  o.octree_resolution = 1.53e-5;  // what the message proposes: the point is held and collides
  ExactChecker fits(robot, one, o);
  EXPECT_TRUE(fits.collides(vec({0.45})));
  EXPECT_FALSE(fits.check(LinearMotion{vec({0.0}), vec({0.5})}, CheckMode::Discrete, 0.0).free);
  for (double leaf : {0.0, -1.0, 1e-7, 4.9e-324, 2.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    o.octree_resolution = leaf;
    EXPECT_THROW(ExactChecker(robot, one, o), std::invalid_argument) << leaf;
  }
  Scene far = one;
  far.points(0, 1) = 2e4f;  // beyond ExactLimits::kMaxCoordinate
  o.octree_resolution = 1.0;
  EXPECT_THROW(ExactChecker(robot, far, o), std::invalid_argument);
}

TEST(ExactCheckerOctree, NoSweepThroughAFineLeafCloudIsFree) {
  // Points along the slider's whole path at a 20-micron leaf (extent +-0.655 m): every motion
  // that reaches them collides, in every mode.
  const RobotModel robot = slider();
  Scene s;
  s.points.resize(50, 3);
  for (int i = 0; i < 50; ++i) s.points.row(i) << 0.2f + 0.008f * i, 0.0f, 0.0f;
  ExactCheckerOptions o;
  o.scene_geometry = SceneGeometry::PointCloud;
  o.octree_resolution = 2e-5;
  ExactChecker checker(robot, s, o);
  for (CheckMode mode : {CheckMode::Discrete, CheckMode::Decision, CheckMode::Certified})
    EXPECT_FALSE(checker.check(LinearMotion{vec({-0.5}), vec({0.5})}, mode, 0.0).free) << toString(mode);
  EXPECT_TRUE(checker.check(LinearMotion{vec({-0.9}), vec({-0.5})}, CheckMode::Discrete, 0.0).free);
  // What the service's cache charges: octomap's own count, larger for the finer tree.
  o.octree_resolution = 0.01;
  ExactChecker coarse(robot, s, o);
  EXPECT_GT(coarse.octreeBytes(), 0u);
  EXPECT_GT(checker.octreeBytes(), coarse.octreeBytes());
  EXPECT_EQ(ExactChecker(robot, wallAt(0.9)).octreeBytes(), 0u);
}

TEST(ExactCheckerLimits, BoxesAndMeshesOutOfRangeAreRefusedNamingTheElement) {
  const RobotModel robot = slider();
  const auto refuses = [&](const Scene& s, const std::string& part) {
    try {
      ExactChecker c(robot, s);
      ADD_FAILURE() << "accepted, expected an error naming " << part;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  Scene s = wallAt(0.9);
  s.boxes[0].size.y() = 1e-7;
  refuses(s, "box 0 side 1");
  s = wallAt(0.9);
  s.boxes[0].size.z() = 1e5;
  refuses(s, "box 0 side 2");
  s = wallAt(9999.95);
  refuses(s, "box 0 corner");
  s = wallAt(0.9);
  s.boxes[0].X_WB.linear() *= 2.0;  // a scaled rotation is other geometry to FCL
  refuses(s, "proper rotation");
  Scene m;
  MeshObstacle mesh;
  auto cube = std::make_shared<TriangleMesh>(boxMesh(Eigen::Vector3d(0.1, 0.1, 0.1)));
  cube->vertices[3].x() = 3e4;
  mesh.mesh = cube;
  m.meshes.push_back(mesh);
  refuses(m, "mesh 0 vertex 3");
}
