// What sigma means: the end-frame reading (SigmaReading::kEndFrames) beside the literal one.
// The solver's claim is checked INDEPENDENTLY: the scales it reports are applied through the
// literal reading's own PerturbUrdf (one chain at a time: the grasp frame moves only with the
// arm's transforms, the camera only with the head's), each world is loaded from its URDF text
// and its end frames found by the model's FK at home, over seeds the solver never used.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "shelly/executor/sim_world.h"
#include "shelly/executor/task_file.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

// The end link's error at home in a world built from its URDF text, against the model.
struct FrameError {
  double t_m = 0, r_rad = 0;
};
FrameError HomeError(const ik::RobotModel& model, const std::string& world_urdf,
                     const std::string& link) {
  const ik::RobotModel world = ik::RobotModel::FromUrdfString(world_urdf, "world", UrdfDir());
  std::vector<Eigen::Isometry3d> X_m, X_w;
  model.ForwardKinematicsAllLinks(model.home_configuration(), &X_m);
  world.ForwardKinematicsAllLinks(world.home_configuration(), &X_w);
  const int i = model.link_index(link);
  return {(X_w[i].translation() - X_m[i].translation()).norm(),
          Eigen::AngleAxisd(X_m[i].linear().transpose() * X_w[i].linear()).angle()};
}

PerturbationOptions EndFrames(double sigma_t_m, double sigma_r_rad) {
  PerturbationOptions o;
  o.sigma_t_m = sigma_t_m;
  o.sigma_r_rad = sigma_r_rad;
  o.sigma_at = SigmaReading::kEndFrames;
  return o;
}

TEST(SigmaReadingTest, WordsRoundTripAndOthersAreRefused) {
  for (const SigmaReading r : {SigmaReading::kPerTransform, SigmaReading::kEndFrames}) {
    SigmaReading back = r == SigmaReading::kEndFrames ? SigmaReading::kPerTransform
                                                      : SigmaReading::kEndFrames;
    ASSERT_TRUE(ParseSigmaReading(ToString(r), &back));
    EXPECT_EQ(back, r);
  }
  EXPECT_STREQ(ToString(SigmaReading::kPerTransform), "transforms");
  EXPECT_STREQ(ToString(SigmaReading::kEndFrames), "end-frames");
  SigmaReading r = SigmaReading::kPerTransform;
  EXPECT_FALSE(ParseSigmaReading("end_frames", &r));
  EXPECT_FALSE(ParseSigmaReading("", &r));
  EXPECT_EQ(r, SigmaReading::kPerTransform);
  EXPECT_EQ(PerturbationOptions().sigma_at, SigmaReading::kPerTransform) << "the literal default";
}

// The chains: the arm's 9 transforms go with the grasp frame (7 on its path: the hand mesh
// and grabPositionHandR hang beside it), the head's 9 with the camera (all on its path).
TEST(EndFrameSigmaTest, EachListedTransformBelongsToItsEndFramesChain) {
  const EndFrameSigma ef = SolveEndFrameSigma(ReadFile(SHELLY_URDF), EndFrames(0.05, 0.1));
  ASSERT_EQ(ef.chains.size(), 2u);
  const std::vector<std::string> all = DefaultPerturbedJoints();
  EXPECT_EQ(ef.chains[0].end_link, "grasp_frame");
  EXPECT_EQ(ef.chains[0].joints, std::vector<std::string>(all.begin(), all.begin() + 9));
  EXPECT_EQ(ef.chains[0].moving_joints, 7);
  EXPECT_EQ(ef.chains[1].end_link, "rgbd_optical_frame");
  EXPECT_EQ(ef.chains[1].joints, std::vector<std::string>(all.begin() + 9, all.end()));
  EXPECT_EQ(ef.chains[1].moving_joints, 9);
  EXPECT_EQ(ef.samples, kEndFrameSamples);
  // Deterministic: the same answer, bit for bit.
  const EndFrameSigma again = SolveEndFrameSigma(ReadFile(SHELLY_URDF), EndFrames(0.05, 0.1));
  for (size_t c = 0; c < 2; ++c) {
    EXPECT_EQ(again.chains[c].scale_t, ef.chains[c].scale_t);
    EXPECT_EQ(again.chains[c].scale_r, ef.chains[c].scale_r);
    // Over the solver's own draws the RMS is the stated sigma (its precision: 1e-10 relative
    // for the rotation's root finding; the translation's is exact up to rounding).
    EXPECT_NEAR(ef.chains[c].rms_t_m, 0.05, 1e-9);
    EXPECT_NEAR(ef.chains[c].rms_r_rad, 0.1, 1e-9);
    EXPECT_LT(ef.chains[c].scale_t, 1.0) << "the end frames are off by more than one transform";
    EXPECT_LT(ef.chains[c].scale_r, 1.0);
  }
}

