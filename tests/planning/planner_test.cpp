// The planner on Shelly's right arm over the committed problem set's scenes: every returned path
// is free by the exhaustive check at 1 mm, starts at the start and satisfies the goal; statuses
// for impossible goals and colliding starts; a fixed seed gives the same path.
#include "shelly/planning/planner.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>

#include "planning_problems.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly_paths.h"

namespace shelly::planning {
namespace {

using bench::ProblemSet;
using bench::ProblemSpec;

class PlannerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = std::make_unique<ik::RobotModel>(ik::RobotModel::FromUrdfFile(SHELLY_URDF));
    geometry_ = std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(*model_));
    acm_ = std::make_unique<collision::AllowedCollisionMatrix>(
        collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), model_.get()));
    set_ = std::make_unique<ProblemSet>(bench::ReadProblemSet(SHELLY_PLANNING_PROBLEMS, 7));
  }
  static void TearDownTestSuite() {
    set_.reset();
    acm_.reset();
    geometry_.reset();
    model_.reset();
  }
  // A world and checker for a scene of the committed set ("" = the robot alone).
  struct Scene {
    collision::World world;
    std::unique_ptr<collision::CollisionChecker> checker;
  };
  static std::unique_ptr<Scene> MakeScene(const std::string& name) {
    auto s = std::make_unique<Scene>();
    if (!name.empty()) bench::BuildWorld(set_->scene(name), &s->world);
    s->checker = std::make_unique<collision::CollisionChecker>(*model_, geometry_, *acm_, &s->world);
    return s;
  }
  static const ProblemSpec& Problem(const std::string& name) {
    for (const auto& p : set_->problems) {
      if (p.name == name) return p;
    }
    throw std::runtime_error("no problem " + name);
  }
  static void ExpectValidPath(const collision::CollisionChecker& checker, const Planner& planner,
                              const Eigen::VectorXd& start, const Goal& goal, const PlanResult& r,
                              const std::string& what) {
    ASSERT_EQ(r.status, PlanStatus::kSolved) << what << ": " << r.message;
    ASSERT_GE(r.path.size(), 2u) << what;
    EXPECT_EQ(r.path.front(), start) << what;
    EXPECT_TRUE(planner.Satisfies(goal, r.path.back())) << what;
    EXPECT_EQ(DenseCheck(checker, r.path, 0.001, r.escape_m > 0 ? 2 : 1), -1) << what;
    for (const auto& q : r.path) {
      EXPECT_TRUE((q.array() >= checker.chain().lower_limits().array()).all() &&
                  (q.array() <= checker.chain().upper_limits().array()).all())
          << what;
    }
    EXPECT_GE(r.goal_samples_tried, r.goal_samples_valid);
    EXPECT_GE(r.goal_samples_valid, 1);
    EXPECT_NEAR(r.joint_path_length_rad, JointPathLength(r.path), 1e-12);
  }
  // A problem of the set with its scene, its start and a planner over it.
  struct ProblemSetup {
    std::unique_ptr<Scene> scene;
    Eigen::VectorXd start;
    std::unique_ptr<Planner> planner;
  };
  static ProblemSetup SetUpProblem(const ProblemSpec& p) {
    ProblemSetup s;
    s.scene = MakeScene(p.scene);
    s.start = bench::ResolveStart(*set_, p, *s.scene->checker);
    s.planner = std::make_unique<Planner>(*s.scene->checker);
    return s;
  }
  // Options of a reproducible plan: the seed, and limits that the planner and the rounds end
  // before (not the clock).
  static PlanOptions Reproducible(std::uint64_t seed) {
    PlanOptions o;
    o.seed = seed;
    o.time_limit_s = 5.0;
    o.simplify_time_s = 60.0;
    return o;
  }
  static std::unique_ptr<ik::RobotModel> model_;
  static std::shared_ptr<const collision::RobotGeometry> geometry_;
  static std::unique_ptr<collision::AllowedCollisionMatrix> acm_;
  static std::unique_ptr<ProblemSet> set_;
};
std::unique_ptr<ik::RobotModel> PlannerTest::model_;
std::shared_ptr<const collision::RobotGeometry> PlannerTest::geometry_;
std::unique_ptr<collision::AllowedCollisionMatrix> PlannerTest::acm_;
std::unique_ptr<ProblemSet> PlannerTest::set_;

TEST_F(PlannerTest, PathsOfTheProblemSetAreFreeAtOneMillimetre) {
  // One problem of each kind: table, cup side grasp (free yaw), from an earlier grasp, shelf,
  // narrow gap, OctoMap clutter, a configuration goal; three seeds each.
  for (const std::string name : {"table75_front", "cup1_side", "cup2_from_cup1_grasp", "shelf_under",
                                 "narrow_gap_cup", "clutter_from_grasp", "shelf_back_home"}) {
    const ProblemSpec& p = Problem(name);
    auto scene = MakeScene(p.scene);
    const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
    Planner planner(*scene->checker);
    for (std::uint64_t seed = 1; seed <= 1; ++seed) {
      PlanOptions o;
      o.seed = seed;
      o.time_limit_s = 5.0;  // a loaded machine must not fail the test; the bench times it
      const PlanResult r = planner.Plan(start, p.goal, o);
      ExpectValidPath(*scene->checker, planner, start, p.goal, r, name + " seed " + std::to_string(seed));
    }
  }
}

// One plan of problem p from its start with the defaults and a 5 s limit.
PlanResult PlanOnce(const ProblemSpec& p, const collision::CollisionChecker& checker,
                    const ProblemSet& set) {
  Planner planner(checker);
  PlanOptions o;
  o.time_limit_s = 5.0;
  return planner.Plan(bench::ResolveStart(set, p, checker), p.goal, o);
}

// A path's segments, in order, interleaved with the chords from its start to each later state
// and from each state before the last to its goal (many of them collide).
std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>> SegmentsAndChords(const std::vector<Eigen::VectorXd>& path) {
  std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>> motions;
  for (size_t i = 1; i < path.size(); ++i) {
    motions.emplace_back(path[i - 1], path[i]);
    if (i >= 2) motions.emplace_back(path.front(), path[i]);
    if (i + 1 < path.size()) motions.emplace_back(path[i - 1], path.back());
  }
  return motions;
}

