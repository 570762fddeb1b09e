// How tracking, local mapping and loop closing reach the shared map: in the threaded mode
// through one mutex, in the deterministic mode (every stage on the caller's thread, one after
// the other) without locking.
#pragma once

#include <mutex>

namespace rdh::map {

class MapAccess {
 public:
  /// Deterministic mode: one thread, nothing to lock.
  static MapAccess synchronous() { return MapAccess(nullptr); }
  /// Threaded mode: every access holds `mutex` (owned by the caller, which outlives this).
  static MapAccess shared(std::mutex& mutex) { return MapAccess(&mutex); }

  bool threaded() const { return mutex_ != nullptr; }

  /// Holds the map until the lock goes out of scope (an empty lock in the deterministic mode).
  std::unique_lock<std::mutex> lock() const {
    return threaded() ? std::unique_lock<std::mutex>(*mutex_) : std::unique_lock<std::mutex>();
  }

 private:
  explicit MapAccess(std::mutex* mutex) : mutex_(mutex) {}
  std::mutex* mutex_;
};

}  // namespace rdh::map
