// `shelly tag`, `shelly simulate` and `shelly map`.
//
// Frame layout (the one 'simulate' writes and 'map' reads), per frame NNNN (0000..9999):
//   NNNN.depth.png  16-bit depth, millimetres (0 = missing)
//   NNNN.color.png  colour
//   NNNN.joints     "joint_name radians" a line, every movable joint of the URDF once: the
//                   camera pose is the head's FK at that state, the self-filter renders it
//   NNNN.truth      the simulated cup (written by simulate, not read by map)
// or, instead of NNNN.joints, NNNN.pose: "tx ty tz qx qy qz qw", the optical frame in
// base_link (no self-filter). 'simulate --layout tum' writes, and 'map' reads, the TUM RGB-D
// layout: rgb.txt, depth.txt, groundtruth.txt, rgb/ and depth/ (5000 units per metre).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "commands.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/random.h"
#include "shelly/ik/robot_model.h"
#include "shelly/perception/camera.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/occupancy_map.h"
#include "shelly/perception/self_filter.h"
#include "shelly/perception/tabletop.h"
#include "tabletop_sim.h"

namespace shelly::cli {
namespace {
namespace fs = std::filesystem;

// --fx --fy --cx --cy --k1 --k2 --p1 --p2 --k3 (pixels; distortion unitless).
struct IntrinsicsFlags {
  std::map<std::string, std::string> values;
};

void AddIntrinsicsFlags(CLI::App* app, IntrinsicsFlags* flags) {
  static const char* names[] = {"--fx", "--fy", "--cx", "--cy", "--k1",
                                "--k2", "--p1", "--p2", "--k3"};
  for (const char* name : names) {
    const std::string n = name;
    const bool pixels = n[2] == 'f' || n[2] == 'c';
    app->add_option(n, flags->values[n],
                    pixels ? (n[2] == 'f' ? "focal length, px, in [1, 1e5] (default 523.5, "
                                            "Shelly's head camera)"
                                          : "optical centre, px, in [0, 1e4] (default: the image "
                                            "centre)")
                           : (n[2] == 'k' ? "OpenCV radial distortion coefficient, in [-100, 100] "
                                            "(default 0)"
                                          : "OpenCV tangential distortion coefficient, in [-1, 1] "
                                            "(default 0)"))
        ->type_name(pixels ? "PX" : "K");
  }
}

void ApplyIntrinsics(const IntrinsicsFlags& flags, perception::Intrinsics* K) {
  const std::pair<const char*, double*> fields[] = {
      {"--fx", &K->fx}, {"--fy", &K->fy}, {"--cx", &K->cx}, {"--cy", &K->cy}, {"--k1", &K->k1},
      {"--k2", &K->k2}, {"--p1", &K->p1}, {"--p2", &K->p2}, {"--k3", &K->k3}};
  for (const auto& [flag, value] : fields) {
    const auto it = flags.values.find(flag);
    if (it == flags.values.end() || it->second.empty()) continue;
    const char kind = flag[2];  // f, c, k or p
    if (kind == 'f') {
      *value = ParseInRange(it->second, flag, 1.0, 1e5, "px");
    } else if (kind == 'c') {
      *value = ParseInRange(it->second, flag, 0.0, 1e4, "px");
    } else if (kind == 'k') {
      *value = ParseInRange(it->second, flag, -100.0, 100.0, "");
    } else {
      *value = ParseInRange(it->second, flag, -1.0, 1.0, "");
    }
  }
  K->Validate();
}

struct TagFlags {
  std::string image, size = "0.07", family = "tag36h11";
  IntrinsicsFlags intrinsics;
  bool json = false;
};

int RunTag(const TagFlags& f) {
  perception::TagDetectorOptions o;
  o.tag_size_m = ParseInRange(f.size, "--size", 1e-4, 10.0, "m");
  o.family = f.family;
  const auto& families = perception::TagFamilies();
  if (std::find(families.begin(), families.end(), f.family) == families.end()) {
    std::string all;
    for (const auto& name : families) all += (all.empty() ? "" : ", ") + name;
    throw UsageError("--family: '" + f.family + "' is not one of " + all);
  }
  const cv::Mat image = perception::ReadColor(f.image);  // PerceptionError naming the file
  perception::Intrinsics K;
  K.width = image.cols;
  K.height = image.rows;
  K.cx = (image.cols - 1) / 2.0;
  K.cy = (image.rows - 1) / 2.0;
  ApplyIntrinsics(f.intrinsics, &K);
  const auto dets = perception::DetectTags(image, K, o);
  nlohmann::json tags = nlohmann::json::array();
  int posed = 0;  // detections with a finite pose
  for (const auto& d : dets) {
    const bool finite_pose = d.X_CT.matrix().allFinite();
    posed += finite_pose ? 1 : 0;
    const Eigen::Quaterniond q_CT(d.X_CT.linear());
    if (f.json) {
      nlohmann::json corners = nlohmann::json::array();
      for (int k = 0; k < 4; ++k) corners.push_back(Array(d.corners_px[k]));
      tags.push_back(
          {{"family", d.family},
           {"id", d.id},
           {"hamming", d.hamming},
           {"corners_px", corners},
           {"xyz_m", Array(d.X_CT.translation())},
           {"quaternion_xyzw", Array(Eigen::Vector4d(q_CT.x(), q_CT.y(), q_CT.z(), q_CT.w()))},
           {"reprojection_error_px", Number(d.reprojection_error_px)},
           {"reprojection_error_max_px", Number(d.reprojection_error_max_px)},
           {"pose_status", finite_pose ? "ok" : "not_finite"}});
    } else {
      std::printf("%s id %d (hamming %d)\n  corners px:", d.family.c_str(), d.id, d.hamming);
      for (int k = 0; k < 4; ++k) {
        std::printf(" (%g, %g)", d.corners_px[k].x(), d.corners_px[k].y());
      }
      if (finite_pose) {
        std::printf("\n  pose in camera: xyz %s m, rpy %s rad\n"
                    "  corner reprojection error: %.3f px RMS, %.3f px max\n",
                    Join(d.X_CT.translation(), 4).c_str(),
                    Join(MatrixToRpy(d.X_CT.linear()), 4).c_str(), d.reprojection_error_px,
                    d.reprojection_error_max_px);
      } else {
        std::printf("\n  pose in camera: not finite (check the intrinsics)\n");
      }
    }
  }
  if (f.json) {
    PrintJson({{"image", f.image}, {"tags", tags}});
  } else if (dets.empty()) {
    std::printf("no tag found in %s\n", f.image.c_str());
  }
  return posed == 0 ? kExitFailure : kExitOk;  // no tag, or none with a finite pose
}

// Frames of simulate's layout: "0000.depth.png" ... (four digits and a known suffix). Written
// without std::regex, whose libstdc++ 12 headers trip -Wmaybe-uninitialized under ASan.
bool IsFrameFile(const std::string& name) {
  if (name.size() < 5 || name[4] != '.') return false;
  for (int i = 0; i < 4; ++i) {
    if (name[i] < '0' || name[i] > '9') return false;
  }
  const std::string suffix = name.substr(5);
  return suffix == "depth.png" || suffix == "color.png" || suffix == "joints" ||
         suffix == "truth" || suffix == "pose";
}

// The files of simulate's TUM layout in a folder's top level.
bool IsTumFile(const std::string& name) {
  return name == "rgb.txt" || name == "depth.txt" || name == "groundtruth.txt" ||
         name == "truth.txt";
}

struct SimulateFlags {
  std::string dir, urdf, frames = "3", seed = "1", layout = "joints";
  bool no_noise = false, force = false;
};

constexpr int kMaxFrames = 9999;  // NNNN names

// Opens DIR for new frames: creates it, refuses a folder with files in it unless `force`,
// and then removes the old frames (NNNN.*) only.
void PrepareFramesFolder(const std::string& dir, bool force, bool tum) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw InputError("simulate: cannot create folder '" + dir + "'" +
                     (ec ? ": " + ec.message() : ""));
  }
  if (access(dir.c_str(), W_OK) != 0)
    throw InputError("simulate: folder '" + dir + "' is not writable");
  std::vector<fs::path> old_frames;
  int others = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (IsFrameFile(name) || IsTumFile(name)) {
      old_frames.push_back(e.path());
    } else if (tum && (name == "rgb" || name == "depth") && e.is_directory()) {
      // A TUM image folder is an old frame if it holds PNG images only.
      bool only_png = true;
      std::vector<fs::path> images;
      for (const auto& i : fs::directory_iterator(e.path())) {
        only_png = only_png && i.is_regular_file() && i.path().extension() == ".png";
        images.push_back(i.path());
      }
      if (!only_png) {  // not simulate's: --force would mix the new images with these
        throw InputError("simulate: folder '" + e.path().string() +
                         "' holds entries that are not PNG images; not replacing it");
      }
      old_frames.insert(old_frames.end(), images.begin(), images.end());
    } else {
      ++others;
    }
  }
  if (!force && (old_frames.size() > 0 || others > 0)) {
    throw InputError("simulate: folder '" + dir + "' is not empty (" +
                     std::to_string(old_frames.size()) + " frame files, " + std::to_string(others) +
                     " other entries); give --force to replace its frames (" +
                     (tum ? "the TUM files" : "NNNN.*") + ")");
  }
  for (const auto& p : old_frames) {
    if (!fs::remove(p, ec) || ec) throw InputError("simulate: cannot remove '" + p.string() + "'");
  }
}

