# swept_backends: the backend registry (swept/backends.hpp) over every backend this build has:
# CpuEvaluator (swept_core) always, VkEngine (swept_vk) where Vulkan was found.
add_library(swept_backends ${CMAKE_CURRENT_SOURCE_DIR}/backends.cpp)
target_link_libraries(swept_backends PUBLIC swept_core)
if(TARGET swept_vk)
  target_link_libraries(swept_backends PRIVATE swept_vk)
  target_compile_definitions(swept_backends PRIVATE SWEPT_HAVE_VK=1)
endif()
set_target_properties(swept_backends PROPERTIES POSITION_INDEPENDENT_CODE ON)
