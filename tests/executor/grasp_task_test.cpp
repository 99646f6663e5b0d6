// The task runner end to end on the simulated Shelly: the shipped default task grasps the mug
// by its handle and lifts it with no executed world state touching anything but the handle;
// an unreachable mug ends as not_graspable before any arm motion; the record's CSV files.
#include "shelly/executor/grasp_task.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/executor/sim_world.h"
#include "shelly/executor/task_file.h"
#include "shelly/ik/robot_model.h"

namespace shelly::executor {
namespace {

RunOptions Options() {
  RunOptions o;
  o.default_urdf = SHELLY_URDF;
  return o;
}

const StepReport* FindStep(const TaskResult& r, TaskCommandType type) {
  for (const auto& s : r.steps)
    if (s.type == type) return &s;
  return nullptr;
}

// The default task runs through: every step ok, the fingers closed on the handle in the
// world, the mug lifted, both trajectories and the events recorded, every executed world state
// audited. What it does NOT meet yet is in the next (disabled) test.
TEST(GraspTask, DefaultTaskRunsLookGraspLiftWithTheFingersOnTheHandle) {
  const TaskSpec spec =
      ParseTaskFile(std::string(SHELLY_SOURCE_DIR) + "/executor/tasks/grasp_mug.task");
  const TaskResult r = RunTask(spec, Options());
  for (const auto& s : r.steps)
    EXPECT_EQ(s.status, StepStatus::kOk)
        << "line " << s.line << " " << ToString(s.type) << ": " << s.message;
  const StepReport* grasp = FindStep(r, TaskCommandType::kGrasp);
  ASSERT_NE(grasp, nullptr);
  // Truth: both fingers touch the handle's bar in the world.
  EXPECT_TRUE(grasp->fingers_on_handle);
  EXPECT_GE(grasp->servo_error_m, 0.0);
  EXPECT_LE(grasp->corrections, 10);
  const StepReport* lift = FindStep(r, TaskCommandType::kLift);
  ASSERT_NE(lift, nullptr);
  EXPECT_NEAR(lift->mug_lift_m, 0.10, 0.01);  // the mug went up with the hand
  EXPECT_GT(r.world_states_checked, 1000);
  // A run whose world robot touched anything is not a success, whatever the steps said.
  EXPECT_EQ(r.success, r.world_collisions == 0);
  // The record: both trajectories, same times, and the events.
  ASSERT_FALSE(r.record.t_s.empty());
  EXPECT_EQ(r.record.q_model.size(), r.record.t_s.size());
  EXPECT_EQ(r.record.q_world.size(), r.record.t_s.size());
  bool planned = false, grasped = false, lifted = false;
  for (const auto& e : r.record.events) {
    planned = planned || e.kind == "plan";
    grasped = grasped || e.kind == "grasp";
    lifted = lifted || e.kind == "lift";
  }
  EXPECT_TRUE(planned && grasped && lifted);
  EXPECT_GT(r.sim_s, 0.0);
  EXPECT_GT(r.compute_s, 0.0);
  // The accounting's invariants (compute_clock.h; no clock bound): the named parts lie inside
  // their step and are each its CPU less the simulator's, so the top-level parts (no dot) sum
  // to at most the step's compute_s; the steps sum to the task's; the setup is apart from them.
  EXPECT_GT(r.setup_compute_s, 0.0);  // the planning checker's first build
  double steps_cpu = 0, steps_wall = 0;
  for (const auto& s : r.steps) {
    double parts = 0;
    for (const auto& [name, sec] : s.compute_parts_s) {
      EXPECT_GE(sec, 0.0) << name;
      if (name.find('.') == std::string::npos) parts += sec;
    }
    EXPECT_LE(parts, s.compute_s + 1e-9) << "line " << s.line;
    EXPECT_GE(s.compute_wall_s, 0.0);
    steps_cpu += s.compute_s;
    steps_wall += s.compute_wall_s;
  }
  EXPECT_NEAR(r.compute_s, steps_cpu, 1e-9);
  EXPECT_NEAR(r.compute_wall_s, steps_wall, 1e-9);
}

// The default task grasps within the fingers' gap and its world robot touches nothing but the
// handle. Disabled until s6-servo (measured then, 15 December: the servo at the grasp
// overshot every arm joint through the mug's body and the aim was 4.4 mm high). Enabled by
// s6-servo: every joint arrives from the side the approach then turns it, the servo models the
// gears' play as joint offsets, and the grasp height comes from the handle model on the view's
// table plane; measured: servo error 0.40 mm / 0.0027 rad after 1 correction at the grasp (2 at
// the pre-grasp), grasp error 0.82 mm, 0 of 3198 world states colliding. Do not loosen it.
TEST(GraspTask, DefaultTaskGraspsWithinTheFingersGapAndTouchesNothingElse) {
  const TaskSpec spec =
      ParseTaskFile(std::string(SHELLY_SOURCE_DIR) + "/executor/tasks/grasp_mug.task");
  const TaskResult r = RunTask(spec, Options());
  ASSERT_TRUE(r.success);
  const StepReport* grasp = FindStep(r, TaskCommandType::kGrasp);
  ASSERT_NE(grasp, nullptr);
  EXPECT_LT(grasp->grasp_error_m, 0.006);  // the fingers' gap: 7 mm each side of the 12 mm bar
  // The servo goal at the grasp target: converged (not merely within the safe bound),
  // true error <= 1 mm and <= 0.01 rad (corrections <= 5 holds by RunOptions::max_corrections).
  EXPECT_TRUE(grasp->servo_converged);
  EXPECT_LE(grasp->grasp_error_m, 0.003);  // the goal (5.98 mm before the handle model)
  EXPECT_LE(grasp->servo_error_m, 0.001);
  EXPECT_LE(grasp->servo_error_rad, 0.01);
  // Every executed world state, densely (2 mm), against the true scene: nothing touched but
  // the handle by the fingers.
  EXPECT_EQ(r.world_collisions, 0) << r.first_world_collision;
  // The README's "the mug never goes below where it stood" at the lift: the lift_drag event's
  // truth ("mug's lowest point min X mm from where it stood", two decimals: any dip at all
  // prints a minus sign).
  int drags = 0;
  for (const auto& e : r.record.events) {
    if (e.kind != "lift_drag") continue;
    ++drags;
    const std::string head = "mug's lowest point min ";
    ASSERT_EQ(e.detail.rfind(head, 0), 0u) << e.detail;
    EXPECT_NE(e.detail[head.size()], '-') << e.detail;
  }
  EXPECT_EQ(drags, 1);
}

// An empty close (the arm at home, nothing between the fingers; default backlash): the fingers
// stall on each other where their meshes meet (kFingersMeetRad, which hand_test bisects on the
// meshes), not at the end of their 0.30 rad travel, and the grasp's verification calls that a
// close on air (kGraspMissed), not a grasp.
TEST(GraspTask, EmptyFingersStallOnEachOtherAndTheCloseIsCalledOnAir) {
  const std::string urdf = SHELLY_URDF;
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf);
  SimWorld world(model, SimScene{});
  const auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const auto acm = collision::AllowedCollisionMatrix::Load(
      urdf.substr(0, urdf.rfind(".urdf")) + ".acm", &model);
  const FingerCloseResult r =
      CloseSimulatedFingers(&world, &world.arm(), geometry, acm, "mug_handle");

