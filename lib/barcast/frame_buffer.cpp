#include "frame_buffer.h"

#include <cstring>
#include <stdexcept>
#include <string>

#include <oneapi/tbb/parallel_for.h>

namespace barcast {

bool FrameBuffer::resize(int w, int h, const Aovs& aovs, bool double_depth, bool fill) {
  if (w < 0 || h < 0)
    throw std::invalid_argument("FrameBuffer::resize: negative size " + std::to_string(w) + "x" +
                                std::to_string(h));
  width = w;
  height = h;
  const size_t n = size_t(w) * size_t(h);
  const float inf = std::numeric_limits<float>::infinity();
  struct Channel {
    AovChannel<float>* data;
    bool wanted;
    float empty;
  } channels[] = {{&r, aovs.colour, 0},    {&g, aovs.colour, 0},    {&b, aovs.colour, 0},    {&a, aovs.colour, 0},
                  {&z, aovs.depth, inf},   {&nx, aovs.normal, 0},   {&ny, aovs.normal, 0},   {&nz, aovs.normal, 0},
                  {&px, aovs.position, 0}, {&py, aovs.position, 0}, {&pz, aovs.position, 0}, {&id, aovs.id, 0}};
  constexpr int kChannels = int(std::size(channels));
  // Without `fill`, channels of the right size keep their values; new ones are filled anyway (their
  // pages fault in here, in parallel, and the caller then need not fill what it does not write).
  bool kept = !fill && double_depth && depth.size() == n;
  for (const Channel& c : channels) kept |= !fill && c.wanted && c.data->size() == n;
  tbb::parallel_for(0, kChannels + 1, [&](int c) {
    if (c == kChannels) {
      if (!double_depth) depth.clear();
      else if (fill || depth.size() != n) depth.assign(n, double(inf));
      return;
    }
    AovChannel<float>& v = *channels[c].data;
    if (!channels[c].wanted) {
      v.clear();
      v.shrink_to_fit();
    } else if (!fill && v.size() == n) {
      return;
    } else if (v.size() != n) {
      v.assign(n, channels[c].empty);  // a fresh buffer: one pass
    } else if (channels[c].empty == 0) {
      std::memset(v.data(), 0, n * sizeof(float));  // fill() is a scalar loop
    } else {
      std::fill(v.begin(), v.end(), channels[c].empty);
    }
  });
  return !kept;
}

}  // namespace barcast
