#include "shelly/collision/collision_checker.h"

#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/AABB.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>

#include <array>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>

#include "shelly/ik/random.h"

namespace shelly::collision {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using Object = fcl::CollisionObject<double>;

fcl::Transform3d ToFcl(const Eigen::Isometry3d& X) {
  fcl::Transform3d T = fcl::Transform3d::Identity();
  T.linear() = X.linear();
  T.translation() = X.translation();
  return T;
}

bool AabbOverlap(const fcl::AABBd& a, const fcl::AABBd& b, double pad) {
  return (a.min_.array() - pad <= b.max_.array()).all() &&
         (b.min_.array() - pad <= a.max_.array()).all();
}

double AabbDistance(const fcl::AABBd& a, const fcl::AABBd& b) {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double gap = std::max({0.0, a.min_[k] - b.max_[k], b.min_[k] - a.max_[k]});
    if (std::isfinite(gap)) d2 += gap * gap;
  }
  return std::sqrt(d2);
}

// FCL's collide and distance dispatch through function-local static tables; build them once
// here, before threads use them (fcl#253).
void WarmUpFcl() {
  static std::once_flag once;
  std::call_once(once, [] {
    auto s = std::make_shared<fcl::Sphered>(0.1);
    Object a(s), b(s);
    fcl::CollisionRequestd creq;
    fcl::CollisionResultd cres;
    fcl::collide(&a, &b, creq, cres);
    fcl::DistanceRequestd dreq;
    fcl::DistanceResultd dres;
    fcl::distance(&a, &b, dreq, dres);
  });
}

}  // namespace

// ------------------------------------------------------------------------------------- state

struct Unit {
  std::string name;
  GeometryPtr geometry;
  int link = -1;                                           // -1: fixed in the world
  Eigen::Isometry3d X_LG = Eigen::Isometry3d::Identity();  // or X_WO for fixed world objects
  bool moving = false;                                     // moved by the chain
  bool robot = false;                                      // a robot body (not a world object)
  double padding = 0.0;
  double radius = 0.0;           // moving units: bound on |p_L| over its padded geometry, m
  std::vector<int> touch_links;  // attached objects: links allowed to touch
};

struct CollisionChecker::Context::State {
  std::uint64_t world_version = ~0ULL;
  std::uint64_t stationary_version = ~0ULL;
  std::vector<Unit> units;
  std::vector<std::unique_ptr<Object>> objects;
  std::vector<int> moving_units;
  std::vector<std::pair<int, int>> self_pairs;   // robot/attached vs robot/attached
  std::vector<std::pair<int, int>> world_pairs;  // moving vs fixed world objects
  std::vector<double> R;                         // per chain joint, m per rad (1 for prismatic)
  Eigen::VectorXd q_model;
  Eigen::VectorXd q_motion;  // CheckMotion's interpolated state
  std::vector<Eigen::Isometry3d> X_RL;
};

struct CollisionChecker::Impl {
  ik::RobotModel model;
  ik::KinematicChain chain;
  std::shared_ptr<const RobotGeometry> geometry;
  AllowedCollisionMatrix acm;
  const World* world;
  CheckerOptions options;
  Eigen::VectorXd q_stationary;
  std::uint64_t stationary_version = 0;
  std::vector<bool> link_moves;                 // per link: has a chain joint among its ancestors
  std::vector<int> chain_joint_of_model_joint;  // model joint -> chain index or -1

  Impl(const ik::RobotModel& m, std::shared_ptr<const RobotGeometry> g, AllowedCollisionMatrix a,
       const World* w, CheckerOptions o)
      : model(m),
        chain(m, o.root_link, o.tip_link),
        geometry(std::move(g)),
        acm(std::move(a)),
        world(w),
        options(std::move(o)) {}

