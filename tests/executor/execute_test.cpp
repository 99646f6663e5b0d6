// Trajectory execution on the simulated Shelly: ok, tracking error, timeout, invalid input,
// and the predicted collision with a box in the way.
#include "shelly/executor/execute.h"

#include <gtest/gtest.h>

#include <fstream>
#include <algorithm>
#include <functional>
#include <limits>
#include <random>
#include <sstream>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly_paths.h"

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
// The shipped URDF with one joint's <limit> attribute replaced.
ik::RobotModel EditedModel(const std::string& joint, const std::string& attribute,
                           const std::string& value) {
  std::string urdf = ReadFile(SHELLY_URDF);
  const size_t j = urdf.find("<joint name=\"" + joint + "\"");
  const size_t lim = urdf.find("<limit", j);
  const size_t a = urdf.find(attribute + "=\"", lim) + attribute.size() + 2;
  urdf.replace(a, urdf.find('"', a) - a, value);
  return ik::RobotModel::FromUrdfString(urdf, "edited", UrdfDir());
}

// Records every command sent to the wrapped back-end.
class RecordingBackend : public ArmBackend {
 public:
  explicit RecordingBackend(ArmBackend* inner) : inner_(inner) {}
  const std::vector<MotorParams>& motors() const override { return inner_->motors(); }
  void SetPositions(const Eigen::VectorXd& q, const Eigen::VectorXd& v) override {
    commands.push_back(q);
    inner_->SetPositions(q, v);
  }
  void States(std::vector<MotorState>* s) const override { inner_->States(s); }
  void Advance(double dt) override {
    inner_->Advance(dt);
    if (on_advance) on_advance();
  }
  double time_s() const override { return inner_->time_s(); }
  std::vector<Eigen::VectorXd> commands;
  std::function<void()> on_advance;

 protected:
  Eigen::VectorXd EncoderPositions() const override {
    std::vector<MotorState> s;
    inner_->States(&s);
    Eigen::VectorXd q(s.size());
    for (size_t i = 0; i < s.size(); ++i) q[i] = s[i].position_rad;
    return q;
  }

 private:
  ArmBackend* inner_;
};

class ExecuteTest : public ::testing::Test {
 protected:
  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  ik::KinematicChain chain_{model_, "base_link", "grabPositionHandR"};

  Eigen::VectorXd Goal() const {
    Eigen::VectorXd q = chain_.home();
    q << -0.9, -0.5, 0.3, 1.0, 0.2, 0.3, 0.2;  // wrist2 below 0.284 (the tag plate)
    return q;
  }
  planning::Trajectory Plan(const std::vector<Eigen::VectorXd>& waypoints) const {
    planning::TimingResult r = planning::TimeParameterize(waypoints, planning::ChainLimits(chain_));
    EXPECT_EQ(r.status, planning::TimingStatus::kOk) << r.message;
    return r.trajectory;
  }
  ExecutionOptions Options() const {
    ExecutionOptions o;
    o.joint_names = chain_.joint_names();
    return o;
  }
};

TEST_F(ExecuteTest, FollowsTheTrajectoryToTheGoalWithBacklash) {
  SimulatedShelly sim(ik::RobotModel::FromUrdfFile(SHELLY_URDF));
  const planning::Trajectory traj = Plan({chain_.home(), Goal()});
  const ExecutionReport r = ExecuteTrajectory(&sim, traj, Options());
  ASSERT_EQ(r.status, ExecutionStatus::kOk) << r.message;
  std::printf("duration %.3f s (trajectory %.3f s), max tracking error %.3g rad, %d commands\n",
              r.duration_s, traj.duration_s(), r.max_tracking_error_rad, r.commands);
  EXPECT_GE(r.duration_s, traj.duration_s() - 1e-9);
  EXPECT_LE(r.duration_s, traj.duration_s() + 0.02);
  EXPECT_LT(r.max_tracking_error_rad, 0.02);
  std::vector<MotorState> s;
  sim.States(&s);
  const Eigen::VectorXd goal = Goal();
  for (int j = 0; j < 7; ++j) {
    const int i = sim.motor_index(chain_.joint_names()[j]);
    EXPECT_NEAR(s[i].position_rad, goal[j], 1e-6);
    EXPECT_FALSE(s[i].moving);
    // Approached from one side: the output lags the encoder by half a band (or less, for a
    // joint whose motion reversed inside the band), never more.
    EXPECT_LE(std::abs(sim.output_rad(i) - goal[j]),
              0.5 * DefaultBacklash().at(chain_.joint_names()[j]) + 1e-12);
  }
  EXPECT_EQ(r.failure_time_s, -1.0);
}

