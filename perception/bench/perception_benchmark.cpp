#include "perception_benchmark.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "shelly/perception/fiducials.h"
#include "shelly/perception/occupancy_map.h"
#include "shelly/perception/self_filter.h"
#include "shelly/perception/tabletop.h"
#include "tabletop_sim.h"

namespace shelly::perception::bench {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

PerceptionBenchReport RunPerceptionBenchmark(const PerceptionBenchOptions& opt,
                                             const std::function<void(int, int)>& progress) {
  if (opt.frames < 1) throw std::invalid_argument("perception bench: frames must be >= 1");
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(opt.urdf_path);
  const TabletopSimulator sim(model);
  const SelfFilter filter(model);
  PerceptionBenchReport rep;
  std::vector<double> filter_ms, insert_ms, raycast_ms, filter_arm_ms;
  long robot_px = 0, leaked_px = 0;
  for (int k = 0; k < opt.frames; ++k) {
    SimOptions so;
    so.seed = opt.seed + static_cast<std::uint64_t>(k);
    const SimFrame f = sim.Make(so);
    const Intrinsics& K = f.frame.intrinsics;
    auto t0 = Clock::now();
    const cv::Mat filtered = filter.Apply(f.frame.depth_m, K, f.frame.X_WC, f.q_model);
    filter_ms.push_back(Ms(t0));
    OccupancyMap map;
    t0 = Clock::now();
    map.Insert(filtered, K, f.frame.X_WC);
    insert_ms.push_back(Ms(t0));
    MapOptions ray;
    ray.free_space = MapOptions::FreeSpace::kRayCast;
    OccupancyMap ray_map(ray);
    t0 = Clock::now();
    ray_map.Insert(filtered, K, f.frame.X_WC);
    raycast_ms.push_back(Ms(t0));
    long frame_robot_px = 0;
    for (int v = 0; v < K.height; ++v) {
      for (int u = 0; u < K.width; ++u) {
        if (!IsRobotLabel(f.label.at<int>(v, u)) || !(f.frame.depth_m.at<float>(v, u) > 0)) continue;
        ++frame_robot_px;
        leaked_px += filtered.at<float>(v, u) > 0;
      }
    }
    robot_px += frame_robot_px;
    if (frame_robot_px >= 5000) {
      ++rep.frames_with_arm;
      filter_arm_ms.push_back(filter_ms.back());
    }
    const Tabletop tt = DetectTabletop(DepthToPoints(filtered, K, f.frame.X_WC, 1));
    if (tt.cup_found) {
      const double e = (tt.cup_center_W - f.cup_center_W).norm() * 1e3;
      ++rep.cups_found;
      rep.cup_error_mm += e;
      rep.cup_error_max_mm = std::max(rep.cup_error_max_mm, e);
    }
    if (f.tag_in_view) {
      ++rep.tags_in_view;
      for (const TagDetection& d : DetectTags(f.frame.color_bgr, K)) {
        if (d.id != 25) continue;
        const Eigen::Isometry3d X_WT = f.frame.X_WC * d.X_CT;
        const double et = (X_WT.translation() - f.X_WT.translation()).norm() * 1e3;
        const double er = Eigen::AngleAxisd(X_WT.linear() * f.X_WT.linear().transpose()).angle();
        ++rep.tags_detected;
        rep.tag_error_mm += et;
        rep.tag_error_rad += er;
        rep.tag_error_max_mm = std::max(rep.tag_error_max_mm, et);
        rep.tag_error_max_rad = std::max(rep.tag_error_max_rad, er);
      }
    }
    if (progress) progress(k + 1, opt.frames);
  }
  rep.frames = opt.frames;
  rep.self_filter_ms = Median(filter_ms);
  rep.self_filter_arm_ms = Median(filter_arm_ms);
  rep.insert_ms = Median(insert_ms);
  rep.insert_raycast_ms = Median(raycast_ms);
  rep.leak_rate = robot_px ? static_cast<double>(leaked_px) / robot_px : 0.0;
  if (rep.cups_found) rep.cup_error_mm /= rep.cups_found;
  if (rep.tags_detected) {
    rep.tag_error_mm /= rep.tags_detected;
    rep.tag_error_rad /= rep.tags_detected;
  }
  return rep;
}

}  // namespace shelly::perception::bench
