// Hostile problem files made from the committed set (planning/bench/problems.txt): every byte
// prefix (cut mid-line, mid-number, without its last newline), NaN, infinities, huge and
// hexadecimal numbers in every numeric field, and binary bytes. Each parses or is a ProblemError
// whose message begins "FILE:LINE: " (or "FILE: no problem defined" when nothing is left) —
// never another exception, never a raw control byte echoed into the message.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "hostile_text.h"
#include "planning_problems.h"

namespace shelly::planning::bench {
namespace {

std::string Committed() {
  std::ifstream in(SHELLY_PLANNING_PROBLEMS, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// "" when `text` parses or fails as the format promises; else what is wrong.
std::string Broken(const std::string& text, bool* parsed = nullptr, std::string* message = nullptr) {
  static const std::regex kLine("^p\\.txt:[0-9]+: .+");
  try {
    ParseProblemSet(text, "p.txt", 7);
    if (parsed) *parsed = true;
    return "";
  } catch (const ProblemError& e) {
    const std::string m = e.what();
    if (message) *message = m;
    if (parsed) *parsed = false;
    for (const char c : m) {
      if ((static_cast<unsigned char>(c) < 0x20 && c != '\t') || c == 0x7f) return "a control byte in: " + m;
    }
    if (m == "p.txt: no problem defined" || std::regex_match(m, kLine)) return "";
    return "not 'FILE:LINE: ...': " + m;
  } catch (const std::exception& e) {
    return std::string("not a ProblemError: ") + e.what();
  }
}

TEST(PlanningProblemsPrefix, EveryBytePrefixOfTheCommittedSetParsesOrNamesFileAndLine) {
  const std::string text = Committed();
  ASSERT_GT(text.size(), 1000u);
  int parsed = 0, refused = 0;
  for (size_t n = 0; n <= text.size(); ++n) {
    bool ok = false;
    EXPECT_EQ(Broken(text.substr(0, n), &ok), "") << "cut at byte " << n;
    (ok ? parsed : refused) += 1;
  }
  std::printf("%zu prefixes: %d parse, %d refused\n", text.size() + 1, parsed, refused);
  EXPECT_GT(parsed, 0);
  EXPECT_GT(refused, 0);
}

TEST(PlanningProblemsPrefix, NonFiniteHugeOrHexNumbersInEveryFieldAreRefusedOnTheirLine) {
  const std::vector<std::string> lines = test::LinesOf(Committed());
  int cases = 0;
  for (size_t ln = 0; ln < lines.size(); ++ln) {
    std::istringstream fields(lines[ln].substr(0, lines[ln].find('#')));
    std::vector<std::string> f;
    for (std::string w; fields >> w;) f.push_back(w);
    for (size_t k = 1; k < f.size(); ++k) {
      char* end = nullptr;
      std::strtod(f[k].c_str(), &end);
      if (end == f[k].c_str() || *end != '\0') continue;
      for (const std::string v : {"nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e999", "0x10", "0x1p-3"}) {
        const std::string text = test::WithField(lines, ln, f, k, v, " ");
        bool ok = true;
        std::string message;
        ++cases;
        EXPECT_EQ(Broken(text, &ok, &message), "") << "line " << ln + 1 << " field " << k << " = " << v;
        EXPECT_FALSE(ok) << "line " << ln + 1 << " field " << k << " = " << v << " was accepted";
        EXPECT_EQ(message.rfind("p.txt:" + std::to_string(ln + 1) + ": ", 0), 0u) << message;
      }
    }
  }
  std::printf("%d substitutions refused on their line\n", cases);
  EXPECT_GT(cases, 500);
}

TEST(PlanningProblemsPrefix, ABinaryFileIsRefusedOnItsFirstControlByte) {
  std::string message;
  bool ok = true;
  const std::string elf = std::string("\x7f" "ELF\x02\x01\x01", 7) + std::string(1, '\0') + "\n";
  EXPECT_EQ(Broken(elf, &ok, &message), "");
  EXPECT_FALSE(ok);
  EXPECT_EQ(message, "p.txt:1: line: contains the control byte 0x7F at column 1 (not a text file?)");
  EXPECT_EQ(Broken(std::string("scene a\ntable 0.75 0.5 0\x00", 25) + "\n", &ok, &message), "");
  EXPECT_EQ(message, "p.txt:2: line: contains a NUL byte at column 17 (not a text file?)");
}

}  // namespace
}  // namespace shelly::planning::bench
