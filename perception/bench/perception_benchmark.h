// `shelly bench perception`: over seeded noisy renders of tabletop scenes (cup 0.5-1.0 m from
// the head camera, the hand's tag at 0.6 m): self-filter and OctoMap insertion time of one
// 640x480 frame at 1 cm, the share of the arm's pixels that leak past the filter, the cup
// centre error, and the tag pose error against the renderer's truth.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace shelly::perception::bench {

struct PerceptionBenchOptions {
  std::string urdf_path;
  int frames = 10;  ///< >= 1
  std::uint64_t seed = 1;
  /// If not empty: a PNG of the first frame with its tag in view (else the first frame):
  /// colour with the detected tag and the fitted cup, and the filtered depth with the removed
  /// robot pixels in red.
  std::string png_path;
};

struct PerceptionBenchReport {
  int frames = 0;
  double self_filter_ms = 0;      ///< median
  double self_filter_arm_ms = 0;  ///< median over the frames with the arm in view (>= 5000 px)
  int frames_with_arm = 0;
  double insert_ms = 0;          ///< median, at 1 cm, free space by projection of occupied cells
  double insert_raycast_ms = 0;  ///< median, the same frames through OctoMap's ray casting
  double leak_rate = 0;  ///< robot pixels with a measurement that survive the filter / all such
  int cups_found = 0;
  double cup_error_mm = 0;  ///< mean over frames with a cup found
  double cup_error_max_mm = 0;
  int tags_in_view = 0, tags_detected = 0;
  double tag_error_mm = 0, tag_error_rad = 0;  ///< mean over detected tags
  double tag_error_max_mm = 0, tag_error_max_rad = 0;
};

PerceptionBenchReport RunPerceptionBenchmark(const PerceptionBenchOptions& options,
                                             const std::function<void(int, int)>& progress = {});

}  // namespace shelly::perception::bench
