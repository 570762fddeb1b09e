// How tracking, local mapping and loop closing reach the shared map. In the threaded mode every
// access holds the map mutex; in the deterministic mode every stage runs on the caller's thread,
// one after the other, so nothing is locked.
#pragma once

#include "rdh/slam/settings.h"

#include <mutex>

namespace rdh::map {

class MapAccess {
 public:
  /// `mutex` guards the map (owned by the caller, which outlives this); `mode` says whether
  /// lock() takes it.
  MapAccess(std::mutex& mutex, slam::RunMode mode) : mutex_(mutex), mode_(mode) {}

  bool threaded() const { return mode_ == slam::RunMode::Threaded; }

  /// Holds the map until the lock goes out of scope (an empty lock in the deterministic mode).
  std::unique_lock<std::mutex> lock() const {
    return threaded() ? std::unique_lock<std::mutex>(mutex_) : std::unique_lock<std::mutex>();
  }

 private:
  std::mutex& mutex_;
  slam::RunMode mode_;
};

}  // namespace rdh::map
