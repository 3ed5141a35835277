// URDF -> RobotModel through urdfdom. urdfdom reports parse problems through console_bridge and
// returns null, so we capture those messages to say what was wrong, and add our own checks for
// what urdfdom accepts but we cannot use (unsupported joints, empty limit ranges, degenerate shapes).
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <mutex>
#include <sstream>

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include "swept/error.hpp"
#include "swept/mesh_io.hpp"
#include "swept/robot_model.hpp"

namespace fs = std::filesystem;

namespace swept {

namespace {

// Collects console_bridge messages while urdfdom parses; console_bridge has one global handler,
// so parsing is serialized.
class CapturingHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) messages_ += (messages_.empty() ? "" : "; ") + text;
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR) errors_ += (errors_.empty() ? "" : "; ") + text;
  }
  std::string messages_;
  // What urdfdom reported as errors. It can report one and still return a model: a collision
  // element whose numbers do not parse (size="nan 0.2 0.1", radius="inf") is dropped with its
  // link's other elements, and a robot short of geometry would be answered "free" where it is not.
  std::string errors_;
};

std::mutex parse_mutex;

std::string fnv1a64(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(h));
  return buffer;
}

Pose toPose(const urdf::Pose& p) {
  Pose X = Pose::Identity();
  X.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  X.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
  return X;
}

std::vector<std::string> splitPath(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ':')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

}  // namespace

// Lengths in a URDF beyond this are taken for a mistake (millimetres written as metres, a stray
// exponent): the convex variant alone would sample a 1 km box for minutes and gigabytes.
constexpr double kMaxLength = 100.0;

struct UrdfBuilder {
  const std::string& origin;
  const std::string& base_dir;
  const LoadOptions& options;

  std::string where(const std::string& element) const { return origin + ": " + element; }

  std::string resolveMesh(const std::string& uri, const std::string& link) const {
    const std::string element = "link '" + link + "' mesh '" + uri + "'";
    std::string path;
    if (uri.rfind("package://", 0) == 0) {
      const std::string rest = uri.substr(10);
      const auto slash = rest.find('/');
      if (slash == std::string::npos) {
        throw RobotDescriptionError(where(element) + ": expected package://PACKAGE/PATH");
      }
      const std::string package = rest.substr(0, slash), relative = rest.substr(slash + 1);
      std::vector<std::string> search = options.package_path;
      if (const char* env = std::getenv("ROS_PACKAGE_PATH")) {
        for (const auto& dir : splitPath(env)) search.push_back(dir);
      }
      for (const auto& dir : search) {
        const fs::path d(dir);
        const fs::path candidate = d.filename() == package ? d / relative : d / package / relative;
        if (fs::exists(candidate)) return candidate.string();
      }
      for (fs::path d = fs::absolute(base_dir); !d.empty() && d != d.root_path(); d = d.parent_path()) {
        if (d.filename() == package && fs::exists(d / relative)) return (d / relative).string();
      }
      std::string tried;
      for (const auto& dir : search) tried += (tried.empty() ? "" : ", ") + dir;
      throw RobotDescriptionError(where(element) + ": '" + relative + "' of package '" + package +
                                  "' not found in the package path [" + tried +
                                  "] nor above the URDF (tools: pass --package-path DIR; C++: LoadOptions::package_path; or set ROS_PACKAGE_PATH)");
    } else if (uri.rfind("file://", 0) == 0) {
      path = uri.substr(7);
    } else {
      path = uri;
    }
    if (fs::path(path).is_relative()) path = (fs::path(base_dir) / path).string();
    return path;
  }

