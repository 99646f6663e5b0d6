#include "shelly/executor/visual_servo.h"

#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <chrono>
#include <ctime>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"

namespace shelly::executor {

const char* ToString(ServoStatus s) {
  switch (s) {
    case ServoStatus::kConverged: return "converged";
    case ServoStatus::kMaxCorrections: return "max_corrections";
    case ServoStatus::kTagLost: return "tag_lost";
    case ServoStatus::kIkFailed: return "ik_failed";
    case ServoStatus::kTimeout: return "timeout";
    case ServoStatus::kMoveFailed: return "move_failed";
    case ServoStatus::kMotionInvalid: return "motion_invalid";
    case ServoStatus::kOutOfTargetView: return "out_of_target_view";
  }
  return "unknown";
}

std::vector<Eigen::Vector2d> ServoOptions::DefaultSearchOffsets() {
  // Rings around the pointing pose, nearest first: about half a field of view apart (the view
  // is +-0.55 rad wide and +-0.43 rad high), out to 0.8 rad.
  std::vector<Eigen::Vector2d> out;
  for (const double r : {0.3, 0.6}) {
    for (int k = 0; k < 8; ++k) {
      const double a = k * M_PI / 4;
      out.emplace_back(r * std::cos(a), 0.8 * r * std::sin(a));
    }
  }
  for (int k = 0; k < 8; ++k) {
    const double a = (k + 0.5) * M_PI / 4;
    out.emplace_back(0.8 * std::cos(a), 0.65 * std::sin(a));
  }
  return out;
}

namespace {

// The servo's computing is measured in CPU time of the calling thread (IK, detection and FK run
// on it; the tag detector's worker threads are 1), not wall clock: max_compute_s bounds the
// work, and a loaded machine must not change where the servo stops (at load 12 the same
// observation took 225 ms of wall clock against 48 ms at load 2, and CI's loaded runs failed a
// sigma_r 0.05 case on the 2 s budget).
struct ThreadCpuClock {
  using duration = std::chrono::nanoseconds;
  using rep = duration::rep;
  using period = duration::period;
  using time_point = std::chrono::time_point<ThreadCpuClock>;
  static constexpr bool is_steady = true;
  static time_point now() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return time_point(duration(static_cast<rep>(ts.tv_sec) * 1000000000 + ts.tv_nsec));
  }
};
using Clock = ThreadCpuClock;
double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double RotationAngle(const Eigen::Matrix3d& R) {
  const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  return std::acos(c);
}

Eigen::Matrix3d Orthonormalize(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) *= -1;
    R = U * svd.matrixV().transpose();
  }
  return R;
}

void CheckOption(bool ok, const std::string& field, double value) {
  if (ok) return;
  std::ostringstream msg;
  msg << "ServoOptions: field '" << field << "' = " << value << " is out of range";
  throw BackendError(msg.str());
}

}  // namespace

Eigen::Isometry3d TrueTargetPose(const Eigen::Isometry3d& X_WG_target,
                                 const Eigen::Isometry3d& X_WC_model_h0,
                                 const Eigen::Isometry3d& X_WC_true_h0) {
  // X_CG*, the measurement in the camera's frame, placed by the true camera.
  return X_WC_true_h0 * (X_WC_model_h0.inverse() * X_WG_target);
}

PoseError ServoErrorOf(const Eigen::Isometry3d& X_WG_true,
                       const Eigen::Isometry3d& X_WG_target_true) {
  PoseError e;
  e.m = (X_WG_true.translation() - X_WG_target_true.translation()).norm();
  e.rad = RotationAngle(X_WG_true.linear().transpose() * X_WG_target_true.linear());
  return e;
}

IkAnswerUse UseOfIkAnswer(const ik::IkResult& r, const Eigen::VectorXd& seed, double accept_m,
                          double accept_rad) {
  if (r.converged()) return IkAnswerUse::kMove;
  const bool near = r.status != ik::IkStatus::kInvalidInput &&
                    r.status != ik::IkStatus::kUnreachable && r.translation_error_m <= accept_m &&
                    r.rotation_error_rad <= accept_rad;
  if (!near) return IkAnswerUse::kRefuseFar;
  const bool moves = r.q.size() == seed.size() && (r.q - seed).cwiseAbs().maxCoeff() > 1e-6;
  return moves ? IkAnswerUse::kMovePartial : IkAnswerUse::kRefuseStill;
}

