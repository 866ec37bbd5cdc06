#include "renderer.h"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include <glm/geometric.hpp>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/task_arena.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_group.h>

#include "frame_tile.h"
#include "lane_bits.h"
#include "lanes2.h"
#include "bracket.h"
#include "depth_cells.h"
#include "expr_lanes.h"
#include "expr_slope.h"
#include "pixel_footprint.h"
#include "poly1_lanes.h"
#include "rising_root.h"
#include "shading.h"
#include "work_scene.h"

namespace barcast {

namespace {

constexpr int kLevels = 16;

struct Counters {
  uint64_t hit_pixels = 0, bar_tests = 0, depth_steps = 0, point_evals = 0, bars_culled = 0;
  uint64_t unreachable = 0;
  uint64_t grid_tests = 0, grid_tests_above_leaf = 0;
  uint64_t height_tests = 0, height_tests_above_cells = 0;
  uint64_t level_instructions[kLevels] = {}, level_tests[kLevels] = {};  ///< by log2 of the bar size
  void tested(const Tape& t, int level, const TapeRanges& r) {
    ++bar_tests;
    ++level_tests[level], level_instructions[level] += t.length();
    if (r.grid_depth >= 0) ++grid_tests, grid_tests_above_leaf += r.grid_depth < 3;
    if (r.height_finest >= 0) ++height_tests, height_tests_above_cells += r.height_finest > 0;
  }
};

// Bars at least this wide split into parallel tasks; smaller ones recurse serially in one task.
constexpr int kParallelSize = 64;
constexpr int kMaxDepth = 32;
// A bar's depth slabs are this fraction of its world width thick (see front()); measured best
// between 0.25 and 0.5 on the benchmark scenes and the showcase.
constexpr double kSlabPerWidth = 0.5;
// Empty slabs a bar (front()) or a pixel (search()) steps over evenly before it tests the rest of
// its column and starts to gallop: the parent's front is close to the surface, so the first slabs
// usually find it (a pixel's search stepping evenly twice: gyroid depth steps 2.21 -> 1.80 a pixel,
// tanglecube 0.48 -> 0.37, the showcase 2.91 -> 2.59; height grids and grids unchanged).
constexpr int kEvenSteps = 2;
// Bars at most this wide over quadrics go straight to their pixels (see bar()), and so do 2x2 bars
// over one grid: their pixels' cell walks from the bar's front cost less than the bar tests that
// would find each pixel's own front (measured on the benchmark level set: 1x1 0.33 s, 2x2 0.22 s,
// 4x4 0.25 s, 8x8 0.39 s).
constexpr int kQuadricBlock = 8;
// Bars at most this wide over one opaque concave quadric go straight to rows of pixels solved
// together (lone_concave_row): a row's certificates are branch free, two pixels at a time, so wider
// rows cost little more per pixel than narrow ones, and each level of bars skipped saves its bar
// tests and fronts. Measured on the benchmark sphere, Z and N, one thread (instructions a render):
// 8: 206.8M, 16: 189.0M, 32: 184.1M. A tile is 32 wide.
constexpr int kConcaveRowBlock = 32;
// Expression leaves in bars at most this wide skip the column test that would prune their tape:
// what it still removes there is small (the 1000-sphere formula: 48 instructions at 4-pixel bars,
// 45 at 2) and the test itself is not (gyroid bar tests 1.09 -> 1.03 a pixel).
constexpr int kExprUnprunedBlock = 2;
constexpr int kGridBlock = 2;
// And so do 2x2 bars over one polynomial leaf in perspective, where the polynomial in M has mixed
// terms: their slab tests cost more than the longer pixel searches they spare (Z and N, one thread:
// perspective tanglecube 64.5 -> 58.4 ms; 4x4 bars: 67.7 ms, before it went along the eye rays).
// Not freeforms: a 2x2 bar's test prunes their perturbations (figure9 128 -> 195 ms).
constexpr int kPerspectivePolynomialBlock = 2;
// In orthographic views 4x4 bars, whose pixels share their restrictions' depth parts and probes
// (tanglecube, Z and N, one thread: 266.0M -> 252.0M instructions a render, simulated branch
// mispredictions 1.11M -> 0.67M; bar tests 80k -> 22k; 8x8 bars: 358.1M).
constexpr int kPolynomialBlock = 4;
// In perspective, bars of up to 4x4 over a polynomial followed along the eye rays
// (eye_polynomial_block), whose undecided pixels search on in t cheaply: their slab tests were
// three quarters of the perspective tanglecube's bar tests (Z and N, one thread: 495.2M -> 414.7M
// instructions a render).
constexpr int kEyeBlock = 4;
// Bars at most this wide over one expression leaf, in an orthographic view down a local axis, march
// their pixels together (lone_expression_block()), in steps of this share of the tolerance (8x8
// blocks: 5,484M instructions a gyroid render against 5,183M at 4x4, and 3,138M against 2,786M since
// the chord test; thirds and quarters of the tolerance: 6,814M and 7,562M against 6,104M at halves
// before the chord test, which proves most steps a half step left unproved: whole tolerances since,
// 2,786M against 3,220M at halves, point values 10.4M against 15.6M, the depth error against the
// dense reference mean 2.05e-5 and max 1.77e-3 (of the tolerance's 1.95e-3) against 5.2e-6 and
// 8.4e-4).
constexpr int kExprBlock = 4;
constexpr int kExprBlockDivisions = 1;
// Base steps a block takes after a gallop failed before it gallops again: most failures come right
// after a pixel's hit, while its neighbours near their surfaces too (gyroid, Z and N, one thread,
// instructions a render: 0: 4,214M; 1: 3,988M; 2: 3,944M; 3: 3,928M; 4: 3,922M; 6: 3,919M).
constexpr int kCalm = 4;
// Surfaces composited behind translucent ones, and the alpha at which a pixel counts as opaque.
constexpr int kMaxLayers = 16;
constexpr double kOpaque = 0.999;
// Point values a pixel's search takes, one, two, four and eight tolerance steps on, before it
// bounds anything (probe_entry()).
constexpr int kProbes = 4;
// The same probes (two even steps, then doubling) of a polynomial block's pixels, orthographic
// (kBlockProbes) and along the eye rays (kEyeProbes): there they cost less than in a pixel's search
// (a block's point values are batched; an orthographic block's are its shared g plus each pixel's
// constant), so probing further spares more pixels a search than it costs. Measured on the
// benchmark tanglecube, shaded, one thread, instructions a render (orthographic / perspective, both
// counts alike): 4: 314.6M / 474.6M; 5: 293.0M / 459.9M; 6: 288.1M / 460.9M; 7: 288.1M / 468.2M;
// 8: 291.5M / 474.0M. (Pixel searches probing six times: figure9 -2.4%, the showcase +0.04%, the
// gyroid +0.3%: kProbes stays.)
constexpr int kBlockProbes = 6;
constexpr int kEyeProbes = 5;
// Steps an eye-block pixel's bracket at its predicted root may move before it probes instead
// (bracket_near()).
constexpr int kEyeMoves = 2;
// Depth cells of a scene that is one polynomial a(x, y) + g(z) in an orthographic view (DepthCells):
// about four to a tolerance step at the benchmark's 1024 depth levels.
constexpr int kDepthCells = 4096;
// Depth steps one pixel may take before its bounds are judged useless (see pixel()).
constexpr int kPixelStepBudget = 4096;
// Below this tolerance (as a share of the view's depth, far - near) every hit is certified against
// rounding (see certified_hit()). Rounding F by dF moves a simple root by dF / |F'| and a double one
// (a ray grazing the silhouette) by sqrt(2 dF / |F''|): at unit scale and double precision about
// 1e-8, far below any coarser tolerance, but not below a tolerance of 1e-12 (test
// DepthStress.NearlyTangentRaysAreCertifiedOrReported).
constexpr double kCertifyBelow = 0x1p-20;

class BarCaster {
 public:
  BarCaster(const Scene& s, const View& v, const WorkScene& ws, double tol, FrameBuffer& fb,
            tbb::enumerable_thread_specific<Counters>& counters, const std::function<void(double)>& progress,
            const FogFrame* fog, const TextureShader* textures, bool frame_clear)
      : scene_(s), view_(v), ws_(ws), shader_(s), tol_(tol), fb_(fb), counters_(counters), progress_(progress), fog_(fog),
        textures_(textures), frame_clear_(frame_clear),
        ortho_to_eye_(glm::normalize(v.camera().position - v.camera().look_at)) {
    for (const Material& m : s.materials) textured_.push_back(m.textured());
    // A scene that is one polynomial a(x, y) + g(z), seen orthographically: every ray's restriction
    // is g plus its own constant, so g's bounds over 4096 depth cells (made here, once) certify runs
    // of any ray's depth for an addition each (see lone_polynomial_block()).
    const Tape& t = ws.tape();
    if (!v.perspective() && t.code.size() == 1 && t.code[0].op == Op::Polynomial && !t.code[0].value &&
        ws.polynomial_in_m(t.code[0]).depth_separate()) {
      Poly1 g;
      ws.polynomial_in_m(t.code[0]).along_z(0, 0, g);
      g.c[0] = 0, g.coefficient_error = 0;
      depth_cells_ = DepthCells(g, -1, 1, kDepthCells);
      depth_cells_leaf_ = int(t.code[0].leaf);
    }
  }

  void run() {
    int size = 1;
    while (size < std::max(view_.width(), view_.height())) size *= 2;
    bar(0, 0, size, -1.0, ws_.tape(), 0, worker());
  }

 private:
  /// What one task needs: its thread's counters and scratch, looked up once per task, not per bar.
  struct ThreadScratch {
    TapeRanges ranges;
    PixelProgram pixel;
    std::vector<WorkScene::PointSample> samples;
    Tape pool[kMaxDepth];
    std::unique_ptr<FogFrame::Scratch> fog;  ///< made on the first surface shaded under fog
    /// Made on the first textured surface.
    std::unique_ptr<TextureShader::Thread, void (*)(TextureShader::Thread*)> textures{nullptr, nullptr};
    std::unique_ptr<FrameTile> tile;  ///< where this thread's pixels are written (see bar())
    /// An expression block's lanes (lone_expression_block()), kept prepared for the tape and axes
    /// of the last block, and its slope bound's scratch.
    expr::LanePoints lanes;
    expr::StepProof proof;
    /// Held, so that no other tape takes its address while `lanes` are prepared for it.
    std::shared_ptr<const expr::Tape> lanes_tape;
    unsigned lanes_axes = 0;
    std::vector<Interval> slope_values;
    std::vector<expr::SlopeCell> slope_cells;
    /// What slope_cells are the bounds of (a tape's leaf over a bar's column from z0), and whether
    /// they were valid: a bar's quarters share their parent's.
    struct SlopeKey {
      const void* tape = nullptr;
      uint32_t leaf = 0;  ///< (leaves may share a tape in different frames)
      int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
      double z0 = 0;
      bool operator==(const SlopeKey&) const = default;
    } slope_key;
    std::shared_ptr<const expr::Tape> slope_tape;  ///< held, so that no other tape takes slope_key's address
    bool slope_valid = false;
    /// A polynomial block's shared g (lone_polynomial_block()): its values at the probe depths from
    /// z0 and its bounds over the probe spans, kept for the next block of the same leaf from the same
    /// z0 (a bar's four children start from its front).
    struct SharedProbes {
      int leaf = -1;
      double z0 = 0;
      Poly1 g;
      double value[kBlockProbes + 1];
      Interval bound[kBlockProbes + 1];
      bool bounded[kBlockProbes + 1];
      /// g's bounds over [z0, za] for brackets' outside ends za that halving moved off the probes:
      /// the halving points are the same for every pixel of the bar whose bracket halves alike.
      static constexpr int kHalved = 16;
      double halved_at[kHalved];
      Interval halved_bound[kHalved];
      int halved = 0;
    } shared;
  };
  struct Worker {
    Counters& c;
    ThreadScratch& s;
  };
  Worker worker() { return {counters_.local(), scratch_.local()}; }

  static int level_of(int size) { return std::min(kLevels - 1, std::countr_zero(unsigned(size))); }

