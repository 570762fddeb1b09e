// The loop closer's scheduling: synchronous in deterministic mode, else a loop thread and a
// global-BA thread (see rdh/loop/loop_closing.h).
#include "rdh/loop/loop_closing.h"

#include <chrono>
#include <stdexcept>

namespace rdh::loop {

LoopClosing::LoopClosing(const slam::SlamSettings& settings, map::Map& map,
                         map::MapAccess map_access)
    : settings_(settings),
      map_(map),
      map_access_(map_access),
      detector_(loop_settings_.min_consistency) {
  if (map_access_.threaded()) {
    queue_.emplace("loop closing", [this](map::Id kf) { process(kf); });
  }
}

LoopClosing::~LoopClosing() {
  // The loop thread starts global BAs: it stops first.
  queue_.reset();
  stop_global_ba();
}

void LoopClosing::configure(const LoopSettings& s) {
  if (s.min_consistency < 1 || s.min_keyframes_between < 0 || s.min_bow_matches < 3 ||
      s.min_inliers < 3) {
    throw std::invalid_argument(
        "loop closing: min_consistency >= 1, min_keyframes_between >= 0, min_bow_matches >= 3 "
        "and min_inliers >= 3 are required");
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (stats_.keyframes_checked > 0 || (queue_ && !queue_->empty())) {
    throw std::logic_error("loop closing: configure before the first keyframe");
  }
  loop_settings_ = s;
  detector_ = LoopDetector(s.min_consistency);
}

void LoopClosing::submit(map::Id keyframe) {
  if (!loop_settings_.enabled) return;
  if (!map_access_.threaded()) {
    process(keyframe);
    return;
  }
  queue_->push(keyframe);
}

void LoopClosing::finish() {
  if (queue_) queue_->wait_idle();
  if (global_ba_thread_.joinable()) global_ba_thread_.join();
  if (queue_) queue_->rethrow_error();
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (!global_ba_error_.empty()) {
    throw std::runtime_error("loop closing: global BA: " + global_ba_error_);
  }
}

std::vector<LoopEvent> LoopClosing::events() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return events_;
}

LoopStats LoopClosing::stats() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return stats_;
}

void LoopClosing::stop_global_ba() {
  if (!global_ba_thread_.joinable()) return;
  abort_global_ba_ = true;
  global_ba_thread_.join();
  abort_global_ba_ = false;
}

void LoopClosing::process(map::Id keyframe) {
  std::unique_lock<std::mutex> map_lock = map_access_.lock();
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++stats_.keyframes_checked;
  }
  const map::KeyFrame* kf = map_.keyframe(keyframe);
  if (kf == nullptr || kf->bad) return;
  if (map_.good_keyframes() <= static_cast<std::size_t>(loop_settings_.min_keyframes_between) ||
      (last_loop_keyframe_ != map::kNone &&
       keyframe < last_loop_keyframe_ + loop_settings_.min_keyframes_between)) {
    return;
  }
  const std::vector<map::Id> candidates = detector_.detect(map_, keyframe);
  if (candidates.empty()) return;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    stats_.consistent_candidates += static_cast<long>(candidates.size());
  }
  LoopMatch match;
  if (!compute_loop(keyframe, candidates, match)) return;

  // A global BA still running works on the map before this loop: drop it.
  if (map_access_.threaded() && global_ba_thread_.joinable()) {
    abort_global_ba_ = true;
    map_lock.unlock();
    stop_global_ba();
    map_lock.lock();
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++stats_.global_bas_interrupted;
  }
  kf = map_.keyframe(keyframe);
  if (kf == nullptr || kf->bad || map_.keyframe(match.loop_keyframe) == nullptr) return;
  LoopEvent event;
  event.frame_index = kf->frame_index;
  event.timestamp = kf->timestamp;
  event.keyframe = keyframe;
  event.loop_keyframe = match.loop_keyframe;
  event.loop_frame_index = map_.keyframe(match.loop_keyframe)->frame_index;
  event.bow_matches = match.bow_matches;
  event.ransac_inliers = match.ransac_inliers;
  event.inliers = match.inliers;
  correct_loop(keyframe, match, event);
  detector_.reset();
  last_loop_keyframe_ = keyframe;
  std::size_t event_index = 0;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++stats_.loops_closed;
    event_index = events_.size();
    events_.push_back(event);
  }
  if (!loop_settings_.global_bundle_adjustment) return;
  if (!map_access_.threaded()) {
    run_global_ba(event_index);
  } else {
    global_ba_thread_ = std::thread([this, event_index] {
      try {
        run_global_ba(event_index);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(state_mutex_);
        if (global_ba_error_.empty()) global_ba_error_ = e.what();
      }
    });
  }
}

void LoopClosing::run_global_ba(std::size_t event_index) {
  const auto t0 = std::chrono::steady_clock::now();
  GlobalBaProblem problem;
  std::uint64_t epoch = 0;
  {
    std::unique_lock<std::mutex> map_lock = map_access_.lock();
    problem = gather_global_ba(map_);
    epoch = map_.pose_epoch();
  }
  if (problem.observations.empty()) return;
  optim::BaResult result;
  try {
    result =
        solve_global_ba(problem, settings_, map_access_.threaded() ? &abort_global_ba_ : nullptr);
  } catch (const std::runtime_error&) {
    // Ceres could not solve it: the pose-graph result stands.
    return;
  }
  if (abort_global_ba_) return;
  {
    std::unique_lock<std::mutex> map_lock = map_access_.lock();
    // A new loop may have been found while this thread waited for the map, or the tracker moved
    // a map into another meanwhile: the solve started from poses that are no longer the map's.
    if (abort_global_ba_ || map_.pose_epoch() != epoch) return;
    apply_global_ba(map_, problem, result);
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  ++stats_.global_bas;
  if (event_index < events_.size()) {
    events_[event_index].global_ba_done = true;
    events_[event_index].ms_global_ba =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
}

}  // namespace rdh::loop
