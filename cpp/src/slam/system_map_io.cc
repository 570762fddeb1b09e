// Saving and loading the System's map (format in rdh/map/map_io.h). Kept apart from
// system.cc: the threads and queues there are unchanged by it.
#include "rdh/map/map_io.h"
#include "rdh/slam/system.h"

#include <stdexcept>

namespace rdh::slam {

std::vector<std::uint8_t> System::save_map() {
  // A keyframe still queued for local mapping would be saved half-processed.
  finish();
  std::lock_guard<std::mutex> lock(map_mutex_);
  map::MapContext context;
  context.camera = settings_.camera;
  context.orb = settings_.orb;
  context.vocabulary = tracker_.vocabulary().get();
  return map::serialize_map(map_, context);
}

void System::load_map(const std::uint8_t* data, std::size_t size, const std::string& name,
                      bool keep_mapping) {
  std::lock_guard<std::mutex> lock(map_mutex_);
  if (!tracker_.records().empty()) {
    throw std::logic_error("load_map " + name +
                           ": a map can only be loaded before the first frame");
  }
  map::MapContext context;
  context.camera = settings_.camera;
  context.orb = settings_.orb;
  context.vocabulary = tracker_.vocabulary().get();
  map::deserialize_map(data, size, name, context, map_);
  tracker_.start_in_loaded_map(keep_mapping);
}

}  // namespace rdh::slam