  void decided(int x0, int y0, int size) {
    if (!progress_ || size < 16) return;
    int w = std::min(x0 + size, view_.width()) - x0, h = std::min(y0 + size, view_.height()) - y0;
    uint64_t done = done_.fetch_add(uint64_t(w) * h) + uint64_t(w) * h;
    progress_(double(done) / (double(view_.width()) * view_.height()));
  }

  /// A bar dropped with all its pixels: they get the no-hit values (inside a tile, or in a frame
  /// just cleared, they have them).
  void culled(int x0, int y0, int size, Counters& c) {
    ++c.bars_culled;
    if (size > FrameTile::kSize && !frame_clear_) {
      const int w = std::min(x0 + size, view_.width()) - x0, h = std::min(y0 + size, view_.height()) - y0;
      if (size < kParallelSize) {
        FrameTile::fill_empty(fb_, x0, y0, w, h);
      } else {
        // A large block (an empty frame is one): rows in parallel, as clearing a frame would be.
        tbb::parallel_for(tbb::blocked_range<int>(0, h, FrameTile::kSize), [&](const tbb::blocked_range<int>& r) {
          FrameTile::fill_empty(fb_, x0, y0 + r.begin(), w, r.end() - r.begin());
        });
      }
    }
    decided(x0, y0, size);
  }

  void bar(int x0, int y0, int size, double z0, const Tape& tape, int depth, Worker w) {
    const int x1 = std::min(x0 + size, view_.width()), y1 = std::min(y0 + size, view_.height());
    if (x0 >= x1 || y0 >= y1) return;
    Counters& c = w.c;
    ThreadScratch& scratch = w.s;
    if (size <= FrameTile::kSize && !(scratch.tile && scratch.tile->is_open())) {
      // The first bar no larger than a tile renders into one (in cache), then streams it out.
      if (!scratch.tile) scratch.tile = std::make_unique<FrameTile>(fb_);
      scratch.tile->open(x0, y0, x1 - x0, y1 - y0);
      bar(x0, y0, size, z0, tape, depth, w);
      scratch.tile->flush(fb_);
      return;
    }
    if (size == 1) {
      pixel(x0, y0, z0, tape, c, scratch);
      return;
    }
    // Footprint: the hull of the pixel centres, which is all the rays this bar stands for.
    Box3 box;
    box.lo[0] = view_.pixel_x(x0), box.hi[0] = view_.pixel_x(x1 - 1);
    box.lo[1] = view_.pixel_y(y1 - 1), box.hi[1] = view_.pixel_y(y0);
    box.lo[2] = z0, box.hi[2] = 1;
    // A lone leaf has nothing to prune: its column test is left to front(), which needs it only
    // when the first slabs are empty (a bar over the object's interior never pays for it). An
    // expression leaf has its own tape to prune, so it is tested here like a tree, down to bars of
    // kExprUnprunedBlock.
    const bool lone_leaf = tape.code.size() == 1 && (tape.code[0].op != Op::Expr || size <= kExprUnprunedBlock);
    Tape local;
    const Tape* t = &tape;
    if (!lone_leaf) {
      ws_.bound(tape, box, scratch.ranges);
      c.tested(tape, level_of(size), scratch.ranges);
      if (scratch.ranges.slot.back().negative()) return culled(x0, y0, size, c);
      // Decisions over the whole column hold for every sub-bar: prune the tape once here.
      Tape& pruned = size >= kParallelSize ? local : scratch.pool[depth];
      if (simplify(tape, scratch.ranges, pruned)) t = &pruned;
    }
    if ((size <= kConcaveRowBlock && lone_concave(*t)) || (size <= kQuadricBlock && quadric_union(*t)) ||
        (size <= kGridBlock && lone_grid(*t)) ||
        (lone_polynomial(*t) && size <= polynomial_block(*t))) {
      // Pixels over quadrics solve their own rays exactly; below this size the slab tests that
      // would narrow their start cost more than they save.
      if (lone_polynomial(*t) && lone_polynomial_block(x0, x1, y0, y1, z0, *t, c, scratch)) return;
      const bool concave = lone_concave(*t);
      for (int j = y0; j < y1; ++j) {
        if (concave && lone_concave_row(x0, x1, j, z0, *t, c, scratch)) continue;
        for (int i = x0; i < x1; ++i) pixel(i, j, z0, *t, c, scratch);
      }
      return;
    }
    // An unpruned tape was just bounded over this bar's column: front()'s first slab differs from it
    // in depth only.
    const bool column_bounded = !lone_leaf && t == &tape;
    double z = front(box, z0, *t, c, scratch, lone_leaf, level_of(size), column_bounded);
    if (z >= 1) return culled(x0, y0, size, c);
    if (size <= kExprBlock && lone_expression_block(x0, x1, y0, y1, z, *t, c, scratch)) return;
    if (size == 2 * kExprBlock && lone_expression(*t)) {
      // Its quarters march from this bar's front: their own bar tests and fronts cost more than the
      // steps they would save (gyroid: 4.78G -> 4.69G instructions a render); and they share one
      // slope bound, over this bar's column.
      const int q = kExprBlock;
      const int whole[4] = {x0, x1, y0, y1};
      for (int k = 0; k < 4; ++k) {
        const int qx = x0 + (k & 1) * q, qy = y0 + (k >> 1) * q;
        if (qx >= x1 || qy >= y1) continue;
        if (!lone_expression_block(qx, std::min(qx + q, x1), qy, std::min(qy + q, y1), z, *t, c, scratch, whole))
          bar(qx, qy, q, z, *t, depth + 1, w);
      }
      return;
    }
    const int h = size / 2;
    if (size >= kParallelSize) {
      tbb::task_group g;
      g.run([&, t] { bar(x0, y0, h, z, *t, depth + 1, worker()); });
      g.run([&, t] { bar(x0 + h, y0, h, z, *t, depth + 1, worker()); });
      g.run([&, t] { bar(x0, y0 + h, h, z, *t, depth + 1, worker()); });
      bar(x0 + h, y0 + h, h, z, *t, depth + 1, w);
      g.wait();
    } else {
      bar(x0, y0, h, z, *t, depth + 1, w);
      bar(x0 + h, y0, h, z, *t, depth + 1, w);
      bar(x0, y0 + h, h, z, *t, depth + 1, w);
      bar(x0 + h, y0 + h, h, z, *t, depth + 1, w);
      if (size == 16) decided(x0, y0, size);
    }
  }

  /// First depth z >= z0 such that the slab [z, z + dz] of the bar may hold the surface, where dz is
  /// half the bar's own world width; 1 if none. Gallops (doubling steps) through empty space, then
  /// halves back down, so a surface near z0 (the usual case: the parent found it) costs a few tests.
  double front(Box3 box, double z, const Tape& t, Counters& c, ThreadScratch& s, bool column_untested, int level,
               bool column_bounded = false) const {
    double xc = 0.5 * (box.lo[0] + box.hi[0]), yc = 0.5 * (box.lo[1] + box.hi[1]);
    double width = glm::length(view_.to_world(box.hi[0], yc, z) - view_.to_world(box.lo[0], yc, z));
    double dz = std::max(kSlabPerWidth * width, tol_) / view_.distance_per_z(xc, yc, z);
    double step = dz;
    // The end of the last slab that may hold the surface: steps that refine it are not doubled; past
    // it (all of it proved empty) galloping resumes.
    double maybe_end = z;
    // The parent's front slab held its surface, so the child's is usually within two of its own
    // slabs: step evenly twice before galloping or paying for the column test.
    // After the first slab (or after the column test of the same tape, `column_bounded`) only depth
    // changes: expression leaves then redo only what depends on it.
    for (int empty = 0, tested = 0; z < 1; ++tested) {
      box.lo[2] = z, box.hi[2] = slab_end(z, step);
      ws_.bound(t, box, s.ranges, tested > 0 || column_bounded);
      c.tested(t, level, s.ranges);
      if (s.ranges.slot.back().negative()) {
        z = box.hi[2];
        if (++empty < kEvenSteps) continue;
        if (column_untested && z < 1) {
          column_untested = false;
          box.lo[2] = z, box.hi[2] = 1;
          ws_.bound(t, box, s.ranges, true);
          c.tested(t, level, s.ranges);
          if (s.ranges.slot.back().negative()) return 1;
        }
        if (z >= maybe_end) step *= 2;
        continue;
      }
      if (step <= dz) return z;
      maybe_end = box.hi[2];
      step *= 0.5;
    }
    return 1;
  }

  /// Where one ray enters (or, searching for the exit, leaves) the scene: depth in M and, when known,
  /// the leaf whose surface it is.
  struct RayHit {
    bool found = false;
    double z = 1;
    const Instr* surface = nullptr;
  };

  /// The seed's one-pixel bar: the first point inside along the ray from z0, then, where the surface
  /// hit is not opaque, the layers behind it composited front to back.
  /// Without `probe`, the search does not probe first (the caller's probes from z0 failed already).
  void pixel(int i, int j, double z0, const Tape& tape, Counters& c, ThreadScratch& s, bool probe = true) {
    const double x = view_.pixel_x(i), y = view_.pixel_y(j);
    PixelProgram& p = s.pixel;
    bool restricted = false;
    auto program = [&]() -> PixelProgram& {
      if (!restricted) ws_.restrict_to_ray(tape, x, y, p), restricted = true;
      return p;
    };
    const uint64_t unreachable_before = c.unreachable;  // the search's own count for this pixel
    RayHit h;
    if (lone_grid(tape)) {
      ++c.depth_steps;
      h.found = program().lone_grid_entry(z0, 1, tol_, h.z);
      h.surface = &tape.code[0];
    } else if (!(quadric_union(tape) && quadrics(x, y, z0, tape, c, h))) {
      search(program(), tape, x, y, z0, false, c, s, h, probe && !samples_data(tape));
    }
    if (!h.found) return;
    ++c.hit_pixels;
    if (certify_ && c.unreachable == unreachable_before && !certified_hit(program(), x, y, h.z)) ++c.unreachable;
    surfaces(i, j, x, y, h, tape, c, s, restricted);
  }

  /// A pixel's first surface, found at h, shaded and written, and where it is not opaque the layers
  /// behind it composited front to back. `restricted`: whether the thread's pixel program holds
  /// this pixel's ray already.
  void surfaces(int i, int j, double x, double y, RayHit& h, const Tape& tape, Counters& c, ThreadScratch& s,
                bool restricted) {
    Surface first = shade(x, y, h, tape, s);
    if (fb_.a.empty()) return write(i, j, first, s);  // without colour, only the first surface matters
    glm::dvec3 colour = first.alpha * first.colour;
    double alpha = first.alpha;
    // Behind a translucent surface the ray goes on: every later change of side (where it leaves an
    // object, where it enters the next) is a surface too, composited front to back.
    bool leaving = true;
    for (int layer = 1; layer < kMaxLayers && alpha < kOpaque && h.z < 1; ++layer, leaving = !leaving) {
      if (!restricted) ws_.restrict_to_ray(tape, x, y, s.pixel), restricted = true;
      search(s.pixel, tape, x, y, step_past(x, y, h.z), leaving, c, s, h);
      if (!h.found) break;
      Surface next = shade(x, y, h, tape, s);
      colour += (1 - alpha) * next.alpha * next.colour;
      alpha += (1 - alpha) * next.alpha;
    }
    write(i, j, first, colour, alpha, s);
  }

  /// A depth just past z along the ray (one tolerance further), where a search for the next change of
  /// side can start without finding the surface it stands on.
  double step_past(double x, double y, double z) const {
    return std::min(1.0, z + std::max(tol_ / view_.distance_per_z(x, y, z), 2 * min_span(z)));
  }

  /// Whether the hit at depth z on the ray (x, y) is certainly within the tolerance of the exact first
  /// point inside. Every search proves the ray outside up to the start of its last bracket, which is
  /// within the tolerance before z, but takes the bracket's far end to be inside on a point value:
  /// where rounding decides the sign of that value (a ray grazing the silhouette, at a tolerance
  /// near the precision of F), the exact root may lie further on. A bound at one tolerance past z
  /// that is nonnegative rules that out; a hit without one is counted as unreachable_tolerance.
  bool certified_hit(const PixelProgram& p, double x, double y, double z) const {
    const double len = view_.perspective() ? view_.ray_length(x, y) : 1;
    const double zc = std::min(1.0, z + tolerance_span(len, x, y, z));
    return p.bound(zc, zc).nonnegative();
  }

