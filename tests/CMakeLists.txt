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
swept_test(test_motion SOURCES unit/motion/test_path.cpp unit/motion/test_motion_features.cpp LIBS swept_core)
swept_test(test_exact SOURCES unit/exact/test_exact_checker.cpp unit/exact/test_exact_broad_phase.cpp LIBS swept_exact swept_plan)
# The exact checker's reproductions compile and pass as printed: a program prints one case per
# motion type (and an infeasible one) at build time, and test_exact_reproduction is built from it.
add_executable(exact_reproduction_cases unit/exact/reproduction_cases.cpp)
target_link_libraries(exact_reproduction_cases PRIVATE swept_exact)
target_compile_definitions(exact_reproduction_cases PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/exact_reproductions.cpp
  COMMAND exact_reproduction_cases ${CMAKE_CURRENT_BINARY_DIR}/exact_reproductions.cpp
  DEPENDS exact_reproduction_cases
  COMMENT "Printing the exact checker's reproductions")
swept_test(test_exact_reproduction SOURCES ${CMAKE_CURRENT_BINARY_DIR}/exact_reproductions.cpp LIBS swept_exact)
swept_test(test_plan SOURCES unit/plan/test_gcc_nn.cpp unit/plan/test_scenes.cpp LIBS swept_plan)
swept_test(test_net
  SOURCES unit/net/test_network_io.cpp unit/net/test_cpu_evaluator.cpp
  LIBS swept_core nlohmann_json::nlohmann_json)
swept_test(test_net_golden SOURCES unit/net/test_golden.cpp LIBS swept_core nlohmann_json::nlohmann_json)
# Every backend of the registry against the double-precision oracle (the table of allowed error in it).
swept_test(test_backends SOURCES unit/net/test_backend_parity.cpp LIBS swept_backends)

# The Python side (tools/train): fold and file-writer tests, and the whole pipeline (synthetic
# dataset -> 2 epochs of training -> export), whose fresh export the C++ golden test then checks.
set(SWEPT_TRAIN_DIR ${CMAKE_SOURCE_DIR}/tools/train)
set(SWEPT_FRESH_GOLDEN ${CMAKE_BINARY_DIR}/tests/net-golden-fresh)
add_test(NAME train_export COMMAND /usr/bin/python3 ${SWEPT_TRAIN_DIR}/test_export.py)
add_test(NAME train_gpu_dry_run COMMAND ${SWEPT_TRAIN_DIR}/test_gpu_dry_run.sh $<TARGET_FILE:swept-gen>)
add_test(NAME train_distributed COMMAND /usr/bin/python3 ${SWEPT_TRAIN_DIR}/test_distributed.py)
add_test(NAME train_pipeline COMMAND /usr/bin/python3 ${SWEPT_TRAIN_DIR}/test_train.py --out ${SWEPT_FRESH_GOLDEN}
  --out-bound ${SWEPT_FRESH_GOLDEN}-bound)
set_tests_properties(train_pipeline PROPERTIES FIXTURES_SETUP net_fresh_export)
add_test(NAME net_golden_fresh COMMAND test_net_golden)
set_tests_properties(net_golden_fresh PROPERTIES FIXTURES_REQUIRED net_fresh_export
  ENVIRONMENT SWEPT_GOLDEN_DIR=${SWEPT_FRESH_GOLDEN})
# The same for the bound-input model the pipeline test trains (issue 12).
add_test(NAME net_golden_fresh_bound COMMAND test_net_golden)
set_tests_properties(net_golden_fresh_bound PROPERTIES FIXTURES_REQUIRED net_fresh_export
  ENVIRONMENT SWEPT_GOLDEN_DIR=${SWEPT_FRESH_GOLDEN}-bound)
if(SWEPT_WITH_VULKAN)
  add_subdirectory(gpu)
endif()
swept_test(test_geometry
  SOURCES unit/geometry/test_shape_sdf.cpp unit/geometry/test_swept_sdf.cpp unit/geometry/test_swept_surface.cpp
  LIBS swept_core)
swept_test(test_gen SOURCES unit/gen/test_gen.cpp LIBS swept_gen nlohmann_json::nlohmann_json)
target_compile_definitions(test_gen PRIVATE SWEPT_GEN_BIN="$<TARGET_FILE:swept-gen>"
  SWEPT_LABEL_FEATURES_BIN="$<TARGET_FILE:swept-label-features>")
add_dependencies(test_gen swept-gen swept-label-features)

