#include "shelly/collision/geometry.h"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>
#include <gtest/gtest.h>

#include <fstream>

#include "random.h"
#include "shelly/collision/robot_geometry.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

std::string Temp(const std::string& name) { return ::testing::TempDir() + "/" + name; }

std::string ErrorOf(const std::string& path) {
  try {
    LoadMesh(path);
  } catch (const CollisionError& e) {
    return e.what();
  }
  return "";
}

TEST(LoadMeshTest, ReadsTheRobotsStlWithItsSize) {
  const TriangleMesh m = LoadMesh(std::string(SHELLY_MESH_DIR) + "/chest_screen.stl");
  EXPECT_EQ(m.triangles.size(), 12u);
  Eigen::Vector3d lo = m.vertices[0], hi = m.vertices[0];
  for (const auto& v : m.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  // 300 wide (y), 400 high (z), 50 thick (x) in REP 103.
  EXPECT_NEAR((hi - lo).x(), 0.05, 1e-6);
  EXPECT_NEAR((hi - lo).y(), 0.30, 1e-6);
  EXPECT_NEAR((hi - lo).z(), 0.40, 1e-6);
  const TriangleMesh scaled =
      LoadMesh(std::string(SHELLY_MESH_DIR) + "/chest_screen.stl", {2, 1, 1});
  EXPECT_NEAR(scaled.MaxRadius(), std::sqrt(0.05 * 0.05 + 0.15 * 0.15 + 0.2 * 0.2), 1e-6);
}

TEST(LoadMeshTest, MissingCorruptAndEmptyFilesNameTheFile) {
  EXPECT_NE(ErrorOf("/nonexistent/mesh.stl").find("'/nonexistent/mesh.stl' cannot be opened"),
            std::string::npos);
  const std::string corrupt = Temp("corrupt.stl");
  std::ofstream(corrupt) << "solid nonsense\n  facet normal oops\nendsolid\n";
  EXPECT_NE(ErrorOf(corrupt).find(corrupt), std::string::npos);
  const std::string empty = Temp("empty.stl");
  std::ofstream(empty).close();
  EXPECT_NE(ErrorOf(empty).find(empty), std::string::npos);
  const std::string no_triangles = Temp("none.stl");
  bench::WriteStl(TriangleMesh{}, no_triangles);
  EXPECT_NE(ErrorOf(no_triangles).find(no_triangles), std::string::npos);
  EXPECT_THROW(LoadMesh(std::string(SHELLY_MESH_DIR) + "/chest_screen.stl", {1, 0, 1}),
               CollisionError);
  EXPECT_THROW(MakeBvh(TriangleMesh{}, "nothing"), CollisionError);
}

// A vertex beyond 1000 m (after the scale) is a unit error naming the file and the vertex: a
// binary STL vertex at 1e38 m was read, and `shelly check` said free. 1000 m itself is read.
TEST(LoadMeshTest, AVertexBeyond1000MetresNamesTheFileAndTheVertex) {
  auto triangle = [](double x) {
    TriangleMesh m;
    m.vertices = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(0, x, 0)};
    m.triangles = {{0, 1, 2}};
    return m;
  };
  for (const double x : {1e38, 1e5, 1000.5, -1001.0}) {
    const std::string path = Temp("far.stl");
    bench::WriteStl(triangle(x), path);
    EXPECT_EQ(ErrorOf(path), "mesh file '" + path + "': vertex 2 is beyond 1000 m (scaled)") << x;
  }
  const std::string at = Temp("at.stl");
  bench::WriteStl(triangle(1000.0), at);
  EXPECT_EQ(ErrorOf(at), "");
  // The scale counts: 0.6 m times 2000 is 1200 m.
  const std::string near = Temp("near.stl");
  bench::WriteStl(triangle(0.6), near);
  EXPECT_NO_THROW(LoadMesh(near, {1, 1, 1}));
  try {
    LoadMesh(near, {1, 2000, 1});
    ADD_FAILURE() << "a vertex scaled to 1200 m was read";
  } catch (const CollisionError& e) {
    EXPECT_STREQ(e.what(), ("mesh file '" + near + "': vertex 2 is beyond 1000 m (scaled)").c_str());
  }
}

