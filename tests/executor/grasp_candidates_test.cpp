// Grasp candidates for a mug handle: known answers on a clear case, an unreachable mug, a
// handle facing away, every candidate re-checked independently (exhaustive collision check,
// FK), determinism, bad input.
#include "shelly/executor/grasp_candidates.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/world.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/perception/renderer.h"
#include "shelly/perception/simulated_camera.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180;

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}
std::shared_ptr<const collision::RobotGeometry> Geometry() {
  static const auto g =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(Model()));
  return g;
}

GraspOptions Options() { return GraspOptions(); }

// A 0.70 m table (top 0.60 x 0.80 m, 3 cm thick, centred at x 0.55, y -0.15) and the mug on it.
struct Scene {
  collision::World world;
  std::unique_ptr<collision::CollisionChecker> checker;
  PerceivedMug mug;
};

PerceivedMug Mug(double x, double y, double handle_deg, double table_m = 0.70) {
  PerceivedMug m;
  m.radius_m = 0.04;
  m.height_m = 0.10;
  m.center_B = Eigen::Vector3d(x, y, table_m + 0.5 * m.height_m);
  m.handle_direction_rad = handle_deg * kDeg;
  m.handle_grasp_point_B =
      m.center_B + (m.radius_m + 0.5 * m.handle_reach_m) * m.HandleDirection_B() +
      Eigen::Vector3d(0, 0, 0.5 * (m.handle_bottom_above_base_m - m.handle_top_below_rim_m));
  return m;
}

std::unique_ptr<Scene> MakeScene(const PerceivedMug& mug, double table_m = 0.70) {
  auto s = std::make_unique<Scene>();
  s->mug = mug;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.55, -0.15, table_m - 0.015);
  s->world.AddBox("table", Eigen::Vector3d(0.60, 0.80, 0.03), X);
  AddMugToWorld(mug, &s->world);
  s->checker = std::make_unique<collision::CollisionChecker>(
      Model(), Geometry(), collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &Model()),
      &s->world);
  return s;
}


// The arm's joints in the checker's (and the finder's) order.
const ik::KinematicChain& Arm() {
  static const ik::KinematicChain arm(Model(), "base_link", "grasp_frame");
  return arm;
}

// The robot at an arm configuration (other joints at home, head as given), rendered through
// the full 640 x 480 image: the fraction of pixel centres inside the tag's projected square
// that show the tag plate (an independent count: the finder renders only the tag's box).
double FullFrameVisibleFraction(const GraspCandidate& v, const Eigen::VectorXd& q_arm) {
  Eigen::VectorXd q = Model().home_configuration();
  for (int i = 0; i < Arm().num_joints(); ++i) q[Arm().model_q_indices()[i]] = q_arm[i];
  static const ik::KinematicChain head(Model(), "base_link", "rgbd_optical_frame");
  q[head.model_q_indices()[0]] = v.head_yaw_rad;  // head_yaw_joint, then head_pitch_joint
  q[head.model_q_indices()[1]] = v.head_pitch_rad;
  std::vector<Eigen::Isometry3d> X;
  Model().ForwardKinematicsAllLinks(q, &X);
  static const auto robot = perception::RobotRenderModel::Load(Model());
  std::vector<perception::RenderInstance> instances;
  robot.AppendInstances(X, &instances);
  const perception::Intrinsics K;
  const perception::RenderImages img = perception::Render(instances, K, v.X_BC);
  // The view's tag (GraspCandidate::tag: 0 hand_tag, 1 the default more_tags' hand_tag2).
  const int plate =
      perception::kRobotLabelBase + Model().link_index(v.tag == 0 ? "hand_tag_plate" : "hand_tag2_plate");
  const Eigen::Isometry3d X_CT = v.X_BC.inverse() * X[Model().link_index(v.tag == 0 ? "hand_tag" : "hand_tag2")];
  const double h = 0.035;
  Eigen::Vector2d c[4];
  const Eigen::Vector3d corners[4] = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  for (int i = 0; i < 4; ++i) c[i] = K.Project(X_CT * corners[i]);
  int total = 0, seen = 0;
  for (int y = 0; y < K.height; ++y)
    for (int x = 0; x < K.width; ++x) {
      bool pos = true, neg = true;
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector2d e = c[(i + 1) % 4] - c[i], w = Eigen::Vector2d(x, y) - c[i];
        const double cross = e.x() * w.y() - e.y() * w.x();
        pos = pos && cross >= 0;
        neg = neg && cross <= 0;
      }
      if (!pos && !neg) continue;
      ++total;
      seen += img.label.at<int>(y, x) == plate;
    }
  return total > 0 ? static_cast<double>(seen) / total : 0.0;
}

// At arm configuration q: the least FCL distance from the fingers and the hand
// (rightWrist2_link) to the mug's body ("mug"), and any robot body touching it (exhaustive).
struct BodyClearanceAt {
  double clearance_m = 1e9;
  std::string touching;
};
BodyClearanceAt BodyClearance(const collision::CollisionChecker& checker, const Eigen::VectorXd& q,
                              collision::CollisionChecker::Context* ctx) {
  BodyClearanceAt r;
  checker.CheckExhaustive(q, ctx);
  int body = -1;
  const int n = checker.num_bodies(*ctx);
  for (int i = 0; i < n; ++i)
    if (checker.body_name(i, *ctx) == "mug") body = i;
  EXPECT_GE(body, 0);
  for (int i = 0; i < n; ++i) {
    const std::string a = checker.body_name(i, *ctx);
    if (i == body || !Model().has_link(a.substr(0, a.find('#')))) continue;
    if (checker.PairInCollision(i, body, ctx) && r.touching.empty()) r.touching = a;
    if (a.rfind("rightFinger", 0) == 0 || a.rfind("rightWrist2_link", 0) == 0)
      r.clearance_m = std::min(r.clearance_m, checker.PairDistance(i, body, ctx));
  }
  return r;
}

