// Point-cloud readers are hand-written: PCL (the one Debian library that reads PLY and PCD point
// clouds) is far heavier than the three formats need, and assimp reads meshes, not bare vertex sets.
#include "swept_client/file_io.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace swept::service {
namespace {

std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

[[noreturn]] void fail(const std::string& path, size_t line, const std::string& what) {
  throw std::invalid_argument(path + (line ? ":" + std::to_string(line) : "") + ": " + what);
}

std::ifstream openFile(const std::string& path, bool binary = false) {
  std::ifstream in(path, binary ? std::ios::binary : std::ios::in);
  if (!in) fail(path, 0, "cannot read the file");
  return in;
}

// A decimal number, whole token (std::stod alone would also take hexadecimal floats such as
// 0x1p-1, which no robot file means). "nan" and "inf" read as numbers: the service refuses
// them with the motion and joint named.
bool parseDecimal(const std::string& token, double* value) {
  if (token.empty() || token.find_first_of("xX") != std::string::npos) return false;
  size_t used = 0;
  try {
    *value = std::stod(token, &used);
  } catch (const std::exception&) {
    return false;
  }
  return used == token.size();
}

bool readsAsNumber(const std::string& token) {
  double v;
  return parseDecimal(token, &v);
}

double parseNumber(const std::string& token, const std::string& path, size_t line, const std::string& what) {
  double v = 0;
  if (!parseDecimal(token, &v)) fail(path, line, what + ": expected a number, got '" + token + "'");
  return v;
}

std::vector<float> readXyz(const std::string& path) {
  std::ifstream in = openFile(path);
  std::vector<float> points;
  std::string text;
  size_t line = 0;
  while (std::getline(in, text)) {
    ++line;
    const auto hash = text.find('#');
    if (hash != std::string::npos) text.resize(hash);
    std::istringstream ss(text);
    std::string x, y, z;
    if (!(ss >> x)) continue;  // blank line
    if (!(ss >> y >> z)) fail(path, line, "expected x y z, got '" + text + "'");
    for (const auto* t : {&x, &y, &z}) points.push_back(static_cast<float>(parseNumber(*t, path, line, "coordinate")));
  }
  return points;
}

std::vector<float> readPcd(const std::string& path) {
  std::ifstream in = openFile(path);
  std::string text;
  size_t line = 0;
  std::vector<std::string> fields;
  std::vector<int> counts;
  size_t points_declared = 0;
  bool have_points = false;
  while (std::getline(in, text)) {
    ++line;
    if (text.empty() || text[0] == '#') continue;
    std::istringstream ss(text);
    std::string key;
    ss >> key;
    if (key == "FIELDS") {
      std::string f;
      while (ss >> f) fields.push_back(f);
    } else if (key == "COUNT") {
      int c;
      while (ss >> c) counts.push_back(c);
    } else if (key == "POINTS") {
      ss >> points_declared;
      have_points = true;
    } else if (key == "DATA") {
      std::string kind;
      ss >> kind;
      if (kind != "ascii") fail(path, line, "expected DATA ascii, got DATA " + kind + " (convert with pcl_convert_pcd_ascii_binary)");
      break;
    }
  }
  if (counts.empty()) counts.assign(fields.size(), 1);
  if (counts.size() != fields.size()) fail(path, line, "COUNT and FIELDS list different numbers of fields");
  int ix = -1, iy = -1, iz = -1, columns = 0;
  for (size_t f = 0; f < fields.size(); ++f) {
    if (fields[f] == "x") ix = columns;
    if (fields[f] == "y") iy = columns;
    if (fields[f] == "z") iz = columns;
    columns += counts[f];
  }
  if (ix < 0 || iy < 0 || iz < 0) fail(path, line, "expected FIELDS with x, y and z before DATA");
  std::vector<float> points;
  while (std::getline(in, text)) {
    ++line;
    std::istringstream ss(text);
    std::vector<std::string> tokens;
    std::string t;
    while (ss >> t) tokens.push_back(t);
    if (tokens.empty()) continue;
    if (static_cast<int>(tokens.size()) != columns) {
      fail(path, line, "expected " + std::to_string(columns) + " values, got " + std::to_string(tokens.size()));
    }
    for (int c : {ix, iy, iz}) points.push_back(static_cast<float>(parseNumber(tokens[c], path, line, "coordinate")));
  }
  if (have_points && points.size() / 3 != points_declared) {
    fail(path, 0, "header declares POINTS " + std::to_string(points_declared) + ", the data holds " +
                      std::to_string(points.size() / 3));
  }
  return points;
}

struct PlyProperty {
  std::string name, type;
  bool list = false;
  std::string count_type;
};
struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> properties;
};

