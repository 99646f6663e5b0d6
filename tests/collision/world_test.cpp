#include "shelly/collision/world.h"

#include <gtest/gtest.h>

#include <cmath>

namespace shelly::collision {
namespace {

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const CollisionError& e) {
    return e.what();
  }
  return "";
}

TEST(WorldTest, PosesMoveWithoutRebuildingGeometry) {
  World w;
  w.AddBox("table", {0.6, 0.8, 0.03}, Eigen::Isometry3d::Identity());
  const auto geometry = w.object("table").geometry;
  const auto v0 = w.version();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 0.5, 0, 0.7;
  w.SetPose("table", X);
  EXPECT_EQ(w.object("table").geometry, geometry);
  EXPECT_GT(w.version(), v0);
  EXPECT_EQ(w.object("table").X_PO.translation(), X.translation());
}

TEST(WorldTest, BadInputNamesTheObjectAndField) {
  World w;
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  EXPECT_NE(ErrorOf([&] { w.AddSphere("ball", 0.1, bad); }).find("'ball': field 'pose'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              w.AddBox("box", {0.1, -1, 0.1}, Eigen::Isometry3d::Identity());
            }).find("field 'size[1]'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              w.AddCylinder("cyl", 0.1, std::nan(""), Eigen::Isometry3d::Identity());
            }).find("field 'length'"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf([&] { w.AddPlane("floor", Eigen::Vector3d::Zero(), 0); }).find("field 'normal'"),
      std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              w.SetPose("ghost", Eigen::Isometry3d::Identity());
            }).find("unknown world object 'ghost'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              w.AddMesh("m", "/nonexistent.stl", Eigen::Vector3d::Ones(),
                        Eigen::Isometry3d::Identity());
            }).find("/nonexistent.stl"),
            std::string::npos);
  w.AddSphere("ball", 0.1, Eigen::Isometry3d::Identity());
  EXPECT_NE(ErrorOf([&] {
              w.AddSphere("ball", 0.2, Eigen::Isometry3d::Identity());
            }).find("already exists"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              w.AddSphere("two words", 0.2, Eigen::Isometry3d::Identity());
            }).find("whitespace"),
            std::string::npos);
  w.AddPlane("floor", Eigen::Vector3d::UnitZ(), 0.0);
  EXPECT_NE(ErrorOf([&] {
              w.Attach("floor", "rightWrist2_link", Eigen::Isometry3d::Identity(), {});
            }).find("cannot be attached"),
            std::string::npos);
  Eigen::Isometry3d skew = Eigen::Isometry3d::Identity();
  skew.linear()(0, 1) = 0.5;
  EXPECT_NE(ErrorOf([&] { w.SetPose("ball", skew); }).find("not orthonormal"), std::string::npos);
  w.Remove("ball");
  EXPECT_THROW(w.object("ball"), CollisionError);
}

}  // namespace
}  // namespace shelly::collision
