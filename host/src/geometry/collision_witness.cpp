#include "swept/collision_witness.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>
#include <string>
#include <tuple>

#include "swept/error.hpp"
#include "swept/shape_sdf.hpp"
#include "cloud_bounds.hpp"

namespace swept {

namespace {

constexpr int kBlock = CollisionWitness::Grid::kBlock;
constexpr int kCellsPerBlock = CollisionWitness::Grid::kCellsPerBlock;
constexpr uint32_t kMaxPointsPerCell = CollisionWitness::Grid::kMaxPointsPerCell;
constexpr uint32_t kNoSlot = std::numeric_limits<uint32_t>::max();

// A distance rounded up to float, so that the float value still bounds it from above.
float roundedUp(double value) {
  float v = static_cast<float>(value);
  if (static_cast<double>(v) < value) v = std::nextafter(v, std::numeric_limits<float>::infinity());
  return v;
}

void requireRange(bool ok, const char* what, double value, const char* expected) {
  if (!ok)
    throw std::invalid_argument(std::string("CollisionWitness: expected ") + what + " " + expected + ", got " +
                                numberText(value));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Inner spheres: candidate centres on a grid inside each element's bounding sphere; a candidate's
// radius is its depth inside the deepest element (the distance to that element's surface, so its ball
// lies in that element), less a rounding slack. The largest are kept first, each with its centre
// outside every sphere kept so far, up to max_spheres_per_link.

CollisionWitness CollisionWitness::build(const RobotModel& model, const CollisionWitnessOptions& options) {
  requireRange(options.candidate_cell > 0 && std::isfinite(options.candidate_cell), "a candidate cell", options.candidate_cell,
               "> 0 m");
  requireRange(options.min_radius > 0 && std::isfinite(options.min_radius), "a minimum radius", options.min_radius, "> 0 m");
  requireRange(options.max_spheres_per_link >= 1, "at most", options.max_spheres_per_link, "spheres per link, >= 1");
  requireRange(options.grid_cell >= 1e-3 && options.grid_cell <= 1 && std::isfinite(options.grid_cell), "a grid cell",
               options.grid_cell, "of 1 mm to 1 m");
  requireRange(options.step > 0 && std::isfinite(options.step), "a step", options.step, "> 0 m");
  requireRange(options.max_times >= 2 && options.max_times <= 100000, "at most", options.max_times,
               "sampled times per segment, 2 to 100000");
  CollisionWitness w;
  w.model_ = &model;
  w.options_ = options;
  w.robot_hash_ = model.urdfHash();
  constexpr int kMaxCandidatesPerAxis = 24;
  for (int li = 0; li < static_cast<int>(model.links().size()); ++li) {
    const auto& elements = model.collision(li, CollisionVariant::Detailed);
    if (elements.empty()) continue;
    struct Posed {
      ShapeSdf sdf;
      Pose X_GL;
    };
    std::vector<Posed> posed;
    for (const auto& e : elements) {
      // An open mesh has no inside: it holds no inner sphere.
      if (const auto* mesh = std::get_if<MeshPtr>(&e.shape); mesh && !(*mesh)->isClosed()) continue;
      posed.push_back({ShapeSdf(e.shape), e.X_LG.inverse()});
    }
    struct Candidate {
      double r;
      Eigen::Vector3d c_L;
    };
    std::vector<Candidate> candidates;
    for (const auto& e : posed) {
      const double R = e.sdf.boundRadius();
      // In double before the cast (a tiny candidate cell would overflow an int).
      const int n = static_cast<int>(std::clamp(std::ceil(2 * R / options.candidate_cell), 1.0, double{kMaxCandidatesPerAxis}));
      const double h = 2 * R / n;
      const Pose X_LG = e.X_GL.inverse();
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          for (int k = 0; k < n; ++k) {
            const Eigen::Vector3d c_G = e.sdf.boundCenter() + Eigen::Vector3d(-R + (i + 0.5) * h, -R + (j + 0.5) * h, -R + (k + 0.5) * h);
            const Eigen::Vector3d c_L = X_LG * c_G;
            double depth = 0;
            for (const auto& f : posed) depth = std::max(depth, -f.sdf.signedDistance(f.X_GL * c_L));
            const double r = depth - kSlack;
            if (r >= options.min_radius) candidates.push_back({r, c_L});
          }
    }
    // Largest first; ties by position, so that the choice does not depend on the sort's whims.
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
      return std::tie(b.r, a.c_L.x(), a.c_L.y(), a.c_L.z()) < std::tie(a.r, b.c_L.x(), b.c_L.y(), b.c_L.z());
    });
    int kept = 0;
    const size_t first = w.spheres_.size();
    for (const auto& c : candidates) {
      if (kept == options.max_spheres_per_link) break;
      bool inside = false;
      for (size_t s = first; s < w.spheres_.size() && !inside; ++s)
        inside = (c.c_L - w.spheres_[s].p_LC).norm() < w.spheres_[s].radius;
      if (inside) continue;
      w.spheres_.push_back({li, c.c_L, c.r});
      ++kept;
    }
  }
  if (w.spheres_.empty())
    throw std::invalid_argument("CollisionWitness: expected a robot whose collision geometry holds a sphere of at least " +
                                numberText(options.min_radius) + " m, got none in '" + model.name() + "'");
  // Which active joints move which spheres: those on the way from the sphere's link to the root.
  w.moved_by_.assign(static_cast<size_t>(model.dof()), {});
  for (int s = 0; s < static_cast<int>(w.spheres_.size()); ++s)
    for (int l = w.spheres_[s].link; model.links()[l].parent_joint >= 0;) {
      const Joint& j = model.joints()[model.links()[l].parent_joint];
      if (j.q_index >= 0) w.moved_by_[j.q_index].push_back(s);
      l = j.parent;
    }
  w.is_static_.assign(w.spheres_.size(), 1);
  for (const auto& moved : w.moved_by_)
    for (int s : moved) w.is_static_[s] = 0;
  return w;
}

std::string CollisionWitness::summary() const {
  double lo = 1e300, hi = 0;
  for (const auto& s : spheres_) lo = std::min(lo, s.radius), hi = std::max(hi, s.radius);
  char line[200];
  std::snprintf(line, sizeof line, "collision witness: %zu inner spheres (radius %.1f to %.1f mm), grid cell %.1f mm",
                spheres_.size(), lo * 1e3, hi * 1e3, options_.grid_cell * 1e3);
  return line;
}

// ---------------------------------------------------------------------------------------------

CollisionWitness::Grid CollisionWitness::Grid::build(const PointCloud& cloud, double cell, int64_t max_cells) {
  if (cloud.rows() == 0) throw std::invalid_argument("CollisionWitness::Grid: expected at least one point, got an empty cloud");
  if (!(cell > 0) || !std::isfinite(cell))
    throw std::invalid_argument("CollisionWitness::Grid: expected a cell edge > 0 m, got " + numberText(cell));
  if (cloud.rows() > std::numeric_limits<int32_t>::max())
    throw std::invalid_argument("CollisionWitness::Grid: expected at most 2^31 - 1 points, got " + std::to_string(cloud.rows()));
  Eigen::Vector3d lo, hi;
  detail::finiteCloudBounds(cloud, "CollisionWitness::Grid", lo, hi);
  // 2^27 cells: a block directory of 4 bytes per block of 64 cells, each axis padded to whole blocks
  // (2 MiB for a compact cloud, up to 128 MiB for one a cell thick on two axes).
  const double kMaxCells = static_cast<double>(std::clamp<int64_t>(max_cells, 1, int64_t{1} << 27));
  const Eigen::Vector3d extent = hi - lo;
  while (((extent / cell).array().floor() + 1).prod() > kMaxCells) cell *= 2;
  Grid g;
  g.lo_ = lo;
  g.cell_ = cell;
  g.inverse_cell_ = 1 / cell;
  for (int a = 0; a < 3; ++a) g.dims_[a] = static_cast<int>(std::floor(extent[a] / cell)) + 1;
  for (int a = 0; a < 3; ++a) g.cdims_[a] = (g.dims_[a] + kBlock - 1) / kBlock;
  g.directory_.assign(static_cast<size_t>(g.cdims_[0]) * g.cdims_[1] * g.cdims_[2], -1);
  // Counting sort by cell: each point's slot (block, cell in block), the counts, their prefix sums.
  const Eigen::Index n = cloud.rows();
  std::vector<uint32_t> slot(static_cast<size_t>(n));
  std::vector<uint32_t> counts;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3i c = g.cellOf(cloud.row(i).cast<double>().transpose()).cwiseMin(
        Eigen::Vector3i(g.dims_[0] - 1, g.dims_[1] - 1, g.dims_[2] - 1)).cwiseMax(0);
    int32_t& b = g.directory_[g.blockIndex(c.x(), c.y(), c.z())];
    if (b < 0) {
      b = static_cast<int32_t>(counts.size() / kCellsPerBlock);
      counts.resize(counts.size() + kCellsPerBlock, 0);
    }
    const uint32_t at = static_cast<uint32_t>(b) * kCellsPerBlock + static_cast<uint32_t>(cellInBlock(c.x(), c.y(), c.z()));
    uint32_t& count = counts[at];
    if (count == 0) ++g.occupied_;
    // A cell keeps its first kMaxPointsPerCell points: any subset of the cloud gives sound witnesses,
    // and a dense cloud must not make every search near it scan thousands of points per cell.
    slot[static_cast<size_t>(i)] = count < kMaxPointsPerCell ? at : kNoSlot;
    count += count < kMaxPointsPerCell;
  }
  const size_t stored = counts.size() / kCellsPerBlock;
  g.starts_.resize(stored * (kCellsPerBlock + 1));
  uint32_t running = 0;
  for (size_t b = 0; b < stored; ++b)
    for (int c = 0; c <= kCellsPerBlock; ++c) {
      g.starts_[b * (kCellsPerBlock + 1) + static_cast<size_t>(c)] = running;
      if (c == kCellsPerBlock) break;
      uint32_t& count = counts[b * kCellsPerBlock + static_cast<size_t>(c)];
      running += count;
      count = running - count;  // from here on the cell's next free place in points_
    }
  g.points_.resize(running);
  g.rows_.resize(running);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (slot[static_cast<size_t>(i)] == kNoSlot) continue;
    const uint32_t at = counts[slot[static_cast<size_t>(i)]]++;
    g.points_[at] = cloud.row(i).transpose();
    g.rows_[at] = static_cast<int32_t>(i);
  }
  return g;
}

