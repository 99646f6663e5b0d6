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
#include <cstdio>
#include <string>
#include <vector>

#include "grasp_bench.h"
#include "grasp_bench_audit.h"
#include "grasp_bench_refusal.h"
#include "grasp_bench_runner.h"
#include "shelly_paths.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/executor/sim_world.h"
#include "shelly/perception/mug.h"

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
  // The look then searches every direction of the bar no view saw for a grasp; on these tasks
  // none has one, and the task is refused (not_graspable), which the truth confirms below.
  if (c.task == 1 || c.task == 5 || (c.task == 8 && !c.perturbed))
    return "not graspable: the mug's handle is hidden: its outer bar";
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
    const bool refused = fail.rfind("not graspable", 0) == 0;
    EXPECT_EQ(look.status, refused ? StepStatus::kNotGraspable : StepStatus::kPerceptionFailed);
    EXPECT_NE(look.message.find(fail), std::string::npos) << look.message;
    if (refused) {
      EXPECT_GT(look.candidates, 0) << "the hidden directions' candidates were searched";
      // The truth agrees: the runner's search on the true mug and table finds no grasp either.
      const RefusalCheck truth = CheckRefusal(s, SHELLY_URDF, test::ShippedAcmPath());
      EXPECT_EQ(truth.runner_feasible, 0) << truth.runner_reason;
    }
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

// What the true scene shows of a task's handle over the head's limits: the world robot (the
// bench's first draw for the task, WorldUrdfOf) with the head on a grid x grid over its limits
// (the extremes included), the table and the mug rendered (SimWorld, the true camera), the
// noiseless depth and labels; the pixels of the handle whose surface point lies on its outer
// bar (the one the fingers close on) between the top and bottom bars.
struct HandleSight {
  int max_bar_px = 0;         ///< the most outer-bar pixels one pose shows (noiseless render)
  int max_bar_kept_px = 0;    ///< the same, kept by the camera's noise model (depth > 0)
  int max_face_kept_px = 0;   ///< the outer bar's outward face (within 1 mm of it), kept
  int max_handle_px = 0;      ///< the most handle pixels (any bar) one pose shows
  int poses_in_view = 0;      ///< poses with the outer bar's box projecting into the image
  double yaw = 0, pitch = 0;  ///< the pose of max_bar_px (rad)
};

HandleSight SightOfHandle(const GraspTaskSpec& s, int grid) {
  const auto [urdf, base] = WorldUrdfOf(s, SHELLY_URDF);
  ik::RobotModel world = ik::RobotModel::FromUrdfString(urdf, "world", base);
  SimScene scene;
  for (const auto& b : TableBoxes("table", s.region.table_center_xy, s.region.table_size_xy,
                                  s.region.table_top_m))
    scene.boxes.push_back(b);
  scene.mugs.push_back(MugOn("cup", s.mug_center_W.head<2>(), s.region.table_top_m,
                             s.handle_direction_rad, s.mug_radius_m, s.mug_height_m));
  SimWorldOptions o;
  SimWorld w(std::move(world), scene, o);
  const perception::Intrinsics& K = o.true_intrinsics;
  const double r = s.mug_radius_m, h = s.mug_height_m, bar = perception::kHandleBarM;
  const double z_hi = 0.5 * h - perception::kHandleTopBelowRimM - bar;
  const double z_lo = -0.5 * h + perception::kHandleBottomAboveBaseM + bar;
  const double x_in = r + perception::kHandleReachM - bar - 0.0005;
  const Eigen::Isometry3d X_WM = Eigen::Translation3d(s.mug_center_W) *
                                 Eigen::AngleAxisd(s.handle_direction_rad, Eigen::Vector3d::UnitZ());
  const auto& hm = w.head_motors();
  HandleSight out;
  for (int i = 0; i <= grid; ++i)
    for (int j = 0; j <= grid; ++j) {
      Eigen::VectorXd target(2), speed(2);
      target << hm[0].min_position_rad + (hm[0].max_position_rad - hm[0].min_position_rad) * i / grid,
          hm[1].min_position_rad + (hm[1].max_position_rad - hm[1].min_position_rad) * j / grid;
      speed << hm[0].max_velocity_rad_s, hm[1].max_velocity_rad_s;
      w.SetHeadPositions(target, speed);
      for (int k = 0; k < 1000; ++k) {
        std::vector<MotorState> st;
        w.HeadStates(&st);
        if (!st[0].moving && !st[1].moving) break;
        w.arm().Advance(0.01);
      }
      // The window around the outer bar's box (with the bar's ends: 4 px margin).
      const Eigen::Isometry3d X_CW = w.TrueCameraPose().inverse();
      double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
      bool behind = false;
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d p_M(c & 1 ? r + perception::kHandleReachM : x_in,
                                  (c & 2 ? 0.5 : -0.5) * bar, c & 4 ? z_hi + bar : z_lo - bar);
        const Eigen::Vector3d p_C = X_CW * (X_WM * p_M);
        if (p_C.z() < 0.05) behind = true;
        const Eigen::Vector2d px = K.Project(p_C);
        u0 = std::min(u0, px.x()), u1 = std::max(u1, px.x());
        v0 = std::min(v0, px.y()), v1 = std::max(v1, px.y());
      }
      const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(u0) - 4, static_cast<int>(v0) - 4),
                                    cv::Point(static_cast<int>(u1) + 5, static_cast<int>(v1) + 5)) &
                           cv::Rect(0, 0, K.width, K.height);
      if (behind || roi.area() == 0) continue;
      ++out.poses_in_view;
      const perception::RgbdFrame f = w.Capture(roi);
      const CaptureTruth& t = w.last_capture_truth();
      const Eigen::Isometry3d X_MC = X_WM.inverse() * t.X_WC;
      int bar_px = 0, bar_kept = 0, face_kept = 0, handle_px = 0;
      for (int v = 0; v < t.label.rows; ++v)
        for (int u = 0; u < t.label.cols; ++u) {
          if (t.label.at<int>(v, u) != kSceneLabelMugBase + 1) continue;
          const double d = t.clean_depth_m.at<float>(v, u);
          if (!(d > 0)) continue;
          ++handle_px;
          const Eigen::Vector3d p_M =
              X_MC * Eigen::Vector3d((roi.x + u - K.cx) / K.fx * d, (roi.y + v - K.cy) / K.fy * d, d);
          if (!(p_M.x() > x_in && p_M.z() > z_lo && p_M.z() < z_hi)) continue;
          ++bar_px;
          if (!(f.depth_m.at<float>(v, u) > 0)) continue;
          ++bar_kept;
          if (p_M.x() > r + perception::kHandleReachM - 0.001) ++face_kept;
        }
      out.max_handle_px = std::max(out.max_handle_px, handle_px);
      out.max_bar_kept_px = std::max(out.max_bar_kept_px, bar_kept);
      out.max_face_kept_px = std::max(out.max_face_kept_px, face_kept);
      if (bar_px > out.max_bar_px) out.max_bar_px = bar_px, out.yaw = target[0], out.pitch = target[1];
    }
  return out;
}

