// Kinematic self-calibration on the robot through RobotIo (self_calibration.h).
#include "shelly/executor/self_calibration.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/executor/visual_servo.h"
#include "shelly/ik/random.h"
#include "shelly/perception/self_filter.h"

namespace shelly::executor {
namespace {

constexpr const char* kGraspLink = "grasp_frame";

// The controller's current estimate of the robot: a model and the collision checker over it
// (self and the keep-out box).
struct Estimate {
  ik::RobotModel model;
  std::unique_ptr<collision::CollisionChecker> checker;
  std::optional<collision::CollisionChecker::Context> ctx;
};

CalibrationOptions GuideOptions(CalibrationOptions o) {
  o.min_observations = 1;
  return o;
}

class Routine {
 public:
  Routine(RobotIo* robot, const ik::RobotModel& model, const std::string& urdf,
          const std::string& base_dir, std::shared_ptr<const collision::RobotGeometry> geometry,
          const collision::AllowedCollisionMatrix& acm, const SelfCalibrationOptions& o)
      : robot_(robot), model_(model), urdf_(urdf), base_dir_(base_dir), geometry_(std::move(geometry)),
        acm_(acm), o_(o), calibrator_(model, o.fit), guide_(model, GuideOptions(o.fit)),
      rng_(o.seed), camera_(o.camera), detector_(o.detector) {
    const double big = 10.0;
    const double x0 = o_.keepout_x_min_m, z1 = o_.keepout_top_z_m;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(x0 + big / 2, 0, z1 / 2 - big / 4);
    keepout_.AddBox("calibration_keepout", Eigen::Vector3d(big, 2 * big, z1 + big / 2), X);
    for (const std::string& j : calibrator_.options().arm_joints) {
      arm_motor_.push_back(robot_->arm().motor_index(j));
      const ik::Joint& jt = model_.joint(model_.joint_index(j));
      const double span = jt.upper - jt.lower;
      lo_.push_back(jt.lower + o_.limit_margin * span);
      hi_.push_back(jt.upper - o_.limit_margin * span);
      const auto b = o_.backlash_rad.find(j);
      band_.push_back(b == o_.backlash_rad.end() ? 0.0 : b->second);
    }
    SetEstimate(model_);
    // The right arm's links: every link below the first arm joint's parent link.
    const int root = model_.joint(model_.joint_index(calibrator_.options().arm_joints[0])).parent_link;
    std::vector<bool> in(model_.num_links(), false);
    for (int l = 0; l < model_.num_links(); ++l) {
      for (int k = l; k >= 0;) {
        const int pj = model_.link(k).parent_joint;
        if (pj < 0) break;
        const int parent = model_.joint(pj).parent_link;
        if (parent == root) {
          in[l] = true;
          break;
        }
        k = parent;
      }
    }
    for (int l = 0; l < model_.num_links(); ++l) {
      if (!in[l]) continue;
      const int parent = model_.joint(model_.link(l).parent_joint).parent_link;
      arm_links_.emplace_back(l, in[parent] ? parent : -1);
    }
    // The hand: the tags' parent link and what hangs off it (pinned by an observed tag).
    const int tag = model_.link_index(calibrator_.options().tag_links.begin()->second);
    const int hand = model_.joint(model_.link(tag).parent_joint).parent_link;
    for (const auto& [l, parent] : arm_links_) {
      bool below = false;
      for (int k = l; k >= 0 && !below;) {
        below = k == hand;
        const int pj = model_.link(k).parent_joint;
        k = pj < 0 ? -1 : model_.joint(pj).parent_link;
      }
      point_in_hand_.push_back(below);
      if (parent >= 0) point_in_hand_.push_back(below && parent != model_.joint(model_.link(hand).parent_joint).parent_link);
    }
  }

  SelfCalibrationReport Run() {
    const double t0 = robot_->arm().time_s();
    const Eigen::VectorXd q_start = ArmEncoders();
    visited_.push_back(q_start);
    if (o_.find_first) {
      ScanAtStart(q_start);
      if (failed_) return Fail("a head move did not end");
      if (report_.grew) return GrowAndReturn(t0);
      // The scan saw no tag from the start: no move is made (the rounds' moves are judged on
      // the model, which is then unconfirmed: at the literal sigma they touch in the world).
      if (report_.scan_seen == 0) return Finish(t0);
    }
    for (size_t round = 0; round < o_.round_poses.size(); ++round) {
      for (int p = 0; p < o_.round_poses[round]; ++p) {
        std::optional<Eigen::VectorXd> q = Candidate(round);
        if (!q) {
          ++report_.poses_not_found;
          continue;
        }
        if (!MoveFromBelow(*q)) return Fail("a calibration move did not end");
        visited_.push_back(*q);
        ++report_.poses_visited;
        if (Observe(*q)) {
          seen_.push_back(*q);
        } else {
          ++report_.poses_unseen;
        }
        if (failed_) return Fail("a head move did not end");
      }
      Refit();
    }
    // Back to the start.
    est_->checker->SetStationaryConfiguration(FullQ(est_->model, q_start, HeadEncoders()));
    if (MotionFree(ArmEncoders(), q_start)) {
      report_.returned_straight = true;
      if (!MoveTo(q_start)) return Fail("the move back to the start did not end");
    } else {
      // Back the way it came: each move of the way out reversed, newest first, with the head
      // where it was for that move (the way out's moves were checked free then; a straight
      // line between two visited poses skips the overshoot and was never checked: with one
      // pose it is the very move just found not free).
      for (size_t k = way_out_.size(); k-- > 0;) {
        if (!MoveHead(way_out_[k].head) || !MoveTo(way_out_[k].from))
          return Fail("the move back to the start did not end");
      }
    }
    return Finish(t0);
  }

