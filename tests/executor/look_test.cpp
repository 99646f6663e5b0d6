// The runner's look on the bench's scenes (MakeGraspTasks, seed 1, tasks 0-19 and 38, the other
// near mug; the look step alone, judged against the task's mug):
// - world = model (sigma 0): perception's own accuracy: the mug's centre within 2 mm and the
//   handle's direction within 3 deg of the truth (measured: 0.9 mm, 1.6 deg), or the hidden
//   status where the handle faces away from the camera;
// - the bench's default world (3 mm / 0.01 rad per joint origin): the mug found on every task
//   but the listed ones, within the bound the head chain's miscalibration leaves (measured over
//   the 40 tasks: at most 55.8 mm, the handle 15.6 deg), each listed task with its status.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "grasp_bench.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_task.h"

namespace shelly::executor::bench {
namespace {

struct LookCase {
  int task;
  bool perturbed;
};

// What the look must say on a task where it does not find the mug and its handle: a substring of
// the step's message ("" = found).
std::string ExpectedFailure(const LookCase& c) {
  // The handle faces away from the head (within ~25 deg of the line of sight): only the top
  // bar's outer end shows above the body; from every head pose the outer bar is behind it.
  // Task 8's handle (27 deg from the line of sight) shows 20 mm of height in the bench's world
  // and just under that with world = model.
  if (c.task == 1 || c.task == 5 || (c.task == 8 && !c.perturbed))
    return "the mug's handle is hidden: its outer bar";
  // Tasks 2 and 38, the mugs nearest the robot (x 0.273 and 0.265 m, under the head at about
  // 69 deg of elevation) with their handles towards it, show their wall at grazing incidence and
  // behind the handle's bars: no wall fit passes the cup test, and the cup is the circle of its
  // top's outline (TabletopObject::fit_on_top).
  return "";
}

class LookOnBenchScenes : public ::testing::TestWithParam<LookCase> {};

TEST_P(LookOnBenchScenes, FindsTheMugWithinItsBoundOrSaysWhyNot) {
  const LookCase c = GetParam();
  GraspBenchOptions o;
  o.tasks = c.task + 1;
  o.seed = 1;
  if (!c.perturbed) o.sigma_t_m = 0, o.sigma_r_rad = 0;
  o.urdf_path = SHELLY_URDF;
  const GraspTaskSpec s = MakeGraspTasks(o).at(static_cast<size_t>(c.task));
  TaskSpec t = ToTaskSpec(s, o);
  t.commands.resize(1);  // look only
  ASSERT_EQ(t.commands[0].type, TaskCommandType::kLook);
  RunOptions ro;
  ro.default_urdf = SHELLY_URDF;
  const TaskResult r = RunTask(t, ro);
  ASSERT_EQ(r.steps.size(), 1u);
  const StepReport& look = r.steps[0];
  EXPECT_GE(look.look_views, 3) << "the table's three views (and the mug's when needed)";
  const std::string fail = ExpectedFailure(c);
  if (!fail.empty()) {
    EXPECT_EQ(look.status, StepStatus::kPerceptionFailed);
    EXPECT_NE(look.message.find(fail), std::string::npos) << look.message;
    return;
  }
  ASSERT_EQ(look.status, StepStatus::kOk) << look.message;
  const double centre_error_m = (look.mug_center_W - s.mug_center_W).norm();
  const double handle_error_rad =
      std::abs(std::remainder(look.handle_direction_rad - s.handle_direction_rad, 2 * M_PI));
  EXPECT_LE(centre_error_m, c.perturbed ? 0.060 : 0.002);
  // In the bench's world a look that passed on the fused views keeps their handle: up to 15.6
  // deg off (task 17; the smeared wall moves the axis), where the mug's single view measured
  // 3.2 deg at most (a gap: see the runner's MugViews).
  EXPECT_LE(handle_error_rad, (c.perturbed ? 16.0 : 3.0) * M_PI / 180);
}

std::vector<LookCase> Cases(bool perturbed) {
  std::vector<LookCase> v;
  for (int k = 0; k < 20; ++k) v.push_back({k, perturbed});
  v.push_back({38, perturbed});  // the other near mug (task 2's case)
  return v;
}

std::string Name(const ::testing::TestParamInfo<LookCase>& info) {
  return "task" + std::to_string(info.param.task);
}

INSTANTIATE_TEST_SUITE_P(WorldIsModel, LookOnBenchScenes, ::testing::ValuesIn(Cases(false)), Name);
INSTANTIATE_TEST_SUITE_P(BenchWorld, LookOnBenchScenes, ::testing::ValuesIn(Cases(true)), Name);

}  // namespace
}  // namespace shelly::executor::bench
