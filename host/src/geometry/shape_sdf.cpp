#include "swept/shape_sdf.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

#include <Eigen/Geometry>

#include "swept/error.hpp"

namespace swept {

double signedDistance(const Box& box, const Eigen::Vector3d& p_GQ) {
  const Eigen::Vector3d q = p_GQ.cwiseAbs() - box.size / 2;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

double signedDistance(const Cylinder& cylinder, const Eigen::Vector3d& p_GQ) {
  const double dr = std::hypot(p_GQ.x(), p_GQ.y()) - cylinder.radius;
  const double dz = std::abs(p_GQ.z()) - cylinder.length / 2;
  return std::hypot(std::max(dr, 0.0), std::max(dz, 0.0)) + std::min(std::max(dr, dz), 0.0);
}

double signedDistance(const Sphere& sphere, const Eigen::Vector3d& p_GQ) { return p_GQ.norm() - sphere.radius; }

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c, int* feature) {
  int f = 6;
  Eigen::Vector3d result;
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    f = 0;
    result = a;
  } else {
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) {
      f = 1;
      result = b;
    } else {
      const double vc = d1 * d4 - d3 * d2;
      if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        f = 3;
        result = a + (d1 / (d1 - d3)) * ab;
      } else {
        const Eigen::Vector3d cp = p - c;
        const double d5 = ab.dot(cp), d6 = ac.dot(cp);
        if (d6 >= 0 && d5 <= d6) {
          f = 2;
          result = c;
        } else {
          const double vb = d5 * d2 - d1 * d6;
          if (vb <= 0 && d2 >= 0 && d6 <= 0) {
            f = 5;
            result = a + (d2 / (d2 - d6)) * ac;
          } else {
            const double va = d3 * d6 - d5 * d4;
            if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
              f = 4;
              result = b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
            } else {
              const double denom = 1.0 / (va + vb + vc);
              result = a + ab * (vb * denom) + ac * (vc * denom);
            }
          }
        }
      }
    }
  }
  if (feature) *feature = f;
  return result;
}

// ---------------------------------------------------------------------------------------------
// MeshSdf: an AABB tree over the triangles (median split on the longest axis, leaves of up to 4)
// and per-triangle pseudonormals for its 3 vertices, 3 edges and face.

struct MeshSdf::Impl {
  struct Node {
    Eigen::AlignedBox3d box;
    int left = -1, right = -1;  // children, or -1 for a leaf
    int first = 0, count = 0;   // triangles order[first .. first + count) of a leaf
  };
  struct Tri {
    Eigen::Vector3d a, b, c;
    // Pseudonormals indexed like closestPointOnTriangle's feature: vertices a, b, c; edges ab,
    // bc, ca; face.
    std::array<Eigen::Vector3d, 7> normal;
  };
  MeshPtr mesh;
  std::vector<Tri> tris;  // in tree order
  std::vector<Node> nodes;

  int build(std::vector<int>& order, std::vector<Eigen::Vector3d>& centroids, int first, int count) {
    Node node;
    for (int i = first; i < first + count; ++i) {
      const auto& t = mesh->triangles[order[i]];
      for (int k = 0; k < 3; ++k) node.box.extend(mesh->vertices[t[k]]);
    }
    const int index = static_cast<int>(nodes.size());
    nodes.push_back(node);
    if (count <= 4) {
      nodes[index].first = first;
      nodes[index].count = count;
      return index;
    }
    int axis;
    node.box.sizes().maxCoeff(&axis);
    const int half = count / 2;
    std::nth_element(order.begin() + first, order.begin() + first + half, order.begin() + first + count,
                     [&](int x, int y) { return centroids[x][axis] < centroids[y][axis]; });
    const int left = build(order, centroids, first, half);
    const int right = build(order, centroids, first + half, count - half);
    nodes[index].left = left;
    nodes[index].right = right;
    return index;
  }

  // Closest point search; returns squared distance, the closest point and its pseudonormal.
  double closest(const Eigen::Vector3d& p, double best_sq, Eigen::Vector3d* point, Eigen::Vector3d* normal) const {
    int stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& node = nodes[stack[--top]];
      if (node.box.squaredExteriorDistance(p) >= best_sq) continue;
      if (node.left < 0) {
        for (int i = node.first; i < node.first + node.count; ++i) {
          const Tri& t = tris[i];
          int feature;
          const Eigen::Vector3d c = closestPointOnTriangle(p, t.a, t.b, t.c, &feature);
          const double d_sq = (p - c).squaredNorm();
          if (d_sq < best_sq) {
            best_sq = d_sq;
            if (point) *point = c;
            if (normal) *normal = t.normal[feature];
          }
        }
        continue;
      }
      const double dl = nodes[node.left].box.squaredExteriorDistance(p);
      const double dr = nodes[node.right].box.squaredExteriorDistance(p);
      SWEPT_ASSERT(top + 2 <= 128);  // a median-split tree is log2(n) + 1 deep
      if (dl < dr) {
        stack[top++] = node.right;
        stack[top++] = node.left;
      } else {
        stack[top++] = node.left;
        stack[top++] = node.right;
      }
    }
    return best_sq;
  }
};

