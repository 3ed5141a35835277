#include "swept/swept_sdf.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

#include "swept/error.hpp"
#include "swept/kinematics.hpp"
#include "swept/shape_sdf.hpp"

namespace swept {

// Search counters for profiling (compile with -DSWEPT_SDF_STATS); compiled out otherwise.
#ifdef SWEPT_SDF_STATS
long g_link_evals = 0, g_leaves = 0, g_s_evals = 0, g_nodes = 0;
#define STAT(x) ++(x)
#else
#define STAT(x) (void)0
#endif

namespace {

enum class Kind { Box, Cylinder, Sphere, Mesh };

struct Element {
  Kind kind = Kind::Sphere;
  Eigen::Vector3d param = Eigen::Vector3d::Zero();  // box: half sizes; cylinder: (r, half length); sphere: (r)
  std::shared_ptr<const MeshSdf> mesh;
  Pose X_LG = Pose::Identity();
  Eigen::Matrix<double, 3, 4> X_GL = Eigen::Matrix<double, 3, 4>::Zero();  // link frame -> element frame
  int link = -1;
};

// World -> link frame at one sample, in float and padded to one cache line: the pose table is
// the hot data of every query and must stay small (float rounding is ~0.1 um at 1 m).
struct alignas(64) LinkPoseF {
  float r[9];  // row-major rotation R_LW
  float t[3];  // p_L = R_LW p_W + t
  float pad[4];
};

// A link that carries geometry, with what its motion bound needs.
struct GeoLink {
  int link = -1;
  int first_element = 0, element_count = 0;
  Eigen::Vector3d center_L = Eigen::Vector3d::Zero();  // bounding sphere of the link's geometry, in L
  double radius = 0;
  // A capsule (segment a_L b_L, radius rho) holding the geometry: links are long and thin, and a
  // capsule culls far better than a sphere.
  Eigen::Vector3d a_L = Eigen::Vector3d::Zero(), b_L = Eigen::Vector3d::Zero();
  double rho = 0;
  std::vector<std::pair<int, double>> levers;  // (configuration index, lever arm R_lj in m, 1 for prismatic)
  struct Axis {
    int q_index;
    int frame;  // the joint's child link: its frame is the joint frame
    Eigen::Vector3d axis;
    bool prismatic;
  };
  std::vector<Axis> axes;  // the same joints, for the lever arms measured at each pose
};

inline double elementDistance(const Element& e, const Eigen::Vector3d& p_GQ) {
  switch (e.kind) {
    case Kind::Box: {
      const Eigen::Vector3d q = p_GQ.cwiseAbs() - e.param;
      return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
    }
    case Kind::Cylinder: {
      const double dr = std::sqrt(p_GQ.x() * p_GQ.x() + p_GQ.y() * p_GQ.y()) - e.param.x();
      const double dz = std::abs(p_GQ.z()) - e.param.y();
      const double ox = std::max(dr, 0.0), oz = std::max(dz, 0.0);
      return std::sqrt(ox * ox + oz * oz) + std::min(std::max(dr, dz), 0.0);
    }
    case Kind::Sphere:
      return p_GQ.norm() - e.param.x();
    case Kind::Mesh:
      return e.mesh->signedDistance(p_GQ);
  }
  return 0;
}

// Smallest sphere holding spheres a and b (x, y, z, r).
Eigen::Vector4d enclose(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  if (a.w() < 0) return b;
  if (b.w() < 0) return a;
  const Eigen::Vector3d d = b.head<3>() - a.head<3>();
  const double dist = d.norm();
  if (dist + b.w() <= a.w()) return a;
  if (dist + a.w() <= b.w()) return b;
  const double r = (dist + a.w() + b.w()) / 2;
  Eigen::Vector4d out;
  out.head<3>() = a.head<3>() + d * ((r - a.w()) / dist);
  out.w() = r;
  return out;
}

using Transform34 = Eigen::Matrix<double, 3, 4>;

Transform34 inverseOf(const Pose& X_WG) {
  Transform34 M;
  M.leftCols<3>() = X_WG.linear().transpose();
  M.col(3) = -(X_WG.linear().transpose() * X_WG.translation());
  return M;
}

}  // namespace

struct SweptSdf::Impl {
  const RobotModel* model = nullptr;
  double tolerance = 5e-4;
  std::vector<Element> elements;  // grouped by GeoLink
  std::vector<GeoLink> links;
};

struct SweptSdf::Sweep::Impl {
  const SweptSdf::Impl* sdf = nullptr;
  Eigen::MatrixXd knots;
  std::vector<double> knot_s;
  int E = 0, L = 0;                       // elements, geometry links
  int S1 = 0;                             // samples (sub-steps + 1)
  int chunks = 0;                         // tree leaves per link: runs of kChunk sub-steps
  int P = 1;                              // power of two >= chunks
  std::vector<double> sample_s;           // path parameter of every sample
  std::vector<LinkPoseF> X_LW;            // links x samples: world -> link frame
  // L x S1: motion bound summed from sample 0 (m): no point of link l moves more than
  // reach[l][b] - reach[l][a] between samples a and b.
  std::vector<double> reach;
  std::vector<Eigen::Vector4d> spheres;   // L x 2P: heap-ordered sphere tree, node 1 is the root
  // L x chunks: the capsule at the midpoints of the chunk's end poses, radius grown by half the
  // chunk's motion bound: any point of the link at any s of the chunk lies within it.
  std::vector<Eigen::Vector3d> cap_a, cap_b;
  std::vector<double> cap_r;
  Eigen::AlignedBox3d bounds;
  std::optional<FkWorkspace> ws;          // for prepare only

