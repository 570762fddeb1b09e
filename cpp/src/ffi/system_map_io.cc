// Bridge adapter of the map files: bytes cross as slices and Vec<u8>; the file itself is read
// and written (atomically) on the Rust side.
#include "rdh/ffi/guard.h"
#include "rdh/ffi/system.h"
#include "rdh/slam/system.h"
#include "rdhslam/src/ffi.rs.h"

#include <string>

namespace rdh::ffi {

rust::Vec<std::uint8_t> SlamSystem::save_map() {
  return guarded("SlamSystem::save_map", [&] {
    const std::vector<std::uint8_t> bytes = impl_->save_map();
    rust::Vec<std::uint8_t> out;
    out.reserve(bytes.size());
    for (std::uint8_t b : bytes) out.push_back(b);
    return out;
  });
}

void SlamSystem::load_map(rust::Slice<const std::uint8_t> bytes, rust::Str name,
                          bool keep_mapping) {
  guarded("SlamSystem::load_map",
          [&] { impl_->load_map(bytes.data(), bytes.size(), std::string(name), keep_mapping); });
}

}  // namespace rdh::ffi
