#pragma once
// CollisionWitness: evidence, cheap to find, that a motion comes within a threshold of a point
// cloud; the upper-bound counterpart of SweptBound. Conventions: swept/conventions.hpp.
//
// The guarantee. Every link holds a few inner spheres: balls that lie inside its collision geometry
// (the detailed variant, the geometry the network learned). At any time s of a motion the robot
// occupies them, so they lie inside the swept volume SV, and for a point p and an inner ball (c, r)
// at any s, d(p, SV) <= |p - c| - r (negative inside, as everywhere). A witness is such a triple
// (point of the cloud, inner sphere, time); its value is an upper bound of |p - c| - r, hence of the
// motion's clearance to the cloud, min over the cloud of d. So min(network, witness) can only move
// a prediction toward the truth, and only down: where the cloud proves the motion comes that close.
// A witness at or below the margin proves the motion comes within the margin of the cloud; GccNn
// then needs no network call for it in its first loop (GccOptions::witness). It never raises a
// prediction (no false negative can come of it), and nothing is ever reported free on a witness: it
// only says collide. Where the cloud samples the exact checker's obstacles, a witnessed motion is one
// the exact checker finds in collision too, but for a collision between its discrete steps (a witness
// may fall at any time of the motion) or a cloud that shows more than the checker's geometry (a
// sensor's noise, an object the checker was not given): such a motion is only checked later.
//
// Search (sufficient, not complete: a motion without a witness may still collide, and then the
// network decides, as without the witness). The cloud's points are bucketed in the cells of a
// uniform grid (Grid, edge h). For a threshold t a Query gives every inner sphere its reach
// R = r + t - slack: a cloud point p with |p - c| <= R is a witness of value |p - c| - r + slack <= t,
// its distance computed exactly (no cell rounding). The search visits the cells that the ball of
// radius R about c overlaps and tests their points. The motion is sampled at times whose spacing keeps
// every inner centre's motion within about `step` (from the joints' travel and the centres' lever
// arms at the start; a density, not a certificate: any sampled time gives a valid witness), visited
// coarse to fine (s = 1/2, 1/4, 3/4, ...) so that a motion in collision is found early.
//
// Write it ourselves: no library of the field (FCL, Eigen) answers "is any point of this cloud
// within R of c" for thousands of (c, R) per motion this cheaply; FCL's distance queries against a
// cloud (an octree or a BVH of points) answer the nearest point, which is more than is asked and
// far slower, and Eigen has no spatial index.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/evaluator.hpp"
#include "swept/kinematics.hpp"
#include "swept/motion.hpp"
#include "swept/robot_model.hpp"

namespace swept {

struct CollisionWitnessOptions {
  /// Spacing (m) of the candidate inner-sphere centres tried inside each collision element. > 0.
  double candidate_cell = 0.01;
  /// Smallest inner sphere kept (m); a link whose geometry is thinner has no inner sphere. > 0.
  double min_radius = 0.02;
  /// Most inner spheres per link (the largest first, each centre outside the spheres kept). >= 1.
  int max_spheres_per_link = 5;
  /// Edge h (m) of the grid cells the cloud's points are bucketed in. 1 mm to 1 m.
  double grid_cell = 0.03;
  /// About the largest motion (m) of an inner centre between sampled times. > 0.
  double step = 0.05;
  /// Most sampled times per motion segment. >= 2.
  int max_times = 128;
};

class CollisionWitness {
 public:
  /// Rounding slack (m) added to every witness value: covers the rounding of the centre (forward
  /// kinematics in double) and of the distance.
  static constexpr double kSlack = 1e-5;

  struct InnerSphere {
    int link = -1;               ///< index into RobotModel::links()
    Eigen::Vector3d p_LC;        ///< centre in the link frame
    double radius = 0;           ///< the ball lies inside the link's detailed collision geometry
  };

  /// Throws std::invalid_argument for options out of range or a robot without any inner sphere of
  /// at least min_radius. `model` must outlive this object. Inner spheres assume closed meshes whose
  /// triangles face outward (MeshSdf's sign), as SphereModel does.
  static CollisionWitness build(const RobotModel& model, const CollisionWitnessOptions& options = {});

  const std::vector<InnerSphere>& spheres() const { return spheres_; }
  const CollisionWitnessOptions& options() const { return options_; }
  const std::string& robotHash() const { return robot_hash_; }
  const RobotModel& model() const { return *model_; }
  /// One line: sphere count, radii, per link counts.
  std::string summary() const;

