// Network::load / save: round trips in F32 and F16, and every way a file can be broken.
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "swept/network.hpp"

namespace swept {
namespace {

namespace fs = std::filesystem;

class NetworkFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("swept-net-io-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  static std::vector<uint8_t> readBytes(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
  }
  static void writeBytes(const std::string& p, const std::vector<uint8_t>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  // Splits a saved file into its JSON header and data section, so that a test can edit the header.
  static void split(const std::vector<uint8_t>& bytes, nlohmann::json& header, std::vector<uint8_t>& data) {
    uint64_t len;
    std::memcpy(&len, bytes.data(), 8);
    header = nlohmann::json::parse(std::string(bytes.begin() + 8, bytes.begin() + 8 + static_cast<long>(len)));
    data.assign(bytes.begin() + 8 + static_cast<long>(len), bytes.end());
  }
  static std::vector<uint8_t> join(const nlohmann::json& header, const std::vector<uint8_t>& data) {
    const std::string text = header.dump();
    const uint64_t len = text.size();
    std::vector<uint8_t> out(8 + text.size() + data.size());
    std::memcpy(out.data(), &len, 8);
    std::memcpy(out.data() + 8, text.data(), text.size());
    if (!data.empty()) std::memcpy(out.data() + 8 + text.size(), data.data(), data.size());
    return out;
  }

  // Saves a small network, lets `edit` change header and data, and expects load to throw a
  // message that names the file and contains `expected`.
  template <class Edit>
  void expectRefused(Edit edit, const std::string& expected) {
    const std::string p = path("broken.safetensors");
    Network::random(6, 8, 2, 11).save(p);
    nlohmann::json header;
    std::vector<uint8_t> data;
    split(readBytes(p), header, data);
    edit(header, data);
    writeBytes(p, join(header, data));
    expectLoadFails(p, expected);
  }
  static void expectLoadFails(const std::string& p, const std::string& expected) {
    try {
      Network::load(p);
      FAIL() << "load accepted a broken file; expected an error containing '" << expected << "'";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(p), std::string::npos) << "message does not name the file: " << what;
      EXPECT_NE(what.find(expected), std::string::npos) << "expected '" << expected << "' in: " << what;
    }
  }

  fs::path dir_;
};

void expectSameNetwork(const Network& a, const Network& b, float tolerance) {
  EXPECT_EQ(a.dof, b.dof);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.blocks, b.blocks);
  EXPECT_EQ(a.info.robot, b.info.robot);
  EXPECT_EQ(a.info.robot_hash, b.info.robot_hash);
  EXPECT_EQ(a.info.motion_type, b.info.motion_type);
  EXPECT_EQ(a.info.output_unit, b.info.output_unit);
  EXPECT_EQ(a.info.training, b.info.training);
  EXPECT_FLOAT_EQ(a.output_scale, b.output_scale);
  // The normalization is F32 in every file (see network_io.cpp): exact even in F16 files.
  EXPECT_EQ(a.input_offset, b.input_offset);
  EXPECT_EQ(a.input_scale, b.input_scale);
  auto near = [&](const Eigen::MatrixXf& x, const Eigen::MatrixXf& y, const char* what) {
    ASSERT_EQ(x.rows(), y.rows()) << what;
    ASSERT_EQ(x.cols(), y.cols()) << what;
    // Relative to each element: F16 rounds to 11 significant bits (relative error <= 2^-11).
    EXPECT_TRUE(((x - y).array().abs() <= tolerance * x.array().abs() + 1e-7f).all()) << what;
  };
  near(a.input.weight, b.input.weight, "input.weight");
  near(a.input.bias, b.input.bias, "input.bias");
  for (int i = 0; i < a.blocks; ++i) {
    near(a.block[i].weight, b.block[i].weight, "block weight");
    near(a.block[i].bias, b.block[i].bias, "block bias");
    EXPECT_EQ(a.block_scale[i], b.block_scale[i]);  // +-1 is exact in F16
  }
  near(a.output.weight, b.output.weight, "output.weight");
  near(a.output.bias, b.output.bias, "output.bias");
}