std::string PoseLine(const Eigen::Isometry3d& X) {
  const Eigen::Quaterniond q(X.linear());
  char line[256];
  std::snprintf(line, sizeof line, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f", X.translation().x(),
                X.translation().y(), X.translation().z(), q.x(), q.y(), q.z(), q.w());
  return line;
}

void WriteColorPng(const std::string& path, const cv::Mat& color) {
  if (!cv::imwrite(path, color)) throw InputError("cannot write '" + path + "'");
}

int RunSimulate(const SimulateFlags& f) {
  const int n = static_cast<int>(ParseInteger(f.frames, "--frames", 1, kMaxFrames));
  const std::uint64_t s = ParseSeed(f.seed, "--seed");
  if (s > std::numeric_limits<std::uint64_t>::max() - static_cast<std::uint64_t>(n - 1)) {  // seeds s .. s+n-1
    throw UsageError("--seed: " + f.seed + " + --frames - 1 overflows a 64-bit seed (frame k's noise uses seed + k)");
  }
  if (f.layout != "joints" && f.layout != "pose" && f.layout != "tum") {
    throw UsageError("--layout: '" + f.layout + "' is not joints, pose or tum");
  }
  const bool tum = f.layout == "tum";
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(ResolveUrdf(f.urdf));
  PrepareFramesFolder(f.dir, f.force, tum);
  const perception::bench::TabletopSimulator sim(model);
  // One scene (seed s): the table, the cup and the arm stay; frame 0 is the head pose the
  // simulator chose, frames 1.. look around it (seeded by s).
  perception::bench::SimOptions o;
  o.seed = s;
  o.noise = !f.no_noise;
  const int pitch_q = model.joint(model.joint_index("head_pitch_joint")).q_index;
  const int yaw_q = model.joint(model.joint_index("head_yaw_joint")).q_index;
  auto scene = sim.Make(o);
  if (f.layout != "joints") {
    // Poses only: 'map' has no joint states to filter the robot out, so the arm is not shown
    // to the camera but left at home (out of view; each frame says how many pixels it has).
    Eigen::VectorXd q = model.home_configuration();
    q[pitch_q] = scene.q_model[pitch_q];
    q[yaw_q] = scene.q_model[yaw_q];
    scene.q_model = q;
  }
  ik::SplitMix64 views(s ^ 0x5EEDF00Dull);
  const perception::Intrinsics K = tum ? perception::TumDefaultIntrinsics() : perception::Intrinsics();
  std::unique_ptr<perception::TumSequenceWriter> writer;
  if (tum) writer = std::make_unique<perception::TumSequenceWriter>(f.dir);
  for (int k = 0; k < n; ++k) {
    double pitch = scene.q_model[pitch_q], yaw = scene.q_model[yaw_q];
    if (k > 0) {
      pitch = views.Uniform(0.80, 0.98);
      yaw = views.Uniform(-0.15, 0.15);
    }
    const auto frame = sim.MakeView(scene, pitch, yaw, s + static_cast<std::uint64_t>(k), o.noise, K);
    const int robot_px = cv::countNonZero(frame.label >= perception::kRobotLabelBase);
    if (tum) {
      writer->Add(frame.frame);
      std::printf("wrote %s, %s (%d robot pixels)\n", writer->last_depth_path().c_str(),
                  writer->last_rgb_path().c_str(), robot_px);
      std::fflush(stdout);
      continue;
    }
    char name[16];
    std::snprintf(name, sizeof name, "%04d", k);
    const std::string stem = (fs::path(f.dir) / name).string();
    perception::WriteDepthPng(stem + ".depth.png", frame.frame.depth_m);
    WriteColorPng(stem + ".color.png", frame.frame.color_bgr);
    if (f.layout == "pose") {
      WriteTextFile(stem + ".pose", "# tx ty tz qx qy qz qw: the optical frame in base_link\n" +
                                        PoseLine(frame.frame.X_WC) + "\n");
    } else {
      std::ostringstream joints;
      joints.precision(17);
      for (int i = 0; i < model.num_positions(); ++i) {
        joints << model.movable_joint(i).name << " " << frame.q_model[i] << "\n";
      }
      WriteTextFile(stem + ".joints", joints.str());
    }
    std::ostringstream truth;
    truth << "cup_center_m " << Join(frame.cup_center_W, 6) << "\ncup_radius_m "
          << frame.cup_radius_m << "\nhandle_direction_rad " << frame.handle_direction_rad
          << "\nhandle_grasp_point_m " << Join(frame.handle_grasp_point_W, 6) << "\n";
    WriteTextFile(stem + ".truth", truth.str());
    std::printf("wrote %s.{depth.png,color.png,%s,truth} (%d robot pixels)\n", stem.c_str(),
                f.layout == "pose" ? "pose" : "joints", robot_px);
    std::fflush(stdout);
  }
  if (tum) {
    writer->Finish();
    std::ostringstream truth;
    truth << "# the simulated cup in W = base_link\ncup_center_m " << Join(scene.cup_center_W, 6)
          << "\ncup_radius_m " << scene.cup_radius_m << "\ncup_height_m " << scene.cup_height_m
          << "\nhandle_direction_rad " << scene.handle_direction_rad << "\nhandle_grasp_point_m "
          << Join(scene.handle_grasp_point_W, 6) << "\n";
    WriteTextFile((fs::path(f.dir) / "truth.txt").string(), truth.str());
    std::printf("wrote %s/{rgb.txt,depth.txt,groundtruth.txt,truth.txt} (intrinsics: TUM's 525 "
                "px, centre 319.5 239.5)\n",
                f.dir.c_str());
  }
  return kExitOk;
}