TagDepthRefinement RefineTagPoseWithDepth(const perception::TagDetection& d, const cv::Mat& depth_m,
                                          const perception::Intrinsics& K, Eigen::Isometry3d* X_CT) {
  TagDepthRefinement out;
  if (depth_m.empty() || depth_m.type() != CV_32FC1 || depth_m.cols != K.width ||
      depth_m.rows != K.height)
    return out;
  // The diagonals' crossing: the projection of the tag's centre.
  const std::array<Eigen::Vector2d, 4>& q = d.corners_px;
  const Eigen::Vector2d r = q[2] - q[0], s2 = q[3] - q[1];
  const double den = r.x() * s2.y() - r.y() * s2.x();
  if (std::abs(den) < 1e-9) return out;
  const double t = ((q[1] - q[0]).x() * s2.y() - (q[1] - q[0]).y() * s2.x()) / den;
  const Eigen::Vector2d ctr = q[0] + t * r;
  // The pixels inside the detected square shrunk about its centre by kInside (clear of the
  // tag's blurred edges; the plate reaches 7.5 mm beyond the square on every side).
  constexpr double kInside = 0.9;
  std::array<Eigen::Vector2d, 4> poly;
  for (int k = 0; k < 4; ++k) poly[k] = ctr + kInside * (q[k] - ctr);
  double area2 = 0;  // twice the signed area: the polygon's winding
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d& p0 = poly[k];
    const Eigen::Vector2d& p1 = poly[(k + 1) % 4];
    area2 += p0.x() * p1.y() - p0.y() * p1.x();
  }
  if (std::abs(area2) < 8.0) return out;
  const double wind = area2 > 0 ? 1.0 : -1.0;
  auto inside = [&](double u, double v) {
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d e = poly[(k + 1) % 4] - poly[k];
      if (wind * (e.x() * (v - poly[k].y()) - e.y() * (u - poly[k].x())) < 0) return false;
    }
    return true;
  };
  double u0 = 1e18, v0 = 1e18, u1 = -1e18, v1 = -1e18;
  for (const Eigen::Vector2d& p : poly) {
    u0 = std::min(u0, p.x()), v0 = std::min(v0, p.y());
    u1 = std::max(u1, p.x()), v1 = std::max(v1, p.y());
  }
  const int iu0 = std::max(0, static_cast<int>(std::ceil(u0)));
  const int iv0 = std::max(0, static_cast<int>(std::ceil(v0)));
  const int iu1 = std::min(depth_m.cols - 1, static_cast<int>(std::floor(u1)));
  const int iv1 = std::min(depth_m.rows - 1, static_cast<int>(std::floor(v1)));
  const double uc = ctr.x(), vc = ctr.y();
  // 1/z is affine in (u, v) on a plane: least squares over the valid pixels, then once more
  // without those farther than 3 RMS (and 2 mm) from the first plane.
  Eigen::Vector3d plane = Eigen::Vector3d::Zero();
  double cut_m = std::numeric_limits<double>::infinity();
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
    int valid = 0, total = 0;
    double sq = 0;
    for (int v = iv0; v <= iv1; ++v) {
      const float* row_z = depth_m.ptr<float>(v);
      for (int u = iu0; u <= iu1; ++u) {
        if (!inside(u, v)) continue;
        ++total;
        const float z = row_z[u];
        if (!(z > 0)) continue;
        const Eigen::Vector3d row(u - uc, v - vc, 1.0);
        if (pass == 1) {
          const double res_m = z - 1.0 / plane.dot(row);
          if (!(std::abs(res_m) <= cut_m)) continue;
        }
        AtA += row * row.transpose();
        Atb += row / z;
        ++valid;
      }
    }
    if (pass == 0 && (valid * 2 < total || valid < 30)) {
      out.pixels = valid;
      return out;
    }
    if (valid < 30) return out;
    plane = AtA.ldlt().solve(Atb);
    out.pixels = valid;
    // The RMS of the depth about this plane (the next pass's cut).
    for (int v = iv0; v <= iv1; ++v) {
      const float* row_z = depth_m.ptr<float>(v);
      for (int u = iu0; u <= iu1; ++u) {
        const float z = row_z[u];
        if (!(z > 0) || !inside(u, v)) continue;
        const double res_m = z - 1.0 / plane.dot(Eigen::Vector3d(u - uc, v - vc, 1.0));
        if (std::abs(res_m) <= cut_m) sq += res_m * res_m;
      }
    }
    out.plane_rms_m = std::sqrt(sq / valid);
    cut_m = std::max(3.0 * out.plane_rms_m, 0.002);
  }
  if (!plane.allFinite() || !(plane.z() > 0)) return out;
  // The plane 1/Z = a (u - uc) + b (v - vc) + c is n . P = 1 with
  // n = (a fx, b fy, a (cx - uc) + b (cy - vc) + c), pointing away from the camera (n . P = 1 > 0):
  // the tag frame's z (into the plate).
  const Eigen::Vector3d n(plane.x() * K.fx, plane.y() * K.fy,
                          plane.x() * (K.cx - uc) + plane.y() * (K.cy - vc) + plane.z());
  auto on_plane = [&](const Eigen::Vector2d& px) {  // the pixel's ray met with the plane
    const Eigen::Vector3d ray((px.x() - K.cx) / K.fx, (px.y() - K.cy) / K.fy, 1.0);
    return Eigen::Vector3d(ray / n.dot(ray));
  };
  const Eigen::Vector3d p_C = on_plane(ctr);
  if (!(p_C.z() > 0) || !p_C.allFinite()) return out;
  const Eigen::Vector3d z_T = n.normalized();
  // The turn about z: the corners' rays met with the plane, the tag's square fitted to them in
  // the plane (2-D Procrustes about the centre). The square's corners in T: TL, TR, BR, BL.
  const double h = 0.5 * d.tag_size_m;
  const Eigen::Vector2d m_T[4] = {{-h, -h}, {h, -h}, {h, h}, {-h, h}};
  Eigen::Vector3d e1 = X_CT->linear().col(0) - z_T.dot(X_CT->linear().col(0)) * z_T;
  if (e1.norm() < 1e-6) e1 = z_T.unitOrthogonal();
  e1.normalize();
  const Eigen::Vector3d e2 = z_T.cross(e1);
  double sc = 0, ss = 0, side_sum = 0;
  Eigen::Vector2d p2[4];
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d P = on_plane(q[k]) - p_C;
    p2[k] = Eigen::Vector2d(P.dot(e1), P.dot(e2));
    sc += m_T[k].dot(p2[k]);
    ss += m_T[k].x() * p2[k].y() - m_T[k].y() * p2[k].x();
  }
  for (int k = 0; k < 4; ++k) side_sum += (p2[(k + 1) % 4] - p2[k]).norm();
  out.side_m = side_sum / 4;
  // The depth's plane must carry the corners onto a square of the tag's size (within 10 %):
  // else (a wrong plane, the tag partly hidden) PnP's pose is kept.
  if (!(std::abs(out.side_m - d.tag_size_m) <= 0.1 * d.tag_size_m)) return out;
  const double th = std::atan2(ss, sc);
  const Eigen::Vector3d x_T = std::cos(th) * e1 + std::sin(th) * e2;
  Eigen::Matrix3d R;
  R.col(0) = x_T;
  R.col(1) = z_T.cross(x_T);
  R.col(2) = z_T;
  X_CT->linear() = R;
  X_CT->translation() = p_C;
  out.refined = true;
  out.normal_used = true;
  return out;
}

HeadAim PointHeadAt(const ik::RobotModel& model, const Eigen::Vector3d& p_W,
                    const std::string& camera_link) {
  const ik::KinematicChain head(model, "base_link", camera_link);
  if (head.num_joints() != 2) {
    throw BackendError("PointHeadAt: the chain base_link -> " + camera_link + " has " +
                       std::to_string(head.num_joints()) + " joints, not 2 (yaw, pitch)");
  }
  if (!p_W.allFinite()) throw BackendError("PointHeadAt: the point is not finite");
  ik::ChainWorkspace ws = head.MakeWorkspace();
  auto residual = [&](const Eigen::Vector2d& h) {
    head.ForwardKinematics(h, &ws);
    const Eigen::Vector3d p_C = ws.X_RT.inverse() * p_W;
    // Angles off the optical axis (well defined behind the camera too).
    return Eigen::Vector2d(std::atan2(p_C.x(), p_C.z()), std::atan2(p_C.y(), p_C.z()));
  };
  HeadAim aim;
  Eigen::Vector2d h = Eigen::Vector2d::Zero();
  const Eigen::Vector2d lo = head.lower_limits(), hi = head.upper_limits();
  for (int it = 0; it < 30; ++it) {
    const Eigen::Vector2d r = residual(h);
    if (r.norm() < 1e-9) break;
    Eigen::Matrix2d J;
    for (int j = 0; j < 2; ++j) {
      Eigen::Vector2d d = h;
      d[j] += 1e-6;
      J.col(j) = (residual(d) - r) / 1e-6;
    }
    const Eigen::Vector2d step = -J.colPivHouseholderQr().solve(r);
    h = (h + step).cwiseMax(lo).cwiseMin(hi);
  }
  aim.head_q = h;
  aim.at_limit = residual(h).norm() > 1e-3;
  return aim;
}

ServoTarget ServoTargetFromCamera(const ik::RobotModel& model, const Eigen::Vector2d& head_q,
                                  const Eigen::Isometry3d& X_CG, const std::string& camera_link) {
  const ik::KinematicChain head(model, "base_link", camera_link);
  ServoTarget t;
  t.X_WG = head.TipPose(head_q) * X_CG;
  t.head_q = head_q;
  return t;
}

struct VisualServo::Impl {
  ik::RobotModel model;
  ServoOptions o;
  ik::KinematicChain arm_chain, head_chain;
  ik::LmIkSolver solver;
  ik::ChainWorkspace arm_ws, head_ws;
  Eigen::Isometry3d X_TG = Eigen::Isometry3d::Identity();  // == tags[0].X_TG
  int tag_link = -1;
  struct KnownTag {
    int id = 0;
    int link = -1;
    Eigen::Isometry3d X_TG = Eigen::Isometry3d::Identity();
  };
  std::vector<KnownTag> tags;  // tag_id, then more_tags
  perception::TagDetector detector;
  std::vector<Eigen::Isometry3d> X_RL;

