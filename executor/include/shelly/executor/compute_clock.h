// The task runner's accounting of the controller's computing: CPU time of the process less the
// CPU the simulator spends (rendering, motion integration, the world audit), and the same in
// wall clock beside it.
//
// Why process CPU and not the calling thread's: the runner's controller runs on the calling
// thread, but OpenCV (Debian's build, on TBB) hands parts of its image work (cvtColor in the tag
// detector, seen at run time with a breakpoint on pthread_create) to a TBB worker thread, whose
// CPU the calling thread's clock would miss; libapriltag's workers are more threads when
// TagDetectorOptions::threads > 1. The simulator runs synchronously inside the controller's
// calls (a capture, an arm step), so the process's CPU over a simulator section is the
// simulator's, whichever thread did it. The figure is the controller's only while one RunTask
// runs in the process at a time (the CLI and the bench run one task after another); a sleep or
// a wait for a loaded machine's CPU is not in it.
#pragma once

#include <functional>
#include <utility>

namespace shelly::executor {

/// A reading of the two clocks, s.
struct CpuWall {
  double cpu_s = 0;   ///< CPU time of the process (CLOCK_PROCESS_CPUTIME_ID)
  double wall_s = 0;  ///< a steady wall clock
};
inline CpuWall operator-(const CpuWall& a, const CpuWall& b) {
  return {a.cpu_s - b.cpu_s, a.wall_s - b.wall_s};
}
inline CpuWall& operator+=(CpuWall& a, const CpuWall& b) {
  a.cpu_s += b.cpu_s;
  a.wall_s += b.wall_s;
  return a;
}

/// The process's CPU time and the steady clock now.
CpuWall ProcessClocksNow();

/// Sums the simulator's time (SimScope: outermost scopes only, so a capture inside a simulated
/// finger closing counts once) and gives the controller's computing over a span (Span): the
/// span's elapsed CPU and wall less the simulator's within it, each at least 0.
class ComputeClock {
 public:
  using Now = std::function<CpuWall()>;
  /// `now` reads the clocks (tests inject one); default ProcessClocksNow.
  explicit ComputeClock(Now now = ProcessClocksNow) : now_(std::move(now)) {}
  ComputeClock(const ComputeClock&) = delete;
  ComputeClock& operator=(const ComputeClock&) = delete;

  /// The simulator's time from construction to destruction is added to sim() (nested: once).
  class SimScope {
   public:
    explicit SimScope(ComputeClock* c) : c_(c) {
      if (c_->depth_++ == 0) t0_ = c_->now_();
    }
    SimScope(const SimScope&) = delete;
    SimScope& operator=(const SimScope&) = delete;
    ~SimScope() {
      if (--c_->depth_ == 0) c_->sim_ += c_->now_() - t0_;
    }

   private:
    ComputeClock* c_;
    CpuWall t0_;
  };

  /// The controller's computing since its construction: Compute() = elapsed - simulator's.
  class Span {
   public:
    explicit Span(const ComputeClock& c) : c_(&c), t0_(c.now_()), sim0_(c.sim_) {}
    CpuWall Compute() const;

   private:
    const ComputeClock* c_;
    CpuWall t0_, sim0_;
  };

  /// The simulator's time summed so far (closed scopes).
  const CpuWall& sim() const { return sim_; }

 private:
  Now now_;
  CpuWall sim_;
  int depth_ = 0;
};

}  // namespace shelly::executor
