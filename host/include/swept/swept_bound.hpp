#pragma once
// SweptBound: for one motion, a per-point certified lower bound LB(x) of the distance from x to the
// volume the robot's collision geometry sweeps, cheap enough to run in front of the network and to
// skip (cull) the points that cannot matter. Conventions: swept/conventions.hpp.
//
// The guarantee. For every point x with LB(x) > 0, x lies outside the swept volume and
// LB(x) <= d(x), the exact (continuous-time) distance to it. LB(x) <= 0 says nothing: x may be
// inside. (Culling compares LB with a cap > 0, so only the first case is used.) Float rounding is
// absorbed by growing every radius by kRoundingSlack.
//
// How. The path is cut into sub-steps such that no sphere centre of the SphereModel moves more than
// `max_step` within one (the lever-arm bound SweptSdf proves: over a stretch where joint j varies
// by |dq_j| in total, a point moves at most sum_j |dq_j| R_j, R_j its distance from joint j's axis;
// here R_j is measured at the sub-step's first pose and grown by the pose-free bound of the
// sub-step, since the arm cannot change by more than the point moves relative to that axis). A
// centre c(s) whose path between sub-step ends a and b is no longer than delta stays in the
// spheroid |y - c_a| + |y - c_b| <= delta, hence within sqrt(delta^2 - |c_b - c_a|^2) / 2 of the
// segment c_a c_b: the sphere's sweep over the sub-step lies in the capsule (c_a, c_b,
// r + that allowance). LB(x) is the distance to the union of those capsules over all spheres and
// sub-steps. Three coarser levels prune the search: per link and chunk of sub-steps a sphere, per
// link and sub-step a capsule around the link's spheres, per group of kGroup nearby spheres of a
// link and sub-step a capsule around the group (the group's mean centre moves within the link's
// bound too: it lies in the ball the bound covers).
//
// Near a cloud only. A point cloud's CloudIndex (its points in the occupied cells of a grid, each
// cell a ball around its points) lets prepare() refine only the link sub-steps that some cell can
// reach within `reach`: an unrefined link capsule is flagged (its 8th float is 1) and stands for
// its spheres itself, which is still a lower bound (it holds them), so LB stays certified for
// every point; for the cloud's own points queried at most at `reach` the value is the fully
// refined one (the query only descends into capsules nearer than its cap, and those are refined).
// The same index settles whole cells in culling: a cell whose centre is beyond cap + its radius
// holds only points beyond cap (the distance to a set is 1-Lipschitz).
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "swept/evaluator.hpp"
#include "swept/motion.hpp"
#include "swept/network.hpp"
#include "swept/sphere_model.hpp"

namespace swept {

/// A point cloud's points grouped by the occupied cells of a uniform grid, each cell a ball (centre,
/// radius) holding its points. Built once per cloud (a scene) and shared by every motion's bound and
/// every culling call on that cloud.
class CloudIndex {
 public:
  /// Default cell edge (m): balls of at most 87 mm radius.
  static constexpr double kDefaultCell = 0.1;
  /// Throws std::invalid_argument for an empty cloud, a non-finite point or a cell that is not a
  /// finite value > 0. A cloud so spread out that the grid would exceed 2^22 cells gets a coarser
  /// cell (cell() says which).
  static CloudIndex build(const PointCloud& cloud, double cell = kDefaultCell);
  /// Whether this index was built from exactly these points (count and every value, bit for bit).
  bool describes(const PointCloud& cloud) const;
  int cells() const { return static_cast<int>(balls_.size() / 4); }
  int64_t points() const { return static_cast<int64_t>(cell_of_.size()); }
  double cell() const { return cell_; }
  /// Cell c's ball: x, y, z, radius (every point of the cell lies within it, float rounding included).
  const float* ball(int c) const { return &balls_[4 * static_cast<size_t>(c)]; }
  /// The cell of point i.
  int cellOf(int64_t i) const { return cell_of_[static_cast<size_t>(i)]; }
  /// The points of cell c: order()[cellBegin(c)] .. order()[cellBegin(c + 1) - 1], ascending.
  int32_t cellBegin(int c) const { return begin_[static_cast<size_t>(c)]; }
  const std::vector<int32_t>& order() const { return order_; }
  /// Point i as the index holds it (a copy of the cloud's row, x y z).
  const float* point(int32_t i) const { return &points_[3 * static_cast<size_t>(i)]; }

