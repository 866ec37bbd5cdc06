#pragma once
/// A square block of the frame's AOVs, held in cache while one task renders it, then streamed to
/// the frame buffer in one pass.
///
/// Why: a frame of every AOV is 48 bytes a pixel (48 MB at 1024x1024), far beyond the caches.
/// Written pixel by pixel into twelve planar channels, every store misses, and every cache line is
/// first read from memory to be overwritten (then written back): on the benchmark sphere that was
/// 45% of the render. In a tile the stores hit cache; the tile leaves with non-temporal stores
/// (whole lines, no read), pixels never written leave as the no-hit values, so the frame needs no
/// clearing pass either. Memory traffic: the frame once.
#include <cstdint>

#include "frame_buffer.h"

namespace barcast {

class FrameTile {
 public:
  static constexpr int kSize = 32;  ///< pixels on a side; one bit per pixel of a row in `written_`
  using Channel = FrameBuffer::Channel;
  static constexpr int kChannels = FrameBuffer::kChannels;

  /// Takes the channels `fb` has (sized for its frame: FrameBuffer::resize).
  explicit FrameTile(const FrameBuffer& fb);

  /// Starts the tile at pixel (x0, y0), w x h pixels (at most kSize each), all no-hit.
  void open(int x0, int y0, int w, int h);
  bool is_open() const { return open_; }
  /// Offset of frame pixel (x, y), inside the open tile, within the tile's channels; marks it
  /// written (its values must then all be set, for the channels the frame has).
  int written(int x, int y) {
    const int lx = x - x0_, ly = y - y0_;
    written_[ly] |= 1u << lx;
    return ly * kSize + lx;
  }
  bool has(Channel c) const { return has_[c]; }
  bool has_depth() const { return has_depth_; }
  float* channel(Channel c) { return data_[c]; }
  double* depth() { return depth_; }

  /// Writes the open tile to its place in `fb`: written pixels as set, the others the no-hit
  /// values; closes it.
  void flush(FrameBuffer& fb);
  /// Sets a w x h block of `fb` at (x0, y0) to the no-hit values (a bar larger than a tile,
  /// dropped with all its pixels), with the same streaming stores.
  static void fill_empty(FrameBuffer& fb, int x0, int y0, int w, int h);

 private:
  alignas(64) float data_[kChannels][kSize * kSize];
  alignas(64) double depth_[kSize * kSize];
  uint32_t written_[kSize] = {};
  bool has_[kChannels] = {};
  bool has_depth_ = false;
  bool open_ = false;
  int x0_ = 0, y0_ = 0, w_ = 0, h_ = 0;
};

}  // namespace barcast
