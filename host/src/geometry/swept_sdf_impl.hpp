#pragma once
// SweptSdf's private data: the element and link tables of a SweptSdf and the tabulated motion of a
// Sweep (swept/swept_sdf.hpp says what the value is and how it is searched). Included only by
// swept_sdf.cpp (construction of the SweptSdf, queries) and swept_sdf_prepare.cpp (a Sweep's
// construction).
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

// Search counters for profiling (compile with -DSWEPT_SDF_STATS; defined in swept_sdf.cpp);
// compiled out otherwise.
#ifdef SWEPT_SDF_STATS
extern long g_link_evals, g_leaves, g_s_evals, g_nodes, g_decide_queries, g_decide_evals, g_value_queries;
#define STAT(x) ++(x)
#else
#define STAT(x) (void)0
#endif

// What SweptSdf and its Sweeps hold, shared by the construction of a Sweep (swept_sdf_prepare.cpp)
// and its queries (swept_sdf.cpp).
namespace sdf_detail {

enum class Kind { Box, Cylinder, Sphere, Mesh };

struct Element {
  Kind kind = Kind::Sphere;
  Eigen::Vector3d param = Eigen::Vector3d::Zero();  // box: half sizes; cylinder: (r, half length); sphere: (r)
  std::shared_ptr<const MeshSdf> mesh;
  Pose X_LG = Pose::Identity();
  Eigen::Matrix<double, 3, 4> X_GL = Eigen::Matrix<double, 3, 4>::Zero();  // link frame -> element frame
  int link = -1;
  bool in_link_frame = false;  // a mesh kept in its link's frame (X_LG the identity)
};

// World -> link frame at one sample, in float, 48 bytes: the pose table is the hot data of every
// query and must stay small (float rounding is ~0.1 um at 1 m). (Padded to a 64-byte cache line,
// swept-gen of 8 motions, three interleaved rounds pinned: the KR6 90.3-90.5k against 90.9-91.5k
// labels/s, kr6r900_mesh 45.7-46.1k against 46.1-47.0k; the datasets byte for byte the same.)
struct alignas(16) LinkPoseF {
  float r[9];  // row-major rotation R_LW
  float t[3];  // p_L = R_LW p_W + t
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
  bool has_mesh = false;              // some element a mesh
  bool meshes_in_link_frame = false;  // every element a mesh kept in the link's frame
  MeshSdfGroup meshes;                // those meshes' bounds side by side, where they are at most kMax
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

// The index of the smallest of lb[from .. count): a link's meshes are measured in the order of
// their bounds, one selection step at a time (they are few, and most samples stop at the first).
inline int smallestFrom(const double* lb, int from, int count) {
  int at = from;
  for (int i = from + 1; i < count; ++i)
    if (lb[i] < lb[at]) at = i;
  return at;
}

// Smallest sphere holding spheres a and b (x, y, z, r).
inline Eigen::Vector4d enclose(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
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

inline Transform34 inverseOf(const Pose& X_WG) {
  Transform34 M;
  M.leftCols<3>() = X_WG.linear().transpose();
  M.col(3) = -(X_WG.linear().transpose() * X_WG.translation());
  return M;
}

}  // namespace sdf_detail

using sdf_detail::Element;
using sdf_detail::GeoLink;
using sdf_detail::Kind;
using sdf_detail::LinkPoseF;
using sdf_detail::Transform34;
using sdf_detail::elementDistance;
using sdf_detail::enclose;
using sdf_detail::inverseOf;
using sdf_detail::smallestFrom;

struct SweptSdf::Impl {
  const RobotModel* model = nullptr;
  double tolerance = 5e-4;
  std::vector<Element> elements;  // grouped by GeoLink
  std::vector<GeoLink> links;
  bool has_meshes = false;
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
  // Per link: whether it does not move at all over the motion (its motion bound is 0 throughout:
  // a robot's base, or a link none of whose joints moves in this motion). Its distance is then
  // the same at every sample, and a query measures it once, at sample 0, instead of searching its
  // tree (kr6r900_mesh's swept-gen, 8 motions: the base's 0.91 M link samples and 0.17 M exact
  // searches).
  std::vector<char> still;
  // For the point's own motion bound (pointMotion): per sample, the summed joint travel
  // travel[sample * dof + j] = sum of |dq_j| over the sub-steps before it (rad or m), and every
  // joint's axis in W at that sample (its child link's origin and the unit axis), in float, kAxes
  // joints side by side, so that the distances of p from all of them are taken at once.
  static constexpr int kAxes = 8;
  struct alignas(32) AxesW {
    float ox[kAxes], oy[kAxes], oz[kAxes], ux[kAxes], uy[kAxes], uz[kAxes];
  };
  int dof = 0, axis_blocks = 0;  // axis_blocks = ceil(dof / kAxes)
  std::vector<double> travel;    // S1 x dof
  std::vector<AxesW> axes_W;     // S1 x axis_blocks (unused lanes: o = u = 0)
  std::vector<Eigen::Vector4d> spheres;   // L x 2P: heap-ordered sphere tree, node 1 is the root
  // L x chunks: the capsule at the midpoints of the chunk's end poses, radius grown by half the
  // chunk's motion bound: any point of the link at any s of the chunk lies within it.
  std::vector<Eigen::Vector3d> cap_a, cap_b;
  std::vector<double> cap_r;
  Eigen::AlignedBox3d bounds;
  std::optional<FkWorkspace> ws;          // for prepare only

