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
#include <sstream>
#include <stdexcept>

#include <fcl/fcl.h>
#include <octomap/octomap.h>

#include "swept/error.hpp"
#include "swept/exact_checker.hpp"
#include "swept/kinematics.hpp"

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

std::shared_ptr<fcl::CollisionGeometryd> bvhGeometry(const TriangleMesh& mesh) {
  auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  std::vector<fcl::Vector3d> vertices(mesh.vertices.begin(), mesh.vertices.end());
  std::vector<fcl::Triangle> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) triangles.emplace_back(t[0], t[1], t[2]);
  model->beginModel(static_cast<int>(triangles.size()), static_cast<int>(vertices.size()));
  model->addSubModel(vertices, triangles);
  model->endModel();
  return model;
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

std::string formatVector(const Eigen::VectorXd& v) {
  std::string out = "{";
  char buf[40];
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%.17g", i ? ", " : "", v[i]);
    out += buf;
  }
  return out + "}";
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
  };
  std::vector<Element> elements;

  std::vector<std::unique_ptr<fcl::CollisionObjectd>> scene_objects;
  std::vector<ObjectInfo> scene_info;  // stable addresses: reserved before objects point at it
  std::unique_ptr<fcl::DynamicAABBTreeCollisionManagerd> manager;
  std::string scene_summary;
  size_t octree_bytes = 0;

  Eigen::VectorXd q;  // scratch
  long queries = 0;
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
          auto [g, solid] = meshGeometry(*std::get<MeshPtr>(ce.shape));
          e.geometry = g;
          e.info.depth_known = solid;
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
      e.object->setUserData(&e.info);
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

  void place(const Eigen::Ref<const Eigen::VectorXd>& config) {
    forwardKinematics(*robot, ws, config);
    for (auto& e : elements) {
      e.object->setTransform(ws.X_WL[e.link] * e.X_LG);
      e.object->computeAABB();
    }
    ++configurations;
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
    ++queries;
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
  double pairDistance(const fcl::CollisionObjectd* a, const fcl::CollisionObjectd* b) {
    double depth = 0;
    if (pairCollides(a, b, depthKnown(a, b) ? &depth : nullptr)) return -depth;
    fcl::DistanceRequestd request;
    request.gjk_solver_type = fcl::GST_LIBCCD;
    request.enable_signed_distance = false;
    fcl::DistanceResultd result;
    double d;
    ++queries;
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
    return d < 1e-9 ? 0.0 : d;
  }

  struct DistanceQuery {
    Impl* self;
    double min = kInf;
    double threshold = kInf;  // bounded mode: pairs farther than this are never measured
    bool bounded = false;
  };

  static bool distanceCallback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* data, double& dist) {
    auto* q = static_cast<DistanceQuery*>(data);
    const double limit = q->bounded ? std::min(q->min, q->threshold) : q->min;
    if (o1->getAABB().distance(o2->getAABB()) < limit) {
      q->min = std::min(q->min, q->self->pairDistance(o1, o2));
    }
    dist = q->bounded ? std::min(q->min, q->threshold) : q->min;
    return q->bounded && q->min <= q->threshold;
  }

  struct CollideQuery {
    Impl* self;
    bool hit = false;
  };

  static bool collideCallback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* data) {
    auto* q = static_cast<CollideQuery*>(data);
    if (q->self->pairCollides(o1, o2)) q->hit = true;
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

  double robotDistance() {
    double m = kInf;
    for (auto& e : elements) m = std::min(m, elementDistance(e, false, kInf));
    return m;
  }

  bool robotCollides() {
    for (auto& e : elements) {
      CollideQuery query{this};
      manager->collide(e.object.get(), &query, &Impl::collideCallback);
      if (query.hit) return true;
    }
    return false;
  }

  bool robotWithin(double threshold) {
    for (auto& e : elements)
      if (elementDistance(e, true, threshold) <= threshold) return true;
    return false;
  }

  // --- modes --------------------------------------------------------------------------------
  void discrete(const Path& path, ExactResult& r) {
    double best = kInf;
    for (int k = 0; k <= options.steps; ++k) {
      const double s = static_cast<double>(k) / options.steps;
      path.at(s, q);
      place(q);
      const double d = robotDistance();
      if (d < best) {
        best = d;
        r.critical_step = k;
        r.critical_s = s;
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
        place(q);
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

  enum class Verdict { Clear, Violation, Undecided };

  struct Certifier {
    Impl& self;
    const Path& path;
    ExactResult& r;
    std::vector<std::vector<double>> pool;  // per-element distances, one buffer per depth
    std::vector<Eigen::VectorXd> qpool;
    double measured_min = kInf;

    // Measures all elements at s into pool[slot]; returns the minimum.
    double measure(double s, int slot) {
      self.path_at(path, s, qpool[slot]);
      self.place(qpool[slot]);
      const double m = self.elementDistances(pool[slot]);
      measured_min = std::min(measured_min, m);
      if (m <= r.margin) {
        r.critical_s = s;
        const double k = s * self.options.steps;
        r.critical_step = std::abs(k - std::round(k)) < 1e-9 ? static_cast<int>(std::round(k)) : -1;
      }
      return m;
    }

    // Lower bound of the clearance on [a, b] from element distances at both ends (slots sa, sb).
    double lowerBound(int sa, int sb) const {
      double lower = kInf;
      const Eigen::VectorXd& qa = qpool[sa];
      const Eigen::VectorXd& qb = qpool[sb];
      for (size_t i = 0; i < self.elements.size(); ++i) {
        const double B = ((qb - qa).cwiseAbs().array() * self.elements[i].lever.array()).sum();
        const double da = pool[sa][i], db = pool[sb][i];
        double l;
        // Element distance along the interval is >= max(da - t B, db - (1 - t) B) for t in [0, 1].
        if (B <= 0) l = std::min(da, db);
        else if (db - da > B) l = db - B;
        else if (da - db > B) l = da - B;
        else l = (da + db - B) / 2;
        lower = std::min(lower, l);
      }
      return lower;
    }

    // Slots: depth d uses slot d + 2 for its midpoint; slots 0 and 1 hold the interval's ends at
    // the top level. `sa`, `sb` are the slots holding a and b.
    Verdict interval(double a, double b, int sa, int sb, int depth) {
      const double lower = lowerBound(sa, sb);
      if (lower > r.margin) {
        r.certificate.intervals.push_back({a, b, lower});
        r.certificate.min_lower_bound = std::min(r.certificate.min_lower_bound, lower);
        return Verdict::Clear;
      }
      if (depth >= self.options.certified_max_depth || self.configurations >= self.options.certified_max_samples)
        return Verdict::Undecided;
      const double m = (a + b) / 2;
      const int sm = depth + 2;
      ++r.certificate.bisections;
      if (measure(m, sm) <= r.margin) return Verdict::Violation;
      const Verdict left = interval(a, m, sa, sm, depth + 1);
      if (left != Verdict::Clear) return left;
      return interval(m, b, sm, sb, depth + 1);
    }
  };

  void path_at(const Path& path, double s, Eigen::VectorXd& out) const { path.at(s, out); }

  void certified(const Path& path, ExactResult& r) {
    // Samples: the discretization and the path's own knots, so q(s) is linear between neighbours.
    std::vector<double> samples;
    samples.reserve(options.steps + 1 + path.knotS().size());
    for (int k = 0; k <= options.steps; ++k) samples.push_back(static_cast<double>(k) / options.steps);
    samples.insert(samples.end(), path.knotS().begin(), path.knotS().end());
    std::sort(samples.begin(), samples.end());
    samples.erase(std::unique(samples.begin(), samples.end(), [](double x, double y) { return std::abs(x - y) < 1e-12; }),
                  samples.end());

    Certifier c{*this, path, r, {}, {}};
    const int slots = options.certified_max_depth + 3;
    c.pool.assign(slots, std::vector<double>(elements.size()));
    c.qpool.assign(slots, Eigen::VectorXd(robot->dof()));
    r.certificate.min_lower_bound = kInf;
    r.free = false;
    int sa = 0, sb = 1;
    if (c.measure(samples[0], sa) <= r.margin) {
      r.clearance = c.measured_min;
      return;
    }
    for (size_t i = 1; i < samples.size(); ++i) {
      if (c.measure(samples[i], sb) <= r.margin) {
        r.clearance = c.measured_min;
        return;
      }
      const Verdict v = c.interval(samples[i - 1], samples[i], sa, sb, 0);
      if (v != Verdict::Clear) {
        r.decided = v == Verdict::Violation;
        r.clearance = c.measured_min;
        return;
      }
      std::swap(sa, sb);
    }
    r.clearance = c.measured_min;
    r.free = true;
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
  impl_->configurations = 0;
  impl_->failures = 0;
  impl_->first_failure.clear();
  switch (mode) {
    case CheckMode::Discrete: impl_->discrete(path, r); break;
    case CheckMode::Decision: impl_->decision(path, r); break;
    case CheckMode::Certified: impl_->certified(path, r); break;
  }
  r.fcl_queries = impl_->queries;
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
  const RobotModel& robot = *impl_->robot;
  std::ostringstream os;
  os << "// swept ExactChecker reproduction: " << what << "\n";
  os << "// robot " << robot.name() << " (urdf hash " << robot.urdfHash() << ", " << robot.sourcePath() << ")\n";
  os << "// checker: " << describe() << "\n";
  const auto segment = [&](const Segment& seg) {
    if (const auto* l = std::get_if<LinearMotion>(&seg))
      os << "  swept::LinearMotion{Eigen::VectorXd{{" << formatVector(l->q0).substr(1) << "}, Eigen::VectorXd{{"
         << formatVector(l->q1).substr(1) << "}},\n";
    else {
      const auto& sp = std::get<SplineMotion>(seg);
      os << "  swept::SplineMotion{Eigen::VectorXd{{" << formatVector(sp.q0).substr(1) << "}, Eigen::VectorXd{{"
         << formatVector(sp.q1).substr(1) << "}},\n";
    }
  };
  os << "const swept::Motion motion = ";
  if (const auto* c = std::get_if<CompositeMotion>(&motion)) {
    os << "swept::CompositeMotion{{\n";
    for (const auto& seg : c->segments) segment(seg);
    os << "}};\n";
  } else if (const auto* l = std::get_if<LinearMotion>(&motion)) {
    os << "\n";
    segment(*l);
  } else {
    os << "\n";
    segment(std::get<SplineMotion>(motion));
  }
  std::string why;
  const auto path = Path::tryMake(robot, motion, impl_->options.path, &why);
  if (!path) {
    os << "// the motion is infeasible: " << why << "\n";
    return os.str();
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", s);
  const Eigen::VectorXd q = path->at(s);
  os << "const double s = " << buf << ";\nconst Eigen::VectorXd q_at_s" << formatVector(q) << ";\n";
  impl_->place(q);
  for (const auto& e : impl_->elements) {
    const Pose X_WG = impl_->ws.X_WL[e.link] * e.X_LG;
    os << "// X_WG " << e.name << " =";
    for (int r = 0; r < 3; ++r) {
      os << " [";
      for (int c = 0; c < 4; ++c) {
        std::snprintf(buf, sizeof buf, "%s%.17g", c ? " " : "", X_WG.matrix()(r, c));
        os << buf;
      }
      os << "]";
    }
    os << "\n";
  }
  return os.str();
}

std::string ExactChecker::describe() const {
  const auto& o = impl_->options;
  return std::string("FCL ") + FCL_VERSION + ", robot " + impl_->robot->name() + " " +
         (o.robot_geometry == CollisionVariant::Detailed ? "detailed" : "convex") + " (" +
         std::to_string(impl_->elements.size()) + " elements) vs " + impl_->scene_summary + ", " +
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
