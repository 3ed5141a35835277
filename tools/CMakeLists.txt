add_executable(swept-demo demo/main.cpp)
target_link_libraries(swept-demo PRIVATE swept_core CLI11::CLI11)

# swept-gen: the ground-truth dataset generator. The engine is a library so tests can drive it.
add_library(swept_gen STATIC gen/generator.cpp gen/npy.cpp)
target_include_directories(swept_gen PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/gen)
target_link_libraries(swept_gen PUBLIC swept_core PRIVATE TBB::tbb nlohmann_json::nlohmann_json)
add_executable(swept-gen gen/main.cpp)
target_link_libraries(swept-gen PRIVATE swept_gen CLI11::CLI11)
