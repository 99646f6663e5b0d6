#include "shelly/collision/allowed_collision_matrix.h"

#include <gtest/gtest.h>


#include <algorithm>
#include <cstdlib>
#include <iterator>
#include <filesystem>
#include <fstream>

#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly_paths.h"
#include "hostile_text.h"
#include "not_regular_files.h"

namespace shelly::collision {
namespace {

std::string Write(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

std::string LoadError(const std::string& text, const ik::RobotModel* model = nullptr) {
  try {
    AllowedCollisionMatrix::Load(Write("bad.acm", text), model);
  } catch (const CollisionError& e) {
    return e.what();
  }
  return "";
}

TEST(AllowedCollisionMatrixTest, PairsAreUnorderedAndCarryTheirReason) {
  AllowedCollisionMatrix acm;
  acm.Allow("b", "a", AllowedReason::kAdjacent);
  EXPECT_TRUE(acm.IsAllowed("a", "b"));
  EXPECT_TRUE(acm.IsAllowed("b", "a"));
  EXPECT_FALSE(acm.IsAllowed("a", "c"));
  EXPECT_EQ(acm.Reason("a", "b"), AllowedReason::kAdjacent);
  acm.Allow("a", "b", AllowedReason::kUser);
  EXPECT_EQ(acm.entries().size(), 1u);
  EXPECT_EQ(acm.Reason("b", "a"), AllowedReason::kUser);
}

TEST(AllowedCollisionMatrixTest, SaveLoadRoundTrip) {
  AllowedCollisionMatrix acm;
  acm.Allow("x", "y", AllowedReason::kNever);
  acm.Allow("a", "z", AllowedReason::kAlways);
  const std::string path = ::testing::TempDir() + "/round.acm";
  acm.Save(path, {"a header"});
  const AllowedCollisionMatrix back = AllowedCollisionMatrix::Load(path);
  ASSERT_EQ(back.entries().size(), 2u);
  EXPECT_EQ(back.Reason("y", "x"), AllowedReason::kNever);
  EXPECT_EQ(back.Reason("z", "a"), AllowedReason::kAlways);
}

TEST(AllowedCollisionMatrixTest, NotesAndGeneratorSettingsRoundTrip) {
  AllowedCollisionMatrix acm;
  acm.Allow("x", "y", AllowedReason::kUser, " checked by hand  ");
  acm.Allow("a", "b", AllowedReason::kNever);
  acm.set_settings(AcmSettings{1234, 99, 0.015});
  const std::string path = ::testing::TempDir() + "/notes.acm";
  acm.Save(path, {"header"});
  const AllowedCollisionMatrix back = AllowedCollisionMatrix::Load(path);
  ASSERT_EQ(back.entries().size(), 2u);
  EXPECT_EQ(back.entries()[1].note, "checked by hand");
  EXPECT_EQ(back.entries()[0].note, "");
  ASSERT_TRUE(back.settings().has_value());
  EXPECT_EQ(back.settings()->samples, 1234);
  EXPECT_EQ(back.settings()->seed, 99u);
  EXPECT_EQ(back.settings()->never_margin_m, 0.015);  // exactly: shortest round-trip text
  EXPECT_EQ(back.ToText({"header"}), acm.ToText({"header"}));
  EXPECT_NE(acm.ToText().find("# generator: samples 1234 seed 99 margin 0.015\n"),
            std::string::npos);
  EXPECT_FALSE(AllowedCollisionMatrix().settings().has_value());
  EXPECT_THROW(acm.Allow("p", "q", AllowedReason::kUser, "two\nlines"), CollisionError);
}

TEST(AllowedCollisionMatrixTest, MalformedLinesNameFileLineAndField) {
  EXPECT_NE(LoadError("# ok\na b\n").find("bad.acm:2:"), std::string::npos);
  EXPECT_NE(LoadError("a b sometimes\n").find("field 'reason'"), std::string::npos);
  EXPECT_NE(LoadError("a a never\n").find("bad.acm:1:"), std::string::npos);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  EXPECT_NE(
      LoadError("base_link nolink never\n", &model).find("field 'link_b': unknown link 'nolink'"),
      std::string::npos);
  EXPECT_THROW(AllowedCollisionMatrix::Load("/nonexistent.acm"), CollisionError);
  EXPECT_NE(LoadError("a b never\n# generator: samples 10 seed 1\n").find("bad.acm:2:"),
            std::string::npos);
  EXPECT_NE(LoadError("# generator: samples ten seed 1 margin 0.02\n").find("field 'samples'"),
            std::string::npos);
  EXPECT_NE(LoadError("# generator: samples 0 seed 1 margin 0.02\n").find("field 'samples'"),
            std::string::npos);
  EXPECT_NE(LoadError("# generator: samples 5 seed -1 margin 0.02\n").find("field 'seed'"),
            std::string::npos);
  EXPECT_NE(LoadError("# generator: samples 5 seed 1 margin -0.1\n").find("field 'margin'"),
            std::string::npos);
  EXPECT_NE(LoadError("# generator: samples 5 seed 1 margin 0.02\n"
                      "# generator: samples 5 seed 1 margin 0.02\n")
                .find("bad.acm:2: a second generator line"),
            std::string::npos);
}

// A directory used to load as an empty ACM (every pair checked), /dev/zero and a FIFO read
// forever: each is an error naming the path.
TEST(AllowedCollisionMatrixTest, NotARegularFileIsAnErrorNamingIt) {
  for (const std::string& path : test::NotRegularFiles("acm")) {
    try {
      AllowedCollisionMatrix::Load(path);
      ADD_FAILURE() << path << " loaded";
    } catch (const CollisionError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + path + "' is not a regular file"),
                std::string::npos)
          << e.what();
    }
  }
  try {
    AllowedCollisionMatrix::Load("/nonexistent.acm");
    ADD_FAILURE();
  } catch (const CollisionError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open ACM file '/nonexistent.acm'"),
              std::string::npos);
  }
}

