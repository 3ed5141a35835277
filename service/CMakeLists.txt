# The service: swept_client (library a cell controller links), swept-client (its CLI), and
# swept_service (sweptd's core, also linked by the integration tests and swept-bench) with sweptd.
add_library(swept_client
  client/src/client.cpp
  client/src/wire_convert.cpp
  client/src/file_io.cpp
)
target_include_directories(swept_client
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/client/include
  # wire_convert.hpp and dds_support.hpp are shared with sweptd only.
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/client/src)
target_link_libraries(swept_client PUBLIC swept_core PRIVATE swept_proto nlohmann_json::nlohmann_json)

add_library(swept_service
  src/config.cpp
  src/scene_cache.cpp
  src/service_core.cpp
  src/evaluator_factory.cpp
  src/exact_service.cpp
  src/daemon.cpp
)
target_include_directories(swept_service
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/client/src)
target_link_libraries(swept_service
  PUBLIC swept_core swept_plan swept_client spdlog::spdlog
  PRIVATE swept_proto nlohmann_json::nlohmann_json)

if(TARGET swept_vk)
  target_link_libraries(swept_service PRIVATE swept_vk)
  target_compile_definitions(swept_service PRIVATE SWEPT_SERVICE_HAVE_VK=1)
endif()

add_executable(sweptd src/sweptd_main.cpp)
target_link_libraries(sweptd PRIVATE swept_service CLI11::CLI11)
target_compile_definitions(sweptd PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")

add_executable(swept-client client/swept_client_main.cpp)
target_link_libraries(swept-client PRIVATE swept_client CLI11::CLI11)
