#include "shelly/executor/grasp_task.h"

#include <Eigen/LU>
#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "planning_plot.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/executor/collision_audit.h"
#include "shelly/executor/compute_clock.h"
#include "shelly/executor/execute.h"
#include "shelly/executor/grasp_candidates.h"
#include "shelly/executor/self_calibration.h"
#include "shelly/executor/sim_world.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/executor/visual_servo.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/mug.h"
#include "shelly/perception/occupancy_map.h"
#include "shelly/perception/self_filter.h"
#include "shelly/perception/table_outline.h"
#include "shelly/perception/tabletop.h"
#include "shelly/planning/cartesian.h"
#include "shelly/planning/planner.h"
#include "shelly/planning/time_parameterization.h"

namespace shelly::executor {

const char* ToString(StepStatus status) {
  switch (status) {
    case StepStatus::kOk: return "ok";
    case StepStatus::kPerceptionFailed: return "perception_failed";
    case StepStatus::kNotGraspable: return "not_graspable";
    case StepStatus::kPlanFailed: return "plan_failed";
    case StepStatus::kExecutionFailed: return "execution_failed";
    case StepStatus::kServoFailed: return "servo_failed";
    case StepStatus::kApproachFailed: return "approach_failed";
    case StepStatus::kGraspMissed: return "grasp_missed";
    case StepStatus::kNotRun: return "not_run";
    case StepStatus::kInvalidInput: return "invalid_input";
  }
  return "?";
}

namespace {

constexpr char kGraspLink[] = "grasp_frame";
constexpr char kCameraLink[] = "rgbd_optical_frame";
constexpr char kTagLink[] = "hand_tag";
// The hand's tags: id and the model's tag frame (ServoOptions' defaults: tag_id, more_tags).
struct HandTag {
  int id;
  const char* link;
};
constexpr HandTag kHandTags[] = {{25, "hand_tag"}, {26, "hand_tag2"}};
// The servo view's fallback (ServoViewFallback): the margin kept between the believed mug's
// extremes and the image's edges (px) for a head pose to re-measure the handle from.
constexpr double kServoViewMugMarginPx = 20.0;
// ... and the model's rule for its head pose (FallbackViewHead): the square about the tag judged
// unhidden, the black square (70 mm) with 5 mm of the plate's 7.5 mm white margin each side (the
// detector finds the square by its edge against that margin: bench seed 1 task 35's tag, its
// margin cut by the world's shoulder, was not detected; the same frame with the shoulder
// painted white was); no robot surface in front of the tag within kServoViewOccluderPx of that
// square (searched over a kServoViewRingPx ring); the grid of head poses tried.
constexpr double kServoViewSquareM = 0.080;
constexpr double kServoViewRingPx = 60.0;
constexpr double kServoViewOccluderPx = 30.0;
constexpr double kServoViewGridRad = 0.1;
constexpr double kFingerCloseLimitRad = 0.30;  // the fingers' travel searched for contact
constexpr double kFingerSpeedRadS = 0.5;
constexpr double kFingerStallCheckS = 0.005;  // 2.5 mrad of finger travel at 0.5 rad/s
// ArmErrorBoundM's multiple of the noise model's RMS error (the perturbation draws each
// offset from a Gaussian truncated at kPerturbationTruncationSigmas = 2, whose RMS is 0.88
// sigma; the model takes sigma). An assumption: arm_error_bound_test measures the true error
// against the whole bound (never above it, at most 0.82 of it over 3000 seeded cases) and
// against this part alone (up to 1.07 of it: the play's quarter bands cover the rest).
constexpr double kArmErrorSigmas = 2.0;
// The least distance a candidate's approach may leave between the arm's links above the wrist
// and the robot's own fixed body (GraspOptions::body_margin_m, every search's: FinderOptions).
// An assumption: the upper arm's error at the default miscalibration (3 mm / 0.01 rad on each
// of the shoulder's transforms).
constexpr double kBodyMarginM = 0.005;

// Adds to `world` a box `name` over the base frame's x-y rectangle lo..hi (m) from height
// z_low to z_top (m): the transit's table guards (TransitChecker, BoundGuardChecker).
void AddSlab(collision::World* world, const std::string& name, const Eigen::Vector2d& lo,
             const Eigen::Vector2d& hi, double z_low, double z_top) {
  world->AddBox(name, Eigen::Vector3d(hi.x() - lo.x(), hi.y() - lo.y(), z_top - z_low),
                Eigen::Isometry3d(Eigen::Translation3d(0.5 * (lo.x() + hi.x()),
                                                       0.5 * (lo.y() + hi.y()),
                                                       0.5 * (z_top + z_low))));
}

std::string Fmt(double x) {
  std::ostringstream os;
  os << std::setprecision(4) << x;
  return os.str();
}

// The q-quantile (q in [0, 1]) of a non-empty set: the element at index q (n - 1) in order.
double Percentile(std::vector<double> v, double q) {
  const size_t i = static_cast<size_t>(q * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(i), v.end());
  return v[i];
}

double AngleOf(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(R).angle();
}

perception::Intrinsics ToIntrinsics(const std::optional<TaskIntrinsics>& k,
                                    const perception::Intrinsics& fallback) {
  perception::Intrinsics in = fallback;
  if (k) {
    in.fx = k->fx;
    in.fy = k->fy;
    in.cx = k->cx;
    in.cy = k->cy;
  }
  return in;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ik::ModelError("cannot read URDF '" + path + "'");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string FolderOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : path.substr(0, slash);
}

// The arm back-end as the controller uses it, recording every simulated step (encoders and
// the world's truth), carrying a held mug with the world hand, and auditing every executed
// world state densely against the true scene.
class RecordingArm : public ArmBackend {
 public:
  RecordingArm(SimWorld* world, const ik::RobotModel& model, RunRecord* record,
               collision::CollisionChecker* audit, ComputeClock* clock)
      : world_(world), record_(record), audit_(audit), clock_(clock) {
    if (audit_) ctx_.emplace(audit_->MakeContext());
    for (const auto& m : world_->arm().motors()) record_->joint_names.push_back(m.name);
    for (const auto& m : world_->head_motors()) record_->joint_names.push_back(m.name);
    for (const auto& n : record_->joint_names) {
      world_q_index_.push_back(JointQIndex(world_->world_model(), n));
      (void)model;
    }
    if (audit_)
      for (const auto& j : audit_->chain().joint_names())
        audit_q_index_.push_back(JointQIndex(world_->world_model(), j));
    Record();
  }
  static int JointQIndex(const ik::RobotModel& m, const std::string& joint) {
    for (int i = 0; i < m.num_positions(); ++i)
      if (m.movable_joint(i).name == joint) return i;
    throw ik::ModelError("joint '" + joint + "' is not a movable joint of " + m.source());
  }

  const std::vector<MotorParams>& motors() const override { return world_->arm().motors(); }
  void SetPositions(const Eigen::VectorXd& t, const Eigen::VectorXd& s) override {
    world_->arm().SetPositions(t, s);
  }
  void States(std::vector<MotorState>* states) const override { world_->arm().States(states); }
  void Advance(double dt_s) override {
    const ComputeClock::SimScope sim(clock_);  // motion, the carried mug, the world audit
    world_->arm().Advance(dt_s);
    ObserveBacklash();
    if (!held_mug_.empty()) {
      const Eigen::Isometry3d X_WG = world_->TrueLinkPose(kGraspLink);
      world_->SetObjectPose(held_mug_, X_WG * X_GM_);
      TrackCarry(X_WG);
    }
    Audit();
    Record();
  }
  /// Where the simulator's time is summed (ComputeClock::SimScope around every Advance).
  ComputeClock* clock() const { return clock_; }
  double time_s() const override { return world_->arm().time_s(); }

  /// The world carries `mug` with its grasp frame from now on (empty: none). The audit then
  /// also checks the carried mug (body and handle, attached to the world robot's grasp frame in
  /// a copy of the true scene) against the scene and the robot: only the fingers may touch its
  /// handle, nothing may touch its body (e.g. the table while it is dragged or tilted).
  void Hold(const std::string& mug) {
    const ComputeClock::SimScope sim(clock_);  // the world's carry and its audit checker
    held_mug_ = mug;
    carry_.reset();
    carry_ctx_.reset();
    carry_world_.reset();
    if (mug.empty()) return;
    const Eigen::Isometry3d X_WG = world_->TrueLinkPose(kGraspLink);
    X_GM_ = X_WG.inverse() * world_->TrueObjectPose(mug);
    if (!audit_) return;
    carry_world_ = std::make_unique<collision::World>(world_->TrueCollisionWorld());
    const Eigen::Isometry3d X_WH = carry_world_->object(mug + "_handle").X_PO;
    carry_world_->Attach(mug, kGraspLink, X_GM_, {});
    carry_world_->Attach(mug + "_handle", kGraspLink, X_WG.inverse() * X_WH,
                         {"rightFinger1_link", "rightFinger2_link"});
    collision::CheckerOptions o;
    o.tip_link = kGraspLink;
    carry_ = std::make_unique<collision::CollisionChecker>(audit_->model(), audit_geometry_,
                                                           audit_->acm(), carry_world_.get(), o);
    carry_ctx_.emplace(carry_->MakeContext());
  }
  /// The controller's backlash observer: the dead-band model (simulated_shelly.h) run on the
  /// encoders with the declared widths (rad per motor joint; absent: none), starting with every
  /// output at its motor (as the gears are assumed at power-on). OutputEstimate(i): where motor
  /// i's output is believed to be now.
  void SetBacklashModel(const std::map<std::string, double>& band_rad) {
    const auto& m = world_->arm().motors();
    band_ = Eigen::VectorXd::Zero(m.size());
    for (size_t i = 0; i < m.size(); ++i) {
      const auto it = band_rad.find(m[i].name);
      if (it != band_rad.end()) band_[i] = it->second;
    }
    out_est_ = EncoderPositions();
    last_m_ = out_est_;
    run_dir_ = Eigen::VectorXd::Zero(m.size());
    run_rad_ = Eigen::VectorXd::Zero(m.size());
  }
  double OutputEstimate(int i) const { return out_est_[i]; }
  /// Motor i's direction (+1, -1; 0: not moved) and how far it has turned that way since it
  /// last reversed, rad (the encoders, at every simulated step).
  double RunDirection(int i) const { return run_dir_[i]; }
  double RunLength(int i) const { return run_rad_[i]; }
  double Band(int i) const { return band_[i]; }
  /// Truth, for the lift's report: from now on, the carried mug body's lowest point (its bottom
  /// rim) relative to its height at this call (min over the states stepped), and how far the
  /// true grasp frame moves horizontally while it is less than 1 cm above its height now.
  void StartCarryTrack() {
    if (held_mug_.empty()) return;
    carry_z0_ = MugLowestZ();
    g0_W_ = world_->TrueLinkPose(kGraspLink).translation();
    lowest_rel_m_ = 0;
    side_m_ = 0;
  }
  double carry_lowest_rel_m() const { return lowest_rel_m_; }
  double carry_side_m() const { return side_m_; }
  /// The world robot's geometry, for the carried mug's audit (Hold).
  void SetAuditGeometry(std::shared_ptr<const collision::RobotGeometry> g) { audit_geometry_ = g; }
  /// Contacts of finger links with this mug's handle are not collisions (the grasp).
  void AllowHandle(const std::string& mug) { allowed_object_ = mug.empty() ? "" : mug + "_handle"; }
  void AddEvent(const std::string& kind, const std::string& detail) {
    record_->events.push_back({time_s(), kind, detail});
  }
  int collisions() const { return collisions_; }
  int states_checked() const { return checked_; }
  const std::string& first_collision() const { return first_collision_; }

 protected:
  Eigen::VectorXd EncoderPositions() const override {
    std::vector<MotorState> s;
    world_->arm().States(&s);
    Eigen::VectorXd q(s.size());
    for (size_t i = 0; i < s.size(); ++i) q[i] = s[i].position_rad;
    return q;
  }

 private:
  void ObserveBacklash() {
    if (out_est_.size() == 0) return;
    const Eigen::VectorXd m = EncoderPositions();
    for (int i = 0; i < m.size(); ++i) {
      const double dm = m[i] - last_m_[i];
      if (dm != 0) {
        const double d = dm > 0 ? 1.0 : -1.0;
        if (d == run_dir_[i]) {
          run_rad_[i] += std::abs(dm);
        } else {
          run_dir_[i] = d;
          run_rad_[i] = std::abs(dm);
        }
      }
      last_m_[i] = m[i];
      const double h = 0.5 * band_[i];
      if (m[i] - out_est_[i] > h) out_est_[i] = m[i] - h;
      if (m[i] - out_est_[i] < -h) out_est_[i] = m[i] + h;
    }
  }
  double MugLowestZ() const {
    for (const auto& m : world_->scene().mugs) {
      if (m.name != held_mug_) continue;
      const Eigen::Isometry3d X_WO = world_->TrueObjectPose(held_mug_);
      const double az = std::min(1.0, std::abs(X_WO.linear()(2, 2)));
      return X_WO.translation().z() - 0.5 * m.height_m * az -
             m.radius_m * std::sqrt(std::max(0.0, 1.0 - az * az));
    }
    return 0;
  }
  void TrackCarry(const Eigen::Isometry3d& X_WG) {
    lowest_rel_m_ = std::min(lowest_rel_m_, MugLowestZ() - carry_z0_);
    const Eigen::Vector3d d = X_WG.translation() - g0_W_;
    if (d.z() < 0.01) side_m_ = std::max(side_m_, d.head<2>().norm());
  }
  void Record() {
    std::vector<MotorState> arm, head;
    world_->arm().States(&arm);
    world_->HeadStates(&head);
    Eigen::VectorXd qm(arm.size() + head.size()), qw(qm.size());
    for (size_t i = 0; i < arm.size(); ++i) qm[i] = arm[i].position_rad;
    for (size_t i = 0; i < head.size(); ++i) qm[arm.size() + i] = head[i].position_rad;
    const Eigen::VectorXd& q_true = world_->shelly().TrueConfiguration();
    for (int i = 0; i < qw.size(); ++i) qw[i] = q_true[world_q_index_[i]];
    record_->t_s.push_back(time_s());
    record_->q_model.push_back(qm);
    record_->q_world.push_back(qw);
  }
  bool Allowed(const collision::Contact& c) const {
    if (allowed_object_.empty()) return false;
    const std::string& a = audit_->body_name(c.body_a, *ctx_);
    const std::string& b = audit_->body_name(c.body_b, *ctx_);
    auto finger = [](const std::string& n) { return n.find("Finger") != std::string::npos; };
    return (a == allowed_object_ && finger(b)) || (b == allowed_object_ && finger(a));
  }
  void Audit() {
    if (!audit_) return;
    const Eigen::VectorXd& q_true = world_->shelly().TrueConfiguration();
    Eigen::VectorXd q(audit_q_index_.size());
    for (size_t i = 0; i < audit_q_index_.size(); ++i) q[i] = q_true[audit_q_index_[i]];
    audit_->SetStationaryConfiguration(q_true);
    if (prev_q_.size() == 0) prev_q_ = q;
    const double bound = audit_->DisplacementBound(prev_q_, q, &*ctx_);
    const int n = std::max(1, static_cast<int>(std::ceil(bound / 0.002)));
    std::vector<collision::Contact> contacts;
    for (int k = 1; k <= n; ++k) {
      const Eigen::VectorXd qk = prev_q_ + (q - prev_q_) * (static_cast<double>(k) / n);
      contacts.clear();
      ++checked_;
      if (carry_ && CarriedMugTouches(qk, q_true)) break;  // counted there
      const auto r = audit_->Check(qk, &*ctx_, collision::CheckScope::kAll, &contacts);
      if (!r.in_collision) continue;
      bool bad = contacts.empty();
      for (const auto& c : contacts) bad = bad || !Allowed(c);
      if (bad) {
        ++collisions_;
        if (first_collision_.empty()) {
          const auto& c = contacts.empty() ? r.first : contacts.front();
          for (const auto& cc : contacts)
            if (!Allowed(cc)) {
              first_collision_ = audit_->body_name(cc.body_a, *ctx_) + " / " +
                                 audit_->body_name(cc.body_b, *ctx_);
              break;
            }
          if (first_collision_.empty())
            first_collision_ = audit_->body_name(c.body_a, *ctx_) + " / " +
                               audit_->body_name(c.body_b, *ctx_);
          std::ostringstream os;
          os << " at t " << std::fixed << std::setprecision(3) << time_s() << " s";
          first_collision_ += os.str();
        }
        break;
      }
    }
    prev_q_ = q;
  }

  // The carried mug at chain state qk touches something it may not (Hold)? Counts it.
  bool CarriedMugTouches(const Eigen::VectorXd& qk, const Eigen::VectorXd& q_true) {
    carry_->SetStationaryConfiguration(q_true);
    std::vector<collision::Contact> contacts;
    const auto r = carry_->Check(qk, &*carry_ctx_, collision::CheckScope::kAll, &contacts);
    if (!r.in_collision) return false;
    if (contacts.empty()) contacts.push_back(r.first);
    for (const auto& c : contacts) {
      const std::string& a = carry_->body_name(c.body_a, *carry_ctx_);
      const std::string& b = carry_->body_name(c.body_b, *carry_ctx_);
      if (a != held_mug_ && b != held_mug_ && a != held_mug_ + "_handle" &&
          b != held_mug_ + "_handle")
        continue;  // the robot's own contacts: the main audit's
      // The mug standing on the table when it is grasped touches it at depth 0: a contact
      // deeper than kRestingDepthM is the mug pushed into what it touches.
      if (c.has_contact && c.depth_m <= kRestingDepthM) continue;
      ++collisions_;
      if (first_collision_.empty()) {
        std::ostringstream os;
        os << a << " / " << b << " (carried) at t " << std::fixed << std::setprecision(3)
           << time_s() << " s";
        first_collision_ = os.str();
      }
      return true;
    }
    return false;
  }

  SimWorld* world_;
  RunRecord* record_;
  collision::CollisionChecker* audit_;
  ComputeClock* clock_;
  std::shared_ptr<const collision::RobotGeometry> audit_geometry_;
  std::unique_ptr<collision::World> carry_world_;
  std::unique_ptr<collision::CollisionChecker> carry_;
  std::optional<collision::CollisionChecker::Context> carry_ctx_;
  std::optional<collision::CollisionChecker::Context> ctx_;
  std::vector<int> world_q_index_, audit_q_index_;
  Eigen::VectorXd prev_q_;
  std::string held_mug_, allowed_object_;
  Eigen::Isometry3d X_GM_ = Eigen::Isometry3d::Identity();
  int collisions_ = 0, checked_ = 0;
  std::string first_collision_;
  double carry_z0_ = 0, lowest_rel_m_ = 0, side_m_ = 0;
  Eigen::Vector3d g0_W_ = Eigen::Vector3d::Zero();
  Eigen::VectorXd band_, out_est_, last_m_, run_dir_, run_rad_;
};

// What the controller's visual servo (visual_servo.h) may use: the recording arm, the world's
// head motors and camera.
class RecordingIo : public RobotIo {
 public:
  RecordingIo(SimWorld* world, RecordingArm* arm) : world_(world), arm_(arm) {}
  ArmBackend& arm() override { return *arm_; }
  const std::vector<MotorParams>& head_motors() const override { return world_->head_motors(); }
  void SetHeadPositions(const Eigen::VectorXd& t, const Eigen::VectorXd& s) override {
    world_->SetHeadPositions(t, s);
  }
  void HeadStates(std::vector<MotorState>* states) const override { world_->HeadStates(states); }
  // The servo's captures: the simulator's rendering.
  perception::RgbdFrame Capture() override {
    const ComputeClock::SimScope sim(arm_->clock());
    return world_->Capture();
  }
  perception::RgbdFrame Capture(const cv::Rect& roi_px) override {
    const ComputeClock::SimScope sim(arm_->clock());
    return world_->Capture(roi_px);
  }

 private:
  SimWorld* world_;
  RecordingArm* arm_;
};

SimScene MakeScene(const TaskSpec& spec) {
  SimScene scene;
  if (spec.table) {
    const auto& t = *spec.table;
    scene.boxes = TableBoxes("table", {t.cx_m, t.cy_m}, {t.sx_m, t.sy_m}, t.top_z_m);
  }
  for (const auto& o : spec.objects) {
    const Eigen::Isometry3d X_WO = Eigen::Translation3d(o.p_W) *
                                   Eigen::AngleAxisd(o.yaw_rad, Eigen::Vector3d::UnitZ());
    if (o.kind == TaskObjectKind::kMug) {
      scene.mugs.push_back(MugOn(o.name, o.p_W.head<2>(), o.p_W.z(), o.yaw_rad));
    } else if (o.kind == TaskObjectKind::kBox) {
      SimBox b;
      b.name = o.name;
      b.size_m = o.size;
      b.X_WO = X_WO * Eigen::Translation3d(0, 0, 0.5 * o.size.z());
      b.color_bgr = cv::Vec3b(60, 160, 60);
      scene.boxes.push_back(b);
    } else {  // shelf: a board on two side panels
      const double th = 0.02;
      SimBox board{o.name + "_board", Eigen::Vector3d(o.size.x(), o.size.y(), th),
                   X_WO * Eigen::Translation3d(0, 0, o.size.z() - 0.5 * th), {120, 120, 120}};
      scene.boxes.push_back(board);
      for (int s : {-1, 1}) {
        SimBox side{o.name + (s < 0 ? "_left" : "_right"),
                    Eigen::Vector3d(th, o.size.y(), o.size.z() - th),
                    X_WO * Eigen::Translation3d(s * 0.5 * (o.size.x() - th), 0,
                                                0.5 * (o.size.z() - th)),
                    {120, 120, 120}};
        scene.boxes.push_back(side);
      }
    }
  }
  return scene;
}

// See grasp_task.h. The stall is simulated from the truth (a finger's meshes touching a world
// object or the other finger); the verdict on air is the controller's, from the encoders.
}  // namespace

// Every motor's command to stay where it stands (target_rad: its position now, from the states
// read into *states) at its velocity limit (speed_rad_s): the base from which a move of a few
// motors is set.
void HoldEveryMotor(const ArmBackend& arm, std::vector<MotorState>* states, Eigen::VectorXd* target_rad,
                    Eigen::VectorXd* speed_rad_s) {
  std::vector<MotorState>& s = *states;
  arm.States(&s);
  const int n = arm.num_motors();
  target_rad->resize(n);
  speed_rad_s->resize(n);
  for (int i = 0; i < n; ++i) {
    (*target_rad)[i] = s[i].position_rad;
    (*speed_rad_s)[i] = arm.motors()[i].max_velocity_rad_s;
  }
}

FingerCloseResult CloseSimulatedFingers(SimWorld* world, ArmBackend* arm,
                                        std::shared_ptr<const collision::RobotGeometry> geometry,
                                        const collision::AllowedCollisionMatrix& acm,
                                        const std::string& handle) {
  const ik::RobotModel& wm = world->world_model();
  collision::CheckerOptions o1, o2;
  o1.tip_link = "rightFinger1_link";
  o2.tip_link = "rightFinger2_link";
  // The other finger's pose changes every check (SetStationaryConfiguration): no sphere
  // pre-check, whose clearance tables are rebuilt for every stationary configuration.
  o1.sphere_precheck = o2.sphere_precheck = false;
  collision::CollisionChecker f1(wm, geometry, acm, &world->TrueCollisionWorld(), o1);
  collision::CollisionChecker f2(wm, geometry, acm, &world->TrueCollisionWorld(), o2);
  collision::CollisionChecker* fc[2] = {&f1, &f2};
  std::vector<collision::Contact> contacts;
  std::vector<collision::CollisionChecker::Context> ctx;
  ctx.push_back(f1.MakeContext());
  ctx.push_back(f2.MakeContext());
  std::vector<int> chain_q[2];
  int finger_body[2][2];  // [checker][finger]: the fingers' body indices in each checker
  for (int i = 0; i < 2; ++i) {
    for (const auto& j : fc[i]->chain().joint_names())
      chain_q[i].push_back(RecordingArm::JointQIndex(wm, j));
    for (int f = 0; f < 2; ++f) {
      finger_body[i][f] = -1;
      for (int b = 0; b < fc[i]->num_bodies(ctx[i]); ++b)
        if (fc[i]->body_name(b, ctx[i]) == fc[f]->chain().tip_link()) finger_body[i][f] = b;
      if (finger_body[i][f] < 0)
        throw collision::CollisionError("CloseSimulatedFingers: no body '" +
                                        fc[f]->chain().tip_link() + "' in the world robot");
    }
  }
  int motor[2] = {-1, -1};
  for (int m = 0; m < arm->num_motors(); ++m) {
    if (arm->motors()[m].name == "rightFinger1") motor[0] = m;
    if (arm->motors()[m].name == "rightFinger2") motor[1] = m;
  }
  if (motor[0] < 0 || motor[1] < 0)
    throw BackendError("CloseSimulatedFingers: the arm has no rightFinger1 / rightFinger2 motor");
  // What finger i touches in the world (truth): "" nothing, else the other body's name: the
  // handle first if it is among the contacts, then another world object, then the other finger.
  auto touched = [&](int i) {
    const Eigen::VectorXd& qt = world->shelly().TrueConfiguration();
    fc[i]->SetStationaryConfiguration(qt);  // the other finger where it truly is
    Eigen::VectorXd q(chain_q[i].size());
    for (size_t k = 0; k < chain_q[i].size(); ++k) q[k] = qt[chain_q[i][k]];
    contacts.clear();
    const auto r = fc[i]->Check(q, &ctx[i], collision::CheckScope::kWorld, &contacts);
    const std::string& finger = fc[i]->chain().tip_link();
    std::string other;
    if (r.in_collision) {
      if (contacts.empty()) contacts.push_back(r.first);
      for (const auto& c : contacts) {
        const std::string& a = fc[i]->body_name(c.body_a, ctx[i]);
        const std::string& b = fc[i]->body_name(c.body_b, ctx[i]);
        // The checker's chain moves the other finger too (both hang from the wrist): only
        // this finger's contacts count.
        const bool a_is = a.rfind(finger, 0) == 0, b_is = b.rfind(finger, 0) == 0;
        if (!a_is && !b_is) continue;
        const std::string& o = a_is ? b : a;
        if (o == handle) return o;
        if (other.empty()) other = o;
      }
    }
    if (other.empty() && fc[i]->PairInCollision(finger_body[i][0], finger_body[i][1], &ctx[i]))
      other = fc[1 - i]->chain().tip_link();
    return other;
  };
  std::vector<MotorState> s;
  Eigen::VectorXd target, speed;
  HoldEveryMotor(*arm, &s, &target, &speed);
  const double close_to[2] = {-kFingerCloseLimitRad, kFingerCloseLimitRad};
  bool stopped[2] = {false, false};
  FingerCloseResult out;
  std::string* on[2] = {&out.on1, &out.on2};
  for (int i = 0; i < 2; ++i) {
    target[motor[i]] = close_to[i];
    speed[motor[i]] = kFingerSpeedRadS;
  }
  arm->SetPositions(target, speed);
  for (int k = 0; k < 400 && !(stopped[0] && stopped[1]); ++k) {
    arm->Advance(kFingerStallCheckS);
    arm->States(&s);
    bool changed = false;
    for (int i = 0; i < 2; ++i) {
      if (stopped[i]) continue;
      *on[i] = touched(i);
      if (!on[i]->empty()) {
        stopped[i] = true;
        target[motor[i]] = s[motor[i]].position_rad;
        changed = true;
      } else if (!s[motor[i]].moving) {
        stopped[i] = true;  // closed to the end of its travel
      }
    }
    if (changed) arm->SetPositions(target, speed);
  }
  arm->States(&s);
  out.q1_rad = s[motor[0]].position_rad;
  out.q2_rad = s[motor[1]].position_rad;
  for (int i = 0; i < 2; ++i) *on[i] = touched(i);
  out.fingers_on_handle = out.on1 == handle && out.on2 == handle;
  std::ostringstream os;
  os << std::setprecision(3) << "fingers at " << out.q1_rad << " / " << out.q2_rad << " rad";
  // Truth: a finger that stalled on another world object (the mug's body, the table) missed.
  for (int i = 0; i < 2; ++i) {
    const bool other_finger = *on[i] == fc[1 - i]->chain().tip_link();
    if (!on[i]->empty() && *on[i] != handle && !other_finger) {
      out.status = StepStatus::kGraspMissed;
      out.message = fc[i]->chain().tip_link() + " stopped on '" + *on[i] +
                    "', not the handle: " + os.str();
      return out;
    }
  }
  // Controller side (encoders): fingers that closed to where they meet each other, or to the
  // end of their travel, closed on air.
  const double on_air_rad = kFingersMeetRad - kFingersOnAirMarginRad;
  if (std::abs(out.q1_rad) >= on_air_rad || std::abs(out.q2_rad) >= on_air_rad) {
    out.status = StepStatus::kGraspMissed;
    out.message = "the fingers closed on air (to where they meet each other): " + os.str();
  }
  return out;
}

namespace {

class Runner {
 public:
  Runner(const TaskSpec& spec, const RunOptions& options)
      : spec_(spec),
        opt_(options),
        model_path_(spec.model_urdf.empty() ? options.default_urdf : spec.model_urdf),
        model_(ik::RobotModel::FromUrdfFile(model_path_)),
        geometry_(std::make_shared<const collision::RobotGeometry>(
            collision::RobotGeometry::Load(model_))),
        acm_(collision::AllowedCollisionMatrix::Load(AcmPath(), &model_)),
        chain_(model_, "base_link", kGraspLink),
        head_chain_(model_, "base_link", kCameraLink),
        world_(MakeWorld()),
        planning_checker_(std::in_place, model_, geometry_, acm_, &planning_world_, CheckerOpts()),
        audit_checker_(world_->world_model(), world_geometry_, acm_,
                       &world_->TrueCollisionWorld(), CheckerOpts()),
        arm_(world_.get(), model_, &result_.record, &audit_checker_, &clock_),
        io_(world_.get(), &arm_),
        ik_(chain_, IkOpts()),
        tags_(TagOpts()),
        self_filter_(model_) {
    if (!(std::isfinite(options.transit_padding_m) && options.transit_padding_m >= 0))
      throw std::invalid_argument("RunOptions::transit_padding_m must be finite and >= 0");
    if (!(std::isfinite(options.plan_simplify_time_s) && options.plan_simplify_time_s > 0))
      throw std::invalid_argument("RunOptions::plan_simplify_time_s must be finite and > 0");
    arm_.SetAuditGeometry(world_geometry_);
    // The controller's belief of the dead-bands (`assumed backlash`, else the nominal widths),
    // never the world's `backlash` line (the rule of two robots).
    arm_.SetBacklashModel(spec_.assumed_backlash_rad.value_or(DefaultBacklash()));
    for (const auto& j : chain_.joint_names()) arm_motor_.push_back(arm_.motor_index(j));
    for (const char* f : {"rightFinger1", "rightFinger2"}) finger_motor_.push_back(arm_.motor_index(f));
    for (const auto& j : chain_.joint_names()) model_q_.push_back(RecordingArm::JointQIndex(model_, j));
    head_q_.push_back(RecordingArm::JointQIndex(model_, "head_yaw_joint"));
    head_q_.push_back(RecordingArm::JointQIndex(model_, "head_pitch_joint"));
    finger_q_.push_back(RecordingArm::JointQIndex(model_, "rightFinger1"));
    finger_q_.push_back(RecordingArm::JointQIndex(model_, "rightFinger2"));
    assumed_ = ToIntrinsics(spec_.camera_assumed, ToIntrinsics(spec_.camera_true, {}));
    // The planning checker's first build, with the model: its apart-proofs of the robot's own
    // pairs depend on the model alone (collision_checker.h), as the world's audit checker's
    // (built above, with the world). Setup, once per model, not a step's computing: reported
    // apart (TaskResult::setup_compute_s). A later build for another stationary configuration
    // or world reuses the proofs; calibrate's new model searches its own, in its step.
    const ComputeClock::Span setup(clock_);
    (void)planning_checker_->MakeContext();
    result_.setup_compute_s = setup.Compute().cpu_s;
  }

