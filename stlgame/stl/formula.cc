// Builders, canonical printing and structural queries for STL formulas (formula.h).
//
// The builders validate what the printer cannot express (non-finite constants, names that
// are not identifiers, inverted intervals), so that every tree they produce prints to
// text parse_formula() reads back to an equal tree.
#include "stlgame/stl/formula.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <string>
#include <system_error>

#include "stlgame/error.h"
#include "stlgame/stl/parser.h"
#include "stlgame/stl/semantics.h"

namespace stlgame::stl {
namespace {

// Shortest text that reads back to exactly `v` (std::to_chars guarantees the round trip).
std::string shortest_number(double v) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), v);
  STLGAME_CHECK(result.ec == std::errc(), "to_chars failed on a double");
  return std::string(buf, result.ptr);
}

void check_finite(double v, const char* what) {
  if (!std::isfinite(v)) {
    throw UserError(std::string("STL ") + what + " must be a finite number, got " +
                    (std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf")));
  }
}

ExprPtr make_const(double value) {
  check_finite(value, "constant");
  auto node = std::make_shared<ExprNode>();
  node->kind = ExprKind::kConst;
  node->value = value;
  return node;
}

Expr make_unary(ExprKind kind, const Expr& e) {
  STLGAME_CHECK(e.ptr() != nullptr, "null expression operand");
  auto node = std::make_shared<ExprNode>();
  node->kind = kind;
  node->lhs = e.ptr();
  return Expr(std::move(node));
}

Expr make_binary(ExprKind kind, const Expr& a, const Expr& b) {
  STLGAME_CHECK(a.ptr() != nullptr && b.ptr() != nullptr, "null expression operand");
  auto node = std::make_shared<ExprNode>();
  node->kind = kind;
  node->lhs = a.ptr();
  node->rhs = b.ptr();
  return Expr(std::move(node));
}

Formula make_predicate(Comparison cmp, const Expr& a, const Expr& b) {
  STLGAME_CHECK(a.ptr() != nullptr && b.ptr() != nullptr, "null predicate operand");
  auto node = std::make_shared<FormulaNode>();
  node->kind = FormulaKind::kPredicate;
  node->cmp = cmp;
  node->lhs_expr = a.ptr();
  node->rhs_expr = b.ptr();
  return Formula(std::move(node));
}

Formula make_formula(FormulaKind kind, const Formula* a, const Formula* b,
                     Interval interval = Interval::all()) {
  auto node = std::make_shared<FormulaNode>();
  node->kind = kind;
  if (a != nullptr) {
    STLGAME_CHECK(a->ptr() != nullptr, "null formula operand");
    node->left = a->ptr();
  }
  if (b != nullptr) {
    STLGAME_CHECK(b->ptr() != nullptr, "null formula operand");
    node->right = b->ptr();
  }
  node->interval = interval;
  return Formula(std::move(node));
}

void check_interval(const char* op, const Interval& interval) {
  if (interval.a < 0) {
    throw UserError(std::string(op) + ": interval lower bound " + std::to_string(interval.a) +
                    " is negative");
  }
  if (interval.b && *interval.b < interval.a) {
    throw UserError(std::string(op) + ": interval lower bound " + std::to_string(interval.a) +
                    " exceeds upper bound " + std::to_string(*interval.b));
  }
}

// ---------------------------------------------------------------------------------
// Printing. Every compound expression is parenthesised unless the surrounding syntax already
// delimits it (a function's arguments), so the text never relies on precedence. The layout
// matches the oracle's specs (tests/data/cases.json), which therefore print unchanged.

// A negative constant is printed "(-3)"; the parser folds unary minus on a constant, so
// this reads back as the constant -3 rather than as a negation node.
void print_number(double v, std::string& out) {
  if (std::signbit(v)) {
    out += "(-";
    out += shortest_number(-v);
    out += ')';
  } else {
    out += shortest_number(v);
  }
}

const char* function_name(ExprKind kind) {
  switch (kind) {
    case ExprKind::kAbs:
      return "abs";
    case ExprKind::kSqrt:
      return "sqrt";
    case ExprKind::kExp:
      return "exp";
    case ExprKind::kLog:
      return "log";
    case ExprKind::kMin:
      return "min";
    case ExprKind::kMax:
      return "max";
    default:
      return nullptr;
  }
}

const char* infix_operator(ExprKind kind) {
  switch (kind) {
    case ExprKind::kAdd:
      return " + ";
    case ExprKind::kSub:
      return " - ";
    case ExprKind::kMul:
      return " * ";
    case ExprKind::kDiv:
      return " / ";
    default:
      return nullptr;
  }
}

// `bare`: the caller already delimits this expression, so skip the outer parentheses.
void print_expr(const ExprNode& n, bool bare, std::string& out) {
  switch (n.kind) {
    case ExprKind::kConst:
      print_number(n.value, out);
      return;
    case ExprKind::kSignal:
      out += n.name;
      return;
    case ExprKind::kNeg:
      out += "(-";
      // The builders never make Neg(Const); a hand-built one at least prints as valid text.
      if (n.lhs->kind == ExprKind::kConst) {
        out += '(';
        print_expr(*n.lhs, false, out);
        out += ')';
      } else {
        print_expr(*n.lhs, false, out);
      }
      out += ')';
      return;
    case ExprKind::kAbs:
    case ExprKind::kSqrt:
    case ExprKind::kExp:
    case ExprKind::kLog:
      out += function_name(n.kind);
      out += '(';
      print_expr(*n.lhs, true, out);
      out += ')';
      return;
    case ExprKind::kMin:
    case ExprKind::kMax:
      out += function_name(n.kind);
      out += '(';
      print_expr(*n.lhs, true, out);
      out += ", ";
      print_expr(*n.rhs, true, out);
      out += ')';
      return;
    case ExprKind::kAdd:
    case ExprKind::kSub:
    case ExprKind::kMul:
    case ExprKind::kDiv:
      if (!bare) out += '(';
      print_expr(*n.lhs, false, out);
      out += infix_operator(n.kind);
      print_expr(*n.rhs, false, out);
      if (!bare) out += ')';
      return;
    case ExprKind::kPow:
      if (!bare) out += '(';
      print_expr(*n.lhs, false, out);
      out += " ^ ";
      print_number(n.value, out);
      if (!bare) out += ')';
      return;
  }
  STLGAME_CHECK(false, "unknown expression kind");
}

const char* comparison_text(Comparison cmp) {
  switch (cmp) {
    case Comparison::kGe:
      return " >= ";
    case Comparison::kGt:
      return " > ";
    case Comparison::kLe:
      return " <= ";
    case Comparison::kLt:
      return " < ";
  }
  return " ? ";
}

void print_interval(const Interval& interval, std::string& out) {
  out += '[';
  out += std::to_string(interval.a);
  out += ',';
  out += interval.b ? std::to_string(*interval.b) : std::string("inf");
  out += ']';
}

// Binary operands are always parenthesised, so the printed text never depends on the
// parser's precedence table.
void print_formula(const FormulaNode& n, std::string& out) {
  auto wrapped = [&out](const FormulaNode& child) {
    out += '(';
    print_formula(child, out);
    out += ')';
  };
  auto binary = [&](const char* op) {
    wrapped(*n.left);
    out += op;
    wrapped(*n.right);
  };
  switch (n.kind) {
    case FormulaKind::kTrue:
      out += "true";
      return;
    case FormulaKind::kFalse:
      out += "false";
      return;
    case FormulaKind::kPredicate:
      out += '(';
      print_expr(*n.lhs_expr, false, out);
      out += comparison_text(n.cmp);
      print_expr(*n.rhs_expr, false, out);
      out += ')';
      return;
    case FormulaKind::kNot:
      out += "not";
      wrapped(*n.left);
      return;
    case FormulaKind::kAnd:
      binary(" and ");
      return;
    case FormulaKind::kOr:
      binary(" or ");
      return;
    case FormulaKind::kImplies:
      binary(" -> ");
      return;
    case FormulaKind::kIff:
      binary(" <-> ");
      return;
    case FormulaKind::kAlways:
    case FormulaKind::kEventually:
      out += n.kind == FormulaKind::kAlways ? "always" : "eventually";
      print_interval(n.interval, out);
      wrapped(*n.left);
      return;
    case FormulaKind::kUntil:
      wrapped(*n.left);
      out += " until";
      print_interval(n.interval, out);
      out += ' ';
      wrapped(*n.right);
      return;
  }
  STLGAME_CHECK(false, "unknown formula kind");
}

// ---------------------------------------------------------------------------------
// Structural queries over the node types.

bool is_binary(ExprKind kind) {
  switch (kind) {
    case ExprKind::kAdd:
    case ExprKind::kSub:
    case ExprKind::kMul:
    case ExprKind::kDiv:
    case ExprKind::kMin:
    case ExprKind::kMax:
      return true;
    default:
      return false;
  }
}

bool equal_expr(const ExprPtr& a, const ExprPtr& b) {
  if (a == b) return true;
  if (a == nullptr || b == nullptr) return false;
  if (a->kind != b->kind) return false;
  switch (a->kind) {
    case ExprKind::kConst:
      // "Exactly": -0 and 0 differ, since they print differently.
      return a->value == b->value && std::signbit(a->value) == std::signbit(b->value);
    case ExprKind::kSignal:
      return a->name == b->name;
    case ExprKind::kPow:
      return a->value == b->value && std::signbit(a->value) == std::signbit(b->value) &&
             equal_expr(a->lhs, b->lhs);
    default:
      return equal_expr(a->lhs, b->lhs) && (!is_binary(a->kind) || equal_expr(a->rhs, b->rhs));
  }
}

bool equal_formula(const FormulaPtr& a, const FormulaPtr& b) {
  if (a == b) return true;
  if (a == nullptr || b == nullptr) return false;
  if (a->kind != b->kind) return false;
  switch (a->kind) {
    case FormulaKind::kTrue:
    case FormulaKind::kFalse:
      return true;
    case FormulaKind::kPredicate:
      return a->cmp == b->cmp && equal_expr(a->lhs_expr, b->lhs_expr) &&
             equal_expr(a->rhs_expr, b->rhs_expr);
    case FormulaKind::kNot:
      return equal_formula(a->left, b->left);
    case FormulaKind::kAnd:
    case FormulaKind::kOr:
    case FormulaKind::kImplies:
    case FormulaKind::kIff:
      return equal_formula(a->left, b->left) && equal_formula(a->right, b->right);
    case FormulaKind::kAlways:
    case FormulaKind::kEventually:
      return a->interval == b->interval && equal_formula(a->left, b->left);
    case FormulaKind::kUntil:
      return a->interval == b->interval && equal_formula(a->left, b->left) &&
             equal_formula(a->right, b->right);
  }
  return false;
}

void collect_signals(const ExprNode& n, std::set<std::string>& out) {
  if (n.kind == ExprKind::kSignal) out.insert(n.name);
  if (n.lhs) collect_signals(*n.lhs, out);
  if (n.rhs) collect_signals(*n.rhs, out);
}

void collect_signals(const FormulaNode& n, std::set<std::string>& out) {
  if (n.lhs_expr) collect_signals(*n.lhs_expr, out);
  if (n.rhs_expr) collect_signals(*n.rhs_expr, out);
  if (n.left) collect_signals(*n.left, out);
  if (n.right) collect_signals(*n.right, out);
}

int64_t add_horizon(int64_t a, int64_t b) {
  int64_t sum = 0;
  if (__builtin_add_overflow(a, b, &sum)) {
    throw UserError("formula horizon exceeds " +
                    std::to_string(std::numeric_limits<int64_t>::max()) + " samples");
  }
  return sum;
}

std::optional<int64_t> horizon_of(const FormulaNode& n) {
  switch (n.kind) {
    case FormulaKind::kTrue:
    case FormulaKind::kFalse:
    case FormulaKind::kPredicate:
      return 0;
    case FormulaKind::kNot:
      return horizon_of(*n.left);
    case FormulaKind::kAnd:
    case FormulaKind::kOr:
    case FormulaKind::kImplies:
    case FormulaKind::kIff: {
      const auto l = horizon_of(*n.left);
      const auto r = horizon_of(*n.right);
      if (!l || !r) return std::nullopt;
      return std::max(*l, *r);
    }
    case FormulaKind::kAlways:
    case FormulaKind::kEventually: {
      const auto child = horizon_of(*n.left);
      if (!child || !n.interval.b) return std::nullopt;
      return add_horizon(*n.interval.b, *child);
    }
    case FormulaKind::kUntil: {
      const auto l = horizon_of(*n.left);
      const auto r = horizon_of(*n.right);
      if (!l || !r || !n.interval.b) return std::nullopt;
      return add_horizon(*n.interval.b, std::max(*l, *r));
    }
  }
  STLGAME_CHECK(false, "unknown formula kind");
  return std::nullopt;
}

int depth_of(const ExprNode& n) {
  int child = 0;
  if (n.lhs) child = std::max(child, depth_of(*n.lhs));
  if (n.rhs) child = std::max(child, depth_of(*n.rhs));
  return 1 + child;
}

int depth_of(const FormulaNode& n) {
  int child = 0;
  if (n.lhs_expr) child = std::max(child, depth_of(*n.lhs_expr));
  if (n.rhs_expr) child = std::max(child, depth_of(*n.rhs_expr));
  if (n.left) child = std::max(child, depth_of(*n.left));
  if (n.right) child = std::max(child, depth_of(*n.right));
  return 1 + child;
}

}  // namespace

// ---------------------------------------------------------------------------------
// Expression builders.

Expr::Expr(double constant) : node_(make_const(constant)) {}

Expr signal(const std::string& name) {
  if (!is_valid_signal_name(name)) {
    throw UserError("invalid signal name '" + name +
                    "': it must match [A-Za-z_][A-Za-z0-9_.]* and not be a reserved word");
  }
  auto node = std::make_shared<ExprNode>();
  node->kind = ExprKind::kSignal;
  node->name = name;
  return Expr(std::move(node));
}

Expr constant(double value) { return Expr(make_const(value)); }

// Folding keeps Neg(Const) out of every tree, so "-3" has one representation whether it
// comes from the builder or from the parser.
Expr operator-(const Expr& e) {
  STLGAME_CHECK(e.ptr() != nullptr, "null expression operand");
  if (e.node().kind == ExprKind::kConst) return constant(-e.node().value);
  return make_unary(ExprKind::kNeg, e);
}

Expr operator+(const Expr& a, const Expr& b) { return make_binary(ExprKind::kAdd, a, b); }
Expr operator-(const Expr& a, const Expr& b) { return make_binary(ExprKind::kSub, a, b); }
Expr operator*(const Expr& a, const Expr& b) { return make_binary(ExprKind::kMul, a, b); }
Expr operator/(const Expr& a, const Expr& b) { return make_binary(ExprKind::kDiv, a, b); }
Expr abs(const Expr& e) { return make_unary(ExprKind::kAbs, e); }
Expr sqrt(const Expr& e) { return make_unary(ExprKind::kSqrt, e); }
Expr exp(const Expr& e) { return make_unary(ExprKind::kExp, e); }
Expr log(const Expr& e) { return make_unary(ExprKind::kLog, e); }
Expr min(const Expr& a, const Expr& b) { return make_binary(ExprKind::kMin, a, b); }
Expr max(const Expr& a, const Expr& b) { return make_binary(ExprKind::kMax, a, b); }

Expr pow(const Expr& base, double exponent) {
  check_finite(exponent, "exponent");
  STLGAME_CHECK(base.ptr() != nullptr, "null expression operand");
  auto node = std::make_shared<ExprNode>();
  node->kind = ExprKind::kPow;
  node->value = exponent;
  node->lhs = base.ptr();
  return Expr(std::move(node));
}

// ---------------------------------------------------------------------------------
// Formula builders.

Formula True() { return make_formula(FormulaKind::kTrue, nullptr, nullptr); }
Formula False() { return make_formula(FormulaKind::kFalse, nullptr, nullptr); }
Formula operator>=(const Expr& a, const Expr& b) { return make_predicate(Comparison::kGe, a, b); }
Formula operator>(const Expr& a, const Expr& b) { return make_predicate(Comparison::kGt, a, b); }
Formula operator<=(const Expr& a, const Expr& b) { return make_predicate(Comparison::kLe, a, b); }
Formula operator<(const Expr& a, const Expr& b) { return make_predicate(Comparison::kLt, a, b); }
Formula operator!(const Formula& f) { return make_formula(FormulaKind::kNot, &f, nullptr); }
Formula operator&&(const Formula& a, const Formula& b) {
  return make_formula(FormulaKind::kAnd, &a, &b);
}
Formula operator||(const Formula& a, const Formula& b) {
  return make_formula(FormulaKind::kOr, &a, &b);
}
Formula implies(const Formula& a, const Formula& b) {
  return make_formula(FormulaKind::kImplies, &a, &b);
}
Formula iff(const Formula& a, const Formula& b) { return make_formula(FormulaKind::kIff, &a, &b); }

Formula always(const Formula& f, Interval interval) {
  check_interval("always", interval);
  return make_formula(FormulaKind::kAlways, &f, nullptr, interval);
}

Formula eventually(const Formula& f, Interval interval) {
  check_interval("eventually", interval);
  return make_formula(FormulaKind::kEventually, &f, nullptr, interval);
}

Formula until(const Formula& f, const Formula& g, Interval interval) {
  check_interval("until", interval);
  return make_formula(FormulaKind::kUntil, &f, &g, interval);
}

// ---------------------------------------------------------------------------------
// Structural queries.

std::string to_string(const Formula& f) {
  std::string out;
  print_formula(f.node(), out);
  return out;
}

std::string to_string(const Expr& e) {
  std::string out;
  print_expr(e.node(), false, out);
  return out;
}

bool equal(const Formula& a, const Formula& b) { return equal_formula(a.ptr(), b.ptr()); }
bool equal(const Expr& a, const Expr& b) { return equal_expr(a.ptr(), b.ptr()); }

std::set<std::string> signals(const Formula& f) {
  std::set<std::string> out;
  collect_signals(f.node(), out);
  return out;
}

std::optional<int64_t> horizon(const Formula& f) { return horizon_of(f.node()); }

int depth(const Formula& f) { return depth_of(f.node()); }

Semantics parse_semantics(const std::string& name) {
  if (name == "hard") return Semantics::kHard;
  if (name == "lse") return Semantics::kLse;
  throw UserError("unknown semantics '" + name + "' (expected 'hard' or 'lse')");
}

std::string to_string(Semantics semantics) {
  return semantics == Semantics::kHard ? "hard" : "lse";
}

}  // namespace stlgame::stl
