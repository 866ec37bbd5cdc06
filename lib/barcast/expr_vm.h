#pragma once
/// Import of fidget's (and MPR's) text format for math expressions, the ".vm" files of the
/// "prospero" challenge and of fidget's `Context::from_text`: one SSA operation per line,
///   _0 var-x
///   _1 const 0.5
///   _2 mul _0 _0
///   _3 add _2 _1
/// `# ...` starts a comment (a line or the rest of one), blank lines are skipped, names are any
/// token (fidget writes hexadecimal `_1a`), and the last defined value is the root.
///
/// Operations: var-x var-y var-z const add sub mul div min max neg abs square sqrt exp ln sin cos
/// tan atan2 floor as themselves, and, through exact or libm-accurate rewrites onto the Opcode set,
/// ceil = -floor(-a), recip = 1/a, atan = atan2(a, 1), asin = atan2(a, sqrt((1-a)(1+a))),
/// acos = atan2(sqrt((1-a)(1+a)), a), round = floor(a + 0.5) (fidget rounds halves away from zero:
/// negative halves differ), mod = a - |b| floor(a / |b|) (fidget's rem_euclid, up to rounding).
/// fidget's logical ops (compare and or not) have no counterpart here and are errors.
///
/// Sign convention: fidget and libfive models are inside where F < 0, barcast objects where F >= 0.
/// Nothing is negated here; the caller applies negated() (expr_tape.h) when the model needs it.
///
/// Errors are barcast::Error naming the file (or `where`) and line:
///   "model.vm: line 12: unknown opcode 'foo'", "model.vm: line 3: _7 is not defined".
#include <string>

#include "expr_tape.h"

namespace barcast::expr {

Tape read_vm(const std::string& path);
Tape parse_vm(const std::string& text, const std::string& where);

}  // namespace barcast::expr
