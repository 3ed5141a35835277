# swept_core: robot, motion, geometry and network; depends on Eigen, urdfdom, assimp, qhull,
# nlohmann-json (network files), TBB (CpuEvaluator's threads) and oneDNN (its block GEMMs; gomp for
# omp_set_num_threads, see dnnl_block_gemm.cpp).
add_library(swept_core
  src/geometry/shapes.cpp
  src/geometry/convex_hull.cpp
  src/geometry/oriented_box.cpp
  src/geometry/scene.cpp
  src/geometry/shape_sdf.cpp
  src/geometry/swept_sdf.cpp
  src/geometry/swept_sdf_prepare.cpp
  src/geometry/swept_surface.cpp
  src/geometry/sphere_model.cpp
  src/geometry/swept_bound.cpp
  src/geometry/collision_witness.cpp
  src/robot/mesh_loader.cpp
  src/robot/urdf_loader.cpp
  src/robot/robot_model.cpp
  src/robot/kinematics.cpp
  src/motion/path.cpp
  src/motion/motion_features.cpp
  src/net/network.cpp
  src/net/network_io.cpp
  src/net/cpu_evaluator.cpp
  src/net/dnnl_block_gemm.cpp
  src/net/random_inputs.cpp
)
target_include_directories(swept_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(swept_core
  PUBLIC Eigen3::Eigen
  PRIVATE urdfdom::urdfdom_model console_bridge::console_bridge assimp::assimp Qhull::qhull_r
          nlohmann_json::nlohmann_json TBB::tbb DNNL::dnnl gomp)
set_target_properties(swept_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# SweptBound::prepare's sphere loop takes square roots of values it has clamped to >= 0; without
# errno (which nothing here reads) the compiler can vectorize them. Results are unchanged (IEEE sqrt).
# No contraction into fused multiply-adds: the 16-lane culling query must give the scalar query's
# values bit for bit, which holds when neither fuses (swept_bound.cpp, query16).
set_source_files_properties(src/geometry/swept_bound.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-ffp-contract=off")

# swept_exact: the FCL exact checker; FCL and octomap stay private (pImpl in exact_checker.hpp).
find_package(fcl REQUIRED)
find_package(octomap REQUIRED)
add_library(swept_exact src/exact/exact_checker.cpp src/exact/certifier.cpp src/exact/reproduction.cpp)
target_include_directories(swept_exact PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(swept_exact PUBLIC swept_core PRIVATE fcl ${OCTOMAP_LIBRARIES})
set_target_properties(swept_exact PROPERTIES POSITION_INDEPENDENT_CODE ON)

# swept_plan: GCC-NN (the paper's Algorithm 1), the baseline, and the experiments' scene generators.
add_library(swept_plan src/plan/gcc_nn.cpp src/plan/box_world.cpp src/plan/bin_picking.cpp)
target_link_libraries(swept_plan PUBLIC swept_exact swept_core)
set_target_properties(swept_plan PROPERTIES POSITION_INDEPENDENT_CODE ON)
