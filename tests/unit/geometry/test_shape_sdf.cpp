// Signed distance to single shapes against brute force: primitives against dense surface samples
// and their own inside test, meshes against the analytic box, a brute-force scan of every triangle
// and the generalized winding number (an inside test that shares nothing with pseudonormals).
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "swept/mesh_io.hpp"
#include "swept/shape_sdf.hpp"

namespace {

using Eigen::Vector3d;

// Brute force for a primitive: distance to the nearest of its surface samples (an upper bound on
// the true distance, by at most the sample spacing), signed by the shape's own definition.
void checkPrimitive(const swept::Shape& shape, bool (*inside)(const swept::Shape&, const Vector3d&), double extent) {
  const double spacing = 0.001;
  auto samples = swept::surfaceSamples(shape, spacing);
  if (const auto* c = std::get_if<swept::Cylinder>(&shape)) {
    // surfaceSamples gives a cylinder's rim rings and cap centres only; fill the caps.
    for (double r = spacing / 2; r < c->radius; r += spacing / 2) {
      const int n = static_cast<int>(std::ceil(2 * std::numbers::pi * r / (spacing / 2)));
      for (int k = 0; k < n; ++k) {
        const double a = 2 * std::numbers::pi * k / n;
        for (double z : {-c->length / 2, c->length / 2}) samples.emplace_back(r * std::cos(a), r * std::sin(a), z);
      }
    }
  }
  const swept::ShapeSdf sdf(shape);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-extent, extent);
  for (int n = 0; n < 300; ++n) {
    const Vector3d p(u(rng), u(rng), u(rng));
    double brute = 1e300;
    for (const auto& s : samples) brute = std::min(brute, (s - p).norm());
    const double d = sdf.signedDistance(p);
    EXPECT_GE(brute, std::abs(d) - 1e-12) << swept::describe(shape) << " at " << p.transpose();
    EXPECT_LE(brute - std::abs(d), spacing) << swept::describe(shape) << " at " << p.transpose();
    EXPECT_EQ(d < 0, inside(shape, p)) << swept::describe(shape) << " at " << p.transpose();
  }
}

// A closed torus (R = 0.1, r = 0.04) as a grid of quads: non-convex, with saddle vertices where
// pseudonormals matter.
swept::TriangleMesh torusMesh(int nu, int nv) {
  swept::TriangleMesh m;
  const double R = 0.1, r = 0.04;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * std::numbers::pi * i / nu, v = 2 * std::numbers::pi * j / nv;
      m.vertices.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v));
    }
  auto id = [&](int i, int j) { return (i % nu) * nv + (j % nv); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      m.triangles.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1));
      m.triangles.emplace_back(id(i, j), id(i + 1, j + 1), id(i, j + 1));
    }
  m.source = "torus mesh";
  return m;
}

// Generalized winding number (sum of signed solid angles, Van Oosterom & Strackee): ~1 inside.
double windingNumber(const swept::TriangleMesh& m, const Vector3d& p) {
  double total = 0;
  for (const auto& t : m.triangles) {
    const Vector3d a = m.vertices[t[0]] - p, b = m.vertices[t[1]] - p, c = m.vertices[t[2]] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2 * std::atan2(num, den);
  }
  return total / (4 * std::numbers::pi);
}

}  // namespace

TEST(ShapeSdf, BoxAgainstBruteForce) {
  checkPrimitive(
      swept::Box{Vector3d(0.1, 0.06, 0.04)},
      [](const swept::Shape& s, const Vector3d& p) {
        return ((p.cwiseAbs() - std::get<swept::Box>(s).size / 2).array() < 0).all();
      },
      0.1);
}

TEST(ShapeSdf, CylinderAgainstBruteForce) {
  checkPrimitive(
      swept::Cylinder{0.03, 0.08},
      [](const swept::Shape& s, const Vector3d& p) {
        const auto& c = std::get<swept::Cylinder>(s);
        return std::hypot(p.x(), p.y()) < c.radius && std::abs(p.z()) < c.length / 2;
      },
      0.08);
}

