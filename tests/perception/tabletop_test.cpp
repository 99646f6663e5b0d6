// The fused, sanity-checked tabletop: the table refused when tilted or at an implausible
// height, objects as clusters with boxes, the cup test, the mug's handle; on synthetic points
// with known answers and on seeded simulated sequences (the renderer knows the truth).
#include "shelly/perception/tabletop.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <cstdio>

#include "shelly/ik/random.h"
#include "shelly/perception/self_filter.h"
#include "tabletop_sim.h"

namespace shelly::perception {
namespace {

constexpr double kDeg = M_PI / 180;

double AngleDiff(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)); }

// A level rectangle of points at height z (spacing s), centred at (cx, cy).
void AddPatch(double cx, double cy, double sx, double sy, double z, double s,
              std::vector<Eigen::Vector3d>* pts) {
  for (double x = -sx / 2; x <= sx / 2; x += s) {
    for (double y = -sy / 2; y <= sy / 2; y += s) pts->emplace_back(cx + x, cy + y, z);
  }
}

// The visible half (facing -x, the camera side) of a vertical cylinder's wall and its top,
// standing on z0, with Gaussian noise sigma.
void AddCylinder(const Eigen::Vector2d& c, double radius, double height, double z0, double sigma,
                 std::uint64_t seed, std::vector<Eigen::Vector3d>* pts) {
  ik::SplitMix64 rng(seed);
  auto gauss = [&] {
    const double u = std::max(1e-12, rng.Uniform01()), v = rng.Uniform01();
    return sigma * std::sqrt(-2 * std::log(u)) * std::cos(2 * M_PI * v);
  };
  for (double a = 0.5 * M_PI; a <= 1.5 * M_PI; a += 0.002 / radius) {
    for (double z = z0 + 0.002; z <= z0 + height; z += 0.002) {
      pts->emplace_back(c.x() + (radius + gauss()) * std::cos(a),
                        c.y() + (radius + gauss()) * std::sin(a), z);
    }
  }
  for (double x = -radius; x <= radius; x += 0.003) {
    for (double y = -radius; y <= radius; y += 0.003) {
      if (x * x + y * y < radius * radius)
        pts->emplace_back(c.x() + x, c.y() + y, z0 + height + gauss());
    }
  }
}

TEST(TabletopTest, PointFusionAveragesEachVoxelAndCountsWhatItSkips) {
  PointFusion fusion(0.01);
  fusion.Add({{0.001, 0.001, 0.001},
              {0.009, 0.009, 0.009},
              {0.015, 0, 0},
              {std::nan(""), 0, 0},
              {1e300, 0, 0}});
  fusion.Add({{0.017, 0.004, 0.002}});
  const auto p = fusion.Points();
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(fusion.voxels(), 2u);
  EXPECT_EQ(fusion.added(), 4);
  EXPECT_EQ(fusion.skipped(), 2);
  EXPECT_TRUE(p[0].isApprox(Eigen::Vector3d(0.005, 0.005, 0.005), 1e-12));  // voxel (0,0,0)
  EXPECT_TRUE(p[1].isApprox(Eigen::Vector3d(0.016, 0.002, 0.001), 1e-12));  // voxel (1,0,0)
  EXPECT_THROW(PointFusion(0), PerceptionError);
  EXPECT_THROW(PointFusion(0.2), PerceptionError);
  EXPECT_NO_THROW(PointFusion(1e-4));
  EXPECT_THROW(PointFusion(std::nan("")), PerceptionError);
}

// PointFusion's voxel table against an independent one (a std::map by voxel index, summed in
// the order the points came): the same points, bit for bit, over seeded sequences of several
// Adds with points on both sides of 0, on voxel faces, repeated voxels, the extreme admitted
// indices (+-1e6 voxels) and skipped points; enough voxels to make the table grow many times.
TEST(TabletopTest, PointFusionIsBitForBitTheMeanOfAMapInAddOrder) {
  for (const double voxel : {0.002, 0.01}) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      ik::SplitMix64 rng(seed);
      PointFusion fusion(voxel);
      std::map<std::array<int, 3>, std::pair<Eigen::Vector3d, int>> ref;
      long added = 0, skipped = 0;
      for (int add = 0; add < 4; ++add) {
        std::vector<Eigen::Vector3d> pts;
        for (int k = 0; k < 20000; ++k) {
          Eigen::Vector3d p(rng.Uniform01() - 0.5, rng.Uniform01() - 0.5, 0.3 * rng.Uniform01() - 0.1);
          if (k % 7 == 0) p = (p / voxel).array().round().matrix() * voxel;  // on voxel faces
          if (k % 11 == 0 && !pts.empty()) p = pts[k / 2];                    // a repeat
          if (k == 5) p = Eigen::Vector3d(1e6 * voxel, -1e6 * voxel, 0);      // the extremes
          if (k == 6) p = Eigen::Vector3d(std::nan(""), 0, 0);
          if (k == 8) p = Eigen::Vector3d(0, 2e6 * voxel, 0);                 // beyond: skipped
          pts.push_back(p);
        }
        fusion.Add(pts);
        for (const auto& p : pts) {
          if (!p.allFinite() || p.cwiseAbs().maxCoeff() > 1e6 * voxel) {
            ++skipped;
            continue;
          }
          const Eigen::Vector3i c = (p / voxel).array().floor().cast<int>();
          auto& [sum, count] = ref[{c.x(), c.y(), c.z()}];
          if (count == 0) sum.setZero();
          sum += p;
          ++count;
          ++added;
        }
      }
      const auto got = fusion.Points();
      ASSERT_EQ(got.size(), ref.size());
      EXPECT_EQ(fusion.voxels(), ref.size());
      EXPECT_EQ(fusion.added(), added);
      EXPECT_EQ(fusion.skipped(), skipped);
      size_t i = 0;
      for (const auto& [key, sc] : ref) {
        const Eigen::Vector3d want = sc.first / sc.second;
        ASSERT_EQ(got[i].x(), want.x()) << "voxel " << i << " seed " << seed;
        ASSERT_EQ(got[i].y(), want.y());
        ASSERT_EQ(got[i].z(), want.z());
        ++i;
      }
    }
  }
}

