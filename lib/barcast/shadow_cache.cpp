#include "shadow_cache.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <glm/geometric.hpp>

#include "density_line.h"
#include "error.h"

namespace barcast {

namespace {
using openvdb::Coord;

// Lattice points before an entry into the medium that get the path's linear continuation.
constexpr int kExtension = 2;  // 4 gave the same images and errors
// A lattice brick: kColumns x kColumns columns of kLayers points. Its cost is one march per column
// to the light, so narrow bricks waste less on the columns a shell of lookups never reaches.
constexpr int kColumnsLog2 = 2, kLayersLog2 = 3;  // 4x4 columns measured faster than 8x8 and 2x2
constexpr int kColumns = 1 << kColumnsLog2, kLayers = 1 << kLayersLog2, kBrick = kColumns * kColumns * kLayers;

/// Along a column the path is flat until the light enters the medium and rises after: a kink that
/// trilinear lookups would smear over a lattice spacing, at the lit surface, where the light that
/// reaches the eye comes from. Continuing the rise linearly backwards over the flat points before
/// each entry (below the flat value; lookups clamp at 0) makes the field smooth there, so lookups
/// near the surface interpolate its actual slope.
void extend_before_entries(std::vector<double>& path) {
  const size_t n = path.size();
  for (size_t k = 1; k + 1 < n; ++k) {
    const double flat = path[k - 1];
    if (!(path[k] > flat) || (k >= 2 && path[k - 1] > path[k - 2])) continue;  // not an entry
    const double slope = path[k + 1] - path[k];
    if (!(slope > 0)) continue;
    for (size_t e = 1; e <= size_t(kExtension) && e <= k; ++e) {
      if (e >= 2 && path[k - e] != flat) break;  // the flat run ended: an earlier rise
      path[k - e] = path[k] - double(e) * slope;
    }
  }
}

uint64_t key_of(const Coord& origin) {
  auto part = [](int v, int shift) { return uint64_t(uint32_t(v >> shift) & 0x1fffff); };
  return part(origin.x(), kColumnsLog2) << 42 | part(origin.y(), kColumnsLog2) << 21 | part(origin.z(), kLayersLog2);
}
}  // namespace

ShadowCache::ShadowCache(const GridObject& density, const glm::dvec3& to_light, double spacing, double dark_path)
    : density_(density), h_(spacing), dark_path_(dark_path) {
  if (!(spacing > 0) || !std::isfinite(spacing)) throw Error("shadow step must be a positive number of voxels");
  if (!(glm::length(to_light) > 0)) throw Error("a light direction must not be zero");
  const glm::dvec3 l = glm::normalize(to_light);
  a_ = 0;
  for (int i = 1; i < 3; ++i)
    if (std::fabs(l[i]) > std::fabs(l[a_])) a_ = i;
  b_ = (a_ + 1) % 3, c_ = (a_ + 2) % 3;
  sign_ = l[a_] > 0 ? 1 : -1;
  rb_ = l[b_] / std::fabs(l[a_]), rc_ = l[c_] / std::fabs(l[a_]);
  segment_ = h_ * std::sqrt(1 + rb_ * rb_ + rc_ * rc_);
  away_ = glm::normalize(index_point(0, 0, 1) - index_point(0, 0, 0));  // q grows away from the light
  to_light_ = -away_;
}

size_t ShadowCache::memory_bytes() const {
  return sizeof(*this) + bricks_.size() * (kBrick * sizeof(float) + 64);
}

glm::dvec3 ShadowCache::lattice(const glm::dvec3& p) const {
  const double pa = sign_ * p[a_];
  return {(p[b_] - rb_ * pa) / h_, (p[c_] - rc_ * pa) / h_, -pa / h_};
}

glm::dvec3 ShadowCache::index_point(double u, double v, double q) const {
  glm::dvec3 p;
  p[a_] = -sign_ * h_ * q;
  p[b_] = h_ * (u - rb_ * q);
  p[c_] = h_ * (v - rc_ * q);
  return p;
}

void ShadowCache::compute(const Coord& origin, float* out) const {
  // Per column: the path at the first point (a march to the light), then the running integral over
  // the brick's layers and a margin on both sides, so entries near the brick's ends extend correctly.
  const int q0 = origin.z() - kExtension - 1, n = kLayers + 2 * (kExtension + 1);
  std::vector<double> column(static_cast<size_t>(n));
  BlockCache blocks(density_.bounds());  // the brick's columns cross the same blocks
  for (int i = 0; i < kColumns; ++i)
    for (int j = 0; j < kColumns; ++j) {
      const glm::dvec3 start = index_point(origin.x() + i, origin.y() + j, q0);
      double sum = DensityLine(density_, start, to_light_).path(0, std::numeric_limits<double>::max(), dark_path_, &blocks);
      const DensityLine line(density_, start, away_);
      int q = 0;
      auto store = [&](double t, auto at) {
        for (; q < n && q * segment_ <= t; ++q) column[size_t(q)] = at(q * segment_);
      };
      line.walk(0, (n - 1) * segment_, [&](double ta, double tb, const CellCubic& c) {
        store(ta, [&](double) { return sum; });
        store(tb, [&](double t) { return sum + c.integral(t - ta); });
        sum += c.integral(tb - ta);
        return sum > dark_path_;
      }, &blocks);
      store(std::numeric_limits<double>::infinity(), [&](double) { return sum; });
      extend_before_entries(column);
      for (int k = 0; k < kLayers; ++k) out[(i * kColumns + j) * kLayers + k] = float(column[size_t(k + kExtension + 1)]);
    }
}

const float* ShadowCache::brick(const Coord& origin, Accessor& a) const {
  const uint64_t key = key_of(origin);
  // Direct-mapped by the parity of the brick in each axis, as BlockCache: the up to 8 bricks one
  // lookup's corners fall in never evict each other, and a hit is one comparison.
  const int slot = ((origin.x() >> kColumnsLog2) & 1) | ((origin.y() >> kColumnsLog2) & 1) << 1 |
                   ((origin.z() >> kLayersLog2) & 1) << 2;
  if (a.data[slot] && a.key[slot] == key) return a.data[slot];
  const float* data;
  {
    decltype(bricks_)::const_accessor found;
    if (bricks_.find(found, key)) {
      data = found->second.get();
    } else {
      found.release();
      decltype(bricks_)::accessor entry;
      // The first thread to insert computes while holding the entry; the others wait for it.
      if (bricks_.insert(entry, key)) {
        try {
          auto values = std::make_unique<float[]>(kBrick);
          compute(origin, values.get());
          entry->second = std::move(values);
        } catch (...) {
          bricks_.erase(entry);  // no empty entry left behind for the next lookup
          throw;
        }
      }
      data = entry->second.get();
    }
  }
  a.key[slot] = key, a.data[slot] = data;
  return data;
}

double ShadowCache::path(const glm::dvec3& p, Accessor& a) const {
  const glm::dvec3 l = lattice(p);
  const Coord c(floor_to_int(l.x), floor_to_int(l.y), floor_to_int(l.z));
  const glm::dvec3 t = l - glm::dvec3(c.x(), c.y(), c.z());
  double v[8];
  constexpr int mc = kColumns - 1, ml = kLayers - 1;
  auto origin_of = [](const Coord& q) { return Coord(q.x() & ~mc, q.y() & ~mc, q.z() & ~ml); };
  // Lattice point q's offset within its brick (the brick's origin is q with these bits cleared).
  auto offset = [](int x, int y, int z) { return ((x & mc) * kColumns + (y & mc)) * kLayers + (z & ml); };
  if ((c.x() & mc) < mc && (c.y() & mc) < mc && (c.z() & ml) < ml) {
    // All eight in one brick (the usual case): one lookup.
    const Coord o = origin_of(c);
    const float* d = brick(o, a) + offset(c.x(), c.y(), c.z());
    constexpr int dx = kColumns * kLayers, dy = kLayers;
    const int offs[8] = {0, 1, dy, dy + 1, dx, dx + 1, dx + dy, dx + dy + 1};
    for (int k = 0; k < 8; ++k) v[k] = d[offs[k]];
  } else {
    // Across brick faces: corner k lies in the brick of the faces (k & cross) it steps across, so
    // each brick the eight fall in (two or four, usually) is looked up once, first at
    // k == (k & cross) as k increases.
    const int cross = ((c.x() & mc) == mc) << 2 | ((c.y() & mc) == mc) << 1 | int((c.z() & ml) == ml);
    const float* bricks[8];
    for (int k = 0; k < 8; ++k) {
      const int x = c.x() + (k >> 2), y = c.y() + ((k >> 1) & 1), z = c.z() + (k & 1);
      const int in = k & cross;
      if (in == k) bricks[k] = brick(origin_of(Coord(x, y, z)), a);
      v[k] = bricks[in][offset(x, y, z)];
    }
  }
  return std::max(0.0, trilinear(v, t));  // the extensions before entries go below 0
}

}  // namespace barcast
