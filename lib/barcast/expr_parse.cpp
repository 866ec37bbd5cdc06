// Recursive-descent parser for infix formulas (grammar in expr_parse.h).
#include "expr_parse.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <map>

#include "error.h"

namespace barcast::expr {

namespace {

enum class Tok { Number, Name, Op, End };

struct Token {
  Tok kind = Tok::End;
  std::string text;
  double number = 0;
  int column = 1;  // 1-based
};

const char* const kFunctions[] = {"abs", "sqrt", "square", "exp", "log", "sin", "cos", "tan", "floor",
                                  "atan2", "min", "max", "clamp", "noise", "fbm"};

bool is_function(const std::string& s) {
  for (const char* f : kFunctions)
    if (s == f) return true;
  return false;
}

bool reserved(const std::string& s) { return s == "x" || s == "y" || s == "z" || s == "pi" || s == "e" || is_function(s); }

bool is_name(const std::string& s) {
  if (s.empty() || !(std::isalpha((unsigned char)s[0]) || s[0] == '_')) return false;
  for (char c : s)
    if (!(std::isalnum((unsigned char)c) || c == '_')) return false;
  return true;
}

class Parser {
 public:
  Parser(Builder& b, const std::map<std::string, uint32_t>& names, const std::string& text, std::string prefix)
      : b_(b), names_(names), text_(text), prefix_(std::move(prefix)) {
    advance();
  }

  uint32_t parse_all() {
    uint32_t r = expr();
    if (tok_.kind != Tok::End) fail(tok_.column, "unexpected " + describe(tok_));
    return r;
  }

 private:
  [[noreturn]] void fail(int column, const std::string& what) const {
    throw Error(prefix_ + "column " + std::to_string(column) + ": " + what);
  }

  static std::string describe(const Token& t) { return t.kind == Tok::End ? "end of formula" : "'" + t.text + "'"; }

  bool is_op(const char* s) const { return tok_.kind == Tok::Op && tok_.text == s; }

  void expect(const char* s) {
    if (!is_op(s)) fail(tok_.column, std::string("expected '") + s + "'");
    advance();
  }

  void advance() {
    size_t i = pos_;
    while (i < text_.size() && std::isspace((unsigned char)text_[i])) ++i;
    tok_ = Token{};
    tok_.column = int(i) + 1;
    if (i >= text_.size()) {
      pos_ = i;
      return;
    }
    char c = text_[i];
    size_t start = i;
    if (std::isdigit((unsigned char)c) || (c == '.' && i + 1 < text_.size() && std::isdigit((unsigned char)text_[i + 1]))) {
      while (i < text_.size() && std::isdigit((unsigned char)text_[i])) ++i;
      if (i < text_.size() && text_[i] == '.') {
        ++i;
        while (i < text_.size() && std::isdigit((unsigned char)text_[i])) ++i;
      }
      if (i < text_.size() && (text_[i] == 'e' || text_[i] == 'E')) {
        size_t j = i + 1;
        if (j < text_.size() && (text_[j] == '+' || text_[j] == '-')) ++j;
        if (j < text_.size() && std::isdigit((unsigned char)text_[j])) {
          i = j;
          while (i < text_.size() && std::isdigit((unsigned char)text_[i])) ++i;
        } else {
          fail(int(start) + 1, "malformed number '" + text_.substr(start, j - start) + "'");
        }
      }
      tok_.kind = Tok::Number;
      tok_.text = text_.substr(start, i - start);
      auto [p, ec] = std::from_chars(text_.data() + start, text_.data() + i, tok_.number);
      if (ec != std::errc() || p != text_.data() + i) fail(int(start) + 1, "number out of range '" + tok_.text + "'");
    } else if (std::isalpha((unsigned char)c) || c == '_') {
      while (i < text_.size() && (std::isalnum((unsigned char)text_[i]) || text_[i] == '_')) ++i;
      tok_.kind = Tok::Name;
      tok_.text = text_.substr(start, i - start);
    } else if (std::string("+-*/^(),").find(c) != std::string::npos) {
      tok_.kind = Tok::Op;
      tok_.text = std::string(1, c);
      ++i;
    } else {
      fail(int(start) + 1, std::string("unexpected character '") + c + "'");
    }
    pos_ = i;
  }

  struct Depth {
    Parser& p;
    Depth(Parser& parser, int column) : p(parser) {
      if (++p.depth_ > 500) p.fail(column, "formula nested too deeply");
    }
    ~Depth() { --p.depth_; }
  };

  uint32_t expr() {
    uint32_t r = term();
    while (is_op("+") || is_op("-")) {
      bool plus = tok_.text == "+";
      advance();
      uint32_t t = term();
      r = plus ? b_.add(r, t) : b_.sub(r, t);
    }
    return r;
  }

  uint32_t term() {
    uint32_t r = unary();
    while (is_op("*") || is_op("/")) {
      bool times = tok_.text == "*";
      advance();
      uint32_t t = unary();
      r = times ? b_.mul(r, t) : b_.div(r, t);
    }
    return r;
  }

  uint32_t unary() {
    if (is_op("-") || is_op("+")) {
      Depth d(*this, tok_.column);
      bool minus = tok_.text == "-";
      advance();
      uint32_t a = unary();
      return minus ? b_.neg(a) : a;
    }
    return power();
  }

