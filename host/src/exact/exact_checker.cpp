// ExactChecker on FCL 0.7. Every narrow-phase query goes through GST_LIBCCD: Debian's FCL is built
// with assertions on, and the GST_INDEP solver asserts (aborts the process) on box-capsule,
// box-cylinder, mesh-octree and other pairs we meet (PLATFORM.md). Every shape pair this file can
// create (box, cylinder, sphere, convex, BVH mesh, octree) was tried with libccd on Debian's build.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

#include <fcl/fcl.h>
#include <octomap/octomap.h>

#include "swept/error.hpp"
#include "swept/exact_checker.hpp"
#include "swept/kinematics.hpp"
#include "certifier.hpp"
#include "reproduction.hpp"

namespace swept {

const char* toString(CheckMode mode) {
  switch (mode) {
    case CheckMode::Discrete: return "discrete";
    case CheckMode::Decision: return "decision";
    case CheckMode::Certified: return "certified";
  }
  return "?";
}

CheckMode parseCheckMode(const std::string& text) {
  if (text == "discrete") return CheckMode::Discrete;
  if (text == "decision") return CheckMode::Decision;
  if (text == "certified") return CheckMode::Certified;
  throw std::invalid_argument("check mode: expected discrete, decision or certified, got '" + text + "'");
}

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();

// What a callback needs to know about a scene or robot object; FCL's user data points here.
struct ObjectInfo {
  bool depth_known = true;  // false for BVH meshes and octrees: contact reads -1 or a denormal
  bool robot = false;
  // A robot BVH mesh's bounding polytope (a convex solid holding the mesh, posed with it): a pair
  // whose polytope is apart from the scene object and not closer than what the query needs is
  // never given to FCL's BVH traversal, which costs many triangle-box GJK runs.
  fcl::CollisionObjectd* bound = nullptr;
};

std::shared_ptr<fcl::CollisionGeometryd> convexGeometry(const TriangleMesh& mesh) {
  auto vertices = std::make_shared<std::vector<fcl::Vector3d>>(mesh.vertices.begin(), mesh.vertices.end());
  auto faces = std::make_shared<std::vector<int>>();
  faces->reserve(mesh.triangles.size() * 4);
  for (const auto& t : mesh.triangles) {
    faces->push_back(3);
    faces->insert(faces->end(), {t[0], t[1], t[2]});
  }
  return std::make_shared<fcl::Convexd>(vertices, static_cast<int>(mesh.triangles.size()), faces);
}

// FCL's BVH settings, chosen for speed: OBBRSS nodes (FCL's fastest for both collide, through the
// OBB, and distance, through the RSS; AABB or OBB alone are slower for distance, kIOS/RSS for
// collide) built with FCL's default top-down split at the mean along the OBB's main axis
// (BV_SPLIT_METHOD_MEAN; median gives no gain on link meshes and builds slower).
std::shared_ptr<fcl::CollisionGeometryd> bvhGeometry(const TriangleMesh& mesh) {
  auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  model->bv_splitter.reset(new fcl::detail::BVSplitter<fcl::OBBRSSd>(fcl::detail::SPLIT_METHOD_MEAN));
  std::vector<fcl::Vector3d> vertices(mesh.vertices.begin(), mesh.vertices.end());
  std::vector<fcl::Triangle> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) triangles.emplace_back(t[0], t[1], t[2]);
  model->beginModel(static_cast<int>(triangles.size()), static_cast<int>(vertices.size()));
  model->addSubModel(vertices, triangles);
  model->endModel();
  return model;
}

// A robot mesh's own bound (behind its link's box, in front of FCL's BVH traversal): the
// intersection of the mesh hull's supporting halfspaces in K directions spread over the sphere (a
// K-DOP), which holds the hull (so it stays conservative) with about 2K vertices instead of the
// thousands of a finely tessellated link. FCL's convex support search is linear in the vertices,
// so few vertices keep it cheap; it is tighter than a box around a cylinder or a rounded part, so
// it sits where only the few pairs the box cannot dismiss reach it. The halfspace intersection is
// a convex hull of the dual points u_i / h_i (qhull, as convexHull).
TriangleMesh boundingPolytope(const TriangleMesh& hull, int K) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& v : hull.vertices) c += v;
  c /= static_cast<double>(hull.vertices.size());
  std::vector<Eigen::Vector3d> dual;
  std::vector<Eigen::Vector3d> dirs;
  const double golden = M_PI * (3 - std::sqrt(5.0));
  for (int i = 0; i < K; ++i) {
    const double z = 1 - 2 * (i + 0.5) / K, r = std::sqrt(1 - z * z);
    const Eigen::Vector3d u(r * std::cos(golden * i), r * std::sin(golden * i), z);
    double h = -kInf;
    for (const auto& v : hull.vertices) h = std::max(h, u.dot(v - c));
    if (!(h > 1e-9)) return hull;  // degenerate (flat) hull: keep it as it is
    h = h * (1 + 1e-9) + 1e-12;  // rounding must not cut a vertex off
    dual.push_back(u / h);
  }
  const TriangleMesh dual_hull = convexHull(dual, "dual");
  std::vector<Eigen::Vector3d> corners;
  for (const auto& t : dual_hull.triangles) {
    const Eigen::Vector3d a = dual_hull.vertices[t[0]], b = dual_hull.vertices[t[1]], e = dual_hull.vertices[t[2]];
    Eigen::Vector3d n = (b - a).cross(e - a);
    const double len = n.norm();
    if (!(len > 0)) continue;
    n /= len;
    double d = n.dot(a);
    if (d < 0) {
      n = -n;
      d = -d;
    }
    if (!(d > 1e-12)) return hull;
    corners.push_back(c + n / d);
  }
  TriangleMesh out = convexHull(corners, hull.source + " as a " + std::to_string(K) + "-direction bounding polytope");
  return out;
}

// A mesh becomes a solid fcl::Convex when it bounds a convex solid (exact, with penetration
// depth), a BVH surface otherwise.
std::pair<std::shared_ptr<fcl::CollisionGeometryd>, bool> meshGeometry(const TriangleMesh& mesh) {
  if (isConvexSolid(mesh, 1e-7)) return {convexGeometry(mesh), true};
  return {bvhGeometry(mesh), false};
}

