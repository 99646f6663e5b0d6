// Hostile task files made from the shipped ones (executor/tasks/*.task): every byte prefix (a
// file cut anywhere: mid-line, mid-number, without its last newline) and NaN, infinities, huge and
// hexadecimal numbers in every numeric field of every statement. Each either parses (and then its
// commands are the whole file's first ones, in order) or is a TaskFileError naming the file, a
// line of the text it was given and a field, as "FILE:LINE: FIELD: problem" — never another
// exception, never a crash. (`shelly run` prints that message and exits 3: cli_test.sh, run.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "shelly/executor/task_file.h"

namespace shelly::executor {
namespace {

std::vector<std::string> ShippedTasks() {
  std::vector<std::string> paths;
  for (const auto& e : std::filesystem::directory_iterator(std::string(SHELLY_SOURCE_DIR) + "/executor/tasks"))
    if (e.path().extension() == ".task") paths.push_back(e.path().string());
  std::sort(paths.begin(), paths.end());
  return paths;
}

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int LinesOf(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n')) +
         (text.empty() || text.back() == '\n' ? 0 : 1);
}

// The outcome of parsing `text` as `file`: "" when it parsed (then *commands holds its command
// types), else what went wrong with the error itself when that is not as the format promises.
struct Outcome {
  bool parsed = false;
  std::vector<TaskCommandType> commands;
  int line = -1;
  std::string problem;  // non-empty: the promise broken
  std::string message;
};

Outcome Parse(const std::string& text, const std::string& file) {
  Outcome o;
  try {
    const TaskSpec s = ParseTaskText(text, file);
    o.parsed = true;
    for (const TaskCommand& c : s.commands) o.commands.push_back(c.type);
    if (o.commands.empty()) o.problem = "parsed with no command";
  } catch (const TaskFileError& e) {
    o.line = e.line();
    o.message = e.what();
    const std::string head = file + ":" + std::to_string(e.line()) + ": " + e.field() + ": ";
    if (e.file() != file) o.problem = "the error names file '" + e.file() + "'";
    else if (e.line() < 0 || e.line() > LinesOf(text)) o.problem = "the error's line is outside the text";
    else if (e.field().empty()) o.problem = "the error names no field";
    else if (o.message.rfind(head, 0) != 0 || o.message.size() == head.size())
      o.problem = "the message is not 'FILE:LINE: FIELD: problem'";
  } catch (const std::exception& e) {
    o.problem = std::string("not a TaskFileError: ") + e.what();
  } catch (...) {
    o.problem = "not a std::exception";
  }
  return o;
}

TEST(TaskFilePrefix, EveryBytePrefixOfEveryShippedTaskParsesOrNamesFileLineAndField) {
  const std::vector<std::string> paths = ShippedTasks();
  ASSERT_GE(paths.size(), 3u);
  for (const std::string& path : paths) {
    const std::string text = Read(path);
    const Outcome whole = Parse(text, path);
    ASSERT_TRUE(whole.parsed) << whole.message;
    int parsed = 0, refused = 0;
    for (size_t n = 0; n <= text.size(); ++n) {
      const Outcome o = Parse(text.substr(0, n), path);
      EXPECT_EQ(o.problem, "") << path << " cut at byte " << n << ": " << o.message;
      if (o.parsed) {
        ++parsed;
        ASSERT_LE(o.commands.size(), whole.commands.size()) << path << " cut at byte " << n;
        EXPECT_TRUE(std::equal(o.commands.begin(), o.commands.end(), whole.commands.begin()))
            << path << " cut at byte " << n << ": its commands are not the file's first ones";
      } else {
        ++refused;
      }
    }
    std::printf("%s: %zu prefixes, %d parse (a command line complete), %d refused\n", path.c_str(),
                text.size() + 1, parsed, refused);
    EXPECT_GT(refused, 0);
  }
}

// Calls visit(path, line index, field index, value, text) for each numeric field of each
// statement of each shipped task with that field replaced by each of `values` (the rest of the
// file as it is).
template <typename Visit>
void ForEachFieldSubstitution(const std::vector<std::string>& values, Visit visit) {
  for (const std::string& path : ShippedTasks()) {
    std::vector<std::string> lines;
    {
      std::istringstream in(Read(path));
      for (std::string l; std::getline(in, l);) lines.push_back(l);
    }
    for (size_t ln = 0; ln < lines.size(); ++ln) {
      std::istringstream fields(lines[ln].substr(0, lines[ln].find('#')));
      std::vector<std::string> f;
      for (std::string w; fields >> w;) f.push_back(w);
      for (size_t k = 0; k < f.size(); ++k) {
        char* end = nullptr;
        std::strtod(f[k].c_str(), &end);
        if (end == f[k].c_str() || *end != '\0') continue;  // not a number
        for (const std::string& v : values) {
          std::vector<std::string> g = f;
          g[k] = v;
          std::string changed, text;
          for (const std::string& w : g) changed += (changed.empty() ? "" : " ") + w;
          for (size_t i = 0; i < lines.size(); ++i) text += (i == ln ? changed : lines[i]) + "\n";
          visit(path, ln, k, v, text);
        }
      }
    }
  }
}

// Each numeric field of each statement of each shipped task replaced by a value no field takes:
// refused naming that very line.
TEST(TaskFilePrefix, NonFiniteHugeOrHexNumbersInEveryFieldAreRefusedOnTheirLine) {
  int cases = 0;
  ForEachFieldSubstitution(
      {"nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e999", "0x10", "1e-400x"},
      [&](const std::string& path, size_t ln, size_t k, const std::string& v, const std::string& text) {
        const Outcome o = Parse(text, path);
        ++cases;
        EXPECT_EQ(o.problem, "") << path << ":" << ln + 1 << " field " << k + 1 << " = " << v << ": " << o.message;
        EXPECT_FALSE(o.parsed) << path << ":" << ln + 1 << " field " << k + 1 << " = " << v << " was accepted";
        EXPECT_EQ(o.line, static_cast<int>(ln + 1)) << o.message;
      });
  std::printf("%d substitutions refused on their line\n", cases);
  EXPECT_GT(cases, 100);
}

// Each numeric field of each statement of each shipped task replaced by 0, -1, 1e6 and 1e-300
// (finite, and in some fields' ranges): it parses, or it is a TaskFileError in the promised
// form, on its own line or on the line of the statement it breaks (a table moved from under the
// mug is the mug's line). `shelly run` on the 56 variants of grasp_mug.task exits 0, 1 (a step's
// status: not_graspable, perception_failed) or 3 with that message; none crashes or hangs
// (session 12, by hand).
TEST(TaskFilePrefix, ZeroNegativeHugeOrTinyNumbersInEveryFieldParseOrNameFileLineAndField) {
  int parsed = 0, refused = 0;
  ForEachFieldSubstitution(
      {"0", "-1", "1e6", "1e-300"},
      [&](const std::string& path, size_t ln, size_t k, const std::string& v, const std::string& text) {
        const Outcome o = Parse(text, path);
        EXPECT_EQ(o.problem, "") << path << ":" << ln + 1 << " field " << k + 1 << " = " << v << ": " << o.message;
        (o.parsed ? parsed : refused) += 1;
      });
  std::printf("%d substitutions parse, %d are refused naming file, line and field\n", parsed, refused);
  EXPECT_GT(parsed, 0);
  EXPECT_GT(refused, 0);
}

}  // namespace
}  // namespace shelly::executor