  /// A cloud's points bucketed by grid cell (built once per cloud, shared by every motion's search).
  class Grid {
   public:
    /// Throws std::invalid_argument for an empty cloud, a non-finite point or a cell that is not a
    /// finite value > 0. A cloud so spread out that the grid would exceed `max_cells` (at most 2^27)
    /// gets a coarser cell (cell() says which).
    static Grid build(const PointCloud& cloud, double cell, int64_t max_cells = int64_t{1} << 27);
    /// Memory held (bytes).
    size_t bytes() const {
      return points_.capacity() * sizeof(Eigen::Vector3f) + rows_.capacity() * sizeof(int32_t) +
             starts_.capacity() * sizeof(uint32_t) + directory_.capacity() * sizeof(int32_t);
    }
    double cell() const { return cell_; }
    /// The cell of a point; one outside the grid is clamped to one cell beyond its side (so that the
    /// conversion stays defined), which holds no point.
    Eigen::Vector3i cellOf(const Eigen::Vector3d& p) const {
      const auto axis = [&](int a) {
        const double u = (p[a] - lo_[a]) * inverse_cell_;
        return static_cast<int>(std::floor(std::clamp(u, -1.0, static_cast<double>(dims_[a]))));
      };
      return {axis(0), axis(1), axis(2)};
    }
    /// The points of cell (x, y, z), [first, last) of points() (empty for a cell outside the grid).
    std::pair<uint32_t, uint32_t> cellRange(int x, int y, int z) const {
      if (static_cast<unsigned>(x) >= static_cast<unsigned>(dims_[0]) ||
          static_cast<unsigned>(y) >= static_cast<unsigned>(dims_[1]) ||
          static_cast<unsigned>(z) >= static_cast<unsigned>(dims_[2]))
        return {0, 0};
      const int32_t b = directory_[blockIndex(x, y, z)];
      if (b < 0) return {0, 0};
      const size_t i = static_cast<size_t>(b) * (kCellsPerBlock + 1) + cellInBlock(x, y, z);
      return {starts_[i], starts_[i + 1]};
    }
    /// Calls f(i) for the index i into points() of every point in the cells lo..hi (inclusive, any
    /// range: cells outside the grid hold nothing), skipping the blocks that hold no point, until f
    /// returns true; returns whether one did.
    template <class F>
    bool visitCells(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi, F&& f) const {
      int a[3], b[3];
      for (int k = 0; k < 3; ++k) {
        a[k] = std::max(lo[k], 0);
        b[k] = std::min(hi[k], dims_[k] - 1);
        if (a[k] > b[k]) return false;
      }
      for (int bz = a[2] / kBlock; bz <= b[2] / kBlock; ++bz)
        for (int by = a[1] / kBlock; by <= b[1] / kBlock; ++by)
          for (int bx = a[0] / kBlock; bx <= b[0] / kBlock; ++bx) {
            const int32_t block = directory_[(static_cast<size_t>(bz) * cdims_[1] + by) * cdims_[0] + bx];
            if (block < 0) continue;
            const uint32_t* starts = starts_.data() + static_cast<size_t>(block) * (kCellsPerBlock + 1);
            const int z0 = std::max(a[2], bz * kBlock), z1 = std::min(b[2], bz * kBlock + kBlock - 1);
            const int y0 = std::max(a[1], by * kBlock), y1 = std::min(b[1], by * kBlock + kBlock - 1);
            const int x0 = std::max(a[0], bx * kBlock), x1 = std::min(b[0], bx * kBlock + kBlock - 1);
            for (int z = z0; z <= z1; ++z)
              for (int y = y0; y <= y1; ++y) {
                const int row = ((z % kBlock) * kBlock + y % kBlock) * kBlock;
                // The cells x0..x1 of a row are contiguous, and so are their points.
                for (uint32_t i = starts[row + x0 % kBlock], e = starts[row + x1 % kBlock + 1]; i < e; ++i)
                  if (f(i)) return true;
              }
          }
      return false;
    }
    /// Every point kept, ordered by cell; rows() gives each one's row in the cloud.
    const std::vector<Eigen::Vector3f>& points() const { return points_; }
    const std::vector<int32_t>& rows() const { return rows_; }
    int64_t occupiedCells() const { return occupied_; }
    /// The starts are kept per block of kBlock cells a side, only for the blocks that hold a point (a
    /// dense array over the cloud's box would be mostly empty and cleared for every cloud). Small
    /// blocks keep the starts of a sparse cloud small too: memory freshly mapped for every cloud costs
    /// a page fault per 4 KiB, more than the build itself.
    static constexpr int kBlock = 4, kCellsPerBlock = kBlock * kBlock * kBlock;
    /// A cell keeps at most this many points, the first in the cloud's order (any subset gives sound
    /// witnesses; it bounds a search's work on a dense cloud: a depth camera puts hundreds of points
    /// in a 3 cm cell). Every point of a sparser cell is kept.
    static constexpr uint32_t kMaxPointsPerCell = 32;