size_t plySize(const std::string& type, const std::string& path) {
  if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") return 1;
  if (type == "short" || type == "ushort" || type == "int16" || type == "uint16") return 2;
  if (type == "int" || type == "uint" || type == "float" || type == "int32" || type == "uint32" || type == "float32") return 4;
  if (type == "double" || type == "float64") return 8;
  fail(path, 0, "PLY property type '" + type + "' unknown");
}

double plyBinaryValue(const char* p, const std::string& type) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  if (type == "char" || type == "int8") return get(int8_t{});
  if (type == "uchar" || type == "uint8") return get(uint8_t{});
  if (type == "short" || type == "int16") return get(int16_t{});
  if (type == "ushort" || type == "uint16") return get(uint16_t{});
  if (type == "int" || type == "int32") return get(int32_t{});
  if (type == "uint" || type == "uint32") return get(uint32_t{});
  if (type == "float" || type == "float32") return get(float{});
  return get(double{});
}

std::vector<float> readPly(const std::string& path) {
  std::ifstream in = openFile(path, true);
  std::string text;
  std::getline(in, text);
  if (text.rfind("ply", 0) != 0) fail(path, 1, "expected 'ply' as the first line");
  std::string format;
  std::vector<PlyElement> elements;
  size_t line = 1;
  while (std::getline(in, text)) {
    ++line;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    std::istringstream ss(text);
    std::string key;
    ss >> key;
    if (key == "format") {
      ss >> format;
    } else if (key == "element") {
      PlyElement e;
      ss >> e.name >> e.count;
      elements.push_back(e);
    } else if (key == "property") {
      if (elements.empty()) fail(path, line, "property before any element");
      PlyProperty p;
      std::string t;
      ss >> t;
      if (t == "list") {
        p.list = true;
        ss >> p.count_type >> p.type >> p.name;
      } else {
        p.type = t;
        ss >> p.name;
      }
      elements.back().properties.push_back(p);
    } else if (key == "end_header") {
      break;
    }
  }
  if (format != "ascii" && format != "binary_little_endian") {
    fail(path, 0, "expected PLY format ascii or binary_little_endian, got '" + format + "'");
  }
  std::vector<float> points;
  for (const PlyElement& e : elements) {
    const bool vertex = e.name == "vertex";
    int ix = -1, iy = -1, iz = -1;
    for (size_t k = 0; k < e.properties.size(); ++k) {
      if (e.properties[k].name == "x") ix = static_cast<int>(k);
      if (e.properties[k].name == "y") iy = static_cast<int>(k);
      if (e.properties[k].name == "z") iz = static_cast<int>(k);
    }
    if (vertex && (ix < 0 || iy < 0 || iz < 0)) fail(path, 0, "PLY vertex element without x, y and z properties");
    std::vector<double> values(e.properties.size());
    for (size_t i = 0; i < e.count; ++i) {
      if (format == "ascii") {
        if (!std::getline(in, text)) fail(path, 0, "PLY " + e.name + " " + std::to_string(i) + ": unexpected end of file");
        ++line;
        std::istringstream ss(text);
        for (size_t k = 0; k < e.properties.size(); ++k) {
          std::string t;
          if (!(ss >> t)) fail(path, line, "PLY " + e.name + ": expected more values");
          if (e.properties[k].list) {
            const auto n = static_cast<size_t>(parseNumber(t, path, line, "list count"));
            for (size_t j = 0; j < n; ++j) ss >> t;
          } else {
            values[k] = parseNumber(t, path, line, e.properties[k].name);
          }
        }
      } else {
        char buf[8];
        for (size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (p.list) {
            const size_t cs = plySize(p.count_type, path);
            if (!in.read(buf, cs)) fail(path, 0, "PLY " + e.name + ": unexpected end of file");
            const auto n = static_cast<size_t>(plyBinaryValue(buf, p.count_type));
            in.seekg(static_cast<std::streamoff>(n * plySize(p.type, path)), std::ios::cur);
          } else {
            const size_t s = plySize(p.type, path);
            if (!in.read(buf, s)) fail(path, 0, "PLY " + e.name + " " + std::to_string(i) + ": unexpected end of file");
            values[k] = plyBinaryValue(buf, p.type);
          }
        }
      }
      if (vertex) {
        for (int c : {ix, iy, iz}) points.push_back(static_cast<float>(values[c]));
      }
    }
  }
  return points;
}