// Every returned candidate re-checked without the finder's code: FK of an independent chain,
// the contract's geometry, the exhaustive collision check (world without the mug: nothing may
// touch; world with the mug: only the fingers may touch it), the approach densely.
void RecheckCandidates(const GraspCandidatesResult& r, const PerceivedMug& mug,
                       const GraspOptions& o, Scene* s) {
  SCOPED_TRACE(r.message);
  const ik::KinematicChain arm(Model(), "base_link", "grasp_frame");
  collision::World table_only;
  for (const auto& obj : s->world.objects())
    if (obj.name == "table") table_only.AddBox("table", Eigen::Vector3d(0.60, 0.80, 0.03), obj.X_PO);
  const collision::CollisionChecker no_mug(
      Model(), Geometry(), collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &Model()),
      &table_only);
  auto ctx_free = no_mug.MakeContext();
  auto ctx_mug = s->checker->MakeContext();
  const Eigen::Vector3d p_bar = mug.BarAxisPoint_B(), u = mug.HandleDirection_B();
  // Only the fingers may touch the mug's objects.
  auto only_fingers_touch_mug = [&](const Eigen::VectorXd& q) {
    s->checker->CheckExhaustive(q, &ctx_mug);
    const int n = s->checker->num_bodies(ctx_mug);
    for (int i = 0; i < n; ++i) {
      const std::string a = s->checker->body_name(i, ctx_mug);
      if (a.rfind("rightFinger", 0) == 0 || a == "table" || a.rfind("mug", 0) == 0) continue;
      for (int j = 0; j < n; ++j) {
        const std::string b = s->checker->body_name(j, ctx_mug);
        if (b.rfind("mug", 0) != 0 || i == j) continue;
        if (s->checker->PairInCollision(i, j, &ctx_mug)) return a + " touches " + b;
      }
    }
    return std::string();
  };
  for (const GraspCandidate& c : r.candidates) {
    SCOPED_TRACE("candidate " + std::to_string(c.index));
    for (const Eigen::VectorXd* q : {&c.q_grasp, &c.q_pregrasp}) {
      ASSERT_EQ(q->size(), 7);
      EXPECT_TRUE((q->array() >= arm.lower_limits().array()).all());
      EXPECT_TRUE((q->array() <= arm.upper_limits().array()).all());
    }
    const Eigen::Isometry3d X_BG = arm.TipPose(c.q_grasp);
    EXPECT_LT((X_BG.translation() - p_bar).norm(), 1e-4);  // on the bar's axis, mid-height
    EXPECT_LT((X_BG.translation() - c.X_BG.translation()).norm(), 1e-5);
    EXPECT_LT(Eigen::AngleAxisd(X_BG.linear().transpose() * c.X_BG.linear()).angle(), 1e-5);
    // grasp_candidates.h: "q_grasp's [FK] is X_BG within the IK's 1e-6" (each component, m;
    // the rotation's three within 1e-6 rad: its angle within sqrt(3) 1e-6).
    EXPECT_LE((X_BG.translation() - c.X_BG.translation()).cwiseAbs().maxCoeff(), 1e-6 + 1e-12);
    EXPECT_LE(Eigen::AngleAxisd(X_BG.linear().transpose() * c.X_BG.linear()).angle(),
              std::sqrt(3.0) * 1e-6 + 1e-12);
    const Eigen::Vector3d x = X_BG.linear().col(0), y = X_BG.linear().col(1), z = X_BG.linear().col(2);
    EXPECT_NEAR(x.z(), 0.0, 1e-5);                              // closing direction horizontal
    EXPECT_NEAR(std::abs(y.z()), std::cos(c.tilt_rad), 1e-5);  // y along the bar (within t)
    EXPECT_NEAR(-z.z(), std::sin(c.tilt_rad), 1e-5);           // tilted down by t
    EXPECT_LE(c.tilt_rad, 30 * kDeg + 1e-12);
    EXPECT_GE(-u.dot(z), -1e-5);  // from outside the mug or along the tangent
    const Eigen::Isometry3d X_BGpre = arm.TipPose(c.q_pregrasp);
    EXPECT_LT((X_BGpre.translation() - (p_bar - o.pregrasp_distance_m * z)).norm(), 1e-4);
    // PlanToolAxisMove's steps hold each rotation component within its IK's 1e-4 rad.
    EXPECT_LT(Eigen::AngleAxisd(X_BGpre.linear().transpose() * X_BG.linear()).angle(),
              std::sqrt(3.0) * 1e-4);
    // Nothing touches anything at the pre-grasp; at the grasp and along the approach only the
    // fingers touch, and only the mug.
    EXPECT_FALSE(s->checker->CheckExhaustive(c.q_pregrasp, &ctx_mug).in_collision);
    EXPECT_GE(s->checker->Distance(c.q_pregrasp, &ctx_mug).distance_m, o.min_pregrasp_clearance_m);
    EXPECT_EQ(c.pregrasp_clearance_m, s->checker->Distance(c.q_pregrasp, &ctx_mug).distance_m);
    ASSERT_GE(c.approach.size(), 2u);
    EXPECT_EQ(c.approach.front(), c.q_pregrasp);
    EXPECT_LT((c.approach.back() - c.q_grasp).cwiseAbs().maxCoeff(), 1e-3);
    for (size_t w = 1; w < c.approach.size(); ++w) {
      const Eigen::VectorXd &qa = c.approach[w - 1], &qb = c.approach[w];
      const double bound = no_mug.DisplacementBound(qa, qb, &ctx_free);
      const int n = std::max(1, static_cast<int>(std::ceil(bound / 0.002)));
      for (int k = 0; k <= n; ++k) {
        const Eigen::VectorXd q = qa + (qb - qa) * (static_cast<double>(k) / n);
        ASSERT_FALSE(no_mug.CheckExhaustive(q, &ctx_free).in_collision) << "waypoint " << w;
        ASSERT_EQ(only_fingers_touch_mug(q), "") << "waypoint " << w;
        ASSERT_EQ(BodyClearance(*s->checker, q, &ctx_mug).touching, "") << "waypoint " << w;
        // The tool stays on the approach line.
        const Eigen::Vector3d d = arm.TipPose(q).translation() - p_bar;
        ASSERT_LT((d - d.dot(z) * z).norm(), 1.5e-3);
      }
    }
    EXPECT_FALSE(no_mug.CheckExhaustive(c.q_grasp, &ctx_free).in_collision);
    EXPECT_EQ(only_fingers_touch_mug(c.q_grasp), "");
    // The body clearance at the grasp, recomputed: nothing touches the mug's body, and the
    // fingers and the hand are at least min_body_clearance_m from it (FCL distance per pair).
    EXPECT_EQ(BodyClearance(*s->checker, c.q_grasp, &ctx_mug).touching, "");
    const double clearance = BodyClearance(*s->checker, c.q_grasp, &ctx_mug).clearance_m;
    EXPECT_GE(clearance, o.min_body_clearance_m);
    EXPECT_NEAR(c.body_clearance_m, clearance, 1e-9);
  }
}

