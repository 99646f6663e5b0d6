// The simulated head camera: Shelly's meshes (the hand's tag plate textured with its
// AprilTag) plus scene meshes, rendered from the head's optical frame, with a seeded Kinect
// depth-noise model.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"
#include "shelly/perception/renderer.h"

namespace shelly::perception {

/// Robot surfaces are labelled kRobotLabelBase + link index; scene objects use 1..999.
constexpr int kRobotLabelBase = 1000;
inline bool IsRobotLabel(int label) { return label >= kRobotLabelBase; }

/// The AprilTag 36h11 `id` as an 8 x 8 image of its black-bordered square (one pixel a bit
/// cell; 0 black, 255 white), from Debian's libapriltag. @throws PerceptionError if out of range.
cv::Mat Tag36h11Image(int id);

/// A tag plate of the robot: the link `plate_link` is white with the AprilTag 36h11 `tag_id` on
/// the face of frame `frame_link` (its z = 0 plane, centred on its origin, the tag image's x
/// along the frame's x and its y along y: perception's tag convention, z into the plate).
struct TagPlate {
  int tag_id = 25;
  std::string plate_link = "hand_tag_plate";
  std::string frame_link = "hand_tag";
};
/// Shelly's hand plates: tag 25 on hand_tag_plate (grasp_frame's +y side) and tag 26 on
/// hand_tag2_plate (its -y side).
std::vector<TagPlate> ShellyTagPlates();

class RobotRenderModel {
 public:
  /// One RenderMesh per visual mesh of every link; each plate of `plates` is white with its
  /// tag (black square of `tag_size_m`). @throws CollisionError / PerceptionError naming a
  /// missing mesh, a plate or tag link the model lacks, a tag id outside tag36h11, or a plate
  /// link listed twice.
  static RobotRenderModel Load(const ik::RobotModel& model, const std::vector<TagPlate>& plates,
                               double tag_size_m = 0.070);
  /// The plates of ShellyTagPlates() whose plate link the model has (a robot without them,
  /// e.g. a test robot, renders untextured).
  static RobotRenderModel Load(const ik::RobotModel& model);
  /// One plate: `tag_plate_link` with the tag `tag_id` on the face of frame `tag_frame_link`
  /// (no texture when the model lacks `tag_plate_link`). Every other link, another tag plate
  /// included, is plain grey.
  static RobotRenderModel Load(const ik::RobotModel& model, int tag_id,
                               double tag_size_m = 0.070,
                               const std::string& tag_plate_link = "hand_tag_plate",
                               const std::string& tag_frame_link = "hand_tag");
  /// Instances at the link poses X_RL (from RobotModel::ForwardKinematicsAllLinks), in W = R.
  void AppendInstances(const std::vector<Eigen::Isometry3d>& X_RL,
                       std::vector<RenderInstance>* out) const;
  /// Same with every link mesh offset outward by `padding_m` (PadConvexShells: contains every
  /// point within padding_m of the link's surface), untextured, for the self-filter.
  /// @throws PerceptionError naming the mesh file if a mesh is not made of closed convex shells.
  RobotRenderModel Padded(double padding_m) const;
  /// Number of meshes (parts), and part k's link index, mesh file and mesh (in its frame M;
  /// X_LM places it in the link), for tests.
  int num_parts() const { return static_cast<int>(parts_.size()); }
  int part_link(int k) const { return parts_.at(k).link; }
  const std::string& part_path(int k) const { return parts_.at(k).path; }
  const collision::TriangleMesh& part_mesh(int k) const { return parts_.at(k).mesh.mesh; }

 private:
  struct Part {
    int link;
    std::string path;
    Eigen::Isometry3d X_LM;
    RenderMesh mesh;
  };
  std::vector<Part> parts_;
};

struct DepthNoiseOptions {
  std::uint64_t seed = 1;
  /// Axial sigma(z) = a + b (z - z0)^2 metres (Nguyen, Izadi, Lovell 2012, Kinect).
  double sigma_a_m = 0.0012, sigma_b_per_m = 0.0019, sigma_z0_m = 0.4;
  /// Disparity quantisation: d = f b / z rounded to 1/subpixel px (0 disables).
  double disparity_focal_px = 580.0, baseline_m = 0.075, subpixel = 8.0;
  double min_range_m = 0.4, max_range_m = 4.0;  ///< outside: missing (0)
  double edge_jump_m = 0.04;  ///< a pixel farther than a neighbour by more than this is missing
  double grazing_cos = 0.2;   ///< |cos incidence| below this (about 78 degrees): missing
};

/// Applies the noise model to a rendered depth image (uses `incidence` for grazing angles).
cv::Mat ApplyDepthNoise(const cv::Mat& depth_m, const cv::Mat& incidence,
                        const DepthNoiseOptions& options);

}  // namespace shelly::perception
