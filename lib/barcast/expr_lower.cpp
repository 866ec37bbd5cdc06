// Lowering of sign-only expression tapes to quadric and polynomial CSG (rules in expr_lower.h).
#include "expr_lower.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/ext/matrix_transform.hpp>
#include <glm/matrix.hpp>

namespace barcast::expr {

namespace {

/// A polynomial as its non-zero terms sorted by exponents (key i | j << 8 | k << 16 for x^i y^j z^k).
/// Flat vectors, not maps: the 1000-sphere formula lowers 2000 small polynomials per frame.
using Term = std::pair<uint32_t, double>;
using Terms = std::vector<Term>;

uint32_t key(int i, int j, int k) { return uint32_t(i) | uint32_t(j) << 8 | uint32_t(k) << 16; }
int total_degree(uint32_t e) { return int(e & 0xff) + int(e >> 8 & 0xff) + int(e >> 16 & 0xff); }

int degree(const Terms& p) {
  int d = 0;
  for (const Term& t : p) d = std::max(d, total_degree(t.first));
  return d;
}

double coefficient(const Terms& p, uint32_t e) {
  auto it = std::lower_bound(p.begin(), p.end(), e, [](const Term& t, uint32_t k) { return t.first < k; });
  return it != p.end() && it->first == e ? it->second : 0.0;
}

/// a + sb * b (sb = +-1: exact scaling).
Terms sum(const Terms& a, const Terms& b, double sb) {
  Terms r;
  r.reserve(a.size() + b.size());
  size_t i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    if (j == b.size() || (i < a.size() && a[i].first < b[j].first)) {
      r.push_back(a[i++]);
    } else if (i == a.size() || b[j].first < a[i].first) {
      r.push_back({b[j].first, sb * b[j].second}), ++j;
    } else {
      const double c = a[i].second + sb * b[j].second;
      if (c != 0) r.push_back({a[i].first, c});
      ++i, ++j;
    }
  }
  return r;
}

Terms product(const Terms& a, const Terms& b) {
  Terms all;
  all.reserve(a.size() * b.size());
  for (const Term& ta : a)
    for (const Term& tb : b) all.push_back({ta.first + tb.first, ta.second * tb.second});  // exponents < 256: no carry
  // Like terms summed in the order the loops made them (stable), so the result is deterministic.
  std::stable_sort(all.begin(), all.end(), [](const Term& x, const Term& y) { return x.first < y.first; });
  Terms r;
  for (const Term& t : all) {
    if (!r.empty() && r.back().first == t.first) r.back().second += t.second;
    else r.push_back(t);
  }
  std::erase_if(r, [](const Term& t) { return t.second == 0; });
  return r;
}

Terms scaled(const Terms& a, double s) {
  Terms r;
  for (const Term& t : a)
    if (t.second * s != 0) r.push_back({t.first, t.second * s});
  return r;
}

/// p + c (a constant term).
Terms plus_constant(const Terms& p, double c) { return sum(p, Terms{{0u, c}}, 1); }

bool finite(const Terms& p) {
  for (const Term& t : p)
    if (!std::isfinite(t.second)) return false;
  return true;
}

/// A term's polynomial in the lowered tree: P = sign * p + offset, p the polynomial of `slot`.
struct TermForm {
  uint32_t slot;
  double sign;
  double offset;
};

/// A term is a few dozen instructions; one of more than this is not lowered.
constexpr size_t kMaxTermInstructions = 1024;
/// Alternations of min and max deeper than this are not lowered.
constexpr int kMaxNesting = 256;

class Lowering {
 public:
  explicit Lowering(const Tape& t) : t_(t) {}

  /// The tree whose inside set is {F_slot >= 0}, or with `negate` {F_slot <= 0}.
  std::optional<Node> csg(uint32_t slot, bool negate) {
    // Alternating min and max nest the recursion; a .vm file may nest them without limit.
    struct Depth {
      int& d;
      explicit Depth(int& v) : d(++v) {}
      ~Depth() { --d; }
    } depth(depth_);
    if (depth_ > kMaxNesting) return std::nullopt;
    const Instr& ins = t_.code[slot];
    if (ins.op == Opcode::Neg) return csg(ins.a, !negate);
    if (ins.op == Opcode::Max || ins.op == Opcode::Min) {
      Node n;
      n.kind = (ins.op == Opcode::Max) != negate ? NodeKind::Union : NodeKind::Intersection;
      // A chain of the same operation is one n-ary node (a union of 1000 spheres is a chain of 999
      // max; walking it with a stack keeps the recursion as deep as the operations alternate).
      std::vector<uint32_t> stack{slot};
      while (!stack.empty()) {
        const uint32_t s = stack.back();
        stack.pop_back();
        const Instr& i = t_.code[s];
        if (i.op == ins.op) {
          stack.push_back(i.b), stack.push_back(i.a);
          continue;
        }
        std::optional<Node> c = csg(s, negate);
        if (!c) return std::nullopt;
        n.children.push_back(std::move(*c));
      }
      return n;
    }
    // A constant factor or divisor keeps the sign (positive) or flips it (negative).
    auto constant = [&](uint32_t s, double& v) {
      if (t_.code[s].op != Opcode::Const) return false;
      v = t_.code[s].value;
      return std::isfinite(v) && v != 0;
    };
    double k = 0;
    if (ins.op == Opcode::Mul && constant(ins.a, k)) return csg(ins.b, negate != (k < 0));
    if (ins.op == Opcode::Mul && constant(ins.b, k)) return csg(ins.a, negate != (k < 0));
    if (ins.op == Opcode::Div && constant(ins.b, k)) return csg(ins.a, negate != (k < 0));
    // A DAG that shares CSG subtrees is lowered to a tree: give up before that grows past the tape.
    if (++leaves_ > t_.size()) return std::nullopt;
    std::optional<TermForm> f = term(slot, negate);
    if (!f) return std::nullopt;
    return leaf(*f);
  }

