// The servo view's fallback (the runner's ServoViewFallback / FallbackViewHead, grasp_task.cpp):
// when the servo at the pre-grasp ends out_of_target_view (the view's head pose never saw the
// tag), the view is measured again from a head pose the model sees the tag from clear of the
// robot, and the servo runs again there.
// - GraspCandidateFinder::ViewFrom at the pose ViewAt centres gives ViewAt's fields (seeded arm
//   configurations), and its occluder ring only shrinks with a larger ring (a nearer occluder is
//   found by both);
// - bench grasp seed 1 task 35 and seed 2 task 12 (default noise), which failed
//   `grasp: servo_failed (out_of_target_view)`: the view's pose lay past the head's limits at
//   (1, 1), where the world's right shoulder hid the tag's white margin or part of the tag. The
//   world camera at (1, 1) with the arm where the first pre-grasp servo left it detects no hand
//   tag (the independent check: the simulator's render of the world robot) and detects one from
//   the fallback's pose; the grasp step then succeeds with the servo converged, the servo error
//   (truth) within the 1 mm / 0.01 rad, the grasp error within its 3 mm, and nothing
//   touched.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "bench_task.h"
#include "grasp_bench.h"
#include "grasp_bench_audit.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_candidates.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/executor/sim_world.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/random.h"
#include "shelly/perception/fiducials.h"
#include "shelly_paths.h"