// A truncated matrix (a copy cut anywhere: mid-line, mid-name, without its last newline) is
// conservative or refused: every byte prefix of the shipped ACM either loads allowing only pairs
// the whole file allows, each with the same reason (so a cut file checks more pairs, never
// fewer), or is a CollisionError naming the file and a line of the prefix; never another
// exception.
TEST(AllowedCollisionMatrixTest, EveryBytePrefixOfTheShippedMatrixAllowsOnlyItsPairsOrNamesALine) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const AllowedCollisionMatrix full = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  std::ifstream in(test::ShippedAcmPath());
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(text.size(), 1000u);
  int loaded = 0, refused = 0;
  for (size_t n = 0; n <= text.size(); ++n) {
    const std::string prefix = text.substr(0, n);
    const std::string path = Write("prefix.acm", prefix);
    const int lines = test::LineCount(prefix);
    try {
      const AllowedCollisionMatrix acm = AllowedCollisionMatrix::Load(path, &model);
      ++loaded;
      ASSERT_LE(acm.entries().size(), full.entries().size()) << n;
      for (const AcmEntry& e : acm.entries()) {
        ASSERT_EQ(full.Reason(e.link_a, e.link_b), e.reason)
            << "prefix " << n << " allows " << e.link_a << " / " << e.link_b;
      }
    } catch (const CollisionError& e) {
      ++refused;
      const std::string m = e.what();
      const int line = test::LineAfterPath(m, path);
      EXPECT_GE(line, 1) << "prefix " << n << ": " << m;
      EXPECT_LE(line, lines) << "prefix " << n << ": " << m;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "prefix " << n << ": not a CollisionError: " << e.what();
    }
  }
  std::printf("%zu prefixes of the shipped ACM: %d loaded, %d refused\n", text.size() + 1, loaded,
              refused);
  EXPECT_GT(loaded, 100);
  EXPECT_GT(refused, 100);
}

TEST(AllowedCollisionMatrixTest, ShippedMatrixNamesRealLinksAndEveryAdjacentPair) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const AllowedCollisionMatrix acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  const RobotGeometry geometry = RobotGeometry::Load(model);
  for (const auto& b : geometry.bodies()) {
    const int parent = geometry.GeometricParentLink(model, b.link);
    if (parent < 0) continue;
    EXPECT_EQ(acm.Reason(model.link(b.link).name, model.link(parent).name),
              AllowedReason::kAdjacent)
        << b.name;
  }
  // Generated with stored settings, and the four hand-checked pairs (each finger with each
  // tag plate) with their reasons.
  ASSERT_TRUE(acm.settings().has_value());
  EXPECT_EQ(acm.settings()->samples, 100000);
  EXPECT_EQ(acm.settings()->seed, 1u);
  EXPECT_EQ(acm.settings()->never_margin_m, 0.02);
  int user = 0;
  for (const auto& e : acm.entries()) {
    if (e.reason != AllowedReason::kUser) continue;
    ++user;
    EXPECT_FALSE(e.note.empty()) << e.link_a << " " << e.link_b;
  }
  EXPECT_EQ(user, 4);
  EXPECT_EQ(acm.Reason("rightFinger1_link", "hand_tag_plate"), AllowedReason::kUser);
  EXPECT_EQ(acm.Reason("rightFinger2_link", "hand_tag_plate"), AllowedReason::kUser);
  EXPECT_EQ(acm.Reason("rightFinger1_link", "hand_tag2_plate"), AllowedReason::kUser);
  EXPECT_EQ(acm.Reason("rightFinger2_link", "hand_tag2_plate"), AllowedReason::kUser);
  // The hand's parts that can reach the body stay checked.
  EXPECT_FALSE(acm.IsAllowed("rightWrist2_link", "chest_screen"));
  EXPECT_FALSE(acm.IsAllowed("rightWrist2_link", "torso"));
  EXPECT_FALSE(acm.IsAllowed("rightElbow_link", "torso"));
}

