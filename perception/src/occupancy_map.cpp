#include "shelly/perception/occupancy_map.h"

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <unordered_map>

namespace shelly::perception {

struct OccupancyMap::ColorSum {
  // Sum of B, G, R and the count of the pixels that fell in each cell.
  std::unordered_map<octomap::OcTreeKey, std::array<double, 4>, octomap::OcTreeKey::KeyHash> sum;
};

OccupancyMap::OccupancyMap(MapOptions options)
    : options_(options), tree_(std::make_shared<octomap::OcTree>(options.resolution_m)) {
  if (!(options.resolution_m > 0) || !(options.max_range_m > 0) || !(options.clear_margin_m >= 0)) {
    throw PerceptionError("map: resolution_m and max_range_m must be > 0, clear_margin_m >= 0");
  }
  if (options.color) {
    color_tree_ = std::make_shared<octomap::ColorOcTree>(options.resolution_m);
    color_sum_ = std::make_shared<ColorSum>();
  }
}

OccupancyMap::~OccupancyMap() = default;

template <typename KeySet>
void OccupancyMap::UpdateColors(const KeySet& keys) {
  for (const auto& key : keys) {
    const auto it = color_sum_->sum.find(key);
    if (it == color_sum_->sum.end()) continue;
    const auto& s = it->second;
    auto mean = [&s](int c) { return static_cast<uint8_t>(std::lround(s[c] / s[3])); };
    // setNodeColor takes r, g, b; the sums are B, G, R.
    color_tree_->setNodeColor(key, mean(2), mean(1), mean(0));
  }
}

InsertStats OccupancyMap::Insert(const cv::Mat& depth, const Intrinsics& K,
                                 const Eigen::Isometry3d& X_WC, const cv::Mat& color) {
  K.Validate();
  if (depth.type() != CV_32F || depth.cols != K.width || depth.rows != K.height) {
    throw PerceptionError("map: depth must be CV_32F and match the intrinsics' size");
  }
  if (options_.color &&
      (color.type() != CV_8UC3 || color.cols != K.width || color.rows != K.height)) {
    throw PerceptionError(
        "map: a colour map needs a CV_8UC3 colour image of the intrinsics' size with every frame");
  }
  // Colour of this frame's points, per cell (the map's colour is the mean over all frames).
  auto add_color = [&](const octomap::OcTreeKey& key, int u, int v) {
    if (!color_sum_) return;
    const cv::Vec3b c = color.at<cv::Vec3b>(v, u);
    auto& s = color_sum_->sum[key];
    s[0] += c[0];
    s[1] += c[1];
    s[2] += c[2];
    s[3] += 1;
  };
  if (!X_WC.matrix().allFinite()) throw PerceptionError("map: field 'X_WC' contains NaN or Inf");
  InsertStats stats;
  const Eigen::Matrix3f R = X_WC.linear().cast<float>();
  const Eigen::Vector3f t = X_WC.translation().cast<float>();
  const float max_range = static_cast<float>(options_.max_range_m);
  if (rays_.empty() || rays_.cols != K.width || rays_.rows != K.height || !(rays_K_ == K)) {
    rays_ = PixelRays(K);
    rays_K_ = K;
  }

  if (options_.free_space == MapOptions::FreeSpace::kRayCast) {
    // Every valid point goes to OctoMap (a point beyond max range still clears its ray up to
    // max range); the stats count, as in the default path, the points within range and the
    // distinct cells they hit (the cells insertPointCloud marks occupied).
    octomap::Pointcloud cloud;
    octomap::KeySet hit;
    for (int v = 0; v < K.height; ++v) {
      const float* z = depth.ptr<float>(v);
      for (int u = 0; u < K.width; ++u) {
        if (!(z[u] > 0)) continue;
        const cv::Vec2f r = rays_.at<cv::Vec2f>(v, u);
        const Eigen::Vector3f p_C(r[0] * z[u], r[1] * z[u], z[u]);
        const Eigen::Vector3f p = R * p_C + t;
        cloud.push_back(p.x(), p.y(), p.z());
        if (p_C.norm() > max_range) continue;
        octomap::OcTreeKey key;
        if (tree_->coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key)) {
          hit.insert(key);
          add_color(key, u, v);
        }
        ++stats.points;
      }
    }
    tree_->insertPointCloud(cloud, octomap::point3d(t.x(), t.y(), t.z()), options_.max_range_m,
                            true, true);
    tree_->updateInnerOccupancy();
    if (color_tree_) {
      color_tree_->insertPointCloud(cloud, octomap::point3d(t.x(), t.y(), t.z()),
                                    options_.max_range_m, true, true);
      color_tree_->updateInnerOccupancy();
      UpdateColors(hit);
    }
    stats.occupied_cells = static_cast<int>(hit.size());
    return stats;
  }

