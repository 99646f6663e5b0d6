// The self-calibration routine (self_calibration.h) on SimWorld: a perturbed world robot with
// the default backlash, observations through RobotIo only; the calibrated model's grasp frame
// in the camera frame checked against the world's FK (the truth, which the routine never reads).
#include "shelly/executor/self_calibration.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;

std::string AcmPath() {
  const std::string p = SHELLY_URDF;
  return p.substr(0, p.rfind(".urdf")) + ".acm";
}

// X_C<link> of `m` at the arm joints and head joints of q (full configuration of m's size).
Eigen::Isometry3d InCamera(const ik::RobotModel& m, const Eigen::VectorXd& q, const std::string& link) {
  std::vector<Eigen::Isometry3d> X;
  m.ForwardKinematicsAllLinks(q, &X);
  return X[m.link_index("rgbd_optical_frame")].inverse() * X[m.link_index(link)];
}

struct Err {
  double mean_m = 0, max_m = 0, mean_rad = 0, max_rad = 0;
};
Err Compare(const ik::RobotModel& a, const ik::RobotModel& b, const std::vector<Eigen::VectorXd>& qs) {
  Err e;
  for (const auto& q : qs) {
    const Eigen::Isometry3d A = InCamera(a, q, "grasp_frame"), B = InCamera(b, q, "grasp_frame");
    const double m = (A.translation() - B.translation()).norm();
    const double r = Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle();
    e.mean_m += m / qs.size(), e.mean_rad += r / qs.size();
    e.max_m = std::max(e.max_m, m), e.max_rad = std::max(e.max_rad, r);
  }
  return e;
}

// The world through RobotIo, checking at every capture (truth) that each arm joint's gear sits
// on its lower side: output = motor - band / 2 (every joint arrived from below).
class GearSpy : public RobotIo {
 public:
  explicit GearSpy(SimWorld* w) : w_(w) {}
  ArmBackend& arm() override { return w_->arm(); }
  const std::vector<MotorParams>& head_motors() const override { return w_->head_motors(); }
  void SetHeadPositions(const Eigen::VectorXd& t, const Eigen::VectorXd& v) override {
    w_->SetHeadPositions(t, v);
  }
  void HeadStates(std::vector<MotorState>* s) const override { w_->HeadStates(s); }
  perception::RgbdFrame Capture() override {
    Check();
    return w_->Capture();
  }
  perception::RgbdFrame Capture(const cv::Rect& roi) override {
    Check();
    return w_->Capture(roi);
  }
  int captures = 0, off_side = 0;

 private:
  void Check() {
    ++captures;
    std::vector<MotorState> s;
    w_->arm().States(&s);
    const auto bands = DefaultBacklash();
    for (const std::string& j : DefaultCalibrationArmJoints()) {
      const int i = w_->arm().motor_index(j);
      const double expected = s[i].position_rad - bands.at(j) / 2;
      if (std::abs(w_->shelly().output_rad(i) - expected) > 1e-9) ++off_side;
    }
  }
  SimWorld* w_;
};