// ---------------------------------------------------------------------------------------------

CollisionWitness::Query CollisionWitness::query(double threshold) const {
  if (!std::isfinite(threshold))
    throw std::invalid_argument("CollisionWitness::query: expected a finite threshold (m), got " + numberText(threshold));
  Query q;
  q.owner = this;
  q.threshold = threshold;
  for (const auto& s : spheres_) q.reach.push_back(s.radius + threshold - kSlack);
  return q;
}

void CollisionWitness::checkQuery(const Grid& grid, const Query& query) const {
  if (query.owner != this || query.reach.size() != spheres_.size())
    throw std::invalid_argument("CollisionWitness::find: expected a query made by this witness, got another");
  // The grid may be coarser than asked for (a cloud spread out too far). Its witnesses would still be
  // sound (every distance is exact), but its cells would cover far more than a sphere's reach, so
  // each search would scan cells of points out of reach: refused, and the callers search none.
  if (grid.cell() != options_.grid_cell)
    throw std::invalid_argument("CollisionWitness::find: expected a grid of " + numberText(options_.grid_cell) +
                                " m cells, got " + numberText(grid.cell()) + " m");
}

template <class ConfigAt>
float CollisionWitness::search(int knots, const Eigen::VectorXd& travel, const ConfigAt& at, const Grid& grid,
                               const Query& query, Workspace& ws, Found* found) const {
  const RobotModel& model = *model_;
  const int dof = model.dof();
  // Lever arms at the start: per active joint, the farthest inner centre it moves from its axis.
  at(0.0, ws.q);
  forwardKinematics(model, ws.fk, ws.q);
  double length = 0;
  for (int i = 0; i < dof; ++i) {
    if (travel[i] == 0) continue;
    const Joint& j = model.activeJoint(i);
    double lever = 0;
    if (j.type == JointType::Prismatic) {
      lever = 1;
    } else {
      const Pose& X_WJ = ws.fk.X_WL[j.child];
      const Eigen::Vector3d o = X_WJ.translation(), a = X_WJ.linear() * j.axis;
      for (int s : moved_by_[i]) {
        const Eigen::Vector3d c = ws.fk.X_WL[spheres_[s].link] * spheres_[s].p_LC - o;
        lever = std::max(lever, (c - c.dot(a) * a).norm());
      }
    }
    length += travel[i] * lever;
  }
  // In double before the cast: a continuous joint's travel may be huge (or inf, and inf x 0 NaN).
  const double most = std::max(2, std::min(options_.max_times, knots));
  const double wanted = std::ceil(length / options_.step) + 1;
  const int times = static_cast<int>(wanted < most ? std::max(2.0, wanted) : most);
  // Coarse to fine: the middle, then the quarters, ... (breadth first over halved intervals), the ends last.
  std::vector<int>& order = ws.order;
  std::vector<std::pair<int, int>>& intervals = ws.intervals;
  order.clear();
  intervals.assign(1, {0, times - 1});
  for (size_t k = 0; k < intervals.size(); ++k) {
    const auto [a, b] = intervals[k];
    if (b - a < 2) continue;
    const int m = (a + b) / 2;
    order.push_back(m);
    intervals.push_back({a, m});
    intervals.push_back({m, b});
  }
  order.push_back(0);
  order.push_back(times - 1);
  bool first = true;
  for (int k : order) {
    const double t = static_cast<double>(k) / (times - 1);
    at(t, ws.q);
    forwardKinematics(model, ws.fk, ws.q);
    for (size_t s = 0; s < spheres_.size(); ++s) {
      if (is_static_[s] && !first) continue;  // a link no joint moves is the same at every time
      const double reach = query.reach[s];
      if (reach < 0) continue;
      const Eigen::Vector3d c = ws.fk.X_WL[spheres_[s].link] * spheres_[s].p_LC;
      const Eigen::Vector3i lo = grid.cellOf((c.array() - reach).matrix()), hi = grid.cellOf((c.array() + reach).matrix());
      const double reach2 = reach * reach;
      const double radius = spheres_[s].radius;
      float value = 0;
      uint32_t hit = 0;
      const bool witnessed = grid.visitCells(lo, hi, [&](uint32_t i) {
        const double d2 = (grid.points()[i].cast<double>() - c).squaredNorm();
        if (d2 > reach2) return false;
        value = roundedUp(std::sqrt(d2) - radius + kSlack);
        hit = i;
        return value <= query.threshold;  // false only at the reach's edge, rounded up past it
      });
      if (witnessed) {
        if (found) *found = {0, t, static_cast<int>(s), c, grid.rows()[hit]};
        return value;
      }
    }
    first = false;
  }
  return std::numeric_limits<float>::infinity();
}