// Farthest point of a shape from the origin of the link frame, for the Certified bound.
double shapeReach(const Shape& shape, const Pose& X_LG) {
  const double centre = X_LG.translation().norm();
  if (const auto* box = std::get_if<Box>(&shape)) {
    double r = 0;
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d c((i & 1 ? 0.5 : -0.5) * box->size.x(), (i & 2 ? 0.5 : -0.5) * box->size.y(),
                              (i & 4 ? 0.5 : -0.5) * box->size.z());
      r = std::max(r, (X_LG * c).norm());
    }
    return r;
  }
  if (const auto* cyl = std::get_if<Cylinder>(&shape))
    return centre + std::hypot(cyl->radius, cyl->length / 2);
  if (const auto* sph = std::get_if<Sphere>(&shape)) return centre + sph->radius;
  const auto& mesh = *std::get<MeshPtr>(shape);
  double r = 0;
  for (const auto& v : mesh.vertices) r = std::max(r, (X_LG * v).norm());
  return r;
}

using CloudRef = Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>;

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// octomap 1.9's coordToKeyChecked: key = floor(coord / leaf) + 32768 must lie in [0, 65536). Done
// here in double before any cast to int (octomap casts first, undefined for huge coordinates).
bool octreeAddresses(double coordinate, double factor) {
  const double k = std::floor(factor * coordinate);
  return k >= -ExactLimits::kOctreeHalfLeaves && k < ExactLimits::kOctreeHalfLeaves;  // false for NaN
}

// A rotation FCL can use: orthonormal (FCL never re-normalises; a scaled matrix is other geometry).
bool rotationOk(const Pose& X) {
  const Eigen::Matrix3d R = X.linear();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 && R.determinant() > 0;
}

void requireWithinExtent(const Eigen::Vector3d& p_W, const std::string& what) {
  if (!(p_W.cwiseAbs().maxCoeff() <= ExactLimits::kMaxCoordinate))
    throw std::invalid_argument("ExactChecker: " + what + " at (" + num(p_W.x()) + ", " + num(p_W.y()) + ", " +
                                num(p_W.z()) + ") m: expected every coordinate within +-" +
                                num(ExactLimits::kMaxCoordinate) + " m (ExactLimits::kMaxCoordinate)");
}

// Geometry ExactChecker represents faithfully (ExactLimits): checked before any FCL object exists.
void checkSceneLimits(const Scene& scene, SceneGeometry geometry) {
  if (geometry == SceneGeometry::PointCloud) {
    for (Eigen::Index r = 0; r < scene.points.rows(); ++r)
      requireWithinExtent(scene.points.row(r).transpose().cast<double>(), "point " + std::to_string(r));
    return;
  }
  for (size_t i = 0; i < scene.boxes.size(); ++i) {
    const auto& b = scene.boxes[i];
    const std::string what = "box " + std::to_string(i);
    for (int a = 0; a < 3; ++a)
      if (!(b.size[a] >= ExactLimits::kMinBoxSide && b.size[a] <= ExactLimits::kMaxBoxSide))
        throw std::invalid_argument("ExactChecker: " + what + " side " + std::to_string(a) + ": expected " +
                                    num(ExactLimits::kMinBoxSide) + " .. " + num(ExactLimits::kMaxBoxSide) + " m, got " +
                                    num(b.size[a]));
    if (!rotationOk(b.X_WB)) throw std::invalid_argument("ExactChecker: " + what + ": expected a proper rotation in X_WB");
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d corner((c & 1 ? 0.5 : -0.5) * b.size.x(), (c & 2 ? 0.5 : -0.5) * b.size.y(),
                                   (c & 4 ? 0.5 : -0.5) * b.size.z());
      requireWithinExtent(b.X_WB * corner, what + " corner " + std::to_string(c));
    }
  }
  for (size_t i = 0; i < scene.meshes.size(); ++i) {
    const auto& m = scene.meshes[i];
    const std::string what = "mesh " + std::to_string(i);
    if (!rotationOk(m.X_WM)) throw std::invalid_argument("ExactChecker: " + what + ": expected a proper rotation in X_WM");
    for (size_t v = 0; v < m.mesh->vertices.size(); ++v)
      requireWithinExtent(m.X_WM * m.mesh->vertices[v], what + " vertex " + std::to_string(v));
  }
}

}  // namespace

Eigen::Index octreeUnaddressablePoint(const CloudRef& points, double leaf) {
  const double factor = 1.0 / leaf;
  for (Eigen::Index r = 0; r < points.rows(); ++r)
    for (int a = 0; a < 3; ++a)
      if (!octreeAddresses(points(r, a), factor)) return r;
  return -1;
}

double smallestOctreeLeaf(const CloudRef& points) {
  double reach = 0;
  for (Eigen::Index r = 0; r < points.rows(); ++r)
    for (int a = 0; a < 3; ++a) reach = std::max(reach, std::abs(static_cast<double>(points(r, a))));
  const double x = std::max(ExactLimits::kMinOctreeLeaf, reach / ExactLimits::kOctreeHalfLeaves);
  const double step = std::pow(10.0, std::floor(std::log10(x)) - 2);  // 3 significant digits
  double leaf = std::ceil(x / step) * step;
  while (octreeUnaddressablePoint(points, leaf) >= 0) leaf += step;  // at most a step or two
  return leaf;
}

std::string octreeLeafProblem(const CloudRef& points, double leaf, const std::string& field) {
  if (!(leaf >= ExactLimits::kMinOctreeLeaf && leaf <= ExactLimits::kMaxOctreeLeaf))
    return field + ": expected an octree leaf of " + num(ExactLimits::kMinOctreeLeaf) + " .. " +
           num(ExactLimits::kMaxOctreeLeaf) + " m, got " + num(leaf);
  for (Eigen::Index r = 0; r < points.rows(); ++r)
    if (!points.row(r).allFinite()) return field + ": point " + std::to_string(r) + " is not finite";
  const Eigen::Index bad = octreeUnaddressablePoint(points, leaf);
  if (bad < 0) return {};
  const double half = ExactLimits::kOctreeHalfLeaves * leaf;
  return field + ": an octree of leaf " + num(leaf) + " m addresses only [-" + num(half) + ", " + num(half) +
         ") m per axis around the origin (octomap: 32768 leaves each side), and point " + std::to_string(bad) + " at (" +
         num(points(bad, 0)) + ", " + num(points(bad, 1)) + ", " + num(points(bad, 2)) +
         ") m lies outside (octomap would drop it silently); expected a leaf >= " + num(smallestOctreeLeaf(points)) +
         " m for this cloud, got " + num(leaf);
}