  TaskResult Run() {
    bool failed = false;
    for (const auto& c : spec_.commands) {
      StepReport step;
      step.type = c.type;
      step.line = c.line;
      if (failed) {
        step.status = StepStatus::kNotRun;
        result_.steps.push_back(step);
        continue;
      }
      Progress(std::string("line ") + std::to_string(c.line) + ": " + ToString(c.type) +
               (c.object.empty() ? "" : " " + c.object));
      const double sim0 = arm_.time_s();
      const ComputeClock::Span span(clock_);
      switch (c.type) {
        case TaskCommandType::kLook: Look(&step); break;
        case TaskCommandType::kGrasp: Grasp(c, &step); break;
        case TaskCommandType::kLift: Lift(c, &step); break;
        case TaskCommandType::kHome: Home(&step); break;
        case TaskCommandType::kMovePose6d:
        case TaskCommandType::kMoveAlignAxis:
        case TaskCommandType::kMoveAdvanceAxis: Move(c, &step); break;
        case TaskCommandType::kPlace: Place(c, &step); break;
        case TaskCommandType::kCalibrate: Calibrate(&step); break;
      }
      step.sim_s = arm_.time_s() - sim0;
      // The process's CPU (and wall clock) less the simulator's: its rendering (every
      // capture), motion integration and world audit (every Advance), the fingers' stall.
      const CpuWall compute = span.Compute();
      step.compute_s = compute.cpu_s;
      step.compute_wall_s = compute.wall_s;
      result_.compute_s += step.compute_s;
      result_.compute_wall_s += step.compute_wall_s;
      result_.sim_s += step.sim_s;
      failed = step.status != StepStatus::kOk;
      Progress(std::string("  ") + ToString(step.status) +
               (step.message.empty() ? "" : ": " + step.message));
      result_.steps.push_back(step);
    }
    result_.world_collisions = arm_.collisions();
    result_.success = !failed && result_.world_collisions == 0;
    result_.world_states_checked = arm_.states_checked();
    result_.first_world_collision = arm_.first_collision();
    WriteOutputs();
    return std::move(result_);
  }

 private:
  std::string AcmPath() const {
    const auto dot = model_path_.rfind(".urdf");
    return (dot == std::string::npos ? model_path_ : model_path_.substr(0, dot)) + ".acm";
  }
  static collision::CheckerOptions CheckerOpts() {
    collision::CheckerOptions o;
    o.tip_link = kGraspLink;
    return o;
  }
  static ik::IkOptions IkOpts() {
    ik::IkOptions o;
    o.tolerance_m = 1e-5;
    o.tolerance_rad = 1e-4;
    o.max_time_s = 0;
    o.max_iterations = 2000;
    o.max_attempts = 20;
    return o;
  }
  static perception::TagDetectorOptions TagOpts() {
    perception::TagDetectorOptions o;
    o.tag_size_m = 0.070;
    return o;
  }
  void Progress(const std::string& s) {
    if (opt_.progress) opt_.progress(s);
  }

  static void AddPart(StepReport* step, const char* name, double s) {
    for (auto& [n, v] : step->compute_parts_s)
      if (n == name) {
        v += s;
        return;
      }
    step->compute_parts_s.emplace_back(name, s);
  }
  // Adds the controller's computing from its construction to its end (CPU less the
  // simulator's meanwhile, as the step's compute_s) to the step's part.
  class Part {
   public:
    Part(Runner* r, StepReport* step, const char* name) : step_(step), name_(name), span_(r->clock_) {}
    Part(const Part&) = delete;
    Part& operator=(const Part&) = delete;
    ~Part() { AddPart(step_, name_, span_.Compute().cpu_s); }

   private:
    StepReport* step_;
    const char* name_;
    ComputeClock::Span span_;
  };

  std::unique_ptr<SimWorld> MakeWorld() {
    std::string urdf;
    std::string base = FolderOf(model_path_);
    std::string source = model_path_;
    if (spec_.world == WorldSource::kUrdf) {
      urdf = ReadText(spec_.world_urdf);
      base = FolderOf(spec_.world_urdf);
      source = spec_.world_urdf;
    } else {
      urdf = ReadText(model_path_);
      if (spec_.world == WorldSource::kPerturb) {
        // A world robot that can exist: redrawn from the seed while its home touches its own
        // body or the scene (DrawWorldRobot); the draws and the seed used are reported.
        WorldDrawOptions d;
        d.perturbation.sigma_t_m = spec_.sigma_t_m;
        d.perturbation.sigma_r_rad = spec_.sigma_r_rad;
        d.perturbation.seed = spec_.world_seed;
        d.perturbation.sigma_at = spec_.sigma_at;
        d.mesh_base_dir = base;
        d.acm_path = AcmPath();
        collision::World scene;
        AddSceneObjects(MakeScene(spec_), &scene);
        d.scene = &scene;
        WorldDraw w = DrawWorldRobot(urdf, d, model_path_);
        urdf = std::move(w.perturbation.urdf);
        result_.world_draws = w.draws;
        result_.world_seed_used = w.seed;
        source = model_path_ + " (perturbed)";
      }
    }
    ik::RobotModel world = ik::RobotModel::FromUrdfString(urdf, source, base);
    world_geometry_ =
        std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(world));
    SimWorldOptions o;
    o.robot.backlash_rad = spec_.backlash_rad;
    o.true_intrinsics = ToIntrinsics(spec_.camera_true, {});
    o.assumed_intrinsics = ToIntrinsics(spec_.camera_assumed, o.true_intrinsics);
    o.noise_seed = spec_.seed;
    return std::make_unique<SimWorld>(std::move(world), MakeScene(spec_), o);
  }

  // ---- the controller's view of the robot ----
  Eigen::VectorXd ArmEncoders() const {
    std::vector<MotorState> s;
    world_->arm().States(&s);
    Eigen::VectorXd q(arm_motor_.size());
    for (size_t i = 0; i < arm_motor_.size(); ++i) q[i] = s[arm_motor_[i]].position_rad;
    return q;
  }
  // The model's full configuration from every encoder (arm, fingers, head).
  Eigen::VectorXd ModelQ() const {
    Eigen::VectorXd q = model_.home_configuration();
    std::vector<MotorState> s, h;
    world_->arm().States(&s);
    world_->HeadStates(&h);
    const auto& motors = world_->arm().motors();
    for (size_t i = 0; i < motors.size(); ++i)
      q[RecordingArm::JointQIndex(model_, motors[i].name)] = s[i].position_rad;
    const auto& hm = world_->head_motors();
    for (size_t i = 0; i < hm.size(); ++i)
      q[RecordingArm::JointQIndex(model_, hm[i].name)] = h[i].position_rad;
    return q;
  }
  Eigen::Isometry3d ModelLink(const Eigen::VectorXd& q, const std::string& link) const {
    std::vector<Eigen::Isometry3d> X;
    model_.ForwardKinematicsAllLinks(q, &X);
    return X[model_.link_index(link)];
  }

  // Points the head (model FK) at p_W: a search over the head's limits, then waits for it.
  void PointHead(const Eigen::Vector3d& p_W) {
    const Eigen::Vector2d pose = HeadPoseAt(p_W);
    MoveHead(pose.x(), pose.y());
  }
  // The head pose (yaw, pitch; rad) whose optical axis (model FK) passes closest in angle to
  // p_W: a 25 x 25 grid over the head's limits, then four rounds of 9 x 9 refinement.
  Eigen::Vector2d HeadPoseAt(const Eigen::Vector3d& p_W) const {
    Eigen::VectorXd q = ModelQ();
    const auto& hm = world_->head_motors();
    double best = 1e9, by = 0, bp = 0;
    auto eval = [&](double yaw, double pitch) {
      q[head_q_[0]] = yaw;
      q[head_q_[1]] = pitch;
      const Eigen::Isometry3d X = camera_fix_ * ModelLink(q, kCameraLink);
      const Eigen::Vector3d d = (p_W - X.translation()).normalized();
      const double a = std::acos(std::clamp(d.dot(X.linear().col(2)), -1.0, 1.0));
      if (a < best) best = a, by = yaw, bp = pitch;
    };
    const double y0 = hm[0].min_position_rad, y1 = hm[0].max_position_rad;
    const double p0 = hm[1].min_position_rad, p1 = hm[1].max_position_rad;
    for (int i = 0; i <= 24; ++i)
      for (int j = 0; j <= 24; ++j) eval(y0 + (y1 - y0) * i / 24, p0 + (p1 - p0) * j / 24);
    double sy = (y1 - y0) / 24, sp = (p1 - p0) / 24;
    for (int round = 0; round < 4; ++round) {
      const double cy = by, cp = bp;
      for (int i = -4; i <= 4; ++i)
        for (int j = -4; j <= 4; ++j)
          eval(std::clamp(cy + sy * i / 4, y0, y1), std::clamp(cp + sp * j / 4, p0, p1));
      sy /= 4, sp /= 4;
    }
    return Eigen::Vector2d(by, bp);
  }
  // Moves the head to (yaw, pitch), rad, and waits for it to stop and settle.
  void MoveHead(double yaw, double pitch) {
    const auto& hm = world_->head_motors();
    Eigen::VectorXd target(2), speed(2);
    target << yaw, pitch;
    speed << 0.5 * hm[0].max_velocity_rad_s, 0.5 * hm[1].max_velocity_rad_s;
    world_->SetHeadPositions(target, speed);
    for (int k = 0; k < 1000; ++k) {
      std::vector<MotorState> h;
      world_->HeadStates(&h);
      if (!h[0].moving && !h[1].moving) break;
      arm_.Advance(0.01);
    }
    arm_.Advance(0.1);  // settle
  }

  perception::RgbdFrame Capture() {
    perception::RgbdFrame f;
    {
      const ComputeClock::SimScope sim(&clock_);  // the simulator's rendering
      f = world_->Capture();
    }
    f.X_WC = camera_fix_ * ModelLink(ModelQ(), kCameraLink);  // the controller's belief
    if (!looked_) look_head_q_ = HeadEncoders();  // the look's last view (the servo's truth)
    return f;
  }
  Eigen::Vector2d HeadEncoders() const {
    const Eigen::VectorXd q = ModelQ();
    return Eigen::Vector2d(q[head_q_[0]], q[head_q_[1]]);
  }

  // ---- look ----
  // The camera levelled on the table, a self-calibration from the controller's own image: the
  // table is known horizontal, so the tilt of the plane the frame sees at table height, fitted
  // in the model's belief of the camera pose (X_WC), is the camera's roll/pitch error (the head
  // transforms, the mounting). The belief is turned about the camera's centre by the smallest
  // rotation that levels that plane; its yaw about the vertical and its position are not
  // observable from a plane and stay the model's. The plane: perception's table search on
  // every 4th pixel (its rules, the tilt allowed up to kLevelMaxTiltRad). None: the belief
  // stays (the look then reports what it sees). Each view is levelled on its own table.
  // Only a tilt beyond the table search's own limit (TabletopOptions::max_tilt_rad, 10 deg) is
  // levelled: below it the look already finds the table, and the model's camera is kept so
  // that the look's mug stays in the frame the servo observes the tag in (measured: levelling
  // every view, the default task's 0.6-2.5 deg, made its grasp servo_failed with 2 colliding
  // states, where it succeeds without).
  static constexpr double kLevelMaxTiltRad = 0.7;  // 40 deg: beyond it no plane is trusted
  void LevelCameraOnTable(perception::RgbdFrame* f, StepReport* step) {
    Part part(this, step, "level_camera");
    perception::TabletopOptions o;
    o.max_tilt_rad = kLevelMaxTiltRad;
    const perception::Tabletop t = perception::DetectTabletop(
        perception::DepthToPoints(f->depth_m, f->intrinsics, f->X_WC, 4), o);
    if (!t.table_found) {
      arm_.AddEvent("level_camera", "no plane to level on: " + t.table_reason);
      return;
    }
    const Eigen::Matrix3d R_fix =
        Eigen::Quaterniond::FromTwoVectors(t.normal_W, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const double turn = Eigen::AngleAxisd(R_fix).angle();
    std::ostringstream os;
    if (turn <= perception::TabletopOptions{}.max_tilt_rad) {
      os << "the table's plane is " << turn << " rad from level: within the table search's "
         << "limit, the camera's belief kept";
      arm_.AddEvent("level_camera", os.str());
      return;
    }
    step->camera_level_rad = std::max(step->camera_level_rad, turn);
    f->X_WC.linear() = R_fix * f->X_WC.linear();
    os << "the table's plane was " << turn << " rad from level (" << t.table_inliers
       << " inliers): the camera's belief turned by it";
    arm_.AddEvent("level_camera", os.str());
  }

  // ---- the look when the camera is far from the model (the literal sigma) ----
  // The known table (the task's `table` line: its top's height and extent, axis-aligned in
  // base_link) as seen by one frame: the largest plane of the frame's self-filtered points at
  // ANY tilt (perception's table search with the tilt and height limits lifted: the table top
  // is the largest plane the camera sees; the scene has no floor or wall) is taken for the top,
  // and the camera belief (X_WC) is corrected by the smallest rigid change that puts it there:
  // (1) turned about the camera's centre by the smallest rotation that levels the plane (the
  // table is horizontal: roll and pitch), (2) moved vertically so that the plane is at the top's
  // height, (3) turned about the vertical through the camera (yaw, every 0.01 rad within
  // +-kTableYawSearchRad) and moved horizontally, the turn and move of least size (the move in
  // m, the turn times the plane's distance) that puts the 1st-99th percentiles of the plane's
  // points inside the top's extent (kTableEdgeToleranceM to spare): what a partial view
  // leaves free stays the model's. Returns false (belief unchanged) when no plane of
  // kMinTablePlanePoints, or no turn within the search fits the points in the top.
  static constexpr double kTableYawSearchRad = 0.6;
  static constexpr double kTableEdgeToleranceM = 0.01;
  static constexpr int kMinTablePlanePoints = 8000;  // pixels
  // near: the belief is already placed on the table (a later view of the far-off mode): the
  // plane must be within kNearTiltRad of level and kNearHeightM of the top's height, the turn
  // within kNearYawRad.
  static constexpr double kNearTiltRad = 0.35, kNearHeightM = 0.15, kNearYawRad = 0.15;
  // The camera sees the top from above, from kMinTableDistanceM to kMaxTableDistanceM along its
  // normal (the head is 0.5 m above the 0.70 m top in the model; the world's head chain
  // moves it by up to a few decimetres at the literal sigma).
  static constexpr double kMinTableDistanceM = 0.25, kMaxTableDistanceM = 1.2;
  // The world camera's error at the literal 50 mm / 0.26 rad is 33-89 deg and 187-630 mm
  // (10-90 %, `shelly world --redraw --json`): a correction beyond these is not the table.
  static constexpr double kMaxCameraTiltErrorRad = 0.5 * M_PI, kMaxCameraMoveM = 0.8;
  // self_filter false: the frame's pixels as they are (the robot's body not removed: after a
  // grown fit the model's body is not placed, PlaceFitOnTable).
  bool TableCameraFix(const perception::RgbdFrame& f, Eigen::Isometry3d* fix, std::string* why,
                      bool near = false, int* plane_points = nullptr, bool self_filter = true) {
    if (!spec_.table) {
      *why = "no table in the task";
      return false;
    }
    const TaskTable& tb = *spec_.table;
    const cv::Mat depth = self_filter ? self_filter_.Apply(f.depth_m, f.intrinsics, f.X_WC, ModelQ()) : f.depth_m;
    const std::vector<Eigen::Vector3d> pts = perception::DepthToPoints(depth, f.intrinsics, f.X_WC, 4);
    perception::TabletopOptions o;
    o.max_tilt_rad = near ? kNearTiltRad : 0.5 * M_PI;
    o.min_table_height_m = near ? tb.top_z_m - kNearHeightM : -1e3;
    o.max_table_height_m = near ? tb.top_z_m + kNearHeightM : 1e3;
    o.min_table_points = kMinTablePlanePoints / 16 + 1;  // every 4th pixel of each axis
    const perception::Tabletop t = perception::DetectTabletop(pts, o);
    if (!t.table_found) {
      *why = "no plane: " + t.table_reason;
      return false;
    }
    if (plane_points) *plane_points = t.table_inliers;
    {
      const double d = std::abs(t.normal_W.dot(f.X_WC.translation()) - t.offset_m);
      if (d < kMinTableDistanceM || d > kMaxTableDistanceM) {
        std::ostringstream os;
        os << "the largest plane (" << t.table_inliers << " points) is " << Fmt(d)
           << " m from the camera, not a table top below it";
        *why = os.str();
        return false;
      }
    }
    Eigen::Vector3d n = t.normal_W;
    const Eigen::Vector3d c = f.X_WC.translation();
    if (n.dot(c) < t.offset_m) n = -n;  // the normal towards the camera (its up)
    const double dist = std::abs(t.normal_W.dot(c) - t.offset_m);  // camera to plane
    std::vector<Eigen::Vector3d> on;
    for (const auto& p : pts)
      if (std::abs(t.normal_W.dot(p) - t.offset_m) < o.plane_tolerance_m) on.push_back(p);
    // (1) level about the camera, (2) the top's height.
    const Eigen::Matrix3d R1 = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    if (AngleOf(R1) > kMaxCameraTiltErrorRad) {
      std::ostringstream os;
      os << "the largest plane (" << t.table_inliers << " points) faces the camera from "
         << Fmt(AngleOf(R1)) << " rad off the believed vertical: not a top seen from above";
      *why = os.str();
      return false;
    }
    Eigen::Isometry3d A = Eigen::Isometry3d::Identity();
    A.linear() = R1;
    A.translation() = c - R1 * c;
    A.translation().z() += (tb.top_z_m + dist) - c.z();
    for (auto& p : on) p = A * p;
    // (3) yaw and the horizontal move.
    const double x0 = tb.cx_m - 0.5 * tb.sx_m - kTableEdgeToleranceM, x1 = tb.cx_m + 0.5 * tb.sx_m + kTableEdgeToleranceM;
    const double y0 = tb.cy_m - 0.5 * tb.sy_m - kTableEdgeToleranceM, y1 = tb.cy_m + 0.5 * tb.sy_m + kTableEdgeToleranceM;
    double mean_dist = 0;
    for (const auto& p : on) mean_dist += (p - c).norm();
    mean_dist /= std::max<size_t>(1, on.size());
    double best = 1e18, best_yaw = 0, best_dx = 0, best_dy = 0;
    std::vector<double> xs(on.size()), ys(on.size());
    const int yaw_steps = static_cast<int>((near ? kNearYawRad : kTableYawSearchRad) / 0.01);
    for (int k = -yaw_steps; k <= yaw_steps; ++k) {
      const double a = 0.01 * k, ca = std::cos(a), sa = std::sin(a);
      for (size_t i = 0; i < on.size(); ++i) {
        const double dx = on[i].x() - c.x(), dy = on[i].y() - c.y();
        xs[i] = c.x() + ca * dx - sa * dy;
        ys[i] = c.y() + sa * dx + ca * dy;
      }
      const double xa = Percentile(xs, 0.01), xb = Percentile(xs, 0.99), ya = Percentile(ys, 0.01), yb = Percentile(ys, 0.99);
      const double lo_x = x0 - xa, hi_x = x1 - xb, lo_y = y0 - ya, hi_y = y1 - yb;
      if (lo_x > hi_x || lo_y > hi_y) continue;  // the points do not fit in the top
      const double mx = std::clamp(0.0, lo_x, hi_x), my = std::clamp(0.0, lo_y, hi_y);
      const double cost = mx * mx + my * my + (a * mean_dist) * (a * mean_dist);
      if (cost < best) best = cost, best_yaw = a, best_dx = mx, best_dy = my;
    }
    if (best > 1e17) {
      std::ostringstream os;
      os << "the plane's " << on.size() << " points fit in no turn of the known top within "
         << kTableYawSearchRad << " rad";
      *why = os.str();
      return false;
    }
    Eigen::Isometry3d B = Eigen::Isometry3d::Identity();
    B.linear() = Eigen::AngleAxisd(best_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d c1 = A * c;
    B.translation() = c1 - B.linear() * c1 + Eigen::Vector3d(best_dx, best_dy, 0);
    *fix = B * A;
    if ((fix->translation() + fix->linear() * c - c).norm() > kMaxCameraMoveM) {
      std::ostringstream os;
      os << "placing the largest plane (" << t.table_inliers << " points) on the top would move the camera "
         << Fmt((fix->translation() + fix->linear() * c - c).norm()) << " m (at most " << kMaxCameraMoveM << ")";
      *why = os.str();
      return false;
    }
    std::ostringstream os;
    os << "plane of " << on.size() << " points (every 4th pixel) " << Fmt(AngleOf(R1)) << " rad from level, "
       << Fmt(dist) << " m from the camera; corrected: levelled, " << Fmt(A.translation().z() - (c - R1 * c).z())
       << " m up, yaw " << Fmt(best_yaw) << " rad, moved (" << Fmt(best_dx) << ", " << Fmt(best_dy) << ") m";
    *why = os.str();
    return true;
  }
  // The top's yaw and horizontal place from its visible edges (after TableCameraFix, which
  // gives the level and the height exactly but of yaw and the horizontal only the least move
  // that fits the points inside the top). X_WC: the frame's camera already levelled and at
  // height. Edge pixels: pixels on the top's plane (within kEdgePlaneTolM of the top's
  // height; every kEdgeStepPx-th) with a neighbour kEdgeStepPx and 2 kEdgeStepPx away (inside
  // the image) that has no return (the scene has no floor: past the top's edge the ray meets
  // nothing). The edges' direction: the yaw (0.005 rad steps over a quarter turn) whose turned
  // edge points give the sharpest 1 cm histograms along x and y (a seen side is a peak); each of
  // the four quarter turns of it is a candidate, the sides it sees (a peak of kEdgeMinPoints)
  // placed on the top's sides they face (the top's points beyond the peak say which), a side
  // not seen by the least move that fits the points within the top (kTableEdgeToleranceM); the
  // candidate of least cost (the move squared plus the turn times the points' distance,
  // squared: TableCameraFix's) whose top points fit. Returns false with *why when no edge or no
  // candidate fits; *fix is the correction in base_link (about the camera's vertical).
  static constexpr double kEdgePlaneTolM = 0.012;
  static constexpr int kEdgeStepPx = 2, kEdgeMinPoints = 25;
  bool TableEdgeFix(const perception::RgbdFrame& f, const Eigen::Isometry3d& X_WC, Eigen::Isometry3d* fix,
                    std::string* why) const {
    const TaskTable& tb = *spec_.table;
    const perception::Intrinsics& K = f.intrinsics;
    const cv::Mat& D = f.depth_m;
    auto point = [&](int u, int v) {
      const double d = D.at<float>(v, u);
      return Eigen::Vector3d(X_WC * Eigen::Vector3d((u - K.cx) / K.fx * d, (v - K.cy) / K.fy * d, d));
    };
    auto empty = [&](int u, int v) { return !(D.at<float>(v, u) > 0); };
    std::vector<Eigen::Vector2d> top, edge;
    const int s = kEdgeStepPx;
    for (int v = 0; v < D.rows; v += s)
      for (int u = 0; u < D.cols; u += s) {
        if (empty(u, v)) continue;
        const Eigen::Vector3d p = point(u, v);
        if (std::abs(p.z() - tb.top_z_m) > kEdgePlaneTolM) continue;
        top.push_back(p.head<2>());
        bool is_edge = false;
        for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
          const int u2 = u + 2 * s * du, v2 = v + 2 * s * dv;
          if (u2 < 0 || v2 < 0 || u2 >= D.cols || v2 >= D.rows) continue;
          if (empty(u + s * du, v + s * dv) && empty(u2, v2)) is_edge = true;
        }
        if (is_edge) edge.push_back(p.head<2>());
      }
    if (static_cast<int>(edge.size()) < kEdgeMinPoints || top.size() < 100) {
      *why = std::to_string(edge.size()) + " edge points of the top seen (at least " + std::to_string(kEdgeMinPoints) + ")";
      return false;
    }
    const Eigen::Vector2d c = X_WC.translation().head<2>();
    double mean_dist = 0;
    for (const auto& p : top) mean_dist += (p - c).norm() / top.size();
    auto turned = [&](const std::vector<Eigen::Vector2d>& pts, double a) {
      const Eigen::Rotation2Dd R(a);
      std::vector<Eigen::Vector2d> out;
      out.reserve(pts.size());
      for (const auto& p : pts) out.push_back(c + R * (p - c));
      return out;
    };
    // The histogram's peak (count over 3 bins of 1 cm, its centre) along one axis.
    auto peak = [](const std::vector<Eigen::Vector2d>& pts, int axis, double* at) {
      std::map<long, int> h;
      for (const auto& p : pts) ++h[std::lround(std::floor(p[axis] / 0.01))];
      int best = 0;
      for (const auto& [b, n] : h) {
        const int m = n + (h.count(b - 1) ? h[b - 1] : 0) + (h.count(b + 1) ? h[b + 1] : 0);
        if (m > best) best = m, *at = 0.01 * (b + 0.5);
      }
      return best;
    };
    double a_best = 0;
    int score_best = -1;
    for (double a = 0; a < 0.5 * M_PI; a += 0.005) {
      const auto e = turned(edge, a);
      double at;
      const int sc = peak(e, 0, &at) + peak(e, 1, &at);
      if (sc > score_best) score_best = sc, a_best = a;
    }
    const double lo[2] = {tb.cx_m - 0.5 * tb.sx_m, tb.cy_m - 0.5 * tb.sy_m};
    const double hi[2] = {tb.cx_m + 0.5 * tb.sx_m, tb.cy_m + 0.5 * tb.sy_m};
    double best_cost = 1e18, best_yaw = 0;
    Eigen::Vector2d best_move = Eigen::Vector2d::Zero();
    std::string best_sides;
    for (int k = 0; k < 4; ++k) {
      const double a = std::remainder(a_best + 0.5 * M_PI * k, 2 * M_PI);
      const auto e = turned(edge, a), t = turned(top, a);
      Eigen::Vector2d move;
      std::string sides;
      bool fits = true;
      for (int ax = 0; ax < 2 && fits; ++ax) {
        std::vector<double> vals;
        for (const auto& p : t) vals.push_back(p[ax]);
        const double pa = Percentile(vals, 0.01), pb = Percentile(vals, 0.99), med = Percentile(vals, 0.5);
        double at = 0;
        if (peak(e, ax, &at) >= kEdgeMinPoints) {
          // The top lies beyond the side from its points' median: the low side, else the high.
          move[ax] = med > at ? lo[ax] - at : hi[ax] - at;
          sides += std::string(ax ? "y" : "x") + (med > at ? "-low " : "-high ");
        } else {
          const double l = lo[ax] - kTableEdgeToleranceM - pa, h = hi[ax] + kTableEdgeToleranceM - pb;
          if (l > h) fits = false;
          move[ax] = std::clamp(0.0, l, h);
        }
        fits = fits && pa + move[ax] >= lo[ax] - kTableEdgeToleranceM - 0.01 &&
               pb + move[ax] <= hi[ax] + kTableEdgeToleranceM + 0.01;
      }
      if (!fits) continue;
      const double cost = move.squaredNorm() + (a * mean_dist) * (a * mean_dist);
      if (cost < best_cost) best_cost = cost, best_yaw = a, best_move = move, best_sides = sides;
    }
    if (best_cost > 1e17) {
      *why = "no quarter turn of the edges' direction fits the top's points in the known top";
      return false;
    }
    Eigen::Isometry3d B = Eigen::Isometry3d::Identity();
    B.linear() = Eigen::AngleAxisd(best_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d c3 = X_WC.translation();
    B.translation() = c3 - B.linear() * c3 + Eigen::Vector3d(best_move.x(), best_move.y(), 0);
    *fix = B;
    std::ostringstream os;
    os << edge.size() << " edge points (sides seen: " << (best_sides.empty() ? "none " : best_sides) << "); yaw "
       << Fmt(best_yaw) << " rad, moved (" << Fmt(best_move.x()) << ", " << Fmt(best_move.y()) << ") m";
    *why = os.str();
    return true;
  }

  // One look view in the far-off mode: the frame's belief placed on the known table
  // (TableCameraFix); the correction kept for pointing the head (HeadPoseAt) and later captures.
  void PlaceCameraOnTable(perception::RgbdFrame* f, StepReport* step) {
    Part part(this, step, "level_camera");
    Eigen::Isometry3d fix;
    std::string why;
    if (!TableCameraFix(*f, &fix, &why, true)) {
      arm_.AddEvent("camera_on_table", "view kept as believed: " + why);
      return;
    }
    f->X_WC = fix * f->X_WC;
    camera_fix_ = fix * camera_fix_;
    step->camera_level_rad = std::max(step->camera_level_rad, AngleOf(fix.linear()));
    arm_.AddEvent("camera_on_table", why);
  }
  // The head scan when the model-aimed views see no table: head poses of a kScanGrid x
  // kScanGrid grid over the head's limits (nearest the look's first pose first), a frame at
  // each, until one frame's largest plane places the camera on the known table
  // (TableCameraFix). Found: the far-off mode (every later view placed on the table, the head
  // pointed through the correction). Returns whether a pose was found; the event says how many
  // were tried. Bounded: at most kScanGrid^2 frames.
  static constexpr int kScanGrid = 5;
  static constexpr double kFarTableHeightM = 0.06;
  static constexpr int kScanEnoughPoints = 2500;  // every 4th pixel: 40 000 pixels of table
  // The scan's head poses: kScanGrid x kScanGrid over the head's limits, nearest `first` first.
  std::vector<Eigen::Vector2d> HeadScanGrid(const Eigen::Vector2d& first) const {
    const auto& hm = world_->head_motors();
    std::vector<Eigen::Vector2d> poses;
    for (int i = 0; i < kScanGrid; ++i)
      for (int j = 0; j < kScanGrid; ++j)
        poses.emplace_back(hm[0].min_position_rad + (hm[0].max_position_rad - hm[0].min_position_rad) * i / (kScanGrid - 1),
                           hm[1].min_position_rad + (hm[1].max_position_rad - hm[1].min_position_rad) * j / (kScanGrid - 1));
    std::stable_sort(poses.begin(), poses.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return (a - first).squaredNorm() < (b - first).squaredNorm();
    });
    return poses;
  }
  bool ScanForTable(StepReport* step, perception::RgbdFrame* best_frame_out) {
    const std::vector<Eigen::Vector2d> poses = HeadScanGrid(HeadEncoders());
    int tried = 0, best_points = 0, best_frame = 0, best_score = -1;
    long best_key = -1;
    std::string last, best_why;
    Eigen::Isometry3d best_fix = Eigen::Isometry3d::Identity();
    Eigen::Vector2d best_h = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& h : poses) {
      ++tried;
      {
        Part part(this, step, "point_head");
        MoveHead(h.x(), h.y());
      }
      perception::RgbdFrame f = Capture();
      ++look_views_;
      if (!opt_.out_dir.empty() && !f.color_bgr.empty())  // look_scan_K.png: the scan's frame K (1-based)
        cv::imwrite(opt_.out_dir + "/look_scan_" + std::to_string(tried) + ".png", f.color_bgr);
      Eigen::Isometry3d fix;
      bool ok;
      int points = 0;
      {
        Part part(this, step, "table_scan");
        ok = TableCameraFix(f, &fix, &last, false, &points);
      }
      if (!ok)
        arm_.AddEvent("scan_frame", std::to_string(tried) + " at head (" + Fmt(h.x()) + ", " + Fmt(h.y()) + "): " + last);
      if (ok) {
        // What the placed frame shows: a cup with its handle (3), a cup (2), an object of a
        // mug's height (1), the table only (0); more table points break ties.
        perception::RgbdFrame g = f;
        g.X_WC = fix * f.X_WC;
        int score;
        std::string seen;
        {
          Part part(this, step, "table_scan");
          const cv::Mat depth = self_filter_.Apply(g.depth_m, g.intrinsics, g.X_WC, ModelQ());
          const perception::Tabletop t =
              perception::DetectTabletop(perception::DepthToPoints(depth, g.intrinsics, g.X_WC, 1));
          const perception::TabletopOptions to;
          score = 0;
          for (const auto& ob : t.objects)
            if (ob.height_m >= to.min_cup_height_m - 0.02 && ob.height_m <= to.max_cup_height_m + 0.02)
              score = 1;
          if (t.cup_found) score = t.handle_status == perception::HandleStatus::kFound ? 3 : 2;
          seen = !t.table_found ? "no table: " + t.table_reason
                 : t.cup_found  ? "the mug, handle " + std::string(perception::ToString(t.handle_status))
                                : "no mug: " + t.cup_reason;
        }
        arm_.AddEvent("scan_frame", std::to_string(tried) + " at head (" + Fmt(h.x()) + ", " + Fmt(h.y()) +
                                        "): placed (" + last + "); it shows " + seen);
        const long key = static_cast<long>(score) * 100000000L + points;
        if (key > best_key) {
          best_key = key;
          best_points = points, best_fix = fix, best_h = h, best_frame = tried, best_why = last;
          best_score = score;
          *best_frame_out = f;
          if (score == 3 && points >= kScanEnoughPoints) break;
        }
      }
    }
    if (best_points > 0 && best_score >= 1) {
      best_frame_out->X_WC = best_fix * best_frame_out->X_WC;
      camera_fix_ = best_fix * camera_fix_;
      camera_far_off_ = true;
      MoveHead(best_h.x(), best_h.y());
      arm_.AddEvent("table_scan", "the table found from head (" + Fmt(best_h.x()) + ", " + Fmt(best_h.y()) +
                                      "), frame " + std::to_string(best_frame) + " of the scan's " +
                                      std::to_string(tried) + " (it shows " +
                                      (best_score == 3 ? "the mug and its handle" : best_score == 2 ? "the mug" :
                                       best_score == 1 ? "an object of a mug's height" : "no object") +
                                      "): " + best_why);
      return true;
    }
    arm_.AddEvent("table_scan", "no frame of " + std::to_string(tried) +
                                    " head poses over the head's limits places the camera on the table with an object on it (" +
                                    (best_points > 0 ? "the table alone from frame " + std::to_string(best_frame)
                                                     : "the last: " + last) + ")");
    scan_failed_ = tried;
    return false;
  }

