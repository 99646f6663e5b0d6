// bench grasp --calibrate: the task spec starts with `calibrate`, and a refusal after it is
// still "before any motion" when the arm moved only during the calibration (label executor).
#include <gtest/gtest.h>

#include "grasp_bench_runner.h"

namespace shelly::executor::bench {
namespace {

TEST(CalibrateBench, SpecStartsWithCalibrate) {
  GraspBenchOptions o;
  GraspTaskSpec s;
  EXPECT_EQ(ToTaskSpec(s, o).commands.front().type, TaskCommandType::kLook);
  o.calibrate = true;
  const TaskSpec t = ToTaskSpec(s, o);
  ASSERT_EQ(t.commands.size(), 4u);
  EXPECT_EQ(t.commands[0].type, TaskCommandType::kCalibrate);
  EXPECT_EQ(t.commands[1].type, TaskCommandType::kLook);
}

// A record whose arm moves at t_move; steps: calibrate (ending at 10 s), look, grasp refused.
TaskResult Refused(double t_move, bool with_calibrate) {
  TaskResult r;
  StepReport c, look, grasp;
  c.type = TaskCommandType::kCalibrate;
  c.status = StepStatus::kOk;
  c.sim_s = 10.0;
  look.type = TaskCommandType::kLook;
  look.status = StepStatus::kOk;
  grasp.type = TaskCommandType::kGrasp;
  grasp.status = StepStatus::kNotGraspable;
  if (with_calibrate) r.steps.push_back(c);
  r.steps.push_back(look);
  r.steps.push_back(grasp);
  r.record.joint_names = {"rightElbow"};
  for (int k = 0; k <= 200; ++k) {
    const double t = 0.1 * k;
    r.record.t_s.push_back(t);
    Eigen::VectorXd q(1);
    q[0] = t < t_move ? 0.0 : 0.5;
    r.record.q_world.push_back(q);
    r.record.q_model.push_back(q);
  }
  return r;
}

TEST(CalibrateBench, ARefusalAfterTheCalibrationIsBeforeMotion) {
  // Moved during the calibration (t 5 s < 10 s), nothing after: refused before motion.
  GraspTaskResult g = FromTaskResult(Refused(5.0, true));
  EXPECT_FALSE(g.moved);
  EXPECT_EQ(g.status, GraspTaskStatus::kNotGraspable);
  // Moved after the calibration (t 15 s): motion.
  g = FromTaskResult(Refused(15.0, true));
  EXPECT_TRUE(g.moved);
  // Without a calibrate step, any motion counts (as before).
  g = FromTaskResult(Refused(5.0, false));
  EXPECT_TRUE(g.moved);
}

}  // namespace
}  // namespace shelly::executor::bench
