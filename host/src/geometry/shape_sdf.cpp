#include "swept/shape_sdf.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <numeric>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>
#ifdef __AVX__
#include <immintrin.h>
#endif

#include "mesh_edges.hpp"
#include "swept/error.hpp"

namespace swept {

// Counters for profiling (compile with -DSWEPT_SDF_STATS; bench/micro/ground_truth.cpp reports
// them): grid lower bounds, exact searches, the tree nodes and leaves they visit and the
// triangles they measure in double, seed bounds and their leaves. Plain globals, so counts are
// only right in single-threaded runs.
// Compiled out otherwise.
#ifdef SWEPT_SDF_STATS
long g_mesh_leaves = 0, g_mesh_exact = 0, g_mesh_bounded = 0, g_mesh_tris = 0, g_mesh_nodes = 0, g_mesh_seed = 0, g_mesh_seed_leaves = 0;
#define MESH_STAT(x) ++(x)
#else
#define MESH_STAT(x) (void)0
#endif

double signedDistance(const Box& box, const Eigen::Vector3d& p_GQ) {
  const Eigen::Vector3d q = p_GQ.cwiseAbs() - box.size / 2;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

double signedDistance(const Cylinder& cylinder, const Eigen::Vector3d& p_GQ) {
  const double dr = std::hypot(p_GQ.x(), p_GQ.y()) - cylinder.radius;
  const double dz = std::abs(p_GQ.z()) - cylinder.length / 2;
  return std::hypot(std::max(dr, 0.0), std::max(dz, 0.0)) + std::min(std::max(dr, dz), 0.0);
}

double signedDistance(const Sphere& sphere, const Eigen::Vector3d& p_GQ) { return p_GQ.norm() - sphere.radius; }

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c, int* feature) {
  int f = 6;
  Eigen::Vector3d result;
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    f = 0;
    result = a;
  } else {
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) {
      f = 1;
      result = b;
    } else {
      const double vc = d1 * d4 - d3 * d2;
      if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        f = 3;
        result = a + (d1 / (d1 - d3)) * ab;
      } else {
        const Eigen::Vector3d cp = p - c;
        const double d5 = ab.dot(cp), d6 = ac.dot(cp);
        if (d6 >= 0 && d5 <= d6) {
          f = 2;
          result = c;
        } else {
          const double vb = d5 * d2 - d1 * d6;
          if (vb <= 0 && d2 >= 0 && d6 <= 0) {
            f = 5;
            result = a + (d2 / (d2 - d6)) * ac;
          } else {
            const double va = d3 * d6 - d5 * d4;
            if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
              f = 4;
              result = b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
            } else {
              const double denom = 1.0 / (va + vb + vc);
              result = a + ab * (vb * denom) + ac * (vc * denom);
            }
          }
        }
      }
    }
  }
  if (feature) *feature = f;
  return result;
}

// ---------------------------------------------------------------------------------------------
// MeshSdf: an AABB tree over the triangles (median split on the longest axis, leaves of up to 16,
// searched 16 at a time)
// and per-triangle pseudonormals for its 3 vertices, 3 edges and face.

struct MeshSdf::Impl {
  struct Node {
    Eigen::AlignedBox3d box;
    int left = -1, right = -1;  // children, or -1 for a leaf
    int first = 0, count = 0;   // triangles order[first .. first + count) of a leaf
  };
  // The tree as searched: 32 bytes a node, boxes in float rounded outwards (so they still hold
  // their triangles), children or (for a leaf, b < 0) Leaf a of -b triangles. The search is bound
  // by memory traffic, so the hot data is kept small.
  struct FlatNode {
    float lo[3], hi[3];
    int32_t a, b;
    double squaredExteriorDistance(const Eigen::Vector3d& p) const {
      double sum = 0;
      for (int k = 0; k < 3; ++k) {
        const double d = std::max(std::max(lo[k] - p[k], p[k] - hi[k]), 0.0);
        sum += d * d;
      }
      return sum;
    }
  };
  struct Tri {
    Eigen::Vector3d a, b, c;
  };
  // A leaf's triangles, kLanes of them side by side (structure of arrays), for a squared distance
  // to all of them at once in float SIMD. The float value only picks candidates: a triangle whose
  // float distance comes within candidateBelow()'s margin of the best so far is measured in double
  // (closestPointOnTriangle), and only double values are compared and returned, so the search
  // gives what a double search gives. Coordinates are relative to the leaf's own centre, which
  // keeps the float rounding proportional to the leaf's size and the point's distance.
  // Written by hand (GCC vector extensions) because no packaged library offers a batched
  // point-triangle distance; it compiles to whatever SIMD width the target has.
  static constexpr int kLanes = 16;
  using VecF = float __attribute__((vector_size(4 * kLanes)));
  struct Leaf {
    VecF ax, ay, az;        // vertex a, relative to the centre
    VecF e0x, e0y, e0z;     // b - a
    VecF e1x, e1y, e1z;     // c - a
    VecF nx, ny, nz;        // (b - a) x (c - a)
    VecF inn;               // 1 / |n|^2, 0 for a degenerate triangle (it is then only its edges)
    VecF il0, il1, il2;     // 1 / |edge|^2 of ab, ac, bc (0 for a zero-length edge)
    double cx = 0, cy = 0, cz = 0;
    int32_t tri[kLanes];    // tree-order triangle per lane; unused lanes repeat the last one
  };
  MeshPtr mesh;
  // The vertices' box, its centre and its half diagonal: no vertex, and no coordinate of a
  // leaf's box, is farther from the centre. The float tables (leaf boxes, far-field planes) are
  // relative to it, and their rounding margins scale with it.
  Eigen::AlignedBox3d vertex_box;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double extent = 0;
  std::vector<Tri> tris;  // in tree order
  std::vector<Leaf> leaves;
  std::vector<int32_t> tri_leaf;  // the leaf of every tree-order triangle
  double leaf_radius = 0;  // the largest distance of a leaf's vertex from its centre
  // Pseudonormals per triangle, indexed like closestPointOnTriangle's feature: vertices a, b, c;
  // edges ab, bc, ca; face. Read once per query, for the closest feature's sign.
  std::vector<std::array<Eigen::Vector3d, 7>> pseudo;
  std::vector<Node> nodes;  // as built
  std::vector<FlatNode> flat;
  // The grid: at nodes origin + h (i, j, k), x fastest, the exact signed distance and the
  // triangle (tree order) that attains it. Its box is the mesh's grown by 1.5 h, so the mesh lies
  // strictly inside.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero(), far = Eigen::Vector3d::Zero();
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  double h = 0, inv_h = 0;
  struct GridNode {
    float g;        // the exact signed distance, rounded
    int32_t facet;  // the hull facet whose plane lies farthest below the node, or -1
  };
  std::vector<GridNode> grid;      // the hot part: read by every bound
  std::vector<int32_t> grid_tri;   // read only to seed a search
  // Slack for the float rounding of grid values (|g| < 10 m: below 1e-6 m).
  static constexpr double kGridSlack = 1e-6;

  // The planes of the convex hull's facets (n.x <= o for every mesh point): any of them bounds
  // the distance from below. Each grid node records the one farthest below it (GridNode::facet),
  // the plane that bounds most tightly near it.
  std::vector<Eigen::Vector4d> planes;  // (n, o)

