// The visual servo on simulated worlds: perturbed world robots at the thesis's noise levels,
// the default backlash, the hand's tag seen by the head camera; the target measured by the same
// camera. The TRUE servo error (world grasp frame vs the target) is read from the simulator's
// truth here, never by the servo.
#include "shelly/executor/visual_servo.h"

#include <gtest/gtest.h>


#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <thread>
#include <utility>

#include "shelly/executor/sim_world.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/perception/fiducials.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

struct Case {
  double sigma_t_m, sigma_r_rad;
  std::uint64_t seed;
  bool second_tag = false;  // start where the hand shows its second tag (TagInView)
  double backlash_scale = 1.0;  // the world's dead-bands: DefaultBacklash() times this
};

// A world perturbed by `c` (PerturbUrdf, default backlash), the arm where the MODEL sees its tag
// (TagInView), the head aimed there. A target of the servo: where the WORLD grasp frame is at
// the arm joints moved by up to +-0.03 rad (so the world robot can reach it), measured in the
// true camera frame from that head pose (a perfect measurement by the same camera; the
// target's own measurement error is perception's, not the servo's).
struct ServoScene {
  ik::RobotModel model = Model();
  Eigen::VectorXd q0;
  Eigen::Vector2d h0;
  std::unique_ptr<SimWorld> world;
  explicit ServoScene(const Case& c) {
    q0 = TagInView(model, c.seed, c.second_tag);
    const int yaw = model.joint(model.joint_index("head_yaw_joint")).q_index;
    const int pitch = model.joint(model.joint_index("head_pitch_joint")).q_index;
    h0 = Eigen::Vector2d(q0[yaw], q0[pitch]);
    SimWorldOptions so;
    so.noise_seed = c.seed;
    so.robot.initial_q = q0;
    for (auto& [joint, band] : so.robot.backlash_rad) band *= c.backlash_scale;
    world = std::make_unique<SimWorld>(PerturbedWorld(c.sigma_t_m, c.sigma_r_rad, c.seed),
                                       TableAndMug(), so);
  }
  // The true target (world frame) for joint offsets drawn from `seed`, and its measurement.
  std::pair<Eigen::Isometry3d, ServoTarget> Target(std::uint64_t seed) const {
    Eigen::VectorXd q1 = q0;
    const ik::KinematicChain arm(model, "base_link", "grasp_frame");
    ik::SplitMix64 rng(seed ^ 0x5E7ull);
    for (int j = 0; j < arm.num_joints(); ++j)
      q1[arm.model_q_indices()[j]] += rng.Uniform(-0.03, 0.03);
    std::vector<Eigen::Isometry3d> X;
    world->world_model().ForwardKinematicsAllLinks(q1, &X);
    const Eigen::Isometry3d X_WGstar = X[world->world_model().link_index("grasp_frame")];
    // Measured from h0 (the world's head is at h0 at the start: no head backlash).
    std::vector<Eigen::Isometry3d> Xh;
    Eigen::VectorXd qh = world->shelly().TrueConfiguration();
    world->world_model().ForwardKinematicsAllLinks(qh, &Xh);
    const Eigen::Isometry3d X_WC = Xh[world->world_model().link_index("rgbd_optical_frame")];
    return {X_WGstar, ServoTargetFromCamera(model, h0, X_WC.inverse() * X_WGstar)};
  }
  // True servo error now: the world grasp frame vs the true target.
  std::pair<double, double> TrueError(const Eigen::Isometry3d& X_WGstar) const {
    const Eigen::Isometry3d X = world->TrueLinkPose("grasp_frame");
    return {(X.translation() - X_WGstar.translation()).norm(),
            Eigen::AngleAxisd(X.linear().transpose() * X_WGstar.linear()).angle()};
  }
};

// The corrections (moves made from an observation): every move but the one learned or settle move,
// cross-checked against the servo's own count.
int Corrections(const ServoResult& r) {
  const int c = r.moves - (r.learned_move ? 1 : 0) - (r.settle_move ? 1 : 0);
  EXPECT_EQ(c, r.correction_moves);
  return c;
}

void Print(const Case& c, const ServoResult& r, std::pair<double, double> e) {
  double ik_s = 0, det_s = 0, cap_s = 0, overshoot_m = 0;
  for (const auto& k : r.corrections) {
    ik_s += k.ik_s;
    det_s += k.detect_s;
    cap_s += k.capture_s;
    overshoot_m = std::max(overshoot_m, k.overshoot_hand_m);
  }
  const int obs = static_cast<int>(r.corrections.size());
  std::printf(
      "sigma_t %.3f m sigma_r %.2f rad seed %llu: %s, %d corrections, %d captures (%d searches), "
      "observed %.3f mm %.4f rad, TRUE %.3f mm %.4f rad; compute %.1f ms (IK %.2f, detection %.1f: "
      "%.1f ms/observation), capture (rendering) %.1f ms/frame, largest overshoot %.1f mm\n",
      c.sigma_t_m, c.sigma_r_rad, static_cast<unsigned long long>(c.seed), ToString(r.status),
      Corrections(r), r.captures, r.tag_lost_observations,
      obs ? r.corrections.back().observed_error_m * 1e3 : NAN,
      obs ? r.corrections.back().observed_error_rad : NAN, e.first * 1e3, e.second,
      r.compute_s * 1e3, ik_s * 1e3, det_s * 1e3, obs ? (ik_s + det_s) * 1e3 / obs : 0.0,
      r.captures ? cap_s * 1e3 / r.captures : 0.0, overshoot_m * 1e3);
}

