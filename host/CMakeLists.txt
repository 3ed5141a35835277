# swept_core: robot, motion, geometry and network; depends on Eigen, urdfdom, assimp, qhull,
# nlohmann-json (network files), TBB (CpuEvaluator's threads) and oneDNN (its bf16 GEMMs; gomp for
# omp_set_num_threads, see cpu_evaluator_bf16.cpp).
add_library(swept_core
  src/geometry/shapes.cpp
  src/geometry/convex_hull.cpp
  src/robot/mesh_loader.cpp
  src/robot/urdf_loader.cpp
  src/robot/robot_model.cpp
  src/robot/kinematics.cpp
  src/motion/path.cpp
  src/net/network.cpp
  src/net/network_io.cpp
  src/net/cpu_evaluator.cpp
  src/net/cpu_evaluator_bf16.cpp
)
target_include_directories(swept_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(swept_core
  PUBLIC Eigen3::Eigen
  PRIVATE urdfdom::urdfdom_model console_bridge::console_bridge assimp::assimp Qhull::qhull_r
          nlohmann_json::nlohmann_json TBB::tbb DNNL::dnnl gomp)
set_target_properties(swept_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
