#pragma once
/// Recursive multi-level ray casting (the seed's algorithm) over a WorkScene.
///
/// The screen is a quadtree of bars, full-depth boxes in work space M. Each bar bounds the scene over
/// its remaining column; "outside" drops the bar and all its pixels, otherwise the tape is simplified
/// for the bar and the first slab in depth that may hold the surface is found by galloping from the
/// depth the parent proved empty. Children start there. One-pixel bars search the ray's 1-D restriction
/// the same way down to the world-space tolerance, then refine the bracketed root by false position;
/// rays through quadrics solve their quadratics in closed form, certified by bounds. Behind
/// translucent surfaces the search goes on and composites front to back. See docs/method.md.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>

#include "frame_buffer.h"
#include "scene.h"
#include "texture_shader.h"
#include "volume_render.h"

namespace barcast {

struct RenderOptions {
  int threads = 0;            ///< 0: all cores; otherwise the render runs in a task arena of this size
  double tolerance = -1;      ///< world units along the ray; < 0: the scene's
  bool double_depth = false;  ///< also fill FrameBuffer::depth
  Aovs aovs;                  ///< channels to produce; the others stay empty
  /// Called now and then from a worker thread with the fraction of pixels decided so far.
  std::function<void(double)> progress;
  VolumeQuality volume_quality;  ///< fog integration beyond each volume's own settings
  /// Render expressions whose sign alone matters and that are min/max over polynomial terms through
  /// the quadric and polynomial solvers (expr_lower.h); false: always through the expression
  /// evaluators (what the benchmark compares).
  bool lower_expressions = true;
};

struct RenderStats {
  double render_seconds = 0;  ///< mapping to M, clearing the frame, casting and shading; not loading
  uint64_t pixels = 0, hit_pixels = 0;
  uint64_t bar_tests = 0;     ///< box bounds of the scene over bars (columns and depth slabs)
  uint64_t depth_steps = 0;   ///< 1-D bounds along one-pixel bars
  uint64_t point_evals = 0;   ///< point values along rays (an expression block: every pixel at every step)
  uint64_t bars_culled = 0;   ///< bars dropped with all their pixels
  uint64_t tape_instructions = 0;  ///< sum of the tape lengths of all bar tests
  std::map<int, double> tape_length_by_bar_size;  ///< mean tape length of the bar tests at each bar size
  std::map<int, uint64_t> bar_tests_by_bar_size;  ///< bar tests at each bar size
  uint64_t unreachable_tolerance = 0;     ///< pixels whose depth is not certified within the tolerance (see docs/method.md)
  uint64_t grid_bar_tests = 0;             ///< bar tests that read a grid's tree
  uint64_t grid_bar_tests_above_leaf = 0;  ///< ... and were decided without reading leaf voxels
  uint64_t height_bar_tests = 0;             ///< bar tests that bounded a height grid
  uint64_t height_bar_tests_above_cells = 0; ///< ... and were decided above its pyramid's cell level
  VolumeStats volumes;                     ///< the fog pass (empty without fog volumes)
  TextureStats textures;                   ///< image textures (empty without them)
  int threads = 0;
  double tolerance = 0;

  double mean_tape_length() const { return bar_tests ? double(tape_instructions) / double(bar_tests) : 0.0; }
};

FrameBuffer render(const Scene& scene, const RenderOptions& opt, RenderStats* stats = nullptr);
/// Renders into `fb`, reusing its memory when it already has the scene's size (frame sequences,
/// benchmarks): then no page is newly allocated, and clearing it runs in parallel with the render's
/// threads. render_seconds includes that clearing.
void render(const Scene& scene, const RenderOptions& opt, FrameBuffer& fb, RenderStats* stats = nullptr);

}  // namespace barcast
