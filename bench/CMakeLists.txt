# Micro-benchmarks (Google Benchmark): why each exists is in bench/README.md.
add_executable(swept-microbench micro/kinematics.cpp)
target_link_libraries(swept-microbench PRIVATE swept_core benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(swept-microbench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")

# swept-bench: the paper's tables, one subcommand per file (swept_bench/commands.hpp).
add_executable(swept-bench swept_bench/main.cpp)
target_link_libraries(swept-bench PRIVATE swept_core CLI11::CLI11)
target_compile_definitions(swept-bench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}" SWEPT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
if(TARGET swept_service)
  # The service bench needs DDS, which is optional (top-level CMakeLists.txt).
  target_sources(swept-bench PRIVATE swept_bench/service.cpp)
  target_link_libraries(swept-bench PRIVATE swept_service)
  target_compile_definitions(swept-bench PRIVATE SWEPT_BENCH_HAVE_SERVICE=1)
  add_dependencies(swept-bench sweptd)  # runs it as a child process
endif()
