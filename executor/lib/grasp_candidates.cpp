// Grasp candidates for a mug handle: enumeration, IK, contact rules, tool-axis approach and the
// tag's visibility from the head camera. See the header for what each stage decides.
#include "shelly/executor/grasp_candidates.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include "shelly/collision/collision_checker.h"
#include "shelly/collision/world.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/perception/renderer.h"
#include "shelly/perception/simulated_camera.h"
#include "shelly/perception/tabletop.h"
#include "shelly/planning/cartesian.h"

namespace shelly::executor {
namespace {

constexpr double kPi = 3.14159265358979323846;
// The prefix of a rejection's "pair" when a robot body came too close to a clear object.
constexpr char kBodyClearance[] = "body clearance ";
// Likewise when the approach brought the arm within GraspOptions::body_margin_m of the robot's body.
constexpr char kBodyMargin[] = "arm margin ";

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

void ValidateOptions(const GraspOptions& o) {
  auto fail = [](const std::string& field, const std::string& why) {
    throw std::invalid_argument("GraspOptions: field '" + field + "' " + why);
  };
  if (o.tilts_rad.empty()) fail("tilts_rad", "is empty");
  for (double t : o.tilts_rad)
    if (!std::isfinite(t) || t < 0 || t >= 0.5 * kPi) fail("tilts_rad", "must be in [0, pi/2)");
  if (!std::isfinite(o.approach_step_rad) || o.approach_step_rad <= 0 || o.approach_step_rad > kPi)
    fail("approach_step_rad", "must be in (0, pi]");
  if (!std::isfinite(o.max_approach_offset_rad) || o.max_approach_offset_rad < 0 ||
      o.max_approach_offset_rad > 0.5 * kPi + 1e-12)
    fail("max_approach_offset_rad", "must be in [0, pi/2]");
  if (!std::isfinite(o.pregrasp_distance_m) || o.pregrasp_distance_m <= 0 ||
      o.pregrasp_distance_m > 0.5)
    fail("pregrasp_distance_m", "must be in (0, 0.5] m");
  if (!std::isfinite(o.approach_step_m) || o.approach_step_m <= 0)
    fail("approach_step_m", "must be > 0");
  if (!std::isfinite(o.max_joint_jump_rad) || o.max_joint_jump_rad <= 0)
    fail("max_joint_jump_rad", "must be > 0");
  if (!std::isfinite(o.approach_check_step_m) || o.approach_check_step_m <= 0)
    fail("approach_check_step_m", "must be > 0");
  if (!std::isfinite(o.min_pregrasp_clearance_m) || o.min_pregrasp_clearance_m < 0)
    fail("min_pregrasp_clearance_m", "must be >= 0");
  if (!std::isfinite(o.min_body_clearance_m) || o.min_body_clearance_m < 0)
    fail("min_body_clearance_m", "must be >= 0");
  for (const std::string& link : o.clearance_links)
    if (link.empty()) fail("clearance_links", "has an empty link name");
  if (!std::isfinite(o.body_margin_m) || o.body_margin_m < 0) fail("body_margin_m", "must be >= 0");
  if (o.body_margin_m > 0 && (o.margin_links.empty() || o.robot_body_links.empty()))
    fail(o.margin_links.empty() ? "margin_links" : "robot_body_links",
         "is empty with body_margin_m > 0");
  if (o.ik_seeds < 1) fail("ik_seeds", "must be >= 1");
  if (o.ik_max_iterations < 1) fail("ik_max_iterations", "must be >= 1");
  if (o.max_candidates < 0) fail("max_candidates", "must be >= 0");
  if (!std::isfinite(o.tag_size_m) || o.tag_size_m <= 0) fail("tag_size_m", "must be > 0");
  if (!std::isfinite(o.image_margin_px) || o.image_margin_px < 0)
    fail("image_margin_px", "must be >= 0");
  if (!std::isfinite(o.max_view_angle_rad) || o.max_view_angle_rad <= 0 ||
      o.max_view_angle_rad > 0.5 * kPi)
    fail("max_view_angle_rad", "must be in (0, pi/2]");
  if (!std::isfinite(o.min_visible_fraction) || o.min_visible_fraction < 0 ||
      o.min_visible_fraction > 1)
    fail("min_visible_fraction", "must be in [0, 1]");
  if (!o.tag_normal_T.allFinite() || std::abs(o.tag_normal_T.norm() - 1) > 1e-9)
    fail("tag_normal_T", "must be a unit vector");
  if (!o.X_LG.matrix().allFinite()) fail("X_LG", "must be finite");
  const Eigen::Matrix3d R = o.X_LG.linear();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-9 ||
      R.determinant() < 0)
    fail("X_LG", "must have a proper rotation");
  try {
    o.intrinsics.Validate();
  } catch (const std::exception& e) {
    fail("intrinsics", e.what());
  }
}

// A seed for candidate `index`, IK seed `k`: independent of the evaluation order.
std::uint64_t Mix(std::uint64_t seed, std::uint64_t index, std::uint64_t k) {
  ik::SplitMix64 r(seed ^ (0x9E3779B97F4A7C15ull * (index + 1)) ^ (0xD1B54A32D192ED03ull * (k + 1)));
  return r.Next();
}

std::string LinkOf(const std::string& body) {
  const size_t hash = body.find('#');
  return hash == std::string::npos ? body : body.substr(0, hash);
}

bool Contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

// Inside the convex quadrilateral a-b-c-d (either winding)?
bool InsideQuad(const Eigen::Vector2d& p, const Eigen::Vector2d* c) {
  int sign = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d e = c[(i + 1) % 4] - c[i], w = p - c[i];
    const double cross = e.x() * w.y() - e.y() * w.x();
    const int s = cross > 0 ? 1 : (cross < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    else if (s != sign) return false;
  }
  return true;
}

double WrapAngle(double a) {
  a = std::remainder(a, 2 * kPi);
  return a <= -kPi ? a + 2 * kPi : a;
}

}  // namespace

