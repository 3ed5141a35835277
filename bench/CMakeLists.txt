# Micro-benchmarks (Google Benchmark): why each exists is in bench/README.md.
add_executable(swept-microbench micro/kinematics.cpp micro/ground_truth.cpp micro/exact_check.cpp micro/culling.cpp)
target_link_libraries(swept-microbench PRIVATE swept_core swept_gen swept_exact swept_plan benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(swept-microbench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")

# swept-bench: the paper's tables and the backend comparisons, one subcommand per file
# (bench/README.md). Backends come from the registry (swept_backends): the CPU evaluator always,
# Vulkan where found.
add_executable(swept-bench swept_bench/main.cpp swept_bench/cpu.cpp swept_bench/latency.cpp
  swept_bench/experiment.cpp swept_bench/boxworld.cpp swept_bench/binpick.cpp swept_bench/accuracy.cpp)
# The accuracy numbers are a library so tests check them on hand-made inputs.
add_library(swept_accuracy STATIC swept_bench/accuracy_metrics.cpp)
target_include_directories(swept_accuracy PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/swept_bench)
target_link_libraries(swept-bench PRIVATE swept_core swept_plan swept_gen swept_accuracy swept_backends CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(swept-bench PRIVATE SWEPT_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")
if(TARGET swept_service)
  # The service bench needs DDS, which is optional (top-level CMakeLists.txt).
  target_sources(swept-bench PRIVATE swept_bench/service.cpp)
  target_link_libraries(swept-bench PRIVATE swept_service)
  target_compile_definitions(swept-bench PRIVATE SWEPT_BENCH_HAVE_SERVICE=1 SWEPT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(swept-bench sweptd)  # runs it as a child process
endif()
