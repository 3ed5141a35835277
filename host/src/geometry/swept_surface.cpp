#include "swept/swept_surface.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <functional>
#include <unordered_map>

namespace swept {

namespace {

// Where the field's values come from, and which octree nodes may hold the surface. A Field has
// origin(), cell(), dims() (cells per axis), value(i, j, k) at a corner and mayCross(i, j, k, level)
// for the node of 2^level cells at cell (i, j, k).
class SweepField {
 public:
  SweepField(const SweptSdf::Sweep& sweep, const SurfaceOptions& options) : sweep_(sweep), options_(options) {
    const Eigen::AlignedBox3d& b = sweep.bounds();
    // One cell of padding beyond the bounds: the outermost corners are outside, so the surface
    // never reaches the edge of the grid and comes out closed.
    origin_ = b.min() - Eigen::Vector3d::Constant(options.cell);
    const Eigen::Vector3d size = b.sizes() + Eigen::Vector3d::Constant(2 * options.cell);
    for (int a = 0; a < 3; ++a) dims_[a] = std::max(1, static_cast<int>(std::ceil(size[a] / options.cell)));
  }
  const Eigen::Vector3d& origin() const { return origin_; }
  double cell() const { return options_.cell; }
  const std::array<int, 3>& dims() const { return dims_; }
  double value(int i, int j, int k) {
    const int64_t id = (static_cast<int64_t>(k) * (dims_[1] + 1) + j) * (dims_[0] + 1) + i;
    auto it = values_.find(id);
    if (it != values_.end()) return it->second;
    // Corners come in octree order, neighbours after neighbours: each search starts where the
    // previous corner's minimum was (the surface depends on that order only within the tolerance).
    // A corner farther than `beyond` from the surface keeps only its sign: its value is read by no
    // crossing edge. (The field is 1-Lipschitz and a tetrahedron's edges are at most sqrt(3)
    // cells long, so a neighbour of a corner at f > sqrt(3) cell + 2 tol has f > 2 tol, and its
    // value, at most tol off, has the same sign; likewise inside.)
    const double beyond = std::sqrt(3.0) * options_.cell + 2 * options_.tolerance;
    const double f = sweep_.distance(origin_ + options_.cell * Eigen::Vector3d(i, j, k), options_.tolerance, warm_, beyond);
    values_.emplace(id, f);
    return f;
  }
  // The field is 1-Lipschitz: no zero in the cube when its centre is farther from the surface
  // than the half diagonal.
  bool mayCross(int i, int j, int k, int level) const {
    const double half = 0.5 * (1 << level) * options_.cell;
    const Eigen::Vector3d centre = origin_ + options_.cell * Eigen::Vector3d(i, j, k) + Eigen::Vector3d::Constant(half);
    return sweep_.classify(centre, half * std::sqrt(3.0)) == 0;
  }

 private:
  const SweptSdf::Sweep& sweep_;
  SurfaceOptions options_;
  Eigen::Vector3d origin_;
  std::array<int, 3> dims_{};
  std::unordered_map<int64_t, double> values_;
  SweptSdf::Sweep::WarmStart warm_;
};

// Every value given: nothing is assumed of the field (a network's output need not be
// 1-Lipschitz), so every cell is visited.
class GridField {
 public:
  explicit GridField(const SdfGrid& grid) : grid_(grid) {
    for (int a = 0; a < 3; ++a) dims_[a] = grid.corners[a] - 1;
  }
  const Eigen::Vector3d& origin() const { return grid_.origin; }
  double cell() const { return grid_.cell; }
  const std::array<int, 3>& dims() const { return dims_; }
  double value(int i, int j, int k) const { return grid_.values[grid_.index(i, j, k)]; }
  bool mayCross(int, int, int, int) const { return true; }

