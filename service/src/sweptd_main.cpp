// sweptd: the clearance service of a robot cell (see service/README.md).
//   sweptd --config FILE     models, backend, limits, DDS domain and partition from FILE
//   sweptd                   the shipped model(s) in assets/models, backend auto
// Exits 0 after SIGTERM or SIGINT once in-flight work is answered; non-zero when it cannot start.
#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "config.hpp"
#include "daemon.hpp"

namespace {
std::string assetsDir() {
  if (const char* env = std::getenv("SWEPT_ASSETS_DIR")) return env;
  return SWEPT_ASSETS_DIR;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"sweptd: swept-volume clearance service over DDS (proto/swept.idl)"};
  std::string config_path;
  bool check_only = false;
  app.add_option("--config", config_path, "JSON config: models, backend, limits, dds (service/README.md)")
      ->check(CLI::ExistingFile);
  app.add_flag("--check", check_only, "load the config and every model, print what would be served, exit");
  bool no_cull = false;
  app.add_flag("--no-cull", no_cull, "evaluate every cloud point (the paper's behaviour; config cull.enabled false)");
  CLI11_PARSE(app, argc, argv);

  // Block the stop signals in every thread (the daemon's threads inherit this mask) and take them
  // synchronously below, so that shutdown runs in normal code, not in a signal handler.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  try {
    swept::service::DaemonConfig config = config_path.empty()
                                              ? swept::service::DaemonConfig::shippedDefaults(assetsDir())
                                              : swept::service::DaemonConfig::fromFile(config_path);
    if (no_cull) config.cull.enabled = false;
    if (check_only) {
      swept::service::ServiceCore core(config);
      const auto info = core.info();
      std::printf("device: %s\n", info.device.c_str());
      for (const auto& m : info.models) {
        std::printf("model %s: robot %s, %s, %s, measured MAE %.4f m\n", m.name.c_str(), m.robot.c_str(),
                    m.motion_type.c_str(), m.architecture.c_str(), m.measured_mae_m);
      }
      return 0;
    }
    swept::service::Daemon daemon(std::move(config));
    int signal_number = 0;
    sigwait(&stop_signals, &signal_number);
    spdlog::get("sweptd")->info("signal {}: stopping", signal_number == SIGTERM ? "SIGTERM" : "SIGINT");
    daemon.stop();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sweptd: %s\n", e.what());
    return 1;
  }
  return 0;
}
