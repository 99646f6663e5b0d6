// The visual servo from perturbed worlds over the issue's grid of noise levels (sigma_t 0, 10,
// 25, 50 mm x sigma_r 0, 0.05, 0.13, 0.26 rad per perturbed transform, PerturbUrdf's reading),
// each world drawn as the runner draws it (DrawWorldRobot: redrawn while its home touches its
// body or the table), the default backlash. The start: the arm where the MODEL sees its tag
// (TagInView), the head aimed there; the target: the WORLD grasp frame at the arm's joints
// moved by up to +-0.03 rad (reachable by the world robot), measured by the true camera from
// that head pose. The TRUE servo error is read from the simulator's truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <utility>

#include "shelly/executor/sim_world.h"
#include "shelly/executor/visual_servo.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly_paths.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

struct Level {
  double sigma_t_m, sigma_r_rad;
};

struct Outcome {
  ServoStatus status = ServoStatus::kTagLost;
  int corrections = 0;
  double true_m = NAN, true_rad = NAN;
  int draws = 0;
  std::string message;
};

// Where the servo starts: where the MODEL shows its tag (the grid below), or where the WORLD
// robot shows its tag to the world camera (TagInView on the world model; what the calibrate
// step's search leaves the arm at when it has found the tag: at the issue's sigma the model's
// view and the world's are 0.2-0.6 m apart, so only a start the world confirms can be served).
enum class Start { kModelSeesTag, kWorldSeesTag };

// A start the world confirms, found on the truth (what a calibrate step's tag search would
// have to deliver): arm configurations drawn uniformly within the middle 80 % of each joint's
// range (seeded), kept when the WORLD's camera sees the world's tag (either tag; ShowsTag on
// the world model, the head aimed by the world). Model-chosen starts do not serve at this
// sigma: none of TagInView's 12 model poses (seeds 1-12) showed a tag in the worlds of seeds
// 1-3, and the worlds' IK toward those grasp poses failed within the limits on 9-12 of 12.
Eigen::VectorXd WorldSeesTag(const ik::RobotModel& model, const ik::RobotModel& world,
                             std::uint64_t seed) {
  const ik::KinematicChain arm(world, "base_link", "grasp_frame");
  ik::SplitMix64 rng(seed ^ 0x57A27ull);
  for (int attempt = 0; attempt < 20000; ++attempt) {
    Eigen::VectorXd q = world.home_configuration();
    for (int j = 0; j < arm.num_joints(); ++j) {
      const double lo = arm.lower_limits()[j], span = arm.upper_limits()[j] - lo;
      q[arm.model_q_indices()[j]] = rng.Uniform(lo + 0.1 * span, lo + 0.9 * span);
    }
    for (const bool second : {false, true}) {
      Eigen::VectorXd qs = q;
      if (ShowsTag(world, &qs, second) == 0) return qs;
    }
  }
  ADD_FAILURE() << "no start the world sees";
  return model.home_configuration();
}

