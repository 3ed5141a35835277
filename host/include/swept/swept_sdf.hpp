#pragma once
// SweptSdf: the ground-truth signed distance from a point p_WQ to the volume swept by a robot's
// collision geometry along a Path, for s continuous in [0, 1]. Conventions: swept/conventions.hpp.
//
// What the value is. Let f(x) = min over s in [0,1] and over every collision element e of
// sd_e(x, q(s)), the signed distance to element e posed at q(s).
//  - Outside the swept volume f is the exact distance to it. The value returned, d, satisfies
//    f <= d <= f + tolerance (d is a distance actually attained at some s, and the search stops
//    only when no s left can be more than `tolerance` lower), up to the float rounding of the
//    pose table (below 1 um).
//  - Inside, f = -(the largest depth of x in any single element at any s). The true depth in the
//    swept volume (distance to its boundary) D satisfies D >= -f: the label is never deeper than
//    the truth; it is exact wherever the element holding x deepest reaches the swept boundary
//    nearest to x, which is the common case near the surface (tests/unit/geometry measure the gap).
//    The same tolerance bounds d - f inside.
//  - The sign: wherever |f| > tolerance it follows from the bound. Within tolerance outside, a
//    golden-section search in continuous s (forward kinematics on the spot) around the best
//    sample settles it; tests compare it with a 20,000-step brute force at 100% agreement.
//
// How (the bound). Along one knot interval of the path q moves linearly by dq, so a point of link
// l moves at most delta_l = sum over joints j above l of |dq_j| * R_lj, where R_lj bounds the
// distance of l's geometry from joint j's axis (|dq_j| alone for prismatic joints). Each element's
// signed distance at fixed x is therefore Lipschitz in s with that constant. Per motion, link
// poses are tabulated at sub-steps fine enough that delta per sub-step <= 2 * tolerance (R_lj
// pose-free: the chain's offsets summed); per sub-step the bound is then tightened with R_lj
// measured at the tabulated pose (the link capsule's distance from the axis, plus the sub-step's
// own bound). Per link, a tree of bounding spheres over chunks of 256 sub-steps, with capsule
// leaves, culls what cannot beat the best value so far; inside a chunk a Lipschitz (Piyavskii)
// bisection over the sub-steps refines the minimum until no span can be tolerance lower. A link
// that does not move over the motion (its bound 0 throughout: the base, or a link whose joints all
// stand still) is measured at one sample instead: its value is the same at every s.
#include <memory>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"

namespace swept {

class SweptSdf {
 public:
  /// `tolerance` (m, > 0): the outside error bound. Throws std::invalid_argument for a bad
  /// tolerance, a robot without collision geometry in that variant, or an open mesh element.
  /// Lifetimes: the SweptSdf keeps a pointer to `model`, which must outlive it (and every Sweep
  /// made from it). It keeps no other state: each query makes the scratch it needs.
  explicit SweptSdf(const RobotModel& model, CollisionVariant variant = CollisionVariant::Detailed,
                    double tolerance = 5e-4);
  ~SweptSdf();
  SweptSdf(SweptSdf&&) noexcept;
  SweptSdf& operator=(SweptSdf&&) noexcept;

  const RobotModel& model() const;
  double tolerance() const;

  /// One motion made ready for queries: poses tabulated, bounding spheres built. Queries are const
  /// and thread-safe; the SweptSdf it came from must outlive it.
  class Sweep {
   public:
    Sweep();
    ~Sweep();
    Sweep(Sweep&&) noexcept;
    Sweep& operator=(Sweep&&) noexcept;

    /// Signed distance (m) to the swept volume, within the SweptSdf's tolerance.
    double distance(const Eigen::Vector3d& p_WQ) const;
    /// As above with a coarser tolerance (>= the SweptSdf's; smaller values are raised to it):
    /// faster where only a few millimetres matter (surface extraction, pictures).
    double distance(const Eigen::Vector3d& p_WQ, double tolerance) const;
    /// Where a query found its minimum: a geometry link and a sample of the sweep. Handed from one
    /// query to the next of a nearby point, it starts that query's search from the value there
    /// instead of from infinity, and a search that knows a near-minimal value early prunes most of
    /// what it would otherwise measure (labels in swept-gen's Morton order: about 1.9x faster on the
    /// primitive KR6, 1.2x on kr6r900_mesh). The value returned obeys the same bounds as without
    /// one; within them it may differ, so labels then depend on the order of the queries too.
    /// A start that does not fit this sweep (another sweep's, or none) is ignored; a stale one is
    /// only a poorer start.
    struct WarmStart {
      int link = -1;    ///< index among the robot's links that carry geometry
      int sample = -1;  ///< sub-step index along the path
    };
    /// As distance(), started from `warm` and leaving in it where this query's minimum is.
    double distance(const Eigen::Vector3d& p_WQ, WarmStart& warm) const;
    double distance(const Eigen::Vector3d& p_WQ, double tolerance, WarmStart& warm) const;
    /// As above where |f| <= beyond (f the distance; beyond must exceed the tolerance, else
    /// std::invalid_argument). Farther off the value d only keeps f's side, and the search stops
    /// as soon as that is proved: outside d >= f >= beyond (d still a distance attained at some
    /// s), inside f <= d < tolerance - beyond. What a caller that needs values only near the
    /// surface asks (sweptSurface: a corner that far from it is on no edge that crosses it).
    double distance(const Eigen::Vector3d& p_WQ, double tolerance, WarmStart& warm, double beyond) const;
    /// +1 when the distance is proved > radius, -1 when proved < -radius, else 0. Far cheaper
    /// than distance(): it stops at the first evidence (used to skip empty space).
    int classify(const Eigen::Vector3d& p_WQ, double radius) const;
    /// A box holding the whole swept volume.
    const Eigen::AlignedBox3d& bounds() const;
    /// Number of tabulated sub-steps along the path.
    int substeps() const;
    /// The path parameter s of sub-step `sample` (0 .. substeps()).
    double sampleS(int sample) const;
    /// Sub-steps the search culls as one (a leaf of its per-link trees).
    static constexpr int kLeafSteps = 256;
    /// An upper bound (m) of the length of the path that p_WQ traces in the frame of geometry
    /// link `link` (index as in WarmStart) from sub-step a to b, a < b within one leaf
    /// (a / kLeafSteps == (b - 1) / kLeafSteps): the bound the search's bisection takes
    /// where it is below the link's own motion bound (swept_sdf_impl.hpp, pointMotion). Exposed
    /// for tests of that bound; throws std::invalid_argument for indices out of range.
    double pointTravelBound(int link, int a, int b, const Eigen::Vector3d& p_WQ) const;
    bool empty() const;

   private:
    friend class SweptSdf;
    struct Impl;
    std::unique_ptr<Impl> impl_;
  };

  /// Tabulates `path` into `sweep`, reusing its memory. Throws std::invalid_argument when the
  /// path's dof differs from the robot's.
  void prepare(const Path& path, Sweep& sweep) const;
  Sweep prepare(const Path& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swept