  /// The depth span from z that covers the tolerance in distance along the ray (x, y), whose
  /// ray_length() is `len` (in perspective by inverting the depth map: the derivative at z would
  /// overshoot, since distance is convex in z, and every final slab would then be halved once more).
  double tolerance_span(double len, double x, double y, double z, double tol) const {
    if (!view_.perspective()) return tol / view_.distance_per_z(x, y, z);
    return view_.z_at_distance_on(len, view_.distance_on(len, z) + tol) - z;
  }
  double tolerance_span(double len, double x, double y, double z) const { return tolerance_span(len, x, y, z, tol_); }

  /// The subdivision search along one ray from z0: the first point inside, or with `exit` the first
  /// point outside (the program negated).
  /// (Into `h`, not returned: the copy of a returned RayHit read it back wider than it was stored,
  /// which store forwarding cannot serve.)
  /// With `probe`, point values a tolerance apart from z0 may find the entry first (probe_entry()).
  void search(PixelProgram& p, const Tape& tape, double x, double y, double z0, bool exit, Counters& c,
              ThreadScratch& s, RayHit& h, bool probe = false) {
    p.set_negated(exit);
    bool column_untested = true;  // as in front(): tested only once the first slabs are empty
    bool unreachable = false;     // the tolerance is finer than M's depth resolution here
    double z = z0;
    const double len = view_.perspective() ? view_.ray_length(x, y) : 1;  // once per ray, not per step
    double tol = tol_;  // coarsened when the step budget is spent (below)
    auto tolerance_step = [&](double z) { return tolerance_span(len, x, y, z, tol); };
    double step = tolerance_step(z);
    double maybe_end = z;  // as in front(): no doubling until the last maybe slab is proved empty
    int empty = 0;  // empty slabs so far: the first kEvenSteps are stepped evenly, as in front()
    h = RayHit{};
    if (probe && probe_entry(p, z0, len, step, h, c)) return;
    int coarsened = 0;  // how many times the budget was spent
    for (int budget = kPixelStepBudget; z < 1; --budget) {
      if (budget == 0) {
        // The bounds cannot decide here at this tolerance: say so. Where M's depth resolution is far
        // coarser than the tolerance (slabs that could not be halved), or after four coarsenings,
        // finish with a point march in world space. Otherwise (near a grazing entry, F's rounding
        // is larger than its change over thousands of tolerance slabs) search on from z, everything
        // before it proved outside, at a tolerance 1024 times coarser, so that the hit is still the
        // first one within that: a point march would step over thin features.
        if (coarsened == 0) c.unreachable += 1;
        if (unreachable || ++coarsened > 4) {
          h.found = march(tape, z, x, y, exit, h.z, c, s);
          return;
        }
        tol *= 1024, budget = kPixelStepBudget, step = tolerance_step(z), maybe_end = z, empty = 0;
      }
      double zb = slab_end(z, step);
      Interval r = p.bound(z, zb);
      ++c.depth_steps;
      if (r.negative()) {
        z = zb;
        if (++empty < kEvenSteps) continue;
        if (column_untested && z < 1) {
          column_untested = false;
          ++c.depth_steps;
          if (p.bound(z, 1).negative()) break;
        }
        if (z >= maybe_end) step *= 2;
        continue;
      }
      if (longer_than_tolerance(len, z, zb, tol)) {
        if (zb - z > 2 * min_span(z)) {
          step = 0.5 * (zb - z);
          maybe_end = zb;
          continue;
        }
        unreachable = true;
      }
      // A slab no thicker than the tolerance (or than M can resolve) that may hold the first point inside.
      h.z = z;
      h.found = r.nonnegative();
      if (!h.found) {
        double fb = p.value(zb);
        ++c.point_evals;
        if (fb >= 0) {
          h.z = refine(p, z, zb, fb, c);
          h.found = true;
        } else {
          h.found = just_beyond(p, z, zb, fb, len, tolerance_step(zb), tol, h.z, c) || thin_feature(p, z, zb, 6, h.z, c);
        }
      }
      if (h.found) break;
      z = zb;
      step = tolerance_step(z);
    }
    c.unreachable += unreachable && coarsened == 0;  // (counted once a pixel)
  }

  /// The parent bar's front is usually within a few tolerances of the surface, so point values at
  /// z0 + s, 2s, 4s and 8s (s = `step`, the tolerance step at z0; in perspective a step further on
  /// is a little longer than the tolerance there) often meet the inside at once, for a point
  /// value's cost instead of a bound's; point values then halve the bracket down to the tolerance.
  /// One bound of the span before it certifies that nothing nearer is inside: the search's own
  /// invariant (everything before a slab no longer than the tolerance proved outside, the slab's
  /// far end inside), so the entry is refined as the search would refine it. False, with nothing
  /// found, when no probe is inside, z0 itself is not outside, or the certificate fails: the search
  /// then starts at z0 as without probing.
  bool probe_entry(const PixelProgram& p, double z0, double len, double step, RayHit& h, Counters& c) const {
    auto value = [&](double z) {
      ++c.point_evals;
      return p.value(z);
    };
    double za = z0, fa = value(z0), zb = z0, fb = fa;
    if (!(fa < 0)) return false;
    // Spaced as the search's own first slabs (two even steps, then doubling), so a probe's bracket
    // is one of them.
    for (int k = 0; k < kProbes && za < 1; ++k) {
      zb = slab_end(za, step);
      if (!(zb > za)) return false;
      fb = value(zb);
      if (fb >= 0) break;
      za = zb, fa = fb;
      if (k > 0) step *= 2;
    }
    if (!(fb >= 0) || !halve_to_tolerance(len, za, zb, fa, fb, value)) return false;
    if (za > z0) {
      ++c.depth_steps;
      if (!p.bound(z0, za).negative()) return false;
    }
    h.found = true, h.z = false_position(za, zb, fa, fb);
    return true;
  }

  /// Halves the bracket [za, zb] (value(za) = fa < 0 <= fb = value(zb)) by point values until it is
  /// within the tolerance along the ray whose ray_length() is `len`; false where M cannot resolve
  /// the tolerance there (the search then decides).
  template <class Value>
  bool halve_to_tolerance(double len, double& za, double& zb, double& fa, double& fb, Value value) const {
    return halve_while(za, zb, fa, fb, value, [&](double a, double b) { return longer_than_tolerance(len, a, b); });
  }

  /// The pixels of a bar over one expression leaf marched together from the bar's front z0, in an
  /// orthographic view where the pixels differ in some local axes and depth moves only the others
  /// (expr::LanePoints evaluates what depends on one kind alone once). Every pixel takes point
  /// values a tolerance apart (1 / kExprBlockDivisions of it) in lockstep; slope, bend and rounding
  /// bounds over the block's column (expr_slope.h), one per term of the formula's min/max/abs
  /// structure (expr::StepProof), prove each step between two outside values empty without
  /// bounding it. A pixel's first inside value ends its march: its entry is then within the
  /// tolerance of the first point inside, refined by false position in the last step, because
  /// everything before the tolerance that ends there was proved outside (with steps of a fraction
  /// of the tolerance, all but one of them may stay unproved). While every marching pixel is
  /// proved, the steps double, as front()'s slabs do. A pixel whose steps cannot be proved (a ray
  /// grazing the surface, a feature thinner than a step, NaN) searches on alone (pixel()) from where
  /// it was proved outside. False (nothing done) where the view, the leaf's frame or the formula
  /// does not allow it (not Lipschitz over the column: see expr_slope.h), or at tolerances fine
  /// enough to need certificates (certify_).
  [[gnu::noinline]] bool lone_expression_block(int x0, int x1, int y0, int y1, double z0, const Tape& tape,
                                               Counters& c, ThreadScratch& s, const int* bound_box = nullptr) {
    if (!lone_expression(tape)) return false;
    const Instr& leaf = tape.code[0];
    const glm::dmat4& g = ws_.expression_m_to_local(leaf);
    if (g[0].w != 0 || g[1].w != 0 || g[2].w != 0 || g[3].w != 1) return false;
    unsigned lane_axes = 0, step_axes = 0;
    for (int k = 0; k < 3; ++k) {
      if (g[0][k] != 0 || g[1][k] != 0) lane_axes |= 1u << k;
      if (g[2][k] != 0) step_axes |= 1u << k;
    }
    if (lane_axes & step_axes) return false;
    // The base step, a little under its share of the tolerance so that rounding cannot stretch it.
    const double h = tol_ / ortho_distance_per_z_ / kExprBlockDivisions * (1 - 0x1p-40);
    if (1 - z0 < 3 * h) return false;
    const std::shared_ptr<const expr::Tape>& tape_of_leaf = tape.exprs[leaf.a];
    const expr::Tape& et = *tape_of_leaf;
    // The block's box in the leaf's frame (affine: each local axis a linear form of M's), its whole
    // column from z0.
    // (Over `bound_box` when given, a box that holds this one: the quarters of a bar share theirs.)
    const std::array<int, 4> own_box{x0, x1, y0, y1};
    const int* bb = bound_box ? bound_box : own_box.data();
    const ThreadScratch::SlopeKey key{tape_of_leaf.get(), leaf.leaf, bb[0], bb[1], bb[2], bb[3], z0};
    bool new_bounds = false;  // whether the proof's bounds are to be set again (new cells or a new proof)
    if (!(s.slope_key == key)) {
      new_bounds = true;
      const Interval mx(view_.pixel_x(bb[0]), view_.pixel_x(bb[1] - 1)), my(view_.pixel_y(bb[3] - 1), view_.pixel_y(bb[2])),
          mz(z0, 1.0);
      Interval local[3];
      glm::dvec3 input_error;
      for (int k = 0; k < 3; ++k) {
        local[k] = Interval(g[3][k]) + g[0][k] * mx + g[1][k] * my + g[2][k] * mz;
        // A lane's coordinate is base + z dir (glm: four products and three sums), each rounding by
        // half an ulp of a partial sum no larger than `mag`.
        const double mag = std::fabs(g[0][k]) * mx.magnitude() + std::fabs(g[1][k]) * my.magnitude() +
                           std::fabs(g[2][k]) * mz.magnitude() + std::fabs(g[3][k]);
        input_error[k] = mag * 0x1p-49 + 0x1p-1022;
      }
      const glm::dvec3 dir(g[2][0], g[2][1], g[2][2]);
      s.slope_valid = expr::slope_bound(et, local[0], local[1], local[2], dir, input_error, s.slope_values, s.slope_cells).valid;
      s.slope_key = key, s.slope_tape = tape_of_leaf;
    }
    if (!s.slope_valid) return false;
    const unsigned axes = lane_axes | step_axes << 3;
    if (s.lanes_tape != tape_of_leaf || s.lanes_axes != axes) {
      s.lanes_tape = nullptr;
      if (!s.lanes.reset(et, lane_axes, step_axes)) return false;
      s.proof.build(et);
      for (uint32_t slot : s.proof.term_slots()) s.lanes.want(slot);
      s.lanes_tape = tape_of_leaf, s.lanes_axes = axes;
      new_bounds = true;
    }
    if (new_bounds) s.proof.set_bounds(s.slope_cells);
    const double* terms[expr::StepProof::kMaxTerms];
    for (size_t k = 0; k < s.proof.term_slots().size(); ++k) terms[k] = s.lanes.values(s.proof.term_slots()[k]);
    constexpr int kN = expr::LanePoints::kLanes;
    static_assert(kExprBlock * kExprBlock <= kN);
    const int w = x1 - x0, n = w * (y1 - y0);
    double in[3][kN];
    for (int l = 0; l < n; ++l) {
      const glm::dvec4 b = g * glm::dvec4(view_.pixel_x(x0 + l % w), view_.pixel_y(y0 + l / w), 0, 1);
      // As a pixel program forms it (base + z dir, / w): the lane axes do not move with z.
      const glm::dvec4 p = b + z0 * g[2];
      in[0][l] = p.x, in[1][l] = p.y, in[2][l] = p.z;
    }
    s.lanes.set_lanes(n, in[0], in[1], in[2]);
    const glm::dvec4 step_base = g * glm::dvec4(view_.pixel_x(x0), view_.pixel_y(y0), 0, 1);
    const int lanes = s.lanes.width();  // n rounded up: what the lane loops run over
    const double* f = s.lanes.values(uint32_t(et.size() - 1));  // the root's values at the last step
    auto values_at = [&](double z) {
      const glm::dvec4 p = step_base + z * g[2];
      s.lanes.step(p.x, p.y, p.z);
      c.point_evals += uint64_t(n);
    };
    enum State : uint8_t { kMarching, kHit, kAlone };
    State state[kN];
    // Per pixel (bit l): marching; proved outside up to z (else up to proved[l], `unproved` base
    // steps before z). fa: the values at z.
    uint64_t live = 0, clean = ~uint64_t(0);
    int unproved[kN];
    double proved[kN], zhit[kN], fa[kN];
    auto below_zero = [&](const double* v) { return below_zero_bits(v, lanes); };
    values_at(z0);
    std::copy_n(f, lanes, fa);
    s.proof.keep(terms, lanes);
    // Not outside at z0 (inside, or NaN): the pixel's own search decides.
    live = below_zero(fa) & (n == 64 ? ~uint64_t(0) : (uint64_t(1) << n) - 1);
    for (int l = 0; l < n; ++l) unproved[l] = 0, proved[l] = z0, state[l] = live >> l & 1 ? kMarching : kAlone;
    // While every marching pixel is proved to z the step doubles (a gallop, taken only where it
    // proves every marching pixel outside, else halved and tried again), as front()'s slabs do.
    double z = z0, step = h;
    int calm = 0;  // base steps to take before galloping again, after a gallop that failed
    while (live && z < 1) {
      const double zb = std::min(1.0, z + step), span = zb - z;
      values_at(zb);
      const uint64_t outside = below_zero(f);
      const uint64_t event = live & ~(outside & s.proof.prove(terms, lanes, span, live & outside & clean) & clean);
      if (!event || step > h) {
        if (event) {
          step = std::max(h, 0.5 * step);  // a gallop too far: tried again shorter
          if (step == h) calm = kCalm;
          continue;
        }
        std::copy_n(f, lanes, fa);
        s.proof.keep(terms, lanes);
        z = zb;
        if (step > h || calm == 0) step *= 2;
        else --calm;
        continue;
      }
      for (uint64_t e = event; e; e &= e - 1) {
        const int l = std::countr_zero(e);
        const uint64_t bit = uint64_t(1) << l;
        if (f[l] >= 0) {
          // The first point inside lies after `proved`, which is at most a tolerance before zb.
          state[l] = kHit, zhit[l] = false_position(z, zb, fa[l], f[l]), live &= ~bit;
          continue;
        }
        if (clean & bit) proved[l] = z, clean &= ~bit;
        // NaN, or a tolerance unproved: searched alone from `proved`.
        if (!(outside & bit) || unproved[l] == kExprBlockDivisions - 1) state[l] = kAlone, live &= ~bit;
        else ++unproved[l];
      }
      std::copy_n(f, lanes, fa);
      s.proof.keep(terms, lanes);
      z = zb, step = (live & ~clean) || calm > 0 ? h : 2 * h;
    }
    for (int l = 0; l < n; ++l)
      if (state[l] == kMarching && (clean >> l & 1)) proved[l] = z;
    if (scene_.materials[size_t(ws_.leaf(int(leaf.leaf)).material)].may_be_translucent()) {
      // Layers behind the first surface: pixel by pixel.
      for (int l = 0; l < n; ++l) {
        const int i = x0 + l % w, j = y0 + l / w;
        if (state[l] == kHit) {
          RayHit hit;
          hit.found = true, hit.z = zhit[l], hit.surface = &leaf;
          ++c.hit_pixels;
          surfaces(i, j, view_.pixel_x(i), view_.pixel_y(j), hit, tape, c, s, false);
        } else if (proved[l] < 1) {
          pixel(i, j, proved[l], tape, c, s);
        }
      }
      return true;
    }
    // Opaque: the hits' geometry together (their gradients in one pass over the tape), then each
    // pixel lit and written, or searched alone.
    double px[kN], py[kN];
    int batch_state[kN];
    for (int l = 0; l < n; ++l) {
      px[l] = view_.pixel_x(x0 + l % w), py[l] = view_.pixel_y(y0 + l / w);
      batch_state[l] = state[l] == kHit ? 1 : proved[l] < 1 ? -1 : 0;
    }
    finish_batch<kN>(x0, y0, w, n, px, py, zhit, batch_state, tape, c, s,
                     [&](int k, int i, int j) { pixel(i, j, proved[k], tape, c, s); });
    return true;
  }