// Issue 8: a slanted face with more inliers than the level table was taken as the table.
TEST(TabletopTest, ASlantedFaceWithMoreInliersIsRefusedAndTheLevelTableTaken) {
  std::vector<Eigen::Vector3d> pts;
  AddPatch(0.55, -0.15, 0.4, 0.4, 0.75, 0.01, &pts);  // 41 x 41 points
  const int table_points = static_cast<int>(pts.size());
  // An 18 degree slanted face beside it with twice the points.
  const Eigen::AngleAxisd tilt(18 * kDeg, Eigen::Vector3d::UnitY());
  for (double x = -0.2; x <= 0.2; x += 0.007) {
    for (double y = -0.2; y <= 0.2; y += 0.007)
      pts.push_back(Eigen::Vector3d(0.6, 0.4, 0.9) + tilt * Eigen::Vector3d(x, y, 0));
  }
  ASSERT_GT(static_cast<int>(pts.size()) - table_points, 2 * table_points);
  const Tabletop t = DetectTabletop(pts);
  ASSERT_TRUE(t.table_found) << t.table_reason;
  EXPECT_NEAR(t.table_height_m, 0.75, 1e-9);
  EXPECT_NEAR(t.normal_W.z(), 1.0, 1e-9);
  EXPECT_EQ(t.table_inliers, table_points);
  ASSERT_TRUE(t.plane_refused);
  EXPECT_NEAR(t.refused_plane.tilt_rad, 18 * kDeg, 1e-6);
  EXPECT_GT(t.refused_plane.inliers, 2 * table_points);
  EXPECT_NE(t.refused_reason.find("18.0 deg from +z"), std::string::npos) << t.refused_reason;
  // Without the table: "no table", and the reason names the refused plane's tilt.
  const std::vector<Eigen::Vector3d> slanted(pts.begin() + table_points, pts.end());
  const Tabletop none = DetectTabletop(slanted);
  EXPECT_FALSE(none.table_found);
  EXPECT_FALSE(none.cup_found);
  EXPECT_NE(none.table_reason.find("18.0 deg from +z (at most 10.0)"), std::string::npos)
      << none.table_reason;
  // A plane within 10 degrees (8) is a table.
  std::vector<Eigen::Vector3d> gentle;
  const Eigen::AngleAxisd eight(8 * kDeg, Eigen::Vector3d::UnitX());
  for (const auto& p : std::vector<Eigen::Vector3d>(pts.begin(), pts.begin() + table_points))
    gentle.push_back(eight * (p - Eigen::Vector3d(0.55, -0.15, 0.75)) +
                     Eigen::Vector3d(0.55, -0.15, 0.75));
  const Tabletop g = DetectTabletop(gentle);
  ASSERT_TRUE(g.table_found) << g.table_reason;
  EXPECT_NEAR(std::acos(g.normal_W.z()), 8 * kDeg, 1e-6);
}

TEST(TabletopTest, AFloorOrAShelfIsNotATable) {
  for (const double z : {0.0, 0.3, 1.3}) {
    std::vector<Eigen::Vector3d> pts;
    AddPatch(0.8, 0, 1.0, 1.0, z, 0.01, &pts);
    const Tabletop t = DetectTabletop(pts);
    EXPECT_FALSE(t.table_found) << z;
    EXPECT_EQ(t.cup_reason, "no table");
    char want[64];
    std::snprintf(want, sizeof want, "its height %.3f m is outside [0.40, 1.20] m", z);
    EXPECT_NE(t.table_reason.find(want), std::string::npos) << t.table_reason;
  }
  // The floor with more points than the table: the table is taken, the floor refused.
  std::vector<Eigen::Vector3d> pts;
  AddPatch(0.8, 0, 1.6, 1.6, 0.0, 0.01, &pts);
  AddPatch(0.55, -0.15, 0.4, 0.4, 0.75, 0.01, &pts);
  const Tabletop t = DetectTabletop(pts);
  ASSERT_TRUE(t.table_found) << t.table_reason;
  EXPECT_NEAR(t.table_height_m, 0.75, 1e-9);
  ASSERT_TRUE(t.plane_refused);
  EXPECT_NEAR(t.refused_plane.height_m, 0.0, 1e-9);
}