  // The far field, for points beyond the grid's box, where the facet of the box node nearest to
  // p is seldom the one facing p:
  // - a polytope around the mesh with kDop normals, each plane as far out as the farthest vertex,
  //   so any of them bounds the distance from below. The normals are the hull's facets' by falling
  //   area, kept a spread apart (flat faces first, then the rounded edges between them), and
  //   Fibonacci-sphere directions where the hull has too few. All 128 are tested at once (16 to a
  //   vector, in float, relative to `centre`). On upper_arm.stl, points 3-10 cm off: 0.57 mm
  //   below the truth on average, against 2.45 mm for the node's facet and the cube map.
  // - then, where that still falls short of what is asked, the cube map: per cell of directions
  //   from `centre`, the few hull facets that face that way (tight for points far off, whose
  //   direction from the centre is the direction to their nearest point).
  static constexpr int kDop = 128;
  std::vector<VecF> dop;  // kDop / 16 blocks of u.x, u.y, u.z, o (relative to `centre`)
  void buildDop(std::vector<std::pair<double, Eigen::Vector3d>> facets) {
    dop.assign(4 * (kDop / kLanes), VecF{});
    // Normals: the hull's facets by falling area, each at least `spread` from those taken (flat
    // faces first, then the rounded edges between them), widened until kDop cover them all;
    // Fibonacci-sphere directions fill what is left.
    std::sort(facets.begin(), facets.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    std::vector<Eigen::Vector3d> dirs;
    for (double spread = 0.02;; spread *= 1.25) {
      dirs.clear();
      const double cos_spread = std::cos(spread);
      for (const auto& f : facets) {
        bool near = false;
        for (const auto& d : dirs) near = near || d.dot(f.second) > cos_spread;
        if (!near) dirs.push_back(f.second);
        if (static_cast<int>(dirs.size()) > kDop) break;
      }
      if (static_cast<int>(dirs.size()) <= kDop) break;
    }
    const double golden = M_PI * (3 - std::sqrt(5.0));
    for (int i = 0; static_cast<int>(dirs.size()) < kDop; ++i) {
      const double z = 1 - (i + 0.5) * 2.0 / kDop, r = std::sqrt(1 - z * z);
      dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
    }
    for (int i = 0; i < kDop; ++i) {
      const Eigen::Vector3f uf = dirs[i].cast<float>();
      double o = -HUGE_VAL;
      // The offset is taken with the float normal, so that the plane used is exactly this one.
      for (const auto& v : mesh->vertices) o = std::max(o, uf.cast<double>().dot(v - centre));
      for (int a = 0; a < 3; ++a) dop[4 * (i / kLanes) + a][i % kLanes] = uf[a];
      dop[4 * (i / kLanes) + 3][i % kLanes] = std::nextafter(static_cast<float>(o), HUGE_VALF);
    }
  }
  double dopBound(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d q = p - centre;
    const float px = static_cast<float>(q.x()), py = static_cast<float>(q.y()), pz = static_cast<float>(q.z());
    const VecF* b = dop.data();
    VecF best = b[0] * px + b[1] * py + b[2] * pz - b[3];
    for (int k = 1; k < kDop / kLanes; ++k) {
      b += 4;
      const VecF v = b[0] * px + b[1] * py + b[2] * pz - b[3];
      best = v > best ? v : best;
    }
    // Float error: q rounded once (2^-24 |q|_1), |u| within 1e-7 of 1, about six roundings of
    // terms below |q|_1 + extent: under 5e-7 (|q|_1 + extent), which the margin doubles.
    const double margin = 1e-6 * (q.lpNorm<1>() + extent) + 1e-9;
    return static_cast<double>(-horizontalMin(-best)) - margin;
  }
  // Where a median split of `count` items (more than kLanes) puts its first part: whole runs of
  // kLanes on the left, so that every run but the last is full (the tree's leaves, the hull's
  // vertex groups).
  static int leftOfSplit(int count) {
    const int blocks = (count + kLanes - 1) / kLanes;
    return kLanes * ((blocks + 1) / 2) < count ? kLanes * ((blocks + 1) / 2) : kLanes * (blocks / 2);
  }

  // The support bound: for any unit u, every mesh point x has u.x <= h(u), the largest u.v over
  // the hull's vertices, so |p - x| >= u.p - h(u). With u the direction to p from a hull vertex v,
  // and v the highest vertex along u, the bound is u.(p - v) = |p - v|, the distance to the hull:
  // that is where p's nearest hull point is v itself, which far off is the common case on a
  // rounded corner or edge (the polytope's fixed normals fall short there by |p - x| (1 - cos a),
  // a the angle to the nearest normal: millimetres at 30 cm). v: the caller's (the vertex a bound
  // of a nearby point ended at) or the nearest vertex of the group of kLanes hull vertices whose
  // centre is nearest; then a climb along the hull's edges, at most kClimb, each to the neighbour
  // proven highest along u, until no neighbour may be higher: a convex polytope lies in the cone
  // of its edges at any vertex, so that vertex is the highest of all. Where the climb does not
  // end so (a face or edge region, or a flat neighbour) there is no bound. Taken only beyond
  // kSupportBeyond of the grid's box: nearer, the nearest hull point is seldom a vertex, and the
  // climbs cost what they saved (kr6r900_mesh's swept-gen, 8 motions: from beyond 5 cm
  // 5.15-5.21 s, 10 cm 5.12-5.14, 20 cm 5.09-5.11, 30 cm 5.08-5.09; without it 5.28-5.36).
  struct SupportGroups {
    std::vector<VecF> centre;  // blocks of kLanes groups: centre x, y, z (unused lanes at infinity)
    std::vector<VecF> points;  // per group: x, y, z of its kLanes vertices (unused lanes repeat one)
    std::vector<std::array<int32_t, kLanes>> index;  // per group: each lane's hull vertex
  } support;
  std::vector<Eigen::Vector3d> hull_v;         // the hull's vertices, relative to `centre`
  std::vector<int32_t> hull_adj_at, hull_adj;  // vertex i's neighbours: hull_adj[at[i] .. at[i + 1])
  double hull_slack = 0;  // how far a mesh vertex may lie beyond the hull of qhull's vertices (m)
  static constexpr int kClimb = 3;
  static constexpr double kSupportBeyond = 0.2;  // m beyond the grid's box

  // `vertex` (or null): where the climb starts (-1 or out of range: anywhere) and, on return,
  // where it ended. `exact` (or null): set where the bound is the mesh's distance itself (below).
  double supportBound(const Eigen::Vector3d& p, int* vertex, bool* exact) const {
    if (hull_v.empty()) return -HUGE_VAL;
    const Eigen::Vector3d q = p - centre;
    if (vertex && *vertex >= 0 && *vertex < static_cast<int>(hull_v.size())) return supportFrom(q, *vertex, vertex, exact);
    using VecI = int32_t __attribute__((vector_size(4 * kLanes)));
    VecI lane_index;
    for (int k = 0; k < kLanes; ++k) lane_index[k] = k;
    const float px = static_cast<float>(q.x()), py = static_cast<float>(q.y()), pz = static_cast<float>(q.z());
    const int blocks = static_cast<int>(support.centre.size() / 3);
    VecF near_d = VecF{} + HUGE_VALF;
    VecI near_g = lane_index;
    for (int b = 0; b < blocks; ++b) {
      const VecF* g = &support.centre[3 * static_cast<size_t>(b)];
      const VecF dx = px - g[0], dy = py - g[1], dz = pz - g[2];
      const VecF d = dx * dx + dy * dy + dz * dz;
      const auto nearer = d < near_d;
      near_d = nearer ? d : near_d;
      near_g = nearer ? lane_index + b * kLanes : near_g;
    }
    // Float picks only the start; the bound is proven in double below. (A point too far off for
    // float has every distance infinite: lane 0, and a group that exists.)
    auto lowestLane = [](const VecF& v) {
      const uint32_t lowest = lanesBelow(v, std::nextafter(horizontalMin(v), HUGE_VALF));
      return lowest != 0 ? __builtin_ctz(lowest) : 0;
    };
    const int group = std::min(near_g[lowestLane(near_d)], static_cast<int>(support.index.size()) - 1);
    const VecF* w = &support.points[3 * static_cast<size_t>(group)];
    const VecF dx = px - w[0], dy = py - w[1], dz = pz - w[2];
    return supportFrom(q, support.index[static_cast<size_t>(group)][lowestLane(dx * dx + dy * dy + dz * dz)], vertex, exact);
  }

  // The support bound from hull vertex `at`, q = p - centre.
  double supportFrom(const Eigen::Vector3d& q, int at, int* vertex, bool* exact) const {
    const Eigen::Vector3d dir = q - hull_v[static_cast<size_t>(at)];
    if (!(dir.squaredNorm() > 0)) return -HUGE_VAL;
    const Eigen::Vector3d u = dir.normalized();
    // A neighbour w is proven lower where u.w - u.v comes out below -2e-15 extent, proven higher
    // where above +2e-15 extent: the rounding of the two products is under that (|w|, |v| <= extent).
    const double proof = 2e-15 * extent;
    double h = u.dot(hull_v[static_cast<size_t>(at)]);
    bool highest = false;
    const int start = at;
    for (int step = 0; step < kClimb && !highest; ++step) {
      int higher = -1;
      double top = h;
      highest = true;
      for (int32_t k = hull_adj_at[static_cast<size_t>(at)]; k < hull_adj_at[static_cast<size_t>(at) + 1]; ++k) {
        const int32_t n = hull_adj[static_cast<size_t>(k)];
        const double v = u.dot(hull_v[static_cast<size_t>(n)]);
        if (v - h >= -proof) highest = false;
        if (v - h > proof && v > top) {
          top = v;
          higher = n;
        }
      }
      if (highest || higher < 0) break;  // (none proven higher: a flat neighbour)
      at = higher;
      h = top;
    }
    if (vertex) *vertex = at;
    if (!highest) return -HUGE_VAL;
    // The rounding of u.q and of h (under 1e-15 of |q|_1 and of extent), and the mesh's vertices
    // beyond qhull's hull.
    const double margin = 1e-14 * (extent + q.lpNorm<1>()) + 1e-12 + hull_slack;
    // Where the vertex is also the highest along its own direction to p (so wherever the climb
    // did not move), no hull point lies beyond the plane through it normal to p - v: it is p's
    // nearest hull point. It is a vertex of the mesh, so |p - v| is then the mesh's distance
    // itself (*exact), not only a bound. (After a climb, u is the start's direction, and the end
    // vertex must be proven again in its own: taking u.q - h as the distance there put labels of
    // kr6r900_mesh's swept-gen up to 99 mm off, which SweptSdf's brute-force tests catch.)
    if (exact && at != start) {
      const Eigen::Vector3d w = q - hull_v[static_cast<size_t>(at)];
      const double len = w.norm();
      if (len > 0) {
        const Eigen::Vector3d u_at = w / len;
        const double h_at = u_at.dot(hull_v[static_cast<size_t>(at)]);
        bool top = true;
        for (int32_t k = hull_adj_at[static_cast<size_t>(at)]; top && k < hull_adj_at[static_cast<size_t>(at) + 1]; ++k) {
          top = u_at.dot(hull_v[static_cast<size_t>(hull_adj[static_cast<size_t>(k)])]) - h_at < -proof;
        }
        if (top) {
          *exact = true;
          return u_at.dot(q) - h_at - margin;
        }
      }
    } else if (exact) {
      *exact = true;
    }
    return u.dot(q) - h - margin;
  }

  // The hull's vertices and edges for the support bound, and its groups of nearby vertices.
  void buildSupport(const TriangleMesh& hull) {
    const int n = static_cast<int>(hull.vertices.size());
    if (n == 0) return;
    hull_v.resize(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) hull_v[static_cast<size_t>(i)] = hull.vertices[static_cast<size_t>(i)] - centre;
    std::vector<std::vector<int32_t>> adj(static_cast<size_t>(n));
    for (const auto& t : hull.triangles) {
      for (int k = 0; k < 3; ++k) {
        adj[static_cast<size_t>(t[k])].push_back(t[(k + 1) % 3]);
        adj[static_cast<size_t>(t[k])].push_back(t[(k + 2) % 3]);
      }
    }
    hull_adj_at.assign(1, 0);
    for (auto& a : adj) {
      std::sort(a.begin(), a.end());
      a.erase(std::unique(a.begin(), a.end()), a.end());
      hull_adj.insert(hull_adj.end(), a.begin(), a.end());
      hull_adj_at.push_back(static_cast<int32_t>(hull_adj.size()));
    }
    // Groups: a median split along the longest axis, as the tree's leaves.
    std::vector<int> order(static_cast<size_t>(n));
    std::iota(order.begin(), order.end(), 0);
    std::function<void(int, int)> split = [&](int first, int count) {
      if (count <= kLanes) return;
      Eigen::AlignedBox3d box;
      for (int i = first; i < first + count; ++i) box.extend(hull_v[static_cast<size_t>(order[i])]);
      int axis;
      box.sizes().maxCoeff(&axis);
      const int half = leftOfSplit(count);
      std::nth_element(order.begin() + first, order.begin() + first + half, order.begin() + first + count,
                       [&](int x, int y) { return hull_v[static_cast<size_t>(x)][axis] < hull_v[static_cast<size_t>(y)][axis]; });
      split(first, half);
      split(first + half, count - half);
    };
    split(0, n);
    const int groups = (n + kLanes - 1) / kLanes;
    support.points.assign(3 * static_cast<size_t>(groups), VecF{});
    support.index.assign(static_cast<size_t>(groups), {});
    support.centre.assign(3 * static_cast<size_t>((groups + kLanes - 1) / kLanes), VecF{} + HUGE_VALF);
    for (int g = 0; g < groups; ++g) {
      const int first = g * kLanes, count = std::min(kLanes, n - first);
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int i = first; i < first + count; ++i) c += hull_v[static_cast<size_t>(order[i])];
      c /= count;
      for (int a = 0; a < 3; ++a) support.centre[3 * static_cast<size_t>(g / kLanes) + a][g % kLanes] = static_cast<float>(c[a]);
      for (int k = 0; k < kLanes; ++k) {
        const int i = order[first + std::min(k, count - 1)];
        for (int a = 0; a < 3; ++a) support.points[3 * static_cast<size_t>(g) + a][k] = static_cast<float>(hull_v[static_cast<size_t>(i)][a]);
        support.index[static_cast<size_t>(g)][k] = i;
      }
    }
  }

