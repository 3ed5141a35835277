add_executable(swept-demo demo/main.cpp)
target_link_libraries(swept-demo PRIVATE swept_core CLI11::CLI11)

# swept-gen: the ground-truth dataset generator. The engine is a library so tests can drive it.
add_library(swept_gen STATIC gen/generator.cpp gen/npy.cpp gen/dataset.cpp)
target_include_directories(swept_gen PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/gen)
target_link_libraries(swept_gen PUBLIC swept_core PRIVATE TBB::tbb nlohmann_json::nlohmann_json)
add_executable(swept-gen gen/main.cpp)
target_link_libraries(swept-gen PRIVATE swept_gen CLI11::CLI11)

# swept-mesh: a network's swept volume meshed next to the ground truth. The pieces are a library
# so tests can drive them.
add_library(swept_meshtool STATIC mesh/render.cpp mesh/mesh_compare.cpp mesh/network_grid.cpp)
target_include_directories(swept_meshtool PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/mesh)
target_link_libraries(swept_meshtool PUBLIC swept_core)
add_executable(swept-mesh mesh/main.cpp)
target_link_libraries(swept-mesh PRIVATE swept_meshtool swept_gen CLI11::CLI11)
target_compile_definitions(swept-mesh PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")
# swept-label-bound: the swept-sphere bound of a dataset's points, for networks that take it as input.
add_executable(swept-label-bound gen/label_bound.cpp)
target_link_libraries(swept-label-bound PRIVATE swept_gen CLI11::CLI11 TBB::tbb nlohmann_json::nlohmann_json)
# swept-label-features: the per-motion input features of a dataset, for networks that take them.
add_executable(swept-label-features gen/label_features.cpp)
target_link_libraries(swept-label-features PRIVATE swept_gen CLI11::CLI11 TBB::tbb nlohmann_json::nlohmann_json)