  /// Whether lone_expression_block() may take a bar over `t`: one expression leaf, orthographic, at
  /// a tolerance without certificates (the leaf's frame and formula it checks itself).
  bool lone_expression(const Tape& t) const {
    return t.code.size() == 1 && t.code[0].op == Op::Expr && !view_.perspective() && !certify_;
  }

  /// Whether a tape reads a grid or a height grid: no probing there, where the trees and pyramids
  /// answer bounds cheaply (terrain.json: probing cut depth steps from 6.85 to 6.40 a pixel but
  /// raised point values from 1.03 to 2.36, for no time measurably saved).
  static bool samples_data(const Tape& t) {
    for (const Instr& i : t.code)
      if (i.op == Op::Grid || i.op == Op::Height) return true;
    return false;
  }

  static bool lone_grid(const Tape& t) { return t.code.size() == 1 && t.code[0].op == Op::Grid; }
  static bool lone_polynomial(const Tape& t) { return t.code.size() == 1 && t.code[0].op == Op::Polynomial; }
  /// Whether a tape is one polynomial leaf followed along the rays from the eye (perspective).
  bool eye_polynomial(const Tape& t) const { return lone_polynomial(t) && ws_.polynomial_rays(t.code[0]); }
  /// The widest bar over a lone polynomial leaf whose pixels are solved together.
  int polynomial_block(const Tape& t) const {
    return eye_polynomial(t) ? kEyeBlock : view_.perspective() ? kPerspectivePolynomialBlock : kPolynomialBlock;
  }

  /// Whether a tape is one quadric, or a sign-only union of quadrics: then every ray's first hit is
  /// the nearest of its quadrics' first hits, each a quadratic solved in closed form.
  static bool quadric_union(const Tape& t) {
    const Instr& r = t.root();
    if (r.op == Op::Quadric) return t.code.size() == 1;
    if (r.op != Op::Max || r.value) return false;
    for (uint32_t k = 0; k < r.b; ++k)
      if (t.code[t.args[r.a + k]].op != Op::Quadric) return false;
    return true;
  }

  /// Whether a tape is one opaque concave quadric (a < 0 along every ray in M), which
  /// lone_concave_row() solves a row at a time.
  bool lone_concave(const Tape& t) const {
    if (t.code.size() != 1 || t.code[0].op != Op::Quadric || !(ws_.quadric_in_m(t.code[0]).a22 < 0)) return false;
    return !scene_.materials[size_t(ws_.leaf(int(t.code[0].leaf)).material)].may_be_translucent();
  }

  enum class Solve { Root, None, Uncertain };

  /// First z in [z0, zmax] where the quadratic q becomes >= 0, in closed form, certified: the span
  /// before the root minus d must bound negative and the root plus d must be inside (d: the
  /// tolerance in M depth); "None" is certified by bounding the whole span. Uncertain when rounding
  /// defeats the certificate.
  Solve solve_quadratic(const Poly1& q, double x, double y, double z0, double zmax, double& root, Counters& c) const {
    auto none = [&] {
      ++c.depth_steps;
      return q.negative_on(z0, zmax) ? Solve::None : Solve::Uncertain;
    };
    const double a = q.c[2], b = q.c[1], k = q.c[0];
    if (a == 0) {
      if (b <= 0) return none();  // constant or decreasing: never inside after an outside z0
      root = -k / b;
    } else {
      double disc = b * b - 4 * a * k;
      if (disc < 0) return a < 0 ? none() : Solve::Uncertain;
      double r1, r2;
      quadratic_roots(a, b, k, disc, r1, r2);
      // Concave (a < 0): inside on [r1, r2], so from an outside z0 the entry is r1.
      // Convex (a > 0): inside outside (r1, r2), so from z0 within it the entry is r2.
      root = a < 0 ? r1 : r2;
      if (a < 0 && root < z0) return none();
    }
    if (root > zmax) return none();
    root = std::max(root, z0);
    const double d = std::max(tol_ / view_.distance_per_z(x, y, root), min_span(root));
    ++c.point_evals;
    if (q.eval(std::min(1.0, root + d)) < 0) return Solve::Uncertain;
    if (root - d > z0) {
      ++c.depth_steps;
      if (!q.negative_on(z0, root - d)) return Solve::Uncertain;
    }
    return Solve::Root;
  }

  /// A row of pixels over one concave quadric (spheres, ellipsoids, cylinders: a < 0 along every
  /// ray), solved together: the restrictions are formed incrementally along the row, roots in
  /// closed form, and each certified without the general bound code, since a concave quadratic's
  /// maximum over a span is at an end or at its vertex. Pixels whose certificate fails go to
  /// pixel(). The tape is lone_concave(). Returns false (nothing done) when the row is wider than
  /// kConcaveRowBlock.
  /// (Not inlined: its arrays would swell the stack frame of every level of bar()'s recursion.)
  [[gnu::noinline]] bool lone_concave_row(int x0, int x1, int j, double z0, const Tape& tape, Counters& c, ThreadScratch& s) {
    constexpr int kN = kConcaveRowBlock;
    const Quadric& q = ws_.quadric_in_m(tape.code[0]);
    const double a = q.a22;
    if (x1 - x0 > kN) return false;
    const double inv_2a = 0.5 / a;
    const double y = view_.pixel_y(j), ay = std::fabs(y);
    // Along the ray: a z^2 + b z + k with b, k functions of x (y fixed for the row).
    const double by = 2 * (q.a12 * y + q.b2), ky = y * (q.a11 * y + 2 * q.b1) + q.k;
    const double ky_abs = ay * (std::fabs(q.a11) * ay + 2 * std::fabs(q.b1)) + std::fabs(q.k);
    const bool ortho = !view_.perspective();
    const double d_ortho = tol_ / view_.distance_per_z(0, 0, 0);
    const int n = x1 - x0;
    // First the arithmetic of every pixel, branch free so it runs two pixels at a time (the square
    // roots and divisions are most of it); then each pixel's certificate, also branch free.
    double B[kN], K[kN], E[kN], R[kN], D[kN], DISC[kN];
    double xs[kN], ys[kN];
    for (int k = 0; k < n; ++k) {
      const double x = xs[k] = view_.pixel_x(x0 + k), ax = std::fabs(x);
      ys[k] = y;
      const double b = 2 * q.a02 * x + by, kk = x * (q.a00 * x + 2 * (q.a01 * y + q.b0)) + ky;
      // Rounding of the coefficients and of evaluating them at |z| <= 1 (see Quadric::along_z, Poly1::bound).
      E[k] = (ax * (std::fabs(q.a00) * ax + 2 * (std::fabs(q.a01) * ay + std::fabs(q.b0))) + ky_abs +
              2 * (std::fabs(q.a02) * ax + std::fabs(q.a12) * ay + std::fabs(q.b2)) + std::fabs(a)) *
             0x1p-46;
      const double disc = b * b - 4 * a * kk, sq = std::sqrt(std::max(disc, 0.0));
      // The smaller root, without cancellation: (-b + sqrt(disc)) / 2a when b <= 0, else 2k / (-b - sqrt(disc)).
      const double r_neg = (sq - b) * inv_2a, r_pos = 2 * kk / (-b - sq);
      B[k] = b, K[k] = kk, DISC[k] = disc, R[k] = b <= 0 ? r_neg : r_pos;
    }
    if (ortho)
      for (int k = 0; k < n; ++k) D[k] = d_ortho;
    else
      for (int k = 0; k < n; ++k) D[k] = tol_ / view_.distance_per_z(xs[k], y, R[k]);
    double root[kN];
    int state[kN];  // 1 hit, 0 certified miss, -1 uncertain
    // Every pixel's certificate, evaluated in full without branching, two pixels at a time: four
    // point values, two of them the maxima over spans (depth steps). (Branching on each was slower:
    // benchmark sphere, one thread, 16.3 -> 15.7 ms when this went branch free.)
    if (n % 2) B[n] = B[n - 1], K[n] = K[n - 1], E[n] = E[n - 1], R[n] = R[n - 1], D[n] = D[n - 1], DISC[n] = DISC[n - 1];
    const Lanes2 lo = splat2(z0), one = splat2(1.0);
    for (int k = 0; k < n; k += 2) {
      const Lanes2 b = load2(B + k), kk = load2(K + k), err = load2(E + k), r = load2(R + k);
      auto value = [&](Lanes2 z) { return (a * z + b) * z + kk; };
      // Maximum of the concave quadratic over [lo, hi]: its value at the vertex clamped to the span
      // (a vertex an ulp off changes that maximum by far less than err).
      const Lanes2 vertex = -b * inv_2a;
      auto max_over = [&](Lanes2 from, Lanes2 to) { return value(min2(max2(vertex, from), to)) + err; };
      // (A tolerance finer than M resolves at r, below min_span(r), cannot pass: r + d and r - d are
      // within an ulp or two of r, where the value is within err of 0. The search then says so.)
      const Lanes2 d = load2(D + k), before = r - d;
      const Mask2 outside_at_z0 = value(lo) + err < 0;  // else inside at z0, or too close to tell
      const Mask2 no_root = (load2(DISC + k) < 0) | (r < lo) | (r > one);
      const Mask2 miss = max_over(lo, one) < 0;
      // Inside one tolerance past the root (by more than the rounding err, as the outside tests are:
      // on a grazing ray the rounded quadratic's root can be off by more than the tolerance), and
      // outside all the way to one tolerance before it.
      const Mask2 entry = ~(value(min2(one, r + d)) - err < 0) & (~(before > lo) | (max_over(lo, max2(before, lo)) < 0));
      const Mask2 decided = outside_at_z0 & ((no_root & miss) | (~no_root & entry));
      // decided: 0 without a root (a certified miss), 1 with one (a hit); else -1.
      const Mask2 st = (decided & (no_root + 1)) | ~decided;
      state[k] = int(st[0]), root[k] = r[0];
      if (k + 1 < n) state[k + 1] = int(st[1]), root[k + 1] = r[1];
    }
    c.point_evals += 4 * uint64_t(n), c.depth_steps += 2 * uint64_t(n);
    // A hit here is certified within the tolerance d: its root plus d is inside, and everything from
    // z0 to the root minus d outside, both by more than the rounding allowance err.
    finish_batch<kN>(x0, j, n, n, xs, ys, root, state, tape, c, s, [&](int, int i, int row) { pixel(i, row, z0, tape, c, s); });
    return true;
  }