  // The cube map.
  static constexpr int kMap = 8;        // cells per cube-map face side
  static constexpr int kPerCell = 4;
  std::vector<std::array<int32_t, kPerCell>> cube;  // 6 * kMap * kMap

  static int cubeCell(const Eigen::Vector3d& u) {
    int axis;
    const double m = u.cwiseAbs().maxCoeff(&axis);
    if (!(m > 0)) return 0;
    const int face = 2 * axis + (u[axis] < 0);
    const double a = u[(axis + 1) % 3] / m, b = u[(axis + 2) % 3] / m;  // in [-1, 1]
    const int i = std::clamp(static_cast<int>((a + 1) * 0.5 * kMap), 0, kMap - 1);
    const int j = std::clamp(static_cast<int>((b + 1) * 0.5 * kMap), 0, kMap - 1);
    return (face * kMap + i) * kMap + j;
  }

  double hullBound(const Eigen::Vector3d& p) const {
    if (cube.empty()) return -HUGE_VAL;
    double lb = -HUGE_VAL;
    for (const int32_t f : cube[cubeCell(p - centre)]) {
      const Eigen::Vector4d& pl = planes[f];
      lb = std::max(lb, pl.head<3>().dot(p) - pl.w());
    }
    return lb;
  }

  size_t nearestNode(const Eigen::Vector3d& c, double* node_dist) const {
    const Eigen::Vector3d t = (c - origin) * inv_h;
    const int i = std::clamp(static_cast<int>(t.x() + 0.5), 0, dims.x() - 1);
    const int j = std::clamp(static_cast<int>(t.y() + 0.5), 0, dims.y() - 1);
    const int k = std::clamp(static_cast<int>(t.z() + 0.5), 0, dims.z() - 1);
    *node_dist = (c - (origin + h * Eigen::Vector3d(i, j, k))).norm();
    return (static_cast<size_t>(k) * dims.y() + j) * dims.x() + i;
  }

  // Tightened in stages, cheapest first, until it reaches `enough`: the grid, the box and the
  // node's facet; beyond the grid's box, the box point's root and the far-field polytope unless
  // the bound is already a centimetre above `enough`, then the support bound and the cube map's
  // facets unless it is above `enough`. (A bound above the
  // cut-off still shapes SweptSdf's bisection, which bounds a span from its ends: stopping at
  // `enough` itself made kr6r900_mesh's swept-gen 6.6-6.9 -> 6.7-7.1 s, and skipping the node's
  // facet once the grid alone reached it, 6.7 -> 8.3 s.)
  static constexpr double kFarAbove = 0.01;  // m
  double lowerBound(const Eigen::Vector3d& p, double enough = HUGE_VAL) const {
    const Eigen::Vector3d c = p.cwiseMax(origin).cwiseMin(far);
    double node_dist;
    const size_t node = nearestNode(c, &node_dist);
    const GridNode gn = grid[node];
    const double lb_c = gn.g - node_dist - kGridSlack;
    const double out_sq = (p - c).squaredNorm();
    // Beyond the box, first the larger of the node's bound and p's distance from the box (both
    // bound the distance from below): its root does not wait for the grid's value.
    const double lb = out_sq > 0 ? std::max(lb_c, std::sqrt(out_sq)) : lb_c;
    return tighten(p, lb, lb_c, gn.facet, out_sq, enough, nullptr, nullptr);
  }
  // The grid's bound lb (lb_c: the node's alone) tightened by the node's facet and, beyond the
  // box (out_sq: p's squared distance from it), by the far field: the part of lowerBound after
  // the node, shared with MeshSdfGroup (`vertex`: the support bound's, or null; `exact`: farBound's).
  double tighten(const Eigen::Vector3d& p, double lb, double lb_c, int32_t facet, double out_sq, double enough,
                 int* vertex, bool* exact) const {
    if (facet >= 0) {
      const Eigen::Vector4d& pl = planes[static_cast<size_t>(facet)];
      lb = std::max(lb, pl.head<3>().dot(p) - pl.w() - kGridSlack);
    }
    if (out_sq == 0 || lb >= enough + kFarAbove) return lb;
    return farBound(p, lb, lb_c, enough, out_sq, vertex, exact);
  }
  // The far field's stages, given the grid's bound lb: out of line, so that the grid's path,
  // taken by most bounds, stays a small function (no registers saved for the far field's
  // vectors): kr6r900_mesh's swept-gen 5.86-5.88 -> 5.81-5.84 s, three runs each.
  // out_sq: the squared distance of p from the grid's box; `vertex`: the support bound's (or null);
  // `exact` (or null): set where the support bound is the distance itself, which is then returned.
  [[gnu::noinline]] double farBound(const Eigen::Vector3d& p, double lb, double lb_c, double enough, double out_sq,
                                    int* vertex, bool* exact) const {
    // p beyond the box: every mesh point x lies in the box, so (p - c).(c - x) >= 0 and
    // |p - x|^2 >= |p - c|^2 + |c - x|^2 (c the box point nearest p); c is outside the mesh, so
    // sd(c) = distance >= lb_c. Taken here, where the bound still matters, rather than before
    // the grid's path returns: that root waits for the grid's value, and its latency was 3-4 %
    // of kr6r900_mesh's swept-gen (8 motions, three runs each: 34.3-34.5k -> 35.3-36.4k labels/s
    // without it at all).
    const double m = std::max(lb_c, 0.0);
    lb = std::max(lb, std::sqrt(out_sq + m * m));
    if (lb >= enough + kFarAbove) return lb;
    lb = std::max(lb, dopBound(p));
    if (lb >= enough) return lb;
    if (out_sq > kSupportBeyond * kSupportBeyond) {
      // Where it is the distance itself (*exact), no later stage can come nearer.
      bool is_exact = false;
      const double sb = supportBound(p, vertex, exact ? &is_exact : nullptr);
      if (is_exact) {
        *exact = true;
        return std::max(lb, sb);
      }
      lb = std::max(lb, sb);
      if (lb >= enough) return lb;
    }
    return std::max(lb, hullBound(p) - kGridSlack);
  }

