// The sphere pre-check (CheckerOptions::sphere_precheck, sphere_precheck.h): its bounding
// volumes contain what they claim to (every mesh vertex and sampled surface point inside the
// spheres, padding included; triangle-box trees and the OctoMap distance field never above the
// true distance), and the pre-checked Check answers exactly as CheckExhaustive over more than
// 100 000 seeded states, near-contact ones included.
#include "shelly/collision/sphere_precheck.h"
#include "shelly/collision/triangle_pieces.h"

#include <fcl/geometry/shape/box.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <limits>

#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

using bench::Representation;

// Inside the union of `spheres` each grown by `pad`?
bool InsideSome(const std::vector<BoundingSphere>& spheres, const Eigen::Vector3d& p, double pad) {
  for (const auto& s : spheres) {
    if ((p - s.center).norm() <= s.radius + pad) return true;
  }
  return false;
}

// A uniformly distributed point of the triangle.
Eigen::Vector3d PointOn(const TriangleMesh& m, const Eigen::Vector3i& t, test::Rng* rng) {
  double u = rng->Uniform(0, 1), v = rng->Uniform(0, 1);
  if (u + v > 1) {
    u = 1 - u;
    v = 1 - v;
  }
  const Eigen::Vector3d a = m.vertices[t[0]];
  return a + u * (m.vertices[t[1]] - a) + v * (m.vertices[t[2]] - a);
}

TEST(SphereCoverTest, EveryVertexAndSurfacePointOfEveryShellyMeshIsInsideItsSpheresPadded) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotGeometry geometry = RobotGeometry::Load(model);
  test::Rng rng(11);
  int meshes = 0;
  long points = 0;
  double loosest = 0.0;  // the largest sphere radius over the body's own bounding radius
  for (const RobotBody& body : geometry.bodies()) {
    const ik::Link& link = model.link(body.link);
    const int k = body.name.find('#') == std::string::npos
                      ? 0
                      : std::stoi(body.name.substr(body.name.find('#') + 1));
    const ik::MeshRef& ref = link.collision_meshes[k];
    const TriangleMesh mesh = LoadMesh(ref.path, ref.scale);
    const SphereCover& cover = body.spheres_L;
    ASSERT_FALSE(cover.spheres.empty()) << body.name;
    EXPECT_LE(cover.spheres.size(), 12u) << body.name;
    ++meshes;
    for (const double pad : {0.0, 0.01, 0.03}) {
      for (const auto& v : mesh.vertices) {
        const Eigen::Vector3d p_L = ref.X_LG * v;
        ASSERT_TRUE(InsideSome(cover.spheres, p_L, 0.0)) << body.name << " vertex";
        ASSERT_LE((p_L - cover.bound.center).norm(), cover.bound.radius) << body.name;
        // A point of the padding around the vertex.
        const Eigen::Vector3d q_L = p_L + pad * rng.UnitVector();
        ASSERT_TRUE(InsideSome(cover.spheres, q_L, pad)) << body.name << " padded vertex";
        ++points;
      }
      for (int s = 0; s < 3000; ++s) {
        const Eigen::Vector3i& t = mesh.triangles[rng.Next() % mesh.triangles.size()];
        const Eigen::Vector3d p_L = ref.X_LG * PointOn(mesh, t, &rng) + pad * rng.UnitVector();
        ASSERT_TRUE(InsideSome(cover.spheres, p_L, pad)) << body.name << " surface, pad " << pad;
        ASSERT_LE((p_L - cover.bound.center).norm(), cover.bound.radius + pad) << body.name;
        ++points;
      }
    }
    for (const auto& s : cover.spheres) loosest = std::max(loosest, s.radius / cover.bound.radius);
  }
  EXPECT_EQ(meshes, 23);  // 22 and the second tag plate
  EXPECT_LT(loosest, 1.0 + 1e-9);  // no leaf sphere is larger than the body's bound
  RecordProperty("points", std::to_string(points));
}

TEST(SphereCoverTest, ALargeTriangleIsCutSoThatItsSurfaceStaysInsideTheUnion) {
  // One 1 m triangle: its three vertices alone would fit three tiny spheres; the cover must
  // hold every point in between.
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0.2}};
  m.triangles = {{0, 1, 2}};
  const SphereCover cover = CoverSurface(m, 12, 0.01);
  EXPECT_EQ(cover.spheres.size(), 12u);
  test::Rng rng(3);
  for (int s = 0; s < 20000; ++s)
    ASSERT_TRUE(InsideSome(cover.spheres, PointOn(m, m.triangles[0], &rng), 0.0));
  // The edges and corners exactly.
  for (int s = 0; s <= 1000; ++s) {
    const double t = s / 1000.0;
    for (const auto& [a, b] : {std::pair{0, 1}, std::pair{1, 2}, std::pair{2, 0}}) {
      ASSERT_TRUE(InsideSome(cover.spheres, m.vertices[a] + t * (m.vertices[b] - m.vertices[a]), 0.0));
    }
  }
  EXPECT_THROW(CoverSurface(TriangleMesh{}), CollisionError);
  EXPECT_THROW(CoverSurface(m, 0), CollisionError);
  EXPECT_THROW(CoverSurface(m, 4, 0.0), CollisionError);
}

