// The simulated world: the head camera renders the WORLD robot at its true configuration from
// the world's camera pose; frames carry the assumed intrinsics; noise is seeded; head motors;
// the scene's truth and collision world.
#include "shelly/executor/sim_world.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/mug.h"

namespace shelly::executor {
namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
std::string UrdfDir() {
  const std::string p = SHELLY_URDF;
  return p.substr(0, p.rfind('/'));
}
ik::RobotModel Model() { return ik::RobotModel::FromUrdfFile(SHELLY_URDF); }
ik::RobotModel PerturbedWorld(double sigma_t_m, double sigma_r_rad, std::uint64_t seed) {
  PerturbationOptions o;
  o.sigma_t_m = sigma_t_m;
  o.sigma_r_rad = sigma_r_rad;
  o.seed = seed;
  const PerturbationResult r = PerturbUrdf(ReadFile(SHELLY_URDF), o);
  return ik::RobotModel::FromUrdfString(r.urdf, "perturbed", UrdfDir());
}

SimScene TableAndMug() {
  SimScene s;
  s.boxes = TableBoxes("table", {0.55, -0.15}, {0.60, 0.80}, 0.70);
  s.mugs.push_back(MugOn("mug", {0.45, -0.05}, 0.70, 2.5));
  return s;
}

constexpr double kHeadPitch = 0.9;  // looking down at the table

// Head angles [yaw, pitch] that put p_W on the model camera's optical axis (Gauss-Newton with
// a numerical Jacobian; the test's own, independent of the servo's PointHeadAt).
Eigen::Vector2d AimHead(const ik::RobotModel& model, const Eigen::Vector3d& p_W) {
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  auto r = [&](const Eigen::Vector2d& h) {
    const Eigen::Vector3d p = head.TipPose(h).inverse() * p_W;
    return Eigen::Vector2d(p.x() / p.z(), p.y() / p.z());
  };
  Eigen::Vector2d h(0, 0.5);
  for (int it = 0; it < 20; ++it) {
    Eigen::Matrix2d J;
    for (int j = 0; j < 2; ++j) {
      Eigen::Vector2d d = h;
      d[j] += 1e-6;
      J.col(j) = (r(d) - r(h)) / 1e-6;
    }
    h = (h - J.inverse() * r(h)).cwiseMax(-1.0).cwiseMin(1.0);
  }
  return h;
}

// A configuration of `model` whose hand tag the head camera sees whole (the head aimed at it):
// random arm configurations (seeded) with the tag 0.4-0.9 m in front of the camera, kept when
// the tag's centre and the plate's corners render as the plate, seen at <= 60 deg.
Eigen::VectorXd TagInView(const ik::RobotModel& model, std::uint64_t seed) {
  const ik::KinematicChain arm(model, "base_link", "hand_tag");
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  ik::SplitMix64 rng(seed);
  const perception::RobotRenderModel robot = perception::RobotRenderModel::Load(model);
  const int plate = perception::kRobotLabelBase + model.link_index("hand_tag_plate");
  std::vector<Eigen::Isometry3d> X;
  for (int attempt = 0; attempt < 2000; ++attempt) {
    Eigen::VectorXd q = model.home_configuration();
    for (int j = 0; j < arm.num_joints(); ++j)
      q[arm.model_q_indices()[j]] = rng.Uniform(arm.lower_limits()[j], arm.upper_limits()[j]);
    model.ForwardKinematicsAllLinks(q, &X);
    const Eigen::Isometry3d X_WT = X[model.link_index("hand_tag")];
    const Eigen::Vector2d h = AimHead(model, X_WT.translation());
    const Eigen::Isometry3d X_WC = head.TipPose(h);
    const Eigen::Isometry3d X_CT = X_WC.inverse() * X_WT;
    const double dist = X_CT.translation().norm();
    // z into the tag: it faces the camera when z points away from it.
    if (X_CT.translation().z() < 0.4 || dist > 0.9 ||
        X_CT.linear().col(2).dot(X_CT.translation() / dist) < 0.5)
      continue;
    q[head.model_q_indices()[0]] = h[0];
    q[head.model_q_indices()[1]] = h[1];
    model.ForwardKinematicsAllLinks(q, &X);
    std::vector<perception::RenderInstance> inst;
    robot.AppendInstances(X, &inst);
    const cv::Mat label = perception::Render(inst, perception::Intrinsics(), X_WC).label;
    bool visible = true;
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-0.04, -0.04, 0),
                                     Eigen::Vector3d(0.04, -0.04, 0), Eigen::Vector3d(0.04, 0.04, 0),
                                     Eigen::Vector3d(-0.04, 0.04, 0)}) {
      const Eigen::Vector2d px = perception::Intrinsics().Project(X_CT * p);
      const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
      visible = visible && u >= 0 && v >= 0 && u < label.cols && v < label.rows &&
                label.at<int>(v, u) == plate;
    }
    if (visible) return q;
  }
  ADD_FAILURE() << "no configuration shows the tag";
  return model.home_configuration();
}