Network namedNetwork() {
  // 3 blocks of width 24 with dof 6: small, but rectangular blocks (24 x 39) catch transposes.
  Network net = Network::random(6, 24, 3, 5);
  net.info.robot = "kr6";
  net.info.robot_hash = "0123abcd";
  net.info.motion_type = "spline";
  net.info.training = R"({"epochs": 3, "note": "quotes \" and unicode \u00b5 survive"})";
  return net;
}

TEST_F(NetworkFileTest, F32RoundTripIsExact) {
  const Network net = namedNetwork();
  net.save(path("net.safetensors"));
  const Network back = Network::load(path("net.safetensors"));
  expectSameNetwork(net, back, 0.0f);
  EXPECT_FALSE(back.info.fp16_weights);
}

TEST_F(NetworkFileTest, F16RoundTripRoundsTo11Bits) {
  const Network net = namedNetwork();
  net.save(path("net16.safetensors"), true);
  const Network back = Network::load(path("net16.safetensors"));
  expectSameNetwork(net, back, 1.0f / 2048);
  EXPECT_TRUE(back.info.fp16_weights);
  // F16 halves the weight bytes: the file is well under the F32 file's size.
  net.save(path("net32.safetensors"));
  EXPECT_LT(fs::file_size(path("net16.safetensors")), 0.6 * fs::file_size(path("net32.safetensors")));
  // Saving what was loaded from F16 again as F16 changes nothing (values are already F16).
  back.save(path("again.safetensors"), true);
  expectSameNetwork(back, Network::load(path("again.safetensors")), 0.0f);
}

TEST_F(NetworkFileTest, ZeroBlocksRoundTrip) {
  const Network net = Network::random(2, 5, 0, 3);
  net.save(path("flat.safetensors"));
  expectSameNetwork(net, Network::load(path("flat.safetensors")), 0.0f);
}

TEST_F(NetworkFileTest, HeaderIsSafetensorsWithTheDocumentedMetadata) {
  const Network net = namedNetwork();
  net.save(path("net.safetensors"));
  nlohmann::json header;
  std::vector<uint8_t> data;
  split(readBytes(path("net.safetensors")), header, data);
  const auto& meta = header.at("__metadata__");
  EXPECT_EQ(meta.at("format"), "swept-net");
  EXPECT_EQ(meta.at("format_version"), "1");
  EXPECT_EQ(meta.at("dof"), "6");
  EXPECT_EQ(meta.at("blocks"), "3");
  EXPECT_EQ(meta.at("width"), "24");
  EXPECT_EQ(meta.at("input_layout"), "x,y,z,q0[6],q1[6]");
  EXPECT_EQ(meta.at("output_unit"), "mm");
  EXPECT_EQ(meta.at("motion_type"), "spline");
  EXPECT_EQ(header.at("blocks.1.weight").at("shape"), nlohmann::json::array({24, 24 + 15}));
  EXPECT_EQ(header.at("input_offset").at("shape"), nlohmann::json::array({15}));
  // Row-major like PyTorch: element [2, 5] of input.weight sits at 2 * 15 + 5.
  const auto begin = header.at("input.weight").at("data_offsets")[0].get<size_t>();
  float v;
  std::memcpy(&v, data.data() + begin + 4 * (2 * 15 + 5), 4);
  EXPECT_EQ(v, net.input.weight(2, 5));
}

TEST_F(NetworkFileTest, RefusesMissingFile) { expectLoadFails(path("nope.safetensors"), "cannot be opened"); }

TEST_F(NetworkFileTest, RefusesFileShorterThanHeaderLength) {
  writeBytes(path("short.safetensors"), {1, 2, 3});
  expectLoadFails(path("short.safetensors"), "truncated");
}

TEST_F(NetworkFileTest, RefusesHeaderLengthBeyondFile) {
  std::vector<uint8_t> bytes(8 + 10, ' ');
  const uint64_t len = 4000;
  std::memcpy(bytes.data(), &len, 8);
  writeBytes(path("long.safetensors"), bytes);
  expectLoadFails(path("long.safetensors"), "runs past the end");
}

