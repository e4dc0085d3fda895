// Strict reading of YAML mappings: the one config mechanism of the project.
//
// Every read marks its key as known; finish() then refuses any key nobody read, so a
// typo in a scenario or options file is an error that names the field, not a silently
// ignored setting. Wrong types and out-of-range values name the full key path.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace stlgame::io {

class YamlMap {
 public:
  // `path` names this mapping in messages ("" for the document root). Throws UserError if
  // the node is neither a mapping nor null.
  YamlMap(const YAML::Node& node, std::string path);

  bool has(const std::string& key) const;
  // Required values (UserError if missing or of the wrong type).
  double number(const std::string& key);
  int64_t integer(const std::string& key);
  std::string string(const std::string& key);
  std::vector<double> numbers(const std::string& key);
  YAML::Node node(const std::string& key);  // raw child, marked known
  // Optional values keep `fallback` when the key is absent.
  double number(const std::string& key, double fallback);
  int64_t integer(const std::string& key, int64_t fallback);
  std::string string(const std::string& key, const std::string& fallback);
  bool boolean(const std::string& key, bool fallback);

  // UserError for the first key that no read asked for.
  void finish() const;

  std::string key_path(const std::string& key) const;

 private:
  YAML::Node required(const std::string& key);
  YAML::Node node_;
  std::string path_;
  std::set<std::string> known_;
};

// The name of a mapping key, which must be a plain scalar: a key that is itself a list or a
// mapping ("? [a, b]: 1", "{[x]: 1}") is a UserError naming `mapping_path`, not a crash.
std::string scalar_key(const YAML::Node& key, const std::string& mapping_path);

// Parses YAML text; a syntax error is a UserError with the line and column.
YAML::Node parse_yaml(const std::string& text, const std::string& source);

// Runs `read` (which parses one file's text) and prefixes the message of any UserError it
// throws with "SOURCE: ", so that a bad key or value names the file it is in (a run folder
// has two YAML files, and `eval` reads a scenario beside a run's). A message that already
// starts with the file's name (parse_yaml's "SOURCE:LINE:COL: YAML syntax error") is kept.
template <typename Read>
auto naming_source(const std::string& source, Read&& read) -> decltype(read());

[[noreturn]] void rethrow_naming_source(const std::string& source);

template <typename Read>
auto naming_source(const std::string& source, Read&& read) -> decltype(read()) {
  try {
    return read();
  } catch (...) {
    rethrow_naming_source(source);
  }
}

}  // namespace stlgame::io