/// Reads a .joints file: every movable joint of `model` exactly once, "name radians" a line,
/// within the joint's limits; blank lines and '#' comments are skipped.
/// @throws InputError naming file:line.
Eigen::VectorXd ReadJoints(const std::string& path, const ik::RobotModel& model) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError("'" + path + "' is not a regular file");
  std::ifstream in(path);
  if (!in) throw InputError("cannot read '" + path + "'");
  std::map<std::string, int> index;
  for (int i = 0; i < model.num_positions(); ++i) index[model.movable_joint(i).name] = i;
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.num_positions());
  std::vector<int> line_of(static_cast<size_t>(model.num_positions()), 0);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::string where = path + ":" + std::to_string(number);
    line = line.substr(0, line.find('#'));  // a comment runs to the end of its line
    std::istringstream ls(line);
    std::string name, value, extra;
    if (!(ls >> name)) continue;
    if (!(ls >> value)) throw InputError(where + ": joint '" + name + "' has no value");
    if (ls >> extra) {
      throw InputError(where + ": unexpected field '" + extra + "' (want: joint_name radians)");
    }
    const auto it = index.find(name);
    if (it == index.end()) {
      throw InputError(where + ": '" + name + "' is not a movable joint of " + model.source());
    }
    const int i = it->second;
    if (line_of[static_cast<size_t>(i)] != 0) {
      throw InputError(where + ": joint '" + name + "' already given on line " +
                       std::to_string(line_of[static_cast<size_t>(i)]));
    }
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (end != value.c_str() + value.size() || !std::isfinite(v)) {
      throw InputError(where + ": value '" + value + "' of '" + name +
                       "' is not a finite number (radians)");
    }
    const auto& joint = model.movable_joint(i);
    if (v < joint.lower || v > joint.upper) {
      std::ostringstream o;
      o << where << ": " << name << " = " << value << " rad is outside its limits [" << joint.lower
        << ", " << joint.upper << "] rad";
      throw InputError(o.str());
    }
    q[i] = v;
    line_of[static_cast<size_t>(i)] = number;
  }
  std::string missing;
  for (int i = 0; i < model.num_positions(); ++i) {
    if (line_of[static_cast<size_t>(i)] == 0) {
      missing += (missing.empty() ? "" : ", ") + model.movable_joint(i).name;
    }
  }
  if (!missing.empty()) {
    throw InputError(path + ": no value for " + missing +
                     " (every movable joint is needed: the camera pose and the self-filter "
                     "come from the whole state)");
  }
  return q;
}