  static constexpr int kChunk = 128;

  // The link's signed distance at a sample when it may be below `cutoff`. Otherwise, with *exact
  // false, a lower bound of it that is >= cutoff: mesh elements answer from their grid bound
  // without a tree search when that bound cannot go below the cutoff (or below an element
  // already measured), which is what keeps mesh robots near primitive speed.
  double linkAt(int slot, int sample, const Eigen::Vector3d& p, double cutoff, bool* exact) const {
    STAT(g_link_evals);
    const GeoLink& gl = sdf->links[slot];
    double best = std::numeric_limits<double>::infinity(), bound = best;
    const LinkPoseF& X = X_LW[static_cast<size_t>(slot) * S1 + sample];
    const float x = static_cast<float>(p.x()), y = static_cast<float>(p.y()), z = static_cast<float>(p.z());
    const Eigen::Vector3d p_L(X.r[0] * x + X.r[1] * y + X.r[2] * z + X.t[0], X.r[3] * x + X.r[4] * y + X.r[5] * z + X.t[1],
                              X.r[6] * x + X.r[7] * y + X.r[8] * z + X.t[2]);
    // Primitives first (exact and cheap), then meshes in the order of their grid bounds, each
    // searched only while its bound is below the cutoff and below the link's best so far.
    constexpr int kMaxMeshes = 16;
    int mesh_count = 0;
    std::array<double, kMaxMeshes> mesh_lb;
    std::array<int, kMaxMeshes> mesh_element;
    std::array<Eigen::Vector3d, kMaxMeshes> mesh_p;
    for (int e = gl.first_element; e < gl.first_element + gl.element_count; ++e) {
      const Element& el = sdf->elements[e];
      const Eigen::Vector3d p_G = el.X_GL.leftCols<3>() * p_L + el.X_GL.col(3);
      if (el.kind != Kind::Mesh) {
        best = std::min(best, elementDistance(el, p_G));
      } else if (mesh_count < kMaxMeshes) {
        mesh_lb[mesh_count] = el.mesh->lowerBound(p_G);
        mesh_element[mesh_count] = e;
        mesh_p[mesh_count++] = p_G;
      } else {
        bool measured = true;
        const double v = el.mesh->signedDistance(p_G, std::min(cutoff, best), &measured);
        if (measured) best = std::min(best, v);
        else bound = std::min(bound, v);
      }
    }
    for (int done = 0; done < mesh_count; ++done) {
      int next = done;
      for (int i = done + 1; i < mesh_count; ++i)
        if (mesh_lb[i] < mesh_lb[next]) next = i;
      std::swap(mesh_lb[done], mesh_lb[next]);
      std::swap(mesh_element[done], mesh_element[next]);
      std::swap(mesh_p[done], mesh_p[next]);
      if (mesh_lb[done] >= std::min(cutoff, best)) {
        bound = std::min(bound, mesh_lb[done]);  // the smallest bound left: the others are above it
        break;
      }
      best = std::min(best, sdf->elements[mesh_element[done]].mesh->signedDistance(mesh_p[done]));
    }
    *exact = best <= bound;
    return std::min(best, bound);
  }