std::string ValidateMug(const PerceivedMug& m) {
  auto bad = [](const std::string& field, const std::string& why) {
    return "PerceivedMug: field '" + field + "' " + why;
  };
  if (!Finite(m.center_B) || m.center_B.cwiseAbs().maxCoeff() > 1000)
    return bad("center_B", "must be finite and within 1000 m");
  if (!std::isfinite(m.radius_m) || m.radius_m <= 0 || m.radius_m > 0.5)
    return bad("radius_m", "must be in (0, 0.5] m");
  if (!std::isfinite(m.height_m) || m.height_m <= 0 || m.height_m > 1.0)
    return bad("height_m", "must be in (0, 1] m");
  if (!std::isfinite(m.handle_direction_rad) || std::abs(m.handle_direction_rad) > 4 * kPi)
    return bad("handle_direction_rad", "must be finite, within 4 pi");
  if (!Finite(m.handle_grasp_point_B) || m.handle_grasp_point_B.cwiseAbs().maxCoeff() > 1000)
    return bad("handle_grasp_point_B", "must be finite and within 1000 m");
  if (!std::isfinite(m.handle_bar_m) || m.handle_bar_m <= 0 || m.handle_bar_m > 0.1)
    return bad("handle_bar_m", "must be in (0, 0.1] m");
  if (!std::isfinite(m.handle_reach_m) || m.handle_reach_m <= m.handle_bar_m ||
      m.handle_reach_m > 0.2)
    return bad("handle_reach_m", "must be in (handle_bar_m, 0.2] m");
  if (!std::isfinite(m.handle_top_below_rim_m) || m.handle_top_below_rim_m < 0)
    return bad("handle_top_below_rim_m", "must be finite and >= 0");
  if (!std::isfinite(m.handle_bottom_above_base_m) || m.handle_bottom_above_base_m < 0)
    return bad("handle_bottom_above_base_m", "must be finite and >= 0");
  if (m.height_m - m.handle_top_below_rim_m - m.handle_bottom_above_base_m <= 2 * m.handle_bar_m)
    return bad("height_m", "leaves no room for the handle's outer bar between its top and "
                           "bottom bars (height - top_below_rim - bottom_above_base <= 2 bars)");
  return "";
}

const char* ToString(GraspStatus status) {
  switch (status) {
    case GraspStatus::kOk: return "ok";
    case GraspStatus::kNotGraspable: return "not_graspable";
    case GraspStatus::kInvalidInput: return "invalid_input";
  }
  return "unknown";
}

Eigen::Vector3d PerceivedMug::HandleDirection_B() const {
  return {std::cos(handle_direction_rad), std::sin(handle_direction_rad), 0.0};
}

Eigen::Vector3d PerceivedMug::BarAxisPoint_B() const {
  Eigen::Vector3d p = center_B + (radius_m + handle_reach_m - 0.5 * handle_bar_m) * HandleDirection_B();
  p.z() = handle_grasp_point_B.z();
  return p;
}

double BottomRimLeastRise(const PerceivedMug& mug, const Eigen::Vector3d& v_B,
                          const Eigen::Vector3d& w_B, const Eigen::Vector3d& about_B) {
  // A rim point p = c + r (cos a, sin a, 0): (w x (p - about)).z = (w x (c - about)).z
  // + r (w_x sin a - w_y cos a), whose least over a is -r |w_xy|.
  const Eigen::Vector3d c = mug.center_B - Eigen::Vector3d(0, 0, 0.5 * mug.height_m);
  return v_B.z() + w_B.cross(c - about_B).z() - mug.radius_m * w_B.head<2>().norm();
}

PerceivedMug PerceivedMug::FromTabletop(const perception::Tabletop& t) {
  if (!t.cup_found)
    throw std::invalid_argument("PerceivedMug::FromTabletop: no cup found (" + t.cup_reason + ")");
  if (t.handle_status != perception::HandleStatus::kFound)
    throw std::invalid_argument(std::string("PerceivedMug::FromTabletop: the handle is ") +
                                perception::ToString(t.handle_status) + " (" + t.handle_reason +
                                ")");
  PerceivedMug m;
  m.center_B = t.cup_center_W;
  m.radius_m = t.cup_radius_m;
  m.height_m = t.cup_height_m;
  m.handle_direction_rad = t.handle_direction_rad;
  m.handle_grasp_point_B = t.handle_grasp_point_W;
  return m;
}