// The handles the look calls hidden from every head pose (bench seed 1 tasks 1, 5, 23, 36; its
// belief: HeadPoseSeeing's 13 x 13 grid, model FK, the believed cup), on the truth over a
// 13 x 13 grid of the head's limits (their extremes included), against two tasks whose handle
// the look finds (0, 3: the camera keeps 198 and 208 px of their outer bar at the best pose).
// Measured: tasks 1 and 5 are hidden (at most 1 px of the outer bar kept by the camera, 0 of its
// outward face); tasks 23 and 36 are all but hidden: from one pose each (yaw -0.83 / pitch 0.83,
// yaw -0.33 / pitch 0.67) the camera keeps a sliver of 25 and 26 px of the bar's flank (4 and 6
// px of its outward face), an eighth of what a handle in view shows, and the look's belief
// (three points of the outward face clear of the body by 2 mm) sees none.
TEST(HiddenHandles, NoHeadPoseOfTheLimitsSeesMoreThanASliverOfTheOuterBar) {
  GraspBenchOptions o;
  o.tasks = 40;
  o.seed = 1;
  o.urdf_path = SHELLY_URDF;
  const std::vector<GraspTaskSpec> specs = MakeGraspTasks(o);
  for (const int k : {1, 5, 23, 36, 0, 3}) {
    const HandleSight h = SightOfHandle(specs.at(static_cast<size_t>(k)), 12);
    std::printf("task %d: outer bar at most %d px (yaw %.2f, pitch %.2f), %d kept by the camera, "
                "its outward face %d; the handle at most %d px; %d poses with the bar's box in "
                "view\n",
                k, h.max_bar_px, h.yaw, h.pitch, h.max_bar_kept_px, h.max_face_kept_px,
                h.max_handle_px, h.poses_in_view);
    EXPECT_GT(h.poses_in_view, 0) << k;
    if (k == 0 || k == 3) {
      EXPECT_GE(h.max_bar_kept_px, 150) << k;
    } else if (k == 1 || k == 5) {
      EXPECT_LE(h.max_bar_kept_px, 1) << k;
      EXPECT_EQ(h.max_face_kept_px, 0) << k;
    } else {
      EXPECT_LE(h.max_bar_kept_px, 30) << k;
      EXPECT_LE(h.max_face_kept_px, 10) << k;
    }
  }
}

}  // namespace
}  // namespace shelly::executor::bench
