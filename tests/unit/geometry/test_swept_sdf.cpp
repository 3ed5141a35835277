// SweptSdf against an independent brute force: the path sampled at 20,000 steps, every element of
// every link posed by forward kinematics and measured with the single-shape distance. The
// reference is itself off by at most half the largest per-step displacement (measured here from
// consecutive poses, not from SweptSdf's lever bound), so the checks are
//   ref - step_error <= d <= ref + tolerance   and the sign of d is the sign of ref.
// Motions: random KR6 linear motions (fixed seeds) plus a short spline; points: uniform in the
// sweep's bounds and, like the dataset, near the surface of the posed links (3 mm Gaussian).
// Every point is queried cold and with warm starts (Sweep::WarmStart), poor and good ones.
#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "swept/kinematics.hpp"
#include "swept/shape_sdf.hpp"
#include "swept/swept_sdf.hpp"

namespace {

using Eigen::Vector3d;

const swept::RobotModel& kr6() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

Eigen::VectorXd randomQ(const swept::RobotModel& m, std::mt19937_64& rng) {
  Eigen::VectorXd q(m.dof());
  for (int i = 0; i < m.dof(); ++i) {
    q[i] = std::uniform_real_distribution<double>(m.samplingLower()[i], m.samplingUpper()[i])(rng);
  }
  return q;
}

struct Posed {
  swept::ShapeSdf shape;
  std::vector<swept::Pose> X_GW;  // per step
  Vector3d center_G;
  double radius;
};

class BruteForce {
 public:
  BruteForce(const swept::RobotModel& model, const swept::Path& path, int steps) {
    swept::FkWorkspace ws(model);
    for (int li = 0; li < static_cast<int>(model.links().size()); ++li) {
      for (const auto& ce : model.collision(li, swept::CollisionVariant::Detailed)) {
        swept::ShapeSdf s(ce.shape);
        elements_.push_back({s, {}, s.boundCenter(), s.boundRadius()});
        link_.push_back(li);
        X_LG_.push_back(ce.X_LG);
      }
    }
    for (auto& e : elements_) e.X_GW.reserve(steps + 1);
    for (int i = 0; i <= steps; ++i) {
      swept::forwardKinematics(model, ws, path.at(static_cast<double>(i) / steps));
      for (size_t e = 0; e < elements_.size(); ++e) {
        elements_[e].X_GW.push_back((ws.X_WL[link_[e]] * X_LG_[e]).inverse());
      }
    }
    // Largest displacement of any point of any element between consecutive steps: centre motion
    // plus rotation angle times the bounding radius.
    for (const auto& e : elements_) {
      for (int i = 0; i < steps; ++i) {
        const swept::Pose A = e.X_GW[i].inverse(), B = e.X_GW[i + 1].inverse();
        const double dc = (B * e.center_G - A * e.center_G).norm();
        const double angle = Eigen::AngleAxisd(B.linear() * A.linear().transpose()).angle();
        step_motion_ = std::max(step_motion_, dc + angle * e.radius);
      }
    }
  }
  double operator()(const Vector3d& p) const {
    double best = 1e300;
    for (const auto& e : elements_) {
      for (const auto& X : e.X_GW) best = std::min(best, e.shape.signedDistance(X * p));
    }
    return best;
  }
  // The reference's own error bound (half the largest step).
  double error() const { return 0.5 * step_motion_; }
  std::vector<Posed> elements_;

 private:
  std::vector<int> link_;
  std::vector<swept::Pose> X_LG_;
  double step_motion_ = 0;
};

std::vector<Vector3d> testPoints(const BruteForce& brute, const Eigen::AlignedBox3d& box, std::mt19937_64& rng, int n) {
  std::vector<Vector3d> points;
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 0.003);
  for (int i = 0; i < n; ++i) {
    if (i % 3 == 0) {
      points.push_back(box.min() + box.sizes().cwiseProduct(Vector3d(u(rng), u(rng), u(rng))));
      continue;
    }
    // Near the surface of one element at one step: a surface sample moved by a Gaussian.
    const auto& e = brute.elements_[rng() % brute.elements_.size()];
    const auto& X = e.X_GW[rng() % e.X_GW.size()];
    Vector3d dir(g(rng), g(rng), g(rng));
    dir.normalize();
    // Walk from the centre outward to the shape's surface (bisection on the sign).
    double lo = 0, hi = 2 * e.radius + 0.01;
    for (int it = 0; it < 50; ++it) {
      const double mid = 0.5 * (lo + hi);
      (e.shape.signedDistance(e.center_G + mid * dir) < 0 ? lo : hi) = mid;
    }
    const Vector3d p_G = e.center_G + lo * dir + Vector3d(g(rng), g(rng), g(rng));
    points.push_back(X.inverse() * p_G);
  }
  return points;
}

