// fidget .vm text import (format in expr_vm.h).
#include "expr_vm.h"

#include <charconv>
#include <fstream>
#include <sstream>
#include <unordered_map>
#include <vector>

#include "error.h"

namespace barcast::expr {

namespace {

struct OpInfo {
  const char* name;
  int operands;
};

// Every opcode fidget's Context::from_text accepts (fidget/src/core/context/mod.rs), plus recip.
const OpInfo kOps[] = {{"var-x", 0}, {"var-y", 0}, {"var-z", 0}, {"const", -1}, {"add", 2},   {"sub", 2},
                       {"mul", 2},   {"div", 2},   {"min", 2},   {"max", 2},    {"atan2", 2}, {"mod", 2},
                       {"neg", 1},   {"abs", 1},   {"square", 1}, {"sqrt", 1},  {"exp", 1},   {"ln", 1},
                       {"sin", 1},   {"cos", 1},   {"tan", 1},   {"floor", 1},  {"ceil", 1},  {"round", 1},
                       {"recip", 1}, {"asin", 1},  {"acos", 1},  {"atan", 1},   {"compare", 2}, {"and", 2},
                       {"or", 2},    {"not", 1}};

uint32_t build(Builder& b, const std::string& op, const std::vector<uint32_t>& a) {
  auto one = [&] { return b.constant(1.0); };
  // sqrt(1 - a^2) as sqrt((1 - a)(1 + a)): accurate near |a| = 1.
  auto cosine_side = [&] { return b.op(Opcode::Sqrt, b.mul(b.sub(one(), a[0]), b.add(one(), a[0]))); };
  if (op == "var-x") return b.x();
  if (op == "var-y") return b.y();
  if (op == "var-z") return b.z();
  if (op == "add") return b.add(a[0], a[1]);
  if (op == "sub") return b.sub(a[0], a[1]);
  if (op == "mul") return b.mul(a[0], a[1]);
  if (op == "div") return b.div(a[0], a[1]);
  if (op == "min") return b.op(Opcode::Min, a[0], a[1]);
  if (op == "max") return b.op(Opcode::Max, a[0], a[1]);
  if (op == "atan2") return b.op(Opcode::Atan2, a[0], a[1]);
  if (op == "neg") return b.neg(a[0]);
  if (op == "abs") return b.op(Opcode::Abs, a[0]);
  if (op == "square") return b.op(Opcode::Square, a[0]);
  if (op == "sqrt") return b.op(Opcode::Sqrt, a[0]);
  if (op == "exp") return b.op(Opcode::Exp, a[0]);
  if (op == "ln") return b.op(Opcode::Log, a[0]);
  if (op == "sin") return b.op(Opcode::Sin, a[0]);
  if (op == "cos") return b.op(Opcode::Cos, a[0]);
  if (op == "tan") return b.op(Opcode::Tan, a[0]);
  if (op == "floor") return b.op(Opcode::Floor, a[0]);
  if (op == "ceil") return b.neg(b.op(Opcode::Floor, b.neg(a[0])));
  if (op == "round") return b.op(Opcode::Floor, b.add(a[0], b.constant(0.5)));
  if (op == "recip") return b.div(one(), a[0]);
  if (op == "atan") return b.op(Opcode::Atan2, a[0], one());
  if (op == "asin") return b.op(Opcode::Atan2, a[0], cosine_side());
  if (op == "acos") return b.op(Opcode::Atan2, cosine_side(), a[0]);
  // mod: a - |b| floor(a / |b|)
  uint32_t m = b.op(Opcode::Abs, a[1]);
  return b.sub(a[0], b.mul(m, b.op(Opcode::Floor, b.div(a[0], m))));
}

[[noreturn]] void fail_at(const std::string& where, int line, const std::string& what) {
  throw Error(where + ": line " + std::to_string(line) + ": " + what);
}

}  // namespace

Tape parse_vm(const std::string& text, const std::string& where) {
  Builder b;
  std::unordered_map<std::string, uint32_t> names;
  bool any = false;
  uint32_t last = 0;
  std::istringstream in(text);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    auto fail = [&](const std::string& what) { fail_at(where, number, what); };
    if (size_t hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream words(line);
    std::vector<std::string> tok;
    for (std::string w; words >> w;) tok.push_back(w);
    if (tok.empty()) continue;
    if (tok.size() < 2) fail("expected '<name> <opcode> <arguments>'");
    const std::string& op = tok[1];
    const OpInfo* info = nullptr;
    for (const OpInfo& o : kOps)
      if (op == o.name) info = &o;
    if (!info) fail_at(where, number, "unknown opcode '" + op + "'");
    if (op == "compare" || op == "and" || op == "or" || op == "not")
      fail("opcode '" + op + "' is not supported (expressions have no comparisons or logic)");
    size_t want = info->operands < 0 ? 1 : size_t(info->operands);
    if (tok.size() - 2 != want)
      fail("'" + op + "' takes " + std::to_string(want) + " argument" + (want == 1 ? "" : "s") + ", got " +
           std::to_string(tok.size() - 2));
    if (names.count(tok[0])) fail(tok[0] + " is defined twice");
    uint32_t slot;
    if (op == "const") {
      double v = 0;
      const std::string& s = tok[2];
      auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (ec != std::errc() || p != s.data() + s.size()) fail("bad constant '" + s + "'");
      slot = b.constant(v);
    } else {
      std::vector<uint32_t> args;
      for (size_t i = 2; i < tok.size(); ++i) {
        auto it = names.find(tok[i]);
        if (it == names.end()) fail(tok[i] + " is not defined");
        args.push_back(it->second);
      }
      slot = build(b, op, args);
    }
    names.emplace(tok[0], slot);
    last = slot;
    any = true;
  }
  if (!any) throw Error(where + ": no instructions");
  return b.finish(last);
}

Tape read_vm(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path + ": cannot open the file");
  std::ostringstream s;
  s << f.rdbuf();
  if (f.bad()) throw Error(path + ": read error");
  return parse_vm(s.str(), path);
}

}  // namespace barcast::expr