TEST_F(ExecuteTest, OnAPerturbedWorldTheEncodersTrackButTheHandIsElsewhere) {
  PerturbationOptions p;
  p.sigma_t_m = 0.01;
  p.sigma_r_rad = 0.02;
  p.seed = 5;
  const std::string urdf = PerturbUrdf(ReadFile(SHELLY_URDF), p).urdf;
  SimulatedShelly sim(ik::RobotModel::FromUrdfString(urdf, "world", UrdfDir()));
  const ExecutionReport r = ExecuteTrajectory(&sim, Plan({chain_.home(), Goal()}), Options());
  ASSERT_EQ(r.status, ExecutionStatus::kOk) << r.message;
  std::vector<MotorState> s;
  sim.States(&s);
  Eigen::VectorXd encoders(7);
  for (int j = 0; j < 7; ++j)
    encoders[j] = s[sim.motor_index(chain_.joint_names()[j])].position_rad;
  EXPECT_LT((encoders - Goal()).cwiseAbs().maxCoeff(), 1e-6);
  // The controller's model at the encoders is not where the world robot's hand is.
  ik::ChainWorkspace ws = chain_.MakeWorkspace();
  chain_.ForwardKinematics(encoders, &ws);
  const double off_m =
      (sim.TrueLinkPose("grabPositionHandR").translation() - ws.X_RT.translation()).norm();
  std::printf("perturbed world (sigma 10 mm, 0.02 rad): hand %.1f mm from the model's\n",
              1e3 * off_m);
  EXPECT_GT(off_m, 0.01);
}

TEST_F(ExecuteTest, ASlowMotorIsATrackingErrorNamingIt) {
  SimulatedShelly sim(EditedModel("rightElbow", "velocity", "0.3"));
  const ExecutionReport r = ExecuteTrajectory(&sim, Plan({chain_.home(), Goal()}), Options());
  ASSERT_EQ(r.status, ExecutionStatus::kTrackingError) << r.message;
  EXPECT_EQ(r.failed_joint, "rightElbow");
  EXPECT_GT(r.failure_time_s, 0.0);
  EXPECT_GT(r.max_tracking_error_rad, 0.02);
  // It stopped: nothing moves afterwards.
  std::vector<MotorState> s;
  sim.States(&s);
  for (const MotorState& m : s) EXPECT_FALSE(m.moving);
}

TEST_F(ExecuteTest, TimesOutInBackendTime) {
  SimulatedShelly sim(EditedModel("rightElbow", "velocity", "0.3"));
  const planning::Trajectory traj = Plan({chain_.home(), Goal()});
  ExecutionOptions o = Options();
  o.tracking_tolerance_rad = 10.0;
  o.timeout_s = traj.duration_s() + 0.5;  // the elbow needs 0.85 rad / 0.3 rad/s = 2.8 s
  const ExecutionReport r = ExecuteTrajectory(&sim, traj, o);
  ASSERT_EQ(r.status, ExecutionStatus::kTimeout) << r.message;
  EXPECT_NEAR(r.duration_s, o.timeout_s, 0.011);
  // With time enough it arrives.
  SimulatedShelly sim2(EditedModel("rightElbow", "velocity", "0.3"));
  o.timeout_s = 10.0;
  EXPECT_EQ(ExecuteTrajectory(&sim2, traj, o).status, ExecutionStatus::kOk);
}

