#include "config.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "swept/backends.hpp"

namespace swept::service {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Reader {
  std::string origin;
  std::string base_dir;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::invalid_argument(origin + ": " + key + ": " + what);
  }
  void onlyKeys(const json& j, const std::string& where, std::set<std::string> allowed) const {
    if (!j.is_object()) fail(where, std::string("expected an object, got ") + j.type_name());
    for (const auto& [k, v] : j.items()) {
      if (!allowed.count(k)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(where.empty() ? k : where + "." + k, "unknown key (expected one of: " + list + ")");
      }
    }
  }
  std::string string(const json& j, const std::string& key) const {
    if (!j.is_string()) fail(key, std::string("expected a string, got ") + j.type_name());
    return j.get<std::string>();
  }
  std::string path(const json& j, const std::string& key) const {
    const fs::path p(string(j, key));
    return p.is_absolute() ? p.string() : (fs::path(base_dir) / p).lexically_normal().string();
  }
  uint64_t unsignedValue(const json& j, const std::string& key, uint64_t lo, uint64_t hi) const {
    if (!j.is_number_integer()) fail(key, std::string("expected an integer, got ") + j.dump());
    if (j.is_number_unsigned() ? false : j.get<int64_t>() < 0) fail(key, "expected >= " + std::to_string(lo) + ", got " + j.dump());
    const uint64_t v = j.get<uint64_t>();
    if (v < lo || v > hi) fail(key, "expected " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " + j.dump());
    return v;
  }
};

}  // namespace