  // Leaves of 256 sub-steps rather than 128: fewer leaf visits, each of which measures its two
  // ends (swept-gen, 8 motions, interleaved runs: the KR6 80.9-83.3k -> 84.8-87.2k labels/s, five
  // runs; kr6r900_mesh 35.4-36.5k -> 35.1-37.9k, three; leaves of 64: 71-72k and 31-32k; of 512:
  // the KR6 84.3-86.5k against 84.6-86.1k, kr6r900_mesh 34.0-35.1k against 36.0-36.2k).
  static constexpr int kChunk = kLeafSteps;
  // A query's hints per mesh element e: the triangle its last search found nearest at [e], the
  // hull vertex its last support bound ended at at [kHintStride + e], the triangle its last seed
  // bound found at [2 kHintStride + e].
  static constexpr int kHintStride = 64;

  // The link's signed distance at a sample when it may be below `cutoff`. Otherwise, with *exact
  // false, a lower bound of it that is >= cutoff: mesh elements answer from their grid bound
  // without a tree search when that bound cannot go below the cutoff (or below an element
  // already measured), which is what keeps mesh robots near primitive speed.
  // `hints` (the query's, or null; kHintStride): the triangle each mesh last found nearest in this
  // query, where its next search starts (MeshSdf::signedDistanceFrom), the hull vertex where
  // its last support bound ended (MeshSdfGroup::lowerBounds), and the triangle of its last seed
  // bound, tried alone before the next one.
  double linkAt(int slot, int sample, const Eigen::Vector3d& p, double cutoff, bool* exact, int* hints) const {
    return sdf->links[slot].meshes_in_link_frame ? linkAtIn<true>(slot, sample, p, cutoff, exact, hints)
                                                 : linkAtIn<false>(slot, sample, p, cutoff, exact, hints);
  }
  // kLinkFrame: every element of the link is a mesh kept in the link's frame, so none is
  // transformed. (A test per element instead made the primitive KR6's swept-gen 6 % slower.)
  template <bool kLinkFrame>
  double linkAtIn(int slot, int sample, const Eigen::Vector3d& p, double cutoff, bool* exact, int* hints) const {
    STAT(g_link_evals);
    const GeoLink& gl = sdf->links[slot];
    double best = std::numeric_limits<double>::infinity(), bound = best;
    const LinkPoseF& X = X_LW[static_cast<size_t>(slot) * S1 + sample];
    const float x = static_cast<float>(p.x()), y = static_cast<float>(p.y()), z = static_cast<float>(p.z());
    const Eigen::Vector3d p_L(X.r[0] * x + X.r[1] * y + X.r[2] * z + X.t[0], X.r[3] * x + X.r[4] * y + X.r[5] * z + X.t[1],
                              X.r[6] * x + X.r[7] * y + X.r[8] * z + X.t[2]);
    // Primitives first (exact and cheap), then meshes in the order of their grid bounds, each
    // searched only while its bound is below the cutoff and below the link's best so far.
    // (The link's capsule used to answer first where it alone reached the cutoff: it is cheaper
    // than the meshes' bounds but centimetres looser, and the bisection bounds its spans from the
    // values it is given, so it then measured more samples: 57.5 M link samples and 6.8 M exact
    // searches for kr6r900_mesh's 8 motions, against 45.5 M and 6.1 M without it; 8.6 -> 8.2 s.)
    constexpr int kMaxMeshes = 16;
    int mesh_count = 0;
    std::array<double, kMaxMeshes> mesh_lb;
    std::array<int, kMaxMeshes> mesh_element;
    // Each mesh's point in its own frame; with kLinkFrame every one is p_L itself, and none is
    // stored.
    std::array<Eigen::Vector3d, kLinkFrame ? 1 : kMaxMeshes> mesh_p;
    auto pointOf = [&](int i) -> const Eigen::Vector3d& {
      if constexpr (kLinkFrame) {
        return p_L;
      } else {
        return mesh_p[i];
      }
    };
    // A mesh whose bound comes within half the tolerance above the cut-off is measured all the
    // same: the bisection would nearly always ask for that sample's value again (at a span of one
    // step, or once the best has come down), and a second visit repeats every bound of the link.
    // kr6r900_mesh's swept-gen (8 motions; batches of three or four runs, each interleaved with
    // the build measuring only below the cut-off, 6.2-6.3 s): 5.91-5.97 s from 0.25 mm above it,
    // 5.91-5.94 s from 0.35 mm, 6.12-6.23 s from 0.5 mm, 6.61-6.67 s from 1 mm; half the query's
    // own tolerance instead (1 mm for the surface's 2 mm) 6.01 s.
    const double eager = 0.5 * sdf->tolerance;
    const bool grouped = kLinkFrame && gl.meshes.size() > 0;
    if (grouped) {
      // All the link's meshes, in its frame, at once. A mesh whose bound is its distance itself
      // (far off, at a hull vertex: MeshSdfGroup::lowerBounds) is measured without a search.
      // (kr6r900_mesh's swept-gen, 8 motions, four interleaved runs: 43.3-43.4k -> 43.6-43.8k
      // labels/s.)
      bool exact_lane[MeshSdfGroup::kMax];
      gl.meshes.lowerBounds(p_L, cutoff, mesh_lb.data(), hints ? &hints[kHintStride + gl.first_element] : nullptr,
                            exact_lane);
      // Most samples end here: no bound is a value and the smallest is at or above the cut-off
      // plus the eager margin, so none is measured and the smallest bound is the answer (what the
      // selection below gives, without its bookkeeping: kr6r900_mesh's swept-gen, 8 motions, four
      // interleaved rounds pinned, 45.4-45.7k -> 46.6-46.9k labels/s, the dataset byte for byte
      // the same).
      double lowest = mesh_lb[0];
      bool any_exact = exact_lane[0];
      for (int i = 1; i < gl.element_count; ++i) {
        lowest = std::min(lowest, mesh_lb[i]);
        any_exact = any_exact || exact_lane[i];
      }
      if (!any_exact && lowest >= cutoff + eager) {
        *exact = false;
        return lowest;
      }
      for (int i = 0; i < gl.element_count; ++i) {
        if (exact_lane[i]) {
          best = std::min(best, mesh_lb[i]);
        } else {
          mesh_lb[mesh_count] = mesh_lb[i];
          mesh_element[mesh_count++] = gl.first_element + i;
        }
      }
    }
    for (int e = gl.first_element; !grouped && e < gl.first_element + gl.element_count; ++e) {
      const Element& el = sdf->elements[e];
      Eigen::Vector3d p_G;
      if constexpr (kLinkFrame) {
        p_G = p_L;
      } else {
        p_G = el.X_GL.leftCols<3>() * p_L + el.X_GL.col(3);
      }
      if (el.kind != Kind::Mesh) {
        best = std::min(best, elementDistance(el, p_G));
      } else if (mesh_count < kMaxMeshes) {
        mesh_lb[mesh_count] = el.mesh->lowerBound(p_G, cutoff);
        mesh_element[mesh_count] = e;
        if constexpr (!kLinkFrame) mesh_p[mesh_count] = p_G;
        ++mesh_count;
      } else {
        bool measured = true;
        const double v = el.mesh->signedDistance(p_G, std::min(cutoff, best), &measured);
        if (measured) best = std::min(best, v);
        else bound = std::min(bound, v);
      }
    }
    for (int done = 0; done < mesh_count; ++done) {
      const int next = smallestFrom(mesh_lb.data(), done, mesh_count);
      std::swap(mesh_lb[done], mesh_lb[next]);
      std::swap(mesh_element[done], mesh_element[next]);
      if constexpr (!kLinkFrame) std::swap(mesh_p[done], mesh_p[next]);
      const double cut = std::min(cutoff, best);
      if (mesh_lb[done] >= std::min(cutoff + eager, best)) {  // (none can beat the best itself)
        bound = std::min(bound, mesh_lb[done]);  // the smallest bound left: the others are above it
        break;
      }
      const MeshSdf& mesh = *sdf->elements[mesh_element[done]].mesh;
      // Inside, the grid bound is loose by up to two node spacings, while minus the distance to
      // the seed triangle is nearly always the value itself: a point no deeper here than the
      // cut-off needs no tree search. Only a cut-off <= 0 can be met by minus a distance; above
      // zero the seed bound's eight triangle tests would be spent for nothing (7 % of swept-gen's
      // time on kr6r900_mesh), and the search starts from the grid node's triangle instead.
      // The triangle of this mesh's last seed bound in the query comes first, alone: the point has
      // moved a millimetre or so in the link's frame since, and that one triangle nearly always still
      // settles the sample (one distance in double against the seed bound's 1 to 3 leaves of 16;
      // kr6r900_mesh's swept-gen, 8 motions, six interleaved runs: 38.7-40.6k -> 40.7-42.3k
      // labels/s).
      int seed_triangle = -1;
      if (cut <= 0) {
        int* const last = hints ? &hints[2 * kHintStride + mesh_element[done]] : nullptr;
        if (last && *last >= 0) {
          const double near = -mesh.triangleDistance(pointOf(done), *last);
          if (near >= cut) {
            bound = std::min(bound, near);
            continue;
          }
        }
        const double seed = -mesh.seedBound(pointOf(done), &seed_triangle);
        if (last) *last = seed_triangle;
        if (seed >= cut) {
          bound = std::min(bound, seed);
          continue;
        }
      }
      best = std::min(best, mesh.signedDistanceFrom(pointOf(done), seed_triangle,
                                                    hints ? &hints[mesh_element[done]] : nullptr));
    }
    *exact = best <= bound;
    return std::min(best, bound);
  }

