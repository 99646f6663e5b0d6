// The known table's outline registered in one depth frame: the camera pose that puts the
// frame's table top on the KNOWN top (its plane AND its edges), W = base_link, metres, radians.
//
// The top's plane (perception's table search on the self-filtered points, near the believed
// level and height) gives the camera's roll, pitch and height; the top's edges give its yaw and
// horizontal position. An edge pixel is a pixel on the top's plane with a neighbour that shows
// nothing or a point below the plane (the side of the top, a leg, the floor): where the top
// ends, half a pixel towards that neighbour (edge_lost_px more against nothing), placed on the
// plane through the ray there. A neighbour nearer than the plane's points by more than 2 cm, on an object on
// the top, or removed by the self-filter (the robot) hides the edge and is not one; the image's
// border is not an edge. The correction: the belief levelled about the camera's centre, moved
// to the top's height, then the turn about the vertical through the camera and the horizontal
// move (Gauss-Newton, each edge point to its nearest side of the known rectangle, outliers
// beyond 3 RMS dropped) of least squared residual, with a weak prior of no change (the weight of
// prior_points edge points) so that a direction no edge constrains (one side seen) stays the
// model's.
#pragma once

#include <Eigen/Geometry>
#include <string>

#include "shelly/perception/camera.h"

namespace shelly::perception {

/// The known top: axis-aligned in W, centre (cx, cy), size (sx, sy), top at top_z.
struct KnownTableTop {
  double cx_m = 0, cy_m = 0, sx_m = 0, sy_m = 0, top_z_m = 0;
};

struct TableOutlineOptions {
  double max_tilt_rad = 0.35;        ///< the frame's plane within this of the believed level
  double max_height_error_m = 0.15;  ///< and of the known top's height
  double plane_tolerance_m = 0.01;   ///< a pixel on the top's plane
  int neighbour_px = 1;              ///< the edge test's neighbour distance
  /// A depth camera loses the pixel next to nothing (a Kinect's do; so does the simulated
  /// camera's ApplyDepthNoise): an edge against no depth lies this much further out, pixels.
  double edge_lost_px = 1.0;
  int min_edge_points = 200;         ///< fewer edge pixels: not registered
  double max_rms_m = 0.005;          ///< the inliers' residual RMS above it: not registered
  double max_turn_rad = 0.2, max_move_m = 0.15;  ///< a correction beyond: not registered
  double prior_points = 20;  ///< the no-change prior's weight, in edge points
};

struct TableOutlineFit {
  bool ok = false;
  std::string reason;  ///< why not, or what was fitted
  /// The corrected camera pose is fix_W * X_WC (the belief); identity when not ok.
  Eigen::Isometry3d fix_W = Eigen::Isometry3d::Identity();
  int edge_points = 0;        ///< edge pixels found
  int inliers = 0;            ///< used in the last iteration
  int side_inliers[4] = {0, 0, 0, 0};  ///< per side: x min, x max, y min, y max
  double rms_m = 0;
  double tilt_rad = 0, yaw_rad = 0;  ///< the levelling turn, the turn about the vertical
  Eigen::Vector3d move_m = Eigen::Vector3d::Zero();  ///< the camera centre's move
};

/// `depth_m`: the raw frame; `filtered_m`: the same with the robot's pixels removed (0).
/// Both CV_32F of the intrinsics' size.
TableOutlineFit FitTableOutline(const cv::Mat& depth_m, const cv::Mat& filtered_m,
                                const Intrinsics& intrinsics, const Eigen::Isometry3d& X_WC,
                                const KnownTableTop& top, const TableOutlineOptions& options = {});

}  // namespace shelly::perception