Outcome RunServo(const Level& level, std::uint64_t seed, Start start = Start::kModelSeesTag,
                 const ServoOptions& options = {}) {
  const ik::RobotModel model = Model();
  const SimScene scene = TableAndMug();
  collision::World truth;
  AddSceneObjects(scene, &truth);
  WorldDrawOptions d;
  d.perturbation.sigma_t_m = level.sigma_t_m;
  d.perturbation.sigma_r_rad = level.sigma_r_rad;
  d.perturbation.seed = seed;
  d.mesh_base_dir = UrdfDir();
  d.acm_path = test::ShippedAcmPath();
  d.scene = &truth;
  const WorldDraw draw = DrawWorldRobot(ReadFile(SHELLY_URDF), d);
  const Eigen::VectorXd q0 =
      start == Start::kModelSeesTag
          ? TagInView(model, seed)
          : WorldSeesTag(model,
                         ik::RobotModel::FromUrdfString(draw.perturbation.urdf, "world", UrdfDir()),
                         seed);
  SimWorldOptions so;
  so.noise_seed = seed;
  so.robot.initial_q = q0;
  SimWorld world(ik::RobotModel::FromUrdfString(draw.perturbation.urdf, "world", UrdfDir()), scene,
                 so);
  const int yaw = model.joint(model.joint_index("head_yaw_joint")).q_index;
  const int pitch = model.joint(model.joint_index("head_pitch_joint")).q_index;
  const Eigen::Vector2d h0(q0[yaw], q0[pitch]);
  // The target: the world's grasp frame at the start's joints moved by up to +-0.03 rad.
  Eigen::VectorXd q1 = q0;
  const ik::KinematicChain arm(model, "base_link", "grasp_frame");
  ik::SplitMix64 rng(seed ^ 0x5E7ull);
  for (int j = 0; j < arm.num_joints(); ++j) q1[arm.model_q_indices()[j]] += rng.Uniform(-0.03, 0.03);
  std::vector<Eigen::Isometry3d> X;
  world.world_model().ForwardKinematicsAllLinks(q1, &X);
  const Eigen::Isometry3d X_WGstar = X[world.world_model().link_index("grasp_frame")];
  const Eigen::Isometry3d X_WC = world.TrueCameraPose();
  const ServoTarget target = ServoTargetFromCamera(model, h0, X_WC.inverse() * X_WGstar);
  VisualServo servo(model, options);
  ServoState state;
  const ServoResult r = servo.Run(&world, target, &state);
  Outcome o;
  o.status = r.status;
  o.corrections = r.correction_moves;  // moves made from an observation (not the settle move)
  o.message = r.message;
  o.draws = draw.draws;
  // Every Jacobian step within its bounds (ServoOptions::jacobian_steps): no joint turned more
  // than jacobian_max_joint_rad, the model's grasp motion at most jacobian_max_step_m and twice
  // the observed error (rotation weighted by the IK's rotation_scale_m).
  const double L = ik::IkOptions().rotation_scale_m;
  for (const ServoCorrection& c : r.corrections) {
    std::printf("  observed %.3f mm %.4f rad%s\n", 1e3 * c.observed_error_m, c.observed_error_rad,
                c.jacobian_step ? " (then a Jacobian step)" : "");
    if (!c.jacobian_step) continue;
    EXPECT_LE(c.jacobian_joint_rad, options.jacobian_max_joint_rad + 1e-12);
    EXPECT_LE(c.jacobian_motion_m, options.jacobian_max_step_m + 1e-9);
    EXPECT_LE(c.jacobian_motion_m,
              2 * std::hypot(c.observed_error_m, L * c.observed_error_rad) + 1e-9);
  }
  const Eigen::Isometry3d X_true = world.TrueLinkPose("grasp_frame");
  o.true_m = (X_true.translation() - X_WGstar.translation()).norm();
  o.true_rad = Eigen::AngleAxisd(X_true.linear().transpose() * X_WGstar.linear()).angle();
  std::printf("sigma_t %.3f m sigma_r %.2f rad seed %llu (%d draws, start %s): %s, %d corrections, "
              "TRUE %.3f mm %.4f rad%s%s\n",
              level.sigma_t_m, level.sigma_r_rad, static_cast<unsigned long long>(seed), o.draws,
              start == Start::kModelSeesTag ? "model sees tag" : "world sees tag",
              ToString(o.status), o.corrections, 1e3 * o.true_m, o.true_rad,
              o.message.empty() ? "" : ": ", o.message.c_str());
  // A servo that says converged is within the goal of the truth (1 mm / 0.01 rad: it stops at
  // an observed 0.6 mm / 0.006 rad), on every case run here, whatever else it is asserted.
  if (o.status == ServoStatus::kConverged) {
    EXPECT_LE(o.true_m, 0.001) << "converged outside the goal";
    EXPECT_LE(o.true_rad, 0.01) << "converged outside the goal";
  }
  return o;
}

void ExpectMeetsGoal(const Level& level, std::uint64_t seed) {
  const Outcome o = RunServo(level, seed);
  ASSERT_EQ(o.status, ServoStatus::kConverged) << o.message;
  EXPECT_LE(o.corrections, 5);
  EXPECT_LE(o.true_m, 0.001);
  EXPECT_LE(o.true_rad, 0.01);
}