void AddMugToWorld(const PerceivedMug& mug, collision::World* world, const MugObjectNames& names) {
  const std::string bad = ValidateMug(mug);
  if (!bad.empty()) throw std::invalid_argument("AddMugToWorld: " + bad);
  if (world == nullptr) throw std::invalid_argument("AddMugToWorld: world is null");
  Eigen::Isometry3d X_BM = Eigen::Isometry3d::Identity();
  X_BM.translation() = mug.center_B;
  X_BM.linear() = Eigen::AngleAxisd(mug.handle_direction_rad, Eigen::Vector3d::UnitZ()).matrix();
  world->AddCylinder(names.body, mug.radius_m, mug.height_m, X_BM);
  const double b = mug.handle_bar_m, r = mug.radius_m;
  const double x0 = r - b / 3, x1 = r + mug.handle_reach_m;
  const double z_hi = 0.5 * mug.height_m - mug.handle_top_below_rim_m;
  const double z_lo = -0.5 * mug.height_m + mug.handle_bottom_above_base_m;
  auto box = [&](const std::string& name, const Eigen::Vector3d& size, const Eigen::Vector3d& c_M) {
    Eigen::Isometry3d X = X_BM;
    X.translation() = X_BM * c_M;
    world->AddBox(name, size, X);
  };
  box(names.handle_top, {x1 - x0, b, b}, {0.5 * (x0 + x1), 0, z_hi - 0.5 * b});
  box(names.handle_bottom, {x1 - x0, b, b}, {0.5 * (x0 + x1), 0, z_lo + 0.5 * b});
  box(names.handle_bar, {b, b, z_hi - z_lo - 2 * b}, {x1 - 0.5 * b, 0, 0.5 * (z_hi + z_lo)});
}

struct GraspCandidateFinder::Impl {
  Impl(const ik::RobotModel& m, GraspOptions o)
      : model(m),
        options(std::move(o)),
        arm(model, "base_link", options.grasp_link),
        solver(arm),
        camera(model, "base_link", options.camera_link),
        render(perception::RobotRenderModel::Load(model, 25, options.tag_size_m,
                                                   options.tag_plate_link, options.tag_link)) {
    ValidateOptions(options);
    for (const std::string& link : options.clearance_links) (void)model.link_index(link);
    if (options.body_margin_m > 0) {
      for (const std::string& link : options.margin_links) (void)model.link_index(link);
      for (const std::string& link : options.robot_body_links) (void)model.link_index(link);
    }
    tag_links.push_back(model.link_index(options.tag_link));
    plate_labels.push_back(perception::kRobotLabelBase + model.link_index(options.tag_plate_link));
    for (const GraspOptions::TagLinks& t : options.more_tags) {
      tag_links.push_back(model.link_index(t.tag_link));
      plate_labels.push_back(perception::kRobotLabelBase + model.link_index(t.plate_link));
    }
    const int yaw_q = model.joint_index(options.head_yaw_joint);
    const int pitch_q = model.joint_index(options.head_pitch_joint);
    (void)yaw_q;
    (void)pitch_q;
    // The camera chain must move by exactly the two head joints.
    const auto& names = camera.joint_names();
    for (int i = 0; i < camera.num_joints(); ++i) {
      if (names[i] == options.head_yaw_joint) cam_yaw = i;
      else if (names[i] == options.head_pitch_joint) cam_pitch = i;
    }
    if (camera.num_joints() != 2 || cam_yaw < 0 || cam_pitch < 0)
      throw std::invalid_argument("GraspOptions: camera_link '" + options.camera_link +
                                  "' must be moved by exactly head_yaw_joint and head_pitch_joint");
    if (options.q_model_rest.size() == 0) {
      q_rest = model.home_configuration();
    } else {
      if (options.q_model_rest.size() != model.num_positions() || !options.q_model_rest.allFinite())
        throw std::invalid_argument("GraspOptions: field 'q_model_rest' must be finite with " +
                                    std::to_string(model.num_positions()) + " entries");
      q_rest = options.q_model_rest;
    }
    X_GL = options.X_LG.inverse();
    axis_L = options.X_LG.linear().col(2);
  }

  // Every contact at q pairs a touch link with a touch object? (The first offending pair into
  // *pair when not.)
  bool ContactsAllowed(const collision::CollisionChecker& checker, const Eigen::VectorXd& q,
                       collision::CollisionChecker::Context* ctx, std::string* pair) {
    contacts.clear();
    const collision::CollisionResult r = checker.Check(q, ctx, collision::CheckScope::kAll, &contacts);
    if (!r.in_collision) return true;
    if (contacts.empty()) contacts.push_back(r.first);
    for (const collision::Contact& c : contacts) {
      const std::string a = LinkOf(checker.body_name(c.body_a, *ctx));
      const std::string b = LinkOf(checker.body_name(c.body_b, *ctx));
      const bool ok = (Contains(options.touch_links, a) && Contains(options.touch_objects, b)) ||
                      (Contains(options.touch_links, b) && Contains(options.touch_objects, a));
      if (!ok) {
        *pair = a < b ? a + " - " + b : b + " - " + a;
        return false;
      }
    }
    return true;
  }