 private:
  SelfCalibrationReport Finish(double t0) {
    report_.sim_s = robot_->arm().time_s() - t0;
    const int min_obs = calibrator_.options().min_observations;
    const int used = static_cast<int>(report_.observations.size() - report_.outliers.size());
    if (used < min_obs) {
      report_.status = SelfCalibrationStatus::kTooFewObservations;
      report_.calibrated_urdf.clear();
      report_.fit.status = CalibrationStatus::kTooFewObservations;
      std::ostringstream m;
      m << used << " observation(s) used from " << report_.poses_visited
        << " pose(s), fewer than " << min_obs << ": the model is unchanged";
      GrowSummary(m);
      report_.message = m.str();
    } else {
      report_.status = SelfCalibrationStatus::kOk;
      std::ostringstream m;
      m << report_.observations.size() << " observations (" << report_.outliers.size()
        << " left out as outliers), fit " << ToString(report_.fit.status);
      GrowSummary(m);
      report_.message = m.str();
    }
    return std::move(report_);
  }

  // ---- find the hand first, then grow (find_first) ----

  void GrowSummary(std::ostringstream& m) const {
    if (!o_.find_first) return;
    m << "; head scan " << report_.scan_captures << " frame(s)";
    if (!report_.grew) {
      m << "; candidates refused: " << report_.rejected_view << " no view, " << report_.rejected_collision
        << " in collision, " << report_.rejected_motion << " motion";
      return;
    }
    m << ", far from the model: grew over " << report_.poses_visited << " pose(s) ("
      << report_.poses_unseen << " unseen; candidates refused: " << report_.rejected_view
      << " no view, " << report_.grow_rejected_self << " self, " << report_.grow_rejected_seen
      << " not seen free: " << unseen_moved_ << " moved unseen, " << surface_hit_
      << " a surface), last innovation " << 1e3 * report_.last_innovation_m << " mm";
  }

  // The head scans its range with the arm still (nothing but the head moves): whole frames,
  // the poses nearest the estimate's predicted view first, until scan_observations are made.
  void ScanAtStart(const Eigen::VectorXd& q_start) {
    const Eigen::Vector2d h_start = HeadEncoders();
    const Eigen::Vector2d h0 = ViewOf(q_start).value_or(h_start);
    std::vector<Eigen::Vector2d> grid;
    for (double y : o_.scan_yaw_rad)
      for (double p : o_.scan_pitch_rad) grid.emplace_back(y, p);
    std::stable_sort(grid.begin(), grid.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return (a - h0).norm() < (b - h0).norm();
    });
    int seen = 0;
    for (const Eigen::Vector2d& h : grid) {
      if (!MoveHead(h)) {
        failed_ = true;
        return;
      }
      ++report_.scan_captures;
      if (!CaptureObservation(std::nullopt, false)) continue;
      report_.scan_seen = ++seen;
      if (seen == 1) {
        const CalibrationObservation& ob = report_.observations.back();
        const Eigen::Isometry3d X = guide_.PredictTagInCamera(Eigen::VectorXd(), ob.q_arm, ob.q_head, ob.tag_id);
        const double et = (X.translation() - ob.X_CT.translation()).norm();
        const double er = Eigen::AngleAxisd(X.linear().transpose() * ob.X_CT.linear()).angle();
        report_.grew = et > o_.far_threshold_m || er > o_.far_threshold_rad;
        // Near the model: the rounds as before (their first pose the passing candidate
        // nearest the start), this observation among theirs.
        if (!report_.grew) {
          report_.observations.clear();  // the rounds as without the scan
          frame_.reset();
          if (!MoveHead(h_start)) failed_ = true;  // the head where the rounds expect it
          return;
        }
      }
      if (seen >= o_.scan_observations) break;
    }
    if (seen > 0 && report_.grew) seen_.push_back(q_start);
  }

  // Sample points of the arm (the right arm's links below rightShoulder1, their origins and
  // the midpoints to their parents) at q_arm, in the estimate's frame.
  void ArmPoints(const Eigen::VectorXd& q_arm, const Eigen::Vector2d& h, std::vector<Eigen::Vector3d>* out) {
    const ik::RobotModel& m = est_->model;
    m.ForwardKinematicsAllLinks(FullQ(m, q_arm, h), &fk_);
    out->clear();
    for (const auto& [l, parent] : arm_links_) {
      out->push_back(fk_[l].translation());
      if (parent >= 0) out->push_back(0.5 * (fk_[l].translation() + fk_[parent].translation()));
    }
  }
  Eigen::Isometry3d CameraPose(const Eigen::VectorXd& q_arm, const Eigen::Vector2d& h) {
    const ik::RobotModel& m = est_->model;
    m.ForwardKinematicsAllLinks(FullQ(m, q_arm, h), &fk_);
    return fk_[m.link_index(calibrator_.options().camera_link)];
  }

  // The foreign depth of the last seen frame: the robot's pixels removed by the estimate's self
  // filter (padded by the uncertainty), for the seen-free test.
  void UpdateForeignDepth(double u) {
    if (!frame_) return;
    perception::SelfFilterOptions fo;
    fo.padding_m = std::max(fo.padding_m, u);
    const perception::SelfFilter filter(est_->model, fo);
    const Eigen::Isometry3d X_WC = CameraPose(frame_q_, frame_h_);
    foreign_ = filter.Apply(frame_->depth_m, frame_->intrinsics, X_WC, FullQ(est_->model, frame_q_, frame_h_));
    foreign_X_CW_ = X_WC.inverse();
  }