TEST(SelfCalibration, FitsAModeratelyPerturbedWorldThroughRobotIo) {
  const ik::RobotModel model = Model();
  const std::string urdf = ReadFile(SHELLY_URDF);
  auto geometry = std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const auto acm = collision::AllowedCollisionMatrix::Load(AcmPath(), &model);
  for (std::uint64_t seed : {1, 2}) {
    const ik::RobotModel world_model = PerturbedWorld(0.01, 0.05, seed);
    SimWorldOptions so;
    so.noise_seed = seed;
    SimWorld world(world_model, TableAndMug(), so);
    std::vector<MotorState> s0;
    world.arm().States(&s0);
    SelfCalibrationOptions o;
    o.seed = seed;
    GearSpy spy(&world);
    const SelfCalibrationReport r = RunSelfCalibration(&spy, model, urdf, UrdfDir(), geometry, acm, o);
    EXPECT_EQ(spy.captures, r.captures);
    EXPECT_EQ(spy.off_side, 0) << "joints not on their lower side at a capture";
    std::printf("seed %d: %s (%s): %d outliers, %d poses visited, %d unseen, %d not found, %d searched, %d captures, rejected view %d collision %d motion %d, "
                "sim %.1f s; fit %s in %d iterations, residual RMS %.1f mm / %.4f rad -> %.2f mm / %.4f rad\n",
                static_cast<int>(seed), ToString(r.status), r.message.c_str(),
                static_cast<int>(r.outliers.size()), r.poses_visited,
                r.poses_unseen, r.poses_not_found, r.searched, r.captures, r.rejected_view,
                r.rejected_collision, r.rejected_motion, r.sim_s,
                ToString(r.fit.status), r.fit.iterations, 1e3 * r.fit.rms_before_m,
                r.fit.rms_before_rad, 1e3 * r.fit.rms_after_m, r.fit.rms_after_rad);
    ASSERT_EQ(r.status, SelfCalibrationStatus::kOk) << r.message;
    const ik::RobotModel calibrated = ik::RobotModel::FromUrdfString(r.calibrated_urdf, "calibrated", UrdfDir());
    // Held out: the servo's tag-in-view poses over the table (the grasp region), and the
    // observed poses themselves (at the believed outputs).
    std::vector<Eigen::VectorXd> grasp_region;
    for (std::uint64_t s = 1; s <= 6; ++s) grasp_region.push_back(TagInView(model, s));
    const Err before = Compare(model, world_model, grasp_region);
    const Err after = Compare(calibrated, world_model, grasp_region);
    std::printf("  grasp region (6 poses): before mean %.1f mm / %.4f rad (max %.1f / %.4f), after mean %.2f mm / %.4f rad (max %.2f / %.4f)\n",
                1e3 * before.mean_m, before.mean_rad, 1e3 * before.max_m, before.max_rad,
                1e3 * after.mean_m, after.mean_rad, 1e3 * after.max_m, after.max_rad);
    // The stated tolerance in the grasp region at this sigma: 3 mm / 0.01 rad (max).
    EXPECT_LT(after.max_m, 0.003);
    EXPECT_LT(after.max_rad, 0.01);
    EXPECT_LT(after.mean_m, 0.05 * before.mean_m);
    EXPECT_GE(static_cast<int>(r.observations.size()), o.fit.min_observations);
    EXPECT_EQ(r.poses_visited - r.poses_unseen, static_cast<int>(r.observations.size()));
    // The arm is back where it started (encoders).
    std::vector<MotorState> s1;
    world.arm().States(&s1);
    for (size_t i = 0; i < s0.size(); ++i) EXPECT_NEAR(s1[i].position_rad, s0[i].position_rad, 1e-9) << i;
  }
}

}  // namespace
}  // namespace shelly::executor

namespace shelly::executor {
namespace {

// The same seed gives the same poses, observations and fit (two short runs on fresh worlds).
TEST(SelfCalibration, SameSeedSameResult) {
  const ik::RobotModel model = fixtures::Model();
  const std::string urdf = fixtures::ReadFile(SHELLY_URDF);
  auto geometry = std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const auto acm = collision::AllowedCollisionMatrix::Load(AcmPath(), &model);
  SelfCalibrationOptions o;
  o.round_poses = {3, 3};
  o.round_spread_rad = {0.5, 0.8};
  o.fit.min_observations = 2;
  std::vector<SelfCalibrationReport> runs;
  for (int k = 0; k < 2; ++k) {
    SimWorld world(fixtures::PerturbedWorld(0.01, 0.05, 3), fixtures::TableAndMug(), SimWorldOptions());
    runs.push_back(RunSelfCalibration(&world, model, urdf, fixtures::UrdfDir(), geometry, acm, o));
  }
  ASSERT_EQ(runs[0].observations.size(), runs[1].observations.size());
  ASSERT_GE(runs[0].observations.size(), 2u);
  for (size_t i = 0; i < runs[0].observations.size(); ++i) {
    EXPECT_EQ(runs[0].observations[i].q_arm, runs[1].observations[i].q_arm);
    EXPECT_EQ(runs[0].observations[i].q_head, runs[1].observations[i].q_head);
    EXPECT_TRUE(runs[0].observations[i].X_CT.isApprox(runs[1].observations[i].X_CT, 0.0));
  }
  EXPECT_EQ(runs[0].calibrated_urdf, runs[1].calibrated_urdf);
  EXPECT_EQ(runs[0].captures, runs[1].captures);
}

}  // namespace
}  // namespace shelly::executor

namespace shelly::executor {
namespace {

// The arm's back-end as the routine sees it, recording every motor target it sends (in order)
// with the head's encoders at the time; the targets after the last capture are the way back.
class TargetSpyArm : public ArmBackend {
 public:
  TargetSpyArm(ArmBackend* arm, RobotIo* head) : arm_(arm), head_(head) {}
  const std::vector<MotorParams>& motors() const override { return arm_->motors(); }
  void SetPositions(const Eigen::VectorXd& t, const Eigen::VectorXd& v) override {
    std::vector<MotorState> h;
    head_->HeadStates(&h);
    targets.push_back(t);
    heads.emplace_back(h[0].position_rad, h[1].position_rad);
    arm_->SetPositions(t, v);
  }
  void States(std::vector<MotorState>* s) const override { arm_->States(s); }
  void Advance(double dt) override { arm_->Advance(dt); }
  double time_s() const override { return arm_->time_s(); }
  std::vector<Eigen::VectorXd> targets;
  std::vector<Eigen::Vector2d> heads;