struct Stats {
  int points = 0, inside = 0;
  double worst_over = 0;
};

const swept::RobotModel& kr6Mesh() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/kr6r900_mesh.urdf");
  return m;
}

void compare(const swept::Path& path, uint64_t seed, int n_points, Stats& stats,
             const swept::RobotModel& model = kr6(), int steps = 20000) {
  const swept::SweptSdf sdf(model);
  const auto sweep = sdf.prepare(path);
  const BruteForce brute(model, path, steps);
  std::mt19937_64 rng(seed);
  std::vector<Vector3d> points = testPoints(brute, sweep.bounds(), rng, n_points);
  std::vector<double> refs;
  for (const Vector3d& p : points) refs.push_back(brute(p));
  // Each point three ways: a cold query; warm-started from the previous point in the drawn order
  // (mostly far apart: poor starts); and warm in the order of 2 cm cells, as swept-gen labels
  // (good starts). The first warm start is the last sample of the first link, any point's.
  std::vector<size_t> sorted(points.size());
  for (size_t i = 0; i < sorted.size(); ++i) sorted[i] = i;
  auto cell = [&](size_t i) { return (points[i] / 0.02).array().floor().eval(); };
  std::sort(sorted.begin(), sorted.end(), [&](size_t a, size_t b) {
    const auto ca = cell(a), cb = cell(b);
    return std::lexicographical_compare(ca.data(), ca.data() + 3, cb.data(), cb.data() + 3);
  });
  swept::SweptSdf::Sweep::WarmStart drawn{0, sweep.substeps()}, near;
  std::vector<std::pair<size_t, int>> queries;  // (point, 0 cold / 1 warm drawn / 2 warm sorted)
  for (size_t i = 0; i < points.size(); ++i) queries.emplace_back(i, 0);
  for (size_t i = 0; i < points.size(); ++i) queries.emplace_back(i, 1);
  for (const size_t i : sorted) queries.emplace_back(i, 2);
  for (const auto& [i, how] : queries) {
    const Vector3d& p = points[i];
    const double d = how == 0 ? sweep.distance(p) : sweep.distance(p, how == 1 ? drawn : near);
    const double ref = refs[i];
    SCOPED_TRACE(how == 0 ? "cold" : how == 1 ? "warm, drawn order" : "warm, sorted order");
    ++stats.points;
    stats.inside += ref < 0;
    // 1e-6: the float rounding of SweptSdf's pose table.
    EXPECT_LE(d, ref + sdf.tolerance() + 1e-6) << "p = " << p.transpose().format(Eigen::FullPrecision);
    EXPECT_GE(d, ref - brute.error() - 1e-6) << "p = " << p.transpose().format(Eigen::FullPrecision);
    stats.worst_over = std::max(stats.worst_over, d - ref);
    // A positive value means SweptSdf proved the point outside, so the reference (which is never
    // below the true minimum) must agree; a clearly negative reference must give a negative value.
    if (d > 0) {
      EXPECT_GT(ref, 0) << "SweptSdf " << d << ", reference " << ref << " (error " << brute.error() << ") at p = " << p.transpose().format(Eigen::FullPrecision);
    }
    if (ref < -1e-8) {
      EXPECT_LT(d, 0) << "SweptSdf " << d << ", reference " << ref << " (error " << brute.error() << ") at p = " << p.transpose().format(Eigen::FullPrecision);
    }
    if (std::abs(ref) > brute.error()) {
      EXPECT_EQ(d < 0, ref < 0);
    }
    // The points the sweep says are outside lie within its bounds' reach.
    if (!sweep.bounds().contains(p)) {
      EXPECT_GT(d, 0);
    }
    if (how != 0) continue;
    // The decision the surface's octree asks (is the point farther than r from the surface?):
    // +1 only where f > r - tolerance (a span of one sub-step left unmeasured dips at most that
    // far), -1 only where a value below -r was found, and +1 wherever f is clearly above r, since
    // the search then finds nothing at or below r.
    for (const double r : {0.001, 0.01, 0.05}) {
      const int side = sweep.classify(p, r);
      SCOPED_TRACE("classify, radius " + std::to_string(r));
      const auto at = p.transpose().format(Eigen::FullPrecision);
      if (side == 1) {
        EXPECT_GT(ref, r - sdf.tolerance() - 1e-6) << "p = " << at;
      }
      if (side == -1) {
        EXPECT_LT(ref, -r + brute.error() + 1e-6) << "p = " << at;
      }
      if (ref - brute.error() > r + 1e-6) {
        EXPECT_EQ(side, 1) << "p = " << at;
      }
    }
  }
}

}  // namespace

