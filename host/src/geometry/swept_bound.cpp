#include "swept/swept_bound.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "swept/kinematics.hpp"

namespace swept {

namespace {

// Distance from p to segment ab minus r, in float: the one primitive of every query (and of the
// shader, shaders/cull_bound.comp, which must compute the same thing).
inline float capsuleDistance(const float* p, const float* c) {
  const float abx = c[4] - c[0], aby = c[5] - c[1], abz = c[6] - c[2];
  const float apx = p[0] - c[0], apy = p[1] - c[1], apz = p[2] - c[2];
  const float len2 = abx * abx + aby * aby + abz * abz;
  float t = len2 > 0 ? (apx * abx + apy * aby + apz * abz) / len2 : 0.0f;
  t = std::clamp(t, 0.0f, 1.0f);
  const float dx = apx - t * abx, dy = apy - t * aby, dz = apz - t * abz;
  return std::sqrt(dx * dx + dy * dy + dz * dz) - c[3];
}

inline float sphereDistance(const float* p, const float* s) {
  const float dx = p[0] - s[0], dy = p[1] - s[1], dz = p[2] - s[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz) - s[3];
}

// Allowance for a centre whose path between the ends is at most delta long: the semi-minor axis
// of the spheroid with foci at the ends.
inline double allowance(double delta, double chord) { return 0.5 * std::sqrt(std::max(0.0, delta * delta - chord * chord)); }

void putCapsule(float* out, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  out[0] = static_cast<float>(a.x());
  out[1] = static_cast<float>(a.y());
  out[2] = static_cast<float>(a.z());
  out[3] = static_cast<float>(r) + SweptBound::kRoundingSlack;
  out[4] = static_cast<float>(b.x());
  out[5] = static_cast<float>(b.y());
  out[6] = static_cast<float>(b.z());
  out[7] = 0;
}

// Above this cap a full query first looks for a close sphere capsule (seedBest): with a cap of
// decimetres nothing prunes the search of a point far from the robot (every node is nearer than the
// cap), which then tests nearly every sphere capsule of the motion (labelling points up to a 1 m
// clamp on one thread, machine shared: 4.47 M points in 668 s of wall time without the seed; with
// it 2.18 M of them in 26 s of CPU time).
constexpr float kSeedAbove = 0.15f;

// An upper value of the bound below `cap`: the sphere capsules of the nearest group capsule (the
// group level of every link and sub-step, then one group's spheres). Any sphere capsule's distance
// is >= LB, so the search started from it still returns the minimum of the sphere capsules it does
// not prune, a lower bound as before. Its value can differ from the unseeded search's where a coarser
// capsule (which bounds the swept spheres, not the finer capsules) prunes a finer one by a hair:
// measured on 2.18 M dataset points, 72 differ, all inside the capsules (LB < 0), by <= 2.2 mm.
inline float seedBest(const SweptBoundMotion& m, const float* p, float cap) {
  constexpr int G = SweptBound::kGroup;
  float nearest = std::numeric_limits<float>::infinity();
  int best_link = -1;
  size_t best_index = 0;
  for (int l = 0; l < m.links; ++l) {
    const float* block = m.group_capsules.data() + static_cast<size_t>(m.group_offset[l]) * 8;
    const size_t count = static_cast<size_t>(m.substeps) * m.group_count[l];
    for (size_t g = 0; g < count; ++g) {
      const float d = capsuleDistance(p, block + 8 * g);
      if (d < nearest) {
        nearest = d;
        best_link = l;
        best_index = g;
      }
    }
  }
  if (best_link < 0) return cap;
  // Group capsule g = k * groups + j of a link covers its sphere capsules g * G .. g * G + G - 1.
  const float* spheres = m.sphere_capsules.data() + (static_cast<size_t>(m.sphere_offset[best_link]) + best_index * G) * 8;
  float best = cap;
  for (int i = 0; i < G; ++i) best = std::min(best, capsuleDistance(p, spheres + 8 * i));
  return best;
}

// The query both public functions share; with `first` it returns as soon as a value below cap is
// found (then the value is below cap but not necessarily the minimum).
inline float query(const SweptBoundMotion& m, const float* p, float cap, bool first) {
  float best = cap > kSeedAbove && !first ? seedBest(m, p, cap) : cap;
  const int S = m.substeps, C = m.chunks;
  constexpr int G = SweptBound::kGroup;
  for (int l = 0; l < m.links; ++l) {
    const int groups = m.group_count[l];
    const float* group_block = m.group_capsules.data() + static_cast<size_t>(m.group_offset[l]) * 8;
    const float* sphere_block = m.sphere_capsules.data() + static_cast<size_t>(m.sphere_offset[l]) * 8;
    for (int c = 0; c < C; ++c) {
      if (sphereDistance(p, &m.nodes[(static_cast<size_t>(l) * C + c) * 4]) >= best) continue;
      const int k1 = std::min(S, (c + 1) * m.chunk);
      for (int k = c * m.chunk; k < k1; ++k) {
        if (capsuleDistance(p, &m.link_capsules[(static_cast<size_t>(l) * S + k) * 8]) >= best) continue;
        const float* gk = group_block + static_cast<size_t>(k) * groups * 8;
        const float* sk = sphere_block + static_cast<size_t>(k) * groups * G * 8;
        for (int g = 0; g < groups; ++g) {
          if (capsuleDistance(p, gk + 8 * g) >= best) continue;
          for (int i = g * G; i < (g + 1) * G; ++i) {
            const float d = capsuleDistance(p, sk + 8 * i);
            if (d < best) {
              best = d;
              if (first) return best;
            }
          }
        }
      }
    }
  }
  return best;
}

}  // namespace

SweptBound::SweptBound(const RobotModel& model, SphereModel spheres, const SweptBoundOptions& options)
    : model_(&model), spheres_(std::move(spheres)), options_(options) {
  if (spheres_.robotHash() != model.urdfHash())
    throw std::invalid_argument("SweptBound: expected a SphereModel of robot '" + model.name() + "' (URDF hash " +
                                model.urdfHash() + "), got one of hash " + spheres_.robotHash());
  if (!(options.max_step > 0) || !std::isfinite(options.max_step))
    throw std::invalid_argument("SweptBound: expected max_step > 0 m, got " + std::to_string(options.max_step));
  if (options.chunk < 1) throw std::invalid_argument("SweptBound: expected chunk >= 1, got " + std::to_string(options.chunk));
  const auto& links = model.links();
  for (const auto& ls : spheres_.links()) {
    LinkInfo info;
    info.link = ls.link;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (const auto& s : ls.spheres) {
      lo = lo.cwiseMin(s.head<3>());
      hi = hi.cwiseMax(s.head<3>());
    }
    info.centre_L = (lo + hi) / 2;
    for (const auto& s : ls.spheres) {
      const double d = (s.head<3>() - info.centre_L).norm();
      info.rho = std::max(info.rho, d);
      info.outer = std::max(info.outer, d + s.w());
    }
    // Groups of nearby spheres: split along the longest side of the centres' box at a multiple of
    // kGroup near the middle, recursively; deterministic (stable sorts on fixed input).
    std::vector<int> order(ls.spheres.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::vector<std::pair<int, int>> ranges;
    std::vector<std::pair<int, int>> todo{{0, static_cast<int>(order.size())}};
    while (!todo.empty()) {
      const auto [b, e] = todo.back();
      todo.pop_back();
      if (e - b <= kGroup) {
        ranges.emplace_back(b, e);
        continue;
      }
      Eigen::Vector3d glo = Eigen::Vector3d::Constant(1e300), ghi = -glo;
      for (int i = b; i < e; ++i) {
        glo = glo.cwiseMin(ls.spheres[order[i]].head<3>());
        ghi = ghi.cwiseMax(ls.spheres[order[i]].head<3>());
      }
      int axis;
      (ghi - glo).maxCoeff(&axis);
      std::stable_sort(order.begin() + b, order.begin() + e,
                       [&](int x, int y) { return ls.spheres[x][axis] < ls.spheres[y][axis]; });
      const int mid = b + std::max(1, (e - b) / 2 / kGroup) * kGroup;
      todo.emplace_back(mid, e);
      todo.emplace_back(b, mid);
    }
    std::sort(ranges.begin(), ranges.end());
    for (const auto& [b, e] : ranges) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int i = b; i < e; ++i) mean += ls.spheres[order[i]].head<3>();
      mean /= (e - b);
      double outer = 0;
      for (int i = 0; i < kGroup; ++i) {
        const Eigen::Vector4d& s = ls.spheres[order[std::min(b + i, e - 1)]];
        info.spheres.push_back(s);
        outer = std::max(outer, (s.head<3>() - mean).norm() + s.w());
      }
      info.group_centre_L.push_back(mean);
      info.group_outer.push_back(outer);
    }
    // Pose-free lever arms, as SweptSdf: walking up the chain, `reach` bounds the distance of the
    // ball B from the origin of the current joint frame, which lies on that joint's axis.
    double reach = info.centre_L.norm() + info.rho;
    for (int cur = ls.link; links[cur].parent_joint >= 0;) {
      const Joint& j = model.joints()[links[cur].parent_joint];
      if (j.q_index >= 0) {
        info.levers.emplace_back(j.q_index, j.type == JointType::Prismatic ? 1.0 : reach);
        info.axes.push_back({j.q_index, cur, j.axis, j.type == JointType::Prismatic});
      }
      reach += j.X_PJ.translation().norm();
      if (j.type == JointType::Prismatic) reach += std::max(std::abs(j.lower), std::abs(j.upper));
      cur = j.parent;
    }
    links_.push_back(std::move(info));
  }
}