  // Every tag's view (ScoreTag); the best into c's view fields (see GraspOptions::more_tags).
  void ScoreView(const Eigen::VectorXd& q_arm, GraspCandidate* c) {
    // ScoreTag writes every view field on every call, so each tag's view is a copy of c with
    // those fields (and `tag`) set; the best replaces c whole.
    GraspCandidate best = *c;
    for (size_t k = 0; k < tag_links.size(); ++k) {
      GraspCandidate v = *c;
      ScoreTag(q_arm, tag_links[k], plate_labels[k], &v);
      v.tag = static_cast<int>(k);
      const bool better = k == 0 || (Visible(v) && !Visible(best)) ||
                          (Visible(v) == Visible(best) && v.score > best.score);
      if (better) best = v;
    }
    *c = best;
  }

  // Head angles that centre tag `tag_link`; the camera pose; the tag's view (the plate's
  // render label `plate_label`). Fills the view fields.
  // With head_fixed (the camera chain's joint order; clamped to the limits) the head stays there
  // (no centring; head_centred false), and square_m > 0
  // replaces tag_size_m as the square judged (in the image, unhidden); ring_px > 0 also measures
  // occluder_px over a ring of that width about the square.
  void ScoreTag(const Eigen::VectorXd& q_arm, int tag_link, int plate_label, GraspCandidate* c,
                const Eigen::Vector2d* head_fixed = nullptr, double square_m = 0.0,
                double ring_px = 0.0) {
    Eigen::VectorXd q = q_rest;
    for (int i = 0; i < arm.num_joints(); ++i) q[arm.model_q_indices()[i]] = q_arm[i];
    Eigen::VectorXd h = Eigen::VectorXd::Zero(2);
    const Eigen::VectorXd& lo = camera.lower_limits();
    const Eigen::VectorXd& hi = camera.upper_limits();
    for (int i = 0; i < 2; ++i) h[i] = std::clamp(camera.home()[i], lo[i], hi[i]);
    for (int i = 0; i < 2; ++i) q[camera.model_q_indices()[i]] = h[i];
    model.ForwardKinematicsAllLinks(q, &X_BL);
    const Eigen::Isometry3d X_BT = X_BL[static_cast<size_t>(tag_link)];
    const Eigen::Vector3d p_BT = X_BT.translation();
    ik::ChainWorkspace& ws = cam_ws;
    // The tag centre's angular offset from the optical axis (atan x/z, atan y/z).
    auto error = [&](const Eigen::VectorXd& hv) {
      camera.ForwardKinematics(hv, &ws);
      const Eigen::Vector3d d = ws.X_RT.inverse() * p_BT;
      return Eigen::Vector2d(std::atan2(d.x(), d.z()), std::atan2(d.y(), d.z()));
    };
    c->head_centred = false;
    if (head_fixed != nullptr)
      for (int i = 0; i < 2; ++i) h[i] = std::clamp((*head_fixed)[i], lo[i], hi[i]);
    for (int it = 0; it < 30 && head_fixed == nullptr; ++it) {
      const Eigen::Vector2d e = error(h);
      if (e.cwiseAbs().maxCoeff() < 1e-6) {
        c->head_centred = true;
        break;
      }
      Eigen::Matrix2d J;
      for (int j = 0; j < 2; ++j) {
        Eigen::VectorXd hp = h;
        hp[j] += 1e-6;
        J.col(j) = (error(hp) - e) / 1e-6;
      }
      Eigen::Vector2d step = -J.colPivHouseholderQr().solve(e);
      if (!step.allFinite()) break;
      const double n = step.norm();
      if (n > 0.5) step *= 0.5 / n;
      Eigen::VectorXd h_new = h;
      for (int i = 0; i < 2; ++i) h_new[i] = std::clamp(h[i] + step[i], lo[i], hi[i]);
      if ((h_new - h).cwiseAbs().maxCoeff() < 1e-10) break;  // stuck at a limit
      h = h_new;
    }
    camera.ForwardKinematics(h, &ws);
    const Eigen::Isometry3d X_BC = ws.X_RT;
    // The robot as rendered: the head where it now points.
    for (int i = 0; i < 2; ++i) q[camera.model_q_indices()[i]] = h[i];
    model.ForwardKinematicsAllLinks(q, &X_BL);
    c->head_yaw_rad = h[cam_yaw];
    c->head_pitch_rad = h[cam_pitch];
    c->X_BC = X_BC;
    c->X_BTag = X_BT;
    const Eigen::Vector3d to_camera = X_BC.translation() - p_BT;
    c->tag_distance_m = to_camera.norm();
    c->view_angle_rad =
        std::acos(std::clamp((X_BT.linear() * options.tag_normal_T).dot(to_camera.normalized()), -1.0, 1.0));
    const perception::Intrinsics& K = options.intrinsics;
    const Eigen::Isometry3d X_CT = X_BC.inverse() * X_BT;
    const double s = 0.5 * (square_m > 0 ? square_m : options.tag_size_m);
    const Eigen::Vector3d corners_T[4] = {{-s, -s, 0}, {s, -s, 0}, {s, s, 0}, {-s, s, 0}};
    Eigen::Vector2d px[4];
    bool in_image = true;
    const double m = options.image_margin_px;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d p_C = X_CT * corners_T[i];
      if (!(p_C.z() > 0.05)) {
        in_image = false;
        break;
      }
      px[i] = K.HasDistortion() ? K.ProjectDistorted(p_C) : K.Project(p_C);
      if (!(px[i].x() >= m - 0.5 && px[i].x() <= K.width - 0.5 - m && px[i].y() >= m - 0.5 &&
            px[i].y() <= K.height - 0.5 - m))
        in_image = false;
    }
    const Eigen::Vector3d centre_C = X_CT.translation();
    c->tag_center_px = centre_C.z() > 0 ? K.Project(centre_C) : Eigen::Vector2d(NAN, NAN);
    c->tag_in_image = in_image;
    c->visible_fraction = 0.0;
    if (in_image && c->view_angle_rad < 0.5 * kPi) {
      // Render the model robot over the tag's bounding box only (undistorted: the labels of a
      // pinhole camera with the same focal lengths, shifted to the box).
      if (K.HasDistortion())
        for (int i = 0; i < 4; ++i) px[i] = K.Project(X_CT * corners_T[i]);
      double u_min = 1e9, u_max = -1e9, v_min = 1e9, v_max = -1e9;
      for (const auto& p : px) {
        u_min = std::min(u_min, p.x());
        u_max = std::max(u_max, p.x());
        v_min = std::min(v_min, p.y());
        v_max = std::max(v_max, p.y());
      }
      // The box grown by the ring searched for occluders (within the image; without a ring the
      // tag's own box, as stage 4 has always judged it).
      const double ring = std::max(0.0, ring_px);
      int u0 = static_cast<int>(std::floor(u_min - ring)), v0 = static_cast<int>(std::floor(v_min - ring));
      int u1 = static_cast<int>(std::ceil(u_max + ring)), v1 = static_cast<int>(std::ceil(v_max + ring));
      if (ring > 0) {
        u0 = std::max(0, u0);
        v0 = std::max(0, v0);
        u1 = std::min(K.width - 1, u1);
        v1 = std::min(K.height - 1, v1);
      }
      perception::Intrinsics roi;
      roi.width = std::max(1, u1 - u0 + 1);
      roi.height = std::max(1, v1 - v0 + 1);
      roi.fx = K.fx;
      roi.fy = K.fy;
      roi.cx = K.cx - u0;
      roi.cy = K.cy - v0;
      instances.clear();
      render.AppendInstances(X_BL, &instances);
      perception::Render(instances, roi, X_BC, perception::RenderOptions(), &images);
      int total = 0, seen = 0;
      // The tag's plane in C (n_C . p = d_C) for the ring's depth test.
      const Eigen::Vector3d n_C = X_CT.linear().col(2);
      const double d_C = n_C.dot(X_CT.translation());
      for (int v = 0; v < roi.height; ++v)
        for (int u = 0; u < roi.width; ++u) {
          const Eigen::Vector2d p(u0 + u, v0 + v);
          if (!InsideQuad(p, px)) {
            if (ring <= 0) continue;
            // A surface in front of the tag's plane (by more than 5 mm) near the square.
            const float z = images.depth_m.at<float>(v, u);
            if (!(z > 0)) continue;
            const Eigen::Vector3d r((p.x() - K.cx) / K.fx, (p.y() - K.cy) / K.fy, 1.0);
            const double nr = n_C.dot(r);
            if (std::abs(nr) < 1e-9) continue;
            const double z_plane = d_C / nr;
            if (z_plane > 0 && z >= z_plane - 0.005) continue;
            double dist = 1e18;
            for (int i = 0; i < 4; ++i) {
              const Eigen::Vector2d a = px[i], e = px[(i + 1) % 4] - px[i];
              const double t = std::clamp((p - a).dot(e) / std::max(1e-12, e.squaredNorm()), 0.0, 1.0);
              dist = std::min(dist, (p - a - t * e).norm());
            }
            c->occluder_px = std::min(c->occluder_px, dist);
            continue;
          }
          ++total;
          if (images.label.at<int>(v, u) == plate_label) ++seen;
          else if (ring > 0) c->occluder_px = 0.0;
        }
      c->visible_fraction = total > 0 ? static_cast<double>(seen) / total : 0.0;
    }
    c->score = std::cos(c->view_angle_rad) * c->visible_fraction;
  }

  bool Visible(const GraspCandidate& c) const {
    return c.tag_in_image && c.view_angle_rad <= options.max_view_angle_rad &&
           c.visible_fraction >= options.min_visible_fraction;
  }

  ik::RobotModel model;
  GraspOptions options;
  ik::KinematicChain arm;
  ik::LmIkSolver solver;
  ik::KinematicChain camera;
  perception::RobotRenderModel render;
  std::vector<int> tag_links, plate_labels;  // tag_link, then more_tags
  int cam_yaw = -1, cam_pitch = -1;
  Eigen::VectorXd q_rest;
  Eigen::Isometry3d X_GL = Eigen::Isometry3d::Identity();
  Eigen::Vector3d axis_L = Eigen::Vector3d::UnitZ();
  ik::ChainWorkspace cam_ws = camera.MakeWorkspace();
  std::vector<Eigen::Isometry3d> X_BL;
  std::vector<collision::Contact> contacts;
  std::vector<perception::RenderInstance> instances;
  perception::RenderImages images;
};

