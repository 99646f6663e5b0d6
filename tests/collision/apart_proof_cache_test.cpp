// The apart-proof cache (CollisionChecker::ApartProofSearches, collision_checker.h): proofs are
// shared by content, not by shape object. Two RobotGeometry loads of the same model (distinct
// shape objects) share every proof, and the second checker's proofs and answers are the first's
// (and CheckExhaustive's); a model whose one mesh differs by one vertex searches that mesh's
// pairs again; checkers built from several threads at once agree with one built alone. Each
// test uses a padding of its own, so no other test's checker has searched its content.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <thread>

#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

struct Loaded {
  ik::RobotModel model;
  std::shared_ptr<const RobotGeometry> geometry;
  AllowedCollisionMatrix acm;
  explicit Loaded(ik::RobotModel m)
      : model(std::move(m)),
        geometry(std::make_shared<const RobotGeometry>(RobotGeometry::Load(model))),
        acm(AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model)) {}
};

Loaded Shelly() { return Loaded(ik::RobotModel::FromUrdfFile(SHELLY_URDF)); }

CheckerOptions Padded(double padding_m) {
  CheckerOptions o;
  o.default_padding_m = padding_m;
  return o;
}

bool SameCells(const std::vector<ApartProofCell>& a, const std::vector<ApartProofCell>& b) {
  if (a.size() != b.size()) return false;
  for (size_t k = 0; k < a.size(); ++k) {
    if (a[k].center_rad != b[k].center_rad || a[k].half_width_rad != b[k].half_width_rad ||
        a[k].clearance_m != b[k].clearance_m || a[k].bound_m != b[k].bound_m)
      return false;
  }
  return true;
}

// Every field of the two proofs equal (exactly).
void ExpectSameProof(const ApartProof& a, const ApartProof& b) {
  SCOPED_TRACE(a.link_a + " / " + a.link_b);
  EXPECT_EQ(a.body_a, b.body_a);
  EXPECT_EQ(a.body_b, b.body_b);
  EXPECT_EQ(a.link_a, b.link_a);
  EXPECT_EQ(a.link_b, b.link_b);
  EXPECT_EQ(a.joints, b.joints);
  EXPECT_EQ(a.lower, b.lower);
  EXPECT_EQ(a.upper, b.upper);
  EXPECT_EQ(a.reach_m, b.reach_m);
  EXPECT_EQ(a.padding_m, b.padding_m);
  EXPECT_EQ(a.proven, b.proven);
  EXPECT_EQ(a.reason, b.reason);
  EXPECT_EQ(a.failed_at_rad, b.failed_at_rad);
  EXPECT_TRUE(SameCells(a.cells, b.cells));
  EXPECT_EQ(a.evaluations, b.evaluations);
  ASSERT_EQ(a.partial.size(), b.partial.size());
  for (size_t k = 0; k < a.partial.size(); ++k) {
    EXPECT_EQ(a.partial[k].first_child, b.partial[k].first_child);
    EXPECT_EQ(a.partial[k].parts, b.partial[k].parts);
    EXPECT_EQ(a.partial[k].lower_rad, b.partial[k].lower_rad);
    EXPECT_EQ(a.partial[k].width_rad, b.partial[k].width_rad);
    EXPECT_EQ(a.partial[k].cell, b.partial[k].cell);
  }
  EXPECT_TRUE(SameCells(a.partial_cells, b.partial_cells));
  EXPECT_EQ(a.partial_fraction, b.partial_fraction);
  EXPECT_EQ(a.partial_evaluations, b.partial_evaluations);
}

void ExpectSameProofs(const std::vector<ApartProof>& a, const std::vector<ApartProof>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) ExpectSameProof(a[k], b[k]);
}

TEST(ApartProofCacheTest, ASecondLoadOfTheModelSearchesNothingAndAnswersAsTheFirst) {
  const Loaded one = Shelly(), two = Shelly();
  ASSERT_EQ(one.geometry->bodies().size(), two.geometry->bodies().size());
  for (size_t k = 0; k < one.geometry->bodies().size(); ++k)
    ASSERT_NE(one.geometry->bodies()[k].geometry, two.geometry->bodies()[k].geometry);
  const CheckerOptions options = Padded(0.0011);
  const long before = CollisionChecker::ApartProofSearches();
  const CollisionChecker first(one.model, one.geometry, one.acm, nullptr, options);
  const std::vector<ApartProof> a = first.ApartProofs();
  const long searched = CollisionChecker::ApartProofSearches() - before;
  // Every pair tried was searched once (no other checker had this padding), and all of them fit
  // in the cache: the second checker, over other shape objects, searches none.
  EXPECT_EQ(searched, static_cast<long>(a.size()));
  EXPECT_GT(CollisionChecker::ApartProofCacheBytes(), 0u);
  EXPECT_LE(CollisionChecker::ApartProofCacheBytes(), CollisionChecker::kApartProofCacheBytes);
  const CollisionChecker second(two.model, two.geometry, two.acm, nullptr, options);
  const std::vector<ApartProof> b = second.ApartProofs();
  EXPECT_EQ(CollisionChecker::ApartProofSearches() - before, searched);
  ExpectSameProofs(a, b);
  int proven = 0;
  for (const ApartProof& p : b) {
    proven += p.proven;
    std::printf("%s / %s: %s, %d + %d evaluations\n", p.link_a.c_str(), p.link_b.c_str(),
                p.proven ? "proven" : "refused", p.evaluations, p.partial_evaluations);
  }
  EXPECT_GT(proven, 0);
  std::printf("%zu pairs tried, %d proven, %ld searches for two loads, cache %zu bytes\n", a.size(),
              proven, CollisionChecker::ApartProofSearches() - before,
              CollisionChecker::ApartProofCacheBytes());

  // The same answers: Check by both checkers and CheckExhaustive, on seeded states.
  auto ctx1 = first.MakeContext(), ctx2 = second.MakeContext(), ref = second.MakeContext();
  const ik::KinematicChain& chain = second.chain();
  test::Rng rng(10);
  int differs = 0, colliding = 0;
  for (int s = 0; s < 1000; ++s) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    const bool c1 = first.Check(q, &ctx1).in_collision;
    const bool c2 = second.Check(q, &ctx2).in_collision;
    const bool exact = second.CheckExhaustive(q, &ref).in_collision;
    differs += c1 != c2 || c2 != exact;
    colliding += exact;
  }
  EXPECT_EQ(differs, 0);
  EXPECT_GT(colliding, 0);
  EXPECT_LT(colliding, 1000);
}

