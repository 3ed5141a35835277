#include <cmath>
#include <random>
#include <span>
#include <sstream>

#include <nlohmann/json.hpp>

#include "swept/error.hpp"
#include "swept/network.hpp"

namespace swept {

namespace {

// The training record's keys for the measured mean error and p99, in the order they are read:
// metres first, else millimetres (converted). Network::validate checks every one present.
using Keys = std::span<const char* const>;
constexpr const char* kMaeMetres[] = {"measured_mae_m", "test_mae_m", "mae_m", "val_mae_m"};
constexpr const char* kMaeMillimetres[] = {"measured_mae_mm", "test_mae_mm", "mae_mm", "val_mae_mm"};
constexpr const char* kP99Metres[] = {"measured_p99_m", "test_p99_m", "p99_m"};
constexpr const char* kP99Millimetres[] = {"measured_p99_mm", "test_p99_mm", "p99_mm"};
constexpr const char* kSlackMetres[] = {"first_loop_slack_m"};
constexpr const char* kSlackMillimetres[] = {"first_loop_slack_mm"};

}  // namespace

std::string BoundInput::json() const {
  nlohmann::ordered_json j = {{"sphere_cell", sphere_cell}, {"max_step", max_step}, {"chunk", chunk},
                              {"clamp_m", clamp}, {"base", base}};
  return j.dump();
}

std::string BoundInput::problem() const {
  auto within = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  const auto text = numberText;
  if (!within(sphere_cell, 1e-3, 10)) return "sphere_cell: expected 0.001 to 10 m, got " + text(sphere_cell);
  if (!within(max_step, 1e-3, 10)) return "max_step: expected 0.001 to 10 m, got " + text(max_step);
  if (chunk < 1 || chunk > 4096) return "chunk: expected 1 to 4096 sub-steps, got " + std::to_string(chunk);
  if (!(std::isfinite(clamp) && clamp > 0 && clamp <= 100)) return "clamp_m: expected more than 0 and at most 100 m, got " + text(clamp);
  return "";
}

double Network::flopsPerEvaluation() const {
  const double in = inputDim();
  return 2.0 * (width * in + blocks * width * (width + in) + width);
}

void Network::validate() const {
  auto fail = [](const std::string& what, const std::string& expected, const std::string& got) {
    throw std::invalid_argument("network tensor " + what + ": expected " + expected + ", got " + got);
  };
  if (!info.training.empty()) {
    // The training record is read for the model's measured error and its p99, which sets the
    // culling allowance: a record that does not parse, or a figure that is not a length, would
    // silently fall back to defaults. Checked here, so that no such file is written either.
    auto bad = [](const std::string& what) { throw std::invalid_argument("__metadata__ 'training'" + what); };
    const auto record = nlohmann::json::parse(info.training, nullptr, /*allow_exceptions=*/false);
    if (record.is_discarded()) {
      bad(": expected a JSON object, got text that does not parse as JSON (NaN and Infinity are not JSON): '" +
          info.training.substr(0, 80) + "'");
    }
    if (!record.is_object()) bad(": expected a JSON object, got " + record.dump().substr(0, 80));
    auto length = [&](Keys keys, double most, const char* unit) {
      for (const char* key : keys) {
        // null: not measured (export writes it for a NaN, a run without test points).
        if (record.contains(key) && !record[key].is_null() &&
            !(record[key].is_number() && record[key].get<double>() > 0 && record[key].get<double>() <= most)) {
          bad(std::string(" ") + key + ": expected a length in (0, " + numberText(most) + "] " + unit + ", got " +
              record[key].dump());
        }
      }
    };
    for (const Keys keys : {Keys(kMaeMetres), Keys(kP99Metres)}) length(keys, 10, "m");
    for (const Keys keys : {Keys(kMaeMillimetres), Keys(kP99Millimetres)}) length(keys, 10000, "mm");
    // The first-loop slack may be 0 (the paper's Algorithm 1); at most 1 m, as sweptd's config.
    auto slack = [&](Keys keys, double most, const char* unit) {
      for (const char* key : keys) {
        if (record.contains(key) && !record[key].is_null() &&
            !(record[key].is_number() && record[key].get<double>() >= 0 && record[key].get<double>() <= most)) {
          bad(std::string(" ") + key + ": expected a slack in [0, " + numberText(most) + "] " + unit + ", got " +
              record[key].dump());
        }
      }
    };
    slack(kSlackMetres, 1, "m");
    slack(kSlackMillimetres, 1000, "mm");
  }
  auto shape = [](Eigen::Index r, Eigen::Index c) {
    std::ostringstream os;  // (not string operator+: GCC 12 warns falsely with -Wrestrict there)
    os << "[" << r << ", " << c << "]";
    return os.str();
  };
  if (dof < 1 || width < 1 || blocks < 0) {
    fail("architecture", "dof >= 1, width >= 1, blocks >= 0",
         "dof=" + std::to_string(dof) + " width=" + std::to_string(width) + " blocks=" + std::to_string(blocks));
  }
  const int in = inputDim();
  auto check = [&](const std::string& name, const Eigen::MatrixXf& m, Eigen::Index r, Eigen::Index c) {
    if (m.rows() != r || m.cols() != c) fail(name, shape(r, c), shape(m.rows(), m.cols()));
    if (!m.allFinite()) fail(name, "finite values", "NaN or infinity");
  };
  check("input_offset", input_offset, in, 1);
  check("input_scale", input_scale, in, 1);
  check("input.weight", input.weight, width, in);
  check("input.bias", input.bias, width, 1);
  if (static_cast<int>(block.size()) != blocks || static_cast<int>(block_scale.size()) != blocks) {
    fail("blocks", std::to_string(blocks) + " blocks", std::to_string(block.size()) + " weights and " +
                                                           std::to_string(block_scale.size()) + " scales");
  }
  for (int b = 0; b < blocks; ++b) {
    const std::string prefix = "blocks." + std::to_string(b) + ".";
    check(prefix + "weight", block[b].weight, width, width + in);
    check(prefix + "bias", block[b].bias, width, 1);
    check(prefix + "scale", block_scale[b], width, 1);
  }
  check("output.weight", output.weight, 1, width);
  check("output.bias", output.bias, 1, 1);
  if (!(std::isfinite(output_scale) && output_scale > 0)) {
    fail("output_scale", "a positive number of metres per output unit", std::to_string(output_scale));
  }
  if (bound_input) {
    const std::string problem = bound_input->problem();
    if (!problem.empty()) fail("bound_input", "every field in range (" + problem + ")", bound_input->json());
  }
}

Network Network::random(int dof, int width, int blocks, uint64_t seed, std::optional<BoundInput> bound) {
  std::mt19937_64 rng(seed);
  Network net;
  net.dof = dof;
  net.width = width;
  net.blocks = blocks;
  net.bound_input = bound;
  net.info.robot = "random";
  net.info.motion_type = "linear";
  const int in = net.inputDim();
  auto fill = [&](Eigen::Index rows, Eigen::Index cols, double fan_in) {
    std::normal_distribution<float> n(0.0f, static_cast<float>(std::sqrt(1.0 / fan_in)));
    Eigen::MatrixXf m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
    return m;
  };
  // A normalization like a trained model's: points in a ~2 m box, joints in ~+-3 rad.
  net.input_offset = Eigen::VectorXf::Zero(in);
  net.input_offset.head(3) << 0.0f, 0.0f, 0.4f;
  net.input_scale = Eigen::VectorXf::Constant(in, 1.0f / 3.0f);
  net.input_scale.head(3).setConstant(1.0f);
  if (bound) {  // b in [-0.1 m, clamp] to about [-1, 1]
    net.input_offset[3] = static_cast<float>(bound->clamp / 2);
    net.input_scale[3] = static_cast<float>(2.0 / bound->clamp);
  }
  net.input.weight = fill(width, in, in);
  net.input.bias = fill(width, 1, 4.0 * width);
  for (int b = 0; b < blocks; ++b) {
    net.block.push_back({fill(width, width + in, 2.0 * (width + in) * (b + 1)), fill(width, 1, 4.0 * width)});
    Eigen::VectorXf s(width);
    std::bernoulli_distribution positive(0.8);
    for (int i = 0; i < width; ++i) s[i] = positive(rng) ? 1.0f : -1.0f;
    net.block_scale.push_back(s);
  }
  // Outputs of tens to hundreds of millimetres, the range a trained model produces.
  net.output.weight = fill(1, width, width / 1e4);
  net.output.bias = Eigen::VectorXf::Constant(1, 50.0f);
  net.output_scale = 0.001f;
  return net;
}

void Network::requireCompatible(const std::string& robot_hash, const std::string& motion_type) const {
  if (info.robot_hash != robot_hash) {
    throw std::invalid_argument("network for robot '" + info.robot + "' (urdf hash " + info.robot_hash +
                                ") does not match the requested robot (urdf hash " + robot_hash + ")");
  }
  if (info.motion_type != motion_type) {
    throw std::invalid_argument("network trained for motion type '" + info.motion_type + "', requested '" +
                                motion_type + "'");
  }
}

namespace {

double reference(const Network& net, const Eigen::Vector3d& p_WQ, const double* bound, const Eigen::VectorXd& q0,
                 const Eigen::VectorXd& q1) {
  const int in = net.inputDim();
  Eigen::VectorXd u(in);
  if (bound) u << p_WQ, *bound, q0, q1;
  else u << p_WQ, q0, q1;
  u = (u - net.input_offset.cast<double>()).cwiseProduct(net.input_scale.cast<double>());
  Eigen::VectorXd h = net.input.weight.cast<double>() * u + net.input.bias.cast<double>();
  Eigen::VectorXd z(net.width + in);
  for (int b = 0; b < net.blocks; ++b) {
    z << h, u;
    const Eigen::VectorXd a = net.block[b].weight.cast<double>() * z + net.block[b].bias.cast<double>();
    h += net.block_scale[b].cast<double>().cwiseProduct(a.cwiseMax(0.0));
  }
  const double out = net.output.weight.cast<double>().row(0).dot(h) + net.output.bias[0];
  return out * net.output_scale + (bound && net.bound_input->base ? *bound : 0.0);
}

}  // namespace

double evaluateReference(const Network& net, const Eigen::Vector3d& p_WQ, const Eigen::VectorXd& q0,
                         const Eigen::VectorXd& q1) {
  if (net.bound_input) {
    throw std::invalid_argument("evaluateReference: this network takes the swept-sphere bound as an input; pass it");
  }
  return reference(net, p_WQ, nullptr, q0, q1);
}

double evaluateReference(const Network& net, const Eigen::Vector3d& p_WQ, double bound, const Eigen::VectorXd& q0,
                         const Eigen::VectorXd& q1) {
  if (!net.bound_input) {
    throw std::invalid_argument("evaluateReference: this network takes no bound input, got one");
  }
  return reference(net, p_WQ, &bound, q0, q1);
}

namespace {

// The first of `metres_keys` (else of `mm_keys`, converted) that the training JSON holds, or -1.
double trainingFigure(const std::string& training_json, Keys metres_keys, Keys mm_keys) {
  if (training_json.empty()) return -1;
  const auto j = nlohmann::json::parse(training_json, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return -1;
  // Metres first; a record in millimetres is converted.
  for (const char* key : metres_keys) {
    if (j.contains(key) && j[key].is_number()) return j[key].get<double>();
  }
  for (const char* key : mm_keys) {
    if (j.contains(key) && j[key].is_number()) return j[key].get<double>() / 1000.0;
  }
  return -1;
}

}  // namespace

double measuredMae(const std::string& training_json) { return trainingFigure(training_json, kMaeMetres, kMaeMillimetres); }

double measuredP99(const std::string& training_json) { return trainingFigure(training_json, kP99Metres, kP99Millimetres); }

double recordedFirstLoopSlack(const std::string& training_json) {
  return trainingFigure(training_json, kSlackMetres, kSlackMillimetres);
}

}  // namespace swept
