# The service: swept_client (library a cell controller links), swept-client (its CLI),
# swept_service_core (ServiceCore: sweptd's work without DDS, testable alone), and swept_service
# (sweptd's DDS side, also linked by the integration tests and swept-bench) with sweptd.

# The plain C++ messages (swept_client/messages.hpp), shared by the client and the DDS-free core.
add_library(swept_messages client/src/messages.cpp)
target_include_directories(swept_messages PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/client/include)
target_link_libraries(swept_messages PUBLIC swept_core)

add_library(swept_client
  client/src/client.cpp
  client/src/wire_convert.cpp
  client/src/file_io.cpp
)
target_include_directories(swept_client
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/client/include
  # wire_convert.hpp and dds_support.hpp are shared with sweptd only.
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/client/src)
target_link_libraries(swept_client PUBLIC swept_core swept_messages PRIVATE swept_proto nlohmann_json::nlohmann_json)

# No DDS here: nothing in these files may include swept.h or link swept_proto.
add_library(swept_service_core
  src/config.cpp
  src/scene_cache.cpp
  src/service_core.cpp
  src/evaluator_factory.cpp
  src/exact_service.cpp
)
target_include_directories(swept_service_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(swept_service_core
  PUBLIC swept_core swept_plan swept_messages
  PRIVATE nlohmann_json::nlohmann_json)

add_library(swept_service src/daemon.cpp)
target_include_directories(swept_service
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/client/src)
target_link_libraries(swept_service
  PUBLIC swept_service_core swept_client spdlog::spdlog
  PRIVATE swept_proto nlohmann_json::nlohmann_json)

# Backends (CpuEvaluator, VkEngine where built) come from the registry (swept/backends.hpp).
target_link_libraries(swept_service_core PRIVATE swept_backends)

add_executable(sweptd src/sweptd_main.cpp)
target_link_libraries(sweptd PRIVATE swept_service CLI11::CLI11)
target_compile_definitions(sweptd PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")

add_executable(swept-client client/swept_client_main.cpp)
target_link_libraries(swept-client PRIVATE swept_client CLI11::CLI11)
