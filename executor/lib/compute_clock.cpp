// See compute_clock.h.
#include "shelly/executor/compute_clock.h"

#include <time.h>

#include <algorithm>
#include <chrono>

namespace shelly::executor {

CpuWall ProcessClocksNow() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  CpuWall t;
  t.cpu_s = static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  t.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  return t;
}

CpuWall ComputeClock::Span::Compute() const {
  const CpuWall elapsed = c_->now_() - t0_;
  const CpuWall sim = c_->sim_ - sim0_;
  return {std::max(0.0, elapsed.cpu_s - sim.cpu_s), std::max(0.0, elapsed.wall_s - sim.wall_s)};
}

}  // namespace shelly::executor
