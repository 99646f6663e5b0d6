// The self-filter's padding: every point within the padding of a link's surface lies inside the
// padded link (winding number, independent of how the padding is built), on every Shelly mesh.
#include "shelly/perception/mesh_padding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "random.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::perception {
namespace {

using collision::TriangleMesh;

// Generalised winding number of a closed mesh around x (van Oosterom & Strackee's solid angle
// of each triangle): 1 inside one shell, 0 outside all, the number of shells containing x.
double WindingNumber(const TriangleMesh& m, const Eigen::Vector3d& x) {
  double sum = 0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]] - x, b = m.vertices[t[1]] - x,
                          c = m.vertices[t[2]] - x;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    sum += 2 * std::atan2(num, den);
  }
  return sum / (4 * M_PI);
}

double Support(const TriangleMesh& m, const Eigen::Vector3d& dir) {
  double h = -1e300;
  for (const auto& v : m.vertices) h = std::max(h, dir.dot(v));
  return h;
}

// Seeded points at distance <= p from the surface of m: a uniform surface point plus a uniform
// point of the ball of radius p, and (the hard cases) vertices and edge points plus a vector of
// length p in a random direction.
std::vector<Eigen::Vector3d> PointsNearSurface(const TriangleMesh& m, double p, int count,
                                               std::uint64_t seed) {
  test::Rng rng(seed);
  std::vector<double> cumulative;
  double total = 0;
  for (const auto& t : m.triangles) {
    total +=
        0.5 *
        (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm();
    cumulative.push_back(total);
  }
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < count; ++k) {
    const double pick = rng.Uniform(0, total);
    const size_t ti =
        std::min(cumulative.size() - 1,
                 static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), pick) -
                                     cumulative.begin()));
    const auto& t = m.triangles[ti];
    double r1 = rng.Uniform01(), r2 = rng.Uniform01();
    if (r1 + r2 > 1) {
      r1 = 1 - r1;
      r2 = 1 - r2;
    }
    const Eigen::Vector3d& a = m.vertices[t[0]];
    const Eigen::Vector3d& b = m.vertices[t[1]];
    const Eigen::Vector3d& c = m.vertices[t[2]];
    Eigen::Vector3d s;
    double r;
    switch (k % 4) {
      case 0:  // a vertex, at distance p
        s = m.vertices[t[k / 4 % 3]];
        r = p;
        break;
      case 1:  // an edge point, at distance p
        s = a + r1 * (b - a);
        r = p;
        break;
      default:  // anywhere within p
        s = a + r1 * (b - a) + r2 * (c - a);
        r = p * std::cbrt(rng.Uniform01());
    }
    out.push_back(s + r * rng.UnitVector());
  }
  return out;
}

TEST(MeshPaddingTest, BoxGrowsByExactlyThePaddingOnEveryFace) {
  const TriangleMesh box = collision::BoxMesh({0.085, 0.085, 0.003}, {0.01, -0.02, 0.03});
  const TriangleMesh padded = PadConvexShells(box, 0.02, "plate");
  ASSERT_EQ(padded.triangles, box.triangles);
  const TriangleMesh expected = collision::BoxMesh({0.125, 0.125, 0.043}, {0.01, -0.02, 0.03});
  for (size_t i = 0; i < box.vertices.size(); ++i) {
    // BoxMesh's vertex order depends only on the signs, so vertex i is the same corner.
    EXPECT_LT((padded.vertices[i] - expected.vertices[i]).norm(), 1e-12) << i;
  }
  const TriangleMesh same = PadConvexShells(box, 0.0, "plate");
  for (size_t i = 0; i < box.vertices.size(); ++i)
    EXPECT_LT((same.vertices[i] - box.vertices[i]).norm(), 1e-15);
}

