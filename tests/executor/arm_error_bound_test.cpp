// ArmErrorBoundM (grasp_task.h), the observe-first trigger's bound on how far the world's hand
// stands from the model's relative to the perceived mug before any observation, against the
// truth of seeded perturbed worlds at the default noise (3 mm / 0.01 rad per transform: the
// default task's and the bench's) at the grasp finder's pre-grasp configurations (label
// executor).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <vector>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/executor/grasp_candidates.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/executor/visual_servo.h"
#include "shelly_paths.h"
#include "random.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The mug on the 0.70 m table (top 0.60 x 0.80 m centred at (0.55, -0.15)), its handle at
// handle_rad; as the grasp finder's tests build it.
PerceivedMug MugAt(double x, double y, double handle_rad) {
  PerceivedMug m;
  m.radius_m = 0.04;
  m.height_m = 0.10;
  m.center_B = Eigen::Vector3d(x, y, 0.70 + 0.5 * m.height_m);
  m.handle_direction_rad = handle_rad;
  m.handle_grasp_point_B =
      m.center_B + (m.radius_m + 0.5 * m.handle_reach_m) * m.HandleDirection_B() +
      Eigen::Vector3d(0, 0, 0.5 * (m.handle_bottom_above_base_m - m.handle_top_below_rim_m));
  return m;
}

// The pre-grasp configurations the finder gives for `mug` on the model (the tag's visibility
// not required: more configurations; the runner's body margin kept).
std::vector<Eigen::VectorXd> PreGrasps(const ik::RobotModel& model, const PerceivedMug& mug) {
  collision::World world;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.55, -0.15, 0.70 - 0.015);
  world.AddBox("table", Eigen::Vector3d(0.60, 0.80, 0.03), X);
  AddMugToWorld(mug, &world);
  const collision::CollisionChecker checker(
      model, std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model)),
      collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model), &world);
  GraspOptions o;
  o.require_visible_tag = false;
  o.body_margin_m = 0.005;
  const GraspCandidatesResult r = GraspCandidateFinder(model, o).Find(mug, checker);
  std::vector<Eigen::VectorXd> q;
  for (const GraspCandidate& c : r.candidates) q.push_back(c.q_pregrasp);
  return q;
}

