// DrawWorldRobot: a perturbed world robot whose home touches its own body or the table cannot
// exist and is redrawn from the seed (deterministic, counted); RedrawSeed; the scene's
// collision objects (AddSceneObjects) as SimWorld's truth has them.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/executor/collision_audit.h"
#include "shelly/executor/sim_world.h"
#include "shelly_paths.h"
#include "sim_fixtures.h"

namespace shelly::executor {
namespace {

using namespace fixtures;  // NOLINT: the shared test fixtures

WorldDrawOptions Options(double sigma_t_m, double sigma_r_rad, std::uint64_t seed,
                         const collision::World* scene) {
  WorldDrawOptions o;
  o.perturbation.sigma_t_m = sigma_t_m;
  o.perturbation.sigma_r_rad = sigma_r_rad;
  o.perturbation.seed = seed;
  o.mesh_base_dir = UrdfDir();
  o.acm_path = test::ShippedAcmPath();
  o.scene = scene;
  return o;
}

// The audit's verdict on a URDF's home (the rule DrawWorldRobot applies), built here from the
// URDF text alone.
std::pair<bool, std::string> HomeContact(const std::string& urdf, const collision::World& scene) {
  const ik::RobotModel world = ik::RobotModel::FromUrdfString(urdf, "world", UrdfDir());
  auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(world));
  CollisionAudit audit(world, geometry,
                       collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &world),
                       &scene);
  return audit.Judge(world.home_configuration());
}

collision::World TableScene() {
  collision::World w;
  AddSceneObjects(TableAndMug(), &w);
  return w;
}

TEST(RedrawSeedTest, TheFirstDrawIsTheSeedItselfAndLaterDrawsDiffer) {
  for (const std::uint64_t seed : {0ull, 1ull, 12345ull, ~0ull}) {
    EXPECT_EQ(RedrawSeed(seed, 0), seed);
    std::vector<std::uint64_t> seen = {seed};
    for (int k = 1; k <= 200; ++k) {
      const std::uint64_t s = RedrawSeed(seed, k);
      EXPECT_EQ(s, RedrawSeed(seed, k)) << "deterministic";
      for (const std::uint64_t t : seen) EXPECT_NE(s, t) << "seed " << seed << " draw " << k;
      seen.push_back(s);
    }
  }
  EXPECT_NE(RedrawSeed(1, 1), RedrawSeed(2, 1));
  EXPECT_THROW(RedrawSeed(1, -1), std::invalid_argument);
}

TEST(AddSceneObjectsTest, TheScenesObjectsAreSimWorldsTruth) {
  const SimScene scene = TableAndMug();
  collision::World w;
  AddSceneObjects(scene, &w);
  const SimWorld sim(Model(), scene);
  const auto& a = w.objects();
  const auto& b = sim.TrueCollisionWorld().objects();
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_EQ(a[i].shape, b[i].shape);
    EXPECT_TRUE(a[i].X_PO.isApprox(b[i].X_PO, 0.0));
    EXPECT_EQ(a[i].radius_m, b[i].radius_m);
  }
  // The table's boxes, the mug's body and its handle.
  EXPECT_EQ(a.size(), scene.boxes.size() + 2);
  EXPECT_EQ(a.back().name, "mug_handle");
}

TEST(DrawWorldRobotTest, WithoutPerturbationOneDrawIsTheModelItself) {
  const collision::World scene = TableScene();
  const WorldDraw d = DrawWorldRobot(ReadFile(SHELLY_URDF), Options(0, 0, 7, &scene));
  EXPECT_EQ(d.draws, 1);
  EXPECT_EQ(d.seed, 7u);
  EXPECT_TRUE(d.refusals.empty());
  PerturbationOptions p;
  p.seed = 7;
  EXPECT_EQ(d.perturbation.urdf, PerturbUrdf(ReadFile(SHELLY_URDF), p).urdf);
  EXPECT_FALSE(HomeContact(d.perturbation.urdf, scene).first);
}

