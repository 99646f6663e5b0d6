#include "shelly/collision/allowed_collision_matrix.h"

#include <gtest/gtest.h>

#include <fstream>

#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly_paths.h"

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

TEST(AllowedCollisionMatrixTest, MalformedLinesNameFileLineAndField) {
  EXPECT_NE(LoadError("# ok\na b\n").find("bad.acm:2:"), std::string::npos);
  EXPECT_NE(LoadError("a b sometimes\n").find("field 'reason'"), std::string::npos);
  EXPECT_NE(LoadError("a a never\n").find("bad.acm:1:"), std::string::npos);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  EXPECT_NE(
      LoadError("base_link nolink never\n", &model).find("field 'link_b': unknown link 'nolink'"),
      std::string::npos);
  EXPECT_THROW(AllowedCollisionMatrix::Load("/nonexistent.acm"), CollisionError);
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

}  // namespace
}  // namespace shelly::collision
