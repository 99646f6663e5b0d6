// The allocation counter itself: it must see operator new, the C allocator and Eigen's heap
// storage, or the no-allocation tests that rely on it would pass for the wrong reason.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdlib>
#include <vector>

#include "count_allocations.h"

namespace {

void* volatile g_sink = nullptr;  // keeps the compiler from eliding allocation pairs

TEST(CountAllocationsTest, SeesOperatorNew) {
  const long before = shelly::test::g_allocations.load();
  auto* v = new std::vector<int>(100);
  g_sink = v;
  delete v;
  EXPECT_GE(shelly::test::g_allocations.load() - before, 2);
}

TEST(CountAllocationsTest, SeesMallocCallocRealloc) {
  const long before = shelly::test::g_allocations.load();
  void* p = std::malloc(64);
  g_sink = p;
  p = std::realloc(p, 4096);
  g_sink = p;
  std::free(p);
  void* c = std::calloc(8, 8);
  g_sink = c;
  std::free(c);
  EXPECT_GE(shelly::test::g_allocations.load() - before, 3);
}

TEST(CountAllocationsTest, SeesEigenHeapStorage) {
  const long before = shelly::test::g_allocations.load();
  Eigen::VectorXd v(1000);
  v.setOnes();
  g_sink = v.data();
  EXPECT_GE(shelly::test::g_allocations.load() - before, 1);
  Eigen::MatrixXd m = Eigen::MatrixXd::Identity(50, 50) * v(0);
  g_sink = m.data();
  EXPECT_GE(shelly::test::g_allocations.load() - before, 2);
}

TEST(CountAllocationsTest, FixedSizeEigenAllocatesNothing) {
  const long before = shelly::test::g_allocations.load();
  Eigen::Matrix<double, 6, 7> J = Eigen::Matrix<double, 6, 7>::Random();
  Eigen::Matrix<double, 7, 7> H = J.transpose() * J;
  g_sink = H.data();
  EXPECT_EQ(shelly::test::g_allocations.load() - before, 0);
}

}  // namespace
