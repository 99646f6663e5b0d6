// `shelly world`: the simulated Shelly's world robot, a seeded perturbation of the model.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "commands.h"
#include "grasp_bench.h"
#include "shelly/executor/sim_world.h"
#include "shelly/executor/simulated_shelly.h"

namespace shelly::cli {
namespace {

struct WorldFlags {
  std::string sigma_t = "0", sigma_r = "0", seed = "1", sigma_at = "transforms", out, urdf;
  bool json = false, redraw = false;
};

// Pose of `link` in the world robot vs the model at their homes: metres, radians.
std::pair<double, double> HomeOffset(const ik::RobotModel& model, const ik::RobotModel& world,
                                     const std::string& link) {
  std::vector<Eigen::Isometry3d> X_m, X_w;
  model.ForwardKinematicsAllLinks(model.home_configuration(), &X_m);
  world.ForwardKinematicsAllLinks(world.home_configuration(), &X_w);
  const int i = model.link_index(link);
  return {(X_w[i].translation() - X_m[i].translation()).norm(),
          Eigen::AngleAxisd(X_m[i].linear().transpose() * X_w[i].linear()).angle()};
}

int RunWorld(const WorldFlags& f) {
  executor::PerturbationOptions o;
  o.sigma_t_m = ParseInRange(f.sigma_t, "--sigma-t", 0.0, 1.0, "m");
  o.sigma_r_rad = ParseInRange(f.sigma_r, "--sigma-r", 0.0, 3.141592653589793, "rad");
  o.seed = ParseSeed(f.seed, "--seed");
  if (!executor::ParseSigmaReading(f.sigma_at, &o.sigma_at))
    throw UsageError("--sigma-at: '" + f.sigma_at + "' is neither 'transforms' nor 'end-frames'");
  const std::string urdf_path = ResolveUrdf(f.urdf);
  if (!f.out.empty()) CheckWritableFile(f.out, "--out");
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf_path);  // checks the input
  std::ifstream in(urdf_path);
  std::stringstream text;
  text << in.rdbuf();
  o.mesh_base_dir = std::filesystem::absolute(urdf_path).parent_path().string();
  executor::PerturbationResult r;
  executor::WorldDraw draw;
  try {
    if (f.redraw) {
      // The bench's table (GraspTaskRegion), as the bench's tasks see it without their mug.
      const executor::bench::GraspTaskRegion region;
      executor::SimScene scene;
      scene.boxes = executor::TableBoxes("table", region.table_center_xy, region.table_size_xy,
                                         region.table_top_m);
      collision::World table;
      executor::AddSceneObjects(scene, &table);
      executor::WorldDrawOptions d;
      d.perturbation = o;
      d.mesh_base_dir = o.mesh_base_dir;
      d.acm_path = urdf_path.substr(0, urdf_path.rfind(".urdf")) + ".acm";
      d.scene = &table;
      draw = executor::DrawWorldRobot(text.str(), d, urdf_path);
      r = draw.perturbation;
    } else {
      r = executor::PerturbUrdf(text.str(), o, urdf_path);
    }
  } catch (const executor::BackendError& e) {
    throw InputError(e.what());
  }
  // The world robot must be a model of its own: load it before writing it.
  const ik::RobotModel world =
      ik::RobotModel::FromUrdfString(r.urdf, "world robot", o.mesh_base_dir);
  if (f.out.empty()) {
    std::fputs(r.urdf.c_str(), stdout);
  } else {
    WriteTextFile(f.out, r.urdf);
  }
  // How far the world robot's hand and camera are from the model's at home.
  const auto [hand_m, hand_rad] = HomeOffset(model, world, "grabPositionHandR");
  const auto [grasp_m, grasp_rad] = HomeOffset(model, world, "grasp_frame");
  const auto [camera_m, camera_rad] = HomeOffset(model, world, "rgbd_optical_frame");
  if (f.json && !f.out.empty()) {
    nlohmann::json j;
    j["out"] = f.out;
    j["sigma_t_m"] = Number(o.sigma_t_m);
    j["sigma_r_rad"] = Number(o.sigma_r_rad);
    j["seed"] = o.seed;
    j["truncation_sigmas"] = executor::kPerturbationTruncationSigmas;
    j["perturbed_joints"] = o.joints;
    j["sigma_at"] = executor::ToString(o.sigma_at);
    j["joint_sigma_t_m"] = r.joint_sigma_t_m;
    j["joint_sigma_r_rad"] = r.joint_sigma_r_rad;
    if (o.sigma_at == executor::SigmaReading::kEndFrames) {
      // The scales and the end frames' error over the solver's draws (its statistic: RMS).
      nlohmann::json chains = nlohmann::json::array();
      for (const auto& c : r.end_frames.chains) {
        chains.push_back({{"end_link", c.end_link},
                          {"joints", c.joints},
                          {"moving_joints", c.moving_joints},
                          {"scale_t", Number(c.scale_t)},
                          {"scale_r", Number(c.scale_r)},
                          {"rms_t_m", Number(c.rms_t_m)},
                          {"rms_r_rad", Number(c.rms_r_rad)},
                          {"median_t_m", Number(c.median_t_m)},
                          {"median_r_rad", Number(c.median_r_rad)},
                          {"rotation_only_rms_t_m", Number(c.rotation_only_rms_t_m)}});
      }
      j["end_frames"] = {{"statistic", "rms"},
                         {"samples", r.end_frames.samples},
                         {"seed", r.end_frames.seed},
                         {"chains", chains}};
    }
    j["hand_offset_at_home_m"] = Number(hand_m);
    j["hand_offset_at_home_rad"] = Number(hand_rad);
    j["grasp_frame_offset_at_home_m"] = Number(grasp_m);
    j["grasp_frame_offset_at_home_rad"] = Number(grasp_rad);
    j["camera_offset_at_home_m"] = Number(camera_m);
    j["camera_offset_at_home_rad"] = Number(camera_rad);
    if (f.redraw) {
      j["draws"] = draw.draws;
      j["seed_used"] = draw.seed;
      j["refusals"] = draw.refusals;
    }
    PrintJson(j);
  } else {
    std::fprintf(f.out.empty() ? stderr : stdout,
                 "world robot: %zu transforms perturbed (sigma %.4g m, %.4g rad, truncated at "
                 "%.0f sigma, seed %llu); hand at home %.1f mm / %.4f rad from the model's\n",
                 o.joints.size(), o.sigma_t_m, o.sigma_r_rad,
                 executor::kPerturbationTruncationSigmas, static_cast<unsigned long long>(o.seed),
                 1e3 * hand_m, hand_rad);
    for (const auto& c : r.end_frames.chains)
      std::fprintf(f.out.empty() ? stderr : stdout,
                   "sigma at the end frames: %s chain (%zu transforms) scaled x%.4g (xyz) x%.4g "
                   "(rpy): its end's RMS error at home %.1f mm / %.4f rad (median %.1f mm / %.4f "
                   "rad) over %d draws\n",
                   c.end_link.c_str(), c.joints.size(), c.scale_t, c.scale_r, 1e3 * c.rms_t_m,
                   c.rms_r_rad, 1e3 * c.median_t_m, c.median_r_rad, r.end_frames.samples);
    std::fprintf(f.out.empty() ? stderr : stdout,
                 "grasp_frame at home %.1f mm / %.4f rad, camera %.1f mm / %.4f rad from the "
                 "model's\n",
                 1e3 * grasp_m, grasp_rad, 1e3 * camera_m, camera_rad);
    if (f.redraw)
      std::fprintf(f.out.empty() ? stderr : stdout,
                   "drawn in %d draw(s) (seed used %llu): %zu refused, their home touching "
                   "their own body or the bench's table\n",
                   draw.draws, static_cast<unsigned long long>(draw.seed), draw.refusals.size());
  }
  return kExitOk;
}

}  // namespace