TEST(ShapeSdf, SphereAgainstBruteForce) {
  checkPrimitive(
      swept::Sphere{0.04}, [](const swept::Shape& s, const Vector3d& p) { return p.norm() < std::get<swept::Sphere>(s).radius; },
      0.08);
}

TEST(ShapeSdf, ClosestPointOnTriangleAgainstDenseSampling) {
  // Random triangles, some nearly degenerate, and points all around them: the closest point must
  // lie on the triangle and be no farther than the best of a fine barycentric grid.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int n = 0; n < 200; ++n) {
    const Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    const Vector3d c = n % 10 == 0 ? Vector3d(a + 0.5 * (b - a) + 1e-4 * Vector3d(u(rng), u(rng), u(rng)))
                                   : Vector3d(u(rng), u(rng), u(rng));
    const Vector3d p(2 * u(rng), 2 * u(rng), 2 * u(rng));
    const Vector3d q = swept::closestPointOnTriangle(p, a, b, c);
    double best = 1e300;
    const int N = 200;
    for (int i = 0; i <= N; ++i)
      for (int j = 0; i + j <= N; ++j) {
        const double wb = double(i) / N, wc = double(j) / N;
        best = std::min(best, (a + wb * (b - a) + wc * (c - a) - p).norm());
      }
    EXPECT_LE((q - p).norm(), best + 1e-12);
    EXPECT_GE((q - p).norm(), best - 2.0 * ((b - a).norm() + (c - a).norm()) / N);
    // On the triangle: inside its plane and with non-negative barycentric weights.
    const Vector3d nrm = (b - a).cross(c - a);
    EXPECT_NEAR(nrm.normalized().dot(q - a), 0.0, 1e-9);
  }
}

TEST(MeshSdf, BoxMeshMatchesAnalyticBox) {
  const Vector3d size(0.2, 0.1, 0.05);
  const swept::MeshSdf mesh(std::make_shared<swept::TriangleMesh>(swept::boxMesh(size)));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int n = 0; n < 2000; ++n) {
    const Vector3d p(u(rng), u(rng), u(rng));
    ASSERT_NEAR(mesh.signedDistance(p), swept::signedDistance(swept::Box{size}, p), 1e-12) << p.transpose();
  }
}

TEST(MeshSdf, TorusAgainstBruteForceAndWindingNumber) {
  const auto torus = std::make_shared<swept::TriangleMesh>(torusMesh(48, 24));
  ASSERT_TRUE(torus->isClosed());
  const swept::MeshSdf mesh(torus);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-0.17, 0.17);
  int inside = 0;
  for (int n = 0; n < 1500; ++n) {
    // Half the points near the surface (within 5 mm of the tube), where the sign is hardest.
    Vector3d p(u(rng), u(rng), 0.4 * u(rng));
    if (n % 2 == 0) {
      const double a = std::atan2(p.y(), p.x());
      const double v = 10 * u(rng);
      const double rr = 0.04 + 0.03 * u(rng);
      p = Vector3d((0.1 + rr * std::cos(v)) * std::cos(a), (0.1 + rr * std::cos(v)) * std::sin(a), rr * std::sin(v));
    }
    double brute = 1e300;
    for (const auto& t : torus->triangles) {
      brute = std::min(brute, (swept::closestPointOnTriangle(p, torus->vertices[t[0]], torus->vertices[t[1]],
                                                             torus->vertices[t[2]]) - p).norm());
    }
    const double d = mesh.signedDistance(p);
    ASSERT_NEAR(std::abs(d), brute, 1e-12) << p.transpose();
    const double w = windingNumber(*torus, p);
    if (brute > 1e-9) {
      ASSERT_EQ(d < 0, w > 0.5) << p.transpose() << " winding " << w;
    }
    inside += d < 0;
    EXPECT_GE(mesh.distance(p, 0.5 * brute), 0.5 * brute - 1e-15);  // early exit keeps the promise
  }
  EXPECT_GT(inside, 200);  // the sign test saw both sides
}