// CutTriangle, CoverSurface's pieces (sphere_precheck.h "the pieces tile it exactly"): n^2
// pieces, each inside the triangle (barycentric coordinates in [0, 1] to rounding), their areas
// summing to its area (so no two overlap but on a null set), every sampled point of it in one;
// edges at most piece_edge_m up to 256 piece_edge_m, longest / 256 beyond (the 3 m triangle).
TEST(SphereCoverTest, CutTriangleTilesTheTriangleExactly) {
  test::Rng rng(7);
  for (int k = 0; k < 40; ++k) {
    const double scale = k == 0 ? 3.0 : k == 1 ? 0.004 : rng.Uniform(0.005, 0.15);
    Eigen::Vector3d v[3];
    for (auto& x : v) x = scale * Eigen::Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    if (k == 0) {
      v[0] = {0, 0, 0};
      v[1] = {3, 0, 0};
      v[2] = {0, 2, 0.5};
    }
    const double edge = 0.01;
    std::vector<std::array<Eigen::Vector3d, 3>> pieces;
    CutTriangle(v[0], v[1], v[2], edge, &pieces);
    const double longest = std::max({(v[1] - v[0]).norm(), (v[2] - v[1]).norm(), (v[0] - v[2]).norm()});
    const int n = std::clamp(static_cast<int>(std::ceil(longest / edge)), 1, 256);
    ASSERT_EQ(pieces.size(), static_cast<size_t>(n) * n) << k;
    // Barycentric coordinates (of b and c) of a point of the triangle's plane.
    const Eigen::Vector3d e1 = v[1] - v[0], e2 = v[2] - v[0];
    Eigen::Matrix<double, 3, 2> E;
    E << e1, e2;
    const Eigen::Matrix<double, 2, 3> inv = (E.transpose() * E).inverse() * E.transpose();
    auto bary = [&](const Eigen::Vector3d& p) { return Eigen::Vector2d(inv * (p - v[0])); };
    const double area = 0.5 * e1.cross(e2).norm();
    double sum = 0, max_edge = 0;
    for (const auto& pc : pieces) {
      for (const auto& p : pc) {
        const Eigen::Vector2d w = bary(p);
        ASSERT_GE(w.minCoeff(), -1e-12) << k;
        ASSERT_LE(w.sum(), 1 + 1e-12) << k;
      }
      sum += 0.5 * (pc[1] - pc[0]).cross(pc[2] - pc[0]).norm();
      for (int i = 0; i < 3; ++i) max_edge = std::max(max_edge, (pc[(i + 1) % 3] - pc[i]).norm());
    }
    EXPECT_NEAR(sum, area, 1e-12 * area + 1e-18) << k;
    EXPECT_LE(max_edge, longest / n * (1 + 1e-12)) << k;
    if (longest <= 256 * edge) {
      EXPECT_LE(max_edge, edge * (1 + 1e-12)) << k;
    } else {
      EXPECT_GT(max_edge, edge) << k;  // the 3 m triangle: 256 steps of 11.7 mm
    }
    // Every sampled point in some piece (its barycentric coordinates in the piece's).
    for (int s = 0; s < (k == 0 ? 50 : 200); ++s) {
      double u = rng.Uniform(0, 1), w = rng.Uniform(0, 1);
      if (u + w > 1) {
        u = 1 - u;
        w = 1 - w;
      }
      const Eigen::Vector3d p = v[0] + u * e1 + w * e2;
      bool in = false;
      for (const auto& pc : pieces) {
        Eigen::Matrix<double, 3, 2> F;
        F << pc[1] - pc[0], pc[2] - pc[0];
        const Eigen::Vector2d b = (F.transpose() * F).ldlt().solve(F.transpose() * (p - pc[0]));
        if (b.minCoeff() >= -1e-9 && b.sum() <= 1 + 1e-9) {
          in = true;
          break;
        }
      }
      ASSERT_TRUE(in) << k << " sample " << s;
    }
  }
  std::vector<std::array<Eigen::Vector3d, 3>> pieces;
  EXPECT_THROW(CutTriangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0.0, &pieces), CollisionError);
  EXPECT_THROW(CutTriangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, NAN, &pieces), CollisionError);
}

TEST(TriangleBoxTreeTest, NeverSaysFartherThanASurfacePointWithinTheRadius) {
  // The tabletop mesh (table and cup) and a tilted box.
  std::vector<bench::Box> boxes = bench::TableBoxes();
  boxes.push_back({Eigen::Vector3d(0.07, 0.07, 0.10), Eigen::Vector3d(0.40, -0.20, 0.80)});
  TriangleMesh all;
  for (const auto& b : boxes) {
    const TriangleMesh m = BoxMesh(b.size, b.center);
    const int base = static_cast<int>(all.vertices.size());
    all.vertices.insert(all.vertices.end(), m.vertices.begin(), m.vertices.end());
    for (const auto& t : m.triangles) all.triangles.emplace_back(t.array() + base);
  }
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  TriangleMesh tilted = BoxMesh({0.3, 0.1, 0.05}, {0.2, 0.1, 0.9});
  for (auto& v : tilted.vertices) v = R * v;
  test::Rng rng(4);
  for (const TriangleMesh* mesh : {&all, &tilted}) {
    const TriangleBoxTree tree(*mesh);
    EXPECT_GT(tree.num_nodes(), 1);
    int farther = 0, checked = 0;
    for (int s = 0; s < 20000; ++s) {
      const Eigen::Vector3d q = PointOn(*mesh, mesh->triangles[rng.Next() % mesh->triangles.size()], &rng);
      const Eigen::Vector3d p = q + rng.Uniform(0, 0.2) * rng.UnitVector();
      const double r = rng.Uniform(0, 0.25);
      const bool far = tree.FartherThan(p, r);
      farther += far;
      if ((p - q).norm() <= r) {
        ++checked;
        ASSERT_FALSE(far) << "point " << p.transpose() << " r " << r;
      }
    }
    EXPECT_GT(farther, 1000);  // it does prove some apart
    EXPECT_GT(checked, 1000);
  }
}