 private:
  const SdfGrid& grid_;
  std::array<int, 3> dims_{};
};

template <class Field>
class Extractor {
 public:
  explicit Extractor(Field& field) : field_(field), dims_(field.dims()) {
    int m = 0;
    while ((1 << m) < std::max({dims_[0], dims_[1], dims_[2]})) ++m;
    root_level_ = m;
  }

  TriangleMesh run() {
    visit(0, 0, 0, root_level_);
    return std::move(mesh_);
  }

 private:
  Eigen::Vector3d cornerPosition(int i, int j, int k) const {
    return field_.origin() + field_.cell() * Eigen::Vector3d(i, j, k);
  }
  int64_t cornerId(int i, int j, int k) const {
    return (static_cast<int64_t>(k) * (dims_[1] + 1) + j) * (dims_[0] + 1) + i;
  }

  // An octree node: the cube of 2^level cells starting at cell (i, j, k).
  void visit(int i, int j, int k, int level) {
    if (i >= dims_[0] || j >= dims_[1] || k >= dims_[2]) return;
    if (!field_.mayCross(i, j, k, level)) return;
    if (level == 1) {
      for (int c = 0; c < 8; ++c) cell(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
      return;
    }
    if (level == 0) {
      cell(i, j, k);
      return;
    }
    const int h = 1 << (level - 1);
    for (int c = 0; c < 8; ++c) visit(i + (c & 1) * h, j + ((c >> 1) & 1) * h, k + ((c >> 2) & 1) * h, level - 1);
  }

  void cell(int i, int j, int k) {
    if (i >= dims_[0] || j >= dims_[1] || k >= dims_[2]) return;
    std::array<int64_t, 8> id;
    std::array<double, 8> f;
    std::array<Eigen::Vector3d, 8> x;
    bool any_in = false, any_out = false;
    for (int c = 0; c < 8; ++c) {
      const int ci = i + (c & 1), cj = j + ((c >> 1) & 1), ck = k + ((c >> 2) & 1);
      id[c] = cornerId(ci, cj, ck);
      f[c] = field_.value(ci, cj, ck);
      x[c] = cornerPosition(ci, cj, ck);
      (f[c] < 0 ? any_in : any_out) = true;
    }
    if (!any_in || !any_out) return;
    // Kuhn subdivision: the six tetrahedra {0, a, a|b, 7} for the orderings (a, b) of the axes.
    static constexpr int kTets[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7},
                                        {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
    for (const auto& tet : kTets) tetrahedron(tet, id, f, x);
  }

  void tetrahedron(const int (&tet)[4], const std::array<int64_t, 8>& id, const std::array<double, 8>& f,
                   const std::array<Eigen::Vector3d, 8>& x) {
    int in[4], out[4], nin = 0, nout = 0;
    for (int v : tet) (f[v] < 0 ? in[nin++] : out[nout++]) = v;
    if (nin == 0 || nout == 0) return;
    Eigen::Vector3d inside = Eigen::Vector3d::Zero(), outside = Eigen::Vector3d::Zero();
    for (int a = 0; a < nin; ++a) inside += x[in[a]];
    for (int a = 0; a < nout; ++a) outside += x[out[a]];
    const Eigen::Vector3d direction = outside / nout - inside / nin;  // towards the outside
    // Each crossing edge (inside corner, outside corner) gives a vertex; the winding is decided on
    // the edges' midpoints, which never degenerate, so it is consistent even where a vertex sits
    // on a corner.
    auto vertex = [&](int a, int b) { return vertexOn(id[a], id[b], f[a], f[b], x[a], x[b]); };
    auto midpoint = [&](int a, int b) { return Eigen::Vector3d(0.5 * (x[a] + x[b])); };
    auto emit = [&](std::array<std::pair<int, int>, 3> e) {
      const Eigen::Vector3d m0 = midpoint(e[0].first, e[0].second), m1 = midpoint(e[1].first, e[1].second),
                            m2 = midpoint(e[2].first, e[2].second);
      if ((m1 - m0).cross(m2 - m0).dot(direction) < 0) std::swap(e[1], e[2]);
      mesh_.triangles.emplace_back(vertex(e[0].first, e[0].second), vertex(e[1].first, e[1].second),
                                   vertex(e[2].first, e[2].second));
    };
    if (nin == 1) {
      emit({{{in[0], out[0]}, {in[0], out[1]}, {in[0], out[2]}}});
    } else if (nin == 3) {
      emit({{{in[0], out[0]}, {in[1], out[0]}, {in[2], out[0]}}});
    } else {
      // A quad: (in0,out0), (in0,out1), (in1,out1), (in1,out0) in cyclic order.
      std::array<std::pair<int, int>, 4> q = {{{in[0], out[0]}, {in[0], out[1]}, {in[1], out[1]}, {in[1], out[0]}}};
      const Eigen::Vector3d m0 = midpoint(q[0].first, q[0].second), m1 = midpoint(q[1].first, q[1].second),
                            m2 = midpoint(q[2].first, q[2].second);
      if ((m1 - m0).cross(m2 - m0).dot(direction) < 0) std::swap(q[1], q[3]);
      const int v0 = vertex(q[0].first, q[0].second), v1 = vertex(q[1].first, q[1].second),
                v2 = vertex(q[2].first, q[2].second), v3 = vertex(q[3].first, q[3].second);
      mesh_.triangles.emplace_back(v0, v1, v2);
      mesh_.triangles.emplace_back(v0, v2, v3);
    }
  }

  // The vertex where the field crosses zero on the edge between corners a (inside) and b.
  int vertexOn(int64_t ia, int64_t ib, double fa, double fb, const Eigen::Vector3d& xa, const Eigen::Vector3d& xb) {
    const int64_t corners = static_cast<int64_t>(dims_[0] + 1) * (dims_[1] + 1) * (dims_[2] + 1);
    const int64_t key = std::min(ia, ib) * corners + std::max(ia, ib);
    auto it = edges_.find(key);
    if (it != edges_.end()) return it->second;
    const double t = fa / (fa - fb);  // fa < 0 <= fb, so t is in (0, 1]
    const int index = static_cast<int>(mesh_.vertices.size());
    mesh_.vertices.push_back(xa + t * (xb - xa));
    edges_.emplace(key, index);
    return index;
  }

  Field& field_;
  std::array<int, 3> dims_{};
  int root_level_ = 0;
  std::unordered_map<int64_t, int> edges_;
  TriangleMesh mesh_;
};

}  // namespace

TriangleMesh sweptSurface(const SweptSdf::Sweep& sweep, const SurfaceOptions& options) {
  if (!(options.cell > 0) || !std::isfinite(options.cell)) {
    throw std::invalid_argument("sweptSurface: expected a cell size > 0 m, got " + std::to_string(options.cell));
  }
  if (!(options.tolerance > 0) || !std::isfinite(options.tolerance)) {
    throw std::invalid_argument("sweptSurface: expected a tolerance > 0 m, got " + std::to_string(options.tolerance));
  }
  if (sweep.empty()) throw std::invalid_argument("sweptSurface: expected a prepared sweep, got an empty one");
  SweepField field(sweep, options);
  TriangleMesh mesh = Extractor<SweepField>(field).run();
  mesh.source = "swept surface (marching tetrahedra, cell " + std::to_string(options.cell) + " m)";
  return mesh;
}

SdfGrid SdfGrid::covering(const Eigen::AlignedBox3d& box, double cell) {
  if (!(cell > 0) || !std::isfinite(cell)) {
    throw std::invalid_argument("SdfGrid: expected a cell size > 0 m, got " + std::to_string(cell));
  }
  if (box.isEmpty() || !box.min().allFinite() || !box.max().allFinite()) {
    throw std::invalid_argument("SdfGrid: expected a finite, non-empty box");
  }
  SdfGrid grid;
  grid.origin = box.min();
  grid.cell = cell;
  for (int a = 0; a < 3; ++a) {
    const double cells = std::ceil(box.sizes()[a] / cell - 1e-9);
    if (cells > 1e5) throw std::invalid_argument("SdfGrid: more than 1e5 cells along an axis, cell " + std::to_string(cell));
    grid.corners[a] = std::max(2, static_cast<int>(cells) + 1);
  }
  return grid;
}

int64_t SdfGrid::closeAtBoundary() {
  if (static_cast<int64_t>(values.size()) != size()) {
    throw std::invalid_argument("SdfGrid::closeAtBoundary: expected " + std::to_string(size()) + " values, got " +
                                std::to_string(values.size()));
  }
  int64_t raised = 0;
  for (int k = 0; k < corners[2]; ++k)
    for (int j = 0; j < corners[1]; ++j)
      for (int i = 0; i < corners[0]; ++i) {
        const bool boundary = i == 0 || j == 0 || k == 0 || i == corners[0] - 1 || j == corners[1] - 1 || k == corners[2] - 1;
        float& v = values[index(i, j, k)];
        if (boundary && v < 0) {
          v = 0;
          ++raised;
        }
      }
  return raised;
}

TriangleMesh isoSurface(const SdfGrid& grid) {
  if (std::min({grid.corners[0], grid.corners[1], grid.corners[2]}) < 2 || !(grid.cell > 0)) {
    throw std::invalid_argument("isoSurface: expected a grid of at least 2 corners per axis and a cell > 0");
  }
  if (static_cast<int64_t>(grid.values.size()) != grid.size()) {
    throw std::invalid_argument("isoSurface: expected " + std::to_string(grid.size()) + " grid values, got " +
                                std::to_string(grid.values.size()));
  }
  GridField field(grid);
  TriangleMesh mesh = Extractor<const GridField>(field).run();
  mesh.source = "iso-surface (marching tetrahedra, cell " + std::to_string(grid.cell) + " m)";
  return mesh;
}

TriangleMesh isoSurface(const std::function<double(const Eigen::Vector3d&)>& sdf, const Eigen::AlignedBox3d& box,
                        double cell) {
  SdfGrid grid = SdfGrid::covering(box, cell);
  grid.values.resize(static_cast<size_t>(grid.size()));
  for (int k = 0; k < grid.corners[2]; ++k)
    for (int j = 0; j < grid.corners[1]; ++j)
      for (int i = 0; i < grid.corners[0]; ++i) grid.values[grid.index(i, j, k)] = static_cast<float>(sdf(grid.point(i, j, k)));
  grid.closeAtBoundary();
  return isoSurface(grid);
}

double surfaceArea(const TriangleMesh& mesh) {
  double area = 0;
  for (const auto& t : mesh.triangles) {
    area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
  }
  return area;
}

std::vector<double> cumulativeAreas(const TriangleMesh& mesh) {
  std::vector<double> cumulative(mesh.triangles.size());
  double area = 0;
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
    cumulative[i] = area;
  }
  if (!(area > 0)) throw std::invalid_argument("sampleSurface: expected a mesh with area > 0, got none");
  return cumulative;
}

Eigen::Vector3d pointOnMesh(const TriangleMesh& mesh, const std::vector<double>& cumulative, double u_triangle,
                            double u1, double u2) {
  const double target = u_triangle * cumulative.back();
  size_t index = std::upper_bound(cumulative.begin(), cumulative.end(), target) - cumulative.begin();
  index = std::min(index, cumulative.size() - 1);
  const auto& t = mesh.triangles[index];
  // Uniform on a triangle: a = 1 - sqrt(u1), b = sqrt(u1) (1 - u2), c = sqrt(u1) u2.
  const double r = std::sqrt(u1);
  return (1 - r) * mesh.vertices[t[0]] + r * (1 - u2) * mesh.vertices[t[1]] + r * u2 * mesh.vertices[t[2]];
}

}  // namespace swept
