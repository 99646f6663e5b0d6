// The runner's `calibrate` at the literal sigma (50 mm / 0.26 rad on each of the 18
// joint origins; bench grasp --sigma-t 0.05 --sigma-r 0.26 --calibrate): the hand found first
// by a head scan with the arm still, then grown by small moves (self_calibration.h, find_first).
// The calibrated model's grasp frame in the camera frame is checked against the world robot's
// FK (truth) at the held-out midpoints between observations, and every executed state of the
// calibration against the world robot by the bench's dense audit (label executor).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "grasp_bench.h"
#include "grasp_bench_audit.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/calibration.h"
#include "shelly/executor/grasp_task.h"
#include "shelly_paths.h"

namespace shelly::executor::bench {
namespace {

struct Calibrated {
  TaskResult result;
  CollisionAuditReport audit;
};

// Task `index` of bench seed 1 at the literal sigma, its commands cut after `calibrate`.
Calibrated CalibrateOnly(int index) {
  GraspBenchOptions o;
  o.tasks = index + 1;
  o.seed = 1;
  o.only_task = index;
  o.sigma_t_m = 0.05;
  o.sigma_r_rad = 0.26;
  o.calibrate = true;
  o.urdf_path = SHELLY_URDF;
  o.acm_path = test::ShippedAcmPath();
  const auto specs = MakeGraspTasks(o);
  EXPECT_EQ(specs.size(), 1u);
  TaskSpec spec = ToTaskSpec(specs.at(0), o);
  EXPECT_EQ(spec.commands.front().type, TaskCommandType::kCalibrate);
  spec.commands.resize(1);
  RunOptions run;
  run.default_urdf = SHELLY_URDF;
  Calibrated c;
  c.result = RunTask(spec, run);
  GraspTaskSpec drawn = specs.at(0);
  if (c.result.world_draws > 0) drawn.world_seed = c.result.world_seed_used;
  c.audit = AuditRecord(drawn, o.urdf_path, o.acm_path, c.result.record);
  const StepReport& s = c.result.steps.at(0);
  std::printf("task %d calibrate: %s %s (%s); %d observations of %d poses; truth: grasp frame in camera "
              "%.2f mm / %.4f rad -> %.3f mm / %.4f rad; camera in base_link %.1f mm / %.4f rad -> %.1f mm / "
              "%.4f rad; audit %lld of %lld states colliding\n",
              index, ToString(s.status), s.calibration_status.c_str(), s.message.c_str(),
              s.calibration_observations, s.calibration_poses, 1e3 * s.calibration_true_before_m,
              s.calibration_true_before_rad, 1e3 * s.calibration_true_after_m,
              s.calibration_true_after_rad, 1e3 * s.calibration_camera_before_m, s.calibration_camera_before_rad,
              1e3 * s.calibration_camera_after_m, s.calibration_camera_after_rad, c.audit.colliding, c.audit.states);
  return c;
}

// Task 0: the world hand hundreds of mm from the model's; the scan finds the tag from the start
// and the grown fit brings the grasp frame in the camera frame (held-out midpoints) within the
// stated 10 mm / 0.02 rad of the world's (measured 6.08 mm / 0.0082 rad, from 851 mm / 2.27
// rad), with no executed state touching anything.
TEST(CalibrateFar, LiteralSigmaTask0FindsTheHandAndFitsItWithoutContact) {
  const Calibrated c = CalibrateOnly(0);
  const StepReport& s = c.result.steps.at(0);
  EXPECT_EQ(s.status, StepStatus::kOk);
  EXPECT_EQ(s.calibration_status, "ok/converged");
  EXPECT_NE(s.message.find("far from the model: grew"), std::string::npos) << s.message;
  EXPECT_GE(s.calibration_observations, 6);
  EXPECT_GT(s.calibration_true_before_m, 0.1);  // the model is far off here
  EXPECT_LT(s.calibration_true_after_m, 0.010);
  EXPECT_LT(s.calibration_true_after_rad, 0.02);
  // The fit alone leaves base_link's pose to its prior (calibration.h): its camera in
  // base_link is far from the world's; placed on the known table (the top's plane and its
  // visible edges, PlaceFitOnTable) it is within 100 mm / 0.02 rad (measured 604.7 mm / 0.956
  // rad -> 87.2 mm / 0.0077 rad: one side of the top seen, the other horizontal direction the
  // least move).
  EXPECT_GT(s.calibration_camera_before_m, 0.3);
  EXPECT_GT(s.calibration_camera_before_rad, 0.5);
  EXPECT_GE(s.calibration_camera_after_m, 0);
  EXPECT_LT(s.calibration_camera_after_m, 0.100);
  EXPECT_LT(s.calibration_camera_after_rad, 0.02);
  EXPECT_GT(c.audit.states, 0);
  EXPECT_EQ(c.audit.colliding, 0);
  EXPECT_EQ(c.result.world_collisions, 0) << c.result.first_world_collision;
}

// Task 2: no head pose shows a tag from the start (the scan's 49 frames): no arm move is made
// (main's model-judged rounds touched the table there: 1350 colliding states), the model is
// left unchanged.
TEST(CalibrateFar, LiteralSigmaTask2SeesNoTagAndMovesNoArmJoint) {
  const Calibrated c = CalibrateOnly(2);
  const StepReport& s = c.result.steps.at(0);
  EXPECT_EQ(s.status, StepStatus::kOk);
  EXPECT_EQ(s.calibration_observations, 0);
  EXPECT_EQ(s.calibration_poses, 0);
  EXPECT_EQ(c.audit.colliding, 0);
  const auto& rec = c.result.record;
  ASSERT_FALSE(rec.q_world.empty());
  double moved = 0;  // the arm joints' largest excursion from their start (the head scans)
  for (const std::string& j : DefaultCalibrationArmJoints()) {
    const auto it = std::find(rec.joint_names.begin(), rec.joint_names.end(), j);
    ASSERT_NE(it, rec.joint_names.end()) << j;
    const int k = static_cast<int>(it - rec.joint_names.begin());
    for (const auto& q : rec.q_world) moved = std::max(moved, std::abs(q[k] - rec.q_world.front()[k]));
  }
  EXPECT_LT(moved, 1e-9);
}

}  // namespace
}  // namespace shelly::executor::bench
