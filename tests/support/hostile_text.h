// Test helpers for hostile-input tests of line-oriented files (every byte prefix, every field
// replaced by a bad value): a text's lines, one field of one line replaced, and the line number
// an error message gives after the file's path ("PATH:LINE:...").
#pragma once

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace shelly::test {

/// The lines of `text` (without their '\n').
inline std::vector<std::string> LinesOf(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

/// `lines` joined with '\n' after each, with line `line` (0-based) replaced by `fields` joined
/// with `separator`, field `field` (0-based) of them replaced by `value`.
inline std::string WithField(const std::vector<std::string>& lines, size_t line,
                             const std::vector<std::string>& fields, size_t field,
                             const std::string& value, const std::string& separator) {
  std::string text;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (i != line) {
      text += lines[i] + "\n";
      continue;
    }
    for (size_t j = 0; j < fields.size(); ++j) text += (j ? separator : "") + (j == field ? value : fields[j]);
    text += "\n";
  }
  return text;
}

/// Lines a prefix of a file shows (a last line without '\n' counts).
inline int LineCount(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n')) + 1;
}

/// The LINE of a message "PATH:LINE:...", or -1 if it does not start with "PATH:".
inline int LineAfterPath(const std::string& message, const std::string& path) {
  if (message.rfind(path + ":", 0) != 0) return -1;
  return std::atoi(message.c_str() + path.size() + 1);
}

}  // namespace shelly::test
