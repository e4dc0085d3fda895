// The one error type for user mistakes (bad spec, config, file or flag).
//
// A UserError is a caller error: the command-line front end prints its message on one
// line and exits with code 2. Broken internal invariants are not UserErrors; they use
// STLGAME_CHECK, which throws std::logic_error naming the file and line: they are bugs.
#pragma once

#include <stdexcept>
#include <string>

namespace stlgame {

class UserError : public std::runtime_error {
 public:
  explicit UserError(const std::string& message) : std::runtime_error(message) {}
};

// A spec syntax error: `column` is 1-based into `source`, and detail() renders the
// offending line with a caret under that column.
class SpecSyntaxError : public UserError {
 public:
  SpecSyntaxError(const std::string& message, std::string source, int column)
      : UserError("spec syntax error at column " + std::to_string(column) + ": " + message),
        source_(std::move(source)),
        column_(column) {}
  int column() const { return column_; }
  const std::string& source() const { return source_; }
  // Two lines: the spec, and a caret under the offending column.
  std::string caret() const {
    return "  " + source_ + "\n  " + std::string(column_ > 0 ? column_ - 1 : 0, ' ') + "^";
  }

 private:
  std::string source_;
  int column_;
};

}  // namespace stlgame

// Internal invariant: a bug if it fails, never a user mistake.
#define STLGAME_CHECK(cond, msg)                                                            \
  do {                                                                                      \
    if (!(cond)) {                                                                          \
      throw std::logic_error(std::string("internal error: ") + (msg) + " [" #cond "] at " + \
                             __FILE__ + ":" + std::to_string(__LINE__));                    \
    }                                                                                       \
  } while (0)