// Every Shelly link mesh, as the self-filter pads it (RobotRenderModel::Padded).
TEST(MeshPaddingTest, EveryPointWithinThePaddingOfEveryLinkIsInsideThePaddedLink) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotRenderModel robot = RobotRenderModel::Load(model);
  const double p = 0.02;
  const RobotRenderModel padded = robot.Padded(p);
  const RobotRenderModel short_padded = robot.Padded(0.9 * p);
  ASSERT_EQ(padded.num_parts(), robot.num_parts());
  ASSERT_GE(robot.num_parts(), 20);
  test::Rng dirs(3);
  for (int k = 0; k < robot.num_parts(); ++k) {
    const TriangleMesh& original = robot.part_mesh(k);
    const TriangleMesh& pad = padded.part_mesh(k);
    const std::string& name = robot.part_path(k);
    int outside = 0, outside_short = 0, inside_original = 0;
    const auto points = PointsNearSurface(original, p, 4000, 100 + static_cast<std::uint64_t>(k));
    for (const auto& x : points) {
      outside += WindingNumber(pad, x) < 0.5;
      outside_short += WindingNumber(short_padded.part_mesh(k), x) < 0.5;
      inside_original += WindingNumber(original, x) > 0.5;
    }
    EXPECT_EQ(outside, 0) << name;
    // The samples reach the padded surface: 10 % less padding leaves some of them out, and
    // about half of them are outside the original (the test is not passed by points inside it).
    EXPECT_GT(outside_short, 0) << name;
    EXPECT_LT(inside_original, static_cast<int>(points.size() * 0.8)) << name;
    // Support functions (the measure): growth >= p in every direction, and exactly p
    // near the faces (the minimum over random directions).
    double min_growth = 1e300;
    for (int s = 0; s < 2000; ++s) {
      const Eigen::Vector3d d = dirs.UnitVector();
      min_growth = std::min(min_growth, Support(pad, d) - Support(original, d));
    }
    std::printf("%-45s min support growth %.4f mm\n", name.substr(name.rfind('/') + 1).c_str(),
                1e3 * min_growth);
    EXPECT_GE(min_growth, p - 1e-9) << name;
    EXPECT_LT(min_growth, 1.2 * p) << name;  // and not much more: the offset is tight
  }
}

TEST(MeshPaddingTest, OpenNonConvexAndNegativeInputAreErrorsNamingTheMesh) {
  const TriangleMesh box = collision::BoxMesh({0.1, 0.1, 0.1});
  auto error_of = [](const TriangleMesh& m, double p) {
    try {
      PadConvexShells(m, p, "meshes/x.stl");
    } catch (const PerceptionError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  TriangleMesh open = box;
  open.triangles.pop_back();
  EXPECT_NE(error_of(open, 0.02).find("meshes/x.stl"), std::string::npos);
  EXPECT_NE(error_of(open, 0.02).find("not closed"), std::string::npos);
  TriangleMesh dented = box;
  dented.vertices[0] *= 0.2;  // a corner pushed in: its three faces fold inwards
  EXPECT_NE(error_of(dented, 0.02).find("not convex"), std::string::npos);
  EXPECT_NE(error_of(box, -0.01).find("padding_m"), std::string::npos);
  EXPECT_NE(error_of(box, std::nan("")).find("padding_m"), std::string::npos);
  // A pyramid whose apex has four unequal faces: their shifted planes do not meet in a point.
  TriangleMesh pyramid;
  pyramid.vertices = {
      {-0.05, -0.05, 0}, {0.05, -0.05, 0}, {0.05, 0.05, 0}, {-0.05, 0.05, 0}, {0.01, 0.02, 0.1}};
  pyramid.triangles = {{0, 2, 1}, {0, 3, 2}, {0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}};
  EXPECT_NE(error_of(pyramid, 0.02).find("do not meet in one point"), std::string::npos)
      << error_of(pyramid, 0.02);
  EXPECT_EQ(error_of(pyramid, 0.0), "");  // unpadded, they do
  // Two separate boxes are two shells, each padded on its own.
  TriangleMesh two = box;
  const TriangleMesh other = collision::BoxMesh({0.1, 0.1, 0.1}, {0.5, 0, 0});
  for (const auto& v : other.vertices) two.vertices.push_back(v);
  for (const auto& t : other.triangles)
    two.triangles.push_back(t + Eigen::Vector3i::Constant(static_cast<int>(box.vertices.size())));
  const TriangleMesh padded = PadConvexShells(two, 0.01, "two");
  EXPECT_NEAR(Support(padded, Eigen::Vector3d::UnitX()), 0.56, 1e-12);
  EXPECT_NEAR(Support(padded, -Eigen::Vector3d::UnitX()), 0.06, 1e-12);
  EXPECT_NEAR(WindingNumber(padded, Eigen::Vector3d(0.25, 0, 0)), 0.0, 1e-9);  // gap stays
}

}  // namespace
}  // namespace shelly::perception