// The model with `link`'s collision mesh replaced by `mesh` (written to a temporary STL).
Loaded WithMesh(const std::string& link, const TriangleMesh& mesh, const std::string& name) {
  const std::string path = ::testing::TempDir() + "/" + name + ".stl";
  bench::WriteStl(mesh, path);
  std::ifstream in(SHELLY_URDF);
  std::stringstream text;
  text << in.rdbuf();
  std::string xml = text.str();
  const std::string from = "stl/" + link + ".stl";
  size_t replaced = 0;
  for (size_t at = xml.find(from); at != std::string::npos; at = xml.find(from, at + path.size())) {
    xml.replace(at, from.size(), path);
    ++replaced;
  }
  EXPECT_GT(replaced, 0u) << from;
  const std::string urdf = SHELLY_URDF;
  return Loaded(ik::RobotModel::FromUrdfString(xml, name, urdf.substr(0, urdf.rfind('/'))));
}

TEST(ApartProofCacheTest, AMeshThatDiffersByOneVertexIsSearchedAgain) {
  const std::string link = "rightElbow_link";
  const std::string urdf = SHELLY_URDF;
  const TriangleMesh original = LoadMesh(urdf.substr(0, urdf.rfind('/')) + "/stl/" + link + ".stl");
  const CheckerOptions options = Padded(0.0012);
  const Loaded shelly = Shelly();
  const CollisionChecker first(shelly.model, shelly.geometry, shelly.acm, nullptr, options);
  const std::vector<ApartProof> a = first.ApartProofs();
  size_t with_link = 0;
  for (const ApartProof& p : a) with_link += p.link_a == link || p.link_b == link;
  ASSERT_GT(with_link, 0u);

  // The mesh written and read back unchanged (binary STL holds the floats it was read from):
  // the same content, nothing searched.
  const long before_copy = CollisionChecker::ApartProofSearches();
  const Loaded copy = WithMesh(link, original, "copy");
  const CollisionChecker same(copy.model, copy.geometry, copy.acm, nullptr, options);
  ExpectSameProofs(a, same.ApartProofs());
  EXPECT_EQ(CollisionChecker::ApartProofSearches(), before_copy);

  // One vertex moved by 1 µm (not the farthest one, so the body's radius stays): every pair of
  // that body is searched again, and only those.
  TriangleMesh moved = original;
  size_t farthest = 0;
  for (size_t v = 0; v < moved.vertices.size(); ++v) {
    if (moved.vertices[v].norm() > moved.vertices[farthest].norm()) farthest = v;
  }
  const size_t v = farthest == 0 ? 1 : 0;
  moved.vertices[v] *= 1.0 - 1e-6 / moved.vertices[v].norm();
  const Loaded other = WithMesh(link, moved, "moved");
  const int body = other.geometry->body_index(link);
  ASSERT_EQ(other.geometry->bodies()[body].radius_m, shelly.geometry->bodies()[body].radius_m);
  const long before_moved = CollisionChecker::ApartProofSearches();
  const CollisionChecker changed(other.model, other.geometry, other.acm, nullptr, options);
  const std::vector<ApartProof> c = changed.ApartProofs();
  EXPECT_EQ(CollisionChecker::ApartProofSearches() - before_moved, static_cast<long>(with_link));
  std::printf("%s: %zu of %zu pairs searched again\n", link.c_str(), with_link, a.size());
  ASSERT_EQ(c.size(), a.size());
  for (size_t k = 0; k < c.size(); ++k) {
    if (c[k].link_a != link && c[k].link_b != link) ExpectSameProof(a[k], c[k]);
  }
}

// Checkers built from four threads at once, each over its own load of the model, get the
// proofs of a checker built alone afterwards, which then searches nothing.
TEST(ApartProofCacheTest, CheckersBuiltFromSeveralThreadsAgree) {
  const CheckerOptions options = Padded(0.0013);
  std::vector<Loaded> loads;
  for (int t = 0; t < 4; ++t) loads.push_back(Shelly());
  std::vector<std::vector<ApartProof>> got(loads.size());
  std::vector<std::thread> threads;
  for (size_t t = 0; t < loads.size(); ++t) {
    threads.emplace_back([&, t] {
      const CollisionChecker checker(loads[t].model, loads[t].geometry, loads[t].acm, nullptr, options);
      got[t] = checker.ApartProofs();
    });
  }
  for (std::thread& th : threads) th.join();
  const long before = CollisionChecker::ApartProofSearches();
  const Loaded alone = Shelly();
  const CollisionChecker checker(alone.model, alone.geometry, alone.acm, nullptr, options);
  const std::vector<ApartProof> expected = checker.ApartProofs();
  EXPECT_EQ(CollisionChecker::ApartProofSearches(), before);
  for (const auto& proofs : got) ExpectSameProofs(expected, proofs);
}

}  // namespace
}  // namespace shelly::collision