// Moves every arm motor to the arm joints of q and the head to q's head joints; waits.
void MoveTo(SimWorld* w, const ik::RobotModel& model, const Eigen::VectorXd& q) {
  ArmBackend& arm = w->arm();
  Eigen::VectorXd t(arm.num_motors()), v(arm.num_motors());
  for (int i = 0; i < arm.num_motors(); ++i) {
    t[i] = q[model.joint(model.joint_index(arm.motors()[i].name)).q_index];
    v[i] = arm.motors()[i].max_velocity_rad_s;
  }
  arm.SetSyncPositions(t, v);
  Eigen::VectorXd th(2), vh(2);
  for (int i = 0; i < 2; ++i) {
    th[i] = q[model.joint(model.joint_index(w->head_motors()[i].name)).q_index];
    vh[i] = w->head_motors()[i].max_velocity_rad_s;
  }
  w->SetHeadPositions(th, vh);
  for (int k = 0; k < 100000; ++k) {
    arm.Advance(0.01);
    std::vector<MotorState> s, h;
    arm.States(&s);
    w->HeadStates(&h);
    bool moving = false;
    for (const auto& m : s) moving = moving || m.moving;
    for (const auto& m : h) moving = moving || m.moving;
    if (!moving) return;
  }
  FAIL() << "did not arrive";
}

double AngleOf(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle(); }

TEST(SimWorldTest, CaptureRendersTheWorldRobotFromTheWorldCameraWithAssumedIntrinsics) {
  const ik::RobotModel model = Model();
  const ik::RobotModel world = PerturbedWorld(0.02, 0.05, 3);
  const Eigen::VectorXd q = TagInView(model, 1);
  SimWorldOptions o;
  o.assumed_intrinsics.fx = 530.0;  // the controller's calibration is off
  SimWorld w(world, TableAndMug(), o);
  MoveTo(&w, model, q);
  const perception::RgbdFrame f = w.Capture();
  EXPECT_EQ(f.intrinsics, o.assumed_intrinsics);
  EXPECT_TRUE(f.X_WC.isApprox(Eigen::Isometry3d::Identity()));
  ASSERT_EQ(f.depth_m.rows, 480);
  ASSERT_EQ(f.color_bgr.cols, 640);
  const CaptureTruth& t = w.last_capture_truth();
  EXPECT_TRUE(t.X_WC.isApprox(w.TrueLinkPose("rgbd_optical_frame"), 1e-12));
  EXPECT_EQ(t.q_true, w.shelly().TrueConfiguration());
  // The tag seen through the TRUE intrinsics is where the world robot's tag is.
  const auto tags = perception::DetectTags(f.color_bgr, o.true_intrinsics);
  ASSERT_EQ(tags.size(), 1u);
  EXPECT_EQ(tags[0].id, 25);
  const Eigen::Isometry3d X_CT_true = t.X_WC.inverse() * w.TrueLinkPose("hand_tag");
  EXPECT_LT((tags[0].X_CT.translation() - X_CT_true.translation()).norm(), 0.003);
  EXPECT_LT(AngleOf(tags[0].X_CT.linear().transpose() * X_CT_true.linear()), 0.02);
  // ... and not where the model thinks (the world is perturbed by 20 mm per joint).
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(t.q_true, &X);
  const Eigen::Isometry3d X_CT_model =
      X[model.link_index("rgbd_optical_frame")].inverse() * X[model.link_index("hand_tag")];
  EXPECT_GT((X_CT_model.translation() - X_CT_true.translation()).norm(), 0.01);
}