  // The link's distance at an arbitrary s (forward kinematics on the spot; only needed to settle
  // the sign within a tolerance of the surface). `ws` and `q` are the caller's scratch for the
  // model (the model-plus-workspace rule: no hidden per-thread state).
  double linkAtS(int slot, double s, const Eigen::Vector3d& p, FkWorkspace& ws, Eigen::VectorXd& q) const {
    STAT(g_s_evals);
    const RobotModel& model = *sdf->model;
    const int K = static_cast<int>(knot_s.size()) - 1;
    const int k = std::clamp(static_cast<int>(std::upper_bound(knot_s.begin(), knot_s.end(), s) - knot_s.begin()) - 1,
                             0, K - 1);
    const double span = knot_s[k + 1] - knot_s[k];
    const double t = span > 0 ? std::clamp((s - knot_s[k]) / span, 0.0, 1.0) : 0.0;
    q = knots.col(k) + t * (knots.col(k + 1) - knots.col(k));
    forwardKinematics(model, ws, q);
    const GeoLink& gl = sdf->links[slot];
    double best = std::numeric_limits<double>::infinity();
    for (int e = gl.first_element; e < gl.first_element + gl.element_count; ++e) {
      const Element& el = sdf->elements[e];
      const Pose X_WG = ws.X_WL[el.link] * el.X_LG;
      best = std::min(best, elementDistance(el, X_WG.inverse() * p));
    }
    return best;
  }

  double leafBound(int slot, int c, const Eigen::Vector3d& p) const;
  // With decide_at set, answers only whether f > decide_at: the search prunes at decide_at and
  // stops at the first value <= decide_at, which it returns.
  double query(const Eigen::Vector3d& p, double tol, bool refine_sign, double decide_at = HUGE_VAL) const;
};

namespace {


inline double segmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len_sq = ab.squaredNorm();
  const double t = len_sq > 0 ? std::clamp((p - a).dot(ab) / len_sq, 0.0, 1.0) : 0.0;
  return (p - a - t * ab).norm();
}

}  // namespace

double SweptSdf::Sweep::Impl::leafBound(int slot, int c, const Eigen::Vector3d& p) const {
  const size_t i = static_cast<size_t>(slot) * chunks + c;
  return segmentDistance(p, cap_a[i], cap_b[i]) - cap_r[i];
}