// The objects: clusters with boxes; the cup test on known shapes.
TEST(TabletopTest, CupTestOnKnownShapes) {
  std::vector<Eigen::Vector3d> table;
  AddPatch(0.55, -0.15, 0.8, 0.8, 0.75, 0.004, &table);
  {  // A 4 cm mug-sized cylinder passes: centre, radius, height, box.
    std::vector<Eigen::Vector3d> pts = table;
    AddCylinder({0.5, 0.0}, 0.04, 0.10, 0.75, 0.0015, 1, &pts);
    const Tabletop t = DetectTabletop(pts);
    ASSERT_TRUE(t.cup_found) << t.cup_reason;
    EXPECT_LT((t.cup_center_W - Eigen::Vector3d(0.5, 0, 0.80)).norm(), 0.001);
    EXPECT_NEAR(t.cup_radius_m, 0.04, 0.001);
    EXPECT_NEAR(t.cup_height_m, 0.10, 0.001);
    EXPECT_LT(t.cup_rms_m, 0.002);
    EXPECT_NEAR(t.cup_coverage_rad, M_PI, 0.05);
    ASSERT_EQ(t.objects.size(), 1u);
    const TabletopObject& o = t.objects[0];
    EXPECT_NEAR(o.min_W.z(), 0.75, 1e-4);  // down to the table (the wall's foot is in the plane)
    EXPECT_NEAR(o.max_W.z(), 0.85, 0.005);
    EXPECT_NEAR(o.min_W.x(), 0.46, 0.005);
    EXPECT_NEAR(o.max_W.x(), 0.54, 0.005);  // the back half of the wall is not seen, the top is
    EXPECT_NEAR(o.min_W.y(), -0.04, 0.005);
    EXPECT_NEAR(o.max_W.y(), 0.04, 0.005);
    EXPECT_EQ(t.handle_status, HandleStatus::kNotSeen);  // a plain cylinder: no handle
    EXPECT_NE(t.handle_reason.find("points outside the wall"), std::string::npos);
  }
  struct Case {
    double radius, height;
    const char* reason;
  };
  for (const Case& c : {Case{0.31, 0.10, "radius 0.310 m outside [0.025, 0.060] m"},
                        Case{0.02, 0.10, "radius 0.020 m outside"},
                        Case{0.035, 0.20, "height 0.200 m outside [0.050, 0.150] m"},
                        Case{0.035, 0.03, "height 0.030 m outside"}}) {
    std::vector<Eigen::Vector3d> pts = table;
    AddCylinder({0.55, -0.1}, c.radius, c.height, 0.75, 0.001, 2, &pts);
    const Tabletop t = DetectTabletop(pts);
    EXPECT_FALSE(t.cup_found) << c.radius << " " << c.height;
    EXPECT_EQ(t.handle_status, HandleStatus::kNoCup);
    EXPECT_NE(t.cup_reason.find(c.reason), std::string::npos) << t.cup_reason;
    EXPECT_EQ(t.cup_reason.find("no object passes the cup test: object 0"), 0u) << t.cup_reason;
  }
  {  // A box's two faces are no cylinder; a quarter of a cylinder is not enough wall.
    std::vector<Eigen::Vector3d> pts = table;
    for (double s = -0.05; s <= 0.05; s += 0.003) {
      for (double z = 0.752; z <= 0.85; z += 0.003) {
        pts.emplace_back(0.5, s, z);
        pts.emplace_back(0.5 + 0.05 + s, -0.05, z);
      }
    }
    const Tabletop t = DetectTabletop(pts);
    EXPECT_FALSE(t.cup_found);
    ASSERT_EQ(t.objects.size(), 1u);
    EXPECT_FALSE(t.objects[0].cup_test.empty());  // a flat face: little of a circle, or a bad fit
    EXPECT_NE(t.cup_reason.find(t.objects[0].cup_test), std::string::npos) << t.cup_reason;
    std::vector<Eigen::Vector3d> q = table;
    std::vector<Eigen::Vector3d> half;
    AddCylinder({0.5, 0.0}, 0.04, 0.10, 0.75, 0.001, 3, &half);
    for (const auto& p : half) {  // 23 degrees of the wall (about -x), and the top
      if (p.z() > 0.8495 || AngleDiff(std::atan2(p.y(), p.x() - 0.5), M_PI) < 0.2) q.push_back(p);
    }
    const Tabletop u = DetectTabletop(q);
    EXPECT_FALSE(u.cup_found);
    EXPECT_NE(u.cup_reason.find("deg of its wall seen (at least 90)"), std::string::npos)
        << u.cup_reason;
  }
  {  // No table: no objects; nothing above the table: no object.
    EXPECT_FALSE(DetectTabletop({}).table_found);
    const Tabletop t = DetectTabletop(table);
    EXPECT_TRUE(t.table_found);
    EXPECT_TRUE(t.objects.empty());
    EXPECT_EQ(t.cup_reason.find("no object on the table"), 0u) << t.cup_reason;
  }
}