GraspCandidateFinder::GraspCandidateFinder(const ik::RobotModel& model, GraspOptions options)
    : impl_(std::make_unique<Impl>(model, std::move(options))) {}
GraspCandidateFinder::~GraspCandidateFinder() = default;
GraspCandidateFinder::GraspCandidateFinder(GraspCandidateFinder&&) noexcept = default;
const GraspOptions& GraspCandidateFinder::options() const { return impl_->options; }

Eigen::Isometry3d GraspCandidateFinder::GraspPose(const Eigen::VectorXd& q_arm) const {
  return impl_->arm.TipPose(q_arm) * impl_->options.X_LG;
}

GraspCandidate GraspCandidateFinder::ViewAt(const Eigen::VectorXd& q_arm) {
  if (q_arm.size() != impl_->arm.num_joints() || !q_arm.allFinite())
    throw std::invalid_argument("ViewAt: q_arm must be finite with " +
                                std::to_string(impl_->arm.num_joints()) + " entries");
  GraspCandidate c;
  impl_->ScoreView(q_arm, &c);
  return c;
}

GraspCandidate GraspCandidateFinder::ViewFrom(const Eigen::VectorXd& q_arm,
                                              const Eigen::Vector2d& head_q, int tag,
                                              double square_m, double ring_px) {
  Impl& m = *impl_;
  if (q_arm.size() != m.arm.num_joints() || !q_arm.allFinite())
    throw std::invalid_argument("ViewFrom: q_arm must be finite with " +
                                std::to_string(m.arm.num_joints()) + " entries");
  if (!head_q.allFinite()) throw std::invalid_argument("ViewFrom: head_q must be finite");
  if (tag < 0 || tag >= static_cast<int>(m.tag_links.size()))
    throw std::invalid_argument("ViewFrom: tag " + std::to_string(tag) + " is not 0.." +
                                std::to_string(m.tag_links.size() - 1));
  if (!(std::isfinite(square_m) && square_m >= 0))
    throw std::invalid_argument("ViewFrom: square_m must be finite and >= 0");
  if (!(std::isfinite(ring_px) && ring_px >= 0))
    throw std::invalid_argument("ViewFrom: ring_px must be finite and >= 0");
  // head_q is (yaw, pitch); ScoreTag reads it in the camera chain's joint order.
  Eigen::Vector2d h;
  h[m.cam_yaw] = head_q[0];
  h[m.cam_pitch] = head_q[1];
  GraspCandidate c;
  m.ScoreTag(q_arm, m.tag_links[static_cast<size_t>(tag)], m.plate_labels[static_cast<size_t>(tag)],
             &c, &h, square_m, ring_px);
  c.tag = tag;
  return c;
}