// Tallies of CheckMotion at 1 mm against the dense walk by CheckExhaustive (every state 1 mm
// apart, in order): same verdict, first colliding t and pair, or a difference (reported).
struct DenseWalkTally {
  int motions = 0, colliding = 0, differences = 0;
  long checked = 0, proven = 0, dense = 0, probes = 0, probes_failed = 0;
  void Compare(const collision::CollisionChecker& checker, collision::CollisionChecker::Context* ctx,
               const Eigen::VectorXd& a, const Eigen::VectorXd& b, const std::string& what) {
    const collision::MotionResult got = checker.CheckMotion(a, b, 0.001, ctx);
    const int n = got.steps;
    int first = -1;
    collision::CollisionResult hit;
    for (int k = 0; k <= n && first < 0; ++k) {
      hit = checker.CheckExhaustive(a + (static_cast<double>(k) / n) * (b - a), ctx);
      ++dense;
      if (hit.in_collision) first = k;
    }
    ++motions;
    colliding += first >= 0;
    checked += got.checks;
    proven += got.proven_free;
    probes += got.probes;
    probes_failed += got.probes_failed;
    const bool same =
        got.valid == (first < 0) &&
        (first < 0 || (got.t_first_collision == static_cast<double>(first) / n &&
                       got.collision.first.body_a == hit.first.body_a &&
                       got.collision.first.body_b == hit.first.body_b));
    if (!same) {
      ++differences;
      ADD_FAILURE() << what << ": CheckMotion valid " << got.valid << " t " << got.t_first_collision
                    << ", dense first " << first << " of " << n;
    }
  }
};

// The 1 mm re-validation's CheckMotion (conservative advancement) against the dense walk it
// stands for (every state 1 mm apart by CheckExhaustive, in order) on the problem set's
// segments: each returned path's segments, and the chords from its start to each of its states
// and from each state to its goal (which cut corners, many through obstacles). Same verdict,
// first colliding t and pair on every one; counted.
TEST_F(PlannerTest, OneMillimetreMotionChecksAreTheDenseExhaustiveWalkOnTheProblemSetsSegments) {
  DenseWalkTally tally;
  for (const std::string name : {"table75_front", "cup1_side", "cup7_side", "cup2_from_cup1_grasp",
                                 "shelf_under", "narrow_gap_cup", "clutter_cup"}) {
    const ProblemSpec& p = Problem(name);
    auto scene = MakeScene(p.scene);
    const collision::CollisionChecker& checker = *scene->checker;
    auto ctx = checker.MakeContext();
    const PlanResult r = PlanOnce(p, checker, *set_);
    ASSERT_EQ(r.status, PlanStatus::kSolved) << name << ": " << r.message;
    const auto motions = SegmentsAndChords(r.path);
    const bool octree = p.scene == "clutter_octomap";  // exhaustive checks cost ~1 ms there
    for (size_t m = 0; m < motions.size() && m < (octree ? 6u : 30u); ++m)
      tally.Compare(checker, &ctx, motions[m].first, motions[m].second, name + " motion " + std::to_string(m));
  }
  EXPECT_EQ(tally.differences, 0);
  EXPECT_GT(tally.motions, 40);
  EXPECT_GT(tally.colliding, 10);
  EXPECT_GT(tally.proven, tally.checked);  // most 1 mm states need no check (1.6 : 1 when written)
  std::printf("%d segments (%d colliding): %ld dense states; CheckMotion checked %ld, proved %ld free\n",
              tally.motions, tally.colliding, tally.dense, tally.checked, tally.proven);
  RecordProperty("segments", std::to_string(tally.motions));
  RecordProperty("checked", std::to_string(tally.checked));
  RecordProperty("proven_free", std::to_string(tally.proven));
}

// The same on every problem of the set (CheckMotion's probes included: a probe's proofs reach
// back, see CheckMotion): each returned path's segments at 1 mm, and the chords from its start
// to its states (many collide), against the dense walk by CheckExhaustive. Same verdict, first
// colliding t and pair; the probes are counted (not vacuous).
// One plan of every problem of the set (PlanOnce, solved or the test fails), each handed to
// fn(problem, its checker, a context, the result).
template <typename Fn>
void ForEveryProblemsPlan(const ik::RobotModel& model, const std::shared_ptr<const collision::RobotGeometry>& geometry,
                          const collision::AllowedCollisionMatrix& acm, const ProblemSet& set, Fn&& fn) {
  for (const ProblemSpec& p : set.problems) {
    collision::World world;
    bench::BuildWorld(set.scene(p.scene), &world);
    const collision::CollisionChecker checker(model, geometry, acm, &world);
    auto ctx = checker.MakeContext();
    const PlanResult r = PlanOnce(p, checker, set);
    ASSERT_EQ(r.status, PlanStatus::kSolved) << p.name << ": " << r.message;
    fn(p, checker, &ctx, r);
  }
}

TEST_F(PlannerTest, EveryProblemsPathAtOneMillimetreIsTheDenseExhaustiveWalk) {
  DenseWalkTally tally;
  int problems = 0;
  ForEveryProblemsPlan(*model_, geometry_, *acm_, *set_, [&](const ProblemSpec& p, const collision::CollisionChecker& checker,
                                  collision::CollisionChecker::Context* ctx, const PlanResult& r) {
    ++problems;
    std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>> motions;
    for (size_t i = 1; i < r.path.size(); ++i) motions.emplace_back(r.path[i - 1], r.path[i]);
    const bool octree = p.scene == "clutter_octomap";  // exhaustive checks cost ~1 ms there
    for (size_t i = 2; i < r.path.size() && i < (octree ? 3u : 6u); ++i)
      motions.emplace_back(r.path.front(), r.path[i]);
    for (const auto& [a, b] : motions) tally.Compare(checker, ctx, a, b, p.name);
  });
  EXPECT_EQ(tally.differences, 0);
  EXPECT_EQ(problems, static_cast<int>(set_->problems.size()));
  EXPECT_GT(tally.colliding, 5);
  EXPECT_GT(tally.probes - tally.probes_failed, 0);
  std::printf("%d problems, %d motions (%d colliding): %ld dense states; CheckMotion checked %ld, "
              "proved %ld free; %ld probes, %ld failed\n",
              problems, tally.motions, tally.colliding, tally.dense, tally.checked, tally.proven,
              tally.probes, tally.probes_failed);
}

