#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>

#include "swept/bin_picking.hpp"
#include "swept/kinematics.hpp"

namespace swept {

namespace {

// Something the camera can see: a mesh in the world, with its world bounding box for culling.
struct Visible {
  const TriangleMesh* mesh;
  Pose X_WM;
  Eigen::AlignedBox3d box_W;
  int part;  // -1 for the bin
  bool boss;
};

bool rayHitsBox(const Eigen::AlignedBox3d& box, const Eigen::Vector3d& p, const Eigen::Vector3d& d) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (p[k] < box.min()[k] || p[k] > box.max()[k]) return false;
      continue;
    }
    double a = (box.min()[k] - p[k]) / d[k], b = (box.max()[k] - p[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

Pose toolDown(const Eigen::Vector3d& p_W, double yaw) {
  // tcp z (the approach direction) pointing down the world z, x turned by `yaw`.
  Pose X = Pose::Identity();
  X.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
               Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  X.translation() = p_W;
  return X;
}

}  // namespace

double rayCast(const TriangleMesh& mesh, const Pose& X_WM, const Eigen::Vector3d& p_W, const Eigen::Vector3d& d_W) {
  // In the mesh frame, so vertices are used as stored. Hand-written: the one ray caster in
  // Debian's list (PCL, VTK) would pull a heavy dependency for twenty lines.
  const Pose X_MW = X_WM.inverse();
  const Eigen::Vector3d p = X_MW * p_W, d = X_MW.linear() * d_W;
  double best = -1;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const Eigen::Vector3d e1 = b - a, e2 = c - a, h = d.cross(e2);
    const double det = e1.dot(h);
    if (std::abs(det) < 1e-14) continue;
    const double inv = 1 / det;
    const Eigen::Vector3d s = p - a;
    const double u = s.dot(h) * inv;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = s.cross(e1);
    const double v = d.dot(qv) * inv;
    if (v < 0 || u + v > 1) continue;
    const double dist = e2.dot(qv) * inv;
    if (dist > 1e-12 && (best < 0 || dist < best)) best = dist;
  }
  return best;
}

BinPicking makeBinPicking(const RobotModel& robot, uint64_t seed, const BinPickingOptions& o) {
  if (o.min_parts < 0 || o.max_parts < o.min_parts || o.grasps < 1 || o.camera_width < 1 || o.camera_height_px < 1 ||
      !(o.camera_fov_x > 0 && o.camera_fov_x < M_PI) || !(o.wall > 0) || !(o.bin_inner.array() > 0).all())
    throw std::invalid_argument("makeBinPicking: expected 0 <= min_parts <= max_parts, grasps >= 1, a camera of at least "
                                "1x1 pixels with a field of view in (0, pi), and a bin of positive size; got parts [" +
                                std::to_string(o.min_parts) + ", " + std::to_string(o.max_parts) + "], grasps " +
                                std::to_string(o.grasps));
  const int tcp = robot.linkIndex("tcp");  // throws, listing the links, when absent
  std::mt19937_64 rng(seed);
  const auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  const auto between = [&](double a, double b) { return a + (b - a) * uniform(); };

  BinPicking out;
  out.seed = seed;
  Scene& scene = out.scene;
  const Eigen::Vector3d& c = o.bin_centre;
  const Eigen::Vector3d& in = o.bin_inner;
  const double w = o.wall;
  const auto addBox = [&](const Eigen::Vector3d& centre, const Eigen::Vector3d& size, double yaw) {
    BoxObstacle b;
    b.size = size;
    b.X_WB.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    b.X_WB.translation() = centre;
    scene.boxes.push_back(b);
  };
  // The bin: floor and four walls, on the ground.
  addBox(c + Eigen::Vector3d(0, 0, w / 2), Eigen::Vector3d(in.x() + 2 * w, in.y() + 2 * w, w), 0);
  const double wall_z = w + in.z() / 2;
  addBox(c + Eigen::Vector3d(+(in.x() + w) / 2, 0, wall_z), Eigen::Vector3d(w, in.y() + 2 * w, in.z()), 0);
  addBox(c + Eigen::Vector3d(-(in.x() + w) / 2, 0, wall_z), Eigen::Vector3d(w, in.y() + 2 * w, in.z()), 0);
  addBox(c + Eigen::Vector3d(0, +(in.y() + w) / 2, wall_z), Eigen::Vector3d(in.x(), w, in.z()), 0);
  addBox(c + Eigen::Vector3d(0, -(in.y() + w) / 2, wall_z), Eigen::Vector3d(in.x(), w, in.z()), 0);
  const int bin_boxes = static_cast<int>(scene.boxes.size());

  // Parts dropped one by one onto a 1 cm height map of the bin: each rests on the highest thing
  // under its footprint. Upright, so the boss points up; yaw uniform.
  const auto boss = std::make_shared<const TriangleMesh>(
      convexHull(surfaceSamples(Cylinder{o.boss_radius, o.boss_height}, 0.004), "part boss"));
  const double cell = 0.01;
  const int nx = static_cast<int>(in.x() / cell), ny = static_cast<int>(in.y() / cell);
  std::vector<double> height(static_cast<size_t>(nx) * ny, w);
  const auto cellCentre = [&](int i, int j) {
    return Eigen::Vector2d(c.x() - in.x() / 2 + (i + 0.5) * cell, c.y() - in.y() / 2 + (j + 0.5) * cell);
  };
  out.parts = o.min_parts + static_cast<int>(uniform() * (o.max_parts - o.min_parts + 1));
  out.parts = std::min(out.parts, o.max_parts);
  const Eigen::Vector3d& body = o.part_body;
  const double reach = 0.5 * std::hypot(body.x(), body.y());
  const auto underBody = [&](const Eigen::Vector2d& q, const Eigen::Vector2d& xy, double yaw) {
    const Eigen::Vector2d local = Eigen::Rotation2Dd(-yaw) * (q - xy);
    return std::abs(local.x()) <= body.x() / 2 && std::abs(local.y()) <= body.y() / 2;
  };
  const auto restingHeight = [&](const Eigen::Vector2d& xy, double yaw) {
    double base = w;
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j)
        if (underBody(cellCentre(i, j), xy, yaw)) base = std::max(base, height[static_cast<size_t>(i) * ny + j]);
    return base;
  };
  struct Part {
    Eigen::Vector3d boss_top;
    double yaw;
  };
  std::vector<Part> parts;
  for (int p = 0; p < out.parts; ++p) {
    // A dropped part settles into a low spot: of a few random placements, the lowest one wins
    // (one random placement each would stack towers, since a part rests on the highest cell).
    double yaw = 0, base = std::numeric_limits<double>::infinity();
    Eigen::Vector2d xy;
    for (int attempt = 0; attempt < 12; ++attempt) {
      const double try_yaw = between(-M_PI, M_PI);
      const Eigen::Vector2d try_xy(between(c.x() - in.x() / 2 + reach, c.x() + in.x() / 2 - reach),
                                   between(c.y() - in.y() / 2 + reach, c.y() + in.y() / 2 - reach));
      const double try_base = restingHeight(try_xy, try_yaw);
      if (try_base < base) {
        base = try_base;
        yaw = try_yaw;
        xy = try_xy;
      }
    }
    const double top = base + body.z();
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        double& h = height[static_cast<size_t>(i) * ny + j];
        if ((cellCentre(i, j) - xy).norm() <= o.boss_radius) h = std::max(h, top + o.boss_height);
        else if (underBody(cellCentre(i, j), xy, yaw)) h = std::max(h, top);
      }
    addBox(Eigen::Vector3d(xy.x(), xy.y(), base + body.z() / 2), body, yaw);
    MeshObstacle m;
    m.mesh = boss;
    m.X_WM.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    m.X_WM.translation() = Eigen::Vector3d(xy.x(), xy.y(), top + o.boss_height / 2);
    m.name = "part " + std::to_string(p) + " boss";
    scene.meshes.push_back(m);
    parts.push_back({Eigen::Vector3d(xy.x(), xy.y(), top + o.boss_height), yaw});
  }

  // The depth camera: what a pinhole above the bin sees, first hits only.
  std::vector<TriangleMesh> box_meshes;
  box_meshes.reserve(scene.boxes.size());
  std::vector<Visible> visible;
  const auto worldBox = [](const TriangleMesh& m, const Pose& X) {
    Eigen::AlignedBox3d b;
    for (const auto& v : m.vertices) b.extend(X * v);
    return b;
  };
  for (size_t i = 0; i < scene.boxes.size(); ++i) {
    box_meshes.push_back(boxMesh(scene.boxes[i].size));
    const int part = static_cast<int>(i) < bin_boxes ? -1 : static_cast<int>(i) - bin_boxes;
    visible.push_back({&box_meshes.back(), scene.boxes[i].X_WB, worldBox(box_meshes.back(), scene.boxes[i].X_WB), part, false});
  }
  for (size_t i = 0; i < scene.meshes.size(); ++i)
    visible.push_back({scene.meshes[i].mesh.get(), scene.meshes[i].X_WM, worldBox(*boss, scene.meshes[i].X_WM),
                       static_cast<int>(i), true});
  const Eigen::Vector3d eye(c.x(), c.y(), o.camera_height);
  const auto firstHit = [&](const Eigen::Vector3d& d, const Visible** who) {
    double best = -1;
    for (const auto& v : visible) {
      if (!rayHitsBox(v.box_W, eye, d)) continue;
      const double t = rayCast(*v.mesh, v.X_WM, eye, d);
      if (t > 0 && (best < 0 || t < best)) {
        best = t;
        *who = &v;
      }
    }
    return best;
  };
  const double focal = (o.camera_width / 2.0) / std::tan(o.camera_fov_x / 2);
  std::vector<Eigen::Vector3f> cloud;
  for (int v = 0; v < o.camera_height_px; ++v)
    for (int u = 0; u < o.camera_width; ++u) {
      // Image x along world x, image y along world y, the optical axis down.
      const Eigen::Vector3d d = Eigen::Vector3d(u + 0.5 - o.camera_width / 2.0, v + 0.5 - o.camera_height_px / 2.0, -focal).normalized();
      const Visible* who = nullptr;
      const double t = firstHit(d, &who);
      if (t > 0) cloud.push_back((eye + t * d).cast<float>());
    }
  scene.points.resize(static_cast<Eigen::Index>(cloud.size()), 3);
  for (size_t i = 0; i < cloud.size(); ++i) scene.points.row(static_cast<Eigen::Index>(i)) = cloud[i].transpose();

  // Start and end above the bin, the tool pointing down.
  FkWorkspace ws(robot);
  const Eigen::VectorXd lo = robot.samplingLower(), hi = robot.samplingUpper();
  const auto solve = [&](const Pose& X_WT, const Eigen::VectorXd& seed_q, int random_tries) -> std::optional<Eigen::VectorXd> {
    IkResult r = inverseKinematics(robot, ws, tcp, X_WT, seed_q);
    for (int k = 0; !r.converged && k < random_tries; ++k) {
      Eigen::VectorXd s(robot.dof());
      for (int j = 0; j < robot.dof(); ++j) s[j] = between(lo[j], hi[j]);
      r = inverseKinematics(robot, ws, tcp, X_WT, s);
    }
    if (!r.converged) return std::nullopt;
    return r.q;
  };
  const Eigen::VectorXd guess = Eigen::VectorXd::Zero(robot.dof());
  const auto start = solve(toolDown(Eigen::Vector3d(c.x() - 0.05, c.y(), o.above_bin), 0), guess, 50);
  if (!start) throw std::runtime_error("makeBinPicking: the robot cannot reach q_start above the bin");
  out.q_start = *start;
  const auto end = solve(toolDown(Eigen::Vector3d(c.x() - 0.05, c.y() + 0.15, o.above_bin), 0), out.q_start, 50);
  if (!end) throw std::runtime_error("makeBinPicking: the robot cannot reach q_end above the bin");
  out.q_end = *end;

  // Grasp candidates: parts whose boss the camera sees, four gripper yaws each (the boss is round,
  // the block under it is not), in random order, kept while their four splines are feasible.
  struct Candidate {
    int part;
    double yaw;
  };
  std::vector<Candidate> candidates;
  for (int p = 0; p < out.parts; ++p) {
    const Visible* who = nullptr;
    if (firstHit((parts[p].boss_top - eye).normalized(), &who) > 0 && who->part == p && who->boss) {
      for (int k = 0; k < 4; ++k) candidates.push_back({p, parts[p].yaw + k * M_PI / 2});
    }
  }
  for (size_t i = candidates.size(); i > 1; --i) std::swap(candidates[i - 1], candidates[static_cast<size_t>(uniform() * i)]);
  // The fingertips reach 10 mm below the tcp: 5 mm below the boss top keeps them 10 mm above the
  // block with the default sizes, and the 70 mm finger gap leaves 15 mm beside a 40 mm boss.
  const double grasp_depth = 0.005;
  for (const auto& cand : candidates) {
    if (static_cast<int>(out.grasps.size()) >= o.grasps) break;
    const Eigen::Vector3d top = parts[cand.part].boss_top;
    const Pose X_grasp = toolDown(top - Eigen::Vector3d(0, 0, grasp_depth), cand.yaw);
    const Pose X_in = toolDown(X_grasp.translation() + Eigen::Vector3d(0, 0, o.via_height), cand.yaw);
    Eigen::Vector3d toward = Eigen::Vector3d(c.x() - top.x(), c.y() - top.y(), 0);
    if (toward.norm() > 0.03) toward = toward.normalized() * 0.03;
    const Pose X_out = toolDown(X_grasp.translation() + Eigen::Vector3d(0, 0, o.out_via_height) + toward, cand.yaw);
    const auto q_in = solve(X_in, out.q_start, 0);
    if (!q_in) continue;
    const auto q_grasp = solve(X_grasp, *q_in, 0);
    if (!q_grasp) continue;
    const auto q_out = solve(X_out, *q_grasp, 0);
    if (!q_out) continue;
    GraspCandidate g;
    g.part = cand.part;
    g.X_WT = X_grasp;
    g.into_bin = CompositeMotion{{SplineMotion{out.q_start, *q_in}, SplineMotion{*q_in, *q_grasp}}};
    g.out_of_bin = CompositeMotion{{SplineMotion{*q_grasp, *q_out}, SplineMotion{*q_out, out.q_end}}};
    if (!Path::tryMake(robot, g.into_bin) || !Path::tryMake(robot, g.out_of_bin)) continue;
    out.grasps.push_back(std::move(g));
  }
  scene.description = "bin picking seed " + std::to_string(seed) + ": " + std::to_string(out.parts) + " parts, " +
                      std::to_string(cloud.size()) + " camera points, " + std::to_string(out.grasps.size()) + " grasps";
  return out;
}

}  // namespace swept
