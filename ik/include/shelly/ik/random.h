// Seeded, portable random numbers (SplitMix64, S. Vigna): the same seed gives the same
// sequence with every compiler and standard library, unlike std::uniform_real_distribution.
// No global state anywhere in the stack: every random draw takes one of these.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace shelly::ik {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1), 53 random bits.
  double Uniform01() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi] (lo <= hi, both finite). A span beyond the largest double (hi - lo
  /// overflows, e.g. limits +-1.7e308) is interpolated instead: lo (1 - u) + hi u.
  double Uniform(double lo, double hi) {
    const double u = Uniform01();
    const double span = hi - lo;
    return std::isfinite(span) ? lo + span * u : lo * (1.0 - u) + hi * u;
  }
  /// Uniform within [lo, hi] per component; infinite bounds (continuous joints) use [-pi, pi).
  template <typename Vec>
  void FillWithin(const Vec& lo, const Vec& hi, Vec* q) {
    constexpr double kPi = 3.14159265358979323846;
    for (int i = 0; i < static_cast<int>(lo.size()); ++i) {
      (*q)[i] = Uniform(std::isfinite(lo[i]) ? lo[i] : -kPi, std::isfinite(hi[i]) ? hi[i] : kPi);
    }
  }

 private:
  std::uint64_t state_;
};

}  // namespace shelly::ik
