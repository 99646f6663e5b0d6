// Seeded simulated tabletop frames for tests and `shelly bench perception`: a table with a
// red cup, Shelly's right hand holding its tag plate towards the head camera, rendered from
// the head's optical frame with the depth-noise model. Knows the truth of everything.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "shelly/ik/robot_model.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::perception::bench {

struct SimOptions {
  std::uint64_t seed = 1;
  double tag_distance_m = 0.6;  ///< camera to tag
  bool noise = true;
  int supersample = 3;
};

struct SimFrame {
  RgbdFrame frame;               ///< noisy depth, colour, intrinsics, X_WC
  Eigen::VectorXd q_model;       ///< the joint state of the frame
  cv::Mat clean_depth_m;         ///< noiseless render
  cv::Mat label;                 ///< RenderMesh labels (robot: >= kRobotLabelBase)
  Eigen::Vector3d cup_center_W;  ///< truth: centre of the cup cylinder
  double cup_radius_m = 0, cup_height_m = 0;
  Eigen::Isometry3d X_WT;  ///< truth: the tag frame (hand_tag) in W
  bool tag_in_view =
      false;  ///< plate centre and corners visible; else the arm may still be in view
};

/// A triangle mesh of a closed cylinder along z, centred.
collision::TriangleMesh CylinderMesh(double radius_m, double height_m, int segments = 48);

/// How far the robot's belief (joint encoders, camera calibration) is from the world the
/// simulator rendered. Defaults: issue 7's backlash and calibration numbers.
struct BeliefError {
  std::uint64_t seed = 1;
  double joint_rad = 0.03;  ///< every movable joint off the head's: uniform in [-j, j]
  /// The believed camera pose X_WC_true * dX: a translation of exactly this length in a uniform
  /// random direction and a rotation by exactly this angle about a uniform random axis. It
  /// stands for the head joints' error as well (the head links stay rigid with the camera).
  double camera_offset_m = 0.01;
  double camera_offset_rad = 0.5 * M_PI / 180;
};

/// What the robot believes at a frame: joints and camera pose.
struct Belief {
  Eigen::VectorXd q_model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
};

/// The belief of frame `f` under `error`, seeded (error.seed): f.q_model with every joint
/// except head_yaw_joint and head_pitch_joint moved by its uniform error (not clamped to the
/// limits: an encoder may read past one), and f.frame.X_WC moved by the camera offset.
/// @throws std::invalid_argument for a negative or non-finite error.
Belief PerturbBelief(const ik::RobotModel& model, const SimFrame& f, const BeliefError& error);

class TabletopSimulator {
 public:
  explicit TabletopSimulator(const ik::RobotModel& model);
  ~TabletopSimulator();
  /// One frame; the same seed gives the same frame. The cup is 0.5-1.0 m from the camera.
  SimFrame Make(const SimOptions& options) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shelly::perception::bench
