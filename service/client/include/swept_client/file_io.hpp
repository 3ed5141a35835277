#pragma once
// Files a cell controller hands to swept-client: point clouds (PLY, PCD, XYZ), motions (CSV,
// JSON) and scene boxes (JSON). Every reader throws std::invalid_argument naming the file and line
// (or element) that is wrong, and what was expected.
#include <string>
#include <vector>

#include "swept_client/messages.hpp"

namespace swept::service {

/// x, y, z per point (m), by extension: .ply (ascii or binary_little_endian; a vertex element with
/// float or double x, y, z; other properties and elements skipped), .pcd (DATA ascii; fields x y z
/// among others), .xyz (whitespace separated x y z per line, more columns ignored, '#' comments).
std::vector<float> readPointCloud(const std::string& path);

/// Motions, by extension:
///  .csv  one motion per line: type,q0[0..n-1],q1[0..n-1] with type linear or spline; '#'
///        comments; an optional header line: the first line, if it has at least three fields and
///        none is empty or a number (a line such as "Linear,0,0,..." is refused with its line
///        number, never skipped, so the motions keep the file's numbering).
///  .json [{"type": "linear"|"spline", "q0": [...], "q1": [...]},
///         {"type": "composite", "segments": [{"type": "linear", "q0": [...], "q1": [...]}, ...]}]
/// Joint counts are not checked here (the daemon checks them against the robot).
std::vector<MotionSpec> readMotions(const std::string& path);

/// [{"position": [x, y, z], "orientation": [x, y, z, w], "size": [sx, sy, sz]}, ...] in W (m).
std::vector<SceneBoxSpec> readBoxes(const std::string& path);

}  // namespace swept::service