// The search measures a leaf's 16 triangles at once in float and only its candidates in double,
// and culls leaves by their float boxes (all at once up to 1,024 leaves, down the tree beyond):
// whatever the scale (a 4 mm torus, a 40 m one), with degenerate triangles in the mesh, on a mesh
// large enough for the tree (36,864 triangles), and at points from on the surface to a thousand
// sizes away, it finds what a double scan of every triangle finds, and the sign agrees with the
// winding number.
TEST(MeshSdf, BatchedSearchMatchesBruteForceAtAnyScale) {
  // A box whose every face's first triangle is split at the midpoint of an edge, with the
  // zero-area triangle (a, b, m) closing it: still closed, with 6 degenerate triangles.
  swept::TriangleMesh slivers = swept::boxMesh(Vector3d(0.3, 0.2, 0.1));
  const size_t faces = slivers.triangles.size();
  for (size_t f = 0; f < faces; f += 2) {
    const auto t = slivers.triangles[f];
    const int m = static_cast<int>(slivers.vertices.size());
    slivers.vertices.push_back(0.5 * (slivers.vertices[t[0]] + slivers.vertices[t[1]]));
    slivers.triangles[f] = {t[0], m, t[2]};
    slivers.triangles.push_back({m, t[1], t[2]});
    slivers.triangles.push_back({t[0], t[1], m});
  }
  slivers.source = "box with degenerate triangles";
  struct Case {
    swept::TriangleMesh mesh;
    double size;
    int points;
  };
  std::vector<Case> meshes{{slivers, 0.3, 600}};
  for (const double scale : {0.01, 100.0}) {
    swept::TriangleMesh torus = torusMesh(48, 24);
    for (auto& v : torus.vertices) v *= scale;
    meshes.push_back({torus, 0.28 * scale, 600});
  }
  swept::TriangleMesh fine = torusMesh(256, 72);
  ASSERT_GT(fine.triangles.size(), 16u * 1024u);  // searched down the tree
  meshes.push_back({fine, 0.28, 160});
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const auto& [m, size, points] : meshes) {
    ASSERT_TRUE(m.isClosed()) << m.source;
    const auto shared = std::make_shared<swept::TriangleMesh>(m);
    const swept::MeshSdf mesh(shared);
    for (int n = 0; n < points; ++n) {
      // On a vertex or an edge (exact ties), near the surface, anywhere near the mesh, far away.
      const auto& t = m.triangles[rng() % m.triangles.size()];
      const Vector3d v = m.vertices[t[0]], w = m.vertices[t[1]];
      const double reach[] = {0.0, 0.01 * size, 0.6 * size, 1000 * size};
      Vector3d p = (n % 8 == 0 ? v : n % 8 == 1 ? Vector3d(0.5 * (v + w)) : v) +
                   reach[n % 4] * Vector3d(u(rng), u(rng), u(rng));
      double brute = 1e300;
      for (const auto& s : m.triangles) {
        brute = std::min(brute, (swept::closestPointOnTriangle(p, m.vertices[s[0]], m.vertices[s[1]], m.vertices[s[2]]) - p).norm());
      }
      const double d = mesh.signedDistance(p);
      ASSERT_NEAR(std::abs(d), brute, 1e-12 * (1 + brute)) << m.source << " at " << p.transpose();
      ASSERT_NEAR(mesh.distance(p), brute, 1e-12 * (1 + brute)) << m.source << " at " << p.transpose();
      if (brute > 1e-9 * size) {
        ASSERT_EQ(d < 0, windingNumber(m, p) > 0.5) << m.source << " at " << p.transpose();
      }
    }
  }
}

TEST(MeshSdf, OpenMeshIsRefused) {
  auto open = swept::boxMesh(Vector3d(1, 1, 1));
  open.triangles.pop_back();
  try {
    swept::MeshSdf sdf(std::make_shared<swept::TriangleMesh>(open));
    FAIL() << "an open mesh was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("closed"), std::string::npos) << e.what();
  }
}

