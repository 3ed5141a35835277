# Micro-benchmarks (Google Benchmark): why each exists is in bench/README.md.
add_executable(swept-microbench micro/kinematics.cpp)
target_link_libraries(swept-microbench PRIVATE swept_core benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(swept-microbench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")

# swept-bench: the paper's tables (bench/README.md). One file per subcommand.
add_executable(swept-bench swept_bench/main.cpp swept_bench/experiment.cpp swept_bench/boxworld.cpp swept_bench/binpick.cpp)
target_link_libraries(swept-bench PRIVATE swept_plan CLI11::CLI11)
target_compile_definitions(swept-bench PRIVATE SWEPT_ASSETS_DIR="${SWEPT_ASSETS_DIR}")