  /// How many of a batch's n pixels (rays (x[k], y[k]) on a one-leaf tape) are hits (state 1) at
  /// depth z[k] that certified_hit() fails. (For the polynomial blocks, whose entries are point
  /// values; the concave row certifies its own.)
  [[gnu::noinline]] int uncertified(const double* x, const double* y, const double* z, const int* state, int n,
                                    const Tape& tape, ThreadScratch& s) const {
    int fails = 0;
    for (int k = 0; k < n; ++k) {
      if (state[k] != 1) continue;
      ws_.restrict_to_ray(tape, x[k], y[k], s.pixel);
      fails += !certified_hit(s.pixel, x[k], y[k], z[k]);
    }
    return fails;
  }

  /// The ray of each pixel of a w x h block from (i0, j0), row by row, into x[k], y[k] (k = j w + i).
  void block_pixel_centres(int i0, int w, int j0, int h, double* x, double* y) const {
    for (int j = 0, k = 0; j < h; ++j) {
      const double yj = view_.pixel_y(j0 + j);
      for (int i = 0; i < w; ++i, ++k) x[k] = view_.pixel_x(i0 + i), y[k] = yj;
    }
  }

  /// The end of a batch of pixels solved together (a quadric row, a polynomial block): the hits'
  /// geometry stage by stage over the batch's hits (so that their square roots and divisions
  /// overlap), then each pixel in order: a hit (state 1) lit and written, an undecided one (state
  /// < 0) handed to `undecided(k, i, j)`, a certified miss (0) left empty. Pixel k of the batch is
  /// (i, j) = (i0 + k % w, j0 + k / w), its ray (x[k], y[k]); the tape is one leaf. N: the most pixels the
  /// caller's batches hold. Only the first `hits` entries of the arrays here are set or read, so
  /// none is zeroed (zeroing them was 4% of the benchmark sphere's render).
  template <int N, class Undecided>
  void finish_batch(int i0, int j0, int w, int n, const double* x, const double* y, const double* root,
                    const int* state, const Tape& tape, Counters& c, ThreadScratch& s, Undecided undecided) {
    const Instr& leaf = tape.code[0];
    Surface sf[N];
    glm::dvec3 to_eye[N];
    double hx[N], hy[N], hz[N];
    int hits = 0;
    for (int k = 0; k < n; ++k)
      if (state[k] == 1) hx[hits] = x[k], hy[hits] = y[k], hz[hits] = root[k], ++hits;
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // (GCC cannot see that only [0, hits) is read)
    hit_geometries<N>(hx, hy, hz, hits, tape, leaf, sf, to_eye);
#pragma GCC diagnostic pop
    // The pixel (i, j) of k counted along, not k % w and k / w: an integer division a pixel was a
    // tenth of the benchmark sphere's render.
    for (int k = 0, h = 0, i = i0, j = j0; k < n; ++k) {
      const int pi = i, pj = j;
      if (++i == i0 + w) i = i0, ++j;
      if (state[k] != 1) {
        if (state[k] < 0) undecided(k, pi, pj);
        continue;
      }
      ++c.hit_pixels;
      if (lit_) light_hit(x[k], y[k], to_eye[h], int(leaf.leaf), s, sf[h]);
      write(pi, pj, sf[h], s);
      ++h;
    }
  }

  /// The pixels of a bar over one opaque polynomial leaf (at most polynomial_block() wide), together:
  /// pixel()'s probing search (probe_entry()), but with kBlockProbes probes, every pixel's point values
  /// at z0 and its probes evaluated first, without branches, so the processor overlaps their Horner chains; then
  /// each pixel's bracket halved to the tolerance and certified by one bound, as probe_entry()
  /// would; then the hits' geometry. Pixels the probes leave undecided go to pixel(), which
  /// searches them from z0 as before. False when the bar is not of this kind.
  /// (Not inlined: its arrays would swell the stack frame of every level of bar()'s recursion.)
  [[gnu::noinline]] bool lone_polynomial_block(int x0, int x1, int y0, int y1, double z0, const Tape& tape, Counters& c,
                                               ThreadScratch& s) {
    constexpr int kN = kPolynomialBlock * kPolynomialBlock;
    const Instr& leaf = tape.code[0];
    const PolynomialRays* rays = ws_.polynomial_rays(leaf);
    const int most = polynomial_block(tape);
    if (leaf.value || x1 - x0 > most || y1 - y0 > most) return false;
    if (scene_.materials[size_t(ws_.leaf(int(leaf.leaf)).material)].may_be_translucent()) return false;
    if (rays) return eye_polynomial_block(x0, x1, y0, y1, z0, tape, c, s, *rays);
    const Polynomial& poly = ws_.polynomial_in_m(leaf);
    const int w = x1 - x0, n = w * (y1 - y0);
    const bool persp = view_.perspective();
    const double ortho_step = tol_ / view_.distance_per_z(0, 0, z0);
    Poly1 P[kN];
    double X[kN], Y[kN], len[kN], Z[kN][kBlockProbes + 1], F[kN][kBlockProbes + 1];
    // Stage by stage over the pixels (short loops of independent work: in perspective each pixel's
    // step is a chain of a square root and three divisions).
    double step[kN];
    block_pixel_centres(x0, w, y0, y1 - y0, X, Y);
    for (int k = 0; k < n; ++k) len[k] = persp ? view_.ray_length(X[k], Y[k]) : 1;
    // In perspective z_at_distance_on(len, distance_on(len, z0) + tol) - z0, in closed form: with
    // u = (f + n) - z0 (f - n) and L = 2 f n len, tol u^2 / ((f - n) (L + tol u)), one division.
    const double nr = view_.camera().near, fr = view_.camera().far, u0 = (fr + nr) - z0 * (fr - nr);
    for (int k = 0; k < n; ++k)
      step[k] = persp ? tol_ * u0 * u0 / ((fr - nr) * (2 * fr * nr * len[k] + tol_ * u0)) : ortho_step;
    // The probes' depths, spaced as in probe_entry() (two even steps, then doubling); orthographic
    // views step alike for every pixel: the first pixel's, copied.
    for (int k = 0; k < (persp ? n : 1); ++k) {
      Z[k][0] = z0;
      for (int j = 1; j <= kBlockProbes; ++j) {
        Z[k][j] = slab_end(Z[k][j - 1], step[k]);
        if (j > 1) step[k] *= 2;
      }
    }
    if (!persp)
      for (int k = 1; k < n; ++k) std::copy(Z[0], Z[0] + kBlockProbes + 1, Z[k]);
    double rows[kPolynomialBlock];
    for (int j = 0; j < y1 - y0; ++j) rows[j] = view_.pixel_y(y0 + j);
    // In an orthographic view of p = a(x, y) + g(z) every pixel of the bar has the same probe depths
    // and the same restriction but for its constant: the Horner chains of g are the bar's, and each
    // pixel adds its constant last (as its own chain would: bit for bit the same values); the
    // certificates' bounds of g are the bar's too, one per probe span asked for. A separable p
    // forms only each pixel's constant and its error (C0, E); else the whole restrictions (P).
    const bool shared = !persp && poly.depth_separate();
    const bool constants_only = shared && poly.separable();
    double C0[kN], E[kN];
    if (constants_only) {
      poly.along_z_grid_constants(X, w, rows, y1 - y0, C0, E);  // X[0, w) are the columns' x
    } else {
      poly.along_z_grid(X, w, rows, y1 - y0, P);
      for (int k = 0; k < n; ++k) C0[k] = P[k].c[0], E[k] = P[k].coefficient_error;
    }
    ThreadScratch::SharedProbes& sp = s.shared;
    if (shared) {
      if (sp.leaf != int(leaf.leaf) || sp.z0 != z0) {
        sp.leaf = int(leaf.leaf), sp.z0 = z0;
        Poly1& g = sp.g;
        if (constants_only) poly.along_z(X[0], rows[0], P[0]);
        g = P[0];
        g.c[0] = 0, g.coefficient_error = 0;
        double* v = sp.value;
        for (int j = 0; j <= kBlockProbes; ++j) v[j] = g.c[g.degree];
        for (int e = g.degree - 1; e >= 1; --e)
          for (int j = 0; j <= kBlockProbes; ++j) v[j] = v[j] * Z[0][j] + g.c[e];
        for (int j = 0; j <= kBlockProbes; ++j) v[j] = g.degree > 0 ? v[j] * Z[0][j] : 0;
        for (bool& b : sp.bounded) b = false;
        sp.halved = 0;
        c.point_evals += kBlockProbes + 1;
      }
      for (int k = 0; k < n; ++k)
        for (int j = 0; j <= kBlockProbes; ++j) F[k][j] = sp.value[j] + C0[k];
    } else {
      for (int k = 0; k < n; ++k) probe_values<kBlockProbes>(P[k], Z[k], F[k]);
      c.point_evals += uint64_t(n) * (kBlockProbes + 1);
    }
    // Whether [z0, za] is outside for pixel k: up to its last outside probe j, or further where
    // halving moved za on (in an orthographic view of p = a(x, y) + g(z), by g's bound over [z0, za]
    // either way, shared by the bar's pixels that reach the same za; else by the pixel's own bound).
    auto certified = [&](int k, int j, double za) {
      if (!shared) {
        ++c.depth_steps;
        return P[k].negative_on(z0, za);
      }
      // g's bound over [z0, za]: at a probe, once a bar; where halving moved za, once for each
      // halving point the bar's pixels reach (up to kHalved of them; past that, each time).
      const Interval* gb = nullptr;
      Interval fresh;
      if (za == Z[k][j]) {
        if (!sp.bounded[j]) {
          ++c.depth_steps;
          sp.bound[j] = sp.g.bound(z0, za), sp.bounded[j] = true;
        }
        gb = &sp.bound[j];
      } else {
        for (int h = 0; h < sp.halved && !gb; ++h)
          if (sp.halved_at[h] == za) gb = &sp.halved_bound[h];
        if (!gb) {
          ++c.depth_steps;
          fresh = sp.g.bound(z0, za), gb = &fresh;
          if (sp.halved < sp.kHalved) sp.halved_at[sp.halved] = za, sp.halved_bound[sp.halved++] = fresh;
        }
      }
      // p = g + c0 exactly (the same coefficients): its bound is g's shifted by c0, rounded up, plus
      // the error of this pixel's coefficients.
      return round_up(gb->hi + C0[k]) + E[k] < 0;
    };
    double root[kN] = {};  // (set for every hit; zeroed so the compiler can see it)
    int state[kN];         // 1 hit, -1 undecided
    for (int k = 0; k < n; ++k) {
      auto longer = [&](double a, double b) { return longer_than_tolerance(len[k], a, b); };
      auto certify = [&](int j, double za) { return certified(k, j, za); };
      // (g's chain plus the pixel's constant last: P[k]'s own values, bit for bit.)
      auto eval = [&](double z) { return shared ? sp.g.eval(z) + C0[k] : P[k].eval(z); };
      state[k] = entry_from_probes<kBlockProbes>(Z[k], F[k], eval, longer, certify, c, root[k]) ? 1 : -1;
    }
    const bool cells = shared && depth_cells_leaf_ == int(leaf.leaf);
    if (certify_) [[unlikely]]
      c.unreachable += uncertified(X, Y, root, state, n, tape, s);
    finish_batch<kN>(x0, y0, w, n, X, Y, root, state, tape, c, s, [&](int k, int i, int j) {
      // Undecided: its search from z0 would repeat the probes, which failed. With g's depth cells
      // it starts at the first cell after z0 that may hold the surface (probing afresh from there),
      // or is a certified miss when none may.
      const double start = cells && F[k][0] < 0 ? depth_cells_.first_maybe(z0, C0[k], E[k]) : z0;
      if (start < 1) pixel(i, j, start, tape, c, s, /*probe=*/start > z0);
    });
    return true;
  }