DaemonConfig DaemonConfig::fromJsonText(const std::string& text, const std::string& base_dir, const std::string& origin) {
  Reader r{origin, base_dir};
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(origin + ": expected JSON: " + e.what());
  }
  DaemonConfig c;
  r.onlyKeys(j, "", {"models", "backend", "device", "cpu_threads", "workers", "limits", "exact", "cull", "dds", "log_level"});
  if (!j.contains("models") || !j["models"].is_array() || j["models"].empty()) {
    r.fail("models", "expected a non-empty array of {\"file\", \"robot\", \"name\"}");
  }
  std::set<std::string> names;
  for (size_t i = 0; i < j["models"].size(); ++i) {
    const json& m = j["models"][i];
    const std::string key = "models[" + std::to_string(i) + "]";
    r.onlyKeys(m, key, {"name", "file", "robot"});
    if (!m.contains("file")) r.fail(key + ".file", "missing (the .safetensors network file)");
    if (!m.contains("robot")) r.fail(key + ".robot", "missing (the URDF the model was trained for)");
    ModelConfig mc;
    mc.file = r.path(m["file"], key + ".file");
    mc.robot_urdf = r.path(m["robot"], key + ".robot");
    mc.name = m.contains("name") ? r.string(m["name"], key + ".name") : fs::path(mc.file).stem().string();
    if (mc.name.empty() || mc.name.size() > 64) r.fail(key + ".name", "expected 1..64 characters, got '" + mc.name + "'");
    if (!names.insert(mc.name).second) r.fail(key + ".name", "'" + mc.name + "' is used by two models");
    c.models.push_back(mc);
  }
  if (j.contains("backend")) {
    c.backend = r.string(j["backend"], "backend");
    // The backends of this build (swept/backends.hpp), or "auto".
    std::string expected;
    bool known = c.backend == "auto";
    for (const Backend& b : backends()) {
      expected += "\"" + b.name + "\", ";
      known |= c.backend == b.name;
    }
    if (!known) r.fail("backend", "expected " + expected + "or \"auto\", got \"" + c.backend + "\"");
  }
  if (j.contains("device")) c.device = r.string(j["device"], "device");
  if (j.contains("cpu_threads")) c.cpu_threads = static_cast<int>(r.unsignedValue(j["cpu_threads"], "cpu_threads", 0, 1024));
  if (j.contains("workers")) c.workers = static_cast<int>(r.unsignedValue(j["workers"], "workers", 1, 256));
  if (j.contains("log_level")) {
    c.log_level = r.string(j["log_level"], "log_level");
    static const std::set<std::string> levels{"trace", "debug", "info", "warn", "error", "off"};
    if (!levels.count(c.log_level)) r.fail("log_level", "expected trace, debug, info, warn, error or off, got " + c.log_level);
  }
  if (j.contains("limits")) {
    const json& l = j["limits"];
    r.onlyKeys(l, "limits", {"points_per_scene", "motions_per_request", "segments_per_motion", "scenes",
                             "scene_memory_mb", "queue_depth", "queue_per_client", "default_timeout_ms",
                             "max_timeout_ms", "batch_requests", "batch_pairs"});
    auto u32 = [&](const char* key, uint32_t& out, uint64_t lo, uint64_t hi) {
      if (l.contains(key)) out = static_cast<uint32_t>(r.unsignedValue(l[key], std::string("limits.") + key, lo, hi));
    };
    // Upper bounds keep every count within the wire's 32-bit sequences and a sample under ~1 GB.
    u32("points_per_scene", c.limits.points_per_scene, 1, 50'000'000);
    u32("motions_per_request", c.limits.motions_per_request, 1, 1'000'000);
    u32("segments_per_motion", c.limits.segments_per_motion, 1, 10'000);
    u32("scenes", c.limits.scenes, 1, 100'000);
    u32("queue_depth", c.limits.queue_depth, 1, 1'000'000);
    u32("queue_per_client", c.limits.queue_per_client, 1, 1'000'000);
    u32("default_timeout_ms", c.limits.default_timeout_ms, 1, 3'600'000);
    u32("max_timeout_ms", c.limits.max_timeout_ms, 1, 3'600'000);
    u32("batch_requests", c.limits.batch_requests, 1, 256);
    if (l.contains("batch_pairs")) {
      c.limits.batch_pairs = r.unsignedValue(l["batch_pairs"], "limits.batch_pairs", 1, uint64_t{1} << 32);
    }
    if (l.contains("scene_memory_mb")) {
      c.limits.scene_memory_bytes = r.unsignedValue(l["scene_memory_mb"], "limits.scene_memory_mb", 1, 1u << 20) << 20;
    }
  }
  // A deadline that is not given follows a lower maximum; one that is given must not exceed it.
  const bool default_given = j.contains("limits") && j["limits"].is_object() && j["limits"].contains("default_timeout_ms");
  if (c.limits.default_timeout_ms > c.limits.max_timeout_ms) {
    if (!default_given) {
      c.limits.default_timeout_ms = c.limits.max_timeout_ms;
    } else {
      r.fail("limits.default_timeout_ms", "expected at most limits.max_timeout_ms (" + std::to_string(c.limits.max_timeout_ms) +
                                              "), got " + std::to_string(c.limits.default_timeout_ms));
    }
  }
  if (j.contains("exact")) {
    const json& e = j["exact"];
    r.onlyKeys(e, "exact", {"mode", "robot_geometry", "steps"});
    if (e.contains("mode")) {
      c.exact.mode = r.string(e["mode"], "exact.mode");
      if (c.exact.mode != "discrete" && c.exact.mode != "decision" && c.exact.mode != "certified") {
        r.fail("exact.mode", "expected \"discrete\", \"decision\" or \"certified\", got \"" + c.exact.mode + "\"");
      }
    }
    if (e.contains("robot_geometry")) {
      c.exact.robot_geometry = r.string(e["robot_geometry"], "exact.robot_geometry");
      if (c.exact.robot_geometry != "detailed" && c.exact.robot_geometry != "convex") {
        r.fail("exact.robot_geometry", "expected \"detailed\" or \"convex\", got \"" + c.exact.robot_geometry + "\"");
      }
    }
    if (e.contains("steps")) c.exact.steps = static_cast<int>(r.unsignedValue(e["steps"], "exact.steps", 1, 100'000));
  }
  if (j.contains("cull")) {
    const json& cu = j["cull"];
    r.onlyKeys(cu, "cull", {"enabled", "settle", "lookahead", "witness", "first_loop_slack_m", "cap_m", "allowance_m"});
    if (cu.contains("lookahead")) c.cull.lookahead = static_cast<int>(r.unsignedValue(cu["lookahead"], "cull.lookahead", 1, 64));
    for (const auto& [key, out] : {std::pair<const char*, bool*>{"enabled", &c.cull.enabled}, {"settle", &c.cull.settle},
                                   {"witness", &c.cull.witness}}) {
      if (!cu.contains(key)) continue;
      const std::string name = std::string("cull.") + key;
      if (!cu[key].is_boolean()) r.fail(name, std::string("expected true or false, got ") + cu[key].dump());
      *out = cu[key].get<bool>();
    }
    // A cap or allowance of 0 would cull nothing useful and is a typo more likely than a wish; the
    // upper end (10 m) is far beyond any cell and keeps the float cap exact enough.
    auto metres = [&](const char* key, double& out) {
      if (!cu.contains(key)) return;
      const std::string name = std::string("cull.") + key;
      if (!cu[key].is_number()) r.fail(name, std::string("expected a number of metres, got ") + cu[key].dump());
      const double v = cu[key].get<double>();
      if (!(v > 0) || !(v <= 10)) r.fail(name, "expected a value in (0, 10] m, got " + cu[key].dump());
      out = v;
    };
    metres("cap_m", c.cull.cap_m);
    metres("allowance_m", c.cull.allowance_m);
    // 0 is the paper's Algorithm 1 (check above the margin), so it is allowed here.
    if (cu.contains("first_loop_slack_m")) {
      const json& v = cu["first_loop_slack_m"];
      if (!v.is_number()) r.fail("cull.first_loop_slack_m", "expected a number of metres, got " + v.dump());
      const double slack = v.get<double>();
      if (!(slack >= 0) || !(slack <= 1)) r.fail("cull.first_loop_slack_m", "expected a value in [0, 1] m, got " + v.dump());
      c.cull.first_loop_slack_m = slack;
    }
  }
  if (j.contains("dds")) {
    const json& d = j["dds"];
    r.onlyKeys(d, "dds", {"domain", "partition", "security", "max_message_mb"});
    // 232 is the largest domain id the DDSI port mapping allows with default port parameters.
    if (d.contains("domain")) c.dds.domain = static_cast<uint32_t>(r.unsignedValue(d["domain"], "dds.domain", 0, 232));
    if (d.contains("partition")) {
      c.dds.partition = r.string(d["partition"], "dds.partition");
      if (c.dds.partition.empty() || c.dds.partition.find_first_of("*?[]\\") != std::string::npos) {
        r.fail("dds.partition", "expected a non-empty name without wildcards (*?[]\\), got \"" + c.dds.partition + "\"");
      }
    }
    if (d.contains("max_message_mb")) {
      c.dds.max_message_mb = static_cast<uint32_t>(r.unsignedValue(d["max_message_mb"], "dds.max_message_mb", 1, 2047));
    }
    if (d.contains("security")) {
      // Either the layout tools/dds-security.sh makes ({"cell_dir", "identity"}) or the six files.
      const json& s = d["security"];
      r.onlyKeys(s, "dds.security", {"cell_dir", "identity", "identity_ca", "identity_certificate", "private_key",
                                     "permissions_ca", "governance", "permissions"});
      DdsSecurityFiles& f = c.dds.security;
      if (s.contains("cell_dir")) {
        const std::string name = s.contains("identity") ? r.string(s["identity"], "dds.security.identity") : "sweptd";
        f = DdsSecurityFiles::fromCellDir(r.path(s["cell_dir"], "dds.security.cell_dir"), name);
      }
      auto file = [&](const char* key, std::string& out) {
        if (s.contains(key)) out = r.path(s[key], std::string("dds.security.") + key);
        if (out.empty()) r.fail(std::string("dds.security.") + key, "missing (or give cell_dir)");
        if (!fs::exists(out)) r.fail(std::string("dds.security.") + key, "no such file: " + out);
      };
      file("identity_ca", f.identity_ca);
      file("identity_certificate", f.identity_certificate);
      file("private_key", f.private_key);
      file("permissions_ca", f.permissions_ca);
      file("governance", f.governance);
      file("permissions", f.permissions);
    }
  }
  return c;
}

DaemonConfig DaemonConfig::fromFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot read the config file");
  std::stringstream ss;
  ss << in.rdbuf();
  return fromJsonText(ss.str(), fs::absolute(path).parent_path().string(), path);
}

int DaemonConfig::defaultWorkers() {
  // Half the hardware threads: each worker's CPU evaluator uses several cores itself.
  return std::clamp(static_cast<int>(std::thread::hardware_concurrency()) / 2, 1, 8);
}

DaemonConfig DaemonConfig::shippedDefaults(const std::string& assets_dir) {
  // The models we ship for the KR 6 R900 (assets/models/*.md are their model cards).
  const fs::path models = fs::path(assets_dir) / "models";
  const fs::path robot = fs::path(assets_dir) / "robots" / "kr6r900" / "kr6r900.urdf";
  DaemonConfig c;
  // Each model name takes the first of its files that is shipped. The LINEAR default is the
  // network that corrects the swept-sphere bound, fine-tuned to predict low near the surface
  // (assets/models/kr6r900_linear_bound_q20.md says why), then the bound network it was tuned
  // from, then the paper's.
  const std::pair<const char*, std::vector<const char*>> names[] = {
      {"kr6r900_linear", {"kr6r900_linear_bound_q20", "kr6r900_linear_bound", "kr6r900_linear"}},
      {"kr6r900_spline", {"kr6r900_spline_bound", "kr6r900_spline"}}};
  for (const auto& [name, files] : names)
    for (const char* stem : files) {
      const fs::path file = models / (std::string(stem) + ".safetensors");
      if (!fs::exists(file)) continue;
      c.models.push_back({name, file.string(), robot.string()});
      break;
    }
  if (c.models.empty()) {
    std::string expected;
    for (const auto& [name, files] : names)
      for (const char* stem : files) expected += (expected.empty() ? "" : ", ") + (models / (std::string(stem) + ".safetensors")).string();
    throw std::invalid_argument("no shipped model: expected one of " + expected +
                                " to exist; train one (tools/train) or pass --config FILE naming a model");
  }
  return c;
}

}  // namespace swept::service