struct MapFlags {
  std::string dir, urdf, out, resolution = "0.01", max_range = "2", depth_scale, layout = "auto",
                                max_dt = "0.02";
  IntrinsicsFlags intrinsics;
  bool raycast = false, json = false, color = false;
};

// One frame to insert: its images, and either a joint state (pose by the head's FK,
// self-filter on) or a camera pose.
struct MapFrame {
  std::string name, depth_path, color_path;
  bool has_joints = false;
  Eigen::VectorXd q;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
};

std::string ReplaceExtension(const std::string& path, const std::string& ext) {
  fs::path p(path);
  if (p.extension() == ".bt") p.replace_extension(ext);
  else p += ext;
  return p.string();
}

/// The table, the objects, the cup and its handle (or why not) as JSON fields of `j`.
void AddTabletopJson(const perception::Tabletop& t, nlohmann::json* out) {
  nlohmann::json& j = *out;
  j["table_found"] = t.table_found;
  if (t.table_found) {
    j["table"] = {{"normal_W", Array(t.normal_W)},
                  {"height_m", Number(t.table_height_m)},
                  {"offset_m", Number(t.offset_m)},
                  {"points", t.table_inliers}};
  } else {
    j["table_reason"] = t.table_reason;
  }
  if (t.plane_refused) {
    j["refused_plane"] = {{"normal_W", Array(t.refused_plane.normal_W)},
                          {"tilt_rad", Number(t.refused_plane.tilt_rad)},
                          {"height_m", Number(t.refused_plane.height_m)},
                          {"points", t.refused_plane.inliers},
                          {"reason", t.refused_reason}};
  }
  nlohmann::json objects = nlohmann::json::array();
  for (const auto& o : t.objects) {
    nlohmann::json jo = {{"box_min_W_m", Array(o.min_W)},
                         {"box_max_W_m", Array(o.max_W)},
                         {"points", o.points},
                         {"height_m", Number(o.height_m)},
                         {"cup", o.is_cup_shaped}};
    if (!o.is_cup_shaped) jo["not_a_cup"] = o.cup_test;
    objects.push_back(jo);
  }
  j["objects"] = objects;
  j["cup_found"] = t.cup_found;
  if (t.cup_found) {
    j["cup"] = {{"object", t.cup_object},
                {"center_W_m", Array(t.cup_center_W)},
                {"radius_m", Number(t.cup_radius_m)},
                {"height_m", Number(t.cup_height_m)},
                {"fit_rms_m", Number(t.cup_rms_m)},
                {"wall_seen_rad", Number(t.cup_coverage_rad)},
                {"fitted_on", t.cup_fit_on_top ? "top" : "wall"},
                {"points", t.cup_points}};
    nlohmann::json h = {{"status", perception::ToString(t.handle_status)},
                        {"points", t.handle_points}};
    if (t.handle_status == perception::HandleStatus::kFound) {
      h["direction_rad"] = Number(t.handle_direction_rad);
      h["grasp_point_W_m"] = Array(t.handle_grasp_point_W);
    } else {
      h["reason"] = t.handle_reason;
    }
    j["handle"] = h;
  } else {
    j["cup_reason"] = t.cup_reason;
  }
}