SweptBoundMotion SweptBound::prepare(const Path& path) const {
  const RobotModel& model = *model_;
  if (path.dof() != model.dof())
    throw std::invalid_argument("SweptBound::prepare: expected a path with " + std::to_string(model.dof()) +
                                " joints, got " + std::to_string(path.dof()));
  const int L = static_cast<int>(links_.size());
  const int dof = model.dof();
  const Eigen::MatrixXd& knots = path.knots();
  const double step = options_.max_step;
  auto poseFree = [&](const Eigen::VectorXd& tv) {
    double worst = 0;
    for (const auto& li : links_) {
      double g = 0;
      for (const auto& [qi, lever] : li.levers) g += tv[qi] * lever;
      worst = std::max(worst, g);
    }
    return worst;
  };
  // Fine parts: every knot interval split so that each part alone stays within max_step; then
  // consecutive parts merged greedily while the sub-step's pose-free bound stays within it.
  std::vector<Eigen::VectorXd> samples{knots.col(0)};
  std::vector<Eigen::VectorXd> variation;  // per sub-step: total |dq_j| over it
  Eigen::VectorXd tv = Eigen::VectorXd::Zero(dof);
  Eigen::VectorXd last = knots.col(0);
  bool open = false;
  for (int k = 0; k + 1 < knots.cols(); ++k) {
    const Eigen::VectorXd dq = knots.col(k + 1) - knots.col(k);
    const int parts = std::max(1, static_cast<int>(std::ceil(poseFree(dq.cwiseAbs()) / step)));
    for (int p = 1; p <= parts; ++p) {
      const Eigen::VectorXd q = knots.col(k) + dq * (static_cast<double>(p) / parts);
      const Eigen::VectorXd part = (q - last).cwiseAbs();
      if (open && poseFree(tv + part) > step) {
        samples.push_back(last);
        variation.push_back(tv);
        tv.setZero();
      }
      tv += part;
      open = true;
      last = q;
    }
  }
  samples.push_back(last);
  variation.push_back(tv);
  const int S = static_cast<int>(variation.size());

  SweptBoundMotion m;
  m.links = L;
  m.substeps = S;
  m.chunk = options_.chunk;
  m.chunks = (S + m.chunk - 1) / m.chunk;
  m.sphere_offset.resize(L);
  m.group_offset.resize(L);
  m.group_count.resize(L);
  int total = 0, total_groups = 0;
  for (int l = 0; l < L; ++l) {
    m.sphere_offset[l] = total;
    m.group_offset[l] = total_groups;
    m.group_count[l] = static_cast<int>(links_[l].group_centre_L.size());
    total += m.group_count[l] * kGroup * S;
    total_groups += m.group_count[l] * S;
  }
  m.sphere_capsules.assign(static_cast<size_t>(total) * 8, 0.0f);
  m.group_capsules.assign(static_cast<size_t>(total_groups) * 8, 0.0f);
  m.link_capsules.assign(static_cast<size_t>(L) * S * 8, 0.0f);
  m.nodes.assign(static_cast<size_t>(L) * m.chunks * 4, 0.0f);

  // World positions at both ends of every sub-step: sphere centres and link ball centres.
  FkWorkspace ws(model);
  std::vector<std::vector<Eigen::Vector3d>> prev(L), cur(L), prev_group(L), cur_group(L);
  std::vector<Eigen::Vector3d> prev_centre(L), cur_centre(L);
  std::vector<double> delta(L);
  auto place = [&](std::vector<std::vector<Eigen::Vector3d>>& at, std::vector<std::vector<Eigen::Vector3d>>& group,
                   std::vector<Eigen::Vector3d>& centre) {
    for (int l = 0; l < L; ++l) {
      const Pose& X = ws.X_WL[links_[l].link];
      const auto& spheres = links_[l].spheres;
      at[l].resize(spheres.size());
      for (size_t i = 0; i < spheres.size(); ++i) at[l][i] = X * Eigen::Vector3d(spheres[i].head<3>());
      group[l].resize(links_[l].group_centre_L.size());
      for (size_t g = 0; g < group[l].size(); ++g) group[l][g] = X * links_[l].group_centre_L[g];
      centre[l] = X * links_[l].centre_L;
    }
  };
  forwardKinematics(model, ws, samples[0]);
  place(prev, prev_group, prev_centre);
  for (int k = 0; k < S; ++k) {
    // The sub-step's motion bound per link, lever arms measured at its first pose (the current FK).
    const Eigen::VectorXd& v = variation[k];
    for (int l = 0; l < L; ++l) {
      const LinkInfo& li = links_[l];
      double global = 0;
      for (const auto& [qi, lever] : li.levers) global += v[qi] * lever;
      double tight = 0;
      for (const auto& ax : li.axes) {
        if (ax.prismatic) {
          tight += v[ax.q_index];
          continue;
        }
        const Pose& X_WJ = ws.X_WL[ax.frame];
        const Eigen::Vector3d o = X_WJ.translation(), u = X_WJ.linear() * ax.axis;
        const Eigen::Vector3d x = prev_centre[l] - o;
        tight += v[ax.q_index] * ((x - x.dot(u) * u).norm() + li.rho + global);
      }
      delta[l] = std::min(global, tight);
    }
    forwardKinematics(model, ws, samples[k + 1]);
    place(cur, cur_group, cur_centre);
    for (int l = 0; l < L; ++l) {
      const LinkInfo& li = links_[l];
      const Eigen::Vector3d& a = prev_centre[l];
      const Eigen::Vector3d& b = cur_centre[l];
      putCapsule(&m.link_capsules[(static_cast<size_t>(l) * S + k) * 8], a, b, li.outer + allowance(delta[l], (b - a).norm()));
      const auto& spheres = li.spheres;
      float* block = &m.sphere_capsules[(static_cast<size_t>(m.sphere_offset[l]) + static_cast<size_t>(k) * spheres.size()) * 8];
      for (size_t i = 0; i < spheres.size(); ++i)
        putCapsule(block + 8 * i, prev[l][i], cur[l][i], spheres[i].w() + allowance(delta[l], (cur[l][i] - prev[l][i]).norm()));
      const size_t groups = li.group_centre_L.size();
      float* gblock = &m.group_capsules[(static_cast<size_t>(m.group_offset[l]) + static_cast<size_t>(k) * groups) * 8];
      for (size_t g = 0; g < groups; ++g)
        putCapsule(gblock + 8 * g, prev_group[l][g], cur_group[l][g],
                   li.group_outer[g] + allowance(delta[l], (cur_group[l][g] - prev_group[l][g]).norm()));
    }
    std::swap(prev, cur);
    std::swap(prev_group, cur_group);
    std::swap(prev_centre, cur_centre);
  }
  // Nodes: per link and chunk, a sphere around the chunk's link capsules (each inside the sphere
  // on its segment's midpoint with radius half its length plus its radius).
  for (int l = 0; l < L; ++l)
    for (int c = 0; c < m.chunks; ++c) {
      Eigen::Vector4d all(0, 0, 0, -1);
      for (int k = c * m.chunk; k < std::min(S, (c + 1) * m.chunk); ++k) {
        const float* cap = &m.link_capsules[(static_cast<size_t>(l) * S + k) * 8];
        const Eigen::Vector3d a(cap[0], cap[1], cap[2]), b(cap[4], cap[5], cap[6]);
        Eigen::Vector4d s;
        s.head<3>() = (a + b) / 2;
        s.w() = (b - a).norm() / 2 + cap[3];
        if (all.w() < 0) {
          all = s;
          continue;
        }
        const Eigen::Vector3d d = s.head<3>() - all.head<3>();
        const double dist = d.norm();
        if (dist + s.w() <= all.w()) continue;
        if (dist + all.w() <= s.w()) {
          all = s;
          continue;
        }
        const double r = (dist + all.w() + s.w()) / 2;
        all.head<3>() += d * ((r - all.w()) / dist);
        all.w() = r;
      }
      float* node = &m.nodes[(static_cast<size_t>(l) * m.chunks + c) * 4];
      for (int i = 0; i < 3; ++i) node[i] = static_cast<float>(all[i]);
      node[3] = static_cast<float>(all.w()) + kRoundingSlack;
    }
  return m;
}

