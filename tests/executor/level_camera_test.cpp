// The look levels its belief of the camera on the table (the runner's LevelCameraOnTable): a
// world robot whose camera mount is tilted by a known rotation (the model does not know it)
// still finds the table and the mug, and the mug's height comes out right, although the tilt
// is beyond the table search's 10 deg (so without the levelling the look says "no table").
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "shelly/executor/grasp_task.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/executor/task_file.h"
#include "shelly/ik/robot_model.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

// The shipped URDF with the camera mount (rgbd_transform0 -> rgbd_transform, a fixed joint
// just above the optical frame) turned by rpy, mesh paths made absolute; written to a file.
std::string TiltedCameraUrdf(const Eigen::Vector3d& rpy, const std::string& name) {
  PerturbationOptions o;
  o.joints = {};
  o.mesh_base_dir = UrdfDir();
  std::string urdf = PerturbUrdf(ReadFile(SHELLY_URDF), o).urdf;
  const std::string joint = "<joint name=\"rgbd_transform0_to_rgbd_transform\"";
  const size_t j = urdf.find(joint);
  EXPECT_NE(j, std::string::npos);
  const size_t origin = urdf.find("<origin", j), end = urdf.find("/>", origin);
  char text[160];
  std::snprintf(text, sizeof text, "<origin xyz=\"0.015 0.0 0.0\" rpy=\"%.17g %.17g %.17g\"/>",
                 rpy.x(), rpy.y(), rpy.z());
  urdf.replace(origin, end + 2 - origin, text);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("shelly_level_" + name + ".urdf")).string();
  std::ofstream(path) << urdf;
  return path;
}

TaskResult Look(const std::string& world_urdf) {
  const TaskSpec spec = ParseTaskText("world urdf " + world_urdf +
                                          "\nbacklash default\nseed 1\n"
                                          "table 0.50 -0.15 0.70 0.60 0.80\n"
                                          "mug cup 0.51 -0.37 0.70 2.88\nlook\n",
                                      "level.task");
  RunOptions o;
  o.default_urdf = SHELLY_URDF;
  return RunTask(spec, o);
}

TEST(LevelCamera, ACameraTiltedBeyondTheTableSearchIsLevelledOnTheTable) {
  // The mount turned 0.25 rad about two axes: the camera's optical axis is 0.35 rad (20 deg)
  // from where the model has it, its centre where the model has it (a rotation about the
  // mount's origin, 15 mm from it: within 6 mm).
  const TaskResult r = Look(TiltedCameraUrdf({0.25, 0.25, 0.0}, "tilted"));
  ASSERT_EQ(r.steps.size(), 1u);
  const StepReport& look = r.steps[0];
  ASSERT_EQ(look.status, StepStatus::kOk) << look.message;
  // The plane was tilted beyond the table search's 10 deg, by at most the mount's error.
  EXPECT_GT(look.camera_level_rad, 10.0 * M_PI / 180);
  EXPECT_LT(look.camera_level_rad, 0.36);
  // The mug's centre (its bottom at 0.70 m, 0.10 m tall) at its true height: the levelled
  // belief leaves only the camera's yaw about the vertical (which moves the mug sideways) and
  // the centre's few millimetres.
  EXPECT_NEAR(look.mug_center_W.z(), 0.75, 0.008);
}

// Within the table search's 10 deg the model's camera is kept (the look's mug stays in the
// frame the servo sees the tag in): an exact camera is not turned, in any of the 3 views.
// (Measured, not asserted: with the mount 0.06 rad off about two axes, 4.9 deg, the look keeps
// the belief and then fails perception's cup test, "17 % of its wall points are neither on the
// cylinder nor a handle": the tilted belief hurts the mug fit below the table's limit too.)
TEST(LevelCamera, AnExactCameraIsKept) {
  const TaskResult r = Look(TiltedCameraUrdf({0.0, 0.0, 0.0}, "exact"));
  ASSERT_EQ(r.steps.size(), 1u);
  const StepReport& look = r.steps[0];
  ASSERT_EQ(look.status, StepStatus::kOk) << look.message;
  EXPECT_EQ(look.camera_level_rad, -1.0);
  int kept = 0;
  for (const auto& e : r.record.events)
    kept += e.kind == "level_camera" && e.detail.find("belief kept") != std::string::npos;
  EXPECT_EQ(kept, 3) << "one per view";
  EXPECT_NEAR(look.mug_center_W.z(), 0.75, 0.008);
}

}  // namespace
}  // namespace shelly::executor