  /// lone_polynomial_block() in perspective for a polynomial separable in its own frame: the same
  /// probes, halving and certificates, but along each pixel's ray from the eye in t, its eye depth
  /// over the far plane's, where the restriction is a few products a ray (PolynomialRays) and
  /// distance is len * far * t, linear; the hits go back to M's depth for their geometry.
  [[gnu::noinline]] bool eye_polynomial_block(int x0, int x1, int y0, int y1, double z0, const Tape& tape, Counters& c,
                                              ThreadScratch& s, const PolynomialRays& rays) {
    constexpr int kN = kEyeBlock * kEyeBlock;
    const Instr& leaf = tape.code[0];
    const int w = x1 - x0, n = w * (y1 - y0);
    const double nr = view_.camera().near, fr = view_.camera().far;
    // t at z0, rounded down, so that spans certified from it cover z0 (the parent proved what lies
    // before).
    const double t0 = view_.distance_on(1, z0) / fr * (1 - 0x1p-50);
    // A hit's t back to M's depth (the inverse of distance_on(1, z) / far), kept in [z0, 1].
    auto depth_of = [&](double t) { return std::clamp(((fr + nr) - 2 * nr / t) / (fr - nr), z0, 1.0); };
    Poly1 P[kN];
    double X[kN], Y[kN], along[kN], T[kN][kEyeProbes + 1], F[kN][kEyeProbes + 1];  // along: distance per unit of t
    block_pixel_centres(x0, w, y0, y1 - y0, X, Y);
    for (int k = 0; k < n; ++k) along[k] = view_.ray_length(X[k], Y[k]) * fr;
    for (int k = 0; k + 1 < n; k += 2)
      rays.along2(ws_.polynomial_ray_direction(leaf, X[k], Y[k]), ws_.polynomial_ray_direction(leaf, X[k + 1], Y[k + 1]),
                  P[k], P[k + 1]);
    if (n % 2) rays.along(ws_.polynomial_ray_direction(leaf, X[n - 1], Y[n - 1]), P[n - 1]);
    double root[kN] = {};  // (set for every hit; zeroed so the compiler can see it)
    double troot[kN];      // a hit's t
    int state[kN];         // 1 hit, -1 undecided
    // Certificates wait, so that they go in pairs (negative_on2): a pixel whose bracket was found
    // counts as hit until its span [t0, pend_at] fails.
    int pend_k[kEyeBlock];
    double pend_at[kEyeBlock];
    int pending = 0;
    auto certify_pending = [&] {
      c.depth_steps += uint64_t(pending);
      for (int i = 0; i < pending; i += 2) {
        bool ok[2];
        if (i + 1 < pending) negative_on2(P[pend_k[i]], t0, pend_at[i], P[pend_k[i + 1]], t0, pend_at[i + 1], ok);
        else ok[0] = P[pend_k[i]].negative_on(t0, pend_at[i]);
        for (int l = 0; l < 2 && i + l < pending; ++l)
          if (!ok[l]) state[pend_k[i + l]] = -1;
      }
      pending = 0;
    };
    // The probes, spaced as in probe_entry() (two even steps, then doubling) from one tolerance
    // step, of the pixels [k0, k1) but those already hit; then their entries from the probes.
    auto probed_entries = [&](int k0, int k1) {
      for (int k = k0; k < k1; ++k) {
        if (state[k] == 1) continue;
        double step = tol_ / along[k];
        T[k][0] = t0;
        for (int j = 1; j <= kEyeProbes; ++j) {
          T[k][j] = std::min(1.0, T[k][j - 1] + step);
          if (j > 1) step *= 2;
        }
        probe_values<kEyeProbes>(P[k], T[k], F[k]);
        c.point_evals += kEyeProbes + 1;
      }
      for (int k = k0; k < k1; ++k) {
        if (state[k] == 1) continue;
        auto longer = [&](double a, double b) { return longer_than_tolerance_along(along[k], a, b); };
        auto defer = [&](int, double ta) {
          pend_k[pending] = k, pend_at[pending++] = ta;
          return true;
        };
        auto eval = [&](double t) { return P[k].eval(t); };
        state[k] = entry_from_probes<kEyeProbes>(T[k], F[k], eval, longer, defer, c, troot[k]) ? 1 : -1;
      }
    };
    // Every pixel but the first first tries a tolerance bracket at the root its neighbours predict
    // (the surface is continuous across most of a block: from the left in the first row, from above
    // in the others, linearly where two neighbours hit), whose certificate is the probes' one, and
    // probes only where that fails. (Row by row: a later row's pixels are independent work, as the
    // probes are. The first row's predictions may come from brackets still to be certified.)
    auto predicted_entry = [&](int k, int d) {  // d: the neighbours' offset, 1 or w
      if (state[k - d] != 1) return;
      const bool two = k - 2 * d >= 0 && (d == w || k % w >= 2) && state[k - 2 * d] == 1;
      const double predicted = two ? 2 * troot[k - d] - troot[k - 2 * d] : troot[k - d];
      double at;
      if (!bracket_near(P[k], t0, predicted, along[k], c, at, troot[k])) return;
      state[k] = 1, pend_k[pending] = k, pend_at[pending++] = at;
    };
    std::fill(state, state + n, -1);
    probed_entries(0, 1);
    for (int k0 = 0; k0 < n; k0 += w) {
      const int from = std::max(k0, 1);
      for (int k = from; k < k0 + w; ++k) predicted_entry(k, k0 == 0 ? 1 : w);
      certify_pending();
      probed_entries(from, k0 + w);
      certify_pending();
    }
    for (int k = 0; k < n; ++k)
      if (state[k] == 1) root[k] = depth_of(troot[k]);
    // Undecided pixels search on in t from t0 (not in M, where each would restrict its ray again);
    // what that cannot settle goes to the search in M.
    for (int k = 0; k < n; ++k) {
      if (state[k] == 1 || !(F[k][0] < 0)) continue;
      double tr = 0;
      const int found = eye_search(P[k], T[k][0], T[k][kEyeProbes] - T[k][0], along[k], c, tr);
      if (found > 0) state[k] = 1, root[k] = depth_of(tr);
      else if (found == 0) state[k] = 0;
    }
    if (certify_) [[unlikely]]
      c.unreachable += uncertified(X, Y, root, state, n, tape, s);
    finish_batch<kN>(x0, y0, w, n, X, Y, root, state, tape, c, s,
                     [&](int, int i, int j) { pixel(i, j, z0, tape, c, s, /*probe=*/false); });
    return true;
  }

  /// An eye-block pixel's bracket near a predicted root: one tolerance step long, centred there,
  /// moved up to kEyeMoves steps on or back until p < 0 at its near end (into `near`) and >= 0 at
  /// its far end; the false-position root into `root`. What lies between t0 and `near` is still to
  /// be certified outside, as with the probes' brackets. False (no bracket, or it reaches t0 or 1):
  /// the caller probes.
  bool bracket_near(const Poly1& p, double t0, double predicted, double along, Counters& c, double& near,
                    double& root) const {
    const double step = tol_ / along;
    double a = predicted - 0.5 * step, b = a + step;
    if (!(a > t0 && b < 1)) return false;
    double fa = p.eval(a), fb = p.eval(b);
    c.point_evals += 2;
    for (int m = 0; m < kEyeMoves && !(fa < 0 && fb >= 0); ++m) {
      ++c.point_evals;
      if (!(fa < 0)) {  // the surface (or something inside) is nearer: back one step
        b = a, fb = fa, a = b - step;
        if (!(a > t0)) return false;
        fa = p.eval(a);
      } else {  // farther on
        a = b, fa = fb, b = a + step;
        if (!(b < 1)) return false;
        fb = p.eval(b);
      }
    }
    if (!(fa < 0 && fb >= 0) || longer_than_tolerance_along(along, a, b)) return false;
    near = a;
    root = false_position(a, b, fa, fb);
    return true;
  }

  /// The first point inside along one eye ray p(t) from t0 (p(t0) < 0), `along` its distance per
  /// unit of t: slabs galloping through what bounds prove outside and halved where they may not, as
  /// search() does in M, from a first slab of `first` (the probes' span, where they found no point
  /// inside: the surface, if any, is most likely beyond it). 1 with the root of the first
  /// slab no longer than the tolerance whose far end is inside (everything before it proved
  /// outside) in `root`; 0 when all of [t0, 1] is proved outside; -1 when neither (both ends of a
  /// tolerance slab outside, or the step budget spent): the caller searches in M.
  int eye_search(const Poly1& p, double t0, double first, double along, Counters& c, double& root) const {
    // (No even steps first, as search() takes: the probes were them. The first slab proved outside
    // already doubles the step.)
    double t = t0, step = std::max(first, tol_ / along), maybe_end = t0;
    for (int budget = 256; t < 1 && budget > 0; --budget) {
      const double tb = std::min(1.0, t + step);
      if (!(tb > t)) return -1;
      ++c.depth_steps;
      if (p.negative_on(t, tb)) {
        t = tb;
        if (t >= maybe_end) step *= 2;
        continue;
      }
      if (longer_than_tolerance_along(along, t, tb)) {
        // Where p rises across the slab, point values settle it (rising_root.h).
        const RisingRoot r = rising_root(p, t, tb, [&](double u, double v) { return longer_than_tolerance_along(along, u, v); });
        c.point_evals += uint64_t(r.point_values), c.depth_steps += uint64_t(r.bounds);
        if (r.found) {
          root = r.root;
          return 1;
        }
        step = 0.5 * (tb - t), maybe_end = tb;
        continue;
      }
      ++c.point_evals;
      const double fb = p.eval(tb);
      if (!(fb >= 0)) return -1;
      ++c.point_evals;
      const double fa = p.eval(t);
      if (!(fa < 0)) return -1;
      root = false_position(t, tb, fa, fb);
      return 1;
    }
    return t >= 1 ? 0 : -1;
  }