namespace shelly::executor::bench {
namespace {

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}

TEST(GraspServoView, ViewFromAtTheCentredPoseIsViewAt) {
  GraspCandidateFinder finder(Model(), GraspOptions());
  const ik::KinematicChain arm(Model(), "base_link", "grasp_frame");
  ik::SplitMix64 rng(11);
  int visible = 0, occluded_near = 0;
  for (int k = 0; k < 200; ++k) {
    Eigen::VectorXd q = arm.home();
    rng.FillWithin(arm.lower_limits(), arm.upper_limits(), &q);
    const GraspCandidate v = finder.ViewAt(q);
    const Eigen::Vector2d h(v.head_yaw_rad, v.head_pitch_rad);
    const GraspCandidate w = finder.ViewFrom(q, h, v.tag);
    EXPECT_EQ(w.tag, v.tag);
    EXPECT_FALSE(w.head_centred);
    EXPECT_EQ(w.head_yaw_rad, v.head_yaw_rad);
    EXPECT_EQ(w.head_pitch_rad, v.head_pitch_rad);
    EXPECT_LT((w.X_BC.matrix() - v.X_BC.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_EQ(w.tag_in_image, v.tag_in_image) << k;
    EXPECT_EQ(w.visible_fraction, v.visible_fraction) << k;
    EXPECT_NEAR(w.view_angle_rad, v.view_angle_rad, 1e-12);
    EXPECT_TRUE(std::isinf(w.occluder_px)) << "no ring, no occluder measured";
    visible += finder.TagVisible(w);
    // The ring: a nearer occluder is found by a wider ring too; none within 20 px means the
    // 60 px ring's nearest is beyond 20 px.
    const GraspCandidate r20 = finder.ViewFrom(q, h, v.tag, 0.080, 20.0);
    const GraspCandidate r60 = finder.ViewFrom(q, h, v.tag, 0.080, 60.0);
    if (!r20.tag_in_image || r20.view_angle_rad >= 0.5 * M_PI) continue;
    if (std::isfinite(r20.occluder_px)) {
      EXPECT_EQ(r60.occluder_px, r20.occluder_px) << k;
      ++occluded_near;
    } else if (std::isfinite(r60.occluder_px)) {
      EXPECT_GT(r60.occluder_px, 20.0 - 1.5) << k;  // (pixel centres vs the square's edges)
    }
    // The 80 mm square (the plate's margin) is unhidden no more than the 70 mm tag.
    EXPECT_LE(r60.visible_fraction, 1.0);
  }
  EXPECT_GT(visible, 10);
  std::printf("200 configurations: %d with the tag visible, %d with an occluder within 20 px\n",
              visible, occluded_near);
  EXPECT_THROW(finder.ViewFrom(arm.home(), Eigen::Vector2d(0, 0), 2), std::invalid_argument);
  EXPECT_THROW(finder.ViewFrom(arm.home(), Eigen::Vector2d(NAN, 0), 0), std::invalid_argument);
  EXPECT_THROW(finder.ViewFrom(arm.home(), Eigen::Vector2d(0, 0), 0, -1.0), std::invalid_argument);
  EXPECT_THROW(finder.ViewFrom(arm.home(), Eigen::Vector2d(0, 0), 0, 0.08, -1.0),
               std::invalid_argument);
}

// The world camera at head (yaw, pitch) with the world arm as recorded at time t_s (the last
// state at or before it): the hand's tags it detects (ids).
std::vector<int> WorldTagsSeen(const GraspTaskSpec& s, const RunRecord& rec, double t_s,
                               double yaw, double pitch) {
  const auto [urdf, base] = WorldUrdfOf(s, SHELLY_URDF);
  ik::RobotModel world = ik::RobotModel::FromUrdfString(urdf, "world", base);
  SimScene scene;
  for (const auto& b : TableBoxes("table", s.region.table_center_xy, s.region.table_size_xy,
                                  s.region.table_top_m))
    scene.boxes.push_back(b);
  scene.mugs.push_back(MugOn("cup", s.mug_center_W.head<2>(), s.region.table_top_m,
                             s.handle_direction_rad, s.mug_radius_m, s.mug_height_m));
  SimWorldOptions so;
  so.robot.backlash_rad.clear();
  Eigen::VectorXd q = world.home_configuration();
  size_t row = 0;
  while (row + 1 < rec.t_s.size() && rec.t_s[row + 1] <= t_s) ++row;
  const Eigen::VectorXd& qw = rec.q_world.at(row);
  for (size_t k = 0; k < rec.joint_names.size(); ++k)
    for (int i = 0; i < world.num_positions(); ++i)
      if (world.movable_joint(i).name == rec.joint_names[k]) q[i] = qw[k];
  for (int i = 0; i < world.num_positions(); ++i) {
    if (world.movable_joint(i).name == "head_yaw_joint") q[i] = yaw;
    if (world.movable_joint(i).name == "head_pitch_joint") q[i] = pitch;
  }
  so.robot.initial_q = q;
  SimWorld w(std::move(world), scene, so);
  const perception::RgbdFrame f = w.Capture();
  std::vector<int> ids;
  for (const auto& d : perception::DetectTags(f.color_bgr, f.intrinsics)) ids.push_back(d.id);
  return ids;
}

using test::BenchCase;

class GraspServoViewOnBench : public ::testing::TestWithParam<BenchCase> {};

TEST_P(GraspServoViewOnBench, TheFallbackViewSeesTheTagAndTheServoConvergesThere) {
  const test::BenchTaskFile f = test::BenchTaskOf(GetParam());
  const GraspTaskSpec& s = f.spec;
  TaskSpec t = f.task;
  t.commands.resize(2);  // look, grasp
  ASSERT_EQ(t.commands[1].type, TaskCommandType::kGrasp);
  const TaskResult r = RunTask(t, test::BenchRunOptions());
  ASSERT_EQ(r.steps.size(), 2u);
  std::string head_event;
  double pregrasp_servo_end_s = -1;
  for (const auto& e : r.record.events) {
    if (e.kind == "servo_view_fallback" && e.detail.rfind("head (", 0) == 0) head_event = e.detail;
    if (e.kind == "servo_moves" && e.detail.rfind("servo at the pre-grasp:", 0) == 0 &&
        pregrasp_servo_end_s < 0)
      pregrasp_servo_end_s = e.t_s;
  }
  ASSERT_GT(pregrasp_servo_end_s, 0);
  std::printf("servo_view_fallback: %s\n", head_event.c_str());
  const StepReport& g = r.steps[1];
  EXPECT_EQ(g.status, StepStatus::kOk) << g.message;
  EXPECT_TRUE(g.servo_converged);
  EXPECT_GE(g.servo_error_m, 0);
  EXPECT_LE(g.servo_error_m, 0.001);
  EXPECT_GE(g.servo_error_rad, 0);
  EXPECT_LE(g.servo_error_rad, 0.01);
  // The handle re-measured with the arm at the pre-grasp still places the aim on the handle:
  // the true grasp frame within the 3 mm of the true handle.
  EXPECT_GE(g.grasp_error_m, 0);
  EXPECT_LE(g.grasp_error_m, 0.003);
  EXPECT_EQ(r.world_collisions, 0) << r.first_world_collision;
  // The fallback chose a pose other than the first view's (1, 1).
  double yaw = NAN, pitch = NAN;
  ASSERT_EQ(std::sscanf(head_event.c_str(), "head (%lf, %lf)", &yaw, &pitch), 2) << head_event;
  EXPECT_GT(std::hypot(yaw - 1.0, pitch - 1.0), 0.05);
  // The truth: from (1, 1) the world camera detects no hand tag; from the fallback's pose it
  // detects one (the arm where the first servo at the pre-grasp left it).
  const std::vector<int> at_first = WorldTagsSeen(s, r.record, pregrasp_servo_end_s, 1.0, 1.0);
  const std::vector<int> at_view = WorldTagsSeen(s, r.record, pregrasp_servo_end_s, yaw, pitch);
  auto has_hand_tag = [](const std::vector<int>& ids) {
    for (int id : ids)
      if (id == 25 || id == 26) return true;
    return false;
  };
  EXPECT_FALSE(has_hand_tag(at_first));
  EXPECT_TRUE(has_hand_tag(at_view));
}

INSTANTIATE_TEST_SUITE_P(DefaultNoise, GraspServoViewOnBench,
                         ::testing::Values(BenchCase{1, 35}, BenchCase{2, 12}), test::BenchCaseName);

}  // namespace
}  // namespace shelly::executor::bench