  Impl(const ik::RobotModel& m, ServoOptions opt)
      : model(m),
        o(std::move(opt)),
        arm_chain(m, "base_link", o.grasp_link),
        head_chain(m, "base_link", o.camera_link),
        solver(arm_chain, IkOptionsOf(o)),
        arm_ws(arm_chain.MakeWorkspace()),
        head_ws(head_chain.MakeWorkspace()),
        tag_link(m.link_index(o.tag_link)),
        detector(o.detector) {
    if (head_chain.num_joints() != 2) {
      throw BackendError("VisualServo: the chain base_link -> " + o.camera_link +
                         " must have the two head joints");
    }
    // Each tag must be rigid with the grasp frame: the same X_TG at home and at the limits' mid.
    const int g = m.link_index(o.grasp_link);
    std::vector<std::pair<int, std::string>> named = {{o.tag_id, o.tag_link}};
    for (const ServoOptions::Tag& t : o.more_tags) named.push_back({t.tag_id, t.tag_link});
    Eigen::VectorXd qs[2] = {m.home_configuration(), 0.5 * (m.lower_limits() + m.upper_limits())};
    for (const auto& [id, link_name] : named) {
      KnownTag t;
      t.id = id;
      t.link = m.link_index(link_name);
      for (const KnownTag& other : tags)
        if (other.id == id)
          throw BackendError("VisualServo: tag id " + std::to_string(id) + " is given twice");
      Eigen::Isometry3d X_TG_at[2];
      for (int k = 0; k < 2; ++k) {
        m.ForwardKinematicsAllLinks(qs[k], &X_RL);
        X_TG_at[k] = X_RL[t.link].inverse() * X_RL[g];
      }
      if (!X_TG_at[0].isApprox(X_TG_at[1], 1e-9)) {
        throw BackendError("VisualServo: tag link '" + link_name + "' is not rigid with '" +
                           o.grasp_link + "'");
      }
      t.X_TG = X_TG_at[0];
      tags.push_back(t);
    }
    X_TG = tags[0].X_TG;
  }

  // The known tag whose face the camera at X_WC sees most squarely when the grasp frame is at
  // X_WG (the tag frame's z points into the plate: the face's outward normal is -z).
  int FacingTag(const Eigen::Isometry3d& X_WG, const Eigen::Isometry3d& X_WC) const {
    int best = 0;
    double best_cos = -2.0;
    for (size_t k = 0; k < tags.size(); ++k) {
      const Eigen::Isometry3d X_WT = X_WG * tags[k].X_TG.inverse();
      const Eigen::Vector3d to_camera = (X_WC.translation() - X_WT.translation()).normalized();
      const double c = -X_WT.linear().col(2).dot(to_camera);
      if (c > best_cos) {
        best_cos = c;
        best = static_cast<int>(k);
      }
    }
    return best;
  }
  int TagIndex(int id) const {
    for (size_t k = 0; k < tags.size(); ++k)
      if (tags[k].id == id) return static_cast<int>(k);
    return -1;
  }

  static ik::IkOptions IkOptionsOf(const ServoOptions& o) {
    ik::IkOptions io;
    io.max_time_s = 0;  // deterministic
    io.max_iterations = o.ik_max_iterations;
    io.random_seed = o.ik_seed;
    io.tolerance_m = 1e-6;
    io.tolerance_rad = 1e-6;
    return io;
  }
};

VisualServo::VisualServo(const ik::RobotModel& model, ServoOptions o) {
  CheckOption(std::isfinite(o.tolerance_m) && o.tolerance_m > 0, "tolerance_m", o.tolerance_m);
  CheckOption(std::isfinite(o.tolerance_rad) && o.tolerance_rad > 0, "tolerance_rad",
              o.tolerance_rad);
  CheckOption(o.max_corrections >= 1, "max_corrections", o.max_corrections);
  CheckOption(std::isfinite(o.max_compute_s) && o.max_compute_s > 0, "max_compute_s",
              o.max_compute_s);
  CheckOption(o.captures_per_observation >= 1, "captures_per_observation",
              o.captures_per_observation);
  CheckOption(std::isfinite(o.speed_fraction) && o.speed_fraction > 0 && o.speed_fraction <= 1,
              "speed_fraction", o.speed_fraction);
  CheckOption(std::isfinite(o.overshoot_band_factor) && o.overshoot_band_factor >= 0,
              "overshoot_band_factor", o.overshoot_band_factor);
  CheckOption(std::isfinite(o.overshoot_min_rad) && o.overshoot_min_rad >= 0, "overshoot_min_rad",
              o.overshoot_min_rad);
  for (const auto& [joint, band] : o.backlash_rad)
    CheckOption(std::isfinite(band) && band >= 0, "backlash_rad[" + joint + "]", band);
  CheckOption(std::isfinite(o.ik_accept_m) && o.ik_accept_m >= 0, "ik_accept_m", o.ik_accept_m);
  CheckOption(o.jacobian_first_correction >= -1, "jacobian_first_correction",
              o.jacobian_first_correction);
  using Field = std::pair<const char*, double>;
  const Field jacobian_at_least_zero[] = {{"jacobian_damping_m", o.jacobian_damping_m},
                                          {"jacobian_learn_min_m", o.jacobian_learn_min_m},
                                          {"jacobian_learn_min_rad", o.jacobian_learn_min_rad}};
  const Field jacobian_above_zero[] = {{"jacobian_max_joint_rad", o.jacobian_max_joint_rad},
                                       {"jacobian_max_step_m", o.jacobian_max_step_m}};
  for (const auto& [field, v] : jacobian_at_least_zero)
    CheckOption(std::isfinite(v) && v >= 0, field, v);
  for (const auto& [field, v] : jacobian_above_zero) CheckOption(std::isfinite(v) && v > 0, field, v);
  CheckOption(std::isfinite(o.ik_accept_rad) && o.ik_accept_rad >= 0, "ik_accept_rad",
              o.ik_accept_rad);
  CheckOption(std::isfinite(o.settle_dt_s) && o.settle_dt_s > 0, "settle_dt_s", o.settle_dt_s);
  CheckOption(std::isfinite(o.max_move_s) && o.max_move_s > 0, "max_move_s", o.max_move_s);
  CheckOption(o.ik_max_iterations >= 1, "ik_max_iterations", o.ik_max_iterations);
  CheckOption(std::isfinite(o.max_reprojection_px) && o.max_reprojection_px > 0,
              "max_reprojection_px", o.max_reprojection_px);
  CheckOption(std::isfinite(o.learned_move_min_m) && o.learned_move_min_m >= 0,
              "learned_move_min_m", o.learned_move_min_m);
  CheckOption(std::isfinite(o.learned_move_min_rad) && o.learned_move_min_rad >= 0,
              "learned_move_min_rad", o.learned_move_min_rad);
  for (const Eigen::Vector2d& d : o.search_offsets_rad) {
    CheckOption(d.allFinite(), "search_offsets_rad", d.norm());
  }
  impl_ = std::make_unique<Impl>(model, std::move(o));
}