// The levels and seeds where the servo meets the goal (<= 5 corrections, true error <= 1 mm and
// <= 0.01 rad). Where it does not (measured; see the report in the commit): sigma_r = 0.26 rad
// (every seed tried: the world's tag is out of the head's reach or hidden at the start pose,
// kTagLost, or the aim leaves the model's reach, kIkFailed); sigma_t = 50 mm (seeds 1-3: IK
// failures, and seed 2 converges in the camera with a true 4.4 mm / 0.043 rad: the tag's
// orientation is biased at that pose); sigma_r = 0.05 rad with sigma_t = 20 mm seed 1 (true
// rotation 0.019 rad); seed 2 at sigma 0 (true 0.012 rad) and at sigma_t 5 mm (tag lost).
void ExpectMeetsGoal(const Case& c) {
  ServoScene s(c);
  const auto [X_WGstar, target] = s.Target(c.seed);
  VisualServo servo(s.model);
  ServoState state;
  const ServoResult r = servo.Run(s.world.get(), target, &state);
  const auto e = s.TrueError(X_WGstar);
  Print(c, r, e);
  ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
  EXPECT_LE(Corrections(r), 5);
  EXPECT_LE(r.corrections.back().observed_error_m, 0.001);
  EXPECT_LE(r.corrections.back().observed_error_rad, 0.01);
  EXPECT_LE(e.first, 0.001);
  EXPECT_LE(e.second, 0.01);
  EXPECT_EQ(state.targets_served, 1);
}

TEST(VisualServoTest, MeetsTheGoalWithoutModelError) {
  for (const std::uint64_t seed : {1, 3}) ExpectMeetsGoal({0.0, 0.0, seed});
}
TEST(VisualServoTest, MeetsTheGoalAtSigmaT5mm) {
  for (const std::uint64_t seed : {1, 3}) ExpectMeetsGoal({0.005, 0.0, seed});
}
TEST(VisualServoTest, MeetsTheGoalAtSigmaT20mm) {
  for (const std::uint64_t seed : {1, 2, 3}) ExpectMeetsGoal({0.02, 0.0, seed});
}
TEST(VisualServoTest, MeetsTheGoalAtSigmaR005) {
  for (const std::uint64_t seed : {1, 3}) ExpectMeetsGoal({0.0, 0.05, seed});
  for (const std::uint64_t seed : {1, 3}) ExpectMeetsGoal({0.005, 0.05, seed});
  ExpectMeetsGoal({0.02, 0.05, 3});
}

TEST(VisualServoTest, HiddenPlateIsTagLostAfterTheHeadSearch) {
  const Case c{0.005, 0.0, 1};
  ServoScene s(c);
  s.world->SetLinkHidden("hand_tag_plate", true);
  const auto [X_WGstar, target] = s.Target(c.seed);
  ServoOptions o;  // a short search (the default's 24 poses cost seconds of rendering here)
  o.search_offsets_rad = {{0.3, 0}, {-0.3, 0}, {0, 0.25}, {0, -0.25}};
  VisualServo servo(s.model, o);
  ServoState state;
  const ServoResult r = servo.Run(s.world.get(), target, &state);
  EXPECT_EQ(r.status, ServoStatus::kTagLost);
  EXPECT_TRUE(r.settle_move);  // the gears put on their sides before the first observation
  EXPECT_EQ(r.moves, 1);
  EXPECT_EQ(r.correction_moves, 0);
  EXPECT_EQ(r.tag_lost_observations, 1);
  // The window, the whole frame, then one frame per distinct head pose of the search.
  EXPECT_GE(r.captures, 3);
  EXPECT_LE(r.captures, 2 + 4);
  ASSERT_EQ(r.corrections.size(), 1u);
  EXPECT_EQ(r.corrections[0].captures, r.captures);
  EXPECT_NE(r.message.find("not seen"), std::string::npos);
  EXPECT_EQ(state.targets_served, 0);
}

// The hand showing its -y side (grasp_frame +y down), where the first plate faces the floor:
// the servo observes tag 26 on the second plate (ServoOptions::more_tags' default) and meets the
// goal; knowing tag 25 alone it loses the tag.
TEST(VisualServoTest, ServoesOnTheSecondTagWhenTheFirstFacesAway) {
  const Case c{0.005, 0.0, 1, /*second_tag=*/true};
  {
    ServoScene s(c);
    const auto [X_WGstar, target] = s.Target(c.seed);
    VisualServo servo(s.model);
    ServoState state;
    const ServoResult r = servo.Run(s.world.get(), target, &state);
    const auto e = s.TrueError(X_WGstar);
    Print(c, r, e);
    ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
    for (const ServoCorrection& k : r.corrections) EXPECT_EQ(k.tag_id, 26);
    EXPECT_LE(Corrections(r), 5);
    EXPECT_LE(e.first, 0.001);
    EXPECT_LE(e.second, 0.01);
    // X_TG(26) is the model's hand_tag2 -> grasp_frame.
    std::vector<Eigen::Isometry3d> X;
    s.model.ForwardKinematicsAllLinks(s.model.home_configuration(), &X);
    const Eigen::Isometry3d X_TG =
        X[s.model.link_index("hand_tag2")].inverse() * X[s.model.link_index("grasp_frame")];
    EXPECT_TRUE(servo.X_TG(26).isApprox(X_TG, 1e-12));
    EXPECT_THROW(servo.X_TG(27), BackendError);
  }
  {
    ServoScene s(c);
    const auto [X_WGstar, target] = s.Target(c.seed);
    ServoOptions o;
    o.more_tags.clear();
    o.search_offsets_rad = {{0.3, 0}, {-0.3, 0}};  // a short search: the tag is not there
    ServoState state;
    const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
    EXPECT_EQ(r.status, ServoStatus::kTagLost);
    EXPECT_NE(r.message.find("tag 25 not seen"), std::string::npos) << r.message;
  }
}

