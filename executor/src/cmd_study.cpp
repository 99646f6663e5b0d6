// `shelly study grasp`: issue 10's reachability study of side grasps of a mug handle's
// vertical bar over a grid of handle positions, with the head camera's view of the hand tag.
#include <array>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include "commands.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/perception/renderer.h"
#include "shelly/perception/simulated_camera.h"
#include "tabletop_scene.h"
#include "tabletop_sim.h"

namespace shelly::cli {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct StudyFlags {
  std::string urdf, seed = "1", attempts = "3", tables = "0.70,0.85";
  bool json = false, no_visibility = false;
};

// The study's fixed scene (documented in --help): the mug of perception's simulator.
constexpr double kMugRadiusM = 0.040, kMugHeightM = 0.100;
// The handle's outer bar's axis: from the mug's axis, and above the table (mid-height).
constexpr double kBarFromAxisM =
    kMugRadiusM + perception::bench::kHandleReachM - 0.5 * perception::bench::kHandleBarM;
constexpr double kBarMidAboveTableM =
    0.5 * kMugHeightM + 0.5 * (perception::bench::kHandleBottomAboveBaseM -
                               perception::bench::kHandleTopBelowRimM);

struct GraspPose {
  double yaw_rad, tilt_rad;
  int sign;  // +1: grasp_frame +y up (tilted by the tilt towards the approach), -1: down
};

// grasp_frame in W for a bar point p: +z the approach (yaw about +z from +x, tilted down),
// +x horizontal across the approach, +y = z x x.
Eigen::Isometry3d GraspTarget(const Eigen::Vector3d& p_W, const GraspPose& g) {
  const double c = std::cos(g.yaw_rad), s = std::sin(g.yaw_rad);
  const Eigen::Vector3d z(c * std::cos(g.tilt_rad), s * std::cos(g.tilt_rad), -std::sin(g.tilt_rad));
  const Eigen::Vector3d x = g.sign * Eigen::Vector3d(-s, c, 0);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = z.cross(x);
  X.linear().col(2) = z;
  X.translation() = p_W;
  return X;
}

std::vector<double> ParseTables(const std::string& text) {
  std::vector<double> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(ParseInRange(item, "--tables", 0.3, 1.2, "m"));
  // getline drops an empty last item: "0.70," is refused like "0.70,,0.85".
  if (!text.empty() && text.back() == ',') (void)ParseInRange("", "--tables", 0.3, 1.2, "m");
  if (out.empty()) throw UsageError("--tables: give one or more heights, e.g. 0.70,0.85");
  return out;
}

struct TableResult {
  double top_m = 0;
  int cells = 0, feasible_cells = 0, visible_cells = 0;
  int targets = 0, ik_converged = 0, grasps = 0, visible = 0, head_unreachable = 0;
  std::map<int, int> grasps_per_tilt_deg;
  double yaw_min_deg = 1e9, yaw_max_deg = -1e9;
  std::vector<int> feasible_yaws_deg;  // every yaw with a grasp somewhere
  std::map<std::string, int> blocking_pairs;  // first contact of IK solutions that collided
  std::vector<double> angles_deg;             // tag normal vs camera ray, every grasp pointed at
  std::vector<double> angles_up_deg, angles_down_deg;  // grasp_frame +y up / down
  std::map<int, int> grasps_by_sign, visible_by_sign;
  std::map<std::string, int> visible_by_tag;  // grasps that show this tag (a grasp may show two)
  std::vector<std::array<double, 4>> visible_grasps;  // bar x, y (m), approach yaw, tilt (rad)
};

int RunStudy(const StudyFlags& f) {
  const std::uint64_t seed = ParseSeed(f.seed, "--seed");
  const int attempts = static_cast<int>(ParseInteger(f.attempts, "--attempts", 1, 100));
  const std::vector<double> tables = ParseTables(f.tables);
  const std::string urdf = ResolveUrdf(f.urdf);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf);
  const auto geometry = std::make_shared<const collision::RobotGeometry>(
      collision::RobotGeometry::Load(model));
  const collision::AllowedCollisionMatrix acm =
      collision::AllowedCollisionMatrix::Load(AcmPathFor(urdf), &model);
  const ik::KinematicChain arm(model, "base_link", "grasp_frame");
  const ik::KinematicChain head(model, "base_link", "rgbd_optical_frame");
  ik::IkOptions io;
  io.max_time_s = 0;  // deterministic: budgets in iterations and attempts
  io.max_attempts = 30;
  io.tolerance_m = 1e-5;
  io.tolerance_rad = 1e-4;
  ik::LmIkSolver solver(arm, io);
  ik::IkOptions ho = io;
  ho.max_attempts = 5;
  ik::LmIkSolver head_solver(head, ho);
  const perception::RobotRenderModel robot = perception::RobotRenderModel::Load(model);
  perception::Intrinsics cam;  // half resolution: the same field of view, a quarter of the work
  cam.width = 320;
  cam.height = 240;
  cam.fx = cam.fy = 0.5 * 523.5;
  cam.cx = 159.5;
  cam.cy = 119.5;
  // The hand's tag plates the robot has (perception::ShellyTagPlates: the first, +y of
  // grasp_frame, and the second, -y); the first is required.
  std::vector<std::pair<int, int>> tag_plates;  // (tag frame link, plate render label)
  std::vector<std::string> tag_names;
  for (const perception::TagPlate& t : perception::ShellyTagPlates()) {
    if (!tag_plates.empty() && !model.has_link(t.plate_link)) continue;
    tag_plates.push_back({model.link_index(t.frame_link),
                          perception::kRobotLabelBase + model.link_index(t.plate_link)});
    tag_names.push_back(t.frame_link);
  }
  const int cam_link = model.link_index("rgbd_optical_frame");

