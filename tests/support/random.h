// Test helper: seeded, portable random configurations (no global random state).
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace shelly::test {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  double Uniform01() {
    std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }
  Eigen::VectorXd Within(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
    Eigen::VectorXd q(lo.size());
    for (int i = 0; i < q.size(); ++i) q[i] = Uniform(lo[i], hi[i]);
    return q;
  }
  Eigen::Vector3d UnitVector() {
    Eigen::Vector3d v;
    do {
      v = Eigen::Vector3d(Uniform(-1, 1), Uniform(-1, 1), Uniform(-1, 1));
    } while (v.norm() < 0.1 || v.norm() > 1.0);
    return v.normalized();
  }

 private:
  std::uint64_t s_;
};

}  // namespace shelly::test
