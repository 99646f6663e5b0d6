// The simulated world: the head camera renders the WORLD robot at its true configuration from
// the world's camera pose; frames carry the assumed intrinsics; noise is seeded; head motors;
// the scene's truth and collision world.
#include "shelly/executor/sim_world.h"

#include <gtest/gtest.h>

#include <cmath>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/mug.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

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

// The hand's second plate (SimWorldOptions::more_tags' default): tag 26, seen where the world
// robot's hand_tag2 is, in the orientation of its frame (a mirrored or turned texture would not
// decode as 26, or would give a pose turned about the tag's normal). Without more_tags the
// plate is rendered untextured: no tag.
TEST(SimWorldTest, TheSecondPlateShowsTag26WhereTheWorldRobotsHandTag2Is) {
  const ik::RobotModel model = Model();
  const ik::RobotModel world = PerturbedWorld(0.005, 0.0, 1);
  const Eigen::VectorXd q = TagInView(model, 1, /*second_tag=*/true);
  SimWorld w(world, TableAndMug());
  MoveTo(&w, model, q);
  const perception::RgbdFrame f = w.Capture();
  const auto tags = perception::DetectTags(f.color_bgr, perception::Intrinsics());
  ASSERT_EQ(tags.size(), 1u);
  EXPECT_EQ(tags[0].id, 26);
  const Eigen::Isometry3d X_CT_true =
      w.last_capture_truth().X_WC.inverse() * w.TrueLinkPose("hand_tag2");
  EXPECT_LT((tags[0].X_CT.translation() - X_CT_true.translation()).norm(), 0.003);
  EXPECT_LT(AngleOf(tags[0].X_CT.linear().transpose() * X_CT_true.linear()), 0.02);
  // (Only one tag: the first plate faces away, grasp_frame +y down; its 3 mm edge may show.)

  SimWorldOptions one;
  one.more_tags.clear();
  SimWorld w1(world, TableAndMug(), one);
  MoveTo(&w1, model, q);
  EXPECT_TRUE(perception::DetectTags(w1.Capture().color_bgr, perception::Intrinsics()).empty());
  const int plate2 = perception::kRobotLabelBase + model.link_index("hand_tag2_plate");
  EXPECT_GT(cv::countNonZero(w1.last_capture_truth().label == plate2), 1000);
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

TEST(SimWorldTest, AWindowIsThatPartOfTheFrame) {
  const ik::RobotModel model = Model();
  SimWorldOptions o;
  o.depth_noise = false;
  o.color_noise_sigma = 0;
  o.assumed_intrinsics.fx = 530;
  SimWorld w(model, TableAndMug(), o);
  MoveTo(&w, model, TagInView(model, 2));
  const perception::RgbdFrame full = w.Capture();
  // Around the image centre, where the head aims at the tag (TagInView): never empty.
  const cv::Rect roi(240, 190, 160, 100);
  const perception::RgbdFrame win = w.Capture(roi);
  EXPECT_EQ(w.last_capture_truth().roi_px, roi);
  EXPECT_EQ(win.intrinsics, WindowIntrinsics(o.assumed_intrinsics, roi));
  EXPECT_EQ(win.intrinsics.cx, o.assumed_intrinsics.cx - 240);
  EXPECT_EQ(win.intrinsics.width, 160);
  ASSERT_EQ(win.color_bgr.size(), cv::Size(160, 100));
  // The same pixels, but for the window's outermost ring (the edge pass looks at neighbours).
  const cv::Rect inner(1, 1, 158, 98);
  const cv::Rect inner_full(241, 191, 158, 98);
  EXPECT_EQ(cv::norm(win.depth_m(inner), full.depth_m(inner_full), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(win.color_bgr(inner), full.color_bgr(inner_full), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::countNonZero(win.depth_m > 0), 0);
  for (const cv::Rect bad : {cv::Rect(0, 0, 0, 10), cv::Rect(-1, 0, 10, 10),
                             cv::Rect(600, 0, 41, 10), cv::Rect(0, 470, 10, 11)}) {
    EXPECT_THROW(w.Capture(bad), BackendError);
  }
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
