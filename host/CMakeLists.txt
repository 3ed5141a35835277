# swept_core: robot, motion, geometry and network; depends on Eigen, urdfdom, assimp, qhull only.
add_library(swept_core
  src/geometry/shapes.cpp
  src/geometry/convex_hull.cpp
  src/geometry/shape_sdf.cpp
  src/geometry/swept_sdf.cpp
  src/geometry/swept_surface.cpp
  src/robot/mesh_loader.cpp
  src/robot/urdf_loader.cpp
  src/robot/robot_model.cpp
  src/robot/kinematics.cpp
  src/motion/path.cpp
  src/net/network.cpp
)
target_include_directories(swept_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(swept_core
  PUBLIC Eigen3::Eigen
  PRIVATE urdfdom::urdfdom_model console_bridge::console_bridge assimp::assimp Qhull::qhull_r)
set_target_properties(swept_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
