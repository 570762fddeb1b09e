// Exception policy of the bridge: cxx turns a std::exception thrown by a `-> Result<T>` function
// into a Rust `Err` carrying what(); anything else thrown across the boundary would abort the
// process. Every adapter body runs inside `guarded`, which lets std::exception through and
// turns any other exception into a std::runtime_error naming the function.
#pragma once

#include <exception>
#include <stdexcept>
#include <string>
#include <utility>

namespace rdh::ffi {

/// Run `body`, rethrowing any non-std exception as std::runtime_error("<function>: ...").
template <class Body>
decltype(auto) guarded(const char* function, Body&& body) {
  try {
    return std::forward<Body>(body)();
  } catch (const std::exception&) {
    throw;
  } catch (...) {
    throw std::runtime_error(std::string(function) + ": unknown non-standard C++ exception");
  }
}

}  // namespace rdh::ffi