// Seen from above (a mug under the head), an object shows its top and hardly any wall: the
// cup test falls back on the circle of the top's outline. A disk with the top 8 mm of its wall
// (all within the rim band: no side wall to fit) is a cup, its circle the top's; its handle is
// found from that circle; a square top of the same size is not a cup (its outline is no
// circle), nor is a disk seen in part.
TEST(TabletopTest, AMugSeenFromAboveIsFittedOnItsTopsOutline) {
  std::vector<Eigen::Vector3d> table;
  AddPatch(0.55, -0.15, 0.8, 0.8, 0.75, 0.004, &table);
  const double r = 0.04, h = 0.10, z0 = 0.75;
  const Eigen::Vector2d c(0.30, -0.20);
  ik::SplitMix64 rng(11);
  auto noise = [&] { return 0.0015 * (rng.Uniform01() - 0.5); };
  auto top = [&](bool square, double max_angle, std::vector<Eigen::Vector3d>* pts) {
    for (double x = -r; x <= r; x += 0.002)
      for (double y = -r; y <= r; y += 0.002) {
        if (!square && x * x + y * y > r * r) continue;
        if (std::abs(std::atan2(y, x)) > max_angle) continue;
        pts->emplace_back(c.x() + x + noise(), c.y() + y + noise(), z0 + h + noise());
      }
  };
  {
    std::vector<Eigen::Vector3d> pts = table;
    top(false, M_PI, &pts);
    for (double a = 0.5 * M_PI; a <= 1.5 * M_PI; a += 0.002 / r)  // the wall's top 8 mm
      for (double z = z0 + h - 0.008; z < z0 + h; z += 0.002)
        pts.emplace_back(c.x() + r * std::cos(a) + noise(), c.y() + r * std::sin(a) + noise(), z);
    // The handle towards -x (the robot): its top bar from above and its outer bar's face.
    const double dir = M_PI;
    const Eigen::Vector2d u(std::cos(dir), std::sin(dir)), n(-u.y(), u.x());
    for (double t = 0; t <= 0.030; t += 0.002)
      for (double s2 = -0.006; s2 <= 0.006; s2 += 0.002) {
        const Eigen::Vector2d p = c + (r + t) * u + s2 * n;
        pts.emplace_back(p.x(), p.y(), z0 + h - 0.015);
      }
    for (double z = z0 + 0.02; z <= z0 + h - 0.015; z += 0.002)
      for (double s2 = -0.006; s2 <= 0.006; s2 += 0.002) {
        const Eigen::Vector2d p = c + (r + 0.030) * u + s2 * n;
        pts.emplace_back(p.x(), p.y(), z);
      }
    const Tabletop t = DetectTabletop(pts);
    ASSERT_TRUE(t.cup_found) << t.cup_reason;
    EXPECT_TRUE(t.cup_fit_on_top);
    EXPECT_TRUE(t.objects.at(static_cast<size_t>(t.cup_object)).fit_on_top);
    EXPECT_LT((t.cup_center_W.head<2>() - c).norm(), 0.001);
    EXPECT_NEAR(t.cup_radius_m, r, 0.0015);
    EXPECT_NEAR(t.cup_height_m, h, 0.001);
    EXPECT_GT(t.cup_coverage_rad, 1.8 * M_PI);
    EXPECT_LT(t.cup_rms_m, 0.002);
    ASSERT_EQ(t.handle_status, HandleStatus::kFound) << t.handle_reason;
    EXPECT_LT(AngleDiff(t.handle_direction_rad, dir), 3 * kDeg);
  }
  {  // The same top, square: no circle (its outline's points within 3 mm of the best circle
     // leave gaps at the corners, measured 312 deg).
    std::vector<Eigen::Vector3d> pts = table;
    top(true, M_PI, &pts);
    const Tabletop t = DetectTabletop(pts);
    EXPECT_FALSE(t.cup_found);
    EXPECT_NE(t.cup_reason.find("too few side-wall points to fit a cylinder; its top's outline: "),
              std::string::npos)
        << t.cup_reason;
  }
  {  // Three quarters of the disk: too little of the outline.
    std::vector<Eigen::Vector3d> pts = table;
    top(false, 0.75 * M_PI, &pts);
    const Tabletop t = DetectTabletop(pts);
    EXPECT_FALSE(t.cup_found);
    EXPECT_NE(t.cup_reason.find("its top's outline: 2"), std::string::npos) << t.cup_reason;
    EXPECT_NE(t.cup_reason.find("deg of it seen (at least 324)"), std::string::npos)
        << t.cup_reason;
  }
}

// Two cup-shaped objects: both pass, the better fit (lower RMS) is the cup; objects come
// largest first; a cluster below min_cluster_points is counted, not an object.
TEST(TabletopTest, TheBestFittingCylinderIsTheCupAndSmallClustersAreCounted) {
  std::vector<Eigen::Vector3d> pts;
  AddPatch(0.55, -0.15, 0.8, 0.8, 0.75, 0.004, &pts);
  AddCylinder({0.45, 0.10}, 0.05, 0.12, 0.75, 0.0020, 4, &pts);  // larger, noisier
  AddCylinder({0.50, -0.15}, 0.03, 0.08, 0.75, 0.0005, 5, &pts);
  for (int k = 0; k < 50; ++k) pts.emplace_back(0.7, -0.4 + 0.0002 * k, 0.80);  // a speck
  const Tabletop t = DetectTabletop(pts);
  ASSERT_TRUE(t.cup_found) << t.cup_reason;
  ASSERT_EQ(t.objects.size(), 2u);
  EXPECT_GT(t.objects[0].points, t.objects[1].points);
  EXPECT_NEAR(t.objects[0].radius_m, 0.05, 0.002);
  EXPECT_TRUE(t.objects[0].is_cup_shaped && t.objects[1].is_cup_shaped);
  EXPECT_EQ(t.cup_candidates, 2);
  EXPECT_EQ(t.cup_object, 1);
  EXPECT_LT(t.objects[1].rms_m, t.objects[0].rms_m);
  EXPECT_NEAR(t.cup_radius_m, 0.03, 0.001);
  EXPECT_LT((t.cup_center_W.head<2>() - Eigen::Vector2d(0.50, -0.15)).norm(), 0.001);
  EXPECT_EQ(t.small_clusters, 1);
  EXPECT_EQ(t.small_cluster_points, 50);
}