VisualServo::~VisualServo() = default;
VisualServo::VisualServo(VisualServo&&) noexcept = default;
VisualServo& VisualServo::operator=(VisualServo&&) noexcept = default;
const Eigen::Isometry3d& VisualServo::X_TG() const { return impl_->X_TG; }
const Eigen::Isometry3d& VisualServo::X_TG(int tag_id) const {
  const int k = impl_->TagIndex(tag_id);
  if (k < 0) throw BackendError("VisualServo::X_TG: tag " + std::to_string(tag_id) + " is not a servo tag");
  return impl_->tags[k].X_TG;
}
const ServoOptions& VisualServo::options() const { return impl_->o; }

namespace {

// Waits until no arm or head motor moves; false after max_s.
bool WaitStill(RobotIo* robot, double dt_s, double max_s, double* sim_s) {
  ArmBackend& arm = robot->arm();
  std::vector<MotorState> a, h;
  const double t0 = arm.time_s();
  while (true) {
    arm.States(&a);
    robot->HeadStates(&h);
    bool moving = false;
    for (const MotorState& s : a) moving = moving || s.moving;
    for (const MotorState& s : h) moving = moving || s.moving;
    if (!moving) break;
    if (arm.time_s() - t0 > max_s) return false;
    arm.Advance(dt_s);
  }
  *sim_s += arm.time_s() - t0;
  return true;
}

}  // namespace