std::vector<double> numbers(const nlohmann::json& j, const std::string& path, const std::string& what) {
  if (!j.is_array()) fail(path, 0, what + ": expected an array of numbers, got " + j.dump());
  std::vector<double> v;
  for (const auto& x : j) {
    if (!x.is_number()) fail(path, 0, what + ": expected numbers, got " + x.dump());
    v.push_back(x.get<double>());
  }
  return v;
}

// A key the format does not know is refused: a misspelt "orientaton" would otherwise leave a box
// axis-aligned, and the exact checker would check another box than the cell holds.
void onlyKeys(const nlohmann::json& object, std::initializer_list<const char*> known, const std::string& path,
              const std::string& what) {
  for (const auto& [key, value] : object.items()) {
    if (std::none_of(known.begin(), known.end(), [&](const char* k) { return key == k; })) {
      std::string list;
      for (const char* k : known) list += (list.empty() ? "\"" : ", \"") + std::string(k) + "\"";
      fail(path, 0, what + ": unknown key \"" + key + "\", expected " + list);
    }
  }
}

MotionType motionType(const std::string& text, const std::string& path, size_t line, bool allow_composite) {
  for (const MotionType type : motionTypes(!allow_composite)) {
    if (text == toString(type)) return type;
  }
  fail(path, line, "motion type: expected " + motionTypeList(!allow_composite) + ", got '" + text + "'");
}

nlohmann::json readJson(const std::string& path) {
  std::ifstream in = openFile(path);
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    fail(path, 0, std::string("expected JSON: ") + e.what());
  }
}

}  // namespace

std::vector<float> readPointCloud(const std::string& path) {
  const std::string ext = lowerExtension(path);
  if (ext == ".ply") return readPly(path);
  if (ext == ".pcd") return readPcd(path);
  if (ext == ".xyz" || ext == ".txt") return readXyz(path);
  fail(path, 0, "point cloud: expected a .ply, .pcd or .xyz file, got '" + ext + "'");
}