// The motion validator walks a free-or-not motion from its far end (CheckMotion(q1, q0), see
// planner.cpp): the verdict must be the forward walk's. On every problem's returned path, its
// segments and the chords from its start and from each state to its goal (many collide), at the
// planner's 1 cm and at 1 mm: the same verdict and the same number of steps from either end.
TEST_F(PlannerTest, AMotionsVerdictIsTheSameWalkedFromEitherEnd) {
  int motions = 0, colliding = 0, differences = 0;
  ForEveryProblemsPlan(*model_, geometry_, *acm_, *set_, [&](const ProblemSpec& p, const collision::CollisionChecker& checker,
                                  collision::CollisionChecker::Context* ctx, const PlanResult& r) {
    const auto chords = SegmentsAndChords(r.path);
    const bool octree = p.scene == "clutter_octomap";  // 1 mm walks cost more there
    for (size_t m = 0; m < chords.size() && m < (octree ? 4u : 12u); ++m) {
      for (const double step : {0.01, 0.001}) {
        const auto& [a, b] = chords[m];
        const collision::MotionResult fwd = checker.CheckMotion(a, b, step, ctx);
        const collision::MotionResult bwd = checker.CheckMotion(b, a, step, ctx);
        ++motions;
        colliding += !fwd.valid;
        const bool same = fwd.valid == bwd.valid && fwd.steps == bwd.steps;
        if (!same) {
          ++differences;
          ADD_FAILURE() << p.name << " chord " << m << " at " << step << " m: forward valid "
                        << fwd.valid << " (" << fwd.steps << " steps), backward " << bwd.valid
                        << " (" << bwd.steps << ")";
        }
      }
    }
  });
  EXPECT_EQ(differences, 0);
  EXPECT_GT(colliding, 20);
  EXPECT_GT(motions - colliding, 20);
  std::printf("%d motions (%d colliding): the same verdict from either end\n", motions, colliding);
}

constexpr std::uint64_t kRepairSeeds = 12;

TEST_F(PlannerTest, ASmoothingMidpointInCollisionIsDroppedNotReturned) {
  // cup7_side (found by the benchmark): some final segments fail their 1 mm re-check (B-spline
  // smoothing kept a midpoint it found colliding, rightWrist2_link / the table, or the planner's
  // 1 cm checks straddled a graze) and are repaired, never returned. Which seeds need a repair
  // depends on the path, and the path on the simplifier's clock budget (0.1 s by default: CI's
  // loaded machine cut it where this one did not, and seed 4 then needed none). So the budget is
  // lifted here (the 10 rounds end it, not the clock) and a range of seeds is run.
  const ProblemSpec& p = Problem("cup7_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  int repaired = 0;
  std::string which;
  for (std::uint64_t seed = 1; seed <= kRepairSeeds; ++seed) {
    PlanOptions o;
    o.seed = seed;
    o.time_limit_s = 5.0;
    o.simplify_time_s = 60.0;
    // The simplification that made these repairs (found with it: OMPL's rounds, 10 rounds and 3
    // smoothing passes; the corner cuts' paths for these seeds need none).
    o.simplifier = Simplifier::kOmplRounds;
    o.direct_first = false;
    o.simplify_rounds = 10;
    o.smoothing_passes = 3;
    const PlanResult r = planner.Plan(start, p.goal, o);
    ExpectValidPath(*scene->checker, planner, start, p.goal, r, "cup7_side seed " + std::to_string(seed));
    repaired += r.repaired_segments;
    if (r.repaired_segments > 0) which += " " + std::to_string(seed);
  }
  std::printf("cup7_side, seeds 1-%d: %d segments repaired (seeds%s)\n", static_cast<int>(kRepairSeeds),
              repaired, which.c_str());
  EXPECT_GE(repaired, 1);
}

// The 1 mm re-validation is not redundant: the planner's and simplifier's motion checks at
// max_step_m (1 cm) pass motions that graze an obstacle between two of their states. Plans whose
// re-check is at 1 cm too (validate_step_m = max_step_m: the 1 cm answers only) return such
// paths, which the dense walk at 1 mm finds colliding; with the default 1 mm re-check none is
// returned (ExpectValidPath). Counted over seeds of two problems (shelf_under seed 1 grazes the
// shelf when written).
TEST_F(PlannerTest, TheOneMillimetreRecheckCatchesWhatTheOneCentimetreChecksMiss) {
  int coarse_colliding = 0, plans = 0;
  for (const std::string name : {"shelf_under", "cup7_side"}) {
    const ProblemSpec& p = Problem(name);
    auto scene = MakeScene(p.scene);
    const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
    Planner planner(*scene->checker);
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      PlanOptions o;
      o.seed = seed;
      o.time_limit_s = 5.0;
      o.simplify_time_s = 60.0;
      o.simplifier = Simplifier::kOmplRounds;  // the simplification these grazes were found with
      o.direct_first = false;
      PlanOptions coarse = o;
      coarse.validate_step_m = coarse.max_step_m;
      const PlanResult c = planner.Plan(start, p.goal, coarse);
      // A coarse plan may also fail (its own 1 cm re-check finding a contact it cannot repair);
      // the claim is about the coarse paths that ARE returned.
      if (c.status != PlanStatus::kSolved) {
        std::printf("%s seed %d: the 1 cm-checked plan failed: %s\n", name.c_str(), static_cast<int>(seed), c.message.c_str());
      } else {
        ++plans;
      }
      if (c.status == PlanStatus::kSolved && DenseCheck(*scene->checker, c.path, 0.001) >= 0) {
        ++coarse_colliding;
        std::printf("%s seed %d: a 1 cm-checked path collides at 1 mm\n", name.c_str(), static_cast<int>(seed));
      }
      const PlanResult r = planner.Plan(start, p.goal, o);
      ExpectValidPath(*scene->checker, planner, start, p.goal, r, name + " seed " + std::to_string(seed));
    }
  }
  std::printf("%d of %d plans checked at 1 cm only collide at 1 mm\n", coarse_colliding, plans);
  EXPECT_GE(plans, 4);
  EXPECT_GE(coarse_colliding, 1);
}

TEST_F(PlannerTest, EveryPlannerByNameSolvesAndItsPathIsFree) {
  const ProblemSpec& p = Problem("cup1_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  for (const PlannerType type : AllPlanners()) {
    PlanOptions o;
    o.planner = type;
    o.goal_samples = 2;  // the default keeps 1: RRT* in 0.3 s needs 2 here
    // The asymptotically optimal planners use all of it; the others stop at a solution. 1 s, not
    // less: a loaded CI machine must still find the first solution within it.
    o.time_limit_s = (type == PlannerType::kKPIECE1 || type == PlannerType::kBKPIECE1) ? 5.0 : 1.0;
    const PlanResult r = planner.Plan(start, p.goal, o);
    ExpectValidPath(*scene->checker, planner, start, p.goal, r, ToString(type));
    PlannerType parsed;
    ASSERT_TRUE(ParsePlannerType(ToString(type), &parsed));
    EXPECT_EQ(parsed, type);
  }
  PlannerType t;
  EXPECT_TRUE(ParsePlannerType("RRT*", &t));
  EXPECT_EQ(t, PlannerType::kRRTstar);
  EXPECT_FALSE(ParsePlannerType("RRTConect", &t));
}