TEST(SweptSdf, LinearMotionsAgainstBruteForce) {
  std::mt19937_64 rng(2024);
  Stats stats;
  for (int m = 0; m < 3; ++m) {
    const swept::LinearMotion motion{randomQ(kr6(), rng), randomQ(kr6(), rng)};
    compare(swept::Path::make(kr6(), motion), 100 + m, 120, stats);
  }
  std::printf("linear: %d points (%d inside), largest d - ref %.3g m\n", stats.points, stats.inside, stats.worst_over);
  EXPECT_GT(stats.inside, 3 * 30);  // the sign was tested on both sides (each point 3 ways)
}

TEST(SweptSdf, SplineMotionAgainstBruteForce) {
  Eigen::VectorXd q0(6), q1(6);
  // The spline of tests/unit/motion: known feasible, away from singularities.
  q0 << 0.0, -1.2, 1.6, 0.0, 0.9, 0.0;
  q1 << 0.4, -1.0, 1.3, 0.2, 0.8, 0.3;
  Stats stats;
  compare(swept::Path::make(kr6(), swept::SplineMotion{q0, q1}), 7, 150, stats);
  EXPECT_GT(stats.inside, 3 * 20);
}

TEST(SweptSdf, MeshRobotAgainstBruteForce) {
  // kr6r900_mesh: every element a MeshSdf, so the grid and hull bounds decide most of the culling.
  // Short motions, so that 1,500 brute-force steps (each through every mesh) keep the reference
  // error small; points as above. Of the first 11 motions of this seed, motions 7 and 10 are the
  // ones where a mesh's tight inside bound (minus its seed triangle's distance) once stood for
  // samples inside the robot, and points 0.3 mm deep came out "outside": kept as the regression.
  std::mt19937_64 rng(31);
  Stats stats;
  for (int m = 0; m <= 10; ++m) {
    const Eigen::VectorXd q0 = randomQ(kr6Mesh(), rng);
    Eigen::VectorXd q1 = q0;
    for (int i = 0; i < q1.size(); ++i) q1[i] += 0.25 * std::uniform_real_distribution<double>(-1, 1)(rng);
    if (m != 0 && m != 7 && m != 10) continue;
    SCOPED_TRACE("motion " + std::to_string(m));
    compare(swept::Path::make(kr6Mesh(), swept::LinearMotion{q0, q1}), 8 + m, 200, stats, kr6Mesh(), 1500);
  }
  std::printf("mesh robot: %d points (%d inside), largest d - ref %.3g m\n", stats.points, stats.inside,
              stats.worst_over);
  EXPECT_GT(stats.inside, 3 * 45);
}

