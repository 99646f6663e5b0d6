// The apart-proof cache (CollisionChecker::ApartProofSearches, collision_checker.h): proofs are
// shared by content, not by shape object. Two RobotGeometry loads of the same model (distinct
// shape objects) share every proof, and the second checker's proofs and answers are the first's
// (and CheckExhaustive's); a model whose one mesh differs by one vertex searches that mesh's
// pairs again; checkers built from several threads at once agree with one built alone. Each
// test uses a padding of its own, so no other test's checker has searched its content. Forced
// hash collisions and small bounds (CollisionChecker::SetApartProofCacheHooksForTest) check that
// the full comparison decides and that the bounds hold, the oldest entries evicted first.
#include <gtest/gtest.h>

#include <algorithm>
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

// Sets the cache's test hooks for one scope, and puts the previous ones back.
struct HooksFor {
  CollisionChecker::ApartProofCacheHooks previous;
  explicit HooksFor(const CollisionChecker::ApartProofCacheHooks& hooks)
      : previous(CollisionChecker::SetApartProofCacheHooksForTest(hooks)) {}
  ~HooksFor() { CollisionChecker::SetApartProofCacheHooksForTest(previous); }
};

// The claim "a hash collision never reuses another pair's proof" (collision_checker.cpp): with
// every content hash forced equal, every lookup meets hash-equal candidates of other pairs and
// other meshes, and only the full comparison of key and shapes tells them apart. A second load
// of the model still searches nothing; a mesh with one vertex moved outward (its body's radius
// kept, so the key is the same and only the shape comparison differs) is searched again for
// exactly its pairs, and that checker answers as CheckExhaustive on seeded states.
TEST(ApartProofCacheTest, AHashCollisionNeverReusesAnotherShapesProof) {
  CollisionChecker::ApartProofCacheHooks hooks;
  hooks.constant_hash = true;
  const HooksFor scoped(hooks);
  const std::string link = "rightElbow_link";
  const std::string urdf = SHELLY_URDF;
  const TriangleMesh original = LoadMesh(urdf.substr(0, urdf.rfind('/')) + "/stl/" + link + ".stl");
  const CheckerOptions options = Padded(0.0021);
  const Loaded one = Shelly(), two = Shelly();
  const long before = CollisionChecker::ApartProofSearches();
  const CollisionChecker first(one.model, one.geometry, one.acm, nullptr, options);
  const std::vector<ApartProof> a = first.ApartProofs();
  EXPECT_EQ(CollisionChecker::ApartProofSearches() - before, static_cast<long>(a.size()));
  const CollisionChecker second(two.model, two.geometry, two.acm, nullptr, options);
  ExpectSameProofs(a, second.ApartProofs());
  EXPECT_EQ(CollisionChecker::ApartProofSearches() - before, static_cast<long>(a.size()));
  size_t with_link = 0;
  for (const ApartProof& p : a) with_link += p.link_a == link || p.link_b == link;
  ASSERT_GT(with_link, 0u);

  // The vertex of median distance from the link's origin moved halfway to the farthest one's
  // distance, along its own direction.
  std::vector<size_t> order(original.vertices.size());
  for (size_t v = 0; v < order.size(); ++v) order[v] = v;
  std::sort(order.begin(), order.end(),
            [&](size_t x, size_t y) { return original.vertices[x].norm() < original.vertices[y].norm(); });
  const size_t v = order[order.size() / 2];
  const double far_m = original.vertices[order.back()].norm();
  TriangleMesh moved = original;
  moved.vertices[v] *= 0.5 * (1.0 + far_m / moved.vertices[v].norm());
  ASSERT_GT((moved.vertices[v] - original.vertices[v]).norm(), 1e-3);
  const Loaded other = WithMesh(link, moved, "moved_far");
  const int body = other.geometry->body_index(link);
  ASSERT_EQ(other.geometry->bodies()[body].radius_m, one.geometry->bodies()[body].radius_m);
  const long before_moved = CollisionChecker::ApartProofSearches();
  const CollisionChecker changed(other.model, other.geometry, other.acm, nullptr, options);
  const std::vector<ApartProof> c = changed.ApartProofs();
  EXPECT_EQ(CollisionChecker::ApartProofSearches() - before_moved, static_cast<long>(with_link));
  ASSERT_EQ(c.size(), a.size());
  for (size_t k = 0; k < c.size(); ++k) {
    if (c[k].link_a != link && c[k].link_b != link) ExpectSameProof(a[k], c[k]);
  }
  auto ctx = changed.MakeContext(), ref = changed.MakeContext();
  const ik::KinematicChain& chain = changed.chain();
  test::Rng rng(21);
  int differs = 0;
  for (int s = 0; s < 1000; ++s) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    differs += changed.Check(q, &ctx).in_collision != changed.CheckExhaustive(q, &ref).in_collision;
  }
  EXPECT_EQ(differs, 0);
}

// The bounds and the eviction (oldest first): with at most 2 entries, a model's 6 pairs evict
// each other, so a second checker searches every pair again (and gets the same proofs); with a
// byte bound smaller than one proof, one entry (the newest) stays; back at the defaults, the
// newest pair is found and the others searched, and then a further checker searches nothing.
TEST(ApartProofCacheTest, TheCacheKeepsItsBoundsAndEvictsTheOldestFirst) {
  EXPECT_EQ(CollisionChecker::kApartProofCacheEntries, 256u);
  EXPECT_EQ(CollisionChecker::kApartProofCacheBytes, size_t{64} << 20);
  const CheckerOptions options = Padded(0.0022);
  const Loaded shelly = Shelly();
  const auto searches = [&] {
    const long before = CollisionChecker::ApartProofSearches();
    const CollisionChecker checker(shelly.model, shelly.geometry, shelly.acm, nullptr, options);
    const std::vector<ApartProof> proofs = checker.ApartProofs();
    return std::make_pair(CollisionChecker::ApartProofSearches() - before, proofs);
  };
  CollisionChecker::ApartProofCacheHooks two_entries;
  two_entries.max_entries = 2;
  std::pair<long, std::vector<ApartProof>> first, again;
  {
    const HooksFor scoped(two_entries);
    first = searches();
    const long n = static_cast<long>(first.second.size());
    ASSERT_GT(n, 2);
    EXPECT_EQ(first.first, n);
    EXPECT_EQ(CollisionChecker::ApartProofCacheEntries(), 2u);
    again = searches();
    EXPECT_EQ(again.first, n);
    ExpectSameProofs(first.second, again.second);
    EXPECT_EQ(CollisionChecker::ApartProofCacheEntries(), 2u);
  }
  const long n = static_cast<long>(first.second.size());
  {
    CollisionChecker::ApartProofCacheHooks one_byte;
    one_byte.max_bytes = 1;
    const HooksFor scoped(one_byte);
    EXPECT_EQ(searches().first, n);
    EXPECT_EQ(CollisionChecker::ApartProofCacheEntries(), 1u);
    EXPECT_GT(CollisionChecker::ApartProofCacheBytes(), 1u);  // the one entry, larger than the bound
  }
  // The defaults again: the one entry left is the last pair's.
  EXPECT_EQ(searches().first, n - 1);
  EXPECT_EQ(CollisionChecker::ApartProofCacheEntries(), static_cast<size_t>(n));
  EXPECT_LE(CollisionChecker::ApartProofCacheBytes(), CollisionChecker::kApartProofCacheBytes);
  const auto last = searches();
  EXPECT_EQ(last.first, 0);
  ExpectSameProofs(first.second, last.second);
}

}  // namespace
}  // namespace shelly::collision