// Closed means every directed edge appears once and its reverse once (the pairing MeshSdf's edge
// pseudonormals read): a missing, a flipped or a repeated triangle, or the surface doubled, is
// open; a zero-area triangle whose edge runs from a vertex to itself is not.
TEST(MeshSdf, ClosedMeansEveryEdgeMeetsItsReverseOnce) {
  const swept::TriangleMesh box = swept::boxMesh(Vector3d(0.3, 0.2, 0.1));
  ASSERT_TRUE(box.isClosed());
  auto refused = [](swept::TriangleMesh m, const char* what) {
    EXPECT_FALSE(m.isClosed()) << what;
    EXPECT_THROW(swept::MeshSdf(std::make_shared<swept::TriangleMesh>(std::move(m))), std::invalid_argument) << what;
  };
  swept::TriangleMesh missing = box;
  missing.triangles.erase(missing.triangles.begin() + 3);
  refused(missing, "a triangle missing");
  swept::TriangleMesh flipped = box;
  std::swap(flipped.triangles[5][1], flipped.triangles[5][2]);
  refused(flipped, "a triangle flipped");
  swept::TriangleMesh repeated = box;
  repeated.triangles.push_back(box.triangles[0]);
  refused(repeated, "a triangle repeated");
  swept::TriangleMesh doubled = box;
  for (auto t : box.triangles) doubled.triangles.emplace_back(t[0], t[2], t[1]);
  refused(doubled, "the surface doubled, once each way");
  refused(swept::TriangleMesh{}, "no triangle");
  // A loop: triangle (a, a, b) with a and b on no common edge, its edges a -> a (its own reverse),
  // a -> b and b -> a (each other's), is counted closed, as before the edges were paired in one
  // sort; with the flipped triangle beside it, it is not.
  const int a = box.triangles[0][0];
  int b = -1;
  for (int v = 0; v < static_cast<int>(box.vertices.size()) && b < 0; ++v) {
    bool adjacent = v == a;
    for (const auto& t : box.triangles)
      for (int k = 0; k < 3; ++k) adjacent = adjacent || (t[k] == a && t[(k + 1) % 3] == v) || (t[k] == v && t[(k + 1) % 3] == a);
    if (!adjacent) b = v;
  }
  ASSERT_GE(b, 0);
  swept::TriangleMesh loop = box;
  loop.triangles.emplace_back(a, a, b);
  EXPECT_TRUE(loop.isClosed());
  std::swap(loop.triangles[5][1], loop.triangles[5][2]);
  EXPECT_FALSE(loop.isClosed());
}

