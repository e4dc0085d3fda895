// Text to Formula: the STL spec language read by the command line, configs and tests.
//
// The grammar, lowest to highest precedence (every binary operator is left associative
// unless marked otherwise):
//
//   iff, <->                      a iff b
//   implies, ->                   a -> b          (right associative)
//   or, |, ||                     a or b
//   and, &, &&                    a and b
//   until[a,b], U[a,b]            a until[0,5] b  (interval optional)
//   not, !, always[a,b], G[a,b],  prefix; the interval is optional and defaults to
//   eventually[a,b], F[a,b]       [0,inf]
//   >=, >, <=, <                  e1 >= e2        (not chainable)
//   +, -                          arithmetic
//   *, /
//   unary -
//   ^                             x ^ 2           (right associative; constant exponent)
//   primary                       number, named constant, signal name, true, false,
//                                 abs(e), sqrt(e), exp(e), log(e), min(a, b), max(a, b),
//                                 ( ... )
//
// Interval bounds are non-negative integers in samples; the upper bound may be `inf`.
// Signal names match [A-Za-z_][A-Za-z0-9_.]* and must not be reserved words. A name the
// caller passes in `constants` (a scenario's d_min, say) is that number, not a signal; it
// may stand wherever a number may, the exponent of '^' included. Nesting is
// bounded (kMaxSpecNesting) so that hostile input cannot overflow the stack here or in
// the recursive passes over the tree.
#pragma once

#include <map>
#include <string>

#include "stlgame/stl/formula.h"

namespace stlgame::stl {

// Deepest nesting parse_formula accepts, counting both parentheses and tree depth.
constexpr int kMaxSpecNesting = 256;

// Named numbers a spec may use in place of literals, e.g. {{"d_min", 0.2}}.
using SpecConstants = std::map<std::string, double>;

// Throws SpecSyntaxError (a UserError) with a 1-based column on any malformed spec, and
// std::invalid_argument if a constant's name is not a valid signal name or its value is
// not finite (callers validate user-given constants first, with their own field names).
Formula parse_formula(const std::string& spec, const SpecConstants& constants = {});

// True if `name` can be written in a spec as a signal: an identifier, not a reserved word.
bool is_valid_signal_name(const std::string& name);

// The rule is_valid_signal_name checks, for error messages.
inline constexpr const char* kSignalNameRule =
    "letters, digits, '_' and '.', not starting with a digit, not a reserved word";

}  // namespace stlgame::stl
