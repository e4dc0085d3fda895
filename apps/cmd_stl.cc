// `stlgame stl`: the offline monitor. Reads a CSV trace and prints rho at t = 0, or the
// whole robustness trace with --all.
#include <ATen/ATen.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "stlgame/error.h"
#include "stlgame/io/csv.h"
#include "stlgame/stl/formula.h"
#include "stlgame/stl/parser.h"
#include "stlgame/stl/robustness.h"

namespace stlgame::apps {
namespace {

struct StlArgs {
  std::string spec;
  std::string trace;
  std::string semantics = "hard";
  double temperature = 10.0;
  bool all = false;
  std::vector<std::string> constants;  // NAME=VALUE
};

// --const NAME=VALUE, as a scenario's d_min or `constants` (docs/fsp.md): the spec may
// use NAME as that number.
stl::SpecConstants parse_constants(const std::vector<std::string>& given) {
  stl::SpecConstants constants;
  for (const std::string& item : given) {
    const size_t eq = item.find('=');
    if (eq == std::string::npos) {
      throw UserError("--const '" + item + "' must be NAME=VALUE, e.g. --const d_min=0.2");
    }
    const std::string name = item.substr(0, eq), text = item.substr(eq + 1);
    if (!stl::is_valid_signal_name(name)) {
      throw UserError("--const '" + item + "': '" + name + "' is not a name a spec can use (" +
                      stl::kSignalNameRule + ")");
    }
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(value)) {
      throw UserError("--const '" + item + "': '" + text + "' is not a finite number");
    }
    if (!constants.emplace(name, value).second) {
      throw UserError("--const '" + name + "' is given twice");
    }
  }
  return constants;
}

void print_value(double v) {
  if (std::isinf(v)) {
    std::printf("%s\n", v > 0 ? "inf" : "-inf");
  } else {
    std::printf("%.10g\n", v);
  }
}

void run_stl(const StlArgs& args) {
  // Validate everything before evaluating anything.
  const stl::Semantics semantics = stl::parse_semantics(args.semantics);
  const stl::SpecConstants constants = parse_constants(args.constants);
  const stl::Formula formula = stl::parse_formula(args.spec, constants);
  const io::TraceTable table = io::read_trace_csv(args.trace);
  for (const auto& column : table.names) {
    if (constants.count(column)) {
      throw UserError("--const '" + column + "' would hide the signal '" + column + "' of " +
                      args.trace);
    }
  }
  stl::SignalMap signals;
  const int64_t length = static_cast<int64_t>(table.length());
  for (size_t i = 0; i < table.names.size(); ++i) {
    signals[table.names[i]] =
        at::tensor(at::ArrayRef<double>(table.columns[i]), at::kDouble).view({1, length});
  }
  stl::RobustnessOptions options;
  options.semantics = semantics;
  options.temperature = args.temperature;
  // rho at t = 0 reads samples 0..T_phi; a shorter trace cuts the windows at its end
  // (docs/stl.md), which is allowed but worth saying. A horizon too large for int64
  // (horizon() throws) is past any trace too.
  std::optional<int64_t> needed;
  bool huge = false;
  try {
    needed = stl::horizon(formula);
  } catch (const UserError&) {
    huge = true;
  }
  if (huge || (needed && *needed >= length)) {
    std::fprintf(stderr,
                 "note: the trace has %lld samples and the spec's horizon is %s; windows past "
                 "the last sample are cut there (docs/stl.md)\n",
                 static_cast<long long>(length),
                 huge ? "beyond int64" : std::to_string(*needed).c_str());
  }
  const stl::Robustness result = stl::robustness(formula, signals, options);
  const at::Tensor trace = result.trace.select(0, 0).contiguous();
  if (at::isnan(trace).any().item<bool>()) {
    throw UserError(
        "robustness is NaN: an expression left its domain (sqrt or log of a "
        "negative value, 0/0)");
  }
  const double* values = trace.data_ptr<double>();
  if (args.all) {
    for (int64_t t = 0; t < length; ++t) print_value(values[t]);
  } else {
    print_value(values[0]);
  }
}

}  // namespace

void register_stl_command(CLI::App& app) {
  auto args = std::make_shared<StlArgs>();
  CLI::App* cmd =
      app.add_subcommand("stl", "offline STL monitor: robustness of a spec on a CSV trace");
  cmd->add_option("--spec", args->spec, "the STL formula, e.g. \"always[0,10](x > 0)\"")
      ->required();
  cmd->add_option("--trace", args->trace, "CSV file: a header of signal names, one row per sample")
      ->required();
  cmd->add_option("--semantics", args->semantics, "hard | lse")->capture_default_str();
  cmd->add_option("--temperature", args->temperature, "LSE temperature k (> 0)")
      ->capture_default_str();
  cmd->add_option("--const", args->constants,
                  "NAME=VALUE: the spec may use NAME as that number (repeat for several), "
                  "e.g. --const d_min=0.2 for a scenario's spec");
  cmd->add_flag("--all", args->all, "print rho at every sample t = 0..T-1, one per line");
  cmd->callback([args]() { run_stl(*args); });
}

}  // namespace stlgame::apps