  // (b) of the grow test: every sample point at q_arm (a sphere of radius r) in the last frame's
  // view, with no foreign surface inside its sphere or in front of it.
  bool SeenFree(const Eigen::VectorXd& q_arm, double r, const std::vector<Eigen::Vector3d>& p0) {
    if (foreign_.empty()) return false;
    ArmPoints(q_arm, frame_h_, &pts_);
    const perception::Intrinsics& K = frame_->intrinsics;
    for (size_t i = 0; i < pts_.size(); ++i) {
      const Eigen::Vector3d& p_W = pts_[i];
      const Eigen::Vector3d p = foreign_X_CW_ * p_W;
      const Eigen::Vector2d c = K.Project(p);
      const double rho = K.fx * r / std::max(1e-3, p.z() - r);
      if (!point_in_hand_[i] || p.z() < r + 0.05 ||
          !(c.x() >= 0 && c.y() >= 0 && c.x() <= foreign_.cols - 1 && c.y() <= foreign_.rows - 1)) {
        // Not the hand (the estimate places only what the tags pin: its other links' pixels
        // may be the world arm's), or outside the frame: not judged by the frame; it may move
        // at most grow_unseen_move_m from the anchor.
        if ((p_W - p0[i]).norm() > o_.grow_unseen_move_m) {
          ++unseen_moved_;
          return false;
        }
        continue;
      }
      // The sphere's window, clipped to the frame (the part outside it is not seen).
      const int u0 = std::max(0, static_cast<int>(std::floor(c.x() - rho)));
      const int u1 = std::min(foreign_.cols - 1, static_cast<int>(std::ceil(c.x() + rho)));
      const int v0 = std::max(0, static_cast<int>(std::floor(c.y() - rho)));
      const int v1 = std::min(foreign_.rows - 1, static_cast<int>(std::ceil(c.y() + rho)));
      for (int v = v0; v <= v1; v += 2) {
        const float* row = foreign_.ptr<float>(v);
        for (int u = u0; u <= u1; u += 2) {
          const double d = row[u];
          if (!(d > 0)) continue;  // the robot's own pixel, or no return
          const Eigen::Vector3d P((u - K.cx) / K.fx * d, (v - K.cy) / K.fy * d, d);
          // The ray through this pixel passes within r of p: a surface on it before the
          // sphere's far side hides the sphere or is inside it.
          const Eigen::Vector3d ray = P / P.norm();
          const double along = p.dot(ray);
          if ((p - along * ray).norm() > r) continue;
          if (P.norm() < along + r) {
            ++surface_hit_;
            return false;
          }
        }
      }
    }
    return true;
  }

  // The grow test of the move anchor -> overshoot -> q: (a) and (b) along both legs.
  // Growing, only the joints that go down overshoot (a joint going up arrives from below, and
  // one that stays keeps its gear's side): the moves stay small.
  Eigen::VectorXd GrowOvershoot(const Eigen::VectorXd& a, const Eigen::VectorXd& q) const {
    const Eigen::VectorXd full = Overshoot(q);
    Eigen::VectorXd u = q;
    for (int i = 0; i < q.size(); ++i)
      if (q[i] < a[i]) u[i] = full[i];
    return u;
  }

  bool GrowMoveOk(const Eigen::VectorXd& a, const Eigen::VectorXd& q, double* disp) {
    const Eigen::VectorXd ov = GrowOvershoot(a, q);
    std::vector<Eigen::Vector3d> p0;
    ArmPoints(a, frame_h_, &p0);
    std::vector<Eigen::VectorXd> samples;
    const int n = std::max(1, o_.grow_path_samples);
    for (int k = 1; k <= n; ++k) samples.push_back(a + (ov - a) * (double(k) / n));
    for (int k = 1; k <= n; ++k) samples.push_back(ov + (q - ov) * (double(k) / n));
    double d = 0;
    for (const Eigen::VectorXd& s : samples) {
      ArmPoints(s, frame_h_, &pts_);
      for (size_t i = 0; i < pts_.size(); ++i) d = std::max(d, (pts_[i] - p0[i]).norm());
    }
    *disp = d;
    const double u = o_.grow_min_u_m + rel_ * d;
    est_->checker->SetStationaryConfiguration(FullQ(est_->model, a, HeadEncoders()));
    // Where the estimate finds the anchor (a pose the world arm stands at) closer than the
    // clearance, its body model is that far off there: the move may not bring the arm closer.
    const double d_a = est_->checker->Distance(ChainQ(a), &*est_->ctx).distance_m;
    const double need = std::min(d_a, o_.min_clearance_m + u);
    for (const Eigen::VectorXd& s : samples)
      if (est_->checker->Distance(ChainQ(s), &*est_->ctx).distance_m < need) {
        ++report_.grow_rejected_self;
        return false;
      }
    for (const Eigen::VectorXd& s : samples)
      if (!SeenFree(s, o_.grow_link_radius_m + u, p0)) {
        ++report_.grow_rejected_seen;
        return false;
      }
    return true;
  }