TEST(SweptSdf, LinksThatDoNotMoveAgainstBruteForce) {
  // Only the wrist moves: the base and the first three links stand still over the whole motion,
  // so each is measured at one sample instead of searched along the path, while the wrist's links
  // are searched as before. The KR6, then the mesh robot (a shorter motion, for its brute force).
  std::mt19937_64 rng(12);
  Stats stats;
  for (int m = 0; m < 2; ++m) {
    const Eigen::VectorXd q0 = randomQ(kr6(), rng);
    Eigen::VectorXd q1 = randomQ(kr6(), rng);
    q1.head<3>() = q0.head<3>();
    compare(swept::Path::make(kr6(), swept::LinearMotion{q0, q1}), 70 + m, 120, stats);
  }
  const Eigen::VectorXd q0 = randomQ(kr6Mesh(), rng);
  Eigen::VectorXd q1 = q0;
  for (int i = 3; i < q1.size(); ++i) {
    q1[i] = std::clamp(q1[i] + 0.3 * std::uniform_real_distribution<double>(-1, 1)(rng), kr6Mesh().samplingLower()[i],
                       kr6Mesh().samplingUpper()[i]);
  }
  compare(swept::Path::make(kr6Mesh(), swept::LinearMotion{q0, q1}), 72, 200, stats, kr6Mesh(), 1500);
  std::printf("still links: %d points (%d inside), largest d - ref %.3g m\n", stats.points, stats.inside,
              stats.worst_over);
  EXPECT_GT(stats.inside, 3 * 40);
}

TEST(SweptSdf, MeshesTurnedAnyWayAgainstBruteForce) {
  // A mesh turned in its link by quarter turns only is kept in the link's frame (no transform per
  // sample); one turned any other way keeps its own. An arm with both kinds (kr6r900_mesh's
  // meshes: rpy 0, multiples of pi/2, and arbitrary angles), against the brute force, which poses
  // every mesh in its own frame.
  static const auto model = [] {
    const std::string xml = R"(<?xml version="1.0"?>
<robot name="turned_meshes">
  <link name="base"><collision><origin xyz="0 0 0.04"/><geometry><mesh filename="meshes/base_plate.stl"/></geometry></collision></link>
  <link name="arm">
    <collision><origin xyz="0.2275 0 0" rpy="0.3 0.2 0.1"/><geometry><mesh filename="meshes/upper_arm.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="1.5707963268 0 3.1415926536"/><geometry><mesh filename="meshes/a2_hub.stl"/></geometry></collision>
  </link>
  <link name="tip"><collision><origin xyz="0.12 0 0" rpy="0.5 1.5707963268 0.9"/><geometry><mesh filename="meshes/forearm.stl"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="tip"/><origin xyz="0.455 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>)";
    return swept::RobotModel::fromUrdfString(xml, SWEPT_ASSETS_DIR "/robots/kr6r900_mesh", "turned_meshes.urdf");
  }();
  std::mt19937_64 rng(5);
  Stats stats;
  for (int m = 0; m < 3; ++m) {
    const Eigen::VectorXd q0 = randomQ(model, rng);
    Eigen::VectorXd q1 = q0;
    for (int i = 0; i < q1.size(); ++i) q1[i] += 0.4 * std::uniform_real_distribution<double>(-1, 1)(rng);
    SCOPED_TRACE("motion " + std::to_string(m));
    compare(swept::Path::make(model, swept::LinearMotion{q0, q1}), 40 + m, 200, stats, model, 1500);
  }
  EXPECT_GT(stats.inside, 3 * 30);
}

// A gantry arm: a prismatic rail, then two revolute joints, boxes and a cylinder: the prismatic
// joint's share of the motion bounds (a lever of 1) is exercised nowhere else.
const swept::RobotModel& gantry() {
  static const auto model = [] {
    const std::string xml = R"(<?xml version="1.0"?>
<robot name="gantry">
  <link name="base"><collision><origin xyz="0 0 0.05"/><geometry><box size="1.2 0.2 0.1"/></geometry></collision></link>
  <link name="carriage"><collision><origin xyz="0 0 0.05"/><geometry><box size="0.16 0.16 0.1"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.08 0.06"/></geometry></collision></link>
  <link name="tip"><collision><origin xyz="0.12 0 0" rpy="0 1.5707963268 0"/><geometry><cylinder radius="0.03" length="0.24"/></geometry></collision></link>
  <joint name="rail" type="prismatic"><parent link="base"/><child link="carriage"/><origin xyz="0 0 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="carriage"/><child link="arm"/><origin xyz="0 0 0.15"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>)";
    return swept::RobotModel::fromUrdfString(xml, ".", "gantry.urdf");
  }();
  return model;
}

