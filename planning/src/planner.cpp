#include "shelly/planning/planner.h"

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/goals/GoalLazySamples.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/kpiece/BKPIECE1.h>
#include <ompl/geometric/planners/kpiece/KPIECE1.h>
#include <ompl/geometric/planners/prm/LazyPRMstar.h>
#include <ompl/geometric/planners/prm/PRMstar.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <unordered_map>

#include "planner_internal.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace shelly::planning {

const char* ToString(PlannerType type) {
  switch (type) {
    case PlannerType::kRRTConnect:
      return "RRTConnect";
    case PlannerType::kRRTstar:
      return "RRTstar";
    case PlannerType::kBITstar:
      return "BITstar";
    case PlannerType::kPRMstar:
      return "PRMstar";
    case PlannerType::kLazyPRMstar:
      return "LazyPRMstar";
    case PlannerType::kKPIECE1:
      return "KPIECE1";
    case PlannerType::kBKPIECE1:
      return "BKPIECE1";
  }
  return "unknown";
}

std::vector<PlannerType> AllPlanners() {
  return {PlannerType::kRRTConnect, PlannerType::kRRTstar,    PlannerType::kBITstar,
          PlannerType::kPRMstar,    PlannerType::kLazyPRMstar, PlannerType::kKPIECE1,
          PlannerType::kBKPIECE1};
}

bool ParsePlannerType(const std::string& name, PlannerType* type) {
  for (const PlannerType t : AllPlanners()) {
    std::string star = ToString(t);
    const auto pos = star.find("star");
    if (pos != std::string::npos) star = star.substr(0, pos) + "*";
    if (name == ToString(t) || name == star) {
      *type = t;
      return true;
    }
  }
  return false;
}

const char* ToString(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSolved:
      return "solved";
    case PlanStatus::kInvalidInput:
      return "invalid_input";
    case PlanStatus::kStartOutsideLimits:
      return "start_outside_limits";
    case PlanStatus::kStartInCollision:
      return "start_in_collision";
    case PlanStatus::kNoValidGoal:
      return "no_valid_goal";
    case PlanStatus::kTimeout:
      return "timeout";
    case PlanStatus::kInternalError:
      return "internal_error";
  }
  return "unknown";
}

Goal Goal::Configuration(const Eigen::VectorXd& q) {
  Goal g;
  g.type = GoalType::kConfiguration;
  g.q = q;
  return g;
}

Goal Goal::Pose(const Eigen::Isometry3d& X_RT) {
  Goal g;
  g.type = GoalType::kPose;
  g.X_RT = X_RT;
  return g;
}

Goal Goal::PoseFreeYaw(const Eigen::Isometry3d& X_RT_at_yaw0, const Eigen::Vector3d& axis_point_R) {
  Goal g;
  g.type = GoalType::kPoseFreeYaw;
  g.X_RT = X_RT_at_yaw0;
  g.axis_point_R = axis_point_R;
  return g;
}

Eigen::Isometry3d FreeYawTarget(const Goal& goal, double yaw) {
  Eigen::Isometry3d X_turn = Eigen::Isometry3d::Identity();
  X_turn.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_turn.translation() = goal.axis_point_R - X_turn.linear() * goal.axis_point_R;
  return X_turn * goal.X_RT;
}

double JointPathLength(const std::vector<Eigen::VectorXd>& path) {
  double length = 0.0;
  for (size_t i = 1; i < path.size(); ++i) length += (path[i] - path[i - 1]).norm();
  return length;
}

double HandPathLength(const ik::KinematicChain& chain, const std::vector<Eigen::VectorXd>& path,
                      double step_rad) {
  if (path.size() < 2) return 0.0;
  ik::ChainWorkspace ws = chain.MakeWorkspace();
  chain.ForwardKinematics(path[0], &ws);
  Eigen::Vector3d p_prev = ws.X_RT.translation();
  double length = 0.0;
  Eigen::VectorXd q(path[0].size());
  for (size_t i = 1; i < path.size(); ++i) {
    const Eigen::VectorXd dq = path[i] - path[i - 1];
    const int n = std::max(1, static_cast<int>(std::ceil(dq.cwiseAbs().maxCoeff() / step_rad)));
    for (int k = 1; k <= n; ++k) {
      q = path[i - 1] + (static_cast<double>(k) / n) * dq;
      chain.ForwardKinematics(q, &ws);
      length += (ws.X_RT.translation() - p_prev).norm();
      p_prev = ws.X_RT.translation();
    }
  }
  return length;
}

int DenseCheck(const collision::CollisionChecker& checker, const std::vector<Eigen::VectorXd>& path,
               double step_m, int first_segment) {
  auto ctx = checker.MakeContext();
  for (int i = std::max(1, first_segment); i < static_cast<int>(path.size()); ++i) {
    const Eigen::VectorXd& a = path[i - 1];
    const Eigen::VectorXd& b = path[i];
    const double bound = checker.DisplacementBound(a, b, &ctx);
    const int steps = std::max(1, static_cast<int>(std::ceil(bound / step_m)));
    for (int k = 0; k <= steps; ++k) {
      const Eigen::VectorXd q = a + (static_cast<double>(k) / steps) * (b - a);
      if (checker.CheckExhaustive(q, &ctx).in_collision) return i;
    }
  }
  return -1;
}

namespace internal {

void SilenceOmpl() {
  static std::once_flag once;
  std::call_once(once, [] { ompl::msg::noOutputHandler(); });
}

void SeedOmpl(std::uint64_t seed) {
  auto s = static_cast<std::uint_fast32_t>(seed & 0xffffffffULL);
  if (s == 0) s = 1;
  ompl::RNG::setSeed(s);
}

ob::StateSpacePtr MakeJointSpace(const ik::KinematicChain& chain) {
  const int n = chain.num_joints();
  auto space = std::make_shared<ob::RealVectorStateSpace>(n);
  ob::RealVectorBounds bounds(n);
  for (int i = 0; i < n; ++i) {
    bounds.setLow(i, chain.lower_limits()[i]);
    bounds.setHigh(i, chain.upper_limits()[i]);
    space->setDimensionName(i, chain.joint_names()[i]);
  }
  space->setBounds(bounds);
  return space;
}

Eigen::Map<const Eigen::VectorXd> AsVector(const ob::State* s, int n) {
  return Eigen::Map<const Eigen::VectorXd>(s->as<ob::RealVectorStateSpace::StateType>()->values, n);
}
Eigen::Map<Eigen::VectorXd> AsVector(ob::State* s, int n) {
  return Eigen::Map<Eigen::VectorXd>(s->as<ob::RealVectorStateSpace::StateType>()->values, n);
}

bool WithinLimits(const ik::KinematicChain& chain, const Eigen::Ref<const Eigen::VectorXd>& q) {
  return (q.array() >= chain.lower_limits().array()).all() &&
         (q.array() <= chain.upper_limits().array()).all();
}

ob::PlannerPtr MakePlanner(PlannerType type, const ob::SpaceInformationPtr& si) {
  switch (type) {
    case PlannerType::kRRTConnect:
      return std::make_shared<og::RRTConnect>(si);
    case PlannerType::kRRTstar:
      return std::make_shared<og::RRTstar>(si);
    case PlannerType::kBITstar:
      return std::make_shared<og::BITstar>(si);
    case PlannerType::kPRMstar:
      return std::make_shared<og::PRMstar>(si);
    case PlannerType::kLazyPRMstar:
      return std::make_shared<og::LazyPRMstar>(si);
    case PlannerType::kKPIECE1:
      return std::make_shared<og::KPIECE1>(si);
    case PlannerType::kBKPIECE1:
      return std::make_shared<og::BKPIECE1>(si);
  }
  return nullptr;
}

}  // namespace internal

