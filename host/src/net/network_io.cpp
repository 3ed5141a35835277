// Network::load / save: the safetensors layout documented in swept/network.hpp.
//
// safetensors is small enough to read by hand (8-byte length, JSON, raw bytes), and Debian has no
// C++ safetensors library; nlohmann-json parses the header. Every check names the file, so a
// message from the service says which model file is broken and how.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <deque>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <tuple>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "swept/motion.hpp"
#include "swept/network.hpp"

namespace swept {
namespace {

static_assert(std::endian::native == std::endian::little, "safetensors stores little-endian tensors");

constexpr const char* kFormat = "swept-net";
constexpr const char* kFormatVersion = "1";
constexpr const char* kFormatVersionBound = "2";  // with a bound input (swept/network.hpp)
// safetensors' own reference implementation refuses headers above 100 MB; so do we, which also
// keeps a garbage length from turning into a huge allocation.
constexpr uint64_t kMaxHeaderBytes = 100u << 20;

std::string inputLayout(int dof, bool bound) {
  return std::string(bound ? "x,y,z,b," : "x,y,z,") + "q0[" + std::to_string(dof) + "],q1[" + std::to_string(dof) + "]";
}

struct TensorRef {
  std::string dtype;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;
};

class Reader {
 public:
  explicit Reader(const std::string& path) : path_(path) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw std::invalid_argument("network file '" + path_ + "': " + what);
  }

  void read() {
    std::ifstream in(path_, std::ios::binary);
    if (!in) fail("cannot be opened for reading (missing or unreadable)");
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    if (size < 0) fail("cannot determine its size");
    in.seekg(0, std::ios::beg);
    bytes_.resize(static_cast<size_t>(size));
    if (size > 0 && !in.read(reinterpret_cast<char*>(bytes_.data()), size)) fail("read failed");

    if (bytes_.size() < 8) {
      fail("truncated: expected at least the 8-byte header length, got " + std::to_string(bytes_.size()) +
           " bytes");
    }
    uint64_t header_len = 0;
    std::memcpy(&header_len, bytes_.data(), 8);
    if (header_len > kMaxHeaderBytes) {
      fail("header length " + std::to_string(header_len) + " exceeds the 100 MB limit (not a safetensors file?)");
    }
    if (header_len > bytes_.size() - 8) {
      fail("truncated: header length " + std::to_string(header_len) + " runs past the end of the file (" +
           std::to_string(bytes_.size()) + " bytes)");
    }
    data_begin_ = 8 + header_len;
    const std::string header_text(reinterpret_cast<const char*>(bytes_.data() + 8), header_len);
    try {
      header_ = nlohmann::json::parse(header_text);
    } catch (const nlohmann::json::parse_error& e) {
      fail(std::string("corrupt JSON header: ") + e.what());
    }
    if (!header_.is_object()) fail("JSON header is not an object");
    parseMetadata();
    parseTensorTable();
  }

  const std::string& meta(const std::string& key) const {
    auto it = metadata_.find(key);
    if (it == metadata_.end()) fail("__metadata__ lacks the key '" + key + "'");
    return it->second;
  }

  int metaInt(const std::string& key, int lo, int hi) const {
    const std::string& text = meta(key);
    size_t used = 0;
    long value = 0;
    try {
      value = std::stol(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != text.size() || value < lo || value > hi) {
      fail("__metadata__ '" + key + "': expected an integer in [" + std::to_string(lo) + ", " +
           std::to_string(hi) + "], got '" + text + "'");
    }
    return static_cast<int>(value);
  }

  float metaFloat(const std::string& key) const {
    const std::string& text = meta(key);
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != text.size() || !std::isfinite(value)) {
      fail("__metadata__ '" + key + "': expected a finite number, got '" + text + "'");
    }
    return static_cast<float>(value);
  }

