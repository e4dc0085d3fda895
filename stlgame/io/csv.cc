// CSV traces: strict on purpose. A researcher's trace with a stray empty cell or a "nan"
// must be refused with the line that holds it, not turned into a silently wrong rho.
#include "stlgame/io/csv.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include "stlgame/error.h"
#include "stlgame/io/files.h"

namespace stlgame::io {
namespace {

std::string trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return s.substr(b, e - b);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) fields.push_back(trim(field));
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

bool valid_name(const std::string& name) {
  if (name.empty()) return false;
  auto alpha = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; };
  if (!alpha(name[0])) return false;
  for (char c : name) {
    if (!alpha(c) && !(c >= '0' && c <= '9') && c != '.') return false;
  }
  return true;
}

// Printable form of a field for an error message (non-ASCII bytes escaped).
std::string shown(const std::string& s) {
  std::string out;
  for (unsigned char c : s.substr(0, 40)) {
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

// Calls record(line_no, fields) for every non-blank line of text, in order (line numbers
// from 1; blank lines carry no record).
template <typename Record>
void for_each_record(const std::string& text, Record record) {
  std::istringstream in(text);
  std::string line;
  size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!trim(line).empty()) record(line_no, split(line));
  }
}

}  // namespace

TraceTable parse_trace_csv(const std::string& text, const std::string& source) {
  TraceTable table;
  bool header_seen = false;
  for_each_record(text, [&](size_t line_no, const std::vector<std::string>& fields) {
    if (!header_seen) {
      std::set<std::string> seen;
      for (size_t i = 0; i < fields.size(); ++i) {
        if (!valid_name(fields[i])) {
          throw UserError(source + ":" + std::to_string(line_no) + ": header field " +
                          std::to_string(i + 1) + " '" + shown(fields[i]) +
                          "' is not a signal name (letters, digits, '_' and '.')");
        }
        if (!seen.insert(fields[i]).second) {
          throw UserError(source + ":" + std::to_string(line_no) + ": signal '" + fields[i] +
                          "' appears twice in the header");
        }
      }
      table.names = fields;
      table.columns.assign(fields.size(), {});
      header_seen = true;
      return;
    }
    if (fields.size() != table.names.size()) {
      throw UserError(source + ":" + std::to_string(line_no) + ": row has " +
                      std::to_string(fields.size()) + " fields, the header has " +
                      std::to_string(table.names.size()));
    }
    for (size_t i = 0; i < fields.size(); ++i) {
      const std::string& f = fields[i];
      char* end = nullptr;
      errno = 0;
      const double v = f.empty() ? 0.0 : std::strtod(f.c_str(), &end);
      if (f.empty() || end != f.c_str() + f.size() || errno == ERANGE) {
        throw UserError(source + ":" + std::to_string(line_no) + ": value '" + shown(f) +
                        "' of signal '" + table.names[i] + "' is not a number");
      }
      if (!std::isfinite(v)) {
        throw UserError(source + ":" + std::to_string(line_no) + ": value '" + shown(f) +
                        "' of signal '" + table.names[i] + "' is not finite");
      }
      table.columns[i].push_back(v);
    }
  });
  if (!header_seen) throw UserError(source + ": the file is empty (no header row)");
  if (table.length() == 0) throw UserError(source + ": the trace is empty (no sample rows)");
  return table;
}

TraceTable read_trace_csv(const std::string& path) {
  return parse_trace_csv(read_text_file(path), path);
}

std::string format_payoff_csv(const std::vector<double>& a, size_t rows, size_t cols,
                              PayoffPrecision precision) {
  STLGAME_CHECK(a.size() == rows * cols, "payoff matrix shape");
  std::string csv = "ego_slot";
  for (size_t j = 0; j < cols; ++j) csv += "," + std::to_string(j);
  csv += "\n";
  const int digits = precision == PayoffPrecision::kFloat32 ? 9 : 17;
  char value[32];
  for (size_t i = 0; i < rows; ++i) {
    csv += std::to_string(i);
    for (size_t j = 0; j < cols; ++j) {
      std::snprintf(value, sizeof value, ",%.*g", digits, a[i * cols + j]);
      csv += value;
    }
    csv += "\n";
  }
  return csv;
}

PayoffTable parse_payoff_csv(const std::string& text, const std::string& source,
                             PayoffPrecision precision) {
  PayoffTable table;
  bool header_seen = false;
  for_each_record(text, [&](size_t line_no, const std::vector<std::string>& fields) {
    const std::string where = source + ":" + std::to_string(line_no) + ": ";
    if (!header_seen) {
      // The first field that breaks 'ego_slot,0,1,...', or fields.size() if none does.
      size_t bad = fields[0] == "ego_slot" ? 1 : 0;
      while (bad > 0 && bad < fields.size() && fields[bad] == std::to_string(bad - 1)) ++bad;
      if (bad < fields.size() || fields.size() < 2) {
        throw UserError(where + "the header is not 'ego_slot,0,1,...' (a payoff matrix of " +
                        "stlgame meta-game): " +
                        (bad < fields.size() ? "field " + std::to_string(bad + 1) + " is '" +
                                                   shown(fields[bad]) + "'"
                                             : std::string("it names no column")));
      }
      table.cols = fields.size() - 1;
      header_seen = true;
      return;
    }
    if (fields.size() != table.cols + 1) {
      throw UserError(where + "row has " + std::to_string(fields.size()) +
                      " fields, the header has " + std::to_string(table.cols + 1));
    }
    if (fields[0] != std::to_string(table.rows)) {
      throw UserError(where + "ego slot '" + shown(fields[0]) + "' is not the row's index " +
                      std::to_string(table.rows));
    }
    for (size_t j = 1; j < fields.size(); ++j) {
      const std::string& f = fields[j];
      char* end = nullptr;
      errno = 0;
      const double v = precision == PayoffPrecision::kFloat32
                           ? static_cast<double>(std::strtof(f.c_str(), &end))
                           : std::strtod(f.c_str(), &end);
      const std::string value = "value '" + shown(f) + "' of column " + std::to_string(j - 1);
      if (f.empty() || end != f.c_str() + f.size()) {
        throw UserError(where + value + " is not a number");
      }
      // Overflow is refused; underflow rounds to the nearest (subnormal or zero) value, as
      // any decimal rounds, so that what format_payoff_csv writes always reads back.
      if (!std::isfinite(v) && errno == ERANGE) {
        throw UserError(where + value + " is out of the " +
                        (precision == PayoffPrecision::kFloat32 ? "float32" : "float64") +
                        " range");
      }
      if (!std::isfinite(v)) throw UserError(where + value + " is not finite");
      table.values.push_back(v);
    }
    ++table.rows;
  });
  if (!header_seen) throw UserError(source + ": the file is empty (no header row)");
  if (table.rows == 0) throw UserError(source + ": the payoff matrix has no rows");
  return table;
}

PayoffTable read_payoff_csv(const std::string& path, PayoffPrecision precision) {
  return parse_payoff_csv(read_text_file(path), path, precision);
}

}  // namespace stlgame::io
