// Removes the robot's own pixels from a depth image before they reach the map: the robot is
// rendered at the frame's joint state with every link mesh offset outward by `padding_m`
// (PadConvexShells: the padded link contains every point within padding_m of the link; MoveIt's
// mesh-filter idea), and a pixel is dropped when the padded robot covers it (mask dilated by
// `dilate_px`) and the measurement is on or behind the padded surface. Points in front of the
// robot (an object between the camera and the arm) are kept.
#pragma once

#include <vector>

#include "shelly/ik/robot_model.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::perception {

struct SelfFilterOptions {
  double padding_m = 0.02;  ///< link inflation, m (covers depth noise at 1 m and joint backlash)
  int dilate_px = 2;        ///< mask growth, pixels (silhouette and calibration slack)
};

class SelfFilter {
 public:
  /// @throws CollisionError / PerceptionError naming a missing mesh.
  SelfFilter(const ik::RobotModel& model, SelfFilterOptions options = {});
  /// Depth with the robot's pixels set to 0. `q_model`: the model's configuration at the
  /// frame's time (size num_positions()). `robot_mask` (optional) receives the removed pixels.
  cv::Mat Apply(const cv::Mat& depth_m, const Intrinsics& intrinsics, const Eigen::Isometry3d& X_WC,
                const Eigen::VectorXd& q_model, cv::Mat* robot_mask = nullptr) const;

 private:
  ik::RobotModel model_;
  RobotRenderModel padded_;
  SelfFilterOptions options_;
};

}  // namespace shelly::perception