void PrintTabletop(const perception::Tabletop& t) {
  if (t.table_found) {
    std::printf("table: normal %s, height %.4f m (%d points)\n", Join(t.normal_W, 4).c_str(),
                t.table_height_m, t.table_inliers);
  } else {
    std::printf("table: not found: %s\n", t.table_reason.c_str());
  }
  if (t.table_found && t.plane_refused) {
    std::printf("refused plane: %d points, %s\n", t.refused_plane.inliers,
                t.refused_reason.c_str());
  }
  for (size_t k = 0; k < t.objects.size(); ++k) {
    const auto& o = t.objects[k];
    std::printf("object %zu: box %s .. %s m, %.3f m tall (%d points)%s%s\n", k,
                Join(o.min_W, 3).c_str(), Join(o.max_W, 3).c_str(), o.height_m, o.points,
                o.is_cup_shaped ? ", cup-shaped" : ", not a cup: ", o.cup_test.c_str());
  }
  if (!t.cup_found) {
    std::printf("cup: not found: %s\n", t.cup_reason.c_str());
    return;
  }
  std::printf("cup: centre %s m, radius %.4f m, height %.4f m, fit RMS %.1f mm, %.0f deg of "
              "%s seen (object %d, %d points)\n",
              Join(t.cup_center_W, 4).c_str(), t.cup_radius_m, t.cup_height_m, t.cup_rms_m * 1e3,
              t.cup_coverage_rad * 180 / M_PI, t.cup_fit_on_top ? "its top's outline" : "wall",
              t.cup_object, t.cup_points);
  if (t.handle_status == perception::HandleStatus::kFound) {
    std::printf("handle: direction %.4f rad (%.1f deg about +z from +x), grasp point %s m "
                "(%d points)\n",
                t.handle_direction_rad, t.handle_direction_rad * 180 / M_PI,
                Join(t.handle_grasp_point_W, 4).c_str(), t.handle_points);
  } else {
    std::printf("handle: not seen: %s\n", t.handle_reason.c_str());
  }
}

