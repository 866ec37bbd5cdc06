#pragma once
/// A tape evaluated at many points in lockstep: lanes (the pixels of a block) stepping together
/// (along their rays, from the same depth by the same steps).
///
/// In an orthographic view down a local axis, the pixels of a block differ in some local axes and
/// the steps along their rays move the others: an instruction that reads only the pixels' axes is
/// the same at every step (evaluated once a lane), one that reads only the depth's axes is the same
/// in every lane (evaluated once a step, sines and cosines of z among them), and only the rest is
/// evaluated lane by lane at each step, an operation at a time over all lanes (a loop the compiler
/// vectorises). The values are eval()'s bit for bit: the same IEEE operations and libm calls on the
/// same operands, only in another order of instructions and lanes.
#include <cstdint>
#include <vector>

#include "expr_eval.h"
#include "expr_tape.h"

namespace barcast::expr {

class LanePoints {
 public:
  static constexpr int kLanes = 64;

  /// Prepares `t` for lanes that differ in the inputs `lane_axes` (bit 0: x, 1: y, 2: z) and steps
  /// that move `step_axes`. False (nothing prepared) when the two share an axis, or the tape lacks
  /// its input masks.
  bool reset(const Tape& t, unsigned lane_axes, unsigned step_axes);

  /// The lanes' inputs (`n` <= kLanes): only the lane axes' entries are read per lane; the axes in
  /// neither set are read from lane 0. Evaluates what does not change with the steps.
  void set_lanes(int n, const double* x, const double* y, const double* z);

  /// Evaluates f at every lane for the step axes' inputs (sx, sy, sz) (the rest come from
  /// set_lanes): values(size - 1) are then f's values, values(i) instruction i's.
  void step(double sx, double sy, double sz);

  /// Also fill every lane of instruction i's slot at each step when it is the same in all (shared
  /// slots keep lane 0 only): for values(i) read lane by lane. The root is always wanted.
  void want(uint32_t i);

  int lanes() const { return n_; }
  /// The lanes the arithmetic runs over: lanes() rounded up to a power of two, at least 4.
  int width() const { return width_; }
  /// Instruction i's values at the last step (lanes past lanes() are not used).
  const double* values(uint32_t i) const { return slots_.data() + size_t(i) * kLanes; }

  /// An arithmetic instruction over the lanes (result, operands).
  using Kernel = void (*)(double* r, const double* a, const double* b);

 private:
  enum Class : uint8_t { kConstant, kFixed, kShared, kMixed };
  /// A fixed instruction over the lanes (its operands are lanes).
  void lanes_of(uint32_t i, int n);
  /// Instruction i lane by lane through apply() (libm, floor, noise).
  void run(uint32_t i, int n);
  /// The mixed instructions' kernels for the width.
  void compile();
  double* slot(uint32_t i) { return slots_.data() + size_t(i) * kLanes; }

  const Tape* tape_ = nullptr;
  unsigned lane_axes_ = 0, step_axes_ = 0;
  std::vector<uint8_t> class_;
  std::vector<uint32_t> fixed_, shared_, mixed_, constant_, wanted_;
  struct Step {
    Kernel kernel;  ///< null: run()
    double* r;      ///< the slots of the instruction and its operands
    const double *a, *b;
    uint32_t slot;
  };
  std::vector<Step> program_;  ///< the mixed instructions, for width_
  std::vector<double> slots_;  ///< kLanes doubles per instruction
  int n_ = 0, width_ = 0;  ///< lanes used, and the power of two from 4 up that holds them
  double in_[3][kLanes];       ///< the lane inputs, per axis
};

/// eval_gradient() at n points (n <= LanePoints::kLanes), an operation at a time over all of them:
/// out[k] is eval_gradient(t, x[k], y[k], z[k], ..., memo) bit for bit. `scratch` is resized as
/// needed (four lanes of doubles per instruction).
void eval_gradients(const Tape& t, int n, const double* x, const double* y, const double* z, bool memo,
                    Gradient* out, std::vector<double>& scratch);

}  // namespace barcast::expr