  // A certified upper bound of the link's signed distance at a sample, cheap: primitives exactly,
  // meshes by the distance to their seed triangle (MeshSdf::seedBound).
  double linkUpper(int slot, int sample, const Eigen::Vector3d& p) const {
    const GeoLink& gl = sdf->links[slot];
    const LinkPoseF& X = X_LW[static_cast<size_t>(slot) * S1 + sample];
    const float x = static_cast<float>(p.x()), y = static_cast<float>(p.y()), z = static_cast<float>(p.z());
    const Eigen::Vector3d p_L(X.r[0] * x + X.r[1] * y + X.r[2] * z + X.t[0], X.r[3] * x + X.r[4] * y + X.r[5] * z + X.t[1],
                              X.r[6] * x + X.r[7] * y + X.r[8] * z + X.t[2]);
    double best = std::numeric_limits<double>::infinity();
    for (int e = gl.first_element; e < gl.first_element + gl.element_count; ++e) {
      const Element& el = sdf->elements[e];
      const Eigen::Vector3d p_G = el.X_GL.leftCols<3>() * p_L + el.X_GL.col(3);
      best = std::min(best, el.kind == Kind::Mesh ? el.mesh->seedBound(p_G) : elementDistance(el, p_G));
    }
    return best;
  }

  // The link's distance at an arbitrary s (forward kinematics on the spot; only needed to settle
  // the sign within a tolerance of the surface). `ws` and `q` are the caller's scratch for the
  // model (the model-plus-workspace rule: no hidden per-thread state). `hints` (the query's, or
  // null): per mesh element, the triangle its last search found nearest, where the next starts.
  // A mesh is searched only where its grid bound is below the link's best so far: the minimum is
  // the same. (kr6r900_mesh's swept-gen, 8 motions: its 179,005 calls took 0.161 s with every mesh
  // searched from its grid node's triangle, 0.103 s so.)
  double linkAtS(int slot, double s, const Eigen::Vector3d& p, FkWorkspace& ws, Eigen::VectorXd& q, int* hints) const {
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
    // Primitives first; then meshes by their grid bounds, each searched only while its bound is
    // below the best so far.
    constexpr int kMaxMeshes = 16;
    std::array<double, kMaxMeshes> mesh_lb;
    std::array<int, kMaxMeshes> mesh_element;
    std::array<Eigen::Vector3d, kMaxMeshes> mesh_p;
    int mesh_count = 0;
    for (int e = gl.first_element; e < gl.first_element + gl.element_count; ++e) {
      const Element& el = sdf->elements[e];
      const Pose X_WG = ws.X_WL[el.link] * el.X_LG;
      const Eigen::Vector3d p_G = X_WG.inverse() * p;
      if (el.kind != Kind::Mesh) {
        best = std::min(best, elementDistance(el, p_G));
      } else if (mesh_count < kMaxMeshes) {
        mesh_lb[mesh_count] = el.mesh->lowerBound(p_G);
        mesh_element[mesh_count] = e;
        mesh_p[mesh_count++] = p_G;
      } else {
        best = std::min(best, el.mesh->signedDistanceFrom(p_G, -1, hints ? &hints[e] : nullptr));
      }
    }
    for (int done = 0; done < mesh_count; ++done) {
      const int next = smallestFrom(mesh_lb.data(), done, mesh_count);
      std::swap(mesh_lb[done], mesh_lb[next]);
      std::swap(mesh_element[done], mesh_element[next]);
      std::swap(mesh_p[done], mesh_p[next]);
      if (mesh_lb[done] >= best) break;  // (the others' bounds are above it)
      const int e = mesh_element[done];
      best = std::min(best, sdf->elements[e].mesh->signedDistanceFrom(mesh_p[done], -1, hints ? &hints[e] : nullptr));
    }
    return best;
  }