// The clear case: the mug straight ahead on the right (x 0.45, y -0.25) with its handle
// pointing back at the robot. The shipped hand's plate faces the floor in every grasp found
// (the tag-visibility test below), so the geometry is checked with visibility scored, not
// required.
TEST(GraspCandidates, ClearCaseFindsGraspsOnTheBarAxis) {
  GraspOptions o = Options();
  o.require_visible_tag = false;
  GraspCandidateFinder finder(Model(), o);
  const auto s = MakeScene(Mug(0.45, -0.25, -180));
  const GraspCandidatesResult r = finder.Find(s->mug, *s->checker);
  ASSERT_EQ(r.status, GraspStatus::kOk) << r.message;
  EXPECT_EQ(r.tried, 78);
  EXPECT_EQ(r.tried, static_cast<int>(r.candidates.size()) + r.rejected.ik + r.rejected.collision +
                         r.rejected.approach + r.rejected.visibility);
  EXPECT_EQ(r.rejected.visibility, 0);
  RecheckCandidates(r, s->mug, o, s.get());
  for (size_t i = 1; i < r.candidates.size(); ++i)
    EXPECT_GE(r.candidates[i - 1].score, r.candidates[i].score);
}

// The mug's body is kept clear. The old rule (the fingers may touch any of the mug's objects,
// no clearance) accepted grasps with a finger inside the body: the approaches 30 deg and more
// off the bar's normal put the near finger between the bar and the wall (18 mm for a 14 mm
// finger). Measured on the shipped hand: the near finger's clearance to the body at the
// grasp is 13.1 / 11.0 / 9.9 mm straight at the bar (tilt 0 / 15 / 30 deg), 9.3 / 7.2 / 6.0 mm
// at 15 deg off; the default rule (5 mm) keeps exactly the offsets 0 and 15 deg.
TEST(GraspCandidates, FingersKeepClearOfTheMugsBody) {
  const auto s = MakeScene(Mug(0.45, -0.25, -180));
  auto ctx = s->checker->MakeContext();
  GraspOptions old_rule = Options();
  old_rule.require_visible_tag = false;
  old_rule.touch_objects = MugObjectNames().all();
  old_rule.min_body_clearance_m = 0;
  GraspCandidateFinder old_finder(Model(), old_rule);
  const GraspCandidatesResult old_r = old_finder.Find(s->mug, *s->checker);
  ASSERT_EQ(old_r.status, GraspStatus::kOk) << old_r.message;
  int in_body = 0;
  for (const GraspCandidate& c : old_r.candidates) {
    const BodyClearanceAt b = BodyClearance(*s->checker, c.q_grasp, &ctx);
    in_body += !b.touching.empty();
    // Known answers by approach offset and tilt (either sense: the near finger), +-0.3 mm.
    const int off = static_cast<int>(std::lround(std::abs(c.approach_offset_rad) / kDeg));
    const int tilt = static_cast<int>(std::lround(c.tilt_rad / kDeg));
    const std::map<std::pair<int, int>, double> known = {
        {{0, 0}, 0.0131}, {{0, 15}, 0.0110}, {{0, 30}, 0.0099},
        {{15, 0}, 0.0093}, {{15, 15}, 0.0072}, {{15, 30}, 0.0060}};
    const auto k = known.find({off, tilt});
    if (k != known.end()) {
      EXPECT_NEAR(b.clearance_m, k->second, 3e-4) << "offset " << off << " tilt " << tilt;
    } else {
      EXPECT_GE(off, 30);
      EXPECT_LT(b.clearance_m, 0.005) << "offset " << off << " tilt " << tilt;
    }
  }
  EXPECT_GE(in_body, 1);  // the old rule let a finger into the body
  GraspOptions o = Options();
  o.require_visible_tag = false;
  GraspCandidateFinder finder(Model(), o);
  const GraspCandidatesResult r = finder.Find(s->mug, *s->checker);
  ASSERT_EQ(r.status, GraspStatus::kOk) << r.message;
  RecheckCandidates(r, s->mug, o, s.get());
  // A finger in the body breaks the touch rule (counted as collision); one outside it but
  // nearer than 5 mm, the clearance (counted as both).
  int near = 0;
  for (const GraspCandidate& c : old_r.candidates) {
    const BodyClearanceAt b = BodyClearance(*s->checker, c.q_grasp, &ctx);
    near += b.touching.empty() && b.clearance_m < 0.005;
  }
  EXPECT_GE(near, 1);
  EXPECT_GE(r.rejected.body_clearance, 1);
  EXPECT_LE(r.rejected.body_clearance, r.rejected.collision);
  EXPECT_GE(r.rejected.collision, old_r.rejected.collision + in_body);
  for (const GraspCandidate& c : r.candidates) {
    EXPECT_LT(std::abs(c.approach_offset_rad), 20 * kDeg) << c.index;
    EXPECT_GE(c.body_clearance_m, 0.005);
    EXPECT_EQ(c.body_clearance_link.rfind("rightFinger", 0), 0u) << c.body_clearance_link;
  }
  // Every candidate the old rule kept with >= 5 mm is still there; the others are not.
  size_t kept = 0;
  for (const GraspCandidate& c : old_r.candidates)
    kept += BodyClearance(*s->checker, c.q_grasp, &ctx).clearance_m >= 0.005;
  EXPECT_EQ(r.candidates.size(), kept);
  std::printf("clear case: old rule %zu candidates (%d with a finger in the body, %d nearer than "
              "5 mm), 5 mm rule %zu (rejected: %d by collision, %d of them by body clearance)\n",
              old_r.candidates.size(), in_body, near, r.candidates.size(), r.rejected.collision,
              r.rejected.body_clearance);
}

