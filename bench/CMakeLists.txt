# Micro-benchmarks (Google Benchmark): why each exists is in bench/README.md.
add_executable(swept-microbench micro/kinematics.cpp micro/ground_truth.cpp)
target_link_libraries(swept-microbench PRIVATE swept_core swept_gen benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(swept-microbench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")
