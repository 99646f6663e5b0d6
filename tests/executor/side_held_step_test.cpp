// The servo's side-held step (ServoOptions::hold_sides): NonNegativeLeastSquares against an
// independent brute force over every active set, and SideHeldStep's invariants on the model's
// arm chain over seeded random configurations (label executor).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "shelly/executor/visual_servo.h"
#include "shelly/ik/kinematic_chain.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

// The exact minimiser of |A x - b| over x >= 0 by enumeration: for every subset S of the
// columns, the unconstrained least squares on S (zero elsewhere); the best one with every entry
// >= 0 (the optimum is one of them: its positive entries solve the least squares on their set).
Eigen::VectorXd BruteForceNnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  const int n = static_cast<int>(A.cols());
  Eigen::VectorXd best = Eigen::VectorXd::Zero(n);
  double best_r = (A * best - b).norm();
  for (int mask = 1; mask < (1 << n); ++mask) {
    std::vector<int> idx;
    for (int j = 0; j < n; ++j)
      if (mask & (1 << j)) idx.push_back(j);
    Eigen::MatrixXd As(A.rows(), static_cast<Eigen::Index>(idx.size()));
    for (size_t k = 0; k < idx.size(); ++k) As.col(static_cast<Eigen::Index>(k)) = A.col(idx[k]);
    const Eigen::VectorXd z = As.colPivHouseholderQr().solve(b);
    if ((z.array() < 0).any()) continue;
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
    for (size_t k = 0; k < idx.size(); ++k) x[idx[k]] = z[static_cast<Eigen::Index>(k)];
    const double r = (A * x - b).norm();
    if (r < best_r) best_r = r, best = x;
  }
  return best;
}

TEST(NonNegativeLeastSquares, MatchesTheBruteForceOverEveryActiveSet) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  int with_active = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 2 + trial % 6, m = n + 1 + trial % 3;  // full column rank (almost surely)
    Eigen::MatrixXd A(m, n);
    Eigen::VectorXd b(m);
    for (int i = 0; i < m; ++i) {
      b[i] = g(rng);
      for (int j = 0; j < n; ++j) A(i, j) = g(rng);
    }
    const Eigen::VectorXd x = NonNegativeLeastSquares(A, b);
    const Eigen::VectorXd ref = BruteForceNnls(A, b);
    ASSERT_TRUE((x.array() >= 0).all()) << "trial " << trial;
    EXPECT_NEAR((A * x - b).norm(), (A * ref - b).norm(), 1e-9) << "trial " << trial;
    EXPECT_LT((x - ref).norm(), 1e-7) << "trial " << trial;
    with_active += (ref.array() == 0).any() ? 1 : 0;
  }
  EXPECT_GT(with_active, 100);  // the constraint mattered in many trials
}

TEST(NonNegativeLeastSquares, AFeasibleUnconstrainedSolutionIsReturned) {
  const Eigen::MatrixXd A = (Eigen::MatrixXd(3, 2) << 1, 0, 0, 2, 1, 1).finished();
  const Eigen::VectorXd x_true = Eigen::Vector2d(0.5, 1.5);
  const Eigen::VectorXd x = NonNegativeLeastSquares(A, A * x_true);
  EXPECT_LT((x - x_true).norm(), 1e-12);
}

// On the model's arm: every joint moves only toward its side (or, with side 0, either way),
// stays within its limits, and the weighted error never grows; with every side free and the aim
// a small move away, the step removes nearly all of the error (the regularisation, 0.01 m per
// rad of joint move, keeps a little of it).
TEST(SideHeldStep, MovesEachJointOnlyTowardItsSideAndNeverWorsens) {
  const ik::RobotModel model = fixtures::Model();
  const ik::KinematicChain chain(model, "base_link", "grasp_frame");
  const int n = chain.num_joints();
  const Eigen::VectorXd lo = chain.lower_limits(), hi = chain.upper_limits();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double w = 0.1;
  auto werr = [&](const Eigen::VectorXd& q, const Eigen::Isometry3d& aim) {
    const Eigen::Isometry3d X = chain.TipPose(q);
    const Eigen::AngleAxisd aa(aim.linear() * X.linear().transpose());
    return std::hypot((aim.translation() - X.translation()).norm(), w * aa.angle());
  };
  int reached = 0;
  for (int trial = 0; trial < 60; ++trial) {
    Eigen::VectorXd q(n), d(n), side(n);
    for (int j = 0; j < n; ++j) {
      q[j] = lo[j] + (0.1 + 0.8 * u(rng)) * (hi[j] - lo[j]);
      d[j] = 0.02 * (2 * u(rng) - 1);
      side[j] = u(rng) < 0.5 ? -1.0 : 1.0;
    }
    const Eigen::Isometry3d aim = chain.TipPose(q + d);
    const Eigen::VectorXd r = SideHeldStep(chain, q, side, lo, hi, aim, w);
    for (int j = 0; j < n; ++j) {
      EXPECT_GE(side[j] * (r[j] - q[j]), -1e-12) << "trial " << trial << " joint " << j;
      EXPECT_GE(r[j], lo[j] - 1e-12);
      EXPECT_LE(r[j], hi[j] + 1e-12);
    }
    EXPECT_LE(werr(r, aim), werr(q, aim) + 1e-12) << "trial " << trial;
    // Every side free: the aim (0.02 rad per joint away) is nearly reached.
    const Eigen::VectorXd f =
        SideHeldStep(chain, q, Eigen::VectorXd::Zero(n), lo, hi, aim, w, 30);
    if (werr(f, aim) < 0.05 * werr(q, aim)) ++reached;
  }
  EXPECT_GE(reached, 57);  // all but near-singular draws
}

}  // namespace
}  // namespace shelly::executor
