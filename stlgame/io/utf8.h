// UTF-8 well-formedness, shared by the spec parser (which names a bad character in its
// error) and the strict YAML reader (which refuses strings that would not round-trip).
#pragma once

#include <cstddef>
#include <string>

namespace stlgame::io {

// Length of the well-formed UTF-8 sequence starting at s[i], or 0 if it is malformed.
inline size_t utf8_length(const std::string& s, size_t i) {
  const auto byte = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char b0 = byte(i);
  size_t len = 0;
  unsigned min_code = 0;
  unsigned code = 0;
  if (b0 >= 0xC2 && b0 <= 0xDF) {
    len = 2, code = b0 & 0x1F, min_code = 0x80;
  } else if (b0 >= 0xE0 && b0 <= 0xEF) {
    len = 3, code = b0 & 0x0F, min_code = 0x800;
  } else if (b0 >= 0xF0 && b0 <= 0xF4) {
    len = 4, code = b0 & 0x07, min_code = 0x10000;
  } else {
    return 0;
  }
  if (i + len > s.size()) return 0;
  for (size_t k = 1; k < len; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    code = (code << 6) | (byte(i + k) & 0x3F);
  }
  if (code < min_code || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
  return len;
}

// True if every byte of s belongs to a well-formed UTF-8 sequence.
inline bool valid_utf8(const std::string& s) {
  for (size_t i = 0; i < s.size();) {
    if (static_cast<unsigned char>(s[i]) < 0x80) {
      ++i;
      continue;
    }
    const size_t len = utf8_length(s, i);
    if (len == 0) return false;
    i += len;
  }
  return true;
}

}  // namespace stlgame::io
