// The one error type for user mistakes (bad spec, config, file or flag).
//
// A UserError is a caller error: the command-line front end prints its message on one
// line and exits with code 2. Broken internal invariants are not UserErrors; they use
// STLGAME_CHECK, which throws std::logic_error naming the file and line: they are bugs.
#pragma once

#include <stdexcept>
#include <string>

namespace stlgame {

// The message is kept to one line: a line break or other control character copied into it
// from user input (a YAML key, a file's bytes) is shown escaped ("\n", "\x1b"), so that
// `error: <message>` is always exactly one line.
class UserError : public std::runtime_error {
 public:
  explicit UserError(const std::string& message) : std::runtime_error(one_line(message)) {}

  static std::string one_line(const std::string& s) {
    std::string out;
    out.reserve(s.size());
    for (const char ch : s) {
      const auto c = static_cast<unsigned char>(ch);
      if (c == '\n') {
        out += "\\n";
      } else if (c == '\r') {
        out += "\\r";
      } else if ((c < 0x20 && c != '\t') || c == 0x7f) {
        const char* hex = "0123456789abcdef";
        out += "\\x";
        out += hex[c >> 4];
        out += hex[c & 0xf];
      } else {
        out += ch;
      }
    }
    return out;
  }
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
  // Line breaks, tabs and other control bytes of the spec are shown as one column each
  // (a space or '?'), so the caret stays under its column and the block stays two lines.
  std::string caret() const {
    std::string shown = source_;
    for (char& ch : shown) {
      const auto c = static_cast<unsigned char>(ch);
      if (c == '\n' || c == '\r' || c == '\t') {
        ch = ' ';
      } else if (c < 0x20 || c == 0x7f) {
        ch = '?';
      }
    }
    return "  " + shown + "\n  " + std::string(column_ > 0 ? column_ - 1 : 0, ' ') + "^";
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