bool GraspCandidateFinder::TagVisible(const GraspCandidate& view) const {
  return impl_->Visible(view);
}

GraspCandidatesResult GraspCandidateFinder::Find(const PerceivedMug& mug,
                                                 const collision::CollisionChecker& checker) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  const GraspOptions& o = m.options;
  GraspCandidatesResult result;
  auto finish = [&]() {
    result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return result;
  };
  result.message = ValidateMug(mug);
  if (!result.message.empty()) return finish();
  if (checker.chain().joint_names() != m.arm.joint_names()) {
    result.message = "checker: its chain '" + checker.chain().root_link() + "' -> '" +
                     checker.chain().tip_link() + "' does not move the joints of 'base_link' -> '" +
                     o.grasp_link + "' in the same order";
    return finish();
  }
  collision::CollisionChecker::Context ctx = checker.MakeContext();
  // The bodies the robot must keep clear of at the grasp, and the robot's own bodies.
  std::vector<int> clear_bodies, robot_bodies;
  for (const std::string& name : o.clear_objects) {
    int found = -1;
    for (int i = 0; i < checker.num_bodies(ctx) && found < 0; ++i)
      if (checker.body_name(i, ctx) == name) found = i;
    if (found < 0) {
      result.message = "GraspOptions: field 'clear_objects': the checker's world has no object '" +
                       name + "'";
      return finish();
    }
    clear_bodies.push_back(found);
  }
  for (int i = 0; i < checker.num_bodies(ctx); ++i)
    if (Contains(o.clearance_links, LinkOf(checker.body_name(i, ctx))) &&
        std::find(clear_bodies.begin(), clear_bodies.end(), i) == clear_bodies.end())
      robot_bodies.push_back(i);
  // Step 3b's bodies: the arm's margin links and the robot's fixed body.
  std::vector<int> margin_bodies, fixed_bodies;
  if (o.body_margin_m > 0)
    for (int i = 0; i < checker.num_bodies(ctx); ++i) {
      const std::string link = LinkOf(checker.body_name(i, ctx));
      if (Contains(o.margin_links, link)) margin_bodies.push_back(i);
      if (Contains(o.robot_body_links, link)) fixed_bodies.push_back(i);
    }
  auto arm_body_clearance = [&](const std::vector<Eigen::VectorXd>& qs, std::string* pair) {
    double least = std::numeric_limits<double>::infinity();
    auto at = [&](const Eigen::VectorXd& q) {
      checker.Check(q, &ctx, collision::CheckScope::kAll, nullptr);
      for (int a : margin_bodies)
        for (int f : fixed_bodies) {
          const double d = checker.PairDistance(a, f, &ctx);
          if (d < least) {
            least = d;
            *pair = LinkOf(checker.body_name(a, ctx)) + " - " + LinkOf(checker.body_name(f, ctx));
          }
        }
    };
    for (size_t k = 0; k < qs.size(); k += std::max<size_t>(1, qs.size() / 4)) at(qs[k]);
    if (!qs.empty()) at(qs.back());
    return least;
  };

  ik::IkOptions iko;
  iko.tolerance_m = 1e-6;
  iko.tolerance_rad = 1e-6;
  iko.max_time_s = 0;
  iko.max_iterations = o.ik_max_iterations;

  const Eigen::Vector3d p_bar = mug.BarAxisPoint_B();
  const double psi0 = mug.handle_direction_rad + kPi;
  const int half = static_cast<int>(std::floor(o.max_approach_offset_rad / o.approach_step_rad + 1e-9));
  std::map<std::string, int> pair_counts;
  int index = -1;
  auto enough = [&]() {
    return o.max_candidates > 0 && static_cast<int>(result.candidates.size()) >= o.max_candidates;
  };
  for (double tilt : o.tilts_rad) {
    for (int step = -half; step <= half && !enough(); ++step) {
      for (int sense : {1, -1}) {
        if (sense == -1 && !o.both_senses) continue;
        if (enough()) break;
        ++index;
        ++result.tried;
        GraspCandidate c;
        c.index = index;
        c.tilt_rad = tilt;
        c.approach_offset_rad = step * o.approach_step_rad;
        c.approach_yaw_rad = WrapAngle(psi0 + c.approach_offset_rad);
        c.sense = sense;
        const double cp = std::cos(c.approach_yaw_rad), sp = std::sin(c.approach_yaw_rad);
        const Eigen::Vector3d z(std::cos(tilt) * cp, std::cos(tilt) * sp, -std::sin(tilt));
        const Eigen::Vector3d x = sense * Eigen::Vector3d(-sp, cp, 0);
        c.X_BG.linear() << x, z.cross(x), z;
        c.X_BG.translation() = p_bar;
        c.X_BGpre = c.X_BG * Eigen::Translation3d(0, 0, -o.pregrasp_distance_m);
        const ik::IkTarget target = ik::IkTarget::Pose6D(c.X_BG * m.X_GL);

        // Progress: 0 nothing, 1 IK, 2 grasp contacts, 3 retreat, 4 pre-grasp free, 5 approach,
        // 6 the arm's body margin, 7 visible.
        int best = 0;
        bool all_unreachable = true;
        std::string best_pair;
        std::vector<Eigen::VectorXd> solutions;
        bool accepted = false;
        for (int k = 0; k < o.ik_seeds && !accepted; ++k) {
          Eigen::VectorXd seed = m.arm.home();
          if (k > 0) {
            ik::SplitMix64 rng(Mix(o.seed, static_cast<std::uint64_t>(index), static_cast<std::uint64_t>(k)));
            rng.FillWithin(m.arm.lower_limits(), m.arm.upper_limits(), &seed);
          }
          iko.random_seed = Mix(o.seed ^ 0x5EEDull, static_cast<std::uint64_t>(index), static_cast<std::uint64_t>(k));
          m.solver.set_options(iko);
          const ik::IkResult ikr = m.solver.Solve(target, seed);
          ++result.ik_solves;
          if (ikr.status != ik::IkStatus::kUnreachable) all_unreachable = false;
          // The first solve's own seeded restarts cover the joint space: a pose it cannot reach
          // is not tried from other seeds (which only look for other branches of a reachable
          // pose when the first one collides).
          if (!ikr.converged()) {
            if (k == 0) break;
            continue;
          }
          bool repeat = false;
          for (const auto& s : solutions) repeat = repeat || (s - ikr.q).cwiseAbs().maxCoeff() < 1e-3;
          if (repeat) continue;
          solutions.push_back(ikr.q);
          int level = 1;
          std::string pair;
          auto stop = [&]() {
            if (level > best || (level == best && best_pair.empty())) {
              best = level;
              best_pair = pair;
            }
          };
          if (!m.ContactsAllowed(checker, ikr.q, &ctx, &pair)) {
            stop();
            continue;
          }
          // The body clearance at the grasp (the state of ContactsAllowed's check).
          double clearance = std::numeric_limits<double>::infinity();
          std::string clearance_link, clearance_object;
          for (int b : clear_bodies)
            for (int i : robot_bodies) {
              const double d = checker.PairDistance(i, b, &ctx);
              if (d < clearance) {
                clearance = d;
                clearance_link = LinkOf(checker.body_name(i, ctx));
                clearance_object = checker.body_name(b, ctx);
              }
            }
          if (!(clearance >= o.min_body_clearance_m)) {
            pair = kBodyClearance + clearance_link + " - " + clearance_object;
            stop();
            continue;
          }
          level = 2;
          const planning::CartesianResult back = planning::PlanToolAxisMove(
              m.arm, ikr.q, m.axis_L, -o.pregrasp_distance_m, o.approach_step_m,
              o.max_joint_jump_rad);
          if (back.status != planning::CartesianStatus::kOk) {
            stop();
            continue;
          }
          level = 3;
          const Eigen::VectorXd q_pre = back.waypoints.back();
          const collision::CollisionResult pre = checker.Check(q_pre, &ctx);
          if (pre.in_collision) {
            const std::string a = LinkOf(checker.body_name(pre.first.body_a, ctx));
            const std::string b = LinkOf(checker.body_name(pre.first.body_b, ctx));
            pair = a < b ? a + " - " + b : b + " - " + a;
            stop();
            continue;
          }
          const collision::DistanceResult dist = checker.Distance(q_pre, &ctx);
          if (!(dist.distance_m >= o.min_pregrasp_clearance_m)) {
            pair = "clearance " + LinkOf(checker.body_name(dist.body_a, ctx)) + " - " +
                   LinkOf(checker.body_name(dist.body_b, ctx));
            stop();
            continue;
          }
          level = 4;
          const planning::CartesianResult fwd = planning::PlanToolAxisMove(
              m.arm, q_pre, m.axis_L, o.pregrasp_distance_m, o.approach_step_m,
              o.max_joint_jump_rad);
          bool ok = fwd.status == planning::CartesianStatus::kOk &&
                    (fwd.waypoints.back() - ikr.q).cwiseAbs().maxCoeff() <= 1e-3;
          for (size_t w = 1; ok && w < fwd.waypoints.size(); ++w) {
            const Eigen::VectorXd& qa = fwd.waypoints[w - 1];
            const Eigen::VectorXd& qb = fwd.waypoints[w];
            const double bound = checker.DisplacementBound(qa, qb, &ctx);
            const int steps = std::max(1, static_cast<int>(std::ceil(bound / o.approach_check_step_m)));
            for (int s = 1; ok && s <= steps; ++s) {
              const Eigen::VectorXd q = qa + (qb - qa) * (static_cast<double>(s) / steps);
              ok = m.ContactsAllowed(checker, q, &ctx, &pair);
            }
          }
          if (!ok) {
            stop();
            continue;
          }
          level = 5;
          double arm_body = std::numeric_limits<double>::infinity();
          if (o.body_margin_m > 0) {
            std::string margin_pair;
            arm_body = arm_body_clearance(fwd.waypoints, &margin_pair);
            if (!(arm_body >= o.body_margin_m)) {
              pair = kBodyMargin + margin_pair;
              stop();
              continue;
            }
          }
          level = 6;
          c.arm_body_clearance_m = arm_body;
          c.q_grasp = ikr.q;
          c.q_pregrasp = q_pre;
          c.approach = fwd.waypoints;
          c.ik_seed = k;
          c.pregrasp_clearance_m = dist.distance_m;
          c.body_clearance_m = clearance;
          c.body_clearance_link = clearance_link;
          m.ScoreView(q_pre, &c);
          if (o.require_visible_tag && !m.Visible(c)) {
            stop();
            continue;
          }
          level = 7;
          stop();
          accepted = true;
        }
        if (accepted) {
          result.candidates.push_back(std::move(c));
          continue;
        }
        switch (best) {
          case 0:
            ++result.rejected.ik;
            if (all_unreachable) ++result.rejected.ik_unreachable;
            break;
          case 1:
          case 3:
            ++result.rejected.collision;
            if (best_pair.rfind(kBodyClearance, 0) == 0) ++result.rejected.body_clearance;
            if (!best_pair.empty()) ++pair_counts[best_pair];
            break;
          case 2:
          case 4:
            ++result.rejected.approach;
            if (!best_pair.empty()) ++pair_counts[best_pair];
            break;
          case 5:
            ++result.rejected.body_margin;
            if (!best_pair.empty()) ++pair_counts[best_pair];
            break;
          default:
            ++result.rejected.visibility;
            break;
        }
      }
    }
  }
  std::stable_sort(result.candidates.begin(), result.candidates.end(),
                   [](const GraspCandidate& a, const GraspCandidate& b) { return a.score > b.score; });
  if (!result.candidates.empty()) {
    result.status = GraspStatus::kOk;
    return finish();
  }
  result.status = GraspStatus::kNotGraspable;
  const GraspRejections& r = result.rejected;
  std::ostringstream s;
  s << "not graspable: " << result.tried << " candidates tried, rejected " << r.ik << " by IK ("
    << r.ik_unreachable << " beyond the arm's reach), " << r.collision << " by collision ("
    << r.body_clearance << " closer than " << 1e3 * o.min_body_clearance_m << " mm to";
  for (size_t i = 0; i < o.clear_objects.size(); ++i)
    s << (i == 0 ? " '" : ", '") << o.clear_objects[i] << "'";
  s << "), "
    << r.approach << " by approach, ";
  if (o.body_margin_m > 0)
    s << r.body_margin << " by the approach's arm within " << 1e3 * o.body_margin_m
      << " mm of the robot's own body, ";
  s << r.visibility << " by tag visibility";
  const int most = std::max({r.ik, r.collision, r.approach, r.body_margin, r.visibility});
  s << "; mostly "
    << (most == r.ik ? (r.ik_unreachable == r.ik ? "out of the arm's reach" : "no IK solution")
        : most == r.collision   ? "collision"
        : most == r.approach    ? "the approach"
        : most == r.body_margin ? "the arm's margin to the robot's own body"
                                : "the tag not seen");
  if (!pair_counts.empty()) {
    const auto top = std::max_element(pair_counts.begin(), pair_counts.end(),
                                      [](const auto& a, const auto& b) { return a.second < b.second; });
    s << "; most frequent contact " << top->first << " (" << top->second << " candidates)";
  }
  result.message = s.str();
  return finish();
}

}  // namespace shelly::executor