// A sphere that counts FCL's writes of its local bounding box.
class CountingSphere : public fcl::Sphered {
 public:
  using fcl::Sphered::Sphered;
  void computeLocalAABB() override {
    ++local_aabb_writes;
    fcl::Sphered::computeLocalAABB();
  }
  int local_aabb_writes = 0;
};

TEST(CollisionShapeTest, TheLocalBoundingBoxIsWrittenOnceAndCopiesWriteNothing) {
  auto sphere = std::make_shared<CountingSphere>(0.1);
  const CountingSphere* watched = sphere.get();
  const CollisionShape shape(sphere);
  sphere.reset();
  EXPECT_EQ(watched->local_aabb_writes, 1);  // FCL's CollisionObject constructor, at load
  EXPECT_EQ(&shape.geometry(), watched);
  // What a Context does: copy the object, move it, query it.
  fcl::CollisionObjectd a = shape.object();
  fcl::CollisionObjectd b(shape.object());
  fcl::Transform3d T = fcl::Transform3d::Identity();
  T.translation() << 0.15, 0.0, 0.0;
  b.setTransform(T);
  b.computeAABB();
  EXPECT_NEAR(b.getAABB().min_.x(), 0.05, 1e-12);  // the copy's box is the sphere's, moved
  EXPECT_NEAR(b.getAABB().max_.x(), 0.25, 1e-12);
  fcl::CollisionRequestd creq;
  fcl::CollisionResultd cres;
  fcl::collide(&a, &b, creq, cres);
  EXPECT_TRUE(cres.isCollision());
  fcl::DistanceRequestd dreq;
  fcl::DistanceResultd dres;
  fcl::distance(&a, &b, dreq, dres);
  EXPECT_EQ(watched->local_aabb_writes, 1);
  EXPECT_THROW(CollisionShape(nullptr), CollisionError);
}

TEST(RobotGeometryTest, AMissingLinkMeshNamesTheLinkAndTheFile) {
  const std::string urdf =
      "<robot name='r'><link name='base'/><link name='arm'><collision><geometry>"
      "<mesh filename='missing_arm.stl'/></geometry></collision></link>"
      "<joint name='j' type='fixed'><parent link='base'/><child link='arm'/></joint></robot>";
  const ik::RobotModel model = ik::RobotModel::FromUrdfString(urdf, "r.urdf", "/nonexistent_dir");
  try {
    RobotGeometry::Load(model);
    FAIL();
  } catch (const CollisionError& e) {
    EXPECT_NE(std::string(e.what()).find("link 'arm'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/nonexistent_dir/missing_arm.stl"), std::string::npos)
        << e.what();
  }
}

TEST(RobotGeometryTest, EveryShellyLinkWithAMeshBecomesABody) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotGeometry g = RobotGeometry::Load(model);
  EXPECT_EQ(g.bodies().size(), 23u);  // 22 and the second tag plate
  EXPECT_THROW(g.body_index("grabPositionHandR"), CollisionError);  // a frame, no geometry
  const int wrist2 = model.link_index("rightWrist2_link");
  EXPECT_EQ(g.GeometricParentLink(model, model.link_index("rightFinger1_link")), wrist2);
  // torso hangs under frame-only links (base_body, base_trans): its geometric parent is base_link.
  EXPECT_EQ(g.GeometricParentLink(model, model.link_index("torso")), model.link_index("base_link"));
}