TEST_F(ExecuteTest, BadInputIsInvalidInputBeforeAnyCommand) {
  SimulatedShelly inner(EditedModel("rightElbow", "upper", "0.9"));
  RecordingBackend sim(&inner);
  const planning::Trajectory traj = Plan({chain_.home(), Goal()});  // elbow to 1.0
  ExecutionReport r = ExecuteTrajectory(&sim, traj, Options());
  EXPECT_EQ(r.status, ExecutionStatus::kInvalidInput);
  EXPECT_EQ(r.failed_joint, "rightElbow");
  EXPECT_NE(r.message.find("outside its limits"), std::string::npos) << r.message;

  ExecutionOptions o = Options();
  o.joint_names[2] = "nope";
  r = ExecuteTrajectory(&sim, traj, o);
  EXPECT_EQ(r.status, ExecutionStatus::kInvalidInput);
  EXPECT_NE(r.message.find("'nope'"), std::string::npos);
  o = Options();
  o.control_dt_s = 0.0;
  EXPECT_NE(ExecuteTrajectory(&sim, traj, o).message.find("control_dt_s"), std::string::npos);
  o = Options();
  o.joint_names.pop_back();
  EXPECT_EQ(ExecuteTrajectory(&sim, traj, o).status, ExecutionStatus::kInvalidInput);
  // A trajectory that does not start at the encoders.
  Eigen::VectorXd start = chain_.home();
  start[0] -= 0.5;
  r = ExecuteTrajectory(&sim, Plan({start, chain_.home()}), Options());
  EXPECT_EQ(r.status, ExecutionStatus::kInvalidInput);
  EXPECT_EQ(r.failed_joint, "rightShoulder1");
  EXPECT_TRUE(sim.commands.empty());
  EXPECT_EQ(ExecuteTrajectory(nullptr, traj, Options()).status, ExecutionStatus::kInvalidInput);
}