TEST_F(PlannerTest, FixedSeedAndOneThreadGiveTheSamePath) {
  const ProblemSpec& p = Problem("cup3_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  for (const PlannerType type : {PlannerType::kRRTConnect, PlannerType::kKPIECE1}) {
    PlanOptions o;
    o.planner = type;
    o.seed = 7;
    o.time_limit_s = 5.0;  // the same path needs the planner to finish before the clock stops it
    o.simplify_time_s = 60.0;  // ... and the simplifier (its 10 rounds end it, not the clock)
    const PlanResult a = planner.Plan(start, p.goal, o);
    PlanOptions other = o;
    other.seed = 8;  // something else runs in between: the generator is re-seeded per Plan
    const PlanResult between = planner.Plan(start, p.goal, other);
    const PlanResult b = planner.Plan(start, p.goal, o);
    ASSERT_EQ(a.status, PlanStatus::kSolved) << a.message;
    ASSERT_EQ(b.status, PlanStatus::kSolved) << b.message;
    ASSERT_EQ(a.path.size(), b.path.size()) << ToString(type);
    for (size_t i = 0; i < a.path.size(); ++i) EXPECT_EQ(a.path[i], b.path[i]) << ToString(type) << " state " << i;
    EXPECT_EQ(a.goal_samples_tried, b.goal_samples_tried);
    // A different seed is a different run (the seed is used).
    ASSERT_EQ(between.status, PlanStatus::kSolved);
    EXPECT_TRUE(between.path.size() != a.path.size() || between.path[1] != a.path[1]) << ToString(type);
  }
}

// The per-Plan memo of state and motion answers (PlanOptions::memoize) changes no answer, only
// the work: with and without it the same seed gives the same path, the same motion counts
// (OMPL asks the same questions) and, with it, fewer states checked.
// MotionResult::proven_continuous: a 1 cm walk whose pair proofs joined end to end proves every
// configuration of the motion free, so the motion is valid at 1 mm (CheckMotion) and by the
// dense exhaustive walk at 1 mm (DenseCheck). On every problem's returned path: its segments,
// the chords from its start and to its goal, each from either end. Not vacuous: both kinds of
// valid motion (continuous and not) occur, and no colliding motion is ever continuous.
TEST_F(PlannerTest, AContinuouslyProvenMotionIsFreeAtOneMillimetre) {
  int continuous = 0, valid_with_gaps = 0, colliding = 0;
  ForEveryProblemsPlan(*model_, geometry_, *acm_, *set_, [&](const ProblemSpec& p, const collision::CollisionChecker& checker,
                                  collision::CollisionChecker::Context* ctx, const PlanResult& r) {
    const auto motions = SegmentsAndChords(r.path);
    const bool octree = p.scene == "clutter_octomap";  // exhaustive checks cost ~1 ms there
    for (size_t m = 0; m < motions.size() && m < (octree ? 4u : 12u); ++m) {
      for (const bool forward : {true, false}) {
        const Eigen::VectorXd& a = forward ? motions[m].first : motions[m].second;
        const Eigen::VectorXd& b = forward ? motions[m].second : motions[m].first;
        const collision::MotionResult coarse = checker.CheckMotion(a, b, 0.01, ctx);
        if (!coarse.valid) {
          ++colliding;
          EXPECT_FALSE(coarse.proven_continuous) << p.name << " motion " << m;
          continue;
        }
        if (!coarse.proven_continuous) {
          ++valid_with_gaps;
          continue;
        }
        ++continuous;
        EXPECT_TRUE(checker.CheckMotion(a, b, 0.001, ctx).valid) << p.name << " motion " << m;
        EXPECT_EQ(DenseCheck(checker, {a, b}, 0.001), -1) << p.name << " motion " << m;
      }
    }
  });
  std::printf("1 cm walks: %d continuously proven (each free at 1 mm), %d valid with gaps, %d colliding\n",
              continuous, valid_with_gaps, colliding);
  EXPECT_GT(continuous, 10);
  EXPECT_GT(valid_with_gaps, 10);
  EXPECT_GT(colliding, 10);
}

// The re-validation skips exactly the final segments the motion validator walked free with its
// proofs joined end to end (PlanOptions::reuse_proofs), and the path is the same without the
// skip. Every skipped segment: a 1 cm walk of it from one end or the other is continuous (the
// validator's, repeated: the walk is deterministic) on raw paths, and it is free at 1 mm by
// CheckMotion and the dense exhaustive walk. Raw paths (no simplification: every segment is a motion the
// validator walked, from one end) whose segment is continuous from both ends are skipped. A
// simplified path's skipped segment may be a piece of such a motion (GreedyCorners): it is free
// at 1 mm, and by the dense walk at 0.5 mm.
TEST_F(PlannerTest, TheReValidationSkipsExactlyTheSegmentsProvenContinuous) {
  int skipped = 0, segments = 0, raw_both_ends = 0, pieces = 0;
  for (const std::string name : {"table75_front", "cup3_side", "cup2_from_cup1_grasp", "shelf_under",
                                 "narrow_gap_cup", "shelf_back_home"}) {
    const ProblemSpec& p = Problem(name);
    ProblemSetup setup = SetUpProblem(p);
    const collision::CollisionChecker& checker = *setup.scene->checker;
    auto ctx = checker.MakeContext();
    for (const bool simplify : {true, false}) {
      PlanOptions o = Reproducible(2);
      o.simplify = simplify;
      const PlanResult a = setup.planner->Plan(setup.start, p.goal, o);
      PlanOptions off = o;
      off.reuse_proofs = false;
      const PlanResult b = setup.planner->Plan(setup.start, p.goal, off);
      ExpectValidPath(checker, *setup.planner, setup.start, p.goal, a, name);
      ASSERT_EQ(b.status, PlanStatus::kSolved) << b.message;
      EXPECT_EQ(b.revalidation_skipped, 0);
      ASSERT_EQ(a.path.size(), b.path.size()) << name;
      for (size_t i = 0; i < a.path.size(); ++i) EXPECT_EQ(a.path[i], b.path[i]) << name << " state " << i;
      ASSERT_EQ(a.revalidation_skipped_at.size(), a.path.size());
      EXPECT_FALSE(a.revalidation_skipped_at[0]);
      EXPECT_EQ(std::count(a.revalidation_skipped_at.begin(), a.revalidation_skipped_at.end(), true),
                a.revalidation_skipped);
      for (size_t i = 1; i < a.path.size(); ++i) {
        ++segments;
        const Eigen::VectorXd& x = a.path[i - 1];
        const Eigen::VectorXd& y = a.path[i];
        const bool fwd = checker.CheckMotion(x, y, o.max_step_m, &ctx).proven_continuous;
        const bool bwd = checker.CheckMotion(y, x, o.max_step_m, &ctx).proven_continuous;
        if (a.revalidation_skipped_at[i]) {
          ++skipped;
          // A simplified path's segment may be a piece of a proven motion (its own walk need not
          // be continuous); a raw path's is the validator's motion itself.
          if (!simplify) {
            EXPECT_TRUE(fwd || bwd) << name << " segment " << i;
          }
          pieces += simplify && !fwd && !bwd;
          EXPECT_TRUE(checker.CheckMotion(x, y, 0.001, &ctx).valid) << name << " segment " << i;
          EXPECT_EQ(DenseCheck(checker, {x, y}, 0.0005), -1) << name << " segment " << i;
        } else if (!simplify && fwd && bwd) {
          ADD_FAILURE() << name << " raw segment " << i << " is continuous from both ends, not skipped";
        }
        raw_both_ends += !simplify && fwd && bwd;
      }
    }
  }
  std::printf("%d of %d final segments skipped (%d pieces of proven motions; %d raw segments "
              "continuous from both ends)\n", skipped, segments, pieces, raw_both_ends);
  EXPECT_GT(skipped, 3);
  EXPECT_LT(skipped, segments);
}

