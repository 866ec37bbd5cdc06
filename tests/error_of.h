#pragma once
// The message of the barcast::Error a call throws, for tests that check messages word for word.
#include <exception>
#include <string>

#include "barcast/error.h"

namespace barcast::testing {

/// What `f()` threw as a barcast::Error; any other exception, or none, gives a text no expected
/// message matches ("NOT A barcast::Error: ...", "NO ERROR").
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const barcast::Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("NOT A barcast::Error: ") + e.what();
  }
  return "NO ERROR";
}

}  // namespace barcast::testing
