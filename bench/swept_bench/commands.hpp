#pragma once
// swept-bench subcommands. Each lives in its own file and registers itself with the app here.
#include <CLI/CLI.hpp>

namespace swept::bench {

// Add one declaration per subcommand (and its call in main.cpp):
void addCpuCommand(CLI::App& app);        // cpu.cpp: CpuEvaluator vs PyTorch, GFLOP/s and % of peak
void addLatencyCommand(CLI::App& app);    // latency.cpp: the paper's Table III
void addBoxWorldCommand(CLI::App& app);   // boxworld.cpp: box world, classification and Table IV
void addBinPickCommand(CLI::App& app);    // binpick.cpp: synthetic bin picking, Table V
void addServiceCommand(CLI::App& app);    // service.cpp: sweptd round trips, throughput, soak
void addAccuracyCommand(CLI::App& app);   // accuracy.cpp: the paper's Table II and classification on a test split

}  // namespace swept::bench
