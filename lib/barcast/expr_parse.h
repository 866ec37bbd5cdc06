#pragma once
/// The infix front end of expression objects: formulas as people write them,
///   max(sqrt(x^2+y^2+z^2) - 0.9, abs(sin(10*x)*cos(10*y) + ...) - 0.2)
/// compiled to a Tape (expr_tape.h) through the hash-consing Builder, so repeated subexpressions and
/// named sub-expressions are computed once.
///
/// Grammar (precedence low to high): + - (left), * / (left), unary - and +, ^ (right-assoc, binding
/// tighter than unary minus as in maths: -x^2 = -(x^2), 2^-1 = 0.5), then numbers (1, 1.5, .5, 1e-3),
/// names (x y z, pi, e, defines), calls and parentheses. Functions: abs sqrt square exp log sin cos
/// tan floor (1 argument), atan2(y, x), min and max (2 or more), clamp(v, lo, hi) = min(max(v, lo),
/// hi), noise(x, y, z) (Perlin's improved noise, noise.h) and fbm(x, y, z, octaves), octaves an
/// integer constant 1..12, expanded here to sum_{k<octaves} 0.5^k noise(2^k x, 2^k y, 2^k z).
/// b^n with a constant integer n in -64..64 becomes a Square/Mul chain (b^0 = 1, b^-n = 1/b^n); a
/// non-integer constant n gives exp(n*log(b)) (NaN for b < 0, as pow); a non-constant exponent is an
/// error (write exp(y*log(x))). There is no implicit multiplication.
///
/// `defines` are (name, formula) pairs, each usable in the later ones and in the formula. Errors are
/// barcast::Error with the 1-based column of the offending token:
///   "<where>: column 17: unknown function 'sinn'"
///   "<where>: define 'r': column 3: expected ')'"
#include <string>
#include <utility>
#include <vector>

#include "expr_tape.h"

namespace barcast::expr {

Tape parse(const std::string& formula, const std::vector<std::pair<std::string, std::string>>& defines,
           const std::string& where);

}  // namespace barcast::expr
