// task_file.h's "the controller's belief of the dead-bands (`assumed backlash`) is never taken
// from `backlash` (the world's)", end to end: the runner's compensated moves command each motor
// half the ASSUMED band past where its output should go, while the simulator's outputs lag
// their motors by half the WORLD's band (label executor).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>

#include "shelly/executor/grasp_task.h"
#include "shelly/executor/task_file.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/robot_model.h"

namespace shelly::executor {
namespace {

// The world's bands, all unlike the nominal ones (0.059 rad on joints 1-5, 0.0044 on the wrists).
const std::map<std::string, double> kWorldBand = {
    {"rightShoulder1", 0.10}, {"rightShoulder2", 0.11}, {"rightShoulder3", 0.09},
    {"rightElbow", 0.12},     {"rightForeArm", 0.10},   {"rightWrist1", 0.02},
    {"rightWrist2", 0.015}};

std::string Task(const std::string& assumed_line) {
  std::string t = "model default\nbacklash";
  for (const auto& [j, b] : kWorldBand) t += " " + j + " " + std::to_string(b);
  return t + "\n" + assumed_line + "seed 1\nmove pose6d 0.30 -0.25 0.80 0 1.5708 0\nhome\n";
}

// After `home` (the last recorded state), per arm joint the home move turned: the encoder is
// half the controller's band past home (the compensation's motor, the goal reached to 1e-6
// rad), and the world's output half the world's band behind the encoder (the simulator's
// dead-band). Returns the joints checked.
int ExpectBandsAfterHome(const TaskResult& r, const std::map<std::string, double>& controller) {
  for (const auto& s : r.steps) EXPECT_EQ(s.status, StepStatus::kOk) << s.message;
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const ik::KinematicChain arm(model, "base_link", "grasp_frame");
  EXPECT_FALSE(r.record.q_model.empty());
  if (r.record.q_model.empty()) return 0;
  const Eigen::VectorXd& enc = r.record.q_model.back();
  const Eigen::VectorXd& out = r.record.q_world.back();
  int checked = 0;
  for (int j = 0; j < arm.num_joints(); ++j) {
    const std::string& name = arm.joint_names()[j];
    int col = -1;
    for (size_t k = 0; k < r.record.joint_names.size(); ++k)
      if (r.record.joint_names[k] == name) col = static_cast<int>(k);
    EXPECT_GE(col, 0) << name;
    if (col < 0) continue;
    const double past = std::abs(enc[col] - arm.home()[j]);
    if (past < 1e-9) continue;  // not moved by the home move (still at home exactly)
    ++checked;
    EXPECT_NEAR(past, 0.5 * controller.at(name), 2e-6) << name << ": the controller's band";
    EXPECT_NEAR(std::abs(enc[col] - out[col]), 0.5 * kWorldBand.at(name), 1e-6)
        << name << ": the world's band";
  }
  return checked;
}

TEST(AssumedBacklash, WithoutItsLineTheControllerCompensatesTheNominalBandsNotTheWorlds) {
  RunOptions o;
  o.default_urdf = SHELLY_URDF;
  const TaskResult r = RunTask(ParseTaskText(Task(""), "world_only.task"), o);
  EXPECT_GE(ExpectBandsAfterHome(r, DefaultBacklash()), 5);
}

TEST(AssumedBacklash, ItsLineIsWhatTheControllerCompensates) {
  RunOptions o;
  o.default_urdf = SHELLY_URDF;
  std::map<std::string, double> assumed = DefaultBacklash();
  assumed["rightElbow"] = 0.03;
  assumed["rightShoulder2"] = 0.08;
  const TaskResult r = RunTask(
      ParseTaskText(Task("assumed backlash rightElbow 0.03 rightShoulder2 0.08\n"), "assumed.task"),
      o);
  EXPECT_GE(ExpectBandsAfterHome(r, assumed), 5);
}

}  // namespace
}  // namespace shelly::executor