  uint32_t power() {
    uint32_t base = primary();
    if (!is_op("^")) return base;
    int column = tok_.column;
    advance();
    uint32_t e = unary();  // right-associative; allows x^-2
    if (!b_.is_constant(e)) fail(column, "the exponent is not a constant: use exp(y*log(x))");
    double n = b_.constant_value(e);
    if (!std::isfinite(n)) fail(column, "the exponent is not finite");
    if (n == std::floor(n)) {
      if (std::fabs(n) > 64) fail(column, "integer exponents must be in -64..64");
      int k = int(n);
      uint32_t p = pow_int(base, k < 0 ? -k : k);
      return k < 0 ? b_.div(b_.constant(1.0), p) : p;
    }
    return b_.op(Opcode::Exp, b_.mul(b_.constant(n), b_.op(Opcode::Log, base)));
  }

  uint32_t pow_int(uint32_t base, int n) {
    if (n == 0) return b_.constant(1.0);
    if (n == 1) return base;
    if (n % 2 == 0) return b_.op(Opcode::Square, pow_int(base, n / 2));
    return b_.mul(base, pow_int(base, n - 1));
  }

  uint32_t primary() {
    Token t = tok_;
    if (t.kind == Tok::Number) {
      advance();
      return b_.constant(t.number);
    }
    if (is_op("(")) {
      Depth d(*this, t.column);
      advance();
      uint32_t r = expr();
      expect(")");
      return r;
    }
    if (t.kind != Tok::Name) fail(t.column, "expected an expression, found " + describe(t));
    advance();
    if (is_op("(")) return call(t);
    if (t.text == "x") return b_.x();
    if (t.text == "y") return b_.y();
    if (t.text == "z") return b_.z();
    if (t.text == "pi") return b_.constant(3.141592653589793);
    if (t.text == "e") return b_.constant(2.718281828459045);
    auto it = names_.find(t.text);
    if (it != names_.end()) return it->second;
    if (is_function(t.text)) fail(t.column, "'" + t.text + "' is a function: expected '('");
    fail(t.column, "unknown name '" + t.text + "'");
  }

  uint32_t call(const Token& f) {
    if (!is_function(f.text)) {
      if (names_.count(f.text) || reserved(f.text)) fail(f.column, "'" + f.text + "' is not a function");
      fail(f.column, "unknown function '" + f.text + "'");
    }
    Depth d(*this, f.column);
    advance();  // '('
    std::vector<uint32_t> args;
    std::vector<int> columns;
    if (!is_op(")")) {
      for (;;) {
        columns.push_back(tok_.column);
        args.push_back(expr());
        if (is_op(",")) {
          advance();
          continue;
        }
        if (!is_op(")")) fail(tok_.column, "expected ',' or ')'");
        break;
      }
    }
    advance();  // ')'
    const std::string& n = f.text;
    auto want = [&](size_t k) {
      if (args.size() != k)
        fail(f.column, "'" + n + "' takes " + std::to_string(k) + " argument" + (k == 1 ? "" : "s") + ", got " +
                           std::to_string(args.size()));
    };
    static const std::pair<const char*, Opcode> unary_ops[] = {
        {"abs", Opcode::Abs}, {"sqrt", Opcode::Sqrt}, {"square", Opcode::Square}, {"exp", Opcode::Exp},
        {"log", Opcode::Log}, {"sin", Opcode::Sin},   {"cos", Opcode::Cos},       {"tan", Opcode::Tan},
        {"floor", Opcode::Floor}};
    for (auto& [name, op] : unary_ops)
      if (n == name) {
        want(1);
        return b_.op(op, args[0]);
      }
    if (n == "atan2") {
      want(2);
      return b_.op(Opcode::Atan2, args[0], args[1]);
    }
    if (n == "min" || n == "max") {
      if (args.size() < 2) fail(f.column, "'" + n + "' takes 2 or more arguments, got " + std::to_string(args.size()));
      uint32_t r = args[0];
      for (size_t i = 1; i < args.size(); ++i) r = b_.op(n == "min" ? Opcode::Min : Opcode::Max, r, args[i]);
      return r;
    }
    if (n == "clamp") {
      want(3);
      return b_.op(Opcode::Min, b_.op(Opcode::Max, args[0], args[1]), args[2]);
    }
    if (n == "noise") {
      want(3);
      return b_.op(Opcode::Noise, args[0], args[1], args[2]);
    }
    // fbm
    want(4);
    double o = b_.is_constant(args[3]) ? b_.constant_value(args[3]) : -1;
    if (!(o >= 1 && o <= 12 && o == std::floor(o))) fail(columns[3], "fbm octaves must be an integer constant 1..12");
    uint32_t sum = 0;
    for (int k = 0; k < int(o); ++k) {
      double s = std::ldexp(1.0, k);
      uint32_t p[3];
      for (int i = 0; i < 3; ++i) p[i] = b_.mul(b_.constant(s), args[i]);
      uint32_t term = b_.mul(b_.constant(1.0 / s), b_.op(Opcode::Noise, p[0], p[1], p[2]));
      sum = k == 0 ? term : b_.add(sum, term);
    }
    return sum;
  }

  Builder& b_;
  const std::map<std::string, uint32_t>& names_;
  const std::string& text_;
  std::string prefix_;
  Token tok_;
  size_t pos_ = 0;
  int depth_ = 0;
};

}  // namespace

Tape parse(const std::string& formula, const std::vector<std::pair<std::string, std::string>>& defines,
           const std::string& where) {
  Builder b;
  std::map<std::string, uint32_t> names;
  for (const auto& [name, text] : defines) {
    std::string prefix = where + ": define '" + name + "': ";
    if (!is_name(name)) throw Error(prefix + "not a valid name");
    if (reserved(name)) throw Error(prefix + "the name is reserved");
    if (names.count(name)) throw Error(prefix + "defined twice");
    uint32_t slot = Parser(b, names, text, prefix).parse_all();
    names.emplace(name, slot);
  }
  uint32_t root = Parser(b, names, formula, where + ": ").parse_all();
  return b.finish(root);
}

}  // namespace barcast::expr
