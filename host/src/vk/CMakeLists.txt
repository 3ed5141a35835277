# swept_vk: VkEngine (Vulkan compute) over swept_core; built only when Vulkan and glslang are found.
add_library(swept_vk
  vk_context.cpp
  vk_engine.cpp)
target_include_directories(swept_vk
  PUBLIC ${PROJECT_SOURCE_DIR}/host/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(swept_vk PUBLIC swept_core PRIVATE swept_vk_shaders Vulkan::Vulkan spdlog::spdlog)
set_target_properties(swept_vk PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Vulkan structs are initialized as `T info{VK_STRUCTURE_TYPE_...}` (the rest zeroed), the idiom of
# the Vulkan samples; -Wextra would flag every one.
target_compile_options(swept_vk PRIVATE -Wno-missing-field-initializers)
