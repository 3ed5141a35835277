#pragma once
// Reading meshes (STL, DAE, OBJ and the rest of assimp's formats) and writing PLY.
#include <string>

#include "swept/geometry.hpp"

namespace swept {

/// Loads a triangle mesh and applies `scale` per axis. All of the file's meshes are merged with
/// their node transforms applied. Throws RobotDescriptionError naming the file when it is missing,
/// unreadable or holds no triangles.
MeshPtr loadMesh(const std::string& path, const Eigen::Vector3d& scale = Eigen::Vector3d::Ones());

/// Writes a binary little-endian PLY (vertices as float, faces as uchar count + int indices).
/// Optional per-vertex colours (0..255, one per vertex). Throws std::runtime_error if unwritable.
void writePly(const TriangleMesh& mesh, const std::string& path,
              const std::vector<Eigen::Matrix<unsigned char, 3, 1>>& colors = {});

}  // namespace swept