// LowerBound: never above the distance to a point of the surface, never above its cap, and the
// same verdict as FartherThan (both read the leaf boxes).
TEST(TriangleBoxTreeTest, LowerBoundIsBelowEverySurfacePointsDistanceAndAgreesWithFartherThan) {
  std::vector<bench::Box> boxes = bench::TableBoxes();
  boxes.push_back({Eigen::Vector3d(0.07, 0.07, 0.10), Eigen::Vector3d(0.40, -0.20, 0.80)});
  TriangleMesh all;
  for (const auto& b : boxes) {
    const TriangleMesh m = BoxMesh(b.size, b.center);
    const int base = static_cast<int>(all.vertices.size());
    all.vertices.insert(all.vertices.end(), m.vertices.begin(), m.vertices.end());
    for (const auto& t : m.triangles) all.triangles.emplace_back(t.array() + base);
  }
  const TriangleBoxTree tree(all);
  test::Rng rng(40);
  int positive = 0;
  for (int s = 0; s < 20000; ++s) {
    const Eigen::Vector3d q = PointOn(all, all.triangles[rng.Next() % all.triangles.size()], &rng);
    const Eigen::Vector3d p = q + rng.Uniform(0, 0.3) * rng.UnitVector();
    const double cap = rng.Uniform(0, 0.4);
    const double lb = tree.LowerBound(p, cap);
    ASSERT_LE(lb, (p - q).norm()) << "point " << p.transpose();
    ASSERT_LE(lb, cap);
    ASSERT_GE(lb, 0.0);
    positive += lb > 0;
    const double r = rng.Uniform(0, 0.3);
    if (r < cap) {
      ASSERT_EQ(lb > r, tree.FartherThan(p, r)) << "point " << p.transpose() << " r " << r;
    }
  }
  EXPECT_GT(positive, 5000);  // not vacuous
}

// Exact distance from p to the union of cubes.
double CubesDistance(const std::vector<OccupancyDistanceField::Cube>& cubes,
                     const Eigen::Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& c : cubes) {
    const Eigen::Vector3d gap = ((p - c.center).cwiseAbs().array() - 0.5 * c.size).max(0.0);
    best = std::min(best, gap.norm());
  }
  return best;
}

// 150 cells of 1 cm and 2 cm / 4 cm leaves on one grid, drawn from rng.
std::vector<OccupancyDistanceField::Cube> ClutterOfCells(double cell, test::Rng* rng_) {
  test::Rng& rng = *rng_;
  std::vector<OccupancyDistanceField::Cube> cubes;
  for (int k = 0; k < 150; ++k) {
    const int w = k % 7 == 0 ? 4 : (k % 3 == 0 ? 2 : 1);
    Eigen::Vector3d lo;
    for (int a = 0; a < 3; ++a) lo[a] = w * cell * std::floor(rng.Uniform(-12, 12) / w);
    cubes.push_back({lo + Eigen::Vector3d::Constant(0.5 * w * cell), w * cell});
  }
  return cubes;
}

// A random face of a random cube and a random point over it (its cube, the face's axis and
// side, and the point's coordinates across the face): At(offset) is that point pushed out (in
// for offset < 0) by offset along the face's normal.
struct FacePoint {
  FacePoint(const std::vector<OccupancyDistanceField::Cube>& cubes, test::Rng* rng)
      : c(cubes[static_cast<size_t>(rng->Uniform(0, cubes.size() - 1e-9))]),
        axis(static_cast<int>(rng->Uniform(0, 3 - 1e-9))),
        side(rng->Uniform(0, 1) < 0.5 ? -1.0 : 1.0),
        p(c.center) {
    for (int a = 0; a < 3; ++a) p[a] += rng->Uniform(-0.5, 0.5) * c.size;
  }
  Eigen::Vector3d At(double offset) const {
    Eigen::Vector3d q = p;
    q[axis] = c.center[axis] + side * (0.5 * c.size + offset);
    return q;
  }
  const OccupancyDistanceField::Cube& c;
  int axis;
  double side;
  Eigen::Vector3d p;
};

// The seeded clutter the OccupancyDistanceField tests share: 1 cm cells (ClutterOfCells, drawn
// first from rng) and its field with a 6 cm margin; the tests' later draws continue from rng.
struct ClutterField {
  static constexpr double kCell = 0.01;
  explicit ClutterField(std::uint64_t seed)
      : rng(seed), cubes(ClutterOfCells(kCell, &rng)), field(cubes, 0.06) {}
  // A point uniform over the 40 cm cube about the origin.
  Eigen::Vector3d Uniform() {
    return Eigen::Vector3d(rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2));
  }
  // Uniform() if `uniform`, else a point of a random cube's surface pushed out (or in) by
  // -2 mm .. `out` along a face normal.
  Eigen::Vector3d DrawPoint(bool uniform, double out) {
    if (uniform) return Uniform();
    const FacePoint f(cubes, &rng);
    return f.At(rng.Uniform(-0.002, out));
  }
  test::Rng rng;
  const std::vector<OccupancyDistanceField::Cube> cubes;
  const OccupancyDistanceField field;
};

TEST(OccupancyDistanceFieldTest, IsALowerBoundWithinTwoHalfDiagonalsOfTheTrueDistance) {
  // Random cells of 1 cm and larger (pruned) leaves on the same grid.
  const double cell = 0.01;
  test::Rng rng(7);
  std::vector<OccupancyDistanceField::Cube> cubes;
  for (int k = 0; k < 60; ++k) {
    const int w = k % 5 == 0 ? 4 : 1;
    Eigen::Vector3d lo;
    for (int a = 0; a < 3; ++a) lo[a] = w * cell * std::floor(rng.Uniform(-10, 10) / w);
    cubes.push_back({lo + Eigen::Vector3d::Constant(0.5 * w * cell), w * cell});
  }
  for (const double margin : {0.05, 0.0}) {
    const OccupancyDistanceField field(cubes, margin);
    ASSERT_TRUE(field.has_grid());
    EXPECT_DOUBLE_EQ(field.cell_size(), cell);
    const double h = 0.5 * std::sqrt(3.0) * cell;
    double worst_gap = 0.0;
    for (int s = 0; s < 40000; ++s) {
      const Eigen::Vector3d p(rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2));
      const double truth = CubesDistance(cubes, p);
      const double bound = field.LowerBound(p);
      ASSERT_LE(bound, truth) << p.transpose();
      const bool in_grid = margin > 0 && (p.array().abs() < 0.14).all();
      if (in_grid) worst_gap = std::max(worst_gap, truth - bound);
    }
    if (margin > 0) {
      EXPECT_LE(worst_gap, 4 * h + 1e-6);  // D - h - |p - c|, each off by at most h
    }
  }
  // The cells themselves: the bound is <= 0 inside.
  const OccupancyDistanceField field(cubes);
  for (const auto& c : cubes) EXPECT_LE(field.LowerBound(c.center), 0.0);
  // Nothing occupied: infinitely far.
  EXPECT_EQ(OccupancyDistanceField({}).LowerBound(Eigen::Vector3d::Zero()),
            std::numeric_limits<double>::infinity());
  // A grid too large: the occupied box alone, still a lower bound.
  const OccupancyDistanceField tiny(cubes, 0.1, 1000);
  EXPECT_FALSE(tiny.has_grid());
  for (int s = 0; s < 2000; ++s) {
    const Eigen::Vector3d p(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3));
    ASSERT_LE(tiny.LowerBound(p), CubesDistance(cubes, p));
  }
  // A cube off the grid is refused.
  std::vector<OccupancyDistanceField::Cube> bad = cubes;
  bad.push_back({Eigen::Vector3d(0.003, 0.005, 0.005), cell});
  EXPECT_THROW(OccupancyDistanceField{bad}, CollisionError);
}