// The header: "Every expected failure is a status with a reason in the result, never an
// exception." Hostile clouds: none, one point, all NaN, all at +-1e308, and the scene above
// with NaN, infinite and +-1e308 points mixed in (far beyond any cell index the clustering
// grid can hold). Each is a result (no table, or the same cup as without the bad points), never
// an exception or a crash.
TEST(TabletopTest, HostileCloudsAreStatusesNeverExceptions) {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  std::vector<std::vector<Eigen::Vector3d>> bad = {
      {},
      {{0.5, 0, 0.7}},
      std::vector<Eigen::Vector3d>(5000, Eigen::Vector3d(nan, nan, nan)),
      std::vector<Eigen::Vector3d>(5000, Eigen::Vector3d(1e308, -1e308, 1e308)),
  };
  for (const auto& pts : bad) {
    Tabletop t;
    ASSERT_NO_THROW(t = DetectTabletop(pts)) << pts.size() << " points";
    EXPECT_FALSE(t.table_found) << pts.size();
    EXPECT_FALSE(t.table_reason.empty());
    EXPECT_FALSE(t.cup_found);
  }
  std::vector<Eigen::Vector3d> clean;
  AddPatch(0.55, -0.15, 0.8, 0.8, 0.75, 0.004, &clean);
  AddCylinder({0.50, -0.15}, 0.03, 0.08, 0.75, 0.0005, 5, &clean);
  const Tabletop want = DetectTabletop(clean);
  ASSERT_TRUE(want.cup_found) << want.cup_reason;
  std::vector<Eigen::Vector3d> mixed = clean;
  const std::vector<Eigen::Vector3d> junk = {
      {nan, 0, 0.8}, {0.5, inf, 0.8}, {0.5, 0, -inf}, {1e308, 0, 0.8}, {0.5, -1e308, 0.8},
      {0.5, -0.15, 1e308}, {0.5, -0.15, -1e308}, {-1e308, -1e308, -1e308},
      // On the table's plane (a RANSAC inlier) far out, and above the plane there.
      {1e308, 0, 0.75}, {-1e308, 0, 0.75}, {1e308, 0, 0.80}, {0, 1e15, 0.75}, {0, 1e15, 0.80}};
  for (size_t k = 0; k < junk.size(); ++k)
    mixed.insert(mixed.begin() + static_cast<long>(k * mixed.size() / junk.size()), junk[k]);
  Tabletop got;
  ASSERT_NO_THROW(got = DetectTabletop(mixed));
  EXPECT_TRUE(got.table_found) << got.table_reason;
  ASSERT_TRUE(got.cup_found) << got.cup_reason;
  EXPECT_NEAR(got.cup_radius_m, want.cup_radius_m, 1e-3);
  EXPECT_LT((got.cup_center_W - want.cup_center_W).norm(), 1e-3);
}

// A noise-free mug with a handle of the simulator's geometry, handle towards the camera side
// and to its flank: the direction and the grasp point are known.
TEST(TabletopTest, HandleDirectionAndGraspPointOnSyntheticPoints) {
  std::vector<Eigen::Vector3d> table;
  AddPatch(0.55, -0.15, 0.8, 0.8, 0.75, 0.004, &table);
  const double r = 0.04, h = 0.10, z0 = 0.75;
  const Eigen::Vector2d c(0.5, 0.0);
  for (const double dir_deg : {180.0, 150.0, 120.0, -130.0}) {
    std::vector<Eigen::Vector3d> pts = table;
    AddCylinder(c, r, h, z0, 0.0, 1, &pts);
    // The handle's faces as points: its flank (both sides), top and outer faces, in its frame
    // (x out of the wall, y across, z up), then turned to dir.
    const double d = dir_deg * kDeg;
    const Eigen::Matrix2d R = Eigen::Rotation2Dd(d).toRotationMatrix();
    const double z_lo = z0 + bench::kHandleBottomAboveBaseM,
                 z_hi = z0 + h - bench::kHandleTopBelowRimM;
    const double b = bench::kHandleBarM, x1 = r + bench::kHandleReachM;
    auto add = [&](double x, double y, double z) {
      const Eigen::Vector2d p = c + R * Eigen::Vector2d(x, y);
      pts.emplace_back(p.x(), p.y(), z);
    };
    for (double x = r; x <= x1; x += 0.002) {
      for (double z = z_lo; z <= z_hi; z += 0.002) {
        const bool bar = z < z_lo + b || z > z_hi - b || x > x1 - b;
        if (bar) add(x, b / 2, z), add(x, -b / 2, z);
      }
      for (double y = -b / 2; y <= b / 2; y += 0.002) add(x, y, z_hi);
    }
    for (double y = -b / 2; y <= b / 2; y += 0.002) {
      for (double z = z_lo; z <= z_hi; z += 0.002) add(x1, y, z);
    }
    const Tabletop t = DetectTabletop(pts);
    ASSERT_TRUE(t.cup_found) << t.cup_reason;
    EXPECT_LT((t.cup_center_W - Eigen::Vector3d(0.5, 0, 0.80)).norm(), 0.001);
    ASSERT_EQ(t.handle_status, HandleStatus::kFound) << t.handle_reason;
    EXPECT_LT(AngleDiff(t.handle_direction_rad, d), 0.5 * kDeg) << dir_deg;
    const Eigen::Vector2d g = c + R * Eigen::Vector2d(r + 0.5 * bench::kHandleReachM, 0);
    const Eigen::Vector3d grasp(g.x(), g.y(), 0.5 * (z_lo + z_hi));
    EXPECT_LT((t.handle_grasp_point_W - grasp).norm(), 0.004) << dir_deg;
  }
}

