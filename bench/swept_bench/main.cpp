// swept-bench: prints the paper's tables, measured on this machine (see bench/README.md).
#include <cstdio>
#include <exception>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"swept-bench: the paper's tables (latency, accuracy, box world, bin picking), measured here"};
  app.require_subcommand(1);
  swept::bench::addCpuCommand(app);
  swept::bench::addLatencyCommand(app);
  swept::bench::addBoxWorldCommand(app);
  swept::bench::addBinPickCommand(app);
#ifdef SWEPT_BENCH_HAVE_SERVICE
  swept::bench::addServiceCommand(app);
#endif
  swept::bench::addAccuracyCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
