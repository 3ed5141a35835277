# Micro-benchmarks (Google Benchmark): why each exists is in bench/README.md.
add_executable(swept-microbench micro/kinematics.cpp)
target_link_libraries(swept-microbench PRIVATE swept_core benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(swept-microbench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")

# swept-bench: the paper's tables (bench/README.md). Backends are compiled in where their
# libraries are: Vulkan (swept_vk) and the CPU evaluator.
add_executable(swept-bench swept_bench/main.cpp swept_bench/latency.cpp)
target_link_libraries(swept-bench PRIVATE swept_core CLI11::CLI11)
if(SWEPT_WITH_VULKAN)
  target_link_libraries(swept-bench PRIVATE swept_vk)
  target_compile_definitions(swept-bench PRIVATE SWEPT_BENCH_HAVE_VULKAN)
endif()
# CpuEvaluator's implementation lands separately; the cpu backend joins once it is in swept_core.
file(GLOB_RECURSE SWEPT_CPU_EVALUATOR_SOURCE ${PROJECT_SOURCE_DIR}/host/src/*/cpu_evaluator.cpp)
if(SWEPT_CPU_EVALUATOR_SOURCE)
  target_compile_definitions(swept-bench PRIVATE SWEPT_BENCH_HAVE_CPU_EVALUATOR)
endif()