TEST_F(ExecuteTest, StopsBeforeABoxInTheWayAndNeverCommandsIntoIt) {
  const auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model_));
  const auto acm = collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
  collision::World world;
  collision::CollisionChecker checker(model_, geometry, acm, &world);
  auto context = checker.MakeContext();
  const Eigen::VectorXd home = chain_.home(), goal = Goal();
  const planning::Trajectory traj = Plan({home, goal});
  {
    const auto mr = checker.CheckMotion(home, goal, 0.005, &context);
    ASSERT_TRUE(mr.valid) << "the free path must be free: " << mr.t_first_collision << " "
                          << checker.body_name(mr.collision.first.body_a, context) << " / "
                          << checker.body_name(mr.collision.first.body_b, context);
  }
  // Free run with the checker: ok.
  {
    SimulatedShelly sim(ik::RobotModel::FromUrdfFile(SHELLY_URDF));
    ExecutionOptions o = Options();
    o.checker = &checker;
    const ExecutionReport r = ExecuteTrajectory(&sim, traj, o);
    EXPECT_EQ(r.status, ExecutionStatus::kOk) << r.message;
    EXPECT_GT(r.collision_checks, 0);
  }
  // A 12 cm box where the hand is at 60 % of the way.
  ik::ChainWorkspace ws = chain_.MakeWorkspace();
  Eigen::VectorXd q_mid;
  traj.Sample(0.6 * traj.duration_s(), &q_mid, nullptr, nullptr);
  chain_.ForwardKinematics(q_mid, &ws);
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
  X_WB.translation() = ws.X_RT.translation();
  world.AddBox("box", Eigen::Vector3d(0.12, 0.12, 0.12), X_WB);
  ASSERT_FALSE(checker.Check(home, &context).in_collision);
  ASSERT_TRUE(checker.Check(q_mid, &context).in_collision);

  SimulatedShellyOptions no_backlash;
  no_backlash.backlash_rad.clear();
  SimulatedShelly inner(ik::RobotModel::FromUrdfFile(SHELLY_URDF), no_backlash);
  RecordingBackend sim(&inner);
  int true_collisions = 0, true_checks = 0;
  sim.on_advance = [&]() {
    const Eigen::VectorXd& q = inner.TrueConfiguration();
    Eigen::VectorXd q_chain(7);
    for (int j = 0; j < 7; ++j) q_chain[j] = q[chain_.model_q_indices()[j]];
    ++true_checks;
    if (checker.Check(q_chain, &context).in_collision) ++true_collisions;
  };
  ExecutionOptions o = Options();
  o.checker = &checker;
  o.lookahead_s = 0.3;
  const ExecutionReport r = ExecuteTrajectory(&sim, traj, o);
  ASSERT_EQ(r.status, ExecutionStatus::kPredictedCollision) << r.message;
  std::printf("%s\n", r.message.c_str());
  EXPECT_NE(r.collision_bodies.find("box"), std::string::npos);
  EXPECT_GT(r.failure_time_s, 0.0);
  EXPECT_LT(r.failure_time_s, 0.6 * traj.duration_s());
  // It stopped about one look-ahead before the collision (within a check step).
  EXPECT_LE(r.stop_time_s, r.failure_time_s - o.lookahead_s + o.check_dt_s + 1e-9);
  EXPECT_GT(r.stop_time_s, r.failure_time_s - o.lookahead_s - o.control_dt_s - o.check_dt_s);
  // Every command, and the motion between consecutive commands, is free; so is every true state.
  ASSERT_FALSE(sim.commands.empty());
  Eigen::VectorXd prev = home;
  for (const Eigen::VectorXd& c : sim.commands) {
    Eigen::VectorXd q_chain(7);
    for (int j = 0; j < 7; ++j) q_chain[j] = c[sim.motor_index(chain_.joint_names()[j])];
    EXPECT_TRUE(checker.CheckMotion(prev, q_chain, 0.002, &context).valid);
    prev = q_chain;
  }
  EXPECT_GT(true_checks, 0);
  EXPECT_EQ(true_collisions, 0);
  std::vector<MotorState> s;
  inner.States(&s);
  for (const MotorState& m : s) EXPECT_FALSE(m.moving);
}

// Backlash compensation, known answer: two joints, bands 0.06 and 0.02 rad. The take-up puts
// each motor on the side of its first motion (joint 1 first moves down), each waypoint is the
// output's plus half a band on the side of the latest motion, and where joint 0 reverses its
// motor alone crosses its band first.
TEST(BacklashCompensatedPath, KnownAnswer) {
  const Eigen::Vector2d band(0.06, 0.02), zero(0, 0);
  const std::vector<Eigen::VectorXd> path{Eigen::Vector2d(0, 0), Eigen::Vector2d(0.1, 0),
                                          Eigen::Vector2d(0.1, -0.05), Eigen::Vector2d(0, -0.05)};
  const auto m = BacklashCompensatedPath(path, zero, zero, band);
  const std::vector<Eigen::Vector2d> want{{0, 0},        {0.03, -0.01}, {0.13, -0.01},
                                          {0.13, -0.06}, {0.07, -0.06}, {-0.03, -0.06}};
  ASSERT_EQ(m.size(), want.size());
  for (size_t k = 0; k < m.size(); ++k)
    EXPECT_LT((m[k] - want[k]).cwiseAbs().maxCoeff(), 1e-15) << k << ": " << m[k].transpose();
  // Run through the dead-band, the motors leave the outputs on the path (moved to start at
  // the outputs): waypoint by waypoint, the outputs are the path's (or hold at a take-up).
  Eigen::VectorXd o = zero;
  std::vector<Eigen::VectorXd> outs;
  for (const auto& w : m) {
    o = DeadBandOutput(o, w, band);
    if (outs.empty() || (o - outs.back()).cwiseAbs().maxCoeff() > 1e-15) outs.push_back(o);
  }
  ASSERT_EQ(outs.size(), path.size());
  for (size_t k = 0; k < path.size(); ++k) EXPECT_LT((outs[k] - path[k]).cwiseAbs().maxCoeff(), 1e-15);
  // An output within its band of the encoder, not at it: the path moved to start there.
  const Eigen::Vector2d enc(0.01, 0.0), out(-0.01, 0.005);
  const auto m2 = BacklashCompensatedPath(path, enc, out, band);
  EXPECT_LT((m2.front() - enc).norm(), 1e-15);
  EXPECT_LT((m2.back() - Eigen::Vector2d(-0.01 - 0.03, -0.045 - 0.01)).norm(), 1e-15);
  // Bad input names what is wrong.
  EXPECT_THROW(BacklashCompensatedPath({}, zero, zero, band), std::invalid_argument);
  EXPECT_THROW(BacklashCompensatedPath(path, zero, Eigen::Vector2d(0.04, 0), band),
               std::invalid_argument);
  EXPECT_THROW(BacklashCompensatedPath(path, zero, zero, Eigen::Vector2d(-0.01, 0)),
               std::invalid_argument);
}

