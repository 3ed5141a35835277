# GPU tests: any Vulkan device, lavapipe in CI (VK_DRIVER_FILES pins it; see PLATFORM.md).
include(${PROJECT_SOURCE_DIR}/cmake/SweptShaders.cmake)
set(d ${CMAKE_CURRENT_SOURCE_DIR}/shaders)
swept_embed_shaders(swept_vk_test_shaders FUNCTION testShader VARIANTS
  "fp16_storage|${d}/fp16_storage.comp"
  "fp16_arithmetic|${d}/fp16_arithmetic.comp"
  "subgroup_min|${d}/subgroup_min.comp"
  "push_constants|${d}/push_constants.comp"
  "spec_constants|${d}/spec_constants.comp"
  "loop_iterations|${d}/loop_iterations.comp")

swept_test(test_vk_features SOURCES test_vk_features.cpp LIBS swept_vk swept_vk_shaders swept_vk_test_shaders Vulkan::Vulkan)
target_include_directories(test_vk_features PRIVATE ${PROJECT_SOURCE_DIR}/host/src/vk)
swept_test(test_vk_engine SOURCES test_vk_engine.cpp LIBS swept_vk)
swept_test(test_vk_culling SOURCES test_vk_culling.cpp LIBS swept_vk)
swept_test(test_vk_bound_input SOURCES test_vk_bound_input.cpp LIBS swept_vk)
# bench/gpu.sh prepare + run on lavapipe, tiny sizes (the binaries it packs must be built first).
add_test(NAME gpu_sh_dry_run COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/gpu_sh_dry_run.sh ${CMAKE_BINARY_DIR})
set_tests_properties(gpu_sh_dry_run PROPERTIES TIMEOUT 300)