TEST_F(NetworkFileTest, RefusesAbsurdHeaderLength) {
  std::vector<uint8_t> bytes(64, 0xff);  // length 2^64-1: random bytes, not a safetensors file
  writeBytes(path("garbage.safetensors"), bytes);
  expectLoadFails(path("garbage.safetensors"), "100 MB");
}

TEST_F(NetworkFileTest, RefusesTruncatedData) {
  Network::random(6, 8, 2, 11).save(path("net.safetensors"));
  auto bytes = readBytes(path("net.safetensors"));
  bytes.resize(bytes.size() - 10);
  writeBytes(path("net.safetensors"), bytes);
  expectLoadFails(path("net.safetensors"), "out of range");
}

TEST_F(NetworkFileTest, RefusesOverlappingTensors) {
  // output.bias pointed at the first 4 bytes of another tensor and loaded: weights read twice.
  expectRefused([](nlohmann::json& h, auto&) { h["output.bias"]["data_offsets"] = {0, 4}; },
                "tensors 'output.bias' and 'input_offset': data_offsets [0, 4] and [0, 60] overlap; expected disjoint tensors");
}

TEST_F(NetworkFileTest, RefusesCorruptJson) {
  Network::random(6, 8, 2, 11).save(path("net.safetensors"));
  auto bytes = readBytes(path("net.safetensors"));
  bytes[8] = 'X';  // the opening brace
  writeBytes(path("net.safetensors"), bytes);
  expectLoadFails(path("net.safetensors"), "corrupt JSON");
}

TEST_F(NetworkFileTest, RefusesMissingMetadata) {
  expectRefused([](nlohmann::json& h, auto&) { h.erase("__metadata__"); }, "no __metadata__");
}

TEST_F(NetworkFileTest, RefusesWrongFormat) {
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["format"] = "onnx"; }, "format is 'onnx'");
}

TEST_F(NetworkFileTest, RefusesWrongVersion) {
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["format_version"] = "3"; }, "format_version");
}

TEST_F(NetworkFileTest, RefusesMissingMetadataKey) {
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"].erase("robot_hash"); }, "'robot_hash'");
}

TEST_F(NetworkFileTest, RefusesATrainingRecordThatIsNotJsonOrHoldsNoLength) {
  // The record's p99 sets the culling allowance; one that did not parse fell back to defaults
  // without a word.
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = "{bad"; }, "'training': expected a JSON object");
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = R"({"test_p99_mm": -5})"; },
                "test_p99_mm: expected a length in (0, 10000] mm, got -5");
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = R"({"test_p99_mm": "big"})"; }, "test_p99_mm");
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = R"({"test_mae_m": 1e300})"; }, "test_mae_m");
  // Nor is such a file written: a diverged run's json.dumps writes NaN, which is not JSON.
  Network net = Network::random(6, 8, 2, 11);
  net.info.training = R"({"test_mae_mm": NaN})";
  try {
    net.save(path("diverged.safetensors"));
    FAIL() << "save accepted a training record that load refuses";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("does not parse as JSON (NaN and Infinity are not JSON)"), std::string::npos) << e.what();
  }
}

