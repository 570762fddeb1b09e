// A worker thread fed by a queue, as local mapping and loop closing run in the threaded mode:
// items are handled one at a time in the order they came; the owner can ask whether the worker
// is busy, wait for it to go idle, and get the first exception a handler threw.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

namespace rdh::slam {

/// What the worker does with queued items when the queue is destroyed.
enum class PendingOnStop {
  /// Handle them first (local mapping: every keyframe the tracker made gets its points).
  Handle,
  /// Leave them (loop closing: detection on the last keyframes changes nothing left to use).
  Drop,
};

/// The queue's state as the producer sees it.
struct QueueStatus {
  std::size_t queued = 0;
  bool busy = false;
};

template <typename Item>
class WorkQueue {
 public:
  /// Starts the worker. `interrupt` (may be null) is set when an item arrives while the
  /// worker is busy and cleared when the worker takes the next item: a long handler polls it
  /// to give way to newer work.
  WorkQueue(std::function<void(Item)> handle, PendingOnStop on_stop,
            std::atomic<bool>* interrupt = nullptr)
      : handle_(std::move(handle)), on_stop_(on_stop), interrupt_(interrupt) {
    worker_ = std::thread([this] { run(); });
  }

  ~WorkQueue() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    worker_.join();
  }

  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  void push(Item item) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back(std::move(item));
      if (busy_ && interrupt_ != nullptr) *interrupt_ = true;
    }
    changed_.notify_all();
  }

  QueueStatus status() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return QueueStatus{queue_.size(), busy_};
  }

  /// Blocks until every queued item is handled.
  void wait_idle() {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [this] { return queue_.empty() && !busy_; });
  }

  /// The first exception a handler threw; null when none did.
  std::exception_ptr error() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return error_;
  }

 private:
  void run() {
    for (;;) {
      Item item;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        changed_.wait(lock, [this] { return stop_ || !queue_.empty(); });
        if (queue_.empty() || (stop_ && on_stop_ == PendingOnStop::Drop)) return;
        item = std::move(queue_.front());
        queue_.pop_front();
        busy_ = true;
        if (interrupt_ != nullptr) *interrupt_ = false;
      }
      std::exception_ptr error;
      try {
        handle_(std::move(item));
      } catch (...) {
        error = std::current_exception();
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        busy_ = false;
        if (error && !error_) error_ = error;
      }
      changed_.notify_all();
    }
  }

  std::function<void(Item)> handle_;
  PendingOnStop on_stop_;
  std::atomic<bool>* interrupt_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Item> queue_;
  bool busy_ = false;
  bool stop_ = false;
  std::exception_ptr error_;
  std::thread worker_;
};

/// Rethrows `error` (when not null) as std::runtime_error with `context` before its message,
/// so the bridge (which carries messages) says which worker failed.
inline void rethrow_with_context(const std::exception_ptr& error, const std::string& context) {
  if (!error) return;
  try {
    std::rethrow_exception(error);
  } catch (const std::exception& e) {
    throw std::runtime_error(context + e.what());
  } catch (...) {
    throw std::runtime_error(context + "unknown error");
  }
}

}  // namespace rdh::slam
