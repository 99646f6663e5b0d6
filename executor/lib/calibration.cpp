// Kinematic self-calibration from the hand's tags (calibration.h): corrected FK, the
// residuals, Levenberg-Marquardt with a Gaussian prior.
#include "shelly/executor/calibration.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include "shelly/executor/simulated_shelly.h"

namespace shelly::executor {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

Eigen::Isometry3d CorrectionTransform(const double* c) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(c[0], c[1], c[2]);
  const Eigen::Vector3d w(c[3], c[4], c[5]);
  const double a = w.norm();
  if (a > 0) X.linear() = Eigen::AngleAxisd(a, w / a).toRotationMatrix();
  return X;
}

Eigen::Vector3d RotationVector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

void CheckPositive(double v, const char* field) {
  if (!(std::isfinite(v) && v > 0)) {
    std::ostringstream m;
    m << "CalibrationOptions::" << field << " must be finite and > 0, got " << v;
    throw std::invalid_argument(m.str());
  }
}

}  // namespace

std::vector<std::string> DefaultCalibrationArmJoints() {
  return {"rightShoulder1", "rightShoulder2", "rightShoulder3", "rightElbow",
          "rightForeArm",   "rightWrist1",    "rightWrist2"};
}

const char* ToString(CalibrationStatus status) {
  switch (status) {
    case CalibrationStatus::kConverged: return "converged";
    case CalibrationStatus::kMaxIterations: return "max_iterations";
    case CalibrationStatus::kTooFewObservations: return "too_few_observations";
  }
  return "?";
}

KinematicCalibrator::KinematicCalibrator(const ik::RobotModel& model, CalibrationOptions options)
    : model_(model), options_(std::move(options)) {
  if (options_.joints.empty()) options_.joints = DefaultPerturbedJoints();
  CheckPositive(options_.prior_sigma_t_m, "prior_sigma_t_m");
  CheckPositive(options_.prior_sigma_r_rad, "prior_sigma_r_rad");
  CheckPositive(options_.obs_sigma_t_m, "obs_sigma_t_m");
  CheckPositive(options_.obs_sigma_r_rad, "obs_sigma_r_rad");
  CheckPositive(options_.relative_tolerance, "relative_tolerance");
  CheckPositive(options_.jacobian_step, "jacobian_step");
  if (options_.max_iterations < 1)
    throw std::invalid_argument("CalibrationOptions::max_iterations must be >= 1");
  if (options_.min_observations < 1)
    throw std::invalid_argument("CalibrationOptions::min_observations must be >= 1");
  if (options_.head_joints.size() != 2)
    throw std::invalid_argument("CalibrationOptions::head_joints must name 2 joints (yaw, pitch)");
  std::set<std::string> seen;
  for (const std::string& j : options_.joints) {
    model_.joint_index(j);  // throws ik::ModelError for an unknown joint
    if (!seen.insert(j).second)
      throw std::invalid_argument("CalibrationOptions::joints: '" + j + "' is listed twice");
  }
  auto movable = [&](const std::string& name, const char* field) {
    const ik::Joint& j = model_.joint(model_.joint_index(name));
    if (j.q_index < 0)
      throw std::invalid_argument(std::string("CalibrationOptions::") + field + ": '" + name +
                                  "' does not move");
    return j.q_index;
  };
  for (const std::string& j : options_.arm_joints) arm_q_.push_back(movable(j, "arm_joints"));
  for (const std::string& j : options_.head_joints) head_q_.push_back(movable(j, "head_joints"));
  camera_path_ = PathTo(model_.link_index(options_.camera_link));
  if (options_.tag_links.empty())
    throw std::invalid_argument("CalibrationOptions::tag_links is empty");
  for (const auto& [id, link] : options_.tag_links) tag_paths_[id] = PathTo(model_.link_index(link));
}

std::vector<KinematicCalibrator::Step> KinematicCalibrator::PathTo(int link) const {
  std::vector<Step> path;
  for (int l = link; model_.link(l).parent_joint >= 0;) {
    const int j = model_.link(l).parent_joint;
    Step s;
    s.joint = j;
    const auto it = std::find(options_.joints.begin(), options_.joints.end(), model_.joint(j).name);
    if (it != options_.joints.end()) s.correction = static_cast<int>(it - options_.joints.begin());
    path.push_back(s);
    l = model_.joint(j).parent_link;
  }
  std::reverse(path.begin(), path.end());
  return path;
}

