// `shelly check` and `shelly acm`.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <map>
#include <memory>
#include <sstream>

#include "commands.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/robot_model.h"

namespace shelly::cli {
namespace {

struct CheckFlags {
  std::string urdf, acm;
  ChainFlags chain;
  std::string config = "home";
  std::string padding;
  bool allow_outside_limits = false;
  bool json = false;
};

int RunCheck(const CheckFlags& f) {
  collision::CheckerOptions options;
  if (!f.padding.empty()) {
    options.default_padding_m = ParseInRange(f.padding, "--padding", 0.0, 1.0, "m");
  }
  const std::string urdf = ResolveUrdf(f.urdf);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf);
  const ik::KinematicChain chain = MakeChain(model, f.chain);
  const Eigen::VectorXd q =
      ParseConfiguration(chain, f.config, "--config", !f.allow_outside_limits);
  options.root_link = chain.root_link();
  options.tip_link = chain.tip_link();
  const auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const auto acm =
      collision::AllowedCollisionMatrix::Load(f.acm.empty() ? AcmPathFor(urdf) : f.acm, &model);
  const collision::CollisionChecker checker(model, geometry, acm, nullptr, options);
  auto ctx = checker.MakeContext();
  std::vector<collision::Contact> contacts;
  const auto r = checker.Check(q, &ctx, collision::CheckScope::kAll, &contacts);
  nlohmann::json j;
  j["root_link"] = chain.root_link();
  j["tip_link"] = chain.tip_link();
  j["in_collision"] = r.in_collision;
  if (r.in_collision) {
    nlohmann::json pairs = nlohmann::json::array();
    if (!f.json) std::printf("in collision: %zu pair(s)\n", contacts.size());
    for (const auto& c : contacts) {
      const std::string a = checker.body_name(c.body_a, ctx), b = checker.body_name(c.body_b, ctx);
      nlohmann::json p = {{"body_a", a}, {"body_b", b}, {"has_contact", c.has_contact}};
      if (c.has_contact) {
        p["contact_W_m"] = Array(c.p_W);
        p["depth_m"] = Number(c.depth_m);
      }
      pairs.push_back(p);
      if (!f.json) {
        std::printf("  %-20s %-20s", a.c_str(), b.c_str());
        if (c.has_contact) std::printf(" at %s m, depth %.4f m", Join(c.p_W, 4).c_str(), c.depth_m);
        std::printf("\n");
      }
    }
    j["pairs"] = pairs;
    if (f.json) PrintJson(j);
    return kExitFailure;
  }
  const auto d = checker.Distance(q, &ctx);
  const std::string a = checker.body_name(d.body_a, ctx), b = checker.body_name(d.body_b, ctx);
  if (f.json) {
    j["distance_m"] = Number(d.distance_m);
    j["body_a"] = a;
    j["body_b"] = b;
    PrintJson(j);
  } else {
    std::printf("free: distance %.4f m between %s and %s\n", d.distance_m, a.c_str(), b.c_str());
  }
  return kExitOk;
}

// `acm`: the previous matrix's settings are the defaults and its hand-checked pairs are kept.
struct AcmFlags {
  std::string urdf, out, previous;
  std::string samples, seed, margin;  // empty: the previous matrix's settings
  std::vector<std::string> allow;     // pairs, flattened
};

int RunAcm(const AcmFlags& f) {
  if (f.allow.size() % 2 != 0) throw UsageError("--allow needs two links");
  for (size_t i = 0; i + 1 < f.allow.size(); i += 2) {
    if (f.allow[i] == f.allow[i + 1]) {
      throw UsageError("--allow " + f.allow[i] + " " + f.allow[i + 1] +
                       ": a link is not paired with itself");
    }
  }
  const std::string urdf = ResolveUrdf(f.urdf);
  if (!f.out.empty()) CheckWritableFile(f.out, "--out");
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf);
  for (const auto& l : f.allow) {
    if (!model.has_link(l)) throw InputError("--allow: unknown link '" + l + "'");
  }
  // The previous matrix: its settings are the defaults and its user pairs are kept.
  const std::string previous_path = f.previous.empty() ? AcmPathFor(urdf) : f.previous;
  std::optional<collision::AllowedCollisionMatrix> previous;
  if (!f.previous.empty() || std::filesystem::exists(previous_path)) {
    previous = collision::AllowedCollisionMatrix::Load(previous_path, &model);
  } else {
    std::fprintf(stderr, "no previous matrix %s: no user pairs to keep\n", previous_path.c_str());
  }
  collision::AcmSettings settings;
  if (previous && previous->settings()) settings = *previous->settings();
  if (!f.margin.empty()) settings.never_margin_m = ParseInRange(f.margin, "--margin", 0.0, 1.0, "m");
  if (!f.samples.empty()) {
    settings.samples = static_cast<int>(ParseInteger(f.samples, "--samples", 1, 100000000));
  }
  if (!f.seed.empty()) settings.seed = ParseSeed(f.seed, "--seed");
  const auto geometry = collision::RobotGeometry::Load(model);
  auto acm = collision::GenerateAcm(
      model, geometry, settings, previous ? &*previous : nullptr,
      [](int done, int total) { ShowProgress("sampling", done, total); });
  for (size_t i = 0; i + 1 < f.allow.size(); i += 2) {
    acm.Allow(f.allow[i], f.allow[i + 1], collision::AllowedReason::kUser);
  }
  std::map<std::string, int> counts;
  for (const auto& e : acm.entries()) ++counts[ToString(e.reason)];
  const std::string file_name = urdf.substr(urdf.find_last_of('/') + 1);
  const std::vector<std::string> header = {
      "Allowed collision matrix of " + file_name + ", GENERATED by 'shelly acm' (see --help).",
      "Regenerate after changing the URDF or its meshes: shelly acm --out NEW.acm, then compare."};
  if (f.out.empty()) {
    std::cout << acm.ToText(header);
  } else {
    acm.Save(f.out, header);
  }
  std::fprintf(
      f.out.empty() ? stderr : stdout,
      "wrote %s: %zu allowed pairs (%d adjacent, %d never, %d always, %d user) from %d samples\n",
      f.out.empty() ? "stdout" : f.out.c_str(), acm.entries().size(), counts["adjacent"],
      counts["never"], counts["always"], counts["user"], settings.samples);
  return kExitOk;
}

}  // namespace

