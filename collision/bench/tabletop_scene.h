// The standard tabletop used by the collision tests and `shelly bench collision`: a table in
// front of Shelly's right arm, the same geometry as primitives, as one mesh file, or as the
// occupied cells of an OctoMap. Metres, robot root frame (base_link: x forward, y left, z up).
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "shelly/collision/geometry.h"
#include "shelly/collision/world.h"

namespace octomap {
class OcTree;
}  // namespace octomap

namespace shelly::collision::bench {

enum class Representation { kPrimitives, kMesh, kOcTree };
const char* ToString(Representation representation);
/// Its name (GoogleTest prints parameters with it instead of their bytes).
inline void PrintTo(Representation representation, std::ostream* os) {
  *os << ToString(representation);
}

struct Box {
  Eigen::Vector3d size;    ///< full size, m
  Eigen::Vector3d center;  ///< in W, m (axis-aligned)
};

struct TabletopSpec {
  Eigen::Vector2d center_xy{0.55, -0.15};  ///< table centre, m
  Eigen::Vector2d top_size_xy{0.60, 0.80};
  double top_height = 0.75;  ///< upper surface above the floor, m
  double top_thickness = 0.03;
  double leg_size = 0.04;
  double leg_inset = 0.03;
  double octree_resolution = 0.01;  ///< m
};

/// The table as axis-aligned boxes: the top, then four legs.
std::vector<Box> TableBoxes(const TabletopSpec& spec = {});

/// Writes a binary STL (metres). @throws CollisionError naming the file on failure.
void WriteStl(const TriangleMesh& mesh, const std::string& path);

/// An OctoMap whose occupied leaves are the cells with centres strictly inside the boxes.
std::shared_ptr<octomap::OcTree> VoxelizeBoxes(const std::vector<Box>& boxes, double resolution);

/// Adds the boxes to `world` as `name` (primitives: name_0..name_k; mesh: one mesh read from
/// `mesh_path`, written there first; OctoMap: one octree).
void AddBoxes(const std::vector<Box>& boxes, Representation representation, const std::string& name,
              const std::string& mesh_path, double octree_resolution, World* world);

}  // namespace shelly::collision::bench