// Measured on the whole grid (seeds 1-3 each; TRUE error; session 6, this file's RunServo):
//   sigma_t 0 / 10 / 25 mm, sigma_r 0: all 9 converged in 3-5 corrections, <= 0.823 mm,
//     <= 0.0047 rad (asserted below);
//   sigma_r 0.05 rad: 3 of 3 at sigma_t 0 (<= 0.491 mm, 0.0050 rad, 3-4 corrections); at
//     sigma_t 10 mm seeds 2, 3 (asserted) and seed 1 just outside: 1.148 mm / 0.0103 rad;
//   sigma_t 50 mm, sigma_r 0: seed 3 meets it (asserted); seed 2 ik_failed (IK local minimum
//     for the aim) after 7 corrections at 48.3 mm;
//   sigma_r 0.26 rad (sigma_t 0 and 50 mm): every seed tag_lost with no correction: the head
//     search (25-26 frames) never sees either tag, the world's camera and hand being far from
//     where the model has them (simulated_shelly.h: camera 0.58-1.56 rad off at home).
// Session 7 (s7-servo):
// - The false "converged" (sigma_t 50 mm seed 1 at a TRUE 43.5 mm, sigma_r 0.13 seed 2 at
//   42.7 mm): the tag was not seen from the target's head pose h0 (the world's camera there
//   does not see the world's hand at the target), the head search found it elsewhere and the
//   servo stopped on an observation from there, where the model's camera errors do not cancel
//   against the target's (measured from h0). Now within the tolerance counts only as seen from
//   h0, every observation looks from h0 first, and within the tolerance from elsewhere alone is
//   kOutOfTargetView: sigma_r 0.13 seed 2 ends so (TRUE 41.7 mm), sigma_t 50 mm seed 1 ends
//   max_corrections (8 corrections from the searched pose, TRUE 42.6 mm). RunServo asserts on
//   every case that converged means within the goal.
// - The tag's pose from the depth's plane over the whole detected square and the corners met
//   with it (RefineTagPoseWithDepth) instead of PnP's tilt turned onto a plane over a square of
//   0.7 x the side: sigma_t 25 mm seed 1, which stopped at a TRUE 0.811 mm / 0.0127 rad, ends
//   0.321 mm / 0.0015 rad; sigma_t 50 mm seed 3 (was 0.0100022 rad) 0.272 mm / 0.0012 rad;
//   sigma_r 0.13 seed 1 (was max_corrections at 11.0 mm / 0.126 rad) converges at 0.518 mm /
//   0.0016 rad. All three asserted again / now.
TEST(ServoSigmaTest, MeetsTheGoalWithoutModelError) {
  for (const std::uint64_t seed : {1, 2, 3}) ExpectMeetsGoal({0.0, 0.0}, seed);
}
TEST(ServoSigmaTest, MeetsTheGoalAtSigmaT10mm) {
  for (const std::uint64_t seed : {1, 2, 3}) ExpectMeetsGoal({0.01, 0.0}, seed);
}
TEST(ServoSigmaTest, MeetsTheGoalAtSigmaT25mm) {
  for (const std::uint64_t seed : {1, 2, 3}) ExpectMeetsGoal({0.025, 0.0}, seed);
}
TEST(ServoSigmaTest, MeetsTheGoalAtSigmaT50mmSeed3) { ExpectMeetsGoal({0.05, 0.0}, 3); }
TEST(ServoSigmaTest, MeetsTheGoalAtSigmaR013Seed1) { ExpectMeetsGoal({0.0, 0.13}, 1); }

// The tag not seen from the target's head pose, found by the head search elsewhere: the servo
// corrects from there but does not call it converged (sigma_r 0.13 seed 2 stopped "converged"
// at a TRUE 42.7 mm before): kOutOfTargetView, the true error far outside the goal.
TEST(ServoSigmaTest, WithinTheToleranceOnlyFromAnotherHeadPoseIsNotConverged) {
  const Outcome o = RunServo({0.0, 0.13}, 2);
  EXPECT_EQ(o.status, ServoStatus::kOutOfTargetView) << o.message;
  EXPECT_GT(o.true_m, 0.01);
  EXPECT_NE(o.message.find("not from the target's"), std::string::npos) << o.message;
}

TEST(ServoSigmaTest, MeetsTheGoalAtSigmaR005) {
  for (const std::uint64_t seed : {1, 2, 3}) ExpectMeetsGoal({0.0, 0.05}, seed);
  for (const std::uint64_t seed : {2, 3}) ExpectMeetsGoal({0.01, 0.05}, seed);
}

// At the issue's sigma the servo does not meet the goal: it finds no tag and says so, without
// moving the arm (no correction is made blind).
TEST(ServoSigmaTest, AtTheIssuesSigmaTheTagIsLostAndNothingMoves) {
  const Outcome o = RunServo({0.05, 0.26}, 1);
  EXPECT_EQ(o.status, ServoStatus::kTagLost) << o.message;
  EXPECT_EQ(o.corrections, 0);
  EXPECT_NE(o.message.find("not seen"), std::string::npos) << o.message;
}