int RunMap(const MapFlags& f) {
  perception::MapOptions mo;
  mo.resolution_m = ParseInRange(f.resolution, "--resolution", 1e-3, 1.0, "m");
  mo.max_range_m = ParseInRange(f.max_range, "--max-range", 0.01, 100.0, "m");
  if (f.raycast) mo.free_space = perception::MapOptions::FreeSpace::kRayCast;
  mo.color = f.color;
  const double max_dt = ParseInRange(f.max_dt, "--max-dt", 0.0, 10.0, "s");
  if (f.layout != "auto" && f.layout != "frames" && f.layout != "tum") {
    throw UsageError("--layout: '" + f.layout + "' is not auto, frames or tum");
  }
  std::error_code ec;
  if (!fs::is_directory(f.dir, ec)) {
    throw InputError("frames directory '" + f.dir + "' " +
                     (fs::exists(f.dir, ec) ? "is not a directory" : "does not exist"));
  }
  const bool tum = f.layout == "tum" ||
                   (f.layout == "auto" && fs::exists(fs::path(f.dir) / "depth.txt", ec));
  const double scale =
      f.depth_scale.empty()
          ? (tum ? perception::kTumDepthScaleMPerUnit : 0.001)
          : ParseInRange(f.depth_scale, "--depth-scale", 1e-6, 1.0, "m per unit");
  perception::Intrinsics K = tum ? perception::TumDefaultIntrinsics() : perception::Intrinsics();
  ApplyIntrinsics(f.intrinsics, &K);
  const std::string bt = f.out.empty() ? (fs::path(f.dir) / "map.bt").string() : f.out;
  CheckWritableFile(bt, f.out.empty() ? "map.bt in DIR" : "--out");
  const std::string ot = ReplaceExtension(bt, ".ot");
  if (f.color) CheckWritableFile(ot, "--color (the .ot beside --out)");
  // The map must never overwrite one of the frames it is made from.
  for (const std::string& out : f.color ? std::vector<std::string>{bt, ot} : std::vector<std::string>{bt}) {
    const std::string name = fs::path(out).filename().string();
    if ((IsFrameFile(name) || IsTumFile(name)) &&
        fs::weakly_canonical(fs::path(out).parent_path().empty() ? fs::path(".")
                                                                 : fs::path(out).parent_path(),
                             ec) == fs::weakly_canonical(f.dir, ec)) {
      throw InputError("--out: '" + out + "' is a frame file of " + f.dir +
                       (tum ? "" : " (NNNN.*)"));
    }
  }
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(ResolveUrdf(f.urdf));
  // Every frame's pose source is read and checked before the (slow) filtering and insertion.
  std::vector<MapFrame> frames;
  perception::TumSequence seq;
  if (tum) {
    seq = perception::ReadTumSequence(f.dir, max_dt);
    for (const auto& t : seq.frames) {
      MapFrame m;
      char name[64];
      std::snprintf(name, sizeof name, "%.6f", t.depth_stamp_s);
      m.name = name;
      m.depth_path = t.depth_path;
      m.color_path = t.rgb_path;
      m.X_WC = t.X_WC;
      frames.push_back(m);
    }
  } else {
    std::vector<std::string> stems;
    for (const auto& e : fs::directory_iterator(f.dir)) {
      const std::string name = e.path().filename().string();
      if (IsFrameFile(name) && name.size() == 14 && name.compare(4, 10, ".depth.png") == 0) {
        stems.push_back((fs::path(f.dir) / name.substr(0, 4)).string());
      }
    }
    std::sort(stems.begin(), stems.end());
    if (stems.empty()) throw InputError("no NNNN.depth.png frames in '" + f.dir + "'");
    // A camera pose or joint state without its depth image is a lost frame: refused.
    for (const auto& e : fs::directory_iterator(f.dir)) {
      const std::string name = e.path().filename().string();
      if (!IsFrameFile(name) || name.size() < 6) continue;
      const std::string suffix = name.substr(5);
      if (suffix != "joints" && suffix != "pose") continue;
      const std::string stem = (fs::path(f.dir) / name.substr(0, 4)).string();
      if (!std::binary_search(stems.begin(), stems.end(), stem)) {
        throw InputError("frame '" + stem + "' has a ." + suffix + " file but no depth image '" +
                         stem + ".depth.png'");
      }
    }
    for (const auto& stem : stems) {
      MapFrame m;
      m.name = stem;
      m.depth_path = stem + ".depth.png";
      m.color_path = stem + ".color.png";
      const bool joints = fs::exists(stem + ".joints", ec), pose = fs::exists(stem + ".pose", ec);
      if (joints && pose) {
        throw InputError("frame '" + stem + "' has both a .joints and a .pose file (give one)");
      }
      if (!joints && !pose) throw InputError("frame '" + stem + "' has no .joints or .pose file");
      if (!frames.empty() && frames.front().has_joints != joints) {
        throw InputError("frame '" + stem + "' has a " + (joints ? ".joints" : ".pose") +
                         " file, frame '" + frames.front().name + "' a " +
                         (joints ? ".pose" : ".joints") +
                         " file: a folder is mapped with the self-filter (joints) or without "
                         "(poses), not both");
      }
      m.has_joints = joints;
      if (joints) {
        m.q = ReadJoints(stem + ".joints", model);
      } else {
        m.X_WC = perception::ReadPoseFile(stem + ".pose");
      }
      if (f.color && !fs::exists(m.color_path, ec)) {
        throw InputError("--color: frame '" + stem + "' has no colour image '" + m.color_path + "'");
      }
      frames.push_back(m);
    }
  }
  const bool self_filter = !frames.empty() && frames.front().has_joints;
  const std::string layout = tum ? "tum" : (self_filter ? "frames (joints)" : "frames (pose)");
  const std::string map_frame = tum ? "the groundtruth's world (TUM: the motion-capture frame)"
                                    : "base_link";
  if (!f.json) {
    if (tum) {
      std::printf("layout tum: %zu of %d depth frames with an rgb image and a groundtruth pose "
                  "within %.3f s (%d without rgb, %d without a pose: not inserted)\n",
                  frames.size(), seq.depth_entries, max_dt, seq.without_rgb, seq.without_pose);
    } else {
      std::printf("layout frames: %zu frames, camera pose from %s\n", frames.size(),
                  self_filter ? "the head's FK of NNNN.joints" : "NNNN.pose");
    }
    std::printf("map frame W = %s; self-filter %s\n", map_frame.c_str(),
                self_filter ? "on" : "off (no joint states: the robot, where seen, is in the map)");
    std::fflush(stdout);
  }
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  perception::OccupancyMap map(mo);
  std::unique_ptr<perception::SelfFilter> filter;
  if (self_filter) filter = std::make_unique<perception::SelfFilter>(model);
  perception::PointFusion fused;  // every frame's filtered points, on a 2 mm grid
  nlohmann::json frames_json = nlohmann::json::array();
  for (const MapFrame& m : frames) {
    const cv::Mat depth = perception::ReadDepthPng(m.depth_path, K, scale);
    const cv::Mat color = f.color ? perception::ReadColor(m.color_path, K) : cv::Mat();
    Eigen::Isometry3d X_WC = m.X_WC;
    cv::Mat filtered = depth;
    if (m.has_joints) {
      Eigen::VectorXd q_head(head.num_joints());
      for (int i = 0; i < head.num_joints(); ++i) q_head[i] = m.q[head.model_q_indices()[i]];
      X_WC = head.TipPose(q_head);
      filtered = filter->Apply(depth, K, X_WC, m.q);
    }
    const auto st = map.Insert(filtered, K, X_WC, color);
    fused.Add(perception::DepthToPoints(filtered, K, X_WC, 1));
    frames_json.push_back({{"frame", m.name},
                           {"points", st.points},
                           {"occupied_cells", st.occupied_cells},
                           {"cleared_cells", st.cleared_cells}});
    if (!f.json) {
      std::printf("%s: %d points, %d occupied cells, %d cleared\n", m.name.c_str(), st.points,
                  st.occupied_cells, st.cleared_cells);
      std::fflush(stdout);
    }
  }
  RunQuietly([&] { map.Save(bt); });  // OctoMap prints " done." on stderr
  if (f.color) RunQuietly([&] { map.SaveColor(ot); });
  const perception::Tabletop t = perception::DetectTabletop(fused.Points());
  if (f.json) {
    nlohmann::json j;
    j["layout"] = tum ? "tum" : "frames";
    j["pose_source"] = tum ? "groundtruth.txt" : (self_filter ? "joints" : "pose");
    j["map_frame"] = tum ? "tum_world" : "base_link";
    j["self_filter"] = self_filter;
    if (tum) {
      j["association"] = {{"max_dt_s", max_dt},
                          {"depth_entries", seq.depth_entries},
                          {"matched", static_cast<int>(frames.size())},
                          {"without_rgb", seq.without_rgb},
                          {"without_pose", seq.without_pose}};
    }
    j["frames"] = frames_json;
    j["map"] = {{"path", bt},
                {"occupied_cells", map.NumOccupiedLeaves()},
                {"resolution_m", mo.resolution_m}};
    j["color_map"] = f.color ? nlohmann::json(ot) : nlohmann::json();
    j["fused_points"] = fused.voxels();
    AddTabletopJson(t, &j);
    PrintJson(j);
    return t.cup_found ? kExitOk : kExitFailure;
  }
  std::printf("wrote %s: %d occupied cells at %.3f m\n", bt.c_str(), map.NumOccupiedLeaves(),
              mo.resolution_m);
  if (f.color) std::printf("wrote %s: the same map with colour (ColorOcTree)\n", ot.c_str());
  std::printf("fused %zu points (2 mm grid) from %zu frames\n", fused.voxels(), frames.size());
  PrintTabletop(t);
  return t.cup_found ? kExitOk : kExitFailure;
}

}  // namespace