// THE CLAIM: over 1000 seeded draws the solver never saw, each end frame's RMS translation
// and RMS rotation angle at home are the stated sigmas within 5 % (the two Monte Carlo
// estimates' standard errors, 4000 and 1000 draws, add to about 1.5 %: 5 % is over 3 of them).
// The literal reading at the same sigmas is far larger: that is why a second reading exists.
TEST(EndFrameSigmaTest, IndependentDrawsHaveTheStatedRmsAtTheEndFrames) {
  const std::string urdf = ReadFile(SHELLY_URDF);
  const ik::RobotModel model = Model();
  const struct {
    double t_m, r_rad;
  } cases[] = {{0.05, 0.10}, {0.02, 0.01}};
  for (const auto& k : cases) {
    const EndFrameSigma ef = SolveEndFrameSigma(urdf, EndFrames(k.t_m, k.r_rad));
    for (const EndFrameChain& chain : ef.chains) {
      PerturbationOptions per;  // the literal reading, at this chain's per-transform sigmas
      per.sigma_t_m = chain.scale_t * k.t_m;
      per.sigma_r_rad = chain.scale_r * k.r_rad;
      PerturbationOptions literal;
      literal.sigma_t_m = k.t_m;
      literal.sigma_r_rad = k.r_rad;
      double st = 0, sr = 0, lt = 0, lr = 0;
      const int n = 1000;
      for (int s = 0; s < n; ++s) {
        per.seed = literal.seed = 900001 + s;
        const FrameError e = HomeError(model, PerturbUrdf(urdf, per).urdf, chain.end_link);
        st += e.t_m * e.t_m;
        sr += e.r_rad * e.r_rad;
        if (s < 100) {
          const FrameError l = HomeError(model, PerturbUrdf(urdf, literal).urdf, chain.end_link);
          lt += l.t_m * l.t_m;
          lr += l.r_rad * l.r_rad;
        }
      }
      const double rms_t = std::sqrt(st / n), rms_r = std::sqrt(sr / n);
      SCOPED_TRACE(chain.end_link + " at " + std::to_string(k.t_m) + " m / " +
                   std::to_string(k.r_rad) + " rad");
      EXPECT_NEAR(rms_t / k.t_m, 1.0, 0.05) << rms_t;
      EXPECT_NEAR(rms_r / k.r_rad, 1.0, 0.05) << rms_r;
      EXPECT_GT(std::sqrt(lt / 100), 2 * k.t_m) << "the literal reading's end frame";
      EXPECT_GT(std::sqrt(lr / 100), 2 * k.r_rad);
    }
  }
}

// PerturbUrdf in the end-frame reading draws the literal reading's standard normals, scaled
// per chain: the same seed gives the per-transform offsets times the chain's scales.
TEST(EndFrameSigmaTest, EndFrameOffsetsAreTheSameDrawsScaledPerChain) {
  const std::string urdf = ReadFile(SHELLY_URDF);
  PerturbationOptions e = EndFrames(0.03, 0.05);
  PerturbationOptions one;  // per transform, sigma 1: the standard normals times the sigmas
  one.sigma_t_m = 1;
  one.sigma_r_rad = 1;
  for (const std::uint64_t seed : {1ull, 7ull, 123456789ull}) {
    e.seed = one.seed = seed;
    const PerturbationResult a = PerturbUrdf(urdf, e), z = PerturbUrdf(urdf, one);
    ASSERT_EQ(a.end_frames.chains.size(), 2u);
    ASSERT_EQ(a.offsets.size(), z.offsets.size());
    for (size_t j = 0; j < a.offsets.size(); ++j) {
      const EndFrameChain& c = a.end_frames.chains[j < 9 ? 0 : 1];
      EXPECT_DOUBLE_EQ(a.joint_sigma_t_m[j], c.scale_t * 0.03);
      EXPECT_DOUBLE_EQ(a.joint_sigma_r_rad[j], c.scale_r * 0.05);
      for (int k = 0; k < 6; ++k) {
        const double sigma = k < 3 ? a.joint_sigma_t_m[j] : a.joint_sigma_r_rad[j];
        EXPECT_NEAR(a.offsets[j][k], sigma * z.offsets[j][k], 1e-15) << "joint " << j;
      }
    }
  }
  // The literal reading reports its one sigma for every joint.
  const PerturbationResult l = PerturbUrdf(urdf, one);
  EXPECT_TRUE(l.end_frames.chains.empty());
  EXPECT_EQ(l.joint_sigma_t_m, std::vector<double>(18, 1.0));
}

