// CPU time of the calling thread, for per-stage timings that mean something on a loaded
// machine (wall time there counts the time other processes had the core).
#pragma once

#include <ctime>

namespace rdh::slam {

/// CPU time the calling thread has used, in milliseconds (0 if the clock is unavailable).
inline double thread_cpu_ms() {
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return 0.0;
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

}  // namespace rdh::slam