 private:
  /// sqrt(p) - c (c > 0, p a sum of squares) or a polynomial, as P = sign * p + offset.
  std::optional<TermForm> term(uint32_t slot, bool negate) {
    const Instr& ins = t_.code[slot];
    const double s = negate ? -1 : 1;
    auto is_sqrt = [&](uint32_t i) { return t_.code[i].op == Opcode::Sqrt; };
    auto is_const = [&](uint32_t i) { return t_.code[i].op == Opcode::Const; };
    // sqrt(p) + d with d = -c: inside where p >= c^2.
    auto distance = [&](uint32_t root, double d, double sign) -> std::optional<TermForm> {
      const double c = -d;
      if (!(c > 0) || !std::isfinite(c * c) || !sum_of_squares(t_.code[root].a)) return std::nullopt;
      return TermForm{t_.code[root].a, sign, -sign * c * c};
    };
    if (ins.op == Opcode::Sub && is_sqrt(ins.a) && is_const(ins.b)) return distance(ins.a, -t_.code[ins.b].value, s);
    if (ins.op == Opcode::Sub && is_const(ins.a) && is_sqrt(ins.b)) return distance(ins.b, -t_.code[ins.a].value, -s);
    if (ins.op == Opcode::Add && is_sqrt(ins.a) && is_const(ins.b)) return distance(ins.a, t_.code[ins.b].value, s);
    if (ins.op == Opcode::Add && is_const(ins.a) && is_sqrt(ins.b)) return distance(ins.b, t_.code[ins.a].value, s);
    return TermForm{slot, s, 0};
  }

  /// Non-negative at every point by its structure: squares, sums and products of such, constants >= 0.
  bool sum_of_squares(uint32_t root) const {
    std::vector<uint32_t> stack{root};  // a long sum is a deep chain of additions
    while (!stack.empty()) {
      const Instr& ins = t_.code[stack.back()];
      stack.pop_back();
      switch (ins.op) {
        case Opcode::Square: break;
        case Opcode::Const:
          if (!(ins.value >= 0)) return false;
          break;
        case Opcode::Add:
        case Opcode::Mul: stack.push_back(ins.a), stack.push_back(ins.b); break;
        default: return false;
      }
      if (stack.size() > kMaxTermInstructions) return false;
    }
    return true;
  }

  /// The polynomial of `root` in the coordinates u = X - shift, if it is one within the limits.
  std::optional<Terms> polynomial(uint32_t root, const glm::dvec3& shift) {
    // The instructions `root` depends on, in tape order (operands before their users).
    order_.assign(1, root);
    for (size_t n = 0; n < order_.size(); ++n) {
      const Instr& ins = t_.code[order_[n]];
      const uint32_t operands[3] = {ins.a, ins.b, ins.c};
      for (int k = 0; k < arity(ins.op); ++k)
        if (std::find(order_.begin(), order_.end(), operands[k]) == order_.end()) order_.push_back(operands[k]);
      if (order_.size() > kMaxTermInstructions) return std::nullopt;
    }
    std::sort(order_.begin(), order_.end());
    values_.resize(order_.size());
    auto value = [&](uint32_t slot) -> const Terms& {
      return values_[size_t(std::lower_bound(order_.begin(), order_.end(), slot) - order_.begin())];
    };
    for (size_t n = 0; n < order_.size(); ++n) {
      const Instr& ins = t_.code[order_[n]];
      Terms r;
      switch (ins.op) {
        case Opcode::X:
        case Opcode::Y:
        case Opcode::Z: {
          const int axis = int(ins.op) - int(Opcode::X);
          if (shift[axis] != 0) r.push_back({0u, shift[axis]});
          r.push_back({key(axis == 0, axis == 1, axis == 2), 1.0});
          break;
        }
        case Opcode::Const:
          if (!std::isfinite(ins.value)) return std::nullopt;
          if (ins.value != 0) r.push_back({0u, ins.value});
          break;
        case Opcode::Add: r = sum(value(ins.a), value(ins.b), 1); break;
        case Opcode::Sub: r = sum(value(ins.a), value(ins.b), -1); break;
        case Opcode::Neg: r = scaled(value(ins.a), -1); break;
        case Opcode::Mul: r = product(value(ins.a), value(ins.b)); break;
        case Opcode::Square: r = product(value(ins.a), value(ins.a)); break;
        case Opcode::Div: {
          const Instr& d = t_.code[ins.b];
          if (d.op != Opcode::Const || !std::isfinite(d.value) || d.value == 0) return std::nullopt;
          r = value(ins.a);
          for (Term& t : r) t.second /= d.value;  // divided, as the tape does, not times 1/d
          std::erase_if(r, [](const Term& t) { return t.second == 0; });
          break;
        }
        default:
          return std::nullopt;
      }
      if (degree(r) > kMaxLoweredDegree || !finite(r)) return std::nullopt;
      values_[n] = std::move(r);
    }
    return values_[size_t(std::lower_bound(order_.begin(), order_.end(), root) - order_.begin())];
  }