  // With an output folder: view k's colour image with the self-filtered pixels tinted red
  // (look_view_K.png), for finding why a look failed.
  void SaveLookView(const perception::RgbdFrame& f, const cv::Mat& filtered, int k) const {
    if (opt_.out_dir.empty() || f.color_bgr.empty()) return;
    cv::Mat img = f.color_bgr.clone();
    for (int v = 0; v < img.rows; ++v)
      for (int u = 0; u < img.cols; ++u)
        if (f.depth_m.at<float>(v, u) > 0 && filtered.at<float>(v, u) <= 0)
          img.at<cv::Vec3b>(v, u) = 0.5 * img.at<cv::Vec3b>(v, u) + cv::Vec3b(0, 0, 127);
    cv::imwrite(opt_.out_dir + "/look_view_" + std::to_string(k) + ".png", img);
  }
  // With an output folder: the points the tabletop saw (x y z in base_link, metres, one point a
  // line): the table's views fused (look_points.xyz) and each single view's (look_points_K.xyz).
  void SaveLookPoints(const std::vector<Eigen::Vector3d>& pts, const std::string& name) const {
    if (opt_.out_dir.empty()) return;
    std::ofstream out(opt_.out_dir + "/" + name);
    out << std::setprecision(5) << std::fixed;
    for (const auto& p : pts) out << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  }

  // One view of the look: the head pointed at p_W (model FK), a frame captured, self-filtered
  // at the encoders' configuration, inserted into the map and added to the fused points.
  void LookView(const Eigen::Vector3d& p_W, perception::PointFusion* fusion, StepReport* step) {
    {
      Part part(this, step, "point_head");
      PointHead(p_W);
    }
    LookViewHere(fusion, step);
  }
  // One view of the look from where the head is now.
  void LookViewHere(perception::PointFusion* fusion, StepReport* step) {
    perception::RgbdFrame f = Capture();
    if (camera_far_off_) PlaceCameraOnTable(&f, step);
    else LevelCameraOnTable(&f, step);
    LookViewOf(f, fusion, step);
  }
  // A captured (and corrected) frame as a view of the look.
  void LookViewOf(const perception::RgbdFrame& f, perception::PointFusion* fusion, StepReport* step) {
    const Eigen::VectorXd q = ModelQ();
    cv::Mat depth;
    {
      Part part(this, step, "self_filter");
      depth = self_filter_.Apply(f.depth_m, f.intrinsics, f.X_WC, q);
    }
    {
      Part part(this, step, "map_insert");
      map_->Insert(depth, f.intrinsics, f.X_WC);
    }
    {
      Part part(this, step, "point_fusion");
      fusion->Add(perception::DepthToPoints(depth, f.intrinsics, f.X_WC, 1));
    }
    SaveLookView(f, depth, look_views_++);
    look_frames_.push_back({f, depth, q});
    look_frame_ = f;
    look_cameras_W_.push_back(f.X_WC);
  }
  // The tabletop of the fused points so far (tabletop_).
  void DetectLook(const perception::PointFusion& fusion, StepReport* step) {
    const std::vector<Eigen::Vector3d> fused = fusion.Points();
    {
      Part part(this, step, "tabletop");
      tabletop_ = perception::DetectTabletop(fused);
    }
    SaveLookPoints(fused, "look_points.xyz");
  }

  // A view of the mug on its own (MugViews, HandleView): the head moved to `head_pose` (yaw,
  // pitch; rad), a frame captured, levelled and mapped (LookViewHere), and the tabletop of that
  // frame's points alone, which with an output folder are saved as look_points_K.xyz.
  perception::Tabletop SingleViewTabletop(const Eigen::Vector2d& head_pose, StepReport* step) {
    {
      Part part(this, step, "point_head");
      MoveHead(head_pose.x(), head_pose.y());
    }
    perception::PointFusion one;
    LookViewHere(&one, step);
    const std::vector<Eigen::Vector3d> pts = one.Points();
    perception::Tabletop t;
    {
      Part part(this, step, "tabletop");
      t = perception::DetectTabletop(pts);
    }
    SaveLookPoints(pts, "look_points_" + std::to_string(look_views_ - 1) + ".xyz");
    return t;
  }

  // The mug from single views. The world's head chain is miscalibrated, and its error changes
  // with the head's pose: the table's views, fused, disagree by a few mm, which smears the mug's
  // wall (bench grasp, seed 1: 11 of 40 looks failed the cup test so; none with world = model).
  // So when the fused tabletop has no cup, or the cup but not its handle, the mug is detected
  // in one frame with the head pointed at it: the fused tabletop's cup, else each object of a
  // mug's height (largest first), at most two. A view whose tabletop has the cup and its handle
  // replaces tabletop_; one with the cup only replaces a tabletop without a cup; otherwise the
  // fused tabletop stays. (A fused tabletop with the cup and its handle is kept: a single view
  // is no more accurate, the head's common error dominating, and the tasks it passed keep
  // their course.)
  void MugViews(StepReport* step) {
    if (!tabletop_.table_found ||
        (tabletop_.cup_found && tabletop_.handle_status == perception::HandleStatus::kFound))
      return;
    const perception::TabletopOptions to;
    std::vector<Eigen::Vector3d> targets;
    if (tabletop_.cup_found) {
      targets.push_back(tabletop_.cup_center_W);
    } else {
      for (const auto& o : tabletop_.objects)
        if (o.height_m >= to.min_cup_height_m - 0.02 && o.height_m <= to.max_cup_height_m + 0.02 &&
            targets.size() < 2)
          targets.push_back(0.5 * (o.min_W + o.max_W));
    }
    for (const auto& p_W : targets) {
      Eigen::Vector2d pose;
      {
        Part part(this, step, "point_head");
        pose = HeadPoseAt(p_W);
      }
      const perception::Tabletop t = SingleViewTabletop(pose, step);
      if (!t.table_found || !t.cup_found) continue;
      const bool handle = t.handle_status == perception::HandleStatus::kFound;
      if (handle || !tabletop_.cup_found) tabletop_ = t;
      if (handle) return;
    }
  }

  // The handle's outer bar (its outward face at three heights along the bar) for a handle at
  // direction_rad on the believed cup (tabletop_), W.
  std::vector<Eigen::Vector3d> BarFacePoints(double direction_rad) const {
    const double r = tabletop_.cup_radius_m, h = tabletop_.cup_height_m;
    const Eigen::Vector3d c = perception::HandleOuterBarCenter(r, h);
    const double half = 0.5 * (h - perception::kHandleTopBelowRimM -
                               perception::kHandleBottomAboveBaseM) - perception::kHandleBarM;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(direction_rad, Eigen::Vector3d::UnitZ()).matrix();
    std::vector<Eigen::Vector3d> pts;
    for (const double z : {-half, 0.0, half})
      pts.push_back(tabletop_.cup_center_W +
                    R * Eigen::Vector3d(c.x() + 0.5 * perception::kHandleBarM - 0.001, 0, c.z() + z));
    return pts;
  }
  // A head pose (a 13 x 13 grid over the head's limits, model FK and the assumed intrinsics) that
  // has every point inside its image (10 px from the border) with its line of sight clear of the
  // believed cup's body by 2 mm; the one with the largest clearance. None: nullopt.
  std::optional<Eigen::Vector2d> HeadPoseSeeing(const std::vector<Eigen::Vector3d>& pts) const {
    std::optional<Eigen::Vector2d> best;
    double best_clear = kSightClearanceM;
    ForEachHeadGridPose([&](const Eigen::Vector2d& pose, const Eigen::Isometry3d& X_WC) {
      const double clear = SightClearance(X_WC, pts);
      if (clear > best_clear) best_clear = clear, best = pose;
    });
    return best;
  }
  // Calls f(pose, X_WC) for the head poses of a 13 x 13 grid over the head's limits (yaw,
  // pitch; rad; yaw-major) with the model camera's pose there (model FK, the arm at ModelQ()).
  template <class F>
  void ForEachHeadGridPose(F&& f) const {
    const auto& hm = world_->head_motors();
    Eigen::VectorXd q = ModelQ();
    for (int i = 0; i <= 12; ++i)
      for (int j = 0; j <= 12; ++j) {
        const double yaw = hm[0].min_position_rad + (hm[0].max_position_rad - hm[0].min_position_rad) * i / 12;
        const double pitch = hm[1].min_position_rad + (hm[1].max_position_rad - hm[1].min_position_rad) * j / 12;
        q[head_q_[0]] = yaw;
        q[head_q_[1]] = pitch;
        f(Eigen::Vector2d(yaw, pitch), ModelLink(q, kCameraLink));
      }
  }
  // A camera at X_WC sees points when they lie inside its image (10 px from the border, the
  // assumed intrinsics) with their lines of sight clear of the believed cup's body by this much.
  static constexpr double kSightClearanceM = 0.002;
  // The least clearance (m) of the lines of sight from X_WC to pts from the believed cup's body
  // (horizontal distance outside its radius, or above / below it), sampled every 0.5 mm up to
  // 3 mm before each point; -1 when a point is outside the image or behind the camera.
  double SightClearance(const Eigen::Isometry3d& X_WC, const std::vector<Eigen::Vector3d>& pts) const {
    const double r = tabletop_.cup_radius_m, h = tabletop_.cup_height_m;
    const Eigen::Vector3d c = tabletop_.cup_center_W;
    const Eigen::Isometry3d X_CW = X_WC.inverse();
    double clear = 1e9;
    for (const auto& p : pts) {
      const Eigen::Vector3d p_C = X_CW * p;
      const double u = assumed_.fx * p_C.x() / p_C.z() + assumed_.cx;
      const double v = assumed_.fy * p_C.y() / p_C.z() + assumed_.cy;
      if (!(p_C.z() > 0.1) || u < 10 || v < 10 || u > assumed_.width - 10 ||
          v > assumed_.height - 10)
        return -1;
      const Eigen::Vector3d a = X_WC.translation();
      const double len = (p - a).norm();
      for (double t = 0; t < len - 0.003; t += 0.0005) {
        const Eigen::Vector3d x = a + (p - a) * (t / len);
        const double out_r = (x - c).head<2>().norm() - r;
        const double out_z = std::abs(x.z() - c.z()) - 0.5 * h;
        clear = std::min(clear, std::max(out_r, out_z));
      }
    }
    return clear;
  }
  // The handle not seen: when some of its points give its direction, a view from a head pose
  // that sees its outer bar clear of the body (HeadPoseSeeing); if there is none, the handle
  // is hidden behind the mug from every head pose, which *hidden says. When too few of its
  // points are seen to give a direction (bench seed 4 task 24: 27 of the 30, the handle turned
  // away from the head), the bar lies at a direction no view saw (UnseenBarDirections): a view
  // from the head pose that sees the most of those bars (HeadPoseSeeingMost); if there is none,
  // or that view finds no handle either, *hidden says so, and the look searches the directions
  // no view saw (HiddenHandle).
  void HandleView(StepReport* step, std::string* hidden) {
    if (!tabletop_.cup_found || tabletop_.handle_status == perception::HandleStatus::kFound)
      return;
    if (!std::isfinite(tabletop_.handle_seen_direction_rad)) {
      const std::vector<double> unseen = UnseenBarDirections();
      const auto pose = HeadPoseSeeingMost(unseen);
      if (pose) {
        const perception::Tabletop t = SingleViewTabletop(*pose, step);
        if (t.table_found && t.cup_found && t.handle_status == perception::HandleStatus::kFound) {
          tabletop_ = t;
          return;
        }
      }
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "too few of its points seen to give its direction; %zu of 24 directions of "
                    "its outer bar no view saw, %s",
                    unseen.size(),
                    pose ? "and a view from the head pose that sees most of them found no handle"
                         : "and no head pose sees any of them");
      *hidden = buf;
      return;
    }
    const auto pose = HeadPoseSeeing(BarFacePoints(tabletop_.handle_seen_direction_rad));
    if (!pose) {
      char buf[160];
      std::snprintf(buf, sizeof buf,
                    "its outer bar (at %.0f deg, from the points seen) is behind the mug's body "
                    "from every head pose",
                    tabletop_.handle_seen_direction_rad * 180 / M_PI);
      *hidden = buf;
      return;
    }
    const perception::Tabletop t = SingleViewTabletop(*pose, step);
    if (t.table_found && t.cup_found && t.handle_status == perception::HandleStatus::kFound)
      tabletop_ = t;
  }
  // The directions (every 15 deg from -180 deg, rad) of the believed cup's outer handle bar
  // (BarFacePoints) that no view of the look saw clear of the body (SightClearance from each
  // view's believed camera).
  std::vector<double> UnseenBarDirections() const {
    std::vector<double> unseen;
    for (int k = 0; k < 24; ++k) {
      const double d = -M_PI + k * M_PI / 12;
      const std::vector<Eigen::Vector3d> bar = BarFacePoints(d);
      bool seen = false;
      for (const auto& X_WC : look_cameras_W_) seen = seen || SightClearance(X_WC, bar) > kSightClearanceM;
      if (!seen) unseen.push_back(d);
    }
    return unseen;
  }
  // The head pose (HeadPoseSeeing's grid) from which the most of the bars at directions_rad are
  // seen (SightClearance above kSightClearanceM); ties: the first in the grid. None sees any:
  // nullopt.
  std::optional<Eigen::Vector2d> HeadPoseSeeingMost(const std::vector<double>& directions_rad) const {
    std::vector<std::vector<Eigen::Vector3d>> bars;
    for (const double d : directions_rad) bars.push_back(BarFacePoints(d));
    std::optional<Eigen::Vector2d> best;
    int best_n = 0;
    ForEachHeadGridPose([&](const Eigen::Vector2d& pose, const Eigen::Isometry3d& X_WC) {
      int n = 0;
      for (const auto& bar : bars) n += SightClearance(X_WC, bar) > kSightClearanceM;
      if (n > best_n) best_n = n, best = pose;
    });
    return best;
  }

  void Look(StepReport* step) {
    Eigen::Vector3d centre(0.5, -0.15, 0.7);
    if (spec_.table) centre << spec_.table->cx_m, spec_.table->cy_m, spec_.table->top_z_m;
    perception::MapOptions mo;
    map_ = std::make_unique<perception::OccupancyMap>(mo);
    perception::PointFusion fusion;
    const Eigen::Vector3d offsets[] = {{-0.08, 0.0, 0}, {0.05, 0.12, 0}, {0.05, -0.12, 0}};
    for (const auto& d : offsets) LookView(centre + d, &fusion, step);
    DetectLook(fusion, step);
    perception::RgbdFrame scan_frame;
    // The camera far from the model: no table, or one the known top's height does not explain
    // (the default noise's head error puts it 2-3 cm low).
    const bool far_height = spec_.table && tabletop_.table_found &&
                            std::abs(tabletop_.table_height_m - spec_.table->top_z_m) > kFarTableHeightM;
    // After a grown fit placed on the table (PlaceFitOnTable) the head's range may not reach
    // the known table's centre (bench seed 1 task 0: the views at the pitch limit, the mug
    // outside them): no cup in the views scans too.
    const bool far = spec_.table && (!tabletop_.table_found || far_height || (fit_placed_ && !tabletop_.cup_found));
    if (far_height) {
      std::ostringstream os;
      os << "the views' table is at " << Fmt(tabletop_.table_height_m) << " m, the known top at "
         << Fmt(spec_.table->top_z_m) << " m: the camera is far from the model's; the head scans";
      arm_.AddEvent("table_scan", os.str());
    }
    if (far && ScanForTable(step, &scan_frame)) {
      // The scan's frame that shows the most table, placed on it, is the look's one view (the
      // correction depends on the head's pose at this sigma: other views are not fused with it;
      // MugViews and HandleView point the head near it through the correction and place each
      // of their frames on the table again).
      map_ = std::make_unique<perception::OccupancyMap>(mo);
      fusion = perception::PointFusion();
      look_cameras_W_.clear();
      LookViewOf(scan_frame, &fusion, step);
      DetectLook(fusion, step);
    } else if (far_height) {
      std::ostringstream os;
      os << "the views' table is at " << Fmt(tabletop_.table_height_m) << " m, the known top at "
         << Fmt(spec_.table->top_z_m) << " m (the camera far from the model's)";
      tabletop_.table_found = false;
      tabletop_.table_reason = os.str();
    }
    MugViews(step);
    std::string hidden;
    HandleView(step, &hidden);
    step->look_views = look_views_;
    step->map_cells = map_->NumOccupiedLeaves();
    arm_.AddEvent("look", std::to_string(step->map_cells) + " map cells");
    if (!tabletop_.table_found) {
      step->status = StepStatus::kPerceptionFailed;
      step->message = "no table: " + tabletop_.table_reason;
      if (scan_failed_ > 0)
        step->message += "; and no frame of a head scan of " + std::to_string(scan_failed_) +
                         " poses over the head's limits shows the table with an object on it";
      return;
    }
    if (!tabletop_.cup_found) {
      step->status = StepStatus::kPerceptionFailed;
      step->message = "no mug: " + tabletop_.cup_reason;
      return;
    }
    step->mug_found = true;
    step->mug_center_W = tabletop_.cup_center_W;
    step->handle_direction_rad = tabletop_.handle_direction_rad;
    // The cup test admits cups from min_cup_height_m (0.05 m); the handle model needs its bars'
    // room (a far-off view whose points were cropped to the known top cut a cup to that: the
    // planning world's AddMugToWorld threw). A mug AddMugToWorld refuses (ValidateMug) is
    // perception_failed, before the hidden handle's hypotheses too (they add it).
    if (const std::string bad = ValidateMug(MugWithHandleAt(0.0)); !bad.empty()) {
      step->status = StepStatus::kPerceptionFailed;
      step->message = "the mug seen is " + Fmt(tabletop_.cup_height_m) + " m tall, radius " +
                      Fmt(tabletop_.cup_radius_m) + " m: " + bad;
      return;
    }
    if (tabletop_.handle_status != perception::HandleStatus::kFound) {
      if (!hidden.empty()) {
        HiddenHandle(hidden, step);
        return;
      }
      if (std::isfinite(tabletop_.handle_seen_direction_rad)) {
        PartlySeenHandle(step);
        return;
      }
      step->status = StepStatus::kPerceptionFailed;
      step->message = "the mug's handle is not seen: " + tabletop_.handle_reason;
      return;
    }
    mug_ = PerceivedMug::FromTabletop(tabletop_);
    PlanningWorld(step);
    looked_ = true;
    step->status = StepStatus::kOk;
  }

  // ---- the look placed on the known table's outline (before a refusal) ----
  // The look keeps the model's camera at the default noise (LevelCameraOnTable), so its mug is
  // off in base_link by the head chain's error (bench seed 1 task 18: 47 mm; the camera 26 mm /
  // 0.074 rad off). Before the grasp step refuses a mug, each of the look's frames is placed on
  // the KNOWN table (perception::FitTableOutline: the top's plane and its edges give the
  // camera's tilt, height, yaw and horizontal position; task 18's views: 3.6-6.8 mm / 0.004-
  // 0.005 rad left), and the look is redone from the placed frames: the table's views fused
  // (the first kLookTableViews frames), else each later single view (MugViews, HandleView) whose
  // tabletop has the cup and its handle; the map rebuilt from them; the camera belief's
  // correction (camera_fix_) the frame's whose mug is taken (the last table view, or that single
  // view), so that later frames are placed near it and the servo view's target goes back into
  // the servo's model-camera frame by its inverse, as in the far-off mode. False (nothing
  // changed; *why says why) when the task has no table, the look ran in the far-off mode, no
  // frame registers, or the placed frames show no mug with its handle.
  static constexpr size_t kLookTableViews = 3;
  // The task's known table top (spec_.table must be set).
  perception::KnownTableTop KnownTop() const {
    const TaskTable& tb = *spec_.table;
    return perception::KnownTableTop{tb.cx_m, tb.cy_m, tb.sx_m, tb.sy_m, tb.top_z_m};
  }
  bool RegisteredLook(StepReport* step, std::string* why) {
    if (!spec_.table || camera_far_off_ || look_frames_.empty()) {
      *why = !spec_.table ? "no table in the task" : camera_far_off_ ? "the look placed the camera already"
                                                                     : "no look";
      return false;
    }
    Part part(this, step, "table_outline");
    const perception::KnownTableTop top = KnownTop();
    std::vector<std::optional<Eigen::Isometry3d>> fix(look_frames_.size());
    int placed = 0;
    for (size_t k = 0; k < look_frames_.size(); ++k) {
      const LookFrame& lf = look_frames_[k];
      const perception::TableOutlineFit fit =
          perception::FitTableOutline(lf.f.depth_m, lf.filtered, lf.f.intrinsics, lf.f.X_WC, top);
      arm_.AddEvent("table_outline", "view " + std::to_string(k) + (fit.ok ? " placed: " : " kept: ") + fit.reason);
      if (fit.ok) fix[k] = fit.fix_W, ++placed;
    }
    // Each placed frame self-filtered again at its placed pose, keeping only what both filters
    // keep: the world arm, off the model's, left pixels outside the model arm's padded
    // silhouette at the believed pose, which placed would stand in the model arm (bench seed 1
    // task 15: rightForeArm_link / map at home).
    std::vector<cv::Mat> kept(look_frames_.size());
    for (size_t k = 0; k < look_frames_.size(); ++k) {
      if (!fix[k]) continue;
      const LookFrame& lf = look_frames_[k];
      kept[k] = lf.filtered.clone();
      const cv::Mat again = self_filter_.Apply(lf.f.depth_m, lf.f.intrinsics, *fix[k] * lf.f.X_WC, lf.q);
      kept[k].setTo(0.0f, again <= 0.0f);
    }
    if (placed == 0) {
      *why = "no view of the look shows the known table's outline";
      return false;
    }
    auto points_of = [&](size_t k) {
      const LookFrame& lf = look_frames_[k];
      return perception::DepthToPoints(kept[k], lf.f.intrinsics, *fix[k] * lf.f.X_WC, 1);
    };
    auto has_handle = [](const perception::Tabletop& t) {
      return t.table_found && t.cup_found && t.handle_status == perception::HandleStatus::kFound;
    };
    perception::PointFusion fusion;
    size_t from = look_frames_.size();
    for (size_t k = 0; k < std::min(kLookTableViews, look_frames_.size()); ++k)
      if (fix[k]) fusion.Add(points_of(k)), from = k;
    perception::Tabletop t;
    if (from < look_frames_.size()) t = perception::DetectTabletop(fusion.Points());
    if (!has_handle(t)) {
      from = look_frames_.size();
      for (size_t k = kLookTableViews; k < look_frames_.size(); ++k) {
        if (!fix[k]) continue;
        const perception::Tabletop t1 = perception::DetectTabletop(points_of(k));
        if (has_handle(t1)) {
          t = t1, from = k;
          break;
        }
      }
    }
    if (!has_handle(t)) {
      *why = "the views placed on the table's outline show no mug with its handle";
      return false;
    }
    const perception::Tabletop before = tabletop_;
    tabletop_ = t;
    if (const std::string bad = ValidateMug(MugWithHandleAt(0.0)); !bad.empty()) {
      tabletop_ = before;
      *why = "the mug the placed views show: " + bad;
      return false;
    }
    auto placed_map = std::make_unique<perception::OccupancyMap>(perception::MapOptions{});
    for (size_t k = 0; k < look_frames_.size(); ++k)
      if (fix[k]) placed_map->Insert(kept[k], look_frames_[k].f.intrinsics, *fix[k] * look_frames_[k].f.X_WC);
    const PerceivedMug old = mug_;
    std::unique_ptr<perception::OccupancyMap> old_map = std::move(map_);
    const auto old_tree = planning_tree_;
    map_ = std::move(placed_map);
    mug_ = PerceivedMug::FromTabletop(tabletop_);
    planning_world_.Remove("map");
    for (const auto& name : MugObjectNames().all()) planning_world_.Remove(name);
    PlanningWorld(step);
    // The arm where it stands must be free in the placed world (the transit starts there).
    {
      collision::CollisionChecker::Context ctx = planning_checker_->MakeContext();
      const collision::CollisionResult here = planning_checker_->Check(ArmEncoders(), &ctx);
      if (here.in_collision) {
        *why = "the arm where it stands touches the placed map (" +
               planning_checker_->body_name(here.first.body_a, ctx) + " / " +
               planning_checker_->body_name(here.first.body_b, ctx) + ")";
        tabletop_ = before;
        mug_ = old;
        map_ = std::move(old_map);
        planning_world_.Remove("map");
        for (const auto& name : MugObjectNames().all()) planning_world_.Remove(name);
        planning_tree_ = old_tree;
        planning_world_.AddOcTree("map", planning_tree_);
        AddMugToWorld(mug_, &planning_world_);
        return false;
      }
    }
    camera_fix_ = *fix[from];
    std::ostringstream os;
    os << placed << " of " << look_frames_.size() << " views placed on the known table's outline; the mug from "
       << (from < kLookTableViews ? "the table's views fused" : "view " + std::to_string(from)) << ": moved "
       << 1e3 * (mug_.center_B - old.center_B).norm() << " mm, handle turned "
       << (mug_.handle_direction_rad - old.handle_direction_rad) << " rad";
    *why = os.str();
    arm_.AddEvent("registered_look", os.str());
    return true;
  }

