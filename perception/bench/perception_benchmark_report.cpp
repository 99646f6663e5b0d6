#include "perception_benchmark_report.h"

#include <algorithm>
#include <cmath>

namespace shelly::perception::bench {
namespace {

using shelly::bench::Goal;
using shelly::bench::Num;
using shelly::bench::Printf;

}  // namespace

std::vector<PerceptionBenchGoal> EvaluateGoals(const PerceptionBenchOptions& options,
                                               const PerceptionBenchReport& r) {
  return {Goal("self_filter_plus_insert_ms",
               std::max(r.self_filter_ms, r.self_filter_arm_ms) + r.insert_ms, "<=", 30.0),
          Goal("leak_rate", r.leak_rate, "<", 0.01),
          Goal("cups_found", r.cups_found, ">=", r.frames),
          Goal("cup_error_max_mm", r.cup_error_max_mm, "<=", 3.0),
          Goal("tags_detected", r.tags_detected, ">=", r.tags_in_view),
          Goal("tag_error_max_mm", r.tag_error_max_mm, "<=", 2.0),
          Goal("tag_error_max_rad", r.tag_error_max_rad, "<=", 0.01),
          Goal("leak_rate_max", r.leak_rate_max, "<", 0.01),
          Goal("render_ms", r.render_ms, "<=", 50.0),
          Goal("handle_error_max_deg", r.handle_error_max_deg, "<=", 5.0),
          Goal("tags_in_view", r.tags_in_view, ">=", options.tag_frames),
          Goal("tag_detect_ms", r.tag_detect_ms, "<=", 10.0),
          Goal("tag_timing_tags_found", r.tag_timing_tags_found, ">=", 5)};
}

void PrintReport(std::ostream& out, const PerceptionBenchOptions& options,
                 const PerceptionBenchReport& r) {
  Printf(out, "perception benchmark: %d seeded noisy 640x480 tabletop frames (seed %llu)\n",
         r.frames, static_cast<unsigned long long>(options.seed));
  Printf(out,
         "  self-filter %.2f ms (all frames), %.2f ms (arm in view, %d frames), OctoMap "
         "insert at 1 cm %.2f ms (medians)\n",
         r.self_filter_ms, r.self_filter_arm_ms, r.frames_with_arm, r.insert_ms);
  Printf(out, "  (OctoMap's own ray casting of the same frames, discretized + lazy: %.1f ms)\n",
         r.insert_raycast_ms);
  Printf(out,
         "  render (depth + colour, table + cup + robot) %.1f ms, 1x with 3x3 samples at "
         "edges (full 3x3 supersampling: %.1f ms) (medians)\n",
         r.render_ms, r.render_supersample3_ms);
  Printf(out,
         "  self-filter padding %.3f m; its belief is off by up to %.3f rad a joint and the "
         "camera by %.3f m / %.4f rad\n",
         r.padding_m, r.joint_perturbation_rad, r.camera_offset_m, r.camera_offset_rad);
  Printf(out, "  arm pixels leaking into the map %.3f %% (worst frame %.3f %%)\n",
         100.0 * r.leak_rate, 100.0 * r.leak_rate_max);
  Printf(out, "  table pixels dropped %.2f %%, within %d px of the robot %.2f %%\n",
         100.0 * r.table_dropped_rate, kTableBandPx, 100.0 * r.table_near_arm_dropped_rate);
  Printf(out, "  cup found %d / %d, centre error mean %.2f mm, max %.2f mm\n", r.cups_found,
         r.frames, r.cup_error_mm, r.cup_error_max_mm);
  Printf(out, "  mug handle found %d, not seen %d; direction error mean %.2f deg, max %.2f deg\n",
         r.handles_found, r.handles_not_seen, r.handle_error_deg, r.handle_error_max_deg);
  Printf(out,
         "  tag in view %d, detected %d, error mean %.3f mm / %.4f rad, max %.3f mm / "
         "%.4f rad\n",
         r.tags_in_view, r.tags_detected, r.tag_error_mm, r.tag_error_rad, r.tag_error_max_mm,
         r.tag_error_max_rad);
  Printf(out,
         "  (tag error: the frames above with the tag and its margin in view, %d had the arm "
         "across the margin; then %d frames made with the hand posed for it, until %d)\n",
         r.tags_margin_hidden, r.tag_frames_simulated, options.tag_frames);
  Printf(out,
         "  tag detection, 640x480 with 5 tags (%d found), medians of %d runs: TagDetector "
         "%.2f ms, libapriltag alone %.2f ms\n",
         r.tag_timing_tags_found, r.tag_timing_runs, r.tag_detect_ms, r.apriltag_only_ms);
  shelly::bench::PrintGoals(out, EvaluateGoals(options, r));
}

nlohmann::json ReportJson(const PerceptionBenchOptions& options, const PerceptionBenchReport& r) {
  nlohmann::json j;
  j["frames"] = r.frames;
  j["seed"] = options.seed;
  j["self_filter_ms"] = Num(r.self_filter_ms);
  j["self_filter_arm_in_view_ms"] = Num(r.self_filter_arm_ms);
  j["frames_with_arm"] = r.frames_with_arm;
  j["insert_ms"] = Num(r.insert_ms);
  j["insert_raycast_ms"] = Num(r.insert_raycast_ms);
  j["render_ms"] = Num(r.render_ms);
  j["render_supersample3_ms"] = Num(r.render_supersample3_ms);
  j["leak_rate"] = Num(r.leak_rate);
  j["leak_rate_max"] = Num(r.leak_rate_max);
  j["perturbation"] = {{"joint_rad", Num(r.joint_perturbation_rad)},
                       {"camera_offset_m", Num(r.camera_offset_m)},
                       {"camera_offset_rad", Num(r.camera_offset_rad)}};
  j["padding_m"] = Num(r.padding_m);
  j["joint_perturbation_rad"] = Num(r.joint_perturbation_rad);
  j["camera_offset_m"] = Num(r.camera_offset_m);
  j["camera_offset_rad"] = Num(r.camera_offset_rad);
  j["table_dropped_rate"] = Num(r.table_dropped_rate);
  j["table_near_arm_dropped_rate"] = Num(r.table_near_arm_dropped_rate);
  j["cups_found"] = r.cups_found;
  j["cup_error_mm"] = Num(r.cup_error_mm);
  j["cup_error_max_mm"] = Num(r.cup_error_max_mm);
  j["handles_found"] = r.handles_found;
  j["handles_not_seen"] = r.handles_not_seen;
  j["handle_error_deg"] = Num(r.handle_error_deg);
  j["handle_error_max_deg"] = Num(r.handle_error_max_deg);
  j["tags_in_view"] = r.tags_in_view;
  j["tags_detected"] = r.tags_detected;
  j["tag_error_mm"] = Num(r.tag_error_mm);
  j["tag_error_rad"] = Num(r.tag_error_rad);
  j["tag_error_max_mm"] = Num(r.tag_error_max_mm);
  j["tag_error_max_rad"] = Num(r.tag_error_max_rad);
  j["tag_frames"] = options.tag_frames;
  j["tag_frames_simulated"] = r.tag_frames_simulated;
  j["tags_margin_hidden"] = r.tags_margin_hidden;
  j["tag_detect_ms"] = Num(r.tag_detect_ms);
  j["apriltag_only_ms"] = Num(r.apriltag_only_ms);
  j["tag_timing_runs"] = r.tag_timing_runs;
  j["tag_timing_tags_found"] = r.tag_timing_tags_found;
  shelly::bench::AddGoalsJson(EvaluateGoals(options, r), &j);
  return j;
}

}  // namespace shelly::perception::bench