  Eigen::VectorXd q_stationary = model.home_configuration();
  for (const char* j : {"rightFinger1", "rightFinger2"})
    q_stationary[model.joint(model.joint_index(j)).q_index] = 0.0;  // open

  std::vector<GraspPose> poses;
  for (int k = 0; k < 24; ++k)
    for (double tilt : {0.0, 15.0, 30.0})
      for (int sign : {+1, -1}) poses.push_back({(-180.0 + 15.0 * k) * kDeg, tilt * kDeg, sign});

  std::vector<TableResult> results;
  const int total = static_cast<int>(tables.size()) * 99;
  int done = 0;
  for (const double top : tables) {
    TableResult r;
    r.top_m = top;
    collision::World world;
    collision::bench::TabletopSpec spec;
    spec.top_height = top;
    const auto boxes = collision::bench::TableBoxes(spec);
    for (size_t i = 0; i < boxes.size(); ++i) {
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      X.translation() = boxes[i].center;
      world.AddBox("table_" + std::to_string(i), boxes[i].size, X);
    }
    const collision::TriangleMesh handle_mesh =
        perception::bench::HandleMesh(kMugRadiusM, kMugHeightM);
    world.AddCylinder("mug", kMugRadiusM, kMugHeightM, Eigen::Isometry3d::Identity());
    world.AddMesh("handle", handle_mesh, Eigen::Isometry3d::Identity());
    collision::CheckerOptions co;
    co.tip_link = "grasp_frame";
    collision::CollisionChecker checker(model, geometry, acm, &world, co);
    checker.SetStationaryConfiguration(q_stationary);
    auto ctx = checker.MakeContext();
    // The scene as the camera sees it (the robot is added per view).
    std::vector<perception::RenderMesh> scene_meshes;
    for (const auto& b : boxes) {
      perception::RenderMesh m;
      m.mesh = collision::BoxMesh(b.size, b.center);
      m.label = 1;
      scene_meshes.push_back(m);
    }
    perception::RenderMesh mug_mesh, handle_render;
    mug_mesh.mesh = perception::bench::CylinderMesh(kMugRadiusM, kMugHeightM);
    mug_mesh.label = 2;
    handle_render.mesh = handle_mesh;
    handle_render.label = 3;
    perception::RenderImages images;
    std::vector<Eigen::Isometry3d> X_RL;
    std::set<int> yaws_seen;
    for (int ix = 0; ix < 9; ++ix) {
      for (int iy = 0; iy < 11; ++iy) {
        ShowProgress("study grasp", done++, total);
        const Eigen::Vector3d p(0.25 + 0.05 * ix, -0.45 + 0.05 * iy, top + kBarMidAboveTableM);
        ++r.cells;
        bool cell_feasible = false, cell_visible = false;
        for (size_t pi = 0; pi < poses.size(); ++pi) {
          const GraspPose& g = poses[pi];
          // The mug beyond the bar along the approach; its handle points back at the hand.
          Eigen::Isometry3d X_Wmug = Eigen::Isometry3d::Identity();
          X_Wmug.translation() = p + kBarFromAxisM * Eigen::Vector3d(std::cos(g.yaw_rad), std::sin(g.yaw_rad), 0);
          X_Wmug.translation().z() = top + 0.5 * kMugHeightM;
          X_Wmug.linear() = Eigen::AngleAxisd(g.yaw_rad + M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
          world.SetPose("mug", X_Wmug);
          world.SetPose("handle", X_Wmug);
          const ik::IkTarget target = ik::IkTarget::Pose6D(GraspTarget(p, g));
          ++r.targets;
          ik::SplitMix64 rng(seed ^ (0x9E3779B97F4A7C15ull * (1 + done * 1000 + pi)));
          bool converged_once = false;
          Eigen::VectorXd q_grasp;
          std::string blocked;
          for (int a = 0; a < attempts && q_grasp.size() == 0; ++a) {
            Eigen::VectorXd seed_q = arm.home();
            if (a > 0)
              for (int i = 0; i < seed_q.size(); ++i)
                seed_q[i] = rng.Uniform(arm.lower_limits()[i], arm.upper_limits()[i]);
            ik::IkOptions o = io;
            o.random_seed = rng.Next();
            solver.set_options(o);
            const ik::IkResult ik = solver.Solve(target, seed_q);
            if (!ik.converged()) continue;
            converged_once = true;
            const collision::CollisionResult c = checker.Check(ik.q, &ctx);
            if (!c.in_collision) {
              q_grasp = ik.q;
            } else if (blocked.empty()) {
              std::string a_name = checker.body_name(c.first.body_a, ctx),
                          b_name = checker.body_name(c.first.body_b, ctx);
              if (b_name < a_name) std::swap(a_name, b_name);
              blocked = a_name + " " + b_name;
            }
          }
          if (converged_once) ++r.ik_converged;
          if (q_grasp.size() == 0) {
            if (!blocked.empty()) ++r.blocking_pairs[blocked];
            continue;
          }
          ++r.grasps;
          cell_feasible = true;
          const int yaw_deg = static_cast<int>(std::lround(g.yaw_rad / kDeg));
          yaws_seen.insert(yaw_deg);
          r.yaw_min_deg = std::min(r.yaw_min_deg, static_cast<double>(yaw_deg));
          r.yaw_max_deg = std::max(r.yaw_max_deg, static_cast<double>(yaw_deg));
          ++r.grasps_per_tilt_deg[static_cast<int>(std::lround(g.tilt_rad / kDeg))];
          if (f.no_visibility) continue;
          ++r.grasps_by_sign[g.sign];
          // Each tag in turn: the head pointed at it (the optical axis through its centre).
          Eigen::VectorXd q = q_stationary;
          for (int i = 0; i < q_grasp.size(); ++i) q[arm.model_q_indices()[i]] = q_grasp[i];
          bool any_visible = false, all_pointed = true;
          double best_angle_deg = 1e9;
          for (size_t ti = 0; ti < tag_plates.size(); ++ti) {
            const int tag_link = tag_plates[ti].first, plate_label = tag_plates[ti].second;
            Eigen::VectorXd qh = head.home();
            bool pointed = false;
            for (int it = 0; it < 4; ++it) {
              for (int i = 0; i < qh.size(); ++i) q[head.model_q_indices()[i]] = qh[i];
              model.ForwardKinematicsAllLinks(q, &X_RL);
              const Eigen::Vector3d ray = X_RL[tag_link].translation() - X_RL[cam_link].translation();
              const ik::IkResult hr = head_solver.Solve(ik::IkTarget::AlignAxis(Eigen::Vector3d::UnitZ(), ray), qh);
              pointed = hr.converged();
              qh = hr.q;
            }
            for (int i = 0; i < qh.size(); ++i) q[head.model_q_indices()[i]] = qh[i];
            model.ForwardKinematicsAllLinks(q, &X_RL);
            const Eigen::Isometry3d X_WC = X_RL[cam_link], X_WT = X_RL[tag_link];
            const Eigen::Vector3d to_camera = (X_WC.translation() - X_WT.translation()).normalized();
            // hand_tag's z points into the plate: the face's outward normal is -z.
            const Eigen::Vector3d out_W = -X_WT.linear().col(2);
            const double angle_deg = std::acos(std::clamp(out_W.dot(to_camera), -1.0, 1.0)) / kDeg;
            // A target beyond the head's limits: the solver's nearest pose within them (the
            // camera's field of view may still hold the tag).
            all_pointed = all_pointed && pointed;
            best_angle_deg = std::min(best_angle_deg, angle_deg);
            // A face turned away from the camera cannot show its tag (from behind, the plate's
            // back would show the plate's label): not visible, no render.
            if (angle_deg >= 90.0) continue;
            std::vector<perception::RenderInstance> instances;
            for (const auto& m : scene_meshes) instances.push_back({&m, Eigen::Isometry3d::Identity()});
            instances.push_back({&mug_mesh, X_Wmug});
            instances.push_back({&handle_render, X_Wmug});
            robot.AppendInstances(X_RL, &instances);
            perception::Render(instances, cam, X_WC, {}, &images);
            // The whole tag and the plate's white margin: a 5 x 5 grid over +-40 mm of the face.
            bool visible = true;
            const Eigen::Isometry3d X_CT = X_WC.inverse() * X_WT;
            for (int a = -2; a <= 2 && visible; ++a) {
              for (int b = -2; b <= 2 && visible; ++b) {
                const Eigen::Vector3d p_C = X_CT * Eigen::Vector3d(0.02 * a, 0.02 * b, 0);
                if (p_C.z() <= 0) { visible = false; break; }
                const Eigen::Vector2d px = cam.Project(p_C);
                const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
                visible = u >= 0 && v >= 0 && u < cam.width && v < cam.height &&
                          images.label.at<int>(v, u) == plate_label;
              }
            }
            if (visible) ++r.visible_by_tag[tag_names[ti]];
            any_visible = any_visible || visible;
          }
          // The tag faced most squarely.
          r.angles_deg.push_back(best_angle_deg);
          (g.sign > 0 ? r.angles_up_deg : r.angles_down_deg).push_back(best_angle_deg);
          if (!all_pointed) ++r.head_unreachable;
          if (any_visible) {
            ++r.visible_by_sign[g.sign];
            ++r.visible;
            cell_visible = true;
            r.visible_grasps.push_back({p.x(), p.y(), g.yaw_rad, g.tilt_rad});
          }
        }
        if (cell_feasible) ++r.feasible_cells;
        if (cell_visible) ++r.visible_cells;
      }
    }
    r.feasible_yaws_deg.assign(yaws_seen.begin(), yaws_seen.end());
    results.push_back(r);
  }
  ShowProgress("study grasp", total, total);

  auto median = [](std::vector<double> v) {
    if (v.empty()) return std::nan("");
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  nlohmann::json j;
  j["urdf"] = urdf;
  j["seed"] = seed;
  j["attempts"] = attempts;
  j["grid"] = "9 x 11 bar positions x 0.25..0.65, y -0.45..0.05 m (step 0.05); 24 yaws x 3 tilts x 2 signs";
  for (const TableResult& r : results) {
    nlohmann::json t;
    t["table_top_m"] = r.top_m;
    t["cells"] = r.cells;
    t["feasible_cells"] = r.feasible_cells;
    t["feasible_fraction"] = Number(static_cast<double>(r.feasible_cells) / r.cells);
    t["targets"] = r.targets;
    t["ik_converged"] = r.ik_converged;
    t["grasps"] = r.grasps;
    t["yaw_min_deg"] = Number(r.grasps ? r.yaw_min_deg : std::nan(""));
    t["yaw_max_deg"] = Number(r.grasps ? r.yaw_max_deg : std::nan(""));
    t["feasible_yaws_deg"] = r.feasible_yaws_deg;
    nlohmann::json tilt;
    for (const auto& [deg, n] : r.grasps_per_tilt_deg) tilt[std::to_string(deg)] = n;
    t["grasps_per_tilt_deg"] = tilt;
    nlohmann::json pairs;
    for (const auto& [pair, n] : r.blocking_pairs) pairs[pair] = n;
    t["blocking_pairs"] = pairs;
    if (!f.no_visibility) {
      t["tag_visible_grasps"] = r.visible;
      t["tag_visible_fraction"] = Number(r.grasps ? static_cast<double>(r.visible) / r.grasps : std::nan(""));
      t["cells_with_visible_grasp"] = r.visible_cells;
      nlohmann::json by_tag = nlohmann::json::object();
      for (const std::string& name : tag_names) by_tag[name] = r.visible_by_tag.count(name) ? r.visible_by_tag.at(name) : 0;
      t["tag_visible_grasps_by_tag"] = by_tag;
      t["head_at_limit"] = r.head_unreachable;
      nlohmann::json vg = nlohmann::json::array();
      for (const auto& v : r.visible_grasps)
        vg.push_back({{"bar_x_m", v[0]}, {"bar_y_m", v[1]}, {"approach_yaw_rad", v[2]}, {"tilt_rad", v[3]}});
      t["visible_grasps"] = vg;
      t["tag_angle_median_deg"] = Number(median(r.angles_deg));
      for (const int sign : {+1, -1}) {
        const std::string k = sign > 0 ? "y_up" : "y_down";
        t[k]["grasps"] = r.grasps_by_sign.count(sign) ? r.grasps_by_sign.at(sign) : 0;
        t[k]["tag_visible"] = r.visible_by_sign.count(sign) ? r.visible_by_sign.at(sign) : 0;
        t[k]["tag_angle_median_deg"] = Number(median(sign > 0 ? r.angles_up_deg : r.angles_down_deg));
      }
    }
    j["tables"].push_back(t);
  }
  if (f.json) {
    PrintJson(j);
    return kExitOk;
  }
  for (const TableResult& r : results) {
    std::printf("table %.2f m: %d of %d cells (%.0f %%) have a collision-free side grasp; %d grasps of %d targets (%d with IK solutions)\n",
                r.top_m, r.feasible_cells, r.cells, 100.0 * r.feasible_cells / r.cells, r.grasps, r.targets, r.ik_converged);
    if (r.grasps)
      std::printf("  approach yaws %+.0f .. %+.0f deg (%zu of 24 yaws somewhere); grasps per tilt 0/15/30 deg: %d / %d / %d\n",
                  r.yaw_min_deg, r.yaw_max_deg, r.feasible_yaws_deg.size(), r.grasps_per_tilt_deg.count(0) ? r.grasps_per_tilt_deg.at(0) : 0,
                  r.grasps_per_tilt_deg.count(15) ? r.grasps_per_tilt_deg.at(15) : 0,
                  r.grasps_per_tilt_deg.count(30) ? r.grasps_per_tilt_deg.at(30) : 0);
    if (!f.no_visibility)
      std::printf("  tag wholly visible (head pointed at it) in %d of %d grasps (%.0f %%); %d cells with a visible grasp; head at a limit (nearest pose used): %d; tag normal vs camera ray median %.0f deg\n",
                  r.visible, r.grasps, r.grasps ? 100.0 * r.visible / r.grasps : 0.0, r.visible_cells,
                  r.head_unreachable, median(r.angles_deg));
    if (!f.no_visibility && tag_names.size() > 1) {
      std::printf("  grasps showing each tag:");
      for (size_t i = 0; i < tag_names.size(); ++i)
        std::printf(" %s %d%s", tag_names[i].c_str(),
                    r.visible_by_tag.count(tag_names[i]) ? r.visible_by_tag.at(tag_names[i]) : 0,
                    i + 1 < tag_names.size() ? "," : "\n");
    }
    if (!f.no_visibility) {
      auto at = [](const std::map<int, int>& m, int k) { return m.count(k) ? m.at(k) : 0; };
      std::printf("  grasp_frame +y up: %d grasps, tag visible in %d, angle median %.0f deg; +y down: %d grasps, visible in %d, median %.0f deg\n",
                  at(r.grasps_by_sign, 1), at(r.visible_by_sign, 1), median(r.angles_up_deg),
                  at(r.grasps_by_sign, -1), at(r.visible_by_sign, -1), median(r.angles_down_deg));
    }
    std::vector<std::pair<int, std::string>> top;
    for (const auto& [pair, n] : r.blocking_pairs) top.push_back({n, pair});
    std::sort(top.rbegin(), top.rend());
    std::printf("  IK solutions in collision, first pair:");
    for (size_t i = 0; i < top.size() && i < 5; ++i) std::printf(" %s (%d)%s", top[i].second.c_str(), top[i].first, i + 1 < std::min<size_t>(5, top.size()) ? "," : "");
    std::printf("\n");
  }
  return kExitOk;
}

}  // namespace

void AddStudyCommands(CLI::App* app, Commands* commands) {
  CLI::App* study = app->add_subcommand("study", "studies of the robot's geometry");
  study->require_subcommand(1);
  auto f = std::make_shared<StudyFlags>();
  CLI::App* c = study->add_subcommand(
      "grasp", "side grasps of a mug handle over issue 10's grid, and the tag's visibility");
  c->footer(
      "The handle's outer vertical bar (perception's mug: radius 0.04 m, height 0.10 m, 12 mm\n"
      "bars reaching 30 mm) stands at each of 9 x 11 positions (x 0.25..0.65 m, y -0.45..0.05 m,\n"
      "step 0.05) on the collision tests' table (top at each --tables height). grasp_frame is\n"
      "aimed at the bar's axis at mid-height: approach (+z) at 24 yaws (every 15 deg) x tilts 0,\n"
      "15, 30 deg down, closing axis (+x) horizontal, +y up or down; the mug stands beyond the bar\n"
      "along the approach. A grasp is an IK solution (from home, then --attempts - 1 seeded random\n"
      "seeds) free of self and scene collision with the fingers open. For every grasp and each of\n"
      "the hand's tags (hand_tag on grasp_frame's +y side, hand_tag2 on its -y side, if the robot\n"
      "has it) the head is pointed at the tag and, if the tag's face is turned towards the camera,\n"
      "the view is rendered (half resolution): the tag counts as visible when a 5 x 5 grid over\n"
      "+-40 mm of the plate's face shows the plate; a grasp is visible when a tag is. The angle\n"
      "is the tag's normal against the camera ray, of the tag faced most squarely.");
  c->add_option("--seed", f->seed, "random seed of the IK restarts, 0 .. 2^64-1 (default 1)")->type_name("S");
  c->add_option("--attempts", f->attempts, "IK solutions tried per grasp pose, 1..100 (default 3)")->type_name("N");
  c->add_option("--tables", f->tables, "table-top heights, m, comma-separated (default 0.70,0.85)")->type_name("H,..");
  c->add_flag("--no-visibility", f->no_visibility, "skip the head camera's renders");
  c->add_flag("--json", f->json, "print one JSON object");
  AddUrdfFlag(c, &f->urdf);
  commands->push_back({c, [f] { return RunStudy(*f); }});
}

}  // namespace shelly::cli
