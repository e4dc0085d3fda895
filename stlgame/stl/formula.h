// STL formulas: the abstract syntax tree, the C++ builder API and structural queries.
//
// A Formula is an immutable tree of shared nodes. It is built either with the functions
// and operators below or by parse_formula() (parser.h); both give the same tree, and
// to_string() prints a form that parses back to an equal tree. Nothing here depends on
// torch: evaluation lives in robustness.h.
//
// Time is discrete and interval bounds are in samples, inclusive: always[a,b] looks at
// samples t+a .. t+b. An interval without an upper bound runs to the end of the trace.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <set>
#include <string>

namespace stlgame::stl {

struct Interval {
  int64_t a = 0;
  std::optional<int64_t> b;  // nullopt: up to the last sample of the trace
  static Interval all() { return Interval{0, std::nullopt}; }
  bool bounded() const { return b.has_value(); }
  bool operator==(const Interval& o) const { return a == o.a && b == o.b; }
};

// ---------------------------------------------------------------------------------
// Arithmetic expressions over named real-valued signals.
enum class ExprKind {
  kConst,   // value
  kSignal,  // name
  kNeg,     // -lhs
  kAbs,
  kSqrt,
  kExp,
  kLog,
  kAdd,  // lhs + rhs
  kSub,
  kMul,
  kDiv,
  kMin,  // min(lhs, rhs)
  kMax,
  kPow,  // lhs ^ value (constant exponent)
};

struct ExprNode;
using ExprPtr = std::shared_ptr<const ExprNode>;

struct ExprNode {
  ExprKind kind = ExprKind::kConst;
  double value = 0.0;  // kConst: the constant; kPow: the exponent
  std::string name;    // kSignal
  ExprPtr lhs, rhs;    // operands (rhs only for binary kinds)
};

class Expr {
 public:
  Expr(double constant);  // NOLINT(google-explicit-constructor): lets `x > 0` read naturally
  explicit Expr(ExprPtr node) : node_(std::move(node)) {}
  const ExprNode& node() const { return *node_; }
  const ExprPtr& ptr() const { return node_; }

 private:
  ExprPtr node_;
};

Expr signal(const std::string& name);
Expr constant(double value);
Expr operator-(const Expr& e);
Expr operator+(const Expr& a, const Expr& b);
Expr operator-(const Expr& a, const Expr& b);
Expr operator*(const Expr& a, const Expr& b);
Expr operator/(const Expr& a, const Expr& b);
Expr abs(const Expr& e);
Expr sqrt(const Expr& e);
Expr exp(const Expr& e);
Expr log(const Expr& e);
Expr min(const Expr& a, const Expr& b);
Expr max(const Expr& a, const Expr& b);
Expr pow(const Expr& base, double exponent);

// ---------------------------------------------------------------------------------
// Formulas.
enum class FormulaKind {
  kTrue,
  kFalse,
  kPredicate,  // lhs_expr cmp rhs_expr
  kNot,        // left
  kAnd,        // left, right
  kOr,
  kImplies,
  kIff,
  kAlways,      // left, interval
  kEventually,  // left, interval
  kUntil,       // left U right, interval
};

// `e1 >= e2` and `e1 > e2` have robustness e1 - e2; `<=` and `<` have e2 - e1.
enum class Comparison { kGe, kGt, kLe, kLt };

struct FormulaNode;
using FormulaPtr = std::shared_ptr<const FormulaNode>;

struct FormulaNode {
  FormulaKind kind = FormulaKind::kTrue;
  Comparison cmp = Comparison::kGe;  // kPredicate
  ExprPtr lhs_expr, rhs_expr;        // kPredicate
  FormulaPtr left, right;            // children
  Interval interval;                 // temporal kinds
};

class Formula {
 public:
  explicit Formula(FormulaPtr node) : node_(std::move(node)) {}
  const FormulaNode& node() const { return *node_; }
  const FormulaPtr& ptr() const { return node_; }

 private:
  FormulaPtr node_;
};

Formula True();
Formula False();
Formula operator>=(const Expr& a, const Expr& b);
Formula operator>(const Expr& a, const Expr& b);
Formula operator<=(const Expr& a, const Expr& b);
Formula operator<(const Expr& a, const Expr& b);
Formula operator!(const Formula& f);
Formula operator&&(const Formula& a, const Formula& b);
Formula operator||(const Formula& a, const Formula& b);
Formula implies(const Formula& a, const Formula& b);
Formula iff(const Formula& a, const Formula& b);
// Throws UserError if a < 0 or b < a.
Formula always(const Formula& f, Interval interval = Interval::all());
Formula eventually(const Formula& f, Interval interval = Interval::all());
Formula until(const Formula& f, const Formula& g, Interval interval = Interval::all());

// ---------------------------------------------------------------------------------
// Structural queries.

// Canonical text, fully parenthesised; parse_formula(to_string(f)) is equal to f.
std::string to_string(const Formula& f);
std::string to_string(const Expr& e);

// Structural equality (constants compared exactly).
bool equal(const Formula& a, const Formula& b);
bool equal(const Expr& a, const Expr& b);

// The signal names the formula reads.
std::set<std::string> signals(const Formula& f);

// Horizon T_phi in samples, as in the paper: 0 for predicates, the max over the children
// of boolean nodes, b + horizon(child) for always/eventually and b + max(children) for
// until. nullopt when some interval is unbounded.
std::optional<int64_t> horizon(const Formula& f);

// Depth of the tree (a predicate counts its expression depth too).
int depth(const Formula& f);

}  // namespace stlgame::stl