 private:
  static uint64_t fingerprint(const PointCloud& cloud);
  std::vector<float> balls_, points_;
  std::vector<int32_t> cell_of_, order_, begin_;
  uint64_t fingerprint_ = 0;
  double cell_ = kDefaultCell;
};

struct SweptBoundOptions {
  /// Largest motion (m) of any sphere centre within one sub-step, by the pose-free lever-arm bound.
  /// Smaller: more sub-steps, tighter bound. > 0.
  double max_step = 0.1;
  /// Sub-steps per node of the coarsest pruning level. >= 1.
  int chunk = 8;
};

/// One motion made ready for bound queries: plain float arrays in the layout the Vulkan shader
/// reads too. A capsule is 8 floats: a.xyz, radius, b.xyz, 0.
///
/// Refinement on demand (SweptBound::Refinement::OnDemand): `deferred` then holds what refining a
/// link sub-step needs, and SweptBound::refineCells refines, in place, those that the points of the
/// cells it is given reach, before an evaluator queries those points; the queries of those points
/// then give the eagerly prepared values bit for bit (see prepare). Until then an unrefined link
/// capsule stands for its spheres, so every query is a lower bound all the same. The arrays that
/// refinement writes are mutable for it: a motion is refined by the one thread that evaluates it.
struct SweptBoundMotion {
  int links = 0, substeps = 0, chunks = 0, chunk = 8;
  std::vector<float> nodes;                    ///< links x chunks spheres: x, y, z, radius
  mutable std::vector<float> link_capsules;    ///< links x substeps capsules
  /// The refined link sub-steps' group and sphere capsules, one block per link sub-step in the
  /// order they were refined: link sub-step n = l * substeps + k has groups(l) group capsules from
  /// capsule group_block[n] on and kGroup x groups(l) sphere capsules from sphere_block[n] on, -1
  /// while unrefined. (Only what was refined is stored: a full array of a long motion is hundreds
  /// of kilobytes, most of which a cloud never reaches. VkEngine lays them out per link for the
  /// device.)
  mutable std::vector<float> group_capsules, sphere_capsules;
  mutable std::vector<int> group_block, sphere_block;
  std::vector<int> group_count;        ///< per link: its groups (spheres(l) = kGroup x groups(l))
  /// Link l's group and sphere capsules at sub-step k, or nullptr while unrefined.
  const float* groupCapsules(int l, int k) const {
    const int b = group_block[static_cast<size_t>(l) * substeps + k];
    return b < 0 ? nullptr : group_capsules.data() + static_cast<size_t>(b) * 8;
  }
  const float* sphereCapsules(int l, int k) const {
    const int b = sphere_block[static_cast<size_t>(l) * substeps + k];
    return b < 0 ? nullptr : sphere_capsules.data() + static_cast<size_t>(b) * 8;
  }
  /// Link sub-steps whose group and sphere capsules were computed (links x substeps when prepared
  /// without a cloud); the others' link capsules carry the flag (8th float 1) and stand for them.
  mutable int refined = 0;
  /// What refining on demand needs (absent once prepared eagerly or completed).
  struct Deferred {
    const class SweptBound* owner = nullptr;  ///< prepared it; must outlive the refinement
    float reach = 0;                          ///< refine what a cloud point lies within this of
    std::vector<Pose> pose;                   ///< (substeps + 1) x links link frames
    std::vector<double> delta;                ///< substeps x links: the motion bound per link sub-step
    std::vector<char> done;                   ///< links x substeps: refined
  };
  mutable std::optional<Deferred> deferred;
  /// No bound (a motion that could not be made into a path): LB is -infinity, nothing is culled.
  bool empty() const { return links == 0; }
  /// Floats of all arrays together, as held here (the device gets every link sub-step's blocks).
  size_t floats() const { return nodes.size() + link_capsules.size() + group_capsules.size() + sphere_capsules.size(); }
};

class SweptBound {
 public:
  /// Radius growth (m) covering float rounding of the capsule arrays and of the query.
  static constexpr float kRoundingSlack = 1e-5f;
  /// Spheres per group (a link's last group repeats its last sphere to fill up).
  static constexpr int kGroup = 8;

