// One worker thread per pipeline stage of the threaded mode (local mapping, loop closing): the
// stage before it pushes items, which the worker takes one at a time in the order they came, as
// the deterministic mode runs them. An exception on the worker has nobody to reach, so the queue
// keeps the first one and goes on; the owner's thread rethrows it under the stage's name when it
// next checks (rethrow_error). Items still queued when the queue is destroyed are dropped: the
// system is shutting down and nothing would read their result.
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

template <typename Item>
class WorkQueue {
 public:
  /// Starts the worker, which calls `work` for each item. `name` prefixes the rethrown error.
  /// `interrupt` (may be null) is raised when an item arrives while the worker is busy, so long
  /// work can stop early for it (ORB-SLAM2's abort-BA flag), and lowered when the worker takes
  /// the next item.
  WorkQueue(std::string name, std::function<void(Item)> work,
            std::atomic<bool>* interrupt = nullptr)
      : name_(std::move(name)), work_(std::move(work)), interrupt_(interrupt) {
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
      items_.push_back(std::move(item));
      // Under the lock: raised after the worker took this very item, the flag would stop the
      // work on it instead of the work before it.
      if (busy_ && interrupt_ != nullptr) *interrupt_ = true;
    }
    changed_.notify_all();
  }

  /// Nothing waiting (the worker may still be working on an item).
  bool empty() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return items_.empty();
  }

  /// One look at the queue: idle = nothing waiting and the worker not working; waiting = items
  /// not yet taken.
  struct State {
    bool idle = true;
    std::size_t waiting = 0;
  };
  State state() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return State{items_.empty() && !busy_, items_.size()};
  }

  /// Blocks until the queue is idle; not from the work function, which would wait for itself.
  void wait_idle() {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [this] { return items_.empty() && !busy_; });
  }

  /// Throws std::runtime_error("<name>: <what>") if an item failed (the first failure; the
  /// error stays, so every later call throws it again).
  void rethrow_error() const {
    std::exception_ptr error;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      error = error_;
    }
    if (!error) return;
    try {
      std::rethrow_exception(error);
    } catch (const std::exception& e) {
      throw std::runtime_error(name_ + ": " + e.what());
    } catch (...) {
      throw std::runtime_error(name_ + ": unknown error");
    }
  }

 private:
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      changed_.wait(lock, [this] { return stop_ || !items_.empty(); });
      if (stop_) return;
      Item item = std::move(items_.front());
      items_.pop_front();
      busy_ = true;
      if (interrupt_ != nullptr) *interrupt_ = false;
      lock.unlock();
      std::exception_ptr error;
      try {
        work_(std::move(item));
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      busy_ = false;
      if (error && !error_) error_ = error;
      changed_.notify_all();
    }
  }

  const std::string name_;
  const std::function<void(Item)> work_;
  std::atomic<bool>* const interrupt_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Item> items_;
  bool busy_ = false;
  bool stop_ = false;
  std::exception_ptr error_;
  /// Last: it starts once everything it uses is there.
  std::thread worker_;
};

}  // namespace rdh::slam