  // The believed mug (tabletop_) with its handle's outer bar at direction_rad about +z (the
  // handle model's bar centre, perception::HandleOuterBarCenter): a hypothesis for a handle no
  // view saw.
  PerceivedMug MugWithHandleAt(double direction_rad) const {
    PerceivedMug m;
    m.center_B = tabletop_.cup_center_W;
    m.radius_m = tabletop_.cup_radius_m;
    m.height_m = tabletop_.cup_height_m;
    m.handle_direction_rad = direction_rad;
    m.handle_grasp_point_B =
        m.center_B + Eigen::AngleAxisd(direction_rad, Eigen::Vector3d::UnitZ()) *
                         perception::HandleOuterBarCenter(m.radius_m, m.height_m);
    return m;
  }
  // The grasp step's candidate search options (the same for the hidden handle's hypotheses).
  GraspOptions FinderOptions() const {
    GraspOptions go;
    go.intrinsics = assumed_;
    go.seed = spec_.seed;
    go.q_model_rest = ModelQ();
    go.body_margin_m = kBodyMarginM;
    return go;
  }

  // The handle's hypotheses at directions_rad (the believed mug with its handle there,
  // MugWithHandleAt), each searched by the grasp step's own candidates on the planning world:
  // how many have a grasp (*tried: the candidates tried over all, also the step's).
  int HypothesesWithGrasp(const std::vector<double>& directions_rad, StepReport* step, int* tried) {
    mug_ = MugWithHandleAt(directions_rad.front());
    PlanningWorld(step);
    Part part(this, step, "candidates");
    planning_checker_->SetStationaryConfiguration(ModelQ());
    GraspCandidateFinder finder(model_, FinderOptions());
    int with_grasp = 0;
    *tried = 0;
    for (const double d : directions_rad) {
      for (const auto& name : MugObjectNames().all()) planning_world_.Remove(name);
      mug_ = MugWithHandleAt(d);
      AddMugToWorld(mug_, &planning_world_);
      const auto found = finder.Find(mug_, *planning_checker_);
      *tried += found.tried;
      if (!found.candidates.empty()) ++with_grasp;
    }
    step->candidates = *tried;
    return with_grasp;
  }

