#pragma once
// swept's geometry conventions, stated once (see ARCHITECTURE.md) and followed by every header:
//  - Units: metres and radians in every API, file and message.
//  - Signed distance: positive outside, negative inside; touching (distance 0) counts as collision.
//    A motion is free for margin e when its clearance is > e.
//  - Frames: a pose X_AB is frame B expressed in frame A; a point p_AQ is point Q expressed in frame A.
//    W is the world frame, which is the robot's base (root link) frame.
//  - Joint order: the URDF's active (non-fixed) joints in depth-first order from the root, which for a
//    serial arm is base to tip. A configuration of the wrong length is an error, never truncated.
//  - Randomness: every generator takes an explicit seed; the same seed gives the same bytes.
#include <Eigen/Geometry>

namespace swept {

using Pose = Eigen::Isometry3d;  ///< X_AB: frame B in frame A, metres.

}  // namespace swept
