#pragma once
// Minimal NumPy .npy (format 1.0) writer and header reader: little-endian, C order. Hand-written
// because no Debian package provides a C++ npy writer (cnpy and xtensor-io are not packaged), and
// the format is a 10-byte preamble plus a Python-literal header.
#include <cstdint>
#include <string>
#include <vector>

namespace swept::gen {

/// Writes `count` elements of `descr` ('<f4', '<i4', '<i8') with the given shape. Throws
/// std::runtime_error naming the file when it cannot be written.
void writeNpy(const std::string& path, const std::string& descr, const std::vector<int64_t>& shape, const void* data,
              size_t bytes);

struct NpyHeader {
  std::string descr;
  std::vector<int64_t> shape;
  size_t data_offset = 0;
};
/// Reads and checks a .npy header. Throws std::runtime_error naming the file when it is not one.
NpyHeader readNpyHeader(const std::string& path);

}  // namespace swept::gen
