// The runner's compute accounting (compute_clock.h): the arithmetic on injected clocks, and on
// the real clocks the three facts the choice of process CPU rests on. No test asserts how long
// anything takes: each bound below holds on any machine, however loaded (a sleep uses no CPU;
// work measured by a CPU clock is in that CPU clock).
#include "shelly/executor/compute_clock.h"

#include <gtest/gtest.h>
#include <time.h>

#include <chrono>
#include <thread>

namespace {

using shelly::executor::ComputeClock;
using shelly::executor::CpuWall;

// A clock the test moves by hand.
struct FakeClock {
  CpuWall t;
  ComputeClock::Now Reader() {
    return [this] { return t; };
  }
  void Advance(double cpu_s, double wall_s) {
    t.cpu_s += cpu_s;
    t.wall_s += wall_s;
  }
};

TEST(ComputeClock, ASpanIsItsElapsedTimeLessTheSimulatorsWithinIt) {
  FakeClock f;
  ComputeClock c(f.Reader());
  f.Advance(5, 7);  // before the span: not in it
  const ComputeClock::Span span(c);
  f.Advance(0.25, 0.5);  // controller
  {
    const ComputeClock::SimScope sim(&c);
    f.Advance(1.0, 3.0);  // simulator
  }
  f.Advance(0.125, 2.0);  // controller (a wait: wall only)
  const CpuWall got = span.Compute();
  EXPECT_DOUBLE_EQ(got.cpu_s, 0.375);
  EXPECT_DOUBLE_EQ(got.wall_s, 2.5);
  EXPECT_DOUBLE_EQ(c.sim().cpu_s, 1.0);
  EXPECT_DOUBLE_EQ(c.sim().wall_s, 3.0);
}

TEST(ComputeClock, NestedSimulatorScopesCountOnce) {
  FakeClock f;
  ComputeClock c(f.Reader());
  const ComputeClock::Span span(c);
  {
    const ComputeClock::SimScope outer(&c);  // e.g. the fingers' simulated stall
    f.Advance(1, 1);
    {
      const ComputeClock::SimScope inner(&c);  // ... stepping the arm inside it
      f.Advance(2, 2);
    }
    f.Advance(4, 4);
  }
  EXPECT_DOUBLE_EQ(c.sim().cpu_s, 7);
  EXPECT_DOUBLE_EQ(span.Compute().cpu_s, 0);
  EXPECT_DOUBLE_EQ(span.Compute().wall_s, 0);
}

TEST(ComputeClock, SpansOverlapAndEachSeesOnlyItsOwnInterval) {
  FakeClock f;
  ComputeClock c(f.Reader());
  const ComputeClock::Span step(c);
  f.Advance(1, 1);
  {
    const ComputeClock::Span part(c);
    f.Advance(2, 2);
    {
      const ComputeClock::SimScope sim(&c);
      f.Advance(8, 8);
    }
    EXPECT_DOUBLE_EQ(part.Compute().cpu_s, 2);
  }
  EXPECT_DOUBLE_EQ(step.Compute().cpu_s, 3);
}

TEST(ComputeClock, NeverNegativeWhenAClockStepsBack) {
  FakeClock f;
  ComputeClock c(f.Reader());
  const ComputeClock::Span span(c);
  f.Advance(-1, -1);
  EXPECT_EQ(span.Compute().cpu_s, 0);
  EXPECT_EQ(span.Compute().wall_s, 0);
}

double ThreadCpuS() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
// Spins until this thread has used `s` of CPU (however long that takes in wall clock).
void BurnThreadCpu(double s) {
  const double t0 = ThreadCpuS();
  volatile double x = 0;
  while (ThreadCpuS() - t0 < s) x = x + 1;
}

// A sleep in the controller's part (the machine busy elsewhere, a wait) is not computing.
TEST(ComputeClockReal, ASleepIsWallClockNotCompute) {
  ComputeClock c;
  const ComputeClock::Span span(c);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const CpuWall got = span.Compute();
  EXPECT_GE(got.wall_s, 0.3);
  EXPECT_LT(got.cpu_s, 0.1);  // a sleep's own CPU is microseconds
}

// The simulator's CPU, however much, is not the controller's.
TEST(ComputeClockReal, CpuInsideASimulatorScopeIsNotCompute) {
  ComputeClock c;
  const ComputeClock::Span span(c);
  {
    const ComputeClock::SimScope sim(&c);
    BurnThreadCpu(0.2);
  }
  EXPECT_GE(c.sim().cpu_s, 0.2);
  EXPECT_LT(span.Compute().cpu_s, 0.1);
}

// Work a library hands to another thread (OpenCV's TBB worker) is in the compute: process CPU,
// where the calling thread's CPU clock would miss it.
TEST(ComputeClockReal, AnotherThreadsWorkIsCompute) {
  ComputeClock c;
  const ComputeClock::Span span(c);
  const double caller0 = ThreadCpuS();
  std::thread worker([] { BurnThreadCpu(0.2); });
  worker.join();
  EXPECT_LT(ThreadCpuS() - caller0, 0.1);  // the calling thread only waited
  EXPECT_GE(span.Compute().cpu_s, 0.2);
}

}  // namespace
