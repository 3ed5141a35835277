#include <array>
#include <cstdint>
#include <cstring>
#include <unordered_map>
#include <fstream>
#include <stdexcept>
#include <string>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "swept/error.hpp"
#include "swept/mesh_io.hpp"

namespace swept {

namespace {

void collect(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent, const Eigen::Vector3d& scale,
             TriangleMesh& out) {
  const aiMatrix4x4 transform = parent * node->mTransformation;
  for (unsigned m = 0; m < node->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[node->mMeshes[m]];
    const int base = static_cast<int>(out.vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D p = transform * mesh->mVertices[v];
      out.vertices.emplace_back(p.x * scale.x(), p.y * scale.y(), p.z * scale.z());
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines carry no volume
      out.triangles.emplace_back(base + static_cast<int>(face.mIndices[0]), base + static_cast<int>(face.mIndices[1]),
                                 base + static_cast<int>(face.mIndices[2]));
    }
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c) collect(scene, node->mChildren[c], transform, scale, out);
}

// Assimp keeps vertices apart that differ in any attribute (an STL's per-face normals), which leaves
// a closed surface looking open. Welding by exact position restores the connectivity that closedness
// tests and inside/outside queries need; triangles that collapse are dropped. Vertices keep the
// order of their first use. Hashed by the coordinates' bits (-0 taken as +0, which compares equal to
// it); NaN never reaches here (loadMesh refuses it first). This replaces assimp's own
// JoinIdenticalVertices step, which welds by every attribute and was most of a mesh's load time
// (kr6r900_mesh's 14 STLs: 16 % of swept-gen's start-up, ahead of a std::map weld of its own).
void weld(TriangleMesh& mesh) {
  struct Key {
    uint64_t bits[3];
    bool operator==(const Key& o) const { return bits[0] == o.bits[0] && bits[1] == o.bits[1] && bits[2] == o.bits[2]; }
  };
  struct Hash {
    size_t operator()(const Key& k) const {
      uint64_t h = 0x9E3779B97F4A7C15ull;
      for (const uint64_t b : k.bits) h = (h ^ b) * 0xBF58476D1CE4E5B9ull;
      return static_cast<size_t>(h ^ (h >> 31));
    }
  };
  std::unordered_map<Key, int, Hash> index;
  index.reserve(mesh.vertices.size());
  std::vector<Eigen::Vector3d> vertices;
  std::vector<int> remap(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto& v = mesh.vertices[i];
    Key key;
    for (int a = 0; a < 3; ++a) {
      const double x = v[a] + 0.0;  // -0 -> +0
      std::memcpy(&key.bits[a], &x, sizeof x);
    }
    auto [it, inserted] = index.emplace(key, static_cast<int>(vertices.size()));
    if (inserted) vertices.push_back(v);
    remap[i] = it->second;
  }
  std::vector<Eigen::Vector3i> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3i r(remap[t[0]], remap[t[1]], remap[t[2]]);
    if (r[0] != r[1] && r[1] != r[2] && r[0] != r[2]) triangles.push_back(r);
  }
  mesh.vertices = std::move(vertices);
  mesh.triangles = std::move(triangles);
}

}  // namespace

MeshPtr loadMesh(const std::string& path, const Eigen::Vector3d& scale) {
  if (!std::ifstream(path).good()) {
    throw RobotDescriptionError("mesh '" + path + "': file is missing or unreadable");
  }
  Assimp::Importer importer;
  // A negative scale mirrors the mesh; the winding is flipped below to keep normals outward.
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_SortByPType);
  if (!scene || !scene->mRootNode) {
    throw RobotDescriptionError("mesh '" + path + "': cannot be read (" + importer.GetErrorString() +
                                "); expected an STL, DAE, OBJ or other assimp format");
  }
  auto mesh = std::make_shared<TriangleMesh>();
  mesh->source = path;
  collect(scene, scene->mRootNode, aiMatrix4x4(), scale, *mesh);
  // Before welding: a NaN coordinate would weld with nothing (or, in a map ordered by position,
  // compare equal to every other and be merged into an arbitrary vertex), and its triangles would
  // be bent or dropped without a word (an obstacle with holes, or a link with less geometry than
  // it has).
  for (size_t v = 0; v < mesh->vertices.size(); ++v) {
    if (!mesh->vertices[v].allFinite()) {
      throw RobotDescriptionError("mesh '" + path + "': vertex " + std::to_string(v) + " is not finite (" +
                                  std::to_string(mesh->vertices[v].x()) + ", " + std::to_string(mesh->vertices[v].y()) + ", " +
                                  std::to_string(mesh->vertices[v].z()) + "); expected finite coordinates");
    }
  }
  weld(*mesh);
  if (mesh->triangles.empty()) {
    throw RobotDescriptionError("mesh '" + path + "': holds no triangles; expected a surface mesh");
  }
  if (scale.prod() < 0) {
    for (auto& t : mesh->triangles) std::swap(t[1], t[2]);
  }
  return mesh;
}

void writePly(const TriangleMesh& mesh, const std::string& path,
              const std::vector<Eigen::Matrix<unsigned char, 3, 1>>& colors) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("writePly: cannot open '" + path + "' for writing");
  const bool with_colors = !colors.empty();
  if (with_colors && colors.size() != mesh.vertices.size()) {
    throw std::invalid_argument("writePly: expected one colour per vertex (" + std::to_string(mesh.vertices.size()) +
                                "), got " + std::to_string(colors.size()));
  }
  out << "ply\nformat binary_little_endian 1.0\ncomment swept, metres\n";
  out << "element vertex " << mesh.vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (with_colors) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const float xyz[3] = {static_cast<float>(mesh.vertices[i].x()), static_cast<float>(mesh.vertices[i].y()),
                          static_cast<float>(mesh.vertices[i].z())};
    out.write(reinterpret_cast<const char*>(xyz), sizeof xyz);
    if (with_colors) out.write(reinterpret_cast<const char*>(colors[i].data()), 3);
  }
  for (const auto& t : mesh.triangles) {
    const uint8_t n = 3;
    const int32_t idx[3] = {t[0], t[1], t[2]};
    out.put(static_cast<char>(n));
    out.write(reinterpret_cast<const char*>(idx), sizeof idx);
  }
  if (!out) throw std::runtime_error("writePly: write to '" + path + "' failed");
}

}  // namespace swept
