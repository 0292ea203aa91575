#pragma once

#include <chrono>
#include <string>

namespace dpface {

// Wall-clock stopwatch.
class Timer {
 public:
  Timer() : start_(Clock::now()) {}
  void Restart() { start_ = Clock::now(); }
  double ElapsedSeconds() const {
    return std::chrono::duration<double>(Clock::now() - start_).count();
  }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_;
};

// Logs a stage banner, e.g. "==== Pose estimation ====", when glog's verbosity (--log_level) is at
// least `verbosity` (0: always; 1 for a stage inside another, whose details the default log
// leaves out).
void LogHeading(const std::string& heading, int verbosity = 0);

// Logs "<what> took 1.234 s" (likewise only from `verbosity` on) and returns the seconds.
double LogElapsed(const Timer& timer, const std::string& what, int verbosity = 0);

}  // namespace dpface