TEST(VisualServoTest, SameSeedSameResult) {
  const Case c{0.02, 0.0, 1};
  ServoResult r[2];
  Eigen::Isometry3d X_end[2];
  for (int k = 0; k < 2; ++k) {
    ServoScene s(c);
    const auto [X_WGstar, target] = s.Target(c.seed);
    ServoState state;
    r[k] = VisualServo(s.model).Run(s.world.get(), target, &state);
    X_end[k] = s.world->TrueLinkPose("grasp_frame");
  }
  EXPECT_EQ(r[0].status, r[1].status);
  EXPECT_EQ(r[0].moves, r[1].moves);
  EXPECT_EQ(r[0].captures, r[1].captures);
  ASSERT_EQ(r[0].corrections.size(), r[1].corrections.size());
  for (size_t i = 0; i < r[0].corrections.size(); ++i) {
    EXPECT_EQ(r[0].corrections[i].observed_error_m, r[1].corrections[i].observed_error_m);
    EXPECT_EQ(r[0].corrections[i].observed_error_rad, r[1].corrections[i].observed_error_rad);
  }
  EXPECT_EQ(r[0].q_final, r[1].q_final);
  EXPECT_TRUE(X_end[0].isApprox(X_end[1], 0.0));
}

TEST(VisualServoTest, TheLearnedCorrectionStartsTheNextTargetCloser) {
  const Case c{0.02, 0.0, 3};
  ServoScene s(c);
  VisualServo servo(s.model);
  ServoState state;
  const auto [X1, t1] = s.Target(c.seed);
  ASSERT_EQ(servo.Run(s.world.get(), t1, &state).status, ServoStatus::kConverged);
  EXPECT_FALSE(state.D.isApprox(Eigen::Isometry3d::Identity(), 1e-3));
  // A second target nearby: with the learned D the arm moves first, so the first observation
  // is already close; without it, the first observation sees the model's whole error.
  const auto [X2, t2] = s.Target(c.seed + 100);
  ServoState fresh;
  ServoResult with, without;
  {
    ServoScene s2(c);  // the same world and start, with no learned correction
    without = VisualServo(s2.model).Run(s2.world.get(), s2.Target(c.seed + 100).second, &fresh);
  }
  with = servo.Run(s.world.get(), t2, &state);
  ASSERT_EQ(with.status, ServoStatus::kConverged) << with.message;
  EXPECT_TRUE(with.learned_move);
  EXPECT_FALSE(without.learned_move);
  EXPECT_EQ(state.targets_served, 2);
  ASSERT_FALSE(without.corrections.empty());
  std::printf("first observed error: with the learned correction %.3f mm, without %.3f mm\n",
              with.corrections[0].observed_error_m * 1e3,
              without.corrections[0].observed_error_m * 1e3);
  EXPECT_LT(with.corrections[0].observed_error_m, 0.2 * without.corrections[0].observed_error_m);
  const auto e = s.TrueError(X2);
  EXPECT_LE(e.first, 0.001);
  EXPECT_LE(e.second, 0.01);
}

TEST(VisualServoTest, PointHeadAtPutsThePointOnTheOpticalAxis) {
  const ik::RobotModel model = Model();
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.5, -0.2, 0.8), Eigen::Vector3d(0.4, 0.1, 1.0)}) {
    const HeadAim a = PointHeadAt(model, p);
    EXPECT_FALSE(a.at_limit);
    const Eigen::Vector3d p_C = head.TipPose(a.head_q).inverse() * p;
    EXPECT_GT(p_C.z(), 0);
    EXPECT_LT(std::hypot(p_C.x(), p_C.y()) / p_C.z(), 1e-6);
  }
  // Behind the robot: out of the head's reach, said so.
  EXPECT_TRUE(PointHeadAt(model, Eigen::Vector3d(-1.0, 0.5, 1.2)).at_limit);
}