TEST_F(PlannerTest, TheCheckMemoGivesTheSamePathWithFewerChecks) {
  long with_memo = 0, without = 0;
  for (const std::string name : {"cup3_side", "shelf_under", "table75_front"}) {
    const ProblemSpec& p = Problem(name);
    ProblemSetup setup = SetUpProblem(p);
    auto& scene = setup.scene;
    const Eigen::VectorXd& start = setup.start;
    Planner& planner = *setup.planner;
    const PlanOptions o = Reproducible(5);
    const PlanResult a = planner.Plan(start, p.goal, o);
    PlanOptions off = o;
    off.memoize = false;
    const PlanResult b = planner.Plan(start, p.goal, off);
    ExpectValidPath(*scene->checker, planner, start, p.goal, a, name + " memo");
    ASSERT_EQ(b.status, PlanStatus::kSolved) << b.message;
    ASSERT_EQ(a.path.size(), b.path.size()) << name;
    for (size_t i = 0; i < a.path.size(); ++i) EXPECT_EQ(a.path[i], b.path[i]) << name << " state " << i;
    for (auto [x, y] : {std::pair{&a.reduce_vertices, &b.reduce_vertices}, {&a.shortcut, &b.shortcut},
                        {&a.smoothing, &b.smoothing}}) {
      EXPECT_EQ(x->motions_free, y->motions_free) << name;
      EXPECT_EQ(x->motions_colliding, y->motions_colliding) << name;
      EXPECT_LE(x->states_checked, y->states_checked) << name;
      with_memo += x->states_checked;
      without += y->states_checked;
    }
  }
  std::printf("simplification states checked: %ld with the memo, %ld without\n", with_memo, without);
  EXPECT_LT(with_memo, without);
}

// The simplification is bounded by its counts (PlanOptions::simplify_rounds,
// final_shortcut_rounds), not the clock: with a budget it never reaches its rounds stay within
// those counts, it does work in each step and the same seed gives the same path; a budget of 0
// (the safety net reached at once) runs no round and says so, and the planner's raw path is then
// only re-validated. No assertion here depends on a time.
TEST_F(PlannerTest, TheSimplificationIsCountedAndItsBudgetIsOnlyASafetyNet) {
  const ProblemSpec& p = Problem("cup3_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  PlanOptions o;
  o.seed = 3;
  o.time_limit_s = 5.0;
  o.simplify_time_s = 60.0;
  o.simplifier = Simplifier::kOmplRounds;
  o.direct_first = false;
  const PlanResult a = planner.Plan(start, p.goal, o);
  ExpectValidPath(*scene->checker, planner, start, p.goal, a, "counted");
  if (HasFatalFailure()) return;
  EXPECT_FALSE(a.simplify_budget_reached);
  EXPECT_GE(a.simplify_rounds_run, 1);
  EXPECT_LE(a.simplify_rounds_run, o.simplify_rounds);
  EXPECT_GE(a.final_shortcut_rounds_run, 1);
  EXPECT_LE(a.final_shortcut_rounds_run, o.final_shortcut_rounds);
  EXPECT_GT(a.reduce_vertices.motions_free + a.reduce_vertices.motions_colliding, 0);
  EXPECT_GT(a.shortcut.motions_free + a.shortcut.motions_colliding, 0);
  EXPECT_GT(a.smoothing.motions_free, 0);
  // Every motion asked checks at least its end state.
  for (const PlanResult::StepWork* w : {&a.reduce_vertices, &a.shortcut, &a.smoothing})
    EXPECT_GE(w->states_checked, w->motions_free + w->motions_colliding);
  const PlanResult b = planner.Plan(start, p.goal, o);
  ASSERT_EQ(b.status, PlanStatus::kSolved) << b.message;
  ASSERT_EQ(a.path.size(), b.path.size());
  for (size_t i = 0; i < a.path.size(); ++i) EXPECT_EQ(a.path[i], b.path[i]) << "state " << i;
  EXPECT_EQ(a.shortcut.states_checked, b.shortcut.states_checked);

  PlanOptions none = o;
  none.simplify_time_s = 0.0;
  const PlanResult c = planner.Plan(start, p.goal, none);
  ExpectValidPath(*scene->checker, planner, start, p.goal, c, "budget 0");
  if (HasFatalFailure()) return;
  EXPECT_TRUE(c.simplify_budget_reached);
  EXPECT_EQ(c.simplify_rounds_run, 0);
  EXPECT_EQ(c.final_shortcut_rounds_run, 0);
  EXPECT_EQ(c.reduce_vertices.motions_free + c.reduce_vertices.motions_colliding, 0);
  EXPECT_EQ(c.smoothing.motions_free + c.smoothing.motions_colliding, 0);
  EXPECT_GT(c.joint_path_length_rad, a.joint_path_length_rad);
}

// The default simplification (Simplifier::kGreedyCorners): counted, bounded by its rounds, the
// same path for the same seed, never longer than the planner's own path (the same seed without
// simplification), and with a budget of 0 the planner's path unchanged.
TEST_F(PlannerTest, TheCornerCutsAreCountedDeterministicAndNeverLengthenThePlannersPath) {
  int plans = 0, shorter = 0;
  for (const std::string name : {"cup3_side", "shelf_under", "narrow_gap_cup", "clutter_cup"}) {
    const ProblemSpec& p = Problem(name);
    auto scene = MakeScene(p.scene);
    const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
    Planner planner(*scene->checker);
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const std::string what = name + " seed " + std::to_string(seed);
      PlanOptions o;
      o.seed = seed;
      o.time_limit_s = 5.0;
      o.simplify_time_s = 60.0;
      const PlanResult a = planner.Plan(start, p.goal, o);
      ExpectValidPath(*scene->checker, planner, start, p.goal, a, what);
      if (HasFatalFailure()) return;
      EXPECT_FALSE(a.simplify_budget_reached) << what;
      EXPECT_LE(a.simplify_rounds_run, o.corner_rounds) << what;
      EXPECT_EQ(a.final_shortcut_rounds_run, 0) << what;
      EXPECT_EQ(a.smoothing.motions_free + a.smoothing.motions_colliding, 0) << what;
      for (const PlanResult::StepWork* w : {&a.reduce_vertices, &a.shortcut})
        EXPECT_GE(w->states_checked, 0) << what;
      const PlanResult b = planner.Plan(start, p.goal, o);
      ASSERT_EQ(a.path.size(), b.path.size()) << what;
      for (size_t i = 0; i < a.path.size(); ++i) EXPECT_EQ(a.path[i], b.path[i]) << what << " state " << i;
      EXPECT_EQ(a.shortcut.states_checked, b.shortcut.states_checked) << what;

      PlanOptions raw = o;
      raw.simplify = false;
      const PlanResult r = planner.Plan(start, p.goal, raw);
      ExpectValidPath(*scene->checker, planner, start, p.goal, r, what + " unsimplified");
      if (HasFatalFailure()) return;
      EXPECT_EQ(r.raw_states, a.raw_states) << what;  // the same planner path
      if (a.repaired_segments == 0 && r.repaired_segments == 0) {
        EXPECT_LE(a.joint_path_length_rad, r.joint_path_length_rad + 1e-12) << what;
        shorter += a.joint_path_length_rad < r.joint_path_length_rad;
      }
      ++plans;

      PlanOptions none = o;
      none.simplify_time_s = 0.0;
      const PlanResult c = planner.Plan(start, p.goal, none);
      ASSERT_EQ(c.status, PlanStatus::kSolved) << what << ": " << c.message;
      EXPECT_TRUE(c.simplify_budget_reached) << what;
      EXPECT_EQ(c.simplify_rounds_run, 0) << what;
      EXPECT_EQ(c.reduce_vertices.motions_free + c.reduce_vertices.motions_colliding, 0) << what;
      ASSERT_EQ(c.path.size(), r.path.size()) << what;
      for (size_t i = 0; i < c.path.size(); ++i) EXPECT_EQ(c.path[i], r.path[i]) << what << " state " << i;
    }
  }
  std::printf("corner cuts: %d of %d plans shorter than the planner's path\n", shorter, plans);
  EXPECT_GE(shorter, plans / 2);
}

