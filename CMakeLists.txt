cmake_minimum_required(VERSION 3.25)
# C is enabled because Cyclone DDS's idlc emits C for the service's message types.
project(swept VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Release, Debug, RelWithDebInfo or Asan" FORCE)
endif()
# Asan: AddressSanitizer + UndefinedBehaviorSanitizer, the configuration the suite must pass under.
set(CMAKE_CXX_FLAGS_ASAN "-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined")
set(CMAKE_C_FLAGS_ASAN "${CMAKE_CXX_FLAGS_ASAN}")
set(CMAKE_EXE_LINKER_FLAGS_ASAN "-fsanitize=address,undefined")
set(CMAKE_SHARED_LINKER_FLAGS_ASAN "-fsanitize=address,undefined")

option(SWEPT_NATIVE "Optimize for this machine's CPU (-march=native)" ON)
add_compile_options(-Wall -Wextra)
# GCC 12 reports false maybe-uninitialized warnings inside its own avx512fintrin.h when Eigen
# vectorizes with -march=native; they drown real warnings.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized)
endif()
if(SWEPT_NATIVE)
  add_compile_options(-march=native)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)
find_package(console_bridge REQUIRED)
find_package(assimp REQUIRED)
find_package(Qhull REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(TBB REQUIRED)
# oneDNN (CpuEvaluator's bf16 GEMMs). Debian's dnnl-config.cmake insists on the OpenCL development
# files because the library was also built with a GPU runtime we never use; an imported target over
# the library and headers avoids pulling OpenCL headers in for nothing.
find_path(DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp REQUIRED)
find_library(DNNL_LIBRARY dnnl REQUIRED)
add_library(DNNL::dnnl UNKNOWN IMPORTED)
set_target_properties(DNNL::dnnl PROPERTIES IMPORTED_LOCATION ${DNNL_LIBRARY}
  INTERFACE_INCLUDE_DIRECTORIES ${DNNL_INCLUDE_DIR})
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
# Vulkan is optional: without it everything but swept_vk (and its tests and bench backend) builds.
find_package(Vulkan)
find_program(SWEPT_GLSLANG_VALIDATOR glslangValidator)
if(Vulkan_FOUND AND SWEPT_GLSLANG_VALIDATOR)
  set(SWEPT_WITH_VULKAN ON)
else()
  set(SWEPT_WITH_VULKAN OFF)
  message(STATUS "swept: Vulkan or glslangValidator not found; building without swept_vk")
endif()
# DDS is needed only by the service (proto/, service/); everything else builds without it.
find_package(CycloneDDS QUIET)

set(SWEPT_ASSETS_DIR ${CMAKE_SOURCE_DIR}/assets)
set(SWEPT_TEST_DATA_DIR ${CMAKE_SOURCE_DIR}/tests/data)

enable_testing()
add_subdirectory(host)
if(SWEPT_WITH_VULKAN)
  add_subdirectory(shaders)
  add_subdirectory(host/src/vk)
endif()
add_subdirectory(host/src/backends)
add_subdirectory(tools)
if(CycloneDDS_FOUND)
  add_subdirectory(proto)
  add_subdirectory(service)
else()
  message(STATUS "Cyclone DDS not found: sweptd, swept-client and their tests are not built")
endif()
add_subdirectory(bench)
add_subdirectory(tests)
add_subdirectory(python)
