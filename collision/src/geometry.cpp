#include "shelly/collision/geometry.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision_object.h>

#include <assimp/Importer.hpp>
#include <fstream>

namespace shelly::collision {
namespace {

void AppendNode(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent,
                const Eigen::Vector3d& scale, TriangleMesh* out) {
  const aiMatrix4x4 M = parent * node->mTransformation;
  for (unsigned m = 0; m < node->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[node->mMeshes[m]];
    const int base = static_cast<int>(out->vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D p = M * mesh->mVertices[v];
      out->vertices.emplace_back(p.x * scale.x(), p.y * scale.y(), p.z * scale.z());
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines carry no volume
      out->triangles.emplace_back(base + static_cast<int>(face.mIndices[0]),
                                  base + static_cast<int>(face.mIndices[1]),
                                  base + static_cast<int>(face.mIndices[2]));
    }
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c)
    AppendNode(scene, node->mChildren[c], M, scale, out);
}

}  // namespace

CollisionShape::CollisionShape(std::shared_ptr<fcl::CollisionGeometry<double>> geometry) {
  if (!geometry) throw CollisionError("CollisionShape: the geometry is null");
  auto object = std::make_unique<fcl::CollisionObject<double>>(std::move(geometry));
  object->setUserData(nullptr);  // FCL leaves it uninitialised; copies copy it
  object_ = std::move(object);
}

CollisionShape::~CollisionShape() = default;

const fcl::CollisionGeometry<double>& CollisionShape::geometry() const {
  return *object_->collisionGeometry();
}

double TriangleMesh::MaxRadius() const {
  double r = 0.0;
  for (const auto& v : vertices) r = std::max(r, v.norm());
  return r;
}

TriangleMesh LoadMesh(const std::string& path, const Eigen::Vector3d& scale) {
  if (!std::ifstream(path).good())
    throw CollisionError("mesh file '" + path + "' cannot be opened");
  if (!scale.allFinite() || (scale.array() <= 0).any()) {
    throw CollisionError("mesh '" + path + "': field 'scale' must be finite and positive");
  }
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType);
  if (!scene || !scene->mRootNode || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE)) {
    throw CollisionError("mesh file '" + path +
                         "' could not be read: " + importer.GetErrorString());
  }
  TriangleMesh mesh;
  AppendNode(scene, scene->mRootNode, aiMatrix4x4(), scale, &mesh);
  if (mesh.triangles.empty()) throw CollisionError("mesh file '" + path + "' holds no triangles");
  // A vertex beyond 1000 m (scaled) is a unit error, as a joint or mesh origin beyond it is
  // (ik::RobotModel): a binary STL vertex at 1e38 m was accepted and `shelly check` said free.
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite()) {
      throw CollisionError("mesh file '" + path + "': vertex " + std::to_string(i) +
                           " is not finite");
    }
    if (mesh.vertices[i].cwiseAbs().maxCoeff() > 1e3) {
      throw CollisionError("mesh file '" + path + "': vertex " + std::to_string(i) +
                           " is beyond 1000 m (scaled)");
    }
  }
  return mesh;
}

GeometryPtr MakeBvh(const TriangleMesh& mesh, const std::string& name_for_errors) {
  if (mesh.triangles.empty()) throw CollisionError("mesh '" + name_for_errors + "' is empty");
  auto bvh = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  std::vector<fcl::Vector3d> vertices(mesh.vertices.begin(), mesh.vertices.end());
  std::vector<fcl::Triangle> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) triangles.emplace_back(t[0], t[1], t[2]);
  if (bvh->beginModel(static_cast<int>(triangles.size()), static_cast<int>(vertices.size())) !=
          fcl::BVH_OK ||
      bvh->addSubModel(vertices, triangles) != fcl::BVH_OK || bvh->endModel() != fcl::BVH_OK) {
    throw CollisionError("mesh '" + name_for_errors + "': FCL could not build its BVH");
  }
  return std::make_shared<const CollisionShape>(std::move(bvh));
}

TriangleMesh BoxMesh(const Eigen::Vector3d& size, const Eigen::Vector3d& center) {
  TriangleMesh m;
  const Eigen::Vector3d h = 0.5 * size;
  for (int i = 0; i < 8; ++i) {
    m.vertices.push_back(center + Eigen::Vector3d(i & 4 ? h.x() : -h.x(), i & 2 ? h.y() : -h.y(),
                                                  i & 1 ? h.z() : -h.z()));
  }
  // Faces as quads (outward, counter-clockwise), two triangles each.
  const int quads[6][4] = {{4, 6, 7, 5}, {0, 1, 3, 2}, {2, 3, 7, 6},
                           {0, 4, 5, 1}, {1, 5, 7, 3}, {0, 2, 6, 4}};
  for (const auto& q : quads) {
    m.triangles.emplace_back(q[0], q[1], q[2]);
    m.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

}  // namespace shelly::collision