TEST(OccupancyDistanceFieldTest, IsExactAtCellCentresAndNeverAboveTheTrueDistanceNearContact) {
  // A clutter of 1 cm cells and 2 cm / 4 cm leaves on one grid: every cell centre's value is the
  // exact distance to the cubes (to the float's rounding), and over 120 000 seeded points, half
  // within 2 cm of a cube's surface, the bound never exceeds the true distance and is at most
  // 2 |p - c| <= sqrt(3) cell below it inside the grid.
  ClutterField w(19);
  const double cell = w.kCell;
  const auto& cubes = w.cubes;
  const OccupancyDistanceField& field = w.field;
  ASSERT_TRUE(field.has_grid());
  const Eigen::Vector3d origin = field.occupied_lo() - Eigen::Vector3d::Constant(0.06);
  const Eigen::Vector3i n = field.grid_size();
  int centres = 0;
  for (int z = 0; z < n.z(); z += 3) {
    for (int y = 0; y < n.y(); y += 3) {
      for (int x = 0; x < n.x(); x += 3) {
        const Eigen::Vector3d c = origin + (Eigen::Vector3d(x, y, z).array() + 0.5).matrix() * cell;
        const double truth = CubesDistance(cubes, c);
        const double bound = field.LowerBound(c);
        ASSERT_LE(bound, truth) << std::setprecision(17) << bound << " " << truth << " at " << c.transpose();
        ASSERT_NEAR(bound, truth, 1e-6 * std::max(1.0, truth)) << c.transpose();
        ++centres;
      }
    }
  }
  EXPECT_GT(centres, 1000);
  const double limit = std::sqrt(3.0) * cell + 1e-6;
  double worst_gap = 0.0, sum_gap = 0.0;
  int near = 0, inside = 0, positive = 0;
  for (int s = 0; s < 120000; ++s) {
    // Half uniform, half near contact (-2 mm .. 2 cm off a cube's face).
    const Eigen::Vector3d p = w.DrawPoint(s % 2 == 0, 0.02);
    const double truth = CubesDistance(cubes, p);
    const double bound = field.LowerBound(p);
    ASSERT_LE(bound, truth) << p.transpose();
    if (truth <= 0) {
      ++inside;
      ASSERT_LE(bound, 0.0) << p.transpose();
    }
    if (truth > 0 && truth < 0.02) ++near;
    if (bound > 0) ++positive;
    if ((p.array() > field.occupied_lo().array() - 0.05).all() &&
        (p.array() < field.occupied_hi().array() + 0.05).all()) {
      worst_gap = std::max(worst_gap, truth - bound);
      sum_gap += truth - bound;
    }
  }
  EXPECT_LE(worst_gap, limit);
  EXPECT_GT(near, 30000);  // not vacuous: the near-contact half is near contact
  EXPECT_GT(inside, 1000);
  EXPECT_GT(positive, 50000);
  std::printf("field: %d centres exact; worst gap %.4f m (limit %.4f), mean %.4f m; %d near, "
              "%d inside\n", centres, worst_gap, limit, sum_gap / 120000, near, inside);
}

TEST(OccupancyDistanceFieldTest, CappedBoundIsExactNearContactAndNeverAboveTheTrueDistance) {
  // The clutter of the test above; 150 000 seeded points, two thirds within -2 mm .. 3 cm of a
  // cube's face, each with a cap (0 .. 5 cm, or none): LowerBound(p, cap) is never above the
  // true distance, never below LowerBound(p), and at least min(truth, cap, kExactReachCells
  // cells) - 1 nm (exact near contact).
  ClutterField w(23);
  const OccupancyDistanceField& field = w.field;
  ASSERT_TRUE(field.has_grid());
  const double reach_max = OccupancyDistanceField::kExactReachCells * w.kCell;
  int near = 0, raised = 0, exact = 0;
  double gap_before = 0.0, gap_after = 0.0;
  for (int s = 0; s < 150000; ++s) {
    const Eigen::Vector3d p = w.DrawPoint(s % 3 == 0, 0.03);
    const double cap = s % 5 == 0 ? std::numeric_limits<double>::infinity() : w.rng.Uniform(0, 0.05);
    const double truth = CubesDistance(w.cubes, p);
    const double plain = field.LowerBound(p);
    const double bound = field.LowerBound(p, cap);
    ASSERT_LE(bound, truth) << std::setprecision(17) << p.transpose() << " cap " << cap;
    ASSERT_GE(bound, plain) << p.transpose();
    ASSERT_GE(bound, std::min({truth, cap, reach_max}) - 1e-9 - 1e-12)
        << std::setprecision(17) << p.transpose() << " cap " << cap << " truth " << truth;
    if (truth > 0 && truth < 0.02) {
      ++near;
      gap_before += truth - plain;
      gap_after += truth - bound;
      if (bound >= truth - 1e-8) ++exact;
    }
    raised += bound > plain;
  }
  EXPECT_GT(near, 50000);  // not vacuous
  EXPECT_GT(raised, 30000);
  std::printf("capped field: %d of 150000 raised; within 2 cm of a cube (%d points) exact %d, "
              "mean gap %.5f -> %.5f m\n", raised, near, exact, gap_before / near, gap_after / near);
}

