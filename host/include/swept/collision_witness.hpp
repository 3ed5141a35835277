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
// network decides, as without the witness). The cloud's points mark the cells of a uniform
// occupancy grid (Grid, edge h). The centre c lies within sqrt(3) h / 2 of its cell's centre and so
// does any point of another cell, so a point of the cell at offset d (in cells) is within
// |d| h + sqrt(3) h of c: an occupied cell at such an offset is a witness of value
// |d| h + sqrt(3) h - r (plus a rounding slack). For a threshold t a Query lists, per inner sphere,
// the offsets whose value is <= t, nearest first. The motion is sampled at times whose spacing keeps
// every inner centre's motion within about `step` (from the joints' travel and the centres' lever
// arms at the start; a density, not a certificate: any sampled time gives a valid witness), visited
// coarse to fine (s = 1/2, 1/4, 3/4, ...) so that a motion in collision is found early.
//
// Write it ourselves: no library of the field (FCL, Eigen) answers "is any point of this cloud
// within r of c" by occupancy of cells this cheaply; FCL's distance queries are exact and far slower.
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
  /// Occupancy grid edge h (m). > 0.
  double grid_cell = 0.01;
  /// About the largest motion (m) of an inner centre between sampled times. > 0.
  double step = 0.05;
  /// Most sampled times per motion segment. >= 2.
  int max_times = 128;
  /// Most cell offsets tried per sphere, nearest first (Query). >= 1.
  int max_offsets = 123;
};

class CollisionWitness {
 public:
  /// Rounding slack (m) added to every witness value: covers float points, double centres and the
  /// cell assignment at cell borders.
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

  /// A cloud's occupancy grid (built once per cloud, shared by every motion's search).
  class Grid {
   public:
    /// Throws std::invalid_argument for an empty cloud, a non-finite point or a cell that is not a
    /// finite value > 0. A cloud so spread out that the grid would exceed `max_cells` (at most 2^27)
    /// gets a coarser cell (cell() says which).
    static Grid build(const PointCloud& cloud, double cell, int64_t max_cells = int64_t{1} << 27);
    /// Memory held (bytes).
    size_t bytes() const {
      return bits_.capacity() * sizeof(uint64_t) + directory_.capacity() * sizeof(int32_t) + blocks_.capacity();
    }
    double cell() const { return cell_; }
    bool occupied(int x, int y, int z) const {
      if (static_cast<unsigned>(x) >= static_cast<unsigned>(dims_[0]) ||
          static_cast<unsigned>(y) >= static_cast<unsigned>(dims_[1]) ||
          static_cast<unsigned>(z) >= static_cast<unsigned>(dims_[2]))
        return false;
      const unsigned ux = static_cast<unsigned>(x), uy = static_cast<unsigned>(y), uz = static_cast<unsigned>(z);
      const int32_t b = directory_[(static_cast<size_t>(uz / kBlock) * cdims_[1] + uy / kBlock) * cdims_[0] + ux / kBlock];
      if (b < 0) return false;
      const unsigned bit = ((uz % kBlock) * kBlock + uy % kBlock) * kBlock + ux % kBlock;
      return (bits_[static_cast<size_t>(b) * kWordsPerBlock + (bit >> 6)] >> (bit & 63)) & 1;
    }
    /// The cell of a point. One outside the grid is clamped to kReach + 1 cells beyond its side
    /// (so that the conversion stays defined), where no offset of a query reaches back into the grid:
    /// such a cell and its offsets are never occupied.
    Eigen::Vector3i cellOf(const Eigen::Vector3d& p) const {
      const auto axis = [&](int a) {
        const double u = (p[a] - lo_[a]) * inverse_cell_;
        return static_cast<int>(std::floor(std::clamp(u, -kReach - 1.0, static_cast<double>(dims_[a]) + kReach)));
      };
      return {axis(0), axis(1), axis(2)};
    }
    int64_t occupiedCells() const { return occupied_; }
    /// Blocks of kBlock cells a side, each flagged when an occupied cell lies within kReach cells
    /// (on every axis) of one of its cells: false says that no cell within kReach of u is occupied,
    /// so a sphere whose offsets reach at most kReach cells is skipped with one lookup. The cells'
    /// bits are stored per block too, only for the blocks that hold a point (a dense grid of a cell
    /// box of a few metres at 1 cm is most of a megabyte to clear and fault in for every cloud).
    static constexpr int kBlock = 8, kReach = 4;
    static constexpr int kWordsPerBlock = kBlock * kBlock * kBlock / 64;
    bool nearOccupied(const Eigen::Vector3i& u) const {
      const int x = u.x() + kReach, y = u.y() + kReach, z = u.z() + kReach;
      if (x < 0 || y < 0 || z < 0) return false;
      const int bx = x / kBlock, by = y / kBlock, bz = z / kBlock;
      if (bx >= bdims_[0] || by >= bdims_[1] || bz >= bdims_[2]) return false;
      return blocks_[(static_cast<size_t>(bz) * bdims_[1] + by) * bdims_[0] + bx] != 0;
    }

   private:
    Eigen::Vector3d lo_ = Eigen::Vector3d::Zero();
    int dims_[3] = {0, 0, 0}, bdims_[3] = {0, 0, 0}, cdims_[3] = {0, 0, 0};
    double cell_ = 0, inverse_cell_ = 0;
    int64_t occupied_ = 0;
    std::vector<int32_t> directory_;  ///< per block of cells (cdims_): its bits' block in bits_, -1 if empty
    std::vector<uint64_t> bits_;      ///< kWordsPerBlock words per stored block
    std::vector<uint8_t> blocks_;     ///< the dilated flags (bdims_, padded by kReach)
  };
  Grid index(const PointCloud& cloud) const { return Grid::build(cloud, options_.grid_cell); }

  /// The cell offsets that make a witness of value <= threshold, per inner sphere, for a grid of
  /// this witness's cell (offsets reach at most Grid::kReach cells on every axis and number at most
  /// max_offsets per sphere, so a large threshold finds no more than those). Only for this witness
  /// object (find() checks). Throws std::invalid_argument for a threshold that is not finite.
  struct Query {
    const CollisionWitness* owner = nullptr;
    double threshold = 0, cell = 0;
    std::vector<int> begin;                  ///< per sphere: offsets [begin[i], begin[i + 1])
    std::vector<Eigen::Vector3i> offsets;    ///< nearest first
    std::vector<float> value;                ///< per offset: the witness value for that sphere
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

  /// Where a witness was found: segment, time s on it, the inner sphere and its centre p_WC then.
  struct Found {
    int segment = 0;
    double s = 0;
    int sphere = -1;
    Eigen::Vector3d p_WC = Eigen::Vector3d::Zero();
  };
  /// The value of the first witness the search finds for `motion` (over its segments) on `grid`
  /// (built with this witness's cell), at most query.threshold, or +infinity when it finds none
  /// (`found`, when given, then says where). A spline segment is made into its path here (IK); an
  /// infeasible one is skipped. Throws std::invalid_argument for a motion of the wrong dof or a query
  /// or grid of another cell.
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
