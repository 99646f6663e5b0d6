// Test fixtures shared by the SimWorld and visual-servo tests: perturbed world robots, the
// table-and-mug scene, configurations whose hand tag the head camera sees, moving the motors.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "shelly/executor/sim_world.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::executor::fixtures {

inline std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
inline std::string UrdfDir() {
  const std::string p = SHELLY_URDF;
  return p.substr(0, p.rfind('/'));
}
inline ik::RobotModel Model() { return ik::RobotModel::FromUrdfFile(SHELLY_URDF); }
inline ik::RobotModel PerturbedWorld(double sigma_t_m, double sigma_r_rad, std::uint64_t seed) {
  PerturbationOptions o;
  o.sigma_t_m = sigma_t_m;
  o.sigma_r_rad = sigma_r_rad;
  o.seed = seed;
  const PerturbationResult r = PerturbUrdf(ReadFile(SHELLY_URDF), o);
  return ik::RobotModel::FromUrdfString(r.urdf, "perturbed", UrdfDir());
}

inline constexpr double kTableTopM = 0.70;
inline SimScene TableAndMug() {
  SimScene s;
  s.boxes = TableBoxes("table", {0.55, -0.15}, {0.60, 0.80}, kTableTopM);
  s.mugs.push_back(MugOn("mug", {0.45, -0.05}, 0.70, 2.5));
  return s;
}

inline constexpr double kHeadPitch = 0.9;  // looking down at the table

// Head angles [yaw, pitch] that put p_W on the model camera's optical axis (Gauss-Newton with
// a numerical Jacobian; the test's own, independent of the servo's PointHeadAt).
inline Eigen::Vector2d AimHead(const ik::RobotModel& model, const Eigen::Vector3d& p_W) {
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
// seeded side-grasp-like poses of grasp_frame (+y up, +z horizontal) solved by IK (2 % of each
// joint's range clear of its limits) with the tag 0.4-0.9 m in front of the camera, kept when
// the hand above the table, the tag's centre and the plate's corners render as the plate
// (the table drawn too), seen at <= 60 deg, and the detector finds the tag in the render;
// the head aimed at it within 0.75 rad (its limits are 1 rad: a world robot's tag may be off).
// second_tag: the same for the hand's second tag (hand_tag2 on hand_tag2_plate, grasp_frame's -y
// side) with grasp_frame +y DOWN, where that plate faces up.
// Where `model`'s camera sees its hand tag whole at the arm joints of *q: the tag above the
// table, the head aimed at it (written into *q) within 0.75 rad, 0.4-0.9 m ahead, seen at <= 60
// deg, the tag's centre and the plate's corners rendering as the plate (TableAndMug()'s table
// drawn too, it may hide the tag), and the detector finding it in the render. Otherwise the
// criterion that failed: 1 hand low, 2 head, 3 distance/angle, 4 label, 5 detector (0: seen).
inline int ShowsTag(const ik::RobotModel& model, Eigen::VectorXd* q, bool second_tag = false) {
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  const std::string tag_link = second_tag ? "hand_tag2" : "hand_tag";
  const int plate = perception::kRobotLabelBase +
                    model.link_index(second_tag ? "hand_tag2_plate" : "hand_tag_plate");
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(*q, &X);
  const Eigen::Isometry3d X_WT = X[model.link_index(tag_link)];
  if (X_WT.translation().z() < kTableTopM + 0.08) return 1;  // the hand above the table
  const Eigen::Vector2d h = AimHead(model, X_WT.translation());
  if (h.cwiseAbs().maxCoeff() > 0.75) return 2;  // the head's limits are +-1 rad: a margin
  const Eigen::Isometry3d X_WC = head.TipPose(h);
  const Eigen::Isometry3d X_CT = X_WC.inverse() * X_WT;
  const double dist = X_CT.translation().norm();
  // z into the tag: it faces the camera when z points away from it.
  if (X_CT.translation().z() < 0.4 || dist > 0.9 ||
      X_CT.linear().col(2).dot(X_CT.translation() / dist) < 0.5)
    return 3;
  (*q)[head.model_q_indices()[0]] = h[0];
  (*q)[head.model_q_indices()[1]] = h[1];
  model.ForwardKinematicsAllLinks(*q, &X);
  std::vector<perception::RenderMesh> table;
  for (const SimBox& b : TableAndMug().boxes) {
    perception::RenderMesh rm;
    rm.mesh = collision::BoxMesh(b.size_m);
    table.push_back(rm);
  }
  std::vector<perception::RenderInstance> inst;
  for (size_t i = 0; i < table.size(); ++i) inst.push_back({&table[i], TableAndMug().boxes[i].X_WO});
  const perception::RobotRenderModel robot = perception::RobotRenderModel::Load(model);
  robot.AppendInstances(X, &inst);  // (inst points into robot's meshes)
  const perception::RenderImages img = perception::Render(inst, perception::Intrinsics(), X_WC);
  const cv::Mat& label = img.label;
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-0.04, -0.04, 0),
                                   Eigen::Vector3d(0.04, -0.04, 0), Eigen::Vector3d(0.04, 0.04, 0),
                                   Eigen::Vector3d(-0.04, 0.04, 0)}) {
    const Eigen::Vector2d px = perception::Intrinsics().Project(X_CT * p);
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= label.cols || v >= label.rows || label.at<int>(v, u) != plate) return 4;
  }
  // ... and the detector finds it (not too small or oblique).
  return perception::DetectTags(img.color_bgr, perception::Intrinsics()).size() == 1 ? 0 : 5;
}