  static std::array<const std::vector<std::pair<int, int>>*, 2> PairsInScope(
      const Context::State& st, CheckScope scope);
  void Sync(Context::State* st) const;
  double PaddingOf(int link) const;
  double DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                           const Eigen::Ref<const Eigen::VectorXd>& q1, Context::State* st) const;
  void SetState(const Eigen::Ref<const Eigen::VectorXd>& q, Context::State* st) const;
  bool Narrow(Context::State* st, int a, int b, Contact* contact) const;
  double PairDistanceRaw(Context::State* st, int a, int b, Eigen::Vector3d* pa,
                         Eigen::Vector3d* pb) const;
  CollisionResult Run(Context::State* st, CheckScope scope, bool cull,
                      std::vector<Contact>* all) const;
};

// The two pair lists, self then world; the one a scope leaves out is replaced by an empty list.
std::array<const std::vector<std::pair<int, int>>*, 2> CollisionChecker::Impl::PairsInScope(
    const Context::State& st, CheckScope scope) {
  static const std::vector<std::pair<int, int>> kNone;
  return {scope == CheckScope::kWorld ? &kNone : &st.self_pairs,
          scope == CheckScope::kSelf ? &kNone : &st.world_pairs};
}

double CollisionChecker::Impl::PaddingOf(int link) const {
  const auto pad = options.link_padding_m.find(model.link(link).name);
  return pad != options.link_padding_m.end() ? pad->second : options.default_padding_m;
}

void CollisionChecker::Impl::Sync(Context::State* st) const {
  const std::uint64_t wv = world ? world->version() : 0;
  if (st->world_version == wv && st->stationary_version == stationary_version) return;
  st->world_version = wv;
  st->stationary_version = stationary_version;
  st->units.clear();
  st->objects.clear();
  st->moving_units.clear();
  st->self_pairs.clear();
  st->world_pairs.clear();

  for (const RobotBody& b : geometry->bodies()) {
    Unit u;
    u.name = b.name;
    u.geometry = b.geometry;
    u.link = b.link;
    u.X_LG = b.X_LG;
    u.moving = link_moves[b.link];
    u.robot = true;
    u.padding = PaddingOf(b.link);
    u.radius = b.radius_m + u.padding;
    st->units.push_back(std::move(u));
  }
  if (world) {
    for (const WorldObject& o : world->objects()) {
      Unit u;
      u.name = o.name;
      u.geometry = o.geometry;
      u.X_LG = o.X_PO;
      u.radius = o.radius_m;
      if (!o.attached_link.empty()) {
        auto link_of = [&](const std::string& link, const char* field) {
          if (!model.has_link(link)) {
            throw CollisionError("world object '" + o.name + "': field '" + field +
                                 "' names unknown link '" + link + "' of " + model.source());
          }
          return model.link_index(link);
        };
        u.link = link_of(o.attached_link, "attached_link");
        u.moving = link_moves[u.link];
        // Held by the link: padded as the link, and as far from the link's origin as its own
        // frame is plus its radius about that frame.
        u.padding = PaddingOf(u.link);
        u.radius = o.X_PO.translation().norm() + o.radius_m + u.padding;
        u.touch_links.push_back(u.link);
        for (const auto& t : o.touch_links) u.touch_links.push_back(link_of(t, "touch_links"));
      }
      st->units.push_back(std::move(u));
    }
  }
  const int n = static_cast<int>(st->units.size());
  for (int i = 0; i < n; ++i) {
    st->objects.push_back(std::make_unique<Object>(st->units[i].geometry->object()));  // a copy
    if (st->units[i].moving) st->moving_units.push_back(i);
  }
  auto touches = [](const Unit& attached, int link) {
    return std::find(attached.touch_links.begin(), attached.touch_links.end(), link) !=
           attached.touch_links.end();
  };
  for (int i = 0; i < n; ++i) {
    const Unit& a = st->units[i];
    if (a.link < 0) continue;  // fixed world objects pair below
    for (int j = i + 1; j < n; ++j) {
      const Unit& b = st->units[j];
      if (b.link < 0 || !(a.moving || b.moving) || a.link == b.link) continue;
      if (a.robot && b.robot) {
        if (acm.IsAllowed(model.link(a.link).name, model.link(b.link).name)) continue;
      } else if (a.robot && !b.robot) {
        if (touches(b, a.link)) continue;
      } else if (!a.robot && b.robot) {
        if (touches(a, b.link)) continue;
      }
      st->self_pairs.emplace_back(i, j);
    }
  }
  for (const int i : st->moving_units) {
    for (int j = 0; j < n; ++j) {
      if (st->units[j].link < 0) st->world_pairs.emplace_back(i, j);
    }
  }
  st->R.assign(chain.num_joints(), 0.0);
  st->q_motion.resize(chain.num_joints());
  // Static units get their pose once.
  st->q_model = q_stationary;
  model.ForwardKinematicsAllLinks(st->q_model, &st->X_RL);
  for (int i = 0; i < n; ++i) {
    const Unit& u = st->units[i];
    const Eigen::Isometry3d X = u.link < 0 ? u.X_LG : st->X_RL[u.link] * u.X_LG;
    st->objects[i]->setTransform(ToFcl(X));
    st->objects[i]->computeAABB();
  }
}