TEST_F(NetworkFileTest, ReadsTheFirstLoopSlackItWasTunedForAndRefusesABadOne) {
  // The slack a file records orders sweptd's and the benches' exact checks (recordedFirstLoopSlack).
  EXPECT_DOUBLE_EQ(recordedFirstLoopSlack(R"({"first_loop_slack_m": 0.0075})"), 0.0075);
  EXPECT_DOUBLE_EQ(recordedFirstLoopSlack(R"({"first_loop_slack_mm": 7.5})"), 0.0075);
  EXPECT_DOUBLE_EQ(recordedFirstLoopSlack(R"({"first_loop_slack_m": 0})"), 0.0);  // the paper's Algorithm 1
  EXPECT_EQ(recordedFirstLoopSlack(R"({"test_p99_mm": 36})"), -1);
  EXPECT_EQ(recordedFirstLoopSlack(""), -1);
  Network net = Network::random(6, 8, 2, 11);
  net.info.training = R"({"test_p99_mm": 35.5, "first_loop_slack_m": 0.0075})";
  net.save(path("slack.safetensors"));
  EXPECT_DOUBLE_EQ(recordedFirstLoopSlack(Network::load(path("slack.safetensors")).info.training), 0.0075);
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = R"({"first_loop_slack_m": -0.001})"; },
                "first_loop_slack_m: expected a slack in [0, 1] m, got -0.001");
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = R"({"first_loop_slack_m": 2})"; },
                "first_loop_slack_m: expected a slack in [0, 1] m, got 2");
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["training"] = R"({"first_loop_slack_mm": "7.5"})"; },
                "first_loop_slack_mm: expected a slack in [0, 1000] mm");
}

TEST_F(NetworkFileTest, RefusesNonIntegerArchitecture) {
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["width"] = "8.5"; }, "'width'");
}

TEST_F(NetworkFileTest, RefusesUnknownMotionType) {
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["motion_type"] = "circular"; }, "motion_type");
}

TEST_F(NetworkFileTest, RefusesInconsistentOutputUnit) {
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["output_scale"] = "1"; }, "contradicts");
}

TEST_F(NetworkFileTest, RefusesMissingTensor) {
  expectRefused([](nlohmann::json& h, auto&) { h.erase("blocks.1.bias"); }, "missing tensor 'blocks.1.bias'");
}

TEST_F(NetworkFileTest, RefusesMisShapedTensor) {
  // Same byte count, other shape: only the shape check can catch it.
  expectRefused([](nlohmann::json& h, auto&) { h["blocks.0.weight"]["shape"] = {23, 8}; },
                "expected shape [8, 23], got [23, 8]");
}

TEST_F(NetworkFileTest, RefusesArchitectureThatDisagreesWithTensors) {
  // Metadata says one block, the file holds two: the second block's tensors are unexpected.
  expectRefused([](nlohmann::json& h, auto&) { h["__metadata__"]["blocks"] = "1"; }, "unexpected tensor");
}

TEST_F(NetworkFileTest, RefusesUnsupportedDtype) {
  expectRefused([](nlohmann::json& h, auto&) { h["output.bias"]["dtype"] = "BF16"; }, "dtype BF16");
}

TEST_F(NetworkFileTest, RefusesOffsetsOutOfRange) {
  expectRefused([](nlohmann::json& h, auto& data) { h["output.bias"]["data_offsets"] = {data.size(), data.size() + 4}; },
                "out of range");
}

TEST_F(NetworkFileTest, RefusesOffsetsThatDoNotMatchTheShape) {
  expectRefused([](nlohmann::json& h, auto&) { h["input.bias"]["data_offsets"][1] = h["input.bias"]["data_offsets"][0].get<int>() + 4; },
                "data_offsets span 4 bytes, expected 32");
}

TEST_F(NetworkFileTest, RefusesNaNWeights) {
  expectRefused(
      [](nlohmann::json& h, auto& data) {
        const auto begin = h["blocks.1.weight"]["data_offsets"][0].get<size_t>();
        const float nan = std::nanf("");
        std::memcpy(data.data() + begin + 4 * 7, &nan, 4);
      },
      "blocks.1.weight");
}

TEST_F(NetworkFileTest, SaveRefusesWeightsThatOverflowF16) {
  Network net = Network::random(6, 8, 1, 2);
  net.block[0].weight(3, 4) = 1e6f;
  EXPECT_THROW(net.save(path("big.safetensors"), true), std::invalid_argument);
  EXPECT_NO_THROW(net.save(path("big.safetensors"), false));
}

TEST_F(NetworkFileTest, SaveRefusesInvalidNetwork) {
  Network net = Network::random(6, 8, 1, 2);
  net.block_scale[0].resize(3);
  EXPECT_THROW(net.save(path("bad.safetensors")), std::invalid_argument);
}

}  // namespace
}  // namespace swept
