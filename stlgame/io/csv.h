// Reading signal traces from CSV: a header row of signal names, one row per sample.
#pragma once

#include <string>
#include <vector>

namespace stlgame::io {

struct TraceTable {
  std::vector<std::string> names;            // header, in file order
  std::vector<std::vector<double>> columns;  // columns[i][t] is signal names[i] at sample t
  size_t length() const { return columns.empty() ? 0 : columns.front().size(); }
};

// Parses CSV text. Throws UserError naming the line (and column) for: an empty input, an
// empty or duplicate or malformed signal name, a ragged row, a non-numeric or non-finite
// value, and a trace without samples. `source` names the input in messages.
TraceTable parse_trace_csv(const std::string& text, const std::string& source);

// Reads a file and parses it; a missing or unreadable file is a UserError too.
TraceTable read_trace_csv(const std::string& path);

}  // namespace stlgame::io
