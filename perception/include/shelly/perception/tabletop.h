// Table and cup from a (self-filtered) depth frame, in the robot's root frame W: the table
// plane by seeded RANSAC (refined by least squares on its inliers), then the points above it
// clustered, and the cup as a vertical cylinder fitted to the largest cluster (circle fit on
// the plane, geometric, so that the half of the cup the camera sees is enough).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "shelly/perception/camera.h"

namespace shelly::perception {

/// Points (W, metres) of the valid pixels of a depth frame, every `stride`-th pixel.
std::vector<Eigen::Vector3d> DepthToPoints(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                                           const Eigen::Isometry3d& X_WC, int stride = 1);

struct TabletopOptions {
  std::uint64_t seed = 1;
  int ransac_iterations = 300;
  double plane_tolerance_m = 0.008;
  double max_tilt_rad = 0.35;          ///< table normal within this of W's +z
  double min_object_height_m = 0.012;  ///< above the plane
  double max_object_height_m = 0.40;
  double cluster_cell_m = 0.015;  ///< grid-connectivity clustering
  int min_cluster_points = 150;
  double rim_band_m = 0.012;  ///< points this close below the top belong to the rim and top
};

struct Tabletop {
  bool table_found = false;
  Eigen::Vector3d normal_W = Eigen::Vector3d::UnitZ();  ///< unit, up
  double offset_m = 0.0;                                ///< plane: n.p = offset
  int table_inliers = 0;
  bool cup_found = false;
  Eigen::Vector3d cup_center_W = Eigen::Vector3d::Zero();  ///< centre of the cylinder (half height)
  double cup_radius_m = 0.0;
  double cup_height_m = 0.0;
  int cup_points = 0;
};

/// Expected failures (no table, no cup) are flags in the result.
Tabletop DetectTabletop(const std::vector<Eigen::Vector3d>& points_W,
                        const TabletopOptions& options = {});

}  // namespace shelly::perception
