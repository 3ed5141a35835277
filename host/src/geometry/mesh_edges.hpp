#pragma once
// A triangle mesh's edges, paired up in one sort: shared by TriangleMesh::isClosed and the MeshSdf's
// edge pseudonormals, so that a MeshSdf pairs them once for both. (std::maps of the edges were 6 %
// of loading the mesh robot's MeshSdfs, and 5 % of their build; then the sorted directed edges,
// searched once per edge for the closedness test and again for the triangle across each edge:
// `BM_MeshSdfBuild` 158 ms with those searches, 135 ms so, pinned, mean of three.)
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "swept/geometry.hpp"

namespace swept::mesh_edges {

// For every triangle t and its edge k (from vertex k to vertex k + 1, mod 3), the triangle across
// that edge: across[3 t + k], the one holding the reverse edge. Empty when the mesh is not closed:
// it has no triangle, or some directed edge appears twice or without its reverse. (An edge from a
// vertex to itself is its own reverse: the triangle holding it is across it.)
inline std::vector<int> across(const TriangleMesh& mesh) {
  // Per directed edge: the undirected edge (smaller vertex in the high half) and, below, its slot
  // 3 t + k times 4 plus its direction: 0 from the smaller vertex, 1 towards it, 2 a loop.
  std::vector<std::pair<uint64_t, uint64_t>> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = static_cast<uint32_t>(t[k]), b = static_cast<uint32_t>(t[(k + 1) % 3]);
      const uint64_t key = static_cast<uint64_t>(std::min(a, b)) << 32 | std::max(a, b);
      edges.emplace_back(key, (3 * static_cast<uint64_t>(i) + k) * 4 + (a < b ? 0 : a > b ? 1 : 2));
    }
  }
  std::sort(edges.begin(), edges.end(), [](const auto& x, const auto& y) {
    return x.first != y.first ? x.first < y.first : (x.second & 3) < (y.second & 3);
  });
  std::vector<int> out(edges.size(), -1);
  for (size_t i = 0; i < edges.size();) {
    const uint64_t key = edges[i].first;
    size_t end = i;
    while (end < edges.size() && edges[end].first == key) ++end;
    const uint64_t first = edges[i].second;
    if ((first & 3) == 2) {
      if (end - i != 1) return {};
      out[first / 4] = static_cast<int>(first / 12);
    } else {
      if (end - i != 2 || (first & 3) != 0 || (edges[i + 1].second & 3) != 1) return {};
      const uint64_t second = edges[i + 1].second;
      out[first / 4] = static_cast<int>(second / 12);
      out[second / 4] = static_cast<int>(first / 12);
    }
    i = end;
  }
  return out;
}

// Closed: every directed edge appears once and its reverse once, and there is a triangle.
inline bool closed(const TriangleMesh& mesh) { return !across(mesh).empty(); }

}  // namespace swept::mesh_edges