// Distance from q to the polyline through `path` (joint space, rad).
double DistanceToPolyline(const Eigen::VectorXd& q, const std::vector<Eigen::VectorXd>& path) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t k = 1; k < path.size(); ++k) {
    const Eigen::VectorXd d = path[k] - path[k - 1];
    const double len2 = d.squaredNorm();
    const double t = len2 > 0 ? std::clamp((q - path[k - 1]).dot(d) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (q - (path[k - 1] + t * d)).norm());
  }
  return best;
}

// On the simulated Shelly (1.5 x the default dead-bands, the bench's largest), seeded paths
// of 4 waypoints (a seeded start, then steps of up to 0.25 rad per joint, so joints reverse): executed through BacklashCompensatedPath the TRUE
// outputs stay within 2 mrad of the path's polyline at every step (the blends' 1e-3 rad plus a
// control step's share) and end on its goal; the motors' path alone leaves them up to half a
// band behind. The look-ahead's dead-band predicts the true outputs at the end.
TEST_F(ExecuteTest, CompensatedPathsKeepTheOutputsOnThePath) {
  SimulatedShellyOptions so;
  for (auto& [j, b] : so.backlash_rad) b *= 1.5;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> step(-0.25, 0.25);
  const auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model_));
  const auto acm = collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
  collision::World world;
  collision::CollisionChecker checker(model_, geometry, acm, &world);
  Eigen::VectorXd band(7);
  for (int j = 0; j < 7; ++j) band[j] = so.backlash_rad.at(chain_.joint_names()[j]);
  // Random paths may cross the robot's own body: a trial whose unpadded polyline collides is
  // drawn again.
  auto ctx = checker.MakeContext();
  double worst_compensated = 0, worst_plain = 0;
  int trials = 0;
  for (int attempt = 0; attempt < 200 && trials < 4; ++attempt) {
    Eigen::VectorXd q0(7);
    for (int j = 0; j < 7; ++j)
      q0[j] = std::uniform_real_distribution<double>(chain_.lower_limits()[j] + 0.1,
                                                     chain_.upper_limits()[j] - 0.1)(rng);
    std::vector<Eigen::VectorXd> path{q0};
    for (int k = 0; k < 3; ++k) {
      Eigen::VectorXd q = path.back();
      for (int j = 0; j < 7; ++j)
        q[j] = std::clamp(q[j] + step(rng), chain_.lower_limits()[j] + 0.1, chain_.upper_limits()[j] - 0.1);
      path.push_back(q);
    }
    bool free = true;
    for (size_t k = 1; k < path.size() && free; ++k)
      free = checker.CheckMotion(path[k - 1], path[k], 0.005, &ctx).valid;
    if (!free) continue;
    // Both runs first, then the figures: a lagging output may be predicted to touch the body
    // (a stop before it, as designed); such a trial is drawn again.
    double worst_run[2] = {0, 0};
    bool stopped = false;
    for (bool compensate : {true, false}) {
      if (stopped) break;
      so.initial_q = model_.home_configuration();
      for (int j = 0; j < 7; ++j) so.initial_q[chain_.model_q_indices()[j]] = q0[j];
      SimulatedShelly inner(ik::RobotModel::FromUrdfFile(SHELLY_URDF), so);
      RecordingBackend sim(&inner);
      double worst = 0;
      sim.on_advance = [&]() {
        Eigen::VectorXd o(7);
        for (int j = 0; j < 7; ++j) o[j] = inner.output_rad(inner.motor_index(chain_.joint_names()[j]));
        worst = std::max(worst, DistanceToPolyline(o, path));
      };
      const std::vector<Eigen::VectorXd> motors =
          compensate ? BacklashCompensatedPath(path, q0, q0, band) : path;
      planning::TimingOptions to;
      to.max_deviation_rad = 1e-3;
      const auto timed = planning::TimeParameterize(motors, planning::ChainLimits(chain_), to);
      ASSERT_EQ(timed.status, planning::TimingStatus::kOk) << timed.message;
      ExecutionOptions o = Options();
      o.checker = &checker;
      o.backlash_rad.assign(band.data(), band.data() + 7);
      const ExecutionReport r = ExecuteTrajectory(&sim, timed.trajectory, o);
      if (r.status == ExecutionStatus::kPredictedCollision) {
        stopped = true;
        continue;
      }
      ASSERT_EQ(r.status, ExecutionStatus::kOk) << r.message;
      Eigen::VectorXd o_end(7);
      for (int j = 0; j < 7; ++j) o_end[j] = inner.output_rad(inner.motor_index(chain_.joint_names()[j]));
      ASSERT_EQ(r.predicted_output_rad.size(), 7);
      EXPECT_LT((r.predicted_output_rad - o_end).cwiseAbs().maxCoeff(), 1e-9);
      if (compensate) {
        EXPECT_LT((o_end - path.back()).cwiseAbs().maxCoeff(), 1e-9);
      }
      worst_run[compensate ? 0 : 1] = worst;
    }
    if (stopped) continue;
    ++trials;
    worst_compensated = std::max(worst_compensated, worst_run[0]);
    worst_plain = std::max(worst_plain, worst_run[1]);
  }
  ASSERT_EQ(trials, 4);
  std::printf("outputs from the path: compensated %.3g rad, motors' path %.3g rad\n",
              worst_compensated, worst_plain);
  EXPECT_LT(worst_compensated, 2e-3);
  EXPECT_GT(worst_plain, 0.01);
}

