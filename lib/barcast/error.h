#pragma once
#include <stdexcept>
#include <string>

namespace barcast {

/// Every user-facing failure (bad input, I/O) is a barcast::Error; its message is complete
/// ("file: where: what"), so front ends can print what() as-is without adding context.
struct Error : std::runtime_error { using std::runtime_error::runtime_error; };

}  // namespace barcast
