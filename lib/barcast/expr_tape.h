#pragma once
/// Expression tapes: arbitrary formulas of x, y, z as straight-line SSA code, the form every
/// expression evaluator (point, batch, interval, gradient: expr_eval.h) runs and both front ends
/// (the infix parser, expr_parse.h, and fidget's .vm import, expr_vm.h) produce.
///
/// Like fidget's tapes: instruction i's result is slot i, operands name earlier slots, the last
/// instruction is the root. A Builder makes tapes: it hash-conses (the same op on the same operands
/// is one instruction, so shared subexpressions are evaluated once), folds constants and applies
/// only rewrites that are exact in IEEE arithmetic (x*x -> square x, x*1 -> x, --x -> x, ...), so a
/// built tape computes bit for bit what the formula says, evaluated naively. prune() specialises a
/// tape to a region from the min/max decisions the interval evaluator recorded there, which is what
/// makes large CSG formulas (thousands of min/max) cheap to evaluate deep in the bar recursion.
///
/// Sign convention: barcast objects are inside where F >= 0; libfive and fidget models are inside
/// where F < 0. negated() converts; nothing here converts implicitly.
#include <cstddef>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace barcast::expr {

/// Operations. Arity: X Y Z Const take no operand; Neg Abs Sqrt Square Exp Log Sin Cos Tan Floor
/// take a; Add Sub Mul Div Min Max Atan2 take a, b (Atan2(a, b) = atan2(a, b), a the "y"); Noise
/// takes a, b, c (the point where Ken Perlin's improved noise is evaluated, noise.h). Only Const uses
/// `value`. Point semantics are IEEE double with libm (apply() in expr_eval.h), and Min/Max
/// propagate NaN (std::fmin would hide it, and NaN means "not inside").
enum class Opcode : uint8_t {
  X, Y, Z, Const,
  Add, Sub, Mul, Div, Neg, Abs, Min, Max, Sqrt, Square,
  Exp, Log, Sin, Cos, Tan, Atan2, Floor, Noise,
};
inline constexpr int kOpcodeCount = int(Opcode::Noise) + 1;

/// Number of operands (0..3) an opcode reads (inline: every evaluator asks it per instruction).
constexpr int arity(Opcode op) {
  switch (op) {
    case Opcode::X: case Opcode::Y: case Opcode::Z: case Opcode::Const:
      return 0;
    case Opcode::Neg: case Opcode::Abs: case Opcode::Sqrt: case Opcode::Square: case Opcode::Exp:
    case Opcode::Log: case Opcode::Sin: case Opcode::Cos: case Opcode::Tan: case Opcode::Floor:
      return 1;
    case Opcode::Noise:
      return 3;
    default:
      return 2;
  }
}
/// Lower-case name ("add", "atan2", ...), for messages and dumps.
const char* name(Opcode op);

struct Instr {
  Opcode op = Opcode::Const;
  uint32_t a = 0, b = 0, c = 0;  ///< operands: slots of earlier instructions (unused ones are 0)
  double value = 0;              ///< Const: the constant
};

struct Tape {
  std::vector<Instr> code;  ///< SSA: instruction i's result is slot i; the last is the root
  /// Per instruction: 1 where only its relation to zero reaches the root (through Min, Max and Neg
  /// alone), what eval_interval's sign-only choices rely on. Every tape made here (Builder::finish,
  /// prune, negated) carries it, so bar tests need not work it out per box; a tape assembled by
  /// hand may leave it empty (eval_interval then works it out per call).
  std::vector<uint8_t> sign_only;
  /// Per instruction: the inputs its value depends on (bit 0: x, 1: y, 2: z), made alongside
  /// sign_only (and likewise optional), for expr::dependent_on, which runs once per pixel ray.
  std::vector<uint8_t> inputs;
  size_t size() const { return code.size(); }
  bool empty() const { return code.empty(); }
  const Instr& root() const { return code.back(); }
};

/// Builds tapes for both front ends. Every call returns the slot of an instruction equal in value to
/// the requested operation; constant operands are folded with the evaluators' own point semantics,
/// so folding never changes a value.
class Builder {
 public:
  uint32_t x() { return emit({Opcode::X}); }
  uint32_t y() { return emit({Opcode::Y}); }
  uint32_t z() { return emit({Opcode::Z}); }
  uint32_t constant(double v);
  /// Any opcode but Const; unused operands are ignored. Operands must be slots of this builder.
  uint32_t op(Opcode op, uint32_t a, uint32_t b = 0, uint32_t c = 0);
  uint32_t neg(uint32_t a) { return op(Opcode::Neg, a); }
  uint32_t add(uint32_t a, uint32_t b) { return op(Opcode::Add, a, b); }
  uint32_t sub(uint32_t a, uint32_t b) { return op(Opcode::Sub, a, b); }
  uint32_t mul(uint32_t a, uint32_t b) { return op(Opcode::Mul, a, b); }
  uint32_t div(uint32_t a, uint32_t b) { return op(Opcode::Div, a, b); }

  bool is_constant(uint32_t s) const { return code_[s].op == Opcode::Const; }
  double constant_value(uint32_t s) const { return code_[s].value; }
  const Instr& instr(uint32_t s) const { return code_[s]; }
  size_t size() const { return code_.size(); }

  /// The tape computing slot `root`: only the instructions it depends on, in order, renumbered.
  Tape finish(uint32_t root) const;

 private:
  struct KeyHash { size_t operator()(const Instr& i) const; };
  struct KeyEq { bool operator()(const Instr& p, const Instr& q) const; };
  uint32_t emit(const Instr& ins);
  std::vector<Instr> code_;
  std::unordered_map<Instr, uint32_t, KeyHash, KeyEq> memo_;
};

/// Min/Max decisions over a region, one entry per instruction (as eval_interval records them).
enum Choice : uint8_t { kUndecided = 0, kChooseA = 1, kChooseB = 2 };

/// The tape specialised to the region `choices` were computed over: every decided Min/Max is replaced
/// by its chosen operand and dead code is dropped. Its point values are identical (with -0 == +0)
/// to `t`'s at every point of that region, NaN included (eval_interval only decides a Min/Max when
/// the dropped operand cannot be NaN there). `choices` may be empty (then only dead code goes).
Tape prune(const Tape& t, const std::vector<uint8_t>& choices);

/// -t: converts between barcast's inside-positive and libfive/fidget's inside-negative convention.
Tape negated(const Tape& t);

/// The sign_only flags of `t`'s code (see Tape), into `out`.
void sign_only_slots(const Tape& t, std::vector<uint8_t>& out);
/// The input masks of `t`'s code (see Tape), into `out`.
void input_masks(const Tape& t, std::vector<uint8_t>& out);

/// Instructions the root depends on (the length of the tape finish/prune would produce).
size_t live_count(const Tape& t);

}  // namespace barcast::expr