float CollisionWitness::find(const Path& path, const Grid& grid, const Query& query, Workspace& ws, Found* found) const {
  checkQuery(grid, query);
  if (path.dof() != model_->dof())
    throw std::invalid_argument("CollisionWitness::find: expected a path of " + std::to_string(model_->dof()) +
                                " joints, got " + std::to_string(path.dof()));
  const Eigen::MatrixXd& knots = path.knots();
  ws.travel = Eigen::VectorXd::Zero(path.dof());
  for (Eigen::Index k = 1; k < knots.cols(); ++k) ws.travel += (knots.col(k) - knots.col(k - 1)).cwiseAbs();
  return search(static_cast<int>(knots.cols()), ws.travel, [&](double s, Eigen::VectorXd& q) {
    q.resize(path.dof());
    path.at(s, q);
  }, grid, query, ws, found);
}

float CollisionWitness::find(const Segment& segment, const Path* path, const Grid& grid, const Query& query, Workspace& ws,
                             Found* found) const {
  checkQuery(grid, query);
  if (const auto* linear = std::get_if<LinearMotion>(&segment)) {
    if (linear->q0.size() != model_->dof() || linear->q1.size() != model_->dof())
      throw std::invalid_argument("CollisionWitness::find: expected a motion of " + std::to_string(model_->dof()) +
                                  " joints, got " + std::to_string(linear->q0.size()) + " -> " +
                                  std::to_string(linear->q1.size()));
    // q(s) = q0 + s (q1 - q0): no path to build.
    ws.travel = (linear->q1 - linear->q0).cwiseAbs();
    return search(1 << 20, ws.travel, [&](double s, Eigen::VectorXd& q) { q = linear->q0 + s * (linear->q1 - linear->q0); },
                  grid, query, ws, found);
  }
  return path ? find(*path, grid, query, ws, found) : std::numeric_limits<float>::infinity();
}

float CollisionWitness::find(const Motion& motion, const Grid& grid, const Query& query, Workspace& ws, Found* found) const {
  checkQuery(grid, query);
  float best = std::numeric_limits<float>::infinity();
  int index = 0;
  for (const Segment& segment : segmentsOf(motion)) {
    std::optional<Path> path;
    if (!std::holds_alternative<LinearMotion>(segment))
      path = std::visit([&](const auto& s) { return Path::tryMake(*model_, Motion(s)); }, segment);
    best = std::min(best, find(segment, path ? &*path : nullptr, grid, query, ws, found));
    if (best <= query.threshold) {
      if (found) found->segment = index;
      break;
    }
    ++index;
  }
  return best;
}

}  // namespace swept