  /// Reads tensor `name`, which must have exactly `rows` x `cols` elements in the given shape;
  /// vectors are 1-D tensors (cols == 0 means "1-D of length rows").
  Eigen::MatrixXf tensor(const std::string& name, int64_t rows, int64_t cols) {
    auto it = tensors_.find(name);
    if (it == tensors_.end()) fail("missing tensor '" + name + "'");
    const TensorRef& t = it->second;
    consumed_.insert(name);
    const std::vector<int64_t> expected = cols == 0 ? std::vector<int64_t>{rows} : std::vector<int64_t>{rows, cols};
    if (t.shape != expected) {
      fail("tensor '" + name + "': expected shape " + shapeText(expected) + ", got " + shapeText(t.shape));
    }
    const int64_t count = rows * std::max<int64_t>(cols, 1);
    const size_t element = t.dtype == "F32" ? 4 : 2;
    if (t.end - t.begin != static_cast<uint64_t>(count) * element) {
      fail("tensor '" + name + "': data_offsets span " + std::to_string(t.end - t.begin) + " bytes, expected " +
           std::to_string(count * element) + " for shape " + shapeText(t.shape) + " " + t.dtype);
    }
    const uint8_t* src = bytes_.data() + data_begin_ + t.begin;
    // Row-major in the file (PyTorch's layout), column-major in Eigen: fill element by element.
    const int64_t c = std::max<int64_t>(cols, 1);
    Eigen::MatrixXf m(rows, c);
    for (int64_t r = 0; r < rows; ++r) {
      for (int64_t j = 0; j < c; ++j) {
        const int64_t index = r * c + j;
        if (t.dtype == "F32") {
          float v;
          std::memcpy(&v, src + 4 * index, 4);
          m(r, j) = v;
        } else {
          uint16_t bits;
          std::memcpy(&bits, src + 2 * index, 2);
          m(r, j) = static_cast<float>(Eigen::numext::bit_cast<Eigen::half>(bits));
        }
      }
    }
    if (t.dtype == "F16") any_f16_ = true;
    return m;
  }

  void requireAllConsumed() const {
    for (const auto& [name, t] : tensors_) {
      if (!consumed_.count(name)) {
        fail("unexpected tensor '" + name + "' (does the architecture in __metadata__ match the tensors?)");
      }
    }
  }

  bool anyF16() const { return any_f16_; }

 private:
  static std::string shapeText(const std::vector<int64_t>& shape) {
    std::ostringstream os;
    os << "[";
    for (size_t i = 0; i < shape.size(); ++i) os << (i ? ", " : "") << shape[i];
    os << "]";
    return os.str();
  }

  void parseMetadata() {
    auto it = header_.find("__metadata__");
    if (it == header_.end()) fail("header has no __metadata__ (not a swept-net file)");
    if (!it->is_object()) fail("__metadata__ is not an object");
    for (const auto& [key, value] : it->items()) {
      if (!value.is_string()) fail("__metadata__ '" + key + "' is not a string (safetensors stores strings)");
      metadata_[key] = value.get<std::string>();
    }
  }

  void parseTensorTable() {
    const uint64_t data_size = bytes_.size() - data_begin_;
    for (const auto& [name, entry] : header_.items()) {
      if (name == "__metadata__") continue;
      if (!entry.is_object()) fail("tensor '" + name + "': header entry is not an object");
      TensorRef t;
      try {
        t.dtype = entry.at("dtype").get<std::string>();
        t.shape = entry.at("shape").get<std::vector<int64_t>>();
        const auto offsets = entry.at("data_offsets").get<std::vector<uint64_t>>();
        if (offsets.size() != 2) fail("tensor '" + name + "': data_offsets must hold [begin, end]");
        t.begin = offsets[0];
        t.end = offsets[1];
      } catch (const nlohmann::json::exception& e) {
        fail("tensor '" + name + "': malformed header entry (" + e.what() + ")");
      }
      if (t.dtype != "F32" && t.dtype != "F16") {
        fail("tensor '" + name + "': dtype " + t.dtype + " is not supported (expected F32 or F16)");
      }
      for (int64_t d : t.shape) {
        if (d < 0) fail("tensor '" + name + "': negative dimension in shape");
      }
      if (t.begin > t.end || t.end > data_size) {
        fail("tensor '" + name + "': data_offsets [" + std::to_string(t.begin) + ", " + std::to_string(t.end) +
             "] out of range (the data section holds " + std::to_string(data_size) + " bytes; truncated?)");
      }
      tensors_.emplace(name, t);
    }
    // The safetensors format lays tensors end to end; two that share bytes are a damaged or
    // hand-edited file (one tensor's weights read as another's), refused like any other.
    std::vector<std::tuple<uint64_t, uint64_t, std::string>> spans;
    for (const auto& [name, t] : tensors_) {
      if (t.end > t.begin) spans.emplace_back(t.begin, t.end, name);
    }
    std::sort(spans.begin(), spans.end());
    for (size_t i = 1; i < spans.size(); ++i) {
      const auto& [a_begin, a_end, a_name] = spans[i - 1];
      const auto& [b_begin, b_end, b_name] = spans[i];
      if (b_begin < a_end) {
        fail("tensors '" + a_name + "' and '" + b_name + "': data_offsets [" + std::to_string(a_begin) + ", " +
             std::to_string(a_end) + "] and [" + std::to_string(b_begin) + ", " + std::to_string(b_end) +
             "] overlap; expected disjoint tensors");
      }
    }
  }