// Seed 2 at the sigma (50 mm / 0.26 rad per transform): PerturbUrdf's world has its
// arm in the body or the table at home (checked here from the text, the audit's rule), so it
// is redrawn; the world used is the first later draw that stands, named by its seed.
TEST(DrawWorldRobotTest, AWorldThatCollidesAtHomeIsRedrawnFromTheSeed) {
  const collision::World scene = TableScene();
  const std::string model = ReadFile(SHELLY_URDF);
  constexpr std::uint64_t kSeed = 2;
  PerturbationOptions first;
  first.sigma_t_m = 0.05;
  first.sigma_r_rad = 0.26;
  first.seed = kSeed;
  const auto contact = HomeContact(PerturbUrdf(model, first).urdf, scene);
  ASSERT_TRUE(contact.first) << "seed " << kSeed << " no longer collides at home";
  const WorldDraw d = DrawWorldRobot(model, Options(0.05, 0.26, kSeed, &scene));
  ASSERT_GE(d.draws, 2);
  ASSERT_EQ(static_cast<int>(d.refusals.size()), d.draws - 1);
  EXPECT_EQ(d.refusals.front(), contact.second);
  EXPECT_EQ(d.seed, RedrawSeed(kSeed, d.draws - 1));
  PerturbationOptions used = first;
  used.seed = d.seed;
  EXPECT_EQ(d.perturbation.urdf, PerturbUrdf(model, used).urdf);
  EXPECT_FALSE(HomeContact(d.perturbation.urdf, scene).first);
  // Every refused draw did collide at home.
  for (int k = 0; k + 1 < d.draws; ++k) {
    PerturbationOptions p = first;
    p.seed = RedrawSeed(kSeed, k);
    EXPECT_EQ(HomeContact(PerturbUrdf(model, p).urdf, scene).second, d.refusals[k]) << "draw " << k;
  }
  // Same seed, same world and the same draws.
  const WorldDraw again = DrawWorldRobot(model, Options(0.05, 0.26, kSeed, &scene));
  EXPECT_EQ(again.perturbation.urdf, d.perturbation.urdf);
  EXPECT_EQ(again.draws, d.draws);
  EXPECT_EQ(again.refusals, d.refusals);
}

// Over seeds 1-12 at the sigma: every world drawn stands at home, and it is the first
// draw of its seed sequence that does (no standing draw is skipped).
TEST(DrawWorldRobotTest, EveryWorldDrawnStandsAndIsTheFirstThatDoes) {
  const collision::World scene = TableScene();
  const std::string model = ReadFile(SHELLY_URDF);
  int draws = 0;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    const WorldDraw d = DrawWorldRobot(model, Options(0.05, 0.26, seed, &scene));
    draws += d.draws;
    EXPECT_FALSE(HomeContact(d.perturbation.urdf, scene).first) << "seed " << seed;
    for (const std::string& r : d.refusals) EXPECT_NE(r.find(" / "), std::string::npos) << r;
  }
  std::printf("sigma 50 mm / 0.26 rad, seeds 1-12: %d draws for 12 worlds\n", draws);
  EXPECT_GT(draws, 12);  // the sigma does put arms into the body or the table
}

TEST(DrawWorldRobotTest, AnObjectThroughTheHomeArmLeavesNoWorldToDraw) {
  // A box around the model's hand at home: no draw at sigma 0 (one is made), nor among 5 draws
  // at 3 mm / 0.01 rad, can stand.
  const ik::RobotModel model = Model();
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(model.home_configuration(), &X);
  collision::World scene;
  scene.AddBox("crate", Eigen::Vector3d(0.3, 0.3, 0.3),
               Eigen::Isometry3d(Eigen::Translation3d(X[model.link_index("grasp_frame")].translation())));
  try {
    DrawWorldRobot(ReadFile(SHELLY_URDF), Options(0, 0, 1, &scene), "shelly.urdf");
    FAIL() << "no throw";
  } catch (const BackendError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("shelly.urdf"), std::string::npos) << m;
    EXPECT_NE(m.find("in 1 draw(s)"), std::string::npos) << m;
    EXPECT_NE(m.find("crate"), std::string::npos) << m;
  }
  WorldDrawOptions o = Options(0.003, 0.01, 1, &scene);
  o.max_draws = 5;
  try {
    DrawWorldRobot(ReadFile(SHELLY_URDF), o);
    FAIL() << "no throw";
  } catch (const BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("in 5 draw(s)"), std::string::npos) << e.what();
  }
  o.max_draws = 0;
  EXPECT_THROW(DrawWorldRobot(ReadFile(SHELLY_URDF), o), BackendError);
}

}  // namespace
}  // namespace shelly::executor