// Bad backlash options are invalid input before any command.
TEST_F(ExecuteTest, BadBacklashOptionsAreInvalidInput) {
  SimulatedShelly sim(ik::RobotModel::FromUrdfFile(SHELLY_URDF));
  const planning::Trajectory traj = Plan({chain_.home(), Goal()});
  ExecutionOptions o = Options();
  o.backlash_rad = {0.01, 0.01};
  EXPECT_EQ(ExecuteTrajectory(&sim, traj, o).status, ExecutionStatus::kInvalidInput);
  o.backlash_rad.assign(7, 0.01);
  o.backlash_rad[3] = -1;
  EXPECT_NE(ExecuteTrajectory(&sim, traj, o).message.find("rightElbow"), std::string::npos);
  o.backlash_rad.assign(7, 0.01);
  o.output_rad = chain_.home();
  o.output_rad[2] += 0.02;  // more than half the band from the encoder
  EXPECT_NE(ExecuteTrajectory(&sim, traj, o).message.find("rightShoulder3"), std::string::npos);
  o.backlash_rad.clear();
  o.output_rad = chain_.home();
  EXPECT_EQ(ExecuteTrajectory(&sim, traj, o).status, ExecutionStatus::kInvalidInput);
  EXPECT_EQ(sim.time_s(), 0.0);
}

}  // namespace
}  // namespace shelly::executor