  /// `spheres` must come from `model` (same URDF hash). Throws std::invalid_argument otherwise and
  /// for options out of range. `model` must outlive this object.
  SweptBound(const RobotModel& model, SphereModel spheres, const SweptBoundOptions& options = {});
  /// The bound a network with a bound input takes (Network::bound_input: its sphere cell, sub-step
  /// and chunk; the detailed collision geometry). `model` must outlive it.
  static SweptBound forNetwork(const RobotModel& model, const BoundInput& input);
  /// Whether this bound is the one `input` names (so a caller may share it between culling and a
  /// network's input).
  bool matches(const BoundInput& input) const;

  const SphereModel& spheres() const { return spheres_; }
  const SweptBoundOptions& options() const { return options_; }
  const RobotModel& model() const { return *model_; }

  /// When prepare() refines the link sub-steps near a cloud: at once, or as the caller asks.
  enum class Refinement { Eager, OnDemand };
  /// Throws std::invalid_argument when the path's dof differs from the robot's. With `near`, only
  /// the link sub-steps that some cell of it reaches within `reach` (m) are refined (see the top of
  /// this file): then every query of one of near's points with a cap <= `reach` gives the value of
  /// the full preparation, and any other query a lower bound that may be looser. An infinite
  /// `reach` refines everything.
  ///
  /// With Refinement::OnDemand (and `near` and a finite `reach`) nothing is refined yet: the caller
  /// refines each cell's reach with refineCells before it queries that cell's points (what
  /// CpuEvaluator's settling calls do, which visit a few cells of a motion in collision), or all at
  /// once with complete(). A motion so prepared must not outlive this SweptBound (nor see it moved)
  /// until completed.
  SweptBoundMotion prepare(const Path& path, const CloudIndex* near = nullptr,
                           float reach = std::numeric_limits<float>::infinity(),
                           Refinement refinement = Refinement::Eager) const;
  /// Refines the link sub-steps of a motion prepared on demand that some point of cells
  /// [cell_begin, cell_end) of `near` (the index it was prepared with) lies within its reach of.
  /// Nothing for a motion prepared eagerly.
  static void refineCells(const SweptBoundMotion& motion, const CloudIndex& near, int cell_begin, int cell_end);
  /// Refines the rest of a motion prepared on demand, as prepare() would have eagerly: near `near`
  /// (the index it was prepared with), or without it every link sub-step (more than eagerly, which
  /// changes no query of a cloud point at a cap <= reach). Then the motion is as if prepared eagerly.
  static void complete(const SweptBoundMotion& motion, const CloudIndex* near);

  /// One bound per network row of `motions` (one per segment of a composite, as networkRows in
  /// gcc_nn.hpp lays them out); a row whose path is infeasible gets an empty bound. Throws
  /// std::invalid_argument for a motion of the wrong dof.
  std::vector<SweptBoundMotion> prepareRows(const std::vector<Motion>& motions, const PathOptions& options = {},
                                            const CloudIndex* near = nullptr,
                                            float reach = std::numeric_limits<float>::infinity(),
                                            Refinement refinement = Refinement::Eager) const;

