#include "shelly/executor/collision_audit.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace shelly::executor {
namespace {

// A robot body is named after its link, "#k" added for its k-th extra mesh: an allowed contact
// names the link (every mesh of it) or a world object.
std::string BaseName(const std::string& body) { return body.substr(0, body.find('#')); }

}  // namespace

struct CollisionAudit::Impl {
  const ik::RobotModel& model;
  std::shared_ptr<const collision::RobotGeometry> geometry;
  const collision::World* world;
  CollisionAuditOptions options;
  collision::CollisionChecker checker;
  collision::CollisionChecker::Context context;
  std::vector<int> chain_q;      // chain joint -> model configuration index
  std::vector<int> other_q;      // model configuration indices outside the chain
  Eigen::VectorXd q_stationary;  // what the checker was last given
  Eigen::VectorXd q_prev, q_step, q_chain;
  double t_prev = 0;
  bool has_prev = false;
  struct Allowance {
    std::string a, b;  // sorted names
    double max_depth_m;
  };
  std::vector<Allowance> allowed;
  std::vector<collision::Contact> contacts;
  CollisionAuditReport report;
  mutable std::vector<double> R;

  Impl(const ik::RobotModel& m, std::shared_ptr<const collision::RobotGeometry> g,
       collision::AllowedCollisionMatrix acm, const collision::World* w, CollisionAuditOptions o)
      : model(m),
        geometry(g),
        world(w),
        options(std::move(o)),
        checker(m, g, std::move(acm), w, CheckerOptionsOf(options)),
        context(checker.MakeContext()) {
    if (!(options.max_step_m > 0) || !std::isfinite(options.max_step_m)) {
      throw std::invalid_argument("CollisionAudit: max_step_m must be finite and > 0 (metres)");
    }
    std::vector<bool> in_chain(model.num_positions(), false);
    for (const auto& name : checker.chain().joint_names()) {
      const int qi = model.joint(model.joint_index(name)).q_index;
      chain_q.push_back(qi);
      in_chain[qi] = true;
    }
    for (int i = 0; i < model.num_positions(); ++i) {
      if (!in_chain[i]) other_q.push_back(i);
    }
    q_stationary = model.home_configuration();
    checker.SetStationaryConfiguration(q_stationary);
    q_chain.resize(static_cast<int>(chain_q.size()));
    R.assign(model.num_positions(), 0.0);
    SetAllowed(options.allowed);
  }

  static collision::CheckerOptions CheckerOptionsOf(const CollisionAuditOptions& o) {
    collision::CheckerOptions c;
    c.root_link = o.root_link;
    c.tip_link = o.tip_link;
    c.sphere_precheck = false;  // the reference path: AABB cull + FCL (all contacts)
    return c;
  }

  void SetAllowed(const std::vector<AllowedContact>& list) {
    std::vector<std::string> names;
    for (int i = 0; i < checker.num_bodies(context); ++i) {
      names.push_back(BaseName(checker.body_name(i, context)));
    }
    if (world != nullptr) {
      for (const auto& o : world->objects()) names.push_back(o.name);
    }
    allowed.clear();
    for (const auto& a : list) {
      for (const std::string* n : {&a.body_a, &a.body_b}) {
        if (std::find(names.begin(), names.end(), *n) == names.end()) {
          throw std::invalid_argument("CollisionAudit: allowed contact '" + a.body_a + " / " +
                                      a.body_b + "' names '" + *n +
                                      "', no link with geometry or world object");
        }
      }
      if (!(a.max_depth_m >= 0)) {
        throw std::invalid_argument("CollisionAudit: allowed contact '" + a.body_a + " / " +
                                    a.body_b + "': max_depth_m must be >= 0 (metres)");
      }
      allowed.push_back({std::min(a.body_a, a.body_b), std::max(a.body_a, a.body_b), a.max_depth_m});
    }
  }

  // The deepest contact allowed between bodies a and b (m); -1: none allowed.
  double AllowedDepth(int a, int b) const {
    const std::string na = BaseName(checker.body_name(a, context));
    const std::string nb = BaseName(checker.body_name(b, context));
    const std::string& lo = std::min(na, nb);
    const std::string& hi = std::max(na, nb);
    for (const auto& x : allowed)
      if (x.a == lo && x.b == hi) return x.max_depth_m;
    return -1;
  }

  std::string PairName(int a, int b) const {
    return checker.body_name(a, context) + " / " + checker.body_name(b, context);
  }

  void Validate(const Eigen::VectorXd& q, const char* what) const {
    if (q.size() != model.num_positions() || !q.allFinite()) {
      throw std::invalid_argument(std::string("CollisionAudit: ") + what + " must have " +
                                  std::to_string(model.num_positions()) +
                                  " finite values (the world model's configuration)");
    }
  }