// Seeded simulated sequences (3 head poses of one scene, the mug 0.5-1.0 m away), fused.
class SimTabletopTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new ik::RobotModel(ik::RobotModel::FromUrdfFile(SHELLY_URDF));
    sim_ = new bench::TabletopSimulator(*model_);
    filter_ = new SelfFilter(*model_);
  }
  static void TearDownTestSuite() {
    delete filter_;
    delete sim_;
    delete model_;
  }
  static Tabletop Detect(const std::vector<bench::SimFrame>& frames) {
    PointFusion fusion;
    for (const auto& f : frames) {
      const cv::Mat out =
          filter_->Apply(f.frame.depth_m, f.frame.intrinsics, f.frame.X_WC, f.q_model);
      fusion.Add(DepthToPoints(out, f.frame.intrinsics, f.frame.X_WC));
    }
    return DetectTabletop(fusion.Points());
  }
  // The handle faces away from every camera of the sequence (more than 90 degrees, in the
  // horizontal plane, from the direction to the camera).
  static bool FacesAway(const std::vector<bench::SimFrame>& frames) {
    for (const auto& f : frames) {
      const Eigen::Vector3d to_cam = f.frame.X_WC.translation() - f.cup_center_W;
      if (AngleDiff(std::atan2(to_cam.y(), to_cam.x()), f.handle_direction_rad) < 0.5 * M_PI)
        return false;
    }
    return true;
  }
  static ik::RobotModel* model_;
  static bench::TabletopSimulator* sim_;
  static SelfFilter* filter_;
};
ik::RobotModel* SimTabletopTest::model_ = nullptr;
bench::TabletopSimulator* SimTabletopTest::sim_ = nullptr;
SelfFilter* SimTabletopTest::filter_ = nullptr;