// The arm's margin to the robot's own body (GraspOptions::body_margin_m, stage 3b): every
// candidate kept has each upper-arm link at least the margin from the chest screen, the torso
// and the base's body at EVERY approach waypoint (recomputed here with the exhaustive check,
// where the finder samples every (size / 4)-th and the last: the approach's 80 mm line moves the
// upper arm by a few mm), and every candidate of the unmargined search whose sampled states all
// keep the margin is kept; the rest are counted in rejected.body_margin (or found on another IK
// branch). A margin of 0 leaves the list as it was. With a margin no approach keeps (1 m) the
// mug is not graspable, and the reason says why.
TEST(GraspCandidates, BodyMarginKeepsTheUpperArmOffTheRobotsBody) {
  const auto s = MakeScene(Mug(0.35, -0.05, -150));
  auto ctx = s->checker->MakeContext();
  const std::vector<std::string> arm_links = {"rightShoulder2_link", "rightShoulder3_link",
                                              "rightElbow_link", "rightForeArm_link"};
  const std::vector<std::string> body_links = {"chest_screen", "torso", "base_body"};
  // The least distance from an upper-arm body to the robot's fixed body at q.
  auto least_at = [&](const Eigen::VectorXd& q) {
    s->checker->CheckExhaustive(q, &ctx);
    double least = 1e9;
    const int n = s->checker->num_bodies(ctx);
    auto link_of = [&](int i) {
      const std::string a = s->checker->body_name(i, ctx);
      return a.substr(0, a.find('#'));
    };
    for (int i = 0; i < n; ++i) {
      if (std::find(arm_links.begin(), arm_links.end(), link_of(i)) == arm_links.end()) continue;
      for (int j = 0; j < n; ++j)
        if (std::find(body_links.begin(), body_links.end(), link_of(j)) != body_links.end())
          least = std::min(least, s->checker->PairDistance(i, j, &ctx));
    }
    return least;
  };
  GraspOptions o = Options();
  o.require_visible_tag = false;
  const GraspCandidatesResult none = GraspCandidateFinder(Model(), o).Find(s->mug, *s->checker);
  ASSERT_EQ(none.status, GraspStatus::kOk) << none.message;
  EXPECT_EQ(none.rejected.body_margin, 0);
  std::vector<double> least(none.candidates.size());
  for (size_t i = 0; i < none.candidates.size(); ++i) {
    EXPECT_TRUE(std::isinf(none.candidates[i].arm_body_clearance_m));
    least[i] = 1e9;
    for (const Eigen::VectorXd& q : none.candidates[i].approach) least[i] = std::min(least[i], least_at(q));
  }
  // The margin between the unmargined list's least and greatest clearances.
  std::vector<double> sorted = least;
  std::sort(sorted.begin(), sorted.end());
  ASSERT_GE(sorted.size(), 2u);
  o.body_margin_m = 0.5 * (sorted.front() + sorted.back());
  const GraspCandidatesResult r = GraspCandidateFinder(Model(), o).Find(s->mug, *s->checker);
  ASSERT_EQ(r.status, GraspStatus::kOk) << r.message;
  EXPECT_EQ(r.tried, static_cast<int>(r.candidates.size()) + r.rejected.ik + r.rejected.collision +
                         r.rejected.approach + r.rejected.body_margin + r.rejected.visibility);
  EXPECT_GE(r.rejected.body_margin, 1);
  for (const GraspCandidate& c : r.candidates) {
    EXPECT_GE(c.arm_body_clearance_m, o.body_margin_m) << c.index;
    double l = 1e9;
    for (const Eigen::VectorXd& q : c.approach) l = std::min(l, least_at(q));
    // Sampled against every waypoint: within 2 mm (the upper arm's motion between samples).
    EXPECT_GE(l, o.body_margin_m - 0.002) << c.index;
    EXPECT_GE(c.arm_body_clearance_m, l - 1e-9) << c.index;
  }
  for (size_t i = 0; i < none.candidates.size(); ++i) {
    if (least[i] < o.body_margin_m + 0.002) continue;  // the sampled states' least is above the margin
    bool kept = false;
    for (const GraspCandidate& c : r.candidates) kept = kept || c.index == none.candidates[i].index;
    EXPECT_TRUE(kept) << none.candidates[i].index << " (" << least[i] << " m)";
  }
  o.body_margin_m = 1.0;
  const GraspCandidatesResult all = GraspCandidateFinder(Model(), o).Find(s->mug, *s->checker);
  EXPECT_EQ(all.status, GraspStatus::kNotGraspable);
  EXPECT_GE(all.rejected.body_margin, static_cast<int>(none.candidates.size()));
  EXPECT_NE(all.message.find("robot's own body"), std::string::npos) << all.message;
  std::printf("body margin: unmargined %zu candidates, upper arm %.1f .. %.1f mm from the body; "
              "margin %.1f mm keeps %zu (%d rejected by it)\n",
              none.candidates.size(), 1e3 * sorted.front(), 1e3 * sorted.back(),
              1e3 * 0.5 * (sorted.front() + sorted.back()), r.candidates.size(), r.rejected.body_margin);
}

// max_candidates: the first survivors in enumeration order, the same as the full list's.
TEST(GraspCandidates, MaxCandidatesStopsAtTheFirstSurvivors) {
  GraspOptions o = Options();
  o.require_visible_tag = false;
  const auto s = MakeScene(Mug(0.45, -0.25, -180));
  GraspCandidateFinder all(Model(), o);
  const GraspCandidatesResult full = all.Find(s->mug, *s->checker);
  ASSERT_GE(full.candidates.size(), 3u);
  std::vector<int> first;
  for (const auto& c : full.candidates) first.push_back(c.index);
  std::sort(first.begin(), first.end());
  o.max_candidates = 2;
  GraspCandidateFinder two(Model(), o);
  const GraspCandidatesResult r = two.Find(s->mug, *s->checker);
  ASSERT_EQ(r.status, GraspStatus::kOk);
  ASSERT_EQ(r.candidates.size(), 2u);
  std::vector<int> got = {r.candidates[0].index, r.candidates[1].index};
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got[0], first[0]);
  EXPECT_EQ(got[1], first[1]);
  EXPECT_EQ(r.tried, got[1] + 1);  // enumeration stopped at the second survivor
  EXPECT_EQ(r.tried, 2 + r.rejected.ik + r.rejected.collision + r.rejected.approach +
                         r.rejected.visibility);
  for (const auto& c : r.candidates)
    for (const auto& f : full.candidates)
      if (f.index == c.index) {
        EXPECT_EQ(f.q_grasp, c.q_grasp);
      }
}