MeshSdf::MeshSdf(MeshPtr mesh) : impl_(std::make_unique<Impl>()) {
  if (!mesh) throw std::invalid_argument("MeshSdf: expected a mesh, got a null pointer");
  if (!mesh->isClosed()) {
    throw std::invalid_argument("MeshSdf: expected a closed mesh (every edge shared by two oppositely oriented "
                                "triangles) for a signed distance, got an open one: " + mesh->source);
  }
  impl_->mesh = mesh;
  const auto& V = mesh->vertices;
  const auto& T = mesh->triangles;
  const int n = static_cast<int>(T.size());
  // Pseudonormals: a face's unit normal; an edge's, the sum of its two faces' normals; a vertex's,
  // the sum of its faces' normals weighted by the face angle at the vertex.
  std::vector<Eigen::Vector3d> face(n), vertex(V.size(), Eigen::Vector3d::Zero());
  std::map<std::pair<int, int>, Eigen::Vector3d> edge;
  for (int i = 0; i < n; ++i) {
    const auto& t = T[i];
    const Eigen::Vector3d cross = (V[t[1]] - V[t[0]]).cross(V[t[2]] - V[t[0]]);
    face[i] = cross.norm() > 0 ? Eigen::Vector3d(cross.normalized()) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d u = V[t[(k + 1) % 3]] - V[t[k]], w = V[t[(k + 2) % 3]] - V[t[k]];
      const double nu = u.norm(), nw = w.norm();
      if (nu > 0 && nw > 0) vertex[t[k]] += std::acos(std::clamp(u.dot(w) / (nu * nw), -1.0, 1.0)) * face[i];
      const auto key = std::minmax(t[k], t[(k + 1) % 3]);
      auto [it, fresh] = edge.try_emplace({key.first, key.second}, Eigen::Vector3d::Zero());
      it->second += face[i];
    }
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<Eigen::Vector3d> centroids(n);
  for (int i = 0; i < n; ++i) centroids[i] = (V[T[i][0]] + V[T[i][1]] + V[T[i][2]]) / 3;
  impl_->nodes.reserve(2 * n);
  impl_->build(order, centroids, 0, n);
  impl_->tris.resize(n);
  for (int i = 0; i < n; ++i) {
    const auto& t = T[order[i]];
    auto& tri = impl_->tris[i];
    tri.a = V[t[0]];
    tri.b = V[t[1]];
    tri.c = V[t[2]];
    for (int k = 0; k < 3; ++k) {
      tri.normal[k] = vertex[t[k]];
      const auto key = std::minmax(t[k], t[(k + 1) % 3]);
      tri.normal[3 + k] = edge.at({key.first, key.second});
    }
    tri.normal[6] = face[order[i]];
  }
}

MeshSdf::~MeshSdf() = default;
MeshSdf::MeshSdf(MeshSdf&&) noexcept = default;
MeshSdf& MeshSdf::operator=(MeshSdf&&) noexcept = default;

const TriangleMesh& MeshSdf::mesh() const { return *impl_->mesh; }

double MeshSdf::distance(const Eigen::Vector3d& p_GQ, double upper) const {
  return std::sqrt(impl_->closest(p_GQ, upper >= 1e150 ? 1e300 : upper * upper, nullptr, nullptr));
}

double MeshSdf::signedDistance(const Eigen::Vector3d& p_GQ) const {
  Eigen::Vector3d c = p_GQ, normal = Eigen::Vector3d::UnitZ();
  const double d = std::sqrt(impl_->closest(p_GQ, 1e300, &c, &normal));
  return (p_GQ - c).dot(normal) >= 0 ? d : -d;
}

ShapeSdf::ShapeSdf(const Shape& shape) : shape_(shape) {
  if (const auto* box = std::get_if<Box>(&shape)) {
    bound_radius_ = box->size.norm() / 2;
  } else if (const auto* cyl = std::get_if<Cylinder>(&shape)) {
    bound_radius_ = std::hypot(cyl->radius, cyl->length / 2);
  } else if (const auto* sphere = std::get_if<Sphere>(&shape)) {
    bound_radius_ = sphere->radius;
  } else {
    const auto& mesh = std::get<MeshPtr>(shape);
    mesh_ = std::make_shared<MeshSdf>(mesh);
    Eigen::AlignedBox3d box;
    for (const auto& v : mesh->vertices) box.extend(v);
    bound_center_ = box.center();
    for (const auto& v : mesh->vertices) bound_radius_ = std::max(bound_radius_, (v - bound_center_).norm());
  }
}

double ShapeSdf::signedDistance(const Eigen::Vector3d& p_GQ) const {
  if (mesh_) return mesh_->signedDistance(p_GQ);
  return std::visit(
      [&](const auto& s) -> double {
        if constexpr (std::is_same_v<std::decay_t<decltype(s)>, MeshPtr>) {
          return 0;  // unreachable: meshes go through mesh_
        } else {
          return swept::signedDistance(s, p_GQ);
        }
      },
      shape_);
}

}  // namespace swept