TEST(OccupancyDistanceFieldTest, HullBoundIsNeverAboveFclsDistanceToTheCells) {
  // Oriented boxes 1 .. 6 cm (a box-like link: 8 vertices, its candidate directions), 100 000
  // seeded poses, two thirds with the centre -1 .. 3 cm off a cube's face, against the clutter
  // of the tests above: HullLowerBound (capped 0 .. 5 cm or not) is never above the distance
  // FCL finds between the box and the nearest cell (fcl::distance box-box, 0 where fcl::collide
  // finds a contact) and <= 0 at every contact.
  ClutterField w(29);
  test::Rng& rng = w.rng;
  const auto& cubes = w.cubes;
  const OccupancyDistanceField& field = w.field;
  ASSERT_TRUE(field.has_grid());
  std::vector<std::array<int, 3>> tris = {{0, 1, 3}, {0, 3, 2}, {4, 6, 7}, {4, 7, 5}, {0, 4, 5}, {0, 5, 1},
                                          {2, 3, 7}, {2, 7, 6}, {0, 2, 6}, {0, 6, 4}, {1, 5, 7}, {1, 7, 3}};
  int contacts = 0, near = 0, positive = 0;
  double sum_ratio = 0.0;
  for (int s = 0; s < 100000; ++s) {
    const Eigen::Vector3d half(rng.Uniform(0.005, 0.03), rng.Uniform(0.005, 0.03), rng.Uniform(0.005, 0.03));
    std::array<Eigen::Vector3d, 8> v;
    for (int k = 0; k < 8; ++k)
      v[k] = Eigen::Vector3d((k & 1) ? half.x() : -half.x(), (k & 2) ? half.y() : -half.y(), (k & 4) ? half.z() : -half.z());
    const PolytopeAxes axes = MakePolytopeAxes(v.data(), 8, tris);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                                    rng.Uniform(-1, 1)).normalized().toRotationMatrix();
    if (s % 3 == 0) {
      X.translation() = w.Uniform();
    } else {
      const FacePoint f(cubes, &rng);
      X.translation() = f.At(half.norm() * rng.Uniform(0, 1) + rng.Uniform(-0.01, 0.03));
    }
    const double cap = s % 4 == 0 ? std::numeric_limits<double>::infinity() : rng.Uniform(0, 0.05);
    std::array<Eigen::Vector3d, 8> scratch;
    const double bound = field.HullLowerBound(X, v.data(), 8, scratch.data(), &axes, cap);
    // FCL: the box against every cell whose box gap could be below the bound.
    fcl::CollisionObjectd a(std::shared_ptr<fcl::CollisionGeometryd>(new fcl::Boxd(2 * half)));
    a.setTransform(fcl::Transform3d(X.matrix()));
    a.computeAABB();
    double truth = std::numeric_limits<double>::infinity();
    bool contact = false;
    for (const auto& c : cubes) {
      const Eigen::Vector3d gap = (a.getAABB().min_ - c.center - Eigen::Vector3d::Constant(0.5 * c.size))
                                      .cwiseMax(c.center - Eigen::Vector3d::Constant(0.5 * c.size) - a.getAABB().max_)
                                      .cwiseMax(Eigen::Vector3d::Zero());
      if (gap.norm() > std::min(truth, std::max(bound, 0.0))) continue;
      fcl::CollisionObjectd b(std::shared_ptr<fcl::CollisionGeometryd>(new fcl::Boxd(Eigen::Vector3d::Constant(c.size))));
      fcl::Transform3d tb = fcl::Transform3d::Identity();
      tb.translation() = c.center;
      b.setTransform(tb);
      b.computeAABB();
      fcl::CollisionRequestd creq;
      fcl::CollisionResultd cres;
      if (fcl::collide(&a, &b, creq, cres) > 0) {
        contact = true;
        truth = 0.0;
        break;
      }
      fcl::DistanceRequestd dreq;
      fcl::DistanceResultd dres;
      fcl::distance(&a, &b, dreq, dres);
      truth = std::min(truth, dres.min_distance);
    }
    if (contact) {
      ++contacts;
      ASSERT_LE(bound, 0.0) << "pose " << s;
      continue;
    }
    // FCL's GJK distance carries some 1e-6 m of tolerance.
    ASSERT_LE(bound, truth + 1e-6) << std::setprecision(17) << "pose " << s << " cap " << cap;
    if (truth < 0.02) {
      ++near;
      if (bound > 0) sum_ratio += bound / truth;
    }
    positive += bound > 0;
  }
  EXPECT_GT(contacts, 10000);
  EXPECT_GT(near, 15000);
  EXPECT_GT(positive, 30000);
  std::printf("hull vs cells: %d contacts, %d apart within 2 cm (mean bound / FCL %.3f), %d positive\n",
              contacts, near, sum_ratio / near, positive);
}

// ------------------------------------------------------------------ checker against FCL

struct SceneCase {
  Representation representation;
  double padding;  // of the forearm and the elbow, m
  bool holding_cup;
  int uniform, near;  // states: FCL's padded distances against an OctoMap cost milliseconds
};

std::string CaseName(const ::testing::TestParamInfo<SceneCase>& info) {
  return std::string(bench::ToString(info.param.representation)) +
         (info.param.padding > 0 ? "_padded" : "") + (info.param.holding_cup ? "_holding" : "");
}