void CollisionChecker::Impl::SetState(const Eigen::Ref<const Eigen::VectorXd>& q,
                                      Context::State* st) const {
  Sync(st);
  if (q.size() != chain.num_joints() || !q.allFinite()) {
    throw std::invalid_argument("collision check: q must have " +
                                std::to_string(chain.num_joints()) + " finite values (the chain " +
                                chain.root_link() + " -> " + chain.tip_link() + ")");
  }
  for (int i = 0; i < chain.num_joints(); ++i) st->q_model[chain.model_q_indices()[i]] = q[i];
  model.ForwardKinematicsAllLinks(st->q_model, &st->X_RL);
  for (const int i : st->moving_units) {
    const Unit& u = st->units[i];
    st->objects[i]->setTransform(ToFcl(st->X_RL[u.link] * u.X_LG));
    st->objects[i]->computeAABB();
  }
}

bool CollisionChecker::Impl::Narrow(Context::State* st, int a, int b, Contact* contact) const {
  const double pad = st->units[a].padding + st->units[b].padding;
  if (pad > 0) {
    Eigen::Vector3d pa, pb;
    const double d = PairDistanceRaw(st, a, b, &pa, &pb);
    if (d >= pad) return false;
    if (contact) {
      *contact =
          Contact{a, b, 0.5 * (pa + pb), Eigen::Vector3d::Zero(), std::max(0.0, pad - d), false};
    }
    return true;
  }
  fcl::CollisionRequestd req(1, contact != nullptr);
  fcl::CollisionResultd res;
  fcl::collide(st->objects[a].get(), st->objects[b].get(), req, res);
  if (!res.isCollision()) return false;
  if (contact) {
    *contact = Contact{a, b, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.0, false};
    if (res.numContacts() > 0) {
      const auto& c = res.getContact(0);
      const bool swapped = c.o1 != st->objects[a]->collisionGeometry().get();
      contact->p_W = c.pos;
      contact->normal_W = swapped ? Eigen::Vector3d(-c.normal) : Eigen::Vector3d(c.normal);
      contact->depth_m = c.penetration_depth;
      contact->has_contact = true;
    }
  }
  return true;
}

double CollisionChecker::Impl::PairDistanceRaw(Context::State* st, int a, int b,
                                               Eigen::Vector3d* pa, Eigen::Vector3d* pb) const {
  fcl::DistanceRequestd req(true);
  fcl::DistanceResultd res;
  fcl::distance(st->objects[a].get(), st->objects[b].get(), req, res);
  const bool swapped = res.o1 != st->objects[a]->collisionGeometry().get();
  *pa = swapped ? res.nearest_points[1] : res.nearest_points[0];
  *pb = swapped ? res.nearest_points[0] : res.nearest_points[1];
  return res.min_distance;
}

