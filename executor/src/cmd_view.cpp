// `shelly view`: one self-contained HTML page of the robot, its world and up to two replays.
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commands.h"
#include "shelly/viewer/viewer.h"
#include "tabletop_scene.h"

namespace shelly::cli {
namespace {

struct ViewFlags {
  std::string urdf, world_urdf, out, trajectory, model_trajectory, map, frames, rate, title = "Shelly";
  ChainFlags chain;
  std::vector<std::vector<std::string>> boxes, cylinders, spheres;
  std::vector<std::string> events;
  double world_limit_tolerance_rad = 0.1;
  bool camera = false, tabletop = false, json = false;
};

std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> out;
  std::string item;
  for (char c : s + ",") {
    if (c == ',') {
      if (!item.empty()) out.push_back(item);
      item.clear();
    } else {
      item += c;
    }
  }
  return out;
}

Eigen::Isometry3d At(const std::vector<std::string>& v, std::size_t from, const std::string& flag) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = ParsePoint({v[from], v[from + 1], v[from + 2]}, flag + " position");
  return X;
}

int RunView(const ViewFlags& f) {
  if (f.out.size() < 6 || f.out.substr(f.out.size() - 5) != ".html") {
    throw UsageError("--out: the page's name must end in .html, not '" + f.out + "'");
  }
  if (!f.world_urdf.empty() && f.trajectory.empty()) {
    throw UsageError("--world-urdf needs --trajectory (the world robot's replay)");
  }
  viewer::HtmlOptions options;
  if (!f.rate.empty()) options.sample_rate_hz = ParseInRange(f.rate, "--rate", 1.0, 240.0, "Hz");
  viewer::ReplayScene scene;
  scene.title = f.title;
  for (const auto& b : f.boxes) {
    viewer::SceneObject o;
    o.name = b[0];
    o.shape = viewer::Shape::kBox;
    for (int k = 0; k < 3; ++k) {
      o.box_size_m[k] = ParseInRange(b[1 + k], "--box size", 1e-6, kMaxCoordinate, "m");
    }
    o.X_WO = At(b, 4, "--box");
    scene.objects.push_back(o);
  }
  for (const auto& c : f.cylinders) {
    viewer::SceneObject o;
    o.name = c[0];
    o.shape = viewer::Shape::kCylinder;
    o.radius_m = ParseInRange(c[1], "--cylinder radius", 1e-6, kMaxCoordinate, "m");
    o.length_m = ParseInRange(c[2], "--cylinder length", 1e-6, kMaxCoordinate, "m");
    o.X_WO = At(c, 3, "--cylinder");
    o.rgba = {0.85, 0.85, 0.92, 1.0};
    scene.objects.push_back(o);
  }
  for (const auto& s : f.spheres) {
    viewer::SceneObject o;
    o.name = s[0];
    o.shape = viewer::Shape::kSphere;
    o.radius_m = ParseInRange(s[1], "--sphere radius", 1e-6, kMaxCoordinate, "m");
    o.X_WO = At(s, 2, "--sphere");
    o.rgba = {0.85, 0.30, 0.30, 1.0};
    scene.objects.push_back(o);
  }
  for (const std::string& e : f.events) {
    const auto colon = e.find(':');
    if (colon == std::string::npos || colon + 1 == e.size()) {
      throw UsageError("--event: expected SECONDS:NAME, not '" + e + "'");
    }
    scene.events.push_back({ParseInRange(e.substr(0, colon), "--event time", -1e6, 1e6, "s"),
                            e.substr(colon + 1)});
  }
  scene.frames = SplitComma(f.frames);
  CheckWritableFile(f.out, "--out");

  const std::string urdf = ResolveUrdf(f.urdf);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf);
  std::optional<ik::RobotModel> world_model;
  if (!f.world_urdf.empty()) {
    world_model = ik::RobotModel::FromUrdfFile(f.world_urdf);
    scene.world_robot = &*world_model;
  }
  if (f.tabletop) {
    int i = 0;
    for (const auto& box : collision::bench::TableBoxes()) {
      viewer::SceneObject o;
      o.name = i == 0 ? "table top" : "table leg " + std::to_string(i);
      o.box_size_m = box.size;
      o.X_WO.translation() = box.center;
      o.rgba = {0.62, 0.47, 0.33, 1.0};
      scene.objects.push_back(o);
      ++i;
    }
  }
  viewer::HtmlReport report;
  try {
    ChainFlags chain_flags = f.chain;
    if (chain_flags.chain.empty() && chain_flags.root.empty()) chain_flags.chain = "right_arm";
    const ik::KinematicChain chain = MakeChain(model, chain_flags);
    if (!f.trajectory.empty()) {
      scene.world = viewer::ReadTrajectoryCsv(f.trajectory, world_model ? *world_model : model,
                                              chain.joint_names(), f.world_limit_tolerance_rad);
      scene.world->name = "world robot";
    }
    if (!f.model_trajectory.empty()) {
      scene.model = viewer::ReadTrajectoryCsv(f.model_trajectory, model, chain.joint_names());
      scene.model->name = "controller's model";
    }
    if (f.camera) {  // the head camera, moving with the head
      viewer::CameraView camera;
      camera.name = "head";
      camera.link = "rgbd_optical_frame";
      camera.range_m = 0.6;
      scene.camera = camera;
    }
    scene.octomap_path = f.map;
    // OctoMap prints its progress and complaints on the console: the exception says it.
    RunQuietly([&] { report = viewer::WriteReplayHtml(f.out, model, scene, options); });
  } catch (const viewer::ViewerError& e) {
    throw InputError(e.what());
  }
  if (f.json) {
    PrintJson({{"out", f.out},
               {"bytes", report.bytes},
               {"frames", report.frames},
               {"rate_hz", options.sample_rate_hz},
               {"start_s", report.start_s},
               {"end_s", report.end_s},
               {"robot_meshes", report.meshes},
               {"robot_parts", report.robot_parts},
               {"ghost_parts", report.ghost_parts},
               {"robots", (scene.world || !scene.model ? 1 : 0) + (scene.model ? 1 : 0)},
               {"objects", scene.objects.size()},
               {"events", scene.events.size()},
               {"octomap_cells", report.octomap_cells},
               {"octomap_colored", report.octomap_colored}});
  } else {
    std::printf("wrote %s: %.2f MB, %d frames at %g Hz (%.2f-%.2f s), %d robot meshes, %zu objects",
                f.out.c_str(), static_cast<double>(report.bytes) / 1e6, report.frames,
                options.sample_rate_hz, report.start_s, report.end_s, report.meshes,
                scene.objects.size());
    if (!f.map.empty()) std::printf(", %d OctoMap cells", report.octomap_cells);
    std::printf("\n");
  }
  return kExitOk;
}

}  // namespace

