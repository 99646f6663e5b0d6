// Pinhole camera with Brown-Conrady distortion, and RGB-D frames. Pixel coordinates (u, v):
// u to the right, v down, the centre of the top-left pixel at (0, 0). The optical frame C is
// REP 103's: z forward (depth), x right, y down. Depth in metres, 0 where missing.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

namespace shelly::perception {

/// Bad perception input: a missing, unreadable or size-mismatched image, bad intrinsics. The
/// message names the file or field.
class PerceptionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Intrinsics {
  int width = 640, height = 480;                  ///< pixels
  double fx = 523.5, fy = 523.5;                  ///< focal lengths, pixels (Shelly's head camera)
  double cx = 319.5, cy = 239.5;                  ///< optical centre, pixels (the image centre)
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;  ///< OpenCV's distortion model

  /// @throws PerceptionError naming the field if a value is not finite or out of range.
  void Validate() const;
  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  cv::Mat Distortion() const { return (cv::Mat_<double>(1, 5) << k1, k2, p1, p2, k3); }
  bool HasDistortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }
  bool operator==(const Intrinsics& o) const {
    return width == o.width && height == o.height && fx == o.fx && fy == o.fy && cx == o.cx &&
           cy == o.cy && k1 == o.k1 && k2 == o.k2 && p1 == o.p1 && p2 == o.p2 && k3 == o.k3;
  }
  /// Pixel of a point in the optical frame (no distortion applied).
  Eigen::Vector2d Project(const Eigen::Vector3d& p_C) const {
    return {fx * p_C.x() / p_C.z() + cx, fy * p_C.y() / p_C.z() + cy};
  }
  /// Pixel of a point in the optical frame through the distortion model (OpenCV's).
  Eigen::Vector2d ProjectDistorted(const Eigen::Vector3d& p_C) const {
    const double x = p_C.x() / p_C.z(), y = p_C.y() / p_C.z(), r2 = x * x + y * y;
    const double radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
    const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    return {fx * xd + cx, fy * yd + cy};
  }
  /// Point at depth z (m) on the ray of pixel (u, v) of an undistorted image, in the optical
  /// frame (PixelRays handles distortion).
  Eigen::Vector3d Unproject(double u, double v, double z) const {
    return {(u - cx) / fx * z, (v - cy) / fy * z, z};
  }
};

/// Normalised ray (x/z, y/z) of every pixel, CV_32FC2 (height x width): the pinhole inverse
/// without distortion, OpenCV's undistortPoints with it. Depth images with lens distortion
/// are unprojected through this table, so no pixel is misplaced.
cv::Mat PixelRays(const Intrinsics& intrinsics);

/// One RGB-D frame: depth (CV_32F, metres, 0 = missing), colour (CV_8UC3, BGR; may be empty),
/// intrinsics, and the pose of the optical frame in the robot's root frame.
struct RgbdFrame {
  cv::Mat depth_m;
  cv::Mat color_bgr;
  Intrinsics intrinsics;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
};

/// Reads a 16-bit depth PNG (TUM RGB-D / Kinect convention: value * scale_m_per_unit = metres,
/// default 1 mm; 0 = missing). @throws PerceptionError naming the file if it is missing,
/// unreadable, not 16-bit single channel, or not width x height. A PNG's chunks (lengths,
/// CRCs, IEND) are checked before decoding, so a truncated or corrupt PNG is this error and
/// libpng prints nothing. "IMAGE 'PATH' is not a regular file" for a directory, a device or a
/// FIFO (symlinks followed); "... is WxH pixels; at most 16384 a side is supported" for a PNG
/// header claiming more; OpenCV's decoder exceptions become this error naming the file.
cv::Mat ReadDepthPng(const std::string& path, const Intrinsics& intrinsics,
                     double scale_m_per_unit = 0.001);
/// Writes depth (metres) as a 16-bit PNG in units of scale_m_per_unit (rounded; out of range = 0).
void WriteDepthPng(const std::string& path, const cv::Mat& depth_m,
                   double scale_m_per_unit = 0.001);
/// Reads a colour PNG/JPG (BGR). @throws PerceptionError as ReadDepthPng.
cv::Mat ReadColor(const std::string& path, const Intrinsics& intrinsics);
/// The same, of any size (e.g. `shelly tag`, which takes the intrinsics from the image).
cv::Mat ReadColor(const std::string& path);

}  // namespace shelly::perception
