include(GoogleTest)

# One test executable per area, mirroring host/src/.
function(swept_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}" SWEPT_TEST_DATA_DIR="${SWEPT_TEST_DATA_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

swept_test(test_robot
  SOURCES unit/robot/test_urdf.cpp unit/robot/test_kinematics.cpp unit/robot/test_convex.cpp
  LIBS swept_core)
swept_test(test_motion SOURCES unit/motion/test_path.cpp LIBS swept_core)
swept_test(test_geometry
  SOURCES unit/geometry/test_shape_sdf.cpp unit/geometry/test_swept_sdf.cpp unit/geometry/test_swept_surface.cpp
  LIBS swept_core)
swept_test(test_gen SOURCES unit/gen/test_gen.cpp LIBS swept_gen nlohmann_json::nlohmann_json)
target_compile_definitions(test_gen PRIVATE SWEPT_GEN_BIN="$<TARGET_FILE:swept-gen>")
add_dependencies(test_gen swept-gen)