namespace {

using internal::AsVector;
using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// CPU time of the calling thread, s (what the machine's load does not inflate).
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Answers already given within one Plan, keyed by the exact bits of the state (or the two
// states of a motion): Check and the motion validator are pure functions of their input, so a
// repeated question gets the same answer without the work. OMPL asks many again: RRTConnect's
// goal tree checks a new state, then the motion to a tree state (whose Check the validator
// would repeat); reduceVertices and shortcutPath end motions at path vertices checked before and
// ask the same vertex pairs in later rounds. One per Plan (the checker and world are fixed
// during it); PlanOptions::memoize = false bypasses it (the same answers: tested).
class CheckMemo {
 public:
  CheckMemo(int n, bool enabled) : n_(n), enabled_(enabled) {}
  /// The remembered answer for `q` (a motion: q0 then q1), or nullptr.
  const bool* Find(const double* q0, const double* q1 = nullptr) {
    if (!enabled_) return nullptr;
    Key(q0, q1);
    if (q1 == nullptr) {
      const auto it = states_.find(key_);
      if (it == states_.end()) return nullptr;
      ++hits_;
      return &it->second;
    }
    const auto it = motions_.find(key_);
    if (it == motions_.end()) return nullptr;
    ++hits_;
    return &it->second.free;
  }
  void Put(bool value, const double* q0, const double* q1 = nullptr, bool continuous = false) {
    if (!enabled_) return;
    Key(q0, q1);
    if (q1 == nullptr) {
      states_.emplace(key_, value);
    } else {
      motions_.emplace(key_, Motion{value, value && continuous});
    }
  }
  /// Was the motion q0 -> q1 (this order, as it was asked) walked free with every pair's proofs
  /// joined end to end (MotionResult::proven_continuous)? Not a lookup that counts as a hit.
  bool ProvenContinuous(const double* q0, const double* q1) {
    if (!enabled_) return false;
    Key(q0, q1);
    const auto it = motions_.find(key_);
    return it != motions_.end() && it->second.continuous;
  }
  long hits() const { return hits_; }

 private:
  struct Motion {
    bool free;
    bool continuous;  // free at every configuration of the motion, not only its states
  };
  void Key(const double* q0, const double* q1) {
    const std::size_t bytes = sizeof(double) * static_cast<std::size_t>(n_);
    key_.assign(reinterpret_cast<const char*>(q0), bytes);
    if (q1) key_.append(reinterpret_cast<const char*>(q1), bytes);
  }
  int n_;
  bool enabled_;
  std::string key_;  // reused: no allocation per lookup once grown
  std::unordered_map<std::string, bool> states_;
  std::unordered_map<std::string, Motion> motions_;
  long hits_ = 0;
};

// Collision check of one state (the chain's joints), within the space's bounds.
class ValidityChecker : public ob::StateValidityChecker {
 public:
  ValidityChecker(const ob::SpaceInformationPtr& si, const collision::CollisionChecker& checker,
                  collision::CollisionChecker::Context* ctx, std::shared_ptr<CheckMemo> memo)
      : ob::StateValidityChecker(si), checker_(checker), ctx_(*ctx),
        n_(checker.chain().num_joints()), memo_(std::move(memo)) {}
  bool isValid(const ob::State* s) const override {
    const auto q = AsVector(s, n_);
    if (!internal::WithinLimits(checker_.chain(), q)) return false;
    if (const bool* known = memo_->Find(q.data())) return *known;
    ++states_checked_;
    const bool free = !checker_.Check(q, &ctx_).in_collision;
    memo_->Put(free, q.data());
    return free;
  }
  /// States checked by Check so far (memo hits not counted).
  long states_checked() const { return states_checked_; }

 private:
  const collision::CollisionChecker& checker_;
  collision::CollisionChecker::Context& ctx_;  // the Planner's (one per Planner, reused by every Plan)
  int n_;
  std::shared_ptr<CheckMemo> memo_;
  mutable long states_checked_ = 0;
};

// Straight joint-space motions: CheckMotion's answer at max_step_m (every state t = k / n,
// n = ceil(DisplacementBound / max_step_m), free: no body point moves more than max_step_m
// between two of them; states within a clearance bound of a checked one are proven free rather
// than checked). s2 is checked first: most motions that collide end in a colliding state.
// The free-or-not question (checkMotion(s1, s2), Free) walks the motion from s2 back to s1:
// CheckMotion(s2, s1), the states s2 + (k / n) (s1 - s2), which are s1 -> s2's states in the
// other order up to rounding (n is the same: DisplacementBound is symmetric) — the same 1 cm
// guarantee, and the same verdict as the forward walk on the problem set's motions (tested:
// planner_test, AMotionsVerdictIsTheSameWalkedFromEitherEnd). The colliding motions the planner
// and the simplifier ask mostly collide near s2 (the tree state near the goal, the far vertex),
// and a walk stops at its first colliding state: walked from s2, the colliding walks of `bench
// planning --runs 2 --no-peer` checked 7 064 states instead of 14 774 (25 December), the free
// ones 52 005 instead of 51 019, the same paths. The last-valid variant (the state before the
// first collision) walks from s1, as it must.
class BoundedMotionValidator : public ob::MotionValidator {
 public:
  BoundedMotionValidator(const ob::SpaceInformationPtr& si,
                         const collision::CollisionChecker& checker,
                         collision::CollisionChecker::Context* ctx, double max_step_m,
                         std::shared_ptr<CheckMemo> memo)
      : ob::MotionValidator(si), checker_(checker), ctx_(*ctx),
        n_(checker.chain().num_joints()), max_step_m_(max_step_m), q_probe_(n_),
        memo_(std::move(memo)) {}

  bool checkMotion(const ob::State* s1, const ob::State* s2) const override {
    return Free(AsVector(s1, n_), AsVector(s2, n_));
  }
  /// checkMotion for two configurations (the same memo, counts and answer).
  bool Free(const Eigen::Map<const Eigen::VectorXd>& q0, const Eigen::Map<const Eigen::VectorXd>& q1) const {
    if (const bool* known = memo_->Find(q0.data(), q1.data())) {
      ++(*known ? valid_ : invalid_);
      return *known;
    }
    bool continuous = false;
    const bool free = FreeMotion(q0, q1, &continuous);
    memo_->Put(free, q0.data(), q1.data(), continuous);
    ++(free ? valid_ : invalid_);
    return free;
  }
  /// States checked so far (Check of the end state, CheckMotion's MotionResult::checks).
  long states_checked() const { return states_checked_; }

  bool checkMotion(const ob::State* s1, const ob::State* s2,
                   std::pair<ob::State*, double>& last_valid) const override {
    const collision::MotionResult r =
        checker_.CheckMotion(AsVector(s1, n_), AsVector(s2, n_), max_step_m_, &ctx_);
    states_checked_ += r.checks;
    if (r.valid && si_->satisfiesBounds(s2)) {
      ++valid_;
      return true;
    }
    // The last free state is the one before the first collision, k / n before (k - 1) / n (the
    // motion is convex in the box, so bounds fail only at s2).
    double t_last = 0.0;
    if (!r.valid && r.t_first_collision > 0) {
      t_last = r.t_first_collision - 1.0 / r.steps;
    } else if (r.valid) {
      t_last = 1.0 - 1e-9;
    }
    if (last_valid.first != nullptr) si_->getStateSpace()->interpolate(s1, s2, t_last, last_valid.first);
    last_valid.second = t_last;
    ++invalid_;
    return false;
  }

 private:
  // A state of the motion checked by Check (through the memo), counted.
  bool StateFree(const Eigen::Ref<const Eigen::VectorXd>& q) const {
    if (const bool* known = memo_->Find(q.data())) return *known;
    ++states_checked_;
    const bool free = !checker_.Check(q, &ctx_).in_collision;
    memo_->Put(free, q.data());
    return free;
  }
  // `*continuous`: CheckMotion's proven_continuous (false when a probe or the end state
  // answered).
  bool FreeMotion(const Eigen::Map<const Eigen::VectorXd>& q0,
                  const Eigen::Map<const Eigen::VectorXd>& q1, bool* continuous) const {
    if (!internal::WithinLimits(checker_.chain(), q1) || !StateFree(q1)) return false;
    // Only free or not is asked here: a few of the states CheckMotion would visit, in the middle
    // first (where a shortcut through an obstacle meets it), answer most colliding motions with
    // a few Checks instead of the walk. They are the very states t = k / n of CheckMotion(q0,
    // q1) (the same n, the same arithmetic), and of the walk from q1 below up to rounding.
    const double ratio = std::ceil(checker_.DisplacementBound(q0, q1, &ctx_) / max_step_m_);
    if (ratio < std::numeric_limits<int>::max()) {
      const int steps = std::max(1, static_cast<int>(ratio));
      for (const int k : {steps / 2, steps / 4, steps - steps / 4}) {
        if (k <= 0 || k >= steps) continue;
        const double t = static_cast<double>(k) / steps;
        q_probe_ = q0 + t * (q1 - q0);
        if (!StateFree(q_probe_)) return false;
      }
    }
    const collision::MotionResult r = checker_.CheckMotion(q1, q0, max_step_m_, &ctx_);  // from q1
    states_checked_ += r.checks;
    *continuous = r.proven_continuous;
    return r.valid;
  }

  const collision::CollisionChecker& checker_;
  collision::CollisionChecker::Context& ctx_;  // the Planner's (one per Planner, reused by every Plan)
  int n_;
  double max_step_m_;
  mutable long states_checked_ = 0;
  mutable Eigen::VectorXd q_probe_;
  std::shared_ptr<CheckMemo> memo_;
};

// Simplifier::kGreedyCorners over `path` (start first, the goal state last; every segment free
// by `free`, the motion validator's answer). No randomness: the same path in, the same out.
//  1. Farthest visible: from the start, the next vertex kept is the farthest later one the
//     current one reaches by a free motion (tried from the goal down; the next vertex is always
//     reached: it is the planner's own segment).
//  2. Corner cuts: at each interior vertex b between a and c, the chord from b + s (a - b) to
//     b + s (c - b), s = 1/2, then 1/4, then 1/8, replaces the corner if it is free and shortens
//     the path by at least `min_gain_fraction` of its length (PlanOptions::corner_min_gain).
//     The pieces a -> b + s (a - b) and b + s (c - b)
//     -> c that stay are parts of free segments (their checked states are the segments', no
//     farther apart). A round visits every corner of the path as it was when the round began;
//     rounds end when one shortens the path by less than 0.1 % or after `rounds`.
//  3. After each of the first `reduce_rounds` rounds, step 1 again over the cut path (a cut's
//     ends are new vertices, and a later one is often reached directly: the path tightens).
// The work is counted in result->reduce_vertices (steps 1, 3) and result->shortcut (step 2); the
// deadline (PlanOptions::simplify_time_s, a safety net) is checked before each step and round.
// `*proven` (per segment p[k - 1] -> p[k], entry 0 unused, kept in step with the path): is the
// segment part of a motion the validator walked free with its proofs joined end to end
// (`continuous(a, b)` after free(a, b); MotionResult::proven_continuous)? A free motion asked
// here is such a motion when continuous says so; a piece of a segment (step 2's a -> b + s (a -
// b) and b + s (c - b) -> c, and an uncut corner's sides, which lie on the round's old segments)
// inherits its segment's flag: every configuration of the segment is free, so of the piece (its
// computed ends are on the segment up to rounding, ~1e-16 rad, far inside the proofs' 0.1 mm
// margin). It starts with the planner's own segments' flags (`*proven` as given).
template <typename FreeFn, typename ContinuousFn, typename CountFn>
void GreedyCorners(std::vector<Eigen::VectorXd>* path, std::vector<bool>* proven, int rounds, int reduce_rounds,
                   double min_gain_fraction, Clock::time_point t_end, FreeFn&& free,
                   ContinuousFn&& continuous, CountFn&& count, PlanResult* result) {
  std::vector<Eigen::VectorXd>& p = *path;
  std::vector<bool>& cont = *proven;
  if (Clock::now() >= t_end) {
    result->simplify_budget_reached = true;
    return;
  }
  auto reduce = [&] {
    return count(&result->reduce_vertices, [&] {
      std::vector<Eigen::VectorXd> kept{p.front()};
      std::vector<bool> kept_cont{false};
      std::size_t i = 0;
      while (i + 1 < p.size()) {
        std::size_t next = i + 1;
        bool next_cont = cont[i + 1];  // the path's own segment
        for (std::size_t j = p.size() - 1; j > i + 1; --j) {
          if (free(p[i], p[j])) {
            next = j;
            next_cont = continuous(p[i], p[j]);
            break;
          }
        }
        kept.push_back(p[next]);
        kept_cont.push_back(next_cont);
        i = next;
      }
      const bool changed = kept.size() != p.size();
      p = std::move(kept);
      cont = std::move(kept_cont);
      return changed;
    });
  };
  reduce();
  double length = JointPathLength(p);
  for (int round = 0; round < rounds && p.size() > 2; ++round) {
    if (Clock::now() >= t_end) {
      result->simplify_budget_reached = true;
      return;
    }
    ++result->simplify_rounds_run;
    const double min_gain = min_gain_fraction * length;
    count(&result->shortcut, [&] {
      std::vector<Eigen::VectorXd> out{p.front()};
      std::vector<bool> out_cont{false};
      for (std::size_t k = 1; k + 1 < p.size(); ++k) {
        const Eigen::VectorXd& a = out.back();  // the corner's start: a cut's end if cut before
        const Eigen::VectorXd& b = p[k];
        const Eigen::VectorXd& c = p[k + 1];
        bool cut = false;
        for (const double s : {0.5, 0.25, 0.125}) {
          Eigen::VectorXd qa = b + s * (a - b), qc = b + s * (c - b);
          const double gain = (qa - b).norm() + (qc - b).norm() - (qc - qa).norm();
          if (gain < min_gain) break;
          if (!free(qa, qc)) continue;
          const bool chord_cont = continuous(qa, qc);
          out.push_back(std::move(qa));
          out_cont.push_back(cont[k]);  // a -> qa: on p[k - 1] -> p[k]
          out.push_back(std::move(qc));
          out_cont.push_back(chord_cont);
          cut = true;
          break;
        }
        if (!cut) {
          out.push_back(b);
          out_cont.push_back(cont[k]);  // a -> b: on p[k - 1] -> p[k]
        }
      }
      out.push_back(p.back());
      out_cont.push_back(cont[p.size() - 1]);  // on the last segment
      p = std::move(out);
      cont = std::move(out_cont);
      return true;
    });
    if (round < reduce_rounds) reduce();
    const double l = JointPathLength(p);
    const bool gained = l < length * (1.0 - 1e-3);
    length = l;
    if (!gained) break;
  }
}

std::string Validate(const ik::KinematicChain& chain, const Eigen::VectorXd& q_start,
                     const Goal& goal, const PlanOptions& o) {
  const int n = chain.num_joints();
  if (!(o.time_limit_s > 0) || !std::isfinite(o.time_limit_s)) {
    return "time_limit_s must be finite and > 0";
  }
  if (!(o.max_step_m > 0) || !std::isfinite(o.max_step_m)) return "max_step_m must be finite and > 0";
  if (!(o.validate_step_m > 0) || !std::isfinite(o.validate_step_m)) {
    return "validate_step_m must be finite and > 0";
  }
  if (!(o.simplify_time_s >= 0) || !std::isfinite(o.simplify_time_s)) {
    return "simplify_time_s must be finite and >= 0";
  }
  if (o.goal_samples < 1) return "goal_samples must be >= 1";
  if (o.goal_attempts < 1) return "goal_attempts must be >= 1";
  if (o.ik_iterations < 1) return "ik_iterations must be >= 1";
  if (o.smoothing_passes < 0) return "smoothing_passes must be >= 0";
  if (o.simplify_rounds < 1) return "simplify_rounds must be >= 1";
  if (o.corner_rounds < 0) return "corner_rounds must be >= 0";
  if (o.corner_reduce_rounds < 0) return "corner_reduce_rounds must be >= 0";
  if (!(o.corner_min_gain >= 0) || !std::isfinite(o.corner_min_gain)) {
    return "corner_min_gain must be finite and >= 0";
  }
  if (o.final_shortcut_rounds < 0) return "final_shortcut_rounds must be >= 0";
  if (!(o.range_rad >= 0) || !std::isfinite(o.range_rad)) return "range_rad must be finite and >= 0";
  if (!(o.escape_max_m >= 0) || !std::isfinite(o.escape_max_m)) {
    return "escape_max_m must be finite and >= 0";
  }
  if (q_start.size() != n || !q_start.allFinite()) {
    return "start: " + std::to_string(n) + " finite joint values expected";
  }
  if (!(goal.tolerance_m > 0) || !(goal.tolerance_rad > 0) || !std::isfinite(goal.tolerance_m) ||
      !std::isfinite(goal.tolerance_rad)) {
    return "goal: tolerances must be finite and > 0";
  }
  if (goal.type == GoalType::kConfiguration) {
    if (goal.q.size() != n || !goal.q.allFinite()) {
      return "goal: " + std::to_string(n) + " finite joint values expected";
    }
  } else {
    if (!goal.X_RT.matrix().allFinite() || !goal.axis_point_R.allFinite()) {
      return "goal: pose must be finite";
    }
    if (goal.type == GoalType::kPoseFreeYaw &&
        !(goal.yaw_min_rad >= -kPi && goal.yaw_min_rad <= goal.yaw_max_rad && goal.yaw_max_rad <= kPi)) {
      return "goal: yaw range must satisfy -pi <= yaw_min_rad <= yaw_max_rad <= pi";
    }
    const Eigen::Matrix3d R = goal.X_RT.linear();
    if (!(R.transpose() * R).isIdentity(1e-6) || !(R.determinant() > 0)) {
      return "goal: pose rotation is not a rotation matrix";
    }
  }
  return "";
}

std::string LimitViolation(const ik::KinematicChain& chain, const Eigen::VectorXd& q) {
  for (int i = 0; i < chain.num_joints(); ++i) {
    if (!(q[i] >= chain.lower_limits()[i] && q[i] <= chain.upper_limits()[i])) {
      std::ostringstream s;
      s << "joint '" << chain.joint_names()[i] << "' = " << q[i] << " rad is outside ["
        << chain.lower_limits()[i] << ", " << chain.upper_limits()[i] << "]";
      return s.str();
    }
  }
  return "";
}

}  // namespace

// IK goal sampling: seeded random seeds (the start first), rejection of unconverged, limit-
// violating and colliding solutions, and the counts. One per sampling thread.
class GoalSampler {
 public:
  /// `ctx`: a context for this sampler's checks only (the Planner's, when it samples in the
  /// planning thread); nullptr: its own (kLazy's sampling thread).
  GoalSampler(const collision::CollisionChecker& checker, const Goal& goal,
              const Eigen::VectorXd& q_start, const PlanOptions& options,
              collision::CollisionChecker::Context* ctx)
      : checker_(checker), own_ctx_(ctx ? nullptr : std::make_unique<collision::CollisionChecker::Context>(checker.MakeContext())),
        ctx_(ctx ? *ctx : *own_ctx_), goal_(goal), q_start_(q_start),
        rng_(options.seed ^ 0x5eed5eed5eedULL), solver_(checker.chain()) {
    ik::IkOptions ik;
    ik.max_time_s = 0.0;  // deterministic: the iteration budget only
    ik.max_iterations = options.ik_iterations;
    ik.random_seed = options.seed;
    solver_.set_options(ik);
    seed_.resize(q_start.size());
    if (goal.type == GoalType::kPoseFreeYaw) {
      const Eigen::Vector3d p0 = goal.X_RT.translation() - goal.axis_point_R;
      const Eigen::Vector3d s = checker.chain().first_joint_origin_R() - goal.axis_point_R;
      double yaw = 0.0;
      if (p0.head<2>().norm() > 1e-9 && s.head<2>().norm() > 1e-9) {
        yaw = std::remainder(std::atan2(s.y(), s.x()) - std::atan2(p0.y(), p0.x()), 2 * kPi);
      }
      const double range = goal.yaw_max_rad - goal.yaw_min_rad;
      yaw = std::min(std::max(yaw, goal.yaw_min_rad), goal.yaw_max_rad);
      u0_ = range > 0 ? (yaw - goal.yaw_min_rad) / range : 0.0;
      u0_ = std::fmod(u0_ + 0.125 * rng_.Uniform01() + 1.0, 1.0);
    }
  }