  /// The values of p at a block pixel's probe depths `at` into `f`, as one interleaved Horner chain.
  template <int Probes>
  static void probe_values(const Poly1& p, const double* at, double* f) {
    double v[Probes + 1];
    for (int j = 0; j <= Probes; ++j) v[j] = p.c[p.degree];
    for (int e = p.degree - 1; e >= 0; --e)
      for (int j = 0; j <= Probes; ++j) v[j] = v[j] * at[j] + p.c[e];
    for (int j = 0; j <= Probes; ++j) f[j] = v[j];
  }

  /// A block pixel's entry from its probes (depths `at` from the start at[0], p's values `f` there,
  /// `eval(z)` p's value at z),
  /// as probe_entry() finds it: the first probe inside, its bracket halved while `longer`, the span
  /// from the start to the bracket's outside end za certified by `certified(j, za)` (j the last
  /// outside probe), then the false-position root into `root`. False: undecided.
  template <int Probes, class Eval, class Longer, class Certified>
  bool entry_from_probes(const double* at, const double* f, Eval eval, Longer longer, Certified certified, Counters& c,
                         double& root) const {
    if (!(f[0] < 0)) return false;
    int j = 1;
    while (j <= Probes && !(f[j] >= 0 && at[j] > at[j - 1])) ++j;
    if (j > Probes) return false;
    double za = at[j - 1], zb = at[j], fa = f[j - 1], fb = f[j];
    auto value = [&](double z) {
      ++c.point_evals;
      return eval(z);
    };
    if (!halve_while(za, zb, fa, fb, value, longer)) return false;
    if (za > at[0] && !certified(j - 1, za)) return false;
    root = false_position(za, zb, fa, fb);
    return true;
  }

  /// The ray's entry into a quadric union (see quadric_union) in `h`; false leaves it to the
  /// subdivision.
  bool quadrics(double x, double y, double z0, const Tape& tape, Counters& c, RayHit& h) const {
    const Instr& r = tape.root();
    const uint32_t n = r.op == Op::Quadric ? 1 : r.b;
    h = RayHit{};
    for (uint32_t k = 0; k < n; ++k) {
      const Instr& leaf = r.op == Op::Quadric ? r : tape.code[tape.args[r.a + k]];
      Poly1 q;
      ws_.quadric_in_m(leaf).along_z(x, y, q);
      ++c.point_evals;
      if (q.eval(z0) >= 0) return false;
      double root;
      Solve res = solve_quadratic(q, x, y, z0, h.z, root, c);
      if (res == Solve::Uncertain) return false;
      if (res == Solve::Root && root <= h.z) h = {true, root, &leaf};
    }
    return true;
  }

  /// Fallback search by world-space point values only (M's own values are as unresolved as its
  /// bounds here): steps of 5% of the distance travelled, so nothing thicker than that is stepped
  /// over, then bisection of the first sign change down to the tolerance or to what M can resolve.
  bool march(const Tape& t, double z, double x, double y, bool exit, double& zi, Counters& c, ThreadScratch& s) const {
    auto value = [&](double zz) {
      ++c.point_evals;
      double v = ws_.sample_world(t, view_.to_world(x, y, zz), s.samples).value;
      return exit ? -v : v;
    };
    double dist = view_.distance(x, y, z);
    while (z < 1) {
      dist += std::max(tol_, 0.05 * dist);
      double zb = std::min(1.0, std::max(view_.z_at_distance(x, y, dist), z + min_span(z)));
      if (value(zb) >= 0) {
        while (zb - z > 2 * min_span(z) && view_.distance(x, y, zb) - view_.distance(x, y, z) > tol_) {
          double zm = 0.5 * (z + zb);
          (value(zm) >= 0 ? zb : z) = zm;
        }
        zi = zb;
        return true;
      }
      z = zb;
    }
    return false;
  }

  /// Smallest depth span worth testing at z: a few ulps, below which M cannot resolve depth.
  static double min_span(double z) { return std::max(std::fabs(z), 0x1p-30) * 0x1p-50; }
  /// min_span() in each lane.
  static Lanes2 min_span(Lanes2 z) { return max2(abs2(z), splat2(0x1p-30)) * 0x1p-50; }
  /// The end of the slab of length `step` from z: at least min_span(z) long, and not past M's far plane.
  static double slab_end(double z, double step) { return std::min(1.0, z + std::max(step, min_span(z))); }

  /// Root of the 1-D program in [za, zb], where value(za) < 0 <= value(zb) = fb and zb - za is within
  /// the tolerance: one false-position step, whose error is second order in the (already small) span.
  double refine(const PixelProgram& p, double za, double zb, double fb, Counters& c) const {
    double fa = p.value(za);
    ++c.point_evals;
    if (!(fa < 0)) return za;
    return false_position(za, zb, fa, fb);
  }

  /// The slab [z, zb] may hold the surface but both its ends are outside (fb = value(zb) < 0). The
  /// usual reason is a surface just beyond zb, within the slack of the slab's bound: so first look
  /// one tolerance step (`step`) further, at zc. Inside there, the root zr of [zb, zc] is within the
  /// tolerance of the first point inside once nothing before zr - tol is inside (the first point
  /// inside is then in [zr - tol, zc], and zc - zr < zc - zb, which is within the tolerance): only
  /// [z, zr - tol] is left to prove empty, the slab's end away from the surface, where one bound
  /// usually does. Otherwise (outside at zc, or that span not proved empty) false: the caller
  /// searches the slab for a thin feature as before.
  bool just_beyond(const PixelProgram& p, double z, double zb, double fb, double len, double step, double tol,
                   double& zi, Counters& c) const {
    const double zc = slab_end(zb, step);
    if (!(zc > zb) || longer_than_tolerance(len, zb, zc, tol)) return false;
    const double fc = p.value(zc);
    ++c.point_evals;
    if (!(fc >= 0)) return false;
    const double zr = false_position(zb, zc, fb, fc);
    // The depth one tolerance before zr, moved a few ulps later so that rounding tends to widen the
    // span proved; what rounding is left (ulps of the depth map's terms) is of the order of the
    // 2^-40 slack longer_than_tolerance allows.
    double zcut = view_.perspective() ? view_.z_at_distance_on(len, view_.distance_on(len, zr) - tol)
                                      : zr - tol / view_.distance_per_z(0, 0, zr);
    zcut += 4 * min_span(zcut);
    if (zcut > z) {
      ++c.depth_steps;
      if (!p.bound(z, zcut).negative()) return false;
    }
    zi = zr;
    return true;
  }

  /// Whether [za, zb] on the ray whose ray_length() is `len` is longer than the tolerance in distance
  /// (with a relative slack of 2^-40 for the rounding of the two distances and of the step).
  /// (Orthographic distance is linear in depth: one product, without the two distances' cancellation;
  /// it is called at every halving of a bracket.)
  bool longer_than_tolerance(double len, double za, double zb, double tol) const {
    if (!view_.perspective()) return (zb - za) * ortho_distance_per_z_ > tol * (1 + 0x1p-40);
    return view_.distance_on(len, zb) - view_.distance_on(len, za) > tol * (1 + 0x1p-40);
  }
  bool longer_than_tolerance(double len, double za, double zb) const { return longer_than_tolerance(len, za, zb, tol_); }
  /// The same along an eye ray in t, whose distance is `along` per unit of t (the same slack).
  bool longer_than_tolerance_along(double along, double ta, double tb) const {
    return along * (tb - ta) > tol_ * (1 + 0x1p-40);
  }

  /// A feature thinner than the tolerance inside [za, zb], whose end points are both outside: search
  /// it front first by bisection with bounds, accepting the first point found inside.
  bool thin_feature(const PixelProgram& p, double za, double zb, int levels, double& zi, Counters& c) const {
    double zm = 0.5 * (za + zb);
    if (!(zm > za && zm < zb)) return false;
    double halves[2][2] = {{za, zm}, {zm, zb}};
    for (auto& h : halves) {
      Interval r = p.bound(h[0], h[1]);
      ++c.depth_steps;
      if (r.negative()) continue;
      double fm = p.value(h[1]);
      ++c.point_evals;
      if (fm >= 0 && h[1] < zb) {
        zi = refine(p, h[0], h[1], fm, c);
        return true;
      }
      if (levels > 0 && thin_feature(p, h[0], h[1], levels - 1, zi, c)) return true;
    }
    return false;
  }

  /// A shaded surface point and the AOVs of its pixel.
  /// Its members are left unset by default: shade() sets every one on each path (zeroing the whole
  /// 96 bytes first compiled to a `rep stos`, 7% of the benchmark sphere's render).
  struct Surface {
    glm::dvec3 colour, normal, position;
    double alpha, distance;
    int id;
  };

  /// Shades the surface at the hit `h` (depth in M) on the ray (x, y). The leaf whose surface it is
  /// comes with the hit where the search knew it (quadric unions, lone leaves), which spares
  /// evaluating the whole tape.
  Surface shade(double x, double y, const RayHit& h, const Tape& tape, ThreadScratch& s) const {
    Surface out;
    const Instr* surface = h.surface;
    if (!surface && tape.code.size() == 1 && tape.code[0].op != Op::Const) surface = &tape.code[0];
    if (depth_only_ || surface) {
      const glm::dvec3 to_eye = hit_geometry(x, y, h.z, tape, surface ? *surface : tape.code[0], out, &s.pixel);
      if (lit_) light_hit(x, y, to_eye, int(surface->leaf), s, out);
      return out;
    }
    out.distance = view_.distance(x, y, h.z);
    out.position = view_.to_world(x, y, h.z);
    WorkScene::PointSample sample = ws_.sample_world(tape, out.position, s.samples);
    const glm::dvec3 to_eye = eye_direction(out.position);
    out.normal = normal_of(sample.gradient, to_eye);
    light_hit(x, y, to_eye, sample.leaf >= 0 ? sample.leaf : 0, s, out);
    return out;
  }

  /// The first half of shade() for a hit at depth z on a known leaf: the distance, position and
  /// normal of `out` (every member when only depth is asked for); returns the direction to the eye.
  /// `program`: the thread's pixel program, whose rays and accessors a grid's normal reads from.
  glm::dvec3 hit_geometry(double x, double y, double z, const Tape& tape, const Instr& leaf, Surface& out,
                          const PixelProgram* program = nullptr) const {
    out.distance = view_.distance(x, y, z);
    if (depth_only_) {  // nothing else is asked for
      out.colour = out.normal = out.position = glm::dvec3(0);
      out.alpha = 1, out.id = 0;
      return glm::dvec3(0);
    }
    out.position = view_.to_world(x, y, z);
    const glm::dvec3 to_eye = eye_direction(out.position);
    out.normal = normal_of(ws_.gradient_world(tape, leaf, out.position, program), to_eye);
    return to_eye;
  }