 protected:
  Eigen::VectorXd EncoderPositions() const override {
    std::vector<MotorState> s;
    arm_->States(&s);
    Eigen::VectorXd q(static_cast<int>(s.size()));
    for (size_t i = 0; i < s.size(); ++i) q[static_cast<int>(i)] = s[i].position_rad;
    return q;
  }

 private:
  ArmBackend* arm_;
  RobotIo* head_;
};

class TargetSpy : public RobotIo {
 public:
  explicit TargetSpy(SimWorld* w) : w_(w), arm_(&w->arm(), w) {}
  ArmBackend& arm() override { return arm_; }
  const std::vector<MotorParams>& head_motors() const override { return w_->head_motors(); }
  void SetHeadPositions(const Eigen::VectorXd& t, const Eigen::VectorXd& v) override {
    w_->SetHeadPositions(t, v);
  }
  void HeadStates(std::vector<MotorState>* s) const override { w_->HeadStates(s); }
  perception::RgbdFrame Capture() override {
    targets_at_last_capture = arm_.targets.size();
    return w_->Capture();
  }
  perception::RgbdFrame Capture(const cv::Rect& roi) override {
    targets_at_last_capture = arm_.targets.size();
    return w_->Capture(roi);
  }
  const TargetSpyArm& spy() const { return arm_; }
  size_t targets_at_last_capture = 0;

 private:
  SimWorld* w_;
  TargetSpyArm arm_;
};

// The header's step 5: when the straight move back to the start is not free, the arm goes back
// the way it came. Seeds 1 and 7 (short rounds: 1 pose, then 3 anywhere) are ones whose straight
// way back the routine's own check finds not free (seeds 1-12 tried: 1, 7 and 12 are). The way
// out is every arm target sent before the last capture (each pose's overshoot, then the pose);
// the way back must be those moves reversed, newest first: target k of the way back is where
// move 2n-1-k of the way out started (the start's motors for the first), sent with the head
// where it was during that move; the arm ends at the start (encoders). Before the fix, the way
// back went straight from pose to pose, skipping the overshoots, with the head where the last
// capture left it: with seed 1's single pose that was the very move found not free.
TEST(SelfCalibration, GoesBackTheWayItCameWhenTheStraightWayIsNotFree) {
  const ik::RobotModel model = fixtures::Model();
  const std::string urdf = fixtures::ReadFile(SHELLY_URDF);
  auto geometry = std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const auto acm = collision::AllowedCollisionMatrix::Load(AcmPath(), &model);
  for (std::uint64_t seed : {1, 7}) {
    SelfCalibrationOptions o;
    o.seed = seed;
    o.round_poses = {1, 3};
    o.round_spread_rad = {0.35, 10.0};
    o.fit.min_observations = 1;
    SimWorld world(fixtures::PerturbedWorld(0.01, 0.05, 3), fixtures::TableAndMug(), SimWorldOptions());
    std::vector<MotorState> s0, h0;
    world.arm().States(&s0);
    world.HeadStates(&h0);
    TargetSpy spy(&world);
    const SelfCalibrationReport r = RunSelfCalibration(&spy, model, urdf, fixtures::UrdfDir(), geometry, acm, o);
    const auto& t = spy.spy().targets;
    const auto& heads = spy.spy().heads;
    const size_t out = spy.targets_at_last_capture;
    std::printf("seed %d: %s; %d poses visited, straight back %d, %zu targets out, %zu back\n",
                static_cast<int>(seed), r.message.c_str(), r.poses_visited,
                static_cast<int>(r.returned_straight), out, t.size() - out);
    ASSERT_EQ(r.status, SelfCalibrationStatus::kOk) << r.message;
    ASSERT_FALSE(r.returned_straight) << "seed " << seed << ": the straight way back is free now; pick another seed";
    ASSERT_GE(r.poses_visited, 1);
    ASSERT_EQ(out, 2 * static_cast<size_t>(r.poses_visited));
    ASSERT_EQ(t.size(), 2 * out);
    Eigen::VectorXd start(static_cast<int>(s0.size()));
    for (size_t i = 0; i < s0.size(); ++i) start[static_cast<int>(i)] = s0[i].position_rad;
    for (size_t k = 0; k < out; ++k) {
      const size_t move = out - 1 - k;  // the move of the way out that back-move k reverses
      const Eigen::VectorXd& from = move == 0 ? start : t[move - 1];
      EXPECT_LT((t[out + k] - from).cwiseAbs().maxCoeff(), 1e-9) << "seed " << seed << " back-move " << k;
      EXPECT_LT((heads[out + k] - heads[move]).cwiseAbs().maxCoeff(), 1e-9)
          << "seed " << seed << " back-move " << k << ": the head is not where it was";
    }
    std::vector<MotorState> s1;
    world.arm().States(&s1);
    for (size_t i = 0; i < s0.size(); ++i) EXPECT_NEAR(s1[i].position_rad, s0[i].position_rad, 1e-9) << i;
  }
}

}  // namespace
}  // namespace shelly::executor
