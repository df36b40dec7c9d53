// Texture file pre-check (see image_check.hpp). PNG chunk layout: ISO/IEC 15948 sec. 5.
#include "common/image_check.hpp"

#include <cstdint>
#include <filesystem>
#include <fstream>

#include "lodgraph/error.hpp"

namespace lodgraph::io {

void checkImageFile(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("texture file not found", path);
  if (!fs::is_regular_file(path, ec)) throw InputError("texture path is not a regular file", path);
  const uint64_t size = fs::file_size(path, ec);
  if (ec || size == 0) throw InputError("texture file is empty", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open texture file", path);
  unsigned char sig[8] = {0};
  in.read(reinterpret_cast<char*>(sig), 8);
  static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (in.gcount() < 8 || !std::equal(sig, sig + 8, kPng)) return;  // not a PNG: left to OIIO
  uint64_t pos = 8;
  bool ihdr = false, idat = false, iend = false;
  while (!iend) {
    unsigned char h[8];
    in.read(reinterpret_cast<char*>(h), 8);
    if (in.gcount() < 8) throw InputError("truncated PNG (chunk header at byte " + std::to_string(pos) + " missing)", path);
    const uint32_t len = uint32_t(h[0]) << 24 | uint32_t(h[1]) << 16 | uint32_t(h[2]) << 8 | uint32_t(h[3]);
    const std::string type(reinterpret_cast<char*>(h + 4), 4);
    if (len > 0x7fffffffu) throw InputError("corrupt PNG (chunk '" + type + "' length " + std::to_string(len) + ")", path);
    if (pos + 12 + len > size)
      throw InputError("truncated PNG (chunk '" + type + "' at byte " + std::to_string(pos) + " needs " + std::to_string(len) +
                           " bytes, the file has " + std::to_string(size) + ")",
                       path);
    if (!ihdr) {
      if (type != "IHDR" || len != 13) throw InputError("corrupt PNG (first chunk is not IHDR)", path);
      unsigned char d[8];
      in.read(reinterpret_cast<char*>(d), 8);
      const uint32_t w = uint32_t(d[0]) << 24 | uint32_t(d[1]) << 16 | uint32_t(d[2]) << 8 | uint32_t(d[3]);
      const uint32_t hgt = uint32_t(d[4]) << 24 | uint32_t(d[5]) << 16 | uint32_t(d[6]) << 8 | uint32_t(d[7]);
      if (w == 0 || hgt == 0) throw InputError("PNG of " + std::to_string(w) + " x " + std::to_string(hgt) + " pixels", path);
      ihdr = true;
      in.seekg(std::streamoff(pos + 8 + len + 4));
    } else {
      idat |= type == "IDAT";
      iend = type == "IEND";
      in.seekg(std::streamoff(pos + 8 + len + 4));
    }
    pos += 12 + uint64_t(len);
  }
  if (!idat) throw InputError("PNG without image data (no IDAT chunk)", path);
}

}  // namespace lodgraph::io
