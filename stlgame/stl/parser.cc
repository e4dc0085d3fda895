// The STL spec parser: a lexer plus a recursive-descent Parser over the grammar in
// parser.h. It builds trees only through the formula.h builders, so a parsed spec and the
// same formula written in C++ are equal trees.
#include "stlgame/stl/parser.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "stlgame/error.h"
#include "stlgame/io/utf8.h"

namespace stlgame::stl {
namespace {

const char* const kReservedWords[] = {
    "not", "and",  "or",    "implies", "iff",  "always", "eventually", "until", "G",   "F",
    "U",   "true", "false", "abs",     "sqrt", "exp",    "log",        "min",   "max", "inf",
};

bool is_reserved(const std::string& word) {
  return std::find(std::begin(kReservedWords), std::end(kReservedWords), word) !=
         std::end(kReservedWords);
}

bool is_ident_start(char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_ident_char(char c) { return is_ident_start(c) || is_digit(c) || c == '.'; }

enum class Tok {
  kEnd,
  kNumber,
  kIdent,  // identifiers and reserved words alike; the parser tells them apart
  kLParen,
  kRParen,
  kLBracket,
  kRBracket,
  kComma,
  kPlus,
  kMinus,
  kStar,
  kSlash,
  kCaret,
  kGe,
  kGt,
  kLe,
  kLt,
  kBang,
  kAnd,      // & &&
  kOr,       // | ||
  kImplies,  // ->
  kIff,      // <->
};

struct Token {
  Tok kind = Tok::kEnd;
  std::string text;
  int column = 1;  // 1-based byte column of the first character
  double number = 0.0;
  bool integer = false;  // kNumber written with digits only (valid as an interval bound)
};

std::string hex_byte(unsigned char b) {
  char buf[8];
  std::snprintf(buf, sizeof(buf), "0x%02x", b);
  return buf;
}

class Lexer {
 public:
  explicit Lexer(const std::string& spec) : spec_(spec) {}

  std::vector<Token> run() {
    std::vector<Token> tokens;
    while (true) {
      skip_space();
      Token t;
      t.column = static_cast<int>(pos_) + 1;
      if (pos_ >= spec_.size()) {
        tokens.push_back(t);
        return tokens;
      }
      const char c = spec_[pos_];
      if (is_digit(c) || (c == '.' && pos_ + 1 < spec_.size() && is_digit(spec_[pos_ + 1]))) {
        lex_number(t);
      } else if (is_ident_start(c)) {
        const size_t start = pos_;
        while (pos_ < spec_.size() && is_ident_char(spec_[pos_])) ++pos_;
        t.kind = Tok::kIdent;
        t.text = spec_.substr(start, pos_ - start);
      } else {
        lex_punctuation(t);
      }
      tokens.push_back(std::move(t));
    }
  }

 private:
  void skip_space() {
    while (pos_ < spec_.size() && (spec_[pos_] == ' ' || spec_[pos_] == '\t' ||
                                   spec_[pos_] == '\n' || spec_[pos_] == '\r')) {
      ++pos_;
    }
  }

  [[noreturn]] void fail(const std::string& message, size_t pos) const {
    throw SpecSyntaxError(message, spec_, static_cast<int>(pos) + 1);
  }

  void lex_number(Token& t) {
    const size_t start = pos_;
    bool integer = true;
    while (pos_ < spec_.size() && is_digit(spec_[pos_])) ++pos_;
    if (pos_ < spec_.size() && spec_[pos_] == '.') {
      integer = false;
      ++pos_;
      while (pos_ < spec_.size() && is_digit(spec_[pos_])) ++pos_;
    }
    if (pos_ < spec_.size() && (spec_[pos_] == 'e' || spec_[pos_] == 'E')) {
      size_t k = pos_ + 1;
      if (k < spec_.size() && (spec_[k] == '+' || spec_[k] == '-')) ++k;
      if (k < spec_.size() && is_digit(spec_[k])) {
        integer = false;
        pos_ = k;
        while (pos_ < spec_.size() && is_digit(spec_[pos_])) ++pos_;
      }
    }
    // "2x", "1.2.3" and "1e" are typos, not a number followed by a name.
    if (pos_ < spec_.size() && is_ident_char(spec_[pos_])) {
      size_t end = pos_;
      while (end < spec_.size() && is_ident_char(spec_[end])) ++end;
      fail("malformed number '" + spec_.substr(start, end - start) + "'", start);
    }
    t.kind = Tok::kNumber;
    t.text = spec_.substr(start, pos_ - start);
    t.integer = integer;
    // from_chars, unlike strtod, ignores the C locale's decimal separator.
    const auto result = std::from_chars(t.text.data(), t.text.data() + t.text.size(), t.number);
    if (result.ec == std::errc::result_out_of_range) {
      fail("number '" + t.text + "' is out of the range of a double", start);
    }
    if (result.ec != std::errc() || result.ptr != t.text.data() + t.text.size()) {
      fail("malformed number '" + t.text + "'", start);
    }
  }

  void lex_punctuation(Token& t) {
    static const std::pair<const char*, Tok> kPunctuation[] = {
        // Longest first, so "<->" is not read as "<" "-" ">".
        {"<->", Tok::kIff},    {"->", Tok::kImplies}, {">=", Tok::kGe},    {"<=", Tok::kLe},
        {"&&", Tok::kAnd},     {"||", Tok::kOr},      {"(", Tok::kLParen}, {")", Tok::kRParen},
        {"[", Tok::kLBracket}, {"]", Tok::kRBracket}, {",", Tok::kComma},  {"+", Tok::kPlus},
        {"-", Tok::kMinus},    {"*", Tok::kStar},     {"/", Tok::kSlash},  {"^", Tok::kCaret},
        {">", Tok::kGt},       {"<", Tok::kLt},       {"!", Tok::kBang},   {"&", Tok::kAnd},
        {"|", Tok::kOr},
    };
    for (const auto& [text, kind] : kPunctuation) {
      const std::string op(text);
      if (spec_.compare(pos_, op.size(), op) == 0) {
        t.kind = kind;
        t.text = op;
        pos_ += op.size();
        return;
      }
    }
    const unsigned char c = static_cast<unsigned char>(spec_[pos_]);
    if (c >= 0x80) {
      const size_t len = io::utf8_length(spec_, pos_);
      if (len == 0) fail("invalid UTF-8 byte " + hex_byte(c) + " (specs are ASCII text)", pos_);
      fail(
          "unexpected non-ASCII character '" + spec_.substr(pos_, len) + "' (specs are ASCII text)",
          pos_);
    }
    if (c < 0x20 || c == 0x7F) fail("unexpected control character " + hex_byte(c), pos_);
    if (c == '=') {
      fail("unexpected character '=' (comparisons are >=, >, <= and <)", pos_);
    }
    fail(std::string("unexpected character '") + static_cast<char>(c) + "'", pos_);
  }

  const std::string& spec_;
  size_t pos_ = 0;
};

// What a parse function returns: parentheses may hold either a formula or an expression,
// and only the operator consuming the result knows which it needs.
struct Value {
  std::optional<Expr> expr;
  std::optional<Formula> formula;
  int column = 1;  // where the text of this value starts, for type errors
  int depth = 1;   // tree depth, as depth() counts it
};

class Parser {
 public:
  Parser(const std::string& spec, const SpecConstants& constants)
      : spec_(spec), constants_(constants), tokens_(Lexer(spec).run()) {}

  Formula parse() {
    const Value v = parse_iff();
    const Token& t = peek();
    if (t.kind != Tok::kEnd) {
      fail("unexpected " + describe(t) + " after the end of the formula", t.column);
    }
    return as_formula(v);
  }

 private:
  // Counts recursion so that hostile nesting fails cleanly instead of overflowing the stack.
  //
  // A parenthesis directly around the operand of a prefix operator ("not(", "always[0,5](")
  // and a unary minus directly inside a parenthesis ("(-") form one level with that
  // operator, not two: that is how to_string() prints those nodes, so every formula the
  // parser accepts (tree depth <= kMaxSpecNesting) prints to a text it accepts again. Such
  // a free level is granted only by a counted one, so the recursion stays within twice the
  // limit.
  class NestingGuard {
   public:
    explicit NestingGuard(Parser& p, bool free = false) : p_(p), counted_(!free) {
      if (counted_ && ++p_.nesting_ > kMaxSpecNesting) p_.fail_too_deep(p_.peek().column);
    }
    ~NestingGuard() {
      if (counted_) --p_.nesting_;
    }
    bool counted() const { return counted_; }
    NestingGuard(const NestingGuard&) = delete;
    NestingGuard& operator=(const NestingGuard&) = delete;

   private:
    Parser& p_;
    bool counted_;
  };

  // --- tokens ---------------------------------------------------------------------

  const Token& peek(size_t ahead = 0) const {
    return tokens_[std::min(pos_ + ahead, tokens_.size() - 1)];
  }
  const Token& advance() {
    const Token& t = tokens_[pos_];
    if (pos_ + 1 < tokens_.size()) ++pos_;
    return t;
  }
  static bool is_word(const Token& t, const char* word) {
    return t.kind == Tok::kIdent && t.text == word;
  }
  static std::string describe(const Token& t) {
    return t.kind == Tok::kEnd ? std::string("end of spec") : "'" + t.text + "'";
  }

  [[noreturn]] void fail(const std::string& message, int column) const {
    throw SpecSyntaxError(message, spec_, column);
  }
  [[noreturn]] void fail_too_deep(int column) const {
    fail("nesting deeper than " + std::to_string(kMaxSpecNesting) + " levels", column);
  }
  [[noreturn]] void fail_unexpected(const Token& t, const std::string& expected) const {
    if (t.kind == Tok::kEnd) fail("unexpected end of spec, expected " + expected, t.column);
    fail("expected " + expected + " but found " + describe(t), t.column);
  }

  void expect(Tok kind, const char* what) {
    if (peek().kind != kind) fail_unexpected(peek(), what);
    advance();
  }

  // --- typed values ---------------------------------------------------------------

  Formula as_formula(const Value& v) const {
    if (!v.formula) fail("expected a formula but found an arithmetic expression", v.column);
    return *v.formula;
  }
  Expr as_expr(const Value& v) const {
    if (!v.expr) fail("expected an arithmetic expression but found a formula", v.column);
    return *v.expr;
  }

  // Long flat chains ("a and b and ...") parse iteratively but still build deep trees,
  // which every later pass walks recursively; so the tree depth is bounded too.
  int checked_depth(int depth, int column) const {
    if (depth > kMaxSpecNesting) fail_too_deep(column);
    return depth;
  }
  Value formula_value(Formula f, int column, int depth, int op_column) const {
    Value v;
    v.formula = std::move(f);
    v.column = column;
    v.depth = checked_depth(depth, op_column);
    return v;
  }
  Value expr_value(Expr e, int column, int depth, int op_column) const {
    Value v;
    v.expr = std::move(e);
    v.column = column;
    v.depth = checked_depth(depth, op_column);
    return v;
  }

  // --- formulas -------------------------------------------------------------------

  bool at_iff() const { return peek().kind == Tok::kIff || is_word(peek(), "iff"); }
  bool at_implies() const { return peek().kind == Tok::kImplies || is_word(peek(), "implies"); }
  bool at_or() const { return peek().kind == Tok::kOr || is_word(peek(), "or"); }
  bool at_and() const { return peek().kind == Tok::kAnd || is_word(peek(), "and"); }
  bool at_until() const { return is_word(peek(), "until") || is_word(peek(), "U"); }

  Value parse_iff() {
    Value left = parse_implies();
    while (at_iff()) {
      const int op = advance().column;
      const Formula l = as_formula(left);
      const Value right = parse_implies();
      left = formula_value(iff(l, as_formula(right)), left.column,
                           1 + std::max(left.depth, right.depth), op);
    }
    return left;
  }

  // Right associative, folded from the right after the loop so that a long chain does not
  // recurse.
  Value parse_implies() {
    std::vector<Value> operands{parse_or()};
    std::vector<int> ops;
    while (at_implies()) {
      ops.push_back(advance().column);
      as_formula(operands.back());
      operands.push_back(parse_or());
    }
    Value acc = operands.back();
    for (size_t i = operands.size() - 1; i-- > 0;) {
      acc = formula_value(implies(as_formula(operands[i]), as_formula(acc)), operands[i].column,
                          1 + std::max(operands[i].depth, acc.depth), ops[i]);
    }
    return acc;
  }

  Value parse_or() {
    Value left = parse_and();
    while (at_or()) {
      const int op = advance().column;
      const Formula l = as_formula(left);
      const Value right = parse_and();
      left = formula_value(l || as_formula(right), left.column,
                           1 + std::max(left.depth, right.depth), op);
    }
    return left;
  }

  Value parse_and() {
    Value left = parse_until();
    while (at_and()) {
      const int op = advance().column;
      const Formula l = as_formula(left);
      const Value right = parse_until();
      left = formula_value(l && as_formula(right), left.column,
                           1 + std::max(left.depth, right.depth), op);
    }
    return left;
  }

  Value parse_until() {
    Value left = parse_prefix();
    while (at_until()) {
      const int op = advance().column;
      const Formula l = as_formula(left);
      const Interval interval = parse_optional_interval();
      const Value right = parse_prefix();
      left = formula_value(until(l, as_formula(right), interval), left.column,
                           1 + std::max(left.depth, right.depth), op);
    }
    return left;
  }

  // Whether `t` can begin an operand; used to tell "G > 0" (G misused as a signal name)
  // from a real prefix operator.
  static bool starts_operand(const Token& t) {
    switch (t.kind) {
      case Tok::kNumber:
      case Tok::kLParen:
      case Tok::kMinus:
      case Tok::kBang:
        return true;
      case Tok::kIdent:
        return !(t.text == "and" || t.text == "or" || t.text == "implies" || t.text == "iff" ||
                 t.text == "until" || t.text == "U" || t.text == "inf");
      default:
        return false;
    }
  }

  Value parse_prefix() {
    const Token& t = peek();
    const bool is_not = t.kind == Tok::kBang || is_word(t, "not");
    const bool is_always = is_word(t, "always") || is_word(t, "G");
    const bool is_eventually = is_word(t, "eventually") || is_word(t, "F");
    if (!is_not && !is_always && !is_eventually) return parse_comparison();

    NestingGuard guard(*this);
    const Token& op = advance();
    Interval interval = Interval::all();
    if (!is_not) {
      const bool has_interval = peek().kind == Tok::kLBracket;
      interval = parse_optional_interval();
      if (!has_interval && op.kind == Tok::kIdent && peek().kind != Tok::kEnd &&
          !starts_operand(peek())) {
        fail("'" + op.text + "' is a reserved word and cannot be a signal name", op.column);
      }
    }
    free_paren_at_ = pos_;  // "not(" is one level
    const Value child = parse_prefix();
    const Formula f = as_formula(child);
    const Formula result = is_not ? !f : is_always ? always(f, interval) : eventually(f, interval);
    return formula_value(result, op.column, 1 + child.depth, op.column);
  }

  Interval parse_optional_interval() {
    if (peek().kind != Tok::kLBracket) return Interval::all();
    advance();
    const Token& lower_token = peek();
    if (is_word(lower_token, "inf")) {
      fail(
          "interval lower bound must be a non-negative integer; only the upper bound may be "
          "inf",
          lower_token.column);
    }
    const int64_t a = parse_bound();
    expect(Tok::kComma, "','");
    std::optional<int64_t> b;
    if (is_word(peek(), "inf")) {
      advance();
    } else {
      b = parse_bound();
    }
    expect(Tok::kRBracket, "']'");
    if (b && *b < a) {
      fail("interval lower bound " + std::to_string(a) + " exceeds upper bound " +
               std::to_string(*b),
           lower_token.column);
    }
    return Interval{a, b};
  }

  int64_t parse_bound() {
    const Token& t = peek();
    if (t.kind == Tok::kNumber && t.integer) {
      int64_t value = 0;
      const auto result = std::from_chars(t.text.data(), t.text.data() + t.text.size(), value);
      if (result.ec != std::errc()) fail("interval bound " + t.text + " is too large", t.column);
      advance();
      return value;
    }
    if (t.kind == Tok::kEnd) fail("unexpected end of spec, expected an interval bound", t.column);
    // Show "-1" rather than "-", which is what the user wrote.
    std::string shown = t.text;
    if (t.kind == Tok::kMinus && peek(1).kind == Tok::kNumber) shown += peek(1).text;
    fail("interval bound must be a non-negative integer, not '" + shown + "'", t.column);
  }

  // --- expressions ----------------------------------------------------------------

  static std::optional<Comparison> comparison(const Token& t) {
    switch (t.kind) {
      case Tok::kGe:
        return Comparison::kGe;
      case Tok::kGt:
        return Comparison::kGt;
      case Tok::kLe:
        return Comparison::kLe;
      case Tok::kLt:
        return Comparison::kLt;
      default:
        return std::nullopt;
    }
  }

  Value parse_comparison() {
    const Value left = parse_additive();
    const auto cmp = comparison(peek());
    if (!cmp) return left;
    const int op = advance().column;
    const Expr l = as_expr(left);
    const Value right = parse_additive();
    const Expr r = as_expr(right);
    if (comparison(peek())) {
      fail("comparisons cannot be chained; combine them with 'and'", peek().column);
    }
    Formula f = *cmp == Comparison::kGe   ? l >= r
                : *cmp == Comparison::kGt ? l > r
                : *cmp == Comparison::kLe ? l <= r
                                          : l < r;
    return formula_value(std::move(f), left.column, 1 + std::max(left.depth, right.depth), op);
  }

  Value parse_additive() {
    Value left = parse_multiplicative();
    while (peek().kind == Tok::kPlus || peek().kind == Tok::kMinus) {
      const Token& op = advance();
      const Expr l = as_expr(left);
      const Value right = parse_multiplicative();
      const Expr r = as_expr(right);
      left = expr_value(op.kind == Tok::kPlus ? l + r : l - r, left.column,
                        1 + std::max(left.depth, right.depth), op.column);
    }
    return left;
  }

  Value parse_multiplicative() {
    Value left = parse_unary();
    while (peek().kind == Tok::kStar || peek().kind == Tok::kSlash) {
      const Token& op = advance();
      const Expr l = as_expr(left);
      const Value right = parse_unary();
      const Expr r = as_expr(right);
      left = expr_value(op.kind == Tok::kStar ? l * r : l / r, left.column,
                        1 + std::max(left.depth, right.depth), op.column);
    }
    return left;
  }

  // Unary minus binds looser than ^ (-x^2 is -(x^2)); the builder folds it into constants.
  Value parse_unary() {
    if (peek().kind != Tok::kMinus) return parse_power();
    NestingGuard guard(*this, pos_ == free_minus_at_);  // "(-" is one level
    const int op = advance().column;
    if (guard.counted()) free_paren_at_ = pos_;  // and so is "-("
    const Value operand = parse_unary();
    const Expr e = -as_expr(operand);
    const int d = e.node().kind == ExprKind::kConst ? 1 : 1 + operand.depth;
    return expr_value(e, op, d, op);
  }

  Value parse_power() {
    const Value base = parse_primary();
    if (peek().kind != Tok::kCaret) return base;
    const int op = advance().column;
    const Expr b = as_expr(base);
    const double exponent = parse_exponent();
    return expr_value(pow(b, exponent), base.column, 1 + base.depth, op);
  }

  // The exponent is a constant, so it is evaluated here rather than built as a tree:
  // a number, optionally negated or parenthesised, optionally raised (right associatively)
  // to a further constant exponent.
  //
  // The exponent holds no tree, so its nesting has a budget of its own: "(7 ^ (-0.25))"
  // costs the formula one level, like any other node, and the printed form of a spec at
  // the depth limit still parses. Recursion stays bounded by kMaxSpecNesting here too.
  double parse_exponent() {
    if (++exponent_nesting_ > kMaxSpecNesting) {
      --exponent_nesting_;
      fail_too_deep(peek().column);
    }
    struct Release {
      int& n;
      ~Release() { --n; }
    } release{exponent_nesting_};
    const Token& t = peek();
    double value = 0.0;
    if (t.kind == Tok::kMinus) {
      advance();
      return -parse_exponent();
    } else if (t.kind == Tok::kLParen) {
      advance();
      value = parse_exponent();
      expect(Tok::kRParen, "')'");
    } else if (t.kind == Tok::kNumber) {
      value = advance().number;
    } else if (const double* named = constant_named(t)) {
      advance();
      value = *named;
    } else if (t.kind == Tok::kEnd) {
      fail("unexpected end of spec, expected an exponent", t.column);
    } else {
      fail("the exponent of '^' must be a constant number or a named constant, not " + describe(t),
           t.column);
    }
    if (peek().kind == Tok::kCaret) {
      const int op = advance().column;
      value = std::pow(value, parse_exponent());
      if (!std::isfinite(value)) fail("the constant exponent is not a finite number", op);
    }
    return value;
  }

  Value parse_primary() {
    const Token& t = peek();
    switch (t.kind) {
      case Tok::kNumber:
        advance();
        return expr_value(constant(t.number), t.column, 1, t.column);
      case Tok::kLParen: {
        NestingGuard guard(*this, pos_ == free_paren_at_);
        advance();
        if (guard.counted()) free_minus_at_ = pos_;
        Value inner = parse_iff();
        expect(Tok::kRParen, "')'");
        inner.column = t.column;
        return inner;
      }
      case Tok::kIdent:
        return parse_word();
      case Tok::kEnd:
        fail("unexpected end of spec", t.column);
      default:
        fail("expected an operand but found " + describe(t), t.column);
    }
  }

  Value parse_word() {
    const Token& t = advance();
    if (t.text == "true") return formula_value(True(), t.column, 1, t.column);
    if (t.text == "false") return formula_value(False(), t.column, 1, t.column);
    const bool unary_fn = t.text == "abs" || t.text == "sqrt" || t.text == "exp" || t.text == "log";
    const bool binary_fn = t.text == "min" || t.text == "max";
    const bool call = peek().kind == Tok::kLParen;
    if (unary_fn || binary_fn) {
      if (!call) fail("'" + t.text + "' is a reserved word and cannot be a signal name", t.column);
      NestingGuard guard(*this);
      advance();
      const Value a = parse_iff();
      const Expr ea = as_expr(a);
      if (unary_fn) {
        expect(Tok::kRParen, "')'");
        const Expr e = t.text == "abs"    ? abs(ea)
                       : t.text == "sqrt" ? sqrt(ea)
                       : t.text == "exp"  ? exp(ea)
                                          : log(ea);
        return expr_value(e, t.column, 1 + a.depth, t.column);
      }
      expect(Tok::kComma, "','");
      const Value b = parse_iff();
      const Expr eb = as_expr(b);
      expect(Tok::kRParen, "')'");
      return expr_value(t.text == "min" ? min(ea, eb) : max(ea, eb), t.column,
                        1 + std::max(a.depth, b.depth), t.column);
    }
    if (t.text == "not" || t.text == "always" || t.text == "eventually" || t.text == "G" ||
        t.text == "F") {
      // Prefix operators are handled above the arithmetic levels, so one here sits inside
      // arithmetic ("x + not y").
      fail("expected an arithmetic expression but found '" + t.text + "'", t.column);
    }
    if (t.text == "inf") {
      fail("'inf' is a reserved word and cannot be a signal name; it is only an interval bound",
           t.column);
    }
    if (is_reserved(t.text)) fail("expected an operand but found '" + t.text + "'", t.column);
    if (call) fail("unknown function '" + t.text + "'", t.column);
    if (const double* named = constant_named(t)) {
      return expr_value(constant(*named), t.column, 1, t.column);
    }
    return expr_value(signal(t.text), t.column, 1, t.column);
  }

  // The value of the named constant `t` spells, or null if it is not one.
  const double* constant_named(const Token& t) const {
    if (t.kind != Tok::kIdent) return nullptr;
    const auto it = constants_.find(t.text);
    return it == constants_.end() ? nullptr : &it->second;
  }

  const std::string& spec_;
  const SpecConstants& constants_;
  std::vector<Token> tokens_;
  size_t pos_ = 0;
  int nesting_ = 0;
  int exponent_nesting_ = 0;
  // Token positions where a '(' or a unary '-' would be free (see NestingGuard).
  size_t free_paren_at_ = static_cast<size_t>(-1);
  size_t free_minus_at_ = static_cast<size_t>(-1);
};

}  // namespace

Formula parse_formula(const std::string& spec, const SpecConstants& constants) {
  for (const auto& [name, value] : constants) {
    if (!is_valid_signal_name(name)) {
      throw std::invalid_argument("spec constant '" + name + "' is not a valid name");
    }
    if (!std::isfinite(value)) {
      throw std::invalid_argument("spec constant '" + name + "' is not a finite number");
    }
  }
  return Parser(spec, constants).parse();
}

bool is_valid_signal_name(const std::string& name) {
  if (name.empty() || !is_ident_start(name[0])) return false;
  if (!std::all_of(name.begin(), name.end(), is_ident_char)) return false;
  return !is_reserved(name);
}

}  // namespace stlgame::stl