  // Truth: each finger stalled on the other, within one 5 ms check (2.5 mrad) past contact.
  EXPECT_EQ(r.on1, "rightFinger2_link");
  EXPECT_EQ(r.on2, "rightFinger1_link");
  EXPECT_FALSE(r.fingers_on_handle);
  const int j1 = model.joint(model.joint_index("rightFinger1")).q_index;
  const int j2 = model.joint(model.joint_index("rightFinger2")).q_index;
  const Eigen::VectorXd& q_true = world.shelly().TrueConfiguration();
  EXPECT_GE(-q_true[j1], kFingersMeetRad - 1e-4);
  EXPECT_LE(-q_true[j1], kFingersMeetRad + 0.0025 + 1e-4);
  EXPECT_GE(q_true[j2], kFingersMeetRad - 1e-4);
  EXPECT_LE(q_true[j2], kFingersMeetRad + 0.0025 + 1e-4);
  // The encoders read the motors: half the fingers' dead-band beyond the outputs.
  EXPECT_NEAR(r.q1_rad, q_true[j1] - 0.5 * kDynamixelBacklashRad, 1e-9);
  EXPECT_NEAR(r.q2_rad, q_true[j2] + 0.5 * kDynamixelBacklashRad, 1e-9);
  EXPECT_LT(r.q2_rad, 0.30 - 0.1);  // far short of the travel's end
  // The controller's verdict: closed on air.
  EXPECT_EQ(r.status, StepStatus::kGraspMissed);
  EXPECT_NE(r.message.find("closed on air"), std::string::npos) << r.message;
}

TEST(GraspTask, UnreachableMugIsRefusedBeforeAnyArmMotion) {
  // A mug 0.95 m in front of the robot, beyond the arm's reach (0.66 m from its first joint).
  const TaskSpec spec = ParseTaskText(
      "world perturb sigma_t 0.003 sigma_r 0.01 seed 3\n"
      "table 0.80 -0.15 0.70 1.20 0.80\n"
      "mug far 0.95 -0.20 0.70 -2.36\n"
      "look\ngrasp far\nlift\n",
      "far.task");
  const TaskResult r = RunTask(spec, Options());
  ASSERT_EQ(r.steps.size(), 3u);
  EXPECT_EQ(r.steps[0].status, StepStatus::kOk) << r.steps[0].message;
  EXPECT_EQ(r.steps[1].status, StepStatus::kNotGraspable) << r.steps[1].message;
  EXPECT_FALSE(r.steps[1].message.empty());
  EXPECT_EQ(r.steps[2].status, StepStatus::kNotRun);
  EXPECT_FALSE(r.success);
  // No arm motor moved: the arm's encoders (all but the two head columns) never changed.
  ASSERT_FALSE(r.record.q_model.empty());
  const Eigen::VectorXd& q0 = r.record.q_model.front();
  for (size_t i = 0; i < r.record.q_model.size(); ++i)
    for (size_t k = 0; k < r.record.joint_names.size(); ++k) {
      if (r.record.joint_names[k].rfind("head", 0) == 0) continue;
      ASSERT_EQ(r.record.q_model[i][k], q0[k]) << r.record.joint_names[k] << " at sample " << i;
    }
}

TEST(GraspTask, RecordCsvHasJointNamesAndBothTrajectories) {
  RunRecord rec;
  rec.joint_names = {"a", "b"};
  rec.t_s = {0.0, 0.01};
  rec.q_model = {Eigen::Vector2d(1, 2), Eigen::Vector2d(3, 4)};
  rec.q_world = {Eigen::Vector2d(5, 6), Eigen::Vector2d(7, 8)};
  const std::string dir = testing::TempDir();
  std::string error;
  ASSERT_TRUE(WriteRecordCsv(rec, dir + "/m.csv", dir + "/w.csv", &error)) << error;
  auto read = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  EXPECT_EQ(read(dir + "/m.csv"), "t,a,b\n0,1,2\n0.01,3,4\n");
  EXPECT_EQ(read(dir + "/w.csv"), "t,a,b\n0,5,6\n0.01,7,8\n");
  EXPECT_FALSE(WriteRecordCsv(rec, "/nonexistent/dir/m.csv", dir + "/w.csv", &error));
  EXPECT_NE(error.find("/nonexistent/dir/m.csv"), std::string::npos);
}

}  // namespace
}  // namespace shelly::executor
