// The kinematic calibration (calibration.h) on seeded PerturbUrdf worlds: observations computed
// from the WORLD's FK (ik::RobotModel, an implementation independent of the calibrator's own
// FK), exact and with noise; the calibrated model's prediction of the grasp frame in the camera
// frame at held-out random arm / head configurations, checked against the world's FK.
#include "shelly/executor/calibration.h"

#include <gtest/gtest.h>

#include <limits>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "shelly/executor/simulated_shelly.h"
#include "shelly/ik/random.h"

namespace shelly::executor {
namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
std::string UrdfDir() {
  const std::string p = SHELLY_URDF;
  return p.substr(0, p.rfind('/'));
}

struct Config {
  Eigen::VectorXd q_arm;
  Eigen::Vector2d q_head;
};

// Uniform random arm configurations within 5 % of each range clear of the limits, and head
// poses within the head's limits.
std::vector<Config> RandomConfigs(const ik::RobotModel& model, int count, std::uint64_t seed) {
  ik::SplitMix64 rng(seed);
  std::vector<Config> out;
  const auto arm = DefaultCalibrationArmJoints();
  for (int i = 0; i < count; ++i) {
    Config c;
    c.q_arm.resize(static_cast<int>(arm.size()));
    for (size_t j = 0; j < arm.size(); ++j) {
      const ik::Joint& jt = model.joint(model.joint_index(arm[j]));
      const double span = jt.upper - jt.lower;
      c.q_arm[static_cast<int>(j)] = rng.Uniform(jt.lower + 0.05 * span, jt.upper - 0.05 * span);
    }
    for (int h = 0; h < 2; ++h) {
      const ik::Joint& jt =
          model.joint(model.joint_index(h == 0 ? "head_yaw_joint" : "head_pitch_joint"));
      c.q_head[h] = rng.Uniform(jt.lower, jt.upper);
    }
    out.push_back(c);
  }
  return out;
}

// X_C<link> of `model` by its own FK (ik::RobotModel::ForwardKinematicsAllLinks).
Eigen::Isometry3d LinkInCamera(const ik::RobotModel& model, const Config& c, const std::string& link) {
  Eigen::VectorXd q = model.home_configuration();
  const auto arm = DefaultCalibrationArmJoints();
  for (size_t j = 0; j < arm.size(); ++j) q[model.joint(model.joint_index(arm[j])).q_index] = c.q_arm[static_cast<int>(j)];
  q[model.joint(model.joint_index("head_yaw_joint")).q_index] = c.q_head[0];
  q[model.joint(model.joint_index("head_pitch_joint")).q_index] = c.q_head[1];
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(q, &X);
  return X[model.link_index("rgbd_optical_frame")].inverse() * X[model.link_index(link)];
}

double AngleOf(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle(); }

// Observations of both tags at `configs` from the world's FK, with Gaussian noise (sigma per
// component: translation m, rotation rad as a random rotation vector).
std::vector<CalibrationObservation> Observe(const ik::RobotModel& world,
                                            const std::vector<Config>& configs, double noise_t_m,
                                            double noise_r_rad, std::uint64_t seed) {
  ik::SplitMix64 rng(seed);
  auto gauss = [&] {
    const double u1 = 1.0 - rng.Uniform01(), u2 = rng.Uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
  };
  std::vector<CalibrationObservation> obs;
  for (size_t i = 0; i < configs.size(); ++i) {
    CalibrationObservation o;
    o.q_arm = configs[i].q_arm;
    o.q_head = configs[i].q_head;
    o.tag_id = i % 2 == 0 ? 25 : 26;
    o.X_CT = LinkInCamera(world, configs[i], o.tag_id == 25 ? "hand_tag" : "hand_tag2");
    const Eigen::Vector3d dp(gauss(), gauss(), gauss()), dw(gauss(), gauss(), gauss());
    o.X_CT.translation() += noise_t_m * dp;
    const Eigen::Vector3d w = noise_r_rad * dw;
    if (w.norm() > 0) o.X_CT.linear() = o.X_CT.linear() * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    obs.push_back(o);
  }
  return obs;
}

struct Prediction {
  double max_m = 0, max_rad = 0, mean_m = 0, mean_rad = 0;
};
// The grasp frame in the camera frame, `model` vs `world`, over `configs`.
Prediction PredictionError(const ik::RobotModel& model, const ik::RobotModel& world,
                           const std::vector<Config>& configs) {
  Prediction p;
  for (const Config& c : configs) {
    const Eigen::Isometry3d A = LinkInCamera(model, c, "grasp_frame");
    const Eigen::Isometry3d B = LinkInCamera(world, c, "grasp_frame");
    const double e = (A.translation() - B.translation()).norm();
    const double a = AngleOf(A.linear().transpose() * B.linear());
    p.max_m = std::max(p.max_m, e);
    p.max_rad = std::max(p.max_rad, a);
    p.mean_m += e / configs.size();
    p.mean_rad += a / configs.size();
  }
  return p;
}

ik::RobotModel World(const std::string& urdf, double st, double sr, std::uint64_t seed) {
  PerturbationOptions o;
  o.sigma_t_m = st;
  o.sigma_r_rad = sr;
  o.seed = seed;
  return ik::RobotModel::FromUrdfString(PerturbUrdf(urdf, o).urdf, "world", UrdfDir());
}

struct Case {
  double sigma_t_m, sigma_r_rad;
  double noise_t_m, noise_r_rad;
  // The stated tolerance: the calibrated model's grasp frame in the camera frame, max over the
  // held-out configurations, m / rad.
  double tol_m, tol_rad;
};

class CalibrationSigma : public ::testing::TestWithParam<Case> {};

TEST_P(CalibrationSigma, PredictsHeldOutGraspFrameInCamera) {
  const Case cs = GetParam();
  const std::string urdf = ReadFile(SHELLY_URDF);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicCalibrator calibrator(model);
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const ik::RobotModel world = World(urdf, cs.sigma_t_m, cs.sigma_r_rad, seed);
    const auto train = RandomConfigs(model, 30, 100 + seed);
    const auto held_out = RandomConfigs(model, 40, 200 + seed);
    const auto obs = Observe(world, train, cs.noise_t_m, cs.noise_r_rad, 300 + seed);
    const CalibrationResult r = calibrator.Fit(obs);
    const ik::RobotModel calibrated =
        ik::RobotModel::FromUrdfString(CalibratedUrdf(urdf, r), "calibrated", UrdfDir());
    const Prediction before = PredictionError(model, world, held_out);
    const Prediction after = PredictionError(calibrated, world, held_out);
    std::printf(
        "sigma %.3f m / %.2f rad, noise %.4f m / %.3f rad, seed %d: %s in %d iterations; "
        "residual RMS %.1f mm / %.4f rad -> %.3f mm / %.5f rad; held-out grasp frame in camera: "
        "before mean %.1f mm / %.3f rad (max %.1f / %.3f), after mean %.3f mm / %.5f rad "
        "(max %.3f / %.5f)\n",
        cs.sigma_t_m, cs.sigma_r_rad, cs.noise_t_m, cs.noise_r_rad, static_cast<int>(seed),
        ToString(r.status), r.iterations, 1e3 * r.rms_before_m, r.rms_before_rad,
        1e3 * r.rms_after_m, r.rms_after_rad, 1e3 * before.mean_m, before.mean_rad,
        1e3 * before.max_m, before.max_rad, 1e3 * after.mean_m, after.mean_rad, 1e3 * after.max_m,
        after.max_rad);
    EXPECT_EQ(r.status, CalibrationStatus::kConverged) << r.message;
    EXPECT_LT(r.cost_after, r.cost_before);
    EXPECT_LT(after.max_m, cs.tol_m) << "seed " << seed;
    EXPECT_LT(after.max_rad, cs.tol_rad) << "seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Sigmas, CalibrationSigma,
    ::testing::Values(Case{0.003, 0.01, 0, 0, 1e-4, 5e-4}, Case{0.025, 0.13, 0, 0, 1e-4, 5e-4},
                      Case{0.05, 0.26, 0, 0, 1e-4, 5e-4},
                      Case{0.003, 0.01, 0.0005, 0.005, 3e-3, 0.01},
                      Case{0.025, 0.13, 0.0005, 0.005, 3e-3, 0.01},
                      Case{0.05, 0.26, 0.0005, 0.005, 3e-3, 0.01}));

// The corrected URDF (SetJointOrigins' rpy) gives the model whose FK is the calibrator's
// corrected FK; the hand-mesh origins, on neither tag's nor the camera's path, stay exactly 0.
TEST(Calibration, CorrectedUrdfIsTheFittedModelAndUnseenJointsStayZero) {
  const std::string urdf = ReadFile(SHELLY_URDF);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const ik::RobotModel world = World(urdf, 0.025, 0.13, 7);
  const KinematicCalibrator calibrator(model);
  const CalibrationResult r = calibrator.Fit(Observe(world, RandomConfigs(model, 20, 8), 0, 0, 9));
  ASSERT_EQ(r.status, CalibrationStatus::kConverged) << r.message;
  Eigen::VectorXd c(calibrator.num_parameters());
  for (size_t j = 0; j < r.corrections.size(); ++j) c.segment<6>(6 * static_cast<int>(j)) = r.corrections[j];
  const ik::RobotModel calibrated =
      ik::RobotModel::FromUrdfString(CalibratedUrdf(urdf, r), "calibrated", UrdfDir());
  for (const Config& cf : RandomConfigs(model, 20, 10)) {
    for (const char* link : {"grasp_frame", "hand_tag", "hand_tag2"}) {
      const Eigen::Isometry3d A = calibrator.PredictLinkInCamera(c, cf.q_arm, cf.q_head, link);
      const Eigen::Isometry3d B = LinkInCamera(calibrated, cf, link);
      EXPECT_LT((A.matrix() - B.matrix()).cwiseAbs().maxCoeff(), 1e-12) << link;
    }
  }
  for (size_t j = 0; j < r.joints.size(); ++j) {
    if (r.joints[j] == "rightWrist2_link_to_ThandMesh2_pre" ||
        r.joints[j] == "ThandMesh2_pre_to_grabPositionHandR") {
      EXPECT_EQ(r.corrections[j].cwiseAbs().maxCoeff(), 0.0) << r.joints[j];
    } else {
      EXPECT_GT(r.corrections[j].cwiseAbs().maxCoeff(), 0.0) << r.joints[j];
    }
  }
}

TEST(Calibration, TooFewObservationsFitsNothing) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const ik::RobotModel world = World(ReadFile(SHELLY_URDF), 0.025, 0.13, 7);
  const KinematicCalibrator calibrator(model);
  const CalibrationResult r = calibrator.Fit(Observe(world, RandomConfigs(model, 5, 8), 0, 0, 9));
  EXPECT_EQ(r.status, CalibrationStatus::kTooFewObservations);
  EXPECT_EQ(r.iterations, 0);
  for (const auto& c : r.corrections) EXPECT_EQ(c.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(r.rms_before_m, r.rms_after_m);
  EXPECT_GT(r.rms_before_m, 0.0);
}

// A start (Fit's c0): a fit started from a converged fit's corrections ends at the same
// corrections (within the fit's tolerance) with the model's "before" figures; a start of the
// wrong size or not finite is an error.
TEST(Calibration, WarmStartEndsWhereTheColdFitDid) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const ik::RobotModel world = World(ReadFile(SHELLY_URDF), 0.025, 0.13, 7);
  const KinematicCalibrator calibrator(model);
  const auto obs = Observe(world, RandomConfigs(model, 12, 8), 0, 0, 9);
  const CalibrationResult cold = calibrator.Fit(obs);
  ASSERT_EQ(cold.status, CalibrationStatus::kConverged);
  Eigen::VectorXd c0(calibrator.num_parameters());
  for (size_t j = 0; j < cold.corrections.size(); ++j) c0.segment<6>(6 * static_cast<int>(j)) = cold.corrections[j];
  const CalibrationResult warm = calibrator.Fit(obs, c0);
  EXPECT_EQ(warm.rms_before_m, cold.rms_before_m);
  EXPECT_LE(warm.iterations, 3);
  EXPECT_LT(warm.rms_after_m, 1e-4);
  for (size_t j = 0; j < cold.corrections.size(); ++j)
    EXPECT_LT((warm.corrections[j] - cold.corrections[j]).cwiseAbs().maxCoeff(), 1e-4) << j;
  EXPECT_THROW(calibrator.Fit(obs, Eigen::VectorXd::Zero(5)), std::invalid_argument);
  Eigen::VectorXd bad = c0;
  bad[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(calibrator.Fit(obs, bad), std::invalid_argument);
}

TEST(Calibration, BadObservationsAndOptionsThrowNamingThem) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicCalibrator calibrator(model);
  std::vector<CalibrationObservation> obs = Observe(model, RandomConfigs(model, 6, 1), 0, 0, 1);
  obs[3].tag_id = 99;
  EXPECT_THROW(
      {
        try {
          calibrator.Fit(obs);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("observation 3"), std::string::npos) << e.what();
          throw;
        }
      },
      std::invalid_argument);
  obs[3].tag_id = 25;
  obs[2].weight = 0;
  EXPECT_THROW(calibrator.Fit(obs), std::invalid_argument);
  obs[2].weight = 1;
  obs[1].q_arm.resize(3);
  EXPECT_THROW(calibrator.Fit(obs), std::invalid_argument);
  CalibrationOptions o;
  o.prior_sigma_t_m = 0;
  EXPECT_THROW(KinematicCalibrator(model, o), std::invalid_argument);
  o = CalibrationOptions();
  o.joints = {"rightElbow", "rightElbow"};
  EXPECT_THROW(KinematicCalibrator(model, o), std::invalid_argument);
  o.joints = {"no_such_joint"};
  EXPECT_THROW(KinematicCalibrator(model, o), ik::ModelError);
}

// With the model itself as the world, the fit starts at the optimum: nothing to correct.
TEST(Calibration, ExactModelNeedsNoCorrection) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicCalibrator calibrator(model);
  const CalibrationResult r = calibrator.Fit(Observe(model, RandomConfigs(model, 10, 3), 0, 0, 1));
  EXPECT_EQ(r.status, CalibrationStatus::kConverged);
  EXPECT_LT(r.rms_before_m, 1e-12);
  for (const auto& c : r.corrections) EXPECT_LT(c.cwiseAbs().maxCoeff(), 1e-9);
}

}  // namespace
}  // namespace shelly::executor
