#include "swept/swept_surface.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace swept {

namespace {

class Extractor {
 public:
  Extractor(const SweptSdf::Sweep& sweep, const SurfaceOptions& options) : sweep_(sweep), options_(options) {
    const Eigen::AlignedBox3d& b = sweep.bounds();
    // One cell of padding beyond the bounds: the outermost corners are outside, so the surface
    // never reaches the edge of the grid and comes out closed.
    origin_ = b.min() - Eigen::Vector3d::Constant(options.cell);
    const Eigen::Vector3d size = b.sizes() + Eigen::Vector3d::Constant(2 * options.cell);
    for (int a = 0; a < 3; ++a) dims_[a] = std::max(1, static_cast<int>(std::ceil(size[a] / options.cell)));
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
    return origin_ + options_.cell * Eigen::Vector3d(i, j, k);
  }
  int64_t cornerId(int i, int j, int k) const {
    return (static_cast<int64_t>(k) * (dims_[1] + 1) + j) * (dims_[0] + 1) + i;
  }
  double cornerValue(int i, int j, int k) {
    const int64_t id = cornerId(i, j, k);
    auto it = values_.find(id);
    if (it != values_.end()) return it->second;
    const double f = sweep_.distance(cornerPosition(i, j, k), options_.tolerance);
    values_.emplace(id, f);
    return f;
  }

  // An octree node: the cube of 2^level cells starting at cell (i, j, k).
  void visit(int i, int j, int k, int level) {
    if (i >= dims_[0] || j >= dims_[1] || k >= dims_[2]) return;
    const int n = 1 << level;
    const double half = 0.5 * n * options_.cell;
    const Eigen::Vector3d centre = cornerPosition(i, j, k) + Eigen::Vector3d::Constant(half);
    // The field is 1-Lipschitz: no zero in the cube when the centre is farther from the surface
    // than the half diagonal.
    if (sweep_.classify(centre, half * std::sqrt(3.0)) != 0) return;
    if (level == 1) {
      for (int c = 0; c < 8; ++c) cell(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
      return;
    }
    if (level == 0) {
      cell(i, j, k);
      return;
    }
    const int h = n / 2;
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
      f[c] = cornerValue(ci, cj, ck);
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

  const SweptSdf::Sweep& sweep_;
  SurfaceOptions options_;
  Eigen::Vector3d origin_;
  std::array<int, 3> dims_{};
  int root_level_ = 0;
  std::unordered_map<int64_t, double> values_;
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
  TriangleMesh mesh = Extractor(sweep, options).run();
  mesh.source = "swept surface (marching tetrahedra, cell " + std::to_string(options.cell) + " m)";
  return mesh;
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
