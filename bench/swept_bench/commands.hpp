#pragma once
// swept-bench subcommands. Each lives in its own file and registers itself with the app here.
#include <CLI/CLI.hpp>

namespace swept::bench {

// Add one declaration per subcommand (and its call in main.cpp):
// void addLatencyCommand(CLI::App& app);    // latency.cpp: the paper's Table III
void addServiceCommand(CLI::App& app);       // service.cpp: sweptd round trips, throughput, soak

}  // namespace swept::bench