TEST(VisualServoTest, BadOptionsAreRefused) {
  const ik::RobotModel model = Model();
  ServoOptions o;
  o.tolerance_m = 0;
  EXPECT_THROW(VisualServo(model, o), BackendError);
  o = ServoOptions();
  o.speed_fraction = 1.5;
  EXPECT_THROW(VisualServo(model, o), BackendError);
  o = ServoOptions();
  o.captures_per_observation = 0;
  EXPECT_THROW(VisualServo(model, o), BackendError);
  o = ServoOptions();
  o.grasp_link = "nowhere";
  EXPECT_THROW(VisualServo(model, o), ik::ModelError);
  o = ServoOptions();
  o.tag_link = "head_yaw_link";  // not rigid with the grasp frame
  EXPECT_THROW(VisualServo(model, o), BackendError);
  o = ServoOptions();
  o.more_tags = {{26, "head_yaw_link"}};  // a further tag not rigid with the grasp frame
  EXPECT_THROW(VisualServo(model, o), BackendError);
  o = ServoOptions();
  o.more_tags = {{25, "hand_tag2"}};  // tag 25 twice
  EXPECT_THROW(VisualServo(model, o), BackendError);
  o = ServoOptions();
  o.more_tags = {{26, "nowhere"}};
  EXPECT_THROW(VisualServo(model, o), ik::ModelError);
  // The Jacobian step's options, each named in the error.
  const std::pair<const char*, std::function<void(ServoOptions*)>> bad[] = {
      {"jacobian_first_correction", [](ServoOptions* x) { x->jacobian_first_correction = -2; }},
      {"jacobian_damping_m", [](ServoOptions* x) { x->jacobian_damping_m = -0.01; }},
      {"jacobian_max_joint_rad", [](ServoOptions* x) { x->jacobian_max_joint_rad = 0; }},
      {"jacobian_max_step_m", [](ServoOptions* x) { x->jacobian_max_step_m = NAN; }},
      {"jacobian_learn_min_m", [](ServoOptions* x) { x->jacobian_learn_min_m = -1; }},
      {"jacobian_learn_min_rad", [](ServoOptions* x) { x->jacobian_learn_min_rad = INFINITY; }}};
  for (const auto& [field, set] : bad) {
    o = ServoOptions();
    set(&o);
    try {
      VisualServo v(model, o);
      ADD_FAILURE() << field << " accepted";
    } catch (const BackendError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
}

// The world's dead-bands 1.5 times the nominal ones the servo assumes (the bench's widest draw):
// the overshoot (1.6 x the assumed band, ServoOptions::overshoot_band_factor) still crosses
// them, so the servo meets the goal. With the overshoot at the assumed band itself (factor 1)
// it does not cross them (the outputs stay inside the dead-band): a cross-check that the factor
// is what makes it work.
TEST(VisualServoTest, OvershootFromTheAssumedBandBeatsAWiderTrueBand) {
  for (const std::uint64_t seed : {1, 3}) ExpectMeetsGoal({0.005, 0.0, seed, false, 1.5});
  const Case c{0.005, 0.0, 1, false, 1.5};
  ServoScene s(c);
  const auto [X_WGstar, target] = s.Target(c.seed);
  ServoOptions o;
  o.overshoot_band_factor = 1.0;
  o.overshoot_min_rad = 0.0;
  ServoState state;
  const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
  // Truth: some arm joint's output is not at its motor - band/2 (not settled from below).
  const SimulatedShelly& w = s.world->shelly();
  std::vector<MotorState> st;
  s.world->shelly().States(&st);
  int off_side = 0;
  const std::map<std::string, double> bands = DefaultBacklash();
  for (int i = 0; i < 7; ++i) {
    const double b = 1.5 * bands.at(w.motors()[i].name);
    if (std::abs(w.output_rad(i) - (st[i].position_rad - 0.5 * b)) > 1e-6) ++off_side;
  }
  std::printf("factor 1: %s after %d corrections, %d joints off their side\n",
              ToString(r.status), r.correction_moves, off_side);
  EXPECT_GT(off_side, 0);
}

// Every joint arrives from the side ServoTarget::approach_dir names: after the servo, truth says
// each arm joint's output sits at motor - dir band / 2 (the dead-band's dir edge), so a further
// motion along dir moves the output at once; and the result says settled.
TEST(VisualServoTest, EveryJointEndsOnItsApproachSide) {
  const Case c{0.005, 0.0, 3};
  ServoScene s(c);
  auto [X_WGstar, target] = s.Target(c.seed);
  target.approach_dir = Eigen::VectorXd::Ones(7);
  ik::SplitMix64 rng(7);
  for (int j = 0; j < 7; ++j) target.approach_dir[j] = rng.Uniform(0, 1) < 0.5 ? -1.0 : 1.0;
  target.approach_dir[0] = -1.0, target.approach_dir[1] = 1.0;  // both sides for sure
  ServoState state;
  const ServoResult r = VisualServo(s.model).Run(s.world.get(), target, &state);
  const auto e = s.TrueError(X_WGstar);
  Print(c, r, e);
  ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
  EXPECT_TRUE(r.settle_move);
  EXPECT_TRUE(r.settled);
  EXPECT_LE(Corrections(r), 5);
  EXPECT_LE(e.first, 0.001);
  EXPECT_LE(e.second, 0.01);
  const SimulatedShelly& w = s.world->shelly();
  std::vector<MotorState> st;
  s.world->shelly().States(&st);
  const std::map<std::string, double> bands = DefaultBacklash();
  const ik::KinematicChain arm(s.model, "base_link", "grasp_frame");
  for (int j = 0; j < 7; ++j) {
    int i = 0;
    while (w.motors()[i].name != arm.joint_names()[j]) ++i;
    const double b = bands.at(w.motors()[i].name);
    EXPECT_NEAR(w.output_rad(i), st[i].position_rad - target.approach_dir[j] * 0.5 * b, 1e-9)
        << arm.joint_names()[j];
  }
  // A wrong approach_dir is refused before anything moves.
  ServoTarget bad = target;
  bad.approach_dir[2] = 0.5;
  EXPECT_THROW(VisualServo(s.model).Run(s.world.get(), bad, &state), BackendError);
  bad.approach_dir = Eigen::VectorXd::Ones(6);
  EXPECT_THROW(VisualServo(s.model).Run(s.world.get(), bad, &state), BackendError);
}

// The gears known settled (arm_settled): no settle move; the servo observes first and the
// first correction already moves toward the target (its error falls).
TEST(VisualServoTest, SettledArmObservesBeforeAnyMove) {
  const Case c{0.005, 0.0, 1};
  ServoScene s(c);
  const auto [X1, t1] = s.Target(c.seed);
  VisualServo servo(s.model);
  ServoState state;
  const ServoResult first = servo.Run(s.world.get(), t1, &state);
  ASSERT_EQ(first.status, ServoStatus::kConverged) << first.message;
  ASSERT_TRUE(first.settled);
  auto [X2, t2] = s.Target(c.seed + 7);
  t2.arm_settled = true;
  const ServoResult r = servo.Run(s.world.get(), t2, &state);
  ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
  EXPECT_FALSE(r.settle_move);
  EXPECT_EQ(r.moves, Corrections(r) + (r.learned_move ? 1 : 0));
  const auto e = s.TrueError(X2);
  EXPECT_LE(e.first, 0.001);
  EXPECT_LE(e.second, 0.01);
}


// RefineTagPoseWithDepth against the truth on seeded frames (world = model, the hand where the
// model shows its tag, TagInView; tag 26 on every third seed): measured on seeds 1-12, one to
// three frames each (36 frames): rotation error mean 0.0023 rad, max 0.0056 (PnP alone: mean
// 0.0024, max 0.0047; the earlier refinement, PnP's tilt turned onto a plane over 0.7 x the
// side: mean 0.0027, max 0.0060), position max 0.27 mm (PnP alone 0.94 mm). Its gain is at
// oblique views (servo_sigma_test's end poses, the plate 64-74 deg from the ray: e.g. sigma_t
// 25 mm seed 1 stopped at a TRUE 0.0127 rad with the earlier one, 0.0015 rad with this).
// Asserted on seeds 1-4, frame 0 (measured: 0.0011, 0.0056, 0.0011, 0.0035 rad; 0.06-0.15
// mm). Its refusals: no depth, and a depth whose plane puts the corners on a square 20 % too
// large, leave PnP's pose as it is.
TEST(VisualServoTest, TheTagPoseFromTheDepthPlaneIsWithinItsMeasuredBounds) {
  const ik::RobotModel model = Model();
  perception::TagDetector detector{perception::TagDetectorOptions()};
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const bool second = seed % 3 == 0;
    const Eigen::VectorXd q0 = TagInView(model, seed, second);
    const int tag_id = second ? 26 : 25;
    SimWorldOptions so;
    so.noise_seed = seed;
    so.robot.initial_q = q0;
    SimWorld world(Model(), TableAndMug(), so);
    const Eigen::Isometry3d X_CT_true =
        world.TrueCameraPose().inverse() * world.TrueLinkPose(second ? "hand_tag2" : "hand_tag");
    const perception::RgbdFrame f = world.Capture();
    int seen = 0;
    for (const perception::TagDetection& d : detector.Detect(f.color_bgr, f.intrinsics)) {
      if (d.id != tag_id) continue;
      ++seen;
      Eigen::Isometry3d X = d.X_CT;
      const TagDepthRefinement tr = RefineTagPoseWithDepth(d, f.depth_m, f.intrinsics, &X);
      const double rad = Eigen::AngleAxisd(X.linear().transpose() * X_CT_true.linear()).angle();
      const double m = (X.translation() - X_CT_true.translation()).norm();
      std::printf("seed %llu: %d px, plane RMS %.2f mm, side %.2f mm: %.4f rad, %.3f mm\n",
                  static_cast<unsigned long long>(seed), tr.pixels, 1e3 * tr.plane_rms_m,
                  1e3 * tr.side_m, rad, 1e3 * m);
      EXPECT_TRUE(tr.refined);
      EXPECT_GE(tr.pixels, 1000);
      EXPECT_NEAR(tr.side_m, 0.070, 0.001);
      EXPECT_LE(rad, 0.006);
      EXPECT_LE(m, 0.0003);
      // No depth: PnP's pose is left as it is.
      Eigen::Isometry3d Y = d.X_CT;
      const cv::Mat none = cv::Mat::zeros(f.depth_m.size(), CV_32FC1);
      EXPECT_FALSE(RefineTagPoseWithDepth(d, none, f.intrinsics, &Y).refined);
      EXPECT_TRUE(Y.isApprox(d.X_CT, 0.0));
      // A depth 20 % too far everywhere: the corners fall on a square 20 % too large, refused.
      const cv::Mat far = f.depth_m * 1.2;
      const TagDepthRefinement wrong = RefineTagPoseWithDepth(d, far, f.intrinsics, &Y);
      EXPECT_FALSE(wrong.refined);
      EXPECT_NEAR(wrong.side_m, 1.2 * 0.070, 0.002);
      EXPECT_TRUE(Y.isApprox(d.X_CT, 0.0));
    }
    EXPECT_EQ(seen, 1);
  }
}


// ServoOptions::max_compute_s counts CPU time of the calling thread, not wall clock: the motion
// check (ServoOptions::motion_valid, called inside the servo's own timed computing, in the
// settle move before the first observation) sleeps 1.5 s of wall clock on its first call, more
// than the 1 s budget; the thread's CPU stays idle meanwhile, so the servo goes on and meets the
// goal. With a wall-clock budget the first observation would already be over it: kTimeout.
TEST(VisualServoTest, TheComputeBudgetIsThreadCpuTimeNotWallClock) {
  const Case c{0.005, 0.0, 1};
  ServoScene s(c);
  const auto [X_WGstar, target] = s.Target(c.seed);
  ServoOptions o;
  o.max_compute_s = 1.0;
  int calls = 0;
  o.motion_valid = [&calls](const Eigen::VectorXd&, const Eigen::VectorXd&) {
    if (calls++ == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    return true;
  };
  ServoState state;
  const auto t0 = std::chrono::steady_clock::now();
  const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto e = s.TrueError(X_WGstar);
  Print(c, r, e);
  EXPECT_TRUE(r.settle_move);
  EXPECT_GE(calls, 1);
  EXPECT_GE(wall_s, 1.5);
  ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
  EXPECT_LT(r.compute_s, o.max_compute_s);  // the sleep is not in it
  EXPECT_GE(r.correction_moves, 1);         // observations and moves after the sleep
  EXPECT_LE(e.first, 0.001);
  EXPECT_LE(e.second, 0.01);
}

// UseOfIkAnswer, the servo's acceptance of an IK answer that did not converge, at the edges of
// ServoOptions' default ik_accept_m / ik_accept_rad (2 mm, 0.02 rad).
TEST(VisualServoTest, APartialIkAnswerIsUsedOnlyWithinTheAcceptance) {
  const ServoOptions o;
  ASSERT_EQ(o.ik_accept_m, 0.002);
  ASSERT_EQ(o.ik_accept_rad, 0.02);
  const Eigen::VectorXd seed = Eigen::VectorXd::Constant(7, 0.3);
  auto answer = [&](ik::IkStatus st, double m, double rad, double dq) {
    ik::IkResult r;
    r.status = st;
    r.q = seed;
    r.q[2] += dq;
    r.translation_error_m = m;
    r.rotation_error_rad = rad;
    return UseOfIkAnswer(r, seed, o.ik_accept_m, o.ik_accept_rad);
  };
  using ik::IkStatus;
  EXPECT_EQ(answer(IkStatus::kConverged, 0, 0, 0.01), IkAnswerUse::kMove);
  for (const IkStatus st : {IkStatus::kBudgetExhausted, IkStatus::kLocalMinimum}) {
    EXPECT_EQ(answer(st, 0.0019, 0.019, 0.01), IkAnswerUse::kMovePartial);
    EXPECT_EQ(answer(st, 0.002, 0.02, 0.01), IkAnswerUse::kMovePartial);  // inclusive
    EXPECT_EQ(answer(st, 0.0021, 0.001, 0.01), IkAnswerUse::kRefuseFar);
    EXPECT_EQ(answer(st, 0.0001, 0.021, 0.01), IkAnswerUse::kRefuseFar);
    EXPECT_EQ(answer(st, 0.0019, 0.019, 5e-7), IkAnswerUse::kRefuseStill);
  }
  EXPECT_EQ(answer(IkStatus::kUnreachable, 0, 0, 0.01), IkAnswerUse::kRefuseFar);
  EXPECT_EQ(answer(IkStatus::kInvalidInput, 0, 0, 0.01), IkAnswerUse::kRefuseFar);
}

// The servo itself: an IK of one iteration never converges to its 1e-6 tolerance, so every
// correction moves to a partial answer. Within the acceptance (its best answers are a fraction
// of a millimetre from the aims, measured) the servo moves on them and meets the goal; with the
// acceptance below those answers' errors it refuses the first (kIkFailed, no correction moved).
TEST(VisualServoTest, TheServoMovesToPartialIkAnswersWithinTheAcceptanceOnly) {
  const Case c{0.005, 0.0, 1};
  double worst_m = 0, worst_rad = 0;
  {
    ServoScene s(c);
    const auto [X_WGstar, target] = s.Target(c.seed);
    ServoOptions o;
    o.ik_max_iterations = 1;
    ServoState state;
    const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
    const auto e = s.TrueError(X_WGstar);
    Print(c, r, e);
    ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
    int partial = 0;
    for (const ServoCorrection& k : r.corrections) {
      if (!k.ik_partial) continue;
      ++partial;
      EXPECT_LE(k.ik_error_m, o.ik_accept_m);
      EXPECT_LE(k.ik_error_rad, o.ik_accept_rad);
      worst_m = std::max(worst_m, k.ik_error_m);
      worst_rad = std::max(worst_rad, k.ik_error_rad);
    }
    std::printf("partial IK answers moved to: %d, worst %.4f mm / %.5f rad\n", partial, 1e3 * worst_m,
                worst_rad);
    EXPECT_EQ(partial, r.correction_moves);
    EXPECT_GE(partial, 1);
    EXPECT_LE(e.first, 0.001);
    EXPECT_LE(e.second, 0.01);
  }
  {
    ServoScene s(c);
    const auto [X_WGstar, target] = s.Target(c.seed);
    ServoOptions o;
    o.ik_max_iterations = 1;
    o.ik_accept_m = 1e-9;  // below any answer one iteration gives
    o.jacobian_steps = false;  // a refusal ends the servo (with them: the Jacobian step, below)
    ServoState state;
    const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
    EXPECT_EQ(r.status, ServoStatus::kIkFailed);
    EXPECT_EQ(r.correction_moves, 0);
    EXPECT_NE(r.message.find("IK budget_exhausted"), std::string::npos) << r.message;
  }
  {
    // With the Jacobian steps (the default) the same refusal is followed by a Jacobian step,
    // and every later correction is one: converged within the goal, no IK answer moved to.
    ServoScene s(c);
    const auto [X_WGstar, target] = s.Target(c.seed);
    ServoOptions o;
    o.ik_max_iterations = 1;
    o.ik_accept_m = 1e-9;
    ServoState state;
    const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
    const auto e = s.TrueError(X_WGstar);
    Print(c, r, e);
    ASSERT_EQ(r.status, ServoStatus::kConverged) << r.message;
    EXPECT_GE(r.correction_moves, 1);
    for (size_t k = 0; k + 1 < r.corrections.size(); ++k) {
      EXPECT_TRUE(r.corrections[k].jacobian_step) << "correction " << k;
      EXPECT_FALSE(r.corrections[k].ik_partial) << "correction " << k;
    }
    EXPECT_LE(e.first, 0.001);
    EXPECT_LE(e.second, 0.01);
  }
}

// Every overshoot refused (motion_valid says no to every leg): a joint that must go back changes
// side through its dead-band by the believed band, while the world's bands are 1.5 x the
// believed ones, so each such flip leaves the joint's output a quarter of its band from the
// servo's belief (bench task 16's grasp servo: 12 mm left after 5 corrections). The next
// observation re-estimates the flipped joints' bands from what the last D mispredicts
// (ServoResult::band_estimates). A KNOWN GAP, asserted as measured so that a change shows: with
// every overshoot refused it does not meet the goal here (max_corrections after 8 corrections,
// observed 1.421 mm, TRUE 1.541 mm / 0.0027 rad; in bench task 16's grasp servo, where some
// overshoots pass, the estimate took it from 12.0 mm left to converged at a true 0.36 mm).
TEST(VisualServoTest, TheBandsOfJointsTurnedThroughTheirDeadBandAreEstimated) {
  const Case c{0.005, 0.0, 1, false, 1.5};
  ServoScene s(c);
  const auto [X_WGstar, target] = s.Target(c.seed);
  ServoOptions o;
  o.motion_valid = [](const Eigen::VectorXd&, const Eigen::VectorXd&) { return false; };
  ServoState state;
  const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
  const auto e = s.TrueError(X_WGstar);
  Print(c, r, e);
  std::printf("overshoots dropped %d, band estimates %d\n", r.overshoots_dropped, r.band_estimates);
  EXPECT_GT(r.overshoots_dropped, 0);
  EXPECT_GE(r.band_estimates, 1);
  EXPECT_EQ(r.status, ServoStatus::kMaxCorrections) << r.message;  // the gap
  EXPECT_LE(e.first, 0.002);
  EXPECT_LE(e.second, 0.01);
}

}  // namespace
}  // namespace shelly::executor

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

