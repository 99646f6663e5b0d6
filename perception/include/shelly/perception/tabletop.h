// The table, the objects on it and the mug with its handle, from (self-filtered) points in the
// robot's root frame W (base_link: x forward, y left, z up; metres, radians).
//
// Table: seeded sequential RANSAC, largest plane first, each refined by least squares on its
// inliers; a plane is the table only if its normal is within max_tilt_rad of +z and its height
// (the z of its inliers' mean) lies in [min_table_height_m, max_table_height_m]. A plane that
// fails either test (a slanted box face, the floor, a wall) is refused, reported, its points
// set aside and the next largest tried (up to four planes of min_table_points or more).
// Objects: the points above the table and over it, clustered by grid connectivity; each has an
// axis-aligned box in W whose bottom is lowered to the table.
// Cup: the objects that pass a vertical-cylinder test (circle fit of the side wall: algebraic,
// then geometric Gauss-Newton with shrinking inlier bands, so that a handle does not pull it):
// radius, height, fit RMS and the angle of the wall seen all within the options' limits; where
// the wall fails it (a mug seen from above), the circle of the top's outline instead, under its
// own coverage and RMS limits; the one with the lowest RMS is the cup. Handle: the cup's points 6-45 mm outside its wall; its
// direction about the cup axis and its centre (the grasp point), or "not seen" with the reason.
// Every expected failure is a status with a reason in the result, never an exception.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include "shelly/perception/camera.h"

namespace shelly::perception {

/// Points (W, metres) of the valid pixels of a depth frame, every `stride`-th pixel.
std::vector<Eigen::Vector3d> DepthToPoints(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                                           const Eigen::Isometry3d& X_WC, int stride = 1);

/// Points of several frames fused on a voxel grid: one point per occupied voxel, the mean of
/// the points that fell in it (the memory is bounded by the scene, not by the frame count).
class PointFusion {
 public:
  /// @throws PerceptionError unless voxel_m is finite and in [1e-4, 0.1].
  explicit PointFusion(double voxel_m = 0.002);
  /// Adds points in W; non-finite points are skipped and counted (skipped()).
  void Add(const std::vector<Eigen::Vector3d>& points_W);
  /// One point per voxel, ordered by voxel index (the same input gives the same output).
  std::vector<Eigen::Vector3d> Points() const;
  size_t voxels() const { return used_; }
  long added() const { return added_; }
  long skipped() const { return skipped_; }