  Shape shapeOf(const urdf::Geometry& g, const std::string& link) const {
    auto positive = [&](double v, const char* what) {
      if (!(v > 0) || !std::isfinite(v) || v > kMaxLength) {
        throw RobotDescriptionError(where("link '" + link + "' collision " + what) + ": expected a positive size of at most " +
                                    std::to_string(static_cast<int>(kMaxLength)) + " m, got " + std::to_string(v));
      }
    };
    switch (g.type) {
      case urdf::Geometry::BOX: {
        const auto& b = static_cast<const urdf::Box&>(g);
        positive(b.dim.x, "box size x");
        positive(b.dim.y, "box size y");
        positive(b.dim.z, "box size z");
        return Box{Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z)};
      }
      case urdf::Geometry::CYLINDER: {
        const auto& c = static_cast<const urdf::Cylinder&>(g);
        positive(c.radius, "cylinder radius");
        positive(c.length, "cylinder length");
        return Cylinder{c.radius, c.length};
      }
      case urdf::Geometry::SPHERE: {
        const auto& s = static_cast<const urdf::Sphere&>(g);
        positive(s.radius, "sphere radius");
        return Sphere{s.radius};
      }
      case urdf::Geometry::MESH: {
        const auto& m = static_cast<const urdf::Mesh&>(g);
        const Eigen::Vector3d scale(m.scale.x, m.scale.y, m.scale.z);
        if (!(scale.cwiseAbs().minCoeff() > 0)) {
          throw RobotDescriptionError(where("link '" + link + "' mesh '" + m.filename + "'") +
                                      ": expected a non-zero scale on every axis");
        }
        const std::string path = resolveMesh(m.filename, link);
        MeshPtr mesh;
        try {
          mesh = loadMesh(path, scale);
        } catch (const RobotDescriptionError& e) {
          throw RobotDescriptionError(where("link '" + link + "'") + ": " + e.what());
        }
        double farthest = 0;
        for (const auto& v : mesh->vertices) farthest = std::max(farthest, v.norm());
        if (!(farthest <= kMaxLength)) {
          throw RobotDescriptionError(where("link '" + link + "' mesh '" + m.filename + "'") + ": expected every vertex within " +
                                      std::to_string(static_cast<int>(kMaxLength)) + " m of the mesh's frame (after its scale), got " +
                                      std::to_string(farthest) + " m");
        }
        return mesh;
      }
    }
    throw RobotDescriptionError(where("link '" + link + "'") + ": unknown geometry type");
  }

  RobotModel build(const std::string& xml) {
    urdf::ModelInterfaceSharedPtr urdf;
    {
      std::lock_guard lock(parse_mutex);
      CapturingHandler handler;
      {
        // The errors must reach the handler whatever log level the embedding process has set;
        // the level and the process's handler come back however the parse ends.
        struct Capture {
          console_bridge::LogLevel level = console_bridge::getLogLevel();
          explicit Capture(CapturingHandler& h) {
            console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_WARN);
            console_bridge::useOutputHandler(&h);
          }
          ~Capture() {
            console_bridge::restorePreviousOutputHandler();
            console_bridge::setLogLevel(level);
          }
        } capture(handler);
        urdf = urdf::parseURDF(xml);
      }
      if (!urdf) {
        throw RobotDescriptionError(origin + ": not a valid URDF (" +
                                    (handler.messages_.empty() ? std::string("urdfdom gave no reason") : handler.messages_) +
                                    ")");
      }
      if (!handler.errors_.empty()) {
        const bool number = handler.errors_.find("double") != std::string::npos ||
                            handler.errors_.find("float") != std::string::npos;
        throw RobotDescriptionError(origin + ": expected a URDF that parses without errors, urdfdom reported: " + handler.errors_ +
                                    (number ? " (a number that is not finite, such as nan or inf, is one cause)" : ""));
      }
    }
    RobotModel model;
    model.name_ = urdf->getName();
    model.urdf_hash_ = fnv1a64(xml);
    model.source_path_ = origin;

    // Depth-first from the root: links in topological order, joints numbered as met.
    std::function<void(const urdf::LinkConstSharedPtr&, int)> visit = [&](const urdf::LinkConstSharedPtr& l, int parent_joint) {
      const int li = static_cast<int>(model.links_.size());
      Link link;
      link.name = l->name;
      link.parent_joint = parent_joint;
      int index = 0;
      for (const auto& c : l->collision_array) {
        if (!c || !c->geometry) continue;
        CollisionElement e;
        e.shape = shapeOf(*c->geometry, l->name);
        e.X_LG = toPose(c->origin);
        if (!(e.X_LG.translation().norm() <= kMaxLength)) {
          throw RobotDescriptionError(where("link '" + l->name + "' collision") + ": expected an origin within " +
                                      std::to_string(static_cast<int>(kMaxLength)) + " m of the link's frame, got " +
                                      std::to_string(e.X_LG.translation().norm()) + " m");
        }
        e.name = c->name.empty() ? l->name + "/" + std::to_string(index) : c->name;
        link.collision.push_back(std::move(e));
        ++index;
      }
      model.links_.push_back(std::move(link));
      model.link_order_.push_back(li);
      if (parent_joint >= 0) model.joints_[parent_joint].child = li;
      for (const auto& j : l->child_joints) {
        const int ji = static_cast<int>(model.joints_.size());
        model.joints_.push_back(makeJoint(*j, li, model));
        model.links_[li].child_joints.push_back(ji);
        const auto child = urdf->getLink(j->child_link_name);
        visit(child, ji);
      }
    };
    visit(urdf->getRoot(), -1);

    model.convex_elements_.resize(model.links_.size());
    for (size_t li = 0; li < model.links_.size(); ++li) {
      auto& link = model.links_[li];
      if (link.collision.empty()) continue;
      std::vector<Eigen::Vector3d> points;
      for (const auto& e : link.collision) {
        for (const auto& p : surfaceSamples(e.shape, options.hull_spacing, /*circumscribed=*/true)) {
          points.push_back(e.X_LG * p);
        }
      }
      link.convex = std::make_shared<TriangleMesh>(convexHull(points, "convex hull of link " + link.name));
      model.convex_elements_[li].push_back(CollisionElement{link.convex, Pose::Identity(), link.name + "/hull"});
    }
    return model;
  }

  Joint makeJoint(const urdf::Joint& j, int parent, RobotModel& model) const {
    Joint joint;
    joint.name = j.name;
    joint.parent = parent;
    joint.X_PJ = toPose(j.parent_to_joint_origin_transform);
    const std::string element = "joint '" + j.name + "'";
    if (!(joint.X_PJ.translation().norm() <= kMaxLength)) {
      throw RobotDescriptionError(where(element) + ": expected an origin within " + std::to_string(static_cast<int>(kMaxLength)) +
                                  " m of the parent link's frame, got " + std::to_string(joint.X_PJ.translation().norm()) + " m");
    }
    switch (j.type) {
      case urdf::Joint::REVOLUTE: joint.type = JointType::Revolute; break;
      case urdf::Joint::CONTINUOUS: joint.type = JointType::Continuous; break;
      case urdf::Joint::PRISMATIC: joint.type = JointType::Prismatic; break;
      case urdf::Joint::FIXED: joint.type = JointType::Fixed; break;
      case urdf::Joint::FLOATING:
      case urdf::Joint::PLANAR:
      default:
        throw RobotDescriptionError(where(element) + ": type '" +
                                    (j.type == urdf::Joint::FLOATING ? "floating" : j.type == urdf::Joint::PLANAR ? "planar" : "unknown") +
                                    "' is not supported; expected revolute, continuous, prismatic or fixed");
    }
    if (j.mimic) {
      throw RobotDescriptionError(where(element) + ": mimic joints are not supported; expected independent joints");
    }
    if (joint.type == JointType::Fixed) return joint;
    const Eigen::Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
    if (!(axis.norm() > 1e-9)) throw RobotDescriptionError(where(element) + ": axis is zero; expected a direction");
    joint.axis = axis.normalized();
    if (joint.type == JointType::Continuous) {
      joint.lower = -std::numeric_limits<double>::infinity();
      joint.upper = std::numeric_limits<double>::infinity();
      joint.velocity = j.limits ? j.limits->velocity : 0;
    } else {
      if (!j.limits) throw RobotDescriptionError(where(element) + ": expected a <limit> element");
      joint.lower = j.limits->lower;
      joint.upper = j.limits->upper;
      joint.velocity = j.limits->velocity;
      if (!(joint.upper > joint.lower) || !std::isfinite(joint.lower) || !std::isfinite(joint.upper)) {
        throw RobotDescriptionError(where(element) + " <limit>: expected finite lower < upper, got lower=" +
                                    std::to_string(joint.lower) + " upper=" + std::to_string(joint.upper));
      }
      if (joint.type == JointType::Prismatic && std::max(std::abs(joint.lower), std::abs(joint.upper)) > kMaxLength) {
        throw RobotDescriptionError(where(element) + " <limit>: expected a prismatic travel within " +
                                    std::to_string(static_cast<int>(kMaxLength)) + " m, got lower=" +
                                    std::to_string(joint.lower) + " upper=" + std::to_string(joint.upper));
      }
    }
    if (joint.velocity < 0) {
      throw RobotDescriptionError(where(element) + " <limit>: expected velocity >= 0, got " + std::to_string(joint.velocity));
    }
    joint.q_index = static_cast<int>(model.active_joints_.size());
    model.active_joints_.push_back(static_cast<int>(model.joints_.size()));
    return joint;
  }
};

RobotModel RobotModel::fromUrdfString(const std::string& xml, const std::string& base_dir, const std::string& origin,
                                      const LoadOptions& options) {
  UrdfBuilder builder{origin, base_dir, options};
  return builder.build(xml);
}

RobotModel RobotModel::fromUrdfFile(const std::string& path, const LoadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw RobotDescriptionError("URDF '" + path + "': file is missing or unreadable");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string base = fs::path(path).parent_path().string();
  return fromUrdfString(ss.str(), base.empty() ? "." : base, "URDF '" + path + "'", options);
}

}  // namespace swept