  std::optional<Terms> form(const TermForm& f, const glm::dvec3& shift) {
    std::optional<Terms> p = polynomial(f.slot, shift);
    if (!p) return std::nullopt;
    Terms r = scaled(*p, f.sign);
    if (f.offset != 0) r = plus_constant(r, f.offset);
    if (!finite(r)) return std::nullopt;
    return r;
  }

  std::optional<Node> leaf(const TermForm& f) {
    std::optional<Terms> p = form(f, glm::dvec3(0));
    if (!p) return std::nullopt;
    const int d = degree(*p);
    if (d == 0) return std::nullopt;  // a constant: inside everywhere or nowhere
    Node n;
    if (d > 2) {
      std::vector<Monomial> terms;
      for (const auto& [e, c] : *p) terms.push_back({c, int(e & 0xff), int(e >> 8 & 0xff), int(e >> 16)});
      n.kind = NodeKind::Polynomial;
      n.polynomial = Polynomial::from_terms(terms);
      return n;
    }
    auto coefficients = [](const Terms& t) {
      auto c = [&](int i, int j, int k) { return coefficient(t, key(i, j, k)); };
      return std::array<double, 10>{c(2, 0, 0), c(0, 2, 0), c(0, 0, 2), c(1, 1, 0), c(1, 0, 1),
                                    c(0, 1, 1), c(1, 0, 0), c(0, 1, 0), c(0, 0, 1), c(0, 0, 0)};
    };
    n.kind = NodeKind::Quadric;
    n.quadric = Quadric::from_coefficients(coefficients(*p));
    // About its centre -A^-1 b, when it has one: expanding (x - a)^2 about the origin rounds a^2,
    // which for a sphere 1e5 from the origin is an error of 1e-6 in F; about the centre the
    // translation is exact (the centre of (x - a)^2 + ... is a, bit for bit).
    const Quadric& q = n.quadric;
    const glm::dmat3 a(q.a00, q.a01, q.a02, q.a01, q.a11, q.a12, q.a02, q.a12, q.a22);
    const double det = glm::determinant(a);
    const double scale = std::max({std::fabs(q.a00), std::fabs(q.a11), std::fabs(q.a22), std::fabs(q.a01),
                                   std::fabs(q.a02), std::fabs(q.a12)});
    if (d == 2 && std::fabs(det) > 1e-9 * scale * scale * scale) {
      const glm::dvec3 centre = -(glm::inverse(a) * glm::dvec3(q.b0, q.b1, q.b2));
      if (std::isfinite(centre.x) && std::isfinite(centre.y) && std::isfinite(centre.z) && centre != glm::dvec3(0)) {
        if (std::optional<Terms> c = form(f, centre); c && degree(*c) == 2) {
          n.quadric = Quadric::from_coefficients(coefficients(*c));
          n.to_parent = glm::translate(glm::dmat4(1.0), centre);
        }
      }
    }
    return n;
  }

  const Tape& t_;
  size_t leaves_ = 0;
  int depth_ = 0;
  std::vector<uint32_t> order_;  // polynomial()'s scratch
  std::vector<Terms> values_;
};

}  // namespace

std::optional<Node> lowered(const Tape& t) {
  if (t.empty()) return std::nullopt;
  return Lowering(t).csg(uint32_t(t.size() - 1), false);
}

void lower(Node& n) {
  n.lowered.tried = true;
  n.lowered.tree = nullptr;
  if (n.kind != NodeKind::Expression || !n.expression) return;
  std::optional<Node> tree = lowered(*n.expression);
  if (!tree) return;
  // Messages about the tree's nodes name the expression.
  auto name = [&](auto&& self, Node& m) -> void {
    m.where = n.where;
    for (Node& c : m.children) self(self, c);
  };
  name(name, *tree);
  n.lowered.tree = std::make_shared<const Node>(std::move(*tree));
}

}  // namespace barcast::expr
