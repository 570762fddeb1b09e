// Bridge adapter of loop closing: its settings and events on the SLAM system.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

class SlamSystem;
struct LoopClosingSettings;
struct LoopEventInfo;
struct LoopCounters;

/// Configure loop closing (before the first frame); throws for bad values or when too late.
void configure_loop_closing(SlamSystem& system, const LoopClosingSettings& settings);
/// The loops closed so far.
rust::Vec<LoopEventInfo> loop_events(const SlamSystem& system);
/// Loop closing counters.
LoopCounters loop_counters(const SlamSystem& system);

}  // namespace rdh::ffi
