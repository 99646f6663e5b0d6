// A state check that finds no collision allocates nothing (the planner's hot path) against the
// robot, meshes and an OctoMap. Against primitives FCL 0.7 itself allocates in its mesh-vs-
// shape narrowphase (Box::getBoundVertices returns a std::vector, then an RSS fit): at most two
// allocations per narrowphase call that reaches a primitive, none of ours. Counts every
// global operator new.
#include <gtest/gtest.h>

#include "count_allocations.h"
#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

class NoAllocationTest : public ::testing::TestWithParam<bench::Representation> {};

TEST_P(NoAllocationTest, FreeStateChecksAllocateNothing) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  const std::string acm = test::ShippedAcmPath();
  World world;
  bench::AddBoxes(bench::TableBoxes(), GetParam(), "table", ::testing::TempDir() + "/na_table.stl",
                  0.01, &world);
  const CollisionChecker checker(model, geometry, AllowedCollisionMatrix::Load(acm, &model),
                                 &world);
  auto ctx = checker.MakeContext();
  test::Rng rng(3);
  std::vector<Eigen::VectorXd> free;
  while (free.size() < 200) {
    const Eigen::VectorXd q =
        rng.Within(checker.chain().lower_limits(), checker.chain().upper_limits());
    if (!checker.Check(q, &ctx).in_collision) free.push_back(q);
  }
  const long before = test::g_allocations.load();
  int narrowphase = 0;
  for (const auto& q : free) narrowphase += checker.Check(q, &ctx).narrowphase_checks;
  const long allocations = test::g_allocations.load() - before;
  if (GetParam() == bench::Representation::kPrimitives) {
    EXPECT_LE(allocations, 2L * narrowphase);
  } else {
    EXPECT_EQ(allocations, 0);
  }
  EXPECT_GT(narrowphase, 200);  // FCL's narrowphase ran, not only the cull
}

INSTANTIATE_TEST_SUITE_P(Table, NoAllocationTest,
                         ::testing::Values(bench::Representation::kPrimitives,
                                           bench::Representation::kMesh,
                                           bench::Representation::kOcTree),
                         [](const ::testing::TestParamInfo<bench::Representation>& param_info) {
                           return std::string(bench::ToString(param_info.param));
                         });

}  // namespace
}  // namespace shelly::collision