// For every world seed 1..200 (PerturbUrdf at 3 mm / 0.01 rad) and every pre-grasp q of 16
// mugs: the world camera at the look's head pose (the model's PointHeadAt the mug) saw the true
// mug where the model's camera places the perceived one (perception itself exact), so
// c_true = X_BC_world(h) X_BC_model(h)^-1 c_perceived; the world's arm outputs are q plus the
// play the observer cannot know (the world's bands a seeded 0.5-1.5 of the assumed nominal
// ones, each joint's gears on a seeded side: output - belief = side (assumed - true) / 2). The
// error is |(FK_world(q + play) - c_true) - (FK_model(q) - c_perceived)|; ArmErrorBoundM at q
// (the nominal bands, that head pose, the perceived mug) must not be below it.
TEST(ArmErrorBound, IsNeverBelowTheWorldHandsErrorRelativeToThePerceivedMugAtPreGrasps) {
  const ik::RobotModel model = fixtures::Model();
  const ik::KinematicChain arm(model, "base_link", "grasp_frame");
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  const std::map<std::string, double> nominal = DefaultBacklash();
  Eigen::VectorXd band = Eigen::VectorXd::Zero(arm.num_joints());
  for (int j = 0; j < arm.num_joints(); ++j) {
    const auto it = nominal.find(arm.joint_names()[j]);
    if (it != nominal.end()) band[j] = it->second;
  }
  ASSERT_GT(band.maxCoeff(), 0.05);  // the Faulhaber joints' 0.059 rad found by name
  struct Case {
    PerceivedMug mug;
    Eigen::Vector2d head_q;
    std::vector<Eigen::VectorXd> q;
  };
  std::vector<Case> cases;
  // The default task's mug, then mugs drawn as the bench draws them (centre x 0.25-0.65 m,
  // y -0.45-0.05 m, the handle uniform over the circle).
  test::Rng mug_rng(5);
  for (int k = 0; k < 16; ++k) {
    Case c;
    c.mug = k == 0 ? MugAt(0.51, -0.37, 2.88)
                   : MugAt(mug_rng.Uniform(0.25, 0.65), mug_rng.Uniform(-0.45, 0.05),
                           mug_rng.Uniform(-kPi, kPi));
    c.head_q = PointHeadAt(model, c.mug.center_B).head_q;
    c.q = PreGrasps(model, c.mug);
    cases.push_back(c);
  }
  int configurations = 0;
  for (const Case& c : cases) configurations += static_cast<int>(c.q.size());
  ASSERT_GE(configurations, 12);
  int samples = 0, exceeded = 0;
  double worst_ratio = 0, worst_kin_ratio = 0, sum_ratio = 0, worst_error = 0, least_bound = 1e9;
  std::vector<double> ratios;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const ik::RobotModel world = fixtures::PerturbedWorld(0.003, 0.01, seed);
    const ik::KinematicChain arm_w(world, "base_link", "grasp_frame");
    const ik::KinematicChain head_w(world, "base_link", "rgbd_optical_frame");
    test::Rng rng(1000 + seed);
    const double scale = rng.Uniform(0.5, 1.5);
    for (const Case& c : cases) {
      const Eigen::Isometry3d X_m = head.TipPose(c.head_q), X_w = head_w.TipPose(c.head_q);
      const Eigen::Vector3d c_true = X_w * (X_m.inverse() * c.mug.center_B);
      for (const Eigen::VectorXd& q : c.q) {
        Eigen::VectorXd play(q.size());
        for (int j = 0; j < q.size(); ++j)
          play[j] = (rng.Uniform(0, 1) < 0.5 ? -1.0 : 1.0) * 0.5 * (band[j] - scale * band[j]);
        const Eigen::Vector3d rel_model = arm.TipPose(q).translation() - c.mug.center_B;
        const double error = ((arm_w.TipPose(q + play).translation() - c_true) - rel_model).norm();
        const double kin = ((arm_w.TipPose(q).translation() - c_true) - rel_model).norm();
        const double bound = ArmErrorBoundM(model, arm, q, band, head, c.head_q, c.mug.center_B, 0.003,
                                            0.01, SigmaReading::kPerTransform);
        const double sigma_part = ArmErrorBoundM(model, arm, q, Eigen::VectorXd::Zero(q.size()), head,
                                                 c.head_q, c.mug.center_B, 0.003, 0.01,
                                                 SigmaReading::kPerTransform);
        ++samples;
        exceeded += error > bound;
        worst_ratio = std::max(worst_ratio, error / bound);
        worst_kin_ratio = std::max(worst_kin_ratio, kin / sigma_part);
        sum_ratio += error / bound;
        worst_error = std::max(worst_error, error);
        least_bound = std::min(least_bound, bound);
        ratios.push_back(error / bound);
      }
    }
  }
  std::sort(ratios.begin(), ratios.end());
  std::printf("arm error bound: %d samples (%d configurations x 200 worlds): %d exceeded; error / "
              "bound worst %.3f, p99 %.3f, median %.3f, mean %.3f; without the play: worst %.3f of "
              "the sigma part; worst error %.1f mm, least bound %.1f mm\n",
              samples, configurations, exceeded, worst_ratio, ratios[ratios.size() * 99 / 100],
              ratios[ratios.size() / 2], sum_ratio / samples, worst_kin_ratio, 1e3 * worst_error,
              1e3 * least_bound);
  EXPECT_EQ(exceeded, 0);
  EXPECT_GT(worst_ratio, 0.3);  // not vacuous: the bound is not far above every error
}

}  // namespace
}  // namespace shelly::executor
