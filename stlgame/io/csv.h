// CSV files: signal traces (a header row of signal names, one row per sample), and the
// payoff matrices of restricted games that `stlgame meta-game` writes.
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

// A payoff matrix as `stlgame meta-game` writes it: a header 'ego_slot,0,1,...,cols-1',
// then one row per ego member, its slot first. Entry (i, j) is the ego's payoff of its
// member i against the opponent's member j.
struct PayoffTable {
  size_t rows = 0;
  size_t cols = 0;
  std::vector<double> values;  // row-major, rows x cols
};

// How values are read back: a float32 run's payoffs, written with 9 significant digits,
// are read as floats and so come back exactly; float64 ones are read as doubles.
enum class PayoffPrecision { kFloat32, kFloat64 };

// The CSV text of a row-major `rows` x `cols` matrix, each value with the fewest digits
// that round-trip `precision` (9 for float32, 17 for float64).
std::string format_payoff_csv(const std::vector<double>& a, size_t rows, size_t cols,
                              PayoffPrecision precision);

// Parses format_payoff_csv's text. Throws UserError naming the line for: an empty input,
// a header other than 'ego_slot,0,1,...', a row whose slot is not its index, a ragged
// row, a non-numeric or non-finite value, and a matrix without rows.
PayoffTable parse_payoff_csv(const std::string& text, const std::string& source,
                             PayoffPrecision precision);

// Reads a file and parses it; a missing or unreadable file is a UserError too.
PayoffTable read_payoff_csv(const std::string& path, PayoffPrecision precision);

}  // namespace stlgame::io