  double leafBound(int slot, int c, const Eigen::Vector3d& p) const;

  // The point's own motion bound over a span of a leaf. `reach` bounds how far any point of the
  // link's geometry moves; what the bisection needs is how far the query point moves in the link's
  // frame, |p_L(s) - p_L(a)|, whose speed is that of the link-fixed point at p: at most
  // sum_j |dq_j/ds| D_j(s), D_j the distance of p from joint j's axis (1 for a prismatic joint).
  // Near the link (where the bisection refines) that is far below the geometry's lever arms when
  // p lies nearer a joint's axis than the link's far end: kr6r900_mesh's swept-gen (8 motions)
  // took 36.1 M link samples and 3.81 M exact mesh searches with `reach` alone, 28.6 M and 3.02 M
  // with this as well for spans of a quarter leaf or less (27.0 M and 3.00 M for every span; the
  // KR6, were it taken for its primitives, 32.2 M -> 24.3 M).
  // Why it holds: D_j(s) is the distance of p from a line fixed in joint j's child frame, so it
  // changes no faster than p moves in that frame, whose speed is a part of the sum above; so
  // D_j(s) <= D_j(s0) + M(s0, s), M the integral of the sum. Over a part [s0, s1] then
  // M <= A / (1 - B), A = sum_j T_j D_j(s0), B = sum_j T_j over revolute joints (T_j the joint's
  // travel over the part; likewise from s1), and every D_j(s) in the part is at most
  // (D_j(s0) + D_j(s1) + M) / 2: the lever `lever[j]` of the part. A span [a, b] inside it moves p
  // by at most sum_j T_j(a, b) lever[j]. Parts: the leaf, and its quarters (kPart sub-steps) for
  // spans that fit in one, measured once per leaf and query when a span first needs them.
  // (Tried: the distances shared by the parts, the links and neighbouring leaves that meet at a
  // sample, and a constant bound per sub-step where the joints' rates are: the KR6's swept-gen
  // 3-4 % slower, three runs each, for the same link samples.)
  struct PointLevers {
    static constexpr int kPart = kChunk / 4, kParts = kChunk / kPart, kMaxAxes = 12;
    static_assert(kChunk % kPart == 0 && kParts < 31, "a leaf is whole parts, and they fit in the masks below");
    double lever[kParts + 1][kMaxAxes];  // [0, kParts): the leaf's parts, [kParts]: the whole leaf
    unsigned made = 0;          // bit k: lever[k] measured
    unsigned none = 0;          // bit k: that part has no bound (too much rotation in it)
  };
  double pointMotion(int slot, int leaf_a, int leaf_b, int a, int b, const Eigen::Vector3d& p, PointLevers& levers) const;
  // p's distance from the axes of joints kAxes * block .. + kAxes - 1 at a sample (m, rounded up).
  void axisDistances(int sample, int block, const Eigen::Vector3d& p, float* out) const;
  // With decide_at set, answers only whether f > decide_at: the search prunes at decide_at and
  // stops at the first value <= decide_at, which it returns.
  // `warm` (value queries): where to measure first, and where the minimum was found, on return.
  double query(const Eigen::Vector3d& p, double tol, bool refine_sign, double decide_at = HUGE_VAL,
               WarmStart* warm = nullptr, double beyond = HUGE_VAL) const;
};

}  // namespace swept