  // The handle seen in part only (its points give its direction, too little of its reach or
  // height to fit it; HandleView found no view that does): the bar lies near the direction
  // its points give. Bench seed 3 task 16, seed 4 tasks 24 and 27 (the handle 43-53 deg to the
  // right of straight ahead, turned away from the head): 9 mm of reach seen, the truth has no
  // grasp (no IK solution for 77-78 of 78 candidates). The hypotheses every 15 deg within
  // kSeenHandleSpreadRad of that direction (an assumption: the error of a direction fitted to
  // part of the handle) are searched by the grasp step's candidates; none with a grasp: the task
  // is refused here (not_graspable), before any motion; otherwise the look fails
  // (perception_failed), saying how many have grasps.
  static constexpr double kSeenHandleSpreadRad = M_PI / 6;
  void PartlySeenHandle(StepReport* step) {
    const double d0 = tabletop_.handle_seen_direction_rad;
    const std::string what = "the mug's handle is not seen: " + tabletop_.handle_reason +
                             " (its points at " + Fmt(d0 * 180 / M_PI) + " deg)";
    std::vector<double> dirs;
    const int n = static_cast<int>(std::lround(kSeenHandleSpreadRad / (M_PI / 12)));
    for (int k = -n; k <= n; ++k) dirs.push_back(std::remainder(d0 + k * M_PI / 12, 2 * M_PI));
    int tried = 0;
    const int with_grasp = HypothesesWithGrasp(dirs, step, &tried);
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "%d of %zu directions within %.0f deg of them (every 15 deg) %s a collision-free "
                  "grasp (%d candidates tried)",
                  with_grasp, dirs.size(), kSeenHandleSpreadRad * 180 / M_PI,
                  with_grasp == 1 ? "has" : "have", tried);
    HypothesesVerdict(with_grasp, what + "; " + buf, step);
  }

  // The look's verdict after a hypothesis search (PartlySeenHandle, HiddenHandle): none of the
  // hypotheses has a grasp — refused (not_graspable), before any motion; some have — the look
  // failed (perception_failed). `message` says what was searched.
  static void HypothesesVerdict(int with_grasp, const std::string& message, StepReport* step) {
    step->status = with_grasp == 0 ? StepStatus::kNotGraspable : StepStatus::kPerceptionFailed;
    step->message = (with_grasp == 0 ? "not graspable: " : "") + message;
  }

  // The mug found, its handle hidden behind its body from every head pose (HandleView): the bar
  // lies at a direction none of the look's views saw. Every 15 deg over 360 deg, a direction
  // whose bar some view of the look saw (SightClearance from that view's believed camera) is
  // excluded; each remaining one is a hypothesis searched by the grasp step's own candidates
  // (GraspCandidateFinder on the planning world with the mug's handle there). None with a
  // grasp: the task is refused here (not_graspable), before any motion of the arm; otherwise
  // the look fails (perception_failed), saying how many hypotheses have grasps.
  void HiddenHandle(const std::string& hidden, StepReport* step) {
    const std::string what = "the mug's handle is hidden: " + hidden + " (" +
                             tabletop_.handle_reason + "; " + std::to_string(look_views_) +
                             " views)";
    const std::vector<double> unseen = UnseenBarDirections();
    bool hid[24] = {};
    for (const double d : unseen) hid[std::lround((d + M_PI) / (M_PI / 12))] = true;
    // The unseen directions as runs counter-clockwise from a seen one ("165..-165 deg" passes
    // through 180), in degrees.
    std::string runs;
    if (unseen.size() == 24) runs = "all";
    int start = 0;
    while (unseen.size() < 24 && hid[start]) ++start;
    for (int i = 1; i <= 24 && unseen.size() < 24; ++i) {
      const int k = (start + i) % 24;
      if (!hid[k] || hid[(k + 23) % 24]) continue;  // not the first of a run
      int e = k;
      while (hid[(e + 1) % 24]) e = (e + 1) % 24;
      char r[40];
      std::snprintf(r, sizeof r, "%s%d..%d", runs.empty() ? "" : ", ", -180 + 15 * k, -180 + 15 * e);
      runs += r;
    }
    step->status = StepStatus::kPerceptionFailed;
    if (unseen.empty()) {
      step->message = what + "; yet the views saw every direction of its bar";
      return;
    }
    int tried = 0;
    const int with_grasp = HypothesesWithGrasp(unseen, step, &tried);
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "%d of the %zu directions no view saw (every 15 deg, %s deg) %s a "
                  "collision-free grasp (%d candidates tried)",
                  with_grasp, unseen.size(), runs.c_str(), with_grasp == 1 ? "has" : "have", tried);
    HypothesesVerdict(with_grasp, what + "; " + buf, step);
  }

  // The planning world: the map without the cells of the believed mug (mug_: radius + handle +
  // 1.5 cm, from the table up to the rim + 1.5 cm), which is added as its own objects.
  void PlanningWorld(StepReport* step) {
    Part part(this, step, "planning_world");
    auto tree = std::make_shared<octomap::OcTree>(*map_->tree());
    const double r_clear = mug_.radius_m + mug_.handle_reach_m + 0.015;
    const double z0 = tabletop_.table_height_m + 0.004;
    const double z1 = mug_.center_B.z() + 0.5 * mug_.height_m + 0.015;
    std::vector<octomap::OcTreeKey> clear;
    for (auto it = tree->begin_leafs(); it != tree->end_leafs(); ++it) {
      if (!tree->isNodeOccupied(*it)) continue;
      const Eigen::Vector3d p(it.getX(), it.getY(), it.getZ());
      if (p.z() >= z0 && p.z() <= z1 && (p - mug_.center_B).head<2>().norm() <= r_clear)
        clear.push_back(it.getKey());
    }
    for (const auto& k : clear) tree->setNodeValue(k, tree->getClampingThresMinLog(), true);
    tree->updateInnerOccupancy();
    planning_tree_ = tree;
    planning_world_.AddOcTree("map", planning_tree_);
    AddMugToWorld(mug_, &planning_world_);
  }

  // ---- motion ----
  // The arm joints' outputs as the backlash observer believes them, and the bands it assumes
  // (the task's declared backlash; RecordingArm::SetBacklashModel), chain order.
  Eigen::VectorXd ArmOutputs() const {
    Eigen::VectorXd o(arm_motor_.size());
    for (size_t i = 0; i < arm_motor_.size(); ++i) o[i] = arm_.OutputEstimate(arm_motor_[i]);
    return o;
  }
  Eigen::VectorXd ArmBands() const {
    Eigen::VectorXd b(arm_motor_.size());
    for (size_t i = 0; i < arm_motor_.size(); ++i) b[i] = arm_.Band(arm_motor_[i]);
    return b;
  }
  // Executes `path` (chain configurations). compensate false: the path is the motors' (it must
  // start at the encoders). compensate true: the path is where the OUTPUTS should go, moved to
  // start at the believed outputs (BacklashCompensatedPath: take-ups at the start and at each
  // reversal, blends of at most kCompensatedBlendRad), and the look-ahead (check) judges the
  // outputs the dead-band predicts.
  static constexpr double kCompensatedBlendRad = 1e-3;
  bool ExecutePath(const std::vector<Eigen::VectorXd>& path, double max_dev, bool check,
                   StepReport* step, const std::string& what, bool compensate = false) {
    if (path.size() < 2) return true;
    Part part(this, step, "execute");
    const Eigen::VectorXd out0 = ArmOutputs(), band = ArmBands();
    std::vector<Eigen::VectorXd> motors =
        compensate ? BacklashCompensatedPath(path, ArmEncoders(), out0, band) : path;
    if (compensate) {
      // A take-up beyond a motor's limit: the path as the motors' path instead, said so.
      for (const auto& m : motors)
        for (int j = 0; j < m.size() && compensate; ++j)
          if (m[j] < chain_.lower_limits()[j] || m[j] > chain_.upper_limits()[j]) {
            arm_.AddEvent("backlash_compensation", what + ": not compensated: " +
                                                       chain_.joint_names()[j] +
                                                       "'s take-up passes its limit");
            compensate = false;
          }
      if (compensate) {
        max_dev = std::min(max_dev, kCompensatedBlendRad);
      } else {
        motors = path;
        if ((motors.front() - ArmEncoders()).cwiseAbs().maxCoeff() > 0)
          motors.insert(motors.begin(), ArmEncoders());
      }
    }
    planning::TimingOptions to;
    to.max_deviation_rad = max_dev;
    const auto timed = planning::TimeParameterize(motors, planning::ChainLimits(chain_), to);
    if (timed.status != planning::TimingStatus::kOk) {
      step->status = StepStatus::kPlanFailed;
      step->message = what + ": time parameterization: " + timed.message;
      return false;
    }
    step->trajectory_duration_s += timed.trajectory.duration_s();
    ExecutionOptions eo;
    eo.joint_names = chain_.joint_names();
    eo.checker = check ? &*planning_checker_ : nullptr;
    eo.goal_tolerance_rad = 1e-6;
    eo.tracking_tolerance_rad = 0.05;
    if (compensate) {
      eo.backlash_rad.assign(band.data(), band.data() + band.size());
      eo.output_rad = out0;
    }
    planning_checker_->SetStationaryConfiguration(ModelQ());
    // The look-ahead checks are the controller's computing; the simulated steps are not
    // (RecordingArm::Advance's ComputeClock::SimScope).
    const ExecutionReport r = ExecuteTrajectory(&arm_, timed.trajectory, eo);
    arm_.AddEvent("execute", what + ": " + ToString(r.status));
    if (r.status != ExecutionStatus::kOk) {
      step->status = StepStatus::kExecutionFailed;
      step->message = what + ": " + ToString(r.status) + " " + r.message +
                      (r.collision_bodies.empty() ? "" : " (" + r.collision_bodies + ")");
      return false;
    }
    return true;
  }

  // A planned move (a transit: to the pre-grasp, home, a pose): planned from where the outputs
  // are believed to be (the backlash observer) and executed compensated (ExecutePath), so the
  // outputs behind the dead-bands follow the planned path; outputs past a joint's limit (by at
  // most half its band): from the encoders, uncompensated. With RunOptions::transit_padding_m
  // and nothing held, it is planned over the padded table top (PlanPadded).
  // With `in` (a world holding everything the planning world holds: BoundGuardChecker): planned
  // in that world alone, never padded nor unpadded.
  bool PlanAndExecute(const planning::Goal& goal, StepReport* step, const std::string& what,
                      collision::CollisionChecker* in = nullptr) {
    std::optional<Part> part(std::in_place, this, step, "plan");
    planning_checker_->SetStationaryConfiguration(ModelQ());
    if (in) in->SetStationaryConfiguration(ModelQ());
    planning::Planner planner(in ? *in : *planning_checker_);
    planning::PlanOptions po;
    po.time_limit_s = opt_.plan_time_limit_s;
    po.simplify_time_s = opt_.plan_simplify_time_s;
    po.seed = spec_.seed;
    po.escape_max_m = 0.03;
    // The transits as planned before session 11 (OMPL's rounds, always the planner): the grasp
    // is sensitive to the transit's exact path (README, Planning).
    po.simplifier = planning::Simplifier::kOmplRounds;
    po.direct_first = false;
    Eigen::VectorXd start = ArmOutputs();
    bool compensate = true;
    for (int j = 0; j < start.size() && compensate; ++j)
      if (start[j] < chain_.lower_limits()[j] || start[j] > chain_.upper_limits()[j]) {
        arm_.AddEvent("backlash_compensation", what + ": not compensated: " +
                                                   chain_.joint_names()[j] +
                                                   "'s believed output is past its limit");
        start = ArmEncoders();
        compensate = false;
      }
    planning::PlanResult r;
    const bool padded = in == nullptr && held_.empty() && opt_.transit_padding_m > 0 &&
                        PlanPadded(start, goal, po, what, &r);
    if (in == nullptr && !padded && held_.empty() && opt_.transit_padding_m > 0) ++step->unpadded_plans;
    if (!padded) r = planner.Plan(start, goal, po);
    part.reset();
    ++step->plans;
    step->plan_status = planning::ToString(r.status);
    step->planning_time_s += r.total_time_s;
    step->joint_path_length_rad += r.joint_path_length_rad;
    step->hand_path_length_m += r.hand_path_length_m;
    step->goal_samples_tried += r.goal_samples_tried;
    step->goal_samples_valid += r.goal_samples_valid;
    {
      // The budgets, which a normal plan does not reach (a reached one is said: the path then
      // depends on the machine's speed).
      std::ostringstream os;
      os << what << ": " << planning::ToString(r.status) << " (planner " << r.planning_time_s
         << " s of " << po.time_limit_s << ", simplification " << r.simplify_time_s << " s of "
         << po.simplify_time_s << ")";
      if (r.simplify_time_s >= po.simplify_time_s) os << "; the simplification's budget ran out";
      arm_.AddEvent("plan", os.str());
    }
    if (r.status != planning::PlanStatus::kSolved) {
      step->status = StepStatus::kPlanFailed;
      step->message = what + ": " + planning::ToString(r.status) + ": " + r.message;
      return false;
    }
    if (transit_veto_) {
      const std::string why = transit_veto_(r, padded || in != nullptr);
      if (!why.empty()) {
        if (in == nullptr && !padded && held_.empty() && opt_.transit_padding_m > 0)
          --step->unpadded_plans;
        arm_.AddEvent("observe_first", what + ": the plan is not used: " + why);
        transit_vetoed_ = true;
        step->status = StepStatus::kPlanFailed;
        step->message = what + ": " + why;
        return false;
      }
    }
    return ExecutePath(r.path, 0.05, padded || in != nullptr || r.escape_m == 0, step, what,
                       compensate);
  }

  // The transit's worlds: the planning world and a guard box `table_guard` over the perceived
  // table, from the top of the map's cells within 2 cm of the table's height (Look) and over
  // their extent. Guard 0 (solid): the seen top as a solid from its cells' top raised by the
  // padding (RunOptions::transit_padding_m) down to the floor (z = 0 of base_link, where the
  // task's table stands), its extent widened by the padding on every side: the camera sees the
  // top's surface, never the slab under it, its legs or exactly where its edges are (the map's
  // cells stopped 20 mm short of the true edge in bench seed 1 task 35), so a path kept above
  // the seen surface only could still rise past the edge through the unseen slab (it did: seed
  // 1 task 35, seed 2 tasks 18 and 30, the hand from below the top at home up past the table's
  // near corner; transit_test). Guard 1 (shell): the padding-thick 5 cm shell over the cells'
  // extent only (the guard before; a stray cell at the table's height near the robot can put
  // the arm's home inside the solid: seed 1 task 4). A path free of either is free of the
  // planning world too (each holds everything the planning world holds).
  // The perceived table's cells (the map's occupied cells within 2 cm of the table's height,
  // Look): their extent in x, y and their top (m, base frame). False without a table.
  bool TableCells(Eigen::Vector2d* lo_out, Eigen::Vector2d* hi_out, double* z_cells_out) const {
    if (!tabletop_.table_found || !planning_tree_) return false;
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector2d hi = -lo;
    double z_cells = -std::numeric_limits<double>::infinity();  // the table cells' top
    for (auto it = planning_tree_->begin_leafs(); it != planning_tree_->end_leafs(); ++it) {
      if (!planning_tree_->isNodeOccupied(*it)) continue;
      if (std::abs(it.getZ() - tabletop_.table_height_m) > 0.02) continue;
      const double h = 0.5 * it.getSize();
      lo = lo.cwiseMin(Eigen::Vector2d(it.getX() - h, it.getY() - h));
      hi = hi.cwiseMax(Eigen::Vector2d(it.getX() + h, it.getY() + h));
      z_cells = std::max(z_cells, it.getZ() + h);
    }
    if (!(lo.x() < hi.x() && lo.y() < hi.y())) return false;
    *lo_out = lo;
    *hi_out = hi;
    *z_cells_out = z_cells;
    return true;
  }
  collision::CollisionChecker* TransitChecker(int guard) {
    if (transit_checker_[guard]) return &*transit_checker_[guard];
    Eigen::Vector2d lo, hi;
    double z_cells;
    if (!TableCells(&lo, &hi, &z_cells)) return nullptr;
    const double pad = opt_.transit_padding_m;
    const double z_top = z_cells + pad;
    double z_low = z_top - 0.05;
    if (guard == 0) {
      lo -= Eigen::Vector2d::Constant(pad);
      hi += Eigen::Vector2d::Constant(pad);
      z_low = std::min(0.0, z_low);
    }
    collision::World& w = transit_world_[guard];
    w = planning_world_;
    AddSlab(&w, "table_guard", lo, hi, z_low, z_top);
    transit_checker_[guard].emplace(model_, geometry_, acm_, &w, CheckerOpts());
    std::ostringstream os;
    os << "table_guard (" << (guard == 0 ? "solid" : "shell") << "): x " << lo.x() << " .. "
       << hi.x() << " m, y " << lo.y() << " .. " << hi.y() << " m, z " << z_low << " .. " << z_top
       << " m (the table cells' top " << z_cells << " m)";
    arm_.AddEvent("plan_padding", os.str());
    return &*transit_checker_[guard];
  }
  // A transit plan in a transit world (TransitChecker): the solid guard's, else the shell's.
  // False (an "plan_padding" event says why, and the step counts it in unpadded_plans) when
  // there is no table to guard or no plan is found in either (the start or the goal inside the
  // guard, no path); the caller then plans in the planning world.
  bool PlanPadded(const Eigen::VectorXd& start, const planning::Goal& goal,
                  const planning::PlanOptions& po, const std::string& what,
                  planning::PlanResult* out) {
    std::ostringstream os;
    os << what << ": the table top padded " << 1e3 * opt_.transit_padding_m << " mm: ";
    bool ok = false;
    for (int guard = 0; guard < 2 && !ok; ++guard) {
      os << (guard == 0 ? "solid guard: " : "; shell guard: ");
      collision::CollisionChecker* checker = TransitChecker(guard);
      if (checker == nullptr) {
        os << "no table in the map";
        break;
      }
      checker->SetStationaryConfiguration(ModelQ());
      const planning::PlanResult r = planning::Planner(*checker).Plan(start, goal, po);
      ok = r.status == planning::PlanStatus::kSolved;
      if (ok) {
        os << "solved";
        *out = r;
      } else {
        os << planning::ToString(r.status) << ": " << r.message;
      }
    }
    if (!ok) os << " (planned unpadded)";
    arm_.AddEvent("plan_padding", os.str());
    return ok;
  }

  // The world for a move made before the camera has seen the hand (ObserveFirst's leg to a
  // raised observation pose): the planning world and a guard `table_bound` over the perceived
  // table, its cells' extent (TableCells) widened by `bound_m` on the far side and both lateral
  // sides (not toward the robot: below), from 5 mm under the cells' top to `bound_m` over it:
  // the arm's error bound (ArmErrorBoundM) kept from the table's top and edges, which the 15 mm padding is not (bench
  // seed 1 task 4: the world's hand 36 mm under the model's crossed the table's side edge on
  // the way to the observation pose, 430 states hand_tag2_plate / table_top). Not down to the
  // floor: the hand starts under the table (home). Built once per planning world and bound (a
  // call with another bound builds it again: each candidate's bound at its own observation
  // pose); null without a table.
  // With the transit guard `guard` too (TransitChecker: 0 solid, 1 shell; the solid one keeps
  // the hand from rising past the near edge through the unseen slab: bench seed 2 task 30).
  collision::CollisionChecker* BoundGuardChecker(double bound_m, int guard) {
    if (bound_checker_[guard] && bound_checker_m_[guard] == bound_m) return &*bound_checker_[guard];
    Eigen::Vector2d lo, hi;
    double z_cells;
    if (!TableCells(&lo, &hi, &z_cells) || TransitChecker(guard) == nullptr) return nullptr;
    // The near side (toward the robot, -x of base_link) is not widened (only the solid transit
    // guard's padding, TransitChecker guard 0, reaches past it): the arm's upper links stand
    // there at home.
    lo -= Eigen::Vector2d(0.0, bound_m);
    hi += Eigen::Vector2d::Constant(bound_m);
    const double z_low = z_cells - 0.005, z_top = z_cells + bound_m;
    if (guard == 1) bound_ctx_.reset();  // made from the shell guard's checker (ObserveRaised)
    bound_checker_[guard].reset();
    collision::World& w = bound_world_by_guard_[guard];
    w = transit_world_[guard];
    AddSlab(&w, "table_bound", lo, hi, z_low, z_top);
    bound_checker_[guard].emplace(model_, geometry_, acm_, &w, CheckerOpts());
    bound_checker_m_[guard] = bound_m;
    std::ostringstream os;
    os << "table_bound: x " << lo.x() << " .. " << hi.x() << " m, y " << lo.y() << " .. " << hi.y()
       << " m, z " << z_low << " .. " << z_top << " m (the arm's error bound " << 1e3 * bound_m
       << " mm)";
    arm_.AddEvent("observe_first", os.str());
    return &*bound_checker_[guard];
  }

  // Moves to arm configuration q (a short joint move, no planner), checked against the map.
  bool MoveTo(const Eigen::VectorXd& q, StepReport* step, const std::string& what, bool check) {
    return ExecutePath({ArmEncoders(), q}, 0.0, check, step, what);
  }

  // ---- visual servo ----
  // The grasp frame observed through the hand's tag (controller side: model camera pose from
  // the head encoders, assumed intrinsics, the model's tag-to-grasp transform).
  bool Observe(Eigen::Isometry3d* X_WG_obs, perception::RgbdFrame* frame_out,
               perception::TagDetection* det_out) {
    const Eigen::VectorXd q = ModelQ();
    PointHead(ModelLink(q, kTagLink).translation());
    perception::RgbdFrame f = Capture();
    const auto dets = tags_.Detect(f.color_bgr, f.intrinsics);
    // The hand's tag seen best: its detected square covers the most pixels.
    const perception::TagDetection* best = nullptr;
    const char* best_link = nullptr;
    double best_area = -1.0;
    for (const auto& d : dets) {
      for (const HandTag& t : kHandTags) {
        if (d.id != t.id) continue;
        const Eigen::Vector2d a = d.corners_px[2] - d.corners_px[0], b = d.corners_px[3] - d.corners_px[1];
        const double area = 0.5 * std::abs(a.x() * b.y() - a.y() * b.x());
        if (area > best_area) {
          best_area = area;
          best = &d;
          best_link = t.link;
        }
      }
    }
    if (best != nullptr) {
      const Eigen::VectorXd qm = ModelQ();
      const Eigen::Isometry3d X_TG = ModelLink(qm, best_link).inverse() * ModelLink(qm, kGraspLink);
      *X_WG_obs = f.X_WC * best->X_CT * X_TG;
      if (frame_out) *frame_out = f;
      if (det_out) *det_out = *best;
      return true;
    }
    if (frame_out) *frame_out = f;
    return false;
  }

  // The handle re-measured in the servo's own view, before the arm moves (at the pre-grasp the
  // hand hides the handle: 9-13 mm of its height seen in the default task): the head pointed
  // between the tag at candidate g's pre-grasp (the model's FK times the learned D) and the
  // believed handle, one frame, self-filtered at the encoders, DetectTabletop on it. Found (the same mug, within 3 cm of the look's): the
  // view's head encoders h0 and the rigid correction C from the look's mug to this view's (the
  // handle's outer bar at the grasp height, turned by the handle direction). Both servos then
  // aim at C X_BG* and observe the tag from h0: hand and handle measured by one camera at one
  // head pose, so the model's error of the camera pose (head transforms, mounting) cancels in
  // their difference (visual_servo.h, SERVO ERROR). Not found: no view; the servos aim at the
  // look's target and point the head at the hand (an event says why).
  void MeasureServoView(const GraspCandidate& g) {
    Eigen::VectorXd q_pre = ModelQ();
    for (size_t i = 0; i < model_q_.size(); ++i) q_pre[model_q_[i]] = g.q_pregrasp[i];
    const Eigen::Vector3d p_tag = servo_state_.D * ModelLink(q_pre, kTagLink).translation();
    const Eigen::Vector2d h = HeadPoseAt(0.5 * (p_tag + mug_.BarAxisPoint_B()));
    MeasureServoViewFrom(h, "servo_view");
  }
  // The servo view measured from head pose h (yaw, pitch; rad) with the arm where it stands
  // (self-filtered at its encoders): servo_view_ set when the handle is found, reset otherwise;
  // the event `event` says which. MeasureServoView's pose, or the fallback's (ServoViewFallback).
  // True when found.
  bool MeasureServoViewFrom(const Eigen::Vector2d& h, const std::string& event) {
    servo_view_.reset();
    MoveHead(h.x(), h.y());
    const perception::RgbdFrame f = Capture();
    const Eigen::VectorXd q = ModelQ();
    const cv::Mat depth = self_filter_.Apply(f.depth_m, f.intrinsics, f.X_WC, q);
    const perception::Tabletop tt =
        perception::DetectTabletop(perception::DepthToPoints(depth, f.intrinsics, f.X_WC, 1));
    std::string why;
    if (!tt.table_found) why = "no table: " + tt.table_reason;
    else if (!tt.cup_found) why = "no mug: " + tt.cup_reason;
    else if (tt.handle_status != perception::HandleStatus::kFound) why = "no handle: " + tt.handle_reason;
    std::ostringstream os;
    if (why.empty()) {
      const PerceivedMug m2 = PerceivedMug::FromTabletop(tt);
      const double moved = (m2.center_B - mug_.center_B).head<2>().norm();
      if (moved > 0.03) {
        os << "the mug found is " << 1e3 * moved << " mm from the look's";
        why = os.str();
      } else {
        auto frame_of = [](const PerceivedMug& m, double z) {
          Eigen::Vector3d p = m.BarAxisPoint_B();
          p.z() = z;
          return Eigen::Isometry3d(Eigen::Translation3d(p) *
                                   Eigen::AngleAxisd(m.handle_direction_rad, Eigen::Vector3d::UnitZ()));
        };
        // The grasp height from the mug's known handle model on the view's table, not from the
        // handle points' seen extent (from above the top bar is seen and the bottom bar's
        // underside is not: that midpoint was 4.4 mm high in the default task; the table's mean
        // height instead of the plane under the bar left it 4.25 mm low there; this: 0.01 mm).
        // The table plane n.p = offset under the bar (the view's own plane: its height at the
        // mug, not its points' mean height, which a tilt of the model's camera pose shifts).
        const Eigen::Vector3d bar = m2.BarAxisPoint_B();
        const double z_table = (tt.offset_m - tt.normal_W.x() * bar.x() - tt.normal_W.y() * bar.y()) /
                               tt.normal_W.z();
        // The mug's known model (the task file's mug, perception's: 0.10 m tall, the handle 20 mm
        // over its base to 15 mm under its rim; the default task's view measures it 0.10002 m).
        const PerceivedMug known;
        const double z_model = z_table + 0.5 * (known.height_m + known.handle_bottom_above_base_m -
                                                known.handle_top_below_rim_m);
        ServoView v;
        v.head_q = HeadEncoders();
        // In the servo's frame: the servo observes the tag through the model's camera, and this
        // frame's belief is camera_fix_ times it (identity unless the look placed the camera on
        // the table: far-off mode), so the target goes back by camera_fix_^-1.
        v.C = camera_fix_.inverse() * frame_of(m2, z_model) *
              frame_of(mug_, mug_.BarAxisPoint_B().z()).inverse();
        servo_view_ = v;
        os << "handle re-measured: bar moved " << 1e3 * (v.C * mug_.BarAxisPoint_B() - mug_.BarAxisPoint_B()).norm()
           << " mm, turned " << AngleOf(v.C.linear()) << " rad; grasp height " << z_model
           << " m from the table and the handle model (the table under the bar at " << z_table
           << " m, its points' mean " << tt.table_height_m << " m, the mug " << m2.height_m
           << " m tall; the handle points' extent: " << m2.BarAxisPoint_B().z() << " m)";
      }
    }
    arm_.AddEvent(event, why.empty() ? os.str() : "not used: " + why);
    return why.empty();
  }

  // Is the believed mug whole in the image from head pose h (yaw, pitch; rad; the model's camera
  // at the encoders' arm, the assumed intrinsics): its rim and base circles (8 points each) and
  // the handle's bar at least kServoViewMugMarginPx inside the image's edges, 0.1 m or more in
  // front of the camera.
  bool MugInImage(const Eigen::Vector2d& h) const {
    std::vector<Eigen::Vector3d> pts = {mug_.BarAxisPoint_B()};
    for (int k = 0; k < 8; ++k) {
      const double a = k * M_PI / 4;
      for (const double dz : {-0.5, 0.5})
        pts.push_back(mug_.center_B + Eigen::Vector3d(mug_.radius_m * std::cos(a),
                                                      mug_.radius_m * std::sin(a), dz * mug_.height_m));
    }
    Eigen::VectorXd q = ModelQ();
    q[head_q_[0]] = h.x();
    q[head_q_[1]] = h.y();
    const Eigen::Isometry3d X_CW = (camera_fix_ * ModelLink(q, kCameraLink)).inverse();
    const double mg = kServoViewMugMarginPx;
    for (const Eigen::Vector3d& p : pts) {
      const Eigen::Vector3d p_C = X_CW * p;
      if (p_C.z() < 0.1) return false;
      const Eigen::Vector2d px = assumed_.Project(p_C);
      if (!(px.x() >= mg && px.y() >= mg && px.x() <= assumed_.width - 1 - mg &&
            px.y() <= assumed_.height - 1 - mg))
        return false;
    }
    return true;
  }

  // The fallback view's head pose (yaw, pitch; rad) with the arm where it stands: the first
  // pose of a kServoViewGridRad grid over the head's limits, nearest the failed view's h_first
  // first, from which the model (GraspCandidateFinder::ViewFrom at the encoders) predicts the
  // tag the servo last saw with its white margin (kServoViewSquareM) inside the image, unhidden
  // and at most 60 deg from the ray (stage 4's rules), no robot surface in front of its plane
  // within kServoViewOccluderPx of that square, and the believed mug whole in the image
  // (MugInImage); none: the pose the servo last saw the tag from, if the mug is whole in the
  // image there. *what says which (or why none).
  std::optional<Eigen::Vector2d> FallbackViewHead(const Eigen::Vector2d& h_first, const GraspOptions& go,
                                                  std::string* what) {
    GraspCandidateFinder finder(model_, go);
    const Eigen::VectorXd q_arm = ArmEncoders();
    const auto& hm = world_->head_motors();
    std::vector<Eigen::Vector2d> grid;
    for (double y = hm[0].min_position_rad; y <= hm[0].max_position_rad + 1e-9; y += kServoViewGridRad)
      for (double p = hm[1].min_position_rad; p <= hm[1].max_position_rad + 1e-9; p += kServoViewGridRad)
        grid.emplace_back(std::min(y, hm[0].max_position_rad), std::min(p, hm[1].max_position_rad));
    std::stable_sort(grid.begin(), grid.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return (a - h_first).squaredNorm() < (b - h_first).squaredNorm();
    });
    int tried = 0;
    const std::string tag = std::to_string(kHandTags[last_servo_tag_].id);
    for (const Eigen::Vector2d& h : grid) {
      if ((h - h_first).norm() < 1e-9 || !MugInImage(h)) continue;
      ++tried;
      const GraspCandidate v = finder.ViewFrom(q_arm, h, last_servo_tag_, kServoViewSquareM, kServoViewRingPx);
      if (finder.TagVisible(v) && v.occluder_px >= kServoViewOccluderPx) {
        *what = "head (" + Fmt(h.x()) + ", " + Fmt(h.y()) + "): the model sees tag " + tag +
                " clear of the robot (the nearest occluder " + Fmt(v.occluder_px) + " px away, " +
                Fmt(v.visible_fraction) + " unhidden) and the mug whole, pose " + std::to_string(tried) +
                " of the grid tried";
        return h;
      }
    }
    const Eigen::Vector2d& hs = *last_servo_seen_q_;
    const std::string at = "head (" + Fmt(hs.x()) + ", " + Fmt(hs.y()) + ")";
    if (MugInImage(hs)) {
      *what = at + ", where the servo saw tag " + tag + " (no pose of " + std::to_string(tried) +
              " with the mug whole in the image sees it clear of the robot in the model)";
      return hs;
    }
    *what = "no head pose of " + std::to_string(tried) + " with the mug whole in the image sees tag " +
            tag + " clear of the robot in the model, and from " + at +
            ", where the servo saw it, the believed mug is not whole in the image";
    return std::nullopt;
  }

  // The servo view's fallback, issue 10's "a lost tag handled (move the head, retry, report)":
  // the servo at candidate g's pre-grasp ended out_of_target_view (converged as seen from a head
  // pose its search found, while the view's own pose never saw the tag, so the camera errors
  // did not cancel). Bench seed 1 task 35 and seed 2 task 12: the view's pose, pointed between
  // the tag and the handle, lay past the head's limits at (1, 1), where the world's right
  // shoulder hid the plate's white margin (task 35) or a third of the tag (task 12); the model
  // had the shoulder 11 / 1.5 px from the square. Then, once per grasp step: the view is
  // measured again (MeasureServoViewFrom) from FallbackViewHead's pose, the arm standing at the
  // pre-grasp; found, the servo at the pre-grasp runs again from that view with the corrections
  // left (at least one). A failed fallback leaves the step's status and message as the first
  // servo left them and the first view in place (the next candidate then servos from it; only
  // the head has moved); every outcome is a `servo_view_fallback` event. A task whose first
  // servo does not end out_of_target_view takes none of this (bench seeds 1 and 2: every other
  // task's steps and events the same as without it).
  bool ServoViewFallback(const GraspCandidate& g, const GraspOptions& go, StepReport* step,
                         int* corrections_left) {
    if (last_servo_status_ != ServoStatus::kOutOfTargetView || !servo_view_ || view_fallback_used_)
      return false;
    view_fallback_used_ = true;
    const ServoView first = *servo_view_;
    const StepStatus status = step->status;
    const std::string message = step->message;
    auto give_up = [&](const std::string& why) {
      servo_view_ = first;
      step->status = status;
      step->message = message;
      arm_.AddEvent("servo_view_fallback", why + "; the step fails as the first view left it");
      return false;
    };
    if (!last_servo_seen_q_ || last_servo_tag_ < 0) return give_up("no head pose saw the tag");
    std::string chose;
    const std::optional<Eigen::Vector2d> hv = FallbackViewHead(first.head_q, go, &chose);
    if (!hv) return give_up(chose);
    const Eigen::Vector2d h = *hv;
    const std::string at = "head (" + Fmt(h.x()) + ", " + Fmt(h.y()) + ")";
    arm_.AddEvent("servo_view_fallback", chose);
    if (!MeasureServoViewFrom(h, "servo_view_fallback"))
      return give_up("the view from " + at + " did not re-measure the handle");
    arm_.AddEvent("servo_view_fallback", "the view of head (" + Fmt(first.head_q.x()) + ", " +
                                             Fmt(first.head_q.y()) + ") never saw the tag: re-measured from " +
                                             at + "; the servo at the pre-grasp again");
    step->status = StepStatus::kNotRun;
    step->message.clear();
    *corrections_left = std::max(1, *corrections_left);
    if (Servo(g.X_BGpre, step, "servo at the pre-grasp (the fallback view)", corrections_left, 0.005,
              0.05, go.pregrasp_distance_m))
      return true;
    const std::string second = step->message;
    give_up("the servo from the fallback view of " + at + " failed: " + second);
    step->message = message + "; the fallback view of " + at + ": " + second;
    return false;
  }

  // The body pairs (lower index first) of the planning world touching at q: every contact the
  // check reports, or its first one when it lists none. `contacts` is scratch space. Shared by
  // the servo's motion and correction checks.
  void TouchingPairs(const Eigen::VectorXd& q, collision::CollisionChecker::Context* ctx,
                     std::vector<collision::Contact>* contacts,
                     std::vector<std::pair<int, int>>* out) const {
    contacts->clear();
    const collision::CollisionResult r =
        planning_checker_->Check(q, ctx, collision::CheckScope::kAll, contacts);
    out->clear();
    if (!r.in_collision) return;
    if (contacts->empty()) contacts->push_back(r.first);
    for (const auto& c : *contacts)
      out->emplace_back(std::min(c.body_a, c.body_b), std::max(c.body_a, c.body_b));
  }

  // Is the straight arm motion qa -> qb free in the planning world? States every 1 mm of
  // displacement bound (CollisionChecker::DisplacementBound); a contact present at qa already
  // (the fingers on the believed handle at the grasp) may persist, any other fails it.
  bool ServoMotionValid(const Eigen::VectorXd& qa, const Eigen::VectorXd& qb) {
    if (!servo_ctx_) servo_ctx_.emplace(planning_checker_->MakeContext());
    collision::CollisionChecker::Context& ctx = *servo_ctx_;
    std::vector<collision::Contact> contacts;
    auto pairs_at = [&](const Eigen::VectorXd& q, std::vector<std::pair<int, int>>* out) {
      TouchingPairs(q, &ctx, &contacts, out);
    };
    std::vector<std::pair<int, int>> at_start, now;
    pairs_at(qa, &at_start);
    const double bound = planning_checker_->DisplacementBound(qa, qb, &ctx);
    const int steps = std::max(1, static_cast<int>(std::ceil(bound / 0.001)));
    for (int k = 1; k <= steps; ++k) {
      pairs_at(qa + (qb - qa) * (static_cast<double>(k) / steps), &now);
      for (const auto& p : now)
        if (std::find(at_start.begin(), at_start.end(), p) == at_start.end()) return false;
    }
    // And the arm's links above the wrist keep their margin from the robot's own body.
    return BodyMarginMoveValid(qa, qb);
  }

  // Does the straight arm motion qa -> qb keep the arm's links above the wrist kBodyMarginM
  // from the robot's own fixed body (or, nearer at qa already, come no nearer)? The model in
  // the planning checker, by conservative advancement: from a state at distance d the next is
  // (d - margin) / B of the way on (B the move's displacement bound: no point moves farther),
  // at least 1 mm of B.
  bool BodyMarginMoveValid(const Eigen::VectorXd& qa, const Eigen::VectorXd& qb) {
    if (!servo_ctx_) servo_ctx_.emplace(planning_checker_->MakeContext());
    collision::CollisionChecker::Context& ctx = *servo_ctx_;
    const double bound = planning_checker_->DisplacementBound(qa, qb, &ctx);
    const double d0 = ArmBodyDistance(qa, &ctx);
    const double least = std::min(kBodyMarginM, d0 - 1e-6);
    if (!(bound > 0) || d0 - bound >= least) return true;
    double t = 0, d = d0;
    while (t < 1) {
      t = std::min(1.0, t + std::max(d - least, 0.001) / bound);
      d = ArmBodyDistance(qa + (qb - qa) * t, &ctx);
      if (d < least) {
        ++servo_body_margin_refusals_;
        return false;
      }
    }
    return true;
  }

  // The body indices in the planning checker of the arm's links above the wrist and of the
  // robot's own fixed body: the candidate search's lists (FinderOptions: GraspOptions::
  // margin_links, robot_body_links), one source for both margins. The robot's bodies are fixed
  // by the model: found once.
  void FindArmBodyPairs(const collision::CollisionChecker::Context& ctx) {
    if (!arm_body_links_.empty()) return;
    const GraspOptions go = FinderOptions();
    for (int b = 0; b < planning_checker_->num_bodies(ctx); ++b) {
      const std::string& nm = planning_checker_->body_name(b, ctx);
      for (const std::string& a : go.margin_links)
        if (nm == a) arm_body_links_.push_back(b);
      for (const std::string& f : go.robot_body_links)
        if (nm == f) fixed_body_links_.push_back(b);
    }
  }
  // The least distance (m, the model) between those links at the state of ctx's last Check.
  double ArmBodyDistanceAtLastCheck(collision::CollisionChecker::Context* ctx) {
    FindArmBodyPairs(*ctx);
    double least = std::numeric_limits<double>::infinity();
    for (int a : arm_body_links_)
      for (int f : fixed_body_links_) least = std::min(least, planning_checker_->PairDistance(a, f, ctx));
    return least;
  }
  double ArmBodyDistance(const Eigen::VectorXd& q, collision::CollisionChecker::Context* ctx) {
    planning_checker_->Check(q, ctx, collision::CheckScope::kAll, nullptr);
    return ArmBodyDistanceAtLastCheck(ctx);
  }

  // Servo the grasp frame onto `target` (VisualServo, visual_servo.h): with a servo view
  // (MeasureServoView, before the first motion of the grasp) the pre-grasp and grasp servos aim
  // at that view's correction of `target` and observe from its head pose; after the lift (and
  // without a view) the servo points the head at the hand. The overshoot against backlash is checked against the planning world
  // (ServoMotionValid). Fails only when the tag is lost, a corrected target has no IK
  // solution, a correction's move would collide, or the observed error is still above
  // `safe_m` / `safe_rad` (what the next move can tolerate) when the corrections run out.
  //
  // The gears' side (ServoTarget::approach_dir): with then_approach_m > 0 (the servo at the
  // pre-grasp, the tool-axis approach of that length along +z follows) every joint arrives from
  // the side the approach then turns it (the model's tool-axis line from IK(target)), so the
  // approach keeps the dead-bands where the servo's last observation found them and the learned
  // correction still holds at the grasp. The next servo (then_approach_m = 0: at the grasp)
  // keeps those sides, and needs no settle move when the last servo ended settled and every
  // joint has since moved only toward its side (net, from the encoders).
  bool Servo(const Eigen::Isometry3d& target, StepReport* step, const std::string& what,
             int* corrections_left, double safe_m, double safe_rad, double then_approach_m = 0,
             const Eigen::VectorXd* approach_sides = nullptr) {
    const bool lifting = !held_.empty();
    ServoOptions so;
    so.camera = assumed_;
    so.max_corrections = std::max(1, *corrections_left);
    so.backlash_rad = spec_.assumed_backlash_rad.value_or(DefaultBacklash());
    // The runner's servos keep every correction through the IK (a refusal is kIkFailed): with
    // the Jacobian steps after a refusal, TransitObserveFirst.BenchSeed3Task8 (observe-first
    // on) touched the mug (30 states rightFinger2_link / cup_body; main: 0). Not yet understood.
    so.jacobian_steps = false;
    std::optional<Part> part(std::in_place, this, step, "servo");
    bool arm_settled = false;
    if (!lifting && then_approach_m > 0 && approach_sides != nullptr) {
      servo_dir_ = *approach_sides;
    } else if (!lifting && then_approach_m > 0) {
      servo_dir_ = Eigen::VectorXd::Ones(chain_.num_joints());
      const ik::IkResult at = ik_.Solve(ik::IkTarget::Pose6D(target), ArmEncoders());
      if (at.converged()) {
        const planning::CartesianResult line = planning::PlanToolAxisMove(
            chain_, at.q, Eigen::Vector3d::UnitZ(), then_approach_m, 0.005, 0.1, nullptr);
        if (line.status == planning::CartesianStatus::kOk && line.waypoints.size() >= 2) {
          const Eigen::VectorXd d = line.waypoints.back() - line.waypoints.front();
          for (int j = 0; j < d.size(); ++j) servo_dir_[j] = d[j] < 0 ? -1.0 : 1.0;
        }
      }
    } else if (!lifting && servo_dir_.size() == chain_.num_joints() && servo_settled_) {
      // A joint the motion since the last servo turned against its side by d (the approach's
      // line, planned at the believed outputs, is not monotonic in every joint: bench seed 2 task
      // 8's last 20 mm turned rightForeArm -0.0077 rad and rightWrist1 -0.0187 rad against
      // theirs): by at least the bound on its true band (overshoot_band_factor x the assumed
      // band) it now sits on the other side (its side is flipped); by less, its output may be
      // anywhere in the gap, so its motor goes back by |d| toward its side, which puts the gears
      // and the output back where that servo left them whatever the true band (a motor moved
      // back and forth by the same amount along one side ends on it). Then the gears are known.
      const Eigen::VectorXd moved = ArmEncoders() - servo_end_q_;
      arm_settled = true;
      for (int j = 0; j < moved.size(); ++j)
        arm_settled = arm_settled && servo_dir_[j] * moved[j] >= -1e-9;
    }
    planning_checker_->SetStationaryConfiguration(ModelQ());
    so.motion_valid = [this](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
      return ServoMotionValid(a, b);
    };
    // Every direct move (no overshoot leg left) keeps the arm's margin from the robot's own
    // body, which no perception error places (bench seed 3 task 26: a correction's IK answer 3.2
    // m of displacement bound away swung rightShoulder3 through the chest screen, on the model
    // too; 1180 colliding states).
    so.direct_move_valid = [this](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
      return BodyMarginMoveValid(a, b);
    };
    // One servo per max_corrections, reused: its construction (model copy, IK solver, the tag
    // detector's decode table) is not repeated at every call. Its options are otherwise the
    // same at every call (motion_valid captures only the runner).
    auto it = servos_.find(so.max_corrections);
    if (it == servos_.end()) it = servos_.emplace(so.max_corrections, VisualServo(model_, so)).first;
    VisualServo& servo = it->second;
    ServoTarget t;
    t.X_WG = target;
    if (!lifting && servo_view_) {
      t.X_WG = servo_view_->C * target;
      t.head_q = servo_view_->head_q;
    }
    if (!lifting) t.approach_dir = servo_dir_;
    t.arm_settled = arm_settled;
    const int body_refusals0 = servo_body_margin_refusals_;
    const ServoResult r = servo.Run(&io_, t, &servo_state_);
    if (servo_body_margin_refusals_ > body_refusals0)
      arm_.AddEvent("servo_body_margin",
                    what + ": " + std::to_string(servo_body_margin_refusals_ - body_refusals0) +
                        " move(s) refused: the arm within " + Fmt(1e3 * kBodyMarginM) +
                        " mm of the robot's own body (model)");
    last_servo_status_ = r.status;
    last_servo_seen_q_.reset();  // the head encoders of the servo's last sighting of a tag
    last_servo_tag_ = -1;
    for (const auto& c : r.corrections)
      if (c.tag_id >= 0) {
        last_servo_seen_q_ = c.head_q;
        for (int k = 0; k < 2; ++k)
          if (kHandTags[k].id == c.tag_id) last_servo_tag_ = k;
      }
    servo_settled_ = r.settled;
    servo_end_q_ = ArmEncoders();
    // The servo's own belief of the gears at its end: a joint whose overshoot was refused may
    // have changed side (its dir_final), and its band may have been re-estimated.
    if (!lifting && r.dir_final.size() == chain_.num_joints()) {
      servo_dir_ = r.dir_final;
      servo_out_ = r.out_final;
    } else {
      servo_out_.resize(0);
    }
    part.reset();
    double ik_s = r.learned_move_ik_s, detect_s = 0;
    for (const auto& c : r.corrections) ik_s += c.ik_s, detect_s += c.detect_s;
    AddPart(step, "servo.ik", ik_s);
    AddPart(step, "servo.detect", detect_s);
    servo_aim_ = t.X_WG;
    servo_aim_head_q_ = t.head_q ? *t.head_q : look_head_q_;
    if (r.overshoots_dropped > 0)
      arm_.AddEvent("servo_overshoot", what + ": " + std::to_string(r.overshoots_dropped) +
                                           " joint overshoot(s) dropped: the motion check rejected them");
    *corrections_left -= r.correction_moves;
    // The issue's count is per target (the servo at the grasp's, below); both are reported.
    (then_approach_m > 0 ? step->corrections_pregrasp : step->corrections) += r.correction_moves;
    step->servo_moves += r.moves;
    {
      std::ostringstream os;
      os << what << ": " << r.correction_moves << " correction(s), " << r.moves << " move(s)"
         << (r.settle_move ? " (a settle move first)" : "")
         << (r.learned_move ? " (the learned move first)" : "")
         << (arm_settled ? "; the gears known settled" : "") << "; ended "
         << (r.settled ? "settled" : "not settled");
      for (const auto& c : r.corrections)
        if (c.ik_partial)
          os << "; a move to an IK answer " << 1e3 * c.ik_error_m << " mm / " << c.ik_error_rad
             << " rad from its aim";
      arm_.AddEvent("servo_moves", os.str());
    }
    for (const auto& c : r.corrections) {
      std::ostringstream os;
      os << what << ": observed " << 1e3 * c.observed_error_m << " mm / " << c.observed_error_rad
         << " rad";
      if (c.tag_id >= 0)
        os << " (tag " << c.tag_id << " from head (" << Fmt(c.head_q.x()) << ", " << Fmt(c.head_q.y())
           << ")" << (c.from_target_view ? ", the target's view" : "")
           << (c.head_searched ? ", found by the head search" : "") << ")";
      else
        os << " (no tag seen in " << c.captures << " frames)";
      arm_.AddEvent("servo_correction", os.str());
    }
    if (!r.corrections.empty()) {
      step->observed_error_m = r.corrections.back().observed_error_m;
      step->observed_error_rad = r.corrections.back().observed_error_rad;
    }
    // The picture: the tag as the head camera sees it now.
    Eigen::Isometry3d O;
    perception::RgbdFrame f;
    perception::TagDetection det;
    part.emplace(this, step, "servo_picture");
    if (Observe(&O, &f, &det)) {
      servo_frame_ = f;
      servo_det_ = det;
      have_servo_frame_ = true;
      picture_X_WG_ = O;
      picture_q_ = ArmEncoders();
    }
    part.reset();
    step->servo_converged = r.status == ServoStatus::kConverged;
    if (step->servo_converged) return true;
    // With the sides held (the grasp) a refused move ends the servo where it stands, as a
    // step that reaches no nearer does (kMaxCorrections): both accepted within safe_*.
    if (r.status == ServoStatus::kMaxCorrections &&
        step->observed_error_m <= safe_m &&
        step->observed_error_rad <= safe_rad)
      return true;
    step->status = StepStatus::kServoFailed;
    std::ostringstream os;
    os << what << ": " << ToString(r.status) << " after " << r.moves << " moves (observed "
       << 1e3 * step->observed_error_m << " mm / " << step->observed_error_rad << " rad) "
       << r.message;
    step->message = os.str();
    return false;
  }

  // The tool-axis approach after the servo at the pre-grasp: planned along the model's +z from
  // the OUTPUTS the servo believes at its end (where the observed discrepancy D was measured),
  // not from the encoders (the motors stand half a band off each output: the model's tool axis
  // there is turned by the bands' rotation, 0.02-0.03 rad, and the line ended 8.6 mm off the
  // grasp in bench seed 1 task 16), then moved onto the motors by the constant offset of the
  // gears (every joint keeps its side along the line, so each output follows its motor by it).
  // Without a servo belief, or when the offset path passes a joint limit: from the encoders.
  // `axis_G` (tool frame): the line's direction, the tool's +z unless given.
  planning::CartesianResult PlanApproach(const GraspOptions& go, double length_m = -1,
                                         const Eigen::Vector3d& axis_G = Eigen::Vector3d::UnitZ()) {
    if (length_m < 0) length_m = go.pregrasp_distance_m;
    const Eigen::VectorXd enc = ArmEncoders();
    if (servo_out_.size() == enc.size()) {
      planning::CartesianResult c = planning::PlanToolAxisMove(
          chain_, servo_out_, axis_G, length_m, go.approach_step_m, go.max_joint_jump_rad, nullptr);
      if (c.status == planning::CartesianStatus::kOk) {
        const Eigen::VectorXd offset = enc - servo_out_;
        bool within = true;
        for (auto& w : c.waypoints) {
          w += offset;
          within = within && (w.array() >= chain_.lower_limits().array()).all() &&
                   (w.array() <= chain_.upper_limits().array()).all();
        }
        if (within) return c;
        arm_.AddEvent("approach_plan", "the approach at the believed outputs moved onto the motors "
                                       "passes a joint limit: planned from the encoders");
      }
    }
    return planning::PlanToolAxisMove(chain_, enc, axis_G, length_m, go.approach_step_m,
                                      go.max_joint_jump_rad, nullptr);
  }

  // The transit's first observation (RunOptions::transit_observe_backoff_m): while no servo has
  // observed the hand in this task, the transit goes to an observation pose (g's pre-grasp
  // moved back along the approach axis by the back-off, the model's tool-axis retreat from
  // q_pregrasp checked in the planning world), the servo converges there on the pre-grasp's
  // target moved back so (the camera measures the hand: D, the thesis's E_c; the gears' sides
  // those of the whole line to the grasp), and the hand goes on to the pre-grasp along the
  // tool-axis line planned from that servo's belief (PlanApproach), each of its steps checked in
  // the planning world (ServoMotionValid). So the last leg toward the mug is made with the
  // model corrected by what the camera has seen, not by the model alone (the world's hand stood
  // 64.5 / 89.5 mm from the model's at bench seed 3 task 8's / seed 4 task 23's pre-grasp, and
  // the transits touched the mug). The observation pose is first raised clear of the table by
  // the arm's error bound (ObserveRaised); this pose, 60 mm behind the pre-grasp, is the fallback
  // when that cannot be planned. 1: the arm is at the pre-grasp; 0: not tried or given up
  // before reaching the pre-grasp without a failed execution (an "observe_first" event says
  // why; the caller plans to the pre-grasp from where the arm stands); -1: an execution failed
  // (step's status and message).
  int ObserveFirst(const GraspCandidate& g, const GraspOptions& go, StepReport* step) {
    double back = opt_.transit_observe_backoff_m;
    if (!(back > 0) || servo_state_.targets_served > 0 || g.q_pregrasp.size() != chain_.num_joints())
      return 0;
    planning_checker_->SetStationaryConfiguration(ModelQ());
    std::optional<Part> part(std::in_place, this, step, "plan");
    const planning::CartesianResult retreat =
        planning::PlanToolAxisMove(chain_, g.q_pregrasp, Eigen::Vector3d::UnitZ(), -back,
                                   go.approach_step_m, go.max_joint_jump_rad, &*planning_checker_);
    part.reset();
    // A retreat that stops part way (a joint limit, a contact) serves when it reached half the
    // back-off (bench seed 3 task 8: the shoulders' limits at 55 of 60 mm).
    if (retreat.status != planning::CartesianStatus::kOk &&
        std::abs(retreat.distance_done_m) >= 0.5 * back && retreat.waypoints.size() >= 2) {
      arm_.AddEvent("observe_first", std::string("the retreat from the pre-grasp stops at ") +
                                         Fmt(1e3 * std::abs(retreat.distance_done_m)) + " mm: " +
                                         planning::ToString(retreat.status) + ": " + retreat.message);
      back = std::abs(retreat.distance_done_m);
    } else if (retreat.status != planning::CartesianStatus::kOk || retreat.waypoints.size() < 2) {
      arm_.AddEvent("observe_first", std::string("no retreat line from the pre-grasp: ") +
                                         planning::ToString(retreat.status) + ": " + retreat.message);
      return 0;
    }
    const StepStatus status0 = step->status;
    const int raised = ObserveRaised(g, go, retreat.waypoints.back(), step);
    if (raised != 0) return raised;
    if (servo_state_.targets_served > 0) return 0;  // the hand seen: planned as observed
    if (!PlanAndExecute(planning::Goal::Configuration(retreat.waypoints.back()), step,
                        "to the observation pose")) {
      if (step->status == StepStatus::kExecutionFailed) return -1;
      arm_.AddEvent("observe_first", "to the observation pose: " + step->message);
      step->status = status0;
      step->message.clear();
      return 0;
    }
    part.reset();
    return ServoThenLine(g.X_BGpre * Eigen::Translation3d(0, 0, -back), "observation pose",
                         back + go.pregrasp_distance_m, nullptr, back, Eigen::Vector3d::UnitZ(), go,
                         status0, step);
  }

  // At an observation pose (ObserveFirst, ObserveRaised): the servo onto X_obs (its gears' sides
  // from a model line of then_approach_m, or `sides`), then the line of length_m along axis_G
  // (tool frame) from that servo's belief to the pre-grasp (PlanApproach), each step checked in
  // the planning world, executed. 1: at the pre-grasp; 0: given up (an "observe_first" event
  // says why, step's status back to status0); -1: an execution failed.
  int ServoThenLine(const Eigen::Isometry3d& X_obs, const std::string& pose, double then_approach_m,
                    const Eigen::VectorXd* sides, double length_m, const Eigen::Vector3d& axis_G,
                    const GraspOptions& go, StepStatus status0, StepReport* step) {
    int corrections_left = opt_.max_corrections;
    if (!Servo(X_obs, step, "servo at the " + pose, &corrections_left, 0.005, 0.05, then_approach_m,
               sides)) {
      if (step->status == StepStatus::kExecutionFailed) return -1;
      arm_.AddEvent("observe_first", "servo at the " + pose + ": " + step->message);
      step->status = status0;
      step->message.clear();
      return 0;
    }
    std::optional<Part> part(std::in_place, this, step, "approach_plan");
    const planning::CartesianResult line = PlanApproach(go, length_m, axis_G);
    bool free = line.status == planning::CartesianStatus::kOk && line.waypoints.size() >= 2;
    for (size_t k = 1; free && k < line.waypoints.size(); ++k)
      free = ServoMotionValid(line.waypoints[k - 1], line.waypoints[k]);
    part.reset();
    if (!free) {
      arm_.AddEvent("observe_first",
                    line.status != planning::CartesianStatus::kOk
                        ? std::string("the line to the pre-grasp: ") + planning::ToString(line.status) +
                              ": " + line.message
                        : std::string("the line to the pre-grasp is not free in the planning world"));
      return 0;
    }
    if (!ExecutePath(line.waypoints, 1e-3, false, step, "to the pre-grasp (from the " + pose + ")"))
      return -1;
    return 1;
  }

  // ObserveFirst's raised observation pose: from q_back (the pre-grasp moved back along the
  // approach axis) up along the base's +z until the model's hand is clear of BoundGuardChecker's
  // guard (the arm's error bound at q_back over and around the perceived table), at most
  // kObserveRiseMaxM; the move there planned in that guard's world and not used when it passes
  // the perceived mug nearer than the bound (MugVeto); the servo there with the gears' sides of
  // the whole way to the grasp; then the straight line from that servo's belief down to the
  // pre-grasp (PlanApproach along it), each step checked in the planning world. The one
  // uncorrected move then keeps the noise model's bound from the table and the mug (the
  // observation pose 60 mm behind the pre-grasp is 50-60 mm over the table: bench seed 1 task
  // 4's move there, 15 mm over the padded table on the model, touched it in the world: 430
  // states). 1: at the pre-grasp; 0: not used (an "observe_first" event says why), the arm
  // where it was or at the raised pose without a failed execution; -1: an execution failed.
  static constexpr double kObserveRiseMaxM = 0.20;
  int ObserveRaised(const GraspCandidate& g, const GraspOptions& go, const Eigen::VectorXd& q_back,
                    StepReport* step) {
    const double bound = ArmErrorBoundM(q_back);
    collision::CollisionChecker* guard = BoundGuardChecker(bound, 1);
    if (guard == nullptr) {
      arm_.AddEvent("observe_first", "no raised observation pose: no table in the map");
      return 0;
    }
    guard->SetStationaryConfiguration(ModelQ());
    std::optional<Part> part(std::in_place, this, step, "plan");
    const Eigen::Vector3d up_G = chain_.TipPose(q_back).linear().transpose() * Eigen::Vector3d::UnitZ();
    const planning::CartesianResult rise = planning::PlanToolAxisMove(
        chain_, q_back, up_G, kObserveRiseMaxM, go.approach_step_m, go.max_joint_jump_rad, nullptr);
    if (!bound_ctx_) bound_ctx_.emplace(guard->MakeContext());
    const Eigen::VectorXd* q_obs = nullptr;
    for (const auto& w : rise.waypoints)
      if (!guard->Check(w, &*bound_ctx_).in_collision) {
        q_obs = &w;
        break;
      }
    part.reset();
    if (q_obs == nullptr) {
      arm_.AddEvent("observe_first", "no raised observation pose: the rise from behind the pre-grasp (" +
                                         std::string(planning::ToString(rise.status)) + ", " +
                                         Fmt(1e3 * std::abs(rise.distance_done_m)) +
                                         " mm) stays within the table's bound guard");
      return 0;
    }
    const StepStatus status0 = step->status;
    const Eigen::Vector3d offset_B =
        chain_.TipPose(*q_obs).translation() - chain_.TipPose(g.q_pregrasp).translation();
    {
      const std::function<std::string(const planning::PlanResult&, bool)> outer = transit_veto_;
      const bool vetoed0 = transit_vetoed_;
      transit_veto_ = [this](const planning::PlanResult& r, bool) { return MugVeto(r); };
      transit_vetoed_ = false;
      // The solid guard's world first, then the shell's (as PlanPadded).
      collision::CollisionChecker* solid = BoundGuardChecker(bound, 0);
      bool moved = solid != nullptr && PlanAndExecute(planning::Goal::Configuration(*q_obs), step,
                                                      "to the raised observation pose", solid);
      if (!moved && step->status != StepStatus::kExecutionFailed && !transit_vetoed_) {
        step->status = status0;
        step->message.clear();
        moved = PlanAndExecute(planning::Goal::Configuration(*q_obs), step,
                               "to the raised observation pose", guard);
      }
      if (!moved && step->status != StepStatus::kExecutionFailed && !transit_vetoed_) {
        step->status = status0;
        step->message.clear();
        moved = PlanAndExecute(planning::Goal::Configuration(*q_obs), step,
                               "to the raised observation pose (padded)");
      }
      transit_veto_ = outer;
      transit_vetoed_ = vetoed0;
      if (!moved) {
        if (step->status == StepStatus::kExecutionFailed) return -1;
        arm_.AddEvent("observe_first", "to the raised observation pose: " + step->message);
        step->status = status0;
        step->message.clear();
        return 0;
      }
    }
    // The gears' sides: the model's net turn from the raised pose to the grasp (the line to the
    // pre-grasp, then the approach).
    Eigen::VectorXd d = g.q_pregrasp - *q_obs;
    const planning::CartesianResult to_grasp =
        planning::PlanToolAxisMove(chain_, g.q_pregrasp, Eigen::Vector3d::UnitZ(),
                                   go.pregrasp_distance_m, 0.005, 0.1, nullptr);
    if (to_grasp.status == planning::CartesianStatus::kOk && !to_grasp.waypoints.empty())
      d = to_grasp.waypoints.back() - *q_obs;
    const Eigen::VectorXd sides = ApproachSides(d, Eigen::VectorXd::Ones(d.size()));
    Eigen::Isometry3d X_obs = g.X_BGpre;
    X_obs.translation() += offset_B;
    return ServoThenLine(X_obs, "raised observation pose", offset_B.norm() + go.pregrasp_distance_m,
                         &sides, offset_B.norm(),
                         g.X_BGpre.linear().transpose() * (-offset_B.normalized()), go, status0, step);
  }

  // The transit veto's mug rule (TryReachPregrasp, ObserveRaised): why plan r is not used (it
  // passes the perceived mug nearer than the arm's error bound at some state, PathMugClearance),
  // or "" (a "transit_mug" event gives the figures).
  std::string MugVeto(const planning::PlanResult& r) {
    double end = 0;
    MugMargin m;
    const double least = PathMugClearance(r.path, &end, &m);
    std::ostringstream os;
    os << "it passes the perceived mug at " << 1e3 * least << " mm (" << 1e3 * end
       << " mm at its end); nearest the arm's error bound at " << 1e3 * m.clearance_m
       << " mm for a bound of " << 1e3 * m.bound_m << " mm";
    arm_.AddEvent("transit_mug", os.str());
    return m.clearance_m < m.bound_m ? os.str() : "";
  }

  // The least distance (m, the planning world's model) from the arm's bodies from the forearm
  // down to the perceived mug (its body and handle boxes) along the joint path `path` (states
  // every 10 mm of displacement bound, those with the grasp frame within 0.35 m of the mug's
  // centre), and at its last state (*at_end); +inf without a mug.
  // With `margin`: the state (of those measured) whose clearance less ArmErrorBoundM is least,
  // its clearance and bound.
  struct MugMargin {
    double clearance_m, bound_m;
  };
  double PathMugClearance(const std::vector<Eigen::VectorXd>& path, double* at_end,
                          MugMargin* margin = nullptr) {
    if (!servo_ctx_) servo_ctx_.emplace(planning_checker_->MakeContext());
    collision::CollisionChecker::Context& ctx = *servo_ctx_;
    std::vector<int> mug;
    const MugObjectNames names;
    for (int b = 0; b < planning_checker_->num_bodies(ctx); ++b)
      for (const auto& nm : names.all())
        if (planning_checker_->body_name(b, ctx) == nm) mug.push_back(b);
    // The arm's bodies from the forearm down (the hand, its fingers and tag plates): the robot's
    // bodies come first, then the world's objects.
    std::vector<int> hand;
    const int robot =
        planning_checker_->num_bodies(ctx) - static_cast<int>(planning_world_.objects().size());
    for (int b = 0; b < robot; ++b) {
      const std::string& nm = planning_checker_->body_name(b, ctx);
      if (nm == "rightForeArm_link" || nm.rfind("rightWrist", 0) == 0 ||
          nm.rfind("rightFinger", 0) == 0 || nm.rfind("hand_tag", 0) == 0 || nm == "ThandMesh2_pre")
        hand.push_back(b);
    }
    // A state whose grasp frame is farther than kFarM from the mug's centre is not measured (the
    // hand's bodies reach less than 0.2 m from it; the least is then above kFarM - 0.2 m).
    constexpr double kFarM = 0.35;
    auto at = [&](const Eigen::VectorXd& q) {
      if ((chain_.TipPose(q).translation() - mug_.center_B).norm() > kFarM)
        return std::numeric_limits<double>::infinity();
      planning_checker_->Check(q, &ctx, collision::CheckScope::kAll, nullptr);
      double d = std::numeric_limits<double>::infinity();
      for (int b : hand)
        for (int m : mug) d = std::min(d, planning_checker_->PairDistance(b, m, &ctx));
      return d;
    };
    double least = std::numeric_limits<double>::infinity();
    *at_end = least;
    if (margin) *margin = {least, 0.0};
    if (mug.empty() || path.empty()) return least;
    auto visit = [&](const Eigen::VectorXd& q) {
      const double d = at(q);
      least = std::min(least, d);
      if (margin && std::isfinite(d)) {
        const double b = ArmErrorBoundM(q);
        if (d - b < margin->clearance_m - margin->bound_m) *margin = {d, b};
      }
      return d;
    };
    visit(path.front());
    double end = least;
    for (size_t k = 1; k < path.size(); ++k) {
      const double bound = planning_checker_->DisplacementBound(path[k - 1], path[k], &ctx);
      const int steps = std::max(1, static_cast<int>(std::ceil(bound / 0.01)));
      for (int i = 1; i <= steps; ++i)
        end = visit(path[k - 1] + (path[k] - path[k - 1]) * (double(i) / steps));
    }
    *at_end = end;
    return least;
  }

  // The noise model's bound (m) on how far the world's hand stands from the model's, relative
  // to the perceived mug, before any observation, at arm configuration q (ArmErrorBoundM,
  // grasp_task.h): the task's declared sigma (a world URDF declares none: the play alone), the
  // controller's assumed bands, the look's head pose.
  double ArmErrorBoundM(const Eigen::VectorXd& q) const {
    const bool perturb = spec_.world == WorldSource::kPerturb;
    return executor::ArmErrorBoundM(model_, chain_, q, ArmBands(), head_chain_, look_head_q_,
                                    mug_.center_B, perturb ? spec_.sigma_t_m : 0.0,
                                    perturb ? spec_.sigma_r_rad : 0.0, spec_.sigma_at);
  }

  // Plans to g's pre-grasp, servos there and plans the tool-axis approach from the servoed
  // configuration (into *cart). False with step's status and message on the first failure.
  bool TryReachPregrasp(const GraspCandidate& g, const GraspOptions& go, StepReport* step,
                        planning::CartesianResult* cart) {
    // 1. plan to the pre-grasp. While no servo has observed the hand in this task, a plan that
    // is unpadded (the pre-grasp within the table's padding: bench seed 4 task 21's world hand
    // then touched the table) or that passes the perceived mug nearer than
    // the arm's error bound there (ArmErrorBoundM, the noise model's: the world's hand is off
    // the model's by tens of mm there: bench seed 3 task 8, seed 4 task 23) is not used: the transit goes
    // through an observation pose instead (ObserveFirst), then, if that is given up, as planned
    // again.
    const StepStatus status0 = step->status;
    const planning::Goal to_pre = planning::Goal::Configuration(g.q_pregrasp);
    transit_vetoed_ = false;
    if (opt_.transit_observe_backoff_m > 0 && servo_state_.targets_served == 0)
      transit_veto_ = [this](const planning::PlanResult& r, bool padded) -> std::string {
        if (!padded && opt_.transit_padding_m > 0) return "planned unpadded";
        return MugVeto(r);
      };
    const bool planned = PlanAndExecute(to_pre, step, "to the pre-grasp");
    transit_veto_ = nullptr;
    if (!planned && !transit_vetoed_) return false;
    if (!planned) {
      step->status = status0;
      step->message.clear();
      const int first = ObserveFirst(g, go, step);
      if (first < 0) return false;
      if (first == 0 && !PlanAndExecute(to_pre, step, "to the pre-grasp")) return false;
    }
    // 2. servo at the pre-grasp.
    // The pre-grasp servo may end within 5 mm / 0.05 rad (the approach then starts there with
    // the fingers' 7 mm of clearance each side of the bar); the grasp's own servo follows.
    int corrections_left = opt_.max_corrections;
    if (!Servo(g.X_BGpre, step, "servo at the pre-grasp", &corrections_left, 0.005, 0.05,
               go.pregrasp_distance_m) &&
        !ServoViewFallback(g, go, step, &corrections_left))
      return false;
    // 3. approach along +z with the learned correction.
    std::optional<Part> part(std::in_place, this, step, "approach_plan");
    *cart = PlanApproach(go);
    part.reset();
    // The sides the servo chose came from the model's line at IK(target); the approach planned
    // from the servoed configuration (the learned correction applied: a different configuration
    // when the model's error is large) may turn a joint the other way (bench seed 2 task 8:
    // rightWrist2 -0.027 rad against its side), which leaves its gears off their side at the
    // grasp: the servo there then settles them with overshoots the fingers around the handle
    // refuse, and a joint turned through its dead-band instead moved the hand by the true
    // band's difference into the mug. Such a joint: the servo again at the pre-grasp, every
    // joint from the side the planned approach turns it, then the approach planned again.
    if (cart->status == planning::CartesianStatus::kOk && cart->waypoints.size() >= 2 &&
        corrections_left > 0) {
      const Eigen::VectorXd d = cart->waypoints.back() - cart->waypoints.front();
      const std::vector<int> against = AgainstSides(d, servo_dir_);
      if (!against.empty()) {
        std::ostringstream os;
        os << "the approach from the servoed configuration turns";
        for (int j : against) os << " " << chain_.joint_names()[j] << " (" << d[j] << " rad)";
        os << " against the side the servo left; the servo again with the approach's sides";
        arm_.AddEvent("approach_sides", os.str());
        const Eigen::VectorXd sides = ApproachSides(d, servo_dir_);
        if (!Servo(g.X_BGpre, step, "servo at the pre-grasp (the approach's sides)",
                   &corrections_left, 0.005, 0.05, go.pregrasp_distance_m, &sides))
          return false;
        part.emplace(this, step, "approach_plan");
        *cart = PlanApproach(go);
        part.reset();
      }
    }
    if (cart->status != planning::CartesianStatus::kOk) {
      step->status = StepStatus::kApproachFailed;
      step->message = std::string("approach: ") + planning::ToString(cart->status) + ": " +
                      cart->message;
      return false;
    }
    return true;
  }

  // ---- grasp ----
  void Grasp(const TaskCommand& c, StepReport* step) {
    std::optional<Part> part(std::in_place, this, step, "candidates");
    const GraspOptions go = FinderOptions();
    planning_checker_->SetStationaryConfiguration(ModelQ());
    GraspCandidateFinder finder(model_, go);
    auto found = finder.Find(mug_, *planning_checker_);
    // The arm's own body (bench seed 4 task 2): the search's body margin (FinderOptions), in
    // every search, the one on the look placed on the table's outline too.
    part.reset();
    // Before a refusal: the look placed on the known table's outline, and searched again there.
    std::string registered;
    if (found.status == GraspStatus::kNotGraspable && opt_.refusal_table_outline &&
        RegisteredLook(step, &registered)) {
      part.emplace(this, step, "candidates");
      planning_checker_->SetStationaryConfiguration(ModelQ());
      const auto again = finder.Find(mug_, *planning_checker_);
      part.reset();
      arm_.AddEvent("grasp_candidates", "on the look placed on the table's outline: " +
                                            std::to_string(again.candidates.size()) + " of " +
                                            std::to_string(again.tried));
      if (again.status == GraspStatus::kNotGraspable)
        found.message += "; and on the look placed on the known table's outline (" + registered + "): " + again.message;
      else
        found = again;
    } else if (found.status == GraspStatus::kNotGraspable && opt_.refusal_table_outline) {
      found.message += "; the look not placed on the table's outline: " + registered;
    }
    step->candidates = found.tried;
    step->candidates_feasible = static_cast<int>(found.candidates.size());
    if (found.status != GraspStatus::kOk) {
      step->status = found.status == GraspStatus::kNotGraspable ? StepStatus::kNotGraspable
                                                                : StepStatus::kInvalidInput;
      step->message = found.message;
      return;
    }
    std::string which;
    for (const GraspCandidate& gc : found.candidates)
      which += (which.empty() ? " (index " : ", ") + std::to_string(gc.index);
    arm_.AddEvent("grasp_candidates", std::to_string(found.candidates.size()) + " of " +
                                          std::to_string(found.tried) + which + ")");
    MeasureServoView(found.candidates.front());  // h-truth: the servos' view, before any motion
    view_fallback_used_ = false;
    // Candidates in score order: one that fails before the fingers reach the handle (the plan
    // to its pre-grasp, the servo there, or the tool-axis approach from the servoed
    // configuration, e.g. into a joint limit) gives way to the next; the step reports them all.
    // An execution failure ends the step.
    const GraspCandidate* chosen = nullptr;
    planning::CartesianResult cart;
    std::string failures;
    for (size_t i = 0; i < found.candidates.size() && chosen == nullptr; ++i) {
      const GraspCandidate& gi = found.candidates[i];
      step->status = StepStatus::kNotRun;
      if (TryReachPregrasp(gi, go, step, &cart)) {
        step->message.clear();  // the earlier candidates' failures are in the events
        chosen = &gi;
        break;
      }
      failures += (failures.empty() ? "" : "; ") + std::string("candidate ") +
                  std::to_string(gi.index) + ": " + step->message;
      arm_.AddEvent("grasp_candidate_failed", std::to_string(gi.index) + ": " + step->message);
      // An execution that stopped (tracking, a predicted collision) ends the step.
      if (step->status == StepStatus::kExecutionFailed) break;
    }
    if (chosen == nullptr) {
      step->message = std::to_string(found.candidates.size()) + " candidate(s) failed: " + failures;
      return;
    }
    const GraspCandidate& g = *chosen;
    arm_.AllowHandle(c.object);  // the audit: the fingers may touch the handle from now on
    arm_.AddEvent("handle_allowed", c.object + "_handle: the fingers may touch it (the approach)");
    // Not compensated (s6-transit measured it): the servo at the grasp starts from the
    // encoder-to-output offsets the pre-grasp servo left (every joint arriving from its
    // approach side), which its correction D holds; a compensated approach flips the offset of
    // each joint it reverses.
    int corrections_left = opt_.max_corrections;
    if (!ExecutePath(cart.waypoints, 1e-3, false, step, "approach")) return;
    // 5. servo at the grasp (what the backlash of the approach left).
    if (!Servo(g.X_BG, step, "servo at the grasp", &corrections_left, 0.004, 0.05)) return;
    grasp_target_ = servo_aim_;  // g.X_BG, re-measured in the servo's view when it could be
    // Truth for the report (visual_servo.h, SERVO ERROR): the true grasp frame against the
    // place the camera measured the aim at, the WORLD camera at the aim's head pose h0 (the
    // servo's view, or the look's last view when the view could not re-measure the handle).
    const Eigen::Isometry3d X_true = world_->TrueLinkPose(kGraspLink);
    const ik::KinematicChain world_head(world_->world_model(), "base_link", kCameraLink);
    const Eigen::Isometry3d X_aim_true = TrueTargetPose(
        servo_aim_, head_chain_.TipPose(servo_aim_head_q_), world_head.TipPose(servo_aim_head_q_));
    const PoseError es = ServoErrorOf(X_true, X_aim_true);
    step->servo_error_m = es.m;
    step->servo_error_rad = es.rad;
    const Eigen::Isometry3d X_bar = world_->TrueHandleBarPose(c.object);
    step->grasp_error_m = (X_true.translation() - X_bar.translation()).norm();
    {
      // The comparison session 4 reported: the true grasp frame against the aim's numbers in
      // the MODEL's base frame (camera-model error included).
      const PoseError em = ServoErrorOf(X_true, servo_aim_);
      std::ostringstream os;
      os << "servo error " << 1e3 * es.m << " mm / " << es.rad << " rad (true aim, head "
         << servo_aim_head_q_.transpose() << "); vs the model-frame aim " << 1e3 * em.m
         << " mm / " << em.rad << " rad; grasp error " << 1e3 * step->grasp_error_m
         << " mm; the aim's true place vs the true handle "
         << 1e3 * (X_aim_true.translation() - X_bar.translation()).norm() << " mm (in W: "
         << 1e3 * (X_aim_true.translation() - X_bar.translation()).transpose() << " mm)";
      arm_.AddEvent("truth", os.str());
    }
    // 5. close the fingers until contact (simulated), then verify from the encoders.
    part.emplace(this, step, "close_fingers");
    CloseFingers(c.object, step);
    part.reset();
    if (step->status != StepStatus::kNotRun) return;
    arm_.Hold(c.object);
    held_ = c.object;
    // The planning world: the believed mug goes with the hand.
    const Eigen::Isometry3d X_WG = chain_.TipPose(ArmEncoders());
    for (const auto& name : MugObjectNames().all()) {
      const Eigen::Isometry3d X_WO = planning_world_.object(name).X_PO;
      planning_world_.Attach(name, kGraspLink, X_WG.inverse() * X_WO,
                             {"rightFinger1_link", "rightFinger2_link", "rightWrist2_link"});
    }
    arm_.AddEvent("grasp", c.object);
    step->status = StepStatus::kOk;
  }

  void CloseFingers(const std::string& mug, StepReport* step) {
    const FingerCloseResult r = [&] {
      const ComputeClock::SimScope sim(&clock_);  // the simulated stall, from the truth
      return CloseSimulatedFingers(world_.get(), &arm_, world_geometry_, acm_, mug + "_handle");
    }();
    step->fingers_on_handle = r.fingers_on_handle;  // truth (the report's sim field)
    std::ostringstream os;
    os << std::setprecision(3) << "fingers at " << r.q1_rad << " / " << r.q2_rad << " rad on '"
       << r.on1 << "' / '" << r.on2 << "'";
    arm_.AddEvent("close", os.str());
    step->status = r.status;
    step->message = r.message;
  }

  // How fast joint j's turn the way `sign` raises the believed mug's bottom rim, m per rad: the
  // least over the whole rim (BottomRimLeastRise) of the grasp frame's twist (model Jacobian J
  // at the tip `tip`) moving a point p at v + w x (p - tip).
  double RimRise(const ik::Matrix6Xd& J, const Eigen::Vector3d& tip, int j, double sign) const {
    return BottomRimLeastRise(mug_, sign * J.col(j).head<3>(), sign * J.col(j).tail<3>(), tip);
  }

  // Moves each arm motor (chain order) with dir[i] != 0 across its dead-band to the dir[i] side,
  // at 0.2 rad/s, the fingers and other motors held. A motor already there (its believed output
  // at out - dir b / 2) does not move. One that must reverse crosses the band by an amount that
  // does not depend on knowing the TRUE band (the bench draws 0.5-1.5 x the assumed b): when
  // its turn the lift's way raises every point of the mug's bottom rim (RimRise, the model's
  // Jacobian at the encoders), by the bound the servo assumes on the true band
  // (overshoot_band_factor x b: its output then moves the lift's way by the bound less the
  // true band, raising the mug); else by what keeps its output still whatever the true band
  // (StillCrossing: half the assumed band, the least true band, from a motor that reversed;
  // less from one part way across its gap; during the lift it lags by the true band less that
  // while the others move, and its lag, against a turn that lowers the rim, lowers nothing). Crossing the assumed band
  // itself (as before) pushed or held such a joint by the band's error: bench seed 1 task 10
  // (1.14 x b) dipped the mug 1.12 mm into the table. A crossing past a joint's limit is made
  // by the assumed band; past the limit still, the step fails (kPlanFailed) before any motion.
  // How far (rad) arm motor i may turn the way `dir` without moving its output, whatever the
  // true band (at least half the assumed b: the bench draws 0.5-1.5 of it), from its last run
  // since it reversed (RecordingArm::RunDirection / RunLength): half the band from a motor
  // that last ran the other way by half the band or more (the whole true gap is ahead of
  // it); from one that last ran the other way by less, that run (its gears may have been
  // engaged the lift's way before it); from one that already runs that way, half the band
  // less that run (none past it: its gears may be engaged already). A motor that had run that
  // way part of its gap and was crossed by half the band more moved its output by up to the
  // rest and the mug with it (bench seed 2 task 18 with the transit observed first:
  // rightShoulder1 ran +0.037 rad, crossed +0.030 for a band of 0.059, its output moved +0.026
  // and the mug went 9.1 mm into the table; task 15: rightShoulder2, 2.0 mm).
  double StillCrossing(int i, double dir) const {
    const double half = 0.5 * arm_.Band(i), run = arm_.RunLength(i), rd = arm_.RunDirection(i);
    if (rd == dir) return std::max(0.0, half - run);
    if (rd == -dir) return std::min(half, run);
    return half;
  }

  bool TakeUpBacklash(const Eigen::VectorXd& dir, StepReport* step) {
    std::vector<MotorState> s;
    Eigen::VectorXd target, speed;
    HoldEveryMotor(arm_, &s, &target, &speed);
    const Eigen::VectorXd q = ArmEncoders();
    ik::ChainWorkspace ws = chain_.MakeWorkspace();
    ik::Matrix6Xd J(6, q.size());
    chain_.ForwardKinematics(q, &ws);
    chain_.Jacobian(ws, &J);
    const Eigen::Vector3d tip = ws.X_RT.translation();
    const double factor = ServoOptions().overshoot_band_factor;
    double most = 0;
    std::ostringstream crossed;
    crossed << std::setprecision(3);
    for (int j = 0; j < dir.size(); ++j) {
      if (dir[j] == 0) continue;
      const int i = arm_motor_[j];
      const auto& m = arm_.motors()[i];
      const double b = arm_.Band(i);
      double t = arm_.OutputEstimate(i) + 0.5 * dir[j] * b;
      if (dir[j] * (t - s[i].position_rad) > 1e-9) {  // it reverses
        const bool raises = RimRise(J, tip, j, dir[j]) > 0;
        const double cross = raises ? factor * b : StillCrossing(i, dir[j]);
        const double tc = s[i].position_rad + dir[j] * cross;
        if (tc >= m.min_position_rad && tc <= m.max_position_rad) {
          t = tc;
          crossed << m.name << " " << dir[j] * cross << " rad (" << (raises ? "raises" : "lowers")
                  << " the rim); ";
        }
      }
      if (t < m.min_position_rad || t > m.max_position_rad) {
        step->status = StepStatus::kPlanFailed;
        step->message = "lift: taking up the backlash of " + m.name + " passes its limit";
        return false;
      }
      most = std::max(most, std::abs(t - target[i]));
      target[i] = t;
      speed[i] = std::min(0.2, m.max_velocity_rad_s);
    }
    std::ostringstream os;
    os << std::setprecision(3) << "largest motor move " << most << " rad; " << crossed.str();
    arm_.AddEvent("backlash_take_up", os.str());
    if (most == 0) return true;
    return MoveArmMotorsUntilStopped(target, speed, "the backlash take-up", step);
  }

  // Commands the arm's motors to `target` at `speed` and advances the simulation 10 ms at a
  // time until no motor moves (true), or 10 s have passed (false: step is execution_failed with
  // "lift: WHAT did not end in 10 s").
  bool MoveArmMotorsUntilStopped(const Eigen::VectorXd& target, const Eigen::VectorXd& speed,
                                 const char* what, StepReport* step) {
    arm_.SetPositions(target, speed);
    std::vector<MotorState> s;
    for (int k = 0; k < 1000; ++k) {
      arm_.Advance(0.01);
      arm_.States(&s);
      bool moving = false;
      for (const auto& m : s) moving = moving || m.moving;
      if (!moving) return true;
    }
    step->status = StepStatus::kExecutionFailed;
    step->message = std::string("lift: ") + what + " did not end in 10 s";
    return false;
  }

  // The lift's first kPreLiftM (PreLiftPath): only joints whose gears already sit on the side
  // the step turns them move, so every output follows its motor from the first instant whatever
  // the true band. A joint's side is known when its motor's last run (since it last reversed)
  // is at least the servo's overshoot_band_factor times its assumed band: the bound the servo
  // assumes on the true band (a shorter run may have left a wider true band's output inside
  // it: bench seed 1 task 4, 1.46 x the default band). The other joints do not move.
  // What the take-up before the rest of the lift cannot promise: it crosses the ASSUMED band,
  // and a true band wider or narrower (the bench draws 0.5-1.5 of the default) leaves the
  // reversing joints held or pushed by the difference while the others move; with the mug
  // still on the table that dipped it into the top (bench seed 1 tasks 10 and 4: 1.2 and 3.3
  // mm). After the pre-lift that transient happens in the air.
  static constexpr double kPreLiftM = 0.012;
  // The lift's catch-up of joints crossed by half their band (Lift): from 20 mm of rise, over
  // the next 20 mm. The rest is at most half the assumed band (0.03 rad on joints 1-5, about
  // 9 mm at the mug at the arm's 0.3 m), less than the 20 mm the mug is up by then.
  static constexpr double kCatchUpFromM = 0.02;
  // The largest turn of the hand about the vertical per 5 mm of the yaw-free vertical (Lift's
  // fallback for the engage's sides).
  static constexpr double kLiftYawStepRad = 0.05;
  static constexpr double kCatchUpOverM = 0.02;
  std::vector<PreLiftFreedom> GearsFreedom() const {
    std::vector<PreLiftFreedom> f(arm_motor_.size(), PreLiftFreedom::kLocked);
    const double factor = ServoOptions().overshoot_band_factor;
    for (size_t j = 0; j < arm_motor_.size(); ++j) {
      const int i = arm_motor_[j];
      const double b = arm_.Band(i);
      if (b <= 0) {
        f[j] = PreLiftFreedom::kFree;
      } else if (arm_.RunLength(i) >= factor * b) {
        f[j] = arm_.RunDirection(i) > 0 ? PreLiftFreedom::kUpOnly : PreLiftFreedom::kDownOnly;
      }
    }
    return f;
  }

  // Before the lift, with the mug still on the table: each arm joint whose gears' side is not
  // known (GearsFreedom) and whose turn the way the lift first turns it (dir, chain order)
  // raises every point of the believed mug's bottom rim (the model's Jacobian at the encoders)
  // has its motor turned that way until its run that way is the bound GearsFreedom assumes on
  // the true band (overshoot_band_factor x the assumed one: the bound less the run so far if the
  // motor last turned that way, else the whole bound), so its gears then sit on the lift's side
  // whatever the true band below the bound (GearsFreedom then counts it known). Its output moves
  // by the bound minus the true gap (0 to the bound), so to first order no rim point goes down,
  // whichever of the joints moved engages when. Such a joint held through its gap during the
  // lift while the others moved is what dipped the mug (bench seed 1 task 4: rightElbow, 0.5 x
  // its band unknown, the lift turning it +9 rad per m of rise at +0.28 m/rad; seed 2 tasks 6,
  // 15). A joint whose lift turn lowers the rim is left (its lag raises it); one that raises the
  // grasp frame but tilts the rim down is left too (seed 2 task 6's rightForeArm: moved, the
  // mug went 0.52 mm into the table). A move past a joint's limit is not made (an event says so).
  bool EngageRaisingJoints(const Eigen::VectorXd& dir, StepReport* step) {
    const Eigen::VectorXd q = ArmEncoders();
    ik::ChainWorkspace ws = chain_.MakeWorkspace();
    ik::Matrix6Xd J(6, q.size());
    chain_.ForwardKinematics(q, &ws);
    chain_.Jacobian(ws, &J);
    const std::vector<PreLiftFreedom> f = GearsFreedom();
    // How fast joint j's turn the way dir[j] raises the believed mug's bottom rim (RimRise).
    const Eigen::Vector3d tip = ws.X_RT.translation();
    auto rim_rise = [&](int j) { return RimRise(J, tip, j, dir[j]); };
    std::vector<MotorState> s;
    Eigen::VectorXd target, speed;
    HoldEveryMotor(arm_, &s, &target, &speed);
    std::ostringstream os;
    os << std::setprecision(3);
    bool any = false;
    for (int j = 0; j < dir.size(); ++j) {
      if (dir[j] == 0 || f[j] != PreLiftFreedom::kLocked) continue;
      const double rise = rim_rise(j);
      if (!(rise > 0)) continue;
      const int i = arm_motor_[j];
      const auto& m = arm_.motors()[i];
      const double bound = ServoOptions().overshoot_band_factor * arm_.Band(i);
      const double gap =
          arm_.RunDirection(i) == dir[j] ? std::max(0.0, bound - arm_.RunLength(i)) : bound;
      const double t = s[i].position_rad + dir[j] * gap;
      if (t < m.min_position_rad || t > m.max_position_rad) {
        os << m.name << " not moved (" << dir[j] * gap << " rad passes its limit); ";
        continue;
      }
      os << m.name << " " << dir[j] * gap << " rad (the rim " << rise * gap * 1e3
         << " mm up at most, model); ";
      target[i] = t;
      speed[i] = std::min(0.2, m.max_velocity_rad_s);
      any = true;
    }
    if (!any) return true;
    arm_.AddEvent("lift_engage", os.str());
    return MoveArmMotorsUntilStopped(target, speed, "engaging the raising joints' gears", step);
  }

  // The lift measured by the camera: the grasp frame the tag shows before the lift (the servo's
  // picture when the arm has not moved since, else a new observation) and after it. What the
  // lift's motors do to the outputs depends on the TRUE bands, which the controller does not
  // know (the bench draws 0.5-1.5 x the assumed): every joint whose gears were not already on
  // the lift's side at its start ends the lift off the model's line by the true band's
  // difference from the assumed one (bench seed 2 task 18 with the transit observed first,
  // true bands 0.615 x the assumed: the line of 100 mm raised the mug 70.7 mm, the take-up
  // 15.1: 85.8 mm). Each joint's gears are on the lift's side at its end, so a further rise
  // along the tool line moves every output with its motor: the shortfall the camera measured
  // is made up, to the camera's and the model's error (that task ends at 97.9 mm: tested, as
  // 100 +- 5, in transit_observe_test and lift_test).
  // The observed grasp frame's position (base frame) before the lift; none when the tag is not
  // seen (an event says so; the lift then goes by the model alone).
  std::optional<Eigen::Vector3d> LiftReference(StepReport* step) {
    if (picture_q_.size() == chain_.num_joints() && (picture_q_ - ArmEncoders()).norm() == 0)
      return picture_X_WG_.translation();
    Part part(this, step, "lift_observe");
    Eigen::Isometry3d O;
    if (Observe(&O, nullptr, nullptr)) return O.translation();
    arm_.AddEvent("lift_observe", "the tag is not seen before the lift: its rise is not measured");
    return std::nullopt;
  }
  // After the lift: the rise the camera sees from seen0 (LiftReference); short of distance_m by
  // more than kLiftTopUpMinM (and by at most kLiftTopUpMaxM: more is no measurement to move on),
  // the tool line up by the shortfall from the encoders, at 1 mm steps. False with step's
  // status and message when that move's execution failed.
  static constexpr double kLiftTopUpMinM = 0.002;
  static constexpr double kLiftTopUpMaxM = 0.05;
  bool LiftTopUp(const Eigen::Vector3d& seen0, double distance_m, StepReport* step) {
    std::optional<Part> part(std::in_place, this, step, "lift_observe");
    Eigen::Isometry3d O;
    if (!Observe(&O, nullptr, nullptr)) {
      arm_.AddEvent("lift_observe", "the tag is not seen after the lift: its rise is not measured");
      return true;
    }
    const double seen = O.translation().z() - seen0.z(), short_m = distance_m - seen;
    std::ostringstream os;
    os << std::setprecision(4) << "the camera sees the grasp frame risen " << 1e3 * seen
       << " mm for " << 1e3 * distance_m << " mm";
    if (!(short_m > kLiftTopUpMinM && short_m <= kLiftTopUpMaxM)) {
      arm_.AddEvent("lift_observe", os.str());
      return true;
    }
    const Eigen::VectorXd q = ArmEncoders();
    const Eigen::Vector3d up_G = chain_.TipPose(q).linear().transpose() * Eigen::Vector3d::UnitZ();
    const planning::CartesianResult up =
        planning::PlanToolAxisMove(chain_, q, up_G, short_m, 0.001, 0.1, nullptr);
    part.reset();
    if (up.status != planning::CartesianStatus::kOk || up.waypoints.size() < 2) {
      os << "; the line up by the " << 1e3 * short_m << " mm short: " << planning::ToString(up.status);
      arm_.AddEvent("lift_observe", os.str());
      return true;
    }
    os << "; up the tool line by the " << 1e3 * short_m << " mm short";
    arm_.AddEvent("lift_observe", os.str());
    return ExecutePath(up.waypoints, 1e-3, false, step, "lift (the camera's top-up)");
  }

  void Lift(const TaskCommand& c, StepReport* step) {
    const Eigen::Isometry3d mug0 = world_->TrueObjectPose(held_);
    std::optional<Eigen::Vector3d> seen0 = LiftReference(step);
    arm_.StartCarryTrack();
    std::optional<Part> part(std::in_place, this, step, "approach_plan");
    // The model's grasp frame at the believed outputs (the backlash observer's) at the lift's
    // start: the rise is counted from there. The engage (EngageRaisingJoints) turns joints
    // through their gaps and moves their outputs (the observer believes by the turn less the
    // assumed band), the mug with them, before the line: counted from the encoders, its rise
    // came on top of the line's (bench seed 1 task 10 with the transit observed first: the
    // engage raised the mug 18.7 mm, the take-up 1.4, the line 96.5: 116.6 mm for 100).
    const double z_start = chain_.TipPose(ArmOutputs()).translation().z();
    double distance = c.distance_m;
    if (distance > 0) {
      // The sides the lift first turns the joints (the tool-axis lift from here), for
      // EngageRaisingJoints.
      const Eigen::VectorXd qa = ArmEncoders();
      const Eigen::Vector3d up_G =
          chain_.TipPose(qa).linear().transpose() * Eigen::Vector3d::UnitZ();
      auto first = planning::PlanToolAxisMove(chain_, qa, up_G, distance, 0.005, 0.1, nullptr);
      if (first.status == planning::CartesianStatus::kJointJump) {
        // A joint jump at 5 mm steps (near the elbow's singularity: bench seed 2 task 15 with
        // the transit observed first, rightElbow 0.110 rad in the first 5 mm): the same line at
        // 1 mm steps, as the main line below. Without it nothing was engaged and the take-up
        // crossed rightElbow by the bound; the elbow's motor then waited out its play while the
        // others moved and the mug went 1.0 mm into the table.
        auto fine = planning::PlanToolAxisMove(chain_, qa, up_G, distance, 0.001, 0.1, nullptr);
        arm_.AddEvent("lift_engage_fine",
                      std::string("the tool line from the grasp at 5 mm steps: ") +
                          planning::ToString(first.status) + "; at 1 mm steps: " +
                          planning::ToString(fine.status));
        if (fine.status == planning::CartesianStatus::kOk) first = std::move(fine);
      }
      if (first.status != planning::CartesianStatus::kOk) {
        // The fallback (only where the 6-D line from the grasp fails): the sides come from the
        // vertical with the hand's yaw about the vertical free (PlanVerticalMoveYawFree; a mug
        // hanging from its handle may turn about the vertical), at most kLiftYawStepRad per 5 mm.
        // Engaged by those sides, PreLiftPath then rises its 12 mm and the 6-D line holds from
        // there (bench seed 1 task 35: rightShoulder3 jumped -0.116 rad at 50 mm; seed 2 task
        // 12: rightShoulder1/2 at their limits at 100 mm; neither engaged nor pre-lifted before).
        // The main line below stays the 6-D one: a yaw-free main line, tried on those tasks
        // without the engage, dipped task 35's mug 9.9 mm into the table (world audit).
        auto yaw_free = planning::PlanVerticalMoveYawFree(chain_, qa, distance, 0.005, 0.1,
                                                          kLiftYawStepRad, nullptr);
        std::ostringstream os;
        os << "the tool line from the grasp: " << planning::ToString(first.status) << ": "
           << first.message << "; the engage's sides from the vertical with the yaw free: "
           << planning::ToString(yaw_free.status);
        arm_.AddEvent("lift_engage_yaw_free", os.str());
        if (yaw_free.status == planning::CartesianStatus::kOk) first = std::move(yaw_free);
      }
      if (first.status == planning::CartesianStatus::kOk) {
        Eigen::VectorXd d0 = Eigen::VectorXd::Zero(qa.size());
        for (size_t k = 1; k < first.waypoints.size(); ++k)
          for (int i = 0; i < qa.size(); ++i)
            if (d0[i] == 0 && std::abs(first.waypoints[k][i] - qa[i]) > 1e-9)
              d0[i] = first.waypoints[k][i] > qa[i] ? 1.0 : -1.0;
        part.reset();
        {
          // What the lift knows of the gears (GearsFreedom) against how it first turns them.
          const std::vector<PreLiftFreedom> f = GearsFreedom();
          std::ostringstream os;
          os << std::setprecision(3);
          for (size_t j = 0; j < f.size(); ++j) {
            const int i = arm_motor_[j];
            os << chain_.joint_names()[j] << " "
               << (f[j] == PreLiftFreedom::kUpOnly     ? "up"
                   : f[j] == PreLiftFreedom::kDownOnly ? "down"
                   : f[j] == PreLiftFreedom::kFree     ? "free"
                                                       : "unknown")
               << " (run " << arm_.RunDirection(i) * arm_.RunLength(i) << " rad, the lift "
               << d0[j] << "); ";
          }
          arm_.AddEvent("lift_gears", os.str());
        }
        if (!EngageRaisingJoints(d0, step)) return;
        part.emplace(this, step, "approach_plan");
      }
      const std::vector<Eigen::VectorXd> pre =
          PreLiftPath(chain_, ArmEncoders(), GearsFreedom(), std::min(kPreLiftM, distance), 0.001);
      const Eigen::Isometry3d a = chain_.TipPose(pre.front()), b = chain_.TipPose(pre.back());
      const double rise = b.translation().z() - a.translation().z();
      std::ostringstream os;
      os << std::setprecision(3) << "the gears' side: " << 1e3 * rise << " mm up, "
         << 1e3 * (b.translation() - a.translation()).head<2>().norm() << " mm sideways (model)";
      arm_.AddEvent("lift_pre", os.str());
      part.reset();
      if (pre.size() >= 2 && !ExecutePath(pre, 1e-3, false, step, "lift (the gears' side)")) return;
      part.emplace(this, step, "approach_plan");
      // What the engage and the pre-lift rose, believed (the pre-lift's `rise` alone left the
      // engage's out).
      const double risen = chain_.TipPose(ArmOutputs()).translation().z() - z_start;
      if (std::abs(risen - rise) > 1e-4) {
        std::ostringstream ev;
        ev << std::setprecision(3) << "the engage and the gears' side rose " << 1e3 * risen
           << " mm (believed outputs; the gears' side alone " << 1e3 * rise << " mm)";
        arm_.AddEvent("lift_pre", ev.str());
      }
      distance -= risen;
    }
    const Eigen::Isometry3d X_WG = chain_.TipPose(ArmEncoders());
    const Eigen::Vector3d axis_G = X_WG.linear().transpose() * Eigen::Vector3d::UnitZ();
    planning_checker_->SetStationaryConfiguration(ModelQ());
    const Eigen::VectorXd q0 = ArmEncoders();
    auto cart = planning::PlanToolAxisMove(chain_, q0, axis_G, distance, 0.005, 0.1, nullptr);
    if (cart.status != planning::CartesianStatus::kOk) {
      // The line at 5 mm steps failed (bench seed 2 tasks 15 and 18 after the grasp's servo
      // with its sides held: rightElbow would jump 0.11-0.18 rad in the first 5 mm): the same
      // line from the same encoders, planned again at 1 mm steps.
      auto fine = planning::PlanToolAxisMove(chain_, q0, axis_G, distance, 0.001, 0.1, nullptr);
      std::ostringstream os;
      os << "the lift's line at 5 mm steps: " << planning::ToString(cart.status) << " ("
         << cart.message << "); at 1 mm steps: " << planning::ToString(fine.status) << " "
         << fine.message;
      arm_.AddEvent("lift_plan", os.str());
      if (fine.status == planning::CartesianStatus::kOk) cart = fine;
    }
    part.reset();
    if (cart.status != planning::CartesianStatus::kOk) {
      step->status = StepStatus::kApproachFailed;
      step->message = std::string("lift: ") + planning::ToString(cart.status) + ": " + cart.message;
      return;
    }
    // Take up the backlash first: each arm joint's motor crosses its dead-band (the observer's
    // estimate, RecordingArm::SetBacklashModel) to the side the lift's first move turns that
    // joint, so the outputs stay where they are and every joint moves from the lift's first
    // instant (a joint that reversed would hold for its dead-band while the others moved the
    // hand sideways, dragging the mug along the table). The lift's joint moves are then
    // replayed from there (the path shifted by the take-up).
    Eigen::VectorXd dir = Eigen::VectorXd::Zero(q0.size());
    for (size_t k = 1; k < cart.waypoints.size(); ++k)
      for (int i = 0; i < q0.size(); ++i)
        if (dir[i] == 0 && std::abs(cart.waypoints[k][i] - q0[i]) > 1e-9)
          dir[i] = cart.waypoints[k][i] > q0[i] ? 1.0 : -1.0;
    // The shifted path (the motors' path after the take-up) may pass a joint's limit where the
    // lift turns that joint into it: the model's line reaches the limit (the IK holds the joint
    // there and the others carry on), and the taken-up motor, which leads its output by the
    // dead-band's half, would have to go past it. There the motor is held at the limit and its
    // output stops short of the model's line by at most that joint's shift (at most its band);
    // an event names the joint and by how much. Only the part of the lift where the model's line
    // is within the shift of the limit is affected (it turns into the limit, not away from it).
    Eigen::VectorXd shift = Eigen::VectorXd::Zero(q0.size());
    for (int j = 0; j < q0.size(); ++j)
      if (dir[j] != 0)
        shift[j] = arm_.OutputEstimate(arm_motor_[j]) +
                   0.5 * dir[j] * arm_.Band(arm_motor_[j]) - q0[j];
    const Eigen::VectorXd held_at = LiftLimitOvershoot(cart.waypoints, shift, chain_.lower_limits(),
                                                       chain_.upper_limits());
    for (int j = 0; j < q0.size(); ++j) {
      if (held_at[j] <= 0) continue;
      std::ostringstream os;
      os << std::setprecision(3) << chain_.joint_names()[j]
         << ": the lift's path shifted by the take-up (" << shift[j]
         << " rad) passes its limit by " << held_at[j]
         << " rad: its motor is held at the limit there (the output ends that much short of the "
            "model's line)";
      arm_.AddEvent("lift_limit", os.str());
    }
    const Eigen::VectorXd assumed_shift = shift;  // each joint's crossing of the assumed band
    if (!TakeUpBacklash(dir, step)) return;
    shift = ArmEncoders() - q0;
    // The motors' path (LiftMotorPath): the line shifted by the take-up; a joint the take-up
    // crossed by half its band (its turn lowers the rim) would lag the line by the true band
    // less that through the whole lift, and one crossed by the bound lead it (seed 1 task 10
    // rose 141 mm for 100): from kCatchUpFromM of rise, when the mug is clear of the table by
    // more than the most that joint's rest can lower it, its motor gains the rest of the
    // assumed crossing over the next kCatchUpOverM; and a joint the line turns back (the 6-D
    // line is not monotonic in every joint) crosses its assumed band there (bench seed 1 task
    // 35 after the observation pose: rightShoulder3 and rightWrist1 turned back, their motors
    // held where the take-up left them, and the mug rose 41 mm for 100; seed 2 task 23's
    // rightShoulder1: 87.5 mm).
    if (cart.waypoints.size() >= 2) {
      Eigen::VectorXd band(q0.size());
      for (int j = 0; j < q0.size(); ++j) band[j] = arm_.Band(arm_motor_[j]);
      LiftMotorPathOptions lo;
      lo.spacing_m = distance / static_cast<double>(cart.waypoints.size() - 1);
      lo.catch_up_from_m = kCatchUpFromM;
      lo.catch_up_over_m = kCatchUpOverM;
      const LiftMotorPathResult mp = LiftMotorPath(cart.waypoints, dir, shift, assumed_shift, band,
                                                   chain_.lower_limits(), chain_.upper_limits(), lo);
      cart.waypoints = mp.path;
      if (!mp.reversed.empty()) {
        std::ostringstream os;
        os << std::setprecision(3) << "the line turns back";
        for (const auto& [j, k] : mp.reversed)
          os << " " << chain_.joint_names()[j] << " (at " << 1e3 * k * lo.spacing_m << " mm)";
        os << ": its motor crosses the assumed band there";
        arm_.AddEvent("lift_reverse", os.str());
      }
    } else {
      cart.waypoints = ShiftedWithinLimits(cart.waypoints, shift, chain_.lower_limits(),
                                           chain_.upper_limits());
    }
    const bool lifted = ExecutePath(cart.waypoints, 1e-3, false, step, "lift");
    {
      std::ostringstream os;
      os << std::fixed << std::setprecision(2) << "mug's lowest point min "
         << 1e3 * arm_.carry_lowest_rel_m() << " mm from where it stood; grasp frame "
         << 1e3 * arm_.carry_side_m() << " mm sideways in its first 10 mm of rise";
      arm_.AddEvent("lift_drag", os.str());
      Progress(os.str());
    }
    if (!lifted) return;
    if (c.distance_m > 0 && seen0 && !LiftTopUp(*seen0, c.distance_m, step)) return;
    // No servo after the lift: with the dead-bands taken up every joint follows its motor from
    // the lift's first instant, so the hand rises along the model's straight line (the servo
    // that followed the lift when the reversing joints held was there to undo their drag),
    // short of it only by what the true bands, unknown, change (LiftTopUp measures it).
    step->mug_lift_m = world_->TrueObjectPose(held_).translation().z() - mug0.translation().z();
    arm_.AddEvent("lift", std::to_string(step->mug_lift_m));
    step->status = StepStatus::kOk;
  }

  // `calibrate` (self_calibration.h): the routine through the recording I/O (its moves are
  // recorded and audited like every other), then the steps after it use the calibrated model.
  void Calibrate(StepReport* step) {
    SelfCalibrationOptions o;
    o.backlash_rad = spec_.assumed_backlash_rad.value_or(DefaultBacklash());
    o.camera = assumed_;
    o.seed = spec_.seed;
    o.find_first = true;
    SelfCalibrationReport r;
    {
      Part part(this, step, "calibrate");
      r = RunSelfCalibration(&io_, model_, ReadText(model_path_), FolderOf(model_path_), geometry_,
                             acm_, o);
    }
    step->calibration_status = std::string(ToString(r.status)) + "/" + ToString(r.fit.status);
    step->calibration_observations = static_cast<int>(r.observations.size());
    step->calibration_poses = r.poses_visited;
    step->calibration_iterations = r.fit.iterations;
    step->message = r.message;
    if (r.status == SelfCalibrationStatus::kMoveFailed) {
      step->status = StepStatus::kExecutionFailed;
      return;
    }
    step->status = StepStatus::kOk;
    if (r.status != SelfCalibrationStatus::kOk) return;  // too few observations: model unchanged
    step->calibration_rms_before_m = r.fit.rms_before_m;
    step->calibration_rms_before_rad = r.fit.rms_before_rad;
    step->calibration_rms_after_m = r.fit.rms_after_m;
    step->calibration_rms_after_rad = r.fit.rms_after_rad;
    ik::RobotModel calibrated = ik::RobotModel::FromUrdfString(
        r.calibrated_urdf, model_path_ + " (calibrated)", FolderOf(model_path_));
    if (r.grew) PlaceFitOnTable(step, &r.calibrated_urdf, &calibrated);
    const CalibrationTruth before = CalibrationTruthError(model_, world_->world_model(), r.observations);
    const CalibrationTruth after = CalibrationTruthError(calibrated, world_->world_model(), r.observations);
    step->calibration_true_before_m = before.midpoints_m;
    step->calibration_true_before_rad = before.midpoints_rad;
    step->calibration_true_after_m = after.midpoints_m;
    step->calibration_true_after_rad = after.midpoints_rad;
    // The calibrated model replaces the model in place; what was built from it is rebuilt
    // (the links and meshes are the same: geometry_ and acm_ stay).
    model_ = std::move(calibrated);
    chain_ = ik::KinematicChain(model_, "base_link", kGraspLink);
    head_chain_ = ik::KinematicChain(model_, "base_link", kCameraLink);
    ik_ = ik::LmIkSolver(chain_, IkOpts());
    self_filter_ = perception::SelfFilter(model_);
    servos_.clear();
    servo_ctx_.reset();
    arm_body_links_.clear();
    fixed_body_links_.clear();
    for (auto& c : transit_checker_) c.reset();
    bound_ctx_.reset();
    for (auto& c : bound_checker_) c.reset();
    // CollisionChecker has no assignment: built again (same links; should its constructor
    // throw, the optional is left empty, never half-destroyed).
    planning_checker_.emplace(model_, geometry_, acm_, &planning_world_, CheckerOpts());
    // Its first build (the calibrated model's apart-proofs) is this step's computing.
    Part part(this, step, "calibrate_checker");
    (void)planning_checker_->MakeContext();
  }

  // The fit pins the camera against the hand only: one rigid motion of both chains' roots
  // changes no observation (calibration.h, "what is not observable"), and the prior picks it.
  // Near the model that motion is small; after a grown fit (the literal sigma) it is what the
  // world's base-frame error was (bench seed 1 task 0: the look's table at 0.479 m, the known
  // top at 0.70 m). So after a grown fit the calibrated model's camera is placed on the known
  // table (TableCameraFix of a frame with the head pointed at the table's centre by the
  // calibrated model, then at the look's other points) and that correction, a rigid motion of
  // base_body's frame, is applied to both chains' roots (the arm's first joint and the head's,
  // both children of one link): the fitted camera-vs-hand relation is unchanged, and the camera,
  // the arm and the table are then in one frame. No frame places it: the fit is kept as it is.
  void PlaceFitOnTable(StepReport* step, std::string* urdf, ik::RobotModel* calibrated) {
    if (!spec_.table) return;
    const ik::RobotModel& m = *calibrated;
    const std::string arm_root = chain_.joint_names().front();
    const int ja = m.joint_index(arm_root);
    int jh = -1;  // the head's root: the first joint on the camera's path from the arm root's parent
    for (int l = m.link_index(kCameraLink); l >= 0;) {
      const int pj = m.link(l).parent_joint;
      if (pj < 0) break;
      if (m.joint(pj).parent_link == m.joint(ja).parent_link) jh = pj;
      l = m.joint(pj).parent_link;
    }
    if (jh < 0) {
      arm_.AddEvent("calibrate_table", "the head and the arm hang off different links: the fit kept as it is");
      return;
    }
    // The camera by the calibrated model meanwhile.
    ik::RobotModel model0 = std::move(model_);
    model_ = ik::RobotModel(m);
    const Eigen::Vector3d centre(spec_.table->cx_m, spec_.table->cy_m, spec_.table->top_z_m);
    // The head poses: pointed (by the fit) at the table's centre and the look's three points,
    // then the look's scan grid over the head's limits, nearest the first first; the first
    // frame whose largest plane places the camera with kScanEnoughPoints, else the one with most.
    std::vector<Eigen::Vector2d> poses;
    for (const Eigen::Vector3d& d : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-0.08, 0, 0),
                                     Eigen::Vector3d(0.05, 0.12, 0), Eigen::Vector3d(0.05, -0.12, 0)}) {
      Part part(this, step, "point_head");
      poses.push_back(HeadPoseAt(centre + d));
    }
    const std::vector<Eigen::Vector2d> grid = HeadScanGrid(poses.front());
    poses.insert(poses.end(), grid.begin(), grid.end());
    Eigen::Isometry3d fix = Eigen::Isometry3d::Identity();
    std::string why, last;
    int tried = 0, best_points = 0;
    Eigen::Vector2d best_h = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& h : poses) {
      {
        Part part(this, step, "point_head");
        MoveHead(h.x(), h.y());
      }
      const perception::RgbdFrame f = Capture();
      ++tried;
      if (!opt_.out_dir.empty() && !f.color_bgr.empty())  // calibrate_table_K.png: frame K (1-based)
        cv::imwrite(opt_.out_dir + "/calibrate_table_" + std::to_string(tried) + ".png", f.color_bgr);
      Part part(this, step, "calibrate_table");
      Eigen::Isometry3d g;
      int points = 0;
      if (!TableCameraFix(f, &g, &last, false, &points, false)) continue;
      Eigen::Isometry3d e;
      std::string edges;
      if (TableEdgeFix(f, g * f.X_WC, &e, &edges)) {
        g = e * g;
        last += "; by its edges: " + edges;
      } else {
        last += "; not by its edges: " + edges;
      }
      if (points > best_points) best_points = points, fix = g, why = last, best_h = h;
      if (points >= kScanEnoughPoints) break;
    }
    if (best_points > 0 && (HeadEncoders() - best_h).norm() > 1e-6) {  // the truth below is the placed frame's
      Part part(this, step, "point_head");
      MoveHead(best_h.x(), best_h.y());
    }
    model_ = std::move(model0);
    if (best_points == 0) {
      arm_.AddEvent("calibrate_table", "no frame of " + std::to_string(tried) +
                                           " places the fitted camera on the known table (the last: " + last +
                                           "): the fit kept as it is");
      return;
    }
    std::vector<Eigen::Isometry3d> X;
    m.ForwardKinematicsAllLinks(ModelQ(), &X);
    const Eigen::Isometry3d E0 = world_->TrueCameraPose().inverse() * X[m.link_index(kCameraLink)];
    m.ForwardKinematicsAllLinks(m.home_configuration(), &X);
    const Eigen::Isometry3d X_WP = X[m.joint(ja).parent_link];
    const Eigen::Isometry3d G = X_WP.inverse() * fix * X_WP;  // the fix in the roots' parent frame
    *urdf = SetJointOrigins(*urdf, {{arm_root, G * m.joint(ja).X_PJ}, {m.joint(jh).name, G * m.joint(jh).X_PJ}},
                            model_path_ + " (calibrated)");
    *calibrated = ik::RobotModel::FromUrdfString(*urdf, model_path_ + " (calibrated)", FolderOf(model_path_));
    fit_placed_ = true;
    // Truth (the report's, never the controller's): the camera's pose in base_link at the
    // current head pose, fitted and placed against the world's.
    const Eigen::VectorXd q = ModelQ();
    calibrated->ForwardKinematicsAllLinks(q, &X);
    const Eigen::Isometry3d X_WC_fit = X[calibrated->link_index(kCameraLink)], X_WC_true = world_->TrueCameraPose();
    // The error as a base-frame motion D (X_WC_fit = D X_WC_true): its tilt (the angle its
    // rotation moves the vertical by), the rest of its angle, its vertical and horizontal move.
    const Eigen::Matrix3d R_D = X_WC_fit.linear() * X_WC_true.linear().transpose();
    const Eigen::Vector3d d = X_WC_fit.translation() - X_WC_true.translation();
    auto err = [](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
      const Eigen::Isometry3d e = b.inverse() * a;
      return Fmt(1e3 * e.translation().norm()) + " mm / " + Fmt(AngleOf(e.linear())) + " rad";
    };
    {
      const Eigen::Isometry3d e = X_WC_true.inverse() * X_WC_fit;
      step->calibration_camera_before_m = E0.translation().norm();
      step->calibration_camera_before_rad = AngleOf(E0.linear());
      step->calibration_camera_after_m = e.translation().norm();
      step->calibration_camera_after_rad = AngleOf(e.linear());
    }
    std::ostringstream os;
    os << "the fitted camera placed on the known table: " << why << "; truth: the camera (optical frame) "
       << err(E0, Eigen::Isometry3d::Identity()) << " -> " << err(X_WC_fit, X_WC_true) << " from the world's (tilt "
       << Fmt(std::acos(std::clamp(R_D.col(2).z(), -1.0, 1.0))) << " rad, yaw " << Fmt(std::atan2(R_D(1, 0), R_D(0, 0)))
       << " rad, moved " << Fmt(1e3 * d.z()) << " mm up, " << Fmt(1e3 * d.head<2>().norm()) << " mm across)";
    // Truth at the look's first head pose (pointed by the placed model at its first point).
    {
      const ik::RobotModel& w = world_->world_model();
      const ik::RobotModel keep = std::move(model_);
      model_ = ik::RobotModel(*calibrated);
      const Eigen::Vector2d h = HeadPoseAt(Eigen::Vector3d(spec_.table->cx_m - 0.08, spec_.table->cy_m, spec_.table->top_z_m));
      Eigen::VectorXd qm = ModelQ();
      qm[head_q_[0]] = h.x(), qm[head_q_[1]] = h.y();
      const Eigen::Isometry3d Xm = ModelLink(qm, kCameraLink);
      model_ = ik::RobotModel(keep);
      Eigen::VectorXd qw = world_->shelly().TrueConfiguration();
      qw[w.joint(w.joint_index("head_yaw_joint")).q_index] = h.x();
      qw[w.joint(w.joint_index("head_pitch_joint")).q_index] = h.y();
      std::vector<Eigen::Isometry3d> Xw;
      w.ForwardKinematicsAllLinks(qw, &Xw);
      os << "; at the look's first head pose (" << Fmt(h.x()) << ", " << Fmt(h.y()) << "): "
         << err(Xm, Xw[w.link_index(kCameraLink)]);
    }
    arm_.AddEvent("calibrate_table", os.str());
  }

  void Home(StepReport* step) {
    if (!PlanAndExecute(planning::Goal::Configuration(chain_.home()), step, "home")) return;
    step->status = StepStatus::kOk;
  }

  void Move(const TaskCommand& c, StepReport* step) {
    const Eigen::VectorXd q0 = ArmEncoders();
    Eigen::Isometry3d target = chain_.TipPose(q0);
    if (c.type == TaskCommandType::kMovePose6d) {
      target = Eigen::Translation3d(c.xyz) *
               Eigen::AngleAxisd(c.rpy.z(), Eigen::Vector3d::UnitZ()) *
               Eigen::AngleAxisd(c.rpy.y(), Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(c.rpy.x(), Eigen::Vector3d::UnitX());
    } else if (c.type == TaskCommandType::kMoveAlignAxis) {
      const auto ik = ik_.Solve(ik::IkTarget::AlignAxis(c.axis, c.target), q0);
      if (ik.status != ik::IkStatus::kConverged) {
        step->status = StepStatus::kPlanFailed;
        step->message = std::string("alignaxis: IK ") + ik::ToString(ik.status);
        return;
      }
      if (!PlanAndExecute(planning::Goal::Configuration(ik.q), step, "alignaxis")) return;
      step->status = StepStatus::kOk;
      return;
    } else {
      const auto cart = planning::PlanToolAxisMove(chain_, q0, c.axis, c.distance_m, 0.005, 0.1,
                                                   &*planning_checker_);
      if (cart.status != planning::CartesianStatus::kOk) {
        step->status = StepStatus::kApproachFailed;
        step->message = std::string("advanceaxis: ") + planning::ToString(cart.status) + ": " +
                        cart.message;
        return;
      }
      if (!ExecutePath(cart.waypoints, 1e-3, true, step, "advanceaxis")) return;
      step->status = StepStatus::kOk;
      return;
    }
    if (!PlanAndExecute(planning::Goal::Pose(target), step, "pose6d")) return;
    step->status = StepStatus::kOk;
  }

  void Place(const TaskCommand& c, StepReport* step) {
    // The held mug's bottom to c.xyz: the grasp frame moves by the same translation.
    const Eigen::Isometry3d X_WG = chain_.TipPose(ArmEncoders());
    const Eigen::Vector3d bottom = mug_.center_B - Eigen::Vector3d(0, 0, 0.5 * mug_.height_m);
    (void)bottom;
    const Eigen::Isometry3d X_WO = planning_world_.object(MugObjectNames().body).X_PO;
    const Eigen::Vector3d mug_bottom_W =
        (X_WG * X_WO).translation() - Eigen::Vector3d(0, 0, 0.5 * mug_.height_m);
    Eigen::Isometry3d target = X_WG;
    target.translation() += c.xyz + Eigen::Vector3d(0, 0, 0.005) - mug_bottom_W;
    if (!PlanAndExecute(planning::Goal::Pose(target), step, "place")) return;
    // Open the fingers, release the mug where it is.
    std::vector<MotorState> s;
    Eigen::VectorXd t, v;
    HoldEveryMotor(arm_, &s, &t, &v);
    t[finger_motor_[0]] = 0;
    t[finger_motor_[1]] = 0;
    arm_.SetPositions(t, v);
    arm_.Hold("");
    for (int k = 0; k < 200; ++k) arm_.Advance(0.01);
    for (const auto& name : MugObjectNames().all()) {
      const auto& o = planning_world_.object(name);
      planning_world_.Detach(name, chain_.TipPose(ArmEncoders()) * o.X_PO);
    }
    held_.clear();
    arm_.AddEvent("place", "");
    step->status = StepStatus::kOk;
  }

  // ---- outputs ----
  void WriteOutputs() {
    if (opt_.out_dir.empty()) return;
    const std::string dir = opt_.out_dir + "/";
    if (map_) {
      result_.map_bt = dir + "map.bt";
      map_->Save(result_.map_bt);
      result_.record.map_path = result_.map_bt;
    }
    result_.trajectory_csv = dir + "trajectory.csv";
    result_.world_trajectory_csv = dir + "world_trajectory.csv";
    std::string error;
    if (!WriteRecordCsv(result_.record, result_.trajectory_csv, result_.world_trajectory_csv,
                        &error))
      throw perception::PerceptionError(error);
    // The head camera's view: the detected tag's corners and the believed mug drawn in.
    const perception::RgbdFrame& f = have_servo_frame_ ? servo_frame_ : look_frame_;
    if (!f.color_bgr.empty()) {
      cv::Mat img = f.color_bgr.clone();
      if (have_servo_frame_)
        for (int k = 0; k < 4; ++k) {
          const auto& a = servo_det_.corners_px[k];
          const auto& b = servo_det_.corners_px[(k + 1) % 4];
          cv::line(img, cv::Point2d(a.x(), a.y()), cv::Point2d(b.x(), b.y()),
                   cv::Scalar(0, 255, 0), 2);
        }
      if (tabletop_.cup_found) {
        const Eigen::Isometry3d X_CW = f.X_WC.inverse();
        auto px = [&](const Eigen::Vector3d& p_W) {
          const Eigen::Vector3d p = X_CW * p_W;
          return cv::Point2d(f.intrinsics.fx * p.x() / p.z() + f.intrinsics.cx,
                             f.intrinsics.fy * p.y() / p.z() + f.intrinsics.cy);
        };
        for (double dz : {-0.5, 0.5})
          for (int k = 0; k < 36; ++k) {
            auto ring = [&](int j) -> Eigen::Vector3d {
              const double a = 2 * M_PI * j / 36;
              return tabletop_.cup_center_W +
                     Eigen::Vector3d(tabletop_.cup_radius_m * std::cos(a),
                                     tabletop_.cup_radius_m * std::sin(a),
                                     dz * tabletop_.cup_height_m);
            };
            cv::line(img, px(ring(k)), px(ring(k + 1)), cv::Scalar(0, 255, 255), 1);
          }
        if (tabletop_.handle_status == perception::HandleStatus::kFound)
          cv::circle(img, px(mug_.BarAxisPoint_B()), 4, cv::Scalar(255, 0, 255), 2);
      }
      result_.camera_png = dir + "camera.png";
      cv::imwrite(result_.camera_png, img);
    }
    // The scene with the executed path (the world robot's true path).
    planning::bench::SceneSpec scene;
    for (const auto& b : world_->scene().boxes)
      scene.boxes.push_back({b.name, b.size_m, b.X_WO.translation()});
    for (const auto& m : world_->scene().mugs)
      scene.cylinders.push_back({m.name, m.radius_m, m.height_m,
                                 world_->TrueObjectPose(m.name).translation()});
    const ik::KinematicChain world_chain(world_->world_model(), "base_link", kGraspLink);
    std::vector<int> cols;
    for (const auto& j : world_chain.joint_names())
      for (size_t k = 0; k < result_.record.joint_names.size(); ++k)
        if (result_.record.joint_names[k] == j) cols.push_back(static_cast<int>(k));
    std::vector<Eigen::VectorXd> path;
    for (size_t i = 0; i < result_.record.q_world.size(); i += 10) {
      Eigen::VectorXd q(cols.size());
      for (size_t k = 0; k < cols.size(); ++k) q[k] = result_.record.q_world[i][cols[k]];
      path.push_back(q);
    }
    if (path.size() >= 2) {
      result_.scene_png = dir + "scene.png";
      planning::bench::PlotPath(world_->world_model(), world_chain, &scene, path,
                                result_.scene_png, 6);
    }
  }

  const TaskSpec& spec_;
  RunOptions opt_;
  std::string model_path_;
  ik::RobotModel model_;
  std::shared_ptr<const collision::RobotGeometry> geometry_, world_geometry_;
  collision::AllowedCollisionMatrix acm_;
  ik::KinematicChain chain_, head_chain_;
  TaskResult result_;
  std::unique_ptr<SimWorld> world_;
  collision::World planning_world_;
  std::optional<collision::CollisionChecker> planning_checker_;  // always set (optional: rebuilt by calibrate)
  collision::World transit_world_[2];                              // TransitChecker(guard)
  std::optional<collision::CollisionChecker> transit_checker_[2];  // padded (PlanPadded)
  collision::World bound_world_by_guard_[2];                       // BoundGuardChecker
  std::optional<collision::CollisionChecker> bound_checker_[2];
  double bound_checker_m_[2] = {0.0, 0.0};  // the bound (m) bound_checker_[guard] was built for
  std::optional<collision::CollisionChecker::Context> bound_ctx_;
  collision::CollisionChecker audit_checker_;
  ComputeClock clock_;  // the controller's CPU and wall clock less the simulator's
  RecordingArm arm_;
  RecordingIo io_;
  ServoState servo_state_;
  // by max_corrections
  std::map<int, VisualServo> servos_;
  ik::LmIkSolver ik_;
  perception::TagDetector tags_;
  perception::SelfFilter self_filter_;
  perception::Intrinsics assumed_;
  std::vector<int> arm_motor_, finger_motor_, model_q_, head_q_, finger_q_;
  std::unique_ptr<perception::OccupancyMap> map_;
  std::shared_ptr<octomap::OcTree> planning_tree_;
  perception::Tabletop tabletop_;
  PerceivedMug mug_;
  bool looked_ = false;
  // The look's correction of the camera belief (far-off mode: ScanForTable, PlaceCameraOnTable):
  // X_WC believed = camera_fix_ * model FK. Identity unless the model-aimed views saw no table.
  Eigen::Isometry3d camera_fix_ = Eigen::Isometry3d::Identity();
  bool camera_far_off_ = false;
  int scan_failed_ = 0;
  bool fit_placed_ = false;  // calibrate's grown fit placed on the known table (PlaceFitOnTable)  // the head scan's frames when it found no table
  int look_views_ = 0;  ///< views the look captured
  std::string held_;
  Eigen::Isometry3d correction_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d grasp_target_ = Eigen::Isometry3d::Identity();
  perception::RgbdFrame look_frame_, servo_frame_;
  std::vector<Eigen::Isometry3d> look_cameras_W_;  ///< believed camera pose of each look view
  struct LookFrame {
    perception::RgbdFrame f;  ///< as captured (its belief as the look placed it)
    cv::Mat filtered;         ///< self-filtered depth
    Eigen::VectorXd q;        ///< the model's configuration at the capture (encoders)
  };
  std::vector<LookFrame> look_frames_;
  perception::TagDetection servo_det_;
  bool have_servo_frame_ = false;
  // The grasp frame the servo's picture observed (camera, base frame) and the arm encoders
  // there (chain order; empty: none): the lift's reference (LiftReference; LiftTopUp measures
  // the rise from it).
  Eigen::Isometry3d picture_X_WG_ = Eigen::Isometry3d::Identity();
  Eigen::VectorXd picture_q_;
  // The servo's view (MeasureServoView): its head encoders and the look's mug -> this view's.
  struct ServoView {
    Eigen::Vector2d head_q = Eigen::Vector2d::Zero();
    Eigen::Isometry3d C = Eigen::Isometry3d::Identity();
  };
  std::optional<ServoView> servo_view_;
  Eigen::Vector2d look_head_q_ = Eigen::Vector2d::Zero();
  Eigen::Isometry3d servo_aim_ = Eigen::Isometry3d::Identity();  ///< the last servo's aim
  Eigen::Vector2d servo_aim_head_q_ = Eigen::Vector2d::Zero();   ///< ... and its h0
  std::optional<collision::CollisionChecker::Context> servo_ctx_;
  // FindArmBodyPairs's indices (found again after a calibration rebuilds the checker).
  std::vector<int> arm_body_links_, fixed_body_links_;
  // Servo moves refused for the body margin (ServoMotionValid), for the events.
  int servo_body_margin_refusals_ = 0;
  // The gears' sides the servos aim for (Servo), whether the last servo left them there, and
  // the encoders at its end.
  Eigen::VectorXd servo_dir_, servo_end_q_;
  Eigen::VectorXd servo_out_;  // the last servo's believed outputs at its end (empty: none)
  bool servo_settled_ = false;
  // The last Servo's status and the head encoders it last saw a tag from (none: no sighting);
  // whether this grasp step's servo view fallback (ServoViewFallback) was used.
  ServoStatus last_servo_status_ = ServoStatus::kConverged;
  std::optional<Eigen::Vector2d> last_servo_seen_q_;
  int last_servo_tag_ = -1;
  // PlanAndExecute's veto of a solved plan (TryReachPregrasp): a reason not to use it, or "".
  std::function<std::string(const planning::PlanResult&, bool padded)> transit_veto_;
  bool transit_vetoed_ = false;  // ... and which (kHandTags' index)
  bool view_fallback_used_ = false;
};

}  // namespace