class PrecheckVsExhaustive : public ::testing::TestWithParam<SceneCase> {
 protected:
  void SetUp() override {
    std::vector<bench::Box> tabletop = bench::TableBoxes();
    tabletop.push_back({Eigen::Vector3d(0.07, 0.07, 0.10), Eigen::Vector3d(0.40, -0.20, 0.80)});
    bench::AddBoxes(tabletop, GetParam().representation, "table",
                    ::testing::TempDir() + "/precheck_table.stl", 0.01, &world_);
    if (GetParam().holding_cup) {
      Eigen::Isometry3d X_LO = Eigen::Isometry3d::Identity();
      X_LO.translation() << 0.0, 0.0, 0.05;
      world_.AddCylinder("held", 0.03, 0.09, Eigen::Isometry3d::Identity());
      world_.Attach("held", "grabPositionHandR", X_LO, {"rightFinger1_link", "rightFinger2_link"});
    }
    CheckerOptions on, off;
    if (GetParam().padding > 0) {
      on.link_padding_m = {{"rightForeArm_link", GetParam().padding},
                           {"rightElbow_link", GetParam().padding}};
      off.link_padding_m = on.link_padding_m;
    }
    off.sphere_precheck = false;
    const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
    pre_ = std::make_unique<CollisionChecker>(model_, geometry_, acm, &world_, on);
    plain_ = std::make_unique<CollisionChecker>(model_, geometry_, acm, &world_, off);
  }
  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const RobotGeometry> geometry_ =
      std::make_shared<const RobotGeometry>(RobotGeometry::Load(model_));
  World world_;
  std::unique_ptr<CollisionChecker> pre_, plain_;
};

// Uniform states, then near-contact ones: from a free state along a random direction to a
// colliding one, bisected until the displacement bound between the two ends is below 5 mm (so
// the free end is within 5 mm of contact); both ends and the midpoint are checked.
TEST_P(PrecheckVsExhaustive, SameAnswerAsEveryPairThroughFclOnUniformAndNearContactStates) {
  auto ctx = pre_->MakeContext();
  const auto& arm = pre_->chain();
  test::Rng rng(100 + static_cast<int>(GetParam().representation));
  int states = 0, differences = 0, colliding = 0, skipped_to_fcl = 0;
  auto compare = [&](const Eigen::VectorXd& q) {
    const CollisionResult r = pre_->Check(q, &ctx);
    const bool exhaustive = pre_->CheckExhaustive(q, &ctx).in_collision;
    ++states;
    colliding += exhaustive;
    skipped_to_fcl += r.narrowphase_checks == 0;
    if (r.in_collision != exhaustive) {
      ++differences;
      ADD_FAILURE() << "state " << q.transpose() << ": pre-checked " << r.in_collision;
    }
    return exhaustive;
  };
  const int uniform = GetParam().uniform;
  std::vector<Eigen::VectorXd> free;
  for (int s = 0; s < uniform; ++s) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    if (!compare(q)) free.push_back(q);
  }
  ASSERT_GT(free.size(), static_cast<size_t>(uniform / 20));
  int near = 0;
  for (size_t k = 0; near < GetParam().near && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd q0 = free[k % free.size()];
    Eigen::VectorXd dir(arm.num_joints());
    for (int i = 0; i < dir.size(); ++i) dir[i] = rng.Uniform(-1, 1);
    Eigen::VectorXd q1 = q0 + 0.6 * dir;
    q1 = q1.cwiseMax(arm.lower_limits()).cwiseMin(arm.upper_limits());
    if (!pre_->CheckExhaustive(q1, &ctx).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;  // lo free, hi colliding
    while (pre_->DisplacementBound(lo, hi, &ctx) > 0.005) {
      const Eigen::VectorXd mid = 0.5 * (lo + hi);
      (compare(mid) ? hi : lo) = mid;
    }
    compare(lo);
    compare(hi);
    compare(0.5 * (lo + hi));
    ++near;
  }
  EXPECT_EQ(near, GetParam().near);
  EXPECT_EQ(differences, 0);
  // Each near-contact motion adds its bisection states and three more: the five cases check
  // more than 100 000 states together.
  EXPECT_GE(states, uniform + 6 * GetParam().near);
  // The pre-check decided many states alone (not while holding the cup: its one sphere about
  // its frame always reaches the hand, and that pair goes to FCL).
  if (!GetParam().holding_cup) {
    EXPECT_GT(skipped_to_fcl, states / 20);
  }
  std::printf("%d states (%d near-contact motions), %d colliding, %d without FCL\n", states, near,
              colliding, skipped_to_fcl);
  RecordProperty("states", std::to_string(states));
  RecordProperty("colliding", std::to_string(colliding));
  RecordProperty("decided_by_spheres", std::to_string(skipped_to_fcl));
}

// Distance, the pair queries and CheckMotion give the same answers with and without it.
TEST_P(PrecheckVsExhaustive, DistancePairQueriesAndMotionsAreUnchanged) {
  auto a = pre_->MakeContext(), b = plain_->MakeContext();
  const auto& arm = pre_->chain();
  test::Rng rng(200);
  const bool octree = GetParam().representation == Representation::kOcTree;
  const int n = octree ? (GetParam().padding > 0 ? 4 : 15) : 150;
  for (int s = 0; s < n; ++s) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    const DistanceResult da = pre_->Distance(q, &a), db = plain_->Distance(q, &b);
    ASSERT_EQ(da.distance_m, db.distance_m);
    ASSERT_EQ(da.body_a, db.body_a);
    ASSERT_EQ(da.body_b, db.body_b);
    const CollisionResult ca = pre_->Check(q, &a), cb = plain_->Check(q, &b);
    ASSERT_EQ(ca.in_collision, cb.in_collision);
    ASSERT_EQ(ca.first.body_a, cb.first.body_a);  // the first colliding pair is the same
    ASSERT_EQ(ca.first.body_b, cb.first.body_b);
    ASSERT_LE(ca.narrowphase_checks, cb.narrowphase_checks);
    for (int i = 0; i < 3; ++i) {
      const int x = static_cast<int>(rng.Next() % pre_->num_bodies(a));
      const int y = static_cast<int>(rng.Next() % pre_->num_bodies(a));
      if (x == y) continue;
      ASSERT_EQ(pre_->PairInCollision(x, y, &a), plain_->PairInCollision(x, y, &b));
    }
  }
  for (int s = 0; s < n; ++s) {
    const Eigen::VectorXd q0 = rng.Within(arm.lower_limits(), arm.upper_limits());
    Eigen::VectorXd q1 = q0;
    for (int i = 0; i < q1.size(); ++i) q1[i] += rng.Uniform(-0.3, 0.3);
    const MotionResult ma = pre_->CheckMotion(q0, q1, 0.01, &a);
    const MotionResult mb = plain_->CheckMotion(q0, q1, 0.01, &b);
    ASSERT_EQ(ma.valid, mb.valid);
    ASSERT_EQ(ma.steps, mb.steps);
    ASSERT_EQ(mb.proven_free, 0);  // no pre-check, no clearance bound: every state checked
    ASSERT_LE(ma.checks, mb.checks);
    ASSERT_EQ(ma.t_first_collision, mb.t_first_collision);
    if (!ma.valid) {
      ASSERT_EQ(ma.collision.first.body_a, mb.collision.first.body_a);
      ASSERT_EQ(ma.collision.first.body_b, mb.collision.first.body_b);
    }
  }
}

