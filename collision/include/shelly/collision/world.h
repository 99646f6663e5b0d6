// The world the arm moves in: primitives, meshes from files, OctoMap occupancy, and objects
// attached to a robot link (a cup in the hand moves with the hand). Poses are in the robot's
// root frame W (base_link), metres. Geometry is built once; SetPose and Attach only move it.
// Not thread-safe to modify: change the world only while no check is running.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "shelly/collision/geometry.h"

namespace octomap {
class OcTree;
}  // namespace octomap

namespace shelly::collision {

enum class ObjectShape { kBox, kCylinder, kSphere, kPlane, kMesh, kOcTree };
const char* ToString(ObjectShape shape);

struct WorldObject {
  std::string name;
  ObjectShape shape = ObjectShape::kBox;
  GeometryPtr geometry;
  /// Fixed objects: pose of the object frame O in W. Attached objects: pose in the link, X_LO.
  Eigen::Isometry3d X_PO = Eigen::Isometry3d::Identity();
  std::string attached_link;             ///< empty for objects fixed in the world
  std::vector<std::string> touch_links;  ///< links allowed to touch an attached object
  double radius_m = 0.0;  ///< largest distance of its geometry from O (infinite: plane, OctoMap)
};

class World {
 public:
  /// Box of full size (x, y, z) in metres, centred on its frame.
  void AddBox(const std::string& name, const Eigen::Vector3d& size_m,
              const Eigen::Isometry3d& X_WO);
  /// Cylinder along its frame's z, centred, radius and full length in metres.
  void AddCylinder(const std::string& name, double radius_m, double length_m,
                   const Eigen::Isometry3d& X_WO);
  void AddSphere(const std::string& name, double radius_m, const Eigen::Isometry3d& X_WO);
  /// The solid half-space {p : n.p <= offset_m} (a floor or a table top seen from above);
  /// `normal_W` need not be unit.
  void AddPlane(const std::string& name, const Eigen::Vector3d& normal_W, double offset_m);
  /// A mesh file read with assimp. @throws CollisionError naming the file if bad.
  void AddMesh(const std::string& name, const std::string& path, const Eigen::Vector3d& scale,
               const Eigen::Isometry3d& X_WO);
  void AddMesh(const std::string& name, const TriangleMesh& mesh, const Eigen::Isometry3d& X_WO);
  /// The occupied cells of an OctoMap (shared, not copied: do not modify it afterwards).
  void AddOcTree(const std::string& name, std::shared_ptr<const octomap::OcTree> tree,
                 const Eigen::Isometry3d& X_WO = Eigen::Isometry3d::Identity());

  /// Moves a fixed object (X_WO) or an attached one (X_LO) without rebuilding its geometry.
  void SetPose(const std::string& name, const Eigen::Isometry3d& X);
  /// Attaches an object to `link` at X_LO; `touch_links` (and `link`) may touch it.
  /// Planes and OctoMaps cannot be attached.
  void Attach(const std::string& name, const std::string& link, const Eigen::Isometry3d& X_LO,
              const std::vector<std::string>& touch_links);
  /// Leaves an attached object in the world at X_WO.
  void Detach(const std::string& name, const Eigen::Isometry3d& X_WO);
  void Remove(const std::string& name);

  const std::vector<WorldObject>& objects() const { return objects_; }
  /// @throws CollisionError "unknown world object 'NAME'".
  const WorldObject& object(const std::string& name) const;
  /// Increases on every change; checkers' contexts resynchronise when it moves.
  std::uint64_t version() const { return version_; }

 private:
  void Add(WorldObject object, const Eigen::Isometry3d& X);
  WorldObject& Find(const std::string& name);
  std::vector<WorldObject> objects_;
  std::uint64_t version_ = 0;
};

/// @throws CollisionError "OBJECT: field 'FIELD' ..." unless X is finite with a proper rotation.
void ValidatePose(const Eigen::Isometry3d& X, const std::string& object, const std::string& field);

}  // namespace shelly::collision