  // The exhaustive check of one whole configuration; a contact the allowed set does not cover
  // makes it colliding (every contact is then listed by the culled check, which finds the
  // same pairs: the AABB cull only drops pairs whose boxes do not overlap).
  std::pair<bool, std::string> Judge(const Eigen::VectorXd& q) {
    bool stationary_changed = false;
    for (const int i : other_q) {
      if (q[i] != q_stationary[i]) {
        stationary_changed = true;
        break;
      }
    }
    if (stationary_changed) {
      for (const int i : other_q) q_stationary[i] = q[i];
      checker.SetStationaryConfiguration(q_stationary);
    }
    for (size_t k = 0; k < chain_q.size(); ++k) q_chain[static_cast<int>(k)] = q[chain_q[k]];
    const collision::CollisionResult r = checker.CheckExhaustive(q_chain, &context);
    if (!r.in_collision) return {false, ""};
    if (AllowedDepth(r.first.body_a, r.first.body_b) < 0) {
      return {true, PairName(r.first.body_a, r.first.body_b)};
    }
    contacts.clear();
    checker.Check(q_chain, &context, collision::CheckScope::kAll, &contacts);
    for (const auto& c : contacts) {
      const double depth = AllowedDepth(c.body_a, c.body_b);
      if (depth < 0 || (c.has_contact && c.depth_m > depth)) {
        return {true, PairName(c.body_a, c.body_b)};
      }
    }
    return {false, ""};
  }

  void Record(double t, const Eigen::VectorXd& q) {
    ++report.states;
    const auto [colliding, pair] = Judge(q);
    if (!colliding) return;
    ++report.colliding;
    if (report.first_time_s < 0) report.first_time_s = t;
    if (std::find(report.bodies.begin(), report.bodies.end(), pair) == report.bodies.end()) {
      report.bodies.push_back(pair);
    }
  }

  double Bound(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) const {
    std::fill(R.begin(), R.end(), 0.0);
    auto walk = [&](int link, double reach) {
      for (int l = link; model.link(l).parent_joint >= 0;) {
        const ik::Joint& j = model.joint(model.link(l).parent_joint);
        if (j.q_index >= 0) {
          double& r = R[j.q_index];
          r = j.type == ik::JointType::kPrismatic ? 1.0 : std::max(r, reach);
        }
        reach += j.X_PJ.translation().norm();
        if (j.type == ik::JointType::kPrismatic) {
          reach += std::max(std::abs(q0[j.q_index]), std::abs(q1[j.q_index]));
        }
        l = j.parent_link;
      }
    };
    for (const auto& b : geometry->bodies()) walk(b.link, b.radius_m);
    if (world != nullptr) {
      for (const auto& o : world->objects()) {
        if (o.attached_link.empty()) continue;
        walk(model.link_index(o.attached_link), o.X_PO.translation().norm() + o.radius_m);
      }
    }
    double bound = 0;
    for (int i = 0; i < model.num_positions(); ++i) bound += std::abs(q1[i] - q0[i]) * R[i];
    return bound;
  }
};

CollisionAudit::CollisionAudit(const ik::RobotModel& world_model,
                               std::shared_ptr<const collision::RobotGeometry> geometry,
                               collision::AllowedCollisionMatrix acm, const collision::World* world,
                               CollisionAuditOptions options)
    : impl_(std::make_unique<Impl>(world_model, std::move(geometry), std::move(acm), world,
                                   std::move(options))) {}

CollisionAudit::~CollisionAudit() = default;
CollisionAudit::CollisionAudit(CollisionAudit&&) noexcept = default;

void CollisionAudit::SetAllowed(const std::vector<AllowedContact>& allowed) {
  impl_->SetAllowed(allowed);
}

const CollisionAuditReport& CollisionAudit::report() const { return impl_->report; }

double CollisionAudit::DisplacementBound(const Eigen::VectorXd& q0,
                                         const Eigen::VectorXd& q1) const {
  impl_->Validate(q0, "q0");
  impl_->Validate(q1, "q1");
  return impl_->Bound(q0, q1);
}

std::pair<bool, std::string> CollisionAudit::Judge(const Eigen::VectorXd& q_world) {
  impl_->Validate(q_world, "q_world");
  return impl_->Judge(q_world);
}

void CollisionAudit::AddState(double t_s, const Eigen::VectorXd& q_world) {
  Impl& m = *impl_;
  m.Validate(q_world, "q_world");
  if (!std::isfinite(t_s)) throw std::invalid_argument("CollisionAudit: t_s must be finite");
  if (!m.has_prev) {
    m.Record(t_s, q_world);
    m.q_prev = q_world;
    m.t_prev = t_s;
    m.has_prev = true;
    return;
  }
  if (t_s < m.t_prev) {
    throw std::invalid_argument("CollisionAudit: t_s " + std::to_string(t_s) +
                                " is before the previous state's " + std::to_string(m.t_prev));
  }
  const double bound = m.Bound(m.q_prev, q_world);
  const double steps = std::max(1.0, std::ceil(bound / m.options.max_step_m));
  if (steps > 2147483647.0) {
    throw std::invalid_argument("CollisionAudit: the motion needs more than 2^31 - 1 checks");
  }
  const int n = static_cast<int>(steps);
  m.report.max_bound_per_step_m = std::max(m.report.max_bound_per_step_m, bound / n);
  ++m.report.segments;
  for (int k = 1; k <= n; ++k) {
    const double s = static_cast<double>(k) / n;
    if (k == n) {
      m.q_step = q_world;
    } else {
      m.q_step = m.q_prev + s * (q_world - m.q_prev);
    }
    m.Record(m.t_prev + s * (t_s - m.t_prev), m.q_step);
  }
  m.q_prev = q_world;
  m.t_prev = t_s;
}

}  // namespace shelly::executor