  std::string path_;
  std::vector<uint8_t> bytes_;
  uint64_t data_begin_ = 0;
  nlohmann::json header_;
  std::map<std::string, std::string> metadata_;
  std::map<std::string, TensorRef> tensors_;
  std::set<std::string> consumed_;
  bool any_f16_ = false;
};

}  // namespace

Network Network::load(const std::string& path) {
  Reader r(path);
  r.read();
  if (r.meta("format") != kFormat) r.fail("format is '" + r.meta("format") + "', expected '" + kFormat + "'");
  const std::string& version = r.meta("format_version");
  if (version != kFormatVersion && version != kFormatVersionBound) {
    r.fail("format_version is '" + version + "', this build reads versions " + kFormatVersion + " and " +
           kFormatVersionBound);
  }
  Network net;
  net.dof = r.metaInt("dof", 1, 64);
  net.blocks = r.metaInt("blocks", 0, 1024);
  net.width = r.metaInt("width", 1, 65536);
  if (version == kFormatVersionBound) {
    // The bound input's settings: JSON with exactly the keys BoundInput::json writes.
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(r.meta("bound_input"));
    } catch (const nlohmann::json::parse_error& e) {
      r.fail(std::string("__metadata__ 'bound_input' is not JSON: ") + e.what());
    }
    BoundInput b;
    try {
      if (!j.is_object() || j.size() != 5) throw std::invalid_argument("");
      b.sphere_cell = j.at("sphere_cell").get<double>();
      b.max_step = j.at("max_step").get<double>();
      b.chunk = j.at("chunk").get<int>();
      b.clamp = j.at("clamp_m").get<double>();
      b.base = j.at("base").get<bool>();
    } catch (const std::exception&) {
      r.fail("__metadata__ 'bound_input': expected {\"sphere_cell\": m, \"max_step\": m, \"chunk\": n, \"clamp_m\": m, "
             "\"base\": true|false}, got '" + r.meta("bound_input") + "'");
    }
    net.bound_input = b;
  }
  const std::string& layout = r.meta("input_layout");
  const bool bound = net.bound_input.has_value();
  if (layout != inputLayout(net.dof, bound) && (bound || layout != "x,y,z,q0[dof],q1[dof]")) {
    r.fail("input_layout is '" + layout + "', expected '" + inputLayout(net.dof, bound) + "' (format_version " + version + ")");
  }
  net.info.robot = r.meta("robot");
  net.info.robot_hash = r.meta("robot_hash");
  net.info.motion_type = r.meta("motion_type");
  // A network is trained for one segment type (swept/motion.hpp); composites use one per segment.
  const std::vector<MotionType> segment_types = motionTypes(true);
  if (std::none_of(segment_types.begin(), segment_types.end(),
                   [&](MotionType t) { return net.info.motion_type == toString(t); })) {
    r.fail("motion_type is '" + net.info.motion_type + "', expected " + motionTypeList(true));
  }
  net.info.output_unit = r.meta("output_unit");
  net.output_scale = r.metaFloat("output_scale");
  const float unit_scale = net.info.output_unit == "mm" ? 0.001f : net.info.output_unit == "m" ? 1.0f : 0.0f;
  if (unit_scale == 0.0f) r.fail("output_unit is '" + net.info.output_unit + "', expected 'mm' or 'm'");
  if (std::abs(net.output_scale - unit_scale) > 1e-6f * unit_scale) {
    r.fail("output_scale " + r.meta("output_scale") + " contradicts output_unit '" + net.info.output_unit + "'");
  }
  net.info.training = r.meta("training");

  const int in = net.inputDim();
  const int n = net.width;
  net.input_offset = r.tensor("input_offset", in, 0);
  net.input_scale = r.tensor("input_scale", in, 0);
  net.input.weight = r.tensor("input.weight", n, in);
  net.input.bias = r.tensor("input.bias", n, 0);
  for (int b = 0; b < net.blocks; ++b) {
    const std::string prefix = "blocks." + std::to_string(b) + ".";
    net.block.push_back({r.tensor(prefix + "weight", n, n + in), r.tensor(prefix + "bias", n, 0)});
    net.block_scale.push_back(r.tensor(prefix + "scale", n, 0));
  }
  net.output.weight = r.tensor("output.weight", 1, n);
  net.output.bias = r.tensor("output.bias", 1, 0);
  r.requireAllConsumed();
  net.info.fp16_weights = r.anyF16();
  try {
    net.validate();
  } catch (const std::invalid_argument& e) {
    r.fail(e.what());
  }
  return net;
}