TEST(SweptSdf, PrismaticJointAgainstBruteForce) {
  std::mt19937_64 rng(12);
  Stats stats;
  for (int m = 0; m < 3; ++m) {
    const swept::LinearMotion motion{randomQ(gantry(), rng), randomQ(gantry(), rng)};
    SCOPED_TRACE("motion " + std::to_string(m));
    compare(swept::Path::make(gantry(), motion), 60 + m, 150, stats, gantry(), 6000);
  }
  EXPECT_GT(stats.inside, 3 * 30);
}

TEST(SweptSdf, PointTravelBoundHoldsAlongThePath) {
  // The bisection's motion bound for the query point itself (Sweep::pointTravelBound) against
  // the path it bounds: p_L(s) = X_LW(s) p by forward kinematics at 64 points a sub-step, whose
  // polyline is no longer than the path. Motions: KR6 linear and spline, the gantry (prismatic);
  // points: uniform in the sweep's bounds and near the link at the span's start (within 5 cm of
  // its origin, where the bisection refines); spans of every length a leaf holds.
  struct Case {
    const swept::RobotModel* model;
    swept::Path path;
  };
  std::mt19937_64 rng(3);
  std::vector<Case> cases;
  for (int m = 0; m < 2; ++m) {
    cases.push_back({&kr6(), swept::Path::make(kr6(), swept::LinearMotion{randomQ(kr6(), rng), randomQ(kr6(), rng)})});
    cases.push_back({&gantry(), swept::Path::make(gantry(), swept::LinearMotion{randomQ(gantry(), rng), randomQ(gantry(), rng)})});
  }
  {
    Eigen::VectorXd q0(6), q1(6);
    q0 << 0.0, -1.2, 1.6, 0.0, 0.9, 0.0;
    q1 << 0.4, -1.0, 1.3, 0.2, 0.8, 0.3;
    cases.push_back({&kr6(), swept::Path::make(kr6(), swept::SplineMotion{q0, q1})});
  }
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> ratios;
  int spans = 0;
  for (const Case& c : cases) {
    const swept::SweptSdf sdf(*c.model);
    const auto sweep = sdf.prepare(c.path);
    std::vector<int> geometry_links;  // the model link of each geometry link, in WarmStart's order
    for (int li = 0; li < static_cast<int>(c.model->links().size()); ++li) {
      if (!c.model->collision(li, swept::CollisionVariant::Detailed).empty()) geometry_links.push_back(li);
    }
    swept::FkWorkspace ws(*c.model);
    auto linkFrame = [&](int li, double s) {
      swept::forwardKinematics(*c.model, ws, c.path.at(s));
      return ws.X_WL[li].inverse();
    };
    for (int k = 0; k < 60; ++k) {
      const int slot = static_cast<int>(rng() % geometry_links.size());
      const int li = geometry_links[slot];
      const int S = sweep.substeps();
      constexpr int kLeaf = swept::SweptSdf::Sweep::kLeafSteps;
      const int leaf_a = static_cast<int>(rng() % ((S + kLeaf - 1) / kLeaf)) * kLeaf, leaf_b = std::min(leaf_a + kLeaf, S);
      const int length = 1 + static_cast<int>(rng() % (leaf_b - leaf_a));
      const int a = leaf_a + static_cast<int>(rng() % (leaf_b - leaf_a - length + 1)), b = a + length;
      const Vector3d p = k % 2 == 0 ? Vector3d(sweep.bounds().min() + sweep.bounds().sizes().cwiseProduct(Vector3d(u(rng), u(rng), u(rng))))
                                    : Vector3d(linkFrame(li, sweep.sampleS(a)).inverse() * (0.05 * Vector3d(u(rng), u(rng), u(rng))));
      const double bound = sweep.pointTravelBound(slot, a, b, p);
      const int n = 64 * length;
      double travelled = 0;
      Vector3d last = linkFrame(li, sweep.sampleS(a)) * p;
      for (int i = 1; i <= n; ++i) {
        const double s = sweep.sampleS(a) + (sweep.sampleS(b) - sweep.sampleS(a)) * i / n;
        const Vector3d at = linkFrame(li, s) * p;
        travelled += (at - last).norm();
        last = at;
      }
      ASSERT_LE(travelled, bound) << "link " << slot << ", sub-steps " << a << ".." << b << ", p = "
                                  << p.transpose().format(Eigen::FullPrecision);
      if (travelled > 1e-9) ratios.push_back(bound / travelled);
      ++spans;
    }
  }
  // Not loose either: a bound near the path it bounds is what makes it worth measuring. (Measured
  // when written: median 1.70; the slack is the sum over joints of each one's speed where the
  // speeds' vector sum is the path's. Above the 90th percentile the bound is infinite: spans of a
  // leaf in which the joints turn half a radian or more get none.)
  std::sort(ratios.begin(), ratios.end());
  ASSERT_GT(ratios.size(), 200u);
  const double median = ratios[ratios.size() / 2];
  std::printf("point travel bound: %d spans, bound / path length median %.3f, 90th percentile %.3f\n", spans, median,
              ratios[ratios.size() * 9 / 10]);
  EXPECT_LT(median, 2.0);
  const swept::SweptSdf sdf(kr6());
  const auto sweep = sdf.prepare(cases[0].path);
  EXPECT_THROW((void)sweep.pointTravelBound(-1, 0, 1, Vector3d::Zero()), std::invalid_argument);
  EXPECT_THROW((void)sweep.pointTravelBound(0, 5, 5, Vector3d::Zero()), std::invalid_argument);
  EXPECT_THROW((void)sweep.pointTravelBound(0, 0, swept::SweptSdf::Sweep::kLeafSteps + 1, Vector3d::Zero()),
               std::invalid_argument);
  EXPECT_THROW((void)sweep.sampleS(sweep.substeps() + 1), std::invalid_argument);
}