struct ExactChecker::Impl {
  const RobotModel* robot;
  ExactCheckerOptions options;
  FkWorkspace ws;

  struct Element {
    int link;
    Pose X_LG;
    std::string name;
    std::shared_ptr<fcl::CollisionGeometryd> geometry;
    std::unique_ptr<fcl::CollisionObjectd> object;
    ObjectInfo info;
    Eigen::VectorXd lever;  // R_j per active joint
    std::shared_ptr<fcl::CollisionGeometryd> bound_geometry;  // see ObjectInfo::bound
    std::unique_ptr<fcl::CollisionObjectd> bound_object;
    ObjectInfo bound_info;
  };
  std::vector<Element> elements;

  // Broad phase for the detailed variant: per link, a tight oriented box around the convex
  // variant's hull (which holds every element of the link) stands in front of the link's elements
  // when any of them is a mesh ("the hull" below). It
  // decides alone whenever it can: hull apart means every element apart, hull farther than a
  // threshold means every element farther. Only links whose hull cannot decide touch their
  // detailed meshes, so the answers are the detailed check's.
  // What robotLowerBound learnt about a link hull at one pose: its distance to the scene was
  // `value`, exact when below `cutoff`, else only known to be >= cutoff (cutDistance).
  struct HullValue {
    double value = kInf, cutoff = -kInf;  // the default decides nothing
    // 1: the hull proves its elements no closer than `limit` (robotDistance may skip them), 0: it
    // cannot (they must be measured), -1: not known here (ask FCL).
    int decides(double limit) const {
      const bool exact = value < cutoff;
      if (limit > 0) {
        if ((exact ? value : cutoff) >= limit) return 1;
        return exact ? 0 : -1;
      }
      // limit <= 0 asks whether the hull is apart: a distance > 0 says so.
      if (exact ? value > 0 : cutoff > 0) return 1;
      return -1;
    }
    // A lower bound of the hull's distance when apart (a contact's depth bounds nothing: -inf).
    double lowerBound() const {
      const double v = value < cutoff ? value : cutoff;
      return v > 0 ? v : -kInf;
    }
  };

  struct LinkGroup {
    int hull = -1;              // index into hulls, -1: the elements are checked directly
    std::vector<int> elements;  // indices into elements
    bool blind = false;         // no element's penetration depth is known (all BVH meshes)
  };
  std::vector<LinkGroup> groups;
  std::vector<Element> hulls;

  std::vector<std::unique_ptr<fcl::CollisionObjectd>> scene_objects;
  std::vector<ObjectInfo> scene_info;  // stable addresses: reserved before objects point at it
  std::unique_ptr<fcl::DynamicAABBTreeCollisionManagerd> manager;
  std::string scene_summary;
  size_t octree_bytes = 0;

  Eigen::VectorXd q;  // scratch
  long queries = 0, mesh_queries = 0;
  void count(const fcl::CollisionObjectd* a, const fcl::CollisionObjectd* b) {
    ++queries;
    mesh_queries += a->getObjectType() == fcl::OT_BVH || b->getObjectType() == fcl::OT_BVH;
  }
  int configurations = 0;

  Impl(const RobotModel& r, const Scene& scene, const ExactCheckerOptions& o) : robot(&r), options(o), ws(r), q(r.dof()) {
    if (o.steps < 1) throw std::invalid_argument("ExactChecker: expected steps >= 1, got " + std::to_string(o.steps));
    if (!(o.octree_resolution > 0) || !std::isfinite(o.octree_resolution))
      throw std::invalid_argument("ExactChecker: expected an octree resolution > 0 m, got " + std::to_string(o.octree_resolution));
    if (o.certified_max_depth < 0 || o.certified_max_samples < 2)
      throw std::invalid_argument("ExactChecker: expected certified_max_depth >= 0 and certified_max_samples >= 2");
    scene.validate();
    checkSceneLimits(scene, o.scene_geometry);
    buildRobot();
    buildScene(scene);
  }

  void buildRobot() {
    const auto& links = robot->links();
    for (int li = 0; li < static_cast<int>(links.size()); ++li) {
      const auto& elems = robot->collision(li, options.robot_geometry);
      for (size_t k = 0; k < elems.size(); ++k) {
        const CollisionElement& ce = elems[k];
        Element e;
        e.link = li;
        e.X_LG = ce.X_LG;
        e.name = links[li].name + "/" + (ce.name.empty() ? std::to_string(k) : ce.name);
        if (const auto* box = std::get_if<Box>(&ce.shape)) {
          e.geometry = std::make_shared<fcl::Boxd>(box->size);
        } else if (const auto* cyl = std::get_if<Cylinder>(&ce.shape)) {
          e.geometry = std::make_shared<fcl::Cylinderd>(cyl->radius, cyl->length);
        } else if (const auto* sph = std::get_if<Sphere>(&ce.shape)) {
          e.geometry = std::make_shared<fcl::Sphered>(sph->radius);
        } else {
          const TriangleMesh& mesh = *std::get<MeshPtr>(ce.shape);
          auto [g, solid] = meshGeometry(mesh);
          e.geometry = g;
          e.info.depth_known = solid;
          if (!solid && options.convex_broad_phase) {
            try {
              e.bound_geometry = convexGeometry(boundingPolytope(convexHull(mesh.vertices, mesh.source), 80));
            } catch (const std::invalid_argument&) {
              e.bound_geometry = nullptr;  // too flat for a hull: measured directly
            }
          }
        }
        e.info.robot = true;
        e.lever = leverArms(li, shapeReach(ce.shape, ce.X_LG));
        elements.push_back(std::move(e));
      }
    }
    if (elements.empty())
      throw std::invalid_argument("ExactChecker: robot " + robot->name() + " has no collision geometry in the " +
                                  (options.robot_geometry == CollisionVariant::Detailed ? "detailed" : "convex") +
                                  " variant");
    for (auto& e : elements) {
      e.object = std::make_unique<fcl::CollisionObjectd>(e.geometry);
      if (e.bound_geometry) {
        e.bound_object = std::make_unique<fcl::CollisionObjectd>(e.bound_geometry);
        e.bound_info.robot = true;
        e.bound_object->setUserData(&e.bound_info);
        e.info.bound = e.bound_object.get();
      }
      e.object->setUserData(&e.info);
    }
    buildBroadPhase();
  }