// A configuration of `model` whose hand tag the head camera sees whole (the head aimed at it):
// seeded side-grasp-like poses of grasp_frame (+y up, +z horizontal) solved by IK (2 % of each
// joint's range clear of its limits) with the tag 0.4-0.9 m in front of the camera, kept when
// ShowsTag. second_tag: the same for the hand's second tag (hand_tag2 on hand_tag2_plate,
// grasp_frame's -y side) with grasp_frame +y DOWN, where that plate faces up.
inline Eigen::VectorXd TagInView(const ik::RobotModel& model, std::uint64_t seed,
                                 bool second_tag = false) {
  ik::SplitMix64 rng(seed);
  // Rejections, by criterion (reported when none is found).
  int n_ik = 0, n_low = 0, n_head = 0, n_pose = 0, n_label = 0, n_detect = 0;
  // Side-grasp-like poses: grasp_frame +y up (world +z), +z horizontal at a random heading,
  // over the table in front of the robot, solved by IK. There the plate (on the back of the
  // hand, facing grasp_frame +y) faces up to the head camera. Uniformly random arm
  // configurations found none in 2000 with h-hand's plate (40 mm up the hand): 1692 needed the
  // head beyond 0.75 rad, 42 had the hand low, the other 266 showed the tag too far or oblique.
  const ik::KinematicChain grasp(model, "base_link", "grasp_frame");
  ik::IkOptions iko;
  iko.tolerance_m = 1e-5;
  iko.tolerance_rad = 1e-5;
  iko.max_time_s = 0;  // deterministic
  iko.max_iterations = 2000;
  ik::LmIkSolver solver(grasp, iko);
  for (int attempt = 0; attempt < 2000; ++attempt) {
    const double yaw = rng.Uniform(-M_PI, M_PI);
    const Eigen::Vector3d z_G(std::cos(yaw), std::sin(yaw), 0), y_G(0, 0, second_tag ? -1 : 1);
    Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
    X_WG.linear() << y_G.cross(z_G), y_G, z_G;
    X_WG.translation() = Eigen::Vector3d(rng.Uniform(0.25, 0.60), rng.Uniform(-0.50, 0.05),
                                         kTableTopM + rng.Uniform(0.08, 0.45));
    Eigen::VectorXd q0(grasp.num_joints());
    for (int j = 0; j < grasp.num_joints(); ++j) {
      const double lo = grasp.lower_limits()[j], span = grasp.upper_limits()[j] - lo;
      q0[j] = rng.Uniform(lo + 0.1 * span, lo + 0.9 * span);
    }
    const ik::IkResult ikr = solver.Solve(ik::IkTarget::Pose6D(X_WG), q0);
    if (ikr.status != ik::IkStatus::kConverged && ++n_ik) continue;
    Eigen::VectorXd q = model.home_configuration();
    bool clear = true;  // 2 % of each range clear of its limits
    for (int j = 0; j < grasp.num_joints(); ++j) {
      const double lo = grasp.lower_limits()[j], span = grasp.upper_limits()[j] - lo;
      clear = clear && ikr.q[j] >= lo + 0.02 * span && ikr.q[j] <= lo + 0.98 * span;
      q[grasp.model_q_indices()[j]] = ikr.q[j];
    }
    if (!clear && ++n_ik) continue;
    const int why = ShowsTag(model, &q, second_tag);
    if (why == 0) return q;
    ++(why == 1 ? n_low : why == 2 ? n_head : why == 3 ? n_pose : why == 4 ? n_label : n_detect);
  }
  ADD_FAILURE() << "no configuration shows the tag (rejected: IK/limits " << n_ik << ", hand low "
                << n_low << ", head " << n_head << ", distance/angle " << n_pose << ", label "
                << n_label << ", detector " << n_detect << ")";
  return model.home_configuration();
}

// Moves every arm motor to the arm joints of q and the head to q's head joints; waits.
inline void MoveTo(SimWorld* w, const ik::RobotModel& model, const Eigen::VectorXd& q) {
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

}  // namespace shelly::executor::fixtures