void AddCollisionCommands(CLI::App* app, Commands* commands) {
  {
    auto f = std::make_shared<CheckFlags>();
    CLI::App* c = app->add_subcommand(
        "check", "is a configuration of a chain in collision? distance to the nearest body");
    c->footer(
        "Checks the chain against the rest of the robot (pairs not in the ACM): every colliding\n"
        "pair with FCL's contact point (base_link, m) and depth (m), or the distance (m) and\n"
        "closest pair when free. Exit 0 free, 1 in collision, 3 configuration outside the\n"
        "limits (unless --allow-outside-limits) or unreadable URDF/ACM.");
    AddChainFlags(c, &f->chain);
    c->add_option("--config", f->config, "home (default), mid or Q1,Q2,... rad")
        ->type_name("home|mid|Q1,...");
    c->add_option("--padding", f->padding, "padding of every pair, m, in [0, 1] (default 0)")
        ->type_name("M");
    c->add_flag("--allow-outside-limits", f->allow_outside_limits,
                "check a configuration outside the joint limits too");
    AddUrdfFlag(c, &f->urdf);
    c->add_option("--acm", f->acm, "allowed collision matrix (default: the URDF's .acm)")
        ->type_name("FILE");
    c->add_flag("--json", f->json, "one JSON object instead of text");
    commands->push_back({c, [f] { return RunCheck(*f); }});
  }
  {
    auto f = std::make_shared<AcmFlags>();
    CLI::App* c = app->add_subcommand(
        "acm", "generate the allowed collision matrix by sampling (to --out FILE or stdout)");
    c->footer(
        "Adjacent pairs (a link and its nearest ancestor with geometry), then N configurations\n"
        "uniform within all joint limits (seed S): pairs that never came within M metres are\n"
        "allowed as 'never', pairs always in collision as 'always'. N, S and M default to the\n"
        "settings stored in PREVIOUS (its '# generator:' line; else 100000, 1, 0.02), and every\n"
        "'user' pair of PREVIOUS is kept with its note: regenerating with no options reproduces\n"
        "PREVIOUS. PREVIOUS defaults to the URDF's path with .acm for .urdf (the file the\n"
        "checker loads) when that exists. --allow adds a hand-checked 'user' pair (add its\n"
        "reason after '#' on its line). The matrix goes to FILE, or to stdout without --out: the\n"
        "shipped file is never overwritten unless named by --out.");
    c->add_option("--samples", f->samples,
                  "configurations, 1..1e8 (default: PREVIOUS's, else 100000)")
        ->type_name("N");
    c->add_option("--seed", f->seed, "random seed, 0 .. 2^64-1 (default: PREVIOUS's, else 1)")
        ->type_name("S");
    c->add_option("--margin", f->margin,
                  "never-pair margin, m, in [0, 1] (default: PREVIOUS's, else 0.02)")
        ->type_name("M");
    c->add_option("--allow", f->allow, "allow a pair by hand (repeatable)")
        ->expected(2)
        ->type_name("LINK_A LINK_B");
    c->add_option("--acm", f->previous,
                  "previous matrix whose settings and user pairs are kept (default: the URDF's "
                  ".acm)")
        ->type_name("PREVIOUS");
    c->add_option("--out", f->out, "output file (default: standard output)")->type_name("FILE");
    AddUrdfFlag(c, &f->urdf);
    commands->push_back({c, [f] { return RunAcm(*f); }});
  }
}

}  // namespace shelly::cli
