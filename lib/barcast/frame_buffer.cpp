#include "frame_buffer.h"

#include <stdexcept>
#include <string>

namespace barcast {

void FrameBuffer::resize(int w, int h) {
  if (w < 0 || h < 0)
    throw std::invalid_argument("FrameBuffer::resize: negative size " + std::to_string(w) + "x" +
                                std::to_string(h));
  width = w;
  height = h;
  const size_t n = size_t(w) * size_t(h);
  for (std::vector<float>* c : {&r, &g, &b, &a, &nx, &ny, &nz, &px, &py, &pz, &id}) c->assign(n, 0.0f);
  z.assign(n, std::numeric_limits<float>::infinity());
}

}  // namespace barcast