   private:
    size_t blockIndex(int x, int y, int z) const {
      return (static_cast<size_t>(z / kBlock) * cdims_[1] + y / kBlock) * cdims_[0] + x / kBlock;
    }
    static int cellInBlock(int x, int y, int z) { return ((z % kBlock) * kBlock + y % kBlock) * kBlock + x % kBlock; }
    Eigen::Vector3d lo_ = Eigen::Vector3d::Zero();
    int dims_[3] = {0, 0, 0}, cdims_[3] = {0, 0, 0};
    double cell_ = 0, inverse_cell_ = 0;
    int64_t occupied_ = 0;
    std::vector<int32_t> directory_;       ///< per block of cells (cdims_): its index in starts_, -1 if empty
    std::vector<uint32_t> starts_;         ///< kCellsPerBlock + 1 per stored block: its cells' ranges of points_
    std::vector<Eigen::Vector3f> points_;  ///< ordered by cell
    std::vector<int32_t> rows_;            ///< per point of points_: its row in the cloud
  };
  Grid index(const PointCloud& cloud) const { return Grid::build(cloud, options_.grid_cell); }

  /// Per inner sphere, the reach R = radius + threshold - kSlack (negative: the sphere cannot make a
  /// witness at this threshold). Only for this witness object (find() checks). Throws
  /// std::invalid_argument for a threshold that is not finite.
  struct Query {
    const CollisionWitness* owner = nullptr;
    double threshold = 0;
    std::vector<double> reach;
  };
  Query query(double threshold) const;

  /// Scratch for find(): one per thread.
  struct Workspace {
    explicit Workspace(const RobotModel& model) : fk(model) {}
    FkWorkspace fk;
    Eigen::VectorXd q, travel;
    std::vector<int> order;                        ///< the sampled times, coarse to fine
    std::vector<std::pair<int, int>> intervals;    ///< scratch for `order`
  };

  /// Where a witness was found: segment, time s on it, the inner sphere and its centre p_WC then,
  /// and the cloud's point (its row).
  struct Found {
    int segment = 0;
    double s = 0;
    int sphere = -1;
    Eigen::Vector3d p_WC = Eigen::Vector3d::Zero();
    int point = -1;
  };
  /// The value of the first witness the search finds for `motion` (over its segments) on `grid`
  /// (built with this witness's cell), at most query.threshold, or +infinity when it finds none
  /// (`found`, when given, then says where). A spline segment is made into its path here (IK); an
  /// infeasible one is skipped. Throws std::invalid_argument for a motion of the wrong dof, a query of
  /// another witness object or a grid of another cell (Grid::build coarsened it).
  float find(const Motion& motion, const Grid& grid, const Query& query, Workspace& ws, Found* found = nullptr) const;
  /// The same for one path (Found::segment 0).
  float find(const Path& path, const Grid& grid, const Query& query, Workspace& ws, Found* found = nullptr) const;
  /// The same for one segment: a linear one on its interpolation q0 + s (q1 - q0) (no path needed),
  /// another on `path`, its path made by the caller (null: an infeasible one, or one the caller does
  /// not want searched: +infinity).
  float find(const Segment& segment, const Path* path, const Grid& grid, const Query& query, Workspace& ws,
             Found* found = nullptr) const;

 private:
  const RobotModel* model_ = nullptr;
  CollisionWitnessOptions options_;
  std::string robot_hash_;
  std::vector<InnerSphere> spheres_;
  // Per active joint: the inner spheres it moves (their links lie below it).
  std::vector<std::vector<int>> moved_by_;
  std::vector<char> is_static_;  // per sphere: no joint moves it
  void checkQuery(const Grid& grid, const Query& query) const;
  template <class ConfigAt>
  float search(int knots, const Eigen::VectorXd& travel, const ConfigAt& at, const Grid& grid, const Query& query,
               Workspace& ws, Found* found) const;
};

}  // namespace swept