  /// One IK solve; true and `*q` if it gave a valid goal state. Solve k (from 0) is seeded
  /// with the start when k is even, with a seeded uniform configuration when k is odd; a free
  /// yaw goal's solve k asks for the yaw YawOfSolve(k).
  bool SampleOnce(Eigen::VectorXd* q) {
    const ik::KinematicChain& chain = checker_.chain();
    if (tried_ % 2 == 0) {
      seed_ = q_start_;
    } else {
      rng_.FillWithin(chain.lower_limits(), chain.upper_limits(), &seed_);
    }
    Eigen::Isometry3d X_RT = goal_.X_RT;
    if (goal_.type == GoalType::kPoseFreeYaw) X_RT = FreeYawTarget(goal_, YawOfSolve(tried_));
    ++tried_;
    ik::IkOptions o = solver_.options();
    o.random_seed = rng_.Next();
    solver_.set_options(o);
    const ik::IkResult r = solver_.Solve(ik::IkTarget::Pose6D(X_RT), seed_);
    last_ik_status_ = r.status;
    if (!r.converged()) {
      ++unconverged_;
      return false;
    }
    if (!internal::WithinLimits(chain, r.q)) {
      ++outside_limits_;
      return false;
    }
    if (checker_.Check(r.q, &ctx_).in_collision) {
      ++colliding_;
      return false;
    }
    ++valid_;
    *q = r.q;
    return true;
  }