// ----------------------------------------------------------- brute force: triangle vs triangle
// Independent of FCL: two triangles intersect iff an edge of one crosses the other (generic
// position; coplanar pairs have measure zero under random poses).
bool SegmentHitsTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                         const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         const Eigen::Vector3d& c) {
  const Eigen::Vector3d d = q - p, e1 = b - a, e2 = c - a;
  const Eigen::Vector3d h = d.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-15) return false;
  const Eigen::Vector3d s = p - a;
  const double u = s.dot(h) / det;
  if (u < 0 || u > 1) return false;
  const Eigen::Vector3d k = s.cross(e1);
  const double v = d.dot(k) / det;
  if (v < 0 || u + v > 1) return false;
  const double t = e2.dot(k) / det;
  return t >= 0 && t <= 1;
}

bool TrianglesIntersect(const std::array<Eigen::Vector3d, 3>& A,
                        const std::array<Eigen::Vector3d, 3>& B) {
  for (int i = 0; i < 3; ++i) {
    if (SegmentHitsTriangle(A[i], A[(i + 1) % 3], B[0], B[1], B[2])) return true;
    if (SegmentHitsTriangle(B[i], B[(i + 1) % 3], A[0], A[1], A[2])) return true;
  }
  return false;
}

bool BruteForceMeshesIntersect(const TriangleMesh& a, const Eigen::Isometry3d& X_a,
                               const TriangleMesh& b, const Eigen::Isometry3d& X_b) {
  for (const auto& ta : a.triangles) {
    const std::array<Eigen::Vector3d, 3> A = {X_a * a.vertices[ta[0]], X_a * a.vertices[ta[1]],
                                              X_a * a.vertices[ta[2]]};
    for (const auto& tb : b.triangles) {
      const std::array<Eigen::Vector3d, 3> B = {X_b * b.vertices[tb[0]], X_b * b.vertices[tb[1]],
                                                X_b * b.vertices[tb[2]]};
      if (TrianglesIntersect(A, B)) return true;
    }
  }
  return false;
}

TEST(BruteForceCrossCheck, FclMeshCollisionEqualsTriangleByTriangleTest) {
  // Small meshes of the robot (a finger and the wrist-1 link) against a box, random poses.
  const TriangleMesh finger = LoadMesh(std::string(SHELLY_MESH_DIR) + "/rightFinger1_link.stl");
  const TriangleMesh wrist = LoadMesh(std::string(SHELLY_MESH_DIR) + "/rightWrist1_link.stl");
  const TriangleMesh box = BoxMesh({0.05, 0.03, 0.02});
  test::Rng rng(17);
  int hits = 0;
  for (const TriangleMesh* other : {&finger, &wrist}) {
    fcl::CollisionObjectd oa(MakeBvh(box, "box")->object()), ob(MakeBvh(*other, "other")->object());
    for (int s = 0; s < 1500; ++s) {
      Eigen::Isometry3d X_a = Eigen::Isometry3d::Identity(), X_b = Eigen::Isometry3d::Identity();
      X_a.linear() = Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                                        rng.Uniform(-1, 1))
                         .normalized()
                         .toRotationMatrix();
      X_b.linear() = Eigen::Quaterniond(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                                        rng.Uniform(-1, 1))
                         .normalized()
                         .toRotationMatrix();
      X_b.translation() = Eigen::Vector3d(rng.Uniform(-0.08, 0.08), rng.Uniform(-0.08, 0.08),
                                          rng.Uniform(-0.05, 0.12));
      fcl::Transform3d Ta = fcl::Transform3d::Identity(), Tb = fcl::Transform3d::Identity();
      Ta.linear() = X_a.linear();
      Tb.linear() = X_b.linear();
      Tb.translation() = X_b.translation();
      oa.setTransform(Ta);
      ob.setTransform(Tb);
      fcl::CollisionRequestd req;
      fcl::CollisionResultd res;
      fcl::collide(&oa, &ob, req, res);
      const bool brute = BruteForceMeshesIntersect(box, X_a, *other, X_b);
      ASSERT_EQ(res.isCollision(), brute) << "sample " << s;
      hits += brute;
    }
  }
  EXPECT_GT(hits, 200);  // both outcomes exercised
  EXPECT_LT(hits, 2800);
}

}  // namespace
}  // namespace shelly::collision