CollisionResult CollisionChecker::Impl::Run(Context::State* st, CheckScope scope, bool cull,
                                            std::vector<Contact>* all) const {
  CollisionResult result;
  for (const auto* pairs : PairsInScope(*st, scope)) {
    for (const auto& [a, b] : *pairs) {
      const double pad = st->units[a].padding + st->units[b].padding;
      if (cull && !AabbOverlap(st->objects[a]->getAABB(), st->objects[b]->getAABB(), pad)) continue;
      ++result.narrowphase_checks;
      Contact c;
      if (!Narrow(st, a, b, &c)) continue;
      if (!result.in_collision) {
        result.in_collision = true;
        result.first = c;
      }
      if (!all) return result;
      all->push_back(c);
    }
  }
  return result;
}

// ------------------------------------------------------------------------------------ public

CollisionChecker::CollisionChecker(const ik::RobotModel& model,
                                   std::shared_ptr<const RobotGeometry> geometry,
                                   AllowedCollisionMatrix acm, const World* world,
                                   CheckerOptions options)
    : impl_(std::make_unique<Impl>(model, std::move(geometry), std::move(acm), world,
                                   std::move(options))) {
  WarmUpFcl();
  Impl& m = *impl_;
  if (!m.geometry) throw CollisionError("CollisionChecker: robot geometry is null");
  if (!(m.options.default_padding_m >= 0) || !std::isfinite(m.options.default_padding_m)) {
    throw CollisionError("CollisionChecker: field 'default_padding_m' must be finite and >= 0");
  }
  for (const auto& [link, pad] : m.options.link_padding_m) {
    if (!m.model.has_link(link))
      throw CollisionError("CollisionChecker: link_padding_m names unknown link '" + link + "'");
    if (!(pad >= 0) || !std::isfinite(pad)) {
      throw CollisionError("CollisionChecker: link_padding_m['" + link +
                           "'] must be finite and >= 0");
    }
  }
  m.chain_joint_of_model_joint.assign(m.model.num_joints(), -1);
  for (int ci = 0; ci < m.chain.num_joints(); ++ci) {
    m.chain_joint_of_model_joint[m.model.joint_index(m.chain.joint_names()[ci])] = ci;
  }
  m.link_moves.assign(m.model.num_links(), false);
  for (const int li : m.model.topological_links()) {
    const int pj = m.model.link(li).parent_joint;
    if (pj < 0) continue;
    m.link_moves[li] =
        m.link_moves[m.model.joint(pj).parent_link] || m.chain_joint_of_model_joint[pj] >= 0;
  }
  m.q_stationary = m.model.home_configuration();
}

CollisionChecker::~CollisionChecker() = default;
CollisionChecker::CollisionChecker(CollisionChecker&&) noexcept = default;

const ik::KinematicChain& CollisionChecker::chain() const { return impl_->chain; }
const ik::RobotModel& CollisionChecker::model() const { return impl_->model; }
const AllowedCollisionMatrix& CollisionChecker::acm() const { return impl_->acm; }

void CollisionChecker::SetStationaryConfiguration(const Eigen::VectorXd& q_model) {
  if (q_model.size() != impl_->model.num_positions() || !q_model.allFinite()) {
    throw CollisionError("SetStationaryConfiguration: q_model must have " +
                         std::to_string(impl_->model.num_positions()) + " finite values");
  }
  impl_->q_stationary = q_model;
  ++impl_->stationary_version;
}

CollisionChecker::Context CollisionChecker::MakeContext() const {
  Context ctx(std::make_unique<Context::State>());
  impl_->Sync(ctx.state_.get());
  return ctx;
}

CollisionResult CollisionChecker::Check(const Eigen::Ref<const Eigen::VectorXd>& q, Context* ctx,
                                        CheckScope scope, std::vector<Contact>* all) const {
  impl_->SetState(q, ctx->state_.get());
  return impl_->Run(ctx->state_.get(), scope, true, all);
}