  /// hit_geometry() of n hits on one leaf (rays (x[k], y[k]) at depths z[k]), stage by stage over
  /// all of them: positions, gradients, normals. Independent hits side by side let the square roots
  /// and divisions overlap, and a gradient is not read back while its parts are still being stored
  /// (hit by hit, those two waits were a fifth of the tanglecube's render).
  /// (Not inlined: inlined into its callers, the positions' projective maps and distances were
  /// left out of line instead, sphere Z and N 229M -> 244M instructions a render.)
  template <int N>  // n <= N
  [[gnu::noinline]] void hit_geometries(const double* x, const double* y, const double* z, int n, const Tape& tape, const Instr& leaf,
                      Surface* out, glm::dvec3* to_eye) const {
    if (depth_only_) {
      for (int k = 0; k < n; ++k) to_eye[k] = hit_geometry(x[k], y[k], z[k], tape, leaf, out[k]);
      return;
    }
    glm::dvec3 position[N], gradient[N];  // (only the first n are set and read)
    // Two hits at a time (an odd last one twice), so that their square roots and divisions go in
    // pairs: sqrtpd and divpd cost what one sqrtsd or divsd does. Lane by lane the same operations as
    // hit_geometry()'s, bit for bit.
    const bool persp = view_.perspective();
    const glm::dvec3 eye = view_.camera().position;
    for (int k = 0; k < n; k += 2) {
      const int k1 = std::min(k + 1, n - 1);
      Lanes2 p[3], distance;
      view_.to_world2(Lanes2{x[k], x[k1]}, Lanes2{y[k], y[k1]}, Lanes2{z[k], z[k1]}, p, distance);
      Lanes2 e[3];
      if (persp) {  // glm::normalize(eye - p): (eye - p) * (1 / sqrt(dot))
        for (int a = 0; a < 3; ++a) e[a] = eye[a] - p[a];
        const Lanes2 inv = 1.0 / sqrt2(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        for (int a = 0; a < 3; ++a) e[a] *= inv;
      } else {
        for (int a = 0; a < 3; ++a) e[a] = splat2(ortho_to_eye_[a]);
      }
      for (int l = 0; l < 2 && k + l < n; ++l) {
        out[k + l].distance = distance[l];
        position[k + l] = out[k + l].position = glm::dvec3(p[0][l], p[1][l], p[2][l]);
        to_eye[k + l] = glm::dvec3(e[0][l], e[1][l], e[2][l]);
      }
    }
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // (GCC cannot see that only [0, n) is read)
    ws_.gradients_world(tape, leaf, position, gradient, n);
#pragma GCC diagnostic pop
    // normal_of() two at a time.
    for (int k = 0; k < n; k += 2) {
      const int k1 = std::min(k + 1, n - 1);
      Lanes2 g[3];
      for (int a = 0; a < 3; ++a) g[a] = Lanes2{gradient[k][a], gradient[k1][a]};
      const Lanes2 length = sqrt2(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]), scale = -1.0 / length;
      const Mask2 nonzero = length > 0.0;
      for (int l = 0; l < 2 && k + l < n; ++l)
        out[k + l].normal = nonzero[l] ? glm::dvec3(g[0][l] * scale[l], g[1][l] * scale[l], g[2][l] * scale[l])
                                       : to_eye[k + l];
    }
  }

  glm::dvec3 eye_direction(const glm::dvec3& p) const {
    return view_.perspective() ? glm::normalize(view_.camera().position - p) : ortho_to_eye_;
  }

  /// The outward unit normal from the gradient of F (which points inside); facing the eye where the
  /// gradient vanishes.
  static glm::dvec3 normal_of(const glm::dvec3& gradient, const glm::dvec3& to_eye) {
    const double gl = glm::length(gradient);
    return gl > 0 ? gradient * (-1 / gl) : to_eye;
  }

  /// The second half of shade(): id, colour and alpha of `out` (position and normal set), lit as the
  /// surface of `leaf`.
  void light_hit(double x, double y, const glm::dvec3& to_eye, int leaf, ThreadScratch& s, Surface& out) const {
    const Leaf& l = ws_.leaf(leaf);
    glm::dvec3 facing = glm::dot(out.normal, to_eye) < 0 ? -out.normal : out.normal;
    const Material& own = scene_.materials[size_t(l.material)];
    out.id = l.id;
    if (textures_ && textured_[size_t(l.material)]) light_textured(x, y, l, own, facing, to_eye, s, out);
    else light(own, facing, to_eye, s, out);
  }

  /// light() with the material's textures applied at the surface point first.
  [[gnu::noinline]] void light_textured(double x, double y, const Leaf& l, const Material& own, const glm::dvec3& facing,
                                        const glm::dvec3& to_eye, ThreadScratch& s, Surface& out) const {
    if (!s.textures) s.textures = textures_->thread();
    const PixelFootprint fp = pixel_footprint(view_, x, y, out.position, facing);
    const Material textured = textures_->apply(own, {out.position, facing, fp.dpdx, fp.dpdy, l.world_to_object}, *s.textures);
    light(textured, facing, to_eye, s, out);
  }

  /// The colour and alpha of `out` (position set) lit with material m.
  void light(const Material& m, const glm::dvec3& facing, const glm::dvec3& to_eye, ThreadScratch& s, Surface& out) const {
    if (fb_.r.empty()) {
      out.colour = glm::dvec3(0);
    } else if (fog_) {
      if (!s.fog) s.fog = fog_->scratch();
      out.colour = shader_.shade(m, out.position, facing, to_eye,
                                 [&](size_t k) { return fog_->transmittance_to_light(k, out.position, *s.fog); });
    } else {
      out.colour = shader_.shade(m, out.position, facing, to_eye);
    }
    out.colour += m.emission;
    out.alpha = m.opacity;
  }

  /// Writes a pixel: composited (premultiplied) colour and alpha, the AOVs of the first surface;
  /// each only where it was asked for. Channels come in the groups of Aovs (FrameBuffer::resize), so
  /// one test stands for each group.
  void write(int i, int j, const Surface& first, const glm::dvec3& colour, double alpha, ThreadScratch& s) {
    FrameTile& t = *s.tile;
    const int k = t.written(i, j);
    if (t.has(Channel::R)) write_colour(t, k, colour, alpha);
    write_aovs(t, k, first);
  }
  /// write() of a lone surface: its own colour, premultiplied here, only when colour is asked for.
  /// (Premultiplying in the caller read alpha back right after light() stored it, by a wider load
  /// that store forwarding cannot serve: benchmark sphere, Z and N, one thread 15.9 -> 14.2 ms.)
  void write(int i, int j, const Surface& only, ThreadScratch& s) {
    FrameTile& t = *s.tile;
    const int k = t.written(i, j);
    if (t.has(Channel::R)) write_colour(t, k, only.alpha * only.colour, only.alpha);
    write_aovs(t, k, only);
  }
  using Channel = FrameTile::Channel;
  static void write_colour(FrameTile& t, int k, const glm::dvec3& colour, double alpha) {
    t.channel(Channel::R)[k] = float(colour.r), t.channel(Channel::G)[k] = float(colour.g);
    t.channel(Channel::B)[k] = float(colour.b), t.channel(Channel::A)[k] = float(alpha);
  }
  static void write_aovs(FrameTile& t, int k, const Surface& first) {
    auto set = [&](Channel ch, double v) { t.channel(ch)[k] = float(v); };
    if (t.has(Channel::Z)) set(Channel::Z, first.distance);
    if (t.has(Channel::NX)) set(Channel::NX, first.normal.x), set(Channel::NY, first.normal.y), set(Channel::NZ, first.normal.z);
    if (t.has(Channel::PX)) set(Channel::PX, first.position.x), set(Channel::PY, first.position.y), set(Channel::PZ, first.position.z);
    if (t.has(Channel::ID)) set(Channel::ID, first.id);
    if (t.has_depth()) t.depth()[k] = first.distance;
  }

  const Scene& scene_;
  const View& view_;
  const WorkScene& ws_;
  const PhongShader shader_;
  const double tol_;
  FrameBuffer& fb_;
  tbb::enumerable_thread_specific<Counters>& counters_;
  mutable tbb::enumerable_thread_specific<ThreadScratch> scratch_;
  const std::function<void(double)>& progress_;
  const FogFrame* fog_;
  const TextureShader* textures_;
  const bool frame_clear_;  ///< the frame holds the no-hit values already (newly made)
  std::vector<char> textured_;  ///< per material: whether any property is textured
  std::atomic<uint64_t> done_{0};
  const glm::dvec3 ortho_to_eye_;
  DepthCells depth_cells_;     ///< g's bounds, for a scene that is one depth-separate polynomial (else empty)
  int depth_cells_leaf_ = -1;  ///< the leaf they belong to
  /// Only Z is asked for (and double depth): a hit needs no shading.
  const bool depth_only_ = fb_.r.empty() && fb_.nx.empty() && fb_.px.empty() && fb_.id.empty();
  /// The tolerance is fine enough for rounding to defeat it: hits are certified (certified_hit()).
  const bool certify_ = tol_ < kCertifyBelow * (view_.camera().far - view_.camera().near);
  /// Distance per unit of depth in M when the view is orthographic (then the same everywhere).
  const double ortho_distance_per_z_ = (view_.camera().far - view_.camera().near) / 2;
  /// Whether a hit's colour, alpha or id is written anywhere: light_hit() is skipped otherwise (Z and
  /// N, what the peers' heightmaps make, need only the geometry), and leaves those members unset.
  const bool lit_ = !fb_.r.empty() || !fb_.id.empty();
};

}  // namespace

FrameBuffer render(const Scene& scene, const RenderOptions& opt, RenderStats* stats) {
  FrameBuffer fb;
  render(scene, opt, fb, stats);
  return fb;
}

void render(const Scene& scene, const RenderOptions& opt, FrameBuffer& fb, RenderStats* stats) {
  auto t0 = std::chrono::steady_clock::now();
  int threads = opt.threads > 0 ? opt.threads : tbb::info::default_concurrency();
  double tol = opt.tolerance > 0 ? opt.tolerance : scene.tolerance;
  View view(scene.camera, scene.width, scene.height);
  // A scene of fog only has no surfaces to cast.
  const bool surfaces = !(scene.root.kind == NodeKind::Union && scene.root.children.empty());
  std::optional<WorkScene> ws;
  if (surfaces) ws.emplace(scene.root, view, opt.lower_expressions);
  // Textures open their files before the frame starts: a missing one fails the render up front.
  std::optional<TextureShader> textures;
  if (surfaces && !scene.textures.empty()) textures.emplace(scene, view);
  tbb::enumerable_thread_specific<Counters> counters;
  // Fog is composited over the surfaces up to their distances: it needs the Z channel.
  const bool fog = !scene.volumes.empty() && opt.aovs.colour;
  Aovs aovs = opt.aovs;
  aovs.depth |= fog;
  VolumeStats volume_stats;
  auto cast = [&] {
    // The caster writes every pixel (see FrameTile): a reused buffer needs no clearing first.
    const bool clear = fb.resize(scene.width, scene.height, aovs, opt.double_depth, /*fill=*/!surfaces);
    // Fog first prepared, so surfaces under it get the light that passes through it.
    std::optional<FogFrame> fog_frame;
    if (fog) fog_frame.emplace(scene, opt.volume_quality);
    if (surfaces)
      BarCaster(scene, view, *ws, tol, fb, counters, opt.progress, fog_frame ? &*fog_frame : nullptr,
                textures && opt.aovs.colour ? &*textures : nullptr, clear)
          .run();
    if (fog) fog_frame->composite(view, fb, volume_stats);
    if (!opt.aovs.depth) fb.z = {};
  };
  // A thread count other than the cores': an arena of its own, so the count is this render's, not
  // the process's (a host application keeps its parallelism). All cores: the caller's arena, which
  // spares setting one up per frame.
  if (threads != tbb::info::default_concurrency()) {
    tbb::task_arena arena(threads);
    arena.execute(cast);
  } else {
    cast();
  }
  auto t1 = std::chrono::steady_clock::now();
  if (stats) {
    RenderStats s;
    s.render_seconds = std::chrono::duration<double>(t1 - t0).count();
    s.pixels = uint64_t(scene.width) * scene.height;
    for (const Counters& c : counters) {
      s.hit_pixels += c.hit_pixels, s.bar_tests += c.bar_tests, s.depth_steps += c.depth_steps;
      s.point_evals += c.point_evals, s.bars_culled += c.bars_culled;
      s.unreachable_tolerance += c.unreachable;
      s.grid_bar_tests += c.grid_tests, s.grid_bar_tests_above_leaf += c.grid_tests_above_leaf;
      s.height_bar_tests += c.height_tests, s.height_bar_tests_above_cells += c.height_tests_above_cells;
    }
    for (int l = 0; l < kLevels; ++l) {
      uint64_t tests = 0, instr = 0;
      for (const Counters& c : counters) tests += c.level_tests[l], instr += c.level_instructions[l];
      if (tests) s.tape_length_by_bar_size[1 << l] = double(instr) / double(tests), s.bar_tests_by_bar_size[1 << l] = tests;
      s.tape_instructions += instr;
    }
    s.volumes = volume_stats;
    if (textures) s.textures = textures->stats();
    s.threads = threads;
    s.tolerance = tol;
    *stats = s;
  }
}

}  // namespace barcast
