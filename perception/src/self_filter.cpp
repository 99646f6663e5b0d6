#include "shelly/perception/self_filter.h"

#include <opencv2/imgproc.hpp>

namespace shelly::perception {

SelfFilter::SelfFilter(const ik::RobotModel& model, SelfFilterOptions options)
    : model_(model),
      padded_(RobotRenderModel::Load(model).Padded(options.padding_m)),
      options_(options) {
  if (!(options.padding_m >= 0) || options.dilate_px < 0) {
    throw PerceptionError("self filter: padding_m and dilate_px must be >= 0");
  }
}

cv::Mat SelfFilter::Apply(const cv::Mat& depth_m, const Intrinsics& K,
                          const Eigen::Isometry3d& X_WC, const Eigen::VectorXd& q_model,
                          cv::Mat* robot_mask) const {
  if (depth_m.type() != CV_32F || depth_m.cols != K.width || depth_m.rows != K.height) {
    throw PerceptionError("self filter: depth must be CV_32F and match the intrinsics' size");
  }
  std::vector<Eigen::Isometry3d> X_RL;
  model_.ForwardKinematicsAllLinks(q_model, &X_RL);
  std::vector<RenderInstance> instances;
  padded_.AppendInstances(X_RL, &instances);
  const RenderImages robot = Render(instances, K, X_WC);
  // Near side of the padded robot, spread over the dilation (the nearest robot depth around).
  cv::Mat robot_near = robot.depth_m.clone();
  robot_near.setTo(1e9f, robot.depth_m <= 0);
  if (options_.dilate_px > 0) {
    const cv::Mat kernel = cv::getStructuringElement(
        cv::MORPH_RECT, cv::Size(2 * options_.dilate_px + 1, 2 * options_.dilate_px + 1));
    cv::erode(robot_near, robot_near, kernel);  // minimum filter on depth
  }
  cv::Mat out = depth_m.clone();
  cv::Mat mask = cv::Mat::zeros(K.height, K.width, CV_8U);
  for (int v = 0; v < K.height; ++v) {
    const float* z = depth_m.ptr<float>(v);
    const float* r = robot_near.ptr<float>(v);
    float* o = out.ptr<float>(v);
    unsigned char* m = mask.ptr<unsigned char>(v);
    for (int u = 0; u < K.width; ++u) {
      if (z[u] > 0 && r[u] < 1e8f && z[u] >= r[u]) {
        o[u] = 0;
        m[u] = 255;
      }
    }
  }
  if (robot_mask) *robot_mask = mask;
  return out;
}

}  // namespace shelly::perception