  /// The yaw of solve k: a golden-ratio sequence over [yaw_min, yaw_max] (every stretch of the
  /// range gets solves, evenly, the more the more solves) starting near the yaw that turns the
  /// target's position closest to the chain's first joint (the shoulder: the pose most likely
  /// reachable), moved by a seeded offset of up to 1/8 of the range (runs differ by seed).
  double YawOfSolve(int k) const {
    const double range = goal_.yaw_max_rad - goal_.yaw_min_rad;
    const double u = std::fmod(u0_ + 0.6180339887498949 * k, 1.0);
    return goal_.yaw_min_rad + range * u;
  }

  int tried() const { return tried_; }
  int valid() const { return valid_; }
  std::string Summary() const {
    std::ostringstream s;
    s << tried_ << " IK goal samples tried: " << unconverged_ << " not converged (last: "
      << ik::ToString(last_ik_status_) << "), " << outside_limits_ << " outside limits, "
      << colliding_ << " in collision, " << valid_ << " valid";
    return s.str();
  }

 private:
  const collision::CollisionChecker& checker_;
  std::unique_ptr<collision::CollisionChecker::Context> own_ctx_;
  collision::CollisionChecker::Context& ctx_;
  Goal goal_;
  Eigen::VectorXd q_start_;
  ik::SplitMix64 rng_;
  ik::LmIkSolver solver_;
  Eigen::VectorXd seed_;
  double u0_ = 0.0;  // the yaw sequence's start, a fraction of the range
  int tried_ = 0, valid_ = 0, unconverged_ = 0, outside_limits_ = 0, colliding_ = 0;
  ik::IkStatus last_ik_status_ = ik::IkStatus::kConverged;
};

struct Planner::Impl {
  explicit Impl(const collision::CollisionChecker& c)
      : checker(c), ctx(c.MakeContext()), ctx_state(c.MakeContext()), ctx_motion(c.MakeContext()),
        ctx_goal(c.MakeContext()), space(internal::MakeJointSpace(c.chain())) {}
  const collision::CollisionChecker& checker;
  // Plan's own checks; the state validity checker's; the motion validator's; the presampled
  // goal sampler's. Made once per Planner (MakeContext copies every FCL object: 4 % of a Plan's
  // CPU when each Plan made its own, perf 25 December) and reused by every Plan.
  collision::CollisionChecker::Context ctx, ctx_state, ctx_motion, ctx_goal;
  ob::StateSpacePtr space;
};

Planner::Planner(const collision::CollisionChecker& checker)
    : impl_(std::make_unique<Impl>(checker)) {
  internal::SilenceOmpl();
}
Planner::~Planner() = default;
Planner::Planner(Planner&&) noexcept = default;

bool Planner::Satisfies(const Goal& goal, const Eigen::VectorXd& q) const {
  const ik::KinematicChain& chain = impl_->checker.chain();
  if (q.size() != chain.num_joints()) return false;
  if (goal.type == GoalType::kConfiguration) {
    return goal.q.size() == q.size() && (q - goal.q).cwiseAbs().maxCoeff() <= 1e-9;
  }
  const Eigen::Isometry3d X = chain.TipPose(q);
  Eigen::Isometry3d X_target = goal.X_RT;
  if (goal.type == GoalType::kPoseFreeYaw) {
    // The yaw that brings the target's position (or, on the axis, its rotation) onto the
    // tip's: the only candidate that can satisfy the goal exactly.
    const Eigen::Vector3d p0 = goal.X_RT.translation() - goal.axis_point_R;
    const Eigen::Vector3d p = X.translation() - goal.axis_point_R;
    double yaw;
    if (p0.head<2>().norm() > 1e-6) {
      yaw = std::atan2(p.y(), p.x()) - std::atan2(p0.y(), p0.x());
    } else {
      const Eigen::Matrix3d Rd = X.linear() * goal.X_RT.linear().transpose();
      yaw = std::atan2(Rd(1, 0) - Rd(0, 1), Rd(0, 0) + Rd(1, 1));
    }
    yaw = std::remainder(yaw, 2 * kPi);
    if (yaw < goal.yaw_min_rad - 1e-9 || yaw > goal.yaw_max_rad + 1e-9) return false;
    X_target = FreeYawTarget(goal, yaw);
  }
  const ik::Vector6d e = ik::PoseError(X_target, X);
  return e.head<3>().norm() <= goal.tolerance_m && e.tail<3>().norm() <= goal.tolerance_rad;
}

PlanResult Planner::Plan(const Eigen::VectorXd& q_start, const Goal& goal,
                         const PlanOptions& options) {
  const auto t0 = Clock::now();
  const double cpu0 = ThreadCpuSeconds();
  PlanResult result;
  const collision::CollisionChecker& checker = impl_->checker;
  const ik::KinematicChain& chain = checker.chain();
  const int n = chain.num_joints();
  result.message = Validate(chain, q_start, goal, options);
  if (!result.message.empty()) {
    result.status = PlanStatus::kInvalidInput;
    return result;
  }
  auto finish = [&](PlanStatus status, const std::string& message) {
    result.status = status;
    result.message = message;
    result.total_time_s = Seconds(t0, Clock::now());
    if (result.planning_time_s == 0.0) result.planning_time_s = result.total_time_s;
    return result;
  };
  std::string why = LimitViolation(chain, q_start);
  if (!why.empty()) return finish(PlanStatus::kStartOutsideLimits, "start: " + why);
  if (goal.type == GoalType::kConfiguration) {
    why = LimitViolation(chain, goal.q);
    if (!why.empty()) return finish(PlanStatus::kNoValidGoal, "goal: " + why);
  }

  // The start, or a bounded escape from a colliding start.
  Eigen::VectorXd q_plan_start = q_start;
  const collision::CollisionResult start_check = checker.Check(q_start, &impl_->ctx);
  if (start_check.in_collision) {
    const std::string pair = checker.body_name(start_check.first.body_a, impl_->ctx) + " / " +
                             checker.body_name(start_check.first.body_b, impl_->ctx);
    if (options.escape_max_m <= 0) {
      return finish(PlanStatus::kStartInCollision, "start in collision: " + pair);
    }
    ik::SplitMix64 rng(options.seed ^ 0xe5ca9eULL);
    Eigen::VectorXd dq(n), q(n);
    bool found = false;
    for (int attempt = 0; attempt < 200 && !found; ++attempt) {
      for (int i = 0; i < n; ++i) dq[i] = rng.Uniform(-1.0, 1.0);
      const double bound = checker.DisplacementBound(q_start, q_start + dq, &impl_->ctx);
      const double want = options.escape_max_m * rng.Uniform(0.05, 1.0);
      q = q_start + dq * (want / bound);
      if (!internal::WithinLimits(chain, q)) continue;
      if (checker.Check(q, &impl_->ctx).in_collision) continue;
      result.escape_m = checker.DisplacementBound(q_start, q, &impl_->ctx);
      if (result.escape_m > options.escape_max_m) continue;  // rounding: never beyond the bound
      found = true;
    }
    if (!found) {
      std::ostringstream s;
      s << "start in collision: " << pair << "; no free state found within the escape bound "
        << options.escape_max_m << " m (200 tries)";
      return finish(PlanStatus::kStartInCollision, s.str());
    }
    q_plan_start = q;
  }

  internal::SeedOmpl(options.seed);
  auto si = std::make_shared<ob::SpaceInformation>(impl_->space);
  auto memo = std::make_shared<CheckMemo>(n, options.memoize);
  auto state_checker = std::make_shared<ValidityChecker>(si, checker, &impl_->ctx_state, memo);
  si->setStateValidityChecker(state_checker);
  auto validator = std::make_shared<BoundedMotionValidator>(si, checker, &impl_->ctx_motion, options.max_step_m, memo);
  si->setMotionValidator(validator);
  si->setup();
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  {
    ob::ScopedState<> s(impl_->space);
    AsVector(s.get(), n) = q_plan_start;
    pdef->addStartState(s);
  }

  // Goals.
  std::shared_ptr<GoalSampler> sampler;
  std::shared_ptr<ob::GoalLazySamples> lazy;
  std::mutex sampler_mutex;
  std::vector<Eigen::VectorXd> goal_states;  // the goal states known before the planner starts
  if (goal.type == GoalType::kConfiguration) {
    goal_states.push_back(goal.q);
    auto states = std::make_shared<ob::GoalStates>(si);
    ob::ScopedState<> s(impl_->space);
    AsVector(s.get(), n) = goal.q;
    result.goal_samples_tried = 1;
    if (checker.Check(goal.q, &impl_->ctx).in_collision) {
      return finish(PlanStatus::kNoValidGoal, "goal configuration in collision");
    }
    result.goal_samples_valid = 1;
    states->addState(s);
    pdef->setGoal(states);
  } else if (options.goal_sampling == GoalSampling::kPresampled) {
    sampler = std::make_shared<GoalSampler>(checker, goal, q_start, options, &impl_->ctx_goal);
    auto states = std::make_shared<ob::GoalStates>(si);
    std::vector<Eigen::VectorXd> kept;
    Eigen::VectorXd q(n);
    while (sampler->tried() < options.goal_attempts &&
           static_cast<int>(kept.size()) < options.goal_samples &&
           Seconds(t0, Clock::now()) < options.time_limit_s) {
      if (!sampler->SampleOnce(&q)) continue;
      bool distinct = true;
      for (const auto& k : kept) distinct = distinct && (k - q).norm() > 1e-3;
      if (!distinct) continue;
      kept.push_back(q);
      ob::ScopedState<> s(impl_->space);
      AsVector(s.get(), n) = q;
      states->addState(s);
    }
    result.goal_samples_tried = sampler->tried();
    result.goal_samples_valid = static_cast<int>(kept.size());
    goal_states = kept;
    result.goal_time_s = Seconds(t0, Clock::now());
    if (kept.empty()) {
      const bool out_of_time = sampler->tried() < options.goal_attempts;
      return finish(out_of_time ? PlanStatus::kTimeout : PlanStatus::kNoValidGoal,
                    "no valid goal state: " + sampler->Summary());
    }
    pdef->setGoal(states);
  } else {
    sampler = std::make_shared<GoalSampler>(checker, goal, q_start, options, nullptr);
    const int attempts = options.goal_attempts;
    lazy = std::make_shared<ob::GoalLazySamples>(
        si,
        [sampler, attempts, n, &sampler_mutex](const ob::GoalLazySamples*, ob::State* st) {
          Eigen::VectorXd q(n);
          std::lock_guard<std::mutex> lock(sampler_mutex);
          while (sampler->tried() < attempts) {
            if (sampler->SampleOnce(&q)) {
              AsVector(st, n) = q;
              return true;
            }
          }
          return false;  // attempts spent: the sampling thread ends
        },
        false);
    pdef->setGoal(lazy);
  }

  const double cpu_goal = ThreadCpuSeconds();
  result.cpu.goal_s = cpu_goal - cpu0;
  ob::PlannerPtr planner = internal::MakePlanner(options.planner, si);
  planner->setProblemDefinition(pdef);
  if (options.range_rad > 0 && planner->params().hasParam("range")) {
    planner->params().setParam("range", std::to_string(options.range_rad));
  }
  planner->setup();
  const unsigned planner_valid0 = validator->getValidMotionCount();
  const unsigned planner_invalid0 = validator->getInvalidMotionCount();
  const long planner_states0 = validator->states_checked() + state_checker->states_checked();
  if (lazy) lazy->startSampling();
  // The straight motion to a known goal state first (PlanOptions::direct_first): the shortest
  // path there is, when free, and one motion check.
  og::PathGeometric direct(si);
  if (options.direct_first) {
    const Eigen::Map<const Eigen::VectorXd> a(q_plan_start.data(), n);
    for (const Eigen::VectorXd& g : goal_states) {
      if (!validator->Free(a, Eigen::Map<const Eigen::VectorXd>(g.data(), n))) continue;
      ob::ScopedState<> sa(impl_->space), sg(impl_->space);
      AsVector(sa.get(), n) = q_plan_start;
      AsVector(sg.get(), n) = g;
      direct.append(sa.get());
      direct.append(sg.get());
      break;
    }
  }
  const double remaining = options.time_limit_s - Seconds(t0, Clock::now());
  ob::PlannerStatus solved = ob::PlannerStatus::TIMEOUT;
  if (direct.getStateCount() > 0) {
    solved = ob::PlannerStatus::EXACT_SOLUTION;
    result.direct = true;
  } else if (remaining > 0) {
    solved = planner->solve(ob::timedPlannerTerminationCondition(remaining));
  }
  if (lazy) {
    lazy->stopSampling();
    std::lock_guard<std::mutex> lock(sampler_mutex);
    result.goal_samples_tried = sampler->tried();
    result.goal_samples_valid = sampler->valid();
  }
  result.planner_work.motions_free = static_cast<int>(validator->getValidMotionCount() - planner_valid0);
  result.planner_work.motions_colliding = static_cast<int>(validator->getInvalidMotionCount() - planner_invalid0);
  result.planner_work.states_checked =
      validator->states_checked() + state_checker->states_checked() - planner_states0;
  const auto t_planned = Clock::now();
  const double cpu_planned = ThreadCpuSeconds();
  result.cpu.planner_s = cpu_planned - cpu_goal;
  result.planning_time_s = Seconds(t0, t_planned);
  if (solved != ob::PlannerStatus::EXACT_SOLUTION) {
    std::string m = std::string("no path within the time limit (OMPL: ") + solved.asString() + ")";
    if (sampler) m += "; " + sampler->Summary();
    PlanStatus st = PlanStatus::kTimeout;
    if (sampler && sampler->valid() == 0 && sampler->tried() >= options.goal_attempts) {
      st = PlanStatus::kNoValidGoal;
    }
    return finish(st, m);
  }
  auto* path = direct.getStateCount() > 0 ? &direct : pdef->getSolutionPath()->as<og::PathGeometric>();
  result.raw_states = static_cast<int>(path->getStateCount());
  auto count = [&](PlanResult::StepWork* work, auto&& step) {
    const unsigned valid0 = validator->getValidMotionCount();
    const unsigned invalid0 = validator->getInvalidMotionCount();
    const long states0 = validator->states_checked();
    const bool changed = step();
    work->motions_free += static_cast<int>(validator->getValidMotionCount() - valid0);
    work->motions_colliding += static_cast<int>(validator->getInvalidMotionCount() - invalid0);
    work->states_checked += validator->states_checked() - states0;
    return changed;
  };
  std::vector<Eigen::VectorXd> states;
  // Per segment states[i - 1] -> states[i] (kGreedyCorners): part of a motion proven free at every
  // configuration (see GreedyCorners); empty: look the segment up in the memo.
  std::vector<bool> proven;
  auto continuous = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    return memo->ProvenContinuous(a.data(), b.data()) || memo->ProvenContinuous(b.data(), a.data());
  };
  if (options.simplify && options.simplifier == Simplifier::kGreedyCorners) {
    for (std::size_t i = 0; i < path->getStateCount(); ++i) states.emplace_back(AsVector(path->getState(i), n));
    proven.assign(states.size(), false);
    for (std::size_t i = 1; i < states.size(); ++i) proven[i] = continuous(states[i - 1], states[i]);
    GreedyCorners(
        &states, &proven, options.corner_rounds, options.corner_reduce_rounds, options.corner_min_gain,
        t_planned + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.simplify_time_s)),
        [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
          return validator->Free(Eigen::Map<const Eigen::VectorXd>(a.data(), n),
                                 Eigen::Map<const Eigen::VectorXd>(b.data(), n));
        },
        continuous, count, &result);
  } else if (options.simplify) {
    // Rounds of vertex reduction and shortcuts (OMPL's PathSimplifier through this module's
    // validator) until a round no longer shortens the path by 0.1 % (simplify_rounds at most),
    // then B-spline smoothing, then shortcut rounds over the smoothed path's many vertices until
    // one changes nothing (final_shortcut_rounds at most). Counted, not timed: simplify_time_s
    // is only a safety net (checked between steps).
    og::PathSimplifier simplifier(si);
    const auto t_end = t_planned + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(options.simplify_time_s));
    double length = path->length();
    for (int round = 0; round < options.simplify_rounds && Clock::now() < t_end; ++round) {
      bool changed = count(&result.reduce_vertices, [&] { return simplifier.reduceVertices(*path); });
      changed = count(&result.shortcut, [&] { return simplifier.shortcutPath(*path); }) || changed;
      ++result.simplify_rounds_run;
      const double l = path->length();
      const bool gained = l < length * (1.0 - 1e-3);
      length = l;
      if (!changed || !gained) break;
    }
    if (options.smoothing_passes > 0 && Clock::now() < t_end) {
      count(&result.smoothing, [&] {
        simplifier.smoothBSpline(*path, options.smoothing_passes, length / 100.0);
        return true;
      });
    }
    for (int round = 0; round < options.final_shortcut_rounds && Clock::now() < t_end; ++round) {
      ++result.final_shortcut_rounds_run;
      if (!count(&result.shortcut, [&] { return simplifier.shortcutPath(*path); })) break;
    }
    result.simplify_budget_reached = Clock::now() >= t_end;
  }
  if (lazy) lazy.reset();
  if (states.empty()) {
    for (std::size_t i = 0; i < path->getStateCount(); ++i) states.emplace_back(AsVector(path->getState(i), n));
  }
  pdef.reset();
  planner.reset();
  // Every final segment at validate_step_m (the states DenseCheck visits). One that collides
  // between two of the planner's checks is planned again between its end states at
  // validate_step_m and the new path replaces it.
  const double validate_step_m = std::min(options.validate_step_m, options.max_step_m);
  const auto t_validate = Clock::now();
  const double cpu_validate = ThreadCpuSeconds();
  result.cpu.simplify_s = cpu_validate - cpu_planned;
  std::vector<bool> skipped(states.size(), false);  // per segment states[i - 1] -> states[i]
  for (std::size_t i = 1; i < states.size(); ++i) {
    if (options.reuse_proofs && (i < proven.size() ? proven[i] : continuous(states[i - 1], states[i]))) {
      // Walked free by the motion validator with its proofs joined end to end: every
      // configuration of the segment is free for Check, so at validate_step_m too.
      ++result.revalidation_skipped;
      skipped[i] = true;
      continue;
    }
    const auto m = checker.CheckMotion(states[i - 1], states[i], validate_step_m, &impl_->ctx);
    if (m.valid) continue;
    ++result.repaired_segments;
    if (i + 1 < states.size() && checker.Check(states[i], &impl_->ctx).in_collision) {
      // The state itself collides: a midpoint B-spline smoothing added and kept although it
      // found it colliding. Dropped; the segment across it is checked next.
      states.erase(states.begin() + static_cast<std::ptrdiff_t>(i));
      skipped.erase(skipped.begin() + static_cast<std::ptrdiff_t>(i));
      if (i < proven.size()) {
        proven.erase(proven.begin() + static_cast<std::ptrdiff_t>(i));
        if (i < proven.size()) proven[i] = false;  // the segment across the dropped state: new
      }
      --i;
      continue;
    }
    const double left = options.time_limit_s - Seconds(t0, Clock::now());
    std::ostringstream why_repair;
    why_repair << "segment " << i << " collides at t = " << m.t_first_collision << " between checks "
               << options.max_step_m << " m apart (" << checker.body_name(m.collision.first.body_a, impl_->ctx)
               << " / " << checker.body_name(m.collision.first.body_b, impl_->ctx) << ")";
    if (options.max_step_m <= validate_step_m) {
      return finish(PlanStatus::kInternalError, "post-processed " + why_repair.str() + " failed its re-check");
    }
    // A contact between two checks is usually grazing: first a via state, the colliding state
    // moved by a seeded random joint step of displacement bound 5 mm .. 5 cm, free, with both
    // new segments free at validate_step_m.
    {
      const Eigen::VectorXd& a = states[i - 1];
      const Eigen::VectorXd& b = states[i];
      const Eigen::VectorXd q_hit = a + m.t_first_collision * (b - a);
      ik::SplitMix64 rng(options.seed ^ (0x7e9a1aULL + i));
      Eigen::VectorXd dq(n), c(n);
      bool fixed = false;
      for (int attempt = 0; attempt < 60 && !fixed; ++attempt) {
        for (int j = 0; j < n; ++j) dq[j] = rng.Uniform(-1.0, 1.0);
        const double want = 0.005 * std::pow(10.0, (attempt % 20) / 19.0);  // 5 mm .. 5 cm
        c = q_hit + dq * (want / checker.DisplacementBound(q_hit, q_hit + dq, &impl_->ctx));
        if (!internal::WithinLimits(chain, c) || checker.Check(c, &impl_->ctx).in_collision) continue;
        fixed = checker.CheckMotion(a, c, validate_step_m, &impl_->ctx).valid &&
                checker.CheckMotion(c, b, validate_step_m, &impl_->ctx).valid;
      }
      if (fixed) {
        states.insert(states.begin() + static_cast<std::ptrdiff_t>(i), c);
        skipped.insert(skipped.begin() + static_cast<std::ptrdiff_t>(i), false);
        if (i < proven.size()) proven.insert(proven.begin() + static_cast<std::ptrdiff_t>(i), false);
        ++i;  // a -> c and c -> b passed
        continue;
      }
    }
    PlanOptions fine = options;
    fine.max_step_m = validate_step_m;
    fine.time_limit_s = std::max(left, 1e-3);
    fine.escape_max_m = 0.0;
    const PlanResult sub = Plan(states[i - 1], Goal::Configuration(states[i]), fine);
    if (sub.status != PlanStatus::kSolved) {
      return finish(sub.status == PlanStatus::kTimeout ? PlanStatus::kTimeout : PlanStatus::kInternalError,
                    why_repair.str() + "; its re-plan at " + std::to_string(validate_step_m) +
                        " m: " + ToString(sub.status) + " " + sub.message);
    }
    states.erase(states.begin() + static_cast<std::ptrdiff_t>(i));
    states.insert(states.begin() + static_cast<std::ptrdiff_t>(i), sub.path.begin() + 1, sub.path.end());
    skipped.insert(skipped.begin() + static_cast<std::ptrdiff_t>(i), sub.path.size() - 2, false);
    if (i < proven.size()) proven.insert(proven.begin() + static_cast<std::ptrdiff_t>(i), sub.path.size() - 2, false);
    i += sub.path.size() - 2;  // the sub-path's segments passed the same check
  }
  if (result.escape_m > 0) result.path.push_back(q_start);
  for (auto& q : states) result.path.push_back(std::move(q));
  result.revalidation_skipped_at.assign(result.path.size(), false);
  std::copy(skipped.begin(), skipped.end(), result.revalidation_skipped_at.end() - static_cast<std::ptrdiff_t>(skipped.size()));
  result.validate_time_s = Seconds(t_validate, Clock::now());
  result.cpu.validate_s = ThreadCpuSeconds() - cpu_validate;
  result.simplify_time_s = Seconds(t_planned, Clock::now());
  result.joint_path_length_rad = JointPathLength(result.path);
  result.hand_path_length_m = HandPathLength(chain, result.path);
  result.status = PlanStatus::kSolved;
  result.message.clear();
  result.total_time_s = Seconds(t0, Clock::now());
  return result;
}

}  // namespace shelly::planning