  void buildBroadPhase() {
    for (int i = 0; i < static_cast<int>(elements.size()); ++i) {
      if (groups.empty() || elements[groups.back().elements.front()].link != elements[i].link) groups.emplace_back();
      groups.back().elements.push_back(i);
    }
    for (auto& g : groups) {
      g.blind = true;
      for (const int i : g.elements) g.blind = g.blind && !elements[i].info.depth_known;
    }
    if (options.robot_geometry != CollisionVariant::Detailed || !options.convex_broad_phase) return;
    const auto& links = robot->links();
    for (auto& g : groups) {
      const int li = elements[g.elements.front()].link;
      bool meshes = false;
      for (const int i : g.elements) meshes |= std::holds_alternative<MeshPtr>(robot->collision(li, CollisionVariant::Detailed)[i - g.elements.front()].shape);
      if (!meshes || !links[li].convex) continue;
      Element h;
      h.link = li;
      h.X_LG = Pose::Identity();
      h.name = links[li].name + "/hull";
      const OrientedBox box = orientedBoundingBox(*links[li].convex);
      h.geometry = std::make_shared<fcl::Boxd>(box.size);
      h.X_LG = box.X_MB;
      h.lever = leverArms(li, shapeReach(Box{box.size}, box.X_MB));
      h.info.robot = true;
      h.info.depth_known = true;
      g.hull = static_cast<int>(hulls.size());
      hulls.push_back(std::move(h));
    }
    for (auto& h : hulls) {
      h.object = std::make_unique<fcl::CollisionObjectd>(h.geometry);
      h.object->setUserData(&h.info);
    }
  }

  // R_j for an element on link `link` whose points lie within `reach` of the link frame origin:
  // walking up the chain, the distance from joint j's origin is at most the reach plus the joint
  // offsets passed on the way (plus a prismatic joint's largest extension).
  Eigen::VectorXd leverArms(int link, double reach) const {
    Eigen::VectorXd lever = Eigen::VectorXd::Zero(robot->dof());
    for (int li = link; robot->links()[li].parent_joint >= 0;) {
      const Joint& j = robot->joints()[robot->links()[li].parent_joint];
      if (j.q_index >= 0) lever[j.q_index] = j.type == JointType::Prismatic ? 1.0 : reach;
      reach += j.X_PJ.translation().norm();
      if (j.type == JointType::Prismatic) reach += std::max(std::abs(j.lower), std::abs(j.upper)) * j.axis.norm();
      li = j.parent;
    }
    return lever;
  }

  void addSceneObject(std::shared_ptr<fcl::CollisionGeometryd> g, const Pose& X_WG, bool depth_known) {
    scene_info.push_back({depth_known, false});
    auto obj = std::make_unique<fcl::CollisionObjectd>(g, X_WG);
    obj->computeAABB();
    scene_objects.push_back(std::move(obj));
  }

  void buildScene(const Scene& scene) {
    const size_t count = options.scene_geometry == SceneGeometry::PointCloud ? 1 : scene.boxes.size() + scene.meshes.size();
    scene_info.reserve(count);
    if (options.scene_geometry == SceneGeometry::PointCloud) {
      if (scene.points.rows() == 0)
        throw std::invalid_argument("ExactChecker: SceneGeometry::PointCloud needs Scene::points, the scene has none");
      // octomap drops a point outside its addressable extent without an error (a false "free"
      // through it), and FCL dereferences the null root of a tree left empty (SIGSEGV): refuse
      // both before building, and check octomap's own answer for every point as well.
      const std::string problem = octreeLeafProblem(scene.points, options.octree_resolution, "ExactChecker: octree_resolution");
      if (!problem.empty()) throw std::invalid_argument(problem);
      auto tree = std::make_shared<octomap::OcTree>(options.octree_resolution);
      for (Eigen::Index r = 0; r < scene.points.rows(); ++r) {
        if (!tree->updateNode(octomap::point3d(scene.points(r, 0), scene.points(r, 1), scene.points(r, 2)), true))
          throw std::invalid_argument("ExactChecker: octomap refused point " + std::to_string(r) + " at leaf " +
                                      num(options.octree_resolution) + " m");
      }
      tree->updateInnerOccupancy();
      if (!tree->getRoot()) throw std::invalid_argument("ExactChecker: the octree holds no point");
      octree_bytes = tree->memoryUsage();
      addSceneObject(std::make_shared<fcl::OcTreed>(std::shared_ptr<const octomap::OcTree>(tree)), Pose::Identity(), false);
      scene_summary = std::to_string(scene.points.rows()) + " points as an octree (" +
                      std::to_string(tree->getNumLeafNodes()) + " leaves of " + std::to_string(options.octree_resolution) + " m)";
    } else {
      for (const auto& b : scene.boxes) {
        if (options.boxes_as_meshes)
          addSceneObject(bvhGeometry(boxMesh(b.size)), b.X_WB, false);
        else
          addSceneObject(std::make_shared<fcl::Boxd>(b.size), b.X_WB, true);
      }
      int solid_meshes = 0;
      for (const auto& m : scene.meshes) {
        auto [g, solid] = meshGeometry(*m.mesh);
        solid_meshes += solid;
        addSceneObject(g, m.X_WM, solid);
      }
      scene_summary = std::to_string(scene.boxes.size()) + (options.boxes_as_meshes ? " box meshes" : " solid boxes") +
                      " + " + std::to_string(scene.meshes.size()) + " meshes (" + std::to_string(solid_meshes) + " convex solids)";
    }
    for (size_t i = 0; i < scene_objects.size(); ++i) scene_objects[i]->setUserData(&scene_info[i]);
    manager = std::make_unique<fcl::DynamicAABBTreeCollisionManagerd>();
    for (auto& o : scene_objects) manager->registerObject(o.get());
    manager->setup();
  }

