#include "npy.hpp"

#include <cstring>
#include <fstream>
#include <regex>
#include <stdexcept>

namespace swept::gen {

void writeNpy(const std::string& path, const std::string& descr, const std::vector<int64_t>& shape, const void* data,
              size_t bytes) {
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";
  std::string header = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Pad with spaces so that magic + version + length + header is a multiple of 64, ending in \n.
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write '" + path + "': " + std::strerror(errno));
  const unsigned char preamble[8] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  out.write(reinterpret_cast<const char*>(preamble), 8);
  const uint16_t len = static_cast<uint16_t>(header.size());
  const unsigned char len_le[2] = {static_cast<unsigned char>(len & 0xff), static_cast<unsigned char>(len >> 8)};
  out.write(reinterpret_cast<const char*>(len_le), 2);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
  out.close();
  if (!out) throw std::runtime_error("cannot write '" + path + "': " + std::strerror(errno));
}

NpyHeader readNpyHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  unsigned char pre[10];
  in.read(reinterpret_cast<char*>(pre), 10);
  if (!in || std::memcmp(pre, "\x93NUMPY", 6) != 0 || pre[6] != 1) {
    throw std::runtime_error("'" + path + "' is not a .npy version 1 file");
  }
  const size_t len = pre[8] | (pre[9] << 8);
  std::string header(len, '\0');
  in.read(header.data(), static_cast<std::streamsize>(len));
  if (!in) throw std::runtime_error("'" + path + "' has a truncated header");
  NpyHeader h;
  std::smatch m;
  if (!std::regex_search(header, m, std::regex("'descr': '([^']*)'"))) {
    throw std::runtime_error("'" + path + "' header has no descr");
  }
  h.descr = m[1];
  // The readers take the data as C order (rows contiguous), as swept-gen writes it; a Fortran-order
  // array of the same shape would be read transposed, every value in the wrong place.
  if (!std::regex_search(header, m, std::regex("'fortran_order': (True|False)"))) {
    throw std::runtime_error("'" + path + "' header has no fortran_order");
  }
  if (m[1] == "True") {
    throw std::runtime_error("'" + path + "': expected a C-order array (fortran_order False, as numpy.save writes a C-contiguous "
                             "array), got fortran_order True; save numpy.ascontiguousarray(a) instead");
  }
  if (!std::regex_search(header, m, std::regex("'shape': \\(([^)]*)\\)"))) {
    throw std::runtime_error("'" + path + "' header has no shape");
  }
  const std::string dims = m[1];
  const std::regex number("[0-9]+");
  for (auto it = std::sregex_iterator(dims.begin(), dims.end(), number); it != std::sregex_iterator(); ++it) {
    h.shape.push_back(std::stoll(it->str()));
  }
  h.data_offset = 10 + len;
  return h;
}

}  // namespace swept::gen