// The same mug with the tag required. With the first plate alone (more_tags empty) the hand
// hides its tag: the plate faces grasp_frame's +y, and the sense the arm reaches turns it to
// the floor, so every reached candidate is rejected by visibility. The second plate (-y side,
// the default more_tags) faces the head there: the case is graspable, by tag 26's plate.
TEST(GraspCandidates, TheSecondPlateShowsATagInTheClearCase) {
  const auto s = MakeScene(Mug(0.45, -0.25, -180));
  GraspOptions first_only = Options();
  first_only.more_tags.clear();
  GraspCandidateFinder one(Model(), first_only);
  const GraspCandidatesResult r1 = one.Find(s->mug, *s->checker);
  std::printf("clear case, tag required, first plate only: %s (%zu candidates; %d by visibility)\n",
              ToString(r1.status), r1.candidates.size(), r1.rejected.visibility);
  EXPECT_EQ(r1.status, GraspStatus::kNotGraspable) << r1.message;
  EXPECT_GE(r1.rejected.visibility, 1);
  EXPECT_NE(r1.message.find("by tag visibility"), std::string::npos) << r1.message;

  GraspCandidateFinder both(Model(), Options());
  const GraspCandidatesResult r = both.Find(s->mug, *s->checker);
  std::printf("clear case, tag required, both plates: %s (%zu candidates; %d by visibility)\n",
              ToString(r.status), r.candidates.size(), r.rejected.visibility);
  ASSERT_EQ(r.status, GraspStatus::kOk) << r.message;
  RecheckCandidates(r, s->mug, Options(), s.get());
  // The same enumeration: what the first plate's finder rejected by visibility is what the
  // second plate rescues (the stages before visibility do not depend on the tags).
  EXPECT_EQ(r.tried, r1.tried);
  EXPECT_EQ(r.rejected.ik, r1.rejected.ik);
  EXPECT_EQ(r.rejected.collision, r1.rejected.collision);
  EXPECT_EQ(r.rejected.approach, r1.rejected.approach);
  EXPECT_EQ(static_cast<int>(r.candidates.size()) + r.rejected.visibility, r1.rejected.visibility);
  for (const GraspCandidate& c : r.candidates) {
    EXPECT_TRUE(both.TagVisible(c));
    EXPECT_EQ(c.tag, 1) << "candidate " << c.index;  // hand_tag2: the first plate faced the floor
    // grasp_frame +y points down: the -y plate faces up, to the head.
    EXPECT_LT(c.X_BG.linear().col(1).z(), 0.0) << "candidate " << c.index;
  }
}

