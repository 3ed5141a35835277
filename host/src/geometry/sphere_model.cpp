#include "swept/sphere_model.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>

#include "swept/kinematics.hpp"
#include "swept/mesh_io.hpp"
#include "swept/shape_sdf.hpp"

namespace swept {

namespace {

// Bounding box of a shape in its own frame G.
void shapeBox(const Shape& shape, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  if (const auto* box = std::get_if<Box>(&shape)) {
    hi = box->size / 2;
    lo = -hi;
  } else if (const auto* cyl = std::get_if<Cylinder>(&shape)) {
    hi = Eigen::Vector3d(cyl->radius, cyl->radius, cyl->length / 2);
    lo = -hi;
  } else if (const auto* sphere = std::get_if<Sphere>(&shape)) {
    hi = Eigen::Vector3d::Constant(sphere->radius);
    lo = -hi;
  } else {
    const auto& mesh = *std::get<MeshPtr>(shape);
    lo = Eigen::Vector3d::Constant(1e300);
    hi = Eigen::Vector3d::Constant(-1e300);
    for (const auto& v : mesh.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
}

// The AABB of (cell [lo, hi]) ∩ shape, or of a superset of it: exact for boxes (the cells lie in
// the box) and cylinders (rectangle ∩ disk, then the axial clip); meshes clip to their own AABB.
// Returns false when the intersection is empty.
bool clipCell(const Shape& shape, const Eigen::Vector3d& shape_lo, const Eigen::Vector3d& shape_hi, Eigen::Vector3d& lo,
              Eigen::Vector3d& hi) {
  lo = lo.cwiseMax(shape_lo);
  hi = hi.cwiseMin(shape_hi);
  if ((lo.array() > hi.array()).any()) return false;
  if (const auto* cyl = std::get_if<Cylinder>(&shape)) {
    const double r2 = cyl->radius * cyl->radius;
    const double x_near = std::clamp(0.0, lo.x(), hi.x()), y_near = std::clamp(0.0, lo.y(), hi.y());
    if (x_near * x_near + y_near * y_near > r2) return false;
    const double half_x = std::sqrt(std::max(0.0, r2 - y_near * y_near)), half_y = std::sqrt(std::max(0.0, r2 - x_near * x_near));
    lo.x() = std::max(lo.x(), -half_x);
    hi.x() = std::min(hi.x(), half_x);
    lo.y() = std::max(lo.y(), -half_y);
    hi.y() = std::min(hi.y(), half_y);
  }
  return true;
}

// Cover of one element: its bounding box as a grid of n_a = ceil(side_a / cell) equal cells per
// axis, visited as an octree over index ranges (halving every range longer than one cell). A
// range whose circumsphere lies inside the element (signed distance at the centre <= -half
// diagonal) is kept whole at any size, since it adds no excess; one that cannot touch the element
// (distance > half diagonal) is dropped; a single cell keeps the sphere around itself clipped to
// the element (clipCell).
template <class Emit>
void coverElement(const Shape& shape, const ShapeSdf& sdf, const Eigen::Vector3d& shape_lo, const Eigen::Vector3d& shape_hi,
                  double cell, const Emit& emit) {
  const Eigen::Vector3d extent = shape_hi - shape_lo;
  Eigen::Vector3i n;
  for (int a = 0; a < 3; ++a) n[a] = std::max(1, static_cast<int>(std::ceil(extent[a] / cell - 1e-9)));
  const Eigen::Vector3d step = extent.cwiseQuotient(n.cast<double>());
  auto at = [&](int a, int i) { return i == n[a] ? shape_hi[a] : shape_lo[a] + i * step[a]; };
  struct Range {
    Eigen::Vector3i lo, hi;  // cell indices [lo, hi)
  };
  std::vector<Range> stack{{Eigen::Vector3i::Zero(), n}};
  while (!stack.empty()) {
    const Range r = stack.back();
    stack.pop_back();
    Eigen::Vector3d lo, hi;
    for (int a = 0; a < 3; ++a) {
      lo[a] = at(a, r.lo[a]);
      hi[a] = at(a, r.hi[a]);
    }
    const Eigen::Vector3d centre = (lo + hi) / 2;
    const double half_diagonal = (hi - lo).norm() / 2;
    const double d = sdf.signedDistance(centre);
    if (d > half_diagonal) continue;
    if (d <= -half_diagonal) {
      emit(centre, half_diagonal);
      continue;
    }
    const Eigen::Vector3i count = r.hi - r.lo;
    if (count.maxCoeff() == 1) {
      if (clipCell(shape, shape_lo, shape_hi, lo, hi)) emit((lo + hi) / 2, (hi - lo).norm() / 2);
      continue;
    }
    // Children in a fixed order: the cover is deterministic.
    int parts[3], mid[3];
    for (int a = 0; a < 3; ++a) {
      parts[a] = count[a] > 1 ? 2 : 1;
      mid[a] = r.lo[a] + count[a] / 2;
    }
    for (int i = parts[0] - 1; i >= 0; --i)
      for (int j = parts[1] - 1; j >= 0; --j)
        for (int k = parts[2] - 1; k >= 0; --k) {
          const int idx[3] = {i, j, k};
          Range child;
          for (int a = 0; a < 3; ++a) {
            child.lo[a] = parts[a] == 1 ? r.lo[a] : idx[a] == 0 ? r.lo[a] : mid[a];
            child.hi[a] = parts[a] == 1 ? r.hi[a] : idx[a] == 0 ? mid[a] : r.hi[a];
          }
          stack.push_back(child);
        }
  }
}

// Fibonacci points on the unit sphere: deterministic, nearly even.
std::vector<Eigen::Vector3d> unitDirections(int n) {
  std::vector<Eigen::Vector3d> out;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(std::max(0.0, 1 - z * z));
    out.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return out;
}

struct PosedSdf {
  ShapeSdf sdf;
  Pose X_GL;
};

double linkDistance(const std::vector<PosedSdf>& elements, const Eigen::Vector3d& p_L) {
  double best = 1e300;
  for (const auto& e : elements) best = std::min(best, e.sdf.signedDistance(e.X_GL * p_L));
  return best;
}

// Icosphere: the icosahedron subdivided once (80 triangles), unit radius.
TriangleMesh unitIcosphere() {
  TriangleMesh m;
  const double t = (1 + std::sqrt(5.0)) / 2;
  const double v[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                           {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (const auto& p : v) m.vertices.push_back(Eigen::Vector3d(p[0], p[1], p[2]).normalized());
  const int f[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                        {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                        {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  std::map<std::pair<int, int>, int> mid;
  auto midpoint = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    m.vertices.push_back((m.vertices[a] + m.vertices[b]).normalized());
    return mid[key] = static_cast<int>(m.vertices.size()) - 1;
  };
  for (const auto& tri : f) {
    const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
    m.triangles.emplace_back(tri[0], a, c);
    m.triangles.emplace_back(tri[1], b, a);
    m.triangles.emplace_back(tri[2], c, b);
    m.triangles.emplace_back(a, b, c);
  }
  return m;
}

}  // namespace

int SphereModel::count() const {
  int n = 0;
  for (const auto& l : links_) n += static_cast<int>(l.spheres.size());
  return n;
}

SphereModel SphereModel::build(const RobotModel& model, const SphereModelOptions& options) {
  if (!(options.cell > 0) || !std::isfinite(options.cell))
    throw std::invalid_argument("SphereModel: expected a cell size > 0 m, got " + std::to_string(options.cell));
  if (options.excess_directions < 6)
    throw std::invalid_argument("SphereModel: expected at least 6 excess directions, got " +
                                std::to_string(options.excess_directions));
  SphereModel out;
  out.options_ = options;
  out.robot_hash_ = model.urdfHash();
  const auto directions = unitDirections(options.excess_directions);
  for (int li = 0; li < static_cast<int>(model.links().size()); ++li) {
    const auto& elements = model.collision(li, options.variant);
    if (elements.empty()) continue;
    LinkSpheres ls;
    ls.link = li;
    std::vector<PosedSdf> posed;
    for (const auto& ce : elements) {
      if (const auto* mesh = std::get_if<MeshPtr>(&ce.shape); mesh && !(*mesh)->isClosed())
        throw std::invalid_argument("SphereModel: link '" + model.links()[li].name + "' element '" + ce.name +
                                    "': expected a closed mesh (a cover needs an inside), got an open one (" +
                                    (*mesh)->source + ")");
      posed.push_back({ShapeSdf(ce.shape), ce.X_LG.inverse()});
      if (const auto* sphere = std::get_if<Sphere>(&ce.shape)) {
        ls.spheres.emplace_back(Eigen::Vector4d(0, 0, 0, sphere->radius));
        ls.spheres.back().head<3>() = ce.X_LG.translation();
        continue;
      }
      Eigen::Vector3d lo, hi;
      shapeBox(ce.shape, lo, hi);
      coverElement(ce.shape, posed.back().sdf, lo, hi, options.cell, [&](const Eigen::Vector3d& c_G, double r) {
        Eigen::Vector4d s;
        s.head<3>() = ce.X_LG * c_G;
        s.w() = r;
        ls.spheres.push_back(s);
      });
    }
    double sum = 0;
    for (const auto& s : ls.spheres) {
      double excess = 0;
      for (const auto& u : directions) excess = std::max(excess, linkDistance(posed, s.head<3>() + s.w() * u));
      ls.worst_excess = std::max(ls.worst_excess, excess);
      sum += excess;
    }
    ls.mean_excess = ls.spheres.empty() ? 0 : sum / ls.spheres.size();
    out.links_.push_back(std::move(ls));
  }
  if (out.links_.empty())
    throw std::invalid_argument("SphereModel: expected a robot with collision geometry, got none in '" + model.name() + "'");
  return out;
}

std::string SphereModel::summary(const RobotModel& model) const {
  double worst = 0, sum = 0;
  for (const auto& l : links_) {
    worst = std::max(worst, l.worst_excess);
    sum += l.mean_excess * l.spheres.size();
  }
  char line[256];
  std::snprintf(line, sizeof line, "sphere cover (cell %.1f mm): %d spheres, worst excess %.1f mm, mean %.1f mm\n",
                options_.cell * 1e3, count(), worst * 1e3, count() ? sum / count() * 1e3 : 0.0);
  std::string out = line;
  for (const auto& l : links_) {
    std::snprintf(line, sizeof line, "  %-14s %4zu spheres, excess worst %5.1f mm, mean %5.1f mm\n",
                  model.links()[l.link].name.c_str(), l.spheres.size(), l.worst_excess * 1e3, l.mean_excess * 1e3);
    out += line;
  }
  return out;
}

void SphereModel::writePly(const RobotModel& model, const Eigen::VectorXd& q, const std::string& path) const {
  model.checkConfiguration(q, "q");
  FkWorkspace ws(model);
  forwardKinematics(model, ws, q);
  const TriangleMesh unit = unitIcosphere();
  TriangleMesh all;
  all.source = "sphere cover";
  std::vector<Eigen::Matrix<unsigned char, 3, 1>> colors;
  for (size_t li = 0; li < links_.size(); ++li) {
    const auto& l = links_[li];
    const double hue = static_cast<double>(li) / links_.size();
    const Eigen::Matrix<unsigned char, 3, 1> color(static_cast<unsigned char>(80 + 175 * std::abs(std::sin(M_PI * hue))),
                                                  static_cast<unsigned char>(80 + 175 * std::abs(std::sin(M_PI * (hue + 0.33)))),
                                                  static_cast<unsigned char>(80 + 175 * std::abs(std::sin(M_PI * (hue + 0.66)))));
    for (const auto& s : l.spheres) {
      const int base = static_cast<int>(all.vertices.size());
      const Eigen::Vector3d c = ws.X_WL[l.link] * Eigen::Vector3d(s.head<3>());
      for (const auto& v : unit.vertices) {
        all.vertices.push_back(c + s.w() * v);
        colors.push_back(color);
      }
      for (const auto& t : unit.triangles) all.triangles.emplace_back(t + Eigen::Vector3i::Constant(base));
    }
  }
  swept::writePly(all, path, colors);
}

}  // namespace swept
