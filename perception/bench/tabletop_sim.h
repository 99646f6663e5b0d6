// Seeded simulated tabletop frames for tests and `shelly bench perception`: a table with a
// red cup, Shelly's right hand holding its tag plate towards the head camera, rendered from
// the head's optical frame with the depth-noise model. Knows the truth of everything.
#pragma once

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