  /// min(LB(x), cap): the exact bound where it is below cap, else cap (the search prunes at cap).
  static float lowerBound(const SweptBoundMotion& motion, const float* p_WQ, float cap);
  /// True when LB(x) >= cap: the point can be culled at that cap. Stops at the first evidence.
  static bool beyond(const SweptBoundMotion& motion, const float* p_WQ, float cap);
  /// The culling test of the points of cells [cell_begin, cell_end) of `index` (built from
  /// `cloud`; not checked here): appends to `kept` the points (ascending within a cell) with LB < cap,
  /// and with `values` each one's lowerBound(p, query_cap) (query_cap >= cap). The same answers as
  /// beyond() and lowerBound() point by point, bit for bit, but a cell's ball settles which nodes
  /// its points can reach once for all of them. A motion without a bound keeps every point (value
  /// -infinity).
  static void cullCells(const SweptBoundMotion& motion, const PointCloud& cloud, const CloudIndex& index, int cell_begin,
                        int cell_end, float cap, std::vector<int32_t>& kept, std::vector<float>* values = nullptr,
                        float query_cap = 0);
  /// The cells of `index` that hold a point with LB < cap possibly, nearest first: (a lower bound
  /// of LB over the cell's ball, cell), ascending (ties by cell). A cell left out holds only points
  /// with LB >= cap. A motion without a bound gives every cell at -infinity. For a caller that
  /// wants a point near the swept volume early (EvaluateOptions::settle_below).
  static void cellsByDistance(const SweptBoundMotion& motion, const CloudIndex& index, float cap,
                              std::vector<std::pair<float, int>>& out);
  /// min(cap, min over the points of `cloud` of LB): the bound-only prediction. With `index` (of
  /// `cloud`: checked, std::invalid_argument otherwise) whole cells are skipped that cannot beat
  /// the running minimum.
  static float minOverCloud(const SweptBoundMotion& motion, const PointCloud& cloud, float cap,
                            const CloudIndex* index = nullptr);
  /// The culling fields of `options` checked against a batch of `motions` rows (see
  /// EvaluateOptions); `who` names the caller in the message. Returns whether culling is on. With
  /// `bound_input` (the network takes the bound as an input) the bounds are required and a cap of
  /// +infinity means "bounds as input only, no culling".
  static bool checkCulling(const EvaluateOptions& options, int64_t motions, const std::string& who,
                           bool bound_input = false);

 private:
  const RobotModel* model_;
  SphereModel spheres_;
  SweptBoundOptions options_;
  struct LinkInfo {
    int link = -1;
    Eigen::Vector3d centre_L = Eigen::Vector3d::Zero();  // of the ball B holding the sphere centres
    double rho = 0;                                       // B's radius
    double outer = 0;                                     // max |c_i - centre| + r_i
    std::vector<Eigen::Vector4d> spheres;                 // grouped order, padded to kGroup
    std::vector<Eigen::Vector3d> group_centre_L;          // mean of the group's centres
    std::vector<double> group_outer;                      // max |c_i - group centre| + r_i
    // The same spheres and groups as float columns (x, y, z, radius), for prepare()'s second pass.
    std::vector<float> soa_spheres[4], soa_groups[4];
    double sphere_reach = 0, group_reach = 0;  // max |c_i| and max |group centre| in the link frame
    std::vector<std::pair<int, double>> levers;           // (q index, pose-free lever arm, 1 for prismatic)
    struct Axis {
      int q_index, frame;
      Eigen::Vector3d axis;
      bool prismatic;
    };
    std::vector<Axis> axes;
  };
  std::vector<LinkInfo> links_;
  static void markNear(const SweptBoundMotion& m, const SweptBoundMotion::Deferred& d, const CloudIndex& near,
                       int cell_begin, int cell_end, std::vector<int>& marked);
  void refineMarked(const SweptBoundMotion& m, SweptBoundMotion::Deferred& d, const std::vector<int>& marked) const;
};

}  // namespace swept