float SweptBound::lowerBound(const SweptBoundMotion& motion, const float* p_WQ, float cap) {
  if (motion.empty()) return -std::numeric_limits<float>::infinity();
  return query(motion, p_WQ, cap, false);
}

bool SweptBound::beyond(const SweptBoundMotion& motion, const float* p_WQ, float cap) {
  if (motion.empty()) return false;
  return query(motion, p_WQ, cap, true) >= cap;
}

void SweptBound::survivors(const SweptBoundMotion& motion, const PointCloud& cloud, float cap, std::vector<int32_t>& out) {
  for (Eigen::Index i = 0; i < cloud.rows(); ++i)
    if (!beyond(motion, &cloud(i, 0), cap)) out.push_back(static_cast<int32_t>(i));
}

bool SweptBound::checkCulling(const EvaluateOptions& options, int64_t motions, const std::string& who, bool bound_input) {
  if (!options.bounds) {
    if (bound_input)
      throw std::invalid_argument(who + ": the network takes the swept-sphere bound as an input (bound_input in its "
                                  "file); pass EvaluateOptions::bounds, one per motion row, from SweptBound::forNetwork");
    return false;
  }
  if (static_cast<int64_t>(options.bounds->size()) != motions)
    throw std::invalid_argument(who + ": culling expects one bound per motion row (" + std::to_string(motions) +
                                "), got " + std::to_string(options.bounds->size()));
  if (bound_input && options.cap == std::numeric_limits<float>::infinity()) return false;
  if (!(options.cap > 0) || !std::isfinite(options.cap))
    throw std::invalid_argument(who + ": culling expects a finite cap > 0 m" +
                                (bound_input ? std::string(" (or +infinity: no culling)") : std::string()) + ", got " +
                                std::to_string(options.cap));
  return true;
}

