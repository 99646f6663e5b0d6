// Test helper: seeded random configurations and directions over the stack's own generator.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "shelly/ik/random.h"

namespace shelly::test {

class Rng : public ik::SplitMix64 {
 public:
  explicit Rng(std::uint64_t seed) : ik::SplitMix64(seed) {}
  Eigen::VectorXd Within(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
    Eigen::VectorXd q(lo.size());
    FillWithin(lo, hi, &q);
    return q;
  }
  Eigen::Vector3d UnitVector() {
    Eigen::Vector3d v;
    do {
      v = Eigen::Vector3d(Uniform(-1, 1), Uniform(-1, 1), Uniform(-1, 1));
    } while (v.norm() < 0.1 || v.norm() > 1.0);
    return v.normalized();
  }
};

}  // namespace shelly::test