  // The exact signed distance, the search seeded with the triangle nearest to p's nearest node:
  // nearly always (within a fraction of a millimetre) the nearest to p as well, so the tree
  // search only has to confirm it.
  // With a hint (the triangle found nearest to a nearby point, or -1), the search starts from
  // whichever of the two is nearer, and *hint is set to the nearest triangle found.
  double exactSigned(const Eigen::Vector3d& p, int seed_tri, int* hint = nullptr) const {
    Eigen::Vector3d c = p, normal = Eigen::Vector3d::UnitZ();
    double d_sq = 1e300;
    int tri = -1;
    auto start = [&](int i) {
      const Tri& t = tris[i];
      int feature;
      const Eigen::Vector3d ci = closestPointOnTriangle(p, t.a, t.b, t.c, &feature);
      const double di = (p - ci).squaredNorm();
      if (di < d_sq) {
        d_sq = di;
        c = ci;
        normal = pseudo[i][feature];
        tri = i;
      }
    };
    if (seed_tri >= 0) start(seed_tri);
    if (hint && *hint >= 0 && *hint < static_cast<int>(tris.size()) && *hint != seed_tri) start(*hint);
    d_sq = closest(p, d_sq, &c, &normal, &tri, tri);
    if (hint) *hint = tri;
    const double d = std::sqrt(d_sq);
    return (p - c).dot(normal) >= 0 ? d : -d;
  }

  int seedTriangle(const Eigen::Vector3d& p) const {
    double node_dist;
    return grid_tri[nearestNode(p.cwiseMax(origin).cwiseMin(far), &node_dist)];
  }

  void buildGrid() {
    const Eigen::AlignedBox3d& box = vertex_box;
    // About 12,000 nodes (96 KB with their facets): small enough to stay in cache next to the pose
    // tables, fine enough (6-9 mm on a robot link) that the bound culls most of what SweptSdf
    // asks. kr6r900_mesh's swept-gen, three interleaved runs: 8 motions 34.5-34.7k labels/s with
    // 20,000 nodes, 35.3-35.5k with 12,000, 35.0-35.3k with 8,000, 34.6-35.2k with 3,000
    // (40,000: 33.5-34.8k); 24 motions 38.1-38.5k against 38.4-38.8k: the same once the build
    // (BM_MeshSdfBuild 197 -> 159 ms) is spread over more motions.
    const Eigen::Vector3d size = box.sizes();
    h = std::cbrt((size.array() + 1e-3).prod() / 12000.0);
    for (int it = 0; it < 4; ++it) {
      const Eigen::Vector3d padded = size.array() + 3 * h;
      h = std::cbrt(padded.prod() / 12000.0);
    }
    h = std::max(h, 1e-4);
    inv_h = 1 / h;
    origin = box.min().array() - 1.5 * h;
    for (int a = 0; a < 3; ++a) dims[a] = static_cast<int>(std::ceil((size[a] + 3 * h) / h)) + 1;
    far = origin + h * (dims - Eigen::Vector3i::Ones()).cast<double>();
    grid.resize(static_cast<size_t>(dims.x()) * dims.y() * dims.z());
    grid_tri.resize(grid.size());
    size_t at = 0;
    for (int k = 0; k < dims.z(); ++k) {
      for (int j = 0; j < dims.y(); ++j) {
        for (int i = 0; i < dims.x(); ++i) {
          const Eigen::Vector3d x = origin + h * Eigen::Vector3d(i, j, k);
          // The previous node's triangle seeds the search (neighbours share nearest triangles).
          const int seed = at > 0 ? grid_tri[at - 1] : -1;
          int tri = -1;  // in: no hint; out: the node's nearest triangle
          grid[at] = {static_cast<float>(exactSigned(x, seed, &tri)), -1};
          grid_tri[at++] = tri;
        }
      }
    }
    // The hull's planes (qhull; a mesh too flat for a hull gets no hull bound).
    std::vector<std::pair<double, Eigen::Vector3d>> facets;  // (area, unit normal)
    TriangleMesh support_hull;                              // for the support bound
    try {
      const TriangleMesh hull = convexHull(mesh->vertices, "hull");
      // The vertices as one 3 x n matrix, so that each facet's offset below is one vectorised
      // product (a scalar loop per facet was 18 % of the build: facets times vertices).
      Eigen::Matrix3Xd vertices(3, mesh->vertices.size());
      for (size_t i = 0; i < mesh->vertices.size(); ++i) vertices.col(static_cast<Eigen::Index>(i)) = mesh->vertices[i];
      double beyond = 0;  // how far a mesh vertex lies beyond a facet's own plane (qhull rounds)
      for (const auto& t : hull.triangles) {
        const Eigen::Vector3d a = hull.vertices[t[0]], b = hull.vertices[t[1]], c = hull.vertices[t[2]];
        const Eigen::Vector3d n = (b - a).cross(c - a);
        if (!(n.norm() > 0)) continue;
        const Eigen::Vector3d u = n.normalized();
        facets.emplace_back(0.5 * n.norm(), u);
        // o: the largest u.x over the mesh's vertices, so rounding in qhull cannot cut a vertex off.
        const double o = (u.transpose() * vertices).maxCoeff();
        planes.emplace_back(u.x(), u.y(), u.z(), o);
        beyond = std::max({beyond, o - u.dot(a), o - u.dot(b), o - u.dot(c)});
      }
      // The support bound climbs on qhull's vertices. A mesh vertex beyond each facet's plane by
      // at most w lies in their hull with every plane pushed out by w, whose vertices move by w
      // over the sine of their half angle: a thousand times w holds for any corner whose half
      // angle exceeds 0.06 degrees. (Far more than rounding: no support bound.)
      if (beyond < 1e-9) {
        hull_slack = 1000 * beyond;
        support_hull = hull;
      }
    } catch (const std::invalid_argument&) {
      planes.clear();
      facets.clear();
    }
    if (!planes.empty()) {
      // The facet maximising n.x - w o over all of them, 16 planes at a time in float (the choice
      // only decides which plane bounds; every bound is then taken in double, so a float tie
      // costs a hair of tightness at most): with w = 1 the plane farthest below the point x, with
      // w = 0 the normal nearest to the direction x.
      const int n_planes = static_cast<int>(planes.size());
      const int blocks = (n_planes + kLanes - 1) / kLanes;
      std::vector<VecF> pn(4 * static_cast<size_t>(blocks));
      for (int f = 0; f < blocks * kLanes; ++f) {
        const Eigen::Vector4d& pl = planes[std::min(f, n_planes - 1)];
        for (int a = 0; a < 4; ++a) pn[4 * (f / kLanes) + a][f % kLanes] = static_cast<float>(pl[a]);
      }
      using VecI = int32_t __attribute__((vector_size(4 * kLanes)));
      VecI lane_index;
      for (int q = 0; q < kLanes; ++q) lane_index[q] = q;
      auto bestPlane = [&](const Eigen::Vector3d& x, float w) {
        const float px = static_cast<float>(x.x()), py = static_cast<float>(x.y()), pz = static_cast<float>(x.z());
        VecF best_v = pn[0] * px + pn[1] * py + pn[2] * pz - w * pn[3];
        VecI best_f = lane_index;
        for (int b = 1; b < blocks; ++b) {
          const VecF* q = &pn[4 * static_cast<size_t>(b)];
          const VecF v = q[0] * px + q[1] * py + q[2] * pz - w * q[3];
          const auto higher = v > best_v;
          best_v = higher ? v : best_v;
          best_f = higher ? lane_index + b * kLanes : best_f;
        }
        int lane = 0;
        for (int q = 1; q < kLanes; ++q)
          if (best_v[q] > best_v[lane]) lane = q;
        return std::min(best_f[lane], n_planes - 1);
      };
      size_t at = 0;
      for (int k = 0; k < dims.z(); ++k) {
        for (int j = 0; j < dims.y(); ++j) {
          for (int i = 0; i < dims.x(); ++i, ++at) grid[at].facet = bestPlane(origin + h * Eigen::Vector3d(i, j, k), 1.0f);
        }
      }
      cube.resize(6 * kMap * kMap);
      for (int face = 0; face < 6; ++face) {
        const int axis = face / 2;
        const double sign = face % 2 ? -1 : 1;
        for (int i = 0; i < kMap; ++i) {
          for (int j = 0; j < kMap; ++j) {
            // The facets whose normals best match the cell's centre and corners.
            std::array<int32_t, kPerCell> pick;
            pick.fill(-1);
            int n = 0;
            const double probes[5][2] = {{0.5, 0.5}, {0, 0}, {1, 0}, {0, 1}, {1, 1}};
            for (const auto& pr : probes) {
              Eigen::Vector3d u;
              u[axis] = sign;
              u[(axis + 1) % 3] = -1 + 2.0 * (i + pr[0]) / kMap;
              u[(axis + 2) % 3] = -1 + 2.0 * (j + pr[1]) / kMap;
              u.normalize();
              const int32_t best = bestPlane(u, 0.0f);
              if (std::find(pick.begin(), pick.begin() + n, best) == pick.begin() + n && n < kPerCell) pick[n++] = best;
            }
            for (int r = n; r < kPerCell; ++r) pick[r] = pick[0];
            cube[(face * kMap + i) * kMap + j] = pick;
          }
        }
      }
    }
    buildDop(std::move(facets));
    buildSupport(support_hull);
  }