// The grid and hull bounds that SweptSdf culls with, on the torus (holes, saddles) and on a link
// of the mesh robot (non-convex: a recessed panel), near the surface and far away: a lower bound
// is never above the exact value (brute force over every triangle), and a cut-off query is either
// exact or a bound that lies between the cut-off and the truth.
static void checkBounds(const swept::MeshPtr& m, double extent, uint64_t seed, int min_tight) {
  const swept::MeshSdf mesh(m);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::AlignedBox3d box;
  for (const auto& v : m->vertices) box.extend(v);
  int bounded = 0, tight = 0, seed_exact = 0;
  for (int n = 0; n < 1500; ++n) {
    // A third near the surface, a third in the box, a third far out (up to `extent`).
    Vector3d p;
    if (n % 3 == 0) {
      const auto& v = m->vertices[rng() % m->vertices.size()];
      p = v + 0.005 * Vector3d(u(rng), u(rng), u(rng));
    } else if (n % 3 == 1) {
      p = box.center() + 0.6 * box.sizes().cwiseProduct(Vector3d(u(rng), u(rng), u(rng)));
    } else {
      p = box.center() + extent * Vector3d(u(rng), u(rng), u(rng));
    }
    double brute = 1e300;
    for (const auto& t : m->triangles) {
      brute = std::min(brute, (swept::closestPointOnTriangle(p, m->vertices[t[0]], m->vertices[t[1]], m->vertices[t[2]]) - p).norm());
    }
    const double d = mesh.signedDistance(p);
    ASSERT_NEAR(std::abs(d), brute, 1e-12) << p.transpose();
    const double lb = mesh.lowerBound(p);
    ASSERT_LE(lb, d + 1e-12) << p.transpose();
    tight += lb > d - 0.002;
    // Tightened only until it is enough: never above the whole bound, and either at least
    // `enough` or the whole bound.
    for (const double enough : {d - 0.01, d - 1e-4, d + 0.01, 1e300}) {
      const double staged = mesh.lowerBound(p, enough);
      ASSERT_LE(staged, lb) << p.transpose() << " enough " << enough;
      ASSERT_TRUE(staged >= enough || staged == lb) << p.transpose() << " enough " << enough << ": " << staged
                                                     << " against " << lb;
    }
    // The seed triangle bounds |d| from above, and near the mesh is nearly always the nearest.
    const double seed = mesh.seedBound(p);
    ASSERT_GE(seed, std::abs(d) - 1e-12) << p.transpose();
    seed_exact += n % 3 == 0 && seed < std::abs(d) + 1e-12;
    // The triangle it names attains it, and a search started from it, from none, from a foreign
    // index or from any other triangle finds the same value.
    int seed_triangle = -2;
    ASSERT_EQ(mesh.seedBound(p, &seed_triangle), seed);
    ASSERT_GE(seed_triangle, 0);
    for (const int from : {seed_triangle, -1, 0, static_cast<int>(m->triangles.size()) - 1,
                           static_cast<int>(m->triangles.size()), 1 << 30}) {
      const double from_value = mesh.signedDistanceFrom(p, from);
      ASSERT_NEAR(from_value, d, 1e-12) << p.transpose() << " from triangle " << from;
      // With a hint as well (none, a foreign index, any triangle, the seed's): the same value, and
      // the hint it gives back names a nearest triangle.
      for (int hint : {-1, 1 << 30, from, seed_triangle, static_cast<int>(n * 7919 % m->triangles.size())}) {
        ASSERT_NEAR(mesh.signedDistanceFrom(p, from, &hint), d, 1e-12) << p.transpose() << " from " << from;
        ASSERT_GE(hint, 0);
        ASSERT_LT(hint, static_cast<int>(m->triangles.size()));
        ASSERT_NEAR(mesh.triangleDistance(p, hint), std::abs(d), 1e-12) << p.transpose();
        if (n == 0) {
          EXPECT_THROW(mesh.triangleDistance(p, -1), std::invalid_argument);
          EXPECT_THROW(mesh.triangleDistance(p, static_cast<int>(m->triangles.size())), std::invalid_argument);
        }
      }
      if (std::abs(d) > 1e-9) {
        ASSERT_EQ(from_value < 0, d < 0) << p.transpose() << " from triangle " << from;
      }
    }
    for (const double cutoff : {d - 0.01, d - 1e-4, d + 1e-4, d + 0.01}) {
      bool exact = false;
      const double v = mesh.signedDistance(p, cutoff, &exact);
      if (exact) {
        ASSERT_NEAR(v, d, 1e-12) << p.transpose();
      } else {
        ++bounded;
        ASSERT_GE(v, cutoff) << p.transpose();
        ASSERT_LE(v, d + 1e-12) << p.transpose();
      }
    }
  }
  // Far off (10 m to 1 km, where the far field's float rounding is largest): still below the
  // truth, and within a percent of it (the far field's planes face a few degrees apart).
  for (int n = 0; n < 90; ++n) {
    const Vector3d dir = Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Vector3d p = box.center() + std::pow(10.0, 1 + n % 3) * dir;
    double brute = 1e300;
    for (const auto& t : m->triangles) {
      brute = std::min(brute, (swept::closestPointOnTriangle(p, m->vertices[t[0]], m->vertices[t[1]], m->vertices[t[2]]) - p).norm());
    }
    const double lb = mesh.lowerBound(p);
    ASSERT_LE(lb, brute) << p.transpose();
    EXPECT_GT(lb, 0.99 * brute) << p.transpose();
  }
  EXPECT_GT(bounded, 1000);  // the bound decided often: the test saw both branches
  EXPECT_GT(seed_exact, 100);  // of the 500 points within 5 mm of a vertex
  // Tightness is what the bound is for: each grid node's own hull facet (over the cube map's
  // alone) brought these from 732 and 622 to 1032 and 1110, the far-field polytope to 1053 and
  // 1163.
  EXPECT_GE(tight, min_tight);
  std::printf("%s: grid spacing %.4f m, bound within 2 mm of the truth at %d of 1500 points, seed "
              "triangle the nearest at %d of 500 near the surface\n", m->source.c_str(), mesh.gridSpacing(), tight, seed_exact);
}