std::vector<Eigen::VectorXd> PreLiftPath(const ik::KinematicChain& chain, const Eigen::VectorXd& q0,
                                         const std::vector<PreLiftFreedom>& freedom,
                                         double height_m, double step_m) {
  const int n = chain.num_joints();
  std::vector<Eigen::VectorXd> path{q0};
  if (static_cast<int>(freedom.size()) != n || !(step_m > 0) || !(height_m > 0)) return path;
  std::vector<PreLiftFreedom> f = freedom;
  ik::ChainWorkspace ws = chain.MakeWorkspace();
  ik::Matrix6Xd J(6, n);
  chain.ForwardKinematics(q0, &ws);
  const Eigen::Matrix3d R0 = ws.X_RT.linear();
  const double z0 = ws.X_RT.translation().z();
  const double p_x0 = ws.X_RT.translation().x(), p_y0 = ws.X_RT.translation().y();
  // A step's sideways motion of the tool at most twice its rise (a lift, not a slide: bench
  // seed 1 task 10 needs 12.1 mm sideways over its 12 mm; task 4's gears allow a rise only
  // with 170 mm, which is refused).
  constexpr double kSlide = 2.0;
  // The three-joint step (x, y and the yaw free) is chosen by the sideways motion of the held
  // mug: the grasp frame's, plus its turn about the vertical times the mug's reach from the
  // grasp frame (its far side is about 0.1 m away). Counted by the grasp frame's motion alone,
  // the step that held the grasp frame still turned the mug about 0.5 rad about the vertical
  // over 12 mm (bench seed 1 task 10: rightWrist2 0.57 rad), which in the world robot, whose
  // orientation differs from the model's by up to 0.1 rad there, is a tilt: the true mug
  // tilted 0.041 rad and its rim went 2.4 mm into the table.
  constexpr double kTurnLeverM = 0.1;
  Eigen::Vector2d xy_prev = ws.X_RT.translation().head<2>();
  double z_prev = z0;
  const int steps = static_cast<int>(std::ceil(height_m / step_m - 1e-9));
  Eigen::VectorXd q = q0;
  for (int k = 1; k <= steps; ++k) {
    const double z_target = z0 + std::min(height_m, k * step_m);
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    for (int it = 0; it < 8; ++it) {
      chain.ForwardKinematics(q, &ws);
      const Eigen::AngleAxisd aa(R0 * ws.X_RT.linear().transpose());
      const Eigen::Vector3d w = aa.angle() * aa.axis();
      e = Eigen::Vector3d(z_target - ws.X_RT.translation().z(), w.x(), w.y());
      if (std::abs(e[0]) <= 1e-6 && e.tail<2>().cwiseAbs().maxCoeff() <= 1e-5) break;
      chain.Jacobian(ws, &J);
      // The step from five joints, each moved only the way its freedom allows, the tool's x and
      // y held too (the rise straight up): every five of the joints that may move is solved,
      // the one with the least joint motion within the limits and the freedoms kept. None: from
      // three joints (a nonnegative combination of their signed columns; by Caratheodory three
      // suffice when any combination does), x and y free, the triple moving the tool least
      // sideways kept, and only if it moves it sideways at most as much as it rises.
      std::vector<int> movable;
      for (int jj = 0; jj < n; ++jj)
        if (f[jj] != PreLiftFreedom::kLocked) movable.push_back(jj);
      auto allowed = [&](int jj, double v) {
        return !(f[jj] == PreLiftFreedom::kUpOnly && v < 0) &&
               !(f[jj] == PreLiftFreedom::kDownOnly && v > 0);
      };
      auto within = [&](const Eigen::VectorXd& d) {
        const Eigen::VectorXd v = q + d;
        return !(v.array() < chain.lower_limits().array()).any() &&
               !(v.array() > chain.upper_limits().array()).any();
      };
      Eigen::VectorXd dq = Eigen::VectorXd::Zero(n), best;
      double best_norm = std::numeric_limits<double>::infinity();
      const int m5 = static_cast<int>(movable.size());
      if (m5 >= 5) {
        const Eigen::Vector3d p_now = ws.X_RT.translation();
        Eigen::Matrix<double, 5, 1> e5;
        e5 << p_x0 - p_now.x(), p_y0 - p_now.y(), e[0], e[1], e[2];
        std::vector<int> pick(5);
        for (unsigned mask = 0; mask < (1u << m5); ++mask) {
          if (__builtin_popcount(mask) != 5) continue;
          int c = 0;
          for (int b = 0; b < m5; ++b)
            if (mask & (1u << b)) pick[c++] = movable[b];
          Eigen::Matrix<double, 5, 5> M;
          for (int k5 = 0; k5 < 5; ++k5) M.col(k5) = J.col(pick[k5]).head<5>();
          const Eigen::FullPivLU<Eigen::Matrix<double, 5, 5>> lu(M);
          if (!lu.isInvertible()) continue;
          const Eigen::Matrix<double, 5, 1> x = lu.solve(e5);
          bool ok = x.allFinite();
          for (int k5 = 0; k5 < 5 && ok; ++k5) ok = allowed(pick[k5], x[k5]);
          if (!ok || !(x.norm() < best_norm)) continue;
          dq.setZero();
          for (int k5 = 0; k5 < 5; ++k5) dq[pick[k5]] = x[k5];
          if (!within(dq)) continue;
          best_norm = x.norm();
          best = dq;
        }
      }
      if (best.size() == 0) {
        std::vector<std::pair<int, double>> cols;
        for (int jj : movable) {
          if (f[jj] != PreLiftFreedom::kDownOnly) cols.push_back({jj, 1.0});
          if (f[jj] != PreLiftFreedom::kUpOnly) cols.push_back({jj, -1.0});
        }
        auto col = [&](const std::pair<int, double>& c) {
          return Eigen::Vector3d(c.second * J(2, c.first), c.second * J(3, c.first),
                                 c.second * J(4, c.first));
        };
        for (size_t a = 0; a < cols.size(); ++a)
          for (size_t b = a + 1; b < cols.size(); ++b)
            for (size_t c = b + 1; c < cols.size(); ++c) {
              if (cols[a].first == cols[b].first || cols[a].first == cols[c].first ||
                  cols[b].first == cols[c].first)
                continue;
              Eigen::Matrix3d M;
              M << col(cols[a]), col(cols[b]), col(cols[c]);
              const Eigen::FullPivLU<Eigen::Matrix3d> lu(M);
              if (!lu.isInvertible()) continue;
              const Eigen::Vector3d x = lu.solve(e);
              if (x.minCoeff() < 0) continue;
              dq.setZero();
              dq[cols[a].first] = cols[a].second * x[0];
              dq[cols[b].first] = cols[b].second * x[1];
              dq[cols[c].first] = cols[c].second * x[2];
              const double cost = (J.topRows<2>() * dq).norm() + kTurnLeverM * std::abs(J.row(5).dot(dq));
              if (!(cost < best_norm) || !within(dq)) continue;
              best_norm = cost;
              best = dq;
            }
        if (best.size() == 0) return path;
      }
      dq = best;
      q += dq;
    }
    chain.ForwardKinematics(q, &ws);
    const Eigen::AngleAxisd aa(R0 * ws.X_RT.linear().transpose());
    const Eigen::Vector3d w = aa.angle() * aa.axis();
    if (std::abs(z_target - ws.X_RT.translation().z()) > 1e-5 ||
        std::max(std::abs(w.x()), std::abs(w.y())) > 1e-4)
      return path;
    // The step's sideways motion of the tool at most kSlide times its rise: a lift, not a slide.
    const Eigen::Vector2d xy = ws.X_RT.translation().head<2>();
    if ((xy - xy_prev).norm() > kSlide * (ws.X_RT.translation().z() - z_prev) + 1e-9) return path;
    xy_prev = xy;
    z_prev = ws.X_RT.translation().z();
    path.push_back(q);
  }
  return path;
}