  int build(std::vector<int>& order, std::vector<Eigen::Vector3d>& centroids, int first, int count) {
    Node node;
    for (int i = first; i < first + count; ++i) {
      const auto& t = mesh->triangles[order[i]];
      for (int k = 0; k < 3; ++k) node.box.extend(mesh->vertices[t[k]]);
    }
    const int index = static_cast<int>(nodes.size());
    nodes.push_back(node);
    if (count <= kLanes) {
      nodes[index].first = first;
      nodes[index].count = count;
      return index;
    }
    int axis;
    node.box.sizes().maxCoeff(&axis);
    const int half = leftOfSplit(count);
    std::nth_element(order.begin() + first, order.begin() + first + half, order.begin() + first + count,
                     [&](int x, int y) { return centroids[x][axis] < centroids[y][axis]; });
    const int left = build(order, centroids, first, half);
    const int right = build(order, centroids, first + half, count - half);
    nodes[index].left = left;
    nodes[index].right = right;
    return index;
  }

  // Squared distances (float) from p - centre to a leaf's triangles, without branches: inside the
  // triangle's prism the plane's, else the nearest of its three edges'.
  // (Vectors go by reference: by value, a 64-byte vector changes the calling convention where
  // the target has no AVX-512, and GCC says so.)
  static void leafDistanceSq(const Leaf& l, float px, float py, float pz, VecF& out) {
    const VecF zero = {}, one = zero + 1.0f;
    const VecF apx = px - l.ax, apy = py - l.ay, apz = pz - l.az;
    const VecF s = apx * l.nx + apy * l.ny + apz * l.nz;
    const VecF plane = s * s * l.inn;
    // Barycentric weights of p's projection, times |n|^2: of c, (e0 x ap).n; of b, (ap x e1).n.
    const VecF wc = (l.e0y * apz - l.e0z * apy) * l.nx + (l.e0z * apx - l.e0x * apz) * l.ny +
                    (l.e0x * apy - l.e0y * apx) * l.nz;
    const VecF wb = (apy * l.e1z - apz * l.e1y) * l.nx + (apz * l.e1x - apx * l.e1z) * l.ny +
                    (apx * l.e1y - apy * l.e1x) * l.nz;
    auto segment = [&](const VecF& qx, const VecF& qy, const VecF& qz, const VecF& ex, const VecF& ey,
                       const VecF& ez, const VecF& il, VecF& dist_sq) {
      VecF t = (qx * ex + qy * ey + qz * ez) * il;
      t = t < zero ? zero : t;
      t = t > one ? one : t;
      const VecF rx = qx - t * ex, ry = qy - t * ey, rz = qz - t * ez;
      dist_sq = rx * rx + ry * ry + rz * rz;
    };
    VecF s0, s1, s2;
    segment(apx, apy, apz, l.e0x, l.e0y, l.e0z, l.il0, s0);
    segment(apx, apy, apz, l.e1x, l.e1y, l.e1z, l.il1, s1);
    const VecF bpx = apx - l.e0x, bpy = apy - l.e0y, bpz = apz - l.e0z;
    const VecF ex = l.e1x - l.e0x, ey = l.e1y - l.e0y, ez = l.e1z - l.e0z;
    segment(bpx, bpy, bpz, ex, ey, ez, l.il2, s2);
    VecF edges = s0 < s1 ? s0 : s1;
    edges = s2 < edges ? s2 : edges;
    const auto inside = (wb >= zero) & (wc >= zero) & ((wb + wc) * l.inn <= one) & (l.inn > zero);
    out = inside ? plane : edges;
  }

  // The same from p itself (the subtraction of the centre in double, then rounded).
  static void leafDistanceSq(const Leaf& l, const Eigen::Vector3d& p, VecF& out) {
    leafDistanceSq(l, static_cast<float>(p.x() - l.cx), static_cast<float>(p.y() - l.cy),
                   static_cast<float>(p.z() - l.cz), out);
  }

  // The float squared distance below which a triangle must be measured in double, given the best
  // double squared distance so far (or a float value, for the lanes that can beat a leaf's
  // nearest). A lane's float distance is within 6e-7 (d + 2 R) of its triangle's distance d, R the
  // leaf's radius: inputs are rounded once (p - centre, vertices relative to the centre, edges,
  // normal, inverse lengths; relative 2^-24 each) and about ten roundings reach the value, each
  // relative to |p - centre| + R <= d + 2 R; near a prism's side the plane's and the edge's
  // formulas agree to that order, so a misclassified lane errs no more. The margin, 4e-6 (d + R +
  // 1 cm) with R the largest leaf's, is over six times that sum.
  float candidateBelow(double best_sq) const {
    if (!(best_sq < 1e299)) return HUGE_VALF;
    const double d = std::sqrt(best_sq);
    const double m = 4e-6 * (d + leaf_radius + 1e-2);
    return static_cast<float>((d + m) * (d + m) * (1 + 1e-6));
  }

  // The best triangle of a search so far: squared distance (double), triangle, feature, point,
  // and the float cut below which a leaf's lane must be measured in double.
  struct Nearest {
    double sq;
    float below;
    int tri = -1, feature = 6;
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    int skip = -1;  // a triangle whose distance is best_sq's already (the caller's seed)
  };

