#pragma once
// A triangle mesh's directed edges as sorted 64-bit keys, shared by TriangleMesh::isClosed and the
// MeshSdf's edge pseudonormals, so that a MeshSdf sorts them once for both. (std::maps of the
// edges were 6 % of loading the mesh robot's MeshSdfs, and 5 % of their build.)
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "swept/geometry.hpp"

namespace swept::mesh_edges {

// The directed edge a -> b.
inline uint64_t key(int a, int b) {
  return static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32 | static_cast<uint32_t>(b);
}

// Every directed edge with its triangle, sorted by edge.
inline std::vector<std::pair<uint64_t, int>> sorted(const TriangleMesh& mesh) {
  std::vector<std::pair<uint64_t, int>> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    for (int k = 0; k < 3; ++k) edges.emplace_back(key(t[k], t[(k + 1) % 3]), static_cast<int>(i));
  }
  std::sort(edges.begin(), edges.end());
  return edges;
}

// The triangle that holds edge a -> b (sorted edges), or -1.
inline int triangleOf(const std::vector<std::pair<uint64_t, int>>& edges, int a, int b) {
  const uint64_t k = key(a, b);
  const auto it = std::lower_bound(edges.begin(), edges.end(), std::make_pair(k, -1));
  return it != edges.end() && it->first == k ? it->second : -1;
}

// Closed: each directed edge appears once and its reverse once, and there is a triangle.
inline bool closed(const std::vector<std::pair<uint64_t, int>>& edges) {
  if (edges.empty()) return false;
  for (size_t i = 0; i < edges.size(); ++i) {
    const uint64_t e = edges[i].first;
    if (i > 0 && edges[i - 1].first == e) return false;
    if (triangleOf(edges, static_cast<int>(e & 0xffffffffu), static_cast<int>(e >> 32)) < 0) return false;
  }
  return true;
}

}  // namespace swept::mesh_edges