std::vector<int> AgainstSides(const Eigen::VectorXd& d, const Eigen::VectorXd& sides) {
  std::vector<int> a;
  for (int j = 0; j < d.size() && j < sides.size(); ++j)
    if (sides[j] * d[j] < -1e-9) a.push_back(j);
  return a;
}

double ArmErrorBoundM(const ik::RobotModel& model, const ik::KinematicChain& arm,
                      const Eigen::VectorXd& q, const Eigen::VectorXd& band_rad,
                      const ik::KinematicChain& head, const Eigen::Vector2d& head_q,
                      const Eigen::Vector3d& mug_center_B, double sigma_t_m, double sigma_r_rad,
                      SigmaReading sigma_at) {
  const double st = sigma_t_m, sr = sigma_r_rad;
  Eigen::VectorXd q_all = model.home_configuration();
  for (int j = 0; j < arm.num_joints(); ++j) q_all[arm.model_q_indices()[j]] = q[j];
  for (int j = 0; j < head.num_joints(); ++j) q_all[head.model_q_indices()[j]] = head_q[j];
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(q_all, &X);
  const int tip = model.link_index(arm.tip_link()), camera = model.link_index(head.tip_link());
  const Eigen::Vector3d p_tip = X[tip].translation();
  // Is `link` `end` or one of its ancestors (a joint of its child moves `end`)?
  auto moves = [&](int link, int end) {
    for (int l = end;;) {
      if (l == link) return true;
      const int pj = model.link(l).parent_joint;
      if (pj < 0) return false;
      l = model.joint(pj).parent_link;
    }
  };
  // One perturbed origin's variance at the point p it moves: its xyz offset (sigma_t per axis of
  // the parent's frame) and its rpy angles (sigma_r each) turning p about the origin's point
  // along the rpy's axes (yaw: the parent's z; roll: the origin's own x; pitch: perpendicular
  // to both), sum_k |u_k x (p - o)|^2 (2 |p - o|^2 only where the three are orthogonal).
  auto origin_var = [&](const ik::Joint& jt, const Eigen::Vector3d& p) {
    const Eigen::Isometry3d X_J = X[jt.parent_link] * jt.X_PJ;
    const Eigen::Vector3d r = p - X_J.translation();
    const Eigen::Vector3d u_yaw = X[jt.parent_link].linear().col(2), u_roll = X_J.linear().col(0);
    const Eigen::Vector3d n = u_yaw.cross(u_roll);
    const double pitch2 = n.norm() > 1e-9 ? n.normalized().cross(r).squaredNorm() : r.squaredNorm();
    return 3 * st * st + sr * sr * (u_yaw.cross(r).squaredNorm() + u_roll.cross(r).squaredNorm() + pitch2);
  };
  double var = 0;
  const std::vector<std::string> perturbed = DefaultPerturbedJoints();
  for (int i = 0; i < model.num_joints(); ++i) {
    const ik::Joint& jt = model.joint(i);
    if (std::find(perturbed.begin(), perturbed.end(), jt.name) == perturbed.end()) continue;
    if (moves(jt.child_link, tip)) var += origin_var(jt, p_tip);
    if (moves(jt.child_link, camera)) var += origin_var(jt, mug_center_B);
  }
  if (sigma_at == SigmaReading::kEndFrames) {
    const double lever = (mug_center_B - X[camera].translation()).norm();
    var = st * st + std::pow(st + sr * lever, 2);
  }
  // The gears' play: a quarter of each arm joint's assumed band about its axis, at its lever.
  ik::ChainWorkspace ws = arm.MakeWorkspace();
  arm.ForwardKinematics(q, &ws);
  double play = 0;
  for (int j = 0; j < arm.num_joints(); ++j)
    play += 0.25 * band_rad[j] * ws.a_R[j].cross(ws.X_RT.translation() - ws.p_RJ[j]).norm();
  return kArmErrorSigmas * std::sqrt(var) + play;
}

