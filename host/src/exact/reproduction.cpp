#include "reproduction.hpp"

#include <cstdint>
#include <cstdio>
#include <sstream>

namespace swept::exact {

namespace {

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// Eigen 3.4's initializer-list constructor of a column vector: Eigen::VectorXd{{a, b, c}}.
std::string vectorLiteral(const Eigen::VectorXd& v) {
  std::string out = "Eigen::VectorXd{{";
  for (Eigen::Index i = 0; i < v.size(); ++i) out += (i ? ", " : "") + number(v[i]);
  return out + "}}";
}

std::string quoted(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "\"";
}

// A comment line holds no newline: continuation lines get their own "//".
std::string commented(const std::string& text) {
  std::string out;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) out += "// " + line + "\n";
  return out.empty() ? "//\n" : out;
}

std::string motionLiteral(const Motion& motion) {
  auto segment = [](const auto& m) {
    return std::string(MotionTraits<std::decay_t<decltype(m)>>::cpp_name) + "{" + vectorLiteral(m.q0) + ", " +
           vectorLiteral(m.q1) + "}";
  };
  return std::visit(Overloaded{[&](const CompositeMotion& c) {
                                 std::string out = "swept::CompositeMotion{{";
                                 for (size_t i = 0; i < c.segments.size(); ++i) {
                                   out += std::string(i ? "," : "") + "\n      " + std::visit(segment, c.segments[i]);
                                 }
                                 return out + "}}";
                               },
                               [&](const auto& single) { return segment(single); }},
                    motion);
}

const char* variantLiteral(CollisionVariant v) {
  switch (v) {
    case CollisionVariant::Detailed: return "swept::CollisionVariant::Detailed";
    case CollisionVariant::Convex: return "swept::CollisionVariant::Convex";
  }
  return "swept::CollisionVariant::Detailed";
}

// RobotModel::sourcePath() reads "URDF 'PATH'" for a robot from a file (urdf_loader.cpp): the file.
std::string urdfFile(const std::string& origin) {
  const std::string prefix = "URDF '";
  if (origin.size() > prefix.size() && origin.compare(0, prefix.size(), prefix) == 0 && origin.back() == '\'') {
    return origin.substr(prefix.size(), origin.size() - prefix.size() - 1);
  }
  return origin;
}

uint64_t fnv1a(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (const unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace

std::string printReproduction(const ReproductionInput& in) {
  const RobotModel& robot = in.robot;
  const PathOptions& p = in.options.path;
  std::ostringstream body;
  const std::string file = urdfFile(robot.sourcePath());
  if (file == robot.sourcePath()) body << "  // The robot was not loaded from a file (" << robot.sourcePath() << "): load it here.\n";
  body << "  const swept::RobotModel robot = swept::RobotModel::fromUrdfFile(" << quoted(file) << ");\n"
       << "  ASSERT_EQ(robot.urdfHash(), " << quoted(robot.urdfHash()) << ") << \"not the robot of the original check\";\n"
       << "  swept::ExactCheckerOptions options;  // the fields that decide the robot's geometry and the path\n"
       << "  options.robot_geometry = " << variantLiteral(in.options.robot_geometry) << ";\n"
       << "  options.steps = " << in.options.steps << ";\n"
       << "  options.path.linear_steps = " << p.linear_steps << ";\n"
       << "  options.path.spline_step = " << number(p.spline_step) << ";\n"
       << "  options.path.spline_rotation_radius = " << number(p.spline_rotation_radius) << ";\n"
       << "  options.path.spline_min_steps = " << p.spline_min_steps << ";\n"
       << "  options.path.spline_max_joint_step = " << number(p.spline_max_joint_step) << ";\n"
       << "  options.path.spline_min_singular_value = " << number(p.spline_min_singular_value) << ";\n"
       << "  const swept::Motion motion = " << motionLiteral(in.motion) << ";\n";
  if (!in.q) {
    body << "  std::string why;\n"
         << "  EXPECT_FALSE(swept::Path::tryMake(robot, motion, options.path, &why))\n"
         << "      << \"infeasible in the original check: \" << " << quoted(in.infeasible) << ";\n";
  } else {
    body << "  const double s = " << number(in.s) << ";\n"
         << "  const Eigen::VectorXd q_at_s = " << vectorLiteral(*in.q) << ";\n"
         << "  // Every collision element's pose X_WG at q_at_s, as the 4x4 matrix [R p; 0 1], row by row.\n"
         << "  const std::vector<std::pair<std::string, Eigen::Matrix4d>> X_WG = {\n";
    for (const auto& [name, X] : in.X_WG) {
      body << "      {" << quoted(name) << ", (Eigen::Matrix4d() <<";
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) body << (r || c ? ", " : " ") << number(X.matrix()(r, c));
      }
      body << ").finished()},\n";
    }
    body << "  };\n"
         << "  const swept::Path path = swept::Path::make(robot, motion, options.path);\n"
         << "  EXPECT_LE((path.at(s) - q_at_s).cwiseAbs().maxCoeff(), 1e-12) << \"another q(s) than the original's\";\n"
         << "  swept::FkWorkspace ws(robot);\n"
         << "  swept::forwardKinematics(robot, ws, q_at_s);\n"
         << "  size_t e = 0;\n"
         << "  for (int link = 0; link < static_cast<int>(robot.links().size()); ++link) {\n"
         << "    for (const swept::CollisionElement& element : robot.collision(link, options.robot_geometry)) {\n"
         << "      ASSERT_LT(e, X_WG.size()) << \"more collision elements than the original robot\";\n"
         << "      const Eigen::Matrix4d X = (ws.X_WL[link] * element.X_LG).matrix();\n"
         << "      EXPECT_LE((X - X_WG[e].second).cwiseAbs().maxCoeff(), 1e-9) << X_WG[e].first;\n"
         << "      ++e;\n"
         << "    }\n"
         << "  }\n"
         << "  EXPECT_EQ(e, X_WG.size());\n"
         << "  // To rerun FCL here: build the scene of the original check, then\n"
         << "  //   swept::ExactChecker checker(robot, scene, options);  // and its scene_geometry\n"
         << "  //   const double d = checker.distance(q_at_s);\n";
  }
  char name[32];
  std::snprintf(name, sizeof name, "Case_%016llx", static_cast<unsigned long long>(fnv1a(body.str())));
  std::ostringstream os;
  os << commented("swept ExactChecker reproduction: " + in.what)
     << commented("robot " + robot.name() + " (urdf hash " + robot.urdfHash() + ", " + robot.sourcePath() + ")")
     << commented("checker: " + in.checker)
     << "// A GoogleTest case; it compiles where gtest/gtest.h, swept/exact_checker.hpp and\n"
     << "// swept/kinematics.hpp are included (tests/unit/exact/ links swept_exact).\n"
     << "TEST(ExactCheckerReproduction, " << name << ") {\n"
     << body.str() << "}\n";
  return os.str();
}

}  // namespace swept::exact