CollisionResult CollisionChecker::CheckExhaustive(const Eigen::Ref<const Eigen::VectorXd>& q,
                                                  Context* ctx, CheckScope scope) const {
  impl_->SetState(q, ctx->state_.get());
  return impl_->Run(ctx->state_.get(), scope, false, nullptr);
}

DistanceResult CollisionChecker::Distance(const Eigen::Ref<const Eigen::VectorXd>& q, Context* ctx,
                                          CheckScope scope) const {
  DistanceResult result;
  const CollisionResult c = Check(q, ctx, scope);
  if (c.in_collision) {
    result.distance_m = 0.0;
    result.body_a = c.first.body_a;
    result.body_b = c.first.body_b;
    result.p_a_W = result.p_b_W = c.first.p_W;
    return result;
  }
  Context::State* st = ctx->state_.get();
  result.distance_m = kInf;
  for (const auto* pairs : Impl::PairsInScope(*st, scope)) {
    for (const auto& [a, b] : *pairs) {
      const double pad = st->units[a].padding + st->units[b].padding;
      if (AabbDistance(st->objects[a]->getAABB(), st->objects[b]->getAABB()) - pad >=
          result.distance_m)
        continue;
      Eigen::Vector3d pa, pb;
      const double d = impl_->PairDistanceRaw(st, a, b, &pa, &pb) - pad;
      if (d < result.distance_m) {
        result.distance_m = d;
        result.body_a = a;
        result.body_b = b;
        result.p_a_W = pa;
        result.p_b_W = pb;
      }
    }
  }
  return result;
}

// For every moving unit, walk up its link's ancestry from the unit: `reach` bounds the distance
// from the current link's origin to any point of the padded unit, over the whole motion. A
// revolute chain joint moves each point at most |dq| times that distance from its origin (its
// child link's origin); a prismatic chain joint moves it by |dd| exactly. Going up a joint adds
// the joint's offset in its parent and, for a prismatic joint, its travel: the largest |d| at
// either end of the motion (d is linear along it) or its stationary value.
double CollisionChecker::Impl::DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                                 const Eigen::Ref<const Eigen::VectorXd>& q1,
                                                 Context::State* st) const {
  std::fill(st->R.begin(), st->R.end(), 0.0);
  for (const int i : st->moving_units) {
    const Unit& u = st->units[i];
    double reach = u.radius;
    for (int l = u.link; model.link(l).parent_joint >= 0;) {
      const ik::Joint& j = model.joint(model.link(l).parent_joint);
      const int ci = chain_joint_of_model_joint[model.link(l).parent_joint];
      if (ci >= 0) st->R[ci] = chain.is_revolute(ci) ? std::max(st->R[ci], reach) : 1.0;
      reach += j.X_PJ.translation().norm();
      if (j.type == ik::JointType::kPrismatic) {
        reach += ci >= 0 ? std::max(std::abs(q0[ci]), std::abs(q1[ci]))
                         : std::abs(st->q_model[j.q_index]);
      }
      l = j.parent_link;
    }
  }
  double bound = 0.0;
  for (int i = 0; i < chain.num_joints(); ++i) bound += std::abs(q1[i] - q0[i]) * st->R[i];
  return bound;
}

double CollisionChecker::DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                           const Eigen::Ref<const Eigen::VectorXd>& q1,
                                           Context* ctx) const {
  if (q0.size() != impl_->chain.num_joints() || q1.size() != q0.size() || !q0.allFinite() ||
      !q1.allFinite()) {
    throw std::invalid_argument("DisplacementBound: q0 and q1 must have " +
                                std::to_string(impl_->chain.num_joints()) + " finite values");
  }
  impl_->Sync(ctx->state_.get());
  return impl_->DisplacementBound(q0, q1, ctx->state_.get());
}