ServoResult VisualServo::Run(RobotIo* robot, const ServoTarget& target, ServoState* state) {
  Impl& m = *impl_;
  const ServoOptions& o = m.o;
  if (!target.X_WG.matrix().allFinite() ||
      (target.head_q && !target.head_q->allFinite())) {
    throw BackendError("VisualServo::Run: the target is not finite");
  }
  const int n_chain = m.arm_chain.num_joints();
  if (target.approach_dir.size() != 0) {
    bool ok = target.approach_dir.size() == n_chain;
    for (int j = 0; ok && j < n_chain; ++j)
      ok = target.approach_dir[j] == 1.0 || target.approach_dir[j] == -1.0;
    if (!ok)
      throw BackendError("VisualServo::Run: approach_dir must have " + std::to_string(n_chain) +
                         " entries, each +1 or -1");
  }
  // Each joint's side (a joint that must reverse with its overshoot refused changes side).
  Eigen::VectorXd dir = target.approach_dir.size() != 0
                            ? target.approach_dir
                            : Eigen::VectorXd(Eigen::VectorXd::Ones(n_chain));
  ServoResult res;
  double compute_s = 0.0;
  ArmBackend& arm = robot->arm();
  const std::vector<MotorParams>& motors = arm.motors();
  // Chain joint -> arm motor index.
  const int n = m.arm_chain.num_joints();
  std::vector<int> motor_of(n, -1);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < arm.num_motors(); ++i) {
      if (motors[i].name == m.arm_chain.joint_names()[j]) motor_of[j] = i;
    }
    if (motor_of[j] < 0) {
      throw BackendError("VisualServo: chain joint '" + m.arm_chain.joint_names()[j] +
                         "' is not an arm motor");
    }
  }
  int head_motor_of[2] = {-1, -1};
  for (int j = 0; j < 2; ++j) {
    for (int i = 0; i < static_cast<int>(robot->head_motors().size()); ++i) {
      if (robot->head_motors()[i].name == m.head_chain.joint_names()[j]) head_motor_of[j] = i;
    }
    if (head_motor_of[j] < 0) {
      throw BackendError("VisualServo: head joint '" + m.head_chain.joint_names()[j] +
                         "' is not a head motor");
    }
  }
  std::vector<MotorState> states;
  auto encoders = [&]() {
    arm.States(&states);
    Eigen::VectorXd e(arm.num_motors());
    for (int i = 0; i < arm.num_motors(); ++i) e[i] = states[i].position_rad;
    return e;
  };
  auto head_encoders = [&]() {
    robot->HeadStates(&states);
    return Eigen::Vector2d(states[head_motor_of[0]].position_rad,
                           states[head_motor_of[1]].position_rad);
  };
  auto chain_q = [&](const Eigen::VectorXd& enc) {
    Eigen::VectorXd q(n);
    for (int j = 0; j < n; ++j) q[j] = enc[motor_of[j]];
    return q;
  };
  Eigen::VectorXd speeds(arm.num_motors());
  for (int i = 0; i < arm.num_motors(); ++i)
    speeds[i] = o.speed_fraction * motors[i].max_velocity_rad_s;
  // Each chain joint's overshoot and half dead-band, from the assumed band.
  Eigen::VectorXd overshoot(n), half_band(n);
  for (int j = 0; j < n; ++j) {
    const auto it = o.backlash_rad.find(m.arm_chain.joint_names()[j]);
    const double band = it == o.backlash_rad.end() ? 0.0 : it->second;
    overshoot[j] = std::max(o.overshoot_min_rad, o.overshoot_band_factor * band);
    half_band[j] = 0.5 * band;
  }
  // The joint outputs the servo believes in (its model of the gears): each motor minus half its
  // assumed band on its side. FK, D and the IK work on these, so a joint's gear play is not
  // in D (a Cartesian correction that would change as the joints move: 11.3 mm observed at the
  // default task's grasp after the approach, 4.6 mm with no backlash at all).
  const Eigen::VectorXd lo_q = m.arm_chain.lower_limits(), hi_q = m.arm_chain.upper_limits();
  auto out_of = [&](const Eigen::VectorXd& q_motor) -> Eigen::VectorXd {
    return q_motor - dir.cwiseProduct(half_band);
  };
  auto out_now = [&]() { return out_of(chain_q(encoders())); };
  // Per joint: its last move arrived from its side (or the gears are known to be there).
  std::vector<char> on_side(n, target.arm_settled ? 1 : 0);
  // The joints the last move turned through their dead-band (changed side), and the discrepancy
  // D observed before that move: the next observation estimates those joints' bands from what
  // the flip did that D did not predict.
  std::vector<char> last_flipped(n, 0);
  std::optional<Eigen::Isometry3d> last_D;
  ik::Matrix6Xd J_band(6, n);

  // The arm to chain configuration q, every joint arriving from its side (see the header): 0
  // moved, 2 a move did not end, 3 motion_valid rejected the direct move (nothing moved).
  auto move_arm = [&](const Eigen::VectorXd& q_out, ServoCorrection* c) -> int {
    const auto t0 = Clock::now();
    const Eigen::VectorXd enc = encoders();
    const Eigen::VectorXd q_enc = chain_q(enc);
    Eigen::VectorXd q = q_out + dir.cwiseProduct(half_band);  // the motors, on each side
    for (int j = 0; j < n; ++j) {
      const MotorParams& mp = motors[motor_of[j]];
      q[j] = std::clamp(q[j], mp.min_position_rad, mp.max_position_rad);  // at most b/2 off
    }
    Eigen::VectorXd goal = enc;
    Eigen::VectorXd q_over = q;  // each joint's overshoot position (chain order)
    std::vector<char> use(n, 0);
    for (int j = 0; j < n; ++j) {
      const int i = motor_of[j];
      goal[i] = q[j];
      if (!on_side[j] || dir[j] * (q[j] - enc[i]) < 0) {
        q_over[j] = dir[j] > 0 ? std::max(motors[i].min_position_rad, q[j] - overshoot[j])
                               : std::min(motors[i].max_position_rad, q[j] + overshoot[j]);
        use[j] = q_over[j] != enc[i];
      }
    }
    // Leg 1 holds every joint that does not overshoot at its encoder.
    auto pre_of = [&]() {
      Eigen::VectorXd p = q_enc;
      for (int j = 0; j < n; ++j)
        if (use[j]) p[j] = q_over[j];
      return p;
    };
    // Each joint's own overshoot: the grasp frame's displacement with it alone at q_over.
    m.arm_chain.ForwardKinematics(q, &m.arm_ws);
    const Eigen::Vector3d p_goal = m.arm_ws.X_RT.translation();
    std::vector<double> hand_m(n, 0.0);
    for (int j = 0; j < n; ++j) {
      if (!use[j]) continue;
      Eigen::VectorXd qj = q;
      qj[j] = q_over[j];
      m.arm_chain.ForwardKinematics(qj, &m.arm_ws);
      hand_m[j] = (m.arm_ws.X_RT.translation() - p_goal).norm();
    }
    auto any_use = [&]() { return std::find(use.begin(), use.end(), 1) != use.end(); };
    Eigen::VectorXd pre = pre_of();
    while (o.motion_valid && any_use() &&
           !(o.motion_valid(q_enc, pre) && o.motion_valid(pre, q))) {
      int worst = -1;
      for (int j = 0; j < n; ++j)
        if (use[j] && (worst < 0 || hand_m[j] > hand_m[worst])) worst = j;
      use[worst] = 0;
      ++c->overshoot_dropped;
      ++res.overshoots_dropped;
      pre = pre_of();
    }
    const bool need_pre = any_use();
    if (!need_pre &&
        ((o.motion_valid && o.check_direct_move && !o.motion_valid(q_enc, q)) ||
         (o.direct_move_valid && !o.direct_move_valid(q_enc, q)))) {
      compute_s += Since(t0);
      return 3;
    }
    // A joint that must go against its side with its overshoot refused changes side: its motor
    // goes a whole assumed band further (through the dead-band), to the output the aim asks for.
    std::vector<char>& flipped = last_flipped;
    std::fill(flipped.begin(), flipped.end(), 0);
    for (int j = 0; j < n; ++j) {
      const int i = motor_of[j];
      if (use[j] || half_band[j] == 0 || dir[j] * (q[j] - enc[i]) >= 0) continue;
      const double qf = q_out[j] - dir[j] * half_band[j];
      if (qf < motors[i].min_position_rad || qf > motors[i].max_position_rad) continue;
      dir[j] = -dir[j];
      q[j] = qf;
      goal[i] = qf;
      flipped[j] = 1;
    }
    c->overshoot_joints = static_cast<int>(std::count(use.begin(), use.end(), 1));
    c->overshoot_hand_m = 0.0;
    if (need_pre) {
      m.arm_chain.ForwardKinematics(pre, &m.arm_ws);
      c->overshoot_hand_m = (m.arm_ws.X_RT.translation() - p_goal).norm();
    }
    compute_s += Since(t0);
    if (need_pre) {
      Eigen::VectorXd pre_motors = enc;
      for (int j = 0; j < n; ++j) pre_motors[motor_of[j]] = pre[j];
      arm.SetSyncPositions(pre_motors, speeds);
      if (!WaitStill(robot, o.settle_dt_s, o.max_move_s, &res.sim_motion_s)) return 2;
    }
    arm.SetSyncPositions(goal, speeds);
    ++res.moves;
    // Where each joint's gears are now: on its side if it overshot, or it moved toward its side
    // (from its side), or it did not move; a joint moved against its side without an overshoot
    // is not.
    for (int j = 0; j < n; ++j) {
      if (flipped[j]) {
        on_side[j] = 1;  // arrived from its new side, a whole band past the old one
        continue;
      }
      const bool overshot = use[j] && std::abs(q[j] - q_over[j]) > 1e-9;
      const double step = q[j] - (overshot ? q_over[j] : q_enc[j]);
      if (std::abs(step) > 1e-9) on_side[j] = dir[j] * step > 0 && (overshot || on_side[j]);
    }
    return WaitStill(robot, o.settle_dt_s, o.max_move_s, &res.sim_motion_s) ? 0 : 2;
  };

  auto move_head = [&](const Eigen::Vector2d& h) -> bool {
    const int nh = static_cast<int>(robot->head_motors().size());
    robot->HeadStates(&states);
    Eigen::VectorXd t(nh), v(nh);
    for (int i = 0; i < nh; ++i) {
      t[i] = states[i].position_rad;
      v[i] = robot->head_motors()[i].max_velocity_rad_s;
    }
    for (int j = 0; j < 2; ++j) t[head_motor_of[j]] = h[j];
    robot->SetHeadPositions(t, v);
    return WaitStill(robot, o.settle_dt_s, o.max_move_s, &res.sim_motion_s);
  };
  auto finish = [&](ServoStatus s) {
    res.status = s;
    res.settled = std::all_of(on_side.begin(), on_side.end(), [](char b) { return b != 0; });
    res.compute_s = compute_s;
    res.q_final = chain_q(encoders());
    res.dir_final = dir;
    res.out_final = out_now();
    return res;
  };

  // The head: where the target was measured, or at the hand (model FK of the tag).
  const Eigen::Vector2d lo = m.head_chain.lower_limits(), hi = m.head_chain.upper_limits();
  Eigen::Vector2d head_q = Eigen::Vector2d::Zero();
  if (target.head_q) {
    head_q = target.head_q->cwiseMax(lo).cwiseMin(hi);
  } else {
    const auto t0 = Clock::now();
    m.arm_chain.ForwardKinematics(out_now(), &m.arm_ws);
    const Eigen::Isometry3d X_WG_pred = state->D * m.arm_ws.X_RT;
    // At the tag the camera, pointed at each, would see most squarely.
    double best_cos = -2.0;
    for (const Impl::KnownTag& t : m.tags) {
      const Eigen::Isometry3d X_WT = X_WG_pred * t.X_TG.inverse();
      const Eigen::Vector2d h = PointHeadAt(m.model, X_WT.translation(), o.camera_link).head_q;
      m.head_chain.ForwardKinematics(h, &m.head_ws);
      const Eigen::Vector3d to_camera =
          (m.head_ws.X_RT.translation() - X_WT.translation()).normalized();
      const double c = -X_WT.linear().col(2).dot(to_camera);
      if (c > best_cos) {
        best_cos = c;
        head_q = h;
      }
    }
    compute_s += Since(t0);
  }

  // The view's head pose (every observation tries it first) and where a search last found the
  // tag.
  const Eigen::Vector2d view_q = head_q;
  std::optional<Eigen::Vector2d> found_q;
  // The discrepancy D = X_WG_obs X_WG_model^-1 last observed, for predicting where the tag is
  // (the learned one at first).
  Eigen::Isometry3d pred_D = state->D;
  const perception::Intrinsics& K = o.camera;

  // The capture window: the plate's corners' predicted pixels, grown by the margin; empty if
  // the prediction is behind the camera or off the image.
  auto predicted_window = [&](const Eigen::Vector2d& he) -> cv::Rect {
    m.arm_chain.ForwardKinematics(out_now(), &m.arm_ws);
    const Eigen::Isometry3d X_WG_pred = pred_D * m.arm_ws.X_RT;
    m.head_chain.ForwardKinematics(he, &m.head_ws);
    const Eigen::Isometry3d X_WT =
        X_WG_pred * m.tags[m.FacingTag(X_WG_pred, m.head_ws.X_RT)].X_TG.inverse();
    const Eigen::Isometry3d X_CT = m.head_ws.X_RT.inverse() * X_WT;
    double u0 = 1e18, v0 = 1e18, u1 = -1e18, v1 = -1e18;
    const double c = 0.6 * o.detector.tag_size_m;  // the plate's half side, and some
    for (const double sx : {-c, c}) {
      for (const double sy : {-c, c}) {
        const Eigen::Vector3d p = X_CT * Eigen::Vector3d(sx, sy, 0);
        if (p.z() < 0.05) return {};
        const Eigen::Vector2d px = K.Project(p);
        u0 = std::min(u0, px.x());
        v0 = std::min(v0, px.y());
        u1 = std::max(u1, px.x());
        v1 = std::max(v1, px.y());
      }
    }
    const double mgn = o.window_margin_px;
    const int x0 = static_cast<int>(std::floor(std::max(0.0, u0 - mgn)));
    const int y0 = static_cast<int>(std::floor(std::max(0.0, v0 - mgn)));
    const int x1 = static_cast<int>(std::ceil(std::min(K.width - 1.0, u1 + mgn)));
    const int y1 = static_cast<int>(std::ceil(std::min(K.height - 1.0, v1 + mgn)));
    if (x1 - x0 < 16 || y1 - y0 < 16) return {};
    return {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
  };

  // The tag in one frame: X_CT (PnP orientation; distance from the depth if asked). *tag: -1
  // takes the known tag seen best (its detected square's area in pixels) and sets it; else only
  // that tag (an index of m.tags) is taken.
  auto detect = [&](const perception::RgbdFrame& f, Eigen::Isometry3d* X_CT, bool* refined,
                    int* tag) {
    const std::vector<perception::TagDetection> seen = m.detector.Detect(f.color_bgr, f.intrinsics);
    const perception::TagDetection* best = nullptr;
    double best_area = -1.0;
    for (const perception::TagDetection& d : seen) {
      const int k = m.TagIndex(d.id);
      if (k < 0 || (*tag >= 0 && k != *tag) || d.reprojection_error_px > o.max_reprojection_px)
        continue;
      const Eigen::Vector2d a = d.corners_px[2] - d.corners_px[0], b = d.corners_px[3] - d.corners_px[1];
      const double area = 0.5 * std::abs(a.x() * b.y() - a.y() * b.x());
      if (area > best_area) {
        best_area = area;
        best = &d;
      }
    }
    if (best != nullptr) {
      const perception::TagDetection& d = *best;
      *tag = m.TagIndex(d.id);
      *X_CT = d.X_CT;
      *refined = false;
      if (o.use_depth && !f.depth_m.empty())
        *refined = RefineTagPoseWithDepth(d, f.depth_m, f.intrinsics, X_CT).refined;
      return true;
    }
    return false;
  };

  // Observes the tag: the grasp frame in W through the model's camera at the head encoders.
  auto observe = [&](ServoCorrection* c, Eigen::Isometry3d* X_WG_obs) -> bool {
    auto look = [&](const Eigen::Vector2d& h, bool windowed) -> bool {
      if (!move_head(h)) return false;
      const Eigen::Vector2d he = head_encoders();
      cv::Rect window;
      if (windowed) {
        const auto t0 = Clock::now();
        window = predicted_window(he);
        compute_s += Since(t0);
        if (window.empty()) return false;
      }
      Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d R_sum = Eigen::Matrix3d::Zero();
      int seen = 0, tag = -1;
      bool all_refined = true;
      for (int k = 0; k < o.captures_per_observation; ++k) {
        const auto tc = Clock::now();
        const perception::RgbdFrame f = windowed ? robot->Capture(window) : robot->Capture();
        const double cap = Since(tc);
        c->capture_s += cap;
        res.capture_s += cap;
        ++c->captures;
        ++res.captures;
        const auto td = Clock::now();
        Eigen::Isometry3d X_CT;
        bool refined = false;
        if (detect(f, &X_CT, &refined, &tag)) {
          t_sum += X_CT.translation();
          R_sum += X_CT.linear();
          ++seen;
          all_refined = all_refined && refined;
          c->window_px = f.color_bgr.cols * f.color_bgr.rows;
        }
        const double det = Since(td);
        c->detect_s += det;
        compute_s += det;
        if (seen == 0) break;  // not in this view: do not take more frames of it
      }
      if (seen == 0) return false;
      const auto t0 = Clock::now();
      Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
      X_CT.translation() = t_sum / seen;
      X_CT.linear() = Orthonormalize(R_sum);
      m.head_chain.ForwardKinematics(he, &m.head_ws);
      *X_WG_obs = m.head_ws.X_RT * X_CT * m.tags[tag].X_TG;
      c->tag_id = m.tags[tag].id;
      c->head_q = he;
      c->depth_refined = all_refined;
      compute_s += Since(t0);
      return true;
    };
    // From the view's head pose first (the target's, where the camera errors cancel), then
    // from where the tag was last found by a search, then the search about the view's pose.
    c->from_target_view = target.head_q.has_value();
    if (o.use_window && look(view_q, true)) return true;
    if (look(view_q, false)) return true;
    c->from_target_view = false;
    ++res.tag_lost_observations;
    if (found_q && ((o.use_window && look(*found_q, true)) || look(*found_q, false))) {
      c->head_searched = true;
      return true;
    }
    std::vector<Eigen::Vector2d> tried = {view_q};
    if (found_q) tried.push_back(*found_q);
    for (const Eigen::Vector2d& d : o.search_offsets_rad) {
      const Eigen::Vector2d h = (view_q + d).cwiseMax(lo).cwiseMin(hi);
      bool dup = false;
      for (const Eigen::Vector2d& t : tried) dup = dup || (t - h).norm() < 1e-9;
      if (dup) continue;
      tried.push_back(h);
      if (look(h, false)) {
        c->head_searched = true;
        found_q = h;  // look there next when the view's pose does not see it
        return true;
      }
    }
    return false;
  };

  // Move to the first aim, then observe and correct.
  auto solve_and_move = [&](const Eigen::Isometry3d& A, ServoCorrection* c) -> int {
    const auto t0 = Clock::now();
    // Seeded at the believed outputs (within the limits: a motor at a limit is b/2 past it).
    const Eigen::VectorXd seed = out_now().cwiseMax(lo_q).cwiseMin(hi_q);
    const ik::IkResult r = m.solver.Solve(ik::IkTarget::Pose6D(A), seed);
    const double ik_s = Since(t0);
    compute_s += ik_s;
    c->ik_s += ik_s;
    const IkAnswerUse use = UseOfIkAnswer(r, seed, o.ik_accept_m, o.ik_accept_rad);
    if (use != IkAnswerUse::kMove) {
      // Just outside the model's reach: still a step toward the aim if the IK's best answer is
      // within ik_accept_* of it and moves the arm.
      if (use != IkAnswerUse::kMovePartial) {
        std::ostringstream msg;
        msg << "IK " << ik::ToString(r.status) << " for the aim (error "
            << r.translation_error_m * 1e3 << " mm, " << r.rotation_error_rad << " rad"
            << (use == IkAnswerUse::kRefuseStill ? "; its best answer would not move the arm" : "")
            << ")";
        res.message = msg.str();
        return 1;
      }
      c->ik_partial = true;
      c->ik_error_m = r.translation_error_m;
      c->ik_error_rad = r.rotation_error_rad;
    }
    const int moved = move_arm(r.q, c);
    if (moved == 2) res.message = "a move did not end within max_move_s";
    if (moved == 3) res.message = "motion_valid rejected the correction's direct move";
    return moved;
  };
  // A correction learned on the previous target: move with it before the first observation,
  // unless it predicts the current pose within learned_move_min_m / _rad and the gears are
  // settled (a move is needed anyway when they are not).
  bool learned_needed = state->targets_served > 0;
  if (learned_needed && target.arm_settled) {
    const auto t0 = Clock::now();
    m.arm_chain.ForwardKinematics(out_now(), &m.arm_ws);
    const PoseError pred = ServoErrorOf(state->D * m.arm_ws.X_RT, target.X_WG);
    learned_needed = pred.m > o.learned_move_min_m || pred.rad > o.learned_move_min_rad;
    compute_s += Since(t0);
  }
  if (learned_needed) {
    ServoCorrection c;
    Eigen::Isometry3d aim = state->D.inverse() * target.X_WG;
    aim.linear() = Orthonormalize(aim.linear());
    const int e = solve_and_move(aim, &c);
    if (e == 1) return finish(ServoStatus::kIkFailed);
    if (e == 2) return finish(ServoStatus::kMoveFailed);
    if (e == 3) return finish(ServoStatus::kMotionInvalid);
    res.learned_move = true;
    res.learned_move_ik_s = c.ik_s;
  } else if (!target.arm_settled) {
    // The settle move: to where the arm is, every joint arriving from its side.
    ServoCorrection c;
    const int e = move_arm(out_now(), &c);
    if (e == 2) res.message = "a move did not end within max_move_s";
    if (e == 3) res.message = "motion_valid rejected the settle move";
    if (e == 2) return finish(ServoStatus::kMoveFailed);
    if (e == 3) return finish(ServoStatus::kMotionInvalid);
    res.settle_move = true;
  }
  // The Jacobian step (ServoOptions::jacobian_steps): the world grasp frame's Jacobian in W,
  // estimated as the model's at the believed outputs turned by D's rotation (X_obs = D X_model:
  // velocities turn with R_D) plus a difference learned from the observed motions (Broyden's
  // rank-one secant update: after a move dq that the camera saw as the twist dx, the estimate
  // maps dq onto dx exactly).
  ik::Matrix6Xd J_model(6, n), J_hat(6, n), J_learned = ik::Matrix6Xd::Zero(6, n);
  std::optional<Eigen::Isometry3d> prev_obs;  // the last observation a correction moved from
  bool ik_refused = false;                    // the IK refused an aim in this run
  Eigen::VectorXd prev_out(n);                // the believed outputs there
  ik::Matrix6Xd prev_J_hat(6, n);             // the estimate used for that move
  auto twist_between = [](const Eigen::Isometry3d& to, const Eigen::Isometry3d& from) {
    ik::Vector6d v;
    v.head<3>() = to.translation() - from.translation();
    const Eigen::AngleAxisd aa(Orthonormalize(to.linear() * from.linear().transpose()));
    v.tail<3>() = aa.angle() * aa.axis();
    return v;
  };
  // The estimate at the believed outputs q_out with the discrepancy D just observed.
  auto estimate_jacobian = [&](const Eigen::VectorXd& q_out, const Eigen::Isometry3d& D) {
    m.arm_chain.ForwardKinematics(q_out, &m.arm_ws);
    m.arm_chain.Jacobian(m.arm_ws, &J_model);
    J_hat.topRows<3>() = D.linear() * J_model.topRows<3>();
    J_hat.bottomRows<3>() = D.linear() * J_model.bottomRows<3>();
    J_hat += J_learned;
  };
  // The step: damped least squares of J_hat for the observed error e (W; rotation weighted by
  // the IK's rotation_scale_m), joints that would leave their limits held at them and the rest
  // solved again; then the trust region (jacobian_max_joint_rad) and the model's predicted
  // grasp motion bounded by twice the observed error and jacobian_max_step_m (a step the
  // estimate got wrong is scaled down, never a long blind move). Returns the believed outputs
  // to move to; false when no joint would move.
  auto jacobian_target = [&](const Eigen::VectorXd& q_out, const ik::Vector6d& e,
                             Eigen::VectorXd* q_to, double* joint_rad,
                             double* motion_m) -> bool {
    const double L = ik::IkOptions().rotation_scale_m;
    ik::Vector6d w;
    w << 1, 1, 1, L, L, L;
    std::vector<char> held(n, 0);
    Eigen::VectorXd dq = Eigen::VectorXd::Zero(n);
    for (int pass = 0; pass <= n; ++pass) {
      ik::Vector6d r = w.cwiseProduct(e);
      std::vector<int> F;
      for (int j = 0; j < n; ++j) {
        if (held[j]) r -= w.cwiseProduct(J_hat.col(j)) * dq[j];
        else F.push_back(j);
      }
      if (F.empty()) break;
      Eigen::MatrixXd A(6, F.size());
      for (size_t k = 0; k < F.size(); ++k) A.col(k) = w.cwiseProduct(J_hat.col(F[k]));
      const double lambda = o.jacobian_damping_m;
      const Eigen::Matrix<double, 6, 6> AAt =
          A * A.transpose() + lambda * lambda * Eigen::Matrix<double, 6, 6>::Identity();
      const Eigen::VectorXd dqF = A.transpose() * AAt.ldlt().solve(r);
      bool clamped = false;
      for (size_t k = 0; k < F.size(); ++k) {
        const int j = F[k];
        dq[j] = dqF[k];
        const double to = std::clamp(q_out[j] + dq[j], lo_q[j], hi_q[j]);
        if (to != q_out[j] + dq[j]) {
          dq[j] = to - q_out[j];
          held[j] = 1;
          clamped = true;
        }
      }
      if (!clamped) break;
    }
    if (!dq.allFinite()) return false;
    // A trust region in joint space: no joint turns more than jacobian_max_joint_rad.
    const double big = dq.cwiseAbs().maxCoeff();
    if (big > o.jacobian_max_joint_rad) dq *= o.jacobian_max_joint_rad / big;
    // The model's own prediction of the step's grasp motion, bounded by the observed error.
    m.arm_chain.ForwardKinematics(q_out, &m.arm_ws);
    const Eigen::Isometry3d X0 = m.arm_ws.X_RT;
    m.arm_chain.ForwardKinematics(q_out + dq, &m.arm_ws);
    const ik::Vector6d moved = twist_between(m.arm_ws.X_RT, X0);
    const double pred = moved.cwiseProduct(w).norm();
    const double bound = std::min(2.0 * e.cwiseProduct(w).norm(), o.jacobian_max_step_m);
    if (pred > bound && pred > 0) dq *= bound / pred;
    *q_to = q_out + dq;
    *joint_rad = dq.cwiseAbs().maxCoeff();
    m.arm_chain.ForwardKinematics(*q_to, &m.arm_ws);
    *motion_m = twist_between(m.arm_ws.X_RT, X0).cwiseProduct(w).norm();
    return dq.cwiseAbs().maxCoeff() > 1e-6;
  };
  for (;;) {
    ServoCorrection c;
    Eigen::Isometry3d obs;
    if (!observe(&c, &obs)) {
      res.corrections.push_back(c);
      std::ostringstream msg;
      msg << (m.tags.size() > 1 ? "tags " : "tag ");
      for (size_t k = 0; k < m.tags.size(); ++k) msg << (k ? ", " : "") << m.tags[k].id;
      msg << " not seen in " << c.captures << " frames of the head search";
      res.message = msg.str();
      return finish(ServoStatus::kTagLost);
    }
    const auto t0 = Clock::now();
    const Eigen::Vector3d e_t = target.X_WG.translation() - obs.translation();
    const Eigen::Matrix3d R_e = obs.linear().transpose() * target.X_WG.linear();
    c.observed_error_m = e_t.norm();
    c.observed_error_rad = RotationAngle(R_e);
    // A joint turned through its dead-band moved its output by dir (assumed band - true band)
    // more than the servo believed (on its old side D held dir_old (assumed - true) / 2, on the
    // new one the opposite): what the last D mispredicts at this observation, in the grasp
    // frame's twist, is the flipped joints' Jacobian columns times those differences. Their
    // least-squares (ridge) solution updates the believed bands (kept only within 0-3 x the
    // assumed one), so the belief, D and the next flips of those joints use the true play.
    if (last_D && std::find(last_flipped.begin(), last_flipped.end(), 1) != last_flipped.end()) {
      m.arm_chain.ForwardKinematics(out_now(), &m.arm_ws);
      m.arm_chain.Jacobian(m.arm_ws, &J_band);
      const Eigen::Isometry3d X_pred = *last_D * m.arm_ws.X_RT;
      Eigen::Matrix<double, 6, 1> r;
      r.head<3>() = obs.translation() - X_pred.translation();
      const Eigen::AngleAxisd aa(Orthonormalize(obs.linear() * X_pred.linear().transpose()));
      r.tail<3>() = aa.angle() * aa.axis();
      std::vector<int> F;
      for (int j = 0; j < n; ++j)
        if (last_flipped[j]) F.push_back(j);
      Eigen::MatrixXd A(6, F.size());
      for (size_t k = 0; k < F.size(); ++k) A.col(k) = J_band.col(F[k]);
      const Eigen::MatrixXd AtA =
          A.transpose() * A + 1e-6 * Eigen::MatrixXd::Identity(F.size(), F.size());
      const Eigen::VectorXd x = AtA.ldlt().solve(A.transpose() * r);
      for (size_t k = 0; k < F.size(); ++k) {
        const int j = F[k];
        const double band = 2 * half_band[j];
        const double est = band - dir[j] * x[k];
        if (x.allFinite() && est >= 0 && est <= 3 * band) half_band[j] = 0.5 * est;
      }
      ++res.band_estimates;
    }
    // The discrepancy at this pose: observed vs the model's FK at the believed outputs, in W.
    m.arm_chain.ForwardKinematics(out_now(), &m.arm_ws);
    Eigen::Isometry3d D = obs * m.arm_ws.X_RT.inverse();
    D.linear() = Orthonormalize(D.linear());
    pred_D = D;
    last_D = D;
    compute_s += Since(t0);
    const bool within = c.observed_error_m <= o.tolerance_m && c.observed_error_rad <= o.tolerance_rad;
    // With a target measured at head_q, within the tolerance counts only as seen from there:
    // from another head pose the model's camera errors do not cancel (the target's and the
    // tag's measurements are placed by different model camera poses), so the true error is not
    // known (servo_sigma_test: sigma_t 50 mm seed 1 stopped so at a true 43.5 mm).
    if (within && target.head_q && !c.from_target_view) {
      res.corrections.push_back(c);
      std::ostringstream msg;
      msg << "within the tolerance only as seen from head (" << c.head_q.transpose()
          << "), not from the target's (" << view_q.transpose()
          << "), which does not see the tag: the camera errors do not cancel there";
      res.message = msg.str();
      return finish(ServoStatus::kOutOfTargetView);
    }
    const bool done = within;
    if (done || res.correction_moves >= o.max_corrections || compute_s > o.max_compute_s) {
      res.corrections.push_back(c);
      if (!done)
        return finish(res.correction_moves >= o.max_corrections ? ServoStatus::kMaxCorrections
                                                                : ServoStatus::kTimeout);
      state->D = D;
      ++state->targets_served;
      return finish(ServoStatus::kConverged);
    }
    // The Jacobian estimate here, with what the last correction's move taught (its dq and the
    // motion the camera saw); a motion within the observation's noise teaches nothing.
    const auto tj = Clock::now();
    const Eigen::VectorXd q_out = out_now();
    if (prev_obs) {
      const Eigen::VectorXd dq = q_out - prev_out;
      const ik::Vector6d dx = twist_between(obs, *prev_obs);
      const bool seen_move = dx.head<3>().norm() > o.jacobian_learn_min_m ||
                             dx.tail<3>().norm() > o.jacobian_learn_min_rad;
      if (seen_move && dq.squaredNorm() > 0) {
        const ik::Vector6d miss = dx - prev_J_hat * dq;
        J_learned += miss * dq.transpose() / dq.squaredNorm();
      }
    }
    estimate_jacobian(q_out, D);
    const ik::Vector6d e_obs = twist_between(target.X_WG, obs);
    compute_s += Since(tj);
    const int moves_before = res.moves;
    int e = 1;
    // After the first correction (a secant learned): the Jacobian step. Else the aim that the
    // same discrepancy maps onto the target, through the IK; refused, the Jacobian step.
    const bool learned_step =
        o.jacobian_steps && (ik_refused || (o.jacobian_first_correction >= 0 &&
                                            res.correction_moves >= o.jacobian_first_correction));
    if (!learned_step) {
      Eigen::Isometry3d aim = D.inverse() * target.X_WG;
      aim.linear() = Orthonormalize(aim.linear());
      e = solve_and_move(aim, &c);
    }
    if (e == 1 && o.jacobian_steps) {
      ik_refused = true;
      const auto ts = Clock::now();
      Eigen::VectorXd q_to;
      const bool moves =
          jacobian_target(q_out, e_obs, &q_to, &c.jacobian_joint_rad, &c.jacobian_motion_m);
      compute_s += Since(ts);
      if (moves) {
        c.jacobian_step = true;
        res.message.clear();
        e = move_arm(q_to, &c);
        if (e == 2) res.message = "a move did not end within max_move_s";
        if (e == 3) res.message = "motion_valid rejected the correction's direct move";
      } else if (learned_step) {
        res.message = "the Jacobian step would not move the arm";
      }
    }
    prev_obs = obs;
    prev_out = q_out;
    prev_J_hat = J_hat;
    res.correction_moves += res.moves - moves_before;
    res.corrections.push_back(c);
    if (e == 1) return finish(ServoStatus::kIkFailed);
    if (e == 2) return finish(ServoStatus::kMoveFailed);
    if (e == 3) return finish(ServoStatus::kMotionInvalid);
  }
}

}  // namespace shelly::executor