// CheckMotion with conservative advancement against the dense walk it stands for: every state
// t = k / n 1 mm apart by CheckExhaustive, in order. Seeded random motions from free states,
// and near-contact ones: from a free state within 5 mm of contact (bisected as above) towards
// the contact, away from it and sideways (grazing), and between two such states. The verdict,
// the first colliding t and pair are the dense walk's on every motion; some states were skipped.
TEST_P(PrecheckVsExhaustive, CheckMotionIsTheDenseExhaustiveWalkOnRandomAndNearContactMotions) {
  auto ctx = pre_->MakeContext();
  const auto& arm = pre_->chain();
  test::Rng rng(300 + static_cast<int>(GetParam().representation));
  const double step = 0.001;
  const bool octree = GetParam().representation == Representation::kOcTree;
  const int wanted = GetParam().holding_cup ? 4 : (octree ? 12 : 40);  // per kind
  int motions = 0, colliding = 0, near_motions = 0;
  long dense_states = 0, checked = 0, proven = 0, probes = 0, probes_failed = 0;
  auto compare = [&](const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
    const MotionResult m = pre_->CheckMotion(q0, q1, step, &ctx);
    probes += m.probes;
    probes_failed += m.probes_failed;
    const int n = m.steps;
    ASSERT_EQ(n, std::max(1, static_cast<int>(std::ceil(pre_->DisplacementBound(q0, q1, &ctx) / step))));
    int first = -1;
    CollisionResult hit;
    for (int k = 0; k <= n && first < 0; ++k) {
      hit = pre_->CheckExhaustive(q0 + (static_cast<double>(k) / n) * (q1 - q0), &ctx);
      ++dense_states;
      if (hit.in_collision) first = k;
    }
    ++motions;
    checked += m.checks;
    proven += m.proven_free;
    ASSERT_EQ(m.valid, first < 0) << "motion " << q0.transpose() << " -> " << q1.transpose();
    if (first >= 0) {
      ++colliding;
      ASSERT_EQ(m.t_first_collision, static_cast<double>(first) / n);
      ASSERT_EQ(m.collision.first.body_a, hit.first.body_a);
      ASSERT_EQ(m.collision.first.body_b, hit.first.body_b);
      ASSERT_LE(m.checks + m.proven_free, first + 1);
    } else {
      ASSERT_EQ(m.checks + m.proven_free, n + 1);
    }
  };
  std::vector<Eigen::VectorXd> free;
  while (static_cast<int>(free.size()) < 4 * wanted) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    if (!pre_->Check(q, &ctx).in_collision) free.push_back(q);
  }
  auto random_step = [&](const Eigen::VectorXd& q, double size) {
    Eigen::VectorXd d(arm.num_joints());
    for (int i = 0; i < d.size(); ++i) d[i] = rng.Uniform(-size, size);
    return Eigen::VectorXd((q + d).cwiseMax(arm.lower_limits()).cwiseMin(arm.upper_limits()));
  };
  for (int s = 0; s < wanted; ++s) compare(free[s], random_step(free[s], 0.15));
  Eigen::VectorXd previous_near;
  for (size_t k = 0; near_motions < wanted && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd q0 = free[k % free.size()];
    const Eigen::VectorXd q1 = random_step(q0, 0.6);
    if (!pre_->CheckExhaustive(q1, &ctx).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;  // lo free, hi colliding
    while (pre_->DisplacementBound(lo, hi, &ctx) > 0.005) {
      const Eigen::VectorXd mid = 0.5 * (lo + hi);
      (pre_->CheckExhaustive(mid, &ctx).in_collision ? hi : lo) = mid;
    }
    compare(lo, hi + (hi - lo));        // into the contact
    compare(lo, lo - 10 * (hi - lo));   // away from it
    compare(lo, random_step(lo, 0.02));  // sideways, grazing
    if (previous_near.size() > 0) compare(previous_near, lo);
    previous_near = lo;
    ++near_motions;
  }
  EXPECT_EQ(near_motions, wanted);
  EXPECT_GT(colliding, wanted / 2);
  // Not vacuous: states were proven free (random arm configurations are mostly close to the
  // arm itself, where the spheres' bounds clear little: about 1 state in 3 here, 1 in 8 against
  // the mesh table's boxes).
  EXPECT_GT(proven, checked / 20);
  EXPECT_GT(probes - probes_failed, 0);  // the walk went on from probes (CheckMotion)
  std::printf("%d motions (%d colliding): %ld dense states; CheckMotion checked %ld, proved %ld free; "
              "%ld probes, %ld failed\n",
              motions, colliding, dense_states, checked, proven, probes, probes_failed);
  RecordProperty("motions", std::to_string(motions));
  RecordProperty("checked", std::to_string(checked));
  RecordProperty("proven_free", std::to_string(proven));
}

INSTANTIATE_TEST_SUITE_P(Scenes, PrecheckVsExhaustive,
                         ::testing::Values(
                             SceneCase{Representation::kPrimitives, 0.0, false, 20000, 2000},
                             SceneCase{Representation::kOcTree, 0.0, false, 20000, 2000},
                             SceneCase{Representation::kMesh, 0.0, false, 20000, 2000},
                             SceneCase{Representation::kPrimitives, 0.01, true, 1000, 100},
                             SceneCase{Representation::kMesh, 0.01, true, 1000, 100}),
                         CaseName);

