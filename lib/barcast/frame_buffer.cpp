#include "frame_buffer.h"

#include <cstring>
#include <stdexcept>
#include <string>

#include <oneapi/tbb/parallel_for.h>

namespace barcast {

AovChannel<float>& FrameBuffer::channel(Channel c) {
  static constexpr AovChannel<float> FrameBuffer::*kMember[kChannels] = {
      &FrameBuffer::r,  &FrameBuffer::g,  &FrameBuffer::b,  &FrameBuffer::a,  &FrameBuffer::z,  &FrameBuffer::nx,
      &FrameBuffer::ny, &FrameBuffer::nz, &FrameBuffer::px, &FrameBuffer::py, &FrameBuffer::pz, &FrameBuffer::id};
  return this->*kMember[c];
}

namespace {
bool wanted(const Aovs& aovs, FrameBuffer::Channel c) {
  switch (c) {
    case FrameBuffer::R: case FrameBuffer::G: case FrameBuffer::B: case FrameBuffer::A: return aovs.colour;
    case FrameBuffer::Z: return aovs.depth;
    case FrameBuffer::NX: case FrameBuffer::NY: case FrameBuffer::NZ: return aovs.normal;
    case FrameBuffer::PX: case FrameBuffer::PY: case FrameBuffer::PZ: return aovs.position;
    default: return aovs.id;
  }
}
}  // namespace

bool FrameBuffer::resize(int w, int h, const Aovs& aovs, bool double_depth, bool fill) {
  if (w < 0 || h < 0)
    throw std::invalid_argument("FrameBuffer::resize: negative size " + std::to_string(w) + "x" +
                                std::to_string(h));
  width = w;
  height = h;
  const size_t n = size_t(w) * size_t(h);
  // Without `fill`, channels of the right size keep their values; new ones are filled anyway (their
  // pages fault in here, in parallel, and the caller then need not fill what it does not write).
  bool kept = !fill && double_depth && depth.size() == n;
  for (int c = 0; c < kChannels; ++c) kept |= !fill && wanted(aovs, Channel(c)) && channel(Channel(c)).size() == n;
  tbb::parallel_for(0, kChannels + 1, [&](int c) {
    if (c == kChannels) {
      if (!double_depth) depth.clear();
      else if (fill || depth.size() != n) depth.assign(n, std::numeric_limits<double>::infinity());
      return;
    }
    AovChannel<float>& v = channel(Channel(c));
    const float empty = no_hit(Channel(c));
    if (!wanted(aovs, Channel(c))) {
      v.clear();
      v.shrink_to_fit();
    } else if (!fill && v.size() == n) {
      return;
    } else if (v.size() != n) {
      v.assign(n, empty);  // a fresh buffer: one pass
    } else if (empty == 0) {
      std::memset(v.data(), 0, n * sizeof(float));  // fill() is a scalar loop
    } else {
      std::fill(v.begin(), v.end(), empty);
    }
  });
  return !kept;
}

}  // namespace barcast