void AddViewCommands(CLI::App* app, Commands* commands) {
  auto f = std::make_shared<ViewFlags>();
  CLI::App* c = app->add_subcommand(
      "view", "write a self-contained HTML page of the robot, its world and replays");
  c->footer(
      "The page (three.js inlined, no network) shows the robot's meshes, the objects, an\n"
      "OctoMap's occupied cells, the head camera's frustum and link frames; a trajectory plays\n"
      "with a timeline (play/pause, speed, events). Trajectory CSV: header 't,<joint>,...'\n"
      "(seconds, radians; the chain's joints required, other joints stay at home), one row per\n"
      "sample. Poses are sampled at --rate. Open the file in a browser; the URL fragment\n"
      "#frame=N, #frame=last or #t=SECONDS picks the first frame shown, &play=1 plays.\n"
      "Exit 0 written, 2 bad flag, 3 bad or missing input (CSV file:line:column, map, URDF)\n"
      "or unwritable --out.");
  c->add_option("--out", f->out, "the page to write (.html)")->required()->type_name("FILE");
  c->add_option("--trajectory", f->trajectory, "the world robot's replay (solid)")
      ->type_name("CSV");
  c->add_option("--world-limit-tolerance", f->world_limit_tolerance_rad,
                 "how far (rad or m) the --trajectory's values may pass the joint limits: a world "
                 "robot's true configuration passes them by its backlash (default 0.1; the "
                 "default dead-band's half is 0.03)")
      ->type_name("RAD");
  c->add_option("--world-urdf", f->world_urdf,
                "the world robot's own URDF for --trajectory (default: the model's, --urdf)")
      ->type_name("FILE");
  c->add_option("--model-trajectory", f->model_trajectory,
                "the controller's model's replay (translucent ghost)")
      ->type_name("CSV");
  AddChainFlags(c, &f->chain);
  c->add_option("--map", f->map, "OctoMap to show (.bt, or .ot: OcTree or ColorOcTree)")
      ->type_name("FILE");
  c->add_option("--frames", f->frames, "links whose frames are drawn, comma-separated")
      ->type_name("LINK,...");
  c->add_flag("--camera", f->camera, "draw the head camera's frustum (0.6 m deep, on rgbd_optical_frame)");
  c->add_flag("--tabletop", f->tabletop, "add the standard table (the collision benchmark's)");
  c->add_option("--box", f->boxes, "a box: NAME SX SY SZ X Y Z (full size, centre; m)")
      ->expected(7)
      ->type_name("NAME SX SY SZ X Y Z");
  c->add_option("--cylinder", f->cylinders, "a vertical cylinder: NAME R LENGTH X Y Z (m)")
      ->expected(6)
      ->type_name("NAME R L X Y Z");
  c->add_option("--sphere", f->spheres, "a sphere: NAME R X Y Z (m)")
      ->expected(5)
      ->type_name("NAME R X Y Z");
  c->add_option("--event", f->events, "a named mark on the timeline (repeatable)")
      ->type_name("SECONDS:NAME");
  c->add_option("--rate", f->rate, "pose sampling rate, Hz, in [1, 240] (default 30)")
      ->type_name("HZ");
  c->add_option("--title", f->title, "the page's title (default Shelly)");
  AddUrdfFlag(c, &f->urdf);
  c->add_flag("--json", f->json, "one JSON object instead of text");
  commands->push_back({c, [f] { return RunView(*f); }});
}

}  // namespace shelly::cli