void AddPerceptionCommands(CLI::App* app, Commands* commands) {
  {
    auto f = std::make_shared<TagFlags>();
    CLI::App* c = app->add_subcommand("tag", "every AprilTag in an image: id, corners and pose");
    c->footer(
        "Prints id, corners (px, top-left of the printed tag first) and the pose of the tag in\n"
        "the camera's optical frame (x right, y down, z forward; m and rad). Intrinsics default\n"
        "to Shelly's head camera (f 523.5 px, centre of the image). Exit 1 if no tag is found.");
    c->add_option("IMAGE", f->image, "image file (PNG, JPEG, ...)")->required();
    AddIntrinsicsFlags(c, &f->intrinsics);
    c->add_option("--size", f->size,
                  "side of the square through the tag's four corners, m (default 0.07): the black "
                  "square of tag36h11, tag25h9, tag16h5, tag36h10")
        ->type_name("M");
    c->add_option("--family", f->family,
                  "tag36h11 (default), tag16h5, tag25h9, tag36h10, tagCircle21h7, tagCircle49h12, "
                  "tagCustom48h12, tagStandard41h12 or tagStandard52h13")
        ->type_name("NAME");
    c->add_flag("--json", f->json, "one JSON object instead of text");
    commands->push_back({c, [f] { return RunTag(*f); }});
  }
  {
    auto f = std::make_shared<SimulateFlags>();
    CLI::App* c = app->add_subcommand(
        "simulate", "write simulated RGB-D frames of the tabletop (the layout 'map' reads)");
    c->footer(
        "Writes N views of one scene (table, mug with its handle, arm; seeded) to DIR, the head\n"
        "turned between them (with --layout pose or tum the arm stays at home, out of view: no\n"
        "self-filter): NNNN.depth.png (16-bit, mm), NNNN.color.png, NNNN.joints (joint name and\n"
        "radians a line; --layout pose: NNNN.pose, 'tx ty tz qx qy qz qw' of the optical frame in\n"
        "base_link), NNNN.truth (cup centre and radius, m; the handle's direction, rad about +z,\n"
        "and grasp point, m). --layout tum: rgb.txt, depth.txt, groundtruth.txt (W = base_link),\n"
        "rgb/ and depth/ (5000 units per metre, TUM's 525 px intrinsics), truth.txt. DIR must be\n"
        "empty or new; --force first removes its old frames (NNNN.*, or the TUM files) only.");
    c->add_option("DIR", f->dir, "output folder")->required();
    c->add_option("--frames", f->frames, "number of frames, 1..9999 (default 3)")->type_name("N");
    c->add_option("--seed", f->seed, "seed of frame 0 (frame k: S + k), 0 .. 2^64-1 (default 1)")
        ->type_name("S");
    c->add_flag("--no-noise", f->no_noise, "noiseless depth");
    c->add_option("--layout", f->layout,
                  "joints (NNNN.joints, default), pose (NNNN.pose instead) or tum (the TUM RGB-D "
                  "layout)")
        ->type_name("L");
    c->add_flag("--force", f->force, "replace the frames already in DIR");
    AddUrdfFlag(c, &f->urdf);
    commands->push_back({c, [f] { return RunSimulate(*f); }});
  }
  {
    auto f = std::make_shared<MapFlags>();
    CLI::App* c = app->add_subcommand(
        "map", "OctoMap (.bt) from a folder of RGB-D frames; prints the table and cup");
    c->footer(
        "Reads every NNNN.depth.png with its NNNN.joints in DIR (see 'shelly simulate'), removes\n"
        "the robot (self-filter), inserts the frames into an OctoMap (--raycast: OctoMap's full\n"
        "free-space ray casting), writes FILE.bt and prints, from all frames' filtered points\n"
        "fused on a 2 mm grid (W, m, rad): the table (normal within 10 deg of +z, height in\n"
        "[0.4, 1.2] m, else refused with the reason), the objects on it (axis-aligned boxes), the\n"
        "cup (radius 2.5-6 cm, height 5-15 cm, fit RMS <= 3 mm, >= 90 deg of wall seen) and its\n"
        "handle (direction about +z, grasp point) or why not. Every .joints file is checked first:\n"
        "each movable joint once, within its limits. NNNN.pose instead of .joints: the optical\n"
        "frame in base_link ('tx ty tz qx qy qz qw'), no self-filter. A TUM RGB-D folder\n"
        "(depth.txt, rgb.txt, groundtruth.txt; --layout auto finds it): each depth image with the\n"
        "nearest rgb image and pose within --max-dt (TUM's association), unmatched frames counted;\n"
        "W = the groundtruth's world (the table test needs its z up); depth 5000 units per metre\n"
        "and TUM's fx = fy = 525, cx 319.5, cy 239.5 unless --depth-scale / --fx ... say\n"
        "otherwise. --color: also FILE.ot, an OctoMap ColorOcTree (octovis shows it). Exit 1 if\n"
        "no cup (the reason is printed), 3 for a bad frame (naming file:line:field).");
    c->add_option("DIR", f->dir, "frames folder")->required();
    c->add_option("--out", f->out, "OctoMap output (default DIR/map.bt)")->type_name("FILE.bt");
    c->add_option("--resolution", f->resolution, "cell size, m, in [0.001, 1] (default 0.01)")
        ->type_name("M");
    c->add_option("--max-range", f->max_range,
                  "range of inserted points, m, in [0.01, 100] (default 2)")
        ->type_name("M");
    c->add_flag("--raycast", f->raycast, "OctoMap's ray casting for free space");
    c->add_option("--depth-scale", f->depth_scale,
                  "metres per depth-image unit, in [1e-6, 1] (default 0.001: millimetres; TUM "
                  "layout 0.0002)")
        ->type_name("M");
    c->add_option("--layout", f->layout,
                  "auto (default: tum if DIR/depth.txt exists), frames or tum")
        ->type_name("L");
    c->add_option("--max-dt", f->max_dt,
                  "TUM layout: largest timestamp difference of an associated depth image, rgb "
                  "image and pose, s, in [0, 10] (default 0.02)")
        ->type_name("S");
    c->add_flag("--color", f->color, "also write the colour map FILE.ot (ColorOcTree)");
    AddIntrinsicsFlags(c, &f->intrinsics);
    AddUrdfFlag(c, &f->urdf);
    c->add_flag("--json", f->json, "one JSON object instead of text");
    commands->push_back({c, [f] { return RunMap(*f); }});
  }
}

}  // namespace shelly::cli