TEST(SweptSdf, FarOffOnlyTheSideIsKept) {
  // Sweep::distance with `beyond`: within it the value obeys the tolerance as always; farther off
  // only the side is kept (outside d >= beyond, inside d < tolerance - beyond), against the brute
  // force. Points as in the tests above, so that both sides and both ranges are met; warm starts
  // in the drawn order, as sweptSurface asks.
  std::mt19937_64 rng(21);
  const swept::LinearMotion motion{randomQ(kr6(), rng), randomQ(kr6(), rng)};
  const auto path = swept::Path::make(kr6(), motion);
  const swept::SweptSdf sdf(kr6());
  const auto sweep = sdf.prepare(path);
  const BruteForce brute(kr6(), path, 4000);
  const double tol = 0.002, beyond = 0.02, err = brute.error() + 1e-6;
  int near = 0, far_out = 0, far_in = 0, band = 0;
  swept::SweptSdf::Sweep::WarmStart warm;
  // The test points, and each moved 0.5-1.5 beyond in two random directions: distances all
  // through the range where the value must still be refined and just past it.
  std::vector<Vector3d> points = testPoints(brute, sweep.bounds(), rng, 200);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0.5 * beyond, 1.5 * beyond);
  for (size_t i = 0, n = points.size(); i < 2 * n; ++i) {
    points.push_back(points[i % n] + u(rng) * Vector3d(g(rng), g(rng), g(rng)).normalized());
  }
  for (const Vector3d& p : points) {
    const double ref = brute(p), d = sweep.distance(p, tol, warm, beyond);
    band += ref > 0.5 * beyond && ref < beyond - err;
    SCOPED_TRACE("p = " + std::to_string(p.x()) + " " + std::to_string(p.y()) + " " + std::to_string(p.z()));
    EXPECT_GE(d, ref - err);  // never below the truth
    if (std::abs(ref) <= beyond - err) {
      EXPECT_LE(d, ref + tol + 1e-6);
      ++near;
    } else if (ref > beyond + err) {
      EXPECT_GE(d, beyond - 1e-6);
      ++far_out;
    } else if (ref < -beyond - err) {
      EXPECT_LT(d, tol - beyond);
      ++far_in;
    }
  }
  EXPECT_GT(near, 100);
  EXPECT_GT(band, 10);
  EXPECT_GT(far_out, 50);
  EXPECT_GT(far_in, 10);
  EXPECT_THROW((void)sweep.distance(Vector3d::Zero(), tol, warm, tol), std::invalid_argument);
  EXPECT_THROW((void)sweep.distance(Vector3d::Zero(), tol, warm, std::nan("")), std::invalid_argument);
}

