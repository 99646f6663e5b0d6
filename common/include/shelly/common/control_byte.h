// The first control byte of a text line: how the project's line-oriented readers (planning
// problem sets, trajectory CSV, task files) refuse a binary file before any of it is echoed.
#pragma once

#include <cstddef>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

namespace shelly {

/// A control byte found in a line: the byte and its 1-based column (byte offset + 1).
struct ControlByte {
  unsigned char byte = 0;
  std::size_t column = 0;

  /// "0x1B": the byte in two upper-case hex digits (never the byte itself).
  std::string Hex() const {
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned>(byte));
    return hex;
  }
};

/// The first byte of `line` below 0x20 other than TAB and CR, or DEL (0x7F); nullopt when it
/// has none. Bytes 0x80 and above (UTF-8) are not control bytes here.
inline std::optional<ControlByte> FirstControlByte(std::string_view line) {
  for (std::size_t i = 0; i < line.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(line[i]);
    if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7f) return ControlByte{c, i + 1};
  }
  return std::nullopt;
}

}  // namespace shelly