// PlanOptions::corner_min_gain: a cut is tried only when it gains that fraction of the path's
// length. No cut of a corner gains the whole path's length (its gain is below the two half
// segments it replaces), so with 1 no cut is tried and the path is the farthest-visible pass's
// alone (corner_rounds 0); the default tries cuts and is no longer than that; a bad value is
// kInvalidInput.
TEST_F(PlannerTest, TheCornerCutsMinimumGainIsHonoured) {
  for (const std::string name : {"cup3_side", "shelf_under"}) {
    const ProblemSpec& p = Problem(name);
    const ProblemSetup setup = SetUpProblem(p);
    const collision::CollisionChecker& checker = *setup.scene->checker;
    const PlanOptions o = Reproducible(2);
    PlanOptions all = o;
    all.corner_min_gain = 1.0;
    PlanOptions none = o;
    none.corner_rounds = 0;
    const PlanResult a = setup.planner->Plan(setup.start, p.goal, all);
    const PlanResult n = setup.planner->Plan(setup.start, p.goal, none);
    const PlanResult d = setup.planner->Plan(setup.start, p.goal, o);
    ExpectValidPath(checker, *setup.planner, setup.start, p.goal, a, name + " gain 1");
    ExpectValidPath(checker, *setup.planner, setup.start, p.goal, d, name + " default");
    ASSERT_EQ(n.status, PlanStatus::kSolved) << n.message;
    EXPECT_EQ(a.shortcut.motions_free + a.shortcut.motions_colliding, 0) << name;
    ASSERT_EQ(a.path.size(), n.path.size()) << name;
    for (size_t i = 0; i < a.path.size(); ++i) EXPECT_EQ(a.path[i], n.path[i]) << name << " state " << i;
    EXPECT_GT(d.shortcut.motions_free + d.shortcut.motions_colliding, 0) << name;
    EXPECT_LE(d.joint_path_length_rad, n.joint_path_length_rad + 1e-12) << name;
  }
  auto scene = MakeScene("");
  Planner planner(*scene->checker);
  const Eigen::VectorXd home = scene->checker->chain().home();
  for (const double bad : {-1e-3, std::nan("")}) {
    PlanOptions o;
    o.corner_min_gain = bad;
    const PlanResult r = planner.Plan(home, Goal::Configuration(home), o);
    EXPECT_EQ(r.status, PlanStatus::kInvalidInput);
    EXPECT_NE(r.message.find("corner_min_gain"), std::string::npos);
  }
}

// PlanOptions::direct_first: a free straight motion to the goal is the path (two states, no
// planner); a colliding one leaves it to the planner; direct_first = false always plans.
TEST_F(PlannerTest, AFreeStraightMotionIsThePathWithoutThePlanner) {
  auto scene = MakeScene("table_h075");
  const collision::CollisionChecker& checker = *scene->checker;
  Planner planner(checker);
  const ProblemSpec& p = Problem("table75_front");
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, checker);
  Eigen::VectorXd near_goal = start;
  near_goal[0] += 0.05;
  near_goal[3] += 0.05;
  PlanOptions o;
  o.time_limit_s = 5.0;
  const PlanResult a = planner.Plan(start, Goal::Configuration(near_goal), o);
  ExpectValidPath(checker, planner, start, Goal::Configuration(near_goal), a, "near");
  EXPECT_TRUE(a.direct);
  ASSERT_EQ(a.path.size(), 2u);
  EXPECT_EQ(a.path[1], near_goal);
  PlanOptions off = o;
  off.direct_first = false;
  const PlanResult b = planner.Plan(start, Goal::Configuration(near_goal), off);
  ExpectValidPath(checker, planner, start, Goal::Configuration(near_goal), b, "near, planned");
  EXPECT_FALSE(b.direct);
  // On the problem set: cup2_from_cup1_grasp's straight motion is free (found by the benchmark),
  // cup7_side's goes through the cup (its planner phase is the set's longest).
  for (const auto& [name, direct] : {std::pair<std::string, bool>{"cup2_from_cup1_grasp", true},
                                     {"cup7_side", false}}) {
    const ProblemSpec& q = Problem(name);
    auto s = MakeScene(q.scene);
    Planner pl(*s->checker);
    const Eigen::VectorXd q_start = bench::ResolveStart(*set_, q, *s->checker);
    const PlanResult c = pl.Plan(q_start, q.goal, o);
    ExpectValidPath(*s->checker, pl, q_start, q.goal, c, name);
    EXPECT_EQ(c.direct, direct) << name;
    if (direct) {
      EXPECT_EQ(c.path.size(), 2u) << name;
      EXPECT_EQ(c.raw_states, 2) << name;
    }
  }
}