TEST(SweptSdf, AWarmStartThatDoesNotFitIsIgnored) {
  // Another sweep's start, or none: out of range, so the query runs cold and gives the cold value
  // to the bit; a start that fits only starts the search elsewhere (the brute-force tests above).
  std::mt19937_64 rng(5);
  const swept::SweptSdf sdf(kr6());
  const auto sweep = sdf.prepare(swept::Path::make(kr6(), swept::LinearMotion{randomQ(kr6(), rng), randomQ(kr6(), rng)}));
  const std::vector<swept::SweptSdf::Sweep::WarmStart> misfits = {
      {-1, -1}, {-1, 3}, {0, -1}, {1000, 0}, {0, sweep.substeps() + 1}, {0, 1 << 30}};
  for (int i = 0; i < 20; ++i) {
    const Vector3d p = sweep.bounds().min() + sweep.bounds().sizes().cwiseProduct(Vector3d::Random().cwiseAbs());
    const double cold = sweep.distance(p);
    for (auto warm : misfits) {
      EXPECT_EQ(sweep.distance(p, warm), cold) << "start (" << warm.link << ", " << warm.sample << ")";
      // It is replaced by where this query's minimum was, which fits.
      EXPECT_GE(warm.link, 0);
      EXPECT_GE(warm.sample, 0);
      EXPECT_LE(warm.sample, sweep.substeps());
    }
  }
}

TEST(SweptSdf, StandingStillIsTheRobotItself) {
  // q0 == q1: the sweep is the robot at one configuration, so the value equals the plain minimum
  // over elements (to the float rounding of the pose table: every tabulated pose is the same).
  std::mt19937_64 rng(4);
  const Eigen::VectorXd q = randomQ(kr6(), rng);
  const auto path = swept::Path::make(kr6(), swept::LinearMotion{q, q});
  const swept::SweptSdf sdf(kr6());
  const auto sweep = sdf.prepare(path);
  const BruteForce brute(kr6(), path, 1);
  EXPECT_LE(brute.error(), 1e-15);
  std::uniform_real_distribution<double> u(0, 1);
  const auto box = sweep.bounds();
  for (int i = 0; i < 500; ++i) {
    const Vector3d p = box.min() + box.sizes().cwiseProduct(Vector3d(u(rng), u(rng), u(rng)));
    ASSERT_NEAR(sweep.distance(p), brute(p), 1e-6);  // the pose table is float: ~0.1 um at 1 m
  }
}

TEST(SweptSdf, InsideLabelIsNeverDeeperThanTheTruth) {
  // The stated inside bound: a ball of radius -d around an inside point lies in the swept volume.
  // Checked by brute force on points of the ball's surface (shrunk by the reference's error).
  std::mt19937_64 rng(77);
  const swept::LinearMotion motion{randomQ(kr6(), rng), randomQ(kr6(), rng)};
  const auto path = swept::Path::make(kr6(), motion);
  const swept::SweptSdf sdf(kr6());
  const auto sweep = sdf.prepare(path);
  const BruteForce brute(kr6(), path, 4000);
  std::normal_distribution<double> g(0, 1);
  int checked = 0;
  for (const Vector3d& p : testPoints(brute, sweep.bounds(), rng, 300)) {
    const double d = sweep.distance(p);
    if (d > -0.005) continue;
    const double radius = -d - brute.error() - 1e-6;
    for (int k = 0; k < 20; ++k) {
      const Vector3d dir = Vector3d(g(rng), g(rng), g(rng)).normalized();
      ASSERT_LE(brute(p + radius * dir), 1e-12) << "p = " << p.transpose() << " d = " << d;
    }
    ++checked;
  }
  EXPECT_GT(checked, 10);
}

TEST(SweptSdf, BadInputIsRefused) {
  EXPECT_THROW(swept::SweptSdf(kr6(), swept::CollisionVariant::Detailed, 0.0), std::invalid_argument);
  EXPECT_THROW(swept::SweptSdf(kr6(), swept::CollisionVariant::Detailed, -1.0), std::invalid_argument);
  const swept::SweptSdf::Sweep empty;
  EXPECT_THROW((void)empty.distance(Vector3d::Zero()), std::invalid_argument);
}