// The world: the model with only the arm's mount (rightShoulder1's origin, before every arm
// joint) perturbed, no backlash, no camera noise. Then the world grasp frame is C X_WG_model(q)
// for one fixed C = X_WP dX X_WP^-1 at every q (the head and camera are the model's): the
// discrepancy D is constant, the case the header's "exact for a constant D" is about.
struct MountOnlyScene {
  ik::RobotModel model = Model();
  Eigen::VectorXd q0;
  std::unique_ptr<SimWorld> world;
  explicit MountOnlyScene(std::uint64_t seed) {
    q0 = TagInView(model, seed);
    PerturbationOptions p;
    p.sigma_t_m = 0.01;
    p.sigma_r_rad = 0.02;
    p.seed = seed;
    p.joints = {"rightShoulder1"};
    SimWorldOptions so;
    so.noise_seed = seed;
    so.robot.initial_q = q0;
    for (auto& [joint, band] : so.robot.backlash_rad) band = 0.0;
    so.depth_noise = false;
    so.color_noise_sigma = 0.0;
    world = std::make_unique<SimWorld>(
        ik::RobotModel::FromUrdfString(PerturbUrdf(ReadFile(SHELLY_URDF), p).urdf, "mount",
                                       UrdfDir()),
        TableAndMug(), so);
  }
  Eigen::Isometry3d Discrepancy(const Eigen::VectorXd& q) const {
    std::vector<Eigen::Isometry3d> Xw, Xm;
    world->world_model().ForwardKinematicsAllLinks(q, &Xw);
    model.ForwardKinematicsAllLinks(q, &Xm);
    return Xw[world->world_model().link_index("grasp_frame")] *
           Xm[model.link_index("grasp_frame")].inverse();
  }
};