 private:
  // The voxels in an open-addressing table (linear probing, at most half full): a slot's key is
  // its voxel's packed index (PackVoxel, never 0) or 0 for an empty slot, beside the voxel's
  // sums. Each voxel's points are summed in the order they were added (as a map's would be).
  struct Slot {
    std::uint64_t key = 0;
    int count = 0;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  };
  Slot& SlotFor(std::uint64_t key);
  void Grow();
  double voxel_m_;
  std::vector<Slot> slots_;
  size_t used_ = 0;
  long added_ = 0, skipped_ = 0;
};

struct TabletopOptions {
  std::uint64_t seed = 1;
  int ransac_iterations = 400;  ///< per plane tried
  double plane_tolerance_m = 0.008;
  double max_tilt_rad = 10.0 * 3.14159265358979323846 / 180;  ///< table normal within this of +z
  double min_table_height_m = 0.40;                           ///< in W (base_link)
  double max_table_height_m = 1.20;
  int min_table_points = 1000;
  double min_object_height_m = 0.012;  ///< above the plane
  double max_object_height_m = 0.40;
  double cluster_cell_m = 0.015;  ///< grid-connectivity clustering (26 neighbours)
  int min_cluster_points = 150;   ///< smaller clusters are counted, not reported as objects
  double rim_band_m = 0.012;      ///< points this close below the top belong to the rim and top
  // The cup test.
  double min_cup_radius_m = 0.025, max_cup_radius_m = 0.060;
  double min_cup_height_m = 0.05, max_cup_height_m = 0.15;
  double max_cup_rms_m = 0.003;
  double min_wall_coverage_rad = 0.5 * 3.14159265358979323846;  ///< angle of the wall seen
  double max_unexplained_fraction = 0.15;  ///< wall points neither on the circle nor a handle
  // The cup test on the top's outline, tried when the side wall's fails (a mug seen from above:
  // its wall at grazing incidence): the outline's circle must cover this angle and fit within
  // this RMS (and pass the radius, height and unexplained tests above).
  double min_top_coverage_rad = 1.8 * 3.14159265358979323846;  ///< 324 deg
  double max_top_rms_m = 0.002;
  // The handle: points this far outside the fitted wall, below the rim.
  double handle_min_offset_m = 0.006, handle_max_offset_m = 0.045;
  int min_handle_points = 30;
  double min_handle_height_m = 0.020;  ///< vertical extent of its points, else "not seen"
  double min_handle_reach_m = 0.015;   ///< how far its points reach outside the wall
};

/// A plane RANSAC found: unit normal (up), height = z of its inliers' mean, inliers counted.
struct PlaneCandidate {
  Eigen::Vector3d normal_W = Eigen::Vector3d::UnitZ();
  double height_m = 0;
  int inliers = 0;
  double tilt_rad = 0;  ///< angle of the normal from +z
};

/// A cluster of points above the table.
struct TabletopObject {
  Eigen::Vector3d min_W = Eigen::Vector3d::Zero();  ///< axis-aligned box in W; min z = table
  Eigen::Vector3d max_W = Eigen::Vector3d::Zero();
  int points = 0;
  double height_m = 0;  ///< highest point above the table
  /// The cylinder fit of its wall (NaN if it had too few wall points to fit).
  double radius_m = std::numeric_limits<double>::quiet_NaN();
  double rms_m = std::numeric_limits<double>::quiet_NaN();
  double coverage_rad = std::numeric_limits<double>::quiet_NaN();
  /// The fitted axis's point on the table plane.
  Eigen::Vector3d axis_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  bool is_cup_shaped = false;
  /// The circle above is the top's outline (the side wall failed the cup test; coverage and
  /// RMS are the outline's), not the side wall's.
  bool fit_on_top = false;
  std::string cup_test;  ///< why it is not a cup ("" if it passes)
};

enum class HandleStatus { kNoCup, kFound, kNotSeen };
const char* ToString(HandleStatus status);

struct Tabletop {
  bool table_found = false;
  std::string table_reason;                             ///< why not, if not found
  Eigen::Vector3d normal_W = Eigen::Vector3d::UnitZ();  ///< unit, up
  double offset_m = 0.0;                                ///< plane: n.p = offset
  double table_height_m = 0.0;                          ///< z of the inliers' mean
  int table_inliers = 0;
  /// The largest refused plane (tilted or at an implausible height) with more inliers than the
  /// table (or any, if there is no table); refused_reason says why it was refused.
  bool plane_refused = false;
  PlaneCandidate refused_plane;
  std::string refused_reason;

  std::vector<TabletopObject> objects;               ///< largest first
  int small_clusters = 0, small_cluster_points = 0;  ///< below min_cluster_points

  bool cup_found = false;
  std::string cup_reason;  ///< why there is no cup (every object's failed test), if none
  int cup_object = -1;     ///< index into objects
  Eigen::Vector3d cup_center_W = Eigen::Vector3d::Zero();  ///< centre of the cylinder (half height)
  double cup_radius_m = 0.0;
  double cup_height_m = 0.0;
  double cup_rms_m = 0.0;
  double cup_coverage_rad = 0.0;
  bool cup_fit_on_top = false;  ///< the cup's circle is its top's outline (TabletopObject)
  int cup_points = 0;
  int cup_candidates = 0;  ///< objects that passed the cup test

  HandleStatus handle_status = HandleStatus::kNoCup;
  std::string handle_reason;  ///< why not seen
  /// From the axis towards the handle: the angle about +z from +x of W, in (-pi, pi].
  double handle_direction_rad = 0;
  /// The handle's centre: on the axis's side at handle_direction_rad, midway between the wall
  /// and the handle's outermost points (95th percentile of their distance from the axis), at
  /// the middle of their vertical extent (5th to 95th percentile).
  Eigen::Vector3d handle_grasp_point_W = Eigen::Vector3d::Zero();
  int handle_points = 0;
  /// When the handle is not seen but some of its points are (at least min_handle_points, too
  /// little of its height or reach): their direction about +z from +x of W, as
  /// handle_direction_rad would be; NaN otherwise (and when the handle is found).
  double handle_seen_direction_rad = std::numeric_limits<double>::quiet_NaN();
};

/// Expected failures (no table, no cup, handle not seen) are statuses with reasons.
Tabletop DetectTabletop(const std::vector<Eigen::Vector3d>& points_W,
                        const TabletopOptions& options = {});

}  // namespace shelly::perception