  // Measures a leaf's 16 triangles at once in float, and in double those within the margin of
  // the best (a triangle that could be closer is always measured; only double values count).
  void measureLeaf(const Leaf& l, const Eigen::Vector3d& p, Nearest& best) const {
    MESH_STAT(g_mesh_leaves);
    VecF d_sq;
    leafDistanceSq(l, p, d_sq);
    const float lowest = horizontalMin(d_sq);
    if (!(lowest < best.below) && best.below != HUGE_VALF) return;
    // Only lanes within the margin of the leaf's nearest can beat it once it is measured.
    uint32_t mask = lanesBelow(d_sq, std::min(best.below, candidateBelow(lowest)));
    // None: float overflowed (a point beyond 1e18 m) with nothing measured yet; all in double.
    if (mask == 0) mask = (1u << kLanes) - 1;
    for (; mask != 0; mask &= mask - 1) {
      const int k = __builtin_ctz(mask);
      if (k != 0 && l.tri[k] == l.tri[k - 1]) continue;
      const int i = l.tri[k];
      if (i == best.skip) continue;  // the seed, measured in double already
      const Tri& t = tris[i];
      MESH_STAT(g_mesh_tris);
      int feature;
      const Eigen::Vector3d c = closestPointOnTriangle(p, t.a, t.b, t.c, &feature);
      const double d_sq_i = (p - c).squaredNorm();
      if (d_sq_i < best.sq) {
        best.sq = d_sq_i;
        best.point = c;
        best.tri = i;
        best.feature = feature;
        best.below = candidateBelow(best.sq);
      }
    }
  }

  // Every leaf's box, 16 at a time (lo x, y, z, hi x, y, z; float, rounded outwards, relative to
  // `centre`; unused lanes empty), for meshes of up to kFlatLeaves leaves (16,384 triangles):
  // there one pass over all boxes replaces the tree's descent (kr6r900_mesh's swept-gen: 8.2 ->
  // 7.5 s). Larger meshes are searched down the tree.
  static constexpr int kFlatLeaves = 1024;
  std::vector<VecF> leaf_boxes;
  // The float cut of the box test, for a best squared distance d^2 and a point `r` from
  // `centre`: a box within d is never cut. The float box distance errs by under
  // 3e-7 (r + extent) (p - centre rounded once, then a few roundings of terms below r + extent);
  // the margin is three times that, and the square is rounded up.
  float boxBelow(double best_sq, double r) const {
    if (!(best_sq < 1e299)) return HUGE_VALF;
    const double d = std::sqrt(best_sq);
    const double e = 1e-6 * (r + extent) + 1e-12;
    return static_cast<float>((d + e) * (d + e) * (1 + 1e-5));
  }

  // Closest point search; returns squared distance, the closest point and its pseudonormal
  // (left untouched when nothing comes strictly closer than best_sq). Boxes are culled against
  // the best so far (the flat pass in float with boxBelow's margin, the tree's nodes in double),
  // leaves' lanes in float against candidateBelow(best), which stays above it by more than the
  // float error: a triangle that could be closer is always measured.
  // (A float, branch-free traversal of the tree was tried: 15 % slower in swept-gen.)
  double closest(const Eigen::Vector3d& p, double best_sq, Eigen::Vector3d* point, Eigen::Vector3d* normal,
                 int* tri_index = nullptr, int seed_tri = -1) const {
    Nearest best{best_sq, candidateBelow(best_sq)};
    best.skip = seed_tri;
    if (!leaf_boxes.empty()) {
      const int blocks = static_cast<int>(leaf_boxes.size() / 6);
      alignas(64) float box_sq[kFlatLeaves];
      uint32_t masks[kFlatLeaves / kLanes];
      const Eigen::Vector3d q = p - centre;
      const float px = static_cast<float>(q.x()), py = static_cast<float>(q.y()), pz = static_cast<float>(q.z());
      const VecF zero = {};
      const double r = q.norm();
      float box_cut = boxBelow(best.sq, r);
      // How far x lies outside [lo, hi] per lane (out by reference, as leafDistanceSq's).
      auto outside = [&](const VecF& lo, const VecF& hi, float x, VecF& out) {
        const VecF a = lo - x, b = x - hi;
        const VecF m = a > b ? a : b;
        out = m > zero ? m : zero;
      };
      for (int b = 0; b < blocks; ++b) {
        const VecF* v = &leaf_boxes[6 * static_cast<size_t>(b)];
        VecF dx, dy, dz;
        outside(v[0], v[3], px, dx);
        outside(v[1], v[4], py, dy);
        outside(v[2], v[5], pz, dz);
        const VecF sq = dx * dx + dy * dy + dz * dz;
        std::memcpy(&box_sq[b * kLanes], &sq, sizeof sq);
        masks[b] = lanesBelow(sq, box_cut);
      }
      // In tree order, each leaf checked again against the best so far. Callers start from a seed
      // triangle that is nearly always the nearest, so few leaves pass.
      for (int b = 0; b < blocks; ++b) {
        for (uint32_t mask = masks[b]; mask != 0; mask &= mask - 1) {
          const int leaf = b * kLanes + __builtin_ctz(mask);
          if (!(box_sq[leaf] < box_cut)) continue;
          measureLeaf(leaves[leaf], p, best);
          box_cut = boxBelow(best.sq, r);
        }
      }
    } else {
      int stack[128];
      int top = 0;
      stack[top++] = 0;
      while (top > 0) {
        const FlatNode& node = flat[stack[--top]];
        MESH_STAT(g_mesh_nodes);
        if (node.squaredExteriorDistance(p) >= best.sq) continue;
        if (node.b < 0) {
          measureLeaf(leaves[node.a], p, best);
          continue;
        }
        const double dl = flat[node.a].squaredExteriorDistance(p);
        const double dr = flat[node.b].squaredExteriorDistance(p);
        SWEPT_ASSERT(top + 2 <= 128);  // a median-split tree is log2(n) + 1 deep
        if (dl < dr) {
          if (dr < best.sq) stack[top++] = node.b;
          stack[top++] = node.a;
        } else {
          if (dl < best.sq) stack[top++] = node.a;
          stack[top++] = node.b;
        }
      }
    }
    if (best.tri >= 0) {
      if (point) *point = best.point;
      if (normal) *normal = pseudo[best.tri][best.feature];
      if (tri_index) *tri_index = best.tri;
    }
    return best.sq;
  }

#ifdef __AVX512F__
  static_assert(kLanes == 16, "the AVX-512 reductions below take 16 floats");
#endif
  static float horizontalMin(const VecF& v) {
#ifdef __AVX512F__
    // GCC 12's header fills a half it then discards from _mm256_undefined_pd(), and
    // -Wuninitialized reports that wherever the reduction is inlined: a false positive.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
    return _mm512_reduce_min_ps(reinterpret_cast<__m512>(v));
#pragma GCC diagnostic pop
#else
    float m = v[0];
    for (int k = 1; k < kLanes; ++k) m = std::min(m, v[k]);
    return m;
#endif
  }
  // Bit k set where lane k is below `cut`.
  static uint32_t lanesBelow(const VecF& v, float cut) {
#ifdef __AVX512F__
    return _mm512_cmp_ps_mask(reinterpret_cast<__m512>(v), _mm512_set1_ps(cut), _CMP_LT_OQ);
#else
    const auto below = v < cut;
    uint32_t mask = 0;
    for (int k = 0; k < kLanes; ++k) mask |= static_cast<uint32_t>(below[k] & 1) << k;
    return mask;
#endif
  }

