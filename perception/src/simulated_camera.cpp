#include "shelly/perception/simulated_camera.h"

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

#include <cmath>

#include "apriltag_image.h"
#include "shelly/ik/random.h"
#include "shelly/perception/mesh_padding.h"

namespace shelly::perception {

cv::Mat Tag36h11Image(int id) {
  apriltag_family_t* family = tag36h11_create();
  if (id < 0 || id >= static_cast<int>(family->ncodes)) {
    const int n = static_cast<int>(family->ncodes);
    tag36h11_destroy(family);
    throw PerceptionError("tag id " + std::to_string(id) + " is not in tag36h11 (0.." +
                          std::to_string(n - 1) + ")");
  }
  cv::Mat out = internal::TagSquareImage(family, id);
  tag36h11_destroy(family);
  return out;
}

std::vector<TagPlate> ShellyTagPlates() {
  return {TagPlate{25, "hand_tag_plate", "hand_tag"}, TagPlate{26, "hand_tag2_plate", "hand_tag2"}};
}

RobotRenderModel RobotRenderModel::Load(const ik::RobotModel& model,
                                        const std::vector<TagPlate>& plates, double tag_size_m) {
  struct Textured {
    cv::Mat image;
    Eigen::Isometry3d X_plate_tag;
  };
  std::vector<Textured> by_link(static_cast<size_t>(model.num_links()));
  std::vector<Eigen::Isometry3d> X;
  if (!plates.empty()) model.ForwardKinematicsAllLinks(model.home_configuration(), &X);
  for (const TagPlate& t : plates) {
    for (const std::string* link : {&t.plate_link, &t.frame_link})
      if (!model.has_link(*link))
        throw PerceptionError("tag " + std::to_string(t.tag_id) + ": the robot has no link '" +
                              *link + "'");
    const int plate = model.link_index(t.plate_link);
    if (!by_link[plate].image.empty())
      throw PerceptionError("tag plate link '" + t.plate_link + "' is listed twice");
    by_link[plate].image = Tag36h11Image(t.tag_id);
    by_link[plate].X_plate_tag = X[plate].inverse() * X[model.link_index(t.frame_link)];
  }
  RobotRenderModel r;
  for (int li = 0; li < model.num_links(); ++li) {
    for (const auto& ref : model.link(li).visual_meshes) {
      Part p;
      p.link = li;
      p.X_LM = ref.X_LG;
      p.path = ref.path;
      p.mesh.mesh = collision::LoadMesh(ref.path, ref.scale);
      p.mesh.label = kRobotLabelBase + li;
      p.mesh.color_bgr = cv::Vec3b(150, 150, 150);
      const Textured& t = by_link[li];
      if (!t.image.empty()) {
        p.mesh.color_bgr = cv::Vec3b(255, 255, 255);
        p.mesh.texture_gray = t.image;
        p.mesh.texture_size_m = tag_size_m;
        p.mesh.X_MT = ref.X_LG.inverse() * t.X_plate_tag;
      }
      r.parts_.push_back(std::move(p));
    }
  }
  return r;
}

RobotRenderModel RobotRenderModel::Load(const ik::RobotModel& model) {
  std::vector<TagPlate> plates;
  for (const TagPlate& t : ShellyTagPlates())
    if (model.has_link(t.plate_link)) plates.push_back(t);
  return Load(model, plates);
}

RobotRenderModel RobotRenderModel::Load(const ik::RobotModel& model, int tag_id, double tag_size_m,
                                        const std::string& tag_plate_link,
                                        const std::string& tag_frame_link) {
  if (!model.has_link(tag_plate_link)) {
    (void)Tag36h11Image(tag_id);  // the id is still checked
    return Load(model, std::vector<TagPlate>{}, tag_size_m);
  }
  return Load(model, {TagPlate{tag_id, tag_plate_link, tag_frame_link}}, tag_size_m);
}

void RobotRenderModel::AppendInstances(const std::vector<Eigen::Isometry3d>& X_RL,
                                       std::vector<RenderInstance>* out) const {
  for (const Part& p : parts_) out->push_back(RenderInstance{&p.mesh, X_RL.at(p.link) * p.X_LM});
}

RobotRenderModel RobotRenderModel::Padded(double padding_m) const {
  RobotRenderModel r = *this;
  for (Part& p : r.parts_) {
    p.mesh.mesh = PadConvexShells(p.mesh.mesh, padding_m, p.path);
    p.mesh.texture_gray = cv::Mat();  // the filter needs the shape only
    p.mesh.texture_size_m = 0;
  }
  return r;
}

cv::Mat ApplyDepthNoise(const cv::Mat& depth_m, const cv::Mat& incidence,
                        const DepthNoiseOptions& o) {
  ik::SplitMix64 rng(o.seed);
  auto gaussian = [&rng]() {  // Box-Muller
    const double u1 = std::max(rng.Uniform01(), 1e-300), u2 = rng.Uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  };
  cv::Mat out = depth_m.clone();
  const int H = depth_m.rows, W = depth_m.cols;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const float z = depth_m.at<float>(v, u);
      float& o_z = out.at<float>(v, u);
      if (z <= 0) continue;
      bool missing = z < o.min_range_m || z > o.max_range_m;
      if (!incidence.empty() && incidence.at<float>(v, u) < o.grazing_cos) missing = true;
      for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
        const float zn = depth_m.at<float>(vv, uu);
        if (zn <= 0 || z - zn > o.edge_jump_m)
          missing = true;  // the far side of an edge, or next to nothing
      }
      const double g = gaussian();  // drawn for every valid pixel: the same seed, the same image
      if (missing) {
        o_z = 0;
        continue;
      }
      const double sigma = o.sigma_a_m + o.sigma_b_per_m * (z - o.sigma_z0_m) * (z - o.sigma_z0_m);
      double zn = z + sigma * g;
      if (o.subpixel > 0) {
        const double fb = o.disparity_focal_px * o.baseline_m;
        const double d = std::round(fb / zn * o.subpixel) / o.subpixel;
        zn = fb / d;
      }
      o_z = static_cast<float>(zn);
    }
  }
  return out;
}

}  // namespace shelly::perception
