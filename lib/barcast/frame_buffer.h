#pragma once
#include <cstddef>
#include <cstdint>
#include <limits>
#include <new>
#include <vector>

namespace barcast {

/// std::allocator on 64-byte boundaries: frame channels start on a cache line, so the rows of a
/// tile stream out as whole lines (see FrameTile).
template <class T>
struct CacheLineAllocator {
  using value_type = T;
  static constexpr std::align_val_t kAlign{64};
  CacheLineAllocator() = default;
  template <class U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  T* allocate(size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), kAlign)); }
  void deallocate(T* p, size_t n) { ::operator delete(p, n * sizeof(T), kAlign); }
  template <class U>
  bool operator==(const CacheLineAllocator<U>&) const { return true; }
};

/// One planar AOV channel.
template <class T>
using AovChannel = std::vector<T, CacheLineAllocator<T>>;

/// Which AOVs a render produces; the renderer skips the work of those not asked for (no shading
/// without colour).
struct Aovs {
  bool colour = true;    ///< r, g, b, a
  bool depth = true;     ///< z
  bool normal = true;    ///< nx, ny, nz
  bool position = true;  ///< px, py, pz
  bool id = true;
};

/// Planar float AOV channels of a rendered frame, row-major, row 0 is the TOP row of the image.
/// Colour is scene-linear and premultiplied by alpha. Pixels with no hit: r=g=b=a=0, z=+inf,
/// n=0, p=0, id=0 (object ids are >= 1).
///
/// Planar storage keeps each AOV contiguous, so passes that touch one channel (depth, ids)
/// stay cache friendly; writers interleave only when a file format needs it. A channel that was
/// not rendered (see Aovs) is empty; the others hold width x height values.
struct FrameBuffer {
  /// The float channels, in the order code that loops over them uses.
  enum Channel { R, G, B, A, Z, NX, NY, NZ, PX, PY, PZ, ID, kChannels };
  int width = 0, height = 0;
  AovChannel<float> r, g, b, a, z, nx, ny, nz, px, py, pz, id;
  /// Z in double precision (float Z cannot resolve a millimetre at 100 km); empty unless
  /// RenderOptions::double_depth asked for it. +inf where nothing is hit.
  AovChannel<double> depth;
  /// Sizes the channels `aovs` asks for (and `depth` with `double_depth`) for a w x h frame and
  /// fills them with the no-hit values above, so a renderer only has to write the pixels it hits;
  /// empties the others. Memory of the right size is reused, and the channels are filled in
  /// parallel, so a fresh buffer's pages fault in on every thread. With `fill` false, channels that
  /// already have the right size keep their old values (for a caller that writes every pixel).
  /// Returns whether every channel now holds the no-hit values (filled, or newly made).
  /// Throws std::invalid_argument if w or h is negative (a programming error, not user input).
  bool resize(int w, int h, const Aovs& aovs = {}, bool double_depth = false, bool fill = true);
  /// Offset of pixel (x, y) within every channel vector.
  size_t index(int x, int y) const { return size_t(y) * size_t(width) + size_t(x); }
  /// Channel c's vector (r for R, ...).
  AovChannel<float>& channel(Channel c);
  const AovChannel<float>& channel(Channel c) const { return const_cast<FrameBuffer*>(this)->channel(c); }
  /// What channel c holds where nothing is hit.
  static float no_hit(Channel c) { return c == Z ? std::numeric_limits<float>::infinity() : 0.0f; }
};

}  // namespace barcast