Eigen::VectorXd ApproachSides(const Eigen::VectorXd& d, const Eigen::VectorXd& sides) {
  Eigen::VectorXd s = sides;
  for (int j = 0; j < d.size() && j < s.size(); ++j)
    if (std::abs(d[j]) > 1e-9) s[j] = d[j] < 0 ? -1.0 : 1.0;
  return s;
}

Eigen::VectorXd LiftLimitOvershoot(const std::vector<Eigen::VectorXd>& path,
                                   const Eigen::VectorXd& shift, const Eigen::VectorXd& lower,
                                   const Eigen::VectorXd& upper) {
  Eigen::VectorXd over = Eigen::VectorXd::Zero(shift.size());
  for (const auto& w : path)
    for (int j = 0; j < shift.size(); ++j) {
      const double v = w[j] + shift[j];
      over[j] = std::max({over[j], lower[j] - v, v - upper[j]});
    }
  return over;
}

std::vector<Eigen::VectorXd> ShiftedWithinLimits(std::vector<Eigen::VectorXd> path,
                                                 const Eigen::VectorXd& shift,
                                                 const Eigen::VectorXd& lower,
                                                 const Eigen::VectorXd& upper) {
  for (auto& w : path) w = (w + shift).cwiseMax(lower).cwiseMin(upper);
  return path;
}

LiftMotorPathResult LiftMotorPath(const std::vector<Eigen::VectorXd>& line,
                                  const Eigen::VectorXd& dir, const Eigen::VectorXd& shift,
                                  const Eigen::VectorXd& assumed_shift, const Eigen::VectorXd& band,
                                  const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                  const LiftMotorPathOptions& o) {
  LiftMotorPathResult r;
  r.path = ShiftedWithinLimits(line, shift, lower, upper);
  for (int j = 0; j < dir.size(); ++j) {
    if (dir[j] == 0) continue;
    const double rest = assumed_shift[j] - shift[j];
    double d = dir[j];              // the way the line turns the joint now (with hysteresis)
    double ext = line.front()[j];   // the line's farthest the way d since it last turned
    bool reversed = false;
    double play = r.path.front()[j];  // an over-crossed joint's motor: between its line and w
    for (size_t k = 0; k < line.size(); ++k) {
      const double q = line[k][j];
      if (d * (q - ext) >= 0) {
        ext = q;
      } else if (d * (ext - q) > o.reverse_rad) {
        d = -d;
        ext = q;
        if (!reversed) r.reversed.push_back({j, static_cast<int>(k)});
        reversed = true;
      }
      const double a = std::clamp(
          (static_cast<double>(k) * o.spacing_m - o.catch_up_from_m) / o.catch_up_over_m, 0.0, 1.0);
      const double w = r.path[k][j];
      // Where the motor is to be with the assumed band crossed the way the line turns it now.
      const double target = w + rest + (d - dir[j]) * 0.5 * band[j];
      double m;
      if (dir[j] * rest < 0) {
        // Crossed by the bound (its turn raises the rim): its motor waits where the take-up left
        // it until the assumed crossing's line passes it (never turned back the while), so its
        // output does not lead the line by the bound less the true band through the lift: a
        // play between the assumed crossing's line (w + rest) and w; once the line turns back,
        // the motor goes to its crossing the other way (from kCatchUpFromM of rise).
        play = std::clamp(play, std::min(w + rest, w), std::max(w + rest, w));
        m = reversed ? play + a * (target - play) : play;
      } else {
        m = w + a * (target - w);
      }
      r.path[k][j] = std::clamp(m, lower[j], upper[j]);
    }
  }
  return r;
}

TaskResult RunTask(const TaskSpec& spec, const RunOptions& options) {
  Runner runner(spec, options);
  return runner.Run();
}

bool WriteRecordCsv(const RunRecord& record, const std::string& model_csv,
                    const std::string& world_csv, std::string* error) {
  auto write = [&](const std::string& path, const std::vector<Eigen::VectorXd>& q) {
    std::ofstream out(path);
    if (!out) {
      if (error) *error = "cannot write '" + path + "'";
      return false;
    }
    out << "t";
    for (const auto& n : record.joint_names) out << "," << n;
    out << "\n" << std::setprecision(9);
    for (size_t i = 0; i < q.size(); ++i) {
      out << record.t_s[i];
      for (int k = 0; k < q[i].size(); ++k) out << "," << q[i][k];
      out << "\n";
    }
    if (!out) {
      if (error) *error = "error writing '" + path + "'";
      return false;
    }
    return true;
  };
  return write(model_csv, record.q_model) && write(world_csv, record.q_world);
}

}  // namespace shelly::executor
