// Tape construction (hash-consing, folding, exact rewrites), dead-code elimination and pruning.
#include "expr_tape.h"

#include <cstring>
#include <stdexcept>

#include "expr_eval.h"

namespace barcast::expr {

const char* name(Opcode op) {
  static const char* const names[kOpcodeCount] = {"x",     "y",      "z",   "const", "add",  "sub",
                                                  "mul",   "div",    "neg", "abs",   "min",  "max",
                                                  "sqrt",  "square", "exp", "log",   "sin",  "cos",
                                                  "tan",   "atan2",  "floor", "noise"};
  return names[int(op)];
}

namespace {

bool commutative(Opcode op) {
  return op == Opcode::Add || op == Opcode::Mul || op == Opcode::Min || op == Opcode::Max;
}

/// Fills what a tape carries besides its code (Tape::sign_only, Tape::inputs).
void derive(Tape& t) {
  sign_only_slots(t, t.sign_only);
  input_masks(t, t.inputs);
}

/// The instructions `root` depends on, in order, with operands renumbered.
Tape extract(const std::vector<Instr>& code, uint32_t root) {
  std::vector<uint32_t> index(root + 1, 0);
  std::vector<uint8_t> live(root + 1, 0);
  live[root] = 1;
  for (uint32_t i = root + 1; i-- > 0;) {
    if (!live[i]) continue;
    const Instr& ins = code[i];
    int n = arity(ins.op);
    if (n > 0) live[ins.a] = 1;
    if (n > 1) live[ins.b] = 1;
    if (n > 2) live[ins.c] = 1;
  }
  Tape t;
  for (uint32_t i = 0; i <= root; ++i) {
    if (!live[i]) continue;
    Instr ins = code[i];
    ins.a = index[ins.a], ins.b = index[ins.b], ins.c = index[ins.c];
    index[i] = uint32_t(t.code.size());
    t.code.push_back(ins);
  }
  derive(t);
  return t;
}

}  // namespace

size_t Builder::KeyHash::operator()(const Instr& i) const {
  uint64_t bits;
  std::memcpy(&bits, &i.value, sizeof bits);
  uint64_t h = uint64_t(i.op) * 0x9E3779B97F4A7C15ull;
  for (uint64_t v : {uint64_t(i.a), uint64_t(i.b), uint64_t(i.c), bits}) h = (h ^ v) * 0x100000001B3ull + (h >> 29);
  return size_t(h);
}

bool Builder::KeyEq::operator()(const Instr& p, const Instr& q) const {
  // Constants compare by bit pattern: -0 and +0 stay distinct (1/x tells them apart).
  return p.op == q.op && p.a == q.a && p.b == q.b && p.c == q.c &&
         std::memcmp(&p.value, &q.value, sizeof p.value) == 0;
}

uint32_t Builder::emit(const Instr& ins) {
  auto [it, inserted] = memo_.try_emplace(ins, uint32_t(code_.size()));
  if (inserted) code_.push_back(ins);
  return it->second;
}

uint32_t Builder::constant(double v) {
  Instr ins{Opcode::Const};
  ins.value = v;
  return emit(ins);
}

uint32_t Builder::op(Opcode o, uint32_t a, uint32_t b, uint32_t c) {
  int n = arity(o);
  if (o == Opcode::Const) throw std::logic_error("Builder::op: use constant()");
  if (n == 0) return emit({o});
  if (n < 2) b = 0;
  if (n < 3) c = 0;
  if (a >= code_.size() || b >= code_.size() || c >= code_.size())
    throw std::logic_error("Builder::op: operand is not a slot of this builder");

  // Constant folding with the evaluators' own semantics.
  if (is_constant(a) && (n < 2 || is_constant(b)) && (n < 3 || is_constant(c)))
    return constant(apply(o, code_[a].value, n > 1 ? code_[b].value : 0, n > 2 ? code_[c].value : 0));

  // Rewrites exact in IEEE arithmetic (bit for bit, up to the sign of a zero or a NaN's payload).
  auto is_const = [&](uint32_t s, double v) { return is_constant(s) && code_[s].value == v; };
  const Instr& A = code_[a];
  const Instr& B = code_[b];
  switch (o) {
    case Opcode::Mul:
      if (a == b) return op(Opcode::Square, a);  // x*x: the tight interval form
      if (is_const(a, 1)) return b;
      if (is_const(b, 1)) return a;
      if (is_const(a, -1)) return neg(b);
      if (is_const(b, -1)) return neg(a);
      break;
    case Opcode::Div:
      if (is_const(b, 1)) return a;
      if (is_const(b, -1)) return neg(a);
      break;
    case Opcode::Add:
      if (B.op == Opcode::Neg) return sub(a, B.a);  // x + -y is x - y
      if (A.op == Opcode::Neg) return sub(b, A.a);
      break;
    case Opcode::Sub:
      if (B.op == Opcode::Neg) return add(a, B.a);
      break;
    case Opcode::Neg:
      if (A.op == Opcode::Neg) return A.a;
      break;
    case Opcode::Min:
    case Opcode::Max:
      if (a == b) return a;
      break;
    case Opcode::Square:
      if (A.op == Opcode::Neg || A.op == Opcode::Abs) return op(Opcode::Square, A.a);
      break;
    case Opcode::Abs:
      if (A.op == Opcode::Neg) return op(Opcode::Abs, A.a);
      if (A.op == Opcode::Abs || A.op == Opcode::Square) return a;
      break;
    default:
      break;
  }
  if (commutative(o) && a > b) std::swap(a, b);
  Instr ins{o, a, b, c};
  return emit(ins);
}

Tape Builder::finish(uint32_t root) const {
  if (root >= code_.size()) throw std::logic_error("Builder::finish: root is not a slot");
  return extract(code_, root);
}

Tape prune(const Tape& t, const std::vector<uint8_t>& choices) {
  if (t.empty()) return t;
  const size_t n = t.size();
  // alias[i]: the slot whose value slot i has over the region (itself unless a decided Min/Max).
  std::vector<uint32_t> alias(n);
  for (size_t i = 0; i < n; ++i) {
    const Instr& ins = t.code[i];
    alias[i] = uint32_t(i);
    if ((ins.op == Opcode::Min || ins.op == Opcode::Max) && i < choices.size()) {
      if (choices[i] == kChooseA) alias[i] = alias[ins.a];
      else if (choices[i] == kChooseB) alias[i] = alias[ins.b];
    }
  }
  std::vector<uint8_t> live(n, 0);
  uint32_t root = alias[n - 1];
  live[root] = 1;
  for (size_t i = root + 1; i-- > 0;) {
    if (!live[i]) continue;
    const Instr& ins = t.code[i];
    int k = arity(ins.op);
    if (k > 0) live[alias[ins.a]] = 1;
    if (k > 1) live[alias[ins.b]] = 1;
    if (k > 2) live[alias[ins.c]] = 1;
  }
  std::vector<uint32_t> index(n, 0);
  Tape out;
  for (size_t i = 0; i <= root; ++i) {
    if (!live[i]) continue;
    Instr ins = t.code[i];
    int k = arity(ins.op);
    ins.a = k > 0 ? index[alias[ins.a]] : 0;
    ins.b = k > 1 ? index[alias[ins.b]] : 0;
    ins.c = k > 2 ? index[alias[ins.c]] : 0;
    index[i] = uint32_t(out.code.size());
    out.code.push_back(ins);
  }
  derive(out);
  return out;
}

Tape negated(const Tape& t) {
  if (t.empty()) return t;
  const Instr& r = t.root();
  if (r.op == Opcode::Neg) return extract(t.code, r.a);
  Tape out = t;
  if (r.op == Opcode::Const) {
    out.code.back().value = -r.value;
    return out;
  }
  out.code.push_back({Opcode::Neg, uint32_t(t.size() - 1)});
  derive(out);
  return out;
}

void input_masks(const Tape& t, std::vector<uint8_t>& out) {
  out.resize(t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    const Instr& ins = t.code[i];
    const int k = arity(ins.op);
    out[i] = ins.op == Opcode::X ? 1 : ins.op == Opcode::Y ? 2 : ins.op == Opcode::Z ? 4 : 0;
    if (k > 0) out[i] |= out[ins.a];
    if (k > 1) out[i] |= out[ins.b];
    if (k > 2) out[i] |= out[ins.c];
  }
}

void sign_only_slots(const Tape& t, std::vector<uint8_t>& sign) {
  const size_t n = t.size();
  sign.assign(n, 1);
  // A slot whose value (not only its sign) some consumer reads.
  thread_local std::vector<uint8_t> value;
  value.assign(n, 0);
  for (size_t i = n; i-- > 0;) {
    const Instr& ins = t.code[i];
    sign[i] = !value[i];
    const bool passes_sign = sign[i] && (ins.op == Opcode::Max || ins.op == Opcode::Min || ins.op == Opcode::Neg);
    const int k = arity(ins.op);
    if (!passes_sign) {
      if (k > 0) value[ins.a] = 1;
      if (k > 1) value[ins.b] = 1;
      if (k > 2) value[ins.c] = 1;
    }
  }
}

size_t live_count(const Tape& t) {
  if (t.empty()) return 0;
  std::vector<uint8_t> live(t.size(), 0);
  live.back() = 1;
  size_t count = 0;
  for (size_t i = t.size(); i-- > 0;) {
    if (!live[i]) continue;
    ++count;
    const Instr& ins = t.code[i];
    int k = arity(ins.op);
    if (k > 0) live[ins.a] = 1;
    if (k > 1) live[ins.b] = 1;
    if (k > 2) live[ins.c] = 1;
  }
  return count;
}

}  // namespace barcast::expr
