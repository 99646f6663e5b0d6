// `shelly bench collision`: median time of one full right-arm state check over seeded random
// configurations, against (a) the robot itself, (b) the robot (chest screen included) and a
// table, (c) the robot and an OctoMap of a tabletop at 1 cm; and the agreement of the culled
// check with the exhaustive narrowphase and of the primitive table with its mesh.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "shelly/collision/collision_checker.h"

namespace shelly::collision::bench {

struct CollisionBenchOptions {
  std::string urdf_path;
  std::string acm_path;
  int samples = 10000;  ///< >= 1
  std::uint64_t seed = 1;
  double octree_resolution = 0.01;  ///< m
  std::string temp_dir = "/tmp";    ///< where the table mesh is written (one file per process, removed once loaded)
};

struct CaseStats {
  std::string name;  ///< "self", "scene", "octomap", "scene_mesh"
  int samples = 0;
  int colliding = 0;
  double median_us = 0.0;       ///< all samples
  double median_free_us = 0.0;  ///< free samples only (a check that finds nothing sees every pair)
  double mean_us = 0.0;
  int mismatches_vs_exhaustive = 0;  ///< culled (and pre-checked) check != every pair through FCL
  double median_plain_us = 0.0;       ///< the same states, sphere pre-check off (FCL alone)
  double median_free_plain_us = 0.0;
};

/// Free states only: `states` seeded uniform configurations free in the case's scene
/// (rejection sampling), each checked with the sphere pre-check and with FCL alone.
struct FreeStats {
  std::string name;  ///< "scene" (table + screen + cup as boxes), "octomap" (the tabletop cells)
  int states = 0;
  double median_us = 0.0;        ///< full check, sphere pre-check on
  double median_plain_us = 0.0;  ///< the same states, FCL alone
  int decided_by_spheres = 0;    ///< states for which no pair reached FCL
  int mismatches_vs_exhaustive = 0;
};

struct CollisionBenchReport {
  std::vector<CaseStats> cases;
  std::vector<FreeStats> free_cases;  ///< "scene", "octomap"
  /// Pre-checked Check != CheckExhaustive, over every state of every case and free set.
  int precheck_mismatches = 0;
  int primitive_vs_mesh_mismatches = 0;  ///< table as boxes vs table as a mesh file
  int octree_cells = 0;
  /// The self checker's apart-proofs (CollisionChecker::ApartProofs): proven pairs are skipped.
  std::vector<ApartProof> apart_proofs;
};

using CollisionProgressFn = std::function<void(const std::string&, int, int)>;

CollisionBenchReport RunCollisionBenchmark(const CollisionBenchOptions& options,
                                           const CollisionProgressFn& progress = {});

}  // namespace shelly::collision::bench