  // Poses the elements; with `lazy`, only the hulls (an element is posed by poseLink when its
  // hull cannot decide).
  void place(const Eigen::Ref<const Eigen::VectorXd>& config, bool lazy = false) {
    forwardKinematics(*robot, ws, config);
    posed_.assign(groups.size(), true);
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      const LinkGroup& g = groups[gi];
      if (g.hull >= 0) {
        Element& h = hulls[g.hull];
        h.object->setTransform(ws.X_WL[h.link] * h.X_LG);
        h.object->computeAABB();
      }
      if (lazy && g.hull >= 0) posed_[gi] = false;
      else poseElements(g);
    }
    ++configurations;
  }
  std::vector<bool> posed_;
  std::vector<HullValue> hull_values_;  // discrete(): per step and group

  void poseElements(const LinkGroup& g) {
    for (const int i : g.elements) {
      Element& e = elements[i];
      e.object->setTransform(ws.X_WL[e.link] * e.X_LG);
      e.object->computeAABB();
      if (e.bound_object) {
        e.bound_object->setTransform(e.object->getTransform());
        e.bound_object->computeAABB();
      }
    }
  }
  void ensurePosed(size_t group) {
    if (!posed_[group]) {
      poseElements(groups[group]);
      posed_[group] = true;
    }
  }

  // --- narrow phase -------------------------------------------------------------------------
  static bool depthKnown(const fcl::CollisionObjectd* a, const fcl::CollisionObjectd* b) {
    return static_cast<const ObjectInfo*>(a->getUserData())->depth_known &&
           static_cast<const ObjectInfo*>(b->getUserData())->depth_known;
  }

  // FCL failures that throw (std::logic_error from libccd, with both shapes and poses at full
  // precision): we keep the first message, count them, and answer conservatively (a contact).
  long failures = 0;
  std::string first_failure;

  static std::string describePair(const fcl::CollisionObjectd* a, const fcl::CollisionObjectd* b) {
    return "object types " + std::to_string(a->getObjectType()) + "/" + std::to_string(a->getNodeType()) + " and " +
           std::to_string(b->getObjectType()) + "/" + std::to_string(b->getNodeType());
  }

  void recordFailure(const char* what, const std::exception& e) {
    if (failures++ == 0) first_failure = std::string(what) + ": " + e.what();
  }

  // Boolean collide (GJK). With `depth`, the contact is asked for too and *depth is set to the
  // penetration depth (0 when apart): libccd's MPR, or FCL's dedicated routine for primitive pairs
  // such as box-box. MPR's depth is measured along the direction it converges to, so it can exceed
  // the minimal translational depth slightly; only its sign decides anything (a collision).
  bool pairCollides(const fcl::CollisionObjectd* a, const fcl::CollisionObjectd* b, double* depth = nullptr) {
    fcl::CollisionRequestd request;
    request.gjk_solver_type = fcl::GST_LIBCCD;
    request.num_max_contacts = 1;
    request.enable_contact = depth != nullptr;
    fcl::CollisionResultd result;
    if (depth) *depth = 0;
    count(a, b);
    try {
      fcl::collide(a, b, request, result);
    } catch (const std::exception& e) {
      recordFailure("fcl::collide threw; counted as a collision (depth 0)", e);
      return true;
    }
    if (depth && result.numContacts() > 0) *depth = std::max(0.0, result.getContact(0).penetration_depth);
    return result.isCollision();
  }

  // No signed-distance query is ever made: in FCL 0.7 it runs FCL's own EPA, which on Debian's
  // build (assertions on) aborts the whole process on some penetrating convex pairs, box-box
  // included ("Assertion isOutsidePolytopeFace failed" in ComputeVisiblePatch; FCL issues 322 and
  // 578; seen here in the bin-picking scene of seed 21). Instead: a boolean collide (GJK, no EPA)
  // decides contact (asking for the contact where FCL sees both as solids); pairs apart get the
  // unsigned GJK distance; pairs in contact the negative penetration depth, or 0 without solids.
  // `limit` > 0 (optional): the caller needs the distance only when below it. A BVH mesh's
  // traversal then starts from it (FCL prunes every bounding-volume pair no closer) and answers
  // the limit itself when nothing is closer. `apart`: already known not to collide (its bounding
  // polytope is apart), so the boolean collide is not asked.
  double pairDistance(const fcl::CollisionObjectd* a, const fcl::CollisionObjectd* b, double limit = kInf,
                      bool apart = false) {
    double depth = 0;
    // Boxes apart (both are posed and hold their shapes) prove the shapes apart: no collide needed.
    if (!apart) apart = a->getAABB().distance(b->getAABB()) > 0;
    if (!apart && pairCollides(a, b, depthKnown(a, b) ? &depth : nullptr)) return -depth;
    fcl::DistanceRequestd request;
    request.gjk_solver_type = fcl::GST_LIBCCD;
    request.enable_signed_distance = false;
    fcl::DistanceResultd result;
    const bool bvh_pair = (a->getObjectType() == fcl::OT_BVH && b->getObjectType() == fcl::OT_GEOM) ||
                          (a->getObjectType() == fcl::OT_GEOM && b->getObjectType() == fcl::OT_BVH);
    // FCL records a triangle only when strictly closer than the preset: start just above the
    // limit, so that a pair exactly at it is still measured.
    const double preset = bvh_pair && limit > 0 && limit < kInf ? std::nextafter(limit, kInf) : kInf;
    if (preset < kInf) result.min_distance = preset;
    double d;
    count(a, b);
    try {
      d = fcl::distance(a, b, request, result);
    } catch (const std::exception& e) {
      recordFailure("fcl::distance (unsigned) threw for a pair fcl::collide called apart; read as a contact", e);
      return 0;
    }
    // Apart by collide, but GJK within its tolerance: FCL reports -1 or a denormal; that is touching.
    // NaN (GJK on degenerate input) would vanish in every std::min after it: read it as a contact.
    if (std::isnan(d)) {
      recordFailure("fcl::distance returned NaN; read as a contact", std::runtime_error(describePair(a, b)));
      return 0;
    }
    if (preset < kInf && d >= preset) return kInf;  // nothing within the limit
    return d < 1e-9 ? 0.0 : d;
  }

  // True when a robot mesh's bounding polytope proves the pair farther apart than `limit` (> 0)
  // or, for limit <= 0, merely apart: the mesh lies inside its polytope, so the pair's distance is
  // at least the polytope's, and a polytope apart means the mesh is. Pairs it cannot decide
  // (polytope in contact, or closer than the limit) go to FCL as before, so no answer changes.
  bool boundApart(const fcl::CollisionObjectd* o1, const fcl::CollisionObjectd* o2, double limit) {
    const fcl::CollisionObjectd* bound = boundOf(o1, o2);
    if (!bound) return false;
    const fcl::CollisionObjectd* other = boundOf(o1, nullptr) ? o2 : o1;
    if (limit <= 0) return !pairCollides(bound, other);
    if (bound->getAABB().distance(other->getAABB()) >= limit) return true;
    return pairDistance(bound, other) >= limit;
  }
  static const fcl::CollisionObjectd* boundOf(const fcl::CollisionObjectd* o1, const fcl::CollisionObjectd* o2) {
    if (const auto* b = static_cast<const ObjectInfo*>(o1->getUserData())->bound) return b;
    return o2 ? static_cast<const ObjectInfo*>(o2->getUserData())->bound : nullptr;
  }
  // A lower bound of the pair's distance from a robot mesh's polytope: +inf without one (nothing
  // known: the caller measures), -inf when the polytope is in contact.
  double boundDistance(const fcl::CollisionObjectd* o1, const fcl::CollisionObjectd* o2, double limit) {
    const fcl::CollisionObjectd* bound = boundOf(o1, o2);
    if (!bound) return kInf;
    const fcl::CollisionObjectd* other = boundOf(o1, nullptr) ? o2 : o1;
    const double aabb = bound->getAABB().distance(other->getAABB());
    if (aabb >= limit) return aabb;
    const double d = pairDistance(bound, other);
    return d > 0 ? d : -kInf;
  }

  struct DistanceQuery {
    Impl* self;
    double min = kInf;
    double threshold = kInf;  // pairs whose boxes are this far apart are never measured
    bool bounded = false;     // stop at the first pair within the threshold
  };

  // Unbounded (threshold infinite): the exact minimum. With a finite threshold and bounded false:
  // the exact minimum when it is below the threshold, else a value > it (no pair is closer).
  // Bounded: some value <= threshold as soon as one pair is that close, else as just said.
  static bool distanceCallback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* data, double& dist) {
    auto* q = static_cast<DistanceQuery*>(data);
    const double limit = std::min(q->min, q->threshold);
    if (o1->getAABB().distance(o2->getAABB()) < limit) {
      const double bound = q->self->boundDistance(o1, o2, limit);
      if (bound == kInf) {
        q->min = std::min(q->min, q->self->pairDistance(o1, o2));
      } else if (bound < limit) {
        q->min = std::min(q->min, q->self->pairDistance(o1, o2, limit, bound > 0));
      }
    }
    dist = std::min(q->min, q->threshold);
    return q->bounded && q->min <= q->threshold;
  }

  struct CollideQuery {
    Impl* self;
    bool hit = false;
  };

  static bool collideCallback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* data) {
    auto* q = static_cast<CollideQuery*>(data);
    if (!q->self->boundApart(o1, o2, 0.0) && q->self->pairCollides(o1, o2)) q->hit = true;
    return q->hit;
  }

  // Distance of element e (already placed) to the scene; bounded: exact only when <= threshold.
  double elementDistance(Element& e, bool bounded, double threshold) {
    DistanceQuery query{this};
    query.bounded = bounded;
    query.threshold = threshold;
    manager->distance(e.object.get(), &query, &Impl::distanceCallback);
    return query.min;
  }

  // Fills `out` (one per element) and returns the minimum.
  double elementDistances(std::vector<double>& out) {
    double m = kInf;
    for (size_t i = 0; i < elements.size(); ++i) {
      out[i] = elementDistance(elements[i], false, kInf);
      m = std::min(m, out[i]);
    }
    return m;
  }

  // Distance of an object to the scene, exact when below `cutoff`, else some value >= cutoff.
  // A cut-off <= 0: box distances cannot tell penetration depths apart, so an object apart
  // (distance >= 0 >= cutoff) is answered by a boolean collide, one in contact measured in full.
  double cutDistance(fcl::CollisionObjectd* object, double cutoff) {
    if (cutoff <= 0 && !collides(object)) return kInf;
    DistanceQuery query{this};
    query.threshold = cutoff > 0 ? cutoff : kInf;
    manager->distance(object, &query, &Impl::distanceCallback);
    return query.min;
  }

  // The robot's distance to the scene (after place(q, true) or place(q)): exact when below
  // `cutoff`, else some value >= cutoff. A link whose hull is not closer than the cut-off (and
  // than the best element so far) is never measured in detail: its elements are farther still.
  // `known`, when given, holds per group what robotLowerBound found for the hull at this pose.
  // `element_known` (optional, one per element): a lower bound of each element's distance at this
  // pose; an element proven no closer than needed is not measured. `element_out` (optional, one
  // per element) receives what is known after the call: a lower bound of each element's distance,
  // positive only where the element is proven apart.
  double robotDistance(double cutoff = kInf, const HullValue* known = nullptr, const double* element_known = nullptr,
                       double* element_out = nullptr) {
    double m = kInf;
    if (element_out)
      for (size_t i = 0; i < elements.size(); ++i) element_out[i] = element_known ? element_known[i] : -kInf;
    auto learn = [&](int i, double lower) {
      if (element_out) element_out[i] = std::max(element_out[i], lower);
    };
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      const LinkGroup& g = groups[gi];
      const double limit = std::min(m, cutoff);
      // An element whose depth FCL cannot measure (a BVH mesh) reads 0 in contact, so below a
      // cut-off <= 0 (a deeper contact is already known) it can never matter: such a link is not
      // measured at all, which spares a colliding motion's every other step in contact.
      if (limit <= 0 && g.blind && options.convex_broad_phase) continue;
      if (limit > 0 && element_known) {
        bool far = true;
        for (const int i : g.elements) far = far && element_known[i] >= limit;
        if (far) continue;  // every element proven no closer than needed: the link is not posed
      }
      // A hull apart decides for its elements; in contact it decides nothing (its depth is no
      // bound on an element's).
      if (g.hull >= 0) {
        const int decided = known ? known[gi].decides(limit) : -1;
        bool apart = decided == 1;
        double lower = apart ? known[gi].lowerBound() : -kInf;
        if (decided < 0) {
          if (limit > 0) {
            apart = cutDistance(hulls[g.hull].object.get(), limit) >= limit;
            lower = apart ? limit : -kInf;
          } else {
            apart = !collides(hulls[g.hull].object.get());
          }
        }
        if (apart) {
          for (const int i : g.elements) learn(i, lower);
          continue;
        }
      }
      ensurePosed(gi);
      for (const int i : g.elements) {
        const double c = std::min(m, cutoff);
        if (c <= 0 && !elements[i].info.depth_known && options.convex_broad_phase) continue;  // as for a blind link
        if (c > 0 && element_known && element_known[i] >= c) continue;
        const double d = cutDistance(elements[i].object.get(), c);
        if (c > 0) learn(i, std::min(d, c));  // exact below c, else only known to be >= c
        m = std::min(m, d);
      }
    }
    return m;
  }

  bool collides(fcl::CollisionObjectd* object) {
    CollideQuery query{this};
    manager->collide(object, &query, &Impl::collideCallback);
    return query.hit;
  }

  bool robotCollides() {
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      const LinkGroup& g = groups[gi];
      if (g.hull >= 0 && !collides(hulls[g.hull].object.get())) continue;
      ensurePosed(gi);
      for (const int i : g.elements)
        if (collides(elements[i].object.get())) return true;
    }
    return false;
  }

  bool robotWithin(double threshold) {
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      const LinkGroup& g = groups[gi];
      if (g.hull >= 0 && elementDistance(hulls[g.hull], true, threshold) > threshold) continue;
      ensurePosed(gi);
      for (const int i : g.elements)
        if (elementDistance(elements[i], true, threshold) <= threshold) return true;
    }
    return false;
  }

  // --- modes --------------------------------------------------------------------------------
  // A lower bound of the robot's distance (after place(q, true)) when it is below `cap`, else some
  // value >= cap: the hull of a link that has one, the link's elements otherwise. `hull_out` (one
  // per group) receives what was learnt about each hull, for robotDistance at the same pose.
  // `known` (optional, one per group): a lower bound of each hull's distance already known; a hull
  // known to be no closer than the bound so far is not asked for.
  double robotLowerBound(double cap, HullValue* hull_out, const double* known = nullptr) {
    double m = cap;
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      const LinkGroup& g = groups[gi];
      if (g.hull >= 0 && known && known[gi] >= m) {
        hull_out[gi] = {kInf, known[gi]};
        continue;
      }
      if (g.hull >= 0) {
        // Apart, the hull's distance bounds its elements'; in contact, nothing is known.
        const double h = cutDistance(hulls[g.hull].object.get(), m);
        hull_out[gi] = {h, m};
        m = std::min(m, h > 0 ? h : -kInf);
      } else {
        for (const int i : g.elements) m = std::min(m, cutDistance(elements[i].object.get(), m));
      }
    }
    return m;
  }

  void discrete(const Path& path, ExactResult& r) {
    double best = kInf;
    // What a measured step told about each element's distance (a lower bound, positive only
    // where it was apart) holds at any other step less the element's motion in between (at most
    // sum_j |dq_j| R_j, its lever arms): an element far at the nearest measured step on either side
    // is not measured again. That spares the links a motion barely moves (the base, a still
    // wrist), whose hulls cannot dismiss them at any step when they are the closest.
    const int E = static_cast<int>(elements.size());
    Eigen::MatrixXd qs(robot->dof(), options.steps + 1);
    for (int k = 0; k <= options.steps; ++k) {
      path.at(static_cast<double>(k) / options.steps, q);
      qs.col(k) = q;
    }
    std::vector<double> element_bounds(static_cast<size_t>(options.steps + 1) * E);
    std::set<int> measured;
    std::vector<double> element_known(E);
    const bool shortcuts = options.convex_broad_phase;  // false: the plain reference, every element
    // `known`: what the hulls told at this step (robotLowerBound), if anything.
    auto measure = [&](int k, const HullValue* known = nullptr) {
      const double s = static_cast<double>(k) / options.steps;
      std::fill(element_known.begin(), element_known.end(), -kInf);
      const auto next = measured.lower_bound(k);
      for (const auto at : {next, next == measured.begin() ? measured.end() : std::prev(next)}) {
        if (!shortcuts || at == measured.end()) continue;
        const Eigen::VectorXd moved = (qs.col(k) - qs.col(*at)).cwiseAbs();
        const double* b = &element_bounds[static_cast<size_t>(*at) * E];
        for (int i = 0; i < E; ++i)
          if (b[i] > 0) element_known[i] = std::max(element_known[i], b[i] - moved.dot(elements[i].lever));
      }
      q = qs.col(k);
      place(q, true);
      // Only a step at or below the best so far can change the answer: measure exactly there
      // (a tie matters only before the critical step: the answer is the first step of the least).
      const double d =
          robotDistance(k < r.critical_step || !shortcuts ? std::nextafter(best, kInf) : best, known,
                        shortcuts ? element_known.data() : nullptr, &element_bounds[static_cast<size_t>(k) * E]);
      measured.insert(k);
      if (d < best || (d == best && k < r.critical_step)) {
        best = d;
        r.critical_step = k;
        r.critical_s = s;
      }
    };
    if (hulls.empty()) {
      for (int k = 0; k <= options.steps; ++k) measure(k);
    } else {
      // Hull bounds at every step first, then the detailed meshes at the steps in the order of
      // their bounds, until no step left can reach the best: the first step of the smallest
      // distance, as the plain scan finds it, while most steps never touch a mesh. Bounds need
      // only be exact below the answer: a first answer from every 8th step (their bounds, the
      // smallest measured in detail) caps the others, so that most hulls are dismissed by their
      // boxes alone; what the hulls told at each step is kept for that step's measure.
      const int G = static_cast<int>(groups.size());
      hull_values_.assign(static_cast<size_t>(options.steps + 1) * G, HullValue{});
      auto boundAt = [&](int k, double cap, const double* known = nullptr) {
        place(qs.col(k), true);
        return robotLowerBound(cap, &hull_values_[static_cast<size_t>(k) * G], known);
      };
      auto measureKnown = [&](int k) { measure(k, &hull_values_[static_cast<size_t>(k) * G]); };
      std::vector<double> bound(options.steps + 1, kInf);
      constexpr int kStride = 8;
      int first = 0;
      for (int k = 0; k <= options.steps; k += kStride) {
        bound[k] = boundAt(k, kInf);
        if (bound[k] < bound[first]) first = k;
      }
      measureKnown(first);
      std::vector<std::pair<double, int>> order;
      order.reserve(options.steps + 1);
      // Between two poses no point of a hull moves more than sum_j |dq_j| R_j (its lever arms), and
      // its distance to the scene changes by no more: a hull far from the scene at a stride step
      // is far at the steps around it too, and is not asked for there.
      std::vector<double> known(G);
      for (int k = 0; k <= options.steps; ++k) {
        if (k % kStride != 0) {
          const int lo = k - k % kStride, hi = std::min(lo + kStride, options.steps);
          for (int gi = 0; gi < G; ++gi) {
            known[gi] = -kInf;
            if (groups[gi].hull < 0) continue;
            const Eigen::VectorXd& lever = hulls[groups[gi].hull].lever;
            for (const int at : {lo, hi}) {
              const double v = hull_values_[static_cast<size_t>(at) * G + gi].lowerBound();
              const double moved = (qs.col(k) - qs.col(at)).cwiseAbs().dot(lever);
              known[gi] = std::max(known[gi], v - moved);
            }
          }
          bound[k] = boundAt(k, std::nextafter(best, kInf), known.data());
        }
        if (k != first) order.emplace_back(bound[k], k);
      }
      std::sort(order.begin(), order.end());
      for (const auto& [b, k] : order) {
        if (b > best) break;
        if (b == best && k > r.critical_step) continue;
        measureKnown(k);
      }
    }
    r.clearance = best;
    r.free = best > r.margin;
  }

  void decision(const Path& path, ExactResult& r) {
    for (int pass = 0; pass < 2; ++pass) {
      for (int k = 0; k <= options.steps; ++k) {
        const double s = static_cast<double>(k) / options.steps;
        path.at(s, q);
        place(q, true);
        if (pass == 0 ? robotCollides() : robotWithin(r.margin)) {
          r.critical_step = k;
          r.critical_s = s;
          r.free = false;
          return;
        }
      }
    }
    r.free = true;
  }

  void certified(const Path& path, ExactResult& r) {
    std::vector<Eigen::VectorXd> levers;
    levers.reserve(elements.size());
    for (const Element& e : elements) levers.push_back(e.lever);
    exact::CertifierProbe probe{[this](const Eigen::VectorXd& config, std::vector<double>& out) {
                                  place(config);
                                  return elementDistances(out);
                                },
                                [this] { return configurations; }};
    exact::certify(path, levers, options, probe, r);
  }
};