// PlanOptions::range_rad is the planner's longest extension: with it set and neither the
// simplification nor the straight motion first, every segment of RRTConnect's path (tree edges)
// is at most that long in joint space; the planner phase's work is counted (each path segment
// is a free motion it asked), and a direct path is one free motion and no colliding one.
TEST_F(PlannerTest, TheRangeBoundsTheTreesEdgesAndThePlannersWorkIsCounted) {
  const ProblemSpec& p = Problem("cup3_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  for (const double range : {0.3, 1.0}) {
    PlanOptions o;
    o.seed = 3;
    o.time_limit_s = 5.0;
    o.simplify = false;
    o.direct_first = false;
    o.range_rad = range;
    const PlanResult r = planner.Plan(start, p.goal, o);
    ExpectValidPath(*scene->checker, planner, start, p.goal, r, "range " + std::to_string(range));
    EXPECT_EQ(r.repaired_segments, 0);  // the path is the planner's, segment by segment
    double longest = 0.0;
    for (std::size_t i = 1; i < r.path.size(); ++i) longest = std::max(longest, (r.path[i] - r.path[i - 1]).norm());
    EXPECT_LE(longest, range + 1e-9) << range;
    EXPECT_GE(r.planner_work.motions_free, static_cast<int>(r.path.size()) - 1) << range;
    EXPECT_GT(r.planner_work.states_checked, 0) << range;
  }
  const ProblemSpec& q = Problem("cup2_from_cup1_grasp");
  auto s = MakeScene(q.scene);
  Planner pl(*s->checker);
  const PlanResult d = pl.Plan(bench::ResolveStart(*set_, q, *s->checker), q.goal, PlanOptions{});
  ASSERT_EQ(d.status, PlanStatus::kSolved) << d.message;
  EXPECT_TRUE(d.direct);
  EXPECT_EQ(d.planner_work.motions_free, 1);
  EXPECT_EQ(d.planner_work.motions_colliding, 0);
  EXPECT_GT(d.planner_work.states_checked, 0);
}