  // Occupied cells of this frame.
  octomap::KeySet hit;
  for (int v = 0; v < K.height; ++v) {
    const float* z = depth.ptr<float>(v);
    for (int u = 0; u < K.width; ++u) {
      if (!(z[u] > 0)) continue;
      const cv::Vec2f r = rays_.at<cv::Vec2f>(v, u);
      const Eigen::Vector3f p_C(r[0] * z[u], r[1] * z[u], z[u]);
      if (p_C.norm() > max_range) continue;
      const Eigen::Vector3f p = R * p_C + t;
      octomap::OcTreeKey key;
      if (tree_->coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key)) {
        hit.insert(key);
        add_color(key, u, v);
      }
      ++stats.points;
    }
  }
  // Free space: occupied cells the camera now sees through.
  const Eigen::Isometry3d X_CW = X_WC.inverse();
  std::vector<octomap::OcTreeKey> seen_through;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    if (!tree_->isNodeOccupied(*it)) continue;
    const octomap::point3d c = it.getCoordinate();
    const Eigen::Vector3d p_C = X_CW * Eigen::Vector3d(c.x(), c.y(), c.z());
    if (p_C.z() <= 0.05 || p_C.norm() > options_.max_range_m) continue;
    const Eigen::Vector2d px = K.ProjectDistorted(p_C);
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= K.width || v >= K.height) continue;
    const float z = depth.at<float>(v, u);
    if (z > 0 && z > p_C.z() + options_.clear_margin_m && hit.find(it.getKey()) == hit.end()) {
      seen_through.push_back(it.getKey());
    }
  }
  for (const auto& key : seen_through) tree_->updateNode(key, false, true);
  for (const auto& key : hit) tree_->updateNode(key, true, true);
  tree_->updateInnerOccupancy();
  if (color_tree_) {
    for (const auto& key : seen_through) color_tree_->updateNode(key, false, true);
    for (const auto& key : hit) color_tree_->updateNode(key, true, true);
    color_tree_->updateInnerOccupancy();
    UpdateColors(hit);
  }
  stats.occupied_cells = static_cast<int>(hit.size());
  stats.cleared_cells = static_cast<int>(seen_through.size());
  return stats;
}

void OccupancyMap::SaveColor(const std::string& path) const {
  if (!color_tree_) throw PerceptionError("map: no colour map (MapOptions::color is off)");
  std::ofstream out(path, std::ios_base::binary);
  if (!out.is_open()) throw PerceptionError("cannot open OctoMap file '" + path + "' for writing");
  if (!color_tree_->write(out) || !out.flush())
    throw PerceptionError("cannot write OctoMap '" + path + "'");
}

bool OccupancyMap::IsOccupied(const Eigen::Vector3d& p) const {
  const octomap::OcTreeNode* n = tree_->search(p.x(), p.y(), p.z());
  return n && tree_->isNodeOccupied(n);
}

int OccupancyMap::NumOccupiedLeaves() const {
  int n = 0;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it)
    n += tree_->isNodeOccupied(*it);
  return n;
}

void OccupancyMap::Save(const std::string& path) const {
  // Our own stream and header: OctoMap's writeBinaryConst prints to stderr when it cannot open
  // the file, and (Debian's build) " done." on every save. The header is OctoMap's binary
  // format's (the first line is what readBinary checks), then the tree's own writeBinaryData.
  std::ofstream out(path, std::ios_base::binary);
  if (!out.is_open()) throw PerceptionError("cannot open OctoMap file '" + path + "' for writing");
  out << "# Octomap OcTree binary file\n# written by shelly\nid " << tree_->getTreeType()
      << "\nsize " << tree_->size() << "\n";
  out.precision(17);
  out << "res " << tree_->getResolution() << "\ndata\n";
  tree_->writeBinaryData(out);
  if (!out.flush()) throw PerceptionError("cannot write OctoMap '" + path + "'");
}

}  // namespace shelly::perception