if(TARGET swept_service)
  # swept-bench service --find-free on one scene: the settled and the batch FindFirstFree paths
  # through a daemon must find the same motion (the bench fails otherwise), so the mode cannot rot.
  add_test(NAME bench_service_find_free COMMAND swept-bench service --model ${SWEPT_ASSETS_DIR}/models/kr6r900_linear_bound.safetensors
           --find-free 1 --requests 2 --threads 1)
  swept_test(test_service_parts SOURCES unit/service/test_service_parts.cpp LIBS swept_service)
  target_include_directories(test_service_parts PRIVATE ${CMAKE_SOURCE_DIR}/service/client/src)
  target_link_libraries(test_service_parts PRIVATE swept_proto)
  # ServiceCore without DDS: exact scenes that cannot lie, validation, extreme inputs.
  swept_test(test_service_core SOURCES unit/service/test_exact_scenes.cpp unit/service/test_service_core.cpp
    LIBS swept_service_core)
  # Random extreme inputs through ServiceCore; also run from the Asan build (ASan + UBSan).
  swept_test(test_service_fuzz SOURCES unit/service/test_service_fuzz.cpp LIBS swept_service_core)
  if(TARGET swept_vk)
    # Request batching on the Vulkan backend (lavapipe here): batched answers equal answers alone.
    swept_test(test_service_batch SOURCES unit/service/test_service_batch.cpp LIBS swept_service_core swept_vk)
  endif()
endif()

if(TARGET sweptd)
  # Integration: sweptd and clients over DDS, confined to loopback by run_isolated.sh (a fresh
  # network namespace where unshare works). Not swept_test(): the launcher must be set before
  # gtest_discover_tests reads it.
  add_executable(test_service_integration integration/test_service.cpp)
  target_link_libraries(test_service_integration PRIVATE swept_service GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_service_integration PRIVATE
    SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}" SWEPTD_PATH="$<TARGET_FILE:sweptd>")
  set_target_properties(test_service_integration PROPERTIES
    CROSSCOMPILING_EMULATOR ${CMAKE_CURRENT_SOURCE_DIR}/integration/run_isolated.sh)
  add_dependencies(test_service_integration sweptd)
  if(TARGET swept_vk)
    target_link_libraries(test_service_integration PRIVATE swept_vk)
    target_compile_definitions(test_service_integration PRIVATE SWEPT_SERVICE_HAVE_VK=1)
  endif()
  gtest_discover_tests(test_service_integration DISCOVERY_TIMEOUT 60)

  # Hostile participants and DDS Security (service/README.md's security table, a test per row).
  add_executable(test_service_attacks integration/test_service_attacks.cpp)
  target_link_libraries(test_service_attacks PRIVATE swept_service swept_proto GTest::gtest GTest::gtest_main)
  target_include_directories(test_service_attacks PRIVATE ${CMAKE_SOURCE_DIR}/service/client/src)
  target_compile_definitions(test_service_attacks PRIVATE
    SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}" SWEPTD_PATH="$<TARGET_FILE:sweptd>"
    SWEPT_SECURITY_SCRIPT="${CMAKE_SOURCE_DIR}/tools/dds-security.sh"
    SWEPT_SELF_PATH="$<TARGET_FILE:test_service_attacks>")
  set_target_properties(test_service_attacks PROPERTIES
    CROSSCOMPILING_EMULATOR ${CMAKE_CURRENT_SOURCE_DIR}/integration/run_isolated.sh)
  add_dependencies(test_service_attacks sweptd)
  gtest_discover_tests(test_service_attacks DISCOVERY_TIMEOUT 60)
endif()
swept_test(test_mesh SOURCES unit/mesh/test_swept_mesh.cpp LIBS swept_meshtool swept_gen)
target_compile_definitions(test_mesh PRIVATE SWEPT_MESH_BIN="$<TARGET_FILE:swept-mesh>")
add_dependencies(test_mesh swept-mesh)
swept_test(test_accuracy SOURCES unit/bench/test_accuracy.cpp LIBS swept_accuracy swept_gen nlohmann_json::nlohmann_json)
target_compile_definitions(test_accuracy PRIVATE SWEPT_BENCH_BIN="$<TARGET_FILE:swept-bench>")
add_dependencies(test_accuracy swept-bench)
# Issue 11: the sphere cover, the swept bound (against SweptSdf) and culling in the evaluators.
swept_test(test_bound
  SOURCES unit/geometry/test_sphere_model.cpp unit/geometry/test_swept_bound.cpp unit/net/test_culling.cpp
          unit/net/test_bound_input.cpp unit/geometry/test_cloud_index.cpp unit/geometry/test_collision_witness.cpp
  LIBS swept_core swept_plan)