ExactChecker::ExactChecker(const RobotModel& robot, const Scene& scene, const ExactCheckerOptions& options)
    : impl_(std::make_unique<Impl>(robot, scene, options)) {}
ExactChecker::~ExactChecker() = default;
ExactChecker::ExactChecker(ExactChecker&&) noexcept = default;
ExactChecker& ExactChecker::operator=(ExactChecker&&) noexcept = default;

ExactResult ExactChecker::check(const Motion& motion, CheckMode mode, double margin) {
  const auto start = Clock::now();
  if (!(margin >= 0) || !std::isfinite(margin))
    throw std::invalid_argument("ExactChecker::check: expected a finite margin >= 0 m, got " + std::to_string(margin));
  const Path path = Path::make(*impl_->robot, motion, impl_->options.path);
  ExactResult r = check(path, mode, margin);
  if (r.fcl_failures > 0) r.failure += "\n" + reproduction(motion, r.critical_s, r.failure.substr(0, r.failure.find('\n')));
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

ExactResult ExactChecker::check(const Path& path, CheckMode mode, double margin) {
  const auto start = Clock::now();
  if (!(margin >= 0) || !std::isfinite(margin))
    throw std::invalid_argument("ExactChecker::check: expected a finite margin >= 0 m, got " + std::to_string(margin));
  if (path.dof() != impl_->robot->dof())
    throw std::invalid_argument("ExactChecker::check: expected a path of " + std::to_string(impl_->robot->dof()) +
                                " joints, got " + std::to_string(path.dof()));
  ExactResult r;
  r.mode = mode;
  r.margin = margin;
  impl_->queries = 0;
  impl_->mesh_queries = 0;
  impl_->configurations = 0;
  impl_->failures = 0;
  impl_->first_failure.clear();
  switch (mode) {
    case CheckMode::Discrete: impl_->discrete(path, r); break;
    case CheckMode::Decision: impl_->decision(path, r); break;
    case CheckMode::Certified: impl_->certified(path, r); break;
  }
  r.fcl_queries = impl_->queries;
  r.fcl_mesh_queries = impl_->mesh_queries;
  r.configurations = impl_->configurations;
  r.fcl_failures = impl_->failures;
  r.failure = impl_->first_failure;
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

double ExactChecker::distance(const Eigen::VectorXd& q) {
  impl_->robot->checkConfiguration(q);
  impl_->place(q);
  return impl_->robotDistance();
}

bool ExactChecker::collides(const Eigen::VectorXd& q) {
  impl_->robot->checkConfiguration(q);
  impl_->place(q);
  return impl_->robotCollides();
}

std::string ExactChecker::reproduction(const Motion& motion, double s, const std::string& what) {
  exact::ReproductionInput in{*impl_->robot, impl_->options, describe(), motion, s, what, {}, {}, {}};
  const auto path = Path::tryMake(*impl_->robot, motion, impl_->options.path, &in.infeasible);
  if (path) {
    in.q = path->at(s);
    impl_->place(*in.q);
    for (const auto& e : impl_->elements) in.X_WG.emplace_back(e.name, impl_->ws.X_WL[e.link] * e.X_LG);
  }
  return exact::printReproduction(in);
}

namespace {
std::string broadPhaseSummary(size_t hulls) {
  if (hulls == 0) return {};
  std::string out = ", ";
  out += std::to_string(hulls);
  out += " link boxes as broad phase";
  return out;
}
}  // namespace

std::string ExactChecker::describe() const {
  const auto& o = impl_->options;
  return std::string("FCL ") + FCL_VERSION + ", robot " + impl_->robot->name() + " " +
         (o.robot_geometry == CollisionVariant::Detailed ? "detailed" : "convex") + " (" +
         std::to_string(impl_->elements.size()) + " elements" + broadPhaseSummary(impl_->hulls.size()) + ") vs " +
         impl_->scene_summary + ", " +
         std::to_string(o.steps) + " steps";
}

const ExactCheckerOptions& ExactChecker::options() const { return impl_->options; }
size_t ExactChecker::octreeBytes() const { return impl_->octree_bytes; }
int ExactChecker::robotElements() const { return static_cast<int>(impl_->elements.size()); }

double ExactChecker::leverArm(int element, int joint) const {
  if (element < 0 || element >= robotElements() || joint < 0 || joint >= impl_->robot->dof())
    throw std::invalid_argument("ExactChecker::leverArm: element or joint out of range");
  return impl_->elements[element].lever[joint];
}

}  // namespace swept