double SweptSdf::Sweep::Impl::query(const Eigen::Vector3d& p, double tol, bool refine_sign, double decide_at) const {
  double best = std::numeric_limits<double>::infinity();
  const bool deciding = decide_at < HUGE_VAL;
  auto threshold = [&](double b, double t) { return deciding ? decide_at : b - t; };
  int best_slot = -1, best_sample = -1;
  // Knot values are shared by neighbouring intervals: a small direct-mapped cache avoids
  // evaluating them twice.
  // A value may be a lower bound only (not measured, >= the threshold when it was computed): the
  // threshold never rises during a query, so a cached bound stays above it, and only measured
  // values become `best` (d stays a distance attained at some s).
  constexpr int kCache = 64;
  int64_t cache_key[kCache];
  double cache_value[kCache];
  bool cache_exact[kCache];
  for (int64_t& key : cache_key) key = -1;
  const int64_t samples = S1;
  auto eval = [&](int slot, int sample) {
    const int64_t key = slot * samples + sample;
    const int at = static_cast<int>(key & (kCache - 1));
    double f;
    bool exact;
    if (cache_key[at] == key) {
      f = cache_value[at];
      exact = cache_exact[at];
    } else {
      f = linkAt(slot, sample, p, threshold(best, tol), &exact);
      cache_key[at] = key;
      cache_value[at] = f;
      cache_exact[at] = exact;
    }
    if (exact && f < best) {
      best = f;
      best_slot = slot;
      best_sample = sample;
    }
    return f;
  };

  struct NodeEntry {
    int slot, node;
    double lb;
  };
  constexpr int kNodeStack = 512;
  NodeEntry nodes[kNodeStack];
  int top = 0;
  auto bound = [&](int slot, int node) {
    const Eigen::Vector4d& s = spheres[static_cast<size_t>(slot) * 2 * P + node];
    if (s.w() < 0) return HUGE_VAL;
    return node >= P ? leafBound(slot, node - P, p) : (p - s.head<3>()).norm() - s.w();
  };
  // Roots, nearest last so that it is explored first.
  for (int slot = 0; slot < L; ++slot) {
    NodeEntry entry{slot, 1, bound(slot, 1)};
    int at = top++;
    SWEPT_ASSERT(top < kNodeStack);
    while (at > 0 && nodes[at - 1].lb < entry.lb) {
      nodes[at] = nodes[at - 1];
      --at;
    }
    nodes[at] = entry;
  }
  struct Span {
    int a, b;
    double fa, fb;
  };
  constexpr int kSpanStack = 128;
  Span spans[kSpanStack];

  while (top > 0) {
    const NodeEntry entry = nodes[--top];
    if (entry.lb >= threshold(best, tol)) continue;
    STAT(g_nodes);
    if (entry.node < P) {
      const int l = 2 * entry.node, r = l + 1;
      const double lbl = bound(entry.slot, l), lbr = bound(entry.slot, r);
      SWEPT_ASSERT(top + 2 < kNodeStack);
      if (lbl < lbr) {
        nodes[top++] = {entry.slot, r, lbr};
        nodes[top++] = {entry.slot, l, lbl};
      } else {
        nodes[top++] = {entry.slot, l, lbl};
        nodes[top++] = {entry.slot, r, lbr};
      }
      continue;
    }
    // A leaf: a chunk of sub-steps of this link. Lipschitz bisection over them: a span whose
    // ends have values fa, fb and whose points move at most m in between cannot go below
    // (fa + fb - m) / 2.
    const int c = entry.node - P;
    STAT(g_leaves);
    const int slot = entry.slot;
    const double* R = &reach[static_cast<size_t>(slot) * S1];
    const int i0 = c * kChunk, i1 = std::min(i0 + kChunk, S1 - 1);
    const double f0 = eval(slot, i0), f1 = eval(slot, i1);
    if (deciding && best <= decide_at) return best;
    int stop = 0;
    spans[stop++] = {i0, i1, f0, f1};
    while (stop > 0) {
      const Span sp = spans[--stop];
      if (sp.b - sp.a < 2) continue;  // one sub-step moves <= 2 tol: this span is settled
      const double lb = 0.5 * (sp.fa + sp.fb - (R[sp.b] - R[sp.a]));
      if (lb >= threshold(best, tol)) continue;
      const int m = (sp.a + sp.b) / 2;
      const double fm = eval(slot, m);
      if (deciding && best <= decide_at) return best;
      SWEPT_ASSERT(stop + 2 < kSpanStack);
      // The half with the lower end value goes on top: explored first, it lowers `best` soonest.
      if (std::min(sp.fa, fm) < std::min(fm, sp.fb)) {
        spans[stop++] = {m, sp.b, fm, sp.fb};
        spans[stop++] = {sp.a, m, sp.fa, fm};
      } else {
        spans[stop++] = {sp.a, m, sp.fa, fm};
        spans[stop++] = {m, sp.b, fm, sp.fb};
      }
    }
  }
  // Within tol outside the surface the sign is still open: minimize the best link over the
  // continuous s around its best sample (golden section, forward kinematics on the spot).
  if (refine_sign && best > 0 && best <= tol && best_slot >= 0) {
    const double s_lo = sample_s[std::max(best_sample - 1, 0)];
    const double s_hi = sample_s[std::min(best_sample + 1, S1 - 1)];
    const double g = 0.5 * (std::sqrt(5.0) - 1);
    // This query's own scratch: made only here, where the sign is open (rare), and reused by the
    // search's ~26 evaluations.
    FkWorkspace ws(*sdf->model);
    Eigen::VectorXd q(sdf->model->dof());
    auto atS = [&](double s) { return linkAtS(best_slot, s, p, ws, q); };
    double a = s_lo, b = s_hi;
    double c = b - g * (b - a), d = a + g * (b - a);
    double fc = atS(c), fd = atS(d);
    for (int it = 0; it < 24 && std::min(fc, fd) > 0; ++it) {
      if (fc < fd) {
        b = d;
        d = c;
        fd = fc;
        c = b - g * (b - a);
        fc = atS(c);
      } else {
        a = c;
        c = d;
        fc = fd;
        d = a + g * (b - a);
        fd = atS(d);
      }
    }
    best = std::min({best, fc, fd});
  }
  return best;
}

