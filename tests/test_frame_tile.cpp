// FrameTile: tiles streamed into frames of awkward sizes land exactly where they belong, pixels not
// written come out as the no-hit values, and a reused frame keeps nothing of what it held.
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "barcast/frame_tile.h"

namespace {

using barcast::FrameBuffer;
using barcast::FrameTile;
constexpr float kInf = std::numeric_limits<float>::infinity();

barcast::AovChannel<float> FrameBuffer::*const kChannels[] = {
    &FrameBuffer::r,  &FrameBuffer::g,  &FrameBuffer::b,  &FrameBuffer::a,  &FrameBuffer::z,  &FrameBuffer::nx,
    &FrameBuffer::ny, &FrameBuffer::nz, &FrameBuffer::px, &FrameBuffer::py, &FrameBuffer::pz, &FrameBuffer::id};

/// What pixel (x, y) holds in channel c when written: unique per pixel and channel.
float value(int c, int x, int y) { return float(c) * 1e5f + float(y) * 300.0f + float(x) + 0.5f; }

/// A frame full of NaN (what the previous frame might have left, at its worst).
void poison(FrameBuffer& fb) {
  for (auto ch : kChannels) std::fill((fb.*ch).begin(), (fb.*ch).end(), std::nanf(""));
  std::fill(fb.depth.begin(), fb.depth.end(), std::nan(""));
}

}  // namespace

TEST(FrameTile, TilesAndEmptyBlocksCoverAnOddFrameExactly) {
  // 101 x 67: rows start off every cache line boundary and tiles are cut at the right and bottom.
  for (bool double_depth : {false, true}) {
    FrameBuffer fb;
    fb.resize(101, 67, {}, double_depth);
    poison(fb);
    fb.resize(101, 67, {}, double_depth, /*fill=*/false);  // reused: keeps the NaNs
    ASSERT_TRUE(std::isnan(fb.r[0]));
    for (auto ch : kChannels) EXPECT_EQ(reinterpret_cast<uintptr_t>((fb.*ch).data()) % 64, 0u);  // whole lines stream
    std::mt19937 rng(7);
    std::vector<char> hit(size_t(fb.width) * fb.height, 0);
    FrameTile tile(fb);
    // The right half of the frame below row 32 as one empty block (a culled bar larger than a tile);
    // everything else as tiles with random pixels written.
    FrameTile::fill_empty(fb, 64, 32, 101 - 64, 67 - 32);
    for (int y0 = 0; y0 < fb.height; y0 += FrameTile::kSize)
      for (int x0 = 0; x0 < fb.width; x0 += FrameTile::kSize) {
        if (x0 >= 64 && y0 >= 32) continue;
        const int w = std::min(FrameTile::kSize, fb.width - x0), h = std::min(FrameTile::kSize, fb.height - y0);
        tile.open(x0, y0, w, h);
        for (int y = y0; y < y0 + h; ++y)
          for (int x = x0; x < x0 + w; ++x) {
            if (rng() % 3 == 0) continue;
            const int k = tile.written(x, y);
            for (int c = 0; c < FrameTile::kChannels; ++c) tile.channel(FrameTile::Channel(c))[k] = value(c, x, y);
            if (tile.has_depth()) tile.depth()[k] = value(FrameBuffer::Z, x, y);
            hit[fb.index(x, y)] = 1;
          }
        tile.flush(fb);
      }
    int wrong = 0;
    for (int y = 0; y < fb.height; ++y)
      for (int x = 0; x < fb.width; ++x) {
        const size_t k = fb.index(x, y);
        for (int c = 0; c < FrameTile::kChannels; ++c) {
          const float want = hit[k] ? value(c, x, y) : c == FrameBuffer::Z ? kInf : 0.0f;
          wrong += !((fb.*kChannels[c])[k] == want);
        }
        if (double_depth) wrong += !(fb.depth[k] == (hit[k] ? double(value(FrameBuffer::Z, x, y)) : double(kInf)));
      }
    EXPECT_EQ(wrong, 0) << "double depth " << double_depth;
  }
}

TEST(FrameTile, OnlyTheFramesChannelsAreWritten) {
  FrameBuffer fb;
  fb.resize(40, 9, barcast::Aovs{false, true, true, false, false});
  FrameTile tile(fb);
  EXPECT_TRUE(tile.has(FrameBuffer::Z) && tile.has(FrameBuffer::NX) && tile.has(FrameBuffer::NZ));
  EXPECT_FALSE(tile.has(FrameBuffer::R) || tile.has(FrameBuffer::PX) || tile.has(FrameBuffer::ID) || tile.has_depth());
  tile.open(32, 0, 8, 9);
  const int k = tile.written(39, 8);
  tile.channel(FrameBuffer::Z)[k] = 2.5f;
  tile.channel(FrameBuffer::NX)[k] = tile.channel(FrameBuffer::NY)[k] = tile.channel(FrameBuffer::NZ)[k] = -1;
  tile.flush(fb);
  EXPECT_TRUE(fb.r.empty() && fb.px.empty() && fb.id.empty());
  EXPECT_EQ(fb.z[fb.index(39, 8)], 2.5f);
  EXPECT_EQ(fb.z[fb.index(38, 8)], kInf);
  EXPECT_EQ(fb.nx[fb.index(39, 8)], -1.0f);
  EXPECT_THROW(tile.open(0, 0, FrameTile::kSize + 1, 1), std::logic_error);
}

TEST(FrameTile, ResizeSaysWhetherTheFrameIsClear) {
  // The renderer skips filling dropped bars in a frame that resize() just cleared.
  FrameBuffer fb;
  EXPECT_TRUE(fb.resize(8, 4));                                   // new
  EXPECT_FALSE(fb.resize(8, 4, {}, false, /*fill=*/false));       // reused, left as it was
  EXPECT_TRUE(fb.resize(8, 4, {}, false, /*fill=*/true));         // reused, filled
  EXPECT_TRUE(fb.resize(9, 4, {}, false, /*fill=*/false));        // another size: new again
  EXPECT_EQ(fb.z[35], kInf);
  EXPECT_FALSE(fb.resize(9, 4, {}, true, /*fill=*/false));        // depth is new, the others kept
  EXPECT_EQ(fb.depth[35], std::numeric_limits<double>::infinity());
  EXPECT_FALSE(fb.resize(9, 4, {}, true, /*fill=*/false));        // depth kept too
  EXPECT_TRUE(fb.resize(9, 4, barcast::Aovs{false, false, false, false, false}, false, false));  // nothing kept
}
