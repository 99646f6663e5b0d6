#include "tabletop_scene.h"

#include <octomap/OcTree.h>

#include <cmath>
#include <cstdint>
#include <fstream>

namespace shelly::collision::bench {

const char* ToString(Representation representation) {
  switch (representation) {
    case Representation::kPrimitives:
      return "primitives";
    case Representation::kMesh:
      return "mesh";
    case Representation::kOcTree:
      return "octree";
  }
  return "unknown";
}

std::vector<Box> TableBoxes(const TabletopSpec& s) {
  std::vector<Box> boxes;
  boxes.push_back(
      {Eigen::Vector3d(s.top_size_xy.x(), s.top_size_xy.y(), s.top_thickness),
       Eigen::Vector3d(s.center_xy.x(), s.center_xy.y(), s.top_height - 0.5 * s.top_thickness)});
  const double leg_h = s.top_height - s.top_thickness;
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      const Eigen::Vector2d c =
          s.center_xy +
          Eigen::Vector2d(sx * (0.5 * s.top_size_xy.x() - s.leg_inset - 0.5 * s.leg_size),
                          sy * (0.5 * s.top_size_xy.y() - s.leg_inset - 0.5 * s.leg_size));
      boxes.push_back({Eigen::Vector3d(s.leg_size, s.leg_size, leg_h),
                       Eigen::Vector3d(c.x(), c.y(), 0.5 * leg_h)});
    }
  }
  return boxes;
}

void WriteStl(const TriangleMesh& mesh, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw CollisionError("cannot write STL file '" + path + "'");
  char header[80] = "shelly binary STL, metres";
  out.write(header, 80);
  const auto n = static_cast<std::uint32_t>(mesh.triangles.size());
  out.write(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    const Eigen::Vector3f normal = (b - a).cross(c - a).normalized().cast<float>();
    out.write(reinterpret_cast<const char*>(normal.data()), 12);
    for (const auto& v : {a, b, c}) {
      const Eigen::Vector3f f = v.cast<float>();
      out.write(reinterpret_cast<const char*>(f.data()), 12);
    }
    const std::uint16_t attr = 0;
    out.write(reinterpret_cast<const char*>(&attr), 2);
  }
  if (!out) throw CollisionError("error writing STL file '" + path + "'");
}

std::shared_ptr<octomap::OcTree> VoxelizeBoxes(const std::vector<Box>& boxes, double resolution) {
  auto tree = std::make_shared<octomap::OcTree>(resolution);
  for (const Box& b : boxes) {
    const Eigen::Vector3d lo = b.center - 0.5 * b.size, hi = b.center + 0.5 * b.size;
    // Cell centres are at (k + 0.5) * resolution; take those strictly inside the box, so a box
    // whose faces lie on cell faces is reproduced exactly.
    const Eigen::Vector3i k0 = ((lo / resolution).array() - 0.5 + 1e-9).floor().cast<int>() + 1;
    const Eigen::Vector3i k1 = ((hi / resolution).array() - 0.5 - 1e-9).ceil().cast<int>() - 1;
    for (int i = k0.x(); i <= k1.x(); ++i) {
      for (int j = k0.y(); j <= k1.y(); ++j) {
        for (int k = k0.z(); k <= k1.z(); ++k) {
          tree->updateNode(octomap::point3d(static_cast<float>((i + 0.5) * resolution),
                                            static_cast<float>((j + 0.5) * resolution),
                                            static_cast<float>((k + 0.5) * resolution)),
                           true, true);
        }
      }
    }
  }
  tree->updateInnerOccupancy();
  return tree;
}

void AddBoxes(const std::vector<Box>& boxes, Representation representation, const std::string& name,
              const std::string& mesh_path, double octree_resolution, World* world) {
  switch (representation) {
    case Representation::kPrimitives:
      for (size_t i = 0; i < boxes.size(); ++i) {
        Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
        X.translation() = boxes[i].center;
        world->AddBox(name + "_" + std::to_string(i), boxes[i].size, X);
      }
      break;
    case Representation::kMesh: {
      TriangleMesh all;
      for (const Box& b : boxes) {
        const TriangleMesh m = BoxMesh(b.size, b.center);
        const int base = static_cast<int>(all.vertices.size());
        all.vertices.insert(all.vertices.end(), m.vertices.begin(), m.vertices.end());
        for (const auto& t : m.triangles) all.triangles.emplace_back(t.array() + base);
      }
      WriteStl(all, mesh_path);
      world->AddMesh(name, mesh_path, Eigen::Vector3d::Ones(), Eigen::Isometry3d::Identity());
      break;
    }
    case Representation::kOcTree:
      world->AddOcTree(name, VoxelizeBoxes(boxes, octree_resolution));
      break;
  }
}

}  // namespace shelly::collision::bench