MotionResult CollisionChecker::CheckMotion(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                           const Eigen::Ref<const Eigen::VectorXd>& q1,
                                           double max_step_m, Context* ctx,
                                           CheckScope scope) const {
  if (!(max_step_m > 0) || !std::isfinite(max_step_m)) {
    throw std::invalid_argument("CheckMotion: max_step_m must be finite and > 0 (metres)");
  }
  if (q0.size() != impl_->chain.num_joints() || q1.size() != q0.size() || !q0.allFinite() ||
      !q1.allFinite()) {
    throw std::invalid_argument("CheckMotion: q0 and q1 must have " +
                                std::to_string(impl_->chain.num_joints()) + " finite values");
  }
  MotionResult result;
  impl_->Sync(ctx->state_.get());
  const double bound = impl_->DisplacementBound(q0, q1, ctx->state_.get());
  const double ratio = std::ceil(bound / max_step_m);
  if (!(ratio < std::numeric_limits<int>::max())) {
    throw std::invalid_argument("CheckMotion: max_step_m = " + std::to_string(max_step_m) +
                                " m needs more than 2^31 states for a bound of " +
                                std::to_string(bound) + " m");
  }
  const int steps = std::max(1, static_cast<int>(ratio));
  Eigen::VectorXd& q = ctx->state_->q_motion;  // sized by Sync: no allocation here
  for (int k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    q = q0 + t * (q1 - q0);
    ++result.checks;
    const CollisionResult c = Check(q, ctx, scope);
    if (c.in_collision) {
      result.valid = false;
      result.t_first_collision = t;
      result.collision = c;
      return result;
    }
  }
  return result;
}

int CollisionChecker::num_bodies(const Context& ctx) const {
  return static_cast<int>(ctx.state_->units.size());
}

const std::string& CollisionChecker::body_name(int body, const Context& ctx) const {
  static const std::string kNone = "(none)";
  if (body == kNoBody) return kNone;
  const int n = static_cast<int>(ctx.state_->units.size());
  if (body < 0 || body >= n) {
    throw CollisionError("body_name: body " + std::to_string(body) + " out of range (" +
                         std::to_string(n) + " bodies)");
  }
  return ctx.state_->units[static_cast<size_t>(body)].name;
}

bool CollisionChecker::PairInCollision(int a, int b, Context* ctx) const {
  return impl_->Narrow(ctx->state_.get(), a, b, nullptr);
}

double CollisionChecker::PairDistance(int a, int b, Context* ctx) const {
  Context::State* st = ctx->state_.get();
  if (impl_->Narrow(st, a, b, nullptr)) return 0.0;
  Eigen::Vector3d pa, pb;
  return impl_->PairDistanceRaw(st, a, b, &pa, &pb) - st->units[a].padding - st->units[b].padding;
}

CollisionChecker::Context::Context(std::unique_ptr<State> state) : state_(std::move(state)) {}
CollisionChecker::Context::Context(Context&&) noexcept = default;
CollisionChecker::Context& CollisionChecker::Context::operator=(Context&&) noexcept = default;
CollisionChecker::Context::~Context() = default;

Eigen::Isometry3d CollisionChecker::Context::BodyPose(int body) const {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  const auto& T = state_->objects.at(body)->getTransform();
  X.linear() = T.linear();
  X.translation() = T.translation();
  return X;
}

// ------------------------------------------------------------------------------------- ACM