// At the issue's sigma (50 mm / 0.26 rad on every perturbed transform) from a start the WORLD
// confirms (WorldSeesTag: the world camera sees the world's tag there, the head aimed at it),
// the servo on the uncalibrated model, with the Jacobian steps after the IK's first refusal
// (ServoOptions::jacobian_steps, the default). A KNOWN GAP, asserted as measured (25 December
// 16:20 UTC) so that a change shows. Before (session 14, every correction through the IK):
// seed 3 converged in 6 corrections, seeds 1, 2, 4, 6 ik_failed at a true 25.7, 33.0, 47.4,
// 31.3 mm (the aim D^-1 X_WG* beyond the model's reach within its limits). Now: seed 3 as
// before (the IK never refuses there: 6 corrections), seeds 2 and 6 converge in 8 and 7
// corrections (true 0.536 / 0.505 mm); seed 4 ends max_corrections with the true error within
// the goal (0.670 mm / 0.0041 rad) but observed above the tolerance; seed 1 ends
// max_corrections at a true 8.46 mm. The model's Jacobian turned by D is far from the world's
// at this sigma: the corrections contract the error by ~0.5 each, not to the noise in one.
// Seed 5's world showed no tag in 20 000 draws (left out). RunServo asserts on every case that
// converged means within the goal, and that every Jacobian step kept its bounds.
TEST(ServoSigmaTest, AtTheIssuesSigmaFromAStartTheWorldSees) {
  const Outcome o3 = RunServo({0.05, 0.26}, 3, Start::kWorldSeesTag);
  ASSERT_EQ(o3.status, ServoStatus::kConverged) << o3.message;
  EXPECT_LE(o3.true_m, 0.001);
  EXPECT_LE(o3.true_rad, 0.01);
  EXPECT_EQ(o3.corrections, 6);  // one more than the goal allows
  for (const auto& [seed, n] : {std::pair<std::uint64_t, int>{2, 8}, {6, 7}}) {
    const Outcome o = RunServo({0.05, 0.26}, seed, Start::kWorldSeesTag);
    EXPECT_EQ(o.status, ServoStatus::kConverged) << "seed " << seed << ": " << o.message;
    EXPECT_EQ(o.corrections, n) << "seed " << seed;  // more than the goal allows
  }
  const Outcome o4 = RunServo({0.05, 0.26}, 4, Start::kWorldSeesTag);
  EXPECT_EQ(o4.status, ServoStatus::kMaxCorrections) << o4.message;
  EXPECT_LE(o4.true_m, 0.001);
  EXPECT_LE(o4.true_rad, 0.01);
  const Outcome o1 = RunServo({0.05, 0.26}, 1, Start::kWorldSeesTag);
  EXPECT_EQ(o1.status, ServoStatus::kMaxCorrections) << o1.message;
  EXPECT_GT(o1.true_m, 0.001);
}

// The same with the Jacobian step from the second correction whatever the IK says
// (ServoOptions::jacobian_first_correction 1; not the default: at the default noise it failed
// bench seed 1 task 4's grasp servo, every overshoot refused there): seed 3 converges in 5
// corrections (the goal), seed 6 in 8, the others as with the default.
TEST(ServoSigmaTest, AtTheIssuesSigmaWithTheJacobianStepFromTheSecondCorrection) {
  ServoOptions so;
  so.jacobian_first_correction = 1;
  const Outcome o3 = RunServo({0.05, 0.26}, 3, Start::kWorldSeesTag, so);
  ASSERT_EQ(o3.status, ServoStatus::kConverged) << o3.message;
  EXPECT_LE(o3.true_m, 0.001);
  EXPECT_LE(o3.true_rad, 0.01);
  EXPECT_LE(o3.corrections, 5);
  for (const std::uint64_t seed : {2, 6}) {
    const Outcome o = RunServo({0.05, 0.26}, seed, Start::kWorldSeesTag, so);
    EXPECT_EQ(o.status, ServoStatus::kConverged) << "seed " << seed << ": " << o.message;
    EXPECT_EQ(o.corrections, 8) << "seed " << seed;  // three more than the goal allows
  }
  const Outcome o4 = RunServo({0.05, 0.26}, 4, Start::kWorldSeesTag, so);
  EXPECT_EQ(o4.status, ServoStatus::kMaxCorrections) << o4.message;
  EXPECT_LE(o4.true_m, 0.001);
  EXPECT_LE(o4.true_rad, 0.01);
  const Outcome o1 = RunServo({0.05, 0.26}, 1, Start::kWorldSeesTag, so);
  EXPECT_EQ(o1.status, ServoStatus::kMaxCorrections) << o1.message;
  EXPECT_GT(o1.true_m, 0.001);
}

}  // namespace
}  // namespace shelly::executor
