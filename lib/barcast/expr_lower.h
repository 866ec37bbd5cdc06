#pragma once
/// Lowering of expression tapes to quadric and polynomial CSG: a formula that is min, max and
/// negation over polynomial terms (and sphere-like distances `sqrt(p) - c` with p a sum of squares)
/// becomes the Union / Intersection tree of Quadric and Polynomial nodes with the same inside set.
///
/// Why: the renderer has closed-form and certified ray solvers for quadrics and polynomials, and
/// prunes unions of them per bar from their exact bounds, where an expression leaf is searched by
/// interval steps along each ray. A scene written as one formula (1000 spheres as one max(), a
/// fidget .vm of spheres, a tanglecube typed in) then renders as fast as the same scene built from
/// objects. Only the sign of the formula is kept, not its values, so the renderer lowers only
/// expression leaves whose consumers need their sign alone (plain CSG, not R-functions, blends or
/// displacement; WorkScene::compile decides).
///
/// Rules (each term's inside set {F >= 0} is kept exactly in real arithmetic; coefficients of the
/// expanded polynomials are rounded, so the surface moves by rounding only):
///  - max(a, b) -> union, min(a, b) -> intersection, -a flips the polarity (De Morgan), and a
///    positive constant factor or divisor is dropped (a negative one flips);
///  - a polynomial in x, y, z (+ - * square, division by a constant) of degree 1 to
///    kMaxLoweredDegree (every intermediate too) -> a Quadric (degree <= 2, expanded
///    about its centre when it has one, so a sphere far from the origin stays exact) or a
///    Polynomial node;
///  - sqrt(p) - c and c - sqrt(p) with c > 0 and p a polynomial that is a sum of squares and
///    non-negative constants by its structure: p - c^2 and c^2 - p (sqrt is increasing and p is
///    never negative, so neither side is ever NaN).
/// Anything else (any other operation, a constant term, a NaN or infinite constant) leaves the whole
/// tape as it is: lowered() returns nothing. Every lowered term is finite at every finite point
/// (up to overflow beyond 1e150), as the tape's terms were, so min/max NaN propagation never
/// mattered for them.
#include <optional>

#include "expr_tape.h"
#include "node.h"

namespace barcast::expr {

/// Beyond this degree a term stays an expression (a full polynomial of degree 8 has 165 terms).
inline constexpr int kMaxLoweredDegree = 8;

/// The CSG tree (in the tape's own frame, inheriting material and id) whose inside set is the tape's
/// {F >= 0}, or nothing when the tape is not of the form above.
std::optional<Node> lowered(const Tape& t);

/// Sets an Expression node's `lowered` from its tape (what scene loading calls once per node).
void lower(Node& n);

}  // namespace barcast::expr