SweptSdf::SweptSdf(const RobotModel& model, CollisionVariant variant, double tolerance)
    : impl_(std::make_unique<Impl>()) {
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    throw std::invalid_argument("SweptSdf: expected a tolerance > 0 m, got " + std::to_string(tolerance));
  }
  impl_->model = &model;
  impl_->tolerance = tolerance;
  const auto& links = model.links();
  for (int li = 0; li < static_cast<int>(links.size()); ++li) {
    const auto& elements = model.collision(li, variant);
    if (elements.empty()) continue;
    GeoLink gl;
    gl.link = li;
    gl.first_element = static_cast<int>(impl_->elements.size());
    gl.element_count = static_cast<int>(elements.size());
    std::vector<Eigen::Vector4d> bounds;
    for (const auto& ce : elements) {
      Element e;
      e.link = li;
      e.X_LG = ce.X_LG;
      e.X_GL = inverseOf(ce.X_LG);
      if (const auto* box = std::get_if<Box>(&ce.shape)) {
        e.kind = Kind::Box;
        e.param = box->size / 2;
      } else if (const auto* cyl = std::get_if<Cylinder>(&ce.shape)) {
        e.kind = Kind::Cylinder;
        e.param = {cyl->radius, cyl->length / 2, 0};
      } else if (const auto* sphere = std::get_if<Sphere>(&ce.shape)) {
        e.kind = Kind::Sphere;
        e.param = {sphere->radius, 0, 0};
      } else {
        e.kind = Kind::Mesh;
        try {
          e.mesh = std::make_shared<MeshSdf>(std::get<MeshPtr>(ce.shape));
        } catch (const std::invalid_argument& error) {
          throw std::invalid_argument("SweptSdf: link '" + links[li].name + "' element '" + ce.name + "': " +
                                      error.what());
        }
      }
      const BoundingSphere bound = boundingSphere(ce.shape);
      Eigen::Vector4d s;
      s.head<3>() = ce.X_LG * bound.center;
      s.w() = bound.radius;
      bounds.push_back(s);
      impl_->elements.push_back(std::move(e));
    }
    Eigen::Vector4d all(0, 0, 0, -1);
    for (const auto& s : bounds) all = enclose(all, s);
    gl.center_L = all.head<3>();
    gl.radius = all.w();
    {
      // Capsule along the principal axis of points whose convex hull holds the geometry
      // (circumscribed samples of curved surfaces, box corners, mesh vertices).
      std::vector<Eigen::Vector3d> points;
      for (const auto& ce : elements) {
        for (const auto& v : surfaceSamples(ce.shape, 0.01, true)) points.push_back(ce.X_LG * v);
      }
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (const auto& v : points) mean += v;
      mean /= static_cast<double>(points.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (const auto& v : points) cov += (v - mean) * (v - mean).transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
      const Eigen::Vector3d axis = eig.eigenvectors().col(2).normalized();
      double t_lo = 1e300, t_hi = -1e300, rho = 0;
      for (const auto& v : points) {
        const double t = (v - mean).dot(axis);
        t_lo = std::min(t_lo, t);
        t_hi = std::max(t_hi, t);
        rho = std::max(rho, (v - mean - t * axis).norm());
      }
      // The capsule's caps reach rho beyond the segment ends, so the segment can be shortened by
      // up to rho at each end while still holding every point; keep it simple and do not.
      gl.a_L = mean + t_lo * axis;
      gl.b_L = mean + t_hi * axis;
      gl.rho = rho;
    }
    // Lever arms: walking up the chain, `reach` bounds the distance of the link's geometry from
    // the origin of the current frame, which lies on the axis of the joint that moves it.
    double reach = gl.center_L.norm() + gl.radius;
    for (int cur = li; links[cur].parent_joint >= 0;) {
      const Joint& j = model.joints()[links[cur].parent_joint];
      if (j.q_index >= 0) {
        gl.levers.emplace_back(j.q_index, j.type == JointType::Prismatic ? 1.0 : reach);
        gl.axes.push_back({j.q_index, cur, j.axis, j.type == JointType::Prismatic});
      }
      reach += j.X_PJ.translation().norm();
      if (j.type == JointType::Prismatic) reach += std::max(std::abs(j.lower), std::abs(j.upper));
      cur = j.parent;
    }
    impl_->links.push_back(std::move(gl));
  }
  if (impl_->links.empty()) {
    throw std::invalid_argument("SweptSdf: expected a robot with collision geometry, got none in '" + model.name() +
                                "' for the " + (variant == CollisionVariant::Detailed ? "detailed" : "convex") +
                                " variant");
  }
}