// The 50 mm / 0.26 rad cannot be an end-frame error with one rotation factor per
// chain: 0.26 rad spread over the chain's transforms moves the end frame by more than 50 mm
// through their lever arms. It is refused, naming the least sigma_t; the boundary holds.
TEST(EndFrameSigmaTest, APairTheRotationsAloneExceedIsRefusedAtItsBoundary) {
  const std::string urdf = ReadFile(SHELLY_URDF);
  try {
    SolveEndFrameSigma(urdf, EndFrames(0.05, 0.26));
    FAIL() << "expected BackendError";
  } catch (const BackendError& err) {
    const std::string m = err.what();
    EXPECT_NE(m.find("sigma_t 0.05 m is below the"), std::string::npos) << m;
    EXPECT_NE(m.find("give sigma_t >="), std::string::npos) << m;
    EXPECT_NE(m.find("or sigma_r <="), std::string::npos) << m;
  }
  // The least sigma_t at 0.26 rad: the larger chain floor, from a feasible solve.
  const EndFrameSigma wide = SolveEndFrameSigma(urdf, EndFrames(0.5, 0.26));
  double least = 0;
  for (const auto& c : wide.chains) {
    EXPECT_NEAR(c.rms_r_rad, 0.26, 1e-9);
    EXPECT_GT(c.rotation_only_rms_t_m, 0.05) << c.end_link;
    least = std::max(least, c.rotation_only_rms_t_m);
  }
  EXPECT_NO_THROW(SolveEndFrameSigma(urdf, EndFrames(1.001 * least, 0.26)));
  EXPECT_THROW(SolveEndFrameSigma(urdf, EndFrames(0.999 * least, 0.26)), BackendError);
  // sigma_r 0: no rotation at the end frames, any sigma_t fits.
  const EndFrameSigma flat = SolveEndFrameSigma(urdf, EndFrames(0.05, 0));
  for (const auto& c : flat.chains) {
    EXPECT_EQ(c.scale_r, 0.0);
    EXPECT_EQ(c.rms_r_rad, 0.0);
    EXPECT_NEAR(c.rms_t_m, 0.05, 1e-9);
  }
  EXPECT_THROW(SolveEndFrameSigma(urdf, EndFrames(-0.01, 0.1)), BackendError);
  PerturbationOptions bad = EndFrames(0.05, 0.1);
  bad.end_frames = {"grasp_frame", "no_such_link"};
  EXPECT_THROW(SolveEndFrameSigma(urdf, bad), BackendError);
}

// The task file: `world perturb ... sigma_at end-frames` (additive; the literal by default).
TEST(EndFrameSigmaTest, TheTaskFileNamesTheReading) {
  auto parse = [](const std::string& world) {
    return ParseTaskText("world " + world + "\ntable 0.5 -0.15 0.7 0.6 0.8\nmug cup 0.45 -0.1 0.7 0\n"
                         "look\n", "t.task");
  };
  EXPECT_EQ(parse("perturb sigma_t 0.01 sigma_r 0.02 seed 3").sigma_at,
            SigmaReading::kPerTransform);
  EXPECT_EQ(parse("perturb sigma_t 0.01 sigma_r 0.02 seed 3 sigma_at transforms").sigma_at,
            SigmaReading::kPerTransform);
  const TaskSpec e = parse("perturb sigma_t 0.01 sigma_r 0.02 seed 3 sigma_at end-frames");
  EXPECT_EQ(e.sigma_at, SigmaReading::kEndFrames);
  EXPECT_EQ(e.world_seed, 3u);
  auto message = [&](const std::string& world) {
    try {
      parse(world);
    } catch (const TaskFileError& err) {
      return std::string(err.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("perturb sigma_t 0.01 sigma_r 0.02 seed 3 sigma_at tip")
                .find("t.task:1: sigma_at: 'tip' is neither"),
            std::string::npos);
  EXPECT_NE(message("perturb sigma_t 0.01 sigma_r 0.02 seed 3 sigma_at").find("t.task:1: sigma_at: missing"),
            std::string::npos);
  EXPECT_NE(message("perturb sigma_t 0.01 sigma_r 0.02 seed 3 at end-frames").find("t.task:1: field 9"),
            std::string::npos);
  EXPECT_NE(message("perturb sigma_t 0.01 sigma_r 0.02 seed 3 sigma_at end-frames x")
                .find("t.task:1: field 11"),
            std::string::npos);
}

}  // namespace
}  // namespace shelly::executor