void Network::save(const std::string& path, bool fp16) const {
  validate();
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument("cannot write network file '" + path + "': " + what);
  };
  struct Entry {
    std::string name;
    const Eigen::MatrixXf* values;  // row-major order is written; vectors are n x 1
    bool vector;
    bool half;
  };
  std::deque<Eigen::MatrixXf> storage;  // a deque: push_back keeps earlier references valid
  auto keep = [&](const Eigen::MatrixXf& m) -> const Eigen::MatrixXf* {
    storage.push_back(m);
    return &storage.back();
  };
  // The normalization stays F32 even in a 16-bit variant: it is not a weight, it costs 60 bytes,
  // and rounding 1/range to 11 bits would shift every input by up to 0.05 %.
  std::vector<Entry> entries;
  entries.push_back({"input_offset", keep(input_offset), true, false});
  entries.push_back({"input_scale", keep(input_scale), true, false});
  entries.push_back({"input.weight", keep(input.weight), false, fp16});
  entries.push_back({"input.bias", keep(input.bias), true, fp16});
  for (int b = 0; b < blocks; ++b) {
    const std::string prefix = "blocks." + std::to_string(b) + ".";
    entries.push_back({prefix + "weight", keep(block[b].weight), false, fp16});
    entries.push_back({prefix + "bias", keep(block[b].bias), true, fp16});
    entries.push_back({prefix + "scale", keep(block_scale[b]), true, fp16});
  }
  entries.push_back({"output.weight", keep(output.weight), false, fp16});
  entries.push_back({"output.bias", keep(output.bias), true, fp16});

  nlohmann::ordered_json header;
  std::ostringstream scale_text;
  scale_text.precision(9);
  scale_text << output_scale;
  header["__metadata__"] = {
      {"format", kFormat},
      {"format_version", bound_input ? kFormatVersionBound : kFormatVersion},
      {"robot", info.robot},
      {"robot_hash", info.robot_hash},
      {"motion_type", info.motion_type},
      {"dof", std::to_string(dof)},
      {"blocks", std::to_string(blocks)},
      {"width", std::to_string(width)},
      {"input_layout", inputLayout(dof, bound_input.has_value())},
      {"output_unit", info.output_unit},
      {"output_scale", scale_text.str()},
      {"training", info.training},
  };
  if (bound_input) header["__metadata__"]["bound_input"] = bound_input->json();
  std::vector<uint8_t> data;
  for (const Entry& e : entries) {
    const Eigen::MatrixXf& m = *e.values;
    const uint64_t begin = data.size();
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      for (Eigen::Index c = 0; c < m.cols(); ++c) {
        const float v = m(r, c);
        if (e.half) {
          const Eigen::half h(v);
          if (!std::isfinite(static_cast<float>(h))) {
            fail("tensor '" + e.name + "' holds " + std::to_string(v) + ", which overflows F16");
          }
          const auto bits = Eigen::numext::bit_cast<uint16_t>(h);
          data.push_back(static_cast<uint8_t>(bits & 0xff));
          data.push_back(static_cast<uint8_t>(bits >> 8));
        } else {
          uint8_t b[4];
          std::memcpy(b, &v, 4);
          data.insert(data.end(), b, b + 4);
        }
      }
    }
    const std::vector<int64_t> shape =
        e.vector ? std::vector<int64_t>{m.rows()} : std::vector<int64_t>{m.rows(), m.cols()};
    header[e.name] = {{"dtype", e.half ? "F16" : "F32"}, {"shape", shape}, {"data_offsets", {begin, data.size()}}};
  }
  std::string header_text = header.dump();
  // Pad with spaces so the data section starts 8-byte aligned, as safetensors writers do.
  while ((8 + header_text.size()) % 8 != 0) header_text.push_back(' ');
  const uint64_t header_len = header_text.size();

  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) fail("cannot be opened for writing");
  out.write(reinterpret_cast<const char*>(&header_len), 8);
  out.write(header_text.data(), static_cast<std::streamsize>(header_text.size()));
  out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size()));
  if (!out) fail("write failed");
}

}  // namespace swept