TEST(AllowedCollisionMatrixTest, GenerationIsDeterministicAndConservative) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotGeometry geometry = RobotGeometry::Load(model);
  const AllowedCollisionMatrix a = GenerateAcm(model, geometry, 300, 5, 0.02);
  const AllowedCollisionMatrix b = GenerateAcm(model, geometry, 300, 5, 0.02);
  ASSERT_EQ(a.entries().size(), b.entries().size());
  for (size_t i = 0; i < a.entries().size(); ++i) {
    EXPECT_EQ(a.entries()[i].link_a, b.entries()[i].link_a);
    EXPECT_EQ(a.entries()[i].reason, b.entries()[i].reason);
  }
  // A larger margin can only allow fewer pairs as 'never'.
  const AllowedCollisionMatrix wide = GenerateAcm(model, geometry, 300, 5, 0.10);
  for (const auto& e : wide.entries()) {
    if (e.reason == AllowedReason::kNever) {
      EXPECT_EQ(a.Reason(e.link_a, e.link_b), AllowedReason::kNever);
    }
  }
}

// Regenerating (here with few samples) keeps every hand-checked pair of the previous matrix,
// with its note, even where the sampling found nothing to allow.
TEST(AllowedCollisionMatrixTest, RegenerationKeepsTheHandCheckedPairs) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotGeometry geometry = RobotGeometry::Load(model);
  const AllowedCollisionMatrix shipped =
      AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  const AcmSettings few{200, 3, 0.02};
  const AllowedCollisionMatrix sampled = GenerateAcm(model, geometry, few, nullptr);
  EXPECT_FALSE(sampled.IsAllowed("rightFinger1_link", "hand_tag_plate"));  // found to collide
  const AllowedCollisionMatrix regenerated = GenerateAcm(model, geometry, few, &shipped);
  const std::string path = ::testing::TempDir() + "/regenerated.acm";
  regenerated.Save(path, {"test"});
  const AllowedCollisionMatrix back = AllowedCollisionMatrix::Load(path, &model);
  int kept = 0;
  for (const auto& e : shipped.entries()) {
    if (e.reason != AllowedReason::kUser) continue;
    ++kept;
    ASSERT_EQ(back.Reason(e.link_a, e.link_b), AllowedReason::kUser) << e.link_a << " " << e.link_b;
    for (const auto& b : back.entries()) {
      if (b.link_a == e.link_a && b.link_b == e.link_b) {
        EXPECT_EQ(b.note, e.note);
      }
    }
  }
  EXPECT_EQ(kept, 4);  // each finger with each tag plate
  ASSERT_TRUE(back.settings().has_value());
  EXPECT_EQ(back.settings()->samples, 200);
  // A user pair naming a link the model lacks fails before sampling, naming the link.
  AllowedCollisionMatrix stale;
  stale.Allow("base_link", "old_link", AllowedReason::kUser, "gone");
  try {
    GenerateAcm(model, geometry, few, &stale);
    FAIL();
  } catch (const CollisionError& e) {
    EXPECT_NE(std::string(e.what()).find("'old_link'"), std::string::npos) << e.what();
  }
}

// A generated file regenerated from its own settings and user pairs is the same file, byte for
// byte (a reduced configuration; the shipped file's 100 000 samples take about a minute: the
// README quotes that run).
TEST(AllowedCollisionMatrixTest, RegeneratingFromAFilesSettingsReproducesTheFile) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotGeometry geometry = RobotGeometry::Load(model);
  const AllowedCollisionMatrix shipped =
      AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  const std::string first = ::testing::TempDir() + "/first.acm";
  GenerateAcm(model, geometry, AcmSettings{300, 11, 0.015}, &shipped).Save(first, {"h"});
  const AllowedCollisionMatrix loaded = AllowedCollisionMatrix::Load(first, &model);
  ASSERT_TRUE(loaded.settings().has_value());
  const std::string second = ::testing::TempDir() + "/second.acm";
  GenerateAcm(model, geometry, *loaded.settings(), &loaded).Save(second, {"h"});
  auto text = [](const std::string& path) {
    std::ifstream in(path);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(text(second), text(first));
  EXPECT_NE(text(first).find("# generator: samples 300 seed 11 margin 0.015\n"), std::string::npos);
}

}  // namespace
}  // namespace shelly::collision
