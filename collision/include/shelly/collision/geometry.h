// Collision geometry: triangle meshes read with assimp and turned into FCL BVH models.
// Units: metres. Geometry is immutable once built and shared between threads (CollisionShape).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace fcl {
template <typename S>
class CollisionGeometry;
template <typename S>
class CollisionObject;
}  // namespace fcl

namespace shelly::collision {

/// Thrown for bad collision input: a missing, corrupt or empty mesh file, a NaN pose, an
/// unknown link or object name, a malformed ACM file. The message names the file, line,
/// object or field.
class CollisionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An FCL shape, BVH or octree, shared read-only by every checker, context and thread.
///
/// fcl::CollisionObject's constructor writes to the geometry it is given (it calls
/// CollisionGeometry::computeLocalAABB, FCL 0.7), so objects must not be constructed over a
/// geometry other threads are reading. A CollisionShape therefore constructs one FCL object at
/// the identity pose when the geometry is built (that computes the local bounding box, once);
/// every per-thread object is a copy of `object()` (fcl::CollisionObject's copy constructor
/// computes nothing), whose pose the copy's owner alone sets. After construction nothing
/// writes to the geometry (tested: a geometry that counts computeLocalAABB calls, and the
/// collision tests under ThreadSanitizer).
class CollisionShape {
 public:
  /// Takes the geometry over: the caller must not keep a mutable reference to it.
  /// @throws CollisionError if `geometry` is null.
  explicit CollisionShape(std::shared_ptr<fcl::CollisionGeometry<double>> geometry);
  ~CollisionShape();
  CollisionShape(const CollisionShape&) = delete;
  CollisionShape& operator=(const CollisionShape&) = delete;

  /// The FCL object at the identity pose; copy it to get an object of one's own.
  const fcl::CollisionObject<double>& object() const { return *object_; }
  const fcl::CollisionGeometry<double>& geometry() const;

 private:
  std::unique_ptr<const fcl::CollisionObject<double>> object_;
};

using GeometryPtr = std::shared_ptr<const CollisionShape>;

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;   ///< metres, in the mesh's frame
  std::vector<Eigen::Vector3i> triangles;  ///< indices into vertices, counter-clockwise outward
  /// Largest distance of a vertex from the mesh frame's origin, m.
  double MaxRadius() const;
};

/// Reads every mesh of a file (STL, OBJ, DAE, ... whatever assimp reads), triangulated, with
/// all nodes' transforms applied, scaled per axis by `scale`.
/// @throws CollisionError naming the file if it is missing, unreadable, holds no triangles, or
///         has a non-finite vertex.
TriangleMesh LoadMesh(const std::string& path,
                      const Eigen::Vector3d& scale = Eigen::Vector3d::Ones());

/// An FCL bounding-volume hierarchy (OBBRSS: tight oriented boxes for collision, swept
/// spheres for distance) over the mesh. @throws CollisionError if the mesh is empty.
GeometryPtr MakeBvh(const TriangleMesh& mesh, const std::string& name_for_errors);

/// A box mesh (12 triangles) centred at `center`, for tests and scene generation.
TriangleMesh BoxMesh(const Eigen::Vector3d& size,
                     const Eigen::Vector3d& center = Eigen::Vector3d::Zero());

}  // namespace shelly::collision