AllowedCollisionMatrix GenerateAcm(const ik::RobotModel& model, const RobotGeometry& geometry,
                                   int samples, std::uint64_t seed, double never_margin_m,
                                   const std::function<void(int, int)>& progress) {
  if (samples < 1) throw std::invalid_argument("GenerateAcm: samples must be >= 1");
  if (!(never_margin_m >= 0) || !std::isfinite(never_margin_m)) {
    throw std::invalid_argument("GenerateAcm: never_margin_m must be finite and >= 0");
  }
  WarmUpFcl();
  AllowedCollisionMatrix acm;
  const auto& bodies = geometry.bodies();
  const int n = static_cast<int>(bodies.size());
  std::vector<std::unique_ptr<Object>> objects;
  for (const auto& b : bodies) objects.push_back(std::make_unique<Object>(b.geometry->object()));
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const int li = bodies[i].link, lj = bodies[j].link;
      if (li == lj) continue;
      if (geometry.GeometricParentLink(model, li) == lj ||
          geometry.GeometricParentLink(model, lj) == li) {
        acm.Allow(model.link(li).name, model.link(lj).name, AllowedReason::kAdjacent);
        continue;
      }
      pairs.emplace_back(i, j);
    }
  }
  std::vector<int> hits(pairs.size(), 0);       // samples in collision
  std::vector<bool> near(pairs.size(), false);  // closer than the margin in some sample
  ik::SplitMix64 rng(seed);
  const Eigen::VectorXd lo = model.lower_limits(), hi = model.upper_limits();
  Eigen::VectorXd q(model.num_positions());
  std::vector<Eigen::Isometry3d> X_RL;
  const int tick = std::max(1, samples / 100);
  for (int s = 0; s < samples; ++s) {
    rng.FillWithin(lo, hi, &q);
    model.ForwardKinematicsAllLinks(q, &X_RL);
    for (int i = 0; i < n; ++i) {
      objects[i]->setTransform(ToFcl(X_RL[bodies[i].link] * bodies[i].X_LG));
      objects[i]->computeAABB();
    }
    for (size_t p = 0; p < pairs.size(); ++p) {
      const auto [a, b] = pairs[p];
      if (!AabbOverlap(objects[a]->getAABB(), objects[b]->getAABB(), never_margin_m)) continue;
      fcl::CollisionRequestd req;
      fcl::CollisionResultd res;
      fcl::collide(objects[a].get(), objects[b].get(), req, res);
      if (res.isCollision()) {
        ++hits[p];
        near[p] = true;
      } else if (!near[p] && never_margin_m > 0) {
        fcl::DistanceRequestd dreq;
        fcl::DistanceResultd dres;
        fcl::distance(objects[a].get(), objects[b].get(), dreq, dres);
        near[p] = dres.min_distance < never_margin_m;
      }
    }
    if (progress && (s % tick == 0 || s + 1 == samples)) progress(s + 1, samples);
  }
  for (size_t p = 0; p < pairs.size(); ++p) {
    const std::string& a = model.link(bodies[pairs[p].first].link).name;
    const std::string& b = model.link(bodies[pairs[p].second].link).name;
    if (!near[p]) acm.Allow(a, b, AllowedReason::kNever);
    if (hits[p] == samples) acm.Allow(a, b, AllowedReason::kAlways);
  }
  acm.set_settings(AcmSettings{samples, seed, never_margin_m});
  return acm;
}

AllowedCollisionMatrix GenerateAcm(const ik::RobotModel& model, const RobotGeometry& geometry,
                                   const AcmSettings& settings,
                                   const AllowedCollisionMatrix* keep_user_pairs_of,
                                   const std::function<void(int, int)>& progress) {
  if (keep_user_pairs_of) {  // before the long part: a stale pair fails at once
    for (const AcmEntry& e : keep_user_pairs_of->entries()) {
      for (const std::string* link : {&e.link_a, &e.link_b}) {
        if (e.reason == AllowedReason::kUser && !model.has_link(*link)) {
          throw CollisionError("user pair " + e.link_a + " " + e.link_b + ": unknown link '" +
                               *link + "' in " + model.source());
        }
      }
    }
  }
  AllowedCollisionMatrix acm = GenerateAcm(model, geometry, settings.samples, settings.seed,
                                           settings.never_margin_m, progress);
  if (keep_user_pairs_of) {
    for (const AcmEntry& e : keep_user_pairs_of->entries()) {
      if (e.reason == AllowedReason::kUser)
        acm.Allow(e.link_a, e.link_b, AllowedReason::kUser, e.note);
    }
  }
  return acm;
}

}  // namespace shelly::collision