SweptSdf::~SweptSdf() = default;
SweptSdf::SweptSdf(SweptSdf&&) noexcept = default;
SweptSdf& SweptSdf::operator=(SweptSdf&&) noexcept = default;
const RobotModel& SweptSdf::model() const { return *impl_->model; }
double SweptSdf::tolerance() const { return impl_->tolerance; }

SweptSdf::Sweep::Sweep() = default;
SweptSdf::Sweep::~Sweep() = default;
SweptSdf::Sweep::Sweep(Sweep&&) noexcept = default;
SweptSdf::Sweep& SweptSdf::Sweep::operator=(Sweep&&) noexcept = default;

bool SweptSdf::Sweep::empty() const { return !impl_; }
int SweptSdf::Sweep::substeps() const { return impl_ ? impl_->S1 - 1 : 0; }
const Eigen::AlignedBox3d& SweptSdf::Sweep::bounds() const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::bounds: expected a prepared sweep, got an empty one");
  return impl_->bounds;
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ) const { return distance(p_WQ, 0.0); }

int SweptSdf::Sweep::classify(const Eigen::Vector3d& p_WQ, double radius) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::classify: expected a prepared sweep, got an empty one");
  const double f = impl_->query(p_WQ, impl_->sdf->tolerance, false, radius);
  if (f > radius) return 1;
  return f < -radius ? -1 : 0;
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ, double tolerance) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::distance: expected a prepared sweep, got an empty one");
  return impl_->query(p_WQ, std::max(tolerance, impl_->sdf->tolerance), tolerance <= impl_->sdf->tolerance);
}

SweptSdf::Sweep SweptSdf::prepare(const Path& path) const {
  Sweep sweep;
  prepare(path, sweep);
  return sweep;
}