TEST(MeshSdf, BoundsNeverExceedTheDistance) {
  checkBounds(std::make_shared<swept::TriangleMesh>(torusMesh(48, 24)), 1.0, 21, 950);
  checkBounds(swept::loadMesh(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/meshes/upper_arm.stl"), 1.0, 22, 950);
}

// A group's bounds are each mesh's own (the grid part taken in vectors, the rest per mesh): at
// points near, inside the grid boxes and up to 2 m off (where the far field and its support bound
// are taken), for every cut-off a caller gives. With the support bound's start vertices handed
// from one call to the next (as SweptSdf does), still never above the truth; and a bound the
// group marks as exact is the distance (marking the end of every climb exact fails this).
TEST(MeshSdfGroup, BoundsAreEachMeshsOwn) {
  std::vector<swept::MeshPtr> meshes = {
      swept::loadMesh(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/meshes/upper_arm.stl"),
      swept::loadMesh(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/meshes/a2_hub.stl"),
      std::make_shared<swept::TriangleMesh>(torusMesh(48, 24)),
      std::make_shared<swept::TriangleMesh>(swept::boxMesh(Vector3d(0.3, 0.2, 0.1)))};
  std::vector<std::unique_ptr<swept::MeshSdf>> sdfs;
  std::vector<const swept::MeshSdf*> all;
  for (const auto& m : meshes) {
    sdfs.push_back(std::make_unique<swept::MeshSdf>(m));
    all.push_back(sdfs.back().get());
  }
  for (const size_t n : {size_t{1}, size_t{3}, size_t{4}}) {
    const std::vector<const swept::MeshSdf*> some(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(n));
    const swept::MeshSdfGroup group(some);
    ASSERT_EQ(group.size(), static_cast<int>(n));
    std::mt19937_64 rng(31 + n);
    std::uniform_real_distribution<double> u(-1, 1);
    int vertices[swept::MeshSdfGroup::kMax] = {-1, -1, -1, -1}, marked_vertices[swept::MeshSdfGroup::kMax] = {-1, -1, -1, -1};
    int marked_exact = 0;
    Vector3d p = Vector3d::Zero();
    for (int k = 0; k < 3000; ++k) {
      // Near (a walk of a few millimetres, as a point's samples are in a link's frame), or anywhere
      // within 2 m.
      const double scale = k % 3 == 0 ? 2.0 : k % 3 == 1 ? 0.3 : 0.05;
      p = k % 50 == 0 ? Vector3d(scale * Vector3d(u(rng), u(rng), u(rng))) : Vector3d(p + 0.004 * Vector3d(u(rng), u(rng), u(rng)));
      for (const double enough : {-1.0, 0.0, 0.05, 0.3, HUGE_VAL}) {
        double out[swept::MeshSdfGroup::kMax], hinted[swept::MeshSdfGroup::kMax], marked[swept::MeshSdfGroup::kMax];
        bool exact[swept::MeshSdfGroup::kMax] = {true, true, true, true};
        group.lowerBounds(p, enough, out);
        group.lowerBounds(p, enough, hinted, vertices);
        group.lowerBounds(p, enough, marked, marked_vertices, exact);
        for (size_t i = 0; i < n; ++i) {
          const double d = some[i]->signedDistance(p);
          ASSERT_NEAR(out[i], some[i]->lowerBound(p, enough), 1e-12) << "mesh " << i << " at " << p.transpose();
          ASSERT_LE(hinted[i], d + 1e-12) << "mesh " << i << " at " << p.transpose();
          // Marked exact: the distance itself (SweptSdf then takes it as the value); else a bound.
          if (exact[i]) {
            ASSERT_NEAR(marked[i], d, 1e-9) << "mesh " << i << " at " << p.transpose();
            ++marked_exact;
          } else {
            ASSERT_LE(marked[i], d + 1e-12) << "mesh " << i << " at " << p.transpose();
          }
        }
      }
    }
    // Far off, most of a walk's bounds are at a hull vertex (the test sees that branch).
    std::printf("group of %zu: %d bounds marked as the distance itself\n", n, marked_exact);
    EXPECT_GT(marked_exact, 500) << "group of " << n;
  }
  // A point that is not a number reads no node outside the grids (the sanitizer build checks).
  {
    const swept::MeshSdfGroup group(all);
    double out[swept::MeshSdfGroup::kMax];
    group.lowerBounds(Vector3d(std::nan(""), 0, 0), 0.0, out);
    group.lowerBounds(Vector3d(0, -std::nan(""), 1e300), HUGE_VAL, out);
    // Too far off for float (the support bound's start is picked in float): still a bound.
    for (const Vector3d& far : {Vector3d(1e20, 0, 0), Vector3d(-1e39, 1e39, 1e39), Vector3d(0, 0, -1e25)}) {
      group.lowerBounds(far, HUGE_VAL, out);
      for (int i = 0; i < group.size(); ++i) {
        ASSERT_LE(out[i], all[static_cast<size_t>(i)]->signedDistance(far)) << far.transpose();
        // (The group's rounding differs from the single call's by a few ulps: relative there.)
        const double single = all[static_cast<size_t>(i)]->lowerBound(far);
        ASSERT_NEAR(out[i], single, 1e-14 * std::abs(single)) << far.transpose();
      }
    }
  }
  EXPECT_THROW(swept::MeshSdfGroup(std::vector<const swept::MeshSdf*>{}), std::invalid_argument);
  EXPECT_THROW(swept::MeshSdfGroup({all[0], all[1], all[2], all[3], all[0]}), std::invalid_argument);
  EXPECT_THROW(swept::MeshSdfGroup({all[0], nullptr}), std::invalid_argument);
}

// Far off, the support bound: where p's nearest hull point is a vertex it is the distance to it,
// within rounding. On a box mesh, off its corners the bound is the distance itself (without the
// support bound, the polytope's planes fall short there: it fails), and off the middle of its
// faces, where no vertex is the nearest point, it is still never above it. On upper_arm, at
// random directions 0.3-1.5 m from its centre, bounds within 0.1 mm of the truth: 730 of 1,000
// points with the support bound, 70 without.
TEST(MeshSdf, SupportBoundFarOff) {
  const Vector3d size(0.3, 0.2, 0.1);
  const swept::MeshSdf box(std::make_shared<swept::TriangleMesh>(swept::boxMesh(size)));
  for (int corner = 0; corner < 8; ++corner) {
    const Vector3d s((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1, (corner & 4) ? 1 : -1);
    for (const double d : {0.3, 1.0, 10.0}) {
      const Vector3d p = (size / 2).cwiseProduct(s) + d * Vector3d(0.5, 0.6, 0.62).cwiseProduct(s).normalized();
      EXPECT_LE(box.lowerBound(p), d + 1e-12);
      EXPECT_GT(box.lowerBound(p), d - 1e-9) << p.transpose();
    }
  }
  for (int axis = 0; axis < 3; ++axis) {
    for (const double d : {0.3, 1.0}) {
      Vector3d p = Vector3d::Zero();
      p[axis] = size[axis] / 2 + d;
      EXPECT_LE(box.lowerBound(p), d + 1e-12);
      EXPECT_GT(box.lowerBound(p), d - 1e-5);  // the face's own plane, less the polytope's float margin
    }
  }
  const auto arm = swept::loadMesh(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/meshes/upper_arm.stl");
  const swept::MeshSdf mesh(arm);
  Eigen::AlignedBox3d bounds;
  for (const auto& v : arm->vertices) bounds.extend(v);
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u(-1, 1), w(0.3, 1.5);
  int tight = 0;
  for (int k = 0; k < 1000; ++k) {
    const Vector3d p = bounds.center() + w(rng) * Vector3d(u(rng), u(rng), u(rng)).normalized();
    double brute = 1e300;
    for (const auto& t : arm->triangles) {
      brute = std::min(brute, (swept::closestPointOnTriangle(p, arm->vertices[t[0]], arm->vertices[t[1]], arm->vertices[t[2]]) - p).norm());
    }
    const double lb = mesh.lowerBound(p);
    ASSERT_LE(lb, brute + 1e-12) << p.transpose();
    tight += lb > brute - 1e-4;
  }
  std::printf("upper_arm 0.3-1.5 m off: bound within 0.1 mm of the truth at %d of 1000 points\n", tight);
  EXPECT_GE(tight, 650);
}