  // The leaves' SIMD tables, from the tree-order triangles of each leaf node.
  void buildLeaves() {
    tri_leaf.resize(tris.size());
    std::vector<Eigen::AlignedBox3d> leaf_box_list;
    leaves.reserve(static_cast<size_t>(std::count_if(flat.begin(), flat.end(), [](const FlatNode& f) { return f.b < 0; })));
    for (auto& f : flat) {
      if (f.b >= 0) continue;
      const int first = f.a, count = -f.b;
      Leaf l{};
      Eigen::AlignedBox3d box;
      for (int i = first; i < first + count; ++i) box.extend(tris[i].a).extend(tris[i].b).extend(tris[i].c);
      const Eigen::Vector3d centre = box.center();
      l.cx = centre.x();
      l.cy = centre.y();
      l.cz = centre.z();
      for (int k = 0; k < kLanes; ++k) {
        const int i = first + std::min(k, count - 1);
        const Tri& t = tris[i];
        const Eigen::Vector3d a = t.a - centre, e0 = t.b - t.a, e1 = t.c - t.a, e2 = t.c - t.b;
        const Eigen::Vector3d n = e0.cross(e1);
        for (const auto& v : {t.a, t.b, t.c}) leaf_radius = std::max(leaf_radius, (v - centre).norm());
        auto store = [k](VecF& x, VecF& y, VecF& z, const Eigen::Vector3d& v) {
          x[k] = static_cast<float>(v.x());
          y[k] = static_cast<float>(v.y());
          z[k] = static_cast<float>(v.z());
        };
        store(l.ax, l.ay, l.az, a);
        store(l.e0x, l.e0y, l.e0z, e0);
        store(l.e1x, l.e1y, l.e1z, e1);
        store(l.nx, l.ny, l.nz, n);
        const double nn = n.squaredNorm();
        // A float |n|^2 that underflows counts as degenerate: the edges alone then give its distance.
        l.inn[k] = nn > 1e-30 ? static_cast<float>(1 / nn) : 0.0f;
        const double l0 = e0.squaredNorm(), l1 = e1.squaredNorm(), l2 = e2.squaredNorm();
        l.il0[k] = l0 > 1e-30 ? static_cast<float>(1 / l0) : 0.0f;
        l.il1[k] = l1 > 1e-30 ? static_cast<float>(1 / l1) : 0.0f;
        l.il2[k] = l2 > 1e-30 ? static_cast<float>(1 / l2) : 0.0f;
        l.tri[k] = i;
      }
      f.a = static_cast<int32_t>(leaves.size());
      for (int i = first; i < first + count; ++i) tri_leaf[i] = f.a;
      leaves.push_back(l);
      leaf_box_list.push_back(box);
    }
    if (leaves.size() <= static_cast<size_t>(kFlatLeaves)) {
      const int blocks = static_cast<int>((leaves.size() + kLanes - 1) / kLanes);
      leaf_boxes.assign(6 * static_cast<size_t>(blocks), VecF{} + HUGE_VALF);
      for (int b = 0; b < blocks; ++b)
        for (int a = 3; a < 6; ++a) leaf_boxes[6 * b + a] = VecF{} - HUGE_VALF;
      for (size_t i = 0; i < leaf_box_list.size(); ++i) {
        const Eigen::Vector3d lo = leaf_box_list[i].min() - centre, hi = leaf_box_list[i].max() - centre;
        for (int a = 0; a < 3; ++a) {
          leaf_boxes[6 * (i / kLanes) + a][i % kLanes] = std::nextafter(static_cast<float>(lo[a]), -HUGE_VALF);
          leaf_boxes[6 * (i / kLanes) + 3 + a][i % kLanes] = std::nextafter(static_cast<float>(hi[a]), HUGE_VALF);
        }
      }
    }
  }
};

MeshSdf::MeshSdf(MeshPtr mesh) : impl_(std::make_unique<Impl>()) {
  if (!mesh) throw std::invalid_argument("MeshSdf: expected a mesh, got a null pointer");
  // The triangle across every edge, paired once: the closedness test and the edges' pseudonormals
  // below both read it.
  const std::vector<int> across = mesh_edges::across(*mesh);
  if (across.empty()) {
    throw std::invalid_argument("MeshSdf: expected a closed mesh (every edge shared by two oppositely oriented "
                                "triangles) for a signed distance, got an open one: " + mesh->source);
  }
  if (mesh->triangles.empty()) {
    throw std::invalid_argument("MeshSdf: expected a closed mesh with triangles, got none: " + mesh->source);
  }
  impl_->mesh = mesh;
  const auto& V = mesh->vertices;
  const auto& T = mesh->triangles;
  const int n = static_cast<int>(T.size());
  // Pseudonormals: a face's unit normal; an edge's, the sum of its two faces' normals; a vertex's,
  // the sum of its faces' normals weighted by the face angle at the vertex.
  std::vector<Eigen::Vector3d> face(n), vertex(V.size(), Eigen::Vector3d::Zero());
  for (int i = 0; i < n; ++i) {
    const auto& t = T[i];
    const Eigen::Vector3d cross = (V[t[1]] - V[t[0]]).cross(V[t[2]] - V[t[0]]);
    face[i] = cross.norm() > 0 ? Eigen::Vector3d(cross.normalized()) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d u = V[t[(k + 1) % 3]] - V[t[k]], w = V[t[(k + 2) % 3]] - V[t[k]];
      const double nu = u.norm(), nw = w.norm();
      if (nu > 0 && nw > 0) vertex[t[k]] += std::acos(std::clamp(u.dot(w) / (nu * nw), -1.0, 1.0)) * face[i];
    }
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<Eigen::Vector3d> centroids(n);
  for (int i = 0; i < n; ++i) centroids[i] = (V[T[i][0]] + V[T[i][1]] + V[T[i][2]]) / 3;
  impl_->nodes.reserve(2 * n);
  impl_->build(order, centroids, 0, n);
  impl_->tris.resize(n);
  impl_->pseudo.resize(n);
  for (int i = 0; i < n; ++i) {
    const auto& t = T[order[i]];
    auto& tri = impl_->tris[i];
    auto& normal = impl_->pseudo[i];
    tri.a = V[t[0]];
    tri.b = V[t[1]];
    tri.c = V[t[2]];
    for (int k = 0; k < 3; ++k) {
      normal[k] = vertex[t[k]];
      normal[3 + k] = face[order[i]] + face[across[3 * static_cast<size_t>(order[i]) + k]];
    }
    normal[6] = face[order[i]];
  }
  impl_->flat.resize(impl_->nodes.size());
  for (size_t i = 0; i < impl_->nodes.size(); ++i) {
    const auto& node = impl_->nodes[i];
    auto& f = impl_->flat[i];
    for (int k = 0; k < 3; ++k) {
      f.lo[k] = std::nextafter(static_cast<float>(node.box.min()[k]), -HUGE_VALF);
      f.hi[k] = std::nextafter(static_cast<float>(node.box.max()[k]), HUGE_VALF);
    }
    if (node.left < 0) {
      f.a = node.first;
      f.b = -node.count;
    } else {
      f.a = node.left;
      f.b = node.right;
    }
  }
  impl_->nodes = {};
  for (const auto& v : impl_->mesh->vertices) impl_->vertex_box.extend(v);
  impl_->centre = impl_->vertex_box.center();
  impl_->extent = 0.5 * impl_->vertex_box.sizes().norm();
  impl_->buildLeaves();
  impl_->buildGrid();
}

MeshSdf::~MeshSdf() = default;
MeshSdf::MeshSdf(MeshSdf&&) noexcept = default;
MeshSdf& MeshSdf::operator=(MeshSdf&&) noexcept = default;

const TriangleMesh& MeshSdf::mesh() const { return *impl_->mesh; }

double MeshSdf::distance(const Eigen::Vector3d& p_GQ, double upper) const {
  return std::sqrt(impl_->closest(p_GQ, upper >= 1e150 ? 1e300 : upper * upper, nullptr, nullptr));
}

double MeshSdf::signedDistance(const Eigen::Vector3d& p_GQ) const { return signedDistanceFrom(p_GQ, -1); }

double MeshSdf::signedDistance(const Eigen::Vector3d& p_GQ, double cutoff, bool* exact) const {
  MESH_STAT(g_mesh_bounded);
  const double lb = impl_->lowerBound(p_GQ, cutoff);
  if (lb >= cutoff) {
    if (exact) *exact = false;
    return lb;
  }
  MESH_STAT(g_mesh_exact);
  if (exact) *exact = true;
  return impl_->exactSigned(p_GQ, impl_->seedTriangle(p_GQ));
}

double MeshSdf::lowerBound(const Eigen::Vector3d& p_GQ, double enough) const {
  MESH_STAT(g_mesh_bounded);
  return impl_->lowerBound(p_GQ, enough);
}
double MeshSdf::gridSpacing() const { return impl_->h; }

double MeshSdf::seedBound(const Eigen::Vector3d& p_GQ) const {
  int triangle;
  return seedBound(p_GQ, &triangle);
}

double MeshSdf::signedDistanceFrom(const Eigen::Vector3d& p_GQ, int triangle) const {
  return signedDistanceFrom(p_GQ, triangle, nullptr);
}

double MeshSdf::triangleDistance(const Eigen::Vector3d& p_GQ, int triangle) const {
  if (triangle < 0 || triangle >= static_cast<int>(impl_->tris.size())) {
    throw std::invalid_argument("MeshSdf::triangleDistance: expected a triangle index below " +
                                std::to_string(impl_->tris.size()) + ", got " + std::to_string(triangle));
  }
  const Impl::Tri& t = impl_->tris[triangle];
  return (p_GQ - closestPointOnTriangle(p_GQ, t.a, t.b, t.c)).norm();
}

double MeshSdf::signedDistanceFrom(const Eigen::Vector3d& p_GQ, int triangle, int* hint) const {
  MESH_STAT(g_mesh_exact);
  if (triangle < 0 || triangle >= static_cast<int>(impl_->tris.size())) triangle = impl_->seedTriangle(p_GQ);
  return impl_->exactSigned(p_GQ, triangle, hint);
}