// visual_servo.h: the IK "aims at D^-1 X_WG*: exact for a constant D". With a constant D (the
// arm's mount off, MountOnlyScene) the first correction removes the whole discrepancy: what is
// left is the camera's measurement error alone. The premises are checked too: D is the same at
// configurations 0.3 rad apart (to 1e-9), and it turns the hand, so the other order (X_WG* D^-1)
// would aim millimetres off. A wrong formula, or D taken in the wrong frame, leaves that error.
TEST(VisualServoTest, AConstantDiscrepancyIsRemovedByTheFirstCorrection) {
  for (const std::uint64_t seed : {1, 3}) {
    MountOnlyScene s(seed);
    const ik::KinematicChain arm(s.model, "base_link", "grasp_frame");
    const Eigen::Isometry3d D = s.Discrepancy(s.q0);
    ik::SplitMix64 rng(seed);
    Eigen::VectorXd q = s.q0;
    for (int j = 0; j < arm.num_joints(); ++j) q[arm.model_q_indices()[j]] += rng.Uniform(-0.3, 0.3);
    ASSERT_LT((s.Discrepancy(q).matrix() - D.matrix()).cwiseAbs().maxCoeff(), 1e-9);
    // The target: the world grasp frame at the arm joints moved by up to 0.03 rad, measured by
    // the true camera (the model's) from the start's head pose.
    const int yaw = s.model.joint(s.model.joint_index("head_yaw_joint")).q_index;
    const int pitch = s.model.joint(s.model.joint_index("head_pitch_joint")).q_index;
    const Eigen::Vector2d h0(s.q0[yaw], s.q0[pitch]);
    Eigen::VectorXd q1 = s.q0;
    for (int j = 0; j < arm.num_joints(); ++j) q1[arm.model_q_indices()[j]] += rng.Uniform(-0.03, 0.03);
    std::vector<Eigen::Isometry3d> X;
    s.world->world_model().ForwardKinematicsAllLinks(q1, &X);
    const Eigen::Isometry3d X_WGstar = X[s.world->world_model().link_index("grasp_frame")];
    const Eigen::Isometry3d X_WC = s.world->TrueCameraPose();
    const ServoTarget target = ServoTargetFromCamera(s.model, h0, X_WC.inverse() * X_WGstar);
    const double wrong_order_m =
        ((D.inverse() * target.X_WG).translation() - (target.X_WG * D.inverse()).translation())
            .norm();
    ServoOptions o;
    o.backlash_rad.clear();  // the controller knows the gears have no play
    o.tolerance_m = 1e-9;    // never converged: one correction, then the observation after it
    o.tolerance_rad = 1e-9;
    o.max_corrections = 1;
    ServoState state;
    const ServoResult r = VisualServo(s.model, o).Run(s.world.get(), target, &state);
    ASSERT_EQ(r.status, ServoStatus::kMaxCorrections) << r.message;
    ASSERT_EQ(r.corrections.size(), 2u);
    EXPECT_EQ(r.correction_moves, 1);
    const Eigen::Isometry3d X_end = s.world->TrueLinkPose("grasp_frame");
    const double true_m = (X_end.translation() - X_WGstar.translation()).norm();
    const double true_rad =
        Eigen::AngleAxisd(X_end.linear().transpose() * X_WGstar.linear()).angle();
    std::printf(
        "seed %llu: |D| %.1f mm %.4f rad (the other order %.1f mm off); observed before %.3f mm "
        "%.4f rad, after one correction %.3f mm %.4f rad; TRUE after %.3f mm %.4f rad\n",
        static_cast<unsigned long long>(seed), D.translation().norm() * 1e3,
        Eigen::AngleAxisd(D.linear()).angle(), wrong_order_m * 1e3,
        r.corrections[0].observed_error_m * 1e3, r.corrections[0].observed_error_rad,
        r.corrections[1].observed_error_m * 1e3, r.corrections[1].observed_error_rad,
        true_m * 1e3, true_rad);
    EXPECT_GT(wrong_order_m, 0.005);
    EXPECT_GT(r.corrections[0].observed_error_m, 0.01);
    // What is left is the tag pose's own error (of the observation D came from, and of the one
    // after: up to 0.27 mm and 0.0056 rad a frame, TheTagPoseFromTheDepthPlane... above, the
    // rotation's over a ~8 cm lever to the grasp frame): measured 0.027 mm / 0.0002 rad TRUE
    // (seed 1) and 0.355 mm / 0.0024 rad (seed 3), from 10.9 / 23.9 mm before. A wrong aim
    // would leave the other order's 8.0 / 22.7 mm.
    EXPECT_LT(r.corrections[1].observed_error_m, 0.001);
    EXPECT_LT(r.corrections[1].observed_error_rad, 0.01);
    EXPECT_LT(true_m, 0.001);
    EXPECT_LT(true_rad, 0.005);
  }
}

}  // namespace
}  // namespace shelly::executor
