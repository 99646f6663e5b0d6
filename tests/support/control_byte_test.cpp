// FirstControlByte (shelly/common/control_byte.h): which bytes the text readers refuse, and
// the column and hex they report.
#include "shelly/common/control_byte.h"

#include <gtest/gtest.h>

#include <string>

namespace shelly {
namespace {

TEST(FirstControlByte, EveryByteValueClassified) {
  for (int b = 0; b < 256; ++b) {
    const std::string line = std::string("ab") + static_cast<char>(b) + "c";
    const auto found = FirstControlByte(line);
    const bool control = (b < 0x20 && b != '\t' && b != '\r') || b == 0x7f;
    ASSERT_EQ(found.has_value(), control) << "byte " << b;
    if (control) {
      EXPECT_EQ(found->byte, b);
      EXPECT_EQ(found->column, 3u);
    }
  }
}

TEST(FirstControlByte, FirstOfSeveralAndHex) {
  EXPECT_FALSE(FirstControlByte("").has_value());
  EXPECT_FALSE(FirstControlByte("plain\ttext\r").has_value());
  EXPECT_FALSE(FirstControlByte("caf\xc3\xa9").has_value());  // UTF-8 is text
  const auto c = FirstControlByte(std::string("x\x1b\0y", 4));
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->column, 2u);
  EXPECT_EQ(c->Hex(), "0x1B");
  const auto nul = FirstControlByte(std::string("\0", 1));
  ASSERT_TRUE(nul.has_value());
  EXPECT_EQ(nul->column, 1u);
  EXPECT_EQ(nul->Hex(), "0x00");
  EXPECT_EQ(FirstControlByte("a\x7f")->Hex(), "0x7F");
}

}  // namespace
}  // namespace shelly
