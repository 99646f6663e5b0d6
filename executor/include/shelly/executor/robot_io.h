// What the controller may use of a robot with a head camera: the arm's motors (ArmBackend),
// the head's motors and the camera's images. Nothing here gives the world's truth: a real
// robot's driver implements this as well as the simulator (SimWorld). SI units.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "shelly/executor/arm_backend.h"
#include "shelly/perception/camera.h"

namespace shelly::executor {

class RobotIo {
 public:
  virtual ~RobotIo() = default;
  /// The arm's motors (and the fingers), see arm_backend.h. Advance() moves the head too.
  virtual ArmBackend& arm() = 0;
  /// The head's motors: pan (head_yaw_joint), tilt (head_pitch_joint).
  virtual const std::vector<MotorParams>& head_motors() const = 0;
  /// Each head motor moves towards its target at up to its speed (order: head_motors()).
  /// @throws BackendError naming the joint for a target outside its limits or a speed not in
  ///         (0, its velocity limit]; nothing is sent then.
  virtual void SetHeadPositions(const Eigen::VectorXd& targets_rad,
                                const Eigen::VectorXd& max_speeds_rad_s) = 0;
  /// Head motor states (encoders).
  virtual void HeadStates(std::vector<MotorState>* states) const = 0;
  /// One RGB-D frame of the head camera now. `intrinsics` are the ones the controller
  /// ASSUMES (its calibration), not necessarily the camera's true ones; X_WC is left the
  /// identity: the robot does not know where its camera is; the controller sets it from its
  /// model's FK at the head encoders.
  virtual perception::RgbdFrame Capture() = 0;
  /// The window `roi_px` of the frame Capture() would give (x, y: its top-left pixel): images
  /// of the window's size, the assumed intrinsics of the window (cx - x, cy - y, the window's
  /// width and height; the same optical frame). A real camera crops; the simulator renders
  /// only the window. @throws BackendError if the window is empty or not inside the image.
  virtual perception::RgbdFrame Capture(const cv::Rect& roi_px) = 0;
};

/// The intrinsics of the window `roi_px` of an image taken with `k` (cx - x, cy - y, size).
/// @throws BackendError if the window is empty or not inside k's image.
perception::Intrinsics WindowIntrinsics(const perception::Intrinsics& k, const cv::Rect& roi_px);

}  // namespace shelly::executor
