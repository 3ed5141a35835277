#include "swept/motion_features.hpp"

#include <cmath>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "swept/geometry.hpp"
#include "swept/kinematics.hpp"

namespace swept {

namespace {

bool moves(const RobotModel& model, int link) {
  for (int j = model.links()[link].parent_joint; j >= 0; j = model.links()[model.joints()[j].parent].parent_joint) {
    if (model.joints()[j].q_index >= 0) return true;
  }
  return false;
}

void checkS(const std::vector<double>& s, const std::string& who) {
  if (s.empty()) throw std::invalid_argument(who + ": expected at least one path parameter s, got none");
  for (size_t i = 0; i < s.size(); ++i) {
    if (!(s[i] >= 0.0 && s[i] <= 1.0))
      throw std::invalid_argument(who + ": expected path parameters in [0, 1], got s[" + std::to_string(i) +
                                  "] = " + std::to_string(s[i]));
    if (i > 0 && !(s[i] > s[i - 1]))
      throw std::invalid_argument(who + ": expected increasing path parameters, got s[" + std::to_string(i) +
                                  "] = " + std::to_string(s[i]) + " after " + std::to_string(s[i - 1]));
  }
}

}  // namespace

MotionFeatures MotionFeatures::forRobot(const RobotModel& model, std::vector<double> s) {
  checkS(s, "MotionFeatures::forRobot");
  MotionFeatures f;
  f.s = std::move(s);
  for (int link : model.linkOrder()) {
    const Link& l = model.links()[link];
    if (!l.convex || l.convex->vertices.empty() || !moves(model, link)) continue;
    const OrientedBox box = orientedBoundingBox(*l.convex);
    Eigen::Index axis = 0;
    box.size.maxCoeff(&axis);
    const Eigen::Vector3d half = box.X_MB.linear().col(axis) * (0.5 * box.size[axis]);
    const Eigen::Vector3d centre = box.X_MB.translation();
    f.points.push_back({l.name, centre - half});
    f.points.push_back({l.name, centre + half});
  }
  if (f.points.empty())
    throw std::invalid_argument("MotionFeatures::forRobot: robot '" + model.name() +
                                "' has no moving link with collision geometry to take key points from");
  return f;
}

std::string MotionFeatures::json() const {
  nlohmann::ordered_json j;
  j["kind"] = "link_key_points";
  j["s"] = s;
  j["points"] = nlohmann::ordered_json::array();
  for (const KeyPoint& k : points) j["points"].push_back({{"link", k.link}, {"p_L", {k.p_L.x(), k.p_L.y(), k.p_L.z()}}});
  return j.dump();
}

MotionFeatures MotionFeatures::fromJson(const std::string& text) {
  const std::string who = "motion_features";
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw std::invalid_argument(who + ": not JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object() || j.value("kind", "") != "link_key_points")
    throw std::invalid_argument(who + ": expected an object with \"kind\": \"link_key_points\", got " + text.substr(0, 80));
  if (!j.contains("s") || !j["s"].is_array()) throw std::invalid_argument(who + ": expected an array \"s\"");
  if (!j.contains("points") || !j["points"].is_array() || j["points"].empty())
    throw std::invalid_argument(who + ": expected a non-empty array \"points\"");
  MotionFeatures f;
  for (const auto& v : j["s"]) {
    if (!v.is_number()) throw std::invalid_argument(who + ": expected numbers in \"s\", got " + v.dump());
    f.s.push_back(v.get<double>());
  }
  checkS(f.s, who);
  for (size_t i = 0; i < j["points"].size(); ++i) {
    const auto& p = j["points"][i];
    const std::string where = who + ": points[" + std::to_string(i) + "]";
    if (!p.is_object() || !p.contains("link") || !p["link"].is_string())
      throw std::invalid_argument(where + ": expected a \"link\" name");
    if (!p.contains("p_L") || !p["p_L"].is_array() || p["p_L"].size() != 3)
      throw std::invalid_argument(where + ": expected \"p_L\" as 3 numbers (m)");
    KeyPoint k{p["link"].get<std::string>(), {}};
    for (int c = 0; c < 3; ++c) {
      if (!p["p_L"][c].is_number() || !std::isfinite(p["p_L"][c].get<double>()))
        throw std::invalid_argument(where + ": expected finite numbers in \"p_L\", got " + p["p_L"].dump());
      k.p_L[c] = p["p_L"][c].get<double>();
    }
    f.points.push_back(std::move(k));
  }
  return f;
}

void MotionFeatures::checkRobot(const RobotModel& model) const {
  for (size_t i = 0; i < points.size(); ++i) {
    try {
      model.linkIndex(points[i].link);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("motion features: key point " + std::to_string(i) + " is on link '" +
                                  points[i].link + "': " + e.what());
    }
  }
}

void MotionFeatures::compute(const RobotModel& model, const Path& path, float* out) const {
  FkWorkspace ws(model);
  std::vector<int> link(points.size());
  for (size_t j = 0; j < points.size(); ++j) link[j] = model.linkIndex(points[j].link);
  Eigen::VectorXd q(model.dof());
  for (size_t i = 0; i < s.size(); ++i) {
    path.at(s[i], q);
    forwardKinematics(model, ws, q);
    for (size_t j = 0; j < points.size(); ++j) {
      const Eigen::Vector3d p = ws.X_WL[link[j]] * points[j].p_L;
      for (int c = 0; c < 3; ++c) *out++ = static_cast<float>(p[c]);
    }
  }
}

}  // namespace swept
