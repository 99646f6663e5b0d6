// tabletop.h: PointFusion's "memory is bounded by the scene, not by the frame count". The same
// scene seen in many frames (each frame's points jittered differently inside the scene's voxels)
// must not allocate after the first frame and keeps one point per voxel; a frame of new scene
// (a second patch 1 m away) must grow it (the counter sees the table grow). The allocation
// counter replaces the allocator, hence its own executable (tests/support/count_allocations.h).
#include <gtest/gtest.h>

#include "count_allocations.h"
#include "shelly/ik/random.h"
#include "shelly/perception/tabletop.h"

namespace shelly::perception {
namespace {

// A 0.4 x 0.3 m level patch at z = 0.7 m and a 0.1 m high wall along its back edge, one point
// per voxel of `voxel`, each at its voxel's centre moved by up to +-0.45 voxel per coordinate
// (seeded): the same voxels every frame, different points. Written into *pts in place (its size
// fixed after the first call), so that filling it allocates nothing.
void Frame(double voxel, double x0, ik::SplitMix64* rng, std::vector<Eigen::Vector3d>* pts) {
  const int nx = static_cast<int>(0.4 / voxel), ny = static_cast<int>(0.3 / voxel);
  const int nz = static_cast<int>(0.1 / voxel);
  const size_t n = static_cast<size_t>(nx) * ny + static_cast<size_t>(ny) * nz;
  if (pts->size() != n) pts->resize(n);
  auto jitter = [&] { return (rng->Uniform01() - 0.5) * 0.9 * voxel; };
  auto centre = [&](int i) { return (i + 0.5) * voxel; };
  const int kz = static_cast<int>(std::floor(0.7 / voxel));
  size_t k = 0;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      (*pts)[k++] = Eigen::Vector3d(x0 + centre(i) + jitter(), centre(j) + jitter(), centre(kz) + jitter());
  for (int j = 0; j < ny; ++j)
    for (int h = 1; h <= nz; ++h)
      (*pts)[k++] = Eigen::Vector3d(x0 + centre(nx) + jitter(), centre(j) + jitter(), centre(kz + h) + jitter());
}

TEST(PointFusionMemory, TheSameSceneInManyFramesAllocatesNothingAfterTheFirst) {
  for (const double voxel : {0.002, 0.01}) {
    ik::SplitMix64 rng(7);
    PointFusion fusion(voxel);
    std::vector<Eigen::Vector3d> pts;
    Frame(voxel, 0.3, &rng, &pts);
    fusion.Add(pts);
    const size_t voxels = fusion.voxels();
    EXPECT_EQ(voxels, pts.size()) << "one voxel per point of a frame";
    const long before = test::g_allocations.load();
    for (int frame = 1; frame < 60; ++frame) {
      Frame(voxel, 0.3, &rng, &pts);
      fusion.Add(pts);
    }
    const long during = test::g_allocations.load() - before;
    EXPECT_EQ(during, 0) << "59 more frames of the same scene allocated (voxel " << voxel << ")";
    EXPECT_EQ(fusion.voxels(), voxels);
    EXPECT_EQ(fusion.added(), 60 * static_cast<long>(pts.size()));
    EXPECT_EQ(fusion.Points().size(), voxels);
    // New scene: the table grows (so the counter above would have seen a growth).
    std::vector<Eigen::Vector3d> far;
    Frame(voxel, 1.3, &rng, &far);
    const long before_far = test::g_allocations.load();
    fusion.Add(far);
    EXPECT_GT(test::g_allocations.load() - before_far, 0);
    EXPECT_EQ(fusion.voxels(), 2 * voxels);
  }
}

}  // namespace
}  // namespace shelly::perception