TEST(GraspCandidates, UnreachableMugIsNotGraspableBeforeAnyMotion) {
  GraspCandidateFinder finder(Model(), Options());
  const auto s = MakeScene(Mug(1.20, -0.17, -180));
  const GraspCandidatesResult r = finder.Find(s->mug, *s->checker);
  ASSERT_EQ(r.status, GraspStatus::kNotGraspable);
  EXPECT_TRUE(r.candidates.empty());
  EXPECT_EQ(r.tried, 78);
  EXPECT_EQ(r.rejected.ik, 78);
  EXPECT_EQ(r.rejected.ik_unreachable, 78);
  EXPECT_EQ(r.ik_solves, 78);  // one provably-unreachable solve each, no other seeds
  EXPECT_NE(r.message.find("78 candidates tried"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("out of the arm's reach"), std::string::npos) << r.message;
}

// The handle pointing away from the robot (+x): every approach from outside the mug would come
// from beyond it, towards the robot; no IK solution reaches any of them.
TEST(GraspCandidates, HandleFacingAwayIsNotGraspable) {
  GraspOptions o = Options();
  o.require_visible_tag = false;
  GraspCandidateFinder finder(Model(), o);
  const auto s = MakeScene(Mug(0.45, -0.25, 0));
  const GraspCandidatesResult r = finder.Find(s->mug, *s->checker);
  ASSERT_EQ(r.status, GraspStatus::kNotGraspable) << r.candidates.size();
  EXPECT_EQ(r.rejected.ik, 78);
  EXPECT_NE(r.message.find("no IK solution"), std::string::npos) << r.message;
}

TEST(GraspCandidates, SameSeedSameListAndTheSeedReachesTheBranches) {
  GraspOptions o = Options();
  o.require_visible_tag = false;
  const auto s = MakeScene(Mug(0.45, -0.25, -180));
  GraspCandidateFinder a(Model(), o), b(Model(), o);
  const GraspCandidatesResult ra = a.Find(s->mug, *s->checker);
  const GraspCandidatesResult rb = b.Find(s->mug, *s->checker);
  const GraspCandidatesResult ra2 = a.Find(s->mug, *s->checker);  // the same finder again
  for (const GraspCandidatesResult* r : {&rb, &ra2}) {
    ASSERT_EQ(r->candidates.size(), ra.candidates.size());
    EXPECT_EQ(r->ik_solves, ra.ik_solves);
    for (size_t i = 0; i < ra.candidates.size(); ++i) {
      EXPECT_EQ(r->candidates[i].index, ra.candidates[i].index);
      EXPECT_EQ(r->candidates[i].q_grasp, ra.candidates[i].q_grasp);
      EXPECT_EQ(r->candidates[i].q_pregrasp, ra.candidates[i].q_pregrasp);
      EXPECT_EQ(r->candidates[i].head_yaw_rad, ra.candidates[i].head_yaw_rad);
    }
  }
  // Another seed: another, equally valid list.
  o.seed = 12345;
  GraspCandidateFinder c(Model(), o);
  const GraspCandidatesResult rc = c.Find(s->mug, *s->checker);
  RecheckCandidates(rc, s->mug, o, s.get());
}

// The tag's convention in the shipped URDF: hand_tag's z points into the plate (perception's
// convention), so the outward normal is -z, the option's default.
TEST(GraspCandidates, TagOutwardNormalIsMinusZOfHandTag) {
  for (const auto& [tag, plate_link] : {std::pair{"hand_tag", "hand_tag_plate"},
                                        std::pair{"hand_tag2", "hand_tag2_plate"}}) {
  SCOPED_TRACE(tag);
  std::vector<Eigen::Isometry3d> X;
  Model().ForwardKinematicsAllLinks(Model().home_configuration(), &X);
  const Eigen::Isometry3d X_BT = X[Model().link_index(tag)];
  const auto robot = perception::RobotRenderModel::Load(Model());
  std::vector<perception::RenderInstance> instances;
  robot.AppendInstances(X, &instances);
  const int plate = perception::kRobotLabelBase + Model().link_index(plate_link);
  // A camera 0.3 m out along -z of the tag, looking back at it (its z along the tag's +z).
  const Eigen::Isometry3d X_BC = X_BT * Eigen::Translation3d(0, 0, -0.3);
  const auto img = perception::Render(instances, perception::Intrinsics(), X_BC);
  EXPECT_EQ(img.label.at<int>(240, 320), plate);
  const Eigen::Isometry3d X_BC2 =
      X_BT * Eigen::Translation3d(0, 0, 0.3) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  const auto img2 = perception::Render(instances, perception::Intrinsics(), X_BC2);
  EXPECT_NE(img2.label.at<int>(240, 320), plate);  // from +z: the hand is in front of it
  }
  EXPECT_EQ(Options().tag_normal_T, -Eigen::Vector3d::UnitZ());
}

// The view over 200 seeded arm configurations, each quantity recomputed independently: the camera
// by the head chain's FK at the returned head angles, the tag by the model's FK, the angle
// from them, the tag centred unless a head joint is at its limit, the visible fraction by a
// full-frame render; a tag whose back faces the camera is never visible; and some are. The
// view is of the tag that scores best: a finder knowing that tag alone gives the same fields.
TEST(GraspCandidates, TagViewAgreesWithIndependentChecks) {
  GraspCandidateFinder finder(Model(), Options());
  GraspOptions o1 = Options(), o2 = Options();
  o1.more_tags.clear();
  o2.tag_link = "hand_tag2";
  o2.tag_plate_link = "hand_tag2_plate";
  o2.more_tags.clear();
  GraspCandidateFinder first_only(Model(), o1), second_only(Model(), o2);
  int by_tag[2] = {0, 0};  // configurations seen whole, by the view's tag
  const ik::KinematicChain head(Model(), "base_link", "rgbd_optical_frame");
  ASSERT_EQ(head.joint_names()[0], "head_yaw_joint");
  ik::SplitMix64 rng(5);
  int in_image = 0, seen = 0, back = 0, centred = 0, not_centred_at_limit = 0;
  for (int k = 0; k < 200; ++k) {
    Eigen::VectorXd q = Arm().home();
    rng.FillWithin(Arm().lower_limits(), Arm().upper_limits(), &q);
    const GraspCandidate v = finder.ViewAt(q);
    const double h[2] = {v.head_yaw_rad, v.head_pitch_rad};
    bool at_limit = false;
    for (int i = 0; i < 2; ++i) {
      ASSERT_GE(h[i], head.lower_limits()[i]);
      ASSERT_LE(h[i], head.upper_limits()[i]);
      at_limit = at_limit || h[i] - head.lower_limits()[i] < 1e-9 ||
                 head.upper_limits()[i] - h[i] < 1e-9;
    }
    Eigen::VectorXd hv = head.home();
    hv[0] = h[0];
    hv[1] = h[1];
    EXPECT_LT((head.TipPose(hv).matrix() - v.X_BC.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    Eigen::VectorXd qm = Model().home_configuration();
    for (int i = 0; i < 7; ++i) qm[Arm().model_q_indices()[i]] = q[i];
    std::vector<Eigen::Isometry3d> X;
    Model().ForwardKinematicsAllLinks(qm, &X);
    // The view is of the tag that scores best (the rule of GraspOptions::more_tags): the same
    // fields as a finder that knows that tag alone, and that tag's view beats the other's.
    ASSERT_TRUE(v.tag == 0 || v.tag == 1);
    const GraspCandidate v1 = first_only.ViewAt(q), v2 = second_only.ViewAt(q);
    const GraspCandidate& mine = v.tag == 0 ? v1 : v2;
    const GraspCandidate& other = v.tag == 0 ? v2 : v1;
    EXPECT_EQ(v.view_angle_rad, mine.view_angle_rad);
    EXPECT_EQ(v.visible_fraction, mine.visible_fraction);
    EXPECT_EQ(v.head_yaw_rad, mine.head_yaw_rad);
    EXPECT_EQ(v.score, mine.score);
    EXPECT_TRUE(finder.TagVisible(v) || !finder.TagVisible(other)) << k;
    if (finder.TagVisible(v) == finder.TagVisible(other)) {
      EXPECT_GE(v.score, other.score) << k;
      if (v.tag == 1) {
        EXPECT_GT(v.score, other.score) << k;  // ties go to the first tag
      }
    }
    by_tag[v.tag] += finder.TagVisible(v);
    const Eigen::Isometry3d& X_BT = X[Model().link_index(v.tag == 0 ? "hand_tag" : "hand_tag2")];
    EXPECT_LT((X_BT.matrix() - v.X_BTag.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::Vector3d to_camera = (v.X_BC.translation() - X_BT.translation()).normalized();
    const double angle = std::acos(std::clamp(-X_BT.linear().col(2).dot(to_camera), -1.0, 1.0));
    EXPECT_NEAR(v.view_angle_rad, angle, 1e-9);
    if (v.head_centred) {
      ++centred;
      EXPECT_NEAR(v.tag_center_px.x(), 319.5, 0.01);
      EXPECT_NEAR(v.tag_center_px.y(), 239.5, 0.01);
      // head_centred's own claim (grasp_candidates.h): each angle off the axis within 1e-6
      // rad, the angle to the axis within 1.5e-6 rad (0.01 px above is ~1.7e-5 rad).
      const Eigen::Vector3d p_C = v.X_BC.inverse() * v.X_BTag.translation();
      EXPECT_LT(std::abs(std::atan2(p_C.x(), p_C.z())), 1e-6) << k;
      EXPECT_LT(std::abs(std::atan2(p_C.y(), p_C.z())), 1e-6) << k;
      EXPECT_LT(std::atan2(std::hypot(p_C.x(), p_C.y()), p_C.z()), 1.5e-6) << k;
    } else {
      not_centred_at_limit += at_limit;
    }
    if (angle > 0.5 * M_PI) {
      EXPECT_FALSE(finder.TagVisible(v));
    }
    // With two plates facing opposite ways one of them nearly always faces the camera: the
    // back-facing case is counted on the first tag alone.
    if (v1.view_angle_rad > 0.5 * M_PI) {
      ++back;
      EXPECT_FALSE(first_only.TagVisible(v1));
    }
    if (!v.tag_in_image) {
      EXPECT_EQ(v.visible_fraction, 0.0);
      EXPECT_FALSE(finder.TagVisible(v));
      continue;
    }
    ++in_image;
    if (angle < 0.5 * M_PI) {
      EXPECT_NEAR(v.visible_fraction, FullFrameVisibleFraction(v, q), 0.02) << k;
    }
    EXPECT_NEAR(v.score, std::cos(v.view_angle_rad) * v.visible_fraction, 1e-12);
    EXPECT_EQ(finder.TagVisible(v), v.view_angle_rad <= 60 * kDeg && v.visible_fraction >= 0.99);
    seen += finder.TagVisible(v);
  }
  std::printf("200 random arm configurations: head centred on the tag %d (of the others %d at a "
              "head limit), tag in image %d, seen whole %d, back to the camera %d\n",
              centred, not_centred_at_limit, in_image, seen, back);
  std::printf("  seen whole by tag: hand_tag %d, hand_tag2 %d\n", by_tag[0], by_tag[1]);
  EXPECT_GE(centred, 20);
  EXPECT_GE(seen, 1);
  EXPECT_GE(back, 1);
}

TEST(GraspCandidates, BadInputIsNamed) {
  GraspCandidateFinder finder(Model(), Options());
  const auto s = MakeScene(Mug(0.45, -0.25, -180));
  PerceivedMug m = s->mug;
  m.radius_m = std::nan("");
  GraspCandidatesResult r = finder.Find(m, *s->checker);
  EXPECT_EQ(r.status, GraspStatus::kInvalidInput);
  EXPECT_NE(r.message.find("radius_m"), std::string::npos) << r.message;
  m = s->mug;
  m.handle_reach_m = 0.01;  // not beyond the bar
  r = finder.Find(m, *s->checker);
  EXPECT_NE(r.message.find("handle_reach_m"), std::string::npos) << r.message;
  // A checker over the left arm.
  collision::CheckerOptions left;
  left.tip_link = "grabPositionHandL";
  const collision::CollisionChecker left_checker(
      Model(), Geometry(), collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &Model()),
      &s->world, left);
  r = finder.Find(s->mug, left_checker);
  EXPECT_EQ(r.status, GraspStatus::kInvalidInput);
  EXPECT_NE(r.message.find("checker"), std::string::npos) << r.message;
  GraspOptions o = Options();
  o.pregrasp_distance_m = -0.08;
  try {
    GraspCandidateFinder bad(Model(), o);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pregrasp_distance_m"), std::string::npos) << e.what();
  }
  o = Options();
  o.grasp_link = "no_such_link";
  EXPECT_THROW(GraspCandidateFinder(Model(), o), ik::ModelError);
  o = Options();
  o.clearance_links = {"no_such_link"};
  EXPECT_THROW(GraspCandidateFinder(Model(), o), ik::ModelError);
  o = Options();
  o.min_body_clearance_m = -0.001;
  try {
    GraspCandidateFinder bad(Model(), o);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("min_body_clearance_m"), std::string::npos) << e.what();
  }
  o = Options();
  o.clear_objects = {"no_such_object"};
  GraspCandidateFinder no_object(Model(), o);
  r = no_object.Find(s->mug, *s->checker);
  EXPECT_EQ(r.status, GraspStatus::kInvalidInput);
  EXPECT_NE(r.message.find("clear_objects"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("no_such_object"), std::string::npos) << r.message;
  EXPECT_THROW(AddMugToWorld(m, &s->world), std::invalid_argument);
}

// A grid of mug places and handle directions: the counts add up, the candidates re-checked,
// and the time per call printed (not asserted: speed goals belong to benchmarks).
TEST(GraspCandidates, GridInvariantsAndTimePerCall) {
  GraspOptions o = Options();
  GraspOptions no_tag = o;
  no_tag.require_visible_tag = false;
  GraspCandidateFinder finder(Model(), o), geometric(Model(), no_tag);
  std::vector<double> times_s, cpu_s;
  int graspable = 0, geometric_graspable = 0, scenes = 0;
  for (double x : {0.35, 0.45, 0.55})
    for (double y : {-0.25})
      for (double hd : {-180.0, -90.0}) {
        const auto s = MakeScene(Mug(x, y, hd));
        ++scenes;
        const std::clock_t c0 = std::clock();
        const GraspCandidatesResult r = finder.Find(s->mug, *s->checker);
        cpu_s.push_back(static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
        times_s.push_back(r.time_s);
        const GraspCandidatesResult g = geometric.Find(s->mug, *s->checker);
        for (const GraspCandidatesResult* res : {&r, &g}) {
          EXPECT_EQ(res->tried, static_cast<int>(res->candidates.size()) + res->rejected.ik +
                                    res->rejected.collision + res->rejected.approach +
                                    res->rejected.visibility);
          EXPECT_EQ(res->status == GraspStatus::kOk, !res->candidates.empty());
        }
        // Requiring the tag only removes candidates.
        EXPECT_LE(r.candidates.size(), g.candidates.size());
        EXPECT_EQ(r.rejected.ik, g.rejected.ik);
        graspable += r.status == GraspStatus::kOk;
        geometric_graspable += g.status == GraspStatus::kOk;
        RecheckCandidates(r, s->mug, o, s.get());
        GraspCandidatesResult best = g;  // the three best of the geometric list (time)
        if (best.candidates.size() > 3) best.candidates.resize(3);
        RecheckCandidates(best, s->mug, no_tag, s.get());
      }
  std::sort(times_s.begin(), times_s.end());
  std::sort(cpu_s.begin(), cpu_s.end());
  std::printf("grid of %d scenes: %d graspable with the tag required, %d without; Find median "
              "%.1f ms wall (max %.1f), %.1f ms process CPU (max %.1f)\n",
              scenes, graspable, geometric_graspable, 1e3 * times_s[times_s.size() / 2],
              1e3 * times_s.back(), 1e3 * cpu_s[cpu_s.size() / 2], 1e3 * cpu_s.back());
}


// BottomRimLeastRise (the lift's RimRise, "raises every point of the mug's bottom rim"): the
// closed form against the rim sampled at 36 000 points, for seeded twists, mugs and points.
TEST(BottomRimLeastRise, IsTheLeastOverTheWholeRim) {
  ik::SplitMix64 rng(11);
  constexpr int kPoints = 36000;
  for (int trial = 0; trial < 200; ++trial) {
    PerceivedMug m;
    m.radius_m = rng.Uniform(0.02, 0.08);
    m.height_m = rng.Uniform(0.05, 0.15);
    m.center_B = Eigen::Vector3d(rng.Uniform(0.2, 0.7), rng.Uniform(-0.5, 0.1), rng.Uniform(0.6, 1.0));
    const Eigen::Vector3d v(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    const Eigen::Vector3d w(rng.Uniform(-3, 3), rng.Uniform(-3, 3), rng.Uniform(-3, 3));
    const Eigen::Vector3d about = m.center_B + Eigen::Vector3d(rng.Uniform(-0.2, 0.2),
                                                               rng.Uniform(-0.2, 0.2), rng.Uniform(-0.1, 0.1));
    const double least = BottomRimLeastRise(m, v, w, about);
    double sampled = std::numeric_limits<double>::infinity();
    for (int k = 0; k < kPoints; ++k) {
      const double a = 2 * M_PI * k / kPoints;
      const Eigen::Vector3d p = m.center_B + Eigen::Vector3d(m.radius_m * std::cos(a),
                                                             m.radius_m * std::sin(a), -0.5 * m.height_m);
      const double rise = (v + w.cross(p - about)).z();
      ASSERT_GE(rise, least - 1e-12) << "trial " << trial << " point " << k;
      sampled = std::min(sampled, rise);
    }
    // The samples' least is above the true least by at most r |w_xy| (1 - cos(pi / kPoints)).
    EXPECT_LE(sampled - least, m.radius_m * w.head<2>().norm() * (1 - std::cos(M_PI / kPoints)) + 1e-12)
        << "trial " << trial;
  }
  // A known answer: a pure turn about the rim's own diameter (w along x through the centre):
  // one side rises at r |w|, the other goes down at r |w|.
  PerceivedMug m;
  const Eigen::Vector3d c = m.center_B - Eigen::Vector3d(0, 0, 0.5 * m.height_m);
  EXPECT_NEAR(BottomRimLeastRise(m, Eigen::Vector3d::Zero(), Eigen::Vector3d(2, 0, 0), c),
              -2 * m.radius_m, 1e-15);
  // A translation up at 1 m/s with a turn about z: every point rises at 1 m/s.
  EXPECT_NEAR(BottomRimLeastRise(m, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 5), c), 1.0, 1e-15);
}

// On the arm (the way the lift uses it): a mug held rigidly in the grasp frame at seeded
// configurations; a joint turned a little (1e-6 rad) each way. Where BottomRimLeastRise of the
// Jacobian's column says the rim rises, every one of 720 rim points rises by finite
// differences; where it says some point goes down, one does; and the least finite-difference
// rise matches it to 1e-5 m/rad.
TEST(BottomRimLeastRise, MatchesFiniteDifferencesOnTheArm) {
  const ik::KinematicChain chain(Model(), "base_link", Options().grasp_link);
  ik::SplitMix64 rng(12);
  ik::ChainWorkspace ws = chain.MakeWorkspace(), ws2 = chain.MakeWorkspace();
  ik::Matrix6Xd J(6, chain.num_joints());
  Eigen::VectorXd q(chain.num_joints());
  constexpr double kStep = 1e-6;
  int rising = 0, lowering = 0;
  for (int trial = 0; trial < 100; ++trial) {
    rng.FillWithin(chain.lower_limits(), chain.upper_limits(), &q);
    chain.ForwardKinematics(q, &ws);
    chain.Jacobian(ws, &J);
    const Eigen::Isometry3d X_BG = ws.X_RT;
    PerceivedMug m;  // the mug's centre 6 cm beyond the grasp frame, axis vertical
    m.center_B = X_BG * Eigen::Vector3d(0.06, 0, 0);
    for (int j = 0; j < chain.num_joints(); ++j) {
      for (const double sign : {-1.0, 1.0}) {
        const double least = BottomRimLeastRise(m, sign * J.col(j).head<3>(),
                                                sign * J.col(j).tail<3>(), X_BG.translation());
        Eigen::VectorXd q2 = q;
        q2[j] += sign * kStep;
        chain.ForwardKinematics(q2, &ws2);
        const Eigen::Isometry3d moved = ws2.X_RT * X_BG.inverse();  // B to B, the mug held
        double fd_least = std::numeric_limits<double>::infinity();
        for (int k = 0; k < 720; ++k) {
          const double a = 2 * M_PI * k / 720;
          const Eigen::Vector3d p = m.center_B + Eigen::Vector3d(m.radius_m * std::cos(a),
                                                                 m.radius_m * std::sin(a), -0.5 * m.height_m);
          fd_least = std::min(fd_least, ((moved * p).z() - p.z()) / kStep);
        }
        EXPECT_NEAR(fd_least, least, 1e-5) << "trial " << trial << " joint " << j << " sign " << sign;
        if (least > 1e-4) {
          EXPECT_GT(fd_least, 0) << "trial " << trial << " joint " << j;
          ++rising;
        } else if (least < -1e-4) {
          EXPECT_LT(fd_least, 0) << "trial " << trial << " joint " << j;
          ++lowering;
        }
      }
    }
  }
  EXPECT_GT(rising, 100);
  EXPECT_GT(lowering, 100);
  std::printf("BottomRimLeastRise on the arm: %d turns raise every rim point, %d lower one\n",
              rising, lowering);
}

}  // namespace
}  // namespace shelly::executor