SweptBound SweptBound::forNetwork(const RobotModel& model, const BoundInput& input) {
  SphereModelOptions so;
  so.cell = input.sphere_cell;
  SweptBoundOptions bo;
  bo.max_step = input.max_step;
  bo.chunk = input.chunk;
  return SweptBound(model, SphereModel::build(model, so), bo);
}

bool SweptBound::matches(const BoundInput& input) const {
  return spheres_.options().cell == input.sphere_cell && spheres_.options().variant == CollisionVariant::Detailed &&
         options_.max_step == input.max_step && options_.chunk == input.chunk;
}

std::vector<SweptBoundMotion> SweptBound::prepareRows(const std::vector<Motion>& motions, const PathOptions& options) const {
  std::vector<SweptBoundMotion> out;
  const auto add = [&](const auto& segment) {
    if (auto path = Path::tryMake(*model_, Motion(segment), options)) out.push_back(prepare(*path));
    else out.emplace_back();
  };
  for (const Motion& m : motions) {
    std::visit(
        [&](const auto& mo) {
          using T = std::decay_t<decltype(mo)>;
          if constexpr (std::is_same_v<T, CompositeMotion>) {
            for (const auto& seg : mo.segments) std::visit(add, seg);
          } else {
            add(mo);
          }
        },
        m);
  }
  return out;
}

}  // namespace swept