// The world changes: the bounds follow (a moved table, a new OctoMap), never stale.
TEST(PrecheckWorldChangeTest, MovedAndReplacedObjectsAreCheckedWhereTheyAreNow) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  World world;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 0.5, -0.2, 0.8;
  world.AddBox("block", {0.3, 0.3, 0.3}, X);
  std::vector<bench::Box> cube{{Eigen::Vector3d(0.2, 0.2, 0.2), Eigen::Vector3d(0.3, -0.3, 1.0)}};
  world.AddOcTree("map", bench::VoxelizeBoxes(cube, 0.02));
  const CollisionChecker checker(model, geometry, acm, &world);
  auto ctx = checker.MakeContext();
  const auto& arm = checker.chain();
  test::Rng rng(9);
  int differences = 0, states = 0;
  for (int round = 0; round < 6; ++round) {
    if (round > 0) {
      X.translation() += Eigen::Vector3d(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1), 0.0);
      world.SetPose("block", X);
      world.Remove("map");
      cube[0].center += Eigen::Vector3d(0.0, 0.0, -0.05);
      world.AddOcTree("map", bench::VoxelizeBoxes(cube, 0.02));
    }
    for (int s = 0; s < 1500; ++s) {
      const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
      differences +=
          checker.Check(q, &ctx).in_collision != checker.CheckExhaustive(q, &ctx).in_collision;
      ++states;
    }
  }
  EXPECT_EQ(differences, 0) << "of " << states;
}

// Configurations outside the joint limits (Check does not refuse them) are beyond the clearance
// tables' ranges: the tables are skipped there, and the answers still agree.
TEST(PrecheckOutsideLimitsTest, StatesBeyondTheLimitsAgreeWithTheExhaustiveCheck) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  World world;
  bench::AddBoxes(bench::TableBoxes(), Representation::kPrimitives, "table", "", 0.01, &world);
  const CollisionChecker checker(model, geometry,
                                 AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model),
                                 &world);
  auto ctx = checker.MakeContext();
  const auto& arm = checker.chain();
  const Eigen::VectorXd lo = arm.lower_limits().array() - 0.5;
  const Eigen::VectorXd hi = arm.upper_limits().array() + 0.5;
  test::Rng rng(12);
  int outside = 0, differences = 0, free = 0;
  for (int s = 0; s < 5000; ++s) {
    const Eigen::VectorXd q = rng.Within(lo, hi);
    outside += ((q.array() < arm.lower_limits().array()) ||
                (q.array() > arm.upper_limits().array())).any();
    const bool exhaustive = checker.CheckExhaustive(q, &ctx).in_collision;
    free += !exhaustive;
    differences += checker.Check(q, &ctx).in_collision != exhaustive;
  }
  EXPECT_GT(outside, 2000);
  EXPECT_GT(free, 100);
  EXPECT_EQ(differences, 0);
}

// SetStationaryConfiguration: values that differ only in the chain's (ignored) entries change
// nothing and build no clearance table; a moved finger (its pair with the hand is tabled over no
// chain joint) builds the tables again; a moved head, left arm or finger gives the answers of
// CheckExhaustive and of a fresh checker set to the same configuration, whether the tables were
// rebuilt or kept, over seeded states near the body.
TEST(PrecheckStationaryTest, TablesFollowTheJointsTheyDependOnAndOnlyThose) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  World world;
  bench::AddBoxes(bench::TableBoxes(), Representation::kPrimitives, "table", "", 0.01, &world);
  CollisionChecker checker(model, geometry, acm, &world);
  auto ctx = checker.MakeContext();
  const auto& arm = checker.chain();
  test::Rng rng(21);
  EXPECT_EQ(checker.pair_table_builds(), 1);  // MakeContext synchronised the context
  Eigen::VectorXd q_model = model.home_configuration();
  // Chain entries only: nothing rebuilt.
  for (int k = 0; k < 5; ++k) {
    for (const int i : arm.model_q_indices()) q_model[i] = rng.Uniform(model.lower_limits()[i], model.upper_limits()[i]);
    checker.SetStationaryConfiguration(q_model);
    (void)checker.Check(arm.home(), &ctx);
  }
  EXPECT_EQ(checker.pair_table_builds(), 1);
  auto joint_index = [&](const std::string& name) {
    for (int i = 0; i < model.num_positions(); ++i)
      if (model.movable_joint(i).name == name) return i;
    ADD_FAILURE() << "no joint " << name;
    return 0;
  };
  const int finger = joint_index("rightFinger1");
  q_model[finger] = 0.5 * (model.lower_limits()[finger] + model.upper_limits()[finger]);
  checker.SetStationaryConfiguration(q_model);
  (void)checker.Check(arm.home(), &ctx);
  EXPECT_EQ(checker.pair_table_builds(), 2);
  // Other stationary joints, in turn; every answer as the exhaustive check and a fresh checker.
  int differences = 0, states = 0, collide = 0;
  for (const char* name : {"head_yaw_joint", "head_pitch_joint", "rightFinger2", "rightFinger1"}) {
    const int j = joint_index(name);
    q_model[j] = rng.Uniform(model.lower_limits()[j], model.upper_limits()[j]);
    checker.SetStationaryConfiguration(q_model);
    CollisionChecker fresh(model, geometry, acm, &world);
    fresh.SetStationaryConfiguration(q_model);
    auto fresh_ctx = fresh.MakeContext();
    for (int s = 0; s < 800; ++s) {
      const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
      const bool exhaustive = checker.CheckExhaustive(q, &ctx).in_collision;
      collide += exhaustive;
      differences += checker.Check(q, &ctx).in_collision != exhaustive;
      differences += fresh.Check(q, &fresh_ctx).in_collision != exhaustive;
      ++states;
    }
  }
  EXPECT_EQ(differences, 0) << "of " << states;
  EXPECT_GT(collide, states / 4);  // near the body: the tables are exercised
}

}  // namespace
}  // namespace shelly::collision