Eigen::Isometry3d KinematicCalibrator::Fk(const std::vector<Step>& path, const Eigen::VectorXd& c,
                                          const Eigen::VectorXd& q) const {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (const Step& s : path) {
    const ik::Joint& j = model_.joint(s.joint);
    X = X * j.X_PJ;
    if (s.correction >= 0 && c.size() > 0) X = X * CorrectionTransform(c.data() + 6 * s.correction);
    if (j.q_index >= 0) X = X * ik::JointMotion(j, q[j.q_index]);
  }
  return X;
}

Eigen::VectorXd KinematicCalibrator::FullQ(const Eigen::VectorXd& q_arm,
                                           const Eigen::Vector2d& q_head) const {
  Eigen::VectorXd q = model_.home_configuration();
  for (size_t i = 0; i < arm_q_.size(); ++i) q[arm_q_[i]] = q_arm[static_cast<int>(i)];
  q[head_q_[0]] = q_head[0];
  q[head_q_[1]] = q_head[1];
  return q;
}

Eigen::Isometry3d KinematicCalibrator::PredictTagInCamera(const Eigen::VectorXd& c,
                                                          const Eigen::VectorXd& q_arm,
                                                          const Eigen::Vector2d& q_head,
                                                          int tag_id) const {
  const auto it = tag_paths_.find(tag_id);
  if (it == tag_paths_.end())
    throw std::invalid_argument("KinematicCalibrator: unknown tag id " + std::to_string(tag_id));
  if (q_arm.size() != static_cast<int>(arm_q_.size()))
    throw std::invalid_argument("KinematicCalibrator: q_arm has " + std::to_string(q_arm.size()) +
                                " values, expected " + std::to_string(arm_q_.size()));
  const Eigen::VectorXd q = FullQ(q_arm, q_head);
  return Fk(camera_path_, c, q).inverse() * Fk(it->second, c, q);
}

Eigen::Isometry3d KinematicCalibrator::PredictLinkInCamera(const Eigen::VectorXd& c,
                                                           const Eigen::VectorXd& q_arm,
                                                           const Eigen::Vector2d& q_head,
                                                           const std::string& link) const {
  if (q_arm.size() != static_cast<int>(arm_q_.size()))
    throw std::invalid_argument("KinematicCalibrator: q_arm has " + std::to_string(q_arm.size()) +
                                " values, expected " + std::to_string(arm_q_.size()));
  const Eigen::VectorXd q = FullQ(q_arm, q_head);
  return Fk(camera_path_, c, q).inverse() * Fk(PathTo(model_.link_index(link)), c, q);
}

