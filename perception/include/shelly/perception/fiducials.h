// AprilTag detection (Debian's libapriltag) and pose estimation. The tag frame T: origin at
// the centre of the black square, x right and y down as the tag's image is printed, z into
// the tag (away from a camera that sees it). Poses are of T in the camera's optical frame C.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"
#include "shelly/perception/camera.h"

namespace shelly::perception {

struct TagDetection {
  std::string family;
  int id = -1;
  int hamming = 0;               ///< bits corrected
  double decision_margin = 0.0;  ///< libapriltag's decoding quality
  /// Image corners (pixels) of the black square: T's (-s/2, -s/2), (s/2, -s/2), (s/2, s/2),
  /// (-s/2, s/2), i.e. top-left, top-right, bottom-right, bottom-left of the printed tag.
  std::array<Eigen::Vector2d, 4> corners_px;
  Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();  ///< metres
  double reprojection_error_px = 0.0;  ///< RMS over the four corners after refinement
  /// What became of the photometric corner refinement (TagDetectorOptions::refine_photometric):
  /// kOff (not asked for), kSkippedDistortion (lens distortion: the model is a homography),
  /// kRefined (corners and pose from the ECC alignment), kFailed (ECC did not converge, or
  /// moved a corner more than max_refinement_shift_px, or no pose fits the refined corners:
  /// corners and pose are libapriltag's, refinement_error says why).
  enum class Refinement { kOff, kSkippedDistortion, kRefined, kFailed };
  Refinement refinement = Refinement::kOff;
  std::string refinement_error;  ///< empty unless kFailed
};

struct TagDetectorOptions {
  std::string family = "tag36h11";  ///< tag36h11, tag25h9, tag16h5, tagStandard41h12
  double tag_size_m = 0.070;        ///< side of the black square, metres (> 0)
  float quad_decimate = 2.0f;  ///< > 0; quads found at 1/2 resolution (libapriltag's default; more
                               ///< robust to aliased edges), corners refined at full resolution
  int threads = 1;
  /// Refine the corners by aligning the printed pattern to the image (ECC, all edge pixels);
  /// skipped for images with lens distortion (the model is a homography).
  bool refine_photometric = true;
  /// A refinement that moves a corner farther than this (pixels, >= 0) from libapriltag's is
  /// rejected (kFailed): ECC converged to another alignment.
  double max_refinement_shift_px = 2.0;
};

/// Every tag in an 8-bit grey, BGR or BGRA image. Pose: the better of the two IPPE solutions
/// of the planar ambiguity (OpenCV SOLVEPNP_IPPE_SQUARE), refined by Levenberg-Marquardt on the
/// four corners (solvePnPRefineLM), distortion included. An image smaller than
/// 3 ceil(quad_decimate) pixels (at least 3) in width or height holds no tag: the result is
/// empty and libapriltag is not called (it reads out of bounds on such images and crashes).
/// @throws PerceptionError for an unknown family, bad intrinsics or options, an empty image,
///         an image of another type (named), or an image whose size is not the intrinsics'.
std::vector<TagDetection> DetectTags(const cv::Mat& image, const Intrinsics& intrinsics,
                                     const TagDetectorOptions& options = {});

/// The hand's pose in W from a tag seen by a camera at X_WC: X_WH = X_WC X_CT X_TH, where X_TH
/// is the URDF's fixed transform from the tag's frame link to the hand link.
/// @throws ik::ModelError if a link is unknown; PerceptionError if the two links are not
///         rigidly connected (their relative pose changes with the joints).
Eigen::Isometry3d HandPoseFromTag(const ik::RobotModel& model, const Eigen::Isometry3d& X_WC,
                                  const Eigen::Isometry3d& X_CT,
                                  const std::string& tag_link = "hand_tag",
                                  const std::string& hand_link = "grabPositionHandR");

}  // namespace shelly::perception
