#include "shelly/collision/world.h"

#include <fcl/geometry/octree/octree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/halfspace.h>
#include <fcl/geometry/shape/sphere.h>

#include <cmath>
#include <limits>

namespace shelly::collision {
namespace {

void RequirePositive(double v, const std::string& object, const std::string& field) {
  if (!(std::isfinite(v) && v > 0)) {
    throw CollisionError("world object '" + object + "': field '" + field +
                         "' = " + std::to_string(v) + " must be finite and > 0 (metres)");
  }
}

}  // namespace

const char* ToString(ObjectShape shape) {
  switch (shape) {
    case ObjectShape::kBox:
      return "box";
    case ObjectShape::kCylinder:
      return "cylinder";
    case ObjectShape::kSphere:
      return "sphere";
    case ObjectShape::kPlane:
      return "plane";
    case ObjectShape::kMesh:
      return "mesh";
    case ObjectShape::kOcTree:
      return "octree";
  }
  return "unknown";
}

void ValidatePose(const Eigen::Isometry3d& X, const std::string& object, const std::string& field) {
  if (!X.matrix().allFinite())
    throw CollisionError("'" + object + "': field '" + field + "' contains NaN or Inf");
  const Eigen::Matrix3d R = X.linear();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0) {
    throw CollisionError("'" + object + "': field '" + field +
                         "' has a rotation that is not orthonormal");
  }
}

void World::Add(WorldObject object, const Eigen::Isometry3d& X) {
  if (object.name.empty() || object.name.find_first_of(" \t\n#") != std::string::npos) {
    throw CollisionError("world object name '" + object.name +
                         "' is empty or contains whitespace or '#'");
  }
  for (const auto& o : objects_) {
    if (o.name == object.name)
      throw CollisionError("world object '" + object.name + "' already exists");
  }
  ValidatePose(X, object.name, "pose");
  object.X_PO = X;
  objects_.push_back(std::move(object));
  ++version_;
}

void World::AddBox(const std::string& name, const Eigen::Vector3d& size_m,
                   const Eigen::Isometry3d& X_WO) {
  for (int i = 0; i < 3; ++i) RequirePositive(size_m[i], name, "size[" + std::to_string(i) + "]");
  WorldObject o;
  o.name = name;
  o.shape = ObjectShape::kBox;
  o.geometry = std::make_shared<const CollisionShape>(
      std::make_shared<fcl::Boxd>(size_m.x(), size_m.y(), size_m.z()));
  o.radius_m = 0.5 * size_m.norm();
  Add(std::move(o), X_WO);
}

void World::AddCylinder(const std::string& name, double radius_m, double length_m,
                        const Eigen::Isometry3d& X_WO) {
  RequirePositive(radius_m, name, "radius");
  RequirePositive(length_m, name, "length");
  WorldObject o;
  o.name = name;
  o.shape = ObjectShape::kCylinder;
  o.geometry =
      std::make_shared<const CollisionShape>(std::make_shared<fcl::Cylinderd>(radius_m, length_m));
  o.radius_m = std::hypot(radius_m, 0.5 * length_m);
  Add(std::move(o), X_WO);
}

void World::AddSphere(const std::string& name, double radius_m, const Eigen::Isometry3d& X_WO) {
  RequirePositive(radius_m, name, "radius");
  WorldObject o;
  o.name = name;
  o.shape = ObjectShape::kSphere;
  o.geometry = std::make_shared<const CollisionShape>(std::make_shared<fcl::Sphered>(radius_m));
  o.radius_m = radius_m;
  Add(std::move(o), X_WO);
}

void World::AddPlane(const std::string& name, const Eigen::Vector3d& normal_W, double offset_m) {
  if (!normal_W.allFinite() || !(normal_W.norm() > 1e-12)) {
    throw CollisionError("world object '" + name + "': field 'normal' is zero or not finite");
  }
  if (!std::isfinite(offset_m))
    throw CollisionError("world object '" + name + "': field 'offset' is not finite");
  WorldObject o;
  o.name = name;
  o.shape = ObjectShape::kPlane;
  const double n = normal_W.norm();
  o.geometry = std::make_shared<const CollisionShape>(
      std::make_shared<fcl::Halfspaced>(normal_W / n, offset_m / n));
  o.radius_m = std::numeric_limits<double>::infinity();
  Add(std::move(o), Eigen::Isometry3d::Identity());
}

void World::AddMesh(const std::string& name, const std::string& path, const Eigen::Vector3d& scale,
                    const Eigen::Isometry3d& X_WO) {
  AddMesh(name, LoadMesh(path, scale), X_WO);
}

void World::AddMesh(const std::string& name, const TriangleMesh& mesh,
                    const Eigen::Isometry3d& X_WO) {
  WorldObject o;
  o.name = name;
  o.shape = ObjectShape::kMesh;
  o.geometry = MakeBvh(mesh, name);
  o.radius_m = mesh.MaxRadius();
  Add(std::move(o), X_WO);
}

void World::AddOcTree(const std::string& name, std::shared_ptr<const octomap::OcTree> tree,
                      const Eigen::Isometry3d& X_WO) {
  if (!tree) throw CollisionError("world object '" + name + "': the OctoMap is null");
  WorldObject o;
  o.name = name;
  o.shape = ObjectShape::kOcTree;
  o.geometry = std::make_shared<const CollisionShape>(std::make_shared<fcl::OcTreed>(tree));
  o.radius_m = std::numeric_limits<double>::infinity();
  Add(std::move(o), X_WO);
}

WorldObject& World::Find(const std::string& name) {
  for (auto& o : objects_) {
    if (o.name == name) return o;
  }
  throw CollisionError("unknown world object '" + name + "'");
}

const WorldObject& World::object(const std::string& name) const {
  return const_cast<World*>(this)->Find(name);
}

void World::SetPose(const std::string& name, const Eigen::Isometry3d& X) {
  WorldObject& o = Find(name);
  ValidatePose(X, name, "pose");
  o.X_PO = X;
  ++version_;
}

void World::Attach(const std::string& name, const std::string& link, const Eigen::Isometry3d& X_LO,
                   const std::vector<std::string>& touch_links) {
  WorldObject& o = Find(name);
  if (o.shape == ObjectShape::kPlane || o.shape == ObjectShape::kOcTree) {
    throw CollisionError("world object '" + name + "': a " + ToString(o.shape) +
                         " cannot be attached");
  }
  if (link.empty()) throw CollisionError("world object '" + name + "': field 'link' is empty");
  ValidatePose(X_LO, name, "X_LO");
  o.attached_link = link;
  o.touch_links = touch_links;
  o.X_PO = X_LO;
  ++version_;
}

void World::Detach(const std::string& name, const Eigen::Isometry3d& X_WO) {
  WorldObject& o = Find(name);
  ValidatePose(X_WO, name, "pose");
  o.attached_link.clear();
  o.touch_links.clear();
  o.X_PO = X_WO;
  ++version_;
}

void World::Remove(const std::string& name) {
  Find(name);
  objects_.erase(std::remove_if(objects_.begin(), objects_.end(),
                                [&](const WorldObject& o) { return o.name == name; }),
                 objects_.end());
  ++version_;
}

}  // namespace shelly::collision
