// The look's guard for a mug the planning world cannot hold (grasp_task.cpp, the look: "a cup
// too short for the handle model's bars is perception_failed, not a throw from AddMugToWorld").
// The guard is ValidateMug on the mug the runner builds from perception's tabletop, the same
// check AddMugToWorld throws on; these tests hold it to the premise that made it needed (the cup
// test admits cups that leave no room for the handle's outer bar) and to AddMugToWorld.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "shelly/collision/world.h"
#include "shelly/executor/grasp_candidates.h"
#include "shelly/perception/mug.h"
#include "shelly/perception/tabletop.h"

namespace shelly::executor {
namespace {

perception::Tabletop CupOfHeight(double height_m) {
  perception::Tabletop t;
  t.cup_found = true;
  t.cup_center_W = Eigen::Vector3d(0.5, -0.3, 0.7 + 0.5 * height_m);
  t.cup_radius_m = 0.04;
  t.cup_height_m = height_m;
  t.handle_status = perception::HandleStatus::kFound;
  t.handle_direction_rad = 1.0;
  t.handle_grasp_point_W = t.cup_center_W + Eigen::Vector3d(0.0, 0.06, 0.0);
  return t;
}

// Every height the cup test admits, in 0.5 mm steps from its least (0.05 m) to 0.07 m: ValidateMug
// refuses exactly those AddMugToWorld throws on, those are the heights that leave no room for the
// outer bar (perception's handle model: 15 + 20 mm + 2 x 12 mm = 0.059 m), and some admitted
// heights are among them (the guard is needed).
TEST(MugGuard, RefusesExactlyTheAdmittedCupsAddMugToWorldThrowsOn) {
  const perception::TabletopOptions admitted;
  const double bars_m = perception::kHandleTopBelowRimM + perception::kHandleBottomAboveBaseM +
                        2 * perception::kHandleBarM;
  int refused = 0, accepted = 0;
  for (int k = 0; k <= 40; ++k) {
    const double h = admitted.min_cup_height_m + 0.0005 * k;
    const PerceivedMug mug = PerceivedMug::FromTabletop(CupOfHeight(h));
    const std::string bad = ValidateMug(mug);
    bool threw = false;
    collision::World world;
    try {
      AddMugToWorld(mug, &world);
    } catch (const std::invalid_argument& e) {
      threw = true;
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
    EXPECT_EQ(threw, !bad.empty()) << "height " << h << ": " << bad;
    const bool room = h - perception::kHandleTopBelowRimM - perception::kHandleBottomAboveBaseM >
                      2 * perception::kHandleBarM;
    EXPECT_EQ(bad.empty(), room) << "height " << h;
    if (h > bars_m + 1e-9) {
      EXPECT_TRUE(room) << h;
    }
    if (h < bars_m - 1e-9) {
      EXPECT_FALSE(room) << h;
    }
    if (!bad.empty()) {
      EXPECT_NE(bad.find("no room for the handle's outer bar"), std::string::npos) << bad;
      ++refused;
    } else {
      ++accepted;
    }
  }
  EXPECT_GT(refused, 0) << "the cup test admits no cup too short for the handle: the guard is moot";
  EXPECT_GT(accepted, 0);
}

// The runner's mug and the world's handle model are one model: PerceivedMug's defaults are
// perception's constants (a drift between them would move the guard off AddMugToWorld's check).
TEST(MugGuard, PerceivedMugDefaultsArePerceptionsHandleModel) {
  const PerceivedMug m;
  EXPECT_EQ(m.handle_bar_m, perception::kHandleBarM);
  EXPECT_EQ(m.handle_reach_m, perception::kHandleReachM);
  EXPECT_EQ(m.handle_top_below_rim_m, perception::kHandleTopBelowRimM);
  EXPECT_EQ(m.handle_bottom_above_base_m, perception::kHandleBottomAboveBaseM);
}

}  // namespace
}  // namespace shelly::executor
