#pragma once
/// The fog pass of a frame: every fog volume composited over the surfaces already rendered.
///
/// Like the surface pass, the screen is a quadtree of bars: a bar's frustum piece is mapped to each
/// volume's index space and its box asked of the density's per-node bounds; a bar where no volume
/// reaches the cutoff is dropped with all its pixels. Each remaining pixel integrates the volumes it
/// crosses from the near plane to its surface (or the far plane), front to back.
#include <cstdint>
#include <memory>
#include <vector>

#include "camera.h"
#include "frame_buffer.h"
#include "scene.h"
#include "volume_integrator.h"

namespace barcast {

struct VolumeStats {
  uint64_t bar_tests = 0, bars_culled = 0, pixels = 0;  ///< pixels: rays integrated through a volume
  VolumeCounters counters;
  double setup_seconds = 0;  ///< preparing the volumes (shadow caches fill lazily, during the pass)
  size_t cache_bytes = 0;    ///< shadow caches at the end of the pass
};

/// The scene's fog volumes prepared for one frame (their integrators and shadow caches): the surface
/// pass asks it what light reaches a surface through the fog, then the fog is composited over the
/// surfaces.
class FogFrame {
 public:
  FogFrame(const Scene& scene, const VolumeQuality& q);
  FogFrame(const FogFrame&) = delete;
  FogFrame& operator=(const FogFrame&) = delete;

  /// Per-thread state of every volume.
  struct Scratch {
    std::vector<std::unique_ptr<VolumeIntegrator::Scratch>> volume;
    VolumeCounters counters;
  };
  std::unique_ptr<Scratch> scratch() const;
  /// What reaches world point p of the scene's light k through all the fog volumes.
  glm::dvec3 transmittance_to_light(size_t k, const glm::dvec3& p, Scratch& s) const;
  /// Composites the volumes over `fb`, whose colour is premultiplied and whose z channel (required)
  /// holds the surface distances (+inf where there is none).
  void composite(const View& view, FrameBuffer& fb, VolumeStats& stats) const;

 private:
  std::vector<std::unique_ptr<VolumeIntegrator>> volumes_;
  double setup_seconds_ = 0;
};

}  // namespace barcast