double MeshSdf::seedBound(const Eigen::Vector3d& p_GQ, int* triangle) const {
  // The tree leaves that hold the nearest triangles of the corners of p's grid cell (one of those
  // is nearly always p's own nearest): 1 to 3 leaves of 16, measured at once in float. The nearest
  // lane is then measured in double, so the bound is the exact distance to a real triangle, and
  // never looser than the corners' triangles alone would give (up to float rounding, below 1 um).
  const Impl& m = *impl_;
  MESH_STAT(g_mesh_seed);
  const Eigen::Vector3d c = p_GQ.cwiseMax(m.origin).cwiseMin(m.far);
  const Eigen::Vector3d t = (c - m.origin) * m.inv_h;
  const int i = std::clamp(static_cast<int>(t.x()), 0, m.dims.x() - 2);
  const int j = std::clamp(static_cast<int>(t.y()), 0, m.dims.y() - 2);
  const int k = std::clamp(static_cast<int>(t.z()), 0, m.dims.z() - 2);
  int32_t seen[8];
  int seen_count = 0;
  float best_f = HUGE_VALF;
  int best_tri = -1;
  for (int corner = 0; corner < 8; ++corner) {
    const size_t at = (static_cast<size_t>(k + (corner >> 2)) * m.dims.y() + j + ((corner >> 1) & 1)) * m.dims.x() + i + (corner & 1);
    const int32_t leaf = m.tri_leaf[m.grid_tri[at]];
    if (std::find(seen, seen + seen_count, leaf) != seen + seen_count) continue;
    seen[seen_count++] = leaf;
    MESH_STAT(g_mesh_seed_leaves);
    const Impl::Leaf& l = m.leaves[leaf];
    Impl::VecF d_sq;
    Impl::leafDistanceSq(l, p_GQ, d_sq);
    const float lowest = Impl::horizontalMin(d_sq);
    if (best_tri < 0 || lowest < best_f) {
      const uint32_t at_lowest = Impl::lanesBelow(d_sq, std::nextafter(lowest, HUGE_VALF));
      best_f = lowest;
      best_tri = l.tri[at_lowest != 0 ? __builtin_ctz(at_lowest) : 0];
    }
  }
  *triangle = best_tri;
  const Impl::Tri& T = m.tris[best_tri];
  return (p_GQ - closestPointOnTriangle(p_GQ, T.a, T.b, T.c)).norm();
}

MeshSdfGroup::MeshSdfGroup(const std::vector<const MeshSdf*>& meshes) {
  if (meshes.empty() || meshes.size() > static_cast<size_t>(kMax)) {
    throw std::invalid_argument("MeshSdfGroup: expected 1 to " + std::to_string(kMax) + " meshes, got " +
                                std::to_string(meshes.size()));
  }
  for (const MeshSdf* m : meshes) {
    if (!m) throw std::invalid_argument("MeshSdfGroup: expected meshes, got a null pointer");
  }
  n_ = static_cast<int>(meshes.size());
  for (int l = 0; l < kMax; ++l) {
    const MeshSdf::Impl& m = *meshes[static_cast<size_t>(std::min(l, n_ - 1))]->impl_;
    if (l < n_) meshes_[l] = meshes[static_cast<size_t>(l)];
    for (int a = 0; a < 3; ++a) {
      origin_h_[a][l] = m.origin[a] * m.inv_h;
      last_[a][l] = m.dims[a] - 1;
    }
    h_[l] = m.h;
    inv_h_[l] = m.inv_h;
    stride_y_[l] = m.dims.x();
    stride_z_[l] = static_cast<double>(m.dims.x()) * m.dims.y();
  }
}

void MeshSdfGroup::lowerBounds(const Eigen::Vector3d& p_GQ, double enough, double* out, int* vertices, bool* exact) const {
  // MeshSdf::Impl::lowerBound, lane by lane: the clamp to the grid's box, the nearest node and
  // both roots in vectors; the loads of each mesh's node and plane, and the far field where it is
  // needed, per mesh.
  using V = double __attribute__((vector_size(8 * kMax)));
  auto load = [](const double* x) {
    V v;
    std::memcpy(&v, x, sizeof v);
    return v;
  };
  auto root = [](V v) {
#if defined(__AVX__)
    static_assert(kMax == 4, "the root below takes 4 doubles");
    const __m256d r = _mm256_sqrt_pd(reinterpret_cast<__m256d>(v));
    return reinterpret_cast<V>(r);
#else
    for (int l = 0; l < kMax; ++l) v[l] = std::sqrt(v[l]);
    return v;
#endif
  };
  auto trunc = [](V v) {
#if defined(__AVX__)
    return reinterpret_cast<V>(_mm256_round_pd(reinterpret_cast<__m256d>(v), _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC));
#else
    for (int l = 0; l < kMax; ++l) v[l] = std::trunc(v[l]);
    return v;
#endif
  };
  // In node units: p from the grid's origin (q), clamped to the grid (t, the box point nearest to
  // p), its nearest node i; so the clamp, the node and both distances are one short chain of
  // vector operations (in metres, the clamp and a round trip through integers came first).
  // t >= 0, so the truncation is the scalar bound's (int)(t + 0.5); t <= last keeps i on the grid
  // (a NaN point clamps to node 0).
  V node_sq = {}, out_sq = {}, index = {};
  const V h = load(h_), inv_h = load(inv_h_);
  for (int a = 0; a < 3; ++a) {
    const V last = load(last_[a]);
    const V q = p_GQ[a] * inv_h - load(origin_h_[a]);
    V t = q > 0 ? q : V{};
    t = t < last ? t : last;
    const V i = trunc(t + 0.5);
    const V dn = t - i, dp = q - t;
    node_sq += dn * dn;
    out_sq += dp * dp;
    index += i * (a == 0 ? V{} + 1.0 : a == 1 ? load(stride_y_) : load(stride_z_));
  }
  // Back to metres. Rounding: q carries that of p / h (p * inv_h, and inv_h itself) and the squares
  // and sums a few ulps more, under 1.2e-15 of out_sq; shrunk by 4e-15 it stays below the true
  // squared distance from the box, however far off p is. (node_sq's few ulps, below 1e-17 m, are
  // within kGridSlack.)
  node_sq *= h * h;
  out_sq *= h * h * (1 - 4e-15);
  const V node_dist = root(node_sq), out_dist = root(out_sq);
  V g = {};
  int32_t facet[kMax] = {};
  for (int l = 0; l < n_; ++l) {
    const MeshSdf::Impl& m = *meshes_[l]->impl_;
    const MeshSdf::Impl::GridNode gn = m.grid[static_cast<size_t>(index[l])];
    g[l] = gn.g;
    facet[l] = gn.facet;
  }
  const V lb_c = g - node_dist - MeshSdf::Impl::kGridSlack;
  const V lb_out = lb_c > out_dist ? lb_c : out_dist;
  for (int l = 0; l < n_; ++l) {
    if (exact) exact[l] = false;
    out[l] = meshes_[l]->impl_->tighten(p_GQ, out_sq[l] > 0 ? lb_out[l] : lb_c[l], lb_c[l], facet[l], out_sq[l], enough,
                                        vertices ? &vertices[l] : nullptr, exact ? &exact[l] : nullptr);
  }
}

BoundingSphere boundingSphere(const Shape& shape) {
  BoundingSphere b;
  if (const auto* box = std::get_if<Box>(&shape)) {
    b.radius = box->size.norm() / 2;
  } else if (const auto* cyl = std::get_if<Cylinder>(&shape)) {
    b.radius = std::hypot(cyl->radius, cyl->length / 2);
  } else if (const auto* sphere = std::get_if<Sphere>(&shape)) {
    b.radius = sphere->radius;
  } else {
    const auto& mesh = std::get<MeshPtr>(shape);
    Eigen::AlignedBox3d box;
    for (const auto& v : mesh->vertices) box.extend(v);
    b.center = box.center();
    for (const auto& v : mesh->vertices) b.radius = std::max(b.radius, (v - b.center).norm());
  }
  return b;
}

ShapeSdf::ShapeSdf(const Shape& shape) : shape_(shape) {
  const BoundingSphere b = boundingSphere(shape);
  bound_center_ = b.center;
  bound_radius_ = b.radius;
  if (const auto* mesh = std::get_if<MeshPtr>(&shape)) mesh_ = std::make_shared<MeshSdf>(*mesh);
}

double ShapeSdf::signedDistance(const Eigen::Vector3d& p_GQ) const {
  if (mesh_) return mesh_->signedDistance(p_GQ);
  return std::visit(
      [&](const auto& s) -> double {
        if constexpr (std::is_same_v<std::decay_t<decltype(s)>, MeshPtr>) {
          return 0;  // unreachable: meshes go through mesh_
        } else {
          return swept::signedDistance(s, p_GQ);
        }
      },
      shape_);
}

}  // namespace swept