  SelfCalibrationReport GrowAndReturn(double t0) {
    std::vector<Eigen::VectorXd> chain = {visited_[0]};  // the seen poses, each from the last
    if (seen_.empty()) return Finish(t0);                // the scan saw nothing: model unchanged
    rel_ = o_.grow_rel0;
    GrowRefit();
    double step = o_.grow_step0_rad;
    const int nj = static_cast<int>(lo_.size());
    int cursor = 0;
    for (int k = 0; k < o_.grow_poses && step >= 0.01; ++k) {
      const Eigen::VectorXd a = chain.back();
      // Candidates with a predicted view, the best view first (the tag turned to the camera and
      // brought to the image centre), the first that passes the grow test.
      std::vector<std::pair<double, Eigen::VectorXd>> cands;
      for (int c = 0; c < o_.grow_candidates; ++c) {
        Eigen::VectorXd q = a;
        if (c < 2 * nj) {  // one joint, distal first, + then -
          const int j = nj - 1 - (cursor + c / 2) % nj;
          q[j] = std::clamp(a[j] + ((c % 2) ? -step : step), lo_[j], hi_[j]);
          if (std::abs(q[j] - a[j]) < step / 2) continue;
        } else {  // every joint within the step
          for (int j = 0; j < nj; ++j) q[j] = std::clamp(a[j] + rng_.Uniform(-step, step), lo_[j], hi_[j]);
        }
        const std::optional<Eigen::Vector2d> view = ViewOf(q);
        if (!view) {
          ++report_.rejected_view;
          continue;
        }
        cands.emplace_back(*ViewScore(q, *view), q);
      }
      std::stable_sort(cands.begin(), cands.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
      std::optional<Eigen::VectorXd> best;
      double disp = 0;
      for (const auto& [score, q] : cands)
        if (GrowMoveOk(a, q, &disp)) {
          best = q;
          break;
        }
      if (!best) {
        step /= 2;
        continue;
      }
      ++cursor;
      if (!MoveTo(GrowOvershoot(a, *best)) || !MoveTo(*best)) return Fail("a calibration move did not end");
      visited_.push_back(*best);
      ++report_.poses_visited;
      const Eigen::Vector3d tag_before = PredictedTag(a);
      const size_t n_obs = report_.observations.size();
      const bool seen = Observe(*best);
      if (failed_) return Fail("a head move did not end");
      if (seen) {
        // The innovation: the estimate's error before this observation's re-fit, relative to
        // how far the estimate moved the tag.
        const CalibrationObservation& ob = report_.observations[n_obs];
        const Eigen::Isometry3d X = PredictedTagInCamera(ob);
        report_.last_innovation_m = (X.translation() - ob.X_CT.translation()).norm();
        const double moved = std::max(1e-3, (PredictedTag(*best) - tag_before).norm());
        rel_ = std::clamp(o_.grow_uncertainty_factor * report_.last_innovation_m / moved, o_.grow_rel_min,
                          o_.grow_rel_max);
        seen_.push_back(*best);
        chain.push_back(*best);
        SecondView(*best, k);
        GrowRefit();
        step = std::min(o_.grow_step_max_rad, step * o_.grow_step_factor);
      } else {
        ++report_.poses_unseen;
        // Back the way it came (both legs were tested), then a smaller step.
        if (!MoveTo(GrowOvershoot(a, *best)) || !MoveTo(a)) return Fail("a calibration move did not end");
        step /= 2;
      }
    }
    // Back to the start the way it came: each seen pose's legs, reversed.
    for (size_t i = chain.size() - 1; i > 0; --i)
      if (!MoveTo(GrowOvershoot(chain[i - 1], chain[i])) || !MoveTo(chain[i - 1]))
        return Fail("the move back to the start did not end");
    return Finish(t0);
  }

  // The estimate's tag (the first tag link) in its base frame at q_arm, head at home.
  Eigen::Vector3d PredictedTag(const Eigen::VectorXd& q_arm) {
    const ik::RobotModel& m = est_->model;
    m.ForwardKinematicsAllLinks(FullQ(m, q_arm, Eigen::Vector2d::Zero()), &fk_);
    return fk_[m.link_index(calibrator_.options().tag_links.begin()->second)].translation();
  }
  Eigen::Isometry3d PredictedTagInCamera(const CalibrationObservation& ob) {
    const ik::RobotModel& m = est_->model;
    m.ForwardKinematicsAllLinks(FullQ(m, ob.q_arm, ob.q_head), &fk_);
    return fk_[m.link_index(calibrator_.options().camera_link)].inverse() *
           fk_[m.link_index(calibrator_.options().tag_links.at(ob.tag_id))];
  }

  // Growing: a second observation of the pose from another head pose (the head chain is seen
  // only through the head poses observed from; the look and the servo point it elsewhere): the
  // first of the head offsets grow_head_offsets_rad (cycled from k) from which the estimate
  // predicts the tag in the image; the head then goes back to the last frame's pose.
  void SecondView(const Eigen::VectorXd& q, int k) {
    const Eigen::Vector2d h0 = HeadEncoders();
    const auto& hm = robot_->head_motors();
    const int n = static_cast<int>(o_.grow_head_offsets_rad.size());
    for (int i = 0; i < n; ++i) {
      Eigen::Vector2d h = h0 + o_.grow_head_offsets_rad[(k + i) % n];
      for (int j = 0; j < 2; ++j) h[j] = std::clamp(h[j], hm[j].min_position_rad, hm[j].max_position_rad);
      if ((h - h0).norm() < 0.05 || !ViewScore(q, h)) continue;
      const std::optional<perception::RgbdFrame> keep = frame_;
      const Eigen::VectorXd keep_q = frame_q_;
      const Eigen::Vector2d keep_h = frame_h_;
      if (!MoveHead(h)) {
        failed_ = true;
        return;
      }
      CaptureObservation(std::nullopt, false);
      frame_ = keep, frame_q_ = keep_q, frame_h_ = keep_h;  // the grow test keeps its frame
      if (!MoveHead(h0)) failed_ = true;
      return;
    }
  }

  void GrowRefit() {
    Refit();
    UpdateForeignDepth(o_.grow_min_u_m);
  }

  SelfCalibrationReport Fail(const std::string& why) {
    report_.status = SelfCalibrationStatus::kMoveFailed;
    report_.message = why;
    report_.sim_s = 0;
    return std::move(report_);
  }

  void SetEstimate(const ik::RobotModel& m) {
    est_ = std::make_unique<Estimate>(Estimate{m, nullptr, std::nullopt});
    collision::CheckerOptions co;
    co.tip_link = kGraspLink;
    // No sphere pre-check: its clearance tables are built per stationary configuration, and
    // the head moves for every candidate (the tables cost more than the few checks they save).
    co.sphere_precheck = false;
    // Growing: the estimate's base frame is not observed (only camera vs hand is), so the
    // keep-out box is not placed by it; the seen-free test stands for it.
    est_->checker = std::make_unique<collision::CollisionChecker>(
        est_->model, geometry_, acm_, report_.grew ? &empty_world_ : &keepout_, co);
    est_->ctx.emplace(est_->checker->MakeContext());
    chain_q_.clear();
    for (const std::string& j : est_->checker->chain().joint_names())
      chain_q_.push_back(static_cast<int>(std::find(calibrator_.options().arm_joints.begin(),
                                                    calibrator_.options().arm_joints.end(), j) -
                                          calibrator_.options().arm_joints.begin()));
  }

  // After a round: the fit of every observation so far (fewer than min_observations too: the
  // prior keeps it near the model, and it guides the next round's poses).
  // With 4 observations or more, an observation whose residual after the fit exceeds
  // max(outlier_min, outlier_factor x the median) (translation or rotation) is left out and the
  // rest fitted again (a tag pose gone wrong: a flipped PnP, a depth plane off the plate).
  void Refit() {
    if (report_.observations.empty()) return;
    const auto& all = report_.observations;
    // Growing: each fit starts from the last one's corrections (one observation more).
    Eigen::VectorXd c0;
    if (report_.grew && report_.fit.corrections.size() * 6 == static_cast<size_t>(guide_.num_parameters())) {
      c0.resize(guide_.num_parameters());
      for (size_t j = 0; j < report_.fit.corrections.size(); ++j)
        c0.segment<6>(6 * static_cast<int>(j)) = report_.fit.corrections[j];
    }
    CalibrationResult fit = guide_.Fit(all, c0);
    report_.outliers.clear();
    if (all.size() >= 4) {
      Eigen::VectorXd c(guide_.num_parameters());
      for (size_t j = 0; j < fit.corrections.size(); ++j) c.segment<6>(6 * static_cast<int>(j)) = fit.corrections[j];
      std::vector<double> et, er;
      for (const auto& ob : all) {
        const Eigen::Isometry3d X = guide_.PredictTagInCamera(c, ob.q_arm, ob.q_head, ob.tag_id);
        et.push_back((X.translation() - ob.X_CT.translation()).norm());
        er.push_back(Eigen::AngleAxisd(X.linear().transpose() * ob.X_CT.linear()).angle());
      }
      auto median = [](std::vector<double> v) {
        std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
        return v[v.size() / 2];
      };
      const double lt = std::max(o_.outlier_min_m, o_.outlier_factor * median(et));
      const double lr = std::max(o_.outlier_min_rad, o_.outlier_factor * median(er));
      std::vector<CalibrationObservation> kept;
      for (size_t i = 0; i < all.size(); ++i) {
        if (et[i] > lt || er[i] > lr) {
          report_.outliers.push_back(static_cast<int>(i));
        } else {
          kept.push_back(all[i]);
        }
      }
      if (!report_.outliers.empty()) fit = guide_.Fit(kept, c0);
    }
    report_.fit = fit;
    report_.calibrated_urdf = CalibratedUrdf(urdf_, report_.fit, model_.name());
    SetEstimate(ik::RobotModel::FromUrdfString(report_.calibrated_urdf, "calibrated " + model_.name(),
                                               base_dir_));
  }

  // ---- robot I/O ----
  Eigen::VectorXd ArmEncoders() const {
    std::vector<MotorState> s;
    robot_->arm().States(&s);
    Eigen::VectorXd q(static_cast<int>(arm_motor_.size()));
    for (size_t i = 0; i < arm_motor_.size(); ++i) q[static_cast<int>(i)] = s[arm_motor_[i]].position_rad;
    return q;
  }
  Eigen::Vector2d HeadEncoders() const {
    std::vector<MotorState> h;
    robot_->HeadStates(&h);
    return {h[0].position_rad, h[1].position_rad};
  }
  bool Wait() {
    for (double t = 0; t < o_.max_move_s; t += o_.settle_dt_s) {
      std::vector<MotorState> s, h;
      robot_->arm().States(&s);
      robot_->HeadStates(&h);
      bool moving = false;
      for (const auto& m : s) moving = moving || m.moving;
      for (const auto& m : h) moving = moving || m.moving;
      if (!moving) return true;
      robot_->arm().Advance(o_.settle_dt_s);
    }
    return false;
  }
  bool MoveTo(const Eigen::VectorXd& q_arm) {
    ArmBackend& arm = robot_->arm();
    std::vector<MotorState> s;
    arm.States(&s);
    Eigen::VectorXd t(arm.num_motors()), v(arm.num_motors());
    for (int i = 0; i < arm.num_motors(); ++i) {
      t[i] = s[i].position_rad;
      v[i] = o_.speed_fraction * arm.motors()[i].max_velocity_rad_s;
    }
    for (size_t i = 0; i < arm_motor_.size(); ++i) t[arm_motor_[i]] = q_arm[static_cast<int>(i)];
    arm.SetSyncPositions(t, v);
    return Wait();
  }
  bool MoveHead(const Eigen::Vector2d& h) {
    const auto& hm = robot_->head_motors();
    Eigen::VectorXd t(2), v(2);
    for (int i = 0; i < 2; ++i) {
      t[i] = std::clamp(h[i], hm[i].min_position_rad, hm[i].max_position_rad);
      v[i] = o_.speed_fraction * hm[i].max_velocity_rad_s;
    }
    robot_->SetHeadPositions(t, v);
    return Wait();
  }
  Eigen::VectorXd Overshoot(const Eigen::VectorXd& q) const {
    Eigen::VectorXd u = q;
    for (int i = 0; i < q.size(); ++i) {
      const ik::Joint& jt = model_.joint(model_.joint_index(calibrator_.options().arm_joints[i]));
      const double over = std::max(o_.overshoot_min_rad, o_.overshoot_band_factor * band_[i]);
      u[i] = std::max(jt.lower, q[i] - over);
    }
    return u;
  }
  // Each leg recorded (where it started, the head during it) for the way back.
  bool MoveFromBelow(const Eigen::VectorXd& q) {
    for (const Eigen::VectorXd& to : {Overshoot(q), q}) {
      way_out_.push_back({ArmEncoders(), HeadEncoders()});
      if (!MoveTo(to)) return false;
    }
    return true;
  }

  // ---- the estimate's predictions ----
  Eigen::VectorXd ChainQ(const Eigen::VectorXd& q_arm) const {
    Eigen::VectorXd c(static_cast<int>(chain_q_.size()));
    for (size_t i = 0; i < chain_q_.size(); ++i) c[static_cast<int>(i)] = q_arm[chain_q_[i]];
    return c;
  }
  bool MotionFree(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    return est_->checker->CheckMotion(ChainQ(a), ChainQ(b), o_.check_step_m, &*est_->ctx).valid;
  }
  Eigen::VectorXd FullQ(const ik::RobotModel& m, const Eigen::VectorXd& q_arm,
                        const Eigen::Vector2d& h) const {
    Eigen::VectorXd q = m.home_configuration();
    const auto& names = calibrator_.options().arm_joints;
    for (size_t i = 0; i < names.size(); ++i) q[m.joint(m.joint_index(names[i])).q_index] = q_arm[static_cast<int>(i)];
    const auto& hn = calibrator_.options().head_joints;
    q[m.joint(m.joint_index(hn[0])).q_index] = h[0];
    q[m.joint(m.joint_index(hn[1])).q_index] = h[1];
    return q;
  }
  // The head pose that shows a tag at q_arm (estimate), or nothing: the head pointed at a tag
  // (PointHeadAt, not at a limit); growing, first the head where the last seen frame was taken
  // (the estimate is best there, and the head need not reach a pointing pose).
  std::optional<Eigen::Vector2d> ViewOf(const Eigen::VectorXd& q_arm) const {
    const ik::RobotModel& m = est_->model;
    if (report_.grew && frame_) {
      // Growing: the last frame's head pose first, then the second views' offsets from it.
      if (ViewScore(q_arm, frame_h_)) return frame_h_;
      const auto& hm = robot_->head_motors();
      for (const Eigen::Vector2d& off : o_.grow_head_offsets_rad) {
        Eigen::Vector2d h = frame_h_ + off;
        for (int j = 0; j < 2; ++j) h[j] = std::clamp(h[j], hm[j].min_position_rad, hm[j].max_position_rad);
        if (ViewScore(q_arm, h)) return h;
      }
    }
    std::vector<Eigen::Isometry3d> X;
    m.ForwardKinematicsAllLinks(FullQ(m, q_arm, Eigen::Vector2d::Zero()), &X);
    for (const auto& [id, link] : calibrator_.options().tag_links) {
      const Eigen::Vector3d p_W = X[m.link_index(link)].translation();
      const HeadAim aim = PointHeadAt(m, p_W, calibrator_.options().camera_link);
      if (aim.at_limit) continue;
      if (ViewScore(q_arm, aim.head_q, link)) return aim.head_q;
    }
    return std::nullopt;
  }
  // A tag (`only`: that link's; empty: any) faces the camera at (q_arm, h) by the estimate:
  // min_distance_m..max_distance_m ahead, its normal within acos(min_view_cos) of the ray
  // (growing: grow_min_view_cos), its corners image_margin_px inside the image. The score (the
  // best tag's): the cosine less the centre's distance from the image centre over the width.
  std::optional<double> ViewScore(const Eigen::VectorXd& q_arm, const Eigen::Vector2d& h,
                                  const std::string& only = "") const {
    const double min_cos = report_.grew ? o_.grow_min_view_cos : o_.min_view_cos;
    const int margin = report_.grew ? std::min(o_.image_margin_px, 8) : o_.image_margin_px;
    std::optional<double> best;
    const ik::RobotModel& m = est_->model;
    const perception::Intrinsics& K = camera_;
    std::vector<Eigen::Isometry3d> Xh;
    m.ForwardKinematicsAllLinks(FullQ(m, q_arm, h), &Xh);
    for (const auto& [id, link] : calibrator_.options().tag_links) {
      if (!only.empty() && link != only) continue;
      const Eigen::Isometry3d X_CT =
          Xh[m.link_index(calibrator_.options().camera_link)].inverse() * Xh[m.link_index(link)];
      const double d = X_CT.translation().norm();
      if (X_CT.translation().z() < o_.min_distance_m || d > o_.max_distance_m) continue;
      const double cosv = X_CT.linear().col(2).dot(X_CT.translation() / d);
      if (cosv < min_cos) continue;
      const double s = o_.detector.tag_size_m / 2;
      bool inside = true;
      for (const Eigen::Vector3d& c : {Eigen::Vector3d(-s, -s, 0), Eigen::Vector3d(s, -s, 0),
                                      Eigen::Vector3d(s, s, 0), Eigen::Vector3d(-s, s, 0)}) {
        const Eigen::Vector3d p = X_CT * c;
        const Eigen::Vector2d px = K.Project(p);
        inside = inside && p.z() > 0 && px.x() >= margin && px.y() >= margin &&
                 px.x() <= K.width - 1 - margin && px.y() <= K.height - 1 - margin;
      }
      if (!inside) continue;
      const Eigen::Vector2d c = K.Project(X_CT.translation());
      const double score = cosv - (c - Eigen::Vector2d(K.cx, K.cy)).norm() / K.width;
      if (!best || score > *best) best = score;
    }
    return best;
  }

  std::optional<Eigen::VectorXd> Candidate(size_t round) {
    const double spread = o_.round_spread_rad[std::min(round, o_.round_spread_rad.size() - 1)];
    const Eigen::VectorXd from = ArmEncoders();
    // Anchors: the poses where a tag was seen; none yet: the passing candidate nearest the
    // start over all draws (the first pose), then the first passing uniform draw.
    const bool anchored = !seen_.empty();
    const bool first = visited_.size() == 1;
    std::optional<Eigen::VectorXd> best;
    double best_d = 1e18;
    for (int k = 0; k < o_.candidates_per_pose; ++k) {
      // Anchored: uniform within the spread of a visited pose (drawn), inside the limits.
      Eigen::VectorXd q(static_cast<int>(lo_.size()));
      const Eigen::VectorXd* a = nullptr;
      if (anchored) {
        const size_t v = static_cast<size_t>(rng_.Uniform01() * seen_.size());
        a = &seen_[std::min(v, seen_.size() - 1)];
      }
      for (int i = 0; i < q.size(); ++i) {
        const double l = a ? std::max(lo_[i], (*a)[i] - spread) : lo_[i];
        const double h = a ? std::min(hi_[i], (*a)[i] + spread) : hi_[i];
        q[i] = rng_.Uniform(l, h);
      }
      const double d_start = (q - visited_[0]).cwiseAbs().maxCoeff();
      if (first && d_start >= best_d) continue;
      const std::optional<Eigen::Vector2d> view = ViewOf(q);
      if (!view && ++report_.rejected_view) continue;
      // The head where it will look from (the head's links against the arm).
      est_->checker->SetStationaryConfiguration(FullQ(est_->model, q, *view));
      // The pose (and its overshoot) clear by min_clearance_m: a pose the model finds clear by
      // less than the world's error may touch in the world, where the arm waits for captures.
      if (est_->checker->Distance(ChainQ(q), &*est_->ctx).distance_m < o_.min_clearance_m &&
          ++report_.rejected_collision)
        continue;
      if (est_->checker->Distance(ChainQ(Overshoot(q)), &*est_->ctx).distance_m < o_.min_clearance_m &&
          ++report_.rejected_collision)
        continue;
      // The arm moves with the head where it is now.
      est_->checker->SetStationaryConfiguration(FullQ(est_->model, q, HeadEncoders()));
      const Eigen::VectorXd u = Overshoot(q);
      if ((!MotionFree(from, u) || !MotionFree(u, q)) && ++report_.rejected_motion) continue;
      if (!first) return q;
      best_d = d_start;
      best = q;
    }
    return best;
  }

  // The window around the tag `id` the estimate predicts at (q_arm, h): the corners' bounding
  // box grown by window_margin_px, or nothing when it is not wholly inside the image.
  std::optional<cv::Rect> Window(const Eigen::VectorXd& q_arm, const Eigen::Vector2d& h) const {
    const ik::RobotModel& m = est_->model;
    std::vector<Eigen::Isometry3d> X;
    m.ForwardKinematicsAllLinks(FullQ(m, q_arm, h), &X);
    const Eigen::Isometry3d X_WC = X[m.link_index(calibrator_.options().camera_link)];
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    const double s = o_.detector.tag_size_m / 2;
    for (const auto& [id, link] : calibrator_.options().tag_links) {
      const Eigen::Isometry3d X_CT = X_WC.inverse() * X[m.link_index(link)];
      for (const Eigen::Vector3d& c : {Eigen::Vector3d(-s, -s, 0), Eigen::Vector3d(s, -s, 0),
                                       Eigen::Vector3d(s, s, 0), Eigen::Vector3d(-s, s, 0)}) {
        const Eigen::Vector3d p = X_CT * c;
        if (p.z() <= 0) continue;
        const Eigen::Vector2d px = camera_.Project(p);
        x0 = std::min(x0, px.x()), y0 = std::min(y0, px.y());
        x1 = std::max(x1, px.x()), y1 = std::max(y1, px.y());
      }
    }
    const int mg = o_.window_margin_px;
    const int a = static_cast<int>(std::floor(x0)) - mg, b = static_cast<int>(std::floor(y0)) - mg;
    const int c = static_cast<int>(std::ceil(x1)) + mg, d = static_cast<int>(std::ceil(y1)) + mg;
    if (!(x1 > x0) || a < 0 || b < 0 || c >= camera_.width || d >= camera_.height) return std::nullopt;
    return cv::Rect(a, b, c - a + 1, d - b + 1);
  }

  // The best known tag in a frame (largest square, reprojection within the bound), or null.
  const perception::TagDetection* Best(const std::vector<perception::TagDetection>& dets) const {
    const perception::TagDetection* best = nullptr;
    double best_area = 0;
    for (const auto& d : dets) {
      if (!calibrator_.options().tag_links.count(d.id)) continue;
      if (d.reprojection_error_px > o_.max_reprojection_px) continue;
      const Eigen::Vector2d a = d.corners_px[2] - d.corners_px[0], b = d.corners_px[3] - d.corners_px[1];
      const double area = 0.5 * std::abs(a.x() * b.y() - a.y() * b.x());
      if (area > best_area) best_area = area, best = &d;
    }
    return best;
  }

  // Captures and detects at the current arm pose; adds an observation when a tag is seen: the
  // window the estimate predicts, then the whole frame, then the head search (whole frames).
  bool Observe(const Eigen::VectorXd& q_motor) {
    const std::optional<Eigen::Vector2d> view = ViewOf(q_motor);
    const Eigen::Vector2d h0 = view.value_or(HeadEncoders());
    std::vector<Eigen::Vector2d> tries = {Eigen::Vector2d::Zero()};
    const std::vector<Eigen::Vector2d> rings =
        o_.search_offsets_rad.empty() ? ServoOptions::DefaultSearchOffsets() : o_.search_offsets_rad;
    // The head search for the first max_searched_poses poses that need it (its captures are
    // the routine's main cost where the model is far off).
    if (searches_ < o_.max_searched_poses) tries.insert(tries.end(), rings.begin(), rings.end());
    Eigen::VectorXd believed = ArmEncoders();
    for (int i = 0; i < believed.size(); ++i) believed[i] -= band_[i] / 2;
    const bool window = o_.use_window && !report_.grew;  // growing: whole frames (the grow test)
    for (size_t t = 0; t < tries.size(); ++t) {
      if (!MoveHead(h0 + tries[t])) {
        failed_ = true;
        return false;
      }
      const Eigen::Vector2d h = HeadEncoders();
      std::vector<std::optional<cv::Rect>> frames;  // a window (when predicted), the whole frame
      if (t == 0 && window) {
        const std::optional<cv::Rect> w = Window(believed, h);
        if (w) frames.push_back(w);
      }
      frames.push_back(std::nullopt);
      if (t == 1) ++searches_;
      for (const std::optional<cv::Rect>& roi : frames)
        if (CaptureObservation(roi, t > 0)) return true;
    }
    return false;
  }

  // One capture at the current arm and head encoders; an observation when a tag is seen (a
  // whole frame is kept for the grow test).
  bool CaptureObservation(const std::optional<cv::Rect>& roi, bool searched) {
    Eigen::VectorXd believed = ArmEncoders();
    for (int i = 0; i < believed.size(); ++i) believed[i] -= band_[i] / 2;
    const Eigen::Vector2d h = HeadEncoders();
    perception::RgbdFrame f = roi ? robot_->Capture(*roi) : robot_->Capture();
    ++report_.captures;
    const std::vector<perception::TagDetection> dets = detector_.Detect(f.color_bgr, f.intrinsics);
    const perception::TagDetection* best = Best(dets);
    if (!best) return false;
    CalibrationObservation ob;
    ob.X_CT = best->X_CT;
    RefineTagPoseWithDepth(*best, f.depth_m, f.intrinsics, &ob.X_CT);
    ob.tag_id = best->id;
    ob.q_head = h;
    // The believed outputs: every joint arrived from below, output = motor - band / 2.
    ob.q_arm = believed;
    report_.observations.push_back(ob);
    if (searched) ++report_.searched;
    if (!roi && o_.find_first) {
      frame_ = std::move(f);
      frame_q_ = believed;
      frame_h_ = h;
    }
    return true;
  }

  RobotIo* robot_;
  const ik::RobotModel& model_;
  const std::string& urdf_;
  std::string base_dir_;
  std::shared_ptr<const collision::RobotGeometry> geometry_;
  const collision::AllowedCollisionMatrix& acm_;
  SelfCalibrationOptions o_;
  KinematicCalibrator calibrator_, guide_;
  ik::SplitMix64 rng_;
  collision::World keepout_, empty_world_;
  std::unique_ptr<Estimate> est_;
  std::vector<int> arm_motor_, chain_q_;
  std::vector<double> lo_, hi_, band_;
  std::vector<Eigen::VectorXd> visited_, seen_;  // visited_[0]: the start
  struct Leg {
    Eigen::VectorXd from;  ///< arm encoders where the leg started
    Eigen::Vector2d head;  ///< head encoders during it
  };
  std::vector<Leg> way_out_;  // every arm move of the way out, in order
  perception::Intrinsics camera_;
  perception::TagDetector detector_;  // one detector: its family's tables are built once
  SelfCalibrationReport report_;
  bool failed_ = false;
  int searches_ = 0;  // poses that used the head search
  // Growing: the right arm's links (index, parent link in the set or -1), FK scratch, the last
  // seen whole frame (its believed arm outputs and head encoders) and its foreign depth.
  std::vector<std::pair<int, int>> arm_links_;
  std::vector<bool> point_in_hand_;  // per ArmPoints point: of the hand (the frame judges it)
  std::vector<Eigen::Isometry3d> fk_;
  std::vector<Eigen::Vector3d> pts_;
  std::optional<perception::RgbdFrame> frame_;
  Eigen::VectorXd frame_q_;
  Eigen::Vector2d frame_h_ = Eigen::Vector2d::Zero();
  cv::Mat foreign_;
  Eigen::Isometry3d foreign_X_CW_ = Eigen::Isometry3d::Identity();
  double rel_ = 0;
  int unseen_moved_ = 0, surface_hit_ = 0;  // the seen-free test's refusals, by reason
};

}  // namespace

const char* ToString(SelfCalibrationStatus status) {
  switch (status) {
    case SelfCalibrationStatus::kOk: return "ok";
    case SelfCalibrationStatus::kTooFewObservations: return "too_few_observations";
    case SelfCalibrationStatus::kMoveFailed: return "move_failed";
  }
  return "?";
}

CalibrationTruth CalibrationTruthError(const ik::RobotModel& model, const ik::RobotModel& world,
                                       const std::vector<CalibrationObservation>& observations,
                                       const CalibrationOptions& options) {
  auto in_camera = [&](const ik::RobotModel& m, const Eigen::VectorXd& q_arm, const Eigen::Vector2d& h) {
    Eigen::VectorXd q = m.home_configuration();
    for (size_t i = 0; i < options.arm_joints.size(); ++i)
      q[m.joint(m.joint_index(options.arm_joints[i])).q_index] = q_arm[static_cast<int>(i)];
    for (int i = 0; i < 2; ++i) q[m.joint(m.joint_index(options.head_joints[i])).q_index] = h[i];
    std::vector<Eigen::Isometry3d> X;
    m.ForwardKinematicsAllLinks(q, &X);
    return Eigen::Isometry3d(X[m.link_index(options.camera_link)].inverse() * X[m.link_index(kGraspLink)]);
  };
  auto mean = [&](const std::vector<std::pair<Eigen::VectorXd, Eigen::Vector2d>>& qs, double* em,
                  double* er) {
    if (qs.empty()) return;
    *em = *er = 0;
    for (const auto& [qa, h] : qs) {
      const Eigen::Isometry3d A = in_camera(model, qa, h), B = in_camera(world, qa, h);
      *em += (A.translation() - B.translation()).norm() / qs.size();
      *er += Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle() / qs.size();
    }
  };
  std::vector<std::pair<Eigen::VectorXd, Eigen::Vector2d>> at, mid;
  for (size_t i = 0; i < observations.size(); ++i) {
    at.emplace_back(observations[i].q_arm, observations[i].q_head);
    if (i > 0)
      mid.emplace_back(0.5 * (observations[i].q_arm + observations[i - 1].q_arm),
                       0.5 * (observations[i].q_head + observations[i - 1].q_head));
  }
  CalibrationTruth t;
  mean(at, &t.observed_m, &t.observed_rad);
  mean(mid, &t.midpoints_m, &t.midpoints_rad);
  return t;
}

SelfCalibrationReport RunSelfCalibration(RobotIo* robot, const ik::RobotModel& model,
                                         const std::string& model_urdf,
                                         const std::string& mesh_base_dir,
                                         std::shared_ptr<const collision::RobotGeometry> geometry,
                                         const collision::AllowedCollisionMatrix& acm,
                                         const SelfCalibrationOptions& options) {
  if (options.round_poses.empty() || options.round_spread_rad.empty())
    throw std::invalid_argument("SelfCalibrationOptions: round_poses and round_spread_rad must not be empty");
  for (int n : options.round_poses)
    if (n < 1) throw std::invalid_argument("SelfCalibrationOptions::round_poses: each must be >= 1");
  if (!(options.speed_fraction > 0 && options.speed_fraction <= 1))
    throw std::invalid_argument("SelfCalibrationOptions::speed_fraction must be in (0, 1]");
  if (!(options.settle_dt_s > 0) || !(options.max_move_s > 0) || !(options.check_step_m > 0))
    throw std::invalid_argument("SelfCalibrationOptions: settle_dt_s, max_move_s, check_step_m must be > 0");
  if (options.candidates_per_pose < 1)
    throw std::invalid_argument("SelfCalibrationOptions::candidates_per_pose must be >= 1");
  Routine r(robot, model, model_urdf, mesh_base_dir, std::move(geometry), acm, options);
  return r.Run();
}

}  // namespace shelly::executor
