// The task runner's `calibrate` step end to end: the default task with `calibrate` before its
// look, its world robot perturbed at the end-frame sigma 50 mm / 0.10 rad; the calibrated
// model's grasp frame in the camera frame checked against the world robot (truth).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "shelly/executor/grasp_task.h"

namespace shelly::executor {
namespace {

TEST(CalibrateTask, DefaultTaskAtEndFrameSigmaCalibratesThenGraspsAndLifts) {
  std::ifstream in(std::string(SHELLY_SOURCE_DIR) + "/executor/tasks/grasp_mug.task");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::string world = "world perturb sigma_t 0.003 sigma_r 0.01 seed 1";
  ASSERT_NE(text.find(world), std::string::npos);
  text.replace(text.find(world), world.size(),
               "world perturb sigma_t 0.05 sigma_r 0.10 seed 1 sigma_at end-frames");
  ASSERT_NE(text.find("\nlook\n"), std::string::npos);
  text.replace(text.find("\nlook\n"), 6, "\ncalibrate\nlook\n");
  const TaskSpec spec =
      ParseTaskText(text, std::string(SHELLY_SOURCE_DIR) + "/executor/tasks/grasp_mug.task");
  RunOptions o;
  o.default_urdf = SHELLY_URDF;
  const TaskResult r = RunTask(spec, o);
  ASSERT_EQ(r.steps.size(), 4u);
  const StepReport& c = r.steps[0];
  ASSERT_EQ(c.type, TaskCommandType::kCalibrate);
  std::printf("calibrate: %s (%s), %d observations of %d poses, %d iterations; residual RMS %.2f mm "
              "-> %.3f mm; truth: grasp frame in camera %.2f mm / %.4f rad -> %.3f mm / %.4f rad\n",
              c.calibration_status.c_str(), c.message.c_str(), c.calibration_observations,
              c.calibration_poses, c.calibration_iterations, 1e3 * c.calibration_rms_before_m,
              1e3 * c.calibration_rms_after_m, 1e3 * c.calibration_true_before_m,
              c.calibration_true_before_rad, 1e3 * c.calibration_true_after_m,
              c.calibration_true_after_rad);
  for (const StepReport& s : r.steps)
    std::printf("  %s: %s %s\n", ToString(s.type), ToString(s.status), s.message.c_str());
  EXPECT_EQ(c.status, StepStatus::kOk);
  EXPECT_EQ(c.calibration_status, "ok/converged");
  EXPECT_GE(c.calibration_observations, 6);
  EXPECT_LT(c.calibration_rms_after_m, 0.1 * c.calibration_rms_before_m);
  // The stated tolerance: the calibrated model within 2 mm / 0.01 rad of the world (mean, at
  // the held-out midpoints), a tenth of the model's error at least.
  EXPECT_LT(c.calibration_true_after_m, 0.002);
  EXPECT_LT(c.calibration_true_after_rad, 0.01);
  EXPECT_LT(c.calibration_true_after_m, 0.1 * c.calibration_true_before_m);
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.world_collisions, 0) << r.first_world_collision;
  EXPECT_EQ(r.steps[2].status, StepStatus::kOk);
  EXPECT_TRUE(r.steps[2].fingers_on_handle);
}

}  // namespace
}  // namespace shelly::executor