std::vector<MotionSpec> readMotions(const std::string& path) {
  const std::string ext = lowerExtension(path);
  std::vector<MotionSpec> motions;
  if (ext == ".csv") {
    std::ifstream in = openFile(path);
    std::string text;
    size_t line = 0;
    bool seen_line = false;
    while (std::getline(in, text)) {
      ++line;
      if (!text.empty() && text.back() == '\r') text.pop_back();
      // A byte-order mark (spreadsheets write one) before the first line is not text of it.
      if (line == 1 && text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);
      if (text.empty() || text[0] == '#') continue;
      std::vector<std::string> fields;
      std::stringstream ss(text);
      std::string f;
      while (std::getline(ss, f, ',')) {
        // Spaces and tabs around a field are not part of it (a "0 " would not read as a number).
        const size_t first = f.find_first_not_of(" \t"), last = f.find_last_not_of(" \t");
        fields.push_back(first == std::string::npos ? std::string() : f.substr(first, last - first + 1));
      }
      // One header line is allowed: the first line that is not a comment, and only when it names
      // at least three columns, none of them empty or a number ("Linear,,,," or "Linear,0,..." is
      // a mistyped motion). Anything else that does not start with a motion type is an error:
      // skipping it would renumber every motion after it, and a reply's "motion 0" would name
      // another motion than the file's first.
      const bool first_line = !seen_line;
      seen_line = true;
      if (first_line && fields[0] != "linear" && fields[0] != "spline" && fields.size() >= 3 &&
          std::none_of(fields.begin(), fields.end(), [](const std::string& field) { return field.empty() || readsAsNumber(field); })) {
        continue;
      }
      const MotionType type = motionType(fields[0], path, line, false);
      if (fields.size() < 3 || (fields.size() - 1) % 2 != 0) {
        fail(path, line, "expected type,q0[n],q1[n] (an even number of joint values), got " + std::to_string(fields.size() - 1));
      }
      const size_t n = (fields.size() - 1) / 2;
      SegmentSpec seg;
      seg.type = type;
      for (size_t i = 0; i < n; ++i) seg.q0.push_back(parseNumber(fields[1 + i], path, line, "q0"));
      for (size_t i = 0; i < n; ++i) seg.q1.push_back(parseNumber(fields[1 + n + i], path, line, "q1"));
      motions.push_back({type, {seg}});
    }
    return motions;
  }
  if (ext != ".json") fail(path, 0, "motions: expected a .csv or .json file, got '" + ext + "'");
  const nlohmann::json j = readJson(path);
  if (!j.is_array()) fail(path, 0, "expected an array of motions");
  for (size_t i = 0; i < j.size(); ++i) {
    const auto& m = j[i];
    const std::string what = "motion " + std::to_string(i);
    if (!m.is_object() || !m.contains("type") || !m["type"].is_string()) fail(path, 0, what + ": expected an object with \"type\"");
    MotionSpec spec;
    spec.type = motionType(m["type"].get<std::string>(), path, 0, true);
    auto segment = [&](const nlohmann::json& s, const std::string& swhat) {
      if (!s.is_object() || !s.contains("q0") || !s.contains("q1")) fail(path, 0, swhat + ": expected \"q0\" and \"q1\"");
      onlyKeys(s, {"type", "q0", "q1"}, path, swhat);
      if (s.contains("type") && !s["type"].is_string()) fail(path, 0, swhat + " type: expected a string, got " + s["type"].dump());
      SegmentSpec seg;
      seg.type = s.contains("type") ? motionType(s["type"].get<std::string>(), path, 0, false) : spec.type;
      seg.q0 = numbers(s["q0"], path, swhat + " q0");
      seg.q1 = numbers(s["q1"], path, swhat + " q1");
      return seg;
    };
    if (spec.type == MotionType::Composite) {
      if (!m.contains("segments") || !m["segments"].is_array()) fail(path, 0, what + ": expected \"segments\"");
      onlyKeys(m, {"type", "segments"}, path, what);
      for (size_t s = 0; s < m["segments"].size(); ++s) {
        spec.segments.push_back(segment(m["segments"][s], what + " segment " + std::to_string(s)));
      }
    } else {
      spec.segments.push_back(segment(m, what));
    }
    motions.push_back(std::move(spec));
  }
  return motions;
}

std::vector<SceneBoxSpec> readBoxes(const std::string& path) {
  const nlohmann::json j = readJson(path);
  if (!j.is_array()) fail(path, 0, "expected an array of boxes");
  std::vector<SceneBoxSpec> boxes;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string what = "box " + std::to_string(i);
    const auto& b = j[i];
    if (!b.is_object() || !b.contains("size")) fail(path, 0, what + ": expected an object with \"size\"");
    onlyKeys(b, {"position", "orientation", "size"}, path, what);
    SceneBoxSpec box;
    const auto size = numbers(b["size"], path, what + " size");
    if (size.size() != 3) fail(path, 0, what + " size: expected 3 numbers, got " + std::to_string(size.size()));
    std::copy(size.begin(), size.end(), box.size.begin());
    if (b.contains("position")) {
      const auto p = numbers(b["position"], path, what + " position");
      if (p.size() != 3) fail(path, 0, what + " position: expected 3 numbers, got " + std::to_string(p.size()));
      std::copy(p.begin(), p.end(), box.X_WG.position.begin());
    }
    if (b.contains("orientation")) {
      const auto q = numbers(b["orientation"], path, what + " orientation");
      if (q.size() != 4) fail(path, 0, what + " orientation: expected 4 numbers (x, y, z, w), got " + std::to_string(q.size()));
      std::copy(q.begin(), q.end(), box.X_WG.orientation.begin());
    }
    boxes.push_back(box);
  }
  return boxes;
}

}  // namespace swept::service