TEST(SimWorldTest, SameSeedSameFramesAndCapturesDifferInNoise) {
  const ik::RobotModel model = Model();
  SimWorldOptions o;
  o.noise_seed = 7;
  SimWorld a(model, TableAndMug(), o), b(model, TableAndMug(), o);
  for (SimWorld* w : {&a, &b}) {  // look down at the table
    w->SetHeadPositions(Eigen::Vector2d(0, kHeadPitch), Eigen::Vector2d(1, 1));
    w->arm().Advance(1.0);
  }
  const perception::RgbdFrame fa = a.Capture(), fb = b.Capture();
  ASSERT_GT(cv::countNonZero(fa.depth_m > 0), 640 * 480 / 4);
  EXPECT_EQ(cv::norm(fa.depth_m, fb.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fa.color_bgr, fb.color_bgr, cv::NORM_INF), 0.0);
  const perception::RgbdFrame fa2 = a.Capture();  // capture 1: other noise
  EXPECT_GT(cv::norm(fa.color_bgr, fa2.color_bgr, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(fa.depth_m, fa2.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(a.captures(), 2);
  // The noise is zero-mean and of the asked sigma (about), on the colour.
  SimWorldOptions clean = o;
  clean.color_noise_sigma = 0;
  clean.depth_noise = false;
  SimWorld c(model, TableAndMug(), clean);
  c.SetHeadPositions(Eigen::Vector2d(0, kHeadPitch), Eigen::Vector2d(1, 1));
  c.arm().Advance(1.0);
  const perception::RgbdFrame fc = c.Capture();
  cv::Mat d;
  cv::subtract(fa.color_bgr, fc.color_bgr, d, cv::noArray(), CV_32FC3);
  cv::Scalar mean, sd;
  cv::meanStdDev(d.reshape(1), mean, sd);
  EXPECT_NEAR(mean[0], 0.0, 0.1);
  EXPECT_NEAR(sd[0], o.color_noise_sigma, 0.3);
  EXPECT_EQ(cv::norm(fc.depth_m, c.last_capture_truth().clean_depth_m, cv::NORM_INF), 0.0);
}

TEST(SimWorldTest, HiddenPlateShowsNoTag) {
  const ik::RobotModel model = Model();
  SimWorld w(model, TableAndMug());
  MoveTo(&w, model, TagInView(model, 1));
  EXPECT_EQ(perception::DetectTags(w.Capture().color_bgr, perception::Intrinsics()).size(), 1u);
  w.SetLinkHidden("hand_tag_plate", true);
  EXPECT_TRUE(perception::DetectTags(w.Capture().color_bgr, perception::Intrinsics()).empty());
  const int plate = perception::kRobotLabelBase + model.link_index("hand_tag_plate");
  cv::Mat is_plate = w.last_capture_truth().label == plate;
  EXPECT_EQ(cv::countNonZero(is_plate), 0);
  w.SetLinkHidden("hand_tag_plate", false);
  EXPECT_EQ(perception::DetectTags(w.Capture().color_bgr, perception::Intrinsics()).size(), 1u);
}

TEST(SimWorldTest, HeadMotorsMoveTheCamera) {
  const ik::RobotModel model = Model();
  SimWorld w(model, TableAndMug());
  ASSERT_EQ(w.head_motors().size(), 2u);
  EXPECT_EQ(w.head_motors()[0].name, "head_yaw_joint");
  EXPECT_EQ(w.head_motors()[1].name, "head_pitch_joint");
  const Eigen::Isometry3d before = w.TrueCameraPose();
  w.SetHeadPositions(Eigen::Vector2d(0.3, kHeadPitch), Eigen::Vector2d(1.0, 1.0));
  std::vector<MotorState> s;
  w.arm().Advance(0.1);
  w.HeadStates(&s);
  EXPECT_NEAR(s[0].position_rad, 0.1, 1e-12);  // 1 rad/s for 0.1 s
  EXPECT_TRUE(s[0].moving);
  for (int k = 0; k < 100; ++k) w.arm().Advance(0.01);
  w.HeadStates(&s);
  EXPECT_EQ(s[0].position_rad, 0.3);
  EXPECT_EQ(s[1].position_rad, kHeadPitch);
  EXPECT_FALSE(s[0].moving || s[1].moving);
  Eigen::VectorXd q = model.home_configuration();
  q[model.joint(model.joint_index("head_yaw_joint")).q_index] = 0.3;
  q[model.joint(model.joint_index("head_pitch_joint")).q_index] = kHeadPitch;
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(q, &X);
  EXPECT_TRUE(w.TrueCameraPose().isApprox(X[model.link_index("rgbd_optical_frame")], 1e-12));
  EXPECT_FALSE(w.TrueCameraPose().isApprox(before, 1e-3));
  // Out of the limits: refused, nothing sent.
  EXPECT_THROW(w.SetHeadPositions(Eigen::Vector2d(1.5, 0), Eigen::Vector2d(1, 1)), BackendError);
  EXPECT_THROW(w.SetHeadPositions(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 99)), BackendError);
  EXPECT_THROW(w.SetHeadPositions(Eigen::VectorXd::Zero(3), Eigen::VectorXd::Ones(3)),
               BackendError);
  w.HeadStates(&s);
  EXPECT_FALSE(s[0].moving);
  // Head backlash: approached from below, the output lags by half the band.
  SimWorldOptions o;
  o.robot.head_backlash_rad["head_yaw_joint"] = 0.02;
  SimWorld b(model, {}, o);
  b.SetHeadPositions(Eigen::Vector2d(0.3, 0), Eigen::Vector2d(1, 1));
  for (int k = 0; k < 100; ++k) b.arm().Advance(0.01);
  EXPECT_NEAR(b.shelly().head_output_rad(0), 0.29, 1e-12);
  o.robot.head_backlash_rad["rightElbow"] = 0.02;
  EXPECT_THROW(SimWorld(model, {}, o), BackendError);
}

TEST(SimWorldTest, SceneTruthAndCollisionWorld) {
  const ik::RobotModel model = Model();
  SimWorldOptions o;
  o.depth_noise = false;
  SimWorld w(model, TableAndMug(), o);
  w.SetHeadPositions(Eigen::Vector2d(0, kHeadPitch), Eigen::Vector2d(1, 1));
  for (int k = 0; k < 100; ++k) w.arm().Advance(0.01);
  w.Capture();
  const CaptureTruth& t = w.last_capture_truth();
  // The mug's centre renders as the mug, at a depth within its bounding sphere's near half.
  const Eigen::Isometry3d X_WO = w.TrueObjectPose("mug");
  const Eigen::Vector3d p_C = t.X_WC.inverse() * X_WO.translation();
  const Eigen::Vector2d px = perception::Intrinsics().Project(p_C);
  ASSERT_GT(p_C.z(), 0);
  const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
  ASSERT_TRUE(u >= 0 && v >= 0 && u < 640 && v < 480);
  EXPECT_EQ(t.label.at<int>(v, u), kSceneLabelMugBase);
  EXPECT_LT(t.clean_depth_m.at<float>(v, u), p_C.z());
  EXPECT_GT(t.clean_depth_m.at<float>(v, u), p_C.z() - std::hypot(0.04, 0.05));
  // The handle bar: 0.04 + 0.030 - 0.006 m out along the handle's direction (2.5 rad).
  const Eigen::Isometry3d X_WB = w.TrueHandleBarPose("mug");
  const Eigen::Vector3d d = X_WB.translation() - X_WO.translation();
  EXPECT_NEAR(d.head<2>().norm(), 0.064, 1e-12);
  EXPECT_NEAR(std::atan2(d.y(), d.x()), 2.5, 1e-12);
  EXPECT_NEAR(X_WB.translation().z(), 0.70 + 0.05 + 0.5 * (0.020 - 0.015), 1e-12);
  EXPECT_TRUE(X_WB.linear().col(2).isApprox(Eigen::Vector3d::UnitZ()));
  // Collision world: 5 table boxes, the mug and its handle.
  const collision::World& cw = w.TrueCollisionWorld();
  EXPECT_EQ(cw.objects().size(), 7u);
  EXPECT_EQ(cw.object("mug_handle").shape, collision::ObjectShape::kMesh);
  EXPECT_EQ(cw.object("table_top").shape, collision::ObjectShape::kBox);
  EXPECT_NEAR(cw.object("table_top").X_PO.translation().z(), 0.685, 1e-12);
  // Moving the mug moves its render and collision objects.
  Eigen::Isometry3d X2 = X_WO;
  X2.translation().y() += 0.1;
  w.SetObjectPose("mug", X2);
  EXPECT_TRUE(cw.object("mug_handle").X_PO.isApprox(X2));
  EXPECT_TRUE(w.TrueObjectPose("mug").isApprox(X2));
  EXPECT_THROW(w.TrueObjectPose("cup"), BackendError);
}

TEST(SimWorldTest, BadOptionsAreRefused) {
  const ik::RobotModel model = Model();
  SimWorldOptions o;
  o.true_intrinsics.k1 = 0.1;
  EXPECT_THROW(SimWorld(model, {}, o), BackendError);
  o = SimWorldOptions();
  o.assumed_intrinsics.width = 320;
  EXPECT_THROW(SimWorld(model, {}, o), BackendError);
  o = SimWorldOptions();
  o.color_noise_sigma = -1;
  EXPECT_THROW(SimWorld(model, {}, o), BackendError);
  o = SimWorldOptions();
  o.camera_link = "nose";
  EXPECT_THROW(SimWorld(model, {}, o), BackendError);
  SimScene s = TableAndMug();
  s.boxes.push_back(s.boxes[0]);
  EXPECT_THROW(SimWorld(model, s, {}), BackendError);
  s = TableAndMug();
  s.mugs[0].height_m = 0.05;
  EXPECT_THROW(SimWorld(model, s, {}), BackendError);
  s = TableAndMug();
  s.boxes[0].size_m.x() = 0;
  EXPECT_THROW(SimWorld(model, s, {}), BackendError);
}

}  // namespace
}  // namespace shelly::executor
