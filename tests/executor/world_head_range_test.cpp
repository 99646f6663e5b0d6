// The world draw's "stands" rule over the head's range of motion (WorldDrawOptions::head_grid):
// the controller points the head anywhere within its limits, and only knows its MODEL. The
// model's head never touches its arm at home over that range, so a world whose head does (bench
// grasp seed 1, task 12 at the literal 50 mm / 0.26 rad: the world head in the world arm during
// the look) is a world no controller could foresee: it is redrawn, as one whose home collides.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "grasp_bench.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/executor/collision_audit.h"
#include "shelly/executor/sim_world.h"
#include "shelly_paths.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

// Head poses (yaw, pitch) of an n x n grid over the head joints' limits, arm at home, that the
// dense audit's rule (CollisionAudit::Judge, the model's or the world's own ACM) finds in
// contact; each as "pair at yaw pitch".
std::vector<std::string> HeadContacts(const std::string& urdf, const collision::World& scene,
                                      int n) {
  const ik::RobotModel robot = ik::RobotModel::FromUrdfString(urdf, "robot", UrdfDir());
  auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(robot));
  CollisionAudit audit(robot, geometry,
                       collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &robot),
                       &scene);
  const int yaw = robot.joint(robot.joint_index("head_yaw_joint")).q_index;
  const int pitch = robot.joint(robot.joint_index("head_pitch_joint")).q_index;
  const Eigen::VectorXd lo = robot.lower_limits(), hi = robot.upper_limits();
  Eigen::VectorXd q = robot.home_configuration();
  std::vector<std::string> contacts;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      q[yaw] = lo[yaw] + (hi[yaw] - lo[yaw]) * i / (n - 1);
      q[pitch] = lo[pitch] + (hi[pitch] - lo[pitch]) * j / (n - 1);
      const auto [colliding, pair] = audit.Judge(q);
      if (colliding)
        contacts.push_back(pair + " at " + std::to_string(q[yaw]) + " " + std::to_string(q[pitch]));
    }
  }
  return contacts;
}

collision::World BenchTable() {
  const bench::GraspTaskRegion region;
  SimScene scene;
  scene.boxes = TableBoxes("table", region.table_center_xy, region.table_size_xy, region.table_top_m);
  collision::World w;
  AddSceneObjects(scene, &w);
  return w;
}

// The controller's model: its head touches nothing over a 25 x 25 grid of its range with the
// arm at home (what the look commands): the model says every head pose of the look is free.
TEST(WorldHeadRangeTest, TheModelsHeadTouchesNothingOverItsRangeWithTheArmAtHome) {
  const std::vector<std::string> contacts = HeadContacts(ReadFile(SHELLY_URDF), BenchTable(), 25);
  EXPECT_TRUE(contacts.empty()) << contacts.front();
}

// Bench grasp seed 1, task 12, literal 50 mm / 0.26 rad: the world the home-only rule accepted
// has its head in its arm at head poses of the grid; the head-range rule refuses it (naming the
// head pose) and accepts a later draw whose grid is free, checked here independently.
TEST(WorldHeadRangeTest, BenchTask12sWorldAtTheLiteralSigmaIsRedrawnForItsHead) {
  bench::GraspBenchOptions b;
  b.tasks = 13;
  b.seed = 1;
  b.sigma_t_m = 0.05;
  b.sigma_r_rad = 0.26;
  const bench::GraspTaskSpec task = bench::MakeGraspTasks(b)[12];
  const collision::World table = BenchTable();
  SimScene sim;  // the table and the mug, as the runner's world draw sees them (MakeScene)
  sim.boxes = TableBoxes("table", task.region.table_center_xy, task.region.table_size_xy,
                         task.region.table_top_m);
  sim.mugs.push_back(MugOn("cup", task.mug_center_W.head<2>(), task.region.table_top_m,
                           task.handle_direction_rad));
  collision::World scene;
  AddSceneObjects(sim, &scene);
  WorldDrawOptions d;
  d.perturbation.sigma_t_m = 0.05;
  d.perturbation.sigma_r_rad = 0.26;
  d.perturbation.seed = task.world_seed;
  d.mesh_base_dir = UrdfDir();
  d.acm_path = test::ShippedAcmPath();
  d.scene = &scene;
  const std::string urdf = ReadFile(SHELLY_URDF);
  WorldDrawOptions home_only = d;
  home_only.head_grid = 0;
  const WorldDraw before = DrawWorldRobot(urdf, home_only);
  const std::vector<std::string> hit = HeadContacts(before.perturbation.urdf, table, 9);
  ASSERT_FALSE(hit.empty()) << "the world of task 12 that the home-only rule accepted";
  const WorldDraw after = DrawWorldRobot(urdf, d);
  EXPECT_GT(after.draws, before.draws);
  EXPECT_NE(after.seed, before.seed);
  ASSERT_EQ(after.refusals.size(), static_cast<size_t>(after.draws - 1));
  bool head_refusal = false;
  for (const auto& r : after.refusals) head_refusal |= r.find(" at head_yaw_joint ") != std::string::npos;
  EXPECT_TRUE(head_refusal) << after.refusals.back();
  EXPECT_TRUE(HeadContacts(after.perturbation.urdf, table, 9).empty());
  // Deterministic, and head_grid 0 is the rule before (home only).
  EXPECT_EQ(DrawWorldRobot(urdf, d).seed, after.seed);
  home_only.head_grid = 1;
  EXPECT_THROW(DrawWorldRobot(urdf, home_only), BackendError);
}

}  // namespace
}  // namespace shelly::executor