void AddExecutorCommands(CLI::App* app, Commands* commands) {
  auto f = std::make_shared<WorldFlags>();
  CLI::App* c = app->add_subcommand(
      "world", "write the simulated Shelly's world robot: a seeded perturbation of the URDF");
  c->footer(
      "Adds a Gaussian truncated at 2 sigma to each xyz (--sigma-t, m) and rpy (--sigma-r, rad)\n"
      "component of the <origin> of the right arm's joints, the hand transforms\n"
      "(ThandMesh2_pre, grabPositionHandR) and the head's transforms down to the camera (the\n"
      "thesis's miscalibrated robot). The same seed gives the same file; sigma 0 the model's\n"
      "kinematics exactly. Relative mesh paths are made absolute so the file can live anywhere.\n"
      "The URDF goes to FILE, or to stdout without --out (the summary then goes to stderr).");
  c->add_option("--sigma-t", f->sigma_t, "translation sigma, m, in [0, 1] (default 0)")
      ->type_name("M");
  c->add_option("--sigma-r", f->sigma_r, "rotation sigma, rad, in [0, pi] (default 0)")
      ->type_name("R");
  c->add_option("--seed", f->seed, "random seed, 0 .. 2^64-1 (default 1)")->type_name("S");
  c->add_option("--sigma-at", f->sigma_at,
                "'transforms' (default): the sigmas are each transform's; 'end-frames': each\n"
                "chain's per-transform sigmas are scaled (one xyz and one rpy factor per chain,\n"
                "from 4000 seeded draws) so that the grasp frame's and the camera's error at\n"
                "home have RMS translation --sigma-t and RMS rotation angle --sigma-r; a pair\n"
                "whose rotations alone move an end frame more than --sigma-t is refused")
      ->type_name("WHERE");
  c->add_option("--out", f->out, "output URDF (default: standard output)")->type_name("FILE");
  c->add_flag("--json", f->json, "with --out: print one JSON object (the summary)");
  c->add_flag("--redraw", f->redraw,
              "redraw (from the seed, as `shelly run` and `bench grasp` do) while the world "
              "robot's home touches its own body or the bench's 0.70 m table, or its head (a 9 x 9 "
              "grid over the head's limits, arm at home) touches its arm");
  AddUrdfFlag(c, &f->urdf);
  commands->push_back({c, [f] { return RunWorld(*f); }});
}

}  // namespace shelly::cli