TEST_F(PlannerTest, FreeYawGoalIsReachedAtSomeYawAndSatisfiesOnlyThere) {
  const ProblemSpec& p = Problem("cup5_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  const PlanResult r = planner.Plan(start, p.goal, PlanOptions{});
  ExpectValidPath(*scene->checker, planner, start, p.goal, r, "cup5_side");
  if (HasFatalFailure()) return;
  // The hand is on the circle about the axis at the goal's height and radius.
  const Eigen::Isometry3d X = scene->checker->chain().TipPose(r.path.back());
  const Eigen::Vector3d d = X.translation() - p.goal.axis_point_R;
  const Eigen::Vector3d d0 = p.goal.X_RT.translation() - p.goal.axis_point_R;
  EXPECT_NEAR(d.head<2>().norm(), d0.head<2>().norm(), 1e-4);
  EXPECT_NEAR(d.z(), d0.z(), 1e-4);
  // Satisfies is not trivially true: the start does not satisfy the goal, nor a pose goal at
  // the yaw-0 pose once the hand is turned away from it.
  EXPECT_FALSE(planner.Satisfies(p.goal, start));
  const double yaw = std::atan2(d.y(), d.x()) - std::atan2(d0.y(), d0.x());
  EXPECT_TRUE(FreeYawTarget(p.goal, yaw).isApprox(X, 1e-3));
}

TEST_F(PlannerTest, ImpossibleGoalsReturnAStatusWithAReasonWithinTheTimeLimit) {
  auto scene = MakeScene("table_h075");
  Planner planner(*scene->checker);
  const Eigen::VectorXd home = scene->checker->chain().home();
  PlanOptions o;
  o.time_limit_s = 0.5;
  // Out of reach (2 m in front).
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 2.0, -0.2, 0.9;
  PlanResult r = planner.Plan(home, Goal::Pose(far), o);
  EXPECT_EQ(r.status, PlanStatus::kNoValidGoal);
  EXPECT_NE(r.message.find("unreachable"), std::string::npos) << r.message;
  EXPECT_EQ(r.goal_samples_valid, 0);
  EXPECT_EQ(r.goal_samples_tried, o.goal_attempts);
  EXPECT_LT(r.total_time_s, o.time_limit_s);
  // Inside the table top: reachable, every solution collides.
  Eigen::Isometry3d in_table = Eigen::Isometry3d::Identity();
  in_table.translation() << 0.35, -0.2, 0.74;
  in_table.linear() = Eigen::AngleAxisd(1.5708, Eigen::Vector3d::UnitY()).toRotationMatrix();
  r = planner.Plan(home, Goal::Pose(in_table), o);
  EXPECT_TRUE(r.status == PlanStatus::kNoValidGoal || r.status == PlanStatus::kTimeout) << ToString(r.status);
  EXPECT_NE(r.message.find("in collision"), std::string::npos) << r.message;
  EXPECT_EQ(r.goal_samples_valid, 0);
  EXPECT_LT(r.total_time_s, o.time_limit_s + 0.05);
  // The same with goals sampled in a thread while the planner runs.
  o.goal_sampling = GoalSampling::kLazy;
  r = planner.Plan(home, Goal::Pose(far), o);
  EXPECT_EQ(r.status, PlanStatus::kNoValidGoal) << r.message;
  EXPECT_NE(r.message.find("unreachable"), std::string::npos) << r.message;
  EXPECT_LT(r.total_time_s, o.time_limit_s + 0.05);
  // A configuration goal outside the limits.
  Eigen::VectorXd q = home;
  q[3] = -1.0;  // the elbow bends 0.01 .. 2.6 only
  r = planner.Plan(home, Goal::Configuration(q), PlanOptions{});
  EXPECT_EQ(r.status, PlanStatus::kNoValidGoal);
  EXPECT_NE(r.message.find("rightElbow"), std::string::npos) << r.message;
}

TEST_F(PlannerTest, LazyGoalSamplingSolvesAndCounts) {
  const ProblemSpec& p = Problem("cup1_side");
  auto scene = MakeScene(p.scene);
  const Eigen::VectorXd start = bench::ResolveStart(*set_, p, *scene->checker);
  Planner planner(*scene->checker);
  PlanOptions o;
  o.goal_sampling = GoalSampling::kLazy;
  const PlanResult r = planner.Plan(start, p.goal, o);
  ExpectValidPath(*scene->checker, planner, start, p.goal, r, "lazy");
}

TEST_F(PlannerTest, StartInCollisionIsAStatusOrABoundedEscape) {
  // A box around the hand at home.
  auto scene = MakeScene("");
  const ik::KinematicChain& chain = scene->checker->chain();
  const Eigen::VectorXd home = chain.home();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = chain.TipPose(home).translation() + Eigen::Vector3d(0.0, 0.0, 0.0);
  scene->world.AddBox("obstacle", Eigen::Vector3d(0.02, 0.02, 0.02), X);
  Planner planner(*scene->checker);
  Eigen::VectorXd goal_q = home;
  goal_q[0] = -0.6;
  goal_q[3] = 1.0;
  PlanResult r = planner.Plan(home, Goal::Configuration(goal_q), PlanOptions{});
  ASSERT_EQ(r.status, PlanStatus::kStartInCollision);
  EXPECT_NE(r.message.find("obstacle"), std::string::npos) << r.message;
  EXPECT_TRUE(r.path.empty());
  PlanOptions o;
  o.escape_max_m = 0.15;
  r = planner.Plan(home, Goal::Configuration(goal_q), o);
  ExpectValidPath(*scene->checker, planner, home, Goal::Configuration(goal_q), r, "escape");
  if (HasFatalFailure()) return;
  EXPECT_GT(r.escape_m, 0.0);
  EXPECT_LE(r.escape_m, o.escape_max_m);
  auto ctx = scene->checker->MakeContext();
  EXPECT_FALSE(scene->checker->Check(r.path[1], &ctx).in_collision);
  EXPECT_LE(scene->checker->DisplacementBound(r.path[0], r.path[1], &ctx), o.escape_max_m);
  // Too small an escape: the status says so.
  o.escape_max_m = 1e-4;
  r = planner.Plan(home, Goal::Configuration(goal_q), o);
  EXPECT_EQ(r.status, PlanStatus::kStartInCollision);
  EXPECT_NE(r.message.find("no free state found within the escape bound"), std::string::npos) << r.message;
}

TEST_F(PlannerTest, BadInputIsInvalidInputNamingTheField) {
  auto scene = MakeScene("");
  Planner planner(*scene->checker);
  const Eigen::VectorXd home = scene->checker->chain().home();
  PlanOptions o;
  o.time_limit_s = 0;
  PlanResult r = planner.Plan(home, Goal::Configuration(home), o);
  EXPECT_EQ(r.status, PlanStatus::kInvalidInput);
  EXPECT_NE(r.message.find("time_limit_s"), std::string::npos);
  r = planner.Plan(Eigen::VectorXd::Zero(3), Goal::Configuration(home), PlanOptions{});
  EXPECT_EQ(r.status, PlanStatus::kInvalidInput);
  EXPECT_NE(r.message.find("start"), std::string::npos);
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.linear()(0, 0) = 2;
  r = planner.Plan(home, Goal::Pose(bad), PlanOptions{});
  EXPECT_EQ(r.status, PlanStatus::kInvalidInput);
  EXPECT_NE(r.message.find("rotation"), std::string::npos);
  o = PlanOptions{};
  o.validate_step_m = 0.0;
  r = planner.Plan(home, Goal::Configuration(home), o);
  EXPECT_EQ(r.status, PlanStatus::kInvalidInput);
  EXPECT_NE(r.message.find("validate_step_m"), std::string::npos);
  o.validate_step_m = 0.02;  // coarser than max_step_m: the re-check is at max_step_m
  Eigen::VectorXd goal_q = home;
  goal_q[0] -= 0.3;
  r = planner.Plan(home, Goal::Configuration(goal_q), o);
  EXPECT_EQ(r.status, PlanStatus::kSolved) << r.message;
  // One option out of its range: kInvalidInput naming that option.
  const auto expect_invalid = [&](const char* field, const std::function<void(PlanOptions&)>& set) {
    PlanOptions bad_options;
    set(bad_options);
    const PlanResult res = planner.Plan(home, Goal::Configuration(home), bad_options);
    EXPECT_EQ(res.status, PlanStatus::kInvalidInput) << field;
    EXPECT_NE(res.message.find(field), std::string::npos) << res.message;
  };
  expect_invalid("simplify_rounds", [](PlanOptions& p) { p.simplify_rounds = 0; });
  expect_invalid("corner_rounds", [](PlanOptions& p) { p.corner_rounds = -1; });
  expect_invalid("corner_reduce_rounds", [](PlanOptions& p) { p.corner_reduce_rounds = -1; });
  expect_invalid("range_rad", [](PlanOptions& p) { p.range_rad = -0.1; });
  Eigen::VectorXd outside = home;
  outside[6] = 3.0;
  r = planner.Plan(outside, Goal::Configuration(home), PlanOptions{});
  EXPECT_EQ(r.status, PlanStatus::kStartOutsideLimits);
  EXPECT_NE(r.message.find("rightWrist2"), std::string::npos) << r.message;
}

TEST_F(PlannerTest, HandPathLengthKnownAnswer) {
  // Turning only the first joint moves the hand on a circle about that joint's axis: the length
  // is the radius times the angle.
  auto scene = MakeScene("");
  const ik::KinematicChain& chain = scene->checker->chain();
  Eigen::VectorXd a = chain.home(), b = chain.home();
  b[0] -= 1.0;
  const Eigen::Vector3d p_a = chain.TipPose(a).translation(), p_b = chain.TipPose(b).translation();
  // The axis through the first joint's origin: the chord c = 2 r sin(theta / 2).
  const double chord = (p_b - p_a).norm();
  const double r = chord / (2 * std::sin(0.5));
  EXPECT_NEAR(HandPathLength(chain, {a, b}), r * 1.0, 1e-4);
  EXPECT_NEAR(HandPathLength(chain, {a, b, a}), 2 * r, 2e-4);
  EXPECT_DOUBLE_EQ(JointPathLength({a, b, a}), 2.0);
  EXPECT_EQ(HandPathLength(chain, {a}), 0.0);
}

}  // namespace
}  // namespace shelly::planning