TEST_F(SimTabletopTest, SequenceIsOneSceneFromSeveralHeadPoses) {
  bench::SimOptions o;
  o.seed = 40;
  const auto seq = sim_->MakeSequence(o, 2);
  ASSERT_EQ(seq.size(), 2u);
  EXPECT_EQ(seq[0].cup_center_W, seq[1].cup_center_W);
  EXPECT_EQ(seq[0].handle_direction_rad, seq[1].handle_direction_rad);
  EXPECT_GT(
      (seq[0].frame.X_WC.translation() - seq[1].frame.X_WC.translation()).norm() +
          Eigen::AngleAxisd(seq[0].frame.X_WC.linear().transpose() * seq[1].frame.X_WC.linear())
              .angle(),
      1e-3);
  for (const auto& f : seq) {
    const Eigen::Vector2d px = f.frame.intrinsics.Project(f.frame.X_WC.inverse() * f.cup_center_W);
    EXPECT_GT(std::min(px.x(), px.y()), 60);
    EXPECT_LT(px.x(), f.frame.intrinsics.width - 60);
    EXPECT_LT(px.y(), f.frame.intrinsics.height - 60);
    EXPECT_GT(f.cup_distance_m, 0.5);
    EXPECT_LT(f.cup_distance_m, 1.0);
    EXPECT_NEAR((f.frame.X_WC.translation() - f.cup_center_W).norm(), f.cup_distance_m, 1e-12);
  }
  bench::SimOptions one = o;
  one.seed = 41;
  one.scene_seed = 40;
  EXPECT_EQ(cv::norm(sim_->Make(one).frame.depth_m, seq[1].frame.depth_m, cv::NORM_INF), 0.0);
  // The grasp point truth: the handle's loop centre, 15 mm out of the wall.
  const auto& f = seq[0];
  const Eigen::Vector3d d = f.handle_grasp_point_W - f.cup_center_W;
  EXPECT_NEAR(d.head<2>().norm(), f.cup_radius_m + 0.015, 1e-12);
  EXPECT_NEAR(std::atan2(d.y(), d.x()), f.handle_direction_rad, 1e-12);
  EXPECT_THROW(sim_->MakeSequence(o, 0), std::invalid_argument);
  // The handle's mesh: three boxes, 12 mm bars from 4 mm inside the wall to 30 mm out.
  const collision::TriangleMesh h = bench::HandleMesh(0.04, 0.10);
  EXPECT_EQ(h.triangles.size(), 36u);
  Eigen::Vector3d lo = h.vertices[0], hi = h.vertices[0];
  for (const auto& v : h.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  EXPECT_TRUE(lo.isApprox(Eigen::Vector3d(0.036, -0.006, -0.03), 1e-12)) << lo.transpose();
  EXPECT_TRUE(hi.isApprox(Eigen::Vector3d(0.070, 0.006, 0.035), 1e-12)) << hi.transpose();
}

TEST_F(SimTabletopTest, FusedSequencesCupWithin3mmHandleWithin5Degrees) {
  int found = 0, not_seen = 0;
  double worst_centre = 0, worst_dir = 0, worst_grasp = 0;
  for (std::uint64_t seed = 100; seed < 110; ++seed) {
    bench::SimOptions o;
    o.seed = seed * 10;
    const auto seq = sim_->MakeSequence(o, 2);
    const Tabletop t = Detect(seq);
    const bench::SimFrame& f = seq[0];
    ASSERT_TRUE(t.table_found) << seed << ": " << t.table_reason;
    EXPECT_NEAR(t.table_height_m, 0.75, 0.002);
    ASSERT_TRUE(t.cup_found) << seed << ": " << t.cup_reason;
    const double e = (t.cup_center_W - f.cup_center_W).norm();
    worst_centre = std::max(worst_centre, e);
    EXPECT_LT(e, 0.003) << seed;
    EXPECT_NEAR(t.cup_radius_m, f.cup_radius_m, 0.003) << seed;
    if (t.handle_status == HandleStatus::kFound) {
      ++found;
      const double de = AngleDiff(t.handle_direction_rad, f.handle_direction_rad);
      worst_dir = std::max(worst_dir, de);
      EXPECT_LT(de, 5 * kDeg) << seed;
      const double ge = (t.handle_grasp_point_W - f.handle_grasp_point_W).norm();
      worst_grasp = std::max(worst_grasp, ge);
      EXPECT_LT(ge, 0.008) << seed;
    } else {
      ++not_seen;
      EXPECT_EQ(t.handle_status, HandleStatus::kNotSeen);
      EXPECT_FALSE(t.handle_reason.empty());
      EXPECT_TRUE(FacesAway(seq)) << seed << ": " << t.handle_reason;
    }
  }
  std::printf(
      "fused pairs: handle found %d, not seen %d; worst centre %.2f mm, direction %.2f "
      "deg, grasp point %.2f mm\n",
      found, not_seen, worst_centre * 1e3, worst_dir / kDeg, worst_grasp * 1e3);
  EXPECT_GE(found, 8);
}

// The nearest and farthest the head camera sees a mug on this table (the camera is 0.65 m
// above the mug's centre: 0.5 m is out of reach): the same goals.
TEST_F(SimTabletopTest, NearAndFarMugs) {
  int found = 0;
  for (const double x : {0.34, 0.78}) {
    for (std::uint64_t seed = 300; seed < 303; ++seed) {
      bench::SimOptions o;
      o.seed = seed;
      o.mug_xy = Eigen::Vector2d(x, 0.05);
      o.handle_direction_rad =
          -M_PI + 0.7 * static_cast<double>(seed - 300);  // to the camera, or to its side
      const auto seq = sim_->MakeSequence(o, 2);
      const bench::SimFrame& f = seq[0];
      EXPECT_NEAR(f.cup_distance_m, x < 0.5 ? 0.70 : 0.96, 0.03);
      const Tabletop t = Detect(seq);
      ASSERT_TRUE(t.cup_found) << x << " " << seed << ": " << t.cup_reason;
      EXPECT_LT((t.cup_center_W - f.cup_center_W).norm(), 0.003) << x << " " << seed;
      if (t.handle_status == HandleStatus::kFound) {
        ++found;
        EXPECT_LT(AngleDiff(t.handle_direction_rad, f.handle_direction_rad), 5 * kDeg)
            << x << " " << seed;
      } else {
        EXPECT_TRUE(FacesAway(seq)) << x << " " << seed << ": " << t.handle_reason;
      }
    }
  }
  EXPECT_GE(found, 4);
}

TEST_F(SimTabletopTest, HandleHiddenIsNotSeenNotAWrongDirection) {
  bench::SimOptions o;
  o.seed = 7;
  auto f = sim_->Make(o);
  f.frame.depth_m.setTo(0, f.label == bench::kHandleLabel);
  const Tabletop t = Detect({f});
  ASSERT_TRUE(t.cup_found) << t.cup_reason;
  EXPECT_EQ(t.handle_status, HandleStatus::kNotSeen);
  EXPECT_NE(t.handle_reason.find("points outside the wall (at least 30)"), std::string::npos)
      << t.handle_reason;
  // Turned away from the camera: not seen, or seen right.
  for (const double away : {0.0, 0.4, -0.4}) {
    bench::SimOptions a = o;
    const Eigen::Vector3d to_cam = f.frame.X_WC.translation() - f.cup_center_W;
    a.handle_direction_rad = std::atan2(-to_cam.y(), -to_cam.x()) + away;
    const auto g = sim_->Make(a);
    const Tabletop u = Detect({g});
    ASSERT_TRUE(u.cup_found) << u.cup_reason;
    if (u.handle_status == HandleStatus::kFound) {
      EXPECT_LT(AngleDiff(u.handle_direction_rad, g.handle_direction_rad), 5 * kDeg) << away;
    } else {
      EXPECT_EQ(u.handle_status, HandleStatus::kNotSeen);
    }
  }
}

TEST_F(SimTabletopTest, ClutterTheMugIsFoundNeverTheBoxOrTheBottle) {
  int mugs = 0;
  for (std::uint64_t seed = 200; seed < 210; ++seed) {
    bench::SimOptions o;
    o.seed = seed;
    o.scene = bench::SimScene::kClutter;
    const bench::SimFrame f = sim_->Make(o);
    ASSERT_EQ(f.clutter.size(), 2u);
    const auto& box = f.clutter[0];
    const auto& bottle = f.clutter[1];
    ASSERT_EQ(box.kind, "box");
    ASSERT_EQ(bottle.kind, "bottle");
    EXPECT_GE(bottle.size.x(), 0.06);
    EXPECT_LE(bottle.size.x(), 0.08);
    EXPECT_GE(bottle.size.z(), 0.18);
    EXPECT_LE(bottle.size.z(), 0.25);
    const double mug_r = f.cup_radius_m + bench::kHandleReachM;
    const double box_r = 0.5 * box.size.head<2>().norm(), bottle_r = 0.5 * bottle.size.x();
    const Eigen::Vector2d pm = f.cup_center_W.head<2>(), pb = box.X_WO.translation().head<2>(),
                          pc = bottle.X_WO.translation().head<2>();
    EXPECT_GT((pb - pm).norm(), box_r + mug_r + 0.035);
    EXPECT_GT((pc - pm).norm(), bottle_r + mug_r + 0.035);
    EXPECT_GT((pb - pc).norm(), box_r + bottle_r + 0.035);
    const Tabletop t = Detect({f});
    ASSERT_TRUE(t.table_found) << t.table_reason;
    for (const auto& obj : t.objects) {
      if (!obj.is_cup_shaped) continue;
      EXPECT_LT((obj.axis_W - f.cup_center_W).head<2>().norm(), 0.003) << seed;
    }
    // The box and the bottle are objects of their own, refused by the cup test.
    for (const auto& truth : f.clutter) {
      int matched = 0;
      for (const auto& obj : t.objects) {
        const Eigen::Vector3d c = 0.5 * (obj.min_W + obj.max_W);
        if ((c - truth.X_WO.translation()).head<2>().norm() < 0.06) {
          ++matched;
          EXPECT_FALSE(obj.is_cup_shaped) << seed << " " << truth.kind;
          EXPECT_FALSE(obj.cup_test.empty());
          if (truth.kind == "bottle" && obj.coverage_rad >= 0.5 * M_PI) {
            EXPECT_NE(obj.cup_test.find("height"), std::string::npos) << obj.cup_test;
          }
        }
      }
      EXPECT_EQ(matched, 1) << seed << " " << truth.kind;
    }
    if (t.cup_found) {
      ++mugs;
      EXPECT_LT((t.cup_center_W - f.cup_center_W).norm(), 0.003) << seed;
    }
  }
  EXPECT_EQ(mugs, 10);
}

// A mug whose handle is turned away from the head, fused from views whose believed camera poses
// are off by different errors (the head chain's miscalibration changes with its pose: bench
// seed 3 task 16's fused wall lay up to 11 mm outside the fitted circle all round its seen
// side): the direction the look gives (the handle's, or the seen points' when it is not
// found) is the handle's, never the smeared wall's. Each view's believed camera is off by
// 4 mm / 0.2 deg in its own seeded direction (PerturbBelief). Before the direction counted
// the points that reach a handle's reach first (DensestOutside), seeds 506 and 507 gave
// -173 / -172 deg (the smear, the truth -13 / 37 deg).
TEST_F(SimTabletopTest, ASmearedWallDoesNotPullTheHandlesDirection) {
  int with_direction = 0;
  double worst = 0;
  for (std::uint64_t seed = 500; seed < 508; ++seed) {
    bench::SimOptions o;
    o.seed = seed;
    o.handle_direction_rad = 0;  // placeholder, set from the first view's camera below
    const bench::SimFrame f0 = sim_->Make(o);
    const Eigen::Vector3d to_cam = f0.frame.X_WC.translation() - f0.cup_center_W;
    // Away from the camera, 25 deg off the far side's middle (as task 16's: -53 vs -29 deg).
    o.handle_direction_rad = std::remainder(std::atan2(-to_cam.y(), -to_cam.x()) +
                                                (seed % 2 ? 25 : -25) * kDeg, 2 * M_PI);
    const auto seq = sim_->MakeSequence(o, 3);
    PointFusion fusion;
    for (size_t k = 0; k < seq.size(); ++k) {
      bench::BeliefError e;
      e.seed = seed * 7 + k;
      e.joint_rad = 0;
      e.camera_offset_m = 0.004;
      e.camera_offset_rad = 0.2 * kDeg;
      const bench::Belief b = bench::PerturbBelief(*model_, seq[k], e);
      const cv::Mat out = filter_->Apply(seq[k].frame.depth_m, seq[k].frame.intrinsics,
                                         seq[k].frame.X_WC, seq[k].q_model);
      fusion.Add(DepthToPoints(out, seq[k].frame.intrinsics, b.X_WC));
    }
    const Tabletop t = DetectTabletop(fusion.Points());
    if (!t.cup_found) continue;  // the smear can fail the cup test (seeds 503, 506)
    const double dir = t.handle_status == HandleStatus::kFound ? t.handle_direction_rad
                                                              : t.handle_seen_direction_rad;
    if (!std::isfinite(dir)) continue;
    ++with_direction;
    const double e = AngleDiff(dir, seq[0].handle_direction_rad);
    worst = std::max(worst, e);
    EXPECT_LT(e, 5 * kDeg) << seed << ": " << ToString(t.handle_status) << " " << t.handle_reason;
  }
  std::printf("%d of 8 with a direction, worst %.1f deg\n", with_direction, worst / kDeg);
  EXPECT_GE(with_direction, 6);
}

}  // namespace
}  // namespace shelly::perception