CalibrationResult KinematicCalibrator::Fit(const std::vector<CalibrationObservation>& observations,
                                           const Eigen::VectorXd& c0) const {
  const int n = num_parameters();
  if (c0.size() != 0 && c0.size() != n)
    throw std::invalid_argument("KinematicCalibrator::Fit: the start has " + std::to_string(c0.size()) +
                                " values, expected 0 or " + std::to_string(n));
  if (!c0.allFinite()) throw std::invalid_argument("KinematicCalibrator::Fit: the start is not finite");
  const int k = static_cast<int>(observations.size());
  for (int i = 0; i < k; ++i) {
    const CalibrationObservation& o = observations[i];
    const std::string what = "calibration observation " + std::to_string(i) + ": ";
    if (o.q_arm.size() != static_cast<int>(arm_q_.size()))
      throw std::invalid_argument(what + "q_arm has " + std::to_string(o.q_arm.size()) +
                                  " values, expected " + std::to_string(arm_q_.size()));
    if (!o.q_arm.allFinite() || !o.q_head.allFinite() || !o.X_CT.matrix().allFinite())
      throw std::invalid_argument(what + "a value is not finite");
    if (!tag_paths_.count(o.tag_id))
      throw std::invalid_argument(what + "unknown tag id " + std::to_string(o.tag_id));
    if (!(std::isfinite(o.weight) && o.weight > 0))
      throw std::invalid_argument(what + "weight must be finite and > 0");
  }
  CalibrationResult result;
  result.joints = options_.joints;
  result.observations = k;
  Eigen::VectorXd c = Eigen::VectorXd::Zero(n);

  std::vector<Eigen::VectorXd> full_q;
  for (const auto& o : observations) full_q.push_back(FullQ(o.q_arm, o.q_head));
  // The stacked residual (6 per observation, then the prior's n); also the unweighted RMS.
  const int m = 6 * k + n;
  auto residual = [&](const Eigen::VectorXd& x, Eigen::VectorXd* r, double* rms_m,
                      double* rms_rad) {
    r->resize(m);
    double st = 0, sr = 0;
    for (int i = 0; i < k; ++i) {
      const CalibrationObservation& o = observations[i];
      const Eigen::Isometry3d X = Fk(camera_path_, x, full_q[i]).inverse() *
                                  Fk(tag_paths_.at(o.tag_id), x, full_q[i]);
      const Eigen::Vector3d dp = o.X_CT.translation() - X.translation();
      const Eigen::Vector3d dw = RotationVector(X.linear().transpose() * o.X_CT.linear());
      st += dp.squaredNorm();
      sr += dw.squaredNorm();
      const double s = std::sqrt(o.weight);
      r->segment<3>(6 * i) = s * dp / options_.obs_sigma_t_m;
      r->segment<3>(6 * i + 3) = s * dw / options_.obs_sigma_r_rad;
    }
    for (int p = 0; p < n; ++p)
      (*r)[6 * k + p] = x[p] / (p % 6 < 3 ? options_.prior_sigma_t_m : options_.prior_sigma_r_rad);
    if (rms_m) *rms_m = k > 0 ? std::sqrt(st / k) : 0.0;
    if (rms_rad) *rms_rad = k > 0 ? std::sqrt(sr / k) : 0.0;
  };

  Eigen::VectorXd r;
  residual(c, &r, &result.rms_before_m, &result.rms_before_rad);
  result.cost_before = r.squaredNorm();
  if (c0.size() == n) {  // the iterations start from c0 (the before figures stay the model's)
    c = c0;
    residual(c, &r, nullptr, nullptr);
  }
  auto finish = [&](CalibrationStatus status) {
    Eigen::VectorXd rr;
    residual(c, &rr, &result.rms_after_m, &result.rms_after_rad);
    result.cost_after = rr.squaredNorm();
    result.status = status;
    result.corrections.clear();
    result.X_PJ.clear();
    for (size_t j = 0; j < options_.joints.size(); ++j) {
      result.corrections.push_back(c.segment<6>(6 * static_cast<int>(j)));
      result.X_PJ.push_back(model_.joint(model_.joint_index(options_.joints[j])).X_PJ *
                            CorrectionTransform(c.data() + 6 * j));
    }
    return result;
  };
  if (k < options_.min_observations) {
    result.message = std::to_string(k) + " observation(s), fewer than min_observations " +
                     std::to_string(options_.min_observations);
    return finish(CalibrationStatus::kTooFewObservations);
  }

  Eigen::MatrixXd J(m, n);
  Eigen::VectorXd rp, rm, x_try, r_try;
  double cost = result.cost_before;
  double lambda = 1e-3;
  const double h = options_.jacobian_step;
  for (int it = 0; it < options_.max_iterations; ++it) {
    result.iterations = it + 1;
    // Central differences, one parameter at a time.
    for (int p = 0; p < n; ++p) {
      x_try = c;
      x_try[p] += h;
      residual(x_try, &rp, nullptr, nullptr);
      x_try[p] -= 2 * h;
      residual(x_try, &rm, nullptr, nullptr);
      J.col(p) = (rp - rm) / (2 * h);
    }
    const Eigen::MatrixXd H = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    const Eigen::VectorXd d = H.diagonal().cwiseMax(1e-12 * std::max(1.0, H.diagonal().maxCoeff()));
    bool accepted = false;
    double new_cost = cost;
    for (int inner = 0; inner < 30; ++inner) {
      Eigen::MatrixXd A = H;
      A.diagonal() += lambda * d;
      const Eigen::VectorXd dx = A.ldlt().solve(-g);
      x_try = c + dx;
      residual(x_try, &r_try, nullptr, nullptr);
      new_cost = r_try.squaredNorm();
      if (std::isfinite(new_cost) && new_cost < cost) {
        accepted = true;
        break;
      }
      lambda *= 4;
    }
    if (!accepted) {
      result.message = "no damping lowers the cost further";
      return finish(CalibrationStatus::kConverged);
    }
    const double decrease = cost - new_cost;
    c = x_try;
    r = r_try;
    cost = new_cost;
    lambda = std::max(lambda / 3, 1e-12);
    if (decrease <= options_.relative_tolerance * cost) {
      result.message = "relative cost decrease below tolerance";
      return finish(CalibrationStatus::kConverged);
    }
  }
  result.message = "max_iterations reached";
  return finish(CalibrationStatus::kMaxIterations);
}

std::string CalibratedUrdf(const std::string& model_urdf_xml, const CalibrationResult& result,
                           const std::string& source_name) {
  std::vector<std::pair<std::string, Eigen::Isometry3d>> origins;
  for (size_t j = 0; j < result.joints.size() && j < result.X_PJ.size(); ++j)
    origins.emplace_back(result.joints[j], result.X_PJ[j]);
  return SetJointOrigins(model_urdf_xml, origins, source_name);
}

}  // namespace shelly::executor