void SweptSdf::prepare(const Path& path, Sweep& sweep) const {
  const RobotModel& model = *impl_->model;
  if (path.dof() != model.dof()) {
    throw std::invalid_argument("SweptSdf::prepare: expected a path with " + std::to_string(model.dof()) +
                                " joints, got " + std::to_string(path.dof()));
  }
  if (!sweep.impl_) sweep.impl_ = std::make_unique<Sweep::Impl>();
  Sweep::Impl& w = *sweep.impl_;
  w.sdf = impl_.get();
  w.knots = path.knots();
  w.knot_s = path.knotS();
  const int K = path.steps();
  w.E = static_cast<int>(impl_->elements.size());
  w.L = static_cast<int>(impl_->links.size());
  const int L = w.L;
  const double tol = impl_->tolerance;

  // Sub-steps per knot interval, so that no point moves more than 2 tol in one: the bisection
  // then ends within tol. delta[l][k]: the bound for link l over knot interval k.
  std::vector<double> delta(static_cast<size_t>(L) * K);
  std::vector<int> substeps(K), first(K + 1, 0);
  if (!w.ws) w.ws.emplace(model);
  for (int k = 0; k < K; ++k) {
    const Eigen::VectorXd dq = w.knots.col(k + 1) - w.knots.col(k);
    forwardKinematics(model, *w.ws, w.knots.col(k));
    double worst = 0;
    for (int l = 0; l < L; ++l) {
      const GeoLink& gl = impl_->links[l];
      double global = 0;
      for (const auto& [qi, lever] : gl.levers) global += std::abs(dq[qi]) * lever;
      // Tightened with the lever arms at the knot's pose: an arm can grow by at most the link's
      // own motion bound over the interval (relative motion below the joint is part of it).
      const Eigen::Vector3d a = w.ws->X_WL[gl.link] * gl.a_L, b = w.ws->X_WL[gl.link] * gl.b_L;
      double tight = 0;
      for (const auto& ax : gl.axes) {
        if (ax.prismatic) {
          tight += std::abs(dq[ax.q_index]);
          continue;
        }
        const Pose& X_WJ = w.ws->X_WL[ax.frame];
        const Eigen::Vector3d o = X_WJ.translation(), u = X_WJ.linear() * ax.axis;
        auto lineDistance = [&](const Eigen::Vector3d& x) { return (x - o - (x - o).dot(u) * u).norm(); };
        tight += std::abs(dq[ax.q_index]) * (std::max(lineDistance(a), lineDistance(b)) + gl.rho + global);
      }
      const double d = std::min(global, tight);
      delta[static_cast<size_t>(l) * K + k] = d;
      worst = std::max(worst, d);
    }
    substeps[k] = std::max(1, static_cast<int>(std::ceil(worst / (2 * tol))));
    first[k + 1] = first[k] + substeps[k];
  }
  const int S1 = first[K] + 1;
  w.S1 = S1;
  w.sample_s.resize(S1);
  w.X_LW.resize(static_cast<size_t>(S1) * L);
  w.reach.assign(static_cast<size_t>(L) * S1, 0.0);
  std::vector<Eigen::Vector3d> ends_a(static_cast<size_t>(L) * S1), ends_b(static_cast<size_t>(L) * S1);
  Eigen::VectorXd q(model.dof());
  for (int k = 0; k <= K; ++k) {
    const int n = k < K ? substeps[k] : 1;
    for (int i = 0; i < n; ++i) {
      const int sample = first[k] + i;
      const double t = static_cast<double>(i) / n;
      if (k < K) {
        q = w.knots.col(k) + t * (w.knots.col(k + 1) - w.knots.col(k));
        w.sample_s[sample] = w.knot_s[k] + t * (w.knot_s[k + 1] - w.knot_s[k]);
      } else {
        q = w.knots.col(K);
        w.sample_s[sample] = w.knot_s[K];
      }
      forwardKinematics(model, *w.ws, q);
      for (int l = 0; l < L; ++l) {
        const Transform34 M = inverseOf(w.ws->X_WL[impl_->links[l].link]);
        LinkPoseF& X = w.X_LW[static_cast<size_t>(l) * S1 + sample];
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) X.r[3 * r + c] = static_cast<float>(M(r, c));
          X.t[r] = static_cast<float>(M(r, 3));
        }
      }
      for (int l = 0; l < L; ++l) {
        const GeoLink& gl = impl_->links[l];
        const size_t at = static_cast<size_t>(l) * S1 + sample;
        ends_a[at] = w.ws->X_WL[gl.link] * gl.a_L;
        ends_b[at] = w.ws->X_WL[gl.link] * gl.b_L;
        if (k < K) {
          // The motion bound of the coming sub-step, with lever arms measured at this pose: the
          // capsule's distance from joint j's axis (largest at an end, distance to a line being
          // convex), grown by the link's whole sub-step bound, which covers how far that distance
          // can change before the next sample. Never above the pose-free bound.
          const double global = delta[static_cast<size_t>(l) * K + k] / n;
          double tight = 0;
          for (const auto& ax : gl.axes) {
            const double dq = std::abs(w.knots(ax.q_index, k + 1) - w.knots(ax.q_index, k)) / n;
            if (ax.prismatic) {
              tight += dq;
              continue;
            }
            const Pose& X_WJ = w.ws->X_WL[ax.frame];
            const Eigen::Vector3d o = X_WJ.translation(), u = X_WJ.linear() * ax.axis;
            auto lineDistance = [&](const Eigen::Vector3d& x) { return (x - o - (x - o).dot(u) * u).norm(); };
            const double arm = std::max(lineDistance(ends_a[at]), lineDistance(ends_b[at])) + gl.rho + global;
            tight += dq * arm;
          }
          w.reach[at + 1] = w.reach[at] + std::min(tight, global);
        }
      }
    }
  }
  // Culling trees: a leaf holds link l over a chunk of sub-steps [a, b]. A capsule end e(s) stays
  // within m(a, s) of e(a) and m(s, b) of e(b), where m is the motion bound, hence within
  // m(a, b) / 2 of their midpoint, and so does every point of the segment: the leaf is the capsule
  // between the midpoints with radius rho + m(a, b) / 2, and its sphere holds that capsule.
  w.chunks = std::max(1, (S1 - 1 + Sweep::Impl::kChunk - 1) / Sweep::Impl::kChunk);
  const int C = w.chunks;
  w.P = 1;
  while (w.P < C) w.P *= 2;
  const int P = w.P;
  w.spheres.assign(static_cast<size_t>(L) * 2 * P, Eigen::Vector4d(0, 0, 0, -1));
  w.cap_a.resize(static_cast<size_t>(L) * C);
  w.cap_b.resize(static_cast<size_t>(L) * C);
  w.cap_r.resize(static_cast<size_t>(L) * C);
  w.bounds.setEmpty();
  for (int l = 0; l < L; ++l) {
    Eigen::Vector4d* tree = &w.spheres[static_cast<size_t>(l) * 2 * P];
    for (int c = 0; c < C; ++c) {
      const int i0 = c * Sweep::Impl::kChunk, i1 = std::min(i0 + Sweep::Impl::kChunk, S1 - 1);
      const size_t a0 = static_cast<size_t>(l) * S1 + i0, a1 = static_cast<size_t>(l) * S1 + i1;
      const size_t leaf = static_cast<size_t>(l) * C + c;
      const Eigen::Vector3d a = (ends_a[a0] + ends_a[a1]) / 2, b = (ends_b[a0] + ends_b[a1]) / 2;
      const double r = impl_->links[l].rho + (w.reach[a1] - w.reach[a0]) / 2;
      w.cap_a[leaf] = a;
      w.cap_b[leaf] = b;
      w.cap_r[leaf] = r;
      tree[P + c].head<3>() = (a + b) / 2;
      tree[P + c].w() = (b - a).norm() / 2 + r;
    }
    for (int node = P - 1; node >= 1; --node) tree[node] = enclose(tree[2 * node], tree[2 * node + 1]);
    // Bounds from the capsule at every sample: between samples nothing moves more than 2 tol.
    const double r = impl_->links[l].rho + tol;
    for (int i = 0; i < S1; ++i) {
      for (const Eigen::Vector3d& e : {ends_a[static_cast<size_t>(l) * S1 + i], ends_b[static_cast<size_t>(l) * S1 + i]}) {
        w.bounds.extend(Eigen::Vector3d(e.array() - r));
        w.bounds.extend(Eigen::Vector3d(e.array() + r));
      }
    }
  }
}

}  // namespace swept
